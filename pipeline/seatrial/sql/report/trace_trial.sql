-- One trial's row (its normalized Parquet, approach speed and warnings).
-- param vessel_id: the vessel
-- param trial_id: the trial
-- used by: seatrial.run.trace_command.make_trace
SELECT * FROM trials WHERE vessel_id = $vessel_id AND trial_id = $trial_id
