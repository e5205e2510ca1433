"""State extraction: from ``(MjModel, MjData)`` to :class:`estimators.CentroidalState` each tick.

What is read, and from where (all world frame, MuJoCo's own computations reused):

- COM ``C``, COM velocity ``v`` and the angular momentum ``H_C`` about ``C``: ``subtree_com``,
  ``subtree_linvel`` and ``subtree_angmom`` of the floating base (the root of
  ``info.pelvis_body``, body 1 in every registered model), whose subtree is the robot, after one
  ``mj_subtreeVel`` (about 1 us; ``mj_step1`` does not fill those two fields).
- Centroidal composite-rigid-body inertia ``I_C``: MuJoCo's ``cinert`` rows hold each body's
  inertia already shifted (parallel-axis) to ``subtree_com`` of its tree's root, i.e. to ``C``
  for every body of the robot; ``I_C`` is their sum, done as one preallocated matrix-vector
  product (no loop over bodies). The tests check it against an independent parallel-axis sum.
- Centroidal momentum matrix ``A = [m J_com; H_ang]`` (6, nv): ``mj_jacSubtreeCom`` and
  ``mj_angmomMat`` of the floating base, written into one preallocated array.
- Ground plane: the floor geom (a plane of the world body): its position and z axis, level
  or tilted (:mod:`models.slope`); on a tilted floor the support polygon's (x, y) are the sole
  corners' (the polygon lies in the plane, estimators.md convention 8).
- Support polygon: a foot is *touching* when at least one contact between one of its geoms and
  the floor has ``dist <= contact_tol``. ``data.contact`` is recomputed by ``mj_step1``, so this
  is the current geometry. The polygon is the set of the touching feet's sole corners
  (``FootInfo.sole_corners`` placed with the foot body pose, projected on the ground); when no
  foot touches (airborne) it is both feet's soles and :attr:`Contacts.airborne` is True.
  Sole corners rather than contact points: soft contacts make a loaded heel or toe drop out of
  the contact list for a tick (the polygon would flicker and, in single support, become a
  segment); the price is that a foot rolling on an edge still counts with its whole sole.
- COP: after ``mj_step1`` the contacts are new but ``efc_force`` is not (it is the previous
  step's, in arena memory that no longer matches the contact list). Two consistent sources:

  1. ``"after_step"``: :meth:`StateExtractor.after_step` called right after ``mj_step2`` (or
     ``mj_step``/``mj_forward``) reads each foot-floor contact's normal force with its own
     contact point (both of the same step) and caches the per-foot and total COP. The next
     :meth:`~StateExtractor.extract` (same state: same time and base position) uses it: the COP
     of the forces that acted over the last step, one timestep old.
  2. ``"constraint_wrench"`` (when no fresh cache exists): the COP of the net constraint wrench
     on the floating base, ``qfrc_constraint`` of the free joint. That array is not touched by
     ``mj_step1``, so it is the previous step's (or, after ``mj_forward``, the current one).
     It includes every constraint between the robot and the world (every contact, not only
     the foot-floor ones, and e.g. a weld to the world) and has no per-foot split;
     after ``mj_step1`` its torque is read with the new base pose (an error of about
     ``|v| dt`` plus ``|w| dt`` times the lever arm, about 1 mm at 1 m/s and dt = 1 ms).

  The COP is ``None`` when the total normal force is below ``cop_min_force``.

The few contacts are walked in a Python loop: below a few tens of contacts that costs less than
numpy's per-call overhead. Costs and ratios to ``mj_step``: ``bench perf state``.

Typical loop (harness and controller)::

    ex = StateExtractor(robot)
    mujoco.mj_step1(m, d)
    state = ex.extract(d)          # + ex.centroidal_momentum_matrix(d), ex.contacts
    ...                            # controller writes d.ctrl
    mujoco.mj_step2(m, d)
    ex.after_step(d)               # cache this step's contact forces for the next tick's COP
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from estimators import CentroidalState
from estimators.errors import ModelError

__all__ = ["Contacts", "StateExtractor"]

_ROOT = 1  # the floating base by default: its subtree is the robot
# cinert row layout (I_xx, I_yy, I_zz, I_xy, I_xz, I_yz, m x, m y, m z, m) -> 3x3 row-major
_CINERT_TO_I9 = (0, 3, 4, 3, 1, 5, 4, 5, 2)


class Contacts:
    """Foot-floor contact information of the last :meth:`StateExtractor.extract` (mutable).

    Overwritten in place at every extraction; use :meth:`snapshot` to keep one.

    Attributes:
        feet: Foot names, in the order of every per-foot array, e.g. ``("left", "right")``.
        touching: (n_feet,) bool, the foot has a floor contact with ``dist <= contact_tol``.
        airborne: True when no foot touches (the polygon is then both feet's soles).
        points: (k, 3) world contact points of the touching contacts (current geometry) [m].
        point_foot: (k,) index into ``feet`` of each row of ``points``.
        normal_force: (n_feet,) total normal force per foot [N] of the forces the COP used,
            NaN when the source has no per-foot split (``"constraint_wrench"``, ``"none"``).
        foot_cop: (n_feet, 2) COP of each foot on the ground [m], NaN where unknown or unloaded.
        total_normal_force: Total normal (vertical) force used for the COP [N].
        cop: (2,) COP on the ground [m], or None when the total normal force is too small.
        source: ``"after_step"``, ``"constraint_wrench"`` or ``"none"`` (see module docstring).

    """

    __slots__ = (
        "airborne",
        "cop",
        "feet",
        "foot_cop",
        "normal_force",
        "point_foot",
        "points",
        "source",
        "total_normal_force",
        "touching",
    )

    def __init__(self, feet: tuple[str, ...]) -> None:
        n = len(feet)
        self.feet = feet
        self.touching = np.zeros(n, dtype=bool)
        self.airborne = True
        self.points = np.zeros((0, 3))
        self.point_foot = np.zeros(0, dtype=np.intp)
        self.normal_force = np.full(n, np.nan)
        self.foot_cop = np.full((n, 2), np.nan)
        self.total_normal_force = 0.0
        self.cop: np.ndarray | None = None
        self.source = "none"

    def in_contact(self, foot: str) -> bool:
        """Tell whether ``foot`` touches the floor.

        Raises:
            KeyError: unknown foot name (the message lists the names).

        """
        return bool(self.touching[self._index(foot)])

    def foot_points(self, foot: str) -> np.ndarray:
        """World contact points (k, 3) [m] of one foot.

        Raises:
            KeyError: unknown foot name (the message lists the names).

        """
        return self.points[self.point_foot == self._index(foot)]

    def _index(self, foot: str) -> int:
        try:
            return self.feet.index(foot)
        except ValueError:
            raise KeyError(f"foot: unknown name {foot!r}, expected one of {self.feet}") from None

    def snapshot(self) -> Contacts:
        """Return an independent copy (the extractor overwrites this object at every tick)."""
        out = Contacts(self.feet)
        for name in self.__slots__:
            val = getattr(self, name)
            setattr(out, name, val.copy() if isinstance(val, np.ndarray) else val)
        return out

    def __repr__(self) -> str:
        touching = [f for f, t in zip(self.feet, self.touching, strict=True) if t]
        return (
            f"Contacts(touching={touching}, n_points={len(self.points)}, "
            f"total_normal_force={self.total_normal_force:.4g} N, cop={self.cop}, "
            f"source={self.source!r})"
        )


def _field(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj[name]
    return getattr(obj, name)


class StateExtractor:
    """Reads a :class:`estimators.CentroidalState` and the centroidal momentum matrix from MuJoCo.

    Everything is preallocated in the constructor; a tick allocates only small arrays (the
    state's own copies and the contact selection).

    Args:
        robot: A ``models.Robot`` (``robot.model``, ``robot.info.feet``); ``info.feet`` maps a
            foot name to a ``FootInfo`` (or a mapping) with ``body``, ``geoms`` (names of the
            geoms that touch the floor) and ``sole_corners`` ((4, 3) in the foot body frame [m]).
        contact_tol: A foot-floor contact with ``dist <= contact_tol`` [m] makes its foot touch.
        cop_min_force: Below this total normal force [N] the COP is None; default 1 % of the
            robot's weight.
        floor: Name of the floor geom; default: the only plane geom of the world body (or the
            one named ``"floor"``/``"ground"``).

    Raises:
        ModelError: body 1 is not a free-floating base, no or several floor planes, a tilted
            floor, gravity not along -z, a foot body/geom name that does not exist, bad
            ``sole_corners`` shape.

    """

    def __init__(
        self,
        robot: Any,
        *,
        contact_tol: float = 1e-3,
        cop_min_force: float | None = None,
        floor: str | None = None,
    ) -> None:
        m = robot.model
        self.model: mujoco.MjModel = m
        root = _ROOT
        pelvis = getattr(getattr(robot, "info", None), "pelvis_body", None)
        if pelvis:
            pid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, str(pelvis))
            if pid < 0:
                raise ModelError(f"info.pelvis_body: no body named {pelvis!r} in the model")
            root = int(m.body_rootid[pid])
        if root < 1 or m.body_jntnum[root] < 1:
            raise ModelError(
                f"model: the robot's root body {root} must be a floating base with a free "
                "joint, it has no joint"
            )
        jnt = int(m.body_jntadr[root])
        if m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(
                f"model: the root body {m.body(root).name!r} must have a free joint first, "
                f"got joint type {mujoco.mjtJoint(int(m.jnt_type[jnt])).name}"
            )
        self.root: int = root  # the floating base; its subtree is the robot
        self._free_dof = int(m.jnt_dofadr[jnt])
        self._free_qpos = int(m.jnt_qposadr[jnt])
        self.mass = float(m.body_subtreemass[root])  # [kg]
        grav = np.asarray(m.opt.gravity, dtype=float)
        self.gravity = float(np.linalg.norm(grav))  # [m/s^2]
        if self.gravity <= 0.0 or abs(grav[0]) + abs(grav[1]) > 1e-9 * self.gravity or grav[2] >= 0:
            raise ModelError(f"model: gravity must point along -z, got {grav.tolist()}")
        self.contact_tol = float(contact_tol)
        self.cop_min_force = (
            0.01 * self.mass * self.gravity if cop_min_force is None else float(cop_min_force)
        )

        # -- floor -------------------------------------------------------------------------
        self.floor_geom = self._find_floor(m, floor)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.geom_quat[self.floor_geom])
        normal = rot.reshape(3, 3)[:, 2].copy()
        if abs(normal[0]) + abs(normal[1]) > 1e-9:  # a tilted floor (models.slope): its plane
            if normal[2] < math.cos(math.radians(45.0)):
                raise ModelError(
                    f"floor {m.geom(self.floor_geom).name!r}: expected a plane within 45 deg of "
                    f"level, got normal {normal.tolist()}"
                )
            self.ground_point = np.array(m.geom_pos[self.floor_geom], dtype=float)
            self.ground_normal = normal / np.linalg.norm(normal)
        else:
            self.ground_point = np.array([0.0, 0.0, float(m.geom_pos[self.floor_geom][2])])
            self.ground_normal = np.array([0.0, 0.0, 1.0])
        # read-only copies every state shares (constant for the extractor's life: no per-tick
        # copies; a state's ground fields cannot be written through)
        self._ground_point_ro = self.ground_point.copy()
        self._ground_point_ro.setflags(write=False)
        self._ground_normal_ro = self.ground_normal.copy()
        self._ground_normal_ro.setflags(write=False)

        # -- feet ----------------------------------------------------------------------------
        feet = robot.info.feet
        self.feet: tuple[str, ...] = tuple(feet)
        if not self.feet:
            raise ModelError("info.feet: expected at least one foot, got none")
        nf = len(self.feet)
        self.foot_bodies = np.zeros(nf, dtype=np.intp)
        self._corners = np.zeros((nf, 4, 3))  # sole corners in the foot body frames
        self._geom_foot: list[int] = [-1] * m.ngeom  # foot index of each geom, -1 for none
        for i, name in enumerate(self.feet):
            foot = feet[name]
            body = str(_field(foot, "body"))
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            if bid < 0:
                raise ModelError(f"feet[{name!r}].body: no body named {body!r} in the model")
            self.foot_bodies[i] = bid
            corners = np.asarray(_field(foot, "sole_corners"), dtype=float)
            if corners.shape != (4, 3):
                raise ModelError(
                    f"feet[{name!r}].sole_corners: expected shape (4, 3), got {corners.shape}"
                )
            self._corners[i] = corners
            geoms: Sequence[str] = _field(foot, "geoms")
            if not geoms:
                raise ModelError(f"feet[{name!r}].geoms: expected at least one geom name")
            for gname in geoms:
                gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname)
                if gid < 0:
                    raise ModelError(f"feet[{name!r}].geoms: no geom named {gname!r}")
                self._geom_foot[gid] = i
        self._corners_t = np.ascontiguousarray(self._corners)  # (nf, 4, 3)
        self._corner_buf = np.zeros((nf, 4, 3))
        # foot rotations and positions gathered into buffers (views made once)
        self._foot_rot = np.zeros((nf, 3, 3))
        self._foot_rot9 = self._foot_rot.reshape(nf, 9)
        self._foot_rot_t = self._foot_rot.transpose(0, 2, 1)
        self._foot_pos = np.zeros((nf, 3))
        self._foot_pos_b = self._foot_pos[:, None, :]
        self._all_feet = np.ones(nf, dtype=bool)
        # support_points: per touching pattern, the flat positions of the x, y of its corners
        # in the corner buffer (one take per tick instead of a mask, a slice and a copy)
        self._support_idx: dict[bytes | None, np.ndarray] = {}

        # -- inertia: I9 = W @ cinert.ravel(), summing the rows of the robot's bodies --------
        in_tree = np.flatnonzero(m.body_rootid == root)
        self._W = np.zeros((9, m.nbody * 10))
        for b in in_tree:
            for k, c in enumerate(_CINERT_TO_I9):
                self._W[k, 10 * b + c] = 1.0

        # -- per-tick buffers ---------------------------------------------------------------
        self._com = np.zeros(3)
        self._com_vel = np.zeros(3)
        self._angmom = np.zeros(3)
        self._I9 = np.zeros(9)
        self._inertia = self._I9.reshape(3, 3)
        self._A = np.zeros((6, m.nv))
        self.contacts = Contacts(self.feet)
        # read once: comparing the pybind enum costs about 1 us per tick
        self._elliptic = bool(m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC)

        # after_step cache
        self._cache_key: list[float] | None = None
        self._cache_force: list[float] = [0.0] * nf
        self._cache_foot_cop: list[tuple[float, float]] = [(np.nan, np.nan)] * nf
        self._cache_total = 0.0
        self._cache_cop: tuple[float, float] = (0.0, 0.0)

    # ------------------------------------------------------------------------------------
    @staticmethod
    def _find_floor(m: mujoco.MjModel, floor: str | None) -> int:
        planes = [
            g
            for g in range(m.ngeom)
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and m.geom_bodyid[g] == 0
        ]
        names = [m.geom(g).name for g in planes]
        if floor is not None:
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, floor)
            if gid not in planes:
                raise ModelError(
                    f"floor: {floor!r} is not a plane geom of the world body, planes are {names}"
                )
            return int(gid)
        if len(planes) == 1:
            return planes[0]
        named = [g for g, n in zip(planes, names, strict=True) if n in ("floor", "ground")]
        if len(named) == 1:
            return named[0]
        raise ModelError(
            f"floor: expected one plane geom in the world body (or one named "
            f"'floor'/'ground'), got {names}; pass floor=<name>"
        )

    def _key(self, data: mujoco.MjData) -> list[float]:
        """Identify a state: time and base position (unchanged by ``mj_step1``)."""
        a = self._free_qpos
        key: list[float] = data.qpos[a : a + 3].tolist()
        key.append(data.time)
        return key

    def reset(self) -> None:
        """Forget the cached contact forces (call after resetting or editing ``data``)."""
        self._cache_key = None

    # ------------------------------------------------------------------------------------
    def update(self, data: mujoco.MjData) -> None:
        """Fill the preallocated buffers (no state object): the fast part of :meth:`extract`.

        Valid after ``mj_forward`` or ``mj_step1``. Afterwards :attr:`com`, :attr:`com_vel`,
        :attr:`angular_momentum`, :attr:`inertia` and :attr:`contacts` hold this tick's values
        (views, overwritten at the next call), and :meth:`support_points` the polygon.
        """
        m = self.model
        mujoco.mj_subtreeVel(m, data)
        r = self.root
        self._com[:] = data.subtree_com[r]
        self._com_vel[:] = data.subtree_linvel[r]
        self._angmom[:] = data.subtree_angmom[r]
        np.dot(self._W, data.cinert.ravel(), out=self._I9)

        self._read_contacts(data)
        ct = self.contacts
        # sole corners in the world: R_f @ corner + p_f for every foot at once
        data.xmat.take(self.foot_bodies, axis=0, out=self._foot_rot9, mode="clip")
        data.xpos.take(self.foot_bodies, axis=0, out=self._foot_pos, mode="clip")
        np.matmul(self._corners_t, self._foot_rot_t, out=self._corner_buf)
        self._corner_buf += self._foot_pos_b

        # COP
        if self._cache_key is not None and self._cache_key == self._key(data):
            ct.source = "after_step"
            ct.normal_force[:] = self._cache_force
            ct.foot_cop[:] = self._cache_foot_cop
            ct.total_normal_force = self._cache_total
            ct.cop = np.array(self._cache_cop) if self._cache_total >= self.cop_min_force else None
        else:
            ct.normal_force[:] = np.nan
            ct.foot_cop[:] = np.nan
            ct.cop = self._wrench_cop(data)
            ct.source = "constraint_wrench" if ct.cop is not None else "none"

    def _read_contacts(self, data: mujoco.MjData) -> None:
        """Fill :attr:`contacts` (touching feet, contact points) from ``data.contact``."""
        ct = self.contacts
        nf = len(self.feet)
        touching = [False] * nf
        rows: list[int] = []
        feet_of: list[int] = []
        ncon = data.ncon
        if ncon:
            # a Python loop over the few contacts costs less than numpy's per-call overhead
            con = data.contact
            floor, gfoot, tol = self.floor_geom, self._geom_foot, self.contact_tol
            dist = con.dist.tolist()
            for i, (g1, g2) in enumerate(con.geom.tolist()):
                if g1 == floor:
                    f = gfoot[g2]
                elif g2 == floor:
                    f = gfoot[g1]
                else:
                    continue
                if f >= 0 and dist[i] <= tol:
                    touching[f] = True
                    rows.append(i)
                    feet_of.append(f)
            if len(rows) == ncon:
                ct.points = con.pos.copy()  # a strided view into the contact structs
            else:
                ct.points = con.pos[rows] if rows else np.zeros((0, 3))
        else:
            ct.points = np.zeros((0, 3))
        ct.point_foot = np.array(feet_of, dtype=np.intp)
        ct.touching = np.array(touching, dtype=bool)
        ct.airborne = not rows

    def touching(self, data: mujoco.MjData) -> np.ndarray:
        """(n_feet,) bool: which feet touch the floor now (``data.contact``, no state built).

        The cheap part of :meth:`update` for a controller that needs only the contacts (e.g.
        touchdown detection); :attr:`contacts` is updated too.
        """
        self._read_contacts(data)
        return self.contacts.touching

    def _wrench_cop(self, data: mujoco.MjData) -> np.ndarray | None:
        """COP of the net constraint wrench on the floating base (see the module docstring)."""
        f = data.qfrc_constraint[self._free_dof : self._free_dof + 6]
        f0, f1, fz = f[:3].tolist()
        self.contacts.total_normal_force = fz
        if fz < self.cop_min_force:
            return None
        ox, oy, oz = data.xpos[self.root].tolist()
        # world torque about the base origin
        tx, ty, _ = (data.xmat[self.root].reshape(3, 3) @ f[3:6]).tolist()
        nx, ny, _ = self.ground_normal.tolist()
        if nx or ny:  # tilted floor: the point of the plane where the moment is along n
            torque = data.xmat[self.root].reshape(3, 3) @ f[3:6]
            return _plane_cop(np.array([ox, oy, oz]), np.array(f[:3]), torque,
                              self.ground_point, self.ground_normal)  # fmt: skip
        dz = oz - float(self.ground_point[2])
        return np.array([ox - (ty + dz * f0) / fz, oy + (tx - dz * f1) / fz])

    def after_step(self, data: mujoco.MjData) -> None:
        """Cache this step's foot-floor normal forces and COP for the next tick's extraction.

        Call right after ``mj_step2`` (or ``mj_step``, or ``mj_forward``): then ``data.contact``
        and ``data.efc_force`` belong to the same step. The normal force of a contact is the
        one ``mj_contactForce`` reports (elliptic cone: the first row; pyramidal: the sum of
        the pyramid edge forces); the cone type is read when the extractor is built.
        """
        nf = len(self.feet)
        force = [0.0] * nf
        mx = [0.0] * nf
        my = [0.0] * nf
        ncon = data.ncon
        if ncon:
            con = data.contact
            floor, gfoot = self.floor_geom, self._geom_foot
            adr = con.efc_address.tolist()
            pos = con.pos.tolist()
            dims = None if self._elliptic else con.dim.tolist()
            efc = data.efc_force.tolist()
            for i, (g1, g2) in enumerate(con.geom.tolist()):
                if g1 == floor:
                    f = gfoot[g2]
                elif g2 == floor:
                    f = gfoot[g1]
                else:
                    continue
                a = adr[i]
                if f < 0 or a < 0:
                    continue
                if dims is None or dims[i] == 1:
                    fn = efc[a]
                else:
                    fn = sum(efc[a : a + 2 * (dims[i] - 1)])
                force[f] += fn
                mx[f] += fn * pos[i][0]
                my[f] += fn * pos[i][1]
        self._cache_force = force
        self._cache_foot_cop = [
            (mx[f] / force[f], my[f] / force[f]) if force[f] > 0.0 else (np.nan, np.nan)
            for f in range(nf)
        ]
        total = sum(force)
        self._cache_total = total
        if total > 0.0:
            self._cache_cop = (sum(mx) / total, sum(my) / total)
        self._cache_key = self._key(data)

    # ------------------------------------------------------------------------------------
    def support_points(self) -> np.ndarray:
        """(4 n, 2) ground vertices [m] of the support of the last :meth:`update`.

        The sole corners of the touching feet (all feet when airborne), projected on the floor.
        """
        ct = self.contacts
        key = None if ct.airborne else ct.touching.tobytes()
        idx = self._support_idx.get(key)
        if idx is None:
            sel = self._all_feet if key is None else ct.touching
            flat = np.arange(self._corner_buf.size).reshape(self._corner_buf.shape)
            idx = self._support_idx[key] = flat[sel][:, :, :2].ravel()
        return self._corner_buf.take(idx).reshape(-1, 2)

    def foot_corners(self) -> np.ndarray:
        """(n_feet, 4, 3) world sole corners [m] of every foot (view, overwritten per tick)."""
        return self._corner_buf

    @property
    def com(self) -> np.ndarray:
        """(3,) COM [m] of the last update (view)."""
        return self._com

    @property
    def com_vel(self) -> np.ndarray:
        """(3,) COM velocity [m/s] of the last update (view)."""
        return self._com_vel

    @property
    def angular_momentum(self) -> np.ndarray:
        """(3,) angular momentum about the COM [kg m^2/s] of the last update (view)."""
        return self._angmom

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) centroidal composite-rigid-body inertia [kg m^2] of the last update (view)."""
        return self._inertia

    def extract(self, data: mujoco.MjData) -> CentroidalState:
        """Extract the centroidal state now (valid after ``mj_forward`` or ``mj_step1``).

        Args:
            data: The simulation state.

        Returns:
            A new, independent :class:`estimators.CentroidalState`; :attr:`contacts` tells which
            feet touch, the contact points and the forces behind its COP.

        Raises:
            InvalidState: the state does not validate (e.g. COM below the floor).

        """
        self.update(data)
        return self.state(float(data.time))

    def state(self, time: float = 0.0) -> CentroidalState:
        """Build the :class:`estimators.CentroidalState` of the last :meth:`update`.

        Args:
            time: Simulation time of that update in [s].

        Returns:
            A new, independent state (the arrays are copies).

        Raises:
            InvalidState: the state does not validate (e.g. COM below the floor).

        """
        cop = self.contacts.cop
        return CentroidalState.trusted(
            mass=self.mass,
            com=self._com.copy(),
            com_vel=self._com_vel.copy(),
            angular_momentum=self._angmom.copy(),
            inertia=self._inertia.copy(),
            support_polygon=self.support_points(),
            cop=None if cop is None else cop.copy(),
            gravity=self.gravity,
            ground_point=self._ground_point_ro,
            ground_normal=self._ground_normal_ro,
            time=time,
        )

    def centroidal_momentum_matrix(self, data: mujoco.MjData) -> np.ndarray:
        """Centroidal momentum matrix ``A = [m J_com; H_ang]`` (6, nv), ``A qvel = (m v, H_C)``.

        Valid after ``mj_forward`` or ``mj_step1`` (positions only). The returned array is
        preallocated and overwritten at the next call: copy it to keep it.
        """
        A = self._A
        mujoco.mj_jacSubtreeCom(self.model, data, A[:3], self.root)
        A[:3] *= self.mass
        mujoco.mj_angmomMat(self.model, data, A[3:], self.root)
        return A


def _plane_cop(
    o: np.ndarray, force: np.ndarray, torque: np.ndarray, p0: np.ndarray, n: np.ndarray
) -> np.ndarray | None:
    """(x, y) of the COP on a tilted plane: the point p of the plane where ``tau_p`` is along n.

    ``tau_p = tau_o - (p - o) x F``; with ``p = o + r``, ``n x tau_p = 0`` and ``n . (p - p0) =
    0`` are three independent equations for r when ``n . F != 0`` (least squares, rank 3).
    On a level floor it is the formula of ``_wrench_cop``.
    """
    def cross_matrix(v: np.ndarray) -> np.ndarray:
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])

    Nx = cross_matrix(n)
    # n x (r x F) = n x tau_o with r x F = -[F]x r; and n . r = n . (p0 - o)
    A = np.vstack([-Nx @ cross_matrix(force), n[None, :]])
    b = np.r_[Nx @ torque, n @ (p0 - o)]
    r, *_ = np.linalg.lstsq(A, b, rcond=None)
    return (o + r)[:2]
