r"""A tilted floor: the floor plane of a loaded robot rotated, its keyframes posed onto it.

:func:`tilt_floor` turns the floor geom of a :class:`~models.loader.Robot`'s ``MjModel`` by the
slope (gravity stays -z, so everything that reads gravity is unchanged) and re-solves every
keyframe so that the robot stands on the slope as it stood on the level floor:

* the plane rises by ``slope`` toward the azimuth ``direction`` (0 = +x, 90 = +y), through the
  point of the old floor below the centre of the ``stand`` keyframe's support, so that the
  robot stays where it was; its unit normal is
  ``n = (-sin(s) cos(d), -sin(s) sin(d), cos(s))``;
* every sole that touched the level floor is put flat on the plane (its centre on the plane
  below its old horizontal position, 0.1 mm deep as the loader's keys, its orientation turned
  by the slope's rotation ``R_s``, the smallest rotation taking +z to n); a lifted sole (the
  swing foot of ``stand_left``) keeps its height above the plane and is turned the same way;
* the COM keeps its horizontal position (over the support as before) and the pelvis keeps its
  orientation (upright): the legs take the slope (ankles, and knees across it).

The poses are solved by the prioritised Gauss-Newton of :mod:`models.poses` (feet and COM hard,
the lifted foot soft, pelvis and posture last). A keyframe whose hard tasks cannot be met to
0.1 mm / 1 mrad raises :class:`~estimators.errors.ModelError` naming it and the slope.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from estimators.errors import ModelError

from .loader import SIDES, Robot, sole_axes
from .poses import SoleFrame, _solve, _Solver, level_rotation
from .state import StateExtractor

__all__ = ["MAX_SLOPE_DEG", "slope_normal", "slope_rotation", "tilt_floor"]

MAX_SLOPE_DEG = 20.0  # the steepest floor a trial may ask for [deg]
_DEPTH = 1e-4  # [m] soles this deep into the plane (as the loader's synthesised keys)
_TOUCH = 5e-3  # [m] a sole whose lowest point is within this of the level floor stood on it


def slope_normal(slope_deg: float, direction_deg: float) -> np.ndarray:
    """Unit normal (3,) of a plane rising by ``slope_deg`` toward the azimuth ``direction_deg``."""
    s, d = math.radians(slope_deg), math.radians(direction_deg)
    return np.array([-math.sin(s) * math.cos(d), -math.sin(s) * math.sin(d), math.cos(s)])


def slope_rotation(slope_deg: float, direction_deg: float) -> np.ndarray:
    """(3, 3) the smallest rotation taking +z to :func:`slope_normal` (about a level axis)."""
    n = slope_normal(slope_deg, direction_deg)
    # level_rotation(R) turns R's third column onto +z by the smallest rotation; its inverse
    # applied to the identity with n as third column is the rotation wanted.
    frame = np.eye(3)
    axis = np.cross([0.0, 0.0, 1.0], n)
    s = float(np.linalg.norm(axis))
    if s < 1e-15:
        return frame
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis / s, math.atan2(s, float(n[2])))
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    out = rot.reshape(3, 3)
    assert np.allclose(level_rotation(out), np.eye(3), atol=1e-12)
    return out


def _floor_geom(m: mujoco.MjModel) -> int:
    return StateExtractor._find_floor(m, None)  # the one rule for "the floor"


def _soles(robot: Robot) -> dict[str, SoleFrame]:
    m = robot.model
    out = {}
    for side in SIDES:
        foot = robot.info.feet[side]
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot.body)
        corners = np.asarray(foot.sole_corners, dtype=float)
        out[side] = SoleFrame(body, sole_axes(corners), corners.mean(axis=0), corners)
    return out


def tilt_floor(robot: Robot, slope_deg: float, direction_deg: float = 0.0) -> Robot:
    """Tilt ``robot``'s floor by ``slope_deg`` rising toward ``direction_deg``; pose its keys.

    Edits ``robot.model`` in place (a fresh model from :func:`models.load`) and returns the
    robot with a note in ``info.notes``. ``slope_deg == 0`` returns the robot untouched.

    Args:
        robot: A loaded robot (level floor, keyframes standing on it).
        slope_deg: Slope in [deg], in ``[0, MAX_SLOPE_DEG]``.
        direction_deg: Azimuth of the uphill direction in [deg] (0 = +x, 90 = +y).

    Returns:
        The robot on the tilted floor.

    Raises:
        ModelError: the floor is not level to start with, or a keyframe cannot be posed.
    """
    if slope_deg == 0.0:
        return robot
    if not (0.0 <= slope_deg <= MAX_SLOPE_DEG):
        raise ModelError(f"slope: {slope_deg:g} deg is outside [0, {MAX_SLOPE_DEG:g}] deg")
    m = robot.model
    fg = _floor_geom(m)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[fg])
    if abs(rot[2]) + abs(rot[5]) > 1e-9:
        raise ModelError(f"floor {m.geom(fg).name!r}: already tilted; cannot tilt it again")
    z0 = float(m.geom_pos[fg, 2])
    soles = _soles(robot)
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.info.pelvis_body)
    R_s = slope_rotation(slope_deg, direction_deg)
    n = R_s[:, 2]

    stand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand")
    solver = _Solver(m, root)
    d = solver.forward(m.key_qpos[stand] if stand >= 0 else m.qpos0)
    pts = np.vstack([soles[s].world_corners(d) for s in SIDES])
    centre = np.array([pts[:, 0].mean(), pts[:, 1].mean(), z0])

    def plane_z(x: float, y: float) -> float:
        return float(centre[2] - (n[0] * (x - centre[0]) + n[1] * (y - centre[1])) / n[2])

    posed: list[tuple[int, Any]] = []
    for k in range(m.nkey):
        q0 = m.key_qpos[k].copy()
        d = solver.forward(q0)
        hard, soft = [], []
        for side in SIDES:
            sole = soles[side]
            p, R = sole.pose(d)
            low = float(sole.world_corners(d)[:, 2].min())
            R_des = R_s @ level_rotation(R)
            if low - z0 < _TOUCH:  # stood on the level floor: flat on the plane
                target = np.array([p[0], p[1], plane_z(p[0], p[1])]) - _DEPTH * n
                hard.append((sole, target, R_des))
            else:  # lifted: the same height above the plane, turned with it
                target = np.array([p[0], p[1], plane_z(p[0], p[1]) + (p[2] - z0)])
                soft.append((sole, target, R_des, 1.0, 0.3))
        if not hard:
            continue  # nothing stands on the floor in this key: leave it
        com = d.subtree_com[root, :2].copy()
        pelvis_R = d.xmat[root].reshape(3, 3).copy()
        res = _solve(solver, q0, hard, com, soft, pelvis_R, 300)
        name = m.key(k).name or f"key {k}"
        if res.position_error > 1e-4 or res.angle_error > 1e-3:
            raise ModelError(
                f"slope: keyframe {name!r} cannot stand on a {slope_deg:g} deg slope "
                f"(direction {direction_deg:g} deg): residual {res.position_error * 1e3:.2f} mm, "
                f"{math.degrees(res.angle_error):.2f} deg"
            )
        posed.append((k, res.qpos))
    for k, q in posed:
        m.key_qpos[k] = q
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_s.reshape(9))
    m.geom_quat[fg] = quat
    m.geom_pos[fg] = centre
    m.geom_sameframe[fg] = 0  # the compiler's "same frame as the world body" no longer holds
    # The world body's bounding volumes (midphase) hold the level plane's half-space z <= z0
    # in world axes: tilted, geoms above z0 uphill would be culled before the plane test.
    # Open the floor's box and the world body's nodes to everything.
    m.geom_aabb[fg] = [0.0, 0.0, 0.0, 1e10, 1e10, 1e10]
    adr, num = int(m.body_bvhadr[0]), int(m.body_bvhnum[0])
    if adr >= 0 and num:
        m.bvh_aabb[adr : adr + num] = [0.0, 0.0, 0.0, 1e10, 1e10, 1e10]
    note = (
        f"floor tilted {slope_deg:g} deg rising toward {direction_deg:g} deg, through "
        f"({centre[0]:.3f}, {centre[1]:.3f}, {centre[2]:.3f}); keyframes posed on it"
    )
    info = dataclasses.replace(robot.info, notes=(*robot.info.notes, note))
    return Robot(m, info)
