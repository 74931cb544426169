"""The ``model_gaps`` rows of the model-gap workflow (seatrial.gaps, docs/model_gaps.md "Method" 8):
the parameters JSON (``{name: {value, se, unit}}``, at-bound flags, the spiral loop of course
instability), the per-trial parameters, one vessel-level row and one row per fitted trial per step,
one row per held trial at the last step.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

import numpy as np

from seatrial.gaps.estimates import COMBINATIONS, Z95, estimates, identified
from seatrial.gaps.metrics import rms_all
from seatrial.physics import effects as fx
from seatrial.physics.gap_model import Fit, Trial

if TYPE_CHECKING:
    from seatrial.gaps.prepare import VesselTrials
    from seatrial.gaps.search import SearchStep

__all__ = ["build_rows", "on_frame", "param_json", "rows_for", "trial_params", "vessel_context"]

_UNITS = {"K": "1/s", "T": "s"}
for _e in fx.EFFECTS.values():
    for _p in _e.params:
        _UNITS[_p.name] = _p.unit


def param_json(fit: Fit, names: list[str] | None = None, trials: list[Trial] | None = None) -> dict:
    """``{name: {value, se, unit, ...}}`` of the fit's vessel-level parameters (``names``: a subset).

    With ``trials`` each entry is seatrial.gaps.estimates' (95 % interval ``lo``, ``hi`` from the
    Hessian or the profile likelihood, ``interval``, ``identified``), and the identified
    combinations K/T, 1/T, alpha/T and the ``correlation`` of the parameters are added. A parameter
    at a bound of its search has ``se: null``, ``at_bound: "lower" | "upper"`` (where the search
    stopped, not an estimate) and ``identified: false``. Course instability adds its normalised
    n1 = -1 and the spiral loop it predicts."""
    out = {}
    est = estimates(fit, trials) if trials is not None else None
    for j, nm in enumerate(fit.names):
        if names is None or nm in names:
            if est is not None:
                out[nm] = dict(est[nm])
                continue
            out[nm] = {"value": float(fit.x[j]), "se": float(fit.se[j]), "unit": _UNITS.get(nm, "")}
            if nm in fit.at_bound:
                out[nm]["se"] = None
                out[nm]["at_bound"] = fit.at_bound[nm]
    if est is not None:
        out.update({k: dict(est[k]) for k in COMBINATIONS if k in est})
        out["correlation"] = dict(est["correlation"])
    if "course_instability" in fit.spec.effects and (names is None or "alpha_s2_deg2" in names):
        out.update(_spiral_loop(fit))
    return out


def _spiral_loop(fit: Fit) -> dict:
    """The spiral loop of the course-unstable Norrbin model ``T r' + n1 r + n3 r^3 = K delta``.

    Steady turn: ``n1 r + n3 r^3 = K (delta - delta_r)``. For n1 < 0 < n3 the curve
    delta(r) has a local maximum at r = -r* and a minimum at +r*, r* = sqrt(-n1 / (3 n3)),
    of value -+(2/3) |n1| r* / K: for |delta - delta_r| < (2/3) |n1| sqrt(|n1| / (3 n3)) / K
    three steady turns exist (the middle one unstable) and the measured spiral test shows a
    hysteresis loop of that half-width (docs/model_gaps.md). With the fit's normalisation
    |n1| = 1, n3 = alpha: half-width (2/3) / (K sqrt(3 alpha)) [deg], yaw rate of the
    loop's stable branches at delta = delta_r: +-sqrt(1/alpha) [deg/s]."""
    p = fit.params()
    j_a, j_k = fit.names.index("alpha_s2_deg2"), fit.names.index("K")
    a, K = p["alpha_s2_deg2"], p["K"]
    ident = "alpha_s2_deg2" not in fit.at_bound and "K" not in fit.at_bound and a > 0
    out = {"n1": {"value": -1.0, "se": None, "unit": "-", "note": "normalised |n1| = 1: T r' - r + alpha r^3 = K delta"}}
    if a <= 0:
        out["spiral_loop_half_width_deg"] = {"value": None, "se": None, "unit": "deg",
                                             "note": "alpha at 0: no cubic, the loop is not bounded"}
        return out
    w = (2.0 / 3.0) / (K * math.sqrt(3.0 * a))
    rel = math.hypot(0.5 * fit.se[j_a] / a, fit.se[j_k] / K) if ident else float("nan")
    out["spiral_loop_half_width_deg"] = {"value": w, "se": (w * rel if ident else None), "unit": "deg",
                                         "width_deg": 2.0 * w}
    out["spiral_loop_yaw_rate_deg_s"] = {"value": 1.0 / math.sqrt(a), "se": None, "unit": "deg/s"}
    if not ident:
        out["spiral_loop_half_width_deg"]["at_bound"] = fit.at_bound.get("alpha_s2_deg2",
                                                                         fit.at_bound.get("K", "lower"))
    return out


def _lin_entry(value: float, se: float, unit: str) -> dict:
    """A per-trial (linear) parameter with its 95 % interval (exact for a linear parameter at the
    fit's nonlinear ones) and whether it is identified (the interval excludes zero)."""
    e: dict[str, object] = {"value": float(value), "se": float(se), "unit": unit}
    if np.isfinite(se):
        lo, hi = float(value - Z95 * se), float(value + Z95 * se)
        e["lo"], e["hi"] = lo, hi
        e["identified"] = identified(float(value), lo, hi)
    else:
        e["identified"] = False
    return e


def trial_params(fit: Fit, i: int, trial: Trial) -> dict:
    nv = len(fit.names)
    out = {"r0_deg_s": _lin_entry(fit.x[nv + i], fit.se[nv + i], "deg/s"),
           "heading_offset_deg": _lin_entry(fit.lin[i][0], fit.lin_se[i][0], "deg")}
    j = 1
    if "heading_drift" in fit.spec.effects:
        out["drift_deg_min"] = _lin_entry(fit.lin[i][j], fit.lin_se[i][j], "deg/min")
        j += 1
    if "wave_yaw" in fit.spec.effects:
        a, b = fit.lin[i][j], fit.lin[i][j + 1]
        amp = float(math.hypot(a, b))
        se = float(np.hypot(fit.lin_se[i][j], fit.lin_se[i][j + 1]) / math.sqrt(2))
        out["amplitude_deg"] = _lin_entry(amp, se, "deg")
        out["amplitude_deg"]["identified"] = bool(amp > Z95 * se)  # a size: zero excluded when above 1.96 se
        out["phase_deg"] = {"value": float(math.degrees(math.atan2(b, a))), "se": None, "unit": "deg"}
    if "wind" in fit.spec.effects and trial.wind_load is not None:  # the wind's mean rudder offset G mean(q)
        p = fit.params()
        j_g = fit.names.index("wind_gain_deg")
        q = float(np.mean(trial.wind_load))
        out["wind_offset_deg"] = _lin_entry(p["wind_gain_deg"] * q, abs(q) * float(fit.se[j_g]), "deg")
    return out


def _trial_context(tr: Trial) -> dict:
    """What the narrative says of a trial that is not a fitted parameter: its zigzag, first side,
    the straight approach and the speed change (seatrial.gaps.prepare.approach_summary), the wind."""
    out = {"rudder_deg": tr.amp_deg, "trigger_deg": tr.trigger_deg, "first_side": tr.first_side,
           "record_s": float(tr.t_raw[-1])}
    out.update({f"approach_{k}": v for k, v in tr.approach.items() if k != "wind"})
    if "wind" in tr.approach:
        out.update({f"wind_{k}": v for k, v in tr.approach["wind"].items()})
    return out



def rows_for(vessel_id, step, effect, fit, before, trials, gaps, gaps_before, d_bic, explanation,
              params_json, trial_extra=None):
    os_e = [g["overshoot_error_deg"] for g in gaps.values() if g["overshoot_error_deg"] is not None]
    pe = [g["period_error_s"] for g in gaps.values() if g["period_error_s"] is not None]
    worst = max(gaps.items(), key=lambda kv: kv[1]["rms_deg"])
    model = "+".join(("base",) + fit.spec.effects)
    rows = [{
        "vessel_id": vessel_id, "trial_id": "", "step": step, "effect": effect, "model": model,
        "parameters": json.dumps(params_json), "gap_before_deg": None if before is None else rms_all(before),
        "gap_after_deg": rms_all(fit),
        "overshoot_error_deg": float(np.mean(os_e)) if os_e else None,
        "period_error_s": float(np.mean(pe)) if pe else None,
        "worst_half_cycle": f"{worst[0]} {worst[1]['worst']}" if worst[1]["worst"] else None,
        "delta_bic": d_bic, "n_eff": fit.n_eff, "explanation": explanation,
    }]
    for i, tr in enumerate(trials):
        g = gaps[tr.trial_id]
        rows.append({
            "vessel_id": vessel_id, "trial_id": tr.trial_id, "step": step, "effect": effect, "model": model,
            "parameters": json.dumps({**trial_params(fit, i, tr),
                                      **({"trial": _trial_context(tr)} if trial_extra else {})}),
            "gap_before_deg": None if gaps_before is None else gaps_before[tr.trial_id]["rms_deg"],
            "gap_after_deg": g["rms_deg"], "overshoot_error_deg": g["overshoot_error_deg"],
            "period_error_s": g["period_error_s"], "worst_half_cycle": g["worst"],
            "delta_bic": None, "n_eff": None, "explanation": explanation,
        })
    return rows


def on_frame(tr: Trial, model: np.ndarray) -> np.ndarray:
    return np.interp(tr.t_frame, tr.t_raw, model)



def build_rows(vt: VesselTrials, base: Fit, base_gaps: dict, steps: list[SearchStep], final: Fit,
                held: list, cap: int, base_json: dict) -> list[dict]:
    """The ``model_gaps`` rows: the base model's (step 0), each step's, then one row per held trial
    at the last step (``cap``: the most trials fitted on, named in their explanation)."""
    vid = vt.vessel_id
    rows = rows_for(vid, 0, "base", base, None, vt.fitted, base_gaps, None, None,
                     "first-order Nomoto model T r' + r = K delta, K and T shared by all trials",
                     base_json, trial_extra=True)
    prev_gaps = base_gaps
    for st in steps:
        rows += rows_for(vid, st.index, st.effect, st.fit, st.before, vt.fitted, st.gaps, prev_gaps,
                          st.d_bic, st.info.explanation, st.params_json)
        prev_gaps = st.gaps
    last = len(steps)
    for tr, gb, gf, _, _ in held:
        rows.append({
            "vessel_id": vid, "trial_id": tr.trial_id, "step": last,
            "effect": steps[-1].effect if steps else "base",
            "model": "+".join(("base",) + final.spec.effects),
            "parameters": json.dumps({"evaluated_only": True, "trial": _trial_context(tr)}),
            "gap_before_deg": gb["rms_deg"] if steps else None, "gap_after_deg": gf["rms_deg"],
            "overshoot_error_deg": gf["overshoot_error_deg"], "period_error_s": gf["period_error_s"],
            "worst_half_cycle": gf["worst"], "delta_bic": None, "n_eff": None,
            "explanation": f"not fitted on (more than {cap} zigzags): the final model "
                           "with this trial's own r0 and offset",
        })
    return rows


def _speed_facts(trials: list[Trial], froude: float) -> dict:
    """The measured speed of the trials (full scale; ``froude`` = sqrt(lambda) for the model
    scale): the approach speeds, and per rudder angle the change during the zigzags, signed: a drop
    (1 - 10th percentile of the 30 s mean / approach speed) or a rise (90th percentile / approach
    speed - 1) when the speed ends above the approach (a model starting from rest)."""
    u0 = [tr.approach["speed_mps"] for tr in trials if "speed_mps" in tr.approach]
    if not u0:
        return {}
    out = {"approach_min_mps": min(u0), "approach_max_mps": max(u0), "froude": froude,
           "measured_approach": sum(1 for tr in trials if tr.approach.get("speed_is_approach"))}
    groups: dict[str, dict[str, list[float]]] = {}
    zig = []
    for tr in trials:
        a = tr.approach
        if "speed_drop" not in a:
            continue
        g = groups.setdefault(f"{tr.amp_deg:g}", {"drop": [], "rise": []})
        if a.get("speed_change", -1.0) < 0:  # the zigzags ran slower than the approach
            g["drop"].append(a["speed_drop"])
        else:
            g["rise"].append(a["speed_rise"])
            zig.append(a["speed_zigzag_mps"])
    out["by_rudder_deg"] = {k: {kk: [min(v), max(v)] for kk, v in g.items() if v} for k, g in groups.items()}
    if zig:  # the rising records' zigzag speed (median of the 30 s mean after the first execute)
        out["rising_zigzag_min_mps"], out["rising_zigzag_max_mps"] = min(zig), max(zig)
    if froude != 1.0:  # the same speeds at model scale (Froude: / sqrt(lambda))
        for k in [k for k in out if k.endswith("_mps")]:
            out[k.replace("_mps", "_model_mps")] = out[k] / froude
    return out


def vessel_context(vt: VesselTrials, base: Fit, base_json: dict, held: list, sel_log: list) -> dict:
    """The numbers the narrative prints that are not a fitted parameter of a step: the counts, the
    zigzags, L and U (and their source), K' and T', the model-scale values, the records' length,
    the held trials' gaps, the measured speed, the speed-loss candidate at every step, the windage.
    Stored in the base row's parameters (``context``), so the narrative and the table agree."""
    from seatrial.physics.imo import zigzag_label

    allt = vt.fitted + [h[0] for h in held]
    lam = vt.scale_ratio
    r = math.sqrt(lam)
    p = base.params()
    ctx: dict = {"n_zigzags": vt.n_zigzags, "n_fitted": len(vt.fitted), "n_held": len(held),
                 "zigzags": sorted({zigzag_label(tr.amp_deg, tr.trigger_deg) for tr in allt},
                                   key=lambda s: tuple(float(x) for x in s.split("/"))),
                 "scale_ratio": lam, "L_m": vt.L, "U_mps": vt.U, "U_source": vt.U_source,
                 "n_speeds": len(vt.speeds), "n_measured_speeds": sum(1 for _, s in vt.speeds.values() if s == "measured"),
                 "K_prime": p["K"] * vt.L / vt.U, "T_prime": p["T"] * vt.U / vt.L,
                 "record_s": max(float(tr.t_raw[-1]) for tr in vt.fitted)}
    ctx["record_min"] = ctx["record_s"] / 60.0
    if abs(lam - 1.0) <= 1e-12:  # a ship: the largest drift a gyrocompass within its standard shows
        from seatrial.gaps.causes import gyro_limit_deg_min

        ctx["gyro_limit_deg_min"] = gyro_limit_deg_min(ctx["record_min"])
    if abs(lam - 1.0) > 1e-12:
        ctx["model_scale"] = {"K": p["K"] * r, "T": p["T"] / r, "L_m": vt.L / lam, "U_mps": vt.U / r,
                              "K_over_T": p["K"] / p["T"] * lam, "inv_T": r / p["T"]}
    if held:
        g_b = [gb["rms_deg"] for _, gb, _, _, _ in held]
        g_f = [gf["rms_deg"] for _, _, gf, _, _ in held]
        ctx["held_rms_deg"] = float(np.sqrt(np.mean(np.square(g_f))))
        ctx["held_base_rms_deg"] = float(np.sqrt(np.mean(np.square(g_b))))
    ctx["speed"] = _speed_facts(vt.fitted, r)
    ctx["speed_loss"] = [{"step": i + 1, "d_bic": d["speed_loss"][0], "reduction": d["speed_loss"][1],
                          "exponent": float(d["speed_loss"][2].params()["exponent"])}
                         for i, d in enumerate(sel_log) if "speed_loss" in d]
    ctx["speed_varies"] = all(tr.speed_varies for tr in vt.fitted)
    ctx["not_named"] = [{"step": i + 1, "effect": e, "why": w} for i, d in enumerate(sel_log)
                        for e, w in d.get("_refused", [])]
    if vt.windage is not None and any(tr.wind_load is not None for tr in vt.fitted):
        w = vt.windage
        lo, hi = w.plausible_gain()
        ctx["windage"] = {"lateral_m2": w.lateral_m2, "frontal_m2": w.frontal_m2, "estimated": w.estimated,
                          "source": w.source, "ship_type": w.ship_type, "xv_prime": w.xv_prime,
                          "gain_ur1_deg": w.predicted_gain(1.0), "gain_ur2_deg": w.predicted_gain(2.0),
                          "plausible_lo_deg": lo, "plausible_hi_deg": hi}
    return ctx
