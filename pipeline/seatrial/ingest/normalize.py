"""Raw signals -> the canonical frame of ``schemas/columns.toml``, with the data checks.

Every reader (NMEA, canonical CSV, format files) produces a :class:`RawSignals`
(samples at the logged instants, values already in degrees, deg/s and m/s,
each reader's own sign conventions applied); :func:`normalize` checks it and
builds the canonical frame. Problems raise
:class:`~seatrial.common.errors.TrialDataError` naming the file, the field and a reason
code (ARCHITECTURE.md "Contracts"); recoverable ones become warnings.

Conventions (docs/conventions.md §2): heading true, clockwise, unwrapped [deg];
rudder positive = bow to starboard [deg]; yaw rate positive = bow to
starboard [deg/s]; speeds [m/s]; ``t`` [s] from the first sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.fft import next_fast_len

from seatrial.common.columns import column_names
from seatrial.common.errors import TrialDataError
from seatrial.ingest.wind import WIND_COLUMNS, clean_wind
from seatrial.physics.grid import uniform_grid
from seatrial.vessel import Vessel

__all__ = ["GAP_FACTOR", "HEADING_RANGE_DEG", "MAX_BAD_SAMPLE_FRACTION", "MAX_GAP_FRACTION", "MAX_RUDDER_DEG",
           "MAX_SPEED_MPS", "MAX_SWAPPED_FRACTION", "MAX_TIME_S", "MAX_YAW_RATE_DEG_S", "MIN_DURATION_S", "MIN_SAMPLES",
           "MIN_YAW_RESPONSE_LAG_S", "RADIAN_HEADING_SWING_DEG", "RADIAN_RUDDER_PEAK", "RUDDER_ACTIVITY_DEG",
           "RUDDER_SIGN_CORR", "RawSignals", "UNIT_RATIO_LIMITS", "YAW_RESPONSE_LAG_LV", "best_lagged_correlation",
           "nomoto_rudder_gain", "normalize", "yaw_response_time_s"]

# |t| beyond this [s] (since 1970 or since the record's start) is no time: about the year 5000;
# a column at 1e17 had overflowed the microsecond stamps (a RuntimeWarning, then an internal error)
MAX_TIME_S = 1e11
MIN_DURATION_S = 60.0  # shorter records cannot hold a zigzag period or a course-keeping segment
# Isolated bad samples (a spike, an ``inf``, a heading at 361 deg) are dropped with a warning; a
# signal with more than this share of its samples out of range or non-finite has a column-wide
# problem (a wrong unit or column) and the file is rejected (implausible_units). 5 %: a logger's
# glitches are single samples (well under 1 % in the sample logs); a wrong unit puts every sample
# of a manoeuvre out of range (a 10/10 zigzag logged in tenths of a degree: > 80 %).
MAX_BAD_SAMPLE_FRACTION = 0.05
MIN_SAMPLES = 50
GAP_FACTOR = 5.0  # a step longer than this many median sample intervals is a gap
MAX_SWAPPED_FRACTION = 0.01  # time going backwards at up to 1 % of the steps (and small steps) is sorted
MAX_GAP_FRACTION = 0.5  # reject when gaps cover more than half of the record
RUDDER_ACTIVITY_DEG = 3.0  # p95 - p5 of the rudder above which the sign check runs
RUDDER_SIGN_CORR = -0.3  # best lagged correlation below this rejects the rudder sign
# The yaw rate answers a rudder change within about T = T' L/V; T' of merchant ships is about
# 1..4 (Clarke, Gedling & Hine 1983; the simulated fleet's hulls 1.5..4.0), so a lag beyond
# 4 L/V is no yaw response: longer lags only see the periodicity of a zigzag or an autopilot's
# oscillation (a correlation at half a period has the opposite sign).
YAW_RESPONSE_LAG_LV = 4.0
MIN_YAW_RESPONSE_LAG_S = 10.0  # the lag searched is at least this (a small, fast craft)
MAX_RUDDER_DEG = 60.0  # |rudder| beyond this is not degrees of a ship rudder (hard over is 35..45)
MAX_SPEED_MPS = 30.0  # about 58 kn
MAX_YAW_RATE_DEG_S = 30.0  # ships turn at under 5 deg/s; 30 deg/s is no ship's rate of turn
HEADING_RANGE_DEG = (-180.0, 360.0)  # a logged heading: 0..360 or -180..180; outside: no heading
# A rudder logged in radians: a ship whose heading swings by more than this (about a linear
# trend) needs rudder angles of several degrees (K' ~ 1..3: a 10 deg rudder gives a zigzag's
# swing of about 10 deg), so a rudder that never reaches 1 unit is in radians (35 deg = 0.61 rad).
RADIAN_RUDDER_PEAK = 1.0
RADIAN_HEADING_SWING_DEG = 5.0
UNIT_RATIO_LIMITS = (0.3, 3.0)  # measured / heading-derived yaw rate slope outside this: wrong unit


@dataclass
class RawSignals:
    """Samples of one trial as read from the file, at the logged instants.

    ``time_s`` [s]: UTC seconds since 1970 (or since the format's epoch).
    ``heading_deg`` [deg] as logged (wrapped 0..360 unless ``heading_wrapped``
    is False); ``rudder_deg`` [deg] and ``yaw_rate_deg_s`` [deg/s] already in
    the file's declared sign (``rudder_sign`` is applied here, together with
    the vessel's ``rudder_sign``); speeds [m/s], angles [deg]. ``fields`` names
    the source field of each signal for error messages; ``units`` the declared
    unit of the yaw rate (for the implausible-unit message).
    """

    time_s: np.ndarray
    heading_deg: np.ndarray | None
    rudder_deg: np.ndarray | None
    yaw_rate_deg_s: np.ndarray | None = None
    sog_mps: np.ndarray | None = None
    stw_mps: np.ndarray | None = None
    cog_deg: np.ndarray | None = None
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    set_heading_deg: np.ndarray | None = None  # the autopilot's set heading [deg] (wrapped or not)
    x_m: np.ndarray | None = None  # local positions [m] (x along heading 0, y 90 deg clockwise)
    y_m: np.ndarray | None = None
    u_mps: np.ndarray | None = None  # surge, sway [m/s] (body axes, v + to starboard)
    v_mps: np.ndarray | None = None
    wind_rel_speed_mps: np.ndarray | None = None  # the wind columns (seatrial.ingest.wind)
    wind_rel_angle_deg: np.ndarray | None = None
    wind_true_speed_mps: np.ndarray | None = None
    wind_true_dir_deg: np.ndarray | None = None
    heading_wrapped: bool = True
    rudder_sign: float = 1.0
    fields: dict[str, str] = field(default_factory=dict)
    yaw_rate_unit: str = "deg/s"
    sign_hint: str = "set `sign = -1` on the rudder column of the format file"
    rudder_unit: str = "deg"  # the declared unit (the radians check skips a rudder declared "rad")
    rudder_unit_hint: str = 'declare unit = "rad" in the format file'


def _f(raw: RawSignals, name: str) -> str:
    return raw.fields.get(name, name)


def _median_dt(t: np.ndarray) -> float:
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 0.0


def _smooth_rate(t: np.ndarray, y: np.ndarray, window_s: float, dt: float | None = None) -> np.ndarray:
    """dy/dt [unit/s] by central differences over about ``window_s`` (robust to quantisation);
    ``dt``: the median sample interval of ``t`` when the caller has it."""
    dt = _median_dt(t) if dt is None else dt
    k = max(1, int(round(window_s / (2 * dt)))) if dt > 0 else 1
    n = y.size
    i0 = np.clip(np.arange(n) - k, 0, n - 1)
    i1 = np.clip(np.arange(n) + k, 0, n - 1)
    dtt = t[i1] - t[i0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(dtt > 0, (y[i1] - y[i0]) / dtt, np.nan)


def best_lagged_correlation(t: np.ndarray, x: np.ndarray, y: np.ndarray,
                            max_lag_s: float = 60.0, dt: float | None = None) -> tuple[float, float]:
    """Correlation of ``x`` with ``y`` delayed by 0..max_lag_s [s]; (corr, lag [s]) of largest |corr|.

    The series are put on a uniform grid (median sample interval, ``dt`` when the caller has
    it) and demeaned.
    """
    dt = _median_dt(t) if dt is None else dt
    if dt <= 0 or t.size < 10:
        return 0.0, 0.0
    grid = uniform_grid(t[0], t[-1], dt)
    xs = np.interp(grid, t, x)
    ys = np.interp(grid, t, y)
    xs = xs - xs.mean()
    ys = ys - ys.mean()
    max_lag = int(min(max_lag_s, (t[-1] - t[0]) / 3) / dt)
    step = max(1, max_lag // 200)
    lags = np.arange(0, max_lag + 1, step)
    m = xs.size
    # sum_i xs[i] * ys[i + lag] for every lag at once (one FFT cross-correlation); no circular
    # wrap for lags up to max_lag when nfft >= m + max_lag (the zero padding covers them)
    nfft = next_fast_len(m + max_lag + 1, real=True)
    cross = np.fft.irfft(np.conj(np.fft.rfft(xs, nfft)) * np.fft.rfft(ys, nfft), nfft)[lags]
    # sum of xs[: m - lag]**2 and of ys[lag:]**2 from cumulative sums
    cx = np.concatenate(([0.0], np.cumsum(xs * xs)))
    cy = np.concatenate(([0.0], np.cumsum(ys * ys)))
    den = np.sqrt(cx[m - lags] * (cy[m] - cy[lags]))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(den > 0, cross / den, 0.0)
    if not c.size:
        return 0.0, 0.0
    k = int(np.argmax(np.abs(c)))  # the first lag of the largest |corr|, as a scan would pick
    best, best_lag = float(c[k]), float(lags[k] * dt)
    if best == 0.0:
        best_lag = 0.0
    return best, best_lag


def nomoto_rudder_gain(t: np.ndarray, rudder: np.ndarray, yaw: np.ndarray, window_s: float) -> float:
    """Sign and strength of the yaw-rate response to the rudder: the normalised rudder coefficient
    of the first-order Nomoto equation ``T r' + r = K δ + c`` fitted by least squares.

    ``r' = (K/T) δ - r/T + c/T`` is regressed on (δ, r, 1) on a uniform grid (median
    sample interval) after a moving average over ``window_s`` [s] (``t`` [s], ``rudder``
    [deg], ``yaw`` [deg/s]). Returns ``(K/T) std(δ) / std(r')`` (dimensionless; > 0 when
    a starboard rudder turns the bow to starboard, whatever the loop around the ship:
    the fit uses the instantaneous response, so an autopilot's rudder answering the
    heading, which correlates negatively with the yaw rate at some lags, does not
    flip it). 0 when it cannot be computed. Nomoto (1957), docs/conventions.md §2.
    """
    dt = _median_dt(t)
    if dt <= 0 or t.size < 20:
        return 0.0
    grid = uniform_grid(t[0], t[-1], dt)
    k = max(1, int(round(window_s / dt)))
    if grid.size < 4 * k + 10:
        return 0.0

    def smooth(v: np.ndarray) -> np.ndarray:
        c = np.concatenate(([0.0], np.cumsum(np.interp(grid, t, v))))
        return (c[k:] - c[:-k]) / k  # moving average, length grid.size - k + 1

    ds, rs = smooth(rudder), smooth(yaw)
    rd = np.gradient(rs, dt)
    sl = slice(k, rs.size - k)  # away from the ends
    a = np.column_stack((ds[sl], rs[sl], np.ones(rs[sl].size)))
    coef, *_ = np.linalg.lstsq(a, rd[sl], rcond=None)
    sd, sr = float(np.std(ds[sl])), float(np.std(rd[sl]))
    if not (sd > 0 and sr > 0 and np.isfinite(coef[0])):
        return 0.0
    return float(coef[0] * sd / sr)


def _drop_bad_samples(v: np.ndarray, bad: np.ndarray, path: str, field: str, what: str,
                      warnings: list[str], n: int) -> np.ndarray | None:
    """``v`` with the ``bad`` samples (out of range or non-finite) set to NaN, and a warning.

    Returns None when they are more than :data:`MAX_BAD_SAMPLE_FRACTION` of ``n``
    samples (the caller rejects: a column-wide unit or column problem).
    """
    nb = int(bad.sum())
    if not nb:
        return v
    if nb > MAX_BAD_SAMPLE_FRACTION * n:
        return None
    v = v.copy()
    v[bad] = np.nan
    warnings.append(f"{path}: field '{field}': {nb} sample{'s' if nb > 1 else ''} {what} dropped "
                    f"(of {n}; more than {MAX_BAD_SAMPLE_FRACTION:.0%} rejects the file)")
    return v


def yaw_response_time_s(vessel: Vessel, speed_mps: np.ndarray | None = None) -> float:
    """L/V [s]: the ship's length over its speed, the time scale of its yaw response (T = T' L/V).

    V is the median logged speed [m/s] when there is one above 1 m/s, else the vessel's
    service speed (vessel.toml ``speed_kn``).
    """
    v = float("nan")
    if speed_mps is not None and np.isfinite(speed_mps).any():
        v = float(np.nanmedian(speed_mps))
    if not (v >= 1.0):
        v = vessel.speed_mps
    return float(vessel.lpp_m) / v


_SIGNALS = ("heading_deg", "rudder_deg", "yaw_rate_deg_s", "sog_mps", "stw_mps", "cog_deg", "lat_deg", "lon_deg",
            "x_m", "y_m", "u_mps", "v_mps", "set_heading_deg", *WIND_COLUMNS)


def _take(sig: dict, idx) -> dict:
    """Every signal of ``sig`` at the rows ``idx`` (a mask or an order)."""
    return {k: (None if v is None else v[idx]) for k, v in sig.items()}


# --------------------------------------------------------------------------- steps of normalize
def _signals(raw: RawSignals, path: str) -> tuple[np.ndarray, dict]:
    """Time [s] and the signals as float arrays (None when absent).

    Raises TrialDataError ``no_heading`` / ``no_rudder`` when a signal has no finite sample."""
    t = np.asarray(raw.time_s, dtype=np.float64)
    sig = {k: (None if getattr(raw, k) is None else np.asarray(getattr(raw, k), dtype=np.float64))
           for k in _SIGNALS}
    h = sig["heading_deg"]
    if h is None or not np.isfinite(h).any():
        raise TrialDataError("no heading signal (HDT/THS sentences or a heading column are needed)",
                             path=path, field=_f(raw, "heading_deg"), reason="no_heading")
    r = sig["rudder_deg"]
    if r is None or not np.isfinite(r).any():
        raise TrialDataError("no rudder signal (RSA sentences or a rudder column are needed)",
                             path=path, field=_f(raw, "rudder_deg"), reason="no_rudder")
    with np.errstate(invalid="ignore"):
        absurd = np.isfinite(t) & (np.abs(t) > MAX_TIME_S)
    if absurd.any():
        raise TrialDataError(f"time values up to {np.nanmax(np.abs(t)):.3g} s on {int(absurd.sum())} of {t.size} "
                             f"samples are beyond ±{MAX_TIME_S:.0e} s (the year 5000; wrong unit or column?)",
                             path=path, field=_f(raw, "time"), reason="implausible_time")
    return t, sig


def _check_heading_range(t, h, raw: RawSignals, path: str, warnings: list[str]) -> np.ndarray:
    """The raw heading [deg] with isolated samples outside HEADING_RANGE_DEG (0..360 or
    -180..180 are both headings) or infinite set to NaN, with a warning; too many of them
    raise TrialDataError ``implausible_units``."""
    lo, hi = HEADING_RANGE_DEG
    with np.errstate(invalid="ignore"):
        out_h = (np.isinf(h) | (raw.heading_wrapped & ((h < lo - 1e-6) | (h > hi + 1e-6))))
    if not out_h.any():
        return h
    nt = int(np.isfinite(t).sum())
    h2 = _drop_bad_samples(h, out_h, path, _f(raw, "heading_deg"),
                           f"outside {lo:g}..{hi:g} deg or infinite", warnings, max(nt, 1))
    if h2 is None:
        raise TrialDataError(
            f"heading values {np.nanmin(h):.1f}..{np.nanmax(h):.1f} deg are outside {lo:g}..{hi:g} on "
            f"{int(out_h.sum())} of {nt} samples (wrong unit or column?)", path=path,
            field=_f(raw, "heading_deg"), reason="implausible_units")
    return h2


def _rows_in_time_order(t, sig: dict, raw: RawSignals, path: str, warnings: list[str]
                        ) -> tuple[np.ndarray, dict]:
    """The rows with a finite time and heading, in time order, one per instant.

    A few swapped lines (at most MAX_SWAPPED_FRACTION of the steps, each back by at most
    GAP_FACTOR median intervals) are sorted with a warning; more raise TrialDataError
    ``time_backwards``. Duplicate instants keep their first sample. A wrapped heading is
    mapped to 0..360 [deg]."""
    h = sig["heading_deg"]
    keep = np.isfinite(t) & np.isfinite(h)
    if (~keep).sum():
        warnings.append(f"{path}: dropped {int((~keep).sum())} samples without a time or heading")
    t = t[keep]
    sig = _take(sig, keep)
    if raw.heading_wrapped:  # -180..180 -> 0..360 before unwrapping
        sig["heading_deg"] = np.mod(sig["heading_deg"], 360.0)
    if t.size > 1:
        d = np.diff(t)
        back = d < 0
        if back.any():
            mdt = _median_dt(t)
            nback = int(back.sum())
            small = bool(mdt > 0 and (-d[back]).max() <= GAP_FACTOR * mdt)
            if nback <= max(1, MAX_SWAPPED_FRACTION * d.size) and small:
                order = np.argsort(t, kind="stable")
                t = t[order]
                sig = _take(sig, order)
                warnings.append(f"{path}: time went backwards at {nback} samples (swapped lines); sorted")
            else:
                i = int(np.flatnonzero(back)[0])
                raise TrialDataError(
                    f"time goes backwards at {nback} of {d.size} steps (first at sample {i + 1}, "
                    f"by {-d[i]:.3f} s); not a few swapped lines", path=path,
                    field=_f(raw, "time"), reason="time_backwards")
    if t.size > 1:
        dup = np.concatenate(([False], np.diff(t) == 0))
        if dup.any():
            warnings.append(f"{path}: {int(dup.sum())} duplicate timestamps collapsed (first sample kept)")
            t = t[~dup]
            sig = _take(sig, ~dup)
    return t, sig


def _check_length(t, raw: RawSignals, path: str, min_duration_s: float) -> float:
    """The record's duration [s]; TrialDataError ``too_short`` under MIN_SAMPLES samples or
    ``min_duration_s`` [s]."""
    n = t.size
    duration = float(t[-1] - t[0]) if n else 0.0
    if n < MIN_SAMPLES or duration < min_duration_s:
        raise TrialDataError(f"too short: {n} samples over {duration:.1f} s (at least {MIN_SAMPLES} "
                             f"samples and {min_duration_s:.0f} s are needed)", path=path,
                             field=_f(raw, "time"), reason="too_short")
    return duration


def _gap_flags(t, duration: float, raw: RawSignals, path: str, warnings: list[str], mdt: float
               ) -> np.ndarray:
    """``gap_before``: a step longer than GAP_FACTOR median intervals (``mdt`` [s], of ``t``).
    Gaps covering more than MAX_GAP_FRACTION of the record raise TrialDataError ``too_short``."""
    steps = np.diff(t)
    gap = np.concatenate(([False], steps > GAP_FACTOR * mdt))
    if gap.any():
        gap_total = float(steps[gap[1:]].sum())
        if gap_total > MAX_GAP_FRACTION * duration:
            raise TrialDataError(f"gaps dominate the record: {int(gap.sum())} gaps cover {gap_total:.0f} s "
                                 f"of {duration:.0f} s", path=path, field=_f(raw, "time"),
                                 reason="too_short")
        warnings.append(f"{path}: {int(gap.sum())} gaps longer than {GAP_FACTOR:g} sample intervals "
                        f"({mdt:.3f} s), longest {steps.max():.1f} s; flagged in gap_before")
    return gap


def _rudder(t, r, raw: RawSignals, vessel: Vessel, path: str, warnings: list[str]) -> np.ndarray:
    """The rudder [deg], positive = bow to starboard (docs/conventions.md §2): isolated samples
    beyond MAX_RUDDER_DEG dropped, holes interpolated in time, the file's and the vessel's
    sign applied. TrialDataError ``implausible_units`` (many out of range) or ``no_rudder``
    (missing on more than half the samples)."""
    n = t.size
    with np.errstate(invalid="ignore"):
        out_r = np.isinf(r) | (np.abs(r) > MAX_RUDDER_DEG)
    if out_r.any():
        r2 = _drop_bad_samples(r, out_r, path, _f(raw, "rudder_deg"),
                               f"beyond ±{MAX_RUDDER_DEG:g} deg or infinite", warnings, n)
        if r2 is None:
            raise TrialDataError(f"rudder angles up to {np.nanmax(np.abs(r)):.1f} deg are beyond "
                                 f"±{MAX_RUDDER_DEG:g} deg on {int(out_r.sum())} of {n} samples (wrong "
                                 "unit or column?)",
                                 path=path, field=_f(raw, "rudder_deg"), reason="implausible_units")
        r = r2
    good = np.isfinite(r)
    if good.sum() < 0.5 * n:
        raise TrialDataError(f"no rudder signal on {int((~good).sum())} of {n} samples", path=path,
                             field=_f(raw, "rudder_deg"), reason="no_rudder")
    if not good.all():
        warnings.append(f"{path}: rudder missing on {int((~good).sum())} samples; interpolated")
        r = np.interp(t, t[good], r[good])
    sign = raw.rudder_sign * (-1.0 if vessel.rudder_sign == "port" else 1.0)
    return sign * r


def _check_rudder_not_radians(t, heading, rudder, raw: RawSignals, path: str) -> None:
    """TrialDataError ``implausible_units`` for a rudder logged in radians: the heading swings
    by more than RADIAN_HEADING_SWING_DEG about its trend while the rudder never reaches
    RADIAN_RUDDER_PEAK (skipped when the rudder is declared in rad)."""
    peak = float(np.abs(rudder).max())
    if raw.rudder_unit != "rad" and 0.0 < peak < RADIAN_RUDDER_PEAK:
        tt = t - t[0]
        trend = np.polyval(np.polyfit(tt, heading, 1), tt)
        swing = 0.5 * float(np.subtract(*np.percentile(heading - trend, [99, 1])))
        if swing > RADIAN_HEADING_SWING_DEG:
            raise TrialDataError(
                f"{_f(raw, 'rudder_deg')} peaks at {peak:.2f} while the heading swings ±{swing:.0f}°: "
                f"the rudder looks logged in radians; {raw.rudder_unit_hint}", path=path,
                field=_f(raw, "rudder_deg"), reason="implausible_units")


def _yaw_rate(t, heading, y, raw: RawSignals, path: str, warnings: list[str], mdt: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """(yaw rate [deg/s], derived flags): the measured rate of turn checked against the
    heading change (its unit within UNIT_RATIO_LIMITS, its sign), with missing samples and a
    missing signal derived from the heading. TrialDataError ``implausible_units``."""
    n = t.size
    derived_rate = _smooth_rate(t, heading, window_s=max(1.0, 2 * mdt), dt=mdt)
    if y is not None:
        with np.errstate(invalid="ignore"):
            out_y = np.isinf(y) | (np.abs(y) > MAX_YAW_RATE_DEG_S)
        if out_y.any():
            y2 = _drop_bad_samples(y, out_y, path, _f(raw, "yaw_rate_deg_s"),
                                   f"beyond ±{MAX_YAW_RATE_DEG_S:g} deg/s or infinite", warnings, n)
            if y2 is None:
                raise TrialDataError(
                    f"rates of turn up to {np.nanmax(np.abs(y)):.3g} deg/s are beyond "
                    f"±{MAX_YAW_RATE_DEG_S:g} deg/s on {int(out_y.sum())} of {n} samples "
                    f"(declared unit {raw.yaw_rate_unit}; wrong "
                    "unit or column?)", path=path, field=_f(raw, "yaw_rate_deg_s"),
                    reason="implausible_units")
            y = y2
    derived = np.zeros(n, dtype=bool)
    if y is None or not np.isfinite(y).any():
        derived[:] = True
        warnings.append(f"{path}: no rate-of-turn signal; yaw rate derived from heading")
        return derived_rate, derived
    yaw = y.copy()
    ok = np.isfinite(yaw) & np.isfinite(derived_rate)
    if ok.sum() > 20 and np.std(derived_rate[ok]) > 0.02:
        a, b = yaw[ok] - yaw[ok].mean(), derived_rate[ok] - derived_rate[ok].mean()
        corr = float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum() + 1e-300))
        slope = float((a * b).sum() / ((a * a).sum() + 1e-300))
        if corr > 0.5 and not (UNIT_RATIO_LIMITS[0] <= slope <= UNIT_RATIO_LIMITS[1]):
            raise TrialDataError(
                f"the rate of turn disagrees with the heading change by a factor {slope:.3g} "
                f"(declared unit {raw.yaw_rate_unit}; e.g. deg/s logged where deg/min is declared "
                "gives 60)", path=path, field=_f(raw, "yaw_rate_deg_s"), reason="implausible_units")
        if corr < -0.5:
            raise TrialDataError(
                f"the rate of turn has the opposite sign of the heading change (correlation "
                f"{corr:.2f}); declare `sign = -1` on the yaw-rate column", path=path,
                field=_f(raw, "yaw_rate_deg_s"), reason="implausible_units")
    miss = ~np.isfinite(yaw)
    if miss.any():
        yaw[miss] = derived_rate[miss]
        derived[miss] = True
        warnings.append(f"{path}: rate of turn missing on {int(miss.sum())} samples; derived from heading")
    return yaw, derived


def _speeds(sig: dict, raw: RawSignals, path: str, warnings: list[str], n: int) -> np.ndarray:
    """Speed [m/s]: through the water where logged, else over ground. Isolated samples beyond
    MAX_SPEED_MPS in ``sig``'s sog_mps / stw_mps are set to NaN (in ``sig``), many raise
    TrialDataError ``implausible_units``."""
    for k in ("sog_mps", "stw_mps"):
        v = sig[k]
        if v is None:
            continue
        with np.errstate(invalid="ignore"):
            out_v = np.isinf(v) | (np.abs(v) > MAX_SPEED_MPS)
        if out_v.any():
            v2 = _drop_bad_samples(v, out_v, path, _f(raw, k), f"beyond {MAX_SPEED_MPS:g} m/s or infinite",
                                   warnings, n)
            if v2 is None:
                raise TrialDataError(f"speeds up to {np.nanmax(np.abs(v)):.1f} m/s are implausible on "
                                     f"{int(out_v.sum())} of {n} samples (wrong unit?)", path=path,
                                     field=_f(raw, k), reason="implausible_units")
            sig[k] = v2
    nan = np.full(n, np.nan)
    sog = sig["sog_mps"] if sig["sog_mps"] is not None else nan
    stw = sig["stw_mps"] if sig["stw_mps"] is not None else nan
    return np.where(np.isfinite(stw), stw, sog)


def _check_rudder_sign(t, rudder, yaw, speed, raw: RawSignals, vessel: Vessel, path: str, mdt: float
                       ) -> None:
    """TrialDataError ``rudder_sign`` when the rudder sign contradicts the yaw response.

    The yaw rate lags the rudder: the best lagged correlation, over lags up to
    YAW_RESPONSE_LAG_LV L/V, below RUDDER_SIGN_CORR, and the Nomoto fit of the yaw
    acceleration agreeing (negative K). In closed loop (course keeping) the autopilot's
    rudder answers the heading and correlates negatively with the yaw rate at short lags,
    which is feedback, not a flipped sign. Runs only when the rudder is active
    (RUDDER_ACTIVITY_DEG). docs/conventions.md §2."""
    p5, p95 = np.percentile(rudder, [5, 95])
    act = p95 - p5
    if not act > RUDDER_ACTIVITY_DEG:
        return
    fin = np.isfinite(yaw)
    every = bool(fin.all())  # (then t[fin] is t: its median interval is known)
    if every:
        fin = slice(None)
    lv = yaw_response_time_s(vessel, speed)
    max_lag = max(MIN_YAW_RESPONSE_LAG_S, YAW_RESPONSE_LAG_LV * lv)
    corr, lag = best_lagged_correlation(t[fin], rudder[fin], yaw[fin], max_lag_s=max_lag,
                                        dt=mdt if every else None)
    gain = (nomoto_rudder_gain(t[fin], rudder[fin], yaw[fin], window_s=0.25 * lv)
            if corr < RUDDER_SIGN_CORR else 0.0)
    if corr < RUDDER_SIGN_CORR and gain < 0:
        hint = ("set `rudder_sign = \"starboard\"` in vessel.toml" if vessel.rudder_sign == "port"
                else "set `rudder_sign = \"port\"` in vessel.toml")
        raise TrialDataError(
            f"rudder sign contradicts the yaw response: rudder and yaw rate correlate negatively "
            f"({corr:.2f} at lag {lag:.1f} s); if the logged rudder is positive to port, {hint} or "
            f"{raw.sign_hint} (lags searched up to {YAW_RESPONSE_LAG_LV:g} L/V = {max_lag:.0f} s; the "
            "Nomoto fit of the yaw acceleration gives a negative K too)", path=path,
            field=_f(raw, "rudder_deg"), reason="rudder_sign")


def _canonical_frame(t, heading, rudder, yaw, derived, speed, sig: dict, gap) -> pd.DataFrame:
    """The frame of schemas/columns.toml: ``t`` [s] from the first sample and the UTC
    ``timestamp``, both in whole microseconds; every column its own array."""
    n = t.size
    t_us = np.round(t * 1e6).astype(np.int64)  # whole microseconds: t is exact to 1 us
    ts = pd.DatetimeIndex(t_us.view("datetime64[us]"), tz="UTC")  # datetime64[us, UTC], no copy

    def col(v: np.ndarray | None) -> np.ndarray:  # own arrays: the frame shares no memory between columns
        return np.full(n, np.nan) if v is None else np.ascontiguousarray(v, dtype=np.float64)

    columns = {
        "t": (t_us - t_us[0]) / 1e6,
        "timestamp": ts,
        "heading_deg": col(heading),
        "rudder_deg": col(rudder),
        "yaw_rate_deg_s": col(yaw),
        "yaw_rate_derived": derived,
        "speed_mps": col(speed),
        "sog_mps": col(sig["sog_mps"]),
        "stw_mps": col(sig["stw_mps"]),
        "cog_deg": col(sig["cog_deg"]),
        "lat_deg": col(sig["lat_deg"]),
        "lon_deg": col(sig["lon_deg"]),
        "x_m": col(sig["x_m"]),
        "y_m": col(sig["y_m"]),
        "u_mps": col(sig["u_mps"]),
        "v_mps": col(sig["v_mps"]),
        "gap_before": gap,
        "set_heading_deg": _unwrapped_set_heading(sig["set_heading_deg"], n),
        **{c: col(sig[c]) for c in WIND_COLUMNS},
    }
    return pd.DataFrame({c: columns[c] for c in column_names()}, copy=False)


def _unwrapped_set_heading(v: np.ndarray | None, n: int) -> np.ndarray:
    """The set heading [deg] unwrapped over its finite samples (NaN kept): a set course
    through north stays continuous, like heading_deg."""
    out = np.full(n, np.nan)
    if v is None:
        return out
    ok = np.isfinite(v)
    if ok.any():
        out[ok] = np.unwrap(np.mod(v[ok], 360.0), period=360.0)
    return out


# --------------------------------------------------------------------------- public
def normalize(raw: RawSignals, path: str, vessel: Vessel, min_duration_s: float = MIN_DURATION_S,
              ) -> tuple[pd.DataFrame, list[str]]:
    """Check ``raw`` and build the canonical frame; returns (frame, warnings).

    Raises TrialDataError with the reasons ``no_heading``, ``no_rudder``,
    ``too_short``, ``time_backwards``, ``implausible_units``, ``rudder_sign``.

    Samples out of range (heading outside -180..360 deg, |rudder| > 60 deg,
    |rate of turn| > 30 deg/s, speed > 30 m/s) or infinite are dropped with a
    warning naming the file, field and count: a heading sample drops its row,
    a rudder sample is interpolated, a rate of turn is derived from the
    heading, a speed is NaN. More than :data:`MAX_BAD_SAMPLE_FRACTION` of a
    signal's samples rejects the file (``implausible_units``). A heading in
    -180..180 is mapped to 0..360 before it is unwrapped.

    Steps, in order (each a function of this module): the signals, the heading range, rows
    in time order, the length, the gaps, the unwrapped heading, the rudder (and the radians
    check), the yaw rate, the speeds, the wind (seatrial.ingest.wind.clean_wind), the rudder sign
    against the yaw response, the frame.
    """
    warnings: list[str] = []
    t, sig = _signals(raw, path)
    sig["heading_deg"] = _check_heading_range(t, sig["heading_deg"], raw, path, warnings)
    t, sig = _rows_in_time_order(t, sig, raw, path, warnings)
    duration = _check_length(t, raw, path, min_duration_s)
    mdt = _median_dt(t)  # of the final time base (the steps below keep every row)
    gap = _gap_flags(t, duration, raw, path, warnings, mdt)
    h = sig["heading_deg"]
    heading = np.unwrap(h, period=360.0) if raw.heading_wrapped else h.copy()
    rudder = _rudder(t, sig["rudder_deg"], raw, vessel, path, warnings)
    _check_rudder_not_radians(t, heading, rudder, raw, path)
    yaw, derived = _yaw_rate(t, heading, sig["yaw_rate_deg_s"], raw, path, warnings, mdt)
    speed = _speeds(sig, raw, path, warnings, t.size)  # before the sign check: L/V from the logged speed
    clean_wind(sig, path, raw.fields, warnings)
    _check_rudder_sign(t, rudder, yaw, speed, raw, vessel, path, mdt)
    return _canonical_frame(t, heading, rudder, yaw, derived, speed, sig, gap), warnings
