"""The MMG 3-DOF KVLCC2 model (seatrial.physics.mmg, seatrial.sim.mmg_trials) against measured
free-running tests and physics, not against itself.

References:
* MARIN free-running KVLCC2 zigzags (SIMMAN 2008, 1:45.7, values at full scale):
  ../shared/data/kvlcc2_marin/ (README.md). Overshoots computed here from the files with
  :func:`overshoots`, which reproduces the README's table (test_overshoot_helper_reproduces_marin_readme).
* MARIN free-running 35 deg turning circle, same campaign: file MARIN_FREE_KVLCC2_tc_35_m.dat of
  the public repository martinlarsalbert/System-identification-of-Vessel-Manoeuvring-Models
  (data/01_raw/kvlcc2/), read by hand (not copied here): rudder execute at t = 3.8 s
  (x0 = 30 m); heading change 90 deg at t = 169 s, x0 = 996 m; heading change 180 deg at
  t = 348 s, y0 = -985 m. So advance 966 m = 3.02 L, tactical diameter 985 m = 3.08 L
  (a turn to port in our sign); speed in the steady turn about 3.3 m/s of 7.93 m/s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import marin_frame

from seatrial.physics import mmg, units
from seatrial.sim import mmg_trials

needs_marin = pytest.mark.marin  # skipped with the reason when the data is absent (tests/data_paths.py)
U0 = mmg.DESIGN_SPEED_KN * units.KNOT
L = mmg.KVLCC2.L
# MARIN 35 deg turning circle (module docstring): advance, tactical diameter [m]
MARIN_TURNING = {"advance_m": 966.0, "tactical_diameter_m": 985.0}


def overshoots(t, heading_deg, rudder_deg, n: int = 2) -> list[float]:
    """First n overshoot angles [deg] of a zigzag, from the data only: psi0 and the rudder
    bias are the means over the samples before the first execute (|delta - delta0| > 1 deg);
    after each rudder reversal (the rudder crossing the bias), the largest heading deviation
    on the side the previous rudder turned to, minus the trigger (= the nominal rudder)."""
    t, psi, d = map(np.asarray, (t, heading_deg, rudder_deg))
    k0 = int(np.nonzero(np.abs(d - d[0]) > 1.0)[0][0])
    bias, psi0 = d[:k0].mean(), psi[:k0].mean()
    amp = np.abs(d - bias).max()
    trig = 10.0 if amp < 15 else 20.0
    s = np.sign(d - bias)
    s[:k0] = 0
    rev = [i for i in range(k0 + 1, d.size) if s[i] != 0 and s[i] != s[i - 1] and s[i - 1] != 0]
    # reversals are clean sign changes of the rudder; drop repeats within 5 s (noise at zero)
    clean = []
    for i in rev:
        if not clean or t[i] - t[clean[-1]] > 5.0:
            clean.append(i)
    out = []
    for a, b in zip(clean, clean[1:] + [d.size]):
        side = -s[a]  # the previous rudder's side
        out.append(float(np.max(side * (psi[a:b] - psi0))) - trig)
        if len(out) == n:
            break
    return out


def marin(name: str):
    """(t [s], heading [deg], rudder [deg]) of a MARIN run, through ingest_file and its format
    file (tests/helpers.py marin_frame: time from the 0.1353 s interval, rudder in our sign)."""
    f = marin_frame(name)
    return f["t"].to_numpy(), f["heading_deg"].to_numpy(), f["rudder_deg"].to_numpy()


# ---------------------------------------------------------------- the force model's signs


def test_positive_rudder_turns_to_starboard():
    # docs/conventions.md §2: rudder + = bow to starboard = heading increases; r = dpsi/dt
    n = mmg.propeller_revolution(mmg.KVLCC2, U0)
    _, dv, dr = mmg.accelerations(mmg.KVLCC2, U0, 0.0, 0.0, math.radians(10.0), n)
    assert dr > 0 and dv < 0  # yaw to starboard, stern pushed to port (Y_R < 0)
    run = mmg_trials.mmg_zigzag_run(10.0, 10.0, +1, duration_s=60.0)
    assert run.psi[-1] > 0 and run.r[-1] > 0


def test_straight_run_at_zero_rudder_keeps_heading_and_speed():
    n = mmg.propeller_revolution(mmg.KVLCC2, U0)
    du, dv, dr = mmg.accelerations(mmg.KVLCC2, U0, 0.0, 0.0, 0.0, n)
    assert abs(du) < 1e-12 and dv == 0.0 and dr == 0.0
    run = mmg.simulate(mmg.KVLCC2, u0=U0, duration_s=600.0, dt_out=1.0, controller=lambda t, p, c: 0.0,
                       rudder_rate_rad_s=math.radians(2.32), psi0=math.radians(30.0))
    assert np.allclose(np.degrees(run.psi), 30.0, atol=1e-9)
    assert np.allclose(run.speed, U0, rtol=1e-9)
    # and it goes where it heads: 600 s at U0 along 030
    assert math.hypot(run.x[-1], run.y[-1]) == pytest.approx(U0 * 600.0, rel=1e-9)
    assert math.degrees(math.atan2(run.y[-1], run.x[-1])) == pytest.approx(30.0, abs=1e-9)


def test_propeller_revolution_balances_the_surge_force():
    for u0 in (3.0, U0, 9.0):
        n = mmg.propeller_revolution(mmg.KVLCC2, u0)
        XH = mmg.hull_forces(mmg.KVLCC2, u0, 0.0, 0.0)[0]
        assert XH + mmg.propeller_force(mmg.KVLCC2, u0, 0.0, 0.0, n) == pytest.approx(0.0, abs=1e-6 * abs(XH))
    # MARIN's model ran at 91.7 rpm full scale (tc_35 file, column rev); the MMG balance gives
    # about 105 rpm with Y&Y's model-scale R'_0 and w_P0: same order, not tuned
    assert 80.0 < mmg.propeller_revolution(mmg.KVLCC2, U0) * 60.0 < 120.0


def test_forces_vectorise_like_the_scalar_path():
    rng = np.random.default_rng(1)
    u = rng.uniform(4, 8, 50); v = rng.uniform(-1, 1, 50); r = rng.uniform(-0.01, 0.01, 50)
    d = rng.uniform(-0.6, 0.6, 50)
    n = mmg.propeller_revolution(mmg.KVLCC2, U0)
    arr = np.array(mmg.accelerations(mmg.KVLCC2, u, v, r, d, n))
    one = np.array([mmg.accelerations(mmg.KVLCC2, float(a), float(b), float(c), float(e), n)
                    for a, b, c, e in zip(u, v, r, d)]).T
    assert np.allclose(arr, one, rtol=1e-12, atol=0)


# ---------------------------------------------------------------- against measured tests


@needs_marin
@pytest.mark.parametrize("name, expected", [("10", (9.4, 15.1)), ("-10", (8.1, 22.0)),
                                            ("20", (15.6, 12.8)), ("-20", (12.7, 15.9))])
def test_overshoot_helper_reproduces_marin_readme(name, expected):
    # ../shared/data/kvlcc2_marin/README.md, table "Figures a careful analysis should come close to"
    assert overshoots(*marin(name)) == pytest.approx(expected, abs=0.15)


@needs_marin
@pytest.mark.parametrize("name, side", [("20", -1), ("-20", +1)])
def test_20_20_overshoots_match_marin(name, side):
    # MARIN zz_20 starts with a positive MARIN rudder = port in our sign. The MMG model
    # (Y&Y coefficients, no tuning) gives 13.9/11.8 (port) and 10.6/15.9 (starboard).
    run = mmg_trials.mmg_zigzag_run(20.0, 20.0, side)
    sim = overshoots(run.t, np.degrees(run.psi), np.degrees(run.delta))
    meas = overshoots(*marin(name))
    assert sim == pytest.approx(meas, abs=2.5), (sim, meas)


@needs_marin
@pytest.mark.parametrize("name, side", [("10", -1), ("-10", +1)])
def test_10_10_first_overshoot_close_to_marin(name, side):
    # first overshoot: MMG 7.2 (port) / 5.0 (starboard) vs MARIN 9.4 / 8.1: within 3.5 deg.
    # The MARIN runs hold a -0.8 deg neutral rudder (README) which the MMG ship does not need.
    run = mmg_trials.mmg_zigzag_run(10.0, 10.0, side)
    sim = overshoots(run.t, np.degrees(run.psi), np.degrees(run.delta), n=1)
    meas = overshoots(*marin(name), n=1)
    assert sim == pytest.approx(meas, abs=3.5), (sim, meas)


@needs_marin
@pytest.mark.xfail(strict=True, reason="known model gap, docs/mmg.md: the MMG-standard KVLCC2 gives a 10/10 "
                   "second overshoot of 9.0 (port) / 14.0 (starboard) deg, MARIN measured 15.1 / 22.0")
@pytest.mark.parametrize("name, side", [("10", -1), ("-10", +1)])
def test_10_10_second_overshoot_matches_marin(name, side):
    run = mmg_trials.mmg_zigzag_run(10.0, 10.0, side)
    sim = overshoots(run.t, np.degrees(run.psi), np.degrees(run.delta))[1]
    meas = overshoots(*marin(name))[1]
    assert sim == pytest.approx(meas, abs=2.5)


@pytest.mark.parametrize("side", [+1, -1])
def test_35_deg_turning_circle_matches_marin(side):
    # MARIN 35 deg turn (module docstring): advance 3.02 L, tactical diameter 3.08 L.
    # MMG: 3.08 / 3.11 L (starboard), 3.09 / 3.10 L (port): within 5 %.
    ti = mmg.turning_indices(mmg_trials.mmg_turning_run(35.0, side, duration_s=800.0))
    for key, meas in MARIN_TURNING.items():
        assert ti[key] == pytest.approx(meas, rel=0.05), (key, ti[key], meas)
    # the speed falls to about 40 % in the steady turn (MARIN: 3.3 of 7.93 m/s = 42 %)
    assert 0.3 < ti["speed_ratio"] < 0.5


# ---------------------------------------------------------------- physics


def test_small_rudder_turns_more_easily_to_port_like_the_marin_ship():
    # MARIN's KVLCC2 needs a starboard rudder of about 0.8 deg (our sign) to go straight
    # (data README), i.e. it turns to port by itself. The MMG ship goes straight at zero rudder,
    # but its flow straightening is weaker for a port turn (gamma_R 0.395 for beta_R < 0 vs
    # 0.640): at +-0.5 deg rudder the steady port yaw rate is about 3 times the starboard one
    # (measured -0.21 vs +0.07 deg/s); linearised, the straight run is unstable to port
    # (eigenvalue +0.0020 1/s) and stable to starboard (-0.0014 1/s).
    steady = {}
    for d in (0.5, -0.5):
        run = mmg.simulate(mmg.KVLCC2, u0=U0, duration_s=3000.0, dt_out=5.0,
                           controller=lambda t, p, c, d=d: math.radians(d), rudder_rate_rad_s=math.radians(2.32))
        steady[d] = math.degrees(run.r[-1])
    assert steady[0.5] > 0 > steady[-0.5] and -steady[-0.5] > 2.0 * steady[0.5], steady


def test_speed_drops_in_the_20_20_zigzag():
    # issue #12: a 25-37 % speed drop during the zigzags; MMG 20/20: minimum 0.68-0.69 U0
    for side in (1, -1):
        run = mmg_trials.mmg_zigzag_run(20.0, 20.0, side)
        drop = 1.0 - run.speed.min() / U0
        assert 0.25 <= drop <= 0.37, drop
    run = mmg_trials.mmg_zigzag_run(10.0, 10.0, 1)
    assert 0.08 < 1.0 - run.speed.min() / U0 < 0.25  # less at 10/10


def test_port_and_starboard_mirror_up_to_the_hull_asymmetry():
    # The MMG model's only asymmetries are gamma_R and C2 (sign of beta_R, beta_P; Y&Y Table 3).
    # With them made symmetric, a port zigzag is the exact mirror of the starboard one.
    sym = mmg.KVLCC2.__class__(**{**mmg.KVLCC2.__dict__, "gamma_R_pos": 0.5, "gamma_R_neg": 0.5,
                                  "C2_pos": 1.3, "C2_neg": 1.3})
    runs = []
    for side in (1, -1):
        ctrl = mmg.kempf_controller(math.radians(20), math.radians(20), side, 0.0, 10.0)
        runs.append(mmg.simulate(sym, u0=U0, duration_s=600.0, dt_out=0.5, controller=ctrl,
                                 rudder_rate_rad_s=math.radians(2.32)))
    a, b = runs
    assert np.allclose(a.psi, -b.psi, atol=1e-9) and np.allclose(a.y, -b.y, atol=1e-6)
    assert np.allclose(a.u, b.u, atol=1e-9)
    # the real coefficients are asymmetric like the measured ship: the 20/20 overshoots of the
    # two sides differ by up to 4.1 deg (MMG) where MARIN's differ by up to 3.1 deg (README)
    def ov(side):
        r = mmg_trials.mmg_zigzag_run(20.0, 20.0, side)
        return overshoots(r.t, np.degrees(r.psi), np.degrees(r.delta))
    s, p = ov(1), ov(-1)
    assert s != pytest.approx(p, abs=1.0) and s == pytest.approx(p, abs=4.5)


def test_rk4_converges_with_step():
    # the same 20/20 zigzag with the internal step h = 0.4, 0.2, 0.1 s (output 2.5 Hz) against
    # h = 0.01 s; triggers are located inside a step, so the error is not set by the step grid
    kw = dict(duration_s=400.0, rate_hz=2.5)
    ref = mmg_trials.mmg_zigzag_run(20.0, 20.0, 1, h_max=0.01, **kw)
    errs = [np.degrees(np.abs(mmg_trials.mmg_zigzag_run(20.0, 20.0, 1, h_max=h, **kw).psi - ref.psi)).max()
            for h in (0.4, 0.2, 0.1)]
    # measured 1.3e-4, 4.0e-5, 6.8e-6 deg: the default step (0.1 s at 10 Hz) is exact for any log
    assert errs[0] < 1e-3 and errs[1] < errs[0] / 2.5 and errs[2] < errs[1] / 2.5, errs


def test_kempf_rule_and_steering_gear():
    run = mmg_trials.mmg_zigzag_run(20.0, 10.0, -1, duration_s=900.0, rate_hz=10.0)
    dev = np.degrees(run.psi - run.psi[0])
    # every reversal is ordered at the instant the heading deviation passes the trigger
    for k, tt in enumerate(run.trigger_times_s):
        assert abs(np.interp(tt, run.t, dev)) == pytest.approx(10.0, abs=0.01)
        assert np.sign(np.interp(tt, run.t, dev)) == (-1 if k % 2 == 0 else 1)  # port first
    assert run.execute_times_s[0] == pytest.approx(30.0) and run.trigger_times_s.size >= 5
    # the gear: never faster than 2.32 deg/s (IMO), and it reaches the ordered 20 deg
    rate = np.abs(np.diff(np.degrees(run.delta))) / np.diff(run.t)
    assert rate.max() <= 2.32 + 1e-9 and rate.max() > 2.3
    assert np.degrees(run.delta).min() == pytest.approx(-20.0, abs=1e-9)
    assert np.degrees(run.delta).max() == pytest.approx(20.0, abs=1e-9)


def test_fused_scalar_rhs_equals_the_force_model():
    n = mmg.propeller_revolution(mmg.KVLCC2, U0)
    rhs = mmg.scalar_rhs(mmg.KVLCC2, n)
    rng = np.random.default_rng(2)
    for _ in range(50):
        u, v, r, d = rng.uniform(3, 8), rng.uniform(-1.5, 1.5), rng.uniform(-0.01, 0.01), rng.uniform(-0.6, 0.6)
        assert rhs(u, v, r, 0.3, d)[:3] == pytest.approx(mmg.accelerations(mmg.KVLCC2, u, v, r, d, n),
                                                         rel=1e-10, abs=1e-15)


def test_froude_scaled_model_repeats_the_ship():
    # all coefficients are nondimensional: the 1/45.7 model at U0/sqrt(45.7) is the ship with
    # time / sqrt(45.7) (the MARIN data are the model's, given at full scale)
    lam = 45.7
    ship = mmg_trials.mmg_zigzag_run(20.0, 20.0, 1, duration_s=600.0, rate_hz=2.0)
    model = mmg_trials.mmg_zigzag_run(20.0, 20.0, 1, duration_s=600.0 / math.sqrt(lam),
                                      rate_hz=2.0 * math.sqrt(lam), scale=lam)
    assert model.t.size == ship.t.size
    assert np.degrees(np.abs(model.psi - ship.psi)).max() < 0.05
    assert np.allclose(model.speed * math.sqrt(lam), ship.speed, rtol=1e-3)


# ---------------------------------------------------------------- logged trials, raw files


def test_canonical_frame_has_the_schema_and_logged_noise():
    from seatrial.common.columns import validate_frame

    fr = mmg_trials.mmg_zigzag(10.0, 10.0, -1, duration_s=300.0, rate_hz=10.0, seed=3)
    assert validate_frame(fr) == []
    assert np.all(np.diff(fr["t"]) > 0) and fr["t"].iloc[-1] == pytest.approx(300.0)
    clean = mmg_trials.mmg_zigzag(10.0, 10.0, -1, duration_s=300.0, rate_hz=10.0, noise=None)
    dev = fr["heading_deg"] - clean["heading_deg"]
    assert 0.03 < dev.std() < 0.08  # 0.05 deg gyro noise + 0.1 deg quantisation
    assert fr["rudder_deg"].min() < -9.5 and fr["yaw_rate_deg_s"].abs().max() > 0.1
    # same seed, same frame
    again = mmg_trials.mmg_zigzag(10.0, 10.0, -1, duration_s=300.0, rate_hz=10.0, seed=3)
    assert fr.equals(again)


def test_written_nmea_trial_is_ingested_back(tmp_path):
    from seatrial.ingest import ingest_file
    from seatrial.vessel import load_sidecar, load_vessel

    folder = tmp_path / "kvlcc2-mmg"
    path = mmg_trials.write_mmg_trial(folder, "zz20s", 20.0, 20.0, 1, duration_s=600.0, rate_hz=10.0, seed=5)
    vessel = load_vessel(folder / "vessel.toml")
    assert vessel.lpp_m == 320.0 and vessel.scale_ratio == 1.0
    res = ingest_file(path, vessel, load_sidecar(folder / "zz20s.toml"))
    fr = res.frame
    rec = mmg_trials.mmg_zigzag_record(20.0, 20.0, 1, duration_s=600.0, rate_hz=10.0, seed=5)
    assert len(fr) == rec.t.size and res.lines_bad == 0
    # heading equal to the written resolution (HDT 2 decimals of the 0.1 deg-quantised gyro)
    assert np.abs(fr["heading_deg"].to_numpy() - np.unwrap(rec.heading_deg, period=360.0)).max() <= 0.006
    assert np.abs(fr["rudder_deg"].to_numpy() - rec.rudder_deg).max() <= 0.051
    # and the speed loss is in the file: SOG at 1 Hz falls by a quarter or more
    sog = fr["sog_mps"].to_numpy()
    assert np.nanmin(sog) < 0.75 * np.nanmax(sog)
