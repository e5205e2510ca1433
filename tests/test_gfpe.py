"""GFPE as estimators.md reads the source paper: COP-projected anchor, point mass, zeta = cos 2a.

Expectations are computed independently: the anchor by projecting the COP by hand, the
point-mass rimless-wheel equation written again and solved with brentq, the SFPE on a state
whose anchor coincides, and the point-mass pendulum integrated with solve_ivp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import estimators
from estimators import CentroidalState
from estimators.gfpe import GFPE

G0 = 9.81
M = 80.0
H = 0.95
FOOT = np.array([(-0.10, -0.06), (0.16, -0.06), (0.16, 0.06), (-0.10, 0.06)])
I_HUMANOID = np.diag([12.0, 11.0, 2.5])


def make_state(com, vel, cop=None, inertia=I_HUMANOID, foot=FOOT, **kw):
    return CentroidalState(
        mass=M, com=np.asarray(com, float), com_vel=np.asarray(vel, float),
        angular_momentum=np.zeros(3), inertia=np.asarray(inertia, float),
        support_polygon=np.asarray(foot, float), cop=cop, **kw,
    )


def gfpe(state):
    return estimators.get("gfpe").estimate(state)


def sfpe(state):
    return estimators.get("sfpe").estimate(state)


def reference_gfpe(com, vel, anchor):
    """Independent point-mass rimless wheel about ``anchor`` (3,) in the plane along v_h."""
    com, vel, anchor = map(lambda a: np.asarray(a, float), (com, vel, anchor))
    k = np.array([0.0, 0.0, 1.0])
    u = np.array([vel[0], vel[1], 0.0]) / math.hypot(vel[0], vel[1])
    r = com - anchor
    ll = np.linalg.norm(r)
    theta = math.acos(r[2] / ll)
    rh = r - r[2] * k
    e_rho = rh / np.linalg.norm(rh) if np.linalg.norm(rh) > 1e-12 else -u
    e_theta = math.cos(theta) * e_rho - math.sin(theta) * k
    v_perp = vel @ e_theta  # velocity normal to the leg, in the plane
    mgl = M * G0 * ll
    e0 = 0.5 * M * v_perp**2 + mgl * math.cos(theta)
    if e0 <= mgl:
        l_star = e0 / (M * G0)
        d_min = math.sqrt(ll**2 - l_star**2)
        return anchor + d_min * e_rho, False, None, e0
    far = (rh @ u) > 1e-12

    def f(a):
        return mgl * (1 - math.cos(a)) - math.cos(2 * a) ** 2 * (e0 - mgl * math.cos(a))

    lo = theta if far else 0.0
    alpha = brentq(f, lo, math.pi / 4, xtol=1e-15, rtol=1e-15)
    return anchor + 2 * ll * math.sin(alpha) * u, True, alpha, e0


def test_registered():
    assert "gfpe" in estimators.available()
    assert isinstance(estimators.get("gfpe"), GFPE)


def test_at_rest_with_cop_under_com_gives_no_step():
    com = (0.03, 0.01, H)
    bp = gfpe(make_state(com, (0, 0, 0), cop=(0.03, 0.01)))
    assert not bp.step_required and bp.valid and bp.diagnostics["branch"] == "at_rest"
    np.testing.assert_allclose(bp.point, [0.03, 0.01, 0.0], atol=1e-15)


@pytest.mark.parametrize("cop", [(0.10, 0.0), (0.15, 0.03), (-0.05, 0.0)])
def test_slow_motion_with_cop_offset_is_no_step_and_matches_reference(cop):
    com, vel = (0.02, 0.0, H), (0.08, 0.0, 0.0)
    bp = gfpe(make_state(com, vel, cop=cop))
    d = bp.diagnostics
    anchor = np.array([cop[0], 0.0, 0.0])  # projection into the plane y = 0
    np.testing.assert_allclose(d["anchor"], anchor, atol=1e-15)
    assert d["cop_plane_distance"] == pytest.approx(abs(cop[1]), abs=1e-15)
    point, step, _, e0 = reference_gfpe(com, vel, anchor)
    assert not step and d["branch"] == "no_step" and not bp.step_required
    np.testing.assert_allclose(bp.point, point, atol=1e-12)
    assert d["E0"] == pytest.approx(e0, rel=1e-13)


def test_cop_under_com_moving_steps_and_small_speed_gives_a_4th_root_step():
    # With A = G the point mass sits on top of its anchor: any speed needs a step, and for small
    # speeds the step length goes like speed^(1/2) (f ~ -eps + 2 alpha^4, eps ~ v^2).
    com = (0.02, 0.0, H)
    lengths = []
    speeds = [1e-3, 1e-2, 1e-1]
    for v in speeds:
        bp = gfpe(make_state(com, (v, 0, 0), cop=(0.02, 0.0)))
        assert bp.step_required and bp.diagnostics["branch"] == "step"
        _, _, alpha, _ = reference_gfpe(com, (v, 0, 0), (0.02, 0.0, 0.0))
        assert bp.diagnostics["alpha"] == pytest.approx(alpha, abs=1e-10)
        lengths.append(np.linalg.norm(bp.point[:2] - [0.02, 0.0]))
    slope = np.polyfit(np.log(speeds), np.log(lengths), 1)[0]
    assert slope == pytest.approx(0.5, abs=0.02)


def test_cop_none_falls_back_to_g_and_says_so():
    bp = gfpe(make_state((0.02, 0.0, H), (0.5, 0.1, 0.0)))
    d = bp.diagnostics
    assert d["anchor_source"] == "G (cop is None)"
    np.testing.assert_allclose(d["anchor"], [0.02, 0.0, 0.0], atol=1e-15)
    assert math.isnan(d["cop_plane_distance"])


@pytest.mark.parametrize("vx", [0.05, 0.3, 0.7, 1.5, 3.0])
def test_agrees_with_sfpe_equations_when_ic_zero_and_anchor_coincides(vx):
    # SFPE on the ray along +x: A0 = toe (0.16, 0), gamma = 0. GFPE with the COP at the toe
    # has the same anchor; with I_C -> 0 the SFPE equations are the GFPE's.
    com = (0.02, 0.0, H)
    tiny = np.eye(3) * 1e-9
    state = make_state(com, (vx, 0.0, 0.0), cop=(0.16, 0.0), inertia=tiny)
    s, g = sfpe(state), gfpe(state)
    ds, dg = s.diagnostics, g.diagnostics
    np.testing.assert_allclose(ds["anchor"], [0.16, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(dg["anchor"], ds["anchor"], atol=1e-15)
    assert dg["branch"] == ds["branch"]
    assert dg["E0"] == pytest.approx(ds["E0"], rel=1e-9)
    assert dg["leg_length"] == pytest.approx(ds["leg_length"], rel=1e-15)
    assert g.step_required == s.step_required
    np.testing.assert_allclose(g.point, s.point, atol=1e-7)
    if ds["branch"] == "step":
        assert dg["alpha"] == pytest.approx(ds["alpha"], abs=1e-8)
        assert dg["zeta"] == pytest.approx(ds["zeta"], abs=1e-8)


def test_step_point_comes_to_rest_in_point_mass_model():
    com, vel, cop = (0.02, 0.0, H), (0.9, 0.0, 0.0), (0.12, 0.0)
    bp = gfpe(make_state(com, vel, cop=cop))
    d = bp.diagnostics
    assert d["branch"] == "step"
    point, _, alpha, _ = reference_gfpe(com, vel, (0.12, 0.0, 0.0))
    assert d["alpha"] == pytest.approx(alpha, abs=1e-10)
    np.testing.assert_allclose(bp.point, point, atol=1e-12)
    # Pendulum (point mass) about A from theta0 to the impact, v+ = cos(2 alpha) v-, post-impact
    # energy equals m g l.
    ll, mgl = d["leg_length"], d["mgl"]
    iw = M * ll**2
    hit = lambda t, y: y[0] - alpha  # noqa: E731
    hit.terminal = True
    sol = solve_ivp(lambda t, y: [y[1], mgl * math.sin(y[0]) / iw], (0, 10),
                    [-d["theta0"], -d["omega"]], events=hit, rtol=1e-12, atol=1e-14)
    w_plus = math.cos(2 * alpha) * sol.y_events[0][0][1]
    assert 0.5 * iw * w_plus**2 + mgl * math.cos(alpha) == pytest.approx(mgl, rel=1e-9)


def test_cop_jump_moves_gfpe_but_not_sfpe():
    # The paper's criticism (Section III): the COP jumps from heel to toe (same C, v); the GFPE
    # point moves by the amount the reference model predicts, the SFPE point does not move.
    com, vel = (0.02, 0.0, H), (0.9, 0.0, 0.0)
    heel, toe = (-0.09, 0.0), (0.15, 0.0)
    g_heel = gfpe(make_state(com, vel, cop=heel))
    g_toe = gfpe(make_state(com, vel, cop=toe))
    s_heel = sfpe(make_state(com, vel, cop=heel))
    s_toe = sfpe(make_state(com, vel, cop=toe))
    ref_heel = reference_gfpe(com, vel, (heel[0], 0.0, 0.0))[0]
    ref_toe = reference_gfpe(com, vel, (toe[0], 0.0, 0.0))[0]
    moved = np.linalg.norm(g_toe.point - g_heel.point)
    assert moved == pytest.approx(np.linalg.norm(ref_toe - ref_heel), abs=1e-12)
    assert moved > 0.2  # 0.231 m for this 0.24 m COP jump (0.9 m/s push)
    np.testing.assert_array_equal(s_toe.point, s_heel.point)


def test_far_side_reference_and_flags():
    # COP behind G: C already beyond A; a slow state needs "step now" (flagged), a fast one has
    # its root ahead of theta0.
    com = (0.02, 0.0, H)
    slow = gfpe(make_state(com, (0.25, 0.0, 0.0), cop=(-0.09, 0.0)))
    d = slow.diagnostics
    assert d["far_side"]
    if d["branch"] == "step":
        point, _, alpha, _ = reference_gfpe(com, (0.25, 0, 0), (-0.09, 0.0, 0.0))
        assert d["alpha"] == pytest.approx(alpha, abs=1e-10) and alpha > d["theta0"]
    fast = gfpe(make_state(com, (1.2, 0.0, 0.0), cop=(-0.09, 0.0)))
    point, _, alpha, _ = reference_gfpe(com, (1.2, 0, 0), (-0.09, 0.0, 0.0))
    assert fast.diagnostics["alpha"] == pytest.approx(alpha, abs=1e-10)
    np.testing.assert_allclose(fast.point, point, atol=1e-12)
    # Far side with E0 just above m g l: f(theta0) > 0 -> step now, flagged. With vz = 0,
    # T0 = 1/2 m (v cos theta0)^2 and f(theta0) > 0 < E0 - m g l holds for
    # m g l (1 - cos theta0) < T0 < m g l (1 - cos theta0) / cos^2(2 theta0).
    com_far = (0.25, 0.0, H)
    ll = math.hypot(0.23, H)
    th = math.atan2(0.23, H)
    t_lo = G0 * ll * (1 - math.cos(th))
    t_hi = t_lo / math.cos(2 * th) ** 2
    v_mid = math.sqrt(t_lo + t_hi) / math.cos(th)  # 1/2 v_perp^2 = (t_lo + t_hi) / 2 per kg
    flagged = gfpe(make_state(com_far, (v_mid, 0.0, 0.0), cop=(0.02, 0.0)))
    fd = flagged.diagnostics
    ll, th = fd["leg_length"], fd["theta0"]
    mgl = fd["mgl"]
    f_th = mgl * (1 - math.cos(th)) - math.cos(2 * th) ** 2 * (fd["E0"] - mgl * math.cos(th))
    assert fd["E0"] > fd["mgl"] and f_th > 0
    assert fd["branch"] == "no_root_step_now" and not flagged.valid and flagged.step_required
    step_now = fd["anchor"] + 2 * ll * math.sin(th) * fd["step_direction"]
    np.testing.assert_allclose(flagged.point, step_now, atol=1e-12)


def test_oblique_velocity_plane_and_projection():
    com, vel, cop = (0.02, 0.01, H), (0.6, 0.6, 0.0), (0.10, -0.03)
    d = gfpe(make_state(com, vel, cop=cop)).diagnostics
    u = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    g = np.array([0.02, 0.01, 0.0])
    a = g + ((np.array([*cop, 0.0]) - g) @ u) * u
    np.testing.assert_allclose(d["anchor"], a, atol=1e-15)
    np.testing.assert_allclose(d["plane_normal"], [-u[1], u[0], 0.0], atol=1e-15)
    off = np.array([*cop, 0.0]) - g
    assert d["cop_plane_distance"] == pytest.approx(abs(off @ [-u[1], u[0], 0.0]), abs=1e-15)


def test_sloped_ground_is_answered_on_the_plane():
    # issue 14: convention 8 is implemented (tests/test_slope_estimators.py checks it)
    state = make_state((0.02, 0.0, H), (0.5, 0.0, 0.0), ground_normal=np.array([0.0, 0.1, 1.0]))
    bp = gfpe(state)
    assert bp.valid and bp.diagnostics["branch"] != "unsupported_ground"
    assert bp.point[2] == pytest.approx(state.ground_z(bp.point[:2]), abs=1e-12)
