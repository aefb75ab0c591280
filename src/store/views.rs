//! Read queries of the dashboard pages, the exports and the demo's progress (schema: `migrations/0001_init.sql`).
//!
//! "Latest measurement of a weld" is the one with the largest `measured_at`, ties broken by
//! the largest `measurement_id`: the current measurement of the weld's row in `welds`
//! (migration 0004, maintained by `store::welds`), as the maintenance list reads it.

use super::db::{on, push_in, Ex};
use super::StoreError;
use crate::model::ContactModel;
use serde::Serialize;
use sqlx::QueryBuilder;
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
    /// Welds whose latest measurement has data-quality warnings.
    pub welds_with_warnings: i64,
}

/// Per-section counts and means over each weld's latest measurement: the `welds` table
/// (one row per weld with its summary at the line speed), one pass over it.
pub async fn sections_overview(ex: impl Into<Ex<'_>>) -> Result<Vec<SectionOverview>, StoreError> {
    let rows = on!(ex, c => {
        // One sequential scan of `welds` (SQLite: NOT INDEXED, through an index every row is
        // a random lookup, 3x slower for 100 000 welds; PostgreSQL has no such hint and
        // chooses by its statistics), aggregated before the join.
        let hint = if PG { "" } else { " NOT INDEXED" };
        sqlx::query_as(&format!(
            "SELECT s.section_id, s.name, s.line_speed_kmh, s.rail,
                COALESCE(a.welds, 0) AS welds,
                (SELECT COUNT(*) FROM measurements x WHERE x.section_id = s.section_id)
                  AS measurements,
                COALESCE(a.computed, 0) AS computed,
                a.mean_inclination_mrad,
                COALESCE(a.qi_over_1, 0) AS qi_over_1,
                COALESCE(a.contact_loss, 0) AS contact_loss,
                COALESCE(a.welds_with_warnings, 0) AS welds_with_warnings
             FROM sections s LEFT JOIN (
                SELECT section_id, COUNT(*) AS welds, COUNT(computed_at) AS computed,
                       AVG(max_abs_inclination_mrad) AS mean_inclination_mrad,
                       COUNT(*) FILTER (WHERE qi > 1) AS qi_over_1,
                       COUNT(*) FILTER (WHERE contact_loss = 1) AS contact_loss,
                       COUNT(*) FILTER (WHERE warnings_count > 0) AS welds_with_warnings
                FROM welds{hint} GROUP BY section_id
             ) a ON a.section_id = s.section_id
             ORDER BY s.section_id"
        ))
        .fetch_all(&mut *c)
        .await?
    });
    Ok(rows)
}

/// How many welds of a section have data-quality warnings on their latest measurement: the
/// partial index of those welds (migration 0006), not the section's rows.
pub async fn welds_with_warnings(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
) -> Result<i64, StoreError> {
    let (n,): (i64,) = on!(ex, c => sqlx::query_as(
        "SELECT COUNT(*) FROM welds WHERE section_id = $1 AND warnings_count > 0",
    )
    .bind(section_id)
    .fetch_one(&mut *c)
    .await?);
    Ok(n)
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
    /// The contact law that produced `max_abs_force_kn` (the direction with the larger force).
    pub contact_model: ContactModel,
    /// The longer time without contact of the two directions at the line speed (ms).
    pub contact_loss_ms: f64,
}

/// The `limit` welds with the largest force at their section's line speed, network-wide or
/// in one section: the `welds` table's summaries (a top-`limit` pass over one row per weld),
/// the DAF flag read from the results of only those welds.
pub async fn worst_welds(
    ex: impl Into<Ex<'_>>,
    section_id: Option<&str>,
    limit: i64,
) -> Result<Vec<WorstWeld>, StoreError> {
    // The 0/1 flags compared to become booleans (`bool` on PostgreSQL); `DESC NULLS LAST` is
    // SQLite's order for DESC and that of the PostgreSQL index `welds_force_desc`.
    let rows = on!(ex, c => sqlx::query_as(
        "SELECT w.section_id, w.weld_id, w.measurement_id, w.measured_at, w.position_km,
                w.rail_side, w.line_speed_kmh, w.max_abs_inclination_mrad, w.max_abs_force_kn,
                w.qi, w.contact_loss <> 0 AS contact_loss,
                (SELECT MAX(r.outside_linear_range) FROM results r
                  WHERE r.measurement_id = w.measurement_id AND r.speed_kmh = w.line_speed_kmh)
                  <> 0 AS outside_linear_range,
                COALESCE(w.contact_model, 'linear') AS contact_model,
                COALESCE(w.contact_loss_ms, 0) AS contact_loss_ms
         FROM welds w
         WHERE ($1 IS NULL OR w.section_id = $1) AND w.max_abs_force_kn IS NOT NULL
         ORDER BY w.max_abs_force_kn DESC NULLS LAST, w.weld_id LIMIT $2",
    )
    .bind(section_id)
    .bind(limit)
    .fetch_all(&mut *c)
    .await?);
    Ok(rows)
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
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    weld_id: &str,
) -> Result<Vec<WeldMeasurement>, StoreError> {
    let rows = on!(ex, c => sqlx::query_as(
        "SELECT measurement_id, measured_at, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad,
                line_speed_qi, computed_at
         FROM measurements WHERE section_id = $1 AND weld_id = $2
         ORDER BY measured_at, measurement_id",
    )
    .bind(section_id)
    .bind(weld_id)
    .fetch_all(&mut *c)
    .await?);
    Ok(rows)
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
pub async fn progress(ex: impl Into<Ex<'_>>) -> Result<Progress, StoreError> {
    let p = on!(ex, c => sqlx::query_as(
        "SELECT COUNT(*) AS measurements, COUNT(computed_at) AS computed FROM measurements",
    )
    .fetch_one(&mut *c)
    .await?);
    Ok(p)
}

/// Section and weld id of each of `rowids` (measurement row ids, e.g. the points a chart
/// kept), in chunks of bound variables; unknown row ids are left out.
pub async fn welds_of_rowids(
    ex: impl Into<Ex<'_>>,
    rowids: &[i64],
) -> Result<HashMap<i64, (String, String)>, StoreError> {
    let mut out = HashMap::with_capacity(rowids.len());
    on!(ex, c => {
        for chunk in rowids.chunks(IN_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "SELECT rowid, section_id, weld_id FROM measurements WHERE ",
            );
            push_in(&mut qb, "rowid", chunk.iter().copied());
            let rows: Vec<(i64, String, String)> = qb.build_query_as().fetch_all(&mut *c).await?;
            out.extend(rows.into_iter().map(|(r, s, w)| (r, (s, w))));
        }
    });
    Ok(out)
}

fn push_section_filter<'args, DB: sqlx::Database>(
    qb: &mut QueryBuilder<'args, DB>,
    section_ids: &[String],
) where
    String: sqlx::Encode<'args, DB> + sqlx::Type<DB>,
{
    if section_ids.is_empty() {
        return;
    }
    push_in(qb, " AND m.section_id", section_ids.iter().cloned());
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
    /// Its results were computed by another model than the section's current one and are
    /// being recomputed (migration 0005).
    pub stale: bool,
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
    /// The contact law that produced the result.
    pub contact_model: ContactModel,
    /// Time without contact (ms).
    pub contact_loss_ms: f64,
}

/// One page of an export: measurements in key order and their results by measurement id.
pub async fn export_page(
    ex: impl Into<Ex<'_>>,
    section_ids: &[String],
    scope: ExportScope,
    after: &ExportCursor,
    limit: i64,
) -> Result<(Vec<ExportMeasurement>, HashMap<String, Vec<ExportResult>>), StoreError> {
    let mut results: HashMap<String, Vec<ExportResult>> = HashMap::new();
    let rows = on!(ex, c => {
        // The keyset compares text in byte order on both backends (COLLATE "C" on PostgreSQL).
        let mut qb = QueryBuilder::<Backend>::new(
            "SELECT m.section_id, s.rail, s.line_speed_kmh, m.weld_id, m.measurement_id, \
             m.measured_at, \
             (SELECT COUNT(*) FROM measurements c WHERE c.section_id = m.section_id \
              AND c.weld_id = m.weld_id) AS measurement_count, \
             m.position_km, m.rail_side, m.max_abs_inclination_mrad, \
             m.max_abs_inclination_25mm_mrad, m.computed_at, ",
        );
        qb.push(super::staleness::STALE_EXPR);
        qb.push(
            " AS stale \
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
        let rows: Vec<ExportMeasurement> = qb.build_query_as().fetch_all(&mut *c).await?;
        let ids: Vec<&str> = rows
            .iter()
            .filter(|r| r.computed_at.is_some())
            .map(|r| r.measurement_id.as_str())
            .collect();
        for chunk in ids.chunks(IN_CHUNK) {
            // The 0/1 flags compared to become booleans (`bool` on PostgreSQL).
            let mut qb = QueryBuilder::<Backend>::new(
                "SELECT measurement_id, speed_kmh, direction, max_force_kn, min_force_kn, \
                 max_abs_force_kn, position_of_max_mm, daf, contact_loss <> 0 AS contact_loss, \
                 outside_linear_range <> 0 AS outside_linear_range, qi, contact_model, \
                 contact_loss_ms FROM results WHERE ",
            );
            push_in(&mut qb, "measurement_id", chunk.iter().map(|id| id.to_string()));
            qb.push(" ORDER BY measurement_id, speed_kmh, direction");
            let rs: Vec<ExportResult> = qb.build_query_as().fetch_all(&mut *c).await?;
            for r in rs {
                results.entry(r.measurement_id.clone()).or_default().push(r);
            }
        }
        rows
    });
    Ok((rows, results))
}

/// Ids of the sections that exist among `ids` (to answer 404 for unknown filters).
pub async fn unknown_sections(
    ex: impl Into<Ex<'_>>,
    ids: &[String],
) -> Result<Vec<String>, StoreError> {
    let mut unknown = Vec::new();
    on!(ex, c => {
        for id in ids {
            let (n,): (i64,) =
                sqlx::query_as("SELECT COUNT(*) FROM sections WHERE section_id = $1")
                    .bind(id)
                    .fetch_one(&mut *c)
                    .await?;
            if n == 0 {
                unknown.push(id.clone());
            }
        }
    });
    Ok(unknown)
}
