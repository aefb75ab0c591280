//! Responses of the model to one elementary excitation, the unit ramp z(t) = t·H(t)
//! (z̃ = 1/s²), tabulated by one FFT-based Bromwich inversion (Eqs. 23–26).
//!
//! Every weld excitation is a sum of shifted ramps (Eqs. 30–32), so these tables serve
//! every weld, speed and direction for one parameter set. The force transfer tends to k_H
//! at high frequency, so its Bromwich integrand decays only like 1/ω² and a truncated FFT
//! converges at first order. We subtract that limit: g_F(t) = k_H·t + f(t), where f is the
//! inverse of (F̃/z̃ − k_H)/s², which decays like ω^-3.5 and inverts to high accuracy.

use super::transfer::Transfer;
use num_complex::Complex64;
use rustfft::FftPlanner;

/// Time step of the tables (s): the P1 peak lasts 0.2–0.3 ms, so 4 µs resolves it finely.
pub(crate) const TABLE_DT_S: f64 = 4e-6;
/// The FFT period is this many times the longest time needed: aliasing is damped by e^(−σT).
const PERIOD_FACTOR: f64 = 4.0;
/// σ·T of the Bromwich line: aliasing ~e^(−25), round-off amplified by e^(25/4) at most.
const SIGMA_T: f64 = 25.0;

/// Ramp responses sampled at [`TABLE_DT_S`] from t = 0 to at least `duration_s`.
#[derive(Debug)]
pub(crate) struct RampResponse {
    hertz: f64,
    duration_s: f64,
    /// f(t) = g_F(t) − k_H t (N per m/s of ramp rate... i.e. per unit ramp).
    force_rem: Vec<f64>,
    /// f'(t): derivative of the force remainder.
    force_rate_rem: Vec<f64>,
    /// Wheel displacement per unit ramp.
    wheel: Vec<f64>,
    /// Rail displacement at the contact point per unit ramp (positive up).
    rail: Vec<f64>,
}

impl RampResponse {
    /// Inverts the four transfer functions (over s²) for times up to `duration_s`.
    pub(crate) fn compute(tr: &Transfer, duration_s: f64) -> Self {
        let need = (duration_s / TABLE_DT_S).ceil() as usize + 4;
        let m = ((PERIOD_FACTOR * need as f64) as usize)
            .next_power_of_two()
            .max(1 << 12);
        let period = m as f64 * TABLE_DT_S;
        let sigma = SIGMA_T / period;
        let dw = 2.0 * std::f64::consts::PI / period;
        let kh = tr.hertz();

        // Two real signals per complex FFT: a + i·b from spectra A and B with conjugate symmetry.
        let mut ab = vec![Complex64::new(0.0, 0.0); m];
        let mut cd = vec![Complex64::new(0.0, 0.0); m];
        let i = Complex64::new(0.0, 1.0);
        for k in 0..m / 2 {
            let s = Complex64::new(sigma, k as f64 * dw);
            let (h, hu, hw) = tr.all(s);
            let s2 = s * s;
            let rem = (h - kh) / s2; // force remainder
            let rate = (h - kh) / s; // its derivative (f(0) = 0)
            let wheel = hu / s2;
            let rail = hw / s2;
            // Spectrum of a + i b at +ω is A + iB; at −ω it is conj(A) + i conj(B).
            ab[k] = rem + i * rate;
            cd[k] = wheel + i * rail;
            if k > 0 {
                ab[m - k] = rem.conj() + i * rate.conj();
                cd[m - k] = wheel.conj() + i * rail.conj();
            }
        }
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_inverse(m);
        fft.process(&mut ab);
        fft.process(&mut cd);

        let take = need.min(m);
        let scale = |j: usize| (sigma * j as f64 * TABLE_DT_S).exp() / period;
        let mut force_rem = Vec::with_capacity(take);
        let mut force_rate_rem = Vec::with_capacity(take);
        let mut wheel = Vec::with_capacity(take);
        let mut rail = Vec::with_capacity(take);
        for j in 0..take {
            let c = scale(j);
            force_rem.push(ab[j].re * c);
            force_rate_rem.push(ab[j].im * c);
            wheel.push(cd[j].re * c);
            rail.push(cd[j].im * c);
        }
        // Causal functions that start smoothly (like t^2.5, t^1.5, t^4): exactly zero at t = 0.
        for t in [&mut force_rem, &mut force_rate_rem, &mut wheel, &mut rail] {
            t[0] = 0.0;
        }
        Self {
            hertz: kh,
            duration_s: (take - 4) as f64 * TABLE_DT_S,
            force_rem,
            force_rate_rem,
            wheel,
            rail,
        }
    }

    /// Longest time these tables cover (s).
    pub(crate) fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// k_H of the parameter set (N/m).
    pub(crate) fn hertz(&self) -> f64 {
        self.hertz
    }

    /// Contact force for a unit ramp starting at t = 0: g_F(t) (N per m of ramp... per unit).
    #[inline]
    pub(crate) fn force(&self, t: f64) -> f64 {
        if t <= 0.0 {
            0.0
        } else {
            self.hertz * t + interp(&self.force_rem, t)
        }
    }

    /// Right derivative g_F'(t) of the unit-ramp force; g_F'(0+) = k_H.
    #[inline]
    pub(crate) fn force_rate(&self, t: f64) -> f64 {
        if t < 0.0 {
            0.0
        } else {
            self.hertz + interp(&self.force_rate_rem, t)
        }
    }

    /// Wheel displacement for a unit ramp.
    #[inline]
    pub(crate) fn wheel(&self, t: f64) -> f64 {
        if t <= 0.0 {
            0.0
        } else {
            interp(&self.wheel, t)
        }
    }

    /// Rail displacement at the contact point for a unit ramp.
    #[inline]
    pub(crate) fn rail(&self, t: f64) -> f64 {
        if t <= 0.0 {
            0.0
        } else {
            interp(&self.rail, t)
        }
    }
}

/// Four-point (cubic Lagrange) interpolation of a causal table at t ≥ 0; the sample before
/// t = 0 is zero. Callers guarantee t ≤ duration.
#[inline]
fn interp(table: &[f64], t: f64) -> f64 {
    let x = t * (1.0 / TABLE_DT_S);
    let j = (x as usize).min(table.len().saturating_sub(3));
    let u = x - j as f64;
    let (fm1, f0, f1, f2) = match (j.checked_sub(1), table.get(j..j + 3)) {
        (Some(i), Some(w)) => (table[i], w[0], w[1], w[2]),
        (None, Some(w)) => (0.0, w[0], w[1], w[2]),
        _ => return 0.0,
    };
    let (um1, u1, u2) = (u + 1.0, u - 1.0, u - 2.0);
    const SIXTH: f64 = 1.0 / 6.0;
    // Lagrange basis on nodes −1, 0, 1, 2.
    u * u1 * (f2 * um1 - fm1 * u2) * SIXTH + um1 * u2 * (f0 * u1 - f1 * u) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelParams;

    #[test]
    fn interpolation_is_exact_for_cubics() {
        let table: Vec<f64> = (0..50)
            .map(|j| {
                let t = j as f64 * TABLE_DT_S;
                1e9 * t * t * t
            })
            .collect();
        for &t in &[5e-6, 1.23e-5, 7.7e-5, 1.5e-4] {
            let exact = 1e9 * t * t * t;
            assert!((interp(&table, t) - exact).abs() < 1e-12 * exact.abs().max(1.0));
        }
    }

    #[test]
    fn early_force_is_the_bare_contact_spring_and_tables_converge() {
        let tr = Transfer::new(&ModelParams::default());
        let a = RampResponse::compute(&tr, 0.05);
        // Within a few µs only the contact spring acts: g ≈ k_H t.
        let t = 2e-6;
        assert!((a.force(t) / (tr.hertz() * t) - 1.0).abs() < 0.02);
        // A longer table (different period and σ) gives the same early response.
        let b = RampResponse::compute(&tr, 0.2);
        for &t in &[1e-4, 2.3e-4, 1e-3, 1e-2, 0.04] {
            let (fa, fb) = (a.force(t), b.force(t));
            assert!(
                (fa - fb).abs() < 1e-6 * fa.abs().max(1e3),
                "t={t}: {fa} vs {fb}"
            );
            let (ra, rb) = (a.force_rate(t), b.force_rate(t));
            assert!((ra - rb).abs() < 1e-5 * tr.hertz(), "t={t}: {ra} vs {rb}");
        }
    }

    #[test]
    fn rate_table_is_the_derivative_of_the_force_table() {
        let r = RampResponse::compute(&Transfer::new(&ModelParams::default()), 0.05);
        for &t in &[5e-5, 2.3e-4, 1e-3, 2e-2] {
            let h = 1e-7;
            let fd = (r.force(t + h) - r.force(t - h)) / (2.0 * h);
            let d = r.force_rate(t);
            assert!((fd - d).abs() < 1e-4 * r.hertz(), "t={t}: {fd} vs {d}");
        }
    }
}
