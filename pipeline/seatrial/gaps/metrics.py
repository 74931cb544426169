"""The gap of a model (seatrial.gaps, docs/model_gaps.md "Method" 4), on the logged instants
(the fit grid is only for the optimiser): per trial the heading RMS error, per half-cycle (from
the rudder reversals) the RMS, overshoot-angle error and time of the heading extreme, period
errors from every second extreme, the worst half-cycle. Angles [deg], times [s].
"""

from __future__ import annotations

import numpy as np

from seatrial.physics.gap_model import Fit, Trial

__all__ = ["concentration", "half_cycle_metrics", "rms_all", "trial_gap", "trial_gaps"]

def half_cycle_metrics(tr: Trial, psi_model: np.ndarray) -> list[dict]:
    out = []
    n = tr.t_raw.size
    bounds = list(tr.hc_start) + [n]
    for i in range(len(tr.hc_start)):
        a, b = bounds[i], bounds[i + 1]
        if b - a < 3:
            continue
        s = int(tr.hc_side[i])
        # the heading extreme (overshoot of the previous swing) falls after the reversal:
        # in a half-cycle with rudder side s the heading is still swinging towards -s
        ym = -s * (tr.heading_raw[a:b] - tr.psi0)
        ys = -s * (psi_model[a:b] - tr.psi0)
        km, ks = int(np.argmax(ym)), int(np.argmax(ys))
        interior = i > 0 and 0 < km < b - a - 1 and 0 < ks < b - a - 1
        e = tr.heading_raw[a:b] - psi_model[a:b]
        out.append({
            "index": i + 1, "side": "starboard" if s > 0 else "port",
            "rms_deg": float(np.sqrt(np.mean(e ** 2))),
            "overshoot_meas_deg": float(ym[km] - tr.trigger_deg) if interior else None,
            "overshoot_error_deg": float(ys[ks] - ym[km]) if interior else None,
            "t_ext_meas": float(tr.t_raw[a + km]) if interior else None,
            "t_ext_model": float(tr.t_raw[a + ks]) if interior else None,
        })
    return out


def trial_gap(tr: Trial, psi_model: np.ndarray) -> dict:
    e = tr.heading_raw - psi_model
    hcs = half_cycle_metrics(tr, psi_model)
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


def trial_gaps(fit: Fit, trials: list[Trial]) -> dict[str, dict]:
    return {tr.trial_id: trial_gap(tr, m) for tr, m in zip(trials, fit.model_raw)}


def rms_all(fit: Fit) -> float:
    return fit.rms_raw



def concentration(trials: list[Trial], fit: Fit, gaps: dict) -> dict:
    """Where the gap of ``fit`` concentrates [deg, heading RMS error at the logged rate]: per zigzag
    (rudder/trigger label), per first side, per rudder side of the half-cycles, and the worst
    half-cycle (trial, index, side, RMS). Stored in the step's row; the narrative prints it."""
    from seatrial.physics.imo import zigzag_label

    by_amp: dict[tuple[float, float], list[np.ndarray]] = {}
    by_side: dict[int, list[np.ndarray]] = {}
    for tr, m in zip(trials, fit.model_raw):
        e = tr.heading_raw - m
        by_amp.setdefault((tr.amp_deg, tr.trigger_deg), []).append(e)
        by_side.setdefault(tr.first_side, []).append(e)

    def rms(es):
        c = np.concatenate(es)
        return float(np.sqrt(np.mean(c ** 2)))

    out: dict = {}
    if len(by_amp) > 1:
        out["by_zigzag"] = {zigzag_label(*a): rms(es) for a, es in sorted(by_amp.items())}
    if len(by_side) > 1:
        out["by_first_side"] = {("starboard" if s > 0 else "port"): rms(es)
                                for s, es in sorted(by_side.items(), reverse=True)}
    hcs = [(tid, h) for tid, g in gaps.items() for h in g["half_cycles"]]
    if hcs:
        side_rms = {}
        for s in ("starboard", "port"):
            v = [h["rms_deg"] for _, h in hcs if h["side"] == s]
            if v:
                side_rms[s] = float(np.sqrt(np.mean(np.square(v))))
        if len(side_rms) == 2:
            out["by_rudder_side"] = side_rms
        tid, h = max(hcs, key=lambda x: x[1]["rms_deg"])
        out["worst"] = {"trial_id": tid, "half_cycle": h["index"], "side": h["side"], "rms_deg": h["rms_deg"]}
    return out
