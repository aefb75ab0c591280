//! Bounded memory and reads that cannot starve computations (issue 8, part A), over real HTTP
//! on 127.0.0.1: jittered and hostile sample intervals keep the engine caches within
//! `--cache-mb`, jittered welds share kernels, and queued read work does not hold back the
//! results of a new upload. No timed assertions: counts, sizes and statuses only.

mod common;

use common::{http, App};
use serde_json::{json, Value};
use std::net::SocketAddr;
use std::time::Duration;
use weldforce::jobs::{start_workers, CacheStats};

/// Serves the app's router on 127.0.0.1:0 and returns the address.
async fn serve(app: &App) -> SocketAddr {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = app.app.clone();
    tokio::spawn(async move {
        let _ = axum::serve(listener, router).await;
    });
    addr
}

async fn call(
    addr: SocketAddr,
    method: &str,
    path: &str,
    token: &str,
    ctype: &str,
    body: &[u8],
) -> (u16, Value) {
    let auth = format!("Bearer {token}");
    let r = http(
        addr,
        method,
        path,
        &[("authorization", &auth), ("content-type", ctype)],
        body,
    )
    .await
    .unwrap();
    (r.status, r.json())
}

async fn create_section(addr: SocketAddr, app: &App) {
    let body = json!({"section_id": "S", "name": "memory", "line_speed_kmh": 100});
    let (status, v) = call(
        addr,
        "POST",
        "/api/v1/sections",
        &app.admin,
        "application/json",
        body.to_string().as_bytes(),
    )
    .await;
    assert_eq!(status, 201, "{v}");
}

/// Polls the job until it is finished (a guard against hanging, not a timing assertion).
async fn wait_job(addr: SocketAddr, app: &App, job: &str) -> Value {
    for _ in 0..6000 {
        let (status, v) = call(
            addr,
            "GET",
            &format!("/api/v1/jobs/{job}"),
            &app.read,
            "application/json",
            b"",
        )
        .await;
        assert_eq!(status, 200, "{v}");
        if v["status"] == "succeeded" || v["status"] == "failed" {
            return v;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("job {job} did not finish");
}

/// A weld-like profile (mm): a 0.3 mm dip with some ripple.
fn heights(n: usize, dx_mm: f64, seed: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let x = (i as f64 - (n / 2) as f64) * dx_mm;
            let z = -0.3 * (-(x / 15.0).powi(2)).exp() + 0.002 * ((i * 7 + seed) as f64).sin();
            (z * 1e4).round() / 1e4
        })
        .collect()
}

/// A CSV batch of `count` welds of 241 samples whose x steps are 5 mm ± `jitter_mm`
/// (uniform, deterministic), as trolleys write them.
fn jittered_csv(count: usize, jitter_mm: f64) -> String {
    let mut out =
        String::from("measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n");
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    for k in 0..count {
        let z = heights(241, 5.0, k);
        let mut x = -600.0;
        for zi in z {
            out.push_str(&format!(
                "j{k},jw{k},2026-03-01T10:00:00Z,{:.3},left,{x:.4},{zi}\n",
                1.0 + k as f64 * 0.05
            ));
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            x += 5.0 + jitter_mm * (2.0 * u - 1.0);
        }
    }
    out
}

fn assert_within(s: &CacheStats) {
    assert!(s.kernels.bytes <= s.kernels.capacity_bytes, "{s:?}");
    assert!(s.engines.bytes <= s.engines.capacity_bytes, "{s:?}");
}

/// The value of a gauge line `name{cache="which"} value` in a Prometheus scrape.
fn gauge(text: &str, name: &str, which: &str) -> u64 {
    let prefix = format!("{name}{{cache=\"{which}\"}} ");
    text.lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {prefix} in /metrics"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jittered_and_hostile_intervals_keep_the_caches_within_their_bounds() {
    let app = App::with(|c| {
        c.cache_mb = 16;
        c.read_threads = 1;
    })
    .await;
    let addr = serve(&app).await;
    let workers = start_workers(&app.state);
    create_section(addr, &app).await;
    let speeds = app.state.config.speeds_for(100.0).len() as u64;

    // 200 ordinary welds, x steps of 5 mm ± 0.01 mm: 200 distinct derived intervals.
    let csv = jittered_csv(200, 0.01);
    let (status, v) = call(
        addr,
        "POST",
        "/api/v1/sections/S/measurements",
        &app.ingest,
        "text/csv",
        csv.as_bytes(),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    let job = wait_job(addr, &app, v["job_id"].as_str().unwrap()).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["done"], 200, "{job}");
    let s = app.state.compute.cache_stats();
    assert_within(&s);
    assert_eq!(s.engines.entries, 1, "{s:?}");
    // They share a handful of snapped intervals: without snapping, 200 × speeds kernels.
    assert!(
        s.kernels.entries > 0 && s.kernels.entries <= 20 * speeds,
        "{s:?}"
    );
    let measured = s.kernels.entries;

    // Hostile: 12 long profiles, each with an interval of its own (0.5–0.52 mm, 9000 samples:
    // megabytes of kernels each), more than the 16 MB bound can hold.
    for k in 0..12 {
        let dx = 0.5 + 0.0017 * k as f64;
        let body = json!({"measurements": [{
            "measurement_id": format!("h{k}"), "weld_id": format!("hw{k}"),
            "measured_at": "2026-03-01T10:00:00Z", "position_km": 20.0 + k as f64 * 0.01,
            "rail_side": "right", "sample_interval_mm": dx, "heights_mm": heights(9000, dx, k),
        }]});
        let (status, v) = call(
            addr,
            "POST",
            "/api/v1/sections/S/measurements",
            &app.ingest,
            "application/json",
            body.to_string().as_bytes(),
        )
        .await;
        assert_eq!(status, 202, "{v}");
        let job = wait_job(addr, &app, v["job_id"].as_str().unwrap()).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        assert_within(&app.state.compute.cache_stats());
    }
    let s = app.state.compute.cache_stats();
    assert_within(&s);
    // 16 MiB in all: 7/8 for the engine caches.
    assert_eq!(
        s.kernels.capacity_bytes + s.engines.capacity_bytes,
        14 << 20
    );
    assert!(
        s.kernels.entries < measured + 12 * speeds,
        "some kernels were evicted: {s:?}"
    );

    // The same figures in /metrics, for operators.
    let r = http(addr, "GET", "/metrics", &[], b"").await.unwrap();
    assert_eq!(r.status, 200);
    let text = String::from_utf8(r.body).unwrap();
    let bytes = gauge(&text, "weldforce_cache_bytes", "kernels");
    let cap = gauge(&text, "weldforce_cache_capacity_bytes", "kernels");
    assert_eq!(cap, s.kernels.capacity_bytes);
    assert!(bytes <= cap);
    // Engines whose tables grew past their share (4.5 m at 40 km/h) are not kept.
    assert!(
        gauge(&text, "weldforce_cache_bytes", "engines")
            <= gauge(&text, "weldforce_cache_capacity_bytes", "engines")
    );
    assert!(gauge(&text, "weldforce_cache_capacity_bytes", "statistics") > 0);
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queued_reads_do_not_hold_back_the_results_of_an_upload() {
    let app = App::with(|c| c.read_threads = 1).await;
    let addr = serve(&app).await;
    let workers = start_workers(&app.state);
    create_section(addr, &app).await;
    // A long profile whose histories are read.
    let body = json!({"measurements": [{
        "measurement_id": "long", "weld_id": "long", "measured_at": "2026-03-01T10:00:00Z",
        "position_km": 1.0, "rail_side": "left", "sample_interval_mm": 0.5,
        "heights_mm": heights(9000, 0.5, 1),
    }]});
    let (status, v) = call(
        addr,
        "POST",
        "/api/v1/sections/S/measurements",
        &app.ingest,
        "application/json",
        body.to_string().as_bytes(),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    wait_job(addr, &app, v["job_id"].as_str().unwrap()).await;

    // Hold the only read thread, then queue reads behind it: histories and statistics.
    let (release_tx, release_rx) = std::sync::mpsc::channel::<()>();
    let (held_tx, held_rx) = tokio::sync::oneshot::channel::<()>();
    let compute = app.state.compute.clone();
    let holder = tokio::spawn(async move {
        compute
            .run_read(move |_| {
                let _ = held_tx.send(());
                release_rx.recv().is_ok()
            })
            .await
    });
    held_rx.await.unwrap();
    let mut reads = Vec::new();
    for i in 0..12 {
        let token = app.read.clone();
        let path = if i % 4 == 3 {
            "/api/v1/statistics".to_string()
        } else {
            "/api/v1/measurements/long/history?points=1000&speed_kmh=40".to_string()
        };
        reads.push(tokio::spawn(async move {
            call(addr, "GET", &path, &token, "application/json", b"")
                .await
                .0
        }));
    }
    // A new upload computes and its results arrive while every read is still queued.
    let body = common::json_batch("new", 3, 8);
    let (status, v) = call(
        addr,
        "POST",
        "/api/v1/sections/S/measurements",
        &app.ingest,
        "application/json",
        body.to_string().as_bytes(),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    let job = wait_job(addr, &app, v["job_id"].as_str().unwrap()).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["done"], 3, "{job}");
    let (status, m) = call(
        addr,
        "GET",
        "/api/v1/measurements/new-0",
        &app.read,
        "application/json",
        b"",
    )
    .await;
    assert_eq!(status, 200, "{m}");
    assert!(
        m["results"].as_array().is_some_and(|r| !r.is_empty()),
        "{m}"
    );
    assert_eq!(
        reads.iter().filter(|r| r.is_finished()).count(),
        0,
        "reads wait for the read pool"
    );

    // Released, every queued read is answered.
    release_tx.send(()).unwrap();
    assert!(holder.await.unwrap().unwrap());
    for r in reads {
        assert_eq!(r.await.unwrap(), 200);
    }
    workers.shutdown(Duration::from_secs(10)).await;
}
