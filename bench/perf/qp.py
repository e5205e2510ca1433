"""The QPs of the ``controller`` room's closed loop, replayed by every registered solver.

The QPs of consecutive ticks from the push on are recorded and replayed in their closed-loop
order, so a persistent solver warm-starts as in the loop. Every recorded QP is solved by each
solver in turn (the order reversed every other QP), so the load of the shared machine falls on
all alike; each answer is compared with ``daqp-cold``'s, in ``x`` and in the torques it
implies (relative to the peak torque of the recorded QPs: issue 13 asks for 1e-3). Then the
reduced formulation (torques eliminated) against the full one (``x = [qdd, f, tau]``) of the
same QPs, both with DAQP.
"""

from __future__ import annotations

import math
import statistics
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers import SOLVERS, BalanceController
from controllers.qp import INF, QPData, QPSolver

from .common import Figure

__all__ = ["compare", "full_form", "reduced_vs_full", "snapshot"]

_FIELDS = ("H", "c", "A", "lo", "hi", "lb", "ub", "eq", "beq")


def snapshot(ctrl: BalanceController) -> dict[str, Any]:
    """Copy the controller's last QP and what :func:`full_form` needs (M, h, J_c^T, rows)."""
    qp = ctrl.qp
    sel = qp.select
    return {
        "qp": {k: getattr(qp, k).copy() for k in _FIELDS},
        "select": None if sel is None else (sel[0].copy(), sel[1].copy()),
        "M": ctrl.quant.M.copy(),
        "h": ctrl.quant.h.copy(),
        "JcT": ctrl.JcT.copy(),
        "tau_rows": ctrl.pl.tau,
        "act": ctrl.lay.act_dof.copy(),
        "w_tau": ctrl.cfg.reg_torque,
    }


def as_qpdata(snap: dict[str, Any]) -> QPData:
    """The recorded QP as a new :class:`controllers.qp.QPData` (with its sub-problem)."""
    arrs = snap["qp"]
    qp = QPData(arrs["H"].shape[0], arrs["A"].shape[0])
    for k, v in arrs.items():
        getattr(qp, k)[...] = v
    qp.select = snap["select"]
    return qp


def full_form(snap: dict[str, Any]) -> QPData:
    """The same QP with the torques kept as variables: ``x = [qdd, f, tau]``.

    Reduced cost = full cost with ``tau = T x + h_a`` substituted; the torque regularisation
    ``w/2 ||tau||^2`` moves back onto the tau block, the torque rows become the actuated
    dynamics rows (equalities) and the torque limits simple bounds. The whole problem is solved
    (no sub-problem in single support).
    """
    red = as_qpdata(snap)
    M, h, JcT, act, w = snap["M"], snap["h"], snap["JcT"], snap["act"], snap["w_tau"]
    nv, na, n_red, rows = M.shape[0], len(act), red.n, snap["tau_rows"]
    T, h_a = red.A[rows], h[act]  # (na, n_red): tau - h_a
    keep = np.ones(red.m, dtype=bool)
    keep[rows] = False
    k = int(keep.sum())
    full = QPData(n_red + na, k + na)
    full.H[:n_red, :n_red] = red.H - w * (T.T @ T)
    full.H[n_red:, n_red:] = w * np.eye(na)
    full.c[:n_red] = red.c - w * (T.T @ h_a)
    full.A[:k, :n_red] = red.A[keep]
    full.lo[:k], full.hi[:k], full.eq[:k] = red.lo[keep], red.hi[keep], red.eq[keep]
    full.A[k:, :nv] = M[act]  # actuated dynamics rows: M_a qdd - J_a^T f - tau = -h_a
    full.A[k:, nv:n_red] = -JcT[act]
    full.A[k:, n_red:] = -np.eye(na)
    full.lo[k:] = full.hi[k:] = -h_a
    full.eq[k:] = True
    full.lb[:n_red], full.ub[:n_red], full.beq[:n_red] = red.lb, red.ub, red.beq
    full.lb[n_red:] = np.where(red.lo[rows] <= -0.5 * INF, -INF, red.lo[rows] + h_a)
    full.ub[n_red:] = np.where(red.hi[rows] >= 0.5 * INF, INF, red.hi[rows] + h_a)
    return full


def torques(snap: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """The actuated torques ``tau = M_a qdd + h_a - J_a^T f`` of answer ``x`` (unclipped) [N m]."""
    return snap["qp"]["A"][snap["tau_rows"]] @ x + snap["h"][snap["act"]]


def _round_robin(
    qps: Sequence[QPData], ref: Sequence[np.ndarray | None], names: Sequence[str],
    snaps: Sequence[dict[str, Any]],
) -> dict[str, dict[str, Any]]:  # fmt: skip
    objs = {n: QPSolver(n, qps[0]) for n in names}
    out: dict[str, dict[str, Any]] = {
        n: {"t": [], "failures": 0, "max_dev": 0.0, "max_tau_dev": 0.0} for n in names
    }
    tau_ref = [None if xr is None else torques(s, xr) for s, xr in zip(snaps, ref, strict=True)]
    for j, (qp, xr) in enumerate(zip(qps, ref, strict=True)):
        order = list(objs.items())
        for name, solver in order if j % 2 == 0 else order[::-1]:
            res, r = solver.solve(qp), out[name]
            r["t"].append(res.solve_time)
            if not res.ok:
                r["failures"] += 1
            elif xr is not None and res.x is not None:
                r["max_dev"] = max(r["max_dev"], float(np.max(np.abs(res.x - xr))))
                dt = np.abs(torques(snaps[j], res.x) - tau_ref[j])
                r["max_tau_dev"] = max(r["max_tau_dev"], float(np.max(dt)))
    peak = max((float(np.max(np.abs(t))) for t in tau_ref if t is not None), default=math.nan)
    for r in out.values():
        r["max_tau_dev_rel"] = r["max_tau_dev"] / peak if peak > 0 else math.nan
    return out


def compare(
    snaps: Sequence[dict[str, Any]], step_s: float, base: str, names: Sequence[str] | None = None
) -> tuple[list[Figure], dict[str, Any]]:
    """Replay the recorded QPs with every solver (default: all of ``controllers.SOLVERS``).

    Args:
        snaps: :func:`snapshot` of consecutive ticks.
        step_s: The room's median raw ``mj_step`` [s] (the solve times' unit of ratio).
        base: The solver the paired ``x base`` column divides by (the controller's).
        names: Solvers to compare.

    Returns:
        One figure per solver (median solve time, ratio to ``mj_step``) and the table
        (per solver: median and p90 [us], paired ratio to ``base``, failures, max deviation of
        ``x`` and of the torques, absolute [N m] and relative to the peak torque of the QPs).
    """
    names = list(names or SOLVERS)
    names.sort(key=lambda n: n != base)
    qps = [as_qpdata(s) for s in snaps]
    ref = [QPSolver("daqp-cold", q).solve(q).x for q in qps]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw = _round_robin(qps, ref, names, snaps)
    t0 = np.asarray(raw[base]["t"])
    table = {n: {
        "median_us": 1e6 * statistics.median(r["t"]),
        "p90_us": 1e6 * float(np.percentile(r["t"], 90)),
        f"x_{base}": float(np.median(np.asarray(r["t"]) / t0)),
        "failures": r["failures"], "max_dev": r["max_dev"], "n": len(r["t"]),
        "max_tau_dev": r["max_tau_dev"], "max_tau_dev_rel": r["max_tau_dev_rel"],
    } for n, r in raw.items()}  # fmt: skip
    figs = [Figure(f"solve_{n}", f"solve, {n} ({r['failures']} failed)", r["median_us"],
                   ratio=r["median_us"] * 1e-6 / step_s) for n, r in table.items()]  # fmt: skip
    return figs, table


def reduced_vs_full(snaps: Sequence[dict[str, Any]], step_s: float) -> list[Figure]:
    """DAQP (warm and cold) on the reduced and on the full form of the same QPs."""
    forms = {"reduced": [as_qpdata(s) for s in snaps], "full": [full_form(s) for s in snaps]}
    solvers = {(f, n): QPSolver(n, qs[0]) for f, qs in forms.items() for n in ("daqp", "daqp-cold")}
    times: dict[tuple[str, str], list[float]] = {k: [] for k in solvers}
    for j in range(len(snaps)):
        for (f, n), s in solvers.items():
            times[(f, n)].append(s.solve(forms[f][j]).solve_time)
    x_red = QPSolver("daqp-cold", forms["reduced"][0]).solve(forms["reduced"][0]).x
    x_full = QPSolver("daqp-cold", forms["full"][0]).solve(forms["full"][0]).x
    dev = float("nan")
    if x_red is not None and x_full is not None:
        dev = float(np.max(np.abs(x_full[: len(x_red)] - x_red)))
    figs = []
    for (f, n), ts in times.items():
        us = 1e6 * statistics.median(ts)
        size = forms[f][0].n
        figs.append(Figure(f"{f}_{n}", f"{f} form (n={size}), {n}", us, ratio=us * 1e-6 / step_s))
    figs.append(Figure("reduced_full_max_dev", "same answer: max |x_full - x_red|", dev, "-"))
    return figs
