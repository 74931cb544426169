"""Issue #12 items 2-4: one detection per trial carried through, model scale (K, T at full
scale), one speed for K' and T'.

Truths: the forward model (seatrial.physics.zigzag / seatrial.sim.simulate: the approach speed
and K, T a trial was simulated with), Froude similarity (ITTC 7.5-02-06-01: times scale with
sqrt(lambda), so K_ship = K_model / sqrt(lambda), T_ship = T_model sqrt(lambda), K', T'
unchanged), and the real MARIN KVLCC2 runs (../shared/data/kvlcc2_marin/README.md: a
1:45.7 model of the 320 m tanker, values given at full scale), which are brought to model
scale here and identified at both scales.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
from helpers import KVLCC2, VESSEL, make_trial, marin_frame, nomoto_vessel

from seatrial import detect, identify
from seatrial.physics.speed import approach_speed, full_scale_kt
from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto
from seatrial.run import driver, worker
from seatrial.run.jobs import RunOptions
from seatrial.sim.rawwriters import write_nmea_tag, write_sidecar, write_vessel_toml
from seatrial.sim.simulate import simulate_zigzag_record
from seatrial.vessel import TrialMeta, Vessel

# ------------------------------------------------------------------ the approach speed (pure)


def test_approach_speed_is_the_mean_over_the_window_before_the_first_execute():
    # a speed record with three levels: before the window (9 m/s), in the 60 s window before the
    # execute at t = 100 s (6 m/s + a ripple), after the execute (3 m/s, the speed loss of the turns)
    t = np.arange(0.0, 200.0, 0.5)
    s = np.where(t < 40.0, 9.0, np.where(t <= 100.0, 6.0 + 0.01 * np.sin(t), 3.0))
    s[(t > 60) & (t < 61)] = np.nan  # a dropout is skipped, not averaged as 0
    res = approach_speed(t, s, 100.0, 7.2, window_s=60.0, min_samples=3)
    win = (t >= 40.0) & (t <= 100.0) & np.isfinite(s)
    assert res.source == "measured" and res.reason is None
    assert res.n_samples == int(win.sum())
    assert res.speed_mps == pytest.approx(float(np.mean(s[win])), rel=1e-12)
    assert res.window_s == (40.0, 100.0)
    # a record without executes (course keeping): the whole record
    whole = approach_speed(t, s, None, 7.2)
    assert whole.speed_mps == pytest.approx(float(np.nanmean(s)), rel=1e-12)


@pytest.mark.parametrize("speed, why", [
    (None, "no speed column"),
    (np.full(400, np.nan), "no speed (speed_mps has no finite value"),
    (np.where(np.arange(400) % 200 == 0, 6.0, np.nan), "fewer than 3"),
    (np.zeros(400), "not a ship's approach speed"),
])
def test_approach_speed_falls_back_to_the_nominal_with_the_reason(speed, why):
    t = np.arange(400) * 0.5
    res = approach_speed(t, speed, 150.0, 7.2, window_s=60.0, min_samples=3)
    assert res.source == "nominal" and res.speed_mps == 7.2
    assert why in res.reason


def test_full_scale_k_t_by_froude_scaling():
    # Froude similarity: U_ship = U_model sqrt(lambda), L_ship = lambda L_model, times scale with
    # sqrt(lambda); K' = K L/U and T' = T U/L are equal at both scales
    lam, K_m, T_m, L_m, U_m = 45.7, 0.31, 12.0, 7.0, 1.18
    Kf, Tf = full_scale_kt(K_m, T_m, lam)
    assert Kf == pytest.approx(K_m / math.sqrt(lam), rel=1e-15)
    assert Tf == pytest.approx(T_m * math.sqrt(lam), rel=1e-15)
    L_s, U_s = lam * L_m, U_m * math.sqrt(lam)
    assert Kf * L_s / U_s == pytest.approx(K_m * L_m / U_m, rel=1e-13)
    assert Tf * U_s / L_s == pytest.approx(T_m * U_m / L_m, rel=1e-13)
    assert full_scale_kt(K_m, T_m, 1.0) == (K_m, T_m)
    with pytest.raises(ValueError, match="scale_ratio"):
        full_scale_kt(K_m, T_m, 0.0)


# ------------------------------------------------------------------ one speed in identify

K_TRUE, T_TRUE = 0.08, 25.0  # the forward model's plant [1/s], [s]


def _identified(frame, vessel):
    det = detect.detect_trial(frame, vessel, TrialMeta())
    speed, why = identify.approach_speed_of(frame, det, vessel)
    det.approach_speed_mps, det.approach_speed_source = speed.speed_mps, speed.source
    return det, speed, why, identify.identify_trial(frame, det, vessel)


def test_simulated_trial_k_prime_uses_the_measured_approach_speed():
    # forward model: a 10/10 of K = 0.08 1/s, T = 25 s approached at 6.1 m/s; vessel.toml says 7.5 m/s
    vessel = nomoto_vessel(lpp=150.0, speed_mps=7.5)
    frame, _ = make_trial(K_TRUE, T_TRUE, approach_s=40.0)
    rng = np.random.default_rng(3)
    frame["speed_mps"] = 6.1 + 0.02 * rng.standard_normal(len(frame))
    det, speed, why, rows = _identified(frame, vessel)
    t_ex = det.characteristics["t_first_execute_s"]
    win = (frame["t"] >= max(0.0, t_ex - detect.APPROACH_WINDOW_S)) & (frame["t"] <= t_ex)
    u_meas = float(frame.loc[win, "speed_mps"].mean())
    assert why is None and speed.source == "measured"
    assert speed.speed_mps == pytest.approx(u_meas, rel=1e-12)
    ok = [r for r in rows if r["status"] == "ok"]
    assert {r["method"] for r in ok} == set(identify.METHODS)
    for r in ok:
        assert r["speed_mps"] == pytest.approx(u_meas, rel=1e-12)
        assert r["K_prime"] == pytest.approx(r["K"] * vessel.lpp_m / u_meas, rel=1e-9)
        assert r["T_prime"] == pytest.approx(r["T"] * u_meas / vessel.lpp_m, rel=1e-9)
        assert "nominal" not in (r["flags"] or "")
    oe = next(r for r in ok if r["method"] == "output_error")
    # against the forward model's own K' at its approach speed (not the nominal 7.5 m/s: 19 % off)
    assert oe["K_prime"] == pytest.approx(K_TRUE * vessel.lpp_m / 6.1, rel=0.01)
    assert oe["T_prime"] == pytest.approx(T_TRUE * 6.1 / vessel.lpp_m, rel=0.01)


def test_a_frame_without_speed_uses_the_nominal_speed_flagged():
    vessel = nomoto_vessel(lpp=150.0, speed_mps=7.5)
    frame, _ = make_trial(K_TRUE, T_TRUE)  # speed_mps all NaN
    det, speed, why, rows = _identified(frame, vessel)
    assert speed.source == "nominal" and speed.speed_mps == pytest.approx(vessel.speed_mps)
    assert "approach speed not measured" in why and "speed_kn" in why and "'nominal'" in why
    for r in rows:
        if r["status"] == "ok":
            assert r["K_prime"] == pytest.approx(r["K"] * 150.0 / vessel.speed_mps, rel=1e-12)
            assert "nominal vessel.toml speed" in r["flags"]
    frame2 = frame.drop(columns=["speed_mps"])
    _, speed2, why2, _ = _identified(frame2, vessel)
    assert speed2.source == "nominal" and "no speed column" in why2


# ------------------------------------------------------------------ the detection in the Parquet

def test_detection_round_trips_through_the_normalized_parquet(tmp_path):
    frame, _ = make_trial(K_TRUE, T_TRUE, noise=0.02, seed=4)
    det = detect.detect_trial(frame, nomoto_vessel(), TrialMeta(kind="zigzag", rudder_deg=10, trigger_deg=10))
    det.approach_speed_mps, det.approach_speed_source = 6.5, "measured"
    path = tmp_path / "x.parquet"
    worker.write_parquet_atomic(frame, path, "v", "x",
                                metadata={worker.DETECTION_KEY: worker.detection_to_json(det).encode()})
    back, det2, stored = worker.read_trial(path)
    assert stored
    pd.testing.assert_frame_equal(back, frame)
    a, b = json.loads(worker.detection_to_json(det)), json.loads(worker.detection_to_json(det2))
    assert a == b or json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert det2.periods and det2.characteristics["t_first_execute_s"] == det.characteristics["t_first_execute_s"]
    assert det2.approach_speed_mps == 6.5
    # a file without the key (an older seatrial): detected again from the data, with the note
    worker.write_parquet_atomic(frame, path, "v", "x")
    _, det3, note = worker.stored_detection(path, nomoto_vessel())
    assert det3.kind == "zigzag" and "no stored detection" in note


# ------------------------------------------------------------------ through the pipeline

U_SIM = 6.0  # the forward model's approach speed [m/s]; vessel.toml says 14 kn = 7.20 m/s


def _ship_archive(root: Path) -> None:
    """Vessel ``ship`` (VESSEL: L 150 m, nominal 14 kn): a 10/10 and a 20/20 approached at
    U_SIM, and a 10/10 whose sidecar says kind = 'other' (the sidecar's kind is kept: the data
    would call it a zigzag); vessel ``nospeed``: a 10/10 logged without any speed."""
    rng = np.random.default_rng(12)
    U = VESSEL["speed_kn"] * KNOT
    L = VESSEL["lpp_m"]
    plant = LinearNomoto(2.0 * U / L, 2.5 * L / U, 0.0)
    ship = root / "ship"
    ship.mkdir(parents=True)
    write_vessel_toml(ship / "vessel.toml", dict(VESSEL, id="ship", name="ship"))
    for tid, d, side, kind in (("zz10", 10, 1, "zigzag"), ("zz20", 20, -1, "zigzag"), ("zz10_other", 10, -1, "other")):
        rec = simulate_zigzag_record(plant, d, d, first_side=side, rate_hz=1.0, rng=rng, speed_mps=U_SIM,
                                     approach_s=60.0)
        write_nmea_tag(ship / f"{tid}.nmea", rec)
        write_sidecar(ship / f"{tid}.toml", {"kind": kind} if kind == "other"
                      else {"kind": kind, "rudder_deg": d, "trigger_deg": d})
    nos = root / "nospeed"
    nos.mkdir()
    write_vessel_toml(nos / "vessel.toml", dict(VESSEL, id="nospeed", name="nospeed"))
    rec = simulate_zigzag_record(plant, 10, 10, rate_hz=1.0, rng=rng, speed_mps=U_SIM)
    lines = ["t_s,heading_deg,rudder_deg,rot_deg_min"] + [
        f"{t:.3f},{h:.1f},{r:.1f},{q:.1f}" for t, h, r, q in zip(rec.t, rec.heading_deg, rec.rudder_deg, rec.rot_deg_min)]
    (nos / "zz10.csv").write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def ship_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("ships")
    _ship_archive(root / "archive")
    out = root / "out"
    driver.run(RunOptions(archive=root / "archive", out=out, executor="serial", traces="all"))
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    tables = {name: con.execute(f"SELECT * FROM {name}").df()
              for name in ("trials", "kt_estimates", "model_gaps", "gap_narratives", "criterion")}
    con.close()
    return out, tables


def _narrative(tables, vessel_id):
    n = tables["gap_narratives"]
    return n.loc[n["vessel_id"] == vessel_id, "narrative"].iloc[0]


def _window_mean(out: Path, trial_row, t_ex: float) -> float:
    frame, _, _ = worker.read_trial(out / trial_row["normalized_path"])
    sel = (frame["t"] >= max(frame["t"].iloc[0], t_ex - detect.APPROACH_WINDOW_S)) & (frame["t"] <= t_ex)
    return float(frame.loc[sel, "speed_mps"].mean())


def test_run_stores_one_speed_per_trial_and_uses_it_for_k_prime(ship_run):
    out, tb = ship_run
    trials = tb["trials"].set_index(["vessel_id", "trial_id"])
    kt = tb["kt_estimates"]
    for tid in ("zz10", "zz20"):
        row = trials.loc[("ship", tid)]
        _, det, stored = worker.read_trial(out / row["normalized_path"])
        assert stored and det.kind == "zigzag"
        # the definition (docs/conventions.md §5), recomputed from the stored frame ...
        assert row["approach_speed_mps"] == pytest.approx(
            _window_mean(out, row, det.characteristics["t_first_execute_s"]), rel=1e-12)
        # ... and the forward model's speed (SOG logged to 0.1 kn = 0.05 m/s)
        assert row["approach_speed_mps"] == pytest.approx(U_SIM, abs=0.06)
        assert row["approach_speed_source"] == "measured"
        assert det.approach_speed_mps == row["approach_speed_mps"]
        rows = kt[(kt.vessel_id == "ship") & (kt.trial_id == tid) & (kt.status == "ok")]
        assert len(rows) == 3
        for r in rows.itertuples():
            assert r.speed_mps == row["approach_speed_mps"]
            assert r.K_prime == pytest.approx(r.K * VESSEL["lpp_m"] / r.speed_mps, rel=1e-9)
            assert r.T_prime == pytest.approx(r.T * r.speed_mps / VESSEL["lpp_m"], rel=1e-9)
            assert r.K_full_scale == r.K and r.T_full_scale == r.T  # lambda = 1
    # the zigzag's J uses the same speed
    crit = tb["criterion"]
    zz = crit[(crit.vessel_id == "ship") & (crit.trial_id == "zz10") & (crit.scope == "record")]
    assert len(zz) and np.allclose(zz["speed_mps"], trials.loc[("ship", "zz10"), "approach_speed_mps"], rtol=1e-12)


def test_the_gap_narrative_uses_the_trials_approach_speed(ship_run):
    _, tb = ship_run
    text = _narrative(tb, "ship")
    trials = tb["trials"]
    speeds = trials[(trials.vessel_id == "ship") & (trials.kind == "zigzag")]["approach_speed_mps"]
    m = re.search(r"K = ([0-9.e+-]+) ± \S+ 1/s, T = ([0-9.e+-]+) ± \S+ s \(K' = ([0-9.]+), T' = ([0-9.]+); "
                  r"L = ([0-9.]+) m, U = ([0-9.]+) m/s, the median approach speed of the 2 trials\)", text)
    assert m, text
    K, T, Kp, Tp, L, U = map(float, m.groups())
    assert U == pytest.approx(float(np.median(speeds)), abs=0.006)  # printed to 3 digits
    assert abs(U - VESSEL["speed_kn"] * KNOT) > 1.0  # not the nominal 7.20 m/s
    assert Kp == pytest.approx(K * L / float(np.median(speeds)), abs=0.006)
    assert Tp == pytest.approx(T * float(np.median(speeds)) / L, abs=0.006)
    assert "Measured speed" not in text or "approach 6" in text


def test_the_sidecar_kind_reaches_the_gaps_and_the_trace(ship_run):
    # the sidecar says 'other' for a record the data alone calls a 10/10: the vessel phase used
    # to detect it again without the sidecar and fitted it into the gap model
    out, tb = ship_run
    trials = tb["trials"].set_index(["vessel_id", "trial_id"])
    row = trials.loc[("ship", "zz10_other")]
    assert row["kind"] == "other"
    assert detect.detect_trial(worker.read_trial(out / row["normalized_path"])[0], None).kind == "zigzag"
    gaps = tb["model_gaps"]
    assert set(gaps.loc[gaps.vessel_id == "ship", "trial_id"]) - {"", None} == {"zz10", "zz20"}
    assert "Vessel ship: 2 zigzag trial(s) (10/10, 20/20)" in _narrative(tb, "ship")
    from seatrial.report import traces

    doc = "\n".join(traces.read_trace(out / row["trace_path"])["properties"]["text"])
    assert re.search(r"\|\s*kind\s*\|\s*other\s*\|", doc), doc
    assert "zigzag" not in re.findall(r"\|\s*kind\s*\|\s*(\w+)", doc)
    # the traces of the zigzags show the speed of their K', T'
    zdoc = "\n".join(traces.read_trace(out / trials.loc[("ship", "zz10"), "trace_path"])["properties"]["text"])
    assert re.search(r"\|\s*approach_speed_source\s*\|\s*measured\s*\|", zdoc), zdoc
    assert re.search(r"\|\s*output_error K', T' \[-\]\s*\|", zdoc), zdoc


def test_a_trial_without_speed_is_flagged_nominal_through_the_run(ship_run):
    _, tb = ship_run
    row = tb["trials"].set_index(["vessel_id", "trial_id"]).loc[("nospeed", "zz10")]
    assert row["approach_speed_source"] == "nominal"
    assert row["approach_speed_mps"] == pytest.approx(VESSEL["speed_kn"] * KNOT, rel=1e-12)
    assert "approach speed not measured: the record has no speed (speed_mps has no finite value" in row["warnings"]
    kt = tb["kt_estimates"]
    ok = kt[(kt.vessel_id == "nospeed") & (kt.status == "ok")]
    assert len(ok) and all("nominal vessel.toml speed" in f for f in ok["flags"])
    assert "the nominal vessel.toml speed: no trial has a measured approach speed" in _narrative(tb, "nospeed")


# ------------------------------------------------------------------ model scale: MARIN KVLCC2 at 1:45.7

LAMBDA = 45.7  # MARIN README: "model scale 1:45.7"


def _model_vessel() -> Vessel:
    """The 7 m KVLCC2 model: the README's full-scale particulars over lambda (lengths), lambda^2
    (areas), sqrt(lambda) (speed); scale_ratio = lambda."""
    r = math.sqrt(LAMBDA)
    return Vessel(id="kvlcc2_model", name="KVLCC2 model", hull_form="tanker", lpp_m=320.0 / LAMBDA,
                  beam_m=58.0 / LAMBDA, draught_m=20.8 / LAMBDA, block_coefficient=0.81,
                  speed_kn=15.5 / r, rudder_area_m2=112.6 / LAMBDA ** 2, propeller_diameter_m=9.86 / LAMBDA,
                  scale_ratio=LAMBDA)


def _to_model_scale(frame: pd.DataFrame) -> pd.DataFrame:
    """A full-scale frame at model scale (Froude): t / sqrt(lambda), rates and speeds scaled."""
    r = math.sqrt(LAMBDA)
    m = frame.copy()
    m["t"] = frame["t"] / r
    for c in ("yaw_rate_deg_s",):
        m[c] = frame[c] * r
    for c in ("speed_mps", "sog_mps", "stw_mps"):
        if c in m:
            m[c] = frame[c] / r
    return m


@pytest.mark.marin
@pytest.mark.parametrize("name", ["10", "-20"])
def test_marin_model_scale_full_scale_k_t_and_one_speed(name):
    full = marin_frame(name)
    model = _to_model_scale(full)
    mv = _model_vessel()
    det_f, sp_f, _, rows_f = _identified(full, KVLCC2)
    det_m, sp_m, why, rows_m = _identified(model, mv)
    assert why is None and sp_m.source == "measured"
    # measured approach speed at model scale, ~1.18 m/s, not the nominal 15.5 kn / sqrt(lambda)
    assert sp_m.speed_mps == pytest.approx(sp_f.speed_mps / math.sqrt(LAMBDA), rel=1e-9)
    by_m = {r["method"]: r for r in rows_m}
    by_f = {r["method"]: r for r in rows_f}
    for r in rows_m:
        if r["status"] != "ok":
            continue
        assert r["K_full_scale"] == pytest.approx(r["K"] / math.sqrt(LAMBDA), rel=1e-12)
        assert r["T_full_scale"] == pytest.approx(r["T"] * math.sqrt(LAMBDA), rel=1e-12)
        assert r["K_prime"] == pytest.approx(r["K"] * mv.lpp_m / sp_m.speed_mps, rel=1e-9)
    # the independent full-scale identification: output error fits the same heading record on a
    # time axis sqrt(lambda) longer, so the full-scale K, T of the model test are the full-scale
    # fit's, and K', T' are equal at both scales
    oe_m, oe_f = by_m["output_error"], by_f["output_error"]
    assert oe_m["status"] == oe_f["status"] == "ok"
    assert oe_m["K_full_scale"] == pytest.approx(oe_f["K"], rel=1e-4)
    assert oe_m["T_full_scale"] == pytest.approx(oe_f["T"], rel=1e-4)
    assert oe_m["K_prime"] == pytest.approx(oe_f["K_prime"], rel=1e-4)
    assert oe_m["T_prime"] == pytest.approx(oe_f["T_prime"], rel=1e-4)
    # and the IMO verdict of the model uses the full-scale L/V (Froude: model L/V * sqrt(lambda))
    assert det_m.characteristics["l_over_v_s"] == pytest.approx(det_f.characteristics["l_over_v_s"], rel=1e-9)


@pytest.mark.marin
def test_marin_gap_workflow_gives_the_same_result_at_model_and_full_scale():
    # the workflow runs a model test at full scale (Froude), so its fixed times (1 s fit grid,
    # 30 s speed means) mean the same for both: before, the model test named nothing and the
    # full-scale record Norrbin + drift
    from seatrial import gaps

    reps = {}
    for scale in ("full", "model"):
        trials = []
        for name in ("10", "-10", "20", "-20"):
            f = marin_frame(name)
            v = KVLCC2 if scale == "full" else _model_vessel()
            f = f if scale == "full" else _to_model_scale(f)
            det, _, _, _ = _identified(f, v)
            trials.append((f"zz_{name}_m", f, det))
        reps[scale] = gaps.vessel_gaps(v, trials)
    full, model = reps["full"], reps["model"]
    assert model.effects == full.effects and full.effects
    for a, b in zip(full.steps, model.steps):
        assert b["rms_deg"] == pytest.approx(a["rms_deg"], rel=1e-6)
        assert b["params"]["K"]["value"] == pytest.approx(a["params"]["K"]["value"], rel=1e-5)
        assert b["params"]["T"]["value"] == pytest.approx(a["params"]["T"]["value"], rel=1e-5)
    K = full.steps[0]["params"]["K"]["value"]
    T = full.steps[0]["params"]["T"]["value"]
    r = math.sqrt(LAMBDA)
    text = model.narrative
    assert "a model test (scale ratio 45.7), analysed at full scale by Froude scaling" in text
    m = re.search(r"at model scale K = ([0-9.]+) 1/s, T = ([0-9.]+) s, L = ([0-9.]+) m", text)
    assert float(m.group(1)) == pytest.approx(K * r, rel=1e-3)
    assert float(m.group(2)) == pytest.approx(T / r, rel=1e-3)
    assert float(m.group(3)) == pytest.approx(320.0 / LAMBDA, rel=1e-3)


def _write_model_archive(root: Path, names=("10", "-20")) -> Vessel:
    """The MARIN runs at model scale as canonical CSV (t_s, full precision) with the model's
    vessel.toml (scale_ratio 45.7, nominal speed 15.5 kn / sqrt(lambda))."""
    mv = _model_vessel()
    vdir = root / mv.id
    vdir.mkdir(parents=True)
    write_vessel_toml(vdir / "vessel.toml", {
        "id": mv.id, "name": mv.name, "hull_form": mv.hull_form, "lpp_m": mv.lpp_m, "beam_m": mv.beam_m,
        "draught_m": mv.draught_m, "block_coefficient": mv.block_coefficient, "speed_kn": mv.speed_kn,
        "rudder_area_m2": mv.rudder_area_m2, "propeller_diameter_m": mv.propeller_diameter_m,
        "scale_ratio": LAMBDA})
    for name in names:
        f = _to_model_scale(marin_frame(name))
        out = pd.DataFrame({"t_s": f["t"], "heading_deg": np.mod(f["heading_deg"], 360.0),
                            "rudder_deg": f["rudder_deg"], "yaw_rate_deg_s": f["yaw_rate_deg_s"],
                            "stw_mps": f["speed_mps"]})
        out.to_csv(vdir / f"zz_{name}.csv", index=False, float_format="%.10g")
        d = abs(int(name))
        write_sidecar(vdir / f"zz_{name}.toml", {"kind": "zigzag", "rudder_deg": d, "trigger_deg": d})
    return mv


@pytest.mark.marin
def test_marin_model_test_through_the_cli(tmp_path):
    # the 7 m model through `seatrial run`: one speed per trial (measured, not the nominal), K'
    # with it, K and T at full scale in kt_estimates, the CLI table and the narrative
    from typer.testing import CliRunner

    from seatrial.cli import app

    mv = _write_model_archive(tmp_path / "archive")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(tmp_path / "archive"), "--out", str(out), "--no-progress",
                                   "--traces", "none", "--tables"])
    assert res.exit_code == 0, res.output
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    trials = con.execute("SELECT * FROM trials").df().set_index("trial_id")
    kt = con.execute("SELECT * FROM kt_estimates WHERE status = 'ok'").df()
    narrative = con.execute("SELECT narrative FROM gap_narratives").fetchone()[0]
    assert con.execute("SELECT scale_ratio FROM vessels").fetchone()[0] == LAMBDA
    con.close()
    for name in ("10", "-20"):
        row = trials.loc[f"zz_{name}"]
        full = marin_frame(name)
        det = detect.detect_trial(full, KVLCC2, TrialMeta())
        u_full, _ = identify.approach_speed_of(full, det, KVLCC2)
        assert row["approach_speed_source"] == "measured"
        # the model's measured approach speed is the full-scale one over sqrt(lambda) (the model's
        # approach is shorter than the window at both scales), not the nominal
        assert row["approach_speed_mps"] == pytest.approx(u_full.speed_mps / math.sqrt(LAMBDA), rel=1e-6)
        assert abs(row["approach_speed_mps"] - mv.speed_mps) > 1e-4
    for r in kt.itertuples():
        assert r.speed_mps == trials.loc[r.trial_id, "approach_speed_mps"]
        assert r.K_prime == pytest.approx(r.K * mv.lpp_m / r.speed_mps, rel=1e-9)
        assert r.K_full_scale == pytest.approx(r.K / math.sqrt(LAMBDA), rel=1e-12)
        assert r.T_full_scale == pytest.approx(r.T * math.sqrt(LAMBDA), rel=1e-12)
    assert "K full [1/s]" in res.output and "T full [s]" in res.output
    oe = kt[kt.method == "output_error"].iloc[0]
    assert f"{oe.K_full_scale:.4g}" in res.output and f"{oe.T_full_scale:.4g}" in res.output
    # the narrative's K' uses the same speeds: U printed at full scale = median approach * sqrt(lambda)
    u_med = float(np.median(trials["approach_speed_mps"]))
    m = re.search(r"\(K' = ([0-9.]+), T' = ([0-9.]+); L = ([0-9.]+) m, U = ([0-9.]+) m/s, the median approach "
                  r"speed of the 2 trials\); a model test", narrative)
    assert m, narrative
    assert float(m.group(4)) == pytest.approx(u_med * math.sqrt(LAMBDA), abs=0.006)
    assert re.search(rf"at model scale .* U = {u_med:.2f} m/s", narrative)


def test_the_stored_detection_survives_a_rerun_that_does_not_reingest_it(ship_run, tmp_path):
    # a new trial makes the vessel phase run again; the unchanged trials are not re-ingested, so
    # their detection comes from their Parquet: the sidecar's 'other' still keeps zz10_other out
    import shutil

    out, _ = ship_run
    archive = tmp_path / "archive"
    _ship_archive(archive)
    shutil.copytree(out, tmp_path / "out")
    rng = np.random.default_rng(5)
    U, L = VESSEL["speed_kn"] * KNOT, VESSEL["lpp_m"]
    rec = simulate_zigzag_record(LinearNomoto(2.0 * U / L, 2.5 * L / U, 0.0), 20, 20, first_side=1,
                                 rate_hz=1.0, rng=rng, speed_mps=U_SIM, approach_s=60.0)
    write_nmea_tag(archive / "ship" / "zz20_s.nmea", rec)
    write_sidecar(archive / "ship" / "zz20_s.toml", {"kind": "zigzag", "rudder_deg": 20, "trigger_deg": 20})
    summary = driver.run(RunOptions(archive=archive, out=tmp_path / "out", executor="serial", traces="none"))
    assert summary.ingested == 1  # only the new trial was read; the three of `ship` were not
    con = duckdb.connect(str(tmp_path / "out" / "fleet.duckdb"), read_only=True)
    files = con.execute("SELECT path, status FROM files").df().set_index("path")["status"]
    gaps = set(con.execute("SELECT DISTINCT trial_id FROM model_gaps WHERE vessel_id = 'ship'").df()["trial_id"])
    text = con.execute("SELECT narrative FROM gap_narratives WHERE vessel_id = 'ship'").fetchone()[0]
    con.close()
    assert files["ship/zz10_other.nmea"] == "ingested"
    assert gaps - {"", None} == {"zz10", "zz20", "zz20_s"}
    assert text.startswith("Vessel ship: 3 zigzag trial(s)")


@pytest.mark.parametrize("name", ["cargo-a-zz10-stbd.nmea", "cargo-a-zz10-port.log", "cargo-a-zz20-port.csv"])
def test_normalized_parquet_holds_the_arrays_pandas_conversion_gives(tmp_path, name):
    """write_parquet_atomic builds its Arrow table column by column (issue #14: pa.Table.from_pandas
    cost 4.5 of the 5 ms per trial); the columns must be exactly those of pa.Table.from_pandas (NaN
    as null, the tz-aware UTC timestamps, the flags), and the frame read back equal, on real
    ingested sample logs (NMEA with checksum errors and gaps, an ISO log, a CSV export)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from seatrial.common.resources import FORMATS_DIR
    from seatrial.ingest import ingest_file
    from seatrial.vessel import load_vessel

    folder = Path(__file__).resolve().parents[2] / "sample_trials" / "cargo-a"
    frame = ingest_file(folder / name, load_vessel(folder / "vessel.toml"), TrialMeta(), FORMATS_DIR).frame
    path = tmp_path / "x.parquet"
    worker.write_parquet_atomic(frame, path, "v", "x")
    stored = pq.read_table(path).drop_columns(["vessel_id", "trial_id"])
    expect = pa.Table.from_pandas(frame, preserve_index=False)
    assert stored.schema.names == expect.schema.names
    for c in expect.schema.names:
        assert stored.column(c).type == expect.column(c).type, c
        assert stored.column(c).null_count == expect.column(c).null_count, c
        assert stored.column(c).equals(expect.column(c)), c
    pd.testing.assert_frame_equal(worker.read_trial(path)[0], frame, check_exact=True)
