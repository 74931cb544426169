"""Model-gap workflow (seatrial.gaps, docs/conventions.md §6) on hidden-effect data and on
the real MARIN KVLCC2 zigzags. Larger statistics: bench/bench_gaps.py."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import marin_frame

from seatrial.gaps import vessel_gaps
from seatrial.physics import cells, gap_model
from seatrial.sim.gap_cases import StubDetection, synthetic_vessel

# at or above the detectability thresholds measured by bench/bench_gaps.py (docs/model_gaps.md:
# smallest magnitude from which every stronger one is named first in >= 90 % of 10 seeds)
STRONG = {
    "nonlinear_damping": 0.3, "second_order": 4.0, "dead_time": 1.0,
    "speed_loss": 0.2, "heading_drift": 1.0, "wave_yaw": 0.2,
}
SEEDS = (11, 12, 13)
# A per-trial heading drift is the open-loop twin of the neutral rudder angle (with a free r0,
# delta_r gives each trial the ramp -K delta_r t): on the 2-trial vessels two drifts of the same
# sign are one delta_r, so no magnitude up to 2 deg/min is named first in 90 % of the seeds
# (measured; 0.2 deg/min in 5/10). Four trials (both amplitudes, both sides) separate them from
# 1.0 deg/min (10/10; 0.5 deg/min 8/10, 0.2 deg/min 6/10).
RUNS = {"heading_drift": ((10.0, 1), (10.0, -1), (20.0, 1), (20.0, -1))}


def test_no_effect_names_nothing_in_95_percent():
    # 20 seeded vessels (10/10 starboard + 20/20 port, 2 Hz, noise 0.05 deg, 0.1 deg quantisation)
    named = [bool(vessel_gaps(*synthetic_vessel(None, 0.0, 500 + s)).effects) for s in range(20)]
    assert sum(named) <= 1  # >= 95 % name nothing


@pytest.mark.parametrize("effect", sorted(STRONG))
def test_hidden_effect_is_named_and_gap_shrinks(effect):
    hits, shrink = 0, []
    for seed in SEEDS:
        kw = {"runs": RUNS[effect]} if effect in RUNS else {}
        rep = vessel_gaps(*synthetic_vessel(effect, STRONG[effect], seed, **kw))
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
    # issue #22 item 4: each parameter carries its 95 % interval and whether the data determine it
    assert set(p["alpha_s2_deg2"]) >= {"value", "se", "unit", "lo", "hi", "interval", "identified"}
    assert p["alpha_s2_deg2"]["identified"] and p["alpha_s2_deg2"]["lo"] > 0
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

    repo = Path(__file__).resolve().parents[2]
    con = duckdb.connect()
    con.execute((repo / "pipeline/seatrial/sql/schema/060_model_gaps.sql").read_text())
    rep = vessel_gaps(*synthetic_vessel("heading_drift", 0.2, 4))
    df = pd.DataFrame(rep.rows)
    con.register("df", df)
    con.execute("INSERT INTO model_gaps BY NAME SELECT * FROM df")
    worst = con.execute((repo / "pipeline/seatrial/sql/queries/worst_model_gaps.sql").read_text()).df()
    assert len(worst) == 2 and (worst.final_gap_deg <= worst.base_gap_deg).all()


@dataclass(frozen=True)
class _KVLCC2:
    id: str = "kvlcc2_marin"
    lpp_m: float = 320.0  # MARIN README: Lpp 320 m, u about 7.98 m/s
    speed_mps: float = 7.98


def _marin_trials():
    """The four MARIN runs as the pipeline reads them (tests/helpers.marin_frame: ingest_file with
    schemas/formats/marin_kvlcc2.toml; r = d psi/dt as in the file, only the rudder negated)."""
    trials = []
    for name in ("-10", "-20", "10", "20"):  # the order of the file names
        frame = marin_frame(name)
        delta = frame["rudder_deg"].to_numpy()
        k = int(np.nonzero(np.abs(delta - delta[0]) > 1.0)[0][0])
        amp = 20.0 if "20" in name else 10.0
        trials.append((f"zz_{name}_m", frame, StubDetection("zigzag", amp, amp, int(np.sign(delta[k] - delta[0])))))
    return trials


@pytest.mark.marin
def test_marin_kvlcc2_gap_found_and_shrinks():
    trials = _marin_trials()
    # the loader's signs: the straight approach (before the first execute, 4-7 s) carries the
    # README's rudder offset of about -0.8 deg in MARIN's sign, +0.8 deg in ours, on the 10 deg runs
    for tid, frame, det in trials:
        d = frame["rudder_deg"].to_numpy()
        k = int(np.nonzero(np.abs(d - d[0]) > 0.3)[0][0])
        if det.rudder_nominal_deg == 10.0:
            assert 0.7 < d[:k].mean() < 0.9, tid
    rep = vessel_gaps(_KVLCC2(), trials)
    print(rep.narrative)
    # one first-order model cannot explain the 10 and 20 deg runs together: Norrbin's cubic does
    # (docs/model_gaps.md); delta_r (fitted +0.74 deg) explains only 14 % of the base RSS and is
    # not named; the per-trial drifts that follow are not a delta_r in disguise: a delta_r turns
    # every trial the same way, these have opposite signs in each amplitude pair
    assert rep.effects == ("nonlinear_damping", "heading_drift")
    drift = {tid: v["drift_deg_min"]["value"] for tid, v in rep.steps[2]["params"]["per_trial"].items()}
    assert drift["zz_-10_m"] < 0 < drift["zz_10_m"] and drift["zz_-20_m"] < 0 < drift["zz_20_m"]
    base, final = rep.steps[0]["rms_deg"], rep.steps[-1]["rms_deg"]
    assert final < 0.25 * base  # measured 6.19 -> 3.51 -> 1.16 deg


def test_neutral_rudder_or_its_twin_drift_is_named():
    # with a free initial yaw rate, one delta_r and a per-trial heading drift predict the same
    # open-loop heading; the tie goes to the simpler one only within TIE_BIC (docs/model_gaps.md)
    for seed in SEEDS:
        rep = vessel_gaps(*synthetic_vessel("neutral_rudder", 0.5, seed))
        assert rep.effects and rep.effects[0] in ("neutral_rudder", "heading_drift")
        assert rep.steps[-1]["rms_deg"] < 0.1 * rep.steps[0]["rms_deg"]


# Sample-archive-like vessels (sample_trials/README.md): first-order ships with a neutral
# rudder angle, 10/10 and 20/20 on both first sides, 9 executes, helmsman delay 0.5-3 s,
# the archive's sensor noise; built by seatrial.sim.gap_cases.archive_vessel from
# seatrial.sim.simulate.simulate_zigzag_record. The workflow must name delta_r with its value
# and nothing after it (and nothing at all when delta_r = 0).
ARCHIVE_CASES = [  # (ship, delta_r [deg], rate [Hz], seed)
    ("cargo-a", 0.3, 2.0, 21),
    ("tanker-b", -0.4, 1.0, 22),
    ("tanker-c", 0.0, 1.0, 23),
    ("container-d", -0.2, 2.0, 24),
    ("cargo-a", 0.0, 2.0, 25),
]


@pytest.mark.parametrize("ship, delta_r, rate_hz, seed", ARCHIVE_CASES)
def test_archive_like_vessel_names_delta_r_and_nothing_else(ship, delta_r, rate_hz, seed):
    import time

    from seatrial.sim.gap_cases import ARCHIVE_SHIPS, archive_vessel

    K, T, U = ARCHIVE_SHIPS[ship]
    vessel, trials = archive_vessel(K, T, delta_r, seed, speed_mps=U, rate_hz=rate_hz)
    t0 = time.process_time()
    rep = vessel_gaps(vessel, trials)
    cpu = time.process_time() - t0
    if delta_r == 0.0:
        assert rep.effects == ()
        assert "No significant effect" in rep.narrative
    else:
        assert rep.effects == ("neutral_rudder",)
        dr = rep.steps[1]["params"]["delta_r_deg"]["value"]
        # 0.05 deg: a tenth of the rudder indicator resolution times five (0.1 deg steps,
        # 0.05 deg noise); the sample archive gives |error| < 0.002 deg
        assert dr == pytest.approx(delta_r, abs=0.05)
        assert rep.narrative.rstrip().endswith("No further significant effect.")
    # measured 0.3-1.0 s CPU per vessel (4 trials at 1-2 Hz, one core); 8 s leaves room for a
    # loaded CI machine and still catches a return of the 5-15 s RK4 fits
    assert cpu < 8.0


def test_trials_beyond_the_cap_are_evaluated_with_the_final_model(monkeypatch):
    # a vessel with more zigzags than MAX_FIT_TRIALS (8; here 2 of 4): the fit uses one trial
    # per (amplitude, side) group in turn, the others get one row at the last step with the
    # final model's gap and the base gap as gap_before_deg; the worst-gaps query lists all
    import duckdb

    import seatrial.gaps as gaps
    from seatrial.sim.gap_cases import ARCHIVE_SHIPS, archive_vessel

    monkeypatch.setattr(gaps, "MAX_FIT_TRIALS", 2)
    K, T, U = ARCHIVE_SHIPS["cargo-a"]
    vessel, trials = archive_vessel(K, T, 0.3, 31, speed_mps=U, rate_hz=1.0)
    rep = gaps.vessel_gaps(vessel, trials)
    assert rep.effects == ("neutral_rudder",)
    held = [r for r in rep.rows if json.loads(r["parameters"]).get("evaluated_only")]
    assert len(held) == 2 and {r["step"] for r in held} == {1}
    for r in held:  # delta_r from the other trials removes the gap here too (noise 0.05-0.1 deg)
        assert r["gap_after_deg"] < 0.15 < 1.0 < r["gap_before_deg"]
    assert set(rep.simulations) == {tid for tid, _, _ in trials}
    assert "Fitted on 2 of 4 zigzags" in rep.narrative
    repo = Path(__file__).resolve().parents[2]
    con = duckdb.connect()
    con.execute((repo / "pipeline/seatrial/sql/schema/060_model_gaps.sql").read_text())
    con.register("df", pd.DataFrame(rep.rows))
    con.execute("INSERT INTO model_gaps BY NAME SELECT * FROM df")
    worst = con.execute((repo / "pipeline/seatrial/sql/queries/worst_model_gaps.sql").read_text()).df()
    assert len(worst) == 4 and (worst.final_gap_deg < 0.2 * worst.base_gap_deg).all()


# ----------------------------------------------------------------------------- issue #12 items 5, 6, 8
# Course-unstable ships: Norrbin's model with the linear term of either sign,
# T r' + n1 r + n3 r^3 = K delta (Norrbin 1963; Fossen 2011 §7.2), simulated in closed loop by
# the zigzag controller (an unstable ship cannot be run open loop). bench/bench_gaps.py has the
# 10-seed statistics (docs/model_gaps.md); here a deterministic subset.


@pytest.mark.parametrize("n1", [-0.3, -1.0])
def test_course_unstable_ship_is_named_with_its_spiral_loop(n1):
    from seatrial.physics.plants import spiral_loop_half_width
    from seatrial.sim.gap_cases import CI_N3, K0

    true_loop = spiral_loop_half_width(K0, n1, CI_N3)  # 0.63 deg (n1 -0.3), 3.85 deg (n1 -1)
    for seed in (11, 12):
        rep = vessel_gaps(*synthetic_vessel("course_instability", -n1, seed))
        assert rep.effects[:1] == ("course_instability",)
        p = rep.steps[1]["params"]
        assert p["n1"]["value"] == -1.0
        loop = p["spiral_loop_half_width_deg"]
        # the loop width depends only on K/|n1| and n3/|n1| (docs/model_gaps.md), so the normalised
        # fit must give the plant's: within 4 standard errors and 10 %
        assert abs(loop["value"] - true_loop) < max(4 * loop["se"], 0.1 * true_loop), (loop, true_loop)
        assert "spiral loop over rudder" in rep.narrative
        assert rep.steps[-1]["rms_deg"] < 0.1 * rep.steps[0]["rms_deg"]


@pytest.mark.parametrize("alpha", [0.05, 1.0])
def test_stable_norrbin_ship_is_not_called_course_unstable(alpha):
    for seed in (11, 12):
        rep = vessel_gaps(*synthetic_vessel("nonlinear_damping", alpha, seed))
        assert rep.effects[:1] == ("nonlinear_damping",)
        assert "course_instability" not in rep.effects


def test_parameter_at_a_bound_is_flagged_not_estimated(monkeypatch):
    # a Norrbin ship (alpha 0.3 s^2/deg^2) searched with an upper bound below the truth
    # (alpha r_max^2 <= 0.3, here alpha <= 0.165): alpha ends at the bound; it must be flagged in
    # the parameters JSON (se null) and the narrative, never printed as "value ± se"
    import seatrial.physics.gap_fit as gf

    monkeypatch.setattr(gf, "ALPHA_R2_BOUNDS", (-0.3, 0.3))
    rep = vessel_gaps(*synthetic_vessel("nonlinear_damping", 0.3, 3))
    step = next(s for s in rep.steps[1:] if s["effect"] == "nonlinear_damping")
    a = step["params"]["alpha_s2_deg2"]
    assert a["at_bound"] == "upper" and a["se"] is None
    row = next(r for r in rep.rows if r["trial_id"] == "" and r["effect"] == "nonlinear_damping")
    assert json.loads(row["parameters"])["alpha_s2_deg2"]["at_bound"] == "upper"
    line = next(ln for ln in rep.narrative.splitlines() if "(nonlinear_damping)" in ln)
    assert "at the upper bound of the search, not identified" in line
    assert "alpha_s2_deg2 = " in line
    assert " ± " not in line.split("alpha_s2_deg2 = ")[1].split("[")[0]
    assert "strength is not identified" in line


@pytest.mark.marin
def test_marin_norrbin_alpha_is_at_its_bound_and_stability_undecided():
    # MARIN KVLCC2: the Norrbin fit runs along the pure-cubic ridge to alpha's upper bound
    # 50 / r_max^2 (docs/model_gaps.md); the course-unstable branch fits alike (n1 -> 0 from
    # either side): both said, no "±" for alpha
    rep = vessel_gaps(_KVLCC2(), _marin_trials())
    p = rep.steps[1]["params"]
    assert rep.effects[0] == "nonlinear_damping"
    assert p["alpha_s2_deg2"]["at_bound"] == "upper" and p["alpha_s2_deg2"]["se"] is None
    line = rep.narrative.splitlines()[[i for i, ln in enumerate(rep.narrative.splitlines())
                                       if ln.startswith("Step 1")][0]]
    assert "at the upper bound of the search, not identified" in line
    assert "sign of the linear yaw damping is not identified" in line and "marginal" in line


# Two effects at once (issue #12 item 8) at twice the single-effect thresholds of
# docs/model_gaps.md; bench/bench_gaps.py: 10/10 seeds for every pair; here one seed each.
@pytest.mark.parametrize("pair, mags", [
    (("neutral_rudder", "nonlinear_damping"), (0.2, 0.04)),
    (("dead_time", "speed_loss"), (0.2, 0.1)),
    (("second_order", "wave_yaw"), (8.0, 0.1)),
    (("course_instability", "neutral_rudder"), (0.2, 0.2)),
])
def test_two_hidden_effects_are_both_named(pair, mags):
    from seatrial.sim.gap_cases import PAIRS

    assert (pair, mags) in PAIRS
    rep = vessel_gaps(*synthetic_vessel(pair, mags, 3001))
    assert set(pair) <= set(rep.effects[:3]), rep.effects


# ----------------------------------------------------------------------------- fit core (issue #14 speed)


def _fit_problem(effects, seed=21, n_trials=3):
    """A Problem on prepared trials of unequal length (the last one cut short)."""
    from seatrial.gaps.prepare import prepare_trial
    from seatrial.physics import gap_model as gm

    _, trials = synthetic_vessel("nonlinear_damping", 0.1, seed, runs=((10.0, 1), (20.0, -1), (20.0, 1))[:n_trials])
    tid, fr, det = trials[-1]
    trials[-1] = (tid, fr.iloc[: len(fr) * 2 // 3].reset_index(drop=True), det)
    prepared = [prepare_trial(t, f, d, 1.0) for t, f, d in trials]
    return gm.Problem(gm.Spec(tuple(effects)), prepared, 1.0), prepared


@pytest.mark.parametrize("effects", [("neutral_rudder", "wave_yaw"), ("heading_drift", "wave_yaw")])
def test_batched_projection_equals_least_squares_per_trial(effects):
    # reference: numpy's lstsq on the joint design of all trials (per trial its own columns
    # [r0 response, offset, drift or sin, cos], the shared delta_r column across trials): variable
    # projection = the joint linear least squares for fixed nonlinear parameters. (Drift and
    # delta_r together are collinear with a free r0: the twins of docs/model_gaps.md.)
    prob, prepared = _fit_problem(effects)
    assert len({tr.n for tr in prepared}) > 1
    th = np.array([0.09, 22.0, 9.0])  # K, T, wave period
    f, gcol, qcol = prob.simulate([th])[0]
    res = prob.solve(th, (f, gcol, qcol))
    n = [tr.n for tr in prepared]
    w = 2 * np.pi / th[2]
    blocks, z = [], []
    for i, tr in enumerate(prepared):
        q = qcol[:n[i]] if qcol.ndim == 1 else qcol[i, :n[i]]
        cols = [q, np.ones(n[i])] + ([tr.t / 60] if "heading_drift" in effects else [])
        blocks.append(np.column_stack(cols + [np.sin(w * tr.t), np.cos(w * tr.t)]))
        z.append(tr.heading - f[i, :n[i]])
    p = blocks[0].shape[1]
    shared = gcol is not None
    A = np.zeros((sum(n), p * len(n) + shared))
    o = 0
    for i, B in enumerate(blocks):
        A[o:o + n[i], p * i:p * i + p] = B
        if shared:
            A[o:o + n[i], -1] = gcol[:n[i]] if gcol.ndim == 1 else gcol[i, :n[i]]
        o += n[i]
    coef, *_ = np.linalg.lstsq(A, np.concatenate(z), rcond=None)
    if shared:
        np.testing.assert_allclose(res["dr"], coef[-1], rtol=1e-7)
    np.testing.assert_allclose(np.concatenate(res["resid"]), np.concatenate(z) - A @ coef, atol=1e-7)
    for i in range(len(n)):
        np.testing.assert_allclose(res["coef"][i], coef[p * i:p * i + p], rtol=1e-6, atol=1e-9)
        assert res["B"][i].shape == (n[i], p)


def test_integrator_fit_reuses_the_residual_batch_for_its_jacobian(monkeypatch):
    # the Norrbin fit simulates the finite-difference copies with the residual and hands that
    # Jacobian to least_squares: bit-identical to a fresh forward-difference Jacobian, and one
    # integrator call per accepted step fewer (before: residual and jac integrated separately)
    from seatrial.physics import gap_fit as gf

    prob, prepared = _fit_problem(("nonlinear_damping",))
    th = np.array([0.1, 20.0, 0.05] + [0.0] * len(prepared))
    lo, hi, sc = gf.search_bounds(prob.tnames, {"K": 0.1, "T": 20.0, "rmax": 1.0, "L_over_U": 15.0}, 1.0)
    fresh = gap_model.Problem(prob.spec, prepared, 1.0)
    J_ref, f_ref = fresh.jac(th, lo, hi, sc, with_f0=True)
    prob.jac_bounds = (lo, hi, sc)
    calls = []
    real = cells.etd_cells
    monkeypatch.setattr(cells, "etd_cells", lambda *a, **k: calls.append(1) or real(*a, **k))
    f = prob.residual(th)
    J = prob.jac(th, lo, hi, sc)
    assert np.array_equal(f, f_ref) and np.array_equal(J, J_ref)
    assert len(calls) == 1  # one batch for the residual and its Jacobian


def _speed_context(drop: float, tries: list[tuple[float, float, float]]) -> dict:
    """The base row's speed context (seatrial.gaps.rows.vessel_context) of one 20 deg trial whose
    speed drops by ``drop`` and the speed-loss candidate's (dBIC, whitened reduction, exponent) per step."""
    return {"speed": {"by_rudder_deg": {"20": {"drop": [drop, drop]}}}, "speed_varies": True,
            "speed_loss": [{"step": i + 1, "d_bic": d, "reduction": r, "exponent": p}
                           for i, (d, r, p) in enumerate(tries)], "not_named": []}


def test_speed_loss_verdict_names_the_test_each_step_failed():
    """A step that removed 7.7 % of the residual (above the 5 % floor) but with ΔBIC +1.0 failed the
    BIC test, not the floor (kvlcc2 MMG 1:45.7, before: 'removes at most 7.7 % ... below the 5 % floor')."""
    from seatrial.gaps.narrative import speed_loss_verdict

    # the verdict reads the base row's context (issue #22 item 6: the text from the table's numbers)
    ctx = _speed_context(0.27, [(3.2, 0.0, 0.17), (1.0, 0.077, 0.17), (-40.0, 0.02, 0.17)])
    text = speed_loss_verdict(ctx, effects=[])
    step1, step2, step3 = text.split("; at step ")
    assert "ΔBIC not below -10 and under the 5 % floor" in step1
    assert "7.7 %" in step2 and "(ΔBIC not below -10)" in step2 and "floor" not in step2
    assert "(under the 5 % floor)" in step3 and "ΔBIC not below" not in step3
    assert "below the 5 % floor" not in text


def test_speed_loss_verdict_when_another_effect_fitted_better():
    """Speed loss passing both tests but beaten by another candidate is not 'does not explain the gap'
    (MMG KVLCC2 1:45.7 at full scale: step 2 ΔBIC -244.8, 7.5 %, second order named instead)."""
    from seatrial.gaps.narrative import speed_loss_verdict

    ctx = _speed_context(0.33, [(-38.2, 0.02, 0.21), (-244.8, 0.075, 0.21)])
    text = speed_loss_verdict(ctx, effects=["heading_drift", "second_order"])
    assert "(another effect fitted better)" in text and "passed both tests at step 2" in text
    assert "does not explain the gap" not in text


def test_drift_after_neutral_rudder_is_identified_as_the_difference_between_trials(monkeypatch):
    # forward model (seatrial.sim.gap_cases, 2 trials with hidden drifts of the same sign):
    # delta_r is named first (one shared ramp explains two same-sign drifts), the drifts at step
    # 2. With a free r0 the delta_r column lies in the span of each trial's (r0, offset, drift)
    # columns (docs/model_gaps.md, the twins): only the drifts' differences are identified, and
    # the fit reports those (delta_r keeps the common ramp). Before, the ratio of two round-offs
    # gave drifts of -2.8e9 deg/min in the narrative.
    from seatrial.sim import gap_cases as gc

    hidden = []
    real = gc.plants.make_plant
    monkeypatch.setattr(gc.plants, "make_plant", lambda e, K, T, **kw: hidden.append(kw) or real(e, K, T, **kw))
    rep = vessel_gaps(*synthetic_vessel("heading_drift", 2.0, 2000))
    assert rep.effects == ("neutral_rudder", "heading_drift")
    fitted = np.array([d["drift_deg_min"]["value"] for d in rep.steps[2]["params"]["per_trial"].values()])
    truth = np.array([kw["drift_deg_min"] for kw in hidden])
    assert np.sign(truth[0]) == np.sign(truth[1])  # the case: one ramp explains both
    assert fitted.sum() == pytest.approx(0.0, abs=1e-6)  # the common ramp is delta_r's
    # deg/min; heading noise 0.05 deg on 2 records of ~250 s
    assert fitted[0] - fitted[1] == pytest.approx(truth[0] - truth[1], abs=0.05)
    assert "e+0" not in rep.narrative.split("Step 2:")[1].split("\n")[0]


@pytest.mark.parametrize("effects", [("neutral_rudder", "dead_time"), ("heading_drift", "second_order")])
def test_linear_core_jacobian_moves_k_without_simulating(effects, monkeypatch):
    # the linear core is linear in K (forced heading and delta_r column proportional to K, the
    # r0 column independent of it): least_squares' forward-difference copy of K comes from the
    # projected forced heading kept with the residual. Reference: scipy's own forward
    # differences, every copy simulated (a fresh Problem without the workers map).
    from scipy.optimize._numdiff import approx_derivative


    prob, prepared = _fit_problem(effects)
    x0 = {"K": 0.09, "T": 22.0, "tau_s": 0.3, "T2_s": 3.0, "T3_s": 1.0}
    th = np.array([x0[nm] for nm in prob.tnames])
    ref = gap_model.Problem(prob.spec, prepared, 1.0)
    J_ref = approx_derivative(ref.residual, th, method="2-point", f0=ref.residual(th))
    f0 = prob.residual(th)
    calls = []
    real = prob.simulate
    monkeypatch.setattr(prob, "simulate", lambda thetas: calls.append(len(thetas)) or real(thetas))
    J = approx_derivative(prob.residual, th, method="2-point", f0=f0, workers=prob.fd_map)
    assert len(calls) == th.size - 1  # every copy but K's simulated
    np.testing.assert_array_equal(J[:, 1:], J_ref[:, 1:])
    # K: the exact derivative of a linear function against its forward difference (round-off of
    # a step of 1.5e-8)
    np.testing.assert_allclose(J[:, 0], J_ref[:, 0], rtol=0, atol=1e-5 * np.abs(J_ref[:, 0]).max())


@pytest.mark.parametrize("effect, magnitude, seed",
                         [("speed_loss", 0.2, 11), (("nonlinear_damping", "second_order"), (0.3, 4.0), 3)])
def test_compiled_cores_leave_every_row_and_the_narrative_unchanged(effect, magnitude, seed, monkeypatch):
    """The workflow on the compiled cell cores (seatrial.physics._cells_fast, issue #14 item 1) and on
    the NumPy ones (the code before them; SEATRIAL_CELLS_NUMPY=1): the same rows, bit for bit, and the
    same narrative. The vessels try every core (first and second order, dead time, the speed-scaled
    and the cubic integrators)."""
    from seatrial.physics import cells

    if cells.compiled_kernels() is None:
        pytest.fail(f"numba is a core dependency; the compiled cell cores are missing: {cells.COMPILED_ERROR}")
    vessel, trials = synthetic_vessel(effect, magnitude, seed)
    fast = vessel_gaps(vessel, trials)
    monkeypatch.setattr(cells, "_FAST", False)
    slow = vessel_gaps(vessel, trials)
    assert fast.effects == slow.effects and fast.effects
    assert fast.narrative == slow.narrative
    assert len(fast.rows) == len(slow.rows)
    for a, b in zip(fast.rows, slow.rows):
        assert a.keys() == b.keys()
        for k in a:
            assert (a[k] == b[k]) or (a[k] != a[k] and b[k] != b[k]), (k, a[k], b[k])
    for tid in fast.simulations:
        for kind in fast.simulations[tid]:
            assert np.array_equal(fast.simulations[tid][kind], slow.simulations[tid][kind])
