//! `GET /api/v1/sections/{section_id}/track-model`: the section's track model as the paper's
//! Section 7 characterises it — the numbers of the dashboard's track-model page.

use super::{AppError, AppState, RequireRead};
use crate::analysis::studies::RampRow;
use crate::app::studies::{self, SpectrumCurve, TrackModel, RAMP_INCLINATION_MRAD};
use crate::http::ApiPath;
use crate::model::{TrackParams, VehicleParams};
use axum::extract::State;
use axum::Json;
use serde::Serialize;

/// The answer: parameters, P1/P2 of the 2 mrad ramps and the three spectra.
#[derive(Debug, Serialize)]
pub struct TrackModelAnswer {
    /// The section.
    pub section_id: String,
    /// Its line speed, km/h (among the ramps' speeds).
    pub line_speed_kmh: f64,
    /// Rail preset.
    pub rail: String,
    /// Vehicle parameters (SI).
    pub vehicle: VehicleParams,
    /// Track parameters (SI).
    pub track: TrackParams,
    /// k_H in use, N/m.
    pub hertz_stiffness_n_per_m: f64,
    /// The wheel-on-track resonance (Fig. 3's low peak), Hz; null if none.
    pub resonance_hz: Option<f64>,
    /// Inclination of the studied ramps, mrad.
    pub ramp_inclination_mrad: f64,
    /// P1/P2 of the 25 mm and 400 mm ramps at 20–300 km/h and the line speed.
    pub ramps: Vec<RampRow>,
    /// Fig. 3: the section's support, ×1.5 and ×0.5.
    pub spectra: Vec<SpectrumCurve>,
}

impl From<TrackModel> for TrackModelAnswer {
    fn from(m: TrackModel) -> Self {
        Self {
            section_id: m.section.section_id,
            line_speed_kmh: m.section.line_speed_kmh,
            rail: m.section.rail,
            vehicle: m.params.vehicle,
            track: m.params.track,
            hertz_stiffness_n_per_m: m.hertz_stiffness_n_per_m,
            resonance_hz: m.resonance_hz,
            ramp_inclination_mrad: RAMP_INCLINATION_MRAD,
            ramps: m.ramps,
            spectra: m.spectra,
        }
    }
}

/// The section's track model (read).
pub async fn track_model(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
) -> Result<Json<TrackModelAnswer>, AppError> {
    Ok(Json(
        studies::track_model(&state, &section_id).await?.into(),
    ))
}
