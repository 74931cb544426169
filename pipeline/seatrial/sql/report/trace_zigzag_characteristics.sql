-- One trial's zigzag_characteristics row (the IMO limits and verdict the trace shows); none for other records.
-- param vessel_id: the vessel
-- param trial_id: the trial
-- used by: seatrial.run.trace_command.make_trace
SELECT * FROM zigzag_characteristics WHERE vessel_id = $vessel_id AND trial_id = $trial_id
