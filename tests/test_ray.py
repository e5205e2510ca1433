"""Ray: the rows equal the local pool's, on an in-process instance and on a real two-node cluster.

The cluster is what ``ray start`` makes: a head (``ray start --head``) and a second node joined
to it (``ray start --address``), two raylets on this machine, each with one CPU and its own
ports (:func:`bench.perf.raycluster.local_cluster`, which also stops it by session id). The
driver ships the project to the nodes (``runtime_env`` ``working_dir``) and checks each node
before a trial runs. A bad address is one line, exit status 2, and leaves nothing. The same
cluster runs ``bench perf ray`` on a tiny case.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from bench import backends, schema
from bench.config import SweepConfig
from bench.perf import raycluster
from bench.perf.raycluster import LocalCluster
from bench.sweep import run_sweep
from estimators.errors import ConfigError

ray = pytest.importorskip("ray")  # ray is in the test extra; this only guards a bare install

SMALL: dict[str, Any] = dict(
    models=("compact",),
    directions=(0.0, 90.0),
    magnitudes=(50.0, 100.0),
    magnitude_unit="N",
    push_start=0.1,
    push_duration=0.05,
    duration=0.3,
)


def _frames(out: Path) -> pd.DataFrame:
    return schema.read_table(out).drop(columns=["wall_time_s"])


def test_ray_rows_equal_local_pool_rows(tmp_path: Path) -> None:
    sweep = SweepConfig(**SMALL)
    run_sweep(sweep, tmp_path / "local", workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        res = run_sweep(sweep, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert res.n_run == 4
    local = _frames(tmp_path / "local")
    viaray = _frames(tmp_path / "ray")
    assert (viaray["status"] != "error").all(), viaray["message"].tolist()
    pd.testing.assert_frame_equal(viaray, local)


# -- a bad address: one line, status 2, nothing written -------------------------------------------
class _Http1Server:
    """A TCP server on loopback that answers anything with an HTTP/1.1 400 (a dashboard, say)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(1.0)
                try:
                    conn.recv(1024)
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                except OSError:
                    pass

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2.0)
        self.sock.close()


def test_bad_address_is_one_line_status_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bench.cli import main

    server = _Http1Server()
    out = tmp_path / "out"
    t0 = time.perf_counter()
    try:
        argv = ["run", "--model", "compact", "--directions", "0,", "--magnitudes", "0.2",
                "--push-start", "0.1", "--duration", "0.3", "--backend", "ray", "--address",
                f"127.0.0.1:{server.port}", "--out", str(out), "--no-progress"]  # fmt: skip
        status = main(argv)
    finally:
        server.close()
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("bench run: error: --address: ")
    assert "is not a Ray cluster" in lines[0]
    assert not out.exists()  # no run.json, no folder
    assert time.perf_counter() - t0 < 30.0


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("nonsense", "--address: expected host:port, ray://host:port or auto, got 'nonsense'"),
        ("127.0.0.1:1", "--address: cannot reach the Ray cluster at '127.0.0.1:1'"),
        ("ray://127.0.0.1:1", "'ray://127.0.0.1:1'"),
    ],
)
def test_check_address_rejects(address: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        backends.check_address(address)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("backend", "workers", "address", "message"),
    [
        ("thread", None, None, "backend: unknown value 'thread'; valid options: local, ray"),
        ("local", 0, None, "--workers: must be an integer >= 1, got 0"),
        ("local", None, "127.0.0.1:1", "--address: only valid with --backend ray"),
        ("ray", None, "127.0.0.1:1", "--address: cannot reach the Ray cluster at '127.0.0.1:1'"),
    ],
)
def test_check_backend_rejects(
    backend: str, workers: int | None, address: str | None, message: str
) -> None:
    with pytest.raises(ConfigError) as err:
        backends.check_backend(backend, workers, address)
    assert message in str(err.value)


def test_check_backend_accepts_local_and_a_local_ray() -> None:
    assert backends.check_backend("local", 2) is None
    assert backends.check_backend("ray", 2) is None  # no address: a local instance is started


def test_auto_without_a_cluster_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    from ray._private import services

    def nothing(addr: str, temp_dir: str | None) -> str:
        raise ConnectionError("Could not find any running Ray instance.")

    monkeypatch.setattr(services, "get_ray_address_from_environment", nothing)
    with pytest.raises(ConfigError, match=r"^--address: 'auto' found no running Ray cluster"):
        backends.check_address("auto")


def test_run_jobs_rejects_a_bad_address_before_any_trial() -> None:
    server = _Http1Server()
    try:
        with pytest.raises(ConfigError, match="is not a Ray cluster"):
            list(backends.run_jobs([(0, {})], backend="ray", address=f"127.0.0.1:{server.port}"))
    finally:
        server.close()


def test_runtime_env_stages_the_project_and_one_thread() -> None:
    with backends.runtime_env() as env:
        stage = Path(env["working_dir"])
        shipped = sorted(p.name for p in stage.iterdir())
        assert shipped == sorted(backends.PROJECT_PACKAGES)
        assert (stage / "models" / "compact.xml").is_file()
        assert (stage / "bench" / "backends.py").is_file()
        assert not list(stage.rglob("__pycache__"))
        assert set(env["env_vars"]) == set(backends.THREAD_VARS)
    assert not stage.exists()  # staged only while ray.init uploads it


# -- a real cluster: ray start --head, plus a second node joined to it ----------------------------
@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    """A two-node local cluster (:func:`bench.perf.raycluster.local_cluster`)."""
    why = raycluster.unavailable()
    if why is not None:
        pytest.skip(why)
    with raycluster.local_cluster() as c:
        yield c


@pytest.mark.slow
def test_cluster_rows_equal_local_pool_rows(tmp_path: Path, cluster: LocalCluster) -> None:
    sweep = SweepConfig(**SMALL)
    run_sweep(sweep, tmp_path / "local", workers=2, progress=False)
    assert backends.check_address(cluster.address) == cluster.address
    res = run_sweep(
        sweep, tmp_path / "cluster", backend="ray", address=cluster.address, progress=False
    )
    assert res.n_run == 4
    assert not ray.is_initialized()  # the sweep disconnected
    assert len(backends.last_ray_nodes) == 2, backends.last_ray_nodes  # both raylets ran trials
    assert sum(backends.last_ray_nodes.values()) == 4
    viaray = _frames(tmp_path / "cluster")
    assert (viaray["status"] != "error").all(), viaray["message"].tolist()
    pd.testing.assert_frame_equal(viaray, _frames(tmp_path / "local"))


@pytest.mark.slow
def test_every_node_runs_the_shipped_code(cluster: LocalCluster) -> None:
    with backends.runtime_env() as env:
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False,
                 runtime_env=env)  # fmt: skip
    try:
        reports = backends.check_nodes()
    finally:
        ray.shutdown()
    assert len({r["node"] for r in reports}) == 2
    for r in reports:
        assert "runtime_resources" in r["bench"], r["bench"]  # the shipped copy, not /work/...
        assert r["versions"]["mujoco"] == backends._versions(("mujoco",))["mujoco"]


@pytest.mark.slow
def test_a_node_without_a_dependency_stops_the_run(cluster: LocalCluster) -> None:
    with backends.runtime_env() as env:
        fake = Path(env["working_dir"]) / "mujoco"  # first on the path: no mujoco there
        fake.mkdir()
        (fake / "__init__.py").write_text("raise ImportError('mujoco is not installed here')\n")
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False,
                 runtime_env=env)  # fmt: skip
    try:
        with pytest.raises(ConfigError) as err:
            backends.check_nodes(timeout=60.0)
    finally:
        ray.shutdown()
    msg = str(err.value)
    assert msg.startswith("ray: node ") and "cannot import 'mujoco'" in msg, msg
    assert "pip install" in msg and "\n" not in msg


@pytest.mark.slow
def test_a_model_file_missing_on_a_node_stops_the_run(
    cluster: LocalCluster, tmp_path: Path
) -> None:
    with backends.runtime_env() as env:
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False,
                 runtime_env=env)  # fmt: skip
    try:
        with pytest.raises(ConfigError, match=r"has no model file '.*nowhere\.xml'"):
            backends.check_nodes(models=[str(tmp_path / "nowhere.xml")], timeout=60.0)
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_perf_ray_room_runs_end_to_end_on_the_cluster(cluster: LocalCluster) -> None:
    """``bench perf ray`` on a tiny case: every figure finite and positive (no timing asserted)."""
    from bench.perf import ray as ray_room

    room = ray_room.run(trials=1, rounds=1, cluster=cluster, sweep=SweepConfig(**SMALL))
    f = {x.key: x for x in room.figures}
    assert set(f) == {  # no cluster_startup: the cluster was given
        "trials_per_min_ray", "trials_per_min_pool", "ray_over_pool", "trials_per_cpu_min_ray",
        "trials_per_cpu_min_pool", "ray_over_pool_cpu", "ray_startup", "pool_startup",
    }  # fmt: skip
    for x in room.figures:
        assert math.isfinite(x.value) and x.value > 0, x
    assert f["trials_per_min_ray"].ratio > 0 and f["trials_per_min_pool"].ratio > 0
    assert f["ray_over_pool"].target == f["ray_over_pool_cpu"].target == ray_room.TARGET
    one_round = f["trials_per_min_ray"].value / f["trials_per_min_pool"].value
    assert f["ray_over_pool"].value == pytest.approx(one_round, rel=1e-12)
    assert room.info["cpus"] == 2 and sum(room.info["ray_nodes"][0].values()) == 2
    assert not ray.is_initialized() and cluster.pids()  # disconnected; the cluster still up


@pytest.mark.slow
def test_local_cluster_stops_every_process_it_started_on_an_interrupt(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    seen: dict[str, Any] = {}

    def interrupted(self: LocalCluster, n: int, timeout: float) -> None:
        seen.update(session=self.session, pids=self.pids(), temp=self.temp)
        raise KeyboardInterrupt

    monkeypatch.setattr(LocalCluster, "wait_nodes", interrupted)
    with pytest.raises(KeyboardInterrupt), raycluster.local_cluster():
        pytest.fail("the body ran without the nodes")
    assert len(seen["pids"]) >= 4  # a GCS and two raylets (and their agents) were running
    assert raycluster.session_pids(seen["session"]) == []
    assert not Path(seen["temp"]).exists()
