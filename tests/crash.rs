//! Crash test with the real binary: `weldforce serve` is killed with SIGKILL in the middle of
//! computing a large upload, restarted on the same database, and afterwards every measurement
//! that was answered 202 has its complete results exactly once.

mod common;

use common::serve::{
    free_port, job_progress, serve_cmd, spawn_logged, wait_jobs_ended, wait_ready, JobAnswers,
    Server, BIN,
};
use common::{http, json_batch, Spec};
use serde_json::Value;
use std::net::SocketAddr;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use weldforce::store::{Database, Db};

/// 5 configured speeds + the line speed (100 km/h), both directions.
const RESULTS_PER_MEASUREMENT: i64 = 12;

fn serve(db: &Database, port: u16, log: &Path, workers: u32) -> Server {
    spawn_logged(serve_cmd(db.arg(), port, workers, 3), log)
}

/// Creates an admin token in a new database, starts `weldforce serve` on it with one compute
/// thread on a free port, and creates section `id` (line speed 100 km/h).
/// Returns the `Bearer` header value, the port and the server.
async fn start_with_section(
    database: &Database,
    log: &Path,
    id: &str,
    name: &str,
) -> (String, u16, Server) {
    let auth = format!("Bearer {}", common::cli_token(database.arg(), "admin"));
    let json_h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let child = serve(database, port, log, 1);
    wait_ready(addr).await;
    let body = format!(r#"{{"section_id": "{id}", "name": "{name}", "line_speed_kmh": 100}}"#);
    let r = http(addr, "POST", "/api/v1/sections", &json_h, body.as_bytes())
        .await
        .unwrap();
    assert_eq!(r.status, 201);
    (auth, port, child)
}

/// Uploads a JSON batch to `section`; it must be accepted (202). Returns the answer.
async fn upload(addr: SocketAddr, json_h: &[(&str, &str)], section: &str, batch: &Value) -> Value {
    let batch = serde_json::to_vec(batch).unwrap();
    let r = http(
        addr,
        "POST",
        &format!("/api/v1/sections/{section}/measurements"),
        json_h,
        &batch,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    r.json()
}

/// Sends SIGTERM and waits (polling every `poll`, at most 40 s) for exit status 0.
/// Returns when the signal was sent.
async fn sigterm_and_wait_exit(child: &mut Server, poll: Duration) -> Instant {
    let status = Command::new("kill")
        .args(["-TERM", &child.0.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let start = Instant::now();
    loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            assert!(s.success(), "exit status {s:?}");
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(40),
            "no graceful exit"
        );
        tokio::time::sleep(poll).await;
    }
    start
}

/// A one-connection pool on the database of a stopped (or running) server, for checks.
async fn db(database: &Database) -> Db {
    weldforce::store::open(database, 1).await.unwrap()
}

#[tokio::test]
async fn token_create_prints_the_token_alone_and_rejects_bad_scopes() {
    let dir = tempfile::tempdir().unwrap();
    let db = common::test_database(dir.path(), "t.db").await;
    let out = Command::new(BIN)
        .args(["token", "create", "--scope", "read", "--database"])
        .arg(db.arg())
        .output()
        .unwrap();
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    assert!(lines[0].starts_with("wf_") && lines[0].len() > 60);
    let out = Command::new(BIN)
        .args(["token", "create", "--scope", "root", "--database"])
        .arg(db.arg())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let out = Command::new(BIN)
        .args(["serve", "--listen", "not-an-address"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(BIN)
        .args(["serve", "--speeds-kmh", "40,9000"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_mid_batch_then_restart_gives_complete_results_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let database = common::test_database(dir.path(), "crash.db").await;
    let log = dir.path().join("serve.log");
    // One compute thread before the kill, so that the kill surely lands mid-computation.
    let (auth, port, mut child) = start_with_section(&database, &log, "K", "crash").await;
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let json_h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];

    // Upload 12 batches of 1000; every accepted id must end with complete results.
    let (batches, per_batch) = (12, 1000);
    let mut accepted: Vec<String> = Vec::new();
    let mut jobs: Vec<String> = Vec::new();
    for b in 0..batches {
        let batch = json_batch(&format!("k{b}"), per_batch, 100 + b as u64);
        let v = upload(addr, &json_h, "K", &batch).await;
        jobs.push(v["job_id"].as_str().unwrap().to_string());
        accepted.extend(
            v["accepted_ids"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().to_string()),
        );
    }
    let n = accepted.len() as i64;
    assert_eq!(n, (batches * per_batch) as i64);

    // Kill it with SIGKILL while it is computing.
    let start = Instant::now();
    let done_at_kill = loop {
        let done = job_progress(addr, &auth, &jobs, JobAnswers::AnyStatus)
            .await
            .done;
        if done >= 300 {
            child.0.kill().unwrap(); // SIGKILL on Unix
            child.0.wait().unwrap();
            break done;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no progress before the kill"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    assert!(
        done_at_kill < n,
        "computation finished before the kill ({done_at_kill}/{n}); make the batch larger"
    );

    // At the moment of the kill every measurement has all of its results or none.
    let pool = db(&database).await;
    let partial: (i64,) = pool
        .fetch_one_as(&format!(
            "SELECT COUNT(*) FROM (SELECT measurement_id, COUNT(*) AS c FROM results \
             GROUP BY measurement_id) AS per WHERE c <> {RESULTS_PER_MEASUREMENT}"
        ))
        .await
        .unwrap();
    assert_eq!(partial.0, 0, "partially written results after SIGKILL");
    let (stored,): (i64,) = pool
        .fetch_one_as("SELECT COUNT(*) FROM measurements")
        .await
        .unwrap();
    assert_eq!(
        stored, n,
        "every 202-answered measurement survives the kill"
    );
    let (in_flight,): (i64,) = pool
        .fetch_one_as("SELECT COUNT(*) FROM tasks WHERE status <> 'done'")
        .await
        .unwrap();
    assert!(in_flight > 0);
    pool.close().await;

    // Restart on the same database: expired leases are taken again, the rest is computed.
    let mut child = serve(&database, port, &log, 2);
    wait_ready(addr).await;
    let all = wait_jobs_ended(
        addr,
        &auth,
        &jobs,
        JobAnswers::AnyStatus,
        Duration::from_secs(400),
        Duration::from_millis(200),
        |p| {
            assert_eq!(p.total, n);
            assert!(p.done <= p.total);
            format!("not finished after restart: {}/{}", p.done, p.total)
        },
    )
    .await;
    for j in &all {
        assert_eq!(j["status"], "succeeded", "{j}");
        assert_eq!(j["done"], j["total"], "{j}");
        assert_eq!(j["failed"], 0, "{j}");
    }

    // Exactly once: 12 results per accepted measurement, 12 distinct (speed, direction).
    let pool = db(&database).await;
    let rows: Vec<(String, i64, i64)> = pool
        .fetch_all_as(
            "SELECT m.measurement_id, COUNT(r.speed_kmh), \
             COUNT(DISTINCT CAST(r.speed_kmh AS TEXT) || r.direction) \
             FROM measurements m LEFT JOIN results r ON r.measurement_id = m.measurement_id \
             GROUP BY m.measurement_id",
        )
        .await
        .unwrap();
    assert_eq!(rows.len() as i64, n);
    let ids: std::collections::HashSet<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    for id in &accepted {
        assert!(ids.contains(id.as_str()), "{id} missing");
    }
    for (id, count, distinct) in &rows {
        assert_eq!(
            (*count, *distinct),
            (RESULTS_PER_MEASUREMENT, RESULTS_PER_MEASUREMENT),
            "{id}"
        );
    }
    let (tasks_done, tasks): (i64, i64) = pool
        .fetch_one_as(
            "SELECT CAST(SUM(CASE WHEN status = 'done' THEN 1 ELSE 0 END) AS BIGINT), COUNT(*) \
             FROM tasks",
        )
        .await
        .unwrap();
    assert_eq!((tasks_done, tasks), (n, n));
    let (recomputed,): (i64,) = pool
        .fetch_one_as("SELECT COUNT(*) FROM tasks WHERE attempts > 1")
        .await
        .unwrap();
    pool.close().await;
    eprintln!("killed at {done_at_kill}/{n} computed; {recomputed} tasks were taken again after the restart");

    // The answers still follow the spec, and a retry of an upload stays a no-op.
    let spec = Spec::load();
    let path = format!("/api/v1/measurements/{}", accepted[n as usize - 1]);
    let r = http(addr, "GET", &path, &json_h[..1], b"").await.unwrap();
    spec.check_response("GET", &path, r.status, r.header("content-type"), &r.body)
        .unwrap();
    assert_eq!(
        r.json()["results"].as_array().unwrap().len(),
        RESULTS_PER_MEASUREMENT as usize
    );
    let batch = serde_json::to_vec(&json_batch("k0", per_batch, 100)).unwrap();
    let r = http(
        addr,
        "POST",
        "/api/v1/sections/K/measurements",
        &json_h,
        &batch,
    )
    .await
    .unwrap();
    assert_eq!((r.status, r.json()["created"].as_i64()), (202, Some(0)));

    // SIGTERM: graceful shutdown, exit code 0.
    sigterm_and_wait_exit(&mut child, Duration::from_millis(50)).await;
}

/// SIGTERM while computing: the process stops claiming at once, finishes (or releases) the
/// chunks in hand and exits 0 well before the queue is empty; no task is left `running`
/// and no released task has an attempt counted against it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_mid_batch_stops_claiming_and_leaves_no_task_running() {
    let dir = tempfile::tempdir().unwrap();
    let database = common::test_database(dir.path(), "term.db").await;
    let log = dir.path().join("serve.log");
    let (auth, port, mut child) = start_with_section(&database, &log, "T", "term").await;
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let json_h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];
    let mut jobs = Vec::new();
    for b in 0..8 {
        let batch = json_batch(&format!("t{b}"), 1000, 300 + b);
        let v = upload(addr, &json_h, "T", &batch).await;
        jobs.push(v["job_id"].as_str().unwrap().to_string());
    }
    let start = Instant::now();
    let done_at_signal = loop {
        let done = job_progress(addr, &auth, &jobs, JobAnswers::AnyStatus)
            .await
            .done;
        if done >= 200 {
            break done;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let start = sigterm_and_wait_exit(&mut child, Duration::from_millis(20)).await;
    let pool = db(&database).await;
    let (running, done, total, queued_with_attempts): (i64, i64, i64, i64) = pool
        .fetch_one_as(
            "SELECT CAST(COALESCE(SUM(CASE WHEN status = 'running' THEN 1 ELSE 0 END), 0) AS BIGINT), \
             CAST(COALESCE(SUM(CASE WHEN status = 'done' THEN 1 ELSE 0 END), 0) AS BIGINT), COUNT(*), \
             CAST(COALESCE(SUM(CASE WHEN status = 'queued' AND attempts > 0 THEN 1 ELSE 0 END), 0) \
             AS BIGINT) FROM tasks",
        )
        .await
        .unwrap();
    pool.close().await;
    assert_eq!(running, 0, "tasks left running after a graceful stop");
    assert_eq!(
        queued_with_attempts, 0,
        "a released task had an attempt counted"
    );
    assert!(
        done < total,
        "the queue was emptied before exiting ({done}/{total}): SIGTERM must stop claiming"
    );
    eprintln!(
        "SIGTERM at {done_at_signal}/{total} computed, {done} at exit, {:?} after the signal",
        start.elapsed()
    );
}
