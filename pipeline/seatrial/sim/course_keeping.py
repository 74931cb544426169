"""Course-keeping records with set-course changes, sea states, and dated fleets with fouling.

The truth the course-keeping identification (seatrial.course, seatrial.physics.course_model)
is tested against: :func:`seatrial.sim.simulate.simulate_course_keeping_record` (a PD autopilot
updated every second, a rate-limited steering gear, a Gauss-Markov rudder-equivalent
disturbance, wave-frequency yaw on the gyro, sensor noise and resolution) driven here with

* a schedule of set-course changes (:func:`seatrial.sim.schedules.course_change_schedule`: alternate +-amplitude,
  evenly spread, the first after a settling time);
* a sea state (:data:`SEA_STATES`): the wave-frequency yaw as a sum of many components over a
  band of encounter periods (a narrow-band random process, not the three lines of the
  simulator's default), and the low-frequency disturbance (gusts, wind and current moments)
  as a rudder-equivalent Gauss-Markov process.

Fouling (:func:`seatrial.sim.schedules.fouled_indices`): a fouled hull turns more sluggishly. The simulated fleets
raise T' by ``fouling_pct_per_year`` percent a year since the last docking (K' unchanged),
and reset it at each docking; the loading condition scales K' and T' by
:data:`LOADING_FACTORS` (a ballast ship answers the rudder faster). The numbers are the
simulator's stated choices, not a hydrodynamic model of fouling.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import TypedDict

import numpy as np

from seatrial.physics.hasegawa import default_pd_gains
from seatrial.physics.zigzag import LinearNomoto
from seatrial.sim.schedules import course_change_schedule
from seatrial.sim.simulate import DEFAULT_START, TrialRecord, simulate_course_keeping_record

__all__ = ["MMGAutopilot", "N_WAVES", "SEA_STATES", "SeaState", "linear_plant", "mmg_course_keeping",
           "sea_state_kwargs", "simulate_stretch"]

class SeaState(TypedDict):
    """One entry of :data:`SEA_STATES` (units there)."""

    wave_yaw_std_deg: float
    wave_band_s: tuple[float, float]
    disturbance_std_deg: float
    disturbance_tau_s: float


#: sea states of the tests and the bench: wave-frequency yaw (its std [deg], from ``N_WAVES``
#: components of equal amplitude and random phase at encounter periods drawn in
#: ``wave_band_s`` [s]) and the rudder-equivalent low-frequency disturbance (std [deg],
#: correlation time [s]). "moderate" is the setting of issue #23's acceptance (about sea state
#: 4: wave yaw 0.25 deg rms, gusts 0.3 deg of rudder); "rough" about sea state 6 (wave yaw
#: 2 deg rms, 2 deg of rudder). The simulator's own default (3 wave lines, 1 deg over 60 s)
#: lies between "fresh" and "rough" in its low-frequency disturbance.
SEA_STATES: dict[str, SeaState] = {
    "calm": SeaState(wave_yaw_std_deg=0.05, wave_band_s=(6.0, 10.0), disturbance_std_deg=0.1, disturbance_tau_s=30.0),
    "moderate": SeaState(wave_yaw_std_deg=0.25, wave_band_s=(7.0, 12.0), disturbance_std_deg=0.3,
                         disturbance_tau_s=30.0),
    "fresh": SeaState(wave_yaw_std_deg=0.6, wave_band_s=(7.0, 13.0), disturbance_std_deg=0.6, disturbance_tau_s=40.0),
    "rough": SeaState(wave_yaw_std_deg=2.0, wave_band_s=(8.0, 14.0), disturbance_std_deg=2.0, disturbance_tau_s=40.0),
}
N_WAVES = 15

def sea_state_kwargs(sea: str, rng: np.random.Generator) -> dict:
    """The keyword arguments of simulate_course_keeping_record for sea state ``sea``: the
    wave periods drawn uniformly in the band (one draw per record)."""
    if sea not in SEA_STATES:
        raise ValueError(f"Parameter `sea`: unknown sea state {sea!r}; known: {', '.join(SEA_STATES)}")
    s = SEA_STATES[sea]
    periods = np.sort(rng.uniform(*s["wave_band_s"], N_WAVES))
    # the simulator splits its total amplitude equally: std = amp / n * sqrt(n / 2)
    return dict(wave_yaw_amp_deg=s["wave_yaw_std_deg"] * math.sqrt(2.0 * N_WAVES),
                wave_periods_s=tuple(float(p) for p in periods),
                disturbance_std_deg=s["disturbance_std_deg"], disturbance_tau_s=s["disturbance_tau_s"])


def simulate_stretch(plant, *, speed_mps: float, duration_s: float = 1800.0, rate_hz: float = 1.0,
                     n_changes: int = 3, amplitude_deg: float = 5.0, sea: str = "moderate",
                     rng: np.random.Generator | None = None, kp: float | None = None, kd: float | None = None,
                     course_deg: float = 90.0, start: datetime = DEFAULT_START,
                     control_dt_s: float = 1.0) -> TrialRecord:
    """A course-keeping record of ``plant`` with set-course changes in sea state ``sea``.

    speed_mps [m/s]; duration_s [s]; rate_hz [Hz] logging rate; n_changes, amplitude_deg [deg]:
    the set-course changes (:func:`course_change_schedule`); kp [deg/deg], kd [s]: the PD
    autopilot (default :func:`seatrial.physics.hasegawa.default_pd_gains` of the plant's K, T);
    control_dt_s [s]: the autopilot's update interval. Randomness only from ``rng``."""
    rng = np.random.default_rng() if rng is None else rng
    changes = course_change_schedule(duration_s, n_changes, amplitude_deg, rng)
    kw = sea_state_kwargs(sea, rng)
    if kp is None or kd is None:
        K, T = abs(getattr(plant, "K", 0.05)), abs(getattr(plant, "T", 40.0))
        kp0, kd0 = default_pd_gains(K, T)
        kp, kd = (kp0 if kp is None else kp), (kd0 if kd is None else kd)
    rec = simulate_course_keeping_record(plant, duration_s=duration_s, rate_hz=rate_hz, rng=rng,
                                         course_deg=course_deg, kp=kp, kd=kd, control_dt_s=control_dt_s,
                                         speed_mps=speed_mps, start=start, course_changes=changes or None,
                                         **kw)
    rec.truth["sea_state"] = sea
    rec.truth["n_changes"] = int(n_changes)
    rec.truth["change_amplitude_deg"] = float(amplitude_deg)
    return rec


def linear_plant(k_prime: float, t_prime: float, lpp_m: float, speed_mps: float, delta_r_deg: float = 0.0):
    """The first-order plant of K', T' at L [m], U [m/s] (K = K' U/L, T = T' L/U)."""
    return LinearNomoto(K=k_prime * speed_mps / lpp_m, T=t_prime * lpp_m / speed_mps, delta_r_deg=delta_r_deg)


# --------------------------------------------------------------------------- the MMG ship under an autopilot

class MMGAutopilot:
    """A PD autopilot for :func:`seatrial.physics.mmg.simulate` (``controller(t, psi, cmd)``):
    every ``control_dt_s`` [s] it orders ``-kp (psi_m - psi_set) - kd r_m`` [rad], clipped to
    ``limit_rad``, from the measured heading ``psi_m`` = psi + the wave-frequency yaw and gyro
    noise at that instant (``wave_rad(t)``, ``noise_rad``: arrays on the control grid) and the
    rate ``r_m`` differenced from the last two measured headings (the autopilot's own rate
    estimate); ``set_course_rad(t)`` the set course. Between updates the command is held."""

    def __init__(self, kp, kd, control_dt_s, set_course_rad, wave_rad, noise_rad, limit_rad=math.radians(35.0)):
        self.kp, self.kd, self.dt = float(kp), float(kd), float(control_dt_s)
        self.set_course, self.wave, self.noise, self.limit = set_course_rad, wave_rad, noise_rad, limit_rad
        self.next_t, self.last_psi, self.cmd = 0.0, None, 0.0

    def __call__(self, t, psi, cmd):
        if t + 1e-9 < self.next_t:
            return self.cmd
        k = int(round(t / self.dt))
        psi_m = psi + self.wave(t) + self.noise[min(k, self.noise.size - 1)]
        r_m = 0.0 if self.last_psi is None else (psi_m - self.last_psi) / self.dt
        self.last_psi = psi_m
        self.cmd = float(np.clip(-self.kp * (psi_m - self.set_course(t)) - self.kd * r_m, -self.limit, self.limit))
        self.next_t = (k + 1) * self.dt
        return self.cmd


def mmg_course_keeping(*, kp: float, kd: float, duration_s: float = 1800.0, rate_hz: float = 1.0,
                       n_changes: int = 3, amplitude_deg: float = 5.0, sea: str = "moderate",
                       rng: np.random.Generator | None = None, course_deg: float = 90.0,
                       speed_kn: float | None = None, control_dt_s: float = 1.0) -> TrialRecord:
    """The MMG KVLCC2 (seatrial.physics.mmg, full scale) under :class:`MMGAutopilot` with
    set-course changes (``sea=None``: no waves, no sensor noise). The sea state's wave-frequency
    yaw is added to the gyro (and its rate to the rate of turn) as in seatrial.sim.simulate; its
    low-frequency disturbance has no MMG counterpart here (the MMG ship feels no wind or current): the ship's own asymmetry is the
    bias the grey box must absorb. kp [rad/rad], kd [s]; the record's truth has the set course."""
    from seatrial.physics import mmg
    from seatrial.physics.imo import STEERING_RATE_DEG_S
    from seatrial.physics.units import KNOT
    from seatrial.sim.simulate import sensor_readings

    rng = np.random.default_rng() if rng is None else rng
    changes = course_change_schedule(duration_s, n_changes, amplitude_deg, rng)
    kw = sea_state_kwargs(sea or "calm", rng)
    if sea is None:  # no wave-frequency yaw and no sensor noise: the ship's own response
        kw["wave_yaw_amp_deg"] = 0.0
    periods = np.asarray(kw["wave_periods_s"])
    amps = np.full(periods.size, kw["wave_yaw_amp_deg"] / periods.size)
    phases = rng.uniform(0, 2 * np.pi, periods.size)
    om = 2 * np.pi / periods

    def wave_deg(t):
        t = np.asarray(t, dtype=float)
        return (amps[:, None] * np.sin(om[:, None] * t[None] + phases[:, None])).sum(axis=0)

    def wave_rate(t):
        t = np.asarray(t, dtype=float)
        return (amps[:, None] * om[:, None] * np.cos(om[:, None] * t[None] + phases[:, None])).sum(axis=0)

    psi0 = math.radians(course_deg)

    def set_course(t):
        return psi0 + math.radians(sum(dc for tc, dc in changes if t >= tc - 1e-9))

    noise = rng.normal(0.0, math.radians(0.05 if sea else 0.0), int(duration_s / control_dt_s) + 2)
    ap = MMGAutopilot(kp, kd, control_dt_s, set_course, lambda t: math.radians(float(wave_deg([t])[0])), noise)
    U0 = (speed_kn or mmg.DESIGN_SPEED_KN) * KNOT
    run = mmg.simulate(mmg.KVLCC2, u0=U0, duration_s=duration_s, dt_out=1.0 / rate_hz, controller=ap,
                       rudder_rate_rad_s=math.radians(STEERING_RATE_DEG_S), psi0=psi0)
    psi = np.degrees(run.psi) + wave_deg(run.t)
    r = np.degrees(run.r) + wave_rate(run.t)
    noise_kw = dict(heading_noise_deg=0.05, heading_quant_deg=0.1, rudder_noise_deg=0.05, rudder_quant_deg=0.1,
                    rot_noise=0.5, rot_quant=0.1, speed_noise_kn=0.02) if sea else dict(
        heading_noise_deg=0.0, heading_quant_deg=0.0, rudder_noise_deg=0.0, rudder_quant_deg=0.0, rot_noise=0.0,
        rot_quant=0.0, speed_noise_kn=0.0)
    heading, rud, rot, sog, cog, lat, lon = sensor_readings(run.t, psi, r, np.degrees(run.delta), run.speed, rng,
                                                     start_pos=(54.0, 7.0), **noise_kw)
    set_h = np.array([math.degrees(set_course(t)) for t in run.t])
    truth = {"kind": "course_keeping", "model": "MMG KVLCC2 (Yasukawa & Yoshimura 2015)", "kp": kp, "kd": kd,
             "course_changes": [[a, b] for a, b in changes], "sea_state": sea, "speed_mps": float(run.speed.mean()),
             "approach_speed_mps": float(U0), "n_P_rps": run.n_P}
    return TrialRecord(t=run.t, start=DEFAULT_START, heading_deg=heading, rudder_deg=rud, rot_deg_min=rot,
                       speed_kn=sog, cog_deg=cog, lat_deg=lat, lon_deg=lon, heading_sim_deg=psi,
                       rudder_sim_deg=np.degrees(run.delta), yaw_rate_sim_deg_s=r, truth=truth,
                       set_heading_deg=np.mod(set_h, 360.0))
