"""Estimators on one inclined ground plane (issue 14 item 1, estimators.md convention 8).

Every expectation is computed independently of the estimators' code:

* the SFPE's and GFPE's reduced model integrated with scipy on the slope: inverted pendulum
  about A0 until the swing leg (length l) reaches the estimator's S, the impact as conservation
  of angular momentum about S written from vectors (eq. 7 without its cos 2 alpha closed
  form), pendulum about S: the post-impact energy equals the potential at the top, a step 0.2 %
  longer turns back and one 0.2 % shorter passes over, uphill and downhill;
* the 3D FPE's foot: angular momentum about F from vectors, the energy to rise above F;
* ICP/DCM: the point-mass LIPM on the plane integrated with the pendulum force along C - p
  (its magnitude from the constraint that C moves parallel to the plane, not from g / h);
* beta -> 0 continuity with flat ground, with a tolerance derived below;
* invariance under rotation about the vertical and translation. The estimators take gravity
  as -z always (CentroidalState holds its magnitude only), so the whole-scene rotation that
  makes the slope horizontal cannot be expressed; this is the invariance that can;
* the contract on 5 and 10 deg planes: a finite point on the plane, no step at rest.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import estimators
from estimators import CentroidalState
from estimators.fpe import fpe_slope_residual
from estimators.plane import Slope

G0 = 9.81
M = 80.0
# A narrow kite foot with its toe vertex at (0.16, 0): the toe is the anchor for a forward push
# whatever the (modest) in-plane metric, so the motion stays in the vertical x-z plane.
KITE = np.array([(0.16, 0.0), (-0.10, 0.06), (-0.12, 0.0), (-0.10, -0.06)])
RECT = np.array([(-0.10, -0.16), (0.16, -0.16), (0.16, 0.16), (-0.10, 0.16)])
I_HUM = np.diag([12.0, 11.0, 2.5])
CORE = [n for n in estimators.available()
        if type(estimators.get(n)).__module__.startswith("estimators.")]  # fmt: skip


def normal(tilt: float, azimuth: float) -> np.ndarray:
    """Unit normal of a plane rising by ``tilt`` [rad] toward the azimuth ``azimuth`` [rad]."""
    return np.array([-math.sin(tilt) * math.cos(azimuth), -math.sin(tilt) * math.sin(azimuth),
                     math.cos(tilt)])  # fmt: skip


def zplane(n: np.ndarray, p: np.ndarray, x: float, y: float) -> float:
    """Height of the plane (point p, normal n) at (x, y), written from the plane equation."""
    return float(p[2] - (n[0] * (x - p[0]) + n[1] * (y - p[1])) / n[2])


def slope_state(com_xy, h, vel, tilt=0.0, azimuth=0.0, p=(0.0, 0.0, 0.0), inertia=I_HUM,
                foot=KITE, H=(0.0, 0.0, 0.0), cop=None, mass=M, flat=False) -> CentroidalState:
    """A state with C at vertical height h above the plane at com_xy."""
    n = np.array([0.0, 0.0, 1.0]) if flat else normal(tilt, azimuth)
    p = np.asarray(p, float)
    com = np.array([com_xy[0], com_xy[1], zplane(n, p, *com_xy) + h])
    return CentroidalState(
        mass=mass, com=com, com_vel=np.asarray(vel, float), angular_momentum=np.asarray(H, float),
        inertia=np.asarray(inertia, float), support_polygon=np.asarray(foot, float), cop=cop,
        ground_point=p, ground_normal=n,
    )  # fmt: skip


def est(name: str, state: CentroidalState) -> estimators.BalancePoint:
    return estimators.get(name).estimate(state)


# --------------------------------------------------------------------------------------------
# SFPE / GFPE: the reduced model integrated on the slope
# --------------------------------------------------------------------------------------------
def cross2(r: np.ndarray, v: np.ndarray) -> float:
    """Angular momentum per unit mass in the theta sense (theta from +z toward +x)."""
    return float(r[1] * v[0] - r[0] * v[1])


def pendulum(i_pivot: float, mgl: float):
    def rhs(_t, y):
        return [y[1], mgl * math.sin(y[0]) / i_pivot]

    return rhs


def reduced_model(c, v, a0, s, i_c, m=M, g=G0, t_end=8.0):
    """Integrate the rimless wheel in the x-z plane: about a0, impact at s, about s.

    Args:
        c, v: COM (x, z) and velocity (x, z); a0, s: anchor and new foot (x, z) [m].
        i_c: Planar inertia about C [kg m^2].

    Returns:
        dict: ``l``, ``E_plus`` (post-impact energy about s, potential from s), ``mgl``, and
        ``outcome`` of the post-impact pendulum ("over": C passed above s, "back": it turned
        back before), ``theta_end`` (angle about s where it stopped or passed).
    """
    r = c - a0
    ll = float(np.hypot(*r))
    th = math.atan2(r[0], r[1])  # signed: negative behind the anchor
    e_th = np.array([math.cos(th), -math.sin(th)])
    w0 = float(v @ e_th) / ll  # the velocity along the leg is dropped (convention 3)
    i_p = i_c + m * ll * ll
    mgl = m * g * ll

    def touch(_t, y):  # the swing leg of length l reaches s
        cc = a0 + ll * np.array([math.sin(y[0]), math.cos(y[0])])
        return float(np.hypot(*(cc - s))) - ll

    touch.terminal = True
    touch.direction = -1
    sol = solve_ivp(pendulum(i_p, mgl), (0.0, t_end), [th, w0], events=touch, rtol=1e-12,
                    atol=1e-13)  # fmt: skip
    assert sol.t_events[0].size == 1, "the swing leg never reached S"
    th_m, w_m = sol.y_events[0][0]
    cc = a0 + ll * np.array([math.sin(th_m), math.cos(th_m)])
    v_m = w_m * np.array([cc[1] - a0[1], -(cc[0] - a0[0])])
    k_plus = i_c * w_m + m * cross2(cc - s, v_m)  # conserved about s through the impact
    w_p = k_plus / i_p
    th_p = math.atan2(cc[0] - s[0], cc[1] - s[1])  # negative: C behind s
    e_plus = 0.5 * i_p * w_p * w_p + m * g * (cc[1] - s[1])

    def over(_t, y):
        return y[0]

    def back(_t, y):
        return y[1]

    over.terminal = back.terminal = True
    post = solve_ivp(pendulum(i_p, mgl), (0.0, t_end), [th_p, w_p], events=[over, back],
                     rtol=1e-12, atol=1e-13)  # fmt: skip
    if post.t_events[0].size:
        outcome, th_end = "over", 0.0
    elif post.t_events[1].size:
        outcome, th_end = "back", float(post.y_events[1][0][0])
    else:
        outcome, th_end = "none", float(post.y[0, -1])
    return {"l": ll, "E_plus": e_plus, "mgl": mgl, "outcome": outcome, "theta_end": th_end,
            "theta_minus": th_m, "theta_plus": th_p}  # fmt: skip


SLOPE_CASES = [  # (tilt deg, azimuth deg): uphill/downhill along the push, and oblique
    (5.0, 0.0), (-5.0, 0.0), (10.0, 0.0), (-10.0, 0.0), (10.0, 40.0), (10.0, -140.0),
]


def xz(p3: np.ndarray) -> np.ndarray:
    return np.array([p3[0], p3[2]])


@pytest.mark.parametrize("tilt,azimuth", SLOPE_CASES)
@pytest.mark.parametrize("name,com_x,vx", [
    ("sfpe", 0.02, 0.7), ("sfpe", 0.05, 1.1), ("sfpe", -0.05, 0.8),
    ("gfpe", 0.02, 0.7), ("gfpe", 0.08, 1.0),
])  # fmt: skip
def test_reduced_model_on_the_slope_comes_to_rest_above_s(name, com_x, vx, tilt, azimuth):
    """gamma = 0, motion in the impact plane: E+ = m g l to 1e-9 relative, and S brackets.

    Tolerance: eq. (14) is solved to 1e-14 rad and the ODEs to rtol 1e-12, so the energy
    balance holds to ~1e-11; 1e-9 leaves room for the event location. A step 0.2 % longer or
    shorter changes E+ by ~1e-3 m g l, far above that.
    """
    t, az = math.radians(tilt), math.radians(azimuth)
    gfpe = name == "gfpe"
    inertia = np.diag([1e-9, 1e-9, 1e-9]) if gfpe else I_HUM  # the GFPE ignores I_C
    cop = np.array([0.16, 0.0]) if gfpe else None  # the GFPE's anchor: the COP, at the toe
    state = slope_state((com_x, 0.0), 0.95, (vx, 0.0, 0.0), t, az, inertia=inertia, cop=cop)
    bp = est(name, state)
    d = bp.diagnostics
    assert bp.valid and d["branch"] == "step", d
    assert bp.step_required
    np.testing.assert_allclose(d["anchor"][:2], [0.16, 0.0], atol=1e-12)
    assert abs(bp.point[1]) < 1e-12  # S in the x-z plane
    n, p = state.ground_normal, state.ground_point
    assert abs((bp.point - p) @ n) < 1e-12  # S on the plane
    beta = math.atan(math.tan(t) * math.cos(az))
    assert d["beta"] == pytest.approx(beta, abs=1e-14)
    i_c = 0.0 if gfpe else float(inertia[1, 1])
    c, v, a0, s = xz(state.com), xz(state.com_vel), xz(d["anchor"]), xz(bp.point)
    r = reduced_model(c, v, a0, s, i_c)
    assert r["l"] == pytest.approx(d["leg_length"], rel=1e-13)
    # the paper's angles, from the integrated geometry
    assert r["theta_minus"] == pytest.approx(d["alpha"] - beta, abs=1e-8)
    assert -r["theta_plus"] == pytest.approx(d["alpha"] + beta, abs=1e-8)
    assert r["E_plus"] == pytest.approx(r["mgl"], rel=1e-9)
    for factor, outcome in ((1.002, "back"), (0.998, "over")):
        s2 = a0 + factor * (s - a0)  # still on the plane's line through A0
        assert reduced_model(c, v, a0, s2, i_c)["outcome"] == outcome, (factor, r)


def test_uphill_impact_can_come_before_the_top_and_downhill_steps_are_longer():
    """Uphill the chord is shorter and the impact may come before C passes A0 (theta- < 0)."""
    lengths = {}
    for tilt in (-10.0, 0.0, 10.0):
        s = slope_state((0.02, 0.0), 0.95, (0.9, 0.0, 0.0), math.radians(tilt), 0.0,
                        flat=tilt == 0.0)  # fmt: skip
        bp = est("sfpe", s)
        assert bp.valid and bp.diagnostics["branch"] == "step"
        lengths[tilt] = bp.point[0] - 0.16
    assert lengths[10.0] < lengths[0.0] < lengths[-10.0]
    # a moderate push at 10 deg uphill: the root has alpha < beta, i.e. theta- = alpha - beta < 0
    s = slope_state((-0.05, 0.0), 0.95, (0.8, 0.0, 0.0), math.radians(10.0), 0.0)
    d = est("sfpe", s).diagnostics
    assert d["branch"] == "step" and d["alpha"] < d["beta"]


def test_uphill_step_now_is_flagged_and_is_an_upper_bound():
    """C 6 cm behind the toe, 10 deg uphill, slow: every step the rimless wheel can still take
    (its swing foot on the plane now or later) is too long. Flagged; the point is the earliest
    step, where the swing leg touches the plane now, and the reduced model falls back from it.
    """
    s = slope_state((0.10, 0.0), 0.95, (0.45, 0.0, 0.0), math.radians(10.0), 0.0)
    bp = est("sfpe", s)
    d = bp.diagnostics
    assert d["branch"] == "no_root_step_now" and not bp.valid and bp.step_required
    assert "earliest step the slope allows" in d["reason"]
    c, a0, sp = xz(s.com), xz(d["anchor"]), xz(bp.point)
    assert np.hypot(*(c - sp)) == pytest.approx(d["leg_length"], rel=1e-12)  # touching now
    # C 1 nm back so that the touch event is met at once (the impact is now)
    r = reduced_model(c - np.array([1e-9, 0.0]), xz(s.com_vel), a0, sp, float(I_HUM[1, 1]))
    assert r["theta_minus"] == pytest.approx(-d["theta0"], abs=1e-8)
    assert r["outcome"] == "back" and r["E_plus"] < r["mgl"]
    assert d["alpha"] == pytest.approx(d["beta"] - d["theta0"], abs=1e-14)


def test_eq14_slope_derivative_matches_finite_differences():
    from estimators._pendulum import eq14, eq14_slope

    rng = np.random.default_rng(3)
    for _ in range(200):
        a, beta = rng.uniform(0.02, 0.78), rng.uniform(-0.3, 0.3)
        e0, tc, p, qg = rng.uniform(1.0, 1.5), rng.uniform(0.0, 0.2), rng.uniform(0.9, 1.0), \
            rng.uniform(5.0, 80.0)  # fmt: skip
        for tcx in (0.0, tc):
            _f, df = eq14_slope(a, beta, e0, tcx, p, qg)
            hstep = 1e-6
            num = (eq14_slope(a + hstep, beta, e0, tcx, p, qg)[0]
                   - eq14_slope(a - hstep, beta, e0, tcx, p, qg)[0]) / (2 * hstep)  # fmt: skip
            assert df == pytest.approx(num, abs=1e-7)
            assert eq14_slope(a, 0.0, e0, tcx, p, qg)[0] == pytest.approx(
                eq14(a, e0, tcx, p, qg)[0], abs=1e-14)  # fmt: skip


# --------------------------------------------------------------------------------------------
# 3D FPE: the foot on the plane
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("tilt,azimuth", [*SLOPE_CASES, (0.0, 0.0)])
@pytest.mark.parametrize("vx,vz,wy", [(0.6, 0.0, 0.0), (1.2, -0.1, 0.4), (-0.9, 0.05, -0.3)])
def test_fpe3d_foot_on_the_plane_balances_the_energy(tilt, azimuth, vx, vz, wy):
    """Instant placement at F on the plane along u; the impact about F from vectors.

    The post-impact kinetic energy ``(n . H_F)^2 / (2 (J + m l^2))`` must equal
    ``m g (l - (C_z - F_z))`` to 1e-10 relative (the root is solved to 1e-14 in t).
    """
    t, az = math.radians(tilt), math.radians(azimuth)
    w = np.array([0.0, wy, 0.0])
    state = slope_state((0.0, 0.0), 0.9, (vx, 0.0, vz), t, az, foot=RECT, H=I_HUM @ w,
                        flat=tilt == 0.0)  # fmt: skip
    bp = est("fpe3d", state)
    d = bp.diagnostics
    assert bp.valid, d
    n, p = state.ground_normal, state.ground_point
    assert abs((bp.point - p) @ n) < 1e-12
    c, v, f = state.com, state.com_vel, bp.point
    u = np.sign(vx) * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(d["direction"], u, atol=1e-12)
    assert abs(f[1] - c[1]) < 1e-12 and (f[0] - c[0]) * u[0] > 0  # ahead of G along u
    nn = d["plane_normal"]
    h_f = I_HUM @ w + np.cross(c - f, M * v)  # momentum about the foot
    ll = np.linalg.norm(c - f)
    t_plus = (nn @ h_f) ** 2 / (2.0 * (nn @ I_HUM @ nn + M * ll * ll))
    assert t_plus == pytest.approx(M * G0 * (ll - (c[2] - f[2])), rel=1e-10)
    assert d["leg_length"] == pytest.approx(ll, rel=1e-13)


def test_fpe3d_uphill_without_a_foothold_below_the_com_is_flagged():
    # Where the plane reaches the COM's height (t = 1 / rise) the residual is
    # (j w + h v_k / rise)^2 / (j + h^2 / rise^2) - 2 g h / rise: negative (a root exists)
    # unless C rises or spins fast. 30 deg uphill with C rising at 8 m/s: no foothold.
    s = slope_state((0.0, 0.0), 0.9, (1.0, 0.0, 8.0), math.radians(30.0), 0.0, foot=RECT)
    bp = est("fpe3d", s)
    assert not bp.valid and "no FPE root on the slope" in bp.diagnostics["reason"]
    assert np.all(np.isfinite(bp.point))
    d = bp.diagnostics
    tt = d["step_length"] / 0.9
    rise = math.tan(math.radians(30))
    assert tt == pytest.approx(1.0 / rise, rel=1e-9)
    assert fpe_slope_residual(tt, d["inertia_plane"] / M, 0.9, d["v_u"], 8.0, d["w_n"], G0,
                              rise)[0] > 0  # fmt: skip


# --------------------------------------------------------------------------------------------
# ICP / DCM: the LIPM on the plane
# --------------------------------------------------------------------------------------------
def lipm_on_plane(state: CentroidalState, cop_xy: np.ndarray, t_end: float):
    """Point mass, force lam (C - p) from the COP p on the plane, C kept parallel to the plane.

    lam is solved from the constraint C_z'' = s . C_h'' (not taken as m g / h), so the
    closed form ``lam = m g / h`` is checked, not assumed.
    """
    n, p0 = state.ground_normal, state.ground_point
    s = -n[:2] / n[2]
    p = np.array([cop_xy[0], cop_xy[1], zplane(n, p0, *cop_xy)])
    g = state.gravity

    def rhs(_t, y):
        c, v = y[:3], y[3:]
        r = c - p
        lam = g / (r[2] - s @ r[:2])  # from z'' = s . xy'': lam (r_z - s . r_h) = g
        return np.r_[v, lam * r - [0.0, 0.0, g]]

    return solve_ivp(rhs, (0.0, t_end), np.r_[state.com, state.com_vel], rtol=1e-12,
                     atol=1e-13, dense_output=True)  # fmt: skip


@pytest.mark.parametrize("tilt,azimuth", SLOPE_CASES)
def test_icp_is_the_lipm_capture_point_on_the_plane(tilt, azimuth):
    """COP at the ICP: C comes to rest above it; elsewhere: xi(t) = p + (xi0 - p) e^(w t).

    Tolerances: after 6 time constants the COM is within e^-6 |C_h - p_h| (< 1 mm) of p and
    the ICP's divergence matches the closed form to 1e-7 m (ODE rtol 1e-12 over ~4 s).
    """
    t, az = math.radians(tilt), math.radians(azimuth)
    n = normal(t, az)
    s = -n[:2] / n[2]
    vh = np.array([0.35, -0.2])
    vel = np.r_[vh, s @ vh]  # parallel to the plane
    state = slope_state((0.01, 0.02), 0.9, vel, t, az, foot=RECT)
    icp = est("icp", state)
    dcm = est("dcm", state)
    np.testing.assert_allclose(dcm.point, icp.point, atol=1e-12)  # dz_vrp = h: the same point
    assert abs((icp.point - state.ground_point) @ n) < 1e-12
    h = state.com[2] - zplane(n, state.ground_point, *state.com[:2])
    w0 = math.sqrt(G0 / h)
    assert icp.diagnostics["omega0"] == pytest.approx(w0, rel=1e-14)
    sol = lipm_on_plane(state, icp.point[:2], 6.0 / w0)
    c_end = sol.y[:3, -1]
    assert np.linalg.norm(c_end[:2] - icp.point[:2]) < math.exp(-6.0) * 0.5
    # C stayed at vertical height h above the plane all along
    for tt in np.linspace(0.0, 6.0 / w0, 7):
        cc = sol.sol(tt)[:3]
        assert cc[2] - zplane(n, state.ground_point, *cc[:2]) == pytest.approx(h, abs=1e-9)
    # COP held elsewhere: the ICP of the integrated state diverges as the closed form says
    p = np.array([0.05, -0.03])
    sol = lipm_on_plane(state, p, 4.0)
    xi0 = icp.point[:2]
    for tt in (0.5, 1.5, 3.0):
        y = sol.sol(tt)
        s_t = slope_state(y[:2], y[2] - zplane(n, state.ground_point, *y[:2]), y[3:], t, az,
                          foot=RECT)  # fmt: skip
        xi_t = est("icp", s_t).point[:2]
        np.testing.assert_allclose(xi_t, p + (xi0 - p) * math.exp(w0 * tt), atol=1e-7)


def test_icp_margin_is_an_in_plane_distance():
    t = math.radians(10.0)
    state = slope_state((0.0, 0.0), 0.9, (1.5, 0.0, 0.0), t, 0.0, foot=RECT)
    bp = est("icp", state)
    # ICP beyond the toe edge x = 0.16 along the slope's direction: in-plane distance
    assert bp.step_required
    assert -bp.diagnostics["margin"] == pytest.approx((bp.point[0] - 0.16) / math.cos(t),
                                                      rel=1e-12)  # fmt: skip


# --------------------------------------------------------------------------------------------
# beta -> 0 and invariance
# --------------------------------------------------------------------------------------------
CONT_STATES = [  # (com_xy, h, vel, H), away from branch boundaries
    ((0.02, 0.0), 0.95, (0.7, 0.1, 0.0), (0.0, 2.0, 0.5)),
    ((0.0, 0.01), 0.9, (1.3, -0.4, 0.05), (1.0, -3.0, 0.0)),
    ((0.05, 0.02), 0.92, (0.2, 0.1, 0.0), (0.0, 0.0, 0.0)),
    ((-0.02, 0.03), 1.0, (-0.6, 0.5, 0.0), (0.5, 0.5, 1.0)),
    ((0.3, 0.0), 0.85, (0.8, 0.0, -0.1), (0.0, 1.0, 0.0)),  # G outside, far side
]


@pytest.mark.parametrize("name", CORE)
@pytest.mark.parametrize("case", range(len(CONT_STATES)))
@pytest.mark.parametrize("azimuth", [0.0, 1.0, 2.5])
def test_tilt_to_zero_is_continuous_with_flat_ground(name, case, azimuth):
    """A plane tilted by eps = 1e-6 rad about a horizontal axis through the ground point.

    Derived tolerance: the plane moves by at most eps R (R <= 0.5 m from the ground point at
    every point involved) and beta = atan(rise) by at most eps. ICP, DCM, FPE and the no-step
    points move with the plane: |dS| <= eps (R + O(h eps)) -> 1 m/rad. The stepping SFPE/GFPE
    point S = A0 + 2 l sin(alpha) cos(beta) u moves by 2 l cos(alpha) |d alpha / d beta|,
    and from eq. (14) at beta = 0, ``df/dbeta = sin(theta+) + zeta^2 sin(theta-) ~ 2 alpha``
    while ``df/dalpha ~ 8 p alpha^3`` (tc = 0; T_C adds to both), so
    ``|dalpha/dbeta| ~ 1 / (4 p alpha^2)``: large near the step threshold (alpha small).
    Bound used: eps (1 + 1.5 l / (1.9 alpha^2)) (p >= 0.95 here; 1.5 for the higher-order
    terms). The difference must also be O(eps): doubling eps doubles it (ratio 2 +- 0.05)
    unless it is at rounding level.
    """
    com_xy, h, vel, H = CONT_STATES[case]
    cop = np.array([0.03, 0.0])
    kw = dict(foot=RECT, H=np.asarray(H), cop=cop)
    flat = est(name, slope_state(com_xy, h, vel, flat=True, **kw))
    diffs = []
    for eps in (1e-6, 2e-6):
        tilted = est(name, slope_state(com_xy, h, vel, eps, azimuth, **kw))
        assert tilted.valid == flat.valid and tilted.step_required == flat.step_required
        assert tilted.diagnostics.get("branch") == flat.diagnostics.get("branch")
        diffs.append(float(np.linalg.norm(tilted.point - flat.point)))
    d = flat.diagnostics
    alpha = d.get("alpha", math.nan)
    bound = 1.0 if not alpha > 0.0 else 1.0 + 1.5 * d["leg_length"] / (1.9 * alpha * alpha)
    assert diffs[0] < 1e-6 * bound, (diffs[0] / 1e-6, bound)
    if diffs[0] > 1e-11:
        assert diffs[1] / diffs[0] == pytest.approx(2.0, abs=0.05)


def rotz(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("name", CORE)
def test_invariant_under_vertical_rotation_and_translation_on_a_slope(name):
    """Rotate the whole scene about z by phi and translate it: the answer moves with it (1e-9 m).

    Gravity is -z for every estimator, so only rotations about the vertical keep it; the
    plane, support polygon, COP, velocities, momentum and inertia all rotate.
    """
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(60):
        tilt, az = math.radians(rng.uniform(2.0, 12.0)), rng.uniform(-math.pi, math.pi)
        com_xy = rng.uniform(-0.05, 0.05, 2)
        vel = np.r_[rng.uniform(-1.4, 1.4, 2), rng.uniform(-0.1, 0.1)]
        H = rng.uniform(-2.0, 2.0, 3)
        cop = rng.uniform(-0.05, 0.1, 2)
        a = slope_state(com_xy, 0.93, vel, tilt, az, foot=RECT, H=H, cop=cop)
        phi, tr = rng.uniform(-math.pi, math.pi), rng.uniform(-2.0, 2.0, 3)
        R = rotz(phi)
        b = CentroidalState(
            mass=M, com=R @ a.com + tr, com_vel=R @ a.com_vel, angular_momentum=R @ H,
            inertia=R @ I_HUM @ R.T, support_polygon=RECT @ R[:2, :2].T + tr[:2],
            cop=R[:2, :2] @ cop + tr[:2], ground_point=R @ a.ground_point + tr,
            ground_normal=R @ a.ground_normal,
        )  # fmt: skip
        pa, pb = est(name, a), est(name, b)
        if pa.diagnostics.get("branch") != pb.diagnostics.get("branch"):
            continue  # a state on a branch boundary (rounding decides); counted below
        checked += 1
        assert pa.step_required == pb.step_required and pa.valid == pb.valid
        np.testing.assert_allclose(pb.point, R @ pa.point + tr, atol=1e-9)
    assert checked >= 55


# --------------------------------------------------------------------------------------------
# contract on 5 and 10 deg
# --------------------------------------------------------------------------------------------
def random_slope_states(tilt_deg: float, count: int, seed: int):
    rng = np.random.default_rng(seed)
    sole = np.array([[0.13, 0.055], [0.13, -0.055], [-0.09, -0.055], [-0.09, 0.055]])
    for _ in range(count):
        az = rng.uniform(-math.pi, math.pi)
        cx, cy = rng.uniform(-2.0, 2.0, 2)
        yaw, sep = rng.uniform(-math.pi, math.pi), rng.uniform(0.15, 0.35)
        single = rng.choice([0, 1, -1])
        sides = [sd for sd in (1, -1) if not single or sd == single]
        parts = [sole + np.array([0.0, sd * sep / 2]) for sd in sides]
        c, s = math.cos(yaw), math.sin(yaw)
        poly = np.concatenate(parts) @ np.array([[c, s], [-s, c]]) + [cx, cy]
        mass = rng.uniform(30.0, 160.0)
        rg = rng.uniform([0.22, 0.22, 0.08], [0.35, 0.35, 0.2])
        q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        inertia = q @ np.diag(mass * rg**2) @ q.T
        inertia = 0.5 * (inertia + inertia.T)
        speed, hd = rng.uniform(0.0, 2.0), rng.uniform(-math.pi, math.pi)
        vel = np.array([speed * math.cos(hd), speed * math.sin(hd), rng.uniform(-0.4, 0.4)])
        com_xy = np.array([cx, cy]) + rng.uniform(-0.15, 0.15, 2)
        cop = poly.mean(axis=0) if rng.random() < 0.5 else None
        p = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)])
        yield slope_state(com_xy, rng.uniform(0.5, 1.2), vel, math.radians(tilt_deg), az, p=p,
                          inertia=inertia, foot=poly, H=inertia @ rng.uniform(-1.5, 1.5, 3),
                          cop=cop, mass=mass)  # fmt: skip


@pytest.mark.parametrize("name", CORE)
@pytest.mark.parametrize("tilt", [5.0, 10.0])
def test_contract_finite_point_on_the_plane(name, tilt):
    for state in random_slope_states(tilt, 300, seed=int(tilt)):
        bp = est(name, state)
        assert bp.point.shape == (3,) and np.all(np.isfinite(bp.point)), bp.diagnostics
        assert abs((bp.point - state.ground_point) @ state.ground_normal) < 1e-9
        assert isinstance(bp.step_required, bool)
        if not bp.valid:
            assert bp.diagnostics.get("reason")
        again = est(name, state)
        np.testing.assert_array_equal(again.point, bp.point)


@pytest.mark.parametrize("name", CORE)
@pytest.mark.parametrize("tilt", [5.0, 10.0])
def test_contract_at_rest_over_the_support_no_step(name, tilt):
    rng = np.random.default_rng(7)
    for _ in range(100):
        az = rng.uniform(-math.pi, math.pi)
        w = rng.uniform(0.05, 1.0, len(RECT))
        g = (w / w.sum()) @ RECT  # strictly inside the support
        state = slope_state(g, rng.uniform(0.5, 1.2), np.zeros(3), math.radians(tilt), az,
                            foot=RECT, cop=g)  # fmt: skip
        bp = est(name, state)
        assert bp.valid and bp.step_required is False, bp.diagnostics
        assert state.hull.contains(bp.point[:2], tol=1e-9)
        assert abs((bp.point - state.ground_point) @ state.ground_normal) < 1e-9


def test_chart_is_an_isometry_of_the_plane():
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = normal(math.radians(rng.uniform(0, 30)), rng.uniform(-math.pi, math.pi))
        s = CentroidalState(mass=1.0, com=[0, 0, 2], com_vel=np.zeros(3),
                            angular_momentum=np.zeros(3), inertia=np.eye(3),
                            support_polygon=RECT, ground_point=rng.uniform(-1, 1, 3),
                            ground_normal=n)  # fmt: skip
        pl = Slope.from_state(s)
        a, b = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        qa, qb = np.array(pl.chart(*a)), np.array(pl.chart(*b))
        assert np.linalg.norm(qa - qb) == pytest.approx(
            np.linalg.norm(pl.lift(*a) - pl.lift(*b)), rel=1e-13)  # fmt: skip
        np.testing.assert_allclose(pl.unchart(*qa), a, atol=1e-13)
        assert pl.z(*a) == pytest.approx(s.ground_z(a), abs=1e-13)


@pytest.mark.parametrize("tilt,azimuth", [(10.0, 35.0), (15.0, -120.0), (8.0, 200.0)])
def test_sfpe_anchor_is_the_in_plane_closest_boundary_point(tilt, azimuth):
    """xi_g outside the support, ahead of the toe edge: A0 is the boundary point closest to xi_g *in
    the plane* (brute force over 40 000 boundary samples lifted to 3D; tolerance: the sample
    spacing, 0.03 mm), which differs from the horizontally closest one on an oblique slope."""
    t, az = math.radians(tilt), math.radians(azimuth)
    state = slope_state((0.05, 0.0), 0.9, (1.5, 0.0, 0.0), t, az, foot=RECT)
    d = est("sfpe", state).diagnostics
    assert not d["xi_inside_sp"]
    n, p = state.ground_normal, state.ground_point
    xi = d["dcm_ground"]
    samples = []
    for a, b in zip(RECT, np.roll(RECT, -1, axis=0), strict=True):
        s = np.linspace(0.0, 1.0, 10_000, endpoint=False)[:, None]
        samples.append(a + s * (b - a))
    xy = np.vstack(samples)
    pts = np.c_[xy, [zplane(n, p, *q) for q in xy]]
    best = pts[np.argmin(np.linalg.norm(pts - xi, axis=1))]
    np.testing.assert_allclose(d["anchor"], best, atol=3e-5)
    flat_best = xy[np.argmin(np.linalg.norm(xy - xi[:2], axis=1))]
    assert np.linalg.norm(flat_best - best[:2]) > 1e-3  # the metric matters here


@pytest.mark.parametrize("beta", [-1e-5, -1e-4, -1e-3])
def test_downhill_step_at_the_threshold_follows_the_cube_root_law(beta):
    """At E0 = m g l+ on a downhill chord, eq. (14) to fourth order in alpha gives
    ``2 alpha |beta| = 2 p alpha^4``: alpha = (|beta| / p)^(1/3) (gamma = 0). Relative
    tolerance 2 %: the next terms are O(alpha^2) (alpha <= 0.1 here)."""
    from estimators._pendulum import step_branch_slope

    p = 0.99
    branch, alpha, _ = step_branch_slope(1.0 + 1e-14, 0.0, p, 0.0, 0.05, False, beta)
    assert branch == "step"
    assert alpha == pytest.approx((abs(beta) / p) ** (1.0 / 3.0), rel=0.02)
