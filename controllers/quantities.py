"""What the QP needs from MuJoCo at one tick, read into preallocated arrays.

Valid after ``mj_step1`` (or ``mj_forward``): positions, velocities, ``qM`` and ``qfrc_bias``
are current. Per tick: one ``mj_fullM``; for each foot one 6D Jacobian at its sole centre
(``mj_jac``) and its time derivative (``mj_jacDot``); the corner Jacobians follow from the foot
Jacobian in one batched product ``J_corner = J_p - [r]x J_r`` (r the lever arm from the sole
centre to the corner); the pelvis and torso rotational Jacobians (``mj_jacBody``; the torso's
``mj_jacDot``; the pelvis is the free-joint body, whose world angular velocity is
``R w_local`` so that its ``Jdot qd = R (w x w) = 0``).

Sole frames: a foot body's frame need not have x forward and z up (URDF exports rotate it; a
sole plate may be tilted in it). Each sole has its own axes (forward, left, up), read from its
four points (:func:`models.loader.sole_axes`); :attr:`Quantities.foot_rot` is the rotation of
that sole frame (the foot body rotation times the sole axes), so headings, lateral spacing and
foot orientations read from it mean forward/left/up for every model. For the registry models
the sole axes are the foot frame's and nothing is multiplied.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from estimators.errors import ControllerError, ModelError
from models.loader import sole_axes

__all__ = ["FOOT_NAMES", "Quantities", "RobotLayout"]

FOOT_NAMES: tuple[str, str] = ("left", "right")


def _field(obj: object, name: str) -> object:
    if isinstance(obj, dict):
        return obj[name]
    return getattr(obj, name)


@dataclass(frozen=True, eq=False)
class RobotLayout:
    """Index bookkeeping of a model, computed once (no per-tick work).

    Attributes:
        nv: Velocity dimension.
        na: Number of actuated degrees of freedom (= nu, one torque motor per hinge).
        act_dof: (na,) dof index driven by each actuator.
        act_gear: (na,) actuator gear (ctrl = tau_dof / gear).
        tau_min, tau_max: (na,) dof-space torque limits [N m] (ctrlrange x gear, forcerange).
        unact_dof: Dof indices without an actuator (the floating base first, 6 of them).
        lim_dof, lim_qadr: Dofs of limited hinge/slide joints and their qpos addresses.
        lim_lo, lim_hi: (nlim,) joint limits [rad].
        foot_body: (2,) body ids of the left and right feet.
        foot_geoms: tuple of two frozensets of geom ids touching the floor.
        corners: (2, 4, 3) sole corners in the foot body frames [m].
        sole_centre: (2, 3) mean of each foot's sole corners, foot body frame [m].
        foot_length, foot_width: Sole size [m] (of the left foot) along its forward and left
            axes.
        pelvis, torso: Body ids.
        upper_dof: Dof indices of the back, neck and arm joints.
        mass: Total mass [kg]; gravity: (3,) [m/s^2].
        sole_axes: (2, 3, 3) forward, left, up axes (columns) of each sole in its foot body
            frame (identity when the foot frame is the sole frame).
        leg_dof: Per foot, the dofs between the feet's first common ancestor and the foot
            (the leg's own joints).
        foot_dof: Dofs that move either foot (free joint, shared joints such as a waist, legs).
        rank_aware: Some leg has fewer than 6 own dofs: its foot's 6D motion is not all
            controlled by the leg (the contact constraints must drop dependent rows).
    """

    nv: int
    na: int
    act_dof: np.ndarray
    act_gear: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    unact_dof: np.ndarray
    lim_dof: np.ndarray
    lim_qadr: np.ndarray
    lim_lo: np.ndarray
    lim_hi: np.ndarray
    foot_body: np.ndarray
    foot_geoms: tuple[frozenset[int], frozenset[int]]
    corners: np.ndarray
    sole_centre: np.ndarray
    foot_length: float
    foot_width: float
    pelvis: int
    torso: int
    upper_dof: np.ndarray
    mass: float
    gravity: np.ndarray
    sole_axes: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (2, 1, 1)))
    leg_dof: tuple[np.ndarray, np.ndarray] = field(
        default_factory=lambda: (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))
    )
    foot_dof: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    rank_aware: bool = False

    @classmethod
    def from_robot(cls, robot: object) -> RobotLayout:
        """Build the layout of ``robot`` (a ``models.Robot``).

        Raises:
            ControllerError: the model has no free-floating base at body 1, an actuator that is
                not a joint torque motor, a dof driven twice, or feet/bodies that do not exist.
        """
        m: mujoco.MjModel = robot.model  # type: ignore[attr-defined]
        info = robot.info  # type: ignore[attr-defined]
        if m.nbody < 2 or m.body_jntnum[1] < 1 or m.jnt_type[m.body_jntadr[1]] != 0:
            raise ControllerError("model: body 1 must be a floating base with a free joint")
        nv = int(m.nv)
        act_dof = np.zeros(m.nu, dtype=np.intp)
        gear = np.zeros(m.nu)
        tmin = np.full(m.nu, -np.inf)
        tmax = np.full(m.nu, np.inf)
        for a in range(m.nu):
            if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                raise ControllerError(
                    f"actuator {m.actuator(a).name!r}: expected a joint transmission, "
                    f"got {mujoco.mjtTrn(int(m.actuator_trntype[a])).name}"
                )
            if m.actuator_biastype[a] != 0 or m.actuator_gaintype[a] != 0:
                raise ControllerError(
                    f"actuator {m.actuator(a).name!r}: expected a torque motor (fixed gain, "
                    "no bias)"
                )
            j = int(m.actuator_trnid[a, 0])
            act_dof[a] = int(m.jnt_dofadr[j])
            g = float(m.actuator_gear[a, 0]) * float(m.actuator_gainprm[a, 0])
            if g == 0.0:
                raise ControllerError(f"actuator {m.actuator(a).name!r}: zero gear")
            gear[a] = g
            if m.actuator_ctrllimited[a]:
                lo, hi = sorted((m.actuator_ctrlrange[a, 0] * g, m.actuator_ctrlrange[a, 1] * g))
                tmin[a], tmax[a] = max(tmin[a], lo), min(tmax[a], hi)
            if m.actuator_forcelimited[a]:
                lo, hi = m.actuator_forcerange[a] * float(m.actuator_gear[a, 0])
                lo, hi = sorted((lo, hi))
                tmin[a], tmax[a] = max(tmin[a], lo), min(tmax[a], hi)
        if len(set(act_dof.tolist())) != len(act_dof):
            raise ControllerError("actuators: a dof is driven by more than one actuator")
        unact = np.array(sorted(set(range(nv)) - set(act_dof.tolist())), dtype=np.intp)

        lim_dof, lim_qadr, lim_lo, lim_hi = [], [], [], []
        for j in range(m.njnt):
            if m.jnt_type[j] in (2, 3) and m.jnt_limited[j]:
                lim_dof.append(int(m.jnt_dofadr[j]))
                lim_qadr.append(int(m.jnt_qposadr[j]))
                lim_lo.append(float(m.jnt_range[j, 0]))
                lim_hi.append(float(m.jnt_range[j, 1]))

        feet = info.feet
        fb = np.zeros(2, dtype=np.intp)
        corners = np.zeros((2, 4, 3))
        geoms: list[frozenset[int]] = []
        for i, name in enumerate(FOOT_NAMES):
            if name not in feet:
                raise ControllerError(f"info.feet: expected feet {FOOT_NAMES}, got {tuple(feet)}")
            foot = feet[name]
            body = str(_field(foot, "body"))
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            if bid < 0:
                raise ControllerError(f"feet[{name!r}].body: no body named {body!r}")
            fb[i] = bid
            corners[i] = np.asarray(_field(foot, "sole_corners"), dtype=float).reshape(4, 3)
            ids = set()
            for g in _field(foot, "geoms"):  # type: ignore[attr-defined]
                gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, str(g))
                if gid < 0:
                    raise ControllerError(f"feet[{name!r}].geoms: no geom named {g!r}")
                ids.add(gid)
            geoms.append(frozenset(ids))
        try:
            axes = np.stack([sole_axes(corners[i]) for i in range(2)])
        except ModelError as exc:
            raise ControllerError(f"info.feet: {exc}") from None
        c0 = corners[0] @ axes[0]  # left sole points in its sole frame
        length = float(np.ptp(c0[:, 0]))
        width = float(np.ptp(c0[:, 1]))
        leg_dof, foot_dof = _leg_dofs(m, fb)

        def body_id(attr: str) -> int:
            name = str(getattr(info, attr))
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            if bid < 0:
                raise ControllerError(f"info.{attr}: no body named {name!r}")
            return int(bid)

        upper = []
        for jn in getattr(info, "upper_body_joints", ()):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, str(jn))
            if jid < 0:
                raise ControllerError(f"info.upper_body_joints: no joint named {jn!r}")
            upper.append(int(m.jnt_dofadr[jid]))

        return cls(
            nv=nv,
            na=int(m.nu),
            act_dof=act_dof,
            act_gear=gear,
            tau_min=tmin,
            tau_max=tmax,
            unact_dof=unact,
            lim_dof=np.array(lim_dof, dtype=np.intp),
            lim_qadr=np.array(lim_qadr, dtype=np.intp),
            lim_lo=np.array(lim_lo),
            lim_hi=np.array(lim_hi),
            foot_body=fb,
            foot_geoms=(geoms[0], geoms[1]),
            corners=corners,
            sole_centre=corners.mean(axis=1),
            foot_length=length,
            foot_width=width,
            pelvis=body_id("pelvis_body"),
            torso=body_id("torso_body"),
            upper_dof=np.array(sorted(upper), dtype=np.intp),
            mass=float(m.body_subtreemass[1]),
            gravity=np.array(m.opt.gravity, dtype=float),
            sole_axes=axes,
            leg_dof=leg_dof,
            foot_dof=foot_dof,
            rank_aware=any(len(d) < 6 for d in leg_dof),
        )


def _leg_dofs(
    m: mujoco.MjModel, feet: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """Each leg's own dofs (below the feet's first common ancestor) and all dofs moving a foot."""
    paths = []
    for b in feet.tolist():
        path = []
        while b > 0:
            path.append(b)
            b = int(m.body_parentid[b])
        paths.append(path)
    shared = set(paths[0]) & set(paths[1])

    def dofs(bodies: list[int]) -> np.ndarray:
        out = [
            d
            for b in bodies
            for d in range(int(m.body_dofadr[b]), int(m.body_dofadr[b]) + int(m.body_dofnum[b]))
        ]
        return np.array(sorted(out), dtype=np.intp)

    own = tuple(dofs([b for b in p if b not in shared]) for p in paths)
    return (own[0], own[1]), dofs(sorted(set(paths[0]) | set(paths[1])))


class Quantities:
    """Preallocated per-tick MuJoCo quantities for the QP.

    Attributes (overwritten by :meth:`update`):
        M: (nv, nv) joint-space inertia.
        h: (nv,) bias ``qfrc_bias - qfrc_passive``.
        J_foot: (2, 6, nv) [translational; rotational] Jacobian at each sole centre.
        Jdqd_foot: (2, 6) ``Jdot qd`` at each sole centre.
        v_foot: (2, 6) sole-centre linear and angular velocity ``J qd``.
        sole_pos: (2, 3) world sole centres; foot_rot: (2, 3, 3) sole-frame rotations
            (columns: the soles' forward, left and up axes in the world; the foot body
            rotations when the sole axes are the foot frame's).
        corner_pos: (2, 4, 3) world sole corners; Jc: (2, 4, 3, nv) corner Jacobians.
        J_pelvis_r, J_torso_r: (3, nv) rotational Jacobians; Jdqd_torso_r: (3,).
        w_pelvis, w_torso: (3,) world angular velocities.
    """

    def __init__(self, model: mujoco.MjModel, layout: RobotLayout) -> None:
        self.model = model
        self.layout = layout
        nv = layout.nv
        self.M = np.zeros((nv, nv))
        self.h = np.zeros(nv)
        # J and Jdot of the feet in one array, J qd and Jdot qd in another: one product per tick
        self._JJ = np.zeros((2, 2, 6, nv))
        self.J_foot, self.Jdot_foot = self._JJ[0], self._JJ[1]
        self._JJqd = np.zeros((2, 2, 6))
        self.v_foot, self.Jdqd_foot = self._JJqd[0], self._JJqd[1]
        self.sole_pos = np.zeros((2, 3))
        self.foot_rot = np.zeros((2, 3, 3))
        self.corner_pos = np.zeros((2, 4, 3))
        self.lever = np.zeros((2, 4, 3))
        self.Jc = np.zeros((2, 4, 3, nv))
        # likewise the pelvis and torso Jacobians and the torso's Jdot, and their products with qd
        self._rot3 = np.zeros((3, 6, nv))
        self.J_pelvis, self.J_torso, self.Jdot_torso = self._rot3[0], self._rot3[1], self._rot3[2]
        self._rot3_r = self._rot3[:, 3:]  # the rotational rows (3, 3, nv)
        self._rot3_qd = np.zeros((3, 3))
        self.w_pelvis, self.w_torso, self.Jdqd_torso_r = self._rot3_qd
        self.R_pelvis = np.zeros((3, 3))
        self.R_torso = np.zeros((3, 3))
        self._tmp = np.zeros((2, 4, 3, nv))
        self._skew = np.zeros((2, 4, 3, 3))
        self._fb = np.asarray(layout.foot_body, dtype=np.intp)
        self._fbi = [int(b) for b in layout.foot_body]
        S = np.asarray(layout.sole_axes, dtype=float)  # (2, 3, 3)
        # sole frames other than the foot frames: foot_rot = R_body S; centre and lever arms are
        # then kept in the sole frames (R_body S S^T c = R_body c)
        self._sole_axes = S if not np.array_equal(S, np.tile(np.eye(3), (2, 1, 1))) else None
        self._body_rot = np.zeros((2, 3, 3))
        self._body_rot9 = self._body_rot.reshape(2, 9)
        centre = layout.sole_centre
        rel = layout.corners - layout.sole_centre[:, None, :]  # (2, 4, 3)
        if self._sole_axes is not None:
            centre = np.einsum("fji,fj->fi", S, centre)  # S^T c
            rel = np.einsum("fkj,fji->fki", rel, S)  # (S^T r)^T
        self._sole_col = np.ascontiguousarray(centre[:, :, None])  # (2, 3, 1)
        self._sole_tmp = np.zeros((2, 3, 1))
        self._corner_rel = np.ascontiguousarray(rel)  # (2, 4, 3), sole frames
        # skew matrices [r]x of the 8 lever arms written with one put: entry (a, b) of corner
        # k is sign * r_k[comp] ([r]x = [[0, -z, y], [z, 0, -x], [-y, x, 0]])
        pos, src, sgn = [], [], []
        entries = ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0),
                   (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0))  # fmt: skip
        for k in range(8):
            for a, b, comp, sign in entries:
                pos.append(9 * k + 3 * a + b)
                src.append(3 * k + comp)
                sgn.append(sign)
        self._skew_pos = np.array(pos, dtype=np.intp)
        self._skew_src = np.array(src, dtype=np.intp)
        self._skew_sgn = np.array(sgn)
        self._skew_val = np.zeros(len(pos))
        # views made once (a slice or transpose per tick costs as much as the small op it feeds)
        self._foot_rot9 = self.foot_rot.reshape(2, 9)
        self._foot_rot_t = self.foot_rot.transpose(0, 2, 1)
        self._foot_pos = np.zeros((2, 3))
        self._sole_tmp0 = self._sole_tmp[:, :, 0]
        self._sole_b = self.sole_pos[:, None, :]
        self._jp_b = self.J_foot[:, None, :3, :]
        self._jr_b = self.J_foot[:, None, 3:, :]
        self._foot_views = [
            (self.J_foot[i, :3], self.J_foot[i, 3:], self.Jdot_foot[i, :3], self.Jdot_foot[i, 3:],
             self.sole_pos[i], self._fbi[i])
            for i in range(2)
        ]  # fmt: skip
        self._J_pelvis_r = self.J_pelvis[3:]
        self._J_torso_r = self.J_torso[3:]
        self._Jdot_torso_r = self.Jdot_torso[3:]

    def update(self, data: mujoco.MjData) -> None:
        """Read everything for this tick (after ``mj_step1`` or ``mj_forward``)."""
        m, lay = self.model, self.layout
        mujoco.mj_fullM(m, data, self.M)
        np.subtract(data.qfrc_bias, data.qfrc_passive, out=self.h)
        qd = data.qvel
        fb = self._fb
        if self._sole_axes is None:
            data.xmat.take(fb, axis=0, out=self._foot_rot9, mode="clip")
        else:
            data.xmat.take(fb, axis=0, out=self._body_rot9, mode="clip")
            np.matmul(self._body_rot, self._sole_axes, out=self.foot_rot)
        data.xpos.take(fb, axis=0, out=self._foot_pos, mode="clip")
        np.matmul(self.foot_rot, self._sole_col, out=self._sole_tmp)
        np.add(self._sole_tmp0, self._foot_pos, out=self.sole_pos)
        for jp, jr, jdp, jdr, pos, b in self._foot_views:
            mujoco.mj_jac(m, data, jp, jr, pos, b)
            mujoco.mj_jacDot(m, data, jdp, jdr, pos, b)
        np.matmul(self._JJ, qd, out=self._JJqd)  # v_foot = J qd, Jdqd_foot = Jdot qd
        # corners: world lever arms from the sole centres, J_c = J_p - [r]x J_r, both feet at once
        np.matmul(self._corner_rel, self._foot_rot_t, out=self.lever)
        np.add(self.lever, self._sole_b, out=self.corner_pos)
        S = self._skew
        val = self._skew_val
        self.lever.take(self._skew_src, out=val, mode="clip")
        val *= self._skew_sgn  # (-1) r == -r exactly
        S.put(self._skew_pos, val)
        np.matmul(S, self._jr_b, out=self._tmp)
        np.subtract(self._jp_b, self._tmp, out=self.Jc)
        pb, tb = lay.pelvis, lay.torso
        mujoco.mj_jacBody(m, data, None, self._J_pelvis_r, pb)
        self.R_pelvis[:] = data.xmat[pb].reshape(3, 3)
        mujoco.mj_jacBody(m, data, None, self._J_torso_r, tb)
        mujoco.mj_jacDot(m, data, None, self._Jdot_torso_r, data.xpos[tb], tb)
        self.R_torso[:] = data.xmat[tb].reshape(3, 3)
        # w_pelvis, w_torso and the torso's Jdot qd in one product
        np.matmul(self._rot3_r, qd, out=self._rot3_qd)
