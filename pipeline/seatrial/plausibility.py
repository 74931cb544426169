"""Plausibility of a trial's K, T estimates: what turns an estimate that converged into one that
is not ok (issue #21 item 5, issue #26 item 5). Pure functions on the ``kt_estimates`` rows of
seatrial.identify; each rule has its data check in sql/checks/ (the same numbers; a test keeps
them equal), so a run that stores an ok row breaking a rule says so in its exit code.

Rules (docs/conventions.md §5 "Plausibility"):

1. **Methods disagree beyond their documented accuracy.** journee_quick against the exact
   method (output_error, else exact_match): its K more than QUICK_TOLERANCE[0] or its T more
   than QUICK_TOLERANCE[1] away (docs/journee_accuracy.md: the quick method's worst errors on
   noise-free first-order zigzags are 18.1 % in K and 67 % in T): the quick row is not ok.
   exact_match against output_error: both exact for a first-order ship (docs/journee_accuracy.md:
   exact_match 0.04 %; output_error's fit is exact by construction), so where they differ by more
   than EXACT_TOLERANCE (their measured spread on real model zigzags, 37 %) the first-order model
   does not describe the record and neither can be singled out: both rows are not ok, and
   journee_quick with them (no reference left; check ``kt_methods_agree``).
2. **K'/T' against the hull's particulars** (seatrial.physics.hull_regression): beyond
   PREDICTION_FACTOR either way, not ok (check ``kt_prime_predicted``).
3. **A speed in the wrong unit** (seatrial.physics.speed.unit_mismatch): K', T' of a measured
   speed that is the nominal one times a unit factor are not ok (check ``kt_speed_units``).
4. **A hole in the zigzag** longer than seatrial.segment.MAX_HOLE_PERIOD_FRACTION of its period:
   the estimates whose data span it are not ok (output_error always: it fits the whole window;
   journee_quick and exact_match when it lies in the periods they use; check ``kt_no_hole``).
5. **The speed changes over the fitted window** (seatrial.segment.relative_change, the trend of
   the measured speed from the first execute to the end): a rise beyond SPEED_RISE_FLAG (the
   model still accelerating: its approach speed is not the speed of its response) or a fall beyond
   SPEED_FALL_FLAG (more than a zigzag's own speed loss: 38 % in the MARIN 20/20s) flags every
   row; the rows stay ok.
"""

from __future__ import annotations

import math

import numpy as np

from seatrial.physics.hull_regression import prediction_reason, vessel_kt_ratio

#: journee_quick's worst |error| of K and T in docs/journee_accuracy.md (18.1 %, 67.0 %), rounded up [-]
QUICK_TOLERANCE = (0.20, 0.70)
#: exact_match and output_error differ by more than this in K or T: not a first-order record [-].
#: Both are exact on first-order data (docs/journee_accuracy.md); on the real KVLCC2 model zigzags
#: they differ by up to 37 % (HSVA 10/1: the full hull's non-linear yaw at a small trigger), the
#: MARIN 20/20s by 3 %
EXACT_TOLERANCE = 0.40
#: flags of the speed's trend over the fitted window [-] (module docstring, rule 5)
SPEED_RISE_FLAG = 0.10
SPEED_FALL_FLAG = -0.50
_VALUES = ("K", "T", "delta_r", "K_prime", "T_prime", "K_se", "T_se", "delta_r_se", "rms_heading_deg",
           "K_full_scale", "T_full_scale")


def demote(row: dict, reason: str) -> dict:
    """``row`` not ok: status 'implausible', ``reason``, values cleared (as identify's own).

    Parameters
    ----------
    row : dict
        A ``kt_estimates`` row (seatrial.identify).
    reason : str
        The reason stored with it ("implausible: ...").

    Returns
    -------
    row : dict
        A copy with status 'implausible', the reason and K, T, delta_r, K', T', their standard
        errors, the rms and the full-scale K, T set to None; ``row`` itself when it was not ok.
    """
    if row.get("status") != "ok":
        return row
    out = dict(row, status="implausible", reason=reason)
    for k in _VALUES:
        if k in out:
            out[k] = None
    return out


def _rel(a, b) -> float:
    return abs(float(a) / float(b) - 1.0) if b else math.inf


def methods_disagree(rows: list[dict]) -> dict[str, str]:
    """method -> why it is not ok, by rule 1 of the module docstring.

    Parameters
    ----------
    rows : list of dict
        The ``kt_estimates`` rows of one trial (K [1/s], T [s]); only the ok ones are compared.

    Returns
    -------
    reasons : dict of str to str
        Method name -> the reason it is not ok ("implausible: ..."); empty when the methods agree.
    """
    by = {r["method"]: r for r in rows if r.get("status") == "ok"}
    out: dict[str, str] = {}
    em, oe, jq = by.get("exact_match"), by.get("output_error"), by.get("journee_quick")
    if em is not None and oe is not None:
        dk, dt = _rel(em["K"], oe["K"]), _rel(em["T"], oe["T"])
        if dk > EXACT_TOLERANCE or dt > EXACT_TOLERANCE:
            why = (f"implausible: exact_match (K {em['K']:.4g} 1/s, T {em['T']:.4g} s) and output_error (K "
                   f"{oe['K']:.4g} 1/s, T {oe['T']:.4g} s) differ by {100 * dk:.0f} % in K and {100 * dt:.0f} % in T, "
                   f"beyond {100 * EXACT_TOLERANCE:g} %: both are exact for a first-order ship, so the record "
                   f"is not one (docs/journee_accuracy.md)")
            out["exact_match"] = out["output_error"] = why
    ref = oe if oe is not None and "output_error" not in out else em if em is not None and "exact_match" not in out \
        else None
    if jq is not None and ref is not None:
        dk, dt = _rel(jq["K"], ref["K"]), _rel(jq["T"], ref["T"])
        if dk > QUICK_TOLERANCE[0] or dt > QUICK_TOLERANCE[1]:
            out["journee_quick"] = (
                f"implausible: journee_quick K {jq['K']:.4g} 1/s, T {jq['T']:.4g} s differ from {ref['method']}'s "
                f"{ref['K']:.4g} 1/s, {ref['T']:.4g} s by {100 * dk:.0f} % and {100 * dt:.0f} %, beyond the "
                f"quick method's documented accuracy ({100 * QUICK_TOLERANCE[0]:g} % in K, "
                f"{100 * QUICK_TOLERANCE[1]:g} % in T; docs/journee_accuracy.md)")
    elif jq is not None and em is not None and oe is not None and "output_error" in out:
        out["journee_quick"] = ("implausible: no first-order reference to check journee_quick against "
                                "(exact_match and output_error disagree)")
    return out


def speed_trend(t, speed_mps, t_from: float) -> float:
    """Relative change of the measured speed over t >= ``t_from`` [-] (NaN without speed)."""
    from seatrial.segment import relative_change

    t = np.asarray(t, dtype=float)
    s = np.asarray(speed_mps, dtype=float)
    sel = t >= t_from
    return relative_change(t[sel], s[sel])


def check_estimates(rows: list[dict], detection, vessel, frame) -> list[dict]:
    """The rows of one trial after the rules of the module docstring (in its order).

    Parameters
    ----------
    rows : list of dict
        The trial's ``kt_estimates`` rows (seatrial.identify.identify_trial).
    detection : Detection
        The trial's detection: ``speed_unit_problem``, ``hole_at_s`` [s], ``characteristics``
        (``t_first_execute_s`` [s], ``flags``), the periods used, ``approach_speed_mps`` [m/s].
    vessel : Vessel or None
        Its particulars give the predicted K'/T' ratio (seatrial.physics.hull_regression); None:
        rule 2 not applied.
    frame : pandas.DataFrame or None
        Canonical frame (``t`` [s], ``speed_mps`` [m/s]) for the speed trend of rule 5.

    Returns
    -------
    rows : list of dict
        Copies of the rows, demoted (:func:`demote`) or flagged by the rules, each with
        ``kt_ratio_predicted`` [-] added (columns and units in
        ``sql/schema/022_kt_estimates.sql``).
    """
    rows = [dict(r) for r in rows]
    ratio = vessel_kt_ratio(vessel) if vessel is not None else None
    for r in rows:
        r["kt_ratio_predicted"] = ratio
    unit = getattr(detection, "speed_unit_problem", None)
    hole_at = getattr(detection, "hole_at_s", None)
    hole_why = None
    if hole_at is not None:
        hole_why = next((f for f in str((detection.characteristics or {}).get("flags") or "").split("; ")
                         if f.startswith("a hole of")), "a hole in the zigzag")
    used = _used_span(detection)
    out = []
    for r in rows:
        if r.get("status") == "ok" and unit:
            r = demote(r, f"implausible: K', T' with a speed in the wrong unit: {unit}")
        if r.get("status") == "ok" and hole_at is not None:
            if r["method"] == "output_error" or (used is not None and used[0] <= hole_at <= used[1]):
                r = demote(r, f"implausible: {hole_why}")
        out.append(r)
    for method, why in methods_disagree(out).items():
        out = [demote(r, why) if r["method"] == method else r for r in out]
    out = [demote(r, reason) if (reason := prediction_reason(r.get("K_prime"), r.get("T_prime"), ratio)) else r
           for r in out]
    ch = getattr(detection, "characteristics", None) or {}
    t_ex = ch.get("t_first_execute_s")
    if frame is not None and "speed_mps" in frame.columns and t_ex is not None:
        trend = speed_trend(frame["t"].to_numpy(dtype=float), frame["speed_mps"].to_numpy(dtype=float), t_ex)
        if math.isfinite(trend) and (trend > SPEED_RISE_FLAG or trend < SPEED_FALL_FLAG):
            what = "rose" if trend > 0 else "fell"
            flag = (f"the measured speed {what} {100 * trend:+.0f} % over the fitted window (flagged beyond "
                    f"{100 * SPEED_RISE_FLAG:+g} % / {100 * SPEED_FALL_FLAG:+g} %): K', T' use the approach speed "
                    f"{getattr(detection, 'approach_speed_mps', math.nan):.3g} m/s")
            for r in out:
                r["flags"] = "; ".join(x for x in (r.get("flags"), flag) if x)
    return out


def _used_span(detection) -> tuple[float, float] | None:
    """(start, end) [s] of the periods the characteristics use (trigger crossing 2k-1 to 2k+1)."""
    ch = getattr(detection, "characteristics", None) or {}
    used = [int(p) for p in str(ch.get("periods_used") or "").split(",") if p.strip()]
    rows = {r["reversal"]: r for r in getattr(detection, "periods", []) or []}
    if not used:
        return None
    a, b = rows.get(2 * min(used) - 1, {}).get("t_trigger_s"), rows.get(2 * max(used) + 1, {}).get("t_trigger_s")
    if a is None:
        return None
    return float(a), float(b) if b is not None else math.inf


__all__ = ["check_estimates", "demote", "methods_disagree"]
