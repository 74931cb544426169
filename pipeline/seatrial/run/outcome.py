"""How a run ends (``driver.run``): the exit codes of ``seatrial run``, the row of the
``runs`` table, SIGTERM as ``RunInterrupted``, and the test kill points. The CLI and the
tests import the exit codes, ``RunInterrupted`` and ``TEST_KILL_ENV`` from here."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections import Counter
from datetime import datetime, timezone
from typing import TYPE_CHECKING

import duckdb

from seatrial.common.errors import SeatrialError
from seatrial.store import db
from seatrial.store.db import transaction
from seatrial.version import __version__

if TYPE_CHECKING:
    from seatrial.run.jobs import RunSummary

__all__ = ["EXIT_CHECKS_FAILED", "EXIT_FATAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_REJECTED", "EXIT_USAGE",
           "RunInterrupted", "TEST_FILL_ENV", "TEST_KILL_ENV", "TEST_WORKER_KILL_ENV", "TEST_WORKER_SLEEP_ENV",
           "kill_hook", "kill_point", "record_run", "run_exit_code", "sigterm_raises", "utc_now", "worker_point"]

# Exit codes of `seatrial run` (documented in `seatrial run --help` and ARCHITECTURE.md
# "Commands"). When several apply, the highest wins (4 over 3).
EXIT_OK = 0
EXIT_FATAL = 1          # archive missing, database held by a writer, internal error
EXIT_USAGE = 2          # bad option (Typer/Click)
EXIT_REJECTED = 3       # --strict: a file is rejected in the ledger (this run or an earlier one)
EXIT_CHECKS_FAILED = 4  # a data check of sql/checks/ returned rows
EXIT_INTERRUPTED = 143  # SIGTERM (128 + 15): clean stop, committed batches kept


class RunInterrupted(SeatrialError, RuntimeError):
    """The run got SIGTERM and stopped cleanly (workers shut down, lock released)."""


def run_exit_code(summary: RunSummary, strict: bool) -> int:
    """The exit code of a run that completed: data checks first, then --strict."""
    if summary.failed_checks:
        return EXIT_CHECKS_FAILED
    if strict and summary.rejected_in_ledger:
        return EXIT_REJECTED
    return EXIT_OK


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def record_run(con, summary: RunSummary, after_error: bool = False) -> None:
    """One row of the ``runs`` table (sql/schema/070_runs.sql) for this run."""
    summary.finished_at = utc_now()
    row = {"run_id": summary.run_id, "started_at": summary.started_at, "finished_at": summary.finished_at,
           "seatrial_version": __version__, "archive": summary.archive,
           "files_seen": summary.files_seen, "files_unchanged": summary.unchanged,
           "files_ingested": summary.ingested, "files_rejected": summary.rejected,
           "files_missing": summary.missing, "rejected_in_ledger": summary.rejected_in_ledger,
           "vessels_analysed": len(summary.vessels_analysed),
           "failed_checks": [name for name, _, _ in summary.failed_checks],
           "exit_code": summary.exit_code, "error": summary.error, "worker_retries": summary.worker_retries}
    if after_error:  # a signal between a BEGIN and its `with` body may have left a transaction open
        with contextlib.suppress(duckdb.Error):
            con.execute("ROLLBACK")
    try:
        with transaction(con):
            db.upsert(con, "runs", [row], ["run_id"])
    except Exception:
        if not after_error:  # after a failed run, the original error is the one to report
            raise


class _SigtermFlag:
    received = False


@contextlib.contextmanager
def sigterm_raises():
    """While the run is going, SIGTERM raises RunInterrupted in the main thread (once: a
    second SIGTERM during the clean-up is only noted), so the executor, the database and
    the lock are left through their normal exits. Outside the main thread signals cannot
    be handled and the default stays."""
    flag = _SigtermFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        if flag.received:
            return
        flag.received = True
        raise RunInterrupted("stopped by SIGTERM: workers shut down, the batches written so far are "
                             "kept; the next run goes on from there")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGTERM, previous)


# Test hook: SEATRIAL_TEST_KILL_AT=<point>:<n>[:<SIGNAL>] makes the driver send itself SIGNAL
# (default KILL; TERM and STOP are useful too) at a deterministic moment, so crash tests do
# not depend on wall-clock luck. Points: trials:<n> after the n-th commit of trial results
# (one or more batches: writes.ResultBuffer), vessels:<n> after the n-th commit of vessel
# results, analysed:1 after every phase
# (before the data checks and the runs row), replaced:1 after the new database replaced the
# old one (before the lock is released). Read only here; unset in production.
TEST_KILL_ENV = "SEATRIAL_TEST_KILL_AT"


# Test hook: SEATRIAL_TEST_FILL_AT=<point>:<n>:<file> makes the driver fill the file system of
# <file> (a small tmpfs of the test) at the same points, plus locked:1 (the lock taken, before
# the database copy), opened:1 (the copy made and open) and reported:1 (the lock released,
# before run_summary.json): every write after it meets a real full disk (ENOSPC).
TEST_FILL_ENV = "SEATRIAL_TEST_FILL_AT"


def kill_point(point: str, n: int = 1) -> None:
    fill = os.environ.get(TEST_FILL_ENV)
    if fill:
        fpoint, fn, target = fill.split(":", 2)
        if fpoint == point and int(fn) == n:
            _fill_disk(target)
    spec = os.environ.get(TEST_KILL_ENV)
    if not spec:
        return
    parts = spec.split(":")
    if parts[0] == point and int(parts[1]) == n:
        sig = parts[2].upper() if len(parts) > 2 else "KILL"
        os.kill(os.getpid(), getattr(signal, sig if sig.startswith("SIG") else "SIG" + sig))


def _fill_disk(target: str) -> None:
    """Write zeros to ``target`` until its file system is full (the test hook above)."""
    block = b"\0" * (1 << 16)
    with open(target, "ab", buffering=0) as fh:
        for size in (1 << 16, 4096, 512, 1):
            while True:
                try:
                    fh.write(block[:size])
                except OSError:
                    break


def kill_hook(progress):
    """Wrap the progress callback (called after each commit of trial or of vessel results)
    with the test kill points; the callback itself is unchanged."""
    if not (os.environ.get(TEST_KILL_ENV) or os.environ.get(TEST_FILL_ENV)):
        return progress
    calls = Counter()

    def wrapped(kind, done, total):
        calls[kind] += 1
        if progress:
            progress(kind, done, total)
        kill_point(kind, calls[kind])

    return wrapped


# Test hooks of the workers (run in the worker, read only here; unset in production):
# SEATRIAL_TEST_WORKER_KILL=<when>[:<claim file>] makes a worker SIGKILL itself at the start
# of a task: `first` its first trial batch, `second` its second one (between batches),
# `vessel` a vessel job, `path=<text>` every trial batch with a file whose path holds <text>
# (it dies each time: the batch that fails twice). With a claim file the kill happens once in
# the run (the first worker to create the file, O_EXCL), so the retry on a fresh worker succeeds.
# SEATRIAL_TEST_WORKER_SLEEP=<seconds>:<marker file> makes a trial batch write the marker then
# sleep (a deterministic load: the test stops the run while a worker is busy).
TEST_WORKER_KILL_ENV = "SEATRIAL_TEST_WORKER_KILL"
TEST_WORKER_SLEEP_ENV = "SEATRIAL_TEST_WORKER_SLEEP"
_batches_run: Counter[str] = Counter()


def _claim(path: str) -> bool:
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    except FileExistsError:
        return False
    return True


def worker_point(kind: str, paths: list[str]) -> None:
    _batches_run[kind] += 1
    sleep = os.environ.get(TEST_WORKER_SLEEP_ENV)
    if sleep and kind == "trials":
        seconds, marker = sleep.split(":", 1)
        with open(marker, "a") as fh:
            fh.write(f"{os.getpid()}\n")
        import time

        time.sleep(float(seconds))
    spec = os.environ.get(TEST_WORKER_KILL_ENV)
    if not spec:
        return
    when, _, claim = spec.partition(":")
    if when.startswith("path="):
        hit = kind == "trials" and any(when[5:] in p for p in paths)
    else:
        hit = ((when == "first" and kind == "trials" and _batches_run["trials"] == 1)
               or (when == "second" and kind == "trials" and _batches_run["trials"] == 2)
               or (when == "vessel" and kind == "vessels"))
    if hit and (not claim or _claim(claim)):
        os.kill(os.getpid(), signal.SIGKILL)
