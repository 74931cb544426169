-- The column names of a table or view, in their order (an empty list when it does not exist).
-- param table: the table's name
-- used by: seatrial.report.fleet_data._columns
SELECT column_name FROM information_schema.columns WHERE table_name = $table ORDER BY ordinal_position
