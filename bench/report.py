"""Report of a results folder: per-estimator tables and figures fit for a paper.

``make_report(DIR)`` reads ``DIR/trials.*`` (validated; the journal of an unfinished sweep
otherwise) and ``DIR/run.json`` and writes ``DIR/report/``:

- ``report.md``: per-estimator tables (trials, fall rate, step rate, mean steps, recovery time,
  prediction errors), the largest recoverable push per direction as a *robust threshold* (the
  largest magnitude such that every magnitude up to it passed with every seed; a pass is status
  ``recovered``; ``>= X`` when it passed every tested magnitude), every estimator evaluated
  passively, versions, machine, known limitations;
- ``thresholds.csv``: the robust thresholds as a table (``capped``: passed every tested push);
- ``polar_<group>.png``: outcome (stood / stepped / fell, worst over seeds) over direction x
  magnitude, one panel per driving estimator, one legend;
- ``thresholds_<group>.png``: robust threshold per tested direction, all driving estimators;
- with ``DIR/truth.parquet`` (``bench truth DIR``, :mod:`bench.truth`): the ground-truth
  scoreboard (per estimator: in-region rate, distance errors, step-call precision/recall, by push
  magnitude and direction) and ``region_<trial_id>_<delay>ms.png`` per state: the empirical
  one-step capture region *of this controller* with the stance foot, every estimator's point
  and where the sweep trial's foot landed;
- ``series_<trial_id>.png``: every estimator's point along the push direction over time with
  the support's toe and heel lines, the push and the touchdowns (the paper's Figs. 7-8; the
  trial is re-simulated with the recorded configuration; trials are deterministic).

Every figure is written as PNG (:data:`DPI` dpi) and PDF next to it, drawn at the width of one
paper column (:data:`COLUMN_IN` inches) with no text smaller than 8 pt, so that it can be placed
at 100 % in a two-column paper. The estimators come from the table's columns
(:func:`bench.schema.estimators_in`), so a newly registered estimator appears without any change
here. Figures use matplotlib's object API on the Agg canvas (no pyplot, no global backend).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.projections.polar import PolarAxes
from matplotlib.transforms import blended_transform_factory

from estimators.errors import ConfigError

from . import schema
from .config import Push2Config, PushConfig, SensingConfig, SweepConfig, TrialConfig
from .scoring import robust_threshold
from .sweep import environment, load_run, read_rows
from .trial import Series, run_trial
from .truth import figure as truth_figure  # draws with this module's helpers (cycle-safe)
from .truth.schema import read_truth

__all__ = [
    "COLUMN_IN",
    "DPI",
    "GROUP_KEYS",
    "Report",
    "describe_group",
    "dodge",
    "est_label",
    "est_style",
    "format_threshold",
    "grid_line",
    "load_results",
    "magnitude_unit",
    "make_report",
    "md_table",
    "median_spacing",
    "new_figure",
    "outcome",
    "passed",
    "plot_series",
    "polar_figure",
    "robust_thresholds",
    "save_figure",
    "sectors",
    "series_figure",
    "thresholds_figure",
    "tick_labels",
    "unit_of",
    "with_units",
]

GROUP_KEYS = ("model", "stance", "policy", "stepping", "push_kind")
#: Statuses that pass (count toward a robust threshold): ``recovered``; ``ok`` is what tables
#: written before the status told recovered from unsettled called it.
PASSED = ("recovered", "ok")
#: Outcomes of a trial, best first (the worst over seeds is what a cell of the map shows).
OUTCOMES = ("stood", "stepped", "unsettled", "fell", "error")
COLORS = {
    "stood": "#2a9d8f",
    "stepped": "#e9c46a",
    "unsettled": "#9b8ec4",
    "fell": "#e76f51",
    "error": "#7f7f7f",
}
EST_LABEL = {"icp": "ICP", "dcm": "DCM", "fpe3d": "3D FPE", "gfpe": "GFPE", "sfpe": "SFPE"}
#: (colour, line style, marker) of the package's estimators; others get :data:`_EXTRA_STYLES`.
EST_STYLE = {
    "icp": ("tab:green", "-", "o"),
    "dcm": ("tab:olive", (0, (5, 2)), "s"),
    "fpe3d": ("tab:purple", "-.", "D"),
    "gfpe": ("tab:orange", (0, (1, 1.2)), "P"),
    "sfpe": ("tab:red", "-", "X"),
}
_EXTRA_STYLES = (
    ("tab:blue", (0, (3, 1, 1, 1, 1, 1)), "h"),
    ("tab:brown", (0, (8, 2)), "*"),
    ("tab:pink", "-", "p"),
    ("tab:cyan", "--", "d"),
    ("tab:gray", ":", "8"),
)

COLUMN_IN = 3.5  # [in] width of one column of a two-column paper: every figure is this wide
DPI = 200  # PNG resolution [dots per inch]
MIN_PT = 8.0  # [pt] smallest text in any figure (at COLUMN_IN width)
#: matplotlib settings of every figure (fonts >= MIN_PT at COLUMN_IN; TrueType fonts in PDF).
PAPER_RC: dict[Any, Any] = {
    "font.size": MIN_PT,
    "axes.titlesize": MIN_PT,
    "axes.labelsize": MIN_PT,
    "xtick.labelsize": MIN_PT,
    "ytick.labelsize": MIN_PT,
    "legend.fontsize": MIN_PT,
    "legend.title_fontsize": MIN_PT,
    "figure.titlesize": MIN_PT + 1,
    "axes.linewidth": 0.6,
    "lines.linewidth": 1.1,
    "lines.markersize": 4.0,
    "grid.linewidth": 0.4,
    "pdf.fonttype": 42,
    "svg.fonttype": "none",
}


# -- labels and styles from the table's own fields --------------------------------------------
def est_label(e: str) -> str:
    """Display name of estimator ``e`` (``"3D FPE"``; any other its registered name)."""
    return EST_LABEL.get(str(e), str(e))


def est_style(e: str, order: Iterable[str] = ()) -> tuple[str, Any, str]:
    """``(colour, line style, marker)`` of estimator ``e``; ``order`` places unknown names."""
    if e in EST_STYLE:
        return EST_STYLE[e]
    extra = [n for n in order if n not in EST_STYLE]
    i = extra.index(e) if e in extra else sum(map(ord, e))
    return _EXTRA_STYLES[i % len(_EXTRA_STYLES)]


def unit_of(kind: str) -> str:
    """Default unit of a push magnitude: ``N`` (force) or ``m/s`` (velocity)."""
    return "N" if kind == "force" else "m/s"


def magnitude_unit(fields: Mapping[str, Any]) -> str:
    """Unit of the magnitude of a row or group.

    Its ``magnitude_unit`` when it records one (a force push may be stated as the COM velocity
    change it implies), else the default of its push kind.
    """
    unit = fields.get("magnitude_unit")
    if isinstance(unit, str) and unit:
        return unit
    return unit_of(str(fields.get("push_kind", "force")))


def with_units(df: pd.DataFrame, run: Mapping[str, Any]) -> pd.DataFrame:
    """``df`` with a ``magnitude_unit`` column.

    The table's own, else the sweep's (run.json), else by push kind (the table of a run that
    predates magnitude units).
    """
    if "magnitude_unit" in df.columns:
        return df
    unit = run.get("sweep", {}).get("magnitude_unit")
    if isinstance(unit, str) and unit:
        return df.assign(magnitude_unit=unit)
    return df.assign(magnitude_unit=[unit_of(str(k)) for k in df["push_kind"]])


def describe_group(fields: Mapping[str, Any], skip: Iterable[str] = ()) -> str:
    """One readable line from a group's fields (model, stance, policy, estimator, ...).

    Args:
        fields: Any of ``model``, ``stance``, ``policy``, ``estimator``, ``stepping``,
            ``push_kind`` (missing ones are left out).
        skip: Fields to leave out (e.g. those already said elsewhere).
    """
    skip = set(skip)
    parts = []
    f = {k: v for k, v in fields.items() if k not in skip}
    if "model" in f:
        parts.append(Path(str(f["model"])).stem)
    if "stance" in f:
        parts.append(f"{f['stance']} stance")
    if "policy" in f:
        parts.append("COM policy" if f["policy"] == "com" else f"{f['policy']} policy")
    if "estimator" in f:
        parts.append(f"{est_label(f['estimator'])} driving")
    if "stepping" in f:
        parts.append("stepping" if bool(f["stepping"]) else "no stepping")
    if "push_kind" in f:
        parts.append(f"{f['push_kind']} push [{magnitude_unit(fields)}]")
    return ", ".join(parts)


def _deg(d: float) -> str:
    return f"{d:g}°"


# -- tables -----------------------------------------------------------------------------------
def outcome(df: pd.DataFrame) -> pd.Series:
    """Return the per-row outcome: stood, stepped, unsettled, fell or error.

    ``stood``: recovered without a step; ``stepped``: recovered with steps; ``unsettled``:
    neither fallen nor at rest at the maximum time; ``fell``: fell or diverged.
    """
    out = pd.Series("error", index=df.index, dtype=object)
    ok = passed(df)
    out[df["status"] == "unsettled"] = "unsettled"
    stepped = df["stepped"].fillna(False).astype(bool)
    out[ok & ~stepped] = "stood"
    out[ok & stepped] = "stepped"
    out[df["status"].isin(["fell", "diverged"])] = "fell"
    return out


def passed(df: pd.DataFrame) -> pd.Series:
    """Whether each row passed (recovered: see :data:`PASSED`)."""
    return df["status"].isin(PASSED)


def robust_thresholds(df: pd.DataFrame) -> pd.DataFrame:
    """Return the robust threshold per (group, estimator, direction).

    The largest magnitude such that every magnitude up to it passed (recovered) with every
    seed; 0 when the smallest fails.

    Returns:
        Columns: GROUP_KEYS, estimator, direction_deg, threshold (magnitude units), unit,
        threshold_dv_mps (the COM velocity change the threshold push implies), max_tested,
        min_tested, n_magnitudes, capped (passed every tested magnitude: the true threshold is
        at least ``threshold``).

    """
    rows = []
    keys = [*GROUP_KEYS, "estimator", "direction_deg"]
    for key, g in df.groupby(keys, sort=True, dropna=False):
        mags = g["magnitude"].astype(float)
        thr = robust_threshold(zip(mags.tolist(), passed(g).tolist(), strict=True))
        dv = float(g.loc[mags == thr, "push_dv_mps"].mean()) if thr > 0.0 else 0.0
        rows.append(
            {
                **dict(zip(keys, key, strict=True)),
                "threshold": thr,
                "unit": magnitude_unit(g.iloc[0]),
                "threshold_dv_mps": dv,
                "max_tested": float(mags.max()),
                "min_tested": float(mags.min()),
                "n_magnitudes": int(mags.nunique()),
                "capped": bool(thr >= float(mags.max())),
            }
        )
    return pd.DataFrame(rows)


def format_threshold(thr: float, max_tested: float, min_tested: float) -> str:
    """``"1200"``, ``">= 2400"`` (passed every tested push) or ``"< 400"`` (failed the first)."""
    if thr >= max_tested:
        return f">= {thr:g}"
    if thr <= 0.0:
        return f"< {min_tested:g}"
    return f"{thr:g}"


def _group_name(key: tuple[Any, ...]) -> str:
    """File-name id of a group (``compact_double_estimator_step_force``); never a title."""
    model, stance, policy, stepping, kind = key
    model = Path(str(model)).stem
    return f"{model}_{stance}_{policy}_{'step' if stepping else 'nostep'}_{kind}"


def md_table(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    """``df`` as a Markdown table (NaN as an empty cell)."""
    cols = list(df.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, float | np.floating):
                cells.append("" if math.isnan(v) else format(float(v), floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _mean(s: pd.Series) -> float:
    return float(s.astype(float).mean()) if len(s) else math.nan


def _median(s: pd.Series) -> float:
    return float(s.astype(float).median()) if len(s) else math.nan


def estimator_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (group, driving estimator) summary."""
    rows = []
    for key, g in df.groupby([*GROUP_KEYS, "estimator"], sort=True, dropna=False):
        valid = g[g["status"] != "error"]
        est = str(key[-1])
        err_col = f"{est}_pred_err_m"
        steps = valid[valid["ref_kind"] == "step"]
        rest = valid[valid["ref_kind"] == "rest"]
        rows.append(
            {
                "group": describe_group(dict(zip(GROUP_KEYS, key[:-1], strict=True))),
                "estimator": est_label(est),
                "_order": est,
                "trials": len(g),
                "errors": int((g["status"] == "error").sum()),
                "fall rate": _mean(valid["fell"]),
                "step rate": _mean(valid["stepped"]),
                "mean steps": _mean(valid["n_steps"]),
                "median recovery [s]": _median(valid["recovery_time_s"]),
                "median step err [m]": _median(steps[err_col]) if err_col in g else math.nan,
                "median rest err [m]": _median(rest[err_col]) if err_col in g else math.nan,
                "peak torque ratio": float(valid["peak_torque_ratio"].max()),
                "QP relaxed+held": int(
                    valid["qp_relaxed"].fillna(0).sum() + valid["qp_held"].fillna(0).sum()
                ),
            }
        )
    out = pd.DataFrame(rows)
    if len(out):
        order = {e: i for i, e in enumerate(schema.estimators_in(df.columns))}
        out = out.sort_values(
            ["group", "_order"],
            key=lambda c: c.map(order).fillna(99) if c.name == "_order" else c,
            kind="stable",
        )
        out = out.drop(columns="_order")
    return out.reset_index(drop=True)


def passive_table(df: pd.DataFrame) -> pd.DataFrame:
    """Every estimator in the table, evaluated passively over every valid trial."""
    valid = df[df["status"] != "error"]
    steps = valid[valid["ref_kind"] == "step"]
    rest = valid[valid["ref_kind"] == "rest"]
    stepped = valid["stepped"].fillna(False).astype(bool)
    rows = []
    for e in schema.estimators_in(df.columns):
        called = valid[f"{e}_step_call_s"].notna()
        rows.append(
            {
                "estimator": est_label(e),
                "called a step (frac)": _mean(called),
                "called & stepped": int((called & stepped).sum()),
                "called, no step, stood": int((called & (valid["ref_kind"] == "rest")).sum()),
                "median first call [s]": _median(valid[f"{e}_step_call_s"]),
                "median err vs landing [m]": _median(steps[f"{e}_pred_err_m"]),
                "median err vs rest [m]": _median(rest[f"{e}_pred_err_m"]),
            }
        )
    return pd.DataFrame(rows)


# -- figure plumbing --------------------------------------------------------------------------
def new_figure(height: float, width: float = COLUMN_IN) -> Figure:
    """A figure on the Agg canvas, ``width`` x ``height`` [in], constrained layout.

    Create its artists inside ``mpl.rc_context(PAPER_RC)`` (the builders here do).
    """
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path | str) -> Path:
    """Write ``fig`` to ``path`` and as PNG (:data:`DPI` dpi) and PDF next to it.

    Returns:
        The PNG path (``path`` with the suffix ``.png``).
    """
    path = Path(path)
    png, pdf = path.with_suffix(".png"), path.with_suffix(".pdf")
    with mpl.rc_context(PAPER_RC):
        for p in dict.fromkeys((path, png, pdf)):
            fmt = p.suffix[1:].lower() or "png"
            try:
                fig.savefig(p, dpi=DPI, format=fmt)
            except OSError as exc:
                raise ConfigError(f"figure: cannot write {str(p)!r} ({exc.strerror})") from None
    return png


def sectors(directions: Iterable[float]) -> dict[float, tuple[float, float]]:
    """Angular sector [deg] of each tested direction in the polar outcome map.

    Each sector reaches half-way to its neighbours on either side, and no further than half
    the median spacing of the directions, so that a sparse set (``0, 45, 90``) leaves the
    untested directions blank instead of painting them with a neighbour's outcome; a single
    direction gets 45 deg.

    Returns:
        direction -> (start, end) in [deg], start < direction < end (end - start <= 360).
    """
    dirs = sorted({float(d) % 360.0 for d in directions})
    if len(dirs) == 1:
        return {dirs[0]: (dirs[0] - 22.5, dirs[0] + 22.5)}
    gaps = np.diff([*dirs, dirs[0] + 360.0])  # gaps[i]: from dirs[i] to the next
    cap = float(np.median(gaps)) / 2.0
    out = {}
    for i, d in enumerate(dirs):
        before, after = float(gaps[i - 1]), float(gaps[i])
        out[d] = (d - min(before / 2.0, cap), d + min(after / 2.0, cap))
    return out


def _bands(values: np.ndarray) -> list[tuple[float, float]]:
    """Radial band [lo, hi] of each sorted magnitude: half-way to its neighbours."""
    v = np.asarray(values, float)
    if len(v) == 1:
        return [(0.5 * v[0], 1.5 * v[0])] if v[0] > 0 else [(0.0, 1.0)]
    mids = (v[1:] + v[:-1]) / 2.0
    lo = np.concatenate([[max(0.0, v[0] - (v[1] - v[0]) / 2.0)], mids])
    hi = np.concatenate([mids, [v[-1] + (v[-1] - v[-2]) / 2.0]])
    return list(zip(lo.tolist(), hi.tolist(), strict=True))


def median_spacing(dirs: np.ndarray) -> float:
    """Median spacing [deg] of sorted directions (around the circle)."""
    if len(dirs) < 2:
        return 360.0
    return float(np.median(np.diff([*dirs, dirs[0] + 360.0])))


def tick_labels(values: list[float], fmt: Any, room: int) -> list[str]:
    """Labels for ticks at ``values``, every k-th left empty so that about ``room`` remain."""
    k = max(1, math.ceil(len(values) / max(room, 1)))
    return [fmt(v) if i % k == 0 else "" for i, v in enumerate(values)]


# -- polar outcome map ------------------------------------------------------------------------
def _cells(g: pd.DataFrame) -> pd.DataFrame:
    """Worst outcome per (direction, magnitude) over seeds, and whether the seeds agreed."""
    rank = {o: i for i, o in enumerate(OUTCOMES)}
    g = g.assign(outcome=outcome(g), direction=g["direction_deg"].astype(float) % 360.0)
    agg = g.groupby(["direction", "magnitude"])["outcome"].agg(
        worst=lambda s: max(s, key=lambda o: rank[o]), mixed=lambda s: s.nunique() > 1
    )
    return agg.reset_index()


def _polar_panel(
    ax: PolarAxes, cells: pd.DataFrame, dirs: list[float], mags: np.ndarray, panel_in: float
) -> None:
    ax.set_theta_zero_location("N")  # 0 deg = +x forward at the top, 90 deg = +y left
    ax.set_theta_direction(1)
    sec = sectors(dirs)
    band = dict(zip(mags.tolist(), _bands(mags), strict=True))
    for r in cells.itertuples():
        a0, a1 = sec[float(r.direction)]
        lo, hi = band[float(r.magnitude)]
        ax.bar(
            math.radians(a0),
            hi - lo,
            width=math.radians(a1 - a0),
            bottom=lo,
            align="edge",
            color=COLORS[str(r.worst)],
            edgecolor="white",
            linewidth=0.6,
            hatch="////" if r.mixed else None,
            gid=f"cell:{r.direction:g}:{r.magnitude:g}",
        )
    ax.set_ylim(0.0, band[float(mags[-1])][1])
    ax.set_thetagrids(dirs, tick_labels(dirs, _deg, 8))
    gaps = np.diff([*dirs, dirs[0] + 360.0])
    i = int(np.argmax(gaps))  # radial labels in the widest gap between tested directions
    ax.set_rlabel_position(dirs[i] + float(gaps[i]) / 2.0)
    room = max(2, int(panel_in * 0.35 * 72 / 10))  # ~10 pt per ring label on the radius
    ax.set_rgrids(mags.tolist(), tick_labels(mags.tolist()[::-1], lambda v: f"{v:g}", room)[::-1])
    for t in ax.get_yticklabels():
        t.set_bbox({"facecolor": "white", "alpha": 0.6, "edgecolor": "none", "pad": 0.4})
    ax.grid(alpha=0.4)
    ax.tick_params(pad=1.0)


def polar_figure(g: pd.DataFrame) -> Figure:
    """Outcome map of one group over direction x magnitude, one panel per driving estimator.

    Cells are the worst outcome over seeds (hatched where the seeds disagreed); each cell
    covers its own direction's :func:`sectors` and its magnitude's ring, half-way to the
    neighbouring magnitudes; rings (and radial labels) sit at the tested magnitudes; angular
    ticks only at the tested directions; untested directions stay blank. One legend, below.
    """
    ests = [e for e in schema.estimators_in(g.columns) if e in set(g["estimator"])]
    ests += sorted(set(map(str, g["estimator"])) - set(ests))
    dirs = sorted({float(d) % 360.0 for d in g["direction_deg"]})
    mags = np.sort(g["magnitude"].astype(float).unique())
    ncol = 1 if len(ests) == 1 else 2
    nrow = math.ceil(len(ests) / ncol)
    panel = COLUMN_IN / ncol
    with mpl.rc_context(PAPER_RC):
        fig = new_figure(nrow * panel * (0.95 if ncol == 1 else 1.12) + 0.85)
        seen: dict[str, bool] = {}
        for k, e in enumerate(ests):
            ax = cast(PolarAxes, fig.add_subplot(nrow, ncol, k + 1, projection="polar"))
            cells = _cells(g[g["estimator"] == e])
            _polar_panel(ax, cells, dirs, mags, panel)
            ax.set_title(f"{est_label(e)} driving", pad=4)
            seen.update(dict.fromkeys(cells["worst"], True))
            seen["mixed"] = seen.get("mixed", False) or bool(cells["mixed"].any())
        _polar_legend(fig, g, seen)
    return fig


def _polar_legend(fig: Figure, g: pd.DataFrame, seen: dict[str, bool]) -> None:
    handles: list[Any] = [Patch(color=COLORS[o], label=o) for o in OUTCOMES if o in seen]
    if seen.get("mixed"):
        handles.append(
            Patch(facecolor="white", edgecolor="k", hatch="////", label="seeds differ (worst)")
        )
    first = g.iloc[0]
    kind = str(first["push_kind"])
    n_seeds = int(g["seed"].nunique())
    fig.suptitle(
        f"Outcome, worst of {n_seeds} seed{'s' if n_seeds != 1 else ''}\n"
        + describe_group(first, skip=("estimator", "push_kind"))
    )
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=min(len(handles), 3),
        title=f"radius: {kind} push [{magnitude_unit(first)}]; 0° = +x forward, 90° = +y left",
        frameon=False,
    )


# -- robust thresholds ------------------------------------------------------------------------
def dodge(n: int, spacing: float) -> np.ndarray:
    """Horizontal offsets [deg] that keep ``n`` equal-valued markers apart."""
    step = min(0.3 * spacing / max(n, 1), 4.0)
    return (np.arange(n) - (n - 1) / 2.0) * step


def grid_line(x: np.ndarray, y: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """The line through sorted tested directions, broken (NaN) across any untested gap.

    Neighbours further apart than ``spacing`` (the grid's median spacing) are not joined, so a
    line never suggests a value at a direction that was not tested; the axis is linear from the
    first to the last tested direction, so the last is not joined round to the first either.
    """
    xs: list[float] = []
    ys: list[float] = []
    for i in range(len(x)):
        if i and x[i] - x[i - 1] > spacing + 1e-9:
            xs.append(math.nan)
            ys.append(math.nan)
        xs.append(float(x[i]))
        ys.append(float(y[i]))
    return np.array(xs), np.array(ys)


def _threshold_curve(ax: Axes, t: pd.DataFrame, dx: float, spacing: float, style: Any) -> None:
    color, ls, marker = style
    x = t["direction_deg"].to_numpy(float)
    y = t["threshold"].to_numpy(float)
    capped = t["capped"].to_numpy(bool)
    zero = (y <= 0.0) & ~capped
    xs, ys = grid_line(x, y, spacing)
    ax.plot(xs + dx, ys, color=color, ls=ls, lw=0.9, alpha=0.8)
    hollow: dict[str, Any] = {"mfc": "white", "mew": 1.1, "ms": 5.5}
    for sel, mk, gid in (
        (~capped & ~zero, marker, "plain"),
        (capped, "^", "capped"),
        (zero, "v", "zero"),
    ):
        if sel.any():  # (an empty unclipped line would stretch the layout)
            kw: dict[str, Any] = {} if gid == "plain" else hollow
            ax.plot(
                x[sel] + dx, y[sel], marker=mk, color=color, ls="none", clip_on=False, gid=gid, **kw
            )


def thresholds_figure(thr: pd.DataFrame, g: pd.DataFrame | None = None) -> Figure:
    """Robust threshold per tested direction of one group, all driving estimators overlaid.

    Markers only at the tested directions (lines join grid neighbours only, never across an
    untested gap); equal values are dodged sideways; ``^`` (hollow): passed every tested push,
    the true threshold is at least the largest tested (dotted line); ``v`` (hollow): failed the
    smallest push. With force pushes a right-hand axis shows the implied COM velocity change.

    Args:
        thr: Rows of :func:`robust_thresholds` for one group.
        g: The group's trial rows (for the dv axis and the title); optional.
    """
    ests = [str(e) for e in thr["estimator"].unique()]
    order = schema.estimators_in(g.columns) if g is not None else ests
    ests.sort(key=lambda e: (order.index(e) if e in order else 99, e))
    dirs = np.sort(thr["direction_deg"].astype(float).unique())
    spacing = median_spacing(dirs)
    unit, top = str(thr["unit"].iloc[0]), float(thr["max_tested"].max())
    with mpl.rc_context(PAPER_RC):
        fig = new_figure(2.5 + 0.16 * math.ceil((len(ests) + 3) / 2))
        ax = fig.add_subplot()
        for e, dx in zip(ests, dodge(len(ests), spacing), strict=True):
            t = thr[thr["estimator"] == e].sort_values("direction_deg")
            _threshold_curve(ax, t, float(dx), spacing, est_style(e, order))
        ax.axhline(top, color="grey", ls=":", lw=0.9)
        ax.set_xticks(dirs, tick_labels([float(d) for d in dirs], _deg, 9))
        ax.set_xlim(dirs[0] - spacing / 2.0, dirs[-1] + spacing / 2.0)
        ax.set_ylim(0.0, top * 1.1)
        ax.set_xlabel("push direction (0° = +x forward, 90° = +y left)")
        kind = str(g["push_kind"].iloc[0]) if g is not None else ("force" if unit == "N" else "")
        ax.set_ylabel(f"robust {kind} threshold [{unit}]")
        ax.grid(alpha=0.3)
        _dv_axis(ax, g, unit)
        _thresholds_legend(fig, ests, order, top, unit, thr)
        if g is not None and len(g):
            n = int(g["seed"].nunique())
            head = f"Robust threshold: every push up to it recovered ({n} seed{'s' * (n != 1)})"
            ax.set_title(
                head
                + "\n"
                + textwrap.fill(describe_group(g.iloc[0], skip=("estimator", "push_kind")), 52)
            )
    return fig


def _dv_axis(ax: Axes, g: pd.DataFrame | None, unit: str) -> None:
    if g is None or unit != "N":
        return
    ok = g[(g["magnitude"] > 0) & g["push_dv_mps"].notna()]
    per = float((ok["push_dv_mps"] / ok["magnitude"]).median()) if len(ok) else math.nan
    if math.isfinite(per) and per > 0:

        def to_dv(v: Any) -> Any:
            return v * per

        def from_dv(v: Any) -> Any:
            return v / per

        sec = ax.secondary_yaxis("right", functions=(to_dv, from_dv))
        sec.set_ylabel("implied COM Δv [m/s]")


def _thresholds_legend(
    fig: Figure, ests: list[str], order: list[str], top: float, unit: str, thr: pd.DataFrame
) -> None:
    handles: list[Any] = []
    for e in ests:
        color, ls, marker = est_style(e, order)
        handles.append(Line2D([], [], color=color, ls=ls, marker=marker, label=f"{est_label(e)}"))
    grey: dict[str, Any] = {"color": "grey", "ls": "none", "mfc": "white", "mew": 1.1, "ms": 5.5}
    capped = thr["capped"].astype(bool)
    if capped.any():
        handles.append(Line2D([], [], marker="^", label="≥: passed all pushes", **grey))
    if ((thr["threshold"] <= 0.0) & ~capped).any():
        handles.append(Line2D([], [], marker="v", label="<: failed the smallest", **grey))
    handles.append(Line2D([], [], color="grey", ls=":", label=f"largest tested {top:g} {unit}"))
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=2,
        frameon=False,
        handlelength=1.8,
        columnspacing=1.0,
    )


# -- balance points over time -----------------------------------------------------------------
@dataclass
class _Axis:
    """The y range of the series figure and what falls outside it."""

    lo: float
    hi: float
    cut: bool


def _y_range(core: list[np.ndarray], pts: list[np.ndarray], valid: list[np.ndarray]) -> _Axis:
    """Show everything unless a few estimator values lie far outside the rest.

    The rest: the COM, support and soles, and the 2nd-98th percentile of the valid estimator
    points. Values more than 60 % of that span beyond it cut the axis (and are marked).
    """
    core_v = np.concatenate([c.ravel() for c in core])
    core_v = core_v[np.isfinite(core_v)]
    val = np.concatenate([p[v] for p, v in zip(pts, valid, strict=True)] or [np.zeros(0)])
    val = val[np.isfinite(val)]
    every = np.concatenate([core_v, *[p[np.isfinite(p)] for p in pts]])
    base = np.concatenate([core_v, np.percentile(val, [2, 98]) if len(val) else []])
    if not len(every):
        return _Axis(-1.0, 1.0, False)
    if not len(base):
        base = every
    lo_c, hi_c = float(base.min()), float(base.max())
    reach = 0.6 * (hi_c - lo_c + 0.05)
    lo, hi = max(float(every.min()), lo_c - reach), min(float(every.max()), hi_c + reach)
    cut = bool(every.min() < lo - 1e-12 or every.max() > hi + 1e-12)
    pad = 0.05 * (hi - lo + 1e-3)
    return _Axis(lo - pad, hi + pad, cut) if not cut else _Axis(lo, hi, cut)


def _estimator_lines(ax: Axes, series: Series, u: np.ndarray, axis: _Axis) -> list[str]:
    """Valid points as lines, flagged ones as crosses, off-scale ones pinned to the edge."""
    t = series.t
    order = list(series.points)
    notes = []
    for e in order:
        color, ls, _ = est_style(e, order)
        y = series.points[e][:, :2] @ u
        valid = series.valid.get(e, np.ones(len(t), bool)).astype(bool)
        ax.plot(t, np.where(valid, y, np.nan), color=color, ls=ls, lw=1.1, label=est_label(e))
        bad = ~valid & np.isfinite(y)
        if bad.any():
            ax.plot(
                t[bad],
                y[bad],
                ls="none",
                marker="x",
                ms=2.5,
                mew=0.6,
                color=color,
                gid=f"flagged:{e}",
            )
        if axis.cut:
            for side, sel, edge, mk in (
                ("above", y > axis.hi, axis.hi, "^"),
                ("below", y < axis.lo, axis.lo, "v"),
            ):
                if sel.any():
                    ax.plot(
                        t[sel],
                        np.full(int(sel.sum()), edge),
                        ls="none",
                        marker=mk,
                        ms=3.0,
                        color=color,
                        clip_on=False,
                        gid=f"offscale:{e}",
                    )
                    ext = float(np.nanmax(y[sel]) if side == "above" else np.nanmin(y[sel]))
                    notes.append(f"{est_label(e)} to {ext:.2f} m ({int(sel.sum())} ticks)")
    return notes


def _support_lines(ax: Axes, series: Series, u: np.ndarray) -> list[np.ndarray]:
    t = series.t
    com = series.com[:, :2] @ u
    ax.plot(t, com, color="k", lw=0.9, alpha=0.75, label="COM")
    out = [com]
    if series.support:
        front = np.array([float(np.max(v @ u)) for v in series.support])
        back = np.array([float(np.min(v @ u)) for v in series.support])
        ax.plot(t, front, color="tab:blue", ls="--", lw=0.8, label="support toe/heel")
        ax.plot(t, back, color="tab:blue", ls="--", lw=0.8)
        out += [front, back]
    for j, (side, color) in enumerate((("left", "tab:blue"), ("right", "tab:red"))):
        sole = series.feet[:, j, :2] @ u
        if np.any(sole):
            ax.plot(t, sole, color=color, lw=0.5, alpha=0.8, label=f"{side} sole")
            out.append(sole)
    return out


def _events(ax: Axes, row: Mapping[str, Any], steps: list[Any] | None) -> None:
    """Push span (shaded) and touchdowns (dotted), each labelled above the axes."""
    top = blended_transform_factory(ax.transData, ax.transAxes)
    t0, dur = float(row["push_start_s"]), float(row.get("push_duration_s") or 0.0)
    if dur > 0:
        ax.axvspan(t0, t0 + dur, color="0.6", alpha=0.25, lw=0, label=f"push ({dur:g} s)")
    else:
        ax.axvline(t0, color="0.4", lw=1.2, label="push (impulse)")
    ax.text(t0 + dur / 2, 1.01, "push", transform=top, ha="center", va="bottom")
    for k, s in enumerate(steps or []):
        td = float(s.t_touchdown)
        ax.axvline(td, color="0.2", ls=":", lw=0.9, label="touchdown" if k == 0 else None)
        foot = str(getattr(s, "foot", ""))[:1].upper()
        ax.text(td, 1.01, f"TD {foot}".strip(), transform=top, ha="center", va="bottom")


def _series_title(row: Mapping[str, Any]) -> str:
    kind = str(row["push_kind"])
    dur = float(row.get("push_duration_s") or 0.0)
    push = f"{kind} push {float(row['magnitude']):g} {magnitude_unit(row)}"
    push += f" for {dur:g} s" if kind == "force" and dur > 0 else ""
    n = int(row["n_steps"]) if row.get("n_steps") is not None else 0
    head = describe_group(row, skip=("push_kind",))
    return textwrap.fill(
        f"{head}; {push} at {float(row['direction_deg']):g}°: {row['status']}, "
        f"{n} step{'s' if n != 1 else ''}",
        52,
    )


def series_figure(series: Series, row: Mapping[str, Any], steps: list[Any] | None = None) -> Figure:
    """Balance points along the push direction over time (paper Figs. 7-8 style).

    Lines: every recorded estimator's point (valid ticks only), the COM ground projection, the
    support polygon's toe and heel extent, the sole centres. Crosses: ticks at which an
    estimator flagged its point invalid. Shaded: the push; dotted: touchdowns (labelled above).
    The y axis shows every value unless a few lie far outside the rest: then it is cut, the
    off-scale ticks are pinned to the edge as triangles and a line under the title says so.
    """
    a = math.radians(float(row["direction_deg"]))
    u = np.array([math.cos(a), math.sin(a)])
    pts = [series.points[e][:, :2] @ u for e in series.points]
    valid = [series.valid.get(e, np.ones(len(series.t), bool)).astype(bool) for e in series.points]
    with mpl.rc_context(PAPER_RC):
        fig = new_figure(4.3)
        ax = fig.add_subplot()
        core = _support_lines(ax, series, u)
        axis = _y_range(core, pts, valid)
        notes = _estimator_lines(ax, series, u, axis)
        _events(ax, row, steps)
        ax.set_ylim(axis.lo, axis.hi)
        ax.set_xlim(float(series.t[0]), float(series.t[-1]))
        ax.set_xlabel("time [s]")
        along = "x" if abs(a) < 1e-9 else f"along {float(row['direction_deg']):g}°"
        ax.set_ylabel(f"position {along} [m]")
        ax.grid(alpha=0.3)
        title = _series_title(row)
        if axis.cut:
            title += "\n" + textwrap.fill(
                f"y axis cut at [{axis.lo:.2f}, {axis.hi:.2f}] m (▲▼ at the edge): "
                + "; ".join(notes),
                52,
            )
        ax.set_title(title, pad=12)
        _series_legend(fig, ax, any((~v).any() for v in valid), axis.cut)
    return fig


def _series_legend(fig: Figure, ax: Axes, flagged: bool, cut: bool) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if flagged:
        handles.append(Line2D([], [], ls="none", marker="x", color="0.3", mew=0.8))
        labels.append("flagged (invalid)")
    if cut:
        handles.append(Line2D([], [], ls="none", marker="^", color="0.3"))
        labels.append("off-scale (axis cut)")
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=3,
        frameon=False,
        handlelength=1.8,
        columnspacing=0.8,
    )


def plot_series(
    series: Series, row: Mapping[str, Any], path: Path, steps: list[Any] | None = None
) -> Path:
    """Draw :func:`series_figure` and write it to ``path`` (PNG and PDF); return the PNG."""
    return save_figure(series_figure(series, row, steps), path)


# -- the report -------------------------------------------------------------------------------
@dataclass
class Report:
    """What :func:`make_report` wrote (``figures``: the PNGs; a PDF sits next to each)."""

    folder: Path
    markdown: Path
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def load_results(out: Path | str) -> tuple[pd.DataFrame, dict[str, Any], list[str]]:
    """The results table of ``out`` (the journal when unconsolidated), its run.json, notes.

    Raises:
        ConfigError: no such folder, no table and no journal rows.
        ResultsSchemaError: a table that does not match the schema.
    """
    out = Path(out)
    if not out.is_dir():
        raise ConfigError(f"results: no such results folder {str(out)!r}")
    notes: list[str] = []
    try:
        df = schema.read_table(out)
    except schema.ResultsSchemaError:
        raise
    except ConfigError:
        rows = read_rows(out)  # an unfinished (interrupted) sweep: use what is there
        if not rows:
            raise
        df = schema.to_frame(list(rows.values()))
        notes.append(f"unfinished sweep: {len(rows)} rows read from the journal {out / 'rows'}")
    try:
        run = load_run(out)
    except ConfigError:
        run = {}
    return df, run, notes


def _md_thresholds(key: tuple[Any, ...], tg: pd.DataFrame, order: list[str]) -> list[str]:
    tg = tg.assign(
        text=[format_threshold(r.threshold, r.max_tested, r.min_tested) for r in tg.itertuples()]
    )
    piv = tg.pivot(index="direction_deg", columns="estimator", values="text")
    piv = piv[sorted(piv.columns, key=lambda c: (order.index(c) if c in order else 99, c))]
    piv.columns = [est_label(c) for c in piv.columns]
    piv = piv.reset_index().rename(columns={"direction_deg": "direction [deg]"})
    head = describe_group(dict(zip(GROUP_KEYS, key, strict=True)))
    return [
        f"### {head}: max tested {tg['max_tested'].max():g} {tg['unit'].iloc[0]}",
        "",
        md_table(piv),
        "",
    ]


def _group_sections(df: pd.DataFrame, thr: pd.DataFrame, folder: Path, rep: Report) -> list[str]:
    """Threshold tables and the polar and threshold figures of every group."""
    md = [
        "## Largest recoverable push per direction (robust threshold)",
        "",
        "The largest magnitude such that every magnitude up to it passed (recovered) with "
        "every seed; `>= X`: it passed every tested magnitude (the true threshold is at least "
        "X); `< X`: the smallest tested magnitude X already failed.",
        "",
    ]
    order = schema.estimators_in(df.columns)
    for key, g in df.groupby(list(GROUP_KEYS), sort=True, dropna=False):
        name = _group_name(key)
        tg = thr.merge(pd.DataFrame([dict(zip(GROUP_KEYS, key, strict=True))]), on=list(GROUP_KEYS))
        md += _md_thresholds(key, tg, order)
        rep.figures.append(save_figure(polar_figure(g), folder / f"polar_{name}.png"))
        rep.figures.append(save_figure(thresholds_figure(tg, g), folder / f"thresholds_{name}.png"))
    return md


def _md_intro(out: Path, df: pd.DataFrame) -> list[str]:
    counts = df["outcome"].value_counts().to_dict()
    return [
        "# pushbench report",
        "",
        f"Results: `{out}` ({len(df)} trial{'s' if len(df) != 1 else ''})",
        "",
        "Outcomes: " + ", ".join(f"{k} {v}" for k, v in counts.items()),
        "",
        "Floor: " + _floor_text(df),
        "",
        "## Per driving estimator",
        "",
        md_table(estimator_table(df)),
        "",
        "Fall rate and step rate exclude error rows. Prediction errors: the driving "
        "estimator's point at the first step's trigger vs where that foot landed (step), or "
        f"its point {schema.DELAY_MS} after the push end vs where the COM came to rest (rest).",
        "",
    ]


def _md_sensing(df: pd.DataFrame) -> list[str]:
    """What the controller and the estimators saw, and the second push, when a run set them."""
    if not len(df) or "state_delay_s" not in df:
        return []
    md = []
    for z in dict.fromkeys(_row_sensing(r) for _, r in df.iterrows()):
        if z.on:
            md.append(
                f"Sensing: the controller and the estimators saw the state of "
                f"{z.delay * 1e3:g} ms ago, noise (std per axis, SI) {z.noise_spec()}; the trials "
                "are scored on the true state."
            )
    p2 = df["push2_after"].fillna("").astype(str)
    for spec in sorted(set(p2) - {""}):
        sub = df[p2 == spec]
        came = sub["push2_outcome"].fillna("").astype(str).value_counts().to_dict()
        r = sub.iloc[0]
        md.append(
            f"Second push: {r['push2_magnitude']:g} {r['push2_magnitude_unit']} toward "
            f"{r['push2_direction_deg']:g} deg, {r['push2_delay_s']:g} s after the "
            f"{'first push' if spec == 'push' else 'first lift-off'}; "
            + ", ".join(f"{k} {v}" for k, v in came.items())
        )
    return [*(line + "\n" for line in md)]


def _row_sensing(row: pd.Series) -> SensingConfig:
    """The sensing a results row records (the defaults for a table without the columns)."""

    def get(name: str) -> float:
        v = row.get(name, 0.0)
        return 0.0 if v is None or pd.isna(v) else float(v)

    return SensingConfig(delay=get("state_delay_s"), com=get("state_noise_com_m"),
                         com_vel=get("state_noise_com_vel_mps"),
                         angular_momentum=get("state_noise_angmom"),
                         cop=get("state_noise_cop_m"), qpos=get("state_noise_qpos_rad"),
                         qvel=get("state_noise_qvel_radps"))  # fmt: skip


def _row_push2(row: pd.Series) -> Push2Config | None:
    """The second push a results row records (None: none, or a table without the columns)."""
    after = row.get("push2_after")
    if after is None or pd.isna(after) or not str(after):
        return None
    return Push2Config(after=str(after), delay=float(row["push2_delay_s"]),
                       kind=str(row["push2_kind"]), direction=float(row["push2_direction_deg"]),
                       magnitude=float(row["push2_magnitude"]),
                       duration=float(row["push2_duration_s"]),
                       body=str(row.get("push2_body") or "") or None,
                       magnitude_unit=str(row["push2_magnitude_unit"]))  # fmt: skip


def _floor_text(df: pd.DataFrame) -> str:
    """The floors the trials ran on: level, or each slope with its uphill azimuth."""
    if "slope_deg" not in df.columns or not (df["slope_deg"] > 0).any():
        return "level"
    pairs = df[["slope_deg", "slope_direction_deg"]].drop_duplicates().sort_values(
        ["slope_deg", "slope_direction_deg"])  # fmt: skip
    parts = [
        "level" if s == 0 else f"{s:g} deg rising toward {d:g} deg"
        for s, d in pairs.itertuples(index=False)
    ]
    return "; ".join(parts) + " (a push toward the rising azimuth is an uphill push)"


def _md_passive(df: pd.DataFrame) -> list[str]:
    return [
        "## Every estimator, evaluated passively",
        "",
        "Every registered estimator is evaluated at every control tick whichever one drives the "
        "controller. First call: time after the push start at which it first said a step is "
        "required.",
        "",
        md_table(passive_table(df)),
        "",
    ]


def _md_environment(run: dict[str, Any], notes: list[str]) -> list[str]:
    env = run if "versions" in run else environment()
    mach = env.get("machine", {})
    md = [
        "## Environment",
        "",
        f"- git commit: `{env.get('git_commit', '?')}`",
        f"- machine: {mach.get('cpu', '?')}, {mach.get('usable_cpus', '?')} usable CPUs, "
        f"{mach.get('platform', '?')}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in env.get("versions", {}).items()),
    ]
    if "sweep" in run:
        md += [f"- sweep configuration: `{run['sweep']}`"]
    md += [
        "",
        "## Known limitations",
        "",
        "- One floor plane per trial (level or one slope); thresholds are bounded by the "
        "tested grid.",
        "- A velocity push moves the whole robot including the stance feet; the COM velocity "
        "change actually produced (column com_dv_measured_mps) is smaller than the nominal.",
        "- Wall times were measured on a shared machine and are noisy.",
    ]
    return md + [f"- note: {n}" for n in notes]


def _report_folder(out: Path) -> Path:
    folder = out / "report"
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"report: cannot write to {str(folder)!r} ({exc.strerror})") from None
    return folder


def _series_section(
    df: pd.DataFrame, trial_id: str | None, run: dict[str, Any], rep: Report
) -> list[str]:
    if trial_id is not None:
        sel = df[df["trial_id"] == trial_id]
        if not len(sel):
            raise ConfigError(
                f"--trial: unknown trial id {trial_id!r} in {str(rep.folder.parent)!r}"
            )
        row: pd.Series | None = sel.iloc[0]
    else:
        row = _choose_trial(df)
    fig = _series_figure(row, rep.folder, run, rep) if row is not None else None
    if fig is None or row is None:
        return []
    rep.figures.append(fig)
    return [
        "## Balance points over time",
        "",
        f"Trial `{row['trial_id']}` (re-simulated): ![series]({fig.name})",
        "",
    ]


def make_report(out: Path | str, trial_id: str | None = None, series: bool = True) -> Report:
    """Write ``out/report/`` (tables, figures as PNG and PDF) from the results in ``out``.

    Args:
        out: Results folder.
        trial_id: Trial of the balance-point figure (default: chosen, see ``_choose_trial``).
        series: Draw the balance-point figure (re-simulates one trial).

    Raises:
        ConfigError: no readable results (missing folder or table, schema mismatch), or an
            unknown ``trial_id``.

    """
    out = Path(out)
    df, run, notes = load_results(out)
    folder = _report_folder(out)
    rep = Report(folder, folder / "report.md", notes=notes)
    df = with_units(df, run).assign(outcome=outcome(df))
    thr = robust_thresholds(df) if len(df) else pd.DataFrame()
    if len(thr):
        thr.to_csv(folder / "thresholds.csv", index=False)
    md = _md_intro(out, df) + _md_sensing(df)
    if len(df):
        md += _group_sections(df, thr, folder, rep)
    md += _md_passive(df)
    md += _truth_section(out, folder, rep)
    if series:
        md += _series_section(df, trial_id, run, rep)
    md += _md_environment(run, rep.notes)
    md += [f"\n![{p.stem}]({p.name})" for p in rep.figures]
    rep.markdown.write_text("\n".join(md) + "\n")
    return rep


def _truth_section(out: Path, folder: Path, rep: Report) -> list[str]:
    """The ground-truth scoreboard and capture-region figures when ``out/truth.parquet`` exists.

    See :mod:`bench.truth` (``bench truth DIR`` writes the table); an unreadable table is a
    note, not a failed report.
    """
    if not (out / "truth.parquet").is_file():
        return []
    try:
        tdf = read_truth(out)
    except ConfigError as exc:
        rep.notes.append(f"truth section skipped: {' '.join(str(exc).split())}")
        return []
    md, figs = truth_figure.truth_section(tdf, folder)
    rep.figures.extend(figs)
    return md


def _choose_trial(df: pd.DataFrame) -> pd.Series | None:
    """The trial nearest 0 deg with the largest push that still stood (SFPE-driven if any)."""
    ok = df[df["status"] != "error"]
    if not len(ok):
        return None
    pref = ok[ok["estimator"] == "sfpe"] if (ok["estimator"] == "sfpe").any() else ok
    d = (pref["direction_deg"] % 360.0).clip(upper=360.0 - pref["direction_deg"] % 360.0)
    pref = pref[d == d.min()]
    stood = pref[passed(pref)]
    pool = stood if len(stood) else pref
    return pool.sort_values(["magnitude", "index"], ascending=[False, True]).iloc[0]


def _trial_config(row: pd.Series, run: dict[str, Any]) -> TrialConfig:
    """The recorded trial's configuration: from the sweep in run.json, else from the row."""
    if "sweep" in run:
        sweep = SweepConfig.from_dict(run["sweep"])
        return sweep.trial(
            str(row["model"]),
            str(row["stance"]),
            str(row["policy"]),
            str(row["estimator"]),
            bool(row["stepping"]),
            float(row["direction_deg"]),
            float(row["magnitude"]),
            int(row["seed"]),
        )
    push = PushConfig(
        kind=str(row["push_kind"]),
        direction=float(row["direction_deg"]),
        magnitude=float(row["magnitude"]),
        duration=float(row["push_duration_s"]) or PushConfig.duration,
        start=float(row["push_start_s"]),
        body=str(row["push_body"]) or None,
    )
    return TrialConfig(
        model=str(row["model"]),
        stance=str(row["stance"]),
        estimator=str(row["estimator"]),
        policy=str(row["policy"]),
        stepping=bool(row["stepping"]),
        push=push,
        push2=_row_push2(row),
        sensing=_row_sensing(row),
        seed=int(row["seed"]),
        timestep=float(row["timestep_s"]),
        control_rate=float(row["control_rate_hz"]),
        duration=float(row["duration_s"]),
        slope=float(row.get("slope_deg", 0.0)),
        slope_direction=float(row.get("slope_direction_deg", 0.0)),
    )


def _series_figure(row: pd.Series, folder: Path, run: dict[str, Any], rep: Report) -> Path | None:
    try:
        cfg = _trial_config(row, run)
    except ConfigError as exc:
        rep.notes.append(f"balance-point figure skipped: {exc}")
        return None
    if cfg.trial_id != row["trial_id"]:
        rep.notes.append("re-simulated configuration differs from the recorded trial id")
    res = run_trial(cfg, int(row["index"]), record=True)
    if res.series is None or len(res.series.t) == 0:
        rep.notes.append(f"balance-point figure skipped: {res.row['message']}")
        return None
    diff = [k for k in res.row if k != "wall_time_s" and not _same(res.row[k], row.get(k))]
    if diff:
        rep.notes.append(f"re-simulated trial differs from the table in {diff[:5]}")
    shown = {**res.row, "magnitude_unit": magnitude_unit(row)}
    return plot_series(res.series, shown, folder / f"series_{row['trial_id']}.png", res.steps)


def _same(a: Any, b: Any) -> bool:
    if b is None or b is pd.NA:
        return a is None or (isinstance(a, float) and math.isnan(a))
    if isinstance(a, float) or isinstance(b, float | np.floating):
        try:
            fa, fb = float(a), float(b)
        except (TypeError, ValueError):
            return False
        return (math.isnan(fa) and math.isnan(fb)) or fa == fb
    return bool(a == b)
