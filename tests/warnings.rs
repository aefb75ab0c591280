//! Data-quality warnings in the service (issue 10): found at upload on every path (JSON, long
//! CSV, RAILPROF), never rejecting it; stored with the measurement (migration 0006) and served
//! by `GET /api/v1/measurements/{id}`; the maintenance list filters on them and counts them;
//! the dashboard shows them; measurements stored before the migration are checked at start-up.
//! Every API answer is validated against openapi.yaml.

mod common;

use common::{App, Resp};
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};
use weldforce::geometry::{check_quality, Profile};

const SECTION: &str = "S";
const LINE_SPEED: f64 = 100.0;
/// The spike of the spiky welds: 0.3 mm on one sample, far from the weld (x = 200 mm).
const SPIKE_INDEX: usize = 40;
const SPIKE_MM: f64 = 0.3;
/// The offset of the unreferenced welds: the whole record, ends included, 0.5 mm up.
const OFFSET_MM: f64 = 0.5;

/// A synthetic weld record (201 samples at 5 mm), checked to be clean, so that any warning
/// below comes from the defect the test puts in.
fn clean_heights(seed: u64) -> Vec<f64> {
    let p = weldforce::synth::WeldGenerator::new(seed).next_profile();
    assert_eq!(check_quality(&p), vec![], "seed {seed} is a clean record");
    p.z_mm
}

fn spiky(mut z: Vec<f64>) -> Vec<f64> {
    z[SPIKE_INDEX] += SPIKE_MM;
    z
}

fn offset(z: Vec<f64>) -> Vec<f64> {
    z.into_iter().map(|v| v + OFFSET_MM).collect()
}

/// The kinds of weld the tests upload.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Clean,
    Spiky,
    Offset,
}

impl Kind {
    fn heights(self, seed: u64) -> Vec<f64> {
        match self {
            Kind::Clean => clean_heights(seed),
            Kind::Spiky => spiky(clean_heights(seed)),
            Kind::Offset => offset(clean_heights(seed)),
        }
    }
}

fn item(id: &str, weld: &str, i: usize, z: &[f64]) -> Value {
    json!({
        "measurement_id": id, "weld_id": weld, "measured_at": "2026-03-01T10:00:00Z",
        "position_km": 1.0 + i as f64 * 0.05, "rail_side": "left",
        "sample_interval_mm": 5.0, "heights_mm": z,
    })
}

impl App {
    async fn section(&self) {
        let r = self
            .json(
                "POST",
                "/api/v1/sections",
                Some(&self.admin),
                &json!({"section_id": SECTION, "name": "Warnings <test>", "line_speed_kmh": LINE_SPEED, "rail": "54E1"}),
            )
            .await;
        assert_eq!(r.status, 201, "{}", r.text());
    }

    async fn upload(&self, content_type: &str, path: &str, body: Vec<u8>) -> Resp {
        let r = self
            .req("POST", path, Some(&self.ingest), Some(content_type), body)
            .await;
        assert_eq!(
            r.status,
            202,
            "warnings never reject an upload: {}",
            r.text()
        );
        r
    }

    async fn wait_job(&self, job_id: &str) {
        let start = Instant::now();
        loop {
            let j = self
                .get(&format!("/api/v1/jobs/{job_id}"), Some(&self.read))
                .await
                .json();
            if j["status"] == "succeeded" {
                return;
            }
            assert_ne!(j["status"], "failed", "{j}");
            assert!(start.elapsed() < Duration::from_secs(120), "{j}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// The warning codes of a measurement, in the order served.
    async fn codes(&self, measurement_id: &str) -> Vec<String> {
        let m = self.measurement(measurement_id).await;
        m["warnings"]
            .as_array()
            .unwrap_or_else(|| panic!("warnings is a list: {m}"))
            .iter()
            .map(|w| w["code"].as_str().unwrap_or_default().to_string())
            .collect()
    }

    async fn measurement(&self, measurement_id: &str) -> Value {
        let r = self
            .get(
                &format!("/api/v1/measurements/{measurement_id}"),
                Some(&self.read),
            )
            .await;
        assert_eq!(r.status, 200, "{}", r.text());
        r.json()
    }

    /// Every page of the maintenance list with `query`, in order.
    async fn weld_list(&self, query: &str) -> Vec<Value> {
        let mut out = Vec::new();
        let mut cursor: Option<String> = None;
        loop {
            let mut path = format!("/api/v1/sections/{SECTION}/welds?{query}");
            if let Some(c) = &cursor {
                path.push_str(&format!("&cursor={c}"));
            }
            let r = self.get(&path, Some(&self.read)).await;
            assert_eq!(r.status, 200, "{path}: {}", r.text());
            let page = r.json();
            out.extend(page["items"].as_array().cloned().unwrap_or_default());
            match page["next_cursor"].as_str() {
                Some(c) => cursor = Some(c.to_string()),
                None => return out,
            }
        }
    }

    async fn weld_ids(&self, query: &str) -> BTreeSet<String> {
        self.weld_list(query)
            .await
            .iter()
            .map(|w| w["weld_id"].as_str().unwrap_or_default().to_string())
            .collect()
    }

    async fn page(&self, path: &str) -> String {
        let r = self
            .send("GET", path, Some(&self.read), None, vec![], &[])
            .await;
        assert_eq!(r.status, 200, "{path}: {}", r.text());
        String::from_utf8_lossy(&r.body).into_owned()
    }
}

fn set(ids: &[&str]) -> BTreeSet<String> {
    ids.iter().map(|s| s.to_string()).collect()
}

/// Text as the dashboard's HTML writes it.
fn escaped(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[tokio::test]
async fn a_json_batch_stores_warnings_that_the_api_list_and_dashboard_show() {
    let app = App::new().await;
    app.section().await;
    let batch = json!({"measurements": [
        item("m-clean", "w-clean", 0, &Kind::Clean.heights(1)),
        item("m-spike", "w-spike", 1, &Kind::Spiky.heights(2)),
        item("m-offset", "w-offset", 2, &Kind::Offset.heights(3)),
    ]});
    let r = app
        .upload(
            "application/json",
            &format!("/api/v1/sections/{SECTION}/measurements"),
            serde_json::to_vec(&batch).unwrap(),
        )
        .await;
    assert_eq!(r.json()["created"], 3, "all three stored: {}", r.text());
    let job = r.json()["job_id"].as_str().unwrap().to_string();

    // Found at upload: served before any result exists.
    assert_eq!(app.codes("m-clean").await, Vec::<String>::new());
    let m = app.measurement("m-spike").await;
    assert_eq!(m["status"], "queued");
    let w = &m["warnings"][0];
    assert_eq!(w["code"], "spike", "{m}");
    let at = w["position_mm"].as_f64().unwrap();
    assert!(
        (at - 5.0 * SPIKE_INDEX as f64).abs() <= 5.0,
        "at the spiked sample: {at}"
    );
    assert!(!w["detail"].as_str().unwrap().is_empty());
    assert_eq!(app.codes("m-spike").await, vec!["spike"], "only the spike");
    assert!(
        app.codes("m-offset")
            .await
            .contains(&"not_chord_referenced".to_string()),
        "{}",
        app.measurement("m-offset").await
    );

    // The filter, before and after the workers wrote the results (each write refreshes the
    // weld rows: the count must survive it), at the line speed and at another speed.
    let warned = set(&["w-offset", "w-spike"]);
    assert_eq!(app.weld_ids("warnings=true").await, warned);
    assert_eq!(app.weld_ids("warnings=false").await, set(&["w-clean"]));
    let workers = weldforce::jobs::start_workers(&app.state);
    app.wait_job(&job).await;
    workers.shutdown(Duration::from_secs(10)).await;
    assert_eq!(app.measurement("m-spike").await["status"], "computed");
    for q in [
        "",
        "&sort=-qi",
        "&sort=weld_id",
        "&speed_kmh=80",
        "&limit=1",
    ] {
        assert_eq!(
            app.weld_ids(&format!("warnings=true{q}")).await,
            warned,
            "{q}"
        );
        assert_eq!(
            app.weld_ids(&format!("warnings=false{q}")).await,
            set(&["w-clean"]),
            "{q}"
        );
    }
    let all = app.weld_list("").await;
    assert_eq!(all.len(), 3);
    for w in &all {
        let n = w["warnings_count"].as_i64().unwrap();
        let id = w["weld_id"].as_str().unwrap();
        assert_eq!(n > 0, warned.contains(id), "{w}");
        assert!(w["max_abs_force_kn"].is_number(), "computed: {w}");
    }
    // The filter combines with the others.
    assert_eq!(
        app.weld_ids("warnings=true&contact_loss=false&force_gt_kn=-1")
            .await
            .len()
            + app
                .weld_ids("warnings=true&contact_loss=true&force_gt_kn=-1")
                .await
                .len(),
        2
    );

    // Invalid values are problem+json like the other filters' (documented in openapi.yaml).
    for bad in ["yes", "1", ""] {
        let r = app
            .get(
                &format!("/api/v1/sections/{SECTION}/welds?warnings={bad}"),
                Some(&app.read),
            )
            .await;
        assert!(matches!(r.status, 400 | 422), "{bad}: {}", r.status);
        assert_eq!(r.header("content-type"), Some("application/problem+json"));
    }

    // The dashboard: the weld page lists each warning (code, position, detail) and marks it on
    // the geometry chart; a clean weld says so; section and overview count the welds.
    let html = app
        .page(&format!("/dashboard/sections/{SECTION}/welds/w-spike"))
        .await;
    assert!(html.contains("Data-quality warnings"), "{html}");
    assert!(html.contains("<code>spike</code>"));
    assert!(html.contains(&escaped(w["detail"].as_str().unwrap())));
    assert!(html.contains("data-quality warning"), "the chart's mark");
    let html = app
        .page(&format!("/dashboard/sections/{SECTION}/welds/w-clean"))
        .await;
    assert!(html.contains("None: the record passed every data-quality check."));
    assert!(!html.contains("<code>spike</code>"));
    let html = app.page(&format!("/dashboard/sections/{SECTION}")).await;
    assert!(html.contains("Welds with data-quality warnings"), "{html}");
    assert!(html.contains("with warnings (2)"));
    let html = app
        .page(&format!("/dashboard/sections/{SECTION}?warnings=true"))
        .await;
    assert!(html.contains("w-spike") && html.contains("w-offset"));
    assert!(!html.contains(">w-clean<"), "filtered out");
    let r = app
        .send(
            "GET",
            &format!("/dashboard/sections/{SECTION}?warnings=maybe"),
            Some(&app.read),
            None,
            vec![],
            &[],
        )
        .await;
    assert_eq!(r.status, 400);
    let html = app.page("/dashboard").await;
    assert!(
        html.contains(&format!(
            "href=\"/dashboard/sections/{SECTION}?warnings=true#maintenance\">2<"
        )),
        "{html}"
    );
}

#[tokio::test]
async fn csv_and_railprof_uploads_store_warnings_too() {
    let app = App::new().await;
    app.section().await;
    // Long CSV: a spiky record on a uniform grid, and a clean one whose x positions are
    // uneven (one step 0.8 % long: accepted, within the 1 % tolerance, but notable). The
    // spacing is seen only here, at upload: the stored profile is uniform.
    let mut csv =
        String::from("measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm\n");
    for (id, z, jitter) in [
        ("c-spike", Kind::Spiky.heights(4), false),
        ("c-spacing", Kind::Clean.heights(5), true),
    ] {
        for (i, v) in z.iter().enumerate() {
            let x = 5.0 * i as f64 + if jitter && i > 100 { 0.04 } else { 0.0 };
            csv.push_str(&format!(
                "{id},w-{id},2026-03-01T10:00:00Z,2.0,right,{x},{v}\n"
            ));
        }
    }
    app.upload(
        "text/csv",
        &format!("/api/v1/sections/{SECTION}/measurements"),
        csv.into_bytes(),
    )
    .await;
    assert_eq!(app.codes("c-spike").await, vec!["spike"]);
    assert_eq!(app.codes("c-spacing").await, vec!["irregular_spacing"]);
    let m = app.measurement("c-spacing").await;
    let at = m["warnings"][0]["position_mm"].as_f64().unwrap();
    assert!((at - 500.0).abs() <= 5.0, "at the long step: {m}");

    // RAILPROF (`x vert hor`), metadata in the query string.
    let mut text = String::from("x vert hor\n");
    for (i, v) in Kind::Offset.heights(6).iter().enumerate() {
        text.push_str(&format!("{} {v} 0.0\n", 5.0 * i as f64));
    }
    app.upload(
        "text/plain",
        &format!(
            "/api/v1/sections/{SECTION}/measurements?measurement_id=r-offset&weld_id=w-r\
             &measured_at=2026-03-01T10:00:00Z"
        ),
        text.into_bytes(),
    )
    .await;
    assert!(app
        .codes("r-offset")
        .await
        .contains(&"not_chord_referenced".to_string()));
    assert_eq!(
        app.weld_ids("warnings=true").await,
        set(&["w-c-spacing", "w-c-spike", "w-r"])
    );
    assert!(app.weld_ids("warnings=false").await.is_empty());
}

/// The filter against the list without it, over every sort, two speeds and small pages, on
/// a section of mixed welds (some re-measured, the latest measurement deciding).
#[tokio::test]
async fn the_filter_is_exactly_the_unfiltered_list_split_by_warnings_count() {
    let app = App::new().await;
    app.section().await;
    let kinds = [
        Kind::Clean,
        Kind::Spiky,
        Kind::Clean,
        Kind::Offset,
        Kind::Clean,
    ];
    let mut items = Vec::new();
    for i in 0..20 {
        let kind = kinds[i % kinds.len()];
        items.push(item(
            &format!("m{i}"),
            &format!("w{i:02}"),
            i,
            &kind.heights(10 + i as u64),
        ));
    }
    // Re-measured later: w00 (clean before) now spiky, w01 (spiky before) now clean.
    let mut later = item("m0b", "w00", 0, &Kind::Spiky.heights(40));
    later["measured_at"] = json!("2026-06-01T10:00:00Z");
    items.push(later);
    let mut later = item("m1b", "w01", 1, &Kind::Clean.heights(41));
    later["measured_at"] = json!("2026-06-01T10:00:00Z");
    items.push(later);
    let r = app
        .upload(
            "application/json",
            &format!("/api/v1/sections/{SECTION}/measurements"),
            serde_json::to_vec(&json!({ "measurements": items })).unwrap(),
        )
        .await;
    let job = r.json()["job_id"].as_str().unwrap().to_string();
    let workers = weldforce::jobs::start_workers(&app.state);
    app.wait_job(&job).await;
    workers.shutdown(Duration::from_secs(10)).await;

    let mut checked = 0;
    for speed in ["", "&speed_kmh=80"] {
        for sort in [
            "-max_abs_force_kn",
            "max_abs_force_kn",
            "-qi",
            "qi",
            "weld_id",
            "-measured_at",
            "position_km",
        ] {
            for limit in ["", "&limit=3"] {
                let base = format!("sort={sort}{speed}{limit}");
                let all = app.weld_list(&base).await;
                assert_eq!(all.len(), 20);
                for (flag, keep) in [("true", true), ("false", false)] {
                    let want: Vec<&Value> = all
                        .iter()
                        .filter(|w| (w["warnings_count"].as_i64().unwrap() > 0) == keep)
                        .collect();
                    let got = app.weld_list(&format!("{base}&warnings={flag}")).await;
                    assert_eq!(got.iter().collect::<Vec<_>>(), want, "{base} {flag}");
                    checked += got.len();
                }
            }
        }
    }
    assert_eq!(checked, 20 * 2 * 7 * 2);
    // The latest measurement decides.
    let warned = app.weld_ids("warnings=true").await;
    assert!(
        warned.contains("w00") && !warned.contains("w01"),
        "{warned:?}"
    );
    assert_eq!(warned.len(), 8, "{warned:?}");
}

/// A database from before migration 0006: its measurements are checked from their stored
/// heights at the next start-up, their welds counted; later start-ups find nothing to do.
#[tokio::test]
async fn measurements_stored_before_the_migration_are_checked_at_start_up() {
    if weldforce::store::test_postgres::backend_is_postgres() {
        eprintln!("SQLite only: a database file from before migration 0006");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("old.db");
    // The schema before 0006: the embedded migrations without it, from a copy of their files.
    let old = dir.path().join("migrations");
    std::fs::create_dir(&old).unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations");
    for e in std::fs::read_dir(&src).unwrap() {
        let path = e.unwrap().path();
        if !path.is_file() {
            // migrations/postgres/: the other backend's.
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let version: u32 = name[..4].parse().unwrap();
        if version < 6 {
            std::fs::copy(&path, old.join(&name)).unwrap();
        }
    }
    {
        let pool = sqlx::sqlite::SqlitePoolOptions::new()
            .connect_with(
                sqlx::sqlite::SqliteConnectOptions::new()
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
        sqlx::query(
            "INSERT INTO sections (section_id, name, line_speed_kmh, rail, vehicle, track, \
             created_at, updated_at) VALUES ('S', 'S', 100, '54E1', ?, ?, \
             '2026-01-01T00:00:00Z', '2026-01-01T00:00:00Z')",
        )
        .bind(serde_json::to_string(&weldforce::model::VehicleParams::default()).unwrap())
        .bind(serde_json::to_string(&weldforce::model::TrackParams::default()).unwrap())
        .execute(&pool)
        .await
        .unwrap();
        for (id, kind, seed) in [("old-clean", Kind::Clean, 7), ("old-spike", Kind::Spiky, 8)] {
            let z = kind.heights(seed);
            sqlx::query(
                "INSERT INTO measurements (measurement_id, section_id, weld_id, measured_at, \
                 sample_interval_mm, x0_mm, samples, heights_mm, content_sha256, \
                 max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, created_at) \
                 VALUES (?, 'S', ?, '2026-01-01T00:00:00Z', 5, 100, ?, ?, 'h', 1, 1, \
                 '2026-01-01T00:00:00Z')",
            )
            .bind(id)
            .bind(format!("w-{id}"))
            .bind(z.len() as i64)
            .bind(weldforce::store::encode_heights(&z))
            .execute(&pool)
            .await
            .unwrap();
        }
        // The welds rows as migration 0004's backfill makes them.
        let sql = std::fs::read_to_string(src.join("0004_welds.sql")).unwrap();
        sqlx::raw_sql(&sql[sql.find("WITH k(").unwrap()..])
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let pool = weldforce::store::open(&db, 2).await.unwrap();
    let rows: Vec<(String, Option<String>)> = pool
        .fetch_all_as("SELECT measurement_id, warnings FROM measurements ORDER BY 1")
        .await
        .unwrap();
    assert_eq!(rows[0], ("old-clean".to_string(), Some("[]".to_string())));
    let spike: Value = serde_json::from_str(rows[1].1.as_deref().unwrap()).unwrap();
    assert_eq!(spike[0]["code"], "spike", "{spike}");
    // Positions as stored: x0 = 100 mm.
    let at = spike[0]["position_mm"].as_f64().unwrap();
    assert!(
        (at - (100.0 + 5.0 * SPIKE_INDEX as f64)).abs() <= 5.0,
        "{at}"
    );
    let counts: Vec<(String, Option<i64>)> = pool
        .fetch_all_as("SELECT weld_id, warnings_count FROM welds ORDER BY 1")
        .await
        .unwrap();
    assert_eq!(
        counts,
        vec![
            ("w-old-clean".to_string(), Some(0)),
            ("w-old-spike".to_string(), Some(1))
        ]
    );
    assert_eq!(
        weldforce::store::measurements::backfill_warnings(&pool)
            .await
            .unwrap(),
        0,
        "nothing left to check"
    );
}

/// The stored warnings equal what the detector says of the uploaded profile: nothing is lost
/// or rounded on the way through JSON text in SQLite.
#[tokio::test]
async fn stored_warnings_equal_the_detectors_answer() {
    let app = App::new().await;
    app.section().await;
    let z = offset(spiky(clean_heights(9)));
    app.upload(
        "application/json",
        &format!("/api/v1/sections/{SECTION}/measurements"),
        serde_json::to_vec(&json!({"measurements": [item("m", "w", 0, &z)]})).unwrap(),
    )
    .await;
    let want = check_quality(&Profile::from_heights(5.0, z).unwrap());
    assert!(want.len() >= 2, "{want:?}");
    let meta = weldforce::store::measurements::get_meta(&app.state.db, "m")
        .await
        .unwrap()
        .unwrap();
    assert_eq!(meta.warnings.as_deref(), Some(want.as_slice()));
    let served = app.measurement("m").await["warnings"].clone();
    assert_eq!(served, serde_json::to_value(&want).unwrap());
}
