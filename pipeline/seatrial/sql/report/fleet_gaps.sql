-- The vessel-level model-gap steps (trial_id ''): each effect added, the gap before and after it, delta BIC and the explanation.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT vessel_id, step, effect, model, gap_before_deg, gap_after_deg, overshoot_error_deg,
       period_error_s, delta_bic, explanation
FROM model_gaps WHERE trial_id = '' ORDER BY vessel_id, step
