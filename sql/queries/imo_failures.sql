-- Zigzag trials failing IMO MSC.137(76): overshoot angles and limits [deg], margin over the limit, L/V [s]
WITH failed AS (
    SELECT c.vessel_id, c.trial_id, c.rudder_nominal_deg, c.trigger_nominal_deg,
           c.imo_first_overshoot_deg, c.imo_first_limit_deg,
           c.imo_second_overshoot_deg, c.imo_second_limit_deg,
           c.l_over_v_s, c.imo_reason
    FROM zigzag_characteristics AS c
    WHERE c.imo_pass = false
)
SELECT f.vessel_id, v.hull_form, f.trial_id,
       printf('%g/%g', f.rudder_nominal_deg, f.trigger_nominal_deg)  AS zigzag,
       f.imo_first_overshoot_deg  AS first_overshoot_deg,
       f.imo_first_limit_deg      AS first_limit_deg,
       f.imo_first_overshoot_deg - f.imo_first_limit_deg   AS first_margin_deg,
       f.imo_second_overshoot_deg AS second_overshoot_deg,
       f.imo_second_limit_deg     AS second_limit_deg,
       f.imo_second_overshoot_deg - f.imo_second_limit_deg AS second_margin_deg,
       f.l_over_v_s, f.imo_reason
FROM failed AS f
LEFT JOIN vessels AS v USING (vessel_id)
ORDER BY greatest(first_margin_deg, coalesce(second_margin_deg, first_margin_deg)) DESC, f.vessel_id, f.trial_id;
