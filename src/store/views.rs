//! Read queries of the dashboard pages, the exports and the demo's progress (schema: `migrations/0001_init.sql`).
//!
//! "Latest measurement of a weld" is the one with the largest `measured_at`, ties broken by
//! the largest `measurement_id`: the current measurement of the weld's row in `welds`
//! (migration 0004, maintained by `store::welds`), as the maintenance list reads it.

use super::StoreError;
use serde::Serialize;
use sqlx::{QueryBuilder, Sqlite, SqlitePool};
use std::collections::HashMap;

/// Bound variables per `IN (...)` list (SQLite allows 32766; stay well below).
const IN_CHUNK: usize = 500;

/// The clause that keeps only the latest measurement `m` of each weld: the current
/// measurement of its row in `welds` (maintained on write, see `store::welds`), one
/// primary-key lookup.
const LATEST: &str = "EXISTS (SELECT 1 FROM welds w WHERE w.section_id = m.section_id \
     AND w.weld_id = m.weld_id AND w.measurement_id = m.measurement_id)";

/// One section on the network overview.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct SectionOverview {
    /// Section id.
    pub section_id: String,
    /// Name.
    pub name: String,
    /// Line speed (km/h).
    pub line_speed_kmh: f64,
    /// Rail preset.
    pub rail: String,
    /// Distinct welds.
    pub welds: i64,
    /// Stored measurements.
    pub measurements: i64,
    /// Latest measurements with results.
    pub computed: i64,
    /// Mean max absolute inclination of the latest measurements (mrad).
    pub mean_inclination_mrad: Option<f64>,
    /// Latest measurements with QI > 1 at the line speed.
    pub qi_over_1: i64,
    /// Latest measurements with contact loss at the line speed (either direction).
    pub contact_loss: i64,
}

/// Per-section counts and means over each weld's latest measurement.
pub async fn sections_overview(pool: &SqlitePool) -> Result<Vec<SectionOverview>, StoreError> {
    let sql = format!(
        "SELECT s.section_id, s.name, s.line_speed_kmh, s.rail,
            (SELECT COUNT(DISTINCT weld_id) FROM measurements x WHERE x.section_id = s.section_id) AS welds,
            (SELECT COUNT(*) FROM measurements x WHERE x.section_id = s.section_id) AS measurements,
            COUNT(l.measurement_id) FILTER (WHERE l.computed_at IS NOT NULL) AS computed,
            AVG(l.max_abs_inclination_mrad) AS mean_inclination_mrad,
            COUNT(l.measurement_id) FILTER (WHERE l.line_speed_qi > 1) AS qi_over_1,
            COUNT(l.measurement_id) FILTER (WHERE l.loss = 1) AS contact_loss
         FROM sections s
         LEFT JOIN (
            SELECT m.section_id, m.measurement_id, m.computed_at, m.max_abs_inclination_mrad,
                   m.line_speed_qi,
                   (SELECT MAX(r.contact_loss) FROM results r WHERE r.measurement_id = m.measurement_id
                      AND r.speed_kmh = m.line_speed_kmh) AS loss
            FROM measurements m WHERE {LATEST}
         ) l ON l.section_id = s.section_id
         GROUP BY s.section_id ORDER BY s.section_id"
    );
    Ok(sqlx::query_as(&sql).fetch_all(pool).await?)
}

/// One section's header data.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct SectionHead {
    /// Section id.
    pub section_id: String,
    /// Name.
    pub name: String,
    /// Line speed (km/h).
    pub line_speed_kmh: f64,
    /// Rail preset.
    pub rail: String,
}

/// A weld on a worst-welds list (latest measurement, results at the line speed).
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct WorstWeld {
    /// Section.
    pub section_id: String,
    /// Weld.
    pub weld_id: String,
    /// Its latest measurement.
    pub measurement_id: String,
    /// When measured.
    pub measured_at: String,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// Rail side.
    pub rail_side: Option<String>,
    /// Line speed of the results (km/h).
    pub line_speed_kmh: f64,
    /// Max absolute inclination (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute force at the line speed, both directions (kN).
    pub max_abs_force_kn: f64,
    /// QI at the line speed.
    pub qi: f64,
    /// Contact loss at the line speed (either direction).
    pub contact_loss: bool,
    /// DAF above 2 at the line speed (either direction).
    pub outside_linear_range: bool,
}

/// The `limit` welds with the largest force at their section's line speed, network-wide or
/// in one section.
pub async fn worst_welds(
    pool: &SqlitePool,
    section_id: Option<&str>,
    limit: i64,
) -> Result<Vec<WorstWeld>, StoreError> {
    let sql = format!(
        "SELECT m.section_id, m.weld_id, m.measurement_id, m.measured_at, m.position_km, m.rail_side,
                r.speed_kmh AS line_speed_kmh, m.max_abs_inclination_mrad,
                MAX(r.max_abs_force_kn) AS max_abs_force_kn, MAX(r.qi) AS qi,
                MAX(r.contact_loss) AS contact_loss, MAX(r.outside_linear_range) AS outside_linear_range
         FROM measurements m JOIN results r
           ON r.measurement_id = m.measurement_id AND r.speed_kmh = m.line_speed_kmh
         WHERE (?1 IS NULL OR m.section_id = ?1) AND {LATEST}
         GROUP BY m.measurement_id
         ORDER BY max_abs_force_kn DESC, m.weld_id LIMIT ?2"
    );
    Ok(sqlx::query_as(&sql)
        .bind(section_id)
        .bind(limit)
        .fetch_all(pool)
        .await?)
}

/// One measurement of a weld, for the weld's history table.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct WeldMeasurement {
    /// Measurement id.
    pub measurement_id: String,
    /// When measured.
    pub measured_at: String,
    /// Max absolute inclination (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination on 25 mm (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// QI at the line speed (null until computed).
    pub line_speed_qi: Option<f64>,
    /// When computed.
    pub computed_at: Option<String>,
}

/// Every measurement of one weld, oldest first.
pub async fn weld_measurements(
    pool: &SqlitePool,
    section_id: &str,
    weld_id: &str,
) -> Result<Vec<WeldMeasurement>, StoreError> {
    Ok(sqlx::query_as(
        "SELECT measurement_id, measured_at, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad,
                line_speed_qi, computed_at
         FROM measurements WHERE section_id = ? AND weld_id = ?
         ORDER BY measured_at, measurement_id",
    )
    .bind(section_id)
    .bind(weld_id)
    .fetch_all(pool)
    .await?)
}

/// Progress of the computation over the whole database.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, sqlx::FromRow)]
pub struct Progress {
    /// Stored measurements.
    pub measurements: i64,
    /// Measurements with results.
    pub computed: i64,
}

/// How many measurements have results.
pub async fn progress(pool: &SqlitePool) -> Result<Progress, StoreError> {
    Ok(sqlx::query_as(
        "SELECT COUNT(*) AS measurements, COUNT(computed_at) AS computed FROM measurements",
    )
    .fetch_one(pool)
    .await?)
}

/// One result row of a population: the latest measurement of a weld at one speed and
/// direction. Numbers only (no text), so that a network of many welds decodes fast.
#[derive(Debug, Clone, Copy, PartialEq, sqlx::FromRow)]
pub struct PopulationRow {
    /// Row id of the measurement: the weld's key within a population.
    pub mkey: i64,
    /// Max absolute inclination of the smoothed 5 mm signal (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// True for the reverse running direction.
    pub reverse: bool,
    /// Max absolute dynamic force (kN).
    pub max_abs_force_kn: f64,
}

/// Results of the latest computed measurement of every weld of one section, grouped by
/// measurement (rows of one weld are adjacent).
pub async fn population_rows(
    pool: &SqlitePool,
    section_id: &str,
) -> Result<Vec<PopulationRow>, StoreError> {
    let sql = format!(
        "SELECT m.rowid AS mkey, m.max_abs_inclination_mrad, r.speed_kmh, \
         (r.direction = 'reverse') AS reverse, r.max_abs_force_kn \
         FROM measurements m JOIN results r ON r.measurement_id = m.measurement_id \
         WHERE m.section_id = ?1 AND {LATEST} ORDER BY m.rowid, r.speed_kmh, r.direction"
    );
    Ok(sqlx::query_as(&sql)
        .bind(section_id)
        .fetch_all(pool)
        .await?)
}

/// Weld id of each measurement row id of a section (for links from charts).
pub async fn weld_keys(
    pool: &SqlitePool,
    section_id: &str,
) -> Result<HashMap<i64, String>, StoreError> {
    let rows: Vec<(i64, String)> =
        sqlx::query_as("SELECT rowid, weld_id FROM measurements WHERE section_id = ?")
            .bind(section_id)
            .fetch_all(pool)
            .await?;
    Ok(rows.into_iter().collect())
}

fn push_section_filter(qb: &mut QueryBuilder<'_, Sqlite>, section_ids: &[String]) {
    if section_ids.is_empty() {
        return;
    }
    qb.push(" AND m.section_id IN (");
    let mut sep = qb.separated(", ");
    for s in section_ids {
        sep.push_bind(s.clone());
    }
    sep.push_unseparated(")");
}

/// Which measurements an export covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportScope {
    /// The latest measurement of each weld.
    Latest,
    /// Every measurement (re-measurement history).
    All,
}

/// Keyset position in an export: the last (section, weld, measured_at, measurement) written.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ExportCursor {
    /// Section id.
    pub section_id: String,
    /// Weld id.
    pub weld_id: String,
    /// Measured at.
    pub measured_at: String,
    /// Measurement id.
    pub measurement_id: String,
}

/// Metadata of one exported measurement.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct ExportMeasurement {
    /// Section.
    pub section_id: String,
    /// Rail preset of the section.
    pub rail: String,
    /// The section's line speed (km/h).
    pub line_speed_kmh: f64,
    /// Weld.
    pub weld_id: String,
    /// Measurement.
    pub measurement_id: String,
    /// When measured.
    pub measured_at: String,
    /// Measurements stored for this weld.
    pub measurement_count: i64,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// Rail side.
    pub rail_side: Option<String>,
    /// Max absolute inclination (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination on 25 mm (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// When computed (null while queued).
    pub computed_at: Option<String>,
}

/// One stored result (one speed, one direction).
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct ExportResult {
    /// Measurement.
    pub measurement_id: String,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// "forward" or "reverse".
    pub direction: String,
    /// Max force (kN).
    pub max_force_kn: f64,
    /// Min force (kN).
    pub min_force_kn: f64,
    /// Max absolute force (kN).
    pub max_abs_force_kn: f64,
    /// Position of the max absolute force (mm).
    pub position_of_max_mm: f64,
    /// DAF.
    pub daf: f64,
    /// Contact loss.
    pub contact_loss: bool,
    /// Outside the linear range.
    pub outside_linear_range: bool,
    /// QI.
    pub qi: f64,
}

/// One page of an export: measurements in key order and their results by measurement id.
pub async fn export_page(
    pool: &SqlitePool,
    section_ids: &[String],
    scope: ExportScope,
    after: &ExportCursor,
    limit: i64,
) -> Result<(Vec<ExportMeasurement>, HashMap<String, Vec<ExportResult>>), StoreError> {
    let mut qb = QueryBuilder::<Sqlite>::new(
        "SELECT m.section_id, s.rail, s.line_speed_kmh, m.weld_id, m.measurement_id, m.measured_at, \
         (SELECT COUNT(*) FROM measurements c WHERE c.section_id = m.section_id AND c.weld_id = m.weld_id) \
           AS measurement_count, \
         m.position_km, m.rail_side, m.max_abs_inclination_mrad, m.max_abs_inclination_25mm_mrad, \
         m.computed_at \
         FROM measurements m JOIN sections s ON s.section_id = m.section_id \
         WHERE (m.section_id, m.weld_id, m.measured_at, m.measurement_id) > (",
    );
    qb.push_bind(after.section_id.clone())
        .push(", ")
        .push_bind(after.weld_id.clone())
        .push(", ")
        .push_bind(after.measured_at.clone())
        .push(", ")
        .push_bind(after.measurement_id.clone())
        .push(")");
    if scope == ExportScope::Latest {
        qb.push(" AND ").push(LATEST);
    }
    push_section_filter(&mut qb, section_ids);
    qb.push(" ORDER BY m.section_id, m.weld_id, m.measured_at, m.measurement_id LIMIT ")
        .push_bind(limit);
    let rows: Vec<ExportMeasurement> = qb.build_query_as().fetch_all(pool).await?;
    let mut results: HashMap<String, Vec<ExportResult>> = HashMap::new();
    let ids: Vec<&str> = rows
        .iter()
        .filter(|r| r.computed_at.is_some())
        .map(|r| r.measurement_id.as_str())
        .collect();
    for chunk in ids.chunks(IN_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "SELECT measurement_id, speed_kmh, direction, max_force_kn, min_force_kn, max_abs_force_kn, \
             position_of_max_mm, daf, contact_loss, outside_linear_range, qi \
             FROM results WHERE measurement_id IN (",
        );
        let mut sep = qb.separated(", ");
        for id in chunk {
            sep.push_bind(id.to_string());
        }
        sep.push_unseparated(") ORDER BY measurement_id, speed_kmh, direction");
        let rs: Vec<ExportResult> = qb.build_query_as().fetch_all(pool).await?;
        for r in rs {
            results.entry(r.measurement_id.clone()).or_default().push(r);
        }
    }
    Ok((rows, results))
}

/// Ids of the sections that exist among `ids` (to answer 404 for unknown filters).
pub async fn unknown_sections(
    pool: &SqlitePool,
    ids: &[String],
) -> Result<Vec<String>, StoreError> {
    let mut unknown = Vec::new();
    for id in ids {
        let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM sections WHERE section_id = ?")
            .bind(id)
            .fetch_one(pool)
            .await?;
        if n == 0 {
            unknown.push(id.clone());
        }
    }
    Ok(unknown)
}
