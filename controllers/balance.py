"""The whole-body QP balance controller with estimator feedback and stepping.

Per control tick (the harness does ``mj_step1; ctrl.tick(d); mj_step2``):

1. NaN guard: a non-finite ``qpos``/``qvel`` ends the trial (``diverged``), zero torques.
2. The harness has extracted the state and evaluated every registered estimator
   (``state``, ``points``: see :mod:`controllers.protocol`); this controller reads them.
3. MuJoCo quantities (:class:`~controllers.quantities.Quantities`).
4. Stepping logic (trigger, live target, swing reference, touchdown).
5. Momentum reference from the policy (Fig. 6a ``com`` / 6b ``estimator``).
6. QP build (tasks -> (H, c), constraints -> rows/bounds) and solve by name; on failure a
   relaxed QP (torque and joint limits dropped, torques penalised and clipped), then the last
   torques are held. Nothing raises out of :meth:`BalanceController.tick`.
7. Torques ``tau = M_a qdd + h_a - J_a^T f`` written to ``data.ctrl``.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from estimators import BalancePoint, CentroidalState
from estimators.errors import ConfigError, ControllerError
from estimators.geometry import ConvexPolygon
from models.stances import STANCES
from models.state import StateExtractor

from .config import ControllerConfig
from .constraints import (
    ContactNoSlip,
    FloatingBaseDynamics,
    ForceBounds,
    FrictionCone,
    JointLimitBounds,
    ProblemLayout,
    TorqueLimits,
    as_index,
)
from .planner import StepPlanner
from .policies import POLICIES, MomentumPolicy
from .protocol import Command
from .qp import QPData, QPSolver
from .quantities import FOOT_NAMES, Quantities, RobotLayout
from .stepping import StepEvent, yaw_of
from .tasks import PostureTask, TaskStack, _orientation_error

__all__ = ["BalanceController", "TickInfo"]

_FAULTS = ("torque_limits", "conflict", "solver_error")
_add = np.add.reduce  # the sum without ndarray.sum's Python-level wrapper


@dataclass(kw_only=True)
class TickInfo(Command):
    """What one control tick saw and did (a :class:`~controllers.protocol.Command` and more).

    Attributes:
        ctrl: (nu,) controls written to ``data.ctrl`` (``tau / gear``).
        time: Simulation time [s].
        state: The centroidal state (None when the state could not be built).
        points: Every estimator's balance point, name -> BalancePoint.
        phase: ``"double"``, ``"single_left"`` or ``"single_right"`` (stance foot named).
        swing_foot: ``"left"``/``"right"`` while a step is in flight, else None.
        target: (3,) live clipped swing target [m] while stepping, else None.
        qp_status: ``"ok"``, ``"relaxed"`` or ``"held"``.
        solve_time: Wall time of the QP solve(s) [s].
        tau: (na,) actuator torques written to ``data.ctrl`` (times gear) [N m].
        qdd: (nv,) QP joint accelerations (NaN when held).
        forces: (8, 3) QP corner forces, left foot corners then right [N] (NaN when held).
        corner_pos: (8, 3) world corner positions used by the QP [m].
        ldot_des: (3,) desired linear momentum rate [N].
        timing: Wall times [s] of the tick's parts: ``quantities``, ``stepping`` (the step
            planner), ``policy`` (the momentum reference), ``build`` (QP build, torques),
            ``solve``, ``total``.
        solver_status: The solver's own status string of the last attempt.
    """

    time: float
    state: CentroidalState | None
    points: Mapping[str, BalancePoint]
    phase: str
    swing_foot: str | None
    target: np.ndarray | None
    qp_status: str
    solve_time: float
    tau: np.ndarray
    qdd: np.ndarray
    forces: np.ndarray
    corner_pos: np.ndarray
    ldot_des: np.ndarray
    timing: dict[str, float] = field(default_factory=dict)
    solver_status: str = ""


class BalanceController:
    """Whole-body QP balance controller (see the module docstring).

    Args:
        robot: A ``models.Robot`` (``model`` with torque actuators, ``info`` with the feet,
            pelvis/torso bodies and upper-body joints).
        config: Settings; default :class:`ControllerConfig()`.

    Raises:
        ConfigError: a bad configuration (names the field and the valid options).
        ControllerError: a model the controller cannot drive (no free base, non-torque
            actuators, missing bodies).

    Attributes:
        steps: List of :class:`StepEvent` (completed and in flight).
        fallbacks: Counts ``{"relaxed": n, "held": n}``.
        diverged: True once a NaN was seen in the state.
        history: Ring buffer (deque) of the last ``config.history`` TickInfo.
    """

    def __init__(self, robot: Any, config: ControllerConfig | None = None) -> None:
        cfg = ControllerConfig() if config is None else config
        if not isinstance(cfg, ControllerConfig):
            raise ConfigError(f"config: expected a ControllerConfig, got {type(cfg).__name__}")
        self.cfg = cfg
        self.robot = robot
        self.model: mujoco.MjModel = robot.model
        m = self.model
        # control period: one tick per mj_step unless the harness runs substeps
        self.dt = float(m.opt.timestep) if cfg.control_dt is None else float(cfg.control_dt)
        self.lay = RobotLayout.from_robot(robot)
        lay = self.lay
        # the floor and the feet's floor contacts (touchdown); the harness extracts the state
        self.extractor = StateExtractor(robot)
        self.point_of = POLICIES[cfg.policy]
        self.quant = Quantities(m, lay)
        self.pl = ProblemLayout(lay, cfg.friction_facets)
        pl = self.pl
        self.qp = QPData(pl.n, pl.m)
        self.solver = QPSolver(cfg.solver, self.qp)

        # constraints
        self.c_dyn = FloatingBaseDynamics(pl, lay)
        self.c_foot = ContactNoSlip(pl, cfg.contact_damping)
        self.c_tau = TorqueLimits(pl, lay)
        self.c_fric = FrictionCone(pl, cfg.mu, cfg.friction_facets, self.extractor.ground_normal)
        self.c_fric.write(self.qp)
        self.c_force = ForceBounds(pl)
        self.c_jl = JointLimitBounds(lay, cfg.joint_limit_horizon, cfg.joint_limit_margin)

        # tasks
        self.tasks = TaskStack(
            lay.nv, pl.nf, lay.na, w_horizontal=cfg.w_linear, w_vertical=cfg.w_vertical,
            w_angular=cfg.w_angular, w_pelvis=cfg.w_pelvis, w_torso=cfg.w_torso,
            w_foot=cfg.w_swing, w_torque=cfg.reg_torque,
        )  # fmt: skip
        act_qadr = np.array(
            [m.jnt_qposadr[m.actuator_trnid[a, 0]] for a in range(m.nu)], dtype=np.intp
        )
        self.act_qadr = act_qadr
        upper = set(lay.upper_dof.tolist())
        self.upper_idx = np.array(
            [k for k, d in enumerate(lay.act_dof.tolist()) if d in upper], dtype=np.intp
        )
        w_post = np.full(lay.na, cfg.w_posture)
        w_post[self.upper_idx] = cfg.w_hold if cfg.hold_upper_body else cfg.w_upper
        self.t_post = PostureTask(lay.act_dof, act_qadr, w_post, cfg.posture_kp, cfg.posture_kd)
        # constant diagonal: regularisation (+ the posture weights, whose linear part varies)
        self.diag = np.full(pl.n, cfg.reg_force)
        self.diag[: lay.nv] = cfg.reg_qdd
        self.diag[lay.act_dof] += w_post
        self.act = as_index(lay.act_dof)
        self.R_pelvis_des = np.eye(3)
        self.R_torso_des = np.eye(3)
        self.policy = MomentumPolicy(cfg, self.dt, lay.foot_length)
        self.planner = StepPlanner(
            cfg, self.dt, self.quant, self._foot_touches, lay.foot_length, lay.foot_width
        )
        self.mg = lay.mass * lay.gravity  # (3,) [N]
        self.fz_min = cfg.min_normal_ratio * lay.mass * float(np.linalg.norm(lay.gravity))
        self._zero3 = np.zeros(3)

        # per-tick buffers
        self.JcT = np.zeros((lay.nv, pl.nf))
        self.tau_dof = np.zeros(lay.na)
        self.tau = np.zeros(lay.na)
        self.lever = np.zeros((8, 3))
        self.a_foot = np.zeros(6)
        self._R_des = np.zeros((3, 3))
        # views made once (the QP, the quantities and their arrays live as long as the controller)
        q, qp = self.quant, self.qp
        self._Jc_t = q.Jc.reshape(pl.nf, lay.nv).T  # (nv, 24) view
        self._corners8 = q.corner_pos.reshape(8, 3)
        self._H_diag = qp.H.reshape(-1)[:: pl.n + 1]  # writable view of diag(H)
        self._A_tau = qp.A[pl.tau]  # (na, n) view (pl.tau is a slice)
        self._c_post = np.zeros(lay.na)  # the posture task's linear cost
        self._J_pelvis_r = q.J_pelvis[3:]
        self._J_torso_r = q.J_torso[3:]
        self._fault: str | None = None
        self._fault_ticks = 0
        self._touch_key: tuple | None = None
        self._touching = np.zeros(2, dtype=bool)
        self.fallbacks = {"relaxed": 0, "held": 0}
        self.diverged = False
        self.history: deque[TickInfo] = deque(maxlen=cfg.history)
        self._reset_done = False

    # the stepping state lives in the planner
    @property
    def stance(self) -> tuple[bool, bool]:
        """``(left on the ground, right on the ground)`` as the QP treats the feet."""
        return self.planner.stance

    @property
    def swing_foot(self) -> int | None:
        """Index of the swinging foot (0 left, 1 right), None in stance."""
        return self.planner.swing_foot

    @property
    def live_target(self) -> np.ndarray:
        """(3,) live swing target [m]."""
        return self.planner.live_target

    @property
    def steps(self) -> list[StepEvent]:
        """Steps of this trial (completed and in flight)."""
        return self.planner.steps

    @property
    def swing(self) -> Any:
        """The swing trajectory."""
        return self.planner.swing

    # ------------------------------------------------------------------------------------
    def reset(self, data: mujoco.MjData, stance: str = "double") -> None:
        """Take ``data``'s current pose as the reference and set the contact state.

        Args:
            data: Simulation data at the starting pose (``mj_forward`` done, e.g. a keyframe).
            stance: ``"double"``, ``"left"`` (stand on the left foot) or ``"right"``.

        Raises:
            ConfigError: unknown stance (lists the valid ones).
        """
        if stance not in STANCES:
            raise ConfigError(f"stance: unknown {stance!r}; valid: {', '.join(STANCES)}")
        m = self.model
        mujoco.mj_forward(m, data)
        self.quant.update(data)
        q = self.quant
        support = STANCES[stance].support
        self.t_post.set_reference(data.qpos)
        self.R_pelvis_des = q.R_pelvis.copy()
        self.R_torso_des = q.R_torso.copy()
        self.z_com0 = float(data.subtree_com[1, 2])
        self.ground_z = float(self.extractor.ground_point[2])
        # sole heights when standing (for landing): the stance foot's sole centre height
        st = [i for i in range(2) if support[i]]
        sole_ground = float(np.mean([q.sole_pos[i, 2] for i in st]))
        self.R_foot0 = q.foot_rot.copy()
        self.yaw_foot0 = [yaw_of(q.foot_rot[i]) for i in range(2)]
        # idle (non-stance) foot holds its pose
        self.foot_hold = q.sole_pos.copy()
        self.foot_hold_R = q.foot_rot.copy()
        self.solver.reset()
        self._touch_key = None
        self.policy.reset()
        self.fallbacks = {"relaxed": 0, "held": 0}
        self.diverged = False
        self.history.clear()
        self.tau[:] = 0.0
        spacing0 = abs(float(np.dot(q.sole_pos[0] - q.sole_pos[1], q.foot_rot[1][:, 1])))
        # stepping in the robot's own units: COM height, g, foot size, the keyframe's spacing
        h = self.z_com0 - self.ground_z
        g = float(np.linalg.norm(self.lay.gravity))
        spacing = max(0.8 * spacing0, 1.2 * self.lay.foot_width)
        self.planner.reset(support, self.ground_z, sole_ground, h, g, spacing)
        self.planner.set_ground(self.extractor.ground_point, self.extractor.ground_normal)
        self._support_centre()
        # a tilted floor: the COM height reference follows the plane (level: no per-tick cost)
        self._sloped = self.extractor.ground_normal[2] != 1.0
        self._plane_z0 = self.planner.plane_z(*self.centre.tolist())
        self._reset_done = True

    def _support_centre(self) -> None:
        pts = self.quant.corner_pos[[i for i in range(2) if self.stance[i]]].reshape(-1, 3)
        self.support = ConvexPolygon.from_points(pts[:, :2])
        self.centre = self.support.centroid

    def inject_fault(self, kind: str, ticks: int = 1) -> None:
        """Test hook: make the next ``ticks`` QPs fail on purpose.

        Args:
            kind: ``"torque_limits"`` (absurd torque limits ``tau_min > tau_max``: the QP is
                infeasible, the relaxed QP without torque limits solves), ``"conflict"`` (a
                force bound with lb > ub that every relaxed QP keeps: the last torques are
                held), ``"solver_error"`` (the solver fails at every attempt: held).
            ticks: Number of ticks.

        Raises:
            ConfigError: unknown kind.
        """
        if kind not in _FAULTS:
            raise ConfigError(f"fault: unknown {kind!r}; valid: {', '.join(_FAULTS)}")
        self._fault = kind
        self._fault_ticks = int(ticks)

    @property
    def phase(self) -> str:
        """``"double"``, ``"single_left"`` or ``"single_right"``."""
        if self.stance[0] and self.stance[1]:
            return "double"
        return "single_left" if self.stance[0] else "single_right"

    # ------------------------------------------------------------------------------------
    def tick(
        self,
        data: mujoco.MjData,
        state: CentroidalState | None,
        points: Mapping[str, BalancePoint],
    ) -> TickInfo:
        """One control tick: solve the QP, write ``data.ctrl``; never raises.

        Args:
            data: Simulation data after ``mj_step1``.
            state: The centroidal state the harness extracted (None: it could not be built;
                the last torques are then held).
            points: Every registered estimator's balance point on ``state``.

        Returns:
            The command (``ctrl``) and what the tick saw and did.
        """
        t_start = time.perf_counter()
        if not self._reset_done:
            self.reset(data)
        try:
            return self._tick(data, state, points, t_start)
        except Exception as exc:  # last line of defence: hold torques, report
            self.fallbacks["held"] += 1
            data.ctrl[:] = self.tau / self.lay.act_gear
            info = self._info(data, None, {}, "held", 0.0, None, f"{type(exc).__name__}: {exc}")
            self.history.append(info)
            return info

    def _info(
        self, data: mujoco.MjData, state: CentroidalState | None, points: Mapping,
        status: str, solve_time: float, x: np.ndarray | None, solver_status: str = "",
    ) -> TickInfo:  # fmt: skip
        nv = self.lay.nv
        if x is None:
            qdd = np.full(nv, np.nan)
            forces = np.full((8, 3), np.nan)
        else:
            qdd = x[:nv].copy()
            forces = x[nv:].reshape(8, 3).copy()
        swing = self.swing_foot
        sw = None if swing is None else FOOT_NAMES[swing]
        stance = self.stance
        # one TickInfo per tick: filled without the generated __init__ (a kw-only dataclass
        # call with 18 fields cost several microseconds); every field set, as __init__ would
        info = object.__new__(TickInfo)
        info.__dict__.update(
            ctrl=data.ctrl.copy(),
            phase="double" if stance[0] and stance[1] else (
                "single_left" if stance[0] else "single_right"),
            qp_status=status,
            record={},
            time=float(data.time),
            state=state,
            points=points,
            swing_foot=sw,
            target=None if sw is None else self.live_target.copy(),
            solve_time=solve_time,
            tau=self.tau.copy(),
            qdd=qdd,
            forces=forces,
            corner_pos=self._corners8.copy(),
            ldot_des=self.policy.ldot.copy(),
            timing={},
            solver_status=solver_status,
        )
        return info

    def _tick(
        self, data: mujoco.MjData, state: CentroidalState | None,
        points: Mapping[str, BalancePoint], t_start: float,
    ) -> TickInfo:  # fmt: skip
        cfg, q = self.cfg, self.quant
        # one test for both: a NaN or an infinity makes the sum non-finite (so would an overflow
        # of absurdly large finite values, also a divergence)
        if self.diverged or not math.isfinite(_add(data.qpos) + _add(data.qvel)):
            self.diverged = True
            data.ctrl[:] = 0.0
            info = self._info(data, None, {}, "held", 0.0, None, "diverged: NaN in the state")
            self.history.append(info)
            return info
        if state is None:
            raise ControllerError("no centroidal state this tick (the harness could not build it)")
        timing: dict[str, float] = {}
        t2 = time.perf_counter()
        q.update(data)
        t3 = time.perf_counter()
        self._stepping(data, state, points)
        t4p = time.perf_counter()

        # ---- momentum reference ---------------------------------------------------------
        point = self.point_of(state, points, cfg.estimator)
        z_ref = self.z_com0 - (cfg.com_drop if self.planner.step_started else 0.0)
        if self._sloped:  # the COM height follows the plane below the support centre
            z_ref += self.planner.plane_z(*self.centre.tolist()) - self._plane_z0
        hip = cfg.hip_in_swing or self.planner.swing_foot is None
        ldot, kdot = self.policy.compute(
            state, point, self.centre, z_ref, self.support if cfg.cop_limited else None, hip
        )

        # ---- build ---------------------------------------------------------------------
        t4b = time.perf_counter()
        _, x, status, solve_time, sstat = self._build_and_solve(data, state, ldot, kdot)
        t5 = time.perf_counter()
        timing.update(
            quantities=t3 - t2, stepping=t4p - t3, policy=t4b - t4p,
            solve=solve_time, build=t5 - t4b - solve_time, total=t5 - t_start,
        )  # fmt: skip
        info = self._info(data, state, points, status, solve_time, x, sstat)
        info.timing = timing
        self.history.append(info)
        return info

    # ------------------------------------------------------------------------------------
    def _build(
        self, data: mujoco.MjData, state: CentroidalState, ldot: np.ndarray, kdot: np.ndarray,
        relax: int = 0,
    ) -> None:  # fmt: skip
        """Fill the QP.

        ``relax``: 0 full; 1 without the joint-limit bounds; 2 also without the torque limits
        (the torques are then penalised 100 x more and clipped to the limits).
        """
        cfg, q, qp, pl = self.cfg, self.quant, self.qp, self.pl
        np.copyto(self.JcT, self._Jc_t)
        # constraints
        self.c_dyn.write(qp, q, self.JcT)
        self.c_foot.write(qp, q, self.stance)
        scale = -1.0 if self._fault == "torque_limits" else 1.0
        self.c_tau.write(qp, q, self.JcT, enforce=relax < 2, scale=scale)
        self.c_jl.write(qp, data.qpos, data.qvel, enforce=relax < 1)
        self.c_force.write(qp, self.stance, self.fz_min)
        # single support: solve without the swing foot's (zero) forces and their rows
        qp.select = pl.reduced.get(self.stance)
        if self._fault == "conflict":
            s = pl.force_index(0 if self.stance[0] else 1)
            qp.lb[s.start + 2] = 1.0
            qp.ub[s.start + 2] = 0.0
            qp.beq[s.start + 2] = False
        # objectives: stacked least-squares rows, one product, then the diagonal terms
        ts = self.tasks
        np.subtract(self._corners8, state.com, out=self.lever)
        ts.momentum(self.lever, ldot, kdot, self.mg)
        kp, kd = cfg.orientation_kp, cfg.orientation_kd
        ts.orientation("pelvis", self._J_pelvis_r, self._zero3, q.R_pelvis, self.R_pelvis_des,
                       q.w_pelvis, kp, kd)
        ts.orientation("torso", self._J_torso_r, q.Jdqd_torso_r, q.R_torso, self.R_torso_des,
                       q.w_torso, kp, kd)
        for i in range(2):
            if self.stance[i]:
                ts.foot(i, None, self._zero3, self._zero3)
            else:
                ts.foot(i, q.J_foot[i], q.Jdqd_foot[i], self._foot_acceleration(data, i))
        ts.torque(self._A_tau, q.h[self.act], 1.0 if relax < 2 else 10.0)
        ts.accumulate(qp.H, qp.c)
        self._H_diag += self.diag
        self.t_post.reference_acceleration(data.qpos, data.qvel)
        np.multiply(self.t_post.weight, self.t_post.qdd_ref, out=self._c_post)
        qp.c[self.act] -= self._c_post

    def _foot_acceleration(self, data: mujoco.MjData, i: int) -> np.ndarray:
        """Desired 6D acceleration of non-stance foot ``i`` (swing trajectory or hold)."""
        cfg, q = self.cfg, self.quant
        a = self.a_foot
        # on Python floats: the per-call overhead of numpy on 3-vectors dominated this task
        v = q.v_foot[i].tolist()
        sp = q.sole_pos[i].tolist()
        if self.swing_foot == i:
            p_ref, v_ref, a_ref = self.swing.reference_lists(float(data.time))
            yaw = yaw_of(q.foot_rot[1 - i]) - self.yaw_foot0[1 - i]
            cz, sz = math.cos(yaw), math.sin(yaw)
            R0 = self.R_foot0[i]
            R_des = self._R_des
            # Rz(yaw) @ R0, row by row
            np.multiply(cz, R0[0], out=R_des[0])
            R_des[0] -= sz * R0[1]
            np.multiply(sz, R0[0], out=R_des[1])
            R_des[1] += cz * R0[1]
            R_des[2] = R0[2]
        else:
            p_ref, v_ref, a_ref = self.foot_hold[i].tolist(), [0.0] * 3, [0.0] * 3
            R_des = self.foot_hold_R[i]
        kp, kd = cfg.swing_kp, cfg.swing_kd
        okp, okd = cfg.orientation_kp, cfg.orientation_kd
        e = _orientation_error(q.foot_rot[i], R_des)
        a[:] = [a_ref[k] + kp * (p_ref[k] - sp[k]) + kd * (v_ref[k] - v[k]) for k in range(3)] + [
            okp * e[k] - okd * v[3 + k] for k in range(3)
        ]
        return a

    def _build_and_solve(
        self, data: mujoco.MjData, state: CentroidalState, ldot: np.ndarray, kdot: np.ndarray
    ) -> tuple[bool, np.ndarray | None, str, float, str]:
        """Build and solve with the relaxation ladder; write ``data.ctrl``.

        Returns:
            ``(ok, x, qp_status, solve_time, solver_status)``.
        """
        lay = self.lay
        faulty = self._fault is not None and self._fault_ticks > 0
        if not faulty:
            self._fault = None
        solve_time = 0.0
        status = "ok"
        res_ok, x, sstat = False, None, ""
        for relax in (0, 1, 2):
            if relax > 0:
                status = "relaxed"
            self._build(data, state, ldot, kdot, relax)
            if faulty and self._fault == "solver_error":
                res_ok, x, sstat = False, None, "injected solver error"
                continue
            res = self.solver.solve(self.qp)
            res_ok, x, sstat = res.ok, res.x, res.status
            solve_time += res.solve_time
            if res_ok:
                break
        if not res_ok:
            status = "held"
        if status != "ok":
            self.fallbacks[status] += 1
        if faulty:
            self._fault_ticks -= 1
            if self._fault_ticks <= 0:
                self._fault = None
        if res_ok and x is not None:
            # tau = M_a qdd + h_a - J_a^T f  (the torque rows of the QP)
            np.dot(self._A_tau, x, out=self.tau_dof)
            self.tau_dof += self.quant.h[self.act]
            np.minimum(self.tau_dof, lay.tau_max, out=self.tau)
            np.maximum(self.tau, lay.tau_min, out=self.tau)
        else:
            x = None
        np.divide(self.tau, lay.act_gear, out=data.ctrl)  # no temporary
        return res_ok, x, status, solve_time, sstat

    # ------------------------------------------------------------------------------------
    def _stepping(
        self, data: mujoco.MjData, state: CentroidalState, points: Mapping[str, BalancePoint]
    ) -> None:
        """Advance the step planner; on a contact change rebuild the support (and policy)."""
        event = self.planner.update(data, state, points, self.support)
        if event:
            self._support_centre()
        if event == "touchdown":
            self.policy.reset()

    def _foot_touches(self, data: mujoco.MjData, i: int) -> bool:
        # the planner asks per foot, possibly twice a tick: read the contacts once per state
        # (same data, time and base position: mj_step1 has not run in between)
        key = (id(data), data.time, *data.qpos[:3].tolist())
        if key != self._touch_key:
            self._touching = self.extractor.touching(data).copy()
            self._touch_key = key
        touching = self._touching
        try:
            return bool(touching[self.extractor.feet.index(FOOT_NAMES[i])])
        except (ValueError, IndexError):
            raise ControllerError(f"extractor: no foot named {FOOT_NAMES[i]!r}") from None
