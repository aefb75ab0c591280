//! The study use cases of a section (the paper's Sections 7 and 8): its track model as the
//! paper characterises one — the parameters, the contact force per unit irregularity over
//! frequency (Fig. 3) and the P1/P2 forces of single ramps against speed (Figs. 5–6) — and
//! the comparison of its welds' inclinations on the 5 mm and 25 mm bases (Fig. 12).

use super::{clip, AppError, AppState};
use crate::analysis::studies::{ramp_study, RampRow};
use crate::model::{force_spectrum, low_frequency_peak_hz, ForceSpectrum, ModelParams};
use crate::store::sections::{self, Section};
use crate::store::welds::{self, BasisPoints};

/// Top of the spectrum (Hz), as the paper's Fig. 3.
pub const SPECTRUM_MAX_HZ: f64 = 3000.0;
/// Frequency step of the spectrum (Hz).
pub const SPECTRUM_STEP_HZ: f64 = 1.0;
/// Support-stiffness factors of the three spectra (Fig. 3: reference, +50 %, −50 %).
pub const SUPPORT_FACTORS: [f64; 3] = [1.0, 1.5, 0.5];
/// Inclination of the studied ramps (mrad), as the paper's Figs. 4–8.
pub const RAMP_INCLINATION_MRAD: f64 = 2.0;
/// Basis lengths of the studied ramps (mm): P1 alone (Fig. 5) and P1 with P2 (Fig. 6).
pub const RAMP_BASES_MM: [f64; 2] = [25.0, 400.0];
/// Study speeds (km/h): 20, 40, …, 300; the section's line speed is added.
pub const RAMP_SPEED_STEP_KMH: f64 = 20.0;
/// Highest study speed of the grid (km/h).
pub const RAMP_SPEED_TOP_KMH: f64 = 300.0;
/// Most welds drawn in the Fig. 12 scatter (a deterministic sample beyond).
pub const MAX_BASIS_POINTS: i64 = 5_000;
/// Welds above the line y = x drawn at most besides the sample.
pub const MAX_BASIS_ABOVE: i64 = 500;
/// Tolerance of "above the line" (mrad): the stored values are rounded sums of the same
/// differences, so equality may come out a few ulps over.
pub const BASIS_TOLERANCE_MRAD: f64 = 1e-9;

/// One spectrum of Fig. 3: the section's support stiffness scaled by `support_factor` (as the
/// API answers it: the factor, k_f and the spectrum's fields).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpectrumCurve {
    /// Factor on every support stiffness (1 = the section's own support).
    pub support_factor: f64,
    /// The support stiffness k_f of this curve (N/m²; the pad's on a two-layer support).
    pub support_stiffness_n_per_m2: f64,
    /// |F̃/z̃| over frequency with its local maxima.
    #[serde(flatten)]
    pub spectrum: ForceSpectrum,
    /// |F̃/z̃| (N/m) at the grid point of each peak (the curve's own value there, for marking).
    #[serde(skip)]
    pub peak_values_n_per_m: Vec<f64>,
}

/// A section's track model as Section 7 characterises it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackModel {
    /// The section.
    pub section: Section,
    /// Its model parameters (SI), as its results are computed with.
    pub params: ModelParams,
    /// The linearised Hertz stiffness k_H in use (N/m): given, or from Eq. 36.
    pub hertz_stiffness_n_per_m: f64,
    /// Frequency of the wheel-on-track resonance (Hz), Fig. 3's low peak; None if none.
    pub resonance_hz: Option<f64>,
    /// The spectra of [`SUPPORT_FACTORS`], in that order.
    pub spectra: Vec<SpectrumCurve>,
    /// The speeds of the ramp study (km/h), ascending, the line speed among them.
    pub speeds_kmh: Vec<f64>,
    /// P1/P2 rows of the 2 mrad ramps, bases outer ([`RAMP_BASES_MM`]), speeds inner.
    pub ramps: Vec<RampRow>,
}

/// The speeds of the ramp study for a section with this line speed: 20, 40, …, 300 km/h and
/// the line speed, ascending, without repeats.
pub fn study_speeds_kmh(line_speed_kmh: f64) -> Vec<f64> {
    let steps = (RAMP_SPEED_TOP_KMH / RAMP_SPEED_STEP_KMH).round() as usize;
    let mut v: Vec<f64> = (1..=steps)
        .map(|i| i as f64 * RAMP_SPEED_STEP_KMH)
        .collect();
    v.push(line_speed_kmh);
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

/// `params` with every support stiffness (k_f, and k_b of a two-layer support) times
/// `factor`: the static support stiffness scales by the same factor; damping stays.
pub fn scaled_support(params: &ModelParams, factor: f64) -> ModelParams {
    let mut p = *params;
    p.track.support_stiffness_n_per_m2 *= factor;
    p.track.ballast_stiffness_n_per_m2 *= factor;
    p
}

/// The spectrum of `params` with the value of each peak at its grid point.
fn curve(params: &ModelParams, factor: f64) -> Result<SpectrumCurve, String> {
    let p = scaled_support(params, factor);
    let spectrum =
        force_spectrum(&p, SPECTRUM_MAX_HZ, SPECTRUM_STEP_HZ).map_err(|e| e.to_string())?;
    let peak_values_n_per_m = spectrum
        .peaks_hz
        .iter()
        .map(|f| {
            // The grid's local maximum next to the refined peak (an undamped pole's refined
            // value is unbounded; the marker sits on the drawn curve).
            let i = ((f / SPECTRUM_STEP_HZ).round() as usize).saturating_sub(1);
            let at = |k: usize| spectrum.force_per_irregularity_n_per_m.get(k).copied();
            [i.checked_sub(1), Some(i), Some(i + 1)]
                .into_iter()
                .flatten()
                .filter_map(at)
                .fold(0.0, f64::max)
        })
        .collect();
    Ok(SpectrumCurve {
        support_factor: factor,
        support_stiffness_n_per_m2: p.track.support_stiffness_n_per_m2,
        spectrum,
        peak_values_n_per_m,
    })
}

/// The section's stored row, or the app's not-found error.
async fn section_of(state: &AppState, section_id: &str) -> Result<Section, AppError> {
    sections::get(&state.db, section_id).await?.ok_or_else(|| {
        AppError::not_found(format!("section '{}' does not exist", clip(section_id)))
    })
}

/// The track model of `section_id` with its parameters (the ones its welds are computed
/// with, [`Section::params`]): the three spectra of Fig. 3 up to [`SPECTRUM_MAX_HZ`] and the
/// 2 mrad ramps of 25 and 400 mm at 20–300 km/h and the line speed (linear contact, as the
/// paper's Section 7). CPU work on the read pool.
pub async fn track_model(state: &AppState, section_id: &str) -> Result<TrackModel, AppError> {
    let section = section_of(state, section_id).await?;
    let params = section.params();
    let speeds_kmh = study_speeds_kmh(section.line_speed_kmh);
    let speeds = speeds_kmh.clone();
    let computed = state
        .compute
        .run_read(move |c| {
            let engine = c.engine(&params).map_err(|e| e.to_string())?;
            let ramps = ramp_study(&engine, RAMP_INCLINATION_MRAD, &RAMP_BASES_MM, &speeds)
                .map_err(|e| e.to_string())?;
            let spectra = SUPPORT_FACTORS
                .iter()
                .map(|&f| curve(&params, f))
                .collect::<Result<Vec<_>, _>>()?;
            let resonance_hz = low_frequency_peak_hz(&params).ok();
            Ok::<_, String>((ramps, spectra, resonance_hz))
        })
        .await
        .map_err(|e| AppError::internal(format!("track model: {e}")))?;
    // The section's parameters passed its checks when stored: a failure here is ours.
    let (ramps, spectra, resonance_hz) =
        computed.map_err(|e| AppError::internal(format!("track model of '{section_id}': {e}")))?;
    Ok(TrackModel {
        hertz_stiffness_n_per_m: params.hertz_stiffness(),
        params,
        resonance_hz,
        spectra,
        speeds_kmh,
        ramps,
        section,
    })
}

/// Fig. 12 of a section: each weld's (latest measurement) max absolute inclination on the
/// 25 mm basis against the one on the sample basis, at most [`MAX_BASIS_POINTS`] welds drawn
/// (every k-th in weld-id order) plus the welds above y = x, with the counts over all welds.
pub async fn inclination_bases(
    state: &AppState,
    section_id: &str,
) -> Result<BasisPoints, AppError> {
    section_of(state, section_id).await?;
    Ok(welds::basis_points(
        &state.db,
        section_id,
        MAX_BASIS_POINTS,
        MAX_BASIS_ABOVE,
        BASIS_TOLERANCE_MRAD,
    )
    .await?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TrackPreset;

    #[test]
    fn study_speeds_hold_the_grid_and_the_line_speed_once() {
        let v = study_speeds_kmh(140.0);
        assert_eq!(v.len(), 15);
        assert_eq!((v[0], v[14]), (20.0, 300.0));
        let w = study_speeds_kmh(130.0);
        assert_eq!(w.len(), 16);
        assert!(w.contains(&130.0) && w.windows(2).all(|p| p[0] < p[1]));
        assert_eq!(study_speeds_kmh(10.0)[0], 10.0);
    }

    #[test]
    fn scaling_the_support_scales_its_static_stiffness() {
        let mut p = ModelParams::default();
        p.track = TrackPreset::BallastedConcrete.apply(p.track);
        let s = scaled_support(&p, 1.5);
        let ratio = s.track.static_support_stiffness_n_per_m2()
            / p.track.static_support_stiffness_n_per_m2();
        assert!((ratio - 1.5).abs() < 1e-12, "{ratio}");
        assert_eq!(
            s.track.support_damping_n_s_per_m2,
            p.track.support_damping_n_s_per_m2
        );
        assert!(s.validate().is_ok());
    }

    #[test]
    fn peak_markers_sit_on_the_curve() {
        let c = curve(&ModelParams::default(), 1.0).expect("spectrum");
        assert_eq!(c.peak_values_n_per_m.len(), c.spectrum.peaks_hz.len());
        let (f0, v0) = (c.spectrum.peaks_hz[0], c.peak_values_n_per_m[0]);
        assert!((f0 - 44.4).abs() < 0.05, "{f0}");
        // The largest grid value within a step of the peak.
        let near = c
            .spectrum
            .frequencies_hz
            .iter()
            .zip(&c.spectrum.force_per_irregularity_n_per_m)
            .filter(|(f, _)| (**f - f0).abs() <= 1.0)
            .map(|(_, m)| *m)
            .fold(0.0, f64::max);
        assert_eq!(v0, near);
    }
}
