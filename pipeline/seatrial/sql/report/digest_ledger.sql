-- The ledger: every file's path, sha256, configuration hash and status (the digest compares it before and after a run).
-- used by: seatrial.report.run_digest.snapshot, seatrial.report.run_digest._file_counts
SELECT path, sha256, config_hash, status FROM files
