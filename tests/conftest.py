"""Shared test fixtures: a small humanoid-like MJCF (no dependency on models/) and helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import pytest

# -- a small humanoid: free box pelvis, torso on one hinge, two 6-hinge legs with box feet -------
_SOLE_HALF = (0.11, 0.05, 0.02)  # sole box half sizes [m]
_SOLE_POS = (0.03, 0.0, -0.02)  # sole box centre in the foot frame [m]
_LEG = 0.4  # thigh and shin length [m]
_HIP_Z = -0.08  # hip below the pelvis origin [m]
_BEND = 0.1  # hip pitch -b, knee 2b, ankle -b in the stand keyframe [rad]
_PEN = 5e-4  # initial sole penetration in the keyframes [m]

_LEG_JOINTS = ("hip_z", "hip_x", "hip_y", "knee", "ankle_y", "ankle_x")
MINI_JOINTS = ("back_y", *(f"{s}_{j}" for s in ("l", "r") for j in _LEG_JOINTS))


def _leg(side: str, y: float) -> str:
    hx, hy, hz = _SOLE_HALF
    px, py, pz = _SOLE_POS
    return f"""
      <body name="{side}_thigh" pos="0 {y} {_HIP_Z}">
        <joint name="{side}_hip_z" axis="0 0 1" range="-0.5 0.5"/>
        <joint name="{side}_hip_x" axis="1 0 0" range="-0.5 0.5"/>
        <joint name="{side}_hip_y" axis="0 1 0" range="-1.5 0.5"/>
        <geom type="capsule" fromto="0 0 -0.05 0 0 -0.35" size="0.045" mass="6"/>
        <body name="{side}_shin" pos="0 0 -{_LEG}">
          <joint name="{side}_knee" axis="0 1 0" range="0 2.2"/>
          <geom type="capsule" fromto="0 0 -0.05 0 0 -0.33" size="0.04" mass="3"/>
          <body name="{side}_foot" pos="0 0 -{_LEG}">
            <joint name="{side}_ankle_y" axis="0 1 0" range="-1 1"/>
            <joint name="{side}_ankle_x" axis="1 0 0" range="-0.5 0.5"/>
            <geom name="{side}_sole" type="box" size="{hx} {hy} {hz}" pos="{px} {py} {pz}"
                  mass="1.2"/>
          </body>
        </body>
      </body>"""


def mini_xml() -> str:
    """MJCF text of the small humanoid (50.4 kg, nv = 19) with keyframes stand / stand_left."""
    sole_bottom = -(2 * _SOLE_HALF[2])
    z_stand = -_HIP_Z + 2 * _LEG * math.cos(_BEND) - sole_bottom - _PEN
    z_left = -_HIP_Z + 2 * _LEG - sole_bottom - _PEN
    b = _BEND
    stand = [0.0] * 13
    for base in (1, 7):  # hip_y, knee, ankle_y of each leg
        stand[base + 2 : base + 5] = [-b, 2 * b, -b]
    left = [0.0] * 13
    left[7 + 2 : 7 + 5] = [-0.4, 0.8, -0.4]  # right foot lifted about 6 cm
    qs = " ".join(f"{v:.9g}" for v in [0, 0, z_stand, 1, 0, 0, 0, *stand])
    ql = " ".join(f"{v:.9g}" for v in [0, 0, z_left, 1, 0, 0, 0, *left])
    acts = "\n".join(f'    <motor joint="{j}" gear="1" ctrlrange="-300 300"/>' for j in MINI_JOINTS)
    return f"""
<mujoco model="mini_humanoid">
  <option timestep="0.001"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="pelvis" pos="0 0 1">
      <freejoint name="root"/>
      <geom name="pelvis_geom" type="box" size="0.1 0.15 0.08" mass="10"/>
      <body name="torso" pos="0 0 0.1">
        <joint name="back_y" axis="0 1 0" range="-0.5 0.5"/>
        <geom name="torso_geom" type="box" size="0.1 0.16 0.2" pos="0 0 0.2" mass="20"
              euler="0 0 0.1"/>
      </body>
{_leg("l", 0.1)}
{_leg("r", -0.1)}
    </body>
  </worldbody>
  <actuator>
{acts}
  </actuator>
  <keyframe>
    <key name="stand" qpos="{qs}"/>
    <key name="stand_left" qpos="{ql}"/>
  </keyframe>
</mujoco>
"""


def mini_sole_corners() -> np.ndarray:
    """(4, 3) sole corners in the foot frame: toe-left, toe-right, heel-right, heel-left [m]."""
    hx, hy, hz = _SOLE_HALF
    px, py, pz = _SOLE_POS
    z = pz - hz
    return np.array(
        [[px + hx, py + hy, z], [px + hx, py - hy, z], [px - hx, py - hy, z], [px - hx, py + hy, z]]
    )


@dataclass(frozen=True)
class MiniFoot:
    """Stand-in for models.FootInfo (the fields the extractor reads)."""

    body: str
    geoms: tuple[str, ...]
    sole_corners: np.ndarray


@dataclass(frozen=True)
class MiniInfo:
    """Stand-in for models.ModelInfo."""

    name: str
    feet: dict[str, MiniFoot]
    keyframes: tuple[str, ...] = ("stand", "stand_left")
    pelvis_body: str = "pelvis"
    torso_body: str = "torso"
    mass: float = 50.4


@dataclass
class MiniRobot:
    """Stand-in for models.Robot: ``model``, ``info`` and ``make_data(keyframe)``."""

    model: mujoco.MjModel
    info: Any = field(default=None)

    def make_data(self, keyframe: str = "stand") -> mujoco.MjData:
        """MjData at ``keyframe`` after mj_forward."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, self.model.key(keyframe).id)
        mujoco.mj_forward(self.model, data)
        return data


def make_mini_robot(model: mujoco.MjModel | None = None) -> MiniRobot:
    """The small humanoid as a Robot-like object (``model`` replaces the compiled MJCF)."""
    m = model if model is not None else mujoco.MjModel.from_xml_string(mini_xml())
    corners = mini_sole_corners()
    feet = {
        "left": MiniFoot("l_foot", ("l_sole",), corners),
        "right": MiniFoot("r_foot", ("r_sole",), corners),
    }
    return MiniRobot(m, MiniInfo("mini", feet))


@pytest.fixture(scope="session")
def mini_path(tmp_path_factory: pytest.TempPathFactory) -> str:
    """The mini humanoid's MJCF written to a file (a model path for trial configs)."""
    path = tmp_path_factory.mktemp("model") / "mini.xml"
    path.write_text(mini_xml())
    return str(path)


@pytest.fixture
def mini_robot() -> MiniRobot:
    """A fresh small humanoid (50.4 kg, 13 hinges, box feet, floor plane named "floor")."""
    return make_mini_robot()


# -- synthetic humanoids with the features of downloaded models (tests/test_humanoids.py) -------
# A 41.6 kg, ~1.2 m biped built as text, so that the tests need no downloaded file. Options
# reproduce what MuJoCo Menagerie humanoids do differently from the registry models:
#   legs=5           no ankle roll (hip yaw, hip roll, hip pitch, knee, ankle pitch)
#   foot="capsules"  a heel capsule on the centreline tilted so that only its heel end touches,
#                    a middle capsule tilted the other way, a transverse toe capsule
#   foot="rails"     two longitudinal capsules lying flat (a rectangle of contact segments)
#   foot="box"       a box sole
#   foot_frame="rotated"  foot body frame x = left, y = up, z = forward (a URDF export habit)
#   contacts="pairs" robot geoms contype = conaffinity = 0, the feet touch the floor only through
#                    <contact><pair> (needs floor=True); "none": no geom collides and no pair
#                    (a robot file whose collisions live in a scene file)
#   waist=True       both legs hang from a waist body on a hinge (a joint shared by both legs)
#   base             name of the free-floating body; timestep the <option> timestep
#   tilt             ankle pitch offset of the home key [rad]: soles tilted (the loader levels)
HB_CAPSULE_R = 0.012  # foot capsule radius [m]
HB_HEEL = (-0.04, 0.0, -0.05)  # heel capsule end centre, foot frame (forward, left, up) [m]
HB_TOE_X, HB_TOE_Y, HB_TOE_Z = 0.13, 0.035, -0.05  # transverse toe capsule, from y=+Y to y=-Y
HB_RAIL = (-0.06, 0.14, 0.04, -0.05)  # rails: x from, x to, |y|, z (centreline) [m]
HB_BOX = ((0.03, 0.0, -0.045), (0.11, 0.05, 0.015))  # box sole centre and half sizes [m]
HB_LEG = 0.4  # thigh and shin length [m]
HB_HIP_Y = 0.1  # hip lateral offset [m]


def _foot_geoms(foot: str, contact: str) -> list[tuple[str, str, tuple[float, ...], float]]:
    """(name, type, fromto-or-(pos + size), radius) in the aligned foot frame."""
    r = HB_CAPSULE_R
    if foot == "capsules":
        hx, _, hz = HB_HEEL
        return [
            ("heel", "capsule", (0.03, 0.0, -0.04, hx, 0.0, hz), r),
            ("mid", "capsule", (0.03, 0.0, -0.04, HB_TOE_X, 0.0, HB_TOE_Z), r),
            ("toe", "capsule", (HB_TOE_X, HB_TOE_Y, HB_TOE_Z, HB_TOE_X, -HB_TOE_Y, HB_TOE_Z), r),
        ]
    if foot == "rails":
        x0, x1, y, z = HB_RAIL
        return [
            ("rail_l", "capsule", (x0, y, z, x1, y, z), 0.01),
            ("rail_r", "capsule", (x0, -y, z, x1, -y, z), 0.01),
        ]
    (px, py, pz), (sx, sy, sz) = HB_BOX
    return [("sole", "box", (px, py, pz, sx, sy, sz), 0.0)]


def _to_foot_frame(v: tuple[float, ...], rotated: bool) -> tuple[float, ...]:
    """Aligned-frame vectors (x fwd, y left, z up) in the rotated frame (x left, y up, z fwd)."""
    if not rotated:
        return v
    out: list[float] = []
    for k in range(0, len(v), 3):
        x, y, z = v[k : k + 3]
        out += [y, z, x]
    return tuple(out)


def humanoid_xml(
    *, legs: int = 6, foot: str = "box", foot_frame: str = "aligned", contacts: str = "bits",
    floor: bool = True, waist: bool = False, base: str = "pelvis", timestep: float = 0.002,
    tilt: float = 0.0, home: bool = True,
) -> str:  # fmt: skip
    """MJCF text of the synthetic humanoid (see the option list above)."""
    rotated = foot_frame == "rotated"
    col = {"bits": 'contype="2" conaffinity="0"', "pairs": 'contype="0" conaffinity="0"',
           "none": 'contype="0" conaffinity="0"'}[contacts]  # fmt: skip
    leg_joints = ["hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll"][:legs]
    axes = {"hip_yaw": (0, 0, 1), "hip_roll": (1, 0, 0), "hip_pitch": (0, 1, 0),
            "knee": (0, 1, 0), "ankle_pitch": (0, 1, 0), "ankle_roll": (1, 0, 0)}  # fmt: skip
    ranges = {"hip_yaw": "-0.6 0.6", "hip_roll": "-0.5 0.5", "hip_pitch": "-1.6 0.6",
              "knee": "-0.1 2.2", "ankle_pitch": "-0.9 0.9", "ankle_roll": "-0.5 0.5"}  # fmt: skip
    pairs = []

    def leg(side: str, y: float) -> str:
        js = {j: f'<joint name="{side}_{j}" axis="{{}}" range="{ranges[j]}"/>' for j in leg_joints}
        hip = "".join(js[j].format(" ".join(map(str, axes[j]))) for j in leg_joints[:3])
        ankle = "".join(
            js[j].format(" ".join(map(str, _to_foot_frame(axes[j], rotated))))
            for j in leg_joints[4:]
        )
        geoms = []
        for name, kind, data, r in _foot_geoms(foot, contacts):
            gname = f"{side}_{name}"
            if kind == "capsule":
                ft = " ".join(f"{v:.9g}" for v in _to_foot_frame(data, rotated))
                geoms.append(
                    f'<geom name="{gname}" type="capsule" fromto="{ft}" size="{r}" {col}/>'
                )
            else:
                pos = " ".join(f"{v:.9g}" for v in _to_foot_frame(data[:3], rotated))
                size = " ".join(f"{abs(v):.9g}" for v in _to_foot_frame(data[3:], rotated))
                geoms.append(f'<geom name="{gname}" type="box" pos="{pos}" size="{size}" {col}/>')
            pairs.append(gname)
        frame = ' xyaxes="0 1 0 0 0 1"' if rotated else ""
        ipos = " ".join(f"{v:g}" for v in _to_foot_frame((0.04, 0.0, -0.03), rotated))
        return f"""
      <body name="{side}_thigh" pos="0 {y} -0.08">
        {hip}
        <geom type="capsule" fromto="0 0 -0.05 0 0 -0.35" size="0.045" mass="4" {col}/>
        <body name="{side}_shin" pos="0 0 -{HB_LEG}">
          {js["knee"].format("0 1 0")}
          <geom type="capsule" fromto="0 0 -0.05 0 0 -0.33" size="0.04" mass="2.5" {col}/>
          <body name="{side}_foot" pos="0 0 -{HB_LEG}"{frame}>
            {ankle}
            <inertial pos="{ipos}" mass="0.8" diaginertia="0.002 0.003 0.003"/>
            {"".join(geoms)}
          </body>
        </body>
      </body>"""

    legs_xml = leg("left", HB_HIP_Y) + leg("right", -HB_HIP_Y)
    if waist:
        legs_xml = f"""
      <body name="waist" pos="0 0 -0.05">
        <joint name="waist_yaw" axis="0 0 1" range="-1 1"/>
        <geom type="box" size="0.06 0.12 0.03" mass="2" {col}/>
        {legs_xml}
      </body>"""
    floor_xml = '<geom name="floor" type="plane" size="5 5 0.1" conaffinity="2"/>' if floor else ""
    pair_xml = ""
    if contacts == "pairs" and floor:
        pair_xml = "<contact>" + "".join(
            f'<pair geom1="{g}" geom2="floor" condim="3"/>' for g in pairs
        ) + "</contact>"
    hinges = (["waist_yaw"] if waist else []) + ["torso_pitch"] + [
        f"{s}_{j}" for s in ("left", "right") for j in leg_joints
    ]
    def limit(joint: str) -> int:
        part = joint.split("_", 1)[1] if joint.startswith(("left_", "right_")) else joint
        return {"hip": 150, "knee": 200, "ankle": 100, "waist": 60, "torso": 80}[
            part.split("_")[0]
        ]

    acts = "\n".join(
        f'    <motor name="{j}" joint="{j}" ctrlrange="-{limit(j)} {limit(j)}"/>' for j in hinges
    )
    key = ""
    if home:
        per_leg = {"hip_pitch": -0.3, "knee": 0.6, "ankle_pitch": -0.3 + tilt}
        qleg = [per_leg.get(j, 0.0) for j in leg_joints]
        q = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0] + ([0.0] if waist else []) + [0.0] + qleg * 2
        qpos = " ".join(f"{v:.9g}" for v in q)
        key = f'<keyframe><key name="home" qpos="{qpos}"/></keyframe>'
    return f"""<mujoco model="synthetic_humanoid">
  <compiler angle="radian"/>
  <option timestep="{timestep}" integrator="implicitfast"/>
  <default><joint armature="0.02" damping="0.1"/></default>
  <worldbody>
    {floor_xml}
    <body name="{base}" pos="0 0 1.0">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.14 0.07" mass="12" {col}/>
      <body name="torso" pos="0 0 0.1">
        <joint name="torso_pitch" axis="0 1 0" range="-0.5 0.5"/>
        <geom type="box" size="0.09 0.15 0.18" pos="0 0 0.18" mass="15" {col}/>
      </body>
      {legs_xml}
    </body>
  </worldbody>
  {pair_xml}
  <actuator>
{acts}
  </actuator>
  {key}
</mujoco>
"""
