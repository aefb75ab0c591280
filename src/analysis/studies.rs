//! The paper's studies of the model in the trade's units (Section 7): P1 and P2 of a single
//! ramp over a grid of basis lengths and speeds (Figs. 4–8). The command line (`weldforce
//! ramp`) and the dashboard's track-model page both show these rows; the spectrum (Fig. 3) is
//! [`crate::model::force_spectrum`], already in Hz and N/m.

use super::{check_speed, AnalysisError};
use crate::model::{Engine, RampPeaks};
use serde::Serialize;

/// Most (basis, speed) pairs of one ramp study.
pub const MAX_RAMP_CASES: usize = 10_000;

/// P1 and P2 of one ramp at one speed (kN, ms).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RampRow {
    /// Basis length of the ramp, mm.
    pub basis_mm: f64,
    /// Train speed, km/h.
    pub speed_kmh: f64,
    /// P1: the first local maximum of the dynamic force after the ramp starts, kN.
    pub p1_kn: f64,
    /// Time of P1 after the ramp's start, ms.
    pub p1_time_ms: f64,
    /// P2: the broad maximum while the ramp still rises, kN; null when it does not develop.
    pub p2_kn: Option<f64>,
    /// Time of P2 after the ramp's start, ms.
    pub p2_time_ms: Option<f64>,
    /// Largest dynamic force of the record (ramp plus one resonance period after it), kN.
    pub max_force_kn: f64,
    /// Smallest dynamic force of the record, kN.
    pub min_force_kn: f64,
}

impl RampRow {
    fn of(basis_mm: f64, speed_kmh: f64, p: &RampPeaks) -> Self {
        Self {
            basis_mm,
            speed_kmh,
            p1_kn: p.p1_n * 1e-3,
            p1_time_ms: p.p1_time_s * 1e3,
            p2_kn: p.p2_n.map(|x| x * 1e-3),
            p2_time_ms: p.p2_time_s.map(|x| x * 1e3),
            max_force_kn: p.max_n * 1e-3,
            min_force_kn: p.min_n * 1e-3,
        }
    }
}

/// P1/P2 of a ramp of `inclination_mrad` for every basis (mm) × speed (km/h), bases outer.
pub fn ramp_study(
    engine: &Engine,
    inclination_mrad: f64,
    bases_mm: &[f64],
    speeds_kmh: &[f64],
) -> Result<Vec<RampRow>, AnalysisError> {
    if bases_mm.len().saturating_mul(speeds_kmh.len()) > MAX_RAMP_CASES {
        return Err(AnalysisError::Model(crate::model::ModelError::Input(
            format!(
                "{} bases × {} speeds is more than {MAX_RAMP_CASES} ramps",
                bases_mm.len(),
                speeds_kmh.len()
            ),
        )));
    }
    for &v in speeds_kmh {
        check_speed(v)?;
    }
    let period = engine.resonance_period_s();
    let mut rows = Vec::with_capacity(bases_mm.len() * speeds_kmh.len());
    for &b in bases_mm {
        for &v in speeds_kmh {
            let p = engine.ramp_peaks_with_period(
                inclination_mrad * 1e-3,
                b * 1e-3,
                v / 3.6,
                period,
            )?;
            rows.push(RampRow::of(b, v, &p));
        }
    }
    Ok(rows)
}

/// Time histories of one ramp in the trade's units, for plotting (`--history`).
#[derive(Debug, Clone, PartialEq)]
pub struct RampHistory {
    /// Time since the ramp's start, ms.
    pub t_ms: Vec<f64>,
    /// Dynamic contact force, kN.
    pub force_kn: Vec<f64>,
    /// Wheel displacement, mm (up).
    pub wheel_mm: Vec<f64>,
    /// Rail displacement at the contact, mm (up).
    pub rail_mm: Vec<f64>,
    /// The ramp as the contact spring sees it, mm.
    pub excitation_mm: Vec<f64>,
}

/// Most points of one ramp history.
pub const MAX_RAMP_HISTORY_POINTS: usize = 20_000;

/// The history of one ramp over the record [`ramp_study`] judges (the ramp plus one resonance
/// period after it), at most [`MAX_RAMP_HISTORY_POINTS`] points.
pub fn ramp_history(
    engine: &Engine,
    inclination_mrad: f64,
    basis_mm: f64,
    speed_kmh: f64,
) -> Result<RampHistory, AnalysisError> {
    let v = check_speed(speed_kmh)?;
    let end = basis_mm * 1e-3 / v + engine.resonance_period_s();
    let step = (end / (MAX_RAMP_HISTORY_POINTS - 1) as f64).max(crate::model::RAMP_STEP_S);
    let h = engine.ramp_history(inclination_mrad * 1e-3, basis_mm * 1e-3, v, end, step)?;
    let scale = |x: Vec<f64>, k: f64| x.into_iter().map(|y| y * k).collect();
    Ok(RampHistory {
        t_ms: scale(h.t_s, 1e3),
        force_kn: scale(h.force_n, 1e-3),
        wheel_mm: scale(h.wheel_m, 1e3),
        rail_mm: scale(h.rail_m, 1e3),
        excitation_mm: scale(h.excitation_m, 1e3),
    })
}
