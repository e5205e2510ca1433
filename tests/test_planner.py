"""The step planner: physics relations (capturability), not today's operating points."""

from __future__ import annotations

import math

import numpy as np
import pytest

import models
from bench.config import PushConfig, TrialConfig, controller_config_from_dict
from bench.trial import run_trial
from controllers import BalanceController, ControllerConfig
from estimators import BalancePoint, CentroidalState
from estimators.geometry import ConvexPolygon


@pytest.fixture(scope="module")
def planner():
    robot = models.load("atlas")
    d = robot.make_data("stand")
    ctrl = BalanceController(robot, ControllerConfig())
    ctrl.reset(d, "double")
    return ctrl.planner


def _state(com_xy, vel_xy, h: float = 1.15) -> CentroidalState:
    return CentroidalState(
        mass=175.0, com=[com_xy[0], com_xy[1], h], com_vel=[vel_xy[0], vel_xy[1], 0.0],
        angular_momentum=np.zeros(3), inertia=np.diag([28.0, 25.0, 6.0]),
        support_polygon=[[-0.1, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.1, 0.2]],
    )  # fmt: skip


@pytest.mark.parametrize("direction", [0.0, 60.0, 135.0, 200.0, 290.0])
def test_the_fallback_target_lies_along_the_icp_never_against_the_fall(planner, direction):
    a = math.radians(direction)
    st = _state([0.03, 0.0], [0.7 * math.cos(a), 0.7 * math.sin(a)])
    for stance in (0, 1):
        s = planner.q.sole_pos[stance, :2]
        xi = st.com[:2] + st.com_vel[:2] / planner.omega
        tgt = planner.capture_target(st, stance, 0.3)
        u, w = xi - s, tgt - s
        assert float(np.dot(u, w)) > 0.0  # along the fall
        assert abs(u[0] * w[1] - u[1] * w[0]) < 1e-9 * np.hypot(*u) * np.hypot(*w)  # on the ray
        assert np.hypot(*w) <= planner.max_step + 1e-12
        # the LIPM ICP at touchdown (COP held at the stance centre) lies before the target
        grown = np.hypot(*u) * math.exp(planner.omega * 0.3)
        margin = planner.cfg.capture_margin * 0.5 * min(planner.foot_length, planner.foot_width)
        assert np.hypot(*w) == pytest.approx(min(grown + margin, planner.max_step))


def test_an_invalid_estimator_point_falls_back_to_the_capture_target(planner):
    st = _state([0.03, 0.0], [0.0, 0.8])
    bad = BalancePoint(np.array([0.03, -5.0, 0.0]), True, {"valid": False, "reason": "no root"})
    want = planner.capture_target(st, 1, 0.3)
    np.testing.assert_allclose(planner._desired(bad, st, 0, 0.3), want)
    good = BalancePoint(np.array([0.1, 0.4, 0.0]), True, {"valid": True})
    np.testing.assert_allclose(planner._desired(good, st, 0, 0.3), [0.1, 0.4])


def _trial(direction: float, magnitude: float, **ctrl) -> object:
    return run_trial(TrialConfig(
        timestep=0.001, duration=3.0, estimator="icp",
        push=PushConfig(kind="velocity", direction=direction, magnitude=magnitude, start=0.3),
        controller=controller_config_from_dict(ctrl),
    ), record=True)  # fmt: skip


def test_a_lateral_push_makes_the_leading_foot_step_out() -> None:
    # pushed to the left (90 deg): beyond the ankle bound, stepping on
    res = _trial(90.0, 0.8)
    assert res.steps, res.row
    first = res.steps[0]
    s = res.series
    assert first.foot == "left"  # the leading foot
    half_width = 0.5 * float(np.ptp(s.corners[0, 0, :, 1]))
    outer_edge = float(s.feet[0, 0, 1]) + half_width  # the left foot's outer edge before
    assert first.landed[1] > outer_edge


def test_a_forced_step_lands_within_2_cm_of_its_target() -> None:
    base = _trial(0.0, 0.5)
    t0 = float(base.row["settle_time_s"])  # the controller's clock runs from the keyframe
    target = (0.45, 0.12)
    res = _trial(0.0, 0.5, forced_foot="left", forced_x=target[0], forced_y=target[1],
                 forced_time=t0 + 0.32)  # fmt: skip
    assert len(res.steps) == 1 and res.steps[0].touchdown_by == "contact"
    assert np.hypot(*(res.steps[0].landed[:2] - target)) < 0.02
    for e in base.steps:  # an estimator-driven step lands on its live target too
        assert e.landing_error < 0.02


def _trigger(planner, st: CentroidalState, point, veto: bool) -> str:
    """Two ticks of the trigger (held past trigger_hold) with a driving point calling a step."""
    from dataclasses import replace

    from estimators.geometry import ConvexPolygon

    cfg0 = planner.cfg
    planner.cfg = replace(cfg0, step_veto=veto)
    try:
        q = planner.q
        planner.support = ConvexPolygon.from_points(q.corner_pos.reshape(-1, 3)[:, :2])
        planner.stance, planner.swing_foot, planner.steps = (True, True), None, []
        planner.t_req0, planner.t_touchdown = None, -math.inf
        bp = BalancePoint(np.asarray(point, float), True, {"valid": True})
        out = ""
        for k in range(3):
            out = planner._trigger_tick(1.0 + k * cfg0.trigger_hold, bp, st, {"sfpe": bp}) or out
        return out
    finally:
        planner.cfg = cfg0
        planner.swing_foot, planner.stance, planner.steps = None, (True, True), []


def test_no_step_while_standing_captures_and_the_step_would_not(planner) -> None:
    # the ICP well inside the double support, the driving point 1 m ahead: the LIPM says the
    # ICP cannot reach that point in one swing, and standing holds it: no lift-off
    q = planner.q
    centre = q.sole_pos[:, :2].mean(axis=0)
    st = _state(centre, [0.05, 0.0], h=planner.h)
    far = [centre[0] + 1.0, centre[1], 0.0]
    assert _trigger(planner, st, far, veto=True) == ""
    assert _trigger(planner, st, far, veto=False) == "liftoff"  # the veto is what held it
    # the ICP far outside the support (2 foot lengths ahead): standing cannot hold, step
    v = 2.0 * planner.foot_length * planner.omega + 0.2
    fast = _state(centre, [v, 0.0], h=planner.h)
    assert _trigger(planner, fast, far, veto=True) == "liftoff"


def test_no_step_anywhere_while_the_icp_is_inside_the_support(planner) -> None:
    # standing captures (the LIPM's ICP inside the double support): no step can leave a
    # smaller residual than none, so none is taken wherever the driving point calls it, also
    # where the step would capture too (a tie is not a reason to lift a foot: it costs the
    # single support and the landing error)
    q = planner.q
    centre = q.sole_pos[:, :2].mean(axis=0)
    lat = 0.5 * float(abs(q.sole_pos[0, 1] - q.sole_pos[1, 1]))
    st = _state(centre, [0.0, 0.8 * lat * planner.omega], h=planner.h)  # ICP over the left foot
    xi = centre + st.com_vel[:2] / planner.omega
    support = ConvexPolygon.from_points(q.corner_pos.reshape(-1, 3)[:, :2])
    assert support.signed_distance(xi) > 0.0  # inside
    # where the LIPM's ICP would be at touchdown if the left foot stepped (the right foot's
    # COP at its inner edge): a step there would capture as well as standing
    inner = q.sole_pos[1, :2] + [0.0, 0.5 * planner.foot_width]
    xi_td = inner + (xi - inner) * math.exp(planner.omega * planner.T_nom)
    near = (-0.02, 0.0, 0.02)
    points = [xi_td + np.array([dx, dy]) for dx in near for dy in near]
    points += [[centre[0] + dx, centre[1] + lat + dy] for dx in (-0.3, 0.3) for dy in (0.0, 0.3)]
    lifted = 0
    for point in points:
        assert _trigger(planner, st, [*point, 0.0], veto=True) == "", point
        lifted += _trigger(planner, st, [*point, 0.0], veto=False) == "liftoff"
    assert lifted == len(points)  # without the veto every call lifts a foot


_NO_POINT = BalancePoint(np.full(3, np.nan), True, {"valid": False})  # -> the capture target


def _swing_ticks(planner, st: CentroidalState, point, hold: bool, n: int = 20) -> np.ndarray:
    """Lift the right foot toward the LIPM capture target, then ``n`` swing ticks with a
    driving point at ``point`` (2 ms each, early in the swing); return the live target (2,)."""
    from dataclasses import replace

    cfg0 = planner.cfg
    planner.cfg = replace(cfg0, target_hold_captured=hold)
    try:
        planner.stance, planner.swing_foot, planner.steps = (True, True), None, []
        t0 = 1.0
        planner._lift(t0, 1, planner._target(_NO_POINT, st, 1, planner.T_nom), {}, "test")
        bp = BalancePoint(np.asarray(point, float), True, {"valid": True})
        for k in range(1, n + 1):  # no contact is asked for this early (data unused)
            planner._swing_tick(None, t0 + k * planner.dt, bp, st)
        return planner.live_target[:2].copy()
    finally:
        planner.cfg = cfg0
        planner.swing_foot, planner.stance, planner.steps = None, (True, True), []


def test_a_swing_target_that_catches_the_icp_is_not_given_up_for_one_that_does_not(
    planner,
) -> None:
    # pushed backward from double support: the right foot swings, the ICP behind the left
    # (stance) heel. The target at lift-off (the LIPM capture target) catches the ICP at
    # touchdown; a driving point that jumps beside the stance foot (the SFPE's turn-back
    # branch did on booster_t1) would land the foot nearly in place with the ICP far behind
    # it: the swing keeps its target. Without the rule the jump is followed (a shorter
    # step), and a point within the margin is followed with it.
    q = planner.q
    centre = q.sole_pos[:, :2].mean(axis=0)
    heel = float(np.min(q.corner_pos[0][:, 0]))
    v = (centre[0] - heel + 0.5 * planner.foot_length) * planner.omega  # ICP behind the heel
    st = _state(centre, [-v, 0.0], h=planner.h)
    t_rem = planner.T_nom
    lift = planner._target(_NO_POINT, st, 1, t_rem)
    m = planner.cfg.target_hold_margin * planner.foot_length
    assert planner._residual(st, 1, lift, t_rem) <= m  # the capture target catches
    beside = [float(q.sole_pos[0, 0]), float(centre[1]), 0.0]  # beside the stance foot
    short = planner._target(BalancePoint(np.array(beside), True, {}), st, 1, t_rem)
    assert planner._residual(st, 1, short, t_rem) > m + planner._residual(st, 1, lift, t_rem)
    lift_now = _swing_ticks(planner, st, beside, hold=True, n=0)
    np.testing.assert_allclose(_swing_ticks(planner, st, beside, hold=True), lift_now, atol=1e-12)
    n = 20
    step = planner.cfg.target_speed * planner.dt
    moved = _swing_ticks(planner, st, beside, hold=False, n=n)
    assert np.hypot(*(moved - lift_now)) == pytest.approx(n * step, rel=1e-6)
    assert np.hypot(*(moved - q.sole_pos[0, :2])) < np.hypot(*(lift_now - q.sole_pos[0, :2]))
    near = [float(lift_now[0]) + 0.5 * m, float(lift_now[1]), 0.0]  # within the margin
    followed = _swing_ticks(planner, st, near, hold=True, n=n)
    assert np.hypot(*(followed - lift_now)) > 0.5 * min(n * step, 0.5 * m)


def _staggered(planner, lead: np.ndarray) -> None:
    """Soles of the planner's size, level, heading +x: left at the origin, right at ``lead``."""
    from estimators.geometry import ConvexPolygon

    q, hl, hw = planner.q, 0.5 * planner.foot_length, 0.5 * planner.foot_width
    box = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
    for j, c in enumerate((np.zeros(2), np.asarray(lead, float))):
        q.sole_pos[j, :2], q.sole_pos[j, 2] = c, 0.0
        q.corner_pos[j, :, :2], q.corner_pos[j, :, 2] = c + box, 0.0
        q.foot_rot[j] = np.eye(3)
    planner.support = ConvexPolygon.from_points(q.corner_pos.reshape(-1, 3)[:, :2])


def test_a_closing_step_leaves_the_lipm_icp_more_margin_than_standing(planner) -> None:
    # the first step from the left foot along its line, as the planner clips it (in single
    # support: the free right foot, no choice of foot): the right
    # foot a full reach ahead, the lateral spacing to the side; the ICP at rest on the bridge
    # next to the staggered polygon's diagonal edge, over neither sole
    from dataclasses import replace

    from controllers.stepping import StepEvent
    from estimators.geometry import ConvexPolygon

    q = planner.q
    saved = (q.sole_pos.copy(), q.corner_pos.copy(), q.foot_rot.copy(), planner.support)
    cfg0 = planner.cfg
    try:
        sp, reach = planner.spacing, planner.max_step
        lead = np.array([math.sqrt(reach**2 - sp**2), -sp])
        _staggered(planner, lead)
        soles = [ConvexPolygon.from_points(q.corner_pos[j][:, :2]) for j in range(2)]
        r = 0.5 * min(planner.foot_length, planner.foot_width)
        # along the diagonal, just inside the edge, off both soles
        edge_a, edge_b = q.corner_pos[0, 0, :2], q.corner_pos[1, 0, :2]  # the toe-left corners
        n = np.array([edge_b[1] - edge_a[1], edge_a[0] - edge_b[0]])
        n *= np.sign(np.dot(n, planner.support.centroid - edge_a)) / np.hypot(*n)  # inward
        xi = 0.5 * (edge_a + edge_b) + 0.2 * r * n
        st = _state(xi, [0.0, 0.0], h=planner.h)
        sd_stand = planner.support.signed_distance(xi)
        assert 0.0 < sd_stand < cfg0.closing_margin * r
        assert not any(f.contains(xi) for f in soles)
        planner.steps, planner.closing_armed = [], True
        assert planner.closing_foot(st) is None  # no step yet: the ankle/hip regime
        planner.steps = [StepEvent("right", 0.0, np.zeros(3), {})]
        planner.stance, planner.swing_foot = (True, True), None
        planner.closing_armed = False  # after a step of a foot the planner chose: stand
        assert planner.closing_foot(st) is None
        planner.closing_armed = True  # after a step triggered in single support (the free foot)
        i = planner.closing_foot(st)
        d = [np.hypot(*(q.sole_pos[j, :2] - xi)) for j in range(2)]
        assert i == int(np.argmax(d)) == 0  # the trailing (left) foot
        # the LIPM over the swing, COP at the stance (leading) sole's centre
        s = q.sole_pos[1 - i, :2]
        bad = BalancePoint(np.array([np.nan, np.nan, 0.0]), False, {"valid": False})
        target = planner._target(bad, st, i, planner.T_nom)
        xi_td = s + (xi - s) * math.exp(planner.omega * planner.swing_duration(i, target))
        hl, hw = 0.5 * planner.foot_length, 0.5 * planner.foot_width
        new = target + np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
        after = ConvexPolygon.from_points(np.vstack([q.corner_pos[1 - i][:, :2], new]))
        assert after.signed_distance(xi_td) > sd_stand  # the step leaves more margin
        # the trigger takes it with a driving point that calls no step, and the veto on
        inside = BalancePoint(np.array([*xi, 0.0]), False, {"valid": True})
        planner.cfg = replace(cfg0, step_veto=True)
        planner.t_req0, planner.t_touchdown = None, -math.inf
        assert planner._trigger_tick(1.0, inside, st, {"sfpe": inside}) == "liftoff"
        assert planner.steps[-1].reason == "close" and planner.swing_foot == i
        # with the ICP deep inside, or over a sole, or closing off: stand
        planner.steps, planner.swing_foot, planner.stance = planner.steps[:1], None, (True, True)
        centre = q.sole_pos[:, :2].mean(axis=0)
        assert planner.support.signed_distance(centre) >= cfg0.closing_margin * r
        assert planner.closing_foot(_state(centre, [0.0, 0.0], h=planner.h)) is None
        assert planner.closing_foot(_state(lead, [0.0, 0.0], h=planner.h)) is None
        planner.cfg = replace(cfg0, closing_margin=0.0)
        assert planner.closing_foot(st) is None
    finally:
        planner.cfg = cfg0
        q.sole_pos[:], q.corner_pos[:], q.foot_rot[:] = saved[0], saved[1], saved[2]
        planner.support, planner.steps, planner.closing_armed = saved[3], [], False
        planner.swing_foot, planner.stance = None, (True, True)
