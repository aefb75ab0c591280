//! Benchmark: the dashboard's network overview and section page of a 100 000-weld network
//! (goal: ≤ 300 ms server time warm, ≤ 1 s cold), through the real router on a real SQLite
//! file, next to the API's statistics answer for the same section.
//!
//! `cargo bench --bench dashboard [-- WELDS]` prints one JSON line per page with the median
//! and maximum of cold requests (statistics cache emptied before each) and of warm ones.
//! The network is three sections (90 %, 5 %, 5 % of the welds) filled through the store's own
//! write functions (`tests/common/synthetic.rs`), results at the service's default speeds
//! and each section's line speed, both directions.

#[path = "../tests/common/mod.rs"]
mod common;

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
    let dir = tempfile::tempdir()?;
    // WELDFORCE_BENCH_DB keeps the filled database (for looking into it afterwards).
    let db_path = std::env::var_os("WELDFORCE_BENCH_DB")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| dir.path().join("bench.db"));
    let state = weldforce::api::test_state(&db_path).await?;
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
            "{{\"page\":\"{name}\",\"path\":\"{path}\",\"welds\":{welds},\"bytes\":{bytes},\"cold_p50_ms\":{:.1},\"cold_max_ms\":{:.1},\"warm_p50_ms\":{:.1},\"warm_max_ms\":{:.1}}}",
            common::synthetic::pct(cold.clone(), 0.5),
            common::synthetic::pct(cold, 1.0),
            common::synthetic::pct(warm.clone(), 0.5),
            common::synthetic::pct(warm, 1.0),
        );
    }
    Ok(())
}
