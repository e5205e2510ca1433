"""Robot models: self-contained MJCF humanoids, their registry and bring-your-own loading.

Usage::

    import models
    models.available()                 # ["atlas", "compact"]
    info = models.get("atlas")         # ModelInfo (no compilation)
    robot = models.load("atlas")       # Robot: robot.model (MjModel), robot.info
    data = robot.make_data("stand_left")
    robot = models.load("my_robot.xml")                                # any MJCF humanoid
    robot = models.load("my_robot.xml", feet=("l_sole", "r_sole"), base="base_link")

Every registered model has a free joint on the pelvis, torque (motor) actuators whose
``ctrlrange`` are the effort limits, four sole spheres per foot (the support polygon), a floor,
and the keyframes ``stand`` (double support) and ``stand_left`` (single support on the left
foot). Provenance, masses and what was approximated: ``models/README.md``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from estimators.errors import ModelError

from .loader import FootInfo, ModelInfo, Robot, foot_info_from_model, load_mjcf
from .slope import MAX_SLOPE_DEG, slope_normal, tilt_floor
from .stances import STANCES, Stance, get_stance
from .state import Contacts, StateExtractor

__all__ = [
    "MAX_SLOPE_DEG",
    "STANCES",
    "Contacts",
    "FootInfo",
    "ModelError",
    "ModelInfo",
    "Robot",
    "Stance",
    "StateExtractor",
    "available",
    "foot_info_from_model",
    "get",
    "get_stance",
    "load",
    "slope_normal",
    "tilt_floor",
]

_DIR = Path(__file__).resolve().parent
_LEG = ("hpz", "hpx", "hpy", "kny", "aky", "akx")  # hip yaw, roll, pitch, knee, ankle pitch, roll


def _foot(body: str, xs: tuple[float, float], ys: tuple[float, float], z: float) -> FootInfo:
    """Foot with corner spheres <body>_{toe,heel}_{left,right}; xs=(heel, toe), ys=(right, left)."""
    heel, toe = xs
    right, left = ys
    corners = np.array(
        [[toe, left, z], [toe, right, z], [heel, right, z], [heel, left, z]]
    )  # toe-left, toe-right, heel-right, heel-left [m], foot frame
    geoms = tuple(f"{body}_{p}" for p in ("toe_left", "toe_right", "heel_right", "heel_left"))
    return FootInfo(body, geoms, corners, toe - heel, left - right)


def _arm(side: str) -> tuple[str, ...]:
    return tuple(f"{side}_arm_{j}" for j in ("shz", "shx", "ely", "elx", "uwy", "mwx", "lwy"))


_ATLAS = ModelInfo(
    name="atlas",
    path=_DIR / "atlas.xml",
    description=(
        "Boston Dynamics Atlas (DRC, v5) from Drake's atlas_convex_hull.urdf: URDF masses, "
        "inertias, axes, limits; primitive geometry; 4 sole spheres per foot"
    ),
    mass=175.117964,
    height=1.8475,
    n_actuated=30,
    pelvis_body="pelvis",
    torso_body="utorso",
    feet={
        # URDF foot collision points: x in [-0.0876, 0.1728], y in [-0.0626, 0.066] (left foot,
        # mirrored for the right), z = -0.07645 below the ankle roll axis
        "left": _foot("l_foot", (-0.0876, 0.1728), (-0.0626, 0.066), -0.07645),
        "right": _foot("r_foot", (-0.0876, 0.1728), (-0.066, 0.0626), -0.07645),
    },
    keyframes=("stand", "stand_left"),
    upper_body_joints=("back_bkz", "back_bky", "back_bkx", "neck_ay", *_arm("l"), *_arm("r")),
    leg_joints={
        "left": tuple(f"l_leg_{j}" for j in _LEG),
        "right": tuple(f"r_leg_{j}" for j in _LEG),
    },
)

_COMPACT_LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
_COMPACT_ARM = (
    "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_yaw", "wrist_pitch",
    "wrist_roll",
)  # fmt: skip

_COMPACT = ModelInfo(
    name="compact",
    path=_DIR / "compact.xml",
    description=(
        "38 kg, 1.30 m humanoid of our design: Winter's anthropometric segment fractions "
        "scaled; same 30-hinge structure as atlas; 4 sole spheres per foot"
    ),
    mass=38.0,
    height=1.2601,
    n_actuated=30,
    pelvis_body="pelvis",
    torso_body="torso",
    feet={
        # Winter: foot length 0.152 H, width 0.055 H, ankle height 0.039 H (H = 1.30 m)
        "left": _foot("left_foot", (-0.05, 0.1476), (-0.03575, 0.03575), -0.0507),
        "right": _foot("right_foot", (-0.05, 0.1476), (-0.03575, 0.03575), -0.0507),
    },
    keyframes=("stand", "stand_left"),
    upper_body_joints=(
        "waist_yaw",
        "waist_pitch",
        "waist_roll",
        "neck_pitch",
        *(f"left_{j}" for j in _COMPACT_ARM),
        *(f"right_{j}" for j in _COMPACT_ARM),
    ),
    leg_joints={s: tuple(f"{s}_{j}" for j in _COMPACT_LEG) for s in ("left", "right")},
)

_REGISTRY: dict[str, ModelInfo] = {"atlas": _ATLAS, "compact": _COMPACT}


def available() -> list[str]:
    """Names of the registered models.

    Returns:
        Sorted list of names, e.g. ``["atlas", "compact"]``.

    """
    return sorted(_REGISTRY)


def get(name: str) -> ModelInfo:
    """Metadata of a registered model (does not compile it).

    Args:
        name: Registry name.

    Returns:
        The model's :class:`ModelInfo`.

    Raises:
        ModelError: Unknown name (the message lists the available names).

    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ModelError(
            f"unknown model {name!r}; available: {', '.join(available())} "
            "(or pass a path to an MJCF file to models.load)"
        ) from None


def load(
    name_or_path: str | Path, feet: object = None, base: str | None = None, *,
    pelvis: str | None = None,
) -> Robot:  # fmt: skip
    """Compile a registered model, or load any MJCF humanoid by path.

    Args:
        name_or_path: A registry name (see :func:`available`) or the path of an MJCF file.
        feet: Bring-your-own only: ``("LEFT_BODY", "RIGHT_BODY")`` or
            ``{"left": ..., "right": ...}``; found from names and contacts when None.
        base: Bring-your-own only: the body carrying the free joint; found when None (the
            only free body).
        pelvis: Former name of ``base``.

    Returns:
        A :class:`Robot` with torque actuators (a fresh ``MjModel`` at each call).

    Raises:
        ModelError: Unknown name, missing file, compile error, no floating base, feet not
            found, actuators that cannot be turned into torque actuators (one line each; a
            body that does not exist is reported with the list of valid bodies); ``feet`` or
            ``base`` given for a registered model.

    """
    key = str(name_or_path)
    base = base if base is not None else pelvis
    if isinstance(name_or_path, str) and key in _REGISTRY:
        if feet is not None or base is not None:
            raise ModelError(
                f"feet/base apply to MJCF files only; {key!r} is a registered model "
                "(pass its path, models.get(name).path, to override them)"
            )
        info = _REGISTRY[key]
        try:
            model = mujoco.MjModel.from_xml_path(str(info.path))
        except Exception as exc:  # pragma: no cover - shipped models compile (tested)
            raise ModelError(f"MJCF compile error in {info.path}: {exc}") from exc
        return Robot(model, info)
    looks_like_path = (
        isinstance(name_or_path, Path)
        or key.endswith((".xml", ".mjcf"))
        or "/" in key
        or Path(key).exists()
    )
    if not looks_like_path:
        get(key)  # raises the "unknown model" error listing the names
    return load_mjcf(name_or_path, feet=feet, base=base)
