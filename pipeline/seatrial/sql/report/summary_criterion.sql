-- The end-of-run summary's J per vessel (vessel-level rows: trial_id NULL) with its three terms and the autopilot gains.
-- used by: seatrial.report.trace_data.summary_frames
SELECT vessel_id, scope, speed_constraint, J, J_course, J_rudder, J_rate, kp, kd
FROM criterion WHERE trial_id IS NULL ORDER BY vessel_id, scope, speed_constraint
