r"""The first task of every state: the no-stepping counterfactual and the decision states.

:func:`prelude` runs the state's trial again with stepping off (same robot, stance, seed, push;
recorded), which gives at once

- the **label**: recovered (at rest) without a step means no step was needed; fell or
  unsettled means one was; diverged or error leaves it unknown;
- every estimator's **first step call** after the push start on that trajectory (the calls the
  estimators make on the state nobody has stepped from yet);
- at each **decision time** (push end + delay, on the trial clock): the state the forced-step
  rollouts branch from. A rollout is the same trial with the ground-truth mode of the
  controller (``ControllerConfig.forced_*``): before its forced lift-off it takes no step, and
  the controller's stepping flag changes nothing else, so up to the decision time it runs
  exactly this trajectory. The feet, the ICP and every estimator's point are read there (the
  recorded series; the original sweep trial's own series is the same up to its first trigger);
- with **state noise**, every estimator again on the replayed states (``qpos``/``qvel`` of the
  recorded ticks through ``mj_forward`` and the harness's extractor; the recorded COP, since
  ``mj_forward`` without the controls does not reproduce the contact forces) with seeded
  Gaussian noise added to what they see: COM position and velocity, centroidal angular
  momentum, COP (the support polygon is left exact).

The seeds of the region search and the LIPM's own one-step region come from the ICP
:math:`\xi` at the decision time: holding the COP at the stance edge p toward it for the swing
time T, :math:`\xi_{td} = p + (\xi - p) e^{\omega T}`; the swing time follows the reference
planner's law :math:`T = T_{nom} (a + (1 - a) \min(d / l, 1))` (``controllers.planner``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

import estimators
import models
from estimators import CentroidalState
from estimators.errors import ConfigError
from models.state import StateExtractor

from ..config import TrialConfig
from ..scoring import first_step_call, tick_at
from ..sensing import CentroidalNoise
from ..trial import Series, run_trial
from .geometry import Foothold, convex_hull, lipm_capturable

__all__ = ["FEET", "NoiseConfig", "SwingLaw", "noise_rng", "prelude", "replay", "seed_targets"]

FEET = ("left", "right")


@dataclass(frozen=True)
class NoiseConfig(CentroidalNoise):
    """Seeded Gaussian noise on what the estimators see (standard deviations per axis, SI).

    The levels and their draws are :class:`bench.sensing.CentroidalNoise`'s (one
    implementation of state noise for the trials' sensing and this scoreboard).

    Args:
        com: COM position [m] (each of x, y, z).
        com_vel: COM velocity [m/s].
        angular_momentum: Centroidal angular momentum [kg m^2/s].
        cop: Centre of pressure [m] (x, y; nothing when the COP is unknown).
        seed: Seed; each state draws from ``default_rng([seed, trial id])``, each tick anew
            (white noise).
    """

    seed: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"noise.seed: expected an integer >= 0, got {self.seed!r}")


def noise_rng(noise: NoiseConfig, trial_id: str) -> np.random.Generator:
    """The state's noise generator: seeded by the noise seed and the trial id."""
    return np.random.default_rng([noise.seed, int(trial_id[:8], 16), int(trial_id[8:16], 16)])


@dataclass(frozen=True)
class SwingLaw:
    """The reference planner's swing time: ``nominal (a + (1 - a) min(d / max_step, 1))`` [s]."""

    nominal: float
    min_ratio: float
    max_step: float

    def __call__(self, d: Any) -> Any:
        """Swing time [s] of a step of the swing sole centre over ``d`` [m] (array-like)."""
        a = self.min_ratio
        return self.nominal * (a + (1.0 - a) * np.minimum(np.asarray(d, float) / self.max_step, 1))

    @classmethod
    def of(cls, cfg: TrialConfig, height: float, g: float) -> SwingLaw:
        """The law of ``cfg``'s controller settings at COM height ``height`` [m]."""
        c = cfg.controller
        ratio = float(getattr(c, "swing_time_ratio", 1.03))  # the planner's nominal, in sqrt(h/g)
        nominal = c.swing_time if c.swing_time is not None else ratio * math.sqrt(height / g)
        max_step = c.max_step if c.max_step is not None else 0.52 * height
        return cls(float(nominal), float(c.swing_time_min_ratio), float(max_step))


class _Replayer:
    """States of recorded ticks again: ``qpos``/``qvel`` through ``mj_forward``, the extractor."""

    def __init__(self, cfg: TrialConfig) -> None:
        self.robot = models.load(cfg.model)
        m = self.robot.model
        if cfg.timestep is not None:
            m.opt.timestep = cfg.timestep
        self.m = m
        self.d = mujoco.MjData(m)
        self.ex = StateExtractor(self.robot)
        self.est = {n: estimators.get(n) for n in estimators.available()}

    def state(self, s: Series, i: int) -> CentroidalState:
        """The centroidal state at tick ``i`` with its recorded COP."""
        assert s.qpos is not None and s.qvel is not None
        d = self.d
        d.qpos[:] = s.qpos[i]
        d.qvel[:] = s.qvel[i]
        d.time = 1e3 + float(s.t[i])  # no after-step cache can match
        mujoco.mj_forward(self.m, d)
        st = self.ex.extract(d)
        cop = s.cop[i]
        return dataclasses.replace(st, cop=cop.copy() if np.all(np.isfinite(cop)) else None)

    def touching(self) -> np.ndarray:
        """(2,) left, right touch the floor at the last replayed tick."""
        ct = self.ex.contacts
        return np.array([bool(ct.touching[ct.feet.index(f)]) for f in FEET])

    def corners(self) -> np.ndarray:
        """(2, 4, 2) sole corners (left, right) at the last replayed tick."""
        feet = list(self.ex.feet)
        c = self.ex.foot_corners()
        return np.stack([c[feet.index(f), :, :2] for f in FEET])


def replay(cfg: TrialConfig, s: Series, ticks: list[int]) -> list[CentroidalState]:
    """The centroidal states of ``ticks`` of a recorded series (recorded COP), for checks."""
    r = _Replayer(cfg)
    return [r.state(s, i) for i in ticks]


def seed_targets(
    fh: Foothold, icp: np.ndarray, omega: float, law: SwingLaw, fallback_dir: np.ndarray
) -> tuple[list[np.ndarray], float]:
    """Seed candidates for ``fh``'s search, best first, and the LIPM's least distance [m].

    Along the direction e from the stance sole centre s to the ICP: the LIPM's least distance
    ``d_min`` puts the new sole's far edge at the ICP at touchdown; the candidates are the
    middle of ``[d_min, reach]`` along e and the step in place (in place first when the LIPM
    says it captures), then a quarter and three quarters of the way, and the middle rotated by
    +-25 deg.
    """
    s = fh.stance_centre
    v = np.asarray(icp, float)[:2] - s
    dist = float(np.hypot(*v))
    e = v / dist if dist > 1e-6 else np.asarray(fallback_dir, float)[:2]
    e = e / float(np.hypot(*e))
    hull = convex_hull(fh.stance_corners)
    r = _reach_in(hull, s, e)
    a_e = float(np.max(fh.swing_offsets @ e))
    d = dist
    for _ in range(4):  # the swing time depends on the step's length: fixed point
        t = float(law(np.hypot(*(s + d * e - fh.swing_centre))))
        d_td = dist if dist <= r else r + (dist - r) * math.exp(omega * t)
        d = max(d_td - a_e, 0.0)
    lo = min(d, 0.9 * fh.reach)
    span = fh.reach - lo
    here = fh.swing_centre.copy()
    first = [s + (lo + 0.5 * span) * e, here]
    if lipm_capturable(fh, here[None, :], icp, omega, law)[0]:
        first = first[::-1]
    out = first + [s + (lo + f * span) * e for f in (0.25, 0.75)]
    mid = lo + 0.5 * span
    for ang in (math.radians(25.0), -math.radians(25.0)):
        c, sn = math.cos(ang), math.sin(ang)
        out.append(s + mid * np.array([c * e[0] - sn * e[1], sn * e[0] + c * e[1]]))
    return out, d


def _reach_in(hull: np.ndarray, o: np.ndarray, u: np.ndarray) -> float:
    """Distance from ``o`` (inside) along ``u`` to the convex hull's boundary (0 outside)."""
    best = math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        m = np.array([[u[0], a[0] - b[0]], [u[1], a[1] - b[1]]])
        if abs(float(np.linalg.det(m))) < 1e-12:
            continue
        t, lam = np.linalg.solve(m, a - o)
        if t >= -1e-12 and -1e-9 <= lam <= 1 + 1e-9:
            best = min(best, float(t))
    return 0.0 if not math.isfinite(best) else best


def _points(pts: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """BalancePoints as plain dicts: x, y [m], valid, step."""
    return {
        name: {
            "x": float(bp.point[0]),
            "y": float(bp.point[1]),
            "valid": bool(bp.valid),
            "step": bool(bp.step_required),
        }
        for name, bp in pts.items()
    }


def prelude(
    cfg_dict: dict[str, Any],
    delays: list[float],
    horizon: float,
    noise: dict[str, Any],
    reach: float | None,
    reach_ratio: float,
    margin: float,
) -> dict[str, Any]:
    """Run the counterfactual of one state and read its decision states (a picklable task).

    Args:
        cfg_dict: The state's trial (``TrialConfig.to_dict()``).
        delays: Decision delays after the push end [s].
        horizon: Noisy calls are looked for up to this long after the push start [s].
        noise: :class:`NoiseConfig` as a dict.
        reach: Target reach [m]; None: ``reach_ratio`` x the COM height.
        reach_ratio: See ``reach``.
        margin: Sole clearance [m].

    Returns:
        A JSON-ready dict: the counterfactual's outcome and label, every estimator's first call
        (clean, noisy), and per delay the decision state (``decisions``).
    """
    cfg = TrialConfig.from_dict(cfg_dict)
    nz = NoiseConfig(**noise)
    cf = dataclasses.replace(cfg, stepping=False)
    res = run_trial(cf, record=True)
    row = res.row
    out: dict[str, Any] = {
        "nostep_status": row["status"],
        "nostep_message": row["message"],
        "nostep_sim_time_s": row["sim_time_s"],
        "settle_time_s": row["settle_time_s"],
        "push_dv_mps": row["push_dv_mps"],
        "calls": {},
        "noisy_calls": {},
        "decisions": [],
    }
    status = row["status"]
    out["step_needed"] = (
        None if status not in ("recovered", "fell", "unsettled") else status != "recovered"
    )
    s = res.series
    if s is None or len(s.t) == 0 or s.qpos is None:
        out["error"] = f"counterfactual without a series: {row['status']} {row['message']}"
        return out
    p = cfg.push
    t_push, t_end = float(p.start), float(p.start) + (p.duration if p.kind == "force" else 0.0)
    out["push_start_s"], out["push_end_s"] = t_push, t_end
    for name in s.points:
        out["calls"][name] = first_step_call(s.t, s.step_required[name], t_push)
    rep = _Replayer(cfg)
    rng = noise_rng(nz, cfg.trial_id)
    if nz.active:
        i0, i1 = tick_at(s.t, t_push), tick_at(s.t, t_push + horizon)
        first: dict[str, float] = {n: math.nan for n in rep.est}
        for i in range(i0, i1 + 1):
            pts = estimators.evaluate(rep.est, nz.apply(rep.state(s, i), rng))
            for n, bp in pts.items():
                if bp.step_required and math.isnan(first[n]):
                    first[n] = float(s.t[i]) - t_push
            if all(math.isfinite(v) for v in first.values()):
                break
        out["noisy_calls"] = first
    a = math.radians(p.direction)
    push_dir = np.array([math.cos(a), math.sin(a)])
    for delay in delays:
        out["decisions"].append(
            _decision(
                cfg,
                s,
                rep,
                t_end + float(delay),
                float(delay),
                nz,
                rng,
                push_dir,
                reach,
                reach_ratio,
                margin,
            )
        )
    return out


def _decision(
    cfg: TrialConfig,
    s: Series,
    rep: _Replayer,
    t_dec: float,
    delay: float,
    nz: NoiseConfig,
    rng: np.random.Generator,
    push_dir: np.ndarray,
    reach: float | None,
    reach_ratio: float,
    margin: float,
) -> dict[str, Any]:
    """The decision state at ``t_dec`` on the trial clock (see :func:`prelude`)."""
    dec: dict[str, Any] = {"delay_s": delay, "t_s": t_dec}
    if s.t[-1] < t_dec - 1e-9:
        dec["reason"] = (
            f"the no-step trial ended (status at t={float(s.t[-1]):.3f} s) before the decision "
            f"time {t_dec:.3f} s"
        )
        return dec
    i = tick_at(s.t, t_dec)
    dec["t_s"] = float(s.t[i])
    state = rep.state(s, i)
    touching = rep.touching()
    corners = rep.corners()
    h = float(state.height)
    g = float(state.gravity)
    omega = math.sqrt(g / h)
    xi = state.com[:2] + state.com_vel[:2] / omega
    law = SwingLaw.of(cfg, h, g)
    rch = reach if reach is not None else reach_ratio * h
    dec.update(
        com=[float(v) for v in state.com],
        com_vel=[float(v) for v in state.com_vel],
        height=h,
        omega=omega,
        icp=[float(v) for v in xi],
        touching=[bool(v) for v in touching],
        corners=corners.tolist(),
        swing_law=dataclasses.asdict(law),
        reach=rch,
    )
    dec["points"] = {
        n: {
            "x": float(s.points[n][i, 0]),
            "y": float(s.points[n][i, 1]),
            "valid": bool(s.valid[n][i]),
            "step": bool(s.step_required[n][i]),
        }
        for n in s.points
    }
    if nz.active:
        dec["noisy_points"] = _points(estimators.evaluate(rep.est, nz.apply(state, rng)))
    footholds, seeds, lipm_min = {}, {}, {}
    down = models.STANCES[cfg.stance].support  # the controller's stance (not the contacts)
    for k, foot in enumerate(FEET):
        other = 1 - k
        if not down[other]:
            continue  # the stance foot is not down: this foot cannot lift
        fh = Foothold(foot, corners[other], corners[k], rch, margin)
        footholds[foot] = fh.to_dict()
        cands, dmin = seed_targets(fh, xi, omega, law, push_dir)
        seeds[foot] = [c.tolist() for c in cands]
        lipm_min[foot] = dmin
    dec["footholds"], dec["seeds"], dec["lipm_min_distance"] = footholds, seeds, lipm_min
    if not footholds:
        dec["reason"] = "no foot can lift at the decision time (neither stance foot is down)"
    return dec
