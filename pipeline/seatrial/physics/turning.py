"""Turning circles: advance, transfer, tactical diameter, the steady turn and the IMO turning ability.

Pure functions of arrays (time [s], heading [deg], rudder [deg], positions [m]); the stage
``seatrial.turning`` reads the frame and writes the ``turning_tests`` rows.
docs/conventions.md §8 has the definitions in the project's words; the sources are:

- [IMO] IMO Resolution MSC.137(76) (2002), *Standards for ship manoeuvrability*:
  §4.2.2 the turning circle manoeuvre (35° rudder, or the maximum permissible at the test
  speed, to both sides, after a steady approach with zero yaw rate); §4.2.3 advance (distance
  travelled by the midship point in the direction of the original course, from the position
  at the rudder order to the position where the heading has changed 90°); §4.2.4 tactical
  diameter (the same, measured perpendicular to the original heading, at 180°); §5.3.1
  turning ability (advance <= 4.5 L, tactical diameter <= 5 L); §5.3.2 initial turning
  ability (10° rudder: no more than 2.5 L travelled by the time the heading has changed 10°).
- MSC/Circ.1053 (2002), explanatory notes: the turning test results are advance and
  transfer (transfer: the same distance as the tactical diameter, at 90°), times and
  speeds at 90, 180, 270 and 360° of heading change; its reporting form gives advance and
  tactical diameter in ship lengths and "distance to turn 10 deg with 10 deg rudder".
- ITTC Recommended Procedure 7.5-04-02-01, *Full scale manoeuvring trials*: the turning
  circle's steady turning diameter, steady rate of turn, speed loss and drift angle.

Conventions (docs/conventions.md §2): heading clockwise (from north, or from a basin's x axis
where the positions are given in that basin's frame), rudder and yaw rate + = bow to
starboard. Positions x [m] along the heading-0 direction (north), y [m] 90° clockwise of it
(east). ``side`` = +1 for a turn to starboard, -1 to port. The drift angle is positive with
the bow inside the circle (beta = atan2(-v, u), v the sway at midship, + to starboard).

Every quantity that a record cannot give is NaN with its reason in ``TurningTest.not_measured``
(the quantity's name -> why): a test cut before 180° of heading change has no tactical
diameter; a record without positions and without u, v has no drift angle.

Model tests (Froude similarity, ITTC 7.5-02-06-01): lengths scale with lambda, so the ratios
to L and the IMO verdicts are the same for the model and the ship; ``*_full_scale_m`` are the
model's lengths times lambda.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ADVANCE_LIMIT_L", "APPROACH_SPEED_LV", "EARTH_A_M", "EARTH_E2", "HEADING_FIT_LV",
           "INITIAL_TURNING_HEADING_DEG", "INITIAL_TURNING_LIMIT_L", "INITIAL_TURNING_RUDDER_DEG",
           "MIN_TURNING_RUDDER_DEG", "PLATEAU_BRIDGE_S", "PLATEAU_TOL", "RAMP_FIT_FRACTIONS", "RAMP_FLAT_S",
           "RAMP_RISE_DEG", "RAMP_STEP_DEG", "RAMP_STEP_FRACTION", "RUDDER_SNAP_DEG", "RudderHold",
           "STANDARD_RUDDER_DEG", "STEADY_APPROACH_R_PRIME", "STEADY_ARC_DEG", "STEADY_MIN_START_DEG", "STEADY_TOL",
           "TACTICAL_DIAMETER_LIMIT_L", "TRACK_HEADING", "TRACK_NONE", "TRACK_POSITIONS", "TRACK_STEP_LV", "TRACK_UV",
           "TURNING_RUDDER_DEG", "TurningTest", "TurningVerdict", "analyse_turning", "dead_reckoning", "earth_radii",
           "fit_circle", "geodetic_to_local", "held_rudder", "initial_turning_verdict", "local_to_geodetic",
           "nominal_rudder", "turning_ability_verdict"]

# --- IMO MSC.137(76) §5.3 (module docstring) ---
#: the turning circle's rudder angle [deg] (§4.2.2)
TURNING_RUDDER_DEG = 35.0
#: §5.3.1 limits in ship lengths: advance, tactical diameter
ADVANCE_LIMIT_L = 4.5
TACTICAL_DIAMETER_LIMIT_L = 5.0
#: §5.3.2: with INITIAL_TURNING_RUDDER_DEG [deg], at most INITIAL_TURNING_LIMIT_L ship lengths
#: travelled by the time the heading has changed INITIAL_TURNING_HEADING_DEG [deg]
INITIAL_TURNING_RUDDER_DEG = 10.0
INITIAL_TURNING_HEADING_DEG = 10.0
INITIAL_TURNING_LIMIT_L = 2.5

# --- the held rudder (this project's rules, docs/conventions.md §8) ---
#: a held rudder below this is no turning test [deg]
MIN_TURNING_RUDDER_DEG = 5.0
#: the rudder holds its level when within max(PLATEAU_TOL[0] [deg], PLATEAU_TOL[1] x level) of
#: it (seatrial.detect.PLATEAU_TOL, the zigzag plateau's tolerance)
PLATEAU_TOL = (1.0, 0.1)
#: an excursion off the level shorter than this does not end the hold [s] (the pond records'
#: rudder command spikes for one sample)
PLATEAU_BRIDGE_S = 1.0
#: a held rudder within this of a standard angle (5, 10, ... 35 deg) is that nominal angle [deg]
RUDDER_SNAP_DEG = 1.5
STANDARD_RUDDER_DEG = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
#: the rudder ramp into the hold: a line fitted to the samples between these fractions of the
#: swing, intersected with the level before it, gives the rudder order (seatrial.detect's ramps)
RAMP_FIT_FRACTIONS = (0.15, 0.85)
#: a rudder that moves at least RAMP_STEP_DEG [deg] and RAMP_STEP_FRACTION of the rest of its swing
#: in the sample into the hold steps (a logged command, the Osaka pond records): the order is the
#: sample before the step, whatever the rudder did before it (a helmsman's own movements)
RAMP_STEP_DEG = 5.0
RAMP_STEP_FRACTION = 0.5
#: the rudder rises along the ramp by more than this between samples [deg] ...
RAMP_RISE_DEG = 0.3
#: ... and the level before the ramp is where it stopped rising for this long [s] (at least 3 samples)
RAMP_FLAT_S = 1.0

# --- the original heading and the approach (docs/conventions.md §8) ---
#: the original heading is a line fitted to the heading over this many L/V before the rudder
#: order, evaluated at the order (at least 3 samples): a mean would lag a hand-steered approach
HEADING_FIT_LV = 0.1
#: the approach speed is the speed over this many L/V before the rudder order (one ship length;
#: from the record's start when it starts later)
APPROACH_SPEED_LV = 1.0
#: an approach with |r'| = |r| L/U above this at the rudder order is flagged: MSC.137(76) §4.2.2
#: asks for a steady approach with zero yaw rate [-] (r' = 0.05 is a heading change of 2.9 deg
#: per ship length travelled)
STEADY_APPROACH_R_PRIME = 0.05

# --- the steady turn (docs/conventions.md §8) ---
#: the steady turn is the last STEADY_ARC_DEG [deg] of heading change of the hold, starting at
#: STEADY_MIN_START_DEG [deg] or later (the first half-turn holds the rudder ramp and most of
#: the speed drop) ...
STEADY_ARC_DEG = 90.0
STEADY_MIN_START_DEG = 180.0
#: ... and it is steady when its two halves' yaw rate and speed differ by at most this [-]
#: (MMG KVLCC2 at 35 deg, measured: the speed still drops 3 % over 270-360 deg, 0.7 % over
#: 360-450 deg, 0.2 % over 450-540 deg)
STEADY_TOL = 0.02
#: the arc between track points used for path lengths and speeds: points this many L/V apart
#: (position noise adds to a length summed over every sample of a 10 Hz log)
TRACK_STEP_LV = 0.05

EARTH_A_M = 6_378_137.0  # WGS84 semi-major axis [m]
EARTH_E2 = 6.69437999014e-3  # WGS84 first eccentricity squared [-]

#: track sources, best first
TRACK_POSITIONS = "positions"
TRACK_UV = "dead_reckoning_uv"
TRACK_HEADING = "dead_reckoning_heading"
TRACK_NONE = "none"


# --------------------------------------------------------------------------- positions
def earth_radii(lat0_deg: float) -> tuple[float, float]:
    """(meridional M, prime-vertical N) radii of curvature of WGS84 at ``lat0_deg`` [m].

    Parameters
    ----------
    lat0_deg : float
        Latitude [deg].

    Returns
    -------
    M : float
        Meridional radius of curvature [m].
    N : float
        Prime-vertical radius of curvature [m].
    """
    s2 = math.sin(math.radians(lat0_deg)) ** 2
    w = 1.0 - EARTH_E2 * s2
    return EARTH_A_M * (1.0 - EARTH_E2) / w ** 1.5, EARTH_A_M / math.sqrt(w)


def geodetic_to_local(lat_deg, lon_deg, lat0_deg: float, lon0_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Local flat-earth x north, y east [m] of WGS84 positions [deg] about (lat0, lon0) [deg].

    x = M (lat - lat0), y = N cos(lat0) (lon - lon0) with the WGS84 radii of curvature at lat0
    (:func:`earth_radii`): over the few kilometres of a turning circle the error is below 1e-4
    of the distances. :func:`local_to_geodetic` is its exact inverse.

    Parameters
    ----------
    lat_deg : array_like
        WGS84 latitudes [deg].
    lon_deg : array_like
        WGS84 longitudes [deg].
    lat0_deg : float
        Latitude of the local origin [deg].
    lon0_deg : float
        Longitude of the local origin [deg].

    Returns
    -------
    x : ndarray
        Local x, north of the origin [m].
    y : ndarray
        Local y, east of the origin [m].
    """
    M, N = earth_radii(lat0_deg)
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    return (M * np.radians(lat - lat0_deg),
            N * math.cos(math.radians(lat0_deg)) * np.radians(lon - lon0_deg))


def local_to_geodetic(x_m, y_m, lat0_deg: float, lon0_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`geodetic_to_local`: (lat, lon) [deg] of local x north, y east [m].

    Parameters
    ----------
    x_m : array_like
        Local x, north of the origin [m].
    y_m : array_like
        Local y, east of the origin [m].
    lat0_deg : float
        Latitude of the local origin [deg].
    lon0_deg : float
        Longitude of the local origin [deg].

    Returns
    -------
    lat : ndarray
        WGS84 latitudes [deg].
    lon : ndarray
        WGS84 longitudes [deg].
    """
    M, N = earth_radii(lat0_deg)
    return (lat0_deg + np.degrees(np.asarray(x_m, dtype=float) / M),
            lon0_deg + np.degrees(np.asarray(y_m, dtype=float) / (N * math.cos(math.radians(lat0_deg)))))


def dead_reckoning(t, heading_deg, u_mps, v_mps=None) -> tuple[np.ndarray, np.ndarray]:
    """Track x north, y east [m] from 0 by the trapezoid rule over the samples.

    With surge u and sway v [m/s] (body axes, v + to starboard): dx/dt = u cos psi - v sin psi,
    dy/dt = u sin psi + v cos psi (MMG kinematics, Yasukawa & Yoshimura 2015 §2.1). Without v,
    ``u_mps`` is the speed along the heading (the drift angle neglected).

    Parameters
    ----------
    t : array_like
        Sample times [s].
    heading_deg : array_like
        Heading psi, clockwise from north [deg].
    u_mps : array_like
        Surge u (body axes) [m/s]; without ``v_mps``, the speed along the heading [m/s].
    v_mps : array_like or None
        Sway v (body axes, + to starboard) [m/s]; None: the drift angle neglected.

    Returns
    -------
    x : ndarray
        Track north of the first sample [m].
    y : ndarray
        Track east of the first sample [m].
    """
    t = np.asarray(t, dtype=float)
    psi = np.radians(np.asarray(heading_deg, dtype=float))
    u = np.asarray(u_mps, dtype=float)
    v = np.zeros_like(u) if v_mps is None else np.asarray(v_mps, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    vx, vy = u * c - v * s, u * s + v * c
    dt = np.diff(t)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * dt)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * dt)])
    return x, y


def fit_circle(x, y) -> tuple[float, float, float]:
    """Least-squares circle through points (x, y) [m]: (centre x, centre y, radius) [m].

    The algebraic fit of Kåsa (1976), x^2 + y^2 + D x + E y + F = 0 in least squares, on
    coordinates centred at the points' mean; exact for points on a circle, unbiased enough for
    an arc of 90° or more with noise far below the radius. NaN for fewer than 3 points.

    Parameters
    ----------
    x : array_like
        Points' x [m] (non-finite points are left out).
    y : array_like
        Points' y [m].

    Returns
    -------
    cx : float
        Centre x [m] (NaN for fewer than 3 points or no circle).
    cy : float
        Centre y [m] (NaN likewise).
    radius : float
        Radius [m] (NaN likewise).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3:
        return math.nan, math.nan, math.nan
    mx, my = float(x.mean()), float(y.mean())
    xc, yc = x - mx, y - my
    A = np.column_stack([xc, yc, np.ones_like(xc)])
    b = -(xc * xc + yc * yc)
    (D, E, F), *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = -D / 2.0, -E / 2.0
    r2 = cx * cx + cy * cy - F
    if not r2 > 0:
        return math.nan, math.nan, math.nan
    return float(cx + mx), float(cy + my), float(math.sqrt(r2))


# --------------------------------------------------------------------------- the held rudder
@dataclass(frozen=True)
class RudderHold:
    """The rudder held for a turn.

    level_deg [deg] (signed, + = starboard); nominal_deg [deg] (|level| snapped to a standard
    angle, or |level| rounded to 0.1 deg); side +1 starboard / -1 port; t_order_s [s] the rudder
    order (start of the ramp into the hold); t_hold_s, t_end_s [s] first and last sample of the
    hold; approach_rudder_deg [deg] the rudder before the ramp; rate_deg_s [deg/s] the ramp's rate.
    """

    level_deg: float
    nominal_deg: float
    side: int
    t_order_s: float
    t_hold_s: float
    t_end_s: float
    approach_rudder_deg: float
    rate_deg_s: float


def _tol(level: float) -> float:
    return max(PLATEAU_TOL[0], PLATEAU_TOL[1] * abs(level))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of the runs of True in ``mask``."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def nominal_rudder(level_deg: float) -> float:
    """|level| snapped to the nearest standard angle within RUDDER_SNAP_DEG, else rounded to 0.1 [deg].

    Parameters
    ----------
    level_deg : float
        Held rudder angle, signed [deg].

    Returns
    -------
    nominal_deg : float
        The nominal rudder angle, unsigned [deg] (one of STANDARD_RUDDER_DEG, or |level| rounded
        to 0.1 deg).
    """
    a = abs(float(level_deg))
    best = min(STANDARD_RUDDER_DEG, key=lambda s: abs(s - a))
    return best if abs(best - a) <= RUDDER_SNAP_DEG else round(a, 1)


def held_rudder(t, rudder_deg) -> RudderHold | None:
    """The longest hold of one rudder angle of at least MIN_TURNING_RUDDER_DEG, and its order.

    Parameters
    ----------
    t : array
        Sample times, increasing [s].
    rudder_deg : array
        Rudder angle, + = bow to starboard [deg].

    Returns
    -------
    RudderHold or None
        The hold (its fields and units in :class:`RudderHold`), or None when the rudder never
        holds MIN_TURNING_RUDDER_DEG or more.

    Notes
    -----
    The level is the most frequent angle (0.5 deg bins) among the samples of at least
    MIN_TURNING_RUDDER_DEG, refined to the median of the samples within PLATEAU_TOL of it; the
    hold is the longest run of samples within PLATEAU_TOL of the level, excursions shorter than
    PLATEAU_BRIDGE_S bridged. The rudder order (IMO MSC.137(76) §4.2.3 "the position at which
    the rudder order is given") is the start of the ramp into the hold: a line fitted to the
    ramp's samples between RAMP_FIT_FRACTIONS of the swing, intersected with the rudder level
    before the ramp; for a rudder that steps into the hold in one sample (RAMP_STEP_DEG), the last
    sample before the step.
    """
    t = np.asarray(t, dtype=float)
    d = np.asarray(rudder_deg, dtype=float)
    ok = np.isfinite(d)
    big = ok & (np.abs(d) >= MIN_TURNING_RUDDER_DEG)
    if not big.any():
        return None
    bins, counts = np.unique(np.round(d[big] * 2.0) / 2.0, return_counts=True)
    level = float(bins[np.argmax(counts)])
    near = ok & (np.abs(d - level) <= _tol(level))
    level = float(np.median(d[near]))
    near = ok & (np.abs(d - level) <= _tol(level))
    runs = _runs(near)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and t[a] - t[merged[-1][1]] <= PLATEAU_BRIDGE_S:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    i0, i1 = max(merged, key=lambda r: (t[r[1]] - t[r[0]], -r[0]))
    side = 1 if level > 0 else -1
    t_order, approach, rate = _ramp_start(t, d, i0, level, side)
    return RudderHold(level_deg=level, nominal_deg=nominal_rudder(level), side=side, t_order_s=t_order,
                      t_hold_s=float(t[i0]), t_end_s=float(t[i1]), approach_rudder_deg=approach,
                      rate_deg_s=rate)


def _ramp_start(t, d, i0: int, level: float, side: int) -> tuple[float, float, float]:
    """(order instant [s], rudder before the ramp [deg], ramp rate [deg/s]) of the hold at i0."""
    if i0 == 0:
        return float(t[0]), float(d[0]), math.nan
    f = side * (level - d)  # distance below the level: grows going back along the ramp
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    jump = side * (d[i0] - d[i0 - 1])
    if np.isfinite(jump) and jump >= RAMP_STEP_DEG and jump >= RAMP_STEP_FRACTION * f[i0 - 1]:
        # a rudder (command) that steps into the hold: the order is the last sample before the step
        return float(t[i0 - 1]), float(d[i0 - 1]), float(jump / (t[i0] - t[i0 - 1]))
    flat = max(RAMP_FLAT_S, 3 * dt)
    k = i0 - 1
    k_rise, f_rise = k, f[k] if np.isfinite(f[k]) else 0.0
    while k > 0 and t[k_rise] - t[k - 1] <= flat:
        k -= 1
        if np.isfinite(f[k]) and f[k] > f_rise + RAMP_RISE_DEG:
            k_rise, f_rise = k, f[k]
    before = d[k:k_rise + 1]
    before = before[np.isfinite(before)]
    approach = float(np.median(before)) if before.size else float(d[k_rise])
    span = level - approach
    if abs(span) < 1e-9:
        return float(t[k_rise]), approach, math.nan
    frac = (d[k_rise:i0 + 1] - approach) / span
    idx = np.arange(k_rise, i0 + 1)[(frac >= RAMP_FIT_FRACTIONS[0]) & (frac <= RAMP_FIT_FRACTIONS[1])]
    if idx.size < 2:  # a step: the two samples around it
        j = k_rise + int(np.argmax(frac >= 0.5)) if np.any(frac >= 0.5) else i0
        idx = np.array([max(j - 1, 0), j])
    tt, dd = t[idx], d[idx]
    slope = float(np.polyfit(tt, dd, 1)[0]) if np.ptp(tt) > 0 else 0.0
    if slope * span <= 0:
        return float(t[idx[0]]), approach, math.nan
    t0 = float(tt.mean() + (approach - dd.mean()) / slope)
    t0 = min(max(t0, float(t[k_rise])), float(t[i0]))
    return t0, approach, abs(slope)


# --------------------------------------------------------------------------- the turning test
@dataclass(frozen=True)
class TurningTest:
    """What one turning test gives (module docstring for the definitions and sources).

    Lengths [m] at the record's scale (a model's), ratios to L [-], angles [deg], times [s]
    (relative to the record), speeds [m/s]. NaN where the record cannot give the value, with
    the reason in ``not_measured`` (quantity -> reason). ``flags``: what limits the result
    (a hand-steered approach, a dead-reckoned track, ...).
    """

    side: int
    rudder_deg: float             # held rudder (signed)
    rudder_nominal_deg: float
    t_execute_s: float            # the rudder order
    t_hold_end_s: float           # last sample of the hold
    psi0_deg: float               # original heading at the order
    approach_speed_mps: float     # speed over one ship length before the order
    approach_speed_source: str    # 'positions' | 'speed' | 'nominal'
    approach_yaw_rate_deg_s: float
    track_source: str             # TRACK_* of this module
    heading_change_deg: float     # largest heading change reached during the hold
    time_to_90_s: float
    time_to_180_s: float
    advance_m: float
    transfer_m: float
    tactical_diameter_m: float
    steady_start_deg: float       # the steady turn: from this heading change to the end of the hold
    steady_diameter_m: float
    steady_yaw_rate_deg_s: float  # signed, + = starboard
    steady_speed_mps: float
    speed_loss: float             # 1 - steady speed / approach speed [-]
    drift_angle_deg: float        # steady drift angle, bow inside the circle positive
    initial_turning_distance_m: float  # distance travelled from the order to 10 deg of heading change
    initial_turning_time_s: float
    lpp_m: float
    scale_ratio: float
    not_measured: dict = field(default_factory=dict)
    flags: tuple = ()

    def over_l(self, name: str) -> float:
        """``name`` [m] in ship lengths [-] (the same at model and full scale)."""
        return getattr(self, name) / self.lpp_m

    def full_scale_m(self, name: str) -> float:
        """``name`` [m] at full scale: times lambda (Froude similarity)."""
        return getattr(self, name) * self.scale_ratio


def _heading_line(t, psi, t_at: float, half_s: float, before_only: bool) -> tuple[float, float]:
    """(value [deg], slope [deg/s]) at t_at of a line fitted to psi over [t_at - half_s, t_at]
    (or +- half_s); at least 3 samples (the nearest ones)."""
    lo = t_at - half_s
    hi = t_at if before_only else t_at + half_s
    sel = np.flatnonzero((t >= lo) & (t <= hi) & np.isfinite(psi))
    if sel.size < 3:
        order = np.argsort(np.abs(t - t_at))
        sel = np.sort(order[np.isfinite(psi[order])][:3])
    if sel.size < 2:
        return (float(psi[sel[0]]) if sel.size else math.nan), math.nan
    a, b = np.polyfit(t[sel] - t_at, psi[sel], 1)
    return float(b), float(a)


def _crossing(t, theta, level: float, i_from: int, i_to: int) -> float:
    """First instant in samples [i_from, i_to] where theta reaches ``level`` (linear between
    the two samples around it); NaN when it does not."""
    seg = theta[i_from:i_to + 1]
    hit = np.flatnonzero(seg >= level)
    if hit.size == 0:
        return math.nan
    j = i_from + int(hit[0])
    if j == i_from or not np.isfinite(theta[j - 1]):
        return float(t[j])
    w = (level - theta[j - 1]) / (theta[j] - theta[j - 1])
    return float(t[j - 1] + w * (t[j] - t[j - 1]))


def _interp(t, y, ts: float) -> float:
    ok = np.isfinite(y)
    if not ok.any() or not (t[ok][0] <= ts <= t[ok][-1]):
        return math.nan
    return float(np.interp(ts, t[ok], y[ok]))


def _path_length(t, x, y, t0: float, t1: float, step_s: float) -> float:
    """Track length [m] from t0 to t1 [s] through points about ``step_s`` apart (and the ends)."""
    n = max(1, int(math.ceil((t1 - t0) / step_s)))
    ts = np.linspace(t0, t1, n + 1)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2 or ts[0] < t[ok][0] or ts[-1] > t[ok][-1]:
        return math.nan
    px, py = np.interp(ts, t[ok], x[ok]), np.interp(ts, t[ok], y[ok])
    return float(np.hypot(np.diff(px), np.diff(py)).sum())


def analyse_turning(t, heading_deg, rudder_deg, *, lpp_m: float, nominal_speed_mps: float,
                    x_m=None, y_m=None, u_mps=None, v_mps=None, speed_mps=None,
                    scale_ratio: float = 1.0, track_source: str | None = None) -> TurningTest | None:
    """Advance, transfer, tactical diameter, the steady turn and the initial turning of one test.

    Parameters
    ----------
    t : array
        Sample times, increasing [s].
    heading_deg : array
        Heading, unwrapped, clockwise [deg].
    rudder_deg : array
        Rudder angle, + = bow to starboard [deg].
    lpp_m : float
        Length between perpendiculars L (of the model for a model test) [m].
    nominal_speed_mps : float
        The vessel's speed [m/s], > 0 (else ValueError): the L/V of the windows, the approach
        speed when none is measured.
    x_m : array or None
        Positions x, along heading 0 [m].
    y_m : array or None
        Positions y, 90 deg clockwise of heading 0 [m].
    u_mps : array or None
        Surge (body axes) [m/s].
    v_mps : array or None
        Sway (body axes, + to starboard) [m/s].
    speed_mps : array or None
        Speed (through water or over ground) [m/s].
    scale_ratio : float
        lambda (1 = full scale) [-].
    track_source : str or None
        The name of the track's source when x_m, y_m are given (default 'positions'); the
        caller's dead reckoning passes its own.

    Returns
    -------
    TurningTest or None
        The test (its fields and units in :class:`TurningTest`), or None when the rudder holds
        no angle of MIN_TURNING_RUDDER_DEG or more (no turning test).

    Notes
    -----
    What each quantity needs (otherwise NaN with the reason in ``not_measured``):

    - advance, transfer: the heading changed 90° during the hold, and a track (positions; else
      dead reckoning from heading and u, v; else from heading and speed, drift neglected: flagged);
    - tactical diameter: 180° during the hold (a test cut before has none), and a track;
    - the steady turn (diameter, yaw rate, speed, speed loss, drift angle): the last
      STEADY_ARC_DEG of the hold starting at STEADY_MIN_START_DEG or later, and steady (its
      halves' yaw rate and speed within STEADY_TOL); the diameter and speed need a track, the
      drift angle positions (or u, v); the yaw rate needs only the heading;
    - the initial turning distance: 10° of heading change during the hold, and a track.
    """
    if not (nominal_speed_mps > 0):  # the fallback of the approach speed, and L/V: a speed loss 1 - U/0
        raise ValueError(f"Parameter `nominal_speed_mps`: {nominal_speed_mps!r} is not a speed > 0 [m/s]")
    t = np.asarray(t, dtype=float)
    psi = np.asarray(heading_deg, dtype=float)
    hold = held_rudder(t, rudder_deg)
    if hold is None:
        return None
    L, side = float(lpp_m), hold.side
    lv = L / nominal_speed_mps
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    nm: dict[str, str] = {}
    x, y, source, flags = _track(x_m, y_m, track_source)
    te = hold.t_order_s
    # original heading and approach yaw rate
    psi0, r0 = _heading_line(t, psi, te, max(HEADING_FIT_LV * lv if np.isfinite(lv) else 0.0, 3 * dt), True)
    u0, u0_src, speed_flag = _approach_speed(t, x, y, speed_mps, te, lv, dt, nominal_speed_mps)
    yaw_flag = _approach_yaw_flag(r0, u0, L)
    flags += [f for f in (speed_flag, yaw_flag) if f is not None]
    # heading change during the hold
    i_e = int(np.searchsorted(t, te))
    i_end = int(np.searchsorted(t, hold.t_end_s, side="right")) - 1
    theta = side * (psi - psi0)
    reached = float(np.nanmax(theta[i_e:i_end + 1])) if i_end >= i_e else 0.0
    t10 = _crossing(t, theta, INITIAL_TURNING_HEADING_DEG, i_e, i_end)
    t90 = _crossing(t, theta, 90.0, i_e, i_end)
    t180 = _crossing(t, theta, 180.0, i_e, i_end)
    held = f"the heading changed {reached:.0f} deg while the rudder was held at {hold.level_deg:+.1f} deg"
    advance, transfer, tactical = _imo_distances(t, x, y, te, psi0, side, t90, t180, held, nm)
    # the steady turn
    steady = _steady_turn(t, psi, x, y, theta, reached, i_e, i_end, side, lv, dt, speed_mps, u_mps, v_mps,
                          source, nm)
    speed_loss = (1.0 - steady["speed"] / u0) if np.isfinite(steady["speed"]) else math.nan
    if not np.isfinite(speed_loss):
        nm.setdefault("speed_loss", nm.get("steady_speed", "no steady speed"))
    # initial turning: distance travelled from the order to 10 deg of heading change
    step = max(TRACK_STEP_LV * lv if np.isfinite(lv) else 0.0, dt)
    d10 = _initial_turning_distance(t, x, y, te, t10, step, held, nm)
    return TurningTest(
        side=side, rudder_deg=hold.level_deg, rudder_nominal_deg=hold.nominal_deg, t_execute_s=te,
        t_hold_end_s=hold.t_end_s, psi0_deg=psi0, approach_speed_mps=u0, approach_speed_source=u0_src,
        approach_yaw_rate_deg_s=r0, track_source=source, heading_change_deg=reached,
        time_to_90_s=t90 - te, time_to_180_s=t180 - te, advance_m=advance, transfer_m=transfer,
        tactical_diameter_m=tactical, steady_start_deg=steady["start"], steady_diameter_m=steady["diameter"],
        steady_yaw_rate_deg_s=steady["rate"], steady_speed_mps=steady["speed"], speed_loss=speed_loss,
        drift_angle_deg=steady["drift"], initial_turning_distance_m=d10, initial_turning_time_s=t10 - te,
        lpp_m=L, scale_ratio=float(scale_ratio), not_measured=nm, flags=tuple(flags))


#: the reason of every distance of a record with no track
_NO_TRACK = "no track: the record has no positions, no u, v and no speed"
#: the steady turn's quantities that share its reasons
_STEADY_NAMES = ("steady_diameter", "steady_yaw_rate", "steady_speed", "drift_angle")


def _track(x_m, y_m, track_source: str | None) -> tuple[np.ndarray | None, np.ndarray | None, str, list[str]]:
    """The track step: (x [m], y [m], source, flags) of the given positions (None, None, TRACK_NONE without)."""
    x = None if x_m is None else np.asarray(x_m, dtype=float)
    y = None if y_m is None else np.asarray(y_m, dtype=float)
    flags: list[str] = []
    if x is not None and y is not None and np.isfinite(x).any() and np.isfinite(y).any():
        source = track_source or TRACK_POSITIONS
    else:
        x = y = None
        source = TRACK_NONE
    if source in (TRACK_UV, TRACK_HEADING):
        flags.append(f"track by dead reckoning ({source}): no positions logged")
    if source == TRACK_HEADING:
        flags.append("track along the heading: the drift angle is neglected, advance and transfer are biased")
    return x, y, source, flags


def _approach_speed(t: np.ndarray, x: np.ndarray | None, y: np.ndarray | None, speed_mps, te: float, lv: float,
                    dt: float, nominal_speed_mps: float) -> tuple[float, str, str | None]:
    """The approach speed step: (speed [m/s], source, flag or None) over APPROACH_SPEED_LV before the order.

    From the positions, else the speed column, else the nominal speed (flagged)."""
    win = max(APPROACH_SPEED_LV * lv if np.isfinite(lv) else 0.0, 3 * dt)
    u0, u0_src = math.nan, "nominal"
    t_lo = max(float(t[0]), te - win)  # a record that starts later: from its start
    if x is not None and te - t_lo >= 3 * dt:
        x0a, y0a = _interp(t, x, t_lo), _interp(t, y, t_lo)
        x0b, y0b = _interp(t, x, te), _interp(t, y, te)
        if np.isfinite([x0a, y0a, x0b, y0b]).all():
            u0, u0_src = math.hypot(x0b - x0a, y0b - y0a) / (te - t_lo), "positions"
    if not np.isfinite(u0) and speed_mps is not None:
        sp = np.asarray(speed_mps, dtype=float)
        sel = (t >= t_lo) & (t <= te) & np.isfinite(sp)
        if sel.sum() >= 3:
            u0, u0_src = float(np.mean(sp[sel])), "speed"
    if not (np.isfinite(u0) and u0 > 0.05 * (nominal_speed_mps or 1.0)):
        return (float(nominal_speed_mps), "nominal",
                "approach speed not measured (no positions or speed before the rudder order): "
                "the nominal vessel.toml speed is used for r' and the speed loss")
    return u0, u0_src, None


def _approach_yaw_flag(r0: float, u0: float, L: float) -> str | None:
    """The steady-approach check: the flag when |r'| at the order exceeds STEADY_APPROACH_R_PRIME, else None."""
    r_prime = abs(math.radians(r0)) * L / u0 if np.isfinite(r0) and u0 > 0 else math.nan
    if np.isfinite(r_prime) and r_prime > STEADY_APPROACH_R_PRIME:
        return (f"no steady approach: yaw rate {r0:+.3f} deg/s (r' = {r_prime:.3f}) at the rudder order; "
                f"MSC.137(76) §4.2.2 asks for zero yaw rate (flagged above r' = {STEADY_APPROACH_R_PRIME:g})")
    return None


def _along_across(t: np.ndarray, x: np.ndarray, y: np.ndarray, te: float, psi0: float, side: int,
                  ts: float) -> tuple[float, float]:
    """(along the original heading, across it to the turn's side) [m] of the track at ts from the order at te."""
    xe, ye = _interp(t, x, te), _interp(t, y, te)
    c0, s0 = math.cos(math.radians(psi0)), math.sin(math.radians(psi0))
    px, py = _interp(t, x, ts), _interp(t, y, ts)
    dx, dy = px - xe, py - ye
    return dx * c0 + dy * s0, side * (-dx * s0 + dy * c0)


def _imo_distances(t: np.ndarray, x: np.ndarray | None, y: np.ndarray | None, te: float, psi0: float, side: int,
                   t90: float, t180: float, held: str, nm: dict[str, str]) -> tuple[float, float, float]:
    """The IMO distances step: advance, transfer at 90 deg and tactical diameter at 180 deg [m] (NaN with the
    reason in ``nm``)."""
    advance = transfer = tactical = math.nan
    if not np.isfinite(t90):
        why = f"needs 90 deg of heading change (MSC.137(76) §4.2.3), but {held}"
        nm["advance"] = nm["transfer"] = why
    elif x is None or y is None:
        nm["advance"] = nm["transfer"] = _NO_TRACK
    else:
        advance, transfer = _along_across(t, x, y, te, psi0, side, t90)
        if not np.isfinite(advance):
            nm["advance"] = nm["transfer"] = "no position at the rudder order or at 90 deg"
    if not np.isfinite(t180):
        nm["tactical_diameter"] = (f"needs 180 deg of heading change (MSC.137(76) §4.2.4): the test was cut "
                                   f"before, {held}")
    elif x is None or y is None:
        nm["tactical_diameter"] = _NO_TRACK
    else:
        tactical = _along_across(t, x, y, te, psi0, side, t180)[1]
        if not np.isfinite(tactical):
            nm["tactical_diameter"] = "no position at the rudder order or at 180 deg"
    return advance, transfer, tactical


def _initial_turning_distance(t: np.ndarray, x: np.ndarray | None, y: np.ndarray | None, te: float, t10: float,
                              step: float, held: str, nm: dict[str, str]) -> float:
    """The initial turning step: the track length [m] from the order to 10 deg of heading change (NaN with the
    reason in ``nm``)."""
    if not np.isfinite(t10):
        nm["initial_turning_distance"] = f"needs 10 deg of heading change (MSC.137(76) §5.3.2), but {held}"
        return math.nan
    if x is None or y is None:
        nm["initial_turning_distance"] = _NO_TRACK
        return math.nan
    d10 = _path_length(t, x, y, te, t10, step)
    if not np.isfinite(d10):
        nm["initial_turning_distance"] = "no position between the rudder order and 10 deg"
    return d10


def _steady_turn(t, psi, x, y, theta, reached, i_e, i_end, side, lv, dt, speed_mps, u_mps, v_mps, source,
                 nm: dict) -> dict:
    """The steady turn's start [deg], diameter [m], yaw rate [deg/s], speed [m/s] and drift angle [deg]
    (NaN with the reason in ``nm`` where not measurable)."""
    out = {"start": math.nan, "diameter": math.nan, "rate": math.nan, "speed": math.nan, "drift": math.nan}
    window = _steady_window(t, psi, theta, reached, i_e, i_end)
    if isinstance(window, str):
        for n in _STEADY_NAMES:
            nm[n] = window
        return out
    start, t_a, t_m, t_b = window
    out["start"] = float(start)
    r_all = _heading_rate(t, psi, t_a, t_b)
    step = max(TRACK_STEP_LV * lv if np.isfinite(lv) else 0.0, dt)
    why = _unsteady(t, psi, x, y, speed_mps, step, (start, reached), (t_a, t_m, t_b), r_all)
    if why is not None:
        for n in _STEADY_NAMES:
            nm[n] = why
        return out
    out["rate"] = r_all
    if x is None and speed_mps is None:
        for n in ("steady_diameter", "steady_speed"):
            nm[n] = "no track and no speed"
    if x is not None:
        out["diameter"], out["speed"], out["drift"] = _steady_circle(t, psi, x, y, t_a, t_b, r_all, side, source, nm)
    elif speed_mps is not None:
        out["speed"] = _mean_speed(t, x, y, speed_mps, t_a, t_b, step)
        out["diameter"] = 2.0 * out["speed"] / math.radians(abs(r_all)) if r_all else math.nan
    if np.isnan(out["drift"]) and "drift_angle" not in nm:
        out["drift"] = _drift_from_uv(t, u_mps, v_mps, t_a, t_b, side)
        if np.isnan(out["drift"]):
            nm["drift_angle"] = "needs positions or u, v"
    return out


def _steady_window(t: np.ndarray, psi: np.ndarray, theta: np.ndarray, reached: float, i_e: int,
                   i_end: int) -> tuple[float, float, float, float] | str:
    """The steady turn's window: (start [deg], t_a, t_mid, t_b [s]), or why there is none."""
    start = reached - STEADY_ARC_DEG
    if start < STEADY_MIN_START_DEG:
        return (f"needs {STEADY_MIN_START_DEG + STEADY_ARC_DEG:.0f} deg of heading change (the last "
                f"{STEADY_ARC_DEG:.0f} deg of the hold, after the first {STEADY_MIN_START_DEG:.0f}); "
                f"the heading changed {reached:.0f} deg")
    t_a = _crossing(t, theta, start, i_e, i_end)
    t_b = float(t[i_e + int(np.nanargmax(theta[i_e:i_end + 1]))])
    t_m = _crossing(t, theta, start + 0.5 * STEADY_ARC_DEG, i_e, i_end)
    sel = np.flatnonzero((t >= t_a) & (t <= t_b) & np.isfinite(psi))
    if sel.size < 6 or not np.isfinite(t_m):
        return "too few samples in the steady turn"
    return start, t_a, t_m, t_b


def _heading_rate(t: np.ndarray, psi: np.ndarray, lo: float, hi: float) -> float:
    """The yaw rate [deg/s]: slope of a line fitted to the heading over [lo, hi] [s] (NaN below 3 samples)."""
    s = (t >= lo) & (t <= hi) & np.isfinite(psi)
    return float(np.polyfit(t[s], psi[s], 1)[0]) if s.sum() >= 3 else math.nan


def _mean_speed(t: np.ndarray, x: np.ndarray | None, y: np.ndarray | None, speed_mps, lo: float, hi: float,
                step: float) -> float:
    """The speed [m/s] over [lo, hi] [s]: the track length over the time, else the speed column's mean."""
    if x is not None:
        d = _path_length(t, x, y, lo, hi, step)
        return d / (hi - lo) if np.isfinite(d) and hi > lo else math.nan
    if speed_mps is not None:
        sp = np.asarray(speed_mps, dtype=float)
        s = (t >= lo) & (t <= hi) & np.isfinite(sp)
        return float(np.mean(sp[s])) if s.sum() >= 3 else math.nan
    return math.nan


def _unsteady(t: np.ndarray, psi: np.ndarray, x: np.ndarray | None, y: np.ndarray | None, speed_mps, step: float,
              arc: tuple[float, float], window: tuple[float, float, float], r_all: float) -> str | None:
    """The steadiness check: why the window's halves differ by more than STEADY_TOL in yaw rate or speed, or None.

    ``arc`` (start, reached) [deg]; ``window`` (t_a, t_mid, t_b) [s]; ``r_all`` the window's yaw rate [deg/s]."""
    start, reached = arc
    t_a, t_m, t_b = window
    r1, r2 = _heading_rate(t, psi, t_a, t_m), _heading_rate(t, psi, t_m, t_b)
    u1, u2 = _mean_speed(t, x, y, speed_mps, t_a, t_m, step), _mean_speed(t, x, y, speed_mps, t_m, t_b, step)
    changes = {"yaw rate": abs(r2 - r1) / abs(r_all) if r_all else math.inf}
    if np.isfinite(u1) and np.isfinite(u2):
        changes["speed"] = abs(u2 - u1) / (0.5 * (u1 + u2))
    worst = max(changes, key=lambda k: changes[k])
    if not changes[worst] <= STEADY_TOL:
        return (f"the turn is not steady over its last {STEADY_ARC_DEG:.0f} deg ({start:.0f}-{reached:.0f} deg): "
                f"the {worst} of its halves differs by {100 * changes[worst]:.1f} % (at most "
                f"{100 * STEADY_TOL:g} %)")
    return None


def _steady_circle(t: np.ndarray, psi: np.ndarray, x: np.ndarray, y: np.ndarray, t_a: float, t_b: float,
                   r_all: float, side: int, source: str, nm: dict[str, str]) -> tuple[float, float, float]:
    """The steady turn from the track: (diameter [m], speed [m/s], drift angle [deg]) of the circle fitted
    to it over [t_a, t_b] [s]; the drift angle NaN with the reason in ``nm`` for a track along the heading."""
    s = (t >= t_a) & (t <= t_b)
    cx, cy, R = fit_circle(x[s], y[s])
    drift = math.nan
    if source in (TRACK_POSITIONS, TRACK_UV) and np.isfinite(R):
        # track direction: the circle's tangent, chi = phi + side 90 deg; drift = side (psi - chi)
        phi = np.degrees(np.arctan2(y[s] - cy, x[s] - cx))
        d = side * (psi[s] - phi - side * 90.0)
        d = (d + 180.0) % 360.0 - 180.0
        drift = float(np.nanmean(d))
    else:
        nm["drift_angle"] = "needs positions or u, v (the track follows the heading)"
    return 2.0 * R, R * math.radians(abs(r_all)), drift  # a steady circle: U = R |r|


def _drift_from_uv(t: np.ndarray, u_mps, v_mps, t_a: float, t_b: float, side: int) -> float:
    """The steady drift angle [deg] from surge and sway over [t_a, t_b] [s] (NaN without 3 samples of both)."""
    if u_mps is None or v_mps is None:
        return math.nan
    u = np.asarray(u_mps, dtype=float)
    v = np.asarray(v_mps, dtype=float)
    s = (t >= t_a) & (t <= t_b) & np.isfinite(u) & np.isfinite(v)
    if s.sum() >= 3:
        return float(np.degrees(np.mean(side * np.arctan2(-v[s], u[s]))))
    return math.nan


# --------------------------------------------------------------------------- verdicts
@dataclass(frozen=True)
class TurningVerdict:
    """IMO MSC.137(76) §5.3.1 / §5.3.2 verdict: passed None = not assessed (reason says why)."""

    passed: bool | None
    reason: str | None


def turning_ability_verdict(test: TurningTest) -> TurningVerdict:
    """§5.3.1: advance <= 4.5 L and tactical diameter <= 5 L, on the 35° turning circle (§4.2.2).

    The ratios to L are the same at model and full scale (Froude).

    Parameters
    ----------
    test : TurningTest
        The analysed test (:func:`analyse_turning`).

    Returns
    -------
    TurningVerdict
        passed True / False, or None (not assessed) with the reason (:class:`TurningVerdict`).
    """
    if test.rudder_nominal_deg != TURNING_RUDDER_DEG:
        return TurningVerdict(None, f"MSC.137(76) §5.3.1 is assessed on the {TURNING_RUDDER_DEG:g} deg turning "
                                    f"circle (§4.2.2); this test held {abs(test.rudder_deg):.1f} deg")
    missing = [n for n in ("advance", "tactical_diameter") if n in test.not_measured]
    if missing:
        return TurningVerdict(None, "; ".join(f"{n.replace('_', ' ')} not measured: {test.not_measured[n]}"
                                              for n in missing))
    a, d = test.over_l("advance_m"), test.over_l("tactical_diameter_m")
    failed = []
    if a > ADVANCE_LIMIT_L:
        failed.append(f"advance {a:.2f} L > {ADVANCE_LIMIT_L:g} L")
    if d > TACTICAL_DIAMETER_LIMIT_L:
        failed.append(f"tactical diameter {d:.2f} L > {TACTICAL_DIAMETER_LIMIT_L:g} L")
    return TurningVerdict(not failed, "; ".join(failed) or None)


def initial_turning_verdict(test: TurningTest) -> TurningVerdict:
    """§5.3.2: with a 10° rudder, at most 2.5 L travelled (along the track) by the time the heading has changed 10°.

    Parameters
    ----------
    test : TurningTest
        The analysed test (:func:`analyse_turning`).

    Returns
    -------
    TurningVerdict
        passed True / False, or None (not assessed) with the reason (:class:`TurningVerdict`).
    """
    if test.rudder_nominal_deg != INITIAL_TURNING_RUDDER_DEG:
        return TurningVerdict(None, f"MSC.137(76) §5.3.2 is assessed with a {INITIAL_TURNING_RUDDER_DEG:g} deg "
                                    f"rudder; this test held {abs(test.rudder_deg):.1f} deg")
    if "initial_turning_distance" in test.not_measured:
        return TurningVerdict(None, "distance to 10 deg not measured: " + test.not_measured["initial_turning_distance"])
    d = test.over_l("initial_turning_distance_m")
    if d > INITIAL_TURNING_LIMIT_L:
        return TurningVerdict(False, f"{d:.2f} L travelled to 10 deg of heading change > {INITIAL_TURNING_LIMIT_L:g} L")
    return TurningVerdict(True, None)
