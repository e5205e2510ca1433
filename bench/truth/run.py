"""``run_truth(DIR)``: ground truth for every pushed trial of a sweep folder, resumable, parallel.

Folder layout (next to the sweep's own files)::

    DIR/truth.json                 the truth options, versions, machine, timings
    DIR/truth_rows/<index>-<trial_id>-<delay ms>ms.json   one finished state each (the journal)
    DIR/truth.parquet              the consolidated table (bench.truth.schema, validated)

Every pushed trial of the sweep (status not ``error``, magnitude > 0) is a *state*; with several
decision delays, each (trial, delay) is one row. A state's work is a set of tasks on the pool
(the local process pool of :func:`bench.backends.make_pool`, Ray, or this process): first the
prelude (:func:`bench.truth.prelude.prelude`: the no-step counterfactual, the decision states),
then the forced-step rollouts of the search (:mod:`bench.truth.search`), one batch per search
level, each rollout one task (:func:`rollout`: a trial with the controller's forced step). Several
states are in flight at once so that the pool stays busy between a state's batches; the rows do
not depend on the order in which tasks finish (each batch's outcomes go back in batch order).
Identical rollouts (same trial id) run once per run.

Durability and resume as for sweeps: each finished row is written to a temporary file, fsync'ed
and renamed into ``truth_rows/``; running again skips the (trial, delay) pairs that have a row.
Other truth options than the ones in ``truth.json`` are a :class:`ConfigError` naming them
(delays may be added: they are rows of their own).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import estimators
from estimators.errors import ConfigError

from .. import schema as sweep_schema
from ..backends import BACKENDS, THREAD_VARS, check_address, default_workers, make_pool
from ..config import SweepConfig, TrialConfig
from ..sweep import atomic_write, environment, load_run, read_rows
from ..trial import run_forced_trial
from . import schema
from .geometry import Foothold
from .prelude import NoiseConfig, prelude
from .rows import Outcome, assemble, blank, outcome_of_row
from .search import FootSearch, Probe, SearchConfig, search

__all__ = [
    "DEFAULT_WINDOWS",
    "TruthConfig",
    "TruthResult",
    "forced_trial",
    "rollout",
    "run_state",
    "run_truth",
    "sweep_states",
]

ROWS = "truth_rows"
TRUTH_JSON = "truth.json"
#: Call windows after the push start [s]: a call counts at window W when it came within W.
DEFAULT_WINDOWS = (0.05, 0.1, 0.2, 0.5, 1.0)


def _window(v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"windows: expected numbers in [s], got {v!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ConfigError(f"windows: each must be a finite number > 0 [s], got {v!r}")
    return x


@dataclass(frozen=True)
class TruthConfig:
    """Settings of ``bench truth`` (units in brackets).

    Args:
        search: The capture-region search (:class:`SearchConfig`).
        delays: Decision delays after the push end [s]; None: each trial's controller
            ``trigger_hold`` (the earliest an estimator-driven step can lift: 0.02 s).
        windows: Call windows after the push start [s] for the step-call scores.
        noise: State noise on what the estimators see (:class:`NoiseConfig`).
    """

    search: SearchConfig = field(default_factory=SearchConfig)
    delays: tuple[float, ...] | None = None
    windows: tuple[float, ...] = DEFAULT_WINDOWS
    noise: NoiseConfig = field(default_factory=NoiseConfig)

    def __post_init__(self) -> None:
        put = object.__setattr__
        if isinstance(self.search, dict):
            put(self, "search", SearchConfig(**self.search))
        if isinstance(self.noise, dict):
            put(self, "noise", NoiseConfig(**self.noise))
        if self.delays is not None:
            ds = []
            for v in self.delays:
                try:
                    x = float(v)
                except (TypeError, ValueError):
                    raise ConfigError(f"delays: expected numbers in [s], got {v!r}") from None
                if not math.isfinite(x) or x < 0.0:
                    raise ConfigError(f"delays: each must be a finite number >= 0 [s], got {v!r}")
                ds.append(round(x, 6))
            if not ds:
                raise ConfigError("delays: empty; give at least one delay [s] or none (default)")
            put(self, "delays", tuple(dict.fromkeys(ds)))
        ws = tuple(sorted(dict.fromkeys(_window(v) for v in self.windows)))
        if not ws:
            raise ConfigError("windows: empty; give at least one call window [s]")
        put(self, "windows", ws)

    @property
    def horizon(self) -> float:
        """How long after the push start noisy calls are looked for [s] (the largest window)."""
        return max(self.windows)

    def options(self) -> dict[str, Any]:
        """What a journal's rows depend on (everything but the delays)."""
        return {
            "search": self.search.to_dict(),
            "windows": list(self.windows),
            "noise": self.noise.to_dict(),
        }

    def delays_of(self, cfg: TrialConfig) -> tuple[float, ...]:
        """The decision delays of ``cfg`` [s]."""
        if self.delays is not None:
            return self.delays
        return (round(float(cfg.controller.trigger_hold), 6),)


@dataclass
class TruthResult:
    """What :func:`run_truth` produced."""

    out: Path
    table: Path
    n_rows: int
    n_run: int
    n_skipped: int
    n_rollouts: int
    wall_time: float
    df: pd.DataFrame = field(default_factory=pd.DataFrame)


# -- tasks (picklable, module level) -----------------------------------------------------------
def forced_trial(cfg: TrialConfig, foot: str, x: float, y: float, lift: float) -> TrialConfig:
    """``cfg`` with the controller's ground-truth step: ``foot`` to (x, y) [m] at ``lift`` [s].

    ``lift`` is absolute simulation time (settle time + decision time on the trial clock).
    """
    ctrl = dataclasses.replace(
        cfg.controller,
        forced_foot=foot,
        forced_x=float(x),
        forced_y=float(y),
        forced_time=round(float(lift), 9),
    )
    return dataclasses.replace(cfg, stepping=True, controller=ctrl)


def rollout(cfg_dict: dict[str, Any]) -> Outcome:
    """Run one forced-step trial and return its outcome (a picklable task).

    Branched from the state's prelude cached in this worker (:func:`bench.trial.run_forced_trial`:
    the same row as a whole trial, without re-running setup, settle and the push each time).
    """
    return outcome_of_row(run_forced_trial(TrialConfig.from_dict(cfg_dict)).row)


def _prelude_task(
    cfg_dict: dict[str, Any],
    delays: list[float],
    horizon: float,
    noise: dict[str, Any],
    search: dict[str, Any],
) -> dict[str, Any]:
    t0 = time.perf_counter()
    out = prelude(
        cfg_dict, delays, horizon, noise, search["reach"], search["reach_ratio"], search["margin"]
    )
    out["wall_time_s"] = time.perf_counter() - t0
    return out


# -- executors ---------------------------------------------------------------------------------
class _Executor:
    """``submit(fn, *args) -> key``; ``ready()`` blocks until some tasks finished."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        raise NotImplementedError

    def ready(self) -> list[tuple[int, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""


class _Serial(_Executor):
    def __init__(self) -> None:
        self.queue: deque[tuple[int, Callable[..., Any], tuple[Any, ...]]] = deque()
        self.n = 0

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        self.n += 1
        self.queue.append((self.n, fn, args))
        return self.n

    def ready(self) -> list[tuple[int, Any]]:
        key, fn, args = self.queue.popleft()
        try:
            return [(key, fn(*args))]
        except Exception as exc:  # as in a worker: the task's error
            return [(key, exc)]


class _Local(_Executor):
    def __init__(self, workers: int) -> None:
        self.pool: ProcessPoolExecutor = make_pool(workers)
        self.futs: dict[Future[Any], int] = {}
        self.n = 0

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        self.n += 1
        self.futs[self.pool.submit(fn, *args)] = self.n
        return self.n

    def ready(self) -> list[tuple[int, Any]]:
        done, _ = wait(list(self.futs), return_when=FIRST_COMPLETED)
        out = []
        for f in done:
            key = self.futs.pop(f)
            try:
                out.append((key, f.result()))
            except Exception as exc:  # e.g. a worker killed by a crash in native code
                out.append((key, exc))
        return out

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class _Ray(_Executor):
    def __init__(self, workers: int | None, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError(
                "backend: 'ray' is not installed; install it with pip install 'pushbench[ray]' "
                "or use --backend local"
            ) from None
        if address and address not in ("auto", "local"):
            check_address(address)
        self.ray = ray
        self.started = False
        if not ray.is_initialized():
            for var in THREAD_VARS:
                os.environ.setdefault(var, "1")
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                kw["address"] = address
            elif workers:
                kw["num_cpus"] = workers
            try:
                ray.init(**kw)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise ConfigError(
                    f"--address: cannot connect to Ray at {address!r} ({exc})"
                ) from None
            self.started = True
        self.remote: dict[Any, Any] = {}
        self.refs: dict[Any, int] = {}
        self.n = 0

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        if fn not in self.remote:
            self.remote[fn] = self.ray.remote(num_cpus=1)(fn)
        self.n += 1
        self.refs[self.remote[fn].remote(*args)] = self.n
        return self.n

    def ready(self) -> list[tuple[int, Any]]:
        done, _ = self.ray.wait(list(self.refs), num_returns=1)
        out = []
        for ref in done:
            key = self.refs.pop(ref)
            try:
                out.append((key, self.ray.get(ref)))
            except Exception as exc:
                out.append((key, exc))
        return out

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def _executor(backend: str, workers: int | None, address: str | None) -> tuple[_Executor, int]:
    if backend not in BACKENDS:
        raise ConfigError(
            f"backend: unknown value {backend!r}; valid options: {', '.join(BACKENDS)}"
        )
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ConfigError(f"--workers: must be an integer >= 1, got {workers!r}")
    if backend == "ray":
        ex = _Ray(workers, address)
        n = int(workers or ex.ray.cluster_resources().get("CPU", 1))
        return ex, max(1, n)
    n = int(workers or default_workers())
    return (_Serial(), 1) if n == 1 else (_Local(n), n)


# -- one state ---------------------------------------------------------------------------------
@dataclass(eq=False)
class _Decision:
    delay: float
    dec: dict[str, Any]
    gen: Any = None
    batch: list[Probe] = field(default_factory=list)
    keys: list[str] = field(default_factory=list)
    found: dict[str, FootSearch] | None = None
    row: dict[str, Any] | None = None


@dataclass(eq=False)
class _State:
    base: dict[str, Any]
    cfg: TrialConfig
    delays: tuple[float, ...]
    pre: dict[str, Any] | None = None
    decisions: list[_Decision] = field(default_factory=list)
    outcomes: dict[Probe, Outcome] = field(default_factory=dict)


def _base_columns(row: dict[str, Any], cfg: TrialConfig, noise: NoiseConfig) -> dict[str, Any]:
    """The row's identity, the sweep trial's own outcome, the noise levels."""
    ests = estimators.available()
    landed = row.get("ref_kind") == "step"
    call = row.get(f"{cfg.estimator}_step_call_s")
    return {
        "trial_id": str(row["trial_id"]),
        "index": int(row["index"]),
        "model": cfg.model,
        "stance": cfg.stance,
        "estimator": cfg.estimator,
        "policy": cfg.policy,
        "stepping": bool(cfg.stepping),
        "push_kind": cfg.push.kind,
        "direction_deg": float(cfg.push.direction),
        "magnitude": float(cfg.push.magnitude),
        "magnitude_unit": cfg.push.unit,
        "push_dv_mps": _f(row.get("push_dv_mps")),
        "push_start_s": float(cfg.push.start),
        "push_duration_s": float(cfg.push.duration if cfg.push.kind == "force" else 0.0),
        "seed": int(cfg.seed),
        "orig_status": str(row.get("status")),
        "orig_stepped": _b(row.get("stepped")),
        "orig_landed_x": _f(row.get("ref_x")) if landed else math.nan,
        "orig_landed_y": _f(row.get("ref_y")) if landed else math.nan,
        "orig_call_s": _f(call),
        "noise_com_m": noise.com,
        "noise_com_vel_mps": noise.com_vel,
        "noise_angmom": noise.angular_momentum,
        "noise_cop_m": noise.cop,
        "noise_seed": noise.seed,
        "_ests": ests,
    }


def _f(v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def _b(v: Any) -> bool | None:
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return None
    return bool(v)


def _start_row(st: _State, d: _Decision, cfg: TruthConfig) -> dict[str, Any]:
    base = dict(st.base)
    names = base.pop("_ests")
    pre = st.pre or {}
    row = blank(base, list(pre.get("calls") or names))
    row["decision_delay_s"] = d.delay
    row["settle_time_s"] = _f(pre.get("settle_time_s"))
    row["nostep_status"] = pre.get("nostep_status")
    row["step_needed"] = pre.get("step_needed")
    row["truth_wall_s"] = _f(pre.get("wall_time_s"))
    for e, v in (pre.get("calls") or {}).items():
        row[f"{e}_call_s"] = _f(v)
    for e, v in (pre.get("noisy_calls") or {}).items():
        row[f"{e}_noisy_call_s"] = _f(v)
    dec = d.dec
    if "com" in dec:
        row.update(
            decision_time_s=dec["t_s"],
            com_x=dec["com"][0],
            com_y=dec["com"][1],
            com_vel_x=dec["com_vel"][0],
            com_vel_y=dec["com_vel"][1],
            omega=dec["omega"],
            xi_x=dec["icp"][0],
            xi_y=dec["icp"][1],
            reach_m=dec["reach"],
        )
        call = row["orig_call_s"]
        hold = st.cfg.controller.trigger_hold
        t_push = float(st.cfg.push.start)
        early = (
            bool(row["orig_stepped"])
            and math.isfinite(call)
            and (t_push + call + hold < dec["t_s"] - 1e-9)
        )
        row["orig_early_step"] = early
    return row


def _finish(st: _State, d: _Decision, cfg: TruthConfig, found: dict[str, FootSearch]) -> None:
    row = _start_row(st, d, cfg)
    assert st.pre is not None
    notes = []
    settle = [o["settle_time_s"] for o in st.outcomes.values()]
    if any(abs(v - row["settle_time_s"]) > 1e-9 for v in settle if math.isfinite(v)):
        notes.append("a rollout settled differently from the counterfactual (forced time off)")
    bad = sorted({o["message"] for o in st.outcomes.values() if o["status"] == "error"})
    if bad:
        notes.append(f"rollout errors: {bad[0][:200]}")
    d.row = assemble(row, st.pre, d.dec, found, st.outcomes, cfg.search.cell)
    d.row["status"] = "ok"
    d.row["message"] = "; ".join(notes)


def _no_decision(st: _State, d: _Decision, cfg: TruthConfig, status: str, why: str) -> None:
    row = _start_row(st, d, cfg)
    row["status"], row["message"] = status, " ".join(why.split())[:500]
    d.row = row


def _start_search(st: _State, d: _Decision, cfg: TruthConfig) -> None:
    dec = d.dec
    fhs = {f: Foothold.from_dict(v) for f, v in dec["footholds"].items()}
    seeds = {f: [np.asarray(p, float) for p in v] for f, v in dec["seeds"].items()}
    landed = np.array([_f(st.base.get("orig_landed_x")), _f(st.base.get("orig_landed_y"))])
    if np.all(np.isfinite(landed)):  # where the sweep trial's first step landed: second seed
        for f in seeds:
            seeds[f].insert(1, landed)
    d.gen = search(fhs, seeds, cfg.search)
    _advance(d, None)


def _advance(d: _Decision, results: list[bool] | None) -> None:
    """Send ``results`` (None: start) and keep the next batch, or the final result."""
    try:
        d.batch = next(d.gen) if results is None else d.gen.send(results)
    except StopIteration as stop:
        d.batch, d.found = [], stop.value


def run_state(
    row: dict[str, Any],
    cfg_trial: TrialConfig,
    cfg: TruthConfig,
    execute: Callable[[list[dict[str, Any]]], list[Outcome]] | None = None,
) -> list[dict[str, Any]]:
    """The truth rows of one state in this process (every delay), e.g. for tests and scripts.

    Args:
        row: The sweep trial's results row (``trial_id``, ``index``, ``status``, ...).
        cfg_trial: Its configuration.
        cfg: Truth settings.
        execute: Runs a batch of rollout configurations (dicts) and returns their outcomes in
            order; default: one after the other here.

    Returns:
        One truth row per decision delay.
    """
    run = execute or (lambda jobs: [rollout(j) for j in jobs])
    st = _new_state(row, cfg_trial, cfg)
    st.pre = _prelude_task(
        cfg_trial.to_dict(), list(st.delays), cfg.horizon, cfg.noise.to_dict(), cfg.search.to_dict()
    )
    out = []
    for d in _open_decisions(st, cfg):
        while d.row is None:
            jobs = _jobs(st, d)
            todo = [(k, j) for k, j in jobs if k not in st.outcomes]
            for (p, _), o in zip(todo, run([j for _, j in todo]), strict=True):
                st.outcomes[p] = o
            _step(st, d, cfg)
        out.append(d.row)
    return out


def _new_state(row: dict[str, Any], cfg_trial: TrialConfig, cfg: TruthConfig) -> _State:
    return _State(_base_columns(row, cfg_trial, cfg.noise), cfg_trial, cfg.delays_of(cfg_trial))


def _open_decisions(st: _State, cfg: TruthConfig) -> list[_Decision]:
    """The state's decisions after its prelude; those with nothing to search get their row."""
    pre = st.pre or {}
    decs = pre.get("decisions") or [{"delay_s": d} for d in st.delays]
    st.decisions = [
        _Decision(float(dd.get("delay_s", d)), dd) for d, dd in zip(st.delays, decs, strict=False)
    ]
    for d in st.decisions:
        if "error" in pre:
            _no_decision(st, d, cfg, "error", pre["error"])
        elif "reason" in d.dec:
            _no_decision(st, d, cfg, "no_decision", d.dec["reason"])
        else:
            _start_search(st, d, cfg)
            if not d.batch:
                _finish(st, d, cfg, d.found or {})
    return st.decisions


def _jobs(st: _State, d: _Decision) -> list[tuple[Probe, dict[str, Any]]]:
    lift = float(st.pre["settle_time_s"]) + float(d.dec["t_s"])  # type: ignore[index]
    return [(p, forced_trial(st.cfg, p.foot, p.x, p.y, lift).to_dict()) for p in d.batch]


def _counts(o: Outcome, p: Probe, tol: float) -> bool:
    """A rollout counts as recovering: at rest, the foot landed within ``tol`` of its target."""
    if not o["recovered"]:
        return False
    lx, ly = float(o["landed_x"]), float(o["landed_y"])
    return math.isfinite(lx) and math.hypot(lx - p.x, ly - p.y) <= tol


def _step(st: _State, d: _Decision, cfg: TruthConfig) -> None:
    """The batch's outcomes are in: advance the search; finish the row when it is done."""
    _advance(d, [_counts(st.outcomes[p], p, cfg.search.landing_tol) for p in d.batch])
    if not d.batch:
        _finish(st, d, cfg, d.found or {})


# -- the folder --------------------------------------------------------------------------------
def sweep_states(out: Path | str) -> list[tuple[dict[str, Any], TrialConfig]]:
    """The pushed trials of a sweep folder and their configurations, in sweep order.

    Raises:
        ConfigError: no sweep table or journal, or no run.json to rebuild the trials from.
    """
    out = Path(out)
    if not out.is_dir():
        raise ConfigError(f"truth: no such results folder {str(out)!r}")
    try:
        df = sweep_schema.read_table(out)
        rows = df.to_dict("records")
    except sweep_schema.ResultsSchemaError:
        raise
    except ConfigError:
        journal = read_rows(out)
        if not journal:
            raise
        rows = list(journal.values())
    run = load_run(out)
    if "sweep" not in run:
        raise ConfigError(f"truth: {str(out / 'run.json')!r} holds no sweep configuration")
    sweep = SweepConfig.from_dict(run["sweep"])
    states = []
    for r in sorted(rows, key=lambda r: int(r["index"])):
        if r["status"] == "error" or not float(r["magnitude"]) > 0.0:
            continue
        cfg = sweep.trial(
            str(r["model"]),
            str(r["stance"]),
            str(r["policy"]),
            str(r["estimator"]),
            bool(r["stepping"]),
            float(r["direction_deg"]),
            float(r["magnitude"]),
            int(r["seed"]),
        )
        if cfg.trial_id != r["trial_id"]:
            raise ConfigError(
                f"truth: trial {r['trial_id']} (index {r['index']}) cannot be rebuilt from "
                f"run.json (got id {cfg.trial_id}); was the sweep run by another version?"
            )
        states.append(({k: (None if v is pd.NA else v) for k, v in r.items()}, cfg))
    return states


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is pd.NA:
        return None
    return v


def _row_file(row: dict[str, Any]) -> str:
    ms = f"{float(row['decision_delay_s']) * 1e3:g}".replace(".", "p")
    return f"{int(row['index']):06d}-{row['trial_id']}-{ms}ms.json"


def read_truth_rows(out: Path | str) -> dict[tuple[str, float], dict[str, Any]]:
    """Finished rows in ``out/truth_rows``: (trial_id, delay) -> row (unreadable files skipped)."""
    folder = Path(out) / ROWS
    rows: dict[tuple[str, float], dict[str, Any]] = {}
    if not folder.is_dir():
        return rows
    for f in sorted(folder.glob("*.json")):
        try:
            r = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        rows[(str(r["trial_id"]), round(float(r["decision_delay_s"]), 6))] = r
    return rows


def _prepare(out: Path, cfg: TruthConfig) -> dict[str, Any]:
    try:
        (out / ROWS).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"truth: cannot write to {str(out)!r} ({exc.strerror or exc})") from None
    path = out / TRUTH_JSON
    want = cfg.options()
    if path.is_file():
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"truth: cannot read {str(path)!r} ({exc})") from None
        have = doc.get("options", {})
        diff = []
        for k in sorted(set(want) | set(have)):
            a, b = have.get(k), want.get(k)
            if isinstance(a, dict) and isinstance(b, dict):
                diff += [
                    f"{k}.{s}: {a.get(s)!r} there, {b.get(s)!r} now"
                    for s in sorted(set(a) | set(b))
                    if a.get(s) != b.get(s)
                ]
            elif a != b:
                diff.append(f"{k}: {a!r} there, {b!r} now")
        if diff:
            raise ConfigError(
                f"truth: {str(out)!r} holds truth rows of other options ({'; '.join(diff[:3])}); "
                f"re-run with the same options to resume, or remove {ROWS}/ and {TRUTH_JSON}"
            )
        doc["resumed"] = int(doc.get("resumed", 0)) + 1
    else:
        doc = {"options": want, "created": _now()}
    doc.update(environment())
    atomic_write(path, json.dumps(doc, indent=2, default=_plain))
    return doc


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def run_truth(
    out: Path | str,
    config: TruthConfig | None = None,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    trial_ids: list[str] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> TruthResult:
    """Compute (or resume) the ground truth of every pushed trial of the sweep folder ``out``.

    Args:
        out: A sweep's results folder (``bench run --out DIR``).
        config: Truth settings (default :class:`TruthConfig`).
        backend: ``"local"`` (process pool; this process when ``workers == 1``) or ``"ray"``.
        workers: Local pool size (default: all cores) / Ray CPUs of a local instance.
        address: Ray cluster address.
        progress: A tqdm bar over the rows on stderr.
        trial_ids: Only these trials (default: every pushed trial).
        on_row: Called with each finished row (after it is durably written).

    Returns:
        Paths and counts; ``df`` is the validated table.

    Raises:
        ConfigError: not a sweep folder, other truth options already in ``out``, a bad backend.
    """
    cfg = config or TruthConfig()
    out = Path(out)
    t0 = time.perf_counter()
    states = sweep_states(out)
    if trial_ids is not None:
        want = set(trial_ids)
        unknown = sorted(want - {r["trial_id"] for r, _ in states})
        if unknown:
            raise ConfigError(f"truth: unknown or unpushed trial ids {unknown[:3]} in {str(out)!r}")
        states = [s for s in states if s[0]["trial_id"] in want]
    doc = _prepare(out, cfg)
    done = read_truth_rows(out)
    keys = [(r["trial_id"], d) for r, c in states for d in cfg.delays_of(c)]
    todo: deque[_State] = deque()
    for r, c in states:
        st = _new_state(r, c, cfg)
        st.delays = tuple(d for d in st.delays if (r["trial_id"], d) not in done)
        if st.delays:
            todo.append(st)
    n_todo = sum(len(s.delays) for s in todo)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(keys),
            initial=len(keys) - n_todo,
            unit="state",
            desc="bench truth",
            dynamic_ncols=True,
            file=sys.stderr,
        )
    n_run, n_roll = 0, 0

    def emit(row: dict[str, Any]) -> None:
        nonlocal n_run
        atomic_write(
            out / ROWS / _row_file(row),
            json.dumps({k: _plain(v) for k, v in row.items()}, allow_nan=False),
        )
        done[(row["trial_id"], round(float(row["decision_delay_s"]), 6))] = row
        n_run += 1
        if bar is not None:
            bar.set_postfix_str(f"{row['status']}, {row['n_rollouts']} rollouts", refresh=False)
            bar.update(1)
        if on_row is not None:
            on_row(row)

    if todo:
        ex, n_workers = _executor(backend, workers, address)
        try:
            n_roll = _schedule(ex, n_workers, todo, cfg, emit)
        finally:
            ex.close()
            if bar is not None:
                bar.close()
    elif bar is not None:
        bar.close()
    rows = [done[k] for k in keys if k in done]
    df = schema.to_frame(rows)
    table = schema.write_truth(df, out / schema.TRUTH_FILE)
    wall = time.perf_counter() - t0
    doc.update(
        finished=_now(),
        last_wall_time_s=wall,
        n_rows=len(rows),
        last_rollouts=n_roll,
        status_counts=df["status"].value_counts().to_dict() if len(df) else {},
    )
    atomic_write(out / TRUTH_JSON, json.dumps(doc, indent=2, default=_plain))
    return TruthResult(out, table, len(rows), n_run, len(keys) - n_todo, n_roll, wall, df)


def _schedule(
    ex: _Executor,
    n_workers: int,
    todo: deque[_State],
    cfg: TruthConfig,
    emit: Callable[[dict[str, Any]], None],
) -> int:
    """Keep the pool busy across states; emit each row as its search finishes."""
    tasks: dict[int, tuple[str, Any]] = {}  # key -> ("prelude", state) | ("rollout", rollout id)
    waiting: dict[str, list[tuple[_State, Probe]]] = {}  # rollout trial id -> who waits for it
    cache: dict[str, Outcome] = {}
    active: list[_State] = []
    n_roll = 0
    target = 2 * n_workers

    def submit_batch(st: _State, d: _Decision) -> None:
        nonlocal n_roll
        for p, job in _jobs(st, d):
            if p in st.outcomes:
                continue
            rid = TrialConfig.from_dict(job).trial_id
            if rid in cache:
                st.outcomes[p] = cache[rid]
                continue
            if rid not in waiting:
                waiting[rid] = []
                tasks[ex.submit(rollout, job)] = ("rollout", rid)
                n_roll += 1
            waiting[rid].append((st, p))

    def settle(st: _State) -> None:
        """Advance every decision of ``st`` whose batch is complete; emit finished rows."""
        progressed = True
        while progressed:
            progressed = False
            for d in st.decisions:
                if d.row is not None or d.gen is None:
                    continue
                if all(p in st.outcomes for p in d.batch):
                    _step(st, d, cfg)
                    progressed = True
                    if d.row is None:
                        submit_batch(st, d)
        for d in st.decisions:
            if d.row is not None and not d.keys:
                d.keys = ["emitted"]
                emit(d.row)
        opened = st.pre is not None and st.decisions
        if opened and all(d.row is not None for d in st.decisions) and st in active:
            active.remove(st)

    while todo or active:
        while todo and (len(tasks) < target or not active) and len(active) < n_workers + 2:
            st = todo.popleft()
            active.append(st)
            tasks[
                ex.submit(
                    _prelude_task,
                    st.cfg.to_dict(),
                    list(st.delays),
                    cfg.horizon,
                    cfg.noise.to_dict(),
                    cfg.search.to_dict(),
                )
            ] = ("prelude", st)
        if not tasks:
            break
        for key, res in ex.ready():
            kind, what = tasks.pop(key)
            if kind == "prelude":
                st = what
                if isinstance(res, Exception):
                    res = {"error": f"prelude failed: {type(res).__name__}: {res}", "decisions": []}
                st.pre = res
                _open_decisions(st, cfg)
                for d in st.decisions:
                    if d.row is None:
                        submit_batch(st, d)
                settle(st)
            else:
                if isinstance(res, Exception):
                    res = {
                        "status": "error",
                        "recovered": False,
                        "n_steps": None,
                        "landed_x": math.nan,
                        "landed_y": math.nan,
                        "settle_time_s": math.nan,
                        "wall_time_s": 0.0,
                        "message": f"worker failed: {type(res).__name__}: {res}",
                    }
                cache[what] = res
                for st, p in waiting.pop(what):
                    st.outcomes[p] = res
                for st in list(active):
                    settle(st)
    return n_roll


def iter_rows(df: pd.DataFrame) -> Iterator[dict[str, Any]]:
    """The rows of a truth table as dicts (NA -> None)."""
    for r in df.to_dict("records"):
        yield {k: (None if v is pd.NA else v) for k, v in r.items()}
