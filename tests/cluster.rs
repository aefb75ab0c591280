//! Two `weldforce serve` processes on one PostgreSQL database (the throwaway test server):
//! uploads spread over both, one killed with SIGKILL while it computes. Afterwards every
//! acknowledged measurement has its complete results exactly once, computed by the survivor
//! for what the dead one held, and the survivor's statistics count what the other ingested.
//! Runs when `WELDFORCE_TEST_POSTGRES=1` or in CI (else it says so and passes).

mod common;

use common::serve::{
    free_port, job_progress, serve_cmd, spawn_logged, wait_jobs_ended, wait_ready, JobAnswers,
    Server,
};
use common::{http, json_batch};
use serde_json::Value;
use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};
use weldforce::store::{test_postgres, Database};
/// 5 configured speeds + the line speed (100 km/h), both directions.
const RESULTS_PER_MEASUREMENT: i64 = 12;

fn serve(db: &Database, port: u16, log: &Path) -> Server {
    spawn_logged(serve_cmd(db.arg(), port, 1, 3), log)
}

async fn get(addr: SocketAddr, auth: &str, path: &str) -> Value {
    let r = http(addr, "GET", path, &[("authorization", auth)], b"")
        .await
        .unwrap();
    assert_eq!(
        r.status,
        200,
        "{path}: {}",
        String::from_utf8_lossy(&r.body)
    );
    r.json()
}

async fn upload(addr: SocketAddr, auth: &str, section: &str, batch: &Value) -> Value {
    let r = http(
        addr,
        "POST",
        &format!("/api/v1/sections/{section}/measurements"),
        &[
            ("authorization", auth),
            ("content-type", "application/json"),
        ],
        &serde_json::to_vec(batch).unwrap(),
    )
    .await
    .unwrap();
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    r.json()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_instances_share_the_queue_and_survive_a_sigkill() {
    if !test_postgres::requested() {
        eprintln!("skipped: set WELDFORCE_TEST_POSTGRES=1 (or CI) to run it on PostgreSQL");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let database = test_postgres::fresh_database().await.unwrap();
    let auth = format!("Bearer {}", common::cli_token(database.arg(), "admin"));
    let (pa, pb) = (free_port(), free_port());
    let a_addr: SocketAddr = format!("127.0.0.1:{pa}").parse().unwrap();
    let b_addr: SocketAddr = format!("127.0.0.1:{pb}").parse().unwrap();
    // Both start at once: the migrations run once, under the advisory lock.
    let mut a = serve(&database, pa, &dir.path().join("a.log"));
    let b = serve(&database, pb, &dir.path().join("b.log"));
    wait_ready(a_addr).await;
    wait_ready(b_addr).await;

    // A section made through one instance is there on the other.
    let r = http(
        a_addr,
        "POST",
        "/api/v1/sections",
        &[
            ("authorization", &auth),
            ("content-type", "application/json"),
        ],
        br#"{"section_id": "C", "name": "cluster", "line_speed_kmh": 100}"#,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 201);
    assert_eq!(
        get(b_addr, &auth, "/api/v1/sections/C").await["name"],
        "cluster"
    );

    // B's statistics follow what A ingests: never a stale population from B's cache.
    let before = get(b_addr, &auth, "/api/v1/statistics").await;
    assert_eq!(before["welds"], 0, "{before}");
    let first = upload(a_addr, &auth, "C", &json_batch("c0", 40, 7)).await;
    let first_job = vec![first["job_id"].as_str().unwrap().to_string()];
    wait_jobs_ended(
        b_addr,
        &auth,
        &first_job,
        JobAnswers::MustBeOk,
        Duration::from_secs(120),
        Duration::from_millis(50),
        |_| "first job did not end".into(),
    )
    .await;
    let after = get(b_addr, &auth, "/api/v1/statistics").await;
    assert_eq!(after["welds"], 40, "{after}");
    assert_eq!(after["pending_measurements"], 0, "{after}");

    // Uploads spread over both; each instance has one compute thread.
    let (batches, per_batch): (u64, usize) = (8, 500);
    let mut accepted: Vec<String> = first["accepted_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let mut jobs = first_job;
    for i in 0..batches {
        let addr = if i % 2 == 0 { a_addr } else { b_addr };
        let v = upload(
            addr,
            &auth,
            "C",
            &json_batch(&format!("c{}", i + 1), per_batch, i),
        )
        .await;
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
    assert_eq!(n, 40 + batches as i64 * per_batch as i64);

    // SIGKILL A while both compute.
    let start = Instant::now();
    let done_at_kill = loop {
        let done = job_progress(b_addr, &auth, &jobs, JobAnswers::MustBeOk)
            .await
            .done;
        if done >= 40 + 400 {
            a.sigkill();
            break done;
        }
        assert!(start.elapsed() < Duration::from_secs(180), "no progress");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(
        done_at_kill < n,
        "all computed before the kill: make the batches larger"
    );

    // B takes over A's leases once they expire and computes the rest.
    let all = wait_jobs_ended(
        b_addr,
        &auth,
        &jobs,
        JobAnswers::MustBeOk,
        Duration::from_secs(600),
        Duration::from_millis(200),
        |p| format!("not finished by the survivor: {}/{n}", p.done),
    )
    .await;
    for j in &all {
        assert_eq!(j["status"], "succeeded", "{j}");
        assert_eq!(j["done"], j["total"], "{j}");
    }

    // Exactly once: every acknowledged measurement has its complete set of results, no
    // task is left, and the tasks A held when it died were computed again (by B: A is gone).
    let db = weldforce::store::open(&database, 1).await.unwrap();
    let (stored,): (i64,) = db
        .fetch_one_as("SELECT COUNT(*) FROM measurements")
        .await
        .unwrap();
    assert_eq!(stored, n);
    let (complete, wrong): (i64, i64) = db
        .fetch_one_as(&format!(
            "SELECT CAST(COALESCE(SUM(CASE WHEN c = {RESULTS_PER_MEASUREMENT} THEN 1 ELSE 0 END), 0) AS BIGINT), \
                    CAST(COALESCE(SUM(CASE WHEN c <> {RESULTS_PER_MEASUREMENT} THEN 1 ELSE 0 END), 0) AS BIGINT) \
             FROM (SELECT m.measurement_id, COUNT(r.measurement_id) AS c FROM measurements m \
                   LEFT JOIN results r ON r.measurement_id = m.measurement_id \
                   GROUP BY m.measurement_id) AS per"
        ))
        .await
        .unwrap();
    assert_eq!((complete, wrong), (n, 0));
    let (not_done, retried): (i64, i64) = db
        .fetch_one_as(
            "SELECT CAST(COALESCE(SUM(CASE WHEN status <> 'done' THEN 1 ELSE 0 END), 0) AS BIGINT), \
                    CAST(COALESCE(SUM(CASE WHEN attempts > 1 THEN 1 ELSE 0 END), 0) AS BIGINT) \
             FROM tasks",
        )
        .await
        .unwrap();
    assert_eq!(not_done, 0);
    assert!(
        retried > 0,
        "the dead instance held no task: the kill came too late"
    );
    let ids: Vec<(String,)> = db
        .fetch_all_as("SELECT measurement_id FROM measurements ORDER BY measurement_id")
        .await
        .unwrap();
    let mut want = accepted.clone();
    want.sort();
    assert_eq!(ids.into_iter().map(|(i,)| i).collect::<Vec<_>>(), want);
    let stats = get(b_addr, &auth, "/api/v1/statistics").await;
    assert_eq!(stats["welds"], n, "{stats}");
    db.close().await;
    drop(b);
}
