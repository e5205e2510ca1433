r"""The controller's quadratic program: one data layout, one builder, one solve call.

.. math::

    \min_x \tfrac12 x^T H x + c^T x \quad\text{s.t.}\quad
    lo \le A x \le hi,\qquad lb \le x \le ub,

with equality rows where ``lo == hi`` (flagged in :attr:`QPData.eq`). Infinite bounds are stored
as ``±INF`` (1e30, the value DAQP and OSQP treat as infinity).

Why two-sided rows here and a ``qpsolvers.Problem`` only for the stateless path: the torque
limits and the friction facets are two-sided ``lo <= A x <= hi``; ``qpsolvers.Problem`` holds
one-sided ``G x <= h``, which doubles those rows, and the persistent solver objects (DAQP's
``Model``, OSQP's ``OSQP``, ProxQP's dense ``QP``) take two-sided rows natively. So
:meth:`QPData.to_problem` is the one place a ``qpsolvers.Problem`` is built (for the
``qpsolvers:<name>`` solvers and for inspection), and :class:`QPSolver.solve` is the one place
a problem is solved, dispatching on the solver *name*.

The persistent backends are created once per controller with the fixed dimensions and updated
each tick (values only; OSQP keeps one dense sparsity pattern so that ``update(Px=, Ax=)`` is
valid); their warm start is the previous tick's solution (DAQP: the previous active set).

Preconditioning for the first-order solvers (``osqp``, ``proxqp``; :class:`_Whitened`). The
cost spans eleven decades (weights 1e-6 to 1e5, forces in N next to accelerations): the
torques depend on directions the cost hardly sees (how the weight is shared between the feet
costs about 1e-5 per N^2 against 10 per N^2 on the momentum rate), so a first-order solver
whose termination test is met there answers far from the optimum (OSQP up to 15 % of the
peak torque on a stepping trial, ProxQP 19-30 false "infeasible"). Diagonal scalings
(forces in units of m g, Jacobi, row equilibration) did not help: OSQP already equilibrates.
What does is the change of variables DAQP itself makes, ``u = R x + R^{-T} c`` with
``H = R^T R`` (Cholesky):

.. math::

    \min_u \tfrac12 \|u\|^2 \quad\text{s.t.}\quad
    lo + M v \le M u \le hi + M v,\qquad M = \begin{bmatrix} A \\ I \end{bmatrix} R^{-1},
    \quad v = R^{-T} c,

``x = R^{-1} (u - v)``: an identity Hessian, every direction of ``x`` weighted as the cost
weights it, the simple bounds become rows of ``R^{-1}``. Same optimum, same tolerances
(OSQP eps 1e-5, ProxQP eps_abs 1e-6). ProxQP is made stricter, never looser: its
infeasibility certificate (``eps_primal_inf = eps_dual_inf = 1e-12`` instead of 1e-4: its
default declared feasible QPs infeasible) and a duality-gap test (``eps_duality_gap_abs =
eps_abs``) added to its residual tests (which alone accepted a wrong active set).
Measured on every QP of recorded stepping trials (``bench perf controller`` keeps
the table): OSQP, ProxQP and DAQP 0 failures, torques within 2e-4 of the peak of DAQP's
(``osqp-raw``/``proxqp-raw`` are the backends without it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from ctypes import c_int
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import numpy as np

from estimators.errors import ConfigError

__all__ = ["INF", "QPData", "QPResult", "QPSolver"]

INF = 1e30
# reductions without ndarray.any/sum's Python-level wrappers (called every tick)
_any = np.logical_or.reduce
_add = np.add.reduce


class QPResult(NamedTuple):
    """Outcome of one solve.

    Attributes:
        x: (n,) primal solution, or None when the solver failed.
        ok: True when a solution was found and is finite.
        status: Solver status string.
        solve_time: Wall time of the solver call [s].
    """

    x: np.ndarray | None
    ok: bool
    status: str
    solve_time: float


@dataclass(eq=False)
class QPData:
    """Preallocated QP arrays (overwritten in place every tick).

    Args:
        n: Number of variables.
        m: Number of constraint rows of ``A``.

    Attributes:
        H: (n, n) symmetric positive-definite cost. c: (n,) linear cost.
        A: (m, n) constraint rows; lo, hi: (m,) their bounds; eq: (m,) True for equality rows.
        lb, ub: (n,) simple bounds; beq: (n,) True where ``lb == ub`` is meant as equality.
        lower, upper: (n + m,) ``[lb; lo]`` and ``[ub; hi]``; lb, lo, ub, hi are views of
            them (write those in place, never rebind them), so that a solver taking the
            bounds in DAQP's layout (simple bounds first) reads them without a copy.
        sense_eq: (n + m,) ``[beq; eq]`` (beq, eq are its views).
        select: None (solve the whole problem) or ``(variables, rows)`` index arrays of the
            sub-problem to solve: the left-out variables must be fixed at zero by their bounds
            and the left-out rows satisfied at zero (then the sub-problem has the same
            optimum). Honoured by the ``daqp`` and ``daqp-cold`` solvers (the others solve the
            whole problem); the answer is always returned on all ``n`` variables.
    """

    n: int
    m: int

    def __post_init__(self) -> None:
        n, m = self.n, self.m
        self.H = np.zeros((n, n))
        self.c = np.zeros(n)
        self.A = np.zeros((m, n))
        # simple bounds first, then the rows, in one array each (DAQP's layout): the per-tick
        # copies into the solver's arrays and one of the two crossed-bound tests go
        self.lower = np.full(n + m, -INF)
        self.upper = np.full(n + m, INF)
        self.sense_eq = np.zeros(n + m, dtype=bool)
        self.lb, self.lo = self.lower[:n], self.lower[n:]
        self.ub, self.hi = self.upper[:n], self.upper[n:]
        self.beq, self.eq = self.sense_eq[:n], self.sense_eq[n:]
        self.select: tuple[np.ndarray, np.ndarray] | None = None

    def to_problem(self):
        """The same QP as a ``qpsolvers.Problem`` (``G x <= h``, ``A x = b``, ``lb <= x <= ub``).

        Infinite bounds are dropped (rows) or passed as ``±inf`` (boxes).

        Returns:
            A new ``qpsolvers.Problem`` (copies, independent of this object).
        """
        import qpsolvers

        big = 0.5 * INF
        eq = self.eq
        ineq = ~eq
        up = ineq & (self.hi < big)
        dn = ineq & (self.lo > -big)
        G = np.vstack([self.A[up], -self.A[dn]])
        h = np.concatenate([self.hi[up], -self.lo[dn]])
        lb = np.where(self.lb <= -big, -np.inf, self.lb)
        ub = np.where(self.ub >= big, np.inf, self.ub)
        return qpsolvers.Problem(
            P=self.H.copy(),
            q=self.c.copy(),
            G=G if len(h) else None,
            h=h if len(h) else None,
            A=self.A[eq].copy() if eq.any() else None,
            b=self.hi[eq].copy() if eq.any() else None,
            lb=lb,
            ub=ub,
        )

    def residuals(self, x: np.ndarray) -> tuple[float, float]:
        """Largest equality violation and largest inequality/bound violation of ``x``."""
        ax = self.A @ x
        eq_res = float(np.max(np.abs(ax[self.eq] - self.hi[self.eq]), initial=0.0))
        ineq = np.maximum(ax - self.hi, self.lo - ax)[~self.eq]
        box = np.maximum(x - self.ub, self.lb - x)
        return eq_res, float(max(np.max(ineq, initial=0.0), np.max(box, initial=0.0), 0.0))


class _Backend:
    name = ""

    def __init__(self, qp: QPData) -> None:
        self.qp = qp

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any warm start."""


class _DaqpArrays(_Backend):
    """Shared DAQP data layout: simple bounds first, then the rows; sense 5 = equality."""

    def __init__(self, qp: QPData) -> None:
        super().__init__(qp)
        import daqp

        self._daqp = daqp
        self.bu, self.bl = qp.upper, qp.lower  # of the QP being solved (set by _fill)
        self.sense = np.zeros(qp.n + qp.m, dtype=c_int)

    def _fill(self, qp: QPData) -> None:
        # QPData keeps [lb; lo] and [ub; hi] contiguous (DAQP's layout): the bounds are
        # passed as they are (bound here, not copied), only the sense is converted
        self.bu = qp.upper
        self.bl = qp.lower
        np.multiply(qp.sense_eq, 5, out=self.sense)


class _DaqpWarm(_DaqpArrays):
    """``daqp.solve`` on the dense arrays, warm-started with the previous tick's multipliers.

    Measured faster than DAQP's persistent ``daqp.Model`` here: ``Model.update`` redoes the
    dense LDP transformation anyway, and the dual start gives the previous active set. The
    equality rows are eliminated first (``eq_reduction=1``, about 25 % faster here). A
    warm-started solve that fails is retried cold.

    Row screening (``screen=True``, solver name ``daqp-screen``; measured *slower* here, so off
    by default: with 34 of 80 rows passed DAQP saved less than the screening's own numpy
    overhead): most inequality rows (torque limits, friction facets) are far from active. Only
    the equality
    rows and the inequality rows that were active or nearly active at the previous tick are
    passed; the answer is then checked against *all* rows, and violated rows are added and the
    QP solved again (at most ``MAX_ROUNDS`` times, then the full QP). A solution of the smaller
    QP that satisfies every row is the optimum of the full QP (its feasible set is a subset),
    so screening changes the cost, not the answer.
    """

    name = "daqp"
    MAX_ROUNDS = 3
    NEAR = 0.05  # a row is kept when its slack is below NEAR x (|bound| + 1)

    def __init__(self, qp: QPData, warm: bool = True, screen: bool = False) -> None:
        super().__init__(qp)
        self.warm = warm
        self.screen = screen
        self.lam: np.ndarray | None = None
        self.keep = np.ones(qp.m, dtype=bool)  # candidate inequality rows for the next tick
        self.lam_full = np.zeros(qp.n + qp.m)
        self.rounds = 0  # solves in the last call (diagnostics)
        # preallocated sub-problems, one per selection (keyed by the index arrays' ids; the
        # cache holds the arrays, so an id cannot be reused while its entry exists)
        self._sub: dict[tuple[int, int], tuple] = {}

    def reset(self) -> None:
        self.lam = None
        self.keep[:] = True
        self.lam_full[:] = 0.0

    def _sub_arrays(self, qp: QPData, var: np.ndarray, rows: np.ndarray) -> tuple:
        key = (id(var), id(rows))
        sub = self._sub.get(key)
        if sub is None:
            k, r, n = len(var), len(rows), qp.n
            sel = np.concatenate([var, n + rows]).astype(np.intp)
            # flat positions of the sub-matrices in H and A: one take each (no (k, n) temporary)
            h_idx = (var[:, None] * n + var[None, :]).ravel().astype(np.intp)
            a_idx = (rows[:, None] * n + var[None, :]).ravel().astype(np.intp)
            sub = (var, rows, sel, h_idx, np.zeros((k, k)), np.zeros(k),
                   a_idx, np.zeros((r, k)), np.zeros(k + r), np.zeros(k + r),
                   np.zeros(k + r, dtype=c_int), np.zeros(qp.n))  # fmt: skip
            self._sub[key] = sub
        return sub

    def _solve_selected(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        """Solve the sub-problem ``qp.select`` (warm start: the multipliers of its rows)."""
        assert qp.select is not None
        var, _, sel, h_idx, Hs, cs, a_idx, As, bu, bl, se, xf = self._sub_arrays(
            qp, *qp.select
        )
        qp.H.take(h_idx, out=Hs.reshape(-1))  # H, A: C-contiguous, so take is on the flat data
        np.take(qp.c, var, out=cs)
        qp.A.take(a_idx, out=As.reshape(-1))
        np.take(self.bu, sel, out=bu)
        np.take(self.bl, sel, out=bl)
        np.take(self.sense, sel, out=se)
        solve = self._daqp.solve
        self.rounds = 1
        flag = 0
        info: dict = {}
        x: Any = None
        if self.warm and self.lam is not None:
            lam0 = self.lam_full.take(sel)
            x, _, flag, info = solve(Hs, cs, As, bu, bl, se, dual_start=lam0, eq_reduction=1)
        if flag <= 0:
            x, _, flag, info = solve(Hs, cs, As, bu, bl, se, eq_reduction=1)
        if flag <= 0:
            self.lam = None
            return None, f"exitflag {flag}"
        lam = info["lam"]
        self.lam = lam
        self.lam_full[:] = 0.0
        self.lam_full.put(sel, lam)
        xf = xf.copy()  # zeros: the left-out variables (a new array per answer)
        xf.put(var, x)
        return xf, "ok"

    def _solve_rows(
        self, qp: QPData, rows: np.ndarray | None
    ) -> tuple[np.ndarray | None, np.ndarray | None, int]:
        solve = self._daqp.solve
        n = qp.n
        if rows is None:
            A, bu, bl, se = qp.A, self.bu, self.bl, self.sense
            lam0 = self.lam_full if (self.warm and self.lam is not None) else None
        else:
            A = qp.A[rows]
            sel = np.concatenate([np.ones(n, dtype=bool), rows])
            bu, bl, se = self.bu[sel], self.bl[sel], self.sense[sel]
            lam0 = self.lam_full[sel] if (self.warm and self.lam is not None) else None
        if lam0 is not None:
            x, _, flag, info = solve(qp.H, qp.c, A, bu, bl, se, dual_start=lam0, eq_reduction=1)
            if flag > 0:
                return x, info["lam"], flag
        x, _, flag, info = solve(qp.H, qp.c, A, bu, bl, se, eq_reduction=1)
        if flag <= 0:
            return None, None, flag
        return x, info["lam"], flag

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        self._fill(qp)
        n = qp.n
        if qp.select is not None and not self.screen:
            return self._solve_selected(qp)
        if not self.screen:
            x, lam, flag = self._solve_rows(qp, None)
            self.rounds = 1
            if x is None:
                self.lam = None
                return None, f"exitflag {flag}"
            self.lam = lam
            self.lam_full[:] = lam
            return x, "ok"
        rows = qp.eq | self.keep
        tol = 1e-6 * (1.0 + np.maximum(np.abs(np.where(np.abs(qp.hi) < 1e20, qp.hi, 0.0)),
                                       np.abs(np.where(np.abs(qp.lo) < 1e20, qp.lo, 0.0))))
        for rnd in range(self.MAX_ROUNDS + 1):  # runs at least once: x, lam, flag are bound
            full = rnd == self.MAX_ROUNDS or bool(rows.all())
            x, lam, flag = self._solve_rows(qp, None if full else rows)
            self.rounds = rnd + 1
            if x is None:
                break
            ax = qp.A @ x
            viol = (ax > qp.hi + tol) | (ax < qp.lo - tol)
            if full or not (viol & ~rows).any():
                break
            rows = rows | viol
        if x is None or lam is None:
            self.lam = None
            self.keep[:] = True
            return None, f"exitflag {flag}"
        # multipliers on the full row set (zero for rows left out) for the next warm start
        self.lam_full[:n] = lam[:n]
        self.lam_full[n:] = 0.0
        if len(lam) == n + qp.m:
            self.lam_full[n:] = lam[n:]
        else:
            self.lam_full[n:][rows] = lam[n:]
        self.lam = lam
        # next tick's candidates: rows active or nearly active now
        ax = qp.A @ x
        slack = np.minimum(qp.hi - ax, ax - qp.lo)
        scale = 1.0 + np.minimum(np.abs(qp.hi), np.abs(qp.lo))
        self.keep[:] = (slack < self.NEAR * scale) | (self.lam_full[n:] != 0.0)
        return x, "ok"


class _DaqpModel(_DaqpArrays):
    """DAQP's persistent ``daqp.Model`` (workspace reused, ``update()`` + previous active set)."""

    name = "daqp-model"

    def __init__(self, qp: QPData) -> None:
        super().__init__(qp)
        self.model: Any = None

    def reset(self) -> None:
        self.model = None

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        self._fill(qp)
        if self.model is None:
            self.model = self._daqp.Model()
            flag, _ = self.model.setup(qp.H, qp.c, qp.A, self.bu, self.bl, self.sense)
            if flag < 0:
                self.model = None
                return None, f"setup failed ({flag})"
        else:
            flag = self.model.update(
                H=qp.H, f=qp.c, A=qp.A, bupper=self.bu, blower=self.bl, sense=self.sense
            )
            if flag < 0:
                self.model = None
                return None, f"update failed ({flag})"
        x, _, exitflag, _ = self.model.solve()
        if exitflag <= 0:
            self.model = None  # a failed workspace is not a good warm start
            return None, f"exitflag {exitflag}"
        return np.asarray(x), "ok"


class _OsqpPersistent(_Backend):
    """OSQP's own object, set up once with a fixed dense pattern, then ``update()`` + warm start.

    ``P`` is stored as its full upper triangle, ``A`` as ``[A (dense); I]``; per tick only the
    value arrays ``Px``/``Ax`` are refilled by precomputed index arrays (no sparse construction).
    """

    name = "osqp"

    def __init__(self, qp: QPData, eps: float = 1e-5) -> None:
        super().__init__(qp)
        import osqp
        import scipy.sparse as sp

        n, m = qp.n, qp.m
        self.eps = eps
        self._osqp = osqp
        # pattern of P: full upper triangle, CSC order
        iu, ju = np.triu_indices(n)
        order = np.lexsort((iu, ju))  # column-major
        self.p_rows, self.p_cols = iu[order], ju[order]
        pattern = np.ones((n, n))
        self.P0 = sp.csc_matrix(np.triu(pattern))
        self.P0.sort_indices()
        # pattern of [A; I]: dense A, identity below
        mask = np.vstack([np.ones((m, n)), np.eye(n)])
        self.A0 = sp.csc_matrix(mask)
        self.A0.sort_indices()
        rows = self.A0.indices
        cols = np.repeat(np.arange(n), np.diff(self.A0.indptr))
        self.in_A = rows < m
        self.a_rows, self.a_cols = rows[self.in_A], cols[self.in_A]
        self.Ax = np.ones(len(rows))
        self.l = np.zeros(m + n)
        self.u = np.zeros(m + n)
        self.solver: Any = None

    def reset(self) -> None:
        self.solver = None

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        m = qp.m
        Px = qp.H[self.p_rows, self.p_cols]
        self.Ax[self.in_A] = qp.A[self.a_rows, self.a_cols]
        self.l[:m], self.l[m:] = qp.lo, qp.lb
        self.u[:m], self.u[m:] = qp.hi, qp.ub
        if self.solver is None:
            self.P0.data[:] = Px
            self.A0.data[:] = self.Ax
            s = self._osqp.OSQP()
            s.setup(
                self.P0, qp.c, self.A0, self.l, self.u,
                eps_abs=self.eps, eps_rel=self.eps, warm_starting=True, polishing=True,
                verbose=False, max_iter=4000,
            )  # fmt: skip
            self.solver = s
        else:
            self.solver.update(q=qp.c, l=self.l, u=self.u, Px=Px, Ax=self.Ax)
        res = self.solver.solve(raise_error=False)
        status = str(res.info.status)
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            self.solver = None
            return None, status
        return np.asarray(res.x), "ok" if res.info.status_val == 1 else status


class _ProxqpPersistent(_Backend):
    """ProxQP's dense ``QP`` object with box constraints, ``update()`` + warm start."""

    name = "proxqp"

    def __init__(
        self, qp: QPData, eps: float = 1e-6, eps_inf: float = 1e-12, gap: bool = True
    ) -> None:
        super().__init__(qp)
        from proxsuite import proxqp

        self._proxqp = proxqp
        self.eps = eps
        self.eps_inf = eps_inf
        self.gap = gap
        self.solver: Any = None
        self.lo = np.zeros(qp.m)
        self.hi = np.zeros(qp.m)

    def reset(self) -> None:
        self.solver = None

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        px = self._proxqp
        if self.solver is None:
            s = px.dense.QP(qp.n, 0, qp.m, True)
            s.settings.eps_abs = self.eps
            s.settings.eps_rel = 0.0
            s.settings.verbose = False
            s.settings.max_iter = 500  # an infeasible tick must fail fast (default: seconds)
            # a stricter infeasibility certificate than the default 1e-4, which declared
            # feasible QPs of this controller infeasible (module docstring)
            s.settings.eps_primal_inf = self.eps_inf
            s.settings.eps_dual_inf = self.eps_inf
            # also stop on the duality gap (eps as above): primal and dual residuals alone
            # accepted a wrong active set on the whitened QP (x off by 2e-3 on a test QP)
            s.settings.check_duality_gap = self.gap
            s.settings.eps_duality_gap_abs = self.eps
            s.settings.eps_duality_gap_rel = 0.0
            s.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            s.init(qp.H, qp.c, None, None, qp.A, qp.lo, qp.hi, qp.lb, qp.ub)
            self.solver = s
        else:
            self.solver.update(qp.H, qp.c, None, None, qp.A, qp.lo, qp.hi, qp.lb, qp.ub)
        self.solver.solve()
        res = self.solver.results
        status = str(res.info.status)
        if "SOLVED" not in status or "INACCURATE" in status or not np.all(np.isfinite(res.x)):
            self.solver = None
            return None, status
        return np.array(res.x), "ok"


class _Whitened(_Backend):
    r"""Any backend on the whitened QP ``min 1/2 |u|^2`` (module docstring), answer mapped back.

    The whole problem is solved (no sub-problem): the fixed variables of ``QPData.select``
    become equality rows of ``R^{-1}``. The arrays of the whitened problem are preallocated;
    per tick one Cholesky factorisation, one triangular inverse and two products.

    Args:
        qp: The data object fixing the dimensions.
        inner: ``backend(qp_whitened)`` (e.g. :class:`_OsqpPersistent`).
    """

    def __init__(self, qp: QPData, inner: Callable[[QPData], _Backend]) -> None:
        super().__init__(qp)
        n, m = qp.n, qp.m
        self.w = QPData(n, m + n)
        self.w.H[:] = np.eye(n)
        self.w.c[:] = 0.0
        self.inner = inner(self.w)
        self.name = f"{self.inner.name}"
        self._Rinv = self.w.A[m:]  # (n, n) view: the bound rows are R^{-1} itself
        self._v = np.zeros(n)
        self._shift = np.zeros(m + n)
        self._lo = np.zeros(m + n)
        self._hi = np.zeros(m + n)

    def reset(self) -> None:
        self.inner.reset()

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        m, w = qp.m, self.w
        L = np.linalg.cholesky(qp.H)  # H = L L^T, R = L^T; LinAlgError: not positive-definite
        Rinv = self._Rinv
        Rinv[:] = np.linalg.inv(L.T)  # upper triangular
        np.dot(qp.A, Rinv, out=w.A[:m])
        np.dot(qp.c, Rinv, out=self._v)  # v = R^{-T} c
        np.dot(w.A, self._v, out=self._shift)
        big = 0.5 * INF
        lo, hi = self._lo, self._hi
        lo[:m], lo[m:] = qp.lo, qp.lb
        hi[:m], hi[m:] = qp.hi, qp.ub
        np.copyto(w.lo, np.where(lo > -big, lo + self._shift, -INF))
        np.copyto(w.hi, np.where(hi < big, hi + self._shift, INF))
        w.eq[:m], w.eq[m:] = qp.eq, qp.beq
        w.select = None
        u, status = self.inner.solve(w)
        if u is None:
            return None, status
        return Rinv @ (np.asarray(u) - self._v), status


class _Stateless(_Backend):
    """Any solver through the stateless ``qpsolvers.solve_problem`` (full setup every call)."""

    def __init__(self, qp: QPData, solver: str) -> None:
        super().__init__(qp)
        import qpsolvers

        self._qps = qpsolvers
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        self.kwargs: dict[str, Any] = {}
        if solver == "osqp":
            self.kwargs = {"eps_abs": 1e-5, "eps_rel": 1e-5, "polishing": True}
        if solver == "proxqp":
            self.kwargs = {"eps_abs": 1e-6, "max_iter": 500}

    def solve(self, qp: QPData) -> tuple[np.ndarray | None, str]:
        sol = self._qps.solve_problem(qp.to_problem(), solver=self.solver, **self.kwargs)
        if not sol.found or sol.x is None:
            return None, "not found"
        return np.asarray(sol.x), "ok"


#: The solver registry: name -> ``backend(qp)``, the single list of solver names.
#: ``daqp``: ``daqp.solve`` warm-started with the previous multipliers (the default: fastest
#: in ``bench perf controller``); ``daqp-screen``: the same passing only the nearly active
#: inequality rows (same answer, measured slower); ``osqp``, ``proxqp``: OSQP's and ProxQP's
#: persistent objects on the whitened QP (module docstring); ``daqp-ldp``: DAQP on the same
#: whitened QP (a check of the preconditioning); ``osqp-raw``, ``proxqp-raw``: the persistent
#: objects on the QP as built (measured unreliable here); ``daqp-model``: DAQP's persistent
#: ``Model``; all persistent objects are built once and updated each tick; ``daqp-cold``:
#: ``daqp.solve`` without warm start or screening; ``qpsolvers:<name>``: the stateless
#: ``qpsolvers.solve_problem``.
SOLVERS: dict[str, Callable[[QPData], _Backend]] = {
    "daqp": _DaqpWarm,
    "osqp": partial(_Whitened, inner=_OsqpPersistent),
    "proxqp": partial(_Whitened, inner=_ProxqpPersistent),
    "daqp-ldp": partial(_Whitened, inner=partial(_DaqpWarm, warm=False)),
    "osqp-raw": _OsqpPersistent,
    "proxqp-raw": partial(_ProxqpPersistent, eps_inf=1e-4, gap=False),
    "daqp-model": _DaqpModel,
    "daqp-screen": partial(_DaqpWarm, screen=True),
    "daqp-cold": partial(_DaqpWarm, warm=False, screen=False),
    "qpsolvers:daqp": partial(_Stateless, solver="daqp"),
    "qpsolvers:osqp": partial(_Stateless, solver="osqp"),
    "qpsolvers:proxqp": partial(_Stateless, solver="proxqp"),
}


class QPSolver:
    """Solve a :class:`QPData` with the solver named ``name``; never raises on a failed solve.

    Args:
        name: One of :data:`SOLVERS`.
        qp: The data object whose dimensions fix the persistent solver's workspace.

    Raises:
        ConfigError: unknown solver name (lists the valid ones).
    """

    def __init__(self, name: str, qp: QPData) -> None:
        if name not in SOLVERS:
            raise ConfigError(f"solver: unknown {name!r}; valid: {', '.join(SOLVERS)}")
        self.name = name
        self.backend: _Backend = SOLVERS[name](qp)

    def reset(self) -> None:
        """Forget the warm start (after a reset of the simulation)."""
        self.backend.reset()

    def solve(self, qp: QPData) -> QPResult:
        """Solve ``qp``; a solver exception or a non-finite answer is a failed result."""
        t0 = time.perf_counter()
        if _any(qp.lower > qp.upper):  # [lb; lo] > [ub; hi]: one test for both
            # crossed bounds: infeasible by inspection (ProxQP would iterate for seconds)
            return QPResult(None, False, "infeasible: a lower bound exceeds its upper bound",
                            time.perf_counter() - t0)
        try:
            x, status = self.backend.solve(qp)
        except Exception as exc:  # a backend error must never escape a control tick
            self.backend.reset()
            x, status = None, f"{type(exc).__name__}: {exc}"
        dt = time.perf_counter() - t0
        if x is not None and not math.isfinite(_add(x)):  # NaN, inf (or overflow): not finite
            x, status = None, "non-finite solution"
        return QPResult(x, x is not None, status, dt)
