"""Synthetic vessels for the model-gap workflow (seatrial.gaps), shared by the tests
(tests/gaps/test_gaps.py, tests/gaps/test_gaps_mmg.py) and the bench (bench/bench_gaps.py).

:func:`synthetic_vessel`: a 120 m test ship's closed-loop zigzags with one hidden effect (or a
pair, :data:`PAIRS`) of :mod:`seatrial.physics.effects` at a magnitude (:data:`MAGNITUDES`),
2 Hz, with heading noise and quantisation; :func:`archive_vessel`: first-order zigzags built
like sample_trials/ (:data:`ARCHIVE_SHIPS`) with seatrial.sim.simulate's sensor noise.
Trials come as vessel_gaps expects them: (trial_id, frame, :class:`StubDetection`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from seatrial.physics import plants
from seatrial.physics.zigzag import simulate_zigzag

# Test ship: a 120 m cargo ship at 8 m/s, K' = 1.5, T' = 1.33 (K = 0.1 1/s, T = 20 s)
L_M, U_MPS, K0, T0 = 120.0, 8.0, 0.1, 20.0
HEADING_NOISE_DEG = 0.05
QUANT_DEG = 0.1
DT_OUT = 0.5  # 2 Hz

#: magnitudes per effect, weak to strong, and the keyword that sets them in make_plant
MAGNITUDES: dict[str, tuple[str, tuple[float, ...]]] = {
    "neutral_rudder": ("delta_r_deg", (0.1, 0.25, 0.5, 1.0, 2.0)),
    "nonlinear_damping": ("alpha", (0.02, 0.05, 0.1, 0.3, 1.0)),
    "second_order": ("T2", (0.5, 1.0, 2.0, 4.0, 8.0)),
    "dead_time": ("tau_s", (0.1, 0.25, 0.5, 1.0, 2.0)),
    "speed_loss": ("k_u", (0.02, 0.05, 0.1, 0.2, 0.4)),
    "heading_drift": ("drift_deg_min", (0.1, 0.2, 0.3, 0.5, 1.0, 2.0)),
    "wave_yaw": ("amplitude_deg", (0.02, 0.05, 0.1, 0.2, 0.5)),
    # magnitude m: n1 = -m in T r' + n1 r + n3 r^3 = K delta with n3 = CI_N3 (issue #12: n1 -0.3 to -1)
    "course_instability": ("minus_n1", (0.1, 0.3, 0.5, 1.0)),
}
CI_N3 = 1.0  # [s^2/deg^2]: spiral loops +-0.06 (n1 -0.1) to +-3.85 deg (n1 -1) at K = 0.1 1/s

#: pairs of effects hidden together at twice their single-effect thresholds (docs/model_gaps.md)
PAIRS: tuple[tuple[tuple[str, str], tuple[float, float]], ...] = (
    (("neutral_rudder", "nonlinear_damping"), (0.2, 0.04)),
    (("dead_time", "speed_loss"), (0.2, 0.1)),
    (("second_order", "wave_yaw"), (8.0, 0.1)),
    (("course_instability", "neutral_rudder"), (0.2, 0.2)),
)


@dataclass(frozen=True)
class StubDetection:
    """The fields of seatrial.detect.Detection that vessel_gaps reads (tests and the bench use it)."""

    kind: str
    rudder_nominal_deg: float
    trigger_nominal_deg: float
    first_side: int
    periods: tuple = ()


@dataclass(frozen=True)
class _Vessel:
    id: str = "synthetic"
    lpp_m: float = L_M
    speed_mps: float = U_MPS


def _pair_plant(effects: tuple[str, ...], mags: tuple[float, ...], rng: np.random.Generator):
    """A plant with several effects at once (bench pairs): the dynamics core (Norrbin, course
    instability, speed loss, second order or linear) with delta_r, wrapped in a rudder delay
    and an output disturbance when those are hidden too."""
    kw = dict(zip(effects, mags))
    dr = kw.get("neutral_rudder", 0.0)
    inner: object  # any plant (seatrial.physics.zigzag: ``run``, ``initial_state``); wrapped below
    if "nonlinear_damping" in kw:
        inner = plants.NorrbinPlant(K0, T0, kw["nonlinear_damping"], dr)
    elif "course_instability" in kw:
        inner = plants.CourseUnstablePlant(K0, T0, -kw["course_instability"], CI_N3, dr)
    elif "speed_loss" in kw:
        inner = plants.SpeedLossPlant(K0, T0, U_MPS, k_u=kw["speed_loss"], T_u_s=40.0, delta_r_deg=dr)
    elif "second_order" in kw:
        inner = plants.SecondOrderPlant(K0, T0, kw["second_order"], 0.3 * kw["second_order"], dr)
    else:
        inner = plants.NeutralRudderPlant(K0, T0, dr)
    if "dead_time" in kw:
        inner = plants.DelayedInputPlant(inner, kw["dead_time"])
    if "heading_drift" in kw or "wave_yaw" in kw:
        drift = 0.0
        if "heading_drift" in kw:
            drift = (1.0 if rng.random() < 0.5 else -1.0) * kw["heading_drift"] * rng.uniform(0.5, 1.5)
        amp, ph = 0.0, 0.0
        if "wave_yaw" in kw:
            amp, ph = kw["wave_yaw"] * rng.uniform(0.7, 1.3), rng.uniform(0, 360)
        inner = plants.DisturbedPlant(inner, drift, amp, 9.0, ph)
    return inner


def _plant(effect, magnitude, rng: np.random.Generator, trial: int):
    if isinstance(effect, tuple):
        return _pair_plant(effect, magnitude, rng)
    if effect is None:
        return plants.make_plant(None, K0, T0)
    if effect == "second_order":
        # T1 + T2 - T3 kept near T0 so that the base model stays a fair first-order fit
        return plants.make_plant(effect, K0, T0, T2=magnitude, T3=0.3 * magnitude)
    if effect == "speed_loss":
        return plants.make_plant(effect, K0, T0, U0_mps=U_MPS, k_u=magnitude, T_u_s=40.0)
    if effect == "course_instability":
        return plants.make_plant(effect, K0, T0, n1=-magnitude, n3=CI_N3)
    if effect == "heading_drift":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return plants.make_plant(effect, K0, T0, drift_deg_min=sign * magnitude * rng.uniform(0.5, 1.5))
    if effect == "wave_yaw":
        return plants.make_plant(effect, K0, T0, amplitude_deg=magnitude * rng.uniform(0.7, 1.3),
                             period_s=9.0, phase_deg=rng.uniform(0, 360))
    key = MAGNITUDES[effect][0]
    return plants.make_plant(effect, K0, T0, **{key: magnitude})


def synthetic_vessel(effect: str | None, magnitude: float, seed: int,
                     runs=((10.0, 1), (20.0, -1)), n_executes: int = 5):
    """(vessel, trials) of simulated zigzags with a hidden ``effect``; trials as
    vessel_gaps expects them: (trial_id, frame, detection). Noise: heading white
    0.05 deg then quantised to 0.1 deg; 2 Hz; helmsman delay 0-1 s; speed logged
    (constant 8 m/s + 0.02 m/s noise unless the effect is speed loss)."""
    rng = np.random.default_rng(seed)
    trials = []
    for j, (amp, side) in enumerate(runs):
        plant = _plant(effect, magnitude, rng, j)
        z = simulate_zigzag(plant, amp, first_side=side, n_executes=n_executes, dt_out=DT_OUT,
                            dt=0.05, approach_s=20.0, helmsman_delay_s=rng.uniform(0.0, 1.0),
                            psi0_deg=rng.uniform(0, 360), max_half_cycle_s=400.0)
        psi = z.heading_deg + rng.normal(0, HEADING_NOISE_DEG, z.t.size)
        psi = np.round(psi / QUANT_DEG) * QUANT_DEG
        if effect == "speed_loss" or (isinstance(effect, tuple) and "speed_loss" in effect):
            speed = plant.speed_trace(z.t, z.yaw_rate_deg_s)
        else:
            speed = np.full(z.t.size, U_MPS)
        speed = speed + rng.normal(0, 0.02, z.t.size)
        frame = pd.DataFrame({"t": z.t, "heading_deg": psi, "rudder_deg": np.round(z.rudder_deg, 1),
                              "yaw_rate_deg_s": z.yaw_rate_deg_s + rng.normal(0, 0.01, z.t.size),
                              "speed_mps": speed})
        trials.append((f"s{seed}_{j}_{amp:g}{'p' if side < 0 else 's'}", frame,
                       StubDetection("zigzag", amp, amp, side)))
    return _Vessel(), trials


# sample-archive ships (sample_trials/README.md): (K [1/s], T [s], speed [m/s])
ARCHIVE_SHIPS = {"cargo-a": (0.10227, 43.02, 7.670), "tanker-b": (0.05533, 97.60, 8.483),
                 "tanker-c": (0.03669, 165.73, 8.025), "container-d": (0.11235, 37.03, 10.803)}


def archive_vessel(K: float, T: float, delta_r: float, seed: int, *, speed_mps: float = 8.0,
                   rate_hz: float = 2.0, n_trials: int = 4, n_executes: int = 9,
                   duration_s: float | None = None, lpp_m: float = 150.0):
    """(vessel, trials) built like sample_trials/: closed-loop first-order zigzags of
    :func:`seatrial.sim.simulate.simulate_zigzag_record` with delta_r, 10/10 and 20/20 on
    both first sides (cycled for more trials), helmsman delay 0.5-3 s, the archive's
    sensor noise; canonical frames as ingest writes them."""
    from seatrial.physics.zigzag import LinearNomoto
    from seatrial.sim.simulate import simulate_zigzag_record

    rng = np.random.default_rng(seed)
    plant = LinearNomoto(K, T, delta_r)
    runs = [(10.0, 1), (10.0, -1), (20.0, 1), (20.0, -1)]
    trials = []
    for j in range(n_trials):
        d, side = runs[j % 4]
        rec = simulate_zigzag_record(plant, d, d, first_side=side, rate_hz=rate_hz, rng=rng,
                                     n_executes=n_executes, duration_s=duration_s,
                                     helmsman_delay_s=(0.5, 3.0), speed_mps=speed_mps)
        frame = pd.DataFrame({"t": rec.t, "heading_deg": np.unwrap(rec.heading_deg, period=360.0),
                              "rudder_deg": rec.rudder_deg, "yaw_rate_deg_s": rec.rot_deg_min / 60.0,
                              "speed_mps": rec.speed_kn * 0.5144})
        trials.append((f"a{seed}_{j}_{d:g}{'s' if side > 0 else 'p'}", frame, StubDetection("zigzag", d, d, side)))
    return _Vessel("archive", lpp_m, speed_mps), trials


@dataclass(frozen=True)
class _WindVessel(_Vessel):
    """The test ship with the particulars of its windage estimate (seatrial.physics.wind.windage_of)."""

    id: str = "windy"
    hull_form: str = "cargo"
    beam_m: float = 18.0
    draught_m: float = 7.0
    block_coefficient: float = 0.7
    rudder_area_m2: float = 20.0
    scale_ratio: float = 1.0


def wind_vessel(gain_deg: float, seed: int, wind_speed_mps: float = 15.0,
                runs=((10.0, 1), (10.0, -1), (20.0, 1), (20.0, -1)), log_wind: bool = True):
    """(vessel, trials) of the test ship in a steady true wind of ``wind_speed_mps`` from abeam of
    its approach course (port or starboard, 60-120 deg off the bow, by seed), whose yaw moment acts
    as the rudder offset ``gain_deg`` * q (seatrial.physics.plants.WindPlant); the apparent wind is
    logged (speed 0.1 m/s, angle 1 deg noise) unless ``log_wind`` is False. Noise as
    :func:`synthetic_vessel`."""
    from seatrial.physics.plants import WindPlant, apparent_wind
    from seatrial.physics.wind import windage_of

    rng = np.random.default_rng(seed)
    vessel = _WindVessel()
    windage = windage_of(vessel)
    trials = []
    for j, (amp, side) in enumerate(runs):
        psi0 = rng.uniform(0, 360)
        wind_from = (psi0 + rng.choice([-1.0, 1.0]) * rng.uniform(60.0, 120.0)) % 360.0
        plant = WindPlant(K0, T0, gain_deg, windage, wind_speed_mps, wind_from, U_MPS)
        z = simulate_zigzag(plant, amp, first_side=side, n_executes=5, dt_out=DT_OUT, dt=0.05, approach_s=20.0,
                            helmsman_delay_s=rng.uniform(0.0, 1.0), psi0_deg=psi0, max_half_cycle_s=400.0)
        psi = z.heading_deg + rng.normal(0, HEADING_NOISE_DEG, z.t.size)
        cols = {"t": z.t, "heading_deg": np.round(psi / QUANT_DEG) * QUANT_DEG, "rudder_deg": np.round(z.rudder_deg, 1),
                "yaw_rate_deg_s": z.yaw_rate_deg_s + rng.normal(0, 0.01, z.t.size),
                "speed_mps": U_MPS + rng.normal(0, 0.02, z.t.size)}
        if log_wind:
            v, g = apparent_wind(z.heading_deg, wind_speed_mps, wind_from, U_MPS)
            cols["wind_rel_speed_mps"] = v + rng.normal(0, 0.1, z.t.size)
            cols["wind_rel_angle_deg"] = (g + rng.normal(0, 1.0, z.t.size) + 180.0) % 360.0 - 180.0
        trials.append((f"w{seed}_{j}_{amp:g}{'p' if side < 0 else 's'}", pd.DataFrame(cols),
                       StubDetection("zigzag", amp, amp, side)))
    return vessel, trials
