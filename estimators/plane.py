r"""One inclined ground plane as the estimators see it (estimators.md convention 8).

Conventions fixed here for every estimator on a tilted plane (they reduce to the flat-ground
conventions when the normal is ``(0, 0, 1)``):

* **Gravity is -z.** :class:`~estimators.CentroidalState` carries the gravity magnitude only,
  so "up" ``k = (0, 0, 1)`` for every estimator on every plane; on a slope the plane's unit
  normal ``n`` is not ``k``. Angles from "vertical", energies ``m g l cos(theta)`` and
  "horizontal" velocities all refer to ``k``.
* **G and h along gravity.** ``G`` is the point of the plane vertically below C and
  ``h = C_z - z(C_x, C_y)`` its vertical height (the LIPM on a slope, see
  :mod:`estimators.icp`, is exact with this h). ``CentroidalState.height`` and
  ``ground_projection`` are measured along the normal; the estimators do not use them on a
  slope (``h_normal = h n_z``).
* **The support polygon lies in the plane.** ``support_polygon`` holds the horizontal
  ``(x, y)`` coordinates of its vertices; the polygon is their vertical lift onto the plane.
  Distances, closest points and margins are measured *in the plane*, through the isometric
  chart :meth:`Slope.chart`; containment is the same in the chart and in the horizontal
  projection (the lift is an affine bijection).
* Every point an estimator returns is on the plane: its horizontal coordinates lifted
  vertically, ``z = z(x, y)``.

The chart: with ``s`` the plane's gradient (``z = z_P + s . (xy - xy_P)``) and
``lam = sqrt(1 + s . s)`` the plane's inverse ``n_z``, the map

.. math::

    q(xy) = xy + s \, \frac{s \cdot xy}{1 + \lambda}

stretches the horizontal projection by ``lam`` along ``s`` (the uphill direction) and leaves
the contour direction alone, so ``|q(a) - q(b)|`` is the in-plane distance of the lifted points
(``|d|^2 + (s . d)^2``). It needs no uphill unit vector, so it is smooth as the tilt goes to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import ConvexPolygon
from .state import CentroidalState

__all__ = ["Slope", "is_flat"]


def is_flat(state: CentroidalState) -> bool:
    """True when the state's ground normal is exactly ``(0, 0, 1)`` (the flat-ground code path).

    Any other normal, however close, takes the inclined-plane path; the two agree to the
    rounding of the tilt (tests check the 1e-6 rad limit).
    """
    nx, ny, _ = state.ground_normal.tolist()
    return nx == 0.0 and ny == 0.0


@dataclass(frozen=True)
class Slope:
    """The ground plane of a state, with gravity along -z.

    Attributes:
        px: x of the plane's reference point [m].
        py: y of the plane's reference point [m].
        pz: z of the plane's reference point [m].
        sx: Gradient ``dz/dx`` of the plane [-] (``-n_x / n_z``).
        sy: Gradient ``dz/dy`` of the plane [-] (``-n_y / n_z``).
        normal: The unit normal (3,).
    """

    px: float
    py: float
    pz: float
    sx: float
    sy: float
    normal: np.ndarray

    @classmethod
    def from_state(cls, state: CentroidalState) -> Slope:
        """The plane of ``state.ground_point`` and ``state.ground_normal``."""
        px, py, pz = state.ground_point.tolist()
        nx, ny, nz = state.ground_normal.tolist()
        return cls(px, py, pz, -nx / nz, -ny / nz, state.ground_normal)

    @property
    def tilt(self) -> float:
        """Angle of the plane from horizontal [rad], in [0, pi/2)."""
        return math.atan(math.hypot(self.sx, self.sy))

    def z(self, x: float, y: float) -> float:
        """Height of the plane at the horizontal point ``(x, y)`` [m]."""
        return self.pz + self.sx * (x - self.px) + self.sy * (y - self.py)

    def lift(self, x: float, y: float) -> np.ndarray:
        """The point of the plane vertically above/below ``(x, y)``, shape (3,)."""
        return np.array([x, y, self.z(x, y)])

    def height(self, x: float, y: float, z: float) -> float:
        """Vertical height of the point ``(x, y, z)`` above the plane [m] (along gravity)."""
        return z - self.z(x, y)

    def rise(self, ux: float, uy: float) -> float:
        """Slope ``dz/ds`` of the plane along the horizontal unit direction ``(ux, uy)`` [-].

        ``atan`` of it is the angle beta of any segment of the plane in the vertical plane
        along ``(ux, uy)``, positive uphill.
        """
        return self.sx * ux + self.sy * uy

    def chart(self, x: float, y: float) -> tuple[float, float]:
        """Isometric in-plane coordinates of the lifted point ``(x, y)`` [m] (module docstring)."""
        dx, dy = x - self.px, y - self.py
        sx, sy = self.sx, self.sy
        c = (sx * dx + sy * dy) / (1.0 + math.sqrt(1.0 + sx * sx + sy * sy))
        return dx + sx * c, dy + sy * c

    def unchart(self, qx: float, qy: float) -> tuple[float, float]:
        """Inverse of :meth:`chart`: the horizontal ``(x, y)`` of in-plane coordinates [m]."""
        sx, sy = self.sx, self.sy
        lam = math.sqrt(1.0 + sx * sx + sy * sy)
        c = (sx * qx + sy * qy) / (lam * (1.0 + lam))
        return qx - sx * c + self.px, qy - sy * c + self.py

    def chart_vector(self, ux: float, uy: float) -> tuple[float, float]:
        """The chart image of the horizontal vector ``(ux, uy)`` (the map is linear)."""
        sx, sy = self.sx, self.sy
        c = (sx * ux + sy * uy) / (1.0 + math.sqrt(1.0 + sx * sx + sy * sy))
        return ux + sx * c, uy + sy * c

    def polygon(self, hull: ConvexPolygon) -> ConvexPolygon:
        """The support polygon in the chart: in-plane distances, still convex and CCW.

        The chart is linear with a positive determinant (``lam``), so it keeps the hull's
        vertex order and convexity; no new hull is built.
        """
        return ConvexPolygon(np.array([self.chart(x, y) for x, y in hull.vertices.tolist()]))

    def signed_distance(self, poly: ConvexPolygon, x: float, y: float) -> float:
        """In-plane signed distance of the lifted ``(x, y)`` to ``poly`` (from :meth:`polygon`)."""
        return poly.signed_distance(self.chart(x, y))
