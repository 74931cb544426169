"""A sea-trial day in one log (issue #21 item 7): seatrial.sim.trial_day and the pipeline on it.

The truth is the MMG KVLCC2 model (seatrial.physics.mmg, independent of the stages): the turning
quantities computed directly from its state (trial_day.turning_truth: midship positions, heading,
u, v_m, r), the programme's manoeuvres and angles. The day is simulated once per module at 1 Hz
(about 3 s CPU) and run through the pipeline once (serial, no model gaps): the day's log in one
vessel folder, the same manoeuvres as one file each (sidecars with kind and angles) in another.

The day's log is split into its manoeuvres by seatrial.segment (issue #21 item 1): each found with
its kind and label, the zigzags' K, T equal to the separate files', the turning circles' quantities
the MMG truth's.
"""

from __future__ import annotations

from datetime import timedelta

import duckdb
import numpy as np
import pytest

from seatrial.physics import mmg
from seatrial.physics.units import KNOT
from seatrial.run.jobs import RunOptions
from seatrial.sim import trial_day as td

TURNING_KEYS = ("advance_m", "transfer_m", "tactical_diameter_m", "steady_diameter_m", "steady_yaw_rate_deg_s",
                "steady_speed_mps", "speed_loss", "drift_angle_deg", "initial_turning_distance_m")


@pytest.fixture(scope="module")
def day():
    return td.simulate_trial_day(rate_hz=1.0)


@pytest.fixture(scope="module")
def pipeline(day, tmp_path_factory):
    """(out folder, connection, run summary) of one run over the day's log and its separate files."""
    from seatrial.run import driver

    root = tmp_path_factory.mktemp("trial_day")
    archive = root / "archive"
    td.write_trial_day(archive / "kvlcc2-day", day)
    files = td.write_manoeuvre_files(archive / "kvlcc2-files", day)
    summary = driver.run(RunOptions(archive=archive, out=root / "out", executor="serial", gaps=False,
                                           traces="all", report=False))  # the report's turning section: below
    con = duckdb.connect(str(root / "out" / "fleet.duckdb"), read_only=True)
    yield root / "out", con, summary, files
    con.close()


def _by_name(day):
    return {m.name: m for m in day.manoeuvres}


# --------------------------------------------------------------------------- the simulated day
def test_the_day_is_one_continuous_log_of_the_programme(day):
    rec = day.record
    assert np.allclose(np.diff(rec.t), 1.0)  # one clock, no gap
    kinds = [(m.kind, m.label, m.side) for m in day.manoeuvres]
    assert kinds == [("turning", "35", 1), ("turning", "35", -1), ("zigzag", "10/10", 1), ("zigzag", "10/10", -1),
                     ("zigzag", "20/20", 1), ("zigzag", "20/20", -1), ("course_keeping", None, 0)]
    st = day.stretches
    assert all(a.t_end_s == b.t_start_s for a, b in zip(st, st[1:]))  # each step continues the last one
    assert {s.step.kind for s in st} >= {"approach", "turning", "zigzag", "hand", "course_keeping", "speed_change"}
    u_test = mmg.DESIGN_SPEED_KN * KNOT
    speed = day.run.speed
    rudder = np.degrees(day.run.delta)
    for m in day.manoeuvres:
        if m.kind == "course_keeping":
            continue
        # a steady approach: the manoeuvre's own log starts APPROACH_KEEP_S before its first order
        a = (day.run.t >= m.t_start_s) & (day.run.t < m.t_execute_s)
        assert m.t_execute_s - m.t_start_s == pytest.approx(td.APPROACH_KEEP_S, abs=1.0)
        assert np.abs(rudder[a]).max() < 2.0, m.name  # autopilot in the light seaway
        assert np.abs(speed[a] / u_test - 1).max() < 0.01, m.name  # the speed has settled
        assert np.degrees(np.abs(day.run.r[a])).max() < 0.05, m.name
    hand = [s for s in st if s.step.kind == "hand"]
    for s in hand:  # the helmsman's orders in whole 5 deg steps
        cmd = np.degrees(day.run.delta_cmd[(day.run.t > s.t_start_s + 1) & (day.run.t <= s.t_end_s)])
        assert np.allclose(cmd / td.HAND_STEP_DEG, np.round(cmd / td.HAND_STEP_DEG), atol=1e-9)
    last = st[-1]
    assert last.step.kind == "speed_change" and speed[-1] / (12.0 * KNOT) == pytest.approx(1.0, abs=0.03)
    for m in day.manoeuvres:
        if m.kind == "zigzag":
            assert len(m.truth["execute_times_s"]) == td.ZIGZAG_EXECUTES


def test_the_mmg_truth_of_the_days_turning_circles(day):
    for m in day.manoeuvres:
        if m.kind != "turning":
            continue
        tr = m.truth
        # the model's own reading (docs/mmg.md: 3.08 / 3.11 L starboard, 3.09 / 3.10 L port from a 10 s approach)
        assert 3.0 < tr["advance_over_l"] < 3.2 and 3.0 < tr["tactical_diameter_over_l"] < 3.2
        assert tr["speed_loss"] == pytest.approx(0.62, abs=0.02)  # docs/mmg.md: 0.38-0.39 U0 after 360 deg
        assert tr["steady_start_deg"] >= 360.0


# --------------------------------------------------------------------------- the manoeuvres as separate files
def test_separate_turning_files_give_the_mmg_truth_within_2_percent(day, pipeline):
    _, con, summary, _ = pipeline
    assert summary.exit_code == 0 and summary.failed_checks == []
    rows = con.execute("SELECT * FROM turning_tests WHERE vessel_id = 'kvlcc2-files'").df().set_index("trial_id")
    for m in day.manoeuvres:
        if m.kind != "turning":
            continue
        row = rows.loc[m.name]
        assert row.side == m.side and row.rudder_nominal_deg == 35.0 and row.track_source == "positions"
        assert row.not_measured is None and bool(row.imo_pass) is True
        for key in TURNING_KEYS:
            assert row[key] == pytest.approx(m.truth[key], rel=0.02), (m.name, key)
        for key in ("advance_m", "transfer_m", "tactical_diameter_m", "steady_diameter_m"):  # measured: <= 0.4 %
            assert row[key] == pytest.approx(m.truth[key], rel=0.005), (m.name, key)


def test_separate_files_are_found_with_their_kinds_and_turning_tests_never_feed_kt_or_j(pipeline, day):
    _, con, _, files = pipeline
    trials = dict(con.execute("SELECT trial_id, kind FROM trials WHERE vessel_id = 'kvlcc2-files'").fetchall())
    assert trials == {m.name: m.kind for m in day.manoeuvres}
    labels = dict(con.execute("SELECT trial_id, zigzag FROM zigzag_trials WHERE vessel_id = 'kvlcc2-files'"
                              ).fetchall())
    assert labels == {m.name: m.label for m in day.manoeuvres if m.kind == "zigzag"}
    turning = [m.name for m in day.manoeuvres if m.kind == "turning"]
    for table in ("kt_estimates", "criterion"):
        n = con.execute(f"SELECT count(*) FROM {table} WHERE vessel_id = 'kvlcc2-files' AND trial_id IN "
                        f"(SELECT unnest(?))", [turning]).fetchone()[0]
        assert n == 0, table
    assert con.execute("SELECT count(*) FROM kt_estimates WHERE vessel_id = 'kvlcc2-files' AND status = 'ok'"
                       ).fetchone()[0] == 12  # the four zigzags, three methods each


def test_the_trace_and_the_report_show_each_turning_tests_track(pipeline, day):
    from types import SimpleNamespace

    from seatrial.report import html, traces, turning_report

    out, con, _, _ = pipeline
    assert turning_report.SECTION in html.SECTIONS  # the hook: the page's navigation and its sections
    page = turning_report.section_turning(SimpleNamespace(out_dir=out))  # what page_chunks yields after "imo"
    assert page.startswith('<section id="turning">') and 'id="turning-tests"' in page
    for m in day.manoeuvres:
        if m.kind != "turning":
            continue
        assert f'id="fig-turning-kvlcc2-files-{m.name}"' in page
        tr = traces.read_trace(out / "traces" / "kvlcc2-files" / f"{m.name}.rrd")
        assert "LineStrips2D:strips" in tr["track/path"]["static"]
        assert tr["track/marks"]["static"]["Points2D:labels"][2].startswith("90°: advance")
        assert tr["events"]["text"][-1].startswith("IMO MSC.137(76) §5.3.1 turning ability: PASS")
    row = con.execute("SELECT turning_verdict, n_turning_tests FROM vessel_imo_verdict WHERE vessel_id = "
                      "'kvlcc2-files'").fetchone()
    assert row == ("pass", 2)


# --------------------------------------------------------------------------- the day's log (segmentation)
def _day_rows(con):
    """The day log's trials with the absolute instant of their first rudder order (UTC)."""
    return con.execute("""
        SELECT t.trial_id, t.kind, t.start_time, z.zigzag, t.first_side, t.rudder_nominal_deg,
               coalesce(c.t_first_execute_s, r.t_execute_s) AS t_exec
        FROM trials AS t
        LEFT JOIN zigzag_trials AS z USING (vessel_id, trial_id)
        LEFT JOIN zigzag_characteristics AS c USING (vessel_id, trial_id)
        LEFT JOIN turning_tests AS r USING (vessel_id, trial_id)
        WHERE t.vessel_id = 'kvlcc2-day'""").df()


def _match(rows, day, m):
    """The day's trial of manoeuvre ``m``: same kind, first order within 30 s (course keeping: overlapping)."""
    want = day.record.start + timedelta(seconds=m.t_execute_s or m.t_start_s)
    cand = rows[rows.kind == m.kind]
    if m.kind == "course_keeping":
        return cand.iloc[0] if len(cand) == 1 else None
    for _, r in cand.iterrows():
        if r.t_exec is not None and np.isfinite(r.t_exec):
            at = r.start_time.to_pydatetime() + timedelta(seconds=float(r.t_exec))
            if abs((at - want).total_seconds()) <= 30.0:
                return r
    return None


def test_every_manoeuvre_of_the_day_is_found_with_its_kind_and_label(pipeline, day):
    _, con, _, _ = pipeline
    rows = _day_rows(con)
    for m in day.manoeuvres:
        r = _match(rows, day, m)
        assert r is not None, f"{m.name}: no {m.kind} trial at its first rudder order"
        if m.kind == "zigzag":
            assert r.zigzag == m.label and r.first_side == ("starboard" if m.side > 0 else "port"), m.name
        elif m.kind == "turning":
            assert r.rudder_nominal_deg == 35.0 and r.first_side == ("starboard" if m.side > 0 else "port"), m.name
    assert len(rows[rows.kind.isin(["zigzag", "turning"])]) == 6  # nothing else taken for a manoeuvre


def test_k_t_of_the_days_zigzags_equal_the_separate_files_within_0p1_percent(pipeline, day):
    _, con, _, _ = pipeline
    rows = _day_rows(con)
    kt = con.execute("SELECT vessel_id, trial_id, method, K, T FROM kt_estimates WHERE status = 'ok'").df()
    for m in day.manoeuvres:
        if m.kind != "zigzag":
            continue
        r = _match(rows, day, m)
        assert r is not None, m.name
        got = kt[(kt.vessel_id == "kvlcc2-day") & (kt.trial_id == r.trial_id)].set_index("method")
        ref = kt[(kt.vessel_id == "kvlcc2-files") & (kt.trial_id == m.name)].set_index("method")
        assert len(ref) == 3 and sorted(got.index) == sorted(ref.index), m.name
        for method in ref.index:
            assert got.loc[method, "K"] == pytest.approx(ref.loc[method, "K"], rel=1e-3), (m.name, method)
            assert got.loc[method, "T"] == pytest.approx(ref.loc[method, "T"], rel=1e-3), (m.name, method)


def test_the_days_turning_circles_give_the_mmg_truth_within_2_percent(pipeline, day):
    _, con, _, _ = pipeline
    rows = _day_rows(con)
    tt = con.execute("SELECT * FROM turning_tests WHERE vessel_id = 'kvlcc2-day'").df().set_index("trial_id")
    for m in day.manoeuvres:
        if m.kind != "turning":
            continue
        r = _match(rows, day, m)
        assert r is not None, m.name
        row = tt.loc[r.trial_id]
        for key in TURNING_KEYS:
            assert row[key] == pytest.approx(m.truth[key], rel=0.02), (m.name, key)


def test_simulate_day_command_writes_the_log_and_the_separate_files(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from seatrial.cli import app
    from seatrial.ingest import ingest_file
    from seatrial.vessel import load_sidecar, load_vessel

    short = (td.Step("approach", 120.0, course_deg=0.0), td.Step("course_keeping", 120.0, course_deg=0.0))
    monkeypatch.setattr(td, "DAY_PROGRAMME", short)  # the command runs the module's programme
    res = CliRunner().invoke(app, ["simulate-day", str(tmp_path), "--rate-hz", "1", "--separate"])
    assert res.exit_code == 0, res.output
    assert "1 manoeuvres" in res.output and "1 manoeuvre files" in res.output
    log = tmp_path / "kvlcc2-day" / "trial_day.nmea"
    frame = ingest_file(log, load_vessel(tmp_path / "kvlcc2-day" / "vessel.toml"),
                        load_sidecar(log.with_suffix(".toml")), None).frame
    assert frame["t"].iloc[-1] == pytest.approx(240.0) and frame["lat_deg"].notna().all()
    assert load_sidecar(tmp_path / "kvlcc2-files" / "course_keeping.toml").kind == "course_keeping"


def test_a_speed_change_step_without_its_speed_is_refused_by_name():
    # found by mypy (issue #20 item 5): Step.speed_kn defaults to None and reached the arithmetic
    # (a bare TypeError) instead of a message naming the step and the field
    with pytest.raises(ValueError, match="'speed_change' step needs its speed_kn"):
        td.simulate_trial_day((td.Step("speed_change", 60.0, course_deg=0.0),), rate_hz=1.0)
