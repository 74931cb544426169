-- The IMO MSC.137(76) zigzag check of every zigzag trial with its margins [deg], smallest margin first.
-- used by: seatrial.report.fleet_data.load_report_data
SELECT z.vessel_id, z.trial_id, z.rudder_nominal_deg, z.trigger_nominal_deg, t.first_side,
       z.imo_first_overshoot_deg, z.imo_first_limit_deg,
       z.imo_first_limit_deg - z.imo_first_overshoot_deg   AS first_margin_deg,
       z.imo_second_overshoot_deg, z.imo_second_limit_deg,
       z.imo_second_limit_deg - z.imo_second_overshoot_deg AS second_margin_deg,
       z.imo_pass, z.imo_reason, z.l_over_v_s
FROM zigzag_characteristics AS z
JOIN trials AS t ON t.vessel_id = z.vessel_id AND t.trial_id = z.trial_id
ORDER BY least(z.imo_first_limit_deg - z.imo_first_overshoot_deg,
               coalesce(z.imo_second_limit_deg - z.imo_second_overshoot_deg,
                        z.imo_first_limit_deg - z.imo_first_overshoot_deg)) NULLS LAST,
         z.vessel_id, z.trial_id
