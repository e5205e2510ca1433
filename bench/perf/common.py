"""What every room of ``bench perf`` shares: blocks timed round-robin, figures, the table.

A figure is a median cost and, above all, a *paired ratio*: the median over repeats (or over
control ticks) of the figure divided by one raw ``mj_step`` of the same model timed right next
to it in the same run. The machine is shared and noisy; a change of load moves both sides of a
pair alike, so the ratios compare across runs and machines far better than the microseconds.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

__all__ = [
    "Block", "Figure", "Proc", "Room", "cpu_seconds", "cpu_used", "format_room", "interleave",
    "load_average", "loop", "paired", "processes", "step_block", "time_block",
]  # fmt: skip

#: Key of the raw ``mj_step`` samples every room pairs its figures with.
STEP = "mj_step"


#: What a raw ``mj_step`` starts from: the full physics state, the controls, the warm start.
SPEC = (mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_CTRL
        | mujoco.mjtState.mjSTATE_WARMSTART)  # fmt: skip


@dataclass(frozen=True)
class Block:
    """One timed block of a round: ``run()`` makes ``calls`` calls; ``setup()`` is untimed.

    A ``run`` that times its calls itself (to leave per-call resets out) returns the time [s].
    """

    run: Callable[[], float | None]
    calls: int
    setup: Callable[[], object] | None = None


@dataclass(frozen=True)
class Figure:
    """One measured figure.

    Attributes:
        key: Stable name (the JSON key; compare runs by it).
        label: Printed label.
        value: Median value in ``unit``.
        unit: ``"us"`` for a cost per call, else e.g. ``"s"``, ``"1/min"``, ``"x"``.
        ratio: Median of the paired ratios to one raw ``mj_step`` (None: not a cost).
        target: Target ratio (or value, for ``unit == "x"``), None when there is none.
    """

    key: str
    label: str
    value: float
    unit: str = "us"
    ratio: float | None = None
    target: float | None = None

    @property
    def met(self) -> bool | None:
        """Whether the target is met (None without a target)."""
        if self.target is None:
            return None
        if self.ratio is not None:
            return self.ratio <= self.target
        return self.value >= self.target


@dataclass
class Room:
    """The figures of one room (``estimators``, ``state``, ``controller``, ``harness``, ...).

    Attributes:
        name: Room name.
        title: One line: model and setting.
        mj_step_us: Median raw ``mj_step`` [us] the ratios are paired with.
        figures: The figures, in print order.
        notes: Lines printed under the table.
        info: Everything else worth keeping in the JSON copy (counts, settings, tables).
        load: 1-min load average before and after the room (filled by :func:`bench.perf.run`).
        wall_s: Wall time of the room [s] (filled by :func:`bench.perf.run`).
    """

    name: str
    title: str
    mj_step_us: float
    figures: list[Figure]
    notes: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    load: tuple[float, float] = (math.nan, math.nan)
    wall_s: float = math.nan

    def figure(self, key: str) -> Figure:
        """The figure named ``key``.

        Raises:
            KeyError: no such figure (the message lists the keys).
        """
        for f in self.figures:
            if f.key == key:
                return f
        raise KeyError(f"{self.name}: no figure {key!r}; keys: {[f.key for f in self.figures]}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: figures keyed by :attr:`Figure.key`."""
        out = {k: v for k, v in asdict(self).items() if k != "figures"}
        out["figures"] = {f.key: {**asdict(f), "met": f.met} for f in self.figures}
        return out


def load_average() -> float:
    """The machine's 1-min load average (NaN where the OS has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


class Proc(NamedTuple):
    """One process as ``/proc/<pid>/stat`` shows it."""

    state: str
    ppid: int
    session: int
    cpu_s: float  # user + system time of all its threads so far [s]


def processes() -> dict[int, Proc]:
    """Every process of the machine now: pid -> :class:`Proc` (empty without ``/proc``)."""
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out = {}
    for d in Path("/proc").glob("[0-9]*"):
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue  # gone meanwhile
        f = stat.rsplit(")", 1)[1].split()  # state ppid pgrp session ... utime stime (11, 12)
        out[int(d.name)] = Proc(f[0], int(f[1]), int(f[3]), (int(f[11]) + int(f[12])) / tick)
    return out


def cpu_seconds(pick: Callable[[int, Proc], bool]) -> dict[int, float]:
    """CPU time so far [s] of the processes for which ``pick(pid, proc)`` holds."""
    return {pid: p.cpu_s for pid, p in processes().items() if pick(pid, p)}


def cpu_used(before: Mapping[int, float], after: Mapping[int, float]) -> float:
    """CPU time [s] used between two :func:`cpu_seconds` (processes started between: all theirs).

    A process that ended between the two is left out (its time is lost).
    """
    return sum(c - before.get(pid, 0.0) for pid, c in after.items())


def loop(fn: Callable[[], object], calls: int, setup: Callable[[], object] | None = None) -> Block:
    """A :class:`Block` calling ``fn`` ``calls`` times."""

    def run() -> None:
        for _ in range(calls):
            fn()

    return Block(run, calls, setup)


def step_block(m: mujoco.MjModel, d0: mujoco.MjData, calls: int) -> Block:
    """A block of ``calls`` raw ``mj_step``, each from ``d0``'s state, each timed alone.

    Every step starts from the same state (``mj_setState``, untimed): stepped on, an
    unactuated robot would fall, and its contacts (and the cost of a step) would change.
    """
    d = mujoco.MjData(m)
    start = np.empty(mujoco.mj_stateSize(m, SPEC))
    mujoco.mj_getState(m, d0, start, SPEC)

    def run() -> float:
        total = 0.0
        for _ in range(calls):
            mujoco.mj_setState(m, d, start, SPEC)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d)
            total += time.perf_counter() - t0
        return total

    return Block(run, calls)


def time_block(b: Block) -> float:
    """Cost of one call [s] of one run of ``b`` (its setup untimed)."""
    if b.setup is not None:
        b.setup()
    t0 = time.perf_counter()
    took = b.run()
    return (time.perf_counter() - t0 if took is None else took) / b.calls


def interleave(blocks: Mapping[str, Block], repeats: int) -> dict[str, np.ndarray]:
    """Time every block once per round, round-robin, for ``repeats`` rounds.

    The order is reversed every other round so that no block always follows the same one.

    Returns:
        name -> (repeats,) cost of one call [s] in each round.
    """
    items = list(blocks.items())
    out: dict[str, list[float]] = {k: [] for k in blocks}
    for r in range(repeats):
        for name, b in items if r % 2 == 0 else items[::-1]:
            out[name].append(time_block(b))
    return {k: np.asarray(v) for k, v in out.items()}


def paired(
    samples: Mapping[str, np.ndarray],
    rows: Sequence[tuple[str, str] | tuple[str, str, float]],
) -> list[Figure]:
    """Figures of ``samples`` (seconds per call), each paired with ``samples["mj_step"]``.

    Args:
        samples: name -> (k,) samples [s]; ``"mj_step"`` holds the paired raw steps.
        rows: ``(key, label)`` or ``(key, label, target ratio)`` per figure, in print order.

    Returns:
        One :class:`Figure` per row: the median [us] and the median of the paired ratios.
    """
    step = samples[STEP]
    figs = []
    for row in rows:
        key, label = row[0], row[1]
        x = samples[key]
        ok = np.isfinite(x) & np.isfinite(step)
        figs.append(Figure(
            key, label, float(np.median(x[ok]) * 1e6) if ok.any() else math.nan,
            ratio=float(np.median(x[ok] / step[ok])) if ok.any() else math.nan,
            target=row[2] if len(row) > 2 else None,  # type: ignore[misc]
        ))  # fmt: skip
    return figs


def _cells(f: Figure) -> tuple[str, str, str, str]:
    value = {"us": f"{f.value:.1f}", "x": f"{f.value:.2f} x"}.get(f.unit, f"{f.value:.3g} {f.unit}")
    ratio = "" if f.ratio is None else f"{f.ratio:.2f}"
    target = "" if f.target is None else f"{f.target:g}"
    met = {None: "", True: "met", False: "NOT met"}[f.met]
    return value, ratio, target, met


def format_room(room: Room) -> str:
    """The room's table: one line per figure, its value, ratio to ``mj_step`` and target.

    A room without figures (skipped: its notes say why) is its title and notes.
    """
    if not room.figures:
        return "\n".join([f"== {room.name}: {room.title} ==", *(f"   {n}" for n in room.notes)])
    lines = [
        f"== {room.name}: {room.title} ==",
        f"   raw mj_step {room.mj_step_us:.2f} us (paired); machine load "
        f"{room.load[0]:.2f} -> {room.load[1]:.2f} (1 min) on {os.cpu_count()} cores; "
        f"{room.wall_s:.1f} s",
        f"   {'':42s}{'value':>12s}{'x mj_step':>11s}{'target':>8s}",
    ]
    for f in room.figures:
        value, ratio, target, met = _cells(f)
        lines.append(f"   {f.label:42s}{value:>12s}{ratio:>11s}{target:>8s}  {met}".rstrip())
    lines += [f"   {n}" for n in room.notes]
    return "\n".join(lines)
