//! Benchmark of the service over real HTTP (a TCP socket on 127.0.0.1, the real router and a
//! real SQLite file), printing one JSON object:
//! - `ingest`: upload rate of batches of `--batch` measurements with workers stopped
//!   (goal ≥ 10 000 measurements/s in batches of 1 000);
//! - `end_to_end`: time from the first upload to the last result with workers running
//!   (goal ≤ 60 s for 100 000 measurements × 6 speeds × 2 directions on 2 cores).
//!
//! `cargo bench --bench service -- [--n 100000] [--batch 1000] [--connections 2] [--phase both|ingest|e2e]`
//!
//! Profiles are synthetic (`weldforce::synth`, 201 samples at 5 mm); the section's line speed
//! (100 km/h) is added to the default 5 speeds, so every weld is computed at 6 speeds × 2 directions.

#[path = "../tests/common/mod.rs"]
mod common;

use serde_json::json;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use weldforce::api::{self, AppState};
use weldforce::store::tokens::Scope;

struct Args {
    n: usize,
    batch: usize,
    connections: usize,
    phase: String,
}

fn args() -> Args {
    let mut a = Args {
        n: 100_000,
        batch: 1000,
        connections: 2,
        phase: "both".into(),
    };
    let v: Vec<String> = std::env::args().collect();
    let mut i = 1;
    while i < v.len() {
        let next = v.get(i + 1).cloned().unwrap_or_default();
        match v[i].as_str() {
            "--n" => a.n = next.parse().expect("--n N"),
            "--batch" => a.batch = next.parse().expect("--batch N"),
            "--connections" => a.connections = next.parse().expect("--connections N"),
            "--phase" => a.phase = next.clone(),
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

async fn start(dir: &std::path::Path, name: &str) -> (AppState, SocketAddr, String) {
    let state = api::test_state_with(&dir.join(name), |c| {
        c.workers = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(2);
    })
    .await
    .unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let app = api::router(state.clone());
    tokio::spawn(async move { axum::serve(listener, app).await });
    let auth = format!("Bearer {admin}");
    let r = common::http(
        addr,
        "POST",
        "/api/v1/sections",
        &[
            ("authorization", &auth),
            ("content-type", "application/json"),
        ],
        br#"{"section_id": "B", "name": "bench", "line_speed_kmh": 100}"#,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 201);
    (state, addr, auth)
}

/// Uploads every body over `connections` concurrent clients; returns seconds.
async fn upload_all(
    addr: SocketAddr,
    auth: &str,
    bodies: Arc<Vec<Vec<u8>>>,
    connections: usize,
) -> f64 {
    let next = Arc::new(AtomicUsize::new(0));
    let t0 = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..connections {
        let (next, bodies, auth) = (next.clone(), bodies.clone(), auth.to_string());
        tasks.push(tokio::spawn(async move {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(body) = bodies.get(i) else { break };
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
                assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
            }
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    t0.elapsed().as_secs_f64()
}

async fn count(state: &AppState, sql: &str) -> i64 {
    let (n,): (i64,) = sqlx::query_as(sql).fetch_one(&state.db).await.unwrap();
    n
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
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
    });
    if a.phase == "both" || a.phase == "ingest" {
        let (state, addr, auth) = start(dir.path(), "ingest.db").await;
        let secs = upload_all(addr, &auth, bodies.clone(), a.connections).await;
        assert_eq!(
            count(&state, "SELECT COUNT(*) FROM measurements").await,
            a.n as i64
        );
        out["ingest"] = json!({
            "seconds": secs,
            "measurements_per_s": a.n as f64 / secs,
            "note": "workers stopped: HTTP + JSON parsing + validation + one SQLite transaction per batch",
        });
        state.db.close().await;
    }
    if a.phase == "both" || a.phase == "e2e" {
        let (state, addr, auth) = start(dir.path(), "e2e.db").await;
        let workers = weldforce::jobs::start_workers(&state);
        let t0 = Instant::now();
        let upload_s = upload_all(addr, &auth, bodies.clone(), a.connections).await;
        let n = a.n as i64;
        loop {
            let done = count(&state, "SELECT COUNT(*) FROM tasks WHERE status = 'done'").await;
            if done >= n {
                break;
            }
            let failed = count(&state, "SELECT COUNT(*) FROM tasks WHERE status = 'failed'").await;
            assert_eq!(failed, 0);
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let total_s = t0.elapsed().as_secs_f64();
        let results = count(&state, "SELECT COUNT(*) FROM results").await;
        assert_eq!(results, n * 12);
        out["end_to_end"] = json!({
            "seconds": total_s,
            "upload_seconds": upload_s,
            "speeds": 6,
            "directions": 2,
            "results": results,
            "evaluations_per_s": results as f64 / total_s,
            "measurements_per_s": n as f64 / total_s,
        });
        workers.shutdown(Duration::from_secs(30)).await;
        state.db.close().await;
    }
    println!("{}", serde_json::to_string_pretty(&out).unwrap());
}
