r"""QP objectives as weighted least-squares rows, and their ``(H, c)``.

A task with weight ``w``, Jacobian ``J`` on the QP variables and desired value ``r`` costs
``w/2 ||J x - r||^2``, i.e. ``H = w J^T J`` and ``c = -w J^T r``. Each task writes its rows
``sqrt(w) J`` and ``sqrt(w) r`` into a block of one stacked matrix (:class:`TaskStack`); the
builder then forms ``H = J_s^T J_s`` and ``c = -J_s^T r_s`` for all tasks at once with one
matrix product (one BLAS call instead of one per task: the tick is dominated by per-call
overhead). Diagonal tasks (posture, regularisation) add to the diagonal directly.

Variables: ``x = [qdd (nv), f (24)]``, ``f`` the 3D forces at the four sole corners of the left
then the right foot (world frame).

The centroidal momentum rate is written on the contact forces: with the floating-base rows of
``M qdd + h = S^T tau + J_c^T f`` imposed as equalities, the whole-body Newton-Euler equations
give exactly

.. math::

    \dot l = \sum_i f_i + m g, \qquad \dot k_C = \sum_i (p_i - C) \times f_i,

the same quantity as ``A qdd + Adot qd`` (A the centroidal momentum matrix) without forming A
or differentiating it (``tests/test_controller.py`` checks the identity).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PostureTask", "TaskStack", "orientation_error"]


def orientation_error(R: np.ndarray, R_des: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking ``R`` to ``R_des`` [rad], shape (3,).

    The axis-angle vector of ``E = R_des R^T`` (exact angle), so that a PD ``kp e - kd w`` on
    the angular acceleration turns ``R`` towards ``R_des``.
    """
    return np.array(_orientation_error(R, R_des))


def _orientation_error(R: np.ndarray, R_des: np.ndarray) -> tuple[float, float, float]:
    """:func:`orientation_error` as three floats."""
    (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = (R_des @ R.T).tolist()
    vx = 0.5 * (e21 - e12)
    vy = 0.5 * (e02 - e20)
    vz = 0.5 * (e10 - e01)
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    if s < 1e-12:
        return vx, vy, vz
    cos = 0.5 * ((e00 + e11 + e22) - 1.0)
    k = math.atan2(s, cos) / s
    return k * vx, k * vy, k * vz


class TaskStack:
    """The stacked weighted least-squares rows of every non-diagonal task.

    Blocks (rows): ``linear`` 3 and ``angular`` 3 (centroidal momentum rate, force block),
    ``pelvis`` 3 and ``torso`` 3 (orientation, acceleration block), ``foot`` 6 per foot
    (swing or idle foot; zero rows for a stance foot), ``torque`` na (regularisation with
    ``tau = T x + h_a``).

    Args:
        nv: Velocity dimension.
        nf: Number of force variables (3 per corner).
        na: Number of actuated dofs.
        w_horizontal, w_vertical, w_angular: Momentum-rate weights.
        w_pelvis, w_torso: Orientation weights.
        w_foot: Swing/idle foot weight.
        w_torque: Torque regularisation weight.
    """

    def __init__(
        self, nv: int, nf: int, na: int, *, w_horizontal: float, w_vertical: float,
        w_angular: float, w_pelvis: float, w_torso: float, w_foot: float, w_torque: float,
    ) -> None:  # fmt: skip
        self.nv, self.nf, self.na = nv, nf, na
        self.n = nv + nf
        r = 0
        self.blocks: dict[str, slice] = {}
        for name, k in (("linear", 3), ("angular", 3), ("pelvis", 3), ("torso", 3),
                        ("foot0", 6), ("foot1", 6), ("torque", na)):
            self.blocks[name] = slice(r, r + k)
            r += k
        self.rows = r
        self.J = np.zeros((r, self.n))
        self.r = np.zeros(r)
        self.sw_lin = np.sqrt(np.array([w_horizontal, w_horizontal, w_vertical]))
        self.sw_ang = math.sqrt(w_angular)
        self.sw_pelvis = math.sqrt(w_pelvis)
        self.sw_torso = math.sqrt(w_torso)
        self.sw_foot = math.sqrt(w_foot)
        self.sw_torque = math.sqrt(w_torque)
        # constant: linear momentum rate = sum of the corner forces (+ m g)
        lin = self.blocks["linear"]
        for c in range(nf // 3):
            for a in range(3):
                self.J[lin.start + a, nv + 3 * c + a] = self.sw_lin[a]
        # r x f = [ry fz - rz fy, rz fx - rx fz, rx fy - ry fx]: per corner c, six entries of
        # the (3, nf) block, each +-w times one lever component (written with one put)
        nc = nf // 3
        w = math.sqrt(w_angular)
        pos, src, sgn = [], [], []
        for c in range(nc):
            for row, col, comp, sign in ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0),
                                         (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0)):
                pos.append((self.blocks["angular"].start + row) * self.n + nv + 3 * c + col)
                src.append(3 * c + comp)
                sgn.append(sign * w)
        self._ang_pos = np.array(pos, dtype=np.intp)  # flat positions in J
        self._ang_src = np.array(src, dtype=np.intp)  # flat positions in lever (nc, 3)
        self._ang_w = np.array(sgn)  # +-w
        self._ang_val = np.zeros(len(pos))
        self._H = np.zeros((self.n, self.n))
        self._c = np.zeros(self.n)
        self._leg_cols: dict[int, np.ndarray] = {}  # per foot: its leg's dof columns
        self._foot_zero = [True, True]  # the foot blocks' rows are all zero (as built)
        self._r_mom = (self.r[self.blocks["linear"]], self.r[self.blocks["angular"]])
        self._orient = {
            name: (self.J[self.blocks[name], :nv], self.r[self.blocks[name]], sw)
            for name, sw in (("pelvis", self.sw_pelvis), ("torso", self.sw_torso))
        }

    # -- per-task row writers ---------------------------------------------------------------
    def momentum(
        self, lever: np.ndarray, ldot_des: np.ndarray, kdot_des: np.ndarray, mg: np.ndarray
    ) -> None:
        """Centroidal momentum rate: ``sum f + m g = ldot_des``, ``sum r x f = kdot_des``.

        Args:
            lever: (nc, 3) contact points minus the COM [m].
            ldot_des: (3,) desired linear momentum rate [N].
            kdot_des: (3,) desired angular momentum rate about the COM [N m].
            mg: (3,) weight vector m g [N] (pointing down).
        """
        w = self.sw_ang
        # r x f = [ry fz - rz fy, rz fx - rx fz, rx fy - ry fx]; (-w) r == -(w r) exactly
        val = self._ang_val
        lever.take(self._ang_src, out=val, mode="clip")
        val *= self._ang_w
        self.J.put(self._ang_pos, val)
        r_lin, r_ang = self._r_mom
        np.subtract(ldot_des, mg, out=r_lin)  # sw_lin * (ldot_des - mg), no temporaries
        r_lin *= self.sw_lin
        np.multiply(w, kdot_des, out=r_ang)

    def orientation(
        self, name: str, J_r: np.ndarray, Jdqd_r: np.ndarray, R: np.ndarray, R_des: np.ndarray,
        w: np.ndarray, kp: float, kd: float,
    ) -> None:  # fmt: skip
        """Body orientation: angular acceleration ``kp e(R, R_des) - kd w``.

        Args:
            name: Block name, ``"pelvis"`` or ``"torso"``.
            J_r: (3, nv) rotational Jacobian (world).
            Jdqd_r: (3,) its ``Jdot qd``.
            R: (3, 3) current rotation.
            R_des: (3, 3) desired rotation.
            w: (3,) world angular velocity [rad/s].
            kp: Stiffness [1/s^2].
            kd: Damping [1/s].
        """
        rows, rr, s = self._orient[name]  # (3, nv) view of J, (3,) view of r, sqrt(w)
        np.multiply(s, J_r, out=rows)
        # s (kp e - kd w - Jdot qd), per component on floats (same operations, same order)
        e = _orientation_error(R, R_des)
        (w0, w1, w2), (j0, j1, j2) = w.tolist(), Jdqd_r.tolist()
        rr[:] = (s * ((kp * e[0] - kd * w0) - j0), s * ((kp * e[1] - kd * w1) - j1),
                 s * ((kp * e[2] - kd * w2) - j2))  # fmt: skip

    def foot(self, i: int, J: np.ndarray | None, Jdqd: np.ndarray, a_des: np.ndarray) -> None:
        """6D foot acceleration ``J qdd + Jdot qd = a_des`` (``J=None``: no task, zero rows).

        A leg with fewer than six joints of its own (the columns of ``J`` past the floating
        base's six that are not zero) cannot move its foot in every direction; asking for all
        six would make the QP turn the whole robot to roll the foot. The task is then restricted
        to the directions the leg controls: ``U_k^T (J qdd + Jdot qd - a_des)``, ``U_k`` the
        left singular vectors of the leg's columns of ``J`` (``k`` = their rank), the other
        ``6 - k`` rows zero. Which columns are the leg's is read once per foot (the nonzero
        pattern of a body Jacobian is fixed by the kinematic tree).
        """
        b = self.blocks[f"foot{i}"]
        if J is None:
            if not self._foot_zero[i]:  # a stance foot's rows stay zero until it swings
                self.J[b] = 0.0
                self.r[b] = 0.0
                self._foot_zero[i] = True
            return
        self._foot_zero[i] = False
        cols = self._leg_cols.get(i)
        if cols is None:
            cols = self._leg_cols[i] = 6 + np.flatnonzero(np.any(J[:, 6:] != 0.0, axis=0))
        if len(cols) >= 6:
            np.multiply(self.sw_foot, J, out=self.J[b, : self.nv])
            self.r[b] = self.sw_foot * (a_des - Jdqd)
            return
        U, sv, _ = np.linalg.svd(J[:, cols], full_matrices=True)
        k = int(np.count_nonzero(sv > 1e-6 * sv[0])) if len(sv) else 0
        T = self.sw_foot * U[:, :k].T  # (k, 6)
        rows = self.J[b, : self.nv]
        rows[:k] = T @ J
        rows[k:] = 0.0
        self.r[b.start : b.start + k] = T @ (a_des - Jdqd)
        self.r[b.start + k : b.stop] = 0.0

    def torque(self, T: np.ndarray, h_a: np.ndarray, scale: float = 1.0) -> None:
        """Torque regularisation ``||T x + h_a||^2`` (``T``: (na, n) the torque rows)."""
        b = self.blocks["torque"]
        s = self.sw_torque * scale
        np.multiply(s, T, out=self.J[b])
        np.multiply(-s, h_a, out=self.r[b])

    # -- assembly ---------------------------------------------------------------------------
    def accumulate(self, H: np.ndarray, c: np.ndarray) -> None:
        """Set ``H = J^T J`` and ``c = -J^T r`` of all stacked rows (overwrites)."""
        np.dot(self.J.T, self.J, out=H)
        np.dot(self.J.T, self.r, out=c)
        np.negative(c, out=c)


def _as_index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when ``idx`` is a contiguous increasing range (views instead of copies)."""
    idx = np.asarray(idx, dtype=np.intp)
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class PostureTask:
    """Joint accelerations towards ``kp (q_ref - q) - kd qd`` (diagonal in ``H``).

    Args:
        dofs: Dof indices of the task (actuated dofs).
        qadr: qpos addresses of those dofs.
        weight: Task weight, scalar or one per dof.
        kp: Stiffness [1/s^2]. kd: Damping [1/s].
    """

    def __init__(
        self, dofs: np.ndarray, qadr: np.ndarray, weight: float | np.ndarray, kp: float,
        kd: float,
    ) -> None:  # fmt: skip
        dofs = np.asarray(dofs, dtype=np.intp)
        self.weight = np.broadcast_to(np.asarray(weight, dtype=float), dofs.shape).copy()
        self.dofs = _as_index(dofs)
        self.qadr = _as_index(qadr)
        self.kp, self.kd = float(kp), float(kd)
        self.q_ref = np.zeros(len(dofs))
        self.qdd_ref = np.zeros(len(dofs))

    def set_reference(self, qpos: np.ndarray) -> None:
        """Hold the joint angles of ``qpos`` (the full qpos vector)."""
        self.q_ref[:] = qpos[self.qadr]

    def reference_acceleration(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(k,) desired accelerations of the task dofs [rad/s^2] (a view, overwritten)."""
        np.subtract(self.q_ref, qpos[self.qadr], out=self.qdd_ref)
        self.qdd_ref *= self.kp
        self.qdd_ref -= self.kd * qvel[self.dofs]
        return self.qdd_ref

