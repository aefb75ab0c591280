//! Benchmark: the statistics of one section of 100 000 welds (goal: answered in < 200 ms).
//!
//! `cargo bench --bench statistics [-- WELDS] [--database sqlite|postgres|postgres://USER@HOST:PORT/]
//!  [--no-vacuum]` prints one JSON object with the median and minimum of several runs of: the
//! pure computation (`weldforce::stats`), the load of the population from the compact form
//! (`population::load_compact`, what the endpoint uses) and from the `results` table (the
//! reference loaders), and the whole endpoint `GET /api/v1/sections/{id}/statistics` through
//! the real router on a real database, uncached (cache cleared before each request) and cached.
//!
//! `--database` chooses the backend as in `benches/service.rs` (`benches/support/database.rs`):
//! `sqlite` (default, a file in a temporary directory), `postgres` (a throwaway server) or a
//! PostgreSQL server's base URL (the fresh database stays there; its URL is printed on stderr).
//! On PostgreSQL the fill is followed by `VACUUM ANALYZE` (`vacuum_s`; `--no-vacuum` skips it):
//! the state autovacuum leaves a database in, with the visibility map that index-only scans need.
//!
//! The database is filled directly by SQL, not through the engine: computing 100 000 welds at
//! 5 speeds and 2 directions would take minutes and is not what is measured here. Geometry is
//! real (synthetic profiles of `weldforce::synth`, 201 samples, the real heights BLOB), and the
//! results follow F = 0.19·V·θ with ±20 % scatter, 5 speeds × 2 directions per weld; their
//! compact form is written by `population::backfill_compact_forces`, the start-up step that
//! also serves databases from before migration 0002 (a reused database from before it is
//! backfilled while opening: see `open_s`).

#[path = "support/database.rs"]
mod database;

use http_body_util::BodyExt;
use std::time::Instant;
use tower::ServiceExt;
use weldforce::store::population::{self, PopulationFilter};
use weldforce::store::tokens::Scope;

const SECTION: &str = "bench-100k";

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let welds: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100_000);
    let runs = 7;
    let backend = database::arg();
    let dir = tempfile::tempdir()?;
    // WELDFORCE_BENCH_DB (a SQLite path or a PostgreSQL URL with its database) keeps the
    // filled database, and on later runs reuses it when it holds the bench's section.
    let keep = std::env::var("WELDFORCE_BENCH_DB")
        .ok()
        .map(|v| weldforce::store::Database::parse(&v))
        .transpose()?;
    let db = match keep {
        Some(db) => db,
        None => database::fresh_database(&backend, dir.path(), "bench.db").await,
    };
    if db.is_postgres() {
        eprintln!("statistics bench database: {db}");
    }
    let t_open = Instant::now();
    let state = weldforce::api::test_state(db).await?;
    let open_s = t_open.elapsed().as_secs_f64();
    let token = weldforce::api::create_token(&state, Scope::Read).await?;
    let reuse = population::missing_sections(&state.db, &[SECTION.to_string()])
        .await?
        .is_empty();
    let t_fill = Instant::now();
    let (mut backfill_s, mut vacuum_s) = (0.0, 0.0);
    if !reuse {
        fill(&state, welds).await?;
        let t = Instant::now();
        population::backfill_compact_forces(&state.db).await?;
        backfill_s = t.elapsed().as_secs_f64();
        vacuum_s = database::vacuum_analyze(&state.db).await?;
    }
    let fill_s = t_fill.elapsed().as_secs_f64() - vacuum_s;

    let filter = PopulationFilter {
        section_ids: vec![SECTION.to_string()],
        ..PopulationFilter::default()
    };
    let app = weldforce::web::router(state.clone());
    let uri = format!("/api/v1/sections/{SECTION}/statistics");
    let (mut load, mut pure, mut cold, mut warm, mut fprint) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut load_pivot, mut load_rows) = (vec![], vec![]);
    let mut body_bytes = 0usize;
    let mut gamma = None;
    let get = |app: axum::Router| {
        let req = axum::http::Request::get(&uri)
            .header("authorization", format!("Bearer {token}"))
            .body(axum::body::Body::empty());
        async move {
            let resp = app.oneshot(req?).await?;
            let status = resp.status();
            let cache = resp
                .headers()
                .get(weldforce::api::statistics::CACHE_HEADER)
                .and_then(|v| v.to_str().ok())
                .unwrap_or("")
                .to_string();
            let body = resp.into_body().collect().await?.to_bytes();
            if !status.is_success() {
                return Err(format!(
                    "endpoint answered {status}: {}",
                    String::from_utf8_lossy(&body)
                )
                .into());
            }
            Ok::<_, Box<dyn std::error::Error>>((body.len(), cache))
        }
    };
    for _ in 0..runs {
        let t = Instant::now();
        population::fingerprint(&state.db, &filter).await?;
        fprint.push(ms(t));
        let t = Instant::now();
        let pop = population::load_compact(&state.db, &filter).await?;
        load.push(ms(t));
        assert!(pop.compact, "the compact form must be complete");
        if load_rows.len() < 2 {
            // The reference loaders (seconds at this size): a few runs only.
            let t = Instant::now();
            let pivot =
                population::load_with_speeds(&state.db, &filter, &state.config.speeds_kmh).await?;
            load_pivot.push(ms(t));
            let t = Instant::now();
            let rows = population::load(&state.db, &filter).await?;
            load_rows.push(ms(t));
            assert_eq!(pivot.input, pop.input, "the load paths must agree");
            assert_eq!(rows.input, pop.input, "the load paths must agree");
        }
        let t = Instant::now();
        let s = state
            .compute
            .run(move |_| weldforce::stats::population_statistics(&pop.input, Default::default()))
            .await?;
        pure.push(ms(t));
        gamma = s.pooled_gamma_for_forecast(30);

        weldforce::api::statistics::clear_statistics_cache(&state);
        let t = Instant::now();
        let (n, c) = get(app.clone()).await?;
        cold.push(ms(t));
        assert_eq!(c, "miss");
        let t = Instant::now();
        let (n2, c) = get(app.clone()).await?;
        warm.push(ms(t));
        assert_eq!((c.as_str(), n2), ("hit", n));
        body_bytes = n;
    }
    // The forecast with the network's own γ (its SQL aggregate over every result, then cached).
    let (mut fc_cold, mut fc_warm) = (vec![], vec![]);
    let fc_uri = "/api/v1/forecast?mean_inclination_mrad=3.75&sd_inclination_mrad=2.7&welds=100000";
    let mut forecast_gamma_source = String::new();
    for i in 0..3 {
        let t = Instant::now();
        let req = axum::http::Request::get(fc_uri)
            .header("authorization", format!("Bearer {token}"))
            .body(axum::body::Body::empty())?;
        let resp = app.clone().oneshot(req).await?;
        let body = resp.into_body().collect().await?.to_bytes();
        if i == 0 {
            fc_cold.push(ms(t));
            let v: serde_json::Value = serde_json::from_slice(&body)?;
            forecast_gamma_source = v["gamma_source"].as_str().unwrap_or("").to_string();
        } else {
            fc_warm.push(ms(t));
        }
    }
    let stat = |v: &Vec<f64>| serde_json::json!({"median": median(v.clone()), "min": v.iter().copied().fold(f64::INFINITY, f64::min)});
    let mut report = serde_json::json!({
        "bench": "statistics",
        "database": backend,
        "welds": welds,
        "results_per_weld": 10,
        "runs": runs,
        "threads": state.compute.threads(),
        "fill_s": fill_s,
        "backfill_s": backfill_s,
        "open_s": open_s,
        "pure_compute_ms": stat(&pure),
        "load_compact_ms": stat(&load),
        "load_results_pivoted_ms": stat(&load_pivot),
        "load_results_one_row_per_result_ms": stat(&load_rows),
        "fingerprint_ms": stat(&fprint),
        "endpoint_uncached_ms": stat(&cold),
        "endpoint_cached_ms": stat(&warm),
        "forecast_first_ms": stat(&fc_cold),
        "forecast_cached_gamma_ms": stat(&fc_warm),
        "forecast_gamma_source": forecast_gamma_source,
        "response_bytes": body_bytes,
        "pooled_gamma_kn_per_mps_mrad": gamma,
        "goal_ms": 200.0,
    });
    if state.db.is_postgres() {
        // The fill's VACUUM ANALYZE (not part of fill_s).
        report["vacuum_s"] = vacuum_s.into();
    }
    println!("{report}");
    Ok(())
}

/// Runs `$body` on the connection of the transaction `$tx` (a `weldforce::store::Tx`), with
/// `$c` a `&mut SqliteConnection` or `&mut PgConnection` and `PG` telling which (the body is
/// compiled once per backend, as the store's `on!`).
macro_rules! on_tx {
    ($tx:expr, $c:ident => $body:expr) => {
        match $tx {
            weldforce::store::Tx::Sqlite(t) => {
                let $c: &mut sqlx::SqliteConnection = &mut **t;
                #[allow(dead_code)]
                const PG: bool = false;
                $body
            }
            weldforce::store::Tx::Postgres(t) => {
                let $c: &mut sqlx::PgConnection = &mut **t;
                #[allow(dead_code)]
                const PG: bool = true;
                $body
            }
        }
    };
}

/// Fills the database: one section, `welds` measurements with real synthetic geometry,
/// 10 results each.
async fn fill(
    state: &weldforce::api::AppState,
    welds: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    // Fill: one section, `welds` measurements with real synthetic geometry, 10 results each.
    let now = weldforce::store::now_text();
    let params = weldforce::model::ModelParams::default();
    let (vehicle, track) = (
        serde_json::to_string(&params.vehicle)?,
        serde_json::to_string(&params.track)?,
    );
    let mut gen = weldforce::synth::WeldGenerator::with_distribution(2008, 3.75, 0.72);
    // A read transaction that the first INSERT makes a write (SQLite: deferred, as before).
    let mut tx = state.db.begin().await?;
    on_tx!(&mut tx, c => {
        sqlx::query(
            "INSERT INTO sections (section_id, name, line_speed_kmh, rail, vehicle, track, created_at, updated_at)
             VALUES ($1, 'benchmark section', 140, '54E1', $2, $3, $4, $4)",
        )
        .bind(SECTION)
        .bind(&vehicle)
        .bind(&track)
        .bind(&now)
        .execute(&mut *c)
        .await?;
        for i in 0..welds {
            let w = gen.next_weld();
            let z = &w.profile.z_mm;
            let theta = weldforce::synth::smoothed_max_inclination_mrad(z);
            sqlx::query(
                "INSERT INTO measurements (measurement_id, section_id, weld_id, measured_at, position_km,
                   rail_side, sample_interval_mm, x0_mm, samples, heights_mm, content_sha256,
                   max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, line_speed_kmh,
                   line_speed_qi, computed_at, created_at)
                 VALUES ($1, $2, $3, '2026-03-01T10:00:00Z', $4, 'left', 5.0, 0.0, $5, $6, $7, $8, $9,
                   140, 1.0, $10, $10)",
            )
            .bind(format!("m{i:07}"))
            .bind(SECTION)
            .bind(format!("w{i:07}"))
            .bind(i as f64 * 0.01)
            .bind(z.len() as i64)
            .bind(weldforce::store::encode_heights(z))
            .bind(format!("{i:064x}"))
            .bind(theta)
            .bind(theta * 0.9)
            .bind(&now)
            .execute(&mut *c)
            .await?;
        }
        // Forces F = 0.19·V·θ·(0.8 … 1.2), reverse 5 % lower: generated inside the database.
        // A uniform [0, 1): SQLite's random() is a 64-bit integer, PostgreSQL's a float.
        let uniform = if PG {
            "random()"
        } else {
            "((abs(random()) % 1000000) / 1000000.0)"
        };
        sqlx::query(&format!(
            "INSERT INTO results (measurement_id, speed_kmh, direction, max_force_kn, min_force_kn,
               max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, contact_loss,
               outside_linear_range, qi, computed_at)
             SELECT measurement_id, v, dir, f, -f, f, 1.0, 500.0, 1.0 + f / 112.5, 0, 0, 1.0, $1 FROM (
               SELECT m.measurement_id, s.v, d.dir,
                      0.19 * (s.v / 3.6) * m.max_abs_inclination_mrad * d.k
                           * (0.8 + 0.4 * {uniform}) AS f
               FROM measurements m
               CROSS JOIN (SELECT 40.0 AS v UNION ALL SELECT 80.0 UNION ALL SELECT 140.0
                           UNION ALL SELECT 200.0 UNION ALL SELECT 300.0) s
               CROSS JOIN (SELECT 'forward' AS dir, 1.0 AS k UNION ALL SELECT 'reverse', 0.95) d
               WHERE m.section_id = $2) AS r"
        ))
        .bind(&now)
        .bind(SECTION)
        .execute(&mut *c)
        .await?;
    });
    tx.commit().await?;
    // The fingerprints the service keeps: the section's expected one (set at creation and at
    // start-up), and the same one on every computed measurement (what the workers write), so
    // that nothing is stale, as in a database in service, and the stale count is measured on
    // its real index ranges.
    let section = weldforce::store::sections::get(&state.db, SECTION)
        .await?
        .ok_or("the bench section")?;
    let fp = weldforce::app::staleness::expected_fingerprint(
        state,
        &section.params(),
        section.contact_model,
    );
    let mut tx = state.db.begin().await?;
    weldforce::store::staleness::set_section_fingerprint(&mut tx, SECTION, &fp).await?;
    on_tx!(&mut tx, c => {
        sqlx::query("UPDATE measurements SET model_fingerprint = $1 WHERE section_id = $2")
            .bind(&fp)
            .bind(SECTION)
            .execute(&mut *c)
            .await?;
    });
    tx.commit().await?;
    Ok(())
}
