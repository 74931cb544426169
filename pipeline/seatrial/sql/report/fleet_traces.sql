-- The trials that have a rerun trace, with its path relative to the output folder.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT vessel_id, trial_id, kind, trace_path FROM trials
WHERE trace_path IS NOT NULL ORDER BY vessel_id, trial_id
