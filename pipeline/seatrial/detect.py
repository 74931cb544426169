"""Detect stage: zigzag reversals, periods and characteristics (with the
corrections to the ideal Kempf manoeuvre), course-keeping segments, and the
IMO MSC.137(76) overshoot verdict.

docs/conventions.md §4, Journée (1970) §3-§5. Conventions: angles [deg], times [s],
rudder positive = bow to starboard, course deviation y = psi - psi0.

Definitions (also used by seatrial.physics.journee.zigzag_characteristics):

- execute i (i = 0 first rudder): start of rudder ramp i, found by fitting a line
  to the ramp (15-85 % of the swing) and intersecting it with the previous
  plateau level; |delta_dot| is the line's slope.
- reversal i >= 1: t1,i = when s_{i-1} y crossed the trigger (local line fit),
  t2,i = execute i, y_ex,i = y(t2,i), y_max,i = heading extreme after execute i
  (local cubic fit), IMO overshoot angle = |y_max,i| - trigger.
- period k (1-based): from trigger crossing 2k-1 to 2k+1, holding the extremes
  after executes 2k-1 and 2k: y_g = mean of the two, y_a = half their difference,
  d_a = half the difference of the two rudder plateaus, t_r = 2 d_a / |delta_dot|.
- ideal manoeuvre (rudder order exactly at the trigger): with dy_i = s_{i-1} y_ex,i
  - trigger and dt_i = t2,i - t1,i, y_max,ideal,i = y_max,i - s_{i-1} dy_i (Journée
  §5) and t_p,ideal = t_p - 2 (dt_{2k-1} + dt_{2k}). Under Journée's assumption
  (yaw acceleration ~ 0 near t1) a delay dt shifts the rest of the half cycle by
  dy = r dt in heading, so the next trigger is reached dt later again: each
  delay lengthens the trigger-to-trigger period by 2 dt, not dt (the paper's
  "t_p - (t2 - t1)" read per half cycle). Verified by simulation in tests/stages/test_detect.py.
- characteristics: mean over periods 2 and 3 (the first carries the transient);
  fewer periods are used with a flag.

Kind and nominal angles from the data alone (no sidecar; docs/conventions.md §4):

- a zigzag's rudder is bang-bang: it holds a plateau at +-d about its centre between
  one ramp's end and the next execute, every plateau at the same amplitude
  (``_rudder_structure``: MIN_PLATEAU_FRACTION, MAX_LEVEL_SPREAD); an autopilot's rudder
  makes small, irregular corrections and holds no plateau. A record with at least 3
  executes is a zigzag when the median heading deviation at the reversals (on the side
  of the previous rudder) reaches ``COURSE_KEEPING_DEVIATION_DEG``, or reaches
  ``MIN_ZIGZAG_DEVIATION_DEG`` with a bang-bang rudder (a 5/1, 10/1, 15/1 reverses at
  about 1 deg); else course keeping.
- nominal rudder angle: the median plateau amplitude, snapped to a standard angle
  (``STANDARD_ANGLES``, 5..35 deg) within ``STANDARD_ANGLE_SNAP_DEG``; nominal trigger:
  the largest standard trigger (``STANDARD_TRIGGERS``: 1, 5, 10, 15, 20 deg) at most
  ``TRIGGER_ORDER_EARLY_DEG`` above the smallest deviation at a reversal (helmsman delays
  only add to it). The name of the zigzag is rudder/trigger
  (seatrial.physics.imo.zigzag_label: "10/5", "15/1").
- measured trigger (``trigger_measured_deg``): the median heading deviation at the
  reversals, on the side of the previous rudder [deg], i.e. the trigger plus the median
  yaw r x helmsman delay: what the helmsman actually did (stored beside the nominal one).

Sidecar against data (the data wins; never stored silently with the sidecar's label):

- ``kind = "zigzag"`` but fewer than 3 rudder executes, or a median heading deviation
  at the reversals (on the side of the previous rudder) below
  ``MIN_ZIGZAG_DEVIATION_DEG``: not a zigzag. An autopilot reverses the rudder about
  the set course (median deviation about -0.2 deg on simulated course keeping), a
  helmsman at the trigger. Kind ``other`` (no K, T, no J), with a warning naming the
  sidecar field.
- ``rudder_deg`` further than ``RUDDER_TOLERANCE`` from the measured plateau amplitude
  (half the median swing between consecutive plateaus), or a ``trigger_deg`` the
  median reversal comes ``TRIGGER_EARLY_DEG`` short of (the rudder reversed before the
  heading reached it) or that the heading passed long before it (more than
  ``TRIGGER_LATE_S`` and half the trigger: beyond a helmsman's delay): the angle
  inferred from the data replaces the sidecar's, and a flag (in the characteristics'
  ``flags``, hence in the warnings and the kt_estimates flags) names the sidecar field,
  both values and the evidence. A 10/10 labelled 20/20 is analysed as the 10/10 it is:
  overshoots measured from the 10 deg trigger, the 10/10 IMO limits.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from seatrial.common.errors import TrialDataError
from seatrial.common.rows import row_value
from seatrial.physics.imo import imo_verdict
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["APPROACH_WINDOW_S", "CHARACTERISTIC_PERIODS", "COURSE_KEEPING_DEVIATION_DEG", "Detection",
           "EARLY_ORDER_WARN_S", "EXTREME_BAND_MIN_DEG", "EXTREME_BAND_SIGMA", "EXTREME_SMOOTH_S", "LINE_FIT_MIN_S",
           "LINE_FIT_SAMPLES", "MAX_LEVEL_SPREAD", "MIN_APPROACH_S", "MIN_APPROACH_SAMPLES", "MIN_PLATEAU_FRACTION",
           "MIN_RUDDER_AMPLITUDE_DEG", "MIN_VALID_SAMPLES", "MIN_ZIGZAG_DEVIATION_DEG", "PLATEAU_TOL",
           "RAMP_FIT_FRACTIONS", "RAMP_HYSTERESIS", "RUDDER_TOLERANCE", "STANDARD_ANGLES", "STANDARD_ANGLE_SNAP_DEG",
           "STANDARD_TRIGGERS", "TRIGGER_EARLY_DEG", "TRIGGER_LATE_DEG", "TRIGGER_LATE_FRACTION", "TRIGGER_LATE_S",
           "TRIGGER_ORDER_EARLY_DEG", "TRIGGER_SNAP_MAX_DEG", "XX_SNAP_DEG", "XX_SNAP_FRACTION", "detect_trial",
           "side_of"]

#: standard nominal rudder angles of zigzags [deg]: 10 and 20 at sea (IMO MSC.137(76) §5.3.3,
#: the 10/10 and 20/20), 5 to 35 in steps of 5 in model basins (free-running model tests,
#: ITTC 7.5-02-06-01; the tanker model tests of issue #12 run 5/1 to 35/5)
STANDARD_ANGLES = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
#: standard heading triggers [deg]: 10 and 20 (MSC.137(76)), 1 and 5 of the small-angle basin
#: zigzags (5/1, 10/1, 15/1, 10/5, 35/5), 10 of a 20/10, 15 of a 15/15 (issue #12), 25 and 30 of
#: the model basins' and small craft's 25/25 and 30/30 (ITTC 7.5-04-02-01 §2.2.3; issue #21)
STANDARD_TRIGGERS = (1.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
#: a zigzag of a standard rudder angle X is an X/X when its median deviation at the reversals is
#: at most max(XX_SNAP_DEG, XX_SNAP_FRACTION x X) below X (_trigger_from_data) [deg, -]: a 10/5
#: (deviation 5-7 deg) stays a 10/5, a 20/10 a 20/10
XX_SNAP_DEG = 1.5
XX_SNAP_FRACTION = 0.15

# --- checks of the sidecar against the data (module docstring "Sidecar against data") ---
#: a record the sidecar calls a zigzag is one only if the median heading deviation at the
#: rudder reversals, on the side of the previous rudder, reaches half the smallest trigger
#: a sidecar may give (1 deg, seatrial.vessel.ANGLE_RANGE_DEG) [deg]
MIN_ZIGZAG_DEVIATION_DEG = 0.5
#: sidecar rudder_deg agrees with the plateaus when within max(abs, rel * nominal) [deg, -]
RUDDER_TOLERANCE = (1.5, 0.15)
#: sidecar trigger_deg is contradicted when the median reversal comes this far short of it [deg]
TRIGGER_EARLY_DEG = 1.5
#: ... or when the heading passed it this long before the median reversal [s] and this far
#: (max(TRIGGER_LATE_DEG, TRIGGER_LATE_FRACTION * trigger) [deg]). Measured on simulated fleets
#: (seatrial.sim.simulate.simulate_fleet, seeds 3-5, 120 zigzags, helmsman delays 0.5-3 s):
#: correctly labelled trials reverse a median <= 2.9 s and <= 4.4 deg after the trigger,
#: 20/20s labelled 10/10 a median >= 6.5 s and >= 10.6 deg after "10".
TRIGGER_LATE_S = 4.0
TRIGGER_LATE_DEG = 2.0
TRIGGER_LATE_FRACTION = 0.5

# --- thresholds of the detection itself (docs/conventions.md §4) ---
#: fewer valid samples than this are no record (TrialDataError ``too_short``) [-]
MIN_VALID_SAMPLES = 10
#: the base course psi0 is the mean heading over at most this long before the first execute [s]
APPROACH_WINDOW_S = 60.0
#: ... over at least MIN_APPROACH_S [s] and MIN_APPROACH_SAMPLES samples; a shorter approach
#: takes the heading at the first execute (with a warning)
MIN_APPROACH_S = 2.0
MIN_APPROACH_SAMPLES = 3
#: half-width of the local line fits (y at the executes, trigger crossings):
#: max(LINE_FIT_SAMPLES median sample intervals [-], LINE_FIT_MIN_S [s])
LINE_FIT_SAMPLES = 2.5
LINE_FIT_MIN_S = 1.0
#: a record the sidecar does not call a zigzag is course keeping when the median heading
#: deviation at its rudder reversals (side of the previous rudder) is below this [deg]
COURSE_KEEPING_DEVIATION_DEG = 1.5
#: a measured rudder angle within this of a standard angle (STANDARD_ANGLES) is that angle [deg]
STANDARD_ANGLE_SNAP_DEG = 1.5
#: the trigger from the data: the largest standard angle at most TRIGGER_ORDER_EARLY_DEG above
#: the smallest deviation at a reversal (a helmsman may order up to ~1 deg short of it) [deg] ...
TRIGGER_ORDER_EARLY_DEG = 1.0
#: ... and less than this below it (else the smallest deviation itself, rounded to 0.1 deg) [deg]
TRIGGER_SNAP_MAX_DEG = 4.0
#: moving-average length before the search of a heading extreme [s]
EXTREME_SMOOTH_S = 1.0
#: the peak region fitted by the cubic: samples within max(EXTREME_BAND_SIGMA * heading noise,
#: EXTREME_BAND_MIN_DEG) of the peak [-, deg]
EXTREME_BAND_SIGMA = 6.0
EXTREME_BAND_MIN_DEG = 0.01
#: a rudder reversed this long before the heading reached the trigger earns a warning [s]
EARLY_ORDER_WARN_S = 0.5
#: the periods whose mean gives the characteristics (the first carries the approach transient)
CHARACTERISTIC_PERIODS = (2, 3)
#: rudder ramps: half the 5..95 percentile range of the rudder below this is no zigzag rudder [deg]
MIN_RUDDER_AMPLITUDE_DEG = 2.0
#: ... a transition is the rudder beyond +-RAMP_HYSTERESIS of that amplitude about the centre [-]
RAMP_HYSTERESIS = 0.6
#: ... and the ramp's line is fitted to the samples between these fractions of the swing [-]
RAMP_FIT_FRACTIONS = (0.15, 0.85)
#: a zigzag rudder is bang-bang (docs/conventions.md §4): between a ramp's end and the next
#: execute it holds its plateau, i.e. stays within max(PLATEAU_TOL[0] [deg], PLATEAU_TOL[1] x
#: the plateau amplitude) of the plateau level, for at least MIN_PLATEAU_FRACTION of the samples,
#: and the plateau amplitudes |level - centre| spread by at most MAX_LEVEL_SPREAD of their median.
#: Measured on seatrial.sim.simulate records (1, 2, 10 Hz): 1782 zigzags 5/1 ... 35/5 of fleet
#: vessels, rudder noise 0.05 deg / 0.1 deg resolution or 0.3 deg / 1 deg, hold >= 99.2 % with a
#: spread <= 0.29; 200 course-keeping records (simulate_fleet seeds 0-9 and PD autopilots with
#: 1 deg rudder resolution) hold <= 58 % with a spread >= 0.64; the MARIN KVLCC2 runs 100 %, <= 0.08.
PLATEAU_TOL = (1.0, 0.1)
MIN_PLATEAU_FRACTION = 0.8
MAX_LEVEL_SPREAD = 0.5


@dataclass
class Detection:
    kind: str                                   # zigzag | course_keeping | other
    rudder_nominal_deg: float | None
    trigger_nominal_deg: float | None
    first_side: int | None                      # +1 starboard first, -1 port first
    psi0_deg: float | None
    periods: list[dict] = field(default_factory=list)          # zigzag_periods rows
    characteristics: dict | None = None                         # zigzag_characteristics row
    segments: list[tuple[float, float]] = field(default_factory=list)  # course keeping (t0, t1) [s]
    warnings: list[str] = field(default_factory=list)
    trigger_measured_deg: float | None = None    # median deviation at the reversals [deg] (module docstring)
    # the trial's one speed U0 [m/s] for K', T' and its source 'measured' | 'nominal', set by the
    # trial worker (seatrial.physics.speed.approach_speed; docs/conventions.md §5)
    approach_speed_mps: float | None = None
    approach_speed_source: str | None = None
    # a manoeuvre of a longer record (seatrial.segment; docs/conventions.md §4 "Stretches of a
    # record"): its order in the record (None: the whole record is the trial), where its window
    # starts in the record [s] (the frame's t starts at 0 there), the window (t0, t1) [s] of the
    # base course and the approach speed, where the base course comes from ('approach' | 'execute'
    # | 'centre'; None: the whole-record rule), and the longest hole in the zigzag [s]
    manoeuvre: int | None = None
    record_t0_s: float | None = None
    approach_window_s: tuple[float, float] | None = None
    base_course_from: str | None = None
    max_hole_s: float | None = None
    hole_at_s: float | None = None          # start [s] of a hole longer than segment.MAX_HOLE_PERIOD_FRACTION
    # a measured approach speed that looks like a unit mistake (physics.speed.unit_mismatch), set
    # by the trial worker with the approach speed: K', T' are then not ok
    speed_unit_problem: str | None = None
    speed_p90_mps: float | None = None          # its second statistic: the 90th-percentile speed [m/s]
    speed_positions_mps: float | None = None    # the speed from positions about the approach [m/s]


# --------------------------------------------------------------------------- small helpers
def _noise_sigma(y: np.ndarray) -> float:
    """Robust white-noise level [deg] from second differences (MAD)."""
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    return float(np.median(np.abs(d2 - np.median(d2))) / 0.6745 / math.sqrt(6.0))


def _fit_line(x, y):
    """Least-squares line through (x, y): (slope, value at the mean of x, mean of x).

    Closed form about the centroid, so it is well conditioned whatever the offset of x
    (absolute times, or a point far from the samples); slope 0 for a single x value."""
    xm = x.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    ym = float(y.mean())
    slope = float(dx @ (y - ym)) / sxx if sxx > 0 else 0.0
    return slope, ym, float(xm)


def _line_at(t, y, tc, half_width, min_pts=2):
    """Value at ``tc`` of a straight line fitted to samples within ``half_width`` of it."""
    a = int(np.searchsorted(t, tc - half_width, side="left"))
    b = int(np.searchsorted(t, tc + half_width, side="right"))
    if b - a < min_pts:
        k = int(np.clip(np.searchsorted(t, tc), 1, t.size - 1))
        a, b = max(0, k - 1), min(t.size, k + 1)
    if b - a < 2:
        return float(y[a])
    slope, ym, xm = _fit_line(t[a:b], y[a:b])
    return ym + slope * (tc - xm)


def _crossing(t, y, level, lo, hi, half_width):
    """First upward crossing of ``level`` by ``y`` in [lo, hi], refined by a local line fit."""
    sel = np.nonzero((t >= lo) & (t <= hi))[0]
    if sel.size < 2:
        return math.nan
    above = y[sel] >= level
    k = np.nonzero(above[1:] & ~above[:-1])[0]
    if k.size == 0:
        return math.nan
    i0 = sel[k[0]]
    ta, tb, ya, yb = t[i0], t[i0 + 1], y[i0], y[i0 + 1]
    tc = ta + (tb - ta) * (level - ya) / (yb - ya) if yb != ya else ta
    a = int(np.searchsorted(t, tc - half_width, side="left"))
    b = int(np.searchsorted(t, tc + half_width, side="right"))
    if b - a >= 3:
        slope, ym, xm = _fit_line(t[a:b], y[a:b])
        if slope > 0:
            tc2 = xm + (level - ym) / slope
            if abs(tc2 - tc) <= half_width:
                tc = tc2
    return float(tc)


def _extreme(t, ys, lo, hi, band, smooth_n):
    """Maximum of ``ys`` in [lo, hi] refined by a cubic fit to the samples within ``band``
    of the peak. Returns (t_peak, value) or NaNs when the peak sits on the interval edge."""
    sel = np.nonzero((t >= lo) & (t <= hi))[0]
    if sel.size < 3:
        return math.nan, math.nan
    v = ys[sel]
    vs = np.convolve(v, np.ones(smooth_n) / smooth_n, mode="same") if smooth_n > 1 else v
    k = int(np.argmax(vs[smooth_n // 2: v.size - smooth_n // 2]) + smooth_n // 2) if v.size > smooth_n else int(np.argmax(vs))
    if k <= smooth_n // 2 or k >= v.size - 1 - smooth_n // 2:  # peak on the edge: not an extreme
        return math.nan, math.nan
    peak = vs[k]
    a = k
    while a > 0 and vs[a - 1] >= peak - band:
        a -= 1
    b = k
    while b < v.size - 1 and vs[b + 1] >= peak - band:
        b += 1
    a, b = max(0, min(a, k - 2)), min(v.size - 1, max(b, k + 2))
    tt = t[sel[a:b + 1]]
    yy = v[a:b + 1]
    tc = t[sel[k]]
    deg = 3 if yy.size >= 6 else 2
    # least squares in x = (t - tc) / w (w the half-width: a well-conditioned Vandermonde)
    w = float(max(tc - tt[0], tt[-1] - tc))
    x = (tt - tc) / w
    c = np.linalg.lstsq(np.vander(x, deg + 1, increasing=True), yy, rcond=None)[0]
    # the maximum of a polynomial on [x0, x1] is at an end or at a stationary point
    cand = [x[0], x[-1], *_stationary_points(c)]
    cand = np.array([z for z in cand if x[0] <= z <= x[-1]])
    vals = np.polynomial.polynomial.polyval(cand, c)
    j = int(np.argmax(vals))
    return float(tc + w * cand[j]), float(vals[j])


def _stationary_points(c):
    """Real roots of the derivative of c[0] + c[1] x + c[2] x^2 (+ c[3] x^3)."""
    if c.size == 3:
        return [-c[1] / (2.0 * c[2])] if c[2] != 0 else []
    qa, qb, qc = 3.0 * c[3], 2.0 * c[2], c[1]     # qa x^2 + qb x + qc = 0
    if abs(qa) <= 1e-12 * (abs(qb) + abs(qc)):
        return [-qc / qb] if qb != 0 else []
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0:
        return []
    q = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))  # stable form (no cancellation)
    roots = [q / qa]
    if q != 0:
        roots.append(qc / q)
    return roots


def _nominal(value):
    """The standard angle within STANDARD_ANGLE_SNAP_DEG of ``value`` [deg], else ``value``
    rounded to 0.1 deg."""
    near = min(STANDARD_ANGLES, key=lambda s: abs(s - value))
    return near if abs(near - value) <= STANDARD_ANGLE_SNAP_DEG else round(float(value), 1)


def side_of(meta_side) -> int | None:
    """The side of the first rudder execute from a sidecar's ``first_side``.

    Parameters
    ----------
    meta_side : str or int, optional
        ``starboard``/``stbd``/``sb``/``+1``/``1`` or ``port``/``ps``/``-1`` (any case).

    Returns
    -------
    int or None
        +1 starboard, -1 port, None when missing or unknown.
    """
    if meta_side is None:
        return None
    s = str(meta_side).strip().lower()
    if s in ("starboard", "stbd", "sb", "+1", "1"):
        return 1
    if s in ("port", "ps", "-1"):
        return -1
    return None


def _segments(t, gap_before):
    """Continuous (t0, t1) stretches split at flagged gaps."""
    if t.size == 0:
        return []
    cuts = np.nonzero(gap_before)[0] if gap_before is not None else np.array([], dtype=int)
    cuts = [c for c in cuts if 0 < c < t.size]
    bounds = [0, *cuts, t.size]
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= 2]


# --------------------------------------------------------------------------- rudder analysis
@dataclass
class _Ramps:
    center: float
    amp: float
    sides: list            # +1/-1 per execute
    t_exec: list           # [s]
    t_end: list            # ramp end [s]
    rate: list             # [deg/s]
    level: list            # plateau after execute i [deg]
    approach_level: float  # rudder before the first execute [deg]


def _find_ramps(t, d) -> _Ramps | None:
    """The rudder ramps of a zigzag: executes, ramp ends, rates and plateaus (module docstring;
    t [s], d [deg]), or None when the rudder holds no reversals."""
    lo, hi = np.percentile(d, (5, 95))
    center, amp = 0.5 * (hi + lo), 0.5 * (hi - lo)
    if amp < MIN_RUDDER_AMPLITUDE_DEG:
        return None
    x = d - center
    thr = RAMP_HYSTERESIS * amp
    # hysteresis on +-thr, vectorised: keep only samples beyond a threshold, then sign changes
    pos = x > thr
    neg = x < -thr
    marks = np.nonzero(pos | neg)[0]
    if marks.size == 0:
        return None
    sgn = np.where(pos[marks], 1, -1)
    change = np.nonzero(np.diff(sgn) != 0)[0] + 1
    trans = [int(marks[0])] + [int(marks[c]) for c in change]
    sides = [int(sgn[0])] + [int(sgn[c]) for c in change]
    if len(trans) < 2:
        return None
    # plateau level after each transition
    levels = []
    for k, j in enumerate(trans):
        j1 = trans[k + 1] if k + 1 < len(trans) else d.size
        v = sides[k] * x[j:j1]
        top = np.percentile(v, 90)
        lv = np.median(v[v >= 0.85 * top]) if np.any(v >= 0.85 * top) else top
        levels.append(center + sides[k] * lv)
    # approach level before the first ramp
    pre = d[:trans[0]]
    app = float(np.median(pre)) if pre.size else float(center)
    if pre.size:
        f = (pre - app) / (levels[0] - app) if levels[0] != app else np.zeros_like(pre)
        keep = pre[f < 0.1]
        if keep.size:
            app = float(np.median(keep))
    t_exec, t_end, rate = [], [], []
    prev = app
    for k, j in enumerate(trans):
        new = levels[k]
        span = new - prev
        f = (d - prev) / span
        a = j
        lo_bound = trans[k - 1] if k > 0 else 0
        while a - 1 > lo_bound and f[a - 1] > RAMP_FIT_FRACTIONS[0]:
            a -= 1
        b = j
        hi_bound = trans[k + 1] if k + 1 < len(trans) else d.size
        while b + 1 < hi_bound and f[b + 1] < RAMP_FIT_FRACTIONS[1]:
            b += 1
        idx = np.arange(a, b + 1)
        idx = idx[(f[idx] >= RAMP_FIT_FRACTIONS[0]) & (f[idx] <= RAMP_FIT_FRACTIONS[1])]
        if idx.size < 2:
            idx = np.array([max(j - 1, 0), j])
        slope, ym, xm = _fit_line(t[idx], d[idx])
        t0 = xm + (prev - ym) / slope if slope * span > 0 else math.nan
        # a fit that is flat (quantised samples of one value) or whose execute falls outside
        # the stretch since the previous transition is no ramp: use the two samples around
        # the threshold crossing (x[j-1] is not beyond it, x[j] is, so they differ)
        if not (t[lo_bound] <= t0 <= t[j]):
            i0 = max(j - 1, 0)
            slope = (d[j] - d[i0]) / (t[j] - t[i0]) if j > i0 else 0.0
            ym, xm = float(d[j]), float(t[j])
            t0 = xm + (prev - ym) / slope if slope != 0 else float(t[j])
        t_exec.append(float(t0))
        t_end.append(float(xm + (new - ym) / slope) if slope != 0 else float(t[j]))
        rate.append(float(abs(slope)))
        prev = new
    return _Ramps(center, amp, sides, t_exec, t_end, rate, levels, app)


def _rudder_structure(t, d, ramps: _Ramps) -> tuple[float, float]:
    """(plateau fraction, level spread) of the rudder between executes.

    plateau fraction [-]: of the samples from one ramp's end to the next execute (every
    complete half cycle), the share within max(PLATEAU_TOL) of that plateau's level;
    level spread [-]: (max - min) of the plateau amplitudes |level - centre| over their median."""
    n = len(ramps.t_exec)
    on, tot = 0, 0
    for i in range(n - 1):
        sel = (t >= ramps.t_end[i]) & (t < ramps.t_exec[i + 1])
        k = int(np.count_nonzero(sel))
        if k == 0:
            continue
        tol = max(PLATEAU_TOL[0], PLATEAU_TOL[1] * abs(ramps.level[i] - ramps.center))
        on += int(np.count_nonzero(np.abs(d[sel] - ramps.level[i]) <= tol))
        tot += k
    frac = on / tot if tot else 0.0
    a = np.abs(np.asarray(ramps.level) - ramps.center)
    med = float(np.median(a))
    spread = float((a.max() - a.min()) / med) if med > 0 else math.inf
    return frac, spread


def _trigger_contradiction(t, y, te, sides, exc, trig, hw) -> str | None:
    """Why the heading record contradicts a nominal trigger ``trig`` [deg], or None.

    ``exc[i-1]`` = s_{i-1} y at execute i (deviation on the side of the previous rudder).
    Contradicted when the median reversal comes ``TRIGGER_EARLY_DEG`` short of the
    trigger, or when the heading passed the trigger a median ``TRIGGER_LATE_S`` and
    max(``TRIGGER_LATE_DEG``, ``TRIGGER_LATE_FRACTION`` trig) before the reversal: a
    helmsman answers in a few seconds."""
    med = float(np.median(exc))
    if med < trig - TRIGGER_EARLY_DEG:
        return f"the rudder was reversed at a median heading deviation of {med:.1f} deg, short of it"
    n = len(te)
    late = []
    for i in range(1, n):
        tc = _crossing(t, sides[i - 1] * y, trig, te[i - 1], te[i], hw)
        if math.isfinite(tc):
            late.append(te[i] - tc)
    if late:
        d_med = float(np.median(late))
        if d_med > TRIGGER_LATE_S and med - trig > max(TRIGGER_LATE_DEG, TRIGGER_LATE_FRACTION * trig):
            return (f"the heading passed it a median {d_med:.1f} s and {med - trig:.1f} deg before the rudder "
                    f"was reversed, longer than a helmsman's delay")
    return None


# --------------------------------------------------------------------------- steps of detect_trial
def _valid_samples(frame: pd.DataFrame):
    """The finite samples of a normalized frame: (t [s], psi [deg] unwrapped, rudder [deg],
    gap_before or None, warnings).

    Raises TrialDataError: ``no_heading`` / ``no_rudder`` for a missing column, ``too_short``
    under MIN_VALID_SAMPLES finite samples. A heading with 360 deg jumps (the contract says
    unwrapped) is unwrapped with a warning.
    """
    for col in ("t", "heading_deg", "rudder_deg"):
        if col not in frame.columns:
            raise TrialDataError(f"missing column '{col}'", field=col,
                                 reason="no_heading" if col == "heading_deg" else "no_rudder")
    t = frame["t"].to_numpy(dtype=float)
    psi = frame["heading_deg"].to_numpy(dtype=float)
    d = frame["rudder_deg"].to_numpy(dtype=float)
    ok = np.isfinite(t) & np.isfinite(psi) & np.isfinite(d)
    gap = frame["gap_before"].to_numpy(dtype=bool) if "gap_before" in frame.columns else None
    t, psi, d = t[ok], psi[ok], d[ok]
    if gap is not None:
        gap = gap[ok]
    warnings: list[str] = []
    if t.size < MIN_VALID_SAMPLES:
        raise TrialDataError(f"only {t.size} valid samples", field="heading_deg", reason="too_short")
    if np.any(np.abs(np.diff(psi)) > 180.0):
        psi = np.rad2deg(np.unwrap(np.deg2rad(psi)))
        warnings.append("heading had 360 deg jumps: unwrapped")
    return t, psi, d, gap, warnings


def _not_zigzag(kind: str, t, psi, gap, warnings: list[str]) -> Detection:
    """The Detection of a record that is no zigzag: its kind, mean heading, continuous segments."""
    return Detection(kind=kind, rudder_nominal_deg=None, trigger_nominal_deg=None, first_side=None,
                     psi0_deg=float(np.mean(psi)), periods=[], characteristics=None,
                     segments=_segments(t, gap), warnings=warnings)


def _base_course(t, psi, t_first: float) -> tuple[float, str | None]:
    """Base course psi0 [deg]: the mean heading over the straight approach (at most
    APPROACH_WINDOW_S before the first execute ``t_first`` [s]); the heading at the execute,
    with a warning, when the approach is shorter than MIN_APPROACH_S (docs/conventions.md §4)."""
    app_lo = max(t[0], t_first - APPROACH_WINDOW_S)
    sel = (t >= app_lo) & (t <= t_first)
    if np.count_nonzero(sel) < MIN_APPROACH_SAMPLES or t_first - app_lo < MIN_APPROACH_S:
        return (float(np.interp(t_first, t, psi)),
                f"approach shorter than {MIN_APPROACH_S:g} s: base course = heading at the first execute")
    return float(np.mean(psi[sel])), None


def _without_plateau_in_progress(d, ramps: _Ramps) -> _Ramps | None:
    """The ramps of a record that starts in the middle of a zigzag (no first execute,
    seatrial.segment): a rudder already beyond the hysteresis threshold at the first sample holds
    a plateau whose execute was never logged, so that plateau is no execute; the first ramp
    after it is execute 0."""
    x0 = float(d[0]) - ramps.center
    if not ramps.sides or ramps.sides[0] * x0 <= RAMP_HYSTERESIS * ramps.amp:
        return ramps
    if len(ramps.t_exec) < 2:
        return None
    return _Ramps(ramps.center, ramps.amp, ramps.sides[1:], ramps.t_exec[1:], ramps.t_end[1:], ramps.rate[1:],
                  ramps.level[1:], ramps.level[0])


def _manoeuvre_base_course(t, psi, te, sides, manoeuvre):
    """(psi0 [deg], source, window (t0, t1) [s] or None, warning, IMO block reason) of a zigzag
    manoeuvre (seatrial.segment.base_course: approach, execute or centre)."""
    import seatrial.segment as segment

    return segment.base_course(t, psi, np.asarray(te), np.asarray(sides), manoeuvre)


def _largest_hole(t, te, per, use):
    """(longest hole in the zigzag [s], its start [s], flag or None): seatrial.segment.largest_hole."""
    import seatrial.segment as segment

    return segment.largest_hole(t, float(te[0]), per, use, te)


def _kind_from_reversals(meta_kind: str | None, med_exc: float, n: int,
                         bang_bang: bool) -> tuple[str | None, str | None]:
    """(kind, warning) of a record with rudder reversals whose median heading deviation at the
    reversals, on the side of the previous rudder, is ``med_exc`` [deg]; kind None: a zigzag.

    Without a sidecar kind, a record is a zigzag when that deviation reaches
    COURSE_KEEPING_DEVIATION_DEG, or when its rudder is bang-bang (``bang_bang``,
    :func:`_rudder_structure`) and it reaches MIN_ZIGZAG_DEVIATION_DEG: a helmsman reverses at
    the trigger, 1 deg in a 5/1, 10/1 or 15/1, where an autopilot's small, irregular corrections
    reverse about the set course (median deviation about -0.2 deg on simulated course keeping)."""
    if meta_kind == "zigzag" and med_exc < MIN_ZIGZAG_DEVIATION_DEG:
        return "other", (f"sidecar kind = 'zigzag' contradicts the data: the median heading deviation at "
                         f"the {n - 1} rudder reversals is {med_exc:.2f} deg (a zigzag reverses at the "
                         f"trigger, at least {MIN_ZIGZAG_DEVIATION_DEG:g} deg); not analysed as a zigzag "
                         "(kind 'other')")
    if meta_kind == "zigzag" or med_exc >= COURSE_KEEPING_DEVIATION_DEG:
        return None, None
    if bang_bang and med_exc >= MIN_ZIGZAG_DEVIATION_DEG:
        return None, None
    return "course_keeping", None


def _nominal_rudder(ramps: _Ramps, meta_rudder: float | None) -> tuple[float, str | None]:
    """Nominal rudder angle [deg]: the sidecar's unless the plateaus contradict it (beyond
    RUDDER_TOLERANCE), then the measured one, with the flag that says so."""
    d_levels = np.asarray(ramps.level)
    rudder_data = _nominal(float(np.median(np.abs(d_levels - ramps.center))))
    if meta_rudder is None:
        return rudder_data, None
    rudder_nom = float(meta_rudder)
    swing = 0.5 * float(np.median(np.abs(np.diff(d_levels))))
    tol = max(RUDDER_TOLERANCE[0], RUDDER_TOLERANCE[1] * rudder_nom)
    if abs(swing - rudder_nom) > tol:
        return rudder_data, (f"sidecar rudder_deg = {meta_rudder:g} contradicts the rudder record "
                             f"(plateaus +-{swing:.1f} deg, tolerance {tol:.1f} deg); using the measured "
                             f"{rudder_data:g} deg")
    return rudder_nom, None


def _trigger_from_data(exc: np.ndarray, rudder_nom: float | None = None) -> float:
    """The trigger [deg] the reversals show: helmsman delays put the deviation at the execute
    beyond it (an early order up to TRIGGER_ORDER_EARLY_DEG short of it), so the largest
    standard trigger (STANDARD_TRIGGERS) at most that above the smallest deviation ``exc``
    [deg], when less than TRIGGER_SNAP_MAX_DEG below it; else that deviation to 0.1 deg.

    The X/X of a standard rudder angle X first (``rudder_nom``, the 10/10, 20/20, 30/30): the
    trigger is X when the median deviation lies at most max(XX_SNAP_DEG, XX_SNAP_FRACTION X)
    below it. The median, not the smallest: a hand-steered approach leaves the base course a few
    degrees off the helmsman's, which moves the reversals of one side down and of the other up
    (the pond's 20/20s and 30/30s of issue #21: 15.9-24.6 and 22.5-32.5 deg)."""
    if rudder_nom is not None and rudder_nom in STANDARD_TRIGGERS:
        med = float(np.median(exc))
        if med >= rudder_nom - max(XX_SNAP_DEG, XX_SNAP_FRACTION * rudder_nom):
            return float(rudder_nom)
    base = float(np.min(exc))
    cands = [s for s in STANDARD_TRIGGERS if s <= base + TRIGGER_ORDER_EARLY_DEG]
    return max(cands) if cands and base - max(cands) < TRIGGER_SNAP_MAX_DEG else round(base, 1)


def _nominal_trigger(t, y, te, sides, exc, hw, meta_trigger: float | None,
                     rudder_nom: float | None = None) -> tuple[float, str | None]:
    """Nominal trigger [deg]: the sidecar's unless the heading contradicts it
    (:func:`_trigger_contradiction`), then the one from the data, with the flag that says so."""
    trig_data = _trigger_from_data(exc, rudder_nom)
    if meta_trigger is None:
        return trig_data, None
    why = _trigger_contradiction(t, y, te, sides, exc, float(meta_trigger), hw)
    if why:
        return trig_data, (f"sidecar trigger_deg = {meta_trigger:g} contradicts the heading record "
                           f"({why}); using the measured {trig_data:g} deg")
    return float(meta_trigger), None


@dataclass
class _Reversals:
    """Per execute i (index 0: the first rudder, no reversal; NaN there): times [s] and angles [deg]."""

    t1: np.ndarray           # trigger crossing preceding execute i; t1[n]: after the last execute
    delay: np.ndarray        # t2,i - t1,i [s]
    t_max: np.ndarray        # time of the heading extreme after execute i [s]
    y_max: np.ndarray        # that extreme [deg]
    excess: np.ndarray       # s_{i-1} y_ex,i - trigger [deg]
    y_max_ideal: np.ndarray  # the extreme of the ideal manoeuvre [deg]
    overshoot: np.ndarray    # IMO overshoot angle |y_max,i| - trigger [deg]


def _reversal_events(t, y, te, sides, y_ex, trig, hw, band, smooth_n) -> _Reversals:
    """Trigger crossings, helmsman delays, heading extremes and their ideal-manoeuvre values
    (module docstring; docs/conventions.md §4, Journée (1970) §5)."""
    n = len(te)
    t1 = np.full(n + 1, np.nan)
    for i in range(1, n + 1):
        lo = te[i - 1]
        hi = te[i + 1] if i + 1 < n else t[-1]
        t1[i] = _crossing(t, sides[i - 1] * y, trig, lo, hi, hw)
    delay = np.array([te[i] - t1[i] if i >= 1 else np.nan for i in range(n)])
    t_max = np.full(n, np.nan)
    y_max = np.full(n, np.nan)
    for i in range(1, n):
        lo = te[i]
        hi = te[i + 1] if i + 1 < n else t[-1]
        tm, vm = _extreme(t, sides[i - 1] * y, lo, hi, band, smooth_n)
        t_max[i], y_max[i] = tm, sides[i - 1] * vm
    excess = np.array([sides[i - 1] * y_ex[i] - trig if i >= 1 else np.nan for i in range(n)])
    y_max_ideal = np.array([y_max[i] - sides[i - 1] * excess[i] if i >= 1 else np.nan for i in range(n)])
    overshoot = np.array([abs(y_max[i]) - trig if i >= 1 else np.nan for i in range(n)])
    return _Reversals(t1, delay, t_max, y_max, excess, y_max_ideal, overshoot)


def _periods(rev: _Reversals, d_levels: np.ndarray, rates: list) -> list[dict]:
    """zigzag_periods values of each complete period k (from trigger crossing 2k-1 to 2k+1;
    module docstring): t_p, t_p ideal [s], y_g, y_a (and ideal) [deg], d_a [deg], rudder
    centre [deg], rudder rate [deg/s], t_r = 2 d_a / |delta_dot| [s]."""
    n = rev.delay.size
    per = []
    k = 1
    while 2 * k + 1 <= n:
        j0, j1 = 2 * k - 1, 2 * k + 1
        if not (np.isfinite(rev.t1[j0]) and np.isfinite(rev.t1[j1])):
            break
        m1, m2 = rev.y_max[2 * k - 1], rev.y_max[2 * k]
        i1, i2 = rev.y_max_ideal[2 * k - 1], rev.y_max_ideal[2 * k]
        da = 0.5 * abs(d_levels[2 * k - 1] - d_levels[2 * k])
        rate = 0.5 * (rates[2 * k - 1] + rates[2 * k])
        tp = rev.t1[j1] - rev.t1[j0]
        per.append({
            "period": k, "t_p_s": tp,
            "t_p_ideal_s": tp - 2.0 * (rev.delay[2 * k - 1] + rev.delay[2 * k]),
            "y_g_deg": 0.5 * (m1 + m2), "y_a_deg": 0.5 * abs(m1 - m2),
            "y_g_ideal_deg": 0.5 * (i1 + i2), "y_a_ideal_deg": 0.5 * abs(i1 - i2),
            "d_a_deg": da, "rudder_center_deg": 0.5 * (d_levels[2 * k - 1] + d_levels[2 * k]),
            "period_rudder_rate_deg_s": rate, "t_r_s": 2.0 * da / rate,
        })
        k += 1
    return per


_PERIOD_KEYS = ("period", "t_p_s", "t_p_ideal_s", "y_a_deg", "y_a_ideal_deg", "y_g_deg",
                "y_g_ideal_deg", "d_a_deg", "rudder_center_deg", "period_rudder_rate_deg_s", "t_r_s")


def _reversal_rows(te, sides, ramps: _Ramps, y_ex, rev: _Reversals, per: list[dict]) -> list[dict]:
    """One zigzag_periods row per execute; the row of reversal 2k-1 carries period k."""
    by_rev = {2 * p["period"] - 1: p for p in per}
    rows = []
    for i in range(len(te)):
        row = {
            "reversal": i, "side": sides[i], "t_execute_s": te[i], "t_trigger_s": rev.t1[i] if i else None,
            "delay_s": rev.delay[i], "y_ex_deg": y_ex[i], "y_ex_excess_deg": rev.excess[i],
            "rudder_level_deg": ramps.level[i], "rudder_rate_deg_s": ramps.rate[i],
            "t_ramp_end_s": ramps.t_end[i], "t_extreme_s": rev.t_max[i], "y_max_deg": rev.y_max[i],
            "overshoot_deg": rev.overshoot[i], "y_max_ideal_deg": rev.y_max_ideal[i],
        }
        p = by_rev.get(i, {})
        for key in _PERIOD_KEYS:
            row[key] = p.get(key)
        rows.append({k: row_value(v) for k, v in row.items()})
    return rows


def _periods_used(per: list[dict]) -> tuple[list[dict], list[str]]:
    """The periods averaged into the characteristics (CHARACTERISTIC_PERIODS; the last one
    when fewer are complete) and the flags that say so."""
    flags = []
    use = [p for p in per if p["period"] in CHARACTERISTIC_PERIODS]
    if len(per) < 3:
        flags.append(f"only {len(per)} complete period(s): mean over fewer than periods 2-3")
        if not use:
            use = per[-1:]
    if not use:
        flags.append("no complete period")
    return use, flags


def _characteristics(use, per, ramps: _Ramps, rev: _Reversals, *, rudder_nom, trig, trig_measured, first_side,
                     psi0, sigma, te, t_end, vessel: Vessel | None, flags: list[str],
                     imo_block: str | None = None) -> dict:
    """The zigzag_characteristics row: means over the periods ``use``, the IMO MSC.137(76)
    overshoots and verdict (seatrial.physics.imo; L/V from ``vessel``, none without one)."""
    n = len(te)

    def mean(key):
        return float(np.mean([p[key] for p in use])) if use else math.nan

    first_os = rev.overshoot[1] if n > 1 else math.nan
    second_os = rev.overshoot[2] if n > 2 else math.nan
    lv = vessel.l_over_v_s if vessel is not None else math.nan
    verdict = imo_verdict(lv, rudder_nom, trig, first_os, second_os) if vessel is not None else None
    if verdict is not None and imo_block:
        # the standard's limits apply, its conditions do not: no verdict, with the reason (both,
        # where the standard has no limits for this zigzag either)
        reason = imo_block if verdict.first_limit_deg is not None else f"{verdict.reason}; {imo_block}"
        verdict = type(verdict)(verdict.first_limit_deg, verdict.second_limit_deg, None, reason)
    d_levels = np.asarray(ramps.level)
    da_all = 0.5 * float(np.median(np.abs(np.diff(d_levels))))
    char = {
        "kind": "zigzag", "rudder_nominal_deg": rudder_nom, "trigger_nominal_deg": trig,
        "trigger_measured_deg": trig_measured,
        "first_side": first_side, "psi0_deg": psi0, "n_executes": n, "n_periods": len(per),
        "periods_used": ",".join(str(p["period"]) for p in use),
        "d_a_deg": mean("d_a_deg") if use else da_all,
        "rudder_center_deg": mean("rudder_center_deg") if use else ramps.center,
        "approach_rudder_deg": ramps.approach_level,
        "rudder_rate_deg_s": mean("period_rudder_rate_deg_s") if use else float(np.median(ramps.rate)),
        "t_r_s": mean("t_r_s"), "t_p_s": mean("t_p_s"), "t_p_ideal_s": mean("t_p_ideal_s"),
        "y_a_deg": mean("y_a_deg"), "y_a_ideal_deg": mean("y_a_ideal_deg"),
        "y_g_deg": mean("y_g_deg"), "y_g_ideal_deg": mean("y_g_ideal_deg"),
        "mean_delay_s": float(np.nanmean(rev.delay[1:])) if n > 1 else math.nan,
        "heading_noise_deg": sigma, "t_first_execute_s": te[0], "t_end_s": t_end,
        "imo_first_overshoot_deg": first_os, "imo_second_overshoot_deg": second_os,
        "imo_first_limit_deg": verdict.first_limit_deg if verdict else None,
        "imo_second_limit_deg": verdict.second_limit_deg if verdict else None,
        "imo_pass": verdict.passed if verdict else None,
        "imo_reason": verdict.reason if verdict else "no vessel: L/V unknown",
        "l_over_v_s": lv, "flags": "; ".join(flags) or None,
    }
    return {k: row_value(v) for k, v in char.items()}


# --------------------------------------------------------------------------- public
def detect_trial(frame: pd.DataFrame, vessel: Vessel | None, meta: TrialMeta | None = None,
                 manoeuvre=None) -> Detection:
    """Detect the zigzag (or course-keeping) structure of a normalized trial.

    Parameters
    ----------
    frame : pandas.DataFrame
        With ``t`` [s], ``heading_deg`` [deg] (unwrapped), ``rudder_deg`` [deg]
        (+ = starboard); ``gap_before`` optional.
    vessel : Vessel or None
        L/V for the IMO limits; may be None: no verdict.
    meta : TrialMeta or None
        Kind, nominal angles, first side; every field optional.
    manoeuvre : seatrial.segment.Manoeuvre or None
        Of kind zigzag, whose window ``frame`` is (its times relative to the frame's), or None
        for the whole record. With it, the zigzag starts and ends as the standard says
        (docs/conventions.md §4 "Stretches of a record"): the base course is the mean heading
        over the steady approach (at most APPROACH_WINDOW_S before the first execute), the
        heading at the first execute (the mean over MIN_APPROACH_S before it) when there is no
        steady approach, or the zigzag's centre when the record starts in the middle of it (no
        first execute: the plateau in progress is no execute); without a steady approach at a
        steady speed there is no IMO verdict, with the reason.

    Returns
    -------
    detection : Detection
        Module docstring for the definitions (fields and units on the ``Detection``
        dataclass).

    Raises
    ------
    TrialDataError
        Reason ``too_short``, when fewer than MIN_VALID_SAMPLES valid samples remain.

    Notes
    -----
    Steps: clean the samples, find the rudder ramps, the base course and the deviations at
    the executes, decide the kind, the nominal angles (sidecar against data), the reversal
    events, the periods, the rows and the characteristics with the IMO verdict.
    """
    meta = meta or TrialMeta()
    t, psi, d, gap, warnings = _valid_samples(frame)
    if manoeuvre is not None and meta.kind not in (None, "zigzag"):
        warnings.append(f"sidecar kind = '{meta.kind}' contradicts the data: {manoeuvre.note} "
                        f"(a zigzag pattern); analysed as a zigzag")
        meta = dataclasses.replace(meta, kind=None)
    if meta.kind in ("course_keeping", "other"):
        return _not_zigzag(meta.kind, t, psi, gap, warnings)
    ramps = _find_ramps(t, d)
    if manoeuvre is not None and manoeuvre.t_execute_s is None and ramps is not None:
        ramps = _without_plateau_in_progress(d, ramps)
    if ramps is None or len(ramps.t_exec) < 3:
        if meta.kind == "zigzag":
            warnings.append("sidecar kind = 'zigzag' contradicts the data: no zigzag rudder pattern (fewer "
                            "than 3 rudder executes); not analysed as a zigzag (kind 'other')")
            return _not_zigzag("other", t, psi, gap, warnings)
        return _not_zigzag("course_keeping", t, psi, gap, warnings)
    n = len(ramps.t_exec)
    sides = ramps.sides
    te = np.asarray(ramps.t_exec)
    if manoeuvre is not None and manoeuvre.t_execute_s is not None \
            and manoeuvre.t_execute_s - te[0] > max(2.0 * float(np.median(np.diff(t))), 1.0):
        # the line fit reached back into a helmsman's slower moves before a one-sample step of the
        # rudder: the first execute is where the move to the plateau starts (seatrial.segment.ramp_start;
        # a sample or less apart, the line fit's intercept between the samples is the better)
        te = te.copy()
        te[0] = float(manoeuvre.t_execute_s)
        ramps.t_exec[0] = te[0]
    dt_med = float(np.median(np.diff(t)))
    if manoeuvre is None:
        psi0, why = _base_course(t, psi, te[0])
        source, window, imo_block = None, None, None
    else:
        psi0, source, window, why, imo_block = _manoeuvre_base_course(t, psi, te, sides, manoeuvre)
        if imo_block and why and why in imo_block:
            why = None  # said once, by the flag of the IMO verdict
    if why:
        warnings.append(why)
    y = psi - psi0
    sigma = _noise_sigma(y)
    hw = max(LINE_FIT_SAMPLES * dt_med, LINE_FIT_MIN_S)  # half-width of local line fits [s]
    y_ex = np.array([_line_at(t, y, te[i], hw) for i in range(n)])
    exc = np.array([sides[i - 1] * y_ex[i] for i in range(1, n)])  # deviation at reversal, side of prior rudder
    plateau_fraction, level_spread = _rudder_structure(t, d, ramps)
    bang_bang = plateau_fraction >= MIN_PLATEAU_FRACTION and level_spread <= MAX_LEVEL_SPREAD
    kind, why = _kind_from_reversals(meta.kind, float(np.median(exc)), n, bang_bang)
    if kind is not None:
        if why:
            warnings.append(why)
        return _not_zigzag(kind, t, psi, gap, warnings)

    rudder_nom, rudder_flag = _nominal_rudder(ramps, meta.rudder_deg)
    trig, trigger_flag = _nominal_trigger(t, y, te, sides, exc, hw, meta.trigger_deg, rudder_nom)
    sidecar_flags = [f for f in (rudder_flag, trigger_flag) if f]
    first_side = sides[0]
    ms = side_of(meta.first_side)
    if ms is not None and ms != first_side:
        warnings.append(f"sidecar first_side={meta.first_side} contradicts the rudder record; using the record")

    smooth_n = max(1, int(round(EXTREME_SMOOTH_S / dt_med)) | 1)
    band = max(EXTREME_BAND_MIN_DEG, EXTREME_BAND_SIGMA * sigma)  # peak region fitted by the cubic [deg]
    rev = _reversal_events(t, y, te, sides, y_ex, trig, hw, band, smooth_n)
    if np.any(np.isfinite(rev.delay) & (rev.delay < -EARLY_ORDER_WARN_S)):
        warnings.append("rudder ordered before the heading reached the trigger on some reversals")

    per = _periods(rev, np.asarray(ramps.level), ramps.rate)
    rows = _reversal_rows(te, sides, ramps, y_ex, rev, per)
    use, period_flags = _periods_used(per)
    flags = sidecar_flags + period_flags
    hole = hole_at = hole_flag = None
    if manoeuvre is not None:
        hole, hole_at, hole_flag = _largest_hole(t, te, per, use)
        flags += [f for f in (imo_block, hole_flag) if f]
    trig_measured = float(np.median(exc))
    char = _characteristics(use, per, ramps, rev, rudder_nom=rudder_nom, trig=trig, trig_measured=trig_measured,
                            first_side=first_side, psi0=psi0, sigma=sigma, te=te, t_end=float(t[-1]),
                            vessel=vessel, flags=flags, imo_block=imo_block)
    char["base_course_from"], char["max_hole_s"] = source, row_value(hole)
    warnings += flags
    return Detection(kind="zigzag", rudder_nominal_deg=rudder_nom, trigger_nominal_deg=trig,
                     first_side=first_side, psi0_deg=psi0, periods=rows, characteristics=char,
                     segments=[], warnings=warnings, trigger_measured_deg=trig_measured,
                     manoeuvre=getattr(manoeuvre, "order", None), approach_window_s=window,
                     base_course_from=source, max_hole_s=hole,
                     hole_at_s=hole_at if hole_flag else None)
