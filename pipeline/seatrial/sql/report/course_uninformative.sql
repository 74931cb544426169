-- The course-keeping stretches that were not informative, with their length [min] and why.
-- used by: seatrial.report.course_section.load
SELECT vessel_id, trial_id, stretch, trial_date, round(duration_s / 60, 1) AS minutes, reason
FROM course_keeping_estimates WHERE verdict <> 'informative'
ORDER BY vessel_id, trial_date, trial_id, stretch
