-- The ledger's files counted by role and status (the report's "files" table).
-- used by: seatrial.report.fleet_data.load_report_data
SELECT role, status, count(*) AS n FROM files GROUP BY role, status ORDER BY role, status
