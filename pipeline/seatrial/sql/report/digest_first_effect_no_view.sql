-- The first effect of each vessel's model gap (step 1) alone, in the columns of digest_first_effect.sql: for a database without the view gap_parameters.
-- used by: seatrial.report.run_digest._first_effects
SELECT vessel_id, effect, NULL, NULL, NULL, NULL, NULL FROM model_gaps
WHERE trial_id = '' AND step = 1
