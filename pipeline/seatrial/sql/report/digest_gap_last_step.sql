-- Each vessel's last vessel-level model-gap step (0: the first-order model was kept).
-- used by: seatrial.report.run_digest._first_effects
SELECT vessel_id, max(step) FROM model_gaps WHERE trial_id = '' GROUP BY vessel_id
