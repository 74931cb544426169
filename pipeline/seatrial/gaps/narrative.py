"""The narrative of the model-gap workflow (seatrial.gaps): the text for a naval architect.

The trials, the base model and where its gap concentrates, the measured speed, each step (its
parameters with their identification, the refit K and T, dBIC, what the effect means and its
causes in this setting, the gap after it), the remaining gap, the held trials, the speed-loss
verdict (docs/model_gaps.md). Every number comes from the ``model_gaps`` rows' parameters (the
base row's ``context``, each step's estimates and ``concentration``), so the text and the table
agree (issue #22 item 6); no parameter the data do not determine is printed as an estimate
(item 4): an estimate is ``value ± se`` or ``value (95 %: lo to hi)``, anything else says what is
known (an interval, a bound, the identified combination).
"""

from __future__ import annotations

import math

import numpy as np

from seatrial.gaps import causes
from seatrial.gaps.estimates import ridge
from seatrial.gaps.search import BIC_THRESHOLD, TIE_BIC, SearchStep
from seatrial.physics.gap_fit import ALPHA_R2_BOUNDS, MIN_RSS_REDUCTION
from seatrial.physics.gap_model import Trial

__all__ = ["asymmetry_text", "fmt_estimate", "fmt_param", "kt_text", "narrative_text", "speed_line",
           "speed_loss_verdict", "step_line"]

#: printed to 4 significant digits (K, T and their combinations; effect parameters by their se)
_FOUR_DIGITS = ("K", "T", "K/T", "1/T", "alpha/T")


def _g(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}"


def fmt_param(nm: str, v: float, se: float, at_bound: str | None = None, unit: str = "") -> str:
    """``name = value ± se unit`` (an identified estimate) or the at-bound wording."""
    if at_bound:  # where the search stopped: never printed as an estimate with an error
        return f"{nm} = {v:.4g} {unit} (at the {at_bound} bound of the search, not identified)".replace("  ", " ")
    mag = max(abs(v), abs(se) if np.isfinite(se) else 0, 1e-12)
    digits = max(2, 3 - int(math.floor(math.log10(mag))))
    return f"{nm} = {v:.{digits}g} ± {se:.2g} {unit}".rstrip() if np.isfinite(se) else f"{nm} = {v:.4g} {unit}"


def _interval(e: dict) -> str:
    """What the data say of a number they do not determine: its 95 % interval, one-sided where
    an end is open."""
    lo, hi = e.get("lo"), e.get("hi")
    lo_open, hi_open = e.get("lo_open", False), e.get("hi_open", False)
    if lo is None or hi is None or (lo_open and hi_open):
        return "no bound from the data"
    if lo_open:
        return f"95 %: below {_g(hi, 3)}"
    if hi_open:
        return f"95 %: above {_g(lo, 3)}"
    return f"95 %: {_g(lo, 3)} to {_g(hi, 3)}"


def fmt_estimate(nm: str, e: dict, label: str | None = None) -> str:
    """One parameter as the data determine it (module docstring)."""
    label = label or nm
    unit = e.get("unit", "")
    if e.get("at_bound"):
        return fmt_param(label, e["value"], float("nan"), e["at_bound"], unit)
    if e.get("identified"):
        if e.get("interval") == "profile":
            return f"{label} = {_g(e['value'])} {unit} ({_interval(e)})".replace("  ", " ")
        if label in _FOUR_DIGITS:
            return f"{label} = {e['value']:.4g} ± {e['se']:.2g} {unit}".rstrip()
        return fmt_param(label, e["value"], e["se"], None, unit)
    return f"{label} not identified ({_interval(e)} {unit})".replace("  ", " ").replace(" )", ")")


def _rho(est: dict, a: str, b: str) -> float:
    c = est.get("correlation", {})
    return float(c.get(f"{a},{b}", c.get(f"{b},{a}", 0.0)))


def kt_text(est: dict, record_s: float) -> str:
    """K and T as the data determine them: both identified and not on a ridge, as estimates;
    otherwise the rate form's K/T and 1/T with the correlation, and what an undetermined 1/T
    says of course stability (T much longer than the record: close to neutral stability)."""
    if "K" not in est or "T" not in est:
        return ""
    if not ridge(est, "K", "T") or "K_over_T" not in est:
        return f"{fmt_estimate('K', est['K'])}, {fmt_estimate('T', est['T'])}"
    parts = [fmt_estimate("K/T", est["K_over_T"]), fmt_estimate("1/T", est["inv_T"])]
    txt = ", ".join(parts) + f" (K and T separately not determined: correlation {_rho(est, 'K', 'T'):+.2f})"
    t = est["T"]
    lo = t.get("lo")
    if t.get("at_bound"):
        txt += f"; T at the {t['at_bound']} bound of the search"
    elif lo is not None and not t.get("lo_open") and lo > record_s:
        txt += (f"; T much longer than the record (T above {_g(lo, 3)} s, records of up to {record_s:.0f} s): "
                "the ship is close to neutral course stability")
    elif t.get("hi_open"):
        txt += (f"; T not bounded above by the data (above {_g(lo, 3)} s): 1/T may be 0, the ship close to neutral "
                "course stability" if lo is not None and lo > 0 else
                "; T not bounded above by the data: the ship may be close to neutral course stability")
    if est["K"].get("at_bound"):
        txt += f"; K at the {est['K']['at_bound']} bound of the search"
    return txt


def _combo_text(est: dict, name: str) -> str:
    """An effect parameter that is correlated with T: itself as far as it is determined, and its
    identified combination with T (alpha/T of the cubic)."""
    if (name == "alpha_s2_deg2" and "alpha_over_T" in est and ridge(est, "alpha_s2_deg2", "T")
            and est["alpha_over_T"].get("interval") != "bound"):
        return (f"{fmt_estimate(name, est[name])}; {fmt_estimate('alpha/T', est['alpha_over_T'])} "
                f"(correlation of alpha and T {_rho(est, 'alpha_s2_deg2', 'T'):+.2f})")
    return fmt_estimate(name, est[name])


def _trial_value(e: dict) -> str:
    """A per-trial value: ``v ± se`` when identified, else only its size bound."""
    if e.get("identified"):
        return f"{e['value']:.3g} ± {e['se']:.2g}"
    if e.get("se") is None or not np.isfinite(e.get("se", float("nan"))):
        return "not identified"
    return f"below {abs(e['value']) + 1.96 * e['se']:.2g} in size"


def _loop_text(pj: dict) -> str:
    w = pj.get("spiral_loop_half_width_deg", {})
    if w.get("value") is None or w.get("at_bound"):
        return "spiral loop not identified (alpha at the bound of the search)"
    se = w.get("se")
    ok = se is not None and se < abs(w["value"]) / 1.96
    r = pj["spiral_loop_yaw_rate_deg_s"]["value"]
    if not ok:
        return "linear damping n1 < 0 (normalised n1 = -1): its spiral loop's width not identified"
    return (f"linear damping n1 < 0 (normalised n1 = -1): predicted spiral loop over rudder "
            f"±{w['value']:.2f} ± {se:.2g}° about the neutral angle (width {w['width_deg']:.2f}°), "
            f"steady yaw rate ±{r:.2f} °/s at its centre")


def _fmt_speed(u: float) -> str:
    """A speed [m/s] to three significant digits, two decimals below 10 m/s (1.20, 8.05, 12.3)."""
    return f"{u:.2f}" if abs(u) < 10 else f"{u:.3g}"


def _scale_note(ctx: dict) -> str:
    return " at full scale" if abs(ctx.get("scale_ratio", 1.0) - 1.0) > 1e-12 else ""


def asymmetry_text(st: SearchStep, trials: list[Trial], ctx: dict) -> str:
    """What a fitted neutral rudder angle says, with the evidence of the straight approaches.

    A delta_r only says that equal port and starboard rudder do not give equal yaw. A ship
    that needs a rudder angle to go straight holds that angle in a steady straight approach;
    a ship that goes straight at zero rudder (and still turns more easily to one side, e.g.
    a one-sided course instability) does not."""
    e = st.params_json["delta_r_deg"]
    dr = e["value"]
    side = "port" if dr > 0 else "starboard"  # delta - delta_r: the response is biased away from +delta_r
    wind_logged = "windage" in ctx
    why = causes.asymmetry_causes(ctx["scale_ratio"], wind_logged, "wind" in st.fit.spec.effects)
    txt = (f"Port and starboard rudder do not give the same yaw: the response is that of a rudder offset "
           f"by {dr:+.2f}° (it turns more easily to {side}). This is an asymmetry; {why}.")
    app = [tr.approach for tr in trials if tr.approach.get("duration_s", 0.0) >= 10.0 and "rudder_deg" in tr.approach]
    if not app:
        return txt + " The straight approaches (under 10 s) are too short to tell them apart."
    a = float(np.mean([x["rudder_deg"] for x in app]))
    rate = float(np.max([abs(x["rate_deg_min"]) for x in app]))
    dur = float(np.min([x["duration_s"] for x in app]))
    tol = max(0.1, 0.3 * abs(dr))
    if abs(a - dr) <= tol and rate < 1.0:
        return txt + (f" The straight approaches ({len(app)} trials, ≥ {dur:.0f} s) were held with a mean "
                      f"rudder of {a:+.2f}°, heading steady (≤ {rate:.2f} °/min): consistent with a neutral "
                      "rudder angle (or an indicator offset of that size).")
    if abs(a) <= tol and abs(a - dr) > tol and rate < 1.0:
        return txt + (f" The ship went straight at zero rudder in the approaches (mean rudder {a:+.2f}°, "
                      f"heading steady, ≤ {rate:.2f} °/min, {len(app)} trials ≥ {dur:.0f} s), so it does not "
                      "need a rudder angle to go straight: what is seen is a port/starboard asymmetry of the "
                      "response (a one-sided course instability, or a yaw moment of the environment such as a "
                      "wind, rather than a neutral rudder angle).")
    return txt + (f" The straight approaches (mean rudder {a:+.2f}°, heading rate up to {rate:.2f} °/min) "
                  "do not settle which.")


def _wind_text(st: SearchStep, trials: list[Trial], ctx: dict) -> str:
    """The wind step: the rudder offset the wind acts as, per trial, and the fitted gain against
    the one the particulars predict (Blendermann 1994 with the leeway's hull moment)."""
    e = st.params_json["wind_gain_deg"]
    w = ctx.get("windage", {})
    offs = [d["wind_offset_deg"]["value"] for d in st.per_trial.values() if "wind_offset_deg" in d]
    txt = ("The logged apparent wind turns the ship: its yaw moment and the hull's moment at the leeway it "
           "causes act as a rudder offset that follows the wind's speed and angle along each record")
    if offs:
        pairs = [(st.per_trial[tr.trial_id]["wind_offset_deg"]["value"], tr.approach["wind"]["lateral_mps"])
                 for tr in trials if "wind" in tr.approach and "wind_offset_deg" in st.per_trial.get(tr.trial_id, {})]
        helm = bool(pairs) and all(o * lat > 0 for o, lat in pairs)
        txt += (f" (trial means {min(offs):+.2f} to {max(offs):+.2f}°; + = starboard rudder"
                + ("; the bow is turned toward the wind's side: weather helm)" if helm else ")"))
    txt += "."
    if w and e.get("identified"):
        g = e["value"]
        lo, hi = w["plausible_lo_deg"], w["plausible_hi_deg"]
        est_word = "estimated" if w["estimated"] else "from vessel.toml"
        txt += (f" The particulars predict a gain of {_g(w['gain_ur2_deg'], 3)} to {_g(w['gain_ur1_deg'], 3)} deg "
                f"(rudder inflow 2 to 1 times the ship's speed; windage {est_word}: A_L = {_g(w['lateral_m2'], 4)} m^2, "
                f"A_F = {_g(w['frontal_m2'], 4)} m^2), plausible {_g(lo, 3)} to {_g(hi, 3)} deg: ")
        if lo <= g <= hi:
            txt += "the fitted gain is within it, consistent with the wind."
        else:
            txt += ("the fitted gain is outside it: the wind's pattern fits, but its strength is not what the "
                    "particulars predict; the asymmetry is not explained by the wind alone.")
    return txt


def _refusal_text(st: SearchStep) -> str:
    if not st.refused:
        return ""
    return " " + " ".join(f"A per-trial {name.replace('_', ' ')} scored better but is not named first: {why}."
                          for name, why in st.refused)


def _gap_line(row: dict) -> str:
    """``heading RMS error x°, mean |overshoot error| y°, mean |period error| z s`` of a step's row."""
    s = f"heading RMS error {row['gap_after_deg']:.2f}°"
    if row.get("overshoot_error_deg") is not None:
        s += f", mean |overshoot error| {row['overshoot_error_deg']:.2f}°"
    if row.get("period_error_s") is not None:
        s += f", mean |period error| {row['period_error_s']:.1f} s"
    return s


def _concentration_text(c: dict) -> str:
    parts = []
    if "by_zigzag" in c:
        parts.append("by zigzag " + ", ".join(f"{k}: {v:.2f}°" for k, v in c["by_zigzag"].items()))
    if "by_first_side" in c:
        parts.append("by first side " + ", ".join(f"{k} first: {v:.2f}°" for k, v in c["by_first_side"].items()))
    if "by_rudder_side" in c:
        parts.append(f"by rudder side starboard {c['by_rudder_side']['starboard']:.2f}°, "
                     f"port {c['by_rudder_side']['port']:.2f}°")
    if "worst" in c:
        w = c["worst"]
        parts.append(f"worst: {w['trial_id']} half-cycle {w['half_cycle']} ({w['side']} rudder) {w['rms_deg']:.2f}°")
    return "; ".join(parts)


def speed_line(ctx: dict) -> str:
    """The measured speed, at full scale (and the model scale for a model test), and its change in
    the zigzags with its sign: a drop or a rise (a model that accelerates through the record)."""
    sp = ctx.get("speed") or {}
    groups = sp.get("by_rudder_deg") or {}
    if not groups:
        return ""
    big = max(max(v[1] for v in g.values()) for g in groups.values())
    if big < 0.02:  # steady within 2 %: nothing to say
        return ""

    def part(kind: str) -> str:
        out = []
        for a, g in sorted(groups.items(), key=lambda kv: float(kv[0])):
            if kind in g:
                lo, hi = (100 * g[kind][0], 100 * g[kind][1])
                out.append(f"{a}° zigzags {lo:.0f}–{hi:.0f} %" if round(lo) != round(hi) else f"{a}° zigzags {hi:.0f} %")
        return ", ".join(out)

    lo, hi = _fmt_speed(sp["approach_min_mps"]), _fmt_speed(sp["approach_max_mps"])
    app = f"{lo} m/s" if lo == hi else f"{lo}–{hi} m/s"
    scale = _scale_note(ctx)
    if scale:
        mlo, mhi = f"{sp['approach_min_model_mps']:.3g}", f"{sp['approach_max_model_mps']:.3g}"
        app += f"{scale} ({mlo} m/s at model scale)" if mlo == mhi else f"{scale} ({mlo}–{mhi} m/s at model scale)"
    changes = []
    if part("drop"):
        changes.append(f"it drops during the zigzags by {part('drop')} (10th percentile of its 30 s mean, over "
                       "the approach speed)")
    if part("rise"):
        zlo, zhi = _fmt_speed(sp["rising_zigzag_min_mps"]), _fmt_speed(sp["rising_zigzag_max_mps"])
        zs = f"{zlo} m/s" if zlo == zhi else f"{zlo}–{zhi} m/s"
        if scale:
            zs += (f"{scale} ({sp['rising_zigzag_min_model_mps']:.3g}–{sp['rising_zigzag_max_model_mps']:.3g} m/s "
                   "at model scale)")
        changes.append(f"it rises during the zigzags (the record speeds up after the approach: median speed in the "
                       f"zigzags {zs}) by {part('rise')} (90th percentile of its 30 s mean, over the approach speed)")
    return f"  Measured speed: approach {app}; " + "; ".join(changes) + "."


def speed_loss_verdict(ctx: dict, effects: list[str]) -> str:
    """Why a measured speed drop is (not) named as speed loss (``effects``: the effects named)."""
    groups = (ctx.get("speed") or {}).get("by_rudder_deg") or {}
    drops = [g["drop"][1] for g in groups.values() if "drop" in g]
    if not drops or max(drops) < 0.05 or "speed_loss" in effects:
        return ""
    big = max(drops)
    if not ctx.get("speed_varies"):
        return (f"  Speed loss not tried: the speed drops by up to {100 * big:.0f} %, but not in every "
                "trial by more than its noise.")
    res = ctx.get("speed_loss") or []
    if not res:
        return ""

    refused = {r["step"]: r["why"] for r in ctx.get("not_named", []) if r["effect"] == "speed_loss"}

    def why(d) -> str:  # the test of the workflow's choice this step failed
        if d["step"] in refused:
            return "not named: " + refused[d["step"]]
        fails = []
        if d["d_bic"] >= BIC_THRESHOLD:
            fails.append(f"ΔBIC not below {BIC_THRESHOLD:g}")
        if d["reduction"] < MIN_RSS_REDUCTION:
            fails.append(f"under the {100 * MIN_RSS_REDUCTION:.0f} % floor")
        return " and ".join(fails) or "another effect fitted better"

    txt = "; ".join(f"at step {d['step']}: ΔBIC {d['d_bic']:.1f}, {max(0.0, 100 * d['reduction']):.1f} % of the "
                    f"whitened RSS, exponent p = {d['exponent']:.2f} ({why(d)})" for d in res)
    head = (f"  Speed loss tried (K ∝ (U/U0)^p, T ∝ (U0/U)^p with the measured speed, p = 1 for constant "
            f"K', T'): {txt}. Not named: ")
    beaten = [d["step"] for d in res if why(d) == "another effect fitted better"]
    if beaten:
        return head + (f"it passed both tests at step {', '.join(map(str, beaten))}, but another effect fitted "
                       f"the same data better there; the speed drops by up to {100 * big:.0f} %, and these "
                       "data do not separate a speed-dependent K, T from the effect named instead.")
    return head + (f"the speed drops by up to {100 * big:.0f} %, but the yaw response does not follow the "
                   "speed as these scalings predict: the speed drop does not explain the gap.")


def _per_trial_text(st: SearchStep) -> str:
    tp = []
    for nm, unit in st.info.trial_params:
        if nm == "phase_deg":
            continue
        vals = [st.per_trial[tid][nm] for tid in st.per_trial]
        tp.append(f"{nm} per trial " + ", ".join(_trial_value(v) for v in vals) + f" {unit}")
    return "; ".join(tp)


def step_line(st: SearchStep, trials: list[Trial], ctx: dict) -> str:
    """The narrative line of one step: its parameters (as far as identified), the refit K and T,
    dBIC, a refused catch-all, the caveats, the effect's meaning and causes, the gap after it."""
    fit, name, info, pj = st.fit, st.effect, st.info, st.params_json
    par_txt = ", ".join(_combo_text(pj, q.name) for q in info.params)
    if name == "course_instability":
        par_txt += ", " + _loop_text(pj)
    if info.scope == "trial":
        par_txt = ", ".join([t for t in (par_txt, _per_trial_text(st)) if t])
    bounded = [q.name for q in info.params if q.name in fit.at_bound]
    unident = [q.name for q in info.params if not pj[q.name].get("identified") and q.name not in fit.at_bound]
    caveat = ""
    if bounded:
        caveat = (f" Named on a fit whose {', '.join(bounded)} is at the bound of the search: the model "
                  "with this effect fits significantly better, but the effect's strength is not identified.")
    elif unident:
        caveat = (f" The model with this effect fits significantly better, but its {', '.join(unident)} is not "
                  "identified on its own.")
    other = {"nonlinear_damping": "course_instability", "course_instability": "nonlinear_damping"}.get(name)
    if other and other in st.candidates and st.candidates[other] <= st.candidates.get(name, 0.0) + TIE_BIC:
        caveat += (f" The sign of the linear yaw damping is not identified: n1 > 0 (stable) and n1 < 0 "
                   f"(course-unstable) fit alike (ΔBIC {st.candidates['nonlinear_damping']:.1f} and "
                   f"{st.candidates['course_instability']:.1f}); "
                   + ("the stable one is reported." if name == "nonlinear_damping" else
                      "the unstable one fits better by the common-n_eff score."))
        if bounded:
            caveat += (" With the cubic at its bound, the linear term is under "
                       f"{100.0 / ALPHA_R2_BOUNDS[1]:.0f} % of the cubic damping at the largest measured yaw rate: "
                       "course stability is marginal.")
    elif other and other in st.candidates:
        caveat += (f" Course instability (n1 < 0) was tried and fits worse (ΔBIC {st.candidates[other]:.1f} against "
                   f"{st.candidates.get(name, 0.0):.1f}): these records do not show the ship unstable on its straight "
                   "course (an output-error fit of an unstable model over long records is poorly conditioned; a "
                   "spiral test would settle it).") if name == "nonlinear_damping" else ""
    elif other is not None and name == "nonlinear_damping":
        caveat += (" Course instability (n1 < 0) was not tried: the stable cubic does not lean toward n1 = 0 "
                   "(the gate of docs/model_gaps.md).")
    if name == "neutral_rudder":
        expl = asymmetry_text(st, trials, ctx)
    elif name == "wind":
        expl = _wind_text(st, trials, ctx)
    elif name == "heading_drift":
        drifts = [d["drift_deg_min"] for d in st.per_trial.values()]
        order = pj.get("order", {})
        amp = ""
        if order.get("amplitudes", 0) >= 3 and abs(order.get("rho_amplitude", 0.0)) >= 0.8:
            amp = (f" Its values still order with the rudder angle (Spearman rank correlation "
                   f"{order['rho_amplitude']:+.2f} over {order['n']} trials and {order['amplitudes']} angles): an "
                   "amplitude dependence that the model's cubic does not capture, not a disturbance of each trial.")
        expl = ("The measured heading drifts linearly in each trial (a per-trial catch-all)." + amp + " "
                + causes.drift_causes([e["value"] for e in drifts], [bool(e.get("identified")) for e in drifts],
                                      ctx["scale_ratio"], ctx["record_s"] / 60.0, "windage" in ctx,
                                      "wind" in fit.spec.effects))
    else:
        expl = info.explanation[0].upper() + info.explanation[1:] + "."
    return (f"Step {st.index}: {info.label} ({name}): {par_txt} "
            f"[refit{_scale_note(ctx)} {kt_text(pj, ctx['record_s'])}]; ΔBIC = {st.d_bic:.1f}."
            f"{_refusal_text(st)}{caveat} {expl} Gap after: {_gap_line(st.row)}.")


def _speed_source_text(ctx: dict) -> str:
    """Which L and U made K', T' of the narrative (the kt_estimates' speed: each trial's
    approach speed, docs/conventions.md §5)."""
    n, n_meas = ctx["n_speeds"], ctx["n_measured_speeds"]
    if ctx["U_source"] == "measured":
        if n == 1:
            how = "the trial's measured approach speed"
        else:
            how = f"the median approach speed of the {n} trials"
            if n_meas < n:
                how += f", {n - n_meas} of them at the nominal speed (not measured)"
    else:
        how = "the nominal vessel.toml speed: no trial has a measured approach speed"
    return f"L = {ctx['L_m']:.4g} m, U = {_fmt_speed(ctx['U_mps'])} m/s, {how}"


def _model_scale_text(ctx: dict, est: dict) -> str:
    """For a model test (lambda != 1; '' for a ship): the workflow ran at full scale, and K, T,
    L, U at model scale (Froude, physics.speed.full_scale_kt inverted)."""
    ms = ctx.get("model_scale")
    if not ms:
        return ""
    if ridge(est, "K", "T"):
        kt = f"K/T = {_g(ms['K_over_T'])} 1/s^2"
    else:
        kt = f"K = {ms['K']:.4g} 1/s, T = {ms['T']:.4g} s"
    return (f"; a model test (scale ratio {ctx['scale_ratio']:g}), analysed at full scale by Froude scaling: "
            f"at model scale {kt}, L = {ms['L_m']:.4g} m, U = {_fmt_speed(ms['U_mps'])} m/s")


def narrative_text(base_row: dict, steps: list[SearchStep], trials: list[Trial], skipped: list[str]) -> str:
    """The text for a naval architect, from the rows (module docstring): the trials, the base model
    and where its gap concentrates, the speed, each step, the remaining gap, the held trials, the
    speed-loss verdict, the end."""
    est = base_row["params"]
    ctx = est["context"]
    kp = (f"K' = {ctx['K_prime']:.2f}, T' = {ctx['T_prime']:.2f}; " if not ridge(est, "K", "T") else "")
    scale = ""
    if abs(ctx["scale_ratio"] - 1.0) > 1e-12:
        scale = (" Every K, T, time, rate and speed below is at full scale (Froude similarity: times and speeds "
                 f"× √{ctx['scale_ratio']:g}), model-scale values where said.")
    lines = [f"Vessel {base_row['vessel_id']}: {ctx['n_zigzags']} zigzag trial(s) ({', '.join(ctx['zigzags'])})."
             + scale,
             f"Base model: first-order Nomoto, {kt_text(est, ctx['record_s'])} ({kp}{_speed_source_text(ctx)})"
             f"{_model_scale_text(ctx, est)}; gap: {_gap_line(base_row)}.",
             f"  The gap concentrates {_concentration_text(est['concentration'])}."]
    sp_line = speed_line(ctx)
    if sp_line:
        lines.append(sp_line)
    lines += [step_line(st, trials, ctx) for st in steps]
    if steps:
        lines.append(f"  Remaining gap concentrates {_concentration_text(steps[-1].params_json['concentration'])}.")
    if ctx["n_held"]:
        lines.append(f"  Fitted on {ctx['n_fitted']} of {ctx['n_zigzags']} zigzags (both amplitudes and sides); "
                     f"the other {ctx['n_held']} evaluated with the final model: heading RMS error "
                     f"{ctx['held_rms_deg']:.2f}° (base model {ctx['held_base_rms_deg']:.2f}°).")
    sl = speed_loss_verdict(ctx, [st.effect for st in steps])
    if sl:
        lines.append(sl)
    last = len(steps) + 1
    for r in ctx.get("not_named", []):
        if r["step"] == last and r["effect"] != "speed_loss":
            lines.append(f"  Not named at step {last}: {r['effect']} fits significantly better, but {r['why']}.")
    lines.append("No further significant effect." if steps else
                 "No significant effect: the base model explains the trials within the noise "
                 "(no further significant effect).")
    if skipped:
        lines.append("Skipped: " + "; ".join(skipped))
    return "\n".join(lines)
