//! The durable queue in SQLite: jobs (one per upload or re-computation) and their tasks
//! (one per measurement), claimed with leases.

use super::results::{self, Computed};
use super::{now_text, now_unix, random_hex, StoreError};
use serde::Serialize;
use sqlx::{QueryBuilder, Sqlite, SqliteConnection, SqlitePool};
use std::collections::{BTreeMap, HashMap, HashSet};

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
    let claimed = claim_on(&mut tx, owner, n, lease_secs).await?;
    tx.commit().await?;
    Ok(claimed)
}

/// Like [`claim`], on the caller's write transaction (the workers' writer batches it with
/// other writes); the claim holds only once that transaction commits.
pub async fn claim_on(
    conn: &mut SqliteConnection,
    owner: &str,
    n: usize,
    lease_secs: u64,
) -> Result<Vec<Claimed>, StoreError> {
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
    .fetch_all(&mut *conn)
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
        .execute(&mut *conn)
        .await?;
    }
    Ok(claimed)
}

/// Extends the lease of `owner`'s running tasks.
pub async fn extend<'e, E: sqlx::Executor<'e, Database = Sqlite>>(
    db: E,
    owner: &str,
    task_ids: &[i64],
    lease_secs: u64,
) -> Result<(), StoreError> {
    if task_ids.is_empty() {
        return Ok(());
    }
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
    qb.build().execute(db).await?;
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
    let mut tx = conn.begin_with("BEGIN IMMEDIATE").await?;
    let done = finish_in_tx(&mut tx, &[(owner, outcomes)], max_attempts).await?;
    tx.commit().await?;
    Ok(done.first().copied().unwrap_or(0))
}

/// Writes the outcomes of several owners' chunks on the caller's write transaction, as
/// [`finish`] does for one: the workers' writer commits the chunks that are ready together,
/// with one results write and one job update. Returns, per chunk, the number of
/// measurements whose results were written.
pub async fn finish_in_tx(
    conn: &mut SqliteConnection,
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
            let mut qb = QueryBuilder::<Sqlite>::new(
                "UPDATE tasks SET status = 'done', lease_owner = NULL, lease_until = NULL, \
                 last_error = NULL, updated_at = ",
            );
            qb.push_bind(now.as_str());
            qb.push(" WHERE lease_owner = ");
            qb.push_bind(*owner);
            qb.push(" AND status = 'running' AND task_id IN (");
            push_ids(&mut qb, ids);
            qb.push(") RETURNING task_id");
            let marked: Vec<(i64,)> = qb.build_query_as().fetch_all(&mut *conn).await?;
            if marked.is_empty() {
                continue;
            }
            // A newer task of the same measurement (a re-computation queued after a
            // parameter change) owns the results: this one may have read old parameters.
            let mut qb =
                QueryBuilder::<Sqlite>::new("SELECT t.task_id FROM tasks t WHERE t.task_id IN (");
            push_ids(&mut qb, marked.iter().map(|(id,)| id));
            qb.push(
                ") AND EXISTS (SELECT 1 FROM tasks n \
                 WHERE n.measurement_id = t.measurement_id AND n.task_id > t.task_id)",
            );
            let superseded: Vec<(i64,)> = qb.build_query_as().fetch_all(&mut *conn).await?;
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
                "UPDATE tasks SET status = CASE WHEN attempts >= ? THEN 'failed' ELSE 'queued' END, \
                 last_error = ?, lease_owner = NULL, lease_until = NULL, updated_at = ? \
                 WHERE task_id = ? AND lease_owner = ? AND status = 'running' RETURNING status",
            )
            .bind(max_attempts as i64)
            .bind(err)
            .bind(&now)
            .bind(task.task_id)
            .bind(*owner)
            .fetch_optional(&mut *conn)
            .await?;
            if matches!(status, Some((s,)) if s == "failed") {
                per_job.entry(task.job_id.clone()).or_default().1 += 1;
            }
        }
        written.push(computed.len() - before);
    }
    results::write(&mut *conn, &computed, &now).await?;
    count_finished(&mut *conn, &per_job, &now).await?;
    Ok(written)
}

/// Most ids bound in one `IN (...)` list.
const IN_CHUNK: usize = 500;

fn push_ids<'a>(qb: &mut QueryBuilder<'_, Sqlite>, ids: impl IntoIterator<Item = &'a i64>) {
    let mut sep = qb.separated(", ");
    for id in ids {
        sep.push_bind(*id);
    }
}

/// Re-queues tasks whose lease expired (their worker died or stalled); tasks that used up
/// their attempts are failed instead. Returns (re-queued, failed).
pub async fn reap(pool: &SqlitePool, max_attempts: u32) -> Result<(usize, usize), StoreError> {
    requeue_running(pool, max_attempts, Some(now_unix())).await
}

/// At start-up, under the database lock ([`crate::store::DbLock`]): every task still
/// `running` was leased by a process that has died (only the lock holder computes), so all
/// of them are re-queued at once instead of after their lease. The interrupted attempt
/// counts, as for an expired lease, so that a weld that kills the process is failed after
/// `max_attempts` restarts instead of crashing it forever. Returns (re-queued, failed).
pub async fn recover(pool: &SqlitePool, max_attempts: u32) -> Result<(usize, usize), StoreError> {
    requeue_running(pool, max_attempts, None).await
}

/// Re-queues (or fails) `running` tasks whose lease ends before `expired_before` (all of
/// them when `None`), and settles their jobs.
async fn requeue_running(
    pool: &SqlitePool,
    max_attempts: u32,
    expired_before: Option<i64>,
) -> Result<(usize, usize), StoreError> {
    let now = now_text();
    let mut tx = crate::store::begin_write(pool).await?;
    let rows: Vec<(String, String)> = sqlx::query_as(
        "UPDATE tasks SET \
           status = CASE WHEN attempts >= ?1 THEN 'failed' ELSE 'queued' END, \
           last_error = CASE WHEN attempts >= ?1 \
             THEN 'lease expired ' || attempts || ' times: the computation crashed or stalled' \
             ELSE last_error END, \
           lease_owner = NULL, lease_until = NULL, updated_at = ?2 \
         WHERE status = 'running' AND (?3 IS NULL OR lease_until < ?3) RETURNING job_id, status",
    )
    .bind(max_attempts as i64)
    .bind(&now)
    .bind(expired_before)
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

/// A connection for the workers' writer: like the pool's, but with `synchronous = NORMAL`
/// and without automatic checkpoints (the writer checkpoints with [`checkpoint`] after
/// releasing its turn). Results, claims and leases can always be recomputed or re-taken from
/// the stored measurements, so their commits need not wait for the disk.
pub async fn connect_worker(pool: &SqlitePool) -> Result<SqliteConnection, StoreError> {
    use sqlx::Connection;
    let mut conn = SqliteConnection::connect_with(&pool.connect_options()).await?;
    sqlx::query("PRAGMA synchronous = NORMAL")
        .execute(&mut conn)
        .await?;
    sqlx::query("PRAGMA wal_autocheckpoint = 0")
        .execute(&mut conn)
        .await?;
    Ok(conn)
}

/// A PASSIVE WAL checkpoint on `conn`: takes no write lock, so uploads commit meanwhile.
pub async fn checkpoint(conn: &mut SqliteConnection) -> Result<(), StoreError> {
    sqlx::query("PRAGMA wal_checkpoint(PASSIVE)")
        .execute(conn)
        .await?;
    Ok(())
}
