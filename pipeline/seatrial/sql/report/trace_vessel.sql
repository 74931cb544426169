-- One vessel's row (seatrial trace rebuilds its Vessel from it).
-- param vessel_id: the vessel
-- used by: seatrial.run.trace_command.make_trace
SELECT * FROM vessels WHERE vessel_id = $vessel_id
