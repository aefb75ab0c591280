//! The paper's studies of the model itself (Section 7): the response to one ramp of the rail
//! surface — P1 and P2 against speed, basis length and track parameters (Figs. 4–8) — and the
//! contact force per unit irregularity over frequency (Fig. 3).
//!
//! A ramp is not a sampled profile: z(t) = V·θ·(t·H(t) − (t − t_r)·H(t − t_r)) with
//! t_r = Δx/V, so Eq. 34 gives F(t) = V·θ·(g(t) − g(t − t_r)) from the unit-ramp response g
//! directly, for any basis length (no sample spacing, no smoothing).

use super::engine::{
    golden_max, low_frequency_peak_hz, pulse_force_spectrum, Engine, ModelError, TimeHistory,
};
use super::params::ModelParams;

/// Shortest basis of a ramp study (m): below the contact patch (~10 mm) P1 has not developed.
pub const MIN_RAMP_BASIS_M: f64 = 1e-3;
/// Longest basis of a ramp study (m): at 10 km/h its record is 0.75 s (tables of ~30 MB).
pub const MAX_RAMP_BASIS_M: f64 = 2.0;
/// Time step of the ramp histories (s): P1 lasts 0.2–0.3 ms.
pub const RAMP_STEP_S: f64 = 2e-6;

impl Engine {
    /// Contact force, wheel, rail and excitation for one ramp of `inclination_rad` over
    /// `basis_m` at speed `v` (m/s), on [0, `end_s`] every `step_s` (Eq. 34 for one slope).
    pub fn ramp_history(
        &self,
        inclination_rad: f64,
        basis_m: f64,
        v: f64,
        end_s: f64,
        step_s: f64,
    ) -> Result<TimeHistory, ModelError> {
        check_ramp(inclination_rad, basis_m, v)?;
        if !(end_s.is_finite() && end_s > 0.0 && step_s.is_finite() && step_s > 0.0) {
            return Err(ModelError::Input(format!(
                "ramp history: end {end_s} s and step {step_s} s must be positive"
            )));
        }
        let points = (end_s / step_s).round() as usize + 1;
        if points > 10_000_000 {
            return Err(ModelError::Input(format!(
                "ramp history: {points} points is too many; choose a longer step"
            )));
        }
        let ramp = self.ramp(end_s + step_s);
        let rate = v * inclination_rad;
        let t_r = basis_m / v;
        let mut h = TimeHistory::with_capacity(points);
        for i in 0..points {
            let t = i as f64 * step_s;
            let both = |g: &dyn Fn(f64) -> f64| rate * (g(t) - g(t - t_r));
            h.t_s.push(t);
            h.force_n.push(both(&|x| ramp.force(x)));
            h.wheel_m.push(both(&|x| ramp.wheel(x)));
            h.rail_m.push(both(&|x| ramp.rail(x)));
            h.excitation_m
                .push(rate * (t.max(0.0) - (t - t_r).max(0.0)));
        }
        Ok(h)
    }
}

/// The peaks of one ramp's force history (Figs. 4–8), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampPeaks {
    /// P1 (N): the first local maximum of F after the ramp starts (at the ramp's end when the
    /// ramp is shorter than P1's rise).
    pub p1_n: f64,
    /// Time of P1 after the ramp's start (s).
    pub p1_time_s: f64,
    /// P2 (N): the largest local maximum of F within [T₂/8, T₂/2] while the ramp still rises,
    /// T₂ the period of the wheel-on-track resonance; None when it does not develop.
    pub p2_n: Option<f64>,
    /// Time of P2 (s).
    pub p2_time_s: Option<f64>,
    /// Largest F over the whole record (N).
    pub max_n: f64,
    /// Smallest F over the whole record (N).
    pub min_n: f64,
    /// End of the record: the ramp's end plus one period T₂ (s).
    pub record_s: f64,
    /// T₂ (s): 1 / the low-frequency peak of Fig. 3.
    pub resonance_period_s: f64,
}

/// Record length after a ramp's end when the model has no low-frequency resonance (s).
const FALLBACK_PERIOD_S: f64 = 0.05;

impl Engine {
    /// Period T₂ (s) of the wheel-on-track resonance that sets P2 (Fig. 3's low-frequency peak).
    pub fn resonance_period_s(&self) -> f64 {
        low_frequency_peak_hz(self.params())
            .ok()
            .filter(|f| f.is_finite() && *f > 0.0)
            .map_or(FALLBACK_PERIOD_S, |f| 1.0 / f)
    }

    /// P1, P2 and the extremes of one ramp (flat – ramp – flat), the record running one period
    /// T₂ past the ramp's end so that the broad response after it is included.
    pub fn ramp_peaks(
        &self,
        inclination_rad: f64,
        basis_m: f64,
        v: f64,
    ) -> Result<RampPeaks, ModelError> {
        self.ramp_peaks_with_period(inclination_rad, basis_m, v, self.resonance_period_s())
    }

    /// [`Engine::ramp_peaks`] with T₂ given (one look-up serves every ramp of a study).
    pub fn ramp_peaks_with_period(
        &self,
        inclination_rad: f64,
        basis_m: f64,
        v: f64,
        period_s: f64,
    ) -> Result<RampPeaks, ModelError> {
        if !(inclination_rad.is_finite() && inclination_rad > 0.0) {
            return Err(ModelError::Input(format!(
                "ramp inclination {inclination_rad} rad must be positive (a falling ramp is its mirror image)"
            )));
        }
        let t_r = basis_m / v;
        let record_s = t_r + period_s;
        let h = self.ramp_history(inclination_rad, basis_m, v, record_s, RAMP_STEP_S)?;
        let (t, f) = (&h.t_s, &h.force_n);
        let (max_n, min_n) = f
            .iter()
            .fold((f64::NEG_INFINITY, f64::INFINITY), |(hi, lo), x| {
                (hi.max(*x), lo.min(*x))
            });
        // P1: the first i with F rising into it and not rising after (a corner at t_r counts).
        let p1 = (1..f.len() - 1)
            .find(|&i| f[i] > f[i - 1] && f[i] >= f[i + 1])
            .map(|i| peak_at(t, f, i, t_r))
            .ok_or_else(|| ModelError::Input("ramp: the force has no first maximum".into()))?;
        // P2: interior local maxima (smooth, before the ramp's end) in [T₂/8, T₂/2].
        let (lo, hi) = (period_s / 8.0, (period_s / 2.0).min(t_r));
        let p2 = (1..f.len() - 1)
            .filter(|&i| t[i] >= lo && t[i + 1] < hi && f[i] > f[i - 1] && f[i] >= f[i + 1])
            .map(|i| peak_at(t, f, i, t_r))
            .fold(None, |best: Option<(f64, f64)>, p| match best {
                Some(b) if b.1 >= p.1 => Some(b),
                _ => Some(p),
            });
        Ok(RampPeaks {
            p1_n: p1.1,
            p1_time_s: p1.0,
            p2_n: p2.map(|p| p.1),
            p2_time_s: p2.map(|p| p.0),
            max_n: max_n.max(p1.1).max(p2.map_or(f64::NEG_INFINITY, |p| p.1)),
            min_n,
            record_s,
            resonance_period_s: period_s,
        })
    }
}

/// (time, value) of the maximum at grid index `i`: a parabola through its neighbours, unless
/// the ramp's end (a slope jump of F) lies within them — then the grid value at the corner.
fn peak_at(t: &[f64], f: &[f64], i: usize, t_r: f64) -> (f64, f64) {
    if t[i - 1] <= t_r && t_r <= t[i + 1] {
        return (t[i], f[i]);
    }
    let (a, b, c) = (f[i - 1], f[i], f[i + 1]);
    let den = a - 2.0 * b + c;
    if den >= 0.0 {
        return (t[i], b);
    }
    let u = (0.5 * (a - c) / den).clamp(-1.0, 1.0);
    let dt = t[i + 1] - t[i];
    (t[i] + u * dt, b - 0.25 * (a - c) * u)
}

/// The contact force per unit irregularity over frequency (Fig. 3), with its local maxima.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ForceSpectrum {
    /// Frequencies (Hz), ascending.
    pub frequencies_hz: Vec<f64>,
    /// |F̃/z̃| at each (N/m).
    pub force_per_irregularity_n_per_m: Vec<f64>,
    /// Every local maximum, lowest first (Hz), refined between the grid points.
    pub peaks_hz: Vec<f64>,
}

/// Finest frequency step of a spectrum (Hz).
pub const MIN_SPECTRUM_STEP_HZ: f64 = 0.01;
/// Most points of a spectrum.
pub const MAX_SPECTRUM_POINTS: usize = 1_000_000;

/// |F̃/z̃|(f) of Eq. 20 from `step_hz` to `max_hz` every `step_hz` (Fig. 3), and its peaks.
pub fn force_spectrum(
    params: &ModelParams,
    max_hz: f64,
    step_hz: f64,
) -> Result<ForceSpectrum, ModelError> {
    if !(step_hz.is_finite() && step_hz >= MIN_SPECTRUM_STEP_HZ) {
        return Err(ModelError::Input(format!(
            "spectrum step {step_hz} Hz must be at least {MIN_SPECTRUM_STEP_HZ} Hz"
        )));
    }
    if !(max_hz.is_finite() && max_hz >= 3.0 * step_hz) {
        return Err(ModelError::Input(format!(
            "spectrum top {max_hz} Hz must be at least three steps ({} Hz)",
            3.0 * step_hz
        )));
    }
    let n = (max_hz / step_hz).floor() as usize;
    if n > MAX_SPECTRUM_POINTS {
        return Err(ModelError::Input(format!(
            "a spectrum of {n} points is too long (at most {MAX_SPECTRUM_POINTS}); choose a coarser step"
        )));
    }
    let freqs: Vec<f64> = (1..=n).map(|i| i as f64 * step_hz).collect();
    let mag = pulse_force_spectrum(params, &freqs)?;
    let one = |f: f64| pulse_force_spectrum(params, &[f]).map_or(0.0, |m| m[0]);
    let mut peaks = Vec::new();
    for i in 1..n - 1 {
        if mag[i] > mag[i - 1] && mag[i] >= mag[i + 1] {
            // The maximum is bracketed by the grid neighbours.
            peaks.push(golden_max(one, freqs[i - 1], freqs[i + 1], 80));
        }
    }
    Ok(ForceSpectrum {
        frequencies_hz: freqs,
        force_per_irregularity_n_per_m: mag,
        peaks_hz: peaks,
    })
}

fn check_ramp(inclination_rad: f64, basis_m: f64, v: f64) -> Result<(), ModelError> {
    if !(inclination_rad.is_finite() && inclination_rad.abs() <= 1.0) {
        return Err(ModelError::Input(format!(
            "ramp inclination {inclination_rad} rad must be a number within ±1 rad"
        )));
    }
    if !(basis_m.is_finite() && (MIN_RAMP_BASIS_M..=MAX_RAMP_BASIS_M).contains(&basis_m)) {
        return Err(ModelError::Input(format!(
            "ramp basis {basis_m} m must be within {MIN_RAMP_BASIS_M}–{MAX_RAMP_BASIS_M} m"
        )));
    }
    if !(v.is_finite() && v > 0.0) {
        return Err(ModelError::Input(format!("speed {v} m/s must be positive")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RailPreset;

    const KMH: [f64; 5] = [40.0, 80.0, 140.0, 200.0, 300.0];

    fn peaks(p: ModelParams, basis_m: f64, kmh: f64) -> RampPeaks {
        Engine::new(p)
            .unwrap()
            .ramp_peaks(2e-3, basis_m, kmh / 3.6)
            .unwrap()
    }

    #[test]
    fn fig5_p1_of_a_25_mm_ramp_is_0_36_v() {
        for kmh in KMH {
            let r = peaks(ModelParams::default(), 0.025, kmh);
            let ratio = r.p1_n * 1e-3 / (kmh / 3.6);
            assert!((ratio / 0.36 - 1.0).abs() < 0.01, "{kmh}: P1/V {ratio}");
            assert!((0.2e-3..0.26e-3).contains(&r.p1_time_s), "{kmh}: {r:?}");
            // The ramp ends before the broad peak: no P2.
            assert_eq!(r.p2_n, None, "{kmh}: {r:?}");
        }
    }

    #[test]
    fn fig6_a_400_mm_ramp_at_140_kmh_gives_p1_14_10_and_p2_18_38() {
        let r = peaks(ModelParams::default(), 0.4, 140.0);
        eprintln!("{r:?}");
        assert!((r.p1_n * 1e-3 - 14.10).abs() < 0.01, "{r:?}");
        let p2 = r.p2_n.unwrap() * 1e-3;
        assert!((p2 - 18.38).abs() < 0.01, "{r:?}");
        // P2 sits near a quarter period of the wheel-on-track resonance, inside the ramp.
        let t2 = r.p2_time_s.unwrap();
        assert!((t2 / r.resonance_period_s - 0.25).abs() < 0.03, "{r:?}");
        // Once developed, P2 does not depend on the basis.
        let longer = peaks(ModelParams::default(), 0.8, 140.0);
        assert!((longer.p2_n.unwrap() - r.p2_n.unwrap()).abs() < 1e-6 * r.p2_n.unwrap());
        // After the ramp's end the undamped wheel rings: the record's extreme exceeds P2.
        assert!(r.max_n > r.p2_n.unwrap() && r.min_n < 0.0, "{r:?}");
    }

    #[test]
    fn the_ramp_is_the_engines_sampled_ramp_and_linear_in_the_inclination() {
        let e = Engine::new(ModelParams::default()).unwrap();
        let v = 140.0 / 3.6;
        // 400 mm at 5 mm spacing, then flat to 1 m: the same piecewise-linear excitation.
        let z: Vec<f64> = (0..=200)
            .map(|i| 2e-3 * (i as f64 * 0.005).min(0.4))
            .collect();
        let h = e.time_history(&z, 0.005, v, 2001).unwrap();
        let end = *h.t_s.last().unwrap();
        let r = e.ramp_history(2e-3, 0.4, v, end, end / 2000.0).unwrap();
        let r4 = e.ramp_history(4e-3, 0.4, v, end, end / 2000.0).unwrap();
        for i in 0..h.t_s.len() {
            let tol = 1e-6 * 20e3;
            assert!((h.force_n[i] - r.force_n[i]).abs() < tol, "{i}");
            assert!((h.excitation_m[i] - r.excitation_m[i]).abs() < 1e-12);
            assert!((r4.force_n[i] - 2.0 * r.force_n[i]).abs() < 1e-9 * 40e3);
        }
    }

    #[test]
    fn fig6_p1_needs_about_10_mm_of_basis() {
        // Below the contact patch the ramp ends before P1 peaks: P1 at the ramp's end, lower.
        let full = peaks(ModelParams::default(), 0.025, 140.0).p1_n;
        let short = peaks(ModelParams::default(), 0.002, 140.0);
        assert!((short.p1_time_s - 0.002 / (140.0 / 3.6)).abs() < 2.0 * RAMP_STEP_S);
        assert!(short.p1_n < 0.5 * full, "{short:?}");
        let ten = peaks(ModelParams::default(), 0.010, 140.0).p1_n;
        assert!((ten / full - 1.0).abs() < 0.01, "{ten} {full}");
    }

    #[test]
    fn fig7_fig8_directions_of_the_track_parameters() {
        let base = ModelParams::default();
        let b = peaks(base, 0.4, 140.0);
        let with = |f: &dyn Fn(&mut ModelParams)| {
            let mut p = base;
            f(&mut p);
            peaks(p, 0.4, 140.0)
        };
        let (b1, b2) = (b.p1_n, b.p2_n.unwrap());
        // Fig. 7: the support stiffness governs P2, hardly P1.
        let kf2 = with(&|p| p.track.support_stiffness_n_per_m2 *= 2.0);
        let kf_half = with(&|p| p.track.support_stiffness_n_per_m2 *= 0.5);
        assert!(kf2.p2_n.unwrap() > 1.1 * b2 && (kf2.p1_n / b1 - 1.0).abs() < 0.02);
        assert!(kf_half.p2_n.unwrap() < 0.9 * b2 && (kf_half.p1_n / b1 - 1.0).abs() < 0.02);
        // Fig. 7: rail inertia and bending stiffness govern P1 (each reduced 5×: P1 falls).
        let light = with(&|p| p.track.rail_mass_kg_per_m /= 5.0);
        let limp = with(&|p| p.track.bending_stiffness_n_m2 /= 5.0);
        assert!(
            light.p1_n < 0.8 * b1 && limp.p1_n < b1,
            "{light:?} {limp:?}"
        );
        // Fig. 8 and Section 9 (i)–(iii): P1 and P2 rise with EI; P1 rises strongly with the
        // rail mass, P2 falls slightly.
        let stiff = with(&|p| p.track.bending_stiffness_n_m2 *= 1.5);
        assert!(stiff.p1_n > b1 && stiff.p2_n.unwrap() > b2);
        let heavy = with(&|p| p.track.rail_mass_kg_per_m *= 1.5);
        assert!(heavy.p1_n > 1.1 * b1, "{heavy:?}");
        assert!(
            heavy.p2_n.unwrap() < b2 && heavy.p2_n.unwrap() > 0.95 * b2,
            "{heavy:?}"
        );
        // The heavier, stiffer 60E1 rail: higher P1 than 54E1.
        assert!(peaks(ModelParams::with_rail(RailPreset::E60E1), 0.4, 140.0).p1_n > b1);
    }

    #[test]
    fn fig3_spectrum_peaks_at_44_4_hz_and_34_7_hz_on_half_the_support_stiffness() {
        let p = ModelParams::default();
        let s = force_spectrum(&p, 3000.0, 1.0).unwrap();
        eprintln!("peaks {:?}", s.peaks_hz);
        assert_eq!(s.frequencies_hz.len(), 3000);
        assert!((s.peaks_hz[0] - 44.4).abs() < 0.05, "{:?}", s.peaks_hz);
        assert!(s.peaks_hz.windows(2).all(|w| w[0] < w[1]));
        // The broad high-frequency maximum (the paper: "a maximum around 1000 Hz").
        assert!(
            s.peaks_hz.iter().any(|f| (500.0..1500.0).contains(f)),
            "{:?}",
            s.peaks_hz
        );
        let mut soft = p;
        soft.track.support_stiffness_n_per_m2 *= 0.5;
        let s2 = force_spectrum(&soft, 3000.0, 1.0).unwrap();
        assert!((s2.peaks_hz[0] - 34.7).abs() < 0.05, "{:?}", s2.peaks_hz);
        // The refined peak is the model's resonance.
        let f0 = low_frequency_peak_hz(&p).unwrap();
        assert!((s.peaks_hz[0] - f0).abs() < 0.01, "{} {f0}", s.peaks_hz[0]);
    }

    #[test]
    fn bad_ramps_and_spectra_are_errors() {
        let e = Engine::new(ModelParams::default()).unwrap();
        for (th, b, v) in [
            (0.0, 0.025, 10.0),
            (-1e-3, 0.025, 10.0),
            (f64::NAN, 0.025, 10.0),
            (2e-3, 0.0005, 10.0),
            (2e-3, 20.0, 10.0),
            (2e-3, 0.025, 0.0),
        ] {
            assert!(e.ramp_peaks(th, b, v).is_err(), "{th} {b} {v}");
        }
        let p = ModelParams::default();
        assert!(force_spectrum(&p, 3000.0, 0.0).is_err());
        assert!(force_spectrum(&p, 2.0, 1.0).is_err());
        assert!(force_spectrum(&p, 1e9, 0.01).is_err());
    }
}
