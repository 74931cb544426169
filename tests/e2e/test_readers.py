"""Readers don't break the nightly batch (issue #10, item 5): a notebook's read-only DuckDB
connection in another process stays open and keeps querying while `seatrial run` (twice) and
`seatrial gaps` write; and the database file is in a storage format DuckDB 1.x clients open."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import duckdb
import pandas as pd
import pytest
from helpers import small_archive
from typer.testing import CliRunner

from seatrial.cli import app
from seatrial.run import driver
from seatrial.run.jobs import RunOptions
from seatrial.store import db

# The reader: opens the database read-only, keeps a query running in a loop on its own
# cursor (as a dashboard would), and answers SQL lines from stdin with JSON on stdout.
READER = textwrap.dedent("""
    import json, sys, threading, duckdb
    con = duckdb.connect(sys.argv[1], read_only=True)
    stats = {"loops": 0, "errors": []}
    stop = threading.Event()
    def loop():
        cur = con.cursor()
        while not stop.is_set():
            try:
                cur.execute("SELECT count(*), sum(K) FROM kt_estimates").fetchall()
                stats["loops"] += 1
                stop.wait(0.02)
            except Exception as exc:
                stats["errors"].append(repr(exc))
    t = threading.Thread(target=loop, daemon=True)
    t.start()
    print(json.dumps("ready"), flush=True)
    for line in sys.stdin:
        if line.strip() == "stats":
            print(json.dumps(stats), flush=True)
            continue
        print(json.dumps(con.execute(line).fetchall(), default=str), flush=True)
    stop.set()
    t.join()
""")


class Reader:
    def __init__(self, path: Path):
        self.proc = subprocess.Popen([sys.executable, "-c", READER, str(path)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self._read() == "ready", self.proc.stderr.read()

    def _read(self):
        line = self.proc.stdout.readline()
        assert line, f"the reader died: {self.proc.stderr.read()}"
        return json.loads(line)

    def ask(self, sql: str):
        self.proc.stdin.write(sql.strip() + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=60)


def _count(path: Path, sql: str):
    con = duckdb.connect(str(path), read_only=True)
    try:
        return con.execute(sql).fetchone()[0]
    finally:
        con.close()


def _seatrial_run(archive: Path, out: Path):
    return CliRunner().invoke(app, ["run", str(archive), "--out", str(out), "--no-progress", "--executor",
                                    "serial", "--traces", "none", "--no-gaps", "-q"])


TRIALS = "SELECT count(*) FROM trials"
JOURNEE_COLUMNS = ("kt", "t_rate", "tr_over_T", "tp0_over_T", "ya0_over_da", "I", "c1", "c2", "c3", "c4",
                   "c5", "c5_rate")  # the NOT NULL columns of sql/schema/023_journee_coefficients.sql


def test_runs_succeed_while_another_process_reads(tmp_path):
    archive = tmp_path / "archive"
    small_archive(archive, n_vessels=1, seed=5, course_keeping=False)  # two zigzags
    out = tmp_path / "out"
    first = _seatrial_run(archive, out)
    assert first.exit_code == 0, first.stderr
    path = out / "fleet.duckdb"
    reader = Reader(path)
    try:
        assert reader.ask(TRIALS) == [[2]]
        # a new archive file: the same vessel's course-keeping record (same forward model,
        # same seed, so the zigzags written beside it are byte-identical and stay unchanged)
        extra = tmp_path / "extra"
        small_archive(extra, n_vessels=1, seed=5, course_keeping=True)
        for name in ("ship0_ck.csv", "ship0_ck.toml"):
            shutil.copy(extra / "ship0" / name, archive / "ship0" / name)

        second = _seatrial_run(archive, out)  # failed with rc 1 ("locked") before
        assert second.exit_code == 0, second.stderr
        assert "1 ingested" in second.stdout and "unchanged" in second.stdout
        assert reader.ask(TRIALS) == [[2]]  # the reader keeps its snapshot
        assert _count(path, TRIALS) == 3  # a new reader sees the new trial

        third = _seatrial_run(archive, out)  # a no-op rerun
        assert third.exit_code == 0, third.stderr
        assert "0 ingested" in third.stdout
        # `seatrial charts` (and `seatrial gaps`) write through the same copy-and-rename
        row = {c: 1.0 for c in JOURNEE_COLUMNS}
        assert driver.write_table(out, "journee_coefficients", pd.DataFrame([row])) == 1
        assert _count(path, "SELECT count(*) FROM journee_coefficients") == 1

        assert reader.ask(TRIALS) == [[2]]
        assert reader.ask("SELECT count(*) FROM information_schema.tables WHERE table_name = 'runs'") == [[1]]
        assert reader.ask("SELECT count(*) FROM runs") == [[1]]  # still the first run's state
        stats = reader.ask("stats")
        assert stats["errors"] == [] and stats["loops"] > 0
    finally:
        reader.close()
    assert reader.proc.returncode == 0, reader.proc.stderr.read()
    assert _count(path, "SELECT count(*) FROM runs") == 3
    assert _count(path, TRIALS) == 3
    assert not list(out.glob(".fleet.duckdb.tmp*"))


def test_a_writer_holding_the_database_stops_the_run_with_a_clear_message(tmp_path):
    """A read-write holder (a DuckDB shell) would lose its writes to the rename: refused."""
    path = tmp_path / "fleet.duckdb"
    db.open_database(path).close()
    holder = subprocess.Popen([sys.executable, "-c", f"import duckdb, sys; c = duckdb.connect({str(path)!r}); "
                               "print('ready', flush=True); sys.stdin.read()"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        with pytest.raises(db.DatabaseError, match="locked by another process"):
            with db.open_for_writing(path):
                pass
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    assert not db.temp_path(path).exists()


# --------------------------------------------------------------------------- storage format

def _storage_tag(path: Path) -> str:
    con = duckdb.connect(str(path), read_only=True)
    try:
        return con.execute("SELECT tags['storage_version'] FROM duckdb_databases() "
                           "WHERE path IS NOT NULL").fetchone()[0]
    finally:
        con.close()


# DuckDB's storage page (docs/internals/storage): the v1.0.0 format is storage version
# number 64; duckdb 1.1.3 refuses any other ("... we can only read version 64", measured
# with a real 1.1.3 client, ARCHITECTURE.md "Commands").
V1_NUMBER = 64


def test_the_database_is_written_in_a_format_duckdb_1x_opens(tmp_path):
    archive = tmp_path / "archive"
    small_archive(archive, n_vessels=1, seed=5, course_keeping=False)
    out = tmp_path / "out"
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", gaps=False))
    path = out / "fleet.duckdb"
    assert db.storage_version_number(path) == V1_NUMBER == db.STORAGE_VERSION_NUMBER
    assert _storage_tag(path) == "v1.0.0+"
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", gaps=False))
    assert db.storage_version_number(path) == V1_NUMBER  # a rewrite keeps the format


def test_a_database_in_a_newer_format_is_converted_on_the_next_write(tmp_path):
    """A fleet.duckdb written by DuckDB's default format (v2.0 for DuckDB 2.x, as seatrial
    wrote it before) is rebuilt in the v1.0.0 format, with its rows and column comments."""
    path = tmp_path / "fleet.duckdb"
    con = duckdb.connect(str(path))  # the installed DuckDB's default format
    db.apply_schema(con)
    con.execute("INSERT INTO schema_meta VALUES ('probe', 'kept')")
    con.close()
    if db.storage_version_number(path) == V1_NUMBER:
        pytest.skip(f"duckdb {duckdb.__version__} writes the v1.0.0 format by default: nothing to convert")
    with db.open_for_writing(path) as con:
        con.execute("INSERT INTO schema_meta VALUES ('probe2', 'new')")
    assert db.storage_version_number(path) == V1_NUMBER
    con = duckdb.connect(str(path), read_only=True)
    try:
        meta = dict(con.execute("SELECT key, value FROM schema_meta").fetchall())
        comment = con.execute("SELECT comment FROM duckdb_columns() WHERE table_name = 'files' "
                              "AND column_name = 'status'").fetchone()[0]
    finally:
        con.close()
    assert meta["probe"] == "kept" and meta["probe2"] == "new"
    assert "ingested | rejected" in comment
