-- Hasegawa's J per vessel and speed constraint, with the ship's and the J-optimal autopilot (vessel-level scopes).
-- used by: seatrial.report.fleet_data.load_report_data
SELECT c.vessel_id, v.hull_form, c.speed_constraint AS constraint_name, c.scope, c.J, c.kp, c.kd,
       c.status, c.reason
FROM criterion AS c
JOIN vessels AS v ON v.vessel_id = c.vessel_id
WHERE c.scope IN ('vessel_optimal_autopilot', 'vessel_given_autopilot')
ORDER BY c.vessel_id, c.speed_constraint, c.scope
