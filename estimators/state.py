"""Input and output values shared by every estimator: pure data, numpy only.

The conventions are those of ``shared/reference/estimators.md``: world frame, ``k`` is the unit
vector against gravity (the ground normal on flat ground), all points are 3-vectors.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidState
from .geometry import ConvexPolygon

__all__ = ["BalancePoint", "CentroidalState"]


def _array(name: str, value: Any, shape: str) -> np.ndarray:
    """Convert ``value`` to a float array, naming ``name`` when it is not numeric."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidState(
            f"{name}: expected a numeric array of shape {shape}, got {value!r}"
        ) from None


def _vector(name: str, value: ArrayLike, n: int) -> np.ndarray:
    arr = value if type(value) is np.ndarray and value.dtype == float else _array(
        name, value, f"({n},)"
    )
    if arr.shape != (n,):
        raise InvalidState(
            f"{name}: expected shape ({n},), got {arr.shape} (value {arr.tolist()})"
        )
    # Plain-float checks: a handful of math calls cost far less than np.isfinite + np.all on
    # tiny arrays, and a state is built at every control tick.
    for x in arr.tolist():
        if not math.isfinite(x):
            raise InvalidState(f"{name}: must be finite, got {arr.tolist()}")
    return arr


def _check_inertia(inertia: np.ndarray) -> list[list[float]]:
    """Symmetric positive-definite 3x3, checked on floats (Sylvester's criterion); its rows."""
    rows = inertia.tolist()
    (a, b, c), (d, e, f), (g, h, i) = rows
    for x in (a, b, c, d, e, f, g, h, i):
        if not math.isfinite(x):
            raise InvalidState(f"inertia: must be finite, got {inertia.tolist()}")
    scale = max(abs(a), abs(e), abs(i), abs(b), abs(c), abs(f), 1e-300)
    if max(abs(b - d), abs(c - g), abs(f - h)) > 1e-9 * scale:
        raise InvalidState(f"inertia: must be symmetric, got {inertia.tolist()}")
    minor2 = a * e - b * d
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    # Relative thresholds: a positive-definite inertia has minors of order scale^k.
    if not (a > 1e-12 * scale and minor2 > 1e-12 * scale**2 and det > 1e-12 * scale**3):
        raise InvalidState(f"inertia: must be positive-definite, got {inertia.tolist()}")
    return rows


@dataclass(frozen=True, eq=False)
class CentroidalState:
    """Everything a balance-point estimator may read about the robot at one instant.

    Args:
        mass: Total mass in [kg], > 0.
        com: Centre of mass C in [m], shape (3,), strictly above the ground plane.
        com_vel: COM velocity v in [m/s], shape (3,).
        angular_momentum: Centroidal angular momentum H_C about C in [kg m^2/s], shape (3,).
        inertia: Centroidal composite-rigid-body inertia I_C about C in [kg m^2], shape (3, 3),
            symmetric positive-definite.
        support_polygon: Ground vertices of the support in [m], shape (N, 2), any order,
            duplicates allowed (it is hulled); at least 3 distinct points, non-zero area.
        cop: Centre of pressure on the ground in [m], shape (2,), or None when unknown.
        gravity: Gravity magnitude g in [m/s^2], > 0.
        ground_point: A point of the ground plane in [m], shape (3,).
        ground_normal: Unit normal of the ground plane (against gravity), shape (3,).
        time: Time stamp in [s].

    Raises:
        InvalidState: (a ValueError) naming the field and the value when any field is invalid.
    """

    mass: float
    com: np.ndarray
    com_vel: np.ndarray
    angular_momentum: np.ndarray
    inertia: np.ndarray
    support_polygon: np.ndarray
    cop: np.ndarray | None = None
    gravity: float = 9.81
    ground_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ground_normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    time: float = 0.0

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name in ("mass", "gravity", "time"):
            raw = getattr(self, name)
            try:
                val = float(raw)
            except (TypeError, ValueError):
                raise InvalidState(f"{name}: expected a number, got {raw!r}") from None
            if not math.isfinite(val):
                raise InvalidState(f"{name}: must be finite, got {val}")
            put(name, val)
        if self.mass <= 0.0:
            raise InvalidState(f"mass: must be > 0 kg, got {self.mass}")
        if self.gravity <= 0.0:
            raise InvalidState(f"gravity: must be > 0 m/s^2 (a magnitude), got {self.gravity}")
        put("com", _vector("com", self.com, 3))
        put("com_vel", _vector("com_vel", self.com_vel, 3))
        put("angular_momentum", _vector("angular_momentum", self.angular_momentum, 3))
        put("ground_point", _vector("ground_point", self.ground_point, 3))
        normal = _vector("ground_normal", self.ground_normal, 3)
        nx, ny, nz = normal.tolist()
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-9:
            raise InvalidState(f"ground_normal: must be non-zero, got {normal.tolist()}")
        if norm != 1.0:
            normal = normal / norm
        if nz <= 0.0:
            raise InvalidState(f"ground_normal: must point up (z > 0), got {normal.tolist()}")
        put("ground_normal", normal)

        inertia = self.inertia
        if not (type(inertia) is np.ndarray and inertia.dtype == float):
            inertia = _array("inertia", inertia, "(3, 3)")
        if inertia.shape != (3, 3):
            raise InvalidState(f"inertia: expected shape (3, 3), got {inertia.shape}")
        _check_inertia(inertia)
        put("inertia", inertia)

        poly = self.support_polygon
        if not (type(poly) is np.ndarray and poly.dtype == float):
            poly = _array("support_polygon", poly, "(N, 2)")
        if poly.ndim != 2 or poly.shape[1] != 2:
            raise InvalidState(f"support_polygon: expected shape (N, 2), got {poly.shape}")
        # finiteness is checked by the hull below (one pass over the vertices)
        put("support_polygon", poly)

        if self.cop is not None:
            put("cop", _vector("cop", self.cop, 2))

        if self.height <= 0.0:
            raise InvalidState(
                f"com: must be above the ground plane, got height {self.height:.6g} m "
                f"(com {self.com.tolist()})"
            )
        # Hull now so that a degenerate polygon is reported at construction, not in an estimator.
        _ = self.hull

    @classmethod
    def trusted(
        cls, mass: float, com: np.ndarray, com_vel: np.ndarray, angular_momentum: np.ndarray,
        inertia: np.ndarray, support_polygon: np.ndarray, cop: np.ndarray | None,
        gravity: float, ground_point: np.ndarray, ground_normal: np.ndarray, time: float,
    ) -> CentroidalState:  # fmt: skip
        """Build a state from a producer that guarantees the types and shapes (the extractor).

        Skips only what such a caller guarantees: float64 arrays of the right shapes, a finite
        positive ``mass``/``gravity`` and a finite ``ground_point``/``ground_normal`` fixed at
        its construction. Still checked, with the messages of the validating constructor: every
        per-tick value finite (NaN guard: a non-finite value falls back to the full
        validation, which names the field), the inertia symmetric positive-definite, the
        normal normalised, the COM above the ground, the polygon's hull (built here).
        The arrays are taken as they are (no copies): pass arrays the caller will not modify.

        Raises:
            InvalidState: as the validating constructor.
        """
        vals = com.tolist()
        vals += com_vel.tolist()
        vals += angular_momentum.tolist()
        if cop is not None:
            vals += cop.tolist()
        # one test for all: a NaN or an infinity makes the sum non-finite (so does an overflow
        # of huge finite values: the validating constructor then decides, as for a NaN)
        if not math.isfinite(sum(vals)):
            return cls(
                mass, com, com_vel, angular_momentum, inertia, support_polygon, cop,
                gravity, ground_point, ground_normal, time,
            )  # fmt: skip
        rows = _check_inertia(inertia)
        nx, ny, nz = ground_normal.tolist()
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm != 1.0:
            ground_normal = ground_normal / norm
        self = object.__new__(cls)
        d = self.__dict__
        # the floats every estimator starts from (the ``scalars`` property, without its calls)
        d["scalars"] = (
            nx == 0.0 and ny == 0.0, *vals[:6], ground_point.item(2), rows
        )  # fmt: skip
        d["mass"] = float(mass)
        d["com"] = com
        d["com_vel"] = com_vel
        d["angular_momentum"] = angular_momentum
        d["inertia"] = inertia
        d["support_polygon"] = support_polygon
        d["cop"] = cop
        d["gravity"] = float(gravity)
        d["ground_point"] = ground_point
        d["ground_normal"] = ground_normal
        d["time"] = float(time)
        if nx == 0.0 and ny == 0.0 and nz == 1.0:
            # flat ground: the cached properties' values without their numpy calls, equal to
            # the last bit (dot(C - P, (0, 0, 1)) = C_z - P_z; G = C - h k)
            cx, cy, cz = vals[0], vals[1], vals[2]
            h = cz - ground_point.item(2)
            d["height"] = h
            d["ground_projection"] = np.array([cx - h * 0.0, cy - h * 0.0, cz - h])
        if self.height <= 0.0:
            raise InvalidState(
                f"com: must be above the ground plane, got height {self.height:.6g} m "
                f"(com {self.com.tolist()})"
            )
        _ = self.hull
        return self

    # -- derived quantities, computed once per state and shared by every estimator ------------
    @property
    def up(self) -> np.ndarray:
        """Unit vector k against gravity (the ground normal), shape (3,)."""
        return self.ground_normal

    @cached_property
    def scalars(
        self,
    ) -> tuple[bool, float, float, float, float, float, float, float, list[list[float]]]:
        """``(level, C_x, C_y, C_z, v_x, v_y, v_z, P_z, I_C rows)`` as Python floats.

        ``level`` is True when the ground normal is exactly ``(0, 0, 1)`` (the flat-ground
        path, :func:`estimators.plane.is_flat`), ``P_z`` the height of ``ground_point``, the
        last item the inertia as nested lists. Computed once per state and shared by every
        estimator: they run on floats, and each ``tolist`` costs about as much as ten float
        operations.
        """
        nx, ny, _ = self.ground_normal.tolist()
        return (
            nx == 0.0 and ny == 0.0, *self.com.tolist(), *self.com_vel.tolist(),
            self.ground_point.item(2), self.inertia.tolist(),
        )  # fmt: skip

    @cached_property
    def height(self) -> float:
        """Height h of C above the ground plane along k in [m]."""
        return float(np.dot(self.com - self.ground_point, self.ground_normal))

    @cached_property
    def ground_projection(self) -> np.ndarray:
        """G: the ground projection of C along k, shape (3,)."""
        h = self.height
        cx, cy, cz = self.com.tolist()
        nx, ny, nz = self.ground_normal.tolist()
        return np.array([cx - h * nx, cy - h * ny, cz - h * nz])

    @cached_property
    def hull(self) -> Any:
        """The support polygon as a :class:`estimators.geometry.ConvexPolygon` (CCW hull)."""
        try:
            return ConvexPolygon.from_points(self.support_polygon)
        except ValueError as exc:
            raise InvalidState(f"support_polygon: {exc}") from None

    def ground_z(self, xy: ArrayLike) -> float:
        """Height of the ground plane at horizontal point ``xy`` in [m]."""
        x, y = float(np.asarray(xy)[0]), float(np.asarray(xy)[1])
        p, n = self.ground_point, self.ground_normal
        return float(p[2] - (n[0] * (x - p[0]) + n[1] * (y - p[1])) / n[2])

    def on_ground(self, xy: ArrayLike) -> np.ndarray:
        """Lift a horizontal point onto the ground plane, shape (3,)."""
        x, y = float(np.asarray(xy)[0]), float(np.asarray(xy)[1])
        return np.array([x, y, self.ground_z((x, y))])


@dataclass(frozen=True, eq=False, init=False)
class BalancePoint:
    """One estimator's answer.

    Args:
        point: The balance point on the ground in [m], shape (3,).
        step_required: True when the estimator says a step is needed to recover.
        diagnostics: Estimator-specific figures (anchor, leg length, alpha, energy, plane
            normal, projection error, ``valid``/``reason`` when the model cannot answer, ...).

    An estimator may also build its answer with :meth:`deferred`: the diagnostics are then
    made from the figures it kept, at their first access (the same values; the control loop
    reads only ``point``, ``step_required`` and ``valid``).
    """

    point: np.ndarray
    step_required: bool
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def __init__(
        self, point: np.ndarray, step_required: bool, diagnostics: dict[str, Any] | None = None
    ) -> None:
        # Every estimator builds one per control tick: writing the instance dict directly costs
        # half of the generated frozen __init__ (object.__setattr__ per field). Still frozen.
        d = self.__dict__
        d["point"] = point
        d["step_required"] = step_required
        d["diagnostics"] = {} if diagnostics is None else diagnostics

    @classmethod
    def deferred(
        cls, point: np.ndarray, step_required: bool, valid: bool,
        build: Callable[..., dict[str, Any]], args: tuple[Any, ...],
    ) -> BalancePoint:  # fmt: skip
        """An answer whose ``diagnostics`` are ``build(*args)``, made at their first access.

        Five estimators answer at every control tick and their diagnostics (a dozen or two
        figures, several of them 3-vectors) are read by tests, plots and logs only: building
        them costs about as much as an estimator's own arithmetic. ``args`` must be immutable
        values (floats, strings, tuples), ``valid`` the value of ``build(*args)["valid"]``.
        """
        self = object.__new__(cls)
        d = self.__dict__
        d["point"] = point
        d["step_required"] = step_required
        d["_valid"] = valid
        d["_build"] = (build, args)
        return self

    def __getattr__(self, name: str) -> Any:
        # only reached for a name the instance does not hold: deferred diagnostics, built once
        d = self.__dict__
        if name == "diagnostics" and "_build" in d:
            build, args = d.pop("_build")
            diag = d["diagnostics"] = build(*args)
            return diag
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def valid(self) -> bool:
        """False when the estimator's model could not answer this state (see ``diagnostics``)."""
        d = self.__dict__
        if "_build" in d:
            return d["_valid"]
        return bool(self.diagnostics.get("valid", True))
