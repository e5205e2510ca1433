"""Stepping: trigger, swing-foot choice, live target, swing trajectory, touchdown.

The selected estimator drives everything:

- **Trigger**: its ``step_required`` held for ``trigger_hold``, or its point more than
  ``trigger_margin`` outside the support polygon; not during a swing, not within
  ``double_support_time`` of the last touchdown, at most ``max_steps`` per trial.
- **Swing foot**: in single support the lifted foot; in double support the foot whose clipped
  target lands closer to the estimator's point (ties: the trailing foot along the fall).
- **Target**: the estimator's point, re-evaluated at every tick of the swing, clipped to the
  reach ``max_step`` from the stance foot and to a lateral spacing from it (stance-foot frame)
  so the feet never collide. When the estimator gives no valid point (e.g. the SFPE has no
  root: the step is beyond its model's leg separation) the target is kept *ahead*: the longest
  allowed step along the direction of the fall.
- **Swing trajectory**: horizontal quintic to the live target with zero final velocity and
  acceleration, re-planned at every tick from the current reference state over the remaining
  time (so a moving target bends the curve smoothly); vertical minimum-jerk from the lift-off
  height to the landing height plus a ``64 s^3 (1-s)^3`` bump of the apex clearance; after the
  planned end the reference keeps descending slowly until contact.
- **Touchdown**: the first foot-floor contact once the swing phase exceeds
  ``touchdown_min_phase``, or a timeout ``swing_time + 0.3 s`` (recorded as such).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config import ControllerConfig

__all__ = ["StepEvent", "SwingTrajectory", "clip_target", "closest_reachable", "quintic", "yaw_of"]


def yaw_of(R: np.ndarray) -> float:
    """Heading angle [rad] of a rotation matrix (its x axis projected on the ground)."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def quintic(
    p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, p1: np.ndarray, T: float
) -> np.ndarray:
    """Coefficients (6, k) of the quintic from (p0, v0, a0) to (p1, 0, 0) in time ``T`` [s].

    ``p(t) = sum_i c_i t^i``.
    """
    T2, T3 = T * T, T * T * T
    c = np.empty((6, len(p0)))
    c[0], c[1], c[2] = p0, v0, 0.5 * a0
    d = p1 - p0
    c[3] = (20 * d - 12 * v0 * T - 3 * a0 * T2) / (2 * T3)
    c[4] = (-30 * d + 16 * v0 * T + 3 * a0 * T2) / (2 * T3 * T)
    c[5] = (12 * d - 6 * v0 * T - a0 * T2) / (2 * T3 * T2)
    return c


def _eval(c: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p, v, a = _eval_lists(c, t)
    return np.array(p), np.array(v), np.array(a)


def _eval_lists(c: np.ndarray, t: float) -> tuple[list[float], list[float], list[float]]:
    # per column on Python floats: the same operations in the same order as the array form
    # (c0 + c1 t + ...), without numpy's per-call overhead on 2-element arrays
    t2, t3, t4, t5 = t * t, t**3, t**4, t**5
    p, v, a = [], [], []
    for c0, c1, c2, c3, c4, c5 in c.T.tolist():
        p.append(c0 + c1 * t + c2 * t2 + c3 * t3 + c4 * t4 + c5 * t5)
        v.append(c1 + 2.0 * c2 * t + 3.0 * c3 * t2 + 4.0 * c4 * t3 + 5.0 * c5 * t4)
        a.append(2.0 * c2 + 6.0 * c3 * t + 12.0 * c4 * t2 + 20.0 * c5 * t3)
    return p, v, a


def clip_target(
    desired: np.ndarray,
    stance: np.ndarray,
    stance_yaw: float,
    side: int,
    max_step: float,
    spacing: float,
) -> np.ndarray:
    """Clip a horizontal swing target to the reach and the lateral spacing.

    Lateral component first: beyond the reach the target keeps its lateral distance (up to
    the reach) and gives up the forward one. This is what the step targets use (it measured
    better on atlas's backward diagonals than the Euclidean projection,
    :func:`closest_reachable`).

    Args:
        desired: (2,) desired sole-centre position [m].
        stance: (2,) stance sole centre [m].
        stance_yaw: Stance foot heading [rad].
        side: +1 when the swing foot is the left one (it must stay left of the stance foot),
            -1 for the right one.
        max_step: Largest distance from the stance sole centre [m].
        spacing: Smallest lateral distance in the stance-foot frame [m].

    Returns:
        (2,) clipped target [m].
    """
    return _landing(desired, stance, stance_yaw, side, max_step, spacing, radial=False)


def closest_reachable(
    desired: np.ndarray,
    stance: np.ndarray,
    stance_yaw: float,
    side: int,
    max_step: float,
    spacing: float,
) -> np.ndarray:
    """The point of the landing set closest to ``desired`` (2,) [m].

    Arguments as :func:`clip_target`. The set: the disc of radius ``max_step`` about the
    stance sole centre, on the swing foot's side of the line ``spacing`` from it (stance-foot
    frame); this is its Euclidean projection, for asking how close a foot can get to a point
    (the foot choice).
    """
    return _landing(desired, stance, stance_yaw, side, max_step, spacing, radial=True)


def _landing(
    desired: np.ndarray, stance: np.ndarray, stance_yaw: float, side: int, max_step: float,
    spacing: float, radial: bool,
) -> np.ndarray:  # fmt: skip
    c, s = math.cos(stance_yaw), math.sin(stance_yaw)
    dx, dy = float(desired[0] - stance[0]), float(desired[1] - stance[1])
    fx, fy = c * dx + s * dy, -s * dx + c * dy  # stance frame
    spacing = min(spacing, 0.95 * max_step)
    fy = max(fy, spacing) if side > 0 else min(fy, -spacing)
    r = math.hypot(fx, fy)
    if r > max_step:
        if radial:  # onto the circle, or its corner with the spacing line
            fx, fy = fx * max_step / r, fy * max_step / r
            if abs(fy) < spacing:
                fy = math.copysign(spacing, side)
        else:  # keep the lateral distance (up to the reach), give up the forward one
            fy = math.copysign(min(abs(fy), max_step), fy)
            fy = max(fy, spacing) if side > 0 else min(fy, -spacing)
        fx = math.copysign(math.sqrt(max(max_step * max_step - fy * fy, 0.0)), fx)
    return np.array([stance[0] + c * fx - s * fy, stance[1] + s * fx + c * fy])


@dataclass
class StepEvent:
    """One step of a trial.

    Attributes:
        foot: ``"left"`` or ``"right"`` (the swing foot).
        t_trigger: Time of the trigger [s].
        t_touchdown: Time of the touchdown [s], NaN while swinging.
        target_at_trigger: (3,) clipped target at the trigger tick [m].
        live_target_at_touchdown: (3,) live clipped target at touchdown [m].
        landed: (3,) sole centre at touchdown [m].
        predictions_at_trigger: Every estimator's point at the trigger tick, name -> (3,).
        reason: ``"hold"`` (step_required held) or ``"margin"`` (point outside the polygon).
        touchdown_by: ``"contact"`` or ``"timeout"``.
    """

    foot: str
    t_trigger: float
    target_at_trigger: np.ndarray
    predictions_at_trigger: dict[str, np.ndarray]
    reason: str = "hold"
    t_touchdown: float = math.nan
    live_target_at_touchdown: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    landed: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    touchdown_by: str = ""

    @property
    def landing_error(self) -> float:
        """Horizontal distance from the landed sole centre to the live target [m]."""
        return float(np.hypot(*(self.landed[:2] - self.live_target_at_touchdown[:2])))

    def prediction_error(self, name: str) -> float:
        """Horizontal distance from the landed sole centre to ``name``'s trigger prediction."""
        return float(np.hypot(*(self.landed[:2] - self.predictions_at_trigger[name][:2])))


class SwingTrajectory:
    """Swing-foot reference: re-planned horizontal quintic + vertical profile with clearance.

    Args:
        cfg: Controller configuration (swing time, clearance).
    """

    MIN_REPLAN = 0.04  # [s] no re-planning in the last 40 ms (keeps accelerations bounded)
    #: after the planned end the reference descends at DESCEND h omega (0.25 m/s on atlas) to at
    #: most DEPTH h below the landing height (0.03 m on atlas): in the robot's own units
    DESCEND = 0.075
    DEPTH = 0.026

    def __init__(self, cfg: ControllerConfig) -> None:
        self.cfg = cfg
        self.t0 = 0.0
        self.T_nominal = cfg.swing_time if cfg.swing_time is not None else 0.35
        self.T = self.T_nominal
        self.set_scale(1.150, math.sqrt(9.81 / 1.150))  # until the planner sets the robot's own
        self.z0 = 0.0
        self.z_land = 0.0
        self.coef = np.zeros((6, 2))
        self.tp = 0.0
        self.target = np.zeros(2)

    def set_scale(self, com_height: float, omega: float) -> None:
        """Take the robot's standing COM height [m] and omega [1/s]: clearance and descent."""
        c = self.cfg.swing_clearance
        self.clearance = c if c is not None else self.cfg.swing_clearance_ratio * com_height
        self.descend = self.DESCEND * com_height * omega
        self.depth = self.DEPTH * com_height

    def start(
        self, t: float, p: np.ndarray, v: np.ndarray, z_land: float, target: np.ndarray
    ) -> None:
        """Plan from the lift-off state (p, v: (3,)) to ``target`` (2,)."""
        self.t0 = t
        self.T = self.T_nominal
        self.z0 = float(p[2])
        self.z_land = float(z_land)
        self.target = np.array(target[:2], dtype=float)
        self.tp = t
        self.coef = quintic(p[:2].copy(), v[:2].copy(), np.zeros(2), self.target, self.T)

    @property
    def t_end(self) -> float:
        """Planned touchdown time [s]."""
        return self.t0 + self.T

    def phase(self, t: float) -> float:
        """Swing phase s = (t - t0) / T (may exceed 1 after the planned end)."""
        return (t - self.t0) / self.T

    def retarget(
        self, t: float, target: np.ndarray, p_meas: np.ndarray | None = None,
        v_meas: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Re-plan the horizontal curve to ``target`` over the remaining swing time.

        Args:
            t: Time [s].
            target: (>=2,) new target [m].
            p_meas: (>=2,) measured foot position: when given (with ``v_meas``) the new curve
                starts from the measured state (and the reference acceleration), every tick;
                otherwise from the current reference state, only when the target moved.
            v_meas: (>=2,) measured foot velocity [m/s].
        """
        rem = self.t_end - t
        if rem < self.MIN_REPLAN:
            return
        p, v, a = _eval(self.coef, t - self.tp)
        if p_meas is not None and v_meas is not None:
            p, v = np.array(p_meas[:2], dtype=float), np.array(v_meas[:2], dtype=float)
        elif float(np.hypot(*(target[:2] - self.target))) < 1e-4:
            return
        self.target = np.array(target[:2], dtype=float)
        self.coef = quintic(p, v, a, self.target, rem)
        self.tp = t

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity, acceleration (3,) each at time ``t``."""
        p, v, a = self.reference_lists(t)
        return np.array(p), np.array(v), np.array(a)

    def reference_lists(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """:meth:`reference` as three lists of 3 floats (no arrays: the control tick's form)."""
        tau = min(t, self.t_end) - self.tp
        p2, v2, a2 = _eval_lists(self.coef, max(tau, 0.0))
        if t >= self.t_end:
            v2 = [0.0, 0.0]
            a2 = [0.0, 0.0]
        s = (t - self.t0) / self.T
        T = self.T
        h = self.clearance
        if s < 1.0:
            s = max(s, 0.0)
            mj = s**3 * (10 - 15 * s + 6 * s * s)
            dmj = 30 * s * s * (1 - s) ** 2
            ddmj = 60 * s * (1 - s) * (1 - 2 * s)
            b = 64 * s**3 * (1 - s) ** 3
            db = 192 * s * s * (1 - s) ** 2 * (1 - 2 * s)
            ddb = 384 * s * (1 - s) * ((1 - 2 * s) ** 2 - s * (1 - s))
            dz = self.z_land - self.z0
            z = self.z0 + dz * mj + h * b
            vz = (dz * dmj + h * db) / T
            az = (dz * ddmj + h * ddb) / (T * T)
        else:
            z = max(self.z_land - self.descend * (t - self.t_end), self.z_land - self.depth)
            vz = -self.descend if z > self.z_land - self.depth else 0.0
            az = 0.0
        return [p2[0], p2[1], z], [v2[0], v2[1], vz], [a2[0], a2[1], az]
