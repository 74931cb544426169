"""Stage: Nomoto K, T from autopilot course keeping (issue #23), with the informativeness verdict.

For a course-keeping record (``detection.kind == 'course_keeping'``): its course-keeping
stretches (:func:`course_stretches`), per stretch the a-priori informativeness rules, the
direct prediction-error fit (:mod:`seatrial.physics.course_model`) and the a-posteriori rules,
one ``course_keeping_estimates`` row per stretch (``sql/schema/025_course_keeping_estimates.sql``).
A stretch that is not informative gets its reason and no number (docs/course_keeping.md).

Stretches (until the manoeuvre segmentation of issue #21 lands on main, this module's own
documented rule): each continuous segment of the detection (split at logging gaps), trimmed
of its first ``SETTLE_S``; split where the rudder leaves ``MAX_RUDDER_DEG`` (hand steering or a
manoeuvre, not an autopilot) or the speed leaves ``MAX_SPEED_CHANGE`` of its median; the
set-course changes inside it are read from the logged set heading (``set_heading_deg``,
NMEA HTD/HTC) when there is one, else found as steps of the low-passed heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from seatrial.common.rows import finite_or_none
from seatrial.physics import course_model as cm
from seatrial.physics.grid import resample, uniform_grid

__all__ = ["COLUMNS", "MAX_REL_HALF_WIDTH", "MAX_RUDDER_DEG", "MAX_SPEED_CHANGE", "MAX_WAVE_YAW_DEG", "MIN_CHANGES",
           "MIN_CHANGE_DEG", "MIN_PIECE_S", "MIN_RUDDER_STD_DEG", "MIN_SPEED_MPS", "MIN_STRETCH_S",
           "NORRBIN_GATE_T_PRIME", "NORRBIN_MIN_DBIC", "REASONS", "SETTLE_S", "Stretch", "VERDICTS",
           "course_keeping_rows", "course_stretches", "fit_stretch", "heading_changes", "logged_changes", "stretch_row",
           "wave_yaw_rms"]

# --- stretches (module docstring) ---
SETTLE_S = 60.0           # the start of a segment: the autopilot taking over [s]
MAX_RUDDER_DEG = 20.0     # |rudder| beyond this is no course keeping (hand steering, a manoeuvre) [deg]
MAX_SPEED_CHANGE = 0.10   # relative to the stretch's median speed: beyond, another speed [-]
MIN_PIECE_S = 120.0       # pieces shorter than this are dropped (not reported) [s]

# --- informativeness (docs/course_keeping.md "Informativeness"; measured in bench/bench_course.py) ---
#: shortest informative stretch [s]: 10-min stretches with three +-5 deg changes missed the truth
#: with their 95 % interval in 1 of 3 seeds and spread 8-12 %; 20 min is the shortest tested length
#: whose coverage reached 90 % (bench "course")
MIN_STRETCH_S = 1200.0
#: a set-course change counts from this size [deg]: +-2 deg changes were not informative (issue #23)
MIN_CHANGE_DEG = 4.0
#: fewer changes than this: not informative (a record without changes gave K -6 .. -25 %, T -8 .. -28 %
#: at 60 min, with intervals that looked fine)
MIN_CHANGES = 2
#: wave-frequency heading (periods 4-25 s) rms beyond this: too rough [deg] (sea state 6 of
#: seatrial.sim.course_keeping: 2 deg rms; one seed in three off by -45 % outside its interval)
MAX_WAVE_YAW_DEG = 1.0
#: an autopilot that barely moves the rudder (std below this) excites nothing [deg]
MIN_RUDDER_STD_DEG = 0.2
#: the 95 % interval of K or T wider than +-this (half-width over the estimate): not identified
MAX_REL_HALF_WIDTH = 0.35
#: slowest and unsteadiest speed a stretch may have [m/s], [-]
MIN_SPEED_MPS = 1.0

VERDICTS = ("informative", "not_informative")
REASONS = ("too_short", "no_course_changes", "rough_sea", "no_rudder_activity", "no_speed", "no_heading",
           "not_identified", "at_bound", "wide_interval", "intervals_disagree", "fit_failed")
COLUMNS = ("vessel_id", "trial_id", "stretch", "t_start", "t_end", "duration_s", "sample_rate_hz",
           "trial_date", "loading", "speed_mps", "lpp_m", "verdict", "reason", "model", "n1",
           "n_course_changes", "max_change_deg", "changes_source", "wave_yaw_deg", "rudder_std_deg",
           "K", "K_lo", "K_hi", "T", "T_lo", "T_hi", "delta_r", "delta_r_lo", "delta_r_hi",
           "K_prime", "K_prime_lo", "K_prime_hi", "T_prime", "T_prime_lo", "T_prime_hi", "alpha",
           "interval_method", "hessian_agrees", "loglike", "bic_linear", "bic_norrbin", "bias_std_deg",
           "bias_tau_s", "wave_period_s", "heading_noise_deg", "evaluations", "notes")


@dataclass(frozen=True)
class Stretch:
    """A course-keeping stretch: [t0, t1] [s] of the record, its set-course changes (t [s],
    change [deg]) and where they were read ('logged' set heading or 'heading' steps)."""

    t0: float
    t1: float
    changes: tuple[tuple[float, float], ...]
    source: str


def logged_changes(t: np.ndarray, set_heading: np.ndarray, min_step_deg: float = 0.5
                   ) -> list[tuple[float, float]]:
    """Set-course changes of a logged set heading.

    The steps larger than ``min_step_deg``; steps within 60 s merge (a knob turned).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    set_heading : ndarray
        Logged set heading [deg], wrapped or not (NaN where not logged).
    min_step_deg : float
        Smallest step that counts [deg].

    Returns
    -------
    changes : list of (float, float)
        (t [s], change [deg]) of each set-course change, in time order.
    """
    ok = np.isfinite(set_heading)
    if ok.sum() < 2:
        return []
    tt, s = t[ok], np.unwrap(set_heading[ok], period=360.0)
    d = np.diff(s)
    idx = np.flatnonzero(np.abs(d) > min_step_deg)
    out: list[list[float]] = []
    for i in idx:
        if out and tt[i + 1] - out[-1][0] < 60.0:
            out[-1][1] += float(d[i])
        else:
            out.append([float(tt[i + 1]), float(d[i])])
    return [(a, b) for a, b in out if abs(b) > min_step_deg]


def heading_changes(t: np.ndarray, heading: np.ndarray, min_change_deg: float = MIN_CHANGE_DEG
                    ) -> list[tuple[float, float]]:
    """Set-course changes found in the heading alone (no set heading logged).

    The heading low-passed (60-s moving average on a 10-s grid), its change across +-100 s, and
    each local extreme of that change beyond ``min_change_deg``, 200 s apart at least.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    heading : ndarray
        Heading [deg], unwrapped.
    min_change_deg : float
        Smallest change that counts [deg].

    Returns
    -------
    changes : list of (float, float)
        (t [s], change [deg]) of each change found, in time order (none in under 300 s).
    """
    if t[-1] - t[0] < 300.0:
        return []
    g = uniform_grid(float(t[0]), float(t[-1]), 10.0)
    h = resample(g, t, heading)
    hs = np.convolve(np.pad(h, 3, mode="edge"), np.ones(6) / 6.0, mode="same")[3:-3]  # no zero padding
    k = 10
    d = np.full(g.size, 0.0)
    d[k:-k] = hs[2 * k:] - hs[:-2 * k]
    out = []
    last = -1e9
    order = np.argsort(-np.abs(d))
    picked: list[int] = []
    for i in order:
        if abs(d[i]) < min_change_deg:
            break
        if all(abs(g[i] - g[j]) >= 200.0 for j in picked):
            picked.append(i)
    for i in sorted(picked):
        if g[i] - last >= 200.0:
            out.append((float(g[i]), float(d[i])))
            last = g[i]
    return out


def course_stretches(frame: pd.DataFrame, detection) -> list[Stretch]:
    """The course-keeping stretches of a course-keeping record (module docstring).

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg], optionally
        ``speed_mps`` [m/s] and ``set_heading_deg`` [deg] (docs/conventions.md).
    detection : Detection
        The record's detection; its ``segments`` ((t0, t1) [s], split at logging gaps) are used,
        the whole record when it has none.

    Returns
    -------
    stretches : list of Stretch
        In time order (fields and units on the ``Stretch`` dataclass).
    """
    t = frame["t"].to_numpy(dtype=float)
    rud = frame["rudder_deg"].to_numpy(dtype=float)
    spd = frame["speed_mps"].to_numpy(dtype=float) if "speed_mps" in frame else np.full(t.size, np.nan)
    segs = list(getattr(detection, "segments", None) or [(float(t[0]), float(t[-1]))])
    set_h = frame["set_heading_deg"].to_numpy(dtype=float) if "set_heading_deg" in frame else None
    out = []
    for a, b in segs:
        a = a + SETTLE_S if b - a > SETTLE_S + MIN_PIECE_S else a
        sel = (t >= a) & (t <= b)
        if sel.sum() < 10:
            continue
        ts, rs, us = t[sel], rud[sel], spd[sel]
        med_u = float(np.nanmedian(us)) if np.isfinite(us).any() else math.nan
        bad = np.abs(rs) > MAX_RUDDER_DEG
        if math.isfinite(med_u) and med_u > 0:
            bad |= np.isfinite(us) & (np.abs(us - med_u) > MAX_SPEED_CHANGE * med_u)
        # pieces between bad samples
        edges = np.diff(np.concatenate(([0], (~bad).astype(int), [0])))
        for i0, i1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if i1 - i0 < 2 or ts[i1 - 1] - ts[i0] < MIN_PIECE_S:
                continue
            p0, p1 = float(ts[i0]), float(ts[i1 - 1])
            inside = (t >= p0) & (t <= p1)
            if set_h is not None and np.isfinite(set_h[inside]).sum() >= 2:
                ch, src = logged_changes(t[inside], set_h[inside]), "logged"
            else:
                ch, src = heading_changes(t[inside], frame["heading_deg"].to_numpy(dtype=float)[inside]), "heading"
            out.append(Stretch(p0, p1, tuple(ch), src))
    return out


def wave_yaw_rms(t: np.ndarray, heading: np.ndarray) -> float:
    """rms of the heading's wave-frequency band.

    Periods 4-25 s, Butterworth band-pass, zero phase, on the record's uniform grid.

    Parameters
    ----------
    t : ndarray
        Uniform sample times [s].
    heading : ndarray
        Heading [deg] at ``t``.

    Returns
    -------
    rms : float
        rms of the band-passed heading [deg] (NaN under 60 samples or when the sample rate cannot
        resolve the band).
    """
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    hi = min(1.0 / 4.0, 0.45 * fs)
    if t.size < 60 or hi <= 1.0 / 25.0:
        return math.nan
    sos = butter(2, [1.0 / 25.0, hi], btype="band", fs=fs, output="sos")
    return float(np.std(sosfiltfilt(sos, heading - heading.mean())))


def _uniform(frame: pd.DataFrame, t0: float, t1: float) -> dict[str, Any]:
    t = frame["t"].to_numpy(dtype=float)
    sel = (t >= t0) & (t <= t1)
    ts = t[sel]
    dt = float(np.median(np.diff(ts)))
    g = uniform_grid(ts[0], ts[-1], dt)
    out: dict[str, Any] = {"t": g, "dt": dt}  # the grid's arrays, dt [s], rate_measured
    for c in ("heading_deg", "rudder_deg", "yaw_rate_deg_s", "speed_mps"):
        out[c] = resample(g, ts, frame[c].to_numpy(dtype=float)[sel]) if c in frame else np.full(g.size, np.nan)
    derived = bool(frame["yaw_rate_derived"].to_numpy()[sel].mean() > 0.5) if "yaw_rate_derived" in frame else True
    out["rate_measured"] = not derived and bool(np.all(np.isfinite(out["yaw_rate_deg_s"])))
    return out


def _interval(f: cm.Fit, name: str, data: cm.StretchData) -> tuple[float, float, bool] | None:
    """Profile interval of log(name) (physical values) and whether the Hessian's agrees."""
    i = f.names.index(name)
    if f.cov is None:  # no Hessian covariance, no interval (as cm.profile_interval)
        return None
    se = math.sqrt(f.cov[i, i])
    prof = cm.profile_interval(f, name, data)
    if prof is None:
        return None
    lo, hi = prof
    h_lo, h_hi = f.theta[i] - cm.Z95 * se, f.theta[i] + cm.Z95 * se
    ratios = [(f.theta[i] - lo) / (f.theta[i] - h_lo), (hi - f.theta[i]) / (h_hi - f.theta[i])]
    agree = all(1.0 / cm.AGREE_FACTOR <= r <= cm.AGREE_FACTOR for r in ratios)
    return math.exp(lo), math.exp(hi), agree


def fit_stretch(data: cm.StretchData, scale: cm.Scale, kt_guesses=None, norrbin: bool | None = None):
    """The linear Nomoto fit and, when called for, Norrbin's; the model of lowest BIC.

    Norrbin's with n1 = +1 and -1 is fitted when asked (``norrbin`` True) or when the linear fit's
    T' is over ``NORRBIN_GATE_T_PRIME`` or K, T are at a bound (``norrbin`` None: a long time
    constant is a weak linear damping, near neutral stability); the model kept is the one of
    lowest BIC (a cubic must gain ``NORRBIN_MIN_DBIC``).

    Parameters
    ----------
    data : seatrial.physics.course_model.StretchData
        The stretch on its uniform grid (heading [deg], rudder [deg], yaw rate [deg/s] or None).
    scale : seatrial.physics.course_model.Scale
        Length L [m] and speed U [m/s] of the non-dimensional K', T'.
    kt_guesses : list of (float, float) or None
        (K', T') start values [-] (the vessel's zigzags).
    norrbin : bool or None
        True: try Norrbin's model too; False: linear only; None: by the gate above.

    Returns
    -------
    fit : seatrial.physics.course_model.Fit
        The model kept (fields and units documented on ``Fit``).
    bic_linear : float
        BIC of the linear fit [-].
    bic_norrbin : float
        Lowest BIC of the Norrbin fits [-], NaN when not tried.
    """
    lin = cm.fit(data, scale, cm.ModelSpec(), kt_guesses=kt_guesses)
    t_prime = lin.values["T"] / scale.lv
    # a long time constant, or K, T at a bound (the near-integrator of a hull near or past
    # neutral stability), is a weak or negative linear damping: the cubic may be needed
    try_norrbin = norrbin if norrbin is not None else (t_prime > NORRBIN_GATE_T_PRIME
                                                       or bool({"K", "T"} & set(lin.at_bound)))
    if not try_norrbin:
        return lin, lin.bic, math.nan
    best, bic_n = lin, math.nan
    names = cm.free_params(data, cm.ModelSpec(norrbin=True))
    r98 = max(float(np.percentile(np.abs(data.rate_slow), 98)), 1e-3)
    alpha0 = 1.0 / r98 ** 2  # the cubic equal to the linear damping at the largest slow yaw rate
    iK, iT = names.index("K"), names.index("T")
    starts0 = []
    for kp_, tp_ in [(lin.values["K"] * scale.lv, t_prime)] + list(kt_guesses or []) + [(2.0, 2.5), (1.5, 5.0)]:
        for a0 in (0.0, alpha0):
            th = np.append(lin.theta, a0)
            th[iK], th[iT] = math.log(max(kp_, 1e-3) / scale.lv), math.log(max(tp_, 1e-3) * scale.lv)
            starts0.append(th)
    for n1 in (1.0, -1.0):
        spec = cm.ModelSpec(n1=n1, norrbin=True)
        # from the best start after a (K', T') grid (a second start from the vessel's own guess
        # cost 1.5 CPU s and did not find the unstable hull's narrow valley either: bench course)
        f = cm.fit(data, scale, spec, theta0=starts0)
        if not math.isfinite(bic_n) or f.bic < bic_n:
            bic_n = f.bic
        if f.bic < best.bic - NORRBIN_MIN_DBIC:
            best = f
    return best, lin.bic, bic_n


#: the linear fit's T' beyond which Norrbin's model is tried too (None: always with norrbin=True)
NORRBIN_GATE_T_PRIME = 4.0
#: BIC gain a cubic model must show over the linear one to be kept [-]
NORRBIN_MIN_DBIC = 10.0


def _trial_date(frame: pd.DataFrame, meta: Any) -> str | None:
    """The stretch's trial date (ISO, 10 characters): the metadata's, else the record's first timestamp."""
    day = getattr(meta, "date", None)
    if day:
        return str(day)[:10]
    if "timestamp" in frame and len(frame):
        return pd.Timestamp(frame["timestamp"].iloc[0]).date().isoformat()
    return day


def _a_priori_failure(row: dict[str, Any], u: dict[str, Any], U: float, n_big: int,
                      source: str) -> tuple[str, str] | None:
    """The a-priori informativeness rules, in order: (reason code, text) of the first that fails, else None."""
    if not np.all(np.isfinite(u["heading_deg"])) or not np.all(np.isfinite(u["rudder_deg"])):
        return "no_heading", "heading or rudder missing inside the stretch"
    if row["duration_s"] < MIN_STRETCH_S:
        return "too_short", f"{row['duration_s'] / 60:.1f} min, at least {MIN_STRETCH_S / 60:g} min needed"
    if not (math.isfinite(U) and U >= MIN_SPEED_MPS):
        return "no_speed", "no measured speed in the stretch (K', T' need U)"
    if n_big < MIN_CHANGES:
        return ("no_course_changes",
                f"{n_big} set-course change(s) of {MIN_CHANGE_DEG:g} deg or more "
                f"(largest {row['max_change_deg']:.1f} deg, from the {source}); "
                f"at least {MIN_CHANGES} needed")
    if row["wave_yaw_deg"] is not None and row["wave_yaw_deg"] > MAX_WAVE_YAW_DEG:
        return "rough_sea", f"wave-frequency yaw {row['wave_yaw_deg']:.2f} deg rms, more than {MAX_WAVE_YAW_DEG:g} deg"
    if row["rudder_std_deg"] < MIN_RUDDER_STD_DEG:
        return ("no_rudder_activity", f"rudder std {row['rudder_std_deg']:.2f} deg, under "
                                      f"{MIN_RUDDER_STD_DEG:g} deg: nothing excites the ship")
    return None


def stretch_row(frame: pd.DataFrame, stretch: Stretch, vessel, *, index: int = 0, meta=None,
                speed_mps: float | None = None, kt_guesses=None, norrbin: bool | None = None) -> dict:
    """The ``course_keeping_estimates`` row of one stretch: the a-priori rules, the fit, the a-posteriori rules.

    Without vessel/trial ids (the caller adds them).

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg], optionally
        ``yaw_rate_deg_s`` [deg/s], ``speed_mps`` [m/s], ``timestamp`` (the trial date without
        ``meta``).
    stretch : Stretch
        The stretch (:func:`course_stretches`).
    vessel : seatrial.vessel.Vessel
        Its ``lpp_m`` [m] scales K', T'.
    index : int
        The stretch's number in the record (column ``stretch``).
    meta : TrialMeta or None
        Trial metadata: ``date``, ``loading``.
    speed_mps : float or None
        U [m/s] overriding the stretch's mean measured speed.
    kt_guesses : list of (float, float) or None
        (K', T') start values [-] (the vessel's zigzags).
    norrbin : bool or None
        Norrbin's model: True always, False never, None by the gate (:func:`fit_stretch`).

    Returns
    -------
    row : dict
        Keyed by ``COLUMNS``; columns and units documented in
        ``sql/schema/025_course_keeping_estimates.sql`` (docs/schema.md).
    """
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    day = _trial_date(frame, meta)
    row.update(stretch=index, t_start=stretch.t0, t_end=stretch.t1, duration_s=stretch.t1 - stretch.t0,
               trial_date=day, loading=getattr(meta, "loading", None),
               lpp_m=vessel.lpp_m, changes_source=stretch.source)
    big = [c for c in stretch.changes if abs(c[1]) >= MIN_CHANGE_DEG]
    row["n_course_changes"] = len(big)
    row["max_change_deg"] = max((abs(c[1]) for c in stretch.changes), default=0.0)
    u = _uniform(frame, stretch.t0, stretch.t1)
    row["sample_rate_hz"] = 1.0 / u["dt"]
    spd = u["speed_mps"]
    U = float(np.nanmean(spd)) if np.isfinite(spd).any() else math.nan
    if speed_mps is not None and math.isfinite(speed_mps):
        U = float(speed_mps)
    row["speed_mps"] = finite_or_none(U)
    row["wave_yaw_deg"] = finite_or_none(wave_yaw_rms(u["t"], u["heading_deg"]))
    row["rudder_std_deg"] = float(np.std(u["rudder_deg"]))

    def verdict(code: str, text: str) -> dict:
        row.update(verdict="not_informative", reason=f"{code}: {text}")
        return row

    failed = _a_priori_failure(row, u, U, len(big), stretch.source)
    if failed is not None:
        return verdict(*failed)
    data = cm.StretchData(u["t"], u["heading_deg"], u["rudder_deg"],
                          u["yaw_rate_deg_s"] if u["rate_measured"] else None, u["dt"])
    scale = cm.Scale(vessel.lpp_m, U)
    try:
        f, bic_l, bic_n = fit_stretch(data, scale, kt_guesses, norrbin)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
        return verdict("fit_failed", f"the fit raised {type(exc).__name__}")
    v = f.values
    row.update(model=f.spec.name, n1=f.spec.n1, loglike=f.loglike, bic_linear=bic_l,
               bic_norrbin=finite_or_none(bic_n), bias_std_deg=v["bias_std"], bias_tau_s=v["bias_tau"],
               wave_period_s=v["wave_period"], heading_noise_deg=v["heading_noise"],
               interval_method="profile")
    bound = [n for n in f.at_bound if n in ("K", "T", "delta_r", "alpha")]
    if bound:
        row["evaluations"] = f.evaluations
        return verdict("at_bound", f"{', '.join(bound)} at the bound of the search (not an estimate)")
    if f.cov is None:
        row["evaluations"] = f.evaluations
        return verdict("not_identified", "the likelihood is not curved at its maximum (Hessian not negative definite)")
    iK, iT = _interval(f, "K", data), _interval(f, "T", data)
    row["evaluations"] = f.evaluations
    if iK is None or iT is None:
        return verdict("not_identified", "the profile likelihood does not close inside the search bounds")
    row["hessian_agrees"] = bool(iK[2] and iT[2])
    K, T = v["K"], v["T"]
    rel = max((iK[1] - iK[0]) / 2.0 / K, (iT[1] - iT[0]) / 2.0 / T)
    if not row["hessian_agrees"]:
        return verdict("intervals_disagree", "the profile-likelihood and Hessian intervals of K or T differ by more "
                                             f"than a factor {cm.AGREE_FACTOR:g} (the likelihood is far from quadratic)")
    if rel > MAX_REL_HALF_WIDTH:
        return verdict("wide_interval", f"95 % interval of K or T +-{100 * rel:.0f} %, more than "
                                        f"+-{100 * MAX_REL_HALF_WIDTH:.0f} %")
    idr = f.names.index("delta_r")
    dr_se = math.sqrt(f.cov[idr, idr])
    L = vessel.lpp_m
    row.update(verdict="informative", reason=None, K=K, K_lo=iK[0], K_hi=iK[1], T=T, T_lo=iT[0], T_hi=iT[1],
               delta_r=v["delta_r"], delta_r_lo=v["delta_r"] - cm.Z95 * dr_se,
               delta_r_hi=v["delta_r"] + cm.Z95 * dr_se,
               K_prime=K * L / U, K_prime_lo=iK[0] * L / U, K_prime_hi=iK[1] * L / U,
               T_prime=T * U / L, T_prime_lo=iT[0] * U / L, T_prime_hi=iT[1] * U / L,
               alpha=v["alpha"] if f.spec.norrbin else None)
    return row


def course_keeping_rows(frame: pd.DataFrame, detection, vessel, meta=None, kt_guesses=None,
                        norrbin: bool | None = None) -> list[dict]:
    """``course_keeping_estimates`` rows of one trial: one per stretch of a course-keeping record.

    None for other kinds of record.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame (:func:`stretch_row`).
    detection : Detection
        The record's detection (``kind``, ``segments``).
    vessel : seatrial.vessel.Vessel
        Its ``lpp_m`` [m] scales K', T'.
    meta : TrialMeta or None
        Trial metadata: ``date``, ``loading``.
    kt_guesses : list of (float, float) or None
        (K', T') start values [-] (the vessel's zigzags).
    norrbin : bool or None
        Norrbin's model: True always, False never, None by the gate (:func:`fit_stretch`).

    Returns
    -------
    rows : list of dict
        One per stretch (:func:`stretch_row`; columns and units in
        ``sql/schema/025_course_keeping_estimates.sql``).
    """
    if getattr(detection, "kind", None) != "course_keeping":
        return []
    return [stretch_row(frame, s, vessel, index=i, meta=meta, kt_guesses=kt_guesses, norrbin=norrbin)
            for i, s in enumerate(course_stretches(frame, detection))]
