"""K, T from course keeping as a stage (seatrial.course), the set heading as data, the views
(issue #23). Truths: the simulator (seatrial.sim.course_keeping), pynmea2 for HSC, IEC 61162-1's
HTD/HTC field order (as implemented by the Java Marine API, net.sf.marineapi HTDSentence /
HTCSentence, and a Swift NMEA parser: override, rudder, direction, steering mode, ..., field 10 the
heading to steer), and the inverse-variance and least-squares formulas for the views."""

from __future__ import annotations

import math
from datetime import date

import numpy as np
import pandas as pd
import pytest
from helpers import cargo_vessel, sentence, tag

from seatrial import course, detect
from seatrial.ingest import ingest_file
from seatrial.ingest.nmea import parse_nmea
from seatrial.sim.course_keeping import linear_plant, simulate_stretch
from seatrial.sim.rawwriters import write_canonical_csv, write_nmea_tag
from seatrial.sim.schedules import fouled_indices
from seatrial.store import db
from seatrial.vessel import TrialMeta

V = cargo_vessel()


def _frame(tmp_path, name="ck.nmea", writer=write_nmea_tag, **kw):
    plant = linear_plant(2.0, 2.2, V.lpp_m, V.speed_mps, 0.3)
    rec = simulate_stretch(plant, speed_mps=V.speed_mps, **kw)
    path = writer(tmp_path / name, rec)
    return plant, rec, ingest_file(path, V).frame


def _rows(frame):
    det = detect.detect_trial(frame, V, TrialMeta())
    assert det.kind == "course_keeping"
    return course.course_keeping_rows(frame, det, V, TrialMeta(date="2026-05-04", loading="laden"))


# ------------------------------------------------------------------ the set heading as data

def test_htd_heading_to_steer_is_read_under_heading_control_only():
    """HTD/HTC field 10 is the heading to steer; it counts only in the heading-control modes
    S, H, T (field 4) without an override (field 1 'A')."""
    t0 = 1772445600
    lines = []
    for i, (override, mode, hts) in enumerate([("V", "S", "91.5"), ("V", "H", "92.0"), ("A", "S", "93.0"),
                                                ("V", "M", "94.0"), ("V", "T", "95.5")]):
        lines.append(tag(f"c:{t0 + i}") + sentence(f"APHTD,{override},,,{mode},N,,,,,{hts},,,T,A,A,A,90.0"))
        lines.append(tag(f"c:{t0 + i}") + sentence(f"APHTC,{override},,,{mode},N,,,,,{hts},,,T"))
    res = parse_nmea(("\r\n".join(lines) + "\r\n").encode())
    for name in ("HTD", "HTC"):
        got = res.sentences[name]["set_heading_deg"]
        np.testing.assert_array_equal(got, [91.5, 92.0, np.nan, np.nan, 95.5])
    gen = parse_nmea(("\r\n".join(lines) + "\r\n").encode(), compiled=False)
    np.testing.assert_array_equal(gen.sentences["HTD"]["set_heading_deg"], res.sentences["HTD"]["set_heading_deg"])


def test_hsc_is_read_as_pynmea2_reads_it():
    pynmea2 = pytest.importorskip("pynmea2")
    body = "APHSC,123.4,T,120.1,M"
    line = sentence(body)
    ref = pynmea2.parse(line)
    res = parse_nmea((tag("c:1772445600") + line + "\r\n").encode())
    assert res.sentences["HSC"]["set_heading_deg"][0] == float(ref.heading_true)


@pytest.mark.parametrize("name, writer", [("ck.nmea", write_nmea_tag), ("ck.csv", write_canonical_csv)])
def test_logged_set_heading_reaches_the_frame_and_its_changes(tmp_path, name, writer):
    """The simulator's set-course changes (HTD at 1 Hz, the CSV column) come back as the
    canonical set_heading_deg and as the stretch's changes, at their instants."""
    _, rec, frame = _frame(tmp_path, name, writer, rng=np.random.default_rng(2), duration_s=1500.0)
    sh = frame["set_heading_deg"].to_numpy()
    assert np.isfinite(sh).mean() > 0.99
    det = detect.detect_trial(frame, V, TrialMeta())
    (st,) = course.course_stretches(frame, det)
    assert st.source == "logged"
    truth = rec.truth["course_changes"]
    assert [round(c[1], 1) for c in st.changes] == [c[1] for c in truth]
    for (t, _), (tt, _) in zip(st.changes, truth):
        assert abs(t - tt) <= 1.0


def test_heading_steps_stand_in_for_an_unlogged_set_heading(tmp_path):
    _, rec, frame = _frame(tmp_path, rng=np.random.default_rng(2), duration_s=1500.0)
    frame = frame.assign(set_heading_deg=np.nan)
    det = detect.detect_trial(frame, V, TrialMeta())
    (st,) = course.course_stretches(frame, det)
    assert st.source == "heading"
    truth = rec.truth["course_changes"]
    assert len(st.changes) == len(truth)
    for (t, d), (tt, dd) in zip(st.changes, truth):
        assert abs(t - tt) < 120.0 and np.sign(d) == np.sign(dd)


# ------------------------------------------------------------------ verdicts

@pytest.mark.parametrize("rate_hz", [1.0, 10.0])
@pytest.mark.parametrize("case, kw, code", [
    ("no changes", dict(duration_s=3600.0, n_changes=0), "no_course_changes"),
    ("+-2 deg", dict(duration_s=1800.0, n_changes=4, amplitude_deg=2.0), "no_course_changes"),
    ("10 min", dict(duration_s=600.0, n_changes=3), "too_short"),
    ("rough", dict(duration_s=1800.0, sea="rough"), ("rough_sea", "too_short")),
])
def test_uninformative_stretches_are_declared_so(tmp_path, rate_hz, case, kw, code):
    """No number for a stretch the data cannot determine (the bench counts >= 100 such records).
    In a rough sea the autopilot's rudder passes 20 deg: the record splits into pieces, each
    too rough or too short."""
    _, _, frame = _frame(tmp_path, rng=np.random.default_rng(7), rate_hz=rate_hz, **kw)
    rows = _rows(frame)
    assert rows
    for row in rows:
        assert row["verdict"] == "not_informative" and row["reason"].startswith(code), row["reason"]
        assert row["K"] is None and row["T"] is None and row["K_prime"] is None


def test_informative_stretch_row(tmp_path):
    plant, _, frame = _frame(tmp_path, rng=np.random.default_rng(1), duration_s=1800.0)
    (row,) = _rows(frame)
    assert row["verdict"] == "informative" and row["reason"] is None
    assert row["K_lo"] < plant.K < row["K_hi"] and row["T_lo"] < plant.T < row["T_hi"]
    assert row["K_prime"] == pytest.approx(row["K"] * V.lpp_m / row["speed_mps"])
    assert row["trial_date"] == "2026-05-04" and row["loading"] == "laden" and row["n_course_changes"] == 3
    assert row["hessian_agrees"] is True and row["model"] == "nomoto"
    assert set(row) == set(course.COLUMNS)


def _plain_frame(duration_s=1800.0, **cols):
    """A 1 Hz frame on a straight course (no fit needed: the a-priori rules decide first)."""
    t = np.arange(0.0, duration_s + 1.0)
    base = dict(t=t, heading_deg=np.full(t.size, 90.0), rudder_deg=np.full(t.size, 0.0),
                speed_mps=np.full(t.size, V.speed_mps))
    base.update({k: (v(t) if callable(v) else v) for k, v in cols.items()})
    return pd.DataFrame(base)


@pytest.mark.parametrize("case, cols, code", [
    ("no rudder logged", dict(rudder_deg=lambda t: np.full(t.size, np.nan)), "no_heading"),
    ("no speed", dict(speed_mps=lambda t: np.full(t.size, np.nan)), "no_speed"),
    ("rudder held", {}, "no_rudder_activity"),
])
def test_a_priori_rules_without_a_fit(case, cols, code):
    """The rules the simulated records never reach: no rudder in the stretch (a hole is interpolated
    over: seatrial.physics.grid.resample), a record with no speed,
    an autopilot that never moves the rudder (std 0 < MIN_RUDDER_STD_DEG), each with 3 logged
    changes of 5 deg over 30 min, so the earlier rules pass."""
    st = course.Stretch(0.0, 1800.0, ((300.0, 5.0), (900.0, -5.0), (1500.0, 5.0)), "logged")
    row = course.stretch_row(_plain_frame(**cols), st, V, meta=TrialMeta())
    assert row["verdict"] == "not_informative" and row["reason"].startswith(code + ": "), row["reason"]
    assert row["K"] is None and row["model"] is None


def test_trial_date_from_the_metadata_else_the_first_timestamp():
    st = course.Stretch(0.0, 1800.0, (), "heading")
    stamps = dict(timestamp=lambda t: pd.Timestamp("2026-03-02T23:59:00Z") + pd.to_timedelta(t, unit="s"))
    assert course.stretch_row(_plain_frame(**stamps), st, V)["trial_date"] == "2026-03-02"
    assert course.stretch_row(_plain_frame(**stamps), st, V, meta=TrialMeta(date="2026-05-04"))["trial_date"] \
        == "2026-05-04"
    assert course.stretch_row(_plain_frame(), st, V)["trial_date"] is None


# ------------------------------------------------------------------ views

def _db(tmp_path):
    con = db.open_database(tmp_path / "fleet.duckdb")
    db.apply_views(con)
    return con


def _ck_row(vessel, trial, day, t_prime, half=0.10, k_prime=2.0, verdict="informative"):
    row = dict.fromkeys(course.COLUMNS)
    row.update(vessel_id=vessel, trial_id=trial, stretch=0, trial_date=day, verdict=verdict, speed_mps=7.5,
               K_prime=k_prime, K_prime_lo=k_prime * (1 - half), K_prime_hi=k_prime * (1 + half),
               T_prime=t_prime, T_prime_lo=t_prime / (1 + half) ** 1, T_prime_hi=t_prime * (1 + half))
    if verdict != "informative":
        row.update(K_prime=None, K_prime_lo=None, K_prime_hi=None, T_prime=None, T_prime_lo=None,
                   T_prime_hi=None, reason="no_course_changes: 0 set-course change(s)")
    return row


def test_trend_view_finds_the_fouling_rate_and_the_docking(tmp_path):
    """T' rising 6 %/year with a docking after 24 months (T' down 12 %), one period a month,
    8 stretches each (their T' drawn within their +-12 % intervals): t_prime_trend recovers the
    rate inside its 95 % interval with the right sign, kt_periods flags exactly the docking
    month 'down' (the intervals of consecutive months do not overlap only there)."""
    rng = np.random.default_rng(5)
    start, dock = date(2026, 1, 1), date(2028, 1, 1)
    rows = []
    for m in range(36):
        d = date(2026 + m // 12, m % 12 + 1, 10)
        _, tp = fouled_indices(2.0, 2.5, d, [dock], 6.0, start=start)
        for s in range(8):
            half = 0.12
            se = math.log(1 + half) / 1.96
            rows.append(_ck_row("v1", f"t{m:02d}-{s}", d.isoformat(), tp * math.exp(rng.normal(0, se)), half))
    rows.append(_ck_row("v1", "calm", "2026-02-11", 0, verdict="not_informative"))
    con = _db(tmp_path)
    df = pd.DataFrame(rows)
    con.register("df", df)
    con.execute("INSERT INTO course_keeping_estimates BY NAME SELECT * FROM df")
    per = con.execute("SELECT * FROM course_keeping_periods ORDER BY period").df()
    assert len(per) == 36 and per["n_stretches"].sum() == 289 and per["n_informative"].sum() == 288
    assert "no_course_changes" in per["not_informative_reasons"].dropna().iloc[0]
    shifts = con.execute("SELECT period, t_prime_shift FROM kt_periods WHERE source = 'combined' "
                         "AND t_prime_shift IS NOT NULL").fetchall()
    assert [(str(p), s) for p, s in shifts] == [("2028-01-01", "down")]
    pct, lo, hi, nd = con.execute("SELECT t_prime_pct_per_year, t_prime_pct_per_year_lo, t_prime_pct_per_year_hi, "
                                  "n_dockings FROM t_prime_trend").fetchone()
    assert nd == 1 and lo < 6.0 < hi and lo > 0 and hi - lo < 4.0
    # the same numbers by a direct weighted least squares with one level per hull period
    p = con.execute("SELECT period, hull_period, T_prime, T_prime_log_se FROM kt_periods WHERE source = 'combined' "
                    "ORDER BY period").df()
    x = (pd.to_datetime(p["period"]) - pd.Timestamp("1970-01-01")).dt.total_seconds() / (365.25 * 86400)
    X = np.column_stack([x, p["hull_period"] == 0, p["hull_period"] == 1]).astype(float)
    w = 1 / p["T_prime_log_se"] ** 2
    beta = np.linalg.solve(X.T @ (X * w.to_numpy()[:, None]), X.T @ (w * np.log(p["T_prime"])))
    assert pct == pytest.approx(100 * (math.exp(beta[0]) - 1), rel=1e-9)


def test_report_section_shows_the_trend_and_the_uninformative_stretches(tmp_path):
    """The report's course-keeping section (report/course_section.py): the side-by-side table, one
    figure per vessel whose caption gives the T' drift, and the stretch that was not informative
    with its reason."""
    from seatrial.report.course_section import section_course_chunks

    con = _db(tmp_path)
    rows = [_ck_row("v1", f"t{m}", date(2026, m + 1, 5).isoformat(), 2.5 * (1 + 0.01 * m)) for m in range(6)]
    rows.append(_ck_row("v1", "calm", "2026-02-11", 0, verdict="not_informative"))
    con.register("df", pd.DataFrame(rows))
    con.execute("INSERT INTO course_keeping_estimates BY NAME SELECT * FROM df")
    page = "".join(section_course_chunks(tmp_path, con=con))
    assert 'id="course-vs-zigzag"' in page and 'id="course-trend-v1"' in page and "<svg" in page
    assert "% a year" in page and "no_course_changes" in page and "calm" in page


def test_dated_sample_vessel_shows_the_rising_time_constant(tmp_path):
    """`python -m seatrial.sim.sample_archive --dated` adds bulker-e (seven dates over two years,
    T' +10 %/year): its first and last course-keeping records, ingested from their raw files, are
    informative and cover their true T' (20 % apart)."""
    from seatrial.sim.sample_archive import DATED_DATES, dated_vessel
    from seatrial.vessel import load_vessel

    truth = dated_vessel(tmp_path)
    vessel = load_vessel(tmp_path / "bulker-e" / "vessel.toml")
    ck = [t for t in truth["trials"] if t["kind"] == "course_keeping"]
    assert [t["date"] for t in ck] == list(DATED_DATES)
    for tr in (ck[0], ck[-1]):
        frame = ingest_file(tmp_path / tr["file"], vessel).frame
        det = detect.detect_trial(frame, vessel, TrialMeta(kind="course_keeping"))
        (row,) = course.course_keeping_rows(frame, det, vessel, TrialMeta(date=tr["date"]))
        assert row["verdict"] == "informative" and row["changes_source"] == "logged", row["reason"]
        assert row["T_prime_lo"] < tr["t_prime"] < row["T_prime_hi"]
    assert ck[-1]["t_prime"] / ck[0]["t_prime"] == pytest.approx(1.2, abs=0.01)


def test_a_vessel_without_informative_course_keeping_gets_a_line_not_a_trend_figure(tmp_path, monkeypatch):
    """A vessel whose course-keeping stretches were all not informative has in kt_periods only
    its zigzag values (and their 'combined' copy): no trend figure is drawn for it (that figure
    showed nothing from course keeping, and cost the fleet bench 0.9 CPU-s per vessel), a line
    says why; a vessel with a course-keeping period keeps its figure."""
    from seatrial.report import course_section

    def periods(vid, sources):
        return [{"vessel_id": vid, "period": date(2026, 2, 1), "loading": None, "source": s, "n": 3.0,
                 "K_prime": 2.0, "K_prime_lo": 1.8, "K_prime_hi": 2.2, "T_prime": 2.5, "T_prime_lo": 2.2,
                 "T_prime_hi": 2.8, "t_prime_shift": None} for s in sources]
    cols = ["loading", "n_informative", "K_prime_ck", "K_prime_ck_lo", "K_prime_ck_hi", "K_prime_zz", "T_prime_ck",
            "T_prime_ck_lo", "T_prime_ck_hi", "T_prime_zz", "n_zigzags"]
    side = pd.DataFrame({"vessel_id": ["v1", "v2"], "n_stretches": [4, 3], **{c: [None, None] for c in cols}})
    d = {"side": side,
         "periods": pd.DataFrame(periods("v1", ["course_keeping", "zigzag", "combined"])
                                 + periods("v2", ["zigzag", "combined"])),
         "trend": pd.DataFrame(columns=["vessel_id"]), "uninformative": pd.DataFrame()}
    assert list(course_section.figure_calls(tmp_path, d=d)) == [("course_trend", "v1")]
    monkeypatch.setattr(course_section, "load", lambda out_dir, con=None: d)
    page = "".join(course_section.section_course_chunks(tmp_path, svgs={("course_trend", "v1"): "<svg>v1</svg>"}))
    assert "<svg>v1</svg>" in page
    assert 'id="course-trend-v2"' in page and "v2: no informative course-keeping stretch" in page
    assert page.count("<figure") == 1
