"""A real two-node Ray cluster on this machine, as `ray start` makes one (bench perf ray, tests).

A head (``ray start --head``) and a second node joined to it (``ray start --address``): two
raylets on this machine, each with one CPU, its own ports and the object store kept small.
:func:`local_cluster` starts them, waits until both nodes are alive and yields the address
and the cluster's session; on the way out (also on an error or a KeyboardInterrupt) it stops
every process it started.

The processes are stopped by their session id (both ``ray start`` run in one new session,
which their daemons and workers inherit), not with ``ray stop``, which stops every Ray process
on the machine, another user's included.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from estimators.errors import PushbenchError

from .common import processes

__all__ = [
    "ClusterError", "LocalCluster", "local_cluster", "ray_cli", "session_pids", "unavailable",
]  # fmt: skip

#: Object store of each node [bytes]: the trials pass small dicts, the default is most of RAM.
OBJECT_STORE = 80_000_000
#: Ports of a node: its six services, then its workers' (at most 12 workers per node).
PORTS = 18


class ClusterError(PushbenchError):
    """The local cluster could not be started (the message holds the end of ``ray start``'s log)."""


def unavailable() -> str | None:
    """Why no local cluster can be started here (Ray or its command missing), or None."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return "Ray is not installed (pip install 'pushbench[ray]')"
    if ray_cli() is None:
        return "the ray command is not installed next to this Python"
    return None


def ray_cli() -> str | None:
    """The ``ray`` command of this Python's environment (else the one on ``PATH``), or None."""
    here = Path(sys.executable).with_name("ray")
    return str(here) if here.exists() else shutil.which("ray")


def free_ports(n: int) -> list[int]:
    """``n`` distinct TCP ports free on this machine now (held open together while picked)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind(("", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def session_pids(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``, this process left out."""
    me = os.getpid()
    return [pid for pid, p in processes().items()
            if p.session == sid and p.state != "Z" and pid != me]  # fmt: skip


def stop_session(sid: int) -> None:
    """Stop every process of session ``sid``: SIGTERM, then SIGKILL what is left."""
    for sig, wait in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
        for pid in session_pids(sid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        end = time.monotonic() + wait
        while time.monotonic() < end and session_pids(sid):
            time.sleep(0.2)
        if not session_pids(sid):
            return


class LocalCluster:
    """What :func:`local_cluster` yields: the head's address and the cluster's session.

    Attributes:
        address: The head's ``host:port`` (for ``ray.init`` or ``run_jobs(address=...)``).
        session: Id of the session every process of the cluster runs in (None before start).
    """

    def __init__(self, cli: str) -> None:
        self.cli = cli
        self.temp = tempfile.mkdtemp(prefix="pbray", dir="/tmp")  # short: socket paths
        self.session: int | None = None
        self.env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
        self.env.pop("RAY_ADDRESS", None)
        self.ports = free_ports(2 + 2 * PORTS)  # all at once: no port picked twice
        self.address = f"127.0.0.1:{self.ports[0]}"

    def _command(self, args: list[str], ports: list[int]) -> list[str]:
        nm, om, agent, agent_grpc, metrics, renv = ports[:6]
        workers = ",".join(map(str, ports[6:PORTS]))
        return [self.cli, "start", *args, "--num-cpus=1", "--disable-usage-stats",
                f"--temp-dir={self.temp}", f"--object-store-memory={OBJECT_STORE}",
                f"--node-manager-port={nm}", f"--object-manager-port={om}",
                f"--dashboard-agent-listen-port={agent}",
                f"--dashboard-agent-grpc-port={agent_grpc}", f"--metrics-export-port={metrics}",
                f"--runtime-env-agent-port={renv}", f"--worker-port-list={workers}"]  # fmt: skip

    def start(self, timeout: float = 120.0) -> None:
        """``ray start --head``, then ``ray start --address``, both in one new session.

        One session for the whole cluster, inherited by its daemons and workers: one id to
        stop, and one scheduling autogroup (Linux shares the CPU between sessions first), as
        the local pool's workers, which share their caller's.
        """
        gcs, dashboard, *ports = self.ports
        head = self._command(["--head", f"--port={gcs}", "--include-dashboard=false",
                              f"--dashboard-port={dashboard}"], ports[:PORTS])  # fmt: skip
        node = self._command([f"--address={self.address}"], ports[PORTS:])
        proc = subprocess.Popen(
            ["/bin/sh", "-c", f"{shlex.join(head)} && {shlex.join(node)}"],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.session = proc.pid  # a new session: its id is the pid
        try:
            log, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            log = f"(timed out after {timeout:g} s)"
        if proc.returncode != 0:
            raise ClusterError(f"ray start (head, then a node) failed:\n{log[-3000:]}")

    def wait_nodes(self, n: int, timeout: float) -> None:
        """Wait until ``n`` nodes are alive (each look is a short ``ray.init``).

        Raises:
            ClusterError: fewer after ``timeout`` [s].
        """
        import logging

        import ray

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ray.init(address=self.address, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING)  # fmt: skip
            try:
                alive = [x for x in ray.nodes() if x["Alive"]]
            finally:
                ray.shutdown()
            if len(alive) >= n:
                return
            time.sleep(0.5)
        raise ClusterError(f"the cluster at {self.address} did not show {n} nodes in {timeout:g} s")

    def pids(self) -> list[int]:
        """The cluster's live processes (daemons, workers), this process left out."""
        return [] if self.session is None else session_pids(self.session)

    def stop(self) -> None:
        """Stop every process of the cluster's session and remove its temporary folder."""
        if self.session is not None:
            stop_session(self.session)
        shutil.rmtree(self.temp, ignore_errors=True)


@contextlib.contextmanager
def local_cluster(timeout: float = 60.0) -> Iterator[LocalCluster]:
    """A head and one more node, 1 CPU each, on this machine, stopped on the way out.

    Args:
        timeout: Longest wait for both nodes to show as alive [s] (after ``ray start``).

    Yields:
        The cluster: its ``address`` (``host:port``) and its ``session``.

    Raises:
        ClusterError: Ray or its command is missing, a ``ray start`` failed, or the nodes did
            not show in ``timeout``. Every process started so far is stopped first.
    """
    why = unavailable()
    if why is not None:
        raise ClusterError(f"ray: cannot start a local cluster: {why}")
    cli = ray_cli()
    assert cli is not None
    cluster = LocalCluster(cli)
    try:
        cluster.start()
        cluster.wait_nodes(2, timeout)
        yield cluster
    finally:
        cluster.stop()
