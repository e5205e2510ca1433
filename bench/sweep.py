"""A sweep: a grid of trials run on a backend, written durably, resumable, consolidated.

Output folder layout (``--out DIR``, default ``results/<timestamp>/`` under the current
directory)::

    DIR/run.json            full configuration, versions, git commit, machine, timings
    DIR/rows/<index>-<id>.json   one finished trial each (the journal)
    DIR/trials.parquet      (or trials.csv) the consolidated table, validated by bench.schema

Durability: each finished row is written to a temporary file, flushed, fsync'ed and renamed into
``rows/`` (an atomic rename), so a sweep killed at any moment (even SIGKILL) loses at most the
trials in flight. Resume: running the same sweep again with the same ``DIR`` skips the trials
that already have a row (matched by ``trial_id``, a hash of the trial configuration) and
consolidates the table at the end. A different sweep configuration in an existing ``DIR`` is a
:class:`~estimators.errors.ConfigError` naming the fields that differ.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from estimators.errors import ConfigError

from . import schema
from .backends import check_backend, run_jobs
from .config import LATER_FIELDS, SweepConfig

__all__ = [
    "SweepResult",
    "atomic_write",
    "check_writable",
    "environment",
    "load_run",
    "read_rows",
    "run_sweep",
    "timestamp_dir",
]

ROWS = "rows"
RUN_JSON = "run.json"
PACKAGES = (
    "pushbench",
    "mujoco",
    "numpy",
    "scipy",
    "qpsolvers",
    "daqp",
    "osqp",
    "proxsuite",
    "pandas",
    "pyarrow",
    "matplotlib",
    "tqdm",
    "ray",
)


def timestamp_dir(root: Path | str = "results", prefix: str = "") -> Path:
    """``root/<prefix><YYYYmmdd-HHMMSS>`` (relative to the current directory), made unique."""
    stamp = prefix + _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = Path(root) / stamp
    n = 1
    while path.exists():
        path = Path(root) / f"{stamp}-{n}"
        n += 1
    return path


def _git_commit() -> str:
    here = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        if out.returncode != 0:
            return "unknown (no commit)"
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown (git unavailable)"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, Any]:
    """Package versions, git commit and machine description (recorded in run.json, report)."""
    versions = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    return {
        "versions": versions,
        "git_commit": _git_commit(),
        "machine": {
            "platform": platform.platform(),
            "cpu": _cpu_model(),
            "cpu_count": os.cpu_count(),
            "usable_cpus": len(os.sched_getaffinity(0))
            if hasattr(os, "sched_getaffinity")
            else os.cpu_count(),
            "python_executable": sys.executable,
        },
    }


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a synced temporary file, then a rename)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _row_json(row: dict[str, Any]) -> str:
    import math

    clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
    return json.dumps(clean, default=_json_default, allow_nan=False)


def load_run(out: Path | str) -> dict[str, Any]:
    """Read the run.json of a results folder.

    Raises:
        ConfigError: when there is none or it is unreadable.

    """
    path = Path(out) / RUN_JSON
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(
            f"results: no {RUN_JSON} in {str(out)!r} (not a bench results folder)"
        ) from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"results: cannot read {str(path)!r} ({exc})") from None


def read_rows(out: Path | str) -> dict[str, dict[str, Any]]:
    """Finished rows in the journal of ``out``: trial_id -> row (unreadable files skipped)."""
    rows: dict[str, dict[str, Any]] = {}
    folder = Path(out) / ROWS
    if not folder.is_dir():
        return rows
    for f in sorted(folder.glob("*.json")):
        try:
            row = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # cannot happen with atomic renames; a foreign file is ignored
        rows[row["trial_id"]] = row
    return rows


def check_writable(out: Path | str) -> None:
    """Create ``out`` (and its journal folder) and check that files can be written in it.

    Raises:
        ConfigError: naming the folder and the reason.

    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ROWS).mkdir(exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(
            f"--out: cannot write to {str(out)!r} ({exc.strerror or exc}); give a writable folder"
        ) from None


def _differences(have: dict[str, Any], wanted: dict[str, Any], prefix: str = "") -> list[str]:
    """``"field: <there> there, <now> now"`` for each differing field (nested dicts by key)."""
    out = []
    for k in sorted(set(wanted) | set(have)):
        h, w = have.get(k), wanted.get(k)
        if h == w:
            continue
        if isinstance(h, dict) and isinstance(w, dict):  # e.g. the controller settings
            out += _differences(h, w, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}: {h!r} there, {w!r} now")
    return out


def _prepare_out(out: Path, sweep: SweepConfig, fmt: str) -> dict[str, Any]:
    check_writable(out)
    wanted = sweep.to_dict()
    path = out / RUN_JSON
    if path.exists():
        run = load_run(out)
        have = run.get("sweep", {})
        have = {**{k: v for k, v in LATER_FIELDS.items() if k not in have}, **have}
        diff = _differences(have, wanted)
        if diff:
            shown = "; ".join(diff[:4]) + (f"; {len(diff) - 4} more" if len(diff) > 4 else "")
            raise ConfigError(
                f"--out: {str(out)!r} holds a different sweep ({shown}); re-run with the same "
                "options to resume, or choose another --out"
            )
        run["resumed"] = run.get("resumed", 0) + 1
    else:
        run = {"sweep": wanted, "n_trials": len(sweep), "created": _now()}
    run.update(environment())
    run["format"] = fmt
    atomic_write(path, json.dumps(run, indent=2, default=_json_default))
    return run


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


@dataclass
class SweepResult:
    """What a sweep produced."""

    out: Path
    table: Path
    n_trials: int
    n_run: int
    n_skipped: int
    wall_time: float


def run_sweep(
    sweep: SweepConfig,
    out: Path | str,
    *,
    fmt: str = "parquet",
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run (or resume) ``sweep`` into ``out`` and consolidate the results table.

    Args:
        sweep: The grid.
        out: Results folder (created; resumed when it holds the same sweep).
        fmt: ``"parquet"`` or ``"csv"``.
        backend: ``"local"`` or ``"ray"``.
        workers: Local worker processes (default all cores) / Ray CPUs for a local instance.
        address: Ray cluster address.
        progress: Show a tqdm progress bar with ETA on stderr.
        on_row: Called with each finished row (after it is durably written).

    Returns:
        Paths and counts.

    Raises:
        ConfigError: unwritable ``out``, a different sweep already in ``out``, bad backend.

    """
    if fmt not in schema.FORMATS:
        raise ConfigError(
            f"--format: unknown value {fmt!r}; valid options: {', '.join(schema.FORMATS)}"
        )
    out = Path(out)
    t0 = time.perf_counter()
    address = check_backend(backend, workers, address)  # nothing written for a bad address
    run = _prepare_out(out, sweep, fmt)
    trials = sweep.trials()
    ids = [t.trial_id for t in trials]
    done = {k: v for k, v in read_rows(out).items() if k in set(ids)}
    jobs = [(i, t.to_dict()) for i, t in enumerate(trials) if t.trial_id not in done]
    rows_dir = out / ROWS

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(trials),
            initial=len(trials) - len(jobs),
            unit="trial",
            desc="bench run",
            dynamic_ncols=True,
            file=sys.stderr,
            smoothing=0.1,
        )
    n_run = 0
    try:
        for index, row in run_jobs(jobs, backend=backend, workers=workers, address=address):
            atomic_write(rows_dir / f"{index:06d}-{row['trial_id']}.json", _row_json(row))
            done[row["trial_id"]] = row
            n_run += 1
            if bar is not None:
                bar.set_postfix_str(f"last {row['status']}", refresh=False)
                bar.update(1)
            if on_row is not None:
                on_row(row)
    finally:
        if bar is not None:
            bar.close()

    rows = [done[i] for i in ids if i in done]
    df = schema.to_frame(rows)
    table = out / f"trials.{fmt}"
    schema.write_table(df, table, fmt)
    wall = time.perf_counter() - t0
    run["finished"] = _now()
    run["last_wall_time_s"] = wall
    run["n_trials"] = len(trials)
    run["status_counts"] = df["status"].value_counts().to_dict()
    atomic_write(out / RUN_JSON, json.dumps(run, indent=2, default=_json_default))
    return SweepResult(out, table, len(trials), n_run, len(trials) - len(jobs), wall)
