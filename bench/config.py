"""Configuration of trials and sweeps: frozen dataclasses with defaults, validated on creation.

The CLI fills these; every run records the full configuration (``run.json``). Every field has a
unit in brackets. A bad field raises :class:`estimators.errors.ConfigError` whose one-line message
names the field, the value and the valid options.

Conventions (``shared/reference/background.md``):

- push direction in degrees in the horizontal plane, 0 = +x (forward), 90 = +y (left);
- a push is either a force held for a duration [s] through ``xfrc_applied`` at a named body's
  centre of mass (default: the pelvis), or an instantaneous change of the pelvis free-joint linear
  velocity [m/s]; every push is recorded both as an impulse [N s] and as the COM velocity change
  it implies (impulse / total mass);
- a force push's magnitude is given in [N] (``magnitude_unit="N"``) or as the COM velocity change
  it implies in [m/s] (``magnitude_unit="m/s"``: the force is ``magnitude * mass / duration``), so
  that one grid serves robots of any mass; the embedded default sweep is stated in [m/s].

Time in a trial: the robot first settles under its controller from the stance's keyframe until it
is at rest (:data:`bench.scoring.REST_HOLD`, at most ``settle_max``); the trial clock starts
there (t = 0), the seeded perturbation is applied, and the push starts ``push.start`` later.
``duration`` is the maximum time on that clock; the trial stops earlier once decided (at rest
after the push, or fallen). Its default, push start + :data:`MAX_TIME_AFTER_PUSH`, leaves room
for three steps (each about trigger + swing + double support = 0.02 + 0.35 + 0.1 s on atlas,
less on smaller robots: 1.4 s), the COM velocity's decay after the last touchdown (the momentum
loop's gain 5 1/s brings 0.3 m/s under 0.05 m/s in about 0.4 s, v_des saturated at 0.3 m/s
recentring over a stepped polygon up to about 0.6 s more), and the 0.5 s rest hold: about 3 s,
plus a margin for slow settling, so a robot that recovers is not cut off as ``unsettled``.

A second push (:class:`Push2Config`, ``TrialConfig.push2``) is timed to the first push's end or
to the first foot lift-off after the first push's start (read by the harness from the contacts);
the trial is at rest only after both, and its default duration runs from the second push's
earliest start. What the controller and the estimators see (``TrialConfig.sensing``,
:class:`bench.sensing.SensingConfig`) is the true state now by default, or the state of a delay
ago with seeded noise; the trial is scored on the true state either way.

Why the pelvis is the default push body: it is the floating base and sits close to the whole-body
COM on the humanoids here, so a push there goes mostly into linear momentum (what every estimator
compared here models) and little into angular momentum; it is also the body the velocity push
acts on (the free joint) and the body the source paper pushes, so force and velocity pushes and
the paper's Figs. 7-8 share one point of application. ``--push-body torso`` gives the IHMC-style
chest push.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import controllers
import estimators
import models
from controllers import ControllerConfig
from estimators.errors import ConfigError

from . import plugins
from .sensing import SensingConfig

__all__ = [
    "LATER_FIELDS",
    "MAGNITUDE_UNITS",
    "MAX_DV",
    "MAX_TIME_AFTER_PUSH",
    "PUSH2_TRIGGERS",
    "PUSH_KINDS",
    "SIM_FIELDS",
    "Push2Config",
    "PushConfig",
    "SensingConfig",
    "SweepConfig",
    "TrialConfig",
    "available_controllers",
    "available_estimators",
    "available_models",
    "available_policies",
    "available_stances",
    "make_trial",
    "parse_directions",
    "parse_grid",
    "parse_push2",
    "parse_seeds",
]

PUSH_KINDS = ("force", "velocity")
#: What a second push is timed after (:class:`Push2Config`).
PUSH2_TRIGGERS = ("push", "liftoff")
#: Units of a push magnitude: a force [N], or the COM velocity change [m/s] (force or velocity).
MAGNITUDE_UNITS = ("N", "m/s")
_UNIT_ALIASES = {"n": "N", "m/s": "m/s", "mps": "m/s"}
MAX_DV = 10.0  # [m/s] a larger COM velocity change is certainly a unit mistake (N given as m/s)
#: Default maximum trial time after the push start [s] (see the module docstring for why).
MAX_TIME_AFTER_PUSH = 4.0
SETTLE_MAX = 3.0  # [s] default cap on the settling before the push
MAX_GRID = 100_000  # more values than this in one grid axis is certainly a typo
#: Scalar settings a :class:`SweepConfig` shares with every one of its :class:`TrialConfig`\ s
#: (same names in both, and as ``bench run``/``bench trial`` option destinations).
SIM_FIELDS = (
    "timestep",
    "control_rate",
    "duration",
    "settle_max",
    "perturbation",
    "fall_height",
    "controller",
    "controller_name",
    "plugins",
    "hold_upper_body",
    "feet",
    "base",
    "push2",
    "sensing",
    "slope",
    "slope_direction",
)
#: Fields added to :class:`TrialConfig` (and :class:`SweepConfig`) after ids and run.json files
#: were first written, with their defaults: left out of :attr:`TrialConfig.trial_id` while at
#: their default, so that a trial without them keeps its id, and a run.json without them reads
#: as one with the defaults (a sweep resumes into its rows).
LATER_FIELDS: dict[str, Any] = {
    "push2": None,
    "sensing": SensingConfig().to_dict(),
    "slope": 0.0,
    "slope_direction": 0.0,
}
#: Fields of the trial that the controller's own settings mirror (set once, at the top).
_MIRRORED = ("estimator", "policy", "stepping", "hold_upper_body")


# -- registries (the single sources: estimators, models, stances, policies, controllers) ---------
def available_estimators() -> list[str]:
    """Names of the registered estimators (``estimators.available()``)."""
    return list(estimators.available())


def available_models() -> list[str]:
    """Names of the registered robot models (``models.available()``)."""
    return list(models.available())


def available_policies() -> list[str]:
    """Balance policies of the reference controller (``controllers.POLICIES``)."""
    return list(controllers.POLICIES)


def available_stances() -> list[str]:
    """Initial stances (``models.STANCES``)."""
    return list(models.STANCES)


def available_controllers() -> list[str]:
    """Registered controller factories (``controllers.CONTROLLERS``)."""
    return list(controllers.CONTROLLERS)


def _choice(field_name: str, value: Any, options: Sequence[str]) -> str:
    key = str(value).strip().lower()
    if key not in options:
        raise ConfigError(
            f"{field_name}: unknown value {value!r}; valid options: {', '.join(options)}"
        )
    return key


def _model(field_name: str, value: Any) -> str:
    name = str(value).strip()
    names = available_models()
    if name in names:
        return name
    if name.endswith(".xml") and Path(name).is_file():
        return str(Path(name).resolve())
    shown = ", ".join(names) if names else "(no registered models)"
    raise ConfigError(
        f"{field_name}: unknown model {value!r}; valid options: {shown}, or the path of an "
        "existing MJCF file (*.xml)"
    )


def _positive(field_name: str, value: Any, unit: str, allow_zero: bool = False) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{field_name}: expected a number in [{unit}], got {value!r}") from None
    if not math.isfinite(val) or val < 0.0 or (val == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{field_name}: must be a finite number {bound} [{unit}], got {value!r}")
    return val


def _magnitude_unit(kind: str, value: Any) -> str:
    """The unit of a push magnitude (None: N for force, m/s for velocity pushes)."""
    if value is None:
        return "N" if kind == "force" else "m/s"
    unit = _UNIT_ALIASES.get(str(value).strip().lower(), "")
    valid = MAGNITUDE_UNITS if kind == "force" else ("m/s",)
    if unit not in valid:
        raise ConfigError(
            f"magnitude_unit: unknown value {value!r} for a {kind} push; valid options: "
            f"{', '.join(valid)} (mps = m/s)"
        )
    return unit


def _optional_positive(field_name: str, value: Any, unit: str) -> float | None:
    return None if value is None else _positive(field_name, value, unit)


def _controller_name(value: Any) -> str:
    spec = str(value or "").strip() or "balance"
    if ":" in spec:
        mod, _, func = spec.partition(":")
        if not mod or not func.isidentifier():
            raise ConfigError(
                f"controller_name: expected a registered controller "
                f"({', '.join(available_controllers())}) or 'module:function', got {value!r}"
            )
        return spec
    return _choice("controller_name", spec, available_controllers())


def _slope(field_name: str, value: Any, lo: float, hi: float, closed_hi: bool) -> float:
    """A slope angle [deg] in ``[lo, hi]`` (``[lo, hi)`` unless ``closed_hi``)."""
    shown = f"[{lo:g}, {hi:g}{']' if closed_hi else ')'} deg"
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{field_name}: expected a number in {shown}, got {value!r}") from None
    if not (math.isfinite(val) and lo <= val and (val <= hi if closed_hi else val < hi)):
        raise ConfigError(f"{field_name}: must be in {shown}, got {value!r}")
    return val


def _feet(value: Any) -> tuple[str, str] | None:
    if value is None:
        return None
    names = [str(n).strip() for n in (value.split(",") if isinstance(value, str) else value)]
    if len(names) != 2 or not all(names):
        raise ConfigError(f"feet: expected LEFT,RIGHT (two body names), got {value!r}")
    return (names[0], names[1])


def _base(value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"base: expected a body name, got {value!r}")
    return value.strip()


def _plugins(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v for v in value.split(",") if v.strip()]
    mods = tuple(dict.fromkeys(str(v).strip() for v in (value or ())))
    plugins.load(mods)
    return mods


def _sensing(value: Any) -> SensingConfig:
    if isinstance(value, SensingConfig):
        return value
    if isinstance(value, dict):
        names = [f.name for f in dataclasses.fields(SensingConfig)]
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ConfigError(
                f"sensing.{unknown[0]}: unknown setting; valid: "
                + ", ".join(f"sensing.{n}" for n in names)
            )
        return SensingConfig(**value)
    raise ConfigError(f"sensing: expected a SensingConfig, got {type(value).__name__}")


def _controller_config(value: Any) -> ControllerConfig:
    if isinstance(value, ControllerConfig):
        return value
    if isinstance(value, dict):
        return controller_config_from_dict(value)
    raise ConfigError(f"controller: expected a ControllerConfig, got {type(value).__name__}")


def controller_config_from_dict(d: dict[str, Any]) -> ControllerConfig:
    """A :class:`ControllerConfig` from a plain dict (unknown keys named with the valid ones).

    Raises:
        ConfigError: an unknown key or a bad value.
    """
    names = [f.name for f in dataclasses.fields(ControllerConfig)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ConfigError(
            f"controller.{unknown[0]}: unknown setting; valid: "
            + ", ".join(f"controller.{n}" for n in names)
        )
    return ControllerConfig(**d)


# -- grid parsing ----------------------------------------------------------------------------------
def parse_grid(field_name: str, text: str | Iterable[float], unit: str) -> tuple[float, ...]:
    """Parse a magnitude grid: ``start:stop:step`` (stop inclusive) or a comma list.

    Args:
        field_name: Name used in error messages (e.g. ``"--magnitudes"``).
        text: ``"50:500:50"``, ``"100,200"``, ``"300"``, or an iterable of numbers.
        unit: Unit shown in error messages.

    Returns:
        The strictly positive values in the given order (duplicates removed).

    Raises:
        ConfigError: malformed text, a non-positive value, or an empty/huge grid.

    """
    hint = "expected start:stop:step (stop inclusive) or a comma list of positive numbers"
    if not isinstance(text, str):
        values = [_positive(field_name, v, unit) for v in text]
    elif ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ConfigError(f"{field_name}: malformed grid {text!r}; {hint}")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"{field_name}: malformed grid {text!r}; {hint}") from None
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise ConfigError(f"{field_name}: malformed grid {text!r}; {hint}")
        if step <= 0.0:
            raise ConfigError(f"{field_name}: step must be > 0, got {text!r}; {hint}")
        if start <= 0.0:
            raise ConfigError(f"{field_name}: values must be > 0 [{unit}], got start {start:g}")
        if stop < start:
            raise ConfigError(f"{field_name}: stop {stop:g} is below start {start:g} in {text!r}")
        n = math.floor((stop - start) / step + 1e-9) + 1
        if n > MAX_GRID:
            raise ConfigError(f"{field_name}: {n} values in {text!r}; at most {MAX_GRID}")
        values = [round(start + i * step, 12) for i in range(n)]
    else:
        items = [s.strip() for s in text.split(",") if s.strip()]
        if not items:
            raise ConfigError(f"{field_name}: empty grid {text!r}; {hint}")
        values = []
        for item in items:
            try:
                val = float(item)
            except ValueError:
                raise ConfigError(
                    f"{field_name}: malformed value {item!r} in {text!r}; {hint}"
                ) from None
            values.append(_positive(field_name, val, unit))
    if not values:
        raise ConfigError(f"{field_name}: empty grid; {hint}")
    return tuple(dict.fromkeys(float(v) for v in values))


def parse_directions(text: str | Iterable[float]) -> tuple[float, ...]:
    """Parse push directions [deg]: an integer N (N directions evenly spaced from 0) or a list.

    ``"16"`` gives 0, 22.5, ..., 337.5; ``"0,45,90"`` gives those angles; a single angle is
    written with a trailing comma (``"90,"``) or as a non-integer (``"22.5"``). Angles are
    wrapped to [0, 360).

    Raises:
        ConfigError: malformed text, N < 1, or a non-finite angle.

    """
    hint = "expected a count N (e.g. 16) or a comma list of angles in [deg] (e.g. 0,45,90 or 90,)"
    raw: list[Any]
    if isinstance(text, int) and not isinstance(text, bool):  # a count, as in a TOML file
        text = str(text)
    if not isinstance(text, str):
        raw = list(text)
    else:
        s = text.strip()
        if s and "," not in s and s.lstrip("+").isdigit():
            n = int(s)
            if n < 1 or n > 3600:
                raise ConfigError(f"--directions: count must be 1..3600, got {n}; {hint}")
            return tuple(round(360.0 * i / n, 9) for i in range(n))
        raw = [p.strip() for p in s.split(",") if p.strip()]
        if not raw:
            raise ConfigError(f"--directions: empty value {text!r}; {hint}")
    out = []
    for item in raw:
        try:
            val = float(item)
        except (TypeError, ValueError):
            raise ConfigError(f"--directions: malformed angle {item!r}; {hint}") from None
        if not math.isfinite(val):
            raise ConfigError(f"--directions: malformed angle {item!r}; {hint}")
        out.append(round(val % 360.0, 9))
    return tuple(dict.fromkeys(out))


_PUSH2_KEYS = ("after", "delay", "magnitude", "direction", "kind", "duration", "body", "unit")


def parse_push2(text: Any, defaults: dict[str, Any] | None = None) -> Push2Config | None:
    """Parse ``--push2``: ``after=push|liftoff,delay=S,magnitude=M,direction=DEG[,...]``.

    Optional keys: ``kind=force|velocity``, ``duration=S``, ``body=NAME``, ``unit=N|mps``.

    Args:
        text: The option's text, ``none`` / "" / None (no second push), a :class:`Push2Config`,
            or its dict (a ``run.json``).
        defaults: Values for the keys not given (the CLI passes the first push's kind, unit
            and duration), in :class:`Push2Config`'s field names.

    Raises:
        ConfigError: an unknown or repeated key, a missing ``=`` or a bad value.
    """
    if text is None or isinstance(text, Push2Config):
        return text
    if isinstance(text, dict):
        return Push2Config(**text)
    s = str(text).strip()
    if s.lower() in ("", "none"):
        return None
    hint = (
        "expected KEY=VALUE pairs separated by commas, e.g. "
        "after=liftoff,delay=0.1,magnitude=0.4,direction=90, with keys "
        + ", ".join(_PUSH2_KEYS)
        + " (after: push | liftoff), or none"
    )
    given: dict[str, Any] = {}
    for item in (p.strip() for p in s.split(",")):
        if not item:
            continue
        key, sep, val = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in _PUSH2_KEYS:
            what = f"unknown key {key!r}" if sep else f"malformed item {item!r}"
            raise ConfigError(f"--push2: {what}; {hint}")
        if key in given:
            raise ConfigError(f"--push2: {key} given twice in {text!r}; {hint}")
        given[key] = val.strip()
    if "magnitude" not in given:
        raise ConfigError(f"--push2: magnitude missing in {text!r}; {hint}")
    kwargs = dict(defaults or {})
    for key, val in given.items():
        kwargs["magnitude_unit" if key == "unit" else key] = val
    if "unit" not in given and given.get("kind", kwargs.get("kind")) != (defaults or {}).get(
        "kind", kwargs.get("kind")
    ):
        kwargs.pop("magnitude_unit", None)  # another kind than the first's: its own default
    for key in ("delay", "magnitude", "direction", "duration"):
        if isinstance(kwargs.get(key), str):
            try:
                kwargs[key] = float(kwargs[key])
            except ValueError:
                raise ConfigError(
                    f"--push2: {key}: expected a number, got {kwargs[key]!r}; {hint}"
                ) from None
    return Push2Config(**kwargs)


def parse_seeds(text: str | Iterable[int]) -> tuple[int, ...]:
    """Parse seeds: an integer N (seeds 0..N-1) or a comma list of non-negative integers.

    Raises:
        ConfigError: malformed text or a negative seed.

    """
    hint = "expected a count N (seeds 0..N-1) or a comma list of integers >= 0 (e.g. 3,7,)"
    if isinstance(text, int) and not isinstance(text, bool):  # a count, as in a TOML file
        text = str(text)
    if isinstance(text, str):
        s = text.strip()
        if s and "," not in s:
            if not s.isdigit() or int(s) < 1:
                raise ConfigError(f"--seeds: malformed value {text!r}; {hint}")
            return tuple(range(int(s)))
        items: list[Any] = [p.strip() for p in s.split(",") if p.strip()]
    else:
        items = list(text)
    out = []
    for item in items:
        try:
            val = int(item)
        except (TypeError, ValueError):
            raise ConfigError(f"--seeds: malformed seed {item!r}; {hint}") from None
        if val < 0 or str(val) != str(item).strip().lstrip("+"):
            raise ConfigError(f"--seeds: malformed seed {item!r}; {hint}")
        out.append(val)
    if not out:
        raise ConfigError(f"--seeds: empty value {text!r}; {hint}")
    return tuple(dict.fromkeys(out))


# -- dataclasses -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class PushConfig:
    """One push.

    Args:
        kind: ``"force"`` (a force held ``duration`` [s] at ``body``'s COM through
            ``xfrc_applied``) or ``"velocity"`` (``magnitude`` in [m/s] added instantaneously to
            the pelvis free-joint linear velocity; ``duration`` is ignored and stored as 0).
        direction: Direction in [deg] in the horizontal plane, 0 = +x (forward), 90 = +y (left).
        magnitude: In ``magnitude_unit``; >= 0 (0: no push, a quiet stance).
        duration: Force duration in [s], > 0 for force pushes.
        start: Push start time in [s] after the end of settling (the trial clock's 0), >= 0.
        body: Body the force acts on; None = the model's pelvis. Velocity pushes always act on
            the free joint (the pelvis).
        magnitude_unit: ``"N"`` (force pushes: the force) or ``"m/s"`` (the COM velocity change:
            for a force push the force is ``magnitude * mass / duration``, with the duration the
            simulation applies, so impulse / mass is exactly ``magnitude``); ``"mps"`` is
            accepted for ``"m/s"``. None: ``"N"`` for force, ``"m/s"`` for velocity pushes.

    """

    kind: str = "force"
    direction: float = 0.0
    magnitude: float = 500.0
    duration: float = 0.1
    start: float = 0.3
    body: str | None = None
    magnitude_unit: str | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "kind", _choice("push", self.kind, PUSH_KINDS))
        try:
            direction = float(self.direction)
        except (TypeError, ValueError):
            raise ConfigError(
                f"direction: expected a number in [deg], got {self.direction!r}"
            ) from None
        if not math.isfinite(direction):
            raise ConfigError(f"direction: must be finite [deg], got {self.direction!r}")
        put(self, "direction", round(direction % 360.0, 9))
        put(self, "magnitude_unit", _magnitude_unit(self.kind, self.magnitude_unit))
        unit = str(self.magnitude_unit)
        put(self, "magnitude", _positive("magnitude", self.magnitude, unit, allow_zero=True))
        if unit == "m/s" and self.magnitude > MAX_DV:
            hint = " (a force in N needs magnitude_unit N)" if self.kind == "force" else ""
            raise ConfigError(
                f"magnitude: {self.magnitude:g} m/s is not a plausible COM velocity change "
                f"(at most {MAX_DV:g} m/s){hint}"
            )
        if self.kind == "force":
            put(self, "duration", _positive("push_duration", self.duration, "s"))
        else:
            put(self, "duration", 0.0)
        put(self, "start", _positive("push_start", self.start, "s", allow_zero=True))
        if self.body is not None:
            body = str(self.body).strip()
            put(self, "body", body or None)

    @property
    def unit(self) -> str:
        """Unit of :attr:`magnitude`: ``"N"`` or ``"m/s"`` (:attr:`magnitude_unit`)."""
        return str(self.magnitude_unit)

    @property
    def end(self) -> float:
        """Time the push ends in [s] (= start for a velocity push)."""
        return self.start + self.duration

    @property
    def unit_direction(self) -> np.ndarray:
        """Horizontal unit vector of the push, shape (3,)."""
        a = math.radians(self.direction)
        return np.array([math.cos(a), math.sin(a), 0.0])


@dataclass(frozen=True)
class Push2Config:
    """A second push, timed to a phase of the motion the first push started.

    Args:
        after: What the second push waits for: ``"push"``, the end of the first push (its start
            for a velocity push); ``"liftoff"``, the first foot lift-off at or after the first
            push's start, as the harness sees it in the contacts (a foot that touched the floor
            at the previous control tick touches it no more; never the controller's own
            state). Without a lift-off the second push never comes (the row says so).
        delay: Time in [s] from that event to the second push's start, >= 0 (rounded to the
            physics step; at least the step after the one in which a lift-off was seen).
        kind: ``"force"`` or ``"velocity"``, as :class:`PushConfig`.
        direction: Direction in [deg], 0 = +x, 90 = +y (the world's, not relative to the first).
        magnitude: In ``magnitude_unit``, >= 0 (0: a push of nothing, which changes nothing).
        duration: Force duration in [s].
        body: Body the force acts on; None = the pelvis.
        magnitude_unit: As :class:`PushConfig` (None: N for force, m/s for velocity).

    Raises:
        ConfigError: a bad field, named ``push2.<field>``.
    """

    after: str = "push"
    delay: float = 0.0
    kind: str = "force"
    direction: float = 0.0
    magnitude: float = 0.0
    duration: float = 0.1
    body: str | None = None
    magnitude_unit: str | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "after", _choice("push2.after", self.after, PUSH2_TRIGGERS))
        put(self, "delay", _positive("push2.delay", self.delay, "s", allow_zero=True))
        try:
            p = self.as_push(0.0)
        except ConfigError as exc:  # named as push2's fields
            msg = str(exc)
            for a, b in (("push_duration:", "duration:"), ("push:", "kind:")):
                msg = b + msg[len(a) :] if msg.startswith(a) else msg
            raise ConfigError(f"push2.{msg}") from None
        for name in ("kind", "direction", "magnitude", "duration", "body", "magnitude_unit"):
            put(self, name, getattr(p, name))

    def as_push(self, start: float) -> PushConfig:
        """This push as a :class:`PushConfig` starting at ``start`` [s] on the trial clock."""
        return PushConfig(
            kind=self.kind,
            direction=self.direction,
            magnitude=self.magnitude,
            duration=self.duration,
            start=start,
            body=self.body,
            magnitude_unit=self.magnitude_unit,
        )

    def spec(self) -> str:
        """The ``--push2`` text of this push (:func:`parse_push2` reads it back)."""
        out = (
            f"after={self.after},delay={self.delay:g},magnitude={self.magnitude:g},"
            f"direction={self.direction:g},kind={self.kind},unit={self.magnitude_unit}"
        )
        if self.kind == "force":
            out += f",duration={self.duration:g}"
        return out + (f",body={self.body}" if self.body else "")


@dataclass(frozen=True)
class TrialConfig:
    """Everything that defines one trial; equal configs give identical rows (wall time apart).

    Args:
        model: Registry name or path of an MJCF file.
        stance: ``"double"`` or ``"left"`` (standing on the left foot, keyframe ``stand_left``).
        estimator: Estimator driving the controller (all five are evaluated passively).
        policy: ``"com"`` (COM-based momentum reference) or ``"estimator"`` (driving estimator's
            point as reference, paper Fig. 6b).
        stepping: Whether the controller may step.
        push: The push.
        push2: A second push timed to the first or to the first lift-off after it
            (:class:`Push2Config`); None: none.
        sensing: What the controller and the estimators see: the state of ``delay`` [s] ago
            with seeded noise (:class:`bench.sensing.SensingConfig`; drawn from the trial's
            ``seed``); the default is the true state, now.
        seed: Seed of the initial perturbation (see ``perturbation``) and of the sensing noise.
        timestep: Physics timestep in [s]; None: the model's own (``opt.timestep``), resolved
            when the trial runs (:meth:`resolved`; ``timestep_s`` in the row records it).
        control_rate: Control rate in [Hz]; a control tick holds its torques over
            ``round(1 / (control_rate * timestep))`` physics substeps. None: one tick per
            physics step.
        duration: Maximum simulated time in [s] after settling (the trial clock); the trial
            stops earlier at rest after the push, at a fall or a divergence. None: push start +
            :data:`MAX_TIME_AFTER_PUSH` (see the module docstring).
        settle_max: Largest time in [s] the robot may take to come to rest under its controller
            from the keyframe before the trial clock starts (the rest rule of
            :mod:`bench.scoring`); a robot that does not settle fails the trial with
            ``stop_reason = not_settled``. 0: no settling (the push starts from the keyframe).
        perturbation: Standard deviation in [rad/s] of a random velocity added to every
            actuated joint at t = 0 (the end of settling), drawn from
            ``numpy.random.default_rng(seed)``; 0 disables it (then the seed changes nothing).
            This is the only thing the seed randomises.
        fall_height: A fall is declared when the pelvis height drops below this fraction of its
            keyframe height, or when any geom other than a foot's touches the floor.
        controller: The reference controller's settings (:class:`controllers.ControllerConfig`);
            its ``estimator``, ``policy``, ``stepping``, ``hold_upper_body`` and ``control_dt``
            are set from this trial's fields (one source for each), the rest as given.
        controller_name: A registered controller factory (``controllers.CONTROLLERS``:
            ``balance`` is the reference whole-body QP controller) or ``"module:function"``
            naming a factory ``f(robot, trial_config) -> controllers.Controller``.
        plugins: Modules imported before anything is validated (they may register
            estimators and controllers); see :mod:`bench.plugins`.
        hold_upper_body: Hold back, neck and arms at the keyframe (the source paper's setting).
        slope: Floor slope in [deg], in ``[0, 20]`` (``models.MAX_SLOPE_DEG``); 0 = level. The
            floor is tilted and the keyframes posed on it (feet flat on the slope, pelvis
            upright, COM where it was), then settled under the controller as on level ground.
        slope_direction: Azimuth of the uphill direction in [deg], in ``[0, 360)``, 0 = +x
            (the push direction's convention: a push at ``slope_direction`` is uphill).
        feet: ``(LEFT_BODY, RIGHT_BODY)`` of an MJCF model whose feet the loader does not find
            by name; None: found by the loader.
        base: Floating-base body of an MJCF model when detection fails; None: the only body
            with a free joint.

    """

    model: str = "atlas"
    stance: str = "double"
    estimator: str = "sfpe"
    policy: str = "estimator"
    stepping: bool = True
    push: PushConfig = field(default_factory=PushConfig)
    push2: Push2Config | None = None
    sensing: SensingConfig = field(default_factory=SensingConfig)
    seed: int = 0
    timestep: float | None = None
    control_rate: float | None = None
    duration: float | None = None
    settle_max: float = SETTLE_MAX
    perturbation: float = 0.01
    fall_height: float = 0.6
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    controller_name: str = "balance"
    plugins: tuple[str, ...] = ()
    hold_upper_body: bool = False
    feet: tuple[str, str] | None = None
    base: str | None = None
    slope: float = 0.0
    slope_direction: float = 0.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "plugins", _plugins(self.plugins))  # first: they may register names
        put(self, "model", _model("model", self.model))
        put(self, "slope", _slope("slope", self.slope, 0.0, models.MAX_SLOPE_DEG, True))
        put(self, "slope_direction", _slope("slope_direction", self.slope_direction, 0.0,
                                            360.0, False))  # fmt: skip
        put(self, "feet", _feet(self.feet))
        put(self, "base", _base(self.base))
        put(self, "hold_upper_body", bool(self.hold_upper_body))
        put(self, "controller_name", _controller_name(self.controller_name))
        put(self, "stance", _choice("stance", self.stance, available_stances()))
        put(self, "estimator", _choice("estimator", self.estimator, available_estimators()))
        put(self, "policy", _choice("policy", self.policy, available_policies()))
        put(self, "stepping", bool(self.stepping))
        if isinstance(self.push, dict):
            put(self, "push", PushConfig(**self.push))
        if not isinstance(self.push, PushConfig):
            raise ConfigError(f"push: expected a PushConfig, got {type(self.push).__name__}")
        put(self, "push2", parse_push2(self.push2))
        put(self, "sensing", _sensing(self.sensing))
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int | np.integer)
            or self.seed < 0
        ):
            raise ConfigError(f"seed: expected an integer >= 0, got {self.seed!r}")
        put(self, "seed", int(self.seed))
        put(self, "timestep", _optional_positive("timestep", self.timestep, "s"))
        put(self, "control_rate", _optional_positive("control_rate", self.control_rate, "Hz"))
        duration = self.duration
        if duration is None:
            duration = round(self.push.start + MAX_TIME_AFTER_PUSH, 9)
            if self.push2 is not None:  # as long after the second push's (earliest) start
                p2 = self.push2
                duration = round(self.push.end + p2.delay + p2.duration + MAX_TIME_AFTER_PUSH, 9)
        duration = _positive("duration", duration, "s")
        put(self, "duration", duration)
        put(self, "settle_max", _positive("settle_max", self.settle_max, "s", allow_zero=True))
        put(self, "perturbation", _positive("perturbation", self.perturbation, "rad/s", True))
        put(self, "fall_height", _positive("fall_height", self.fall_height, "1"))
        if self.fall_height >= 1.0:
            raise ConfigError(f"fall_height: must be a fraction in (0, 1), got {self.fall_height}")
        if self.timestep is not None:
            _check_rates(self.timestep, self.control_rate)
        if self.push.start >= duration:
            raise ConfigError(
                f"push_start: {self.push.start:g} s is not before the end of the trial "
                f"(duration {duration:g} s)"
            )
        ctrl = _controller_config(self.controller)
        mirrored = {k: getattr(self, k) for k in _MIRRORED}
        control_dt = None if self.timestep is None else self.substeps * self.timestep
        put(self, "controller", dataclasses.replace(ctrl, **mirrored, control_dt=control_dt))

    @property
    def substeps(self) -> int:
        """Physics steps per control tick (>= 1).

        Raises:
            ConfigError: a control rate with the model's timestep not yet known (use
                :meth:`resolved` first).
        """
        if self.control_rate is None:
            return 1
        if self.timestep is None:
            raise ConfigError(
                "timestep: the model's timestep is not known yet; resolve the trial with "
                "TrialConfig.resolved(model.opt.timestep) first"
            )
        return max(1, round(1.0 / (self.control_rate * self.timestep)))

    def load_robot(self) -> models.Robot:
        """The trial's robot: ``models.load(model, feet=feet, base=base)``, on its floor.

        With ``slope > 0`` the floor is tilted and the keyframes posed on it
        (:func:`models.tilt_floor`).

        Raises:
            ModelError: the model cannot be loaded (one line naming the cause).
        """
        robot = models.load(self.model, feet=self.feet, base=self.base)
        return models.tilt_floor(robot, self.slope, self.slope_direction)

    def resolved(self, model_timestep: float) -> TrialConfig:
        """This trial with its timestep fixed: its own, or ``model_timestep`` [s] when None.

        The resolved trial carries the control period its controller gets
        (``controller.control_dt``); :attr:`trial_id` stays the one of the trial as given.

        Raises:
            ConfigError: the model's timestep is too coarse or slower than the control rate.
        """
        if self.timestep is not None:
            return self
        return dataclasses.replace(self, timestep=float(model_timestep))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (nested push)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialConfig:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["push"] = PushConfig(**d["push"])
        d["plugins"] = tuple(d.get("plugins", ()))
        if d.get("feet") is not None:
            d["feet"] = tuple(d["feet"])
        return cls(**d)

    @property
    def trial_id(self) -> str:
        """Stable 16-hex-digit id: a hash of the canonical JSON of the configuration.

        The fields of :data:`LATER_FIELDS` (added later) count only when they are not at their
        default: a trial that does not use them keeps the id it always had.
        """
        d = self.to_dict()
        for name, default in LATER_FIELDS.items():
            if d.get(name) == default:
                del d[name]
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha1(text.encode()).hexdigest()[:16]


def _check_rates(timestep: float, control_rate: float | None) -> None:
    if timestep > 0.05:
        raise ConfigError(f"timestep: {timestep} s is too coarse; use <= 0.05 s")
    if control_rate is not None and 1.0 / (control_rate * timestep) < 1.0 - 1e-9:
        raise ConfigError(
            f"control_rate: {control_rate:g} Hz is faster than the physics rate "
            f"{1.0 / timestep:g} Hz (timestep {timestep:g} s); valid: <= physics rate"
        )


def make_trial(
    shared: Any,
    *,
    model: str,
    stance: str,
    estimator: str,
    policy: str,
    stepping: bool,
    direction: float,
    magnitude: float,
    seed: int,
) -> TrialConfig:
    """Build a trial from per-trial values and the settings ``shared`` holds.

    Args:
        shared: Anything with the attributes ``push`` (kind), ``magnitude_unit``,
            ``push_duration`` [s], ``push_start`` [s], ``push_body`` and :data:`SIM_FIELDS`: a
            :class:`SweepConfig` or the parsed ``bench trial`` options.
        model: Registry name or MJCF path.
        stance: Initial stance.
        estimator: Driving estimator.
        policy: Balance policy.
        stepping: Whether the controller may step.
        direction: Push direction in [deg].
        magnitude: Push magnitude in ``shared.magnitude_unit`` ([N] or [m/s]).
        seed: Seed of the initial perturbation.

    Returns:
        The validated trial.

    Raises:
        ConfigError: a field is invalid.

    """
    push = PushConfig(
        kind=shared.push,
        direction=direction,
        magnitude=magnitude,
        duration=shared.push_duration,
        start=shared.push_start,
        body=shared.push_body,
        magnitude_unit=shared.magnitude_unit,
    )
    return TrialConfig(
        model=model,
        stance=stance,
        estimator=estimator,
        policy=policy,
        stepping=stepping,
        push=push,
        seed=seed,
        **{k: getattr(shared, k) for k in SIM_FIELDS},
    )


@dataclass(frozen=True)
class SweepConfig:
    """A grid of trials: the Cartesian product of the tuple fields, scalars shared.

    The defaults are the embedded grid of ``bench run --estimator sfpe``: chosen from the measured
    trial cost so that the sweep finishes well under 5 minutes on 2 cores (see README). Its force
    pushes are stated as the COM velocity change they imply (``magnitude_unit="m/s"``,
    0.2-1.4 m/s over 0.1 s: 190-1340 N on atlas's 175 kg, 40-290 N on a 38 kg robot), so the
    same grid probes any robot from well inside to beyond its stepping bounds.
    """

    models: tuple[str, ...] = ("atlas",)
    estimators: tuple[str, ...] = ("sfpe",)
    policies: tuple[str, ...] = ("estimator",)
    stances: tuple[str, ...] = ("double",)
    stepping: tuple[bool, ...] = (True,)
    push: str = "force"
    magnitude_unit: str | None = "m/s"
    directions: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
    magnitudes: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)
    push_duration: float = PushConfig.duration
    push_start: float = PushConfig.start
    push_body: str | None = PushConfig.body
    seeds: tuple[int, ...] = (0,)
    timestep: float | None = TrialConfig.timestep
    control_rate: float | None = TrialConfig.control_rate
    duration: float | None = TrialConfig.duration
    settle_max: float = TrialConfig.settle_max
    perturbation: float = TrialConfig.perturbation
    fall_height: float = TrialConfig.fall_height
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    controller_name: str = TrialConfig.controller_name
    plugins: tuple[str, ...] = ()
    hold_upper_body: bool = TrialConfig.hold_upper_body
    feet: tuple[str, str] | None = None
    base: str | None = None
    push2: Push2Config | None = None
    sensing: SensingConfig = field(default_factory=SensingConfig)
    slope: float = TrialConfig.slope
    slope_direction: float = TrialConfig.slope_direction

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "plugins", _plugins(self.plugins))  # first: they may register names
        put(self, "controller", _controller_config(self.controller))
        put(self, "push2", parse_push2(self.push2))
        put(self, "sensing", _sensing(self.sensing))
        put(self, "feet", _feet(self.feet))
        put(self, "base", _base(self.base))
        for name in (
            "models",
            "estimators",
            "policies",
            "stances",
            "stepping",
            "directions",
            "magnitudes",
            "seeds",
        ):
            val = getattr(self, name)
            if isinstance(val, str | bytes) or not isinstance(val, Iterable):
                val = (val,)
            val = tuple(dict.fromkeys(val))
            if not val:
                raise ConfigError(f"{name}: empty; give at least one value")
            put(self, name, val)
        put(self, "push", _choice("push", self.push, PUSH_KINDS))
        put(self, "magnitude_unit", _magnitude_unit(self.push, self.magnitude_unit))
        # Validate every axis now (one trial per value) so that errors name the field early.
        put(
            self,
            "estimators",
            tuple(_choice("estimator", e, available_estimators()) for e in self.estimators),
        )
        put(self, "models", tuple(_model("model", m) for m in self.models))
        put(
            self,
            "policies",
            tuple(_choice("policy", p, available_policies()) for p in self.policies),
        )
        put(
            self,
            "stances",
            tuple(_choice("stance", s, available_stances()) for s in self.stances),
        )
        put(self, "stepping", tuple(bool(s) for s in self.stepping))
        put(
            self,
            "magnitudes",
            parse_grid("magnitudes", self.magnitudes, str(self.magnitude_unit)),
        )
        put(self, "directions", parse_directions(self.directions))
        put(self, "seeds", parse_seeds(self.seeds))
        put(self, "push_duration", _positive("push_duration", self.push_duration, "s"))
        self.trial(
            self.models[0],
            self.stances[0],
            self.policies[0],
            self.estimators[0],
            self.stepping[0],
            self.directions[0],
            self.magnitudes[0],
            self.seeds[0],
        )

    def trial(
        self,
        model: str,
        stance: str,
        policy: str,
        estimator: str,
        stepping: bool,
        direction: float,
        magnitude: float,
        seed: int,
    ) -> TrialConfig:
        """Return the trial at one grid point."""
        return make_trial(
            self,
            model=model,
            stance=stance,
            estimator=estimator,
            policy=policy,
            stepping=stepping,
            direction=direction,
            magnitude=magnitude,
            seed=seed,
        )

    def trials(self) -> list[TrialConfig]:
        """Return all trials in a fixed order.

        The order: model, stance, policy, estimator, stepping, direction, magnitude, seed.
        """
        return [
            self.trial(mo, st, po, es, sp, di, ma, se)
            for mo in self.models
            for st in self.stances
            for po in self.policies
            for es in self.estimators
            for sp in self.stepping
            for di in self.directions
            for ma in self.magnitudes
            for se in self.seeds
        ]

    def __len__(self) -> int:
        return (
            len(self.models)
            * len(self.stances)
            * len(self.policies)
            * len(self.estimators)
            * len(self.stepping)
            * len(self.directions)
            * len(self.magnitudes)
            * len(self.seeds)
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (tuples as lists)."""
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepConfig:
        """Inverse of :meth:`to_dict`."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"sweep config: unknown fields {unknown}; valid: {sorted(names)}")
        kwargs: dict[str, Any] = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(**kwargs)

