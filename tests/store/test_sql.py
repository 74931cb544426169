"""SQL layer: views, named queries and data checks against the database built from sample_trials/.

Every check must return zero rows on the sample database; for each check a copy of
the database is broken on purpose and that check (and only it) must then fire.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import duckdb
import pytest

from seatrial.common import resources
from seatrial.store import checks, db, queries

SQL_DIR = resources.SQL_DIR
VIEW_NAMES = ("vessel_summary", "hull_form_comparison", "trial_outliers")
OWN_QUERIES = ("compare_hull_forms", "imo_failures", "vessel_history", "rejected_files", "kt_methods")
CHECK_NAMES = sorted(p.stem for p in checks.check_files())

# sample_trials/README.md, "Vessels and true parameters": (hull form, C_B, K', T')
TRUE_PARAMETERS = {
    "cargo-a": ("cargo", 0.7, 2.0, 2.2),
    "tanker-b": ("tanker", 0.81, 1.8, 3.0),
    "tanker-c": ("tanker", 0.827, 1.6, 3.8),
    "container-d": ("container", 0.6, 2.6, 1.6),
}
# sample_trials/README.md, "Bad files" (unknown-e: the runner uses unknown_vessel; README.md
# at the archive root is not inside a vessel folder)
REJECTED = {
    "cargo-a/cargo-a-empty.nmea": "empty_file",
    "tanker-b/tanker-b-garbage.nmea": "binary_garbage",
    "cargo-a/cargo-a-export.xlsx": "not_a_trial_log",
    "unknown-e/unknown-e-zz10.nmea": "unknown_vessel",
    "tanker-c/tanker-c-badcs.nmea": "too_few_valid_lines",
    "container-d/container-d-signflip.csv": "rudder_sign",
    "README.md": "unknown_vessel",
}
N_ZIGZAGS = 16  # 4 vessels x (2 x 10/10 + 2 x 20/20)


@pytest.fixture(scope="session")
def sample_db(sample_run) -> Path:
    out, _ = sample_run
    return Path(out) / "fleet.duckdb"


@pytest.fixture()
def con(sample_db):
    c = db.connect(sample_db, read_only=True)
    yield c
    c.close()


@pytest.fixture()
def broken_copy(sample_db, tmp_path):
    """A writable copy of the sample database (the session one stays untouched)."""
    path = tmp_path / "fleet.duckdb"
    shutil.copy(sample_db, path)
    wal = sample_db.with_name(sample_db.name + ".wal")
    if wal.exists():  # an unflushed write-ahead log belongs to the copy too
        shutil.copy(wal, path.with_name(path.name + ".wal"))
    c = duckdb.connect(str(path))
    yield c
    c.close()


def _df(con, sql):
    return con.execute(sql).df()


# --------------------------------------------------------------------------- files

def _sql_files():
    # a migration (sql/migrations/) is a sequence of statements run in one transaction
    return sorted(p for p in SQL_DIR.glob("*/*.sql") if p.parent.name != "migrations")


@pytest.mark.parametrize("path", _sql_files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_sql_file_holds_one_statement(path):
    # sql/report/: its {slots} filled with their defaults (tests/house/test_report_sql.py)
    text = queries.report_sql(path.stem) if path.parent.name == "report" else path.read_text()
    assert len(duckdb.extract_statements(text)) == 1


@pytest.mark.parametrize("sub", ["views", "queries", "checks", "report"])
def test_sql_files_start_with_a_description(sub):
    files = sorted((SQL_DIR / sub).glob("*.sql"))
    assert files
    for f in files:
        first = f.read_text().splitlines()[0]
        assert first.startswith("-- ") and len(first) > 10, f"{f.name}: first line must be '-- description'"


@pytest.mark.parametrize("name", VIEW_NAMES)
def test_view_file_creates_its_view(name):
    sql = (SQL_DIR / "views" / f"{name}.sql").read_text()
    assert f"CREATE OR REPLACE VIEW {name} AS" in sql


def test_views_apply_on_an_empty_database(tmp_path):
    # LEFT JOINs: every view must bind and return (no rows) before any run
    c = db.open_database(tmp_path / "empty.duckdb")
    try:
        assert set(VIEW_NAMES) <= set(db.apply_views(c))
        for name in VIEW_NAMES:
            assert _df(c, f"SELECT * FROM {name}").empty
        assert all(r.n_rows == 0 for r in checks.run_checks(c))
    finally:
        c.close()


# --------------------------------------------------------------------------- views

def test_vessel_summary_one_row_per_vessel(con):
    vs = _df(con, "SELECT * FROM vessel_summary").set_index("vessel_id")
    vessels = _df(con, "SELECT vessel_id FROM vessels")
    assert sorted(vs.index) == sorted(vessels.vessel_id) == sorted(TRUE_PARAMETERS)
    for vid, (hull, cb, kp, tp) in TRUE_PARAMETERS.items():
        row = vs.loc[vid]
        assert row.hull_form == hull and row.block_coefficient == pytest.approx(cb)
        assert row.n_trials == 5 and row.n_zigzags == 4 and row.n_course_keeping == 1
        assert row.imo_passed + row.imo_failed + row.imo_not_assessed == 4
        # the sample is simulated with the true K', T': the output-error fit recovers them
        # to well under 1 % (heading noise 0.05 deg); the quick method within a few %
        assert row.K_prime_output_error == pytest.approx(kp, rel=0.01)
        assert row.T_prime_output_error == pytest.approx(tp, rel=0.01)
        assert row.K_prime_journee_quick == pytest.approx(kp, rel=0.05)
        assert row.T_prime_journee_quick == pytest.approx(tp, rel=0.05)
        assert row.K_output_error * row.lpp_m / row.speed_mps == pytest.approx(row.K_prime_output_error, rel=1e-3)
        assert row.lambda1 in (50.0, 150.0)  # Hasegawa (1980): 50 for constant speed
        assert row.J_optimal_autopilot <= row.J_given_autopilot + 1e-12  # optimal is optimal


def test_views_keep_a_vessel_without_trials(broken_copy):
    c = broken_copy
    c.execute("INSERT INTO vessels SELECT * REPLACE ('bulker-x' AS vessel_id, 'bulker' AS hull_form, "
              "0.9 AS block_coefficient) FROM vessels WHERE vessel_id = 'tanker-c'")
    vs = _df(c, "SELECT * FROM vessel_summary WHERE vessel_id = 'bulker-x'")
    assert len(vs) == 1 and vs.n_trials[0] == 0 and vs.imo_failed[0] == 0 and vs.K_prime_output_error.isna().all()
    hf = _df(c, "SELECT * FROM hull_form_comparison WHERE group_name IN ('bulker', '>=0.85')")
    assert sorted(hf.grouping) == ["cb_band", "hull_form"]
    assert (hf.n_vessels == 1).all() and (hf.n_zigzags == 0).all()
    assert all(r.n_rows == 0 for r in checks.run_checks(c))  # a vessel without trials is healthy


def test_vessel_summary_imo_counts_match_characteristics(con):
    vs = _df(con, "SELECT vessel_id, imo_failed FROM vessel_summary ORDER BY vessel_id")
    ref = _df(con, "SELECT v.vessel_id, count(c.trial_id) FILTER (WHERE NOT c.imo_pass) AS n "
                   "FROM vessels v LEFT JOIN zigzag_characteristics c USING (vessel_id) "
                   "GROUP BY v.vessel_id ORDER BY v.vessel_id")
    assert list(vs.imo_failed) == list(ref.n)


def test_hull_form_comparison_rows(con):
    hf = _df(con, "SELECT * FROM hull_form_comparison")
    by_hull = hf[hf.grouping == "hull_form"].set_index("group_name")
    by_band = hf[hf.grouping == "cb_band"].set_index("group_name")
    assert set(hf.grouping) == {"hull_form", "cb_band"}
    assert sorted(by_hull.index) == ["cargo", "container", "tanker"]  # one row per hull form present
    # C_B 0.6 / 0.7 / 0.81, 0.827 fall in three of the four bands
    assert sorted(by_band.index) == ["0.65-0.75", "0.75-0.85", "<0.65"]
    for part in (by_hull, by_band):
        assert part.n_vessels.sum() == 4
        assert part.n_zigzags.sum() == N_ZIGZAGS
        assert part.n_kt_ok.sum() == N_ZIGZAGS
        assert (part.n_zz10 + part.n_zz20).sum() == N_ZIGZAGS
        assert (part.K_prime_min <= part.K_prime_mean).all() and (part.K_prime_mean <= part.K_prime_max).all()
        assert (part.T_prime_min <= part.T_prime_mean).all() and (part.T_prime_mean <= part.T_prime_max).all()
        assert (part.os1_10_min_deg <= part.os1_10_max_deg).all()
    tanker = by_hull.loc["tanker"]
    assert tanker.n_vessels == 2 and tanker.cb_min == pytest.approx(0.81) and tanker.cb_max == pytest.approx(0.827)
    # mean over the 8 tanker trials of K' = 1.8 (B) and 1.6 (C): 1.7; spread from the two ships
    assert tanker.K_prime_mean == pytest.approx(1.7, rel=0.01)
    assert tanker.K_prime_stddev == pytest.approx(0.1069, rel=0.05)  # sample stddev of 4 x 1.8, 4 x 1.6
    assert by_hull.loc["cargo"].K_prime_mean == pytest.approx(by_band.loc["0.65-0.75"].K_prime_mean)
    # fuller hulls overshoot less in the 10/10 zigzag on this sample (larger T', smaller K' T')
    assert tanker.os1_10_mean_deg < by_hull.loc["container"].os1_10_mean_deg


def test_trial_outliers_empty_on_the_sample(con):
    # simulated with one K', T' per vessel: no trial is far from its vessel's median
    assert _df(con, "SELECT * FROM trial_outliers").empty


def test_trial_outliers_flags_a_far_trial(broken_copy):
    c = broken_copy
    c.execute("UPDATE kt_estimates SET K_prime = K_prime * 1.5 "
              "WHERE trial_id = 'tanker-b-zz10-stbd' AND method = 'output_error'")
    db.apply_views(c)
    out = _df(c, "SELECT * FROM trial_outliers")
    assert list(zip(out.trial_id, out.method, out.parameter)) == [("tanker-b-zz10-stbd", "output_error", "K_prime")]
    row = out.iloc[0]
    assert row.rule == "robust_z > 3" and row.robust_z > 3
    assert row.relative_deviation == pytest.approx(0.5, rel=0.01)  # 1.5x the (unchanged) median


def test_trial_outliers_when_mad_is_zero(broken_copy):
    c = broken_copy
    c.execute("UPDATE kt_estimates SET T_prime = CASE WHEN trial_id = 'cargo-a-zz10-stbd' THEN 3.0 ELSE 2.2 END "
              "WHERE vessel_id = 'cargo-a' AND method = 'exact_match'")
    out = _df(c, "SELECT * FROM trial_outliers")
    assert list(zip(out.trial_id, out.method, out.parameter)) == [("cargo-a-zz10-stbd", "exact_match", "T_prime")]
    assert out.iloc[0].mad == 0 and out.iloc[0].relative_deviation == pytest.approx(0.8 / 2.2)


# --------------------------------------------------------------------------- named queries

def test_own_queries_are_listed_with_descriptions():
    listed = dict(queries.list_queries())
    for name in OWN_QUERIES:
        assert listed.get(name), f"{name}: missing or without a description"


# The contract of each named query on the sample database: its exact columns, in order, and its
# number of rows (sample_trials/README.md: 4 vessels x 4 zigzags, 7 rejected files; Hasegawa's
# two constraints per vessel; the 3 IMO failures are the 20/20 first overshoots over 25 deg).
QUERY_SHAPES = {
    "compare_criterion": (8, [
        "hull_form", "vessel_id", "block_coefficient", "lpp_m", "speed_constraint", "lambda1", "lambda2",
        "lambda3", "lambda2_over_lambda1", "J_given_autopilot", "J_optimal_autopilot", "kp_optimal", "kd_optimal",
        "J_zigzag_raw_median", "J_zigzag_filtered_median", "n_zigzag_records", "J_course_keeping_raw_median",
        "J_course_keeping_filtered_median", "n_course_keeping_records", "estimated_inputs"]),
    "compare_hull_forms": (6, [
        "grouping", "group", "n_vessels", "n_zigzags", "cb_min", "cb_max", "K_prime_mean", "K_prime_sd",
        "T_prime_mean", "T_prime_sd", "os1_10_deg", "os2_10_deg", "os1_20_deg", "os1_20_max_deg"]),
    # the three vessels whose true delta_r is not 0 get one named effect each (README: tanker-c has 0)
    # one row per vessel and loading: the sample's course-keeping records are 10 min without set-course
    # changes, so no stretch is informative (K_prime_ck NULL) beside the zigzag K', T' (sample_trials/README.md)
    "course_keeping": (4, [
        "vessel_id", "loading", "n_informative", "n_stretches", "K_prime_ck", "K_prime_ck_lo", "K_prime_ck_hi",
        "K_prime_zz", "n_zigzags", "T_prime_ck", "T_prime_ck_lo", "T_prime_ck_hi", "T_prime_zz",
        "t_prime_pct_per_year", "t_prime_pct_per_year_lo", "t_prime_pct_per_year_hi", "n_dockings"]),
    "gap_effects": (3, [
        "vessel_id", "hull_form", "step", "effect", "fitted_values", "K", "T", "model", "gap_before_deg",
        "gap_after_deg", "shrink_deg", "shrink_fraction", "delta_bic", "explanation"]),
    "imo_failures": (3, [
        "vessel_id", "hull_form", "trial_id", "zigzag", "first_overshoot_deg", "first_limit_deg",
        "first_margin_deg", "second_overshoot_deg", "second_limit_deg", "second_margin_deg", "l_over_v_s",
        "imo_reason"]),
    "imo_verdicts": (4, [
        "vessel_id", "hull_form", "verdict", "n_zigzags", "n_passed", "n_failed", "n_not_assessed",
        "failed_zigzags", "worst_margin_deg", "worst_trial_id", "worst_zigzag", "turning_verdict",
        "n_turning_tests", "n_turning_passed", "n_turning_failed", "max_advance_over_l",
        "max_tactical_diameter_over_l"]),
    "j_ranking": (4, [
        "rank", "vessel_id", "hull_form", "block_coefficient", "J_given_autopilot", "J_optimal_autopilot",
        "J_saving", "rank_optimal", "kp_given", "kp_optimal", "kp_change", "kd_given", "kd_optimal", "kd_change",
        "speed_constraint"]),
    "kt_methods": (N_ZIGZAGS, [
        "vessel_id", "trial_id", "zigzag", "K_output_error", "K_exact_match", "K_journee_quick",
        "K_exact_match_rel_diff", "K_journee_quick_rel_diff", "T_output_error", "T_exact_match",
        "T_journee_quick", "T_exact_match_rel_diff", "T_journee_quick_rel_diff", "K_prime_output_error",
        "T_prime_output_error", "status_output_error", "status_exact_match", "status_journee_quick"]),
    # 4 vessels x one trial date x (10/10, 20/20), output_error by default
    "kt_trend": (8, [
        "vessel_id", "trial_date", "loading", "zigzag", "method", "n_trials", "T_prime_median", "T_prime_change",
        "K_prime_median", "K_prime_change", "T_prime_min", "T_prime_max", "K_prime_min", "K_prime_max",
        "T_median", "K_median", "trial_ids"]),
    "rejected_files": (len(REJECTED), [
        "vessel_id", "path", "role", "reason_code", "message", "size_bytes", "lines_total", "lines_bad"]),
    "vessel_history": (N_ZIGZAGS, [
        "vessel_id", "trial_date", "trial_id", "loading", "zigzag", "K_prime", "T_prime", "K", "T", "status",
        "reason", "first_overshoot_deg", "imo_pass"]),
    "worst_model_gaps": (N_ZIGZAGS, [
        "vessel_id", "trial_id", "final_model", "base_gap_deg", "final_gap_deg", "overshoot_error_deg",
        "period_error_s", "worst_half_cycle"]),
    # the sample has no turning test (tests/stages/test_turning.py, test_trial_day.py fill the view)
    "turning_tests": (0, [
        "vessel_id", "trial_id", "trial_date", "side", "rudder_deg", "heading_change_deg", "advance_over_l",
        "transfer_over_l", "tactical_diameter_over_l", "steady_diameter_over_l", "speed_loss", "drift_angle_deg",
        "initial_turning_over_l", "imo_pass", "imo_reason", "imo_initial_turning_pass", "imo_initial_turning_reason",
        "not_measured"]),
}


def test_every_named_query_has_its_contract():
    assert sorted(n for n, _ in queries.list_queries()) == sorted(QUERY_SHAPES)


@pytest.mark.parametrize("name", sorted(QUERY_SHAPES))
def test_every_named_query_returns_its_columns_and_rows(name, sample_run):
    n_rows, columns = QUERY_SHAPES[name]
    df = queries.run_query(name, sample_run[0])
    assert list(df.columns) == columns
    assert len(df) == n_rows


def test_compare_criterion(sample_run):
    """Hasegawa (1980): lambda1 = 50 at constant speed, 150 on schedule; lambda2, lambda3 are
    the ship's, equal under both constraints; the optimal autopilot is never worse."""
    df = queries.run_query("compare_criterion", sample_run[0])
    assert sorted(zip(df.vessel_id, df.speed_constraint)) == sorted(
        (v, c) for v in TRUE_PARAMETERS for c in ("constant_speed", "on_schedule"))
    for _, part in df.groupby("vessel_id"):
        assert dict(zip(part.speed_constraint, part.lambda1)) == {"constant_speed": 50.0, "on_schedule": 150.0}
        assert part.lambda2.nunique() == 1 and part.lambda3.nunique() == 1
    assert list(df.lambda2_over_lambda1) == pytest.approx(list(df.lambda2 / df.lambda1), rel=1e-12)
    assert (df.J_optimal_autopilot <= df.J_given_autopilot).all()
    # every trial of a vessel is a record for J: 4 zigzags and 1 course-keeping record each (README)
    assert (df.n_zigzag_records == 4).all() and (df.n_course_keeping_records == 1).all()
    assert dict(zip(df.vessel_id, df.hull_form)) == {v: p[0] for v, p in TRUE_PARAMETERS.items()}


# sample_trials/README.md: the true neutral rudder angle delta_r [deg] of each vessel
TRUE_DELTA_R = {"cargo-a": 0.3, "tanker-b": -0.4, "tanker-c": 0.0, "container-d": -0.2}


def test_worst_model_gaps(sample_run):
    """The sample ships are first-order Nomoto with a neutral rudder angle: the gap workflow adds
    neutral_rudder where the true delta_r is not 0 and keeps the base model for tanker-c
    (delta_r = 0); what is left is the sensor noise (0.05 deg heading, 0.1 deg quantisation)."""
    df = queries.run_query("worst_model_gaps", sample_run[0])
    assert list(df.final_gap_deg) == sorted(df.final_gap_deg, reverse=True)  # worst first
    for vid, part in df.groupby("vessel_id"):
        want = "base" if TRUE_DELTA_R[vid] == 0.0 else "base+neutral_rudder"
        assert set(part.final_model) == {want}, vid
        assert len(part) == 4
    assert (df.final_gap_deg < 0.2).all() and (df.final_gap_deg <= df.base_gap_deg).all()
    moved = df[df.final_model != "base"]
    assert (moved.base_gap_deg > 3.0).all()  # a delta_r of 0.2-0.4 deg leaves degrees of heading gap


def test_compare_hull_forms(sample_run):
    df = queries.run_query("compare_hull_forms", sample_run[0])
    assert list(df.grouping) == ["hull_form"] * 3 + ["cb_band"] * 3
    assert list(df["group"][df.grouping == "cb_band"]) == ["<0.65", "0.65-0.75", "0.75-0.85"]
    # sample_trials/README.md: K' 2.6 (container), 2.0 (cargo), 1.8 and 1.6 (tankers, mean 1.7);
    # T' 1.6, 2.2, 3.0 and 3.8 (mean 3.4); C_B 0.6, 0.7, 0.81-0.827
    rows = df[df.grouping == "hull_form"].set_index("group")
    assert list(rows.n_vessels) == [1, 1, 2] and list(rows.n_zigzags) == [4, 4, 8]
    for hull, kp, tp, cb_lo, cb_hi in (("container", 2.6, 1.6, 0.6, 0.6), ("cargo", 2.0, 2.2, 0.7, 0.7),
                                       ("tanker", 1.7, 3.4, 0.81, 0.827)):
        r = rows.loc[hull]
        assert r.K_prime_mean == pytest.approx(kp, rel=0.01) and r.T_prime_mean == pytest.approx(tp, rel=0.01)
        assert (r.cb_min, r.cb_max) == pytest.approx((cb_lo, cb_hi))
    assert rows.loc["tanker"].K_prime_sd == pytest.approx(0.107, abs=0.002)  # sd of 4 x 1.8, 4 x 1.6
    # the band rows equal the hull-form rows here (one hull form per band in this sample)
    bands = df[df.grouping == "cb_band"].drop(columns=["grouping", "group"]).reset_index(drop=True)
    hulls = df[df.grouping == "hull_form"].drop(columns=["grouping", "group"]).reset_index(drop=True)
    assert bands.equals(hulls)


def test_imo_failures(sample_run, con):
    df = queries.run_query("imo_failures", sample_run[0])
    n_failed = con.execute("SELECT count(*) FROM zigzag_characteristics WHERE NOT imo_pass").fetchone()[0]
    assert len(df) == n_failed
    exceeded = (df.first_overshoot_deg > df.first_limit_deg) | (df.second_overshoot_deg > df.second_limit_deg)
    assert exceeded.all()
    assert (df.l_over_v_s > 0).all()
    assert len(df) == 3 and df.first_margin_deg.is_monotonic_increasing  # worst (most negative) first
    # MSC.137(76) §5.3.3: a 20/20 zigzag has one limit, 25 deg on the first overshoot, and no
    # second limit; the 10/10 runs of the sample (first overshoots 6.5-10.2 deg, L/V 19.6-43.6 s:
    # limits 14.8-20 deg) all pass
    assert set(df.zigzag) == {"20/20"}
    assert (df.first_limit_deg == 25.0).all() and df.second_limit_deg.isna().all()


def test_vessel_history(sample_run):
    df = queries.run_query("vessel_history", sample_run[0])
    assert len(df) == N_ZIGZAGS
    assert df.trial_date.notna().all()
    assert set(df.vessel_id) == set(TRUE_PARAMETERS)
    # sidecar dates (sample_trials/*/*.toml): cargo-a 2026-03-02
    assert {str(d)[:10] for d in df.trial_date[df.vessel_id == "cargo-a"]} == {"2026-03-02"}
    for vid, part in df.groupby("vessel_id"):
        assert list(part.trial_date) == sorted(part.trial_date)
        assert part.K_prime.to_numpy() == pytest.approx(TRUE_PARAMETERS[vid][2], rel=0.01)


def test_rejected_files(sample_run):
    df = queries.run_query("rejected_files", sample_run[0])
    assert dict(zip(df.path, df.reason_code)) == REJECTED
    assert (df.message.str.len() > 0).all()


def test_kt_methods(sample_run):
    df = queries.run_query("kt_methods", sample_run[0])
    assert len(df) == N_ZIGZAGS
    assert set(df.zigzag) == {"10/10", "20/20"}
    # all three methods agree on the simulated sample: exact match within 1 %, the quick
    # method (ideal-manoeuvre charts) within 10 %
    assert df.K_exact_match_rel_diff.abs().max() < 0.01
    assert df.T_exact_match_rel_diff.abs().max() < 0.01
    assert df.K_journee_quick_rel_diff.abs().max() < 0.10
    assert df.T_journee_quick_rel_diff.abs().max() < 0.10
    expected = ((df.K_exact_match - df.K_output_error) / df.K_output_error).to_numpy()
    assert df.K_exact_match_rel_diff.to_numpy() == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- checks

def test_run_checks_reads_every_file(con):
    results = checks.run_checks(con)
    assert [r.name for r in results] == CHECK_NAMES
    assert all(r.description for r in results)


def test_every_check_passes_on_the_sample(con):
    failing = {r.name: r.sample for r in checks.run_checks(con) if r.n_rows}
    assert failing == {}


# Each breakage: statements run on a copy; each must change at least one row.
BREAKAGES = {
    "normalized_files_intact": [
        "UPDATE trials SET normalized_problem = 'normalized Parquet damaged' WHERE trial_id = 'cargo-a-ck'"],
    "ledger_rejected_have_reason": [
        "UPDATE files SET reason = NULL WHERE path = 'cargo-a/cargo-a-empty.nmea'"],
    "ledger_ingested_trials_have_row": [
        "UPDATE files SET status = 'ingested', reason = NULL WHERE path = 'cargo-a/cargo-a-empty.nmea'"],
    "ledger_status_known": [
        "UPDATE files SET status = 'done' WHERE path = 'cargo-a/vessel.toml'"],
    "zigzags_have_characteristics": [
        "DELETE FROM zigzag_characteristics WHERE trial_id = 'cargo-a-zz10-port'"],
    "kt_positive": [
        # sign flipped with K' kept consistent, in every method of the trial (so the methods still
        # agree): only the sign check fires
        "UPDATE kt_estimates SET \"K\" = -\"K\", K_prime = -K_prime WHERE trial_id = 'tanker-c-zz20-port'"],
    "no_orphan_rows": [
        "INSERT INTO kt_estimates (vessel_id, trial_id, method, status, reason) "
        "VALUES ('tanker-b', 'tanker-b-ghost', 'output_error', 'failed', 'test')"],
    "kt_prime_plausible": [
        # K, T, K', T' scaled together in every method of the trial (consistent, positive, the
        # methods agreeing, K'/T' as the hull predicts): only the physical-range check fires
        "UPDATE kt_estimates SET \"K\" = 300 * \"K\", K_prime = 300 * K_prime, \"T\" = 300 * \"T\", "
        "T_prime = 300 * T_prime WHERE trial_id = 'cargo-a-zz20-stbd'"],
    # issue #21's plausibility checks (seatrial.plausibility), one breakage each
    "kt_methods_agree": [
        # exact_match 50 % above output_error (their agreement band is 40 %)
        "UPDATE kt_estimates SET \"K\" = 1.5 * \"K\", K_prime = 1.5 * K_prime "
        "WHERE trial_id = 'cargo-a-zz20-port' AND method = 'exact_match'"],
    "kt_no_hole": [
        # a hole in the record as long as the zigzag's period (the limit is 10 % of it)
        "UPDATE zigzag_characteristics SET max_hole_s = t_p_s WHERE trial_id = 'cargo-a-zz10-port'"],
    "kt_prime_predicted": [
        # the hull prediction of K'/T' 20 times below the estimate's (the band is a factor 10)
        "UPDATE kt_estimates SET kt_ratio_predicted = kt_ratio_predicted / 20 "
        "WHERE trial_id = 'container-d-zz20-port' AND method = 'output_error'"],
    "kt_speed_units": [
        "UPDATE trials SET speed_unit_problem = 'speed likely logged in knots as m/s' WHERE trial_id = "
        "(SELECT min(trial_id) FROM trials WHERE kind = 'zigzag' AND approach_speed_source = 'measured' "
        "AND vessel_id = 'tanker-b')"],
    "kt_prime_consistent": [
        "UPDATE kt_estimates SET K_prime = K_prime * (1 + 1e-5) "
        "WHERE trial_id = 'container-d-zz10-port' AND method = 'exact_match'"],
    "zigzag_vessels_have_weights": [
        "DELETE FROM weighting_factors WHERE vessel_id = 'tanker-b'"],
    "no_pending_vessels": [
        "INSERT INTO pending_vessels VALUES ('tanker-c')"],
    "criterion_j_nonnegative": [
        "UPDATE criterion SET J = -0.1 WHERE criterion_id = "
        "(SELECT min(criterion_id) FROM criterion WHERE status = 'ok' AND scope = 'record')"],
    "imo_pass_consistent": [
        "UPDATE zigzag_characteristics SET imo_pass = NOT imo_pass WHERE trial_id = 'cargo-a-zz20-port'"],
    "imo_limits_match_standard": [
        # a wrong limit that still passes, so the verdict check stays quiet
        "UPDATE zigzag_characteristics SET imo_first_limit_deg = 30 WHERE trial_id = 'tanker-b-zz20-port'"],
    # the sample holds no turning test: a course-keeping trial called one (its J rows, no turning row) ...
    "turning_tests_not_identified": [
        "UPDATE trials SET kind = 'turning' WHERE trial_id = 'cargo-a-ck'"],
    # ... and a turning test (its ledger row, trials row, turning row) whose verdict contradicts its advance
    "turning_pass_consistent": [
        "INSERT INTO files SELECT * REPLACE ('cargo-a/cargo-a-turn.nmea' AS path, 'cargo-a-turn' AS trial_id) "
        "FROM files WHERE trial_id = 'cargo-a-ck'",
        "INSERT INTO trials SELECT * REPLACE ('cargo-a-turn' AS trial_id, 'cargo-a-turn' AS file_trial_id, "
        "'cargo-a/cargo-a-turn.nmea' AS path, 'turning' AS kind) FROM trials WHERE trial_id = 'cargo-a-ck'",
        "INSERT INTO turning_tests (vessel_id, trial_id, side, rudder_deg, rudder_nominal_deg, t_execute_s, "
        "t_hold_end_s, track_source, lpp_m, scale_ratio, advance_over_l, tactical_diameter_over_l, "
        "imo_advance_limit_l, imo_tactical_diameter_limit_l, imo_initial_turning_limit_l, imo_pass) VALUES "
        "('cargo-a', 'cargo-a-turn', 1, 35, 35, 10, 900, 'positions', 150, 1, 4.6, 3.0, 4.5, 5.0, 2.5, true)"],
}
# More ways to break some checks (same expectation: that check and only it fires).
EXTRA_BREAKAGES = [
    ("no_orphan_rows", "trial row and its ledger row deleted",
     ["DELETE FROM trials WHERE trial_id = 'tanker-b-zz10-port'",
      "DELETE FROM files WHERE trial_id = 'tanker-b-zz10-port' AND role = 'trial'"]),
    ("no_orphan_rows", "course-keeping trial and its ledger row moved to an unknown vessel",
     ["UPDATE trials SET vessel_id = 'nowhere' WHERE trial_id = 'cargo-a-ck'",
      "UPDATE files SET vessel_id = 'nowhere' WHERE trial_id = 'cargo-a-ck'"]),
    ("no_orphan_rows", "a child row under another vessel's (vessel_id, trial_id)",
     ["UPDATE zigzag_periods SET vessel_id = 'tanker-b' WHERE trial_id = 'cargo-a-zz10-stbd' "
      "AND reversal = 0"]),
    ("no_orphan_rows", "weights of an unknown vessel",
     ["UPDATE weighting_factors SET vessel_id = 'nowhere' WHERE vessel_id = 'cargo-a' "
      "AND speed_constraint = 'on_schedule'"]),
    ("kt_positive", "T = 0 with status ok",  # in every method: T / T_reference is undefined, no disagreement
     ["UPDATE kt_estimates SET \"T\" = 0, T_prime = 0 WHERE trial_id = 'cargo-a-zz10-stbd'"]),
    ("kt_positive", "failed estimate without a reason",
     ["UPDATE kt_estimates SET status = 'failed', \"K\" = NULL, \"T\" = NULL, K_prime = NULL, "
      "T_prime = NULL WHERE trial_id = 'cargo-a-zz10-stbd' AND method = 'journee_quick'"]),
    ("kt_prime_consistent", "T' off",
     ["UPDATE kt_estimates SET T_prime = T_prime + 0.01 WHERE trial_id = 'tanker-c-zz10-port' "
      "AND method = 'output_error'"]),
    ("ledger_ingested_trials_have_row", "trials row gone with its children",
     ["DELETE FROM trials WHERE trial_id = 'tanker-c-ck'",
      "DELETE FROM criterion WHERE trial_id = 'tanker-c-ck'",
      "DELETE FROM course_keeping_estimates WHERE trial_id = 'tanker-c-ck'",
      "DELETE FROM model_gaps WHERE trial_id = 'tanker-c-ck'",
      "DELETE FROM record_stretches WHERE trial_id = 'tanker-c-ck'"]),
]
CASES = [pytest.param(name, BREAKAGES[name], id=name) for name in CHECK_NAMES if name in BREAKAGES] + [
    pytest.param(name, stmts, id=f"{name}-{label.replace(' ', '_')}") for name, label, stmts in EXTRA_BREAKAGES]


def test_every_check_has_a_breakage():
    assert sorted(BREAKAGES) == CHECK_NAMES


@pytest.mark.parametrize(("name", "statements"), CASES)
def test_check_fires_on_a_database_broken_for_it(broken_copy, name, statements):
    for i, sql in enumerate(statements):
        changed = broken_copy.execute(sql).fetchall()
        assert i > 0 or changed[0][0] >= 1, f"breakage changed nothing: {sql}"
    results = {r.name: r for r in checks.run_checks(broken_copy)}
    assert results[name].n_rows >= 1
    assert results[name].sample, "the sample shows the offending rows"
    others = {n: r.n_rows for n, r in results.items() if n != name and r.n_rows}
    assert others == {}, f"only {name} should fire"
