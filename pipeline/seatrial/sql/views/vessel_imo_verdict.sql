-- IMO MSC.137(76) verdict per vessel (every vessel, one row): 'fail' when any of its zigzag trials fails,
-- 'pass' when at least one is assessed and none fails, 'not assessed' otherwise (no zigzag trial, or no
-- criterion applies to any). Counts of zigzag trials passed / failed / not assessed, the failed zigzag
-- types, and the worst margin [deg] (smallest limit - overshoot over the vessel's assessed trials, < 0 = over
-- the limit; a trial without a verdict, e.g. no steady approach, has no margin here) with its trial and zigzag
-- type (zigzag_trials). Beside it the turning ability (turning_trials, MSC.137(76)
-- §5.3.1 and §5.3.2): turning_verdict 'fail' when any turning test fails either, 'pass' when one is assessed and
-- none fails, 'not assessed' otherwise, with the counts and the largest advance and tactical diameter [L].
-- column verdict: 'fail' (any zigzag trial fails) | 'pass' (one passes, none fails) | 'not assessed'
-- column n_zigzags: [-] zigzag trials of the vessel
-- column n_passed: [-] zigzag trials passing IMO
-- column n_failed: [-] zigzag trials failing IMO
-- column n_not_assessed: [-] zigzag trials no IMO criterion applies to
-- column failed_zigzags: the zigzag types that fail, ', '-joined ('20/20')
-- column worst_margin_deg: [deg] smallest limit - overshoot over the vessel's zigzag trials with a verdict (< 0: over the limit)
-- column worst_trial_id: the trial with worst_margin_deg
-- column worst_zigzag: the zigzag type of worst_trial_id
-- column turning_verdict: turning ability, MSC.137(76) §5.3.1-2: 'fail' (a turning test fails) | 'pass' | 'not assessed'
-- column n_turning_tests: [-] turning tests of the vessel
-- column n_turning_passed: [-] turning tests passing both IMO criteria that apply
-- column n_turning_failed: [-] turning tests failing an IMO criterion
-- column max_advance_over_l: [L] the largest advance over the vessel's turning tests, in ship lengths
-- column max_tactical_diameter_over_l: [L] the largest tactical diameter, in ship lengths
CREATE OR REPLACE VIEW vessel_imo_verdict AS
WITH turning AS (
    SELECT vessel_id,
           count(*)                                                                          AS n_turning_tests,
           count(*) FILTER (WHERE (imo_pass OR imo_initial_turning_pass)
                                  AND coalesce(imo_pass, TRUE) AND coalesce(imo_initial_turning_pass, TRUE)) AS n_turning_passed,
           count(*) FILTER (WHERE NOT imo_pass OR NOT imo_initial_turning_pass)              AS n_turning_failed,
           max(advance_over_l)                                                               AS max_advance_over_l,
           max(tactical_diameter_over_l)                                                     AS max_tactical_diameter_over_l
    FROM turning_trials
    GROUP BY vessel_id
),
per_vessel AS (
    SELECT vessel_id,
           count(*)                                   AS n_zigzags,
           count(*) FILTER (WHERE imo_pass)           AS n_passed,
           count(*) FILTER (WHERE NOT imo_pass)       AS n_failed,
           count(*) FILTER (WHERE imo_pass IS NULL)   AS n_not_assessed,
           min(imo_margin_deg) FILTER (WHERE imo_pass IS NOT NULL)               AS worst_margin_deg,
           arg_min(trial_id, imo_margin_deg) FILTER (WHERE imo_pass IS NOT NULL) AS worst_trial_id,
           arg_min(zigzag, imo_margin_deg) FILTER (WHERE imo_pass IS NOT NULL)   AS worst_zigzag,
           string_agg(DISTINCT zigzag, ', ' ORDER BY zigzag) FILTER (WHERE NOT imo_pass) AS failed_zigzags
    FROM zigzag_trials
    GROUP BY vessel_id
)
SELECT v.vessel_id, v.name, v.hull_form,
       CASE WHEN coalesce(p.n_failed, 0) > 0 THEN 'fail'
            WHEN coalesce(p.n_passed, 0) > 0 THEN 'pass'
            ELSE 'not assessed' END         AS verdict,
       coalesce(p.n_zigzags, 0)             AS n_zigzags,
       coalesce(p.n_passed, 0)              AS n_passed,
       coalesce(p.n_failed, 0)              AS n_failed,
       coalesce(p.n_not_assessed, 0)        AS n_not_assessed,
       p.failed_zigzags, p.worst_margin_deg, p.worst_trial_id, p.worst_zigzag,
       CASE WHEN coalesce(g.n_turning_failed, 0) > 0 THEN 'fail'
            WHEN coalesce(g.n_turning_passed, 0) > 0 THEN 'pass'
            ELSE 'not assessed' END         AS turning_verdict,
       coalesce(g.n_turning_tests, 0)       AS n_turning_tests,
       coalesce(g.n_turning_passed, 0)      AS n_turning_passed,
       coalesce(g.n_turning_failed, 0)      AS n_turning_failed,
       g.max_advance_over_l, g.max_tactical_diameter_over_l
FROM vessels AS v
LEFT JOIN per_vessel AS p ON p.vessel_id = v.vessel_id
LEFT JOIN turning AS g ON g.vessel_id = v.vessel_id;
