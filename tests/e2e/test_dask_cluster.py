"""`seatrial run --executor dask --scheduler tcp://...` against a cluster started apart from the
run (issue #14 item 3): a `dask scheduler` and two `dask worker --nthreads 1` processes on
loopback, on free ports, as an operator would start them; the run's tables must equal those
of the serial two-phase run (tests/e2e/test_runner.py's reference) on the same archive.

The processes are started in their own sessions and stopped (SIGTERM, then SIGKILL) by the
fixture, whatever the test's outcome. Every wait is bounded (polling, never an assertion on
time)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from distributed import Client
from helpers import archive_with_rejects, assert_same_tables, snapshot

from seatrial.run import driver
from seatrial.run.jobs import RunOptions

FLOAT_RTOL = 1e-9  # as tests/e2e/test_runner.py: floats may differ at round-off across processes
WAIT_S = 120.0     # upper bound of the waits for the cluster to come up and to stop
N_WORKERS = 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    fh = open(log, "w")  # noqa: SIM115 - closed with the process below
    proc = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=fh, stderr=subprocess.STDOUT,
                            start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    proc.log_file = fh
    return proc


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to each process group (a worker's nanny and its worker process), then SIGKILL
    to what is left after WAIT_S / 4."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + WAIT_S / 4
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=WAIT_S / 4)
        p.log_file.close()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(scheduler address, [processes]) of a running scheduler with N_WORKERS registered."""
    logs = tmp_path_factory.mktemp("dask-logs")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                    logs / "scheduler.log")]
    try:
        for i in range(N_WORKERS):
            procs.append(_start(["worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                 "--no-dashboard", "--name", f"w{i}"], logs / f"worker{i}.log"))
        deadline = time.monotonic() + WAIT_S
        client = None
        while client is None:  # the scheduler may not listen yet
            try:
                client = Client(address, timeout=5)
            except OSError:
                dead = [p.args for p in procs if p.poll() is not None]
                assert not dead and time.monotonic() < deadline, (
                    f"the scheduler did not come up: {dead}; {(logs / 'scheduler.log').read_text()[-2000:]}")
                time.sleep(0.5)
        try:
            client.wait_for_workers(N_WORKERS, timeout=WAIT_S)
            assert sum(client.nthreads().values()) == N_WORKERS
        finally:
            client.close()
        yield address, procs
    finally:
        _stop(procs)


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    return archive_with_rejects(tmp_path_factory.mktemp("archive"))


@pytest.fixture(scope="module")
def reference(archive, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="all", overlap=False,
                                 report=False))
    return snapshot(out)


@pytest.mark.slow
def test_a_run_on_a_separately_started_cluster_gives_the_same_tables(cluster, archive, reference, tmp_path):
    address, procs = cluster
    out = tmp_path / "out"
    # --workers 1 on purpose: the run takes its task slots from the cluster (2 worker threads)
    proc = subprocess.run([sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out),
                           "--executor", "dask", "--scheduler", address, "--workers", "1", "--traces", "all",
                           "--no-progress", "--no-report", "-q"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_same_tables(reference, snapshot(out), rtol=FLOAT_RTOL)
    assert all(p.poll() is None for p in procs), "the run stopped the cluster it did not start"
    # a rerun over the unchanged archive is a no-op on the same cluster
    again = subprocess.run([sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out),
                            "--executor", "dask", "--scheduler", address, "--no-progress", "--no-report", "-q"],
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "0 ingested" in again.stdout and "0 rejected" in again.stdout, again.stdout
    assert_same_tables(reference, snapshot(out), rtol=FLOAT_RTOL)


def test_executor_slots_come_from_the_cluster(cluster):
    """A cluster started elsewhere decides how many tasks run at once, not --workers."""
    from seatrial.run.executor import executor_slots, make_executor

    address, _ = cluster
    with make_executor("dask", workers=7, scheduler=address) as ex:
        assert executor_slots(ex, 7) == N_WORKERS


def _worker_settings() -> dict:
    """What a worker process runs with: its environment and the Dask settings of
    seatrial.run.executor.LOCAL_CLUSTER_CONFIG (run in the worker)."""
    import dask

    return {"MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "profile": dask.config.get("distributed.worker.profile.enabled"),
            "tick": dask.config.get("distributed.admin.tick.interval"),
            "stealing": dask.config.get("distributed.scheduler.work-stealing")}


def test_the_local_cluster_runs_with_the_run_configuration():
    """The LocalCluster a run starts (no --scheduler) is configured for batch work
    (seatrial.run.executor.LOCAL_CLUSTER_CONFIG, measured in ARCHITECTURE.md "Executors and
    scale"): its workers are spawned without the nanny's MALLOC_TRIM_THRESHOLD_=65536 (which
    made glibc return and re-fault every large array: 190-260 k minor page faults per worker
    on 200 trials instead of 50 k), with
    the statistical profiler off and a 500 ms event-loop tick; Dask's own pre-spawn defaults
    that we keep (one BLAS thread) are still there; the client fetches results straight from
    the workers. The configuration is the run's only: outside it, Dask's defaults stand."""
    import dask

    from seatrial.run.executor import make_executor

    with make_executor("dask", workers=1) as ex:
        got = ex.submit(_worker_settings).result(timeout=WAIT_S)
        client = ex._client
        assert client.direct_to_workers is True
    assert got == {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1", "profile": False,
                   "tick": "500ms", "stealing": False}, got
    assert dask.config.get("distributed.worker.profile.enabled") is True  # Dask's default again
    assert dask.config.get("distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_") == 65536
