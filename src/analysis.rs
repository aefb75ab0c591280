//! The one computation everything calls: a weld profile in, its geometry metrics and the
//! dynamic contact force summary per speed and running direction out.
//!
//! Edge units (mm, mrad, kN, km/h, ms) appear only in [`WeldAnalysis`] and [`History`];
//! everything below is SI.

pub mod studies;

use crate::geometry::{self, GeometryError, Profile, QiTable};
use crate::model::ModelParams;
use crate::model::{ContactChoice, ContactModel, Direction, Engine, ForceSummary, ModelError};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Lowest accepted train speed (km/h).
pub const MIN_SPEED_KMH: f64 = 10.0;
/// Highest accepted train speed (km/h).
pub const MAX_SPEED_KMH: f64 = 400.0;

/// Why an analysis could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// A geometry setting is invalid.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The model rejected its input.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A speed is outside the accepted range.
    #[error("speed {0} km/h is outside {MIN_SPEED_KMH}–{MAX_SPEED_KMH} km/h")]
    Speed(f64),
}

/// Version of the numbers this build computes: bump it with any change to the engine, the
/// smoothing or the geometry rules that moves a result, so that stored results made by the
/// old rules are recognised as stale ([`model_fingerprint`]).
/// 1: the paper's engine (issues 1–9). 2: record ends never filtered with a shrunk window,
/// damped support models (issue 10). 3: nonlinear Hertz contact where the linear spring leaves
/// its validity (`auto`, issue 11); linear results also report their time below −Q.
pub const MODEL_VERSION: u32 = 3;

/// The fingerprint of the model that makes a result: [`MODEL_VERSION`], every model parameter
/// (vehicle, track, support model) and the geometry processing (smoothing, QI table), as 16 hex
/// digits of a SHA-256. Two results with equal fingerprints were made by the same model.
pub fn model_fingerprint(params: &ModelParams, config: &AnalysisConfig) -> String {
    let mut h = Sha256::new();
    h.update(MODEL_VERSION.to_le_bytes());
    // Serialising the whole parameter structs means a new parameter changes the fingerprint.
    h.update(serde_json::to_vec(params).unwrap_or_default());
    h.update([0u8]);
    h.update(serde_json::to_vec(config).unwrap_or_default());
    h.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Settings of the geometry processing that precede the force computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisConfig {
    /// Width of the contact-patch running average (odd; 1 = none). Default 5.
    pub smoothing_points: usize,
    /// Admissible 25 mm inclination against speed, for the QI.
    pub qi_table: QiTable,
    /// Contact law: linear, hertz, or auto (linear, Hertz where the linear result is invalid).
    #[serde(default)]
    pub contact: ContactChoice,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            smoothing_points: 5,
            qi_table: QiTable::default(),
            contact: ContactChoice::Auto,
        }
    }
}

/// Force summary for one speed and one running direction (edge units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedResult {
    /// Train speed (km/h).
    pub speed_kmh: f64,
    /// Running direction over the profile.
    pub direction: Direction,
    /// Largest dynamic contact force (kN; positive = more compression).
    pub max_force_kn: f64,
    /// Smallest dynamic contact force (kN).
    pub min_force_kn: f64,
    /// Largest absolute dynamic contact force (kN).
    pub max_abs_force_kn: f64,
    /// Time of the largest absolute force after the wheel passes the first smoothed sample in
    /// running direction, where the excitation starts (ms).
    pub time_of_max_ms: f64,
    /// Profile x coordinate (as measured) where the largest absolute force occurs (mm).
    pub position_of_max_mm: f64,
    /// Dynamic amplification (Q + max F) / Q.
    pub daf: f64,
    /// The wheel leaves the rail: with the linear law min F < −Q (where that law no longer
    /// holds), with the Hertz law a time without contact.
    pub contact_loss: bool,
    /// The contact law that produced these numbers: `linear` or `hertz`.
    #[serde(default)]
    pub contact_model: ContactModel,
    /// Time without contact (ms): with `hertz` the time P = 0 (the force is −Q exactly then);
    /// with `linear` the time F < −Q, where the linear wheel would have left the rail.
    #[serde(default)]
    pub contact_loss_ms: f64,
    /// DAF > 2: outside the range where the linearised Hertz spring is reliable (Eq. 37).
    pub outside_linear_range: bool,
    /// Quality index at this speed, θ_max,25mm / θ_adm(V).
    pub qi: f64,
}

/// Geometry metrics and force summaries of one weld (edge units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeldAnalysis {
    /// Number of samples in the profile.
    pub samples: usize,
    /// Sample spacing (mm).
    pub sample_interval_mm: f64,
    /// Samples of the smoothed signal the forces and inclinations are computed on.
    pub smoothed_samples: usize,
    /// Max absolute inclination of the smoothed signal on the sample basis (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination of the smoothed signal on the 25 mm basis (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// One entry per speed and direction: forward then reverse for each speed, in the given order.
    pub results: Vec<SpeedResult>,
}

/// Time histories of one overpass, for plotting (edge units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// Train speed (km/h).
    pub speed_kmh: f64,
    /// Running direction.
    pub direction: Direction,
    /// Time since the wheel passed the first smoothed sample in running direction (ms).
    pub t_ms: Vec<f64>,
    /// Dynamic contact force F(t) (kN), Eq. 27.
    pub force_kn: Vec<f64>,
    /// Wheel displacement u(t) (mm, positive up), Eq. 28.
    pub wheel_mm: Vec<f64>,
    /// Rail displacement at the contact point w(0, t) (mm, positive up), Eq. 29.
    pub rail_mm: Vec<f64>,
    /// Excitation z(t) seen by the contact spring (mm): the smoothed signal relative to its first
    /// sample in running direction.
    pub excitation_mm: Vec<f64>,
    /// The contact law of these histories: the one [`Engine::analyze`] chooses for this speed
    /// and direction under the configuration's contact choice.
    pub contact_model: ContactModel,
}

fn check_speed(speed_kmh: f64) -> Result<f64, AnalysisError> {
    if speed_kmh.is_finite() && (MIN_SPEED_KMH..=MAX_SPEED_KMH).contains(&speed_kmh) {
        Ok(speed_kmh / 3.6)
    } else {
        Err(AnalysisError::Speed(speed_kmh))
    }
}

/// The smoothed profile heights in metres, in the given running direction.
fn excitation_m(smoothed_mm: &[f64], direction: Direction) -> Vec<f64> {
    let mut z: Vec<f64> = smoothed_mm.iter().map(|v| v * 1e-3).collect();
    if direction == Direction::Reverse {
        z.reverse();
    }
    z
}

impl Engine {
    /// Analyses one weld at every speed, both directions (forward then reverse per speed).
    pub fn analyze(
        &self,
        profile: &Profile,
        config: &AnalysisConfig,
        speeds_kmh: &[f64],
    ) -> Result<WeldAnalysis, AnalysisError> {
        let smoothed = geometry::smoothed(profile, config.smoothing_points)?;
        let metrics = smoothed.inclinations();
        let dx_m = smoothed.dx_mm * 1e-3;
        let q_n = self.params().vehicle.wheel_load_n;
        let forward = excitation_m(&smoothed.z_mm, Direction::Forward);
        let reverse = excitation_m(&smoothed.z_mm, Direction::Reverse);
        let speeds_mps = speeds_kmh
            .iter()
            .map(|&s| check_speed(s))
            .collect::<Result<Vec<f64>, _>>()?;
        let summaries = self.force_summaries(&[&forward, &reverse], dx_m, &speeds_mps)?;
        let mut results = Vec::with_capacity(2 * speeds_kmh.len());
        for ((&speed_kmh, &v), pair) in speeds_kmh.iter().zip(&speeds_mps).zip(&summaries) {
            for (direction, linear, z) in [
                (Direction::Forward, pair[0], &forward),
                (Direction::Reverse, pair[1], &reverse),
            ] {
                let model = config.contact.model_for(linear.max_n, linear.min_n, q_n);
                let s = match model {
                    ContactModel::Linear => linear,
                    ContactModel::Hertz => self.hertz_summary(z, dx_m, v)?,
                };
                results.push(speed_result(
                    &s,
                    model,
                    q_n,
                    speed_kmh,
                    v,
                    direction,
                    &smoothed,
                    config
                        .qi_table
                        .qi(metrics.max_abs_inclination_25mm_mrad, speed_kmh),
                ));
            }
        }
        Ok(WeldAnalysis {
            samples: profile.len(),
            sample_interval_mm: profile.dx_mm,
            smoothed_samples: smoothed.len(),
            max_abs_inclination_mrad: metrics.max_abs_inclination_mrad,
            max_abs_inclination_25mm_mrad: metrics.max_abs_inclination_25mm_mrad,
            results,
        })
    }

    /// Time histories of force, wheel, rail and excitation for one speed and direction,
    /// at `points` instants evenly spread over the overpass (at least 2).
    pub fn history(
        &self,
        profile: &Profile,
        config: &AnalysisConfig,
        speed_kmh: f64,
        direction: Direction,
        points: usize,
    ) -> Result<History, AnalysisError> {
        let smoothed = geometry::smoothed(profile, config.smoothing_points)?;
        let v = check_speed(speed_kmh)?;
        let z = excitation_m(&smoothed.z_mm, direction);
        let dx_m = smoothed.dx_mm * 1e-3;
        let model = match config.contact {
            ContactChoice::Auto => {
                let s = self.force_summary(&z, dx_m, v)?;
                config
                    .contact
                    .model_for(s.max_n, s.min_n, self.params().vehicle.wheel_load_n)
            }
            c => c.model_for(0.0, 0.0, 1.0),
        };
        let h = self.time_history_with(&z, dx_m, v, points.max(2), model)?;
        Ok(History {
            speed_kmh,
            direction,
            t_ms: h.t_s.iter().map(|t| t * 1e3).collect(),
            force_kn: h.force_n.iter().map(|f| f * 1e-3).collect(),
            wheel_mm: h.wheel_m.iter().map(|u| u * 1e3).collect(),
            rail_mm: h.rail_m.iter().map(|w| w * 1e3).collect(),
            excitation_mm: h.excitation_m.iter().map(|z| z * 1e3).collect(),
            contact_model: model,
        })
    }
}

/// One result in edge units from a force summary (SI) made by `model`.
#[allow(clippy::too_many_arguments)]
fn speed_result(
    s: &ForceSummary,
    model: ContactModel,
    q_n: f64,
    speed_kmh: f64,
    v: f64,
    direction: Direction,
    smoothed: &geometry::Smoothed,
    qi: f64,
) -> SpeedResult {
    let travelled_mm = v * s.time_of_max_abs_s * 1e3;
    // Time zero is the first smoothed sample in running direction.
    let position_of_max_mm = match direction {
        Direction::Forward => smoothed.x0_mm + travelled_mm,
        Direction::Reverse => smoothed.last_x_mm() - travelled_mm,
    };
    let daf = (q_n + s.max_n) / q_n;
    SpeedResult {
        speed_kmh,
        direction,
        max_force_kn: s.max_n * 1e-3,
        min_force_kn: s.min_n * 1e-3,
        max_abs_force_kn: s.max_n.abs().max(s.min_n.abs()) * 1e-3,
        time_of_max_ms: s.time_of_max_abs_s * 1e3,
        position_of_max_mm,
        daf,
        contact_loss: match model {
            ContactModel::Linear => s.min_n < -q_n,
            ContactModel::Hertz => s.contact_loss_s > 0.0,
        },
        contact_model: model,
        contact_loss_ms: s.contact_loss_s * 1e3,
        outside_linear_range: crate::model::daf_outside_linear_range(daf),
        qi,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engine() -> Engine {
        Engine::new(ModelParams::default()).expect("default parameters")
    }

    /// Max |F| (kN) at `kmh` of both directions.
    fn max_forces(e: &Engine, p: &Profile, kmh: f64) -> [f64; 2] {
        let a = e
            .analyze(p, &AnalysisConfig::default(), &[kmh])
            .expect("analysis");
        [a.results[0].max_abs_force_kn, a.results[1].max_abs_force_kn]
    }

    /// Largest relative change of max |F| over both directions.
    fn moved(a: [f64; 2], b: [f64; 2]) -> f64 {
        (b[0] / a[0] - 1.0).abs().max((b[1] / a[1] - 1.0).abs())
    }

    fn with_outlier(p: &Profile, at: usize, h_mm: f64) -> Profile {
        let mut q = p.clone();
        q.z_mm[at] += h_mm;
        q
    }

    /// The rule this replaced: a window shrunk symmetrically at the ends, so the first and
    /// last samples entered unfiltered (kept here only to show what changed).
    fn shrunk_window_mean(z: &[f64], points: usize) -> Vec<f64> {
        let n = z.len();
        (0..n)
            .map(|i| {
                let r = (points / 2).min(i).min(n - 1 - i);
                z[i - r..=i + r].iter().sum::<f64>() / (2 * r + 1) as f64
            })
            .collect()
    }

    fn shrunk_window_forces(e: &Engine, p: &Profile, kmh: f64) -> [f64; 2] {
        let f = excitation_m(&shrunk_window_mean(&p.z_mm, 5), Direction::Forward);
        let r = excitation_m(&shrunk_window_mean(&p.z_mm, 5), Direction::Reverse);
        let s = e
            .force_summaries(&[&f, &r], p.dx_mm * 1e-3, &[kmh / 3.6])
            .expect("forces");
        let abs = |s: &crate::model::ForceSummary| s.max_n.abs().max(s.min_n.abs()) * 1e-3;
        [abs(&s[0][0]), abs(&s[0][1])]
    }

    fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    }

    #[test]
    fn smoothed_samples_are_reported_and_the_ends_count() {
        let e = engine();
        let p = crate::synth::profiles(3, 1).remove(0);
        for (points, expected) in [(1, 201), (5, 197), (51, 151)] {
            let config = AnalysisConfig {
                smoothing_points: points,
                ..AnalysisConfig::default()
            };
            let a = e.analyze(&p, &config, &[140.0]).expect("analysis");
            assert_eq!((a.samples, a.smoothed_samples), (201, expected));
        }
    }

    #[test]
    fn a_profile_too_short_for_the_window_is_a_geometry_error() {
        let p = Profile::from_heights(5.0, vec![0.0; 10]).expect("valid profile");
        let config = AnalysisConfig {
            smoothing_points: 11,
            ..AnalysisConfig::default()
        };
        let e = engine();
        let err = e.analyze(&p, &config, &[140.0]).expect_err("too short");
        assert!(
            matches!(err, AnalysisError::Geometry(GeometryError::TooShort { .. })),
            "{err}"
        );
        let err = e
            .history(&p, &config, 140.0, Direction::Forward, 10)
            .expect_err("too short");
        assert!(err.to_string().contains("at least 12"), "{err}");
    }

    #[test]
    fn an_outlier_at_either_record_end_is_filtered_like_an_interior_one() {
        // 60 synthetic welds at 140 km/h, a 50 µm outlier on the first, the last or an
        // interior sample (away from the weld). What remains at an end is that the excitation
        // starts at the first smoothed sample, which the outlier lifts by h/5: a 10 µm step
        // whose P2 ringing the undamped track carries to the weld. Measured here: ends move
        // max |F| by 3.4 % (median), 81 % (p90; small welds, where 10 µm is much), 209 % (max);
        // an interior outlier by up to 122 % (p90) and 253 % (max); the shrunk window by 154 %
        // (median).
        let e = engine();
        let (mut ends, mut interior, mut before) = (Vec::new(), Vec::new(), Vec::new());
        for p in crate::synth::profiles(2008, 60) {
            let base = max_forces(&e, &p, 140.0);
            let base_before = shrunk_window_forces(&e, &p, 140.0);
            for end in [0, p.len() - 1] {
                let q = with_outlier(&p, end, 0.05);
                ends.push(moved(base, max_forces(&e, &q, 140.0)));
                before.push(moved(base_before, shrunk_window_forces(&e, &q, 140.0)));
            }
            let inner = [20, 40, 160, 180]
                .iter()
                .map(|&k| moved(base, max_forces(&e, &with_outlier(&p, k, 0.05), 140.0)))
                .fold(0.0, f64::max);
            interior.push(inner);
        }
        let (end_med, end_p90, end_max) = (
            quantile(ends.clone(), 0.5),
            quantile(ends.clone(), 0.9),
            quantile(ends, 1.0),
        );
        let (int_p90, int_max) = (quantile(interior.clone(), 0.9), quantile(interior, 1.0));
        let before_med = quantile(before, 0.5);
        assert!(
            end_p90 <= int_p90,
            "p90: ends {end_p90}, interior {int_p90}"
        );
        assert!(
            end_max <= int_max,
            "max: ends {end_max}, interior {int_max}"
        );
        assert!(
            end_med < 0.05 * before_med,
            "median: ends {end_med}, with the shrunk window {before_med}"
        );
    }

    #[test]
    fn an_end_outlier_leaves_the_inclinations_of_a_weld_alone() {
        // Averaged like any sample, a 50 µm outlier adds at most h/5 over 5 mm (2 mrad) to a
        // slope, and only near the end, where a weld record is nearly flat: the weld's own max
        // inclination does not move. The shrunk window let in 2h/3 over 5 mm (6.7 mrad).
        let e = engine();
        let config = AnalysisConfig::default();
        let mut jumped = 0;
        for p in crate::synth::profiles(5, 20) {
            let a = e.analyze(&p, &config, &[140.0]).expect("analysis");
            for end in [0, p.len() - 1] {
                let q = with_outlier(&p, end, 0.05);
                let b = e.analyze(&q, &config, &[140.0]).expect("analysis");
                assert!(b.max_abs_inclination_mrad <= a.max_abs_inclination_mrad + 2.0 + 1e-9);
                if a.max_abs_inclination_mrad > 3.0 {
                    // Equal but for the rounding of the running sums.
                    let d = b.max_abs_inclination_mrad - a.max_abs_inclination_mrad;
                    assert!(d.abs() < 1e-9, "end {end}: moved by {d} mrad");
                }
                let old = geometry::inclinations(&shrunk_window_mean(&q.z_mm, 5), q.dx_mm);
                if old.max_abs_inclination_mrad > a.max_abs_inclination_mrad + 2.0 {
                    jumped += 1;
                }
            }
        }
        // Most of these welds are under 6.7 mrad: with the old rule their inclination jumped.
        assert!(jumped >= 20, "{jumped} of 40 jumped with the shrunk window");
    }

    #[test]
    fn positions_of_the_peak_are_where_the_wheel_is_on_the_rail() {
        // A smooth 0.2 mm dip 120 mm long at x = 150 mm of a record from −400 to 600 mm: the
        // 5-point average hardly changes its shape, so the peak lies where it lies without
        // smoothing (to well under a sample), in both directions. Timing the excitation from
        // the first raw sample instead of the first smoothed one would shift it by 2 samples.
        let dip = |x: f64| {
            let u = (x - 150.0) / 120.0;
            if u.abs() < 0.5 {
                -0.1 * (1.0 + (2.0 * std::f64::consts::PI * u).cos())
            } else {
                0.0
            }
        };
        let mut p = Profile::from_heights(
            5.0,
            (0..201).map(|i| dip(-400.0 + 5.0 * i as f64)).collect(),
        )
        .expect("valid profile");
        p.x0_mm = -400.0;
        let e = engine();
        let at = |points: usize| {
            let config = AnalysisConfig {
                smoothing_points: points,
                ..AnalysisConfig::default()
            };
            let a = e.analyze(&p, &config, &[300.0]).expect("analysis");
            [
                a.results[0].position_of_max_mm,
                a.results[1].position_of_max_mm,
            ]
        };
        let (raw, smoothed) = (at(1), at(5));
        for d in 0..2 {
            assert!(
                (raw[d] - smoothed[d]).abs() < 1.5,
                "direction {d}: {} mm unsmoothed, {} mm smoothed",
                raw[d],
                smoothed[d]
            );
            assert!(
                (raw[d] - 150.0).abs() < 60.0,
                "direction {d}: peak at {} mm",
                raw[d]
            );
        }
    }

    #[test]
    fn the_history_starts_at_the_first_smoothed_sample() {
        let e = engine();
        let p = crate::synth::profiles(9, 1).remove(0);
        let config = AnalysisConfig::default();
        let s = geometry::smoothed(&p, 5).expect("long enough");
        for direction in Direction::BOTH {
            let h = e
                .history(&p, &config, 140.0, direction, 400)
                .expect("history");
            assert_eq!(h.t_ms[0], 0.0);
            assert_eq!(h.excitation_mm[0], 0.0);
            // The overpass of the smoothed signal: (N − 5) intervals at the snapped spacing.
            let end_ms =
                (s.len() - 1) as f64 * crate::model::snap_interval_m(5e-3) / (140.0 / 3.6) * 1e3;
            assert!(
                (h.t_ms[399] - end_ms).abs() < 1e-9,
                "{} vs {end_ms}",
                h.t_ms[399]
            );
            let (first, last) = match direction {
                Direction::Forward => (s.z_mm[0], s.z_mm[s.len() - 1]),
                Direction::Reverse => (s.z_mm[s.len() - 1], s.z_mm[0]),
            };
            assert!((h.excitation_mm[399] - (last - first)).abs() < 1e-9);
        }
    }
}
