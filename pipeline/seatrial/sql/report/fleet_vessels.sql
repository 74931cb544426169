-- The report's vessel table: every vessel with its scale, its trial counts by kind and its first and last trial date.
-- slot lam = coalesce(v.scale_ratio, 1.0): the scale ratio lambda; 1.0 (full scale) for a database before schema 4, which has no vessels.scale_ratio (Python looks at the columns: a missing column cannot be a parameter)
-- used by: seatrial.report.fleet_data.load_report_data
SELECT v.vessel_id, v.name, v.hull_form, v.block_coefficient, v.lpp_m, v.speed_kn,
       {lam}                                                  AS scale_ratio,
       v.lpp_m * {lam}                                        AS lpp_full_scale_m,
       count(t.trial_id)                                      AS n_trials,
       count(t.trial_id) FILTER (WHERE t.kind = 'zigzag')      AS n_zigzags,
       count(t.trial_id) FILTER (WHERE t.kind = 'course_keeping') AS n_course_keeping,
       min(CAST(t.trial_date AS VARCHAR))                     AS first_date,
       max(CAST(t.trial_date AS VARCHAR))                     AS last_date
FROM vessels AS v
LEFT JOIN trials AS t ON t.vessel_id = v.vessel_id
GROUP BY ALL
ORDER BY v.hull_form, v.vessel_id
