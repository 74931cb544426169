-- The last run's row of the runs table: the newest by its end (or start) time.
-- slot order_by = ORDER BY "finished_at" DESC: the ORDER BY of the first time column the runs table has (finished_at, ended_at, started_at, start_time, run_id), empty when it has none; Python picks it because a column name cannot be a parameter and older databases name it differently
-- used by: seatrial.report.fleet_data._last_run
SELECT * FROM runs {order_by} LIMIT 1
