"""The selection loop of the model-gap workflow (seatrial.gaps, docs/model_gaps.md "Method" 5, 6).

From the base model (:func:`fit_base`), each candidate of :mod:`seatrial.physics.effects` is fitted
on top of the current model, scored on the step's whitened residuals and accepted by the dBIC rule
with its signature seen (:func:`forward_select`); per accepted step its gaps and parameters
(:func:`search_steps`); the trials not fitted on are evaluated with the base and the final model
(:func:`evaluate_held`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from seatrial.gaps.metrics import concentration, trial_gap, trial_gaps
from seatrial.gaps.prepare import VesselTrials
from seatrial.gaps.rows import param_json, trial_params
from seatrial.physics import effects as fx
from seatrial.physics.gap_fit import (
    MIN_RSS_REDUCTION,
    base_start,
    evaluate,
    fit_model,
    mean_half_cycle,
    noise_q,
    start_for,
    whiten,
)
from seatrial.physics.gap_model import Fit, Spec, Trial

__all__ = ["AMPLITUDE_EFFECTS", "BIC_THRESHOLD", "CI_GATE", "MAX_STEPS", "MIN_ORDER_AMPLITUDES", "MIN_ORDER_TRIALS",
           "MIN_WIND_TRIALS", "ORDER_RHO", "SearchStep", "TIE_BIC", "drift_order", "evaluate_held", "fit_base",
           "forward_select", "search_steps"]

BIC_THRESHOLD = -10.0
MAX_STEPS = 4
TIE_BIC = 10.0  # dBIC difference below which two candidates are indistinguishable
# Course instability (n1 < 0) lies beyond the ridge n1 = 0 that the stable Norrbin fit approaches
# as alpha r_max^2 grows (its linear share 1 / (1 + alpha r_max^2) goes from 1 to 0): it is fitted
# only when the stable fit has gone at least half way there (cubic >= linear damping at r_max).
CI_GATE = 1.0


def _signature_ok(cand: str, old: Fit, new: Fit, trials: list[Trial]) -> tuple[bool, str]:
    info = fx.EFFECTS[cand]
    if info.scope == "vessel" and len(trials) > 1:
        better = sum(float(en @ en) < float(eo @ eo) for en, eo in zip(new.resid, old.resid))
        if better < 0.5 * len(trials):
            return False, f"improves only {better} of {len(trials)} trials"
    if cand == "wave_yaw":
        per = new.params()["period_s"]
        hc = mean_half_cycle(trials)
        if np.isfinite(hc) and per > 0.25 * hc:
            return False, f"period {per:.1f} s is not well below the half-cycle {hc:.0f} s"
    if cand == "speed_loss" and not all(tr.speed_varies for tr in trials):
        return False, "the measured speed does not vary by more than its noise"
    return True, ""


def _candidates(spec: Spec, trials: list[Trial]) -> list[str]:
    """Candidates not yet in the model, cheapest first; speed loss only when the
    measured speed varies by more than its noise (otherwise it can only fit noise)."""
    out = []
    for name in fx.EFFECT_NAMES:
        info = fx.EFFECTS[name]
        if name in spec.effects or any(name in fx.EFFECTS[e].excludes or e in info.excludes
                                       for e in spec.effects):
            continue
        if name in ("nonlinear_damping", "course_instability") and len({tr.amp_deg for tr in trials}) < 2:
            continue  # its signature is the amplitude dependence: needs two rudder angles
        if info.needs_speed and not all(tr.speed_cells is not None and tr.speed_varies for tr in trials):
            continue
        if info.needs_wind and not all(tr.wind_load is not None for tr in trials):
            continue  # named only where the wind is logged (on every trial fitted on)
        out.append(name)
    cost = {"lti": 0, "ltv": 1, "cubic": 2}
    return sorted(out, key=lambda c: cost[Spec(spec.effects + (c,)).core])


@dataclass(frozen=True)
class _Tried:
    """One candidate of a selection step, fitted: its raw-residual dBIC and RSS reduction
    (before whitening), the fit, and whether its residual signature is seen (and why not)."""

    d_bic: float
    effect: str
    fit: Fit
    reduction: float
    signature_ok: bool
    why: str


@dataclass(frozen=True)
class _Scored(_Tried):
    """A candidate scored on the step's whitened residuals: d_bic and reduction are the
    whitened ones; rss_white is its whitened RSS, n_eff its effective sample size."""

    rss_white: float
    n_eff: float


def forward_select(trials: list[Trial], scale: dict, base: Fit, h: float,
            log: list | None = None) -> tuple[list[dict], Fit]:
    """Forward selection (module docstring). ``log`` (optional list) receives, per step,
    ``{candidate: (dBIC, whitened RSS reduction, fit)}`` of every candidate tried."""
    cur = base
    steps = []
    for _ in range(MAX_STEPS):
        tried = _try_candidates(cur, trials, scale, h)
        if not tried:
            break
        scored = _score_whitened(tried, cur, h)
        if log is not None:
            log.append({c.effect: (c.d_bic, c.reduction, c.fit) for c in scored})
        ok = [c for c in scored if c.d_bic < BIC_THRESHOLD and c.reduction >= MIN_RSS_REDUCTION
              and c.signature_ok]
        if not ok:
            break
        n_ref = min(c.n_eff for c in ok)
        score = {c.effect: n_ref * math.log(c.rss_white) + c.fit.k * math.log(n_ref) for c in ok}
        pick, new, refused, refused_order = _name_one(ok, score, trials, scale, h)
        if log is not None and refused:
            log[-1]["_refused"] = list(refused)
        if new is None:
            break
        d_bic, cand = pick.d_bic, pick.effect
        steps.append({"effect": cand, "fit": new, "before": cur, "d_bic": d_bic,
                      "candidates": {c.effect: round(c.d_bic, 1) for c in scored},
                      "scores": {e: round(v - score[cand], 1) for e, v in score.items()}, "refused": refused,
                      **({"drift_order": refused_order} if refused_order is not None else {})})
        cur = new
    return steps, cur


def _try_candidates(cur: Fit, trials: list[Trial], scale: dict, h: float) -> list[_Tried]:
    """A selection step's candidates (:func:`_candidates`), each fitted on top of ``cur`` with
    its raw-residual dBIC, RSS reduction and signature; a candidate with no start, a failed fit
    or a non-positive RSS is left out, course instability when the stable cubic of the step
    does not lean toward n1 = 0 (:data:`CI_GATE`)."""
    tried: list[_Tried] = []
    for cand in _candidates(cur.spec, trials):
        if cand == "course_instability":
            nb = next((t for t in tried if t.effect == "nonlinear_damping"), None)
            if nb is not None and nb.fit.params()["alpha_s2_deg2"] * scale["rmax"] ** 2 < CI_GATE:
                continue  # the stable cubic does not lean toward n1 = 0: no case for n1 < 0
        x0 = start_for(cand, cur, trials, h, scale["rmax"])
        if x0 is None:
            continue
        spec = Spec(cur.spec.effects + (cand,))
        try:
            new = fit_model(spec, trials, x0, scale, h, rss_ref=cur.rss)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            continue
        if not np.isfinite(new.rss) or new.rss <= 0:
            continue
        d_bic = new.n_eff * math.log(new.rss / cur.rss) + (new.k - cur.k) * math.log(new.n_eff)
        red = 1.0 - new.rss / cur.rss
        sig_ok, why = _signature_ok(cand, cur, new, trials)
        tried.append(_Tried(d_bic, cand, new, red, sig_ok, why))
    return tried


def _score_whitened(tried: list[_Tried], cur: Fit, h: float) -> list[_Scored]:
    """The step's candidates scored on whitened residuals, with one noise model for the step."""
    # Significance and ranking on whitened residuals, one noise model for the step
    # (from the current model; conservative): raw output-error residuals carry a
    # random walk from the integrated rudder-indicator noise, which a per-trial drift
    # or a speed scaling "explains" (sample archive: drift named with dBIC -70 on
    # clean data). Each candidate used to be scored with its own n_eff: against a poor
    # model n_eff ln(RSS_new/RSS_old) is dominated by n_eff, and four per-trial drifts
    # beat one neutral rudder angle by ~5800 only through a smaller lag-1 autocorrelation.
    q = noise_q(cur.resid, h)
    w_cur, _ = whiten(cur.resid, q)
    scored = []
    for c in tried:
        w_new, n_eff = whiten(c.fit.resid, q)
        n_eff = max(n_eff, c.fit.k + 2.0)
        d_bic = n_eff * math.log(w_new / w_cur) + (c.fit.k - cur.k) * math.log(n_eff)
        scored.append(_Scored(d_bic, c.effect, c.fit, 1.0 - w_new / w_cur, c.signature_ok, c.why,
                              w_new, n_eff))
    return scored


def _name_one(ok: list[_Scored], score: dict, trials: list[Trial], scale: dict,
              h: float) -> tuple[_Scored, Fit | None, list[tuple[str, str]], dict | None]:
    """The candidate a step names among the acceptable ``ok``: the best (:func:`_pick`) unless
    refused (:func:`_refusal`, :func:`_unsupported`), then the next. Returns the last pick, its
    fit (polished; None: every candidate refused), the refusals ``(effect, why)`` in order, and
    the drift order of a refused heading drift (or None)."""
    refused: list[tuple[str, str]] = []
    new: Fit | None = None  # the fit of the candidate named (None: none)
    refused_order = None
    while True:
        pick = _pick(ok, score)
        why = _refusal(pick, ok, trials)
        if why is None:
            new = pick.fit
            if not new.polished:  # scored on its coarse optimum: polish before reporting
                x0 = dict(zip(new.names, new.x[:len(new.names)]))
                x0.update({f"r0_{i}": float(new.x[len(new.names) + i]) for i in range(len(trials))})
                new = fit_model(new.spec, trials, x0, scale, h)
            why = _unsupported(pick.effect, new, trials)
        if why is None:
            return pick, new, refused, refused_order
        refused.append((pick.effect, why))
        if pick.effect == "heading_drift":
            refused_order = drift_order(pick.fit, trials)
        ok = [c for c in ok if c.effect != pick.effect]
        new = None
        if not ok:
            return pick, None, refused, refused_order


def _pick(ok: list[_Scored], score: dict) -> _Scored:
    """The candidate named at a step: the best common-n_eff score; within TIE_BIC of it the one
    with fewer parameters (so a per-trial effect is named before a vessel-level one only when
    it scores better by more than TIE_BIC = -BIC_THRESHOLD after its parameter count); course
    instability only when n1 < 0 fits better than n1 > 0 by more than TIE_BIC."""
    best = min(score[c.effect] for c in ok)
    close = [c for c in ok if score[c.effect] <= best + TIE_BIC]
    pick = min(close, key=lambda c: (c.fit.k, score[c.effect]))
    if pick.effect == "course_instability" and "nonlinear_damping" in score \
            and any(c.effect == "nonlinear_damping" for c in ok) \
            and score["course_instability"] > score["nonlinear_damping"] - TIE_BIC:
        # the two signs of Norrbin's linear term: course instability only when n1 < 0 fits
        # significantly better than n1 > 0 (the stable ship is the default)
        pick = next(c for c in ok if c.effect == "nonlinear_damping")
    return pick


#: a per-trial heading drift is refused when its values follow a vessel-level cause this closely
#: (|rank correlation| with the rudder angle, |correlation| with the trial's mean wind load)
ORDER_RHO = 0.8
MIN_ORDER_TRIALS, MIN_ORDER_AMPLITUDES = 5, 3  # with 2 amplitudes, 4 trials order by chance (1 in 3)
MIN_WIND_TRIALS = 4
AMPLITUDE_EFFECTS = ("nonlinear_damping", "course_instability")


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of ``x`` (ties: their mean rank), for Spearman's rank correlation."""
    order = np.argsort(x, kind="stable")
    r = np.empty(x.size)
    r[order] = np.arange(x.size, dtype=float)
    for v in np.unique(x):
        m = x == v
        r[m] = r[m].mean()
    return r


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / den if den > 0 else 0.0


def drift_order(fit: Fit, trials: list[Trial]) -> dict:
    """What a per-trial heading drift of ``fit`` orders with: Spearman's rank correlation of the
    drifts (as fitted, and signed by the first rudder side) with the rudder angle, Pearson's with
    the trial's mean wind load (where logged), and the trial and amplitude counts."""
    drift = np.array([float(fit.lin[i][1]) for i in range(len(trials))])  # after the offset
    amp = np.array([tr.amp_deg for tr in trials])
    side = np.array([tr.first_side for tr in trials], dtype=float)
    out: dict[str, int | float | bool] = {"n": len(trials), "amplitudes": int(np.unique(amp).size)}
    if len(trials) >= 3 and np.unique(amp).size >= 2:
        ra = _ranks(amp)
        rho = [_corr(_ranks(drift), ra), _corr(_ranks(drift * side), ra)]
        k = int(np.argmax(np.abs(rho)))
        out.update(rho_amplitude=rho[k], signed_by_side=bool(k == 1))
    loads = [tr.wind_load for tr in trials if tr.wind_load is not None]
    if len(loads) == len(trials) and len(trials) >= 3:
        out["r_wind"] = _corr(drift, np.array([float(np.mean(w)) for w in loads]))
    return out


def _unsupported(effect: str, fit: Fit, trials: list[Trial]) -> str | None:
    """Why an effect that fits significantly better is still not named: its fit leaves the ship
    (K or T at a bound of the search: the base dynamics degenerate), or the data do not determine
    its strength (no effect parameter, nor its identified combination with T, excludes no effect:
    seatrial.gaps.estimates). None: named."""
    from seatrial.gaps.estimates import estimates

    at = [nm for nm in ("K", "T") if nm in fit.at_bound]
    if at:
        return (f"its fit puts {' and '.join(at)} at the {fit.at_bound[at[0]]} bound of the search: the ship's "
                "own response degenerates there, which is no estimate of the effect")
    names = [q.name for q in fx.EFFECTS[effect].params]
    if not names:
        return None
    est = estimates(fit, trials)
    if any(est[nm]["identified"] or est[nm].get("at_bound") for nm in names):
        return None  # identified, or at a bound of the search (named with that caveat: docs "Bounds")
    if "alpha_s2_deg2" in names and est.get("alpha_over_T", {}).get("identified"):
        return None  # the cubic on its ridge: alpha/T is what the data determine
    return (f"the data do not determine its strength ({', '.join(names)}: the 95 % interval includes no effect "
            "or is open)")


def _refusal(pick: _Scored, ok: list[_Scored], trials: list[Trial]) -> str | None:
    """Why a per-trial heading drift (a catch-all of many parameters) is not named although it
    scores best, in favour of an acceptable vessel-level cause that explains its values: drifts
    ordered by the rudder angle are an amplitude dependence (Norrbin with n1 of either sign),
    drifts that follow the trial's mean wind load are the wind. None: named."""
    if pick.effect != "heading_drift":
        return None
    o = drift_order(pick.fit, trials)
    others = {c.effect for c in ok}
    if (o["n"] >= MIN_ORDER_TRIALS and o["amplitudes"] >= MIN_ORDER_AMPLITUDES
            and abs(o.get("rho_amplitude", 0.0)) >= ORDER_RHO and others & set(AMPLITUDE_EFFECTS)):
        signed = ", signed by the first side" if o["signed_by_side"] else ""
        return (f"its values order with the rudder angle (Spearman rank correlation {o['rho_amplitude']:+.2f} "
                f"over {o['n']} trials and {o['amplitudes']} angles{signed}): "
                "an amplitude dependence, named as the vessel-level effect instead")
    if o["n"] >= MIN_WIND_TRIALS and abs(o.get("r_wind", 0.0)) >= ORDER_RHO and "wind" in others:
        return (f"its values follow the trial's mean wind load (correlation {o['r_wind']:+.2f} over {o['n']} "
                "trials): the wind, named as the vessel-level effect instead")
    return None


@dataclass(frozen=True)
class SearchStep:
    """One accepted step of the selection, with what its rows and narrative need: the gaps
    after it (per trial), its parameters JSON and the per-trial parameters."""

    index: int
    effect: str
    info: fx.EffectInfo
    fit: Fit
    before: Fit
    d_bic: float
    candidates: dict
    gaps: dict
    params_json: dict
    per_trial: dict
    refused: list = field(default_factory=list)  # (per-trial effect, why) that scored better but were not named
    row: dict = field(default_factory=dict)  # its vessel-level model_gaps row (filled when the rows are built)


def fit_base(vt: VesselTrials) -> tuple[dict, Fit]:
    """The scales of the search (K, T from :func:`base_start`, the 98th-percentile yaw rate
    r_max [deg/s], L/U [s]) and the base first-order Nomoto fit on the fitted trials."""
    K0, T0 = base_start(vt.fitted, vt.L, vt.U, vt.h)
    rmax = max(float(np.percentile(np.abs(np.gradient(tr.heading, tr.t)), 98)) for tr in vt.fitted)
    rmax = max(rmax, 0.05)
    scale = {"K": K0, "T": T0, "rmax": rmax, "L_over_U": vt.L / vt.U}
    loads = [tr.wind_load for tr in vt.fitted if tr.wind_load is not None]
    if loads:  # the wind gain's search scale: 1 deg of rudder at the RMS wind load
        scale["wind_q_rms"] = float(np.sqrt(np.mean(np.concatenate(loads) ** 2)))
    base = fit_model(Spec(()), vt.fitted, {"K": K0, "T": T0}, scale, vt.h, max_nfev=60)
    return scale, base


def search_steps(vt: VesselTrials, scale: dict, base: Fit) -> tuple[list[SearchStep], Fit, list]:
    """The selection loop (:func:`forward_select`) from the base model; per accepted step its gaps
    and parameters. Returns the steps, the final fit and the log of every candidate tried."""
    sel_log: list = []
    raw, final = forward_select(vt.fitted, scale, base, vt.h, sel_log)
    steps = []
    for s, st in enumerate(raw, start=1):
        fit, name = st["fit"], st["effect"]
        info = fx.EFFECTS[name]
        pj = param_json(fit, [q.name for q in info.params] + ["K", "T"], vt.fitted)
        per_trial = {tr.trial_id: trial_params(fit, i, tr) for i, tr in enumerate(vt.fitted)}
        keep = dict(info.trial_params) | ({"wind_offset_deg": 1} if name == "wind" else {})
        if info.scope == "trial" or name == "wind":
            pj["per_trial"] = {tid: {k: v for k, v in d.items() if k in keep} for tid, d in per_trial.items()}
        gaps = trial_gaps(fit, vt.fitted)
        pj["concentration"] = concentration(vt.fitted, fit, gaps)
        pj["candidates"] = dict(st["candidates"])
        if st["refused"]:
            pj["refused"] = [{"effect": e, "why": w} for e, w in st["refused"]]
            if any(e == "heading_drift" for e, _ in st["refused"]) and "drift_order" in st:
                pj["refused_drift_order"] = st["drift_order"]
        if name == "heading_drift":
            pj["order"] = drift_order(fit, vt.fitted)
        steps.append(SearchStep(s, name, info, fit, st["before"], st["d_bic"], st["candidates"],
                           gaps, pj, per_trial, list(st["refused"])))
    return steps, final, sel_log


def evaluate_held(vt: VesselTrials, scale: dict, base: Fit, final: Fit,
                   steps: list[SearchStep]) -> list[tuple[Trial, dict, dict, np.ndarray, np.ndarray]]:
    """The trials not fitted on, evaluated with the base and the final model (their own r0
    and offset): per trial (trial, base gap, final gap, base model, final model)."""
    out = []
    for tr in vt.held:
        mb = evaluate(base, tr, vt.h, scale)
        mf = mb if not steps else evaluate(final, tr, vt.h, scale)
        out.append((tr, trial_gap(tr, mb), trial_gap(tr, mf), mb, mf))
    return out
