-- One trial's K, T estimates, every method (the trace draws each model).
-- param vessel_id: the vessel
-- param trial_id: the trial
-- used by: seatrial.run.trace_command.make_trace
SELECT * FROM kt_estimates WHERE vessel_id = $vessel_id AND trial_id = $trial_id
