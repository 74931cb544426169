-- The number of trials still in the archive per vessel.
-- used by: seatrial.report.run_digest.digest
SELECT vessel_id, count(*) FROM trials WHERE in_archive GROUP BY vessel_id
