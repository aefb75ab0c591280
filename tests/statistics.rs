//! Statistics endpoints end to end: synthetic welds uploaded through the API, computed by the
//! real engine in the job workers, then `GET .../statistics`, `GET /api/v1/statistics` and
//! `GET /api/v1/forecast`; every answer is validated against openapi.yaml.

mod common;

use common::{App, Resp};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use weldforce::api::AppState;
use weldforce::store::population::{self, PopulationFilter};

impl App {
    /// A checked request with an optional JSON body.
    async fn req_value(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        body: Option<&Value>,
    ) -> Resp {
        match body {
            Some(v) => self.json(method, path, token, v).await,
            None => self.req(method, path, token, None, vec![]).await,
        }
    }

    /// A checked GET with the read token.
    async fn get_read(&self, path: &str) -> Resp {
        self.get(path, Some(&self.read)).await
    }

    async fn section(&self, id: &str, line_speed_kmh: f64) {
        let r = self
            .req_value(
                "POST",
                "/api/v1/sections",
                Some(&self.admin),
                Some(&json!({"section_id": id, "name": id, "line_speed_kmh": line_speed_kmh, "rail": "54E1"})),
            )
            .await;
        assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    }

    /// Uploads a batch and waits until its job has finished.
    async fn upload_and_wait(&self, section: &str, batch: &Value) {
        let r = self
            .req_value(
                "POST",
                &format!("/api/v1/sections/{section}/measurements"),
                Some(&self.ingest),
                Some(batch),
            )
            .await;
        assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));
        let job = r.json()["job_id"].as_str().unwrap().to_string();
        let start = Instant::now();
        loop {
            let j = self.get_read(&format!("/api/v1/jobs/{job}")).await.json();
            if j["status"] == "succeeded" {
                return;
            }
            assert_ne!(j["status"], "failed", "{j}");
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "job did not finish: {j}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// `n` synthetic welds whose smoothed max inclinations follow Table 2's lognormal
/// (mean 3.75 mrad, CoV 0.72).
fn batch(prefix: &str, from: usize, n: usize, seed: u64, measured_at: &str) -> Value {
    let mut g = weldforce::synth::WeldGenerator::with_distribution(seed, 3.75, 0.72);
    let items: Vec<Value> = (from..from + n)
        .map(|i| {
            let p = g.next_profile();
            json!({
                "measurement_id": format!("{prefix}-{i}-{measured_at}"),
                "weld_id": format!("{prefix}-w{i}"),
                "measured_at": measured_at,
                "position_km": i as f64 * 0.05,
                "rail_side": "left",
                "sample_interval_mm": p.dx_mm,
                "heights_mm": p.z_mm,
            })
        })
        .collect();
    json!({ "measurements": items })
}

/// The population loaders agree (the compact form the endpoints read, pivoted by expected
/// speeds, its fallback, one row per result), to the last bit and in the same weld order.
async fn loaders_agree(state: &AppState, filter: &PopulationFilter) {
    let rows = population::load(&state.db, filter).await.unwrap();
    let compact = population::load_compact(&state.db, filter).await.unwrap();
    assert!(
        compact.compact,
        "every computed measurement has its compact form"
    );
    assert_eq!(compact.input, rows.input);
    assert_eq!(compact.pending, rows.pending);
    let pivot = population::load_with_speeds(&state.db, filter, &state.config.speeds_kmh)
        .await
        .unwrap();
    let fallback = population::load_with_speeds(&state.db, filter, &[40.0])
        .await
        .unwrap();
    assert!(pivot.pivoted && !fallback.pivoted && !rows.pivoted);
    assert_eq!(pivot.input, rows.input);
    assert_eq!(fallback.input, rows.input);
    assert_eq!(
        (pivot.pending, fallback.pending),
        (rows.pending, rows.pending)
    );
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn synthetic_population_gives_the_papers_gamma_and_linear_means() {
    let app = App::new().await;
    app.section("T2", 140.0).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    let n = 300;
    for k in 0..3 {
        app.upload_and_wait(
            "T2",
            &batch("t2", k * 100, 100, 2008 + k as u64, "2026-03-01T10:00:00Z"),
        )
        .await;
    }
    let r = app.get_read("/api/v1/sections/T2/statistics").await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("x-statistics-cache"), Some("miss"));
    let s = r.json();
    assert_eq!(s["welds"], n);
    assert_eq!(s["welds_with_results"], n);
    assert_eq!(s["pending_measurements"], 0);
    assert_eq!(s["scope"]["section_ids"], json!(["T2"]));

    // The inclinations are the drawn lognormal (sampling error of the mean ≈ 9 %, 2 sd).
    let inc = &s["inclination"];
    let mean = f(&inc["summary"]["mean_mrad"]);
    assert!((mean - 3.75).abs() < 0.35, "mean inclination {mean}");
    let sigma = f(&inc["lognormal"]["sigma_ln"]);
    assert!((sigma - 0.646).abs() < 0.1, "sigma {sigma}");
    let gof = &inc["goodness_of_fit"];
    assert!(f(&gof["lognormal"]["ppcc"]) > f(&gof["normal"]["ppcc"]));

    // Speeds: the five configured (140 is also the line speed).
    let speeds = s["speeds"].as_array().unwrap();
    let v: Vec<f64> = speeds.iter().map(|x| f(&x["speed_kmh"])).collect();
    assert_eq!(v, vec![40.0, 80.0, 140.0, 200.0, 300.0]);
    let mut report = Vec::new();
    for sp in speeds {
        for d in ["forward", "reverse", "both"] {
            assert_eq!(sp[d]["n"], n, "{d}");
        }
        let g = &sp["forward"]["gamma"];
        let (lo, gm, hi) = (
            f(&g["ci95_low_kn_per_mps_mrad"]),
            f(&g["gamma_kn_per_mps_mrad"]),
            f(&g["ci95_high_kn_per_mps_mrad"]),
        );
        assert!(lo < gm && gm < hi);
        let ratio = f(&sp["both_over_forward_mean_ratio"]);
        assert!((1.0..1.5).contains(&ratio), "both/forward {ratio}");
        report.push(format!(
            "{} km/h: mean F fwd {:.2} kN, sd {:.2}, gamma {:.4} [{:.4}, {:.4}], R2 origin {:.3} ols {:.3}, both/fwd {:.3}",
            sp["speed_kmh"],
            f(&sp["forward"]["force"]["summary"]["mean_kn"]),
            f(&sp["forward"]["force"]["summary"]["sd_kn"]),
            gm,
            lo,
            hi,
            f(&sp["forward"]["through_origin"]["r_squared"]),
            f(&sp["forward"]["ols"]["r_squared"]),
            ratio
        ));
    }

    // Pooled γ (Eq. 41): the paper finds 0.19 for 54E1 welds.
    let pooled = &s["pooled_gamma"]["forward"]["all_points"];
    let gamma = f(&pooled["gamma_kn_per_mps_mrad"]);
    let slopes_gamma =
        f(&s["pooled_gamma"]["forward"]["from_speed_slopes"]["gamma_kn_per_mps_mrad"]);
    let both_gamma = f(&s["pooled_gamma"]["both"]["all_points"]["gamma_kn_per_mps_mrad"]);
    eprintln!("statistics e2e ({n} welds): pooled gamma forward {gamma:.4} [{:.4}, {:.4}], from speed slopes {slopes_gamma:.4}, both directions {both_gamma:.4}",
        f(&pooled["ci95_low_kn_per_mps_mrad"]), f(&pooled["ci95_high_kn_per_mps_mrad"]));
    for l in &report {
        eprintln!("  {l}");
    }
    assert!((0.15..=0.23).contains(&gamma), "pooled gamma {gamma}");
    assert!(both_gamma >= gamma);

    // Fig. 18: mean force rises linearly with speed.
    let m = &s["mean_force_vs_speed"]["forward"];
    let means: Vec<f64> = m["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| f(&p["mean_kn"]))
        .collect();
    assert!(means.windows(2).all(|w| w[0] < w[1]), "{means:?}");
    let r2 = f(&m["ols"]["r_squared"]);
    eprintln!(
        "  mean force vs speed: slope {:.4} kN per m/s, intercept {:.3} kN, R2 {r2:.4}",
        f(&m["ols"]["slope_kn_per_mps"]),
        f(&m["ols"]["intercept_kn"])
    );
    assert!(r2 > 0.95, "R² of mean force on speed {r2}");

    loaders_agree(&app.state, &PopulationFilter::default()).await;

    // Cached until something changes; the network answer equals the one-section answer.
    let again = app.get_read("/api/v1/sections/T2/statistics").await;
    assert_eq!(again.header("x-statistics-cache"), Some("hit"));
    assert_eq!(again.body, r.body);
    let net = app.get_read("/api/v1/statistics").await.json();
    assert_eq!(net["scope"]["section_ids"], Value::Null);
    assert_eq!(net["pooled_gamma"], s["pooled_gamma"]);
    let listed = app
        .get_read("/api/v1/statistics?section_id=T2")
        .await
        .json();
    assert_eq!(listed["speeds"], s["speeds"]);

    // Forecast with the network's own γ (300 welds ≥ 30), from the population's own moments.
    let sd = f(&inc["summary"]["sd_mrad"]);
    let fc = app
        .get_read(&format!("/api/v1/forecast?mean_inclination_mrad={mean}&sd_inclination_mrad={sd}&speeds_kmh=140&welds=1000"))
        .await;
    assert_eq!(fc.status, 200);
    let fc = fc.json();
    assert_eq!(fc["gamma_source"], "network_pooled_fit");
    assert_eq!(fc["network_welds_with_results"], n);
    let fg = f(&fc["gamma_kn_per_mps_mrad"]);
    assert!(
        (fg - gamma).abs() < 1e-9 * gamma,
        "forecast gamma {fg} vs statistics {gamma}"
    );
    // F = γ·V·θ: the forecast mean force is γ·V·mean θ.
    let mean_f = f(&fc["speeds"][0]["force"]["mean_kn"]);
    assert!((mean_f - gamma * (140.0 / 3.6) * mean).abs() < 1e-6 * mean_f);
    eprintln!(
        "  forecast 140 km/h: mean {mean_f:.2} kN, P(F > 112.5 kN) {:.5}, expected of 1000 welds {:.2}",
        f(&fc["speeds"][0]["probability_above_threshold"]),
        f(&fc["speeds"][0]["expected_welds_above_threshold"])
    );

    // A new upload changes the answer (the cache is not served stale).
    app.upload_and_wait("T2", &batch("t2", 300, 5, 99, "2026-03-02T10:00:00Z"))
        .await;
    let after = app.get_read("/api/v1/sections/T2/statistics").await;
    assert_eq!(after.header("x-statistics-cache"), Some("miss"));
    assert_eq!(after.json()["welds"], n + 5);
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn latest_measurement_per_weld_and_date_ranges() {
    let app = App::new().await;
    app.section("A", 100.0).await;
    app.section("B", 160.0).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    // A: 6 welds in March, the same welds re-measured in June with other geometry.
    app.upload_and_wait("A", &batch("a", 0, 6, 1, "2026-03-01T10:00:00Z"))
        .await;
    app.upload_and_wait("A", &batch("a", 0, 6, 2, "2026-06-01T10:00:00Z"))
        .await;
    app.upload_and_wait("B", &batch("b", 0, 4, 3, "2026-03-05T10:00:00Z"))
        .await;
    let incl = |s: &Value| f(&s["inclination"]["summary"]["mean_mrad"]);
    let march_a = app
        .get_read("/api/v1/sections/A/statistics?measured_to=2026-03-31")
        .await
        .json();
    let june_a = app
        .get_read("/api/v1/sections/A/statistics?measured_from=2026-05-01T00:00:00Z")
        .await
        .json();
    let latest_a = app.get_read("/api/v1/sections/A/statistics").await.json();
    for s in [&march_a, &june_a, &latest_a] {
        assert_eq!(s["welds"], 6);
    }
    assert_eq!(march_a["scope"]["measured_to"], "2026-03-31T23:59:59Z");
    // Without a range the latest (June) measurement of each weld counts.
    assert_eq!(incl(&latest_a), incl(&june_a));
    assert_ne!(incl(&march_a), incl(&june_a));
    // Independent check of the March mean from the stored metrics.
    let (m,): (f64,) = app
        .state
        .db
        .fetch_one_as(
            "SELECT AVG(max_abs_inclination_mrad) FROM measurements WHERE section_id = 'A' AND measured_at < '2026-04-01'",
        )
        .await
        .unwrap();
    assert!((incl(&march_a) - m).abs() < 1e-9);
    // Two sections: A's line speed 100 and B's 160 each add a speed of their own.
    let both = app
        .get_read("/api/v1/statistics?section_id=A&section_id=B")
        .await
        .json();
    assert_eq!(both["welds"], 10);
    let v: Vec<f64> = both["speeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| f(&x["speed_kmh"]))
        .collect();
    assert_eq!(v, vec![40.0, 80.0, 100.0, 140.0, 160.0, 200.0, 300.0]);
    let at100 = &both["speeds"][2];
    assert_eq!(at100["forward"]["n"], 6);
    let comma = app
        .get_read("/api/v1/statistics?section_id=A,B")
        .await
        .json();
    assert_eq!(comma["welds"], 10);
    for filter in [
        PopulationFilter::default(),
        PopulationFilter {
            section_ids: vec!["A".into()],
            measured_from: None,
            measured_to: Some("2026-03-31T23:59:59Z".into()),
        },
    ] {
        loaders_agree(&app.state, &filter).await;
    }
    // A range with nothing in it is an answer, not an error.
    let none = app
        .get_read("/api/v1/statistics?measured_from=2030-01-01")
        .await;
    assert_eq!(none.status, 200);
    let none = none.json();
    assert_eq!(none["welds"], 0);
    assert_eq!(none["inclination"]["summary"]["available"], false);
    assert!(none["inclination"]["summary"]["reason"].is_string());
    workers.shutdown(Duration::from_secs(10)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn small_populations_and_bad_requests() {
    let app = App::new().await;
    app.section("S", 140.0).await;
    // An empty section: typed "not available" answers, no NaN, no 500.
    let r = app.get_read("/api/v1/sections/S/statistics").await;
    assert_eq!(r.status, 200);
    let text = String::from_utf8_lossy(&r.body).to_string();
    assert!(!text.contains("NaN") && !text.contains("Infinity"));
    let s = r.json();
    assert_eq!(s["welds"], 0);
    assert_eq!(s["speeds"], json!([]));
    assert_eq!(
        s["pooled_gamma"]["forward"]["all_points"]["available"],
        false
    );

    // One weld, uploaded but not yet computed (no workers): inclination only, pending 1.
    let r = app
        .req_value(
            "POST",
            "/api/v1/sections/S/measurements",
            Some(&app.ingest),
            Some(&batch("s", 0, 1, 5, "2026-03-01T10:00:00Z")),
        )
        .await;
    assert_eq!(r.status, 202);
    let s = app.get_read("/api/v1/sections/S/statistics").await.json();
    assert_eq!(
        (
            s["welds"].as_i64(),
            s["welds_with_results"].as_i64(),
            s["pending_measurements"].as_i64()
        ),
        (Some(1), Some(0), Some(1))
    );
    let sm = &s["inclination"]["summary"];
    assert_eq!(sm["n"], 1);
    assert_eq!(sm["sd_mrad"], Value::Null);
    assert!(sm["notes"][0].as_str().unwrap().contains("at least 2"));
    assert_eq!(s["inclination"]["lognormal"]["available"], false);
    // Computed: one weld per speed still gives no regression, with a reason.
    let workers = weldforce::jobs::start_workers(&app.state);
    let start = Instant::now();
    loop {
        let s = app.get_read("/api/v1/sections/S/statistics").await.json();
        if s["welds_with_results"] == 1 {
            let fw = &s["speeds"][0]["forward"];
            assert_eq!(fw["n"], 1);
            assert_eq!(fw["through_origin"]["available"], false);
            assert!(fw["through_origin"]["reason"]
                .as_str()
                .unwrap()
                .contains("at least 2"));
            assert_eq!(fw["force"]["goodness_of_fit"]["normal"]["available"], false);
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(120));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    workers.shutdown(Duration::from_secs(10)).await;

    // Errors are problem+json with the failing fields.
    let problem = |r: &Resp| {
        assert_eq!(r.header("content-type"), Some("application/problem+json"));
        r.json()
    };
    let r = app.get_read("/api/v1/sections/nope/statistics").await;
    assert_eq!(r.status, 404);
    problem(&r);
    let r = app
        .get_read("/api/v1/statistics?section_id=S&section_id=nope")
        .await;
    assert_eq!(r.status, 404);
    assert!(problem(&r)["detail"].as_str().unwrap().contains("nope"));
    let r = app.get_read("/api/v1/statistics?section_id=bad%20id").await;
    assert_eq!(r.status, 422);
    let r = app
        .get_read("/api/v1/sections/S/statistics?measured_from=yesterday")
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(problem(&r)["errors"][0]["field"], "measured_from");
    let r = app
        .get_read("/api/v1/sections/S/statistics?measured_from=2026-05-01&measured_to=2026-04-01")
        .await;
    assert_eq!(r.status, 422);
    let r = app.get_read("/api/v1/statistics?speed=3").await;
    assert_eq!(r.status, 400);
    assert_eq!(problem(&r)["errors"][0]["field"], "speed");
    let r = app.req_value("GET", "/api/v1/statistics", None, None).await;
    assert_eq!(r.status, 401);
    let r = app
        .req_value(
            "GET",
            "/api/v1/forecast?mean_inclination_mrad=3",
            Some(&app.ingest),
            None,
        )
        .await;
    assert_eq!(r.status, 403);

    // Forecast: paper γ when the network is too small, the request's when given.
    let fc = app
        .get_read("/api/v1/forecast?mean_inclination_mrad=3.75&cov_inclination=0.72")
        .await;
    assert_eq!(fc.status, 200);
    let fc = fc.json();
    assert_eq!(fc["gamma_source"], "paper_default");
    assert_eq!(fc["gamma_kn_per_mps_mrad"], 0.19);
    assert_eq!(fc["threshold_kn"], 112.5);
    assert_eq!(fc["speeds"].as_array().unwrap().len(), 5);
    assert_eq!(fc["dispersion_source"], "cov");
    let fc = app.get_read("/api/v1/forecast?mean_inclination_mrad=3.75&gamma=0.22&speeds_kmh=80,140&speeds_kmh=300&threshold_kn=50").await.json();
    assert_eq!(fc["gamma_source"], "request");
    assert_eq!(fc["dispersion_source"], "table2_cov");
    assert_eq!(fc["speeds"].as_array().unwrap().len(), 3);
    assert_eq!(fc["welds"], Value::Null);
    let r = app.get_read("/api/v1/forecast?mean_inclination_mrad=-1&sd_inclination_mrad=0&speeds_kmh=900&gamma=0").await;
    assert_eq!(r.status, 422);
    let fields: Vec<String> = problem(&r)["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap().to_string())
        .collect();
    for k in [
        "mean_inclination_mrad",
        "sd_inclination_mrad",
        "speeds_kmh",
        "gamma",
    ] {
        assert!(fields.iter().any(|x| x == k), "{k} not in {fields:?}");
    }
    for q in [
        "",
        "?mean_inclination_mrad=abc",
        "?mean_inclination_mrad=3&welds=2.5",
        "?mean_inclination_mrad=3&sd_inclination_mrad=1&cov_inclination=0.5",
        "?mean_inclination_mrad=3&mean_inclination_mrad=4",
    ] {
        let r = app.get_read(&format!("/api/v1/forecast{q}")).await;
        assert!(r.status == 400 || r.status == 422, "{q}: {}", r.status);
        problem(&r);
    }
}

/// The compact form follows recomputations (PATCH of a section), is rebuilt by the start-up
/// backfill when missing (databases from before migration 0002), and a computed measurement
/// without it makes the loader fall back to the results table rather than drop its forces.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compact_forces_follow_recomputation_and_backfill() {
    let app = App::new().await;
    app.section("P", 100.0).await;
    let workers = weldforce::jobs::start_workers(&app.state);
    app.upload_and_wait("P", &batch("p", 0, 8, 11, "2026-03-01T10:00:00Z"))
        .await;
    let filter = PopulationFilter::default();
    loaders_agree(&app.state, &filter).await;
    let speeds = |p: &population::Population| -> Vec<f64> {
        p.input.speeds.iter().map(|c| c.speed_kmh).collect()
    };
    let before = population::load_compact(&app.state.db, &filter)
        .await
        .unwrap();
    assert_eq!(
        speeds(&before),
        vec![40.0, 80.0, 100.0, 140.0, 200.0, 300.0]
    );

    // A new line speed and vehicle: every weld recomputed, the old line speed's results gone.
    let r = app
        .req_value(
            "PATCH",
            "/api/v1/sections/P",
            Some(&app.admin),
            Some(&json!({"line_speed_kmh": 160, "vehicle": {"wheel_mass_kg": 1200}})),
        )
        .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let job = r.json()["recompute_job_id"].as_str().unwrap().to_string();
    let start = Instant::now();
    while app.get_read(&format!("/api/v1/jobs/{job}")).await.json()["status"] != "succeeded" {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "recompute did not finish"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let after = population::load_compact(&app.state.db, &filter)
        .await
        .unwrap();
    assert!(after.compact);
    assert_eq!(speeds(&after), vec![40.0, 80.0, 140.0, 160.0, 200.0, 300.0]);
    assert_ne!(
        after.input.speeds[0].forward_kn, before.input.speeds[0].forward_kn,
        "forces of the new wheel mass"
    );
    loaders_agree(&app.state, &filter).await;
    let (rows,): (i64,) = app
        .state
        .db
        .fetch_one_as("SELECT COUNT(*) FROM measurement_forces")
        .await
        .unwrap();
    assert_eq!(rows, 8, "one compact row per measurement, overwritten");
    workers.shutdown(Duration::from_secs(10)).await;

    // Half the compact rows lost (as in a database from before migration 0002): the loader
    // answers from the results table, and the backfill restores exactly what was there.
    let full: Vec<(String, Vec<u8>)> = app
        .state
        .db
        .fetch_all_as("SELECT measurement_id, forces FROM measurement_forces ORDER BY 1")
        .await
        .unwrap();
    app.state
        .db
        .execute_sql("DELETE FROM measurement_forces WHERE measurement_id LIKE 'p-1%' OR measurement_id LIKE 'p-3%' OR measurement_id LIKE 'p-5%' OR measurement_id LIKE 'p-7%'")
        .await
        .unwrap();
    let partial = population::load_compact(&app.state.db, &filter)
        .await
        .unwrap();
    assert!(!partial.compact, "fell back to the results table");
    assert_eq!(partial.input, after.input);
    let written = population::backfill_compact_forces(&app.state.db)
        .await
        .unwrap();
    assert_eq!(written, 4);
    let again: Vec<(String, Vec<u8>)> = app
        .state
        .db
        .fetch_all_as("SELECT measurement_id, forces FROM measurement_forces ORDER BY 1")
        .await
        .unwrap();
    assert_eq!(again, full);
    assert_eq!(
        population::backfill_compact_forces(&app.state.db)
            .await
            .unwrap(),
        0
    );
    let restored = population::load_compact(&app.state.db, &filter)
        .await
        .unwrap();
    assert!(restored.compact);
    assert_eq!(restored.input, after.input);
    // The stored layout: 17 bytes per result, speed f64 LE | direction u8 | force f64 LE.
    let decoded = population::decode_forces(&full[0].1).unwrap();
    assert_eq!(
        decoded.len() * population::FORCE_RECORD_BYTES,
        full[0].1.len()
    );
    assert_eq!(population::encode_forces(&decoded), full[0].1);
    assert_eq!((decoded[0].0, decoded[0].1), (40.0, true));
    assert_eq!((decoded[1].0, decoded[1].1), (40.0, false));
    assert!(population::decode_forces(&full[0].1[1..]).is_err());
}
