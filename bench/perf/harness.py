"""Room ``harness``: what a trial of the default sweep costs, serially and in a 2-worker pool.

Trials are taken evenly from the default sweep grid (:class:`bench.config.SweepConfig`) and run
with :func:`bench.trial.run_trial`, one after the other in this process; before each, a block of
raw ``mj_step`` of the same model is timed, so every trial's cost per physics step is paired
with the steps timed next to it. Then a local pool (:func:`bench.backends.make_pool`) runs the
same trials twice over (as many per worker as the serial run had), after a warm-up that pays the
workers' start-up (interpreter, imports, model compile), reported apart. The speed-up is the
serial time per trial over the pool's; on a shared machine it is bounded by the idle cores, so
read it next to the load average.
"""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

import numpy as np

import models

from ..backends import default_workers, make_pool, work
from ..config import SweepConfig, TrialConfig
from ..trial import run_trial
from .common import Figure, Proc, Room, cpu_seconds, cpu_used, step_block, time_block

__all__ = ["TARGET_SPEEDUP", "run"]

TARGET_SPEEDUP = 1.8  # 2 workers / 1 on an idle machine (issue 13)
RAW_STEPS = 500  # raw mj_step per paired block


def _warm(model: str) -> None:
    """Compile the model once in a pool worker (its imports came with this module)."""
    models.load(model)


def _sample(trials: list[TrialConfig], k: int) -> list[tuple[int, TrialConfig]]:
    idx = np.unique(np.linspace(0, len(trials) - 1, min(k, len(trials))).round().astype(int))
    return [(int(i), trials[int(i)]) for i in idx]


def _serial(picked: list[tuple[int, TrialConfig]], model: str) -> dict[str, Any]:
    robot = models.load(model)
    m = robot.model
    m.opt.timestep = picked[0][1].timestep or m.opt.timestep
    block = step_block(m, robot.make_data("stand"), RAW_STEPS)
    out: dict[str, list[Any]] = {k: [] for k in ("raw", "wall", "cpu", "phys", "status")}
    t0 = time.perf_counter()
    for i, cfg in picked:
        out["raw"].append(time_block(block))
        c0 = time.process_time()
        row = run_trial(cfg, i).row
        out["cpu"].append(time.process_time() - c0)
        out["wall"].append(row["wall_time_s"])
        out["phys"].append((row["sim_time_s"] + row["settle_time_s"]) / row["timestep_s"])
        out["status"].append(row["status"] if row["status"] != "error" else row["message"])
    res: dict[str, Any] = {k: np.asarray(v) for k, v in out.items() if k != "status"}
    res["status"], res["total"] = out["status"], time.perf_counter() - t0
    res["block"] = block
    return res


def _pool(picked: list[tuple[int, TrialConfig]], model: str, workers: int) -> dict[str, float]:
    """The jobs of ``picked`` twice over on a warm pool: wall and CPU (this process + workers)."""
    jobs = [(i, c.to_dict()) for i, c in picked] * 2
    me = os.getpid()

    def mine(pid: int, p: Proc) -> bool:
        return pid == me or p.ppid == me

    t0 = time.perf_counter()
    with make_pool(workers) as ex:
        list(ex.map(_warm, [model] * workers))
        startup = time.perf_counter() - t0
        cpu0, t0 = cpu_seconds(mine), time.perf_counter()
        rows = [row for _, row in ex.map(work, [j[0] for j in jobs], [j[1] for j in jobs])]
        total, cpu = time.perf_counter() - t0, cpu_used(cpu0, cpu_seconds(mine))
    phys = sum((r["sim_time_s"] + r["settle_time_s"]) / r["timestep_s"] for r in rows)
    return {"startup": startup, "total": total, "n": len(jobs), "phys": phys, "cpu": cpu}


def run(trials: int = 4, workers: int = 2) -> Room:
    """Trial cost per physics step, trials/min/worker (serial, pool), the speed-up.

    Args:
        trials: Trials per measurement (taken evenly from the default sweep grid).
        workers: Pool size of the parallel measurement.

    Returns:
        The room: ``trial_wall``, ``trial_cpu``, ``trials_per_min_serial``,
        ``trials_per_min_pool``, ``speedup`` (the target), ``pool_startup``, ``sweep_wall``.
    """
    sweep = SweepConfig()
    grid = sweep.trials()
    picked, model = _sample(grid, trials), sweep.models[0]
    s = _serial(picked, model)
    raw_before = time_block(s["block"])
    p = _pool(picked, model, workers)
    raw = statistics.median([raw_before, time_block(s["block"])])  # around the pool
    per_phys = s["wall"] / s["phys"] / s["raw"]  # paired, per trial
    serial_trial, pool_trial = s["total"] / len(picked), p["total"] / p["n"]
    cores = default_workers()
    figures = [
        Figure("trial_wall", "trial wall time (median; x: per physics step)",
               float(np.median(s["wall"])), "s", float(np.median(per_phys))),
        Figure("trial_cpu", "trial CPU time (median; x: per physics step)",
               float(np.median(s["cpu"])), "s", float(np.median(s["cpu"] / s["phys"] / s["raw"]))),
        Figure("trials_per_min_serial", "trials/min/worker, serial", 60.0 / serial_trial,
               "1/min", float(s["total"] / s["phys"].sum() / np.median(s["raw"]))),
        Figure("trials_per_min_pool", f"trials/min/worker, {workers}-worker pool",
               60.0 / pool_trial / workers, "1/min", p["total"] * workers / p["phys"] / raw),
        Figure("speedup", f"{workers}-worker speed-up", serial_trial / pool_trial, "x",
               target=TARGET_SPEEDUP if workers == 2 else None),
        Figure("pool_startup", f"pool start-up ({workers} workers, not above)", p["startup"], "s"),
        Figure("sweep_wall", f"default sweep ({len(grid)} trials), est. on {cores} cores",
               p["startup"] + len(grid) * pool_trial * workers / cores, "s"),
    ]  # fmt: skip
    notes = [f"statuses: {', '.join(map(str, s['status']))}; x: cost per physics step over "
             "the raw mj_step timed next to it (pool: around it)"]  # fmt: skip
    info = {"trials": [i for i, _ in picked], "statuses": s["status"], "workers": workers,
            "cores": cores, "sweep_trials": len(grid)}  # fmt: skip
    title = (
        f"default sweep, {sweep.models[0]}, at most {sweep.duration or 'push start + 4'} s "
        f"simulated, timestep {sweep.timestep or 'of the model'}, control "
        f"{sweep.control_rate or 'every physics step'}; {len(picked)} trials"
    )
    return Room("harness", title, float(np.median(s["raw"]) * 1e6), figures, notes, info)
