//! `weldforce serve` as a child process, for the tests that kill, restart or run it twice.

use super::http;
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
