//! One process per database, recovery at start and the workers' single writer:
//! - leases left `running` by a dead process are released when the next one starts (the
//!   interrupted attempt counts), so it computes at once instead of after the lease;
//! - a second state or a second `weldforce serve` on the same database is refused;
//! - uploads and a parameter change while the workers run end with every result exactly
//!   once, and the compact form written from memory equals the one derived from the rows.
//!
//! Count-based: every wait is for a state of the queue (with a generous guard), never a time.

mod common;

use axum::body::Body;
use axum::http::Request;
use axum::Router;
use common::serve::{free_port, serve_cmd, spawn_logged, wait_ready, Server};
use common::{http, json_batch};
use http_body_util::BodyExt;
use serde_json::{json, Value};
use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};
use tower::ServiceExt;
use weldforce::api::{self, AppState};
use weldforce::jobs::queue;
use weldforce::store::tokens::Scope;
use weldforce::store::{Db, StoreError};

/// 5 configured speeds + the line speed, both directions.
const RESULTS_PER_MEASUREMENT: i64 = 12;
/// Guard of every wait for the queue (the machine is shared: generous).
const GUARD: Duration = Duration::from_secs(300);

async fn call(router: &Router, method: &str, path: &str, token: &str, body: Value) -> (u16, Value) {
    let req = Request::builder()
        .method(method)
        .uri(path)
        .header("authorization", format!("Bearer {token}"))
        .header("content-type", "application/json")
        .body(Body::from(serde_json::to_vec(&body).unwrap()))
        .unwrap();
    let r = router.clone().oneshot(req).await.unwrap();
    let status = r.status().as_u16();
    let bytes = r.into_body().collect().await.unwrap().to_bytes();
    (
        status,
        serde_json::from_slice(&bytes).unwrap_or(Value::Null),
    )
}

async fn count(db: &Db, sql: &str) -> i64 {
    let (n,): (i64,) = db.fetch_one_as(sql).await.unwrap();
    n
}

/// A state on `path` with section S (line speed 100 km/h) and `n` measurements uploaded;
/// returns the state, an admin token and the router.
async fn seeded(path: &Path, n: usize) -> (AppState, String, Router) {
    let state = api::test_state(path).await.unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let router = weldforce::web::router(state.clone());
    let (s, v) = call(
        &router,
        "POST",
        "/api/v1/sections",
        &admin,
        json!({"section_id": "S", "name": "s", "line_speed_kmh": 100}),
    )
    .await;
    assert_eq!(s, 201, "{v}");
    let (s, v) = call(
        &router,
        "POST",
        "/api/v1/sections/S/measurements",
        &admin,
        json_batch("r", n, 5),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    (state, admin, router)
}

/// Simulates a process that claimed `claimed` tasks with a lease of an hour and died:
/// its state is dropped (the lock with it) with the tasks still `running`.
async fn die_holding_leases(state: AppState, router: Router, claimed: usize) {
    let held = queue::claim(&state.db, "dead-0", claimed, 3600)
        .await
        .unwrap();
    assert_eq!(held.len(), claimed);
    drop(router);
    state.db.close().await;
    drop(state);
}

async fn wait_all_done(db: &Db, n: i64) {
    let start = Instant::now();
    loop {
        if count(db, "SELECT COUNT(*) FROM tasks WHERE status = 'done'").await >= n {
            return;
        }
        assert_eq!(
            count(db, "SELECT COUNT(*) FROM tasks WHERE status = 'failed'").await,
            0
        );
        assert!(start.elapsed() < GUARD, "the queue did not drain");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn leases_left_running_by_a_dead_process_are_released_at_the_next_start() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.db");
    let (state, _, router) = seeded(&path, 300).await;
    die_holding_leases(state, router, 200).await;

    // The next process: its leases are an hour from expiry, yet nothing is left running.
    let state = api::test_state(&path).await.unwrap();
    let db = &state.db;
    assert_eq!(
        count(db, "SELECT COUNT(*) FROM tasks WHERE status = 'running'").await,
        0
    );
    assert_eq!(
        count(
            db,
            "SELECT COUNT(*) FROM tasks WHERE status = 'queued' AND lease_owner IS NULL"
        )
        .await,
        300
    );
    // The interrupted attempt counts (a weld that kills the process is not retried forever).
    assert_eq!(
        count(db, "SELECT COUNT(*) FROM tasks WHERE attempts = 1").await,
        200
    );
    // And the workers compute everything now, without any lease running out.
    let workers = weldforce::jobs::start_workers(&state);
    wait_all_done(db, 300).await;
    workers.shutdown(Duration::from_secs(30)).await;
    let per: Vec<(i64,)> = db
        .fetch_all_as(
            "SELECT COUNT(r.speed_kmh) FROM measurements m \
             LEFT JOIN results r ON r.measurement_id = m.measurement_id GROUP BY m.measurement_id",
        )
        .await
        .unwrap();
    assert_eq!(per.len(), 300);
    assert!(per.iter().all(|(c,)| *c == RESULTS_PER_MEASUREMENT));
}

#[tokio::test]
async fn an_interrupted_task_without_attempts_left_is_failed_at_the_next_start() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.db");
    let (state, _, router) = seeded(&path, 10).await;
    let job_id: (String,) = state
        .db
        .fetch_one_as("SELECT job_id FROM jobs")
        .await
        .unwrap();
    die_holding_leases(state, router, 4).await;
    let state = api::test_state_with(&path, |c| c.max_attempts = 1)
        .await
        .unwrap();
    let db = &state.db;
    assert_eq!(
        count(
            db,
            "SELECT COUNT(*) FROM tasks WHERE status = 'failed' AND last_error LIKE '%crashed%'"
        )
        .await,
        4
    );
    assert_eq!(
        count(db, "SELECT COUNT(*) FROM tasks WHERE status = 'queued'").await,
        6
    );
    let job = queue::get_job(db, &job_id.0).await.unwrap().unwrap();
    assert_eq!((job.failed, job.done, job.total), (4, 0, 10));
    assert_eq!(job.errors.len(), 4);
}

#[tokio::test]
async fn a_second_state_on_the_same_database_is_refused_until_the_first_is_gone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.db");
    let first = api::test_state(&path).await.unwrap();
    let clone = first.clone();
    let e = api::test_state(&path).await.unwrap_err();
    assert!(matches!(e, StoreError::Locked { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("in use by another weldforce process"),
        "{e}"
    );
    // A clone shares the hold: the lock goes with the last one.
    drop(first);
    assert!(matches!(
        api::test_state(&path).await,
        Err(StoreError::Locked { .. })
    ));
    clone.db.close().await;
    drop(clone);
    let again = api::test_state(&path).await.unwrap();
    // A state over a pool (`with_pool`, tools and tests) takes no lock.
    let pool = weldforce::store::open(&path, 1).await.unwrap();
    let unlocked = AppState::with_pool(pool, api::ServiceConfig::default());
    assert!(unlocked.db_lock.is_none() && again.db_lock.is_some());
}

fn serve(db: &Path, port: u16, lease_secs: u32, log: &Path) -> Server {
    spawn_logged(serve_cmd(db, port, 1, lease_secs), log)
}

fn sigkill(server: &mut Server) {
    server.0.kill().unwrap();
    server.0.wait().unwrap();
}

#[tokio::test]
async fn a_second_serve_on_the_same_database_is_refused_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("one.db");
    let log = dir.path().join("serve.log");
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut first = serve(&db, port, 30, &log);
    wait_ready(addr).await;

    let out = serve_cmd(&db, free_port(), 1, 30).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "a runtime error, not usage");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("in use by another weldforce process") && stderr.contains("one.db.lock"),
        "{stderr}"
    );
    // The first one is unaffected.
    assert_eq!(
        http(addr, "GET", "/healthz", &[], b"")
            .await
            .unwrap()
            .status,
        200
    );

    // SIGKILL leaves no stale lock: the OS releases it with the process.
    sigkill(&mut first);
    let _second = serve(&db, port, 30, &log);
    wait_ready(addr).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_sigkill_a_restart_computes_at_once_instead_of_waiting_for_the_lease() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("k.db");
    let log = dir.path().join("serve.log");
    let auth = format!("Bearer {}", common::cli_token(&db, "admin"));
    let h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    // A lease of an hour: without the recovery at start nothing held at the kill would be
    // computed again within this test.
    let mut server = serve(&db, port, 3600, &log);
    wait_ready(addr).await;
    let r = http(
        addr,
        "POST",
        "/api/v1/sections",
        &h,
        br#"{"section_id": "K", "name": "k", "line_speed_kmh": 100}"#,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 201);
    let n = 3000;
    for b in 0..3 {
        let body = serde_json::to_vec(&json_batch(&format!("k{b}"), n / 3, 40 + b as u64)).unwrap();
        let r = http(addr, "POST", "/api/v1/sections/K/measurements", &h, &body)
            .await
            .unwrap();
        assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    }
    let pool = Db::from(
        sqlx::sqlite::SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(sqlx::sqlite::SqliteConnectOptions::new().filename(&db))
            .await
            .unwrap(),
    );
    // Kill it while it holds leases.
    let start = Instant::now();
    loop {
        let running = count(&pool, "SELECT COUNT(*) FROM tasks WHERE status = 'running'").await;
        let done = count(&pool, "SELECT COUNT(*) FROM tasks WHERE status = 'done'").await;
        if running > 0 && done >= 100 {
            sigkill(&mut server);
            break;
        }
        assert!(start.elapsed() < GUARD, "no progress before the kill");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let held = count(&pool, "SELECT COUNT(*) FROM tasks WHERE status = 'running'").await;
    assert!(held > 0, "the kill left no lease behind");

    let _server = serve(&db, port, 3600, &log);
    wait_ready(addr).await;
    wait_all_done(&pool, n as i64).await;
    assert_eq!(
        count(&pool, "SELECT COUNT(*) FROM results").await,
        n as i64 * RESULTS_PER_MEASUREMENT
    );
    // Exactly the tasks held at the kill were taken again (their attempt counted).
    assert_eq!(
        count(&pool, "SELECT COUNT(*) FROM tasks WHERE attempts = 2").await,
        held
    );
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("recovered"), "{text}");
    pool.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_and_a_parameter_change_during_computation_end_with_results_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.db");
    let state = api::test_state(&path).await.unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let app = weldforce::web::router(state.clone());
    let server = tokio::spawn(async move { axum::serve(listener, app).await });
    let auth = format!("Bearer {admin}");
    let h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];
    let r = http(
        addr,
        "POST",
        "/api/v1/sections",
        &h,
        br#"{"section_id": "W", "name": "w", "line_speed_kmh": 100}"#,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 201);
    let workers = weldforce::jobs::start_workers(&state);
    // Two clients upload 8 batches while the workers compute; the line speed changes midway.
    let (batches, per) = (8usize, 400usize);
    let mut clients = Vec::new();
    for c in 0..2 {
        let auth = auth.clone();
        clients.push(tokio::spawn(async move {
            for b in (c..batches).step_by(2) {
                let body =
                    serde_json::to_vec(&json_batch(&format!("w{b}"), per, b as u64)).unwrap();
                let h = [
                    ("authorization", auth.as_str()),
                    ("content-type", "application/json"),
                ];
                let r = http(addr, "POST", "/api/v1/sections/W/measurements", &h, &body)
                    .await
                    .unwrap();
                assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
            }
        }));
    }
    let db = state.db.clone();
    let start = Instant::now();
    while count(&db, "SELECT COUNT(*) FROM tasks WHERE status = 'done'").await < 200 {
        assert!(start.elapsed() < GUARD, "no progress");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let r = http(
        addr,
        "PATCH",
        "/api/v1/sections/W",
        &h,
        br#"{"line_speed_kmh": 120}"#,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    for c in clients {
        c.await.unwrap();
    }
    let n = (batches * per) as i64;
    let tasks = count(&db, "SELECT COUNT(*) FROM tasks").await;
    assert!(tasks > n, "the change queued re-computations");
    wait_all_done(&db, tasks).await;
    workers.shutdown(Duration::from_secs(30)).await;

    // Every measurement: 12 results, at the new line speed, none left at the old one.
    let rows: Vec<(i64, i64, i64)> = db
        .fetch_all_as(
            "SELECT COUNT(r.speed_kmh), COUNT(DISTINCT CAST(r.speed_kmh AS TEXT) || r.direction), \
             CAST(COALESCE(SUM(CASE WHEN r.speed_kmh = 100 THEN 1 ELSE 0 END), 0) AS BIGINT) \
             FROM measurements m \
             LEFT JOIN results r ON r.measurement_id = m.measurement_id GROUP BY m.measurement_id",
        )
        .await
        .unwrap();
    assert_eq!(rows.len() as i64, n);
    for r in &rows {
        assert_eq!(
            *r,
            (RESULTS_PER_MEASUREMENT, RESULTS_PER_MEASUREMENT, 0),
            "per measurement: results, distinct (speed, direction), rows at 100 km/h"
        );
    }
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM measurements WHERE line_speed_kmh = 120"
        )
        .await,
        n
    );
    // Every job finished with all of its tasks counted once.
    let jobs: Vec<(String, i64, i64, i64)> = db
        .fetch_all_as("SELECT status, total, done, failed FROM jobs")
        .await
        .unwrap();
    for j in &jobs {
        assert_eq!((j.0.as_str(), j.2, j.3), ("succeeded", j.1, 0), "{j:?}");
    }

    // The compact form written from memory is the one derived from the stored rows.
    let read = |db: Db| async move {
        let v: Vec<(String, Vec<u8>, f64)> = db
            .fetch_all_as(
                "SELECT measurement_id, forces, max_abs_inclination_mrad FROM measurement_forces \
                 ORDER BY measurement_id",
            )
            .await
            .unwrap();
        v
    };
    let written = read(db.clone()).await;
    assert_eq!(written.len() as i64, n);
    let ids: Vec<String> = written.iter().map(|r| r.0.clone()).collect();
    let mut tx = weldforce::store::begin_write(&db).await.unwrap();
    weldforce::store::population::write_compact_forces(&mut tx, ids.iter().map(String::as_str))
        .await
        .unwrap();
    tx.commit().await.unwrap();
    assert!(
        written == read(db.clone()).await,
        "compact forces differ from the rows"
    );
    server.abort();
}
