//! The durable queue (SQLite or PostgreSQL): jobs (one per upload or re-computation) and
//! their tasks (one per measurement), claimed with leases.
//!
//! On PostgreSQL several instances share the queue: claims take rows `FOR UPDATE SKIP LOCKED`
//! (no two workers take the same task, none waits for another's claim), and every lease end
//! and expiry comparison uses the database clock (`pg_now_unix!`), so instances with skewed
//! clocks agree on which leases have expired. SQLite (one process per database) uses this
//! process's clock, [`now_unix`].

use super::db::{on, push_in, Conn, Db, Ex};
use super::results::{self, Computed};
use super::{now_text, now_unix, random_hex, StoreError};
use serde::Serialize;
use sqlx::{PgConnection, QueryBuilder, SqliteConnection};
use std::collections::{BTreeMap, HashMap, HashSet};

const INSERT_CHUNK: usize = 500;

/// The database clock as unix seconds (PostgreSQL): the one clock of every instance sharing
/// the database, for lease ends and their expiry. `clock_timestamp()`, not `now()`: the
/// workers' writer batches claims into transactions that may have begun a while ago.
/// FLOOR, as `now_unix()` truncates (a plain cast of the NUMERIC epoch would round).
macro_rules! pg_now_unix {
    () => {
        "CAST(FLOOR(EXTRACT(EPOCH FROM clock_timestamp())) AS BIGINT)"
    };
}

/// Kind of a job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    /// Computation of an upload's new measurements.
    Ingest,
    /// Re-computation of a section's measurements after its parameters changed.
    Recompute,
}

impl JobKind {
    fn as_str(self) -> &'static str {
        match self {
            JobKind::Ingest => "ingest",
            JobKind::Recompute => "recompute",
        }
    }
}

/// The PostgreSQL channel on which queued tasks are announced to every instance.
const QUEUE_CHANNEL: &str = "weldforce_queue";

/// PostgreSQL: announces queued tasks on [`QUEUE_CHANNEL`] (delivered when the caller's
/// transaction commits, nothing if it rolls back).
async fn notify_queued(ex: impl Into<Ex<'_>>) -> Result<(), StoreError> {
    on!(ex, c => if PG {
        sqlx::query("SELECT pg_notify($1, '')")
            .bind(QUEUE_CHANNEL)
            .execute(&mut *c)
            .await?;
    });
    Ok(())
}

/// Notifications of queued tasks from every instance on a shared PostgreSQL database
/// (LISTEN on [`QUEUE_CHANNEL`]). SQLite has one serving process, which wakes its own
/// workers in memory.
pub struct QueueListener(sqlx::postgres::PgListener);

impl QueueListener {
    /// Listens on `db`; `None` on SQLite.
    pub async fn connect(db: &Db) -> Result<Option<QueueListener>, StoreError> {
        let Db::Postgres(pool) = db else {
            return Ok(None);
        };
        let mut l = sqlx::postgres::PgListener::connect_with(pool).await?;
        l.listen(QUEUE_CHANNEL).await?;
        Ok(Some(QueueListener(l)))
    }

    /// Waits for the next announcement (the listener reconnects by itself after a lost
    /// connection; notifications sent meanwhile are lost, which the workers' polling covers).
    pub async fn next(&mut self) -> Result<(), StoreError> {
        self.0.recv().await?;
        Ok(())
    }
}

/// Creates a job with one queued task per measurement, on the caller's transaction.
/// A job without measurements is created already succeeded.
pub async fn create_job(
    ex: impl Into<Ex<'_>>,
    kind: JobKind,
    section_id: &str,
    measurement_ids: &[&str],
) -> Result<String, StoreError> {
    let job_id = format!("job_{}", random_hex(10));
    let now = now_text();
    let total = measurement_ids.len() as i64;
    let (status, finished) = if total == 0 {
        ("succeeded", Some(now.clone()))
    } else {
        ("queued", None)
    };
    on!(ex, c => {
        sqlx::query(
            "INSERT INTO jobs (job_id, kind, section_id, status, total, created_at, updated_at, finished_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(&job_id)
        .bind(kind.as_str())
        .bind(section_id)
        .bind(status)
        .bind(total)
        .bind(&now)
        .bind(&now)
        .bind(&finished)
        .execute(&mut *c)
        .await?;
        for chunk in measurement_ids.chunks(INSERT_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "INSERT INTO tasks (job_id, measurement_id, status, updated_at) ",
            );
            qb.push_values(chunk, |mut b, id| {
                b.push_bind(job_id.as_str())
                    .push_bind(*id)
                    .push_bind("queued")
                    .push_bind(now.as_str());
            });
            qb.build().execute(&mut *c).await?;
        }
        if PG && total > 0 {
            // Delivered at commit: the workers of every instance wake and claim at once.
            notify_queued(&mut *c).await?;
        }
    });
    Ok(job_id)
}

/// A claimed task.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct Claimed {
    /// Task id.
    pub task_id: i64,
    /// Its job.
    pub job_id: String,
    /// The measurement to compute.
    pub measurement_id: String,
    /// Attempts so far, this one included.
    pub attempts: i64,
}

/// Claims up to `n` queued tasks for `owner` with a lease of `lease_secs`.
pub async fn claim(
    db: &Db,
    owner: &str,
    n: usize,
    lease_secs: u64,
) -> Result<Vec<Claimed>, StoreError> {
    let mut tx = super::begin_write(db).await?;
    let claimed = claim_on(&mut tx, owner, n, lease_secs).await?;
    tx.commit().await?;
    Ok(claimed)
}

/// Like [`claim`], on the caller's write transaction (the workers' writer batches it with
/// other writes); the claim holds only once that transaction commits. In `task_id` order.
///
/// PostgreSQL: the queued rows are taken `FOR UPDATE SKIP LOCKED`, so workers of several
/// instances never claim the same task and never wait for each other's claims; the lease
/// ends `lease_secs` after the database clock.
pub async fn claim_on(
    ex: impl Into<Ex<'_>>,
    owner: &str,
    n: usize,
    lease_secs: u64,
) -> Result<Vec<Claimed>, StoreError> {
    let now = now_text();
    let lease_secs = lease_secs as i64;
    let mut claimed: Vec<Claimed> = on!(ex, c => {
        let (sql, lease) = if PG {
            (
                concat!(
                    "WITH picked AS (SELECT task_id FROM tasks WHERE status = 'queued' \
                     ORDER BY task_id LIMIT $4 FOR UPDATE SKIP LOCKED) \
                     UPDATE tasks t SET status = 'running', lease_owner = $1, lease_until = ",
                    pg_now_unix!(),
                    " + $2, attempts = t.attempts + 1, updated_at = $3 \
                     FROM picked WHERE t.task_id = picked.task_id \
                     RETURNING t.task_id, t.job_id, t.measurement_id, t.attempts"
                ),
                lease_secs,
            )
        } else {
            (
                "UPDATE tasks SET status = 'running', lease_owner = $1, lease_until = $2, \
                 attempts = attempts + 1, updated_at = $3 \
                 WHERE task_id IN (SELECT task_id FROM tasks WHERE status = 'queued' ORDER BY task_id LIMIT $4) \
                 RETURNING task_id, job_id, measurement_id, attempts",
                now_unix() + lease_secs,
            )
        };
        let claimed: Vec<Claimed> = sqlx::query_as(sql)
            .bind(owner)
            .bind(lease)
            .bind(&now)
            .bind(n as i64)
            .fetch_all(&mut *c)
            .await?;
        let mut jobs: Vec<&str> = claimed.iter().map(|c| c.job_id.as_str()).collect();
        jobs.sort_unstable();
        jobs.dedup();
        // PostgreSQL: a job row locked by another transaction is skipped, not waited for (no
        // lock-order deadlock with other instances' batched claims and counts): every
        // transaction that locks a job row leaves it `running` or finished.
        let sql = if PG {
            "UPDATE jobs SET status = 'running', updated_at = $1 WHERE job_id IN \
             (SELECT job_id FROM jobs WHERE job_id = $2 AND status = 'queued' FOR UPDATE SKIP LOCKED)"
        } else {
            "UPDATE jobs SET status = 'running', updated_at = $1 WHERE job_id = $2 AND status = 'queued'"
        };
        for job in jobs {
            sqlx::query(sql)
                .bind(&now)
                .bind(job)
                .execute(&mut *c)
                .await?;
        }
        claimed
    });
    // RETURNING promises no order on PostgreSQL.
    claimed.sort_unstable_by_key(|c| c.task_id);
    Ok(claimed)
}

/// Extends the lease of `owner`'s running tasks (PostgreSQL: from the database clock).
pub async fn extend(
    ex: impl Into<Ex<'_>>,
    owner: &str,
    task_ids: &[i64],
    lease_secs: u64,
) -> Result<(), StoreError> {
    if task_ids.is_empty() {
        return Ok(());
    }
    let lease_secs = lease_secs as i64;
    on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new("UPDATE tasks SET lease_until = ");
        if PG {
            qb.push(concat!(pg_now_unix!(), " + "));
            qb.push_bind(lease_secs);
        } else {
            qb.push_bind(now_unix() + lease_secs);
        }
        qb.push(" WHERE status = 'running' AND lease_owner = ");
        qb.push_bind(owner);
        push_in(&mut qb, " AND task_id", task_ids.iter().copied());
        qb.build().execute(&mut *c).await?;
    });
    Ok(())
}

/// How one claimed task ended.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// Computed: its results.
    Done(Computed),
    /// Failed with this error (retried until the attempts run out).
    Failed(String),
}

/// Adds finished counts to jobs and settles their status, on the caller's transaction
/// (in job id order: concurrent transactions lock the rows in the same order).
async fn count_finished(
    ex: impl Into<Ex<'_>>,
    per_job: &BTreeMap<String, (i64, i64)>,
    now: &str,
) -> Result<(), StoreError> {
    on!(ex, c => {
        for (job, (done, failed)) in per_job {
            if *done == 0 && *failed == 0 {
                continue;
            }
            sqlx::query(
                "UPDATE jobs SET done = done + $1, failed = failed + $2, updated_at = $3, \
                 status = CASE WHEN done + $1 + failed + $2 >= total \
                               THEN CASE WHEN failed + $2 > 0 THEN 'failed' ELSE 'succeeded' END \
                               ELSE 'running' END, \
                 finished_at = CASE WHEN done + $1 + failed + $2 >= total THEN $3 ELSE NULL END \
                 WHERE job_id = $4",
            )
            .bind(done)
            .bind(failed)
            .bind(now)
            .bind(job)
            .execute(&mut *c)
            .await?;
        }
    });
    Ok(())
}

/// Writes the outcomes of `owner`'s tasks in one transaction: results of the computed ones
/// (only for tasks still leased to `owner`, so a task taken over after an expired lease is
/// not finished twice), retries or failures of the others, and the job counts.
/// Returns the number of tasks finished as done.
pub async fn finish(
    db: &Db,
    owner: &str,
    outcomes: &[(Claimed, Outcome)],
    max_attempts: u32,
) -> Result<usize, StoreError> {
    let pool = match db {
        Db::Sqlite(pool) => pool,
        Db::Postgres(_) => {
            let mut tx = super::begin_write(db).await?;
            let done = finish_in_tx(&mut tx, &[(owner, outcomes)], max_attempts).await?;
            tx.commit().await?;
            return Ok(done.first().copied().unwrap_or(0));
        }
    };
    // Results can always be computed again from the stored measurements, so their commits
    // need not wait for the disk: WAL + NORMAL stays consistent after a power loss and may
    // only lose the latest commits, whose tasks are then still `running` and are reaped and
    // computed again. Uploads (the data nobody can recompute) keep the pool's FULL.
    let mut conn = pool.acquire().await?;
    sqlx::query("PRAGMA synchronous = NORMAL")
        .execute(&mut *conn)
        .await?;
    let r = finish_on(&mut *conn, owner, outcomes, max_attempts).await;
    if sqlx::query("PRAGMA synchronous = FULL")
        .execute(&mut *conn)
        .await
        .is_err()
    {
        // Never hand a NORMAL connection back to the pool.
        conn.close_on_drop();
    }
    r
}

/// [`finish_in_tx`] for one owner in a transaction of its own on `ex` (SQLite: IMMEDIATE).
async fn finish_on(
    ex: impl Into<Ex<'_>>,
    owner: &str,
    outcomes: &[(Claimed, Outcome)],
    max_attempts: u32,
) -> Result<usize, StoreError> {
    use sqlx::Connection;
    let done = on!(ex, c => {
        let mut tx = if PG {
            c.begin().await?
        } else {
            c.begin_with("BEGIN IMMEDIATE").await?
        };
        let done = finish_in_tx(&mut *tx, &[(owner, outcomes)], max_attempts).await?;
        tx.commit().await?;
        done
    });
    Ok(done.first().copied().unwrap_or(0))
}

/// Writes the outcomes of several owners' chunks on the caller's write transaction, as
/// [`finish`] does for one: the workers' writer commits the chunks that are ready together,
/// with one results write and one job update. Returns, per chunk, the number of
/// measurements whose results were written.
pub async fn finish_in_tx(
    ex: impl Into<Ex<'_>>,
    chunks: &[(&str, &[(Claimed, Outcome)])],
    max_attempts: u32,
) -> Result<Vec<usize>, StoreError> {
    // Set-based: a statement per chunk, not per task. Each statement is a round trip to the
    // connection's thread; per-task statements made the commits of 100 000 welds cost far
    // more than their computation.
    let now = now_text();
    let mut per_job: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    let mut computed: Vec<&Computed> = Vec::new();
    let mut written = Vec::with_capacity(chunks.len());
    on!(ex, c => {
        for (owner, outcomes) in chunks {
            let before = computed.len();
            let done: HashMap<i64, (&Claimed, &Computed)> = outcomes
                .iter()
                .filter_map(|(t, o)| match o {
                    Outcome::Done(c) => Some((t.task_id, (t, c))),
                    Outcome::Failed(_) => None,
                })
                .collect();
            let ids: Vec<i64> = done.keys().copied().collect();
            for ids in ids.chunks(IN_CHUNK) {
                // Only tasks still leased to `owner`: one taken over after an expired lease is
                // not finished twice.
                let mut qb = QueryBuilder::<Backend>::new(
                    "UPDATE tasks SET status = 'done', lease_owner = NULL, lease_until = NULL, \
                     last_error = NULL, updated_at = ",
                );
                qb.push_bind(now.as_str());
                qb.push(" WHERE lease_owner = ");
                qb.push_bind(*owner);
                qb.push(" AND status = 'running'");
                push_in(&mut qb, " AND task_id", ids.iter().copied());
                qb.push(" RETURNING task_id");
                let marked: Vec<(i64,)> = qb.build_query_as().fetch_all(&mut *c).await?;
                if marked.is_empty() {
                    continue;
                }
                // A newer task of the same measurement (a re-computation queued after a
                // parameter change) owns the results: this one may have read old parameters.
                let mut qb = QueryBuilder::<Backend>::new(
                    "SELECT t.task_id FROM tasks t WHERE ",
                );
                push_in(&mut qb, "t.task_id", marked.iter().map(|(id,)| *id));
                qb.push(
                    " AND EXISTS (SELECT 1 FROM tasks n \
                     WHERE n.measurement_id = t.measurement_id AND n.task_id > t.task_id)",
                );
                let superseded: Vec<(i64,)> = qb.build_query_as().fetch_all(&mut *c).await?;
                let superseded: HashSet<i64> = superseded.into_iter().map(|(id,)| id).collect();
                // In the chunk's order, so that the results are written in a stable order.
                let marked: HashSet<i64> = marked.into_iter().map(|(id,)| id).collect();
                for (task, outcome) in outcomes.iter() {
                    if !matches!(outcome, Outcome::Done(_)) || !marked.contains(&task.task_id) {
                        continue;
                    }
                    per_job.entry(task.job_id.clone()).or_default().0 += 1;
                    if let (false, Some((_, c))) =
                        (superseded.contains(&task.task_id), done.get(&task.task_id))
                    {
                        computed.push(c);
                    }
                }
            }
            // Failures are rare: one statement each.
            for (task, outcome) in outcomes.iter() {
                let Outcome::Failed(err) = outcome else {
                    continue;
                };
                let status: Option<(String,)> = sqlx::query_as(
                    "UPDATE tasks SET status = CASE WHEN attempts >= $1 THEN 'failed' ELSE 'queued' END, \
                     last_error = $2, lease_owner = NULL, lease_until = NULL, updated_at = $3 \
                     WHERE task_id = $4 AND lease_owner = $5 AND status = 'running' RETURNING status",
                )
                .bind(max_attempts as i64)
                .bind(err)
                .bind(&now)
                .bind(task.task_id)
                .bind(*owner)
                .fetch_optional(&mut *c)
                .await?;
                if matches!(status, Some((s,)) if s == "failed") {
                    per_job.entry(task.job_id.clone()).or_default().1 += 1;
                }
            }
            written.push(computed.len() - before);
        }
        results::write(&mut *c, &computed, &now).await?;
        count_finished(&mut *c, &per_job, &now).await?;
    });
    Ok(written)
}

/// Most ids bound in one `IN (...)` list.
const IN_CHUNK: usize = 500;

/// Re-queues tasks whose lease expired (their worker died or stalled); tasks that used up
/// their attempts are failed instead. Returns (re-queued, failed). PostgreSQL: expired by
/// the database clock, so that every instance's reaper agrees.
pub async fn reap(db: &Db, max_attempts: u32) -> Result<(usize, usize), StoreError> {
    requeue_running(db, max_attempts, Some(now_unix())).await
}

/// At start-up. SQLite, under the database lock ([`crate::store::DbLock`]): every task
/// still `running` was leased by a process that has died (only the lock holder computes),
/// so all of them are re-queued at once instead of after their lease. The interrupted
/// attempt counts, as for an expired lease, so that a weld that kills the process is failed
/// after `max_attempts` restarts instead of crashing it forever. Returns (re-queued, failed).
///
/// PostgreSQL: other instances may be computing on the same database, and their leases
/// cannot be told from a dead process's, so only tasks whose lease has expired are
/// re-queued (as [`reap`] does); a dead instance's tasks wait for the end of their lease.
pub async fn recover(db: &Db, max_attempts: u32) -> Result<(usize, usize), StoreError> {
    requeue_running(db, max_attempts, None).await
}

/// Re-queues (or fails) `running` tasks whose lease ends before `expired_before` (all of
/// them when `None`), and settles their jobs. PostgreSQL ignores `expired_before`: always
/// the tasks whose lease ended before the database clock, taken `FOR UPDATE SKIP LOCKED`
/// (a task a worker is finishing right now is left to it, and no reaper waits for one).
async fn requeue_running(
    db: &Db,
    max_attempts: u32,
    expired_before: Option<i64>,
) -> Result<(usize, usize), StoreError> {
    let now = now_text();
    let mut tx = super::begin_write(db).await?;
    let rows: Vec<(String, String)> = on!(&mut tx, c => {
        if PG {
            sqlx::query_as(concat!(
                "WITH expired AS (SELECT task_id FROM tasks \
                   WHERE status = 'running' AND lease_until < ",
                pg_now_unix!(),
                " FOR UPDATE SKIP LOCKED) \
                 UPDATE tasks t SET \
                   status = CASE WHEN t.attempts >= $1 THEN 'failed' ELSE 'queued' END, \
                   last_error = CASE WHEN t.attempts >= $1 \
                     THEN 'lease expired ' || t.attempts || ' times: the computation crashed or stalled' \
                     ELSE t.last_error END, \
                   lease_owner = NULL, lease_until = NULL, updated_at = $2 \
                 FROM expired WHERE t.task_id = expired.task_id RETURNING t.job_id, t.status"
            ))
            .bind(max_attempts as i64)
            .bind(&now)
            .fetch_all(&mut *c)
            .await?
        } else {
            sqlx::query_as(
                "UPDATE tasks SET \
                   status = CASE WHEN attempts >= $1 THEN 'failed' ELSE 'queued' END, \
                   last_error = CASE WHEN attempts >= $1 \
                     THEN 'lease expired ' || attempts || ' times: the computation crashed or stalled' \
                     ELSE last_error END, \
                   lease_owner = NULL, lease_until = NULL, updated_at = $2 \
                 WHERE status = 'running' AND ($3 IS NULL OR lease_until < $3) RETURNING job_id, status",
            )
            .bind(max_attempts as i64)
            .bind(&now)
            .bind(expired_before)
            .fetch_all(&mut *c)
            .await?
        }
    });
    let mut per_job: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    let mut failed = 0;
    for (job, status) in &rows {
        if status == "failed" {
            per_job.entry(job.clone()).or_default().1 += 1;
            failed += 1;
        }
    }
    count_finished(&mut tx, &per_job, &now).await?;
    if rows.len() > failed {
        on!(&mut tx, c => if PG {
            notify_queued(&mut *c).await?;
        });
    }
    tx.commit().await?;
    Ok((rows.len() - failed, failed))
}

/// Gives back `owner`'s running tasks (graceful shutdown): queued again, attempt not counted.
pub async fn release(ex: impl Into<Ex<'_>>, owner_prefix: &str) -> Result<u64, StoreError> {
    let now = now_text();
    let r = on!(ex, c => sqlx::query(
        "UPDATE tasks SET status = 'queued', lease_owner = NULL, lease_until = NULL, \
         attempts = CASE WHEN attempts > 0 THEN attempts - 1 ELSE 0 END, updated_at = $1 \
         WHERE status = 'running' AND lease_owner LIKE $2 || '%'",
    )
    .bind(&now)
    .bind(owner_prefix)
    .execute(&mut *c)
    .await?
    .rows_affected());
    Ok(r)
}

/// One failing measurement of a job.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct TaskError {
    /// The measurement.
    pub measurement_id: String,
    /// `failed` (final) or `queued`/`running` (will be retried).
    pub status: String,
    /// Attempts so far.
    pub attempts: i64,
    /// The last error.
    pub reason: String,
}

/// A job's state.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct JobInfo {
    /// Job id.
    pub job_id: String,
    /// `ingest` or `recompute`.
    pub kind: String,
    /// Section of the job.
    pub section_id: String,
    /// `queued`, `running`, `succeeded` or `failed`.
    pub status: String,
    /// Measurements in the job.
    pub total: i64,
    /// Measurements computed.
    pub done: i64,
    /// Measurements failed for good.
    pub failed: i64,
    /// Creation time.
    pub created_at: String,
    /// Last change.
    pub updated_at: String,
    /// When every task had finished.
    pub finished_at: Option<String>,
    /// Errors of failing measurements (at most 100).
    #[sqlx(skip)]
    pub errors: Vec<TaskError>,
}

/// A job with its first 100 errors.
pub async fn get_job(ex: impl Into<Ex<'_>>, job_id: &str) -> Result<Option<JobInfo>, StoreError> {
    on!(ex, c => {
        let job: Option<JobInfo> = sqlx::query_as(
            "SELECT job_id, kind, section_id, status, total, done, failed, created_at, updated_at, finished_at \
             FROM jobs WHERE job_id = $1",
        )
        .bind(job_id)
        .fetch_optional(&mut *c)
        .await?;
        let Some(mut job) = job else {
            return Ok(None);
        };
        job.errors = sqlx::query_as(
            "SELECT measurement_id, status, attempts, last_error AS reason FROM tasks \
             WHERE job_id = $1 AND last_error IS NOT NULL ORDER BY task_id LIMIT 100",
        )
        .bind(job_id)
        .fetch_all(&mut *c)
        .await?;
        Ok(Some(job))
    })
}

/// The latest task of a measurement: (job_id, task status, last error).
pub async fn latest_task(
    ex: impl Into<Ex<'_>>,
    measurement_id: &str,
) -> Result<Option<(String, String, Option<String>)>, StoreError> {
    Ok(on!(ex, c => sqlx::query_as(
        "SELECT job_id, status, last_error FROM tasks WHERE measurement_id = $1 \
         ORDER BY task_id DESC LIMIT 1",
    )
    .bind(measurement_id)
    .fetch_optional(&mut *c)
    .await?))
}

/// (table, status, count) of jobs and tasks, for the metrics gauges.
pub async fn status_counts(
    ex: impl Into<Ex<'_>>,
) -> Result<Vec<(String, String, i64)>, StoreError> {
    Ok(on!(ex, c => sqlx::query_as(
        "SELECT 'jobs', status, COUNT(*) FROM jobs GROUP BY status \
         UNION ALL SELECT 'tasks', status, COUNT(*) FROM tasks GROUP BY status",
    )
    .fetch_all(&mut *c)
    .await?))
}

/// A connection for the workers' writer. SQLite: like the pool's, but with
/// `synchronous = NORMAL` and without automatic checkpoints (the writer checkpoints with
/// [`checkpoint`] after releasing its turn); results, claims and leases can always be
/// recomputed or re-taken from the stored measurements, so their commits need not wait for
/// the disk. PostgreSQL: a plain connection with the pool's options.
pub async fn connect_worker(db: &Db) -> Result<Conn, StoreError> {
    use sqlx::Connection;
    match db {
        Db::Sqlite(pool) => {
            let mut conn = SqliteConnection::connect_with(&pool.connect_options()).await?;
            sqlx::query("PRAGMA synchronous = NORMAL")
                .execute(&mut conn)
                .await?;
            sqlx::query("PRAGMA wal_autocheckpoint = 0")
                .execute(&mut conn)
                .await?;
            Ok(Conn::Sqlite(conn))
        }
        Db::Postgres(pool) => Ok(Conn::Postgres(
            PgConnection::connect_with(&pool.connect_options()).await?,
        )),
    }
}

/// A PASSIVE WAL checkpoint on `conn` (SQLite): takes no write lock, so uploads commit
/// meanwhile. PostgreSQL: nothing to do.
pub async fn checkpoint(conn: &mut Conn) -> Result<(), StoreError> {
    match conn {
        Conn::Sqlite(c) => {
            sqlx::query("PRAGMA wal_checkpoint(PASSIVE)")
                .execute(c)
                .await?;
        }
        Conn::Postgres(_) => {}
    }
    Ok(())
}
