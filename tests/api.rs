//! Service tests: in-process through `tower::ServiceExt::oneshot` on a fresh migrated
//! database each, one over a real TCP socket; every answer is validated against openapi.yaml.

mod common;

use axum::Router;
use common::{json_batch, App, Resp, Spec};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use weldforce::api;
use weldforce::store::tokens::Scope;

impl App {
    async fn section(&self, id: &str, line_speed_kmh: f64) {
        let r = self
            .json(
                "POST",
                "/api/v1/sections",
                Some(&self.admin),
                &json!({"section_id": id, "name": format!("Section {id}"), "line_speed_kmh": line_speed_kmh, "rail": "54E1"}),
            )
            .await;
        assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    }

    async fn upload(&self, section: &str, batch: &Value) -> Resp {
        self.json(
            "POST",
            &format!("/api/v1/sections/{section}/measurements"),
            Some(&self.ingest),
            batch,
        )
        .await
    }

    async fn wait_job(&self, job_id: &str) -> Value {
        let start = Instant::now();
        loop {
            let r = self
                .get(&format!("/api/v1/jobs/{job_id}"), Some(&self.read))
                .await;
            assert_eq!(r.status, 200);
            let j = r.json();
            if j["status"] == "succeeded" || j["status"] == "failed" {
                return j;
            }
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "job did not finish: {j}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    async fn count(&self, sql: &str) -> i64 {
        let (n,): (i64,) = self.state.db.fetch_one_as(sql).await.unwrap();
        n
    }
}

fn problem(r: &Resp) -> Value {
    assert_eq!(
        r.header("content-type"),
        Some("application/problem+json"),
        "status {}",
        r.status
    );
    let p = r.json();
    assert_eq!(p["status"].as_u64(), Some(r.status as u64));
    assert!(!p["detail"].as_str().unwrap_or("").is_empty());
    p
}

#[tokio::test]
async fn health_readiness_openapi_and_metrics() {
    let app = App::new().await;
    let r = app.get("/healthz", None).await;
    assert_eq!((r.status, r.json()), (200, json!({"status": "ok"})));
    let r = app.get("/readyz", None).await;
    assert_eq!((r.status, r.json()), (200, json!({"status": "ready"})));
    let r = app.get("/openapi.yaml", None).await;
    assert_eq!(r.status, 200);
    assert!(String::from_utf8_lossy(&r.body).starts_with("openapi: 3.1"));
    assert!(r.header("x-request-id").is_some());
    // A client's request id is echoed.
    let r = app
        .req_unchecked(
            "GET",
            "/healthz",
            None,
            None,
            vec![],
            &[("x-request-id", "trolley-7.abc")],
        )
        .await;
    assert_eq!(r.header("x-request-id"), Some("trolley-7.abc"));
    let r = app.get("/metrics", None).await;
    let text = String::from_utf8_lossy(&r.body).to_string();
    assert!(
        text.contains(
            "weldforce_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 2"
        ),
        "{text}"
    );
    assert!(text.contains("weldforce_measurements_ingested_total 0"));
    assert!(text.contains("# TYPE weldforce_computation_seconds histogram"));
    // Readiness fails once the database is gone.
    app.state.db.close().await;
    let r = app.get("/readyz", None).await;
    assert_eq!(r.status, 503);
    problem(&r);
}

#[tokio::test]
async fn tokens_scopes_cookie_and_public_read() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    // No token, bad token, malformed header: 401 with a challenge.
    let r = app.get("/api/v1/sections", None).await;
    assert_eq!(r.status, 401);
    assert!(r.header("www-authenticate").unwrap().starts_with("Bearer"));
    problem(&r);
    assert_eq!(
        app.get("/api/v1/sections", Some("wf_00_00")).await.status,
        401
    );
    // The last character changed (to one it is not: the token is random hex).
    let last = if app.read.ends_with('0') { '1' } else { '0' };
    let forged = format!("{}{last}", &app.read[..app.read.len() - 1]);
    assert_eq!(app.get("/api/v1/sections", Some(&forged)).await.status, 401);
    let r = app
        .req_unchecked(
            "GET",
            "/api/v1/sections",
            None,
            None,
            vec![],
            &[("authorization", "Basic abc")],
        )
        .await;
    assert_eq!(r.status, 401);
    // Wrong scope: 403.
    assert_eq!(
        app.get("/api/v1/sections", Some(&app.ingest)).await.status,
        403
    );
    let body = json!({"section_id": "S2", "name": "x", "line_speed_kmh": 80});
    let r = app
        .json("POST", "/api/v1/sections", Some(&app.read), &body)
        .await;
    assert_eq!(r.status, 403);
    problem(&r);
    let batch = json_batch("a", 1, 1);
    let r = app
        .json(
            "POST",
            "/api/v1/sections/S1/measurements",
            Some(&app.read),
            &batch,
        )
        .await;
    assert_eq!(r.status, 403);
    // Right scopes; admin implies read and ingest.
    assert_eq!(
        app.get("/api/v1/sections", Some(&app.read)).await.status,
        200
    );
    assert_eq!(
        app.get("/api/v1/sections", Some(&app.admin)).await.status,
        200
    );
    let r = app
        .json(
            "POST",
            "/api/v1/sections/S1/measurements",
            Some(&app.admin),
            &batch,
        )
        .await;
    assert_eq!(r.status, 202);
    // Ingest tokens may follow their jobs.
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    assert_eq!(
        app.get(&format!("/api/v1/jobs/{job}"), Some(&app.ingest))
            .await
            .status,
        200
    );
    // The cookie carries a dashboard session (never a token) for reads only, never for writes.
    let session_of = |token: String| {
        let db = app.state.db.clone();
        async move {
            let info = weldforce::store::tokens::verify(&db, &token)
                .await
                .unwrap()
                .unwrap();
            weldforce::store::sessions::create(&db, &info, Duration::from_secs(3600))
                .await
                .unwrap()
        }
    };
    let read_session = session_of(app.read.clone()).await;
    let cookie = format!("theme=dark; weldforce_token={read_session}");
    let r = app
        .req_unchecked(
            "GET",
            "/api/v1/sections/S1",
            None,
            None,
            vec![],
            &[("cookie", &cookie)],
        )
        .await;
    assert_eq!(r.status, 200);
    // A raw token in the cookie is no credential.
    let raw = format!("weldforce_token={}", app.read);
    let r = app
        .req_unchecked(
            "GET",
            "/api/v1/sections/S1",
            None,
            None,
            vec![],
            &[("cookie", &raw)],
        )
        .await;
    assert_eq!(r.status, 401);
    let admin_cookie = format!("weldforce_token={}", session_of(app.admin.clone()).await);
    let r = app
        .req_unchecked(
            "POST",
            "/api/v1/sections",
            None,
            Some("application/json"),
            serde_json::to_vec(&body).unwrap(),
            &[("cookie", &admin_cookie)],
        )
        .await;
    assert_eq!(r.status, 401);
    // Revoked tokens stop working.
    let id = app.read.split('_').nth(1).unwrap().to_string();
    let r = app
        .req(
            "DELETE",
            &format!("/api/v1/tokens/{id}"),
            Some(&app.admin),
            None,
            vec![],
        )
        .await;
    assert_eq!(r.status, 204);
    assert_eq!(
        app.get("/api/v1/sections", Some(&app.read)).await.status,
        401
    );
    let r = app
        .req(
            "DELETE",
            &format!("/api/v1/tokens/{id}"),
            Some(&app.admin),
            None,
            vec![],
        )
        .await;
    assert_eq!(r.status, 404);
    // Tokens over the API: the secret once, then only metadata; tokens are stored hashed.
    let r = app
        .json(
            "POST",
            "/api/v1/tokens",
            Some(&app.admin),
            &json!({"scope": "read", "name": "wall display"}),
        )
        .await;
    assert_eq!(r.status, 201);
    let t = r.json();
    let token = t["token"].as_str().unwrap().to_string();
    assert_eq!(app.get("/api/v1/sections", Some(&token)).await.status, 200);
    let r = app.get("/api/v1/tokens", Some(&app.admin)).await;
    assert!(!String::from_utf8_lossy(&r.body).contains(&token));
    assert_eq!(r.json()["items"].as_array().unwrap().len(), 4);
    let stored = app
        .count(&format!(
            "SELECT COUNT(*) FROM tokens WHERE token_sha256 = CAST('{token}' AS {blob})",
            blob = if app.on_postgres() { "BYTEA" } else { "BLOB" }
        ))
        .await;
    assert_eq!(stored, 0);
    let r = app
        .json(
            "POST",
            "/api/v1/tokens",
            Some(&app.admin),
            &json!({"scope": "root"}),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(app.get("/api/v1/tokens", Some(&token)).await.status, 403);

    // Public reads: GET without token is allowed, a bad token still is not, writes still need one.
    let open = App::with(|c| c.public_read = true).await;
    open.section("S1", 100.0).await;
    assert_eq!(open.get("/api/v1/sections/S1", None).await.status, 200);
    assert_eq!(
        open.get("/api/v1/sections/S1", Some("wf_1_2")).await.status,
        401
    );
    let r = open.json("POST", "/api/v1/sections", None, &body).await;
    assert_eq!(r.status, 401);
    let r = open
        .json("POST", "/api/v1/sections/S1/measurements", None, &batch)
        .await;
    assert_eq!(r.status, 401);
}

#[tokio::test]
async fn sections_create_read_list_patch_and_validation() {
    let app = App::new().await;
    let r = app
        .json(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            &json!({"section_id": "A-1", "name": "Utrecht–Arnhem", "line_speed_kmh": 140, "rail": "60E1",
                    "track": {"support_stiffness_n_per_m2": 40e6}, "vehicle": {"wheel_mass_kg": 800}}),
        )
        .await;
    assert_eq!(r.status, 201);
    assert_eq!(r.header("location"), Some("/api/v1/sections/A-1"));
    let s = r.json();
    assert_eq!(s["track"]["bending_stiffness_n_m2"], 6.38e6);
    assert_eq!(s["track"]["support_stiffness_n_per_m2"], 40e6);
    assert_eq!(s["vehicle"]["wheel_mass_kg"], 800.0);
    assert_eq!(s["vehicle"]["wheel_load_n"], 112.5e3);
    // Same id again: 409.
    let r = app
        .json(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            &json!({"section_id": "A-1", "name": "x", "line_speed_kmh": 80}),
        )
        .await;
    assert_eq!(r.status, 409);
    // Every invalid field is listed.
    let r = app
        .json(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            &json!({"section_id": "bad id/", "name": "", "line_speed_kmh": 1000, "rail": "49E9"}),
        )
        .await;
    assert_eq!(r.status, 422);
    let fields: Vec<String> = problem(&r)["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(fields, ["section_id", "name", "line_speed_kmh", "rail"]);
    for bad in [
        json!({"section_id": "B", "name": "x", "line_speed_kmh": 80, "track": {"support_stiffness_n_per_m2": -1}}),
        json!({"section_id": "B", "name": "x", "line_speed_kmh": 80, "vehicle": {"wheel_mass_kg": 0}}),
        json!({"section_id": "B", "name": "x", "line_speed_kmh": 80, "track": {"stiffness": 1}}),
        json!({"section_id": "B", "name": "x", "line_speed_kmh": "fast"}),
        json!({"section_id": "B", "name": "x"}),
        json!({"section_id": "B", "name": "x", "line_speed_kmh": 80, "vehicle": {"wheel_load_n": 1e300}}),
    ] {
        let r = app
            .json("POST", "/api/v1/sections", Some(&app.admin), &bad)
            .await;
        assert_eq!(r.status, 422, "{bad}: {}", String::from_utf8_lossy(&r.body));
        problem(&r);
    }
    let r = app
        .req(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            Some("application/json"),
            b"{\"section_id\":".to_vec(),
        )
        .await;
    assert_eq!(r.status, 400);
    problem(&r);
    let r = app
        .req(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            Some("text/xml"),
            b"<a/>".to_vec(),
        )
        .await;
    assert_eq!(r.status, 415);
    problem(&r);
    // Read, 404, list with pagination.
    let r = app.get("/api/v1/sections/A-1", Some(&app.read)).await;
    assert_eq!(r.json()["measurement_count"], 0);
    let r = app.get("/api/v1/sections/nope", Some(&app.read)).await;
    assert_eq!(r.status, 404);
    problem(&r);
    for i in 0..4 {
        app.section(&format!("Z{i}"), 80.0).await;
    }
    let r = app.get("/api/v1/sections?limit=2", Some(&app.read)).await;
    let page = r.json();
    assert_eq!(page["items"].as_array().unwrap().len(), 2);
    let cursor = page["next_cursor"].as_str().unwrap().to_string();
    let r = app
        .get(
            &format!("/api/v1/sections?limit=2&cursor={cursor}"),
            Some(&app.read),
        )
        .await;
    let ids: Vec<String> = r.json()["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["section_id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(ids, ["Z1", "Z2"]);
    assert_eq!(
        app.get("/api/v1/sections?limit=0", Some(&app.read))
            .await
            .status,
        422
    );
    assert_eq!(
        app.get("/api/v1/sections?cursor=zz", Some(&app.read))
            .await
            .status,
        422
    );
    assert_eq!(
        app.get("/api/v1/sections?limit=abc", Some(&app.read))
            .await
            .status,
        400
    );
    // PATCH: a name change queues nothing; the rail resets the track preset.
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/A-1",
            Some(&app.admin),
            &json!({"name": "renamed"}),
        )
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["recompute_job_id"], Value::Null);
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/A-1",
            Some(&app.admin),
            &json!({"rail": "54E1"}),
        )
        .await;
    assert_eq!(r.json()["track"]["bending_stiffness_n_m2"], 4.25e6);
    assert_eq!(r.json()["track"]["support_stiffness_n_per_m2"], 50e6);
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/A-1",
            Some(&app.admin),
            &json!({"line_speed_kmh": -5}),
        )
        .await;
    assert_eq!(r.status, 422);
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/nope",
            Some(&app.admin),
            &json!({"name": "x"}),
        )
        .await;
    assert_eq!(r.status, 404);
}

#[tokio::test]
async fn json_upload_is_atomic_idempotent_and_detects_conflicts() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let batch = json_batch("m", 5, 7);
    let r = app.upload("S1", &batch).await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    let a = r.json();
    assert_eq!(a["created"], 5);
    assert_eq!(a["accepted_ids"].as_array().unwrap().len(), 5);
    let job = a["job_id"].as_str().unwrap().to_string();
    assert_eq!(r.header("location").unwrap(), format!("/api/v1/jobs/{job}"));
    let j = app
        .get(&format!("/api/v1/jobs/{job}"), Some(&app.read))
        .await
        .json();
    assert_eq!(
        (
            j["status"].as_str(),
            j["total"].as_i64(),
            j["done"].as_i64()
        ),
        (Some("queued"), Some(5), Some(0))
    );
    // Not computed yet: the measurement tells its job state.
    let m = app
        .get("/api/v1/measurements/m-0", Some(&app.read))
        .await
        .json();
    assert_eq!(m["status"], "queued");
    assert_eq!(m["job_id"], job.as_str());
    assert!(m["max_abs_inclination_25mm_mrad"].as_f64().unwrap() > 0.0);
    assert_eq!(m["results"], json!([]));
    // The same batch again (a trolley retry): success, nothing new.
    let r = app.upload("S1", &batch).await;
    assert_eq!(r.status, 202);
    assert_eq!(r.json()["created"], 0);
    assert_eq!(r.json()["duplicate_ids"].as_array().unwrap().len(), 5);
    let j = app
        .get(
            &format!("/api/v1/jobs/{}", r.json()["job_id"].as_str().unwrap()),
            Some(&app.read),
        )
        .await
        .json();
    assert_eq!(j["status"], "succeeded");
    assert_eq!(app.count("SELECT COUNT(*) FROM measurements").await, 5);
    assert_eq!(app.count("SELECT COUNT(*) FROM tasks").await, 5);
    // Same id with other content, next to a new one: 409, and the new one is not stored either.
    let mut other = json_batch("m", 2, 8);
    other["measurements"][1]["measurement_id"] = json!("fresh-1");
    let r = app.upload("S1", &other).await;
    assert_eq!(r.status, 409);
    let p = problem(&r);
    assert_eq!(p["errors"][0]["index"], 0);
    assert_eq!(p["errors"][0]["field"], "measurement_id");
    assert_eq!(app.count("SELECT COUNT(*) FROM measurements").await, 5);
    // Every bad item is listed with its index; nothing of the batch is stored.
    let mut bad = json_batch("b", 6, 9);
    bad["measurements"][0]["heights_mm"][3] = json!(25.0);
    bad["measurements"][1]["heights_mm"] = json!([0.0, 0.1, 0.2]);
    bad["measurements"][2]["measured_at"] = json!("yesterday");
    bad["measurements"][3]["sample_interval_mm"] = json!(1e300);
    bad["measurements"][4]["heights_mm"][0] = json!("x");
    let r = app.upload("S1", &bad).await;
    assert_eq!(r.status, 422);
    let p = problem(&r);
    let idx: Vec<u64> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["index"].as_u64().unwrap())
        .collect();
    assert_eq!(idx, [0, 1, 2, 3, 4]);
    assert_eq!(p["errors"][0]["field"], "heights_mm[3]");
    assert_eq!(
        app.count("SELECT COUNT(*) FROM measurements WHERE measurement_id LIKE 'b-%'")
            .await,
        0
    );
    // Repeated id with other content inside one batch.
    let mut rep = json_batch("r", 2, 10);
    rep["measurements"][1]["measurement_id"] = json!("r-0");
    let r = app.upload("S1", &rep).await;
    assert_eq!(r.status, 422);
    assert_eq!(problem(&r)["errors"][0]["index"], 1);
    // Unknown section, empty batch, wrong shapes, wrong media type, malformed JSON.
    assert_eq!(app.upload("nope", &batch).await.status, 404);
    assert_eq!(
        app.upload("S1", &json!({"measurements": []})).await.status,
        422
    );
    assert_eq!(app.upload("S1", &json!({"items": []})).await.status, 422);
    assert_eq!(app.upload("S1", &json!([1, 2])).await.status, 422);
    let path = "/api/v1/sections/S1/measurements";
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("application/json"),
            b"{\"measurements\": [".to_vec(),
        )
        .await;
    assert_eq!(r.status, 400);
    problem(&r);
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("application/xml"),
            b"<x/>".to_vec(),
        )
        .await;
    assert_eq!(r.status, 415);
    let r = app
        .req("POST", path, Some(&app.ingest), None, b"{}".to_vec())
        .await;
    assert_eq!(r.status, 415);
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv"),
            vec![0xff, 0xfe, 0x00],
        )
        .await;
    assert_eq!(r.status, 400);
    assert_eq!(app.count("SELECT COUNT(*) FROM measurements").await, 5);
}

#[tokio::test]
async fn body_over_the_limit_is_413() {
    let app = App::with(|c| c.body_limit_bytes = 64 * 1024).await;
    app.section("S1", 100.0).await;
    let big = json_batch("big", 60, 3);
    let r = app.upload("S1", &big).await;
    assert_eq!(r.status, 413);
    problem(&r);
    let small = json_batch("s", 2, 3);
    assert_eq!(app.upload("S1", &small).await.status, 202);
    let app = App::with(|c| c.max_batch_measurements = 3).await;
    app.section("S1", 100.0).await;
    let r = app.upload("S1", &json_batch("m", 4, 1)).await;
    assert_eq!(r.status, 422);
}

fn long_csv(ids: &[(&str, &str)], n: usize) -> String {
    let mut s =
        String::from("measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n");
    for (m, w) in ids {
        for i in 0..n {
            let x = -500.0 + 5.0 * i as f64;
            let z = -0.3 * (-(x / 40.0f64).powi(2)).exp();
            s.push_str(&format!(
                "{m},{w},2026-05-01T08:30:00+02:00,12.345,left,{x},{z:.4}\n"
            ));
        }
    }
    s
}

#[tokio::test]
async fn csv_and_railprof_uploads() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let path = "/api/v1/sections/S1/measurements";
    let csv = long_csv(&[("c1", "w1"), ("c2", "w2")], 201);
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv; charset=utf-8"),
            csv.clone().into_bytes(),
        )
        .await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["accepted_ids"], json!(["c1", "c2"]));
    let m = app
        .get("/api/v1/measurements/c1", Some(&app.read))
        .await
        .json();
    assert_eq!(m["samples"], 201);
    assert_eq!(m["x0_mm"], -500.0);
    assert_eq!(m["measured_at"], "2026-05-01T06:30:00Z");
    assert_eq!(m["rail_side"], "left");
    // Re-sent: idempotent.
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv"),
            csv.into_bytes(),
        )
        .await;
    assert_eq!(r.json()["created"], 0);
    // Bad rows are named by their line; nothing is stored.
    let mut bad = long_csv(&[("c3", "w3"), ("c4", "w4")], 30);
    bad = bad.replacen(
        "c3,w3,2026-05-01T08:30:00+02:00,12.345,left,-495,",
        "c3,w3,2026-05-01T08:30:00+02:00,12.345,left,-495x,",
        1,
    );
    bad = bad.replacen(
        "c4,w4,2026-05-01T08:30:00+02:00,12.345,left,-490,",
        "c4,w9,2026-05-01T08:30:00+02:00,12.345,left,-490,",
        1,
    );
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv"),
            bad.into_bytes(),
        )
        .await;
    assert_eq!(r.status, 422);
    let p = problem(&r);
    let rows: Vec<u64> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["row"].as_u64())
        .collect();
    assert!(rows.contains(&3), "{p}");
    assert!(rows.contains(&34), "{p}");
    assert_eq!(app.count("SELECT COUNT(*) FROM measurements").await, 2);
    // A non-uniform x spacing names its row.
    let bad = long_csv(&[("c5", "w5")], 30).replace(",-450,", ",-449,");
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv"),
            bad.into_bytes(),
        )
        .await;
    assert_eq!(r.status, 422);
    assert!(problem(&r)["errors"][0]["row"].as_u64().is_some());
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/csv"),
            b"a,b\n1,2\n".to_vec(),
        )
        .await;
    assert_eq!(r.status, 422);
    // RAILPROF ASCII with metadata in the query string.
    let mut rp = String::from("x vert hor\n");
    for i in 0..241 {
        let x = -600.0 + 5.0 * i as f64;
        rp.push_str(&format!(
            "{x:.1}  {:.3}  0.000\n",
            -0.2 * (-(x / 30.0f64).powi(2)).exp()
        ));
    }
    let q = "?measurement_id=rp-1&weld_id=W%2017&measured_at=2026-06-01T12:00:00Z&position_km=3.2&rail_side=right";
    let r = app
        .req(
            "POST",
            &format!("{path}{q}"),
            Some(&app.ingest),
            Some("text/plain"),
            rp.clone().into_bytes(),
        )
        .await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
    let m = app
        .get("/api/v1/measurements/rp-1", Some(&app.read))
        .await
        .json();
    assert_eq!(
        (
            m["weld_id"].as_str(),
            m["samples"].as_i64(),
            m["x0_mm"].as_f64()
        ),
        (Some("W 17"), Some(241), Some(-600.0))
    );
    let r = app
        .req(
            "POST",
            path,
            Some(&app.ingest),
            Some("text/plain"),
            rp.into_bytes(),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(problem(&r)["errors"].as_array().unwrap().len(), 3);
    let r = app
        .req(
            "POST",
            &format!("{path}?measurement_id=rp-2&weld_id=x&measured_at=2026-06-01T12:00:00Z"),
            Some(&app.ingest),
            Some("text/plain"),
            b"x vert\n0 1\n5 oops\n".to_vec(),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(problem(&r)["errors"][0]["row"], 3);
}

#[tokio::test]
async fn computation_end_to_end_results_history_and_weld_list() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    let batch = json_batch("m", 40, 11);
    let r = app.upload("S1", &batch).await;
    let job = app.wait_job(r.json()["job_id"].as_str().unwrap()).await;
    assert_eq!(
        (
            job["status"].as_str(),
            job["done"].as_i64(),
            job["total"].as_i64()
        ),
        (Some("succeeded"), Some(40), Some(40))
    );
    assert!(job["finished_at"].is_string());
    // Results: 5 configured speeds + line speed 100 km/h, both directions, equal to the engine's.
    let m = app
        .get("/api/v1/measurements/m-3", Some(&app.read))
        .await
        .json();
    assert_eq!(m["status"], "computed");
    let results = m["results"].as_array().unwrap();
    assert_eq!(results.len(), 12);
    let speeds: Vec<f64> = results
        .iter()
        .step_by(2)
        .map(|r| r["speed_kmh"].as_f64().unwrap())
        .collect();
    assert_eq!(speeds, [40.0, 80.0, 100.0, 140.0, 200.0, 300.0]);
    let heights: Vec<f64> =
        serde_json::from_value(batch["measurements"][3]["heights_mm"].clone()).unwrap();
    let profile = weldforce::geometry::Profile::from_heights(5.0, heights).unwrap();
    let engine = weldforce::model::Engine::new(weldforce::model::ModelParams::default()).unwrap();
    let expect = engine
        .analyze(
            &profile,
            &Default::default(),
            &[40.0, 80.0, 100.0, 140.0, 200.0, 300.0],
        )
        .unwrap();
    let expect_json = serde_json::to_value(&expect.results).unwrap();
    // The same numbers as the engine (to rounding: kernels cached in another order may differ in the last bit).
    for (got, want) in results.iter().zip(expect_json.as_array().unwrap()) {
        let (got, want) = (got.as_object().unwrap(), want.as_object().unwrap());
        assert_eq!(got.len(), want.len());
        for (k, w) in want {
            match (w.as_f64(), got[k].as_f64()) {
                (Some(w), Some(g)) => {
                    assert!((g - w).abs() <= 1e-9 * w.abs().max(1.0), "{k}: {g} vs {w}")
                }
                _ => assert_eq!(&got[k], w, "{k}"),
            }
        }
    }
    assert_eq!(
        m["max_abs_inclination_25mm_mrad"].as_f64(),
        Some(expect.max_abs_inclination_25mm_mrad)
    );
    let line_qi = expect
        .results
        .iter()
        .find(|r| r.speed_kmh == 100.0)
        .unwrap()
        .qi;
    assert_eq!(m["line_speed_qi"].as_f64(), Some(line_qi));
    assert_eq!(app.count("SELECT COUNT(*) FROM results").await, 40 * 12);
    // History for plotting.
    let r = app
        .get(
            "/api/v1/measurements/m-3/history?speed_kmh=140&direction=reverse&points=300",
            Some(&app.read),
        )
        .await;
    assert_eq!(r.status, 200);
    let h = r.json();
    for k in ["t_ms", "force_kn", "wheel_mm", "rail_mm", "excitation_mm"] {
        assert_eq!(h[k].as_array().unwrap().len(), 300, "{k}");
    }
    assert_eq!(h["geometry"]["raw_mm"].as_array().unwrap().len(), 201);
    assert_eq!(h["geometry"]["smoothed_mm"].as_array().unwrap().len(), 201);
    assert_eq!(h["direction"], "reverse");
    for bad in [
        "speed_kmh=1000",
        "speed_kmh=abc",
        "direction=forward",
        "speed_kmh=80&direction=up",
        "speed_kmh=80&points=1",
    ] {
        let r = app
            .get(
                &format!("/api/v1/measurements/m-3/history?{bad}"),
                Some(&app.read),
            )
            .await;
        assert!(r.status == 400 || r.status == 422, "{bad}: {}", r.status);
    }
    assert_eq!(
        app.get(
            "/api/v1/measurements/nope/history?speed_kmh=80",
            Some(&app.read)
        )
        .await
        .status,
        404
    );
    assert_eq!(
        app.get("/api/v1/measurements/nope", Some(&app.read))
            .await
            .status,
        404
    );
    // A later measurement of weld m-w0 replaces it in the list.
    let mut again = json_batch("m", 1, 99);
    again["measurements"][0]["measurement_id"] = json!("m-0-2027");
    again["measurements"][0]["measured_at"] = json!("2027-03-01T10:00:00Z");
    let r = app.upload("S1", &again).await;
    app.wait_job(r.json()["job_id"].as_str().unwrap()).await;
    // The maintenance list: one row per weld, worst first at the line speed.
    let r = app
        .get("/api/v1/sections/S1/welds?limit=100", Some(&app.read))
        .await;
    let page = r.json();
    assert_eq!(page["speed_kmh"], 100.0);
    let items = page["items"].as_array().unwrap();
    assert_eq!(items.len(), 40);
    let forces: Vec<f64> = items
        .iter()
        .map(|w| w["max_abs_force_kn"].as_f64().unwrap())
        .collect();
    assert!(forces.windows(2).all(|w| w[0] >= w[1]), "{forces:?}");
    let w0 = items.iter().find(|w| w["weld_id"] == "m-w0").unwrap();
    assert_eq!(
        (
            w0["measurement_id"].as_str(),
            w0["measurement_count"].as_i64()
        ),
        (Some("m-0-2027"), Some(2))
    );
    // Sorted by QI ascending at 300 km/h; filters; pagination.
    let r = app
        .get(
            "/api/v1/sections/S1/welds?speed_kmh=300&sort=qi",
            Some(&app.read),
        )
        .await;
    let qis: Vec<f64> = r.json()["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["qi"].as_f64().unwrap())
        .collect();
    assert!(qis.windows(2).all(|w| w[0] <= w[1]));
    let median = forces[20];
    let r = app
        .get(
            &format!("/api/v1/sections/S1/welds?force_gt_kn={median}"),
            Some(&app.read),
        )
        .await;
    assert_eq!(r.json()["items"].as_array().unwrap().len(), 20);
    let r = app
        .get(
            "/api/v1/sections/S1/welds?qi_gt=1&contact_loss=false",
            Some(&app.read),
        )
        .await;
    assert!(r.json()["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["qi"].as_f64().unwrap() > 1.0 && w["contact_loss"] == false));
    let p1 = app
        .get("/api/v1/sections/S1/welds?limit=15", Some(&app.read))
        .await
        .json();
    let c = p1["next_cursor"].as_str().unwrap().to_string();
    let p2 = app
        .get(
            &format!("/api/v1/sections/S1/welds?limit=15&cursor={c}"),
            Some(&app.read),
        )
        .await
        .json();
    assert_eq!(p2["items"][0]["weld_id"], items[15]["weld_id"]);
    for bad in [
        "speed_kmh=123",
        "sort=name",
        "qi_gt=NaN",
        "contact_loss=maybe",
        "limit=5000",
    ] {
        let r = app
            .get(&format!("/api/v1/sections/S1/welds?{bad}"), Some(&app.read))
            .await;
        assert!(r.status == 400 || r.status == 422, "{bad}: {}", r.status);
    }
    assert_eq!(
        app.get("/api/v1/sections/nope/welds", Some(&app.read))
            .await
            .status,
        404
    );
    // Metrics count what happened.
    let text = String::from_utf8_lossy(&app.get("/metrics", None).await.body).to_string();
    assert!(
        text.contains("weldforce_measurements_ingested_total 41"),
        "{text}"
    );
    assert!(
        text.contains("weldforce_measurements_computed_total 41"),
        "{text}"
    );
    assert!(
        text.contains("weldforce_tasks{status=\"done\"} 41"),
        "{text}"
    );
    assert!(
        text.contains("weldforce_computation_seconds_count 41"),
        "{text}"
    );
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test]
async fn parameter_change_requeues_and_replaces_results() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    let r = app.upload("S1", &json_batch("m", 6, 5)).await;
    app.wait_job(r.json()["job_id"].as_str().unwrap()).await;
    let before = app
        .get("/api/v1/measurements/m-1", Some(&app.read))
        .await
        .json();
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/S1",
            Some(&app.admin),
            &json!({"line_speed_kmh": 160, "vehicle": {"wheel_mass_kg": 1200}}),
        )
        .await;
    assert_eq!(r.status, 200);
    let job = r.json()["recompute_job_id"].as_str().unwrap().to_string();
    let j = app.wait_job(&job).await;
    assert_eq!(
        (j["kind"].as_str(), j["status"].as_str(), j["done"].as_i64()),
        (Some("recompute"), Some("succeeded"), Some(6))
    );
    let after = app
        .get("/api/v1/measurements/m-1", Some(&app.read))
        .await
        .json();
    let speeds: Vec<f64> = after["results"]
        .as_array()
        .unwrap()
        .iter()
        .step_by(2)
        .map(|r| r["speed_kmh"].as_f64().unwrap())
        .collect();
    assert_eq!(
        speeds,
        [40.0, 80.0, 140.0, 160.0, 200.0, 300.0],
        "the old line speed's rows are gone"
    );
    assert_eq!(after["line_speed_kmh"], 160.0);
    assert_ne!(
        before["results"][0]["max_abs_force_kn"],
        after["results"][0]["max_abs_force_kn"]
    );
    assert_eq!(app.count("SELECT COUNT(*) FROM results").await, 6 * 12);
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test]
async fn a_failing_measurement_is_failed_after_its_attempts_and_reported() {
    let app = App::with(|c| c.max_attempts = 2).await;
    app.section("S1", 100.0).await;
    let r = app.upload("S1", &json_batch("m", 3, 5)).await;
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    // Corrupt one stored profile so its computation fails every time.
    let blob = if app.on_postgres() {
        r"'\x010203'::bytea"
    } else {
        "X'010203'"
    };
    app.state
        .db
        .execute_sql(&format!(
            "UPDATE measurements SET heights_mm = {blob} WHERE measurement_id = 'm-1'"
        ))
        .await
        .unwrap();
    let workers = weldforce::jobs::start_workers(&app.state);
    let j = app.wait_job(&job).await;
    assert_eq!(
        (
            j["status"].as_str(),
            j["done"].as_i64(),
            j["failed"].as_i64()
        ),
        (Some("failed"), Some(2), Some(1))
    );
    assert_eq!(j["errors"][0]["measurement_id"], "m-1");
    assert_eq!(j["errors"][0]["attempts"], 2);
    assert!(j["errors"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("corrupt"));
    let m = app
        .get("/api/v1/measurements/m-1", Some(&app.read))
        .await
        .json();
    assert_eq!(m["status"], "failed");
    assert!(m["error"].is_string());
    let text = String::from_utf8_lossy(&app.get("/metrics", None).await.body).to_string();
    assert!(
        text.contains("weldforce_jobs{status=\"failed\"} 1"),
        "{text}"
    );
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test]
async fn expired_leases_are_taken_again_and_results_written_once() {
    let app = App::with(|c| c.lease_secs = 2).await;
    app.section("S1", 100.0).await;
    let r = app.upload("S1", &json_batch("m", 10, 5)).await;
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    // A worker that claims four tasks and dies: its lease has already run out.
    let dead = weldforce::jobs::queue::claim(&app.state.db, "dead-worker", 4, 0)
        .await
        .unwrap();
    assert_eq!(dead.len(), 4);
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    let j = app.wait_job(&job).await;
    assert_eq!(
        (
            j["status"].as_str(),
            j["done"].as_i64(),
            j["failed"].as_i64()
        ),
        (Some("succeeded"), Some(10), Some(0))
    );
    // The dead worker comes back and tries to finish: its lease is gone, nothing is counted twice.
    let outcomes: Vec<_> = dead
        .into_iter()
        .map(|c| (c, weldforce::jobs::queue::Outcome::Failed("late".into())))
        .collect();
    let n = weldforce::jobs::queue::finish(&app.state.db, "dead-worker", &outcomes, 3)
        .await
        .unwrap();
    assert_eq!(n, 0);
    let j = app
        .get(&format!("/api/v1/jobs/{job}"), Some(&app.read))
        .await
        .json();
    assert_eq!(
        (j["done"].as_i64(), j["failed"].as_i64()),
        (Some(10), Some(0))
    );
    assert_eq!(app.count("SELECT COUNT(*) FROM results").await, 10 * 12);
    assert_eq!(
        app.count("SELECT COUNT(*) FROM tasks WHERE status = 'done' AND attempts = 2")
            .await,
        4
    );
    // Graceful release gives claimed tasks back without counting the attempt.
    workers.shutdown(Duration::from_secs(10)).await;
    let r = app.upload("S1", &json_batch("g", 3, 6)).await;
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    let held = weldforce::jobs::queue::claim(&app.state.db, "leaving-0", 3, 600)
        .await
        .unwrap();
    assert_eq!(held.len(), 3);
    let released = weldforce::jobs::queue::release(&app.state.db, "leaving-")
        .await
        .unwrap();
    assert_eq!(released, 3);
    assert_eq!(
        app.count("SELECT COUNT(*) FROM tasks WHERE status = 'queued' AND attempts = 0 AND lease_owner IS NULL")
            .await,
        3
    );
    let workers = weldforce::jobs::start_workers(&app.state);
    assert_eq!(app.wait_job(&job).await["done"], 3);
    workers.shutdown(Duration::from_secs(10)).await;
}

/// Paths of the router, read from its Debug output (axum prints its route table there).
fn router_paths(app: &Router) -> Vec<String> {
    let dbg = format!("{app:?}");
    let mut out = Vec::new();
    let mut rest = dbg.as_str();
    while let Some(i) = rest.find("RouteId(") {
        rest = &rest[i..];
        let Some(colon) = rest.find("): \"") else {
            break;
        };
        let after = &rest[colon + 4..];
        let Some(end) = after.find('"') else { break };
        // The fallback is registered as a catch-all route; it is not an endpoint.
        if !after[..end].contains("__private__axum_fallback") {
            out.push(after[..end].to_string());
        }
        rest = &after[end..];
    }
    out.sort();
    out.dedup();
    out
}

fn concrete(template: &str) -> String {
    template
        .split('/')
        .map(|s| if s.starts_with('{') { "probe" } else { s })
        .collect::<Vec<_>>()
        .join("/")
}

#[tokio::test]
async fn routes_and_openapi_paths_match_both_ways() {
    let app = App::new().await;
    let routes = router_paths(&app.app);
    assert!(routes.len() >= 13, "{routes:?}");
    let spec_paths = app.spec.paths();
    let undocumented: Vec<&String> = routes.iter().filter(|r| !spec_paths.contains(r)).collect();
    let unrouted: Vec<&String> = spec_paths.iter().filter(|p| !routes.contains(p)).collect();
    assert!(
        undocumented.is_empty() && unrouted.is_empty(),
        "routes not in openapi.yaml: {undocumented:?}; openapi.yaml paths without a route: {unrouted:?}"
    );
    // Methods: every documented method is routed, every routed method documented.
    for p in &routes {
        let documented = app.spec.methods(p);
        for m in ["GET", "POST", "PUT", "PATCH", "DELETE"] {
            let r = app
                .req_unchecked(m, &concrete(p), None, None, vec![], &[])
                .await;
            let routed = r.status != 405;
            assert_eq!(
                routed,
                documented.contains(&m.to_ascii_lowercase()),
                "{m} {p}: routed = {routed}, status {}",
                r.status
            );
            if routed {
                // Unauthenticated probes of documented operations answer as documented.
                if let Err(e) = app.spec.check_response(
                    m,
                    &concrete(p),
                    r.status,
                    r.header("content-type"),
                    &r.body,
                ) {
                    panic!("{m} {p}: {e}");
                }
            }
        }
    }
    // Unknown paths get problem+json 404.
    let r = app
        .req_unchecked("GET", "/api/v2/nothing", None, None, vec![], &[])
        .await;
    assert_eq!(r.status, 404);
    problem(&r);
    // The request schemas accept the bodies the tests send.
    app.spec
        .check_schema("MeasurementBatch", &json_batch("x", 2, 1))
        .unwrap();
    assert!(app
        .spec
        .check_schema(
            "MeasurementBatch",
            &json!({"measurements": [{"measurement_id": "a"}]})
        )
        .is_err());
}

#[tokio::test]
async fn real_tcp_socket_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let database = common::test_database(dir.path(), "tcp.db").await;
    let state = api::test_state(database).await.unwrap();
    let admin = api::create_token(&state, Scope::Admin).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let workers = weldforce::jobs::start_workers(&state);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let app = weldforce::web::router(state.clone());
    let server = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async {
                let _ = stop_rx.await;
            })
            .await
    });
    let spec = Spec::load();
    let auth = format!("Bearer {admin}");
    let h = [
        ("authorization", auth.as_str()),
        ("content-type", "application/json"),
    ];
    let body =
        serde_json::to_vec(&json!({"section_id": "T", "name": "tcp", "line_speed_kmh": 120}))
            .unwrap();
    let r = common::http(addr, "POST", "/api/v1/sections", &h, &body)
        .await
        .unwrap();
    assert_eq!(r.status, 201);
    spec.check_response(
        "POST",
        "/api/v1/sections",
        r.status,
        r.header("content-type"),
        &r.body,
    )
    .unwrap();
    let batch = serde_json::to_vec(&json_batch("t", 20, 4)).unwrap();
    let r = common::http(addr, "POST", "/api/v1/sections/T/measurements", &h, &batch)
        .await
        .unwrap();
    assert_eq!(r.status, 202);
    spec.check_response(
        "POST",
        "/api/v1/sections/T/measurements",
        r.status,
        r.header("content-type"),
        &r.body,
    )
    .unwrap();
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    let start = Instant::now();
    loop {
        let r = common::http(addr, "GET", &format!("/api/v1/jobs/{job}"), &h[..1], b"")
            .await
            .unwrap();
        spec.check_response(
            "GET",
            "/api/v1/jobs/x",
            r.status,
            r.header("content-type"),
            &r.body,
        )
        .unwrap();
        if r.json()["status"] == "succeeded" {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(60));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = common::http(addr, "GET", "/api/v1/sections/T/welds", &h[..1], b"")
        .await
        .unwrap();
    assert_eq!(r.json()["items"].as_array().unwrap().len(), 20);
    let r = common::http(addr, "GET", "/api/v1/sections/T/welds", &[], b"")
        .await
        .unwrap();
    assert_eq!(r.status, 401);
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    let _ = stop_tx.send(());
    server.await.unwrap().unwrap();
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test]
async fn a_stale_computation_does_not_overwrite_a_newer_one() {
    let app = App::new().await;
    app.section("S1", 100.0).await;
    let batch = json_batch("m", 1, 21);
    let r = app.upload("S1", &batch).await;
    let ingest_job = r.json()["job_id"].as_str().unwrap().to_string();
    // A slow worker takes the task and computes with the old parameters...
    let claimed = weldforce::jobs::queue::claim(&app.state.db, "slow", 1, 600)
        .await
        .unwrap();
    assert_eq!(claimed.len(), 1);
    let heights: Vec<f64> =
        serde_json::from_value(batch["measurements"][0]["heights_mm"].clone()).unwrap();
    let profile = weldforce::geometry::Profile::from_heights(5.0, heights).unwrap();
    let engine = weldforce::model::Engine::new(weldforce::model::ModelParams::default()).unwrap();
    let speeds = app.state.config.speeds_for(100.0);
    let stale = weldforce::store::results::Computed {
        measurement_id: "m-0".into(),
        line_speed_kmh: 100.0,
        analysis: engine
            .analyze(&profile, &Default::default(), &speeds)
            .unwrap(),
        model_fingerprint: None,
    };
    // ...while the parameters change and the re-computation finishes first.
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/S1",
            Some(&app.admin),
            &json!({"vehicle": {"wheel_mass_kg": 1400}}),
        )
        .await;
    let recompute = r.json()["recompute_job_id"].as_str().unwrap().to_string();
    let workers = weldforce::jobs::start_workers(&app.state);
    app.wait_job(&recompute).await;
    let fresh = app
        .get("/api/v1/measurements/m-0", Some(&app.read))
        .await
        .json()["results"]
        .clone();
    let outcome = weldforce::jobs::queue::Outcome::Done(stale.clone());
    let written =
        weldforce::jobs::queue::finish(&app.state.db, "slow", &[(claimed[0].clone(), outcome)], 3)
            .await
            .unwrap();
    assert_eq!(written, 0, "the stale results are not written");
    let after = app
        .get("/api/v1/measurements/m-0", Some(&app.read))
        .await
        .json()["results"]
        .clone();
    assert_eq!(after, fresh);
    assert_ne!(
        after[0]["max_abs_force_kn"].as_f64(),
        Some(stale.analysis.results[0].max_abs_force_kn)
    );
    let j = app
        .get(&format!("/api/v1/jobs/{ingest_job}"), Some(&app.read))
        .await
        .json();
    assert_eq!(
        (j["status"].as_str(), j["done"].as_i64()),
        (Some("succeeded"), Some(1))
    );
    workers.shutdown(Duration::from_secs(10)).await;
}
