//! The ingest use case: one upload (JSON batch, long CSV or RAILPROF ASCII) parsed,
//! validated (every failing item named), de-duplicated against itself and the store, and
//! stored atomically with the job that computes it — all or nothing.

mod parse;

use super::{AppError, AppState};
use crate::store::measurements::{self, NewMeasurement};
use crate::store::queue::{self, JobKind};
use crate::store::{begin_write, now_text, sections};
use bytes::Bytes;
use parse::{Origin, Parsed};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Metadata of a RAILPROF (`text/plain`) upload's one measurement (the API takes it from the
/// query string).
#[derive(Debug, Clone, Deserialize, Default)]
// A misspelt filter or parameter must not be silently ignored.
#[serde(deny_unknown_fields)]
pub struct UploadMeta {
    /// Measurement id.
    pub measurement_id: Option<String>,
    /// Weld id.
    pub weld_id: Option<String>,
    /// When it was measured (RFC 3339).
    pub measured_at: Option<String>,
    /// Position along the line (km).
    pub position_km: Option<f64>,
    /// Rail side.
    pub rail_side: Option<String>,
}

/// Answer to an accepted upload.
#[derive(Debug, Serialize)]
pub struct IngestAccepted {
    /// The job computing the new measurements.
    pub job_id: String,
    /// The section.
    pub section_id: String,
    /// Every id of the batch, in order (new and already stored alike).
    pub accepted_ids: Vec<String>,
    /// Measurements newly stored and queued for computation.
    pub created: usize,
    /// Ids already stored with identical content (a retry): nothing changed for them.
    pub duplicate_ids: Vec<String>,
}

/// The format of an upload.
#[derive(Debug, Clone)]
pub enum UploadFormat {
    /// `{"measurements": [...]}`.
    Json,
    /// Long-format CSV (one row per sample).
    Csv,
    /// One RAILPROF ASCII profile with its metadata.
    Railprof(UploadMeta),
}

/// Ingests one upload into `section_id`: parsed on a blocking thread (a bounded number at
/// once), then stored with its job in one transaction.
pub async fn ingest(
    state: &AppState,
    section_id: &str,
    format: UploadFormat,
    body: Bytes,
) -> Result<IngestAccepted, AppError> {
    if sections::get(&state.db, section_id).await?.is_none() {
        return Err(AppError::not_found(format!(
            "section '{}' does not exist",
            super::clip(section_id)
        )));
    }
    let max = state.config.max_batch_measurements;
    let smoothing = state.config.analysis.smoothing_points;
    let sid = section_id.to_string();
    // Parsing a large batch is CPU work: keep it off the async threads, a bounded number at once.
    let permit = state
        .parse_permits
        .clone()
        .acquire_owned()
        .await
        .map_err(|_| AppError::Unavailable("the service is shutting down".into()))?;
    let parsed = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        match format {
            UploadFormat::Json => parse::parse_json_batch(&sid, &body, max, smoothing),
            other => {
                let text = std::str::from_utf8(&body).map_err(|e| {
                    AppError::bad_request(format!("the body is not UTF-8 text: {e}"))
                })?;
                match other {
                    UploadFormat::Railprof(meta) => {
                        parse::parse_railprof_upload(&sid, text, meta, smoothing)
                    }
                    _ => parse::parse_csv_batch(&sid, text, max, smoothing),
                }
            }
        }
    })
    .await
    .map_err(|e| AppError::internal(format!("parser task: {e}")))??;
    store_batch(state, section_id, parsed).await
}

/// Stores a validated batch atomically with its job: all or nothing.
async fn store_batch(
    state: &AppState,
    section_id: &str,
    items: Parsed,
) -> Result<IngestAccepted, AppError> {
    // Repeats inside one batch: identical ones collapse, differing ones are an error.
    // Errors name the item's own index (or row) in the upload, not its place among the unique ones.
    let mut seen: HashMap<&str, (usize, &str)> = HashMap::new();
    let mut unique: Vec<(Origin, &NewMeasurement)> = Vec::with_capacity(items.len());
    let mut errors = Vec::new();
    for (i, (origin, m)) in items.iter().enumerate() {
        match seen.get(m.measurement_id.as_str()) {
            Some((_, h)) if *h == m.content_sha256 => {}
            Some((first, _)) => errors.push(origin.error(
                Some("measurement_id"),
                format!("repeats item {first} with other content"),
            )),
            None => {
                seen.insert(&m.measurement_id, (i, &m.content_sha256));
                unique.push((*origin, m));
            }
        }
    }
    if !errors.is_empty() {
        return Err(AppError::unprocessable(
            "measurement ids repeat within the batch with different content; nothing was stored",
            errors,
        ));
    }
    let ids: Vec<&str> = unique
        .iter()
        .map(|(_, m)| m.measurement_id.as_str())
        .collect();
    // PostgreSQL: another instance may store one of these ids between our look-up and our
    // insert (SQLite serialises writers, so it cannot). Its commit makes our insert fail with
    // a unique violation; the next attempt sees the row and answers as for any stored id.
    let mut attempt = 0;
    let (job_id, fresh, duplicate_ids) = loop {
        attempt += 1;
        match write_batch(state, section_id, &unique, &ids).await {
            Err(e) if attempt < 3 && unique_violation(&e) => continue,
            other => break other??,
        }
    };
    state.metrics.add_ingested(fresh.len() as u64);
    if !fresh.is_empty() {
        state.queue_notify.notify_waiters();
    }
    Ok(IngestAccepted {
        job_id,
        section_id: section_id.to_string(),
        accepted_ids: ids.iter().map(|s| s.to_string()).collect(),
        created: fresh.len(),
        duplicate_ids,
    })
}

/// The transaction of [`store_batch`]: looks up the stored ids, refuses conflicts, inserts the
/// new measurements and their job. Returns (job id, new measurements, ids already stored),
/// or the 409 of ids stored with other content.
async fn write_batch<'a>(
    state: &AppState,
    section_id: &str,
    unique: &[(Origin, &'a NewMeasurement)],
    ids: &[&str],
) -> Result<Result<Batch<'a>, AppError>, crate::store::StoreError> {
    let mut tx = begin_write(&state.db).await?;
    let existing = measurements::existing_hashes(&mut tx, ids).await?;
    let mut conflicts = Vec::new();
    let mut fresh: Vec<&NewMeasurement> = Vec::new();
    let mut duplicate_ids = Vec::new();
    for (origin, m) in unique.iter().copied() {
        match existing.get(&m.measurement_id) {
            Some(h) if *h == m.content_sha256 => duplicate_ids.push(m.measurement_id.clone()),
            Some(_) => conflicts.push(origin.error(
                Some("measurement_id"),
                format!(
                    "measurement '{}' is already stored with other content",
                    m.measurement_id
                ),
            )),
            None => fresh.push(m),
        }
    }
    if !conflicts.is_empty() {
        tx.rollback().await?;
        return Ok(Err(AppError::conflict(
            format!(
                "{} measurement id(s) already stored with other content; nothing was stored",
                conflicts.len()
            ),
            conflicts,
        )));
    }
    measurements::insert_many(&mut tx, &fresh, &now_text()).await?;
    let fresh_ids: Vec<&str> = fresh.iter().map(|m| m.measurement_id.as_str()).collect();
    let job_id = queue::create_job(&mut tx, JobKind::Ingest, section_id, &fresh_ids).await?;
    tx.commit().await?;
    Ok(Ok((job_id, fresh, duplicate_ids)))
}

/// What [`write_batch`] stored: (job id, new measurements, ids already stored).
type Batch<'a> = (String, Vec<&'a NewMeasurement>, Vec<String>);

/// True for a unique violation (SQLSTATE 23505 on PostgreSQL).
fn unique_violation(e: &crate::store::StoreError) -> bool {
    matches!(e, crate::store::StoreError::Db(sqlx::Error::Database(d)) if d.is_unique_violation())
}
