"""Model-gap workflow per vessel (DESIGN.md §6, issue #6).

1. Fit the base model, first-order Nomoto ``T r' + r = K delta`` (K, T shared by
   all the vessel's zigzag trials; per trial an initial yaw rate r0 and a heading
   offset), by output error: simulate with the measured rudder (exact FOH,
   pipeline.physics.nomoto) and minimise the heading error over all trials at once.
2. Measure the gap: heading RMS error, overshoot-angle errors and period errors,
   localised per half-cycle, per side (port/starboard first) and per amplitude.
3. Selection loop over the effects of :mod:`pipeline.physics.effects`: fit each
   candidate added to the current model (vessel-level parameters on all trials
   together, per-trial linear parameters projected out), keep the one with the
   lowest BIC if it is significant, refit, repeat until nothing significant is left.

Significance (false-positive control). Output-error residuals of an incomplete
model are strongly autocorrelated, so a plain BIC with n samples names effects
that are not there. The BIC here uses an effective sample size
``n_eff = sum_i n_i (1 - rho_i) / (1 + rho_i)`` with rho_i the lag-1
autocorrelation of the candidate model's residual in trial i::

    dBIC = n_eff ln(RSS_new / RSS_old) + (k_new - k_old) ln(n_eff)

An effect is accepted when dBIC < ``BIC_THRESHOLD`` (-10, "very strong" on the
Kass-Raftery scale), it removes at least ``MIN_RSS_REDUCTION`` (5 %) of the residual
sum of squares, and its predicted residual signature is seen (vessel-level
effects must improve at least half of the trials; wave-induced yaw must sit at a
period well below the zigzag half-cycle). Standard errors come from the Jacobian,
inflated by sqrt(n / n_eff).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from pipeline.errors import IdentificationError
from pipeline.physics import effects as fx
from pipeline.physics.nomoto import simulate_heading

BIC_THRESHOLD = -10.0
MIN_RSS_REDUCTION = 0.05  # below this a "significant" step is fitting quantisation structure (measured)
MAX_STEPS = 4
TIE_BIC = 10.0  # dBIC difference below which two candidates are indistinguishable
FIT_DT_MIN_S = 0.5  # the fit grid is at least this coarse [s]
FIT_MAX_SAMPLES = 800  # per trial (subsampled beyond)


@dataclass(frozen=True)
class GapReport:
    """Result of :func:`vessel_gaps`.

    rows: ``model_gaps`` rows; narrative: text for a naval architect;
    simulations: trial_id -> {"base", "extended"} heading [deg] on the frame's
    instants (for the traces); effects: the effects named, in order;
    steps: per step the model, parameters and gaps (for reporting).
    """

    rows: list[dict]
    narrative: str
    simulations: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    effects: tuple[str, ...] = ()
    steps: list[dict] = field(default_factory=list)


# ----------------------------------------------------------------------------- data


@dataclass
class _Trial:
    trial_id: str
    t: np.ndarray  # uniform [s] from 0
    rudder: np.ndarray  # [deg]
    heading: np.ndarray  # [deg]
    speed: np.ndarray | None  # [m/s], smoothed
    t_frame: np.ndarray  # frame instants on the same origin [s]
    amp_deg: float
    trigger_deg: float
    first_side: int
    r0_guess: float
    r0_measured: bool  # the logged yaw rate at the start fixes r0 (straight approach)
    psi0: float
    hc_start: np.ndarray  # index of each half-cycle start (rudder reversal)
    hc_side: np.ndarray  # +1 starboard / -1 port rudder in that half-cycle

    @property
    def n(self) -> int:
        return self.t.size


def _prepare(trial_id: str, frame, detection) -> _Trial:
    t_raw = np.asarray(frame["t"], dtype=float)
    psi_raw = np.asarray(frame["heading_deg"], dtype=float)
    d_raw = np.asarray(frame["rudder_deg"], dtype=float)
    ok = np.isfinite(t_raw) & np.isfinite(psi_raw) & np.isfinite(d_raw)
    if ok.sum() < 20:
        raise IdentificationError(f"{trial_id}: fewer than 20 valid heading/rudder samples")
    t0 = t_raw[ok][0]
    tr, pr, dr = t_raw[ok] - t0, psi_raw[ok], d_raw[ok]
    duration = tr[-1]
    h = max(float(np.median(np.diff(tr))), FIT_DT_MIN_S, duration / (FIT_MAX_SAMPLES - 1))
    n = int(math.floor(duration / h)) + 1
    t = np.arange(n) * h
    heading = np.interp(t, tr, pr)
    rudder = np.interp(t, tr, dr)
    speed = None
    if "speed_mps" in frame:
        s_raw = np.asarray(frame["speed_mps"], dtype=float)[ok]
        fin = np.isfinite(s_raw) & (s_raw > 0.1)
        if fin.mean() > 0.8:
            s = np.interp(t, tr[fin], s_raw[fin])
            w = max(1, int(round(4.0 / h)))  # 4 s moving average (SOG noise)
            if w > 1:
                pad = np.pad(s, (w // 2, w - 1 - w // 2), mode="edge")
                s = np.convolve(pad, np.ones(w) / w, mode="valid")
            speed = s
    r0 = 0.0
    r0_measured = False
    if "yaw_rate_deg_s" in frame and not bool(np.asarray(frame.get("yaw_rate_derived", [False]))[0]):
        yr = np.asarray(frame["yaw_rate_deg_s"], dtype=float)[ok]
        head = yr[tr <= tr[0] + 2.0]
        if np.isfinite(head).any():
            r0 = float(np.nanmean(head))
            # r0_measured stays False: fixing r0 at a noisy logged yaw rate (0.01 deg/s noise,
            # or wave-induced yaw rate) biases the heading by ~0.1 deg and names spurious
            # effects (measured: 6/20 false positives). A free r0 leaves neutral rudder and
            # heading drift nearly indistinguishable on 2-trial vessels (docs/model_gaps.md).
    amp = getattr(detection, "rudder_nominal_deg", None)
    if amp is None or not np.isfinite(amp) or amp <= 0:
        amp = float(np.round(np.percentile(np.abs(rudder), 95)))
    trig = getattr(detection, "trigger_nominal_deg", None)
    if trig is None or not np.isfinite(trig) or trig <= 0:
        trig = amp
    # half-cycles from rudder sign changes (hysteresis at half the nominal angle)
    side = np.zeros(n, dtype=int)
    side[rudder > 0.5 * amp] = 1
    side[rudder < -0.5 * amp] = -1
    filled = side.copy()
    for k in range(1, n):
        if filled[k] == 0:
            filled[k] = filled[k - 1]
    change = np.nonzero((filled[1:] != filled[:-1]) & (filled[1:] != 0))[0] + 1
    # a half-cycle starts where the rudder starts moving towards the new side
    starts = []
    for k in change:
        j = k
        while j > 0 and (rudder[j - 1] - rudder[j]) * filled[k] < 0 and abs(rudder[j - 1]) < 1.5 * amp:
            j -= 1
        starts.append(j)
    hc_start = np.asarray(starts, dtype=int)
    hc_side = filled[change] if change.size else np.zeros(0, dtype=int)
    fs = getattr(detection, "first_side", None)
    first_side = int(fs) if fs in (1, -1) else (int(hc_side[0]) if hc_side.size else 1)
    k_exec = int(hc_start[0]) if hc_start.size else 0
    return _Trial(trial_id, t, rudder, heading, speed, t_raw - t0, float(amp), float(trig), first_side,
                  r0, r0_measured, float(heading[k_exec]), hc_start, hc_side)


# ----------------------------------------------------------------------------- model


@dataclass(frozen=True)
class _Spec:
    effects: tuple[str, ...]

    def vessel_params(self) -> list[str]:
        names = ["K", "T"]
        for e in self.effects:
            names += [p.name for p in fx.EFFECTS[e].params]
        return names


@dataclass
class _Fit:
    spec: _Spec
    x: np.ndarray  # vessel params then r0 per trial
    names: list[str]
    se: np.ndarray
    rss: float
    n: int
    k: int  # total parameters incl. projected ones
    n_eff: float
    resid: list[np.ndarray]  # per trial
    model: list[np.ndarray]  # per trial, fitted heading incl. projected parts
    lin: list[np.ndarray]  # per trial projected coefficients
    lin_se: list[np.ndarray]

    @property
    def bic(self) -> float:
        return self.n_eff * math.log(self.rss / self.n) + self.k * math.log(self.n_eff)

    def params(self) -> dict[str, float]:
        return dict(zip(self.names, self.x[:len(self.names)]))


def _effect_dict(names: list[str], x: np.ndarray) -> dict:
    p = dict(zip(names, x))
    return {k: v for k, v in p.items() if k not in ("K", "T")}


def _lin_columns(spec: _Spec, tr: _Trial, p: dict) -> np.ndarray:
    cols = [np.ones(tr.n)]
    if "heading_drift" in spec.effects:
        cols.append(tr.t / 60.0)  # coefficient = drift [deg/min]
    if "wave_yaw" in spec.effects:
        w = 2 * np.pi / p["period_s"]
        cols += [np.sin(w * tr.t), np.cos(w * tr.t)]
    return np.column_stack(cols)


def _sim_trial(spec: _Spec, tr: _Trial, K: float, T: float, p: dict, r0: float) -> np.ndarray:
    speed = tr.speed if "speed_loss" in spec.effects else None
    pp = {k: v for k, v in p.items() if k != "period_s"}
    if speed is None:
        pp.pop("exponent", None)
    psi, _ = fx.simulate_extended(tr.t, tr.rudder, K, T, pp, r0, 0.0, speed_mps=speed,
                                  speed_ref_mps=None if speed is None else float(speed[0]))
    return psi


def _project(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return y - A @ coef, coef


def _rho(e: np.ndarray) -> float:
    d = float(e @ e)
    if d <= 0 or e.size < 3:
        return 0.0
    return float(np.clip((e[1:] @ e[:-1]) / d, 0.0, 0.99))


def _bounds(spec: _Spec, trials: list[_Trial], scale: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi, sc = [1e-5, 0.2], [5.0, 5000.0], [scale["K"], scale["T"]]
    rmax = scale["rmax"]
    for e in spec.effects:
        for p in fx.EFFECTS[e].params:
            if p.name == "alpha_s2_deg2":
                lo.append(-0.3 / rmax ** 2); hi.append(50.0 / rmax ** 2); sc.append(1.0 / rmax ** 2)
            elif p.name in ("T2_s", "T3_s"):
                lo.append(0.0 if p.name == "T3_s" else 1e-3); hi.append(5.0 * scale["T"]); sc.append(0.1 * scale["T"])
            elif p.name == "period_s":
                lo.append(2.0 * max(tr.t[1] for tr in trials)); hi.append(p.upper); sc.append(1.0)
            else:
                lo.append(p.lower); hi.append(p.upper); sc.append(max(abs(p.x0), 0.1))
    for tr in trials:
        if tr.r0_measured:  # fixed at the logged initial yaw rate (a free r0 would let a
            # per-trial heading drift mimic a neutral rudder angle exactly)
            lo.append(tr.r0_guess - 1e-7); hi.append(tr.r0_guess + 1e-7); sc.append(1e-7)
        else:
            lo.append(-5.0); hi.append(5.0); sc.append(max(0.01, scale["rmax"] * 0.05))
    return np.asarray(lo), np.asarray(hi), np.asarray(sc)


def _fit(spec: _Spec, trials: list[_Trial], x0: np.ndarray, scale: dict, max_nfev: int = 40) -> _Fit:
    names = spec.vessel_params()
    nv = len(names)
    lo, hi, sc = _bounds(spec, trials, scale)
    x0 = np.clip(np.asarray(x0, dtype=float), lo + 1e-9 * sc, hi - 1e-9 * sc)
    sizes = [tr.n for tr in trials]
    offs = np.concatenate([[0], np.cumsum(sizes)])

    def trial_res(x, i):
        p = _effect_dict(names, x[:nv])
        tr = trials[i]
        y = tr.heading - _sim_trial(spec, tr, x[0], x[1], p, x[nv + i])
        e, _ = _project(_lin_columns(spec, tr, p), y)
        return e

    def res(x):
        return np.concatenate([trial_res(x, i) for i in range(len(trials))])

    def jac(x):
        f0 = res(x)
        J = np.zeros((f0.size, x.size))
        for j in range(x.size):
            step = 1e-6 * max(abs(x[j]), sc[j])
            xp = x.copy()
            xp[j] = x[j] + step if x[j] + step <= hi[j] else x[j] - step
            d = xp[j] - x[j]
            if j < nv:
                J[:, j] = (res(xp) - f0) / d
            else:
                i = j - nv
                J[offs[i]:offs[i + 1], j] = (trial_res(xp, i) - f0[offs[i]:offs[i + 1]]) / d
        return J

    sol = least_squares(res, x0, jac=jac, bounds=(lo, hi), x_scale=sc, method="trf",
                        max_nfev=max_nfev, xtol=1e-8, ftol=1e-10)
    x = sol.x
    p = _effect_dict(names, x[:nv])
    resid, model, lin, lin_se = [], [], [], []
    n_eff = 0.0
    m_total = 0
    for i, tr in enumerate(trials):
        sim = _sim_trial(spec, tr, x[0], x[1], p, x[nv + i])
        A = _lin_columns(spec, tr, p)
        e, coef = _project(A, tr.heading - sim)
        resid.append(e)
        model.append(sim + A @ coef)
        lin.append(coef)
        m_total += A.shape[1]
        rho = _rho(e)
        n_eff += tr.n * (1 - rho) / (1 + rho)
        s2 = float(e @ e) / max(tr.n - A.shape[1], 1)
        cov = np.linalg.pinv(A.T @ A) * s2 * (1 + rho) / (1 - rho)
        lin_se.append(np.sqrt(np.clip(np.diag(cov), 0, None)))
    rss = float(sum(float(e @ e) for e in resid))
    n = int(sum(sizes))
    k = x.size + m_total - sum(tr.r0_measured for tr in trials)
    n_eff = max(n_eff, float(k + 2))
    J = sol.jac
    s2 = rss / max(n - k, 1)
    try:
        cov = np.linalg.pinv(J.T @ J) * s2 * (n / n_eff)
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        se = np.full(x.size, np.nan)
    return _Fit(spec, x, names, se, rss, n, k, n_eff, resid, model, lin, lin_se)


def _base_start(trials: list[_Trial], L: float, U: float) -> tuple[float, float]:
    """Coarse grid over K' = K L/U, T' = T U/L (linear sims, cheap)."""
    best = (np.inf, 2.0 * U / L, 2.0 * L / U)
    for Kp in np.geomspace(0.3, 10.0, 9):
        for Tp in np.geomspace(0.3, 20.0, 9):
            K, T = Kp * U / L, Tp * L / U
            rss = 0.0
            for tr in trials:
                psi, _ = simulate_heading(tr.t, tr.rudder, K, T, 0.0, tr.r0_guess, 0.0)
                y = tr.heading - psi
                e = y - y.mean()
                rss += float(e @ e)
            if rss < best[0]:
                best = (rss, K, T)
    return best[1], best[2]


def _start_for(cand: str, cur: _Fit, trials: list[_Trial], scale: dict) -> np.ndarray | None:
    nv = len(cur.names)
    vessel = list(cur.x[:nv])
    r0 = list(cur.x[nv:])
    extra = []
    for p in fx.EFFECTS[cand].params:
        if p.name == "T2_s":
            extra.append(0.1 * cur.x[1])
        elif p.name == "T3_s":
            extra.append(0.1 * cur.x[1])  # T2 = T3: pole-zero cancellation = current model
        elif p.name == "period_s":
            per = _wave_period_scan(cur, trials)
            if per is None:
                return None
            extra.append(per)
        elif p.name in ("alpha_s2_deg2", "exponent", "delta_r_deg"):
            extra.append(0.0)
        elif p.name == "tau_s":
            extra.append(0.2)
        else:
            extra.append(p.x0)
    return np.asarray(vessel + extra + r0, dtype=float)


def _wave_period_scan(cur: _Fit, trials: list[_Trial]) -> float | None:
    """Period [s] whose sine/cosine pair (per trial) removes most of the current residual."""
    h = max(tr.t[1] for tr in trials)
    lo = max(2.5 * h, 2.0)
    hc = _mean_half_cycle(trials)
    hi = min(60.0, 0.25 * hc) if np.isfinite(hc) else 60.0
    if hi <= lo:
        return None
    best, best_p = -1.0, None
    for per in np.geomspace(lo, hi, 300):
        w = 2 * np.pi / per
        gain = 0.0
        for tr, e in zip(trials, cur.resid):
            A = np.column_stack([np.sin(w * tr.t), np.cos(w * tr.t)])
            coef, *_ = np.linalg.lstsq(A, e, rcond=None)
            gain += float((A @ coef) @ (A @ coef))
        if gain > best:
            best, best_p = gain, per
    return best_p


def _mean_half_cycle(trials: list[_Trial]) -> float:
    d = [np.diff(tr.t[tr.hc_start]) for tr in trials if tr.hc_start.size > 1]
    d = np.concatenate(d) if d else np.array([])
    return float(np.mean(d)) if d.size else float("nan")


# ----------------------------------------------------------------------------- gap metrics


def _half_cycle_metrics(tr: _Trial, psi_model: np.ndarray) -> list[dict]:
    out = []
    bounds = list(tr.hc_start) + [tr.n]
    for i in range(len(tr.hc_start)):
        a, b = bounds[i], bounds[i + 1]
        if b - a < 3:
            continue
        s = int(tr.hc_side[i])
        # the heading extreme (overshoot of the previous swing) falls after the reversal:
        # in a half-cycle with rudder side s the heading is still swinging towards -s
        ym = -s * (tr.heading[a:b] - tr.psi0)
        ys = -s * (psi_model[a:b] - tr.psi0)
        km, ks = int(np.argmax(ym)), int(np.argmax(ys))
        interior = i > 0 and 0 < km < b - a - 1 and 0 < ks < b - a - 1
        e = tr.heading[a:b] - psi_model[a:b]
        out.append({
            "index": i + 1, "side": "starboard" if s > 0 else "port",
            "rms_deg": float(np.sqrt(np.mean(e ** 2))),
            "overshoot_meas_deg": float(ym[km] - tr.trigger_deg) if interior else None,
            "overshoot_error_deg": float(ys[ks] - ym[km]) if interior else None,
            "t_ext_meas": float(tr.t[a + km]) if interior else None,
            "t_ext_model": float(tr.t[a + ks]) if interior else None,
        })
    return out


def _trial_gap(tr: _Trial, psi_model: np.ndarray) -> dict:
    e = tr.heading - psi_model
    hcs = _half_cycle_metrics(tr, psi_model)
    os_err = [h["overshoot_error_deg"] for h in hcs if h["overshoot_error_deg"] is not None]
    tm = [h["t_ext_meas"] for h in hcs]
    ts = [h["t_ext_model"] for h in hcs]
    per_err = []
    for j in range(len(hcs) - 2):
        if None not in (tm[j], tm[j + 2], ts[j], ts[j + 2]):
            per_err.append((ts[j + 2] - ts[j]) - (tm[j + 2] - tm[j]))
    worst = max(hcs, key=lambda h: h["rms_deg"]) if hcs else None
    return {
        "rms_deg": float(np.sqrt(np.mean(e ** 2))),
        "overshoot_error_deg": float(np.mean(np.abs(os_err))) if os_err else None,
        "period_error_s": float(np.mean(np.abs(per_err))) if per_err else None,
        "half_cycles": hcs,
        "worst": (f"half-cycle {worst['index']} ({worst['side']} rudder): {worst['rms_deg']:.2f} deg rms"
                  if worst else None),
    }


def _gaps(fit: _Fit, trials: list[_Trial]) -> dict[str, dict]:
    return {tr.trial_id: _trial_gap(tr, m) for tr, m in zip(trials, fit.model)}


def _rms_all(fit: _Fit) -> float:
    return math.sqrt(fit.rss / fit.n)


# ----------------------------------------------------------------------------- selection


def _signature_ok(cand: str, old: _Fit, new: _Fit, trials: list[_Trial]) -> tuple[bool, str]:
    info = fx.EFFECTS[cand]
    if info.scope == "vessel" and len(trials) > 1:
        better = sum(float(en @ en) < float(eo @ eo) for en, eo in zip(new.resid, old.resid))
        if better < 0.5 * len(trials):
            return False, f"improves only {better} of {len(trials)} trials"
    if cand == "wave_yaw":
        per = new.params()["period_s"]
        hc = _mean_half_cycle(trials)
        if np.isfinite(hc) and per > 0.25 * hc:
            return False, f"period {per:.1f} s is not well below the half-cycle {hc:.0f} s"
    return True, ""


def _candidates(spec: _Spec, trials: list[_Trial]) -> list[str]:
    out = []
    for name in fx.EFFECT_NAMES:
        info = fx.EFFECTS[name]
        if name in spec.effects or any(name in fx.EFFECTS[e].excludes or e in info.excludes
                                       for e in spec.effects):
            continue
        if info.needs_speed and any(tr.speed is None for tr in trials):
            continue
        out.append(name)
    return out


def _select(trials: list[_Trial], scale: dict, base: _Fit) -> tuple[list[dict], _Fit]:
    cur = base
    steps = []
    for _ in range(MAX_STEPS):
        tried = []
        for cand in _candidates(cur.spec, trials):
            x0 = _start_for(cand, cur, trials, scale)
            if x0 is None:
                continue
            spec = _Spec(cur.spec.effects + (cand,))
            try:
                new = _fit(spec, trials, x0, scale)
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                continue
            if not np.isfinite(new.rss):
                continue
            d_bic = new.n_eff * math.log(new.rss / cur.rss) + (new.k - cur.k) * math.log(new.n_eff)
            red = 1.0 - new.rss / cur.rss
            sig_ok, why = _signature_ok(cand, cur, new, trials)
            tried.append((d_bic, cand, new, red, sig_ok, why))
        ok = [c for c in tried if c[0] < BIC_THRESHOLD and c[3] >= MIN_RSS_REDUCTION and c[4]]
        if not ok:
            break
        # candidates the data cannot tell apart (dBIC within TIE_BIC of the best): the one
        # with fewer parameters (e.g. one neutral rudder angle rather than a drift per trial)
        best = min(c[0] for c in ok)
        close = [c for c in ok if c[0] <= best + TIE_BIC]
        d_bic, cand, new, red, _, _ = min(close, key=lambda c: (c[2].k, c[0]))
        steps.append({"effect": cand, "fit": new, "before": cur, "d_bic": d_bic,
                      "candidates": {c[1]: round(c[0], 1) for c in tried}})
        cur = new
    return steps, cur


# ----------------------------------------------------------------------------- output


_UNITS = {"K": "1/s", "T": "s"}
for _e in fx.EFFECTS.values():
    for _p in _e.params:
        _UNITS[_p.name] = _p.unit


def _param_json(fit: _Fit, names: list[str] | None = None) -> dict:
    out = {}
    for j, nm in enumerate(fit.names):
        if names is None or nm in names:
            out[nm] = {"value": float(fit.x[j]), "se": float(fit.se[j]), "unit": _UNITS.get(nm, "")}
    return out


def _trial_params(fit: _Fit, i: int, trial: _Trial) -> dict:
    nv = len(fit.names)
    out = {"r0_deg_s": {"value": float(fit.x[nv + i]), "se": float(fit.se[nv + i]), "unit": "deg/s"},
           "heading_offset_deg": {"value": float(fit.lin[i][0]), "se": float(fit.lin_se[i][0]), "unit": "deg"}}
    j = 1
    if "heading_drift" in fit.spec.effects:
        out["drift_deg_min"] = {"value": float(fit.lin[i][j]), "se": float(fit.lin_se[i][j]), "unit": "deg/min"}
        j += 1
    if "wave_yaw" in fit.spec.effects:
        a, b = fit.lin[i][j], fit.lin[i][j + 1]
        amp = float(math.hypot(a, b))
        se = float(np.hypot(fit.lin_se[i][j], fit.lin_se[i][j + 1]) / math.sqrt(2))
        out["amplitude_deg"] = {"value": amp, "se": se, "unit": "deg"}
        out["phase_deg"] = {"value": float(math.degrees(math.atan2(b, a))), "se": None, "unit": "deg"}
    return out


def _fmt_param(nm: str, v: float, se: float) -> str:
    unit = _UNITS.get(nm, "")
    mag = max(abs(v), abs(se) if np.isfinite(se) else 0, 1e-12)
    digits = max(2, 3 - int(math.floor(math.log10(mag))))
    return f"{nm} = {v:.{digits}g} ± {se:.2g} {unit}".rstrip() if np.isfinite(se) else f"{nm} = {v:.4g} {unit}"


def _concentration(trials: list[_Trial], fit: _Fit, gaps: dict) -> str:
    parts = []
    by_amp: dict[float, list[np.ndarray]] = {}
    by_side: dict[int, list[np.ndarray]] = {}
    for tr, e in zip(trials, fit.resid):
        by_amp.setdefault(tr.amp_deg, []).append(e)
        by_side.setdefault(tr.first_side, []).append(e)

    def rms(es):
        c = np.concatenate(es)
        return float(np.sqrt(np.mean(c ** 2)))

    if len(by_amp) > 1:
        parts.append("by amplitude " + ", ".join(f"{a:g}/{a:g}: {rms(es):.2f}°" for a, es in sorted(by_amp.items())))
    if len(by_side) > 1:
        parts.append("by first side " + ", ".join(f"{'starboard' if s > 0 else 'port'} first: {rms(es):.2f}°"
                                                  for s, es in sorted(by_side.items(), reverse=True)))
    hcs = [(tid, h) for tid, g in gaps.items() for h in g["half_cycles"]]
    if hcs:
        side_rms = {}
        for s in ("starboard", "port"):
            v = [h["rms_deg"] for _, h in hcs if h["side"] == s]
            if v:
                side_rms[s] = float(np.sqrt(np.mean(np.square(v))))
        if len(side_rms) == 2:
            parts.append(f"by rudder side starboard {side_rms['starboard']:.2f}°, port {side_rms['port']:.2f}°")
        tid, h = max(hcs, key=lambda x: x[1]["rms_deg"])
        parts.append(f"worst: {tid} half-cycle {h['index']} ({h['side']} rudder) {h['rms_deg']:.2f}°")
    return "; ".join(parts)


def _gap_line(fit: _Fit, gaps: dict) -> str:
    os_e = [g["overshoot_error_deg"] for g in gaps.values() if g["overshoot_error_deg"] is not None]
    pe = [g["period_error_s"] for g in gaps.values() if g["period_error_s"] is not None]
    s = f"heading RMS error {_rms_all(fit):.2f}°"
    if os_e:
        s += f", mean |overshoot error| {np.mean(os_e):.2f}°"
    if pe:
        s += f", mean |period error| {np.mean(pe):.1f} s"
    return s


def _rows_for(vessel_id, step, effect, fit, before, trials, gaps, gaps_before, d_bic, explanation,
              params_json):
    os_e = [g["overshoot_error_deg"] for g in gaps.values() if g["overshoot_error_deg"] is not None]
    pe = [g["period_error_s"] for g in gaps.values() if g["period_error_s"] is not None]
    worst = max(gaps.items(), key=lambda kv: kv[1]["rms_deg"])
    model = "+".join(("base",) + fit.spec.effects)
    rows = [{
        "vessel_id": vessel_id, "trial_id": "", "step": step, "effect": effect, "model": model,
        "parameters": json.dumps(params_json), "gap_before_deg": None if before is None else _rms_all(before),
        "gap_after_deg": _rms_all(fit),
        "overshoot_error_deg": float(np.mean(os_e)) if os_e else None,
        "period_error_s": float(np.mean(pe)) if pe else None,
        "worst_half_cycle": f"{worst[0]} {worst[1]['worst']}" if worst[1]["worst"] else None,
        "criterion": d_bic, "n_eff": fit.n_eff, "explanation": explanation,
    }]
    for i, tr in enumerate(trials):
        g = gaps[tr.trial_id]
        rows.append({
            "vessel_id": vessel_id, "trial_id": tr.trial_id, "step": step, "effect": effect, "model": model,
            "parameters": json.dumps(_trial_params(fit, i, tr)),
            "gap_before_deg": None if gaps_before is None else gaps_before[tr.trial_id]["rms_deg"],
            "gap_after_deg": g["rms_deg"], "overshoot_error_deg": g["overshoot_error_deg"],
            "period_error_s": g["period_error_s"], "worst_half_cycle": g["worst"],
            "criterion": None, "n_eff": None, "explanation": explanation,
        })
    return rows


def _on_frame(tr: _Trial, model: np.ndarray) -> np.ndarray:
    return np.interp(tr.t_frame, tr.t, model)


def vessel_gaps(vessel, trials) -> GapReport:
    """Model-gap workflow for one vessel.

    Parameters
    ----------
    vessel : pipeline.vessel.Vessel (lpp_m [m], speed_mps [m/s] give the starting grid)
    trials : list of (trial_id, frame, detection); only zigzag trials are used
        (detection.kind == 'zigzag'); frame has t [s], heading_deg [deg],
        rudder_deg [deg, + = starboard], optionally yaw_rate_deg_s, speed_mps.

    Returns
    -------
    GapReport(rows for ``model_gaps``, narrative, simulations, effects, steps)

    Raises
    ------
    IdentificationError if no zigzag trial is usable.
    """
    vid = getattr(vessel, "id", "vessel")
    prepared = []
    skipped = []
    for trial_id, frame, det in trials:
        if getattr(det, "kind", "zigzag") != "zigzag":
            continue
        try:
            prepared.append(_prepare(str(trial_id), frame, det))
        except IdentificationError as exc:
            skipped.append(str(exc))
    if not prepared:
        raise IdentificationError(f"vessel {vid}: no usable zigzag trial for the model-gap workflow")
    L = float(getattr(vessel, "lpp_m", 100.0))
    U = float(getattr(vessel, "speed_mps", 7.0))
    speeds = [np.median(tr.speed) for tr in prepared if tr.speed is not None]
    if speeds:
        U = float(np.median(speeds))
    K0, T0 = _base_start(prepared, L, U)
    rmax = max(float(np.percentile(np.abs(np.gradient(tr.heading, tr.t)), 98)) for tr in prepared)
    rmax = max(rmax, 0.05)
    scale = {"K": K0, "T": T0, "rmax": rmax}
    base = _fit(_Spec(()), prepared, np.asarray([K0, T0] + [tr.r0_guess for tr in prepared]), scale,
                max_nfev=60)
    steps, final = _select(prepared, scale, base)

    base_gaps = _gaps(base, prepared)
    rows = _rows_for(vid, 0, "base", base, None, prepared, base_gaps, None, None,
                     "first-order Nomoto model T r' + r = K delta, K and T shared by all trials",
                     _param_json(base))
    p = base.params()
    Kp, Tp = p["K"] * L / U, p["T"] * U / L
    lines = [f"Vessel {vid}: {len(prepared)} zigzag trial(s) "
             f"({', '.join(sorted({f'{tr.amp_deg:g}/{tr.trigger_deg:g}' for tr in prepared}))}).",
             f"Base model: first-order Nomoto, K = {p['K']:.4g} ± {base.se[0]:.2g} 1/s, "
             f"T = {p['T']:.4g} ± {base.se[1]:.2g} s (K' = {Kp:.2f}, T' = {Tp:.2f}); "
             f"gap: {_gap_line(base, base_gaps)}.",
             f"  The gap concentrates {_concentration(prepared, base, base_gaps)}."]
    prev_gaps = base_gaps
    out_steps = [{"step": 0, "effect": "base", "rms_deg": _rms_all(base), "params": _param_json(base)}]
    for s, st in enumerate(steps, start=1):
        fit, name = st["fit"], st["effect"]
        info = fx.EFFECTS[name]
        g = _gaps(fit, prepared)
        pj = _param_json(fit, [q.name for q in info.params] + ["K", "T"])
        per_trial = {tr.trial_id: _trial_params(fit, i, tr) for i, tr in enumerate(prepared)}
        if info.scope == "trial":
            pj["per_trial"] = {tid: {k: v for k, v in d.items() if k in dict(info.trial_params)}
                               for tid, d in per_trial.items()}
        rows += _rows_for(vid, s, name, fit, st["before"], prepared, g, prev_gaps, st["d_bic"],
                          info.explanation, pj)
        par_txt = ", ".join(_fmt_param(q.name, fit.params()[q.name], fit.se[fit.names.index(q.name)])
                            for q in info.params)
        if info.scope == "trial":
            tp = []
            for nm, unit in info.trial_params:
                if nm == "phase_deg":
                    continue
                vals = [per_trial[tid][nm] for tid in per_trial]
                tp.append(f"{nm} per trial " + ", ".join(f"{v['value']:.3g} ± {v['se']:.2g}" for v in vals)
                          + f" {unit}")
            par_txt = ", ".join([t for t in (par_txt, "; ".join(tp)) if t])
        fp = fit.params()
        lines.append(f"Step {s}: {info.label} ({name}): {par_txt} "
                     f"[refit K = {fp['K']:.4g} 1/s, T = {fp['T']:.4g} s]; ΔBIC = {st['d_bic']:.1f}. "
                     f"{info.explanation[0].upper() + info.explanation[1:]}. "
                     f"Gap after: {_gap_line(fit, g)}.")
        out_steps.append({"step": s, "effect": name, "rms_deg": _rms_all(fit), "d_bic": st["d_bic"],
                          "params": pj, "candidates": st["candidates"]})
        prev_gaps = g
    if steps:
        lines.append(f"  Remaining gap concentrates {_concentration(prepared, final, prev_gaps)}.")
    lines.append("No further significant effect." if steps else
                 "No significant effect: the base model explains the trials within the noise "
                 "(no further significant effect).")
    if skipped:
        lines.append("Skipped: " + "; ".join(skipped))
    sims = {tr.trial_id: {"base": _on_frame(tr, base.model[i]), "extended": _on_frame(tr, final.model[i])}
            for i, tr in enumerate(prepared)}
    return GapReport(rows=rows, narrative="\n".join(lines), simulations=sims,
                     effects=tuple(st["effect"] for st in steps), steps=out_steps)
