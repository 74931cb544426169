"""The criterion stage: weights per vessel, J per record, predicted J per vessel, tables."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import duckdb
import numpy as np
import pandas as pd
import pytest

from seatrial import criterion as cr
from seatrial.common.errors import VesselConfigError
from seatrial.physics import hasegawa as hg
from seatrial.physics import units
from seatrial.vessel import parse_vessel

ROOT = Path(__file__).resolve().parents[2]

# Hasegawa (1980) Table 1 model A scaled to its 150 m ship (§3.4): lengths x 37.5, Fn = 0.200.
MODEL_A_SHIP = {
    "id": "cargo-a", "name": "Hasegawa model A at 150 m", "hull_form": "cargo",
    "lpp_m": 150.0, "beam_m": 0.571 * 37.5, "draught_m": 0.229 * 37.5, "block_coefficient": 0.700,
    "speed_kn": 0.200 * math.sqrt(units.G * 150.0) / (1852 / 3600), "rudder_area_m2": 150 * 0.229 * 37.5 / 60,
    "rudder_aspect_ratio": 2.17, "wake_fraction": 0.335,
    "rudder_epsilon": 0.868, "rudder_kappa": 0.675, "propeller_kt_over_j2": 0.209 / 0.741 ** 2,
    "resistance": {"model_r_uu": 0.796e-3, "model_lpp_m": 4.0},
    "derivatives": {"m_y": 11.40e-3, "x_vr": -1.95e-3, "x_vv": -2.56e-3, "x_rr": -0.802e-3},
}
BARE = {k: MODEL_A_SHIP[k] for k in ("id", "name", "hull_form", "lpp_m", "beam_m", "draught_m",
                                      "block_coefficient", "speed_kn", "rudder_area_m2")}


def _vessel(data=MODEL_A_SHIP, **over):
    return parse_vessel(dict(data, **over))


def test_weighting_factors_model_a_end_to_end():
    # Through the stage: lambda3 = 2947 (docs/conventions.md §7 scaling; paper 2853), lambda2 ~ 392
    # (paper 388, with A_R = L d / 60; see tests/physics/test_hasegawa.py).
    rows = cr.weighting_factors(_vessel())
    assert [r["speed_constraint"] for r in rows] == ["constant_speed", "on_schedule"]
    assert [r["lambda1"] for r in rows] == [50.0, 150.0]
    r = rows[0]
    assert r["lambda3"] == pytest.approx(2947.0, rel=0.005)
    assert r["lambda2"] == pytest.approx(388.0, rel=0.03)
    assert r["estimated_inputs"] == "wetted_surface_m2"  # Mumford, as in the Table 1 check; all else given
    assert set(r) == set(cr.WF_COLUMNS)


def test_estimated_inputs_recorded_by_name():
    rows = cr.weighting_factors(parse_vessel(BARE))
    names = rows[0]["estimated_inputs"].split(",")
    assert set(names) == {"m_y", "x_vr", "x_vv", "x_rr", "wetted_surface_m2", "c_t_ship",
                          "wake_fraction", "rudder_aspect_ratio", "rudder_epsilon", "rudder_kappa",
                          "propeller_diameter_m", "thrust_deduction", "propeller_kt_over_j2"}
    assert "Clarke" in rows[0]["notes"] and "Mumford" in rows[0]["notes"]
    # estimated -Y'vdot is Clarke's; R'rr uses (X'vr - Y'vdot) = C_B (-Y'vdot)
    v = parse_vessel(BARE)
    my = hg.clarke_added_mass(v.lpp_m, v.beam_m, v.draught_m, v.block_coefficient)
    mp = hg.nondimensional_mass(v.lpp_m, v.beam_m, v.draught_m, v.block_coefficient)
    assert rows[0]["R_rr"] == pytest.approx(0.5 * (mp + 0.7 * my))
    # plausible magnitudes even with everything estimated
    assert 1000 < rows[0]["lambda3"] < 6000 and 100 < rows[0]["lambda2"] < 1500
    # a full-scale C_T replaces the estimate
    with_ct = cr.weighting_factors(parse_vessel(dict(BARE, resistance={"ct_full_scale": 2.0e-3})))
    assert "c_t_ship" not in with_ct[0]["estimated_inputs"]
    assert with_ct[0]["c_t_ship"] == 2.0e-3


def test_model_r_uu_needs_model_length():
    with pytest.raises(VesselConfigError, match="model_lpp_m"):
        cr.weighting_factors(parse_vessel(dict(BARE, resistance={"model_r_uu": 0.8e-3})))


def _record(duration=300.0, dt=1.0, wave=0.0):
    t = np.arange(0.0, duration, dt)
    ph = 2 * np.pi * t / 100.0  # three full periods of 100 s
    frame = pd.DataFrame({
        "t": t,
        "timestamp": pd.Timestamp("2026-03-02T10:00:00Z") + pd.to_timedelta(t, unit="s"),
        "heading_deg": 90.0 + 2.0 * np.sin(ph),
        "rudder_deg": 3.0 * np.cos(ph),
        "yaw_rate_deg_s": 2.0 * (2 * np.pi / 100.0) * np.cos(ph) + wave * np.sin(2 * np.pi * 0.15 * t),
        "speed_mps": np.full(t.size, 7.5),
    })
    frame.attrs["trial_id"] = "ck-01"
    return frame


def test_record_criterion_equals_hand_computation():
    vessel = _vessel()
    frame = _record()
    det = SimpleNamespace(kind="course_keeping", segments=[(0.0, 299.0)])
    rows = cr.record_criterion(frame, det, vessel)
    assert len(rows) == 4 and all(set(r) == set(cr.CRITERION_COLUMNS) for r in rows)
    w = {r["speed_constraint"]: r for r in cr.weighting_factors(vessel)}
    L, U = vessel.lpp_m, 7.5
    for row in rows:
        lam = w[row["speed_constraint"]]
        # sampled over whole periods: mean sin^2 = mean cos^2 = 1/2, mean heading = 90 deg exactly
        jc = lam["lambda1"] * np.deg2rad(2.0) ** 2 / 2
        jd = lam["lambda2"] * np.deg2rad(3.0) ** 2 / 2
        jr = lam["lambda3"] * (np.deg2rad(2.0 * 2 * np.pi / 100.0) * L / U) ** 2 / 2
        tol = 1e-9 if row["variant"] == "raw" else 0.02  # the filter's end effects, slow signal kept
        assert row["J_course"] == pytest.approx(jc, rel=1e-9)
        assert row["J_rudder"] == pytest.approx(jd, rel=1e-9)
        assert row["J_rate"] == pytest.approx(jr, rel=tol)
        assert row["J"] == pytest.approx(row["J_course"] + row["J_rudder"] + row["J_rate"])
        assert row["status"] == "ok" and row["speed_mps"] == 7.5
    assert rows[0]["criterion_id"] == "cargo-a/ck-01/record/constant_speed/raw/0"
    assert {r["variant"] for r in rows} == {"raw", "wave_filtered"}
    assert "Butterworth" in [r for r in rows if r["variant"] == "wave_filtered"][0]["wave_filter"]


def test_wave_filtered_variant_removes_wave_yaw():
    vessel = _vessel()
    frame = _record(duration=600.0, dt=0.5, wave=0.3)
    det = SimpleNamespace(kind="zigzag", segments=[])
    rows = {(r["speed_constraint"], r["variant"]): r for r in cr.record_criterion(frame, det, vessel)}
    raw, filt = rows[("constant_speed", "raw")], rows[("constant_speed", "wave_filtered")]
    assert raw["record_kind"] == "zigzag" and raw["segment"] == 0
    lam3 = raw["lambda3"]
    jr_steer = lam3 * (np.deg2rad(2.0 * 2 * np.pi / 100.0) * vessel.lpp_m / 7.5) ** 2 / 2
    jr_wave = lam3 * (np.deg2rad(0.3) * vessel.lpp_m / 7.5) ** 2 / 2
    assert raw["J_rate"] == pytest.approx(jr_steer + jr_wave, rel=0.01)
    assert filt["J_rate"] == pytest.approx(jr_steer, rel=0.02)
    assert filt["J_course"] == raw["J_course"]  # only r is filtered (paper §4.1)


def test_record_segments_and_skips():
    vessel = _vessel()
    frame = _record()
    det = SimpleNamespace(kind="course_keeping", segments=[(0.0, 149.0), (150.0, 160.0)])
    rows = cr.record_criterion(frame, det, vessel, trial_id="ck-02")
    assert len(rows) == 8
    short = [r for r in rows if r["segment"] == 1]
    assert all(r["status"] == "skipped" and r["J"] is None and "shorter" in r["reason"] for r in short)
    assert cr.record_criterion(frame, SimpleNamespace(kind="other", segments=[]), vessel) == []


def test_vessel_criterion_given_and_optimal():
    vessel = _vessel(autopilot={"kp": 2.0, "kd": 30.0})
    kt_rows = [
        {"method": "output_error", "K": 0.08, "T": 45.0, "status": "ok"},
        {"method": "output_error", "K": 0.10, "T": 55.0, "status": "ok"},
        {"method": "output_error", "K": 0.09, "T": 50.0, "status": "ok"},
        {"method": "output_error", "K": 9.0, "T": 900.0, "status": "failed"},
        {"method": "journee_quick", "K": 1.0, "T": 1.0, "status": "ok"},
    ]
    rows = cr.vessel_criterion(vessel, kt_rows)
    assert len(rows) == 4 and all(set(r) == set(cr.CRITERION_COLUMNS) for r in rows)
    by = {(r["scope"], r["speed_constraint"]): r for r in rows}
    given = by[("vessel_given_autopilot", "constant_speed")]
    opt = by[("vessel_optimal_autopilot", "constant_speed")]
    assert (given["K"], given["T"]) == (0.09, 50.0)  # medians of the ok output_error rows
    assert (given["kp"], given["kd"], given["kw"]) == (2.0, 30.0, 0.0)
    assert opt["J"] < given["J"] and opt["kp"] > 0 and opt["kd"] > 0
    assert by[("vessel_optimal_autopilot", "on_schedule")]["kp"] > opt["kp"]  # heavier psi weight
    assert given["variant"] == "predicted" and given["trial_id"] is None
    assert "sigma=1 deg" in given["disturbance"]
    # a configurable disturbance: J scales with sigma^2
    rows2 = cr.vessel_criterion(vessel, kt_rows, disturbance=hg.YawDisturbance(sigma_deg=2.0))
    assert rows2[0]["J"] == pytest.approx(4 * rows[0]["J"], rel=1e-9)


def test_vessel_criterion_fleet_default_and_no_kt():
    vessel = _vessel()
    rows = cr.vessel_criterion(vessel, [{"method": "output_error", "K": 0.08, "T": 45.0, "status": "ok"}])
    given = rows[0]
    assert given["kp"] == 1.5 and given["kd"] == pytest.approx(hg.default_pd_gains(0.08, 45.0)[1])
    assert "fleet default" in given["notes"]
    none = cr.vessel_criterion(vessel, [{"method": "output_error", "K": None, "T": None, "status": "failed"}])
    assert len(none) == 4 and all(r["status"] == "no_kt" and r["J"] is None for r in none)


def test_rows_fit_the_tables_and_the_query_runs():
    con = duckdb.connect()
    for name in ("050_weighting_factors", "051_criterion", "052_comment_weighting_factors",
                 "053_comment_criterion"):
        con.execute((ROOT / "pipeline" / "seatrial" / "sql" / "schema" / f"{name}.sql").read_text())
    con.execute("CREATE TABLE vessels (vessel_id VARCHAR PRIMARY KEY, hull_form VARCHAR, "
                "block_coefficient DOUBLE, lpp_m DOUBLE)")
    rows_wf, rows_cr = [], []
    for vid, cb, form in (("cargo-a", 0.70, "cargo"), ("tanker-c", 0.827, "tanker")):
        v = _vessel(BARE, id=vid, block_coefficient=cb, hull_form=form)
        con.execute("INSERT INTO vessels VALUES (?, ?, ?, ?)", [vid, form, cb, v.lpp_m])
        rows_wf += cr.weighting_factors(v)
        rows_cr += cr.vessel_criterion(v, [{"method": "output_error", "K": 0.08, "T": 45.0, "status": "ok"}])
        frame = _record()
        rows_cr += [dict(r, trial_id=f"{vid}-ck") for r in
                    cr.record_criterion(frame, SimpleNamespace(kind="course_keeping", segments=[]), v,
                                        trial_id=f"{vid}-ck")]
    wf = pd.DataFrame(rows_wf)  # noqa: F841 (used by DuckDB)
    crit = pd.DataFrame(rows_cr)  # noqa: F841
    con.execute("INSERT OR REPLACE INTO weighting_factors BY NAME SELECT * FROM wf")
    con.execute("INSERT OR REPLACE INTO criterion BY NAME SELECT * FROM crit")
    assert con.execute("SELECT count(*) FROM criterion").fetchone()[0] == len(rows_cr)  # ids unique
    sql = (ROOT / "pipeline" / "seatrial" / "sql" / "queries" / "compare_criterion.sql").read_text()
    assert sql.startswith("-- description")
    out = con.execute(sql, {"vessel": None, "speed_constraint": None}).fetchdf()  # $params: every row
    assert len(out) == 4 and set(out["hull_form"]) == {"cargo", "tanker"}
    assert (out["J_optimal_autopilot"] < out["J_given_autopilot"]).all()
    assert out["n_course_keeping_records"].tolist() == [1, 1, 1, 1]
    assert out["n_zigzag_records"].tolist() == [0, 0, 0, 0]
