-- Each vessel's median K', T' (output-error fit, status ok) over its zigzag trials still in the archive, and their number.
-- used by: seatrial.report.run_digest.snapshot, seatrial.report.run_digest.digest
SELECT k.vessel_id, median(k.K_prime) AS K_prime, median(k.T_prime) AS T_prime, count(*) AS n
FROM kt_estimates AS k
JOIN trials AS t ON t.vessel_id = k.vessel_id AND t.trial_id = k.trial_id
WHERE k.method = 'output_error' AND k.status = 'ok' AND t.kind = 'zigzag' AND t.in_archive
GROUP BY k.vessel_id
