-- The first effect of each vessel's model gap (step 1) with its fitted parameters (view gap_parameters), the base model's own parameters left out.
-- used by: seatrial.report.run_digest._first_effects
SELECT g.vessel_id, g.effect, p.parameter, p.value, p.unit, p.at_bound, p.identified
FROM model_gaps AS g
LEFT JOIN gap_parameters AS p ON p.vessel_id = g.vessel_id AND p.step = g.step AND p.trial_id = ''
     AND p.parameter NOT IN ('K', 'T', 'K_over_T', 'inv_T', 'alpha_over_T', 'n1')
WHERE g.trial_id = '' AND g.step = 1
ORDER BY g.vessel_id, p.parameter
