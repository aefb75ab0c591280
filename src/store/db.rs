//! The two backends behind one handle: an embedded SQLite file (the default) or a PostgreSQL
//! server shared by several instances.
//!
//! Every query of the store is written once, in the SQL both speak (numbered `$N`
//! placeholders, which sqlx-sqlite binds by number too), and type-checked against both
//! drivers by [`on!`]: it runs its body with `c` bound to a `&mut SqliteConnection` or a
//! `&mut PgConnection`, with `Backend` naming the driver (for `QueryBuilder::<Backend>`) and
//! `PG` telling the few statements that must differ which dialect they speak.
//! Not sqlx's `Any` driver: it has no COPY, LISTEN, advisory locks or custom decodes, and
//! rewrites nothing of the dialects.

use sqlx::postgres::PgPool;
use sqlx::{PgConnection, Postgres, Sqlite, SqliteConnection, SqlitePool};
use std::fmt;
use std::path::PathBuf;

/// Where the data lives: `--database` (env `WELDFORCE_DATABASE`). A `postgres://` or
/// `postgresql://` URL chooses PostgreSQL; anything else is a SQLite file path.
#[derive(Clone, PartialEq, Eq)]
pub enum Database {
    /// An SQLite database file (created if missing).
    Sqlite(PathBuf),
    /// A PostgreSQL connection URL.
    Postgres(String),
}

impl Database {
    /// Parses a `--database` value.
    pub fn parse(s: &str) -> Result<Database, String> {
        let t = s.trim();
        if t.is_empty() {
            return Err("the database must be a file path or a postgres:// URL".into());
        }
        let lower = t.to_ascii_lowercase();
        if lower.starts_with("postgres://") || lower.starts_with("postgresql://") {
            t.parse::<sqlx::postgres::PgConnectOptions>()
                .map_err(|e| format!("'{}' is not a PostgreSQL URL: {e}", redact(t)))?;
            return Ok(Database::Postgres(t.to_string()));
        }
        if lower.contains("://") {
            return Err(format!(
                "'{}': only postgres:// URLs or SQLite file paths are supported",
                redact(t)
            ));
        }
        Ok(Database::Sqlite(PathBuf::from(s)))
    }

    /// The SQLite file, if this is one.
    pub fn sqlite_path(&self) -> Option<&std::path::Path> {
        match self {
            Database::Sqlite(p) => Some(p),
            Database::Postgres(_) => None,
        }
    }

    /// True for PostgreSQL.
    pub fn is_postgres(&self) -> bool {
        matches!(self, Database::Postgres(_))
    }

    /// The value to pass as `--database` (the URL with its password, unlike `Display`).
    pub fn arg(&self) -> std::ffi::OsString {
        match self {
            Database::Sqlite(p) => p.clone().into_os_string(),
            Database::Postgres(u) => u.into(),
        }
    }
}

impl std::str::FromStr for Database {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Database::parse(s)
    }
}

impl From<PathBuf> for Database {
    fn from(p: PathBuf) -> Self {
        Database::Sqlite(p)
    }
}

impl From<&PathBuf> for Database {
    fn from(p: &PathBuf) -> Self {
        Database::Sqlite(p.clone())
    }
}

impl From<&Database> for Database {
    fn from(d: &Database) -> Self {
        d.clone()
    }
}

impl From<&std::path::Path> for Database {
    fn from(p: &std::path::Path) -> Self {
        Database::Sqlite(p.to_path_buf())
    }
}

/// The URL with its password replaced by `***` (for logs and messages).
fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let (auth, host) = match rest.rsplit_once('@') {
        Some((a, h)) => (Some(a), h),
        None => (None, rest),
    };
    match auth.and_then(|a| a.split_once(':')) {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

/// Shown without the password.
impl fmt::Display for Database {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Database::Sqlite(p) => write!(f, "{}", p.display()),
            Database::Postgres(u) => f.write_str(&redact(u)),
        }
    }
}

impl fmt::Debug for Database {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Database({self})")
    }
}

/// An open database: a connection pool of either backend. Cheap to clone.
#[derive(Debug, Clone)]
pub enum Db {
    /// SQLite (WAL, one writer at a time).
    Sqlite(SqlitePool),
    /// PostgreSQL.
    Postgres(PgPool),
}

impl Db {
    /// True for PostgreSQL.
    pub fn is_postgres(&self) -> bool {
        matches!(self, Db::Postgres(_))
    }

    /// The SQLite pool, if this is SQLite (its file-level tools: lock, gate, raw loader).
    pub fn sqlite(&self) -> Option<&SqlitePool> {
        match self {
            Db::Sqlite(p) => Some(p),
            Db::Postgres(_) => None,
        }
    }

    /// The backend's name, as `/ready` and the logs say it.
    pub fn backend(&self) -> &'static str {
        match self {
            Db::Sqlite(_) => "sqlite",
            Db::Postgres(_) => "postgres",
        }
    }

    /// Begins a read transaction: one consistent snapshot for several statements (SQLite:
    /// deferred, takes no write lock; PostgreSQL: READ COMMITTED as configured, so use it for
    /// grouping, not isolation).
    pub async fn begin(&self) -> Result<Tx<'static>, sqlx::Error> {
        Ok(match self {
            Db::Sqlite(p) => Tx::Sqlite(p.begin().await?),
            Db::Postgres(p) => Tx::Postgres(p.begin().await?),
        })
    }

    /// Runs one statement without parameters; returns the rows it changed (tests, tools).
    pub async fn execute_sql(&self, sql: &str) -> Result<u64, sqlx::Error> {
        Ok(match self {
            Db::Sqlite(p) => sqlx::query(sql).execute(p).await?.rows_affected(),
            Db::Postgres(p) => sqlx::query(sql).execute(p).await?.rows_affected(),
        })
    }

    /// Every row of a query without parameters, decoded as `T` on either backend (tests,
    /// tools).
    pub async fn fetch_all_as<T>(&self, sql: &str) -> Result<Vec<T>, sqlx::Error>
    where
        T: for<'r> sqlx::FromRow<'r, sqlx::sqlite::SqliteRow>
            + for<'r> sqlx::FromRow<'r, sqlx::postgres::PgRow>
            + Send
            + Unpin,
    {
        match self {
            Db::Sqlite(p) => sqlx::query_as(sql).fetch_all(p).await,
            Db::Postgres(p) => sqlx::query_as(sql).fetch_all(p).await,
        }
    }

    /// The one row of a query without parameters, decoded as `T` (tests, tools).
    pub async fn fetch_one_as<T>(&self, sql: &str) -> Result<T, sqlx::Error>
    where
        T: for<'r> sqlx::FromRow<'r, sqlx::sqlite::SqliteRow>
            + for<'r> sqlx::FromRow<'r, sqlx::postgres::PgRow>
            + Send
            + Unpin,
    {
        match self {
            Db::Sqlite(p) => sqlx::query_as(sql).fetch_one(p).await,
            Db::Postgres(p) => sqlx::query_as(sql).fetch_one(p).await,
        }
    }

    /// Closes every connection of the pool.
    pub async fn close(&self) {
        match self {
            Db::Sqlite(p) => p.close().await,
            Db::Postgres(p) => p.close().await,
        }
    }
}

impl From<SqlitePool> for Db {
    fn from(p: SqlitePool) -> Self {
        Db::Sqlite(p)
    }
}

impl From<PgPool> for Db {
    fn from(p: PgPool) -> Self {
        Db::Postgres(p)
    }
}

/// A transaction of either backend, from [`crate::store::begin_write`] or [`Conn::begin`].
#[derive(Debug)]
pub enum Tx<'c> {
    /// SQLite (begun IMMEDIATE: it holds the write lock).
    Sqlite(sqlx::Transaction<'c, Sqlite>),
    /// PostgreSQL.
    Postgres(sqlx::Transaction<'c, Postgres>),
}

impl Tx<'_> {
    /// Commits.
    pub async fn commit(self) -> Result<(), sqlx::Error> {
        match self {
            Tx::Sqlite(t) => t.commit().await,
            Tx::Postgres(t) => t.commit().await,
        }
    }

    /// Rolls back.
    pub async fn rollback(self) -> Result<(), sqlx::Error> {
        match self {
            Tx::Sqlite(t) => t.rollback().await,
            Tx::Postgres(t) => t.rollback().await,
        }
    }

    /// True for PostgreSQL.
    pub fn is_postgres(&self) -> bool {
        matches!(self, Tx::Postgres(_))
    }
}

/// A connection held outside the pool (the workers' writer keeps one).
#[derive(Debug)]
pub enum Conn {
    /// SQLite.
    Sqlite(SqliteConnection),
    /// PostgreSQL.
    Postgres(PgConnection),
}

impl Conn {
    /// Begins a write transaction on this connection (SQLite: IMMEDIATE, so the write lock
    /// is taken at once).
    pub async fn begin(&mut self) -> Result<Tx<'_>, sqlx::Error> {
        use sqlx::Connection;
        Ok(match self {
            Conn::Sqlite(c) => Tx::Sqlite(c.begin_with("BEGIN IMMEDIATE").await?),
            Conn::Postgres(c) => Tx::Postgres(c.begin().await?),
        })
    }

    /// Closes the connection.
    pub async fn close(self) -> Result<(), sqlx::Error> {
        use sqlx::Connection;
        match self {
            Conn::Sqlite(c) => c.close().await,
            Conn::Postgres(c) => c.close().await,
        }
    }
}

/// Where a statement runs: a pool (a connection is taken for the call) or a connection or
/// transaction the caller holds. Every store function takes `impl Into<Ex>`, so callers pass
/// `&db`, `&mut tx` or `&mut conn` alike.
pub enum Ex<'a> {
    /// SQLite.
    Sqlite(SqliteEx<'a>),
    /// PostgreSQL.
    Postgres(PgEx<'a>),
}

/// An SQLite [`Ex`].
pub enum SqliteEx<'a> {
    /// Take a connection from the pool.
    Pool(&'a SqlitePool),
    /// Use this one.
    Conn(&'a mut SqliteConnection),
}

/// A PostgreSQL [`Ex`].
pub enum PgEx<'a> {
    /// Take a connection from the pool.
    Pool(&'a PgPool),
    /// Use this one.
    Conn(&'a mut PgConnection),
}

impl<'a> From<&'a Db> for Ex<'a> {
    fn from(db: &'a Db) -> Self {
        match db {
            Db::Sqlite(p) => Ex::Sqlite(SqliteEx::Pool(p)),
            Db::Postgres(p) => Ex::Postgres(PgEx::Pool(p)),
        }
    }
}

impl<'a> From<&'a mut Tx<'_>> for Ex<'a> {
    fn from(tx: &'a mut Tx<'_>) -> Self {
        match tx {
            Tx::Sqlite(t) => Ex::Sqlite(SqliteEx::Conn(&mut *t)),
            Tx::Postgres(t) => Ex::Postgres(PgEx::Conn(&mut *t)),
        }
    }
}

impl<'a> From<&'a mut Conn> for Ex<'a> {
    fn from(c: &'a mut Conn) -> Self {
        match c {
            Conn::Sqlite(c) => Ex::Sqlite(SqliteEx::Conn(c)),
            Conn::Postgres(c) => Ex::Postgres(PgEx::Conn(c)),
        }
    }
}

impl<'a> From<&'a mut SqliteConnection> for Ex<'a> {
    fn from(c: &'a mut SqliteConnection) -> Self {
        Ex::Sqlite(SqliteEx::Conn(c))
    }
}

impl<'a> From<&'a mut PgConnection> for Ex<'a> {
    fn from(c: &'a mut PgConnection) -> Self {
        Ex::Postgres(PgEx::Conn(c))
    }
}

impl<'a> From<&'a SqlitePool> for Ex<'a> {
    fn from(p: &'a SqlitePool) -> Self {
        Ex::Sqlite(SqliteEx::Pool(p))
    }
}

impl<'a> From<&'a PgPool> for Ex<'a> {
    fn from(p: &'a PgPool) -> Self {
        Ex::Postgres(PgEx::Pool(p))
    }
}

/// Runs `$body` on a connection of `$ex` (anything `Into<Ex>`): `$c` is a
/// `&mut SqliteConnection` or a `&mut PgConnection`, `Backend` the driver type and `PG` true
/// on PostgreSQL. The body is compiled once per backend; `?` inside it returns from the
/// enclosing function (whose error type takes `sqlx::Error`).
macro_rules! on {
    ($ex:expr, $c:ident => $body:expr) => {{
        match ::core::convert::Into::<$crate::store::db::Ex<'_>>::into($ex) {
            $crate::store::db::Ex::Sqlite(e) => {
                #[allow(unused_mut)]
                let mut _held;
                let $c: &mut ::sqlx::SqliteConnection = match e {
                    $crate::store::db::SqliteEx::Pool(p) => {
                        _held = p.acquire().await?;
                        &mut *_held
                    }
                    $crate::store::db::SqliteEx::Conn(c) => c,
                };
                #[allow(dead_code)]
                type Backend = ::sqlx::Sqlite;
                #[allow(dead_code)]
                const PG: bool = false;
                $body
            }
            $crate::store::db::Ex::Postgres(e) => {
                #[allow(unused_mut)]
                let mut _held;
                let $c: &mut ::sqlx::PgConnection = match e {
                    $crate::store::db::PgEx::Pool(p) => {
                        _held = p.acquire().await?;
                        &mut *_held
                    }
                    $crate::store::db::PgEx::Conn(c) => c,
                };
                #[allow(dead_code)]
                type Backend = ::sqlx::Postgres;
                #[allow(dead_code)]
                const PG: bool = true;
                $body
            }
        }
    }};
}
pub(crate) use on;

/// Pushes `{column} IN ($1, $2, ...)`, binding `values` in order (`column` is pushed as
/// given, so it may carry a leading ` AND ` or an alias). `values` must not be empty.
pub(crate) fn push_in<'args, DB: sqlx::Database, T>(
    qb: &mut sqlx::QueryBuilder<'args, DB>,
    column: &str,
    values: impl IntoIterator<Item = T>,
) where
    T: sqlx::Encode<'args, DB> + sqlx::Type<DB> + 'args,
{
    qb.push(column).push(" IN (");
    let mut sep = qb.separated(", ");
    for v in values {
        sep.push_bind(v);
    }
    qb.push(")");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scheme_chooses_the_backend() {
        assert_eq!(
            Database::parse("weldforce.db").unwrap(),
            Database::Sqlite(PathBuf::from("weldforce.db"))
        );
        let pg = Database::parse("postgres://wf:secret@db.example:5432/weldforce").unwrap();
        assert!(pg.is_postgres());
        assert_eq!(
            pg.to_string(),
            "postgres://wf:***@db.example:5432/weldforce"
        );
        assert!(Database::parse("postgresql://localhost/wf")
            .unwrap()
            .is_postgres());
        let e = Database::parse("mysql://localhost/wf").unwrap_err();
        assert!(e.contains("only postgres://"), "{e}");
        assert!(Database::parse("  ").is_err());
        let e = Database::parse("postgres://wf:pw@host:notaport/db").unwrap_err();
        assert!(
            e.contains("not a PostgreSQL URL") && !e.contains("pw@"),
            "{e}"
        );
    }
}
