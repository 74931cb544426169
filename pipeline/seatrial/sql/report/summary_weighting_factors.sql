-- The end-of-run summary's weighting factors (lambda) of Hasegawa's J, per vessel and speed constraint.
-- used by: seatrial.report.trace_data.summary_frames
SELECT * FROM weighting_factors ORDER BY vessel_id, speed_constraint
