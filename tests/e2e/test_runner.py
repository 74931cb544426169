"""The driver (issue #7, and the ledger of issue #2): incremental, idempotent,
crash-safe runs, one run at a time, the same tables on local and Dask executors."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import archive_with_rejects, assert_same_tables, small_archive, snapshot

from seatrial.common.errors import RunLockedError
from seatrial.run import driver, writes
from seatrial.run.executor import SerialExecutor
from seatrial.run.jobs import RunOptions, RunSummary
from seatrial.run.lock import RunLock
from seatrial.run.worker import process_vessel
from seatrial.store import db

# Across processes the same code on the same input can differ in the last bits:
# numpy's SIMD summation depends on array alignment in memory. Rows, keys, texts
# and integers must be identical; floats may differ at round-off level only.
FLOAT_RTOL = 1e-9


def _run(archive, out, **kw):
    kw.setdefault("traces", "all")
    return driver.run(RunOptions(archive=archive, out=out, **kw))


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    return archive_with_rejects(tmp_path_factory.mktemp("archive"))


@pytest.fixture(scope="module")
def reference(archive, tmp_path_factory):
    """The serial run with the two phases one after the other (every trial batch written, in
    its own transaction, before the first vessel job): the tables the overlapped local and
    Dask runs, which write several finished batches together, must give."""
    out = tmp_path_factory.mktemp("ref")
    summary = _run(archive, out, executor="serial", overlap=False, flush_batches=1)
    return out, summary, snapshot(out)


def _all_files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def test_every_input_file_is_in_the_ledger(archive, reference):
    out, summary, snap = reference
    files = snap["files"]
    assert set(files["path"]) == _all_files(archive)
    assert set(files["status"]) <= {"ingested", "rejected"}
    rejected = files.set_index("path")["reason"]
    assert rejected["README.md"].startswith("unknown_vessel")
    assert pd.notna(rejected["ship0/notes.xyz"])
    trials = snap["trials"]
    assert sorted(trials["trial_id"]) == sorted(
        ["ship0_zz10_s", "ship0_zz20_p", "ship0_ck", "ship1_zz10_s", "ship1_zz20_p", "ship1_ck"])
    # every zigzag has the three K/T estimates
    kt = snap["kt_estimates"]
    assert len(kt) == 4 * 3
    # the ledger's sha256 of every file is hashlib's of its bytes (trial logs are hashed by
    # their worker, the other files by the driver)
    for path, sha in zip(files["path"], files["sha256"]):
        assert sha == hashlib.sha256((archive / path).read_bytes()).hexdigest(), path


def test_second_run_is_a_noop(archive, reference, tmp_path):
    out = tmp_path / "out"
    _run(archive, out, executor="serial")
    first = snapshot(out)
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*.parquet")}
    s2 = _run(archive, out, executor="serial")
    assert s2.unchanged == s2.files_seen and s2.ingested == 0 and s2.rejected == 0
    assert_same_tables(first, snapshot(out))
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.parquet")} == mtimes


def test_changed_added_and_removed_files(archive, tmp_path):
    arch = tmp_path / "arch"
    shutil.copytree(archive, arch)
    out = tmp_path / "out"
    _run(arch, out, executor="serial", gaps=False)
    before = snapshot(out)
    # change one trial's content (another seed), remove one, add one
    small_archive(tmp_path / "other", n_vessels=1, seed=99)
    shutil.copy(tmp_path / "other" / "ship0" / "ship0_zz10_s.nmea", arch / "ship0" / "ship0_zz10_s.nmea")
    os.remove(arch / "ship1" / "ship1_ck.csv")
    shutil.copy(tmp_path / "other" / "ship0" / "ship0_zz20_p.log", arch / "ship1" / "ship1_extra.log")
    s = _run(arch, out, executor="serial", gaps=False)
    assert s.ingested == 2 and s.missing == 1
    after = snapshot(out)
    files = after["files"].set_index("path")
    assert files.loc["ship1/ship1_ck.csv", "status"] == "missing"
    trials = after["trials"].set_index("trial_id")
    assert not trials.loc["ship1_ck", "in_archive"]  # results kept, marked missing
    assert "ship1_extra" in trials.index
    k_old = before["kt_estimates"].set_index(["trial_id", "method"]).loc[("ship0_zz10_s", "output_error"), "K"]
    k_new = after["kt_estimates"].set_index(["trial_id", "method"]).loc[("ship0_zz10_s", "output_error"), "K"]
    assert k_old != k_new  # re-identified from the new content


def test_a_second_concurrent_run_stops_at_once(tmp_path):
    out = tmp_path / "out"
    with RunLock(out):
        with pytest.raises(RunLockedError, match="another seatrial run"):  # raises, never waits
            RunLock(out).acquire()


def test_a_stale_lock_of_a_killed_run_is_recovered(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()  # a pid that is certainly dead now
    (out / ".seatrial.lock").write_text(f'{{"pid": {proc.pid}, "host": "{os.uname().nodename}", "started": 0}}')
    lock = RunLock(out).acquire()
    assert lock.recovered_stale
    lock.release()
    assert not (out / ".seatrial.lock").exists()


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_tables(archive, reference, tmp_path):
    """`seatrial run -q --executor dask` (a LocalCluster of 2 workers) gives the two-phase
    reference's tables, and -q keeps distributed's start-up chatter off stderr."""
    out_ref, _, snap_ref = reference
    out = tmp_path / "dask"
    proc = subprocess.run([sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out), "--executor",
                           "dask", "--workers", "2", "--traces", "all", "--no-progress", "--no-report", "-q"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Scheduler at" not in proc.stderr and "distributed" not in proc.stderr, proc.stderr[-3000:]
    assert_same_tables(snap_ref, snapshot(out), rtol=FLOAT_RTOL)


def test_local_process_pool_gives_the_same_tables(archive, reference, tmp_path):
    """Overlapped (vessel jobs start while trial batches run, one trial per batch) against the
    two-phase serial reference: every table equal."""
    out_ref, _, snap_ref = reference
    out = tmp_path / "local"
    _run(archive, out, executor="local", workers=2, batch_size=1)
    assert_same_tables(snap_ref, snapshot(out), rtol=FLOAT_RTOL)


class _RecordingExecutor(SerialExecutor):
    """The serial executor that records what was submitted, in order: ("trials", vessel ids
    of the batch) or ("vessel", vessel id)."""

    def __init__(self):
        self.log = []
        self.other = []  # what else ran on the executor after the phases (the traces' layout file)

    def submit(self, fn, /, *args, **kwargs):
        if fn in (process_vessel, driver.process_vessel_checked):
            self.log.append(("vessel", args[0].vessel.id))
        elif fn is driver.process_trial_batch:
            self.log.append(("trials", tuple(sorted({j.vessel_id for j in args[0]}))))
        else:
            self.other.append(fn.__name__)
        return super().submit(fn, *args, **kwargs)


def _recorded_run(archive, out, monkeypatch, **kw):
    rec = _RecordingExecutor()

    @contextlib.contextmanager
    def recording(kind, workers=None, scheduler=None):
        yield rec

    monkeypatch.setattr(driver, "make_executor", recording)
    summary = _run(archive, out, executor="serial", batch_size=1, report=False, **kw)
    return rec.log, summary


def test_a_vessel_job_starts_once_its_trials_are_written_not_after_the_fleet(archive, reference, tmp_path,
                                                                            monkeypatch):
    """Issue #14 item 1: ship0's vessel job is submitted right after ship0's last trial batch,
    before any batch of ship1 (the two-phase order would submit it after all six); no vessel
    job before its own last trial batch; the tables equal the two-phase reference's."""
    log, summary = _recorded_run(archive, tmp_path / "out", monkeypatch)
    assert [k for k in log if k[0] == "vessel"] == [("vessel", "ship0"), ("vessel", "ship1")]
    for kind, v in log:
        if kind == "vessel":
            before = log[:log.index((kind, v))]
            after = log[log.index((kind, v)):]
            assert sum(1 for k, vs in before if k == "trials" and v in vs) == 3, log  # zz10, zz20, ck
            assert not any(k == "trials" and v in vs for k, vs in after), log
    assert log.index(("vessel", "ship0")) < max(i for i, (k, vs) in enumerate(log) if vs == ("ship1",))
    assert summary.vessels_analysed == ["ship0", "ship1"]
    assert_same_tables(reference[2], snapshot(tmp_path / "out"), rtol=FLOAT_RTOL)


def test_without_overlap_every_trial_batch_goes_first(archive, tmp_path, monkeypatch):
    log, _ = _recorded_run(archive, tmp_path / "out", monkeypatch, overlap=False)
    kinds = [k for k, _ in log]
    assert kinds == ["trials"] * 6 + ["vessel"] * 2


def _record_writes(monkeypatch) -> list:
    """Each writes.write_results call as (trial results, [vessel ids of the vessel results])."""
    calls = []
    write = writes.write_results

    def recording(con, trial_results, vessel_results, *a, **kw):
        calls.append((len(trial_results), [r.vessel_id for r in vessel_results]))
        return write(con, trial_results, vessel_results, *a, **kw)

    monkeypatch.setattr(driver, "write_results", recording)
    return calls


def test_finished_results_are_written_together(archive, reference, tmp_path, monkeypatch):
    """Finished batches wait in the driver's buffer and are written in one transaction
    (writes.ResultBuffer): with flush_batches=4 and no time limit, the six one-trial
    batches of the serial run (two in flight at a time) are written as 4 (ship0's three and
    ship1's first: ship0's vessel job is then due), then 2 with ship0's vessel result (no
    task is left to submit), then ship1's vessel result: three transactions
    instead of eight, the reference's tables. With flush_batches=1 the results are written
    as soon as they are collected."""
    calls = _record_writes(monkeypatch)
    _run(archive, tmp_path / "grouped", executor="serial", batch_size=1, flush_batches=4, flush_s=1e9)
    assert calls == [(4, []), (2, ["ship0"]), (0, ["ship1"])], calls
    assert_same_tables(reference[2], snapshot(tmp_path / "grouped"), rtol=FLOAT_RTOL)
    calls.clear()
    _run(archive, tmp_path / "single", executor="serial", batch_size=1, flush_batches=1, flush_s=1e9)
    # what finished together (the serial executor's two tasks in flight) is written at once
    assert calls == [(2, []), (2, []), (1, ["ship0"]), (1, []), (0, ["ship1"])], calls
    assert_same_tables(reference[2], snapshot(tmp_path / "single"), rtol=FLOAT_RTOL)


class _LazyFuture(Future):
    """A task that runs when ``_fifo_wait`` collects it, or when its result is asked for."""

    def __init__(self, fn, args, kwargs):
        super().__init__()
        self.task = (fn, args, kwargs)

    def run(self):
        if not self.done():
            fn, args, kwargs = self.task
            self.set_result(fn(*args, **kwargs))

    def result(self, timeout=None):
        self.run()
        return super().result(timeout)


class _LazyExecutor(SerialExecutor):
    """A deterministic stand-in for a pool whose tasks are still running while the driver
    waits: a task runs only when ``_fifo_wait`` collects it, oldest first."""

    def submit(self, fn, /, *args, **kwargs):
        return _LazyFuture(fn, args, kwargs)


def _fifo_wait(futures, timeout=None, return_when=None):
    """concurrent.futures.wait for _LazyExecutor: runs the oldest pending task, returns it."""
    fut = futures[0]  # the driver's dict keeps submit order, and collected tasks leave it
    fut.run()
    return {fut}, set(futures[1:])


def test_results_are_written_once_nothing_is_left_to_submit(archive, reference, tmp_path, monkeypatch):
    """writes.ResultBuffer: once no task is queued, a finished result is written at once,
    without waiting for the trial batches still in flight: only a write can make a vessel
    job due, and a worker that finishes finds nothing else to do (waiting for the last
    batches had left the workers idle at the end of the trial phase: the last vessel result
    came 2.7 s after the last trial batch of 1000 trials, against 0.7 s). Six one-trial
    batches, two tasks in flight, each finishing in submit order: the first four are
    written together (flush_batches=4; ship0's vessel job becomes due), then ship1's fifth
    batch (its sixth is queued) waits; once the sixth is submitted nothing is queued, and
    ship0's vessel result is written with the fifth while the sixth is still running."""
    from seatrial.run import executor

    calls = _record_writes(monkeypatch)
    monkeypatch.setattr(driver, "wait", _fifo_wait)
    monkeypatch.setattr(executor, "SerialExecutor", _LazyExecutor)
    _run(archive, tmp_path / "lazy", executor="serial", batch_size=1, flush_batches=4, flush_s=1e9,
         report=False)  # the report draws its figures in the executor, waiting for them itself
    assert calls == [(4, []), (1, ["ship0"]), (1, []), (0, ["ship1"])], calls
    assert_same_tables(reference[2], snapshot(tmp_path / "lazy"), rtol=FLOAT_RTOL)


def test_schema_version_newer_than_the_code_is_refused(tmp_path):
    path = tmp_path / "fleet.duckdb"
    con = db.open_database(path)
    con.execute("UPDATE schema_meta SET value = '999' WHERE key = 'version'")
    con.close()
    with pytest.raises(db.DatabaseError, match="newer than this seatrial"):
        db.open_database(path)


@pytest.mark.slow
def test_noop_rerun_over_1000_files_reads_no_file(tmp_path, monkeypatch):
    """Issue #7: an unchanged archive of 1000 files is a no-op: no file content is hashed or read
    and no worker pool is started (decided by the ledger's size, mtime and config hash alone).
    The wall time of that no-op is a benchmark figure (bench), not a test assertion."""
    from helpers import VESSEL

    from seatrial.physics.zigzag import LinearNomoto
    from seatrial.sim.rawwriters import write_canonical_csv, write_sidecar, write_vessel_toml
    from seatrial.sim.simulate import simulate_zigzag_record

    rec = simulate_zigzag_record(LinearNomoto(0.08, 40.0), 10, 10, rate_hz=0.5, n_executes=3,
                                 rng=np.random.default_rng(0))
    arch = tmp_path / "arch"
    n_vessels, per_vessel = 10, 50  # 10 vessel.toml + 490 trials + 500 sidecars = 1000 files
    for v in range(n_vessels):
        vid = f"v{v:02d}"
        write_vessel_toml(arch / vid / "vessel.toml", dict(VESSEL, id=vid))
        for k in range(per_vessel - 1):
            write_canonical_csv(arch / vid / f"{vid}-t{k:03d}.csv", rec)
            write_sidecar(arch / vid / f"{vid}-t{k:03d}.toml", {"kind": "zigzag", "rudder_deg": 10.0})
        (arch / vid / "notes.toml").write_text("orphan = true\n")
    assert sum(1 for p in arch.rglob("*") if p.is_file()) == 1000
    out = tmp_path / "out"
    first = _run(arch, out, executor="local", workers=2, traces="none", gaps=False)
    assert first.ingested == 490
    hashed = []
    monkeypatch.setattr(driver, "_sha256", lambda p: hashed.append(p) or "never")

    def no_pool(*a, **k):
        raise AssertionError("a no-op run started a worker pool")

    monkeypatch.setattr(driver, "make_executor", no_pool)
    second = _run(arch, out, executor="local", workers=2, traces="none", gaps=False, report=False)
    assert second.unchanged == 1000 and second.ingested == 0 and second.rejected == 0
    assert hashed == []


def test_schema_version_older_without_migration_stops_with_advice(tmp_path):
    path = tmp_path / "fleet.duckdb"
    con = db.open_database(path)
    con.execute("UPDATE schema_meta SET value = '0' WHERE key = 'version'")
    con.close()
    with pytest.raises(db.DatabaseError, match="no migration .* move the output folder aside"):
        db.open_database(path)


def test_trial_results_cross_back_as_rows_only(archive, tmp_path):
    """What a trial batch sends back to the driver: the rows of worker.process_trials, without
    the detection objects the driver never reads (a third of the pickled bytes of a result)."""
    import pickle

    from seatrial.run.scan import scan_archive
    from seatrial.run.worker import process_trials

    con = db.open_database(tmp_path / "fleet.duckdb")
    try:
        diff = driver._diff_with_ledger(con, scan_archive(archive), tmp_path, RunSummary(archive="", out=""))
    finally:
        con.close()
    jobs = [j for j in diff.jobs if j.trial_id.endswith("_s")]  # the 10/10 zigzags
    full, rows = process_trials([driver._hash_job(j) for j in jobs]), driver.process_trial_batch(jobs)
    assert all(r.detection is not None for r in full)
    assert all(r.detection is None for r in rows)
    # the batch adds the stamp that pins each normalized Parquet (issue #26): its sha256, size, mtime
    stamp = ("normalized_sha256", "normalized_size", "normalized_mtime_ns", "normalized_problem")
    assert all(r.trial_row["normalized_sha256"] and r.trial_row["normalized_size"] > 0 for r in rows)
    unstamped = lambda row: {k: v for k, v in row.items() if k not in stamp}  # noqa: E731
    same = lambda rs: pickle.dumps([(r.file_row, unstamped(r.trial_row), r.tables) for r in rs])  # noqa: E731 - NaN-safe
    assert same(rows) == same(full)
    assert len(pickle.dumps(rows)) < len(pickle.dumps(full))


def test_new_trial_logs_are_hashed_by_their_worker_not_by_the_ledger_diff(archive, tmp_path, monkeypatch):
    """Issue #14 item 1 (the driver's own time): the ledger diff of a new archive reads no
    trial log (their sha256 is left to the worker that ingests them); a trial batch fills it
    in, equal to hashlib's; a trial log that cannot be read is rejected as before."""
    from seatrial.run.scan import scan_archive

    hashed = []
    real = driver._sha256
    monkeypatch.setattr(driver, "_sha256", lambda p: hashed.append(str(p)) or real(p))
    con = db.open_database(tmp_path / "fleet.duckdb")
    try:
        diff = driver._diff_with_ledger(con, scan_archive(archive), tmp_path, RunSummary(archive="", out=""))
    finally:
        con.close()
    assert len(diff.jobs) == 6 and all(j.file_row["sha256"] is None for j in diff.jobs)
    assert not set(hashed) & {j.path for j in diff.jobs}
    assert hashed  # the other files (vessel.toml, sidecars, rejects) are still hashed by the driver
    jobs = [j for j in diff.jobs if j.trial_id.endswith("_s")]
    for r in driver.process_trial_batch(jobs):
        assert r.file_row["sha256"] == hashlib.sha256((archive / r.file_row["path"]).read_bytes()).hexdigest()
    gone = dataclasses.replace(jobs[0], path=str(tmp_path / "vanished.nmea"))
    (res,) = driver.process_trial_batch([gone])
    assert res.file_row["status"] == "rejected" and res.file_row["sha256"] == ""
    assert res.file_row["reason"].startswith(f"io_error: {gone.rel_path}: no such file")


def test_local_workers_run_with_one_blas_thread(monkeypatch):
    """One process per core: each local worker (and the fork server they inherit their environment
    from) must see one BLAS thread, or the gap fits of two workers fight over the cores (measured
    on 200 fleet trials: gaps 13.6 worker-s with the pool started outside the setting, 6.4 inside).
    The driver's own environment is left as it was."""
    from seatrial.run import executor

    for k in executor.BLAS_THREAD_VARS:
        monkeypatch.delenv(k, raising=False)
    with executor.make_executor(executor.LOCAL, 2) as ex:
        seen = {k: [ex.submit(os.getenv, k).result() for _ in range(4)] for k in executor.BLAS_THREAD_VARS}
    assert all(v == ["1"] * 4 for v in seen.values()), seen
    assert not any(k in os.environ for k in executor.BLAS_THREAD_VARS)


def test_the_driver_does_not_load_the_parsers():
    """The driver scans, writes and reports; the parsers (and numba/LLVM of the compiled NMEA kernel,
    ~160 MB: driver peak 432 MB at 200 trials with them, 284 MB without) belong in the workers."""
    code = ("import sys, seatrial.cli, seatrial.run.driver, seatrial.run.scan, seatrial.report.html; "
            "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('seatrial.ingest')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2])))
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.slow
def test_a_run_keeps_the_heavy_libraries_in_its_workers(tmp_path):
    """Issue #14 item 4 (memory flat with the fleet; the driver was the largest process at 5000
    trials): in a whole run with traces and the report, the driver never loads numba (the
    parsers), rerun (the traces and their layout file, written on a worker) or matplotlib (the
    report's figures, drawn on the workers into the figure cache and only read by the page)."""
    archive = tmp_path / "archive"
    shutil.copytree(Path(__file__).resolve().parents[2] / "sample_trials" / "cargo-a", archive / "cargo-a")
    out = tmp_path / "out"
    code = ("import sys\nfrom seatrial import cli\n"
            "try:\n    cli.main()\nexcept SystemExit as e:\n    rc = e.code\n"
            "print('MODULES', sorted(m for m in ('numba', 'rerun', 'matplotlib') if m in sys.modules), rc)\n")
    proc = subprocess.run([sys.executable, "-c", code, "run", str(archive), "--out", str(out), "--executor", "local",
                           "--workers", "2", "--traces", "all", "--no-progress", "-q"],
                          capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2])))
    assert "MODULES [] 0" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (out / "traces" / "seatrial.rbl").is_file() and list((out / "traces").rglob("*.rrd"))
    assert (out / "report" / "index.html").is_file() and list((out / "report" / ".figures").glob("*.svg"))
