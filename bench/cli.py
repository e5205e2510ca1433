"""Command-line interface: ``bench run|trial|limits|list|report|replay|perf|paper|schema``.

Choices come from the registries (``estimators.available()``, ``models.available()``, the
controller's policies). Bad input prints one line naming the field and the valid options and
exits with status 2, never a traceback; ``bench run --estimator sfpe`` works with nothing else.
Before a sweep (and a single trial) the robot and its controller are built once per model and
stance (:func:`bench.trial.check_controller`): a model the controller cannot drive is one line
and status 2, not a table of error rows.
"""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per process, set before numpy loads here and inherited by every worker
# (local pool, Ray): a sweep parallelises across trials, and oversubscribed spinning BLAS threads
# on a 2-core machine cost far more than they give on matrices of this size.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import tomllib  # noqa: E402
import typing  # noqa: E402
from importlib import metadata  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, NoReturn  # noqa: E402

import mujoco  # noqa: E402

import models  # noqa: E402
from controllers import SOLVERS, ControllerConfig  # noqa: E402
from estimators.errors import ConfigError, PushbenchError  # noqa: E402

from . import paper, perf, plugins, schema  # noqa: E402
from .backends import check_backend  # noqa: E402
from .compare import compare  # noqa: E402
from .config import (  # noqa: E402
    Push2Config,
    SensingConfig,
    SweepConfig,
    TrialConfig,
    available_controllers,
    available_estimators,
    available_models,
    available_policies,
    available_stances,
    controller_config_from_dict,
    make_trial,
    parse_directions,
    parse_grid,
    parse_push2,
    parse_seeds,
)
from .limits import run_limits  # noqa: E402
from .perf import check as perf_check  # noqa: E402
from .perf import table as perf_table  # noqa: E402
from .report import make_report, plot_series  # noqa: E402
from .sweep import check_writable, run_sweep, timestamp_dir  # noqa: E402
from .trial import check_controller, run_trial  # noqa: E402
from .truth import cli as truth_cli  # noqa: E402
from .video import check_output, render_trial, render_videos, replay, title_of  # noqa: E402

__all__ = ["DEFAULT_MAGNITUDES", "build_parser", "main"]

#: The embedded default sweep of ``bench run`` (see README: chosen from the measured trial cost),
#: by (push kind, magnitude unit): force pushes are stated as the COM velocity change they imply,
#: 0.2-1.4 m/s over 0.1 s (190-1340 N on atlas, the range 400:2400:400 N covered there), so the
#: one grid serves a robot of any mass.
DEFAULT_MAGNITUDES = {
    ("force", "m/s"): "0.2:1.4:0.2",
    ("force", "N"): "400:2400:400",
    ("velocity", "m/s"): "0.2:1.2:0.2",
}
#: ``bench trial``'s default magnitude by (push kind, unit).
DEFAULT_MAGNITUDE = {("force", "m/s"): 0.3, ("force", "N"): 500.0, ("velocity", "m/s"): 0.4}
DEFAULT_DIRECTIONS = "8"
_UNITS = {"N": "N", "mps": "m/s", "m/s": "m/s"}


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (field and valid options), exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``bench <cmd>: error: <message>`` on one line and exit with status 2."""
        line = " ".join(message.split())
        m = re.match(r"argument (\S+): invalid choice: (.*) \(choose from (.*)\)$", line)
        if m:  # same form as every other message: field, value, valid options
            options = m.group(3).replace("'", "")
            line = (
                f"{m.group(1).split('/')[-1]}: unknown value {m.group(2)}; valid options: {options}"
            )
        else:
            line = line.replace("argument ", "", 1) if line.startswith("argument ") else line
        self.exit(2, f"{self.prog}: error: {line} (see {self.prog} --help)\n")


def _add_trial_options(p: argparse.ArgumentParser, sweep: bool) -> None:
    est = available_estimators()
    g = p.add_argument_group("robot and controller")
    if sweep:
        g.add_argument(
            "--model",
            action="append",
            metavar="NAME|PATH",
            help=f"robot model, repeatable: {', '.join(available_models()) or 'none'}"
            " or an MJCF path (default: atlas)",
        )
        g.add_argument(
            "--estimator",
            action="append",
            choices=[*est, "all"],
            metavar="NAME",
            help=f"driving estimator, repeatable, or 'all': {', '.join(est)} (default: sfpe)",
        )
        g.add_argument(
            "--policy",
            action="append",
            choices=[*available_policies(), "all"],
            help="balance policy, repeatable (default: estimator)",
        )
        g.add_argument(
            "--stance",
            action="append",
            choices=[*available_stances(), "all"],
            help="initial stance, repeatable (default: double)",
        )
        g.add_argument(
            "--stepping",
            choices=("on", "off", "both"),
            default="on",
            help="stepping controller (default: on)",
        )
    else:
        g.add_argument(
            "--model",
            default="atlas",
            metavar="NAME|PATH",
            help=f"robot model: {', '.join(available_models()) or 'none'} or an MJCF "
            "path (default: atlas)",
        )
        g.add_argument("--estimator", default="sfpe", choices=est, help="driving estimator")
        g.add_argument(
            "--policy",
            default="estimator",
            choices=available_policies(),
            help="balance policy (default: estimator)",
        )
        g.add_argument(
            "--stance", default="double", choices=available_stances(), help="initial stance"
        )
        g.add_argument("--stepping", choices=("on", "off"), default="on", help="stepping")
    g.add_argument(
        "--feet", metavar="LEFT,RIGHT", default=None,
        help="foot bodies of an MJCF model when they are not found by name (default: found)",
    )  # fmt: skip
    g.add_argument(
        "--base", metavar="BODY", default=None,
        help="floating-base body of an MJCF model when detection fails (default: found)",
    )  # fmt: skip
    g.add_argument(
        "--controller",
        dest="controller_name",
        default="balance",
        metavar="NAME|MODULE:FUNC",
        help=f"controller: a registered one ({', '.join(available_controllers())}) or a "
        "factory f(robot, trial_config) as module:function (default: %(default)s)",
    )
    g.add_argument(
        "--set",
        dest="set",
        action="append",
        default=[],
        metavar="controller.KEY=VALUE",
        help="a controller setting, repeatable, e.g. --set controller.momentum_kp=8 "
        "--set controller.solver=osqp (keys: the fields of controllers.ControllerConfig; "
        "bench list --settings prints them)",
    )
    g.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (it may register estimators or controllers), repeatable; "
        "recorded in the run so workers import it too",
    )
    g.add_argument(
        "--hold-upper-body",
        action="store_true",
        help="hold back, neck and arms at the keyframe (as in the source paper)",
    )

    g = p.add_argument_group("push (direction 0 = +x forward, 90 = +y left)")
    g.add_argument(
        "--push",
        choices=("force", "velocity"),
        default="force",
        help="a force held --push-duration [s] at --push-body's COM, or an "
        "instantaneous pelvis velocity change [m/s] (default: force)",
    )
    g.add_argument(
        "--magnitude-unit",
        choices=("mps", "N"),
        default="mps",
        help="unit of the magnitudes: mps = the COM velocity change [m/s] (a force push then "
        "applies magnitude x mass / push duration, so one grid serves any robot), or N for a "
        "force in newtons (default: mps)",
    )
    if sweep:
        g.add_argument(
            "--directions",
            default=DEFAULT_DIRECTIONS,
            metavar="N|DEG,...",
            help="N evenly spaced directions or a list in [deg] (a single angle: "
            "'90,') (default: 8)",
        )
        g.add_argument(
            "--magnitudes",
            default=None,
            metavar="START:STOP:STEP|LIST",
            help="magnitudes, stop inclusive, in --magnitude-unit (default: force "
            f"{DEFAULT_MAGNITUDES['force', 'm/s']} m/s or {DEFAULT_MAGNITUDES['force', 'N']} N, "
            f"velocity {DEFAULT_MAGNITUDES['velocity', 'm/s']} m/s)",
        )
        g.add_argument(
            "--seeds",
            default="1",
            metavar="N|LIST",
            help="N seeds (0..N-1) or a list (default: 1 -> seed 0)",
        )
    else:
        g.add_argument("--direction", type=float, default=0.0, help="direction [deg]")
        g.add_argument(
            "--magnitude",
            type=float,
            default=None,
            help="in --magnitude-unit, 0 = no push (default: force 0.3 m/s or 500 N, velocity "
            "0.4 m/s)",
        )
        g.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    _add_float_options(
        g,
        ("--push-duration", "force duration [s]"),
        ("--push-start", "push start [s] after settling (the trial clock starts at rest)"),
    )
    g.add_argument(
        "--push-body", default=None, help="body pushed by a force (default: the model's pelvis)"
    )
    g.add_argument(
        "--push2",
        default=None,
        metavar="after=push|liftoff,delay=S,magnitude=M,direction=DEG[,...]",
        help="a second push, DELAY [s] after the first push's end (after=push) or after the "
        "first foot lift-off after the first push's start (after=liftoff, from the contacts; "
        "none: no second push); optional kind=force|velocity, duration=S, body=NAME, "
        "unit=N|mps (default: the first push's kind, unit and duration) (default: none)",
    )

    g = p.add_argument_group("sensing: what the controller and the estimators see")
    g.add_argument(
        "--state-delay",
        type=float,
        default=None,
        metavar="MS",
        help="they see the state of MS milliseconds ago, contacts and COP included (a whole "
        "number of control periods) (default: 0, the state now)",
    )
    g.add_argument(
        "--state-noise",
        default=None,
        metavar="KEY=STD,...",
        help="seeded white Gaussian noise (from the trial's seed), std per axis in SI units: "
        "com [m], com_vel [m/s], angmom [kg m^2/s], cop [m], qpos [rad], qvel [rad/s] "
        "(joints), e.g. com=0.005,com_vel=0.02,qvel=0.05 (default: none)",
    )

    g = p.add_argument_group("simulation")
    g.add_argument(
        "--duration",
        type=float,
        default=None,
        help="maximum simulated time per trial after settling [s]; a trial stops earlier once "
        "at rest or fallen (default: push start + 4 s: three steps and settling)",
    )
    g.add_argument(
        "--timestep",
        type=float,
        default=None,
        help="physics timestep [s] (default: the model's own)",
    )
    g.add_argument(
        "--control-rate",
        type=float,
        default=None,
        help="control rate [Hz]; ticks hold torques over substeps (default: every physics step)",
    )
    _add_float_options(
        g,
        (
            "--settle-max",
            "longest settling from the keyframe until at rest before the clock starts [s]; "
            "0 = none",
        ),
        ("--perturbation", "std of the seeded joint velocity at the clock's start [rad/s]"),
        (
            "--fall-height",
            "fall when the pelvis is below this fraction of its keyframe height",
        ),
        ("--slope", "floor slope [deg] in [0, 20]; the keyframe is posed on it (0 = level)"),
        ("--slope-direction", "azimuth of the uphill direction [deg] in [0, 360), 0 = +x"),
    )


def _add_float_options(g: Any, *options: tuple[str, str]) -> None:
    """Add float options ``(flag, help)`` whose defaults are the SweepConfig field defaults."""
    fields = SweepConfig.__dataclass_fields__
    for flag, text in options:
        g.add_argument(
            flag,
            type=float,
            default=fields[flag[2:].replace("-", "_")].default,
            help=f"{text} (default: %(default)s)",
        )


def _version() -> str:
    """The installed version of pushbench (its distribution metadata)."""
    try:
        return metadata.version("pushbench")
    except metadata.PackageNotFoundError:
        return "(not installed: run from a source tree; pip install -e . records the version)"


def _add_video_options(p: argparse.ArgumentParser, what: str) -> None:
    """``--video FILE``, ``--slowmo``, ``--fps`` (bench trial, bench replay)."""
    g = p.add_argument_group("video (offscreen: EGL, else OSMesa)")
    g.add_argument(
        "--video",
        default=None,
        metavar="FILE.mp4|FILE.gif",
        help=f"render {what} to this video: a camera following the robot, the support polygon, "
        "every estimator's point (flagged ones as translucent cubes), the push arrow and the "
        "simulated time (.mp4 needs pip install 'pushbench[video]'; .gif needs nothing more)",
    )
    g.add_argument(
        "--slowmo",
        type=float,
        default=1.0,
        help="slow-motion factor of the video: 1 = real time, 4 = four times slower "
        "(default: %(default)s)",
    )
    g.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frames per second of the video (default: 30 for .mp4, 25 for .gif)",
    )


def build_parser() -> argparse.ArgumentParser:
    """Build the ``bench`` argument parser."""
    parser = _Parser(prog="bench", description="pushbench: MuJoCo push-recovery benchmark.")
    parser.add_argument(
        "--version",
        action="version",
        version=f"pushbench {_version()}",
        help="print the installed pushbench version and exit",
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )

    p = sub.add_parser(
        "run",
        help="run (or resume) a sweep of trials",
        description="Run a sweep; re-run with the same --out to resume it.",
    )
    _add_trial_options(p, sweep=True)
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="a sweep file: TOML with the flags' names (and a [controller] table of settings), "
        "or a results folder's run.json to repeat that run; flags override the file",
    )
    g = p.add_argument_group("output and execution")
    g.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="results folder (default: results/<timestamp> under the current folder)",
    )
    g.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default="parquet",
        help="table format (default: parquet)",
    )
    g.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    g.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool or Ray (default: local)",
    )
    g.add_argument(
        "--address",
        default=None,
        help="Ray cluster to join: host:port of its head (what `ray start --head` prints, port "
        "6379 by default), ray://host:10001 (Ray Client) or auto; checked before anything is "
        "written (default: start a local Ray instance)",
    )
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-report", action="store_true", help="do not write the report and plots")

    p = sub.add_parser("trial", help="run one trial (optionally write its time series)")
    _add_trial_options(p, sweep=False)
    p.add_argument(
        "--series",
        default=None,
        metavar="FILE.parquet",
        help="write the time series (COM, DCM, COP, support polygon, momentum, all "
        "five balance points, feet) to this parquet file",
    )
    p.add_argument(
        "--plot",
        default=None,
        metavar="FILE.png",
        help="write the balance-point figure (paper Figs. 7-8 style)",
    )
    p.add_argument("--json", action="store_true", help="print the row as JSON")
    _add_video_options(p, "the trial")

    p = sub.add_parser(
        "limits",
        help="LIPM push bounds per direction next to the measured robust thresholds",
        description="Per direction, the LIPM capturability bounds of the robot (no step, at "
        "most one and two steps; reach, swing time, trigger delay and foot geometry read from "
        "the settled robot and its controller, printed as the assumptions) next to the robust "
        "thresholds of a velocity-push sweep (run into --out, resumable) and their ratio; the "
        "table goes to DIR/limits.md and stdout.",
    )
    p.add_argument(
        "--model",
        default="atlas",
        metavar="NAME|PATH",
        help=f"robot model: {', '.join(available_models()) or 'none'} or an MJCF path "
        "(default: atlas)",
    )
    p.add_argument(
        "--stance", default="double", choices=available_stances(), help="initial stance"
    )
    p.add_argument(
        "--stepping",
        choices=("on", "off"),
        default="on",
        help="on: bounds without and with one and two steps; off: the no-step bound "
        "(default: on)",
    )
    p.add_argument(
        "--directions", default=DEFAULT_DIRECTIONS, metavar="N|DEG,...",
        help="N evenly spaced directions or a list in [deg] (default: 8)",
    )  # fmt: skip
    p.add_argument(
        "--seeds", default="3", metavar="N|LIST", help="N seeds (0..N-1) or a list (default: 3)"
    )
    p.add_argument(
        "--magnitudes",
        default=None,
        metavar="START:STOP:STEP|LIST",
        help="velocity pushes [m/s] (default: steps of 0.1 m/s, 0.05 with --stepping off, up "
        "to 1.25 x the largest bound)",
    )
    p.add_argument(
        "--estimator", default="sfpe", choices=available_estimators(), help="driving estimator"
    )
    p.add_argument(
        "--trigger-delay",
        type=float,
        default=None,
        metavar="S",
        help="push-to-liftoff delay the bounds assume [s] (default: controller.trigger_hold)",
    )
    p.add_argument(
        "--set", dest="set", action="append", default=[], metavar="controller.KEY=VALUE",
        help="a controller setting, repeatable (as for bench run)",
    )  # fmt: skip
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE", help="import first")
    p.add_argument(
        "--out", default=None, metavar="DIR",
        help="results folder (default: results/limits-<timestamp>); re-run to resume",
    )  # fmt: skip
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(controller_name="balance")  # the bounds read the reference controller's

    p = sub.add_parser("list", help="list estimators, models, policies, stances, controllers")
    p.add_argument(
        "--settings", action="store_true", help="also the controller settings and defaults"
    )
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE", help="import first")

    p = sub.add_parser("report", help="tables and plots of a results folder")
    p.add_argument("dir", metavar="DIR", help="results folder (holding trials.parquet/csv)")
    p.add_argument(
        "--trial",
        default=None,
        metavar="TRIAL_ID",
        help="trial for the balance-point figure (default: chosen automatically)",
    )
    p.add_argument(
        "--no-series",
        action="store_true",
        help="skip the balance-point figure (it re-simulates one trial)",
    )
    p.add_argument(
        "--videos",
        type=int,
        default=0,
        metavar="K",
        help="also render the K most informative trials (falls first, the smallest push "
        "first; then the most steps), re-simulated, to DIR/report/videos/ (default: 0)",
    )
    p.add_argument(
        "--video-format",
        choices=("mp4", "gif"),
        default="mp4",
        help="format of --videos (default: %(default)s)",
    )

    p = sub.add_parser(
        "replay",
        help="re-run one row of a results folder: render it to a video, or watch it",
        description="Re-run trial TRIAL_ID of the results folder DIR from its run.json (trials "
        "are deterministic, so it is the row of the table) with the series recorded, and "
        "render it to --video, or, without --video, play it in mujoco.viewer (needs a display).",
    )
    p.add_argument("dir", metavar="DIR", help="results folder (holding run.json)")
    p.add_argument(
        "--trial",
        required=True,
        metavar="TRIAL_ID",
        help="the row's trial_id (a column of DIR/trials.parquet)",
    )
    _add_video_options(p, "the trial")
    p.add_argument(
        "--viewer", action="store_true", help="open mujoco.viewer too when --video is given"
    )

    truth_cli.add_parser(sub)

    p = sub.add_parser(
        "compare",
        help="compare results folders: thresholds, rates, step calls",
        description="Compare results folders on their common cells (runs with different grids: "
        "the cells every run has; the dropped ones are listed): robust thresholds per direction "
        "and their difference to the first folder (the reference) with the spread over seeds, "
        "fall and step rates, every estimator's step calls. Runs are labelled by what differs "
        "between their run.json configurations. Writes compare.md and figures (PNG + PDF).",
    )
    p.add_argument(
        "dirs", nargs="+", metavar="DIR",
        help="results folders (two or more); the first is the reference",
    )  # fmt: skip
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: results/compare-<time>)"
    )

    p = sub.add_parser("perf", help="performance figures (paired ratios to one raw mj_step)")
    p.add_argument(
        "what", nargs="?", default="all", choices=perf.WHAT,
        help="which room (default: %(default)s)",
    )  # fmt: skip
    p.add_argument("--trials", type=int, default=4, help="trials per measurement (default: 4)")
    p.add_argument(
        "--json", default=None, metavar="FILE",
        help="also write every figure (versions, machine, load) to FILE",
    )  # fmt: skip
    p.add_argument(
        "--model", action="append", default=None, metavar="NAME|PATH",
        help="a further model (registered name or MJCF path, e.g. a Menagerie scene.xml) the "
        "estimators and controller rooms also run on, after atlas and "
        f"{', '.join(perf.MODELS)}; repeatable",
    )  # fmt: skip
    p.add_argument(
        "--table", default=None, metavar="FILE",
        help="measure nothing: print the Markdown performance table (the README's) of FILE, "
        "a --json copy",
    )  # fmt: skip
    p.add_argument(
        "--before", default=None, metavar="FILE",
        help="with --table: an older --json copy, shown as a 'before' column",
    )  # fmt: skip
    p.add_argument(
        "--record-torques", default=None, metavar="FILE",
        help="measure nothing: run a few short trials and keep every tick's torques, "
        "estimator points and the outcomes in FILE (.npz; keep it out of the repository)",
    )  # fmt: skip
    p.add_argument(
        "--check-torques", default=None, metavar="FILE",
        help="measure nothing: run the --record-torques trials again and compare with FILE "
        "(torques within 1e-9 of their peak, same outcomes); exit status 1 when they differ",
    )  # fmt: skip

    p = sub.add_parser(
        "paper",
        help="the source paper's Figs. 7-9 comparison (bench.paper)",
        description="The source paper's comparison (Figs. 7-9) on atlas: magnitude sweep under "
        "both policies, momentum-gain curve, figures, table and a claim-by-claim summary.",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: results/paper-<time>)"
    )
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="coarse grid, two gains: a smoke run, not the reported comparison",
    )

    sub.add_parser("schema", help="print the results schema (Markdown)")
    return parser


def _all(values: list[str] | None, options: list[str], default: str) -> tuple[str, ...]:
    if not values:
        return (default,)
    if "all" in values:
        return tuple(options)
    return tuple(values)


_PUSH_FIELDS = ("push", "push_duration", "push_start", "push_body")  # same names in SweepConfig
_STEPPING = {"on": (True,), "off": (False,), "both": (True, False)}
#: SweepConfig field -> ``bench run`` option destination, where the two names differ
_SWEEP_TO_DEST = {
    "models": "model",
    "estimators": "estimator",
    "policies": "policy",
    "stances": "stance",
    "plugins": "plugin",
    "controller": "controller_file",
    "sensing": "sensing_file",
}


def _parse_value(key: str, text: str, annotation: Any) -> Any:
    """Parse ``text`` as a value of the dataclass field type ``annotation``."""
    t = getattr(annotation, "__name__", None) or str(annotation)
    low = text.strip().lower()
    if "None" in t and low in ("none", "null", ""):
        return None
    if t.startswith("bool"):
        if low in ("true", "on", "yes", "1"):
            return True
        if low in ("false", "off", "no", "0"):
            return False
        raise ConfigError(f"--set {key}: expected true or false, got {text!r}")
    if t.startswith("int"):
        try:
            return int(text)
        except ValueError:
            raise ConfigError(f"--set {key}: expected an integer, got {text!r}") from None
    if t.startswith("float"):
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"--set {key}: expected a number, got {text!r}") from None
    return text.strip()


def controller_settings(base: dict[str, Any], assignments: list[str]) -> ControllerConfig:
    """The controller settings of a file's ``[controller]`` table overridden by ``--set``.

    Args:
        base: Settings from a config file (field -> value).
        assignments: ``["controller.KEY=VALUE", ...]``.

    Raises:
        ConfigError: a malformed assignment, an unknown key (names the valid ones) or a bad
            value (names the field and what it expects).
    """
    hints = typing.get_type_hints(ControllerConfig)
    fields = [f.name for f in dataclasses.fields(ControllerConfig)]
    valid = ", ".join(f"controller.{n}" for n in fields)
    values = dict(base)
    for item in assignments:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep:
            raise ConfigError(f"--set: expected KEY=VALUE, got {item!r}; valid keys: {valid}")
        name = key.removeprefix("controller.")
        if not key.startswith("controller.") or name not in hints:
            raise ConfigError(f"--set: unknown key {key!r}; valid keys: {valid}")
        values[name] = _parse_value(key, text, hints[name])
    return controller_config_from_dict(values)


def _file_defaults(path: str, p: argparse.ArgumentParser) -> dict[str, Any]:
    """Option defaults from a sweep file (TOML with the flags' names, or a run.json)."""
    f = Path(path)
    try:
        text = f.read_text()
    except OSError as exc:
        raise ConfigError(f"--config: cannot read {path!r} ({exc.strerror or exc})") from None
    try:
        if f.suffix == ".json":
            data = json.loads(text)
            data = data.get("sweep", data)  # a results folder's run.json
        else:
            data = tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"--config: cannot parse {path!r} ({exc})") from None
    dests = {a.dest for a in p._actions} - {"help", "config"}
    out: dict[str, Any] = {}
    for key, value in data.items():
        k = key.replace("-", "_")
        k = _SWEEP_TO_DEST.get(k, k)
        if k in ("controller_file", "sensing_file"):
            if not isinstance(value, dict):
                raise ConfigError(f"--config: {key!r} must be a table of settings in {path}")
        elif k not in dests:
            raise ConfigError(
                f"--config: unknown key {key!r} in {path}; valid: {', '.join(sorted(dests))}"
            )
        if k == "stepping" and isinstance(value, list):
            value = {(True,): "on", (False,): "off"}.get(tuple(value), "both")
        if k in ("model", "estimator", "policy", "stance", "plugin") and isinstance(value, str):
            value = [value]
        out[k] = value
    return out


def parse_run_args(argv: list[str]) -> argparse.Namespace:
    """Parse a command line; for ``run --config FILE`` the file's values become the defaults."""
    parser = build_parser()
    a = parser.parse_args(argv)
    if getattr(a, "config", None):
        sub = _subparser(parser, a.command)
        try:
            defaults = _file_defaults(a.config, sub)
        except ConfigError as exc:
            parser.exit(2, f"bench {a.command}: error: {exc}\n")
        sub.set_defaults(**defaults)
        a = parser.parse_args(argv)
    return a


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[name]  # type: ignore[no-any-return]
    raise KeyError(name)


def _controller_args(a: argparse.Namespace) -> dict[str, Any]:
    return {
        "controller": controller_settings(getattr(a, "controller_file", None) or {}, a.set),
        "controller_name": a.controller_name,
        "plugins": tuple(a.plugin or ()),
    }


def _sensing_args(a: argparse.Namespace) -> SensingConfig:
    """``--state-delay`` and ``--state-noise`` over a ``run.json``'s sensing (flags win)."""
    base = SensingConfig(**(getattr(a, "sensing_file", None) or {}))
    opts = SensingConfig.from_options(a.state_delay, a.state_noise)
    delay = base.delay if a.state_delay is None else opts.delay
    return opts if a.state_noise is not None else dataclasses.replace(base, delay=delay)


def _push2_args(a: argparse.Namespace, unit: str) -> Push2Config | None:
    """``--push2``, its missing keys from the first push (kind, unit, duration)."""
    defaults = {"kind": a.push, "magnitude_unit": unit, "duration": a.push_duration}
    return parse_push2(a.push2, defaults)


def _unit(a: argparse.Namespace) -> str:
    unit = _UNITS.get(str(a.magnitude_unit))
    if unit is None:
        raise ConfigError(
            f"--magnitude-unit: unknown value {a.magnitude_unit!r}; valid options: mps, N"
        )
    if a.push == "velocity" and unit != "m/s":
        raise ConfigError(
            "--magnitude-unit: a velocity push is given in m/s; valid options with --push "
            "velocity: mps"
        )
    return unit


def sweep_from_args(a: argparse.Namespace) -> SweepConfig:
    """Build the SweepConfig the ``run`` options describe."""
    unit = _unit(a)
    mags = a.magnitudes if a.magnitudes is not None else DEFAULT_MAGNITUDES[a.push, unit]
    if a.stepping not in _STEPPING:
        raise ConfigError(f"stepping: unknown value {a.stepping!r}; valid options: on, off, both")
    return SweepConfig(
        models=tuple(a.model or ("atlas",)),
        estimators=_all(a.estimator, available_estimators(), "sfpe"),
        policies=_all(a.policy, available_policies(), "estimator"),
        stances=_all(a.stance, available_stances(), "double"),
        stepping=_STEPPING[a.stepping],
        directions=parse_directions(a.directions),
        magnitudes=parse_grid("--magnitudes", mags, unit),
        seeds=parse_seeds(a.seeds),
        magnitude_unit=unit,
        **{k: getattr(a, k) for k in (*_PUSH_FIELDS, "timestep", "control_rate", "duration",
                                      "settle_max", "perturbation", "fall_height",
                                      "hold_upper_body", "feet", "base", "slope",
                                      "slope_direction")},
        **_controller_args(a),
        push2=_push2_args(a, unit),
        sensing=_sensing_args(a),
    )  # fmt: skip


def trial_from_args(a: argparse.Namespace) -> TrialConfig:
    """Build the TrialConfig the ``trial`` options describe."""
    unit = _unit(a)
    mag = a.magnitude if a.magnitude is not None else DEFAULT_MAGNITUDE[a.push, unit]
    extra = {"magnitude_unit": unit, "push2": _push2_args(a, unit), "sensing": _sensing_args(a)}
    shared = argparse.Namespace(**{**vars(a), **_controller_args(a), **extra})
    return make_trial(
        shared,
        model=a.model,
        stance=a.stance,
        estimator=a.estimator,
        policy=a.policy,
        stepping=a.stepping == "on",
        direction=a.direction,
        magnitude=mag,
        seed=a.seed,
    )


def _cmd_run(a: argparse.Namespace) -> int:
    if a.workers is not None and a.workers < 1:
        raise ConfigError(f"--workers: must be an integer >= 1, got {a.workers}")
    if a.address and a.backend != "ray":
        raise ConfigError("--address: only valid with --backend ray")
    sweep = sweep_from_args(a)
    _check_push_body(sweep.models, sweep.push_body, sweep.feet, sweep.base)
    _check_controllers(sweep)
    # before anything is written: a bad --address is one line and status 2, no folder left
    a.address = check_backend(a.backend, a.workers, a.address)
    out = Path(a.out) if a.out else timestamp_dir("results")
    check_writable(out)
    n = len(sweep)
    print(f"bench run: {n} trial{'s' if n != 1 else ''} -> {out}", file=sys.stderr)
    res = run_sweep(
        sweep,
        out,
        fmt=a.format,
        backend=a.backend,
        workers=a.workers,
        address=a.address,
        progress=not a.no_progress,
    )
    df = schema.read_table(res.table)
    counts = ", ".join(f"{k} {v}" for k, v in df["status"].value_counts().items())
    print(
        f"results: {res.table} ({res.n_trials} trials: {counts}; ran {res.n_run}, "
        f"resumed {res.n_skipped}; {res.wall_time:.1f} s)"
    )
    ran = df[df["status"] != "error"]
    if len(ran):
        sim, cap = float(ran["sim_time_s"].sum()), float(ran["duration_s"].sum())
        print(
            f"  simulated {sim:.1f} s of at most {cap:.1f} s after settling (trials stop at rest "
            f"or fallen; settling {float(ran['settle_time_s'].sum()):.1f} s more)"
        )
    errors = df[df["status"] == "error"]
    if len(errors):
        print(f"  {len(errors)} trial(s) raised; first: {errors['message'].iloc[0]}")
    if not a.no_report:
        rep = make_report(out)
        print(f"report:  {rep.markdown}")
        print(f"plots:   {rep.folder} ({len(rep.figures)} PNG files)")
    return 0


def _check_push_body(
    model_names: tuple[str, ...], body: str | None, feet: Any = None, base: str | None = None
) -> None:
    """Fail early (ConfigError naming the valid bodies) when a model has no such body."""
    if body is None:
        return
    for name in model_names:
        m = models.load(name, feet=feet, base=base).model
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body) < 0:
            bodies = [m.body(i).name for i in range(1, m.nbody)]
            raise ConfigError(
                f"--push-body: unknown body {body!r} in model {Path(name).stem!r}; "
                f"valid options: {', '.join(bodies)}"
            )


def _check_controllers(sweep: SweepConfig) -> None:
    """Build the robot and the controller once per model and stance; raise one line if not."""
    for model in sweep.models:
        for stance in sweep.stances:
            check_controller(
                sweep.trial(model, stance, sweep.policies[0], sweep.estimators[0],
                            sweep.stepping[0], sweep.directions[0], sweep.magnitudes[0],
                            sweep.seeds[0])
            )  # fmt: skip


def _cmd_trial(a: argparse.Namespace) -> int:
    cfg = trial_from_args(a)
    _check_push_body((cfg.model,), cfg.push.body, cfg.feet, cfg.base)
    check_controller(cfg)
    if a.video:  # before the trial runs: extension, fps, slowmo, encoder, OpenGL
        check_output(a.video, fps=a.fps, slowmo=a.slowmo, gl=True)
    res = run_trial(cfg, record=bool(a.series or a.plot or a.video))
    row = res.row
    if a.json:
        print(
            json.dumps(
                {
                    k: (None if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in row.items()
                },
                default=str,
                indent=1,
            )
        )
    else:
        _print_row(row)
    if a.series and res.series is not None:
        path = Path(a.series)
        try:
            res.series.frame().to_parquet(path, index=False)
        except OSError as exc:
            raise ConfigError(f"--series: cannot write {str(path)!r} ({exc.strerror})") from None
        print(f"series:  {path} ({len(res.series.t)} ticks)")
    if a.plot and res.series is not None:
        plot_series(res.series, row, Path(a.plot), steps=res.steps)
        print(f"plot:    {a.plot}")
    if a.video and res.series is not None:
        v = render_trial(cfg.model, res.series, a.video, fps=a.fps, slowmo=a.slowmo,
                         push=cfg.push, title=title_of(row))  # fmt: skip
        _print_video(v)
    return 0 if row["status"] != "error" else 1


def _print_video(v: Any) -> None:
    print(
        f"video:   {v.path} ({v.frames} frames at {v.fps:g} fps: {v.duration:.1f} s for "
        f"{v.sim_time:.2f} s simulated, {v.backend})"
    )


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


#: How ``bench trial`` prints a column, by its unit suffix: (suffix, scale, format, unit).
_TRIAL_UNITS = (("_m", 1e3, ".1f", "mm"), ("_mps", 1.0, ".3f", "m/s"), ("_ns", 1.0, ".1f", "N s"),
          ("_n", 1.0, ".0f", "N"), ("_s", 1.0, ".3f", "s"), ("_ratio", 1.0, ".3f", ""))  # fmt: skip


def _fmt_unit(key: str, v: Any) -> str:
    """A value in readable units: lengths in mm, speeds in m/s, impulses in N s."""
    if isinstance(v, float) and not math.isnan(v):
        for suffix, scale, spec, unit in _TRIAL_UNITS:
            if key.endswith(suffix):
                return f"{v * scale:{spec}} {unit}".rstrip()
    return _fmt(v)


def _print_row(row: dict[str, Any]) -> None:
    keys = [
        "status",
        "stop_reason",
        "message",
        "settle_time_s",
        "rest_time_s",
        "fell",
        "fall_rule",
        "fall_time_s",
        "n_steps",
        "recovery_time_s",
        "push_force_n",
        "impulse_ns",
        "push_dv_mps",
        "com_dv_measured_mps",
        "max_com_excursion_m",
        "final_com_offset_m",
        "peak_torque_ratio",
        "qp_relaxed",
        "qp_held",
        "ref_kind",
        "sim_time_s",
        "wall_time_s",
    ]
    if row.get("push2_outcome"):  # a second push: when it came, or why not
        keys[keys.index("com_dv_measured_mps"):0] = [
            "push2_outcome", "push2_trigger_s", "push2_foot", "push2_start_s", "push2_impulse_ns"
        ]  # fmt: skip
    for k in keys:
        if row.get(k) not in ("", None):
            print(f"  {k:22s} {_fmt_unit(k, row[k])}")

    def mm(v: Any) -> str:
        return "nan" if not isinstance(v, float) or math.isnan(v) else f"{1e3 * v:.0f}"

    print(
        f"  {'estimator':10s} {'step call [s]':>14s} {'pred x [mm]':>12s} {'pred y [mm]':>12s} "
        f"{'err [mm]':>9s}"
    )
    for e in schema.estimators_in(row):
        call = row[f"{e}_step_call_s"]
        call_s = "never" if isinstance(call, float) and math.isnan(call) else f"{call:.3f}"
        print(
            f"  {e:10s} {call_s:>14s} {mm(row[f'{e}_pred_x']):>12s} "
            f"{mm(row[f'{e}_pred_y']):>12s} {mm(row[f'{e}_pred_err_m']):>9s}"
        )


def _cmd_list(a: argparse.Namespace) -> int:
    print("estimators: " + ", ".join(available_estimators()))
    names = available_models()
    print("models:     " + ", ".join(names) + "  (or any MJCF path)")
    for n in names:
        try:
            info = models.get(n)
            print(
                f"  {n:10s} {info.mass:7.1f} kg  {info.height:5.2f} m  "
                f"{info.n_actuated} actuated  {info.description}"
            )
        except PushbenchError as exc:
            print(f"  {n:10s} ({exc})")
    print("policies:   " + ", ".join(available_policies()))
    print("stances:    " + ", ".join(available_stances()))
    print("controllers:" + " " + ", ".join(available_controllers()) + "  (or module:function)")
    print("solvers:    " + ", ".join(SOLVERS) + "  (--set controller.solver=NAME)")
    print(
        "pushes:     force x duration [s] at a body COM, in [N] or as the COM velocity change "
        "[m/s] | velocity [m/s] of the pelvis"
    )
    if a.settings:
        print("controller settings (--set controller.KEY=VALUE; default):")
        for f in dataclasses.fields(ControllerConfig):
            print(f"  controller.{f.name:26s} {f.default!r}")
    return 0


def _cmd_report(a: argparse.Namespace) -> int:
    if a.videos < 0:
        raise ConfigError(f"--videos: expected an integer >= 0, got {a.videos}")
    if a.videos:  # before the report: the encoder and OpenGL are there
        check_output(Path(a.dir) / "report" / "videos" / f"check.{a.video_format}", gl=True)
    rep = make_report(Path(a.dir), trial_id=a.trial, series=not a.no_series)
    print(f"report: {rep.markdown}")
    print(f"plots:  {rep.folder} ({len(rep.figures)} PNG files)")
    for note in rep.notes:
        print(f"  note: {note}")
    if a.videos:
        videos, notes = render_videos(Path(a.dir), a.videos, ext=f".{a.video_format}")
        print(f"videos: {rep.folder / 'videos'} ({len(videos)} files)")
        for v in videos:
            _print_video(v)
        for note in notes:
            print(f"  note: {note}")
    return 0


def _cmd_replay(a: argparse.Namespace) -> int:
    rep = replay(Path(a.dir), a.trial, a.video, viewer=True if a.viewer else None, fps=a.fps,
                 slowmo=a.slowmo)  # fmt: skip
    row, n = rep.row, rep.row["n_steps"]
    print(f"trial:   {a.trial} ({row['status']}, {n} step{'' if n == 1 else 's'}, "
          f"{row['sim_time_s']:.2f} s simulated)")  # fmt: skip
    if rep.video is not None:
        _print_video(rep.video)
    for note in rep.notes:
        print(f"  note: {note}")
    return 0


def _cmd_compare(a: argparse.Namespace) -> int:
    out = Path(a.out) if a.out else timestamp_dir("results", prefix="compare-")
    res = compare([Path(d) for d in a.dirs], out)
    print(f"compare: {res.markdown}")
    for j, r in enumerate(res.runs):
        ref = " (reference)" if j == 0 else ""
        print(f"  {r.label}{ref}: {r.folder}, {len(r.df)} of {r.n_rows} rows in common cells")
    print(f"cells:   {res.n_common} common, {len(res.dropped)} dropped")
    for line in res.dropped_summary:
        print(f"  dropped: {line}")
    print(f"figures: {res.folder} ({len(res.figures)} PNG files, a PDF next to each)")
    for note in res.notes:
        print(f"  note: {note}")
    return 0


def _perf_doc(option: str, path: str) -> dict[str, Any]:
    """A ``bench perf --json`` copy, read for ``--table``/``--before``."""
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"{option}: cannot read '{path}' ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise ConfigError(f"{option}: '{path}' is not JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rooms"), dict):
        raise ConfigError(f"{option}: '{path}' is not a bench perf --json copy (no 'rooms')")
    return doc


def _cmd_perf(a: argparse.Namespace) -> int:
    if a.before is not None and a.table is None:
        raise ConfigError("--before: only valid with --table")
    if a.record_torques is not None:
        print("\n".join(perf_check.record(a.record_torques)))
        print(f"torques recorded to {a.record_torques}")
        return 0
    if a.check_torques is not None:
        same, lines = perf_check.compare(a.check_torques)
        print("\n".join(lines))
        print("torques identical to the recording" if same else "torques DIFFER from the recording")
        return 0 if same else 1
    if a.table is not None:
        before = None if a.before is None else _perf_doc("--before", a.before)
        print(perf_table.markdown(_perf_doc("--table", a.table), before))
        return 0
    models = [*perf.MODELS, *(a.model or [])]
    perf.run(a.what, trials=a.trials, json_path=a.json, models=models)
    return 0


def _cmd_schema(a: argparse.Namespace) -> int:
    print(schema.markdown(), end="")
    return 0


def _cmd_limits(a: argparse.Namespace) -> int:
    if a.workers is not None and a.workers < 1:
        raise ConfigError(f"--workers: must be an integer >= 1, got {a.workers}")
    td = a.trigger_delay
    if td is not None and not (math.isfinite(td) and td >= 0.0):
        raise ConfigError(f"--trigger-delay: must be a finite number >= 0 [s], got {td!r}")
    directions = parse_directions(a.directions)
    seeds = parse_seeds(a.seeds)
    mags = None if a.magnitudes is None else parse_grid("--magnitudes", a.magnitudes, "m/s")
    ctrl_args = _controller_args(a)
    probe = TrialConfig(model=a.model, stance=a.stance, estimator=a.estimator,
                        stepping=a.stepping == "on", **ctrl_args)  # fmt: skip
    check_controller(probe)
    out = Path(a.out) if a.out else timestamp_dir("results", prefix="limits-")
    check_writable(out)
    res = run_limits(
        out, model=probe.model, stance=a.stance, stepping=a.stepping == "on",
        directions=directions, seeds=seeds, magnitudes=mags, estimator=a.estimator,
        controller=ctrl_args["controller"], trigger_delay=a.trigger_delay, workers=a.workers,
        progress=not a.no_progress, plugins=probe.plugins,
    )  # fmt: skip
    print(res.markdown, end="")
    print(f"\nlimits: {res.path} (sweep: {res.sweep.table}, ran {res.sweep.n_run}, resumed "
          f"{res.sweep.n_skipped}; {res.sweep.wall_time:.1f} s)")  # fmt: skip
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    if a.workers is not None and a.workers < 1:
        raise ConfigError(f"--workers: must be an integer >= 1, got {a.workers}")
    out = Path(a.out) if a.out else timestamp_dir("results", prefix="paper-")
    paper.run_paper(out, workers=a.workers, quick=a.quick, echo=True)
    return 0


COMMANDS = {
    "run": _cmd_run,
    "trial": _cmd_trial,
    "limits": _cmd_limits,
    "list": _cmd_list,
    "report": _cmd_report,
    "replay": _cmd_replay,
    "compare": _cmd_compare,
    "truth": truth_cli.command,
    "perf": _cmd_perf,
    "schema": _cmd_schema,
    "paper": _cmd_paper,
}


def _preload_plugins(args: list[str]) -> None:
    """Import ``--plugin`` modules before the parser is built (its choices come from them)."""
    mods = [v for k, v in itertools.pairwise(args) if k == "--plugin"]
    mods += [x.split("=", 1)[1] for x in args if x.startswith("--plugin=")]
    plugins.load(mods)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bench`` console script; returns the exit status."""
    args = sys.argv[1:] if argv is None else list(argv)
    cmd = args[0] if args else "bench"
    try:
        _preload_plugins(args)
    except PushbenchError as exc:
        print(f"bench {cmd}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    a = parse_run_args(args)
    try:
        return COMMANDS[a.command](a)
    except PushbenchError as exc:  # bad input (ConfigError) or an unusable model/estimator
        print(f"bench {a.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"bench {a.command}: interrupted (re-run the same command to resume)", file=sys.stderr
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
