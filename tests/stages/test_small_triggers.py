"""Zigzag names and small triggers (issue #12 item 1): from the data alone, the standard nominal
rudder angles (5..35 deg) and triggers (1, 5, 10, 15, 20 deg), small-trigger zigzags (5/1, 10/1,
15/1) recognised as zigzags by their bang-bang rudder, the measured trigger kept beside the
nominal one, and one label, rudder/trigger, in the run's table, the gap narrative, the
zigzag_trials view, the named queries and the traces.

Truths not written with the code under test:
- the forward model (seatrial.sim.simulate.simulate_zigzag_record: closed-loop Kempf zigzag,
  helmsman delays drawn uniformly in 0.5-3 s, gyro noise 0.05 deg, 0.1 deg quantisation);
  its truth (execute times, noise-free heading) gives the measured trigger;
- the independent MMG 3-DOF KVLCC2 (seatrial.sim.mmg_trials; Yasukawa & Yoshimura 2015);
- the fleet simulator's course-keeping records (PD autopilot, wave yaw, disturbances);
- the real MARIN KVLCC2 runs (10/10 and 20/20; tests/data_paths.py).
Before this change: 5/1 and 10/1 zigzags of slow ships were course keeping, a 15/1 was a
"15/1.2".."15/1.9", the run's table said "10/10" for a 10/5 and the narrative "a/a".
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import KVLCC2, VESSEL, marin_frame
from typer.testing import CliRunner

from seatrial import detect
from seatrial.cli import app
from seatrial.ingest import ingest_file
from seatrial.physics.imo import STEERING_RATE_DEG_S, zigzag_label
from seatrial.physics.zigzag import LinearNomoto
from seatrial.report import trace_doc, traces
from seatrial.sim import simulate as sim
from seatrial.sim.mmg_trials import mmg_zigzag_record, record_frame
from seatrial.sim.rawwriters import write_nmea_iso, write_nmea_tag, write_vessel_toml
from seatrial.store import db
from seatrial.vessel import TrialMeta, load_sidecar, load_vessel

# Ships of seatrial.sim.simulate.HULLS (mid-range L, Fn, K', T' of each hull form) and the 7 m
# tanker model of issue #12 (1.18 m/s; gear 2.32 sqrt(45.7) deg/s by Froude scaling, an
# autopilot's short delays): (L [m], U [m/s], K' [-], T' [-], rudder rate [deg/s], delays [s])
SHIPS = {
    "tanker": (320.0, 0.15 * math.sqrt(9.81 * 320.0), 1.8, 3.2, STEERING_RATE_DEG_S, (0.5, 3.0)),
    "cargo": (150.0, 0.21 * math.sqrt(9.81 * 150.0), 2.1, 2.3, STEERING_RATE_DEG_S, (0.5, 3.0)),
    "container": (300.0, 0.24 * math.sqrt(9.81 * 300.0), 2.5, 2.0, STEERING_RATE_DEG_S, (0.5, 3.0)),
    "tanker_model": (7.0, 1.18, 1.8, 3.2, STEERING_RATE_DEG_S * math.sqrt(45.7), (0.1, 0.5)),
}
ANGLES = ((5, 1), (10, 1), (15, 1), (10, 5), (20, 10), (35, 5))
SEEDS = (0, 1, 2)


def _true_measured_trigger(rec, first_side: int) -> float:
    """Median over the reversals of the noise-free heading deviation at the execute, on the
    side of the previous rudder: the simulator's own record (truth), not the detection's."""
    te = np.asarray(rec.truth["execute_times_s"])
    psi0 = rec.truth.get("psi0_deg", 0.0)
    y = np.interp(te, rec.t, rec.heading_sim_deg) - psi0
    sides = first_side * (-1.0) ** np.arange(te.size)
    return float(np.median(sides[:-1] * y[1:]))


def _forward(ship: str, rud: float, trig: float, seed: int):
    L, U, kp, tp, rate, delays = SHIPS[ship]
    side = 1 if seed % 2 == 0 else -1
    rng = np.random.default_rng([seed, int(rud), int(trig), len(ship)])
    hz = 10.0 if ship == "tanker_model" else 2.0
    rec = sim.simulate_zigzag_record(LinearNomoto(kp * U / L, tp * L / U), rud, trig, first_side=side,
                                     rate_hz=hz, rng=rng, n_executes=9, helmsman_delay_s=delays,
                                     rudder_rate_deg_s=rate, approach_s=30.0 if L > 10 else 5.0,
                                     speed_mps=U, start_heading_deg=float(rng.uniform(0, 360)))
    return rec, side


@pytest.mark.parametrize("ship", list(SHIPS))
@pytest.mark.parametrize("rud,trig", ANGLES)
def test_forward_model_zigzags_named_from_the_data(ship, rud, trig):
    """Every 5/1 ... 35/5 of four ships x 3 seeds: kind zigzag, nominal angles exact, the label
    rudder/trigger, and the measured trigger equal to the simulator's own deviation at the
    executes (within 0.15 deg: 0.05 deg noise, 0.1 deg quantisation, the executes' line fits)."""
    for seed in SEEDS:
        rec, side = _forward(ship, rud, trig, seed)
        det = detect.detect_trial(record_frame(rec), None, TrialMeta())
        assert det.kind == "zigzag", (ship, seed)
        assert (det.rudder_nominal_deg, det.trigger_nominal_deg) == (rud, trig), (ship, seed)
        assert zigzag_label(det.rudder_nominal_deg, det.trigger_nominal_deg) == f"{rud}/{trig}"
        truth = _true_measured_trigger(rec, side)
        assert det.trigger_measured_deg == pytest.approx(truth, abs=0.15), (ship, seed)
        assert det.characteristics["trigger_measured_deg"] == det.trigger_measured_deg
        assert det.trigger_measured_deg >= trig  # helmsman delays only add to the trigger


@pytest.mark.parametrize("scale", [1.0, 45.7])
@pytest.mark.parametrize("rud,trig", [(10, 5), (20, 10), (15, 1), (5, 1)])
def test_mmg_kvlcc2_zigzags_named_from_the_data(rud, trig, scale):
    """The independent MMG KVLCC2 (full scale and the 1/45.7 model, 10 Hz, default sensor noise):
    before, its 15/1 and 5/1 were course keeping (reversals at about 1 deg, below 1.5)."""
    rec = mmg_zigzag_record(rud, trig, 1, rate_hz=10.0, scale=scale, seed=3)
    det = detect.detect_trial(record_frame(rec), None, TrialMeta())
    assert det.kind == "zigzag"
    assert (det.rudder_nominal_deg, det.trigger_nominal_deg) == (rud, trig)
    assert det.trigger_measured_deg == pytest.approx(_true_measured_trigger(rec, 1), abs=0.15)


@pytest.fixture(scope="module")
def course_keeping_records(tmp_path_factory):
    """36 course-keeping records of the fleet simulator (12 vessels x seeds 0-2, 2 Hz, every
    fleet effect), read the way the pipeline reads them (ingest_file)."""
    root = tmp_path_factory.mktemp("ck")
    out = []
    for seed in (0, 1, 2):
        sim.simulate_fleet(root / f"s{seed}", 12, 1, seed, rate_hz=2.0, course_keeping_every=1, dt_internal=0.05)
        for vdir in sorted((root / f"s{seed}").iterdir()):
            v = load_vessel(vdir / "vessel.toml")
            for p in sorted(vdir.iterdir()):
                if p.suffix != ".toml":
                    out.append((p.name, v, ingest_file(p, v, load_sidecar(p.with_suffix(".toml"))).frame))
    return out


def test_course_keeping_stays_course_keeping(course_keeping_records):
    """Detected from the data alone (no sidecar kind): 0 of the 36 records is a zigzag (before
    the change also 0: issue #12's last note, 0 of 33), and no autopilot rudder is bang-bang
    (detect.MIN_PLATEAU_FRACTION; measured <= 58 % on plateaus, zigzags >= 99 %)."""
    assert len(course_keeping_records) == 36
    wrong = [name for name, v, fr in course_keeping_records
             if detect.detect_trial(fr, v, TrialMeta()).kind != "course_keeping"]
    assert wrong == []
    for name, _, fr in course_keeping_records:
        t, d = fr["t"].to_numpy(float), fr["rudder_deg"].to_numpy(float)
        ramps = detect._find_ramps(t, d)
        if ramps is not None and len(ramps.t_exec) >= 3:
            frac, _ = detect._rudder_structure(t, d, ramps)
            assert frac < detect.MIN_PLATEAU_FRACTION, name


def test_zigzag_rudders_are_bang_bang():
    """The other side of the same threshold: the forward model's and the MMG's zigzag rudders
    hold their plateaus (>= 99 % of the samples between ramps) at one amplitude."""
    frames = [record_frame(_forward("tanker", 10, 1, 0)[0]), record_frame(_forward("cargo", 35, 5, 1)[0]),
              record_frame(mmg_zigzag_record(15, 1, -1, rate_hz=10.0, seed=4))]
    for fr in frames:
        t, d = fr["t"].to_numpy(float), fr["rudder_deg"].to_numpy(float)
        frac, spread = detect._rudder_structure(t, d, detect._find_ramps(t, d))
        assert frac >= 0.99 and spread <= detect.MAX_LEVEL_SPREAD


# (rng seed, L [m], U [m/s], K', T', first side): two vessels of seatrial.sim.simulate.simulate_fleet
# (_fleet_vessel of seeds [1, 5] and [2, 1]: a ro-ro and a cargo ship) whose 5/1 with a 1 deg
# rudder resolution had one plateau read as 6 deg instead of 5 (quantised noise)
COARSE = [((1, 5, 5, 1, 1), 211.8, 10.937, 1.853, 2.098, 1), ((2, 1, 5, 1, 1), 184.0, 7.7527, 2.076, 1.669, -1)]


@pytest.mark.parametrize("seed,L,U,kp,tp,side", COARSE)
def test_small_triggers_with_a_coarse_rudder_indicator(seed, L, U, kp, tp, side):
    """A rudder indicator of 1 deg resolution and 0.3 deg noise, 1 Hz, gyro noise 0.1 deg: the 5/1
    stays a zigzag. Its plateaus read 5 deg, one 6 deg; a plateau tolerance of 0.5 deg counted
    that plateau's samples (all at 5) off it (79-80 % held: course keeping); 1 deg keeps 99 %."""
    rec = sim.simulate_zigzag_record(LinearNomoto(kp * U / L, tp * L / U), 5, 1, first_side=side, rate_hz=1.0,
                                     rng=np.random.default_rng(list(seed)),
                                     n_executes=9, speed_mps=U, heading_noise_deg=0.1, rudder_noise_deg=0.3,
                                     rudder_quant_deg=1.0)
    det = detect.detect_trial(record_frame(rec), None, TrialMeta())
    assert (det.kind, det.rudder_nominal_deg, det.trigger_nominal_deg) == ("zigzag", 5, 1)


@pytest.mark.parametrize("rud,trig,sidecar,flagged", [
    (15, 1, (15, 1), False),    # a valid sidecar is kept, no flag
    (10, 5, (10, 5), False),
    (10, 1, (10, 10), True),    # a 10/1 labelled 10/10: the rudder reversed 8+ deg short of 10
    (10, 5, (10, 10), True),
])
def test_sidecar_trigger_against_small_triggers(rud, trig, sidecar, flagged):
    """The data wins only against a contradicted sidecar (detect docstring "Sidecar against
    data"); before, a 10/1 labelled 10/10 was replaced by the measured '1.3'-ish, not 1."""
    rec, _ = _forward("tanker", rud, trig, 1)
    meta = TrialMeta(kind="zigzag", rudder_deg=float(sidecar[0]), trigger_deg=float(sidecar[1]))
    det = detect.detect_trial(record_frame(rec), None, meta)
    assert (det.kind, det.rudder_nominal_deg, det.trigger_nominal_deg) == ("zigzag", rud, trig)
    flags = det.characteristics["flags"] or ""
    assert ("sidecar trigger_deg" in flags) is flagged


@pytest.mark.marin
@pytest.mark.parametrize("name", ["10", "-10", "20", "-20"])
def test_marin_runs_keep_their_labels(name):
    """The real MARIN 10/10 and 20/20 runs: still 10/10 and 20/20 from the data alone; the
    basin's helmsman reversed near the trigger (measured 10.30, 10.25, 20.84, 19.41 deg: the
    -20 run reversed 0.6 deg early twice), within detect.TRIGGER_ORDER_EARLY_DEG short of it."""
    det = detect.detect_trial(marin_frame(name), KVLCC2, TrialMeta())
    n = abs(int(name))
    assert zigzag_label(det.rudder_nominal_deg, det.trigger_nominal_deg) == f"{n}/{n}"
    assert n - detect.TRIGGER_ORDER_EARLY_DEG <= det.trigger_measured_deg <= n + 1.0


# --------------------------------------------------------------------------- the view's label
def test_view_label_is_zigzag_label(tmp_path):
    """sql/views/zigzag_trials.sql builds the same string as seatrial.physics.imo.zigzag_label
    (before: printf('%d/%d') of rounded angles, '15/1' for a 15/1.4 and '10/1' for 10/1.45)."""
    con = db.open_database(tmp_path / "f.duckdb")
    pairs = [(10.0, 5.0), (15.0, 1.0), (15.0, 1.4), (20.0, 10.0), (35.0, 5.0), (12.25, 1.45), (9.96, 0.95),
             (10.0, None)]
    rows = [{"trial_id": f"t{i}", "vessel_id": "v", "path": f"v/t{i}.csv", "kind": "zigzag",
             "duration_s": 1.0, "sample_rate_hz": 1.0, "n_samples": 2, "source_format": "csv",
             "rudder_nominal_deg": r, "trigger_nominal_deg": g, "trigger_measured_deg": 1.23,
             "in_archive": True, "normalized_path": "x"} for i, (r, g) in enumerate(pairs)]
    db.upsert(con, "trials", rows, ["vessel_id", "trial_id"])
    db.apply_views(con)
    got = dict(con.execute("SELECT trial_id, zigzag FROM zigzag_trials").fetchall())
    assert got == {f"t{i}": zigzag_label(r, g) for i, (r, g) in enumerate(pairs)}
    assert got["t2"] == "15/1.4" and got["t7"] is None
    assert con.execute("SELECT DISTINCT trigger_measured_deg FROM zigzag_trials").fetchall() == [(1.23,)]
    con.close()


def test_imo_reason_names_the_zigzag_like_the_label():
    """The verdict's reason (zigzag_characteristics.imo_reason) names the zigzag with the same
    label (before: '15/1.45' beside the tables' '15/1.4')."""
    from seatrial.physics.imo import imo_verdict

    assert imo_verdict(20.0, 15.0, 1.45, 3.0, 4.0).reason == "no IMO overshoot criterion for a 15/1.4 zigzag"
    assert imo_verdict(20.0, 10.0, 5.0, 3.0, 4.0).reason == "no IMO overshoot criterion for a 10/5 zigzag"


# --------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def small_trigger_run(tmp_path_factory):
    """`seatrial run` over one vessel with a 10/5, a 20/10 and a 15/1 (NMEA, no sidecars: the
    angles come from the data), with the gap workflow and a trace per trial."""
    root = tmp_path_factory.mktemp("arch")
    out = tmp_path_factory.mktemp("out")
    vdir = root / "tanker-x"
    write_vessel_toml(vdir / "vessel.toml", VESSEL)
    U = VESSEL["speed_kn"] * 1852 / 3600
    L = VESSEL["lpp_m"]
    plant = LinearNomoto(2.0 * U / L, 2.5 * L / U)   # K' = 2.0, T' = 2.5 (tests/helpers.small_archive)
    rng = np.random.default_rng(7)
    for tid, rud, trig, side, writer in (("zz10-5", 10, 5, 1, write_nmea_tag), ("zz20-10", 20, 10, -1, write_nmea_iso),
                                         ("zz15-1", 15, 1, 1, write_nmea_tag)):
        rec = sim.simulate_zigzag_record(plant, rud, trig, first_side=side, rate_hz=1.0, rng=rng, speed_mps=U)
        writer(vdir / f"{tid}.nmea", rec)
    res = CliRunner().invoke(app, ["run", str(root), "--out", str(out), "--no-progress", "--executor", "serial",
                                   "--traces", "all", "--tables"])
    assert res.exit_code == 0, res.stderr
    return out, res.stdout


EXPECTED = {"zz10-5": "10/5", "zz20-10": "20/10", "zz15-1": "15/1"}


def test_run_table_and_narrative_say_rudder_over_trigger(small_trigger_run):
    out, stdout = small_trigger_run
    for tid, label in EXPECTED.items():
        line = next(s for s in stdout.splitlines() if f" {tid} " in s)
        assert f" {label} " in line, line          # the K/T table's zigzag column
    assert "10/10" not in stdout and "20/20" not in stdout and "15/15" not in stdout
    con = db.connect(Path(out) / db.DB_NAME, read_only=True)
    try:
        (narrative,) = con.execute("SELECT narrative FROM gap_narratives").fetchone()
        view = con.execute("SELECT trial_id, zigzag, trigger_nominal_deg, trigger_measured_deg "
                           "FROM zigzag_trials").df()
        stored = con.execute("SELECT t.trial_id, t.trigger_measured_deg AS a, c.trigger_measured_deg AS b "
                             "FROM trials t JOIN zigzag_characteristics c USING (vessel_id, trial_id)").df()
    finally:
        con.close()
    assert "(10/5, 15/1, 20/10)" in narrative and "10/10" not in narrative
    assert dict(zip(view.trial_id, view.zigzag)) == EXPECTED
    # the measured trigger: stored in both tables, at or beyond the nominal one (helmsman delays)
    assert len(stored) == 3 and (stored.a == stored.b).all()
    assert (view.trigger_measured_deg >= view.trigger_nominal_deg).all()
    assert (view.trigger_measured_deg < view.trigger_nominal_deg + 4.0).all()


def test_named_query_says_rudder_over_trigger(small_trigger_run):
    out, _ = small_trigger_run
    res = CliRunner().invoke(app, ["query", "vessel_history", "--out", str(out), "--format", "csv"])
    assert res.exit_code == 0, res.stderr
    hist = pd.read_csv(__import__("io").StringIO(res.stdout))
    assert dict(zip(hist.trial_id, hist.zigzag)) == EXPECTED


def test_trace_says_rudder_over_trigger(small_trigger_run):
    """The .rrd of the 10/5, read back (seatrial.report.traces.read_trace, as tests/report/test_traces.py):
    its IMO event and its detection table name the 10/5 and carry the measured trigger."""
    out, _ = small_trigger_run
    con = db.connect(Path(out) / db.DB_NAME, read_only=True)
    try:
        rel, measured = con.execute("SELECT trace_path, trigger_measured_deg FROM trials "
                                    "WHERE trial_id = 'zz10-5'").fetchone()
    finally:
        con.close()
    data = traces.read_trace(Path(out) / rel)
    imo = [t for t in data["events"]["text"] if t.startswith("IMO MSC.137(76)")]
    assert imo and all(t.startswith("IMO MSC.137(76) 10/5 zigzag") for t in imo)
    (doc,) = data["properties"]["text"]
    assert "| zigzag | 10/5 |" in doc and "| trigger_nominal_deg | 5 |" in doc
    assert f"| trigger_measured_deg | {trace_doc.fmt_value(measured)} |" in doc
    assert "10/10" not in doc
