//! Benchmark of the service over real HTTP (a TCP socket on 127.0.0.1, the real router and a
//! real SQLite file), printing one JSON object:
//! - `ingest`: upload rate of batches of `--batch` measurements with workers stopped
//!   (goal ≥ 10 000 measurements/s in batches of 1 000);
//! - `end_to_end`: time from the first upload to the last result with workers running
//!   (goal ≤ 40 s for 100 000 measurements × 6 speeds × 2 directions on 2 cores), over
//!   `--e2e-connections` clients (default 1); besides the original fields it reports
//!   `ingest_with_workers_per_s` (goal ≥ 15 000 measurements/s) and `upload_latency_ms`
//!   (p50, p90, p99, max of the uploads while the workers compute; goal p99 ≤ 250 ms).
//!
//! `cargo bench --bench service -- [--n 100000] [--batch 1000] [--connections 2]
//!  [--e2e-connections 1] [--phase both|ingest|e2e] [--server PATH] [--track-preset NAME]
//!  [--contact linear|hertz|auto] [--database sqlite|postgres|postgres://USER@HOST:PORT/]`
//!
//! `--database` chooses the backend: `sqlite` (default, a file in a temporary directory),
//! `postgres` (a throwaway PostgreSQL server started from the Debian package, as the tests
//! do: `weldforce::store::test_postgres`) or the base URL of a PostgreSQL server (each phase
//! creates a fresh database on it).
//!
//! `--server PATH` measures the end-to-end phase against a `weldforce` binary (`PATH serve`
//! in a child process on a fresh database, token from `PATH token create`) instead of the
//! in-process router: the same client, so that an older build is measured the same way.
//!
//! Profiles are synthetic (`weldforce::synth`, 201 samples at 5 mm); the section's line speed
//! (100 km/h) is added to the default 5 speeds, so every weld is computed at 6 speeds × 2 directions.

#[path = "../tests/common/mod.rs"]
mod common;
// `arg`, `flag` and `vacuum_analyze` are for the other benches: `--database` is parsed with
// the rest of the flags below.
#[path = "support/database.rs"]
#[allow(dead_code)]
mod database;

use serde_json::json;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use weldforce::api::{self, AppState};
use weldforce::store::tokens::Scope;
use weldforce::store::{Database, Db};

struct Args {
    n: usize,
    batch: usize,
    connections: usize,
    e2e_connections: usize,
    phase: String,
    server: Option<PathBuf>,
    /// Support model of the bench section (`--track-preset`, default the paper's).
    track_preset: String,
    /// Contact law of the bench section (`--contact`; default: the service's, `auto`).
    contact: Option<String>,
    /// `sqlite`, `postgres` or a PostgreSQL server's base URL (`--database`).
    database: String,
}

fn args() -> Args {
    let mut a = Args {
        n: 100_000,
        batch: 1000,
        connections: 2,
        e2e_connections: 1,
        phase: "both".into(),
        server: None,
        track_preset: "paper".into(),
        contact: None,
        database: "sqlite".into(),
    };
    let v: Vec<String> = std::env::args().collect();
    let mut i = 1;
    while i < v.len() {
        let next = v.get(i + 1).cloned().unwrap_or_default();
        match v[i].as_str() {
            "--n" => a.n = next.parse().expect("--n N"),
            "--batch" => a.batch = next.parse().expect("--batch N"),
            "--connections" => a.connections = next.parse().expect("--connections N"),
            "--e2e-connections" => a.e2e_connections = next.parse().expect("--e2e-connections N"),
            "--phase" => a.phase = next.clone(),
            "--server" => a.server = Some(PathBuf::from(&next)),
            "--track-preset" => a.track_preset = next.clone(),
            "--contact" => a.contact = Some(next.clone()),
            "--database" => a.database = next.clone(),
            _ => {
                i += 1;
                continue;
            }
        }
        i += 2;
    }
    a
}

fn bodies(n: usize, batch: usize) -> Vec<Vec<u8>> {
    let mut g = weldforce::synth::WeldGenerator::new(2008);
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        let items: Vec<_> = (i..(i + batch).min(n))
            .map(|k| {
                let p = g.next_profile();
                json!({
                    "measurement_id": format!("b{k}"),
                    "weld_id": format!("w{k}"),
                    "measured_at": "2026-03-01T10:00:00Z",
                    "position_km": k as f64 * 0.05,
                    "rail_side": "left",
                    "sample_interval_mm": p.dx_mm,
                    "heights_mm": p.z_mm,
                })
            })
            .collect();
        out.push(serde_json::to_vec(&json!({ "measurements": items })).unwrap());
        i += batch;
    }
    out
}

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2)
}

async fn create_section(addr: SocketAddr, auth: &str, preset: &str, contact: Option<&str>) {
    let mut body = json!({
        "section_id": "B", "name": "bench", "line_speed_kmh": 100, "track": {"preset": preset}
    });
    if let Some(c) = contact {
        body["contact_model"] = json!(c);
    }
    let r = common::http(
        addr,
        "POST",
        "/api/v1/sections",
        &[
            ("authorization", auth),
            ("content-type", "application/json"),
        ],
        &serde_json::to_vec(&body).unwrap(),
    )
    .await
    .unwrap();
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
}

async fn start(
    database: Database,
    preset: &str,
    contact: Option<&str>,
) -> (AppState, SocketAddr, String) {
    let state = api::test_state_with(database, |c| c.workers = cores())
        .await
        .unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let app = weldforce::web::router(state.clone());
    tokio::spawn(async move { axum::serve(listener, app).await });
    let auth = format!("Bearer {admin}");
    create_section(addr, &auth, preset, contact).await;
    (state, addr, auth)
}

/// A `weldforce serve` child process; killed when dropped.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `bin serve` on a fresh database `db` with a free port; returns the child, the
/// address and the `Bearer` header value.
async fn start_external(
    bin: &Path,
    db: &Database,
    preset: &str,
    contact: Option<&str>,
) -> (Child, SocketAddr, String) {
    let out = std::process::Command::new(bin)
        .args(["token", "create", "--scope", "admin", "--database"])
        .arg(db.arg())
        .env_remove("WELDFORCE_DATABASE")
        .output()
        .expect("run token create");
    assert!(out.status.success(), "token create failed");
    let auth = format!("Bearer {}", String::from_utf8_lossy(&out.stdout).trim());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let child = std::process::Command::new(bin)
        .args(["serve", "--listen", &addr.to_string()])
        .args(["--workers", &cores().to_string()])
        .arg("--database")
        .arg(db.arg())
        .env("RUST_LOG", "warn")
        .stdout(std::process::Stdio::null())
        .spawn()
        .map(Child)
        .expect("spawn serve");
    let t0 = Instant::now();
    loop {
        if let Ok(r) = common::http(addr, "GET", "/readyz", &[], b"").await {
            if r.status == 200 {
                break;
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "server not ready");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    create_section(addr, &auth, preset, contact).await;
    (child, addr, auth)
}

/// Uploads every body over `connections` concurrent clients; returns the seconds of the
/// whole and the latency of each upload (ms).
async fn upload_all(
    addr: SocketAddr,
    auth: &str,
    bodies: Arc<Vec<Vec<u8>>>,
    connections: usize,
) -> (f64, Vec<f64>) {
    let next = Arc::new(AtomicUsize::new(0));
    let latencies = Arc::new(Mutex::new(Vec::with_capacity(bodies.len())));
    let t0 = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..connections.max(1) {
        let (next, bodies, auth, latencies) = (
            next.clone(),
            bodies.clone(),
            auth.to_string(),
            latencies.clone(),
        );
        tasks.push(tokio::spawn(async move {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(body) = bodies.get(i) else { break };
                let t = Instant::now();
                let r = common::http(
                    addr,
                    "POST",
                    "/api/v1/sections/B/measurements",
                    &[
                        ("authorization", &auth),
                        ("content-type", "application/json"),
                    ],
                    body,
                )
                .await
                .unwrap();
                let ms = t.elapsed().as_secs_f64() * 1e3;
                assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
                latencies.lock().unwrap().push(ms);
            }
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    let secs = t0.elapsed().as_secs_f64();
    let v = latencies.lock().unwrap().clone();
    (secs, v)
}

/// Nearest-rank percentile `p` (0–100) of `v`.
fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

fn latency_json(v: &[f64]) -> serde_json::Value {
    json!({
        "uploads": v.len(),
        "p50": percentile(v, 50.0),
        "p90": percentile(v, 90.0),
        "p99": percentile(v, 99.0),
        "max": percentile(v, 100.0),
        "over_250_ms": v.iter().filter(|&&ms| ms > 250.0).count(),
    })
}

async fn count(db: &Db, sql: &str) -> i64 {
    let (n,): (i64,) = db.fetch_one_as(sql).await.unwrap();
    n
}

/// A reader of a database served by another process (SQLite: read-only, so that it
/// takes no lock the server could wait on).
async fn reader(database: &Database) -> Db {
    let Some(path) = database.sqlite_path() else {
        return weldforce::store::open(database, 1).await.unwrap();
    };
    Db::from(
        sqlx::sqlite::SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(
                sqlx::sqlite::SqliteConnectOptions::new()
                    .filename(path)
                    .read_only(true),
            )
            .await
            .unwrap(),
    )
}

#[tokio::main(flavor = "multi_thread")]
async fn main() {
    let a = args();
    let dir = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let bodies = Arc::new(bodies(a.n, a.batch));
    let gen_s = t.elapsed().as_secs_f64();
    let mb: f64 = bodies.iter().map(|b| b.len() as f64).sum::<f64>() / 1e6;
    let mut out = json!({
        "measurements": a.n,
        "batch": a.batch,
        "connections": a.connections,
        "payload_mb": mb,
        "generate_s": gen_s,
        "track_preset": a.track_preset,
        "contact": a.contact.as_deref().unwrap_or("default"),
        "database": a.database,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
    });
    if a.server.is_none() && (a.phase == "both" || a.phase == "ingest") {
        let (state, addr, auth) = start(
            database::fresh_database(&a.database, dir.path(), "ingest.db").await,
            &a.track_preset,
            a.contact.as_deref(),
        )
        .await;
        let (secs, lat) = upload_all(addr, &auth, bodies.clone(), a.connections).await;
        assert_eq!(
            count(&state.db, "SELECT COUNT(*) FROM measurements").await,
            a.n as i64
        );
        out["ingest"] = json!({
            "seconds": secs,
            "measurements_per_s": a.n as f64 / secs,
            "upload_latency_ms": latency_json(&lat),
            "note": "workers stopped: HTTP + JSON parsing + validation + one database transaction per batch",
        });
        state.db.close().await;
    }
    if a.phase == "both" || a.phase == "e2e" {
        let database = database::fresh_database(&a.database, dir.path(), "e2e.db").await;
        // In process: the state, its workers and the server; or a child process.
        let (inproc, child, addr, auth) = match &a.server {
            None => {
                let (state, addr, auth) =
                    start(database.clone(), &a.track_preset, a.contact.as_deref()).await;
                let workers = weldforce::jobs::start_workers(&state);
                (Some((state, workers)), None, addr, auth)
            }
            Some(bin) => {
                let (child, addr, auth) =
                    start_external(bin, &database, &a.track_preset, a.contact.as_deref()).await;
                (None, Some(child), addr, auth)
            }
        };
        let db = match &inproc {
            Some((state, _)) => state.db.clone(),
            None => reader(&database).await,
        };
        let t0 = Instant::now();
        let (upload_s, lat) = upload_all(addr, &auth, bodies.clone(), a.e2e_connections).await;
        let n = a.n as i64;
        loop {
            let done = count(&db, "SELECT COUNT(*) FROM tasks WHERE status = 'done'").await;
            if done >= n {
                break;
            }
            let failed = count(&db, "SELECT COUNT(*) FROM tasks WHERE status = 'failed'").await;
            assert_eq!(failed, 0);
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let total_s = t0.elapsed().as_secs_f64();
        let results = count(&db, "SELECT COUNT(*) FROM results").await;
        assert_eq!(results, n * 12);
        out["end_to_end"] = json!({
            "seconds": total_s,
            "upload_seconds": upload_s,
            "speeds": 6,
            "directions": 2,
            "results": results,
            "evaluations_per_s": results as f64 / total_s,
            "measurements_per_s": n as f64 / total_s,
            "connections": a.e2e_connections,
            "ingest_with_workers_per_s": n as f64 / upload_s,
            "upload_latency_ms": latency_json(&lat),
            "server": a.server.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "in-process".into()),
        });
        if let Some((state, workers)) = inproc {
            workers.shutdown(Duration::from_secs(30)).await;
            state.db.close().await;
        } else {
            db.close().await;
        }
        drop(child);
    }
    println!("{}", serde_json::to_string_pretty(&out).unwrap());
}
