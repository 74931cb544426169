"""Identify stage: Nomoto K, T, delta_r of a zigzag trial by three methods.

DESIGN.md §5 (K > 0). Rows for the ``kt_estimates`` table, one per method:

1. ``journee_quick``: Journée (1970) §6 eqs. 5-7 on the ideal-manoeuvre
   characteristics, solved as a root problem in K (pipeline.physics.journee).
2. ``exact_match``: K, T, delta_r such that an exact event-driven zigzag with
   the trial's d_a, trigger, rudder rate and measured helmsman delays reproduces
   the measured t_p, y_a and y_g over the same periods (Journée's eqs. 2-4
   without the chart approximations; simulating the delays instead of
   correcting for them removes the error of the ideal-manoeuvre transformation,
   see tests/test_detect.py). Started from method 1.
3. ``output_error``: measured rudder in, heading fitted with the exact
   first-order-hold simulation (pipeline.physics.nomoto). The heading is linear
   in (K, K delta_r, r0, psi0) for a fixed T, so T is found by variable
   projection (a 1-D profile search), then all of K, T, delta_r, r0, psi0 are
   polished with ``scipy.optimize.least_squares`` and an analytic Jacobian
   (central difference in T on the exact, smooth discretisation). Standard
   errors from sigma^2 (J^T J)^-1.

A failure is a row with status 'failed' (or 'not_applicable') and a reason,
never a silent NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, minimize_scalar

from pipeline.physics.journee import event_zigzag, quick_method, zigzag_characteristics
from pipeline.physics.nomoto import simulate_heading
from pipeline.vessel import Vessel

METHODS = ("journee_quick", "exact_match", "output_error")


def _row(method, vessel, K=math.nan, T=math.nan, dr=math.nan, K_se=None, T_se=None, dr_se=None,
         rms=None, n=None, iterations=None, status="ok", reason=None, flags=()):
    L = vessel.lpp_m if vessel is not None else math.nan
    U = vessel.speed_mps if vessel is not None else math.nan
    ok = status == "ok"

    def c(v):
        if v is None:
            return None
        v = float(v)
        return v if math.isfinite(v) else None

    return {
        "method": method, "K": c(K) if ok else None, "T": c(T) if ok else None,
        "delta_r": c(dr) if ok else None,
        "K_prime": c(K * L / U) if ok else None, "T_prime": c(T * U / L) if ok else None,
        "K_se": c(K_se) if ok else None, "T_se": c(T_se) if ok else None,
        "delta_r_se": c(dr_se) if ok else None, "rms_heading_deg": c(rms) if ok else None,
        "n_samples": int(n) if n is not None else None,
        "iterations": int(iterations) if iterations is not None else None,
        "status": status, "reason": reason, "flags": "; ".join(flags) or None,
    }


# --------------------------------------------------------------------------- method 1
def _quick(ch, vessel):
    if ch is None or ch.get("t_p_ideal_s") is None or ch.get("y_a_ideal_deg") is None:
        return _row("journee_quick", vessel, status="not_applicable",
                    reason="no complete zigzag period to take t_p and y_a from"), None
    a = ch["trigger_nominal_deg"] / ch["d_a_deg"]
    q = quick_method(ch["t_p_ideal_s"], ch["y_a_ideal_deg"], ch["d_a_deg"], ch["t_r_s"], a=a)
    if not q.ok:
        return _row("journee_quick", vessel, status="failed", reason=q.reason, iterations=q.iterations), None
    flags = list(q.flags)
    if ch.get("flags"):
        flags.append(ch["flags"])
    # delta_r from the mean course (Journée eq. 4 with C5 from the infinite-rate relation is
    # not in closed form; the quick method assumes d_r << d_a and reports none)
    return _row("journee_quick", vessel, q.K, q.T, None, iterations=q.iterations, flags=flags), q


# --------------------------------------------------------------------------- method 2
def _periods_used(ch):
    used = tuple(int(p) for p in str(ch.get("periods_used") or "").split(",") if p.strip())
    return used or (2, 3)


def _match(ch, q, vessel, periods):
    if ch is None or ch.get("t_p_s") is None or ch.get("y_a_deg") is None:
        return _row("exact_match", vessel, status="not_applicable",
                    reason="no complete zigzag period to take t_p and y_a from")
    start_flags = []
    if q is None:  # start from the infinite-rate inversion instead (crude, but has a root)
        a = ch["trigger_nominal_deg"] / ch["d_a_deg"]
        q = quick_method(ch["t_p_ideal_s"], ch["y_a_ideal_deg"], ch["d_a_deg"], 0.0, a=a)
        start_flags.append("started from the infinite-rate inversion (quick method failed)")
        if not q.ok:
            return _row("exact_match", vessel, status="failed",
                        reason=f"no starting point: quick method and infinite-rate inversion failed ({q.reason})")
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
        except ValueError:
            return np.full(3, 1e3)
        c = zigzag_characteristics(ez, per)
        return (np.array([c["t_p"], c["y_a"], c["y_g"]]) - target) / scale

    # delta_r start from the mean course: y_g ~ -K T dr-ish scaling is model-specific; start at 0
    p0 = np.array([math.log(q.K), math.log(q.T), center])
    try:
        res = least_squares(resid, p0, method="lm", xtol=1e-12, ftol=1e-12, x_scale=[1.0, 1.0, 1.0],
                            diff_step=1e-7, max_nfev=400)
    except Exception as exc:  # noqa: BLE001 (reported, not swallowed)
        return _row("exact_match", vessel, status="failed", reason=f"least_squares: {exc}")
    K, T, dr = math.exp(res.x[0]), math.exp(res.x[1]), res.x[2]
    worst = float(np.max(np.abs(res.fun)))
    if not res.success or worst > 1e-6:
        return _row("exact_match", vessel, status="failed", iterations=calls[0],
                    reason=f"characteristics not matched (max relative residual {worst:.2e}; {res.message})")
    flags = start_flags + ([ch["flags"]] if ch.get("flags") else [])
    return _row("exact_match", vessel, K, T, dr, iterations=calls[0], flags=flags)


# --------------------------------------------------------------------------- method 3
def _uniform(t, *ys):
    """Resample to a uniform grid (median step) when the samples are not equally spaced."""
    dt = np.diff(t)
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) <= 1e-6 * max(h, 1.0):
        return (t, *ys), False
    n = int(math.floor((t[-1] - t[0]) / h)) + 1
    tu = t[0] + h * np.arange(n)
    return (tu, *(np.interp(tu, t, y) for y in ys)), True


def _basis(tau, rudder, T):
    """Columns of psi = K * A0 - (K dr) * A1 + r0 * A2 + psi0 (unit-gain responses) for T [s]."""
    a0, _ = simulate_heading(tau, rudder, 1.0, T)
    e = np.exp(-tau / T)
    a1 = tau - T * (1.0 - e)        # response to a unit constant rudder
    a2 = T * (1.0 - e)              # free response to a unit initial yaw rate
    return a0, a1, a2, e


def _profile(tau, rudder, psi, T):
    a0, a1, a2, _ = _basis(tau, rudder, T)
    A = np.column_stack([a0, -a1, a2, np.ones_like(tau)])
    coef, *_ = np.linalg.lstsq(A, psi, rcond=None)
    r = A @ coef - psi
    return float(r @ r), coef


def output_error_fit(t, rudder_deg, heading_deg, T_start=None, T_bounds=(0.5, 3000.0)):
    """Output-error fit of ``T r' + r = K (delta - delta_r)`` to a heading record.

    Parameters
    ----------
    t : ndarray [s] (uniform), rudder_deg, heading_deg : ndarray [deg]
    T_start : float [s] optional start for T (else a log-spaced profile scan)

    Returns
    -------
    dict with K [1/s], T [s], delta_r [deg], r0 [deg/s], psi0 [deg], their standard errors,
    rms [deg], nfev, success, message.
    """
    tau = t - t[0]
    n = tau.size
    step = max(1, n // 1500)  # decimated profile scan: fast, the polish uses every sample
    # the basis is simulated on the full grid (exact FOH) and only then decimated
    td, yd = tau[::step], heading_deg[::step]

    def prof(logT, full=False):
        T = math.exp(logT)
        a0, a1, a2, _ = _basis(tau, rudder_deg, T)
        A = np.column_stack([a0[::step], -a1[::step], a2[::step], np.ones(td.size)])
        coef, *_ = np.linalg.lstsq(A, yd, rcond=None)
        r = A @ coef - yd
        return float(r @ r)

    lo, hi = math.log(T_bounds[0]), math.log(T_bounds[1])
    vals = []

    def scan():
        grid = np.linspace(lo, hi, 25)
        vals.extend(prof(g) for g in grid)
        j = int(np.argmin(vals[-25:]))
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        return math.exp(minimize_scalar(prof, bounds=(a, b), method="bounded",
                                        options={"xatol": 1e-3}).x)

    def start(T0):
        _, coef = _profile(tau, rudder_deg, heading_deg, T0)
        K0, Kdr0, r00, psi00 = coef
        return np.array([K0, T0, Kdr0 / K0 if K0 != 0 else 0.0, r00, psi00])

    # a good T_start (from exact_match) goes straight to the polish; else the profile scan
    use_start = T_start is not None and T_bounds[0] < T_start < T_bounds[1]
    p0 = start(T_start if use_start else scan())

    def model(p):
        K, T, dr, r0, ps0 = p
        a0, a1, a2, e = _basis(tau, rudder_deg, T)
        return K * a0 - K * dr * a1 + r0 * a2 + ps0, (a0, a1, a2, e)

    def fun(p):
        return model(p)[0] - heading_deg

    def jac(p):
        K, T, dr, r0, _ = p
        _, (a0, a1, a2, e) = model(p)
        hT = 1e-5 * T  # FOH response is smooth in T (exact discretisation): central difference
        ap, _ = simulate_heading(tau, rudder_deg, 1.0, T + hT)
        am, _ = simulate_heading(tau, rudder_deg, 1.0, T - hT)
        da0 = (ap - am) / (2 * hT)
        x = tau / T
        da1 = -1.0 + e * (1.0 + x)
        da2 = 1.0 - e * (1.0 + x)
        return np.column_stack([a0 - dr * a1, K * da0 - K * dr * da1 + r0 * da2, -K * a1, a2,
                                np.ones_like(tau)])

    res = least_squares(fun, p0, jac=jac, method="lm", xtol=1e-10, ftol=1e-12, max_nfev=100,
                        x_scale="jac")
    if use_start and not (res.success and res.x[0] > 0 and res.x[1] > 0):  # fall back to the scan
        res = least_squares(fun, start(scan()), jac=jac, method="lm", xtol=1e-10, ftol=1e-12,
                            max_nfev=100, x_scale="jac")
    K, T, dr, r0, ps0 = res.x
    J = res.jac
    dof = max(n - 5, 1)
    s2 = float(res.fun @ res.fun) / dof
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(5, np.nan)
    return {"K": K, "T": T, "delta_r": dr, "r0": r0, "psi0": ps0, "K_se": se[0], "T_se": se[1],
            "delta_r_se": se[2], "rms": math.sqrt(float(res.fun @ res.fun) / n), "nfev": res.nfev + len(vals),
            "success": bool(res.success) and T > 0 and K > 0, "message": res.message, "n": n}


def _output_error(frame, det, vessel, T_start):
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
        return _row("output_error", vessel, status="failed", reason=f"only {t.size} samples to fit")
    if np.any(np.diff(t) <= 0):
        return _row("output_error", vessel, status="failed", reason="time not strictly increasing")
    (t, psi, d), resampled = _uniform(t, psi, d)
    flags = ["resampled to a uniform grid"] if resampled else []
    try:
        fit = output_error_fit(t, d, psi, T_start=T_start)
    except Exception as exc:  # noqa: BLE001 (reported)
        return _row("output_error", vessel, status="failed", reason=f"{type(exc).__name__}: {exc}")
    if not fit["success"]:
        return _row("output_error", vessel, status="failed", n=fit["n"], iterations=fit["nfev"],
                    reason=f"no convergence or non-physical result (K={fit['K']:.4g}, T={fit['T']:.4g}): "
                           f"{fit['message']}")
    return _row("output_error", vessel, fit["K"], fit["T"], fit["delta_r"], fit["K_se"], fit["T_se"],
                fit["delta_r_se"], fit["rms"], fit["n"], fit["nfev"], flags=flags)


# --------------------------------------------------------------------------- public
def identify_trial(frame: pd.DataFrame, detection, vessel: Vessel | None) -> list[dict]:
    """Three ``kt_estimates`` rows (journee_quick, exact_match, output_error) for a trial.

    Parameters
    ----------
    frame : canonical frame (t [s], heading_deg [deg], rudder_deg [deg])
    detection : pipeline.detect.Detection of the same frame
    vessel : Vessel (L, U for K' = K L/U and T' = T U/L; None leaves them NULL)
    """
    if detection is None or detection.kind != "zigzag" or detection.characteristics is None:
        why = f"not a zigzag record (kind={getattr(detection, 'kind', None)})"
        return [_row(m, vessel, status="not_applicable", reason=why) for m in METHODS]
    ch = detection.characteristics
    rq, q = _quick(ch, vessel)
    rm = _match(ch, q, vessel, detection.periods)
    T_start = rm["T"] or rq["T"]
    ro = _output_error(frame, detection, vessel, T_start)
    return [rq, rm, ro]
