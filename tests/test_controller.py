"""Controller building blocks checked against independent computations (no long simulation).

- configuration validation (messages name the field and the valid options);
- every QP backend against closed-form solutions (equality-only KKT, separable box QP) and
  against each other on a problem with active two-sided rows;
- quintic boundary conditions, target clipping, orientation error (vs scipy's Rotation);
- corner Jacobians (batched from one 6D foot Jacobian) vs ``mj_jac`` at each corner;
- the momentum-rate identity the QP relies on: with the floating-base rows satisfied,
  ``A qdd + Adot qd = [sum f + m g; sum (p - C) x f]`` (A by MuJoCo, Adot qd by finite
  difference).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import models
from bench.trial import Measurement
from controllers import SOLVERS, BalanceController, ControllerConfig
from controllers.qp import INF, QPData, QPSolver
from controllers.stepping import clip_target, closest_reachable, quintic
from controllers.tasks import orientation_error
from estimators.errors import ConfigError


@pytest.fixture(scope="module")
def atlas():
    return models.load("atlas")


# -- configuration ---------------------------------------------------------------------------
def test_config_defaults_and_errors() -> None:
    cfg = ControllerConfig()
    assert cfg.estimator == "sfpe" and cfg.policy == "estimator" and cfg.gain == 5.0
    assert ControllerConfig(estimator="ICP").estimator == "icp"
    with pytest.raises(ConfigError, match=r"estimator: unknown name 'foo'; valid: icp, dcm"):
        ControllerConfig(estimator="foo")
    with pytest.raises(ConfigError, match=r"solver: unknown 'cvxopt'; valid: daqp, osqp"):
        ControllerConfig(solver="cvxopt")
    with pytest.raises(ConfigError, match=r"policy: unknown 'zmp'; valid: com, estimator"):
        ControllerConfig(policy="zmp")
    with pytest.raises(ConfigError, match=r"mu: must be > 0, got 0"):
        ControllerConfig(mu=0)
    with pytest.raises(ConfigError, match=r"friction_facets: expected an integer >= 4, got 3"):
        ControllerConfig(friction_facets=3)
    with pytest.raises(ConfigError, match=r"gain: must be > 0"):
        ControllerConfig(gain=-1.0)
    with pytest.raises(ConfigError, match=r"stepping: expected True or False"):
        ControllerConfig(stepping="yes")  # type: ignore[arg-type]


def test_stance_and_fault_names_are_checked(atlas) -> None:
    ctrl = BalanceController(atlas)
    d = atlas.make_data("stand")
    with pytest.raises(ConfigError, match=r"stance: unknown 'both'; valid: double, left"):
        ctrl.reset(d, stance="both")
    with pytest.raises(ConfigError, match=r"fault: unknown 'x'; valid: torque_limits"):
        ctrl.inject_fault("x")


# -- QP backends -----------------------------------------------------------------------------
def _tol(solver: str, exact: float) -> float:
    """First-order solvers stop at their tolerance (OSQP eps 1e-5, ProxQP eps 1e-6)."""
    if "osqp" in solver:
        return 5e-4
    if "proxqp" in solver:
        return 1e-4
    return exact


def _random_spd(rng: np.random.Generator, n: int) -> np.ndarray:
    B = rng.normal(size=(n, n))
    return B @ B.T + n * np.eye(n)


@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_equality_qp_matches_kkt(solver: str) -> None:
    rng = np.random.default_rng(0)
    n, me, mi = 12, 4, 3
    qp = QPData(n, me + mi)
    qp.H[:] = _random_spd(rng, n)
    qp.c[:] = rng.normal(size=n)
    qp.A[:me] = rng.normal(size=(me, n))
    b = rng.normal(size=me)
    qp.lo[:me] = qp.hi[:me] = b
    qp.eq[:me] = True
    qp.A[me:] = rng.normal(size=(mi, n))  # inactive two-sided rows
    qp.lo[me:], qp.hi[me:] = -INF, INF
    # KKT: [H A^T; A 0] [x; y] = [-c; b]
    K = np.block([[qp.H, qp.A[:me].T], [qp.A[:me], np.zeros((me, me))]])
    x_ref = np.linalg.solve(K, np.concatenate([-qp.c, b]))[:n]
    s = QPSolver(solver, qp)
    for _ in range(2):  # second call exercises update() + warm start
        res = s.solve(qp)
        assert res.ok, res.status
        np.testing.assert_allclose(res.x, x_ref, atol=_tol(solver, 1e-6))


@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_box_qp_matches_closed_form(solver: str) -> None:
    rng = np.random.default_rng(1)
    n = 10
    qp = QPData(n, 1)
    h = rng.uniform(1.0, 3.0, size=n)
    qp.H[:] = np.diag(h)
    qp.c[:] = rng.normal(size=n) * 3
    qp.lb[:] = -0.5
    qp.ub[:] = 0.4
    qp.lo[:], qp.hi[:] = -INF, INF
    x_ref = np.clip(-qp.c / h, -0.5, 0.4)  # separable: clip the unconstrained minimiser
    res = QPSolver(solver, qp).solve(qp)
    assert res.ok, res.status
    np.testing.assert_allclose(res.x, x_ref, atol=_tol(solver, 1e-7))


def test_solvers_agree_on_active_rows() -> None:
    rng = np.random.default_rng(2)
    n, m = 15, 10
    qp = QPData(n, m)
    qp.H[:] = _random_spd(rng, n)
    qp.c[:] = rng.normal(size=n) * 10
    qp.A[:] = rng.normal(size=(m, n))
    qp.lo[:] = -1.0
    qp.hi[:] = 1.0
    qp.lb[:], qp.ub[:] = -2.0, 2.0
    ref = QPSolver("daqp", qp).solve(qp).x
    _, viol = qp.residuals(ref)
    assert viol < 1e-8
    assert np.sum(np.abs(qp.A @ ref) > 1 - 1e-6) >= 1  # some rows active: a real test
    for solver in SOLVERS:
        res = QPSolver(solver, qp).solve(qp)
        assert res.ok, (solver, res.status)
        np.testing.assert_allclose(res.x, ref, atol=_tol(solver, 1e-6), err_msg=solver)


def test_infeasible_qp_is_a_failed_result_not_an_exception() -> None:
    crossed = QPData(3, 1)  # lb > ub: caught before the backend
    crossed.H[:] = np.eye(3)
    crossed.lb[:], crossed.ub[:] = 0.0, 1.0
    crossed.lb[0], crossed.ub[0] = 1.0, 0.0
    rows = QPData(3, 2)  # x0 >= 1 and x0 <= 0: the backend itself must report failure
    rows.H[:] = np.eye(3)
    rows.A[:, 0] = 1.0
    rows.lo[:] = [1.0, -INF]
    rows.hi[:] = [INF, 0.0]
    for solver in SOLVERS:
        for qp in (crossed, rows):
            res = QPSolver(solver, qp).solve(qp)
            assert not res.ok and res.x is None, solver
            assert res.solve_time < 0.5, (solver, res.solve_time)  # fails fast


def test_to_problem_round_trip() -> None:
    import qpsolvers

    rng = np.random.default_rng(3)
    qp = QPData(6, 4)
    qp.H[:] = _random_spd(rng, 6)
    qp.c[:] = rng.normal(size=6)
    qp.A[:] = rng.normal(size=(4, 6))
    qp.lo[:] = [-1, -INF, 0.2, -0.5]
    qp.hi[:] = [1, 0.3, 0.2, INF]
    qp.eq[2] = True
    prob = qp.to_problem()
    assert prob.G.shape == (4, 6) and prob.A.shape == (1, 6)  # 2 + 1 + 1 one-sided rows
    x = qpsolvers.solve_problem(prob, solver="daqp").x
    np.testing.assert_allclose(x, QPSolver("daqp", qp).solve(qp).x, atol=1e-8)


# -- trajectories, clipping, rotations --------------------------------------------------------
def test_quintic_boundary_conditions() -> None:
    p0, v0, a0 = np.array([0.1, -0.2]), np.array([0.5, 0.3]), np.array([-2.0, 1.0])
    p1, T = np.array([0.6, 0.1]), 0.3
    c = quintic(p0, v0, a0, p1, T)

    def ev(t: float, k: int) -> np.ndarray:
        pw = np.array([math.factorial(i) / math.factorial(i - k) * t ** (i - k) if i >= k else 0
                       for i in range(6)])
        return pw @ c

    np.testing.assert_allclose(ev(0, 0), p0, atol=1e-14)
    np.testing.assert_allclose(ev(0, 1), v0, atol=1e-14)
    np.testing.assert_allclose(ev(0, 2), a0, atol=1e-14)
    np.testing.assert_allclose(ev(T, 0), p1, atol=1e-12)
    np.testing.assert_allclose(ev(T, 1), 0.0, atol=1e-11)
    np.testing.assert_allclose(ev(T, 2), 0.0, atol=1e-9)


def test_clip_target_reach_and_spacing() -> None:
    stance = np.array([0.2, 0.1])
    yaw = 0.3
    rng = np.random.default_rng(4)
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    for _ in range(200):
        desired = stance + rng.uniform(-1.5, 1.5, size=2)
        for side in (+1, -1):
            t = clip_target(desired, stance, yaw, side, 0.6, 0.2)
            local = R.T @ (t - stance)
            assert np.hypot(*local) <= 0.6 + 1e-9
            assert side * local[1] >= 0.2 - 1e-9
            ok_local = R.T @ (desired - stance)
            if np.hypot(*ok_local) <= 0.6 and side * ok_local[1] >= 0.2:
                np.testing.assert_allclose(t, desired, atol=1e-12)  # admissible: unchanged


def test_closest_reachable_is_the_projection_onto_the_landing_set() -> None:
    stance = np.array([0.2, 0.1])
    yaw = 0.3
    rng = np.random.default_rng(4)
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    # the landing set sampled on a polar grid (1 mm radially, 0.1 deg): no admissible grid
    # point is nearer to the desired point than the projection by more than the grid's ~1 mm
    rr, aa = np.meshgrid(np.arange(0.0, 0.6001, 1e-3), np.radians(np.arange(0.0, 360.0, 0.1)))
    disc = np.stack([(rr * np.cos(aa)).ravel(), (rr * np.sin(aa)).ravel()])
    for _ in range(100):
        desired = stance + rng.uniform(-1.5, 1.5, size=2)
        for side in (+1, -1):
            t = closest_reachable(desired, stance, yaw, side, 0.6, 0.2)
            local = R.T @ (t - stance)
            assert np.hypot(*local) <= 0.6 + 1e-9
            assert side * local[1] >= 0.2 - 1e-9
            grid = stance[:, None] + R @ disc[:, side * disc[1] >= 0.2]
            err = np.hypot(*(t - desired))
            assert np.all(np.hypot(*(grid - desired[:, None])) >= err - 1.1e-3)
            # the step target (lateral first) is never nearer than the projection
            c = clip_target(desired, stance, yaw, side, 0.6, 0.2)
            assert np.hypot(*(c - desired)) >= err - 1e-12


def test_orientation_error_is_the_axis_angle() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        R = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        rv = rng.normal(size=3)
        rv *= rng.uniform(0, 3.0) / np.linalg.norm(rv)
        R_des = Rotation.from_rotvec(rv).as_matrix() @ R  # R_des = exp(rv) R
        np.testing.assert_allclose(orientation_error(R, R_des), rv, atol=1e-9)


# -- MuJoCo quantities -----------------------------------------------------------------------
def test_corner_jacobians_match_mj_jac(atlas) -> None:
    m = atlas.model
    d = atlas.make_data("stand")
    rng = np.random.default_rng(6)
    d.qpos[7:] += rng.normal(scale=0.1, size=m.nq - 7)
    d.qvel[:] = rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)
    ctrl = BalanceController(atlas)
    ctrl.quant.update(d)
    q = ctrl.quant
    jp = np.zeros((3, m.nv))
    for i, body in enumerate(ctrl.lay.foot_body):
        for k in range(4):
            mujoco.mj_jac(m, d, jp, None, q.corner_pos[i, k], int(body))
            np.testing.assert_allclose(q.Jc[i, k], jp, atol=1e-12)
            # corner position from the model's own frame
            ref = d.xpos[body] + d.xmat[body].reshape(3, 3) @ ctrl.lay.corners[i, k]
            np.testing.assert_allclose(q.corner_pos[i, k], ref, atol=1e-12)


def test_momentum_rate_identity(atlas) -> None:
    """The QP tracks momentum on the forces; check it equals A qdd + Adot qd."""
    from models.state import StateExtractor

    m = atlas.model
    d = atlas.make_data("stand")
    rng = np.random.default_rng(7)
    d.qvel[:] = 0.3 * rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)
    ctrl = BalanceController(atlas, ControllerConfig(stepping=False))
    ctrl.reset(d)
    sense = Measurement(ctrl.robot)
    d.qvel[:] = 0.3 * rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)
    info = ctrl.tick(d, *sense(d))
    assert info.qp_status == "ok"
    qdd, f = info.qdd, info.forces
    ex = StateExtractor(atlas)
    A = ex.centroidal_momentum_matrix(d).copy()
    # Adot qd by a central difference of A along the motion
    eps = 1e-6
    qp_, qm_ = d.qpos.copy(), d.qpos.copy()
    mujoco.mj_integratePos(m, qp_, d.qvel, eps)
    mujoco.mj_integratePos(m, qm_, d.qvel, -eps)
    d2 = mujoco.MjData(m)
    d2.qpos[:] = qp_
    mujoco.mj_forward(m, d2)
    Ap = ex.centroidal_momentum_matrix(d2).copy()
    d2.qpos[:] = qm_
    mujoco.mj_forward(m, d2)
    Am = ex.centroidal_momentum_matrix(d2).copy()
    Adot_qd = (Ap - Am) @ d.qvel / (2 * eps)
    hdot = A @ qdd + Adot_qd
    mass = float(m.body_subtreemass[1])
    com = d.subtree_com[1]
    lin = f.sum(axis=0) + mass * np.array(m.opt.gravity)
    ang = np.cross(info.corner_pos - com, f).sum(axis=0)
    np.testing.assert_allclose(hdot[:3], lin, atol=1e-3 * mass)
    np.testing.assert_allclose(hdot[3:], ang, atol=0.05 + 1e-3 * np.abs(ang).max())


# -- policies and the swing reference ----------------------------------------------------------
def _state(com, vel, L=(0.0, 0.0, 0.0)):
    from estimators import CentroidalState

    return CentroidalState(
        mass=100.0, com=np.array(com, float), com_vel=np.array(vel, float),
        angular_momentum=np.array(L, float), inertia=np.diag([10.0, 10.0, 3.0]),
        support_polygon=np.array([[-0.1, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.1, 0.2]]),
    )  # fmt: skip


@pytest.mark.parametrize("policy", ["com", "estimator"])
def test_momentum_policy_closed_form(policy: str) -> None:
    from controllers.policies import MomentumPolicy

    cfg = ControllerConfig(policy=policy, gain=5.0, momentum_kp=16.0, v_des_max=10.0,
                           ldot_max_ratio=10.0, height_kp=60.0, height_kd=16.0,
                           angular_damping=10.0)
    st = _state([0.03, -0.01, 1.0], [0.1, 0.05, -0.02], L=(1.0, -2.0, 0.5))
    # the policy's point: G for com, the estimator's S for estimator (here an arbitrary S)
    point = st.ground_projection if policy == "com" else np.array([0.08, 0.02, 0.0])
    target = np.array([0.05, 0.0])
    ldot, kdot = MomentumPolicy(cfg, 1e-3).compute(st, point, target, z_ref=0.98)
    v_des = 5.0 * (target - point[:2])  # Fig. 6: K (P_des - P)
    np.testing.assert_allclose(ldot[:2], 16.0 * 100.0 * (v_des - st.com_vel[:2]), rtol=1e-12)
    assert ldot[2] == pytest.approx(100.0 * (60.0 * (0.98 - 1.0) - 16.0 * (-0.02)), rel=1e-12)
    np.testing.assert_allclose(kdot, -10.0 * np.array([1.0, -2.0, 0.5]), rtol=1e-12)


def test_momentum_policy_saturations() -> None:
    from controllers.policies import MomentumPolicy

    cfg = ControllerConfig(v_des_max=0.4, ldot_max_ratio=0.4)
    st = _state([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    foot = 0.25  # [m]: v_des_max is in omega foot lengths
    pol = MomentumPolicy(cfg, 1e-3, foot_length=foot)
    pol.compute(st, np.array([1.0, 0.0, 0.0]), np.zeros(2), 1.0)
    assert np.hypot(*pol.v_des) == pytest.approx(0.4 * np.sqrt(9.81) * foot, rel=1e-12)
    ldot, _ = pol.compute(st, np.array([1.0, 1.0, 0.0]), np.zeros(2), 1.0)
    assert np.hypot(*ldot[:2]) == pytest.approx(0.4 * 100.0 * 9.81, rel=1e-12)
    assert ldot[0] < 0 and ldot[1] < 0  # direction kept


def test_recentring_keeps_the_implied_icp_inside_the_support() -> None:
    from controllers.policies import MomentumPolicy
    from estimators.geometry import ConvexPolygon

    cfg = ControllerConfig(v_des_max=100.0, recentre_ratio=0.5, gain=50.0)
    st = _state([0.1, 0.0, 1.0], [0.0, 0.0, 0.0])
    support = ConvexPolygon.from_points(st.support_polygon)
    pol = MomentumPolicy(cfg, 1e-3, foot_length=0.25)
    pol.compute(st, np.array([-0.5, 0.0, 0.0]), np.zeros(2), 1.0, support)  # recentre to +x
    omega = np.sqrt(9.81 / 1.0)
    icp = st.com[:2] + pol.v_des / omega  # the ICP the desired velocity implies
    # exactly half way from G (x = 0.1) to the edge (x = 0.2) along the motion
    np.testing.assert_allclose(icp, [0.15, 0.0], atol=1e-12)


def test_hip_strategy_is_the_moment_a_saturated_cop_cannot_give() -> None:
    """Centroidal dynamics: with the COP at the edge, Ldot = (p - c) x (ldot + m g)."""
    from controllers.policies import MomentumPolicy
    from estimators.geometry import ConvexPolygon

    cfg = ControllerConfig(cop_margin=1.0, hip_ratio=2.0, ldot_max_ratio=1.0, angular_damping=0.0)
    st = _state([0.0, 0.0, 1.0], [0.6, 0.0, 0.0])
    support = ConvexPolygon.from_points(st.support_polygon)
    pol = MomentumPolicy(cfg, 1e-3, foot_length=0.3)
    ldot, kdot = pol.compute(st, st.com, np.zeros(2), 1.0, support)  # decelerate hard
    m, g, h = 100.0, 9.81, 1.0
    assert ldot[0] < 0.0 and abs(ldot[1]) < 1e-9
    # the COP the rate would need is beyond the toe (x = 0.2): held at the edge instead
    p = np.array([0.2, 0.0, 0.0])
    f = np.array([ldot[0], ldot[1], m * g])
    moment = np.cross(p - st.com, f)
    np.testing.assert_allclose(kdot[:2], moment[:2], atol=1e-9)
    # and the extra rate is capped at hip_ratio m g (foot / 2) / h beyond the COP's
    assert -ldot[0] == pytest.approx(m * g * 0.2 / h + 2.0 * m * g * 0.15 / h, rel=1e-12)
    off = ControllerConfig(cop_margin=1.0, hip_strategy=False, ldot_max_ratio=1.0)
    ldot0, kdot0 = MomentumPolicy(off, 1e-3, 0.3).compute(st, st.com, np.zeros(2), 1.0, support)
    assert -ldot0[0] == pytest.approx(m * g * 0.2 / h, rel=1e-12) and abs(kdot0[1]) < 1e-9


def test_swing_reference_profile() -> None:
    from controllers.stepping import SwingTrajectory

    cfg = ControllerConfig(swing_time=0.4, swing_clearance=0.05)
    sw = SwingTrajectory(cfg)
    sw.T_nominal = 0.4
    sw.start(1.0, np.array([0.0, 0.1, 0.0]), np.zeros(3), 0.0, np.array([0.3, 0.15]))
    p0, v0, _ = sw.reference(1.0)
    pm, _, _ = sw.reference(1.2)
    p1, v1, _ = sw.reference(1.4)
    np.testing.assert_allclose(p0, [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    assert pm[2] == pytest.approx(0.05, abs=1e-12)  # apex clearance at mid-swing
    np.testing.assert_allclose(p1, [0.3, 0.15, 0.0], atol=1e-9)
    np.testing.assert_allclose(v1, 0.0, atol=1e-9)
    # vertical velocity is the derivative of the position (central difference)
    e = 1e-6
    for t in (1.05, 1.2, 1.33):
        dz = (sw.reference(t + e)[0][2] - sw.reference(t - e)[0][2]) / (2 * e)
        assert sw.reference(t)[1][2] == pytest.approx(dz, abs=1e-6)
    # a moved target bends the rest of the curve, continuously, and is reached
    p_before, v_before, _ = sw.reference(1.1)
    sw.retarget(1.1, np.array([0.4, 0.0]))
    p_after, v_after, _ = sw.reference(1.1)
    np.testing.assert_allclose(p_after, p_before, atol=1e-12)
    np.testing.assert_allclose(v_after, v_before, atol=1e-12)
    np.testing.assert_allclose(sw.reference(1.4)[0][:2], [0.4, 0.0], atol=1e-9)


def test_swing_lift_is_the_same_in_g_on_robots_of_any_size() -> None:
    """Froude scaling: with the swing time in sqrt(h/g) and the clearance in h (the defaults),
    the lift's peak vertical foot acceleration is the same multiple of g at any COM height;
    an explicit clearance in metres is kept as given."""
    from controllers.stepping import SwingTrajectory

    g = 9.81
    cfg = ControllerConfig()
    peaks = []
    for h in (1.15, 0.69, 0.43):
        sw = SwingTrajectory(cfg)
        sw.set_scale(h, math.sqrt(g / h))
        sw.T_nominal = cfg.swing_time_ratio * math.sqrt(h / g)
        sw.start(0.0, np.zeros(3), np.zeros(3), 0.0, np.array([0.3 * h, 0.0]))
        ts = np.linspace(0.0, sw.T_nominal, 2001)
        z = [sw.reference(t)[0][2] for t in ts]
        assert max(z) == pytest.approx(cfg.swing_clearance_ratio * h, rel=1e-9)  # apex
        peaks.append(max(abs(sw.reference(t)[2][2]) for t in ts) / g)
    assert peaks[1] == pytest.approx(peaks[0], rel=1e-9)
    assert peaks[2] == pytest.approx(peaks[0], rel=1e-9)
    fixed = SwingTrajectory(ControllerConfig(swing_clearance=0.05))
    fixed.set_scale(0.69, math.sqrt(g / 0.69))
    assert fixed.clearance == 0.05
