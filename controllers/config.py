"""Configuration of the balance controller: one frozen, validated dataclass.

Every field has a default that worked on the project's models; every field can be set from the
command line by the harness (``dataclasses.fields``). Validation happens in the constructor:
a bad value raises :class:`estimators.ConfigError` naming the field, the value and the valid
options.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import estimators
from estimators.errors import ConfigError

from .policies import POLICIES
from .qp import SOLVERS

__all__ = ["ControllerConfig"]


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ConfigError(f"{name}: expected a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name}: must be {bound}, got {value!r}")


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of :class:`controllers.BalanceController` (units in brackets).

    Args:
        estimator: Estimator driving the ``estimator`` policy and the stepping controller,
            one of ``estimators.available()``.
        policy: Linear-momentum reference: ``"com"`` (paper Fig. 6a: desired COM velocity
            ``gain (G_des - G)``, G the COM ground projection) or ``"estimator"`` (Fig. 6b:
            desired COM velocity ``gain (S_des - S)``, S the selected estimator's point). In both
            the desired momentum ``m v_des`` is tracked by PD on the momentum error
            (``momentum_kp``, ``momentum_kd``), which puts damping on the COM velocity.
        stepping: Enable the stepping controller.
        solver: QP solver name, one of :data:`controllers.qp.SOLVERS`.
        gain: K of Fig. 6, desired COM velocity per metre of balance-point error [1/s].
        mu: Friction coefficient of the linearised cone, (0, 2].
        friction_facets: Facets of the inscribed friction pyramid per contact point, >= 4.
        hold_upper_body: Hold back, neck and arm joints at the keyframe, as in the paper's
            experiments: a stiff posture task (weight ``w_hold``) on those joints. A hard
            acceleration equality was tried and made the QP infeasible against the torque
            limits whenever the torso accelerated (wrists 25 N m).
        v_des_max: Saturation of the desired horizontal COM velocity (bounds the speed at
            which the policy recentres the COM over a large support polygon after a step)
            [omega foot lengths: 0.4 is 0.30 m/s on atlas].
        recentre_ratio: The desired COM velocity is also at most this fraction of
            ``omega d``, d the distance from G to the support edge along it: the ICP it implies
            stays inside the support, so recentring does not call for a step [-].
        momentum_kp: P gain on the linear momentum error [1/s].
        momentum_kd: D gain on the linear momentum error (finite-difference rate) [-].
        ldot_max_ratio: The horizontal momentum-rate reference is saturated at this fraction
            of the weight (friction cannot give more) [-].
        cop_limited: Also limit the horizontal momentum-rate reference to what a COP inside
            the stance support polygon can produce (LIPM), times ``cop_margin``.
        cop_margin: Fraction of the distance to the polygon edge the COP may use [-].
        height_kp: Vertical COM stiffness [1/s^2].
        height_kd: Vertical COM damping [1/s].
        angular_damping: Angular momentum reference ``Ldot_des = -angular_damping L`` [1/s].
        hip_strategy: When the COP saturates at the support edge, ask the part of the
            horizontal momentum rate it cannot give from a change of the centroidal angular
            momentum (the flywheel / hip strategy) instead of dropping it.
        hip_ratio: Largest such extra rate as a fraction of ``m g (foot_length / 2) / h``,
            the rate a COP half a foot length away gives [-].
        hip_icp_margin: The hip strategy acts only while the ICP is outside the support or
            closer than this to its edge [foot lengths] (not while merely recentring).
        hip_hold: Hold the angular momentum (no damping) while the ICP is near or past the
            support edge; it is damped back once the ICP is safely inside.
        hip_in_swing: Also use the hip strategy during a swing (the LIPM step target assumes
            the angular momentum is left alone then).
        w_linear: Weight of the horizontal linear momentum rate [1/N^2].
        w_vertical: Weight of the vertical linear momentum rate (about 10x horizontal).
        w_angular: Weight of the angular momentum rate.
        w_posture: Weight of the joint posture task (legs).
        w_upper: Posture weight of the back, neck and arm joints.
        w_hold: Posture weight of those joints with ``hold_upper_body``.
        posture_kp: Posture stiffness [1/s^2].
        posture_kd: Posture damping [1/s].
        w_pelvis: Weight of the pelvis orientation task.
        w_torso: Weight of the torso orientation task.
        orientation_kp: Orientation stiffness (pelvis, torso, swing foot) [1/s^2].
        orientation_kd: Orientation damping [1/s].
        w_swing: Weight of the swing-foot 6D acceleration task (large: the mass-scaled momentum
            terms swamp small weights).
        swing_kp: Swing-foot position stiffness about its trajectory [1/s^2].
        swing_kd: Swing-foot damping [1/s].
        reg_qdd: Regularisation on joint accelerations.
        reg_force: Regularisation on contact forces.
        reg_torque: Regularisation on joint torques.
        min_normal_ratio: Least normal force of each stance-foot corner as a fraction of the
            weight (keeps a stance foot pressed on the floor) [-].
        contact_damping: Velocity damping of the no-slip equality ``J qdd = -Jdot qd - k J qd``
            [1/s].
        joint_limit_horizon: Horizon over which the joint-limit acceleration bounds stop a joint
            at its limit [s].
        joint_limit_margin: Margin inside each joint limit [rad].
        trigger_hold: Time the selected estimator's ``step_required`` must hold to trigger a step
            [s].
        trigger_margin: A step also triggers at once when the estimator's point is this far
            outside the support polygon [foot lengths].
        swing_time: Planned swing duration [s]; None: ``swing_time_ratio sqrt(h/g)`` with h the
            standing COM height.
        swing_time_ratio: Nominal swing time in units of ``sqrt(h/g)`` [-]: 0.73 is 0.25 s on
            atlas. Forced side-steps measured on atlas recovered 0.6 m/s lateral pushes with
            0.25 s swings and none with 0.35 s ones (the ICP grows as ``e^(omega t)``).
        replan_from: The swing curve is re-planned from the ``"reference"`` state (when the
            target moves; measured errors go to the PD about it) or from the ``"measured"``
            foot state (every tick).
        swing_clearance: Apex clearance of the swing foot above its lift-off/landing height [m];
            None: ``swing_clearance_ratio h`` with h the standing COM height.
        swing_clearance_ratio: Swing apex clearance in units of the standing COM height [-]:
            0.045 is 0.052 m on atlas. With the swing time in units of ``sqrt(h/g)``, the lift's
            vertical foot acceleration is then the same number of g on every robot. A fixed
            0.05 m (atlas's) asked the Menagerie G1 (h 0.69 m) for 29 m/s^2 at lift-off, 1.7x
            atlas's in units of g; its stance ankle and hip saturated, the QP pushed the COM
            forward and G1 fell at 0.4 m/s forward, where 0.03 m recovers 0.8 m/s.
        max_step: Largest horizontal distance of the swing target from the stance foot [m];
            None: 0.52 x the standing COM height (0.60 m on atlas, 0.37 m on compact).
        lateral_spacing: Smallest lateral distance (stance-foot frame) between the stance and
            the swing foot sole centres [m]; None: 0.8 x the keyframe spacing, at least
            1.2 foot widths.
        target_speed: Largest speed of the live swing target [m/s] (the estimator's point can
            jump between its step/no-step branches; the swing foot cannot).
        target_hold_when_no_step: During a swing, keep the last target while the estimator
            says no step is required (its point is then inside the stance foot, where the
            swing foot cannot go) instead of following it back.
        target_freeze_phase: The live target stops following the estimator from this swing
            phase on (a late change cannot be followed: the foot lands before reaching it).
        target_hold_captured: During a swing, keep the last target while it (nearly) catches
            the LIPM ICP at touchdown and the estimator's new one would not (the ICP there,
            with the COP on the stance foot, beyond the new foot's half width:
            ``StepPlanner._residual``; "nearly" and "would not" by ``target_hold_margin``).
            The SFPE's point can jump to its turn-back branch beside the stance foot right
            after lift-off (booster_t1 backward: from 0.25 m to 0.08 m behind it); following
            it landed the foot nearly in place.
        target_hold_margin: The held target's residual may be up to this, and the new one's
            must exceed it by more than this, for the hold [foot lengths].
        foot_choice_margin: In double support the foot whose step leaves the LIPM closer to
            capturable by more than this swings, else the leading foot along the fall
            [foot lengths].
        target_projection: The driving estimator's point is taken as where to step now and
            carried to the planned touchdown by the LIPM divergence from the stance foot
            (``s + (p - s) e^(omega t)``); off: the point itself.
        capture_margin: Without a valid estimator point the foot goes this many half foot
            widths beyond the LIPM capture point at touchdown [-].
        capture_cop_reach: The LIPM step model holds the stance COP this fraction of the way
            from the sole centre to its edge toward the ICP during the swing [-]. 0 (the sole
            centre) is what forced steps measured on atlas: lateral pushes needed steps as long
            as the centre-COP model predicts, the edge model's were too short (the ankle roll
            torque cannot hold the COP at the edge during a swing).
        swing_time_min_ratio: Swing time of a zero-length step as a fraction of the nominal
            one; it grows linearly to the nominal at the full reach [-].
        com_drop: COM height lowered during a swing [m] (0: lowering the COM at lift-off
            made forced side-steps on atlas fall that recovered without it).
        double_support_time: Least double-support time after a touchdown before a new step [s].
        step_veto: In double support a triggered step is taken only when the LIPM says it
            leaves the robot strictly closer to capturable than standing
            (``StepPlanner.step_helps``; with the ICP inside the support no step is); the
            estimators' calls are recorded either way.
        step_veto_margin: The veto applies while the ICP is at most this far outside the
            support polygon [foot lengths]; 0.15 is the ICP excess beyond the ankle bound that
            the hip strategy held without a step on atlas (0.50 vs 0.38 m/s forward).
        closing_margin: After a step triggered in single support (or a closing step), in
            double support, with the ICP over neither sole and
            closer than this to the support polygon's edge, the trailing foot steps (a closing
            step, ``StepPlanner.closing_foot``) [half foot widths]; 0: never. 0.5: on atlas on
            its left foot the ICP sat 0.15-0.26 half widths inside after the landings that fell
            (0.8-0.9 m/s forward) and 0.8 where standing held (0.6 m/s backward, where a
            closing step at 1.0 fell).
        max_steps: Largest number of steps in one trial.
        touchdown_min_phase: Swing phase (0..1) from which a foot-floor contact counts as
            touchdown (earlier only within half a foot length of the target).
        forced_foot: ``""`` (steps as the estimator says), or ``"left"``/``"right"``: the
            ground-truth mode (``bench truth``): that foot steps at ``forced_time`` [s] to
            (``forced_x``, ``forced_y``) [m] in the world, with no estimator influence, and no
            other step is taken; the trial then tells whether that one step recovers.
        forced_x: World x of the forced step's sole centre [m].
        forced_y: World y of the forced step's sole centre [m].
        forced_time: Time of the forced step's lift-off [s].
        control_dt: Control period [s]; None: the model timestep (one tick per physics step).
        history: Length of the ring buffer of the last TickInfo kept for inspection.
    """

    estimator: str = "sfpe"
    policy: str = "estimator"
    stepping: bool = True
    solver: str = "daqp"
    gain: float = 5.0
    mu: float = 0.6
    friction_facets: int = 4
    hold_upper_body: bool = False
    v_des_max: float = 0.4
    recentre_ratio: float = 0.5
    momentum_kp: float = 16.0
    momentum_kd: float = 0.0
    ldot_max_ratio: float = 0.4
    cop_limited: bool = True
    cop_margin: float = 0.9
    height_kp: float = 60.0
    height_kd: float = 16.0
    angular_damping: float = 3.0
    hip_strategy: bool = True
    hip_ratio: float = 2.0
    hip_in_swing: bool = False
    hip_hold: bool = True
    hip_icp_margin: float = 0.3
    w_linear: float = 1.0
    w_vertical: float = 10.0
    w_angular: float = 1.0
    w_posture: float = 0.5
    w_upper: float = 5.0
    w_hold: float = 1000.0
    posture_kp: float = 100.0
    posture_kd: float = 20.0
    w_pelvis: float = 20.0
    w_torso: float = 5.0
    orientation_kp: float = 100.0
    orientation_kd: float = 20.0
    w_swing: float = 1e5
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    reg_qdd: float = 1e-6
    reg_force: float = 1e-4
    reg_torque: float = 1e-5
    min_normal_ratio: float = 0.01
    contact_damping: float = 20.0
    joint_limit_horizon: float = 0.05
    joint_limit_margin: float = 0.01
    trigger_hold: float = 0.02
    trigger_margin: float = 0.2
    swing_time: float | None = None
    swing_time_ratio: float = 0.73
    replan_from: str = "reference"
    swing_clearance: float | None = None
    swing_clearance_ratio: float = 0.045
    max_step: float | None = None
    lateral_spacing: float | None = None
    target_speed: float = 2.0
    target_hold_when_no_step: bool = True
    target_freeze_phase: float = 0.7
    target_hold_captured: bool = True
    target_hold_margin: float = 0.2
    foot_choice_margin: float = 0.2
    swing_time_min_ratio: float = 0.7
    capture_margin: float = 3.0
    target_projection: bool = False
    capture_cop_reach: float = 0.0
    com_drop: float = 0.0
    double_support_time: float = 0.1
    step_veto: bool = True
    step_veto_margin: float = 0.15
    closing_margin: float = 0.5
    max_steps: int = 6
    touchdown_min_phase: float = 0.8
    forced_foot: str = ""
    forced_x: float = 0.0
    forced_y: float = 0.0
    forced_time: float = 0.0
    control_dt: float | None = None
    history: int = 200

    def __post_init__(self) -> None:
        est = str(self.estimator).strip().lower()
        if est not in estimators.available():
            raise ConfigError(
                f"estimator: unknown name {self.estimator!r}; valid: "
                f"{', '.join(estimators.available())}"
            )
        object.__setattr__(self, "estimator", est)
        if self.policy not in POLICIES:
            raise ConfigError(f"policy: unknown {self.policy!r}; valid: {', '.join(POLICIES)}")
        if self.forced_foot not in ("", "left", "right"):
            raise ConfigError(
                f"forced_foot: unknown {self.forced_foot!r}; valid: '' (none), left, right"
            )
        for name in ("forced_x", "forced_y", "forced_time"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise ConfigError(f"{name}: expected a finite number, got {v!r}")
        if self.replan_from not in ("reference", "measured"):
            raise ConfigError(
                f"replan_from: unknown {self.replan_from!r}; valid: reference, measured"
            )
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver: unknown {self.solver!r}; valid: {', '.join(SOLVERS)}")
        for name in (
            "stepping", "hold_upper_body", "target_hold_when_no_step", "cop_limited",
            "hip_strategy", "hip_in_swing", "target_projection", "hip_hold",
            "target_hold_captured",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name}: expected True or False, got {getattr(self, name)!r}")
        if (
            not isinstance(self.friction_facets, int)
            or isinstance(self.friction_facets, bool)
            or self.friction_facets < 4
        ):
            raise ConfigError(
                f"friction_facets: expected an integer >= 4, got {self.friction_facets!r}"
            )
        for name in ("max_steps", "history"):
            v = getattr(self, name)
            least = 0 if name == "max_steps" else 1
            if not isinstance(v, int) or isinstance(v, bool) or v < least:
                raise ConfigError(f"{name}: expected an integer >= {least}, got {v!r}")
        _positive("mu", self.mu)
        if self.mu > 2.0:
            raise ConfigError(f"mu: must be in (0, 2], got {self.mu!r}")
        for name in ("gain", "v_des_max", "target_speed", "joint_limit_horizon",
                     "swing_time_ratio", "swing_clearance_ratio"):  # fmt: skip
            _positive(name, getattr(self, name))
        for name in ("swing_time", "max_step", "lateral_spacing", "control_dt"):
            if getattr(self, name) is not None:
                _positive(name, getattr(self, name))
        if self.swing_clearance is not None:
            _positive("swing_clearance", self.swing_clearance, allow_zero=True)
        for name in (
            "momentum_kp", "momentum_kd", "ldot_max_ratio", "height_kp", "height_kd",
            "angular_damping", "w_linear", "w_vertical", "w_angular", "w_posture", "w_upper",
            "w_hold", "posture_kp", "posture_kd", "w_pelvis", "w_torso", "orientation_kp",
            "orientation_kd", "w_swing", "swing_kp", "swing_kd", "reg_qdd", "reg_force",
            "reg_torque", "contact_damping", "min_normal_ratio", "joint_limit_margin",
            "trigger_hold", "trigger_margin", "com_drop",
            "double_support_time", "foot_choice_margin", "cop_margin", "hip_ratio",
            "capture_margin", "closing_margin",
            "recentre_ratio", "capture_cop_reach", "hip_icp_margin", "target_hold_margin",
        ):  # fmt: skip
            _positive(name, getattr(self, name), allow_zero=True)
        for name in ("reg_qdd", "reg_force"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name}: must be > 0 (keeps the QP strictly convex), got 0")
        if not 0.0 <= self.target_freeze_phase <= 1.0:
            raise ConfigError(
                f"target_freeze_phase: must be in [0, 1], got {self.target_freeze_phase!r}"
            )
        if not 0.0 < self.swing_time_min_ratio <= 1.0:
            raise ConfigError(
                f"swing_time_min_ratio: must be in (0, 1], got {self.swing_time_min_ratio!r}"
            )
        if not 0.0 <= self.touchdown_min_phase <= 1.0:
            raise ConfigError(
                f"touchdown_min_phase: must be in [0, 1], got {self.touchdown_min_phase!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (recorded with every run)."""
        return asdict(self)
