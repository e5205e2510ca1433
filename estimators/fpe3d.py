"""3D foot placement estimator (Millard, McPhee, Kubica 2012).

1. Transfer the centroidal angular momentum to G: ``H_G = H_C + (C - G) x (m v)``.
2. Plane normal n: the horizontal part of H_G, normalised; when it is ~0, the direction
   ``k x v_h``; when v_h is ~0 too the body is at rest and the answer is G. Step direction
   ``u = n x k``.
3. Projection error ``eps = |k . H_G| / |H_G|``: the share of momentum the planar model ignores.
4. Planar inputs ``J = n^T I_C n``, ``w_n = n . (I_C^-1 H_C)``, ``v_u = u . v``, ``v_k = k . v``.
5. Solve the planar FPE (:func:`estimators.fpe.solve_planar_fpe`) for phi and answer
   ``F = G + h tan(phi) u``; a step is required iff F lies outside the support polygon.

On an inclined plane (:mod:`estimators.plane`) gravity stays -z: k = (0, 0, 1), G is the point
of the plane vertically below C, h the vertical height, so the plane normal n and u stay
horizontal. Assumption: the foot lands *on the plane* along u (in the vertical plane through G
along u, whose section of the ground has slope ``rise = s . u``):
:func:`estimators.fpe.solve_planar_fpe_slope` solves for the horizontal step ``d`` with C
``h - rise d`` above the foot, and ``F = G + d u + rise d k``. Margins are in-plane distances.

Scalar work on Python floats (the 3x3 solve by the adjugate): a few microseconds per estimate.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Estimator, register
from .fpe import PlanarFPE, solve_planar_fpe, solve_planar_fpe_slope
from .plane import Slope
from .state import BalancePoint, CentroidalState

__all__ = ["FPE3D"]

# A speed below this [m/s] counts as zero: momenta are compared as m h times a speed.
_SPEED_EPS = 1e-9


@register
class FPE3D(Estimator):
    """3D FPE: the planar FPE in the vertical plane normal to the horizontal part of H_G.

    Diagnostics: ``valid``/``reason``, ``plane`` ("momentum", "velocity" when the horizontal
    momentum vanished and k x v_h was used, "rest"), ``plane_normal`` n (3,), ``direction`` u
    (3,), ``projection_error`` eps [-], ``H_G`` (3,) [kg m^2/s], ``phi`` [rad], ``leg_length``
    [m], ``step_length`` |F - G| [m] (horizontal on a slope), ``inertia_plane`` J [kg m^2],
    ``w_n`` [rad/s], ``v_u``, ``v_k`` [m/s], ``flipped`` (True when n was reversed so the body
    rotates toward u),
    ``iterations`` of the root finder, ``margin`` signed distance of F to the support [m]
    (in-plane); on a slope also ``rise`` (the plane's slope along u) and ``height`` (vertical).
    """

    name = "fpe3d"

    def estimate(self, state: CentroidalState) -> BalancePoint:
        """Return the 3D FPE point of ``state`` and whether it leaves the support."""
        m = state.mass
        level, cx, cy, cz, vx, vy, vz, _, inertia = state.scalars
        hx, hy, hz = state.angular_momentum.tolist()
        if level:
            slope = None
            h = state.height
            gz = state.ground_projection.item(2)
            hull = state.hull
        else:  # gravity along -z: G vertically below C, h vertical (estimators.plane)
            slope = Slope.from_state(state)
            gz = slope.z(cx, cy)
            h = cz - gz
            hull = slope.polygon(state.hull)
        # k = (0, 0, 1) on both paths, so G = (C_x, C_y, G_z), r = C - G = (0, 0, r_z): the
        # products with the zero components of k and r are left out (the general formulas'
        # values to the last bit, but for the sign of a zero).
        gx, gy = cx, cy

        # 1. H_G = H_C + r x (m v), r = C - G.
        rz = cz - gz
        Hx = hx - m * (rz * vy)
        Hy = hy + m * (rz * vx)
        Hz = hz
        Hnorm = math.sqrt(Hx * Hx + Hy * Hy + Hz * Hz)
        eps = abs(Hz) / Hnorm if Hnorm > 0.0 else 0.0

        # 2. Plane normal n (the horizontal part of H_G) and step direction u = n x k.
        nx, ny = Hx, Hy
        nn = math.sqrt(nx * nx + ny * ny)
        plane = "momentum"
        vk = vz
        if nn <= _SPEED_EPS * m * h:
            if math.sqrt(vx * vx + vy * vy) <= _SPEED_EPS:  # |v_h|
                margin = hull.signed_distance(_xy(slope, gx, gy))
                return BalancePoint(
                    np.array([gx, gy, gz]),
                    margin < 0.0,
                    {
                        "valid": True, "reason": "", "plane": "rest",
                        "projection_error": eps, "H_G": np.array([Hx, Hy, Hz]),
                        "phi": 0.0, "leg_length": h, "step_length": 0.0, "margin": margin,
                    },
                )
            nx, ny = -vy, vx  # k x v_h
            nn = math.sqrt(nx * nx + ny * ny)
            plane = "velocity"
        nx, ny, nz = nx / nn, ny / nn, 0.0
        ux, uy, uz = ny, -nx, 0.0

        # 4. Planar inputs: J = n^T I n, w_n = n . I^-1 H_C (adjugate solve), v_u, v_k.
        (a, b_, c), (d, e, f), (g_, hh, i) = inertia
        A, B, C = e * i - f * hh, f * g_ - d * i, d * hh - e * g_
        det = a * A + b_ * B + c * C
        wxc = (A * hx + (c * hh - b_ * i) * hy + (b_ * f - c * e) * hz) / det
        wyc = (B * hx + (a * i - c * g_) * hy + (c * d - a * f) * hz) / det
        J = nx * (a * nx + b_ * ny) + ny * (d * nx + e * ny)
        w_n = nx * wxc + ny * wyc
        v_u = ux * vx + uy * vy
        flipped = J * w_n + m * h * v_u < 0.0
        if flipped:  # rotate toward u: the planar model then steps forward
            nx, ny, nz, ux, uy, uz = -nx, -ny, -nz, -ux, -uy, -uz
            w_n, v_u = -w_n, -v_u

        # 5. Planar FPE and the foot point.
        if slope is None:
            sol = solve_planar_fpe(m, J, h, v_u, vk, w_n, state.gravity)
            s = sol.step
            px, py, pz = gx + s * ux, gy + s * uy, gz
        else:
            rise = slope.rise(ux, uy)
            sol = solve_planar_fpe_slope(m, J, h, v_u, vk, w_n, state.gravity, rise)
            s = sol.step  # horizontal; the point is lifted onto the plane
            px, py = gx + s * ux, gy + s * uy
            pz = slope.z(px, py)
        margin = hull.signed_distance(_xy(slope, px, py))
        # the diagnostics are built at their first access (BalancePoint.deferred): _diagnostics
        return BalancePoint.deferred(
            np.array([px, py, pz]), margin < 0.0, sol.valid, _diagnostics,
            (sol, plane, nx, ny, nz, ux, uy, uz, eps, Hx, Hy, Hz, s, J, w_n, v_u, vk, flipped,
             margin, None if slope is None else (rise, h)),
        )  # fmt: skip


def _diagnostics(
    sol: PlanarFPE, plane: str, nx: float, ny: float, nz: float, ux: float, uy: float,
    uz: float, eps: float, Hx: float, Hy: float, Hz: float, s: float, J: float, w_n: float,
    v_u: float, vk: float, flipped: bool, margin: float, on_slope: tuple[float, float] | None,
) -> dict[str, object]:  # fmt: skip
    """The 3D FPE's diagnostics (class docstring); ``on_slope`` is ``(rise, h)`` on a slope."""
    diag: dict[str, object] = {
        "valid": sol.valid, "reason": sol.reason, "plane": plane,
        "plane_normal": np.array([nx, ny, nz]), "direction": np.array([ux, uy, uz]),
        "projection_error": eps, "H_G": np.array([Hx, Hy, Hz]),
        "phi": sol.phi, "leg_length": sol.leg_length, "step_length": s,
        "inertia_plane": J, "w_n": w_n, "v_u": v_u, "v_k": vk, "flipped": flipped,
        "iterations": sol.iterations, "margin": margin,
    }  # fmt: skip
    if on_slope is not None:
        diag["rise"], diag["height"] = on_slope
    return diag


def _xy(slope: Slope | None, x: float, y: float) -> tuple[float, float]:
    """Coordinates of the ground point above (x, y) in the polygon's frame (chart on a slope)."""
    return (x, y) if slope is None else slope.chart(x, y)
