-- The fitted parameters of the vessel-level model-gap steps (view gap_parameters) with their standard error, interval and identifiability; read only where the view exists.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT vessel_id, step, effect, parameter, value, se, unit, at_bound, identified, interval_low, interval_high
FROM gap_parameters WHERE trial_id = '' ORDER BY vessel_id, step, parameter
