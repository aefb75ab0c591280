//! The `welds` table (migration 0004): one row per weld with its current measurement and
//! its summary at the line speed, maintained by the upload, the results and a line-speed
//! change; and the maintenance list read from it answers exactly as the former
//! `ROW_NUMBER` definition, kept here as the reference.

mod common;

use sqlx::SqlitePool;
use weldforce::analysis::{SpeedResult, WeldAnalysis};
use weldforce::model::{Direction, TrackParams, VehicleParams};
use weldforce::store::measurements::{self, NewMeasurement};
use weldforce::store::results::{self, Computed};
use weldforce::store::sections::{self, Section};
use weldforce::store::welds::{self, WeldQuery, WeldRow, WeldSort};
use weldforce::store::Db;

const LINE: f64 = 100.0;

/// The SQLite pool of `db` (the reference queries of this file are SQLite's).
fn sqlite(db: &Db) -> &SqlitePool {
    db.sqlite().expect("an SQLite database")
}

async fn db() -> (tempfile::TempDir, Db) {
    let dir = tempfile::tempdir().unwrap();
    let pool = weldforce::store::open(&dir.path().join("w.db"), 2)
        .await
        .unwrap();
    (dir, pool)
}

fn section(id: &str, line: f64) -> Section {
    Section {
        section_id: id.into(),
        name: id.into(),
        line_speed_kmh: line,
        rail: "54E1".into(),
        vehicle: VehicleParams::default(),
        track: TrackParams::default(),
        contact_model: None,
        levels: None,
        created_at: "2026-01-01T00:00:00Z".into(),
        updated_at: "2026-01-01T00:00:00Z".into(),
    }
}

fn meas(section: &str, weld: &str, id: &str, at: &str, inc: f64) -> NewMeasurement {
    NewMeasurement {
        measurement_id: id.into(),
        section_id: section.into(),
        weld_id: weld.into(),
        measured_at: at.into(),
        position_km: (inc > 1.0).then_some(inc * 2.0),
        rail_side: Some("left".into()),
        sample_interval_mm: 5.0,
        x0_mm: 0.0,
        heights_mm: vec![0.0; 4],
        content_sha256: id.into(),
        max_abs_inclination_mrad: inc,
        max_abs_inclination_25mm_mrad: inc * 0.8,
        warnings: Vec::new(),
    }
}

fn computed(id: &str, speeds: &[f64], line: f64, f: f64) -> Computed {
    let mut results = Vec::new();
    for &speed_kmh in speeds {
        for (k, direction) in [Direction::Forward, Direction::Reverse]
            .into_iter()
            .enumerate()
        {
            let force = f * speed_kmh / 100.0 + k as f64;
            results.push(SpeedResult {
                speed_kmh,
                direction,
                max_force_kn: force,
                min_force_kn: 0.0,
                max_abs_force_kn: force,
                time_of_max_ms: 1.0,
                position_of_max_mm: 1.0,
                daf: 1.0 + force / 1000.0,
                contact_loss: force > 150.0 && k == 1,
                outside_linear_range: false,
                contact_model: Default::default(),
                contact_loss_ms: 0.0,
                qi: force / 60.0,
            });
        }
    }
    Computed {
        measurement_id: id.into(),
        line_speed_kmh: line,
        analysis: WeldAnalysis {
            samples: 4,
            smoothed_samples: 4,
            sample_interval_mm: 5.0,
            max_abs_inclination_mrad: f / 50.0,
            max_abs_inclination_25mm_mrad: f / 60.0,
            results,
        },
        model_fingerprint: None,
    }
}

async fn upload(pool: &Db, items: &[NewMeasurement]) {
    let mut tx = weldforce::store::begin_write(pool).await.unwrap();
    let refs: Vec<&NewMeasurement> = items.iter().collect();
    measurements::insert_many(&mut tx, &refs, "2026-06-01T00:00:00Z")
        .await
        .unwrap();
    tx.commit().await.unwrap();
}

async fn write(pool: &Db, items: &[Computed]) {
    let mut tx = weldforce::store::begin_write(pool).await.unwrap();
    let refs: Vec<&Computed> = items.iter().collect();
    results::write(&mut tx, &refs, "2026-06-02T00:00:00Z")
        .await
        .unwrap();
    tx.commit().await.unwrap();
}

#[derive(Debug, PartialEq, sqlx::FromRow)]
struct Weld {
    measurement_id: String,
    measurement_count: i64,
    line_speed_kmh: f64,
    max_abs_force_kn: Option<f64>,
    qi: Option<f64>,
    contact_loss: Option<bool>,
    computed_at: Option<String>,
}

async fn weld(pool: &Db, s: &str, w: &str) -> Weld {
    sqlx::query_as(
        "SELECT measurement_id, measurement_count, line_speed_kmh, max_abs_force_kn, qi, \
         contact_loss, computed_at FROM welds WHERE section_id = ? AND weld_id = ?",
    )
    .bind(s)
    .bind(w)
    .fetch_one(sqlite(pool))
    .await
    .unwrap()
}

#[tokio::test]
async fn a_newer_measurement_replaces_an_older_one_does_not_and_ties_go_to_the_larger_id() {
    let (_d, pool) = db().await;
    sections::insert(&pool, &section("s", LINE)).await.unwrap();
    upload(&pool, &[meas("s", "w1", "b", "2026-03-01T00:00:00Z", 1.0)]).await;
    let w = weld(&pool, "s", "w1").await;
    assert_eq!((w.measurement_id.as_str(), w.measurement_count), ("b", 1));
    assert_eq!((w.max_abs_force_kn, w.computed_at), (None, None));
    // Newer: replaces.
    upload(&pool, &[meas("s", "w1", "c", "2026-04-01T00:00:00Z", 1.0)]).await;
    assert_eq!(weld(&pool, "s", "w1").await.measurement_id, "c");
    // Older: only counts.
    upload(&pool, &[meas("s", "w1", "z", "2026-01-01T00:00:00Z", 1.0)]).await;
    let w = weld(&pool, "s", "w1").await;
    assert_eq!((w.measurement_id.as_str(), w.measurement_count), ("c", 3));
    // Same time: the larger id wins, whichever comes first, also within one upload.
    upload(&pool, &[meas("s", "w1", "a", "2026-04-01T00:00:00Z", 1.0)]).await;
    assert_eq!(weld(&pool, "s", "w1").await.measurement_id, "c");
    upload(
        &pool,
        &[
            meas("s", "w1", "d", "2026-04-01T00:00:00Z", 1.0),
            meas("s", "w2", "e", "2026-04-01T00:00:00Z", 1.0),
        ],
    )
    .await;
    assert_eq!(weld(&pool, "s", "w1").await.measurement_id, "d");
    assert_eq!(weld(&pool, "s", "w2").await.measurement_id, "e");
}

#[tokio::test]
async fn results_fill_the_summary_and_a_recomputation_and_a_line_speed_change_follow() {
    let (_d, pool) = db().await;
    sections::insert(&pool, &section("s", LINE)).await.unwrap();
    upload(
        &pool,
        &[
            meas("s", "w1", "old", "2026-01-01T00:00:00Z", 1.0),
            meas("s", "w1", "new", "2026-02-01T00:00:00Z", 1.0),
        ],
    )
    .await;
    // Results of a measurement that is not the current one leave the summary empty.
    write(&pool, &[computed("old", &[80.0, LINE], LINE, 100.0)]).await;
    assert_eq!(weld(&pool, "s", "w1").await.max_abs_force_kn, None);
    write(&pool, &[computed("new", &[80.0, LINE], LINE, 160.0)]).await;
    let w = weld(&pool, "s", "w1").await;
    assert_eq!(w.max_abs_force_kn, Some(161.0)); // the larger direction
    assert_eq!(w.qi, Some(161.0 / 60.0));
    assert_eq!(w.contact_loss, Some(true));
    assert_eq!(w.computed_at.as_deref(), Some("2026-06-02T00:00:00Z"));
    // Re-computation with other results.
    write(&pool, &[computed("new", &[80.0, LINE], LINE, 120.0)]).await;
    let w = weld(&pool, "s", "w1").await;
    assert_eq!(
        (w.max_abs_force_kn, w.contact_loss),
        (Some(121.0), Some(false))
    );
    // The line speed changes to 80 km/h: results at 80 exist, the summary follows at once.
    let mut s = sections::get(&pool, "s").await.unwrap().unwrap();
    s.line_speed_kmh = 80.0;
    let mut tx = weldforce::store::begin_write(&pool).await.unwrap();
    sections::update(&mut tx, &s).await.unwrap();
    tx.commit().await.unwrap();
    let w = weld(&pool, "s", "w1").await;
    assert_eq!((w.line_speed_kmh, w.max_abs_force_kn), (80.0, Some(97.0)));
    // To 90 km/h: nothing computed there yet, empty until the re-computation writes it.
    s.line_speed_kmh = 90.0;
    let mut tx = weldforce::store::begin_write(&pool).await.unwrap();
    sections::update(&mut tx, &s).await.unwrap();
    tx.commit().await.unwrap();
    let w = weld(&pool, "s", "w1").await;
    assert_eq!(
        (w.line_speed_kmh, w.max_abs_force_kn, w.qi),
        (90.0, None, None)
    );
    write(&pool, &[computed("new", &[80.0, 90.0], 90.0, 120.0)]).await;
    let w = weld(&pool, "s", "w1").await;
    assert_eq!(w.max_abs_force_kn, Some(120.0 * 0.9 + 1.0));
}

/// The maintenance list before migration 0004.
async fn reference(pool: &Db, q: &WeldQuery) -> Vec<WeldRow> {
    let col = match q.sort.0 {
        WeldSort::MaxAbsForce => "max_abs_force_kn",
        WeldSort::Qi => "qi",
        WeldSort::WeldId => "weld_id",
        WeldSort::MeasuredAt => "measured_at",
        WeldSort::PositionKm => "position_km",
        WeldSort::Daf => "daf",
    };
    let sql = common::old_maintenance_list_sql(col, q.sort.1);
    sqlx::query_as(&sql)
        .bind(&q.section_id)
        .bind(q.speed_kmh)
        .bind(q.qi_gt)
        .bind(q.force_gt_kn)
        .bind(q.contact_loss)
        .bind(q.limit)
        .bind(q.offset)
        .fetch_all(sqlite(pool))
        .await
        .unwrap()
}

/// A mixed section: re-measured welds (newer, older, same time), uncomputed ones, equal
/// forces (ties by weld id), missing positions, and a second section beside it.
async fn mixed(pool: &Db) {
    sections::insert(pool, &section("s", LINE)).await.unwrap();
    sections::insert(pool, &section("t", LINE)).await.unwrap();
    let mut ms = Vec::new();
    let mut cs = Vec::new();
    for w in 0..60 {
        let weld = format!("w{:02}", (w * 37) % 60);
        for c in 0..(1 + w % 3) {
            let id = format!("m{w:02}{c}");
            let at = format!("2026-0{}-01T00:00:00Z", 1 + (c + w) % 2);
            ms.push(meas("s", &weld, &id, &at, (w % 7) as f64 * 0.5));
            if (w + c) % 5 != 0 {
                cs.push(computed(
                    &id,
                    &[80.0, LINE],
                    LINE,
                    50.0 + (w % 9) as f64 * 20.0,
                ));
            }
        }
        ms.push(meas(
            "t",
            &weld,
            &format!("t{w:02}"),
            "2026-05-01T00:00:00Z",
            2.0,
        ));
    }
    upload(pool, &ms[..70]).await;
    upload(pool, &ms[70..]).await;
    write(pool, &cs[..40]).await;
    write(pool, &cs[40..]).await;
}

#[tokio::test]
async fn the_list_answers_as_the_former_definition_for_every_sort_filter_speed_and_page() {
    let (_d, pool) = db().await;
    mixed(&pool).await;
    let sorts = [
        WeldSort::MaxAbsForce,
        WeldSort::Qi,
        WeldSort::WeldId,
        WeldSort::MeasuredAt,
        WeldSort::PositionKm,
    ];
    let filters: [(Option<f64>, Option<f64>, Option<bool>); 6] = [
        (None, None, None),
        (Some(2.0), None, None),
        (None, Some(120.0), None),
        (None, None, Some(true)),
        (None, None, Some(false)),
        (Some(1.0), Some(90.0), Some(false)),
    ];
    let mut checked = 0;
    for speed_kmh in [LINE, 80.0, 60.0] {
        for sort in sorts {
            for desc in [true, false] {
                for (qi_gt, force_gt_kn, contact_loss) in filters {
                    for (limit, offset) in [(1000, 0), (7, 0), (7, 14)] {
                        let q = WeldQuery {
                            section_id: "s".into(),
                            speed_kmh,
                            sort: (sort, desc),
                            qi_gt,
                            force_gt_kn,
                            contact_loss,
                            warnings: None,
                            ranges: vec![],
                            range_column: WeldSort::Qi,
                            only_weld_ids: None,
                            limit,
                            offset,
                        };
                        let got = welds::list(&pool, &q).await.unwrap();
                        assert_eq!(got, reference(&pool, &q).await, "{q:?}");
                        checked += got.len();
                    }
                }
            }
        }
    }
    assert!(checked > 1000, "the cases return rows");
}

/// Every column of a `welds` row.
#[derive(Debug, PartialEq, sqlx::FromRow)]
struct WeldDump {
    section_id: String,
    weld_id: String,
    measurement_id: String,
    measured_at: String,
    position_km: Option<f64>,
    rail_side: Option<String>,
    measurement_count: i64,
    max_abs_inclination_mrad: f64,
    max_abs_inclination_25mm_mrad: f64,
    computed_at: Option<String>,
    line_speed_kmh: f64,
    max_abs_force_kn: Option<f64>,
    daf: Option<f64>,
    qi: Option<f64>,
    contact_loss: Option<i64>,
}

#[tokio::test]
async fn the_migration_backfill_builds_the_same_table() {
    let (_d, pool) = db().await;
    mixed(&pool).await;
    let dump = |pool: Db| async move {
        let rows: Vec<WeldDump> = pool
            .fetch_all_as("SELECT * FROM welds ORDER BY section_id, weld_id")
            .await
            .unwrap();
        rows
    };
    let maintained = dump(pool.clone()).await;
    assert_eq!(maintained.len(), 120);
    let sql = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations/0004_welds.sql"),
    )
    .unwrap();
    let backfill = &sql[sql.find("WITH k(").expect("the backfill statement")..];
    pool.execute_sql("DELETE FROM welds").await.unwrap();
    sqlx::raw_sql(backfill)
        .execute(sqlite(&pool))
        .await
        .unwrap();
    assert_eq!(dump(pool.clone()).await, maintained);
}

/// The statistics' population (no date range) is exactly the `welds` table's current
/// measurements: the scanner's "latest per weld" and the table maintained on write agree.
#[tokio::test]
async fn the_statistics_population_is_the_welds_tables_current_measurements() {
    let (_dir, pool) = db().await;
    common::synthetic::fill_section(&pool, "pop-a", 100.0, &[80.0, 100.0], 700, 3)
        .await
        .expect("fill");
    common::synthetic::fill_section(&pool, "pop-b", 120.0, &[120.0], 300, 4)
        .await
        .expect("fill");
    for section in ["pop-a", "pop-b"] {
        let filter = weldforce::store::population::PopulationFilter {
            section_ids: vec![section.into()],
            ..Default::default()
        };
        let pop = weldforce::store::population::load_compact(&pool, &filter)
            .await
            .expect("population");
        let mut table: Vec<(i64,)> = sqlx::query_as(
            "SELECT m.rowid FROM welds w JOIN measurements m \
             ON m.measurement_id = w.measurement_id WHERE w.section_id = ? ORDER BY m.rowid",
        )
        .bind(section)
        .fetch_all(sqlite(&pool))
        .await
        .expect("welds table");
        table.sort_unstable();
        let table: Vec<i64> = table.into_iter().map(|(r,)| r).collect();
        assert_eq!(pop.measurement_rowids, table, "{section}");
        assert!(pop.pending > 0, "some latest measurements are uncomputed");
    }
}
