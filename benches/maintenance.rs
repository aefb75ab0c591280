//! Benchmark: the maintenance list (`GET /api/v1/sections/{id}/welds`) of one section of
//! 100 000 welds, first page of 50, for each sort and a few filters (goal: p50 ≤ 5 ms,
//! independent of the section size).
//!
//! `cargo bench --bench maintenance [-- WELDS]` prints one JSON line per case with p50/p99 of
//! `store::welds::list` (the `welds` table, migration 0004) and of the former definition (a
//! `ROW_NUMBER` window over every measurement of the section, kept here verbatim as the
//! reference), and checks that both return the same page.
//!
//! The section is filled through the store's own write functions (`measurements::insert_many`
//! in an upload transaction, `results::write` as the workers' writer does), so the `welds`
//! table is maintained exactly as in service; the rows are synthetic (8 samples, forces drawn
//! from a fixed-seed generator), no engine runs. One weld in ten is measured twice, one
//! measurement in twenty is left uncomputed (null summary), results at 2 speeds × 2 directions.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;
use weldforce::store::welds::{self, WeldQuery, WeldRow, WeldSort};

const SECTION: &str = "bench-maint";
const LINE_SPEED: f64 = 100.0;
const OTHER_SPEED: f64 = 80.0;

/// The maintenance list before migration 0004, the reference of every case.
fn old_sql(col: &str, desc: bool) -> String {
    common::old_maintenance_list_sql(col, desc)
}

async fn old_list(pool: &weldforce::store::Db, q: &WeldQuery, col: &str) -> Vec<WeldRow> {
    sqlx::query_as(&old_sql(col, q.sort.1))
        .bind(&q.section_id)
        .bind(q.speed_kmh)
        .bind(q.qi_gt)
        .bind(q.force_gt_kn)
        .bind(q.contact_loss)
        .bind(q.limit)
        .bind(q.offset)
        .fetch_all(pool.sqlite().expect("the reference query is SQLite's"))
        .await
        .expect("old query")
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100_000);
    let dir = tempfile::tempdir()?;
    let pool = weldforce::store::open(&dir.path().join("bench.db"), 4).await?;
    let t = Instant::now();
    common::synthetic::fill_section(&pool, SECTION, LINE_SPEED, &[OTHER_SPEED, LINE_SPEED], n, 9)
        .await?;
    eprintln!("filled {n} welds in {:.1} s", t.elapsed().as_secs_f64());
    let base = WeldQuery {
        section_id: SECTION.into(),
        speed_kmh: LINE_SPEED,
        sort: (WeldSort::MaxAbsForce, true),
        qi_gt: None,
        force_gt_kn: None,
        contact_loss: None,
        warnings: None,
        ranges: vec![],
        range_column: WeldSort::Qi,
        only_weld_ids: None,
        limit: 51,
        offset: 0,
    };
    let cases: Vec<(&str, WeldQuery)> = vec![
        ("-max_abs_force_kn", base.clone()),
        (
            "-qi",
            WeldQuery {
                sort: (WeldSort::Qi, true),
                ..base.clone()
            },
        ),
        (
            "max_abs_force_kn",
            WeldQuery {
                sort: (WeldSort::MaxAbsForce, false),
                ..base.clone()
            },
        ),
        (
            "qi",
            WeldQuery {
                sort: (WeldSort::Qi, false),
                ..base.clone()
            },
        ),
        (
            "-measured_at",
            WeldQuery {
                sort: (WeldSort::MeasuredAt, true),
                ..base.clone()
            },
        ),
        (
            "position_km",
            WeldQuery {
                sort: (WeldSort::PositionKm, false),
                ..base.clone()
            },
        ),
        (
            "weld_id",
            WeldQuery {
                sort: (WeldSort::WeldId, false),
                ..base.clone()
            },
        ),
        (
            "-max_abs_force_kn&qi_gt=1",
            WeldQuery {
                qi_gt: Some(1.0),
                ..base.clone()
            },
        ),
        (
            "-qi&force_gt_kn=150",
            WeldQuery {
                sort: (WeldSort::Qi, true),
                force_gt_kn: Some(150.0),
                ..base.clone()
            },
        ),
        (
            "-max_abs_force_kn&contact_loss=true",
            WeldQuery {
                contact_loss: Some(true),
                ..base.clone()
            },
        ),
        (
            "-qi&contact_loss=false",
            WeldQuery {
                sort: (WeldSort::Qi, true),
                contact_loss: Some(false),
                ..base.clone()
            },
        ),
        (
            "-max_abs_force_kn&speed_kmh=80",
            WeldQuery {
                speed_kmh: OTHER_SPEED,
                ..base.clone()
            },
        ),
        (
            "-max_abs_force_kn&cursor=offset 5000",
            WeldQuery {
                offset: 5000,
                ..base.clone()
            },
        ),
    ];
    let cols = |s: WeldSort| match s {
        WeldSort::MaxAbsForce => "max_abs_force_kn",
        WeldSort::Qi => "qi",
        WeldSort::WeldId => "weld_id",
        WeldSort::MeasuredAt => "measured_at",
        WeldSort::PositionKm => "position_km",
        WeldSort::Daf => "daf",
    };
    for (name, q) in &cases {
        let col = cols(q.sort.0);
        let (mut old, mut new) = (vec![], vec![]);
        let reference = old_list(&pool, q, col).await;
        for _ in 0..3 {
            let t = Instant::now();
            old_list(&pool, q, col).await;
            old.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let mut page = Vec::new();
        for _ in 0..200 {
            let t = Instant::now();
            page = welds::list(&pool, q).await?;
            new.push(t.elapsed().as_secs_f64() * 1e3);
        }
        assert_eq!(
            page, reference,
            "{name}: the welds table must answer as the old query"
        );
        println!(
            "{{\"case\":\"{name}\",\"welds\":{n},\"rows\":{},\"old_p50_ms\":{:.2},\"old_max_ms\":{:.2},\"new_p50_ms\":{:.3},\"new_p99_ms\":{:.3}}}",
            page.len(),
            common::synthetic::pct(old.clone(), 0.5),
            common::synthetic::pct(old, 1.0),
            common::synthetic::pct(new.clone(), 0.5),
            common::synthetic::pct(new, 0.99)
        );
    }
    Ok(())
}
