//! Storage on SQLite (the embedded default) or PostgreSQL: opening and migrating the
//! database, and the queries of each table group, each written once for both ([`db::on`]).
//!
//! The schema is documented at the top of `migrations/0001_init.sql` (PostgreSQL:
//! `migrations/postgres/`); column names equal the JSON field names of the API.
//! Runtime-checked `sqlx::query*` only (no `query!` macros).

mod contact;
pub mod db;
pub mod measurements;
pub mod population;
pub mod queue;
pub mod results;
pub mod sections;
pub mod sessions;
pub mod sign_in_codes;
pub mod staleness;
pub mod test_postgres;
pub mod tokens;
pub mod views;
pub mod welds;

pub use db::{Conn, Database, Db, Ex, Tx};
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::SqlitePool;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock, Mutex, Weak};
use std::time::Duration;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

/// The embedded SQLite migrations of `migrations/`.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");

/// The embedded PostgreSQL migrations of `migrations/postgres/`. Two folders rather than one
/// common subset: the types differ (BYTEA, DOUBLE PRECISION, identity columns, collations),
/// and SQLite's landed migrations (ALTER TABLE steps, WITHOUT ROWID) must not change.
pub static MIGRATOR_POSTGRES: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

/// A storage failure.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database reported an error.
    #[error("database: {0}")]
    Db(#[from] sqlx::Error),
    /// Migrations could not be applied.
    #[error("migration: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A stored value could not be decoded (a bug or a hand-edited database).
    #[error("corrupt stored data: {0}")]
    Corrupt(String),
    /// Another process serves this database (it holds the lock file).
    #[error(
        "{database} is in use by another weldforce process (it holds {lock}); \
         stop that process or use another --database"
    )]
    Locked {
        /// The database file.
        database: String,
        /// Its lock file.
        lock: String,
    },
    /// The lock file could not be created or locked.
    #[error("cannot lock {lock}: {source}")]
    LockFile {
        /// The lock file.
        lock: String,
        /// Why.
        source: std::io::Error,
    },
}

/// Exclusive use of a database by one serving process: an OS lock (`flock` on Unix) on
/// `<database>.lock`, held while this value lives. The OS releases it when the process
/// ends in any way, SIGKILL included, so a crashed server never leaves a stale lock behind;
/// a clean drop also removes the file.
///
/// A separate file rather than the database itself: SQLite locks its files with POSIX
/// record locks, which a process loses on *every* descriptor of the file as soon as it
/// closes any one of them, so a second descriptor on the database would be a hazard.
#[derive(Debug)]
pub struct DbLock {
    file: Option<std::fs::File>,
    path: PathBuf,
}

/// Attempts at taking a lock file that a releasing holder removes meanwhile.
const LOCK_ATTEMPTS: usize = 5;

impl DbLock {
    /// Takes the lock of `database`, or fails at once with [`StoreError::Locked`] if another
    /// process (or another `DbLock` of this process) holds it.
    pub fn acquire(database: &Path) -> Result<DbLock, StoreError> {
        let mut name = database.as_os_str().to_owned();
        name.push(".lock");
        let path = PathBuf::from(name);
        let shown = path.display().to_string();
        let io_err = |source| StoreError::LockFile {
            lock: shown.clone(),
            source,
        };
        for _ in 0..LOCK_ATTEMPTS {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(io_err)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(StoreError::Locked {
                        database: database.display().to_string(),
                        lock: shown,
                    })
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io_err(e)),
            }
            // The holder we waited for may have removed the file between our open and our
            // lock: then we hold a lock on a file nobody else will see. Retry on the new one.
            if same_file(&file, &path) {
                return Ok(DbLock {
                    file: Some(file),
                    path,
                });
            }
        }
        Err(io_err(std::io::Error::other(
            "the lock file keeps being replaced",
        )))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(unix)]
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &std::fs::File, path: &Path) -> bool {
    // Elsewhere an open file cannot be removed (see `Drop`), so it cannot be replaced.
    path.exists()
}

impl Drop for DbLock {
    fn drop(&mut self) {
        // Removed while still locked, so nobody can lock this file after us: a newcomer that
        // opened it meanwhile sees it is gone (see `acquire`) and creates a new one.
        #[cfg(unix)]
        let _ = std::fs::remove_file(&self.path);
        drop(self.file.take());
    }
}

/// Writers of this process waiting to begin a write transaction on one database file.
/// The workers' result writer lets them go first ([`WriteGate::until_idle`]): uploads must
/// not queue behind a backlog of result commits that nobody is waiting for.
#[derive(Debug, Default)]
pub struct WriteGate {
    waiting: AtomicUsize,
    idle: tokio::sync::Notify,
    /// Held by the result writer for each of its transactions.
    turn: tokio::sync::Mutex<()>,
}

impl WriteGate {
    /// Held by the workers' writer for the length of one transaction: [`begin_write`] waits
    /// for it to be free before asking SQLite for the lock, so that an upload is not left to
    /// SQLite's busy handler (which polls with sleeps of up to 100 ms) behind the writer.
    pub async fn turn(&self) -> tokio::sync::MutexGuard<'_, ()> {
        self.turn.lock().await
    }

    /// Writers now waiting in [`begin_write`].
    pub fn waiting(&self) -> usize {
        self.waiting.load(Ordering::Acquire)
    }

    /// Waits until no writer waits in [`begin_write`], but at most `max` (so that a flood
    /// of uploads delays result commits but cannot stop them).
    pub async fn until_idle(&self, max: Duration) {
        let deadline = tokio::time::Instant::now() + max;
        loop {
            let idle = self.idle.notified();
            tokio::pin!(idle);
            // Registered before the check, so a wake-up in between is not lost.
            idle.as_mut().enable();
            if self.waiting() == 0 {
                return;
            }
            if tokio::time::timeout_at(deadline, idle).await.is_err() {
                return;
            }
        }
    }
}

/// Counts a waiting writer for as long as it lives (also when its future is dropped).
struct Waiting(Arc<WriteGate>);

impl Waiting {
    fn new(gate: Arc<WriteGate>) -> Self {
        gate.waiting.fetch_add(1, Ordering::AcqRel);
        Self(gate)
    }
}

impl Drop for Waiting {
    fn drop(&mut self) {
        if self.0.waiting.fetch_sub(1, Ordering::AcqRel) == 1 {
            self.0.idle.notify_waiters();
        }
    }
}

/// Gates by database file. Weak: a gate lives while someone uses it (a waiting writer or a
/// result writer), so the map holds only as many live entries as databases in use.
static GATES: LazyLock<Mutex<HashMap<PathBuf, Weak<WriteGate>>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// The [`WriteGate`] of the database file of `pool`.
pub fn write_gate(pool: &SqlitePool) -> Arc<WriteGate> {
    let key = pool.connect_options().get_filename().to_path_buf();
    let Ok(mut gates) = GATES.lock() else {
        // Poisoned (a panic while holding it, which the code above cannot do): an unshared
        // gate only loses the priority of uploads, never correctness.
        return Arc::new(WriteGate::default());
    };
    if let Some(g) = gates.get(&key).and_then(Weak::upgrade) {
        return g;
    }
    gates.retain(|_, g| g.strong_count() > 0);
    let g = Arc::new(WriteGate::default());
    gates.insert(key, Arc::downgrade(&g));
    g
}

/// Opens `database` with `max_connections` pooled connections and applies pending
/// migrations. SQLite: created if missing, in WAL mode. PostgreSQL: the database must exist;
/// the migrations run under sqlx's advisory lock, so instances starting together apply them
/// once.
pub async fn open(database: impl Into<Database>, max_connections: u32) -> Result<Db, StoreError> {
    match &database.into() {
        Database::Sqlite(path) => Ok(Db::Sqlite(open_sqlite(path, max_connections).await?)),
        Database::Postgres(url) => {
            let opts: PgConnectOptions = url.parse()?;
            let pool = PgPoolOptions::new()
                .max_connections(max_connections.max(1))
                .acquire_timeout(Duration::from_secs(30))
                // No JIT: its compile time (50–60 ms) is paid on the statistics' scans, whose
                // estimated cost crosses the JIT threshold, and never earned back on the
                // index scans of this service.
                .connect_with(opts.application_name("weldforce").options([("jit", "off")]))
                .await?;
            MIGRATOR_POSTGRES.run(&pool).await?;
            let db = Db::Postgres(pool);
            population::backfill_compact_forces(&db).await?;
            measurements::backfill_warnings(&db).await?;
            Ok(db)
        }
    }
}

/// Opens (creating if missing) the SQLite database at `path` in WAL mode, with
/// `max_connections` pooled connections, and applies pending migrations.
async fn open_sqlite(path: &Path, max_connections: u32) -> Result<SqlitePool, StoreError> {
    let opts = SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        // WAL + FULL: every commit is synced to disk, so an upload answered 202 survives a power
        // loss too, not only a process kill (NORMAL would lose the last commits before a checkpoint).
        .synchronous(SqliteSynchronous::Full)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(10));
    let pool = SqlitePoolOptions::new()
        .max_connections(max_connections.max(1))
        .acquire_timeout(Duration::from_secs(30))
        .connect_with(opts)
        .await?;
    MIGRATOR.run(&pool).await?;
    let db = Db::Sqlite(pool.clone());
    population::backfill_compact_forces(&db).await?;
    measurements::backfill_warnings(&db).await?;
    Ok(pool)
}

/// True when the database answers and every embedded migration is applied successfully.
pub async fn ready(db: &Db) -> Result<bool, StoreError> {
    let migrator = match db {
        Db::Sqlite(_) => &MIGRATOR,
        Db::Postgres(_) => &MIGRATOR_POSTGRES,
    };
    let applied: Vec<(i64,)> = db::on!(db, c => {
        sqlx::query_as("SELECT version FROM _sqlx_migrations WHERE success")
            .fetch_all(&mut *c)
            .await?
    });
    Ok(migrator
        .iter()
        .all(|m| applied.iter().any(|(v,)| *v == m.version)))
}

/// Begins a write transaction. SQLite: one that takes the write lock at once, so that a
/// read followed by a write in the same transaction cannot fail with SQLITE_BUSY half-way;
/// while it waits for the lock it is counted in the database's [`WriteGate`], so that the
/// workers' result writer does not start another commit ahead of it. PostgreSQL: a plain
/// transaction (row locks and MVCC; writers do not exclude each other).
pub async fn begin_write(db: &Db) -> Result<Tx<'static>, sqlx::Error> {
    match db {
        Db::Sqlite(pool) => {
            let gate = write_gate(pool);
            let _waiting = Waiting::new(Arc::clone(&gate));
            // The writer starts no new transaction while this one waits (see `until_idle`), so
            // once its current one has ended, BEGIN IMMEDIATE finds the lock free.
            drop(gate.turn().await);
            Ok(Tx::Sqlite(pool.begin_with("BEGIN IMMEDIATE").await?))
        }
        Db::Postgres(pool) => Ok(Tx::Postgres(pool.begin().await?)),
    }
}

/// Now, as stored: UTC RFC 3339 at one-second resolution.
pub fn now_text() -> String {
    format_time(OffsetDateTime::now_utc())
}

/// Now as unix seconds (lease arithmetic).
pub fn now_unix() -> i64 {
    OffsetDateTime::now_utc().unix_timestamp()
}

/// Formats a time as stored: UTC, whole seconds, `Z` suffix.
pub fn format_time(t: OffsetDateTime) -> String {
    let t = t
        .to_offset(time::UtcOffset::UTC)
        .replace_nanosecond(0)
        .unwrap_or(t);
    t.format(&Rfc3339)
        .unwrap_or_else(|_| t.unix_timestamp().to_string())
}

/// Parses an RFC 3339 timestamp and normalises it to the stored form.
pub fn parse_time(s: &str) -> Result<String, String> {
    // Echo at most 60 characters of an absurd input.
    let shown: String = s.chars().take(60).collect();
    let t = OffsetDateTime::parse(s.trim(), &Rfc3339)
        .map_err(|e| format!("'{shown}' is not an RFC 3339 timestamp ({e})"))?;
    let year = t.to_offset(time::UtcOffset::UTC).year();
    if !(1970..=2200).contains(&year) {
        return Err(format!("'{shown}' is outside the years 1970–2200"));
    }
    Ok(format_time(t))
}

/// A random lowercase hex string of `bytes` random bytes.
pub fn random_hex(bytes: usize) -> String {
    let mut buf = vec![0u8; bytes];
    // getrandom only fails when the OS has no entropy source at all; a time-based fill keeps
    // ids unique in that (theoretical) case rather than panicking.
    if getrandom::fill(&mut buf).is_err() {
        let t = OffsetDateTime::now_utc().unix_timestamp_nanos() as u128;
        for (i, b) in buf.iter_mut().enumerate() {
            *b = (t >> ((i % 16) * 8)) as u8 ^ (i as u8).wrapping_mul(151);
        }
    }
    hex(&buf)
}

/// Lowercase hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Encodes heights as the stored BLOB: little-endian f64 per sample.
pub fn encode_heights(z_mm: &[f64]) -> Vec<u8> {
    let mut out = Vec::with_capacity(z_mm.len() * 8);
    for z in z_mm {
        out.extend_from_slice(&z.to_le_bytes());
    }
    out
}

/// Decodes the stored heights BLOB.
pub fn decode_heights(blob: &[u8]) -> Result<Vec<f64>, StoreError> {
    if !blob.len().is_multiple_of(8) {
        return Err(StoreError::Corrupt(format!(
            "heights blob of {} bytes is not a multiple of 8",
            blob.len()
        )));
    }
    Ok(blob
        .chunks_exact(8)
        .map(|c| {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            f64::from_le_bytes(a)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_normalise_to_utc_seconds() {
        assert_eq!(
            parse_time("2026-03-01T11:00:00.75+01:00").unwrap(),
            "2026-03-01T10:00:00Z"
        );
        assert!(parse_time("yesterday").is_err());
        assert!(parse_time("1900-01-01T00:00:00Z").is_err());
    }

    #[test]
    fn heights_round_trip() {
        let z = vec![0.0, -1.5, 19.99, 1e-9];
        assert_eq!(decode_heights(&encode_heights(&z)).unwrap(), z);
        assert!(decode_heights(&[1, 2, 3]).is_err());
    }

    #[test]
    fn a_database_is_locked_once_and_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("x.db");
        let first = DbLock::acquire(&db).unwrap();
        assert!(first.path().exists());
        let again = DbLock::acquire(&db).unwrap_err();
        assert!(matches!(again, StoreError::Locked { .. }), "{again}");
        let msg = again.to_string();
        assert!(msg.contains("in use by another weldforce process"), "{msg}");
        assert!(msg.contains("x.db.lock"), "{msg}");
        // Another database next to it is independent.
        let other = DbLock::acquire(&dir.path().join("y.db")).unwrap();
        drop(first);
        assert!(
            !dir.path().join("x.db.lock").exists(),
            "a clean drop removes the file"
        );
        let second = DbLock::acquire(&db).unwrap();
        drop((second, other));
    }

    #[test]
    fn a_lock_in_a_missing_directory_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let e = DbLock::acquire(&dir.path().join("no/such/dir/x.db")).unwrap_err();
        assert!(matches!(e, StoreError::LockFile { .. }), "{e}");
    }

    #[tokio::test]
    async fn begin_write_counts_its_wait_and_uncounts_it_when_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let db = open(&dir.path().join("g.db"), 2).await.unwrap();
        let pool = db.sqlite().unwrap().clone();
        let gate = write_gate(&pool);
        assert_eq!(gate.waiting(), 0);
        // The gate's turn is held (as by the result writer): a writer waits, counted.
        let turn = gate.turn().await;
        let waiting = tokio::spawn({
            let db = db.clone();
            async move { begin_write(&db).await.map(|_| ()) }
        });
        while gate.waiting() == 0 {
            tokio::task::yield_now().await;
        }
        assert_eq!(gate.waiting(), 1);
        // An abandoned wait (a client that went away) is not counted forever.
        waiting.abort();
        let _ = waiting.await;
        assert_eq!(gate.waiting(), 0);
        drop(turn);
        // Once the turn is free a writer begins at once and leaves the count at zero.
        let tx = begin_write(&db).await.unwrap();
        assert_eq!(gate.waiting(), 0);
        tx.rollback().await.unwrap();
        // `until_idle` returns at once when nobody waits.
        gate.until_idle(Duration::from_secs(3600)).await;
        // The same file has one gate; another file has its own.
        assert!(Arc::ptr_eq(&gate, &write_gate(&pool)));
        let other = open(&dir.path().join("h.db"), 1).await.unwrap();
        assert!(!Arc::ptr_eq(&gate, &write_gate(other.sqlite().unwrap())));
    }
}
