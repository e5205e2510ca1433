"""Room ``ray``: trials per minute per core on a local two-node Ray cluster and in the local pool.

The trials are the harness room's (:mod:`bench.perf.harness`: evenly from the default sweep
grid, each twice over). A cluster of two raylets on this machine, 1 CPU each
(:func:`bench.perf.raycluster.local_cluster`), runs them through
:func:`bench.backends.run_jobs` (``backend="ray"``) and a 2-worker local pool runs them as the
harness room does, alternately (pool, Ray, Ray, pool, ...), each timed next to a block of raw
``mj_step``. Ray's start-up is paid once before, and reported apart, as the pool's is: the
address check, ``ray.init`` shipping the code (``runtime_env``), the node check and one task
per node that starts its worker and compiles the model. The timed calls then run on that
connection (an address given to ``run_jobs`` would re-check it: a one-second subprocess a
sweep pays once, counted in the start-up here).

The figure of issue 13 is the ratio of the two throughputs per core, round by round (median):
Ray within 10 % of the pool, ``ray_over_pool >= 0.9``. It is a wall-time figure, so on a
shared machine it also measures how the kernel shares the cores between the two sides: at load
5-7 on 2 cores the cluster's session got about twice the CPU of the caller's (where the pool's
workers run), at the same CPU time per trial. Hence the second ratio, trials per CPU-minute
used (``ray_over_pool_cpu``; the same target): every process of each side is counted (Ray's
workers, raylets, GCS, agents and driver; the pool's workers and their parent), so Ray's own
overhead is in it, and the scheduler's shares are not. Read the first on an idle machine, the
second on a loaded one. Without Ray installed the room is skipped with a note.
"""

from __future__ import annotations

import logging
import math
import os
import statistics
import time
from contextlib import nullcontext
from typing import Any

import numpy as np

import models

from .. import backends
from ..config import SweepConfig, TrialConfig
from . import harness, raycluster
from .common import Figure, Proc, Room, cpu_seconds, cpu_used, step_block, time_block

__all__ = ["TARGET", "run"]

TARGET = 0.9  # Ray's trials/min per core over the pool's (issue 13: within 10 %)


def _connect(address: str, model: str) -> float:
    """Connect to the cluster as a sweep does and start a warm worker per node; the time [s]."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    t0 = time.perf_counter()
    address = backends.check_address(address)
    with backends.runtime_env() as env:
        ray.init(address=address, runtime_env=env, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING)  # fmt: skip
    nodes = backends.check_nodes()
    warm = ray.remote(num_cpus=1)(harness._warm)
    ray.get([
        warm.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["node"], soft=False))
        .remote(model)
        for n in nodes
    ])  # fmt: skip
    return time.perf_counter() - t0


def _ray(picked: list[tuple[int, TrialConfig]], session: int | None) -> dict[str, Any]:
    """The harness pool's jobs through ``run_jobs`` on the connected cluster.

    CPU: this process's and that of every process of the cluster's ``session`` (workers,
    raylets, GCS, agents).
    """
    jobs = [(i, c.to_dict()) for i, c in picked] * 2
    me = os.getpid()

    def ours(pid: int, p: Proc) -> bool:
        return pid == me or p.session == session

    cpu0, t0 = cpu_seconds(ours), time.perf_counter()
    rows = [row for _, row in backends.run_jobs(jobs, backend="ray")]
    total, cpu = time.perf_counter() - t0, cpu_used(cpu0, cpu_seconds(ours))
    phys = sum((r["sim_time_s"] + r["settle_time_s"]) / r["timestep_s"] for r in rows)
    statuses = sorted({str(r["status"]) for r in rows})
    return {"total": total, "n": len(jobs), "phys": phys, "statuses": statuses,
            "nodes": dict(backends.last_ray_nodes),
            "cpu": cpu}  # fmt: skip


def _skipped(why: str) -> Room:
    return Room("ray", "Ray cluster vs local pool: skipped", math.nan, [], [f"skipped: {why}"])


def run(
    trials: int = 4, rounds: int = 2, *, cluster: raycluster.LocalCluster | None = None,
    sweep: SweepConfig | None = None,
) -> Room:  # fmt: skip
    """Trials/min per core on a two-node local Ray cluster and in a 2-worker pool; their ratio.

    Args:
        trials: Trials per measurement (as the harness room's; each runs twice per round).
        rounds: Measurements of each side, alternating (pool first in even rounds).
        cluster: A running local cluster to use (default: start one and stop it after).
        sweep: Where the trials come from (default: the default sweep, as the harness room).

    Returns:
        The room: ``trials_per_min_ray``, ``trials_per_min_pool`` (per core), ``ray_over_pool``
        (the target); ``trials_per_cpu_min_ray``, ``trials_per_cpu_min_pool``,
        ``ray_over_pool_cpu`` (per CPU-minute used, the target); ``ray_startup``,
        ``pool_startup``, ``cluster_startup`` (when started here). Without Ray: no figures,
        a note.
    """
    try:
        import ray
    except ImportError:
        return _skipped("Ray is not installed (pip install 'pushbench[ray]')")
    why = raycluster.unavailable() if cluster is None else None
    if why is not None:
        return _skipped(why)

    sweep = sweep or SweepConfig()
    picked, model = harness._sample(sweep.trials(), trials), sweep.models[0]
    robot = models.load(model)
    m = robot.model
    m.opt.timestep = picked[0][1].timestep or m.opt.timestep
    block = step_block(m, robot.make_data("stand"), harness.RAW_STEPS)
    workers = 2
    out: dict[str, list[Any]] = {"pool": [], "ray": [], "raw": [], "idle": []}
    t0 = time.perf_counter()
    with raycluster.local_cluster() if cluster is None else nullcontext(cluster) as c:
        cluster_startup = time.perf_counter() - t0
        try:
            startup = _connect(c.address, model)
            cpus = int(ray.cluster_resources().get("CPU", 0))
            for r in range(rounds):
                raw = []
                for side in ("pool", "ray") if r % 2 == 0 else ("ray", "pool"):
                    raw.append(time_block(block))
                    if side == "ray":
                        out["ray"].append(_ray(picked, c.session))
                        continue
                    idle0, t1 = cpu_seconds(lambda pid, p: p.session == c.session), time.time()
                    out["pool"].append(harness._pool(picked, model, workers))
                    idle = cpu_used(idle0, cpu_seconds(lambda pid, p: p.session == c.session))
                    out["idle"].append(idle / (time.time() - t1))
                out["raw"].append(statistics.median(raw))
        finally:
            ray.shutdown()
    raw_s = np.asarray(out["raw"])
    per: dict[str, dict[str, np.ndarray]] = {}
    for name, n in (("ray", cpus), ("pool", workers)):
        x = out[name]
        per[name] = {
            "min": np.array([60.0 * r["n"] / r["total"] / n for r in x]),  # per core
            "x": np.array([r["total"] * n / r["phys"] for r in x]) / raw_s,
            "cpu": np.array([60.0 * r["n"] / r["cpu"] for r in x]),  # per CPU-minute used
        }
    ray_s, pool_s = per["ray"], per["pool"]
    nodes = [len(x["nodes"]) for x in out["ray"]]
    figures = [
        Figure("trials_per_min_ray", f"trials/min/core, Ray ({cpus} CPUs, 2 nodes)",
               float(np.median(ray_s["min"])), "1/min", float(np.median(ray_s["x"]))),
        Figure("trials_per_min_pool", f"trials/min/core, {workers}-worker pool",
               float(np.median(pool_s["min"])), "1/min", float(np.median(pool_s["x"]))),
        Figure("ray_over_pool", "Ray per core / pool per core (wall)",
               float(np.median(ray_s["min"] / pool_s["min"])), "x", target=TARGET),
        Figure("trials_per_cpu_min_ray", "trials per CPU-minute, Ray (all of it)",
               float(np.median(ray_s["cpu"])), "1/min"),
        Figure("trials_per_cpu_min_pool", "trials per CPU-minute, pool (all of it)",
               float(np.median(pool_s["cpu"])), "1/min"),
        Figure("ray_over_pool_cpu", "Ray / pool per CPU-minute used",
               float(np.median(ray_s["cpu"] / pool_s["cpu"])), "x", target=TARGET),
        Figure("ray_startup", "Ray start-up (not above)", startup, "s"),
        Figure("pool_startup", f"pool start-up ({workers} workers, not above)",
               float(np.median([x["startup"] for x in out["pool"]])), "s"),
    ]  # fmt: skip
    if cluster is None:
        figures.append(Figure("cluster_startup", "local cluster start (2 x ray start)",
                              cluster_startup, "s"))  # fmt: skip
    statuses = sorted({s for x in out["ray"] for s in x["statuses"]})
    notes = [
        f"{rounds} rounds of {2 * len(picked)} trials each side; Ray ran trials on "
        f"{'/'.join(map(str, nodes))} nodes; statuses: {', '.join(statuses)}",
        "x: wall per physics step per core over the raw mj_step timed before each side",
        "CPU: Ray's workers, daemons and driver; the pool's workers and parent process (the "
        f"idle cluster used {np.median(out['idle']):.2f} cores while the pool ran)",
        "on a loaded machine the wall ratio also says how the kernel shared the cores between "
        "the two sides; the CPU ratio does not",
    ]
    info = {"trials": [i for i, _ in picked], "rounds": rounds, "workers": workers, "cpus": cpus,
            "per_round": {k: {q: v.tolist() for q, v in d.items()} for k, d in per.items()},
            "ray_nodes": [x["nodes"] for x in out["ray"]], "statuses": statuses,
            "cluster_cpu_during_pool": out["idle"],
            "ray_version": ray.__version__}  # fmt: skip
    title = (f"{'default sweep' if sweep == SweepConfig() else 'sweep'}, {model}, {len(picked)} "
             "trials x 2 per side and round; Ray: a local head + 1 node, 1 CPU each")  # fmt: skip
    return Room("ray", title, float(np.median(raw_s) * 1e6), figures, notes, info)
