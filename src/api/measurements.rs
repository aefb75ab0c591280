//! Measurements over HTTP: upload (JSON, long CSV, RAILPROF ASCII; the ingest use case is
//! [`crate::app::ingest`]), read with results, and time histories for plotting
//! ([`crate::app::history`]).

use super::validate::clip;
use super::{ApiPath, ApiQuery, AppError, AppState, RequireIngest, RequireRead};
use crate::analysis::SpeedResult;
use crate::app::ingest::{self, IngestAccepted, UploadFormat, UploadMeta};
use crate::model::{ContactModel, Direction};
use crate::stats::Level;
use crate::store::measurements::{self, MeasurementMeta};
use crate::store::queue;
use crate::store::results::{self, parse_direction};
use crate::store::sections;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::Json;
use serde::{Deserialize, Serialize};

/// The media type of a request without parameters, lowercase.
fn media_type(headers: &HeaderMap) -> Option<String> {
    let v = headers.get(header::CONTENT_TYPE)?.to_str().ok()?;
    Some(v.split(';').next()?.trim().to_ascii_lowercase())
}

/// `POST /api/v1/sections/{section_id}/measurements`: one atomic batch.
pub async fn ingest(
    State(state): State<AppState>,
    _auth: RequireIngest,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(query): ApiQuery<UploadMeta>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<(StatusCode, HeaderMap, Json<IngestAccepted>), AppError> {
    let kind = media_type(&headers).unwrap_or_default();
    let format = match kind.as_str() {
        "application/json" => UploadFormat::Json,
        "text/csv" => UploadFormat::Csv,
        "text/plain" => UploadFormat::Railprof(query),
        _ => {
            return Err(AppError::unsupported_media_type(format!(
                "Content-Type '{}' is not accepted; use application/json, text/csv (long format) or text/plain (RAILPROF)",
                clip(&kind)
            )))
        }
    };
    let accepted = ingest::ingest(&state, &section_id, format, body?).await?;
    let mut headers = HeaderMap::new();
    if let Ok(v) = HeaderValue::from_str(&format!("/api/v1/jobs/{}", accepted.job_id)) {
        headers.insert(header::LOCATION, v);
    }
    Ok((StatusCode::ACCEPTED, headers, Json(accepted)))
}

/// A measurement with its results (or its computation state).
#[derive(Debug, Serialize)]
pub struct MeasurementOut {
    #[serde(flatten)]
    meta: MeasurementMeta,
    /// `computed`, `queued`, `running` or `failed` (state of the latest computation).
    status: String,
    /// Job of the latest computation.
    job_id: Option<String>,
    /// Error of the latest computation attempt, if any.
    error: Option<String>,
    /// Results per speed and direction (empty until computed).
    results: Vec<SpeedResult>,
    /// The weld's intervention level by this measurement at the line speed (the section's
    /// levels); null until computed.
    level: Option<Level>,
}

/// `GET /api/v1/measurements/{measurement_id}`.
pub async fn get_one(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(measurement_id): ApiPath<String>,
) -> Result<Json<MeasurementOut>, AppError> {
    // One read transaction: the metadata, the task state and the results of one snapshot
    // (never "queued" next to results a worker committed in between).
    let mut tx = state.db.begin().await?;
    let meta = measurements::get_meta(&mut tx, &measurement_id)
        .await?
        .ok_or_else(|| {
            AppError::not_found(format!(
                "measurement '{}' does not exist",
                clip(&measurement_id)
            ))
        })?;
    let task = queue::latest_task(&mut tx, &measurement_id).await?;
    let results = results::for_measurement(&mut tx, &measurement_id).await?;
    let section = sections::get(&mut tx, &meta.section_id).await?;
    tx.commit().await?;
    let level = section.and_then(|section| {
        let daf = results
            .iter()
            .filter(|r| Some(r.speed_kmh) == meta.line_speed_kmh)
            .map(|r| r.daf)
            .reduce(f64::max);
        state.levels_of(&section).level_of(meta.line_speed_qi, daf)
    });
    let (job_id, status, error) = match task {
        Some((job, s, err)) => {
            let status = if s == "done" {
                "computed".to_string()
            } else {
                s
            };
            (Some(job), status, err)
        }
        None if meta.computed_at.is_some() => (None, "computed".to_string(), None),
        None => (None, "queued".to_string(), None),
    };
    Ok(Json(MeasurementOut {
        meta,
        status,
        job_id,
        error,
        results,
        level,
    }))
}

use crate::app::history::DEFAULT_HISTORY_POINTS;

/// Query of the history endpoint.
#[derive(Debug, Deserialize)]
// A misspelt filter or parameter must not be silently ignored.
#[serde(deny_unknown_fields)]
pub struct HistoryQuery {
    speed_kmh: Option<f64>,
    direction: Option<String>,
    points: Option<usize>,
}

/// Raw and smoothed geometry of a measurement, for plotting.
#[derive(Debug, Serialize)]
pub struct GeometryOut {
    x_mm: Vec<f64>,
    raw_mm: Vec<f64>,
    /// Per sample of `x_mm`; null at the ends, where the running average's window does not fit.
    smoothed_mm: Vec<Option<f64>>,
}

/// Time histories of one overpass plus the geometry.
#[derive(Debug, Serialize)]
pub struct HistoryOut {
    measurement_id: String,
    speed_kmh: f64,
    direction: Direction,
    /// The contact law of these histories (the section's, as for its stored results).
    contact_model: ContactModel,
    t_ms: Vec<f64>,
    force_kn: Vec<f64>,
    wheel_mm: Vec<f64>,
    rail_mm: Vec<f64>,
    excitation_mm: Vec<f64>,
    geometry: GeometryOut,
}

/// `GET /api/v1/measurements/{measurement_id}/history?speed_kmh=&direction=&points=`.
pub async fn history(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(measurement_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<HistoryQuery>,
) -> Result<Json<HistoryOut>, AppError> {
    let speed_kmh = q
        .speed_kmh
        .ok_or_else(|| AppError::invalid_field("speed_kmh", "required"))?;
    let direction = match q.direction.as_deref() {
        None => Direction::Forward,
        Some(d) => parse_direction(d).ok_or_else(|| {
            AppError::invalid_field(
                "direction",
                format!("'{}' is not 'forward' or 'reverse'", clip(d)),
            )
        })?,
    };
    let points = q.points.unwrap_or(DEFAULT_HISTORY_POINTS);
    let h =
        crate::app::history::history(&state, &measurement_id, speed_kmh, direction, points).await?;
    let x_mm = (0..h.profile.len()).map(|i| h.profile.x_mm(i)).collect();
    let smoothed_mm = h.smoothed.per_sample(h.profile.len());
    let out = HistoryOut {
        measurement_id: h.measurement_id,
        speed_kmh,
        direction,
        contact_model: h.history.contact_model,
        t_ms: h.history.t_ms,
        force_kn: h.history.force_kn,
        wheel_mm: h.history.wheel_mm,
        rail_mm: h.history.rail_mm,
        excitation_mm: h.history.excitation_mm,
        geometry: GeometryOut {
            x_mm,
            raw_mm: h.profile.z_mm,
            smoothed_mm,
        },
    };
    Ok(Json(out))
}
