-- The model-gap narrative of every vessel (the report keys it by vessel).
-- used by: seatrial.report.fleet_data.load_report_data
SELECT vessel_id, narrative FROM gap_narratives
