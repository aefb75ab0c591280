//! A throwaway PostgreSQL server for the tests: started once per test process from the
//! Debian `postgresql` package (`initdb` + `pg_ctl` on a temporary directory, a free port on
//! 127.0.0.1, no fsync), stopped and removed when the process ends in any way. Every test
//! gets a database of its own on it ([`fresh_database`]).
//!
//! `WELDFORCE_TEST_POSTGRES_URL=postgres://…/` uses an existing server instead (each test
//! still creates its own database there).

use super::Database;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// True when the tests that need PostgreSQL should run: `WELDFORCE_TEST_POSTGRES=1`, or in
/// CI (`CI` set and not `false`/`0`), or when `WELDFORCE_TEST_BACKEND=postgres` asks for
/// the whole suite on PostgreSQL.
pub fn requested() -> bool {
    let on = |name: &str| {
        std::env::var(name)
            .ok()
            .is_some_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"))
    };
    on("WELDFORCE_TEST_POSTGRES") || on("CI") || backend_is_postgres()
}

/// True when `WELDFORCE_TEST_BACKEND=postgres`: the suites that honour it run against
/// PostgreSQL instead of SQLite.
pub fn backend_is_postgres() -> bool {
    std::env::var("WELDFORCE_TEST_BACKEND").is_ok_and(|v| v.eq_ignore_ascii_case("postgres"))
}

/// The running test server: its base URL (no database name).
struct Server {
    base: String,
    /// Held open for the life of the process: its guardian stops the server once it closes.
    _guard: Option<std::process::ChildStdin>,
}

static SERVER: OnceLock<Result<Server, String>> = OnceLock::new();

/// A new, empty database on the test server, as a `--database` value.
pub async fn fresh_database() -> Result<Database, String> {
    let base = server()?;
    let name = format!("wf_test_{}", super::random_hex(8));
    let admin = format!("{base}postgres");
    let mut conn = <sqlx::PgConnection as sqlx::Connection>::connect(&admin)
        .await
        .map_err(|e| format!("cannot reach the test PostgreSQL at {admin}: {e}"))?;
    sqlx::query(&format!("CREATE DATABASE {name}"))
        .execute(&mut conn)
        .await
        .map_err(|e| format!("cannot create the test database {name}: {e}"))?;
    let _ = sqlx::Connection::close(conn).await;
    Ok(Database::Postgres(format!("{base}{name}")))
}

/// The test server's base URL (`postgres://postgres@127.0.0.1:PORT/`), starting it first.
pub fn server() -> Result<String, String> {
    let s = SERVER.get_or_init(|| {
        if let Ok(url) = std::env::var("WELDFORCE_TEST_POSTGRES_URL") {
            let base = if url.ends_with('/') {
                url
            } else {
                format!("{url}/")
            };
            return Ok(Server { base, _guard: None });
        }
        start()
    });
    match s {
        Ok(s) => Ok(s.base.clone()),
        Err(e) => Err(e.clone()),
    }
}

/// The newest `…/postgresql/<version>/bin` that has `initdb` (`WELDFORCE_PG_BIN` overrides).
fn bin_dir() -> Result<PathBuf, String> {
    if let Ok(dir) = std::env::var("WELDFORCE_PG_BIN") {
        return Ok(PathBuf::from(dir));
    }
    let root = Path::new("/usr/lib/postgresql");
    let mut versions: Vec<(u32, PathBuf)> = std::fs::read_dir(root)
        .map_err(|e| {
            format!(
                "PostgreSQL is not installed ({}: {e}); install the Debian package \
                 `postgresql` or set WELDFORCE_TEST_POSTGRES_URL",
                root.display()
            )
        })?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let v: u32 = e.file_name().to_str()?.parse().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").exists().then_some((v, bin))
        })
        .collect();
    versions.sort();
    versions
        .pop()
        .map(|(_, b)| b)
        .ok_or_else(|| format!("no initdb under {}", root.display()))
}

/// Runs `cmd` as `user` (when we are root: initdb refuses to run as root).
fn as_user(cmd: &mut Command, user: Option<(u32, u32)>) -> &mut Command {
    #[cfg(unix)]
    if let Some((uid, gid)) = user {
        use std::os::unix::process::CommandExt;
        cmd.uid(uid).gid(gid);
    }
    cmd
}

/// uid and gid of the `postgres` account, when this process runs as root.
fn unprivileged_user() -> Result<Option<(u32, u32)>, String> {
    #[cfg(unix)]
    {
        // SAFETY: geteuid has no preconditions; getpwnam reads a static record, copied at once.
        if unsafe { libc::geteuid() } != 0 {
            return Ok(None);
        }
        let name = c"postgres";
        let pw = unsafe { libc::getpwnam(name.as_ptr()) };
        if pw.is_null() {
            return Err("running as root and there is no `postgres` user to run initdb".into());
        }
        let (uid, gid) = unsafe { ((*pw).pw_uid, (*pw).pw_gid) };
        Ok(Some((uid, gid)))
    }
    #[cfg(not(unix))]
    Ok(None)
}

fn free_port() -> Result<u16, String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    l.local_addr().map(|a| a.port()).map_err(|e| e.to_string())
}

fn run(cmd: &mut Command, what: &str) -> Result<(), String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{what}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{what} failed: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

fn start() -> Result<Server, String> {
    let bin = bin_dir()?;
    let user = unprivileged_user()?;
    let dir = std::env::temp_dir().join(format!(
        "weldforce-pg-{}-{}",
        std::process::id(),
        super::random_hex(4)
    ));
    let data = dir.join("data");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    #[cfg(unix)]
    if let Some((uid, gid)) = user {
        std::os::unix::fs::chown(&dir, Some(uid), Some(gid))
            .map_err(|e| format!("chown {}: {e}", dir.display()))?;
    }
    run(
        as_user(&mut Command::new(bin.join("initdb")), user)
            .arg("-D")
            .arg(&data)
            .args([
                "--auth=trust",
                "--username=postgres",
                "--encoding=UTF8",
                "--locale=C",
                "--no-sync",
            ]),
        "initdb",
    )?;
    // A port taken between our probe and the server's bind fails the start: try a few.
    let mut last = String::new();
    for _ in 0..5 {
        let port = free_port()?;
        let opts = format!(
            "-p {port} -k {} -c listen_addresses=127.0.0.1 -c fsync=off \
             -c synchronous_commit=off -c full_page_writes=off -c max_connections=300 \
             -c shared_buffers=128MB",
            dir.display()
        );
        let started = run(
            as_user(&mut Command::new(bin.join("pg_ctl")), user)
                .arg("-D")
                .arg(&data)
                .arg("-o")
                .arg(&opts)
                .arg("-l")
                .arg(dir.join("log"))
                .args(["-w", "-t", "60", "start"]),
            "pg_ctl start",
        );
        match started {
            Ok(()) => {
                let guard = guardian(&data, &dir)?;
                return Ok(Server {
                    base: format!("postgres://postgres@127.0.0.1:{port}/"),
                    _guard: Some(guard),
                });
            }
            Err(e) => last = e,
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Err(last)
}

/// A shell that waits for its stdin to close (this process ended, however it ended) and
/// then stops the server (SIGQUIT to the postmaster: immediate shutdown) and removes its
/// directory.
fn guardian(data: &Path, dir: &Path) -> Result<std::process::ChildStdin, String> {
    let script = format!(
        "cat >/dev/null; pid=$(head -n 1 '{pidfile}' 2>/dev/null); \
         [ -n \"$pid\" ] && kill -QUIT \"$pid\" 2>/dev/null; \
         for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 \"$pid\" 2>/dev/null || break; sleep 0.2; done; \
         rm -rf '{dir}'",
        pidfile = data.join("postmaster.pid").display(),
        dir = dir.display()
    );
    let mut child = Command::new("/bin/sh")
        .arg("-c")
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot start the server's guardian: {e}"))?;
    child
        .stdin
        .take()
        .ok_or_else(|| "the guardian has no stdin".to_string())
}
