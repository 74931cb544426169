-- No orphans: child rows whose trial_id is not in trials (or whose vessel_id is not the trial's), rows whose vessel_id is not in vessels, trials not in the ledger
WITH known_trials AS (
    SELECT trial_id FROM trials
),
known_vessels AS (
    SELECT vessel_id FROM vessels
),
trial_children AS (
    SELECT 'zigzag_periods' AS child_table, vessel_id, trial_id FROM zigzag_periods
    UNION ALL
    SELECT 'zigzag_characteristics', vessel_id, trial_id FROM zigzag_characteristics
    UNION ALL
    SELECT 'kt_estimates', vessel_id, trial_id FROM kt_estimates
    UNION ALL
    SELECT 'criterion', vessel_id, trial_id FROM criterion WHERE trial_id IS NOT NULL
    UNION ALL
    SELECT 'model_gaps', vessel_id, trial_id FROM model_gaps WHERE trial_id <> ''
),
vessel_children AS (
    SELECT 'trials' AS child_table, vessel_id, trial_id FROM trials
    UNION ALL
    SELECT 'weighting_factors', vessel_id, NULL FROM weighting_factors
    UNION ALL
    SELECT 'criterion', vessel_id, trial_id FROM criterion
    UNION ALL
    SELECT 'model_gaps', vessel_id, nullif(trial_id, '') FROM model_gaps
)
SELECT child_table, vessel_id, trial_id, 'trial_id not in trials' AS problem
FROM trial_children
WHERE trial_id NOT IN (SELECT trial_id FROM known_trials)
UNION ALL
SELECT c.child_table, c.vessel_id, c.trial_id, 'vessel_id differs from its trial''s (' || t.vessel_id || ')'
FROM trial_children AS c
JOIN trials AS t USING (trial_id)
WHERE c.vessel_id IS DISTINCT FROM t.vessel_id
UNION ALL
SELECT child_table, vessel_id, trial_id, 'vessel_id not in vessels'
FROM vessel_children
WHERE vessel_id IS NULL OR vessel_id NOT IN (SELECT vessel_id FROM known_vessels)
UNION ALL
SELECT 'trials', t.vessel_id, t.trial_id, 'trial file not in the ledger'
FROM trials AS t
WHERE t.path NOT IN (SELECT path FROM files WHERE role = 'trial');
