-- Each vessel's J at constant speed with the ship's and with the J-optimal autopilot (view j_ranking).
-- used by: seatrial.report.run_digest.digest
SELECT vessel_id, J_given_autopilot, J_optimal_autopilot FROM j_ranking
WHERE speed_constraint = 'constant_speed'
