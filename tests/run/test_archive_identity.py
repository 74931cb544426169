"""A trial's identity is (vessel, trial) (issue #10 item 1), and scan-level robustness
(item 3: long names, links, FIFOs, unreadable files; item 4: a vessel.toml that breaks).

Archives are written by the forward model (tests/helpers.py, seatrial.sim.simulate) with
a known K, T per vessel (K' = 2.0, T' = 2.5, L = 150 + 20 i m): a trial that another vessel's
log replaced would carry the other vessel's K. Real DuckDB files throughout.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
from helpers import SHARED_NAMES, broken_migration, shared_name_archive, snapshot, write_shared_vessel

from seatrial.cli import app
from seatrial.common import names, resources
from seatrial.report import trace_write
from seatrial.run import driver, scan
from seatrial.run.jobs import RunOptions
from seatrial.store import checks, db

REPO = Path(__file__).resolve().parents[2]
V1_SCHEMA = Path(__file__).resolve().parents[1] / "data" / "schema_v1.sql"
# output_error recovers K' of these noise-level simulations within 0.4 % (measured on
# the 11-vessel archive: max 0.12 %); vessels differ in K by >= 10 % (L steps of 20 m).
K_RTOL = 0.02


def _run(archive, out, **kw):
    kw.setdefault("executor", "serial")
    kw.setdefault("traces", "none")
    kw.setdefault("gaps", False)
    return driver.run(RunOptions(archive=archive, out=out, **kw))


def _con(out):
    return db.connect(Path(out) / "fleet.duckdb", read_only=True)


def _q(out, sql, params=None) -> pd.DataFrame:
    con = _con(out)
    try:
        return con.execute(sql, params or []).df()
    finally:
        con.close()


def _failed_checks(out) -> dict[str, int]:
    con = _con(out)
    try:
        return {r.name: r.n_rows for r in checks.run_checks(con) if not r.passed}
    finally:
        con.close()


def _k_oe(out) -> dict[tuple[str, str], float]:
    df = _q(out, "SELECT vessel_id, trial_id, K FROM kt_estimates WHERE method = 'output_error' AND status = 'ok'")
    return {(v, t): k for v, t, k in df.itertuples(index=False)}


def _ledger_truthful(out) -> None:
    """Every trial file the ledger calls ingested has its own trials row (same vessel, trial, path)."""
    df = _q(out, "SELECT f.path, f.vessel_id, f.trial_id, t.path AS trial_path FROM files f "
                 "LEFT JOIN trials t USING (vessel_id, trial_id) WHERE f.role = 'trial' AND f.status = 'ingested'")
    assert (df["trial_path"] == df["path"]).all(), df[df["trial_path"] != df["path"]]


# --------------------------------------------------------------------------- shared names

@pytest.fixture(scope="module")
def fleet11(tmp_path_factory):
    root = tmp_path_factory.mktemp("fleet11")
    truth = shared_name_archive(root / "archive", 11, seed=5)
    out = root / "out"
    summary = _run(root / "archive", out, executor="local", workers=2)
    return root / "archive", out, summary, truth


def test_eleven_vessels_with_the_same_four_file_names_are_all_ingested(fleet11):
    archive, out, summary, truth = fleet11
    assert len(truth) == 44
    files = _q(out, "SELECT path, role, status, reason, vessel_id, trial_id FROM files")
    assert len(files) == 44 + 44 + 11  # trial logs, their sidecars, vessel.toml
    assert summary.rejected == 0, summary.rejects
    trial_files = files[files.role == "trial"]
    assert (trial_files.status == "ingested").all()
    trials = _q(out, "SELECT vessel_id, trial_id, kind FROM trials")
    assert len(trials) == 44
    assert set(zip(trials.vessel_id, trials.trial_id)) == set(truth)
    # every zigzag has its three estimates, and each is its own vessel's K (forward model truth)
    kt = _q(out, "SELECT vessel_id, trial_id, method, status FROM kt_estimates")
    zigzags = {k for k, v in truth.items() if v["kind"] == "zigzag"}
    assert len(zigzags) == 33 and len(kt) == 99
    assert set(zip(kt.vessel_id, kt.trial_id)) == zigzags
    for key, k in _k_oe(out).items():
        assert k == pytest.approx(truth[key]["K"], rel=K_RTOL), key
    assert len(_k_oe(out)) == 33
    assert summary.failed_checks == [] and _failed_checks(out) == {}
    _ledger_truthful(out)


def test_parquet_rows_carry_both_ids_and_agree_with_hive_partitions(fleet11):
    archive, out, _, truth = fleet11
    pattern = str(out / "normalized" / "**" / "*.parquet")
    df = duckdb.sql(f"SELECT vessel_id, trial_id, filename, count(*) AS n FROM "
                    f"read_parquet('{pattern}', hive_partitioning = true, filename = true) GROUP BY ALL").df()
    assert set(zip(df.vessel_id, df.trial_id)) == set(truth)
    assert len(df) == 44  # one (vessel, trial) per file
    stored = _q(out, "SELECT vessel_id, trial_id, normalized_path, n_samples FROM trials")
    by_file = {(r.vessel_id, r.trial_id): (Path(r.filename).relative_to(out).as_posix(), r.n) for r in df.itertuples()}
    for r in stored.itertuples():
        assert by_file[(r.vessel_id, r.trial_id)] == (r.normalized_path, r.n_samples)
    # the hive folder vessel_id=V agrees with the column, for pyarrow/pandas readers too
    frame = pd.read_parquet(out / "normalized")
    assert set(zip(frame["vessel_id"].astype(str), frame["trial_id"].astype(str))) == set(truth)


def test_a_bare_trial_id_shared_by_vessels_is_ambiguous_for_show(fleet11):
    from typer.testing import CliRunner

    archive, out, _, _ = fleet11
    r = CliRunner().invoke(app, ["show", "zz10s", "--out", str(out), "--print"])
    assert r.exit_code == 1
    assert "ambiguous" in r.output and "ship00" in r.output and "ship10" in r.output
    r = CliRunner().invoke(app, ["show", "ship03", "zz10s", "--out", str(out), "--print"])
    assert r.exit_code == 1 and "ship03" in r.output and "no trace" in r.output  # traces were off
    r = CliRunner().invoke(app, ["show", "ship99", "zz10s", "--out", str(out), "--print"])
    assert r.exit_code == 1 and "no trial 'zz10s' of vessel 'ship99'" in r.output


@pytest.mark.slow
def test_a_duplicate_name_added_later_before_or_after_replaces_nothing(tmp_path):
    """The names sort: a-ship < m-ship < z-ship. m-ship is there first; a-ship (sorts first)
    and then z-ship (sorts after) get the same file names later."""
    archive, out = tmp_path / "archive", tmp_path / "out"
    rng = np.random.default_rng(7)
    truth = write_shared_vessel(archive, "m-ship", 0, rng)
    _run(archive, out, traces="all")
    k0 = _k_oe(out)
    rows0 = snapshot(out)
    m_rows = {t: df[df.vessel_id == "m-ship"].reset_index(drop=True)
              for t, df in rows0.items() if t in ("trials", "zigzag_periods", "kt_estimates", "criterion")}
    for vid, idx in (("a-ship", 2), ("z-ship", 4)):
        truth.update(write_shared_vessel(archive, vid, idx, rng))
        s = _run(archive, out, traces="all")
        assert s.rejected == 0 and s.ingested == len(SHARED_NAMES), s.rejects
        k = _k_oe(out)
        for key, val in k0.items():
            assert k[key] == val, f"{key}: K changed from {val} to {k[key]} when {vid} was added"
        for key, val in k.items():
            assert val == pytest.approx(truth[key]["K"], rel=K_RTOL), key
        after = snapshot(out)
        for t, df in m_rows.items():
            mine = after[t][after[t].vessel_id == "m-ship"].reset_index(drop=True)
            pd.testing.assert_frame_equal(mine, df, obj=f"m-ship rows of {t}")
        assert _failed_checks(out) == {}
        _ledger_truthful(out)
    # each vessel's trace of the same trial name is its own file and recording
    tr = _q(out, "SELECT vessel_id, trace_path FROM trials WHERE trial_id = 'zz10s' ORDER BY vessel_id")
    assert list(tr.vessel_id) == ["a-ship", "m-ship", "z-ship"]
    assert list(tr.trace_path) == [f"traces/{v}/zz10s.rrd" for v in tr.vessel_id]
    from rerun.chunk import RrdReader

    rec_ids = [RrdReader(str(out / p)).recordings()[0].recording_id for p in tr.trace_path]
    assert rec_ids == [trace_write.recording_id(v, "zz10s") for v in tr.vessel_id] and len(set(rec_ids)) == 3
    from typer.testing import CliRunner

    r = CliRunner().invoke(app, ["show", "z-ship", "zz10s", "--out", str(out), "--print"])
    assert r.exit_code == 0 and r.output.strip() == str(out / "traces" / "z-ship" / "zz10s.rrd")


# --------------------------------------------------------------------------- trial-id rule

def test_trial_id_rule_is_deterministic_and_order_free():
    names_ = ["zz10.nmea", "zz10.txt", "ck.csv", "2024/zz10.nmea", "2025/zz10.nmea", "zz10.nmea.log",
              "a/b.log", "a/b.csv", "x.dat"]
    want = {"zz10.nmea": "zz10.nmea", "zz10.txt": "zz10.txt", "ck.csv": "ck",
            "2024/zz10.nmea": "2024/zz10", "2025/zz10.nmea": "2025/zz10",
            # its plain id 'zz10.nmea' is the qualified id of zz10.nmea: it is qualified too
            "zz10.nmea.log": "zz10.nmea.log", "a/b.log": "a/b.log", "a/b.csv": "a/b.csv", "x.dat": "x"}
    for seed in range(5):
        shuffled = names_[:]
        random.Random(seed).shuffle(shuffled)
        ids = scan.assign_trial_ids(shuffled)
        assert ids == want
        assert len(set(ids.values())) == len(ids)


def test_files_that_are_not_trial_logs_never_take_the_id(tmp_path):
    archive, out = tmp_path / "archive", tmp_path / "out"
    rng = np.random.default_rng(11)
    names_ = (("zz10.log", 10, 1), ("ck.csv", None, None))
    write_shared_vessel(archive, "ship-a", 0, rng, names=names_)
    write_shared_vessel(archive, "ship-a", 0, rng, names=(("zz20.nmea", 20, 1),), subdir="2024")
    write_shared_vessel(archive, "ship-a", 0, rng, names=(("zz20.nmea", 20, -1),), subdir="2025")
    v = archive / "ship-a"
    (v / "zz10.jpg").write_bytes(b"\xff\xd8\xff\xe0" + bytes(range(256)) * 8)
    shutil.copy(v / "zz10.log", v / "zz10.bak")  # a backup copy: not a trial log by its suffix
    (v / "notes.pdf").write_bytes(b"%PDF-1.4\n" + bytes(200))
    (v / "README.md").write_text("# ship-a\nnotes of the trials\n")
    s = _run(archive, out)
    files = _q(out, "SELECT path, role, status, reason, trial_id FROM files").set_index("path")
    for rel in ("zz10.jpg", "zz10.bak", "notes.pdf", "README.md"):
        row = files.loc[f"ship-a/{rel}"]
        assert row.status == "rejected" and row.role == "other" and pd.isna(row.trial_id)
        assert row.reason.startswith(f"not_a_trial_log: ship-a/{rel}: "), row.reason
    trials = _q(out, "SELECT trial_id, path FROM trials ORDER BY trial_id")
    assert list(trials.trial_id) == ["2024/zz20", "2025/zz20", "ck", "zz10"]
    assert s.rejected == 4
    # file names derived from a sub-folder id stay one path component
    norm = _q(out, "SELECT normalized_path FROM trials WHERE trial_id = '2024/zz20'").iloc[0, 0]
    assert norm == "normalized/vessel_id=ship-a/trial_id=2024%2Fzz20.parquet" and (out / norm).is_file()
    assert _failed_checks(out) == {}
    # a notes file with a trial-log suffix and the same stem: both qualified, the log keeps its results
    k_before = _k_oe(out)[("ship-a", "zz10")]
    (v / "zz10.txt").write_text("helmsman notes: wind 4 Bft, zigzag 10/10 started at 10:02\n")
    s2 = _run(archive, out)
    files = _q(out, "SELECT path, status, reason, trial_id FROM files").set_index("path")
    assert files.loc["ship-a/zz10.log", "trial_id"] == "zz10.log"
    assert files.loc["ship-a/zz10.log", "status"] == "ingested"
    assert files.loc["ship-a/zz10.txt", "trial_id"] == "zz10.txt"
    assert files.loc["ship-a/zz10.txt", "status"] == "rejected"
    k = _k_oe(out)
    assert ("ship-a", "zz10") not in k  # the old id's rows went with the id
    assert k[("ship-a", "zz10.log")] == pytest.approx(k_before, rel=1e-9)
    assert s2.ingested == 1 and s2.rejected == 1
    assert _failed_checks(out) == {}
    _ledger_truthful(out)
    # and a rerun is a no-op
    s3 = _run(archive, out)
    assert s3.unchanged == s3.files_seen


def test_a_new_file_taking_a_removed_files_id_says_so_in_the_ledger(tmp_path):
    archive, out = tmp_path / "archive", tmp_path / "out"
    rng = np.random.default_rng(12)
    write_shared_vessel(archive, "ship-r", 0, rng, names=(("zz10.log", 10, 1),))
    _run(archive, out)
    os.remove(archive / "ship-r" / "zz10.log")
    write_shared_vessel(archive, "ship-r", 0, rng, names=(("zz10.nmea", 10, -1),))  # the same id, zz10
    s = _run(archive, out)
    assert s.missing == 1 and s.ingested == 1
    files = _q(out, "SELECT path, status, reason FROM files WHERE role = 'trial'").set_index("path")
    assert files.loc["ship-r/zz10.log", "status"] == "missing"
    assert "is now used by ship-r/zz10.nmea" in files.loc["ship-r/zz10.log", "reason"]
    trial = _q(out, "SELECT trial_id, path, in_archive FROM trials")
    assert list(trial.itertuples(index=False, name=None)) == [("zz10", "ship-r/zz10.nmea", True)]
    assert _failed_checks(out) == {}


# --------------------------------------------------------------------------- migration

def _v1_database(path: Path) -> None:
    con = duckdb.connect(str(path))
    for stmt in duckdb.extract_statements(V1_SCHEMA.read_text()):
        con.execute(stmt)
    con.execute("INSERT INTO schema_meta VALUES ('version', '1')")
    con.execute("INSERT INTO files (path, vessel_id, trial_id, role, sha256, size_bytes, mtime_ns, config_hash, "
                "status) VALUES ('ship0/zz10.nmea', 'ship0', 'zz10', 'trial', 'abc', 10, 1, 'h', 'ingested')")
    con.execute("INSERT INTO trials (trial_id, vessel_id, path, kind, duration_s, sample_rate_hz, n_samples, "
                "source_format, in_archive, normalized_path) VALUES ('zz10', 'ship0', 'ship0/zz10.nmea', "
                "'zigzag', 600, 1, 601, 'nmea_tag', true, 'normalized/vessel_id=ship0/trial_id=zz10.parquet')")
    con.execute("INSERT INTO zigzag_periods (vessel_id, trial_id, reversal, side, t_execute_s, rudder_level_deg, "
                "rudder_rate_deg_s) VALUES ('ship0', 'zz10', 0, 1, 30, 10, 2.32), ('ship0', 'zz10', 1, -1, 70, -10, 2.32)")
    con.execute("INSERT INTO zigzag_characteristics (vessel_id, trial_id, kind, rudder_nominal_deg, "
                "trigger_nominal_deg, first_side, psi0_deg, n_executes, n_periods) "
                "VALUES ('ship0', 'zz10', 'zigzag', 10, 10, 1, 35, 7, 3)")
    con.execute("INSERT INTO kt_estimates (vessel_id, trial_id, method, \"K\", \"T\", status) VALUES "
                "('ship0', 'zz10', 'output_error', 0.1023, 43.0, 'ok'), ('ship0', 'zz10', 'exact_match', 0.1, 42.0, 'ok')")
    con.execute("INSERT INTO criterion (criterion_id, vessel_id, trial_id, scope, \"constraint\", variant, segment, "
                "J, status) VALUES ('ship0/zz10/record/constant_speed/raw/0', 'ship0', 'zz10', 'record', "
                "'constant_speed', 'raw', 0, 1.5, 'ok')")
    con.close()


def _primary_keys(con) -> dict[str, str]:
    return {t: c.replace('"', "") for t, c in con.execute(
        "SELECT table_name, constraint_text FROM duckdb_constraints() WHERE constraint_type = 'PRIMARY KEY'").fetchall()}


def test_a_version_1_database_migrates_to_pair_keys(tmp_path):
    path = tmp_path / "fleet.duckdb"
    _v1_database(path)
    con = duckdb.connect(str(path))
    assert _primary_keys(con)["trials"] == "PRIMARY KEY(trial_id)"
    before = {t: con.execute(f"SELECT * FROM {t} ORDER BY ALL").df()
              for t in ("files", "trials", "zigzag_periods", "zigzag_characteristics", "kt_estimates", "criterion")}
    con.close()
    con = db.open_database(path)
    try:
        assert db.current_version(con) == db.SCHEMA_VERSION == 9  # 1 -> 2 -> ... -> 9 in one open
        pk = _primary_keys(con)
        assert pk["trials"] == "PRIMARY KEY(vessel_id, trial_id)"
        assert pk["zigzag_periods"] == "PRIMARY KEY(vessel_id, trial_id, reversal)"
        assert pk["zigzag_characteristics"] == "PRIMARY KEY(vessel_id, trial_id)"
        assert pk["kt_estimates"] == "PRIMARY KEY(vessel_id, trial_id, method)"
        # version 3 renamed criterion."constraint" (speed_constraint), added trials.loading, notes and
        # made trials.trial_date a DATE (NULL in this row, before and after)
        renamed = {"criterion": {"constraint": "speed_constraint"}}
        # version 4 added the measured trigger, approach speed and full-scale K, T (NULL until re-read)
        v4 = {"trials": ["trigger_measured_deg", "approach_speed_mps", "approach_speed_source"],
              "zigzag_characteristics": ["trigger_measured_deg"],
              "kt_estimates": ["speed_mps", "K_full_scale", "T_full_scale"]}
        # version 7 pinned each normalized Parquet by its hash (issue #26; NULL until re-written)
        v4["trials"] += ["normalized_sha256", "normalized_size", "normalized_mtime_ns", "normalized_problem"]
        for t, cols in v4.items():
            assert con.execute(f"SELECT count(*) FROM {t} WHERE " + " OR ".join(f"{c} IS NOT NULL" for c in cols)
                               ).fetchone()[0] == 0
        # version 5 added criterion.kt_source (issue #23; NULL until re-read), version 6 files.etag
        # (issue #25; NULL: a local archive's files)
        assert con.execute("SELECT count(*) FROM criterion WHERE kt_source IS NOT NULL").fetchone()[0] == 0
        assert con.execute("SELECT count(*) FROM files WHERE etag IS NOT NULL").fetchone()[0] == 0
        # version 8 added a record's manoeuvres (issue #21): file_trial_id = trial_id on the migrated rows
        v8 = {"trials": ["file_trial_id", "manoeuvre", "record_t0_s", "record_t1_s", "speed_p90_mps",
                         "speed_positions_mps", "speed_unit_problem"],
              "zigzag_characteristics": ["base_course_from", "max_hole_s"], "kt_estimates": ["kt_ratio_predicted"]}
        assert con.execute("SELECT count(*) FROM trials WHERE file_trial_id IS DISTINCT FROM trial_id").fetchone()[0] == 0
        added = {"trials": ["loading", "notes", "trial_date", *v4["trials"], *v8["trials"]],
                 "zigzag_characteristics": v4["zigzag_characteristics"] + v8["zigzag_characteristics"],
                 "kt_estimates": v4["kt_estimates"] + v8["kt_estimates"],
                 "criterion": ["kt_source"], "files": ["etag"]}
        assert con.execute("SELECT count(*) FROM trials WHERE trial_date IS NOT NULL").fetchone()[0] == 0
        for t, df in before.items():
            after = con.execute(f"SELECT * FROM {t} ORDER BY ALL").df().drop(columns=added.get(t, []))
            expected = df.rename(columns=renamed.get(t, {})).drop(columns=added.get(t, []), errors="ignore")
            pd.testing.assert_frame_equal(after, expected, obj=t)
        # units survive as column comments; views still resolve
        assert con.execute("SELECT comment FROM duckdb_columns() WHERE table_name = 'trials' "
                           "AND column_name = 'duration_s'").fetchone()[0] == "[s]"
        db.apply_views(con)
        assert con.execute("SELECT n_trials FROM vessel_summary").fetchall() == []  # no vessels row
        # the same trial id in another vessel is now a different trial; the same pair is not
        con.execute("INSERT INTO kt_estimates (vessel_id, trial_id, method, status) "
                    "VALUES ('ship1', 'zz10', 'output_error', 'ok')")
        with pytest.raises(duckdb.ConstraintException):
            con.execute("INSERT INTO kt_estimates (vessel_id, trial_id, method, status) "
                        "VALUES ('ship0', 'zz10', 'output_error', 'ok')")
    finally:
        con.close()
    # a second open is a no-op
    con = db.open_database(path)
    try:
        assert con.execute("SELECT count(*) FROM zigzag_periods").fetchone()[0] == 2
    finally:
        con.close()


def test_a_failed_migration_leaves_the_version_1_database_untouched(tmp_path, monkeypatch):
    path = tmp_path / "fleet.duckdb"
    _v1_database(path)
    bad = broken_migration(resources.SQL_DIR, tmp_path / "sql", 1)
    with pytest.raises(duckdb.CatalogException):
        db.open_database(path, sql_dir=bad)
    con = duckdb.connect(str(path))
    try:
        assert db.current_version(con) == 1
        assert _primary_keys(con)["trials"] == "PRIMARY KEY(trial_id)"
        assert con.execute("SELECT count(*) FROM kt_estimates").fetchone()[0] == 2
    finally:
        con.close()


# --------------------------------------------------------------------------- scan robustness

def test_a_240_character_file_name_is_ingested(tmp_path):
    archive, out = tmp_path / "archive", tmp_path / "out"
    long = "zz10_" + "x" * 230 + ".nmea"  # 240 characters, legal (NAME_MAX 255)
    assert len(long) == 240
    write_shared_vessel(archive, "ship-l", 0, np.random.default_rng(2), names=((long, 10, 1),))
    s = _run(archive, out, traces="all")
    assert s.rejected == 0 and s.ingested == 1, s.rejects
    row = _q(out, "SELECT trial_id, normalized_path, trace_path FROM trials").iloc[0]
    assert row.trial_id == long[:-5]
    for rel in (row.normalized_path, row.trace_path):
        assert (out / rel).is_file() and len(Path(rel).name.encode()) <= names.COMPONENT_BUDGET
    assert _failed_checks(out) == {}
    # every temporary name stays under the limit, however long the final name
    for n in (10, 200, 255):
        p = tmp_path / ("é" * (n // 2))
        assert len(names.temp_path(p).name.encode()) <= names.NAME_MAX
    assert names.id_component("a/b%c") == "a%2Fb%25c"
    assert names.id_component("y" * 300) != names.id_component("y" * 301)


def test_dangling_links_and_fifos_are_rejected_in_the_ledger_never_opened(tmp_path):
    archive, out = tmp_path / "archive", tmp_path / "out"
    write_shared_vessel(archive, "ship-f", 0, np.random.default_rng(3), names=(("zz10.nmea", 10, 1),))
    v = archive / "ship-f"
    os.symlink(v / "gone.nmea", v / "dangling.nmea")
    os.mkfifo(v / "pipe.nmea")
    os.mkfifo(v / "zz10.toml.fifo")
    os.symlink(v, v / "loop")  # a link to a folder inside a vessel: not followed
    write_shared_vessel(tmp_path / "elsewhere", "ship-g", 1, np.random.default_rng(5), names=(("zz10.nmea", 10, 1),))
    os.symlink(tmp_path / "elsewhere" / "ship-g", archive / "ship-g")  # a linked vessel folder: followed
    os.symlink(tmp_path / "nowhere", archive / "ship-x")  # a dangling link at the top
    shutil.copy(v / "zz10.nmea", v / "zz11.nmea")
    os.mkfifo(v / "zz11.toml")  # a FIFO where a sidecar would be: not read either
    # in a subprocess: opening a FIFO would block forever, the timeout turns that into a failure
    r = subprocess.run([sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out), "-q",
                        "--no-gaps", "--traces", "none", "--executor", "serial"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    files = _q(out, "SELECT path, status, reason FROM files").set_index("path")
    assert files.loc["ship-f/dangling.nmea", "reason"].startswith("io_error: ship-f/dangling.nmea: a symbolic link")
    assert files.loc["ship-f/pipe.nmea", "reason"].startswith("not_a_regular_file: ship-f/pipe.nmea: a FIFO")
    assert files.loc["ship-f/zz10.toml.fifo", "reason"].startswith("not_a_regular_file")
    assert files.loc["ship-f/loop", "reason"].startswith("not_a_regular_file: ship-f/loop: a symbolic link to a folder")
    assert files.loc["ship-f/zz10.nmea", "status"] == "ingested"
    assert files.loc["ship-f/zz11.nmea", "status"] == "ingested"  # read without a sidecar
    assert files.loc["ship-f/zz11.toml", "reason"].startswith("not_a_regular_file: ship-f/zz11.toml: a FIFO")
    assert files.loc["ship-g/zz10.nmea", "status"] == "ingested"
    assert files.loc["ship-x", "reason"].startswith("io_error: ship-x: a symbolic link")
    assert set(files.status) == {"ingested", "rejected"}
    assert _failed_checks(out) == {}


def _as_nobody():
    os.setgroups([])
    os.setgid(65534)
    os.setuid(65534)


def _root_without_dac_override():
    """Root without CAP_DAC_OVERRIDE / CAP_DAC_READ_SEARCH (dropped from the bounding set before
    exec): file modes apply to it like to any user, so mode 000 cannot be read."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH (linux/capability.h)
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _unprivileged(tmp: Path):
    """A preexec_fn under which the file modes bind (or None, and why not)."""
    if os.geteuid() != 0:
        return (lambda: None), "already unprivileged"
    probe_file = tmp / "probe-000"
    probe_file.write_text("x")
    probe_file.chmod(0o000)
    code = (f"import seatrial\ntry:\n    open({str(probe_file)!r}).read()\nexcept PermissionError:\n"
            f"    raise SystemExit(7)\n")
    why = []
    for fn, name in ((_as_nobody, "uid 65534"), (_root_without_dac_override, "root without CAP_DAC_OVERRIDE")):
        try:
            r = subprocess.run([sys.executable, "-c", code], preexec_fn=fn, capture_output=True, text=True,
                               cwd=tmp, timeout=120)
        except OSError as exc:
            why.append(f"{name}: {exc}")
            continue
        if r.returncode == 7:
            return fn, name
        why.append(f"{name}: rc {r.returncode} {r.stderr.strip()[-150:]}")
    return None, "; ".join(why)


@pytest.mark.slow
def test_an_unreadable_file_is_rejected_alone_and_the_run_goes_on():
    tmp = Path(tempfile.mkdtemp(prefix="seatrial-unreadable-", dir="/tmp"))
    tmp.chmod(0o755)
    try:
        preexec, who = _unprivileged(tmp)
        if preexec is None:
            pytest.skip(f"no unprivileged execution possible here ({who}): mode 000 cannot be tested")
        archive, out = tmp / "archive", tmp / "out"
        write_shared_vessel(archive, "ship-u", 0, np.random.default_rng(4),
                            names=(("zz10.nmea", 10, 1), ("zz20.log", 20, -1)))
        for p in [archive, *archive.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)
        (archive / "ship-u" / "zz20.log").chmod(0o000)
        out.mkdir()
        out.chmod(0o777)
        cmd = [sys.executable, "-m", "seatrial", "run", str(archive), "--out", str(out), "-q",
               "--no-gaps", "--traces", "none", "--executor", "serial"]
        env = dict(os.environ, HOME=str(tmp))
        r = subprocess.run(cmd, preexec_fn=preexec, capture_output=True, text=True,
                           timeout=300, env=env, cwd=tmp)
        assert r.returncode == 0, f"as {who}: {r.stderr}"
        files = _q(out, "SELECT path, status, reason FROM files").set_index("path")
        assert files.loc["ship-u/zz20.log", "status"] == "rejected"
        assert files.loc["ship-u/zz20.log", "reason"] == "io_error: ship-u/zz20.log: permission denied"
        assert files.loc["ship-u/zz10.nmea", "status"] == "ingested"
        assert list(_q(out, "SELECT trial_id FROM trials").trial_id) == ["zz10"]
        # made readable again (chmod keeps the mtime): the next run retries and ingests it
        (archive / "ship-u" / "zz20.log").chmod(0o644)
        r = subprocess.run(cmd, preexec_fn=preexec, capture_output=True, text=True,
                           timeout=300, env=env, cwd=tmp)
        assert r.returncode == 0, r.stderr
        assert sorted(_q(out, "SELECT trial_id FROM trials").trial_id) == ["zz10", "zz20"]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------- vessel.toml breaks

def test_a_vessel_toml_that_breaks_takes_its_vessel_level_results_away(tmp_path):
    archive, out = tmp_path / "archive", tmp_path / "out"
    rng = np.random.default_rng(9)
    zz = (("zz10s.nmea", 10, 1), ("zz10p.log", 10, -1))
    write_shared_vessel(archive, "ship-a", 0, rng, names=zz)
    write_shared_vessel(archive, "ship-b", 1, rng, names=zz)
    _run(archive, out, gaps=True)
    vessel_tables = {"weighting_factors": "TRUE", "criterion": "trial_id IS NULL", "model_gaps": "TRUE",
                     "gap_narratives": "TRUE"}

    def counts(vid):
        return {t: _q(out, f"SELECT count(*) FROM {t} WHERE vessel_id = ? AND {w}", [vid]).iloc[0, 0]
                for t, w in vessel_tables.items()}

    assert all(n > 0 for n in counts("ship-a").values()), counts("ship-a")
    b_before = {t: df[df.vessel_id == "ship-b"].reset_index(drop=True) for t, df in snapshot(out).items()
                if "vessel_id" in df.columns and t != "files"}
    (archive / "ship-a" / "vessel.toml").write_text("name = 'ship-a'\nlpp_m = [oops\n")
    s = _run(archive, out, gaps=True)
    assert counts("ship-a") == {t: 0 for t in vessel_tables}
    assert _q(out, "SELECT count(*) FROM trials WHERE vessel_id = 'ship-a'").iloc[0, 0] == 0
    files = _q(out, "SELECT path, status, reason FROM files WHERE vessel_id = 'ship-a' "
                    "AND role <> 'sidecar'").set_index("path")
    assert len(files) == 3 and (files.status == "rejected").all()
    assert files.loc["ship-a/vessel.toml", "reason"].startswith("invalid_vessel_toml")
    after = snapshot(out)
    for t, df in b_before.items():
        pd.testing.assert_frame_equal(after[t][after[t].vessel_id == "ship-b"].reset_index(drop=True), df,
                                      obj=f"ship-b rows of {t}")
    assert s.failed_checks == [] and _failed_checks(out) == {}
