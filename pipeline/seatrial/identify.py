"""Identify stage: Nomoto K, T, delta_r of a zigzag trial by three methods.

docs/conventions.md §5 (K > 0). Rows for the ``kt_estimates`` table, one per method:

1. ``journee_quick``: Journée (1970) §6 eqs. 5-7 on the ideal-manoeuvre
   characteristics, solved as a root problem in K (seatrial.physics.journee).
2. ``exact_match``: K, T, delta_r such that an exact event-driven zigzag with
   the trial's d_a, trigger, rudder rate and measured helmsman delays reproduces
   the measured t_p, y_a and y_g over the same periods (Journée's eqs. 2-4
   without the chart approximations; simulating the delays instead of
   correcting for them removes the error of the ideal-manoeuvre transformation,
   see tests/stages/test_detect.py). Three equations in three unknowns, solved by
   Newton's method (forward-difference Jacobian, Broyden updates) started from
   method 3's K, T, delta_r (about 7 zigzag evaluations); if that fails, from
   method 1 (Newton, then Levenberg-Marquardt).
3. ``output_error``: measured rudder in, heading fitted with the exact
   first-order-hold simulation (the discretisation of seatrial.physics.nomoto).
   The heading is linear in (K, K delta_r, r0, psi0) for a fixed T, so those
   start from least squares at method 1's T (or at the minimum of the 1-D
   profile in T when method 1 failed or its T is out of range), then all of
   K, T, delta_r, r0, psi0 are polished by Levenberg-Marquardt with the
   analytic Jacobian (central difference in T on the exact, smooth
   discretisation). Standard errors from sigma^2 (J^T J)^-1.

   Fit window: from 60 s before the first execute (the straight approach, which
   carries the neutral-rudder-angle information) to the end of the record, with
   delta_r and r0 free. The window does not depend on detected events, and on
   the MARIN KVLCC2 runs it is the best of the choices examined (windows ending
   at the last execute or at the extreme after it; r0 fixed at the measured yaw
   rate; delta_r fixed at the approach rudder): 3 of 4 runs within the data
   README's ranges, none of the choices reaching 4 (docs/journee_accuracy.md).
   The "10" run stays out (K' 2.5 vs 3.0-4.4): its 3 executes do not determine
   a first-order model the ship does not follow.

Order: 1, then 3 (from 1's T), then 2 (from 3's result). Each start only
speeds up the convergence to the same solution (the realistic and noise-free
test sets give the same K, T to 1e-7 as the earlier order 1 -> 2 -> 3).

A failure is a row with status 'failed' (or 'not_applicable') and a reason,
never a silent NaN. Each method runs in its own guard: one method's crash (say a
ZeroDivisionError inside journee_quick) fails that row only, with the coded reason
``failed: <method> raised an internal error ...``; the exception text goes to the
``warnings`` list (the trial's warnings) and the log, never to a stored reason.

Physical range. An estimate whose non-dimensional indices lie outside
``K_PRIME_RANGE`` or ``T_PRIME_ABS_RANGE`` gets status ``implausible`` (values
cleared, the reason names the value and the range), never ``ok``. Published and
measured first-order indices of ships: the Mariner-class cargo ship K = 0.185 1/s,
T = T1 + T2 - T3 = 107.3 s at L = 160.93 m, U = 7.7175 m/s, i.e. K' = 3.9, T' = 5.1
(Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2011, ch. 7;
his MSS toolbox, exNomoto.m and mariner.m), and a course-unstable oil tanker with
T = -153.7 s (same source, exNomoto.m); the MARIN
KVLCC2 free-running zigzags give K' 1.1-4.4, T' 2.2-9.5
(../shared/data/kvlcc2_marin/README.md); the simulated fleets draw K' 1.5-3.0,
T' 1.5-4.0 (seatrial.sim.simulate.HULLS). The bounds (0.05 < K' < 20, 0.05 < |T'| < 50)
are ten times wider than any of these on either side: an estimate beyond them is
an identification of something that is not a ship's yaw response (a course-keeping
log fitted as a zigzag gave K' = 531, T' = 18,800). The same numbers are the
data check sql/checks/kt_prime_plausible.sql (tests/run/test_result_validity.py keeps
the two equal).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, minimize_scalar
from scipy.signal import lfilter

from seatrial.common.rows import finite_or_none
from seatrial.physics.grid import resample, uniform_grid
from seatrial.physics.journee import event_zigzag, quick_method, zigzag_characteristics
from seatrial.physics.nomoto import foh_coefficients
from seatrial.physics.speed import full_scale_kt
from seatrial.vessel import Vessel

__all__ = ["K_PRIME_RANGE", "METHODS", "Scales", "T_PRIME_ABS_RANGE", "approach_speed_of", "identify_trial",
           "implausible_reason", "output_error_fit", "trial_scales"]

METHODS = ("journee_quick", "exact_match", "output_error")
#: physical range of K' = K L/U [-] (module docstring for the sources)
K_PRIME_RANGE = (0.05, 20.0)
#: physical range of |T'| = |T| U/L [-] (negative T': course-unstable ships)
T_PRIME_ABS_RANGE = (0.05, 50.0)

_log = logging.getLogger(__name__)


def implausible_reason(K_prime, T_prime) -> str | None:
    """Why the non-dimensional indices are outside the physical range of ships, or None.

    Parameters
    ----------
    K_prime : float or None
        K' = K L/U [-] (None: not known, not checked).
    T_prime : float or None
        T' = T U/L [-] (None: not known, not checked).

    Returns
    -------
    reason : str or None
        "implausible: ..." naming each value outside ``K_PRIME_RANGE`` or ``T_PRIME_ABS_RANGE``
        and the range; None when both are inside (or unchecked).
    """
    parts = []
    if K_prime is not None:
        if not math.isfinite(K_prime) or not (K_PRIME_RANGE[0] < K_prime < K_PRIME_RANGE[1]):
            parts.append(f"K' = {K_prime:.4g} outside {K_PRIME_RANGE[0]:g} < K' < {K_PRIME_RANGE[1]:g}")
    if T_prime is not None:
        if not math.isfinite(T_prime) or not (T_PRIME_ABS_RANGE[0] < abs(T_prime) < T_PRIME_ABS_RANGE[1]):
            parts.append(f"T' = {T_prime:.4g} outside {T_PRIME_ABS_RANGE[0]:g} < |T'| < {T_PRIME_ABS_RANGE[1]:g}")
    if not parts:
        return None
    return "implausible: " + " and ".join(parts) + " (the physical range of ships; not a ship's yaw response)"


@dataclass(frozen=True)
class Scales:
    """What makes a trial's K, T nondimensional and full scale: L [m] (vessel.toml ``lpp_m``),
    the trial's one speed U [m/s] (its approach speed, seatrial.physics.speed.approach_speed;
    the nominal vessel.toml speed only as the flagged fallback) and lambda = ship / model
    length (``scale_ratio``). ``flag``: the kt_estimates flag of a nominal speed."""

    lpp_m: float
    speed_mps: float
    scale_ratio: float = 1.0
    speed_source: str | None = None
    flag: str | None = None


def trial_scales(vessel: Vessel | None, detection=None, speed_mps: float | None = None) -> Scales:
    """The Scales of a trial.

    U = ``speed_mps`` when given, else the detection's approach speed (``approach_speed_mps``, set
    by the trial worker), else the nominal vessel.toml speed (source 'nominal', flagged). Without a
    vessel L and U are NaN (K', T' left NULL).

    Parameters
    ----------
    vessel : Vessel or None
        L (``lpp_m`` [m]), the nominal speed (``speed_mps`` [m/s]) and ``scale_ratio`` [-].
    detection : Detection or None
        Its ``approach_speed_mps`` [m/s] and ``approach_speed_source``.
    speed_mps : float or None
        U [m/s] overriding the detection's approach speed.

    Returns
    -------
    scales : Scales
        L [m], U [m/s], lambda [-], the speed's source and the nominal-speed flag (fields on the
        ``Scales`` dataclass).
    """
    if vessel is None:
        return Scales(math.nan, math.nan)
    lam = float(getattr(vessel, "scale_ratio", 1.0) or 1.0)
    if speed_mps is not None and math.isfinite(speed_mps) and speed_mps > 0:
        src = "given"
    else:
        speed_mps = getattr(detection, "approach_speed_mps", None)
        src = getattr(detection, "approach_speed_source", None) or "measured"
    if speed_mps is None or not (math.isfinite(speed_mps) and speed_mps > 0):
        speed_mps, src = vessel.speed_mps, "nominal"
    flag = None
    if src == "nominal":
        flag = (f"K', T' with the nominal vessel.toml speed {vessel.speed_mps:.3f} m/s (no measured "
                f"approach speed)")
    return Scales(float(vessel.lpp_m), float(speed_mps), lam, src, flag)


def approach_speed_of(frame: pd.DataFrame, det, vessel: Vessel):
    """The trial's approach speed (seatrial.physics.speed.approach_speed) and the warning of a nominal fallback.

    Over the window of the base course (detect.APPROACH_WINDOW_S before the first execute, at
    least detect.MIN_APPROACH_SAMPLES samples; the whole record without executes). The trial
    worker stores it in the detection (``approach_speed_mps``, ``approach_speed_source``) and the
    ``trials`` row; the model-gap workflow computes it the same way for a detection that has none.
    With a measured speed it also sets the detection's ``speed_p90_mps``,
    ``speed_positions_mps`` [m/s] and ``speed_unit_problem``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame: ``t`` [s], optionally ``speed_mps`` [m/s], ``lat_deg``, ``lon_deg``
        [deg].
    det : Detection or None
        The trial's detection (``characteristics['t_first_execute_s']`` [s],
        ``approach_window_s`` (t0, t1) [s], ``base_course_from``).
    vessel : Vessel
        Its nominal speed (``speed_mps`` [m/s], ``speed_kn`` [kn]) is the fallback.

    Returns
    -------
    speed : seatrial.physics.speed.ApproachSpeed
        ``speed_mps`` [m/s], ``source``, ``n_samples``, ``window_s`` [s], ``reason`` (fields on
        the dataclass).
    warning : str or None
        The warning of a nominal speed, of a speed over the zigzag, or of a speed unit mismatch;
        None when measured and consistent.
    """
    import seatrial.detect as detect
    from seatrial.physics.speed import NOMINAL, approach_speed, speed_from_positions, unit_mismatch

    ch = getattr(det, "characteristics", None) or {}
    t_ex = ch.get("t_first_execute_s")
    t = frame["t"].to_numpy(dtype=float)
    speed = frame["speed_mps"].to_numpy(dtype=float) if "speed_mps" in frame.columns else None
    window = getattr(det, "approach_window_s", None)
    if window is not None and speed is not None:
        window = _speed_window(t, speed, window)
    centre = getattr(det, "base_course_from", None) == "centre"
    res = approach_speed(t, speed, math.nan if centre or t_ex is None else float(t_ex), vessel.speed_mps,
                         window_s=detect.APPROACH_WINDOW_S, min_samples=detect.MIN_APPROACH_SAMPLES,
                         window=tuple(window) if window is not None else None)
    warning = None
    if res.source == NOMINAL:
        warning = (f"approach speed not measured: {res.reason}; K', T' use the nominal vessel.toml "
                   f"speed_kn = {vessel.speed_kn:g} kn ({vessel.speed_mps:.3f} m/s), "
                   f"approach_speed_source = 'nominal'")
    else:
        if centre:
            warning = (f"no steady approach (the record starts in the middle of the zigzag): the speed of K', T' "
                       f"is the mean measured speed over the zigzag, {res.speed_mps:.3g} m/s")
        pos = math.nan
        if "lat_deg" in frame.columns and "lon_deg" in frame.columns and res.window_s is not None:
            lo, hi = res.window_s
            if hi - lo < 10.0:  # a short approach: positions over at least 10 s about it
                lo, hi = lo - 5.0, hi + 5.0
            pos = speed_from_positions(t, frame["lat_deg"].to_numpy(dtype=float),
                                       frame["lon_deg"].to_numpy(dtype=float), lo, hi)
        fin = speed[np.isfinite(speed)] if speed is not None else np.array([])
        typical = float(np.percentile(fin, 90)) if fin.size else None
        unit = unit_mismatch(res.speed_mps, vessel.speed_mps, pos if math.isfinite(pos) else None,
                             typical_mps=typical)
        if det is not None:
            det.speed_p90_mps = typical
            det.speed_positions_mps = pos if math.isfinite(pos) else None
            det.speed_unit_problem = unit
        if unit:
            warning = "; ".join(w for w in (warning, f"speed unit: {unit}; K', T' are not ok") if w)
    return res, warning


def _speed_window(t, speed, window, fraction: float | None = None, at_s: float = 1.0):
    """The base course's window (t0, t1) [s] cut to its samples whose speed lies within
    ``fraction`` (segment.SPEED_STEADY_FRACTION) of the speed at its end (the mean over the last
    ``at_s`` [s]): the speed at the first execute for a model still accelerating, the whole window
    for a steady approach (docs/conventions.md §5 "Speed")."""
    from seatrial.segment import SPEED_STEADY_FRACTION

    fraction = SPEED_STEADY_FRACTION if fraction is None else fraction
    lo, hi = float(window[0]), float(window[1])
    sel = (t >= lo) & (t <= hi) & np.isfinite(speed)
    if np.count_nonzero(sel) < 3:
        return (lo, hi)
    tt, ss = t[sel], speed[sel]
    end = ss[tt >= hi - at_s]
    u_end = float(np.mean(end)) if end.size else float(ss[-1])
    if not u_end > 0:
        return (lo, hi)
    off = np.nonzero(np.abs(ss - u_end) > fraction * u_end)[0]
    if off.size == 0:
        return (lo, hi)
    return (float(tt[min(off[-1] + 1, tt.size - 1)]), hi)


def _row(method, sc: Scales, K=math.nan, T=math.nan, dr=math.nan, K_se=None, T_se=None, dr_se=None,
         rms=None, n=None, iterations=None, status="ok", reason=None, flags=()):
    """One kt_estimates row; K' = K L/U, T' = T U/L with the trial's one speed ``sc.speed_mps``
    (stored as ``speed_mps``), K, T at full scale by Froude scaling (physics.speed.full_scale_kt)."""
    L, U = sc.lpp_m, sc.speed_mps
    ok = status == "ok"

    c = finite_or_none

    if ok:
        for name, v in (("K", K), ("T", T)):
            if v is None or not math.isfinite(float(v)):
                status, ok = "failed", False
                reason = f"failed: {method} gave a non-finite {name} ({v})"
                break
    if ok:
        kp = float(K) * L / U if math.isfinite(L) and math.isfinite(U) else None
        tp = float(T) * U / L if math.isfinite(L) and math.isfinite(U) else None
        why = implausible_reason(kp, tp)
        if why:
            status, ok, reason = "implausible", False, why
    Kf, Tf = full_scale_kt(float(K), float(T), sc.scale_ratio) if ok else (None, None)
    flags = list(flags) + ([sc.flag] if sc.flag and ok else [])
    return {
        "method": method, "K": c(K) if ok else None, "T": c(T) if ok else None,
        "delta_r": c(dr) if ok else None,
        "K_prime": c(K * L / U) if ok else None, "T_prime": c(T * U / L) if ok else None,
        "K_se": c(K_se) if ok else None, "T_se": c(T_se) if ok else None,
        "delta_r_se": c(dr_se) if ok else None, "rms_heading_deg": c(rms) if ok else None,
        "n_samples": int(n) if n is not None else None,
        "iterations": int(iterations) if iterations is not None else None,
        "status": status, "reason": reason, "flags": "; ".join(flags) or None,
        "speed_mps": c(U), "K_full_scale": c(Kf), "T_full_scale": c(Tf),
    }


# --------------------------------------------------------------------------- method 1
def _quick(ch, sc):
    if ch is None or ch.get("t_p_ideal_s") is None or ch.get("y_a_ideal_deg") is None:
        return _row("journee_quick", sc, status="not_applicable",
                    reason="no complete zigzag period to take t_p and y_a from"), None
    a = ch["trigger_nominal_deg"] / ch["d_a_deg"]
    q = quick_method(ch["t_p_ideal_s"], ch["y_a_ideal_deg"], ch["d_a_deg"], ch["t_r_s"], a=a)
    if not q.ok:
        return _row("journee_quick", sc, status="failed", reason=q.reason, iterations=q.iterations), None
    flags = list(q.flags)
    if ch.get("flags"):
        flags.append(ch["flags"])
    # delta_r from the mean course (Journée eq. 4 with C5 from the infinite-rate relation is
    # not in closed form; the quick method assumes d_r << d_a and reports none)
    return _row("journee_quick", sc, q.K, q.T, None, iterations=q.iterations, flags=flags), q


# --------------------------------------------------------------------------- method 2
def _periods_used(ch):
    used = tuple(int(p) for p in str(ch.get("periods_used") or "").split(",") if p.strip())
    return used or (2, 3)


def _newton_broyden(resid, p0, ftol=1e-11, max_eval=40, h=1e-7):
    """Square system resid(p) = 0 by Newton's method: forward-difference Jacobian at the
    start, Broyden rank-1 updates after each step, a fresh Jacobian and step halving when
    a step does not reduce |resid|. The characteristics are exact (closed-form event
    solution to 1e-12 s), so differences with h = 1e-7 are accurate to ~1e-7.

    Returns (p, residual, n_evaluations, converged)."""
    n_eval = [0]

    def F(p):
        n_eval[0] += 1
        return resid(p)

    def jacobian(p, f):
        return np.column_stack([(F(p + h * e) - f) / h for e in np.eye(p.size)])

    p = np.asarray(p0, dtype=float)
    f = F(p)
    J = jacobian(p, f)
    fresh = True
    while n_eval[0] < max_eval:
        if np.max(np.abs(f)) <= ftol:
            return p, f, n_eval[0], True
        try:
            dp = np.linalg.solve(J, -f)
        except np.linalg.LinAlgError:
            return p, f, n_eval[0], False
        lam = 1.0
        while True:
            fn = F(p + lam * dp)
            if np.linalg.norm(fn) < np.linalg.norm(f) or n_eval[0] >= max_eval:
                break
            if not fresh:  # a stale Broyden Jacobian: refresh before shortening the step
                break
            lam *= 0.5
            if lam < 1e-3:
                return p, f, n_eval[0], False
        if np.linalg.norm(fn) >= np.linalg.norm(f):
            J, fresh = jacobian(p, f), True
            continue
        s = lam * dp
        J = J + np.outer(fn - f - J @ s, s) / float(s @ s)
        p, f, fresh = p + s, fn, False
    return p, f, n_eval[0], bool(np.max(np.abs(f)) <= ftol)


def _match(ch, q, sc, periods, start=None, warn=None):
    """Method 2. ``start``: (K, T, delta_r) to start from (output_error's, when it
    converged: within a few 0.1 % of the solution on a first-order ship); else the
    quick method's K, T (or the infinite-rate inversion when it failed) and delta_r at
    the rudder centre."""
    if ch is None or ch.get("t_p_s") is None or ch.get("y_a_deg") is None:
        return _row("exact_match", sc, status="not_applicable",
                    reason="no complete zigzag period to take t_p and y_a from")
    start_flags = []
    per = _periods_used(ch)
    n_exec = 2 * max(per) + 1
    da, trig, rate = ch["d_a_deg"], ch["trigger_nominal_deg"], ch["rudder_rate_deg_s"]
    center, side = ch["rudder_center_deg"] or 0.0, ch["first_side"]
    # the measured helmsman delays are simulated too (exact), so the raw characteristics are
    # matched and the approximate ideal-manoeuvre corrections are not needed
    delays = [0.0] + [max(r["delay_s"] or 0.0, 0.0) for r in periods[1:]]
    delays += [0.0] * max(0, n_exec - len(delays))
    target = np.array([ch["t_p_s"], ch["y_a_deg"], ch["y_g_deg"]])
    scale = np.array([target[0], da, da])
    calls = [0]

    def resid(p):
        calls[0] += 1
        K, T, dr = math.exp(p[0]), math.exp(p[1]), p[2]
        try:
            ez = event_zigzag(K, T, dr, da, trig, rate, n_executes=n_exec, first_side=side,
                              rudder_center_deg=center, delays_s=delays)
        except (ValueError, OverflowError):
            return np.full(3, 1e3)
        c = zigzag_characteristics(ez, per)
        return (np.array([c["t_p"], c["y_a"], c["y_g"]]) - target) / scale

    def quick_start():
        nonlocal q
        if q is None:  # start from the infinite-rate inversion instead (crude, but has a root)
            a = ch["trigger_nominal_deg"] / ch["d_a_deg"]
            # the ideal values are NULL where a reversal came before the trigger (no crossing, no
            # delay): the measured ones are a start as good
            tp = ch["t_p_ideal_s"] if ch.get("t_p_ideal_s") is not None else ch["t_p_s"]
            ya = ch["y_a_ideal_deg"] if ch.get("y_a_ideal_deg") is not None else ch["y_a_deg"]
            q = quick_method(tp, ya, ch["d_a_deg"], 0.0, a=a)
            start_flags.append("started from the infinite-rate inversion (quick method failed)")
            if not q.ok:
                return None
        return np.array([math.log(q.K), math.log(q.T), center])

    res = None
    if start is not None and all(v is not None and math.isfinite(v) for v in start) \
            and start[0] > 0 and start[1] > 0:
        p, f, _, ok = _newton_broyden(resid, np.array([math.log(start[0]), math.log(start[1]), start[2]]))
        if ok:
            res = (p, f, True, "Newton from output_error")
    if res is None:  # from the quick method: Newton, then Levenberg-Marquardt (slower, wider basin)
        p0 = quick_start()
        if p0 is None:
            return _row("exact_match", sc, status="failed", iterations=calls[0],
                        reason=f"no starting point: quick method and infinite-rate inversion failed ({q.reason})")
        p, f, _, ok = _newton_broyden(resid, p0)
        if ok:
            res = (p, f, True, "Newton from the quick method")
        else:
            try:
                lm = least_squares(resid, p0, method="lm", xtol=1e-12, ftol=1e-12, diff_step=1e-7,
                                   max_nfev=400)
            except Exception as exc:  # noqa: BLE001 (reported, not swallowed)
                _note(warn, "exact_match", "least_squares", exc)
                return _row("exact_match", sc, status="failed",
                            reason="failed: exact_match did not converge (Levenberg-Marquardt raised an "
                                   "error; detail in the trial warnings)")
            res = (lm.x, lm.fun, lm.success, lm.message)
    p, f, success, message = res
    K, T, dr = math.exp(p[0]), math.exp(p[1]), p[2]
    worst = float(np.max(np.abs(f)))
    if not success or worst > 1e-6:
        return _row("exact_match", sc, status="failed", iterations=calls[0],
                    reason=f"characteristics not matched (max relative residual {worst:.2e}; {message})")
    flags = start_flags + ([ch["flags"]] if ch.get("flags") else [])
    return _row("exact_match", sc, K, T, dr, iterations=calls[0], flags=flags)


# --------------------------------------------------------------------------- method 3
def _uniform(t, *ys):
    """Resample to a uniform grid (median step) when the samples are not equally spaced."""
    dt = np.diff(t)
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) <= 1e-6 * max(h, 1.0):
        return (t, *ys), False
    tu = uniform_grid(t[0], t[-1], h)
    return (tu, *(resample(tu, t, y) for y in ys)), True


class _UnitResponses:
    """Unit-gain responses of ``T r' + r = u`` to the sampled rudder, exact FOH (as
    seatrial.physics.nomoto.simulate_heading with K = 1, r0 = 0, psi0 = 0), with the
    T-independent part computed once.

    nomoto's heading step is psi[k+1] = psi[k] + h (u[k] + u[k+1]) / 2 - T (r[k+1] - r[k]),
    so the unit heading response is ``a0 = C - T r(T)`` with C the trapezoidal integral of
    the rudder: per trial value of T only the rate r(T) is filtered (one lfilter call)."""

    def __init__(self, tau, rudder):
        self.tau = tau
        self.u = np.asarray(rudder, dtype=float)
        self.h = float(tau[1] - tau[0])
        self.C = np.concatenate([[0.0], np.cumsum(0.5 * self.h * (self.u[1:] + self.u[:-1]))])
        self._cache = {}
        self._basis_T, self._basis = None, None

    def rate(self, T):
        """Unit-gain yaw-rate response r(T) [per deg of rudder], r[0] = 0."""
        r = self._cache.get(T)
        if r is None:
            a, b0, b1 = foh_coefficients(self.h, 1.0, T)
            w, _ = lfilter([0.0, a * b1 + b0], [1.0, -a], self.u, zi=[-b1 * self.u[0]])
            r = w + b1 * self.u
            if len(self._cache) > 4:
                self._cache.clear()
            self._cache[T] = r
        return r

    def basis(self, T):
        """Columns of psi = K a0 - (K dr) a1 + r0 a2 + psi0 for T [s]: a0 (unit rudder
        response), a1 (response to a unit constant rudder), a2 (free response to a unit
        initial yaw rate), and e = exp(-tau/T)."""
        if self._basis_T == T:
            return self._basis
        r = self.rate(T)
        a0 = self.C - T * r
        e = np.exp(-self.tau / T)
        a2 = T * (1.0 - e)
        self._basis_T, self._basis = T, (a0, self.tau - a2, a2, e)
        return self._basis

    def da0_dT(self, T):
        """d a0 / d T of the discrete (exact FOH) response: -r - T dr/dT, dr/dT by a central
        difference (the discretisation is smooth in T; relative error ~1e-10)."""
        hT = 1e-5 * T
        drdT = (self.rate(T + hT) - self.rate(T - hT)) / (2.0 * hT)
        return -self.rate(T) - T * drdT


def _linear_part(resp, psi, T, step=1):
    """Variable projection: for fixed T the heading is linear in (K, K dr, r0, psi0);
    least-squares coefficients and residual sum of squares (on every ``step``-th sample)."""
    a0, a1, a2, _ = resp.basis(T)
    A = np.column_stack([a0[::step], -a1[::step], a2[::step], np.ones(a0[::step].size)])
    y = psi[::step]
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = A @ coef - y
    return float(r @ r), coef


def _lm(resid_jac, resid, p0, xtol=1e-7, ftol=1e-14, max_iter=100):
    """Levenberg-Marquardt on a few parameters (Marquardt's diagonal scaling, normal
    equations of the column-scaled Jacobian, which are well conditioned here: 5 columns).

    Converged when an accepted step is below ``xtol`` relative in every parameter: the
    Gauss-Newton iteration on this nearly linear, small-residual problem converges
    about quadratically, so the error left is well below xtol (1e-7), far below the
    1e-3 accuracy the trials need.

    ``resid_jac(p) -> (f, J)``, ``resid(p) -> f or None`` (None: p not admissible).
    Returns (p, f, J, n_iterations, n_evaluations, converged, message)."""
    p = np.asarray(p0, dtype=float)
    f, J = resid_jac(p)
    cost = float(f @ f)
    lam = 1e-4
    nev = 1
    for it in range(1, max_iter + 1):
        g = J.T @ f
        H = J.T @ J
        d = np.sqrt(np.maximum(np.diag(H), 1e-300))
        Hs = H / np.outer(d, d)
        gs = g / d
        while True:
            try:
                step = -np.linalg.solve(Hs + lam * np.eye(p.size), gs) / d
            except np.linalg.LinAlgError:
                step = None
            if step is not None and np.all(np.abs(step) <= xtol * (np.abs(p) + xtol)):
                # at the minimum already (a step this small can only change the cost by
                # round-off, which must not be taken for a failed step)
                return p, f, J, it, nev, True, "converged (step)"
            pn = p + step if step is not None else None
            fn = resid(pn) if pn is not None else None
            nev += 1
            if fn is not None:
                cn = float(fn @ fn)
                if cn <= cost:
                    break
            lam *= 10.0
            if lam > 1e12:
                return p, f, J, it, nev, False, "no decrease of the sum of squares"
        small_step = np.all(np.abs(step) <= xtol * (np.abs(p) + xtol))
        small_gain = cost - cn <= ftol * cost
        p, cost = pn, cn
        lam = max(lam * 0.1, 1e-12)
        f, J = resid_jac(p)
        nev += 1
        if small_step or small_gain:
            return p, f, J, it, nev, True, "converged (" + ("step" if small_step else "cost") + ")"
    return p, f, J, max_iter, nev, False, f"no convergence in {max_iter} iterations"


def output_error_fit(t, rudder_deg, heading_deg, T_start=None, T_bounds=(0.5, 3000.0)):
    """Output-error fit of ``T r' + r = K (delta - delta_r)`` to a heading record.

    Parameters
    ----------
    t : ndarray
        Sample times [s], uniform.
    rudder_deg : ndarray
        Rudder angle [deg].
    heading_deg : ndarray
        Heading [deg].
    T_start : float or None
        Optional start for T [s] (else a profile search over ``T_bounds``).
    T_bounds : tuple of float
        (lowest, highest) T of the profile search [s].

    Returns
    -------
    fit : dict
        K [1/s], T [s], delta_r [deg], r0 [deg/s], psi0 [deg], their standard errors, rms [deg],
        nfev, success, message.

    Notes
    -----
    Model psi = K a0(T) - K dr a1(T) + r0 a2(T) + psi0 with the exact FOH unit responses
    (:class:`_UnitResponses`). The start: for the given T (or the profile minimum:
    a 25-point log scan then a bounded 1-D search on ~1500 samples; the responses are
    simulated at the full rate and only then decimated) the four linear parameters by
    least squares. Then all five by Levenberg-Marquardt with the analytic Jacobian
    (:func:`_lm`) at the full rate; standard errors from sigma^2 (J^T J)^-1.
    """
    tau = t - t[0]
    n = tau.size
    psi = np.asarray(heading_deg, dtype=float)
    resp = _UnitResponses(tau, rudder_deg)
    step = max(1, n // 1500)  # decimated profile search: the polish uses every sample
    lo, hi = math.log(T_bounds[0]), math.log(T_bounds[1])
    n_prof = [0]

    def prof(logT):
        n_prof[0] += 1
        return _linear_part(resp, psi, math.exp(logT), step)[0]

    def scan():
        grid = np.linspace(lo, hi, 25)
        vals = [prof(g) for g in grid]
        j = int(np.argmin(vals))
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        return math.exp(minimize_scalar(prof, bounds=(a, b), method="bounded",
                                        options={"xatol": 1e-3}).x)

    def start(T0):
        _, (K0, Kdr0, r00, psi00) = _linear_part(resp, psi, T0, step)
        return np.array([K0, T0, Kdr0 / K0 if K0 != 0 else 0.0, r00, psi00])

    def resid(p):
        K, T, dr, r0, ps0 = p
        if not (T_bounds[0] * 1e-3 < T < T_bounds[1] * 1e3):
            return None
        a0, a1, a2, _ = resp.basis(T)
        return K * a0 - K * dr * a1 + r0 * a2 + ps0 - psi

    def resid_jac(p):
        K, T, dr, r0, _ = p
        a0, a1, a2, e = resp.basis(T)
        f = K * a0 - K * dr * a1 + r0 * a2 + p[4] - psi
        x = tau / T
        da2 = 1.0 - e * (1.0 + x)          # d a2 / dT; d a1 / dT = -d a2 / dT
        J = np.column_stack([a0 - dr * a1, K * resp.da0_dT(T) + (K * dr + r0) * da2, -K * a1, a2,
                             np.ones(n)])
        return f, J

    def fit(p0):
        return _lm(resid_jac, resid, p0)

    # a good T_start (from the quick method) goes straight to the polish; else the profile search
    use_start = T_start is not None and T_bounds[0] < T_start < T_bounds[1]
    pfit, f, J, nit, nev, conv, msg = fit(start(T_start if use_start else scan()))
    if use_start and not (conv and pfit[0] > 0 and pfit[1] > 0):  # fall back to the search
        pfit, f, J, nit, nev2, conv, msg = fit(start(scan()))
        nev += nev2
    K, T, dr, r0, ps0 = pfit
    dof = max(n - 5, 1)
    sse = float(f @ f)
    s2 = sse / dof
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(5, np.nan)
    return {"K": K, "T": T, "delta_r": dr, "r0": r0, "psi0": ps0, "K_se": se[0], "T_se": se[1],
            "delta_r_se": se[2], "rms": math.sqrt(sse / n), "nfev": nev + n_prof[0],
            "success": bool(conv) and T > 0 and K > 0, "message": msg, "n": n}


def _output_error(frame, det, sc, T_start, warn=None):
    ch = det.characteristics or {}
    t = frame["t"].to_numpy(dtype=float)
    psi = frame["heading_deg"].to_numpy(dtype=float)
    d = frame["rudder_deg"].to_numpy(dtype=float)
    ok = np.isfinite(t) & np.isfinite(psi) & np.isfinite(d)
    t, psi, d = t[ok], psi[ok], d[ok]
    t_ex = ch.get("t_first_execute_s")
    lo = max(t[0], (t_ex - 60.0) if t_ex is not None else t[0])
    sel = t >= lo
    t, psi, d = t[sel], psi[sel], d[sel]
    if t.size < 20:
        return _row("output_error", sc, status="failed", reason=f"only {t.size} samples to fit")
    if np.any(np.diff(t) <= 0):
        return _row("output_error", sc, status="failed", reason="time not strictly increasing")
    (t, psi, d), resampled = _uniform(t, psi, d)
    flags = ["resampled to a uniform grid"] if resampled else []
    try:
        fit = output_error_fit(t, d, psi, T_start=T_start)
    except Exception as exc:  # noqa: BLE001 (reported)
        _note(warn, "output_error", "output_error_fit", exc)
        return _row("output_error", sc, status="failed",
                    reason="failed: output_error did not converge (the fit raised an error; detail in the "
                           "trial warnings)")
    if not fit["success"]:
        return _row("output_error", sc, status="failed", n=fit["n"], iterations=fit["nfev"],
                    reason=f"no convergence or non-physical result (K={fit['K']:.4g}, T={fit['T']:.4g}): "
                           f"{fit['message']}")
    return _row("output_error", sc, fit["K"], fit["T"], fit["delta_r"], fit["K_se"], fit["T_se"],
                fit["delta_r_se"], fit["rms"], fit["n"], fit["nfev"], flags=flags)


# --------------------------------------------------------------------------- guards
def _note(warn, method, where, exc) -> None:
    """Exception detail of a failed method: to the trial's warnings and the log (never a reason)."""
    msg = f"identify {method}: {where} raised {type(exc).__name__}: {exc}"
    _log.warning(msg)
    if warn is not None:
        warn.append(msg)


def _guarded(method, sc, sink, fn, *args, **kwargs):
    """``fn(*args)`` (a row, or (row, extra)); a crash becomes a failed row with a coded reason."""
    try:
        return fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 (one method's crash must not fail the others)
        _note(sink, method, fn.__name__.lstrip("_"), exc)
        return _row(method, sc, status="failed",
                    reason=f"failed: {method} raised an internal error (detail in the trial warnings)")


# --------------------------------------------------------------------------- public
def identify_trial(frame: pd.DataFrame, detection, vessel: Vessel | None,
                   warnings: list[str] | None = None, speed_mps: float | None = None) -> list[dict]:
    """Three ``kt_estimates`` rows (journee_quick, exact_match, output_error) for a trial.

    Every method runs in its own guard (module docstring); an estimate outside the
    physical range has status ``implausible``. Every row carries the speed U it used
    (``speed_mps``) and K, T at full scale (``K_full_scale`` = K/sqrt(lambda),
    ``T_full_scale`` = T sqrt(lambda); docs/conventions.md §5).

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg].
    detection : seatrial.detect.Detection
        Detection of the same frame (its ``approach_speed_mps`` [m/s] is the trial's one speed U).
    vessel : Vessel or None
        L for K' = K L/U and T' = T U/L, ``scale_ratio`` for the full-scale K, T; None leaves
        them NULL.
    warnings : list of str or None
        The exception detail of a crashed method is appended to it (also logged).
    speed_mps : float or None
        U [m/s] overriding the detection's approach speed (:func:`trial_scales`).

    Returns
    -------
    rows : list of dict
        The three rows in the order journee_quick, exact_match, output_error; columns and units
        documented in ``sql/schema/022_kt_estimates.sql`` (docs/schema.md).
    """
    sc = trial_scales(vessel, detection, speed_mps)
    if detection is None or detection.kind != "zigzag" or detection.characteristics is None:
        why = f"not a zigzag record (kind={getattr(detection, 'kind', None)})"
        return [_row(m, sc, status="not_applicable", reason=why) for m in METHODS]
    ch = detection.characteristics
    out = _guarded("journee_quick", sc, warnings, _quick, ch, sc)
    rq, q = out if isinstance(out, tuple) else (out, None)
    if rq["status"] != "ok":
        q = None  # a failed or implausible quick result is no starting point
    ro = _guarded("output_error", sc, warnings, _output_error, frame, detection, sc, rq["T"],
                  warn=warnings)
    start = (ro["K"], ro["T"], ro["delta_r"]) if ro["status"] == "ok" else None
    rm = _guarded("exact_match", sc, warnings, _match, ch, q, sc, detection.periods, start,
                  warn=warnings)
    return [rq, rm, ro]
