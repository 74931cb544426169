-- The end-of-run summary's vessels: hull form, length, trials and zigzags still in the archive, rejected files.
-- used by: seatrial.report.trace_data.summary_frames
SELECT v.vessel_id, v.hull_form, v.lpp_m,
       count(t.trial_id) FILTER (WHERE t.in_archive) AS trials,
       count(t.trial_id) FILTER (WHERE t.kind = 'zigzag' AND t.in_archive) AS zigzags,
       (SELECT count(*) FROM files f WHERE f.vessel_id = v.vessel_id AND f.status = 'rejected') AS rejected
FROM vessels v LEFT JOIN trials t USING (vessel_id)
GROUP BY ALL ORDER BY v.vessel_id
