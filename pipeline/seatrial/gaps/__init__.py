"""Model-gap workflow per vessel (docs/conventions.md §6, issue #6).

1. Fit the base model, first-order Nomoto ``T r' + r = K delta`` (K, T shared by
   all the vessel's zigzag trials; per trial an initial yaw rate r0 and a heading
   offset), by output error: simulate with the measured rudder (exact FOH,
   seatrial.physics.nomoto) and minimise the heading error over all trials at once.
2. Measure the gap: heading RMS error, overshoot-angle errors and period errors,
   localised per half-cycle, per side (port/starboard first) and per amplitude.
3. Selection loop over the effects of :mod:`seatrial.physics.effects`: fit each
   candidate added to the current model (vessel-level parameters on all trials
   together, per-trial linear parameters projected out), keep the one with the
   lowest BIC if it is significant, refit, repeat until nothing significant is left.

Significance (false-positive control). Output-error residuals are autocorrelated
and even the true model leaves a random walk (the rudder-indicator noise
integrated through K), so a plain BIC names effects that are not there. Per step,
a local-level noise model (random walk + white, ratio from the variogram of the
current residual) whitens every candidate's residual (steady-state Kalman
innovations), and on those::

    dBIC = n_eff ln(RSS_new / RSS_old) + (k_new - k_old) ln(n_eff)

with n_eff from the innovations' lag-1 autocorrelation. An effect is accepted
when dBIC < ``BIC_THRESHOLD`` (-10, "very strong" on the Kass-Raftery scale), it
removes at least ``MIN_RSS_REDUCTION`` (5 %) of the whitened RSS, and its
predicted residual signature is seen (vessel-level effects must improve at least
half of the trials; wave-induced yaw must sit at a period well below the zigzag
half-cycle; speed loss needs a measured speed that varies). Accepted candidates
are ranked on one common n_eff; within ``TIE_BIC`` the one with fewer parameters
wins. Standard errors come from the Jacobian, inflated by sqrt(n / n_eff).

Parameters that end at a bound of their search (seatrial.physics.gap_fit.search_bounds:
nondimensional K', T', alpha r_max^2) are flagged ``at_bound`` in the parameters JSON
and in the narrative, never printed as estimates (docs/model_gaps.md "Bounds").

Cost (it runs nightly over the fleet): one 1 s fit grid with cell-mean rudder;
the Norrbin / speed-loss cores (an exponential integrator, a Python loop over
cells) searched on a coarse grid and scored on the common one; at most
``MAX_FIT_TRIALS`` zigzags fitted per vessel, the others evaluated with the final
model. docs/model_gaps.md has the measured thresholds, false-positive rate and times.

The package, by job: :mod:`seatrial.gaps.prepare` (trials on the fit grid, full scale, the trials
fitted on), :mod:`seatrial.gaps.metrics` (the gap), :mod:`seatrial.gaps.search` (base fit and
selection loop), :mod:`seatrial.gaps.rows` (``model_gaps`` rows), :mod:`seatrial.gaps.narrative`
(the text); :func:`vessel_gaps` here wires them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seatrial.gaps.metrics import concentration, rms_all, trial_gaps
from seatrial.gaps.narrative import narrative_text
from seatrial.gaps.prepare import MAX_FIT_TRIALS, prepare_vessel
from seatrial.gaps.rows import build_rows, on_frame, param_json, vessel_context
from seatrial.gaps.search import evaluate_held, fit_base, search_steps

__all__ = ["GapReport", "vessel_gaps"]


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


def vessel_gaps(vessel, trials) -> GapReport:
    """Model-gap workflow for one vessel.

    Parameters
    ----------
    vessel : seatrial.vessel.Vessel
        Its lpp_m [m] and speed_mps [m/s] give the starting grid.
    trials : list of (trial_id, frame, detection)
        Only zigzag trials are used (detection.kind == 'zigzag'); at most MAX_FIT_TRIALS of
        them, covering both amplitudes and sides, are fitted on, the others get the final
        model's gap (one row each at the last step); frame has t [s], heading_deg [deg],
        rudder_deg [deg, + = starboard], optionally yaw_rate_deg_s, speed_mps.

    Returns
    -------
    report : GapReport
        Rows for ``model_gaps``, narrative, simulations, effects, steps (fields on the
        ``GapReport`` dataclass; the rows' columns and units in docs/schema.md).

    Raises
    ------
    IdentificationError
        If no zigzag trial is usable.
    """
    vt = prepare_vessel(vessel, trials, MAX_FIT_TRIALS)
    scale, base = fit_base(vt)
    steps, final, sel_log = search_steps(vt, scale, base)
    held = evaluate_held(vt, scale, base, final, steps)
    base_gaps = trial_gaps(base, vt.fitted)
    sims = {tr.trial_id: {"base": on_frame(tr, base.model_raw[i]), "extended": on_frame(tr, final.model_raw[i])}
            for i, tr in enumerate(vt.fitted)}
    sims.update({tr.trial_id: {"base": on_frame(tr, mb), "extended": on_frame(tr, mf)}
                 for tr, _, _, mb, mf in held})
    base_json = param_json(base, None, vt.fitted)
    base_json["concentration"] = concentration(vt.fitted, base, base_gaps)
    base_json["context"] = vessel_context(vt, base, base_json, held, sel_log)
    rows = build_rows(vt, base, base_gaps, steps, final, held, MAX_FIT_TRIALS, base_json)
    vessel_rows = {r["step"]: r for r in rows if r["trial_id"] == ""}
    for st in steps:
        st.row.update(vessel_rows[st.index])
    base_row = dict(vessel_rows[0], params=base_json)
    out_steps = [{"step": 0, "effect": "base", "rms_deg": rms_all(base), "params": base_json}]
    out_steps += [{"step": st.index, "effect": st.effect, "rms_deg": rms_all(st.fit), "d_bic": st.d_bic,
                   "params": st.params_json, "candidates": st.candidates} for st in steps]
    return GapReport(rows=rows, narrative=narrative_text(base_row, steps, vt.fitted, vt.skipped),
                     simulations=sims, effects=tuple(st.effect for st in steps), steps=out_steps)
