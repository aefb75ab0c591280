//! Results that know their model: every stored result carries the fingerprint of the model
//! that computed it ([`crate::analysis::model_fingerprint`]: engine version, the section's
//! parameters and contact law, the service's smoothing and QI table), every section the
//! fingerprint its results should have under the running binary. Where the two differ the results are
//! *stale*: the API and the dashboard say so, and they are recomputed in the background.
//!
//! The section's fingerprint is written when the section is created or its parameters or
//! contact law change ([`super::sections`]), and for every section at start-up
//! ([`requeue_stale`], run by [`super::AppState::new`]), because the running binary's model may
//! differ from the one that wrote the database (a new `MODEL_VERSION`, another
//! `--smoothing-points`, `--qi-limits` or `--contact`). Statistics include stale results and count them (`stale_measurements`).

use super::{AppError, AppState};
use crate::analysis::model_fingerprint;
use crate::model::{ContactChoice, ModelParams};
use crate::store::queue::{self, JobKind};
use crate::store::{begin_write, sections, staleness, StoreError};
use std::time::{Duration, Instant};

/// The fingerprint the results of a section with `params` and contact choice `contact`
/// (`None` = the service's default) have when this service computes them: the workers'
/// effective configuration for it ([`crate::jobs::Compute::config_for`], what they write).
pub fn expected_fingerprint(
    state: &AppState,
    params: &ModelParams,
    contact: Option<ContactChoice>,
) -> String {
    model_fingerprint(params, &state.compute.config_for(contact))
}

/// One recomputation queued by [`requeue_stale`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequeuedJob {
    /// The section.
    pub section_id: String,
    /// The recompute job (as a parameter change queues it).
    pub job_id: String,
    /// Stale measurements it recomputes.
    pub measurements: usize,
}

/// What the start-up step did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StaleRequeue {
    /// Sections whose expected fingerprint changed (another model than the last start-up).
    pub sections_changed: usize,
    /// One job per section with stale measurements not already queued.
    pub jobs: Vec<RequeuedJob>,
    /// Time of the stale scan alone (one SQL statement over the index of fingerprints).
    pub scan: Duration,
}

impl StaleRequeue {
    /// Measurements queued for recomputation, over every job.
    pub fn queued(&self) -> usize {
        self.jobs.iter().map(|j| j.measurements).sum()
    }
}

/// At start-up: writes every section's expected fingerprint under this binary's model, then
/// queues one recompute job per section for its stale measurements, through the same queue
/// and the same kind of job as a parameter change. All in one write transaction.
/// Idempotent: a measurement that a queued or running task will compute (with the current
/// model: workers read the parameters and settings when they compute) is not queued again,
/// so a second start-up queues nothing.
pub async fn requeue_stale(state: &AppState) -> Result<StaleRequeue, StoreError> {
    let mut tx = begin_write(&state.db).await?;
    let mut out = StaleRequeue::default();
    for (section_id, stored) in staleness::section_fingerprints(&mut tx).await? {
        let section = match sections::get(&mut tx, &section_id).await {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            // A section whose parameters cannot be read keeps its fingerprint: its
            // computations fail with that error, the start-up does not.
            Err(StoreError::Corrupt(e)) => {
                tracing::error!(section_id, error = %e, "section not checked for stale results");
                continue;
            }
            Err(e) => return Err(e),
        };
        let expected = expected_fingerprint(state, &section.params(), section.contact_model);
        if stored.as_deref() != Some(expected.as_str())
            && staleness::set_section_fingerprint(&mut tx, &section_id, &expected).await?
        {
            out.sections_changed += 1;
        }
    }
    let started = Instant::now();
    let stale = staleness::stale_unqueued(&mut tx).await?;
    out.scan = started.elapsed();
    for (section_id, ids) in &stale {
        let refs: Vec<&str> = ids.iter().map(String::as_str).collect();
        let job_id = queue::create_job(&mut tx, JobKind::Recompute, section_id, &refs).await?;
        out.jobs.push(RequeuedJob {
            section_id: section_id.clone(),
            job_id,
            measurements: ids.len(),
        });
    }
    tx.commit().await?;
    if !out.jobs.is_empty() {
        state.queue_notify.notify_waiters();
        tracing::warn!(
            sections_changed = out.sections_changed,
            measurements = out.queued(),
            jobs = out.jobs.len(),
            scan_ms = out.scan.as_secs_f64() * 1e3,
            "results computed by another model are queued for recomputation"
        );
    } else {
        tracing::info!(
            sections_changed = out.sections_changed,
            scan_ms = out.scan.as_secs_f64() * 1e3,
            "no stale results to recompute"
        );
    }
    Ok(out)
}

/// Measurements with stale results (every one, not only the latest of each weld), in one
/// section or in the whole database.
pub async fn stale_measurements(
    state: &AppState,
    section_id: Option<&str>,
) -> Result<i64, AppError> {
    Ok(staleness::count_stale(&state.db, section_id).await?)
}

/// The note pages and logs show while results are stale, or `None` when none is.
pub fn stale_note(n: i64) -> Option<String> {
    match n {
        n if n <= 0 => None,
        1 => Some("1 result was computed by an older model and is being recomputed.".into()),
        n => Some(format!(
            "{n} results were computed by an older model and are being recomputed."
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_note_counts_and_is_absent_when_nothing_is_stale() {
        assert_eq!(stale_note(0), None);
        assert_eq!(
            stale_note(1).as_deref(),
            Some("1 result was computed by an older model and is being recomputed.")
        );
        assert_eq!(
            stale_note(12).as_deref(),
            Some("12 results were computed by an older model and are being recomputed.")
        );
    }
}
