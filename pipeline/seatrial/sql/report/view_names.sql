-- The names of the database's own views (sql/views/), so the report reads a view only where it exists.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT view_name FROM duckdb_views() WHERE NOT internal
