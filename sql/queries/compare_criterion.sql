-- description: Hasegawa weights and J (records, given and J-optimal autopilot) per vessel, compared across hull forms
WITH weights AS (
    SELECT vessel_id, "constraint", lambda1, lambda2, lambda3, estimated_inputs
    FROM weighting_factors
),
per_record AS (
    SELECT vessel_id, "constraint",
           median(J) FILTER (WHERE variant = 'raw') AS J_record_raw_median,
           median(J) FILTER (WHERE variant = 'wave_filtered') AS J_record_filtered_median,
           count(*) FILTER (WHERE variant = 'raw') AS n_records
    FROM criterion
    WHERE scope = 'record' AND status = 'ok'
    GROUP BY vessel_id, "constraint"
),
predicted AS (
    SELECT vessel_id, "constraint",
           max(J)  FILTER (WHERE scope = 'vessel_given_autopilot')   AS J_given_autopilot,
           max(J)  FILTER (WHERE scope = 'vessel_optimal_autopilot') AS J_optimal_autopilot,
           max(kp) FILTER (WHERE scope = 'vessel_optimal_autopilot') AS kp_optimal,
           max(kd) FILTER (WHERE scope = 'vessel_optimal_autopilot') AS kd_optimal
    FROM criterion
    WHERE scope <> 'record' AND status = 'ok'
    GROUP BY vessel_id, "constraint"
)
SELECT v.hull_form, v.vessel_id, v.block_coefficient, v.lpp_m, w."constraint",
       w.lambda1, w.lambda2, w.lambda3, w.lambda2 / w.lambda1 AS lambda2_over_lambda1,
       p.J_given_autopilot, p.J_optimal_autopilot, p.kp_optimal, p.kd_optimal,
       r.J_record_raw_median, r.J_record_filtered_median, r.n_records, w.estimated_inputs
FROM vessels AS v
JOIN weights AS w USING (vessel_id)
LEFT JOIN predicted AS p USING (vessel_id, "constraint")
LEFT JOIN per_record AS r USING (vessel_id, "constraint")
ORDER BY v.hull_form, v.block_coefficient, v.vessel_id, w."constraint";
