//! Load test: 50 concurrent clients upload and query for 30 s against the real
//! `weldforce serve` binary on 127.0.0.1 (port 0), then every accepted measurement is checked
//! to be stored with its complete results exactly once. No 5xx is tolerated. Prints
//! throughput and p50/p99 latency.
//!
//! Bounded: each client uploads at most `UPLOADS_PER_CLIENT` batches of `BATCH` measurements
//! (then only queries); the run lasts `WELDFORCE_LOAD_SECS` seconds (default 30). Too long
//! for the default suite, so ignored there:
//!
//! `cargo test --release --test load -- --ignored --nocapture`

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const BIN: &str = env!("CARGO_BIN_EXE_weldforce");
const CLIENTS: usize = 50;
const BATCH: usize = 4;
const UPLOADS_PER_CLIENT: usize = 15;
const SECTION: &str = "load-test";
/// Speeds per measurement: the default set (40, 80, 140, 200, 300) contains the line speed 140.
const RESULTS_PER_MEASUREMENT: usize = 5 * 2;

struct Server {
    child: Child,
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        // Graceful stop first (SIGTERM), then the hard way.
        common::stop_child(&mut self.child, Duration::from_secs(20));
    }
}

fn start_server(db: &std::path::Path) -> Server {
    let mut child = Command::new(BIN)
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--workers",
            "2",
            "--database",
        ])
        .arg(db)
        .env_remove("WELDFORCE_LISTEN")
        .env_remove("WELDFORCE_DATABASE")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn serve");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("serve printed its address")
            .expect("line");
        // `weldforce serve: listening on http://ADDR, dashboard http://ADDR/dashboard`
        if let Some((_, a)) = line.split_once("listening on http://") {
            break a.split(',').next().unwrap_or(a).trim().to_string();
        }
    };
    // Keep draining stdout so the server never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines.by_ref() {});
    Server { child, addr }
}

/// A keep-alive HTTP/1.1 connection.
struct Conn {
    addr: String,
    stream: Option<TcpStream>,
}

struct Resp {
    status: u16,
    body: Vec<u8>,
}

impl Conn {
    async fn request(
        &mut self,
        method: &str,
        path: &str,
        token: &str,
        body: Option<&[u8]>,
    ) -> Resp {
        // One retry on a fresh connection if the kept-alive one was closed by the server.
        for attempt in 0..2 {
            if self.stream.is_none() {
                self.stream = Some(TcpStream::connect(&self.addr).await.expect("connect"));
            }
            match self.try_request(method, path, token, body).await {
                Ok(r) => return r,
                Err(_) if attempt == 0 => self.stream = None,
                Err(e) => panic!("{method} {path}: {e}"),
            }
        }
        unreachable!()
    }

    async fn try_request(
        &mut self,
        method: &str,
        path: &str,
        token: &str,
        body: Option<&[u8]>,
    ) -> std::io::Result<Resp> {
        let s = self.stream.as_mut().expect("stream");
        let mut head = format!(
            "{method} {path} HTTP/1.1\r\nHost: {}\r\nAuthorization: Bearer {token}\r\n",
            self.addr
        );
        if let Some(b) = body {
            head.push_str(&format!(
                "Content-Type: application/json\r\nContent-Length: {}\r\n",
                b.len()
            ));
        }
        head.push_str("\r\n");
        s.write_all(head.as_bytes()).await?;
        if let Some(b) = body {
            s.write_all(b).await?;
        }
        let mut buf = Vec::with_capacity(8192);
        let mut tmp = [0u8; 16384];
        let header_end = loop {
            if let Some(p) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
                break p;
            }
            let n = s.read(&mut tmp).await?;
            if n == 0 {
                return Err(std::io::Error::other("connection closed"));
            }
            buf.extend_from_slice(&tmp[..n]);
        };
        let head = String::from_utf8_lossy(&buf[..header_end]).to_string();
        let status: u16 = head
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse().ok())
            .ok_or_else(|| std::io::Error::other("bad status line"))?;
        let lower = head.to_ascii_lowercase();
        let content_length = lower
            .lines()
            .find_map(|l| l.strip_prefix("content-length:"))
            .and_then(|v| v.trim().parse::<usize>().ok());
        let chunked = lower.contains("transfer-encoding: chunked");
        let close = lower.contains("connection: close");
        let mut rest = buf[header_end + 4..].to_vec();
        let body = if let Some(len) = content_length {
            while rest.len() < len {
                let n = s.read(&mut tmp).await?;
                if n == 0 {
                    return Err(std::io::Error::other("truncated body"));
                }
                rest.extend_from_slice(&tmp[..n]);
            }
            rest.truncate(len);
            rest
        } else if chunked {
            while !rest.windows(5).any(|w| w == b"0\r\n\r\n") {
                let n = s.read(&mut tmp).await?;
                if n == 0 {
                    return Err(std::io::Error::other("truncated chunked body"));
                }
                rest.extend_from_slice(&tmp[..n]);
            }
            dechunk(&rest)
        } else {
            Vec::new()
        };
        if close {
            self.stream = None;
        }
        Ok(Resp { status, body })
    }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = b.windows(2).position(|w| w == b"\r\n") {
        let size = usize::from_str_radix(
            std::str::from_utf8(&b[..eol])
                .unwrap_or("0")
                .split(';')
                .next()
                .unwrap_or("0")
                .trim(),
            16,
        )
        .unwrap_or(0);
        b = &b[eol + 2..];
        if size == 0 || b.len() < size {
            break;
        }
        out.extend_from_slice(&b[..size]);
        b = &b[(size + 2).min(b.len())..];
    }
    out
}

/// Latencies (µs) and outcome counters shared by the clients.
#[derive(Default)]
struct Stats {
    latencies_us: Mutex<Vec<u64>>,
    upload_latencies_us: Mutex<Vec<u64>>,
    by_kind_us: Mutex<std::collections::BTreeMap<String, Vec<u64>>>,
    requests: AtomicU64,
    server_errors: AtomicU64,
    unexpected: Mutex<Vec<String>>,
}

impl Stats {
    fn record(&self, upload: bool, t: Duration, what: &str, status: u16, ok: &[u16]) {
        let us = t.as_micros() as u64;
        self.requests.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut v) = self.latencies_us.lock() {
            v.push(us);
        }
        if upload {
            if let Ok(mut v) = self.upload_latencies_us.lock() {
                v.push(us);
            }
        }
        if let Ok(mut m) = self.by_kind_us.lock() {
            m.entry(what.to_string()).or_default().push(us);
        }
        if status >= 500 {
            self.server_errors.fetch_add(1, Ordering::Relaxed);
        }
        if !ok.contains(&status) {
            if let Ok(mut v) = self.unexpected.lock() {
                if v.len() < 20 {
                    v.push(format!("{what}: {status}"));
                }
            }
        }
    }
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

/// One client's measurements as an upload body, ids unique per client and batch.
fn batch_body(client: usize, batch: usize, profiles: &[Vec<f64>]) -> (Vec<String>, Vec<u8>) {
    let mut ids = Vec::new();
    let items: Vec<serde_json::Value> = (0..BATCH)
        .map(|k| {
            let id = format!("c{client:02}-b{batch:02}-{k}");
            ids.push(id.clone());
            let z = &profiles[(client * 131 + batch * 7 + k) % profiles.len()];
            serde_json::json!({
                "measurement_id": id,
                "weld_id": format!("w-{client:02}-{batch:02}-{k}"),
                "measured_at": "2025-06-01T10:00:00Z",
                "position_km": client as f64 + batch as f64 * 0.01 + k as f64 * 0.001,
                "rail_side": if k % 2 == 0 { "left" } else { "right" },
                "sample_interval_mm": 5.0,
                "heights_mm": z,
            })
        })
        .collect();
    let body = serde_json::to_vec(&serde_json::json!({ "measurements": items })).expect("json");
    (ids, body)
}

#[test]
#[ignore = "30 s load run; cargo test --release --test load -- --ignored --nocapture"]
fn fifty_clients_upload_and_query_for_thirty_seconds() {
    let secs: u64 = std::env::var("WELDFORCE_LOAD_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .clamp(5, 120);
    let dir = tempfile::tempdir().expect("tmp");
    let db = dir.path().join("load.db");
    let admin = common::cli_token(&db, "admin");
    let ingest = common::cli_token(&db, "ingest");
    let read = common::cli_token(&db, "read");
    let server = start_server(&db);
    let addr = server.addr.clone();
    assert!(addr.starts_with("127.0.0.1:"), "loopback only: {addr}");
    let profiles: Arc<Vec<Vec<f64>>> = Arc::new(
        weldforce::synth::profiles(7, 64)
            .into_iter()
            .map(|p| p.z_mm)
            .collect(),
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .expect("runtime");
    let stats = Arc::new(Stats::default());
    let accepted: Arc<Mutex<Vec<String>>> = Arc::default();
    let elapsed = rt.block_on(async {
        let mut c = Conn { addr: addr.clone(), stream: None };
        let body = serde_json::json!({"section_id": SECTION, "name": "Load test", "line_speed_kmh": 140, "rail": "54E1"});
        let r = c
            .request("POST", "/api/v1/sections", &admin, Some(&serde_json::to_vec(&body).expect("json")))
            .await;
        assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));

        let start = Instant::now();
        let end = start + Duration::from_secs(secs);
        let mut tasks = Vec::new();
        for client in 0..CLIENTS {
            let (addr, ingest, read) = (addr.clone(), ingest.clone(), read.clone());
            let (stats, accepted, profiles) = (stats.clone(), accepted.clone(), profiles.clone());
            tasks.push(tokio::spawn(async move {
                let mut conn = Conn { addr, stream: None };
                let mut mine: Vec<String> = Vec::new();
                let mut jobs: Vec<String> = Vec::new();
                let mut bodies: Vec<Vec<u8>> = Vec::new();
                let mut i = 0usize;
                while Instant::now() < end {
                    // Every third round uploads (until the cap), sometimes retrying an old batch.
                    if i.is_multiple_of(3) && bodies.len() < UPLOADS_PER_CLIENT {
                        let (ids, body) = batch_body(client, bodies.len(), &profiles);
                        let t = Instant::now();
                        let r = conn.request("POST", &format!("/api/v1/sections/{SECTION}/measurements"), &ingest, Some(&body)).await;
                        stats.record(true, t.elapsed(), "upload", r.status, &[202]);
                        if r.status == 202 {
                            let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap_or_default();
                            if let Some(j) = v["job_id"].as_str() {
                                jobs.push(j.to_string());
                            }
                            mine.extend(ids);
                            bodies.push(body);
                        }
                    } else if i.is_multiple_of(7) && !bodies.is_empty() {
                        // A trolley retrying over a flaky link: idempotent, still 202.
                        let body = bodies[i % bodies.len()].clone();
                        let t = Instant::now();
                        let r = conn.request("POST", &format!("/api/v1/sections/{SECTION}/measurements"), &ingest, Some(&body)).await;
                        stats.record(true, t.elapsed(), "retry", r.status, &[202]);
                    }
                    if let Some(id) = mine.get(i % mine.len().max(1)) {
                        let t = Instant::now();
                        let r = conn.request("GET", &format!("/api/v1/measurements/{id}"), &read, None).await;
                        stats.record(false, t.elapsed(), "measurement", r.status, &[200]);
                    }
                    let t = Instant::now();
                    let r = conn
                        .request("GET", &format!("/api/v1/sections/{SECTION}/welds?limit=20&sort=-max_abs_force_kn"), &read, None)
                        .await;
                    stats.record(false, t.elapsed(), "welds", r.status, &[200]);
                    if let Some(j) = jobs.last() {
                        let t = Instant::now();
                        let r = conn.request("GET", &format!("/api/v1/jobs/{j}"), &ingest, None).await;
                        stats.record(false, t.elapsed(), "job", r.status, &[200]);
                    }
                    i += 1;
                }
                if let Ok(mut a) = accepted.lock() {
                    a.extend(mine);
                }
            }));
        }
        for t in tasks {
            t.await.expect("client task");
        }
        start.elapsed()
    });

    let requests = stats.requests.load(Ordering::Relaxed);
    let mut lat = stats.latencies_us.lock().expect("lat").clone();
    lat.sort_unstable();
    let mut up = stats.upload_latencies_us.lock().expect("lat").clone();
    up.sort_unstable();
    let ids = accepted.lock().expect("ids").clone();
    let throughput = requests as f64 / elapsed.as_secs_f64();
    println!(
        "{{\"load_test\": {{\"clients\": {CLIENTS}, \"seconds\": {:.1}, \"requests\": {requests}, \"requests_per_s\": {throughput:.0}, \
         \"p50_ms\": {:.2}, \"p99_ms\": {:.2}, \"upload_p50_ms\": {:.2}, \"upload_p99_ms\": {:.2}, \"measurements_accepted\": {}, \
         \"server_errors\": {}}}}}",
        elapsed.as_secs_f64(),
        percentile(&lat, 0.5),
        percentile(&lat, 0.99),
        percentile(&up, 0.5),
        percentile(&up, 0.99),
        ids.len(),
        stats.server_errors.load(Ordering::Relaxed)
    );
    if let Ok(m) = stats.by_kind_us.lock() {
        for (kind, v) in m.iter() {
            let mut v = v.clone();
            v.sort_unstable();
            println!(
                "  {kind:<12} n = {:>6}  p50 = {:>8.2} ms  p99 = {:>8.2} ms",
                v.len(),
                percentile(&v, 0.5),
                percentile(&v, 0.99)
            );
        }
    }
    assert_eq!(stats.server_errors.load(Ordering::Relaxed), 0, "no 5xx");
    let unexpected = stats.unexpected.lock().expect("u").clone();
    assert!(unexpected.is_empty(), "unexpected statuses: {unexpected:?}");
    assert!(
        !ids.is_empty() && ids.len() <= CLIENTS * UPLOADS_PER_CLIENT * BATCH,
        "{} measurements accepted",
        ids.len()
    );

    // No lost measurement: each accepted one is stored and computed completely, exactly once.
    rt.block_on(async {
        let mut c = Conn {
            addr: addr.clone(),
            stream: None,
        };
        let deadline = Instant::now() + Duration::from_secs(300);
        let mut pending: Vec<String> = ids.clone();
        while !pending.is_empty() {
            assert!(
                Instant::now() < deadline,
                "{} measurements still not computed",
                pending.len()
            );
            let mut still = Vec::new();
            for id in &pending {
                let r = c
                    .request("GET", &format!("/api/v1/measurements/{id}"), &read, None)
                    .await;
                assert_eq!(r.status, 200, "measurement {id} is stored");
                let v: serde_json::Value = serde_json::from_slice(&r.body).expect("json");
                match v["status"].as_str() {
                    Some("computed") => {
                        let n = v["results"].as_array().map(|a| a.len()).unwrap_or(0);
                        assert_eq!(
                            n, RESULTS_PER_MEASUREMENT,
                            "{id}: one result per speed and direction"
                        );
                    }
                    Some("failed") => panic!("{id} failed: {v}"),
                    _ => still.push(id.clone()),
                }
            }
            pending = still;
            if !pending.is_empty() {
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
        }
        // Exactly once: the export has one row per measurement and speed, no more.
        let r = c
            .request(
                "GET",
                &format!("/api/v1/export/welds.json?section_id={SECTION}"),
                &read,
                None,
            )
            .await;
        assert_eq!(r.status, 200);
        let rows: serde_json::Value = serde_json::from_slice(&r.body).expect("json");
        assert_eq!(
            rows.as_array().map(|a| a.len()),
            Some(ids.len() * RESULTS_PER_MEASUREMENT / 2)
        );
    });
    drop(server);
}
