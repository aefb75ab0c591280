//! `weldforce serve` as a child process, for the tests that kill, restart or run it twice.

use super::http;
use serde_json::Value;
use std::ffi::OsStr;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_weldforce");

/// A free TCP port on 127.0.0.1 (free when asked; a test binds it soon after).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A running `weldforce serve`, killed (SIGKILL) and reaped when dropped, so a failing test
/// leaves no process behind.
pub struct Server(pub Child);

impl Drop for Server {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

impl Server {
    /// SIGKILL, then reap.
    pub fn sigkill(&mut self) {
        self.0.kill().unwrap();
        self.0.wait().unwrap();
    }
}

/// `weldforce serve` on `db` (a file path or a postgres:// URL) at 127.0.0.1:`port` with
/// `workers` compute threads and leases of `lease_secs`, logging warnings.
pub fn serve_cmd(db: impl AsRef<OsStr>, port: u16, workers: u32, lease_secs: u32) -> Command {
    let mut c = Command::new(BIN);
    c.args(["serve", "--listen", &format!("127.0.0.1:{port}")])
        .args(["--workers", &workers.to_string()])
        .args(["--lease-secs", &lease_secs.to_string()])
        .arg("--database")
        .arg(db.as_ref())
        .env("RUST_LOG", "warn")
        .env_remove("WELDFORCE_DATABASE");
    c
}

/// Starts `cmd` with its stderr appended to `log`.
pub fn spawn_logged(mut cmd: Command, log: &Path) -> Server {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .unwrap();
    cmd.stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .map(Server)
        .unwrap()
}

/// Waits (at most 60 s) until `/readyz` at `addr` answers 200.
pub async fn wait_ready(addr: SocketAddr) {
    let start = Instant::now();
    loop {
        if let Ok(r) = http(addr, "GET", "/readyz", &[], b"").await {
            if r.status == 200 {
                return;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{addr} not ready"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// What [`job_progress`] makes of a job answer other than 200.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum JobAnswers {
    /// It fails the test (with its path and body).
    MustBeOk,
    /// It is taken as it is (nothing done, no status).
    AnyStatus,
}

/// Progress of a set of jobs: their `done` and `total` counts summed, and each job's answer.
pub struct JobProgress {
    pub done: i64,
    pub total: i64,
    pub all: Vec<Value>,
}

impl JobProgress {
    /// True when every job has ended (succeeded or failed).
    pub fn ended(&self) -> bool {
        self.all
            .iter()
            .all(|j| j["status"] == "succeeded" || j["status"] == "failed")
    }
}

/// `GET /api/v1/jobs/{id}` at `addr` for each of `jobs`, with the `authorization` header
/// `auth`.
pub async fn job_progress(
    addr: SocketAddr,
    auth: &str,
    jobs: &[String],
    answers: JobAnswers,
) -> JobProgress {
    let (mut done, mut total, mut all) = (0, 0, Vec::new());
    for j in jobs {
        let path = format!("/api/v1/jobs/{j}");
        let r = http(addr, "GET", &path, &[("authorization", auth)], b"")
            .await
            .unwrap();
        if answers == JobAnswers::MustBeOk {
            assert_eq!(
                r.status,
                200,
                "{path}: {}",
                String::from_utf8_lossy(&r.body)
            );
        }
        let v = r.json();
        done += v["done"].as_i64().unwrap_or(0);
        total += v["total"].as_i64().unwrap_or(0);
        all.push(v);
    }
    JobProgress { done, total, all }
}

/// Polls [`job_progress`] every `poll` until every one of `jobs` has ended; returns their
/// answers. `watch` sees each poll first (for the caller's checks) and says what the
/// failure reads when `timeout` has passed.
pub async fn wait_jobs_ended(
    addr: SocketAddr,
    auth: &str,
    jobs: &[String],
    answers: JobAnswers,
    timeout: Duration,
    poll: Duration,
    mut watch: impl FnMut(&JobProgress) -> String,
) -> Vec<Value> {
    let start = Instant::now();
    loop {
        let p = job_progress(addr, auth, jobs, answers).await;
        let late = watch(&p);
        if p.ended() {
            return p.all;
        }
        assert!(start.elapsed() < timeout, "{late}");
        tokio::time::sleep(poll).await;
    }
}
