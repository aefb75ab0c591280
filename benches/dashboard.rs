//! Benchmark: the dashboard's network overview and section page of a 100 000-weld network
//! (goal: ≤ 300 ms server time warm, ≤ 1 s cold), through the real router on a real
//! database, next to the API's statistics answer for the same section.
//!
//! `cargo bench --bench dashboard [-- WELDS] [--database sqlite|postgres|postgres://USER@HOST:PORT/]
//!  [--no-vacuum]` prints one JSON line per page with the median and maximum of cold requests
//! (statistics cache emptied before each) and of warm ones.
//! `--database` chooses the backend as in `benches/service.rs` (`benches/support/database.rs`):
//! `sqlite` (default, a file in a temporary directory), `postgres` (a throwaway server) or a
//! PostgreSQL server's base URL (the fresh database stays there; its URL is printed on stderr).
//! On PostgreSQL the fill is followed by `VACUUM ANALYZE` (`--no-vacuum` skips it): the state
//! autovacuum leaves a database in, with the visibility map that index-only scans need.
//! The network is three sections (90 %, 5 %, 5 % of the welds) filled through the store's own
//! write functions (`tests/common/synthetic.rs`), results at the service's default speeds
//! and each section's line speed, both directions.

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "support/database.rs"]
mod database;

use std::time::Instant;
use weldforce::app::DEFAULT_SPEEDS_KMH;
use weldforce::store::tokens::Scope;

const MAIN: &str = "bench-main";

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

async fn get(router: &axum::Router, path: &str, token: &str) -> (u16, usize) {
    let (status, _, body) = common::synthetic::bearer_get(router, path, token).await;
    (status, body.len())
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let welds: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100_000);
    let backend = database::arg();
    let dir = tempfile::tempdir()?;
    // SQLite: WELDFORCE_BENCH_DB keeps the filled database (for looking into it afterwards).
    let db = match std::env::var_os("WELDFORCE_BENCH_DB").filter(|_| backend == "sqlite") {
        Some(p) => weldforce::store::Database::Sqlite(p.into()),
        None => database::fresh_database(&backend, dir.path(), "bench.db").await,
    };
    if db.is_postgres() {
        eprintln!("dashboard bench database: {db}");
    }
    let state = weldforce::api::test_state(db).await?;
    let token = weldforce::api::create_token(&state, Scope::Read).await?;
    let t = Instant::now();
    let sections = [
        (MAIN, 160.0, welds * 9 / 10),
        ("bench-b", 120.0, welds / 20),
        ("bench-c", 200.0, welds - welds * 9 / 10 - welds / 20),
    ];
    for (i, (id, line, n)) in sections.iter().enumerate() {
        let mut speeds = DEFAULT_SPEEDS_KMH.to_vec();
        speeds.push(*line);
        common::synthetic::fill_section(&state.db, id, *line, &speeds, *n, 11 + i as u64).await?;
    }
    eprintln!("filled {welds} welds in {:.1} s", t.elapsed().as_secs_f64());
    let vacuum_s = database::vacuum_analyze(&state.db).await?;
    if state.db.is_postgres() {
        eprintln!("VACUUM ANALYZE in {vacuum_s:.1} s");
    }
    let database = serde_json::to_string(&backend)?;
    let router = weldforce::web::router(state.clone());
    let pages = [
        ("overview", "/dashboard".to_string()),
        ("section", format!("/dashboard/sections/{MAIN}")),
        (
            "api_section_statistics",
            format!("/api/v1/sections/{MAIN}/statistics"),
        ),
    ];
    for (name, path) in &pages {
        let (mut cold, mut warm) = (Vec::new(), Vec::new());
        let mut bytes = 0;
        for _ in 0..5 {
            weldforce::api::statistics::clear_statistics_cache(&state);
            let t = Instant::now();
            let (status, n) = get(&router, path, &token).await;
            cold.push(ms(t));
            assert_eq!(status, 200, "{path}");
            bytes = n;
        }
        for _ in 0..20 {
            let t = Instant::now();
            let (status, _) = get(&router, path, &token).await;
            warm.push(ms(t));
            assert_eq!(status, 200, "{path}");
        }
        println!(
            "{{\"page\":\"{name}\",\"path\":\"{path}\",\"database\":{database},\"welds\":{welds},\"bytes\":{bytes},\"cold_p50_ms\":{:.1},\"cold_max_ms\":{:.1},\"warm_p50_ms\":{:.1},\"warm_max_ms\":{:.1}}}",
            common::synthetic::pct(cold.clone(), 0.5),
            common::synthetic::pct(cold, 1.0),
            common::synthetic::pct(warm.clone(), 0.5),
            common::synthetic::pct(warm, 1.0),
        );
    }
    Ok(())
}
