-- Record a trial's trace: its path relative to the output folder, in trials.trace_path (a write: under the run lock).
-- param trace_path: OUT/traces/<vessel>/<trial>.rrd relative to OUT
-- param vessel_id: the vessel
-- param trial_id: the trial
-- used by: seatrial.run.trace_command.make_trace
UPDATE trials SET trace_path = $trace_path WHERE vessel_id = $vessel_id AND trial_id = $trial_id
