//! Connection hygiene over real TCP on 127.0.0.1: header-read, body and idle timeouts cut
//! slow or idle clients; `/healthz` answers while the connection cap is reached; uploads
//! beyond the upload cap get 503 + `Retry-After`; `demo` with its port taken leaves nothing.
//!
//! Not timed: a cut-off is asserted as "the server closed the connection" within a generous
//! bound (server timeouts of 1 s, the test waits up to [`CUT_WAIT`]).

mod common;

use common::{http, json_batch, LiveApp};
use serde_json::json;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use weldforce::api::ServiceConfig;

/// How long a test waits for the server to close a connection it should cut after 1 s.
const CUT_WAIT: Duration = Duration::from_secs(10);
/// A timeout that never fires during a test.
const LONG: Duration = Duration::from_secs(120);

/// Test limits: everything long unless a test shortens it.
fn long_limits(c: &mut ServiceConfig) {
    c.edge.header_timeout = LONG;
    c.edge.body_timeout = LONG;
    c.edge.idle_timeout = LONG;
    c.edge.overflow_header_timeout = LONG;
}

/// Reads until the server closes the connection (EOF or reset) or `wait` passes; returns
/// what was read and whether the connection was closed.
async fn read_until_closed(s: &mut TcpStream, wait: Duration) -> (Vec<u8>, bool) {
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return (out, true),
            Ok(Ok(n)) => out.extend_from_slice(&buf[..n]),
            Err(_) => return (out, false),
        }
    }
}

/// Reads one answer with a `Content-Length` off a kept-alive connection; returns its head.
async fn read_one_answer(s: &mut TcpStream) -> String {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let n = tokio::time::timeout(CUT_WAIT, s.read(&mut buf))
            .await
            .expect("an answer")
            .expect("read");
        assert!(n > 0, "closed before the answer was complete");
        got.extend_from_slice(&buf[..n]);
        if let Some(end) = got.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&got[..end]).to_ascii_lowercase();
            let len: usize = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length:"))
                .and_then(|v| v.trim().parse().ok())
                .expect("content-length");
            if got.len() >= end + 4 + len {
                return head;
            }
        }
    }
}

/// A kept-alive connection that has had one `/healthz` answered (so it holds a slot).
async fn held_connection(live: &LiveApp) -> TcpStream {
    let mut s = TcpStream::connect(live.addr).await.unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: t\r\n\r\n")
        .await
        .unwrap();
    let head = read_one_answer(&mut s).await;
    assert!(head.starts_with("http/1.1 200"), "{head}");
    s
}

async fn create_section(live: &LiveApp, id: &str) {
    let r = live
        .app
        .json(
            "POST",
            "/api/v1/sections",
            Some(&live.app.admin),
            &json!({"section_id": id, "name": "S", "line_speed_kmh": 100.0, "rail": "54E1"}),
        )
        .await;
    assert_eq!(r.status, 201, "{}", r.text());
}

async fn stored_measurements(live: &LiveApp) -> i64 {
    let (n,): (i64,) = live
        .app
        .state
        .db
        .fetch_one_as("SELECT COUNT(*) FROM measurements")
        .await
        .unwrap();
    n
}

/// The head of an upload of `len` body bytes to `section`.
fn upload_head(live: &LiveApp, section: &str, len: usize) -> String {
    format!(
        "POST /api/v1/sections/{section}/measurements HTTP/1.1\r\nHost: t\r\nAuthorization: Bearer {}\r\nContent-Type: application/json\r\nContent-Length: {len}\r\n\r\n",
        live.app.ingest
    )
}

/// Writes `bytes` one a second until the server closes; returns how many were written.
fn trickle(
    mut w: tokio::net::tcp::OwnedWriteHalf,
    bytes: Vec<u8>,
) -> tokio::task::JoinHandle<usize> {
    tokio::spawn(async move {
        let mut sent = 0;
        for b in bytes {
            if w.write_all(&[b]).await.is_err() {
                break;
            }
            sent += 1;
            tokio::time::sleep(Duration::from_secs(1)).await;
        }
        sent
    })
}

async fn read_half_until_closed(
    r: &mut tokio::net::tcp::OwnedReadHalf,
    wait: Duration,
) -> (Vec<u8>, bool) {
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, r.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return (out, true),
            Ok(Ok(n)) => out.extend_from_slice(&buf[..n]),
            Err(_) => return (out, false),
        }
    }
}

#[tokio::test]
async fn headers_sent_one_byte_a_second_are_cut_off() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.header_timeout = Duration::from_secs(1);
    })
    .await;
    let head =
        b"GET /healthz HTTP/1.1\r\nHost: t\r\nX-Slow: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n";
    let (mut r, w) = TcpStream::connect(live.addr).await.unwrap().into_split();
    let writer = trickle(w, head.to_vec());
    let (got, closed) = read_half_until_closed(&mut r, CUT_WAIT).await;
    assert!(closed, "a 1 byte/s header was not cut off");
    let sent = writer.await.unwrap();
    assert!(
        sent < head.len(),
        "the whole head went through ({sent} bytes)"
    );
    let text = String::from_utf8_lossy(&got);
    assert!(!text.contains(" 200 "), "a slow head was answered: {text}");
}

#[tokio::test]
async fn a_body_sent_one_byte_a_second_is_cut_off_and_stores_nothing() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.body_timeout = Duration::from_secs(1);
    })
    .await;
    create_section(&live, "slow").await;
    let body = serde_json::to_vec(&json_batch("slow", 3, 7)).unwrap();
    // All but the last bytes at once, then a stall at one byte a second (the upload that
    // stops at 30 of 31 MiB, small).
    let (mut r, mut w) = TcpStream::connect(live.addr).await.unwrap().into_split();
    w.write_all(upload_head(&live, "slow", body.len()).as_bytes())
        .await
        .unwrap();
    let split = body.len() - 40;
    w.write_all(&body[..split]).await.unwrap();
    let writer = trickle(w, body[split..].to_vec());
    let (got, closed) = read_half_until_closed(&mut r, CUT_WAIT).await;
    assert!(closed, "a stalled body was not cut off");
    let sent = writer.await.unwrap();
    assert!(sent < 40, "the whole body went through");
    let text = String::from_utf8_lossy(&got);
    assert!(
        text.starts_with("HTTP/1.1 408 "),
        "a stalled upload is not answered 408: {text}"
    );
    assert!(text.contains("application/problem+json"), "{text}");
    assert_eq!(stored_measurements(&live).await, 0);
    // The same body sent at once is a valid upload: the cut, not the content, refused it.
    let auth = format!("Bearer {}", live.app.ingest);
    let ok = http(
        live.addr,
        "POST",
        "/api/v1/sections/slow/measurements",
        &[
            ("Authorization", &auth),
            ("Content-Type", "application/json"),
        ],
        &body,
    )
    .await
    .unwrap();
    assert_eq!(ok.status, 202, "{}", String::from_utf8_lossy(&ok.body));
    assert_eq!(stored_measurements(&live).await, 3);
}

#[tokio::test]
async fn idle_keep_alive_connections_are_closed() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.idle_timeout = Duration::from_secs(1);
    })
    .await;
    let mut s = held_connection(&live).await;
    let (_, closed) = read_until_closed(&mut s, CUT_WAIT).await;
    assert!(closed, "an idle kept-alive connection stayed open");
    // A connection that never sends anything is idle too.
    let mut silent = TcpStream::connect(live.addr).await.unwrap();
    let (got, closed) = read_until_closed(&mut silent, CUT_WAIT).await;
    assert!(closed && got.is_empty(), "a silent connection stayed open");
}

#[tokio::test]
async fn health_answers_and_the_rest_gets_503_while_the_connection_cap_is_reached() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.max_connections = 2;
        c.edge.overflow = 8;
    })
    .await;
    let mut a = held_connection(&live).await;
    let _b = held_connection(&live).await;
    for path in ["/healthz", "/readyz"] {
        let r = http(live.addr, "GET", path, &[], b"").await.unwrap();
        assert_eq!(r.status, 200, "{path} at the cap");
        assert_eq!(r.header("connection"), Some("close"));
        assert!(r.json()["status"].is_string(), "{path}: {:?}", r.json());
    }
    let auth = format!("Bearer {}", live.app.read);
    let r = http(
        live.addr,
        "GET",
        "/api/v1/sections",
        &[("Authorization", &auth)],
        b"",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 503);
    assert!(r.header("retry-after").is_some(), "no Retry-After");
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    assert_eq!(r.header("connection"), Some("close"));
    assert_eq!(r.json()["status"], 503);
    // The held connections are still served normally.
    a.write_all(b"GET /readyz HTTP/1.1\r\nHost: t\r\n\r\n")
        .await
        .unwrap();
    assert!(read_one_answer(&mut a).await.starts_with("http/1.1 200"));
}

#[tokio::test]
async fn a_full_overflow_makes_room_for_a_health_probe() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.max_connections = 1;
        c.edge.overflow = 1;
    })
    .await;
    let _held = held_connection(&live).await;
    // An idle connection takes the one overflow slot; a probe after it evicts it.
    let mut idle = TcpStream::connect(live.addr).await.unwrap();
    let r = http(live.addr, "GET", "/healthz", &[], b"").await.unwrap();
    assert_eq!(r.status, 200);
    let (got, closed) = read_until_closed(&mut idle, CUT_WAIT).await;
    assert!(
        closed && got.is_empty(),
        "the idle overflow connection was kept"
    );
}

#[tokio::test]
async fn uploads_beyond_the_upload_cap_get_503_with_retry_after() {
    let live = LiveApp::start(|c| {
        long_limits(c);
        c.edge.max_uploads = 1;
    })
    .await;
    create_section(&live, "cap").await;
    let body = serde_json::to_vec(&json_batch("cap", 2, 3)).unwrap();
    // One upload in flight: its head is sent, its body held back.
    let mut first = TcpStream::connect(live.addr).await.unwrap();
    first
        .write_all(upload_head(&live, "cap", body.len()).as_bytes())
        .await
        .unwrap();
    first.write_all(&body[..10]).await.unwrap();
    // Probe with uploads to a section that does not exist: 404 while the gate is open
    // (the first upload not routed yet), 503 once the first holds the only permit.
    let auth = format!("Bearer {}", live.app.ingest);
    let small = serde_json::to_vec(&json_batch("p", 1, 1)).unwrap();
    let mut last = None;
    for _ in 0..100 {
        let r = http(
            live.addr,
            "POST",
            "/api/v1/sections/none/measurements",
            &[
                ("Authorization", &auth),
                ("Content-Type", "application/json"),
            ],
            &small,
        )
        .await
        .unwrap();
        let status = r.status;
        last = Some(r);
        if status == 503 {
            break;
        }
        assert_eq!(status, 404);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let r = last.unwrap();
    assert_eq!(r.status, 503, "the upload cap was not applied");
    assert!(r.header("retry-after").is_some(), "no Retry-After");
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    let p = r.json();
    assert_eq!(p["status"], 503);
    assert!(
        p["detail"].as_str().unwrap_or("").contains("uploads"),
        "{p}"
    );
    // Other requests are not capped meanwhile.
    let rauth = format!("Bearer {}", live.app.read);
    let r = http(
        live.addr,
        "GET",
        "/api/v1/sections",
        &[("Authorization", &rauth)],
        b"",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 200);
    // The first upload completes and its permit returns.
    first.write_all(&body[10..]).await.unwrap();
    let head = read_one_answer(&mut first).await;
    assert!(head.starts_with("http/1.1 202"), "{head}");
    let r = http(
        live.addr,
        "POST",
        "/api/v1/sections/none/measurements",
        &[
            ("Authorization", &auth),
            ("Content-Type", "application/json"),
        ],
        &small,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 404, "the permit was not returned");
    assert_eq!(stored_measurements(&live).await, 2);
}

#[tokio::test]
async fn shutdown_closes_idle_connections_and_returns() {
    let mut live = LiveApp::start(long_limits).await;
    let mut s = held_connection(&live).await;
    live.shutdown();
    let (_, closed) = read_until_closed(&mut s, CUT_WAIT).await;
    assert!(closed, "an idle connection survived the shutdown");
    tokio::time::timeout(CUT_WAIT, &mut live.server)
        .await
        .expect("the server drained")
        .unwrap();
    assert!(
        TcpStream::connect(live.addr).await.is_err(),
        "still accepting"
    );
}

#[test]
fn demo_with_its_port_taken_leaves_no_database() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let listen = taken.local_addr().unwrap().to_string();
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("demo.db");
    let tmp = tempfile::tempdir().unwrap();
    // With --database, and with the demo's own database in the temporary directory.
    for with_db in [true, false] {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_weldforce"));
        cmd.args(["demo", "--listen", &listen, "--welds-per-section", "1"])
            .env_remove("WELDFORCE_DATABASE")
            .env_remove("WELDFORCE_LISTEN")
            .env("TMPDIR", tmp.path());
        if with_db {
            cmd.arg("--database").arg(&db);
        }
        let out = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("cannot listen on"), "{stderr}");
        assert!(stderr.contains("--listen"), "no hint: {stderr}");
    }
    assert!(!db.exists(), "the demo left {}", db.display());
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert!(left.is_empty(), "the demo left {left:?}");
    drop(taken);
}
