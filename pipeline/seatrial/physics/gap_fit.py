"""Numerical core of the model-gap fit (seatrial.gaps, docs/conventions.md §6).

Pure numpy/scipy, no rows or narrative. The problem (per-trial fit data :class:`Trial`,
model specs :class:`Spec`, the variable-projection output-error :class:`Problem`) is
:mod:`seatrial.physics.gap_model`; this module holds the search bounds
(:func:`search_bounds`) and the fit itself
(:func:`fit_model`, coarse grid then polish; :func:`base_start`, :func:`start_for`,
:func:`_wave_period_scan`), the whitening used for BIC selection (:func:`_tau_int`,
:func:`noise_q`, :func:`whiten`) and the evaluation of a fitted model on a trial
it was not fitted on (:func:`evaluate`). Units: time [s], heading and rudder
[deg], yaw rate [deg/s], K [1/s], T [s].

The stage (trial preparation, selection loop, ``model_gaps`` rows, narrative) is
:mod:`seatrial.gaps`.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from seatrial.physics import effects as fx
from seatrial.physics.gap_model import (
    Fit,
    Problem,
    Spec,
    Trial,
    trial_row,
)

__all__ = ["ALPHA_R2_BOUNDS", "AT_BOUND_REL", "COARSE_MAX_S", "K_PRIME_BOUNDS", "MIN_RSS_REDUCTION", "POLISH_NFEV",
           "PROFILE_CRIT", "PROFILE_NFEV", "PROFILE_REFITS", "T_PRIME_BOUNDS", "base_start", "evaluate", "fit_model",
           "mean_half_cycle", "noise_q", "profile_interval", "search_bounds", "start_for", "whiten"]

# least_squares' ``workers`` map (scipy >= 1.16; pyproject allows 1.13): without it every
# forward-difference copy is simulated (the same Jacobian to round-off, see Problem.fd_map)
_LSQ_WORKERS = "workers" in inspect.signature(least_squares).parameters

MIN_RSS_REDUCTION = 0.05  # below this a "significant" step is fitting quantisation structure (measured)
COARSE_MAX_S = 4.0  # largest cell [s] of the coarse grid the integrator cores (Norrbin, speed loss) are fitted on (at most T/15)
POLISH_NFEV = 3  # evaluations on the common grid after a coarse-grid fit
# Bounds of the search (docs/model_gaps.md "Bounds"): nondimensional, K' = K L/U, T' = T U/L,
# alpha r_max^2 (cubic over linear damping at the largest measured yaw rate).
K_PRIME_BOUNDS = (0.01, 100.0)
T_PRIME_BOUNDS = (0.02, 200.0)
ALPHA_R2_BOUNDS = (-0.3, 50.0)
AT_BOUND_REL = 1e-3  # a parameter within this fraction of a bound (or of its scale) is "at the bound"


def search_bounds(names: list[str], scale: dict, h: float,
            unstable: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper bounds and scales of the search (docs/model_gaps.md "Bounds").

    K and T from nondimensional ranges (K_PRIME_BOUNDS, T_PRIME_BOUNDS with
    ``scale["L_over_U"]`` [s]); Norrbin's alpha from ALPHA_R2_BOUNDS over r_max^2.

    Parameters
    ----------
    names : list of str
        The parameters searched (:meth:`Spec.theta_names`, units in their names).
    scale : dict
        The vessel's scales (seatrial.gaps.search): ``K`` [1/s], ``T`` [s], ``rmax`` [deg/s],
        ``L_over_U`` [s], optional ``wind_q_rms`` [-].
    h : float
        Step of the common fit grid [s].
    unstable : bool
        Course instability: alpha >= 0, only the cubic holds the yaw rate.

    Returns
    -------
    lo : ndarray
        Lower bounds, in ``names`` order [unit of each parameter].
    hi : ndarray
        Upper bounds [unit of each parameter].
    sc : ndarray
        Scales of the search [unit of each parameter].
    """
    lo, hi, sc = [], [], []
    rmax = scale["rmax"]
    lu = float(scale.get("L_over_U", 15.0))
    for nm in names:
        if nm == "K":
            b = (K_PRIME_BOUNDS[0] / lu, K_PRIME_BOUNDS[1] / lu, scale["K"])
        elif nm == "T":
            b = (T_PRIME_BOUNDS[0] * lu, T_PRIME_BOUNDS[1] * lu, scale["T"])
        elif nm == "alpha_s2_deg2":
            b = ((0.0 if unstable else ALPHA_R2_BOUNDS[0]) / rmax ** 2, ALPHA_R2_BOUNDS[1] / rmax ** 2,
                 1.0 / rmax ** 2)
        elif nm == "T2_s":
            b = (1e-3, 5.0 * scale["T"], 0.1 * scale["T"])
        elif nm == "T3_s":
            b = (0.0, 5.0 * scale["T"], 0.1 * scale["T"])
        elif nm == "period_s":
            b = (max(2.5 * h, 2.0), fx.EFFECTS["wave_yaw"].params[0].upper, 1.0)
        elif nm == "wind_gain_deg":  # G of delta_w = G q: scale 1 deg of rudder at the RMS wind load
            q = max(float(scale.get("wind_q_rms", 1.0)), 1e-9)
            b = (-90.0 / q, 90.0 / q, 1.0 / q)
        elif nm.startswith("r0_"):
            b = (-5.0, 5.0, max(0.01, 0.05 * rmax))
        else:
            p = next(q for e in fx.EFFECTS.values() for q in e.params if q.name == nm)
            b = (p.lower, p.upper, max(abs(p.x0), 0.1))
        lo.append(b[0]); hi.append(b[1]); sc.append(b[2])
    return np.asarray(lo), np.asarray(hi), np.asarray(sc)


def _tau_int(e: np.ndarray) -> float:
    """Integrated autocorrelation time [samples] of a residual (Geyer's initial positive sequence).

    n / tau is the effective number of independent samples. A lag-1 estimate
    (1 + rho)/(1 - rho) misses slow structure (timing jitter of interpolated NMEA
    times, rudder-corner errors): with it, spurious drifts passed a -10 BIC (measured).
    """
    n = e.size
    if n < 8 or not np.any(e):
        return 1.0
    x = e - e.mean()
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    lmax = min(n // 4, 400)
    s = 0.0
    for k in range(0, lmax - 1, 2):
        g = ac[k] + ac[k + 1]
        if g <= 0:
            break
        s += g
    return float(max(1.0, 2.0 * s - 1.0))


def noise_q(resid: list[np.ndarray], h: float) -> float:
    """Random-walk to white variance ratio q of the residual (local-level noise model).

    The logged rudder carries indicator noise (0.05 deg); the model integrates it
    through K into a heading random walk (step K h sigma_rudder), so even the true
    model leaves a slowly wandering residual. Pooled variogram over the trials:
    ``V(L) = <(e[k+L] - e[k])^2>/2 = s_v^2 + L s_w^2 / 2`` for lags up to 120 s.

    Parameters
    ----------
    resid : list of ndarray
        Heading residual per trial on the fit grid [deg].
    h : float
        Step of the common fit grid [s].

    Returns
    -------
    float
        The ratio q = s_w^2 / s_v^2 [-].
    """
    lags = np.arange(1, max(2, int(120.0 / h)))
    V = np.zeros(lags.size)
    for j, L in enumerate(lags):
        num, cnt = 0.0, 0
        for e in resid:
            if e.size > 4 * L:
                d = e[L:] - e[:-L]
                num += float(d @ d); cnt += d.size
        V[j] = 0.5 * num / cnt if cnt else np.nan
    ok = np.isfinite(V)
    if ok.sum() < 3:
        return 0.0
    b, a = np.polyfit(lags[ok], V[ok], 1)
    if a <= 0:
        return 1.0
    return float(np.clip(2.0 * b / a, 0.0, 1.0))


def whiten(resid: list[np.ndarray], q: float) -> tuple[float, float]:
    """Innovations of the steady-state Kalman filter of the local-level model with ratio q.

    q = 0 leaves the residual as it is.

    Parameters
    ----------
    resid : list of ndarray
        Heading residual per trial on the fit grid [deg].
    q : float
        Random-walk to white variance ratio (:func:`noise_q`) [-].

    Returns
    -------
    rss : float
        Sum of squared innovations [deg^2].
    n_eff : float
        Effective sample size from their lag-1 autocorrelation [-].
    """
    P = 0.5 * (q + math.sqrt(q * q + 4.0 * q))
    g = P / (1.0 + P)
    rss, n_eff = 0.0, 0.0
    for e in resid:
        if g > 0:
            s_hat = lfilter([0.0, g], [1.0, -(1.0 - g)], e, zi=[(1.0 - g) * e[0]])[0]
            v = (e - s_hat)[1:]
        else:
            v = e
        rss += float(v @ v)
        d = float(v @ v)
        rho = float(np.clip((v[1:] @ v[:-1]) / d, 0.0, 0.99)) if d > 0 else 0.0
        n_eff += v.size * (1 - rho) / (1 + rho)
    return rss, n_eff


def _coarse_factor(spec: Spec, trials: list[Trial], x0: dict, h: float) -> int:
    """Cells of the fine grid merged into one cell of the coarse fit grid of the integrator cores.

    The integrator cores (Norrbin, speed loss, cells.etd_cells) are a Python loop over cells, so their cost
    is the number of cells. A cell of at most T/15 (and at most COARSE_MAX_S) loses
    nothing the fit can see: the cell means keep the rudder integral exact and the
    yaw rate changes by less than 7 % of its transient within a cell.
    """
    if spec.core == "lti" or not np.isfinite(x0.get("T", np.nan)):
        return 1
    hc = min(COARSE_MAX_S, float(x0["T"]) / 15.0)
    f = int(math.floor(hc / h + 1e-9))
    return max(1, min(f, min(tr.n for tr in trials) // 40))


def _coarsen(tr: Trial, f: int) -> Trial:
    """The trial on every f-th node of its grid; cell means averaged exactly."""
    nc = (tr.n - 1) // f + 1
    m = (nc - 1) * f
    ub = tr.ubar[:m].reshape(nc - 1, f).mean(axis=1)
    sp = None if tr.speed_cells is None else tr.speed_cells[:m].reshape(nc - 1, f).mean(axis=1)
    wl = None if tr.wind_load is None else tr.wind_load[:m].reshape(nc - 1, f).mean(axis=1)
    return Trial(tr.trial_id, tr.t[:m + 1:f], tr.heading[:m + 1:f], ub, tr.t_raw, tr.rudder_raw,
                  tr.heading_raw, sp, tr.speed_varies, tr.t_frame, tr.amp_deg, tr.trigger_deg,
                  tr.first_side, tr.r0_guess, tr.psi0, tr.hc_start, tr.hc_side, wind_load=wl)


def _coarse_fit(spec: Spec, trials: list[Trial], f: int, h: float, th0: np.ndarray, lo: np.ndarray,
                hi: np.ndarray, sc: np.ndarray, max_nfev: int) -> np.ndarray:
    """The coarse step of :func:`fit_model`: the fit on the grid ``f`` times coarser, its optimum
    (inside the bounds) the polish's start. The polish and the score are on the vessel's common
    grid, so every candidate's RSS and whitening are on the same samples."""
    cprob = Problem(spec, [_coarsen(tr, f) for tr in trials], f * h, sub_frac=1.0)
    cprob.jac_bounds = (lo, hi, sc)

    def cjac(th: np.ndarray) -> np.ndarray:
        return cprob.jac(th, lo, hi, sc)

    csol = least_squares(cprob.residual, th0, jac=cjac,
                         bounds=(lo, hi), x_scale=sc, method="trf", max_nfev=max_nfev,
                         xtol=1e-8, ftol=1e-10)
    return np.clip(csol.x, lo + 1e-9 * sc, hi - 1e-9 * sc)


def _polish(prob: Problem, spec: Spec, th0: np.ndarray, lo: np.ndarray, hi: np.ndarray, sc: np.ndarray,
            nfev: int) -> tuple[np.ndarray, np.ndarray]:
    """The polish step of :func:`fit_model` on the common grid: (theta, its projected Jacobian)."""
    def pjac(th: np.ndarray) -> np.ndarray:
        return prob.jac(th, lo, hi, sc)

    jac: Callable[[np.ndarray], np.ndarray] | Literal["2-point"] = pjac if spec.core != "lti" else "2-point"
    if spec.core != "lti":
        prob.jac_bounds = (lo, hi, sc)
    # ``workers`` only where this scipy has it (_LSQ_WORKERS): a keyword chosen at run time
    extra: dict[str, Any] = {"workers": prob.fd_map} if spec.core == "lti" and _LSQ_WORKERS else {}
    sol = least_squares(prob.residual, th0, jac=jac, bounds=(lo, hi), x_scale=sc, method="trf",
                        max_nfev=nfev, xtol=1e-8, ftol=1e-10, **extra)
    th = sol.x
    J = sol.jac if isinstance(sol.jac, np.ndarray) else prob.jac(th, lo, hi, sc)
    return th, J


def fit_model(spec: Spec, trials: list[Trial], x0: dict, scale: dict, h: float, max_nfev: int = 30,
         rss_ref: float | None = None) -> Fit:
    """Output-error fit of one model spec on all trials (variable projection).

    Integrator-core specs (Norrbin, speed loss) are fitted on a coarse grid (:func:`_coarse_factor`), then
    polished on the common grid. With ``rss_ref`` (the current model's RSS) the
    polish is skipped when the coarse optimum, evaluated on the common grid,
    removes less than half the RSS floor: the candidate is still scored, on that
    (conservative) RSS; :func:`seatrial.gaps.search.forward_select` polishes it should it win.

    Parameters
    ----------
    spec : Spec
        The model: base plus its effects.
    trials : list of Trial
        The vessel's trials on the common fit grid (fields and units: :class:`Trial`).
    x0 : dict
        Start value per parameter name (:func:`start_for`, units in the names).
    scale : dict
        The vessel's scales (seatrial.gaps.search): ``K`` [1/s], ``T`` [s], ``rmax`` [deg/s],
        ``L_over_U`` [s], optional ``wind_q_rms`` [-].
    h : float
        Step of the common fit grid [s].
    max_nfev : int
        Most function evaluations of the search.
    rss_ref : float or None
        The current model's RSS [deg^2].

    Returns
    -------
    Fit
        The fitted model (fields and units: :class:`Fit`).
    """
    prob = Problem(spec, trials, h)
    lo, hi, sc = search_bounds(prob.tnames, scale, h, "course_instability" in spec.effects)
    th0 = np.array([x0[nm] for nm in prob.tnames], dtype=float)
    th0 = np.clip(th0, lo + 1e-9 * sc, hi - 1e-9 * sc)
    f = _coarse_factor(spec, trials, x0, h)
    nfev_fine = max_nfev
    if f > 1:
        th0 = _coarse_fit(spec, trials, f, h, th0, lo, hi, sc, max_nfev)
        nfev_fine = POLISH_NFEV
    polished = True
    if f > 1 and rss_ref is not None:
        J, e0 = prob.jac(th0, lo, hi, sc, with_f0=True)
        if 1.0 - float(e0 @ e0) / rss_ref < 0.5 * MIN_RSS_REDUCTION:
            polished = False
    if polished:
        th, J = _polish(prob, spec, th0, lo, hi, sc, nfev_fine)
    else:
        th = th0
    sim = prob.simulate([th])[0]
    res = prob.solve(th, sim)
    resid = res["resid"]
    rss = float(sum(float(e @ e) for e in resid))
    n = int(sum(prob.sizes))
    n_eff = float(sum(e.size / _tau_int(e) for e in resid))
    # parameter count: theta + linear (shared delta_r + per-trial columns)
    m_lin = sum(B.shape[1] for B in res["B"]) + (1 if res["gcol"] is not None else 0)
    k = th.size + m_lin
    n_eff = max(n_eff, float(k + 2))
    infl = n / n_eff
    s2 = rss / max(n - k, 1)
    # standard errors: theta from the projected Jacobian; linear parameters from the full design
    cov_th = np.linalg.pinv(J.T @ J) * s2 * infl
    se_th = np.sqrt(np.clip(np.diag(cov_th), 0, None))
    lin_idx = []
    col = 0
    for B in res["B"]:
        lin_idx.append(np.arange(col, col + B.shape[1])); col += B.shape[1]
    A = np.zeros((n, col + (1 if res["gcol"] is not None else 0)))
    offs = np.concatenate([[0], np.cumsum(prob.sizes)])
    for i, B in enumerate(res["B"]):
        A[offs[i]:offs[i + 1], lin_idx[i]] = B
        if res["gcol"] is not None:
            A[offs[i]:offs[i + 1], -1] = trial_row(res["gcol"], i, prob.sizes[i])
    se_lin = np.sqrt(np.clip(np.diag(np.linalg.pinv(A.T @ A)), 0, None) * s2 * infl)
    # assemble x = vessel params, then r0 per trial (the reporting layout)
    p_th: dict[str, float] = dict(zip(prob.tnames, th))
    s_th: dict[str, float] = dict(zip(prob.tnames, se_th))
    has_q = spec.core != "cubic"
    lin, lin_se = [], []
    for i in range(len(trials)):
        c, s = res["coef"][i], se_lin[lin_idx[i]]
        if has_q:
            p_th[f"r0_{i}"], s_th[f"r0_{i}"] = float(c[0]), float(s[0])
            c, s = c[1:], s[1:]
        lin.append(np.asarray(c)); lin_se.append(np.asarray(s))
    if res["gcol"] is not None:
        p_th["delta_r_deg"], s_th["delta_r_deg"] = res["dr"], float(se_lin[-1])
    names = prob.vnames
    keys = names + [f"r0_{i}" for i in range(len(trials))]
    x = np.array([p_th[kk] for kk in keys])
    se = np.array([s_th[kk] for kk in keys])
    fit = Fit(spec, x, names, se, rss, n, k, n_eff, resid, res["model"], lin, lin_se)
    fit.polished = polished
    fit.at_bound = _at_bound(prob.tnames, th, lo, hi, sc, names)
    fit.theta_names, fit.theta, fit.cov, fit.scale, fit.h = list(prob.tnames), th.copy(), cov_th, dict(scale), h
    if "delta_r_deg" in names and "delta_r_deg" not in prob.tnames:  # projected: bounds not enforced
        dr, p = p_th["delta_r_deg"], fx.EFFECTS["neutral_rudder"].params[0]
        if not p.lower < dr < p.upper:
            fit.at_bound["delta_r_deg"] = "lower" if dr <= p.lower else "upper"
    _validate_full_rate(fit, trials)
    return fit


def _at_bound(tnames, th, lo, hi, sc, vessel_names) -> dict:
    """Vessel parameters that ended at (within AT_BOUND_REL of) a bound of the search.

    Such a value is where the search stopped, not an estimate: the data would have
    taken it further (or the model is on a ridge), and its standard error is meaningless."""
    out = {}
    for nm, v, a, b, s in zip(tnames, th, lo, hi, sc):
        if nm not in vessel_names:
            continue
        if v - a <= AT_BOUND_REL * max(abs(a), s):
            out[nm] = "lower"
        elif b - v <= AT_BOUND_REL * max(abs(b), s):
            out[nm] = "upper"
    return out


def _validate_full_rate(fit: Fit, trials: list[Trial]) -> None:
    """The model on the logged instants (linear between grid nodes) and its RMS error there."""
    sq, cnt = 0.0, 0
    fit.model_raw = []
    for tr, m in zip(trials, fit.model):
        mr = np.interp(tr.t_raw, tr.t, m)
        e = tr.heading_raw - mr
        keep = tr.t_raw <= tr.t[-1]
        sq += float(e[keep] @ e[keep]); cnt += int(keep.sum())
        fit.model_raw.append(mr)
    fit.rms_raw = math.sqrt(sq / max(cnt, 1))


def base_start(trials: list[Trial], L: float, U: float, h: float) -> tuple[float, float]:
    """Coarse grid over K' = K L/U, T' = T U/L (offset and r0 projected out; cheap).

    Parameters
    ----------
    trials : list of Trial
        The vessel's trials on the common fit grid (fields and units: :class:`Trial`).
    L : float
        Ship length [m].
    U : float
        Approach speed [m/s].
    h : float
        Step of the common fit grid [s].

    Returns
    -------
    K : float
        Start value of K [1/s].
    T : float
        Start value of T [s].
    """
    prob = Problem(Spec(()), trials, h)
    best = (np.inf, 2.0 * U / L, 2.0 * L / U)
    for Kp in np.geomspace(0.3, 10.0, 7):
        for Tp in np.geomspace(0.3, 20.0, 7):
            th = np.array([Kp * U / L, Tp * L / U])
            e = prob.residual(th)
            rss = float(e @ e)
            if rss < best[0]:
                best = (rss, th[0], th[1])
    return best[1], best[2]


def start_for(cand: str, cur: Fit, trials: list[Trial], h: float, rmax: float | None = None) -> dict | None:
    """Start values for the fit of the current model plus the effect ``cand``.

    The current fit's parameters and per-trial r0, and the candidate's own start values
    (T2 = T3: the current model; a wave period from a scan of the residual; course
    instability: alpha at which its secant damping equals the current linear one at r_max).

    Parameters
    ----------
    cand : str
        The candidate effect (a name of ``seatrial.physics.effects.EFFECTS``).
    cur : Fit
        The current model's fit.
    trials : list of Trial
        The vessel's trials on the common fit grid (fields and units: :class:`Trial`).
    h : float
        Step of the common fit grid [s].
    rmax : float or None
        Largest yaw rate; default the 98th percentile of the trials' |dpsi/dt| [deg/s].

    Returns
    -------
    dict or None
        Start value per parameter name (units in the names); None when the wave period
        scan finds no period.
    """
    x0 = dict(cur.params())
    for i in range(len(trials)):
        x0[f"r0_{i}"] = float(cur.x[len(cur.names) + i])
    for p in fx.EFFECTS[cand].params:
        if p.name in ("T2_s", "T3_s"):
            x0[p.name] = 0.1 * x0["T"]  # T2 = T3: pole-zero cancellation = current model
        elif p.name == "period_s":
            per = _wave_period_scan(cur, trials, h)
            if per is None:
                return None
            x0[p.name] = per
        elif p.name == "alpha_s2_deg2" and cand == "course_instability":
            # T r' - r + alpha r^3 = K delta with the current K, T: at alpha = 2 / r_max^2 its
            # secant damping (alpha r^2 - 1) r equals the current linear one at r_max
            if rmax is None:
                rmax = max(float(np.percentile(np.abs(np.gradient(tr.heading, tr.t)), 98)) for tr in trials)
            x0[p.name] = 2.0 / max(rmax, 0.05) ** 2
        elif p.name in ("alpha_s2_deg2", "exponent", "delta_r_deg", "wind_gain_deg"):
            x0[p.name] = 0.0
        elif p.name == "tau_s":
            x0[p.name] = 0.2
        else:
            x0[p.name] = p.x0
    return x0


def _wave_period_scan(cur: Fit, trials: list[Trial], h: float) -> float | None:
    """Period [s] whose sine/cosine pair (per trial) removes most of the current residual."""
    lo = max(2.5 * h, 2.0)
    hc = mean_half_cycle(trials)
    hi = min(60.0, 0.25 * hc) if np.isfinite(hc) else 60.0
    if hi <= lo:
        return None
    pers = np.geomspace(lo, hi, 160)
    w = 2 * np.pi / pers
    gain = np.zeros(pers.size)
    # the trials' grids are prefixes of the longest one (t = k h): one sine/cosine table for all
    ph = np.outer(w, max((tr.t for tr in trials), key=len))
    S, C = np.sin(ph), np.cos(ph)
    for tr, e in zip(trials, cur.resid):
        s, c = S[:, :tr.n], C[:, :tr.n]
        es, ec = s @ e, c @ e
        ss, cc, sc = np.einsum("ij,ij->i", s, s), np.einsum("ij,ij->i", c, c), np.einsum("ij,ij->i", s, c)
        det = ss * cc - sc ** 2
        a = (cc * es - sc * ec) / det
        b = (ss * ec - sc * es) / det
        gain += a * es + b * ec  # explained sum of squares of the least-squares pair
    return float(pers[int(np.argmax(gain))])


def mean_half_cycle(trials: list[Trial]) -> float:
    """Mean time between successive half-cycle starts (rudder reversals) over the trials.

    Parameters
    ----------
    trials : list of Trial
        The vessel's trials on the common fit grid (fields and units: :class:`Trial`).

    Returns
    -------
    float
        Mean half-cycle length; NaN when no trial has two half-cycle starts [s].
    """
    diffs = [np.diff(tr.t_raw[tr.hc_start]) for tr in trials if tr.hc_start.size > 1]
    d = np.concatenate(diffs) if diffs else np.array([])
    return float(np.mean(d)) if d.size else float("nan")


def evaluate(fit: Fit, tr: Trial, h: float, scale: dict) -> np.ndarray:
    """The model of ``fit`` (vessel-level parameters fixed) on a trial it was not fitted on.

    Only the trial's own parameters (r0, offset, drift, wave pair) are fitted.

    Parameters
    ----------
    fit : Fit
        A fitted model (fields: :class:`Fit`).
    tr : Trial
        The trial (fields and units: :class:`Trial`).
    h : float
        Step of the common fit grid [s].
    scale : dict
        The vessel's scales (seatrial.gaps.search): ``K`` [1/s], ``T`` [s], ``rmax`` [deg/s],
        ``L_over_U`` [s], optional ``wind_q_rms`` [-].

    Returns
    -------
    ndarray
        The model heading on the trial's logged instants [deg].
    """
    prob = Problem(fit.spec, [tr], h)
    p = fit.params()
    dr = p.get("delta_r_deg", 0.0)
    fixed = [p[nm] if not nm.startswith("r0_") else tr.r0_guess for nm in prob.tnames]
    th = np.array(fixed, dtype=float)

    def solve(theta):
        f, gcol, qcol = prob.simulate([theta])[0]
        if gcol is not None:  # the shared delta_r is a vessel parameter: fixed, not refitted
            f, gcol = f + dr * gcol, None
        return prob.solve(theta, (f, gcol, qcol))

    if prob.spec.core == "cubic":  # r0 is nonlinear there: fit it alone
        j = prob.tnames.index("r0_0")
        lo, hi, sc = search_bounds(["r0_0"], scale, h)

        def res(x):
            t2 = th.copy(); t2[j] = x[0]
            return solve(t2)["resid"][0]
        sol = least_squares(res, [np.clip(th[j], lo[0], hi[0])], bounds=(lo, hi), x_scale=sc, max_nfev=20)
        th[j] = sol.x[0]
    return np.interp(tr.t_raw, tr.t, solve(th)["model"][0])


PROFILE_CRIT = 3.841  # chi-square quantile (1 dof, 95 %): the profile interval's deviance
PROFILE_NFEV = 8  # evaluations of each refit of the other parameters
PROFILE_REFITS = 5  # refits per side of the interval


def profile_interval(fit: Fit, trials: list[Trial], name: str, crit: float = PROFILE_CRIT
                     ) -> tuple[float, float, bool, bool] | None:
    """The 95 % profile-likelihood interval of the vessel parameter ``name``.

    The values v where min over the other parameters of RSS(theta_name = v)
    rises by ``crit`` s^2 (n / n_eff) above the minimum (the deviance of the output-error fit with
    the same noise scaling as the standard errors), found by stepping out from the estimate by its
    standard error (doubling) and a secant step inside the bracket. The integrator cores are
    profiled on their coarse fit grid (:func:`_coarse_factor`), the RSS minimum refitted there.
    Unlike the Hessian's +-1.96 se the interval follows a curved ridge and is invariant under a
    change of parameter (1/T's interval is [1/T_hi, 1/T_lo]).

    Parameters
    ----------
    fit : Fit
        A fitted model (fields: :class:`Fit`).
    trials : list of Trial
        The vessel's trials on the common fit grid (fields and units: :class:`Trial`).
    name : str
        The parameter, one of ``fit.theta_names``.
    crit : float
        Deviance threshold (chi-square quantile, 1 dof) [-].

    Returns
    -------
    tuple or None
        (lo, hi, lo_open, hi_open): the ends [unit of the parameter] and whether each is open:
        an end that reaches the search bound (or 32 standard errors) before the deviance does
        is open (the data do not close the interval there). None when ``name`` is not a theta
        of the fit (a projected linear parameter: its interval is exact from its se).
    """
    if name not in fit.theta_names or fit.theta is None:
        return None
    spec, h, scale = fit.spec, fit.h, fit.scale
    f = _coarse_factor(spec, trials, fit.params(), h)
    tr = [_coarsen(t, f) for t in trials] if f > 1 else trials
    prob = Problem(spec, tr, f * h)
    lo, hi, sc = search_bounds(prob.tnames, scale, f * h, "course_instability" in spec.effects)
    th0 = np.clip(np.asarray(fit.theta, dtype=float), lo + 1e-9 * sc, hi - 1e-9 * sc)
    j = prob.tnames.index(name)
    free = np.array([i for i in range(th0.size) if i != j], dtype=int)

    def refit(v: float, start: np.ndarray) -> tuple[float, np.ndarray]:
        base = start.copy()
        base[j] = v

        def full(x: np.ndarray) -> np.ndarray:
            out = base.copy()
            out[free] = x
            return out

        def fun(x: np.ndarray) -> np.ndarray:
            return prob.residual(full(x))

        def jac(x: np.ndarray) -> np.ndarray:
            return prob.jac(full(x), lo, hi, sc)[:, free]

        if not free.size:
            e = prob.residual(base)
            return float(e @ e), base
        sol = least_squares(fun, np.clip(base[free], lo[free] + 1e-12, hi[free] - 1e-12),
                            jac=jac, bounds=(lo[free], hi[free]),
                            x_scale=sc[free], method="trf", max_nfev=PROFILE_NFEV, xtol=1e-8, ftol=1e-10)
        return float(sol.fun @ sol.fun), full(sol.x)

    try:
        rss0, start0 = refit(th0[j], th0)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError):
        return None
    n = int(sum(t.n for t in tr))
    s2 = rss0 / max(n - fit.k, 1)
    dev_crit = crit * s2 * (fit.n / max(fit.n_eff, 1.0))
    se = float(fit.se[fit.names.index(name)]) if name in fit.names else float("nan")
    step0 = se if np.isfinite(se) and se > 0 else 0.1 * max(abs(th0[j]), sc[j])
    ends, at = [], []
    for d in (-1.0, 1.0):
        bound = lo[j] if d < 0 else hi[j]
        prev_v, prev_dev, start, step = th0[j], 0.0, start0, step0
        end, hit = bound, True
        for _ in range(PROFILE_REFITS):
            v = th0[j] + d * step
            if (v - bound) * d >= 0:
                v = bound - d * 1e-9 * sc[j]
            try:
                rss, start = refit(v, start)
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                break
            dev = rss - rss0
            if dev >= dev_crit:  # bracketed: one secant step on dev - crit
                w = (dev_crit - prev_dev) / (dev - prev_dev) if dev > prev_dev else 1.0
                end, hit = prev_v + w * (v - prev_v), False
                break
            if abs(v - bound) <= 1e-6 * max(abs(bound), sc[j]):
                break  # the search bound before the deviance: open on this side
            prev_v, prev_dev, step = v, max(dev, 0.0), 2.0 * step
        else:
            end, hit = prev_v, True  # refits used up (32 se out) inside the deviance: open there
        ends.append(float(end)); at.append(bool(hit))
    return ends[0], ends[1], at[0], at[1]
