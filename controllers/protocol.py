"""The controller interface: what the harness hands a controller each tick and what it gets back.

The harness (``bench.trial``) owns the measurement. Each control tick it extracts the state once
(:class:`models.state.StateExtractor`), evaluates every registered estimator on it, records
both, and then calls the controller::

    ctrl.reset(data, stance)                      # once, at the start pose
    mujoco.mj_step1(m, d)
    state = extractor.extract(d)                  # None when it cannot be built
    points = {name: est.estimate(state) ...}      # every registered estimator
    cmd = ctrl.tick(d, state, points)             # -> Command
    d.ctrl[:] = cmd.ctrl
    mujoco.mj_step2(m, d)

With sensing on (``bench.sensing``: a state delay or joint noise) the ``data`` a controller is
handed is a shadow of the simulation's, holding the sensed joint positions and velocities with
the forward quantities of ``mj_step1`` recomputed and the real clock (``data.time``): only
:attr:`Command.ctrl` reaches the simulation, so a controller must not count on writing the
data it was handed.

A controller never extracts the state or runs an estimator itself: anything that implements
:class:`Controller` gets every estimator column and every score of the results table. A
factory ``f(robot, trial_config) -> Controller`` is registered by name
(:func:`register_controller`) or given as ``module:function``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import mujoco
import numpy as np

from estimators import BalancePoint, CentroidalState
from estimators.errors import ConfigError

__all__ = [
    "CONTROLLERS",
    "Command",
    "Controller",
    "ControllerFactory",
    "get_controller",
    "register_controller",
]

PHASES = ("double", "single_left", "single_right")


@dataclass(kw_only=True)
class Command:
    """What a controller returns from one tick.

    Attributes:
        ctrl: (nu,) actuator controls the harness writes to ``data.ctrl``.
        phase: Contact phase the controller is in: ``"double"``, ``"single_left"`` or
            ``"single_right"`` ("" when it does not say).
        qp_status: ``"ok"``, ``"relaxed"`` or ``"held"`` for a QP controller, else "".
        record: Extra per-tick scalars the controller wants recorded (name -> value); they
            appear in the trial's time series as ``ctrl_<name>``.
    """

    ctrl: np.ndarray
    phase: str = ""
    qp_status: str = ""
    record: Mapping[str, float] = field(default_factory=dict)


@runtime_checkable
class Controller(Protocol):
    """A controller the harness can drive.

    Attributes:
        steps: Step events (``controllers.StepEvent`` or anything with ``foot``,
            ``t_trigger``, ``t_touchdown`` [s] and ``landed`` (3,) [m]); [] for a controller
            that never steps. Only landed ones are scored.
        fallbacks: Counts of degraded ticks, e.g. ``{"relaxed": n, "held": n}`` ({} if none).
        diverged: True once the controller saw a non-finite state (the trial then ends).
    """

    @property
    def steps(self) -> Sequence[Any]:
        """The step events so far (completed and in flight)."""

    @property
    def fallbacks(self) -> Mapping[str, int]:
        """Counts of degraded ticks."""

    @property
    def diverged(self) -> bool:
        """True once the controller saw a non-finite state."""

    def reset(self, data: mujoco.MjData, stance: str) -> None:
        """Take ``data`` (``mj_forward`` done, at the start pose) and the stance name."""

    def tick(
        self,
        data: mujoco.MjData,
        state: CentroidalState | None,
        points: Mapping[str, BalancePoint],
    ) -> Command:
        """One control tick after ``mj_step1``: return the command (never raise)."""


ControllerFactory = Callable[[Any, Any], Controller]
CONTROLLERS: dict[str, ControllerFactory] = {}


def register_controller(name: str) -> Callable[[ControllerFactory], ControllerFactory]:
    """Decorator: register a controller factory ``f(robot, trial_config)`` under ``name``.

    Raises:
        ConfigError: ``name`` is empty or already registered to another factory.
    """

    def deco(factory: ControllerFactory) -> ControllerFactory:
        key = str(name).strip()
        if not key or ":" in key:
            raise ConfigError(
                f"controller name: expected a non-empty name without ':', got {name!r}"
            )
        old = CONTROLLERS.get(key)
        if old is not None and old is not factory:
            raise ConfigError(f"controller name: {key!r} is already registered")
        CONTROLLERS[key] = factory
        return factory

    return deco


def get_controller(spec: str) -> ControllerFactory:
    """Return the factory named ``spec``: a registered name or ``module:function``.

    Raises:
        ConfigError: unknown name (lists the registered ones) or an import that fails.
    """
    if ":" not in spec:
        try:
            return CONTROLLERS[spec]
        except KeyError:
            raise ConfigError(
                f"controller: unknown {spec!r}; valid options: {', '.join(CONTROLLERS)}, "
                "or module:function"
            ) from None
    mod, _, func = spec.partition(":")
    try:
        return getattr(importlib.import_module(mod), func)  # type: ignore[no-any-return]
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"controller: cannot import {spec!r} ({exc})") from None
