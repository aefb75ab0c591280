//! The durable queue in SQLite: jobs (one per upload or re-computation) and their tasks
//! (one per measurement), claimed with leases.

use crate::store::results::{self, Computed};
use crate::store::{now_text, now_unix, random_hex, StoreError};
use serde::Serialize;
use sqlx::{QueryBuilder, Sqlite, SqliteConnection, SqlitePool};
use std::collections::BTreeMap;

const INSERT_CHUNK: usize = 500;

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

/// Creates a job with one queued task per measurement, on the caller's transaction.
/// A job without measurements is created already succeeded.
pub async fn create_job(
    conn: &mut SqliteConnection,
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
    sqlx::query(
        "INSERT INTO jobs (job_id, kind, section_id, status, total, created_at, updated_at, finished_at) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(&job_id)
    .bind(kind.as_str())
    .bind(section_id)
    .bind(status)
    .bind(total)
    .bind(&now)
    .bind(&now)
    .bind(finished)
    .execute(&mut *conn)
    .await?;
    for chunk in measurement_ids.chunks(INSERT_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "INSERT INTO tasks (job_id, measurement_id, status, updated_at) ",
        );
        qb.push_values(chunk, |mut b, id| {
            b.push_bind(job_id.as_str())
                .push_bind(*id)
                .push_bind("queued")
                .push_bind(now.as_str());
        });
        qb.build().execute(&mut *conn).await?;
    }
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
    pool: &SqlitePool,
    owner: &str,
    n: usize,
    lease_secs: u64,
) -> Result<Vec<Claimed>, StoreError> {
    let mut tx = crate::store::begin_write(pool).await?;
    let now = now_text();
    let claimed: Vec<Claimed> = sqlx::query_as(
        "UPDATE tasks SET status = 'running', lease_owner = ?1, lease_until = ?2, \
         attempts = attempts + 1, updated_at = ?3 \
         WHERE task_id IN (SELECT task_id FROM tasks WHERE status = 'queued' ORDER BY task_id LIMIT ?4) \
         RETURNING task_id, job_id, measurement_id, attempts",
    )
    .bind(owner)
    .bind(now_unix() + lease_secs as i64)
    .bind(&now)
    .bind(n as i64)
    .fetch_all(&mut *tx)
    .await?;
    let mut jobs: Vec<&str> = claimed.iter().map(|c| c.job_id.as_str()).collect();
    jobs.sort_unstable();
    jobs.dedup();
    for job in jobs {
        sqlx::query(
            "UPDATE jobs SET status = 'running', updated_at = ? WHERE job_id = ? AND status = 'queued'",
        )
        .bind(&now)
        .bind(job)
        .execute(&mut *tx)
        .await?;
    }
    tx.commit().await?;
    Ok(claimed)
}

/// Extends the lease of `owner`'s running tasks.
pub async fn extend(
    pool: &SqlitePool,
    owner: &str,
    task_ids: &[i64],
    lease_secs: u64,
) -> Result<(), StoreError> {
    let mut qb = QueryBuilder::<Sqlite>::new("UPDATE tasks SET lease_until = ");
    qb.push_bind(now_unix() + lease_secs as i64);
    qb.push(" WHERE status = 'running' AND lease_owner = ");
    qb.push_bind(owner);
    qb.push(" AND task_id IN (");
    let mut sep = qb.separated(", ");
    for id in task_ids {
        sep.push_bind(*id);
    }
    qb.push(")");
    qb.build().execute(pool).await?;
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

/// Adds finished counts to jobs and settles their status, on the caller's transaction.
async fn count_finished(
    conn: &mut SqliteConnection,
    per_job: &BTreeMap<String, (i64, i64)>,
    now: &str,
) -> Result<(), StoreError> {
    for (job, (done, failed)) in per_job {
        if *done == 0 && *failed == 0 {
            continue;
        }
        sqlx::query(
            "UPDATE jobs SET done = done + ?1, failed = failed + ?2, updated_at = ?3, \
             status = CASE WHEN done + ?1 + failed + ?2 >= total \
                           THEN CASE WHEN failed + ?2 > 0 THEN 'failed' ELSE 'succeeded' END \
                           ELSE 'running' END, \
             finished_at = CASE WHEN done + ?1 + failed + ?2 >= total THEN ?3 ELSE NULL END \
             WHERE job_id = ?4",
        )
        .bind(done)
        .bind(failed)
        .bind(now)
        .bind(job)
        .execute(&mut *conn)
        .await?;
    }
    Ok(())
}

/// Writes the outcomes of `owner`'s tasks in one transaction: results of the computed ones
/// (only for tasks still leased to `owner`, so a task taken over after an expired lease is
/// not finished twice), retries or failures of the others, and the job counts.
/// Returns the number of tasks finished as done.
pub async fn finish(
    pool: &SqlitePool,
    owner: &str,
    outcomes: &[(Claimed, Outcome)],
    max_attempts: u32,
) -> Result<usize, StoreError> {
    // Results can always be computed again from the stored measurements, so their commits
    // need not wait for the disk: WAL + NORMAL stays consistent after a power loss and may
    // only lose the latest commits, whose tasks are then still `running` and are reaped and
    // computed again. Uploads (the data nobody can recompute) keep the pool's FULL.
    let mut conn = pool.acquire().await?;
    sqlx::query("PRAGMA synchronous = NORMAL")
        .execute(&mut *conn)
        .await?;
    let r = finish_on(&mut conn, owner, outcomes, max_attempts).await;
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

async fn finish_on(
    conn: &mut SqliteConnection,
    owner: &str,
    outcomes: &[(Claimed, Outcome)],
    max_attempts: u32,
) -> Result<usize, StoreError> {
    use sqlx::Connection;
    let now = now_text();
    let mut tx = conn.begin_with("BEGIN IMMEDIATE").await?;
    let mut per_job: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    let mut computed: Vec<&Computed> = Vec::new();
    for (task, outcome) in outcomes {
        match outcome {
            Outcome::Done(c) => {
                let r = sqlx::query(
                    "UPDATE tasks SET status = 'done', lease_owner = NULL, lease_until = NULL, \
                     last_error = NULL, updated_at = ? \
                     WHERE task_id = ? AND lease_owner = ? AND status = 'running'",
                )
                .bind(&now)
                .bind(task.task_id)
                .bind(owner)
                .execute(&mut *tx)
                .await?;
                if r.rows_affected() == 1 {
                    per_job.entry(task.job_id.clone()).or_default().0 += 1;
                    // A newer task of the same measurement (a re-computation queued after a
                    // parameter change) owns the results: this one may have read old parameters.
                    let (newer,): (i64,) = sqlx::query_as(
                        "SELECT COUNT(*) FROM tasks WHERE measurement_id = ? AND task_id > ?",
                    )
                    .bind(&task.measurement_id)
                    .bind(task.task_id)
                    .fetch_one(&mut *tx)
                    .await?;
                    if newer == 0 {
                        computed.push(c);
                    }
                }
            }
            Outcome::Failed(err) => {
                let status: Option<(String,)> = sqlx::query_as(
                    "UPDATE tasks SET status = CASE WHEN attempts >= ? THEN 'failed' ELSE 'queued' END, \
                     last_error = ?, lease_owner = NULL, lease_until = NULL, updated_at = ? \
                     WHERE task_id = ? AND lease_owner = ? AND status = 'running' RETURNING status",
                )
                .bind(max_attempts as i64)
                .bind(err)
                .bind(&now)
                .bind(task.task_id)
                .bind(owner)
                .fetch_optional(&mut *tx)
                .await?;
                if matches!(status, Some((s,)) if s == "failed") {
                    per_job.entry(task.job_id.clone()).or_default().1 += 1;
                }
            }
        }
    }
    results::write(&mut tx, &computed, &now).await?;
    count_finished(&mut tx, &per_job, &now).await?;
    tx.commit().await?;
    Ok(computed.len())
}

/// Re-queues tasks whose lease expired (their worker died or stalled); tasks that used up
/// their attempts are failed instead. Returns (re-queued, failed).
pub async fn reap(pool: &SqlitePool, max_attempts: u32) -> Result<(usize, usize), StoreError> {
    let now = now_text();
    let mut tx = crate::store::begin_write(pool).await?;
    let rows: Vec<(String, String)> = sqlx::query_as(
        "UPDATE tasks SET \
           status = CASE WHEN attempts >= ?1 THEN 'failed' ELSE 'queued' END, \
           last_error = CASE WHEN attempts >= ?1 \
             THEN 'lease expired ' || attempts || ' times: the computation crashed or stalled' \
             ELSE last_error END, \
           lease_owner = NULL, lease_until = NULL, updated_at = ?2 \
         WHERE status = 'running' AND lease_until < ?3 RETURNING job_id, status",
    )
    .bind(max_attempts as i64)
    .bind(&now)
    .bind(now_unix())
    .fetch_all(&mut *tx)
    .await?;
    let mut per_job: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    let mut failed = 0;
    for (job, status) in &rows {
        if status == "failed" {
            per_job.entry(job.clone()).or_default().1 += 1;
            failed += 1;
        }
    }
    count_finished(&mut tx, &per_job, &now).await?;
    tx.commit().await?;
    Ok((rows.len() - failed, failed))
}

/// Gives back `owner`'s running tasks (graceful shutdown): queued again, attempt not counted.
pub async fn release(pool: &SqlitePool, owner_prefix: &str) -> Result<u64, StoreError> {
    let r = sqlx::query(
        "UPDATE tasks SET status = 'queued', lease_owner = NULL, lease_until = NULL, \
         attempts = MAX(attempts - 1, 0), updated_at = ? \
         WHERE status = 'running' AND lease_owner LIKE ? || '%'",
    )
    .bind(now_text())
    .bind(owner_prefix)
    .execute(pool)
    .await?;
    Ok(r.rows_affected())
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
pub async fn get_job(pool: &SqlitePool, job_id: &str) -> Result<Option<JobInfo>, StoreError> {
    let job: Option<JobInfo> = sqlx::query_as(
        "SELECT job_id, kind, section_id, status, total, done, failed, created_at, updated_at, finished_at \
         FROM jobs WHERE job_id = ?",
    )
    .bind(job_id)
    .fetch_optional(pool)
    .await?;
    let Some(mut job) = job else {
        return Ok(None);
    };
    job.errors = sqlx::query_as(
        "SELECT measurement_id, status, attempts, last_error AS reason FROM tasks \
         WHERE job_id = ? AND last_error IS NOT NULL ORDER BY task_id LIMIT 100",
    )
    .bind(job_id)
    .fetch_all(pool)
    .await?;
    Ok(Some(job))
}

/// The latest task of a measurement: (job_id, task status, last error).
pub async fn latest_task<'e, E: sqlx::Executor<'e, Database = Sqlite>>(
    db: E,
    measurement_id: &str,
) -> Result<Option<(String, String, Option<String>)>, StoreError> {
    Ok(sqlx::query_as(
        "SELECT job_id, status, last_error FROM tasks WHERE measurement_id = ? \
         ORDER BY task_id DESC LIMIT 1",
    )
    .bind(measurement_id)
    .fetch_optional(db)
    .await?)
}

/// (table, status, count) of jobs and tasks, for the metrics gauges.
pub async fn status_counts(pool: &SqlitePool) -> Result<Vec<(String, String, i64)>, StoreError> {
    Ok(sqlx::query_as(
        "SELECT 'jobs', status, COUNT(*) FROM jobs GROUP BY status \
         UNION ALL SELECT 'tasks', status, COUNT(*) FROM tasks GROUP BY status",
    )
    .fetch_all(pool)
    .await?)
}
