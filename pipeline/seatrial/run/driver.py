"""The driver of ``seatrial run``: scan the archive, diff with the ledger, dispatch work to
an executor, and write every result to DuckDB. See ARCHITECTURE.md "Data flow".

The driver is the single writer of the database: workers (``run.worker``) get plain jobs
and return plain rows (``run.jobs``), the driver writes them. Every write is a
transaction (``store.db.transaction``) that leaves the database in a state the next run
can resume from:

1. ``scan.scan_archive`` lists the archive (reads no trial log, writes nothing);
2. ``_diff_with_ledger`` compares each path with its ``files`` row and decides the trial
   jobs and the other ledger rows (writes only ``files.mtime_ns`` of files whose content
   is unchanged);
3. ``_write_vessels_and_files``: the vessels, the non-trial ledger rows and the files
   gone from the archive, in one transaction;
4. ``_run_phases``: trial batches and vessel jobs through one executor, overlapped:
   finished trial batches and vessel results are written together in one transaction
   (``writes.write_results``; ``writes.ResultBuffer`` decides when: every few batches,
   or sooner), which marks the trials' vessels pending and takes the written vessels off
   ``pending_vessels``; a vessel's job starts once all its trial batches are written;
5. ``_finish``: the traces' blueprint and the views.

A kill at any point keeps the committed transactions; since the database is written as a
copy renamed into place at the end (``db.open_for_writing``), a SIGKILL before the rename
leaves the old database as it was, and the next run redoes the work from the ledger.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import os
import time
import uuid
import warnings
from collections import Counter, defaultdict, deque
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import duckdb

from seatrial.common import storage
from seatrial.common.atomic import sha256_file, write_text_atomic
from seatrial.common.errors import OutputFolderError, OutputWriteError, SeatrialError, as_write_error
from seatrial.common.resources import FORMATS_DIR
from seatrial.report.traces import DEFAULT_TRACE_POLICY, TRACE_NONE
from seatrial.run.executor import LOCAL, SERIAL, LocalPool, executor_slots, make_executor
from seatrial.run.jobs import RunOptions, RunSummary, TrialJob, TrialResult, VesselJob, VesselResult, VesselTrial
from seatrial.run.lock import RunLock
from seatrial.run.outcome import (
    EXIT_FATAL,
    EXIT_INTERRUPTED,
    RunInterrupted,
    kill_hook,
    kill_point,
    record_run,
    run_exit_code,
    sigterm_raises,
    utc_now,
    worker_point,
)
from seatrial.run.scan import ArchiveEntry, ArchiveError, bytes_or_empty, io_reason, scan_archive
from seatrial.run.worker import process_trials, process_vessel
from seatrial.run.writes import ResultBuffer, delete_trials, delete_vessel_results, trial_owners, write_results
from seatrial.store import db
from seatrial.store.db import DB_NAME, transaction
from seatrial.vessel import Vessel

__all__ = ["SUMMARY_NAME", "WorkerLostError", "check_output_folder", "data_out_of", "normalized_problem",
           "process_trial_batch", "process_vessel_checked", "remove_partial_files", "run", "run_archive", "run_gaps",
           "write_table"]

log = logging.getLogger(__name__)

SUMMARY_NAME = "run_summary.json"  # OUT/run_summary.json: the last run's RunSummary as JSON


def data_out_of(opts: RunOptions) -> Path | str:
    """The run's data output: ``opts.data_out`` (a URL string or a Path), else ``opts.out``
    (a str exactly when it is a URL)."""
    if opts.data_out is None:
        return Path(opts.out)
    return opts.data_out.rstrip("/") if storage.is_url(opts.data_out) else Path(opts.data_out)


def _remote(opts: RunOptions) -> bool:
    return storage.is_url(opts.archive) or storage.is_url(opts.data_out)


def _scan(archive: Path | str, out: Path, opts: RunOptions) -> list[ArchiveEntry]:
    """The archive's entries: a folder's (``scan.scan_archive``) or a store's listing
    (``scan_store.scan_store``, with the config cache in ``OUT/.store-cache``)."""
    if storage.is_url(archive):
        from seatrial.run.scan_store import CACHE_DIR, scan_store

        return scan_store(archive, opts.storage, out / CACHE_DIR, opts.formats)
    return scan_archive(Path(archive), opts.formats)


# --------------------------------------------------------------------------- run

def run_archive(archive: str | os.PathLike, out: str | os.PathLike, **options) -> RunSummary:
    """``seatrial.run_pipeline(archive, out, ...)`` and the callable ``seatrial.run``: the
    options of :class:`~seatrial.run.jobs.RunOptions` by keyword, then :func:`run`. An
    ``s3://`` archive stays a URL (a ``Path`` would fold its ``//``)."""
    src: Path | str = str(archive) if storage.is_url(str(archive)) else Path(archive)
    return run(RunOptions(archive=src, out=Path(out), **options))


def run(opts: RunOptions) -> RunSummary:
    """One nightly run. Idempotent: an unchanged archive is a no-op.

    Reads the archive (never writes it); writes, under the run lock ``OUT/.seatrial.lock``,
    ``OUT/fleet.duckdb`` (through ``db.open_for_writing``: a copy renamed into place, so
    open readers keep working), ``OUT/normalized/``, ``OUT/traces/``, the fleet report
    and ``OUT/run_summary.json`` (after the lock is released). Every run that got the
    lock is recorded in the ``runs`` table with its exit code (``run_exit_code``), a
    failed one too. SIGTERM becomes ``RunInterrupted``: the pool is shut down, the
    committed batches are kept, the lock released (exit 143). A missing archive raises
    ``ArchiveError`` before anything is written."""
    t_start = time.perf_counter()
    archive: Path | str = opts.archive.rstrip("/") if storage.is_url(opts.archive) else Path(opts.archive)
    out = Path(opts.out)
    summary = RunSummary(archive=str(archive), out=str(out), run_id=uuid.uuid4().hex,
                         started_at=utc_now())
    opts = dataclasses.replace(opts, progress=kill_hook(opts.progress))
    with sigterm_raises() as term:
        if isinstance(archive, Path):  # a folder, not a URL
            check_output_folder(archive, out)
        entries = _scan(archive, out, opts)
        summary.files_seen = len(entries)
        log.info("run %s: %s -> %s, %d files", summary.run_id, archive, out, len(entries),
                 extra={"run_id": summary.run_id, "files": len(entries)})
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise as_write_error(exc, out) or exc from None
        with RunLock(out) as lock:
            summary.stale_lock_recovered = lock.recovered_stale
            kill_point("locked")
            with db.open_for_writing(out / DB_NAME, fresh=opts.rebuild) as con:
                kill_point("opened")
                from seatrial.report import run_digest

                before = run_digest.snapshot(con)
                checks: list | None = None
                try:
                    _run_locked(con, entries, archive, out, opts, summary)
                    kill_point("analysed")
                    checks = _check_and_count(con, opts, summary)
                    _digest(con, before, summary)
                except BaseException as exc:
                    failure = _run_failure(exc, term.received, out)
                    summary.exit_code = EXIT_INTERRUPTED if isinstance(failure, RunInterrupted) else EXIT_FATAL
                    summary.error = (str(failure) if isinstance(failure, SeatrialError)
                                     else "interrupted by SIGINT (Ctrl-C)" if isinstance(failure, KeyboardInterrupt)
                                     else f"internal error: {type(failure).__name__}")
                    record_run(con, summary, after_error=True)
                    if failure is exc:
                        raise
                    raise failure from exc
                record_run(con, summary)
            kill_point("replaced")
            if opts.report:
                t_report = time.perf_counter()
                summary.report_path = _write_fleet_report(out, summary, checks)
                summary.timings["report"] = time.perf_counter() - t_report
    summary.timings["total"] = time.perf_counter() - t_start
    log.info("run %s done: %d ingested, %d rejected, %d unchanged, %d missing, exit %d (%.1f s)",
             summary.run_id, summary.ingested, summary.rejected, summary.unchanged, summary.missing,
             summary.exit_code, summary.timings["total"],
             extra={"run_id": summary.run_id, "ingested": summary.ingested, "rejected": summary.rejected,
                    "unchanged": summary.unchanged, "missing": summary.missing,
                    "exit_code": summary.exit_code, "seconds": round(summary.timings["total"], 3)})
    kill_point("reported")
    write_text_atomic(out / SUMMARY_NAME, json.dumps(summary.to_json(), indent=1, default=str))
    return summary


def check_output_folder(archive: Path, out: Path) -> None:
    """Refuse an output folder the run cannot use, before anything is read or written:
    ``OutputFolderError`` (a usage error, exit 2) for ``out`` inside the archive (or the archive
    itself: the next run would scan the outputs as trial files and ledger them rejected) and
    for an existing file; ``OutputWriteError`` (exit 1) for a folder that cannot be created or
    written (read-only, no permission), naming the path and the cause."""
    archive_r, out_r = Path(archive).resolve(), Path(out).resolve()
    if out_r == archive_r or archive_r in out_r.parents:
        raise OutputFolderError(f"--out {out}: the output folder is inside the archive {archive}; the next run "
                                f"would read its outputs as trial files. Give a folder outside the archive")
    if out_r.exists() and not out_r.is_dir():
        raise OutputFolderError(f"--out {out}: is a file, not a folder; give a folder (it is created when missing)")
    probe = out_r if out_r.exists() else next((p for p in out_r.parents if p.exists()), None)
    if probe is not None and probe.is_dir() and not os.access(probe, os.W_OK | os.X_OK):
        read_only = bool(os.statvfs(probe).f_flag & os.ST_RDONLY)
        cause = "Read-only file system (EROFS)" if read_only else "Permission denied (EACCES)"
        raise OutputWriteError(f"--out {out}: cannot write: {probe} is not writable: {cause}")


def _run_failure(exc: BaseException, sigterm: bool, out: Path) -> BaseException:
    """What a run that raised ``exc`` failed of: SIGTERM (``RunInterrupted``), a failed write
    (an ``OutputWriteError`` naming the output and the cause: ``db.open_for_writing`` then
    keeps the previous database), or ``exc`` itself."""
    if isinstance(exc, RunInterrupted):
        return exc
    if sigterm:
        return RunInterrupted(str(exc) if isinstance(exc, RunInterrupted) else
                              "stopped by SIGTERM: workers shut down, the batches written so far are kept; "
                              "the next run goes on from there")
    if isinstance(exc, duckdb.Error) and ("Corrupt" in str(exc) or "checksum" in str(exc)):
        return db.DatabaseError(f"{Path(out) / DB_NAME}: the database is damaged ({str(exc).splitlines()[0]})"
                                f"{db.recovery_hint(Path(out) / DB_NAME)}")
    return as_write_error(exc, Path(out) / DB_NAME) or exc


def _check_and_count(con, opts: RunOptions, summary: RunSummary) -> list:
    """Run the data checks of sql/checks/ and count the files rejected in the ledger; sets
    the run's exit code and returns the checks' results (the fleet report shows them, without
    running them again: 1.2 s on a 1000-trial fleet; no check reads the runs table, the one
    table written after them). Reads only."""
    from seatrial.store.checks import run_checks

    db.sandbox(con)  # the checks read only the database, as `seatrial check` does
    results = run_checks(con)
    summary.failed_checks = [(c.name, c.n_rows, c.description) for c in results if not c.passed]
    summary.rejected_in_ledger = con.execute("SELECT count(*) FROM files WHERE status = 'rejected'").fetchone()[0]
    summary.exit_code = run_exit_code(summary, opts.strict)
    return results


def _digest(con, before, summary: RunSummary) -> None:
    """``summary.digest``: what the run changed (``report.run_digest.digest``), read from the
    run's connection. A digest that cannot be made is a warning, never a failed run."""
    from seatrial.report import run_digest

    try:
        summary.digest = run_digest.digest(con, before, summary)
    except Exception as exc:  # noqa: BLE001 - the summary must not fail the nightly run
        summary.warnings.append(f"run summary not made: {type(exc).__name__}: {exc}")


def _write_fleet_report(out: Path, summary: RunSummary, check_results: list | None = None) -> str | None:
    """Write OUT/report/index.html from the database just put in place (under the lock, after
    the write connection is closed: DuckDB refuses a read-only connection in the process while
    a read-write one is open). A report that cannot be written is a warning, never a failed run."""
    try:
        from seatrial.report import html as fleet_report

        return str(fleet_report.write_report(out, check_results))
    except OutputWriteError:  # a full disk fails the run like any other write
        raise
    except Exception as exc:  # noqa: BLE001 - the report must not fail the nightly run
        err = as_write_error(exc, out / "report")
        if err is not None:
            raise err from exc
        summary.warnings.append(f"fleet report not written: {type(exc).__name__}: {exc}")
        return None


def _draw_report_figures(con, out: Path, ex: Executor, summary: RunSummary) -> None:
    """The fleet report's figures drawn on the run's workers, into the report's figure cache,
    while the executor is still up (``report.html.draw_figures``); the page, written once the
    database is in place, takes each figure whose inputs it finds unchanged. A failure here
    is a warning: the page then draws its figures itself."""
    t = time.perf_counter()
    try:
        from seatrial.report import html as fleet_report

        fleet_report.draw_figures(con, out, ex)
    except Exception as exc:  # noqa: BLE001 - the report must not fail the nightly run
        summary.warnings.append(f"report figures not drawn on the workers: {type(exc).__name__}: {exc}")
    summary.timings["report_figures"] = time.perf_counter() - t


def remove_partial_files(out: Path) -> int:
    """Delete temporary files a killed run left behind (``.<name>.tmp*`` / ``.<name>...tmp``)
    under normalized/, traces/ and report/ (its figure cache). Only called under the run lock,
    so no live writer owns them. (The database copy ``.fleet.duckdb.tmp`` of a killed run is
    deleted by ``db.open_for_writing`` before it makes the new copy.)"""
    n = 0
    for sub in ("normalized", "traces", "report"):
        for p in (Path(out) / sub).rglob(".*"):
            if p.is_file() and ".tmp" in p.name:
                p.unlink(missing_ok=True)
                n += 1
    return n


def _run_locked(con, entries: list[ArchiveEntry], archive: Path | str, out: Path, opts: RunOptions,
                summary: RunSummary) -> None:
    """Everything a run does with the database open and the lock held, in order (see the
    module docstring). Returns without starting a pool when nothing changed and no vessel
    is pending (the no-op rerun)."""
    remove_partial_files(out)
    data_out = data_out_of(opts)
    if isinstance(data_out, Path) and data_out != out:  # a folder, not a URL
        remove_partial_files(data_out)
    diff = _diff_with_ledger(con, entries, out, summary, opts.max_log_bytes, data_out=data_out,
                             options=opts.storage if _remote(opts) else None)
    _write_vessels_and_files(con, entries, archive, diff, summary)
    pending = _pending_vessels(con)
    if not diff.jobs and not pending:
        db.apply_views(con)
        return
    kind = _executor_kind(opts.executor, len(diff.jobs), len(pending))
    with make_executor(kind, opts.workers, opts.scheduler) as ex:
        workers = executor_slots(ex, opts.workers)
        # the driver's writes and reads are small statements: DuckDB's own threads would only
        # compete with the workers for the cores (measured 0.27 vs 0.30 s for a 200-trial
        # fleet's writes), and each holds its own buffers
        con.execute("SET threads = 1")
        try:
            _run_phases(con, ex, diff, out, opts, summary, workers, pending)
            _finish(con, out, opts, ex)
            if opts.report:
                _draw_report_figures(con, out, ex, summary)
        finally:
            con.execute("RESET threads")


# --------------------------------------------------------------------------- step 2: diff with the ledger

@dataclass
class _LedgerDiff:
    """What the ledger diff decided: the vessels of the archive (by id), the trial jobs to
    run, the ledger rows of the other files (vessel.toml, sidecars, rejects), the files
    whose trial key changed (path -> its old (vessel_id, trial_id)) and the ledger paths
    gone from the archive."""

    vessels: dict[str, Vessel] = field(default_factory=dict)
    jobs: list[TrialJob] = field(default_factory=list)
    meta_rows: list[dict] = field(default_factory=list)
    stale: dict[str, tuple[str, str]] = field(default_factory=dict)
    gone: list[str] = field(default_factory=list)

    @property
    def changed(self) -> set[tuple[str, str]]:
        """The (vessel_id, trial_id) pairs re-analysed by this run."""
        return {(j.vessel_id, j.trial_id) for j in self.jobs}


def _prior_files(con) -> dict[str, dict]:
    """The ledger (``files``) by path."""
    cur = con.execute("SELECT path, sha256, size_bytes, mtime_ns, config_hash, status, reason, role, "
                      "trial_id, vessel_id, etag FROM files")
    cols = [d[0] for d in cur.description]
    return {r[0]: dict(zip(cols, r)) for r in cur.fetchall()}


def _stored_normalized(con) -> dict[str, tuple]:
    """Source path -> (normalized_path, sha256, size, mtime_ns, problem) of every trials row."""
    return {r[0]: r[1:] for r in con.execute(
        "SELECT path, normalized_path, normalized_sha256, normalized_size, normalized_mtime_ns, normalized_problem "
        "FROM trials").fetchall()}


def _rebuild_reason(row: tuple | None, data_out) -> str | None:
    """Why the stored normalized Parquet of an unchanged trial log must be rebuilt: the vessel
    phase found it damaged (``normalized_problem``), or it is missing or its content changed
    since it was written (``normalized_problem``: hashed only when its size or mtime changed).
    A row without a recorded hash (an older seatrial, or a Parquet written to object storage,
    whose upload the store checks by its Content-MD5) is trusted until it is next written."""
    if row is None or storage.is_url(data_out):
        return None
    rel, sha, size, mtime_ns, problem = row
    return problem or normalized_problem(Path(data_out) / rel, sha, size, mtime_ns)


_sha256 = sha256_file  # one name in this module, so a test can count the driver's hashing


def _sha256_object(e: ArchiveEntry, options: storage.StorageOptions | None, pinned: bool = True) -> str:
    """The sha256 of an object of the store, streamed and pinned to the ETag of its listing
    (``ObjectChanged`` when it was overwritten since; ``pinned=False``: its current version).
    A vessel.toml's or a sidecar's bytes were read by the scan: their hash is their config hash."""
    if e.role in ("vessel_config", "sidecar") and pinned:
        return e.config_hash
    assert e.info is not None  # an object of a store (its entry has the listing)
    return storage.sha256_pinned(str(e.path), e.info.etag if pinned else None, options)


def _store_reason(exc: OSError) -> str:
    """The ledger reason's tail for an object that cannot be read (after the retries)."""
    if isinstance(exc, FileNotFoundError):
        return "the object is gone from the store (listed, then not found)"
    if isinstance(exc, PermissionError):
        return "access denied by the store"
    return f"cannot be read from the store ({type(exc).__name__}: {exc})"


def _same_key(p: dict | None, e: ArchiveEntry) -> bool:
    """Whether the ledger row ``p`` describes ``e`` under the same role, trial key and config
    hash (then only the content can have changed). A file that could not be read is
    retried on every run."""
    return (p is not None and p["status"] != "missing" and p["role"] == e.role
            and p["vessel_id"] == e.vessel_id and p["trial_id"] == e.trial_id
            and p["config_hash"] == e.config_hash
            and not (p["status"] == "rejected" and (p["reason"] or "").startswith("io_error"))
            # the scan rejects it now (a sidecar whose log is gone): not what the ledger says
            and not (e.reject and p["status"] != "rejected")
            and not (e.role == "sidecar" and not e.reject and p["status"] == "rejected"))  # its log is back


def _diff_with_ledger(con, entries: list[ArchiveEntry], out: Path, summary: RunSummary,
                      max_log_bytes: int | None = None, *, data_out=None,
                      options: storage.StorageOptions | None = None) -> _LedgerDiff:
    """Compare every scanned path with its ledger row.

    A file whose (size, mtime_ns) and key are those of the ledger is unchanged and not read;
    otherwise its sha256 is computed, and an equal hash is still unchanged (only its
    ``files.mtime_ns`` is updated, one autocommitted UPDATE each: a kill leaves a correct
    mtime). An object of a store (``e.info``, its listing) is unchanged when its size and ETag
    are the ledger's (the ETag is a digest of its content: no read, the last-modified time
    updated when it moved); otherwise it is hashed streaming, pinned to the listed ETag. Anything
    else becomes a ``TrialJob`` (trial logs; ``out_dir`` is ``data_out``, default ``out``) or a
    ledger row (other files, rejected or ingested). Counts go to ``summary``. Reads ``files``
    and the files' bytes; writes nothing else."""
    data_out = out if data_out is None else data_out
    prior = _prior_files(con)
    stored = _stored_normalized(con)
    diff = _LedgerDiff()
    claimed = {(e.vessel_id, e.trial_id) for e in entries if e.trial_id is not None}
    for e in entries:
        p = prior.get(e.rel)
        if e.vessel is not None:
            diff.vessels[e.vessel.id] = e.vessel
        st: storage.ObjectInfo | os.stat_result | None
        try:  # e.path is a Path when e.info is None (a local archive)
            st = e.info if e.info is not None else (Path(e.path).lstat() if e.unread else Path(e.path).stat())
        except OSError as exc:  # vanished or unreachable since the scan
            st, e.unread = None, True
            e.reject = e.reject or f"io_error: {e.rel}: {io_reason(exc)}"
        etag = getattr(st, "etag", None)  # an object's listing (None for a local file)
        same_key = _same_key(p, e)
        kept = p if same_key else None  # the ledger row of the same key (None: a new or re-keyed file)
        if (p is not None and p["trial_id"] is not None and p["status"] != "missing"
                and (p["vessel_id"], p["trial_id"]) != (e.vessel_id, e.trial_id)
                and (p["vessel_id"], p["trial_id"]) not in claimed):
            diff.stale[e.rel] = (p["vessel_id"], p["trial_id"])
        rebuild = _rebuild_reason(stored.get(e.rel), data_out) if e.role == "trial" and same_key else None
        if rebuild:  # its source is unchanged, its normalized Parquet is not: rebuilt from the source
            summary.warnings.append(f"{e.vessel_id}: {e.trial_id}: {rebuild}; rebuilt from its source {e.rel}")
        if (kept is not None and not rebuild and st is not None and kept["size_bytes"] == st.st_size
                and kept["mtime_ns"] == st.st_mtime_ns):
            summary.unchanged += 1
            summary.count(e.vessel_id)["unchanged"] += 1
            continue
        if kept is not None and etag and st is not None and kept["etag"] == etag and kept["size_bytes"] == st.st_size:
            summary.unchanged += 1  # the same object content (its ETag), uploaded again
            summary.count(e.vessel_id)["unchanged"] += 1
            con.execute("UPDATE files SET mtime_ns = ? WHERE path = ?", [st.st_mtime_ns, e.rel])
            continue
        sha = ""  # '' = the content was not read (not a regular file, or unreadable)
        # a trial log with no ledger row of its key needs no hash to be decided: its worker
        # hashes it (in parallel, beside the ingest that reads it anyway; process_trial_batch)
        in_worker = e.role == "trial" and not same_key and not e.unread
        if not e.unread and not in_worker:
            try:
                sha = _sha256(e.path) if e.info is None else _sha256_object(e, options)
            except storage.ObjectChanged:  # overwritten since the listing: a trial's worker reads it
                in_worker = e.role == "trial"
                sha = "" if in_worker else _sha256_object(e, options, pinned=False)
            except OSError as exc:  # e.g. mode 000: this file is rejected, the run goes on
                e.reject = e.reject or f"io_error: {e.rel}: {io_reason(exc) if e.info is None else _store_reason(exc)}"
        base = {"path": e.rel, "vessel_id": e.vessel_id, "trial_id": e.trial_id, "role": e.role,
                "sha256": None if in_worker else sha, "size_bytes": st.st_size if st else 0,
                "mtime_ns": st.st_mtime_ns if st else 0, "config_hash": e.config_hash, "etag": etag}
        if kept is not None and not rebuild and sha and st is not None and kept["sha256"] == sha:
            summary.unchanged += 1
            summary.count(e.vessel_id)["unchanged"] += 1
            con.execute("UPDATE files SET mtime_ns = ?, etag = ? WHERE path = ?", [st.st_mtime_ns, etag, e.rel])
            continue
        if e.role == "trial":
            assert e.vessel_id is not None and e.trial_id is not None  # the scan sets both for a trial log
            diff.jobs.append(TrialJob(path=str(e.path), rel_path=e.rel, vessel_id=e.vessel_id,
                                      trial_id=e.trial_id, vessel=e.vessel, vessel_error=e.vessel_error,
                                      meta=e.meta, meta_error=e.meta_error, out_dir=str(data_out),
                                      formats_dir=e.formats_dir or str(FORMATS_DIR), file_row=base,
                                      reject=e.reject, max_log_bytes=max_log_bytes, storage=options))
        else:
            # a sidecar's content is part of its trial's config hash: a changed
            # sidecar re-runs its trial through the trial's own entry
            reason = e.reject or (e.vessel_error if e.role == "vessel_config" else None)
            diff.meta_rows.append(dict(base, status="rejected" if reason else "ingested", reason=reason))
            summary.count(e.vessel_id)  # every changed file's vessel is listed in the summary
            if reason:
                summary.add_reject(e.vessel_id, e.rel, reason)
    present = {e.rel for e in entries}
    diff.gone = [path for path, p in prior.items() if path not in present and p["status"] != "missing"]
    return diff


# --------------------------------------------------------------------------- step 3: vessels and non-trial files

def _write_vessels_and_files(con, entries: list[ArchiveEntry], archive: Path | str, diff: _LedgerDiff,
                             summary: RunSummary) -> None:
    """One transaction: upsert the ``vessels`` rows and the non-trial ``files`` rows; delete
    the old trial rows of a file that became a non-trial file (its key went stale) and the
    vessel-level results of a vessel whose vessel.toml is now rejected; mark ledger files
    gone from the archive ``missing`` (their results stay, ``trials.in_archive`` false). A
    kill before the COMMIT leaves none of it; the next run redoes it."""
    config = {e.vessel_id: e.config_hash for e in entries if e.role == "vessel_config"}
    with transaction(con):
        db.upsert(con, "vessels", [_vessel_row(v, archive, config.get(v.id)) for v in diff.vessels.values()],
                  ["vessel_id"])
        db.upsert(con, "files", diff.meta_rows, ["path"])
        meta_paths = {r["path"] for r in diff.meta_rows}
        delete_trials(con, [k for path, k in diff.stale.items() if path in meta_paths
                             and trial_owners(con, [k]).get(k, path) == path])
        for r in diff.meta_rows:
            if r["role"] == "vessel_config" and r["status"] == "rejected":
                delete_vessel_results(con, r["vessel_id"])
        if diff.gone:
            con.execute("UPDATE files SET status = 'missing', reason = 'missing_from_archive: the file "
                        "was removed from the archive; its results are kept' WHERE path IN (SELECT unnest(?))",
                        [diff.gone])
            con.execute("UPDATE trials SET in_archive = false WHERE path IN (SELECT unnest(?))", [diff.gone])
            summary.missing = len(diff.gone)


def _vessel_row(v: Vessel, archive: Path | str, config_sha256: str | None = None) -> dict:
    """The ``vessels`` row of ``v``: its particulars, derived speeds and the hash of its vessel.toml
    (of an archive in a store: ``config_sha256``, the scan's hash of the bytes it read)."""
    row = v.to_row()
    row["speed_mps"] = v.speed_mps
    row["l_over_v_s"] = v.l_over_v_s
    row["config_sha256"] = (config_sha256 if storage.is_url(archive) else
                            hashlib.sha256(bytes_or_empty(Path(archive) / v.id / "vessel.toml")).hexdigest())
    return row


def _pending_vessels(con) -> list[str]:
    """The vessels whose vessel-level results are due (``pending_vessels``), in id order."""
    return [r[0] for r in con.execute("SELECT vessel_id FROM pending_vessels ORDER BY vessel_id").fetchall()]


def _executor_kind(requested: str, n_jobs: int, n_pending: int) -> str:
    """The executor to start: a small run does not start processes (serial instead of local)."""
    if requested == LOCAL and n_jobs <= 2 and n_pending <= 1:
        return SERIAL
    return requested


# --------------------------------------------------------------------------- step 4: trial batches

def _batches(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


def _trial_batches(jobs: list[TrialJob], size: int) -> list[list[TrialJob]]:
    """The trial jobs in batches of at most ``size``, a batch never spanning two vessels (the
    jobs come sorted by path, so a vessel's jobs are contiguous): a vessel's job can start as
    soon as its own batches are written, never waiting for a batch that mostly belongs to the
    next vessel."""
    out: list[list[TrialJob]] = []
    for _, group in itertools.groupby(jobs, key=lambda j: j.vessel_id):
        out += _batches(list(group), size)
    return out


def _batch_size(n_jobs: int, workers: int, requested: int | None) -> int:
    """Trials per batch: ``requested``, else about four batches per worker, at most 25 (one
    batch is then a second or two of worker time: small enough to keep both the trial and
    the vessel jobs flowing, large enough that the per-transaction cost of the writes stays
    small)."""
    return requested or max(1, min(25, math.ceil(n_jobs / (workers * 4)) if n_jobs else 1))


def _hash_job(job: TrialJob) -> TrialJob:
    """``job`` with the sha256 of its file in its ledger row, when the ledger diff left it to
    the worker (``None``); a file that cannot be read is rejected as the diff would have
    (``io_error``, sha256 '')."""
    if job.file_row.get("sha256") is not None:
        return job
    try:
        return dataclasses.replace(job, file_row=dict(job.file_row, sha256=_sha256(Path(job.path))))
    except OSError as exc:  # e.g. mode 000: this file is rejected, the batch goes on
        return dataclasses.replace(job, file_row=dict(job.file_row, sha256=""),
                                   reject=job.reject or f"io_error: {job.rel_path}: {io_reason(exc)}")


@contextlib.contextmanager
def _numpy_warnings_logged():
    """NumPy's RuntimeWarnings of a worker's task (a mean of an empty slice, an overflow in a
    cast) go to the debug log (``-vv``), not to the user's stderr: every input problem is a
    coded reason or a warning of the ledger, and these lines named no file."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        yield
    for w in caught:
        if issubclass(w.category, RuntimeWarning):
            log.debug("RuntimeWarning in a worker: %s (%s:%s)", w.message, w.filename, w.lineno)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _fetch_job(job: TrialJob) -> TrialJob:
    """A trial log in object storage read on the worker, once: pinned to the ETag of the
    listing and hashed as it streams (``storage.read_pinned``), so the bytes ingested are one
    version of the object, whole, and the ledger row (sha256, size, ETag, last-modified)
    describes exactly them. An object overwritten since the listing is read again in its new
    version (at most ``storage.CHANGE_RETRIES`` times), then rejected ``io_error`` (retried on
    the next run); a deleted one, or one still failing after the retries, is rejected with
    its reason. The driver's sha256 (an ETag change it checked) is replaced by the read's."""
    if job.reject or job.vessel is None or job.meta_error:  # rejected unread, hashed as a local file is
        if job.file_row.get("sha256") is not None:
            return job
        try:
            sha = storage.sha256_pinned(job.path, job.file_row.get("etag"), job.storage)
        except OSError:
            sha = ""
        return dataclasses.replace(job, file_row=dict(job.file_row, sha256=sha))
    row = dict(job.file_row)
    etag = row.get("etag")
    for _ in range(storage.CHANGE_RETRIES + 1):
        try:
            r = storage.read_pinned(job.path, etag, job.storage)
        except storage.ObjectChanged:
            try:
                etag = storage.head(job.path, job.storage).etag
            except OSError as exc:
                return dataclasses.replace(job, file_row=dict(row, sha256=""),
                                           reject=f"io_error: {job.rel_path}: {_store_reason(exc)}")
            continue
        except OSError as exc:
            return dataclasses.replace(job, file_row=dict(row, sha256=""),
                                       reject=f"io_error: {job.rel_path}: {_store_reason(exc)}")
        if r.info.etag != row.get("etag"):  # a newer version than listed: the row says which
            row.update(etag=r.info.etag, mtime_ns=r.info.st_mtime_ns)
        row.update(sha256=r.sha256, size_bytes=r.info.st_size)
        return dataclasses.replace(job, file_row=row, data=r.data)
    return dataclasses.replace(job, file_row=dict(row, sha256=""),
                               reject=f"io_error: {job.rel_path}: the object changed {storage.CHANGE_RETRIES + 1} "
                                      f"times while it was read; it is read again on the next run")


def _prepare_job(job: TrialJob) -> TrialJob:
    """``_fetch_job`` for an object, ``_hash_job`` for a file; an unexpected failure rejects
    that file only (``internal_error``, as ``worker.process_trials`` does)."""
    try:
        return _fetch_job(job) if storage.is_url(job.path) else _hash_job(job)
    except Exception as exc:  # noqa: BLE001 - one file, never the batch
        log.warning("%s: reading it failed unexpectedly: %s: %s", job.rel_path, type(exc).__name__, exc)
        return dataclasses.replace(job, file_row=dict(job.file_row, sha256=job.file_row.get("sha256") or ""),
                                   reject=f"internal_error: {job.rel_path}: reading it failed unexpectedly")


def process_trial_batch(batch: list[TrialJob]) -> list[TrialResult]:
    """``worker.process_trials`` on a worker, wrapped: the files the ledger diff did not hash
    are hashed here (``_hash_job``: the driver's serial sha256 of every new file was a
    second or two of a 1000-trial run before any worker started), and the results go back
    without the detection objects: the driver writes only rows, so the detections would be
    pickled back and thrown away. A trial log in object storage is read here once, hashed
    as it streams and ingested from those bytes (``_fetch_job``), the next trial's object
    read by a thread while this one is analysed (the request's latency hidden behind the
    work; at most two objects of a batch in memory)."""
    worker_point("trials", [j.rel_path for j in batch])
    with _numpy_warnings_logged():
        if any(storage.is_url(j.path) for j in batch):
            from concurrent.futures import ThreadPoolExecutor

            results: list[TrialResult] = []
            with ThreadPoolExecutor(1, thread_name_prefix="seatrial-prefetch") as pool:
                nxt = pool.submit(_prepare_job, batch[0])
                for i in range(len(batch)):
                    job = nxt.result()
                    if i + 1 < len(batch):
                        nxt = pool.submit(_prepare_job, batch[i + 1])
                    results += process_trials([job])
            for r in results:
                r.drop_detections()
            return results
        results = process_trials([_hash_job(j) for j in batch])
    for r in results:
        r.drop_detections()
        if batch and not storage.is_url(str(batch[0].out_dir)):  # sha256 and size: the worker's, as written
            for row in r.trial_rows:
                row.update(normalized_mtime_ns=(Path(batch[0].out_dir) / row["normalized_path"]).stat().st_mtime_ns,
                           normalized_problem=None)
    return results


def normalized_problem(path: Path, sha256: str | None, size: int | None = None,
                       mtime_ns: int | None = None) -> str | None:
    """Why the normalized Parquet ``path`` is not the file written (missing, or its content
    changed: another sha256), else None; with ``size``/``mtime_ns`` the file is hashed only
    when one of them changed. None too when no hash was recorded (written by an older seatrial)."""
    if not sha256:
        return None
    try:
        st = path.stat()
    except OSError:
        return f"normalized Parquet missing: {path}"
    if size is not None and mtime_ns is not None and (st.st_size, st.st_mtime_ns) == (size, mtime_ns):
        return None
    try:
        if _sha256(path) == sha256:
            return None
    except OSError as exc:
        return f"normalized Parquet unreadable: {path}: {exc.strerror or exc}"
    return f"normalized Parquet damaged or altered since it was written (its sha256 changed): {path}"


def process_vessel_checked(job: VesselJob) -> VesselResult:
    """``worker.process_vessel`` on a worker, with every trial's normalized Parquet checked
    against the hash recorded when it was written first (when the gaps or the traces read
    them): a damaged, altered or missing file is not read; the result lists it
    (``VesselResult.damaged``, then ``trials.normalized_problem`` and the data check
    normalized_files_intact: the vessel's results are incomplete, exit 4) and the next run
    rebuilds the file from its source. Never a silent fit on fewer trials."""
    worker_point("vessels", [job.vessel.id])
    damaged = {}
    if (job.run_gaps or job.trace_policy != TRACE_NONE) and not storage.is_url(job.out_dir):
        for t in job.trials:
            why = normalized_problem(Path(job.out_dir) / t.normalized_path, t.normalized_sha256)
            if why:
                damaged[t.trial_id] = why
    if damaged:
        job = dataclasses.replace(job, trials=tuple(t for t in job.trials if t.trial_id not in damaged))
    with _numpy_warnings_logged():
        res = process_vessel(job)
    res.damaged = damaged
    res.warnings += [f"{t}: {why}; the vessel's results are incomplete (the next run rebuilds it from its source)"
                     for t, why in sorted(damaged.items())]
    return res


def _mark_damaged(con, results: list[VesselResult]) -> None:
    """``trials.normalized_problem`` of the trials whose Parquet a vessel job could not use
    (``process_vessel_checked``), after the vessel's results were committed: the data check
    normalized_files_intact then fails, and the next run's ledger diff rebuilds those trials."""
    rows = [(why, res.vessel_id, t) for res in results for t, why in sorted(res.damaged.items())]
    if rows:
        with transaction(con):
            for why, v, t in rows:
                con.execute("UPDATE trials SET normalized_problem = ? WHERE vessel_id = ? AND trial_id = ?", [why, v, t])


def _remove_dropped_outputs(con, out: Path, results: list[TrialResult]) -> None:
    """After a commit: the normalized Parquet and the trace of every trial of a rejected result
    that no longer has a ``trials`` row (a file replaced by garbage lost its rows in the
    transaction; its old Parquet and trace would have stayed on disk and been read by
    ``seatrial trace``, the report's links and a DuckDB reader of normalized/)."""
    from seatrial.report.traces import trace_path
    from seatrial.run.worker import normalized_rel_path

    pairs = {(r.file_row["vessel_id"], r.file_row["trial_id"]) for r in results
             if r.trial_row is None and r.file_row.get("vessel_id") and r.file_row.get("trial_id")}
    if not pairs:
        return
    kept = set(trial_owners(con, pairs))
    for v, t in sorted(pairs - kept):
        for p in (out / normalized_rel_path(v, t), trace_path(out, v, t)):
            p.unlink(missing_ok=True)


def _run_phases(con, ex: Executor, diff: _LedgerDiff, out: Path, opts: RunOptions, summary: RunSummary,
                workers: int, pending: list[str]) -> None:
    """The trial batches and the vessel jobs through one executor, overlapped (unless
    ``opts.overlap`` is False: then the vessel jobs wait for the last trial batch).

    A vessel's job is due once every trial batch of that vessel is committed (the vessels
    already pending from an earlier run at once): it is built from the database then, so it
    sees exactly the rows a run without overlap would show it. Due vessel jobs are submitted
    before the remaining trial batches; at most two tasks per worker are in flight (the
    driver holds no more results than that, beside the buffer). Finished results wait in a
    ``ResultBuffer`` (at most ``opts.flush_batches`` trial batches, ``opts.flush_s``
    seconds, and never once no task is queued) and are written in one transaction
    (``write_results``: the trial rows mark their vessels pending, a vessel result takes
    its vessel off ``pending_vessels``); a pending vessel whose vessel.toml is now invalid or missing loses
    its vessel-level results and leaves ``pending_vessels`` in one transaction, once its
    trials are re-rejected. A task whose worker died is retried once on a fresh worker
    (``_Phases.retry_lost``). A kill keeps what was committed; the next run redoes the rest
    from the ledger and ``pending_vessels``. Timings: ``trials_phase`` and ``vessels_phase``
    [s] from the start to the last trial / vessel result, ``phases`` the whole.

    The steps, each a method of ``_Phases``: ``submit`` (due vessel jobs first, then trial
    batches, up to the in-flight bound), ``collect`` (wait for finished tasks into the
    buffer), ``flush`` (write the buffer when due, and make vessels due)."""
    phases = _Phases(con, ex, diff, out, opts, summary, workers, pending)
    while phases.busy():
        phases.submit()
        phases.collect()
        if phases.buf.due(queued=phases.queued()):
            phases.flush()
    summary.vessels_analysed.sort()
    summary.narratives = dict(sorted(summary.narratives.items()))
    summary.timings["phases"] = time.perf_counter() - phases.t0


class WorkerLostError(SeatrialError, RuntimeError):
    """A task whose worker died twice (on a fresh worker too): its files are rejected."""


def _worker_died(exc: BaseException) -> bool:
    """Whether ``exc`` says the worker running a task died (a broken local pool; Dask's
    KilledWorker, ``LOCAL_CLUSTER_CONFIG`` allowed-failures)."""
    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ in ("KilledWorker", "CommClosedError")


class _Phases:
    """The state of ``_run_phases``: the queues, the tasks in flight, the result buffer, the
    counts of the vessels' remaining trials."""

    def __init__(self, con, ex: Executor, diff: _LedgerDiff, out: Path, opts: RunOptions, summary: RunSummary,
                 workers: int, pending: list[str]):
        self.con, self.ex, self.diff, self.out, self.opts, self.summary = con, ex, diff, out, opts, summary
        self.t0 = time.perf_counter()
        size = _batch_size(len(diff.jobs), workers, opts.batch_size)
        self.trial_queue = deque(_trial_batches(diff.jobs, size))
        self.remaining = Counter(j.vessel_id for j in diff.jobs)
        to_do = sorted(set(pending) | set(self.remaining))
        self.n_vessel_jobs = sum(1 for v in to_do if v in diff.vessels)
        self.vessel_queue: deque[str] = deque()
        self.changed = diff.changed
        self.done_trials = self.done_vessels = 0
        self.in_flight: dict[Future, tuple[str, object]] = {}  # future -> (kind, the task's argument)
        self.max_in_flight = max(2, workers * 2)
        self.buf = ResultBuffer(opts.flush_batches, opts.flush_s)
        for v in to_do:
            if not self.remaining[v]:
                self.vessel_due(v)

    def busy(self) -> bool:
        return bool(self.trial_queue or self.vessel_queue or self.in_flight or self.buf)

    def queued(self) -> bool:
        return bool(self.trial_queue or self.vessel_queue)

    def vessel_due(self, v: str) -> None:
        if v in self.diff.vessels:
            self.vessel_queue.append(v)
        else:  # no valid vessel.toml: its trials were rejected, its vessel-level results go
            with transaction(self.con):
                delete_vessel_results(self.con, v)
                self.con.execute("DELETE FROM pending_vessels WHERE vessel_id = ?", [v])

    def _task(self, kind: str, arg):
        fn = process_vessel_checked if kind == "vessels" else process_trial_batch
        return self.ex.submit(fn, arg)

    def submit(self) -> None:
        """Due vessel jobs first (built from the database now), then trial batches, while
        fewer than ``max_in_flight`` tasks are in flight."""
        while len(self.in_flight) < self.max_in_flight:
            trials_running = any(k == "trials" for k, _ in self.in_flight.values())
            if self.vessel_queue and (self.opts.overlap or not (self.trial_queue or trials_running)):
                job = _vessel_job(self.con, self.diff.vessels[self.vessel_queue.popleft()], self.out, self.opts,
                                  self.changed)
                self.in_flight[self._task("vessels", job)] = ("vessels", job)
            elif self.trial_queue:
                batch = self.trial_queue.popleft()
                self.in_flight[self._task("trials", batch)] = ("trials", batch)
            else:
                break

    def collect(self) -> None:
        """Wait for the next finished task (no longer than the buffer may wait) and buffer its
        result; the tasks lost with a dead worker are retried (``retry_lost``)."""
        if not self.in_flight:
            return
        lost: list[tuple[str, object, BaseException]] = []
        self.collect_one(lost, timeout=self.buf.wait_s())
        if lost:
            self.retry_lost(lost)

    def collect_one(self, lost: list[tuple[str, object, BaseException]], timeout: float | None = None) -> None:
        """Buffer the results of the next finished tasks; those whose worker died join ``lost``."""
        finished, _ = wait(list(self.in_flight), timeout=timeout, return_when=FIRST_COMPLETED)
        for fut in finished:
            kind, arg = self.in_flight.pop(fut)
            exc = fut.exception()
            if exc is None:
                self.buf.add(kind, fut.result())
            elif _worker_died(exc):
                lost.append((kind, arg, exc))
            else:
                raise exc

    def retry_lost(self, lost: list[tuple[str, object, BaseException]]) -> None:
        """A worker died (killed, out of memory). Every task that died with it may be the
        cause or a bystander (a local pool is broken and fails all its tasks; Dask fails the
        tasks assigned to the dead worker, ``LOCAL_CLUSTER_CONFIG`` allowed-failures 0). The
        tasks still in flight are first waited for (a local pool's are lost with it and
        rebuilt), then each lost task runs again, alone, on a fresh worker: one that kills
        its worker again is the one to blame, not the tasks that shared a worker with it.
        A task lost alone is given up: a trial batch's files are rejected (``worker_died``),
        a vessel stays pending (the next run retries it). Each retry is counted
        (``runs.worker_retries``) and logged."""
        if any(isinstance(exc, BrokenProcessPool) for _, _, exc in lost):
            lost += [(k, a, BrokenProcessPool()) for fut, (k, a) in self.in_flight.items()]
            self.in_flight.clear()
            self._rebuild_pool()
        while self.in_flight:  # Dask: the other workers' tasks finish (or die too) first
            self.collect_one(lost)
        for kind, arg, exc in lost:
            what = _task_name(kind, arg)
            self.summary.worker_retries += 1
            log.warning("a worker died running %s; retried on a fresh worker", what)
            try:
                self.buf.add(kind, self._task(kind, arg).result())
                continue
            except BaseException as again:
                if not _worker_died(again):
                    raise
                if isinstance(again, BrokenProcessPool):
                    self._rebuild_pool()
                exc = again
            self._give_up(kind, arg, f"worker_died: the worker running {what} died twice "
                                     f"(killed, or out of memory): {type(exc).__name__}")

    def _rebuild_pool(self) -> None:
        """A new local pool instead of the one a dead worker broke."""
        assert isinstance(self.ex, LocalPool), "a BrokenProcessPool comes from the local pool only"
        self.ex.rebuild()

    def _give_up(self, kind: str, arg, reason: str) -> None:
        self.summary.warnings.append(reason)  # printed with the run's warnings (render.print_warnings)
        if kind == "trials":
            self.buf.add("trials", [TrialResult(file_row=dict(
                j.file_row, status="rejected", reason=f"{reason} (file {j.rel_path})", lines_total=None,
                lines_bad=None, warnings=None, sha256=j.file_row.get("sha256") or "")) for j in arg])

    def flush(self) -> None:
        """Write the buffer in one transaction; vessels whose last trial batch it held are due."""
        trial_results, vessel_results = self.buf.take()
        write_results(self.con, trial_results, vessel_results, self.summary, self.diff.stale)
        _remove_dropped_outputs(self.con, self.out, trial_results)
        _mark_damaged(self.con, vessel_results)
        now = time.perf_counter() - self.t0
        if trial_results:
            self.done_trials += len(trial_results)
            self.summary.timings["trials_phase"] = now
            if self.opts.progress:
                self.opts.progress("trials", self.done_trials, len(self.diff.jobs))
            for v, n in sorted(Counter(r.file_row["vessel_id"] for r in trial_results).items()):
                self.remaining[v] -= n
                if self.remaining[v] == 0:
                    self.vessel_due(v)
        if vessel_results:
            self.done_vessels += len(vessel_results)
            self.summary.timings["vessels_phase"] = now
            if self.opts.progress:
                self.opts.progress("vessels", self.done_vessels, self.n_vessel_jobs)


def _task_name(kind: str, arg) -> str:
    if kind == "vessels":
        return f"the vessel job of {arg.vessel.id}"
    return f"a batch of {len(arg)} trial(s) ({arg[0].rel_path}{' ...' if len(arg) > 1 else ''})"


# --------------------------------------------------------------------------- step 5: vessel jobs

def _vessel_trials(con, vessel_id: str, changed: set[tuple[str, str]]) -> tuple[VesselTrial, ...]:
    """The stored trials of one vessel still in the archive, in trial-id order, with their
    K/T rows, IMO verdict and warnings (reads ``trials``, ``kt_estimates``,
    ``zigzag_characteristics``, ``turning_tests``)."""
    trials = con.execute("SELECT trial_id, normalized_path, warnings, normalized_sha256 FROM trials "
                         "WHERE vessel_id = ? AND in_archive ORDER BY trial_id", [vessel_id]).fetchall()
    kt = defaultdict(list)
    cur = con.execute("SELECT * FROM kt_estimates WHERE vessel_id = ?", [vessel_id])
    cols = [d[0] for d in cur.description]
    for row in cur.fetchall():
        d = dict(zip(cols, row))
        kt[d["trial_id"]].append(d)
    # a zigzag's overshoot verdict and worst margin [deg], a turning test's §5.3.1 / §5.3.2 (a failed one is
    # traced when flagged)
    imo, margin = {}, {}
    for tid, ok, m in con.execute(
            "SELECT trial_id, imo_pass, least(imo_first_limit_deg - imo_first_overshoot_deg, "
            "coalesce(imo_second_limit_deg - imo_second_overshoot_deg, imo_first_limit_deg - imo_first_overshoot_deg)) "
            "FROM zigzag_characteristics WHERE vessel_id = ? UNION ALL "
            "SELECT trial_id, CASE WHEN imo_pass = FALSE OR imo_initial_turning_pass = FALSE THEN FALSE "
            "ELSE coalesce(imo_pass, imo_initial_turning_pass) END, NULL FROM turning_tests WHERE vessel_id = ?",
            [vessel_id, vessel_id]).fetchall():
        imo[tid], margin[tid] = ok, m
    return tuple(VesselTrial(trial_id=trial_id, normalized_path=rel, kt_rows=tuple(kt.get(trial_id, [])),
                             changed=(vessel_id, trial_id) in changed,
                             imo_pass=imo.get(trial_id) is not False, imo_margin_deg=margin.get(trial_id),
                             warnings=tuple(w for w in (warnings or "").split("; ") if w),
                             normalized_sha256=sha)
                 for trial_id, rel, warnings, sha in trials)


def _vessel_job(con, vessel: Vessel, out: Path, opts: RunOptions,
                changed: Iterable[tuple[str, str]]) -> VesselJob:
    """The vessel-level job of one vessel; ``changed`` holds the (vessel_id, trial_id) pairs
    re-analysed by this run (their traces are rewritten)."""
    return VesselJob(vessel=vessel, out_dir=str(data_out_of(opts)),
                     trials=_vessel_trials(con, vessel.id, set(changed)), trace_policy=opts.traces,
                     run_gaps=opts.gaps, storage=opts.storage if _remote(opts) else None)


# --------------------------------------------------------------------------- step 6: finish

def _finish(con, out: Path, opts: RunOptions, ex: Executor | None = None) -> None:
    """After both phases: the traces' layout file (once per run, when traces were asked
    for and written; on a worker of ``ex`` when given: the workers have the rerun SDK
    loaded, the driver would load it for this alone, +30 MB of its peak) and the views of
    sql/views/ (re)created. Idempotent."""
    data_out = data_out_of(opts)
    if isinstance(data_out, str):  # a URL: the workers wrote the traces there; one of them writes the layout
        if opts.traces != TRACE_NONE:
            from seatrial.report.traces import write_blueprint

            traces_url = storage.join(data_out, "traces")
            if ex is None:
                write_blueprint(traces_url, opts.storage or storage.StorageOptions())
            else:
                ex.submit(write_blueprint, traces_url, opts.storage or storage.StorageOptions()).result()
    elif opts.traces != TRACE_NONE and (data_out / "traces").is_dir():
        from seatrial.report.traces import write_blueprint

        if ex is None:
            write_blueprint(data_out / "traces")
        else:
            ex.submit(write_blueprint, str(data_out / "traces")).result()
    db.apply_views(con)


# --------------------------------------------------------------------------- other writers

def run_gaps(out: Path, vessel: str | None = None, traces: str = DEFAULT_TRACE_POLICY) -> RunSummary:
    """Re-run the vessel-level steps (criterion, model gaps, traces) on stored trials, under
    the run lock, one transaction per vessel (``write_results``). Reads the stored
    ``vessels`` rows and normalized Parquet; the archive is not read."""
    out = Path(out)
    dbp = out / DB_NAME
    if not dbp.exists():
        raise ArchiveError(f"{dbp}: no database; run `seatrial run ARCHIVE --out {out}` first")
    summary = RunSummary(archive="", out=str(out))
    opts = RunOptions(archive=Path(""), out=out, traces=traces)
    with RunLock(out), db.open_for_writing(dbp) as con:
        cur = con.execute("SELECT * FROM vessels ORDER BY vessel_id")
        cols = [d[0] for d in cur.description]
        rows = [dict(zip(cols, r)) for r in cur.fetchall()]
        if vessel is not None and vessel not in {r["vessel_id"] for r in rows}:
            raise ArchiveError(f"no vessel '{vessel}' in {dbp}")
        for r in rows:
            if vessel is not None and r["vessel_id"] != vessel:
                continue
            v = Vessel.from_row(r)
            job = _vessel_job(con, v, out, opts, changed=set())
            res = process_vessel_checked(job)
            write_results(con, [], [res], summary)
            _mark_damaged(con, [res])
    return summary


def write_table(out: Path, table: str, frame) -> int:
    """Replace the whole of a generic (not per-trial) table, under the run lock, in one
    transaction (a failure leaves the old rows)."""
    out = Path(out)
    with RunLock(out), db.open_for_writing(out / DB_NAME) as con, transaction(con):
        con.execute(f"DELETE FROM {table}")
        return db.replace_children(con, table, "vessel_id", [], frame.to_dict("records"))
