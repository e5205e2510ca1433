"""Ground truth (bench.truth): the search on analytic regions, the region geometry, the table,
the scores, and the physics: labels, regions, replays, the LIPM agreement, determinism.

The physics tests run on atlas with small budgets on a 2-worker pool shared by the module; each
region fixture is computed once. The regions are those of the reference controller (the one
that takes the forced step).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from bench.backends import make_pool
from bench.config import PushConfig, SweepConfig, TrialConfig
from bench.report import make_report
from bench.sweep import run_sweep
from bench.trial import run_trial
from bench.truth import (
    Foothold,
    NoiseConfig,
    Raster,
    Region,
    SearchConfig,
    TruthConfig,
    TruthSchemaError,
    calls,
    forced_trial,
    points,
    read_truth,
    regions_of,
    run_state,
    run_truth,
    scoreboard,
    search,
    validate,
    write_truth,
)
from bench.truth import run as truth_run
from bench.truth.figure import region_figure
from bench.truth.geometry import lipm_capturable
from bench.truth.prelude import SwingLaw, prelude, replay
from bench.truth.rows import blank
from bench.truth.run import rollout
from bench.truth.schema import columns as truth_columns
from bench.truth.search import foot_regions
from controllers.capture import lipm_bounds
from estimators import evaluate, get
from estimators.errors import ConfigError
from estimators.geometry import ConvexPolygon


# -- analytic helpers --------------------------------------------------------------------------
def _sole(c: tuple[float, float], hl: float = 0.13, hw: float = 0.065) -> np.ndarray:
    x, y = c
    return np.array([[x + hl, y + hw], [x + hl, y - hw], [x - hl, y - hw], [x - hl, y + hw]])


FH = Foothold("left", _sole((0.0, -0.1)), _sole((0.0, 0.1)), reach=0.9)


def _drive(
    inside: Callable[[float, float], bool], cfg: SearchConfig, seeds: list[np.ndarray]
) -> tuple[Any, int]:
    """Run the search against an analytic region; return (FootSearch, rollouts)."""
    gen = search({"left": FH}, {"left": seeds}, cfg)
    n = 0
    try:
        batch = next(gen)
        while True:
            n += len(batch)
            batch = gen.send([inside(p.x, p.y) for p in batch])
    except StopIteration as stop:
        return stop.value["left"], n


def _truth_area(inside: Callable[[float, float], bool], raster: Raster) -> float:
    c = raster.centres()
    m = np.array([inside(x, y) for x, y in c]) & FH.feasible(c)
    return float(m.sum()) * raster.cell**2


def disk(x: float, y: float) -> bool:
    return math.hypot(x - 0.05, y - 0.6) < 0.2


# -- the search on analytic regions --------------------------------------------------------------
def test_search_finds_a_disk_within_its_bracket_and_refining_converges() -> None:
    raster = Raster.around([FH], 0.01)
    true = _truth_area(disk, raster)
    seeds = [np.array([0.05, 0.55]), FH.swing_centre]
    coarse, n1 = _drive(disk, SearchConfig(adapt=False), seeds)
    fine, n2 = _drive(disk, SearchConfig(rays=16, depth=4, budget=500, adapt=False), seeds)
    (m1, lo1, hi1), (m2, lo2, hi2) = foot_regions(coarse, raster), foot_regions(fine, raster)
    assert coarse.star_ok and fine.star_ok
    assert n1 <= 60 and n2 > n1
    # star-shaped: the truth lies in each bracket, and refining narrows it
    assert lo1.area <= true <= hi1.area and lo2.area <= true <= hi2.area
    assert hi2.area - lo2.area < 0.5 * (hi1.area - lo1.area)
    assert abs(m1.area - true) / true < 0.15 and abs(m2.area - true) / true < 0.05


def test_the_budget_caps_the_rollouts() -> None:
    seeds = [np.array([0.05, 0.55]), FH.swing_centre]
    for budget in (1, 5, 17, 60):
        _, n = _drive(disk, SearchConfig(budget=budget), seeds)
        assert n <= budget


def test_a_failed_check_falls_back_to_the_grid_in_its_wedge() -> None:
    # a disk with a small hole exactly where the inside check of wedge 0 goes (found on the
    # plain disk; the rays pass more than the hole's radius away, so they are the same): the
    # region is not star-shaped from the seed there
    seed = np.array([0.05, 0.6])
    cfg = SearchConfig(budget=80, adapt=False)
    plain, _ = _drive(disk, cfg, [seed])
    (hole,) = [p.xy for p, ok in plain.samples if p.kind == "check0" and p.ray == 0 and ok]

    def holed(x: float, y: float) -> bool:
        return disk(x, y) and math.hypot(x - hole[0], y - hole[1]) > 0.02

    s, _ = _drive(holed, cfg, [seed])
    assert not s.star_ok and 0 in s.components[0].fallback
    raster = Raster.around([FH], 0.01)
    mid, _, _ = foot_regions(s, raster)
    assert not mid.contains(hole)  # the nearest-sample rule there: the failed check
    for p, ok in s.samples:  # every sample agrees with the final region
        assert mid.contains(p.xy) == ok, p


def test_no_recovering_seed_or_scan_point_is_an_empty_region() -> None:
    s, n = _drive(lambda x, y: False, SearchConfig(budget=20, scan=6), [np.array([0.0, 0.6])])
    assert not s.components and n == 1 + 6
    assert foot_regions(s, Raster.around([FH], 0.01))[0].empty


# -- geometry ------------------------------------------------------------------------------------
def test_region_of_a_disk_area_distance_depth_nearest_polygons() -> None:
    raster = Raster(-1.0, -1.0, 0.01, 201, 201)
    c = raster.centres()
    r = 0.3
    reg = Region(raster, (np.hypot(c[:, 0] - 0.2, c[:, 1]) < r).reshape(201, 201))
    assert reg.area == pytest.approx(math.pi * r**2, rel=0.02)
    assert reg.signed_distance((0.2, 0.0)) == pytest.approx(r, abs=0.01)
    assert reg.signed_distance((0.8, 0.0)) == pytest.approx(-(0.6 - r), abs=0.01)
    deep, depth = reg.deepest()
    assert np.allclose(deep, (0.2, 0.0), atol=0.011) and depth == pytest.approx(r, abs=0.011)
    _, d = reg.nearest((0.2, -0.9))
    assert d == pytest.approx(0.9 - r, abs=0.01)
    (ring,) = reg.polygons()
    area = 0.5 * abs(
        np.dot(ring[:, 0], np.roll(ring[:, 1], 1)) - np.dot(ring[:, 1], np.roll(ring[:, 0], 1))
    )
    assert area == pytest.approx(math.pi * r**2, rel=0.03)
    assert math.isnan(Region(raster, np.zeros((201, 201), bool)).signed_distance((0, 0)))


def test_foothold_keeps_the_soles_apart_and_within_reach() -> None:
    ok = FH.feasible(np.array([[0.0, -0.1], [0.0, 0.035], [0.0, 0.045], [0.0, 0.9], [0.6, 0.5]]))
    # overlap, 0.5 cm short of the 1 cm clearance, clear, beyond the reach, clear
    assert ok.tolist() == [False, False, True, False, True]
    assert FH.ray_length(FH.swing_centre, np.array([0.0, -1.0])) == pytest.approx(0.06, abs=0.006)


def test_lipm_capture_needs_the_icp_at_touchdown_in_the_new_support() -> None:
    law = SwingLaw(nominal=0.35, min_ratio=0.7, max_step=0.6)
    pts = np.array([[0.0, 0.1], [0.0, 0.6]])
    inside = lipm_capturable(FH, pts, FH.stance_centre, 2.92, law)  # ICP over the stance sole
    assert inside.all()
    xi = FH.stance_centre + np.array([0.0, 0.3])  # diverging left: only the far target covers it
    assert lipm_capturable(FH, pts, xi, 2.92, law).tolist() == [False, True]


# -- configuration, schema, scores ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: SearchConfig(budget=0), "budget: expected an integer >= 1, got 0"),
        (
            lambda: SearchConfig(feet=("middle",)),
            "feet: expected left and/or right, got ['middle']",
        ),
        (lambda: SearchConfig(cell=0.1), "cell: at most 0.05 m (the region's resolution), got 0.1"),
        (lambda: NoiseConfig(com=-1.0), "noise.com: must be a finite number >= 0 [m], got -1.0"),
        (
            lambda: TruthConfig(delays=()),
            "delays: empty; give at least one delay [s] or none (default)",
        ),
        (
            lambda: TruthConfig(windows=(0.1, -1)),
            "windows: each must be a finite number > 0 [s], got -1",
        ),
    ],
)
def test_bad_settings_name_the_field(build: Callable[[], Any], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        build()
    assert str(err.value) == message


def _blank_rows(n: int) -> list[dict[str, Any]]:
    names = ["icp", "sfpe"]
    rows = []
    for i in range(n):
        base = {
            "trial_id": f"{i:016x}",
            "index": i,
            "model": "atlas",
            "stance": "double",
            "estimator": "sfpe",
            "policy": "estimator",
            "stepping": True,
            "push_kind": "velocity",
            "direction_deg": 90.0 * (i % 2),
            "magnitude": 0.3 + i,
            "magnitude_unit": "m/s",
            "push_dv_mps": 0.3,
            "push_start_s": 0.3,
            "push_duration_s": 0.0,
            "seed": 0,
            "orig_status": "fell",
            "orig_stepped": True,
            "orig_landed_x": 0.1,
            "orig_landed_y": 0.2,
            "orig_call_s": 0.0,
            "orig_early_step": False,
            "noise_com_m": 0.0,
            "noise_com_vel_mps": 0.0,
            "noise_angmom": 0.0,
            "noise_cop_m": 0.0,
            "noise_seed": 0,
        }
        r = blank(base, names)
        r.update(decision_delay_s=0.02, status="no_decision", message="test")
        rows.append(r)
    return rows


def test_truth_table_checks_its_dtypes_on_write_and_read(tmp_path: Path) -> None:
    df = pd.DataFrame(_blank_rows(3))
    path = write_truth(validate(df), tmp_path / "truth.parquet")
    back = read_truth(tmp_path)
    assert len(back) == 3 and str(back["step_needed"].dtype) == "boolean"
    bad = df.assign(step_needed=["yes", None, None])
    with pytest.raises(TruthSchemaError, match='"step_needed" column has some non-boolean'):
        write_truth(bad, path)
    with pytest.raises(TruthSchemaError, match="truth table is missing columns: area_m2"):
        validate(df.drop(columns=["area_m2"]))
    with pytest.raises(TruthSchemaError, match="duplicated"):
        validate(pd.concat([df, df.iloc[:1]]))
    with pytest.raises(TruthSchemaError, match='"status" column has values outside'):
        validate(df.assign(status="maybe"))
    with pytest.raises(ConfigError, match="no such file"):
        read_truth(tmp_path / "nothing.parquet")
    names = [c.name for c in truth_columns()]
    assert len(names) == len(set(names))


def test_step_call_scores_count_and_time_the_calls() -> None:
    rows = _blank_rows(4)
    # labels: needed, needed, not, not; icp calls at 0.01 (in time), 0.3 (late), 0.0, never
    for r, need, c in zip(
        rows, (True, True, False, False), (0.01, 0.3, 0.0, math.nan), strict=True
    ):
        r.update(step_needed=need, icp_call_s=c, sfpe_call_s=0.01 if need else math.nan)
    df = validate(pd.DataFrame(rows))
    c = calls(df).set_index("estimator")  # in time: by push end + 0.02 s
    assert (c.loc["icp", ["tp", "fp", "fn", "tn"]] == [1, 1, 1, 1]).all()
    assert c.loc["icp", "precision"] == 0.5 and c.loc["icp", "recall"] == 0.5
    assert c.loc["icp", "latency_s"] == pytest.approx(0.01)
    assert c.loc["sfpe", "precision"] == 1.0 and c.loc["sfpe", "recall"] == 1.0
    late = calls(df, 0.5).set_index("estimator")
    assert late.loc["icp", "recall"] == 1.0
    assert set(scoreboard(df, "direction_deg")["direction_deg"]) == {0.0, 90.0}
    assert points(df)["n"].tolist() == [0, 0]  # no region searched: nothing judged


# -- the scheduler, with instant fake tasks finishing in random order ---------------------------
def _fake_prelude(cfg_dict: dict[str, Any], delays: list[float], *_: Any) -> dict[str, Any]:
    left, right = _sole((0.03, 0.11)), _sole((0.03, -0.11))
    decs = [
        {
            "delay_s": d,
            "t_s": 0.3 + d,
            "com": [0.03, 0.0, 1.1],
            "com_vel": [0.5, 0.0, 0.0],
            "height": 1.15,
            "omega": 2.92,
            "icp": [0.2, 0.0],
            "touching": [True, True],
            "corners": [left.tolist(), right.tolist()],
            "reach": 0.9,
            "swing_law": {"nominal": 0.35, "min_ratio": 0.7, "max_step": 0.6},
            "points": {"icp": {"x": 0.2, "y": 0.0, "valid": True, "step": True}},
            "footholds": {
                "left": Foothold("left", right, left, 0.9).to_dict(),
                "right": Foothold("right", left, right, 0.9).to_dict(),
            },
            "seeds": {"left": [[0.5, 0.1], [0.03, 0.11]], "right": [[0.5, -0.1], [0.03, -0.11]]},
        }
        for d in delays
    ]
    return {
        "nostep_status": "fell",
        "step_needed": True,
        "settle_time_s": 0.5,
        "calls": {"icp": 0.0},
        "noisy_calls": {},
        "decisions": decs,
        "wall_time_s": 0.0,
    }


def _fake_rollout(job: dict[str, Any]) -> dict[str, Any]:
    c = job["controller"]
    x, y = c["forced_x"], c["forced_y"]
    ok = math.hypot(x - 0.5, y) < 0.25
    return {
        "status": "recovered" if ok else "fell",
        "recovered": ok,
        "n_steps": 1,
        "landed_x": x,
        "landed_y": y,
        "settle_time_s": 0.5,
        "wall_time_s": 0.0,
        "message": "",
    }


class _Shuffled(truth_run._Executor):
    """Runs tasks in this process, finishing 1-3 of the pending ones at random each time."""

    def __init__(self, seed: int) -> None:
        self.q: dict[int, Any] = {}
        self.n = 0
        self.rng = np.random.default_rng(seed)

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        self.n += 1
        self.q[self.n] = (fn, args)
        return self.n

    def ready(self) -> list[tuple[int, Any]]:
        keys = list(self.q)
        pick = self.rng.choice(
            keys, size=min(len(keys), int(self.rng.integers(1, 4))), replace=False
        )
        out = []
        for k in sorted(int(v) for v in pick):
            fn, args = self.q.pop(k)
            out.append((k, fn(*args)))
        return out


def test_the_scheduler_finishes_every_state_whatever_the_completion_order(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(truth_run, "_prelude_task", _fake_prelude)
    monkeypatch.setattr(truth_run, "rollout", _fake_rollout)
    cfg = TruthConfig(delays=(0.02, 0.1))
    got = []
    for seed in range(2):
        todo: deque[Any] = deque()
        for i in range(4):
            tc = TrialConfig(model="atlas", push=PushConfig(kind="velocity", magnitude=0.3 + i))
            todo.append(truth_run._new_state({"trial_id": tc.trial_id, "index": i}, tc, cfg))
        rows: list[dict[str, Any]] = []
        truth_run._schedule(_Shuffled(seed), 2, todo, cfg, rows.append)
        assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
        key = sorted(
            (r["index"], r["decision_delay_s"], r["area_m2"], r["samples_json"]) for r in rows
        )
        got.append(key)
    assert got[0] == got[1]  # the rows do not depend on the order


# -- physics -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def execute() -> Iterator[Callable[[list[dict[str, Any]]], list[dict[str, Any]]]]:
    with make_pool(2) as ex:
        yield lambda jobs: list(ex.map(rollout, jobs))


def _state(stance: str, direction: float, magnitude: float) -> tuple[dict[str, Any], TrialConfig]:
    cfg = TrialConfig(
        model="atlas",
        stance=stance,
        push=PushConfig(kind="velocity", direction=direction, magnitude=magnitude, start=0.3),
    )
    return {"trial_id": cfg.trial_id, "index": 0, "status": "", "stepped": None}, cfg


@pytest.fixture(scope="module")
def small(execute: Any) -> dict[str, Any]:
    """A small sideways push recovered in place; the left foot's region (14 rollouts)."""
    row, cfg = _state("double", 90.0, 0.15)
    truth = TruthConfig(
        search=SearchConfig(
            budget=14, rays=4, depth=2, checks=0, seeds=2, feet=("left",), adapt=False
        )
    )
    (out,) = run_state(row, cfg, truth, execute)
    return out


@pytest.fixture(scope="module")
def planar(execute: Any) -> dict[str, Any]:
    """A forward push on one foot that needs a step: the swing foot's region (22 rollouts)."""
    row, cfg = _state("left", 0.0, 0.7)
    truth = TruthConfig(
        search=SearchConfig(budget=24, rays=8, depth=2, checks=4, seeds=2, adapt=False)
    )
    (out,) = run_state(row, cfg, truth, execute)
    return out | {"_cfg": cfg}


def test_small_push_needs_no_step_and_its_region_holds_the_capture_point(
    small: dict[str, Any],
) -> None:
    assert small["status"] == "ok" and small["nostep_status"] == "recovered"
    assert small["step_needed"] is False
    icp = (small["xi_x"], small["xi_y"])
    assert regions_of(small)["union"].contains(icp)
    assert small["icp_inside"] is True and small["icp_sdist_m"] > 0.0


def test_push_beyond_the_two_step_bound_has_an_empty_region(execute: Any) -> None:
    row, cfg = _state("double", 0.0, 1.8)
    truth = TruthConfig(search=SearchConfig(budget=12, seeds=2, scan=4))
    (out,) = run_state(row, cfg, truth, execute)
    assert out["status"] == "ok" and out["step_needed"] is True
    # the LIPM two-step bound as bench limits states it: the controller's reach and nominal
    # swing, the decision delay as the trigger delay (about 1.5 m/s with the 0.25 s swing)
    h = 9.81 / out["omega"] ** 2
    law = SwingLaw.of(cfg, h, 9.81)
    left = _sole((out["left_x"], out["left_y"]))
    right = _sole((out["right_x"], out["right_y"]))
    b = lipm_bounds(
        h,
        ConvexPolygon.from_points(np.vstack([left, right])),
        ConvexPolygon.from_points(right),
        reach=law.max_step,
        swing_time=law.nominal,
        trigger_delay=out["decision_delay_s"],
        direction_deg=0.0,
    )
    assert cfg.push.magnitude > b.two_step
    assert out["empty"] is True and out["area_m2"] == 0.0
    assert out["left_rollouts"] + out["right_rollouts"] == out["n_rollouts"] <= 12
    assert all(out[f"{e}_inside"] is False for e in ("icp", "sfpe"))


def test_targets_inside_replay_recovered_and_outside_not(planar: dict[str, Any]) -> None:
    cfg = planar["_cfg"]
    reg = regions_of(planar)["feet"]["right"]
    inside = (planar["right_deepest_x"], planar["right_deepest_y"])
    assert reg["region"].signed_distance(inside) > 0.05
    # outside: beyond a ray's failing sample, half way to the end of the ray (not a sample)
    comp = reg["search"].components[0]
    ray = max((r for r in comp.rays if r.hi_tested), key=lambda r: (1 - r.hi) * r.length)
    outside = comp.seed + ray.u * ray.length * 0.5 * (ray.hi + 1.0)
    assert reg["region"].signed_distance(outside) < -0.05
    lift = planar["settle_time_s"] + planar["decision_time_s"]
    got = [
        run_trial(forced_trial(cfg, "right", x, y, lift)).row["status"]
        for x, y in (inside, outside)
    ]
    assert got[0] == "recovered" and got[1] in ("fell", "unsettled")


def test_a_branched_rollout_gives_the_whole_trials_row(planar: dict[str, Any]) -> None:
    # the rollouts continue a cached prelude in a forked child; the rows must be those of the
    # whole trial, column for column (wall time apart), for a recovering and a falling target
    from bench import trial as trial_mod

    cfg = planar["_cfg"]
    lift = planar["settle_time_s"] + planar["decision_time_s"]
    targets = [(planar["right_deepest_x"], planar["right_deepest_y"]),
               (planar["right_deepest_x"] + 0.5, planar["right_deepest_y"] - 0.3)]  # fmt: skip
    trial_mod._BRANCHES.clear()
    for x, y in targets:
        fc = forced_trial(cfg, "right", x, y, lift)
        whole = run_trial(fc).row
        branched = trial_mod.run_forced_trial(fc).row
        assert trial_mod._prelude_key(fc) in trial_mod._BRANCHES  # it did branch
        for k, v in whole.items():
            if k == "wall_time_s":
                continue
            w = branched[k]
            same = v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w))
            assert same, (k, v, w)
    assert len(trial_mod._BRANCHES) == 1  # one prelude for both targets


def test_planar_push_shortest_step_agrees_with_the_icp_within_the_derived_tolerance(
    planar: dict[str, Any],
) -> None:
    r"""The region's shortest step against the LIPM's, from the ICP at the decision time.

    LIPM: with the COP held at the stance sole's edge toward the ICP, the ICP at touchdown is
    :math:`p + (\xi - p) e^{\omega T}`; the step captures when that lies in the new support
    (``lipm_shortest_m``: the shortest such step, with the planner's swing-time law). The
    tolerance is the sum of what separates the two, each bounded from this state:

    - the search's resolution: half the largest ray bracket, (hi - lo) L / 2;
    - the touchdown time: contact ends the swing about +-0.03 s from the planned T, in which the
      ICP moves :math:`\omega |\xi_{td} - p| \delta t`;
    - the COP: the controller uses at most ``cop_margin`` = 0.9 of the distance to the edge, the
      LIPM all of it: 0.1 r, grown by :math:`e^{\omega T}` over the swing;
    - the raster: one cell (0.01 m).
    """
    assert planar["step_needed"] is True and planar["status"] == "ok"
    assert not planar["empty"]
    reg = regions_of(planar)["feet"]["right"]
    comp = reg["search"].components[0]
    res = max((r.hi - r.lo) * r.length / 2 for r in comp.rays)
    w = planar["omega"]
    law = SwingLaw.of(planar["_cfg"], 9.81 / w**2, 9.81)
    t = float(law(planar["right_lipm_shortest_m"]))
    r_toe = 0.13
    xi_rel = math.hypot(planar["xi_x"] - planar["left_x"], planar["xi_y"] - planar["left_y"])
    xi_td = r_toe + (xi_rel - r_toe) * math.exp(w * t)
    tol = res + w * (xi_td - r_toe) * 0.03 + 0.1 * r_toe * math.exp(w * t) + 0.01
    diff = planar["right_shortest_m"] - planar["right_lipm_shortest_m"]
    print(
        f"shortest {planar['right_shortest_m']:.3f} m, LIPM {planar['right_lipm_shortest_m']:.3f}"
        f" m, diff {diff:+.3f} m, tolerance {tol:.3f} m"
    )
    assert abs(diff) <= tol


def test_noise_is_seeded_and_zero_noise_replays_the_recorded_points() -> None:
    _, cfg = _state("double", 90.0, 0.15)
    cf = dataclasses.replace(cfg, stepping=False, duration=0.6)
    res = run_trial(cf, record=True)
    s = res.series
    assert s is not None
    ticks = [0, 300, 320, len(s.t) - 1]
    est = {n: get(n) for n in s.points}
    for i, st in zip(ticks, replay(cf, s, ticks), strict=True):
        for n, bp in evaluate(est, st).items():
            assert np.allclose(bp.point[:2], s.points[n][i, :2], atol=1e-9), n
    noise = NoiseConfig(com=0.005, com_vel=0.05, angular_momentum=1.0, cop=0.005, seed=3)
    args = ([0.02], 0.1, noise.to_dict(), None, 0.8, 0.01)
    a, b = prelude(cf.to_dict(), *args), prelude(cf.to_dict(), *args)
    assert a["noisy_calls"] == b["noisy_calls"]
    assert a["decisions"][0]["noisy_points"] == b["decisions"][0]["noisy_points"]
    clean = a["decisions"][0]["points"]["icp"]
    noisy = a["decisions"][0]["noisy_points"]["icp"]
    assert 1e-4 < math.hypot(noisy["x"] - clean["x"], noisy["y"] - clean["y"]) < 0.2


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-trial sweep (a push that falls at once) and its truth with a tiny budget."""
    out = tmp_path_factory.mktemp("truth")
    sweep = SweepConfig(models=("atlas",), push="velocity", directions=(0.0,), magnitudes=(1.6,))
    run_sweep(sweep, out, workers=1, progress=False)
    return out


def test_run_truth_resumes_and_gives_the_same_rows_twice(folder: Path, tmp_path: Path) -> None:
    cfg = TruthConfig(search=SearchConfig(budget=4, scan=0))
    other = tmp_path / "again"
    shutil.copytree(folder, other)
    first = run_truth(folder, cfg, workers=2, progress=False)  # the local pool
    again = run_truth(other, cfg, workers=1, progress=False)  # this process
    assert first.n_run == again.n_run == 1 and first.n_rollouts == 4
    drop = ["truth_wall_s"]
    pd.testing.assert_frame_equal(first.df.drop(columns=drop), again.df.drop(columns=drop))
    resumed = run_truth(folder, cfg, workers=1, progress=False)
    assert resumed.n_run == 0 and resumed.n_skipped == 1
    with pytest.raises(
        ConfigError,
        match=r"holds truth rows of other options \(search.budget: "
        r"4 there, 5 now\)",
    ):
        run_truth(folder, TruthConfig(search=SearchConfig(budget=5, scan=0)), progress=False)
    rep = make_report(folder, series=False)
    text = rep.markdown.read_text()
    assert "## Ground truth" in text and "of this controller" in text


def test_region_figure_shows_region_soles_points_and_says_whose(
    planar: dict[str, Any], tmp_path: Path
) -> None:
    fig = region_figure(planar)
    ax = fig.axes[0]
    assert "capture region of this controller" in ax.get_title()
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "right foot's region" in texts and "SFPE" in texts and "shortest step" in texts
    assert len(ax.patches) >= 2  # the region and the stance sole


@pytest.mark.slow
def test_refining_the_search_changes_the_area_by_less_than_the_stated_tolerance(
    planar: dict[str, Any], execute: Any
) -> None:
    r"""Halving the angular and the radial spacing (16 rays, depth 3 against 8, 2).

    Tolerance: the coarse search's own area bracket (the star polygons through the rays'
    recovering and failing samples: under the star assumption the region lies between them)
    widened by the angular interpolation between rays, :math:`2 (1 - \cos(\Delta\phi / 2))`
    of the area (15 % at 45 deg: the chord's sag on a boundary round about the seed, over both
    sides of each wedge).
    """
    _, cfg = _state("left", 0.0, 0.7)
    fine_cfg = TruthConfig(
        search=SearchConfig(budget=60, rays=16, depth=3, checks=4, seeds=2, adapt=False)
    )
    (fine,) = run_state(
        {"trial_id": cfg.trial_id, "index": 0, "status": ""}, cfg, fine_cfg, execute
    )
    a, lo, hi = planar["right_area_m2"], planar["right_area_lo_m2"], planar["right_area_hi_m2"]
    sag = 2 * (1 - math.cos(math.pi / 8)) * a
    print(
        f"area coarse {a:.4f} [{lo:.4f}, {hi:.4f}] m^2, fine {fine['right_area_m2']:.4f} "
        f"[{fine['right_area_lo_m2']:.4f}, {fine['right_area_hi_m2']:.4f}], sag {sag:.4f}"
    )
    assert lo - sag <= fine["right_area_m2"] <= hi + sag
    assert fine["right_area_hi_m2"] - fine["right_area_lo_m2"] < hi - lo


def test_the_command_line_runs_and_says_what_is_wrong_in_one_line(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bench.cli import main

    def truth(argv: list[str]) -> int:
        return main(["truth", *argv])

    assert truth([str(folder), "--budget", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "bench truth: error: budget: expected an integer >= 1, got 0"
    assert truth([str(tmp_path / "nowhere")]) == 2
    assert "no such results folder" in capsys.readouterr().err
    out = tmp_path / "copy"
    shutil.copytree(folder, out, ignore=shutil.ignore_patterns("truth*", "report"))
    argv = [str(out), "--budget", "2", "--workers", "1", "--no-progress", "--noise-com", "0.01"]
    assert truth(argv) == 0
    text = capsys.readouterr().out
    assert "truth:" in text and "1 rows: ok 1" in text and "report:" in text
    df = read_truth(out)
    assert df["noise_com_m"].tolist() == [0.01] and df["n_rollouts"].tolist() == [2]


@pytest.mark.slow
def test_ray_gives_the_rows_of_the_local_pool(folder: Path, tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    cfg = TruthConfig(search=SearchConfig(budget=4, scan=0))
    skip = shutil.ignore_patterns("truth*", "report")
    shutil.copytree(folder, tmp_path / "local", ignore=skip)
    shutil.copytree(folder, tmp_path / "ray", ignore=skip)
    local = run_truth(tmp_path / "local", cfg, workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        viaray = run_truth(tmp_path / "ray", cfg, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert viaray.n_run == 1 and viaray.n_rollouts == 4
    drop = ["truth_wall_s"]
    pd.testing.assert_frame_equal(viaray.df.drop(columns=drop), local.df.drop(columns=drop))


def test_perf_room_counts_grow_with_the_resolution(planar: dict[str, Any]) -> None:
    from bench.perf import truth as truth_room

    counts = [truth_room._count(planar, n, d) for n, d in truth_room.LEVELS]
    assert counts == sorted(counts) and counts[0] < counts[-1]
    assert counts[0] >= 4 * 1  # at least one level of 4 rays


@pytest.mark.slow
def test_perf_room_measures_a_state_at_the_default_budget() -> None:
    from bench.perf import ROOMS
    from bench.perf import truth as truth_room

    assert "truth" in ROOMS
    room = truth_room.run("atlas")
    assert 0 < room.figure("rollouts_per_state").value <= 60
    assert room.figure("state_wall").value > 0
    assert any("target: state wall <= 60 s" in n for n in room.notes)
