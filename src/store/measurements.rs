//! Measurements: immutable trolley records, idempotent by the client's `measurement_id`.

use super::db::{on, push_in, Db, Ex};
use super::{decode_heights, encode_heights, StoreError};
use crate::geometry::{check_quality, Profile, QualityWarning};
use crate::model::{ContactChoice, ModelParams, TrackParams, VehicleParams};
use serde::Serialize;
use sqlx::QueryBuilder;
use std::collections::HashMap;

/// SQLite's default limit on bound variables is 32766 (PostgreSQL's 65535); stay well below it.
const IN_CHUNK: usize = 500;
/// Rows per multi-row INSERT (15 columns each).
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
    /// Data-quality warnings of the profile as uploaded (empty when clean).
    pub warnings: Vec<QualityWarning>,
}

/// The stored data-quality warnings of a measurement (the `warnings` JSON column of
/// migration 0006), serialised as the list itself. A column value of NULL ("not checked")
/// reads as `None` of an `Option<WarningList>`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(transparent)]
pub struct WarningList(pub Vec<QualityWarning>);

impl std::ops::Deref for WarningList {
    type Target = [QualityWarning];
    fn deref(&self) -> &[QualityWarning] {
        &self.0
    }
}

super::contact::text_column!(WarningList, |text: &str| serde_json::from_str(text)
    .map(WarningList));

/// The stored form of a measurement's warnings: their JSON text.
fn warnings_json(warnings: &[QualityWarning]) -> Result<String, StoreError> {
    serde_json::to_string(warnings)
        .map_err(|e| StoreError::Corrupt(format!("warnings not serialisable: {e}")))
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
    /// Data-quality warnings (empty when clean); `None` only for a measurement stored before
    /// migration 0006 that the start-up check has not reached ("not checked").
    pub warnings: Option<WarningList>,
    /// Fingerprint of the model the current results were computed with (migration 0005);
    /// null while not computed, or for results older than fingerprints.
    pub model_fingerprint: Option<String>,
    /// The current results were computed by another model than the section's current one
    /// and are being recomputed (see `store::staleness`).
    pub stale: bool,
}

const META_COLUMNS: &str =
    "measurement_id, section_id, weld_id, measured_at, position_km, rail_side, \
    sample_interval_mm, x0_mm, samples, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, \
    line_speed_kmh, line_speed_qi, computed_at, created_at, warnings, model_fingerprint, \
    (computed_at IS NOT NULL AND EXISTS (SELECT 1 FROM sections s \
      WHERE s.section_id = measurements.section_id AND s.model_fingerprint IS NOT NULL \
        AND s.model_fingerprint IS DISTINCT FROM measurements.model_fingerprint)) AS stale";

/// Stored content hashes of those of `ids` that exist.
pub async fn existing_hashes(
    ex: impl Into<Ex<'_>>,
    ids: &[&str],
) -> Result<HashMap<String, String>, StoreError> {
    let mut out = HashMap::new();
    on!(ex, c => {
        for chunk in ids.chunks(IN_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "SELECT measurement_id, content_sha256 FROM measurements WHERE ",
            );
            push_in(&mut qb, "measurement_id", chunk.iter().copied());
            let rows: Vec<(String, String)> = qb.build_query_as().fetch_all(&mut *c).await?;
            out.extend(rows);
        }
    });
    Ok(out)
}

/// Inserts measurements (all new: the caller checked with [`existing_hashes`] in the same transaction).
pub async fn insert_many(
    ex: impl Into<Ex<'_>>,
    items: &[&NewMeasurement],
    created_at: &str,
) -> Result<(), StoreError> {
    let warnings = items
        .iter()
        .map(|m| warnings_json(&m.warnings))
        .collect::<Result<Vec<_>, _>>()?;
    // The welds they measured get their current measurement (a newer one replaces it, an
    // older one only counts), in the upload's transaction.
    let keys: Vec<(&str, &str)> = items
        .iter()
        .map(|m| (m.section_id.as_str(), m.weld_id.as_str()))
        .collect();
    on!(ex, c => {
        for (chunk, warnings) in items.chunks(INSERT_CHUNK).zip(warnings.chunks(INSERT_CHUNK)) {
            let mut qb = QueryBuilder::<Backend>::new(
                "INSERT INTO measurements (measurement_id, section_id, weld_id, measured_at, \
                 position_km, rail_side, sample_interval_mm, x0_mm, samples, heights_mm, \
                 content_sha256, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, \
                 created_at, warnings) ",
            );
            qb.push_values(chunk.iter().zip(warnings), |mut b, (m, w)| {
                b.push_bind(m.measurement_id.as_str())
                    .push_bind(m.section_id.as_str())
                    .push_bind(m.weld_id.as_str())
                    .push_bind(m.measured_at.as_str())
                    .push_bind(m.position_km)
                    .push_bind(m.rail_side.as_deref())
                    .push_bind(m.sample_interval_mm)
                    .push_bind(m.x0_mm)
                    .push_bind(m.heights_mm.len() as i64)
                    .push_bind(encode_heights(&m.heights_mm))
                    .push_bind(m.content_sha256.as_str())
                    .push_bind(m.max_abs_inclination_mrad)
                    .push_bind(m.max_abs_inclination_25mm_mrad)
                    .push_bind(created_at)
                    .push_bind(w.as_str());
            });
            qb.build().execute(&mut *c).await?;
        }
        super::welds::refresh_keys(&mut *c, &keys).await?;
    });
    Ok(())
}

/// Metadata of one measurement.
pub async fn get_meta(
    ex: impl Into<Ex<'_>>,
    measurement_id: &str,
) -> Result<Option<MeasurementMeta>, StoreError> {
    Ok(on!(ex, c => sqlx::query_as(&format!(
        "SELECT {META_COLUMNS} FROM measurements WHERE measurement_id = $1"
    ))
    .bind(measurement_id)
    .fetch_optional(&mut *c)
    .await?))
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
    /// The section's contact law; `None` = the service's default.
    pub contact_model: Option<ContactChoice>,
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
    contact_model: Option<ContactChoice>,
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
            contact_model: r.contact_model,
        })
    }
}

/// Profiles and section parameters of the given measurements (those that exist).
pub async fn load_for_compute(
    ex: impl Into<Ex<'_>>,
    ids: &[String],
) -> Result<Vec<Result<ComputeInput, (String, StoreError)>>, StoreError> {
    let mut out = Vec::with_capacity(ids.len());
    on!(ex, c => {
        for chunk in ids.chunks(IN_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "SELECT m.measurement_id, m.section_id, m.x0_mm, m.sample_interval_mm, \
                 m.heights_mm, s.line_speed_kmh, s.vehicle, s.track, s.contact_model \
                 FROM measurements m JOIN sections s ON s.section_id = m.section_id \
                 WHERE ",
            );
            push_in(&mut qb, "m.measurement_id", chunk.iter().map(String::as_str));
            let rows: Vec<ComputeRow> = qb.build_query_as().fetch_all(&mut *c).await?;
            for r in rows {
                let id = r.measurement_id.clone();
                out.push(ComputeInput::try_from(r).map_err(|e| (id, e)));
            }
        }
    });
    Ok(out)
}

/// One measurement's profile and section parameters.
pub async fn load_one_for_compute(
    ex: impl Into<Ex<'_>>,
    measurement_id: &str,
) -> Result<Option<ComputeInput>, StoreError> {
    let row: Option<ComputeRow> = on!(ex, c => sqlx::query_as(
        "SELECT m.measurement_id, m.section_id, m.x0_mm, m.sample_interval_mm, m.heights_mm, \
         s.line_speed_kmh, s.vehicle, s.track, s.contact_model \
         FROM measurements m JOIN sections s ON s.section_id = m.section_id \
         WHERE m.measurement_id = $1",
    )
    .bind(measurement_id)
    .fetch_optional(&mut *c)
    .await?);
    row.map(ComputeInput::try_from).transpose()
}

/// Ids of every measurement of a section.
pub async fn ids_of_section(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
) -> Result<Vec<String>, StoreError> {
    let rows: Vec<(String,)> = on!(ex, c => sqlx::query_as(
        "SELECT measurement_id FROM measurements WHERE section_id = $1 ORDER BY rowid",
    )
    .bind(section_id)
    .fetch_all(&mut *c)
    .await?);
    Ok(rows.into_iter().map(|(id,)| id).collect())
}

/// Measurements per transaction of [`backfill_warnings`].
const BACKFILL_CHUNK: usize = 500;

#[derive(sqlx::FromRow)]
struct UncheckedRow {
    measurement_id: String,
    section_id: String,
    weld_id: String,
    x0_mm: f64,
    sample_interval_mm: f64,
    heights_mm: Vec<u8>,
}

/// One-time step at start-up: checks the data quality of every measurement stored before
/// migration 0006 (warnings NULL) from its stored heights, and refreshes its weld's row.
/// Returns how many were checked. Cheap when there is nothing to do (an empty partial
/// index). A row whose heights cannot be decoded stays "not checked" (logged), never
/// stops the start-up.
pub async fn backfill_warnings(db: &Db) -> Result<usize, StoreError> {
    let mut after = String::new();
    let mut checked = 0;
    loop {
        let rows: Vec<UncheckedRow> = on!(db, c => {
            // The SQLite plan names the partial index; PostgreSQL has no index hints.
            let hint = if PG { "" } else { " INDEXED BY measurements_unchecked" };
            sqlx::query_as(&format!(
                "SELECT measurement_id, section_id, weld_id, x0_mm, sample_interval_mm, heights_mm \
                 FROM measurements{hint} \
                 WHERE warnings IS NULL AND measurement_id > $1 ORDER BY measurement_id LIMIT $2"
            ))
            .bind(&after)
            .bind(BACKFILL_CHUNK as i64)
            .fetch_all(&mut *c)
            .await?
        });
        let Some(last) = rows.last() else {
            return Ok(checked);
        };
        after = last.measurement_id.clone();
        let mut updates: Vec<(&str, String)> = Vec::with_capacity(rows.len());
        let mut keys: Vec<(&str, &str)> = Vec::with_capacity(rows.len());
        for r in &rows {
            let z_mm = match decode_heights(&r.heights_mm) {
                Ok(z) => z,
                Err(e) => {
                    tracing::warn!(measurement_id = %r.measurement_id, "not checked: {e}");
                    continue;
                }
            };
            // The stored profile as it was validated at ingest: uniform from x0; how irregular
            // the uploaded x positions were was not kept (so no spacing warning for these).
            let profile = Profile {
                x0_mm: r.x0_mm,
                dx_mm: r.sample_interval_mm,
                z_mm,
                spacing: None,
            };
            updates.push((&r.measurement_id, warnings_json(&check_quality(&profile))?));
            keys.push((&r.section_id, &r.weld_id));
        }
        let mut tx = super::begin_write(db).await?;
        on!(&mut tx, c => {
            for (id, w) in &updates {
                sqlx::query("UPDATE measurements SET warnings = $1 WHERE measurement_id = $2")
                    .bind(w)
                    .bind(*id)
                    .execute(&mut *c)
                    .await?;
            }
            super::welds::refresh_keys(&mut *c, &keys).await?;
        });
        tx.commit().await?;
        checked += updates.len();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WarningCode;
    use sqlx::SqlitePool;

    #[tokio::test]
    async fn warnings_read_back_as_stored_and_null_as_not_checked() {
        let pool = SqlitePool::connect("sqlite::memory:").await.unwrap();
        let list = vec![QualityWarning {
            code: WarningCode::Spike,
            position_mm: 212.5,
            detail: "0.3 mm \"off\" its neighbours".into(),
        }];
        let text = warnings_json(&list).unwrap();
        let (back,): (Option<WarningList>,) = sqlx::query_as("SELECT ?")
            .bind(&text)
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(back.as_deref(), Some(list.as_slice()));
        assert_eq!(
            serde_json::to_string(&back).unwrap(),
            text,
            "served as stored"
        );
        let (none,): (Option<WarningList>,) = sqlx::query_as("SELECT NULL")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(none, None);
        // A hand-edited column is an error, not an empty list.
        let bad: Result<(Option<WarningList>,), _> = sqlx::query_as("SELECT '[{\"code\":1}]'")
            .fetch_one(&pool)
            .await;
        assert!(bad.is_err());
    }
}
