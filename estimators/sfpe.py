"""SFPE: the spherical foot placement estimator (DeHart, Gorbet, Kulic), flat or inclined ground.

Implements Section II of the source paper with the conventions 1-8 of
``shared/reference/estimators.md``. The model: a rigid body (mass m, planar inertias
``I_C^omega`` about the impact-plane normal and ``I_C^gamma`` about the vertical) on a
massless leg of constant length l, rotating spherically about the anchor foot A0 on the
support-polygon boundary; a rimless-wheel impact with leg separation 2 alpha; and the final
state at rest above the new foot S.

Branches (``diagnostics["branch"]``):

* ``"at_rest"``: ``|xi_g - G| < 1e-9 m``; the answer is G (convention 2), ``step_required``
  only when G is outside the support polygon.
* ``"no_step"``: ``E0 <= m g l`` with C on the near side of A0 (convention 6): S is on the
  segment A0 -> G at ``d_min = sqrt(l^2 - l*^2)`` from A0, ``l* = E0 / (m g)``.
* ``"turn_back"``: convention 7b, ``E0 > m g l`` but ``E0 - T_C - m g l < 0``: S is on the
  segment A0 -> G at ``l sin(theta*)`` from A0, theta* where omega vanishes.
* ``"step"``: the root alpha of eq. (14) in ``(0, pi/4]`` (``[theta0, pi/4]`` on the far
  side, see below); ``S = A0 + 2 l sin(alpha) u``.
* ``"no_root_beyond_leg_separation"`` (``valid`` False): eq. (14) stays negative up to
  pi/4: the step needed is longer than the model's maximum leg separation pi/2. The point
  returned is the alpha = pi/4 point ``A0 + sqrt(2) l u`` (the longest step the model allows,
  a lower bound of the step needed), ``step_required`` True.
* ``"no_root_step_now"`` (``valid`` False): C is already beyond A0 along u (G outside the
  support polygon) and eq. (14) is positive at alpha = theta0: even a step taken now makes the
  model fall back over A0, so no future step brings it to rest exactly above S. The point
  returned is the step-now point ``A0 + 2 l sin(theta0) u`` (the shortest step the model can
  still take, an upper bound of the step needed), ``step_required`` True.
* ``"anchor_above_com"`` (``valid`` False, slopes only): A0 is not below C (a steep plane
  with the support far uphill); no pendulum about it, the point is G.

One inclined plane (convention 8; the geometry of :mod:`estimators.plane`): gravity stays -z,
so the impact plane stays vertical (through A0 along the horizontal u) and theta, U = m g l
cos(theta) and gamma refer to the vertical; h (convention 1) is C's vertical height, xi_g the
vertical projection of xi onto the plane, A0 chosen in the plane's own metric, l = |C - A0|
and theta0 from the real vector C - A0 (``C_z - A0_z`` replaces h). The plane's section by
the impact plane is a line at ``beta = atan(s . u)`` (s the plane's gradient): for one plane
beta does not depend on alpha (the paper's beta(alpha) is for piecewise planes). The rimless
wheel's chord A0 -> S has length ``2 l sin(alpha)`` and lies on that line, so (paper Fig. 5)
``theta- = alpha - beta`` (leg A0 -> C at impact, signed, positive ahead of A0) and
``theta+ = alpha + beta`` (C behind S just after), and eq. (14) becomes
``E* - psi^2 T_C / eta(theta+) - m g l cos(theta+) = zeta^2 (E0 - T_C / eta(theta-) - m g l
cos(theta-))`` with ``psi = (I_C^gamma - m l^2 sin(theta+) sin(theta-)) / I^gamma(theta-)``
(eq. 10, ``d = l sin`` signed) and zeta unchanged (the legs still meet at 2 alpha, eq. 7).
``S = A0 + 2 l sin(alpha) (cos(beta) u + sin(beta) k)``, on the plane. Choices fixed here
where the paper is silent: the admissible alphas are those whose impact is still ahead,
``theta- >= `` the current signed angle (else the swing foot would already be under the
plane), with ``theta+ >= 0`` (C must still rise to the top over S) and ``alpha >= 0``; the
root is the first sign change above that bound (:func:`estimators._pendulum.step_branch_slope`).
Uphill the impact may come before C passes A0 (``theta- < 0``), and when even the earliest
admissible step (the swing foot touching the plane now) is too long the answer is the flagged
``"no_root_step_now"`` on the near side too: the equal-leg rimless wheel cannot take the short
uphill step (e.g. C 6 cm behind the toe, 10 deg uphill, 0.45 m/s). Downhill the plastic impact
is the model's only loss, so at ``E0 -> m g l+`` the step does not shrink to zero: alpha ->
0.42 rad at 5 deg and 0.52 rad at 10 deg (p = 0.99, gamma = 0), a jump from the no-step
point; for a small downhill beta it is ``alpha ~ (|beta| / p)^(1/3)`` (eq. 14 at e0 = 1 to
fourth order: ``2 alpha |beta| = 2 p alpha^4``), 0.21 rad already at |beta| = 0.01 rad. So
near the step threshold the point is very sensitive to a slight downhill component of u
(the GFPE, whose anchor is the COP, sits at that threshold whenever the COM moves). The
no-step and turn-back distances (conventions 6, 7b) are horizontal (where G comes closest to
A0) and the point is lifted onto the plane.

Choices this module makes where estimators.md leaves room (documented, tested):

* "Far side" (C already beyond A0 along the step direction u, ``(G - A0) . u > 0``) is how
  convention 6's "G outside SP" is decided: it implies G outside SP, and on that side the
  impact angle must lie ahead of the current one, so eq. (14) is solved on
  ``[theta0, pi/4]`` instead of ``(0, pi/4]``. G outside SP on the near side (C moving back
  over the polygon) keeps the no-step/turn-back point but sets ``step_required`` True, as
  convention 6 says a step is always required when G is outside SP.
* The velocity along the leg is dropped (convention 3); the energies use omega^2, so the sign
  of omega (approaching or receding from A0) does not enter.

Known behaviour of conventions 2 and 4 (not a bug here): when xi_g crosses the SP boundary
A0 is continuous but u switches from the ray direction to ``unit(xi_g - A0)`` (the edge
normal), so for an oblique push the step point jumps (about 6 cm at 10 degrees and 11 cm at
20 degrees from the toe normal for an 80 kg, 0.95 m model). With gamma != 0 the point also
jumps at ``E0 = m g l`` (no-step point -> turn-back point; estimators.md 7b).

Everything runs on Python floats with ``math``; eq. (14) is solved in ``x = sin^2(alpha)`` by
the safeguarded Newton iteration of :mod:`estimators._pendulum` (about 4-6 evaluations).
"""

from __future__ import annotations

import math

import numpy as np

from . import _pendulum
from .base import Estimator, register
from .plane import Slope
from .state import BalancePoint, CentroidalState

__all__ = ["SFPE"]

_AT_REST = 1e-9  # |xi_g - G| below this [m] counts as at rest
_TINY = 1e-12  # [m] horizontal distances below this are zero
_SIN_TINY = 1e-9  # sin(theta) below this: gamma is 0 (convention 3)
_NAN = math.nan


@register
class SFPE(Estimator):
    """Spherical foot placement estimator (source paper Section II, estimators.md 1-7b).

    ``estimate`` returns S and ``step_required``; ``diagnostics`` holds ``branch``, ``valid``,
    ``reason`` and the model's figures: ``anchor`` A0 (3,), ``step_direction`` u (3,),
    ``plane_normal`` n = k x u (3,), ``dcm_ground`` xi_g (3,), ``leg_length`` l [m],
    ``theta0`` [rad], ``omega`` [rad/s], ``gamma`` [rad/s], ``alpha`` [rad] (nan unless a
    stepping branch), ``theta_star`` [rad] (turn-back only), ``d_min`` [m] (no-step only),
    ``E0``, ``mgl``, ``T_C`` [J], ``I_C_omega``, ``I_C_gamma`` [kg m^2], ``zeta``, ``psi`` (at
    alpha), ``far_side``, ``g_inside_sp``, ``xi_inside_sp`` (bool), ``iterations`` (int); on a
    slope also ``beta`` [rad] and ``height`` (vertical h) [m].
    See the module docstring for the branches and the point returned in each.
    """

    name = "sfpe"

    def estimate(self, state: CentroidalState) -> BalancePoint:
        """Return the SFPE point of ``state``.

        Args:
            state: The centroidal state (flat or one inclined ground plane).

        Returns:
            The balance point; never raises for a constructed state (see the module docstring
            for the flagged branches).

        """
        m = state.mass
        g = state.gravity
        level, cx, cy, cz, vx, vy, vz, z0, inertia = state.scalars
        slope = None if level else Slope.from_state(state)
        if slope is None:
            hull = state.hull
        else:  # convention 8: gravity along -z, h vertical, SP in the plane (in-plane chart)
            z0 = slope.z(cx, cy)
            hull = slope.polygon(state.hull)
        h = cz - z0

        # Convention 1: DCM and its ground projection.
        b = math.sqrt(h / g)
        dxi_x = b * vx
        dxi_y = b * vy
        xix = cx + dxi_x
        xiy = cy + dxi_y
        edges = hull._lines  # cached edge floats of the CCW hull
        # polygon-frame coordinates of G and xi_g (the horizontal ones on flat ground)
        gq = (cx, cy) if slope is None else slope.chart(cx, cy)
        xq = (xix, xiy) if slope is None else slope.chart(xix, xiy)
        g_inside = _inside(edges, *gq)
        dxi = math.hypot(dxi_x, dxi_y)
        if dxi < _AT_REST:
            return BalancePoint(
                point=np.array([cx, cy, z0]),
                step_required=not g_inside,
                diagnostics={
                    "branch": "at_rest",
                    "valid": True,
                    "reason": "",
                    "dcm_ground": _lift(slope, xix, xiy, z0),
                    "g_inside_sp": g_inside,
                },
            )

        # Convention 2 and 4: anchor A0 and step direction u.
        xi_inside = _inside(edges, *xq)
        ux = dxi_x / dxi
        uy = dxi_y / dxi
        anchor = None
        if xi_inside:
            uq = (ux, uy) if slope is None else slope.chart_vector(ux, uy)
            anchor = hull.ray_exit_xy(*gq, *uq)
        if anchor is None:
            ax, ay = _unchart(slope, *hull.closest_boundary_xy(*xq))
            wx, wy = xix - ax, xiy - ay
            wn = math.hypot(wx, wy)
            if wn > _TINY:
                ux, uy = wx / wn, wy / wn
        else:
            ax, ay = _unchart(slope, *anchor)
        # the anchor's height; the leg's vertical extent (h on flat ground)
        az = z0 if slope is None else slope.z(ax, ay)
        hz = cz - az
        if hz <= _TINY:
            return _anchor_above_com(slope, cx, cy, z0, ax, ay, az, g_inside)

        # Convention 3: spherical coordinates about A0.
        rx = cx - ax
        ry = cy - ay
        rho = math.hypot(rx, ry)
        l2 = rho * rho + hz * hz
        ll = math.sqrt(l2)
        cos0 = hz / ll
        sin0 = rho / ll
        theta0 = math.atan2(rho, hz)
        if rho > _TINY:
            erx, ery = rx / rho, ry / rho
        else:
            erx, ery = -ux, -uy
        omega = (cos0 * (vx * erx + vy * ery) - sin0 * vz) / ll
        gamma = (vy * erx - vx * ery) / (ll * sin0) if sin0 > _SIN_TINY else 0.0

        # Convention 4 and 5: planar inertias and energy.
        nx, ny = -uy, ux
        ic_w = (
            nx * nx * inertia[0][0] + 2.0 * nx * ny * inertia[0][1] + ny * ny * inertia[1][1]
        )
        ic_g = inertia[2][2]
        ml2 = m * l2
        i_w = ic_w + ml2
        i_g0 = ic_g + ml2 * sin0 * sin0
        mgl = m * g * ll
        e0 = 0.5 * i_w * omega * omega + 0.5 * i_g0 * gamma * gamma + mgl * cos0
        k0 = i_g0 * gamma
        t_c = k0 * k0 / (2.0 * ic_g)
        far = rx * ux + ry * uy > _TINY
        # convention 8: the chord A0 -> S lies on the plane's section by the impact plane
        beta = 0.0 if slope is None else math.atan(slope.rise(ux, uy))

        # the diagnostics are built at their first access (BalancePoint.deferred): _diagnostics
        figures = (
            ax, ay, az, ux, uy, nx, ny, slope, xix, xiy, z0, ll, theta0, omega, gamma, e0, mgl,
            t_c, ic_w, ic_g, far, g_inside, xi_inside, beta, h,
        )  # fmt: skip

        if not far and e0 <= mgl:
            # Convention 6: no step; closest approach to A0 with the CMP held at A0.
            d_min = _pendulum.no_step_distance(l2, e0, m * g)
            return _on_segment(
                ax, ay, rx, ry, rho, d_min, slope, z0, not g_inside,
                (*figures, "no_step", _NAN, d_min, 0, 0.0, 0.0),
            )  # fmt: skip

        qg = ml2 / ic_g
        p = ml2 / i_w
        if slope is None:
            branch, angle, its = _pendulum.step_branch(e0 / mgl, t_c / mgl, p, qg, theta0, far)
        else:
            branch, angle, its = _pendulum.step_branch_slope(
                e0 / mgl, t_c / mgl, p, qg, theta0, far, beta
            )
        if branch == "turn_back":
            return _on_segment(
                ax, ay, rx, ry, rho, ll * math.sin(angle), slope, z0, not g_inside,
                (*figures, branch, angle, _NAN, its, 0.0, 0.0),
            )  # fmt: skip

        s = math.sin(angle)
        d = 2.0 * ll * s
        if slope is None:
            point = np.array([ax + d * ux, ay + d * uy, z0])
        else:  # S = A0 + 2 l sin(alpha) (cos(beta) u + sin(beta) k), on the plane
            dh = d * math.cos(beta)
            point = slope.lift(ax + dh * ux, ay + dh * uy)
        return BalancePoint.deferred(
            point, True, branch == "step", _diagnostics, (*figures, branch, angle, p, its, qg, s)
        )


def _diagnostics(
    ax: float, ay: float, az: float, ux: float, uy: float, nx: float, ny: float,
    slope: Slope | None, xix: float, xiy: float, z0: float, ll: float, theta0: float,
    omega: float, gamma: float, e0: float, mgl: float, t_c: float, ic_w: float, ic_g: float,
    far: bool, g_inside: bool, xi_inside: bool, beta: float, h: float, branch: str,
    angle: float, p: float, its: int, qg: float, s: float,
) -> dict[str, object]:  # fmt: skip
    """The SFPE's diagnostics of a no-step, turn-back or stepping answer (class docstring).

    ``angle`` is theta* (turn-back) or alpha (the stepping branches), ``p`` is d_min on the
    no-step branch and ``m l^2 / I^omega`` otherwise, ``s = sin(alpha)``.
    """
    step = branch not in ("no_step", "turn_back")
    diag: dict[str, object] = {
        "valid": True,
        "reason": "",
        "anchor": np.array([ax, ay, az]),
        "step_direction": np.array([ux, uy, 0.0]),
        "plane_normal": np.array([nx, ny, 0.0]),
        "dcm_ground": _lift(slope, xix, xiy, z0),
        "leg_length": ll,
        "theta0": theta0,
        "omega": omega,
        "gamma": gamma,
        "alpha": angle if step else _NAN,
        "theta_star": angle if branch == "turn_back" else _NAN,
        "d_min": p if branch == "no_step" else _NAN,
        "E0": e0,
        "mgl": mgl,
        "T_C": t_c,
        "I_C_omega": ic_w,
        "I_C_gamma": ic_g,
        "zeta": _NAN,
        "psi": _NAN,
        "far_side": far,
        "g_inside_sp": g_inside,
        "xi_inside_sp": xi_inside,
        "iterations": its,
    }
    if slope is not None:
        diag["beta"] = beta
        diag["height"] = h
    diag["branch"] = branch
    if not step:
        return diag
    s2 = s * s
    diag["zeta"] = 1.0 - 2.0 * p * s2
    if slope is None:
        diag["psi"] = (1.0 - qg * s2) / (1.0 + qg * s2)
    else:  # eq. (10) with d+ d- = l^2 sin(theta+) sin(theta-)
        sm = math.sin(angle - beta)
        diag["psi"] = (1.0 - qg * math.sin(angle + beta) * sm) / (1.0 + qg * sm * sm)
    if branch == "no_root_beyond_leg_separation":
        diag["valid"] = False
        diag["reason"] = (
            "sfpe: eq. (14) has no root for alpha in (0, pi/4]: the step needed is beyond "
            "the model's leg separation pi/2; point is the alpha = pi/4 step (a lower bound)"
        )
    elif branch == "no_root_step_now" and slope is None:
        diag["valid"] = False
        diag["reason"] = (
            "sfpe: C is beyond A0 and eq. (14) is positive at alpha = theta0: even a step "
            "now makes the model fall back; point is the alpha = theta0 step (an upper bound)"
        )
    elif branch == "no_root_step_now":
        diag["valid"] = False
        diag["reason"] = (
            "sfpe: eq. (14) is positive at the earliest step the slope allows (the swing "
            f"foot touching the plane now, alpha = {angle:.4g} rad, beta = {beta:.4g} rad): "
            "even a step now makes the model fall back; point is that step (an upper bound)"
        )
    return diag


def _inside(lines: list[tuple[float, ...]], px: float, py: float) -> bool:
    """Return True when (px, py) is inside the CCW convex polygon or on its boundary.

    Same test as ``ConvexPolygon.contains(p, tol=0)`` without its second pass over the edges;
    ``lines`` is the polygon's ``_lines`` (``ex, ey = x1 - x0, y1 - y0``, the same floats).
    """
    for x0, y0, ex, ey, _, _, _ in lines:
        if ex * (py - y0) - ey * (px - x0) < 0.0:
            return False
    return True


def _on_segment(
    ax: float,
    ay: float,
    rx: float,
    ry: float,
    rho: float,
    dist: float,
    slope: Slope | None,
    z0: float,
    step_required: bool,
    figures: tuple[object, ...],
) -> BalancePoint:
    """Return the point at ``dist`` [m] from A0 on the segment A0 -> G (``(rx, ry) = G - A0``).

    ``dist`` is horizontal (where G comes closest to A0); on a slope the point is lifted onto
    the plane (``z0`` is used on flat ground only). ``figures`` are :func:`_diagnostics`'s.
    """
    px, py = _pendulum.segment_point(ax, ay, rx, ry, rho, dist)
    return BalancePoint.deferred(
        _lift(slope, px, py, z0), step_required, True, _diagnostics, figures
    )


def _lift(slope: Slope | None, x: float, y: float, z0: float) -> np.ndarray:
    """The ground point above (x, y): at ``z0`` on flat ground, on the plane on a slope."""
    return np.array([x, y, z0]) if slope is None else slope.lift(x, y)


def _unchart(slope: Slope | None, qx: float, qy: float) -> tuple[float, float]:
    """Horizontal coordinates of a polygon-frame point (identity on flat ground)."""
    return (qx, qy) if slope is None else slope.unchart(qx, qy)


def _anchor_above_com(
    slope: Slope | None, cx: float, cy: float, z0: float, ax: float, ay: float, az: float,
    g_inside: bool,
) -> BalancePoint:  # fmt: skip
    """The flagged answer when the anchor is not below C (a steep slope far from C)."""
    return BalancePoint(
        point=_lift(slope, cx, cy, z0),
        step_required=not g_inside,
        diagnostics={
            "branch": "anchor_above_com",
            "valid": False,
            "reason": (
                f"sfpe: the anchor A0 ({ax:.4g}, {ay:.4g}, {az:.4g}) is not below the COM: "
                "no inverted pendulum about it; point is G"
            ),
            "anchor": np.array([ax, ay, az]),
            "g_inside_sp": g_inside,
        },
    )
