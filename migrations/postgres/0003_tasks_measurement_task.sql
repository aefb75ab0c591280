-- The newer-task check of the queue (store::queue: `EXISTS (SELECT 1 FROM tasks n WHERE
-- n.measurement_id = t.measurement_id AND n.task_id > t.task_id)`) as one index range: on
-- (measurement_id) alone PostgreSQL may AND it with a range scan of the primary key
-- (task_id > ...), which reads every later task: 26 ms for 3 tasks at 60 000 tasks while the
-- table has no statistics yet (a bulk load before autovacuum's analyze). SQLite's
-- index on (measurement_id) already ends with the rowid task_id.
DROP INDEX tasks_measurement;
CREATE INDEX tasks_measurement ON tasks (measurement_id, task_id);
