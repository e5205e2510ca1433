"""One trial: load the model, settle, push, measure, control, record, score -> one results row.

The harness measures, the controller controls. A trial has two parts:

1. **Settling** (:func:`_settle`): from the stance's keyframe the robot stands under its
   controller until it is at rest (:data:`bench.scoring.REST_HOLD` of COM speed below
   :data:`bench.scoring.SETTLE_SPEED` with the COM over the support polygon), at most
   ``settle_max`` [s]; a robot that does not come to rest (or falls, or diverges) fails the trial
   with ``stop_reason = not_settled`` and a message saying why. A keyframe that does not centre the
   COM is thus never pushed while it still moves.
2. **The trial proper**, on a clock that starts at the end of settling (t = 0; ``settle_time_s``
   records how long settling took): the seeded perturbation is applied, the push starts at
   ``push.start`` and the trial runs until it is decided: at rest after the push has ended
   (``recovered``), a fall (``fell``), a divergence (``diverged``), or the maximum time
   ``duration`` (``unsettled``: neither fallen nor at rest; never counted as recovered).

   The controller is reset once, at the keyframe, and runs on without a break: resetting it at
   the settled pose would move the reference of a controller that holds a posture (a joint PD
   holds its pose with the posture error: re-referenced, it sags). The controller sees
   MuJoCo's time (``data.time``, from the keyframe); the series, the row and the step events of
   :class:`TrialResult` are on the trial clock (``data.time - settle_time_s``), and only steps
   triggered on it are counted.

Per physics step ``k`` (``timestep`` [s], the model's own unless given); every ``substeps``
steps is a control tick::

    push.before_step(d, k)
    if k % substeps == 0:
        mj_step1(m, d)
        state = extractor.extract(d)                 # once per tick (None if it cannot)
        points = estimators.evaluate(all_registered, state)
        cmd = ctrl.tick(d, state, points)            # controllers.protocol.Controller
        d.ctrl[:] = cmd.ctrl; record(...); mj_step2(m, d)
    else:
        mj_step(m, d)                                # torques held

With ``TrialConfig.sensing`` set (:mod:`bench.sensing`) the tick still extracts the true state
(recorded, scored), then hands the controller and every estimator the sensed view instead:
``view, seen, points = sensor.sense(d, state)`` and ``ctrl.tick(view, seen, points)``, where
``view`` is a shadow ``MjData`` with the delayed or noisy joints (the real data otherwise); the
physics never sees it. A second push (``TrialConfig.push2``) is applied as the first
(``push2.before_step(d, k)``); its lift-off trigger reads the harness's contacts of each tick.

The recorder stores the COM, its velocity, the support polygon, the COP, the momentum, every
registered estimator's point (and whether it was valid), the feet, and checks the fall rules
(:func:`bench.scoring.fall_rule`) and for divergence (non-finite state, MuJoCo's bad-qacc
warning, ``ctrl.diverged``) and for rest. Any exception is caught and recorded as
``status="error"`` with its message, so a sweep goes on; :func:`check_controller` runs the same
set-up and one tick so that a CLI can reject a model its controller cannot drive before a sweep.
The jobs are separate functions: :func:`_setup`, :func:`_settle`, :meth:`_Recorder.record`,
:func:`_end_check`, :func:`_score`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pandas as pd

import controllers
import estimators
import models
from controllers import Command, Controller, ControllerConfig, ControllerFactory
from estimators import BalancePoint, CentroidalState
from estimators.errors import ConfigError, ControllerError, PushbenchError
from estimators.plane import Slope, is_flat
from models.state import StateExtractor

from . import scoring
from .config import TrialConfig
from .push import Push, SecondPush
from .sensing import Sensor

__all__ = [
    "ControllerFactory",
    "Measurement",
    "Series",
    "SettleError",
    "Settled",
    "TrialResult",
    "check_controller",
    "resolve_controller",
    "run_forced_trial",
    "run_trial",
    "settle_robot",
]

PHASES = controllers.protocol.PHASES
QP_STATUSES = ("ok", "relaxed", "held")


def resolve_controller(spec: str) -> ControllerFactory:
    """Return the controller factory named by ``spec`` (registered name or ``module:function``).

    Raises:
        ConfigError: unknown name or a ``module:function`` that cannot be imported.

    """
    return controllers.get_controller(spec)


class SettleError(PushbenchError):
    """The robot did not come to rest from its keyframe before the push (the message says why).

    Attributes:
        time: Simulated time spent settling [s].
    """

    def __init__(self, message: str, time: float) -> None:
        super().__init__(message)
        self.time = float(time)


@dataclass
class Series:
    """Per-tick time series of one trial (n ticks; arrays are views trimmed to n)."""

    t: np.ndarray  # (n,) [s]
    com: np.ndarray  # (n, 3) [m]
    com_vel: np.ndarray  # (n, 3) [m/s]
    ang_mom: np.ndarray  # (n, 3) [kg m^2/s] centroidal angular momentum
    cop: np.ndarray  # (n, 2) [m] NaN when unknown
    support_dist: np.ndarray  # (n,) [m] signed distance of the COM projection (+ inside)
    support_centroid: np.ndarray  # (n, 2) [m] (only the last tick unless recorded)
    support: list[np.ndarray]  # n x (M, 2) [m] support polygon hull
    points: dict[str, np.ndarray]  # name -> (n, 3) [m]
    step_required: dict[str, np.ndarray]  # name -> (n,) bool
    valid: dict[str, np.ndarray]  # name -> (n,) bool, False where the point was flagged
    feet: np.ndarray  # (n, 2, 3) [m] sole centres (left, right) (zeros unless recorded)
    corners: np.ndarray  # (n, 2, 4, 3) [m] sole corners (toe-l, toe-r, heel-r, heel-l) (ditto)
    pelvis_z: np.ndarray  # (n,) [m] (on a tilted floor: vertical height above the plane)
    contact: list[str]  # (n,) non-foot geom touching the floor, "" when none
    phase: np.ndarray  # (n,) int index into PHASES (-1 unknown)
    qp_status: np.ndarray  # (n,) int index into QP_STATUSES (-1 unknown)
    torque_ratio: np.ndarray  # (n,) max |tau| / limit over actuators
    mass: float
    qpos: np.ndarray | None = None  # (n, nq) when recorded (replay)
    qvel: np.ndarray | None = None  # (n, nv) when recorded
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # the controller's record
    # what the controller and the estimators saw when sensing is on (bench.sensing), recorded:
    # "com", "com_vel", "ang_mom" (n, 3) and "cop" (n, 2), NaN where no state
    sensed: dict[str, np.ndarray] = field(default_factory=dict)

    def frame(self) -> pd.DataFrame:
        """Return the series as a pandas DataFrame (one row per tick; polygons as flat lists)."""
        cols: dict[str, Any] = {"t_s": self.t}
        for i, ax in enumerate("xyz"):
            cols[f"com_{ax}"] = self.com[:, i]
        for i, ax in enumerate("xyz"):
            cols[f"com_vel_{ax}"] = self.com_vel[:, i]
        for i, ax in enumerate("xyz"):
            cols[f"lin_mom_{ax}"] = self.mass * self.com_vel[:, i]
        for i, ax in enumerate("xyz"):
            cols[f"ang_mom_{ax}"] = self.ang_mom[:, i]
        cols["cop_x"], cols["cop_y"] = self.cop[:, 0], self.cop[:, 1]
        for name, p in self.points.items():
            for i, ax in enumerate("xyz"):
                cols[f"{name}_{ax}"] = p[:, i]
            cols[f"{name}_step"] = self.step_required[name]
            cols[f"{name}_valid"] = self.valid[name]
        for j, side in enumerate(("left", "right")):
            for i, ax in enumerate("xyz"):
                cols[f"{side}_foot_{ax}"] = self.feet[:, j, i]
            cols[f"{side}_toe_x"] = self.corners[:, j, :2, 0].mean(axis=1)
            cols[f"{side}_heel_x"] = self.corners[:, j, 2:, 0].mean(axis=1)
        cols["support_dist_m"] = self.support_dist
        cols["support_polygon"] = [v.ravel().tolist() for v in self.support]
        cols["pelvis_z"] = self.pelvis_z
        cols["phase"] = [PHASES[i] if i >= 0 else "" for i in self.phase]
        cols["qp_status"] = [QP_STATUSES[i] if i >= 0 else "" for i in self.qp_status]
        cols["torque_ratio"] = self.torque_ratio
        for name, v in self.extra.items():
            cols[f"ctrl_{name}"] = v
        for name, v in self.sensed.items():
            for i, ax in enumerate("xyz"[: v.shape[1]]):
                cols[f"sensed_{name}_{ax}"] = v[:, i]
        if self.qpos is not None and self.qvel is not None:
            cols["qpos"] = [r.tolist() for r in self.qpos]
            cols["qvel"] = [r.tolist() for r in self.qvel]
        return pd.DataFrame(cols)


@dataclass
class TrialResult:
    """A results row (see ``bench.schema``) and, when recorded, the time series."""

    row: dict[str, Any]
    series: Series | None = None
    steps: list[Any] | None = None


class Measurement:
    """The harness's measurement of one tick: the state extracted once, every estimator on it.

    Args:
        robot: A ``models.Robot``.
        names: Estimators to evaluate (default: every registered one).

    Usage (what :func:`run_trial` does each tick, and what a script driving a controller by
    hand does)::

        measure = Measurement(robot)
        mujoco.mj_step1(m, d)
        cmd = ctrl.tick(d, *measure(d))
    """

    def __init__(self, robot: Any, names: list[str] | None = None) -> None:
        self.extractor = StateExtractor(robot)
        self.estimators = {n: estimators.get(n) for n in (names or estimators.available())}

    def __call__(self, d: mujoco.MjData) -> tuple[CentroidalState | None, dict[str, BalancePoint]]:
        """``(state, points)`` now (after ``mj_step1``); ``(None, {})`` without a state."""
        state = self.state(d)
        if state is None:
            return None, {}
        return state, estimators.evaluate(self.estimators, state)

    def state(self, d: mujoco.MjData) -> CentroidalState | None:
        """The state now (after ``mj_step1``), without the estimators; None without one."""
        try:
            return self.extractor.extract(d)
        except Exception:  # e.g. the COM at the floor: no state this tick, the fall rules decide
            return None


@dataclass
class _Sim:
    """What :func:`_setup` prepares for one trial (the robot, its ids and masks, the probes)."""

    cfg: TrialConfig  # resolved: the timestep is known
    robot: Any
    m: mujoco.MjModel
    d: mujoco.MjData
    dt: float  # [s] physics timestep
    substeps: int
    mass: float
    pelvis_id: int
    feet_ids: list[int]
    sole_b: np.ndarray  # (2, 3, 4) sole corners as columns, foot frames
    floor: np.ndarray  # (ngeom,) geoms of the world body
    other: np.ndarray  # (ngeom,) robot geoms that are not a foot's
    z_min: float  # [m] pelvis height of the fall rule
    slope: Any  # estimators.plane.Slope of a tilted floor, None on a level one
    tau_lim: np.ndarray  # (nu,) [N m]
    gear: np.ndarray  # (nu,)
    measure: Measurement
    warns: dict[int, str]  # MuJoCo instability warnings counted as divergence
    warn0: dict[int, int]
    sensor: Sensor | None = None  # what the controller and estimators see (None: the truth)


class _Recorder:
    """Preallocated per-tick arrays; :meth:`record` stores one tick."""

    def __init__(self, n: int, names: tuple[str, ...], sim: _Sim, full: bool) -> None:
        self.n = 0
        self.full = full  # also polygons, feet, qpos/qvel (for plots, series files, replay)
        self.t = np.zeros(n)
        self.com = np.zeros((n, 3))
        self.com_vel = np.zeros((n, 3))
        self.ang_mom = np.zeros((n, 3))
        self.cop = np.full((n, 2), np.nan)
        self.support_dist = np.zeros(n)
        self.support_centroid = np.zeros((n, 2))
        self.support: list[np.ndarray] = []
        self.points = {e: np.full((n, 3), np.nan) for e in names}
        self.step = {e: np.zeros(n, bool) for e in names}
        self.valid = {e: np.zeros(n, bool) for e in names}
        self.feet = np.zeros((n, 2, 3))
        self.corners = np.zeros((n, 2, 4, 3))
        self.pelvis_z = np.zeros(n)
        self.contact: list[str] = []
        self.phase = np.full(n, -1, np.int8)
        self.qp = np.full(n, -1, np.int8)
        self.torque = np.zeros(n)
        self.qpos = np.zeros((n, sim.m.nq)) if full else None
        self.qvel = np.zeros((n, sim.m.nv)) if full else None
        self.extra: dict[str, np.ndarray] = {}
        self.sensed: dict[str, np.ndarray] = {}
        if full and sim.sensor is not None:
            self.sensed = {k: np.full((n, 2 if k == "cop" else 3), np.nan)
                           for k in ("com", "com_vel", "ang_mom", "cop")}  # fmt: skip
        self.last_hull: Any = None
        self._phase_idx = {p: i for i, p in enumerate(PHASES)}
        self._qp_idx = {p: i for i, p in enumerate(QP_STATUSES)}

    def record(
        self,
        sim: _Sim,
        t: float,
        state: CentroidalState | None,
        points: Mapping[str, BalancePoint],
        cmd: Command,
    ) -> int:
        """Store one tick; return its index."""
        i, d = self.n, sim.d
        self.t[i] = t
        if state is not None:
            self.com[i] = state.com
            self.com_vel[i] = state.com_vel
            self.ang_mom[i] = state.angular_momentum
            if state.cop is not None:
                self.cop[i] = state.cop
            hull = state.hull
            self.support_dist[i] = _support_dist(sim, state)
            self.last_hull = hull
            if self.full:
                self.support_centroid[i] = hull.centroid
                self.support.append(hull.vertices.copy())
        else:  # no state this tick (e.g. COM at the floor): keep going, the fall rules decide
            self.com[i] = d.subtree_com[1]  # mj_step1 computed this
            self.com_vel[i] = self.ang_mom[i] = np.nan
            self.support_dist[i] = np.nan
            self.last_hull = None
            if self.full:
                self.support.append(np.full((1, 2), np.nan))
        for name, bp in points.items():
            if name in self.points:
                self.points[name][i] = bp.point
                self.step[name][i] = bp.step_required
                self.valid[name][i] = bp.valid
        if self.full:  # sole corners of both feet: x_b + R_b c, one batched product, (2, 4, 3)
            rot = d.xmat[sim.feet_ids].reshape(2, 3, 3)
            self.corners[i] = (rot @ sim.sole_b).transpose(0, 2, 1) + d.xpos[sim.feet_ids][:, None]
            self.feet[i] = self.corners[i].mean(axis=1)
            assert self.qpos is not None and self.qvel is not None
            self.qpos[i] = d.qpos
            self.qvel[i] = d.qvel
        self.pelvis_z[i] = _pelvis_height(sim)
        self.contact.append(_nonfoot_contact(sim))
        self.phase[i] = self._phase_idx.get(cmd.phase, -1)
        self.qp[i] = self._qp_idx.get(cmd.qp_status, -1)
        m = sim.m
        self.torque[i] = float(np.max(np.abs(d.ctrl * sim.gear) / sim.tau_lim)) if m.nu else 0.0
        seen = None if sim.sensor is None else sim.sensor.seen
        if self.sensed and seen is not None:
            self.sensed["com"][i] = seen.com
            self.sensed["com_vel"][i] = seen.com_vel
            self.sensed["ang_mom"][i] = seen.angular_momentum
            if seen.cop is not None:
                self.sensed["cop"][i] = seen.cop
        for name, v in cmd.record.items():
            if name not in self.extra:
                self.extra[name] = np.full(len(self.t), np.nan)
            self.extra[name][i] = v
        self.n = i + 1
        return i

    def series(self, mass: float) -> Series:
        """The recorded ticks as a :class:`Series`."""
        n = self.n
        return Series(
            t=self.t[:n],
            com=self.com[:n],
            com_vel=self.com_vel[:n],
            ang_mom=self.ang_mom[:n],
            cop=self.cop[:n],
            support_dist=self.support_dist[:n],
            support_centroid=self.support_centroid[:n],
            support=self.support[:n],
            points={k: v[:n] for k, v in self.points.items()},
            step_required={k: v[:n] for k, v in self.step.items()},
            valid={k: v[:n] for k, v in self.valid.items()},
            feet=self.feet[:n],
            corners=self.corners[:n],
            pelvis_z=self.pelvis_z[:n],
            contact=self.contact[:n],
            phase=self.phase[:n],
            qp_status=self.qp[:n],
            torque_ratio=self.torque[:n],
            mass=mass,
            qpos=None if self.qpos is None else self.qpos[:n],
            qvel=None if self.qvel is None else self.qvel[:n],
            extra={k: v[:n] for k, v in self.extra.items()},
            sensed={k: v[:n] for k, v in self.sensed.items()},
        )


def _nonfoot_contact(sim: _Sim) -> str:
    """Name of a non-foot robot geom touching the floor, "" when none."""
    d = sim.d
    if not d.ncon:
        return ""
    g1, g2 = d.contact.geom1, d.contact.geom2  # (ncon,)
    floor, other = sim.floor, sim.other
    hit = (floor[g1] & other[g2]) | (floor[g2] & other[g1])
    if not hit.any():
        return ""
    c = int(np.argmax(hit))
    g = int(g2[c]) if other[g2[c]] else int(g1[c])
    return mujoco.mj_id2name(sim.m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"


def _config_columns(cfg: TrialConfig, index: int, run: TrialConfig | None = None) -> dict[str, Any]:
    """The configuration columns; ``run`` is the resolved trial that ran (None: never set up)."""
    p = cfg.push
    ts = (run or cfg).timestep
    rate = math.nan if ts is None else 1.0 / ((run or cfg).substeps * ts)
    return {
        "trial_id": cfg.trial_id,
        "index": index,
        "model": cfg.model,
        "stance": cfg.stance,
        "estimator": cfg.estimator,
        "policy": cfg.policy,
        "stepping": cfg.stepping,
        "push_kind": p.kind,
        "push_body": p.body or "",
        "direction_deg": p.direction,
        "magnitude": p.magnitude,
        "magnitude_unit": p.unit,
        "push_duration_s": p.duration,
        "push_start_s": p.start,
        **_push2_columns(cfg),
        "seed": cfg.seed,
        **_sensing_columns(cfg),
        "timestep_s": math.nan if ts is None else ts,
        "control_rate_hz": rate,
        "duration_s": cfg.duration,
        "settle_max_s": cfg.settle_max,
        "slope_deg": cfg.slope,
        "slope_direction_deg": cfg.slope_direction,
    }


def _push2_columns(cfg: TrialConfig) -> dict[str, Any]:
    """The second push's configuration columns (empty without one)."""
    p2 = cfg.push2
    if p2 is None:
        return {"push2_after": "", "push2_delay_s": math.nan, "push2_kind": "",
                "push2_direction_deg": math.nan, "push2_magnitude": math.nan,
                "push2_magnitude_unit": "", "push2_duration_s": math.nan,
                "push2_body": ""}  # fmt: skip
    return {"push2_after": p2.after, "push2_delay_s": p2.delay, "push2_kind": p2.kind,
            "push2_direction_deg": p2.direction, "push2_magnitude": p2.magnitude,
            "push2_magnitude_unit": str(p2.magnitude_unit), "push2_duration_s": p2.duration,
            "push2_body": p2.body or ""}  # fmt: skip


def _sensing_columns(cfg: TrialConfig) -> dict[str, Any]:
    """What the controller and the estimators saw: the state delay and the noise levels."""
    z = cfg.sensing
    return {"state_delay_s": z.delay, "state_noise_com_m": z.com,
            "state_noise_com_vel_mps": z.com_vel, "state_noise_angmom": z.angular_momentum,
            "state_noise_cop_m": z.cop, "state_noise_qpos_rad": z.qpos,
            "state_noise_qvel_radps": z.qvel}  # fmt: skip


def _empty_outcome(names: tuple[str, ...] | list[str]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "mass_kg": math.nan,
        "push_force_n": math.nan,
        "impulse_ns": math.nan,
        "push_dv_mps": math.nan,
        "push2_outcome": "",
        "push2_trigger_s": math.nan,
        "push2_start_s": math.nan,
        "push2_foot": "",
        "push2_force_n": math.nan,
        "push2_impulse_ns": math.nan,
        "push2_dv_mps": math.nan,
        "com_dv_measured_mps": math.nan,
        "status": "error",
        "stop_reason": "exception",
        "message": "",
        "recovered": None,
        "settle_time_s": math.nan,
        "rest_time_s": math.nan,
        "fell": None,
        "fall_rule": "",
        "fall_time_s": math.nan,
        "n_steps": None,
        "stepped": None,
        "recovery_time_s": math.nan,
        "max_com_excursion_m": math.nan,
        "final_com_offset_m": math.nan,
        "final_com_speed_mps": math.nan,
        "peak_torque_ratio": math.nan,
        "qp_relaxed": None,
        "qp_held": None,
        "sim_time_s": math.nan,
        "wall_time_s": math.nan,
        "ref_kind": "none",
        "ref_x": math.nan,
        "ref_y": math.nan,
    }
    for e in names:
        row.update(
            {
                f"{e}_step_call_s": math.nan,
                f"{e}_pred_x": math.nan,
                f"{e}_pred_y": math.nan,
                f"{e}_pred_err_m": math.nan,
            }
        )
    return row


def error_row(
    cfg: TrialConfig,
    index: int,
    message: str,
    wall: float = math.nan,
    *,
    stop_reason: str = "exception",
    run: TrialConfig | None = None,
) -> dict[str, Any]:
    """Build the results row of a trial that raised or could not settle: status ``error``.

    Args:
        cfg: The trial as given.
        index: Position in the sweep.
        message: What happened (one line is kept).
        wall: Wall time [s].
        stop_reason: ``"exception"`` or ``"not_settled"``.
        run: The resolved trial, when the model was set up (records the timestep used).
    """
    row = {**_config_columns(cfg, index, run), **_empty_outcome(estimators.available())}
    row["message"] = " ".join(str(message).split())[:500]
    row["stop_reason"] = stop_reason
    row["wall_time_s"] = wall
    return row


def _torque_limits(model: mujoco.MjModel) -> np.ndarray:
    lim = np.full(model.nu, np.inf)
    for i in range(model.nu):
        cands = []
        if model.actuator_ctrllimited[i]:
            cands.append(np.abs(model.actuator_ctrlrange[i]).max() * abs(model.actuator_gear[i, 0]))
        if model.actuator_forcelimited[i]:
            cands.append(np.abs(model.actuator_forcerange[i]).max())
        if cands:
            lim[i] = min(cands)
    return lim


def _seed_perturbation(model: mujoco.MjModel, data: mujoco.MjData, cfg: TrialConfig) -> None:
    if cfg.perturbation <= 0.0:
        return
    rng = np.random.default_rng(cfg.seed)
    joint_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    dofs = [i for i in range(model.nv) if int(model.jnt_type[model.dof_jntid[i]]) in joint_dof]
    data.qvel[dofs] += rng.normal(0.0, cfg.perturbation, len(dofs))


def run_trial(
    cfg: TrialConfig,
    index: int = 0,
    *,
    record: bool = False,
    controller_factory: ControllerFactory | None = None,
) -> TrialResult:
    """Run one trial and score it; never raises for a failing simulation or controller.

    Args:
        cfg: The trial.
        index: Position in the sweep (stored in the row).
        record: Keep the time series (``TrialResult.series``, with ``qpos``/``qvel`` for a
            replay) for plotting or parquet output.
        controller_factory: ``f(robot, cfg) -> controllers.Controller``; default: the one
            ``cfg.controller_name`` names (the reference ``BalanceController``).

    Returns:
        The row (``bench.schema`` columns) and, if ``record``, the series and step events.

    """
    wall0 = time.perf_counter()
    sim: _Sim | None = None
    try:
        factory = controller_factory or resolve_controller(cfg.controller_name)
        sim = _setup(cfg)
        ctrl = factory(sim.robot, sim.cfg)
        ctrl.reset(sim.d, cfg.stance)
        t_settle = _settle(sim, ctrl)
        _start_clock(sim)
        out = _run(cfg, index, record, sim, ctrl, t_settle, wall0)
        assert isinstance(out, TrialResult)  # never paused
        return out
    except SettleError as exc:  # the push never came: the trial fails with the reason
        row = error_row(cfg, index, f"not settled: {exc}", time.perf_counter() - wall0,
                        stop_reason="not_settled", run=None if sim is None else sim.cfg)
        row["settle_time_s"] = exc.time
        return TrialResult(row)
    except Exception as exc:  # recorded, the sweep goes on
        msg = f"{type(exc).__name__}: {exc}"
        run = None if sim is None else sim.cfg
        return TrialResult(error_row(cfg, index, msg, time.perf_counter() - wall0, run=run))


#: Paused preludes of forced-step trials, per process (most recent last): key -> branch.
_BRANCHES: OrderedDict[str, _Branch] = OrderedDict()
BRANCH_CACHE = 4  # preludes kept per process (a capture-region search runs one state at a time)


def _prelude_key(cfg: TrialConfig) -> str:
    """What the prelude of a forced-step trial depends on: all but the forced step's place."""
    ctrl = dataclasses.replace(cfg.controller, forced_foot="left", forced_x=0.0, forced_y=0.0)
    return dataclasses.replace(cfg, controller=ctrl).trial_id


def run_forced_trial(cfg: TrialConfig) -> TrialResult:
    """A forced-step trial (``controller.forced_*``) branched from its cached prelude.

    The rollouts of a capture-region search differ only in where the forced step lands, and
    the trial is deterministic: up to the lift-off everything is the same. So the first
    rollout of a state in this process runs setup, settle and the trial clock up to two
    control ticks before ``forced_time`` and keeps that paused state; each rollout continues
    it in a forked child process (``os.fork``: an exact copy of everything, the controller's
    preallocated views into its own buffers included, which a deep copy would break), sets its
    own forced target there, and sends its row back through a pipe. The row is the one
    :func:`run_trial` gives (tested column for column) except ``wall_time_s``, the branch's
    own. Falls back to :func:`run_trial` without ``os.fork``, for a controller without the
    reference ``cfg`` (a :class:`~controllers.ControllerConfig`), or for a trial that ends
    before the lift-off.
    """
    wall0 = time.perf_counter()
    if not cfg.controller.forced_foot or not hasattr(os, "fork"):
        return run_trial(cfg)
    key = _prelude_key(cfg)
    br = _BRANCHES.get(key)
    if br is None:
        try:
            br = _prelude(cfg)
        except Exception:  # run_trial records the failure with its reason
            br = None
        if br is None:
            return run_trial(cfg)
        _BRANCHES[key] = br
        while len(_BRANCHES) > BRANCH_CACHE:
            _BRANCHES.popitem(last=False)
    _BRANCHES.move_to_end(key)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: continue the paused trial with this rollout's forced step
        code = 0
        try:
            os.close(r)
            row = _continue(cfg, br, wall0)
            with os.fdopen(w, "wb") as f:
                pickle.dump(row, f)
        except BaseException:  # the parent sees an empty pipe and runs the trial whole
            code = 1
        finally:
            os._exit(code)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        data = f.read()
    os.waitpid(pid, 0)
    if not data:
        return run_trial(cfg)
    return TrialResult(pickle.loads(data))


def _continue(cfg: TrialConfig, br: _Branch, wall0: float) -> dict[str, Any]:
    """In the forked child: set the rollout's forced step, run the rest of the trial, the row."""
    run = cfg.resolved(br.sim.dt)
    ccfg = getattr(br.ctrl, "cfg", None)
    for f in ("forced_foot", "forced_x", "forced_y"):  # frozen, but this copy is the child's
        object.__setattr__(ccfg, f, getattr(run.controller, f))
    if ccfg != run.controller:
        raise ConfigError("the rollout differs from its prelude beyond the forced step")
    br.sim.cfg = run
    try:
        out = _run(cfg, 0, False, br.sim, br.ctrl, br.t_settle, wall0, resume=br)
    except Exception as exc:  # recorded, the search goes on
        msg = f"{type(exc).__name__}: {exc}"
        return error_row(cfg, 0, msg, time.perf_counter() - wall0, run=run)
    assert isinstance(out, TrialResult)
    return out.row


def _prelude(cfg: TrialConfig) -> _Branch | None:
    """Setup, settle and the trial clock up to just before the forced lift-off (or None)."""
    factory = resolve_controller(cfg.controller_name)
    sim = _setup(cfg)
    ctrl = factory(sim.robot, sim.cfg)
    if not isinstance(getattr(ctrl, "cfg", None), ControllerConfig):
        return None
    ctrl.reset(sim.d, cfg.stance)
    t_settle = _settle(sim, ctrl)
    _start_clock(sim)
    t0 = float(sim.d.time)
    sub = sim.substeps
    k_lift = math.ceil((cfg.controller.forced_time - t0 - 1e-9) / sim.dt)
    pause = max((k_lift // sub - 2) * sub, 0)  # two control ticks early
    out = _run(cfg, 0, False, sim, ctrl, t_settle, time.perf_counter(), pause_at=pause)
    return out if isinstance(out, _Branch) else None


def check_controller(cfg: TrialConfig, controller_factory: ControllerFactory | None = None) -> None:
    """Check that ``cfg``'s controller can drive its model: build both, reset, one tick.

    What :func:`run_trial` does before its first tick (load the model at the stance's keyframe,
    resolve the timestep, build the controller, reset it, build the push), then one control
    tick whose command must be finite and of shape ``(nu,)``. A CLI calls this once per model
    before a sweep instead of writing one error row per trial.

    Raises:
        PushbenchError: one line naming the model and what failed (a ``ConfigError``,
            ``ModelError`` or ``ControllerError``; any other exception is re-raised as a
            ``ControllerError``).
    """
    label = Path(cfg.model).stem if cfg.model.endswith(".xml") else cfg.model
    where = f"model {label!r} (stance {cfg.stance}, controller {cfg.controller_name})"
    try:
        factory = controller_factory or resolve_controller(cfg.controller_name)
        sim = _setup(cfg)
        ctrl = factory(sim.robot, sim.cfg)
        ctrl.reset(sim.d, cfg.stance)
        _second_push(sim, Push(cfg.push, sim.m, sim.robot.info.pelvis_body, sim.mass))
        mujoco.mj_step1(sim.m, sim.d)
        cmd = ctrl.tick(sim.d, *sim.measure(sim.d))
        u = np.asarray(getattr(cmd, "ctrl", None), dtype=float)
        if u.shape != (sim.m.nu,) or not np.isfinite(u).all():
            raise ControllerError(
                f"the first command is not {sim.m.nu} finite controls (got shape {u.shape})"
            )
    except ConfigError:
        raise
    except PushbenchError as exc:
        raise type(exc)(f"{where}: {' '.join(str(exc).split())}") from None
    except Exception as exc:
        raise ControllerError(
            f"{where}: cannot be driven: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None


@dataclass
class Settled:
    """A robot at rest under its controller, where a trial's clock would start (no push yet).

    Attributes:
        cfg: The resolved trial (its timestep is the one used).
        robot: The ``models.Robot``.
        data: The simulation at the settled state (``mj_forward`` done; ``data.time`` is the
            settle time: the controller's clock runs on from the keyframe).
        controller: The controller after settling (reset at the keyframe, as in a trial).
        extractor: The harness's state extractor (updated at the settled state).
        state: The centroidal state at the settled state.
        settle_time: Simulated time the settling took [s].
    """

    cfg: TrialConfig
    robot: Any
    data: mujoco.MjData
    controller: Controller
    extractor: StateExtractor
    state: CentroidalState
    settle_time: float


def settle_robot(cfg: TrialConfig, controller_factory: ControllerFactory | None = None) -> Settled:
    """Set ``cfg`` up and settle it as :func:`run_trial` does, without perturbation or push.

    Raises:
        SettleError: the robot does not come to rest within ``cfg.settle_max``.
        PushbenchError: the model or the controller cannot be built.
    """
    factory = controller_factory or resolve_controller(cfg.controller_name)
    sim = _setup(cfg)
    ctrl = factory(sim.robot, sim.cfg)
    ctrl.reset(sim.d, cfg.stance)
    t_settle = _settle(sim, ctrl)
    d = sim.d
    mujoco.mj_forward(sim.m, d)
    ex = sim.measure.extractor
    return Settled(sim.cfg, sim.robot, d, ctrl, ex, ex.extract(d), t_settle)


def _setup(cfg: TrialConfig) -> _Sim:
    """Load the robot at the stance's keyframe (the model's timestep unless asked), the probes."""
    robot = cfg.load_robot()
    m = robot.model
    run = cfg.resolved(float(m.opt.timestep))
    assert run.timestep is not None
    m.opt.timestep = run.timestep
    info_m = robot.info
    d = robot.make_data(keyframe=models.STANCES[cfg.stance].keyframe)
    mujoco.mj_forward(m, d)

    obj = mujoco.mjtObj
    pelvis_id = mujoco.mj_name2id(m, obj.mjOBJ_BODY, info_m.pelvis_body)
    feet_ids = [
        mujoco.mj_name2id(m, obj.mjOBJ_BODY, info_m.feet[s].body) for s in ("left", "right")
    ]
    sole = np.stack([np.asarray(info_m.feet[s].sole_corners, float) for s in ("left", "right")])
    foot_ids = [
        mujoco.mj_name2id(m, obj.mjOBJ_GEOM, g)
        for s in ("left", "right")
        for g in info_m.feet[s].geoms
    ]
    floor = m.geom_bodyid == 0
    other = ~floor
    slope = _slope_of(_ground_of(robot))
    other[foot_ids] = False
    # MuJoCo's instability warnings: it resets the state (bad qpos/qvel/qacc) or zeroes the
    # controls (bad ctrl) and goes on, so each counts as a divergence of the trial
    warns = {
        int(w): w.name[len("mjWARN_") :].lower()
        for w in (
            mujoco.mjtWarning.mjWARN_BADQPOS,
            mujoco.mjtWarning.mjWARN_BADQVEL,
            mujoco.mjtWarning.mjWARN_BADQACC,
            mujoco.mjtWarning.mjWARN_BADCTRL,
        )
    }
    measure = Measurement(robot)
    sensor = None
    if run.sensing.on:  # only then: the true state, now, otherwise (bit for bit)
        dt_ctrl = run.substeps * run.timestep
        sensor = Sensor(robot, run.sensing, dt_ctrl, run.seed, measure.estimators)
    return _Sim(
        cfg=run,
        robot=robot,
        m=m,
        d=d,
        dt=run.timestep,
        substeps=run.substeps,
        mass=float(np.sum(m.body_mass)),
        pelvis_id=pelvis_id,
        feet_ids=feet_ids,
        sole_b=np.ascontiguousarray(sole.transpose(0, 2, 1)),
        floor=floor,
        other=other,
        z_min=cfg.fall_height * _floor_height(slope, d.xpos[pelvis_id]),
        slope=slope,
        tau_lim=_torque_limits(m),
        gear=m.actuator_gear[:, 0].copy(),
        measure=measure,
        warns=warns,
        warn0={w: int(d.warning[w].number) for w in warns},
        sensor=sensor,
    )


def _ground_of(robot: Any) -> tuple[np.ndarray, np.ndarray]:
    """The floor plane (point, unit normal) of ``robot``, as the state extraction reads it."""
    ex = StateExtractor(robot)
    return ex.ground_point, ex.ground_normal


def _slope_of(ground: tuple[np.ndarray, np.ndarray]) -> Any:
    """The :class:`estimators.plane.Slope` of a tilted floor, None for a level one."""
    (px, py, pz), (nx, ny, nz) = ground[0].tolist(), ground[1].tolist()
    if nx == 0.0 and ny == 0.0:
        return None
    return Slope(px, py, pz, -nx / nz, -ny / nz, ground[1])


def _floor_height(slope: Any, p: np.ndarray) -> float:
    """Height of ``p`` for the fall rule: z on a level floor, vertical height above a tilted one."""
    x, y, z = (float(v) for v in p)
    return z if slope is None else slope.height(x, y, z)


def _pelvis_height(sim: _Sim) -> float:
    if sim.slope is None:  # level floor: the pelvis z, as always (no per-tick cost)
        return float(sim.d.xpos[sim.pelvis_id, 2])
    return _floor_height(sim.slope, sim.d.xpos[sim.pelvis_id])


def _support_dist(sim: _Sim | None, state: CentroidalState) -> float:
    """Signed distance of the COM's ground projection to the support [m] (+ inside).

    In the plane on a tilted floor (its in-plane distance, estimators.plane), horizontal on a
    level one.
    """
    if (sim is not None and sim.slope is None) or is_flat(state):
        return float(state.hull.signed_distance(state.com))
    slope = Slope.from_state(state) if sim is None or sim.slope is None else sim.slope
    cx, cy, _ = state.com.tolist()
    return slope.signed_distance(slope.polygon(state.hull), cx, cy)


def _end_check(
    sim: _Sim, pelvis_z: float, contact: str, ctrl: Controller, t0: float = 0.0
) -> tuple[str, str, str]:
    """After a tick: ``(fall_rule, status, message)``; a non-empty rule or status ends it.

    ``t0``: the start of the trial clock on MuJoCo's (the message's time is on the trial clock).
    """
    d = sim.d
    rule = scoring.fall_rule(pelvis_z, sim.z_min, contact)
    if rule:
        return rule, "fell", ""
    fired = [n for w, n in sim.warns.items() if d.warning[w].number > sim.warn0[w]]
    if fired or not np.isfinite(d.qvel).all() or getattr(ctrl, "diverged", False):
        if fired:
            message = f"MuJoCo warning {', '.join(fired)} (state reset or controls zeroed)"
        else:
            message = "non-finite state or controller NaN"
        return "", "diverged", message + f" at t={d.time - t0:.4f} s"
    return "", "", ""


def _rest_now(state: CentroidalState | None) -> bool:
    """The rest condition on one tick's state (no state: not at rest)."""
    if state is None:
        return False
    v = state.com_vel
    speed = math.hypot(float(v[0]), float(v[1]))
    return scoring.at_rest(speed, _support_dist(None, state))


def _control_tick(
    sim: _Sim, ctrl: Controller
) -> tuple[CentroidalState | None, dict[str, BalancePoint], Command]:
    """One control tick up to ``mj_step2``: measure once, the controller, ``data.ctrl``.

    ``mj_step1``, the state extracted once and every estimator on it, the controller's command
    written to ``data.ctrl``; the caller records and calls ``mj_step2``.
    """
    mujoco.mj_step1(sim.m, sim.d)
    if sim.sensor is None:
        state, points = sim.measure(sim.d)
        cmd = ctrl.tick(sim.d, state, points)
    else:  # the controller and the estimators see the sensed state (bench.sensing)
        state = sim.measure.state(sim.d)  # the truth: recorded and scored
        view, seen, points = sim.sensor.sense(sim.d, state)
        cmd = ctrl.tick(view, seen, points)
    sim.d.ctrl[:] = cmd.ctrl
    return state, points, cmd


def _settle(sim: _Sim, ctrl: Controller) -> float:
    """Stand under the controller from the keyframe until still; return the time taken [s].

    The rest rule of the trial (:func:`bench.scoring.at_rest` held :data:`scoring.REST_HOLD`)
    with the COM moving at most :data:`scoring.STILL_DRIFT` over the hold, at most
    ``settle_max`` [s]; 0 when ``settle_max`` is 0 (no settling).

    Raises:
        SettleError: not at rest within ``settle_max``, or a fall or divergence meanwhile.
    """
    cap = sim.cfg.settle_max
    if cap <= 0.0:
        return 0.0
    m, d, sub, dt = sim.m, sim.d, sim.substeps, sim.dt
    watch = scoring.RestWatch(scoring.REST_HOLD)
    state: CentroidalState | None = None
    g0 = (0.0, 0.0)  # the COM where the current run of the rest condition started [m]
    n = round(cap / dt)
    for k in range(n):
        if k % sub:
            mujoco.mj_step(m, d)
            continue
        state, _, _ = _control_tick(sim, ctrl)
        mujoco.mj_step2(m, d)
        rule, status, message = _end_check(sim, _pelvis_height(sim), _nonfoot_contact(sim), ctrl)
        t = round(k * dt, 12)
        if rule:
            raise SettleError(f"fell while settling from the keyframe ({rule}) at t={t:.3f} s", t)
        if status:
            raise SettleError(f"diverged while settling from the keyframe: {message}", t)
        fired = watch.update(t, _rest_now(state))
        if state is None or math.isnan(watch.since):
            continue
        gx, gy = float(state.com[0]), float(state.com[1])
        if watch.since == t:  # a run of the rest condition starts: the COM there
            g0 = (gx, gy)
        if fired:
            if math.hypot(gx - g0[0], gy - g0[1]) <= scoring.STILL_DRIFT:
                return round((k + 1) * dt, 12)
            watch.since, g0 = t, (gx, gy)  # at rest but drifting: the hold starts again
    if state is None:
        why = "no centroidal state could be extracted"
    else:
        v = state.com_vel
        why = (
            f"COM speed {math.hypot(float(v[0]), float(v[1])):.3f} m/s (rest: < "
            f"{scoring.SETTLE_SPEED:g}, moving at most {scoring.STILL_DRIFT:g} m over the hold), "
            f"COM {state.hull.signed_distance(state.com):+.3f} m inside the support polygon "
            "(rest: > 0)"
        )
    raise SettleError(
        f"not at rest {scoring.REST_HOLD:g} s within settle_max {cap:g} s from the keyframe "
        f"({why}); raise settle_max or check the keyframe",
        round(n * dt, 12),
    )


def _start_clock(sim: _Sim) -> None:
    """Start the trial clock at the settled state: the seeded perturbation, the warning counts."""
    m, d = sim.m, sim.d
    _seed_perturbation(m, d, sim.cfg)
    mujoco.mj_forward(m, d)
    sim.warn0.update({w: int(d.warning[w].number) for w in sim.warns})


@dataclasses.dataclass
class _Branch:
    """A trial paused at the top of physics step ``k``: all its loop needs to go on."""

    k: int
    sim: _Sim
    ctrl: Controller
    push: Push
    push2: SecondPush | None
    rec: _Recorder
    watch: scoring.RestWatch
    t0: float
    t_settle: float


def _run(
    cfg: TrialConfig, index: int, record: bool, sim: _Sim, ctrl: Controller, t_settle: float,
    wall0: float, pause_at: int = -1, resume: _Branch | None = None,
) -> TrialResult | _Branch:  # fmt: skip
    """The trial clock's loop; paused (a :class:`_Branch`) at step ``pause_at`` if reached."""
    m, d, dt, sub = sim.m, sim.d, sim.dt, sim.substeps
    t0 = float(d.time)  # MuJoCo's time at the start of the trial clock (= the settle time)
    push = Push(cfg.push, m, sim.robot.info.pelvis_body, sim.mass)
    push2 = _second_push(sim, push)
    n_phys = round(float(cfg.duration or 0.0) / dt)  # resolved by TrialConfig: never None
    rec = _Recorder(n_phys // sub + 1, tuple(sim.measure.estimators), sim, record)
    rule, status, message, reason = "", "", "", "max_time"
    watch = scoring.RestWatch(scoring.REST_HOLD, t_from=push.t_end)
    k0 = 0
    if resume is not None:
        k0, push, push2, rec, watch = resume.k, resume.push, resume.push2, resume.rec, resume.watch
        t0, t_settle = resume.t0, resume.t_settle
    for k in range(k0, n_phys):
        if k == pause_at:
            return _Branch(k, sim, ctrl, push, push2, rec, watch, t0, t_settle)
        push.before_step(d, k)
        if push2 is not None:
            push2.before_step(d, k)
        if k % sub:
            mujoco.mj_step(m, d)
            continue
        state, points, cmd = _control_tick(sim, ctrl)
        # exact tick grid on the trial clock (d.time accumulates rounding)
        t = round(k * dt, 12)
        i = rec.record(sim, t, state, points, cmd)
        if push2 is not None:  # the lift-off trigger reads the harness's contacts of this tick
            push2.observe(k, sim.measure.extractor.contacts.touching)
            watch.t_from = max(push.t_end, push2.t_end)  # at rest only after both pushes
        mujoco.mj_step2(m, d)
        rule, status, message = _end_check(
            sim, float(rec.pelvis_z[i]), rec.contact[i], ctrl, t0
        )
        if rule or status:
            reason = "fall" if rule else "divergence"
            break
        speed = math.hypot(float(rec.com_vel[i, 0]), float(rec.com_vel[i, 1]))
        if watch.update(t, scoring.at_rest(speed, float(rec.support_dist[i]))):
            status, reason = scoring.RECOVERED, "at_rest"
            break
    push.clear(d)
    if push2 is not None:
        push2.clear(d)
    rest_t = watch.since if status == scoring.RECOVERED else math.nan
    res = _score(cfg, index, sim, rec, ctrl, push, rule, status or "unsettled", reason,
                 message, t0, t_settle, rest_t, wall0)  # fmt: skip
    if push2 is not None:
        res.row.update(push2.summary())
    return res


def _second_push(sim: _Sim, first: Push) -> SecondPush | None:
    """The trial's second push (None without one), bound to its model and the harness's feet."""
    spec = sim.cfg.push2
    if spec is None:
        return None
    feet = sim.measure.extractor.feet
    return SecondPush(spec, first, sim.m, sim.robot.info.pelvis_body, sim.mass, feet)


def _score(
    cfg: TrialConfig, index: int, sim: _Sim, rec: _Recorder, ctrl: Controller, push: Push,
    rule: str, status: str, reason: str, message: str, t0: float, t_settle: float,
    rest_t: float, wall0: float,
) -> TrialResult:  # fmt: skip
    """The results row of a finished trial (``t0``: the trial clock's start on MuJoCo's)."""
    if rec.n:  # the centroid of the last support polygon (every tick's when recording)
        last = rec.last_hull
        rec.support_centroid[rec.n - 1] = last.centroid if last is not None else np.nan
    s = rec.series(sim.mass)
    steps = [
        _on_clock(e, t0)
        for e in list(getattr(ctrl, "steps", []))
        if _landed(e) and float(e.t_trigger) >= t0 - 1e-9  # steps while settling do not count
    ]
    row = {
        **_config_columns(cfg, index, sim.cfg),
        **_empty_outcome(tuple(sim.measure.estimators)),
    }
    row.update(push.summary())
    fell = bool(rule)
    fall_t = float(rec.t[rec.n - 1]) if fell else math.nan
    recovered = status == scoring.RECOVERED
    row.update(
        mass_kg=sim.mass,
        status=status,
        stop_reason=reason,
        message=message,
        recovered=recovered,
        settle_time_s=t_settle,
        rest_time_s=rest_t,
        fell=fell,
        fall_rule=rule,
        fall_time_s=fall_t,
        n_steps=len(steps),
        stepped=bool(steps),
        sim_time_s=round(float(sim.d.time) - t0, 9),
    )
    fb = dict(getattr(ctrl, "fallbacks", {}) or {})
    row["qp_relaxed"] = int(fb.get("relaxed", 0))
    row["qp_held"] = int(fb.get("held", 0))
    row.update(score_series(s, push.t_start, push.t_end, push.direction, steps, recovered,
                            slope=sim.slope))  # fmt: skip
    # the recovery time is the rest time's (NaN unless recovered): the same rule, one source
    row["recovery_time_s"] = rest_t - push.t_start if recovered else math.nan
    row["wall_time_s"] = time.perf_counter() - wall0
    return TrialResult(row, s if record_full(rec) else None, steps if record_full(rec) else None)


def record_full(rec: _Recorder) -> bool:
    """Whether the recorder kept the full series."""
    return rec.full


def _on_clock(event: Any, t0: float) -> Any:
    """A copy of a step event with its times on the trial clock (the event itself if it cannot)."""
    if t0 == 0.0 or not dataclasses.is_dataclass(event) or isinstance(event, type):
        return event
    try:
        ev: Any = event
        return dataclasses.replace(
            ev, t_trigger=float(ev.t_trigger) - t0, t_touchdown=float(ev.t_touchdown) - t0
        )
    except (TypeError, ValueError):
        return event


def _landed(event: Any) -> bool:
    td = getattr(event, "t_touchdown", None)
    landed = getattr(event, "landed", None)
    return td is not None and landed is not None and math.isfinite(float(td))


def score_series(
    s: Series,
    t_push: float,
    t_push_end: float,
    direction: np.ndarray,
    steps: list[Any],
    recovered: bool = True,
    *,
    slope: Any = None,
) -> dict[str, Any]:
    """Scores of a recorded series (the outcome columns of the row except status and fall).

    On a tilted floor (``slope``, an :class:`estimators.plane.Slope`) the distances are in the
    floor's plane: the COM excursion and final offset of its ground projection, and the
    prediction errors (the points' and the reference's coordinates stay world x, y).

    Args:
        s: The series.
        t_push: Push start [s].
        t_push_end: Push end [s].
        direction: Unit push direction (3,).
        steps: Landed StepEvents in order.
        recovered: False when the trial did not come to rest (fell, diverged, unsettled): no
            recovery time, no rest reference for the predictions.
        slope: The tilted floor's plane, None on a level floor (horizontal distances).

    """
    out: dict[str, Any] = {}
    if len(s.t) == 0:
        return out
    speed = np.linalg.norm(s.com_vel[:, :2], axis=1)
    out["com_dv_measured_mps"] = scoring.measured_dv(s.t, s.com_vel, direction, t_push, t_push_end)
    rec_t = scoring.recovery_time(s.t, s.support_dist > 0.0, speed, t_push, t_push_end)
    out["recovery_time_s"] = rec_t if recovered else math.nan
    com_q = s.com[:, :2] if slope is None else _chart(slope, s.com[:, :2])
    out["max_com_excursion_m"] = scoring.max_excursion(s.t, com_q, t_push)
    cen_q = s.support_centroid[-1:] if slope is None else _chart(slope, s.support_centroid[-1:])
    out["final_com_offset_m"] = float(np.linalg.norm(com_q[-1] - cen_q[0]))
    out["final_com_speed_mps"] = float(speed[-1])
    out["peak_torque_ratio"] = float(np.max(s.torque_ratio))
    kind, ref, preds = scoring.prediction_reference(
        s.t, s.points, steps, s.com[-1, :2] if recovered else None, t_push_end
    )
    out["ref_kind"], out["ref_x"], out["ref_y"] = kind, float(ref[0]), float(ref[1])
    for name in s.points:
        out[f"{name}_step_call_s"] = scoring.first_step_call(s.t, s.step_required[name], t_push)
        p = preds[name]
        out[f"{name}_pred_x"], out[f"{name}_pred_y"] = float(p[0]), float(p[1])
        dq = p - ref if slope is None else _chart(slope, np.vstack([p, ref]))
        out[f"{name}_pred_err_m"] = float(
            np.hypot(*dq) if slope is None else np.hypot(*(dq[0] - dq[1]))
        )
    return out


def _chart(slope: Any, xy: np.ndarray) -> np.ndarray:
    """(n, 2) in-plane coordinates of horizontal points (``Slope.chart``, vectorised)."""
    d = np.asarray(xy, dtype=float) - [slope.px, slope.py]
    s_ = np.array([slope.sx, slope.sy])
    c = (d @ s_) / (1.0 + math.sqrt(1.0 + s_ @ s_))
    return d + c[:, None] * s_
