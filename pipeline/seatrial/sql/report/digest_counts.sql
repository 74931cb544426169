-- The number of trials still in the archive and the number of vessels in the database.
-- used by: seatrial.report.run_digest.digest
SELECT (SELECT count(*) FROM trials WHERE in_archive), (SELECT count(*) FROM vessels)
