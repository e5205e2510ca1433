"""Support-polygon geometry used by every estimator: hull, containment, ray exit, closest point.

Polygons are convex, counter-clockwise, in the horizontal (x, y) plane. The hull is Andrew's
monotone chain on plain floats: support polygons have 4-16 vertices and are rebuilt at every
control tick, where ``scipy.spatial.ConvexHull`` (Qhull) costs about ten times more in call
overhead than the whole computation (tests check the two agree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidState

__all__ = ["ConvexPolygon", "convex_hull"]



def _sorted_if_apart(flat: list[list[float]], tol: float) -> list[tuple[float, float]] | None:
    """The points sorted, when no two are within ``2 tol`` of each other in both x and y.

    Two points of one ``tol`` grid cell of :func:`convex_hull` differ by at most ``tol`` (up to
    rounding) in each coordinate, so then every cell holds one point and the cells' dedupe
    would keep them all: its result is exactly this sorted list. A support polygon's sole
    corners are centimetres apart, so this is the common case, and it costs a sort and one
    pass instead of a dictionary of rounded keys. None (take the dedupe) when two points are
    that close, or for a non-finite or huge (``>= 1e15``) coordinate.
    """
    pts = sorted(map(tuple, flat))
    lim = 2.0 * tol
    n = len(pts)
    for i in range(n):
        x0, y0 = pts[i]
        if not (-1e15 < x0 < 1e15 and -1e15 < y0 < 1e15):  # NaN fails too
            return None
        j = i + 1
        while j < n and pts[j][0] - x0 < lim:
            if abs(pts[j][1] - y0) < lim:
                return None
            j += 1
    return pts  # type: ignore[return-value]


def convex_hull(points: ArrayLike, tol: float = 1e-9) -> np.ndarray:
    """Counter-clockwise convex hull of 2D points, collinear and duplicate points removed.

    Args:
        points: (N, 2) array-like in [m].
        tol: Points closer than this in [m] count as duplicates.

    Returns:
        (M, 2) hull vertices, counter-clockwise, starting at the lowest-x (then lowest-y) vertex.

    Raises:
        InvalidState: (a ValueError) fewer than 3 distinct points, non-finite points, or all
            points collinear (zero area).
    """
    return np.array(_hull_vertices(points, tol), dtype=float)


def _hull_vertices(points: ArrayLike, tol: float = 1e-9) -> list[tuple[float, float]]:
    """The vertices of :func:`convex_hull` as a list of float pairs (raises as it does)."""
    arr = np.asarray(points, dtype=float).reshape(-1, 2)
    flat = arr.tolist()
    pts = _sorted_if_apart(flat, tol)
    if pts is None:
        # Near-duplicates collapse onto the first point of their tol grid cell (input
        # coordinates are kept). Comparing only neighbours in sorted order misses
        # near-duplicates that sort apart, e.g. (0, 0), (0, 1), (1e-20, 0), which then broke
        # the chain below.
        inv = 1.0 / tol
        cells: dict[tuple[int, int], tuple[float, float]] = {}
        try:
            for x, y in flat:
                cells.setdefault((round(x * inv), round(y * inv)), (x, y))
        except (ValueError, OverflowError):
            # round() refuses NaN and infinity: the finiteness check runs only then
            for x, y in flat:
                if not (math.isfinite(x) and math.isfinite(y)):
                    raise InvalidState(f"must be finite, got {flat}") from None
            raise
        pts = sorted(cells.values())
    if len(pts) < 3:
        raise InvalidState(f"needs at least 3 distinct points, got {len(pts)}: {flat}")
    # Andrew's monotone chain; the left-turn test is inlined (this runs every control tick).
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2:
            o, q = lower[-2], lower[-1]
            if (q[0] - o[0]) * (p[1] - o[1]) - (q[1] - o[1]) * (p[0] - o[0]) > 0.0:
                break
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2:
            o, q = upper[-2], upper[-1]
            if (q[0] - o[0]) * (p[1] - o[1]) - (q[1] - o[1]) * (p[0] - o[0]) > 0.0:
                break
            upper.pop()
        upper.append(p)
    chain = lower[:-1] + upper[:-1]
    # Drop a vertex within tol of the one kept before it (two points of neighbouring grid cells).
    hull: list[tuple[float, float]] = []
    for p in chain:
        if not hull or abs(p[0] - hull[-1][0]) > tol or abs(p[1] - hull[-1][1]) > tol:
            hull.append(p)
    while (
        len(hull) > 1 and abs(hull[0][0] - hull[-1][0]) <= tol
        and abs(hull[0][1] - hull[-1][1]) <= tol
    ):
        hull.pop()
    if len(hull) < 3:
        raise InvalidState(f"has zero area (all points collinear): {flat}")
    area = 0.0
    px, py = hull[-1]
    for x, y in hull:
        area += px * y - x * py
        px, py = x, y
    area *= 0.5
    if area <= 1e-12:
        raise InvalidState(f"has zero area ({area:.3g} m^2): {flat}")
    return hull


@dataclass(frozen=True, eq=False)
class ConvexPolygon:
    """A convex polygon with counter-clockwise vertices (M, 2) in [m]."""

    vertices: np.ndarray

    @classmethod
    def from_points(cls, points: ArrayLike) -> ConvexPolygon:
        """Hull ``points`` (any order, duplicates allowed).

        Raises:
            InvalidState: (a ValueError) fewer than 3 distinct points or zero area.
        """
        hull = _hull_vertices(points)
        poly = cls(np.array(hull, dtype=float))
        # every estimator reads the edge data: build it from the hull's own floats
        poly.__dict__["_lines"] = cls._line_data(hull)
        return poly

    # Edge data as Python floats: the hot paths below run on scalars. Built once per polygon.
    @staticmethod
    def _line_data(
        v: list[tuple[float, float]] | list[list[float]],
    ) -> list[tuple[float, float, float, float, float, float, float]]:
        lines = []
        x0, y0 = v[0]
        for x1, y1 in v[1:] + v[:1]:  # edges (v[i], v[i+1]), counter-clockwise from vertex 0
            ex, ey = x1 - x0, y1 - y0
            ll = ex * ex + ey * ey
            lines.append((x0, y0, ex, ey, 1.0 / math.sqrt(ll), 1.0 / ll, ll))
            x0, y0 = x1, y1
        return lines

    @cached_property
    def _lines(self) -> list[tuple[float, float, float, float, float, float, float]]:
        """Per edge (x0, y0, ex, ey, 1/|e|, 1/|e|^2, |e|^2): origin, direction and lengths."""
        return self._line_data(self.vertices.tolist())

    @cached_property
    def _edges(self) -> list[tuple[float, float, float, float]]:
        """Per edge (x0, y0, x1, y1), counter-clockwise from vertex 0."""
        v = self.vertices.tolist()
        return [(x0, y0, x1, y1) for (x0, y0), (x1, y1) in zip(v, v[1:] + v[:1], strict=True)]

    @property
    def area(self) -> float:
        """Area in [m^2]."""
        return 0.5 * sum(x0 * y1 - x1 * y0 for x0, y0, x1, y1 in self._edges)

    @property
    def centroid(self) -> np.ndarray:
        """Area centroid (2,) in [m]."""
        a = cx = cy = 0.0
        for x0, y0, x1, y1 in self._edges:
            c = x0 * y1 - x1 * y0
            a += c
            cx += (x0 + x1) * c
            cy += (y0 + y1) * c
        a *= 0.5
        return np.array([cx / (6.0 * a), cy / (6.0 * a)])

    def signed_distance(self, p: ArrayLike) -> float:
        """Distance from ``p`` to the boundary in [m]: positive inside, negative outside."""
        px, py = float(p[0]), float(p[1])  # type: ignore[index, arg-type]
        # One pass. Inside a convex polygon the boundary distance is the smallest distance to
        # an edge's line (the polygon is the intersection of the edges' half-planes). Outside,
        # the nearest boundary point lies on an edge whose line has p on its outer side, so
        # only those edges need the (clamped) segment distance.
        best_in = math.inf
        best_out = math.inf
        for x0, y0, ex, ey, il, ill, _ in self._lines:
            wx, wy = px - x0, py - y0
            c = ex * wy - ey * wx
            if c >= 0.0:
                d = c * il
                if d < best_in:
                    best_in = d
            else:
                t = (wx * ex + wy * ey) * ill
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                dx, dy = wx - t * ex, wy - t * ey
                d = dx * dx + dy * dy
                if d < best_out:
                    best_out = d
        if best_out == math.inf:
            return best_in
        return -math.sqrt(best_out)

    def contains(self, p: ArrayLike, tol: float = 0.0) -> bool:
        """True when ``p`` is inside the polygon or within ``tol`` [m] outside it."""
        px, py = float(p[0]), float(p[1])  # type: ignore[index, arg-type]
        for x0, y0, ex, ey, _, _, _ in self._lines:  # ex, ey = x1 - x0, y1 - y0, cached
            if ex * (py - y0) - ey * (px - x0) < 0.0:
                return self.signed_distance(p) >= -tol
        return True

    def closest_boundary_point(self, p: ArrayLike) -> np.ndarray:
        """The point of the boundary closest to ``p`` (inside or outside), shape (2,)."""
        return np.array(self.closest_boundary_xy(float(p[0]), float(p[1])))  # type: ignore[index, arg-type]

    def closest_boundary_xy(self, px: float, py: float) -> tuple[float, float]:
        """:meth:`closest_boundary_point` on floats: ``(x, y)`` of the closest boundary point."""
        best = math.inf
        bx = by = 0.0
        for x0, y0, ex, ey, _, _, ll in self._lines:  # ex, ey = x1 - x0, y1 - y0; ll = |e|^2
            t = ((px - x0) * ex + (py - y0) * ey) / ll
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            qx, qy = x0 + t * ex, y0 + t * ey
            d = (px - qx) ** 2 + (py - qy) ** 2
            if d < best:
                best, bx, by = d, qx, qy
        return bx, by

    def ray_exit(self, origin: ArrayLike, direction: ArrayLike) -> np.ndarray | None:
        """Furthest intersection of the ray ``origin + t d`` (t >= 0) with the boundary.

        For an origin inside the polygon this is the unique exit point. For an origin outside it
        is the far crossing when the ray passes through the polygon.

        Returns:
            (2,) point, or None when the ray misses the polygon or ``direction`` is ~0.
        """
        ox, oy = float(origin[0]), float(origin[1])  # type: ignore[index, arg-type]
        dx, dy = float(direction[0]), float(direction[1])  # type: ignore[index, arg-type]
        hit = self.ray_exit_xy(ox, oy, dx, dy)
        return None if hit is None else np.array(hit)

    def ray_exit_xy(
        self, ox: float, oy: float, dx: float, dy: float
    ) -> tuple[float, float] | None:
        """:meth:`ray_exit` on floats: ``(x, y)`` of the exit point, or None."""
        if dx * dx + dy * dy < 1e-24:
            return None
        t_far = -math.inf
        for x0, y0, ex, ey, _, _, _ in self._lines:  # ex, ey = x1 - x0, y1 - y0, cached
            den = dx * ey - dy * ex
            if abs(den) < 1e-15:
                continue
            # origin + t d = v0 + s e
            wx, wy = x0 - ox, y0 - oy
            t = (wx * ey - wy * ex) / den
            s = (wx * dy - wy * dx) / den
            if -1e-12 <= s <= 1.0 + 1e-12 and t >= -1e-12 and t > t_far:
                t_far = t
        if t_far == -math.inf:
            return None
        t_far = max(t_far, 0.0)
        return ox + t_far * dx, oy + t_far * dy
