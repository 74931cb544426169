-- K', T' (output-error fit, status ok) of every zigzag trial with its vessel, date, loading, zigzag angles, speed and full-scale K, T.
-- slot loading = CAST(t."loading" AS VARCHAR): the loading condition as text, as in fleet_trials.sql (NULL::VARCHAR without the column)
-- slot lam = coalesce(v.scale_ratio, 1.0): the scale ratio lambda, as in fleet_vessels.sql (1.0 before schema 4)
-- slot full_k = k.K_full_scale: the stored full-scale K; NULL before schema 4 (no kt_estimates.K_full_scale)
-- slot full_t = k.T_full_scale: the stored full-scale T; NULL before schema 4
-- slot speed = k.speed_mps: the speed U of K', T' [m/s]; NULL::DOUBLE before schema 4 (no kt_estimates.speed_mps)
-- (the slots exist because a column an older database lacks cannot be named; Python looks at the columns)
-- used by: seatrial.report.fleet_data.load_report_data
SELECT t.vessel_id, t.trial_id, v.hull_form, CAST(t.trial_date AS VARCHAR) AS trial_date,
       {loading} AS loading,
       z.rudder_nominal_deg, z.trigger_nominal_deg,
       k.K_prime, k.T_prime, k.K, k.T, {speed} AS speed_mps, {lam} AS scale_ratio,
       -- Froude scaling (docs/report.md): K / sqrt(lambda), T sqrt(lambda); the stored
       -- full-scale values when the identification wrote them
       coalesce({full_k}, k.K / sqrt({lam}))                  AS K_full_scale,
       coalesce({full_t}, k.T * sqrt({lam}))                  AS T_full_scale
FROM kt_estimates AS k
JOIN trials AS t ON t.vessel_id = k.vessel_id AND t.trial_id = k.trial_id
JOIN vessels AS v ON v.vessel_id = t.vessel_id
LEFT JOIN zigzag_characteristics AS z ON z.vessel_id = t.vessel_id AND z.trial_id = t.trial_id
WHERE k.method = 'output_error' AND k.status = 'ok' AND t.kind = 'zigzag'
  AND k.K_prime IS NOT NULL AND k.T_prime IS NOT NULL
ORDER BY v.hull_form, t.vessel_id, t.trial_id
