-- The view j_ranking (both J's per vessel, ranked) by speed constraint and rank; read only where the view exists.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT * FROM j_ranking ORDER BY speed_constraint, rank
