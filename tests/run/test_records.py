"""A record's manoeuvres through a run (issue #21 items 1, 2, 6; issue #26 item 5): one trial row
per manoeuvre with its own id, the ledger per file, nothing orphaned on a rerun, the format
files of the archive and of ``--formats``, and the plausibility rules that make a converged
estimate not ok, each with its data check.

Truths: records composed from the forward model (tests/test_segment.Composer), the bytes we
write, and each rule's own numbers (a data check fires on a row that breaks it)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
from composer import Composer, L, U, _trial_day
from helpers import VESSEL as SHIP

from seatrial.physics.units import KNOT
from seatrial.run import driver
from seatrial.run.jobs import RunOptions
from seatrial.run.scan import scan_archive
from seatrial.sim.rawwriters import write_sidecar, write_vessel_toml
from seatrial.store import checks

VESSEL = dict(SHIP, id="v", name="v", lpp_m=L, speed_kn=U / KNOT, beam_m=22.0, draught_m=8.5,
              block_coefficient=0.7, rudder_area_m2=25.0)


def _csv(path: Path, frame: pd.DataFrame, sog_column: str = "sog_mps", sog_factor: float = 1.0) -> Path:
    """A canonical CSV (t_s seconds, heading, rudder, yaw rate, SOG) of a composed frame."""
    out = pd.DataFrame({"t_s": frame["t"].round(3), "heading_deg": (frame["heading_deg"] % 360.0).round(3),
                        "rudder_deg": frame["rudder_deg"].round(3), "yaw_rate_deg_s": frame["yaw_rate_deg_s"].round(5),
                        sog_column: (frame["speed_mps"] * sog_factor).round(4)})
    path.write_text(out.to_csv(index=False))
    return path


def _run(archive: Path, out: Path, **kw):
    return driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", gaps=False,
                                        report=False, **kw))


def _q(out: Path, sql: str):
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


@pytest.fixture(scope="module")
def day_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("day")
    v = root / "archive" / "v"
    v.mkdir(parents=True)
    write_vessel_toml(v / "vessel.toml", VESSEL)
    _csv(v / "day.csv", _trial_day().frame())
    summary = _run(root / "archive", root / "out")
    return root, summary


def test_a_trial_day_is_one_file_and_five_trials(day_run):
    root, summary = day_run
    out = root / "out"
    assert summary.failed_checks == []
    rows = _q(out, "SELECT trial_id, kind, file_trial_id, manoeuvre, path FROM trials ORDER BY manoeuvre")
    assert [r[:2] for r in rows] == [("day#1-zigzag", "zigzag"), ("day#2-zigzag", "zigzag"),
                                     ("day#3-turning", "turning"), ("day#4-course_keeping", "course_keeping")]
    assert {r[2] for r in rows} == {"day"} and [r[3] for r in rows] == [1, 2, 3, 4]
    assert {r[4] for r in rows} == {"v/day.csv"}
    assert _q(out, "SELECT trial_id, status FROM files WHERE role = 'trial'") == [("day", "ingested")]
    # the stretches of the file, each zigzag's approach with its trial
    st = _q(out, "SELECT kind, trial_id FROM record_stretches WHERE path = 'v/day.csv' ORDER BY stretch")
    assert ("approach", "day#1-zigzag") in st and ("turning", "day#3-turning") in st
    assert st[0] == ("other", None)
    # K, T of the zigzags; none of the turning circle or the course keeping
    kt = _q(out, "SELECT trial_id, method, status, K, T FROM kt_estimates WHERE method = 'output_error'")
    assert {r[0] for r in kt} == {"day#1-zigzag", "day#2-zigzag"}
    for _, _, status, K, T in kt:
        assert status == "ok" and K == pytest.approx(2.0 * U / L, rel=2e-3) and T == pytest.approx(2.0 * L / U, rel=2e-3)
    crit = {r[0] for r in _q(out, "SELECT DISTINCT trial_id FROM criterion WHERE trial_id IS NOT NULL")}
    assert "day#3-turning" not in crit and "day#4-course_keeping" in crit
    # each trial's Parquet is its window, t from 0 there
    for tid, t0, t1, n, norm in _q(out, "SELECT trial_id, record_t0_s, record_t1_s, n_samples, normalized_path "
                                        "FROM trials"):
        f = pd.read_parquet(out / norm)
        assert f["t"].iloc[0] == 0.0 and f["t"].iloc[-1] == pytest.approx(t1 - t0) and len(f) == n, tid


def test_a_rerun_after_the_record_changed_replaces_its_rows_and_orphans_nothing(day_run, tmp_path):
    root, _ = day_run
    archive, out = tmp_path / "archive", tmp_path / "out"
    shutil.copytree(root / "archive", archive)
    shutil.copytree(root / "out", out)
    c = Composer(np.random.default_rng(1))
    c.hold(0.0, 60.0)
    c.zigzag(10.0, n_executes=7)
    _csv(archive / "v" / "day.csv", c.frame())  # the same file now holds one zigzag
    summary = _run(archive, out)
    assert summary.failed_checks == [] and summary.ingested == 1
    assert _q(out, "SELECT trial_id, kind, manoeuvre FROM trials") == [("day", "zigzag", 1)]
    for table in ("kt_estimates", "zigzag_characteristics", "zigzag_periods", "criterion"):
        ids = {r[0] for r in _q(out, f"SELECT DISTINCT trial_id FROM {table} WHERE trial_id IS NOT NULL")}
        assert ids == {"day"}, table
    assert {r[0] for r in _q(out, "SELECT DISTINCT trial_id FROM record_stretches WHERE trial_id IS NOT NULL")} == {"day"}
    # the no-orphan check would see what the delete missed
    con = duckdb.connect(str(out / "fleet.duckdb"))
    con.execute("INSERT INTO record_stretches VALUES ('v', 'v/gone.csv', 1, 'zigzag', 0, 1, 1, 'x', NULL)")
    assert {r.name: r.n_rows for r in checks.run_checks(con)}["no_orphan_rows"] == 1
    con.close()


def _format_toml(name: str, heading_column: str = "Heading") -> str:
    return (f'name = "{name}"\ndelimiter = ";"\nheader = true\n[time]\ncolumn = "Time"\nunit = "s"\n'
            f'epoch = "2026-03-02T10:00:00Z"\n[columns.heading]\nname = "{heading_column}"\nunit = "deg"\n'
            '[columns.rudder]\nname = "Rudder"\nunit = "rad"\n[columns.sog]\nname = "Speed"\nunit = "kn"\n')


def _export(path: Path, frame: pd.DataFrame, heading_column: str = "Heading") -> None:
    out = pd.DataFrame({"Time": frame["t"].round(2), heading_column: (frame["heading_deg"] % 360).round(3),
                        "Rudder": np.deg2rad(frame["rudder_deg"]).round(6), "Speed": (frame["speed_mps"] / KNOT).round(3)})
    path.write_text(out.to_csv(index=False, sep=";"))


def test_format_files_come_from_the_archive_and_from_formats_before_the_built_in_ones(tmp_path):
    """Issue #21 item 6: a logger added without writing into the installed package."""
    c = Composer(np.random.default_rng(2))
    c.hold(0.0, 40.0)
    c.zigzag(10.0, n_executes=7)
    archive = tmp_path / "archive"
    v = archive / "v"
    v.mkdir(parents=True)
    write_vessel_toml(v / "vessel.toml", VESSEL)
    (archive / "formats").mkdir()
    (archive / "formats" / "deck_logger.toml").write_text(_format_toml("deck_logger"))
    _export(v / "zz.dat", c.frame())
    write_sidecar(v / "zz.toml", {"format": "deck_logger"})
    summary = _run(archive, tmp_path / "out")
    assert summary.failed_checks == [] and summary.rejected == 0
    out = tmp_path / "out"
    assert _q(out, "SELECT trial_id, kind, source_format FROM trials") == [("zz", "zigzag", "deck_logger")]
    assert _q(out, "SELECT path, role, status FROM files WHERE role = 'format'") == [
        ("formats/deck_logger.toml", "format", "ingested")]
    # --formats DIR comes first: its deck_logger reads another heading column
    other = tmp_path / "mine"
    other.mkdir()
    (other / "deck_logger.toml").write_text(_format_toml("deck_logger", heading_column="Kurs"))
    _export(v / "zz.dat", c.frame(), heading_column="Kurs")  # the archive's format cannot read it
    summary = _run(archive, out, formats=other)
    assert summary.failed_checks == [] and summary.rejected == 0 and summary.ingested == 1
    # a format named nowhere: rejected with the folders searched
    write_sidecar(v / "zz.toml", {"format": "nowhere"})
    summary = _run(archive, out, formats=other)
    (reason,) = [r for p, r in summary.rejects if p == "v/zz.dat"]
    assert reason.startswith("bad_format_file") and str(other) in reason and "formats" in reason


def test_a_store_archive_reads_formats_from_the_formats_option_only(tmp_path, monkeypatch):
    """An s3:// archive: ``--formats DIR`` and the built-in formats are searched; its formats/
    objects are rejected ``format_in_store`` (a worker would need them on its own disk). The
    store is faked by a folder (its listing and reads)."""
    from seatrial.common import storage
    from seatrial.run import scan_store

    archive = tmp_path / "archive"
    (archive / "v").mkdir(parents=True)
    write_vessel_toml(archive / "v" / "vessel.toml", VESSEL)
    (archive / "v" / "zz.dat").write_text("Time;Heading\n")
    write_sidecar(archive / "v" / "zz.toml", {"format": "deck_logger"})
    (archive / "formats").mkdir()
    (archive / "formats" / "deck_logger.toml").write_text(_format_toml("deck_logger"))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "deck_logger.toml").write_text(_format_toml("deck_logger", heading_column="Kurs"))
    files = {f"s3://b/a/{p.relative_to(archive).as_posix()}": p for p in sorted(archive.rglob("*")) if p.is_file()}
    infos = [storage.ObjectInfo(url=u, st_size=p.stat().st_size, st_mtime_ns=0, etag=str(i))
             for i, (u, p) in enumerate(files.items())]
    monkeypatch.setattr(storage, "list_objects", lambda url, options=None: infos)
    monkeypatch.setattr(storage, "read_pinned", lambda url, etag, options=None, keep=True: storage.Read(
        files[url].read_bytes(), "", next(i for i in infos if i.url == url)))
    entries = {e.rel: e for e in scan_store.scan_store("s3://b/a", None, None, mine)}
    fmt = entries["formats/deck_logger.toml"]
    assert fmt.role == "format" and fmt.reject.startswith("format_in_store") and "--formats" in fmt.reject
    trial = entries["v/zz.dat"]
    assert trial.role == "trial" and trial.formats_dir.split(os.pathsep)[0] == str(mine)
    local = {e.rel: e for e in scan_archive(archive, mine)}
    assert trial.config_hash == local["v/zz.dat"].config_hash  # the same format file hashed
    assert local["formats/deck_logger.toml"].reject is None


def test_the_frt_esso_format_is_shipped():
    from seatrial.ingest.formats import load_format

    spec = load_format("frt_esso")
    assert spec.columns["heading"].unit == "rad" and spec.columns["u"].name == "u_velo [m/s]"


# ------------------------------------------------------------------ plausibility through a run

def _one_zigzag(seed: int = 3, rudder: float = 20.0) -> pd.DataFrame:
    c = Composer(np.random.default_rng(seed))
    c.hold(0.0, 60.0)
    c.zigzag(rudder, n_executes=8)
    return c.frame()


def test_sog_in_m_s_under_a_knots_column_is_flagged_and_not_ok(tmp_path):
    """Issue #26 item 5: SOG logged in m/s under ``sog_kn`` (read as knots: 0.514 of the truth)."""
    v = tmp_path / "archive" / "v"
    v.mkdir(parents=True)
    write_vessel_toml(v / "vessel.toml", VESSEL)
    _csv(v / "units.csv", _one_zigzag(), sog_column="sog_kn", sog_factor=1.0)  # m/s values, knots header
    _csv(v / "right.csv", _one_zigzag(), sog_column="sog_kn", sog_factor=1.0 / KNOT)
    summary = _run(tmp_path / "archive", tmp_path / "out")
    assert summary.failed_checks == []
    rows = _q(tmp_path / "out", "SELECT trial_id, method, status, reason FROM kt_estimates ORDER BY ALL")
    for tid, _, status, reason in rows:
        if tid == "units":
            assert status == "implausible" and "m/s logged as kn" in reason
        else:
            assert status == "ok", reason
    (problem,) = _q(tmp_path / "out", "SELECT speed_unit_problem FROM trials WHERE trial_id = 'units'")[0]
    assert "m/s logged as kn" in problem


def test_a_hole_in_a_zigzag_makes_the_estimates_across_it_not_ok(tmp_path):
    """Issue #26 item 5: 60 s cut from the middle of a 20/20."""
    f = _one_zigzag()
    t = f["t"].to_numpy()
    mid = 0.5 * (t[0] + t[-1])
    f = f[(t < mid) | (t > mid + 60.0)].reset_index(drop=True)
    v = tmp_path / "archive" / "v"
    v.mkdir(parents=True)
    write_vessel_toml(v / "vessel.toml", VESSEL)
    _csv(v / "holed.csv", f)
    summary = _run(tmp_path / "archive", tmp_path / "out")
    assert summary.failed_checks == []
    rows = dict(_q(tmp_path / "out", "SELECT method, reason FROM kt_estimates WHERE status <> 'ok'"))
    assert "output_error" in rows and "a hole of 61.0 s" in rows["output_error"]  # 60 s cut + one sample
    assert "% of its" in rows["output_error"] and "not ok" in rows["output_error"]
    (hole,) = _q(tmp_path / "out", "SELECT max_hole_s FROM zigzag_characteristics")[0]
    assert hole == pytest.approx(61.0, abs=0.01)
    assert _q(tmp_path / "out", "SELECT count(*) FROM trials")[0][0] == 1  # one zigzag with its hole


@pytest.mark.parametrize("check, update", [
    ("kt_methods_agree", "UPDATE kt_estimates SET \"T\" = 3 * \"T\" WHERE method = 'journee_quick'"),
    ("kt_prime_predicted", "UPDATE kt_estimates SET K_prime = 50 * K_prime"),
    ("kt_speed_units", "UPDATE trials SET approach_speed_mps = approach_speed_mps * 0.5144, "
                       "speed_p90_mps = speed_p90_mps * 0.5144"),
    ("kt_no_hole", "UPDATE zigzag_characteristics SET max_hole_s = 0.5 * t_p_s"),
])
def test_each_plausibility_rule_has_a_data_check_that_fires(day_run, tmp_path, check, update):
    """A stored ok row that breaks a rule makes its check return rows (so the run exits 4)."""
    root, _ = day_run
    db = tmp_path / "fleet.duckdb"
    shutil.copy(root / "out" / "fleet.duckdb", db)
    con = duckdb.connect(str(db))
    try:
        before = {r.name: r.n_rows for r in checks.run_checks(con)}
        assert before[check] == 0
        con.execute(update)
        after = {r.name: r.n_rows for r in checks.run_checks(con)}
        assert after[check] > 0
    finally:
        con.close()


def test_the_checks_use_the_numbers_of_the_python_rules():
    from seatrial import plausibility, segment
    from seatrial.physics import hull_regression, speed

    text = {p.stem: p.read_text() for p in checks.check_files()}
    assert f"> {plausibility.EXACT_TOLERANCE:.2f}" in text["kt_methods_agree"]
    assert f"> {plausibility.QUICK_TOLERANCE[0]:.2f}" in text["kt_methods_agree"]
    assert f"> {plausibility.QUICK_TOLERANCE[1]:.2f}" in text["kt_methods_agree"]
    assert f"> {hull_regression.PREDICTION_FACTOR:.1f}" in text["kt_prime_predicted"]
    assert f"< {1.0 / hull_regression.PREDICTION_FACTOR:g}" in text["kt_prime_predicted"]
    assert f"<= {speed.UNIT_FACTOR_TOLERANCE:g}" in text["kt_speed_units"]
    assert f"<= {speed.POSITION_AGREEMENT:g}" in text["kt_speed_units"]
    import re

    values = text["kt_speed_units"].split("VALUES", 1)[1].split(")),", 1)[0]
    sql_factors = sorted(float(x) for x in re.findall(r"\(([0-9.]+)\)", values + ")"))
    assert sql_factors == pytest.approx(sorted(f for _, _, f in speed.UNIT_FACTORS), rel=1e-5)
    assert f"{segment.MAX_HOLE_PERIOD_FRACTION:g} * c.t_p_s" in text["kt_no_hole"]
