"""Dask workers that share no disk with the driver (issue #25 item 3): an S3-compatible server
on loopback (moto's server mode behind tests/object_store.py's counting proxy), a `dask
scheduler` and two `dask worker` processes each started in its own empty working folder, and
`seatrial run s3://.../archive --out DIR --data-out s3://.../data --scheduler ...` from the
command line. The archive exists only in the bucket when the run starts (its local copy is
moved away after the local reference run), the workers are told no local path (their jobs
carry URLs), and the driver's folder ends with the database alone: the normalized Parquet and
the traces are objects. The tables must equal those of the local run of the same archive.

The credentials reach the workers from their environment (the standard place); the endpoint
and a secret given as --storage-option reach them in the jobs, and the secret must appear in
no output, log, database or summary. Every wait is bounded; the processes are stopped by the
fixture whatever the outcome."""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import archive_with_rejects, assert_same_tables, snapshot

pytest.importorskip("s3fs")
pytest.importorskip("moto")
import object_store as osx  # noqa: E402
from distributed import Client  # noqa: E402

from seatrial.common import storage  # noqa: E402
from seatrial.run import driver  # noqa: E402
from seatrial.run.jobs import RunOptions

WAIT_S = 120.0
N_WORKERS = 2
DROP = ("mtime_ns", "etag", "normalized_mtime_ns")  # a store has no mtime

pytestmark = pytest.mark.slow  # a cluster, a moto server and two runs: ~1 min


def _start(args: list[str], log: Path, cwd: Path, env: dict) -> subprocess.Popen:
    fh = open(log, "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=fh, stderr=subprocess.STDOUT, cwd=cwd,
                            start_new_session=True, env=env)
    proc.log_file = fh
    return proc


def _stop(procs) -> None:
    import signal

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
def world(tmp_path_factory):
    """(proxy, scheduler address, worker folders, logs folder) of a running store and cluster."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("AWS_")}
    env.update(osx.AWS_ENV, PYTHONUNBUFFERED="1")
    old = osx.set_env()
    logs = tmp_path_factory.mktemp("logs")
    homes = [tmp_path_factory.mktemp(f"worker{i}") for i in range(N_WORKERS)]
    port = osx.free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        with osx.s3_server() as proxy:
            sched_home = tmp_path_factory.mktemp("scheduler")
            procs.append(_start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                logs / "scheduler.log", sched_home, env))
            for i, home in enumerate(homes):
                procs.append(_start(["worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                     "--no-dashboard", "--name", f"w{i}", "--local-directory", str(home / "scratch")],
                                    logs / f"worker{i}.log", home, env))
            deadline = time.monotonic() + WAIT_S
            client = None
            while client is None:
                try:
                    client = Client(address, timeout=5)
                except OSError:
                    assert all(p.poll() is None for p in procs) and time.monotonic() < deadline, (
                        (logs / "scheduler.log").read_text()[-2000:])
                    time.sleep(0.5)
            try:
                client.wait_for_workers(N_WORKERS, timeout=WAIT_S)
                cwds = set(client.run(os.getcwd).values())
            finally:
                client.close()
            assert cwds == {str(h) for h in homes}, cwds
            yield proxy, address, homes, logs
    finally:
        _stop(procs)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_workers_without_a_shared_disk_give_the_local_tables(world, tmp_path):
    proxy, address, homes, logs = world
    archive = archive_with_rejects(tmp_path / "archive")
    ref = tmp_path / "ref"
    driver.run(RunOptions(archive=archive, out=ref, executor="serial", traces="all", overlap=False,
                                 report=False))
    reference = snapshot(ref, drop=DROP)
    osx.make_bucket(proxy, "nightly")
    opts = osx.options(proxy)
    assert osx.upload_tree(archive, "s3://nightly/archive", opts) == 16
    archive.rename(tmp_path / "archive-moved-away")  # from now on the archive is in the bucket only

    out = tmp_path / "driver"
    secret = "SECRET-" + secrets.token_hex(8)
    cmd = [sys.executable, "-m", "seatrial", "run", "s3://nightly/archive", "--out", str(out),
           "--data-out", "s3://nightly/data", "--executor", "dask", "--scheduler", address, "--traces", "all",
           "--storage-option", f"endpoint_url={proxy.endpoint}", "--storage-option", "key=testing",
           "--storage-option", f"secret={secret}", "--no-progress", "--no-report"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("AWS_")}  # the driver: the options only
    proxy.reset()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert proxy.counts["PUT object"] == 13 and proxy.counts["GET list"] == 1  # 6 Parquet, 6 traces, the layout
    assert_same_tables(reference, snapshot(out, drop=DROP), rtol=1e-9)
    # the driver's folder holds the database, its copy-free state and the config cache; the
    # Parquet and the traces are objects, and the workers' folders hold no output
    assert sorted(p.name for p in out.iterdir()) == [".store-cache", "fleet.duckdb", "run_summary.json"]
    objs = [i.url for i in storage.list_objects("s3://nightly/data", opts)]
    assert sum(u.endswith(".parquet") for u in objs) == 6 and sum(u.endswith(".rrd") for u in objs) == 6
    for home in homes:
        found = [p for p in home.rglob("*") if p.suffix in (".parquet", ".rrd", ".duckdb", ".nmea", ".log", ".csv")]
        assert not found, found
    # the secret is in no output, log, summary, database or cache file
    places = [r.stdout, r.stderr] + [p.read_bytes().decode("latin-1") for p in out.rglob("*") if p.is_file()]
    places += [p.read_text(errors="replace") for p in logs.glob("*.log")]
    assert not [i for i, text in enumerate(places) if secret in text]

    # a second run over the unchanged bucket: one listing, no object read or written
    proxy.reset()
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "0 ingested" in again.stdout and "16 unchanged" in again.stdout, again.stdout
    assert dict(proxy.counts) == {"GET list": 1}, proxy.counts
    assert_same_tables(reference, snapshot(out, drop=DROP), rtol=1e-9)
