-- The end-of-run summary's K, T: every estimate (all methods) of the trials in the archive, with the zigzag angles, the IMO verdict, speed and scale.
-- used by: seatrial.report.trace_data.summary_frames
SELECT k.vessel_id, k.trial_id, t.rudder_nominal_deg AS d, t.trigger_nominal_deg AS trig, t.first_side, k.method,
       k.K, k.T, k.K_prime, k.T_prime, k.delta_r, k.status,
       c.imo_pass, k.speed_mps, t.approach_speed_source, k.K_full_scale, k.T_full_scale,
       v.scale_ratio
FROM kt_estimates k JOIN trials t USING (vessel_id, trial_id)
LEFT JOIN zigzag_characteristics c USING (vessel_id, trial_id)
LEFT JOIN vessels v USING (vessel_id)
WHERE t.in_archive ORDER BY k.vessel_id, k.trial_id, k.method
