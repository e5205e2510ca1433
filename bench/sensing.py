r"""What the controller and the estimators see: the state of ``delay`` ago, with seeded noise.

The harness measures the true state every control tick (it scores the trial on it); with
:class:`SensingConfig` active, the controller and every estimator are handed a *sensed* view
instead, and the physics never sees it:

- **Delay** ``delay`` [s], a whole number ``D`` of control periods: at tick ``n`` they see the
  measurement of tick ``n - D`` (before the first ``D`` ticks of the keyframe, its first
  measurement, as a sensor that holds its first reading). The measurement is everything a tick
  reads: ``qpos``, ``qvel``, the activations, and the constraint forces of that tick
  (``qfrc_constraint``, which the state extractor's COP reads), so the contacts, the support
  polygon and the COP are the delayed ones too.
- **Noise**, white Gaussian, drawn anew every tick from ``numpy.random.default_rng([seed,
  STREAM])`` (the trial's seed; a stream of its own, independent of the seeded initial
  perturbation), standard deviations in SI units per axis: joint positions ``qpos`` [rad] and
  velocities ``qvel`` [rad/s] of every hinge and slide joint (the free joint's pose and twist are
  left exact: the COM levels below stand for base estimation errors), the COM ``com`` [m], its
  velocity ``com_vel`` [m/s], the centroidal angular momentum ``angular_momentum``
  [kg m^2/s] and the COP ``cop`` [m]. Joint noise acts through the kinematics (the COM the
  estimators see is the one the noisy joint readings imply, as on a robot), the centroidal
  levels are added on top. Every tick draws the same numbers in the same order (joints, then
  :meth:`CentroidalNoise.apply`'s 11) whichever levels are zero, so turning one level on does
  not change the realisation of another.

The controller reads joint positions and velocities from the ``MjData`` it is handed (Jacobians,
mass matrix, bias forces, the contacts for touchdown). With a delay or joint noise it gets a
*shadow* ``MjData`` of the same model whose ``qpos``/``qvel`` are the sensed ones, with
``mj_fwdPosition`` and ``mj_fwdVelocity`` recomputed on it (what ``mj_step1`` computes: the
kinematics, the COM quantities, the mass matrix, collision and the constraint rows, the
velocity-dependent forces); its clock (``time``) is the real one: the controller knows what time
it is, only its measurement is old. The torques the controller returns go to the real data.
Noise on the centroidal levels alone needs no shadow (the controller gets the real data and the
noisy state). With nothing set nothing of this runs: the trial is today's, bit for bit.

Cost (``bench perf``-style, measured on atlas: one raw ``mj_step`` about 40 us): the shadow's
forward pass is about 0.4-0.6 ``mj_step`` per tick, plus one more state extraction.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np

import estimators
from estimators import BalancePoint, CentroidalState
from estimators.errors import ConfigError
from models.state import StateExtractor

__all__ = [
    "NOISE_KEYS",
    "STREAM",
    "CentroidalNoise",
    "SensingConfig",
    "Sensor",
    "parse_state_noise",
]

#: Second seed word of the sensing noise (the first is the trial's seed): its own stream.
STREAM = 0x5E115E
#: ``--state-noise`` keys -> (field, unit).
NOISE_KEYS: dict[str, tuple[str, str]] = {
    "com": ("com", "m"),
    "com_vel": ("com_vel", "m/s"),
    "angmom": ("angular_momentum", "kg m^2/s"),
    "cop": ("cop", "m"),
    "qpos": ("qpos", "rad"),
    "qvel": ("qvel", "rad/s"),
}
_NOISE_HINT = (
    "expected KEY=STD pairs separated by commas (e.g. com=0.005,com_vel=0.02,qvel=0.05) with "
    f"keys {', '.join(NOISE_KEYS)} (SI: m, m/s, kg m^2/s, m, rad, rad/s), or none"
)


def _level(where: str, name: str, value: Any, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{name}: expected a number in [{unit}], got {value!r}") from None
    if not math.isfinite(x) or x < 0.0:
        raise ConfigError(f"{where}.{name}: must be a finite number >= 0 [{unit}], got {value!r}")
    return x


@dataclass(frozen=True)
class CentroidalNoise:
    """Gaussian noise on a :class:`estimators.CentroidalState` (standard deviations per axis, SI).

    The one implementation of state noise in pushbench: the trial's sensing
    (:class:`SensingConfig`) and the ground truth's scoreboard (``bench.truth.NoiseConfig``)
    both derive from it.

    Args:
        com: COM position [m] (each of x, y, z).
        com_vel: COM velocity [m/s].
        angular_momentum: Centroidal angular momentum [kg m^2/s].
        cop: Centre of pressure [m] (x, y; nothing when the COP is unknown).

    Raises:
        ConfigError: a level that is not a finite number >= 0 (``<prefix>.<field>: ...``).
    """

    com: float = 0.0
    com_vel: float = 0.0
    angular_momentum: float = 0.0
    cop: float = 0.0

    #: Prefix of the error messages (the field's name in its configuration).
    PREFIX: ClassVar[str] = "noise"
    LEVELS: ClassVar[tuple[tuple[str, str], ...]] = (
        ("com", "m"),
        ("com_vel", "m/s"),
        ("angular_momentum", "kg m^2/s"),
        ("cop", "m"),
    )

    def __post_init__(self) -> None:
        for name, unit in self.LEVELS:
            object.__setattr__(self, name, _level(self.PREFIX, name, getattr(self, name), unit))

    @property
    def active(self) -> bool:
        """Any level above zero."""
        return any(getattr(self, k) > 0.0 for k, _ in self.LEVELS)

    @property
    def centroidal(self) -> bool:
        """Any of the four centroidal levels above zero."""
        return any(getattr(self, k) > 0.0 for k, _ in CentroidalNoise.LEVELS)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dataclasses.asdict(self)

    def apply(self, state: CentroidalState, rng: np.random.Generator) -> CentroidalState:
        """``state`` with this noise from ``rng`` (11 draws: COM 3, velocity 3, L 3, COP 2).

        The noisy state is built on the trusted path (its arrays are new or the immutable
        state's own); it is still checked as a new state is (finite, COM above the ground).

        Raises:
            InvalidState: the noisy state does not validate (e.g. the COM below the ground).
        """
        z = rng.standard_normal(11)
        cop = None
        if state.cop is not None:
            cop = state.cop + self.cop * z[9:11]
        return CentroidalState.trusted(
            mass=state.mass,
            com=state.com + self.com * z[0:3],
            com_vel=state.com_vel + self.com_vel * z[3:6],
            angular_momentum=state.angular_momentum + self.angular_momentum * z[6:9],
            inertia=state.inertia,
            support_polygon=state.support_polygon,
            cop=cop,
            gravity=state.gravity,
            ground_point=state.ground_point,
            ground_normal=state.ground_normal,
            time=state.time,
        )


@dataclass(frozen=True)
class SensingConfig(CentroidalNoise):
    """What the controller and the estimators see (see the module docstring).

    Args:
        com: COM noise [m].
        com_vel: COM velocity noise [m/s].
        angular_momentum: Angular momentum noise [kg m^2/s].
        cop: COP noise [m].
        qpos: Joint position noise [rad] (hinge and slide joints).
        qvel: Joint velocity noise [rad/s].
        delay: State delay [s], >= 0; a whole number of control periods (checked when the
            trial's timestep is known: :meth:`delay_ticks`).

    Raises:
        ConfigError: a negative or non-finite level or delay (``state_noise.<key>`` /
            ``state_delay`` named).
    """

    qpos: float = 0.0
    qvel: float = 0.0
    delay: float = 0.0

    PREFIX: ClassVar[str] = "state_noise"
    LEVELS: ClassVar[tuple[tuple[str, str], ...]] = (
        *CentroidalNoise.LEVELS,
        ("qpos", "rad"),
        ("qvel", "rad/s"),
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            delay = float(self.delay)
        except (TypeError, ValueError):
            raise ConfigError(
                f"state_delay: expected a number of milliseconds, got {self.delay!r}"
            ) from None
        if not math.isfinite(delay) or delay < 0.0 or delay > 1.0:
            raise ConfigError(
                f"state_delay: must be a number in [0, 1000] ms, got {delay * 1e3:g} ms"
            )
        object.__setattr__(self, "delay", delay)

    @property
    def on(self) -> bool:
        """Anything set (a delay or any noise): the trial then senses through a :class:`Sensor`."""
        return self.delay > 0.0 or self.active

    @property
    def shadow(self) -> bool:
        """Whether the controller needs a shadow ``MjData`` (a delay or joint noise)."""
        return self.delay > 0.0 or self.qpos > 0.0 or self.qvel > 0.0

    def delay_ticks(self, control_dt: float) -> int:
        """The delay in control ticks of ``control_dt`` [s].

        Raises:
            ConfigError: the delay is not a whole number of control periods (names the period).
        """
        n = self.delay / control_dt
        ticks = round(n)
        if abs(n - ticks) > 1e-6:
            raise ConfigError(
                f"state_delay: {self.delay * 1e3:g} ms is not a whole number of control periods "
                f"of {control_dt * 1e3:g} ms; valid: multiples of {control_dt * 1e3:g} ms"
            )
        return int(ticks)

    def noise_spec(self) -> str:
        """The ``--state-noise`` text of these levels (``"none"`` when all are zero)."""
        items = NOISE_KEYS.items()
        parts = [f"{k}={getattr(self, f):g}" for k, (f, _) in items if getattr(self, f)]
        return ",".join(parts) or "none"

    @classmethod
    def from_options(cls, delay_ms: Any = None, noise: Any = None) -> SensingConfig:
        """From the CLI's ``--state-delay MS`` and ``--state-noise KEY=STD,...`` (None: unset).

        Raises:
            ConfigError: a malformed value (one line naming the option and the valid form).
        """
        levels = parse_state_noise(noise) if isinstance(noise, str) else dict(noise or {})
        if delay_ms is None:
            delay = 0.0
        else:
            try:
                delay = float(delay_ms) * 1e-3
            except (TypeError, ValueError):
                raise ConfigError(
                    f"--state-delay: expected a number of milliseconds >= 0, got {delay_ms!r}"
                ) from None
            if not math.isfinite(delay) or delay < 0.0:
                raise ConfigError(
                    f"--state-delay: expected a number of milliseconds >= 0, got {delay_ms!r}"
                )
        return cls(delay=delay, **levels)


def parse_state_noise(text: str) -> dict[str, float]:
    """Parse ``--state-noise``: ``com=0.005,com_vel=0.02,angmom=1,cop=0.002,qpos=0.001,qvel=0.05``.

    Returns:
        Field name -> standard deviation (SI), for the keys given (``none`` or "": none).

    Raises:
        ConfigError: an unknown key, a missing ``=``, a repeated key or a bad number.
    """
    s = str(text).strip()
    out: dict[str, float] = {}
    if s.lower() in ("", "none", "0"):
        return out
    for item in (p.strip() for p in s.split(",")):
        if not item:
            continue
        key, sep, val = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in NOISE_KEYS:
            what = f"unknown quantity {key!r}" if sep else f"malformed item {item!r}"
            raise ConfigError(f"--state-noise: {what}; {_NOISE_HINT}")
        name, unit = NOISE_KEYS[key]
        if name in out:
            raise ConfigError(f"--state-noise: {key} given twice in {text!r}; {_NOISE_HINT}")
        try:
            x = float(val)
        except ValueError:
            raise ConfigError(
                f"--state-noise: {key}: expected a standard deviation in [{unit}], got {val!r}"
            ) from None
        if not math.isfinite(x) or x < 0.0:
            raise ConfigError(
                f"--state-noise: {key}: must be a finite number >= 0 [{unit}], got {val!r}"
            )
        out[name] = x
    return out


class Sensor:
    """The sensed view of one trial's robot, tick by tick (see the module docstring).

    Args:
        robot: The trial's ``models.Robot`` (its model is the one simulated).
        cfg: What to sense.
        control_dt: Control period [s] (the delay is a whole number of them).
        seed: The trial's seed (the noise stream is ``default_rng([seed, STREAM])``).
        names: The estimators to evaluate on the sensed state (name -> estimator).

    Raises:
        ConfigError: a delay that is not a whole number of control periods.

    Attributes:
        seen: The sensed state of the last tick (None: it could not be built).
        ticks: Ticks sensed so far.
    """

    def __init__(
        self,
        robot: Any,
        cfg: SensingConfig,
        control_dt: float,
        seed: int,
        names: Mapping[str, Any],
    ) -> None:
        m: mujoco.MjModel = robot.model
        self.m = m
        self.cfg = cfg
        self.delay = cfg.delay_ticks(control_dt)  # [ticks]
        self.estimators = dict(names)
        self.rng = np.random.default_rng([int(seed), STREAM])
        joint = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        jnts = [j for j in range(m.njnt) if int(m.jnt_type[j]) in joint]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jnts], dtype=np.intp)  # (nj,)
        self.dadr = np.array([m.jnt_dofadr[j] for j in jnts], dtype=np.intp)  # (nj,)
        self.shadow: mujoco.MjData | None = None
        self.extractor: StateExtractor | None = None
        n = self.delay + 1  # ring of the last D + 1 measurements
        if cfg.shadow:
            self.shadow = mujoco.MjData(m)
            self.extractor = StateExtractor(robot)
            self._qpos = np.zeros((n, m.nq))
            self._qvel = np.zeros((n, m.nv))
            self._act = np.zeros((n, m.na))
            self._qfrc = np.zeros((n, m.nv))
            self._time = np.zeros(n)
        self.seen: CentroidalState | None = None
        self.ticks = 0

    def sense(
        self, data: mujoco.MjData, state: CentroidalState | None
    ) -> tuple[mujoco.MjData, CentroidalState | None, dict[str, BalancePoint]]:
        """One tick (after ``mj_step1``): ``(data to hand the controller, sensed state, points)``.

        Args:
            data: The real simulation (read, never written).
            state: The true state the harness extracted from ``data`` this tick (None: none).

        Returns:
            The controller's ``MjData`` (the shadow, or ``data`` itself without a delay and
            joint noise), the sensed state (None when it cannot be built) and every estimator's
            point on it.
        """
        cfg = self.cfg
        if cfg.active:  # the same draws every tick, whichever levels are zero
            zq = self.rng.standard_normal(len(self.qadr))
            zv = self.rng.standard_normal(len(self.dadr))
        view = data
        seen = state
        if self.shadow is not None and self.extractor is not None:
            view = self.shadow
            i = self.ticks % (self.delay + 1)
            self._qpos[i] = data.qpos
            self._qvel[i] = data.qvel
            self._act[i] = data.act
            self._qfrc[i] = data.qfrc_constraint  # the COP's forces (mj_step1 keeps them)
            self._time[i] = data.time
            j = (self.ticks - self.delay) % (self.delay + 1) if self.ticks >= self.delay else 0
            sh = self.shadow
            sh.time = data.time  # the controller's clock is the real one
            sh.qpos[:] = self._qpos[j]
            sh.qvel[:] = self._qvel[j]
            sh.act[:] = self._act[j]
            if cfg.qpos > 0.0:
                sh.qpos[self.qadr] += cfg.qpos * zq
            if cfg.qvel > 0.0:
                sh.qvel[self.dadr] += cfg.qvel * zv
            mujoco.mj_fwdPosition(self.m, sh)
            mujoco.mj_fwdVelocity(self.m, sh)
            sh.qfrc_constraint[:] = self._qfrc[j]
            try:
                self.extractor.update(sh)
                seen = self.extractor.state(float(self._time[j]))
            except Exception:  # e.g. the COM at the floor: no state, as the harness's own
                seen = None
        self.ticks += 1
        if seen is not None and cfg.centroidal:
            try:
                seen = cfg.apply(seen, self.rng)
            except Exception:  # e.g. a noisy COM under the floor: no state this tick
                seen = None
        elif cfg.active:
            self.rng.standard_normal(11)  # keep the stream in step
        self.seen = seen
        points = {} if seen is None else estimators.evaluate(self.estimators, seen)
        return view, seen, points
