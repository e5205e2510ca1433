r"""The step planner: when to step, which foot, where, how fast, and when it has landed.

Built on capturability (``controllers.capture``, ``shared/reference/capturability.md``); every
threshold is in the robot's own units (COM height ``h``, ``omega = sqrt(g / h)``, foot length,
leg reach), so the same rules serve any humanoid.

- **Trigger**: the driving estimator's ``step_required`` held for ``trigger_hold``, or its
  point more than ``trigger_margin`` foot lengths outside the support polygon; not during a
  swing, not within ``double_support_time`` of the last touchdown, at most ``max_steps``.
  After a step triggered in single support (or a closing step), in double support, also a
  closing step of the trailing foot while the ICP lies over neither sole and within
  ``closing_margin`` half foot widths of the support polygon's edge
  (:meth:`StepPlanner.closing_foot`).
- **Fall direction** ``e``: from the stance support's centre to the instantaneous capture point
  ``xi = G + v / omega`` (the DCM on flat ground), falling back to the estimator's point.
- **Swing foot**: in single support the free foot. In double support the foot whose step
  leaves the LIPM closest to one-step capturable (the ICP's growth over the swing with the COP
  at the other foot's best point, then the reachable landing), ties to the leading foot along
  the fall (the foot on the side of the fall); see :meth:`StepPlanner._choose_foot`.
- **Target**: the driving estimator's point when it is valid and finite. Otherwise the LIPM
  capture point at touchdown: with the COP held at the stance edge toward the ICP (reach
  ``r``, :func:`controllers.capture.edge_reach`) for the remaining swing time ``t``, the ICP
  reaches ``xi_td = p + (xi - p) e^{omega t}`` on the ray from the stance foot; the foot is
  sent ``capture_margin`` half foot widths beyond it (the ICP then lands inside the new foot,
  on the stance side, where the double-support COP holds it), clipped to the reach. Along the
  fall, never against it. Clipped to the
  reach and to a lateral spacing from the stance foot (the feet never collide).
- **Swing time** adapted to the distance: ``T = T_nom (a + (1 - a) d / l)``, ``a`` =
  ``swing_time_min_ratio``, ``l`` the reach: short steps land sooner.
- **Touchdown**: a foot-floor contact once the swing phase exceeds ``touchdown_min_phase``,
  or earlier when the foot is within half a foot length of its target; a timeout otherwise.
- Each step is planned from the measured state; as many steps as needed (``max_steps``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from estimators import BalancePoint, CentroidalState
from estimators.geometry import ConvexPolygon

from . import capture
from .config import ControllerConfig
from .stepping import StepEvent, SwingTrajectory, clip_target, closest_reachable, yaw_of

__all__ = ["StepPlanner"]

FOOT_NAMES = ("left", "right")


class StepPlanner:
    """The stepping state machine of :class:`controllers.BalanceController`.

    Args:
        cfg: Controller settings.
        dt: Control period [s].
        quant: The controller's :class:`~controllers.quantities.Quantities` (feet poses).
        touching: ``f(data, foot_index) -> bool``, the foot touches the floor now.
        foot_length: Sole length [m].
        foot_width: Sole width [m].

    Attributes:
        stance: ``(left on the ground, right on the ground)``.
        swing_foot: Index of the swinging foot, or None.
        live_target: (3,) the swing target the foot is sent to [m].
        steps: The :class:`StepEvent` list (completed and in flight).
        step_started: A step has been taken in this trial.
    """

    def __init__(
        self, cfg: ControllerConfig, dt: float, quant: Any,
        touching: Callable[[Any, int], bool], foot_length: float, foot_width: float,
    ) -> None:  # fmt: skip
        self.cfg = cfg
        self.dt = dt
        self.q = quant
        self.touching = touching
        self.foot_length = float(foot_length)
        self.foot_width = float(foot_width)
        self.swing = SwingTrajectory(cfg)
        self.stance: tuple[bool, bool] = (True, True)
        self.swing_foot: int | None = None
        self.live_target = np.zeros(3)
        self.steps: list[StepEvent] = []
        self.step_started = False
        self.t_req0: float | None = None
        self.t_touchdown = -math.inf
        self.support = ConvexPolygon.from_points([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        self.vetoed = 0
        self.closing_armed = False  # the last step left no foot choice (see closing_foot)
        self._plane: tuple[float, float, float, float, float] | None = None  # set_ground
        self._sole_above = 0.0

    def set_ground(self, point: np.ndarray, normal: np.ndarray) -> None:
        """The floor plane (after :meth:`reset`): swing targets land on it.

        On a level floor nothing changes (targets at ``ground_z``, landing at ``sole_ground``).
        On a tilted one a target's height is the plane's below it, and the swing lands the sole
        centre as far above the plane as the stance soles stood at reset.
        """
        nx, ny, nz = (float(v) for v in normal)
        self._plane = None if nx == 0.0 and ny == 0.0 else (
            float(point[0]), float(point[1]), float(point[2]), nx / nz, ny / nz)  # fmt: skip
        if self._plane is not None:
            st = [i for i in range(2) if self.stance[i]] or [0, 1]
            self._sole_above = float(np.mean(
                [self.q.sole_pos[i, 2] - self.plane_z(*self.q.sole_pos[i, :2]) for i in st]
            ))  # fmt: skip

    def plane_z(self, x: float, y: float) -> float:
        """Height of the floor plane at (x, y) [m] (``ground_z`` on a level floor)."""
        if self._plane is None:
            return self.ground_z
        px, py, pz, ax, ay = self._plane
        return pz - ax * (x - px) - ay * (y - py)

    def _land_on_plane(self) -> None:
        """Target height and landing height of the swing from the plane below the target."""
        if self._plane is None:
            self.live_target[2] = self.ground_z
            return
        z = self.plane_z(float(self.live_target[0]), float(self.live_target[1]))
        self.live_target[2] = z
        self.swing.z_land = z + self._sole_above

    def reset(
        self, stance: tuple[bool, bool], ground_z: float, sole_ground: float, com_height: float,
        gravity: float, spacing: float,
    ) -> None:  # fmt: skip
        """Start a trial: stance, floor and sole heights [m], COM height [m], g [m/s^2]."""
        cfg = self.cfg
        self.stance = stance
        self.ground_z, self.sole_ground = ground_z, sole_ground
        self.h = com_height
        self.omega = math.sqrt(gravity / com_height)
        self.max_step = cfg.max_step if cfg.max_step is not None else 0.52 * com_height
        self.T_nom = (
            cfg.swing_time
            if cfg.swing_time is not None
            else cfg.swing_time_ratio * math.sqrt(com_height / gravity)
        )
        self.swing.T_nominal = self.T_nom
        self.swing.set_scale(com_height, self.omega)
        self.spacing = cfg.lateral_spacing if cfg.lateral_spacing is not None else spacing
        self.steps = []
        self.swing_foot = None
        self.step_started = False
        self.t_req0 = None
        self.t_touchdown = -math.inf
        self.live_target[:] = 0.0
        self.vetoed = 0
        self.closing_armed = False

    # ------------------------------------------------------------------------------------
    def update(
        self, data: Any, state: CentroidalState, points: Mapping[str, BalancePoint],
        support: ConvexPolygon,
    ) -> str:  # fmt: skip
        """One tick of the state machine; returns ``"liftoff"``, ``"touchdown"`` or ``""``."""
        cfg = self.cfg
        self.support = support
        t = float(data.time)
        if cfg.forced_foot:
            return self._forced_tick(data, t, state, points)
        if not cfg.stepping or cfg.estimator not in points:
            return ""
        bp = points[cfg.estimator]
        if self.swing_foot is not None:
            return self._swing_tick(data, t, bp, state)
        return self._trigger_tick(t, bp, state, points)

    def _forced_tick(
        self, data: Any, t: float, state: CentroidalState, points: Mapping[str, BalancePoint]
    ) -> str:
        """Ground-truth mode: one prescribed step, no estimator influence (module docstring)."""
        cfg = self.cfg
        if self.swing_foot is not None:
            return self._land_check(data, t)
        if self.steps or t < cfg.forced_time - 1e-9:
            return ""
        i = FOOT_NAMES.index(cfg.forced_foot)
        if not self.stance[1 - i]:
            return ""  # the other foot is not on the ground: cannot lift this one
        target = np.array([cfg.forced_x, cfg.forced_y])
        self._lift(t, i, target, {n: b.point.copy() for n, b in points.items()}, "forced")
        return "liftoff"

    def _lift(
        self, t: float, i: int, target: np.ndarray, preds: dict[str, np.ndarray], reason: str
    ) -> None:
        """Lift foot ``i`` toward ``target`` (2,): swing time from the distance, the event."""
        q = self.q
        self.swing_foot = i
        self.stance = (i != 0, i != 1)
        self.step_started = True
        self.live_target[:2] = target
        self.live_target[2] = self.ground_z
        self.swing.T_nominal = self.swing_duration(i, target)
        self.swing.start(t, q.sole_pos[i], q.v_foot[i, :3], self.sole_ground, self.live_target)
        self._land_on_plane()
        self.steps.append(StepEvent(
            foot=FOOT_NAMES[i], t_trigger=t, target_at_trigger=self.live_target.copy(),
            predictions_at_trigger=preds, reason=reason,
        ))  # fmt: skip

    def _trigger_tick(
        self, t: float, bp: BalancePoint, state: CentroidalState,
        points: Mapping[str, BalancePoint],
    ) -> str:  # fmt: skip
        cfg = self.cfg
        if not bp.step_required:
            self.t_req0 = None
        elif self.t_req0 is None:
            self.t_req0 = t
        t_req = 0.0 if self.t_req0 is None else t - self.t_req0 + self.dt
        if len(self.steps) >= cfg.max_steps or t - self.t_touchdown < cfg.double_support_time:
            return ""
        pt = bp.point
        margin = cfg.trigger_margin * self.foot_length
        outside = bool(np.all(np.isfinite(pt))) and (-self.support.signed_distance(pt[:2]) > margin)
        held = bp.step_required and t_req >= cfg.trigger_hold - 1e-12
        double = self.stance[0] and self.stance[1]
        if held or outside:
            i = self._choose_foot(bp, state) if double else (1 if self.stance[0] else 0)
            target = self._target(bp, state, i, self.T_nom)
            if not (double and cfg.step_veto and not self.step_helps(state, i, target)):
                preds = {n: b.point.copy() for n, b in points.items()}
                self._lift(t, i, target, preds, "hold" if held else "margin")
                self.closing_armed = not double  # the free foot, no choice
                return "liftoff"
            self.vetoed += 1
        # standing without margin (called or not, vetoed or not): the trailing foot closes up
        close = self.closing_foot(state)
        if close is None:
            return ""
        preds = {n: b.point.copy() for n, b in points.items()}
        self._lift(t, close, self._target(bp, state, close, self.T_nom), preds, "close")
        self.closing_armed = True  # its landing may leave the ICP on a bridge again
        return "liftoff"

    def _swing_tick(self, data: Any, t: float, bp: BalancePoint, state: CentroidalState) -> str:
        cfg, q = self.cfg, self.q
        i = self.swing_foot
        assert i is not None
        follow = bp.step_required or not cfg.target_hold_when_no_step
        if follow and self.swing.phase(t) < cfg.target_freeze_phase:
            # follow the plan, at most target_speed [m/s]; but a target that (nearly) catches
            # the ICP at touchdown (LIPM, see _residual) is not given up for one that does not
            t_rem = max(self.swing.t_end - t, 0.0)
            new = self._target(bp, state, i, t_rem)
            if cfg.target_hold_captured:
                m = cfg.target_hold_margin * self.foot_length
                held = self._residual(state, i, self.live_target[:2], t_rem)
                if held <= m and self._residual(state, i, new, t_rem) > held + m:
                    new = self.live_target[:2]
            d = new - self.live_target[:2]
            dn = float(np.hypot(*d))
            lim = cfg.target_speed * self.dt
            if dn > lim:
                d *= lim / dn
            self.live_target[:2] += d
        self._land_on_plane()
        if cfg.replan_from == "measured":
            self.swing.retarget(t, self.live_target, q.sole_pos[i], q.v_foot[i, :3])
        else:
            self.swing.retarget(t, self.live_target)
        # the plan freezes its target near the end of the swing: the live target is the one
        # the foot is actually sent to
        self.live_target[:2] = self.swing.target
        return self._land_check(data, t)

    def _land_check(self, data: Any, t: float) -> str:
        """Touchdown by contact and swing phase (or near the target), else a timeout."""
        cfg, q = self.cfg, self.q
        i = self.swing_foot
        assert i is not None
        s = self.swing.phase(t)
        near = float(np.hypot(*(q.sole_pos[i, :2] - self.live_target[:2]))) < 0.5 * self.foot_length
        touch = (s >= cfg.touchdown_min_phase or (near and s >= 0.5)) and self.touching(data, i)
        timeout = t >= self.swing.t_end + 0.3
        if not (touch or timeout):
            return ""
        ev = self.steps[-1]
        ev.t_touchdown = t
        ev.live_target_at_touchdown = self.live_target.copy()
        ev.landed = q.sole_pos[i].copy()
        ev.touchdown_by = "contact" if touch else "timeout"
        self.stance = (True, True)
        self.swing_foot = None
        self.t_touchdown = t
        self.t_req0 = None
        return "touchdown"

    # ------------------------------------------------------------------------------------
    def fall_direction(self, state: CentroidalState, bp: BalancePoint) -> np.ndarray:
        """(2,) unit direction of the fall: support centre -> ICP (or -> the point, or +x)."""
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        c = self.support.centroid
        for p in (xi, bp.point[:2]):
            u = np.asarray(p, float) - c
            n = float(np.hypot(*u))
            if np.all(np.isfinite(u)) and n > 1e-6:
                return u / n
        return np.array([1.0, 0.0])

    def swing_duration(self, i: int, target: np.ndarray) -> float:
        """Planned swing time of foot ``i`` to ``target`` (2,) [s]: shorter for short steps."""
        dist = float(np.hypot(*(np.asarray(target, float) - self.q.sole_pos[i, :2])))
        a = self.cfg.swing_time_min_ratio
        return self.T_nom * (a + (1.0 - a) * min(dist / self.max_step, 1.0))

    def step_helps(self, state: CentroidalState, i: int, target: np.ndarray) -> bool:
        """In double support: does stepping foot ``i`` to ``target`` beat standing (LIPM)?

        Standing: the COP holds the ICP ``xi`` inside the support polygon; outside it, at the
        edge closest to ``xi``, the ICP runs away as ``d e^{omega T}`` (``d`` its distance
        outside). Stepping: the COP stays on the other foot, at its point ``p`` of the planner's
        capture model (``capture_cop_reach``), for the swing time ``T``; the ICP reaches
        ``xi_td = p + (xi - p) e^{omega T}`` and is caught when it lies within the new foot's
        half width of ``target``. While standing nearly captures (the ICP inside the support
        or at most ``step_veto_margin`` foot lengths outside it, what the ankle and hip
        strategies hold), a step is taken only when it leaves a smaller residual than standing
        (not: lifting the rear foot while the ICP lies behind the front foot's heel, a point
        the ICP cannot reach in one swing, or, with the ICP inside the support, any step: a
        tie is no reason to give up the double support and pay the landing error; on the
        Menagerie Berkeley humanoid a 3 cm side-step taken so at 0.5 m/s landed 3.5 cm
        inward and fell, where standing holds 0.6 m/s). Further out any step is allowed: one step
        from the inner foot is no better than standing, but it is what makes the next, outer
        step possible (N-step capturability).
        """
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        t_swing = self.swing_duration(i, target)
        res_stand = max(-self.support.signed_distance(xi), 0.0) * math.exp(self.omega * t_swing)
        res_step = self._residual(state, i, target, t_swing)
        near = -self.support.signed_distance(xi) <= self.cfg.step_veto_margin * self.foot_length
        return res_step < res_stand or not near

    def _residual(self, state: CentroidalState, i: int, target: np.ndarray, t_rem: float) -> float:
        """How far a landing of foot ``i`` at ``target`` (2,) leaves the LIPM from captured [m].

        The model of :meth:`step_helps`: the COP stays on the stance foot (its point of the
        planner's capture model) for the remaining swing time ``t_rem`` [s], the ICP reaches
        ``xi_td = p + (xi - p) e^{omega t_rem}``, and the residual is its distance from
        ``target`` beyond the new foot's half width (0: the new foot catches it).
        """
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        xi_td = self._icp_at_touchdown(xi, 1 - i, t_rem)
        r_new = 0.5 * min(self.foot_length, self.foot_width)
        return max(float(np.hypot(*(xi_td - np.asarray(target, float)))) - r_new, 0.0)

    def _icp_at_touchdown(self, xi: np.ndarray, stance: int, t: float) -> np.ndarray:
        """The LIPM ICP (2,) after ``t`` [s] on foot ``stance`` alone, from ``xi`` now.

        The COP is held at the stance foot's point of the planner's capture model: ``xi``
        itself over the sole, else ``capture_cop_reach`` of the way from the sole centre to
        its edge point nearest ``xi``; then ``xi_td = p + (xi - p) e^{omega t}``.
        """
        q = self.q
        foot = ConvexPolygon.from_points(q.corner_pos[stance][:, :2])
        s = q.sole_pos[stance, :2]
        if foot.contains(xi):
            p = xi
        else:
            p = s + self.cfg.capture_cop_reach * (foot.closest_boundary_point(xi) - s)
        return p + (xi - p) * math.exp(self.omega * t)

    def closing_foot(self, state: CentroidalState) -> int | None:
        """After a step, in double support: the foot to close up with, or None (stand).

        A landing may leave the ICP ``xi`` on the bridge between the feet (over neither sole)
        next to the support polygon's edge: a free foot must land at least the lateral
        spacing beside the stance foot, so after a step along the stance foot's line the ICP
        lies on the diagonal edge of the staggered polygon (atlas on its left foot, pushed
        forward or backward). There standing has no margin: only the two feet's combined COP
        reaches that edge, and while the forward momentum is absorbed the ICP slides along it
        and leaves it sideways, and a step taken then starts with the COM far to the side of
        the stance foot. A step that catches the ICP puts it within the new sole, half a foot
        width (``r``) from its edge; standing is kept only while it leaves more than
        ``closing_margin`` r between the ICP and the support's edge; up to
        ``step_veto_margin`` foot lengths outside it (the veto's "standing nearly captures",
        beyond it the estimator's calls are taken unvetoed). Otherwise the trailing
        foot (the one farther from the ICP) steps: the stance foot nearest the ICP keeps the
        LIPM divergence over the swing smallest, ``|xi - s| e^(omega T)``. Not before the first
        step of a trial: there standing is the ankle and hip regime the step veto measures.
        Only after a step triggered in single support (the free foot had to step, with no
        choice of foot: ``closing_armed``) or a closing step: after a step of the foot the
        planner chose, measured on atlas, compact and the Menagerie G1 standing double, the
        ICP held 0.0-0.03 m inside (G1: 0.015-0.027 m, closing steps there fell at 0.6 and
        0.8 m/s where standing held).
        """
        cfg, q = self.cfg, self.q
        if cfg.closing_margin <= 0.0 or not (self.closing_armed and self.steps):
            return None
        if not (self.stance[0] and self.stance[1]):
            return None
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        r = 0.5 * min(self.foot_length, self.foot_width)
        sd = self.support.signed_distance(xi)
        if not -cfg.step_veto_margin * self.foot_length <= sd < cfg.closing_margin * r:
            return None  # margin enough, or so far out that the estimator's call is the rule
        if any(ConvexPolygon.from_points(q.corner_pos[j][:, :2]).contains(xi) for j in range(2)):
            return None  # over a sole: its own ankle holds it
        d = [float(np.hypot(*(q.sole_pos[j, :2] - xi))) for j in range(2)]
        return 0 if d[0] > d[1] else 1

    def _choose_foot(self, bp: BalancePoint, state: CentroidalState) -> int:
        """Swing foot in double support: the one that leaves the LIPM most capturable.

        For each candidate the other foot is the stance: its COP is held at its point closest
        to the ICP ``xi`` for the nominal swing time ``T``, so the ICP reaches
        ``xi_td = p + (xi - p) e^{omega T}``; the swing foot can land at ``xi_td`` clipped to
        its reach and lateral spacing. The residual ``|xi_td - landing|`` beyond the new foot's
        half width is how far the robot would still be from one-step capturable. The smaller
        residual wins; within ``foot_choice_margin`` foot lengths, the leading foot along the
        fall (the foot on the side of the fall) steps.
        """
        q, cfg = self.q, self.cfg
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        r_new = 0.5 * min(self.foot_length, self.foot_width)
        res = []
        for i in range(2):
            j = 1 - i
            xi_td = self._icp_at_touchdown(xi, j, self.T_nom)
            land = closest_reachable(xi_td, q.sole_pos[j, :2], yaw_of(q.foot_rot[j]),
                                     +1 if i == 0 else -1, self.max_step, self.spacing)  # fmt: skip
            res.append(max(float(np.hypot(*(xi_td - land))) - r_new, 0.0))
        if abs(res[0] - res[1]) > cfg.foot_choice_margin * self.foot_length:
            return 0 if res[0] < res[1] else 1
        e = self.fall_direction(state, bp)
        ahead = [float(np.dot(q.sole_pos[i, :2] - self.support.centroid, e)) for i in range(2)]
        return 0 if ahead[0] > ahead[1] else 1

    def _desired(
        self, bp: BalancePoint, state: CentroidalState, i: int, t_rem: float
    ) -> np.ndarray:
        """Unclipped desired sole-centre position (2,) of swing foot ``i``."""
        pt = bp.point
        if bp.valid and bool(np.all(np.isfinite(pt))):
            p = np.asarray(pt[:2], dtype=float)
            if self.cfg.target_projection:
                # the point is where to step now; the foot lands t_rem later, by when the
                # LIPM has carried it away from the stance foot by e^(omega t_rem)
                s = self.q.sole_pos[1 - i, :2]
                p = s + (p - s) * math.exp(self.omega * t_rem)
            return p
        return self.capture_target(state, 1 - i, t_rem)

    def capture_target(self, state: CentroidalState, stance: int, t_rem: float) -> np.ndarray:
        """The LIPM step target from stance foot ``stance`` (module docstring), (2,) [m]."""
        s = self.q.sole_pos[stance, :2]
        xi = capture.icp(state.com[:2], state.com_vel[:2], self.omega)
        u = xi - s
        n = float(np.hypot(*u))
        if n < 1e-9:
            return np.asarray(s, float).copy()
        e = u / n
        foot = ConvexPolygon.from_points(self.q.corner_pos[stance][:, :2])
        r = min(capture.edge_reach(foot, s, e), n) * self.cfg.capture_cop_reach
        dist = r + (n - r) * math.exp(self.omega * t_rem)
        # beyond the ICP by the new foot's half width: it lands inside the new foot, on the
        # stance side, where the double-support COP can still hold it
        dist += self.cfg.capture_margin * 0.5 * min(self.foot_length, self.foot_width)
        return s + min(dist, self.max_step) * e

    def _target(self, bp: BalancePoint, state: CentroidalState, i: int, t_rem: float) -> np.ndarray:
        q = self.q
        st = 1 - i
        return clip_target(
            self._desired(bp, state, i, t_rem), q.sole_pos[st, :2], yaw_of(q.foot_rot[st]),
            +1 if i == 0 else -1, self.max_step, self.spacing,
        )  # fmt: skip
