"""A sea-trial day in one continuous log: the MMG KVLCC2 ship through a day's programme.

Issue #21 item 7. Real trial recorders log a whole day in one file: speed runs, turning circles
both ways, 10/10 and 20/20 zigzags both sides, hours of course keeping. :func:`simulate_trial_day`
runs the independent MMG model of KVLCC2 (seatrial.physics.mmg, docs/mmg.md) through such a
programme in one continuous simulation, each step continuing from the last one's state (one ship,
one track, one clock); :func:`write_trial_day` writes it as one raw log with the existing writers
(seatrial.sim.rawwriters), :func:`write_manoeuvre_files` the same manoeuvres cut into one file
each with its sidecar (kind, angles, first side), as a crew logging each run separately would.

The programme (:data:`DAY_PROGRAMME`, full scale, each step a :class:`Step`):

- approaches: the autopilot holds a course at the test speed, long enough for the speed to
  settle after the previous manoeuvre (the MMG ship regains its speed slowly after a turn);
- turning circles at 35° to starboard and to port (IMO MSC.137(76) §4.2.2), the rudder held
  until the heading has changed 540° (the last 90° of it steady: docs/conventions.md §8);
- zigzags 10/10 and 20/20, each side first, with Kempf's rule (seatrial.physics.mmg.KempfZigzag),
  ended after the seventh execute, where the next reversal would come;
- course keeping: the autopilot in a seaway (a wave yaw on the heading it reads);
- a speed change: the propeller revolutions set for a lower speed, under the autopilot;
- hand steering between manoeuvres: a helmsman brings the ship to the next course with rudder
  orders in whole 5° steps, one every few seconds.

The truth of each manoeuvre is in :class:`Manoeuvre`: its stretch of the day, its angles, and for
a turning circle the MMG truth computed directly from the model state (:func:`turning_truth`:
midship positions, heading, u, v_m, r of the state, not the logged track). Every log has a small
wave yaw (:data:`WAVE_YAW_DEG`) on the logged heading and what the autopilot reads, and the
sensor noise and resolution of seatrial.sim.simulate.

Positions are written from the state's midship x (north), y (east) by
seatrial.physics.turning.local_to_geodetic (WGS84, exact inverse of what the turning stage reads).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import TypedDict

import numpy as np

from seatrial.physics import mmg
from seatrial.physics import turning as tp
from seatrial.physics.hasegawa import default_pd_gains
from seatrial.physics.imo import STEERING_RATE_DEG_S, zigzag_label
from seatrial.physics.units import KNOT
from seatrial.sim.mmg_trials import DEFAULT_NOISE, NO_NOISE, kvlcc2, vessel_dict
from seatrial.sim.rawwriters import WRITERS, write_sidecar, write_vessel_toml
from seatrial.sim.simulate import TrialRecord, sensor_readings

__all__ = ["APPROACH_KEEP_S", "AUTOPILOT_DT_S", "AUTOPILOT_K_PRIME", "AUTOPILOT_T_PRIME", "DAY_PROGRAMME", "DAY_START",
           "HAND_DT_S", "HAND_LIMIT_DEG", "HAND_MIDSHIPS_S", "HAND_STEP_DEG", "H_MAX_S", "Manoeuvre", "START_POSITION",
           "STRETCH_KIND", "Step", "Stretch", "TURN_HEADING_DEG", "TrialDay", "WAVE_PERIODS_S", "WAVE_YAW_DEG",
           "ZIGZAG_EXECUTES", "day_record", "simulate_trial_day", "turning_truth", "write_manoeuvre_files",
           "write_trial_day"]

DAY_START = datetime(2026, 5, 4, 7, 0, 0, tzinfo=timezone.utc)
START_POSITION = (54.2, 7.6)  # lat, lon [deg] of the day's first fix (German Bight)
#: the wave yaw on the logged heading and on the autopilot's input: amplitude [deg] of each
#: component and periods [s] (a light seaway; seatrial.sim.simulate's course keeping uses 0.4 deg)
WAVE_YAW_DEG = 0.15
WAVE_PERIODS_S = (8.0, 9.5, 11.0)
#: the ship's nondimensional Nomoto indices the autopilot gains are designed for (MMG KVLCC2 20/20
#: and 10/10 fits: K' 1.0-2.2, T' 1.6-4.1, docs/mmg.md; a middle value)
AUTOPILOT_K_PRIME, AUTOPILOT_T_PRIME = 1.5, 3.0
AUTOPILOT_DT_S = 1.0  # the autopilot's control interval [s] (full scale)
#: the helmsman: rudder orders in HAND_STEP_DEG steps every HAND_DT_S [s], at most HAND_LIMIT_DEG
HAND_STEP_DEG, HAND_DT_S, HAND_LIMIT_DEG = 5.0, 6.0, 20.0
#: ... after the rudder held amidships for this long [s], full scale (the helmsman takes over)
HAND_MIDSHIPS_S = 30.0
#: the zigzags end after this many executes, before the next reversal (three full periods, detect.CHARACTERISTIC_PERIODS 2, 3)
ZIGZAG_EXECUTES = 8
#: a turning circle holds its rudder until the heading has changed this much [deg]
TURN_HEADING_DEG = 540.0
#: a manoeuvre's own log (and stretch) starts this long before its first rudder order [s], full
#: scale: the end of its approach, after the autopilot has brought the ship to the course
APPROACH_KEEP_S = 300.0
#: the RK4 step at full scale [s] (Froude-scaled): the day is hours long; docs/mmg.md measured the
#: 20/20 zigzag's convergence at h = 0.4, 0.2, 0.1 s: 1.3e-4, 4.0e-5, 6.8e-6 deg
H_MAX_S = 0.5


@dataclass(frozen=True)
class Step:
    """One step of the programme (full-scale seconds and knots; ``course_deg`` relative to the
    day's first course, in the direction the ship goes on).

    kind: 'approach' (autopilot, ``duration_s``), 'turning' (``side``, ``rudder_deg``),
    'zigzag' (``rudder_deg``, ``trigger_deg``, ``side`` = first side), 'course_keeping'
    (autopilot in the seaway, ``duration_s``), 'speed_change' (autopilot at ``speed_kn``,
    ``duration_s``), 'hand' (helmsman to ``course_deg``, ``duration_s``)."""

    kind: str
    duration_s: float = 0.0
    course_deg: float | None = None
    side: int = 1
    rudder_deg: float = 0.0
    trigger_deg: float = 0.0
    speed_kn: float | None = None


DAY_PROGRAMME: tuple[Step, ...] = (
    Step("approach", 300.0, course_deg=0.0),
    Step("turning", side=1, rudder_deg=35.0),
    Step("hand", 400.0, course_deg=90.0),
    Step("approach", 1500.0, course_deg=90.0),
    Step("turning", side=-1, rudder_deg=35.0),
    Step("hand", 400.0, course_deg=0.0),
    Step("approach", 1500.0, course_deg=0.0),
    Step("zigzag", side=1, rudder_deg=10.0, trigger_deg=10.0),
    Step("hand", 240.0, course_deg=0.0),
    Step("approach", 1200.0, course_deg=0.0),
    Step("zigzag", side=-1, rudder_deg=10.0, trigger_deg=10.0),
    Step("hand", 240.0, course_deg=0.0),
    Step("approach", 1200.0, course_deg=0.0),
    Step("zigzag", side=1, rudder_deg=20.0, trigger_deg=20.0),
    Step("hand", 240.0, course_deg=0.0),
    Step("approach", 1200.0, course_deg=0.0),
    Step("zigzag", side=-1, rudder_deg=20.0, trigger_deg=20.0),
    Step("hand", 240.0, course_deg=270.0),
    Step("course_keeping", 1800.0, course_deg=270.0),
    Step("speed_change", 1200.0, course_deg=270.0, speed_kn=12.0),
)

#: what each step kind is as a stretch of the record (docs/conventions.md §4: approach, zigzag,
#: turning, course keeping, other)
STRETCH_KIND = {"approach": "approach", "turning": "turning", "zigzag": "zigzag",
                "course_keeping": "course_keeping", "speed_change": "other", "hand": "other"}


@dataclass(frozen=True)
class Stretch:
    """One step as it ran: its stretch of the day [s] (first and last sample), the step, and its
    kind as a stretch of the record (STRETCH_KIND)."""

    kind: str
    t_start_s: float
    t_end_s: float
    step: Step


@dataclass(frozen=True)
class Manoeuvre:
    """A manoeuvre of the day, as the segmentation should find it and as
    :func:`write_manoeuvre_files` writes it: ``name`` (file stem), ``kind`` ('turning',
    'zigzag', 'course_keeping'), ``label`` (zigzag: '10/10'; turning: '35'), ``side`` (+1
    starboard first / to starboard, -1 port; 0 for course keeping), ``rudder_deg``,
    ``trigger_deg``, its stretch ``t_start_s`` (the approach's start, for a manoeuvre after
    an approach) .. ``t_end_s`` [s], ``t_execute_s`` the first rudder order [s], and the
    ``truth`` (a turning circle's :func:`turning_truth`)."""

    name: str
    kind: str
    label: str | None
    side: int
    rudder_deg: float | None
    trigger_deg: float | None
    t_start_s: float
    t_execute_s: float | None
    t_end_s: float
    truth: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TrialDay:
    """The day: the MMG state (``run``, on the log's grid), the logged record, the stretches and
    the manoeuvres, the ship and its scale."""

    run: mmg.MMGRun
    record: TrialRecord
    stretches: tuple[Stretch, ...]
    manoeuvres: tuple[Manoeuvre, ...]
    ship: mmg.MMGShip
    scale: float


# --------------------------------------------------------------------------- controllers
def _wave_yaw(t, amp_deg: float, phases):
    """The wave yaw [deg] at t [s]: components of ``amp_deg`` [deg] with (period [s], phase [rad])
    ``phases`` (the periods WAVE_PERIODS_S, Froude-scaled by the caller)."""
    t = np.asarray(t, dtype=float)
    return sum((amp_deg * np.sin(2.0 * np.pi * t / p + ph) for p, ph in phases), np.zeros_like(t))


class _Autopilot:
    """PD autopilot, updated every ``dt`` [s]: delta = -kp (psi_read - course) - kd r, within
    +-35 deg, psi_read the heading it reads (true heading + wave yaw: the rudder works in the
    seaway), r the yaw rate of the true heading (a rate gyro's, low-passed: an autopilot does not
    chase the wave yaw's rate). ``t0`` [s]: the day's time at the step's start."""

    def __init__(self, course_rad, kp, kd_s, dt, t0, waves, limit_rad=math.radians(35.0)):
        self.course, self.kp, self.kd, self.dt, self.t0 = course_rad, kp, kd_s, dt, t0
        self.waves, self.limit = waves, limit_rad
        self.next_t, self.prev, self.cmd = -math.inf, None, None

    def __call__(self, t, psi, cmd):
        if self.cmd is None:
            self.cmd = cmd
        if t + 1e-9 >= self.next_t:
            td = self.t0 + t
            read = psi + math.radians(float(self.waves(td)))
            r = 0.0 if self.prev is None else (psi - self.prev[1]) / max(td - self.prev[0], 1e-9)
            self.prev = (td, psi)
            self.cmd = float(np.clip(-self.kp * (read - self.course) - self.kd * r, -self.limit, self.limit))
            self.next_t = t + self.dt
        return self.cmd


class _Helmsman(_Autopilot):
    """Hand steering: the same PD law with a slower rate, orders rounded to HAND_STEP_DEG and
    limited to HAND_LIMIT_DEG; for the first HAND_MIDSHIPS_S the order is midships, ending the
    manoeuvre before (a zigzag ends with the rudder amidships; a full order to the other side at
    the zigzag's trigger would be one more reversal of its pattern, seatrial.segment)."""

    def __call__(self, t, psi, cmd):
        if t < HAND_MIDSHIPS_S * self.dt / HAND_DT_S:  # (dt is HAND_DT_S Froude-scaled)
            super().__call__(t, psi, cmd)
            self.cmd = 0.0
            return self.cmd
        new = super().__call__(t, psi, cmd)
        step = math.radians(HAND_STEP_DEG)
        lim = math.radians(HAND_LIMIT_DEG)
        self.cmd = float(np.clip(round(new / step) * step, -lim, lim))
        return self.cmd


class _Zigzag:
    """Kempf's zigzag (seatrial.physics.mmg.KempfZigzag) entered from the autopilot's rudder: the
    first execute at t = 0 whatever the rudder was, then the reversals at the triggers."""

    def __init__(self, kempf: mmg.KempfZigzag):
        self.kempf, self.started = kempf, False

    def __call__(self, t, psi, cmd):
        if not self.started:
            self.started = True
            return self.kempf.first_side * self.kempf.rudder_rad
        return self.kempf(t, psi, cmd)

    def locate(self, t0, psi_0, t1, psi_1, cmd):
        return self.kempf.locate(t0, psi_0, t1, psi_1, cmd) if self.started else None


class _Hold:
    """A turning circle's rudder: ``order`` [rad] from t = 0."""

    def __init__(self, order):
        self.order = order

    def __call__(self, t, psi, cmd):
        return self.order


# --------------------------------------------------------------------------- the simulation
class _RunArgs(TypedDict):
    """The keyword arguments of :func:`seatrial.physics.mmg.simulate` every step of the day shares."""

    u0: float
    dt_out: float
    rudder_rate_rad_s: float
    state0: tuple[float, ...]
    delta0: float
    h_max: float


def _concat(parts: list[mmg.MMGRun], dt: float) -> mmg.MMGRun:
    """The pieces (each starting where the last ended, first sample dropped) as one run."""
    keys = ("u", "vm", "r", "psi", "x", "y", "delta", "delta_cmd")
    cols = {k: np.concatenate([getattr(parts[0], k)] + [getattr(p, k)[1:] for p in parts[1:]]) for k in keys}
    n = cols["u"].size
    return mmg.MMGRun(t=np.arange(n) * dt, **cols, n_P=parts[0].n_P, execute_times_s=np.zeros(0),
                      trigger_times_s=np.zeros(0))


def _cut(run: mmg.MMGRun, i: int) -> mmg.MMGRun:
    """The run's samples 0..i."""
    return replace(run, **{k: getattr(run, k)[:i + 1] for k in ("t", "u", "vm", "r", "psi", "x", "y", "delta",
                                                                 "delta_cmd")})


def _until(ship, controller, done, *, chunk_s: float, limit_s: float, state0, delta0, dt_out, **kw) -> mmg.MMGRun:
    """:func:`seatrial.physics.mmg.simulate` in chunks of ``chunk_s`` [s] (each continuing the last
    one's state, the controller's own state kept) until ``done(run)`` gives the index of the
    run's last sample; the run cut there (executes and triggers in the run's own time)."""
    parts, t0, execs, trigs = [], 0.0, [], []
    state, delta, cmd = state0, delta0, None
    while True:
        piece = mmg.simulate(ship, duration_s=chunk_s, dt_out=dt_out, controller=controller, state0=state,
                             delta0=delta, cmd0=cmd, **kw)
        execs += (t0 + piece.execute_times_s).tolist()
        trigs += (t0 + piece.trigger_times_s).tolist()
        parts.append(piece)
        run = replace(_concat(parts, dt_out), execute_times_s=np.asarray(execs), trigger_times_s=np.asarray(trigs))
        i = done(run)
        if i is not None:
            return _cut(run, i)
        t0 = float(run.t[-1])
        if t0 >= limit_s:
            raise ValueError(f"the step did not end within {limit_s:g} s")
        state = (float(run.u[-1]), float(run.vm[-1]), float(run.r[-1]), float(run.psi[-1]), float(run.x[-1]),
                 float(run.y[-1]))
        delta, cmd = float(run.delta[-1]), float(run.delta_cmd[-1])


def _near(target_rad: float, psi: float) -> float:
    """The direction ``target_rad`` unwrapped next to the heading ``psi`` [rad]."""
    return psi + ((target_rad - psi + math.pi) % (2 * math.pi) - math.pi)


def simulate_trial_day(programme: tuple[Step, ...] = DAY_PROGRAMME, *, rate_hz: float = 2.0, scale: float = 1.0,
                       speed_kn: float = mmg.DESIGN_SPEED_KN, start_heading_deg: float = 20.0,
                       seed: int = 0, noise: dict | None = DEFAULT_NOISE, wave_yaw_deg: float = WAVE_YAW_DEG,
                       start: datetime = DAY_START, start_pos: tuple[float, float] = START_POSITION) -> TrialDay:
    """The MMG KVLCC2 ship through ``programme`` in one continuous simulation, logged.

    Parameters
    ----------
    programme : the steps (module docstring); durations in full-scale seconds
    rate_hz : float [Hz]  logging rate (in the model's time)
    scale : float [-]  lambda (1 = the 320 m ship); times and speeds Froude-scaled
    speed_kn : float [kn]  full-scale test speed of the approaches
    start_heading_deg : float [deg]  the day's first course
    seed : the sensor noise's and the wave phases' seed
    noise : seatrial.sim.mmg_trials.DEFAULT_NOISE overrides (None: no noise, no quantisation)
    wave_yaw_deg : float [deg]  amplitude of each wave-yaw component (0: calm)
    start : UTC datetime of the first sample; start_pos : (lat, lon) [deg] of the first fix

    Returns
    -------
    TrialDay (the manoeuvres' truth included).
    """
    ship = kvlcc2(scale)
    root = math.sqrt(scale)
    dt = 1.0 / rate_hz
    rng = np.random.default_rng([seed, 21])
    phases = [(p / root, float(rng.uniform(0, 2 * math.pi))) for p in WAVE_PERIODS_S]

    def waves(t):
        return _wave_yaw(t, wave_yaw_deg, phases)

    u_test = speed_kn * KNOT / root
    n_test = mmg.propeller_revolution(ship, u_test)
    K = AUTOPILOT_K_PRIME * u_test / ship.L
    T = AUTOPILOT_T_PRIME * ship.L / u_test
    kp, kd = default_pd_gains(K, T)
    gear = math.radians(STEERING_RATE_DEG_S) * root
    h_max = H_MAX_S / root
    base = math.radians(start_heading_deg)
    state = (u_test, 0.0, 0.0, base, 0.0, 0.0)
    delta, n_P = 0.0, n_test
    parts: list[mmg.MMGRun] = []
    stretches: list[Stretch] = []
    t_now = 0.0
    events: list[dict] = []
    ctrl: _Autopilot | _Zigzag
    for step in programme:
        course = None if step.course_deg is None else _near(base + math.radians(step.course_deg), state[3])
        common = _RunArgs(u0=u_test, dt_out=dt, rudder_rate_rad_s=gear, state0=state, delta0=delta, h_max=h_max)
        info: dict = {}
        if step.kind in ("approach", "course_keeping", "speed_change", "hand"):
            if step.kind == "speed_change":
                if step.speed_kn is None:
                    raise ValueError("Parameter `programme`: a 'speed_change' step needs its speed_kn")
                n_P = mmg.propeller_revolution(ship, step.speed_kn * KNOT / root)
            cls = _Helmsman if step.kind == "hand" else _Autopilot
            ctrl = cls(course, kp, kd * (0.5 if step.kind == "hand" else 1.0),
                       (HAND_DT_S if step.kind == "hand" else AUTOPILOT_DT_S) / root, t_now, waves)
            run = mmg.simulate(ship, duration_s=step.duration_s / root, controller=ctrl, n_P=n_P, **common)
        elif step.kind == "turning":
            order = step.side * math.radians(step.rudder_deg)
            psi_0 = state[3]

            def held(run, psi_0=psi_0, side=step.side):  # the hold ends at the first sample past TURN_HEADING_DEG
                hit = np.flatnonzero(side * (run.psi - psi_0) >= math.radians(TURN_HEADING_DEG))
                return int(hit[0]) if hit.size else None

            run = _until(ship, _Hold(order), held, n_P=n_P, chunk_s=600.0 / root, limit_s=4000.0 / root, **common)
            info = {"t_order_s": t_now}
        elif step.kind == "zigzag":
            ctrl = _Zigzag(mmg.KempfZigzag(math.radians(step.rudder_deg), math.radians(step.trigger_deg),
                                           step.side, state[3], 0.0))

            def ended(run):  # the last sample before the reversal after ZIGZAG_EXECUTES would be ordered
                ex = run.execute_times_s
                return (int(np.searchsorted(run.t, ex[ZIGZAG_EXECUTES], side="right")) - 1
                        if ex.size > ZIGZAG_EXECUTES else None)

            run = _until(ship, ctrl, ended, n_P=n_P, chunk_s=600.0 / root, limit_s=6000.0 / root, **common)
            ex = run.execute_times_s
            info = {"t_order_s": t_now + float(ex[0]), "execute_times_s": (t_now + ex[:ZIGZAG_EXECUTES]).tolist()}
        else:
            raise ValueError(f"Parameter `programme`: unknown step kind {step.kind!r}")
        parts.append(run)
        t_end = t_now + float(run.t[-1])
        stretches.append(Stretch(STRETCH_KIND[step.kind], t_now, t_end, step))
        events.append(info)
        state = (float(run.u[-1]), float(run.vm[-1]), float(run.r[-1]), float(run.psi[-1]), float(run.x[-1]),
                 float(run.y[-1]))
        delta = float(run.delta[-1])
        t_now = t_end
    day = _concat(parts, dt)
    record = day_record(day, rng, noise, waves, start=start, start_pos=start_pos)
    manoeuvres = _manoeuvres(day, stretches, events, ship, scale)
    return TrialDay(run=day, record=record, stretches=tuple(stretches), manoeuvres=manoeuvres, ship=ship,
                    scale=float(scale))


def day_record(run: mmg.MMGRun, rng: np.random.Generator, noise: dict | None, waves, *,
               start: datetime = DAY_START, start_pos: tuple[float, float] = START_POSITION) -> TrialRecord:
    """What the loggers record of a run: heading (with the wave yaw), rudder, ROT and speed with
    seatrial.sim.simulate's sensors; course over ground and positions the true ones of midship
    (positions from the state's x, y by seatrial.physics.turning.local_to_geodetic)."""
    nz = dict(NO_NOISE if noise is None else {**DEFAULT_NOISE, **noise})
    wave = np.asarray(waves(run.t), dtype=float) * np.ones_like(run.t)
    psi = np.degrees(run.psi) + wave
    r = np.degrees(run.r) + np.gradient(wave, run.t)
    speed = run.speed
    heading, rud, rot, sog, _, _, _ = sensor_readings(run.t, psi, r, np.degrees(run.delta), speed, rng,
                                               start_pos=start_pos, **nz)
    lat, lon = tp.local_to_geodetic(run.x, run.y, *start_pos)
    return TrialRecord(t=run.t, start=start, heading_deg=heading, rudder_deg=rud, rot_deg_min=rot, speed_kn=sog,
                       cog_deg=np.mod(np.degrees(run.course), 360.0), lat_deg=lat, lon_deg=lon,
                       heading_sim_deg=psi, rudder_sim_deg=np.degrees(run.delta), yaw_rate_sim_deg_s=r,
                       truth={"kind": "trial_day", "model": "MMG KVLCC2 (Yasukawa & Yoshimura 2015)",
                              "noise": nz, "wave_yaw_deg": float(np.max(np.abs(wave))) if wave.size else 0.0})


def turning_truth(run: mmg.MMGRun, t_order_s: float, t_end_s: float, side: int, lpp_m: float) -> dict:
    """A turning circle's quantities computed directly from the MMG state (the independent truth).

    From the state's heading psi, midship positions x, y, u, v_m, r between the rudder order
    ``t_order_s`` and the hold's end ``t_end_s`` [s] (linear interpolation between samples):
    advance, transfer (at 90 deg), tactical diameter (180 deg) [m], the distance travelled to
    10 deg (the integral of U) [m]; over the steady turn, the last STEADY_ARC_DEG of heading
    change of the hold: the steady yaw rate mean(r) [deg/s], speed mean(U) [m/s], diameter
    2 mean(U) / mean(|r|) [m] (a steady circle: U = R r), speed loss 1 - mean(U)/U(order) [-],
    drift angle mean(side atan2(-v_m, u)) [deg]."""
    t = run.t
    sel = (t >= t_order_s - 1e-9) & (t <= t_end_s + 1e-9)
    tt, psi, x, y = t[sel], run.psi[sel], run.x[sel], run.y[sel]
    U, r = run.speed[sel], run.r[sel]
    beta = np.arctan2(-run.vm[sel], run.u[sel])
    p0 = float(np.interp(t_order_s, t, run.psi))
    x0, y0 = float(np.interp(t_order_s, t, run.x)), float(np.interp(t_order_s, t, run.y))
    turned = np.degrees(side * (psi - p0))
    c, s = math.cos(p0), math.sin(p0)

    def when(angle):
        j = int(np.argmax(turned >= angle))
        if turned[j] < angle:
            return math.nan
        return float(np.interp(angle, turned[j - 1:j + 1], tt[j - 1:j + 1]))

    def along_across(ts):
        dx, dy = float(np.interp(ts, tt, x)) - x0, float(np.interp(ts, tt, y)) - y0
        return dx * c + dy * s, side * (-dx * s + dy * c)

    t10, t90, t180 = when(10.0), when(90.0), when(180.0)
    adv, tra = along_across(t90)
    td = along_across(t180)[1]
    w = tt <= t10
    d10 = float(np.trapezoid(U[w], tt[w]) + U[w][-1] * (t10 - tt[w][-1]))
    start = turned.max() - tp.STEADY_ARC_DEG
    st = turned >= start
    r_s = float(np.mean(np.abs(r[st])))
    u_s = float(np.mean(U[st]))
    u0 = float(np.interp(t_order_s, t, run.speed))
    return {"advance_m": adv, "transfer_m": tra, "tactical_diameter_m": td, "initial_turning_distance_m": d10,
            "steady_start_deg": float(start), "steady_yaw_rate_deg_s": side * math.degrees(r_s),
            "steady_speed_mps": u_s, "steady_diameter_m": 2.0 * u_s / r_s, "speed_loss": 1.0 - u_s / u0,
            "drift_angle_deg": float(np.degrees(np.mean(side * beta[st]))), "approach_speed_mps": u0,
            "advance_over_l": adv / lpp_m, "tactical_diameter_over_l": td / lpp_m,
            "time_to_90_s": t90 - t_order_s, "time_to_180_s": t180 - t_order_s}


def _manoeuvres(run: mmg.MMGRun, stretches: list[Stretch], events: list[dict], ship, scale: float
                ) -> tuple[Manoeuvre, ...]:
    root = math.sqrt(scale)
    out = []
    counts: dict[str, int] = {}
    for i, st in enumerate(stretches):
        step = st.step
        if step.kind not in ("turning", "zigzag", "course_keeping"):
            continue
        prev = stretches[i - 1] if i > 0 else None
        t0 = (max(prev.t_start_s, st.t_start_s - APPROACH_KEEP_S * root)
              if prev is not None and prev.kind == "approach" and step.kind != "course_keeping" else st.t_start_s)
        side_name = "starboard" if step.side > 0 else "port"
        label: str | None
        if step.kind == "turning":
            label = f"{step.rudder_deg:g}"
            name = f"turn{step.rudder_deg:g}_{side_name}"
            truth = turning_truth(run, events[i]["t_order_s"], st.t_end_s, step.side, ship.L)
            out.append(Manoeuvre(name, "turning", label, step.side, step.rudder_deg, None, t0,
                                 events[i]["t_order_s"], st.t_end_s, truth))
        elif step.kind == "zigzag":
            label = zigzag_label(step.rudder_deg, step.trigger_deg)
            name = f"zz{step.rudder_deg:g}_{step.trigger_deg:g}_{side_name}"
            out.append(Manoeuvre(name, "zigzag", label, step.side, step.rudder_deg, step.trigger_deg, t0,
                                 events[i]["t_order_s"], st.t_end_s,
                                 {"execute_times_s": events[i]["execute_times_s"]}))
        else:
            n = counts.get("ck", 0)
            counts["ck"] = n + 1
            out.append(Manoeuvre(f"course_keeping{'' if n == 0 else n}", "course_keeping", None, 0, None, None, t0,
                                 None, st.t_end_s))
    return tuple(out)


# --------------------------------------------------------------------------- writers
def _slice(rec: TrialRecord, t0: float, t1: float) -> TrialRecord:
    """The record's samples t0 <= t <= t1 [s] as a record of its own (t from 0, start moved)."""
    k = (rec.t >= t0 - 1e-9) & (rec.t <= t1 + 1e-9)
    first = float(rec.t[k][0])
    arrays = {f: getattr(rec, f)[k] for f in ("heading_deg", "rudder_deg", "rot_deg_min", "speed_kn", "cog_deg",
                                              "lat_deg", "lon_deg", "heading_sim_deg", "rudder_sim_deg",
                                              "yaw_rate_sim_deg_s")}
    start = rec.start + timedelta(microseconds=round(first * 1e6))
    return TrialRecord(t=rec.t[k] - first, start=start, truth=dict(rec.truth), **arrays)


def _write_vessel(folder: Path, day: TrialDay, vessel_id: str | None) -> None:
    vt = folder / "vessel.toml"
    if not vt.exists():
        write_vessel_toml(vt, vessel_dict(day.scale, vessel_id or folder.name),
                          header="MMG 3-DOF model of KVLCC2, seatrial.sim.trial_day")


def write_trial_day(folder, day: TrialDay, *, name: str = "trial_day", fmt: str = "nmea_tag",
                    vessel_id: str | None = None) -> Path:
    """Write the whole day as one raw log ``folder/<name>.<ext>`` (format ``fmt`` of
    seatrial.sim.rawwriters.WRITERS) with a sidecar giving only its date and a note (no kind,
    no angles: the segmentation finds the manoeuvres), and ``folder/vessel.toml`` when absent.
    Returns the log's path."""
    if fmt not in WRITERS:
        raise ValueError(f"Parameter `fmt`: unknown {fmt!r}; known: {sorted(WRITERS)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _write_vessel(folder, day, vessel_id)
    fn, ext = WRITERS[fmt]
    path = folder / f"{name}.{ext}"
    fn(path, day.record)
    write_sidecar(folder / f"{name}.toml", {
        "format": "bridgelog_eu" if fmt == "bridgelog_eu" else None, "date": day.record.start.date().isoformat(),
        "notes": "a sea-trial day of the MMG KVLCC2 in one log (seatrial.sim.trial_day)"})
    return path


def write_manoeuvre_files(folder, day: TrialDay, *, fmt: str = "nmea_tag", vessel_id: str | None = None,
                          kinds: tuple[str, ...] = ("turning", "zigzag", "course_keeping")) -> dict[str, Path]:
    """The same manoeuvres as separate logs ``folder/<manoeuvre name>.<ext>``: each the day's
    samples of its stretch (the approach included), with a sidecar naming its kind, angles and
    first side; ``folder/vessel.toml`` when absent. Returns {manoeuvre name: path}."""
    if fmt not in WRITERS:
        raise ValueError(f"Parameter `fmt`: unknown {fmt!r}; known: {sorted(WRITERS)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _write_vessel(folder, day, vessel_id)
    fn, ext = WRITERS[fmt]
    out = {}
    for m in day.manoeuvres:
        if m.kind not in kinds:
            continue
        rec = _slice(day.record, m.t_start_s, m.t_end_s)
        path = folder / f"{m.name}.{ext}"
        fn(path, rec)
        meta = {"kind": m.kind, "rudder_deg": m.rudder_deg, "trigger_deg": m.trigger_deg,
                "first_side": None if m.side == 0 else ("starboard" if m.side > 0 else "port"),
                "format": "bridgelog_eu" if fmt == "bridgelog_eu" else None, "date": rec.start.date().isoformat(),
                "notes": f"{m.kind} {m.label or ''} of the MMG KVLCC2 trial day (seatrial.sim.trial_day)".replace("  ", " ")}
        write_sidecar(folder / f"{m.name}.toml", meta)
        out[m.name] = path
    return out
