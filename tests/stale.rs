//! Results that know their model (issue 10): a database computed under one model, the
//! service restarted with another default, results marked stale until the start-up
//! recomputation has written them again, and never two models mixed without saying so; a
//! section's parameter change does the same until its recompute job has run.

mod common;

use axum::body::Body;
use axum::http::Request;
use axum::Router;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use std::path::Path;
use std::time::{Duration, Instant};
use tower::ServiceExt;
use weldforce::analysis::{model_fingerprint, AnalysisConfig, SpeedResult};
use weldforce::api::{self, AppState, ServiceConfig};
use weldforce::app::staleness::requeue_stale;
use weldforce::geometry::Profile;
use weldforce::jobs::WorkerHandle;
use weldforce::model::{Engine, ModelParams};
use weldforce::store::tokens::Scope;

/// The three kinds of token, created once in the database (they survive restarts).
struct Tokens {
    admin: String,
    ingest: String,
    read: String,
}

/// One run of the service over the database at `path`, driven in-process.
struct Service {
    state: AppState,
    app: Router,
    spec: common::Spec,
    workers: Option<WorkerHandle>,
}

impl Service {
    /// Starts the service as `serve` does (`AppState::new`: migrations, recovery, the stale
    /// scan), with `smoothing_points`; workers only when asked.
    async fn start(path: &Path, smoothing_points: usize, workers: bool) -> Service {
        let state = api::test_state_with(path, |c: &mut ServiceConfig| {
            c.analysis.smoothing_points = smoothing_points;
        })
        .await
        .unwrap();
        let mut s = Service {
            app: weldforce::web::router(state.clone()),
            state,
            spec: common::Spec::load(),
            workers: None,
        };
        if workers {
            s.start_workers();
        }
        s
    }

    fn start_workers(&mut self) {
        self.workers = Some(weldforce::jobs::start_workers(&self.state));
    }

    async fn stop_workers(&mut self) {
        if let Some(w) = self.workers.take() {
            w.shutdown(Duration::from_secs(30)).await;
        }
    }

    /// Stops the workers and lets go of the database (and its lock).
    async fn stop(mut self) {
        self.stop_workers().await;
        self.state.db.close().await;
    }

    /// A request; the answer is checked against openapi.yaml and is never a 500.
    async fn call(&self, method: &str, path: &str, token: &str, body: Option<&Value>) -> Value {
        let (status, ct, bytes) = self.raw(method, path, token, body).await;
        if let Err(e) = self
            .spec
            .check_response(method, path, status, ct.as_deref(), &bytes)
        {
            panic!(
                "{method} {path} -> {status}: {e}\n{}",
                String::from_utf8_lossy(&bytes)
            );
        }
        assert!(
            (200..300).contains(&status),
            "{method} {path} -> {status}: {}",
            String::from_utf8_lossy(&bytes)
        );
        serde_json::from_slice(&bytes).unwrap_or(Value::Null)
    }

    async fn raw(
        &self,
        method: &str,
        path: &str,
        token: &str,
        body: Option<&Value>,
    ) -> (u16, Option<String>, Vec<u8>) {
        let mut b = Request::builder()
            .method(method)
            .uri(path)
            .header("authorization", format!("Bearer {token}"));
        if body.is_some() {
            b = b.header("content-type", "application/json");
        }
        let body = body.map_or_else(Vec::new, |v| serde_json::to_vec(v).unwrap());
        let r = self
            .app
            .clone()
            .oneshot(b.body(Body::from(body)).unwrap())
            .await
            .unwrap();
        let status = r.status().as_u16();
        let ct = r
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let bytes = r.into_body().collect().await.unwrap().to_bytes().to_vec();
        (status, ct, bytes)
    }

    /// The text of a GET (dashboard pages, metrics, CSV).
    async fn text(&self, path: &str, token: &str) -> String {
        let (status, _, bytes) = self.raw("GET", path, token, None).await;
        assert_eq!(status, 200, "{path}: {}", String::from_utf8_lossy(&bytes));
        String::from_utf8(bytes).unwrap()
    }

    async fn wait_job(&self, job_id: &str, token: &str) -> Value {
        let start = Instant::now();
        loop {
            let j = self
                .call("GET", &format!("/api/v1/jobs/{job_id}"), token, None)
                .await;
            if j["status"] == "succeeded" || j["status"] == "failed" {
                return j;
            }
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "job did not finish: {j}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    async fn count(&self, sql: &str) -> i64 {
        let (n,): (i64,) = self.state.db.fetch_one_as(sql).await.unwrap();
        n
    }

    /// Ids of the recompute jobs not finished yet.
    async fn open_recompute_jobs(&self) -> Vec<String> {
        let rows: Vec<(String,)> = self
            .state
            .db
            .fetch_all_as(
                "SELECT job_id FROM jobs WHERE kind = 'recompute' AND finished_at IS NULL \
                 ORDER BY job_id",
            )
            .await
            .unwrap();
        rows.into_iter().map(|(j,)| j).collect()
    }

    /// The `weldforce_stale_measurements` gauge of `/metrics`.
    async fn stale_gauge(&self, token: &str) -> i64 {
        let text = self.text("/metrics", token).await;
        let line = text
            .lines()
            .find(|l| l.starts_with("weldforce_stale_measurements "))
            .unwrap_or_else(|| panic!("no stale gauge in\n{text}"));
        line.rsplit(' ').next().unwrap().parse().unwrap()
    }
}

async fn tokens(s: &Service) -> Tokens {
    Tokens {
        admin: api::create_token(&s.state, Scope::Admin).await.unwrap(),
        ingest: api::create_token(&s.state, Scope::Ingest).await.unwrap(),
        read: api::create_token(&s.state, Scope::Read).await.unwrap(),
    }
}

/// Section `id` (line speed 100 km/h) with the welds of `json_batch(id, n, seed)`, and for
/// its first weld an older re-measurement `{id}-old` (not the weld's latest measurement).
/// Returns the upload job ids and every uploaded measurement (id, heights).
async fn fill(
    s: &Service,
    t: &Tokens,
    id: &str,
    n: usize,
    seed: u64,
) -> (Vec<String>, Vec<(String, Vec<f64>)>) {
    s.call(
        "POST",
        "/api/v1/sections",
        &t.admin,
        Some(&json!({"section_id": id, "name": id, "line_speed_kmh": 100.0, "rail": "54E1"})),
    )
    .await;
    let mut batch = common::json_batch(id, n, seed);
    let mut old = batch["measurements"][0].clone();
    old["measurement_id"] = json!(format!("{id}-old"));
    old["measured_at"] = json!("2025-03-01T10:00:00Z");
    old["heights_mm"] =
        common::json_batch("x", 1, seed + 1)["measurements"][0]["heights_mm"].clone();
    let mut jobs = Vec::new();
    let path = format!("/api/v1/sections/{id}/measurements");
    let r = s.call("POST", &path, &t.ingest, Some(&batch)).await;
    jobs.push(r["job_id"].as_str().unwrap().to_string());
    let r = s
        .call(
            "POST",
            &path,
            &t.ingest,
            Some(&json!({"measurements": [old.clone()]})),
        )
        .await;
    jobs.push(r["job_id"].as_str().unwrap().to_string());
    batch["measurements"].as_array_mut().unwrap().push(old);
    let all = batch["measurements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["measurement_id"].as_str().unwrap().to_string(),
                serde_json::from_value(m["heights_mm"].clone()).unwrap(),
            )
        })
        .collect();
    (jobs, all)
}

/// The section's parameters as the API shows them.
async fn params_of(s: &Service, t: &Tokens, section: &str) -> ModelParams {
    let sec = s
        .call("GET", &format!("/api/v1/sections/{section}"), &t.read, None)
        .await;
    ModelParams {
        vehicle: serde_json::from_value(sec["vehicle"].clone()).unwrap(),
        track: serde_json::from_value(sec["track"].clone()).unwrap(),
    }
}

/// Every stored result of `id` equals a fresh computation under `params` and `config`, by an
/// engine of its own (no cache shared with the service), and carries that model's fingerprint.
async fn assert_fresh(
    s: &Service,
    t: &Tokens,
    id: &str,
    heights: &[f64],
    params: &ModelParams,
    config: &AnalysisConfig,
) -> Vec<SpeedResult> {
    let m = s
        .call("GET", &format!("/api/v1/measurements/{id}"), &t.read, None)
        .await;
    assert_eq!(m["stale"], false, "{id}: {m}");
    assert_eq!(m["status"], "computed", "{id}");
    assert_eq!(
        m["model_fingerprint"].as_str(),
        Some(model_fingerprint(params, config).as_str()),
        "{id}"
    );
    let stored: Vec<SpeedResult> = serde_json::from_value(m["results"].clone()).unwrap();
    let speeds = s.state.config.speeds_for(100.0);
    let profile = Profile::from_heights(5.0, heights.to_vec()).unwrap();
    let fresh = Engine::new(*params)
        .unwrap()
        .analyze(&profile, config, &speeds)
        .unwrap()
        .results;
    assert_eq!(stored.len(), fresh.len(), "{id}");
    for (a, b) in stored.iter().zip(&fresh) {
        assert_eq!((a.speed_kmh, a.direction), (b.speed_kmh, b.direction));
        for (x, y) in [
            (a.max_force_kn, b.max_force_kn),
            (a.min_force_kn, b.min_force_kn),
            (a.max_abs_force_kn, b.max_abs_force_kn),
            (a.position_of_max_mm, b.position_of_max_mm),
            (a.qi, b.qi),
        ] {
            assert!(
                (x - y).abs() <= 1e-9 * y.abs().max(1.0),
                "{id} at {} km/h {:?}: stored {x}, fresh {y}",
                a.speed_kmh,
                a.direction
            );
        }
    }
    stored
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_changed_default_marks_results_stale_until_the_start_up_recompute_has_written_them() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("stale.db");
    let config5 = AnalysisConfig::default();
    let config7 = AnalysisConfig {
        smoothing_points: 7,
        ..AnalysisConfig::default()
    };
    assert_ne!(
        model_fingerprint(&ModelParams::default(), &config5),
        model_fingerprint(&ModelParams::default(), &config7)
    );

    // 1. A database computed under the default model (5-point smoothing).
    let s = Service::start(&db, 5, true).await;
    let t = tokens(&s).await;
    let (jobs_a, meas_a) = fill(&s, &t, "A", 8, 31).await;
    let (jobs_b, meas_b) = fill(&s, &t, "B", 4, 32).await;
    for j in jobs_a.iter().chain(&jobs_b) {
        assert_eq!(s.wait_job(j, &t.read).await["status"], "succeeded");
    }
    let params = params_of(&s, &t, "A").await;
    let mut before = Vec::new();
    for (id, z) in &meas_a {
        before.push(assert_fresh(&s, &t, id, z, &params, &config5).await);
    }
    assert_eq!(s.stale_gauge(&t.read).await, 0);
    let stats = s.call("GET", "/api/v1/statistics", &t.read, None).await;
    assert_eq!(stats["stale_measurements"], 0);
    s.stop().await;

    // 2. Restarted with another default (7-point smoothing), no workers yet: the start-up has
    // queued one recompute job per section and every answer says the results are stale.
    let mut s = Service::start(&db, 7, false).await;
    let open = s.open_recompute_jobs().await;
    assert_eq!(open.len(), 2, "one job per section: {open:?}");
    let queued = s
        .count("SELECT COUNT(*) FROM tasks WHERE status = 'queued'")
        .await;
    assert_eq!(
        queued as usize,
        meas_a.len() + meas_b.len(),
        "every measurement"
    );
    let total = (meas_a.len() + meas_b.len()) as i64;
    assert_eq!(
        s.stale_gauge(&t.read).await,
        total,
        "older re-measurements too"
    );
    for (id, _) in meas_a.iter().chain(&meas_b) {
        let m = s
            .call("GET", &format!("/api/v1/measurements/{id}"), &t.read, None)
            .await;
        assert_eq!(m["stale"], true, "{id}");
        assert_eq!(m["status"], "queued", "{id}: its recomputation");
        assert!(
            !m["results"].as_array().unwrap().is_empty(),
            "old results shown"
        );
    }
    let list = s
        .call("GET", "/api/v1/sections/A/welds", &t.read, None)
        .await;
    let items = list["items"].as_array().unwrap();
    assert_eq!(items.len(), 8);
    assert!(items.iter().all(|w| w["stale"] == true), "{list}");
    assert_eq!(list["stale_measurements"], 8, "one per weld of the list");
    // Another speed of the list reads the same flags.
    let list40 = s
        .call(
            "GET",
            "/api/v1/sections/A/welds?speed_kmh=40",
            &t.read,
            None,
        )
        .await;
    assert!(list40["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["stale"] == true));
    let stats = s.call("GET", "/api/v1/statistics", &t.read, None).await;
    assert_eq!(
        stats["stale_measurements"], 12,
        "the latest measurement of 8 + 4 welds"
    );
    let sec = s
        .call("GET", "/api/v1/sections/B/statistics", &t.read, None)
        .await;
    assert_eq!(sec["stale_measurements"], 4);
    let export = s
        .call(
            "GET",
            "/api/v1/export/welds.json?measurements=all",
            &t.read,
            None,
        )
        .await;
    let rows = export.as_array().unwrap();
    assert!(!rows.is_empty() && rows.iter().all(|r| r["stale"] == true));
    let csv = s.text("/api/v1/export/welds.csv", &t.read).await;
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(",stale"));
    assert!(lines.all(|l| l.ends_with(",true")), "{csv}");
    let page = s.text("/dashboard", &t.read).await;
    assert!(
        page.contains(&format!(
            "{total} results were computed by an older model and are being recomputed."
        )),
        "overview note"
    );
    let page = s.text("/dashboard/sections/A", &t.read).await;
    assert!(page.contains("9 results were computed by an older model"));
    let page = s.text("/dashboard/sections/A/welds/A-w0", &t.read).await;
    assert!(page.contains("The results of this measurement were computed by an older model"));
    // Starting again (before anything ran) queues nothing more: it is all queued.
    let again = requeue_stale(&s.state).await.unwrap();
    assert_eq!(
        (again.sections_changed, again.queued()),
        (0, 0),
        "{again:?}"
    );
    assert_eq!(s.open_recompute_jobs().await, open);

    // 3. The recomputation runs: afterwards nothing is stale and every result is the new
    // model's, as a fresh computation gives it.
    s.start_workers();
    for j in &open {
        assert_eq!(s.wait_job(j, &t.read).await["status"], "succeeded");
    }
    let mut changed = 0;
    for ((id, z), old) in meas_a.iter().zip(&before) {
        let new = assert_fresh(&s, &t, id, z, &params, &config7).await;
        changed += usize::from(new != *old);
    }
    assert!(changed > 0, "the new model gives other numbers");
    for (id, z) in &meas_b {
        assert_fresh(&s, &t, id, z, &params_of(&s, &t, "B").await, &config7).await;
    }
    assert_eq!(s.stale_gauge(&t.read).await, 0);
    let list = s
        .call("GET", "/api/v1/sections/A/welds", &t.read, None)
        .await;
    assert_eq!(list["stale_measurements"], 0);
    assert!(list["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["stale"] == false));
    let stats = s.call("GET", "/api/v1/statistics", &t.read, None).await;
    assert_eq!(stats["stale_measurements"], 0);
    let page = s.text("/dashboard", &t.read).await;
    assert!(!page.contains("computed by an older model"));
    let jobs_before = s.count("SELECT COUNT(*) FROM jobs").await;
    s.stop().await;

    // 4. Restarted once more with the same model: nothing is queued.
    let s = Service::start(&db, 7, false).await;
    assert_eq!(s.count("SELECT COUNT(*) FROM jobs").await, jobs_before);
    assert!(s.open_recompute_jobs().await.is_empty());
    assert_eq!(s.stale_gauge(&t.read).await, 0);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_parameter_change_marks_its_section_stale_until_its_recompute_has_run() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("patch.db");
    let mut s = Service::start(&db, 5, true).await;
    let t = tokens(&s).await;
    let (jobs_a, meas_a) = fill(&s, &t, "A", 5, 41).await;
    let (jobs_b, _) = fill(&s, &t, "B", 3, 42).await;
    for j in jobs_a.iter().chain(&jobs_b) {
        assert_eq!(s.wait_job(j, &t.read).await["status"], "succeeded");
    }
    // A change of the name only: the model is the same, nothing is stale.
    let r = s
        .call(
            "PATCH",
            "/api/v1/sections/A",
            &t.admin,
            Some(&json!({"name": "Renamed"})),
        )
        .await;
    assert!(r["recompute_job_id"].is_null());
    assert_eq!(s.stale_gauge(&t.read).await, 0);

    // A change of the parameters, while no worker runs: A is stale, B is not.
    s.stop_workers().await;
    let r = s
        .call(
            "PATCH",
            "/api/v1/sections/A",
            &t.admin,
            Some(&json!({"vehicle": {"wheel_mass_kg": 1400}})),
        )
        .await;
    let job = r["recompute_job_id"].as_str().unwrap().to_string();
    assert_eq!(s.stale_gauge(&t.read).await, meas_a.len() as i64);
    let a = s
        .call("GET", "/api/v1/sections/A/welds", &t.read, None)
        .await;
    assert_eq!(a["stale_measurements"], 5);
    assert!(a["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["stale"] == true));
    let b = s
        .call("GET", "/api/v1/sections/B/welds", &t.read, None)
        .await;
    assert_eq!(b["stale_measurements"], 0);
    assert!(b["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["stale"] == false));
    let m = s
        .call("GET", "/api/v1/measurements/A-0", &t.read, None)
        .await;
    assert_eq!(
        (m["stale"].clone(), m["status"].clone()),
        (json!(true), json!("queued"))
    );
    let st = s
        .call("GET", "/api/v1/sections/A/statistics", &t.read, None)
        .await;
    assert_eq!(st["stale_measurements"], 5);
    // The start-up scan finds them already queued by the change.
    assert_eq!(requeue_stale(&s.state).await.unwrap().queued(), 0);

    // Until the recompute job has run.
    s.start_workers();
    assert_eq!(s.wait_job(&job, &t.read).await["status"], "succeeded");
    let params = params_of(&s, &t, "A").await;
    assert_eq!(params.vehicle.wheel_mass_kg, 1400.0);
    for (id, z) in &meas_a {
        assert_fresh(&s, &t, id, z, &params, &AnalysisConfig::default()).await;
    }
    assert_eq!(s.stale_gauge(&t.read).await, 0);
    let a = s
        .call("GET", "/api/v1/sections/A/welds", &t.read, None)
        .await;
    assert_eq!(a["stale_measurements"], 0);
    let st = s
        .call("GET", "/api/v1/sections/A/statistics", &t.read, None)
        .await;
    assert_eq!(st["stale_measurements"], 0);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn results_older_than_fingerprints_are_stale_once_the_service_starts() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("legacy.db");
    let s = Service::start(&db, 5, true).await;
    let t = tokens(&s).await;
    let (jobs, meas) = fill(&s, &t, "A", 4, 51).await;
    for j in &jobs {
        s.wait_job(j, &t.read).await;
    }
    // As migration 0005 leaves a database of an older binary: no fingerprint anywhere.
    for sql in [
        "UPDATE measurements SET model_fingerprint = NULL",
        "UPDATE sections SET model_fingerprint = NULL",
        "UPDATE welds SET model_fingerprint = NULL, stale = 0",
    ] {
        s.state.db.execute_sql(sql).await.unwrap();
    }
    // Without a section fingerprint nothing is judged stale.
    assert_eq!(s.stale_gauge(&t.read).await, 0);
    s.stop().await;
    let s = Service::start(&db, 5, false).await;
    assert_eq!(s.stale_gauge(&t.read).await, meas.len() as i64);
    assert_eq!(s.open_recompute_jobs().await.len(), 1);
    let list = s
        .call("GET", "/api/v1/sections/A/welds", &t.read, None)
        .await;
    assert_eq!(list["stale_measurements"], 4);
    s.stop().await;
}

/// The start-up stale scan on a database of about 100 000 measurements (90 910 welds, one in
/// ten measured twice, one in twenty uncomputed), filled through the store as in service.
/// Prints the timings; asserts only what was queued.
/// `cargo test --release --test stale -- --ignored --nocapture`
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "a measurement: run on its own with --ignored --nocapture"]
async fn start_up_stale_scan_on_100k_measurements() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("scan.db");
    let pool = weldforce::store::open(&db, 4).await.unwrap();
    let t0 = Instant::now();
    common::synthetic::fill_section(&pool, "big", 100.0, &[80.0, 100.0], 90_910, 7)
        .await
        .unwrap();
    let (n, computed): (i64, i64) = pool
        .fetch_one_as("SELECT COUNT(*), COUNT(computed_at) FROM measurements")
        .await
        .unwrap();
    eprintln!(
        "filled {n} measurements ({computed} computed) in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    // What the two indexes of migration 0005 cost the writes: the same fill without them.
    let bare = weldforce::store::open(&dir.path().join("bare.db"), 4)
        .await
        .unwrap();
    for sql in ["DROP INDEX measurements_model", "DROP INDEX welds_stale"] {
        bare.execute_sql(sql).await.unwrap();
    }
    let t1 = Instant::now();
    common::synthetic::fill_section(&bare, "big", 100.0, &[80.0, 100.0], 90_910, 7)
        .await
        .unwrap();
    eprintln!(
        "the same fill without the indexes of migration 0005: {:.1} s",
        t1.elapsed().as_secs_f64()
    );
    bare.close().await;
    let state = AppState::with_pool(pool.clone(), ServiceConfig::default());
    let run = |label: &'static str| {
        let state = state.clone();
        async move {
            let t = Instant::now();
            let r = requeue_stale(&state).await.unwrap();
            eprintln!(
                "{label}: scan {:.2} ms, whole start-up step {:.1} ms, {} sections changed, {} queued",
                r.scan.as_secs_f64() * 1e3,
                t.elapsed().as_secs_f64() * 1e3,
                r.sections_changed,
                r.queued()
            );
            r
        }
    };
    // First start of a binary with fingerprints: every computed result is stale.
    let r = run("all stale, none queued").await;
    assert_eq!(r.queued() as i64, computed);
    // Again: all stale, all queued already.
    assert_eq!(run("all stale, all queued").await.queued(), 0);
    // The steady state: every result current, nothing queued.
    pool.execute_sql(
        "UPDATE measurements SET model_fingerprint = \
         (SELECT model_fingerprint FROM sections s WHERE s.section_id = measurements.section_id) \
         WHERE computed_at IS NOT NULL",
    )
    .await
    .unwrap();
    pool.execute_sql("UPDATE tasks SET status = 'done'")
        .await
        .unwrap();
    assert_eq!(run("nothing stale").await.queued(), 0);
    let t = Instant::now();
    let stale = weldforce::store::staleness::count_stale(&pool, None)
        .await
        .unwrap();
    eprintln!(
        "count for /metrics: {stale} in {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(stale, 0);
}
