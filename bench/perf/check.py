"""Torque equivalence of a performance change: record a few trials' torques, compare later.

A speed-up of the control tick must not change what the controller does. ``bench perf
--record-torques FILE`` runs :data:`TRIALS` (short trials that stand, get pushed and step, on
both registered models and in single support) and keeps every tick's torques (the
controller's ``Command.tau`` when it has one, else ``ctrl``), every estimator's point and
step flag, and each trial's outcome, in one ``.npz`` file; ``bench perf --check-torques FILE``
runs them again on the code as it is now and compares: the largest torque difference relative
to the trial's peak torque (:data:`TOL`), the largest estimator point difference, and the
outcome (status, stop reason, steps, simulated time). Keep the file out of the repository
(it belongs to one version of the code and one machine's floating point).

The closed loop amplifies rounding (a 1e-15 relative change of the QP moves the torques by
O(1) after a push), so a change that is not bit-exact fails this check by design; such a
change must be argued another way (the same QPs replayed, the sweep's outcomes).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import controllers
from estimators.errors import ConfigError

from ..config import PushConfig, TrialConfig
from ..trial import run_trial

__all__ = ["TOL", "TRIALS", "compare", "record"]

#: Largest accepted torque difference, relative to the trial's peak torque.
TOL = 1e-9

#: name -> trial: stepping, an oblique force push, single support, the compact model.
TRIALS: dict[str, TrialConfig] = {
    "atlas_step": TrialConfig(
        model="atlas", duration=2.0, push=PushConfig(kind="velocity", magnitude=0.6, start=0.3)
    ),
    "atlas_force_60deg": TrialConfig(
        model="atlas",
        duration=1.5,
        push=PushConfig(
            kind="force", magnitude=0.4, magnitude_unit="m/s", direction=60, duration=0.1,
            start=0.2,
        ),
    ),
    "atlas_single_support": TrialConfig(
        model="atlas",
        stance="left",
        duration=1.2,
        push=PushConfig(kind="velocity", magnitude=0.45, start=0.2),
    ),
    "compact_step": TrialConfig(
        model="compact", duration=1.5, push=PushConfig(kind="velocity", magnitude=0.5, start=0.2)
    ),
}


class _Recording:
    """A controller that records what the wrapped one commands and sees, tick by tick."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.tau: list[np.ndarray] = []
        self.points: list[np.ndarray] = []
        self.flags: list[list[bool]] = []

    def reset(self, data: Any, stance: str = "double") -> None:
        self.inner.reset(data, stance)

    def tick(self, data: Any, state: Any, points: Any) -> Any:
        cmd = self.inner.tick(data, state, points)
        self.tau.append(np.array(getattr(cmd, "tau", cmd.ctrl), dtype=float))
        names = sorted(points)
        self.points.append(np.concatenate([np.asarray(points[n].point, float) for n in names])
                           if names else np.zeros(0))  # fmt: skip
        self.flags.append([bool(points[n].step_required) for n in names])
        return cmd

    @property
    def steps(self) -> Any:
        return self.inner.steps

    @property
    def fallbacks(self) -> Any:
        return self.inner.fallbacks

    @property
    def diverged(self) -> bool:
        return bool(self.inner.diverged)


@dataclass
class _Run:
    tau: np.ndarray
    points: np.ndarray
    flags: np.ndarray
    outcome: list[str]


def _run(cfg: TrialConfig) -> _Run:
    box: list[_Recording] = []

    def factory(robot: Any, trial: Any) -> _Recording:
        box.append(_Recording(controllers.get_controller(cfg.controller_name)(robot, trial)))
        return box[-1]

    row = run_trial(cfg, controller_factory=factory).row
    rec = box[-1]
    outcome = [str(row[k]) for k in ("status", "stop_reason", "n_steps", "sim_time_s")]
    return _Run(np.array(rec.tau), np.array(rec.points), np.array(rec.flags), outcome)


def record(path: str | Path) -> list[str]:
    """Run :data:`TRIALS` and write their torques, points and outcomes to ``path`` (``.npz``).

    Returns:
        One line per trial (outcome and number of ticks).

    Raises:
        ConfigError: ``path`` cannot be written.
    """
    arrays: dict[str, np.ndarray] = {}
    lines = []
    for name, cfg in TRIALS.items():
        r = _run(cfg)
        arrays |= {f"{name}/tau": r.tau, f"{name}/points": r.points, f"{name}/flags": r.flags,
                   f"{name}/outcome": np.array(r.outcome)}  # fmt: skip
        lines.append(f"{name}: {' '.join(r.outcome)}, {len(r.tau)} ticks recorded")
    try:
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
    except OSError as exc:
        raise ConfigError(f"--record-torques: cannot write '{path}' ({exc.strerror})") from None
    return lines


def compare(path: str | Path) -> tuple[bool, list[str]]:
    """Run :data:`TRIALS` again and compare with the recording in ``path``.

    Returns:
        ``(ok, lines)``: ok when every trial has the same number of ticks and outcome and its
        torques are within :data:`TOL` of its peak torque; one line per trial.

    Raises:
        ConfigError: ``path`` cannot be read or holds no recording of these trials.
    """
    try:
        ref = np.load(path)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--check-torques: cannot read '{path}' ({exc})") from None
    ok, lines = True, []
    for name, cfg in TRIALS.items():
        if f"{name}/tau" not in ref:
            raise ConfigError(f"--check-torques: '{path}' has no trial {name!r} (record again)")
        a, r = ref[f"{name}/tau"], _run(cfg)
        n = min(len(a), len(r.tau))
        peak = float(np.max(np.abs(a))) if a.size else 0.0
        dev = float(np.max(np.abs(a[:n] - r.tau[:n]))) / peak if n and peak > 0 else 0.0
        pa = ref[f"{name}/points"][:n]
        pdev = float(np.max(np.abs(pa - r.points[:n]))) if pa.size else 0.0
        flags = int(np.sum(ref[f"{name}/flags"][:n] != r.flags[:n]))
        same = list(ref[f"{name}/outcome"]) == r.outcome and len(a) == len(r.tau)
        good = same and dev <= TOL
        ok &= good
        verdict = "ok" if good else "DIFFERENT"
        lines.append(f"{name}: max |dtau|/peak {dev:.3e}, max |d point| {pdev:.3e} m, "
                     f"{flags} step-flag changes, {len(r.tau)} vs {len(a)} ticks, outcome "
                     f"{'same' if same else 'DIFFERENT'}: {verdict}")  # fmt: skip
    return ok, lines
