//! SQLite storage: opening and migrating the database, and the queries of each table group.
//!
//! The schema is documented at the top of `migrations/0001_init.sql`; column names equal
//! the JSON field names of the API. Runtime-checked `sqlx::query*` only (no `query!` macros).

pub mod measurements;
pub mod population;
pub mod results;
pub mod sections;
pub mod tokens;
pub mod welds;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::SqlitePool;
use std::path::Path;
use std::time::Duration;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

/// The embedded migrations of `migrations/`.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");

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
}

/// Opens (creating if missing) the SQLite database at `path` in WAL mode, with
/// `max_connections` pooled connections, and applies pending migrations.
pub async fn open(path: &Path, max_connections: u32) -> Result<SqlitePool, StoreError> {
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
    population::backfill_compact_forces(&pool).await?;
    Ok(pool)
}

/// True when the database answers and every embedded migration is applied successfully.
pub async fn ready(pool: &SqlitePool) -> Result<bool, StoreError> {
    let applied: Vec<(i64,)> =
        sqlx::query_as("SELECT version FROM _sqlx_migrations WHERE success = 1")
            .fetch_all(pool)
            .await?;
    Ok(MIGRATOR
        .iter()
        .all(|m| applied.iter().any(|(v,)| *v == m.version)))
}

/// Begins a write transaction that takes the write lock at once, so that a read followed
/// by a write in the same transaction cannot fail with SQLITE_BUSY half-way.
pub async fn begin_write(
    pool: &SqlitePool,
) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, sqlx::Error> {
    pool.begin_with("BEGIN IMMEDIATE").await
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
}
