"""The README's performance table, regenerated from a ``bench perf all --json FILE`` copy.

``bench perf --table FILE [--before BEFORE]`` prints the Markdown table (one row per headline
figure: its value, its paired ratio to one raw ``mj_step`` and its target); with ``--before``
(an older run's copy) a ``before`` column is added, so two versions are compared from their own
JSON copies. The CLI (``bench.cli``) reads the files; this module only formats. Only figures
present in a file are printed (a room that was not run is left out); the further models'
rooms (``controller@compact``, ...) add their tick, its parts and the estimators' figure.
"""

from __future__ import annotations

from typing import Any

__all__ = ["MODEL_ROWS", "ROWS", "markdown"]

#: (room, figure key, label) of the table's rows, in order.
ROWS: tuple[tuple[str, str, str], ...] = (
    ("controller", "tick", "control tick as the harness pays it (atlas, 1 kHz)"),
    ("controller", "extraction", "... state extraction"),
    ("controller", "estimators", "... every registered estimator"),
    ("controller", "quantities", "... MuJoCo quantities"),
    ("controller", "stepping", "... step planner"),
    ("controller", "policy", "... momentum policy"),
    ("controller", "build", "... QP build and torques"),
    ("controller", "solve", "... QP solve (DAQP)"),
    ("controller", "other", "... rest (TickInfo, history)"),
    ("estimators", "all_fresh", "all estimators, a new state per tick"),
    ("state", "update_after_step", "extraction proper + COP hook"),
    ("state", "state_object", "CentroidalState object (trusted path)"),
    ("harness", "trial_wall", "trial cost per physics step (wall)"),
    ("harness", "trials_per_min_serial", "trials/min/worker, serial"),
    ("harness", "trials_per_min_pool", "trials/min/worker, 2-worker pool"),
    ("harness", "speedup", "2-worker speed-up"),
    ("ray", "trials_per_min_ray", "trials/min/core, Ray (local two-node cluster)"),
    ("ray", "trials_per_min_pool", "trials/min/core, 2-worker pool (same run)"),
    ("ray", "ray_over_pool", "Ray per core / pool per core (wall)"),
    ("ray", "ray_over_pool_cpu", "Ray / pool, trials per CPU-minute used"),
)

#: (room, figure key, label) of the rows repeated per further model (``<room>@<label>``).
MODEL_ROWS: tuple[tuple[str, str, str], ...] = (
    ("controller", "tick", "control tick as the harness pays it ({model})"),
    ("controller", "extraction", "... state extraction"),
    ("controller", "estimators", "... every registered estimator"),
    ("controller", "quantities", "... MuJoCo quantities"),
    ("controller", "build", "... QP build and torques"),
    ("controller", "solve", "... QP solve"),
    ("estimators", "all_fresh", "all estimators, a new state per tick ({model})"),
)


def _rows(*docs: dict[str, Any] | None) -> list[tuple[str, str, str]]:
    """:data:`ROWS`, then :data:`MODEL_ROWS` for every further model of any of ``docs``."""
    further: dict[str, None] = {}
    for doc in docs:
        for key in (doc or {}).get("rooms", {}):
            if "@" in key:
                further[key.split("@", 1)[1]] = None
    rows = list(ROWS)
    for model in further:
        rows += [(f"{room}@{model}", key, text.format(model=model))
                 for room, key, text in MODEL_ROWS]  # fmt: skip
    return rows


def _cell(fig: dict[str, Any] | None) -> str:
    if fig is None:
        return "-"
    value, unit, ratio = fig.get("value"), fig.get("unit"), fig.get("ratio")
    if value is None:
        return "-"
    if unit == "us":
        return f"{value:.0f} us = {ratio:.2f}x" if ratio is not None else f"{value:.0f} us"
    if unit == "x":
        return f"{value:.2f}x"
    text = f"{value:.3g} {unit}"
    return f"{text} ({ratio:.1f}x per step)" if ratio is not None and unit == "s" else text


def _figure(doc: dict[str, Any], room: str, key: str) -> dict[str, Any] | None:
    fig: dict[str, Any] | None = doc.get("rooms", {}).get(room, {}).get("figures", {}).get(key)
    return fig


def markdown(doc: dict[str, Any], before: dict[str, Any] | None = None) -> str:
    """The Markdown table of ``doc`` (a ``bench perf --json`` copy), optionally next to ``before``.

    Args:
        doc: The JSON document of the run to show.
        before: An older run's document (adds a ``before`` column).

    Returns:
        The table, with a line naming the run's date, commit and load.
    """
    head = ["what", *(["before"] if before else []), "measured", "target"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for room, key, label in _rows(doc, before):
        fig = _figure(doc, room, key)
        if fig is None and _figure(before or {}, room, key) is None:
            continue
        fig = fig or {}
        target = fig.get("target")
        met = fig.get("met")
        sign = "<=" if fig.get("ratio") is not None else ">="  # as Figure.met: a cap, a floor
        tgt = "-" if target is None else f"{sign} {target:g}x"
        if met is not None:
            tgt += ": met" if met else ": **not met**"
        old = [_cell(_figure(before, room, key))] if before else []
        cells = [label, *old, _cell(fig), tgt]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    runs = [("Run", doc)] if before is None else [("Before: run", before), ("measured: run", doc)]
    lines.append("; ".join(f"{what} {_run_line(d)}" for what, d in runs) + "; ratios are paired "
                 "with a raw mj_step timed next to each figure in the same run.")  # fmt: skip
    return "\n".join(lines)


def _run_line(doc: dict[str, Any]) -> str:
    env = doc.get("environment", {})
    load = doc.get("load_average_start", [None])[0]
    return (f"of {doc.get('date', '?')}, git {env.get('git_commit', '?')}, load "
            f"average {load if load is None else round(load, 2)} at its start")  # fmt: skip
