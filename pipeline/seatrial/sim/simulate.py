"""Forward model of sea-trial records and writers of the raw formats.

Two layers (ARCHITECTURE.md):

* pure simulation: :func:`simulate_zigzag_record` (closed-loop Kempf zigzag
  from :func:`seatrial.physics.zigzag.simulate_zigzag`) and
  :func:`simulate_course_keeping_record` (PD autopilot in a yaw disturbance)
  return a frozen :class:`TrialRecord`: what the ship's loggers would have
  recorded (sensor noise, quantisation, compass heading wrapped to 0..360,
  ROT in deg/min, speed, dead-reckoned position) plus the truth.
  Randomness only through the ``rng`` argument (``np.random.default_rng``).
* writers, one per raw format of ARCHITECTURE.md "Raw formats":
  :mod:`seatrial.sim.rawwriters`.

:func:`simulate_fleet` writes a whole synthetic archive from one seed.

Conventions (docs/conventions.md §2): degrees, seconds; rudder positive = bow to
starboard (NMEA RSA uses the same sign); ROT negative = bow to port.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Sequence

import numpy as np

from seatrial.physics import plants
from seatrial.physics.hasegawa import default_pd_gains
from seatrial.physics.imo import STEERING_RATE_DEG_S
from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto, simulate_zigzag
from seatrial.sim.rawwriters import WRITERS, write_sidecar, write_vessel_toml
from seatrial.sim.schedules import course_change_schedule, fouled_indices

__all__ = ["ALL_EFFECTS", "DEFAULT_START", "EARTH_RADIUS_M", "FLEET_EFFECTS", "G_FLEET", "HULLS", "TrialRecord",
           "ZIGZAG_ANGLES", "fleet_plant", "sensor_readings", "simulate_course_keeping_record", "simulate_fleet",
           "simulate_zigzag_record", "track_by_dead_reckoning"]

#: gravity the synthetic fleets and the committed sample archive (seatrial.sim.sample_archive)
#: were generated with, in Fn -> speed [m/s^2]. Not the standard 9.80665
#: (seatrial.physics.units.G): changing it would change every generated speed, hence the
#: committed sample_trials/ and the thresholds measured on simulated fleets (seatrial.detect).
G_FLEET = 9.81
EARTH_RADIUS_M = 6_371_000.0
DEFAULT_START = datetime(2026, 3, 2, 10, 0, 0, tzinfo=timezone.utc)


# --------------------------------------------------------------------------- records

@dataclass(frozen=True)
class TrialRecord:
    """One trial as logged on board, plus the simulation truth.

    Arrays share the sample instants ``t`` [s] (from 0, uniform).
    heading_deg [deg]   logged true heading, noisy, quantised, wrapped to [0, 360)
    rudder_deg [deg]    logged rudder, + = bow to starboard
    rot_deg_min [deg/min] logged rate of turn, + = bow to starboard
    speed_kn [kn]       speed over ground (also written as STW-free SOG)
    cog_deg [deg]       course over ground (wrapped)
    lat_deg, lon_deg    dead-reckoned WGS84 position
    heading_sim_deg     noise-free unwrapped heading of the plant (+ wave yaw for course keeping)
    rudder_sim_deg      noise-free rudder angle driving the plant
    yaw_rate_sim_deg_s  noise-free yaw rate
    truth               K, T, delta_r, plant, executes, delays, noise, ... (plain values)
    set_heading_deg     the autopilot's set heading [deg] (wrapped to [0, 360)) when the record
                        logs it (course keeping with set-course changes; None otherwise: the
                        writers then write no heading-control sentence)
    """

    t: np.ndarray
    start: datetime
    heading_deg: np.ndarray
    rudder_deg: np.ndarray
    rot_deg_min: np.ndarray
    speed_kn: np.ndarray
    cog_deg: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    heading_sim_deg: np.ndarray
    rudder_sim_deg: np.ndarray
    yaw_rate_sim_deg_s: np.ndarray
    truth: dict = field(default_factory=dict)
    set_heading_deg: np.ndarray | None = None

    @property
    def rate_hz(self) -> float:
        return 1.0 / float(self.t[1] - self.t[0])

    @property
    def unix_ms(self) -> np.ndarray:
        """Sample instants as integer Unix milliseconds (UTC)."""
        t0 = int(round(self.start.timestamp() * 1000.0))
        return t0 + np.rint(self.t * 1000.0).astype(np.int64)


def _plant_description(plant) -> dict:
    desc: dict[str, object] = {"class": type(plant).__name__, "repr": repr(plant)}
    for k, v in getattr(plant, "__dict__", {}).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            desc[k] = float(v)
        elif isinstance(v, str):
            desc[k] = v
        elif isinstance(v, tuple) and all(isinstance(x, (int, float)) for x in v):
            desc[k] = [float(x) for x in v]
    if hasattr(plant, "effect"):
        desc["effect"] = str(plant.effect)
    return desc


def _plant_speed(plant, t, r, speed_mps) -> np.ndarray:
    """Speed [m/s]: the plant's own speed-loss trace when it has one, else constant."""
    if getattr(plant, "speed_loss", None) and hasattr(plant, "speed_trace"):
        return np.asarray(plant.speed_trace(t, r), dtype=float)
    if callable(getattr(plant, "speed_mps", None)):
        return np.asarray(plant.speed_mps(t, r), dtype=float)
    return np.full(t.size, float(speed_mps))


def _quantise(x: np.ndarray, q: float) -> np.ndarray:
    return np.rint(x / q) * q if q and q > 0 else x


def track_by_dead_reckoning(t: np.ndarray, course_deg: np.ndarray, speed_mps: np.ndarray,
                    lat0_deg: float, lon0_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Position by dead reckoning (trapezoid over the samples, flat-earth per step)."""
    c = np.radians(course_deg)
    vn, ve = speed_mps * np.cos(c), speed_mps * np.sin(c)
    dt = np.diff(t)
    north = np.concatenate([[0.0], np.cumsum(0.5 * (vn[1:] + vn[:-1]) * dt)])
    east = np.concatenate([[0.0], np.cumsum(0.5 * (ve[1:] + ve[:-1]) * dt)])
    lat = lat0_deg + np.degrees(north / EARTH_RADIUS_M)
    lon = lon0_deg + np.degrees(east / (EARTH_RADIUS_M * np.cos(np.radians(lat0_deg))))
    return lat, lon


def sensor_readings(t, psi, r, rudder, speed_mps, rng, *, heading_noise_deg, heading_quant_deg,
             rudder_noise_deg, rudder_quant_deg, rot_noise, rot_quant, speed_noise_kn,
             start_pos):
    n = t.size
    heading = _quantise(psi + rng.normal(0.0, heading_noise_deg, n) if heading_noise_deg else psi,
                        heading_quant_deg)
    heading = np.mod(heading, 360.0)
    heading = np.where(heading >= 360.0 - 1e-9, 0.0, heading)
    rud = _quantise(rudder + (rng.normal(0.0, rudder_noise_deg, n) if rudder_noise_deg else 0.0),
                    rudder_quant_deg)
    rot = _quantise(r * 60.0 + (rng.normal(0.0, rot_noise, n) if rot_noise else 0.0), rot_quant)
    speed_mps = np.broadcast_to(np.asarray(speed_mps, dtype=float), (n,)).copy()
    sog = speed_mps / KNOT + (rng.normal(0.0, speed_noise_kn, n) if speed_noise_kn else 0.0)
    lat, lon = track_by_dead_reckoning(t, psi, speed_mps, *start_pos)
    cog = np.mod(psi, 360.0)
    return heading, rud, rot, np.maximum(sog, 0.0), cog, lat, lon


def _draw_delays(helmsman_delay_s, n: int, rng) -> np.ndarray:
    """Reaction delays [s] per reversal: a value, a sequence, or (lo, hi) drawn uniformly."""
    if helmsman_delay_s is None:
        helmsman_delay_s = (0.5, 3.0)
    if isinstance(helmsman_delay_s, tuple) and len(helmsman_delay_s) == 2:
        lo, hi = helmsman_delay_s
        return rng.uniform(lo, hi, n)
    d = np.asarray(helmsman_delay_s, dtype=float)
    if d.ndim == 0:
        return np.full(n, float(d))
    if d.size < n:
        raise ValueError(f"Parameter `helmsman_delay_s`: need {n} delays, got {d.size}")
    return d[:n]


def simulate_zigzag_record(plant, rudder_deg: float, trigger_deg: float | None = None, *,
                           first_side: int = 1, rate_hz: float = 2.0,
                           rng: np.random.Generator | None = None,
                           n_executes: int = 7, duration_s: float | None = None,
                           helmsman_delay_s=(0.5, 3.0), rudder_rate_deg_s: float = STEERING_RATE_DEG_S,
                           approach_s: float = 30.0,
                           heading_noise_deg: float = 0.05, heading_quant_deg: float = 0.1,
                           rudder_noise_deg: float = 0.05, rudder_quant_deg: float = 0.1,
                           rot_noise: float = 0.5, rot_quant: float = 0.1,
                           speed_mps: float = 7.5, speed_noise_kn: float = 0.02,
                           start_heading_deg: float = 0.0, start: datetime = DEFAULT_START,
                           start_pos: tuple[float, float] = (54.0, 7.0),
                           dt_internal: float = 0.01) -> TrialRecord:
    """A logged zigzag trial: closed-loop Kempf manoeuvre + sensors.

    Parameters
    ----------
    plant : object with ``run(t, rudder, state)`` and ``initial_state`` (seatrial.physics.zigzag)
    rudder_deg, trigger_deg : float [deg]  nominal rudder angle and heading trigger (10/10 ...)
    first_side : +1 | -1      first rudder to starboard (+1) or port
    rate_hz : float [Hz]      logging rate
    rng : numpy Generator     the only source of randomness (noise, drawn delays)
    n_executes : int          rudder orders (7 = 3 full periods), raised to reach ``duration_s``
    duration_s : float [s]    optional record length: reversals are repeated until the
                              record reaches it, then it is cut there
    helmsman_delay_s : float, sequence, or (lo, hi) [s] reaction delay per reversal;
                              a 2-tuple draws uniformly per reversal
    rudder_rate_deg_s : float [deg/s]  steering gear rate (IMO 2.32)
    heading_noise_deg, heading_quant_deg : [deg]  gyro noise (1 sigma) and resolution
    rudder_noise_deg, rudder_quant_deg : [deg]    rudder indicator noise and resolution
    rot_noise, rot_quant : [deg/min]              ROT sensor noise and resolution
    speed_mps : float [m/s]   ship speed (constant; a plant with a speed-loss model,
                              ``speed_trace(t, r)`` of seatrial.physics.effects, supplies its own)
    start_heading_deg : [deg] base course psi0; start : UTC datetime of the first sample
    dt_internal : float [s]   internal step of the closed loop (execute instants snap to it)
    """
    rng = np.random.default_rng() if rng is None else rng
    if not rate_hz > 0:
        raise ValueError(f"Parameter `rate_hz`: must be > 0, got {rate_hz}")
    dt_out = 1.0 / rate_hz
    trig = rudder_deg if trigger_deg is None else trigger_deg
    n_exec = n_executes if duration_s is None else min(n_executes, 3)  # a short probe first
    delays_all = _draw_delays(helmsman_delay_s, 400, rng)
    for _ in range(8):
        sim = simulate_zigzag(plant, rudder_deg, trig, first_side=first_side, n_executes=n_exec,
                              rudder_rate_deg_s=rudder_rate_deg_s, approach_s=approach_s,
                              helmsman_delay_s=delays_all[:max(n_exec - 1, 1)],
                              psi0_deg=start_heading_deg, dt_out=dt_out, dt=min(dt_internal, dt_out))
        if duration_s is None or sim.t[-1] >= duration_s:
            break
        per_exec = (sim.t[-1] - approach_s) / n_exec
        n_exec = max(n_executes, min(399, int(np.ceil((duration_s - approach_s) / per_exec)) + 2))
    t, psi, r, rud = sim.t, sim.heading_deg, sim.yaw_rate_deg_s, sim.rudder_deg
    if duration_s is not None:
        keep = t <= duration_s + 1e-9
        t, psi, r, rud = t[keep], psi[keep], r[keep], rud[keep]
    executes = sim.execute_times_s[sim.execute_times_s <= t[-1]]
    n_rev = max(executes.size - 1, 0)
    speed = _plant_speed(plant, t, r, speed_mps)
    noise = dict(heading_noise_deg=heading_noise_deg, heading_quant_deg=heading_quant_deg,
                 rudder_noise_deg=rudder_noise_deg, rudder_quant_deg=rudder_quant_deg,
                 rot_noise=rot_noise, rot_quant=rot_quant, speed_noise_kn=speed_noise_kn)
    heading, rudl, rot, sog, cog, lat, lon = sensor_readings(t, psi, r, rud, speed, rng,
                                                      start_pos=start_pos, **noise)
    truth = {
        "kind": "zigzag", "rudder_deg": float(rudder_deg), "trigger_deg": float(trig),
        "first_side": int(first_side), "psi0_deg": float(start_heading_deg),
        "rate_hz": float(rate_hz), "rudder_rate_deg_s": float(rudder_rate_deg_s),
        "approach_s": float(approach_s), "speed_mps": float(np.mean(speed)),
        "plant": _plant_description(plant),
        "K": getattr(plant, "K", None), "T": getattr(plant, "T", None),
        "delta_r_deg": getattr(plant, "delta_r_deg", None),
        "execute_times_s": executes.tolist(),
        "trigger_times_s": sim.trigger_times_s[sim.trigger_times_s <= t[-1]].tolist(),
        "helmsman_delays_s": delays_all[:n_rev].tolist(),
        "noise": noise,
    }
    return TrialRecord(t=t, start=start, heading_deg=heading, rudder_deg=rudl, rot_deg_min=rot,
                       speed_kn=sog, cog_deg=cog, lat_deg=lat, lon_deg=lon, heading_sim_deg=psi,
                       rudder_sim_deg=rud, yaw_rate_sim_deg_s=r, truth=truth)


def _ck_loop_linear(plant, t, m, n_steps, psi, r, rud, w, wave, wave_r, hn, kp, kd, course,
                    limit, max_step, delta):
    """Course-keeping loop for the first-order plant: exact FOH step by step, in place.
    ``course``: the set course [deg], one value or one per control step."""
    from seatrial.physics.nomoto import foh_coefficients
    h = float(t[1] - t[0])
    K, T, dr = float(plant.K), float(plant.T), float(plant.delta_r_deg)
    a, b0, b1 = foh_coefficients(h, K, T)
    pk, rk = float(psi[0]), float(r[0])
    wl, wv, wr, hl = w.tolist(), wave.tolist(), wave_r.tolist(), hn.tolist()
    cl = np.broadcast_to(np.asarray(course, dtype=float), (n_steps + 1,)).tolist()
    P, R, D = [pk], [rk], [delta]
    for k in range(n_steps):
        i0 = k * m
        cmd = -kp * (pk + wv[i0] + hl[k] - cl[k]) - kd * (rk + wr[i0])
        cmd = min(max(cmd, -limit), limit)
        new = delta + min(max(cmd - delta, -max_step), max_step)
        for j in range(m):
            d0 = delta + (new - delta) * j / m
            d1 = delta + (new - delta) * (j + 1) / m
            u0, u1 = d0 + wl[i0 + j] - dr, d1 + wl[i0 + j + 1] - dr
            r1 = a * rk + b0 * u0 + b1 * u1
            pk = pk + K * h * 0.5 * (u0 + u1) - T * (r1 - rk)
            rk = r1
            P.append(pk); R.append(rk); D.append(d1)
        delta = new
    psi[:] = P; r[:] = R; rud[:] = D


def simulate_course_keeping_record(plant, *, duration_s: float = 900.0, rate_hz: float = 2.0,
                                   rng: np.random.Generator | None = None,
                                   course_deg: float = 0.0, kp: float | None = None,
                                   kd: float | None = None, control_dt_s: float = 0.5,
                                   rudder_rate_deg_s: float = STEERING_RATE_DEG_S, rudder_limit_deg: float = 35.0,
                                   wave_yaw_amp_deg: float = 0.4,
                                   wave_periods_s: Sequence[float] = (7.5, 9.0, 11.0),
                                   disturbance_std_deg: float = 1.0, disturbance_tau_s: float = 60.0,
                                   heading_noise_deg: float = 0.05, heading_quant_deg: float = 0.1,
                                   rudder_noise_deg: float = 0.05, rudder_quant_deg: float = 0.1,
                                   rot_noise: float = 0.5, rot_quant: float = 0.1,
                                   speed_mps: float = 7.5, speed_noise_kn: float = 0.02,
                                   start: datetime = DEFAULT_START,
                                   start_pos: tuple[float, float] = (54.0, 7.0),
                                   course_changes: Sequence[tuple[float, float]] | None = None,
                                   ) -> TrialRecord:
    """A logged course-keeping record: PD autopilot holding ``course_deg``.

    ``course_changes``: set-course changes ``(t_s, change_deg)`` (the set course steps by
    ``change_deg`` at ``t_s`` [s], the autopilot's new set heading); with them the record logs
    the set heading (``set_heading_deg``, written as HTD sentences by the NMEA writers) and
    ``truth["course_changes"]``. Without them (the default) nothing changes: the same
    random draws, the same record as before the option existed.

    Plant input = logged rudder + a Gauss-Markov rudder-equivalent disturbance
    w (std ``disturbance_std_deg``, correlation time ``disturbance_tau_s``, exact
    AR(1) discretisation). The heading the gyro sees = plant heading + wave-induced
    yaw (sum of sinusoids, total amplitude ``wave_yaw_amp_deg`` split over
    ``wave_periods_s``, random phases). The autopilot (every ``control_dt_s``)
    orders ``delta = -kp (psi_m - course) - kd r_m`` clipped to the rudder limit;
    the gear moves linearly at most ``rudder_rate_deg_s`` over a control step.
    Each control step is one ``plant.run`` on the output grid (exact for the
    linear plant: the rudder is linear between samples, the disturbance is
    linear between fine samples). Default gains: :func:`seatrial.physics.hasegawa.default_pd_gains`.
    """
    rng = np.random.default_rng() if rng is None else rng
    dt_out = 1.0 / rate_hz
    m = max(1, int(round(control_dt_s / dt_out)))
    h = m * dt_out
    n_steps = int(np.ceil(duration_s / h))
    n = n_steps * m + 1
    t = np.arange(n) * dt_out
    K = getattr(plant, "K", 0.05)
    T = getattr(plant, "T", 40.0)
    if kp is None or kd is None:
        kp0, kd0 = default_pd_gains(K, T)
        kp = kp0 if kp is None else kp
        kd = kd0 if kd is None else kd
    # disturbances, on the output grid
    a = math.exp(-dt_out / disturbance_tau_s)
    e = rng.normal(0.0, disturbance_std_deg * math.sqrt(1 - a * a), n)
    w = np.empty(n)
    w[0] = rng.normal(0.0, disturbance_std_deg)
    from scipy.signal import lfilter
    w[1:] = lfilter([1.0], [1.0, -a], e[1:], zi=[a * w[0]])[0]
    periods = np.asarray(wave_periods_s, dtype=float)
    amps = np.full(periods.size, wave_yaw_amp_deg / max(periods.size, 1))
    phases = rng.uniform(0, 2 * np.pi, periods.size)
    om = 2 * np.pi / periods
    wave = (amps[:, None] * np.sin(om[:, None] * t + phases[:, None])).sum(axis=0)
    wave_r = (amps[:, None] * om[:, None] * np.cos(om[:, None] * t + phases[:, None])).sum(axis=0)
    hn = rng.normal(0.0, heading_noise_deg, n_steps + 1) if heading_noise_deg else np.zeros(n_steps + 1)

    # the set course per control step (and per output sample for the log)
    changes = sorted((float(a), float(b)) for a, b in (course_changes or ()))
    step_t = np.arange(n_steps + 1) * h
    course_k = np.full(n_steps + 1, float(course_deg))
    set_course = np.full(n, float(course_deg))
    for tc, dc in changes:
        course_k[step_t >= tc - 1e-9] += dc
        set_course[t >= tc - 1e-9] += dc
    course_arg = course_k if changes else course_deg
    psi = np.empty(n); r = np.empty(n); rud = np.empty(n)
    state = plant.initial_state(course_deg, 0.0)
    delta = getattr(plant, "delta_r_deg", 0.0)
    psi[0], r[0], rud[0] = state[0], state[1], delta
    max_step = rudder_rate_deg_s * h
    if type(plant).__name__ in ("LinearNomoto", "NeutralRudderPlant"):
        # same exact FOH recursion as seatrial.physics.nomoto, scalar (no per-step array calls)
        _ck_loop_linear(plant, t, m, n_steps, psi, r, rud, w, wave, wave_r, hn, kp, kd, course_arg,
                        rudder_limit_deg, max_step, delta)
        n_steps = 0
    for k in range(n_steps):
        i0 = k * m
        psi_m = psi[i0] + wave[i0] + hn[k]
        r_m = r[i0] + wave_r[i0]
        cmd = float(np.clip(-kp * (psi_m - course_k[k]) - kd * r_m, -rudder_limit_deg, rudder_limit_deg))
        new = delta + float(np.clip(cmd - delta, -max_step, max_step))
        seg = delta + (new - delta) * np.arange(m + 1) / m
        rud[i0:i0 + m + 1] = seg
        tg = t[i0:i0 + m + 1]
        p, rr, state = plant.run(tg, seg + w[i0:i0 + m + 1], state)
        psi[i0 + 1:i0 + m + 1] = p[1:]
        r[i0 + 1:i0 + m + 1] = rr[1:]
        delta = new
    keep = t <= duration_s + 1e-9
    t, psi, r, rud, wave, wave_r = t[keep], psi[keep], r[keep], rud[keep], wave[keep], wave_r[keep]
    set_course = set_course[keep]
    speed = _plant_speed(plant, t, r, speed_mps)
    noise = dict(heading_noise_deg=heading_noise_deg, heading_quant_deg=heading_quant_deg,
                 rudder_noise_deg=rudder_noise_deg, rudder_quant_deg=rudder_quant_deg,
                 rot_noise=rot_noise, rot_quant=rot_quant, speed_noise_kn=speed_noise_kn)
    seen, seen_r = psi + wave, r + wave_r
    heading, rudl, rot, sog, cog, lat, lon = sensor_readings(t, seen, seen_r, rud, speed, rng,
                                                      start_pos=start_pos, **noise)
    truth = {
        "kind": "course_keeping", "course_deg": float(course_deg), "rate_hz": float(rate_hz),
        "duration_s": float(t[-1]), "kp": float(kp), "kd": float(kd),
        "control_dt_s": float(h), "rudder_rate_deg_s": float(rudder_rate_deg_s),
        "speed_mps": float(np.mean(speed)), "plant": _plant_description(plant),
        "K": getattr(plant, "K", None), "T": getattr(plant, "T", None),
        "delta_r_deg": getattr(plant, "delta_r_deg", None),
        "wave_yaw_amp_deg": float(wave_yaw_amp_deg), "wave_periods_s": periods.tolist(),
        "disturbance_std_deg": float(disturbance_std_deg),
        "disturbance_tau_s": float(disturbance_tau_s), "noise": noise,
    }
    if changes:
        truth["course_changes"] = [[tc, dc] for tc, dc in changes]
    return TrialRecord(t=t, start=start, heading_deg=heading, rudder_deg=rudl, rot_deg_min=rot,
                       speed_kn=sog, cog_deg=cog, lat_deg=lat, lon_deg=lon, heading_sim_deg=seen,
                       rudder_sim_deg=rud, yaw_rate_sim_deg_s=seen_r, truth=truth,
                       set_heading_deg=np.mod(set_course, 360.0) if changes else None)


# --------------------------------------------------------------------------- synthetic fleet

# hull forms: L [m], Froude number, C_B, L/B, B/d, K' and T' ranges (realistic, docs/conventions.md §2)
HULLS = {
    "cargo": dict(lpp=(90, 200), fn=(0.18, 0.24), cb=(0.65, 0.75), lb=(6.5, 7.5), bd=(2.3, 2.7),
                  kp=(1.6, 2.6), tp=(1.6, 3.0)),
    "tanker": dict(lpp=(180, 340), fn=(0.13, 0.17), cb=(0.80, 0.85), lb=(5.2, 6.5), bd=(2.5, 3.0),
                   kp=(1.5, 2.2), tp=(2.5, 4.0)),
    "container": dict(lpp=(150, 380), fn=(0.20, 0.27), cb=(0.56, 0.66), lb=(6.5, 8.0), bd=(2.6, 3.2),
                      kp=(2.0, 3.0), tp=(1.5, 2.5)),
    "ferry": dict(lpp=(80, 200), fn=(0.22, 0.30), cb=(0.55, 0.65), lb=(5.5, 6.5), bd=(3.5, 4.5),
                  kp=(1.8, 3.0), tp=(1.5, 2.5)),
    "bulker": dict(lpp=(150, 290), fn=(0.13, 0.17), cb=(0.80, 0.87), lb=(5.8, 6.8), bd=(2.4, 2.9),
                   kp=(1.5, 2.2), tp=(2.5, 4.0)),
    "roro": dict(lpp=(120, 220), fn=(0.20, 0.27), cb=(0.55, 0.65), lb=(5.8, 7.0), bd=(3.3, 4.2),
                 kp=(1.8, 2.8), tp=(1.5, 2.8)),
}
ZIGZAG_ANGLES = ((10.0, 10.0), (20.0, 20.0), (10.0, 10.0), (20.0, 20.0), (20.0, 10.0))
# effects drawn per vessel (shared by its trials) and per trial; nonlinear_damping and
# speed_loss integrate in pure-Python RK4 (seatrial.physics.effects) and are slow at 10 Hz,
# so they are off unless asked for (``effects=``).
FLEET_EFFECTS = ("neutral_rudder", "second_order", "dead_time", "wave_yaw", "heading_drift")
ALL_EFFECTS = FLEET_EFFECTS + ("nonlinear_damping", "speed_loss")


def _u(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def _fleet_vessel(rng, i: int, effects: Sequence[str]) -> dict:
    hull = str(rng.choice(sorted(HULLS)))
    h = HULLS[hull]
    lpp = round(_u(rng, h["lpp"]), 1)
    beam = round(lpp / _u(rng, h["lb"]), 2)
    draught = round(beam / _u(rng, h["bd"]), 2)
    speed_kn = round(_u(rng, h["fn"]) * math.sqrt(G_FLEET * lpp) / KNOT, 2)
    vid = f"v{i:04d}-{hull}"
    U = speed_kn * KNOT
    kp_, tp_ = round(_u(rng, h["kp"]), 3), round(_u(rng, h["tp"]), 3)
    K, T = kp_ * U / lpp, tp_ * lpp / U
    dr = round(float(rng.normal(0.0, 0.3)), 2) if "neutral_rudder" in effects else 0.0
    vessel_effects = [e for e in ("second_order", "dead_time", "nonlinear_damping", "speed_loss") if e in effects]
    veff = str(rng.choice(["none", "none"] + vessel_effects)) if vessel_effects else "none"
    eff_params: dict[str, float] = {}
    if veff == "second_order":
        T2, T3 = T * _u(rng, (0.08, 0.2)), T * _u(rng, (0.1, 0.25))
        eff_params = {"T1": T - T2 + T3, "T2": T2, "T3": T3}
    elif veff == "dead_time":
        eff_params = {"tau_s": round(_u(rng, (0.5, 2.0)), 2)}
    elif veff == "nonlinear_damping":
        eff_params = {"alpha": round(_u(rng, (0.2, 1.0)), 3)}
    elif veff == "speed_loss":
        eff_params = {"k_u": round(_u(rng, (0.1, 0.4)), 3), "T_u_s": round(_u(rng, (40, 90)), 1)}
    kp_ap, kd_ap = default_pd_gains(K, T)
    toml = {
        "id": vid, "name": f"Synthetic {hull} {i:04d}", "hull_form": hull, "lpp_m": lpp,
        "beam_m": beam, "draught_m": draught, "block_coefficient": round(_u(rng, h["cb"]), 3),
        "speed_kn": speed_kn, "rudder_area_m2": round(lpp * draught / _u(rng, (45, 65)), 1),
        "rudder_aspect_ratio": round(_u(rng, (1.4, 2.2)), 2), "rudder_sign": "starboard",
        "autopilot": {"kp": round(kp_ap, 3), "kd": round(kd_ap, 2)},
    }
    talk = str(rng.choice(["HE", "II", "GP"]))
    return dict(id=vid, hull_form=hull, toml=toml, K=K, T=T, k_prime=kp_, t_prime=tp_, delta_r_deg=dr,
                speed_mps=U, lpp_m=lpp, vessel_effect=veff, effect_params=eff_params,
                kp=kp_ap, kd=kd_ap, talkers={"HDT": talk, "ROT": talk, "RSA": str(rng.choice(["AG", "II"])),
                                             "RMC": "GP", "VTG": "GP", "ZDA": "GP"})


def fleet_plant(K: float, T: float, delta_r_deg: float = 0.0, effect: str = "none",
                params: dict | None = None, speed_mps: float | None = None):
    """The plant of one fleet trial: ``effect`` with the fleet's parameter names.

    ``none`` and ``neutral_rudder`` give the linear Nomoto plant (delta_r_deg is part of
    it; the zigzag simulator's exact linear path); every other effect is
    :func:`seatrial.physics.plants.make_plant` with ``params`` (``second_order``: T1, T2,
    T3 [s]; ``speed_loss``: k_u, T_u_s, at the approach speed ``speed_mps`` [m/s]).
    K [1/s], T [s], delta_r_deg [deg].
    """
    if effect in ("none", "neutral_rudder"):
        return LinearNomoto(K=K, T=T, delta_r_deg=delta_r_deg)
    if effect not in ALL_EFFECTS:
        raise ValueError(f"Parameter `effect`: unknown effect {effect!r}; known: none, {', '.join(ALL_EFFECTS)}")
    kw = dict(params or {}, delta_r_deg=delta_r_deg)
    if effect == "second_order":
        T = kw.pop("T1")
    if effect == "speed_loss":
        kw["U0_mps"] = speed_mps
    return plants.make_plant(effect, K, T, **kw)


def _fleet_trial(job: dict) -> dict:
    """Simulate and write one trial of the fleet (top level: runs in worker processes too)."""
    t_start = time.perf_counter()
    v = job["vessel"]
    rng = np.random.default_rng(job["seed_seq"])
    effect, params = v["vessel_effect"], dict(v["effect_params"])
    if effect == "none":  # trial-scope output effects only on first-order vessels
        choice = rng.random()
        if "wave_yaw" in job["effects"] and choice < 0.15:
            effect = "wave_yaw"
            params = {"amplitude_deg": round(_u(rng, (0.3, 1.0)), 2), "period_s": round(_u(rng, (6, 12)), 2),
                      "phase_deg": round(_u(rng, (0, 360)), 1)}
        elif "heading_drift" in job["effects"] and choice > 0.9:
            effect = "heading_drift"
            params = {"drift_deg_min": round(float(rng.choice([-1, 1])) * _u(rng, (0.05, 0.3)), 3)}
    K, T = v["K"] * job.get("k_factor", 1.0), v["T"] * job.get("t_factor", 1.0)  # loading, fouling
    plant = fleet_plant(K, T, v["delta_r_deg"], effect, params, v["speed_mps"])
    common = dict(rng=rng, rate_hz=job["rate_hz"], speed_mps=v["speed_mps"], start=job["start"],
                  start_pos=(float(rng.uniform(-50, 60)), float(rng.uniform(-170, 170))))
    course = round(float(rng.uniform(0, 360)), 1)
    if job["kind"] == "zigzag":
        rec = simulate_zigzag_record(plant, job["rudder_deg"], job["trigger_deg"], first_side=job["first_side"],
                                     duration_s=job["duration_s"], helmsman_delay_s=(0.5, 3.0),
                                     start_heading_deg=course, dt_internal=job["dt_internal"], **common)
    elif job.get("course_changes"):  # set-course changes (issue #23): a record to identify K, T from

        dur = job["duration_s"] or 1800.0
        rec = simulate_course_keeping_record(plant, duration_s=dur, course_deg=course, kp=v["kp"], kd=v["kd"],
                                             control_dt_s=1.0, disturbance_std_deg=0.3, disturbance_tau_s=30.0,
                                             course_changes=course_change_schedule(dur, job["course_changes"],
                                                                                   5.0, rng), **common)
    else:
        rec = simulate_course_keeping_record(plant, duration_s=job["duration_s"] or 600.0, course_deg=course,
                                             kp=v["kp"], kd=v["kd"], control_dt_s=1.0, **common)
    t_sim = time.perf_counter() - t_start
    fn, ext = WRITERS[job["format"]]
    folder = Path(job["out_dir"]) / v["id"]
    path = folder / f"{job['trial_id']}.{ext}"
    if job["format"].startswith("nmea"):
        fn(path, rec, talkers=v["talkers"])
    else:
        fn(path, rec)
    meta = {"kind": job["kind"], "rudder_deg": job.get("rudder_deg"), "trigger_deg": job.get("trigger_deg"),
            "first_side": None if job["kind"] != "zigzag" else ("starboard" if job["first_side"] > 0 else "port"),
            "format": "bridgelog_eu" if job["format"] == "bridgelog_eu" else None,
            "date": job["start"].date().isoformat(), "loading": job.get("loading")}
    write_sidecar(folder / f"{job['trial_id']}.toml", meta)
    th = rec.truth
    return {
        "vessel_id": v["id"], "trial_id": job["trial_id"], "file": f"{v['id']}/{path.name}",
        "format": job["format"], "kind": job["kind"], "hull_form": v["hull_form"], "lpp_m": v["lpp_m"],
        "speed_mps": v["speed_mps"], "K": v["K"], "T": v["T"], "k_prime": v["k_prime"], "t_prime": v["t_prime"],
        "delta_r_deg": v["delta_r_deg"], "effect": effect, "effect_params": params,
        "rudder_deg": job.get("rudder_deg"), "trigger_deg": job.get("trigger_deg"),
        "first_side": job.get("first_side"), "psi0_deg": course, "rate_hz": job["rate_hz"],
        "n_samples": int(rec.t.size), "duration_s": float(rec.t[-1]),
        "execute_times_s": th.get("execute_times_s"), "helmsman_delays_s": th.get("helmsman_delays_s"),
        "autopilot_kp": v["kp"] if job["kind"] != "zigzag" else None,
        "autopilot_kd": v["kd"] if job["kind"] != "zigzag" else None,
        "size_bytes": path.stat().st_size, "sim_s": t_sim, "total_s": time.perf_counter() - t_start,
        "date": job["start"].date().isoformat(), "loading": job.get("loading"),
        "k_prime_trial": v["k_prime"] * job.get("k_factor", 1.0), "t_prime_trial": v["t_prime"] * job.get("t_factor", 1.0),
        "course_changes": th.get("course_changes"), "dockings": job.get("dockings"),
    }


def simulate_fleet(out_dir, n_vessels: int, trials_per_vessel: int, seed: int, rate_hz: float = 10.0,
                   duration_s: float | None = None, formats: Sequence[str] | None = None, *,
                   effects: Sequence[str] | None = FLEET_EFFECTS, course_keeping_every: int = 6,
                   workers: int = 1, dt_internal: float = 0.02, years: float = 0.0,
                   loadings: Sequence[str] | None = None, fouling_pct_per_year: float = 0.0,
                   docking_every_years: float | None = None, course_changes: int = 0) -> list[dict]:
    """Write a synthetic fleet archive ``out_dir/<vessel_id>/{vessel.toml, <trial_id>.<ext>, <trial_id>.toml}``.

    Parameters
    ----------
    n_vessels, trials_per_vessel : int   archive size (N x M trials)
    seed : int                           everything derives from it (same seed, same bytes)
    rate_hz : float [Hz]                 logging rate
    duration_s : float [s] or None       record length: zigzags repeat reversals up to it,
                                         course keeping lasts it (default: natural zigzag, 600 s)
    formats : names of WRITERS           cycled over the trials (default: all five)
    effects : effect names               which model effects may be drawn (FLEET_EFFECTS; None or
                                         () = linear Nomoto only; ALL_EFFECTS adds the slow RK4 ones)
    course_keeping_every : int           every n-th trial of a vessel is a course-keeping record
    workers : int                        processes (results do not depend on it)
    dt_internal : float [s]              internal step of the zigzag loop
    years : float [year]                 spread each vessel's trials evenly over this many years
                                         from its first date (0: one day, 45 min apart, as before)
    loadings : loading conditions        cycled over a vessel's trials (the sidecar's ``loading``;
                                         K', T' scaled by seatrial.sim.schedules.LOADING_FACTORS)
    fouling_pct_per_year : float [%/yr]  T' rises this much a year since the last docking
    docking_every_years : float [year]   dockings (T' reset) this often from the first date
    course_changes : int                 course-keeping records get this many +-5 deg set-course
                                         changes in a moderate sea and last 30 min (0: as before)

    With the defaults of the last five options the archive is the one of earlier versions
    (the same bytes). Truth rows add ``date``, ``loading``, ``k_prime_trial``, ``t_prime_trial``.

    Returns
    -------
    list of dict: the truth table, one row per trial (vessel_id, trial_id, file, format,
    kind, K, T, K', T', delta_r, effect and its parameters, angles, delays, timings).
    Nothing but the archive is written into ``out_dir``.
    """
    formats = tuple(formats or WRITERS)
    unknown = [f for f in formats if f not in WRITERS]
    if unknown:
        raise ValueError(f"Parameter `formats`: unknown {unknown}; known: {sorted(WRITERS)}")
    effects = tuple(effects or ())
    bad = [e for e in effects if e not in ALL_EFFECTS]
    if bad:
        raise ValueError(f"Parameter `effects`: unknown {bad}; known: {ALL_EFFECTS}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, 0])
    base = datetime(2026, 1, 5, 8, 0, tzinfo=timezone.utc)
    jobs = []
    for i in range(n_vessels):
        v = _fleet_vessel(np.random.default_rng([seed, 1, i]), i, effects)
        write_vessel_toml(out / v["id"] / "vessel.toml", v["toml"],
                          header=f"synthetic vessel, seatrial.sim.simulate.simulate_fleet(seed={seed})")
        day = base + timedelta(days=int(rng.integers(0, 365)))
        for j in range(trials_per_vessel):
            ck = course_keeping_every > 0 and j % course_keeping_every == course_keeping_every - 1
            rud, trig = ZIGZAG_ANGLES[j % len(ZIGZAG_ANGLES)]
            start = day + timedelta(minutes=45 * j)
            extra: dict = {}
            if years > 0 or loadings or fouling_pct_per_year or course_changes:

                if years > 0:
                    start = day + timedelta(days=round(j * 365.25 * years / max(trials_per_vessel, 1)),
                                            minutes=45 * (j % 8))
                loading = loadings[j % len(loadings)] if loadings else None
                docks = []
                if docking_every_years:
                    k = 1
                    while k * docking_every_years <= years + 1e-9:
                        docks.append((day + timedelta(days=round(k * 365.25 * docking_every_years))).date())
                        k += 1
                kp_, tp_ = fouled_indices(v["k_prime"], v["t_prime"], start.date(), docks, fouling_pct_per_year,
                                          loading or "laden", start=day.date())
                extra = {"loading": loading, "k_factor": kp_ / v["k_prime"], "t_factor": tp_ / v["t_prime"],
                         "course_changes": int(course_changes) if ck else 0, "dockings": [d.isoformat() for d in docks]}
            jobs.append({**extra,
                "vessel": v, "trial_id": f"{v['id']}-t{j:03d}", "seed_seq": [seed, 2, i, j],
                "kind": "course_keeping" if ck else "zigzag",
                "rudder_deg": None if ck else rud, "trigger_deg": None if ck else trig,
                "first_side": None if ck else (1 if (j // 2) % 2 == 0 else -1),
                "format": formats[(i + j) % len(formats)], "rate_hz": float(rate_hz),
                "duration_s": duration_s, "start": start,
                "out_dir": str(out), "effects": effects, "dt_internal": dt_internal,
            })
    if workers and workers > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(workers) as ex:
            rows = list(ex.map(_fleet_trial, jobs, chunksize=max(1, len(jobs) // (workers * 8))))
    else:
        rows = [_fleet_trial(j) for j in jobs]
    return rows
