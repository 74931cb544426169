-- The end-of-run summary's model-gap narratives, by vessel.
-- used by: seatrial.report.trace_data.summary_frames
SELECT vessel_id, narrative FROM gap_narratives ORDER BY vessel_id
