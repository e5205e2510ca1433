"""Applying a push to a MuJoCo simulation, and what it amounts to (impulse, implied COM dv).

Two kinds (``PushConfig.kind``):

- ``force``: a horizontal force ``F`` along the push direction, written into
  ``data.xfrc_applied[body, :3]`` for every physics step whose start time lies in
  ``[start, start + duration)``, zero otherwise. ``xfrc_applied`` acts at the body's centre of
  mass (MuJoCo convention) and persists until cleared, so it is cleared when the push ends.
  The impulse is ``F * n_steps * timestep`` with ``n_steps = max(1, round(duration / timestep))``
  (exact for the discrete simulation). ``F`` is ``magnitude`` for ``magnitude_unit = "N"``; for
  ``"m/s"`` it is the force whose impulse gives the whole robot that COM velocity change,
  ``F = magnitude * mass / (n_steps * timestep)`` (the applied duration, so impulse / mass is the
  requested change exactly, whatever the timestep).
- ``velocity``: ``magnitude`` [m/s] along the push direction added once to the linear part of the
  pelvis free joint's ``qvel`` (world frame) at the first physics step at or after ``start``.
  Every body descends from the free joint, so the whole robot (stance feet included) is given the
  velocity change and the COM velocity changes by exactly that much at that instant; friction then
  stops the feet, so the COM velocity change measured ~20 ms later is smaller (recorded separately
  by the trial as ``com_dv_measured_mps``). The impulse is ``mass * magnitude``.

In both cases the implied COM velocity change is ``impulse / mass``. A force push adds its force
to ``xfrc_applied`` and takes it away again, so two pushes may overlap on one body (exact for one
push alone: ``0 + F - F = 0``).

A second push (:class:`SecondPush`, ``TrialConfig.push2``) is a :class:`Push` whose start is
known only while the trial runs: ``delay`` after the end of the first push, or after the first
foot lift-off at or after the first push's start, which the harness reads from its own contact
measurement (a foot that touched the floor at the previous control tick and no longer does).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from estimators.errors import ConfigError

from .config import Push2Config, PushConfig

__all__ = ["PUSH2_OUTCOMES", "Push", "SecondPush", "free_joint_dof", "implied_dv"]

#: What became of a second push: ``applied`` (it started), ``no_liftoff`` (no foot lifted off
#: after the first push before the trial ended), ``not_reached`` (triggered, but the trial ended
#: before its start), "" (no second push).
PUSH2_OUTCOMES = ("applied", "no_liftoff", "not_reached", "")


def free_joint_dof(model: mujoco.MjModel, body_id: int) -> int:
    """First dof address of the free joint of ``body_id``.

    Raises:
        ConfigError: when the body has no free joint.

    """
    for j in range(
        model.body_jntadr[body_id], model.body_jntadr[body_id] + model.body_jntnum[body_id]
    ):
        if j >= 0 and int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            return int(model.jnt_dofadr[j])
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id)
    raise ConfigError(
        f"push: body {name!r} has no free joint; a velocity push needs the floating base"
    )


class Push:
    """A push schedule bound to one model.

    Args:
        spec: The push configuration.
        model: The compiled model (its ``opt.timestep`` is the physics timestep).
        pelvis: Name of the pelvis (floating-base) body, the default force body.
        mass: Total mass in [kg] (a force given in [m/s] is scaled by it).

    Raises:
        ConfigError: unknown body name (lists the bodies), or a velocity push on a model whose
            pelvis has no free joint, or a ``body`` given with a velocity push other than the
            pelvis.

    """

    def __init__(self, spec: PushConfig, model: mujoco.MjModel, pelvis: str, mass: float) -> None:
        self.spec = spec
        self.mass = float(mass)
        self.dt = float(model.opt.timestep)
        body = spec.body or pelvis
        self.body_name = body
        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if self.body_id < 0:
            bodies = [
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)
            ]
            raise ConfigError(
                f"push_body: unknown body {body!r}; valid options: {', '.join(bodies)}"
            )
        self.direction = spec.unit_direction  # (3,)
        self.k_start = round(spec.start / self.dt)
        if spec.kind == "force":
            self.n_steps = max(1, round(spec.duration / self.dt))
            applied = self.n_steps * self.dt  # [s]
            if spec.unit == "m/s":
                self.force_n = spec.magnitude * self.mass / applied  # [N]
            else:
                self.force_n = float(spec.magnitude)
            self.force = self.force_n * self.direction  # (3,) [N]
            self.impulse = self.force_n * applied  # [N s]
            self.k_end = self.k_start + self.n_steps  # first step without the force
        else:
            if spec.body is not None and spec.body != pelvis:
                raise ConfigError(
                    f"push_body: a velocity push acts on the free joint of {pelvis!r}; "
                    f"got {spec.body!r} (use --push force for other bodies)"
                )
            self.dof = free_joint_dof(model, self.body_id)
            self.n_steps = 0
            self.force_n = 0.0
            self.impulse = self.mass * spec.magnitude
            self.k_end = self.k_start
        self.dv_implied = self.impulse / self.mass  # [m/s]
        self._active = False

    @property
    def t_start(self) -> float:
        """Time of the first pushed step in [s]."""
        return self.k_start * self.dt

    @property
    def t_end(self) -> float:
        """Time the push ends in [s] (= t_start for a velocity push)."""
        return self.k_end * self.dt

    def before_step(self, data: mujoco.MjData, k: int) -> None:
        """Apply the push for physics step ``k`` (call before stepping from time ``k * dt``)."""
        if self.spec.kind == "force":
            on = self.k_start <= k < self.k_end
            if on != self._active:  # added and taken away: pushes on one body may overlap
                data.xfrc_applied[self.body_id, :3] += self.force if on else -self.force
                self._active = on
        elif k == self.k_start:
            data.qvel[self.dof : self.dof + 3] += self.spec.magnitude * self.direction

    def retime(self, k_start: int) -> None:
        """Start at physics step ``k_start`` instead (a start known only while the trial runs)."""
        self.k_end = k_start + self.n_steps
        self.k_start = k_start

    def clear(self, data: mujoco.MjData) -> None:
        """Remove any applied force."""
        data.xfrc_applied[self.body_id, :3] = 0.0
        self._active = False

    def summary(self) -> dict[str, float | str]:
        """Force [N], impulse [N s], implied COM dv [m/s] and the body, for the results row."""
        return {
            "push_body": self.body_name,
            "push_force_n": float(self.force_n),
            "impulse_ns": float(self.impulse),
            "push_dv_mps": float(self.dv_implied),
        }


def implied_dv(impulse: float, mass: float) -> float:
    """COM velocity change [m/s] implied by ``impulse`` [N s] on a robot of ``mass`` [kg]."""
    return float(impulse) / float(mass)


class SecondPush:
    """The schedule of a second push: armed by its trigger, then applied as a :class:`Push`.

    Args:
        spec: The second push.
        first: The first push (bound to the same model).
        model: The compiled model.
        pelvis: Name of the pelvis body.
        mass: Total mass [kg].
        feet: Foot names, in the order of the ``touching`` arrays :meth:`observe` gets.

    Raises:
        ConfigError: as :class:`Push` (an unknown body, a velocity push on another body).
    """

    NEVER = 1 << 62  # a physics step no trial reaches

    def __init__(
        self,
        spec: Push2Config,
        first: Push,
        model: mujoco.MjModel,
        pelvis: str,
        mass: float,
        feet: Sequence[str],
    ) -> None:
        self.spec = spec
        self.first = first
        self.feet = tuple(feet)
        try:
            self.push = Push(spec.as_push(0.0), model, pelvis, mass)
        except ConfigError as exc:  # named as push2's field
            raise ConfigError(f"push2.{str(exc).removeprefix('push_')}") from None
        self.push.retime(self.NEVER)
        self.k_delay = round(spec.delay / self.push.dt)
        self.k_fire: int | None = None  # physics step of the trigger
        self.foot = ""  # the foot that lifted off
        self.started = False
        self._prev: np.ndarray | None = None
        if spec.after == "push":
            self._fire(first.k_end, "", first.k_end)

    def _fire(self, k: int, foot: str, earliest: int) -> None:
        self.k_fire, self.foot = k, foot
        self.push.retime(max(earliest, k + self.k_delay))

    def observe(self, k: int, touching: np.ndarray) -> None:
        """At the control tick of physics step ``k``: which feet touch the floor now.

        The first tick at or after the first push's start at which a foot that touched at the
        previous tick touches no more fires a ``liftoff`` trigger; the push then starts
        ``delay`` later, at the earliest at the next physics step (this one's forces are set).
        """
        if self.k_fire is not None or self.spec.after != "liftoff":
            return
        prev, self._prev = self._prev, np.array(touching, dtype=bool)
        if prev is None or k < self.first.k_start:
            return
        up = prev & ~self._prev
        if up.any():
            self._fire(k, self.feet[int(np.argmax(up))], k + 1)

    def before_step(self, data: mujoco.MjData, k: int) -> None:
        """Apply the push for physics step ``k`` (once triggered)."""
        if k >= self.push.k_start:
            self.started = True
        self.push.before_step(data, k)

    @property
    def t_end(self) -> float:
        """Time the push ends [s] once triggered, -inf before (the rest rule waits for it)."""
        return -math.inf if self.k_fire is None else self.push.t_end

    def clear(self, data: mujoco.MjData) -> None:
        """Remove any applied force."""
        self.push.clear(data)

    def summary(self) -> dict[str, float | str]:
        """The ``push2_*`` outcome columns of the results row."""
        p = self.push
        if self.started:
            outcome = "applied"
        elif self.k_fire is None:
            outcome = "no_liftoff"
        else:
            outcome = "not_reached"
        fired = self.k_fire is not None
        return {
            "push2_outcome": outcome,
            "push2_trigger_s": self.k_fire * p.dt if self.k_fire is not None else math.nan,
            "push2_start_s": p.t_start if self.started else math.nan,
            "push2_foot": self.foot if fired else "",
            "push2_body": p.body_name,
            "push2_force_n": float(p.force_n),
            "push2_impulse_ns": float(p.impulse),
            "push2_dv_mps": float(p.dv_implied),
        }
