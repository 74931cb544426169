"""Segmentation: a record split into stretches, and the manoeuvres its trial rows are made of.

A logger writes what happened: a hand-steered start, a steady approach, a zigzag, a turning
circle, hours of course keeping, the rudder back to midships and the propeller stopped. This
module tells those stretches apart from the rudder, heading, yaw rate and speed alone
(docs/conventions.md §4 "Stretches of a record", with the bands and their sources). Pure and
vectorised: arrays in, frozen dataclasses out; the trial worker (seatrial.run.worker) cuts
each manoeuvre's window out of the record and hands it to seatrial.detect (zigzags), to the
turning stage (turning circles) or to the record criterion (course keeping).

Kinds of stretch:

- ``approach``: the steady approach before a manoeuvre's first execute: the rudder within
  APPROACH_RUDDER_BAND_DEG of its level at the execute and the yaw rate within
  APPROACH_YAW_RATE_BAND (MSC.137(76) §4.2.2 and §4.2.6.1: "a steady approach with zero yaw
  rate"), for at least MIN_APPROACH_S (at most APPROACH_STRETCH_MAX_S; its last
  APPROACH_WINDOW_S give the base course and the approach speed). Its speed is steady when it
  changes by at most SPEED_STEADY_FRACTION over those (MSC.137(76) §5.2.1.4: "steady approach at
  the test speed").
- ``zigzag``: three or more rudder plateaus in a row, alternately on either side of their
  centre at one amplitude (MAX_LEVEL_SPREAD), each reached from the previous one by a direct
  ramp (ITTC 7.5-04-02-01 §2.2.2; MSC.137(76) §4.2.6): from the first execute (the first
  rudder move to the first plateau) to the moment the rudder leaves the pattern (its return to
  midships after the last reversal), or the end of the record. A pattern of more than
  MAX_ZIGZAG_PERIODS periods or longer than MAX_ZIGZAG_S is no zigzag test (issue #26 item 5:
  a week of tiled zigzags is not one zigzag): stretch ``other`` with that reason.
- ``turning``: one rudder plateau of at least MIN_TURNING_RUDDER_DEG held while the heading
  turns at least TURNING_MIN_HEADING_CHANGE_DEG the rudder's way (MSC.137(76) §4.2.2: the
  turning circle; 180 deg is where its tactical diameter is measured, §4.2.4): from the
  execute to the end of the plateau. A zigzag plateau turns the heading 2 (trigger +
  overshoot), under 130 deg for every standard zigzag up to 30/30.
- ``course_keeping``: what remains, when it lasts at least MIN_COURSE_KEEPING_S, its heading
  stays within COURSE_KEEPING_HEADING_BAND_DEG of its median, its rudder within
  COURSE_KEEPING_RUDDER_BAND_DEG, and its measured speed changes by at most
  SPEED_STEADY_FRACTION (Hasegawa 1980 §2: a straight course at constant speed).
- ``other``: everything else (hand steering, accelerating from rest, stopping, a partial turn).

Manoeuvres (one trial row each): the zigzags and turning circles, in record order, and the
course-keeping stretches of a record that holds a zigzag or turning circle too (a record of
course keeping alone is analysed whole, as before this module: seatrial.detect).

Cost: one pass of rolling extrema and cumulative sums over the samples, then loops over the
rudder plateaus (tens per record); measured about 2 ms of CPU for a 15-min 10 Hz record
(bench: ``python -m bench segment``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

__all__ = ["APPROACH_RUDDER_BAND_DEG", "APPROACH_SMOOTH_S", "APPROACH_STRETCH_MAX_S", "APPROACH_WINDOW_S",
           "APPROACH_YAW_RATE_BAND", "COURSE_KEEPING_HEADING_BAND_DEG", "COURSE_KEEPING_RUDDER_BAND_DEG",
           "COURSE_KEEPING_STARTS", "HOLD_RANGE_DEG", "HOLD_WINDOW_S", "LEVEL_TOL_DEG", "MANOEUVRE_KINDS",
           "MAX_CENTRE_FRACTION", "MAX_HOLE_PERIOD_FRACTION", "MAX_LEVEL_SPREAD", "MAX_ZIGZAG_PERIODS", "MAX_ZIGZAG_S",
           "MERGE_GAP_S", "MERGE_LEVEL_DEG", "MERGE_LEVEL_FRACTION", "MIN_APPROACH_S", "MIN_COURSE_KEEPING_S",
           "MIN_HALF_CYCLE_TURN_DEG", "MIN_PLATEAU_S", "MIN_RAMP_RATE_DEG_S", "MIN_REVERSAL_SWING_DEG",
           "MIN_TURNING_RUDDER_DEG", "MIN_ZIGZAG_AMPLITUDE_DEG", "MIN_ZIGZAG_PLATEAUS", "Manoeuvre", "PRE_EXECUTE_S",
           "RAMP_RATE_FRACTION", "RAMP_SLACK_S", "RAMP_SMOOTH_S", "REVERSAL_HEADING_FRACTION",
           "REVERSAL_HEADING_TOL_DEG", "SPEED_STEADY_FRACTION", "STRETCH_KINDS", "Segmentation", "Stretch",
           "TURNING_MIN_HEADING_CHANGE_DEG", "base_course", "held_mask", "largest_hole", "ramp_start",
           "relative_change", "rudder_plateaus", "segment_record", "steady_approach"]

# --- rudder plateaus (docs/conventions.md §4 "Stretches of a record") ---
#: a sample is on a plateau when the rudder's range over HOLD_WINDOW_S about it is at most
#: HOLD_RANGE_DEG [s, deg]: a ramp at the standard steering rate (2.32 deg/s, SOLAS II-1 Reg.
#: 29.3.2) spans 4.6 deg in 2 s; rudder-indicator noise (0.3 deg) with a 1 deg resolution spans 2
HOLD_WINDOW_S = 2.0
HOLD_RANGE_DEG = 2.5
#: held runs closer than max(MERGE_GAP_S [s], 3 samples) whose levels differ by at most max(MERGE_LEVEL_DEG [deg],
#: MERGE_LEVEL_FRACTION x the level) are one (the USV's rudder creeps 3 deg at 30 deg under load)
MERGE_GAP_S = 1.0
MERGE_LEVEL_DEG = 1.5
MERGE_LEVEL_FRACTION = 0.1
#: a plateau lasts at least this long [s] (and 3 samples)
MIN_PLATEAU_S = 2.0

# --- zigzag patterns ---
#: consecutive zigzag plateaus differ by at least this much [deg] (twice detect.MIN_RUDDER_AMPLITUDE_DEG)
MIN_REVERSAL_SWING_DEG = 4.0
#: ... and the ramp between them is direct: no longer than |swing| / MIN_RAMP_RATE_DEG_S + RAMP_SLACK_S
#: [deg/s, s] (half the slowest steering gear of the simulated fleets, 2.32 / 2), within the two levels
MIN_RAMP_RATE_DEG_S = 1.0
RAMP_SLACK_S = 3.0
#: the plateaus of one side agree within max(LEVEL_TOL_DEG, MAX_LEVEL_SPREAD x the amplitude)
#: [deg, -] (detect.MAX_LEVEL_SPREAD: simulated zigzags spread <= 0.29, course keeping >= 0.64)
LEVEL_TOL_DEG = 1.5
MAX_LEVEL_SPREAD = 0.5
#: a zigzag has at least this many plateaus (3 executes: MSC.137(76) §4.2.6, the 10/10's third execute)
MIN_ZIGZAG_PLATEAUS = 3
#: ... and from its third reversal on, each comes at the heading of the one two before it, within
#: max(REVERSAL_HEADING_TOL_DEG [deg], REVERSAL_HEADING_FRACTION x the pattern's median swing [-])
#: (the pond's hand-set base course leaves one side's reversals 2.8 deg apart, the USV's early
#: reversal 8.4 deg in a 35 deg swing; a helmsman steering to a new course after the zigzag, or
#: reversing about the base course, reverses elsewhere)
REVERSAL_HEADING_TOL_DEG = 3.0
REVERSAL_HEADING_FRACTION = 0.5
#: its plateaus lie at least MIN_ZIGZAG_AMPLITUDE_DEG [deg] either side of their centre (the smallest
#: zigzag is a 5/1), and the centre (the neutral rudder angle, about 1 deg) within
#: MAX_CENTRE_FRACTION of that amplitude: a helmsman's corrections at -13/-7 deg are no zigzag [-]
MIN_ZIGZAG_AMPLITUDE_DEG = 4.0
MAX_CENTRE_FRACTION = 0.5
#: and the heading answers: between its reversals (the plateaus but the first and last) the
#: heading turns the rudder's way by a median of at least this [deg] (2 x trigger in a zigzag,
#: 2 deg in a 5/1; a hand-steered straight course moves it a few tenths)
MIN_HALF_CYCLE_TURN_DEG = 1.0
#: longer patterns are no zigzag test (issue #26 item 5): periods [-], duration [s]. The longest
#: zigzag records of the project (the sample tanker's 9 executes, 4 periods, 43 min; a 15-min
#: 10 Hz fleet record of a fast ship, about 15 periods) are well inside
MAX_ZIGZAG_PERIODS = 40
MAX_ZIGZAG_S = 3.0 * 3600.0

# --- turning circles ---
#: a turning circle holds at least this rudder [deg] (MSC.137(76) §4.2.2 asks for 35 deg; model
#: basins turn at 10-35 deg; below 5 deg the turn is a spiral test's, not a turning circle)
MIN_TURNING_RUDDER_DEG = 5.0
#: ... while the heading turns at least this much the rudder's way [deg] (MSC.137(76) §4.2.4)
TURNING_MIN_HEADING_CHANGE_DEG = 180.0

# --- steady approach ---
#: the approach's rudder stays within this of its level at the execute [deg] (the MARIN KVLCC2
#: approaches hold theirs to 0.01 deg, the simulated ones to 0.3 deg with noise; a helmsman's
#: corrections on the pond move it 5-10 deg)
APPROACH_RUDDER_BAND_DEG = 1.5
#: ... its yaw rate within max(abs [deg/s], r' = r L/U [-]) of zero ("zero yaw rate"): r' = 0.02 is
#: 1.1 deg of heading per ship length; 0.1 deg/s covers ROT noise and what a 10-s mean leaves of a
#: wave's yaw (the MARIN and simulated approaches stay below 0.04 deg/s, the simulated fleets'
#: wave yaw leaves 0.06 deg/s, the pond's hand-steered approaches reach 0.3 deg/s)
APPROACH_YAW_RATE_BAND = (0.1, 0.02)
#: rudder and yaw rate are averaged over this long before each sample before the bands are applied
#: [s]: a wave's yaw (the simulated fleets' 0.4 deg at 7.5-11 s, 0.3 deg/s of yaw rate) and an
#: autopilot's answer to it average out, a helmsman's 5-10 deg corrections over 10-20 s do not
APPROACH_SMOOTH_S = 10.0
#: a steady approach lasts at least MIN_APPROACH_S [s] of the record (and 3 samples): a log may
#: start shortly before the execute (the MARIN KVLCC2 records hold 3.7-7 s of their approaches,
#: 0.1-0.2 L/U), so the bands, not the duration, tell a steady approach from a helmsman's pause ...
MIN_APPROACH_S = 2.0
#: ... and its last APPROACH_WINDOW_S [s] give the base course and the approach speed
#: (detect.APPROACH_WINDOW_S, the same 60 s); the approach stretch itself (and the manoeuvre's
#: window) reaches back at most APPROACH_STRETCH_MAX_S [s]: a steady run longer than that before a
#: manoeuvre is course keeping (the trial day's approaches on the autopilot last 5-25 min, while the
#: ship regains its speed after a turn)
APPROACH_WINDOW_S = 60.0
APPROACH_STRETCH_MAX_S = 1800.0
#: without a steady approach the manoeuvre's window starts at least this long before its first
#: execute [s] (_lead_in: up to APPROACH_WINDOW_S while the speed is within SPEED_STEADY_FRACTION)
PRE_EXECUTE_S = 5.0
#: a speed is steady over a stretch when it changes by at most this fraction of its mean [-]
#: (least-squares slope x duration / mean; the MARIN and simulated approaches change < 1 %)
SPEED_STEADY_FRACTION = 0.10

# --- course keeping ---
#: (5 min: a J needs minutes of a course; what is left between a manoeuvre and the next one's
#: approach, a helmsman bringing the ship back, is shorter)
MIN_COURSE_KEEPING_S = 300.0
COURSE_KEEPING_HEADING_BAND_DEG = 15.0
COURSE_KEEPING_RUDDER_BAND_DEG = 15.0

STRETCH_KINDS = ("approach", "zigzag", "turning", "course_keeping", "other")
MANOEUVRE_KINDS = ("zigzag", "turning", "course_keeping")


@dataclass(frozen=True)
class Stretch:
    """One stretch of a record: ``kind`` (STRETCH_KINDS), samples ``i0:i1`` of the valid
    samples, times ``t0_s``..``t1_s`` [s], ``manoeuvre`` (1-based order of the manoeuvre it
    belongs to, its approach included; None for the rest) and ``note``."""

    kind: str
    i0: int
    i1: int
    t0_s: float
    t1_s: float
    manoeuvre: int | None = None
    note: str | None = None


@dataclass(frozen=True)
class Manoeuvre:
    """One manoeuvre of a record, the window of its trial row.

    ``kind``: zigzag | turning | course_keeping; ``order``: 1-based in the record;
    ``t0_s``..``t1_s`` [s]: the window (the approach's start, or PRE_EXECUTE_S before the first
    execute without one, or the stretch's start, to the manoeuvre's end); ``t_execute_s``: the
    first execute found by the segmentation (the start of the ramp to the first plateau; detect
    refines it by a line fit), None when the record starts in the middle of the manoeuvre;
    ``approach_s``: (start, end) [s] of the steady approach, None when there is none;
    ``approach_note``: why there is no steady approach, or why its speed is not steady;
    ``speed_steady``: whether the approach's speed is steady (None: not measured);
    ``plateaus``: the rudder levels of the pattern [deg]; ``note``: evidence for the kind."""

    kind: str
    order: int
    t0_s: float
    t1_s: float
    t_execute_s: float | None = None
    approach_s: tuple[float, float] | None = None
    approach_note: str | None = None
    speed_steady: bool | None = None
    speed_change: float | None = None
    plateaus: tuple[float, ...] = ()
    note: str | None = None


@dataclass(frozen=True)
class Segmentation:
    """``stretches`` cover the record in order; ``manoeuvres`` are the trial rows' windows;
    ``warnings`` name what the segmentation set aside (e.g. a pattern too long for a zigzag)."""

    stretches: tuple[Stretch, ...]
    manoeuvres: tuple[Manoeuvre, ...]
    warnings: tuple[str, ...] = ()

    def found(self, kind: str) -> list[Manoeuvre]:
        return [m for m in self.manoeuvres if m.kind == kind]


@dataclass
class _Plateau:
    i0: int          # first sample
    i1: int          # one past the last sample
    level: float     # mean rudder [deg]


# --------------------------------------------------------------------------- small helpers
def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the True runs of ``mask`` (ends exclusive), vectorised."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]


def _width(dt: float, seconds: float, minimum: int = 3) -> int:
    return max(minimum, int(round(seconds / dt)) | 1)


def relative_change(t: np.ndarray, y: np.ndarray) -> float:
    """Relative change of ``y`` over ``t`` [-]: least-squares slope x duration / mean.

    Of the finite samples (NaN with fewer than 3 or a mean <= 0). A zigzag's periodic speed loss
    averages out of the slope; an acceleration does not.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    y : ndarray
        The quantity (e.g. a speed [m/s]); its unit cancels.

    Returns
    -------
    change : float
        Slope x duration / mean of ``y`` [-] (NaN with fewer than 3 finite samples or a mean <= 0).
    """
    ok = np.isfinite(t) & np.isfinite(y)
    if np.count_nonzero(ok) < 3:
        return math.nan
    tt, yy = t[ok], y[ok]
    m = float(yy.mean())
    dt = tt - tt.mean()
    sxx = float(dt @ dt)
    if not (m > 0 and sxx > 0):
        return math.nan
    slope = float(dt @ (yy - m)) / sxx
    return slope * float(tt[-1] - tt[0]) / m


# --------------------------------------------------------------------------- plateaus
def held_mask(t: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Samples at which the rudder holds its angle.

    Its range over HOLD_WINDOW_S about them is at most HOLD_RANGE_DEG (rolling extrema,
    vectorised).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    d : ndarray
        Rudder angle [deg].

    Returns
    -------
    held : ndarray of bool
        True where the rudder holds its angle [-], one per sample.
    """
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    w = _width(dt, HOLD_WINDOW_S)
    return (maximum_filter1d(d, w, mode="nearest") - minimum_filter1d(d, w, mode="nearest")) <= HOLD_RANGE_DEG


def rudder_plateaus(t: np.ndarray, d: np.ndarray) -> list[_Plateau]:
    """The rudder's plateaus.

    Maximal stretches whose rudder range over HOLD_WINDOW_S stays within HOLD_RANGE_DEG, neighbours
    at one level merged (MERGE_GAP_S, MERGE_LEVEL_DEG, MERGE_LEVEL_FRACTION), at least
    MIN_PLATEAU_S long. Vectorised but for the merge over the runs.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    d : ndarray
        Rudder angle [deg].

    Returns
    -------
    plateaus : list of _Plateau
        In record order; each has ``i0`` (first sample), ``i1`` (one past the last sample) and
        ``level`` (mean rudder [deg]). Empty with fewer than 3 samples.
    """
    n = d.size
    if n < 3:
        return []
    dt = float(np.median(np.diff(t)))
    starts, ends = _runs(held_mask(t, d))
    if starts.size == 0:
        return []
    cs = np.concatenate([[0.0], np.cumsum(d)])
    sums = cs[ends] - cs[starts]
    counts = (ends - starts).astype(float)
    # merge neighbours: a short interruption (a noise spike, one bad sample) at one level
    levels = sums / counts
    gap_s = t[np.minimum(starts[1:], n - 1)] - t[ends[:-1] - 1]
    tol = np.maximum(MERGE_LEVEL_DEG, MERGE_LEVEL_FRACTION * np.abs(levels[1:]))
    # (index-adjacent runs merge whatever the time between them: a hole in the log is no rudder move)
    joins = ((gap_s <= max(MERGE_GAP_S, 3.0 * dt)) | (starts[1:] - ends[:-1] <= 3)) & (np.abs(np.diff(levels)) <= tol)
    group = np.concatenate([[0], np.cumsum(~joins)])
    g_start = np.full(group[-1] + 1, n, dtype=int)
    np.minimum.at(g_start, group, starts)
    g_end = np.zeros(group[-1] + 1, dtype=int)
    np.maximum.at(g_end, group, ends)
    g_sum = np.bincount(group, weights=sums)
    g_cnt = np.bincount(group, weights=counts)
    dur = t[g_end - 1] - t[g_start]
    keep = (dur >= MIN_PLATEAU_S) & (g_end - g_start >= 3)
    return [_Plateau(int(a), int(b), float(s / c))
            for a, b, s, c in zip(g_start[keep], g_end[keep], g_sum[keep], g_cnt[keep])]


def _direct(t, d, p: _Plateau, q: _Plateau) -> bool:
    """Whether the rudder goes from plateau ``p`` straight to ``q``: a swing of at least
    MIN_REVERSAL_SWING_DEG, within both levels (max(LEVEL_TOL_DEG, 10 % of the swing)), no
    slower than MIN_RAMP_RATE_DEG_S."""
    swing = abs(q.level - p.level)
    if swing < MIN_REVERSAL_SWING_DEG:
        return False
    gaps = np.diff(t[p.i1 - 1:q.i0 + 1])
    step = float(np.median(np.diff(t[p.i0:p.i1]))) if p.i1 - p.i0 > 1 else float(np.median(gaps))
    # the ramp's time without the holes of the log (a hole is no rudder move: capped at 3 steps)
    if float(np.minimum(gaps, 3.0 * step).sum()) > swing / MIN_RAMP_RATE_DEG_S + RAMP_SLACK_S:
        return False
    between = d[p.i1:q.i0]
    if between.size:
        tol = max(LEVEL_TOL_DEG, 0.1 * swing)  # a rudder that creeps under load (the USV's, 2 deg)
        lo, hi = min(p.level, q.level) - tol, max(p.level, q.level) + tol
        if between.min() < lo or between.max() > hi:
            return False
    return True


def _chains(t, psi, d, plats: list[_Plateau]) -> list[tuple[int, int]]:
    """Index ranges [a, b) of the plateaus forming zigzag patterns: consecutive direct
    reversals alternating in direction, every plateau at the level of the one two before
    (within max(LEVEL_TOL_DEG, MAX_LEVEL_SPREAD x the half swing)), at least
    MIN_ZIGZAG_PLATEAUS plateaus."""
    out = []
    k, n = 0, len(plats)
    while k < n - 1:
        b = k + 1
        if _direct(t, d, plats[k], plats[b]):
            sign = np.sign(plats[b].level - plats[k].level)
            half = 0.5 * abs(plats[b].level - plats[k].level)
            tol = max(LEVEL_TOL_DEG, MAX_LEVEL_SPREAD * half)
            while b + 1 < n:
                p, q = plats[b], plats[b + 1]
                sign = -sign
                if not (_direct(t, d, p, q) and np.sign(q.level - p.level) == sign
                        and abs(q.level - plats[b - 1].level) <= tol):
                    break
                if b - k >= 2 and not _same_trigger(psi, plats, b + 1, k):
                    break  # a helmsman's orders at the same angles after the zigzag, to a new course
                b += 1
            if b + 1 - k >= MIN_ZIGZAG_PLATEAUS and _zigzag_like(psi, plats[k:b + 1]):
                out.append((k, b + 1))
                k = b + 1
                continue
        k += 1
    return out


def _same_trigger(psi, plats: list[_Plateau], j: int, k0: int = 0) -> bool:
    """Whether the reversal into plateau ``j`` comes at the heading of the reversal two before it,
    within max(REVERSAL_HEADING_TOL_DEG, REVERSAL_HEADING_FRACTION x the median swing between the
    reversals of the pattern so far, from plateau ``k0``): a zigzag reverses at its trigger on either
    side of one base course."""
    h = np.array([float(psi[plats[i].i1 - 1]) for i in range(k0, j)])  # heading as each plateau ends
    swing = float(np.median(np.abs(np.diff(h)))) if h.size > 1 else 0.0
    return abs(h[-1] - h[-3]) <= max(REVERSAL_HEADING_TOL_DEG, REVERSAL_HEADING_FRACTION * swing)


def _zigzag_like(psi, chain: list[_Plateau]) -> bool:
    """A pattern of alternate plateaus is a zigzag when its amplitude, its centre and the
    heading's answer say so (MIN_ZIGZAG_AMPLITUDE_DEG, MAX_CENTRE_FRACTION,
    MIN_HALF_CYCLE_TURN_DEG)."""
    lv = np.array([p.level for p in chain])
    hi, lo = float(np.mean(lv[0::2])), float(np.mean(lv[1::2]))  # the two sides (they alternate)
    centre, amp = 0.5 * (hi + lo), 0.5 * abs(hi - lo)
    if amp < MIN_ZIGZAG_AMPLITUDE_DEG or abs(centre) > MAX_CENTRE_FRACTION * amp:
        return False
    inner = chain[1:-1]
    turns = sorted(float(np.sign(p.level - centre) * (psi[p.i1 - 1] - psi[p.i0])) for p in inner)
    return bool(turns) and turns[len(turns) // 2] >= MIN_HALF_CYCLE_TURN_DEG


# --------------------------------------------------------------------------- approach
#: the ramp into a plateau goes back as long as the rudder moves at least this fraction of the
#: ramp's fastest rate [-] (ramp_start): a steering gear's constant rate (2.32 deg/s) is followed to
#: its start, a one-sample step (the pond's logged command) is not confused with a helmsman's
#: slower centring of the rudder just before it
RAMP_RATE_FRACTION = 0.3
#: the rudder is averaged over this long before its rate is taken (ramp_start) [s]
RAMP_SMOOTH_S = 0.5


def ramp_start(t, d, i0: int, level: float, lo: int = 0, held: np.ndarray | None = None) -> tuple[int, float]:
    """The start of the ramp that reaches ``level`` at sample ``i0`` (a plateau's first held sample).

    From the last sample not yet at the level (HOLD_RANGE_DEG / 2), back as long as each step moves
    the rudder towards the level at no less than RAMP_RATE_FRACTION of the fastest step met so far
    on the way back (a gear's constant rate is followed to its start; after a one-sample step a
    helmsman's slower centring before it is not).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    d : ndarray
        Rudder angle [deg].
    i0 : int
        Index of the plateau's first held sample.
    level : float
        The plateau's rudder level [deg].
    lo : int
        The ramp starts not before this index.
    held : ndarray or None
        Unused (kept for the callers) [-].

    Returns
    -------
    index : int
        Index of the ramp's start.
    level_before : float
        The rudder angle at that index, the level before the ramp [deg].
    """
    del held
    not_there = np.nonzero(np.abs(d[lo:i0] - level) > 0.5 * HOLD_RANGE_DEG)[0]
    if not_there.size == 0:
        return i0, float(d[i0])
    j = lo + int(not_there[-1])
    sign = 1.0 if level > d[j] else -1.0
    step = float(np.median(np.diff(t[max(lo, j - 20):j + 2]))) if j - lo > 1 else 1.0
    m = max(1, int(round(RAMP_SMOOTH_S / step)))
    dd = d[lo:j + 2]
    if m > 1 and dd.size > m:  # a centred mean over RAMP_SMOOTH_S: quantised 10 Hz rudders step unevenly
        dd = np.convolve(np.pad(dd, (m // 2, m - 1 - m // 2), mode="edge"), np.ones(m) / m, mode="valid")
    dt = np.diff(t[lo:j + 2])
    rate = sign * np.diff(dd) / np.where(dt > 0, dt, np.inf)   # rate towards the level, per step
    # rate[k] is the step from sample lo+k to lo+k+1; the last one (j -> j+1) reaches the level
    back = rate[::-1]
    fastest = np.maximum.accumulate(np.maximum(back, 0.0))
    slow = np.nonzero((back <= 0) | (back < RAMP_RATE_FRACTION * fastest))[0]
    steps = int(slow[0]) if slow.size else back.size   # ramp steps counted back from the level
    k = max(lo, j + 1 - steps)
    return k, float(d[k])


def _trailing_mean(y: np.ndarray, w: int) -> np.ndarray:
    """Mean of each sample and the ``w - 1`` before it (fewer at the start), vectorised."""
    cs = np.concatenate([[0.0], np.cumsum(y)])
    i = np.arange(1, y.size + 1)
    lo = np.maximum(0, i - w)
    return (cs[i] - cs[lo]) / (i - lo)


def steady_approach(t, d, r, i_ex: int, lpp_m: float, speed_mps: float, lo: int = 0):
    """The steady approach ending at the first execute (sample ``i_ex``).

    The rudder within APPROACH_RUDDER_BAND_DEG of its level at the execute and the yaw rate within
    APPROACH_YAW_RATE_BAND, both as trailing means over APPROACH_SMOOTH_S (the past only: a wave's
    yaw and an autopilot's answer to it average out, the response to the execute is never seen);
    the run may end up to a second before ``i_ex`` (an execute found a sample late). At least
    MIN_APPROACH_S long, at most APPROACH_STRETCH_MAX_S (the base course and the approach speed
    take its last APPROACH_WINDOW_S: base_course). Samples before ``lo`` (the previous manoeuvre)
    are never part of it.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    d : ndarray
        Rudder angle [deg].
    r : ndarray or None
        Yaw rate [deg/s] (None: taken as zero; NaN samples count as zero).
    i_ex : int
        Index of the first execute.
    lpp_m : float
        Ship (or model) length L [m], for the yaw-rate band r' = r L/U.
    speed_mps : float
        Approach speed U [m/s] (<= 0: 1 m/s is used).
    lo : int
        Index of the previous manoeuvre's end: the approach starts not before it.

    Returns
    -------
    start : int or None
        Index of the approach's start, None when there is no steady approach.
    why_not : str or None
        Why there is no steady approach (None when there is one).
    """
    if i_ex - lo < 2:
        return None, "the record starts at the first execute: no approach"
    dt = float(np.median(np.diff(t[lo:i_ex + 1])))
    w = _width(dt, APPROACH_SMOOTH_S, minimum=1)
    seg_d = d[lo:i_ex + 1]
    rr = r[lo:i_ex + 1] if r is not None else np.zeros(seg_d.size)
    rr = np.where(np.isfinite(rr), rr, 0.0)
    ds, rs = _trailing_mean(seg_d, w), _trailing_mean(rr, w)
    level = float(np.median(seg_d[-min(seg_d.size, _width(dt, 1.0, minimum=1)):]))
    u_ref = speed_mps if speed_mps > 0 else 1.0
    r_band = max(APPROACH_YAW_RATE_BAND[0], math.degrees(APPROACH_YAW_RATE_BAND[1] * u_ref / lpp_m))
    ok = (np.abs(ds - level) <= APPROACH_RUDDER_BAND_DEG) & (np.abs(rs) <= r_band)
    late = _width(dt, 1.0, minimum=1)
    tail = np.nonzero(ok[max(0, ok.size - 1 - late):])[0]
    need = MIN_APPROACH_S
    length = 0.0
    if tail.size:
        end = max(0, ok.size - 1 - late) + int(tail[-1])
        bad = np.nonzero(~ok[:end + 1])[0]
        first = int(bad[-1]) + 1 if bad.size else 0
        i_start = lo + first
        length = float(t[i_ex] - t[i_start])
        if length >= need:
            if length > APPROACH_STRETCH_MAX_S:
                i_start = int(np.searchsorted(t, t[i_ex] - APPROACH_STRETCH_MAX_S, side="left"))
            return i_start, None
    return None, (f"no steady approach before the first execute at {t[i_ex]:.1f} s: the rudder within "
                  f"{APPROACH_RUDDER_BAND_DEG:g} deg of {level:+.1f} deg and the yaw rate within {r_band:.2g} deg/s "
                  f"(means over {APPROACH_SMOOTH_S:g} s) for {length:.1f} s only (a steady approach lasts at "
                  f"least {need:g} s)")


# --------------------------------------------------------------------------- public
def segment_record(t, heading_deg, rudder_deg, yaw_rate_deg_s=None, speed_mps=None, gap_before=None, *,
                   lpp_m: float, nominal_speed_mps: float) -> Segmentation:
    """Split a record into stretches and manoeuvres (module docstring).

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing (the finite samples of a canonical frame).
    heading_deg : array_like
        Heading [deg], unwrapped.
    rudder_deg : array_like
        Rudder angle [deg], + = bow to starboard.
    yaw_rate_deg_s : array_like or None
        Yaw rate [deg/s]; None: from the heading.
    speed_mps : array_like or None
        Speed [m/s], NaN where unknown.
    gap_before : array_like of bool or None
        True at a sample after a flagged gap [-]: a manoeuvre never starts its approach across a
        flagged gap.
    lpp_m : float
        Ship (or model) length L [m], for the L/U of the approach and the yaw-rate band.
    nominal_speed_mps : float
        U [m/s] where the record has no speed.

    Returns
    -------
    segmentation : Segmentation
        Stretches covering the record and manoeuvres in record order (the fields and their units
        are documented on the ``Segmentation``, ``Stretch`` and ``Manoeuvre`` dataclasses).
    """
    t = np.asarray(t, dtype=float)
    psi = np.asarray(heading_deg, dtype=float)
    d = np.asarray(rudder_deg, dtype=float)
    n = t.size
    if n < 10:
        return Segmentation((Stretch("other", 0, n, float(t[0]) if n else 0.0, float(t[-1]) if n else 0.0,
                                     note="fewer than 10 samples"),), ())
    r = np.asarray(yaw_rate_deg_s, dtype=float) if yaw_rate_deg_s is not None else np.gradient(psi, t)
    u = np.asarray(speed_mps, dtype=float) if speed_mps is not None else np.full(n, np.nan)
    gaps = np.asarray(gap_before, dtype=bool) if gap_before is not None else np.zeros(n, dtype=bool)
    dt = float(np.median(np.diff(t)))
    w_hold = _width(dt, HOLD_WINDOW_S)
    plats = rudder_plateaus(t, d)
    held = held_mask(t, d)
    found = _candidates(t, psi, d, plats, held)
    warnings: list[str] = []
    bodies: list[dict] = []
    prev_end = 0
    for f in found:
        if plats[f["k0"]].i0 < prev_end:
            continue
        body = _body(t, d, r, u, gaps, plats, f, prev_end, n, w_hold, lpp_m, nominal_speed_mps, held)
        if body["note_warning"]:
            warnings.append(body["note"])
        bodies.append(body)
        prev_end = body["i_end"]
    stretches = _stretches(t, psi, d, u, bodies)
    with_ck = any(b["kind"] in ("zigzag", "turning") for b in bodies)
    mans: list[Manoeuvre] = []
    order_of: dict[int, int] = {}   # body index -> manoeuvre order
    final: list[Stretch] = []
    for s in stretches:
        o = None
        if s.kind in ("zigzag", "turning"):
            assert s.manoeuvre is not None  # _stretches gives every manoeuvre body's stretch its body index
            b = bodies[s.manoeuvre]
            o = len(mans) + 1
            order_of[s.manoeuvre] = o
            mans.append(Manoeuvre(kind=s.kind, order=o, t0_s=float(t[b["w0"]]), t1_s=float(t[b["i_end"] - 1]),
                                  t_execute_s=b["t_ex"], approach_s=b["approach"], approach_note=b["why"],
                                  speed_steady=b["steady"], speed_change=b["change"], plateaus=b["levels"],
                                  note=b["note"]))
        elif s.kind == "course_keeping" and with_ck:
            o = len(mans) + 1
            mans.append(Manoeuvre(kind="course_keeping", order=o, t0_s=s.t0_s, t1_s=s.t1_s, note=s.note))
        final.append(Stretch(s.kind, s.i0, s.i1, s.t0_s, s.t1_s, o, s.note)
                     if s.kind in ("zigzag", "turning", "course_keeping") else s)
    # an approach or lead-in carries the order of the manoeuvre it leads into
    final = [Stretch(s.kind, s.i0, s.i1, s.t0_s, s.t1_s, order_of.get(s.manoeuvre), s.note)
             if s.kind in ("approach", "other") and s.manoeuvre is not None else s for s in final]
    return Segmentation(tuple(final), tuple(mans), tuple(warnings))


def _candidates(t, psi, d, plats: list[_Plateau], held: np.ndarray | None = None) -> list[dict]:
    """Turning circles (one plateau: MIN_TURNING_RUDDER_DEG, TURNING_MIN_HEADING_CHANGE_DEG the
    rudder's way) and zigzag patterns (:func:`_chains`, never across a turning plateau), in
    record order: dicts of kind, plateau range k0:k1 and evidence."""
    found = []
    used = np.zeros(len(plats), dtype=bool)
    for k, p in enumerate(plats):
        if abs(psi[p.i1 - 1] - psi[p.i0]) < TURNING_MIN_HEADING_CHANGE_DEG:
            continue  # (cheap test first: most plateaus turn the heading little)
        lo = plats[k - 1].i1 if k > 0 else 0
        _, ref = ramp_start(t, d, p.i0, p.level, lo, held) if p.i0 > lo else (p.i0, p.level)
        side = np.sign(p.level - ref) if abs(p.level - ref) >= MIN_TURNING_RUDDER_DEG else np.sign(p.level)
        if max(abs(p.level - ref), abs(p.level)) < MIN_TURNING_RUDDER_DEG or side == 0:
            continue
        turned = float(side * (psi[p.i1 - 1] - psi[p.i0]))
        if turned >= TURNING_MIN_HEADING_CHANGE_DEG:
            used[k] = True
            found.append({"kind": "turning", "k0": k, "k1": k + 1, "turned": turned})
    k = 0
    while k < len(plats):
        if used[k]:
            k += 1
            continue
        b = k
        while b < len(plats) and not used[b]:
            b += 1
        for a0, a1 in _chains(t, psi, d, plats[k:b]):
            found.append({"kind": "zigzag", "k0": k + a0, "k1": k + a1})
        k = b
    return sorted(found, key=lambda f: plats[f["k0"]].i0)


def _body(t, d, r, u, gaps, plats, f, prev_end, n, w_hold, lpp_m, nominal_speed_mps, held=None) -> dict:
    """One manoeuvre candidate: its first execute, steady approach, window and end."""
    k0, k1 = f["k0"], f["k1"]
    first, last = plats[k0], plats[k1 - 1]
    lead = first.i0 - max(prev_end, 0)
    gap_in_lead = bool(gaps[max(prev_end, first.i0 - w_hold):first.i0 + 1].any())
    i_ex = None
    if lead > 1 and not gap_in_lead and first.i0 > 1:
        i_ex, _ = ramp_start(t, d, first.i0, first.level, prev_end, held)
        # a log that starts on the ramp to the first plateau holds its first execute (at the start);
        # one that starts on a plateau does not (the plateau in progress is no execute)
        on_ramp = i_ex == 0 and abs(d[0] - first.level) > 0.5 * HOLD_RANGE_DEG
        if i_ex <= prev_end and not on_ramp:
            i_ex = None
    # the end: where the rudder leaves the last plateau, or the record's end when it is still on
    # it (or on a ramp of the pattern) when the log stops
    i_end = last.i1
    if n - i_end <= 1 + w_hold:
        i_end = n
    elif f["kind"] == "zigzag" and k1 == len(plats):
        tail = d[last.i1:]
        centre = 0.5 * (plats[k1 - 1].level + plats[k1 - 2].level)
        if tail.size and np.sign(tail[-1] - centre) != np.sign(last.level - centre) \
                and abs(tail[-1] - centre) > 0.5 * abs(last.level - centre):
            i_end = n
    levels = tuple(round(p.level, 3) for p in plats[k0:k1])
    kind, note, warn = f["kind"], None, False
    if kind == "zigzag":
        n_per = (k1 - k0 - 1) / 2.0
        dur = float(t[i_end - 1] - t[first.i0])
        if n_per > MAX_ZIGZAG_PERIODS or dur > MAX_ZIGZAG_S:
            kind, warn = "other", True
            note = (f"a zigzag pattern of {k1 - k0} rudder plateaus ({n_per:.0f} periods) over {dur / 3600.0:.1f} h "
                    f"at {t[first.i0]:.0f} s is no zigzag test (at most {MAX_ZIGZAG_PERIODS} periods and "
                    f"{MAX_ZIGZAG_S / 3600.0:g} h): not analysed as a zigzag")
        else:
            note = f"{k1 - k0} rudder plateaus at {', '.join(f'{x:+.1f}' for x in levels)} deg"
    else:
        note = (f"rudder held at {first.level:+.1f} deg for {t[last.i1 - 1] - t[first.i0]:.0f} s while the "
                f"heading turned {f['turned']:.0f} deg")
    approach, why, steady, change = None, None, None, None
    if i_ex is not None:
        u_ex = u[max(0, i_ex - w_hold):i_ex + 1]
        u_ref = float(np.nanmean(u_ex)) if np.isfinite(u_ex).any() else math.nan
        u_ref = max(u_ref, nominal_speed_mps) if u_ref > 0 else nominal_speed_mps
        i_app, why = steady_approach(t, d, r, i_ex, lpp_m, u_ref, lo=prev_end)
        if i_app is not None:
            approach = (float(t[i_app]), float(t[i_ex]))
            # the speed over the approach's last APPROACH_WINDOW_S: the window of U0 and psi0
            i_w = max(i_app, int(np.searchsorted(t, t[i_ex] - APPROACH_WINDOW_S, side="left")))
            change = relative_change(t[i_w:i_ex + 1], u[i_w:i_ex + 1])
            steady = None if not math.isfinite(change) else abs(change) <= SPEED_STEADY_FRACTION
            if steady is False:
                why = (f"the speed changed {100 * change:+.0f} % over the {t[i_ex] - t[i_w]:.1f} s before the first "
                       f"execute (steady within {100 * SPEED_STEADY_FRACTION:g} %; MSC.137(76) §5.2.1.4: a steady "
                       f"approach at the test speed)")
            w0 = i_app
        else:
            w0 = _lead_in(t, u, i_ex, prev_end)
    else:
        w0 = prev_end if first.i0 - prev_end <= 1 + w_hold else first.i0
        why = ("the record starts in the middle of the manoeuvre: no steady approach and no first execute"
               if first.i0 <= 1 + w_hold else
               "the manoeuvre follows the previous one or a gap in the log: no steady approach and no first execute")
    return {"kind": kind, "w0": int(w0), "i_ex": i_ex, "i_body": i_ex if i_ex is not None else first.i0,
            "i_end": int(i_end), "i_app": None if approach is None else int(np.searchsorted(t, approach[0])),
            "t_ex": float(t[i_ex]) if i_ex is not None else None, "approach": approach, "why": why,
            "steady": steady, "change": change, "levels": levels, "note": note, "note_warning": warn}


def _lead_in(t, u, i_ex: int, lo: int) -> int:
    """Where the window of a manoeuvre without a steady approach starts: APPROACH_WINDOW_S before
    its first execute (the output-error fit's straight run before the execute, which carries the
    neutral rudder angle), not before the previous manoeuvre's end ``lo``, and not before the
    last sample whose measured speed was more than SPEED_STEADY_FRACTION below the speed at the
    execute (a model accelerating from rest: its slow start is no part of the manoeuvre)."""
    w0 = max(lo, int(np.searchsorted(t, t[i_ex] - APPROACH_WINDOW_S, side="left")))
    seg = u[w0:i_ex + 1]
    if np.isfinite(seg).any() and np.isfinite(u[i_ex]):
        slow = np.nonzero(seg < (1.0 - SPEED_STEADY_FRACTION) * float(u[i_ex]))[0]
        if slow.size:
            w0 = w0 + int(slow[-1]) + 1
    return int(min(w0, max(lo, int(np.searchsorted(t, t[i_ex] - PRE_EXECUTE_S)))))


def _stretches(t, psi, d, u, bodies: list[dict]) -> list[Stretch]:
    """The stretches covering the record, in order: each candidate's approach (or lead-in) and
    body (``manoeuvre`` = the candidate's index), and between them course keeping or other
    (:func:`_between`)."""
    n = t.size
    out: list[Stretch] = []
    cur = 0
    for j, b in enumerate(bodies):
        if b["w0"] > cur:
            out += _between(t, psi, d, u, cur, b["w0"])
        i_body = b["i_body"]
        if b["i_app"] is not None and i_body > b["i_app"]:
            out.append(Stretch("approach", b["i_app"], i_body, float(t[b["i_app"]]), float(t[i_body]), j,
                               b["why"]))
        elif i_body > b["w0"]:
            out.append(Stretch("other", b["w0"], i_body, float(t[b["w0"]]), float(t[i_body - 1]), j, b["why"]))
        out.append(Stretch(b["kind"], i_body, b["i_end"], float(t[i_body]), float(t[b["i_end"] - 1]), j, b["note"]))
        cur = b["i_end"]
    if cur < n:
        out += _between(t, psi, d, u, cur, n)
    return [s for s in out if s.i1 > s.i0]


#: a stretch between manoeuvres that is no course keeping is tried again from this many later
#: starts (the ship settling after a manoeuvre before its autopilot holds a course) [-]
COURSE_KEEPING_STARTS = 12


def _between(t, psi, d, u, a: int, b: int) -> list[Stretch]:
    """Samples a..b outside every manoeuvre: course keeping when they pass the course-keeping
    bands (module docstring), else the earliest of COURSE_KEEPING_STARTS later starts from which
    the rest does (what comes before it: other), else one stretch of kind other."""
    first = _course_keeping_or_other(t, psi, d, u, a, b)
    if first.kind == "course_keeping" or t[b - 1] - t[a] < 2.0 * MIN_COURSE_KEEPING_S:
        return [first]
    last_start = int(np.searchsorted(t, t[b - 1] - MIN_COURSE_KEEPING_S, side="right")) - 1
    for s in np.linspace(a, last_start, COURSE_KEEPING_STARTS + 1)[1:].astype(int):
        ck = _course_keeping_or_other(t, psi, d, u, int(s), b)
        if ck.kind == "course_keeping":
            return [_course_keeping_or_other(t, psi, d, u, a, int(s), force_other=True), ck]
    return [first]


def _course_keeping_or_other(t, psi, d, u, a: int, b: int, force_other: bool = False) -> Stretch:
    """One stretch a..b: course keeping when it passes the bands, else other with the reason."""
    if b - a < 2:
        return Stretch("other", a, b, float(t[a]), float(t[b - 1]))
    dur = float(t[b - 1] - t[a])
    hp = psi[a:b]
    dp = d[a:b]
    why = None
    if dur < MIN_COURSE_KEEPING_S:
        why = f"{dur:.0f} s, shorter than course keeping ({MIN_COURSE_KEEPING_S:g} s)"
    elif np.percentile(np.abs(hp - np.median(hp)), 99) > COURSE_KEEPING_HEADING_BAND_DEG:
        why = f"the heading leaves {COURSE_KEEPING_HEADING_BAND_DEG:g} deg of its median: not a straight course"
    elif np.percentile(np.abs(dp - np.median(dp)), 95) > COURSE_KEEPING_RUDDER_BAND_DEG:
        why = f"rudder beyond {COURSE_KEEPING_RUDDER_BAND_DEG:g} deg of its median: manoeuvring"
    else:
        ch = relative_change(t[a:b], u[a:b])
        if math.isfinite(ch) and abs(ch) > SPEED_STEADY_FRACTION:
            why = f"the speed changed {100 * ch:+.0f} % (accelerating or stopping)"
    if force_other and not why:
        why = "the ship settling before the course keeping that follows"
    if why:
        return Stretch("other", a, b, float(t[a]), float(t[b - 1]), None, why)
    return Stretch("course_keeping", a, b, float(t[a]), float(t[b - 1]), None, f"straight course for {dur:.0f} s")


# --------------------------------------------------------------------------- a zigzag's start
#: a hole in a zigzag longer than this fraction of its period makes the estimates that span it
#: not ok (issue #26 item 5: 60 s cut from a 20/20 of a 400 s period moved delta_r fivefold)
MAX_HOLE_PERIOD_FRACTION = 0.1


def base_course(t, psi, te, sides, manoeuvre):
    """Base course of a zigzag manoeuvre (docs/conventions.md §4 "Stretches of a record").

    - a steady approach: the mean heading over it, from its start (at most APPROACH_WINDOW_S
      before the first execute) to the first execute (MSC.137(76) §4.2.6: the original heading);
    - a first execute without a steady approach: the mean heading over the MIN_APPROACH_S before
      it ("the heading at the execute", from a short window); no IMO verdict;
    - no first execute (the record starts in the middle of the zigzag): the zigzag's centre, the
      mid-point of the median heading at the reversals to either side; no IMO verdict.

    An approach whose speed is not steady (SPEED_STEADY_FRACTION) keeps its base course and gets
    no IMO verdict either.

    Parameters
    ----------
    t : ndarray
        Sample times of the manoeuvre's window [s] (t as the window's frame has it).
    psi : ndarray
        Heading over the manoeuvre's window [deg].
    te : ndarray
        Executes [s] (detect's line fits; te[0] the first execute, or the first reversal when the
        record starts in the middle of the zigzag).
    sides : ndarray
        +1 / -1 per execute [-].
    manoeuvre : Manoeuvre
        The manoeuvre, its times relative to the window.

    Returns
    -------
    psi0 : float
        Base course [deg].
    source : str
        'approach' | 'execute' | 'centre'.
    window : tuple of float or None
        (t0, t1) [s] of psi0 and the approach speed, None for the centre.
    warning : str or None
        Why psi0 is not the mean heading over a steady approach.
    block : str or None
        The IMO block reason ("no IMO verdict: ..."), None when the verdict may be given.
    """
    t0 = float(te[0])
    if manoeuvre.t_execute_s is None:
        # no execute: every detected execute is a reversal (the one at te[0] follows the plateau
        # in progress on the other side)
        h = np.interp(te, t, psi)
        prior = np.concatenate([[-sides[0]], sides[:-1]])
        up, down = h[prior > 0], h[prior < 0]
        if up.size and down.size:
            psi0 = 0.5 * (float(np.median(up)) + float(np.median(down)))
        else:
            psi0 = float(np.mean(psi))
        why = ("no steady approach (the record starts in the middle of the zigzag): overshoots and periods "
               "measured about the zigzag's centre (the mid-point of the headings at its reversals), "
               "not a base course")
        return psi0, "centre", None, why, "no IMO verdict: " + why
    if manoeuvre.approach_s is not None:
        lo = max(float(manoeuvre.approach_s[0]), t0 - APPROACH_WINDOW_S, float(t[0]))
        sel = (t >= lo) & (t <= t0)
        if np.count_nonzero(sel) >= 3 and t0 - lo >= MIN_APPROACH_S:
            block = None
            if manoeuvre.speed_steady is False:
                block = f"no IMO verdict: {manoeuvre.approach_note}"
            return float(np.mean(psi[sel])), "approach", (lo, t0), None, block
    lo = max(float(t[0]), t0 - MIN_APPROACH_S)
    sel = (t >= lo) & (t <= t0)
    psi0 = float(np.mean(psi[sel])) if np.count_nonzero(sel) >= 2 else float(np.interp(t0, t, psi))
    why = (f"{manoeuvre.approach_note or 'no steady approach'}: base course = the heading at the first "
           f"execute (mean over the {MIN_APPROACH_S:g} s before it)")
    return psi0, "execute", (lo, t0), why, "no IMO verdict: " + why


def largest_hole(t, t_first: float, per: list[dict], use: list[dict],
                 te=None) -> tuple[float, float | None, str | None]:
    """The longest hole between two samples of the zigzag after its first execute.

    Flagged when it exceeds MAX_HOLE_PERIOD_FRACTION of the zigzag's period: the mean t_p of the
    periods used, else of all complete periods, else twice the median time between its executes
    ``te`` (a hole may cost the record its complete periods).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    t_first : float
        The first execute [s]: holes before it do not count.
    per : list of dict
        All the zigzag's periods (their ``t_p_s`` [s]).
    use : list of dict
        The periods used for the estimates (their ``t_p_s`` [s]).
    te : array_like or None
        The executes [s].

    Returns
    -------
    hole : float
        The longest time between two samples after ``t_first`` [s] (0 with fewer than 2 samples).
    at : float or None
        Where the hole starts [s].
    flag : str or None
        The flag when the hole exceeds MAX_HOLE_PERIOD_FRACTION of the period, else None.
    """
    sel = t >= t_first
    if np.count_nonzero(sel) < 2:
        return 0.0, None, None
    dt = np.diff(t[sel])
    k = int(np.argmax(dt))
    hole, at = float(dt[k]), float(t[sel][k])
    step = float(np.median(dt))
    tp = [p["t_p_s"] for p in (use or per) if p.get("t_p_s")]
    if not tp and te is not None and len(te) >= 2:
        tp = [2.0 * float(np.median(np.diff(np.asarray(te, dtype=float))))]
    if not tp or hole <= 3.0 * step:
        return hole, at, None
    period = float(np.mean(tp))
    if hole <= MAX_HOLE_PERIOD_FRACTION * period:
        return hole, at, None
    return hole, at, (f"a hole of {hole:.1f} s in the zigzag at {at:.1f} s ({100 * hole / period:.0f} % of its "
                      f"{period:.0f} s period, more than {100 * MAX_HOLE_PERIOD_FRACTION:g} %): the estimates "
                      f"whose data span it are not ok")
