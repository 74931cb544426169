-- Course-keeping K', T' beside the zigzag values, for the vessels with course-keeping stretches (view course_vs_zigzag).
-- used by: seatrial.report.course_section.load
SELECT * FROM course_vs_zigzag WHERE n_stretches > 0 ORDER BY vessel_id, loading NULLS FIRST
