"""The model-gap findings as a reader uses them (issue #24 item 4): per vessel and effect of its
chain, the fitted values (view ``gap_parameters``), the IMO failures of the vessel with the
effect's share of the failing overshoot (``physics.counterfactual``: the fitted model with and
without the effect, the trial's zigzag and first side) and whether the failure is explained
(the overshoot less that share is within the limit), and the action the effect suggests.
"""

from __future__ import annotations

import html
import math
from typing import Any

import pandas as pd

from seatrial.physics.imo import zigzag_label
from seatrial.report.fleet_data import ReportData, is_missing
from seatrial.report.html_blocks import esc

__all__ = ["ACTIONS", "IMO_COLUMNS", "NOT_THE_EFFECTS", "findings_block", "findings_table", "fitted_text",
           "inputs_by_vessel", "vessel_findings"]

#: what to do about each effect ({...} filled from the fit and the failing trial)
ACTIONS = {
    "neutral_rudder": ("Check the rudder indicator's zero against the rudder stock: an indicator offset of "
                       "{delta_r_deg:+.2f}° reads exactly like this neutral rudder angle. If the indicator is true, "
                       "the asymmetry is the ship's (propeller, hull, wind or current): repeat {repeat} to confirm "
                       "the margin on that side."),
    "nonlinear_damping": ("The yaw damping grows with the yaw rate: K and T from the 10/10 and 20/20 zigzags differ. "
                          "Use the K, T of the zigzag amplitude the question is about; a spiral test shows the "
                          "nonlinearity directly."),
    "course_instability": ("The model fits a course-unstable ship: run a direct or reverse spiral test to measure the "
                           "loop width before relying on K, T from zigzags."),
    "second_order": ("The response is second order (Nomoto T1, T2, T3): the first-order K, T are a fit, not the ship; "
                     "compare zigzags of one amplitude only."),
    "dead_time": ("The heading answers the rudder {tau_s:.1f} s late: check the time stamps of the rudder and "
                  "heading sentences (logger or steering-gear delay) before reading it as the ship's."),
    "speed_loss": ("The ship slows in the turns: log the speed through the water; K′ and T′ use the approach speed."),
    "heading_drift": ("The heading drifts in each trial (a per-trial catch-all; a current moves the track, not the "
                      "heading): log the wind with the trial, and repeat it the other way round or in calmer weather "
                      "to separate a wind or an asymmetry from a compass error."),
    "wind": ("The logged wind turns the ship (weather helm): compare K, T and the IMO margins of trials in light "
             "wind, or repeat the failing zigzag with the wind on the other side."),
    "wave_yaw": ("Wave-induced yaw is in the heading: filter it (the criterion's wave filter) or repeat in a calmer "
                 "sea."),
}


#: vessel-level rows of gap_parameters that are not the effect's own parameters: the base model's
#: K, T and their identified combinations (docs/model_gaps.md "Identified or not"), the normalised n1
NOT_THE_EFFECTS = ("K", "T", "K_over_T", "inv_T", "alpha_over_T", "n1")


def _interval_text(lo, hi, unit) -> str:
    if is_missing(lo) and is_missing(hi):
        return "no bound from the data"
    if is_missing(lo):
        return f"95 %: below {hi:.3g} {unit}".rstrip()
    if is_missing(hi):
        return f"95 %: above {lo:.3g} {unit}".rstrip()
    return f"95 %: {lo:.3g} to {hi:.3g} {unit}".rstrip()


def fitted_text(params: pd.DataFrame) -> str:
    """'delta_r_deg = +0.299 deg ± 0.00027' for the effect's own parameters (not K, T and their
    combinations); a parameter the data do not identify (issue #22 item 4) is given by its
    interval, never as value ± se."""
    parts = []
    r: Any  # a row of DuckDB's columns: pandas-stubs types each field as any scalar
    for r in params.itertuples():
        if r.parameter in NOT_THE_EFFECTS or is_missing(r.value):
            continue
        unit = r.unit or ""
        if isinstance(r.at_bound, str) and r.at_bound:
            txt = (f"{r.parameter} = {r.value:+.3g} {unit}".rstrip()
                   + f" (at the {r.at_bound} bound of the search: not identified)")
        elif not is_missing(ident := getattr(r, "identified", None)) and not bool(ident):
            txt = (f"{r.parameter} not identified ("
                   f"{_interval_text(getattr(r, 'interval_low', None), getattr(r, 'interval_high', None), unit)})")
        else:
            txt = f"{r.parameter} = {r.value:+.3g} {unit}".rstrip()
            if not is_missing(r.se):
                txt += f" ± {r.se:.2g}"
        parts.append(txt)
    return "; ".join(parts)


def _side(first_side) -> int:
    return -1 if str(first_side).lower().startswith("p") else 1


def _failures(imo: pd.DataFrame, vid: str) -> list[dict]:
    """The vessel's failing overshoots: trial, zigzag, which (1st, 2nd), measured, limit, side."""
    out = []
    d = imo[(imo["vessel_id"] == vid) & (imo["imo_pass"] == False)]  # noqa: E712 - a nullable column
    r: Any  # a row of DuckDB's columns: pandas-stubs types each field as any scalar
    for r in d.itertuples():
        for which, os_col, lim_col in (("first", "imo_first_overshoot_deg", "imo_first_limit_deg"),
                                       ("second", "imo_second_overshoot_deg", "imo_second_limit_deg")):
            o, lim = getattr(r, os_col), getattr(r, lim_col)
            if not is_missing(o) and not is_missing(lim) and o > lim:
                out.append({"trial_id": r.trial_id, "zigzag": zigzag_label(r.rudder_nominal_deg, r.trigger_nominal_deg),
                            "rudder_deg": float(r.rudder_nominal_deg), "trigger_deg": float(r.trigger_nominal_deg),
                            "first_side": _side(r.first_side), "side": "port" if _side(r.first_side) < 0 else "starboard",
                            "which": which, "overshoot_deg": float(o), "limit_deg": float(lim)})
    return out


#: the columns of view imo_results the findings read (:func:`_failures`)
IMO_COLUMNS = ["vessel_id", "trial_id", "imo_pass", "imo_first_overshoot_deg", "imo_first_limit_deg",
               "imo_second_overshoot_deg", "imo_second_limit_deg", "rudder_nominal_deg", "trigger_nominal_deg",
               "first_side"]


def inputs_by_vessel(data: ReportData) -> dict[str, tuple]:
    """The arguments of :func:`vessel_findings` / :func:`findings_block` of every vessel with a
    chain, by vessel id: its chain's steps > 0, its gap parameters, its failing IMO rows (only
    those columns the findings read, so a figure-cache key changes only with them)."""
    if data.gap_params is None or data.gaps is None or data.gaps.empty:
        return {}
    params = {str(k): g.reset_index(drop=True) for k, g in data.gap_params.groupby("vessel_id", sort=False)}
    imo = data.imo
    fail = imo.loc[imo["imo_pass"] == False, [c for c in IMO_COLUMNS if c in imo.columns]]  # noqa: E712 - nullable
    fails = {str(k): g.reset_index(drop=True) for k, g in fail.groupby("vessel_id", sort=False)}
    out: dict[str, tuple] = {}
    for key, chain in data.gaps[data.gaps["step"] > 0].groupby("vessel_id", sort=True):
        vid = str(key)  # a VARCHAR column's group key (pandas-stubs types it as any scalar)
        out[vid] = (chain.reset_index(drop=True), params.get(vid, data.gap_params.iloc[0:0]),
                    fails.get(vid, fail.iloc[0:0]), vid)
    return out


def vessel_findings(chain: pd.DataFrame, gap_params: pd.DataFrame, imo: pd.DataFrame, vid: str) -> list[dict]:
    """One vessel's findings, per effect of its chain: ``{step, effect, fitted, failures,
    action}``; ``failures``: each failing overshoot of the vessel with ``share_deg`` (the
    effect's share, None when not assessed), ``without_deg`` and ``explained``. A pure function
    of the vessel's rows (``chain``: its steps > 0; ``gap_params``, ``imo``: its rows of the
    views), so the run's workers compute it through the figure cache (``report.html``)."""
    from seatrial.physics.counterfactual import effect_overshoot_share

    step: Any  # a row of DuckDB's columns: pandas-stubs types each field as any scalar
    shares: dict[tuple, tuple[float, float] | None] = {}
    fails = _failures(imo, vid)
    rows = []
    for step in chain.itertuples():
        p = gap_params[(gap_params["vessel_id"] == vid) & (gap_params["step"] == step.step)]
        values = dict(zip(p["parameter"], p["value"]))
        K, T = values.get("K"), values.get("T")
        assessed = []
        for f in fails:
            share = None
            if K is not None and T is not None and not (math.isnan(K) or math.isnan(T)):
                # a pure function of the model and the zigzag: the vessel's failing trials of one
                # zigzag (a 10/10 of every trial) share one pair of simulations
                zz = (step.effect, K, T, tuple(sorted(values.items())), f["rudder_deg"], f["trigger_deg"],
                      f["first_side"])
                if zz not in shares:
                    try:
                        shares[zz] = effect_overshoot_share(step.effect, K, T, values, f["rudder_deg"],
                                                            f["trigger_deg"], f["first_side"])
                    except (ValueError, ArithmeticError):   # a zigzag the model does not complete
                        shares[zz] = None
                s = shares[zz]
                if s is not None:
                    share = s[0] if f["which"] == "first" else s[1]
            without = None if share is None else f["overshoot_deg"] - share
            assessed.append({**f, "share_deg": share, "without_deg": without,
                             "explained": bool(without is not None and without <= f["limit_deg"])})
        worst = fails[0] if fails else None
        repeat = (f"the failing {worst['zigzag']} to {worst['side']} ({worst['trial_id']})" if worst
                  else "a 20/20 zigzag to each side")
        fmt = {k: (v if v is not None and not (isinstance(v, float) and math.isnan(v)) else 0.0)
               for k, v in values.items()}
        try:
            action = ACTIONS.get(step.effect, "").format(repeat=repeat, **fmt)
        except (KeyError, ValueError):
            action = ACTIONS.get(step.effect, "")
        rows.append({"step": int(step.step), "effect": step.effect, "fitted": fitted_text(p),
                     "failures": assessed, "action": action})
    return rows


def findings_table(rows: list[dict]) -> str:
    """The findings table of one vessel (HTML): effect, fitted values, the failing trials with
    the effect's share of the failing overshoot, what to do."""
    body = []
    for f in rows:
        fails = []
        for x in f["failures"]:
            if x["share_deg"] is None:
                share = "the effect's share is not assessed for this effect"
            else:
                share = (f"the effect's share {x['share_deg']:+.2f}°, without it {x['without_deg']:.1f}°: "
                         + ("<b>explained</b> (it would pass)" if x["explained"] else "still over the limit"))
            fails.append(f'<li><span class="id">{esc(x["trial_id"])}</span> ({esc(x["zigzag"])} to '
                         f'{esc(x["side"])}): {esc(x["which"])} overshoot {x["overshoot_deg"]:.1f}° over the '
                         f'limit {x["limit_deg"]:.1f}°; {share}</li>')
        fail_html = f"<ul>{''.join(fails)}</ul>" if fails else "no IMO failure"
        body.append(f"<tr><td>{f['step']}</td><td>{esc(f['effect'])}</td><td>{esc(f['fitted'])}</td>"
                    f'<td class="text">{fail_html}</td><td class="text">{esc(f["action"])}</td></tr>')
    return ('<table class="findings"><thead><tr><th>step</th><th>effect</th><th>fitted values</th>'
            "<th>IMO failures and the effect's share</th><th>what to do</th></tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table>")


def findings_block(chain: pd.DataFrame, gap_params: pd.DataFrame, imo: pd.DataFrame, vid: str) -> str:
    """The page's findings of one vessel, ``<div id="findings-VID">`` with its table, or "" when
    its chain has no effect (:func:`vessel_findings`; drawn like a figure, through the cache)."""
    rows = vessel_findings(chain, gap_params, imo, vid)
    return f'<div id="findings-{html.escape(vid)}">{findings_table(rows)}</div>' if rows else ""
