//! Bounded work per request (issue 8, part C), over real HTTP on 127.0.0.1:0: rejected
//! uploads at the body limit list at most 10 000 errors and count them all; CSV export
//! defuses formulas in text fields only and round-trips quoted weld ids into an import; ids
//! `.`, `..` and bidi controls are refused; echoed values are clipped; histories are capped.
//! Assertions are on counts, sizes, statuses and contents, never on time or RSS.

mod common;

use common::{http, json_batch, App, RawResponse};
use serde_json::{json, Value};
use std::net::SocketAddr;
use weldforce::api::ServiceConfig;

/// Body limit of these services: small enough to fill quickly, large enough for millions
/// of bad rows (the default 32 MiB behaves the same, only slower).
const LIMIT: usize = 8 * 1024 * 1024;
/// Most errors listed in one answer (the service's `MAX_LISTED_ERRORS`).
const LISTED: usize = 10_000;
const HEADER: &str = "measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n";

/// A service on a real socket (the router as `weldforce serve` builds it), plus tokens.
struct Live {
    app: App,
    addr: SocketAddr,
}

async fn live(adjust: impl FnOnce(&mut ServiceConfig)) -> Live {
    let app = App::with(|c| {
        c.body_limit_bytes = LIMIT;
        adjust(c);
    })
    .await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = app.app.clone();
    tokio::spawn(async move {
        let _ = axum::serve(listener, router).await;
    });
    let live = Live { app, addr };
    let r = live
        .send(
            "POST",
            "/api/v1/sections",
            &live.app.admin.clone(),
            Some("application/json"),
            br#"{"section_id":"S1","name":"Line 1","line_speed_kmh":100}"#,
        )
        .await;
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    live
}

impl Live {
    async fn send(
        &self,
        method: &str,
        path: &str,
        token: &str,
        ct: Option<&str>,
        body: &[u8],
    ) -> RawResponse {
        let auth = format!("Bearer {token}");
        let mut headers = vec![("authorization", auth.as_str())];
        if let Some(ct) = ct {
            headers.push(("content-type", ct));
        }
        http(self.addr, method, path, &headers, body).await.unwrap()
    }

    async fn upload(&self, ct: &str, body: &[u8]) -> RawResponse {
        let token = self.app.ingest.clone();
        self.send(
            "POST",
            "/api/v1/sections/S1/measurements",
            &token,
            Some(ct),
            body,
        )
        .await
    }

    /// Measurements stored.
    async fn measurements(&self) -> i64 {
        let (n,): (i64,) = self
            .app
            .state
            .db
            .fetch_one_as("SELECT COUNT(*) FROM measurements")
            .await
            .unwrap();
        n
    }

    async fn get(&self, path: &str) -> RawResponse {
        let token = self.app.read.clone();
        self.send("GET", path, &token, None, b"").await
    }
}

/// A problem+json answer with `status`, as JSON.
fn problem(r: &RawResponse, status: u16) -> Value {
    assert_eq!(r.status, status, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    r.json()
}

fn errors(p: &Value) -> &Vec<Value> {
    p["errors"].as_array().expect("errors")
}

/// The full count a 422 states at the start of its detail.
fn stated_count(p: &Value) -> usize {
    let d = p["detail"].as_str().unwrap_or_default();
    d.split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count in {d}"))
}

#[tokio::test]
async fn bad_csv_at_the_body_limit_lists_at_most_10000_errors_and_counts_them_all() {
    let s = live(|_| {}).await;
    // Millions of ragged rows, two bytes each: every one is an error.
    let rows = (LIMIT - HEADER.len()) / 2;
    let mut body = String::with_capacity(LIMIT);
    body.push_str(HEADER);
    for _ in 0..rows {
        body.push_str("x\n");
    }
    assert!(body.len() <= LIMIT);
    let p = problem(&s.upload("text/csv", body.as_bytes()).await, 422);
    assert_eq!(errors(&p).len(), LISTED);
    assert_eq!(stated_count(&p), rows, "{}", p["detail"]);
    assert!(p["detail"]
        .as_str()
        .unwrap()
        .contains("the first 10000 are listed"));
    assert_eq!(
        errors(&p)[0]["row"],
        2,
        "the first bad rows are the ones listed"
    );
    assert_eq!(errors(&p)[LISTED - 1]["row"], LISTED + 1);
    // One byte more than the limit is refused before parsing.
    body.push_str("x\nx\n");
    assert_eq!(s.upload("text/csv", body.as_bytes()).await.status, 413);
    assert_eq!(s.measurements().await, 0);
}

#[tokio::test]
async fn bad_json_at_the_body_limit_lists_at_most_10000_errors_and_counts_them_all() {
    let s = live(|c| c.max_batch_measurements = 1_000_000).await;
    // Item 0 has an unknown field (so the item-by-item path runs); every other item has four
    // errors: empty measurement_id, empty weld_id, bad date, one height.
    let bad = r#"{"measurement_id":"","weld_id":"","measured_at":"x","sample_interval_mm":5,"heights_mm":[0]}"#;
    let mut body = String::from(r#"{"measurements":[{"colour":1}"#);
    let mut items = 1;
    while body.len() + bad.len() + 3 < LIMIT {
        body.push(',');
        body.push_str(bad);
        items += 1;
    }
    body.push_str("]}");
    let p = problem(&s.upload("application/json", body.as_bytes()).await, 422);
    assert_eq!(errors(&p).len(), LISTED);
    assert_eq!(stated_count(&p), 1 + 4 * (items - 1), "{}", p["detail"]);
    assert_eq!(errors(&p)[0]["index"], 0);

    // One item with millions of heights: counted, not kept; one error naming the field.
    let mut body = String::from(
        r#"{"measurements":[{"measurement_id":"h1","weld_id":"w","measured_at":"2026-01-01T00:00:00Z","sample_interval_mm":5,"heights_mm":[0"#,
    );
    let mut heights = 1;
    while body.len() + 8 < LIMIT {
        body.push_str(",0");
        heights += 1;
    }
    body.push_str("]}]}");
    let p = problem(&s.upload("application/json", body.as_bytes()).await, 422);
    assert_eq!(errors(&p).len(), 1, "{p}");
    assert_eq!(errors(&p)[0]["field"], "heights_mm");
    let reason = errors(&p)[0]["reason"].as_str().unwrap();
    assert!(
        reason.starts_with(&format!("{heights} samples")),
        "{reason}"
    );
    assert_eq!(s.measurements().await, 0);
}

/// Weld ids a spreadsheet would run as formulas, one that needs quoting, and a plain one.
const WELDS: [&str; 6] = [
    "-2+3+cmd|' /C calc'!A0",
    "=HYPERLINK(\"http://x\")",
    "+1",
    "@SUM(A1)",
    "W 1,\"north\"",
    "plain",
];

#[tokio::test]
async fn csv_export_defuses_formulas_in_text_only_and_quoted_ids_round_trip() {
    let s = live(|_| {}).await;
    let mut batch = json_batch("f", WELDS.len(), 3);
    for (i, w) in WELDS.iter().enumerate() {
        batch["measurements"][i]["weld_id"] = json!(w);
        batch["measurements"][i]["position_km"] = json!(-1.25 - i as f64);
    }
    let r = s
        .upload("application/json", &serde_json::to_vec(&batch).unwrap())
        .await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));

    let r = s.get("/api/v1/export/welds.csv").await;
    assert_eq!(r.status, 200);
    let mut reader = csv::Reader::from_reader(r.body.as_slice());
    let header = reader.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), WELDS.len(), "one uncomputed row per weld");
    let mut exported_quoted = None;
    for row in &rows {
        let weld = &row[col("weld_id")];
        let i: usize = row[col("measurement_id")]
            .trim_start_matches("f-")
            .parse()
            .unwrap();
        let original = WELDS[i];
        if original.starts_with(['=', '+', '-', '@']) {
            assert_eq!(weld, format!("'{original}"), "defused");
        } else {
            assert_eq!(weld, original, "not altered");
        }
        if original.contains(',') {
            exported_quoted = Some(weld.to_string());
        }
        // A negative number is data, not a formula: written as it is.
        assert_eq!(row[col("position_km")], format!("{}", -1.25 - i as f64));
    }
    // Raw text: the quoted id is quoted, no field starts with a formula character.
    let text = String::from_utf8(r.body.clone()).unwrap();
    assert!(text.contains(r#""W 1,""north""""#), "{text}");
    for line in text.lines().skip(1) {
        let f = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line.as_bytes())
            .records()
            .next()
            .unwrap()
            .unwrap();
        for (k, v) in f.iter().enumerate() {
            let numeric = v.parse::<f64>().is_ok();
            assert!(
                numeric || !v.starts_with(['=', '+', '-', '@', '\t', '\r']),
                "column {} is a formula: {v}",
                &header[k]
            );
        }
    }
    // The JSON export is not for spreadsheets: ids as stored.
    let j = s.get("/api/v1/export/welds.json").await.json();
    let ids: Vec<&str> = j
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["weld_id"].as_str())
        .collect();
    assert!(ids.contains(&WELDS[0]) && ids.contains(&WELDS[4]));

    // Export → import: the weld id with a comma and quotes comes back unchanged.
    let weld = exported_quoted.expect("exported");
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(HEADER.trim().split(',')).unwrap();
    for i in 0..41 {
        let x = format!("{}", -100.0 + 5.0 * i as f64);
        let z = format!("{:.4}", -0.1 * (-((i as f64 - 20.0) / 4.0).powi(2)).exp());
        w.write_record(["rt-1", &weld, "2026-04-01T00:00:00Z", "", "left", &x, &z])
            .unwrap();
    }
    let body = w.into_inner().unwrap();
    let r = s.upload("text/csv", &body).await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    let m = s.get("/api/v1/measurements/rt-1").await.json();
    assert_eq!(m["weld_id"], WELDS[4]);
    assert_eq!(m["samples"], 41);
}

#[tokio::test]
async fn ids_dot_dotdot_and_bidi_controls_are_refused_with_422() {
    let s = live(|_| {}).await;
    let admin = s.app.admin.clone();
    for id in [".", "..", "a\u{202E}b", "a\u{2066}b"] {
        let body = json!({"section_id": id, "name": "x", "line_speed_kmh": 100});
        let r = s
            .send(
                "POST",
                "/api/v1/sections",
                &admin,
                Some("application/json"),
                &serde_json::to_vec(&body).unwrap(),
            )
            .await;
        let p = problem(&r, 422);
        assert!(errors(&p).iter().any(|e| e["field"] == "section_id"), "{p}");
    }
    for (field, id) in [
        ("measurement_id", "."),
        ("measurement_id", ".."),
        ("measurement_id", "m\u{202E}1"),
        ("weld_id", "."),
        ("weld_id", ".."),
        ("weld_id", "w\u{202E}1"),
        ("weld_id", "w\u{200F}1"),
        ("weld_id", "w\u{061C}1"),
    ] {
        let mut batch = json_batch("i", 1, 5);
        batch["measurements"][0][field] = json!(id);
        let r = s
            .upload("application/json", &serde_json::to_vec(&batch).unwrap())
            .await;
        let p = problem(&r, 422);
        let e = &errors(&p)[0];
        assert_eq!(e["field"], field, "{p}");
        if id.len() > 2 && field == "weld_id" {
            assert!(
                e["reason"].as_str().unwrap().contains("bidirectional"),
                "{p}"
            );
        }
    }
    // The same through a CSV upload.
    let mut csv_body = String::from(HEADER);
    for i in 0..20 {
        csv_body.push_str(&format!("c1,..,2026-01-01T00:00:00Z,,,{},0\n", 5 * i));
    }
    let p = problem(&s.upload("text/csv", csv_body.as_bytes()).await, 422);
    assert_eq!(errors(&p)[0]["field"], "weld_id", "{p}");
    assert_eq!(s.measurements().await, 0);
}

#[tokio::test]
async fn a_30_kb_value_is_clipped_in_every_answer() {
    let s = live(|_| {}).await;
    let v = "x".repeat(30_000);
    let run = "x".repeat(150);
    let check = |r: &RawResponse, status: u16| {
        let p = problem(r, status);
        let text = String::from_utf8_lossy(&r.body).to_string();
        assert!(
            !text.contains(&run),
            "an unclipped echo: {} bytes",
            text.len()
        );
        assert!(text.len() < 2_000, "{} bytes", text.len());
        assert!(text.contains("(30000 characters)"), "{text}");
        p
    };
    // A value the handler echoes.
    let mut batch = json_batch("c", 1, 5);
    batch["measurements"][0]["rail_side"] = json!(v);
    let r = s
        .upload("application/json", &serde_json::to_vec(&batch).unwrap())
        .await;
    check(&r, 422);
    // A value serde echoes ("invalid type: string ...").
    let mut batch = json_batch("c", 1, 5);
    batch["measurements"][0]["sample_interval_mm"] = json!(v);
    let r = s
        .upload("application/json", &serde_json::to_vec(&batch).unwrap())
        .await;
    check(&r, 422);
    // A CSV number that is not one.
    let mut csv_body = String::from(HEADER);
    csv_body.push_str(&format!("c1,w,2026-01-01T00:00:00Z,,,{v},0\n"));
    check(&s.upload("text/csv", csv_body.as_bytes()).await, 422);
    // Query values and names.
    let r = s
        .get(&format!(
            "/api/v1/measurements/nope/history?speed_kmh=100&direction={v}"
        ))
        .await;
    check(&r, 422);
    check(
        &s.get(&format!("/api/v1/export/welds.csv?measurements={v}"))
            .await,
        400,
    );
    let p = check(
        &s.get(&format!("/api/v1/export/welds.csv?{v}=1")).await,
        400,
    );
    assert!(errors(&p)[0]["field"]
        .as_str()
        .unwrap()
        .ends_with("(30000 characters)"));
    check(
        &s.get(&format!("/api/v1/export/welds.csv?section_id={v}"))
            .await,
        404,
    );
}

#[tokio::test]
async fn a_history_beyond_the_work_cap_is_422_and_the_default_fits() {
    let s = live(|_| {}).await;
    // The longest accepted profile: 5 m at 0.5 mm, 10 001 samples.
    let n = 10_001;
    let heights: Vec<f64> = (0..n)
        .map(|i| -0.2 * (-((i as f64 - 5000.0) / 60.0).powi(2)).exp())
        .collect();
    let batch = json!({"measurements": [{
        "measurement_id": "long-1", "weld_id": "w", "measured_at": "2026-01-01T00:00:00Z",
        "sample_interval_mm": 0.5, "heights_mm": heights}]});
    let r = s
        .upload("application/json", &serde_json::to_vec(&batch).unwrap())
        .await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    let path = "/api/v1/measurements/long-1/history?speed_kmh=100";
    let p = problem(&s.get(&format!("{path}&points=1001")).await, 422);
    assert_eq!(errors(&p)[0]["field"], "points");
    let detail = p["detail"].as_str().unwrap();
    assert!(
        detail.contains("1001 points × 10001 samples") && detail.contains("10001000"),
        "{detail}"
    );
    assert!(detail.contains("at most 1000 points"), "{detail}");
    assert_eq!(
        problem(&s.get(&format!("{path}&points=20000")).await, 422)["errors"][0]["field"],
        "points"
    );
    // The default (1 000 points) is within the cap for every accepted profile.
    let r = s.get(path).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["force_kn"].as_array().map(Vec::len), Some(1000));
}
