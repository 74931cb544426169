-- One row per trial (in the archive) of the given vessels: format, samples, the output-error K', T' and status, the IMO verdict and margin, the warnings (the -vv debug lines).
-- param vessel_ids: the vessels the run analysed (a list of vessel ids)
-- used by: seatrial.report.run_digest.log_trial_details
SELECT t.vessel_id, t.trial_id, t.kind, t.source_format, t.n_samples, k.K_prime, k.T_prime, k.status,
       z.imo_pass, z.imo_margin_deg, t.warnings
FROM trials AS t
LEFT JOIN kt_estimates AS k ON k.vessel_id = t.vessel_id AND k.trial_id = t.trial_id
     AND k.method = 'output_error'
LEFT JOIN zigzag_trials AS z ON z.vessel_id = t.vessel_id AND z.trial_id = t.trial_id
WHERE t.in_archive AND t.vessel_id IN (SELECT unnest($vessel_ids))
ORDER BY t.vessel_id, t.trial_id
