"""Logged trials of the MMG KVLCC2 model (seatrial.physics.mmg): zigzags as canonical
frames, as TrialRecords for the raw writers, and as a small raw archive.

The physics is seatrial.physics.mmg (independent of the Nomoto simulator); the sensors
(noise, quantisation, wrapped compass heading, ROT in deg/min, dead-reckoned position)
and the raw formats are the project's own: seatrial.sim.simulate (TrialRecord and its
sensor helpers ``sensor_readings`` / ``track_by_dead_reckoning``) and seatrial.sim.rawwriters. So an MMG
trial is logged exactly as a seatrial.sim.simulate trial would be, only the ship differs.

Scale: ``scale`` = lambda (1 = the 320 m ship; 45.7 = the 7 m SIMMAN/MARIN model). The
model is Froude-scaled (seatrial.physics.mmg.MMGShip.scaled): speed / sqrt(lambda), steering
gear 2.32 deg/s * sqrt(lambda); ``duration_s`` and ``rate_hz`` are in the model's own time.
"""

from __future__ import annotations

import math
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from seatrial.physics import mmg
from seatrial.physics.imo import STEERING_RATE_DEG_S
from seatrial.physics.units import KNOT
from seatrial.sim.rawwriters import WRITERS, write_sidecar, write_vessel_toml
from seatrial.sim.simulate import DEFAULT_START, TrialRecord, sensor_readings, track_by_dead_reckoning

__all__ = ["DEFAULT_NOISE", "NO_NOISE", "kvlcc2", "mmg_turning_run", "mmg_zigzag", "mmg_zigzag_record",
           "mmg_zigzag_run", "record_frame", "run_record", "vessel_dict", "write_mmg_trial"]

# sensor noise of seatrial.sim.simulate.simulate_zigzag_record's defaults (1 sigma; resolutions)
DEFAULT_NOISE = dict(heading_noise_deg=0.05, heading_quant_deg=0.1, rudder_noise_deg=0.05,
                     rudder_quant_deg=0.1, rot_noise=0.5, rot_quant=0.1, speed_noise_kn=0.02)
NO_NOISE = dict(heading_noise_deg=0.0, heading_quant_deg=0.0, rudder_noise_deg=0.0,
                rudder_quant_deg=0.0, rot_noise=0.0, rot_quant=0.0, speed_noise_kn=0.0)


def kvlcc2(scale: float = 1.0) -> mmg.MMGShip:
    """KVLCC2 at 1/``scale`` (1 = full scale)."""
    return mmg.KVLCC2 if scale == 1.0 else mmg.KVLCC2.scaled(scale)


def mmg_zigzag_run(rudder_deg: float, trigger_deg: float | None = None, first_side: int = 1, *,
                   duration_s: float | None = None, rate_hz: float = 10.0, scale: float = 1.0,
                   speed_kn: float = mmg.DESIGN_SPEED_KN, approach_s: float | None = None,
                   start_heading_deg: float = 0.0, h_max: float | None = None) -> mmg.MMGRun:
    """The noise-free MMG zigzag (Kempf's rule, rate-limited gear, constant n_P).

    speed_kn [kn]: full-scale approach speed (the model runs at speed / sqrt(scale)).
    duration_s [s]: default 900 s full scale (15 min), Froude-scaled.
    approach_s [s]: straight run before the first execute, default 30 s full scale.
    """
    ship = kvlcc2(scale)
    root = math.sqrt(scale)
    trig = rudder_deg if trigger_deg is None else trigger_deg
    if not rudder_deg > 0 or not trig > 0:
        raise ValueError(f"Parameters `rudder_deg`, `trigger_deg`: must be > 0, got {rudder_deg}, {trig}")
    duration = 900.0 / root if duration_s is None else float(duration_s)
    approach = 30.0 / root if approach_s is None else float(approach_s)
    psi0 = math.radians(start_heading_deg)
    ctrl = mmg.kempf_controller(math.radians(rudder_deg), math.radians(trig), int(first_side), psi0, approach)
    return mmg.simulate(ship, u0=speed_kn * KNOT / root, duration_s=duration, dt_out=1.0 / rate_hz,
                        controller=ctrl, rudder_rate_rad_s=math.radians(STEERING_RATE_DEG_S) * root,
                        psi0=psi0, h_max=h_max)


def mmg_turning_run(rudder_deg: float = 35.0, side: int = 1, *, duration_s: float | None = None,
                    rate_hz: float = 2.0, scale: float = 1.0, speed_kn: float = mmg.DESIGN_SPEED_KN,
                    approach_s: float | None = None) -> mmg.MMGRun:
    """Turning circle (IMO MSC.137(76) §4.1): straight approach, then ``side * rudder_deg``
    held. duration_s default 1200 s full scale, approach 10 s, both Froude-scaled.
    :func:`seatrial.physics.mmg.turning_indices` gives advance and tactical diameter."""
    if side not in (1, -1):
        raise ValueError(f"Parameter `side`: +1 (starboard) or -1 (port), got {side}")
    ship = kvlcc2(scale)
    root = math.sqrt(scale)
    approach = 10.0 / root if approach_s is None else float(approach_s)
    order = side * math.radians(rudder_deg)
    return mmg.simulate(ship, u0=speed_kn * KNOT / root,
                        duration_s=1200.0 / root if duration_s is None else float(duration_s),
                        dt_out=1.0 / rate_hz, controller=lambda t, psi, cmd: 0.0 if t < approach else order,
                        rudder_rate_rad_s=math.radians(STEERING_RATE_DEG_S) * root)


def run_record(run: mmg.MMGRun, rng: np.random.Generator, noise: dict | None, *,
               start: datetime = DEFAULT_START, start_pos=(54.0, 7.0), truth: dict | None = None) -> TrialRecord:
    """A TrialRecord (what the loggers record) of an MMG run, via seatrial.sim.simulate's sensors.

    Heading, rudder, ROT and speed get seatrial.sim.simulate's noise and quantisation; course over
    ground and the position are the true ones of midship (heading + drift angle), not the heading.
    """
    nz = dict(NO_NOISE if noise is None else {**DEFAULT_NOISE, **noise})
    psi = np.degrees(run.psi)
    r = np.degrees(run.r)
    speed = run.speed
    heading, rud, rot, sog, _, _, _ = sensor_readings(run.t, psi, r, np.degrees(run.delta), speed, rng,
                                               start_pos=start_pos, **nz)
    course = np.degrees(run.course)
    lat, lon = track_by_dead_reckoning(run.t, course, speed, *start_pos)
    th = {"kind": "zigzag", "model": "MMG KVLCC2 (Yasukawa & Yoshimura 2015)", "n_P_rps": run.n_P,
          "execute_times_s": run.execute_times_s.tolist(), "trigger_times_s": run.trigger_times_s.tolist(),
          "speed_mps": float(speed.mean()), "approach_speed_mps": float(speed[0]), "noise": nz}
    th.update(truth or {})
    return TrialRecord(t=run.t, start=start, heading_deg=heading, rudder_deg=rud, rot_deg_min=rot,
                       speed_kn=sog, cog_deg=np.mod(course, 360.0), lat_deg=lat, lon_deg=lon,
                       heading_sim_deg=psi, rudder_sim_deg=np.degrees(run.delta), yaw_rate_sim_deg_s=r,
                       truth=th)


def record_frame(rec: TrialRecord) -> pd.DataFrame:
    """The canonical frame (schemas/columns.toml) of a logged record, as ingest would build it
    from the raw file: heading unwrapped, ROT -> deg/s, speed over ground = through water
    (no current in the model), UTC timestamps."""
    n = rec.t.size
    ts = pd.DatetimeIndex(rec.unix_ms.astype("datetime64[ms]").astype("datetime64[us]"), tz="UTC")
    speed = rec.speed_kn * KNOT
    return pd.DataFrame({
        "t": rec.t - rec.t[0], "timestamp": ts,
        "heading_deg": np.unwrap(rec.heading_deg, period=360.0),
        "rudder_deg": rec.rudder_deg, "yaw_rate_deg_s": rec.rot_deg_min / 60.0,
        "yaw_rate_derived": np.zeros(n, dtype=bool),
        "speed_mps": speed, "sog_mps": speed.copy(), "stw_mps": speed.copy(),
        "cog_deg": rec.cog_deg, "lat_deg": rec.lat_deg, "lon_deg": rec.lon_deg,
        "x_m": np.full(n, np.nan), "y_m": np.full(n, np.nan),  # NMEA logs no local positions, no u, v
        "u_mps": np.full(n, np.nan), "v_mps": np.full(n, np.nan),
        "set_heading_deg": np.full(n, np.nan),  # a zigzag is steered by hand, no autopilot set heading
        "gap_before": np.zeros(n, dtype=bool),
        **{c: np.full(n, np.nan) for c in ("wind_rel_speed_mps", "wind_rel_angle_deg", "wind_true_speed_mps",
                                           "wind_true_dir_deg")},  # no wind in the MMG model
    })


def mmg_zigzag_record(rudder_deg: float, trigger_deg: float | None = None, first_side: int = 1,
                      duration_s: float | None = None, rate_hz: float = 10.0, scale: float = 1.0,
                      seed=None, noise: dict | None = DEFAULT_NOISE, **kw) -> TrialRecord:
    """Logged MMG zigzag as a seatrial.sim.simulate.TrialRecord (for seatrial.sim.rawwriters)."""
    run = mmg_zigzag_run(rudder_deg, trigger_deg, first_side, duration_s=duration_s, rate_hz=rate_hz,
                         scale=scale, **kw)
    trig = rudder_deg if trigger_deg is None else trigger_deg
    return run_record(run, np.random.default_rng(seed), noise,
                      truth={"rudder_deg": float(rudder_deg), "trigger_deg": float(trig),
                             "first_side": int(first_side), "scale_ratio": float(scale)})


def mmg_zigzag(rudder_deg: float, trigger_deg: float | None = None, first_side: int = 1,
               duration_s: float | None = None, rate_hz: float = 10.0, scale: float = 1.0,
               seed=None, noise: dict | None = DEFAULT_NOISE, **kw) -> pd.DataFrame:
    """Logged MMG KVLCC2 zigzag as a canonical frame (like an ingested seatrial.sim.simulate trial).

    rudder_deg, trigger_deg [deg] (10/10, 20/20, ...); first_side +1 starboard, -1 port;
    duration_s [s] and rate_hz [Hz] in the model's time; scale lambda; seed for the sensor
    noise; noise: overrides of DEFAULT_NOISE (None: no noise and no quantisation).
    """
    return record_frame(mmg_zigzag_record(rudder_deg, trigger_deg, first_side, duration_s, rate_hz,
                                          scale, seed, noise, **kw))


def vessel_dict(scale: float = 1.0, vessel_id: str = "kvlcc2-mmg") -> dict:
    """vessel.toml of the (scaled) KVLCC2 as the MMG model sees it."""
    ship = kvlcc2(scale)
    return {"id": vessel_id, "name": f"KVLCC2 MMG model (Yasukawa & Yoshimura 2015), 1/{scale:g}",
            "hull_form": "tanker", "lpp_m": round(ship.L, 4), "beam_m": round(ship.B, 4),
            "draught_m": round(ship.d, 4), "block_coefficient": mmg.BLOCK_COEFFICIENT,
            "speed_kn": round(mmg.DESIGN_SPEED_KN / math.sqrt(scale), 4),
            "rudder_area_m2": round(ship.A_R, 6), "propeller_diameter_m": round(ship.D_P, 5),
            "wake_fraction": ship.w_P0, "thrust_deduction": ship.t_P, "rudder_sign": "starboard",
            "scale_ratio": float(scale)}


def write_mmg_trial(folder, trial_id: str, rudder_deg: float, trigger_deg: float | None = None,
                    first_side: int = 1, *, fmt: str = "nmea_tag", duration_s: float | None = None,
                    rate_hz: float = 10.0, scale: float = 1.0, seed=None, noise: dict | None = DEFAULT_NOISE,
                    vessel_id: str | None = None, start: datetime = DEFAULT_START, **kw) -> Path:
    """Write one MMG zigzag as a raw trial ``folder/<trial_id>.<ext>`` (seatrial.sim.rawwriters
    format ``fmt``) with its sidecar, and ``folder/vessel.toml`` when absent. Returns the path.
    ``folder`` is a vessel folder of an archive (its name is the vessel id)."""
    if fmt not in WRITERS:
        raise ValueError(f"Parameter `fmt`: unknown {fmt!r}; known: {sorted(WRITERS)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    vt = folder / "vessel.toml"
    if not vt.exists():
        write_vessel_toml(vt, vessel_dict(scale, vessel_id or folder.name),
                          header="MMG 3-DOF model of KVLCC2, seatrial.sim.mmg_trials.write_mmg_trial")
    rec = mmg_zigzag_record(rudder_deg, trigger_deg, first_side, duration_s, rate_hz, scale, seed, noise,
                            **kw)
    rec = TrialRecord(**{**rec.__dict__, "start": start})
    fn, ext = WRITERS[fmt]
    path = folder / f"{trial_id}.{ext}"
    fn(path, rec)
    trig = rudder_deg if trigger_deg is None else trigger_deg
    write_sidecar(folder / f"{trial_id}.toml", {
        "kind": "zigzag", "rudder_deg": float(rudder_deg), "trigger_deg": float(trig),
        "first_side": "starboard" if first_side > 0 else "port",
        "format": "bridgelog_eu" if fmt == "bridgelog_eu" else None, "date": start.date().isoformat(),
        "notes": "MMG KVLCC2 simulation (seatrial.sim.mmg_trials)"})
    return path
