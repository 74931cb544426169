"""The one speed of a trial and Froude scaling of Nomoto's K and T (docs/conventions.md §5).

Pure functions, arrays in, numbers out; the stages (run.worker, identify, gaps) call them.

- :func:`approach_speed`: the trial's approach speed U0 [m/s], the mean measured speed over
  the straight approach before the first rudder execute (the window of the base course,
  detect.APPROACH_WINDOW_S), with the nominal vessel.toml speed only as a flagged fallback.
  K' = K L/U0 and T' = T U0/L of every stage use this one value.
- :func:`full_scale_kt`: K and T of a model test at full scale (Froude similarity).
- :func:`unit_mismatch`: a measured speed that is the nominal one times a unit factor
  (kn <-> m/s, km/h): the likely unit mistake of the speed column (issue #26 item 5).
- :func:`speed_from_positions`: the mean speed over ground of a stretch from lat/lon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seatrial.physics.units import KNOT as KNOT_MPS

__all__ = ["ApproachSpeed", "MEASURED", "MIN_MEASURED_SPEED_MPS", "NOMINAL", "POSITION_AGREEMENT", "UNIT_FACTORS",
           "UNIT_FACTOR_TOLERANCE", "approach_speed", "full_scale_kt", "speed_from_positions", "unit_mismatch"]

#: a mean speed at or below this is no ship's approach (a logger writing 0 for "no fix") [m/s]
MIN_MEASURED_SPEED_MPS = 0.05

MEASURED = "measured"
NOMINAL = "nominal"


@dataclass(frozen=True)
class ApproachSpeed:
    """``speed_mps`` [m/s]; ``source`` 'measured' | 'nominal'; ``n_samples`` the finite speed
    samples averaged (0 for the nominal); ``window_s`` (t_start, t_end) [s] of the average;
    ``reason``: why the nominal speed was used (None when measured)."""

    speed_mps: float
    source: str
    n_samples: int
    window_s: tuple[float, float] | None
    reason: str | None = None


def approach_speed(t, speed_mps, t_first_execute_s, nominal_mps: float, *, window_s: float = 60.0,
                   min_samples: int = 3, window: tuple[float, float] | None = None) -> ApproachSpeed:
    """The approach speed U0 of a trial [m/s].

    Parameters
    ----------
    t : array
        The record's time [s].
    speed_mps : array or None
        Speed [m/s] of the same length (the canonical ``speed_mps``: speed through the
        water, else over ground; schemas/columns.toml), or None when the record has no speed.
    t_first_execute_s : float or None
        Time of the first rudder execute [s] (detect: the start of the first rudder ramp);
        None or NaN for a record without executes (course keeping): the window is then the
        whole record.
    nominal_mps : float
        The vessel.toml approach speed ``speed_kn`` in m/s [m/s] (the fallback).
    window_s : float
        Length of the approach window before the execute [s]; the stage passes
        detect.APPROACH_WINDOW_S, the window of the base course psi0.
    min_samples : int
        Fewest finite speed samples in the window for a measured value [-]
        (detect.MIN_APPROACH_SAMPLES).
    window : (float, float), optional
        (t_start, t_end) [s] of the average, overriding the rule above: the window of the
        base course of a manoeuvre (seatrial.segment.base_course: its steady approach, or the
        seconds before its first execute).

    Returns
    -------
    ApproachSpeed
        Fields and units documented on :class:`ApproachSpeed`: the mean of the finite speed
        samples [m/s] with ``max(t[0], t_ex - window_s) <= t <= t_ex``, source 'measured'; the
        nominal speed with source 'nominal' and the reason when there is no speed column or no
        finite speed, fewer than ``min_samples`` finite samples in the window, or a mean that
        is not finite or not above MIN_MEASURED_SPEED_MPS.

    Notes
    -----
    Why the approach: K' = K L/U and T' = T U/L use the approach speed U
    (docs/conventions.md §2, the project's design: "U approach speed"); the IMO zigzag
    starts from a steady straight approach at the test speed (MSC.137(76) §5.2); and the
    speed drops during the turns (25-37 % in the MMG KVLCC2 20/20 zigzags, issue #12), so a
    mean or median over the whole record is a speed the ship never held steadily.
    """
    if not (nominal_mps > 0 and math.isfinite(nominal_mps)):
        raise ValueError(f"Parameter `nominal_mps`: must be a positive speed [m/s], got {nominal_mps!r}")
    t = np.asarray(t, dtype=float)

    def nominal(why: str, window=None) -> ApproachSpeed:
        return ApproachSpeed(float(nominal_mps), NOMINAL, 0, window, why)

    if speed_mps is None:
        return nominal("the record has no speed column (speed_mps)")
    s = np.asarray(speed_mps, dtype=float)
    if s.shape != t.shape:
        raise ValueError(f"Parameter `speed_mps`: {s.shape[0] if s.ndim else 0} values for "
                         f"{t.shape[0] if t.ndim else 0} times")
    if t.size == 0:
        return nominal("the record is empty")
    if not np.isfinite(s).any():
        return nominal("the record has no speed (speed_mps has no finite value: no SOG or STW logged)")
    if window is not None:
        t_lo, t_end = float(window[0]), float(window[1])
        where = f"over the approach {t_lo:.1f}-{t_end:.1f} s"
    else:
        t_end = float(t_first_execute_s) if t_first_execute_s is not None and math.isfinite(t_first_execute_s) \
            else float(np.nanmax(t))
        t_lo = max(float(np.nanmin(t)), t_end - window_s) if t_first_execute_s is not None \
            and math.isfinite(t_first_execute_s) else float(np.nanmin(t))
        where = (f"over the approach {t_lo:.1f}-{t_end:.1f} s" if t_first_execute_s is not None
                 and math.isfinite(t_first_execute_s) else "over the record")
    sel = (t >= t_lo) & (t <= t_end) & np.isfinite(s)
    n = int(np.count_nonzero(sel))
    if n < min_samples:
        return nominal(f"{n} finite speed_mps sample(s) {where} (fewer than {min_samples})", (t_lo, t_end))
    u = float(np.mean(s[sel]))
    if not (math.isfinite(u) and u > MIN_MEASURED_SPEED_MPS):
        return nominal(f"the mean measured speed {where} is {u:.3g} m/s (not a ship's approach speed, "
                       f"> {MIN_MEASURED_SPEED_MPS:g} m/s)", (t_lo, t_end))
    return ApproachSpeed(u, MEASURED, n, (t_lo, t_end))


def full_scale_kt(K, T, scale_ratio: float):
    """Nomoto K [1/s] and T [s] of a model test at full scale (Froude similarity).

    Parameters
    ----------
    K : float or ndarray or None
        Gain index of the model [1/s].
    T : float or ndarray or None
        Time constant of the model [s].
    scale_ratio : float
        lambda = ship length / model length [-] (> 0).

    Returns
    -------
    K_ship : float or ndarray or None
        Gain index at full scale [1/s] (a float for a scalar input, None for None).
    T_ship : float or ndarray or None
        Time constant at full scale [s] (a float for a scalar input, None for None).

    Notes
    -----
    With lambda = ship length / model length, Froude scaling keeps U / sqrt(g L) equal, so
    U_ship = U_model sqrt(lambda) and times scale with L/U, i.e. by sqrt(lambda):
    T_ship = T_model sqrt(lambda), K_ship = K_model / sqrt(lambda) (K is a rate per rudder
    angle). K' = K L/U and T' = T U/L are the same at both scales (ITTC Recommended
    Procedure 7.5-02-06-01, free-running model tests; docs/conventions.md §5). Works on
    scalars and arrays; lambda = 1 returns K, T unchanged. None stays None.
    """
    if not (scale_ratio > 0 and math.isfinite(scale_ratio)):
        raise ValueError(f"Parameter `scale_ratio`: must be positive, got {scale_ratio!r}")
    root = math.sqrt(scale_ratio)
    Kf = None if K is None else np.asarray(K, dtype=float) / root
    Tf = None if T is None else np.asarray(T, dtype=float) * root
    if Kf is not None and Kf.ndim == 0:
        Kf = float(Kf)
    if Tf is not None and Tf.ndim == 0:
        Tf = float(Tf)
    return Kf, Tf


#: the factors a speed read in the wrong unit is off by: measured / true when a column holding
#: ``logged`` is read as ``declared`` (1 kn = 1852/3600 m/s; 1 km/h = 1/3.6 m/s)
UNIT_FACTORS: tuple[tuple[str, str, float], ...] = (
    ("m/s", "kn", KNOT_MPS),                    # m/s values read as knots: x 0.514
    ("kn", "m/s", 1.0 / KNOT_MPS),              # knots read as m/s: x 1.944
    ("km/h", "m/s", 3.6),                       # km/h read as m/s
    ("m/s", "km/h", 1.0 / 3.6),                 # m/s read as km/h
    ("km/h", "kn", KNOT_MPS * 3.6),             # km/h read as knots: x 1.852
    ("kn", "km/h", 1.0 / (KNOT_MPS * 3.6)),     # knots read as km/h: x 0.540
)
#: a ratio within this relative distance of a unit factor points at that unit mistake [-]; a real
#: approach differs from the nominal speed by a unit factor +-4 % only by coincidence (the pond
#: model's measured approaches lie at 0.55-1.02 of its nominal speed: none within 4 % of 0.514)
UNIT_FACTOR_TOLERANCE = 0.04
#: a speed from positions that agrees with the logged one within this fraction confirms its unit [-]
POSITION_AGREEMENT = 0.15


def unit_mismatch(measured_mps: float, nominal_mps: float, position_mps: float | None = None,
                  tolerance: float = UNIT_FACTOR_TOLERANCE, typical_mps: float | None = None) -> str | None:
    """Why ``measured_mps`` looks like a speed read in the wrong unit, or None.

    Parameters
    ----------
    measured_mps : float
        The measured approach speed [m/s] (as read, in the declared unit).
    nominal_mps : float
        The vessel.toml speed [m/s].
    position_mps : float, optional
        The speed over ground from positions over the same stretch [m/s], when the
        record has positions: where it agrees with the measured speed (POSITION_AGREEMENT) it
        confirms its unit (positions have no speed unit to get wrong), and nothing is flagged; it
        never raises a flag by itself (the USV's logged positions move at half its logged SOG,
        which agrees with its nominal speed).
    tolerance : float
        Relative distance to a unit factor [-].
    typical_mps : float, optional
        The 90th percentile of the manoeuvre's measured speed [m/s]: a wrong unit
        scales every sample, so it must sit at the same factor of the nominal speed too (an
        accelerating model's approach alone may: the pond's 0.165 m/s at 0.53 of its nominal
        speed, its 90th percentile at 1.2).

    Returns
    -------
    str or None
        None, or a reason naming the likely unit(s) (``"... looks like m/s logged as kn"``).
    """
    if not (measured_mps and nominal_mps and math.isfinite(measured_mps) and math.isfinite(nominal_mps)):
        return None
    if measured_mps <= 0 or nominal_mps <= 0:
        return None
    ratio = measured_mps / nominal_mps
    if position_mps is not None and math.isfinite(position_mps) and position_mps > 0 \
            and abs(measured_mps / position_mps - 1.0) <= POSITION_AGREEMENT:
        return None  # the positions confirm the logged speed's unit
    against = f"the vessel.toml speed {nominal_mps:.3g} m/s"
    typical = None
    if typical_mps is not None and math.isfinite(typical_mps) and typical_mps > 0:
        typical = typical_mps / nominal_mps
    hits = [(logged, declared, f) for logged, declared, f in UNIT_FACTORS
            if abs(ratio / f - 1.0) <= tolerance and (typical is None or abs(typical / f - 1.0) <= tolerance)]
    if not hits:
        return None
    what = " or ".join(f"{logged} logged as {declared} (factor {f:.3f})" for logged, declared, f in hits)
    return f"the measured speed {measured_mps:.3g} m/s is {ratio:.3f}x {against}: it looks like {what}"


def speed_from_positions(t, lat_deg, lon_deg, t_lo: float | None = None, t_hi: float | None = None) -> float:
    """Mean speed over ground [m/s] from WGS84 positions over ``t_lo``..``t_hi`` [s].

    Equirectangular distances between consecutive finite fixes, a spherical earth of radius
    6371 km.

    Parameters
    ----------
    t : array
        Time of the fixes [s].
    lat_deg : array
        Latitude [deg], WGS84.
    lon_deg : array
        Longitude [deg], WGS84.
    t_lo : float, optional
        Start of the stretch [s] (None: from the first fix).
    t_hi : float, optional
        End of the stretch [s] (None: to the last fix).

    Returns
    -------
    float
        Mean speed over ground [m/s]; NaN with fewer than 3 fixes or no distance travelled.
    """
    t = np.asarray(t, dtype=float)
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    sel = np.isfinite(t) & np.isfinite(lat) & np.isfinite(lon)
    if t_lo is not None:
        sel &= t >= t_lo
    if t_hi is not None:
        sel &= t <= t_hi
    if np.count_nonzero(sel) < 3:
        return math.nan
    tt, la, lo = t[sel], np.deg2rad(lat[sel]), np.deg2rad(lon[sel])
    dx = np.diff(lo) * np.cos(0.5 * (la[1:] + la[:-1]))
    dist = 6371000.0 * np.hypot(dx, np.diff(la))
    span = float(tt[-1] - tt[0])
    return float(dist.sum() / span) if span > 0 and dist.sum() > 0 else math.nan
