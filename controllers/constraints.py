r"""QP constraints: each writes its block of rows (or bounds) into :class:`~controllers.qp.QPData`.

Variables ``x = [qdd (nv), f (24)]`` (forces at the 4 sole corners of each foot, world frame).
Torques are eliminated through the actuated rows of the dynamics,
``tau = M_a qdd + h_a - J_{c,a}^T f``.

Row layout (fixed for the life of a controller, so that persistent solvers keep their
workspace):

==================  ==========================================================================
rows                constraint
==================  ==========================================================================
``dyn`` (6)         floating-base dynamics ``M_u qdd - J_{c,u}^T f = -h_u`` (equality)
``foot`` (12)       no-slip of each stance foot, ``J qdd = -Jdot qd - k_d J qd`` (6D equality
                    per foot; a swing foot's rows are left free; with legs of fewer than six
                    joints the independent combinations only, see :class:`ContactNoSlip`)
``tau`` (na)        torque limits ``tau_min - h_a <= M_a qdd - J_{c,a}^T f <= tau_max - h_a``
``fric`` (8 k)      inscribed friction pyramid, ``k`` facets per corner about the floor's
                    normal (constant for one floor plane, written once)
==================  ==========================================================================

Bounds: joint-position limits as acceleration bounds (stop each joint at its limit within a
horizon), the upper-body hold (``lb = ub``), unilateral normal forces, zero forces on a swing
foot.

Single support: the full problem is still written (same rows, same code), but the solver is
handed the sub-problem :attr:`ProblemLayout.reduced` selects (``QPData.select``): without the
swing foot's 12 force variables (fixed at zero), its 6 free no-slip rows and its 4 k friction
rows (``0 <= 0`` at zero force): n 60 -> 48, m 80 -> 58 on atlas, the same optimum.
"""

from __future__ import annotations

import math

import numpy as np

from .qp import INF, QPData
from .quantities import Quantities, RobotLayout

__all__ = [
    "ContactNoSlip",
    "FloatingBaseDynamics",
    "ForceBounds",
    "FrictionCone",
    "JointLimitBounds",
    "ProblemLayout",
    "TorqueLimits",
]

N_CORNERS = 8  # 4 per foot, 2 feet
NF = 3 * N_CORNERS


def as_index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when ``idx`` is a contiguous increasing range (a view instead of a copy)."""
    idx = np.asarray(idx, dtype=np.intp)
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class ProblemLayout:
    """Variable and row indices of the controller's QP.

    Args:
        layout: The robot's :class:`~controllers.quantities.RobotLayout`.
        facets: Friction facets per corner.
    """

    def __init__(self, layout: RobotLayout, facets: int) -> None:
        nv = layout.nv
        self.nv = nv
        self.nf = NF
        self.n = nv + NF
        self.qdd = slice(0, nv)
        self.f = slice(nv, nv + NF)
        nu = len(layout.unact_dof)
        na = layout.na
        r = 0
        self.dyn = slice(r, r + nu)
        r += nu
        self.foot = (slice(r, r + 6), slice(r + 6, r + 12))
        r += 12
        self.tau = slice(r, r + na)
        r += na
        self.fric = slice(r, r + facets * N_CORNERS)
        r += facets * N_CORNERS
        self.m = r
        self.facets = facets
        # legs with fewer than 6 own joints: the two feet's 6D rows can be dependent
        self.rank_aware = bool(getattr(layout, "rank_aware", False))
        # single-support layouts: the swing foot's 12 force variables (fixed at zero) and its
        # 6 free no-slip rows and 4 k friction rows (0 <= 0 at f = 0) removed from the problem
        self.reduced: dict[tuple[bool, bool], tuple[np.ndarray, np.ndarray]] = {}
        for foot in range(2):
            stance = (foot == 0, foot == 1)
            fs = self.force_index(foot)
            var = np.r_[np.arange(nv), np.arange(fs.start, fs.stop)].astype(np.intp)
            fric = self.fric.start + facets * 4 * foot + np.arange(facets * 4)
            rows = np.r_[
                np.arange(self.dyn.start, self.dyn.stop),
                np.arange(self.foot[foot].start, self.foot[foot].stop),
                np.arange(self.tau.start, self.tau.stop),
                fric,
            ].astype(np.intp)
            self.reduced[stance] = (var, rows)

    def force_index(self, foot: int) -> slice:
        """Slice of foot ``foot``'s 12 force variables in ``x``."""
        s = self.nv + 12 * foot
        return slice(s, s + 12)


class FloatingBaseDynamics:
    """Unactuated rows of ``M qdd + h = S^T tau + J_c^T f`` as equalities."""

    def __init__(self, pl: ProblemLayout, layout: RobotLayout) -> None:
        self.rows = pl.dyn
        self.dofs = as_index(layout.unact_dof)
        self.nv = pl.nv

    def write(self, qp: QPData, q: Quantities, JcT: np.ndarray) -> None:
        """Write the rows (``JcT``: (nv, 24) stacked corner Jacobians transposed)."""
        r, d, nv = self.rows, self.dofs, self.nv
        qp.A[r, :nv] = q.M[d]
        np.negative(JcT[d], out=qp.A[r, nv:])
        np.negative(q.h[d], out=qp.hi[r])
        qp.lo[r] = qp.hi[r]
        qp.eq[r] = True


class ContactNoSlip:
    r"""6D no-slip equality per stance foot with velocity damping (not per-corner rows).

    Per-corner rows would be 12 of rank 6 per foot: rank-deficient equalities break active-set
    solvers.

    Legs with fewer than six joints (:attr:`ProblemLayout.rank_aware`): each leg then leaves
    one or more directions of its foot's 6D motion uncontrolled (a wrench that loads none of
    its joints, e.g. a lateral force through the hip of a leg without ankle roll), and in double
    support the two feet's 12 rows can be dependent (both legs' uncontrolled wrenches act on
    the base along the same line: rank 11). An equality set that is rank-deficient, or whose
    right-hand side is inconsistent in the dependent direction by rounding, makes DAQP fail.
    There the double-support rows are replaced by their independent combinations, from an SVD
    of the stacked foot Jacobians (computed as the eigen-decomposition of ``J J^T``):

    .. math::

        [J_L; J_R]_{:,\mathrm{feet}} = U \Sigma V^T, \qquad
        U_k^T [J_L; J_R]\, \ddot q = U_k^T b, \qquad
        k = \#\{\sigma_i > \epsilon\, \sigma_1\},

    (the directions the legs and the base do control; the rest are left to the contact), the
    remaining ``12 - k`` rows left free. Single support keeps its 6 rows (the floating base
    makes them independent). Models whose legs have six joints or more take the plain path.

    Args:
        pl: Problem layout.
        damping: ``k_d`` of ``J qdd = -Jdot qd - k_d J qd`` [1/s].
        rank_tol: ``epsilon``, relative singular-value threshold of a kept direction.

    Attributes:
        rank: Number of no-slip rows imposed by the last :meth:`write` (12 in double support
            when the rows are independent, 6 in single support).
    """

    def __init__(self, pl: ProblemLayout, damping: float, rank_tol: float = 1e-3) -> None:
        self.rows = pl.foot
        self.nv = pl.nv
        self.damping = float(damping)
        self.rank_aware = bool(getattr(pl, "rank_aware", False))
        self.rank_tol = float(rank_tol)
        self.rank = 12
        # ProblemLayout puts the two feet's 6 rows next to each other (written as one block)
        self._rhs = np.zeros((2, 6))
        self._tmp = np.zeros((2, 6))
        self._eq: dict[tuple[bool, bool], np.ndarray] = {}  # (12,) equality flags per stance

    def write(self, qp: QPData, q: Quantities, stance: tuple[bool, bool]) -> None:
        """Rows of the stance feet as equalities, the others free."""
        nv = self.nv
        r0 = self.rows[0].start
        qp.A[r0 : r0 + 12, :nv] = q.J_foot.reshape(12, nv)  # rows of both feet are contiguous
        # -Jdot qd - k_d J qd, both feet at once (same operations as per foot)
        rhs = self._rhs
        np.negative(q.Jdqd_foot, out=rhs)
        np.multiply(self.damping, q.v_foot, out=self._tmp)
        rhs -= self._tmp
        rows = slice(r0, r0 + 12)
        flat = rhs.reshape(12)
        qp.lo[rows] = flat
        qp.hi[rows] = flat
        key = (bool(stance[0]), bool(stance[1]))
        eq = self._eq.get(key)
        if eq is None:
            eq = self._eq[key] = np.repeat(np.array(key), 6)
        qp.eq[rows] = eq
        for i, r in enumerate(self.rows):
            if not key[i]:
                qp.lo[r] = -INF
                qp.hi[r] = INF
        self.rank = 6 * (int(key[0]) + int(key[1]))
        if self.rank_aware and key[0] and key[1]:
            self._independent_rows(qp, r0)

    def _independent_rows(self, qp: QPData, r0: int) -> None:
        """Replace the 12 double-support rows by their ``k`` independent combinations."""
        nv = self.nv
        A = qp.A[r0 : r0 + 12, :nv]  # view
        # left singular vectors = eigenvectors of the Gram matrix (the columns of dofs that
        # move no foot are zero); eigh of 12 x 12 costs about 2/3 of the SVD
        lam, V = np.linalg.eigh(A @ A.T)  # ascending, lam = sigma^2
        keep = lam > self.rank_tol * self.rank_tol * lam[-1]
        k = int(np.count_nonzero(keep))
        T = V[:, keep].T  # (k, 12)
        rhs = T @ qp.lo[r0 : r0 + 12]
        A[:k] = T @ A
        A[k:] = 0.0
        qp.lo[r0 : r0 + k] = rhs
        qp.hi[r0 : r0 + k] = rhs
        qp.eq[r0 : r0 + k] = True
        qp.lo[r0 + k : r0 + 12] = -INF
        qp.hi[r0 + k : r0 + 12] = INF
        qp.eq[r0 + k : r0 + 12] = False
        self.rank = k


class TorqueLimits:
    """Actuated rows: ``tau_min - h_a <= M_a qdd - J_{c,a}^T f <= tau_max - h_a``."""

    def __init__(self, pl: ProblemLayout, layout: RobotLayout) -> None:
        self.rows = pl.tau
        self.dofs = as_index(layout.act_dof)
        self.nv = pl.nv
        self.tau_min = np.where(np.isfinite(layout.tau_min), layout.tau_min, -INF)
        self.tau_max = np.where(np.isfinite(layout.tau_max), layout.tau_max, INF)

    def write(
        self, qp: QPData, q: Quantities, JcT: np.ndarray, *, enforce: bool = True,
        scale: float = 1.0,
    ) -> None:  # fmt: skip
        """Write the rows; ``enforce=False`` leaves them free (relaxed problem).

        Args:
            qp: QP data.
            q: This tick's quantities.
            JcT: (nv, 24) stacked corner Jacobians, transposed.
            enforce: Impose the limits (False: rows kept, bounds infinite).
            scale: Multiplies the limits; a negative value swaps them (absurd limits
                ``tau_min > tau_max``: the test hook's infeasible QP).
        """
        r, d, nv = self.rows, self.dofs, self.nv
        qp.A[r, :nv] = q.M[d]
        np.negative(JcT[d], out=qp.A[r, nv:])
        if enforce:
            h_a = q.h[d]
            # scale 1 (every tick but the test hook's): 1.0 * x == x, no temporary
            t_lo = self.tau_min if scale == 1.0 else scale * self.tau_min
            t_hi = self.tau_max if scale == 1.0 else scale * self.tau_max
            np.subtract(t_lo, h_a, out=qp.lo[r])
            np.subtract(t_hi, h_a, out=qp.hi[r])
        else:
            qp.lo[r] = -INF
            qp.hi[r] = INF
        qp.eq[r] = False


class FrictionCone:
    """Inscribed linear friction pyramid per corner, written once (one floor plane).

    Facet j (of k): ``cos(t_j) f . t1 + sin(t_j) f . t2 - mu cos(pi/k) f . n <= 0``,
    ``t_j = 2 pi j/k``: a polygon inscribed in the friction circle (conservative) about the
    contact normal n, the floor's (``(0, 0, 1)`` on level ground: ``f . t1 = f_x``,
    ``f . t2 = f_y``); ``f_z >= 0`` is a bound (with k >= 3 facets the pyramid itself
    already keeps ``f . n >= 0``). On a tilted floor ``t1`` is the level tangent
    ``e_x`` projected into the plane, ``t2 = n x t1``.
    """

    def __init__(
        self, pl: ProblemLayout, mu: float, facets: int, normal: np.ndarray | None = None
    ) -> None:
        self.rows = pl.fric
        self.nv = pl.nv
        self.mu = float(mu)
        self.facets = int(facets)
        n = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        if abs(n[0]) + abs(n[1]) == 0.0:
            self.basis = np.eye(3)  # level floor: the rows as always (bit for bit)
        else:  # t1: the horizontal x axis turned into the plane, t2 = n x t1
            t1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
            t1 /= np.linalg.norm(t1)
            self.basis = np.column_stack([t1, np.cross(n, t1), n])

    def write(self, qp: QPData) -> None:
        """Write the constant rows."""
        k, nv = self.facets, self.nv
        r0 = self.rows.start
        qp.A[self.rows] = 0.0
        mu_in = self.mu * math.cos(math.pi / k)
        tilted = self.basis[2, 2] != 1.0
        for c in range(N_CORNERS):
            col = nv + 3 * c
            for j in range(k):
                t = 2.0 * math.pi * j / k
                row = r0 + c * k + j
                if tilted:  # the facet's normal in the contact frame, to world components
                    qp.A[row, col : col + 3] = self.basis @ [math.cos(t), math.sin(t), -mu_in]
                    continue
                qp.A[row, col] = math.cos(t)
                qp.A[row, col + 1] = math.sin(t)
                qp.A[row, col + 2] = -mu_in
        qp.lo[self.rows] = -INF
        qp.hi[self.rows] = 0.0
        qp.eq[self.rows] = False


class ForceBounds:
    """Unilateral normal forces on stance corners, zero forces on the others.

    The 24 bounds depend only on the stance and the two force limits: the four stance
    patterns are built once per ``(fz_min, fz_max)`` and copied in (three block copies).
    """

    def __init__(self, pl: ProblemLayout) -> None:
        self.pl = pl
        self._limits: tuple[float, float] | None = None
        # (lb, ub, beq) over the force variables, per stance pattern
        self._table: dict[tuple[bool, bool], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _pattern(
        self, stance: tuple[bool, bool], fz_min: float, fz_max: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nv = self.pl.nv
        lb = np.zeros(NF)
        ub = np.zeros(NF)
        beq = np.zeros(NF, dtype=bool)
        for i in range(2):
            s = self.pl.force_index(i)
            s = slice(s.start - nv, s.stop - nv)
            if stance[i]:
                lb[s] = -INF
                ub[s] = INF
                lb[s.start + 2 : s.stop : 3] = fz_min
                ub[s.start + 2 : s.stop : 3] = fz_max
                beq[s] = False
            else:
                lb[s] = 0.0
                ub[s] = 0.0
                beq[s] = True
        return lb, ub, beq

    def write(
        self, qp: QPData, stance: tuple[bool, bool], fz_min: float = 0.0, fz_max: float = INF
    ) -> None:
        """Bounds of the 24 force variables.

        Args:
            qp: QP data.
            stance: Which feet are in the contact set.
            fz_min: Least normal force per stance corner [N] (a small positive value keeps a
                stance foot pressed on the floor, so that it stays in contact).
            fz_max: Largest normal force per corner [N].
        """
        limits = (fz_min, fz_max)
        if limits != self._limits:
            self._table.clear()
            self._limits = limits
        key = (bool(stance[0]), bool(stance[1]))
        pat = self._table.get(key)
        if pat is None:
            pat = self._table[key] = self._pattern(key, fz_min, fz_max)
        f = self.pl.f
        qp.lb[f] = pat[0]
        qp.ub[f] = pat[1]
        qp.beq[f] = pat[2]


class JointLimitBounds:
    """Joint position limits as acceleration bounds, and the upper-body hold.

    With horizon ``T`` and margin ``d``, ``q + qd T + qdd T^2/2`` stays within
    ``[q_min + d, q_max - d]``: ``qdd <= 2 (q_max - d - q - qd T) / T^2`` and likewise below.
    The bounds always satisfy ``lo < hi`` (their gap is ``4 (q_max - q_min - 2 d) / T^2``).

    Args:
        layout: Robot layout (limited dofs, their ranges).
        horizon: ``T`` [s]. margin: ``d`` [rad].
    """

    def __init__(self, layout: RobotLayout, horizon: float, margin: float) -> None:
        self.dofs = layout.lim_dof
        self.qadr = layout.lim_qadr
        span = layout.lim_hi - layout.lim_lo
        d = np.minimum(margin, 0.25 * span)
        self.q_lo = layout.lim_lo + d
        self.q_hi = layout.lim_hi - d
        self.T = float(horizon)
        self.lo = np.zeros(len(self.dofs))
        self.hi = np.zeros(len(self.dofs))
        self._pred = np.zeros(len(self.dofs))
        self._vel = np.zeros(len(self.dofs))
        self._reset_qp: QPData | None = None  # the QP whose qdd bounds were last reset

    def write(
        self, qp: QPData, qpos: np.ndarray, qvel: np.ndarray, *, enforce: bool = True
    ) -> None:
        """Acceleration bounds of the limited dofs (free dofs unbounded)."""
        nv = len(qvel)
        # these bounds own the qdd part of lb/ub/beq: after one full reset of a QP, enforced
        # writes only overwrite the limited dofs (the others stay -INF/INF, not equalities)
        if qp is not self._reset_qp or not enforce:
            qp.lb[:nv] = -INF
            qp.ub[:nv] = INF
            qp.beq[:nv] = False
            self._reset_qp = qp
        if not enforce or len(self.dofs) == 0:
            return
        T = self.T
        pred, vel = self._pred, self._vel
        qpos.take(self.qadr, out=pred, mode="clip")
        qvel.take(self.dofs, out=vel, mode="clip")
        vel *= T
        pred += vel  # q + qd T
        k = 2.0 / (T * T)
        np.subtract(self.q_hi, pred, out=self.hi)
        self.hi *= k
        np.subtract(self.q_lo, pred, out=self.lo)
        self.lo *= k
        qp.lb.put(self.dofs, self.lo)
        qp.ub.put(self.dofs, self.hi)

