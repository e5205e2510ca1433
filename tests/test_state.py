"""CentroidalState validation (every bad field names itself and its value) and derived values."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import estimators
from estimators import BalancePoint, CentroidalState, InvalidState
from estimators.geometry import ConvexPolygon

NAN, INF = float("nan"), float("inf")
SQUARE = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])


def good(**over):
    kw = dict(
        mass=80.0, com=np.array([0.01, 0.02, 0.9]), com_vel=np.array([0.3, 0.0, 0.0]),
        angular_momentum=np.array([0.0, 1.0, 0.0]), inertia=np.diag([12.0, 11.0, 3.0]),
        support_polygon=SQUARE,
    )
    kw.update(over)
    return kw


BAD = [
    # (override, exact start of the message)
    (dict(mass=0.0), "mass: must be > 0 kg, got 0.0"),
    (dict(mass=-3.0), "mass: must be > 0 kg, got -3.0"),
    (dict(mass=NAN), "mass: must be finite, got nan"),
    (dict(mass=INF), "mass: must be finite, got inf"),
    (dict(mass="heavy"), "mass: expected a number, got 'heavy'"),
    (dict(gravity=0.0), "gravity: must be > 0 m/s^2 (a magnitude), got 0.0"),
    (dict(gravity=-9.81), "gravity: must be > 0 m/s^2 (a magnitude), got -9.81"),
    (dict(time=NAN), "time: must be finite, got nan"),
    (dict(com=[NAN, 0.0, 0.9]), "com: must be finite, got [nan, 0.0, 0.9]"),
    (dict(com=[0.0, INF, 0.9]), "com: must be finite, got [0.0, inf, 0.9]"),
    (dict(com=[0.0, 0.9]), "com: expected shape (3,), got (2,) (value [0.0, 0.9])"),
    (dict(com=[0.0, 0.0, 0.0]), "com: must be above the ground plane, got height 0 m"),
    (dict(com=[0.0, 0.0, -0.2]), "com: must be above the ground plane, got height -0.2 m"),
    (dict(com_vel=[0.0, NAN, 0.0]), "com_vel: must be finite, got [0.0, nan, 0.0]"),
    (dict(com_vel=np.zeros((3, 1))),
     "com_vel: expected shape (3,), got (3, 1) (value [[0.0], [0.0], [0.0]])"),
    (dict(com="up"), "com: expected a numeric array of shape (3,), got 'up'"),
    (dict(com=[[0.0, 0.0], [1.0]]), "com: expected a numeric array of shape (3,), got [[0.0, 0.0], "
     "[1.0]]"),
    (dict(inertia="diag"), "inertia: expected a numeric array of shape (3, 3), got 'diag'"),
    (dict(support_polygon=[[0, 0], [1]]),
     "support_polygon: expected a numeric array of shape (N, 2), got [[0, 0], [1]]"),
    (dict(angular_momentum=[INF, 0, 0]), "angular_momentum: must be finite, got [inf, 0.0, 0.0]"),
    (dict(angular_momentum=np.zeros(4)), "angular_momentum: expected shape (3,), got (4,)"),
    (dict(inertia=np.diag([1.0, 2.0])), "inertia: expected shape (3, 3), got (2, 2)"),
    (dict(inertia=np.full((3, 3), NAN)), "inertia: must be finite, got [[nan, nan, nan]"),
    (dict(inertia=np.array([[10.0, 1.0, 0], [0, 10, 0], [0, 0, 3]])),
     "inertia: must be symmetric, got [[10.0, 1.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 3.0]]"),
    (dict(inertia=np.diag([10.0, -1.0, 3.0])),
     "inertia: must be positive-definite, got [[10.0, 0.0, 0.0], [0.0, -1.0, 0.0]"),
    (dict(inertia=np.diag([10.0, 0.0, 3.0])), "inertia: must be positive-definite, got"),
    (dict(support_polygon=[[0, 0], [1, 1]]), "support_polygon: needs at least 3 distinct points, "
     "got 2: [[0.0, 0.0], [1.0, 1.0]]"),
    (dict(support_polygon=[[0, 0], [1, 1], [0, 0], [1, 1]]),
     "support_polygon: needs at least 3 distinct points, got 2"),
    (dict(support_polygon=[[0, 0], [0.1, 0.1], [0.2, 0.2]]),
     "support_polygon: has zero area (all points collinear): [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]]"),
    (dict(support_polygon=np.zeros((4, 3))), "support_polygon: expected shape (N, 2), got (4, 3)"),
    (dict(support_polygon=np.zeros(6)), "support_polygon: expected shape (N, 2), got (6,)"),
    (dict(support_polygon=[[0, 0], [1, 0], [NAN, 1]]),
     "support_polygon: must be finite, got [[0.0, 0.0], [1.0, 0.0], [nan, 1.0]]"),
    (dict(cop=[0.0, 0.0, 0.0]), "cop: expected shape (2,), got (3,)"),
    (dict(cop=[NAN, 0.0]), "cop: must be finite, got [nan, 0.0]"),
    (dict(ground_point=[0.0, 0.0]), "ground_point: expected shape (3,), got (2,)"),
    (dict(ground_normal=[0.0, 0.0, 0.0]), "ground_normal: must be non-zero, got [0.0, 0.0, 0.0]"),
    (dict(ground_normal=[0.0, 0.0, -1.0]), "ground_normal: must point up (z > 0), got [0.0, 0.0, "
     "-1.0]"),
]


@pytest.mark.parametrize(("override", "message"), BAD, ids=[m.split(":")[0] + str(i)
                                                          for i, (_, m) in enumerate(BAD)])
def test_bad_input_raises_invalid_state_naming_field_and_value(override, message) -> None:
    with pytest.raises(InvalidState, match="^" + re.escape(message)) as info:
        CentroidalState(**good(**override))
    assert isinstance(info.value, ValueError)  # InvalidState is a ValueError
    assert "\n" not in str(info.value)  # one-line message


def test_valid_state_and_derived_values() -> None:
    s = CentroidalState(**good(cop=[0.01, 0.0], time=1.5))
    assert s.mass == 80.0 and isinstance(s.mass, float) and s.time == 1.5
    assert s.height == pytest.approx(0.9, abs=1e-15)
    np.testing.assert_allclose(s.ground_projection, [0.01, 0.02, 0.0], atol=1e-15)
    np.testing.assert_array_equal(s.up, [0.0, 0.0, 1.0])
    assert isinstance(s.hull, ConvexPolygon)
    assert s.hull.area == pytest.approx(0.04)
    # cached: the same objects each time
    assert s.hull is s.hull and s.ground_projection is s.ground_projection
    np.testing.assert_array_equal(s.cop, [0.01, 0.0])


def test_polygon_in_any_order_with_duplicates_is_hulled_counter_clockwise() -> None:
    pts = np.array([[0.1, -0.1], [-0.1, 0.1], [0.1, 0.1], [0.0, 0.0], [-0.1, -0.1], [0.1, 0.1]])
    s = CentroidalState(**good(support_polygon=pts))
    v = s.hull.vertices
    assert len(v) == 4
    area2 = sum(v[i, 0] * v[(i + 1) % 4, 1] - v[(i + 1) % 4, 0] * v[i, 1] for i in range(4))
    assert area2 == pytest.approx(0.08)  # positive: counter-clockwise


def test_array_likes_are_converted_and_frozen() -> None:
    s = CentroidalState(**good(com=[0, 0, 1], com_vel=(0, 0, 0), mass=np.float32(70)))
    assert isinstance(s.com, np.ndarray) and s.com.dtype == float
    with pytest.raises(AttributeError):
        s.mass = 3.0  # type: ignore[misc]


def test_tilted_ground_height_and_projection() -> None:
    a = math.radians(10.0)
    n = np.array([-math.sin(a), 0.0, math.cos(a)])
    s = CentroidalState(**good(com=[0.0, 0.0, 1.0], ground_normal=2.0 * n,
                               ground_point=[0.0, 0.0, 0.05]))
    np.testing.assert_allclose(s.ground_normal, n, atol=1e-15)  # normalised
    assert s.height == pytest.approx(0.95 * math.cos(a), rel=1e-14)
    G = s.ground_projection
    assert (G - s.ground_point) @ n == pytest.approx(0.0, abs=1e-15)  # on the plane
    assert s.ground_z(G[:2]) == pytest.approx(G[2], abs=1e-15)
    np.testing.assert_allclose(s.on_ground([0.3, -0.2]), [0.3, -0.2, 0.05 + 0.3 * math.tan(a)],
                               atol=1e-15)


def test_com_below_raised_ground_is_rejected() -> None:
    with pytest.raises(InvalidState, match=r"^com: must be above the ground plane, got height "
                       r"-0\.1 m \(com \[0\.0, 0\.0, 0\.9\]\)"):
        CentroidalState(**good(com=[0.0, 0.0, 0.9], ground_point=[0.0, 0.0, 1.0]))


def test_balance_point_valid_flag() -> None:
    assert BalancePoint(np.zeros(3), False).valid
    assert not BalancePoint(np.zeros(3), True, {"valid": False, "reason": "x"}).valid


def test_balance_point_is_frozen_with_keyword_construction_and_replace() -> None:
    import dataclasses

    bp = BalancePoint(point=np.ones(3), step_required=True)
    assert bp.diagnostics == {} and bp.valid
    assert BalancePoint(np.ones(3), False).diagnostics is not bp.diagnostics  # no shared default
    with pytest.raises(dataclasses.FrozenInstanceError):
        bp.step_required = False  # type: ignore[misc]
    other = dataclasses.replace(bp, step_required=False)
    assert other.step_required is False and other.point is bp.point
    assert "step_required=True" in repr(bp)


def test_deferred_balance_point_builds_its_diagnostics_once_at_first_access() -> None:
    import dataclasses

    calls = []

    def build(a: float, b: tuple[float, float]) -> dict:
        calls.append(1)
        return {"valid": False, "reason": "r", "a": a, "b": np.array(b)}

    bp = BalancePoint.deferred(np.ones(3), True, False, build, (2.0, (1.0, 3.0)))
    assert not bp.valid and bp.step_required and not calls  # valid needs no build
    assert bp.diagnostics["a"] == 2.0 and bp.diagnostics["b"].tolist() == [1.0, 3.0]
    assert bp.diagnostics is bp.diagnostics and len(calls) == 1  # built once, then kept
    assert not bp.valid
    other = dataclasses.replace(bp, step_required=False)  # as a plain BalancePoint
    assert other.diagnostics is bp.diagnostics and not other.valid
    assert "reason': 'r'" in repr(bp)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        bp.nothing  # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        bp.diagnostics = {}  # type: ignore[misc]


def test_scalars_are_the_states_floats() -> None:
    for s in (CentroidalState(**good()), CentroidalState.trusted(**_trusted_kwargs())):
        level, cx, cy, cz, vx, vy, vz, pz, rows = s.scalars
        assert level is True
        assert [cx, cy, cz, vx, vy, vz] == s.com.tolist() + s.com_vel.tolist()
        assert pz == s.ground_point[2] and rows == s.inertia.tolist()
    a = math.radians(5.0)
    tilted = CentroidalState(**good(ground_normal=[math.sin(a), 0.0, math.cos(a)]))
    assert tilted.scalars[0] is False


# -- the extractor's trusted constructor: same state, same errors ------------------------------
def _trusted_kwargs() -> dict:
    return dict(
        mass=175.0, com=np.array([0.02, 0.01, 1.05]), com_vel=np.array([0.4, -0.1, 0.02]),
        angular_momentum=np.array([0.5, 3.0, -0.2]), inertia=np.diag([28.0, 25.0, 6.0]),
        support_polygon=np.array([[-0.1, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.1, 0.2]]),
        cop=np.array([0.05, 0.0]), gravity=9.81, ground_point=np.zeros(3),
        ground_normal=np.array([0.0, 0.0, 1.0]), time=0.25,
    )


def test_trusted_constructor_equals_the_validating_one() -> None:
    kw = _trusted_kwargs()
    a, b = CentroidalState(**kw), CentroidalState.trusted(**kw)
    for name in ("mass", "gravity", "time", "height"):
        assert getattr(a, name) == getattr(b, name)
    for name in ("com", "com_vel", "angular_momentum", "inertia", "support_polygon", "cop",
                 "ground_point", "ground_normal", "ground_projection"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.hull.vertices, b.hull.vertices)
    for name in estimators.available():
        pa, pb = estimators.get(name).estimate(a), estimators.get(name).estimate(b)
        np.testing.assert_array_equal(pa.point, pb.point)
        assert pa.step_required == pb.step_required


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("com_vel", np.array([np.nan, 0.0, 0.0]), "com_vel: must be finite"),
        ("angular_momentum", np.array([0.0, np.inf, 0.0]), "angular_momentum: must be finite"),
        ("com", np.array([0.0, 0.0, -0.1]), "com: must be above the ground plane"),
        ("inertia", np.diag([1.0, -1.0, 1.0]), "inertia: must be positive-definite"),
        ("inertia", np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "inertia: must be symmetric"),
        ("support_polygon", np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), "support_polygon"),
    ],
)
def test_trusted_constructor_keeps_the_guards(field: str, value: np.ndarray, message: str) -> None:
    kw = _trusted_kwargs()
    kw[field] = value
    with pytest.raises(InvalidState, match=message):
        CentroidalState.trusted(**kw)
