//! Measurements: immutable trolley records, idempotent by the client's `measurement_id`.

use super::{decode_heights, encode_heights, StoreError};
use crate::model::{ModelParams, TrackParams, VehicleParams};
use serde::Serialize;
use sqlx::{QueryBuilder, Sqlite, SqliteConnection, SqlitePool};
use std::collections::HashMap;

/// SQLite's default limit on bound variables is 32766; stay well below it.
const IN_CHUNK: usize = 500;
/// Rows per multi-row INSERT (17 columns each).
const INSERT_CHUNK: usize = 200;

/// A validated measurement ready to be stored.
#[derive(Debug, Clone, PartialEq)]
pub struct NewMeasurement {
    /// The client's key.
    pub measurement_id: String,
    /// Section the weld lies in.
    pub section_id: String,
    /// The weld.
    pub weld_id: String,
    /// When it was measured (stored form, UTC RFC 3339).
    pub measured_at: String,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// `left` or `right`.
    pub rail_side: Option<String>,
    /// Sample spacing (mm).
    pub sample_interval_mm: f64,
    /// Position of the first sample (mm).
    pub x0_mm: f64,
    /// Heights (mm).
    pub heights_mm: Vec<f64>,
    /// Hash of the content, to tell a retry (same) from a conflict (other content).
    pub content_sha256: String,
    /// Geometry metric (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Geometry metric (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
}

/// Stored metadata and geometry metrics of one measurement (no heights).
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct MeasurementMeta {
    /// The client's key.
    pub measurement_id: String,
    /// Section.
    pub section_id: String,
    /// Weld.
    pub weld_id: String,
    /// When measured (UTC RFC 3339).
    pub measured_at: String,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// `left` or `right`.
    pub rail_side: Option<String>,
    /// Sample spacing (mm).
    pub sample_interval_mm: f64,
    /// Position of the first sample (mm).
    pub x0_mm: f64,
    /// Number of samples.
    pub samples: i64,
    /// Max absolute inclination, sample basis (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination, 25 mm basis (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// Line speed used by the current results (km/h).
    pub line_speed_kmh: Option<f64>,
    /// QI at that line speed.
    pub line_speed_qi: Option<f64>,
    /// When the current results were written.
    pub computed_at: Option<String>,
    /// When the measurement was stored.
    pub created_at: String,
}

const META_COLUMNS: &str =
    "measurement_id, section_id, weld_id, measured_at, position_km, rail_side, \
    sample_interval_mm, x0_mm, samples, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, \
    line_speed_kmh, line_speed_qi, computed_at, created_at";

/// Stored content hashes of those of `ids` that exist.
pub async fn existing_hashes(
    conn: &mut SqliteConnection,
    ids: &[&str],
) -> Result<HashMap<String, String>, StoreError> {
    let mut out = HashMap::new();
    for chunk in ids.chunks(IN_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "SELECT measurement_id, content_sha256 FROM measurements WHERE measurement_id IN (",
        );
        let mut sep = qb.separated(", ");
        for id in chunk {
            sep.push_bind(*id);
        }
        qb.push(")");
        let rows: Vec<(String, String)> = qb.build_query_as().fetch_all(&mut *conn).await?;
        out.extend(rows);
    }
    Ok(out)
}

/// Inserts measurements (all new: the caller checked with [`existing_hashes`] in the same transaction).
pub async fn insert_many(
    conn: &mut SqliteConnection,
    items: &[&NewMeasurement],
    created_at: &str,
) -> Result<(), StoreError> {
    for chunk in items.chunks(INSERT_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "INSERT INTO measurements (measurement_id, section_id, weld_id, measured_at, position_km, \
             rail_side, sample_interval_mm, x0_mm, samples, heights_mm, content_sha256, \
             max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, created_at) ",
        );
        qb.push_values(chunk, |mut b, m| {
            b.push_bind(m.measurement_id.clone())
                .push_bind(m.section_id.clone())
                .push_bind(m.weld_id.clone())
                .push_bind(m.measured_at.clone())
                .push_bind(m.position_km)
                .push_bind(m.rail_side.clone())
                .push_bind(m.sample_interval_mm)
                .push_bind(m.x0_mm)
                .push_bind(m.heights_mm.len() as i64)
                .push_bind(encode_heights(&m.heights_mm))
                .push_bind(m.content_sha256.clone())
                .push_bind(m.max_abs_inclination_mrad)
                .push_bind(m.max_abs_inclination_25mm_mrad)
                .push_bind(created_at.to_string());
        });
        qb.build().execute(&mut *conn).await?;
    }
    // The welds they measured get their current measurement (a newer one replaces it, an
    // older one only counts), in the upload's transaction.
    let keys: Vec<(&str, &str)> = items
        .iter()
        .map(|m| (m.section_id.as_str(), m.weld_id.as_str()))
        .collect();
    super::welds::refresh_keys(conn, &keys).await?;
    Ok(())
}

/// Metadata of one measurement.
pub async fn get_meta<'e, E: sqlx::Executor<'e, Database = Sqlite>>(
    db: E,
    measurement_id: &str,
) -> Result<Option<MeasurementMeta>, StoreError> {
    Ok(sqlx::query_as(&format!(
        "SELECT {META_COLUMNS} FROM measurements WHERE measurement_id = ?"
    ))
    .bind(measurement_id)
    .fetch_optional(db)
    .await?)
}

/// A measurement's profile and its section's parameters: everything a computation needs.
#[derive(Debug, Clone)]
pub struct ComputeInput {
    /// The measurement.
    pub measurement_id: String,
    /// Its section.
    pub section_id: String,
    /// Position of the first sample (mm).
    pub x0_mm: f64,
    /// Sample spacing (mm).
    pub sample_interval_mm: f64,
    /// Heights (mm).
    pub heights_mm: Vec<f64>,
    /// The section's line speed (km/h).
    pub line_speed_kmh: f64,
    /// The section's model parameters.
    pub params: ModelParams,
}

#[derive(sqlx::FromRow)]
struct ComputeRow {
    measurement_id: String,
    section_id: String,
    x0_mm: f64,
    sample_interval_mm: f64,
    heights_mm: Vec<u8>,
    line_speed_kmh: f64,
    vehicle: String,
    track: String,
}

impl TryFrom<ComputeRow> for ComputeInput {
    type Error = StoreError;
    fn try_from(r: ComputeRow) -> Result<Self, StoreError> {
        let vehicle: VehicleParams = serde_json::from_str(&r.vehicle)
            .map_err(|e| StoreError::Corrupt(format!("section {} vehicle: {e}", r.section_id)))?;
        let track: TrackParams = serde_json::from_str(&r.track)
            .map_err(|e| StoreError::Corrupt(format!("section {} track: {e}", r.section_id)))?;
        Ok(ComputeInput {
            heights_mm: decode_heights(&r.heights_mm)?,
            measurement_id: r.measurement_id,
            section_id: r.section_id,
            x0_mm: r.x0_mm,
            sample_interval_mm: r.sample_interval_mm,
            line_speed_kmh: r.line_speed_kmh,
            params: ModelParams { vehicle, track },
        })
    }
}

/// Profiles and section parameters of the given measurements (those that exist).
pub async fn load_for_compute(
    pool: &SqlitePool,
    ids: &[String],
) -> Result<Vec<Result<ComputeInput, (String, StoreError)>>, StoreError> {
    let mut out = Vec::with_capacity(ids.len());
    for chunk in ids.chunks(IN_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "SELECT m.measurement_id, m.section_id, m.x0_mm, m.sample_interval_mm, m.heights_mm, \
             s.line_speed_kmh, s.vehicle, s.track \
             FROM measurements m JOIN sections s ON s.section_id = m.section_id \
             WHERE m.measurement_id IN (",
        );
        let mut sep = qb.separated(", ");
        for id in chunk {
            sep.push_bind(id.as_str());
        }
        qb.push(")");
        let rows: Vec<ComputeRow> = qb.build_query_as().fetch_all(pool).await?;
        for r in rows {
            let id = r.measurement_id.clone();
            out.push(ComputeInput::try_from(r).map_err(|e| (id, e)));
        }
    }
    Ok(out)
}

/// One measurement's profile and section parameters.
pub async fn load_one_for_compute(
    pool: &SqlitePool,
    measurement_id: &str,
) -> Result<Option<ComputeInput>, StoreError> {
    let row: Option<ComputeRow> = sqlx::query_as(
        "SELECT m.measurement_id, m.section_id, m.x0_mm, m.sample_interval_mm, m.heights_mm, \
         s.line_speed_kmh, s.vehicle, s.track \
         FROM measurements m JOIN sections s ON s.section_id = m.section_id \
         WHERE m.measurement_id = ?",
    )
    .bind(measurement_id)
    .fetch_optional(pool)
    .await?;
    row.map(ComputeInput::try_from).transpose()
}

/// Ids of every measurement of a section.
pub async fn ids_of_section(
    conn: &mut SqliteConnection,
    section_id: &str,
) -> Result<Vec<String>, StoreError> {
    let rows: Vec<(String,)> = sqlx::query_as(
        "SELECT measurement_id FROM measurements WHERE section_id = ? ORDER BY rowid",
    )
    .bind(section_id)
    .fetch_all(&mut *conn)
    .await?;
    Ok(rows.into_iter().map(|(id,)| id).collect())
}
