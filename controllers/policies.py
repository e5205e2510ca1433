r"""Balance policies: the linear-momentum reference of the QP (source paper, Fig. 6).

Both policies make a desired COM velocity from a proportional gain ``K`` (``gain``, 5 by
default) on a horizontal ground-point error, scale it by the mass into a desired linear
momentum, and track that by PD on the momentum error:

.. math::

    v_{des} = K (P_{des} - P), \qquad l_{des} = m v_{des}, \qquad
    \dot l_{des} = k_p (l_{des} - l) + k_d \frac{d}{dt}(l_{des} - l)

- ``com`` (Fig. 6a): ``P = G``, the COM ground projection, ``P_des`` the support centre; the
  ``- k_p l`` part is the damping on the COM velocity (``k_p K`` and ``k_p`` are the PD gains
  on the COM error and velocity).
- ``estimator`` (Fig. 6b): ``P = S``, the selected estimator's balance point, ``P_des`` the
  support centre.

The vertical component holds the COM height: ``m (k_z (z_ref - z) - d_z v_z)``. The angular
reference damps the centroidal angular momentum: ``kdot_des = -k_L k``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from estimators import BalancePoint, CentroidalState

if TYPE_CHECKING:  # the config validates policy names against POLICIES below
    from .config import ControllerConfig

__all__ = ["POLICIES", "MomentumPolicy", "com_point", "estimator_point"]

#: ``f(state, points, estimator) -> (3,)`` the ground point ``P`` a policy regulates.
PolicyPoint = Callable[[CentroidalState, Mapping[str, BalancePoint], str], np.ndarray]


def ground_below(state: CentroidalState) -> np.ndarray:
    """G, the ground point below the COM along gravity (-z).

    On a tilted floor this is not the normal projection ``state.ground_projection``
    (estimators.md convention 8); on level ground it is that projection.
    """
    nx, ny, _ = state.ground_normal.tolist()
    if nx == 0.0 and ny == 0.0:
        return state.ground_projection
    cx, cy, _ = state.com.tolist()
    return state.on_ground((cx, cy))


def vertical_height(state: CentroidalState) -> float:
    """The COM's height above the ground along gravity [m] (``state.height`` on level ground)."""
    nx, ny, _ = state.ground_normal.tolist()
    if nx == 0.0 and ny == 0.0:
        return state.height
    cx, cy, cz = state.com.tolist()
    return cz - state.ground_z((cx, cy))


def com_point(
    state: CentroidalState, points: Mapping[str, BalancePoint], estimator: str
) -> np.ndarray:
    """Fig. 6a: ``P = G``, the COM ground projection (along gravity)."""
    return ground_below(state)


def estimator_point(
    state: CentroidalState, points: Mapping[str, BalancePoint], estimator: str
) -> np.ndarray:
    """Fig. 6b: ``P = S``, the driving estimator's point (``G`` when it has none)."""
    bp = points.get(estimator)
    if bp is None or not np.all(np.isfinite(bp.point)):
        return ground_below(state)
    return bp.point


#: The policy registry (the single list of policy names).
POLICIES: dict[str, PolicyPoint] = {"com": com_point, "estimator": estimator_point}


class MomentumPolicy:
    """Desired centroidal momentum rates from the configured policy.

    Args:
        cfg: Controller configuration (policy, gain, momentum and height gains).
        dt: Control period [s] (for the D term's finite difference).
    """

    def __init__(self, cfg: ControllerConfig, dt: float, foot_length: float = 0.0) -> None:
        self.cfg = cfg
        self.dt = float(dt)
        self.foot_length = float(foot_length)
        self.kdot_hip = np.zeros(3)
        self.ldot = np.zeros(3)
        self.kdot = np.zeros(3)
        self.v_des = np.zeros(2)
        self._prev_err: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the D term's memory."""
        self._prev_err = None

    def compute(
        self,
        state: CentroidalState,
        point: np.ndarray,
        target: np.ndarray,
        z_ref: float,
        support: Any = None,
        hip: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Desired linear and angular momentum rates [N], [N m].

        Args:
            state: The centroidal state.
            point: (>=2,) the policy's ground point: G for ``com``, S for ``estimator``.
            target: (>=2,) the desired ground point (support centre) [m].
            z_ref: Desired COM height [m] (world z).
            support: The stance feet's support polygon (``ConvexPolygon``) or None. When given,
                the horizontal rate is also limited to what a COP inside it can produce
                (flat-ground LIPM: ``|ldot_h| <= cop_margin m g d / h``, d the distance from G
                to the polygon boundary against the rate's direction).
            hip: Allow the hip strategy (``cfg.hip_strategy``) on this tick; it is used only when
                the COP saturates and the ICP is near or past the support's edge.

        Returns:
            ``(ldot_des (3,), kdot_des (3,))``, views overwritten at the next call.
        """
        cfg = self.cfg
        m = state.mass
        h = vertical_height(state)
        vx, vy, vz = state.com_vel.tolist()
        vdx = cfg.gain * (float(target[0]) - float(point[0]))
        vdy = cfg.gain * (float(target[1]) - float(point[1]))
        vn = math.hypot(vdx, vdy)
        # saturate the desired COM velocity (the recentring speed), in the robot's own units:
        # at most v_des_max omega foot lengths, and slow enough that the ICP it implies
        # (v / omega ahead of G) stays within recentre_ratio of the way to the support edge, so
        # recentring never makes the balance point leave the support and call a step
        omega = math.sqrt(state.gravity / h)
        vmax = cfg.v_des_max * omega * self.foot_length if self.foot_length > 0 else math.inf
        if support is not None and vn > 1e-9:
            g = (float(state.com[0]), float(state.com[1]))
            if support.contains(g):
                exit_ = support.ray_exit(g, (vdx / vn, vdy / vn))
                if exit_ is not None:
                    d = math.hypot(float(exit_[0]) - g[0], float(exit_[1]) - g[1])
                    vmax = min(vmax, cfg.recentre_ratio * omega * d)
        if vn > vmax:
            vdx, vdy = vdx * vmax / vn, vdy * vmax / vn
        self.v_des[0], self.v_des[1] = vdx, vdy
        ex, ey = m * (vdx - vx), m * (vdy - vy)  # momentum error [kg m/s]
        lx, ly = cfg.momentum_kp * ex, cfg.momentum_kp * ey
        if cfg.momentum_kd > 0.0:
            if self._prev_err is not None:
                lx += cfg.momentum_kd * (ex - self._prev_err[0]) / self.dt
                ly += cfg.momentum_kd * (ey - self._prev_err[1]) / self.dt
            self._prev_err = (ex, ey)
        # a horizontal rate beyond what friction can give only makes the QP trade the other
        # tasks for it: saturate at ldot_max_ratio m g
        mg = m * state.gravity
        lim = cfg.ldot_max_ratio * mg
        nrm = math.hypot(lx, ly)
        lim_cop = math.inf
        if support is not None and nrm > 1e-9:
            gx, gy = float(state.com[0]), float(state.com[1])
            if support.contains((gx, gy)):
                # the COP that makes this rate: p = G - ldot_h h / (m g)
                exit_ = support.ray_exit((gx, gy), (-lx / nrm, -ly / nrm))
                if exit_ is not None:
                    d = math.hypot(float(exit_[0]) - gx, float(exit_[1]) - gy)
                    lim_cop = cfg.cop_margin * mg * d / h
        self.kdot_hip[:] = 0.0
        # the ankle alone can hardly capture: the ICP outside the support or within
        # hip_icp_margin foot lengths of its edge (a recentring at a saturated COP is slowed,
        # not spun through the upper body)
        icp = (float(state.com[0]) + vx / omega, float(state.com[1]) + vy / omega)
        near_edge = support is not None and (
            support.signed_distance(icp) < cfg.hip_icp_margin * self.foot_length
        )
        if nrm > min(lim, lim_cop):
            cap = min(lim, lim_cop)
            if hip and cfg.hip_strategy and lim_cop < lim and near_edge:
                # hip strategy (flywheel): the part of the rate the COP cannot give comes from
                # a change of the centroidal angular momentum, with the COP held at the edge:
                # for an excess e of horizontal force, Ldot = (h e_y, -h e_x, 0)
                extra = cfg.hip_ratio * mg * 0.5 * self.foot_length / h
                cap = min(lim, lim_cop + extra, nrm)
                ex_, ey_ = lx * (cap - lim_cop) / nrm, ly * (cap - lim_cop) / nrm
                self.kdot_hip[0], self.kdot_hip[1] = h * ey_, -h * ex_
            lx, ly = lx * cap / nrm, ly * cap / nrm
        self.ldot[0], self.ldot[1] = lx, ly
        self.ldot[2] = m * (cfg.height_kp * (z_ref - float(state.com[2])) - cfg.height_kd * vz)
        # the angular momentum is given back only once the ICP is safely inside: returning it
        # earlier pushes the COM toward the edge it is falling over (the flywheel's return)
        damping = cfg.angular_damping if not (near_edge and cfg.hip_hold) else 0.0
        np.multiply(-damping, state.angular_momentum, out=self.kdot)
        self.kdot += self.kdot_hip
        return self.ldot, self.kdot
