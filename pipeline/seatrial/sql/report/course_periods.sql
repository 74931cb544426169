-- K', T' per vessel, loading and month from course keeping, zigzags and both combined (view kt_periods), for the trend figure.
-- used by: seatrial.report.course_section.load
SELECT * FROM kt_periods ORDER BY vessel_id, loading NULLS FIRST, source, period
