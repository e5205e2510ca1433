"""``bench perf``: performance figures of every room, each a paired ratio to one raw ``mj_step``.

One module per room, each ``run(...) -> Room``:

- :mod:`~bench.perf.estimators`: every registered estimator, alone and all together;
- :mod:`~bench.perf.state`: the state extraction and its parts;
- :mod:`~bench.perf.sensing`: what a state delay and state noise add to a control tick;
- :mod:`~bench.perf.controller`: the control tick as the harness pays it (extraction, every
  estimator, the controller's tick and its breakdown), then the solvers on the tick's QPs;
- :mod:`~bench.perf.harness`: a trial's cost, trials per minute per worker, the 2-worker
  speed-up;
- :mod:`~bench.perf.ray`: trials per minute per core on a local two-node Ray cluster
  (:mod:`~bench.perf.raycluster`) next to the 2-worker pool's, and their ratio by wall time
  and per CPU-minute used (skipped without Ray);
- :mod:`~bench.perf.truth`: one state's ground truth (``bench truth``): rollouts per state,
  its wall time on 2 workers, and how the cost grows with the search's resolution.

The model rooms (``estimators``, ``controller``) run on the first model (the room keys above)
and again on every further model (``models``: compact by default, plus any MJCF path given with
``bench perf --model PATH``), keyed ``<room>@<label>`` (``controller@compact``); the further
models' controller rooms leave out the solver replay (the tick and its parts only).

The machine is shared and noisy: every figure is a median, and its ratio to a raw ``mj_step``
of the same model timed next to it in the same run (interleaved, paired) is what compares across
runs; each room prints the machine's load average before and after it. ``json_path`` keeps every
figure with the versions, git commit, machine and load (``rooms.<room>.figures.<key>.ratio``;
keys are stable), so that two versions can be compared.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from estimators.errors import ConfigError

from ..sweep import environment
from . import controller, estimators, harness, sensing, state
from . import ray as ray_room
from . import truth as truth_room
from .common import Figure, Room, format_room, load_average

__all__ = ["MODELS", "MODEL_ROOMS", "ROOMS", "WHAT", "Figure", "Room", "label", "run"]

#: Room name -> ``f(model, trials) -> Room`` (``model`` is the harness room's sweep's own).
ROOMS: dict[str, Callable[[str, int], Room]] = {
    "estimators": lambda model, trials: estimators.run(model),
    "state": lambda model, trials: state.run(model),
    "sensing": lambda model, trials: sensing.run(model),
    "controller": lambda model, trials: controller.run(model),
    "harness": lambda model, trials: harness.run(trials),
    "ray": lambda model, trials: ray_room.run(trials),
    "truth": lambda model, trials: truth_room.run(model),
}
WHAT = (*ROOMS, "all")
#: Rooms repeated on every further model, ``f(model) -> Room``.
MODEL_ROOMS: dict[str, Callable[[str], Room]] = {
    "estimators": lambda model: estimators.run(model),
    "controller": lambda model: controller.run(model, replay=0),
}
#: The further models of ``bench perf`` by default.
MODELS = ("compact",)


def label(model: str) -> str:
    """Short name of ``model``: a registered name as it is, an MJCF path by its file's stem.

    A Menagerie-style ``<robot>/scene.xml`` is named by its folder.
    """
    path = Path(model)
    if not model.endswith(".xml"):
        return model
    return path.parent.name if path.stem == "scene" and path.parent.name else path.stem


def _check(what: str, trials: int, json_path: str | Path | None) -> Path | None:
    if what not in WHAT:
        raise ConfigError(f"perf: unknown target {what!r}; valid options: {', '.join(WHAT)}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"--trials: must be an integer >= 1, got {trials!r}")
    if json_path is None:
        return None
    path = Path(json_path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK):
        why = "a folder" if path.is_dir() else f"no writable folder '{folder}'"
        raise ConfigError(f"--json: cannot write to '{path}' ({why}); give a writable file path")
    return path


def _plain(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic | np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(_plain(doc), indent=1, allow_nan=False) + "\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise ConfigError(f"--json: cannot write to '{path}' ({exc.strerror})") from None


def _room(name: str, model: str, trials: int, further: bool = False) -> Room:
    load0, t0 = load_average(), time.perf_counter()
    room = MODEL_ROOMS[name](model) if further else ROOMS[name](model, trials)
    if further:
        room.name = f"{name}@{label(model)}"
    room.load, room.wall_s = (load0, load_average()), time.perf_counter() - t0
    print(format_room(room), flush=True)
    return room


def run(
    what: str = "all", trials: int = 4, json_path: str | Path | None = None, *,
    model: str = "atlas", models: Sequence[str] = (),
) -> dict[str, Room]:  # fmt: skip
    """Measure the rooms named by ``what``, print their tables and, optionally, keep a JSON copy.

    Args:
        what: A room name (:data:`ROOMS`) or ``"all"``.
        trials: Trials per measurement of the harness room.
        json_path: File to write every figure to (JSON; overwritten).
        model: Model of the estimators, state and controller rooms.
        models: Further models (registered names or MJCF paths) the :data:`MODEL_ROOMS` among
            ``what`` run on too, keyed ``<room>@<label>``.

    Returns:
        Room name -> :class:`Room`.

    Raises:
        ConfigError: unknown ``what``, ``trials`` < 1, or a ``json_path`` that cannot be written.
    """
    path = _check(what, trials, json_path)
    env = environment()
    start = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    print(
        f"bench perf {what}: git {env['git_commit']}, {env['machine']['cpu']}, "
        f"{env['machine']['usable_cpus']} usable cores; load average {start[0]:.2f} (1 min)"
    )
    names = list(ROOMS if what == "all" else (what,))
    rooms = {n: _room(n, model, trials) for n in names}
    for other in dict.fromkeys(m for m in models if m != model):
        for n in (n for n in names if n in MODEL_ROOMS):
            room = _room(n, other, trials, further=True)
            rooms[room.name] = room
    if path is not None:
        doc = {"what": what, "trials": trials, "model": model, "models": list(models),
               "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
               "environment": env, "load_average_start": list(start),
               "rooms": {n: r.to_dict() for n, r in rooms.items()}}  # fmt: skip
        _write_json(path, doc)
        print(f"figures written to {path}")
    return rooms
