"""No result is silently wrong (issue #10 item 2).

Each case the issue saw, rebuilt from the forward model (seatrial.sim.simulate: closed-loop
zigzag and autopilot records) written by the raw writers, then read back through the
stages, and once through the whole driver (serial executor, real DuckDB):

- a course-keeping log whose sidecar says ``kind = "zigzag"`` (was: K' = 531, status ok);
- one 1e308 cell in the rate of turn (was: J = inf, status ok);
- a 10/10 labelled 20/20 (was: a 0.19 deg overshoot and an IMO pass);
- sidecar ``rudder_deg = 0`` or ``1000``, ``trigger_deg = -5`` (were accepted);
- one method's crash (ZeroDivisionError) failed all three rows and its text became the reason.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import duckdb
import numpy as np
import pytest

from seatrial import criterion, detect, identify
from seatrial.common.errors import VesselConfigError
from seatrial.common.resources import FORMATS_DIR, SQL_DIR
from seatrial.ingest import ingest_file
from seatrial.physics.imo import imo_verdict
from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto
from seatrial.run.jobs import RunOptions
from seatrial.sim.rawwriters import write_canonical_csv, write_nmea_tag, write_sidecar, write_vessel_toml
from seatrial.sim.simulate import simulate_course_keeping_record, simulate_fleet, simulate_zigzag_record
from seatrial.vessel import TrialMeta, load_sidecar, load_vessel, parse_sidecar

# A 150 m cargo ship at 7.5 m/s with K' = 2.0, T' = 2.2 (sample_trials/README.md, cargo-a;
# inside the simulator's cargo ranges, seatrial.sim.simulate.HULLS)
L, U = 150.0, 7.5
K, T = 2.0 * U / L, 2.2 * L / U
VESSEL_TOML = {"id": "v1", "name": "Cargo 150 m", "hull_form": "cargo", "lpp_m": L, "beam_m": 21.4,
               "draught_m": 8.6, "block_coefficient": 0.7, "speed_kn": U / KNOT, "rudder_area_m2": 26.0}


def _archive(tmp_path: Path) -> Path:
    folder = tmp_path / "archive" / "v1"
    write_vessel_toml(folder / "vessel.toml", VESSEL_TOML)
    return folder


def _zigzag(rudder, trigger, seed=2, first_side=1):
    return simulate_zigzag_record(LinearNomoto(K, T, 0.3), rudder, trigger, first_side=first_side,
                                  rng=np.random.default_rng(seed), speed_mps=U)


def _course_keeping(seed=1):
    return simulate_course_keeping_record(LinearNomoto(K, T, 0.0), duration_s=900.0, rate_hz=2.0,
                                          rng=np.random.default_rng(seed), speed_mps=U)


def _read(path: Path):
    """(frame, vessel, meta) of a written trial, through the sidecar loader and ingest."""
    vessel = load_vessel(path.parent / "vessel.toml")
    meta = load_sidecar(path.with_suffix(".toml"))
    return ingest_file(path, vessel, meta, FORMATS_DIR).frame, vessel, meta


# --------------------------------------------------------------------------- kind = "zigzag" on course keeping
@pytest.mark.parametrize("sidecar", [{"kind": "zigzag"},
                                     {"kind": "zigzag", "rudder_deg": 10.0, "trigger_deg": 10.0}])
def test_course_keeping_log_labelled_zigzag_is_not_analysed_as_one(tmp_path, sidecar):
    """The autopilot reverses the rudder about the set course (it answers the heading), so
    the heading deviation at its reversals is a fraction of a degree, not a trigger: the
    record is not a zigzag whatever the sidecar says; the warning names the sidecar field.
    Before: kind zigzag, output_error K' = 492, T' = 18,783, status ok."""
    folder = _archive(tmp_path)
    write_canonical_csv(folder / "ck.csv", _course_keeping())
    write_sidecar(folder / "ck.toml", sidecar)
    frame, vessel, meta = _read(folder / "ck.csv")
    det = detect.detect_trial(frame, vessel, meta)
    assert det.kind == "other" and det.characteristics is None
    assert any("sidecar kind = 'zigzag' contradicts the data" in w for w in det.warnings)
    rows = identify.identify_trial(frame, det, vessel)
    assert {r["status"] for r in rows} == {"not_applicable"}
    assert criterion.record_criterion(frame, det, vessel, trial_id="ck") == []
    # the same record without the sidecar's kind stays what the data say: course keeping
    assert detect.detect_trial(frame, vessel, TrialMeta()).kind == "course_keeping"


# --------------------------------------------------------------------------- 10/10 labelled 20/20
@pytest.mark.parametrize("true,label", [((10.0, 10.0), (20.0, 20.0)), ((20.0, 20.0), (10.0, 10.0)),
                                        ((20.0, 10.0), (20.0, 20.0))])
def test_mislabelled_zigzag_is_analysed_as_what_it_is(tmp_path, true, label):
    """The data win over the sidecar's nominal angles, with a flag naming the field: the
    overshoots, IMO limits and verdict equal those of the correctly labelled trial.
    Before: the 10/10 labelled 20/20 stored a -1.5 deg first overshoot (|y_max| - 20) and
    an IMO pass."""
    folder = _archive(tmp_path)
    rec = _zigzag(*true)
    write_nmea_tag(folder / "zz.nmea", rec)
    write_sidecar(folder / "zz.toml", {"kind": "zigzag", "rudder_deg": label[0], "trigger_deg": label[1]})
    frame, vessel, meta = _read(folder / "zz.nmea")
    det = detect.detect_trial(frame, vessel, meta)
    right = detect.detect_trial(frame, vessel, TrialMeta(kind="zigzag", rudder_deg=true[0], trigger_deg=true[1]))
    assert (det.rudder_nominal_deg, det.trigger_nominal_deg) == true
    c, r = det.characteristics, right.characteristics
    for key in ("imo_first_overshoot_deg", "imo_second_overshoot_deg", "imo_first_limit_deg",
                "imo_second_limit_deg", "imo_pass", "t_p_s", "y_a_deg"):
        assert c[key] == r[key], key
    # the truth of the simulation: first overshoot = first heading extreme - trigger
    y = rec.heading_sim_deg - rec.truth["psi0_deg"]
    t_ex = rec.truth["execute_times_s"]
    sel = (rec.t > t_ex[1]) & (rec.t < t_ex[2])
    assert c["imo_first_overshoot_deg"] == pytest.approx(np.max(np.abs(y[sel])) - true[1], abs=0.1)
    if true[0] == true[1]:
        v = imo_verdict(vessel.l_over_v_s, true[0], true[1], c["imo_first_overshoot_deg"],
                        c["imo_second_overshoot_deg"])
        assert c["imo_pass"] == v.passed
    flags = c["flags"] or ""
    for key, (t_, l_) in zip(("rudder_deg", "trigger_deg"), zip(true, label)):
        assert (f"sidecar {key} = {l_:g} contradicts" in flags) == (t_ != l_), flags
    assert not any("contradicts" in w for w in right.warnings)


def test_fleet_sidecars_right_never_flagged_wrong_always_corrected(tmp_path):
    """No false alarm and no miss over a simulated fleet (closed-loop zigzags with helmsman
    delays 0.5-3 s, second-order, dead-time and wave-yaw effects, all five raw formats):
    with the true sidecars no zigzag is flagged and the angles are the truth; with 10/10
    and 20/20 swapped every trial is analysed with its true angles. The bounds were chosen
    on seeds 3-5 (seatrial.detect); this is seed 11."""
    truth = simulate_fleet(tmp_path / "fleet", 4, 5, seed=11, rate_hz=1.0)
    n = 0
    for row in truth:
        if row["kind"] != "zigzag":
            continue
        path = tmp_path / "fleet" / row["file"]
        frame, vessel, meta = _read(path)
        det = detect.detect_trial(frame, vessel, meta)
        assert det.kind == "zigzag" and not [w for w in det.warnings if "contradicts" in w], row["trial_id"]
        assert (det.rudder_nominal_deg, det.trigger_nominal_deg) == (row["rudder_deg"], row["trigger_deg"])
        if row["rudder_deg"] == row["trigger_deg"]:
            other = 30.0 - row["rudder_deg"]
            wrong = TrialMeta(kind="zigzag", rudder_deg=other, trigger_deg=other)
            det2 = detect.detect_trial(frame, vessel, wrong)
            assert (det2.rudder_nominal_deg, det2.trigger_nominal_deg) == (row["rudder_deg"], row["trigger_deg"])
            n += 1
    assert n >= 10


# --------------------------------------------------------------------------- sidecar ranges and format
@pytest.mark.parametrize("key,value", [("rudder_deg", 0), ("rudder_deg", 1000), ("trigger_deg", -5),
                                       ("rudder_deg", 0.5), ("trigger_deg", 50.0)])
def test_sidecar_angles_outside_practice_rejected(tmp_path, key, value):
    """Nominal angles of zigzags in practice: 10/10 and 20/20 at sea (IMO MSC.137(76)), 5/1 to
    35/5 in basins; 1..45 deg (seatrial.vessel docstring). The message names file and key."""
    p = tmp_path / "t.toml"
    write_sidecar(p, {"kind": "zigzag", key: value})
    with pytest.raises(VesselConfigError) as err:
        load_sidecar(p)
    assert err.value.key == key and str(p) in str(err.value) and "1..45" in str(err.value)


@pytest.mark.parametrize("value", [1.0, 5.0, 10.0, 20.0, 35.0, 45.0])
def test_sidecar_angles_of_practice_accepted(value):
    assert parse_sidecar({"rudder_deg": value, "trigger_deg": value}).rudder_deg == value


@pytest.mark.parametrize("fmt", ["../../x", "/etc/passwd", "formats/bridgelog_eu", "bridgelog_eu.toml",
                                 "Bridgelog_EU", "..", ""])
def test_sidecar_format_must_be_a_plain_name(tmp_path, fmt):
    """A format name becomes schemas/formats/NAME.toml: a path would load a file from
    outside that folder. Before: format = "../../x" read ../../x.toml."""
    outside = tmp_path / "x.toml"
    outside.write_text("name = 'x'\n")
    p = tmp_path / "a" / "b" / "t.toml"
    p.parent.mkdir(parents=True)
    write_sidecar(p, {"format": fmt})
    with pytest.raises(VesselConfigError) as err:
        load_sidecar(p)
    assert err.value.key == "format" and str(p) in str(err.value)
    with pytest.raises(VesselConfigError):
        TrialMeta(format=fmt)  # also for metas built in code


# --------------------------------------------------------------------------- K', T' physical range
def test_implausible_indices_are_never_ok(tmp_path):
    """A ship's first-order indices lie within 0.05 < K' < 20, 0.05 < |T'| < 50 (sources in
    seatrial.identify). A vessel.toml with the length in hundreds of metres (lpp_m = 1.5 for
    150 m) makes every estimate K' = 0.02, T' = 220: status 'implausible' with the values,
    never 'ok'; with the right length all three are ok."""
    rec = _zigzag(10.0, 10.0)
    folder = _archive(tmp_path)
    write_canonical_csv(folder / "zz.csv", rec)
    frame, vessel, _ = _read(folder / "zz.csv")
    det = detect.detect_trial(frame, vessel, TrialMeta())
    good = {r["method"]: r for r in identify.identify_trial(frame, det, vessel)}
    assert {r["status"] for r in good.values()} == {"ok"}
    assert good["output_error"]["K_prime"] == pytest.approx(2.0, rel=0.02)
    wrong = dataclasses.replace(vessel, lpp_m=1.5)
    for r in identify.identify_trial(frame, det, wrong):
        assert r["status"] == "implausible" and r["K"] is None and r["K_prime"] is None
        m = re.search(r"K' = ([\d.]+) outside 0\.05 < K' < 20 and T' = ([\d.]+) outside 0\.05 < \|T'\| < 50",
                      r["reason"])
        assert m, r["reason"]
        assert float(m.group(1)) == pytest.approx(2.0 * 1.5 / L, rel=0.05)  # K' = K L/U with L = 1.5 m
        assert float(m.group(2)) == pytest.approx(2.2 * L / 1.5, rel=0.05)  # T' = T U/L


def test_implausible_reason_bounds():
    assert identify.implausible_reason(2.0, 2.2) is None
    assert identify.implausible_reason(531.0, 2.2).startswith("implausible: K' = 531 outside")
    assert "T' = -60" in identify.implausible_reason(2.0, -60.0)
    assert identify.implausible_reason(2.0, -3.5) is None  # a course-unstable ship (T < 0) is a ship
    assert "nan" in identify.implausible_reason(float("nan"), 2.0)


@pytest.mark.marin  # skipped with the reason when the data is absent (tests/data_paths.py)
@pytest.mark.parametrize("name", ["10", "-10", "20", "-20"])
def test_marin_runs_stay_ok(name):
    """The real KVLCC2 runs (README: K' 1.1-4.4, T' 2.2-9.5) are inside the physical range:
    no estimate becomes implausible, with or without the true sidecar angles."""
    from helpers import KVLCC2, marin_frame

    frame = marin_frame(name)
    a = abs(float(name))
    for meta in (TrialMeta(), TrialMeta(kind="zigzag", rudder_deg=a, trigger_deg=a)):
        det = detect.detect_trial(frame, KVLCC2, meta)
        assert not [w for w in det.warnings if "contradicts" in w]
        rows = {r["method"]: r for r in identify.identify_trial(frame, det, KVLCC2)}
        assert rows["output_error"]["status"] == "ok"
        assert "implausible" not in {r["status"] for r in rows.values()}


def test_sql_check_uses_the_same_bounds():
    """sql/checks/kt_prime_plausible.sql repeats seatrial.identify's bounds: they must be equal."""
    sql = (SQL_DIR / "checks" / "kt_prime_plausible.sql").read_text()
    m = re.search(r"NOT \(K_prime > ([\d.]+) AND K_prime < ([\d.]+) AND T_prime > ([\d.]+) AND "
                  r"T_prime < ([\d.]+)\)", sql)
    assert m, "the bounds expression of the check changed: update this test"
    assert tuple(float(x) for x in m.groups()) == identify.K_PRIME_RANGE + identify.T_PRIME_ABS_RANGE


# --------------------------------------------------------------------------- non-finite J
@pytest.mark.parametrize("cell", [1e308 / 60.0,  # a ROT cell of 1e308 deg/min, as ingest converts it
                                  1e308])          # r' = r L/U overflows
def test_non_finite_j_is_never_ok(tmp_path, cell):
    """One absurd cell makes the mean square overflow: J = inf. Such a row gets status
    'implausible' and a reason naming the term; the other constraint/variant rows of the
    same trial are not 'ok' with inf either. Before: J = inf with status ok (1e308/60), or
    the whole trial's criterion rows lost to a ValueError (1e308 deg/s overflows r').
    (A NaN or inf sample is not used: the segment is interpolated over finite samples.)"""
    folder = _archive(tmp_path)
    write_canonical_csv(folder / "ck.csv", _course_keeping())
    frame, vessel, meta = _read(folder / "ck.csv")
    det = detect.detect_trial(frame, vessel, meta)
    ok_rows = criterion.record_criterion(frame, det, vessel, trial_id="ck")
    assert ok_rows and all(r["status"] == "ok" and math.isfinite(r["J"]) for r in ok_rows)
    frame = frame.copy()
    frame.loc[frame.index[len(frame) // 2], "yaw_rate_deg_s"] = cell
    rows = criterion.record_criterion(frame, det, vessel, trial_id="ck")
    assert len(rows) == len(ok_rows)
    for r in rows:
        assert r["status"] != "ok" or math.isfinite(r["J"]), r
    raw = [r for r in rows if r["variant"] == "raw"]
    assert raw and all(r["status"] == "implausible" and r["J"] is None for r in raw)
    assert all("rate term" in r["reason"] and "not finite" in r["reason"] for r in raw)


# --------------------------------------------------------------------------- one method's crash
def _zigzag_case(tmp_path):
    folder = _archive(tmp_path)
    write_canonical_csv(folder / "zz.csv", _zigzag(10.0, 10.0))
    frame, vessel, meta = _read(folder / "zz.csv")
    return frame, detect.detect_trial(frame, vessel, meta), vessel


@pytest.mark.parametrize("target,method", [("quick_method", "journee_quick"),
                                           ("output_error_fit", "output_error"),
                                           ("event_zigzag", "exact_match")])
def test_one_method_crash_fails_that_row_only(tmp_path, monkeypatch, target, method):
    """A ZeroDivisionError inside one method: that row 'failed' with a coded reason and no
    exception text; the other two rows are 'ok'; the detail goes to the warnings.
    Before: identify_trial raised, and the worker stored all three rows as failed with the
    reason 'ZeroDivisionError: float division by zero'."""
    frame, det, vessel = _zigzag_case(tmp_path)

    def boom(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(identify, target, boom)
    warnings: list[str] = []
    rows = {r["method"]: r for r in identify.identify_trial(frame, det, vessel, warnings=warnings)}
    bad = rows[method]
    assert bad["status"] == "failed" and bad["K"] is None
    assert bad["reason"].startswith(f"failed: {method} ")
    assert "ZeroDivision" not in bad["reason"] and "division by zero" not in bad["reason"]
    for m, r in rows.items():
        if m != method:
            assert r["status"] == "ok", (m, r["reason"])
    assert any("ZeroDivisionError: float division by zero" in w for w in warnings)


def test_crash_through_the_driver_stores_coded_reasons(tmp_path, monkeypatch):
    """The whole run (serial executor, in this process, real DuckDB): the four seen cases
    in one archive. Stored: the crashed method's row failed with a coded reason, the other
    rows ok, the exception text only in the warnings; no 'ok' estimate outside the physical
    range and no 'ok' J that is not finite; the mislabelled 10/10 stored as 10/10 with a
    failed IMO check where it fails; the out-of-range sidecar rejected naming its field."""
    from seatrial.run import driver

    folder = _archive(tmp_path)
    write_canonical_csv(folder / "v1-zz10.csv", _zigzag(10.0, 10.0))
    write_sidecar(folder / "v1-zz10.toml", {"kind": "zigzag", "rudder_deg": 20.0, "trigger_deg": 20.0})
    write_canonical_csv(folder / "v1-ck.csv", _course_keeping())
    write_sidecar(folder / "v1-ck.toml", {"kind": "zigzag"})
    ck2 = folder / "v1-ck-rot.csv"
    write_canonical_csv(ck2, _course_keeping(seed=4))
    lines = ck2.read_text().splitlines()
    cells = lines[200].split(",")
    cells[3] = "1e308"  # rot_deg_min
    lines[200] = ",".join(cells)
    ck2.write_text("\n".join(lines) + "\n")
    write_sidecar(folder / "v1-ck-rot.toml", {"kind": "course_keeping"})
    write_canonical_csv(folder / "v1-zz20.csv", _zigzag(20.0, 20.0, seed=5))
    write_sidecar(folder / "v1-zz20.toml", {"kind": "zigzag", "rudder_deg": 0})

    def boom(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(identify, "quick_method", boom)
    out = tmp_path / "out"
    driver.run(RunOptions(archive=tmp_path / "archive", out=out, executor="serial", traces="none",
                                 gaps=False))
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        kt = {(r[0], r[1]): r[2:] for r in con.execute(
            "SELECT trial_id, method, status, reason, K_prime, T_prime FROM kt_estimates").fetchall()}
        files = {r[0]: r[1:] for r in con.execute("SELECT path, status, reason, warnings FROM files").fetchall()}
        trials = {r[0]: r[1:] for r in con.execute(
            "SELECT trial_id, kind, rudder_nominal_deg, trigger_nominal_deg FROM trials").fetchall()}
        ok_j = con.execute("SELECT J FROM criterion WHERE status = 'ok'").fetchall()
        zz = con.execute("SELECT imo_first_overshoot_deg, trigger_nominal_deg, flags FROM "
                         "zigzag_characteristics WHERE trial_id = 'v1-zz10'").fetchone()
    finally:
        con.close()
    # the crashed method
    status, reason = kt[("v1-zz10", "journee_quick")][:2]
    assert status == "failed" and "ZeroDivision" not in reason and "division" not in reason
    assert kt[("v1-zz10", "exact_match")][0] == "ok" and kt[("v1-zz10", "output_error")][0] == "ok"
    assert "ZeroDivisionError: float division by zero" in files["v1/v1-zz10.csv"][2]
    # 10/10 labelled 20/20: stored as the 10/10 it is
    assert trials["v1-zz10"][1:] == (10.0, 10.0)
    assert zz[1] == 10.0 and zz[0] > 5.0 and "sidecar rudder_deg = 20 contradicts" in zz[2]
    # course keeping labelled zigzag: no K, T at all
    assert trials["v1-ck"][0] == "other" and not [k for k in kt if k[0] == "v1-ck"]
    # no ok estimate outside the physical range, no ok J that is not finite
    for (tid, m), (st, _, kp, tp) in kt.items():
        if st == "ok":
            assert 0.05 < kp < 20 and 0.05 < abs(tp) < 50, (tid, m, kp, tp)
    assert ok_j and all(math.isfinite(j) for (j,) in ok_j)
    assert files["v1/v1-ck-rot.csv"][0] == "ingested"
    # rudder_deg = 0: the trial is rejected, naming the sidecar file and field
    st, reason, _ = files["v1/v1-zz20.csv"]
    assert st == "rejected" and "v1-zz20.toml" in reason and "rudder_deg" in reason
