"""Runs of the paper setting: what one run is, running it through the harness, its outcome.

A :class:`RunSpec` names one trial of the paper setting (policy, push magnitude, stepping,
momentum-loop gain, further controller settings); :meth:`RunSpec.trial_config` turns it into the
harness's :class:`bench.config.TrialConfig` (the controller's settings inside it, the registered
``balance`` controller), :func:`run_one` runs it with the time series recorded and
:func:`classify` names the outcome. :func:`run_many` runs trials and threshold walks in the
project's one process pool (:func:`bench.backends.make_pool`).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimators.errors import ConfigError

from ..backends import default_workers, make_pool
from ..config import PushConfig, TrialConfig, controller_config_from_dict
from ..scoring import SETTLE_SPEED
from ..trial import TrialResult, run_trial

__all__ = [
    "BASE_OVERRIDES",
    "COM_NO_STEP",
    "COM_SFPE_STEP",
    "CONTROL_RATE",
    "DURATION",
    "EXTENDED_DURATION",
    "MODEL",
    "OUTCOMES",
    "PAPER_GAIN",
    "PUSH_START",
    "SFPE_NO_STEP",
    "SFPE_STEP",
    "STANCE",
    "STEP_OVERRIDES",
    "SWEEP_CONTROLLERS",
    "TIMESTEP",
    "TOUCH_Z",
    "RunResult",
    "RunSpec",
    "classify",
    "executor",
    "run_many",
    "run_one",
]

MODEL = "atlas"
STANCE = "left"  # keyframe stand_left
PUSH_START = 0.1  # [s]
DURATION = 3.0  # [s] simulated per trial (borderline falls happen up to ~2.7 s)
EXTENDED_DURATION = 6.0  # [s] a run still moving at DURATION is run again this long
TIMESTEP = 0.001  # [s]
CONTROL_RATE = 500.0  # [Hz]
TOUCH_Z = 0.005  # [m] a raised-foot corner below this height counts as touching the floor

#: Controller settings of every run (besides policy, estimator and stepping). hold_upper_body as
#: in the paper; w_angular 2.0 (10x the default) keeps the centroidal angular momentum damped
#: during a swing: with the default 0.2 the swing leg builds 40-60 N m s and no step recovered.
#: v_des_max 1e3 m/s and cop_limited False: Fig. 6's reference, v_des = K (P_des - P) tracked
#: by P on the momentum error, has neither the controller's 0.3 m/s cap on v_des nor its cap of
#: the momentum rate at 90 % of what the COP can give (both cap exactly the immediate SFPE
#: reaction the paper credits; with them both policies recover 0.36 and fall at 0.38 m/s at
#: momentum_kp 2, measured 04:50).
BASE_OVERRIDES: dict[str, Any] = {
    "hold_upper_body": True,
    "w_angular": 2.0,
    "v_des_max": 1e3,
    "cop_limited": False,
}
#: Stepping settings (only matter with stepping on). One step (paper Fig. 8b), reach 0.35 m
#: (0.6 m overshoots: the COM is left far behind the landed foot), no instant "margin" trigger
#: (right after an instantaneous push the SFPE starts outside the foot, paper Section IV; the
#: trigger must ride through that), step_required held 50 ms.
STEP_OVERRIDES: dict[str, Any] = {
    "max_step": 0.35,
    "max_steps": 1,
    "trigger_margin": 10.0,
    "trigger_hold": 0.05,
}
#: Momentum-loop gain (``momentum_kp`` [1/s], P gain on the linear momentum error) of the
#: paper comparison: a slow loop, where the prototype and this sweep find the policies differ.
PAPER_GAIN = 2.0

#: The four controllers of the sweep: name -> (policy, stepping).
COM_NO_STEP = "COM-based, no stepping (Fig. 6a)"
SFPE_NO_STEP = "SFPE-based, no stepping"
SFPE_STEP = "SFPE-based with stepping (Fig. 6b)"
COM_SFPE_STEP = "COM-based + SFPE stepping"
SWEEP_CONTROLLERS: dict[str, tuple[str, bool]] = {
    COM_NO_STEP: ("com", False),
    SFPE_NO_STEP: ("estimator", False),
    SFPE_STEP: ("estimator", True),
    COM_SFPE_STEP: ("com", True),
}

#: Outcomes of a run, best first (see :class:`RunResult`).
OUTCOMES = ("recovered", "recovered_step", "unsettled", "foot_down", "fell", "error")
#: Harness statuses of a trial that neither fell, diverged nor raised (``ok``: a harness that
#: does not judge rest itself; ``recovered`` / ``unsettled``: one that does).
_STANDING = ("ok", "recovered", "unsettled")


@dataclass(frozen=True)
class RunSpec:
    """One trial of the paper setting.

    Args:
        policy: ``"com"`` (Fig. 6a) or ``"estimator"`` (Fig. 6b, SFPE).
        magnitude: Pelvis velocity change in +x [m/s].
        stepping: Stepping controller on.
        gain: Momentum-loop gain ``momentum_kp`` [1/s].
        extra: Further ControllerConfig settings as ``((name, value), ...)`` (applied last).
        duration: Simulated time [s].
        model: Registry name or MJCF path (needs a ``stand_left`` keyframe).
    """

    policy: str
    magnitude: float
    stepping: bool = False
    gain: float = PAPER_GAIN
    extra: tuple[tuple[str, Any], ...] = ()
    duration: float = DURATION
    model: str = MODEL

    @property
    def label(self) -> str:
        """Short name, e.g. ``sfpe+step v=0.50 kp=2``."""
        pol = "sfpe" if self.policy == "estimator" else "com"
        st = "+step" if self.stepping else ""
        ex = "".join(f" {k}={v}" for k, v in self.extra)
        return f"{pol}{st} v={self.magnitude:.2f} kp={self.gain:g}{ex}"

    def overrides(self) -> dict[str, Any]:
        """ControllerConfig settings of this run (besides policy/estimator/stepping)."""
        kw = dict(BASE_OVERRIDES)
        if self.stepping:
            kw.update(STEP_OVERRIDES)
        kw["momentum_kp"] = float(self.gain)
        kw.update(dict(self.extra))
        return kw

    def trial_config(self) -> TrialConfig:
        """The harness configuration of this run (the ``balance`` controller, SFPE estimator).

        ``hold_upper_body`` is a trial field (the harness copies it into the controller's
        settings); every other override becomes a :class:`controllers.ControllerConfig` field.

        Raises:
            ConfigError: an override that is not a ControllerConfig field, or a bad value.
        """
        ov = self.overrides()
        hold = bool(ov.pop("hold_upper_body", False))
        return TrialConfig(
            model=self.model,
            stance=STANCE,
            estimator="sfpe",
            policy=self.policy,
            stepping=self.stepping,
            push=PushConfig(
                kind="velocity", direction=0.0, magnitude=self.magnitude, start=PUSH_START
            ),
            timestep=TIMESTEP,
            control_rate=CONTROL_RATE,
            duration=self.duration,
            perturbation=0.0,
            hold_upper_body=hold,
            controller=controller_config_from_dict(ov),
        )


@dataclass
class RunResult:
    """Outcome and time series of one :class:`RunSpec` (picklable).

    Attributes:
        spec: The run.
        outcome: One of :data:`OUTCOMES` (see :func:`classify`).
        row: The harness row (``bench.trial``, ``bench.schema`` columns).
        t: (n,) tick times [s].
        points: name -> (n, 3) balance points [m], every registered estimator.
        step_required: name -> (n,) bool.
        com: (n, 3) [m]; com_vel: (n, 3) [m/s]; ang_mom: (n, 3) [N m s].
        corners: (n, 2, 4, 3) sole corners, left then right (toe-l, toe-r, heel-r, heel-l) [m].
        support: n hull vertex arrays (M, 2) [m] (empty for a run kept only for its outcome).
        mass: [kg].
        steps: landed steps as dicts (foot, t_trigger, t_touchdown, landed, reason).
    """

    spec: RunSpec
    outcome: str
    row: dict[str, Any]
    t: np.ndarray
    points: dict[str, np.ndarray]
    step_required: dict[str, np.ndarray]
    com: np.ndarray
    com_vel: np.ndarray
    ang_mom: np.ndarray
    corners: np.ndarray
    support: list[np.ndarray]
    mass: float
    steps: list[dict[str, Any]] = field(default_factory=list)

    @property
    def recovered(self) -> bool:
        """Came to rest inside the support polygon (with or without a step)."""
        return self.outcome in ("recovered", "recovered_step")

    @property
    def recovered_no_step(self) -> bool:
        """Came to rest without a step and without putting the raised foot down."""
        return self.outcome == "recovered"

    @property
    def i_push(self) -> int:
        """Index of the first tick at or after the push."""
        return int(np.searchsorted(self.t, PUSH_START - 1e-9))


def classify(
    row: Mapping[str, Any],
    *,
    stepped: bool,
    raised_touch: bool,
    final_speed: float,
    inside: bool,
) -> str:
    """Name the outcome of a run.

    Args:
        row: The harness row (``status``, ``fell``).
        stepped: The controller landed a step.
        raised_touch: The raised (right) foot touched the floor after the push.
        final_speed: Horizontal COM speed at the end [m/s].
        inside: The COM projection ends inside the support polygon.

    Returns:
        ``"error"`` (the trial raised), ``"fell"`` (also a divergence), ``"unsettled"`` (neither
        fell nor came to rest inside the support polygon within the run: the harness says so, or
        the final speed is >= ``SETTLE_SPEED``, or the COM ends outside),
        ``"recovered_step"``, ``"foot_down"`` (no step, but the raised foot touched the floor)
        or ``"recovered"``.
    """
    status = row.get("status")
    if status == "error":
        return "error"
    if row.get("fell") or status not in _STANDING:
        return "fell"
    if status == "unsettled" or final_speed >= SETTLE_SPEED or not inside:
        return "unsettled"
    if stepped:
        return "recovered_step"
    if raised_touch:
        return "foot_down"
    return "recovered"


def run_one(spec: RunSpec) -> RunResult:
    """Run one trial of the paper setting and classify it (never raises for a failing run).

    A run neither fallen nor at rest at its end (``unsettled``: slow loops settle slowly) is
    run again for :data:`EXTENDED_DURATION` and that run's result returned (``row["duration_s"]``
    tells).
    """
    r = _result(spec, run_trial(spec.trial_config(), record=True))
    if r.outcome == "unsettled" and spec.duration < EXTENDED_DURATION:
        longer = dataclasses.replace(spec, duration=EXTENDED_DURATION)
        r = _result(spec, run_trial(longer.trial_config(), record=True))
    return r


def _steps(res: TrialResult) -> list[dict[str, Any]]:
    return [
        {
            "foot": e.foot,
            "t_trigger": float(e.t_trigger),
            "t_touchdown": float(e.t_touchdown),
            "landed": np.asarray(e.landed, float).tolist(),
            "reason": getattr(e, "reason", ""),
        }
        for e in (res.steps or [])
    ]


def _result(spec: RunSpec, res: TrialResult) -> RunResult:
    """The :class:`RunResult` of ``spec`` from the harness's recorded trial."""
    row, s = dict(res.row), res.series
    if s is None or len(s.t) == 0:
        z = np.zeros((0, 3))
        return RunResult(spec, "error", row, np.zeros(0), {}, {}, z, z, z,
                         np.zeros((0, 2, 4, 3)), [], 0.0)  # fmt: skip
    steps = _steps(res)
    i0 = int(np.searchsorted(s.t, PUSH_START - 1e-9))
    outcome = classify(
        row,
        stepped=bool(steps),
        raised_touch=bool(np.min(s.corners[i0:, 1, :, 2]) < TOUCH_Z) if len(s.t) > i0 else False,
        final_speed=float(np.hypot(*s.com_vel[-1, :2])),
        inside=float(s.support_dist[-1]) > 0.0,
    )
    return RunResult(
        spec=spec,
        outcome=outcome,
        row=row,
        t=np.array(s.t),
        points={k: np.array(v) for k, v in s.points.items()},
        step_required={k: np.array(v) for k, v in s.step_required.items()},
        com=np.array(s.com),
        com_vel=np.array(s.com_vel),
        ang_mom=np.array(s.ang_mom),
        corners=np.array(s.corners),
        support=[np.array(v) for v in s.support],
        mass=float(s.mass),
        steps=steps,
    )


def _walk(specs: Sequence[RunSpec]) -> list[RunResult]:
    """Run ``specs`` in order until the first one not recovered without stepping."""
    out = []
    for sp in specs:
        r = run_one(sp)
        out.append(dataclasses.replace(r, support=[]))  # polygons are large to pickle
        if not r.recovered_no_step:
            break
    return out


@contextlib.contextmanager
def executor(workers: int | None = None) -> Iterator[ProcessPoolExecutor | None]:
    """The project's process pool (:func:`bench.backends.make_pool`), or None for one worker.

    Args:
        workers: Processes (default :func:`bench.backends.default_workers`, all cores).

    Raises:
        ConfigError: ``workers`` < 1.
    """
    n = default_workers() if workers is None else workers
    if isinstance(n, bool) or int(n) < 1:
        raise ConfigError(f"--workers: must be an integer >= 1, got {workers!r}")
    if int(n) == 1:
        yield None
        return
    with make_pool(int(n)) as ex:
        yield ex


def run_many(
    specs: Iterable[RunSpec],
    walks: Iterable[Sequence[RunSpec]] = (),
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> tuple[dict[RunSpec, RunResult], list[list[RunResult]]]:
    """Run trials and threshold walks, in a process pool unless one worker is asked for.

    Every spec is turned into its :class:`TrialConfig` here first, so a bad setting fails before
    anything runs.

    Args:
        specs: Independent trials (duplicates run once).
        walks: Sequences run in order, each stopping at its first failure (gain curve).
        workers: Processes of a pool started for this call (default: all cores; 1 runs
            everything in this process); ignored when ``pool`` is given.
        progress: Called with a one-line message per finished task.
        pool: An open pool (:func:`executor`) to run in, e.g. shared by several calls.

    Returns:
        ``(results by spec, in the order given; walk results, in the order given)``.

    Raises:
        ConfigError: a spec with a bad setting, or ``workers`` < 1.
    """
    specs = list(dict.fromkeys(specs))
    walk_specs = [list(w) for w in walks]
    for sp in [*specs, *(s for w in walk_specs for s in w)]:
        sp.trial_config()
    say = progress or (lambda msg: None)
    if pool is not None:
        return _in_pool(pool, specs, walk_specs, say)
    with executor(workers) as ex:
        if ex is not None:
            return _in_pool(ex, specs, walk_specs, say)
    walk_out = []
    for w in walk_specs:
        walk_out.append(_walk(w))
        say(f"walk {w[0].label}: {len(walk_out[-1])} trials")
    results = {}
    for sp in specs:
        results[sp] = run_one(sp)
        say(f"{sp.label}: {results[sp].outcome}")
    return results, walk_out


def _in_pool(
    ex: ProcessPoolExecutor,
    specs: list[RunSpec],
    walks: list[list[RunSpec]],
    say: Callable[[str], None],
) -> tuple[dict[RunSpec, RunResult], list[list[RunResult]]]:
    futures: dict[Future[Any], tuple[str, int]] = {}
    for i, w in enumerate(walks):  # long tasks first
        futures[ex.submit(_walk, w)] = ("walk", i)
    for i, sp in enumerate(specs):
        futures[ex.submit(run_one, sp)] = ("run", i)
    done: dict[tuple[str, int], Any] = {}
    for fut in as_completed(futures):
        kind, i = futures[fut]
        done[kind, i] = fut.result()
        if kind == "walk":
            say(f"walk {walks[i][0].label}: {len(done[kind, i])} trials")
        else:
            say(f"{specs[i].label}: {done[kind, i].outcome}")
    results = {sp: done["run", i] for i, sp in enumerate(specs)}
    return results, [done["walk", i] for i in range(len(walks))]
