//! The nonlinear Hertz contact in the time domain, by a Green's-function (convolution) method.
//!
//! The wheel, primary spring and track are linear, so everything but the contact is one
//! compliance: a force pair F between wheel and rail separates them by (h ∗ F)(t), with h the
//! impulse response of H(s) = α_w(s) + α_r(s), the wheel and rail point receptances of
//! Eqs. 17–18 (any damped or two-layer support included). The compression is then
//! δ(t) = δ₀ + z(t) − (h ∗ F)(t), and the total contact force P = Q + F = C_H·δ^{3/2} for δ > 0,
//! zero otherwise, with δ₀ = 1.5·Q/k_H and C_H = Q/δ₀^{3/2}, so that the tangent stiffness at
//! the static load is the k_H of Eq. 36.
//!
//! F is taken piecewise linear on a grid of step Δt (a divisor of the sample time τ = Δx/V,
//! so the excitation's kinks lie on it); the convolution is then exact for the interpolated
//! force ("product integration"): (h ∗ F)(t_n) = Σ_j F_j c_{n−j}, with c_m the response of H
//! to a unit hat centred at 0, sampled at mΔt. The weights come from the same Bromwich FFT
//! inversion as the ramp tables (Eqs. 23–26), oversampled where aliasing would show.
//! Each step is one scalar equation in F_n — implicit in the contact, exact in the history —
//! monotone in F_n, solved by a safeguarded Newton iteration in √δ; where even a zero contact
//! force leaves δ ≤ 0 the wheel is off the rail and F_n = −Q exactly. Second order in Δt.
//! The history sums are an "online" convolution (each step needs the sum over all earlier
//! ones): divide and conquer, the left half of every block added to its right half by one FFT
//! product, so an overpass of n steps costs O(n log² n) instead of O(n²), exact to round-off.
//!
//! Why this method: it uses the model's exact receptances (no modal or rational fit of the
//! infinite beam's s^{3/4} branch), so the linear limit is the paper's model itself, and the
//! only discretisation is Δt. Checked against an independent finite-element time-domain
//! reference in tests/contact_reference.rs.

use super::contact::ContactModel;
use super::engine::{
    excitation_at, fraction_below, snap_interval_m, Engine, ForceSummary, ModelError, TimeHistory,
};
use super::transfer::Transfer;
use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::FftPlanner;
use std::sync::Arc;

/// Longest time step of the Hertz solver (s). The P1 peak and the re-contact impact last
/// 0.2–0.3 ms. Against the independent reference (tests/contact_reference.rs) max F is up to
/// 0.49 % high at 12.5 µs (0.81 % at 20 µs, 0.40 % at 10 µs) on a sharp synthetic weld at
/// 300 km/h that nearly lifts off, where δ^{3/2} is least smooth; ≤ 0.08 % on the other cases.
/// On smooth dips the error is second order (`max_force_converges_with_the_step`). 12.5 µs
/// rather than 10: at 300 km/h an overpass of 1 m then fits a 1024-step block (a third less
/// Hertz time under `auto`).
pub const HERTZ_MAX_STEP_S: f64 = 12.5e-6;
/// The first weights are inverted on a grid this many times finer than Δt and then picked, so
/// that the FFT's aliasing (the hat response decays only like ω^-3.5) stays near 10⁻⁵ of them.
const OVERSAMPLE: usize = 4;
/// Weights taken from the oversampled inversion; beyond them the plain one differs by 5·10⁻⁶ of
/// the largest weight (at the first ones by 7·10⁻⁴; `weights_converge_with_oversampling`).
const OVERSAMPLED_WEIGHTS: usize = 256;
/// FFT period over the longest time needed (as for the ramp tables).
const PERIOD_FACTOR: f64 = 4.0;
/// σ·T of the Bromwich line.
const SIGMA_T: f64 = 25.0;

/// Steps of a leaf block of the online convolution, summed directly.
const LEAF: usize = 32;

/// Hat-response weights of the compliance for one (Δx, V), c_m for m = 0..len (a power of
/// two), with what the online convolution needs: the first [`LEAF`] reversed for the direct
/// sums, and the spectrum of c[0..L) for every block size L = 2·LEAF, 4·LEAF, …, len.
pub(crate) struct HertzKernel {
    /// Time step (s).
    dt: f64,
    /// Steps per sample interval.
    q: usize,
    /// c_m (m/N).
    c: Vec<f64>,
    /// c_{LEAF−1}, …, c_0.
    leaf_rev: Vec<f64>,
    /// One per block size, smallest first.
    levels: Vec<Level>,
}

/// The real FFTs of one block size and the kernel's half spectrum at that size.
struct Level {
    size: usize,
    /// Bins 0..=size/2 of c[0..size), scaled by 1/size so the inverse needs no scaling.
    spectrum: Vec<Complex64>,
    fft: Arc<dyn RealToComplex<f64>>,
    ifft: Arc<dyn ComplexToReal<f64>>,
}

impl HertzKernel {
    /// Builds the leaf and level tables for weights `c` (length a power of two ≥ LEAF).
    fn new(dt: f64, q: usize, c: Vec<f64>) -> Result<Self, ModelError> {
        let mut planner = RealFftPlanner::<f64>::new();
        let mut levels = Vec::new();
        let mut size = 2 * LEAF;
        while size <= c.len() {
            let fft = planner.plan_fft_forward(size);
            let ifft = planner.plan_fft_inverse(size);
            let mut input: Vec<f64> = c[..size].iter().map(|&x| x / size as f64).collect();
            let mut spectrum = fft.make_output_vec();
            fft.process(&mut input, &mut spectrum).map_err(fft_error)?;
            levels.push(Level {
                size,
                spectrum,
                fft,
                ifft,
            });
            size *= 2;
        }
        let leaf_rev = c[..LEAF].iter().rev().copied().collect();
        Ok(Self {
            dt,
            q,
            c,
            leaf_rev,
            levels,
        })
    }

    /// Heap and inline bytes (the FFT plans are small and shared by size).
    pub(crate) fn bytes(&self) -> u64 {
        let spectra: usize = self.levels.iter().map(|l| l.spectrum.capacity() * 16).sum();
        (self.c.capacity() * 8
            + self.leaf_rev.capacity() * 8
            + spectra
            + std::mem::size_of::<Self>()
            + 64 * (self.levels.len() + 1)) as u64
    }

    fn len(&self) -> usize {
        self.c.len()
    }
}

/// A failed real FFT (only for buffers of the wrong length: a bug, reported as an error).
fn fft_error(e: realfft::FftError) -> ModelError {
    ModelError::Input(format!("internal FFT error in the Hertz solver: {e}"))
}

/// Steps per sample interval τ: Δt = τ/q ≤ `max_step_s`.
fn steps_per_interval(tau: f64, max_step_s: f64) -> usize {
    ((tau / max_step_s - 1e-9).ceil() as usize).max(1)
}

/// Weights c_m, m = 0..len, of the receptance `part` (s ↦ H(s)) for hats of width `dt`:
/// c_m = y((m+1)Δt), y the response to the causal hat on [0, 2Δt] with Laplace transform
/// (1 − e^{−sΔt})²/(s²Δt). y has corners at 0, Δt and 2Δt and is smooth after, so only the
/// first weights need the oversampled inversion ([`OVERSAMPLED_WEIGHTS`]); the rest come from
/// one at Δt (which keeps the transient FFT of long, slow overpasses small).
fn hat_weights(part: impl Fn(Complex64) -> Complex64, dt: f64, len: usize) -> Vec<f64> {
    let head = len.min(OVERSAMPLED_WEIGHTS);
    let mut c = invert_hat(&part, dt, head, OVERSAMPLE);
    if len > head {
        c.extend_from_slice(&invert_hat(&part, dt, len, 1)[head..]);
    }
    c
}

/// The first `len` weights by one Bromwich FFT on a grid `oversample` times finer than `dt`.
fn invert_hat(
    part: &impl Fn(Complex64) -> Complex64,
    dt: f64,
    len: usize,
    oversample: usize,
) -> Vec<f64> {
    let fine = dt / oversample as f64;
    let need = (len + 2) * oversample;
    let m = ((PERIOD_FACTOR * need as f64) as usize)
        .next_power_of_two()
        .max(1 << 10);
    let period = m as f64 * fine;
    let sigma = SIGMA_T / period;
    let dw = 2.0 * std::f64::consts::PI / period;
    let mut spec = vec![Complex64::new(0.0, 0.0); m];
    for k in 0..m / 2 {
        let s = Complex64::new(sigma, k as f64 * dw);
        let e = 1.0 - (-s * dt).exp();
        let y = part(s) * e * e / (s * s * dt);
        spec[k] = y;
        if k > 0 {
            spec[m - k] = y.conj();
        }
    }
    FftPlanner::new().plan_fft_inverse(m).process(&mut spec);
    (0..len)
        .map(|i| {
            let j = (i + 1) * oversample;
            spec[j].re * (sigma * j as f64 * fine).exp() / period
        })
        .collect()
}

/// Compliance weights of wheel plus rail (the separation per unit force pair).
fn compliance_weights(tr: &Transfer, dt: f64, len: usize) -> Vec<f64> {
    hat_weights(|s| tr.wheel_receptance(s) + tr.rail_receptance(s), dt, len)
}

/// Σ a_i b_i with eight independent partial sums (vectorises; the order is fixed, so results
/// are reproducible).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// The contact law P = C_H·δ^{3/2} matched to k_H at the static load Q.
#[derive(Debug, Clone, Copy)]
struct HertzLaw {
    q_n: f64,
    delta0: f64,
    c_h: f64,
}

impl HertzLaw {
    fn new(q_n: f64, k_h: f64) -> Self {
        // k_H = 1.5·C_H^{2/3}·Q^{1/3} and Q = C_H·δ₀^{3/2} give δ₀ = 1.5·Q/k_H.
        let delta0 = 1.5 * q_n / k_h;
        Self {
            q_n,
            delta0,
            c_h: q_n / (delta0 * delta0.sqrt()),
        }
    }

    /// Total force at compression δ (N).
    #[cfg(test)]
    fn force(&self, delta: f64) -> f64 {
        if delta > 0.0 {
            self.c_h * delta * delta.sqrt()
        } else {
            0.0
        }
    }

    /// One step: the dynamic force F, the compression δ (the gap, ≤ 0, if contact is lost),
    /// √δ and 1/φ'(√δ) for the next step, where δ = a − c₀·F and Q + F = P(δ). `guess` is an
    /// estimate of √δ and `inv_slope` a recent 1/φ' (0 if none).
    #[inline]
    fn solve(
        &self,
        a: f64,
        c0: f64,
        inv_c0: f64,
        guess: f64,
        inv_slope: f64,
    ) -> (f64, f64, f64, f64) {
        // With no contact force the compression would be a + c₀Q.
        let free = a + c0 * self.q_n;
        if free <= 0.0 {
            return (-self.q_n, free, 0.0, 0.0);
        }
        // In s = √δ: φ(s) = C_H s³ + (s² − free)/c₀ = 0 on (0, √free], no square root per
        // iteration. Increasing and convex with φ(√free) > 0.
        let phi = |s: f64| (self.c_h * s + inv_c0) * s * s - free * inv_c0;
        let slope = |s: f64| (3.0 * self.c_h * s + 2.0 * inv_c0) * s;
        // From the previous steps' extrapolation the root is close, and φ' changes little from
        // step to step (it is dominated by 2s/c₀): chord steps with the previous step's slope
        // converge in two or three, with no square root or division on the critical path.
        let (mut s, mut inv) = if guess > 0.0 && guess * guess < free && inv_slope > 0.0 {
            (guess, inv_slope)
        } else {
            let s = free.sqrt();
            (s, 1.0 / slope(s))
        };
        // 10⁻⁸ of √δ is 3·10⁻⁸ of Q in the force: far below the solver's Δt error.
        let tol = 1e-8 * s;
        let mut converged = false;
        for _ in 0..8 {
            let step = phi(s) * inv;
            s -= step;
            if step.abs() <= tol {
                converged = true;
                break;
            }
        }
        if !(converged && s > 0.0 && s * s <= free) {
            // Newton from √free, where φ > 0: monotone for a convex increasing φ.
            let top = free.sqrt();
            s = top;
            for _ in 0..60 {
                let step = phi(s) / slope(s);
                s -= step;
                if step.abs() <= 1e-9 * top {
                    break;
                }
            }
            s = s.clamp(0.0, top);
        }
        inv = if s > 0.0 { 1.0 / slope(s) } else { inv };
        (self.c_h * s * s * s - self.q_n, s * s, s, inv)
    }
}

/// The force on the solver's grid for one excitation.
struct Solution {
    dt: f64,
    /// F_n (N), n = 0..=steps.
    force: Vec<f64>,
    /// δ_n (m): compression, or the gap (≤ 0) while contact is lost.
    delta: Vec<f64>,
}

impl Engine {
    /// Hertz kernel for spacing `dx_m`, speed `v` and at least `len` weights.
    fn hertz_kernel(&self, dx_m: f64, v: f64, len: usize) -> Result<Arc<HertzKernel>, ModelError> {
        let len = len.next_power_of_two().max(2 * LEAF);
        self.kernel_cache()
            .hertz_kernel(self.cache_key(), dx_m, v, len, || {
                self.build_hertz_kernel(dx_m / v, HERTZ_MAX_STEP_S, len)
                    .map(Arc::new)
            })
    }

    /// Weights for sample time `tau` with steps of at most `max_step_s`.
    fn build_hertz_kernel(
        &self,
        tau: f64,
        max_step_s: f64,
        len: usize,
    ) -> Result<HertzKernel, ModelError> {
        let len = len.next_power_of_two().max(2 * LEAF);
        let q = steps_per_interval(tau, max_step_s);
        let dt = tau / q as f64;
        HertzKernel::new(dt, q, compliance_weights(self.transfer(), dt, len))
    }

    /// Time-steps the Hertz contact over [0, (N−1)τ] for heights `z_m` at spacing `dx_m`
    /// (already snapped) and speed `v`.
    fn hertz_solve(&self, z_m: &[f64], dx_m: f64, v: f64) -> Result<Solution, ModelError> {
        let n = self.check(std::iter::once(z_m.len()), dx_m, v)?;
        let steps = steps_per_interval(dx_m / v, HERTZ_MAX_STEP_S) * (n - 1);
        let kernel = self.hertz_kernel(dx_m, v, steps + 1)?;
        self.solve_with(&kernel, z_m)
    }

    /// Time-steps the Hertz contact with `kernel` (long enough for the excitation).
    fn solve_with(&self, kernel: &HertzKernel, z_m: &[f64]) -> Result<Solution, ModelError> {
        if z_m.iter().any(|x| !x.is_finite()) {
            return Err(ModelError::Input(
                "excitation has a non-finite height".into(),
            ));
        }
        let steps = kernel.q * (z_m.len() - 1);
        if steps + 1 > kernel.len() {
            return Err(ModelError::Input("Hertz kernel too short".into()));
        }
        let law = HertzLaw::new(self.params().vehicle.wheel_load_n, self.hertz_stiffness());
        let mut run = Run {
            kernel,
            law,
            z_m,
            steps,
            force: vec![0.0; steps + 1],
            delta: vec![law.delta0; steps + 1],
            history: vec![0.0; steps + 1],
            inv_c0: 1.0 / kernel.c[0],
            root: [law.delta0.sqrt(); 3],
            inv_slope: 0.0,
        };
        // The smallest block of size ≥ steps + 1 that the levels cover.
        let mut top = LEAF;
        while top < steps + 1 {
            top *= 2;
        }
        WORK.with(|cell| {
            let mut w = cell.borrow_mut();
            run.block(0, top, &mut w)
        })?;
        Ok(Solution {
            dt: kernel.dt,
            force: run.force,
            delta: run.delta,
        })
    }

    /// Force extremes and time without contact for one excitation (heights in m at spacing
    /// `dx_m`, snapped like [`Engine::force_summaries`]) passed at `v` m/s, with the nonlinear
    /// Hertz law: the dynamic force is P − Q, exactly −Q while the wheel is off the rail.
    pub fn hertz_summary(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
    ) -> Result<ForceSummary, ModelError> {
        let s = self.hertz_solve(z_m, snap_interval_m(dx_m), v)?;
        let q_n = self.params().vehicle.wheel_load_n;
        Ok(summarise(&s, q_n))
    }

    /// [`Engine::time_history`] with the given contact law.
    pub fn time_history_with(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
        points: usize,
        model: ContactModel,
    ) -> Result<TimeHistory, ModelError> {
        match model {
            ContactModel::Linear => self.time_history(z_m, dx_m, v, points),
            ContactModel::Hertz => self.hertz_history(z_m, dx_m, v, points),
        }
    }

    /// Histories with the Hertz law: the solver's force, and the wheel and rail displacements
    /// from it by the same product integration with each receptance on its own.
    fn hertz_history(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
        points: usize,
    ) -> Result<TimeHistory, ModelError> {
        let dx_m = snap_interval_m(dx_m);
        let s = self.hertz_solve(z_m, dx_m, v)?;
        let tr = self.transfer();
        let len = s.force.len();
        // Displacements on the grid: u = α_w F (up), w = −α_r F.
        let wheel = convolve(
            &s.force,
            &hat_weights(|x| tr.wheel_receptance(x), s.dt, len),
        )?;
        let rail: Vec<f64> =
            convolve(&s.force, &hat_weights(|x| tr.rail_receptance(x), s.dt, len))?
                .iter()
                .map(|w| -w)
                .collect();
        let tau = dx_m / v;
        let end = (z_m.len() - 1) as f64 * tau;
        let points = points.max(2);
        let at = |grid: &[f64], t: f64| {
            let x = (t / s.dt).min((len - 1) as f64);
            let i = (x as usize).min(len.saturating_sub(2));
            let frac = x - i as f64;
            grid[i] + frac * (grid[(i + 1).min(len - 1)] - grid[i])
        };
        let mut h = TimeHistory::with_capacity(points);
        for p in 0..points {
            let t = end * p as f64 / (points - 1) as f64;
            h.t_s.push(t);
            h.force_n.push(at(&s.force, t));
            h.wheel_m.push(at(&wheel, t));
            h.rail_m.push(at(&rail, t));
            h.excitation_m.push(excitation_at(z_m, tau, t));
        }
        Ok(h)
    }
}

/// FFT buffers of one thread for the online convolution.
#[derive(Default)]
struct Work {
    input: Vec<f64>,
    spectrum: Vec<Complex64>,
    output: Vec<f64>,
    scratch: Vec<Complex64>,
}

thread_local! {
    static WORK: std::cell::RefCell<Work> = std::cell::RefCell::new(Work::default());
}

/// One overpass being time-stepped.
struct Run<'a> {
    kernel: &'a HertzKernel,
    law: HertzLaw,
    z_m: &'a [f64],
    steps: usize,
    force: Vec<f64>,
    delta: Vec<f64>,
    /// (h ∗ F)(t_i) accumulated from every earlier step.
    history: Vec<f64>,
    /// 1/c₀.
    inv_c0: f64,
    /// √δ of the last three steps (0 without contact), for the next step's first guess.
    root: [f64; 3],
    /// 1/φ' of the last step (0: none yet).
    inv_slope: f64,
}

impl Run<'_> {
    /// Solves steps [l, r) (a power-of-two block aligned to its size), every contribution of
    /// steps before l already in `history`: divide and conquer ("online" convolution), the
    /// left half's contribution to the right half by one FFT product — O(n log² n) in all
    /// instead of O(n²), exact up to round-off.
    fn block(&mut self, l: usize, r: usize, w: &mut Work) -> Result<(), ModelError> {
        if l > self.steps {
            return Ok(());
        }
        if r - l <= LEAF {
            self.leaf(l, r);
            return Ok(());
        }
        let m = (l + r) / 2;
        self.block(l, m, w)?;
        if m <= self.steps {
            self.spread(l, r, w)?;
        }
        self.block(m, r, w)
    }

    /// Steps of one leaf: the in-leaf history summed directly, then the contact solved.
    fn leaf(&mut self, l: usize, r: usize) {
        let k = self.kernel;
        let q = k.q;
        for i in l.max(1)..r.min(self.steps + 1) {
            // Everything but the previous step's own term first, so that this work overlaps the
            // previous step's solve (the one dependency from step to step is F_{i−1}).
            let (s, frac) = (i / q, i % q);
            let z = if frac == 0 {
                self.z_m[s]
            } else {
                self.z_m[s] + (self.z_m[s + 1] - self.z_m[s]) * (frac as f64 / q as f64)
            } - self.z_m[0];
            let earlier = if i - l >= 2 {
                dot(
                    &self.force[l..i - 1],
                    &k.leaf_rev[LEAF - 1 - (i - l)..LEAF - 2],
                )
            } else {
                0.0
            };
            let known = self.law.delta0 + z - self.history[i] - earlier;
            let a = if i > l {
                known - self.force[i - 1] * k.c[1]
            } else {
                known
            };
            // Quadratic extrapolation of √δ: the first chord step is then nearly the last.
            let guess = 3.0 * (self.root[0] - self.root[1]) + self.root[2];
            let (f, d, root, inv) = self
                .law
                .solve(a, k.c[0], self.inv_c0, guess, self.inv_slope);
            self.force[i] = f;
            self.delta[i] = d;
            self.root = [root, self.root[0], self.root[1]];
            self.inv_slope = inv;
        }
    }

    /// Adds the contribution of F on [l, m) to the history on [m, r), m the middle.
    fn spread(&mut self, l: usize, r: usize, w: &mut Work) -> Result<(), ModelError> {
        let size = r - l;
        let half = size / 2;
        let level = self
            .kernel
            .levels
            .iter()
            .find(|v| v.size == size)
            .ok_or_else(|| ModelError::Input("Hertz kernel lacks a block size".into()))?;
        let zero = Complex64::new(0.0, 0.0);
        w.input.clear();
        w.input.extend_from_slice(&self.force[l..l + half]);
        w.input.resize(size, 0.0);
        w.spectrum.resize(size / 2 + 1, zero);
        w.output.resize(size, 0.0);
        let need = level
            .fft
            .get_scratch_len()
            .max(level.ifft.get_scratch_len());
        if w.scratch.len() < need {
            w.scratch.resize(need, zero);
        }
        let spectrum = &mut w.spectrum[..size / 2 + 1];
        let scratch_f = &mut w.scratch[..level.fft.get_scratch_len()];
        level
            .fft
            .process_with_scratch(&mut w.input, spectrum, scratch_f)
            .map_err(fft_error)?;
        for (x, k) in spectrum.iter_mut().zip(&level.spectrum) {
            *x *= k;
        }
        // Real signals: the DC and Nyquist bins are real (round-off aside, which the inverse
        // would reject).
        spectrum[0].im = 0.0;
        spectrum[size / 2].im = 0.0;
        let scratch_i = &mut w.scratch[..level.ifft.get_scratch_len()];
        level
            .ifft
            .process_with_scratch(spectrum, &mut w.output[..size], scratch_i)
            .map_err(fft_error)?;
        // Cyclic of size L: outputs H..L never wrap (the left half has H terms, lags < L).
        let end = r.min(self.steps + 1);
        for (h, y) in self.history[l + half..end]
            .iter_mut()
            .zip(&w.output[half..])
        {
            *h += y;
        }
        Ok(())
    }
}

/// Σ_{j ≤ i} f_j c_{i−j} for every i < len(f): the displacement on the grid of a known force,
/// by one real FFT product (c at least as long as f).
fn convolve(f: &[f64], c: &[f64]) -> Result<Vec<f64>, ModelError> {
    let n = f.len();
    let size = (2 * n).next_power_of_two().max(2);
    let mut planner = RealFftPlanner::<f64>::new();
    let (fft, ifft) = (
        planner.plan_fft_forward(size),
        planner.plan_fft_inverse(size),
    );
    let spectrum = |x: &[f64]| -> Result<Vec<Complex64>, ModelError> {
        let mut input = vec![0.0; size];
        input[..n].copy_from_slice(&x[..n]);
        let mut out = fft.make_output_vec();
        fft.process(&mut input, &mut out).map_err(fft_error)?;
        Ok(out)
    };
    let mut product = spectrum(f)?;
    for (a, b) in product.iter_mut().zip(spectrum(c)?) {
        *a *= b / size as f64;
    }
    product[0].im = 0.0;
    product[size / 2].im = 0.0;
    let mut out = vec![0.0; size];
    ifft.process(&mut product, &mut out).map_err(fft_error)?;
    out.truncate(n);
    Ok(out)
}

/// Extremes of the grid force (the largest and smallest refined by the parabola through the
/// extreme and its neighbours) and the time without contact.
fn summarise(s: &Solution, q_n: f64) -> ForceSummary {
    let f = &s.force;
    let (mut imax, mut imin) = (0, 0);
    for (i, &x) in f.iter().enumerate() {
        if x > f[imax] {
            imax = i;
        }
        if x < f[imin] {
            imin = i;
        }
    }
    let lost = f[imin] <= -q_n;
    let (max_n, time_of_max_s) = vertex(f, imax, s.dt);
    let (min_n, time_of_min_s) = if lost {
        // The first instant without contact: δ crosses zero between the last two steps.
        let i = s.delta.iter().position(|&d| d <= 0.0).unwrap_or(imin);
        let t = if i > 0 {
            let (a, b) = (s.delta[i - 1], s.delta[i]);
            (i as f64 - 1.0 + a / (a - b)) * s.dt
        } else {
            0.0
        };
        (-q_n, t)
    } else {
        vertex(f, imin, s.dt)
    };
    let contact_loss_s = s
        .delta
        .windows(2)
        .map(|w| fraction_below(w[0], w[1]))
        .sum::<f64>()
        * s.dt;
    let time_of_max_abs_s = if max_n.abs() >= min_n.abs() {
        time_of_max_s
    } else {
        time_of_min_s
    };
    ForceSummary {
        max_n,
        time_of_max_s,
        min_n,
        time_of_min_s,
        time_of_max_abs_s,
        contact_loss_s,
    }
}

/// Value and time of the vertex of the parabola through grid points i−1, i, i+1 (the grid
/// value itself at the ends or where the parabola is flat).
fn vertex(f: &[f64], i: usize, dt: f64) -> (f64, f64) {
    if i == 0 || i + 1 >= f.len() {
        return (f[i], i as f64 * dt);
    }
    let (a, b, c) = (f[i - 1], f[i], f[i + 1]);
    let curv = a - 2.0 * b + c;
    if curv == 0.0 {
        return (b, i as f64 * dt);
    }
    let u = (0.5 * (a - c) / curv).clamp(-0.5, 0.5);
    (b - 0.25 * (a - c) * u, (i as f64 + u) * dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelParams;

    fn engine() -> Engine {
        Engine::new(ModelParams::default()).expect("default parameters")
    }

    /// A weld-like dip of `depth_m` and half-width `w_m` in a 1 m record at 5 mm.
    fn dip(depth_m: f64, w_m: f64) -> Vec<f64> {
        (0..201)
            .map(|i| {
                let x = i as f64 * 0.005 - 0.5;
                -depth_m * (-(x / w_m).powi(2)).exp()
            })
            .collect()
    }

    #[test]
    fn the_law_is_tangent_to_the_linear_spring_at_the_static_load() {
        let law = HertzLaw::new(100e3, 1.4e9);
        let h = 1e-9 * law.delta0;
        let slope = (law.force(law.delta0 + h) - law.force(law.delta0 - h)) / (2.0 * h);
        assert!((law.force(law.delta0) / 100e3 - 1.0).abs() < 1e-12);
        assert!((slope / 1.4e9 - 1.0).abs() < 1e-6, "{slope}");
    }

    #[test]
    fn weights_converge_with_oversampling() {
        let tr = Transfer::new(&ModelParams::default());
        let h = |s: Complex64| tr.wheel_receptance(s) + tr.rail_receptance(s);
        let dt = 10e-6;
        let a = compliance_weights(&tr, dt, 2048);
        let fine = invert_hat(&h, dt, 2048, 2 * OVERSAMPLE);
        let plain = invert_hat(&h, dt, 2048, 1);
        let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let worst = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max)
        };
        // The weights in use against twice the oversampling: 1.2·10⁻⁵ of the largest measured,
        // at c₀ (whose share of a step's compression is < 1 %).
        let w = worst(&a, &fine);
        assert!(w < 1e-4 * scale, "{w} of {scale}");
        // Beyond the oversampled head the plain inversion is as good.
        let tail = worst(&plain[OVERSAMPLED_WEIGHTS..], &fine[OVERSAMPLED_WEIGHTS..]);
        let head_gap = worst(&plain[..OVERSAMPLED_WEIGHTS], &fine[..OVERSAMPLED_WEIGHTS]);
        eprintln!("in use {w:e}, plain tail {tail:e}, plain head {head_gap:e}, of {scale:e}");
        assert!(tail < 2e-5 * scale, "{tail} of {scale}");
        // c_0 is the early, bare-beam compliance: positive and small against 1/k_H.
        assert!(a[0] > 0.0 && a[0] * tr.hertz() < 0.05, "{}", a[0]);
    }

    #[test]
    fn small_irregularities_give_the_linear_forces_to_the_linearisation_error() {
        // For the same compression, P/Q = (1 + x)^{3/2} = 1 + 1.5x + 0.375x² + …, x = Δ/δ₀: the
        // Hertz force exceeds the linear one by about F²/(6Q) statically, for either sign of F;
        // dynamically (the stiffer spring also changes the response) the difference stays below
        // twice that. Bound asserted: |hertz − linear| ≤ F²/(3Q) + 0.3 % of |F| (the solver's
        // Δt error), for dips of 5–150 µm at 80–300 km/h; at DAF ≤ 1.05 they agree within 1 %.
        let e = engine();
        let q = e.params().vehicle.wheel_load_n;
        for depth in [5e-6, 20e-6, 60e-6, 150e-6] {
            for kmh in [80.0, 200.0, 300.0] {
                let v = kmh / 3.6;
                let z = dip(depth, 0.02);
                let lin = e.force_summary(&z, 0.005, v).unwrap();
                if !crate::model::linear_is_valid(lin.max_n, lin.min_n, q) || lin.max_n > 0.5 * q {
                    continue;
                }
                let h = e.hertz_summary(&z, 0.005, v).unwrap();
                for (a, b) in [(lin.max_n, h.max_n), (lin.min_n, h.min_n)] {
                    let expected = a * a / (6.0 * q);
                    eprintln!(
                        "{:>5.0} µm {kmh} km/h: linear {:8.2} kN hertz {:8.2} kN: {:+.2} % (F²/6Q {:+.2} %)",
                        depth * 1e6,
                        a * 1e-3,
                        b * 1e-3,
                        (b / a - 1.0) * 100.0,
                        expected / a * 100.0
                    );
                    assert!(
                        (b - a).abs() <= 2.0 * expected + 3e-3 * a.abs(),
                        "{depth} {kmh}: linear {a} hertz {b}"
                    );

                    if lin.max_n < 0.05 * q {
                        assert!((b / a - 1.0).abs() < 0.01);
                    }
                }
                assert_eq!(h.contact_loss_s, 0.0);
            }
        }
    }

    #[test]
    fn a_deep_dip_at_speed_loses_contact_and_the_force_stops_at_minus_q() {
        let e = engine();
        let z = dip(1e-3, 0.03);
        let v = 300.0 / 3.6;
        let lin = e.force_summary(&z, 0.005, v).unwrap();
        let h = e.hertz_summary(&z, 0.005, v).unwrap();
        let q = e.params().vehicle.wheel_load_n;
        assert!(lin.min_n < -q, "linear {}", lin.min_n);
        assert_eq!(h.min_n, -q);
        assert!(h.contact_loss_s > 1e-4, "{}", h.contact_loss_s);
        assert!(lin.contact_loss_s > 0.0);
        eprintln!(
            "linear max {:.1} kN min {:.1} kN below −Q {:.2} ms; hertz max {:.1} kN loss {:.2} ms",
            lin.max_n * 1e-3,
            lin.min_n * 1e-3,
            lin.contact_loss_s * 1e3,
            h.max_n * 1e-3,
            h.contact_loss_s * 1e3
        );
    }

    /// Max F, min F and loss time with steps of at most `step_s`.
    fn with_step(e: &Engine, z: &[f64], v: f64, step_s: f64) -> ForceSummary {
        let q = steps_per_interval(0.005 / v, step_s);
        let k = e
            .build_hertz_kernel(0.005 / v, step_s, q * (z.len() - 1) + 1)
            .unwrap();
        summarise(
            &e.solve_with(&k, z).unwrap(),
            e.params().vehicle.wheel_load_n,
        )
    }

    #[test]
    fn max_force_converges_with_the_step() {
        let e = engine();
        let welds = [dip(1e-3, 0.03), dip(0.4e-3, 0.02), dip(0.25e-3, 0.06)];
        for z in &welds {
            for kmh in [140.0, 300.0] {
                let v = kmh / 3.6;
                let fine = with_step(&e, z, v, 2.5e-6);
                for step in [40e-6, 20e-6, 10e-6, 5e-6] {
                    let s = with_step(&e, z, v, step);
                    eprintln!(
                        "{kmh} km/h Δt ≤ {:.1} µs: max {:.2} kN ({:+.3} %), min {:.2} kN, loss {:.3} ms (fine {:.3})",
                        step * 1e6,
                        s.max_n * 1e-3,
                        (s.max_n / fine.max_n - 1.0) * 100.0,
                        s.min_n * 1e-3,
                        s.contact_loss_s * 1e3,
                        fine.contact_loss_s * 1e3
                    );
                }
                let s = with_step(&e, z, v, HERTZ_MAX_STEP_S);
                assert!(
                    (s.max_n / fine.max_n - 1.0).abs() < 1e-3,
                    "{kmh}: {} vs {}",
                    s.max_n,
                    fine.max_n
                );
                assert!(
                    (s.contact_loss_s - fine.contact_loss_s).abs()
                        <= 0.02 * fine.contact_loss_s + 1e-6
                );
            }
        }
    }

    #[test]
    fn histories_agree_with_the_summary() {
        let e = engine();
        let z = dip(1e-3, 0.03);
        let v = 300.0 / 3.6;
        let s = e.hertz_summary(&z, 0.005, v).unwrap();
        let h = e
            .time_history_with(&z, 0.005, v, 4001, ContactModel::Hertz)
            .unwrap();
        let max = h.force_n.iter().fold(f64::MIN, |m, &x| m.max(x));
        assert!((max / s.max_n - 1.0).abs() < 0.01, "{max} vs {}", s.max_n);
        // While in contact, F = P(δ₀ + z + w − u) − Q.
        let law = HertzLaw::new(e.params().vehicle.wheel_load_n, e.hertz_stiffness());
        for i in (0..h.t_s.len()).step_by(97) {
            let d = law.delta0 + h.excitation_m[i] + h.rail_m[i] - h.wheel_m[i];
            let f = law.force(d) - law.q_n;
            assert!(
                (f - h.force_n[i]).abs() < 0.02 * law.q_n,
                "{i}: {f} vs {}",
                h.force_n[i]
            );
        }
    }
}
