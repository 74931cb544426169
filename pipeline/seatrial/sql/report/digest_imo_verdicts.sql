-- Each vessel's IMO zigzag verdict (view vessel_imo_verdict) with its worst margin and trial, worst margin first.
-- used by: seatrial.report.run_digest.digest
SELECT vessel_id, verdict, worst_margin_deg, worst_trial_id, worst_zigzag, n_failed, n_zigzags
FROM vessel_imo_verdict ORDER BY worst_margin_deg NULLS LAST, vessel_id
