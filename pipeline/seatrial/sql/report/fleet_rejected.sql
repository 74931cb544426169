-- The rejected files of the ledger with their vessel and reason, by path.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT path, vessel_id, reason FROM files WHERE status = 'rejected' ORDER BY path
