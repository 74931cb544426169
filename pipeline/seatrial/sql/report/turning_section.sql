-- Every turning test (view turning_trials) with what its track figure needs from turning_tests and its normalized Parquet path.
-- used by: seatrial.report.turning_report.load_turning
SELECT v.*, r.t_execute_s, r.psi0_deg, r.side AS side_sign, r.lpp_m, r.time_to_90_s, r.time_to_180_s,
       r.initial_turning_time_s, t.normalized_path
FROM turning_trials AS v
JOIN turning_tests AS r USING (vessel_id, trial_id)
JOIN trials AS t USING (vessel_id, trial_id)
ORDER BY v.vessel_id, v.trial_id
