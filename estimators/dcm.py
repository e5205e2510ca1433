r"""Divergent component of motion, 3D (Englsberger et al. 2015).

.. math::

    b = \sqrt{\Delta z_{vrp} / g}, \qquad \xi = C + b\,v

with ``dz_vrp = h`` (the COM height) unless configured. The balance point is the ground
projection of xi (along k); on flat ground with ``dz_vrp = h`` it is the ICP. Under the DCM
dynamics ``cdot = -(C - xi)/b``, ``xidot = (xi - r_vrp)/b`` and ``r_ecmp = r_vrp - dz_vrp k``.
A step is required iff the projection lies outside the support polygon.

On an inclined plane (:mod:`estimators.plane`: gravity along -z) h is the vertical height of C
above the plane, ``k = (0, 0, 1)`` and the balance point is the projection of xi *along
gravity* onto the plane; with ``dz_vrp = h`` it equals the ICP on the plane (same horizontal
coordinates ``C_h + b v_h``). Under the DCM dynamics with the eCMP on the plane,
``C_z'' = s . C_h''`` (the COM moves parallel to the plane, s its gradient) holds exactly when
``dz_vrp = h``. Margins are in-plane distances.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Estimator, register
from .errors import ConfigError
from .plane import Slope
from .state import BalancePoint, CentroidalState

__all__ = ["DCM"]


@register
class DCM(Estimator):
    """3D DCM and its ground projection.

    Args:
        dz_vrp: Height of the VRP above the eCMP in [m] (sets ``b = sqrt(dz_vrp / g)``), > 0;
            None (default) uses the current COM height h.

    Raises:
        ConfigError: ``dz_vrp`` not a finite number > 0.

    Diagnostics: ``valid`` (always True), ``xi`` the 3D DCM [m] (3,), ``b`` [s], ``dz_vrp`` [m],
    ``margin`` signed distance of the projection to the support boundary [m] (positive inside).

    """

    name = "dcm"

    def __init__(self, dz_vrp: float | None = None) -> None:
        if dz_vrp is not None:
            try:
                val = float(dz_vrp)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"dz_vrp: expected a number > 0 m or None, got {dz_vrp!r}"
                ) from None
            if not (math.isfinite(val) and val > 0.0):
                raise ConfigError(f"dz_vrp: expected a finite number > 0 m or None, got {val}")
            dz_vrp = val
        self.dz_vrp = dz_vrp

    def __repr__(self) -> str:
        return f"DCM(dz_vrp={self.dz_vrp!r})"

    def estimate(self, state: CentroidalState) -> BalancePoint:
        """Return the ground projection of the DCM and whether it leaves the support."""
        level, cx, cy, cz, vx, vy, vz, oz, _ = state.scalars
        if not level:
            return self._on_slope(state)
        dz = state.height if self.dz_vrp is None else self.dz_vrp
        b = math.sqrt(dz / state.gravity)
        xx, xy, xz = cx + b * vx, cy + b * vy, cz + b * vz
        # k = (0, 0, 1): the projection xi - ((xi - P) . k) k, to the last bit (but for the
        # sign of a zero)
        d = xz - oz  # height of xi above the ground
        margin = state.hull.signed_distance((xx, xy))
        return BalancePoint.deferred(
            np.array([xx, xy, xz - d]), margin < 0.0, True, _diagnostics,
            (xx, xy, xz, b, dz, margin),
        )  # fmt: skip

    def _on_slope(self, state: CentroidalState) -> BalancePoint:
        """The DCM on an inclined plane: vertical h, xi projected along gravity onto the plane."""
        plane = Slope.from_state(state)
        cx, cy, cz = state.com.tolist()
        vx, vy, vz = state.com_vel.tolist()
        dz = plane.height(cx, cy, cz) if self.dz_vrp is None else self.dz_vrp
        b = math.sqrt(dz / state.gravity)
        xx, xy, xz = cx + b * vx, cy + b * vy, cz + b * vz
        margin = plane.signed_distance(plane.polygon(state.hull), xx, xy)
        return BalancePoint.deferred(
            plane.lift(xx, xy), margin < 0.0, True, _diagnostics, (xx, xy, xz, b, dz, margin)
        )


def _diagnostics(
    xx: float, xy: float, xz: float, b: float, dz: float, margin: float
) -> dict[str, object]:
    """The DCM's diagnostics (class docstring), built at their first access."""
    return {"valid": True, "xi": np.array([xx, xy, xz]), "b": b, "dz_vrp": dz, "margin": margin}
