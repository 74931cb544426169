-- Every ingested zigzag trial has zigzag_characteristics, or kt_estimates rows that record why not
WITH zigzag_trials AS (
    SELECT trial_id, vessel_id, path, warnings
    FROM trials
    WHERE kind = 'zigzag'
),
with_reason AS (
    SELECT DISTINCT trial_id
    FROM kt_estimates
    WHERE status <> 'ok' AND reason IS NOT NULL AND trim(reason) <> ''
)
SELECT z.trial_id, z.vessel_id, z.path, z.warnings
FROM zigzag_trials AS z
WHERE z.trial_id NOT IN (SELECT trial_id FROM zigzag_characteristics)
  AND z.trial_id NOT IN (SELECT trial_id FROM with_reason);
