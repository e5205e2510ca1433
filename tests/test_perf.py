"""``bench perf``: every room runs on the harness's path and reports paired ratios (smoke only).

Timing targets are checked by running the benchmark, not here: these tests check that each
room measures what it says, that the figures are positive ratios to a raw ``mj_step``, and that
the JSON copy holds them with the machine's load.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import controllers
import estimators
from bench import perf
from bench.perf import controller, harness
from bench.perf import estimators as perf_estimators
from bench.perf.common import format_room
from estimators.errors import ConfigError


def test_estimators_room_reports_every_registered_estimator() -> None:
    room = perf_estimators.run("atlas", calls=3, repeats=2)
    keys = [f.key for f in room.figures]
    assert keys == [*estimators.available(), "sum_isolated", "all_warm", "all_fresh"]
    assert room.mj_step_us > 0 and all(f.value > 0 and f.ratio > 0 for f in room.figures)
    assert room.figure("all_fresh").target == perf_estimators.TARGET_ALL
    assert "all, new state per tick" in format_room(room)


def test_controller_room_times_the_tick_as_the_harness_pays_it() -> None:
    room = controller.run("atlas", duration=0.6, replay=3)
    f = {x.key: x for x in room.figures}
    for key in ("tick", "extraction", "estimators", "controller", "build", "solve", "sim"):
        assert f[key].value > 0 and f[key].ratio > 0, key
    assert f["tick"].value > f["controller"].value > f["solve"].value
    assert f["tick"].target == controller.TARGET
    assert {f"solve_{n}" for n in controllers.SOLVERS} <= set(f)
    assert set(room.info["solvers"]) == set(controllers.SOLVERS)
    assert room.info["n_ticks"] > 500 and not room.info["fell"]


def test_run_prints_the_load_and_writes_every_figure_to_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "perf.json"
    rooms = perf.run("state", json_path=path)
    out = capsys.readouterr().out
    assert "machine load" in out and "x mj_step" in out and f"figures written to {path}" in out
    doc = json.loads(path.read_text())
    assert doc["what"] == "state" and set(doc["rooms"]) == {"state"}
    assert doc["environment"]["git_commit"] and len(doc["load_average_start"]) == 3
    room = doc["rooms"]["state"]
    assert len(room["load"]) == 2 and room["mj_step_us"] > 0
    assert set(room["figures"]) == {f.key for f in rooms["state"].figures}
    update = room["figures"]["update_after_step"]
    assert update["unit"] == "us" and update["ratio"] > 0 and update["target"] == 0.5
    assert isinstance(update["met"], bool)


def test_harness_room_measures_serial_and_pool() -> None:
    room = harness.run(trials=1)
    f = {x.key: x for x in room.figures}
    assert f["trial_wall"].value > 0 and f["trial_wall"].ratio > 1
    assert f["trials_per_min_serial"].value > 0 and f["trials_per_min_pool"].value > 0
    assert math.isfinite(f["speedup"].value) and f["speedup"].target == harness.TARGET_SPEEDUP
    assert room.info["statuses"] and room.info["statuses"][0] in ("recovered", "unsettled", "fell")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"what": "everything"},  # the rooms as registered (another room may join the list)
         f"perf: unknown target 'everything'; valid options: {', '.join(perf.WHAT)}"),
        ({"what": "harness", "trials": 0}, "--trials: must be an integer >= 1, got 0"),
        ({"what": "state", "json_path": "missing-dir/perf.json"},
         "--json: cannot write to 'missing-dir/perf.json' (no writable folder 'missing-dir'); "
         "give a writable file path"),
    ],
)  # fmt: skip
def test_bad_input_names_the_option_and_the_valid_values(
    kwargs: dict[str, object], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:
        perf.run(**kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message


def test_preconditioned_solvers_answer_the_recorded_stepping_qps_as_daqp() -> None:
    """Issue 13 item 5 on the controller room's own sample: the QPs of a swing, replayed.

    OSQP and ProxQP on the whitened QP (``controllers.qp``): no failure and the torques within
    1e-3 of the peak torque of DAQP's; the unpreconditioned backends are kept as a reference.
    """
    from bench.config import PushConfig, TrialConfig
    from bench.perf import qp as perf_qp

    cfg = TrialConfig(model="atlas", duration=0.8,
                      push=PushConfig(kind="velocity", magnitude=0.6, start=0.5))  # fmt: skip
    loop = controller._closed_loop(cfg, 80)
    assert len(loop.snaps) == 80 and loop.ctrl.steps  # a step is in flight: a swing's QPs
    _, table = perf_qp.compare(loop.snaps, 25e-6, "daqp", ["daqp", "osqp", "proxqp", "daqp-ldp"])
    for name, row in table.items():
        assert row["failures"] == 0, name
        assert row["max_tau_dev_rel"] < 1e-3, (name, row["max_tau_dev_rel"])


def _doc(tick_ratio: float) -> dict[str, object]:
    fig = {"key": "tick", "label": "tick", "value": 400.0, "unit": "us", "ratio": tick_ratio,
           "target": 8.0, "met": tick_ratio <= 8.0}  # fmt: skip
    rooms = {name: {"figures": {"tick": fig}} for name in ("controller", "controller@compact")}
    return {"date": "2026-12-15", "environment": {"git_commit": "abc"},
            "load_average_start": [1.0, 1.0, 1.0], "rooms": rooms}  # fmt: skip


def test_table_option_prints_the_readme_table_of_json_copies(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bench import cli

    after, before = tmp_path / "after.json", tmp_path / "before.json"
    after.write_text(json.dumps(_doc(7.5)))
    before.write_text(json.dumps(_doc(17.5)))
    assert cli.main(["perf", "--table", str(after), "--before", str(before)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| what | before | measured | target |")
    assert "| control tick as the harness pays it (atlas, 1 kHz) | 400 us = 17.50x | " \
           "400 us = 7.50x | <= 8x: met |" in out
    assert "control tick as the harness pays it (compact)" in out and "git abc" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["perf", "--before", "b.json"], "--before: only valid with --table"),
        (["perf", "--table", "missing.json"],
         "--table: cannot read 'missing.json' (No such file or directory)"),
    ],
)  # fmt: skip
def test_table_option_errors_are_one_line(
    args: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    from bench import cli

    monkeypatch.chdir(tmp_path)
    assert cli.main(args) == 2
    assert capsys.readouterr().err.strip() == f"bench perf: error: {message}"


def test_further_models_are_labelled_by_name_or_file() -> None:
    assert perf.label("compact") == "compact"
    assert perf.label("/x/booster_t1/scene.xml") == "booster_t1"
    assert perf.label("/x/robots/g1.xml") == "g1"


def test_torque_check_passes_on_the_same_code_and_catches_a_change(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import numpy as np

    from bench.config import PushConfig, TrialConfig
    from bench.perf import check

    trial = TrialConfig(model="atlas", duration=0.05, settle_max=0.0,
                        push=PushConfig(kind="velocity", magnitude=0.3, start=0.01))  # fmt: skip
    monkeypatch.setattr(check, "TRIALS", {"short": trial})
    path = tmp_path / "torques.npz"
    assert check.record(path)[0].startswith("short: ")
    ok, lines = check.compare(path)
    assert ok and lines[0].startswith("short: max |dtau|/peak 0.000e+00")
    assert lines[0].endswith("ok")
    arrays = dict(np.load(path))
    arrays["short/tau"] = arrays["short/tau"] * (1.0 + 1e-6)  # a change far above 1e-9 of peak
    np.savez(path, **arrays)
    ok, lines = check.compare(path)
    assert not ok and lines[0].endswith("DIFFERENT")


def test_ray_room_without_ray_is_a_note(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from bench.perf import ray as ray_room

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray: ImportError
    room = ray_room.run(trials=1)
    assert room.figures == [] and room.notes[0].startswith("skipped: Ray is not installed")
    assert format_room(room).splitlines()[1] == f"   {room.notes[0]}"
    assert json.dumps(perf._plain(room.to_dict()), allow_nan=False)
