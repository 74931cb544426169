"""Turning circles (issue #21 item 3): seatrial.physics.turning, the stage seatrial.turning, the
turning_tests table, its views and checks.

Truths: the MMG KVLCC2 model (seatrial.physics.mmg, independent of the code under test; its own
``turning_indices`` reads advance, transfer and tactical diameter from the model state), the WGS84
radii of curvature (published values), exact geometry (circles), and the IMO MSC.137(76) limits.
The real pond data of the Esso Osaka model are in tests/e2e/test_turning_pond.py, the trial day in
tests/sim/test_trial_day.py.
"""

from __future__ import annotations

import math

import duckdb
import numpy as np
import pandas as pd
import pytest

from seatrial import turning
from seatrial.physics import mmg, units
from seatrial.physics import turning as tp
from seatrial.sim.mmg_trials import mmg_turning_run
from seatrial.vessel import TrialMeta, Vessel

L = 320.0
U0 = mmg.DESIGN_SPEED_KN * units.KNOT


@pytest.fixture(scope="module")
def runs():
    """The MMG KVLCC2 35 deg turning circles, both sides, 1500 s at 2 Hz (0.5 s CPU each)."""
    return {side: mmg_turning_run(35.0, side, duration_s=1500.0, rate_hz=2.0) for side in (1, -1)}


def _analyse(run, **kw):
    args = dict(lpp_m=L, nominal_speed_mps=U0, x_m=run.x, y_m=run.y)
    args.update(kw)
    return tp.analyse_turning(run.t, np.degrees(run.psi), np.degrees(run.delta), **args)


def _truth_steady(run, test):
    """2 mean(U) / mean(|r|), mean(r), mean(U), mean(beta) of the MMG state over the test's steady turn."""
    side = test.side
    i0 = int(np.searchsorted(run.t, test.t_execute_s))
    turned = np.degrees(side * (run.psi - run.psi[i0]))
    sel = (turned >= test.steady_start_deg) & (run.t <= test.t_hold_end_s)
    U, r = run.speed[sel], run.r[sel]
    return {"diameter": 2 * U.mean() / np.abs(r).mean(), "rate": math.degrees(r.mean()), "speed": U.mean(),
            "drift": math.degrees(np.mean(side * np.arctan2(-run.vm[sel], run.u[sel])))}


# --------------------------------------------------------------------------- physics
@pytest.mark.parametrize("side", [1, -1])
def test_quantities_from_the_mmg_state_equal_the_models_own(runs, side):
    run = runs[side]
    test = _analyse(run)
    truth = mmg.turning_indices(run)  # the model's own reading of its state (docs/mmg.md)
    assert test.side == side and test.rudder_nominal_deg == 35.0
    assert test.t_execute_s == pytest.approx(run.execute_times_s[0], abs=1e-6)  # the rudder order: ramp start
    for name in ("advance_m", "transfer_m", "tactical_diameter_m"):
        assert getattr(test, name) == pytest.approx(truth[name], rel=1e-6), name
    steady = _truth_steady(run, test)
    assert test.steady_start_deg >= tp.STEADY_MIN_START_DEG
    assert test.steady_diameter_m == pytest.approx(steady["diameter"], rel=2e-3)
    assert test.steady_yaw_rate_deg_s == pytest.approx(steady["rate"], rel=1e-3)
    assert test.steady_speed_mps == pytest.approx(steady["speed"], rel=2e-3)
    assert test.drift_angle_deg == pytest.approx(steady["drift"], rel=5e-3)
    assert test.speed_loss == pytest.approx(1 - steady["speed"] / run.speed[0], rel=5e-3)
    assert test.not_measured == {} and test.flags == ()
    # the published KVLCC2 35 deg figures (docs/mmg.md: MARIN free-running tc_35, 3.02 L and 3.08 L) as a sanity check
    assert 2.9 < test.advance_m / L < 3.3 and 2.9 < test.tactical_diameter_m / L < 3.4


def test_a_test_cut_before_180_deg_has_no_tactical_diameter(runs):
    run = runs[1]
    i0 = int(np.searchsorted(run.t, run.execute_times_s[0]))
    cut = int(np.argmax(np.degrees(run.psi - run.psi[i0]) >= 150.0))
    test = tp.analyse_turning(run.t[:cut], np.degrees(run.psi[:cut]), np.degrees(run.delta[:cut]), lpp_m=L,
                              nominal_speed_mps=U0, x_m=run.x[:cut], y_m=run.y[:cut])
    assert np.isfinite(test.advance_m) and math.isnan(test.tactical_diameter_m)
    assert "180 deg" in test.not_measured["tactical_diameter"] and "cut" in test.not_measured["tactical_diameter"]
    assert "150 deg" in test.not_measured["tactical_diameter"]  # how far it turned
    assert math.isnan(test.steady_diameter_m) and "steady_diameter" in test.not_measured
    v = tp.turning_ability_verdict(test)
    assert v.passed is None and "tactical diameter not measured" in v.reason


def test_dead_reckoning_from_u_v_gives_the_track(runs):
    run = runs[1]
    x, y = tp.dead_reckoning(run.t, np.degrees(run.psi), run.u, run.vm)
    test = _analyse(run, x_m=x, y_m=y, track_source=tp.TRACK_UV)
    truth = mmg.turning_indices(run)
    assert test.track_source == tp.TRACK_UV and any("dead reckoning" in f for f in test.flags)
    for name in ("advance_m", "transfer_m", "tactical_diameter_m"):  # trapezoid rule at 2 Hz
        assert getattr(test, name) == pytest.approx(truth[name], rel=2e-3), name
    assert np.isfinite(test.drift_angle_deg)


def test_dead_reckoning_along_the_heading_neglects_the_drift(runs):
    run = runs[1]
    x, y = tp.dead_reckoning(run.t, np.degrees(run.psi), run.speed)
    test = _analyse(run, x_m=x, y_m=y, track_source=tp.TRACK_HEADING, speed_mps=run.speed)
    assert any("drift angle is neglected" in f for f in test.flags)
    assert math.isnan(test.drift_angle_deg) and "positions or u, v" in test.not_measured["drift_angle"]
    assert abs(test.advance_m / mmg.turning_indices(run)["advance_m"] - 1) > 0.01  # biased, as flagged


def test_without_positions_or_speed_only_the_yaw_rate(runs):
    run = runs[-1]
    test = tp.analyse_turning(run.t, np.degrees(run.psi), np.degrees(run.delta), lpp_m=L, nominal_speed_mps=U0)
    assert test.track_source == tp.TRACK_NONE
    for name in ("advance", "transfer", "tactical_diameter", "initial_turning_distance"):
        assert "no track" in test.not_measured[name]
    assert test.steady_yaw_rate_deg_s == pytest.approx(_truth_steady(run, test)["rate"], rel=1e-3)
    assert test.approach_speed_source == "nominal" and any("approach speed not measured" in f for f in test.flags)


@pytest.mark.parametrize("nominal", [0.0, -1.0, float("nan")])
def test_a_nominal_speed_that_is_not_a_speed_is_refused_by_name(runs, nominal):
    """A helper's line trace found a ZeroDivisionError (the speed loss 1 - U/0) with a nominal
    speed of 0 and no measured approach speed; vessel.toml's speed_kn >= 0.5 keeps the
    pipeline clear of it, a direct call gets the parameter's name."""
    run = runs[-1]
    with pytest.raises(ValueError, match="nominal_speed_mps"):
        tp.analyse_turning(run.t, np.degrees(run.psi), np.degrees(run.delta), lpp_m=L, nominal_speed_mps=nominal)


def test_a_turn_that_is_not_steady_yet_has_no_steady_values(runs):
    run = runs[1]
    i0 = int(np.searchsorted(run.t, run.execute_times_s[0]))
    cut = int(np.argmax(np.degrees(run.psi - run.psi[i0]) >= 330.0))  # window 240-330 deg: speed still drops
    test = tp.analyse_turning(run.t[:cut], np.degrees(run.psi[:cut]), np.degrees(run.delta[:cut]), lpp_m=L,
                              nominal_speed_mps=U0, x_m=run.x[:cut], y_m=run.y[:cut])
    assert math.isnan(test.steady_diameter_m) and "not steady" in test.not_measured["steady_diameter"]
    assert np.isfinite(test.tactical_diameter_m)


@pytest.mark.parametrize("lost_at_deg,lost", [(5.0, ("advance", "tactical_diameter", "initial_turning_distance")),
                                              (120.0, ("tactical_diameter",))])
def test_positions_that_end_during_the_turn_name_the_missing_position(runs, lost_at_deg, lost):
    run = runs[1]
    i0 = int(np.searchsorted(run.t, run.execute_times_s[0]))
    gone = (np.arange(run.t.size) > i0) & (np.degrees(run.psi - run.psi[i0]) >= lost_at_deg)
    x, y = np.where(gone, np.nan, run.x), np.where(gone, np.nan, run.y)
    test = _analyse(run, x_m=x, y_m=y)
    reasons = {"advance": "no position at the rudder order or at 90 deg",
               "tactical_diameter": "no position at the rudder order or at 180 deg",
               "initial_turning_distance": "no position between the rudder order and 10 deg"}
    for name, why in reasons.items():
        if name in lost:
            assert test.not_measured[name] == why and math.isnan(getattr(test, f"{name}_m")), name
        else:
            assert name not in test.not_measured and np.isfinite(getattr(test, f"{name}_m")), name
    assert ("transfer" in test.not_measured) == ("advance" in lost)
    assert test.track_source == tp.TRACK_POSITIONS and test.approach_speed_source == "positions"


def test_a_steady_turn_with_too_few_headings_has_no_steady_values(runs):
    run = runs[1]
    full = _analyse(run)
    i0 = int(np.searchsorted(run.t, full.t_execute_s))
    turned = np.degrees(run.psi - run.psi[i0])
    # the heading lost over the last 90 deg of the hold (the steady turn) but for its last sample
    lost = (turned > full.steady_start_deg) & (run.t < full.t_hold_end_s)
    test = tp.analyse_turning(run.t, np.where(lost, np.nan, np.degrees(run.psi)), np.degrees(run.delta), lpp_m=L,
                              nominal_speed_mps=U0, x_m=run.x, y_m=run.y)
    assert test.heading_change_deg == pytest.approx(full.heading_change_deg)
    for name in ("steady_diameter", "steady_yaw_rate", "steady_speed", "drift_angle"):
        assert test.not_measured[name] == "too few samples in the steady turn", name
    assert math.isnan(test.steady_yaw_rate_deg_s) and math.isnan(test.steady_start_deg)
    assert np.isfinite(test.tactical_diameter_m)


def test_a_drift_angle_needs_u_v_in_the_steady_turn(runs):
    run = runs[1]
    full = _analyse(run)
    late = run.t > full.t_execute_s  # u, v lost from the rudder order on
    test = tp.analyse_turning(run.t, np.degrees(run.psi), np.degrees(run.delta), lpp_m=L, nominal_speed_mps=U0,
                              speed_mps=run.speed, u_mps=np.where(late, np.nan, run.u),
                              v_mps=np.where(late, np.nan, run.vm))
    assert np.isfinite(test.steady_diameter_m) and math.isnan(test.drift_angle_deg)
    assert test.not_measured["drift_angle"] == "needs positions or u, v"
    with_uv = tp.analyse_turning(run.t, np.degrees(run.psi), np.degrees(run.delta), lpp_m=L, nominal_speed_mps=U0,
                                 speed_mps=run.speed, u_mps=run.u, v_mps=run.vm)
    assert with_uv.drift_angle_deg == pytest.approx(_truth_steady(run, with_uv)["drift"], rel=5e-3)


def test_the_rudder_order_is_the_start_of_the_ramp():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 200.0, 0.1)
    ramp = np.clip((t - 40.0) * 2.32, 0.0, 35.0)  # order at 40 s, 2.32 deg/s (MSC.137(76) gear)
    noisy = np.round((ramp + rng.normal(0, 0.05, t.size)) / 0.1) * 0.1
    hold = tp.held_rudder(t, noisy)
    assert hold.t_order_s == pytest.approx(40.0, abs=0.1) and hold.nominal_deg == 35.0 and hold.side == 1
    assert hold.rate_deg_s == pytest.approx(2.32, rel=0.02)
    # hand steering before, then a step in one sample to -20 (the pond's rudder command): the last sample before
    step = np.where(t < 60.0, 10.0 * np.sin(t / 5.0), -20.0)
    step[int(np.searchsorted(t, 100.0))] = 3.0  # a one-sample spike inside the hold is bridged
    hold = tp.held_rudder(t, step)
    assert hold.side == -1 and hold.nominal_deg == 20.0
    assert 59.9 - 1e-9 <= hold.t_order_s < 60.0  # between the last sample before the step and the step
    assert hold.t_end_s == pytest.approx(t[-1])
    assert tp.held_rudder(t, np.full(t.size, 3.0)) is None  # below MIN_TURNING_RUDDER_DEG: no turning test


def test_fit_circle_is_exact_on_a_circle():
    a = np.linspace(0.2, 1.9, 40)  # an arc of about 100 deg
    cx, cy, r = tp.fit_circle(500.0 + 370.0 * np.cos(a), -20.0 + 370.0 * np.sin(a))
    assert (cx, cy, r) == pytest.approx((500.0, -20.0, 370.0), rel=1e-9)


def test_wgs84_radii_and_the_round_trip():
    # published WGS84 values: M(0) = a (1 - e^2) = 6 335 439.327 m, N(0) = a, M(90) = N(90) = a / sqrt(1 - e^2)
    # = 6 399 593.626 m, M(45) = 6 367 381.816 m, N(45) = 6 388 838.290 m
    assert tp.earth_radii(0.0) == pytest.approx((6_335_439.327, 6_378_137.0), abs=1e-3)
    assert tp.earth_radii(90.0) == pytest.approx((6_399_593.626, 6_399_593.626), abs=1e-3)
    assert tp.earth_radii(45.0) == pytest.approx((6_367_381.816, 6_388_838.290), abs=1e-2)
    x = np.array([0.0, 1000.0, -2500.0])
    y = np.array([0.0, -800.0, 3000.0])
    lat, lon = tp.local_to_geodetic(x, y, 54.2, 7.6)
    back = tp.geodetic_to_local(lat, lon, 54.2, 7.6)
    assert np.allclose(back, (x, y), atol=1e-9)


def _test(**kw):
    base = dict(side=1, rudder_deg=35.0, rudder_nominal_deg=35.0, t_execute_s=10.0, t_hold_end_s=900.0,
                psi0_deg=0.0, approach_speed_mps=8.0, approach_speed_source="positions", approach_yaw_rate_deg_s=0.0,
                track_source="positions", heading_change_deg=540.0, time_to_90_s=170.0, time_to_180_s=340.0,
                advance_m=3.0 * L, transfer_m=1.3 * L, tactical_diameter_m=3.1 * L, steady_start_deg=450.0,
                steady_diameter_m=2.3 * L, steady_yaw_rate_deg_s=0.47, steady_speed_mps=3.0, speed_loss=0.62,
                drift_angle_deg=19.0, initial_turning_distance_m=1.1 * L, initial_turning_time_s=43.0, lpp_m=L,
                scale_ratio=1.0)
    base.update(kw)
    return tp.TurningTest(**base)


def test_the_imo_verdicts_and_their_limits():
    assert tp.turning_ability_verdict(_test()).passed is True
    v = tp.turning_ability_verdict(_test(advance_m=4.51 * L))
    assert v.passed is False and "advance 4.51 L > 4.5 L" in v.reason
    v = tp.turning_ability_verdict(_test(tactical_diameter_m=5.02 * L))
    assert v.passed is False and "tactical diameter 5.02 L > 5 L" in v.reason
    assert tp.turning_ability_verdict(_test(advance_m=4.5 * L, tactical_diameter_m=5.0 * L)).passed is True
    v = tp.turning_ability_verdict(_test(rudder_deg=-20.2, rudder_nominal_deg=20.0))
    assert v.passed is None and "35 deg" in v.reason and "20.2" in v.reason
    assert tp.initial_turning_verdict(_test()).passed is None  # 35 deg: §5.3.2 needs 10 deg
    assert tp.initial_turning_verdict(_test(rudder_nominal_deg=10.0, rudder_deg=10.0)).passed is True
    v = tp.initial_turning_verdict(_test(rudder_nominal_deg=10.0, rudder_deg=10.0, initial_turning_distance_m=2.6 * L))
    assert v.passed is False and "2.60 L" in v.reason


def test_froude_scaled_model_gives_the_ships_ratios(runs):
    lam = 45.7
    model = mmg_turning_run(35.0, 1, duration_s=1500.0 / math.sqrt(lam), rate_hz=2.0 * math.sqrt(lam), scale=lam)
    test = tp.analyse_turning(model.t, np.degrees(model.psi), np.degrees(model.delta), lpp_m=L / lam,
                              nominal_speed_mps=U0 / math.sqrt(lam), x_m=model.x, y_m=model.y, scale_ratio=lam)
    ship = _analyse(runs[1])
    for name in ("advance_m", "transfer_m", "tactical_diameter_m", "steady_diameter_m"):
        assert test.over_l(name) == pytest.approx(ship.over_l(name), rel=2e-3), name
        assert test.full_scale_m(name) == pytest.approx(getattr(test, name) * lam)
    assert tp.turning_ability_verdict(test) == tp.turning_ability_verdict(ship)


# --------------------------------------------------------------------------- stage
def _frame(run, *, positions=True):
    n = run.t.size
    nan = np.full(n, np.nan)
    return pd.DataFrame({"t": run.t, "heading_deg": np.degrees(run.psi), "rudder_deg": np.degrees(run.delta),
                         "speed_mps": run.speed, "lat_deg": nan, "lon_deg": nan,
                         "x_m": run.x if positions else nan, "y_m": run.y if positions else nan,
                         "u_mps": run.u, "v_mps": run.vm})


def _vessel(**kw):
    return Vessel(**{"id": "kvlcc2", "name": "KVLCC2", "hull_form": "tanker", "lpp_m": L, "beam_m": 58.0,
                     "draught_m": 20.8, "block_coefficient": 0.81, "speed_kn": mmg.DESIGN_SPEED_KN,
                     "rudder_area_m2": 112.5, **kw})


def test_stage_row_uses_positions_then_u_v(runs):
    run = runs[1]
    truth = mmg.turning_indices(run)
    (row,) = turning.turning_rows(_frame(run), _vessel())
    assert row["track_source"] == "positions" and row["advance_m"] == pytest.approx(truth["advance_m"], rel=1e-6)
    assert row["advance_over_l"] == pytest.approx(truth["advance_m"] / L) and row["imo_pass"] is True
    assert row["imo_initial_turning_pass"] is None and "10 deg rudder" in row["imo_initial_turning_reason"]
    assert row["not_measured"] is None and row["imo_advance_limit_l"] == 4.5
    (row,) = turning.turning_rows(_frame(run, positions=False), _vessel())
    assert row["track_source"] == "dead_reckoning_uv"
    assert row["advance_m"] == pytest.approx(truth["advance_m"], rel=2e-3)
    assert all(isinstance(v, (int, float, str, bool, type(None))) for v in row.values())  # plain cells
    assert not any(isinstance(v, float) and math.isnan(v) for v in row.values())  # NaN is NULL (None)


def test_not_measured_text_groups_the_quantities_of_one_reason():
    text = turning.not_measured_text({"a": "why 1", "b": "why 2", "c": "why 1"})
    assert text == "a, c: why 1; b: why 2" and turning.not_measured_text({}) is None


def test_turning_detection_takes_the_data_over_the_sidecar(runs):
    run = runs[-1]
    det = turning.turning_detection(_frame(run), _vessel(), TrialMeta(kind="turning", rudder_deg=20.0,
                                                                       first_side="starboard"))
    assert det.kind == "turning" and det.first_side == -1 and det.rudder_nominal_deg == 35.0
    assert any("rudder_deg = 20" in w for w in det.warnings) and any("first_side" in w for w in det.warnings)
    flat = _frame(run).assign(rudder_deg=0.0)
    det = turning.turning_detection(flat, _vessel(), TrialMeta(kind="turning"))
    assert det.kind == "other" and "contradicts the data" in det.warnings[0]
    assert turning.turning_rows(flat, _vessel()) == []


def test_events_and_track_of_the_trace(runs):
    run = runs[1]
    frame = _frame(run)
    (row,) = turning.turning_rows(frame, _vessel())
    events = turning.turning_events(row)
    texts = [e[2] for e in events]
    assert texts[0].startswith("rudder order +35.0 deg (starboard turn)")
    assert any(t.startswith("heading changed 90 deg: advance") for t in texts)
    assert any(t.startswith("heading changed 180 deg: tactical diameter") for t in texts)
    assert texts[-1].startswith("IMO MSC.137(76) §5.3.1 turning ability: PASS") and events[-1][1] == "INFO"
    times = [e[0] for e in events]
    assert times[0] == row["t_execute_s"] and row["t_execute_s"] + row["time_to_90_s"] in times
    track = turning.trace_track(frame, row)
    labels = [m[0] for m in track["marks"]]
    assert labels[0] == "rudder order" and labels[2].startswith("90°: advance 3.0")
    _, x90, y90 = track["marks"][2]
    # the 90 deg mark sits at the advance along the original heading (psi0 = 0: north = x)
    assert x90 - np.interp(row["t_execute_s"], run.t, run.x) == pytest.approx(row["advance_m"], rel=1e-6)


# --------------------------------------------------------------------------- SQL surface
@pytest.fixture
def con():
    from seatrial.store import db

    c = duckdb.connect()
    db.apply_schema(c)
    db.apply_views(c)
    yield c
    c.close()


def _insert_turning(con, row, trial_id="turn35", kind="turning"):
    from seatrial.store import db

    con.execute("INSERT INTO vessels (vessel_id, name, hull_form, lpp_m, beam_m, draught_m, block_coefficient, "
                "speed_kn, speed_mps, l_over_v_s, rudder_area_m2, rudder_sign, config_sha256, scale_ratio) VALUES "
                "('v', 'V', 'tanker', 320, 58, 20.8, 0.81, 15.5, 7.97, 40.1, 112.5, 'starboard', '-', 1.0) "
                "ON CONFLICT DO NOTHING")
    con.execute("INSERT INTO trials (vessel_id, trial_id, path, kind, start_time, duration_s, sample_rate_hz, "
                "n_samples, source_format, in_archive, normalized_path) VALUES ('v', ?, ?, ?, "
                "'2026-05-04 07:00:00+00', 1500, 2, 3000, 'nmea', true, 'n.parquet')",
                [trial_id, f"v/{trial_id}.nmea", kind])
    db.upsert(con, "turning_tests", [dict(row, vessel_id="v", trial_id=trial_id)], ["vessel_id", "trial_id"])


def _check(con, name):
    from seatrial.common.resources import SQL_DIR

    return con.execute((SQL_DIR / "checks" / f"{name}.sql").read_text()).fetchall()


def test_checks_catch_a_wrong_verdict_and_a_turning_test_with_k_t(con, runs):
    (row,) = turning.turning_rows(_frame(runs[1]), _vessel())
    _insert_turning(con, row)
    assert _check(con, "turning_pass_consistent") == []
    assert _check(con, "turning_tests_not_identified") == []
    con.execute("UPDATE turning_tests SET imo_pass = false")
    assert len(_check(con, "turning_pass_consistent")) == 1
    con.execute("UPDATE turning_tests SET imo_pass = true, advance_over_l = 4.6")
    assert len(_check(con, "turning_pass_consistent")) == 1
    con.execute("UPDATE turning_tests SET advance_over_l = 3.0")
    con.execute("INSERT INTO kt_estimates (vessel_id, trial_id, method, status) VALUES ('v', 'turn35', "
                "'output_error', 'ok')")
    assert [r[2] for r in _check(con, "turning_tests_not_identified")] == ["kt_estimates row of a turning test"]


def test_views_put_the_turning_verdict_beside_the_zigzags(con, runs):
    (row,) = turning.turning_rows(_frame(runs[1]), _vessel())
    _insert_turning(con, row)
    _insert_turning(con, dict(row, imo_pass=False, advance_over_l=4.6, imo_reason="advance 4.60 L > 4.5 L"),
                    trial_id="turn35b")
    v = con.execute("SELECT * FROM turning_trials ORDER BY trial_id").df()
    assert list(v.side) == ["starboard", "starboard"]
    assert v.advance_margin_l.iloc[1] == pytest.approx(4.5 - 4.6)
    g = con.execute("SELECT verdict, turning_verdict, n_turning_tests, n_turning_passed, n_turning_failed, "
                    "max_advance_over_l FROM vessel_imo_verdict").fetchone()
    assert g == ("not assessed", "fail", 2, 1, 1, pytest.approx(4.6))
