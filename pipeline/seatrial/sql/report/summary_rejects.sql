-- The end-of-run summary's rejected files with their reason, by path.
-- used by: seatrial.report.trace_data.summary_frames
SELECT path, reason FROM files WHERE status = 'rejected' ORDER BY path
