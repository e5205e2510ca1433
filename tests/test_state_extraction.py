"""models.state: every extracted quantity against an independent computation.

Independent references used here (never the extractor's own path):
- I_C and C: a per-body parallel-axis sum written from body_mass, body_inertia, body_iquat,
  body_ipos and the body poses xpos/xquat;
- H_C and v: per-body velocities from mj_objectVelocity summed by hand; the rigid-spin closed
  form H_C = I_C w; central finite differences of C with mj_integratePos; momentum conservation
  in ballistic flight (RK4);
- support polygon: the foot geoms' own shapes (box bottom faces, sphere bottoms);
- COP: per-contact forces from mj_contactForce on an independent copy of the state, and, in
  static standing of a joint-locked variant (MjSpec), the COM ground projection.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import cache
from typing import Any

import mujoco
import numpy as np
import pytest
from conftest import make_mini_robot, mini_xml

import models
from estimators import CentroidalState
from estimators.errors import ModelError
from models.state import StateExtractor

REAL = ["atlas", "compact"]  # the registered models (models.available() is checked below)
ROBOTS = ["mini", *REAL]
G = 9.81


@cache
def _robot(name: str) -> Any:
    return make_mini_robot() if name == "mini" else models.load(name)


@pytest.fixture(params=ROBOTS)
def robot(request: pytest.FixtureRequest) -> Any:
    return _robot(request.param)


def _data(robot: Any, keyframe: str = "stand") -> mujoco.MjData:
    return robot.make_data(keyframe)


def _random_pose(m: mujoco.MjModel, d: mujoco.MjData, rng: np.random.Generator) -> None:
    """Random base pose (in the air) and joint angles within their ranges; random velocities."""
    mujoco.mj_resetData(m, d)
    d.qpos[:3] = rng.uniform(-1, 1, 3) + np.array([0.0, 0.0, 3.0])
    q = rng.normal(size=4)
    d.qpos[3:7] = q / np.linalg.norm(q)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-1.0, 1.0)
            d.qpos[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
    d.qvel[:] = rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)


def _robot_bodies(m: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero(m.body_rootid == 1)


def _independent_com_inertia(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """C and I_C by the parallel-axis theorem from the body poses (not xipos/ximat/cinert)."""
    bodies = _robot_bodies(m)
    pos, rot, mass = [], [], []
    for b in bodies:
        xmat = d.xmat[b].reshape(3, 3)
        pos.append(d.xpos[b] + xmat @ m.body_ipos[b])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, d.xquat[b], m.body_iquat[b])
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, q)
        rot.append(r.reshape(3, 3))
        mass.append(m.body_mass[b])
    c = sum(mi * p for mi, p in zip(mass, pos, strict=True)) / sum(mass)
    inertia = np.zeros((3, 3))
    for b, p, r, mi in zip(bodies, pos, rot, mass, strict=True):
        off = p - c
        inertia += r @ np.diag(m.body_inertia[b]) @ r.T
        inertia += mi * (off @ off * np.eye(3) - np.outer(off, off))
    return c, inertia


def _independent_momentum(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(v, H_C) from per-body velocities at each body COM (mj_objectVelocity, world frame)."""
    c, _ = _independent_com_inertia(m, d)
    res = np.zeros(6)
    p_lin = np.zeros(3)
    h = np.zeros(3)
    total = 0.0
    for b in _robot_bodies(m):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
        w, v = res[:3].copy(), res[3:].copy()
        r = d.ximat[b].reshape(3, 3)
        mb = m.body_mass[b]
        p_lin += mb * v
        total += mb
        h += r @ np.diag(m.body_inertia[b]) @ r.T @ w + mb * np.cross(d.xipos[b] - c, v)
    vc = p_lin / total
    # the sum above is about C with absolute velocities; the m (x - c) x vc terms sum to zero
    return vc, h


# -- inertia, COM ------------------------------------------------------------------------------
def test_inertia_and_com_equal_parallel_axis_sum(robot: Any) -> None:
    m = robot.model
    d = mujoco.MjData(m)
    ex = StateExtractor(robot)
    rng = np.random.default_rng(1)
    for _ in range(3):
        _random_pose(m, d, rng)
        ex.update(d)
        c, inertia = _independent_com_inertia(m, d)
        np.testing.assert_allclose(ex.com, c, rtol=0, atol=1e-12)
        scale = np.abs(inertia).max()
        np.testing.assert_allclose(ex.inertia, inertia, rtol=0, atol=1e-12 * scale)
        assert np.array_equal(ex.inertia, ex.inertia.T)
    total = sum(m.body_mass[b] for b in _robot_bodies(m))
    assert ex.mass == pytest.approx(total, rel=1e-12)


# -- angular momentum, COM velocity ---------------------------------------------------------
def test_rigid_spin_angular_momentum_is_inertia_times_omega(robot: Any) -> None:
    """Joints locked (zero joint velocities), free joint spinning: H_C = I_C w, v = v_o + w x r."""
    m = robot.model
    d = mujoco.MjData(m)
    ex = StateExtractor(robot)
    rng = np.random.default_rng(2)
    for _ in range(3):
        _random_pose(m, d, rng)
        d.qvel[:] = 0.0
        d.qvel[0:3] = rng.normal(size=3)
        d.qvel[3:6] = rng.normal(size=3) * 3.0  # body-frame angular velocity of the free joint
        mujoco.mj_forward(m, d)
        ex.update(d)
        w = d.xmat[1].reshape(3, 3) @ d.qvel[3:6]  # world frame
        h_ref = ex.inertia @ w
        np.testing.assert_allclose(
            ex.angular_momentum, h_ref, rtol=0, atol=1e-9 * (1 + np.abs(h_ref).max())
        )
        v_ref = d.qvel[0:3] + np.cross(w, ex.com - d.xpos[1])
        np.testing.assert_allclose(ex.com_vel, v_ref, rtol=0, atol=1e-12)
        # and against the independent parallel-axis inertia
        _, inertia = _independent_com_inertia(m, d)
        np.testing.assert_allclose(
            ex.angular_momentum, inertia @ w, rtol=0, atol=1e-9 * (1 + np.abs(h_ref).max())
        )


def test_momentum_in_general_motion_equals_per_body_sum(robot: Any) -> None:
    m = robot.model
    d = mujoco.MjData(m)
    ex = StateExtractor(robot)
    rng = np.random.default_rng(3)
    for _ in range(3):
        _random_pose(m, d, rng)
        ex.update(d)
        v, h = _independent_momentum(m, d)
        np.testing.assert_allclose(ex.com_vel, v, rtol=0, atol=1e-10)
        np.testing.assert_allclose(
            ex.angular_momentum, h, rtol=0, atol=1e-9 * (1 + np.abs(h).max())
        )


def test_com_velocity_equals_central_difference_of_com(robot: Any) -> None:
    m = robot.model
    d = mujoco.MjData(m)
    ex = StateExtractor(robot)
    rng = np.random.default_rng(4)
    _random_pose(m, d, rng)
    ex.update(d)
    step = 1e-6  # [s]
    coms = []
    for sign in (-1.0, 1.0):
        q = d.qpos.copy()
        mujoco.mj_integratePos(m, q, d.qvel, sign * step)
        d2 = mujoco.MjData(m)
        d2.qpos[:] = q
        mujoco.mj_kinematics(m, d2)
        coms.append(_independent_com_inertia(m, d2)[0])
    fd = (coms[1] - coms[0]) / (2 * step)
    np.testing.assert_allclose(ex.com_vel, fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))


def test_ballistic_flight_conserves_momentum(robot: Any) -> None:
    """In the air only gravity acts on the robot: m v grows by m g t, H_C is conserved."""
    m = robot.model
    saved = m.opt.integrator
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    try:
        d = mujoco.MjData(m)
        ex = StateExtractor(robot)
        _random_pose(m, d, np.random.default_rng(5))
        d.qpos[2] = 20.0  # far from the floor for 0.1 s
        d.qvel[6:] *= 0.3
        mujoco.mj_forward(m, d)
        ex.update(d)
        v0, h0 = ex.com_vel.copy(), ex.angular_momentum.copy()
        n = 100
        for _ in range(n):
            mujoco.mj_step(m, d)
        assert d.ncon == 0 or not np.any(d.contact.geom == ex.floor_geom)
        mujoco.mj_forward(m, d)
        ex.update(d)
        t = n * m.opt.timestep
        np.testing.assert_allclose(ex.com_vel, v0 + np.array([0, 0, -G]) * t, rtol=0, atol=1e-6)
        np.testing.assert_allclose(
            ex.angular_momentum, h0, rtol=0, atol=1e-6 * (1 + np.abs(h0).max())
        )
    finally:
        m.opt.integrator = saved


# -- centroidal momentum matrix --------------------------------------------------------------
def test_centroidal_momentum_matrix_maps_qvel_to_momentum(robot: Any) -> None:
    m = robot.model
    d = mujoco.MjData(m)
    ex = StateExtractor(robot)
    rng = np.random.default_rng(6)
    for _ in range(3):
        _random_pose(m, d, rng)
        A = ex.centroidal_momentum_matrix(d)
        assert A.shape == (6, m.nv)
        ex.update(d)
        v, h = _independent_momentum(m, d)
        ref = np.concatenate([ex.mass * v, h])
        np.testing.assert_allclose(A @ d.qvel, ref, rtol=0, atol=1e-9 * (1 + np.abs(ref).max()))
        np.testing.assert_allclose(A[:3] @ d.qvel, ex.mass * ex.com_vel, rtol=0, atol=1e-9)
        np.testing.assert_allclose(A[3:] @ d.qvel, ex.angular_momentum, rtol=0, atol=1e-9)
        assert ex.centroidal_momentum_matrix(d) is A  # preallocated, reused


# -- support polygon ---------------------------------------------------------------------------
def _geom_bottom_points(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> np.ndarray:
    """Lowest points of a foot geom in the world, from the geom's own shape."""
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
        return (d.geom_xpos[g] - [0, 0, m.geom_size[g][0]])[None, :]
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        s = m.geom_size[g]
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        pts = d.geom_xpos[g] + (signs * s) @ d.geom_xmat[g].reshape(3, 3).T
        return pts[np.argsort(pts[:, 2])[:4]]
    raise AssertionError(f"foot geom type {m.geom_type[g]} not handled by this test")


def _sole_rectangle(robot: Any, d: mujoco.MjData, foot: str) -> np.ndarray:
    m = robot.model
    pts = [_geom_bottom_points(m, d, m.geom(g).id) for g in robot.info.feet[foot].geoms]
    return np.concatenate(pts)[:, :2]


def _assert_same_polygon(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    from estimators.geometry import convex_hull

    ha, hb = convex_hull(a), convex_hull(b)
    assert ha.shape == hb.shape, f"hull vertex counts differ: {ha.tolist()} vs {hb.tolist()}"
    # both CCW from the lowest-x vertex; compare as sets to be safe against ties
    dist = np.linalg.norm(ha[:, None, :] - hb[None, :, :], axis=2)
    assert dist.min(axis=1).max() < tol, f"{ha.tolist()} vs {hb.tolist()}"
    assert dist.min(axis=0).max() < tol, f"{ha.tolist()} vs {hb.tolist()}"


def test_support_polygon_single_and_double_support(robot: Any) -> None:
    ex = StateExtractor(robot)
    d = _data(robot, "stand")
    state = ex.extract(d)
    assert ex.contacts.touching.tolist() == [True, True]
    both = np.concatenate([_sole_rectangle(robot, d, f) for f in ("left", "right")])
    _assert_same_polygon(state.hull.vertices, both, 1e-3)
    snap = ex.contacts.snapshot()

    d = _data(robot, "stand_left")
    state = ex.extract(d)
    assert ex.contacts.touching.tolist() == [True, False]
    assert ex.contacts.in_contact("left") and not ex.contacts.in_contact("right")
    _assert_same_polygon(state.hull.vertices, _sole_rectangle(robot, d, "left"), 1e-3)
    # every touching contact point lies in the polygon
    for p in ex.contacts.points:
        assert state.hull.contains(p[:2], tol=1e-3)
    assert np.all(ex.contacts.point_foot == 0)
    assert len(ex.contacts.foot_points("left")) == len(ex.contacts.points)
    assert snap.touching.tolist() == [True, True]  # the snapshot kept double support
    assert len(snap.points) > len(ex.contacts.points)


def test_airborne_uses_both_soles_and_no_cop(robot: Any) -> None:
    m = robot.model
    ex = StateExtractor(robot)
    d = _data(robot, "stand")
    d.qpos[2] += 0.5
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    state = ex.extract(d)
    assert ex.contacts.airborne and not ex.contacts.touching.any()
    assert state.cop is None and ex.contacts.source == "none"
    both = np.concatenate([_sole_rectangle(robot, d, f) for f in ("left", "right")])
    _assert_same_polygon(state.hull.vertices, both, 1e-3)


# -- COP ------------------------------------------------------------------------------------
def _reference_cop(
    robot: Any, d: mujoco.MjData, ex: StateExtractor
) -> tuple[np.ndarray, np.ndarray]:
    """COP and per-foot normal forces from mj_contactForce on a consistent state (after forward)."""
    m = robot.model
    feet = robot.info.feet
    ids = {m.geom(g).id: i for i, f in enumerate(ex.feet) for g in feet[f].geoms}
    floor = m.geom("floor").id
    f6 = np.zeros(6)
    forces = np.zeros(len(ex.feet))
    moment = np.zeros(2)
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        other = g2 if g1 == floor else (g1 if g2 == floor else None)
        if other not in ids or c.efc_address < 0:
            continue
        mujoco.mj_contactForce(m, d, i, f6)
        world = c.frame.reshape(3, 3).T @ f6[:3]
        forces[ids[other]] += f6[0]
        assert world[2] == pytest.approx(f6[0], rel=1e-9, abs=1e-9)  # flat floor: normal is z
        moment += f6[0] * c.pos[:2]
    return moment / forces.sum(), forces


def _check_cop_loop(robot: Any) -> None:
    """COP after mj_step1 equals the COP of the previous step's consistent contact forces."""
    m = robot.model
    ex = StateExtractor(robot)
    d = _data(robot, "stand")
    for _ in range(30):  # let the contact settle a little
        mujoco.mj_step(m, d)
    for _ in range(5):
        ref = mujoco.MjData(m)
        mujoco.mj_copyData(ref, m, d)
        mujoco.mj_forward(m, ref)  # independent copy: contacts and forces of this state
        cop_ref, forces_ref = _reference_cop(robot, ref, ex)
        mujoco.mj_step(m, d)  # = forward (same forces as ref) + integrate
        ex.after_step(d)
        mujoco.mj_step1(m, d)
        state = ex.extract(d)
        assert ex.contacts.source == "after_step"
        np.testing.assert_allclose(state.cop, cop_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ex.contacts.normal_force, forces_ref, rtol=1e-9, atol=1e-9)
        assert ex.contacts.total_normal_force == pytest.approx(forces_ref.sum(), rel=1e-9)
        # without the hook: the constraint-wrench COP of the same forces, new base pose
        ex.reset()
        state2 = ex.extract(d)
        assert ex.contacts.source == "constraint_wrench"
        assert np.isnan(ex.contacts.normal_force).all()
        assert np.linalg.norm(state2.cop - cop_ref) < 2e-3
        mujoco.mj_step2(m, d)
        ex.after_step(d)


def test_cop_in_the_step1_controller_step2_loop(robot: Any) -> None:
    _check_cop_loop(robot)


@pytest.mark.parametrize("cone", ["mjCONE_PYRAMIDAL", "mjCONE_ELLIPTIC"])
def test_cop_loop_with_either_friction_cone(cone: str) -> None:
    robot = make_mini_robot()
    robot.model.opt.cone = getattr(mujoco.mjtCone, cone)
    _check_cop_loop(robot)


def _spec_of(robot: Any) -> mujoco.MjSpec:
    """A fresh MjSpec of the robot's MJCF (to build a test-only variant)."""
    if robot.info.name == "mini":
        spec = mujoco.MjSpec.from_string(mini_xml())
    else:
        spec = mujoco.MjSpec.from_file(str(robot.info.path))
    return spec


def _lock(spec: mujoco.MjSpec, m: mujoco.MjModel, qpos: np.ndarray) -> mujoco.MjModel:
    """Compile ``spec`` with every hinge held at ``qpos`` by a stiff joint equality constraint."""
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            data = [0.0] * 12
            data[0] = float(qpos[m.jnt_qposadr[j]])
            spec.add_equality(
                type=mujoco.mjtEq.mjEQ_JOINT, name1=m.joint(j).name, data=data, solref=[0.002, 1.0]
            )
    return spec.compile()


STATIC_CASES = [("mini", "stand")] + [(n, k) for n in REAL for k in ("stand", "stand_left")]


@pytest.mark.parametrize(("name", "keyframe"), STATIC_CASES)
def test_static_standing_cop_equals_com_projection(name: str, keyframe: str) -> None:
    robot = _robot(name)
    key = robot.model.key(keyframe)
    m = _lock(_spec_of(robot), robot.model, key.qpos)
    locked = make_mini_robot(m) if name == "mini" else _with_model(robot, m)
    ex = StateExtractor(locked)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(keyframe).id)
    mujoco.mj_forward(m, d)
    for _ in range(int(2.0 / m.opt.timestep)):  # 2 s: the sway mode decays
        mujoco.mj_step(m, d)
    ex.after_step(d)
    mujoco.mj_step1(m, d)
    state = ex.extract(d)
    assert ex.contacts.source == "after_step"
    assert np.linalg.norm(state.com_vel) < 5e-4, "did not settle"
    g_proj = state.ground_projection[:2]
    assert np.linalg.norm(state.cop - g_proj) < 1e-3  # measured 0.0-0.4 mm
    assert ex.contacts.total_normal_force == pytest.approx(ex.mass * G, rel=0.01)
    if keyframe == "stand_left":
        assert ex.contacts.touching.tolist() == [True, False]
        assert ex.contacts.normal_force[1] == 0.0
    ex.reset()
    state2 = ex.extract(d)
    assert np.linalg.norm(state2.cop - g_proj) < 1e-3


def _with_model(robot: Any, m: mujoco.MjModel) -> Any:
    from types import SimpleNamespace

    return SimpleNamespace(model=m, info=robot.info)


# -- the state itself ---------------------------------------------------------------------------
@pytest.mark.parametrize("keyframe", ["stand", "stand_left"])
def test_state_validates_on_keyframes(robot: Any, keyframe: str) -> None:
    ex = StateExtractor(robot)
    d = _data(robot, keyframe)
    d.time = 1.25
    state = ex.extract(d)
    assert isinstance(state, CentroidalState)
    assert state.time == 1.25 and state.gravity == pytest.approx(G)
    assert state.height > 0.5
    np.testing.assert_array_equal(state.ground_normal, [0, 0, 1])
    if robot.info.name != "mini":
        assert state.mass == pytest.approx(robot.info.mass, rel=1e-6)
        # the keyframes put the COM over the support
        assert state.hull.contains(state.ground_projection[:2])
    # the state owns its arrays: the next extraction does not change it
    com = state.com.copy()
    d.qpos[2] += 0.01
    mujoco.mj_forward(robot.model, d)
    ex.extract(d)
    np.testing.assert_array_equal(state.com, com)


def test_registered_models_are_all_covered() -> None:
    assert sorted(models.available()) == sorted(REAL)


def test_after_mj_step1_equals_after_mj_forward(robot: Any) -> None:
    """update() after mj_step1 reads what mj_step1 computed: same numbers as a full forward."""
    m = robot.model
    ex = StateExtractor(robot)
    d = _data(robot, "stand")
    d.qvel[:] = np.random.default_rng(7).normal(size=m.nv) * 0.1
    mujoco.mj_step(m, d)
    mujoco.mj_step1(m, d)
    ex.update(d)
    got = [ex.com.copy(), ex.com_vel.copy(), ex.angular_momentum.copy(), ex.inertia.copy()]
    poly = ex.support_points().copy()
    ref = mujoco.MjData(m)
    mujoco.mj_copyData(ref, m, d)
    mujoco.mj_forward(m, ref)
    ex.update(ref)
    want = [ex.com, ex.com_vel, ex.angular_momentum, ex.inertia]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(poly, ex.support_points(), rtol=0, atol=1e-12)


# -- errors ---------------------------------------------------------------------------------
def _bad(xml_edit: Callable[[str], str], feet_edit: Callable[[dict], dict] | None = None) -> None:
    robot = make_mini_robot(mujoco.MjModel.from_xml_string(xml_edit(mini_xml())))
    if feet_edit is not None:
        robot.info.feet.update(feet_edit(dict(robot.info.feet)))
    StateExtractor(robot)


def test_errors_name_the_problem() -> None:
    with pytest.raises(ModelError, match="free joint"):
        _bad(
            lambda s: re.sub(
                r"<keyframe>.*</keyframe>",
                "",
                s.replace('<freejoint name="root"/>', ""),
                flags=re.S,
            )
        )
    with pytest.raises(ModelError, match="floor"):
        _bad(lambda s: s.replace('<geom name="floor" type="plane" size="5 5 0.1"/>', ""))
    # a tilted floor is a slope (issue 14), a floor beyond 45 deg is not a floor
    with pytest.raises(ModelError, match="within 45 deg of level"):
        _bad(lambda s: s.replace('size="5 5 0.1"/>', 'size="5 5 0.1" euler="50 0 0"/>'))
    with pytest.raises(ModelError, match="no body named 'nope'"):
        _bad(
            lambda s: s,
            lambda f: {"left": type(f["left"])("nope", ("l_sole",), f["left"].sole_corners)},
        )
    with pytest.raises(ModelError, match="no geom named 'nope'"):
        _bad(
            lambda s: s,
            lambda f: {"left": type(f["left"])("l_foot", ("nope",), f["left"].sole_corners)},
        )
    with pytest.raises(ModelError, match=r"sole_corners: expected shape \(4, 3\)"):
        _bad(
            lambda s: s,
            lambda f: {"left": type(f["left"])("l_foot", ("l_sole",), np.zeros((3, 3)))},
        )
    with pytest.raises(KeyError, match="unknown name 'middle'"):
        ex = StateExtractor(make_mini_robot())
        ex.contacts.in_contact("middle")
