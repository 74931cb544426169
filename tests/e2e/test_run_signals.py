"""Failures that signal (issue #10, items 4 and 8): exit codes, the runs table, --strict on a
rerun, --workers, --version, the run lock after pid reuse, and what a killed or terminated
driver leaves behind. Kill moments are deterministic: the driver's test hook
SEATRIAL_TEST_KILL_AT=<point>:<n>[:<signal>] (seatrial.run.driver) sends the signal itself at a
named point, so no test depends on how fast the machine is."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pandas as pd
import pytest
from helpers import archive_with_rejects, assert_same_tables, small_archive, snapshot
from typer.testing import CliRunner

from seatrial import __version__
from seatrial.cli import app
from seatrial.common.errors import RunLockedError
from seatrial.run import driver, outcome
from seatrial.run.jobs import RunOptions
from seatrial.run.lock import LOCK_NAME, RunLock, is_seatrial_command, proc_cmdline, proc_start_ticks
from seatrial.run.outcome import EXIT_INTERRUPTED

cli = CliRunner()
FLOAT_RTOL = 1e-9  # as tests/e2e/test_runner.py: floats may differ at round-off across processes
WAIT_S = 120.0     # upper bound of every wait on a subprocess (polling, never an assertion on time)


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """2 vessels x (10/10, 20/20, course keeping) from the forward model, plus two files that
    are rejected (binary garbage in a vessel folder, a README at the root)."""
    return archive_with_rejects(tmp_path_factory.mktemp("archive"))


@pytest.fixture(scope="module")
def reference(archive, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    summary = driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="all"))
    return out, summary, snapshot(out)


def _cmd(archive, out, *extra):
    return [sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out), "--no-progress",
            "--traces", "all", "--executor", "local", "--workers", "2", "-q", *extra]


def _start(archive, out, kill_at=None, **kw):
    env = dict(os.environ)
    env.pop(outcome.TEST_KILL_ENV, None)
    if kill_at:
        env[outcome.TEST_KILL_ENV] = kill_at
    return subprocess.Popen(_cmd(archive, out), env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _run_to_end(archive, out, kill_at=None):
    proc = _start(archive, out, kill_at)
    stdout, stderr = proc.communicate(timeout=600)
    return proc.returncode, stdout, stderr


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat[stat.rindex(")") + 2:].split()[1])
        kids.setdefault(ppid, []).append(int(d.name))
    return kids


def _descendants(pid: int) -> list[int]:
    kids, out, todo = _children(), [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _state(pid: int) -> str | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.rindex(")") + 2:].split()[0]


def _survivors(procs: dict[int, int | None]) -> list[int]:
    """Pids of ``procs`` (pid -> start ticks) that still run (a zombie has exited)."""
    return [p for p, start in procs.items()
            if _state(p) not in (None, "Z", "X") and proc_start_ticks(p) == start]


def _wait_stopped(proc) -> None:
    deadline = time.monotonic() + WAIT_S
    while _state(proc.pid) != "T":
        assert proc.poll() is None, f"the run ended (rc {proc.returncode}) before its stop point"
        assert time.monotonic() < deadline, "the run did not reach its stop point"
        time.sleep(0.05)


def _wait_gone(procs: dict[int, int | None]) -> list[int]:
    deadline = time.monotonic() + 20.0
    while _survivors(procs) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _survivors(procs)


def _stopped_run_with_workers(archive, out):
    """A run stopped (SIGSTOP, by the hook) right after its first committed batch, and every
    process under it then: the fork server and the pool's workers."""
    proc = _start(archive, out, kill_at="trials:1:STOP")
    _wait_stopped(proc)
    tree = {p: proc_start_ticks(p) for p in _descendants(proc.pid)}
    assert len(tree) >= 3, f"expected a fork server and 2 workers under the driver, found {tree}"
    return proc, tree


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
def test_sigkill_of_the_driver_takes_its_workers_down(archive, tmp_path):
    out = tmp_path / "out"
    proc, tree = _stopped_run_with_workers(archive, out)
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=WAIT_S)
        left = _wait_gone(tree)
        assert not left, f"processes of the killed run still alive after 20 s: {left}"
    finally:
        for p in _survivors(tree):
            os.kill(p, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
def test_sigterm_stops_cleanly_keeps_the_batches_and_the_rerun_completes(archive, reference, tmp_path):
    _, _, snap_ref = reference
    out = tmp_path / "out"
    proc, tree = _stopped_run_with_workers(archive, out)
    try:
        os.kill(proc.pid, signal.SIGTERM)
        os.kill(proc.pid, signal.SIGCONT)
        _, stderr = proc.communicate(timeout=WAIT_S)
        assert proc.returncode == EXIT_INTERRUPTED == 143, stderr
        assert "SIGTERM" in stderr and "Traceback" not in stderr
        assert not _wait_gone(tree)
    finally:
        for p in _survivors(tree):
            os.kill(p, signal.SIGKILL)
    assert not (out / LOCK_NAME).exists()  # released on the way out
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        runs = con.execute("SELECT exit_code, error FROM runs").fetchall()
        n_files = con.execute("SELECT count(*) FROM files WHERE role = 'trial'").fetchone()[0]
    finally:
        con.close()
    assert len(runs) == 1 and runs[0][0] == 143 and "SIGTERM" in runs[0][1]
    assert n_files >= 1  # the committed batch(es) kept
    rc, _, stderr = _run_to_end(archive, out)
    assert rc == 0, stderr
    assert_same_tables(snap_ref, snapshot(out), rtol=FLOAT_RTOL)


@pytest.mark.slow
def test_sigkill_at_each_phase_then_rerun_gives_the_same_tables(archive, reference, tmp_path):
    """Replaces the random-delay test of tests/e2e/test_runner.py: the driver SIGKILLs itself after
    the first committed trial batch, after the first vessel result, after the new database
    replaced the old one (the lock stays behind), and once more before the data checks of a
    run over a complete database. Each kill before the rename leaves the old database as it
    was (absent, or byte-identical); the final run gives the reference's tables."""
    _, _, snap_ref = reference
    out = tmp_path / "crash"
    db_path, tmp_db = out / "fleet.duckdb", out / ".fleet.duckdb.tmp"
    for point in ("trials:1", "vessels:1"):
        rc, _, stderr = _run_to_end(archive, out, kill_at=point)
        assert rc == -signal.SIGKILL, (point, rc, stderr)
        assert not db_path.exists(), point  # no old database: still none
        assert tmp_db.exists(), point  # the kill hit the copy being written
        assert (out / LOCK_NAME).exists()
    rc, _, stderr = _run_to_end(archive, out, kill_at="replaced:1")
    assert rc == -signal.SIGKILL, stderr
    assert db_path.exists() and not tmp_db.exists() and (out / LOCK_NAME).exists()
    before = _sha(db_path)
    rc, _, stderr = _run_to_end(archive, out, kill_at="analysed:1")
    assert rc == -signal.SIGKILL, stderr
    assert _sha(db_path) == before  # the old database is intact
    assert tmp_db.exists()
    rc, _, stderr = _run_to_end(archive, out)
    assert rc == 0, stderr
    assert_same_tables(snap_ref, snapshot(out), rtol=FLOAT_RTOL)
    leftovers = [p for p in out.rglob("*") if ".tmp" in p.name]
    assert not leftovers
    assert not (out / LOCK_NAME).exists()
    for p in out.rglob("*.parquet"):
        pd.read_parquet(p)  # every visible Parquet is complete
    con = duckdb.connect(str(db_path), read_only=True)
    try:
        runs = con.execute("SELECT exit_code FROM runs").fetchall()
    finally:
        con.close()
    # runs killed before the rename never landed; the one killed after it did, and the last one
    assert runs == [(0,), (0,)]


# --------------------------------------------------------------------------- exit codes


def _inject_orphan(out: Path) -> None:
    """A kt_estimates row whose trial is not in `trials`: sql/checks/no_orphan_rows.sql fires."""
    con = duckdb.connect(str(out / "fleet.duckdb"))
    try:
        con.execute("INSERT INTO kt_estimates SELECT * REPLACE ('ghost-trial' AS trial_id) "
                    "FROM kt_estimates LIMIT 1")
    finally:
        con.close()


def test_a_failed_data_check_exits_4_and_quiet_still_reports_it(reference, tmp_path):
    import shutil

    out = tmp_path / "o"
    shutil.copytree(reference[0], out)
    _inject_orphan(out)
    archive = reference[1].archive
    res = cli.invoke(app, ["run", archive, "--out", str(out), "--no-progress", "-q", "--executor", "serial"])
    assert res.exit_code == outcome.EXIT_CHECKS_FAILED == 4, res.stderr
    assert "data check failed: no_orphan_rows" in res.stderr
    assert "1 data check(s) failed" in res.stderr
    res = cli.invoke(app, ["run", archive, "--out", str(out), "--no-progress", "--executor", "serial"])
    assert res.exit_code == 4
    assert "no_orphan_rows" in res.stdout + res.stderr
    res = cli.invoke(app, ["check", "--out", str(out)])
    assert res.exit_code == 4
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        last = con.execute("SELECT exit_code, failed_checks FROM runs ORDER BY started_at DESC LIMIT 1").fetchone()
    finally:
        con.close()
    assert last == (4, ["no_orphan_rows"])


def test_every_run_is_recorded_in_the_runs_table(reference, archive):
    out, summary, _ = reference
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        df = con.execute("SELECT * FROM runs").df()
        comments = dict(con.execute("SELECT column_name, comment FROM duckdb_columns() "
                                    "WHERE table_name = 'runs'").fetchall())
        n_rejected = con.execute("SELECT count(*) FROM files WHERE status = 'rejected'").fetchone()[0]
    finally:
        con.close()
    assert len(df) == 1
    row = df.iloc[0]
    assert row.run_id == summary.run_id and row.seatrial_version == __version__
    assert row.archive == str(archive)
    assert (row.files_seen, row.files_unchanged, row.files_ingested, row.files_rejected, row.files_missing) == \
        (summary.files_seen, summary.unchanged, summary.ingested, summary.rejected, summary.missing)
    assert row.files_seen == sum(1 for p in archive.rglob("*") if p.is_file())
    assert row.files_rejected == n_rejected == row.rejected_in_ledger == 2  # notes.xyz, README.md
    assert row.vessels_analysed == 2
    assert list(row.failed_checks) == [] and row.exit_code == 0 and row.error is None
    assert row.started_at == pd.Timestamp(summary.started_at) and row.started_at.utcoffset().total_seconds() == 0
    assert pd.Timestamp(summary.started_at).tzname() == "UTC" and row.started_at <= row.finished_at
    assert all(comments[c] for c in df.columns), comments  # units and meaning next to the data
    assert json.loads((out / "run_summary.json").read_text())["run_id"] == row.run_id


@pytest.fixture(scope="module")
def seven_rejects(tmp_path_factory):
    """1 vessel (2 zigzags) + 7 files that must be rejected."""
    root = tmp_path_factory.mktemp("seven")
    small_archive(root, n_vessels=1, seed=5, course_keeping=False)
    for i in range(7):
        (root / "ship0" / f"broken{i}.nmea").write_bytes(b"")
    return root


def test_strict_says_the_same_on_a_rerun(seven_rejects, tmp_path):
    args = ["run", str(seven_rejects), "--out", str(tmp_path / "o"), "--no-progress", "--executor", "serial",
            "--no-gaps", "-q", "--strict"]
    first = cli.invoke(app, args)
    second = cli.invoke(app, args)  # nothing changed: the 7 rejects are still in the ledger
    assert first.exit_code == second.exit_code == outcome.EXIT_REJECTED == 3, (first.stderr, second.stderr)
    assert "7 file(s) rejected in the ledger (7 in this run)" in first.stderr
    assert "7 file(s) rejected in the ledger (0 in this run)" in second.stderr
    (seven_rejects / "ship0" / "broken0.nmea").unlink()  # removed: missing, not rejected
    third = cli.invoke(app, args)
    assert third.exit_code == 3 and "6 file(s) rejected in the ledger" in third.stderr
    assert cli.invoke(app, args[:-1]).exit_code == 0  # without --strict rejects are not a failure


@pytest.mark.parametrize("n", ["-3", "0"])
def test_workers_below_one_is_a_usage_error(seven_rejects, tmp_path, n):
    res = cli.invoke(app, ["run", str(seven_rejects), "--out", str(tmp_path / "o"), "--workers", n])
    assert res.exit_code == 2
    assert "--workers" in res.stderr
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_version():
    res = cli.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.stdout.strip() == f"seatrial {__version__}"
    done = subprocess.run([sys.executable, "-m", "seatrial", "--version"], capture_output=True, text=True,
                          timeout=WAIT_S)
    assert done.returncode == 0 and done.stdout.strip() == f"seatrial {__version__}"


# --------------------------------------------------------------------------- run lock after pid reuse


@pytest.fixture()
def unrelated_process():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"])
    deadline = time.monotonic() + WAIT_S  # until the child has exec'd (its /proc cmdline is its own)
    while "time.sleep(300)" not in (proc_cmdline(proc.pid) or "") and time.monotonic() < deadline:
        time.sleep(0.01)
    yield proc
    proc.kill()
    proc.wait()


def _write_lock(out: Path, **info) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / LOCK_NAME).write_text(json.dumps(dict({"host": os.uname().nodename, "started": 0}, **info)))


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_lock_whose_pid_was_reused_is_taken_over(tmp_path, unrelated_process):
    """The lock's pid is alive, but it started at another time than the lock's owner did:
    the owner is dead and its pid was given to another process."""
    pid = unrelated_process.pid
    real = proc_start_ticks(pid)
    assert real is not None
    _write_lock(tmp_path, pid=pid, proc_start=real - 1)
    lock = RunLock(tmp_path).acquire()
    assert lock.recovered_stale
    lock.release()
    assert not (tmp_path / LOCK_NAME).exists()


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc")
def test_a_lock_held_by_a_live_unrelated_pid_says_how_to_recover(tmp_path, unrelated_process):
    """A lock without a start time (as older seatrial wrote it) naming a live process that is
    not seatrial: the run stops and says which process it is and which file to delete."""
    pid = unrelated_process.pid
    _write_lock(tmp_path, pid=pid)
    with pytest.raises(RunLockedError) as err:
        RunLock(tmp_path).acquire()
    msg = str(err.value)
    assert f"pid {pid}" in msg and "is alive but is not a seatrial run" in msg
    assert "time.sleep(300)" in msg  # its command line, read from /proc
    assert f"delete {tmp_path / LOCK_NAME}" in msg
    assert (tmp_path / LOCK_NAME).exists()  # never taken over on a guess


def test_a_live_seatrial_run_still_holds_its_lock(tmp_path):
    with RunLock(tmp_path):
        info = json.loads((tmp_path / LOCK_NAME).read_text())
        assert info["pid"] == os.getpid() and info["proc_start"] == proc_start_ticks(os.getpid())
        with pytest.raises(RunLockedError, match="another seatrial run"):
            RunLock(tmp_path).acquire()


def test_seatrial_commands_are_told_from_paths_that_contain_the_word():
    """A checkout or venv folder named seatrial (the README's clone) is not a seatrial run."""
    assert is_seatrial_command("/home/u/seatrial/.venv/bin/python /home/u/seatrial/.venv/bin/seatrial run a")
    assert is_seatrial_command("/usr/bin/python3 -m seatrial run a --out o")
    assert is_seatrial_command("seatrial gaps --out o")
    assert not is_seatrial_command("/tmp/x/seatrial/.venv/bin/python -c import time; time.sleep(300)")
    assert not is_seatrial_command("/tmp/x/seatrial/.venv/bin/python -m pytest tests/")
