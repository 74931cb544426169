-- Whether a table or view exists: its count in information_schema.tables (0 or 1).
-- param table: the table's or view's name
-- used by: seatrial.report.fleet_data._has_table, seatrial.report.turning_report.load_turning
SELECT count(*) FROM information_schema.tables WHERE table_name = $table
