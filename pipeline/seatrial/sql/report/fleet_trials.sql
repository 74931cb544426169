-- The report's trial list: every trial with its kind, date, loading condition, format and duration.
-- slot loading = CAST(t."loading" AS VARCHAR): the trials column of the loading condition (fleet_data.LOADING_COLUMNS: loading or loading_condition) as text, NULL::VARCHAR when the database has neither (Python looks at the columns: a column name cannot be a parameter)
-- used by: seatrial.report.fleet_data.load_report_data
SELECT t.vessel_id, t.trial_id, t.kind, CAST(t.trial_date AS VARCHAR) AS trial_date,
       {loading} AS loading, t.source_format, t.duration_s, t.in_archive
FROM trials AS t ORDER BY t.vessel_id, t.trial_id
