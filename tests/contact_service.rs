//! The service side of issue 11 (nonlinear Hertz contact), over real HTTP on a real SQLite
//! file: results, lists, exports, statistics and pages say which contact law made each number;
//! a section's `contact_model` (or the service's `--contact` default) decides it, and changing it
//! marks the section's results stale and recomputes them as a parameter change does.
//!
//! Profiles: 1 m records at 5 mm, heights 0 except a 40 mm wide dip. At 140 km/h line speed with
//! Table 1's parameters (Q = 112.5 kN) under `auto`: the 0.8 mm dip needs Hertz at 140 and 300 km/h
//! and loses contact at 300 km/h; the 0.2 mm dip needs Hertz at 300 km/h only (DAF > 2, no loss);
//! the 0.05 mm dip stays linear at every speed.

mod common;

use common::{dip, Live, LiveApp};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use weldforce::analysis::{model_fingerprint, AnalysisConfig};
use weldforce::api::ServiceConfig;
use weldforce::geometry::Profile;
use weldforce::model::{ContactChoice, ContactModel, Direction, Engine, ModelParams};

const LINE_KMH: f64 = 140.0;
/// Table 1's static wheel load (kN).
const Q_KN: f64 = 112.5;

/// The three welds of every section here: (weld id, dip depth in mm).
const WELDS: [(&str, f64); 3] = [("big", 0.8), ("mid", 0.2), ("small", 0.05)];

fn batch(section: &str) -> Value {
    let items: Vec<Value> = WELDS
        .iter()
        .enumerate()
        .map(|(i, (weld, depth))| {
            json!({
                "measurement_id": format!("{section}-{weld}"),
                "weld_id": weld,
                "measured_at": "2026-03-01T10:00:00Z",
                "position_km": 1.0 + i as f64,
                "rail_side": "left",
                "sample_interval_mm": 5.0,
                "heights_mm": dip(*depth),
            })
        })
        .collect();
    json!({ "measurements": items })
}

impl Live {
    /// Creates section `id` at the line speed (with `extra` fields) and uploads the three welds;
    /// returns the upload job.
    async fn section_with_welds(&self, id: &str, extra: Value) -> String {
        let mut body = json!({"section_id": id, "name": id, "line_speed_kmh": LINE_KMH});
        for (k, v) in extra.as_object().unwrap() {
            body[k] = v.clone();
        }
        let s = self
            .ok("POST", "/api/v1/sections", &self.admin(), Some(&body))
            .await;
        assert_eq!(
            s["contact_model"],
            extra.get("contact_model").cloned().unwrap_or(Value::Null)
        );
        let r = self
            .ok(
                "POST",
                &format!("/api/v1/sections/{id}/measurements"),
                &self.live.app.ingest,
                Some(&batch(id)),
            )
            .await;
        r["job_id"].as_str().unwrap().to_string()
    }

    async fn measurement(&self, id: &str) -> Value {
        self.get(&format!("/api/v1/measurements/{id}")).await
    }

    fn config(&self, contact: ContactChoice) -> AnalysisConfig {
        AnalysisConfig {
            contact,
            ..self.live.app.state.config.analysis.clone()
        }
    }

    fn speeds(&self) -> Vec<f64> {
        self.live.app.state.config.speeds_for(LINE_KMH)
    }
}

/// The result of `m` at a speed and direction.
fn result<'a>(m: &'a Value, speed: f64, direction: &str) -> &'a Value {
    m["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["speed_kmh"].as_f64() == Some(speed) && r["direction"] == direction)
        .unwrap_or_else(|| panic!("no result at {speed} {direction}: {m}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The contact laws of every stored result of `m`, by speed then direction.
fn models(m: &Value) -> Vec<(f64, String)> {
    m["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                f(&r["speed_kmh"]),
                r["contact_model"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Every stored result of measurement `id` (heights `z`) equals a fresh engine computation under
/// `config` (contact law included) and carries that model's fingerprint.
async fn assert_computed_with(s: &Live, id: &str, z: &[f64], config: &AnalysisConfig) -> Value {
    let m = s.measurement(id).await;
    assert_eq!(m["status"], "computed", "{id}: {m}");
    assert_eq!(m["stale"], false, "{id}");
    let params = ModelParams::default();
    assert_eq!(
        m["model_fingerprint"].as_str(),
        Some(model_fingerprint(&params, config).as_str()),
        "{id}: the effective configuration's fingerprint"
    );
    let profile = Profile::from_heights(5.0, z.to_vec()).unwrap();
    let fresh = Engine::new(params)
        .unwrap()
        .analyze(&profile, config, &s.speeds())
        .unwrap()
        .results;
    let stored = m["results"].as_array().unwrap();
    assert_eq!(stored.len(), fresh.len(), "{id}");
    for (a, b) in stored.iter().zip(&fresh) {
        let at = format!("{id} at {} km/h {:?}", b.speed_kmh, b.direction);
        assert_eq!(a["contact_model"], b.contact_model.as_str(), "{at}");
        assert_eq!(a["contact_loss"], b.contact_loss, "{at}");
        for (x, y) in [
            (f(&a["max_force_kn"]), b.max_force_kn),
            (f(&a["min_force_kn"]), b.min_force_kn),
            (f(&a["contact_loss_ms"]), b.contact_loss_ms),
        ] {
            assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{at}: {x} vs {y}");
        }
    }
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn under_auto_a_lost_contact_is_computed_with_hertz_and_every_answer_says_so() {
    let mut s = Live::start(|_| {}).await;
    let job = s.section_with_welds("A", json!({})).await;
    s.wait_job(&job).await;
    let auto = s.config(ContactChoice::Auto);
    let big = assert_computed_with(&s, "A-big", &dip(0.8), &auto).await;
    let mid = assert_computed_with(&s, "A-mid", &dip(0.2), &auto).await;
    let small = assert_computed_with(&s, "A-small", &dip(0.05), &auto).await;

    // The weld that loses contact at 300 km/h: Hertz, a time without contact, the force down to
    // −Q exactly (the contact force is zero, not negative).
    for dir in ["forward", "reverse"] {
        let r = result(&big, 300.0, dir);
        assert_eq!(r["contact_model"], "hertz", "{r}");
        assert_eq!(r["contact_loss"], true);
        assert!(f(&r["contact_loss_ms"]) > 0.1, "{r}");
        assert!((f(&r["min_force_kn"]) + Q_KN).abs() < 1e-9, "{r}");
        assert_eq!(result(&big, 40.0, dir)["contact_model"], "linear");
        // The 0.2 mm dip needs Hertz only at 300 km/h (DAF > 2) and keeps contact.
        let m300 = result(&mid, 300.0, dir);
        assert_eq!(m300["contact_model"], "hertz");
        assert_eq!(m300["contact_loss"], false);
        assert_eq!(f(&m300["contact_loss_ms"]), 0.0);
        assert_eq!(result(&mid, LINE_KMH, dir)["contact_model"], "linear");
    }
    // A small weld stays linear everywhere, never losing contact.
    assert!(models(&small).iter().all(|(_, m)| m == "linear"), "{small}");
    assert!(small["results"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["contact_loss"] == false && f(&r["contact_loss_ms"]) == 0.0));

    // The maintenance list names the law of the listed force, at the line speed and another.
    let list = s.get("/api/v1/sections/A/welds").await;
    let row = |list: &Value, weld: &str| -> Value {
        list["items"]
            .as_array()
            .unwrap()
            .iter()
            .find(|w| w["weld_id"] == weld)
            .cloned()
            .unwrap_or_else(|| panic!("no {weld} in {list}"))
    };
    assert_eq!(list["items"][0]["weld_id"], "big", "worst first");
    assert_eq!(row(&list, "big")["contact_model"], "hertz");
    assert_eq!(row(&list, "mid")["contact_model"], "linear");
    assert_eq!(row(&list, "small")["contact_model"], "linear");
    assert_eq!(
        f(&row(&list, "big")["contact_loss_ms"]),
        f(&result(&big, LINE_KMH, "forward")["contact_loss_ms"])
            .max(f(&result(&big, LINE_KMH, "reverse")["contact_loss_ms"]))
    );
    let at300 = s.get("/api/v1/sections/A/welds?speed_kmh=300").await;
    assert_eq!(row(&at300, "mid")["contact_model"], "hertz");
    assert!(f(&row(&at300, "big")["contact_loss_ms"]) > 0.1);
    let at40 = s.get("/api/v1/sections/A/welds?speed_kmh=40").await;
    assert!(at40["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w["contact_model"] == "linear"));

    // The history is computed with the law of the stored result at that speed and direction.
    let h = s
        .get("/api/v1/measurements/A-big/history?speed_kmh=300&direction=forward&points=2000")
        .await;
    assert_eq!(h["contact_model"], "hertz");
    let fmin = h["force_kn"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .fold(f64::INFINITY, f64::min);
    assert!((fmin + Q_KN).abs() < 1e-6, "the history touches −Q: {fmin}");
    let h = s
        .get("/api/v1/measurements/A-small/history?speed_kmh=300")
        .await;
    assert_eq!(h["contact_model"], "linear");

    // Statistics: one weld needed Hertz at the line speed, two at some speed.
    for path in ["/api/v1/sections/A/statistics", "/api/v1/statistics"] {
        let st = s.get(path).await;
        assert_eq!(st["nonlinear_welds"], 1, "{path}");
        assert_eq!(st["nonlinear_welds_any_speed"], 2, "{path}");
    }

    // Exports carry the law and the loss time per speed (the larger force's law).
    let rows = s.get("/api/v1/export/welds.json?speed_kmh=300").await;
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for r in rows {
        let (model, lossy) = match r["weld_id"].as_str().unwrap() {
            "big" => ("hertz", true),
            "mid" => ("hertz", false),
            _ => ("linear", false),
        };
        assert_eq!(r["contact_model"], model, "{r}");
        assert_eq!(f(&r["contact_loss_ms"]) > 0.0, lossy, "{r}");
    }
    let csv = s.text("/api/v1/export/welds.csv?speed_kmh=300").await;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(
        &header[header.len() - 3..],
        ["contact_model", "contact_loss_ms", "stale"],
        "stale stays the last column"
    );
    let big_row: Vec<&str> = lines
        .find(|l| l.contains(",big,"))
        .unwrap()
        .split(',')
        .collect();
    assert_eq!(big_row[col("contact_model")], "hertz");
    let loss: f64 = big_row[col("contact_loss_ms")].parse().unwrap();
    assert!(
        (loss - f(&result(&big, 300.0, "forward")["contact_loss_ms"])).abs() < 1e-9,
        "{loss}"
    );

    // Pages: the worst-welds lists mark the Hertz force, the statistics count, the weld page
    // names the law of each number and of the force history.
    let overview = s.text("/dashboard").await;
    assert!(
        overview.contains("flag hertz"),
        "the worst welds mark Hertz"
    );
    assert!(
        overview.contains("1 at line speed (2 at any speed)"),
        "the count"
    );
    let page = s.text("/dashboard/sections/A").await;
    assert!(page.contains("flag hertz") && page.contains("1 of 3 welds with results needed"));
    assert!(
        page.contains("auto (linear; Hertz where the linear result is not valid) — the service")
    );
    let page = s
        .text("/dashboard/sections/A/welds/big?speed_kmh=300")
        .await;
    assert!(page.contains("Time without contact (ms)") && page.contains("Contact model"));
    assert!(
        page.contains("300 km/h, forward: nonlinear Hertz contact"),
        "chart title"
    );
    assert!(
        page.contains("the wheel leaves the rail for"),
        "the flag says how long"
    );
    let page = s.text("/dashboard/sections/A/welds/small").await;
    assert!(page.contains(": linear contact (Eq. 36)"));
    assert!(!page.contains("flag hertz"));
    s.stop_workers().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_sections_contact_model_decides_and_a_change_requeues_its_measurements() {
    let mut s = Live::start(|_| {}).await;
    let job = s
        .section_with_welds("L", json!({"contact_model": "linear"}))
        .await;
    s.wait_job(&job).await;
    // Linear even where the linear law is not valid: below −Q, with its time below −Q.
    let linear = s.config(ContactChoice::Linear);
    let big = assert_computed_with(&s, "L-big", &dip(0.8), &linear).await;
    assert!(models(&big).iter().all(|(_, m)| m == "linear"), "{big}");
    let r = result(&big, 300.0, "forward");
    assert!(f(&r["min_force_kn"]) < -Q_KN && r["contact_loss"] == true);
    assert!(f(&r["contact_loss_ms"]) > 0.0 && r["outside_linear_range"] == true);
    let st = s.get("/api/v1/sections/L/statistics").await;
    assert_eq!(
        (
            st["nonlinear_welds"].clone(),
            st["nonlinear_welds_any_speed"].clone()
        ),
        (json!(0), json!(0))
    );
    let page = s.text("/dashboard/sections/L").await;
    assert!(
        page.contains("contact linear (Eq. 36)"),
        "the section's own choice"
    );
    assert!(!page.contains("flag hertz"));

    // A change of the contact law: results stale at once, one recompute job for every
    // measurement, exactly as a parameter change.
    s.stop_workers().await;
    let p = s
        .ok(
            "PATCH",
            "/api/v1/sections/L",
            &s.admin(),
            Some(&json!({"contact_model": "hertz"})),
        )
        .await;
    assert_eq!(p["contact_model"], "hertz");
    let job = p["recompute_job_id"]
        .as_str()
        .expect("a recompute job")
        .to_string();
    let j = s.get(&format!("/api/v1/jobs/{job}")).await;
    assert_eq!(j["total"], 3);
    let m = s.measurement("L-big").await;
    assert_eq!(
        (m["stale"].clone(), m["status"].clone()),
        (json!(true), json!("queued"))
    );
    let list = s.get("/api/v1/sections/L/welds").await;
    assert_eq!(list["stale_measurements"], 3);
    s.start_workers();
    s.wait_job(&job).await;
    let hertz = s.config(ContactChoice::Hertz);
    for (weld, depth) in WELDS {
        let m = assert_computed_with(&s, &format!("L-{weld}"), &dip(depth), &hertz).await;
        assert!(models(&m).iter().all(|(_, m)| m == "hertz"), "{weld}: {m}");
    }
    let st = s.get("/api/v1/sections/L/statistics").await;
    assert_eq!(
        st["nonlinear_welds"], 3,
        "every computed weld of a hertz section"
    );
    assert_eq!(st["stale_measurements"], 0);
    let h = s
        .get("/api/v1/measurements/L-small/history?speed_kmh=40")
        .await;
    assert_eq!(
        h["contact_model"], "hertz",
        "the section's law, also for a small weld"
    );
    // With Hertz a small weld agrees with the linear spring to the linearisation error.
    let small_h = s.measurement("L-small").await;
    let lin = Engine::new(ModelParams::default())
        .unwrap()
        .analyze(
            &Profile::from_heights(5.0, dip(0.05)).unwrap(),
            &linear,
            &[40.0],
        )
        .unwrap();
    let a = f(&result(&small_h, 40.0, "forward")["max_force_kn"]);
    let b = lin.results[0].max_force_kn;
    assert!((a - b).abs() < 0.05 * b.abs(), "hertz {a} vs linear {b}");

    // Back to the service's default (null): auto again, requeued again.
    let p = s
        .ok(
            "PATCH",
            "/api/v1/sections/L",
            &s.admin(),
            Some(&json!({"contact_model": null})),
        )
        .await;
    assert_eq!(p["contact_model"], Value::Null);
    s.wait_job(p["recompute_job_id"].as_str().expect("requeued"))
        .await;
    let auto = s.config(ContactChoice::Auto);
    assert_computed_with(&s, "L-big", &dip(0.8), &auto).await;
    assert_computed_with(&s, "L-small", &dip(0.05), &auto).await;
    // The same choice again, or another field only, changes no result: no job.
    for body in [json!({"contact_model": null}), json!({"name": "renamed"})] {
        let p = s
            .ok("PATCH", "/api/v1/sections/L", &s.admin(), Some(&body))
            .await;
        assert_eq!(p["recompute_job_id"], Value::Null, "{body}");
        assert_eq!(p["contact_model"], Value::Null);
    }
    // Choosing explicitly the default it already follows stores the choice, queues nothing.
    let p = s
        .ok(
            "PATCH",
            "/api/v1/sections/L",
            &s.admin(),
            Some(&json!({"contact_model": "auto"})),
        )
        .await;
    assert_eq!(p["recompute_job_id"], Value::Null);
    let d = s.get("/api/v1/sections/L").await;
    assert_eq!(d["contact_model"], "auto");
    assert_eq!(s.measurement("L-big").await["stale"], false);
    s.stop_workers().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_contact_model_is_a_422_naming_the_field() {
    let s = Live::start(|_| {}).await;
    for bad in [
        json!("quadratic"),
        json!("Hertz"),
        json!(3),
        json!(["auto"]),
    ] {
        let body =
            json!({"section_id": "X", "name": "x", "line_speed_kmh": 100.0, "contact_model": bad});
        let r = s
            .raw("POST", "/api/v1/sections", &s.admin(), Some(&body))
            .await;
        assert_eq!(r.status, 422, "{bad}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.header("content-type"), Some("application/problem+json"));
        let p = r.json();
        assert_eq!(p["errors"][0]["field"], "contact_model", "{p}");
        assert!(
            p["errors"][0]["reason"]
                .as_str()
                .unwrap()
                .contains("linear, hertz, auto"),
            "{p}"
        );
    }
    assert_eq!(
        s.raw("GET", "/api/v1/sections/X", &s.read(), None)
            .await
            .status,
        404,
        "nothing stored"
    );
    s.ok(
        "POST",
        "/api/v1/sections",
        &s.admin(),
        Some(&json!({"section_id": "X", "name": "x", "line_speed_kmh": 100.0, "contact_model": "auto"})),
    )
    .await;
    let r = s
        .raw(
            "PATCH",
            "/api/v1/sections/X",
            &s.admin(),
            Some(&json!({"contact_model": "nonlinear"})),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json()["errors"][0]["field"], "contact_model");
    assert_eq!(
        s.get("/api/v1/sections/X").await["contact_model"],
        "auto",
        "unchanged"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_service_default_applies_to_sections_without_a_choice_and_a_new_one_requeues_them() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("default.db");
    let with = |contact: ContactChoice| {
        let db = db.clone();
        move |c: &mut ServiceConfig| {
            c.database = db.into();
            c.analysis.contact = contact;
        }
    };
    // `serve --contact linear`: the section follows the service's default.
    let state = weldforce::api::test_state_with(&db, with(ContactChoice::Linear))
        .await
        .unwrap();
    let admin = weldforce::api::create_token(&state, weldforce::store::tokens::Scope::Admin)
        .await
        .unwrap();
    let router = weldforce::web::router(state.clone());
    let call = |router: axum::Router, method: &'static str, path: String, body: Value| {
        let admin = admin.clone();
        async move {
            use http_body_util::BodyExt;
            use tower::ServiceExt;
            let req = axum::http::Request::builder()
                .method(method)
                .uri(path)
                .header("authorization", format!("Bearer {admin}"))
                .header("content-type", "application/json")
                .body(axum::body::Body::from(serde_json::to_vec(&body).unwrap()))
                .unwrap();
            let r = router.oneshot(req).await.unwrap();
            let status = r.status().as_u16();
            let bytes = r.into_body().collect().await.unwrap().to_bytes();
            assert!(
                (200..300).contains(&status),
                "{method} -> {status}: {bytes:?}"
            );
            serde_json::from_slice::<Value>(&bytes).unwrap_or(Value::Null)
        }
    };
    call(
        router.clone(),
        "POST",
        "/api/v1/sections".into(),
        json!({"section_id": "D", "name": "d", "line_speed_kmh": LINE_KMH}),
    )
    .await;
    let up = call(
        router.clone(),
        "POST",
        "/api/v1/sections/D/measurements".into(),
        batch("D"),
    )
    .await;
    let workers = weldforce::jobs::start_workers(&state);
    let job = up["job_id"].as_str().unwrap().to_string();
    let start = Instant::now();
    loop {
        let j = call(
            router.clone(),
            "GET",
            format!("/api/v1/jobs/{job}"),
            Value::Null,
        )
        .await;
        if j["status"] == "succeeded" {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "{j}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let m = call(
        router.clone(),
        "GET",
        "/api/v1/measurements/D-big".into(),
        Value::Null,
    )
    .await;
    assert!(models(&m).iter().all(|(_, m)| m == "linear"), "{m}");
    workers.shutdown(Duration::from_secs(30)).await;
    drop(router);
    state.db.close().await;
    drop(state);

    // Restarted with `--contact auto`: the section's results are stale and queued at start-up.
    let state = weldforce::api::test_state_with(&db, with(ContactChoice::Auto))
        .await
        .unwrap();
    let router = weldforce::web::router(state.clone());
    let m = call(
        router.clone(),
        "GET",
        "/api/v1/measurements/D-big".into(),
        Value::Null,
    )
    .await;
    assert_eq!(m["stale"], true, "{m}");
    assert_eq!(m["status"], "queued");
    let workers = weldforce::jobs::start_workers(&state);
    let start = Instant::now();
    loop {
        let m = call(
            router.clone(),
            "GET",
            "/api/v1/measurements/D-big".into(),
            Value::Null,
        )
        .await;
        if m["stale"] == false && m["status"] == "computed" {
            assert_eq!(
                result(&m, 300.0, "forward")["contact_model"],
                "hertz",
                "{m}"
            );
            assert_eq!(result(&m, 40.0, "forward")["contact_model"], "linear");
            let fp = model_fingerprint(
                &ModelParams::default(),
                &AnalysisConfig {
                    contact: ContactChoice::Auto,
                    ..AnalysisConfig::default()
                },
            );
            assert_eq!(m["model_fingerprint"].as_str(), Some(fp.as_str()));
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "{m}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    workers.shutdown(Duration::from_secs(30)).await;
    state.db.close().await;
}

/// The store's derivations, on synthetic results with the directions made by different laws:
/// the weld summary names the law of its larger force, the statistics' compact scan counts the
/// nonlinear welds as the reference loaders reading the results table do.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_weld_summary_names_the_law_of_its_larger_force_and_every_loader_counts_alike() {
    use weldforce::analysis::{SpeedResult, WeldAnalysis};
    use weldforce::store::measurements::{self, NewMeasurement};
    use weldforce::store::population::{self, PopulationFilter};
    use weldforce::store::results::{self, Computed};
    use weldforce::store::sections::{self, Section};
    let dir = tempfile::tempdir().unwrap();
    let pool = weldforce::store::open(&dir.path().join("s.db"), 2)
        .await
        .unwrap();
    let now = "2026-01-01T00:00:00Z";
    sections::insert(
        &pool,
        &Section {
            section_id: "s".into(),
            name: "s".into(),
            line_speed_kmh: 100.0,
            rail: "54E1".into(),
            vehicle: Default::default(),
            track: Default::default(),
            contact_model: Some(ContactChoice::Auto),
            levels: None,
            created_at: now.into(),
            updated_at: now.into(),
        },
    )
    .await
    .unwrap();
    // (weld, forward (force, law), reverse (force, law), 200 km/h law): the law of the listed
    // force at 100 km/h is the one of the larger force; ties go to Hertz.
    use ContactModel::{Hertz, Linear};
    let cases = [
        ("a", (200.0, Hertz), (150.0, Linear), Linear, Some("hertz")),
        ("b", (100.0, Hertz), (150.0, Linear), Linear, Some("linear")),
        ("c", (120.0, Linear), (120.0, Hertz), Linear, Some("hertz")),
        ("d", (50.0, Linear), (60.0, Linear), Hertz, Some("linear")),
        ("e", (50.0, Linear), (60.0, Linear), Linear, Some("linear")),
        ("f", (0.0, Linear), (0.0, Linear), Linear, None),
    ];
    let new: Vec<NewMeasurement> = cases
        .iter()
        .map(|(w, ..)| NewMeasurement {
            measurement_id: format!("m-{w}"),
            section_id: "s".into(),
            weld_id: (*w).into(),
            measured_at: now.into(),
            position_km: None,
            rail_side: None,
            sample_interval_mm: 5.0,
            x0_mm: 0.0,
            heights_mm: vec![0.0; 4],
            content_sha256: (*w).into(),
            max_abs_inclination_mrad: 1.0,
            max_abs_inclination_25mm_mrad: 1.0,
            warnings: Vec::new(),
        })
        .collect();
    let mut tx = weldforce::store::begin_write(&pool).await.unwrap();
    measurements::insert_many(&mut tx, &new.iter().collect::<Vec<_>>(), now)
        .await
        .unwrap();
    tx.commit().await.unwrap();
    let res = |speed: f64, direction, force: f64, model: ContactModel| SpeedResult {
        speed_kmh: speed,
        direction,
        max_force_kn: force,
        min_force_kn: -10.0,
        max_abs_force_kn: force,
        time_of_max_ms: 1.0,
        position_of_max_mm: 1.0,
        daf: 1.0 + force / Q_KN,
        contact_loss: model == Hertz,
        outside_linear_range: false,
        contact_model: model,
        contact_loss_ms: if model == Hertz { force / 100.0 } else { 0.0 },
        qi: 1.0,
    };
    let computed: Vec<Computed> = cases
        .iter()
        .filter(|c| c.4.is_some())
        .map(|(w, fw, rv, at200, _)| Computed {
            measurement_id: format!("m-{w}"),
            line_speed_kmh: 100.0,
            analysis: WeldAnalysis {
                samples: 4,
                smoothed_samples: 4,
                sample_interval_mm: 5.0,
                max_abs_inclination_mrad: 1.0,
                max_abs_inclination_25mm_mrad: 1.0,
                results: vec![
                    res(100.0, Direction::Forward, fw.0, fw.1),
                    res(100.0, Direction::Reverse, rv.0, rv.1),
                    res(200.0, Direction::Forward, 300.0, *at200),
                    res(200.0, Direction::Reverse, 310.0, Linear),
                ],
            },
            model_fingerprint: None,
        })
        .collect();
    let mut tx = weldforce::store::begin_write(&pool).await.unwrap();
    results::write(&mut tx, &computed.iter().collect::<Vec<_>>(), now)
        .await
        .unwrap();
    tx.commit().await.unwrap();
    let rows: Vec<(String, Option<String>, Option<f64>)> = pool
        .fetch_all_as("SELECT weld_id, contact_model, contact_loss_ms FROM welds ORDER BY weld_id")
        .await
        .unwrap();
    for ((weld, model, loss), case) in rows.iter().zip(&cases) {
        assert_eq!(weld, case.0);
        assert_eq!(model.as_deref(), case.4, "{weld}");
        let want = [case.1, case.2]
            .iter()
            .map(|(f, m)| if *m == Hertz { f / 100.0 } else { 0.0 })
            .fold(0.0, f64::max);
        assert_eq!(*loss, case.4.map(|_| want), "{weld}: the longer loss");
    }
    // The maintenance list at another speed derives the same way.
    let q = |speed| weldforce::store::welds::WeldQuery {
        section_id: "s".into(),
        speed_kmh: speed,
        sort: (weldforce::store::welds::WeldSort::WeldId, false),
        qi_gt: None,
        force_gt_kn: None,
        contact_loss: None,
        warnings: None,
        ranges: vec![],
        range_column: weldforce::store::welds::WeldSort::Qi,
        only_weld_ids: None,
        limit: 100,
        offset: 0,
    };
    let at200 = weldforce::store::welds::list(&pool, &q(200.0))
        .await
        .unwrap();
    assert!(
        at200
            .iter()
            .filter(|w| w.computed_at.is_some())
            .all(|w| w.contact_model == Some(Linear)),
        "310 kN reverse is linear everywhere"
    );
    // Statistics: a, b, c have a Hertz result at the line speed; d only at 200 km/h.
    let filter = PopulationFilter::default();
    let compact = population::load_compact(&pool, &filter).await.unwrap();
    assert!(compact.compact);
    assert_eq!(
        (compact.nonlinear_welds, compact.nonlinear_welds_any_speed),
        (3, 4)
    );
    for reference in [
        population::load(&pool, &filter).await.unwrap(),
        population::load_with_speeds(&pool, &filter, &[100.0, 200.0])
            .await
            .unwrap(),
    ] {
        assert_eq!(
            (
                reference.nonlinear_welds,
                reference.nonlinear_welds_any_speed
            ),
            (3, 4),
            "pivoted: {}",
            reference.pivoted
        );
    }
    // The compact form written from memory is the one derived from the stored rows.
    let read = || async {
        let v: Vec<(String, i64, i64)> = pool
            .fetch_all_as(
                "SELECT measurement_id, nonlinear_line_speed, nonlinear_any_speed \
                 FROM measurement_forces ORDER BY measurement_id",
            )
            .await
            .unwrap();
        v
    };
    let written = read().await;
    let mut tx = weldforce::store::begin_write(&pool).await.unwrap();
    population::write_compact_forces(&mut tx, written.iter().map(|r| r.0.as_str()))
        .await
        .unwrap();
    tx.commit().await.unwrap();
    assert_eq!(written, read().await);
}

/// A database written before migration 0007 (schema 0001–0006, results of the linear engine):
/// it opens, its results read as linear, the start-up marks them stale (MODEL_VERSION 3) and
/// the recomputation writes the contact law's own.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_database_from_before_the_contact_model_reads_as_linear_and_is_recomputed() {
    use sqlx::sqlite::SqliteConnectOptions;
    if weldforce::store::test_postgres::backend_is_postgres() {
        eprintln!("SQLite only: a database file from before migration 0007");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("old.db");
    // The schema as it was: migrations 0001–0006 only.
    let old = dir.path().join("old-migrations");
    std::fs::create_dir(&old).unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations");
    for e in std::fs::read_dir(&src).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.as_str() < "0007" {
            std::fs::copy(e.path(), old.join(&name)).unwrap();
        }
    }
    let pool = sqlx::SqlitePool::connect_with(
        SqliteConnectOptions::new()
            .filename(&db)
            .create_if_missing(true),
    )
    .await
    .unwrap();
    sqlx::migrate::Migrator::new(old.as_path())
        .await
        .unwrap()
        .run(&pool)
        .await
        .unwrap();
    let vehicle = serde_json::to_string(&weldforce::model::VehicleParams::default()).unwrap();
    let track = serde_json::to_string(&weldforce::model::TrackParams::default()).unwrap();
    let at = "2026-01-01T00:00:00Z";
    sqlx::query(
        "INSERT INTO sections (section_id, name, line_speed_kmh, rail, vehicle, track, created_at, \
         updated_at, model_fingerprint) VALUES ('O', 'old', ?, '54E1', ?, ?, ?, ?, 'feedfeedfeedfeed')",
    )
    .bind(LINE_KMH)
    .bind(&vehicle)
    .bind(&track)
    .bind(at)
    .bind(at)
    .execute(&pool)
    .await
    .unwrap();
    let z = dip(0.8);
    sqlx::query(
        "INSERT INTO measurements (measurement_id, section_id, weld_id, measured_at, \
         sample_interval_mm, x0_mm, samples, heights_mm, content_sha256, max_abs_inclination_mrad, \
         max_abs_inclination_25mm_mrad, line_speed_kmh, line_speed_qi, computed_at, created_at, \
         model_fingerprint, warnings) \
         VALUES ('O-big', 'O', 'big', ?, 5.0, 0.0, ?, ?, 'x', 100.0, 30.0, ?, 9.0, ?, ?, \
         'feedfeedfeedfeed', '[]')",
    )
    .bind(at)
    .bind(z.len() as i64)
    .bind(weldforce::store::encode_heights(&z))
    .bind(LINE_KMH)
    .bind(at)
    .bind(at)
    .execute(&pool)
    .await
    .unwrap();
    for speed in [40.0, LINE_KMH, 300.0] {
        for dir in ["forward", "reverse"] {
            sqlx::query(
                "INSERT INTO results (measurement_id, speed_kmh, direction, max_force_kn, \
                 min_force_kn, max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, \
                 contact_loss, outside_linear_range, qi, computed_at) \
                 VALUES ('O-big', ?, ?, 300.0, -200.0, 300.0, 1.0, 500.0, 3.7, 1, 1, 9.0, ?)",
            )
            .bind(speed)
            .bind(dir)
            .bind(at)
            .execute(&pool)
            .await
            .unwrap();
        }
    }
    // The welds row as migration 0004's backfill derives it.
    let sql = std::fs::read_to_string(src.join("0004_welds.sql")).unwrap();
    sqlx::raw_sql(&sql[sql.find("WITH k(").unwrap()..])
        .execute(&pool)
        .await
        .unwrap();
    pool.close().await;

    // Opened by this binary: migration 0007, the compact forces backfilled, the stale scan.
    let mut s = Live {
        live: LiveApp::start(|c| c.database = db.clone().into()).await,
        workers: None,
    };
    let m = s.measurement("O-big").await;
    assert_eq!(
        (m["stale"].clone(), m["status"].clone()),
        (json!(true), json!("queued")),
        "{m}"
    );
    assert!(
        models(&m).iter().all(|(_, m)| m == "linear"),
        "old rows are linear: {m}"
    );
    assert!(m["results"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| f(&r["contact_loss_ms"]) == 0.0));
    let list = s.get("/api/v1/sections/O/welds").await;
    assert_eq!(list["items"][0]["contact_model"], "linear");
    assert_eq!(list["items"][0]["stale"], true);
    let st = s.get("/api/v1/sections/O/statistics").await;
    assert_eq!(
        (
            st["nonlinear_welds"].clone(),
            st["stale_measurements"].clone()
        ),
        (json!(0), json!(1))
    );
    s.start_workers();
    let start = Instant::now();
    let m = loop {
        let m = s.measurement("O-big").await;
        if m["stale"] == false && m["status"] == "computed" {
            break m;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "{m}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_computed_with(&s, "O-big", &z, &s.config(ContactChoice::Auto)).await;
    assert_eq!(result(&m, 300.0, "forward")["contact_model"], "hertz");
    let list = s.get("/api/v1/sections/O/welds").await;
    assert_eq!(list["items"][0]["contact_model"], "hertz");
    let st = s.get("/api/v1/sections/O/statistics").await;
    assert_eq!(
        (
            st["nonlinear_welds"].clone(),
            st["stale_measurements"].clone()
        ),
        (json!(1), json!(0))
    );
    s.stop_workers().await;
}
