//! The `--database sqlite|postgres|postgres://USER@HOST:PORT/` flag of the statistics and
//! dashboard benches, as `benches/service.rs` has it: `sqlite` (default, a file in a
//! temporary directory), `postgres` (a throwaway PostgreSQL server started from the Debian
//! package, as the tests do: `weldforce::store::test_postgres`) or the base URL of a
//! PostgreSQL server (a fresh database is created on it and left there, for looking into it
//! afterwards: its URL is printed on stderr).
//!
//! Included with `#[path]` (a file in a subdirectory of `benches/` is not a bench target).

use std::path::Path;
use weldforce::store::Database;

/// The value of `--database` among the arguments (`sqlite` when absent).
pub fn arg() -> String {
    let v: Vec<String> = std::env::args().collect();
    v.iter()
        .position(|a| a == "--database")
        .map(|i| v.get(i + 1).cloned().unwrap_or_default())
        .unwrap_or_else(|| "sqlite".into())
}

/// True when `flag` is among the arguments.
pub fn flag(flag: &str) -> bool {
    std::env::args().any(|a| a == flag)
}

/// A fresh database of the chosen backend: the SQLite file `name` in `dir`, or a new
/// PostgreSQL database.
pub async fn fresh_database(backend: &str, dir: &Path, name: &str) -> Database {
    match backend {
        "sqlite" => Database::Sqlite(dir.join(name)),
        "postgres" => weldforce::store::test_postgres::fresh_database()
            .await
            .expect("a throwaway PostgreSQL server"),
        url if url.starts_with("postgres://") || url.starts_with("postgresql://") => {
            // Read once, at the first fresh database.
            std::env::set_var("WELDFORCE_TEST_POSTGRES_URL", url);
            weldforce::store::test_postgres::fresh_database()
                .await
                .expect("a database on the given PostgreSQL server")
        }
        other => panic!("--database {other}: expected sqlite, postgres or a postgres:// URL"),
    }
}

/// PostgreSQL only, after a bench's bulk fill: `VACUUM ANALYZE`, so that the visibility map
/// is set (index-only scans read no heap pages) and the planner has statistics, as
/// autovacuum leaves a database in service; without it the first reads of a freshly filled
/// database pay for setting hint bits and the plans rest on guesses. Skipped with
/// `--no-vacuum` (to measure the database as the fill left it). Returns its duration in
/// seconds (0 when not run).
pub async fn vacuum_analyze(db: &weldforce::store::Db) -> Result<f64, sqlx::Error> {
    if !db.is_postgres() || flag("--no-vacuum") {
        return Ok(0.0);
    }
    let t = std::time::Instant::now();
    db.execute_sql("VACUUM ANALYZE").await?;
    Ok(t.elapsed().as_secs_f64())
}
