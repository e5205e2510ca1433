"""Scoring rules: pure functions of a trial's time series (numpy arrays, one entry per tick).

Every rule here is a function of arrays so that it can be checked on constructed series
(``tests/test_trial.py``). The trial loop (``bench.trial``) records the series and
scores it with these (``bench.trial.score_series``).

Rules (the thresholds are module constants, documented in the README and the schema):

- **fall**: the first tick at which the pelvis height is below ``fall_height`` x its initial
  height, or any geom that is not a foot geom touches the floor (:func:`fall_rule`);
- **at rest** (``shared/reference/capturability.md``, "Honest outcomes"): the horizontal COM
  speed is below :data:`SETTLE_SPEED` and the COM ground projection is inside the support
  polygon, continuously for :data:`REST_HOLD` (:func:`at_rest`, :class:`RestWatch`,
  :func:`rest_time`). A trial is ``recovered`` only when it comes to rest after the push has
  ended and before its maximum time; the trial stops there. Neither fallen nor at rest at the
  maximum time is ``unsettled``: it counts as not recovered everywhere (:data:`STATUSES`);
- **recovery time**: time after the push start from which, until the end of the trial, the COM
  is at rest (:func:`recovery_time`; for a recovered trial its rest time minus the push start);
  NaN when it never settles or the robot fell;
- **largest COM excursion**: max horizontal distance of the COM from where it was at the push
  start; **final COM offset**: horizontal distance of the last COM from the centroid of the last
  support polygon;
- **measured COM velocity change**: COM velocity along the push direction
  :data:`MEASURE_DELAY` after the push end minus that at the last tick before the push;
- **estimator step call**: the first tick at or after the push start at which an estimator says a
  step is required; **prediction error**: the horizontal distance between an estimator's point and
  a reference location: where the first step landed (the point taken at that step's trigger tick)
  or, with no step, where the COM came to rest (the point taken :data:`MEASURE_DELAY` after the
  push end).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "MEASURE_DELAY",
    "RECOVERED",
    "REST_HOLD",
    "SETTLE_SPEED",
    "STATUSES",
    "STILL_DRIFT",
    "STOP_REASONS",
    "RestWatch",
    "at_rest",
    "fall_rule",
    "first_fall",
    "first_step_call",
    "max_excursion",
    "measured_dv",
    "passed",
    "prediction_reference",
    "recovery_time",
    "rest_time",
    "robust_threshold",
    "tick_at",
]

SETTLE_SPEED = 0.05  # [m/s] horizontal COM speed under which the COM counts as at rest
REST_HOLD = 0.5  # [s] the rest condition must hold this long, continuously, to be at rest
#: [m] before the push the robot must be still, not only at rest: over the REST_HOLD window the
#: COM projection may move at most this far (a mean drift of a fifth of SETTLE_SPEED). A COM
#: still drifting toward where its controller holds it (a keyframe that does not centre the
#: COM) below SETTLE_SPEED would be pushed mid-drift (seen on a Menagerie H1: 2.4 cm from its
#: heel edge); a small oscillation about a fixed point is still.
STILL_DRIFT = 0.2 * SETTLE_SPEED * REST_HOLD
MEASURE_DELAY = 0.02  # [s] after the push end: when dv is measured and no-step predictions taken

RECOVERED = "recovered"
#: Trial outcomes: ``recovered`` (at rest after the push, before the maximum time),
#: ``unsettled`` (neither fallen nor at rest at the maximum time), ``fell``, ``diverged``
#: (non-finite state, MuJoCo instability warning, controller NaN), ``error`` (raised, or could
#: not settle before the push). Only ``recovered`` passes (:func:`passed`).
STATUSES = (RECOVERED, "unsettled", "fell", "diverged", "error")
#: Why a trial stopped: at rest, a fall rule, a divergence, the maximum time, the robot could not
#: settle from its keyframe before the push, an exception.
STOP_REASONS = ("at_rest", "fall", "divergence", "max_time", "not_settled", "exception")


def at_rest(speed: float, support_dist: float, v_tol: float = SETTLE_SPEED) -> bool:
    """The rest condition of one tick: horizontal COM speed below ``v_tol`` and the COM inside.

    Args:
        speed: Horizontal COM speed in [m/s] (NaN: unknown, not at rest).
        support_dist: Signed distance of the COM projection to the support polygon in [m]
            (+ inside; NaN: unknown, not at rest).
        v_tol: Speed threshold in [m/s].
    """
    return bool(speed < v_tol and support_dist > 0.0)


class RestWatch:
    """Incremental rest detector: the condition must hold continuously for ``hold`` [s].

    Feed it every tick in time order with :meth:`update`; it returns True at the first tick at
    which the condition has held for ``hold`` since :attr:`since` (the first tick of the current
    unbroken run). Ticks before ``t_from`` (e.g. the push end) never start a run.

    Args:
        hold: Time the condition must hold in [s] (:data:`REST_HOLD`).
        t_from: Earliest time a run may start in [s].
    """

    def __init__(self, hold: float = REST_HOLD, t_from: float = -math.inf) -> None:
        self.hold = float(hold)
        self.t_from = float(t_from)
        self.since = math.nan  # start of the current run [s], NaN when the condition is off

    def update(self, t: float, ok: bool) -> bool:
        """Record the condition at time ``t`` [s]; True once it has held ``hold`` [s]."""
        if not ok or t < self.t_from - 1e-9:
            self.since = math.nan
            return False
        if math.isnan(self.since):
            self.since = t
        return t - self.since >= self.hold - 1e-9


def rest_time(
    t: np.ndarray,
    speed: np.ndarray,
    support_dist: np.ndarray,
    t_from: float,
    hold: float = REST_HOLD,
    v_tol: float = SETTLE_SPEED,
) -> float:
    """Start of the first run of the rest condition, at or after ``t_from``, held ``hold`` [s].

    The array form of :class:`RestWatch` (the trial stops at the tick where the hold completes,
    so on a recovered trial's series this is the start of the final run).

    Args:
        t: Tick times (n,) [s].
        speed: Horizontal COM speed (n,) [m/s].
        support_dist: Signed distance of the COM projection to the support polygon (n,) [m].
        t_from: Earliest start [s] (the push end).
        hold: Hold time [s].
        v_tol: Speed threshold [m/s].

    Returns:
        The start time [s]; NaN when no run reaches ``hold``.
    """
    watch = RestWatch(hold, t_from)
    for ti, v, dist in zip(np.asarray(t).tolist(), np.asarray(speed).tolist(),
                           np.asarray(support_dist).tolist(), strict=True):  # fmt: skip
        if watch.update(ti, v < v_tol and dist > 0.0):
            return watch.since
    return math.nan


def passed(outcome: bool | str) -> bool:
    """Whether an outcome counts as a pass: a status must be ``recovered``; a bool is itself."""
    if isinstance(outcome, str):
        return outcome == RECOVERED
    return bool(outcome)


def fall_rule(pelvis_z: float, z_min: float, nonfoot_contact: str) -> str:
    """Return the fall rule that fires for one tick, or ``""``.

    Args:
        pelvis_z: Pelvis height in [m].
        z_min: Pelvis height threshold in [m].
        nonfoot_contact: Name of a non-foot geom touching the floor, ``""`` when none.

    Returns:
        ``"contact:<geom>"``, ``"pelvis_height<Z m"`` or ``""``.

    """
    if nonfoot_contact:
        return f"contact:{nonfoot_contact}"
    if not pelvis_z >= z_min:  # NaN counts as a fall
        return f"pelvis_height<{z_min:.3f} m"
    return ""


def first_fall(
    t: np.ndarray, pelvis_z: np.ndarray, contacts: Sequence[str], z_min: float
) -> tuple[bool, float, str]:
    """First tick at which :func:`fall_rule` fires.

    Args:
        t: Tick times (n,) [s].
        pelvis_z: Pelvis heights (n,) [m].
        contacts: Non-foot floor contact per tick (n,), ``""`` when none.
        z_min: Pelvis height threshold [m].

    Returns:
        (fell, time of the fall [s] or NaN, rule or "").

    """
    for i in range(len(t)):
        rule = fall_rule(float(pelvis_z[i]), z_min, contacts[i])
        if rule:
            return True, float(t[i]), rule
    return False, math.nan, ""


def tick_at(t: np.ndarray, time: float) -> int:
    """Index of the first tick at or after ``time`` (the last tick if none)."""
    i = int(np.searchsorted(t, time - 1e-9, side="left"))
    return min(i, len(t) - 1)


def measured_dv(
    t: np.ndarray,
    com_vel: np.ndarray,
    direction: np.ndarray,
    t_start: float,
    t_end: float,
    delay: float = MEASURE_DELAY,
) -> float:
    """COM velocity change along ``direction`` produced by a push (NaN when not reached).

    Args:
        t: Tick times (n,) [s].
        com_vel: COM velocities (n, 3) [m/s].
        direction: Unit push direction (3,).
        t_start: Push start [s]; the reference is the last tick before it.
        t_end: Push end [s] (= t_start for a velocity push).
        delay: Measured ``delay`` [s] after ``t_end``.

    Returns:
        The velocity change [m/s]; NaN when no tick precedes the push or the series ends
        before ``t_end + delay``.

    """
    before = np.nonzero(t < t_start - 1e-9)[0]
    after_t = t_end + delay
    if len(before) == 0 or len(t) == 0 or t[-1] < after_t - 1e-9:
        return math.nan
    i0 = int(before[-1])
    i1 = tick_at(t, after_t)
    return float(np.dot(com_vel[i1] - com_vel[i0], direction))


def recovery_time(
    t: np.ndarray,
    inside: np.ndarray,
    speed: np.ndarray,
    t_push: float,
    t_push_end: float,
    v_tol: float = SETTLE_SPEED,
) -> float:
    """Time after the push start from which the COM stays settled over the support.

    Args:
        t: Tick times (n,) [s].
        inside: COM ground projection inside the support polygon (n,) bool.
        speed: Horizontal COM speed (n,) [m/s].
        t_push: Push start [s].
        t_push_end: Push end [s]; settling is only looked for from here on.
        v_tol: Speed under which the COM counts as at rest [m/s].

    Returns:
        ``t[i] - t_push`` for the first tick ``i`` (at or after the push end) from which every
        tick is settled; NaN when the last tick is not settled.

    """
    ok = np.asarray(inside, bool) & (np.asarray(speed) < v_tol)
    if len(t) == 0 or not ok[-1] or t[-1] < t_push_end - 1e-9:
        return math.nan
    bad = np.nonzero(~ok)[0]
    i = int(bad[-1]) + 1 if len(bad) else 0
    i = max(i, tick_at(t, t_push_end))
    return float(t[i] - t_push)


def robust_threshold(outcomes: Iterable[tuple[float, bool | str]]) -> float:
    """Largest magnitude such that every magnitude up to it passed (0 if the first failed).

    Args:
        outcomes: ``(magnitude, outcome)`` pairs in any order, magnitudes in [N] or [m/s]; the
            outcome is a status (only ``recovered`` passes: ``unsettled``, ``fell``,
            ``diverged`` and ``error`` fail) or a bool (the ``recovered`` column). A magnitude
            given several times (seeds) passes only when every pair of it passed.

    Returns:
        The robust threshold, in the unit of the magnitudes.

    """
    best = 0.0
    pairs = [(float(mag), passed(out)) for mag, out in outcomes]
    for mag, ok in sorted(pairs):  # (mag, False) sorts before (mag, True)
        if not ok:
            break
        best = mag
    return best


def max_excursion(t: np.ndarray, com_xy: np.ndarray, t_push: float) -> float:
    """Largest horizontal distance [m] of the COM from its position at the push start."""
    i0 = tick_at(t, t_push)
    d = np.linalg.norm(com_xy[i0:] - com_xy[i0], axis=1)
    return float(np.nanmax(d)) if np.isfinite(d).any() else math.nan


def first_step_call(t: np.ndarray, step_required: np.ndarray, t_push: float) -> float:
    """Time after ``t_push`` [s] of the first tick at or after it with ``step_required``; NaN."""
    idx = np.nonzero(np.asarray(step_required, bool) & (t >= t_push - 1e-9))[0]
    return float(t[idx[0]] - t_push) if len(idx) else math.nan


def prediction_reference(
    t: np.ndarray,
    points: Mapping[str, np.ndarray],
    steps: Sequence[Any],
    com_xy_final: np.ndarray | None,
    t_push_end: float,
    delay: float = MEASURE_DELAY,
) -> tuple[str, np.ndarray, dict[str, np.ndarray]]:
    """Return the reference location and each estimator's prediction of it.

    Args:
        t: Tick times (n,) [s].
        points: Estimator name -> its points (n, 3) [m].
        steps: The controller's landed StepEvents (``landed``, ``predictions_at_trigger``), in
            order; the first one is used.
        com_xy_final: Where the COM came to rest (2,) [m], or None when it did not (fell,
            still moving).
        t_push_end: Push end [s].
        delay: With no step, predictions are read ``delay`` [s] after the push end.

    Returns:
        (kind "step" | "rest" | "none", reference (2,) [m] (NaN for none), name -> prediction (2,)).

    """
    nan2 = np.full(2, math.nan)
    if steps:
        step = steps[0]
        ref = np.asarray(step.landed, float)[:2]
        preds = {}
        for name in points:
            p = step.predictions_at_trigger.get(name) if step.predictions_at_trigger else None
            preds[name] = np.asarray(p, float)[:2] if p is not None else nan2
        return "step", ref, preds
    if com_xy_final is None or len(t) == 0:
        return "none", nan2, {name: nan2 for name in points}
    i = tick_at(t, t_push_end + delay)
    return "rest", np.asarray(com_xy_final, float)[:2], {n: p[i, :2] for n, p in points.items()}
