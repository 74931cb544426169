-- The T' drift per year between dockings, per vessel and loading (view t_prime_trend).
-- used by: seatrial.report.course_section.load
SELECT * FROM t_prime_trend ORDER BY vessel_id, loading NULLS FIRST
