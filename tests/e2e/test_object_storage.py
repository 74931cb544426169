"""Archives and outputs in object storage (issue #25): ``seatrial run s3://bucket/prefix
--data-out s3://bucket/other`` against an S3-compatible server on loopback (moto's server
mode behind the counting, fault-injecting proxy of tests/object_store.py).

The truth is the local run of the same archive (a folder on disk, tests/e2e/test_runner.py's
serial two-phase reference): every table, row by row, must be the same, the store's ETag
and the last-modified times aside. The request counts come from the proxy, which sees every
request the driver and its workers make."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest
from helpers import archive_with_rejects, assert_same_tables, snapshot

pytest.importorskip("s3fs")
pytest.importorskip("moto")

import object_store as osx  # noqa: E402

from seatrial.common import storage  # noqa: E402
from seatrial.run import driver  # noqa: E402
from seatrial.run.jobs import RunOptions, RunSummary
from seatrial.run.scan import scan_archive  # noqa: E402
from seatrial.run.scan_store import scan_store  # noqa: E402

DROP = ("mtime_ns", "etag", "normalized_mtime_ns")  # the store's own metadata: not in a local run
FLOAT_RTOL = 1e-9


@pytest.fixture(scope="module", autouse=True)
def aws_env():
    old = osx.set_env()
    os.environ["SEATRIAL_STORE_ATTEMPTS"] = "3"  # a permanent fault costs ~3 s of backoff, not ~15
    old_attempts, storage.BOTO_MAX_ATTEMPTS = storage.BOTO_MAX_ATTEMPTS, 3
    yield
    storage.BOTO_MAX_ATTEMPTS = old_attempts
    os.environ.pop("SEATRIAL_STORE_ATTEMPTS", None)
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="module")
def s3():
    with osx.s3_server() as proxy:
        yield proxy


@pytest.fixture()
def proxy(s3):
    s3.reset()
    yield s3
    s3.reset()


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    return archive_with_rejects(tmp_path_factory.mktemp("archive"))


@pytest.fixture(scope="module")
def reference(archive, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="all", overlap=False,
                                 report=False))
    return snapshot(out, drop=DROP)


_BUCKETS = iter(range(10_000))


@pytest.fixture()
def bucket(proxy, archive):
    """A new bucket holding the archive under ``archive/``; yields (archive URL, data URL, options)."""
    name = f"fleet{next(_BUCKETS)}"
    osx.make_bucket(proxy, name)
    opts = osx.options(proxy)
    osx.upload_tree(archive, f"s3://{name}/archive", opts)
    proxy.reset()
    return f"s3://{name}/archive", f"s3://{name}/data", opts


def _run(archive_url, out, data_url, opts, **kw):
    kw = {"executor": "serial", "traces": "all", "report": False, **kw}
    return driver.run(RunOptions(archive=archive_url, out=out, data_out=data_url, storage=opts, **kw))


def _same_as_local(reference, out):
    assert_same_tables(reference, snapshot(out, drop=DROP), rtol=FLOAT_RTOL)


# ------------------------------------------------------------------ options and URLs

def test_storage_options_never_show_their_values():
    opts = storage.StorageOptions.parse(["endpoint_url=http://127.0.0.1:9", "secret=s3cr3t-value", "anon=false"])
    assert "s3cr3t" not in repr(opts) and "s3cr3t" not in str(opts) and "secret" in repr(opts)
    assert opts.kwargs()["anon"] is False and opts.kwargs()["secret"] == "s3cr3t-value"
    assert storage.StorageOptions.parse(["region_name=eu-west-1"]).kwargs() == {"client_kwargs": {"region_name": "eu-west-1"}}
    with pytest.raises(ValueError, match="KEY=VALUE") as exc:
        storage.StorageOptions.parse(["secret-without-equals"])
    assert "secret-without-equals" not in str(exc.value)
    with pytest.raises(storage.StorageError, match="credentials never go in the URL"):
        storage.split("s3://AKIA:secret@bucket/prefix")
    assert storage.split("s3://b/a/b/") == ("b", "a/b")
    assert storage.join("s3://b/p/", "x/y") == "s3://b/p/x/y" and storage.join("/tmp/a", "x") == Path("/tmp/a/x")


def test_cli_refuses_a_bad_url_and_storage_options_without_a_url(tmp_path):
    from typer.testing import CliRunner

    from seatrial.cli import app

    r = CliRunner().invoke(app, ["run", "gs://bucket/x", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "s3://" in r.output
    r = CliRunner().invoke(app, ["run", str(tmp_path), "--out", str(tmp_path / "o"), "--storage-option", "key=v"])
    assert r.exit_code == 2 and "s3://" in r.output


# ------------------------------------------------------------------ the scan from a listing

def test_the_store_scan_gives_the_folder_scan(archive, bucket, proxy):
    """One listing and the config objects give the same entries as the folder (roles, trial
    ids, config hashes, reasons); a second scan with the config cache reads no object."""
    url, _, opts = bucket

    def key(e):
        return (e.rel, e.role, e.vessel_id, e.trial_id, e.config_hash, e.reject, e.vessel, e.meta, e.meta_error)

    local = [key(e) for e in scan_archive(archive)]
    cache = archive.parent / "scan-cache"
    assert [key(e) for e in scan_store(url, opts, cache)] == local
    assert proxy.counts["GET list"] == 1 and proxy.counts["GET object"] == 8  # 2 vessel.toml + 6 sidecars
    proxy.reset()
    entries = scan_store(url, opts, cache)
    assert [key(e) for e in entries] == local
    assert dict(proxy.counts) == {"GET list": 1}, proxy.counts
    sizes = {e.rel: e.info.st_size for e in entries}
    assert sizes == {e.rel: e.path.stat().st_size for e in scan_archive(archive)}
    assert all(e.info.etag for e in entries)


# ------------------------------------------------------------------ runs

def test_a_run_from_the_store_gives_the_local_tables_and_a_rerun_reads_nothing(reference, bucket, proxy, tmp_path):
    url, data, opts = bucket
    out = tmp_path / "out"
    s = _run(url, out, data, opts)
    assert (s.ingested, s.rejected) == (6, 2)
    _same_as_local(reference, out)
    assert not (out / "normalized").exists() and not (out / "traces").exists()  # all in the store
    objs = {i.url[len(data) + 1:] for i in storage.list_objects(data, opts)}
    assert {"traces/seatrial.rbl", "normalized/vessel_id=ship0/trial_id=ship0_zz10_s.parquet"} <= objs
    assert len([o for o in objs if o.endswith(".parquet")]) == 6 and len([o for o in objs if o.endswith(".rrd")]) == 6
    # the no-op rerun: one listing, no object read, nothing written
    proxy.reset()
    s = _run(url, out, data, opts)
    assert (s.ingested, s.rejected, s.unchanged) == (0, 0, 16)
    assert dict(proxy.counts) == {"GET list": 1}, proxy.counts
    _same_as_local(reference, out)
    # one object changed: only it is read from the archive
    fs_url = f"{url}/ship1/ship1_zz10_s.nmea"
    raw = storage.read_bytes(fs_url, opts)
    storage.put_bytes(fs_url, raw.replace(b"\n", b"\r\n"), opts)  # same data, other bytes
    proxy.reset()
    s = _run(url, out, data, opts)
    assert s.ingested == 1
    archive_gets = {p for (m, p), n in proxy.paths.items() if m == "GET" and "/archive/" in p}
    assert archive_gets == {"/" + fs_url[len("s3://"):]}, archive_gets


def test_an_object_reuploaded_with_the_same_bytes_is_not_read(bucket, proxy, tmp_path):
    """Same size and ETag (the digest of the content), a new last-modified: unchanged, from
    the listing alone."""
    url, data, opts = bucket
    out = tmp_path / "out"
    _run(url, out, data, opts, traces="none", gaps=False)
    obj = f"{url}/ship0/ship0_ck.csv"
    storage.put_bytes(obj, storage.read_bytes(obj, opts), opts)
    proxy.reset()
    s = _run(url, out, data, opts, traces="none", gaps=False)
    assert s.unchanged == 16 and s.ingested == 0
    assert proxy.counts["GET object"] == 0 and proxy.counts["PUT object"] == 0


def _ledger(out, path):
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        cur = con.execute("SELECT * FROM files WHERE path = ?", [path])
        return dict(zip([d[0] for d in cur.description], cur.fetchone()))
    finally:
        con.close()


def test_an_object_overwritten_between_listing_and_read_is_read_in_its_new_version(bucket, proxy, tmp_path):
    """The GET is pinned to the listed ETag: the store answers 412, the worker reads the new
    version whole, and the ledger row is that version's (sha256, size, ETag)."""
    url, data, opts = bucket
    key = "ship0/ship0_zz10_s.nmea"
    obj = f"{url}/{key}"
    new = storage.read_bytes(obj, opts).replace(b"\n", b"\r\n")
    path = "/" + obj[len("s3://"):]
    proxy.reset()
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "GET" and p == path,
                                  lambda: storage.put_bytes(obj, new, opts)))
    out = tmp_path / "out"
    s = _run(url, out, data, opts, traces="none")
    assert s.ingested == 6
    row = _ledger(out, key)
    assert row["status"] == "ingested"
    assert row["sha256"] == hashlib.sha256(new).hexdigest() and row["size_bytes"] == len(new)
    assert row["etag"] == storage.head(obj, opts).etag
    assert proxy.paths[("GET", path)] == 2  # the 412 and the new version


def test_an_object_that_keeps_changing_is_rejected_and_read_again_next_run(bucket, proxy, tmp_path):
    url, data, opts = bucket
    key = "ship0/ship0_zz20_p.log"
    obj = f"{url}/{key}"
    raw = storage.read_bytes(obj, opts)
    path = "/" + obj[len("s3://"):]
    flip = {"n": 0}

    def overwrite():
        flip["n"] += 1
        storage.put_bytes(obj, raw + b"\n" * flip["n"], opts)

    proxy.faults.append(osx.Fault(lambda m, p, q: m == "GET" and p == path, overwrite, times=None))
    out = tmp_path / "out"
    s = _run(url, out, data, opts, traces="none")
    row = _ledger(out, key)
    assert row["status"] == "rejected" and row["reason"].startswith(f"io_error: {key}: the object changed")
    assert s.ingested == 5
    proxy.faults.clear()
    s = _run(url, out, data, opts, traces="none")
    assert s.ingested == 1 and _ledger(out, key)["status"] == "ingested"


def test_an_object_deleted_after_the_listing_is_a_ledger_row_with_its_reason(bucket, proxy, tmp_path):
    url, data, opts = bucket
    key = "ship1/ship1_ck.csv"
    obj = f"{url}/{key}"
    path = "/" + obj[len("s3://"):]
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "GET" and p == path, lambda: storage.delete(obj, opts)))
    out = tmp_path / "out"
    s = _run(url, out, data, opts, traces="none")
    assert s.ingested == 5
    row = _ledger(out, key)
    assert row["status"] == "rejected"
    assert row["reason"] == f"io_error: {key}: the object is gone from the store (listed, then not found)"
    s = _run(url, out, data, opts, traces="none")  # gone from the listing too: missing
    assert s.missing == 1 and _ledger(out, key)["status"] == "missing"


# ------------------------------------------------------------------ faults of the network

def _is_get_object(m, p, q):
    return m == "GET" and "list-type" not in q and p.count("/") > 2


def test_throttling_errors_and_dropped_connections_are_retried(reference, bucket, proxy, tmp_path):
    """503 SlowDown, 500, a connection closed with no answer, a body cut halfway, on the
    listing, the reads and the writes: the run's tables are the local run's."""
    url, data, opts = bucket
    F = osx.Fault
    proxy.faults += [
        F(lambda m, p, q: "list-type" in q, "503"),
        F(lambda m, p, q: "list-type" in q, "drop"),
        F(lambda m, p, q: m == "GET" and p.endswith(".toml"), "500", times=2),
        F(lambda m, p, q: _is_get_object(m, p, q) and p.endswith(".nmea"), "cut", times=2),
        F(lambda m, p, q: _is_get_object(m, p, q) and p.endswith(".log"), "drop", times=2),
        F(lambda m, p, q: _is_get_object(m, p, q) and p.endswith(".csv"), "503", times=2),
        F(lambda m, p, q: m == "PUT" and p.endswith(".parquet"), "cut_put", times=2),
        F(lambda m, p, q: m == "PUT" and p.endswith(".rrd"), "500", times=2),
        F(lambda m, p, q: m == "GET" and p.endswith(".parquet"), "cut", times=2),
    ]
    out = tmp_path / "out"
    s = _run(url, out, data, opts)
    assert all(f.fired == (f.times or f.fired) for f in proxy.faults), [(f.action, f.fired) for f in proxy.faults]
    assert (s.ingested, s.rejected) == (6, 2)
    _same_as_local(reference, out)


def test_a_read_cut_halfway_resumes_and_returns_the_whole_object(bucket, proxy):
    url, _, opts = bucket
    obj = f"{url}/ship0/ship0_zz10_s.nmea"
    whole = storage.read_bytes(obj, opts)
    etag = storage.head(obj, opts).etag
    proxy.reset()
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "GET", "cut", times=2))
    r = storage.read_pinned(obj, etag, opts)
    assert r.data == whole and r.sha256 == hashlib.sha256(whole).hexdigest() and r.info.etag == etag
    assert proxy.counts["GET object"] == 3


def test_a_permanent_fault_is_bounded_and_rejects_that_file_only(bucket, proxy, tmp_path):
    url, data, opts = bucket
    key = "ship0/ship0_zz10_s.nmea"
    path = "/" + f"{url}/{key}"[len("s3://"):]
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "GET" and p == path, "500", times=None))
    out = tmp_path / "out"
    s = _run(url, out, data, opts, traces="none")
    assert s.ingested == 5
    row = _ledger(out, key)
    assert row["status"] == "rejected" and row["reason"].startswith(f"io_error: {key}: cannot be read from the store")
    assert proxy.paths[("GET", path)] == storage.BOTO_MAX_ATTEMPTS  # bounded: botocore's attempts, once
    proxy.faults.clear()  # the store is back: the next run reads it (an io_error is retried every run)
    assert _run(url, out, data, opts, traces="none").ingested == 1


def test_a_put_cut_halfway_stores_no_object(bucket, proxy):
    """A writer killed in the middle of a PUT (its connection closed halfway through the
    body) leaves no object at the key, not a partial one; the retry stores it whole."""
    _, data, opts = bucket
    obj = f"{data}/normalized/vessel_id=x/trial_id=y.parquet"
    payload = os.urandom(300_000)
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "PUT", "cut_put", times=None))
    with pytest.raises(OSError):
        storage.put_bytes(obj, payload, opts)
    proxy.faults.clear()
    assert not storage.exists(obj, opts)
    proxy.faults.append(osx.Fault(lambda m, p, q: m == "PUT", "cut_put", times=1))
    storage.put_bytes(obj, payload, opts)
    assert storage.read_bytes(obj, opts) == payload


@pytest.mark.slow  # two runs of the CLI with a local pool: about a minute on a loaded machine
@pytest.mark.parametrize("point", ["vessels:1"])
def test_a_run_killed_while_writing_objects_is_completed_by_a_rerun(reference, bucket, tmp_path, point):
    """SIGKILL of the driver after its first commit of trial (or vessel) results, while the
    workers write objects: the rerun completes the work and gives the local tables."""
    url, data, opts = bucket
    out = tmp_path / "out"
    endpoint = dict(opts.items)["endpoint_url"]
    cmd = [sys.executable, "-m", "seatrial", "run", url, "--out", str(out), "--data-out", data,
           "--storage-option", f"endpoint_url={endpoint}", "--executor", "local", "--workers", "2",
           "--traces", "all", "--no-report", "--no-progress", "-q"]
    env = dict(os.environ, **osx.AWS_ENV, SEATRIAL_TEST_KILL_AT=point)
    killed = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert killed.returncode == -9, killed.stderr[-2000:]
    env.pop("SEATRIAL_TEST_KILL_AT")
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    _same_as_local(reference, out)


def test_local_runs_keep_no_etag(archive, tmp_path):
    out = tmp_path / "out"
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", report=False))
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        assert con.execute("SELECT count(*) FROM files WHERE etag IS NOT NULL").fetchone()[0] == 0
    finally:
        con.close()


def test_the_job_carries_no_local_path_of_the_driver(bucket, tmp_path):
    """What crosses to a worker names the store, never the driver's folders."""
    url, data, opts = bucket
    out = tmp_path / "out"
    entries = driver._scan(url, out, RunOptions(archive=url, out=out, storage=opts))
    from seatrial.store import db

    out.mkdir(exist_ok=True)
    with db.open_for_writing(out / db.DB_NAME) as con:
        diff = driver._diff_with_ledger(con, entries, out, RunSummary(archive=url, out=str(out)),
                                        data_out=data, options=opts)
    assert diff.jobs
    for j in diff.jobs:
        assert j.path.startswith(url + "/") and j.out_dir == data and j.storage == opts
        assert str(tmp_path) not in repr(dataclasses.asdict(j))
