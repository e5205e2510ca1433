r"""Instantaneous capture point (Pratt et al. 2006) on the linear inverted pendulum.

.. math::

    \omega_0 = \sqrt{g / h}, \qquad \mathrm{ICP} = G + v_h / \omega_0

with G the ground projection of the COM, h its height and v_h the horizontal (orthogonal to k)
part of the COM velocity. A step is required iff the ICP lies outside the support polygon.

On an inclined plane (:mod:`estimators.plane`: gravity along -z, G the point of the plane
vertically below C, h the vertical height ``C_z - z(C_x, C_y)``, v_h the (x, y) velocity) the
ICP is the same formula, lifted vertically onto the plane. This is the LIPM on the plane: a
point mass whose COM moves parallel to the plane, pushed along ``C - p`` from a COP p on the
plane, has ``m C'' = lambda (C - p) - m g k`` with ``C_z - p_z = s . (C_h - p_h) + h`` (s the
plane's gradient), and ``C_z'' = s . C_h''`` gives ``lambda / m = g / h`` exactly, so
``C_h'' = (g / h) (C_h - p_h)``: the flat LIPM in the horizontal coordinates with the
*vertical* height. Margins are in-plane distances.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Estimator, register
from .plane import Slope
from .state import BalancePoint, CentroidalState

__all__ = ["ICP"]


@register
class ICP(Estimator):
    """Instantaneous capture point: where to put the COP (or step) so the LIPM comes to rest.

    Diagnostics: ``valid`` (always True), ``omega0`` [1/s], ``margin`` signed distance of the
    ICP to the support boundary [m] (positive inside).
    """

    name = "icp"

    def estimate(self, state: CentroidalState) -> BalancePoint:
        """Return the ICP of ``state`` (on the ground plane) and whether it leaves the support."""
        level, cx, cy, _, vx, vy, _, _, _ = state.scalars
        if not level:
            return _icp_on_slope(state)
        h = state.height
        omega0 = math.sqrt(state.gravity / h)
        # k = (0, 0, 1): G = (C_x, C_y, C_z - h) and v_h = (v_x, v_y, 0), the general
        # G + (v - (v . k) k) / omega0 to the last bit (but for the sign of a zero)
        inv = 1.0 / omega0
        px = cx + vx * inv
        py = cy + vy * inv
        margin = state.hull.signed_distance((px, py))
        return BalancePoint(
            np.array([px, py, state.ground_projection.item(2)]),
            margin < 0.0,
            {"valid": True, "omega0": omega0, "margin": margin},
        )


def _icp_on_slope(state: CentroidalState) -> BalancePoint:
    """The ICP on an inclined plane (module docstring): vertical h, lifted onto the plane."""
    plane = Slope.from_state(state)
    cx, cy, cz = state.com.tolist()
    vx, vy, _ = state.com_vel.tolist()
    h = plane.height(cx, cy, cz)
    omega0 = math.sqrt(state.gravity / h)
    inv = 1.0 / omega0
    px = cx + vx * inv
    py = cy + vy * inv
    margin = plane.signed_distance(plane.polygon(state.hull), px, py)
    return BalancePoint(
        plane.lift(px, py),
        margin < 0.0,
        {"valid": True, "omega0": omega0, "margin": margin, "height": h},
    )
