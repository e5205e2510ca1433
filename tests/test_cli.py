"""CLI: bad input gives one line naming the field and the options, exit status 2; defaults."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.cli import build_parser, sweep_from_args, trial_from_args
from bench.config import SweepConfig, TrialConfig
from bench.perf import WHAT as PERF_WHAT


def _bench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args],
        cwd=cwd,
        text=True,
        capture_output=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parent)},
    )


def broken(robot: Any, cfg: Any) -> Any:
    """A controller factory that cannot drive any model (``--controller test_cli:broken``)."""
    raise RuntimeError("no joints\nI can use")


class _NaN:
    def __init__(self, nu: int) -> None:
        self.nu = nu
        self.steps: list[Any] = []
        self.fallbacks: dict[str, int] = {}
        self.diverged = False

    def reset(self, data: Any, stance: str) -> None:
        pass

    def tick(self, data: Any, state: Any, points: Any) -> Any:
        from controllers import Command

        return Command(ctrl=np.full(self.nu, np.nan))


def nan_controller(robot: Any, cfg: Any) -> _NaN:
    """A controller that builds but commands NaN (``--controller test_cli:nan_controller``)."""
    return _NaN(robot.model.nu)


BAD = [
    (
        ["run", "--estimator", "foo"],
        "--estimator: unknown value 'foo'; valid options: icp, dcm, fpe3d, gfpe, sfpe, all",
    ),
    (
        ["run", "--model", "nosuch"],
        "model: unknown model 'nosuch'; valid options: atlas, compact, or the path of an existing "
        "MJCF file (*.xml)",
    ),
    (
        ["run", "--policy", "lean"],
        "--policy: unknown value 'lean'; valid options: com, estimator, all",
    ),
    (
        ["trial", "--stance", "sideways"],
        "--stance: unknown value 'sideways'; valid options: double, left",
    ),
    (["run", "--push", "kick"], "--push: unknown value 'kick'; valid options: force, velocity"),
    (
        ["run", "--magnitudes", "50:500"],
        "--magnitudes: malformed grid '50:500'; expected "
        "start:stop:step (stop inclusive) or a comma list of positive numbers",
    ),
    (["run", "--magnitudes", "0:1:0.1"], "--magnitudes: values must be > 0 [m/s], got start 0"),
    (["run", "--magnitudes", "1,-5"], "--magnitudes: must be a finite number > 0 [m/s], got -5.0"),
    (
        ["run", "--magnitude-unit", "N", "--magnitudes", "0:100:10"],
        "--magnitudes: values must be > 0 [N], got start 0",
    ),
    (
        ["run", "--magnitudes", "400:2400:400"],
        "magnitude: 400 m/s is not a plausible COM velocity change (at most 10 m/s) (a force in "
        "N needs magnitude_unit N)",
    ),
    (
        ["run", "--push", "velocity", "--magnitude-unit", "N"],
        "--magnitude-unit: a velocity push is given in m/s; valid options with --push velocity: "
        "mps",
    ),
    (
        ["run", "--magnitude-unit", "kg"],
        "--magnitude-unit: unknown value 'kg'; valid options: mps, N",
    ),
    (
        ["run", "--model", "compact", "--controller", "test_cli:broken"],
        "model 'compact' (stance double, controller test_cli:broken): cannot be driven: "
        "RuntimeError: no joints I can use",
    ),
    (
        ["trial", "--model", "compact", "--controller", "test_cli:broken"],
        "model 'compact' (stance double, controller test_cli:broken): cannot be driven: "
        "RuntimeError: no joints I can use",
    ),
    (
        ["run", "--model", "compact", "--controller", "test_cli:nan_controller"],
        "model 'compact' (stance double, controller test_cli:nan_controller): the first command "
        "is not 30 finite controls",
    ),
    (
        ["run", "--push", "velocity", "--magnitudes", "0"],
        "--magnitudes: must be a finite number > 0 [m/s], got 0.0",
    ),
    (["run", "--directions", "0"], "--directions: count must be 1..3600, got 0"),
    (["run", "--directions", "north"], "--directions: malformed angle 'north'"),
    (["run", "--seeds", "x"], "--seeds: malformed value 'x'"),
    (["run", "--duration", "0"], "duration: must be a finite number > 0 [s], got 0.0"),
    (["run", "--duration", "-2"], "duration: must be a finite number > 0 [s], got -2.0"),
    (["run", "--push-duration", "0"], "push_duration: must be a finite number > 0 [s], got 0.0"),
    (["run", "--duration", "abc"], "--duration: invalid float value: 'abc'"),
    (["run", "--workers", "0"], "--workers: must be an integer >= 1, got 0"),
    (["run", "--format", "xlsx"], "--format: unknown value 'xlsx'; valid options: parquet, csv"),
    (
        ["run", "--control-rate", "5000"],
        "control_rate: 5000 Hz is faster than the physics rate "
        "1000 Hz (timestep 0.001 s); valid: <= physics rate",
    ),
    (
        ["run", "--push-body", "nose"],
        "--push-body: unknown body 'nose' in model 'atlas'; valid "
        "options: pelvis, ltorso, mtorso, utorso",
    ),
    (
        ["run", "--backend", "ray", "--address", "127.0.0.1:1"],
        "--address: cannot reach the Ray cluster at '127.0.0.1:1' (Connection refused)",
    ),
    (["run", "--address", "127.0.0.1:1"], "--address: only valid with --backend ray"),
    (["report", "missing-dir"], "no such results folder 'missing-dir'"),
    (
        ["perf", "everything"],
        f"what: unknown value 'everything'; valid options: {', '.join(PERF_WHAT)}",
    ),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a[:3]) for a, _ in BAD])
def test_bad_input_is_one_line_and_status_2(tmp_path: Path, args: list[str], message: str) -> None:
    res = _bench(*args, cwd=tmp_path)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"bench {args[0]}: error: ")
    assert message in lines[0]


def test_unwritable_output_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    res = _bench("run", "--out", str(blocker / "sub"), cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip() == (
        f"bench run: error: --out: cannot write to '{blocker / 'sub'}' (Not a directory); give "
        "a writable folder"
    )


def test_list_and_schema(tmp_path: Path) -> None:
    res = _bench("list", cwd=tmp_path)
    assert res.returncode == 0
    assert "estimators: icp, dcm, fpe3d, gfpe, sfpe" in res.stdout
    assert "models:     atlas, compact" in res.stdout
    assert "policies:   com, estimator" in res.stdout
    res = _bench("schema", cwd=tmp_path)
    assert res.returncode == 0 and "| `fell` | boolean | - |" in res.stdout


def test_defaults_are_the_embedded_sweep() -> None:
    parser = build_parser()
    sweep = sweep_from_args(parser.parse_args(["run", "--estimator", "sfpe"]))
    assert sweep == SweepConfig()
    assert len(sweep) == 56 and sweep.models == ("atlas",)
    # force pushes stated as the COM velocity change they imply: one grid for any mass
    assert (sweep.push, sweep.magnitude_unit) == ("force", "m/s")
    assert sweep.magnitudes == (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)
    assert sweep.timestep is None and sweep.control_rate is None  # the model's own timestep
    t0 = sweep.trials()[0]
    assert t0.duration == pytest.approx(t0.push.start + 4.0)  # the maximum time
    a = parser.parse_args(
        [
            "run",
            "--estimator",
            "all",
            "--model",
            "atlas",
            "--model",
            "compact",
            "--directions",
            "16",
            "--magnitude-unit",
            "N",
            "--magnitudes",
            "50:500:50",
            "--seeds",
            "2",
        ]
    )
    sweep = sweep_from_args(a)
    assert len(sweep) == 5 * 2 * 16 * 10 * 2 and sweep.magnitude_unit == "N"
    t = trial_from_args(parser.parse_args(["trial", "--push", "velocity", "--direction", "90"]))
    assert t == TrialConfig(push=t.push) and t.push.magnitude == 0.4 and t.push.duration == 0.0
    t = trial_from_args(parser.parse_args(["trial", "--magnitude", "0"]))  # a quiet stance
    assert (t.push.kind, t.push.magnitude, t.push.unit) == ("force", 0.0, "m/s")


def test_trial_writes_its_series(tmp_path: Path) -> None:
    res = _bench(
        "trial",
        "--model",
        "compact",
        "--magnitude",
        "0.2",
        "--push-start",
        "0.1",
        "--duration",
        "0.3",
        "--series",
        "s.parquet",
        "--plot",
        "s.png",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    import pandas as pd

    df = pd.read_parquet(tmp_path / "s.parquet")
    assert len(df) == 300  # 0.3 s at 1 kHz
    for col in (
        "t_s",
        "com_x",
        "com_vel_y",
        "dcm_x",
        "icp_x",
        "fpe3d_x",
        "gfpe_x",
        "sfpe_x",
        "cop_x",
        "support_polygon",
        "lin_mom_x",
        "ang_mom_z",
        "left_foot_x",
        "right_foot_y",
        "left_toe_x",
        "left_heel_x",
    ):
        assert col in df.columns
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
