"""The SQL surface (issue #13 item 2): comments and the data dictionary, the staging views, names
that need no quoting, schema 3 and its migration, the IMO verdict and K'/T' trend views, the
criterion comparison per record kind, and `seatrial query` / `seatrial sql` with unrounded
csv / json / parquet output and parameters.

Truths: sample_trials/README.md ("Vessels and true parameters": K', T' per vessel, the sidecar
dates and notes of sample_trials/*/*.toml), the raw tables recomputed in pandas (never through
the view under test), and DuckDB's own catalog (duckdb_keywords(), duckdb_tables(), ...).
"""

from __future__ import annotations

import io
import json
import math
import re
import shutil
from pathlib import Path

import duckdb
import pandas as pd
import pyarrow.parquet as pq
import pytest
from helpers import broken_migration
from typer.testing import CliRunner

from seatrial.cli import app
from seatrial.common import resources
from seatrial.run.jobs import RunOptions
from seatrial.store import checks, db, queries, schema_doc

REPO = Path(__file__).resolve().parents[2]
SQL_DIR = resources.SQL_DIR
V2_SCHEMA = Path(__file__).resolve().parents[1] / "data" / "schema_v2.sql"

# sample_trials/README.md "Vessels and true parameters": K', T' [-]; sidecar dates (sample_trials/*/*.toml)
TRUE_KT = {"cargo-a": (2.0, 2.2), "tanker-b": (1.8, 3.0), "tanker-c": (1.6, 3.8), "container-d": (2.6, 1.6)}
SIDECAR_DATE = {"cargo-a": "2026-03-02", "tanker-b": "2026-03-09", "tanker-c": "2026-03-16",
                "container-d": "2026-03-23"}
SIDECAR_NOTES = "simulated (seatrial.sim.sample_archive)"
N_ZIGZAGS = 16  # 4 vessels x (2 x 10/10 + 2 x 20/20), sample_trials/README.md "Trials"

runner = CliRunner()


@pytest.fixture(scope="module")
def out(sample_run) -> Path:
    return Path(sample_run[0])


@pytest.fixture()
def con(out):
    c = db.connect(out / "fleet.duckdb", read_only=True)
    yield c
    c.close()


@pytest.fixture()
def writable(out, tmp_path):
    """A writable copy of the sample output folder's database (the session one stays untouched)."""
    dst = tmp_path / "out"
    dst.mkdir()
    shutil.copy(out / "fleet.duckdb", dst / "fleet.duckdb")
    return dst


def _fresh(tmp_path):
    c = db.open_database(tmp_path / "fresh.duckdb")
    db.apply_views(c)
    return c


# --------------------------------------------------------------------------- comments, dictionary, names

def test_every_table_and_view_has_a_comment(tmp_path):
    c = _fresh(tmp_path)
    try:
        tables = c.execute("SELECT table_name, comment FROM duckdb_tables() WHERE NOT internal").fetchall()
        views = c.execute("SELECT view_name, comment FROM duckdb_views() WHERE NOT internal").fetchall()
    finally:
        c.close()
    assert len(tables) >= 15 and {"j_ranking", "gap_parameters", "zigzag_trials", "turning_trials"} <= {n for n, _ in views}
    assert [n for n, cm in tables + views if not (cm and len(cm) > 20)] == []


# a column whose name ends in a unit must say the unit in brackets in its comment
UNIT_SUFFIXES = {"_deg": "[deg", "_s": "[s", "_m": "[m", "_mps": "[m/s", "_kn": "[kn", "_hz": "[Hz",
                 "_deg_s": "[deg/s", "_m2": "[m^2", "_ns": "[ns"}


def test_every_column_of_every_table_and_view_has_a_comment(tmp_path):
    """Issue #24 item 7: every column explained, read back from duckdb_columns(). The failure
    names each column without a comment and where its comment goes (other helpers add columns
    at the same time: they learn from this message which of theirs lacks one)."""
    from seatrial.store import comments

    c = _fresh(tmp_path)
    try:
        missing = comments.missing_comments(c)
        rows = c.execute("SELECT table_name, column_name, comment FROM duckdb_columns() "
                         "WHERE schema_name = 'main' AND NOT internal").fetchall()
    finally:
        c.close()
    assert missing == [], (f"{len(missing)} column(s) without a comment: {', '.join(missing)}; "
                           f"{comments.MISSING_HINT}")
    assert len(rows) > 300   # the 14 tables and the views, not an empty catalog
    no_unit = []
    for table, col, comment in rows:
        suffix = max((s for s in UNIT_SUFFIXES if col.endswith(s)), key=len, default=None)
        if suffix and UNIT_SUFFIXES[suffix] not in comment:
            no_unit.append(f"{table}.{col} ({comment!r} lacks {UNIT_SUFFIXES[suffix]}])")
    assert no_unit == [], "units belong in the comment, in brackets: " + "; ".join(no_unit)


def test_a_view_column_comment_names_a_real_column(tmp_path):
    """A `-- column` line for a column the view does not have is an error naming it (a renamed
    column must not keep a stale comment); a column passed through keeps its source's comment."""
    from seatrial.store import comments

    c = _fresh(tmp_path)
    try:
        bad = "-- a view\n-- column no_such_column: [deg] x\nCREATE OR REPLACE VIEW v_bad AS SELECT vessel_id FROM vessels"
        c.execute(bad)
        with pytest.raises(ValueError, match="no_such_column"):
            comments.comment_view(c, "v_bad", bad)
        c.execute("CREATE OR REPLACE VIEW v_ok AS SELECT lpp_m FROM vessels")
        comments.comment_view(c, "v_ok", "-- lengths\nCREATE OR REPLACE VIEW v_ok AS SELECT lpp_m FROM vessels")
        got = c.execute("SELECT comment FROM duckdb_columns() WHERE table_name = 'v_ok'").fetchone()[0]
    finally:
        c.close()
    assert got == "length between perpendiculars [m]"


def test_schema_doc_is_generated_from_the_database_and_current(tmp_path, monkeypatch):
    text = schema_doc.render_fresh()
    committed = (REPO / "docs" / "schema.md").read_text()
    assert text == committed, "docs/schema.md is stale: python -m seatrial.store.schema_doc docs/schema.md"
    # it is the catalog's text, not a copy of the SQL files: a column comment and a view comment
    assert "| `trial_date` | DATE | yes |  | sidecar `date` (YYYY-MM-DD), when given |" in text
    assert "### view `usable_estimates`" in text and "### table `runs`" in text
    assert schema_doc.main([str(tmp_path / "s.md")]) == 0
    assert (tmp_path / "s.md").read_text() == committed
    # an option is a usage error, not a file name (a file named `--help` was once committed)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    assert schema_doc.main(["--help"]) == 2 and list(cwd.iterdir()) == []


def test_no_name_needs_quoting_or_collides(tmp_path):
    c = _fresh(tmp_path)
    try:
        reserved = {r[0] for r in c.execute(
            "SELECT keyword_name FROM duckdb_keywords() WHERE keyword_category = 'reserved'").fetchall()}
        relations = {r[0] for r in c.execute(
            "SELECT table_name FROM duckdb_tables() WHERE NOT internal UNION "
            "SELECT view_name FROM duckdb_views() WHERE NOT internal").fetchall()}
        columns = c.execute("SELECT table_name, column_name FROM duckdb_columns() WHERE NOT internal").fetchall()
    finally:
        c.close()
    assert "constraint" in reserved  # the name the criterion tables used to carry
    bad = [(t, col) for t, col in columns
           if col.lower() in reserved or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", col) or col in relations]
    assert bad == []
    assert [n for n in relations if n.lower() in reserved] == []


def test_the_ok_filter_and_the_zigzag_type_are_derived_once():
    files = sorted(p for p in SQL_DIR.glob("*/*.sql") if p.parent.name in ("views", "queries", "checks"))
    ok_filter = [p.name for p in files
                 if re.search(r"FROM\s+kt_estimates[\s\S]*status\s*=\s*'ok'", p.read_text())]
    # kt_positive checks the status column itself (ok rows sane, other rows with a reason)
    assert ok_filter == ["kt_positive.sql", "usable_estimates.sql"]
    zz_type = [p.name for p in files
               if re.search(r"printf\(|round\(\s*\w*\.?rudder_nominal_deg", p.read_text())]
    assert zz_type == ["zigzag_trials.sql"]
    for name in ("hull_form_comparison", "trial_outliers", "vessel_summary", "kt_trend"):
        assert "usable_estimates" in (SQL_DIR / "views" / f"{name}.sql").read_text(), name


def test_checks_run_on_a_database_without_views(tmp_path):
    # the checks read the staging views; a schema-only database (no apply_views) still checks,
    # read-only, without writing the views into the file
    path = tmp_path / "fleet.duckdb"
    db.open_database(path).close()
    c = db.connect(path, read_only=True)
    try:
        assert all(r.passed for r in checks.run_checks(c))
    finally:
        c.close()
    c = db.connect(path, read_only=True)
    try:
        assert c.execute("SELECT count(*) FROM duckdb_views() WHERE NOT internal").fetchone()[0] == 0
    finally:
        c.close()


# --------------------------------------------------------------------------- schema 3 and the migration

def _v2_database(path: Path) -> None:
    """A version-2 database: the DDL of schema 2 (tests/data/schema_v2.sql) and rows the v2 code wrote."""
    con = duckdb.connect(str(path))
    for stmt in duckdb.extract_statements(V2_SCHEMA.read_text()):
        con.execute(stmt)
    con.execute("INSERT INTO schema_meta VALUES ('version', '2')")
    con.execute("INSERT INTO vessels (vessel_id, name, hull_form, lpp_m, beam_m, draught_m, block_coefficient, "
                "speed_kn, speed_mps, l_over_v_s, rudder_area_m2, rudder_sign, config_sha256) VALUES "
                "('ship0', 'Ship 0', 'cargo', 150, 21, 8.6, 0.7, 14.91, 7.67, 19.56, 26, 'starboard', 'h')")
    for tid, date in (("zz10", "2026-03-02"), ("zz20", "2026-03-09T10:30"), ("zz30", None)):
        con.execute("INSERT INTO trials (trial_id, vessel_id, path, kind, duration_s, sample_rate_hz, n_samples, "
                    "source_format, rudder_nominal_deg, trigger_nominal_deg, trial_date, in_archive, "
                    "normalized_path) VALUES (?, 'ship0', ?, 'zigzag', 600, 1, 601, 'nmea_tag', 10, 10, ?, true, ?)",
                    [tid, f"ship0/{tid}.nmea", date, f"normalized/vessel_id=ship0/trial_id={tid}.parquet"])
    con.execute("INSERT INTO weighting_factors VALUES ('ship0', 'constant_speed', 50, 400, 3000, 0.002, 0.8, "
                "6, 0.2, 0.1, 2.9, 0.3, 1.1, 0.5, 0.7, 0.002, '', NULL)")
    con.execute("INSERT INTO criterion (criterion_id, vessel_id, trial_id, scope, record_kind, \"constraint\", "
                "variant, segment, J, status) VALUES ('ship0/zz10/record/constant_speed/raw/0', 'ship0', 'zz10', "
                "'record', 'zigzag', 'constant_speed', 'raw', 0, 306.25, 'ok')")
    con.execute("INSERT INTO model_gaps (vessel_id, trial_id, step, effect, gap_before_deg, gap_after_deg, "
                "criterion, n_eff) VALUES ('ship0', '', 1, 'neutral_rudder', 6.5, 0.07, -7053.25, 120.5)")
    con.close()


def test_a_version_2_database_migrates_to_3(tmp_path):
    path = tmp_path / "fleet.duckdb"
    _v2_database(path)
    con = db.open_database(path)
    try:
        assert db.current_version(con) == db.SCHEMA_VERSION == 9
        types = dict(con.execute("SELECT column_name, data_type FROM duckdb_columns() "
                                 "WHERE table_name = 'trials'").fetchall())
        assert types["trial_date"] == "DATE" and types["loading"] == types["notes"] == "VARCHAR"
        dates = dict(con.execute("SELECT trial_id, CAST(trial_date AS VARCHAR) FROM trials").fetchall())
        assert dates == {"zz10": "2026-03-02", "zz20": "2026-03-09", "zz30": None}  # sidecar date, time dropped
        assert con.execute("SELECT count(*) FROM trials WHERE loading IS NULL AND notes IS NULL").fetchone()[0] == 3
        assert con.execute("SELECT speed_constraint, J FROM criterion").fetchall() == [("constant_speed", 306.25)]
        assert con.execute("SELECT speed_constraint, lambda2 FROM weighting_factors").fetchall() == [
            ("constant_speed", 400.0)]
        assert con.execute("SELECT delta_bic, n_eff FROM model_gaps").fetchall() == [(-7053.25, 120.5)]
        pk = {t: c for t, c in con.execute("SELECT table_name, constraint_text FROM duckdb_constraints() "
                                             "WHERE constraint_type = 'PRIMARY KEY'").fetchall()}
        assert pk["trials"] == "PRIMARY KEY(vessel_id, trial_id)"
        assert pk["weighting_factors"] == "PRIMARY KEY(vessel_id, speed_constraint)"
        # comments of the renamed and new columns, views on the new names, healthy checks
        assert con.execute("SELECT comment FROM duckdb_columns() WHERE table_name = 'model_gaps' "
                           "AND column_name = 'delta_bic'").fetchone()[0].startswith("delta BIC")
        db.apply_views(con)
        assert con.execute("SELECT zigzag, trial_date::VARCHAR FROM zigzag_trials ORDER BY trial_id").fetchall() == [
            ("10/10", "2026-03-02"), ("10/10", "2026-03-09"), ("10/10", None)]
        assert con.execute("SELECT verdict FROM vessel_imo_verdict").fetchall() == [("not assessed",)]
        assert "criterion_j_nonnegative" in {r.name for r in checks.run_checks(con)}
    finally:
        con.close()
    con = db.open_database(path)  # a second open is a no-op
    try:
        assert con.execute("SELECT count(*) FROM trials").fetchone()[0] == 3
    finally:
        con.close()


def test_a_failed_migration_leaves_the_version_2_database_untouched(tmp_path):
    path = tmp_path / "fleet.duckdb"
    _v2_database(path)
    bad = broken_migration(resources.SQL_DIR, tmp_path / "sql", 2)
    with pytest.raises(duckdb.CatalogException):
        db.open_database(path, sql_dir=bad)
    con = duckdb.connect(str(path))
    try:
        assert db.current_version(con) == 2
        assert con.execute('SELECT "constraint" FROM criterion').fetchall() == [("constant_speed",)]
        assert con.execute("SELECT trial_date FROM trials WHERE trial_id = 'zz20'").fetchone()[0] == "2026-03-09T10:30"
    finally:
        con.close()


# --------------------------------------------------------------------------- stored sidecar facts

def test_trials_store_the_sidecar_date_loading_and_notes(con, tmp_path):
    rows = con.execute("SELECT vessel_id, trial_date, notes, loading FROM trials").fetchall()
    assert len(rows) == 20
    for vid, date, notes, loading in rows:
        assert str(date) == SIDECAR_DATE[vid] and notes == SIDECAR_NOTES and loading is None
    assert con.execute("SELECT data_type FROM duckdb_columns() WHERE table_name = 'trials' "
                       "AND column_name = 'trial_date'").fetchone()[0] == "DATE"
    # a sidecar that gives the loading condition: it lands in trials.loading, and the trend tells it apart
    from seatrial.run import driver

    src, vessel = REPO / "sample_trials" / "cargo-a", tmp_path / "archive" / "cargo-a"
    vessel.mkdir(parents=True)
    for name in ("vessel.toml", "cargo-a-zz10-stbd.nmea", "cargo-a-zz10-stbd.toml"):
        shutil.copy(src / name, vessel / name)
    archive = vessel.parent
    side = vessel / "cargo-a-zz10-stbd.toml"
    side.write_text(side.read_text() + 'loading = "ballast, trim 1.2 m by the stern"\n')
    out = tmp_path / "out"
    s = driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", gaps=False))
    assert s.ingested == 1, s.rejects
    c = db.connect(out / "fleet.duckdb", read_only=True)
    try:
        assert c.execute("SELECT loading, notes, trial_date::VARCHAR FROM trials").fetchall() == [
            ("ballast, trim 1.2 m by the stern", SIDECAR_NOTES, "2026-03-02")]
        assert c.execute("SELECT loading FROM kt_trend").fetchall() == [("ballast, trim 1.2 m by the stern",)] * 3
    finally:
        c.close()


# --------------------------------------------------------------------------- staging and new views

def test_staging_views_on_the_sample(con):
    z = con.execute("SELECT * FROM zigzag_trials").df()
    assert len(z) == N_ZIGZAGS
    # the file names carry the nominal type (sample_trials/README.md "Trials": zz10 = 10/10, zz20 = 20/20)
    assert all(row.zigzag == ("10/10" if "-zz10-" in row.trial_id else "20/20") for row in z.itertuples())
    u = con.execute("SELECT * FROM usable_estimates").df()
    raw = con.execute("SELECT vessel_id, trial_id, method, K_prime FROM kt_estimates WHERE status = 'ok'").df()
    assert len(u) == len(raw) == 3 * N_ZIGZAGS
    oe = u[u.method == "output_error"]
    for vid, (kp, tp) in TRUE_KT.items():
        part = oe[oe.vessel_id == vid]
        assert len(part) == 4 and set(part.hull_form) != {None}
        assert part.K_prime.to_numpy() == pytest.approx(kp, rel=0.01)  # the simulated truth, README.md
        assert part.T_prime.to_numpy() == pytest.approx(tp, rel=0.01)
        assert {str(d)[:10] for d in part.trial_date} == {SIDECAR_DATE[vid]}


def test_vessel_imo_verdict_on_the_sample(con):
    v = con.execute("SELECT * FROM vessel_imo_verdict ORDER BY vessel_id").df().set_index("vessel_id")
    c = con.execute("SELECT vessel_id, trial_id, imo_pass, imo_first_limit_deg - imo_first_overshoot_deg AS m1, "
                    "imo_second_limit_deg - imo_second_overshoot_deg AS m2 FROM zigzag_characteristics").df()
    c["margin"] = [min(a, b) if not math.isnan(b) else a for a, b in zip(c.m1, c.m2.astype(float))]
    assert sorted(v.index) == sorted(TRUE_KT)
    for vid, part in c.groupby("vessel_id"):
        row = v.loc[vid]
        n_failed = int((part.imo_pass == False).sum())  # noqa: E712 (a nullable column)
        assert (row.n_zigzags, row.n_failed, row.n_passed, row.n_not_assessed) == (
            4, n_failed, int((part.imo_pass == True).sum()), int(part.imo_pass.isna().sum()))  # noqa: E712
        assert row.verdict == ("fail" if n_failed else "pass")
        assert row.worst_margin_deg == part.margin.min()  # exact: the same doubles subtracted
        assert row.worst_trial_id == part.trial_id[part.margin.idxmin()]
        assert (row.worst_margin_deg < 0) == (row.verdict == "fail")  # margin = limit - overshoot
    # on this sample the two small fast ships overshoot the 20/20 limit (25 deg), the tankers pass
    assert dict(v.verdict) == {"cargo-a": "fail", "container-d": "fail", "tanker-b": "pass", "tanker-c": "pass"}
    assert set(v.failed_zigzags.dropna()) == {"20/20"}


def test_vessel_imo_verdict_without_zigzags_is_not_assessed(writable):
    c = duckdb.connect(str(writable / "fleet.duckdb"))
    try:
        c.execute("INSERT INTO vessels SELECT * REPLACE ('bulker-x' AS vessel_id) FROM vessels "
                  "WHERE vessel_id = 'tanker-c'")
        c.execute("UPDATE zigzag_characteristics SET imo_pass = NULL WHERE vessel_id = 'tanker-b'")
        rows = dict(c.execute("SELECT vessel_id, verdict FROM vessel_imo_verdict").fetchall())
        assert rows["bulker-x"] == "not assessed" and rows["tanker-b"] == "not assessed"
        # a trial without a verdict (the pond's unsteady approaches) has overshoots but no margin:
        # the run summary printed "IMO n/a, worst margin +18.3" for the pond model
        margins = dict(c.execute("SELECT vessel_id, worst_margin_deg FROM vessel_imo_verdict").fetchall())
        assert margins["tanker-b"] is None and margins["tanker-c"] is not None
        assert c.execute("SELECT imo_verdict, imo_not_assessed FROM vessel_summary "
                         "WHERE vessel_id = 'tanker-b'").fetchall() == [("not assessed", 4)]
    finally:
        c.close()


def test_kt_trend_on_the_sample(con):
    t = con.execute("SELECT * FROM kt_trend WHERE method = 'output_error'").df()
    assert len(t) == 8  # 4 vessels x 2 zigzag types, one date each
    for row in t.itertuples():
        kp, tp = TRUE_KT[row.vessel_id]
        assert str(row.trial_date)[:10] == SIDECAR_DATE[row.vessel_id] and row.n_trials == 2
        assert row.K_prime_median == pytest.approx(kp, rel=0.01)
        assert row.T_prime_median == pytest.approx(tp, rel=0.01)
        assert pd.isna(row.T_prime_change)  # a first date has no change


def test_kt_trend_tells_how_t_prime_changed_between_dates(writable):
    c = duckdb.connect(str(writable / "fleet.duckdb"))
    try:
        # the starboard-first trials of tanker-b are re-dated a month later with a 10 % larger T'
        c.execute("UPDATE trials SET trial_date = DATE '2026-04-09' WHERE vessel_id = 'tanker-b' "
                  "AND trial_id LIKE '%-stbd'")
        c.execute("UPDATE kt_estimates SET T_prime = T_prime * 1.1 WHERE vessel_id = 'tanker-b' "
                  "AND trial_id LIKE '%-stbd'")
        raw = dict(c.execute("SELECT trial_id, T_prime FROM kt_estimates WHERE vessel_id = 'tanker-b' "
                             "AND method = 'output_error'").fetchall())
        t = c.execute("SELECT zigzag, trial_date::VARCHAR, T_prime_median, T_prime_change FROM kt_trend "
                      "WHERE vessel_id = 'tanker-b' AND method = 'output_error' ORDER BY zigzag, trial_date").fetchall()
    finally:
        c.close()
    exp = []
    for zz, n in (("10/10", "zz10"), ("20/20", "zz20")):
        port, stbd = raw[f"tanker-b-{n}-port"], raw[f"tanker-b-{n}-stbd"]
        exp += [(zz, "2026-03-09", port, None), (zz, "2026-04-09", stbd, stbd - port)]
    assert t == exp


def test_compare_criterion_takes_medians_per_record_kind(out, con):
    df = queries.run_query("compare_criterion", out)
    crit = con.execute("SELECT vessel_id, speed_constraint, record_kind, J FROM criterion "
                       "WHERE scope = 'record' AND status = 'ok' AND variant = 'raw'").df()
    assert len(df) == 8
    for row in df.itertuples():
        part = crit[(crit.vessel_id == row.vessel_id) & (crit.speed_constraint == row.speed_constraint)]
        zz, ck = part[part.record_kind == "zigzag"].J, part[part.record_kind == "course_keeping"].J
        assert row.n_zigzag_records == len(zz) == 4 and row.n_course_keeping_records == len(ck) >= 1
        assert row.J_zigzag_raw_median == zz.median()
        assert row.J_course_keeping_raw_median == ck.median()
        # why one median over both would mean nothing: on the sample a zigzag's J is 8.8 to 60 times a
        # course-keeping record's (measured: tanker-c 227 vs 25.7 %, cargo-a 306 vs 6.5 %)
        assert row.J_zigzag_raw_median > 5 * row.J_course_keeping_raw_median


# --------------------------------------------------------------------------- query / sql commands

def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_formats_round_trip_unrounded(out, con, tmp_path):
    sql = ("SELECT vessel_id, trial_id, method, K, T, K_prime, T_prime, delta_r FROM kt_estimates "
           "WHERE status = 'ok' ORDER BY vessel_id, trial_id, method")
    ref = con.execute(sql).df()
    # csv
    r = _cli("sql", sql, "--out", out, "--format", "csv")
    assert r.exit_code == 0, r.stderr
    got = pd.read_csv(io.StringIO(r.stdout))
    pd.testing.assert_frame_equal(got, ref, check_exact=True)
    # json, to a file
    r = _cli("sql", sql, "--out", out, "--format", "json", "--output", tmp_path / "k.json")
    assert r.exit_code == 0, r.stderr
    got = pd.DataFrame(json.loads((tmp_path / "k.json").read_text()))
    pd.testing.assert_frame_equal(got, ref, check_exact=True)
    # parquet keeps the database types (DATE stays a date, DOUBLE bit-exact)
    q = "SELECT * FROM kt_trend ORDER BY vessel_id, zigzag, method"
    r = _cli("sql", q, "--out", out, "--format", "parquet", "--output", tmp_path / "t.parquet")
    assert r.exit_code == 0, r.stderr
    assert pq.read_table(tmp_path / "t.parquet").equals(con.sql(q).to_arrow_table())
    # the named queries too: the table format rounds for reading, csv does not
    r = _cli("query", "kt_trend", "--out", out, "--format", "csv")
    t = pd.read_csv(io.StringIO(r.stdout))
    exact = dict(con.execute("SELECT vessel_id || zigzag, T_prime_median FROM kt_trend "
                             "WHERE method = 'output_error'").fetchall())
    assert {a + b: v for a, b, v in zip(t.vessel_id, t.zigzag, t.T_prime_median)} == exact
    assert any(len(repr(v)) > 12 for v in exact.values())  # there are digits a rounding would lose


def test_json_has_dates_nulls_and_no_nan(out):
    r = _cli("query", "kt_trend", "--out", out, "--format", "json", "--param", "vessel=cargo-a")
    rows = json.loads(r.stdout)
    assert {row["trial_date"] for row in rows} == {"2026-03-02"}
    assert all(row["T_prime_change"] is None and row["loading"] is None for row in rows)


def test_a_param_filters_rows(out):
    r = _cli("query", "kt_trend", "--out", out, "--format", "json", "-p", "vessel=tanker-b")
    assert r.exit_code == 0, r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) == 2 and {x["vessel_id"] for x in rows} == {"tanker-b"}
    assert {x["method"] for x in rows} == {"output_error"}  # the declared default
    r = _cli("query", "kt_trend", "--out", out, "--format", "json", "-p", "vessel=tanker-b",
             "-p", "method=journee_quick")
    assert {x["method"] for x in json.loads(r.stdout)} == {"journee_quick"}
    r = _cli("query", "imo_verdicts", "--out", out, "--format", "json", "--param", "verdict=fail")
    assert [x["vessel_id"] for x in json.loads(r.stdout)] == ["cargo-a", "container-d"]
    r = _cli("sql", "SELECT vessel_id FROM vessels WHERE hull_form = $h ORDER BY 1", "--out", out,
             "--format", "csv", "--param", "h=tanker")
    assert r.stdout.split() == ["vessel_id", "tanker-b", "tanker-c"]


def test_bad_params_and_sql_are_clear_errors(out, tmp_path):
    r = _cli("query", "kt_trend", "--out", out, "--param", "vesel=tanker-b")
    assert r.exit_code == 2 and "no parameter vesel" in r.stderr and "vessel" in r.stderr
    r = _cli("query", "kt_trend", "--out", out, "--param", "vessel")
    assert r.exit_code == 2 and "NAME=VALUE" in r.stderr
    r = _cli("query", "kt_trend", "--out", out, "--format", "xlsx")
    assert r.exit_code == 2 and "parquet" in r.stderr
    r = _cli("query", "kt_trend", "--out", out, "--format", "parquet")
    assert r.exit_code == 2 and "--output" in r.stderr
    r = _cli("query", "no_such_query", "--out", out)
    assert r.exit_code == 1 and "no named query" in r.stderr
    r = _cli("sql", "SELEC 1", "--out", out)
    assert r.exit_code == 1 and "SQL failed" in r.stderr and "syntax error" in r.stderr
    r = _cli("sql", "SELECT * FROM no_such_table", "--out", out)
    assert r.exit_code == 1 and "no_such_table" in r.stderr
    r = _cli("sql", "DELETE FROM trials", "--out", out)
    assert r.exit_code == 1 and "read-only" in r.stderr
    r = _cli("sql", "SELECT $x", "--out", out)
    assert r.exit_code == 1 and "SQL failed" in r.stderr
    r = _cli("sql", "SELECT 1", "--out", tmp_path)
    assert r.exit_code == 1 and "no database here" in r.stderr
    c = db.connect(out / "fleet.duckdb", read_only=True)
    try:
        assert c.execute("SELECT count(*) FROM trials").fetchone()[0] == 20  # nothing was deleted
    finally:
        c.close()


def test_every_query_documents_its_params():
    r = _cli("query", "--list")
    assert r.exit_code == 0
    listed = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln.strip()}
    assert "[params: vessel, method=output_error]" in listed["kt_trend"]
    for name, _ in queries.list_queries():
        q = queries.load_query(name)
        used = set(re.findall(r"\$([A-Za-z_][A-Za-z0-9_]*)", q.sql))
        assert used == {p.name for p in q.params}, name  # declared in the header <=> used in the SQL
        assert all(p.description for p in q.params), name


# --------------------------------------------------------------------------- the six questions

SIX = ("compare_hull_forms", "imo_verdicts", "kt_trend", "j_ranking", "kt_methods", "gap_effects")


@pytest.mark.parametrize("name", SIX)
def test_the_six_questions_are_named_queries(name, out):
    assert len(queries.run_query(name, out)) > 0


def test_j_ranking_and_gap_effects_match_the_tables(out, con):
    rank = queries.run_query("j_ranking", out)
    ref = con.execute("SELECT vessel_id, J FROM criterion WHERE scope = 'vessel_given_autopilot' "
                      "AND speed_constraint = 'constant_speed' AND status = 'ok' ORDER BY J").fetchall()
    assert list(zip(rank.vessel_id, rank.J_given_autopilot)) == ref
    assert list(rank["rank"]) == [1, 2, 3, 4]
    assert (rank.J_optimal_autopilot <= rank.J_given_autopilot).all()
    gaps = queries.run_query("gap_effects", out)
    raw = con.execute("SELECT vessel_id, step, effect, gap_before_deg - gap_after_deg FROM model_gaps "
                      "WHERE trial_id = '' AND step > 0 ORDER BY vessel_id, step").fetchall()
    assert list(zip(gaps.vessel_id, gaps.step, gaps.effect, gaps.shrink_deg)) == raw
    # the fitted values beside each effect, read from the long view (no JSON): the true delta_r
    fitted = dict(zip(gaps.vessel_id, gaps.fitted_values))
    for vid, want in (("cargo-a", 0.3), ("tanker-b", -0.4), ("container-d", -0.2)):
        m = re.match(r"delta_r_deg = ([+-][0-9.]+) deg ± ", fitted[vid])
        assert m and float(m.group(1)) == pytest.approx(want, abs=0.02), fitted
    # the sample's simulated neutral rudder angles (README.md: +0.3, -0.4, +0.0, -0.2 deg): the three
    # vessels with one get the neutral_rudder effect named, tanker-c (0.0) none
    assert set(gaps.vessel_id[gaps.effect == "neutral_rudder"]) >= {"cargo-a", "tanker-b", "container-d"}


def test_one_j_ranking_with_both_js_and_the_gain_change(out, con):
    """Issue #24 item 3: the view j_ranking holds both J's under the same names the query and
    the report use, its order is stated (rank by J_given_autopilot, rank_optimal by
    J_optimal_autopilot) and the gain change is the difference of the gains (criterion rows)."""
    view = con.execute("SELECT * FROM j_ranking WHERE speed_constraint = 'constant_speed' ORDER BY rank").df()
    crit = {(v, s): (j, kp, kd) for v, s, j, kp, kd in con.execute(
        "SELECT vessel_id, scope, J, kp, kd FROM criterion WHERE scope LIKE 'vessel_%' AND status = 'ok' "
        "AND speed_constraint = 'constant_speed'").fetchall()}
    assert list(view.vessel_id) == sorted(view.vessel_id, key=lambda v: crit[(v, "vessel_given_autopilot")][0])
    assert list(view.sort_values("rank_optimal").vessel_id) == sorted(
        view.vessel_id, key=lambda v: crit[(v, "vessel_optimal_autopilot")][0])
    for r in view.itertuples():
        given, opt = crit[(r.vessel_id, "vessel_given_autopilot")], crit[(r.vessel_id, "vessel_optimal_autopilot")]
        assert (r.J_given_autopilot, r.J_optimal_autopilot) == (given[0], opt[0])
        assert r.kp_change == pytest.approx(opt[1] - given[1]) and r.kd_change == pytest.approx(opt[2] - given[2])
        assert r.J_saving == pytest.approx(given[0] - opt[0])
    q = queries.run_query("j_ranking", out)
    assert list(q.vessel_id) == list(view.vessel_id)
    assert list(q.rank_optimal) == list(view.rank_optimal)
    # the view's comment states the order
    comment = con.execute("SELECT comment FROM duckdb_views() WHERE view_name = 'j_ranking'").fetchone()[0]
    assert "rank 1" in comment and "J_given_autopilot" in comment


def test_gap_parameters_is_the_json_in_long_format(con):
    """Issue #24 item 4, #22 item 4: one row per parameter entry of model_gaps.parameters (an
    object with a value key; context, concentration and correlation stay in the JSON), the value,
    se and unit of the JSON, its 95 % interval (NULL at an open end), how it was found and whether
    the data identify it."""
    import json

    rows = con.execute("SELECT vessel_id, trial_id, step, parameters FROM model_gaps").fetchall()
    want = {(v, t, s, k): p for v, t, s, js in rows for k, p in json.loads(js).items()
            if isinstance(p, dict) and "value" in p}
    got = {(r[0], r[1], r[2], r[3]): r[4:] for r in con.execute(
        "SELECT vessel_id, trial_id, step, parameter, value, se, unit, interval_low, interval_high, "
        "interval_method, identified FROM gap_parameters").fetchall()}
    assert set(got) == set(want)
    assert {"context", "correlation", "concentration"}.isdisjoint(k[3] for k in got)
    for key, p in want.items():
        value, se, unit, low, high, method, ident = got[key]
        assert (value, se, unit) == (p["value"], p.get("se"), p["unit"]), key
        assert low == (None if p.get("lo_open") else p.get("lo")), key
        assert high == (None if p.get("hi_open") else p.get("hi")), key
        assert method == p.get("interval") and ident == p.get("identified"), key
    # the workflow states identification of every vessel-level K, T and its combinations
    kt = con.execute("SELECT count(*), count(identified) FROM gap_parameters WHERE trial_id = '' "
                     "AND parameter IN ('K', 'T', 'K_over_T', 'inv_T')").fetchone()
    assert kt[0] > 0 and kt[0] == kt[1]
    dr = dict(con.execute("SELECT vessel_id, value FROM gap_parameters WHERE trial_id = '' "
                          "AND parameter = 'delta_r_deg'").fetchall())
    for vid, true in TRUE_DELTA_R.items():   # sample_trials/README.md
        if true:
            assert dr[vid] == pytest.approx(true, abs=0.02), vid


def test_an_unidentified_parameter_is_no_estimate_in_the_view_the_query_and_the_report(writable):
    """Issue #22 item 4: a parameter (and refit K, T) the data do not identify is given by its
    interval wherever it is printed: the view's interval (NULL at the open end), the gap_effects
    query (no value ± se, K and T NULL), the run digest's first effect, the report's fitted values."""
    from seatrial.report.gap_findings import fitted_text
    from seatrial.report.run_digest import _first_effects

    c = duckdb.connect(str(writable / "fleet.duckdb"))
    js = json.loads(c.execute("SELECT parameters FROM model_gaps WHERE vessel_id = 'cargo-a' AND trial_id = '' "
                              "AND step = 1").fetchone()[0])
    js["delta_r_deg"].update(lo=0.1, hi=None, hi_open=True, interval="profile", identified=False)
    for k in ("K", "T"):
        js[k]["identified"] = False
    c.execute("UPDATE model_gaps SET parameters = ? WHERE vessel_id = 'cargo-a' AND trial_id = '' AND step = 1",
              [json.dumps(js)])
    row = c.execute("SELECT interval_low, interval_high, interval_method, identified FROM gap_parameters "
                    "WHERE vessel_id = 'cargo-a' AND step = 1 AND parameter = 'delta_r_deg'").fetchone()
    assert row == (0.1, None, "profile", False)
    digest = _first_effects(c)
    params = c.execute("SELECT vessel_id, step, effect, parameter, value, se, unit, at_bound, identified, "
                       "interval_low, interval_high FROM gap_parameters WHERE trial_id = '' AND vessel_id = "
                       "'cargo-a' AND step = 1").df()
    c.close()
    assert digest["cargo-a"] == "neutral_rudder (delta_r_deg not identified)", digest
    assert fitted_text(params) == "delta_r_deg not identified (95 %: above 0.1 deg)"
    q = queries.run_query("gap_effects", writable)
    r = q[q.vessel_id == "cargo-a"].iloc[0]
    assert r.fitted_values == "delta_r_deg not identified (95 %: 0.1 to open deg)", r.fitted_values
    assert pd.isna(r["K"]) and pd.isna(r["T"])
    other = q[q.vessel_id == "tanker-b"].iloc[0]   # an identified one keeps its estimate
    assert re.match(r"delta_r_deg = -0\.4\d* deg ± ", other.fitted_values) and other["K"] > 0


# sample_trials/README.md: the true neutral rudder angle delta_r [deg] of each vessel
TRUE_DELTA_R = {"cargo-a": 0.3, "tanker-b": -0.4, "tanker-c": 0.0, "container-d": -0.2}
