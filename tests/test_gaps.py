"""Model-gap workflow (pipeline.gaps, DESIGN.md §6) on hidden-effect data and on
the real MARIN KVLCC2 zigzags. Larger statistics: bench/bench_gaps.py."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.bench_gaps import synthetic_vessel
from pipeline.gaps import vessel_gaps

MARIN = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "kvlcc2_marin"

# above the detectability thresholds measured by bench/bench_gaps.py (docs/model_gaps.md)
STRONG = {
    "nonlinear_damping": 0.3, "second_order": 4.0, "dead_time": 1.0,
    "speed_loss": 0.2, "heading_drift": 0.2, "wave_yaw": 0.2,
}
SEEDS = (11, 12, 13)


def test_no_effect_names_nothing_in_95_percent():
    # 20 seeded vessels (10/10 starboard + 20/20 port, 2 Hz, noise 0.05 deg, 0.1 deg quantisation)
    named = [bool(vessel_gaps(*synthetic_vessel(None, 0.0, 500 + s)).effects) for s in range(20)]
    assert sum(named) <= 1  # >= 95 % name nothing


@pytest.mark.parametrize("effect", sorted(STRONG))
def test_hidden_effect_is_named_and_gap_shrinks(effect):
    hits, shrink = 0, []
    for seed in SEEDS:
        rep = vessel_gaps(*synthetic_vessel(effect, STRONG[effect], seed))
        hits += bool(rep.effects) and rep.effects[0] == effect
        shrink.append(1.0 - rep.steps[-1]["rms_deg"] / rep.steps[0]["rms_deg"])
    assert hits >= 0.9 * len(SEEDS)
    assert np.median(shrink) > 0.3


def test_rows_and_narrative_shape():
    vessel, trials = synthetic_vessel("nonlinear_damping", 0.3, 3)
    rep = vessel_gaps(vessel, trials)
    vessel_rows = [r for r in rep.rows if r["trial_id"] == ""]
    assert [r["step"] for r in vessel_rows] == list(range(len(rep.effects) + 1))
    assert vessel_rows[0]["effect"] == "base" and vessel_rows[0]["gap_before_deg"] is None
    p = json.loads(vessel_rows[1]["parameters"])
    assert set(p["alpha_s2_deg2"]) == {"value", "se", "unit"}
    # true alpha 0.3 s^2/deg^2: within 4 standard errors
    assert abs(p["alpha_s2_deg2"]["value"] - 0.3) < 4 * p["alpha_s2_deg2"]["se"] + 0.01
    keys = {(r["step"], r["trial_id"]) for r in rep.rows}
    assert len(keys) == len(rep.rows)  # primary key (vessel_id, step, trial_id) unique
    assert rep.narrative.rstrip().endswith("No further significant effect.")
    for tid, frame, _ in trials:
        assert rep.simulations[tid]["base"].shape == (len(frame),)
        assert rep.simulations[tid]["extended"].shape == (len(frame),)


def test_rows_load_into_model_gaps_table():
    import duckdb

    repo = Path(__file__).resolve().parents[1]
    con = duckdb.connect()
    con.execute((repo / "sql/schema/060_model_gaps.sql").read_text())
    rep = vessel_gaps(*synthetic_vessel("heading_drift", 0.2, 4))
    df = pd.DataFrame(rep.rows)
    con.register("df", df)
    con.execute("INSERT INTO model_gaps BY NAME SELECT * FROM df")
    worst = con.execute((repo / "sql/queries/worst_model_gaps.sql").read_text()).df()
    assert len(worst) == 2 and (worst.final_gap_deg <= worst.base_gap_deg).all()


@dataclass(frozen=True)
class _Det:
    kind: str
    rudder_nominal_deg: float
    trigger_nominal_deg: float
    first_side: int
    periods: tuple = ()


@dataclass(frozen=True)
class _KVLCC2:
    id: str = "kvlcc2_marin"
    lpp_m: float = 320.0  # MARIN README: Lpp 320 m, u about 7.98 m/s
    speed_mps: float = 7.98


def _marin_trials():
    if not MARIN.is_dir():
        pytest.fail(f"MARIN data missing at {MARIN}")
    trials = []
    for f in sorted(MARIN.glob("MARIN_FREE_KVLCC2_zz_*_m.dat")):
        a = np.loadtxt(f, skiprows=3)  # time x0 y0 phi psi u v p r delta rev
        t = np.arange(len(a)) * 0.1353  # the time column repeats after 100 s: rebuild it
        delta = -a[:, 9]  # MARIN: positive delta gives negative r; ours is the opposite
        k = int(np.nonzero(np.abs(delta - delta[0]) > 1.0)[0][0])
        amp = 20.0 if "20" in f.stem else 10.0
        frame = pd.DataFrame({"t": t, "heading_deg": a[:, 4], "rudder_deg": delta,
                              "yaw_rate_deg_s": -a[:, 8], "speed_mps": np.hypot(a[:, 5], a[:, 6])})
        trials.append((f.stem.replace("MARIN_FREE_KVLCC2_", ""), frame,
                       _Det("zigzag", amp, amp, int(np.sign(delta[k] - delta[0])))))
    return trials


def test_marin_kvlcc2_gap_found_and_shrinks():
    trials = _marin_trials()
    rep = vessel_gaps(_KVLCC2(), trials)
    print(rep.narrative)
    assert rep.effects, "one first-order model cannot explain the 10 and 20 deg runs together"
    assert rep.effects[0] in ("nonlinear_damping", "neutral_rudder")
    base, final = rep.steps[0]["rms_deg"], rep.steps[-1]["rms_deg"]
    assert final < 0.5 * base


def test_neutral_rudder_or_its_twin_drift_is_named():
    # with a free initial yaw rate, one delta_r and a per-trial heading drift predict the same
    # open-loop heading; the tie goes to the simpler one only within TIE_BIC (docs/model_gaps.md)
    for seed in SEEDS:
        rep = vessel_gaps(*synthetic_vessel("neutral_rudder", 0.5, seed))
        assert rep.effects and rep.effects[0] in ("neutral_rudder", "heading_drift")
        assert rep.steps[-1]["rms_deg"] < 0.1 * rep.steps[0]["rms_deg"]
