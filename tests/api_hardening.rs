//! Hardening of the service edge: a table of bad requests, each of which must be a 4xx
//! `application/problem+json` answer with a non-empty `detail`, documented in openapi.yaml,
//! and must leave the stored data exactly as it was; plus a deterministic fuzz loop of
//! mutated JSON, CSV and RAILPROF bodies (fixed seed) that must never get a 5xx.

mod common;

use axum::body::Body;
use axum::http::{HeaderValue, Request};
use common::{json_batch, Resp};
use http_body_util::BodyExt;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use tower::ServiceExt;
use weldforce::api;
use weldforce::store::tokens::Scope;

/// Most measurements per batch in these tests (small, so "over the maximum" is cheap).
const MAX_BATCH: usize = 5;
/// Body limit in these tests (small, so 413 is cheap).
const BODY_LIMIT: usize = 256 * 1024;

/// Who sends a request.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Who {
    Nobody,
    Admin,
    Ingest,
    Read,
    Revoked,
}

/// The shared harness plus a revoked admin token.
struct App {
    base: common::App,
    revoked: String,
}

impl std::ops::Deref for App {
    type Target = common::App;
    fn deref(&self) -> &common::App {
        &self.base
    }
}

impl App {
    async fn new() -> App {
        let base = common::App::with(|c| {
            c.max_batch_measurements = MAX_BATCH;
            c.body_limit_bytes = BODY_LIMIT;
        })
        .await;
        let revoked = api::create_token(&base.state, Scope::Admin).await.unwrap();
        let id = revoked.split('_').nth(1).unwrap().to_string();
        assert!(weldforce::store::tokens::revoke(&base.state.db, &id)
            .await
            .unwrap());
        App { base, revoked }
    }

    fn token(&self, who: Who) -> Option<&str> {
        match who {
            Who::Nobody => None,
            Who::Admin => Some(&self.admin),
            Who::Ingest => Some(&self.ingest),
            Who::Read => Some(&self.read),
            Who::Revoked => Some(&self.revoked),
        }
    }

    async fn send(
        &self,
        method: &str,
        path: &str,
        who: Who,
        content_type: Option<&str>,
        body: Vec<u8>,
        extra: &[(&str, HeaderValue)],
    ) -> Resp {
        self.base
            .send(method, path, self.token(who), content_type, body, extra)
            .await
    }

    /// Row counts of every table and the stored sections, to prove nothing changed.
    async fn snapshot(&self) -> Vec<String> {
        let mut out = Vec::new();
        for t in [
            "sections",
            "measurements",
            "results",
            "jobs",
            "tasks",
            "tokens",
        ] {
            let (n,): (i64,) = self
                .state
                .db
                .fetch_one_as(&format!("SELECT COUNT(*) FROM {t}"))
                .await
                .unwrap();
            out.push(format!("{t}={n}"));
        }
        let rows: Vec<(String, String, f64, String, String, String, String)> = self
            .state
            .db
            .fetch_all_as(
                "SELECT section_id, name, line_speed_kmh, rail, vehicle, track, updated_at \
                 FROM sections ORDER BY section_id",
            )
            .await
            .unwrap();
        out.extend(rows.into_iter().map(|r| format!("{r:?}")));
        let rows: Vec<(String, Option<String>)> = self
            .state
            .db
            .fetch_all_as("SELECT token_id, revoked_at FROM tokens ORDER BY token_id")
            .await
            .unwrap();
        out.extend(rows.into_iter().map(|r| format!("{r:?}")));
        out
    }

    async fn section(&self, id: &str, line_speed_kmh: f64) {
        let body = json!({"section_id": id, "name": format!("Section {id}"),
                          "line_speed_kmh": line_speed_kmh, "rail": "54E1"});
        let r = self
            .send(
                "POST",
                "/api/v1/sections",
                Who::Admin,
                Some("application/json"),
                serde_json::to_vec(&body).unwrap(),
                &[],
            )
            .await;
        assert_eq!(r.status, 201, "{}", r.text());
    }

    async fn upload_json(&self, section: &str, batch: &Value) -> Resp {
        self.send(
            "POST",
            &format!("/api/v1/sections/{section}/measurements"),
            Who::Ingest,
            Some("application/json"),
            serde_json::to_vec(batch).unwrap(),
            &[],
        )
        .await
    }
}

/// Checks that an answer is a documented problem document of `status`.
fn assert_problem(app: &App, method: &str, path: &str, r: &Resp, what: &str) {
    assert_eq!(
        r.header("content-type"),
        Some("application/problem+json"),
        "{what}: content type of {} {}",
        r.status,
        r.text()
    );
    let p = r.json();
    assert_eq!(p["status"].as_u64(), Some(r.status as u64), "{what}");
    assert!(
        !p["detail"].as_str().unwrap_or("").trim().is_empty(),
        "{what}: empty detail: {}",
        r.text()
    );
    assert!(p["type"].as_str().is_some() && p["title"].as_str().is_some());
    // Unknown routes and methods are, by definition, not in the spec.
    let routed = !(what == "unknown route" || what == "wrong method");
    let documented =
        app.spec
            .check_response(method, path, r.status, r.header("content-type"), &r.body);
    if let (true, Err(e)) = (routed, documented) {
        panic!("{what}: {e}");
    }
}

/// One bad request of the table.
struct Case {
    what: &'static str,
    method: &'static str,
    path: String,
    who: Who,
    content_type: Option<&'static str>,
    body: Vec<u8>,
    extra: Vec<(&'static str, HeaderValue)>,
    status: u16,
}

fn case(
    what: &'static str,
    method: &'static str,
    path: &str,
    who: Who,
    content_type: Option<&'static str>,
    body: impl Into<Vec<u8>>,
    status: u16,
) -> Case {
    Case {
        what,
        method,
        path: path.to_string(),
        who,
        content_type,
        body: body.into(),
        extra: Vec::new(),
        status,
    }
}

fn with_header(mut c: Case, name: &'static str, value: &[u8]) -> Case {
    c.extra
        .push((name, HeaderValue::from_bytes(value).unwrap()));
    c
}

/// A valid one-item JSON batch with `id`, changed by `f`.
fn item_batch(id: &str, f: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut b = json_batch(id, 1, 42);
    b["measurements"][0]["measurement_id"] = json!(id);
    f(&mut b["measurements"][0]);
    serde_json::to_vec(&b).unwrap()
}

/// A valid long-format CSV of `ids` (each 101 samples at 5 mm).
fn csv(ids: &[&str]) -> String {
    let mut s =
        String::from("measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n");
    for m in ids {
        for i in 0..101 {
            let x = -250.0 + 5.0 * i as f64;
            let z = -0.2 * (-(x / 30.0f64).powi(2)).exp();
            s.push_str(&format!(
                "{m},w-{m},2026-05-01T08:30:00Z,12.5,left,{x},{z:.4}\n"
            ));
        }
    }
    s
}

/// A valid RAILPROF export (x vert hor), 121 samples at 5 mm.
fn railprof() -> String {
    let mut s = String::from("x vert hor\n");
    for i in 0..121 {
        let x = -300.0 + 5.0 * i as f64;
        let z = -0.15 * (-(x / 25.0f64).powi(2)).exp();
        s.push_str(&format!("{x} {z:.4} 0.0\n"));
    }
    s
}

const UP: &str = "/api/v1/sections/S1/measurements";
const JSON: Option<&str> = Some("application/json");
const CSV: Option<&str> = Some("text/csv");
const TEXT: Option<&str> = Some("text/plain");

fn bad_cases() -> Vec<Case> {
    use Who::*;
    let long_id = "m".repeat(10_000);
    let nested = format!("{}{}", "[".repeat(5000), "]".repeat(5000));
    let mut v = vec![
        // --- JSON uploads ---------------------------------------------------------------
        case("empty JSON body", "POST", UP, Ingest, JSON, "", 400),
        case("JSON NaN literal", "POST", UP, Ingest, JSON,
             br#"{"measurements":[{"measurement_id":"n1","weld_id":"w","measured_at":"2026-01-01T00:00:00Z","sample_interval_mm":NaN,"heights_mm":[]}]}"#.to_vec(), 400),
        case("JSON Infinity literal", "POST", UP, Ingest, JSON,
             br#"{"measurements":[{"measurement_id":"n1","weld_id":"w","measured_at":"2026-01-01T00:00:00Z","sample_interval_mm":Infinity,"heights_mm":[]}]}"#.to_vec(), 400),
        case("number beyond f64", "POST", UP, Ingest, JSON,
             String::from_utf8(item_batch("big", |m| m["sample_interval_mm"] = json!(1234.5))).unwrap()
                 .replace("1234.5", "1e400"), 400),
        case("deeply nested JSON", "POST", UP, Ingest, JSON, nested.clone(), 400),
        case("JSON null", "POST", UP, Ingest, JSON, "null", 422),
        case("JSON top-level array", "POST", UP, Ingest, JSON, "[1,2]", 422),
        case("measurements not an array", "POST", UP, Ingest, JSON, r#"{"measurements": 5}"#, 422),
        case("unknown top-level field", "POST", UP, Ingest, JSON, r#"{"measurements": [], "x": 1}"#, 422),
        case("empty batch", "POST", UP, Ingest, JSON, r#"{"measurements": []}"#, 422),
        case("unknown item field", "POST", UP, Ingest, JSON, item_batch("u1", |m| m["colour"] = json!("red")), 422),
        case("missing heights", "POST", UP, Ingest, JSON, item_batch("u2", |m| { m.as_object_mut().unwrap().remove("heights_mm"); }), 422),
        case("empty heights", "POST", UP, Ingest, JSON, item_batch("u3", |m| m["heights_mm"] = json!([])), 422),
        case("too few heights", "POST", UP, Ingest, JSON, item_batch("u4", |m| m["heights_mm"] = json!([0.0, 0.1, 0.0])), 422),
        case("too many heights", "POST", UP, Ingest, JSON, item_batch("u5", |m| m["heights_mm"] = json!(vec![0.0; 20_001])), 422),
        case("height over 20 mm", "POST", UP, Ingest, JSON, item_batch("u6", |m| m["heights_mm"][7] = json!(1e308)), 422),
        case("height a string", "POST", UP, Ingest, JSON, item_batch("u7", |m| m["heights_mm"][7] = json!("0.1")), 422),
        case("negative interval", "POST", UP, Ingest, JSON, item_batch("u8", |m| m["sample_interval_mm"] = json!(-5.0)), 422),
        case("zero interval", "POST", UP, Ingest, JSON, item_batch("u9", |m| m["sample_interval_mm"] = json!(0)), 422),
        case("huge interval", "POST", UP, Ingest, JSON, item_batch("u10", |m| m["sample_interval_mm"] = json!(1e300)), 422),
        case("profile over 5 m", "POST", UP, Ingest, JSON, item_batch("u11", |m| m["heights_mm"] = json!(vec![0.0; 2000])), 422),
        case("empty measurement_id", "POST", UP, Ingest, JSON, item_batch("u12", |m| m["measurement_id"] = json!("")), 422),
        case("very long measurement_id", "POST", UP, Ingest, JSON, item_batch("u13", |m| m["measurement_id"] = json!(long_id)), 422),
        case("measurement_id with a slash", "POST", UP, Ingest, JSON, item_batch("u14", |m| m["measurement_id"] = json!("a/b")), 422),
        case("measurement_id a number", "POST", UP, Ingest, JSON, item_batch("u15", |m| m["measurement_id"] = json!(17)), 422),
        case("empty weld_id", "POST", UP, Ingest, JSON, item_batch("u16", |m| m["weld_id"] = json!("")), 422),
        case("weld_id with a control character", "POST", UP, Ingest, JSON, item_batch("u17", |m| m["weld_id"] = json!("w\u{0}1")), 422),
        case("bad measured_at", "POST", UP, Ingest, JSON, item_batch("u18", |m| m["measured_at"] = json!("yesterday")), 422),
        case("measured_at in 1900", "POST", UP, Ingest, JSON, item_batch("u19", |m| m["measured_at"] = json!("1900-01-01T00:00:00Z")), 422),
        case("huge position_km", "POST", UP, Ingest, JSON, item_batch("u20", |m| m["position_km"] = json!(1e300)), 422),
        case("bad rail_side", "POST", UP, Ingest, JSON, item_batch("u21", |m| m["rail_side"] = json!("middle")), 422),
        case("huge x0_mm", "POST", UP, Ingest, JSON, item_batch("u22", |m| m["x0_mm"] = json!(-1e300)), 422),
        case("wrong content type", "POST", UP, Ingest, Some("application/xml"), "<m/>", 415),
        case("missing content type", "POST", UP, Ingest, None, item_batch("u23", |_| {}), 415),
        case("problem+json content type", "POST", UP, Ingest, Some("application/problem+json"), item_batch("u24", |_| {}), 415),
        case("unknown section", "POST", "/api/v1/sections/nope/measurements", Ingest, JSON, item_batch("u25", |_| {}), 404),
        // --- CSV uploads ---------------------------------------------------------------
        case("empty CSV", "POST", UP, Ingest, CSV, "", 422),
        case("CSV header only", "POST", UP, Ingest, CSV, "measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n", 422),
        case("CSV missing column", "POST", UP, Ingest, CSV, csv(&["c1"]).replacen(",z_mm", ",height", 1), 422),
        case("CSV ragged row", "POST", UP, Ingest, CSV, { let mut s = csv(&["c2"]); s.push_str("c2,w-c2,2026-05-01T08:30:00Z,12.5\n"); s }, 422),
        case("CSV non-numeric z", "POST", UP, Ingest, CSV, csv(&["c3"]).replacen(",-0.0000\n", ",abc\n", 1), 422),
        case("CSV NaN z", "POST", UP, Ingest, CSV, csv(&["c4"]).replacen(",-0.0000\n", ",NaN\n", 1), 422),
        case("CSV infinite x", "POST", UP, Ingest, CSV, csv(&["c5"]).replacen(",-250,", ",inf,", 1), 422),
        case("CSV mixed metadata within one measurement", "POST", UP, Ingest, CSV, csv(&["c6"]).replacen("c6,w-c6,", "c6,w-other,", 1), 422),
        case("CSV x decreasing", "POST", UP, Ingest, CSV, csv(&["c7"]).replacen(",-245,", ",-260,", 1), 422),
        case("CSV too few samples", "POST", UP, Ingest, CSV, csv(&["c8"]).lines().take(5).collect::<Vec<_>>().join("\n"), 422),
        case("CSV too many measurements", "POST", UP, Ingest, CSV, csv(&["d1", "d2", "d3", "d4", "d5", "d6"]), 422),
        case("CSV not UTF-8", "POST", UP, Ingest, CSV, vec![0xff, 0xfe, 0x00, 0x41], 400),
        case("CSV bad position", "POST", UP, Ingest, CSV, csv(&["c9"]).replace(",12.5,", ",1e999,"), 422),
        // --- RAILPROF uploads ----------------------------------------------------------
        case("RAILPROF without query parameters", "POST", UP, Ingest, TEXT, railprof(), 422),
        case("RAILPROF with a bad date", "POST", &format!("{UP}?measurement_id=r1&weld_id=w&measured_at=soon"), Ingest, TEXT, railprof(), 422),
        case("RAILPROF with a non-numeric position", "POST", &format!("{UP}?measurement_id=r1&weld_id=w&measured_at=2026-01-01T00:00:00Z&position_km=abc"), Ingest, TEXT, railprof(), 400),
        case("RAILPROF with an infinite position", "POST", &format!("{UP}?measurement_id=r1&weld_id=w&measured_at=2026-01-01T00:00:00Z&position_km=inf"), Ingest, TEXT, railprof(), 422),
        case("RAILPROF with an empty id", "POST", &format!("{UP}?measurement_id=&weld_id=w&measured_at=2026-01-01T00:00:00Z"), Ingest, TEXT, railprof(), 422),
        case("RAILPROF garbage", "POST", &format!("{UP}?measurement_id=r2&weld_id=w&measured_at=2026-01-01T00:00:00Z"), Ingest, TEXT, "hello world\nthis is not a profile\n", 422),
        case("RAILPROF empty", "POST", &format!("{UP}?measurement_id=r3&weld_id=w&measured_at=2026-01-01T00:00:00Z"), Ingest, TEXT, "", 422),
        // --- authentication and scopes -------------------------------------------------
        case("upload without a token", "POST", UP, Nobody, JSON, item_batch("a1", |_| {}), 401),
        case("upload with a read token", "POST", UP, Read, JSON, item_batch("a2", |_| {}), 403),
        case("upload with a revoked token", "POST", UP, Revoked, JSON, item_batch("a3", |_| {}), 401),
        case("read without a token", "GET", "/api/v1/sections", Nobody, None, "", 401),
        case("read with an ingest token", "GET", "/api/v1/sections", Ingest, None, "", 403),
        case("read with a revoked token", "GET", "/api/v1/sections", Revoked, None, "", 401),
        case("admin with a read token", "POST", "/api/v1/sections", Read, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80}"#, 403),
        case("tokens with an ingest token", "GET", "/api/v1/tokens", Ingest, None, "", 403),
        // --- sections ------------------------------------------------------------------
        case("section: empty body", "POST", "/api/v1/sections", Admin, JSON, "", 400),
        case("section: truncated JSON", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"#, 400),
        case("section: text/plain", "POST", "/api/v1/sections", Admin, TEXT, r#"{"section_id":"X","name":"x","line_speed_kmh":80}"#, 415),
        case("section: no content type", "POST", "/api/v1/sections", Admin, None, r#"{"section_id":"X","name":"x","line_speed_kmh":80}"#, 415),
        case("section: duplicate id", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"S1","name":"x","line_speed_kmh":80}"#, 409),
        case("section: negative line speed", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":-80}"#, 422),
        case("section: huge line speed", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":1e300}"#, 422),
        case("section: line speed a string", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":"fast"}"#, 422),
        case("section: empty name", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"","line_speed_kmh":80}"#, 422),
        case("section: empty id", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"","name":"x","line_speed_kmh":80}"#, 422),
        case("section: unknown field", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80,"gauge_mm":1435}"#, 422),
        case("section: unknown rail", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80,"rail":"UIC99"}"#, 422),
        case("section: negative stiffness", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80,"track":{"support_stiffness_n_per_m2":-5e7}}"#, 422),
        case("section: absurd wheel load", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80,"vehicle":{"wheel_load_n":1e300}}"#, 422),
        case("section: track not an object", "POST", "/api/v1/sections", Admin, JSON, r#"{"section_id":"X","name":"x","line_speed_kmh":80,"track":7}"#, 422),
        // --- PATCH: nothing may change or be queued ------------------------------------
        case("patch: negative line speed", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"line_speed_kmh":-1}"#, 422),
        case("patch: valid name with a bad speed", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"name":"new","line_speed_kmh":9999}"#, 422),
        case("patch: valid speed with a bad parameter", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"line_speed_kmh":120,"vehicle":{"wheel_mass_kg":-1}}"#, 422),
        case("patch: valid speed with a bad rail", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"line_speed_kmh":120,"rail":"XX"}"#, 422),
        case("patch: unknown field", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"line_speed_kmh":120,"colour":"red"}"#, 422),
        case("patch: empty name", "PATCH", "/api/v1/sections/S1", Admin, JSON, r#"{"name":""}"#, 422),
        case("patch: empty body", "PATCH", "/api/v1/sections/S1", Admin, JSON, "", 400),
        case("patch: wrong content type", "PATCH", "/api/v1/sections/S1", Admin, TEXT, r#"{"line_speed_kmh":120}"#, 415),
        case("patch: read token", "PATCH", "/api/v1/sections/S1", Read, JSON, r#"{"line_speed_kmh":120}"#, 403),
        case("patch: unknown section", "PATCH", "/api/v1/sections/nope", Admin, JSON, r#"{"line_speed_kmh":120}"#, 404),
        // --- weld list -----------------------------------------------------------------
        case("welds: speed not computed", "GET", "/api/v1/sections/S1/welds?speed_kmh=123", Read, None, "", 422),
        case("welds: NaN speed", "GET", "/api/v1/sections/S1/welds?speed_kmh=NaN", Read, None, "", 422),
        case("welds: text speed", "GET", "/api/v1/sections/S1/welds?speed_kmh=fast", Read, None, "", 400),
        case("welds: bad sort", "GET", "/api/v1/sections/S1/welds?sort=-rowid", Read, None, "", 422),
        case("welds: SQL in sort", "GET", "/api/v1/sections/S1/welds?sort=qi;DROP%20TABLE%20results", Read, None, "", 422),
        case("welds: infinite qi_gt", "GET", "/api/v1/sections/S1/welds?qi_gt=inf", Read, None, "", 422),
        case("welds: bad contact_loss", "GET", "/api/v1/sections/S1/welds?contact_loss=maybe", Read, None, "", 400),
        case("welds: limit 0", "GET", "/api/v1/sections/S1/welds?limit=0", Read, None, "", 422),
        case("welds: limit over 1000", "GET", "/api/v1/sections/S1/welds?limit=5000", Read, None, "", 422),
        case("welds: negative limit", "GET", "/api/v1/sections/S1/welds?limit=-1", Read, None, "", 422),
        case("welds: tampered cursor", "GET", "/api/v1/sections/S1/welds?cursor=zz", Read, None, "", 422),
        case("welds: negative cursor", "GET", "/api/v1/sections/S1/welds?cursor=o-5", Read, None, "", 422),
        case("welds: overflowing cursor", "GET", "/api/v1/sections/S1/welds?cursor=o7fffffffffffffff", Read, None, "", 422),
        case("welds: cursor beyond i64", "GET", "/api/v1/sections/S1/welds?cursor=offffffffffffffffffff", Read, None, "", 422),
        case("sections: overflowing cursor", "GET", "/api/v1/sections?cursor=o7fffffffffffffff", Read, None, "", 422),
        case("welds: unknown section", "GET", "/api/v1/sections/nope/welds", Read, None, "", 404),
        // --- measurements, histories, jobs ---------------------------------------------
        case("measurement: unknown", "GET", "/api/v1/measurements/nope", Read, None, "", 404),
        case("history: no speed", "GET", "/api/v1/measurements/m-0/history", Read, None, "", 422),
        case("history: speed too low", "GET", "/api/v1/measurements/m-0/history?speed_kmh=5", Read, None, "", 422),
        case("history: negative speed", "GET", "/api/v1/measurements/m-0/history?speed_kmh=-140", Read, None, "", 422),
        case("history: NaN speed", "GET", "/api/v1/measurements/m-0/history?speed_kmh=NaN", Read, None, "", 422),
        case("history: bad direction", "GET", "/api/v1/measurements/m-0/history?speed_kmh=140&direction=sideways", Read, None, "", 422),
        case("history: one point", "GET", "/api/v1/measurements/m-0/history?speed_kmh=140&points=1", Read, None, "", 422),
        case("history: negative points", "GET", "/api/v1/measurements/m-0/history?speed_kmh=140&points=-1", Read, None, "", 400),
        case("history: huge points", "GET", "/api/v1/measurements/m-0/history?speed_kmh=140&points=99999999999999999999999", Read, None, "", 400),
        case("history: unknown measurement", "GET", "/api/v1/measurements/nope/history?speed_kmh=140", Read, None, "", 404),
        case("job: unknown", "GET", "/api/v1/jobs/job_nope", Read, None, "", 404),
        // --- tokens --------------------------------------------------------------------
        case("token: unknown scope", "POST", "/api/v1/tokens", Admin, JSON, r#"{"scope":"root"}"#, 422),
        case("token: missing scope", "POST", "/api/v1/tokens", Admin, JSON, r#"{"name":"x"}"#, 422),
        case("token: unknown field", "POST", "/api/v1/tokens", Admin, JSON, r#"{"scope":"read","expires":"never"}"#, 422),
        case("token: long name", "POST", "/api/v1/tokens", Admin, JSON, format!(r#"{{"scope":"read","name":"{}"}}"#, "n".repeat(201)), 422),
        case("welds: misspelt filter", "GET", "/api/v1/sections/S1/welds?force_gt=50", Read, None, "", 400),
        case("sections: unknown parameter", "GET", "/api/v1/sections?page=2", Read, None, "", 400),
        case("history: misspelt speed", "GET", "/api/v1/measurements/m-0/history?speed=140", Read, None, "", 400),
        case("RAILPROF with a misspelt parameter", "POST", &format!("{UP}?measurement_id=r4&weld_id=w&measured_at=2026-01-01T00:00:00Z&rail_sid=left"), Ingest, TEXT, railprof(), 400),
        case("token: body over the limit", "POST", "/api/v1/tokens", Admin, JSON, vec![b' '; BODY_LIMIT + 1], 413),
        case("token: revoke unknown", "DELETE", "/api/v1/tokens/0000", Admin, None, "", 404),
        // --- routing -------------------------------------------------------------------
        case("unknown route", "GET", "/api/v1/nothing", Read, None, "", 404),
        case("wrong method", "DELETE", "/api/v1/sections", Admin, None, "", 405),
        case("body over the limit", "POST", UP, Ingest, JSON, vec![b' '; BODY_LIMIT + 1], 413),
        case("CSV over the limit", "POST", UP, Ingest, CSV, vec![b'a'; BODY_LIMIT + 1], 413),
    ];
    // Batches: over the maximum, repeated ids with other content.
    v.push(case(
        "batch over the maximum",
        "POST",
        UP,
        Ingest,
        JSON,
        serde_json::to_vec(&json_batch("over", MAX_BATCH + 1, 3)).unwrap(),
        422,
    ));
    let mut rep = json_batch("rep", 2, 4);
    rep["measurements"][1]["measurement_id"] = json!("rep-0");
    v.push(case(
        "repeated id with other content in one batch",
        "POST",
        UP,
        Ingest,
        JSON,
        serde_json::to_vec(&rep).unwrap(),
        422,
    ));
    let mut conflict = json_batch("m", 1, 99);
    conflict["measurements"][0]["measurement_id"] = json!("m-0");
    v.push(case(
        "stored id with other content",
        "POST",
        UP,
        Ingest,
        JSON,
        serde_json::to_vec(&conflict).unwrap(),
        409,
    ));
    v.push(case(
        "CSV with a stored id and other content",
        "POST",
        UP,
        Ingest,
        CSV,
        csv(&["m-0"]),
        409,
    ));
    // Malformed Authorization headers and cookies.
    let sections = "/api/v1/sections";
    for (what, value) in [
        ("Bearer without a token", b"Bearer".as_slice()),
        ("Bearer with an empty token", b"Bearer "),
        ("Bearer with blanks only", b"Bearer    "),
        ("Basic auth", b"Basic dXNlcjpwYXNz"),
        ("a bare token", b"wf_00_00"),
        ("a non-ASCII header", b"Bearer wf_\xff\xfe_00"),
        (
            "a well-shaped unknown token",
            b"Bearer wf_0123456789abcdef_00ff",
        ),
        ("a huge token", &[b'a'; 8000]),
    ] {
        v.push(with_header(
            case(what, "GET", sections, Nobody, None, "", 401),
            "authorization",
            value,
        ));
    }
    v.push(with_header(
        case(
            "admin cookie on a write",
            "POST",
            sections,
            Nobody,
            JSON,
            r#"{"section_id":"X","name":"x","line_speed_kmh":80}"#,
            401,
        ),
        "cookie",
        b"weldforce_token=PLACEHOLDER_ADMIN",
    ));
    v.push(with_header(
        with_header(
            case(
                "valid read cookie with a bad header",
                "GET",
                sections,
                Nobody,
                None,
                "",
                401,
            ),
            "cookie",
            b"weldforce_token=PLACEHOLDER_READ",
        ),
        "authorization",
        b"Bearer wf_00_00",
    ));
    v.push(with_header(
        case("a garbage cookie", "GET", sections, Nobody, None, "", 401),
        "cookie",
        b"weldforce_token=not-a-token",
    ));
    v
}

#[tokio::test]
async fn bad_requests_are_4xx_problems_and_change_nothing() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let r = app.upload_json("S1", &json_batch("m", 2, 7)).await;
    assert_eq!(r.status, 202, "{}", r.text());
    let cases = bad_cases();
    assert!(cases.len() > 120, "{} cases", cases.len());
    // The dashboard cookie carries a server-side session id, never a token: real sessions.
    let session_of = |token: String| {
        let db = app.state.db.clone();
        async move {
            let info = weldforce::store::tokens::verify(&db, &token)
                .await
                .unwrap()
                .expect("the token is valid");
            weldforce::store::sessions::create(&db, &info, Duration::from_secs(600))
                .await
                .unwrap()
        }
    };
    let admin_session = session_of(app.admin.clone()).await;
    let read_session = session_of(app.read.clone()).await;
    let before = app.snapshot().await;
    for mut c in cases {
        for (_, v) in c.extra.iter_mut() {
            let s = String::from_utf8_lossy(v.as_bytes()).to_string();
            if s.contains("PLACEHOLDER") {
                let s = s
                    .replace("PLACEHOLDER_ADMIN", &admin_session)
                    .replace("PLACEHOLDER_READ", &read_session);
                *v = HeaderValue::from_str(&s).unwrap();
            }
        }
        let r = app
            .send(c.method, &c.path, c.who, c.content_type, c.body, &c.extra)
            .await;
        assert_eq!(r.status, c.status, "{}: {}", c.what, r.text());
        assert_problem(&app, c.method, &c.path, &r, c.what);
        if r.status == 401 {
            // A challenge tells clients how to authenticate.
            let again = app
                .send(c.method, &c.path, c.who, c.content_type, vec![], &c.extra)
                .await;
            assert!(again.status == 401 || again.status == 400 || again.status == 415);
        }
        assert_eq!(
            app.snapshot().await,
            before,
            "{} changed stored data",
            c.what
        );
    }
    // The service still works after all of that.
    let r = app.upload_json("S1", &json_batch("after", 1, 8)).await;
    assert_eq!(r.status, 202, "{}", r.text());
}

#[tokio::test]
async fn conflicts_name_the_item_of_the_batch_and_error_lists_are_bounded() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    assert_eq!(
        app.upload_json("S1", &json_batch("m", 1, 7)).await.status,
        202
    );
    // [x-0, x-0 again (identical, collapses), m-0 with other content]: the conflict is item 2.
    let mut b = json_batch("x", 1, 5);
    let first = b["measurements"][0].clone();
    let mut other = json_batch("m", 1, 6)["measurements"][0].clone();
    other["measurement_id"] = json!("m-0");
    b["measurements"] = json!([first.clone(), first, other]);
    let r = app.upload_json("S1", &b).await;
    assert_eq!(r.status, 409, "{}", r.text());
    let p = r.json();
    assert_eq!(p["errors"][0]["index"], 2, "{p}");
    // A CSV with many bad rows gets a bounded list of errors, and says how many there were.
    let mut csv_text =
        String::from("measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n");
    for i in 0..30_000 {
        csv_text.push_str(&format!("c1,w,2026-01-01T00:00:00Z,1,left,{i},x\n"));
    }
    let app2 = {
        let dir = tempfile::tempdir().unwrap();
        let state = api::test_state(&dir.path().join("b.db")).await.unwrap();
        (dir, state)
    };
    let admin = api::create_token(&app2.1, Scope::Admin).await.unwrap();
    let router = weldforce::web::router(app2.1.clone());
    let send = |method: &str, path: &str, ct: &str, body: Vec<u8>| {
        Request::builder()
            .method(method)
            .uri(path)
            .header("authorization", format!("Bearer {admin}"))
            .header("content-type", ct)
            .body(Body::from(body))
            .unwrap()
    };
    let r = router
        .clone()
        .oneshot(send(
            "POST",
            "/api/v1/sections",
            "application/json",
            br#"{"section_id":"S1","name":"x","line_speed_kmh":100}"#.to_vec(),
        ))
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let r = router
        .oneshot(send("POST", UP, "text/csv", csv_text.into_bytes()))
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let body = r.into_body().collect().await.unwrap().to_bytes();
    assert!(body.len() < 3_000_000, "{} bytes of errors", body.len());
    let p: Value = serde_json::from_slice(&body).unwrap();
    let n = p["errors"].as_array().unwrap().len();
    assert!((1..=10_000).contains(&n), "{n} errors listed");
    assert!(
        p["detail"].as_str().unwrap().contains("30000"),
        "{}",
        p["detail"]
    );
}

/// Model parameters at the corners of the accepted ranges: each section is created (201)
/// or refused (422), never a 5xx, and within a bounded time.
#[tokio::test]
async fn extreme_parameters_are_accepted_or_refused_never_5xx() {
    let app = App::new().await;
    let lows = json!({
        "track": {"bending_stiffness_n_m2": 1e4, "rail_mass_kg_per_m": 5.0, "support_stiffness_n_per_m2": 1e5},
        "vehicle": {"wheel_load_n": 1e3, "wheel_radius_m": 0.1, "railhead_radius_m": 0.05,
                    "wheel_mass_kg": 10.0, "primary_stiffness_n_per_m": 1e3, "hertz_stiffness_n_per_m": 1e7}});
    let highs = json!({
        "track": {"bending_stiffness_n_m2": 1e9, "rail_mass_kg_per_m": 500.0, "support_stiffness_n_per_m2": 1e11},
        "vehicle": {"wheel_load_n": 1e6, "wheel_radius_m": 2.0, "railhead_radius_m": 5.0,
                    "wheel_mass_kg": 1e5, "primary_stiffness_n_per_m": 1e10, "hertz_stiffness_n_per_m": 1e12}});
    let slow = json!({
        "track": {"bending_stiffness_n_m2": 1e9, "rail_mass_kg_per_m": 500.0, "support_stiffness_n_per_m2": 1e5},
        "vehicle": {"wheel_mass_kg": 1e5, "primary_stiffness_n_per_m": 1e3}});
    let stiff = json!({
        "track": {"bending_stiffness_n_m2": 1e4, "rail_mass_kg_per_m": 5.0, "support_stiffness_n_per_m2": 1e11},
        "vehicle": {"wheel_mass_kg": 10.0, "hertz_stiffness_n_per_m": 1e12}});
    for (i, p) in [lows, highs, slow, stiff].into_iter().enumerate() {
        for speed in [10.0, 400.0] {
            let id = format!("E{i}-{speed}");
            let mut body = p.clone();
            body["section_id"] = json!(id);
            body["name"] = json!("extreme");
            body["line_speed_kmh"] = json!(speed);
            let start = Instant::now();
            let r = app
                .send(
                    "POST",
                    "/api/v1/sections",
                    Who::Admin,
                    JSON,
                    serde_json::to_vec(&body).unwrap(),
                    &[],
                )
                .await;
            let took = start.elapsed();
            assert!(
                r.status == 201 || r.status == 422,
                "{id}: {} {}",
                r.status,
                r.text()
            );
            if r.status == 422 {
                assert_problem(&app, "POST", "/api/v1/sections", &r, &id);
            }
            assert!(took < Duration::from_secs(20), "{id} took {took:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Deterministic fuzzing

/// Mutates `bytes` in place in one of several byte-level ways.
fn mutate_bytes(rng: &mut Pcg64, bytes: &mut Vec<u8>) {
    if bytes.is_empty() {
        bytes.push(rng.random());
        return;
    }
    match rng.random_range(0..6) {
        0 => {
            let at = rng.random_range(0..bytes.len());
            bytes.truncate(at);
        }
        1 => {
            for _ in 0..rng.random_range(1..8) {
                let at = rng.random_range(0..bytes.len());
                bytes[at] ^= 1 << rng.random_range(0..8);
            }
        }
        2 => {
            let at = rng.random_range(0..bytes.len());
            let junk: &[u8] = [
                b"\"".as_slice(),
                b",",
                b"]",
                b"}",
                b"\n",
                b"\0",
                b"\xff",
                b"-1e999",
                b"NaN",
                b"\r\n",
                b"  ",
            ][rng.random_range(0..11)];
            bytes.splice(at..at, junk.iter().copied());
        }
        3 => {
            let a = rng.random_range(0..bytes.len());
            let b = rng.random_range(a..bytes.len());
            bytes.drain(a..b);
        }
        4 => {
            let a = rng.random_range(0..bytes.len());
            let b = rng.random_range(a..bytes.len().min(a + 200));
            let chunk = bytes[a..b].to_vec();
            bytes.splice(a..a, chunk);
        }
        _ => {
            let at = rng.random_range(0..bytes.len());
            bytes[at] = rng.random();
        }
    }
}

/// A value of another type (or an absurd one) for structural JSON mutations.
fn odd_value(rng: &mut Pcg64) -> Value {
    match rng.random_range(0..12) {
        0 => Value::Null,
        1 => json!(true),
        2 => json!("text"),
        3 => json!(""),
        4 => json!(-1),
        5 => json!(0),
        6 => json!(1e308),
        7 => json!(-1e308),
        8 => json!([]),
        9 => json!({}),
        10 => json!("x".repeat(300)),
        _ => json!([1, "a", null]),
    }
}

/// Mutates a JSON value structurally: drop, retype or duplicate a random field or element.
fn mutate_json(rng: &mut Pcg64, v: &mut Value) {
    match v {
        Value::Object(map) if !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let k = &keys[rng.random_range(0..keys.len())];
            match rng.random_range(0..4) {
                0 => {
                    map.remove(k);
                }
                1 => {
                    map.insert(k.clone(), odd_value(rng));
                }
                2 => {
                    map.insert(format!("{k}_extra"), odd_value(rng));
                }
                _ => {
                    if let Some(inner) = map.get_mut(k) {
                        mutate_json(rng, inner);
                    }
                }
            }
        }
        Value::Array(a) if !a.is_empty() => {
            let i = rng.random_range(0..a.len());
            match rng.random_range(0..4) {
                0 => {
                    a.remove(i);
                }
                1 => a[i] = odd_value(rng),
                2 => {
                    let x = a[i].clone();
                    a.push(x);
                }
                _ => mutate_json(rng, &mut a[i]),
            }
        }
        _ => *v = odd_value(rng),
    }
}

#[tokio::test]
async fn fuzzed_bodies_never_get_a_5xx_and_the_service_keeps_working() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let mut rng = Pcg64::seed_from_u64(0x5eed_2026_1214);
    let base_batch = json_batch("f", 2, 11);
    let base_csv = csv(&["fc1", "fc2"]);
    let base_rp = railprof();
    let base_section = json!({"section_id": "F1", "name": "fuzz", "line_speed_kmh": 120, "rail": "60E1",
                              "track": {"support_stiffness_n_per_m2": 4e7}, "vehicle": {"wheel_mass_kg": 900}});
    let base_patch =
        json!({"name": "fuzzed", "line_speed_kmh": 130, "vehicle": {"wheel_mass_kg": 950}});
    let rp_path = format!("{UP}?measurement_id=frp&weld_id=w&measured_at=2026-01-01T00:00:00Z&position_km=3.5&rail_side=right");
    let mut seen = std::collections::BTreeMap::<u16, usize>::new();
    for n in 0..400 {
        let (method, path, ct, body): (&str, String, &str, Vec<u8>) = match n % 5 {
            0 => {
                let mut v = base_batch.clone();
                let mut b = if rng.random_bool(0.5) {
                    for _ in 0..rng.random_range(1..4) {
                        mutate_json(&mut rng, &mut v);
                    }
                    serde_json::to_vec(&v).unwrap()
                } else {
                    serde_json::to_vec(&v).unwrap()
                };
                if rng.random_bool(0.5) {
                    mutate_bytes(&mut rng, &mut b);
                }
                ("POST", UP.to_string(), "application/json", b)
            }
            1 => {
                let mut b = base_csv.clone().into_bytes();
                for _ in 0..rng.random_range(1..4) {
                    mutate_bytes(&mut rng, &mut b);
                }
                ("POST", UP.to_string(), "text/csv", b)
            }
            2 => {
                let mut b = base_rp.clone().into_bytes();
                for _ in 0..rng.random_range(1..4) {
                    mutate_bytes(&mut rng, &mut b);
                }
                let mut path = rp_path.clone().into_bytes();
                if rng.random_bool(0.3) {
                    mutate_bytes(&mut rng, &mut path);
                }
                // Keep the path a valid URI: percent-encode whatever the mutation broke.
                let path: String = String::from_utf8_lossy(&path)
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || "/?&=-_.:".contains(c) {
                            c.to_string()
                        } else {
                            let mut buf = [0u8; 4];
                            c.encode_utf8(&mut buf)
                                .bytes()
                                .map(|b| format!("%{b:02X}"))
                                .collect()
                        }
                    })
                    .collect();
                let path = if path.starts_with(UP) {
                    path
                } else {
                    rp_path.clone()
                };
                ("POST", path, "text/plain", b)
            }
            3 => {
                let mut v = base_section.clone();
                v["section_id"] = json!(format!("F{n}"));
                for _ in 0..rng.random_range(1..3) {
                    mutate_json(&mut rng, &mut v);
                }
                let mut b = serde_json::to_vec(&v).unwrap();
                if rng.random_bool(0.3) {
                    mutate_bytes(&mut rng, &mut b);
                }
                (
                    "POST",
                    "/api/v1/sections".to_string(),
                    "application/json",
                    b,
                )
            }
            _ => {
                let mut v = base_patch.clone();
                for _ in 0..rng.random_range(1..3) {
                    mutate_json(&mut rng, &mut v);
                }
                let mut b = serde_json::to_vec(&v).unwrap();
                if rng.random_bool(0.3) {
                    mutate_bytes(&mut rng, &mut b);
                }
                (
                    "PATCH",
                    "/api/v1/sections/S1".to_string(),
                    "application/json",
                    b,
                )
            }
        };
        let who = if method == "POST" && path.starts_with(UP) {
            Who::Ingest
        } else {
            Who::Admin
        };
        let r = app.send(method, &path, who, Some(ct), body, &[]).await;
        *seen.entry(r.status).or_default() += 1;
        assert!(
            (200..500).contains(&r.status),
            "fuzz case {n} ({method} {path} {ct}) got {}: {}",
            r.status,
            r.text()
        );
        if r.status >= 400 {
            assert_problem(&app, method, &path, &r, &format!("fuzz case {n}"));
        }
    }
    // Both outcomes occurred: the mutations are neither all fatal nor all harmless.
    assert!(seen.keys().any(|s| *s < 300), "{seen:?}");
    assert!(seen.keys().any(|s| *s >= 400), "{seen:?}");
    // Nothing is half-written: every measurement has a task, every job's total is its tasks.
    let (orphans,): (i64,) = app
        .state
        .db
        .fetch_one_as(
            "SELECT COUNT(*) FROM measurements m WHERE NOT EXISTS \
             (SELECT 1 FROM tasks t WHERE t.measurement_id = m.measurement_id)",
        )
        .await
        .unwrap();
    assert_eq!(orphans, 0);
    let (bad_jobs,): (i64,) = app
        .state
        .db
        .fetch_one_as(
            "SELECT COUNT(*) FROM jobs j WHERE total != (SELECT COUNT(*) FROM tasks t WHERE t.job_id = j.job_id)",
        )
        .await
        .unwrap();
    assert_eq!(bad_jobs, 0);
    // And the service keeps working.
    let r = app.upload_json("S1", &json_batch("alive", 2, 12)).await;
    assert_eq!(r.status, 202, "{}", r.text());
    let r = app
        .send(
            "GET",
            "/api/v1/measurements/alive-0",
            Who::Read,
            None,
            vec![],
            &[],
        )
        .await;
    assert_eq!(r.status, 200, "{}", r.text());
    let r = app
        .send("GET", "/readyz", Who::Nobody, None, vec![], &[])
        .await;
    assert_eq!(r.status, 200);
    eprintln!("fuzz statuses: {seen:?}");
}

/// An upload and a parameter change queued before any worker ran: both tasks of each
/// measurement land in one claimed chunk; the job of the change must succeed (no spurious
/// errors) and the stored results must be those of the new parameters, exactly once.
#[tokio::test]
async fn a_change_queued_before_the_first_computation_ends_with_the_new_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let state = api::test_state_with(&dir.path().join("q.db"), |c| c.max_attempts = 1)
        .await
        .unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let router = weldforce::web::router(state.clone());
    let send = |method: &str, path: &str, body: Option<Value>| {
        let mut b = Request::builder()
            .method(method)
            .uri(path)
            .header("authorization", format!("Bearer {admin}"));
        let body = match body {
            Some(v) => {
                b = b.header("content-type", "application/json");
                Body::from(serde_json::to_vec(&v).unwrap())
            }
            None => Body::empty(),
        };
        b.body(body).unwrap()
    };
    let call = |req: Request<Body>| {
        let router = router.clone();
        async move {
            let r = router.oneshot(req).await.unwrap();
            let status = r.status().as_u16();
            let body = r.into_body().collect().await.unwrap().to_bytes();
            (
                status,
                serde_json::from_slice::<Value>(&body).unwrap_or(Value::Null),
            )
        }
    };
    let (s, _) = call(send(
        "POST",
        "/api/v1/sections",
        Some(json!({"section_id": "S1", "name": "x", "line_speed_kmh": 100})),
    ))
    .await;
    assert_eq!(s, 201);
    let (s, up) = call(send("POST", UP, Some(json_batch("q", 4, 21)))).await;
    assert_eq!(s, 202, "{up}");
    let (s, patched) = call(send(
        "PATCH",
        "/api/v1/sections/S1",
        Some(json!({"line_speed_kmh": 160, "vehicle": {"wheel_mass_kg": 1300}})),
    ))
    .await;
    assert_eq!(s, 200, "{patched}");
    let workers = weldforce::jobs::start_workers(&state);
    let start = Instant::now();
    let mut jobs = Vec::new();
    for job in [&up["job_id"], &patched["recompute_job_id"]] {
        let path = format!("/api/v1/jobs/{}", job.as_str().unwrap());
        loop {
            let (_, j) = call(send("GET", &path, None)).await;
            if j["status"] == "succeeded" || j["status"] == "failed" {
                jobs.push(j);
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(60), "{j}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    workers.shutdown(Duration::from_secs(10)).await;
    for j in &jobs {
        assert_eq!(j["status"], "succeeded", "{j}");
        assert_eq!(j["errors"], json!([]), "{j}");
    }
    let (_, m) = call(send("GET", "/api/v1/measurements/q-0", None)).await;
    assert_eq!(m["line_speed_kmh"], 160.0, "{m}");
    let speeds: Vec<f64> = m["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["speed_kmh"].as_f64().unwrap())
        .collect();
    assert!(
        speeds.contains(&160.0) && !speeds.contains(&100.0),
        "{speeds:?}"
    );
    let (n,): (i64,) = state
        .db
        .fetch_one_as("SELECT COUNT(*) FROM results")
        .await
        .unwrap();
    assert_eq!(n, 4 * 12);
    // Workers write results with synchronous = NORMAL on their connection and must hand it
    // back at FULL: every pooled connection syncs uploads to disk.
    let pool = state.db.sqlite().expect("an SQLite database");
    let mut held = Vec::new();
    for _ in 0..pool.size() {
        let mut c = pool.acquire().await.unwrap();
        let (sync,): (i64,) = sqlx::query_as("PRAGMA synchronous")
            .fetch_one(&mut *c)
            .await
            .unwrap();
        assert_eq!(sync, 2, "a pooled connection is not at synchronous = FULL");
        held.push(c);
    }
}

/// A database kept locked by another writer beyond the busy timeout: the upload is refused
/// with 503 and Retry-After (not a 500), nothing is stored, and it succeeds once the lock is gone.
#[tokio::test]
async fn a_locked_database_is_503_with_retry_after_and_stores_nothing() {
    use sqlx::sqlite::SqliteConnectOptions;
    use sqlx::{Connection, Executor};
    let app = App::new().await;
    if app.on_postgres() {
        eprintln!("SQLite only: the database file's write lock");
        return;
    }
    app.section("S1", 100.0).await;
    let before = app.snapshot().await;
    let path = app.db_path();
    let mut other =
        sqlx::SqliteConnection::connect_with(&SqliteConnectOptions::new().filename(&path))
            .await
            .unwrap();
    other.execute("BEGIN IMMEDIATE").await.unwrap();
    let start = Instant::now();
    let r = app.upload_json("S1", &json_batch("busy", 1, 3)).await;
    assert_eq!(r.status, 503, "{}", r.text());
    assert_problem(&app, "POST", UP, &r, "locked database");
    assert_eq!(r.header("retry-after"), Some("1"));
    assert!(start.elapsed() < Duration::from_secs(30));
    other.execute("ROLLBACK").await.unwrap();
    assert_eq!(app.snapshot().await, before);
    let r = app.upload_json("S1", &json_batch("busy", 1, 3)).await;
    assert_eq!(r.status, 202, "{}", r.text());
}
