"""GFPE: the generalized foot placement estimator (Yun & Goswami 2011) as the source paper reads it.

No public source of the original equations is known here; this is the reading of the source
paper's description (its Sections I-A, II-B, III) fixed in ``shared/reference/estimators.md``:

* the plane is vertical, contains C and is parallel to the horizontal COM velocity ``v_h``;
  ``u = v_h / |v_h|``, plane normal ``n = k x u``;
* the anchor A is the COP projected orthogonally into that plane (on the ground:
  ``A = G + ((cop - G) . u) u``); when the state has no COP (``cop is None``) A falls back to
  G and ``diagnostics["anchor_source"]`` says so;
* a point mass (``I_C = 0``, no vertical-axis term): ``l = |C - A|``, theta0 the angle of
  ``C - A`` from vertical, ``omega = v . e_theta / l`` (the velocity along the leg is dropped),
  ``E0 = 1/2 m l^2 omega^2 + m g l cos(theta0)``;
* the rimless-wheel impact with ``I_C = 0`` (``zeta = cos 2 alpha``) and the final state at
  rest above F: eq. (14) with ``T_C = 0`` and ``p = m l^2 / I^omega = 1``;
* ``F = A + 2 l sin(alpha) u``, ``step_required`` True;
* ``E0 <= m g l``: the SFPE's no-step point (Section II-A): F on the segment A -> G at
  ``d_min = sqrt(l^2 - l*^2)`` from A, ``l* = E0 / (m g)``, ``step_required`` False. The GFPE
  has no notion of the support polygon, so ``step_required`` follows from the energy alone.

Branches (``diagnostics["branch"]``): ``"at_rest"`` (``|v_h| ~ 0``: the plane is undefined;
answer G, no step), ``"no_step"``, ``"step"``; like the SFPE, when C is already beyond A along
u the impact angle is searched in ``[theta0, pi/4]`` (with ``zeta(pi/4) = 0`` a root always
exists on the near side), and the flagged ``"no_root_step_now"`` (point ``A + 2 l sin(theta0)
u``) and ``"no_root_beyond_leg_separation"`` (theta0 >= pi/4 on the far side; point at
alpha = pi/4) carry ``valid`` False.

On an inclined plane (estimators.md convention 8, :mod:`estimators.plane`): gravity stays -z,
so the plane of the model stays vertical (through C, along the horizontal ``v_h``). The
orthogonal projection of the COP into that vertical plane is in general not on the ground
(the plane may also slope across u); A is fixed as the ground point vertically below it,
``A = lift(G_h + ((cop_h - G_h) . u) u)``, which is the orthogonal projection when the slope is
along u. ``l = |C - A|`` and theta0 use the leg's real vertical extent ``C_z - A_z``; the impact
follows the SFPE's slope case with ``I_C = 0``: ``theta- = alpha - beta``, ``theta+ = alpha +
beta``, beta = atan of the plane's slope along u, ``F = A + 2 l sin(alpha) (cos(beta) u +
sin(beta) k)`` (on the plane); no-step distances are horizontal, the point lifted onto the
plane. ``"anchor_above_com"`` (``valid`` False, point G): A is not below C.
"""

from __future__ import annotations

import math

import numpy as np

from . import _pendulum
from .base import Estimator, register
from .plane import Slope
from .state import BalancePoint, CentroidalState

__all__ = ["GFPE"]

_AT_REST = 1e-9  # |v_h| below this [m/s] counts as at rest
_TINY = 1e-12  # [m]
_NAN = math.nan


@register
class GFPE(Estimator):
    """Generalized foot placement estimator (point mass, COP-projected anchor).

    ``diagnostics``: ``branch``, ``valid``, ``reason``, ``anchor`` A (3,), ``anchor_source``
    (``"cop"`` or ``"G (cop is None)"``), ``cop_plane_distance`` [m] (how far the COP is from
    the plane; nan without COP), ``step_direction`` u (3,), ``plane_normal`` (3,),
    ``leg_length`` [m], ``theta0`` [rad], ``omega`` [rad/s], ``alpha`` [rad] (nan when no step),
    ``d_min`` [m] (no-step only), ``E0``, ``mgl`` [J], ``zeta`` (``cos 2 alpha``), ``far_side``,
    ``iterations``; on a slope also ``beta`` [rad].
    """

    name = "gfpe"

    def estimate(self, state: CentroidalState) -> BalancePoint:
        """Return the GFPE point of ``state``.

        Args:
            state: The centroidal state (flat or one inclined ground plane).

        Returns:
            The balance point; never raises for a constructed state.

        """
        m = state.mass
        g = state.gravity
        level, cx, cy, cz, vx, vy, vz, z0, _ = state.scalars
        slope = None if level else Slope.from_state(state)
        if slope is not None:
            z0 = slope.z(cx, cy)
        h = cz - z0
        cop = state.cop

        speed = math.hypot(vx, vy)
        if speed < _AT_REST:
            return BalancePoint(
                point=_lift(slope, cx, cy, z0),
                step_required=False,
                diagnostics={
                    "branch": "at_rest",
                    "valid": True,
                    "reason": "",
                    "anchor_source": "G (cop is None)" if cop is None else "cop",
                },
            )
        ux = vx / speed
        uy = vy / speed
        if cop is None:
            s_a = 0.0
            source = "G (cop is None)"
            cop_dist = _NAN
        else:
            px, py = cop.tolist()
            s_a = (px - cx) * ux + (py - cy) * uy  # signed position of A along u from G
            source = "cop"
            cop_dist = abs((py - cy) * ux - (px - cx) * uy)
        ax = cx + s_a * ux
        ay = cy + s_a * uy
        az = z0 if slope is None else slope.z(ax, ay)
        if slope is not None:
            h = cz - az  # the leg's vertical extent (C_z - A_z)
            if h <= _TINY:
                return BalancePoint(
                    point=slope.lift(cx, cy),
                    step_required=False,
                    diagnostics={
                        "branch": "anchor_above_com", "valid": False,
                        "reason": f"gfpe: the anchor ({ax:.4g}, {ay:.4g}, {az:.4g}) is not "
                        "below the COM; point is G",
                        "anchor_source": source,
                    },
                )  # fmt: skip

        rho = abs(s_a)
        l2 = rho * rho + h * h
        ll = math.sqrt(l2)
        cos0 = h / ll
        sin0 = rho / ll
        theta0 = math.atan2(rho, h)
        # e_rho: horizontal unit of C - A = -sign(s_a) u (the near side when A is at G).
        sgn = 1.0 if s_a < 0.0 else -1.0
        omega = (cos0 * sgn * speed - sin0 * vz) / ll
        mgl = m * g * ll
        e0 = 0.5 * m * l2 * omega * omega + mgl * cos0
        far = -s_a > _TINY

        beta = 0.0 if slope is None else math.atan(slope.rise(ux, uy))
        # the diagnostics are built at their first access (BalancePoint.deferred): _diagnostics
        figures = (
            ax, ay, az, source, cop_dist, ux, uy, ll, theta0, omega, e0, mgl, far, slope, beta
        )  # fmt: skip

        if e0 <= mgl:
            d_min = _pendulum.no_step_distance(l2, e0, m * g)
            px, py = _pendulum.segment_point(ax, ay, cx - ax, cy - ay, rho, d_min)
            return BalancePoint.deferred(
                _lift(slope, px, py, z0), False, True, _diagnostics,
                (*figures, "no_step", _NAN, d_min, 0),
            )  # fmt: skip

        if slope is None:
            branch, alpha, its = _pendulum.step_branch(e0 / mgl, 0.0, 1.0, 0.0, theta0, far)
        else:
            branch, alpha, its = _pendulum.step_branch_slope(
                e0 / mgl, 0.0, 1.0, 0.0, theta0, far, beta
            )
        d = 2.0 * ll * math.sin(alpha)
        if slope is None:
            point = np.array([ax + d * ux, ay + d * uy, z0])
        else:  # the chord at beta: horizontal d cos(beta), on the plane
            dh = d * math.cos(beta)
            point = slope.lift(ax + dh * ux, ay + dh * uy)
        return BalancePoint.deferred(
            point, True, branch == "step", _diagnostics, (*figures, branch, alpha, _NAN, its)
        )


def _diagnostics(
    ax: float, ay: float, az: float, source: str, cop_dist: float, ux: float, uy: float,
    ll: float, theta0: float, omega: float, e0: float, mgl: float, far: bool,
    slope: Slope | None, beta: float, branch: str, alpha: float, d_min: float, its: int,
) -> dict[str, object]:  # fmt: skip
    """The GFPE's diagnostics of a no-step or stepping answer (class docstring)."""
    diag: dict[str, object] = {
        "valid": True,
        "reason": "",
        "anchor": np.array([ax, ay, az]),
        "anchor_source": source,
        "cop_plane_distance": cop_dist,
        "step_direction": np.array([ux, uy, 0.0]),
        "plane_normal": np.array([-uy, ux, 0.0]),
        "leg_length": ll,
        "theta0": theta0,
        "omega": omega,
        "alpha": _NAN,
        "d_min": d_min,
        "E0": e0,
        "mgl": mgl,
        "zeta": _NAN,
        "far_side": far,
        "iterations": 0,
    }
    if slope is not None:
        diag["beta"] = beta
    diag["branch"] = branch
    if branch == "no_step":
        return diag
    diag["iterations"] = its
    diag["alpha"] = alpha
    diag["zeta"] = math.cos(2.0 * alpha)
    if branch == "no_root_step_now":
        diag["valid"] = False
        diag["reason"] = (
            "gfpe: C is beyond the anchor and the impact equation is positive at "
            "alpha = theta0: even a step now makes the model fall back; point is the "
            "alpha = theta0 step (an upper bound)"
            if slope is None
            else "gfpe: the impact equation is positive at the earliest step the slope "
            f"allows (alpha = {alpha:.4g} rad, beta = {beta:.4g} rad): even a step now "
            "makes the model fall back; point is that step (an upper bound)"
        )
    elif branch == "no_root_beyond_leg_separation":
        diag["valid"] = False
        diag["reason"] = (
            "gfpe: C is beyond the anchor by theta0 >= pi/4, beyond the model's leg "
            "separation pi/2; point is the alpha = pi/4 step"
        )
    return diag


def _lift(slope: Slope | None, x: float, y: float, z0: float) -> np.ndarray:
    """The ground point above (x, y): at ``z0`` on flat ground, on the plane on a slope."""
    return np.array([x, y, z0]) if slope is None else slope.lift(x, y)
