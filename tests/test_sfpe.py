"""SFPE (source paper Section II, estimators.md conventions 1-7b): physics checks.

Every expectation is computed independently of estimators/sfpe.py: the anchor by hand on a
rectangle foot, energies from the vector formulas, eq. (14) written again from the paper's
symbols and solved with scipy's brentq, and the SFPE's own reduced model (pendulum about A0,
impact map of eq. 7, pendulum about S; the spherical pendulum for the turn-back case)
integrated with scipy's solve_ivp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

import estimators
from estimators import CentroidalState
from estimators.sfpe import SFPE

G0 = 9.81
M = 80.0
H = 0.95
# Rectangle foot: x in [-0.10, 0.16], y in [-0.06, 0.06] (toe at +x).
FOOT = np.array([(-0.10, -0.06), (0.16, -0.06), (0.16, 0.06), (-0.10, 0.06)])
I_HUMANOID = np.diag([12.0, 11.0, 2.5])


def make_state(com, vel, inertia=I_HUMANOID, foot=FOOT, mass=M, cop=None, **kw):
    return CentroidalState(
        mass=mass,
        com=np.asarray(com, float),
        com_vel=np.asarray(vel, float),
        angular_momentum=np.zeros(3),
        inertia=np.asarray(inertia, float),
        support_polygon=np.asarray(foot, float),
        cop=cop,
        **kw,
    )


def vel_for_dcm(com, xi_g, vz=0.0):
    """COM velocity that puts the DCM ground projection at xi_g (convention 1)."""
    b = math.sqrt((com[2]) / G0)
    return np.array([(xi_g[0] - com[0]) / b, (xi_g[1] - com[1]) / b, vz])


def sfpe(state):
    return estimators.get("sfpe").estimate(state)


def spherical(state, anchor):
    """Independent vector form of convention 3 and 5: l, theta0, omega, gamma, E0, T_C."""
    c, v = state.com, state.com_vel
    k = np.array([0.0, 0.0, 1.0])
    r = c - anchor
    ll = np.linalg.norm(r)
    theta = math.acos(r[2] / ll)
    rh = r - r[2] * k
    e_rho = rh / np.linalg.norm(rh)
    e_theta = math.cos(theta) * e_rho - math.sin(theta) * k
    e_phi = np.cross(k, e_rho)
    omega = v @ e_theta / ll
    gamma = v @ e_phi / (ll * math.sin(theta))
    return ll, theta, omega, gamma


def planar_inertias(state, u):
    n = np.cross([0.0, 0.0, 1.0], u)
    return float(n @ state.inertia @ n), float(state.inertia[2, 2])


def energies(state, anchor, u):
    m, g = state.mass, state.gravity
    ll, theta, omega, gamma = spherical(state, anchor)
    icw, icg = planar_inertias(state, u)
    iw = icw + m * ll**2
    ig0 = icg + m * ll**2 * math.sin(theta) ** 2
    e0 = 0.5 * iw * omega**2 + 0.5 * ig0 * gamma**2 + m * g * ll * math.cos(theta)
    k0 = ig0 * gamma
    tc = k0**2 / (2 * icg)
    return dict(l=ll, theta=theta, omega=omega, gamma=gamma, icw=icw, icg=icg, iw=iw,
                E0=e0, TC=tc, mgl=m * g * ll)


def eq14_physical(a, m, g, ll, icw, icg, e0, tc):
    """Eq. (14), flat ground, from the paper's symbols (eqs. 5, 8, 10, 12-14)."""
    iw = icw + m * ll**2
    d = ll * math.sin(a)
    eta = 1 + (m * ll**2 / icg) * math.sin(a) ** 2
    zeta = (icw + m * ll**2 * math.cos(2 * a)) / iw
    psi = (icg - m * d * d) / (icg + m * d * d)
    e_star = m * g * ll + psi**2 * tc
    lhs = e_star - psi**2 * tc / eta - m * g * ll * math.cos(a)
    rhs = zeta**2 * (e0 - tc / eta - m * g * ll * math.cos(a))
    return lhs - rhs


def pendulum_rhs(iw, mgl):
    return lambda t, y: [y[1], mgl * math.sin(y[0]) / iw]


# --------------------------------------------------------------------------------------------
def test_registered():
    assert "sfpe" in estimators.available()
    assert isinstance(estimators.get("sfpe"), SFPE)


def test_at_rest_over_support_is_no_step_at_g():
    bp = sfpe(make_state((0.02, 0.01, H), (0, 0, 0)))
    assert bp.diagnostics["branch"] == "at_rest"
    assert not bp.step_required and bp.valid
    np.testing.assert_allclose(bp.point, [0.02, 0.01, 0.0], atol=1e-15)


# (a) ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "com, xi_g, anchor",
    [
        ((0.02, 0.0, H), (0.05, 0.0), (0.16, 0.0)),  # ray along +x, exits at the toe
        ((0.00, 0.0, H), (0.05, 0.02), (0.15, 0.06)),  # oblique ray, exits the side edge
        ((0.02, 0.0, H), (-0.04, 0.0), (-0.10, 0.0)),  # backwards, exits at the heel
    ],
)
def test_no_step_matches_dmin_geometry_and_pendulum_turning_point(com, xi_g, anchor):
    state = make_state(com, vel_for_dcm(com, xi_g))
    bp = sfpe(state)
    d = bp.diagnostics
    assert d["branch"] == "no_step" and not bp.step_required and bp.valid
    a0 = np.array([anchor[0], anchor[1], 0.0])
    np.testing.assert_allclose(d["anchor"], a0, atol=1e-14)
    u = np.array([xi_g[0] - com[0], xi_g[1] - com[1], 0.0])
    u /= np.linalg.norm(u)
    e = energies(state, a0, u)
    assert e["E0"] <= e["mgl"]
    np.testing.assert_allclose(d["E0"], e["E0"], rtol=1e-13)
    l_star = e["E0"] / (M * G0)
    d_min = math.sqrt(e["l"] ** 2 - l_star**2)
    gdir = (state.ground_projection - a0) / np.linalg.norm(state.ground_projection - a0)
    np.testing.assert_allclose(bp.point, a0 + d_min * gdir, atol=1e-12)
    # S lies on the segment A0 -> G.
    assert 0.0 <= d_min <= np.linalg.norm(state.ground_projection - a0) + 1e-15
    assert state.hull.contains(bp.point[:2], tol=1e-12)
    # Independent physics (gamma = 0 here: C and v in the plane through A0): the pendulum about
    # A0 with inertia I^omega stops where G is d_min from A0.
    assert abs(e["gamma"]) < 1e-12
    theta_signed = -e["theta"]  # C behind A0; positive = beyond A0 along u
    rate = -e["omega"]  # omega < 0: theta decreasing while approaching A0
    assert rate > 0
    stop = lambda t, y: y[1]  # noqa: E731
    stop.terminal = True
    sol = solve_ivp(pendulum_rhs(e["iw"], e["mgl"]), (0, 10), [theta_signed, rate],
                    events=stop, rtol=1e-12, atol=1e-14)
    phi_top = sol.y_events[0][0][0]
    assert phi_top < 0  # turns back before passing over A0
    assert abs(e["l"] * math.sin(-phi_top) - d_min) < 1e-8


# (b) ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("vx", [0.55, 0.8, 1.4, 2.5])
def test_step_gamma0_reduced_model_comes_to_rest_above_s(vx):
    com = (0.02, 0.0, H)
    state = make_state(com, (vx, 0.0, 0.0))
    bp = sfpe(state)
    d = bp.diagnostics
    assert d["branch"] == "step" and bp.step_required and bp.valid
    a0 = d["anchor"]
    u = d["step_direction"]
    e = energies(state, a0, u)
    assert abs(e["gamma"]) < 1e-12
    alpha = d["alpha"]
    np.testing.assert_allclose(bp.point, a0 + 2 * e["l"] * math.sin(alpha) * u, atol=1e-12)
    m, ll, iw, icw, mgl = M, e["l"], e["iw"], e["icw"], e["mgl"]

    def post_impact(a):
        """Pendulum about A0 from theta0 to the impact at +a, then eq. 7."""
        hit = lambda t, y: y[0] - a  # noqa: E731
        hit.terminal = True
        sol = solve_ivp(pendulum_rhs(iw, mgl), (0, 10), [-e["theta"], -e["omega"]],
                        events=hit, rtol=1e-12, atol=1e-14)
        w_minus = sol.y_events[0][0][1]
        k_plus = (icw + m * ll**2 * math.cos(2 * a)) * w_minus
        return k_plus / iw

    w_plus = post_impact(alpha)
    e_plus = 0.5 * iw * w_plus**2 + mgl * math.cos(alpha)
    assert abs(e_plus - mgl) / mgl < 1e-9

    def falls_forward(a):
        w = post_impact(a)
        over = lambda t, y: y[0]  # noqa: E731  passes above S
        over.terminal = True
        back = lambda t, y: y[1]  # noqa: E731  turns back
        back.terminal = True
        sol = solve_ivp(pendulum_rhs(iw, mgl), (0, 20), [-a, w], events=[over, back],
                        rtol=1e-12, atol=1e-14)
        passed, turned = len(sol.t_events[0]) > 0, len(sol.t_events[1]) > 0
        assert passed != turned
        return passed

    assert falls_forward(0.99 * alpha)
    assert not falls_forward(1.01 * alpha)


def random_step_states(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        rot = Rotation.random(random_state=rng).as_matrix()
        inertia = rot @ np.diag(rng.uniform([8, 8, 1.5], [18, 18, 4])) @ rot.T
        speed = rng.uniform(0.3, 1.6)
        ang = rng.uniform(-math.pi, math.pi)
        com = (rng.uniform(-0.05, 0.1), rng.uniform(-0.04, 0.04), rng.uniform(0.8, 1.05))
        vel = (speed * math.cos(ang), speed * math.sin(ang), rng.uniform(-0.2, 0.2))
        st_ = make_state(com, vel, inertia=inertia, mass=rng.uniform(50, 120))
        out.append(st_)
    return out


def test_eq14_root_matches_brentq_and_energies_match_vector_form():
    checked = 0
    for state in random_step_states(400, 1):
        bp = sfpe(state)
        d = bp.diagnostics
        if d["branch"] != "step":
            continue
        e = energies(state, d["anchor"], d["step_direction"])
        for key, ref in (("E0", e["E0"]), ("T_C", e["TC"]), ("leg_length", e["l"]),
                         ("theta0", e["theta"]), ("omega", e["omega"]), ("gamma", e["gamma"]),
                         ("I_C_omega", e["icw"]), ("I_C_gamma", e["icg"])):
            assert d[key] == pytest.approx(ref, rel=1e-11, abs=1e-12), key
        args = (state.mass, state.gravity, e["l"], e["icw"], e["icg"], e["E0"], e["TC"])
        lo = e["theta"] if d["far_side"] else 0.0
        f_lo, f_hi = eq14_physical(lo, *args), eq14_physical(math.pi / 4, *args)
        # Skip the ill-conditioned knife edge E0 ~ m g l + T_C (the root is a 4th root there).
        if abs(f_lo) < 1e-6 * e["mgl"]:
            continue
        assert f_lo < 0 < f_hi
        ref = brentq(eq14_physical, lo, math.pi / 4, args=args, xtol=1e-15, rtol=1e-15)
        assert abs(d["alpha"] - ref) < 1e-10
        checked += 1
    assert checked > 150


def test_pendulum_residual_matches_paper_form_and_its_derivative():
    from estimators import _pendulum as pend

    rng = np.random.default_rng(3)
    for _ in range(50):
        m, ll = rng.uniform(40, 150), rng.uniform(0.6, 1.2)
        icw, icg = rng.uniform(1, 30), rng.uniform(0.5, 6)
        mgl = m * G0 * ll
        e0, tc = mgl * rng.uniform(0.9, 2.0), mgl * rng.uniform(0, 0.2)
        a = rng.uniform(0.01, math.pi / 4)
        args = (e0 / mgl, tc / mgl, m * ll**2 / (icw + m * ll**2), m * ll**2 / icg)
        f, df = pend.eq14(a, *args)
        assert f * mgl == pytest.approx(eq14_physical(a, m, G0, ll, icw, icg, e0, tc),
                                        rel=1e-11, abs=1e-9)
        h = 1e-6
        fd = (pend.eq14(a + h, *args)[0] - pend.eq14(a - h, *args)[0]) / (2 * h)
        assert df == pytest.approx(fd, rel=1e-6, abs=1e-8)
        x = math.sin(a) ** 2
        fx, dfx = pend.eq14_x(x, *args)
        fdx = (pend.eq14_x(x + 1e-7, *args)[0] - pend.eq14_x(x - 1e-7, *args)[0]) / 2e-7
        assert fx == f and dfx == pytest.approx(fdx, rel=1e-6, abs=1e-8)


# (c) ---------------------------------------------------------------------------------------
def test_zeta_in_unit_interval_for_random_inertias():
    rng = np.random.default_rng(2)
    seen = 0
    for _ in range(300):
        rot = Rotation.random(random_state=rng).as_matrix()
        inertia = rot @ np.diag(rng.uniform(0.01, 60.0, 3)) @ rot.T
        inertia = 0.5 * (inertia + inertia.T)
        m = rng.uniform(5, 150)
        com = (rng.uniform(-0.05, 0.1), rng.uniform(-0.04, 0.04), rng.uniform(0.3, 1.5))
        vel = (rng.uniform(-3, 3), rng.uniform(-3, 3), 0.0)
        state = make_state(com, vel, inertia=inertia, mass=m)
        d = sfpe(state).diagnostics
        if "I_C_omega" not in d:
            continue
        ml2 = m * d["leg_length"] ** 2
        iw = d["I_C_omega"] + ml2
        for a in np.linspace(0.0, math.pi / 4, 33):
            zeta = (d["I_C_omega"] + ml2 * math.cos(2 * a)) / iw
            assert -1e-15 <= zeta <= 1.0 + 1e-15
        if not math.isnan(d["zeta"]):
            assert 0.0 <= d["zeta"] <= 1.0
            seen += 1
    assert seen > 50


# (d) ---------------------------------------------------------------------------------------
def test_continuous_across_step_threshold_gamma0():
    com = np.array([0.02, 0.0, H])
    a0 = np.array([0.16, 0.0, 0.0])
    state0 = make_state(com, (0.3, 0.0, 0.0))
    e = energies(state0, a0, np.array([1.0, 0.0, 0.0]))
    # E0 = m g l at omega* with 1/2 I^omega omega*^2 = m g l (1 - cos theta0); v . e_theta = -v cos
    w_star = math.sqrt(2 * e["mgl"] * (1 - math.cos(e["theta"])) / e["iw"])
    v_star = w_star * e["l"] / math.cos(e["theta"])
    gaps_step, gaps_nostep = [], []
    deltas = [1e-4, 1e-6, 1e-8, 1e-10]
    for delta in deltas:
        below = sfpe(make_state(com, (v_star * (1 - delta), 0, 0)))
        above = sfpe(make_state(com, (v_star * (1 + delta), 0, 0)))
        assert below.diagnostics["branch"] == "no_step" and not below.step_required
        assert above.diagnostics["branch"] == "step" and above.step_required
        gaps_nostep.append(np.linalg.norm(below.point - a0))
        gaps_step.append(np.linalg.norm(above.point - a0))
    # Both sides tend to A0: the no-step side like delta^(1/2) (d_min), the step side like
    # delta^(1/4) (f ~ -eps + 2 p sin^4 alpha near alpha = 0).
    slope_ns = np.polyfit(np.log(deltas), np.log(gaps_nostep), 1)[0]
    slope_s = np.polyfit(np.log(deltas), np.log(gaps_step), 1)[0]
    assert slope_ns == pytest.approx(0.5, abs=0.02)
    assert slope_s == pytest.approx(0.25, abs=0.02)
    assert gaps_step[-1] < 0.01 and gaps_nostep[-1] < 1e-5


# (e) ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "com, xi_g, anchor, u",
    [
        # xi_g inside SP: furthest intersection of the ray G -> xi_g with the boundary.
        ((0.02, 0.0, H), (0.10, 0.0), (0.16, 0.0), (1.0, 0.0)),
        ((0.00, 0.0, H), (0.05, 0.02), (0.15, 0.06), (5 / math.hypot(5, 2), 2 / math.hypot(5, 2))),
        ((0.03, -0.02, H), (0.03, 0.05), (0.03, 0.06), (0.0, 1.0)),
        # xi_g outside SP: closest boundary point, u = unit(xi_g - A0).
        ((0.02, 0.0, H), (0.30, 0.02), (0.16, 0.02), (1.0, 0.0)),
        ((0.02, 0.0, H), (0.30, 0.20), (0.16, 0.06), (math.sqrt(0.5), math.sqrt(0.5))),
        ((0.02, 0.0, H), (-0.20, -0.01), (-0.10, -0.01), (-1.0, 0.0)),
        ((0.02, 0.01, H), (0.05, -0.30), (0.05, -0.06), (0.0, -1.0)),
    ],
)
def test_anchor_cases_of_fig2(com, xi_g, anchor, u):
    state = make_state(com, vel_for_dcm(com, xi_g))
    d = sfpe(state).diagnostics
    np.testing.assert_allclose(d["dcm_ground"], [xi_g[0], xi_g[1], 0.0], atol=1e-14)
    np.testing.assert_allclose(d["anchor"], [anchor[0], anchor[1], 0.0], atol=1e-14)
    np.testing.assert_allclose(d["step_direction"], [u[0], u[1], 0.0], atol=1e-14)
    np.testing.assert_allclose(d["plane_normal"], [-u[1], u[0], 0.0], atol=1e-14)
    assert d["xi_inside_sp"] == state.hull.contains(xi_g)


def test_dcm_crossing_the_boundary_keeps_a0_but_switches_u_to_the_edge_normal():
    # Conventions 2 and 4 at xi_g on the toe edge, push 10 degrees off the toe normal: A0 is
    # continuous, u jumps from the push direction to the edge normal, and so does S.
    com = (0.02, 0.0, H)
    d = np.array([math.cos(math.radians(10)), math.sin(math.radians(10))])
    on_edge = np.array(com[:2]) + d * (0.16 - 0.02) / d[0]
    inside = sfpe(make_state(com, vel_for_dcm(com, on_edge - 1e-9 * d)))
    outside = sfpe(make_state(com, vel_for_dcm(com, on_edge + 1e-9 * d)))
    di, do = inside.diagnostics, outside.diagnostics
    assert di["xi_inside_sp"] and not do["xi_inside_sp"]
    np.testing.assert_allclose(di["anchor"][:2], on_edge, atol=1e-8)
    np.testing.assert_allclose(do["anchor"][:2], on_edge, atol=1e-8)
    np.testing.assert_allclose(di["step_direction"][:2], d, atol=1e-12)
    np.testing.assert_allclose(do["step_direction"], [1.0, 0.0, 0.0], atol=1e-12)
    assert di["branch"] == do["branch"] == "step"
    jump = np.linalg.norm(outside.point - inside.point)
    assert 0.03 < jump < 0.09  # documented in estimators/sfpe.py (about 6 cm)


# (f) ---------------------------------------------------------------------------------------
finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    phi=st.floats(-math.pi, math.pi, **finite),
    tx=st.floats(-5, 5, **finite),
    ty=st.floats(-5, 5, **finite),
    cx=st.floats(-0.15, 0.25, **finite),
    cy=st.floats(-0.1, 0.1, **finite),
    h=st.floats(0.5, 1.2, **finite),
    vx=st.floats(-2, 2, **finite),
    vy=st.floats(-2, 2, **finite),
    vz=st.floats(-0.3, 0.3, **finite),
    eig=st.tuples(*[st.floats(0.5, 20, **finite)] * 3),
    quat=st.tuples(*[st.floats(-1, 1, **finite)] * 4),
)
def test_invariant_under_vertical_rotation_and_translation(phi, tx, ty, cx, cy, h, vx, vy, vz,
                                                           eig, quat):
    q = np.array(quat)
    assume(np.linalg.norm(q) > 0.1)
    rot0 = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    inertia = rot0 @ np.diag(eig) @ rot0.T
    inertia = 0.5 * (inertia + inertia.T)
    base = make_state((cx, cy, h), (vx, vy, vz), inertia=inertia)
    rz = Rotation.from_euler("z", phi).as_matrix()
    shift = np.array([tx, ty, 0.0])
    moved = make_state(
        rz @ base.com + shift,
        rz @ base.com_vel,
        inertia=rz @ inertia @ rz.T,
        foot=FOOT @ rz[:2, :2].T + shift[:2],
    )
    b0, b1 = sfpe(base), sfpe(moved)
    d0, d1 = b0.diagnostics, b1.diagnostics
    # Stay off the knife edges where a rounding-level change may switch branch or anchor rule.
    assume(abs(base.hull.signed_distance(base.ground_projection[:2])) > 1e-9)
    if "E0" in d0:
        assume(abs(d0["E0"] / d0["mgl"] - 1) > 1e-9)
        assume(abs(d0["E0"] - d0["T_C"] - d0["mgl"]) > 1e-9 * d0["mgl"])
        assume(abs(base.hull.signed_distance(d0["dcm_ground"][:2])) > 1e-9)
        assume(abs(base.hull.signed_distance(base.ground_projection[:2])) > 1e-9)
    assert d0["branch"] == d1["branch"]
    assert b0.step_required == b1.step_required
    np.testing.assert_allclose(b1.point, rz @ b0.point + shift, atol=1e-9)
    for key in ("alpha", "theta0", "leg_length", "E0", "T_C", "theta_star"):
        if key in d0:
            np.testing.assert_allclose(d1[key], d0[key], rtol=1e-9, atol=1e-10)


# 7b ----------------------------------------------------------------------------------------
def theta_star_closed_form(e):
    """Convention 7b: k0^2 / (2 I^gamma(theta)) + m g l cos(theta) = E0 as a cubic in x = sin^2.

    With mgl = 1 units: (1 - x)(1 + q x)^2 = (e0 (1 + q x) - tc)^2, q = m l^2 / I_C^gamma.
    """
    mgl = e["mgl"]
    e0, tc, q = e["E0"] / mgl, e["TC"] / mgl, M * e["l"] ** 2 / e["icg"]
    lhs = np.polymul([-1.0, 1.0], np.polymul([q, 1.0], [q, 1.0]))
    rhs = np.polymul([e0 * q, e0 - tc], [e0 * q, e0 - tc])
    roots = np.roots(np.polysub(lhs, rhs))
    good = []
    for x in roots:
        if abs(x.imag) > 1e-9 or not 0 < x.real <= math.sin(e["theta"]) ** 2 + 1e-12:
            continue
        x = x.real
        # the unsquared equation: sqrt(1 - x) = e0 - tc / (1 + q x) >= 0
        if abs(math.sqrt(1 - x) - (e0 - tc / (1 + q * x))) < 1e-9:
            good.append(math.asin(math.sqrt(x)))
    assert len(good) == 1
    return good[0]


@pytest.mark.parametrize("vel", [(0.45, 1.0, 0.0), (0.3, -1.4, 0.0), (0.6, 1.2, 0.1)])
def test_turn_back_closed_form_and_spherical_pendulum(vel):
    com = (0.02, 0.0, H)
    state = make_state(com, vel)
    bp = sfpe(state)
    d = bp.diagnostics
    assert d["branch"] == "turn_back" and not bp.step_required and bp.valid
    a0 = d["anchor"]
    e = energies(state, a0, d["step_direction"])
    assert e["E0"] > e["mgl"] and e["E0"] - e["TC"] - e["mgl"] < 0
    th_star = theta_star_closed_form(e)
    assert abs(d["theta_star"] - th_star) < 1e-10
    g_ = state.ground_projection
    np.testing.assert_allclose(
        bp.point, a0 + e["l"] * math.sin(th_star) * (g_ - a0) / np.linalg.norm(g_ - a0),
        atol=1e-12,
    )
    # The SFPE's spherical model (I^omega theta'' = 1/2 dI^gamma/dtheta phi'^2 + m g l sin
    # theta, k = I^gamma(theta) phi' conserved) turns back at theta* without passing over A0.
    iw, icg, mgl, ll = e["iw"], e["icg"], e["mgl"], e["l"]
    k0 = (icg + M * ll**2 * math.sin(e["theta"]) ** 2) * e["gamma"]

    def rhs(t, y):
        th, w = y
        ig = icg + M * ll**2 * math.sin(th) ** 2
        dig = M * ll**2 * math.sin(2 * th)
        phidot = k0 / ig
        return [w, (0.5 * dig * phidot**2 + mgl * math.sin(th)) / iw]

    turn = lambda t, y: y[1]  # noqa: E731
    turn.terminal = True
    sol = solve_ivp(rhs, (0, 10), [e["theta"], e["omega"]], events=turn, rtol=1e-12,
                    atol=1e-14)
    assert e["omega"] < 0 and sol.status == 1
    assert abs(sol.y_events[0][0][0] - th_star) < 1e-8


def test_jump_at_e0_equal_mgl_with_gamma_is_the_documented_one():
    # With gamma != 0, E0 -> m g l from below gives the no-step point -> A0 (d_min -> 0); from
    # above, convention 7b's point at l sin(theta*) from A0, theta* of the closed form at
    # E0 = m g l. The SFPE point jumps by that distance (estimators.md 7b documents it).
    # xi_g outside SP (so C is off the ray and gamma != 0); the vertical velocity, which does not
    # move xi_g and hence A0, tunes E0 through m g l.
    com = np.array([0.02, 0.0, H])
    vh = np.array([0.15, 0.3])

    def excess(vz):
        d = sfpe(make_state(com, (vh[0], vh[1], vz))).diagnostics
        return d["E0"] / d["mgl"] - 1.0

    d0 = sfpe(make_state(com, (vh[0], vh[1], 0.0))).diagnostics
    assert not d0["xi_inside_sp"] and d0["gamma"] != 0.0
    vz_still = d0["omega"] * d0["leg_length"] / math.sin(d0["theta0"])  # omega = 0 there
    vz_star = brentq(excess, vz_still, 0.0, xtol=1e-15, rtol=1e-15)
    below = sfpe(make_state(com, (vh[0], vh[1], vz_star - 1e-9)))
    above = sfpe(make_state(com, (vh[0], vh[1], vz_star + 1e-9)))
    assert below.diagnostics["branch"] == "no_step" and not below.step_required
    assert above.diagnostics["branch"] == "turn_back" and not above.step_required
    a0 = below.diagnostics["anchor"]
    np.testing.assert_allclose(above.diagnostics["anchor"], a0, atol=1e-15)
    assert np.linalg.norm(below.point - a0) < 1e-3
    e = energies(make_state(com, (vh[0], vh[1], vz_star)), a0,
                 above.diagnostics["step_direction"])
    assert e["E0"] == pytest.approx(e["mgl"], rel=1e-12)
    jump = e["l"] * math.sin(theta_star_closed_form(e))
    assert np.linalg.norm(above.point - a0) == pytest.approx(jump, rel=1e-6)
    assert jump > 0.01


# flagged cases -----------------------------------------------------------------------------
def test_no_root_beyond_leg_separation_is_flagged():
    inertia = np.diag([60.0, 60.0, 3.0])
    state = make_state((0.02, 0.0, H), (5.0, 0.0, 0.0), inertia=inertia)
    bp = sfpe(state)
    d = bp.diagnostics
    e = energies(state, d["anchor"], d["step_direction"])
    args = (M, G0, e["l"], e["icw"], e["icg"], e["E0"], e["TC"])
    assert eq14_physical(math.pi / 4, *args) < 0  # independently: no root up to pi/4
    assert d["branch"] == "no_root_beyond_leg_separation"
    assert not bp.valid and "leg separation" in d["reason"]
    assert bp.step_required
    np.testing.assert_allclose(
        bp.point, d["anchor"] + 2 * e["l"] * math.sin(math.pi / 4) * d["step_direction"],
        atol=1e-12,
    )


def test_far_side_step_now_is_flagged_and_far_step_root_is_ahead():
    com = (0.25, 0.0, H)  # G beyond the toe: C already past A0
    slow = sfpe(make_state(com, (0.1, 0.0, 0.0)))
    d = slow.diagnostics
    assert d["far_side"] and not d["g_inside_sp"]
    e = energies(make_state(com, (0.1, 0.0, 0.0)), d["anchor"], d["step_direction"])
    args = (M, G0, e["l"], e["icw"], e["icg"], e["E0"], e["TC"])
    assert eq14_physical(e["theta"], *args) > 0
    assert d["branch"] == "no_root_step_now" and not slow.valid and slow.step_required
    np.testing.assert_allclose(
        slow.point, d["anchor"] + 2 * e["l"] * math.sin(e["theta"]) * d["step_direction"],
        atol=1e-12,
    )
    fast = sfpe(make_state(com, (0.8, 0.0, 0.0)))
    d = fast.diagnostics
    assert d["branch"] == "step" and fast.valid and d["alpha"] > d["theta0"]


def test_g_outside_sp_requires_step_even_on_near_side():
    # G behind the heel, moving forward with xi_g inside: anchor at the toe, C on the near side.
    com = (-0.13, 0.0, H)
    state = make_state(com, vel_for_dcm(com, (0.0, 0.0)))
    bp = sfpe(state)
    d = bp.diagnostics
    assert not d["far_side"] and not d["g_inside_sp"]
    assert d["branch"] == "no_step" and bp.step_required


def test_sloped_ground_is_answered_on_the_plane():
    # issue 14: convention 8 is implemented (tests/test_slope_estimators.py checks it)
    n = np.array([0.1, 0.0, 1.0])
    state = make_state((0.02, 0.0, H), (0.5, 0.0, 0.0), ground_normal=n)
    bp = sfpe(state)
    assert bp.valid and bp.diagnostics["branch"] == "step"
    assert bp.point[2] == pytest.approx(state.ground_z(bp.point[:2]), abs=1e-12)


def test_raised_flat_ground_is_a_translation():
    base = sfpe(make_state((0.02, 0.0, H), (0.9, 0.3, 0.0)))
    up = sfpe(make_state((0.02, 0.0, H + 0.4), (0.9, 0.3, 0.0),
                         ground_point=np.array([0.0, 0.0, 0.4])))
    np.testing.assert_allclose(up.point, base.point + np.array([0.0, 0.0, 0.4]), atol=1e-12)
