//! The history use case: the time histories of one overpass of a measured weld (force,
//! wheel, rail, excitation) with its raw and smoothed geometry — what the API's history
//! endpoint serialises and the dashboard's weld page plots.

use super::validate::check_range;
use super::{clip, AppError, AppState};
use crate::analysis::{History, MAX_SPEED_KMH, MIN_SPEED_KMH};
use crate::geometry::{self, Profile, Smoothed};
use crate::model::Direction;
use crate::store::measurements;

/// Points of a history when the request names none.
pub const DEFAULT_HISTORY_POINTS: usize = 1000;

/// Most points of one history.
pub const MAX_HISTORY_POINTS: usize = 20_000;

/// Most `points × samples` of one history: the default 1 000 points of the longest
/// accepted profile (5 m at 0.5 mm, 10 001 samples). The superposition costs one kernel
/// evaluation per point and earlier sample, about 7 ns each on the 2-core reference
/// machine, so this caps a history at ≈ 75 ms of one core; before the cap, 20 000 points of
/// that profile took 1.5–2.3 s, and a dozen such requests starved uploads' computations.
pub const MAX_HISTORY_WORK: usize = 10_001_000;

/// One overpass of a measured weld (`history.contact_model` says which contact law made it).
#[derive(Debug, Clone)]
pub struct WeldHistory {
    /// The measurement.
    pub measurement_id: String,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// Running direction.
    pub direction: Direction,
    /// The time histories.
    pub history: History,
    /// The measured (raw) profile.
    pub profile: Profile,
    /// The smoothed signal the engine ran on, with its own positions: it exists only where the
    /// whole running-average window lies inside `profile`, so it is shorter.
    pub smoothed: Smoothed,
}

/// The history of `measurement_id` at `speed_kmh` in `direction` with `points` instants,
/// computed on the read pool (never in the way of uploads' computations).
pub async fn history(
    state: &AppState,
    measurement_id: &str,
    speed_kmh: f64,
    direction: Direction,
    points: usize,
) -> Result<WeldHistory, AppError> {
    check_range(speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH)
        .map_err(|e| AppError::invalid_field("speed_kmh", e))?;
    if !(2..=MAX_HISTORY_POINTS).contains(&points) {
        return Err(AppError::invalid_field(
            "points",
            format!("{points} is outside 2–{MAX_HISTORY_POINTS}"),
        ));
    }
    let input = measurements::load_one_for_compute(&state.db, measurement_id)
        .await?
        .ok_or_else(|| {
            AppError::not_found(format!(
                "measurement '{}' does not exist",
                clip(measurement_id)
            ))
        })?;
    let samples = input.heights_mm.len().max(1);
    if points.saturating_mul(samples) > MAX_HISTORY_WORK {
        return Err(AppError::invalid_field(
            "points",
            format!(
                "{points} points × {samples} samples is over the limit of {MAX_HISTORY_WORK} \
                 (the cost of a history grows with both); ask for at most {} points for this measurement",
                (MAX_HISTORY_WORK / samples).max(2)
            ),
        ));
    }
    state
        .compute
        .run_read(move |c| {
            let profile = Profile {
                x0_mm: input.x0_mm,
                dx_mm: input.sample_interval_mm,
                z_mm: input.heights_mm,
                spacing: None,
            };
            let engine = c.engine(&input.params).map_err(|e| e.to_string())?;
            // The section's contact law, as its stored results were computed with.
            let config = c.config_for(input.contact_model);
            let history = engine
                .history(&profile, &config, speed_kmh, direction, points)
                .map_err(|e| e.to_string())?;
            let smoothed = geometry::smoothed(&profile, c.config.smoothing_points)
                .map_err(|e| e.to_string())?;
            Ok::<_, String>(WeldHistory {
                measurement_id: input.measurement_id,
                speed_kmh,
                direction,
                history,
                profile,
                smoothed,
            })
        })
        .await
        .map_err(|e| AppError::internal(e.to_string()))?
        .map_err(|e| AppError::unprocessable(format!("history: {e}"), vec![]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_history_fits_the_cap_for_every_accepted_profile() {
        let longest = (geometry::MAX_LENGTH_MM / geometry::MIN_INTERVAL_MM) as usize + 1;
        assert_eq!(DEFAULT_HISTORY_POINTS * longest, MAX_HISTORY_WORK);
    }
}
