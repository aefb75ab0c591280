//! The engine's contact force, linear and nonlinear Hertz, against an independent slow
//! time-domain reference: a finite-element rail stepped in time.
//!
//! The reference shares no numerics with `weldforce::model` (which works in the Laplace
//! domain with ramp kernels); it only reads the parameters and `ModelParams::hertz_stiffness`.
//! Choices, and why:
//! - Rail: Euler–Bernoulli beam of Hermite cubic elements (nodes carry w, θ), consistent
//!   mass, a node under the wheel at x = 0, free ends. Cubic Hermite elements converge at
//!   fourth order in kh; the P1 waves (≈ 1 kHz, wavelength ≈ 1.3 m) get 25 elements per
//!   wavelength at h = 50 mm.
//! - Support: Galerkin layers (k·∫NᵀN): the single layer k_f + c_f·∂t to ground, or two
//!   layers where the smeared sleepers are a second displacement field (same Hermite
//!   interpolation, no stiffness along the rail) between pad (k_p, c_p) and ballast (k_b, c_b).
//! - Radiation: the infinite rail is cut past a clean zone of 8 m by a sponge of 16 m of
//!   mass-proportional damping α(x)·ρA rising as s² (smooth, so its gradient reflects
//!   little) to 8000 1/s. The fast (kHz) waves cross the sponge in a few ms, so what matters
//!   is α·length: 8 m at 4000 1/s let them come back and moved a late maximum at 140 km/h by
//!   1.4 %; 16 m at 8000 1/s agrees with 48 m at 4000 1/s to 0.005 %. The undamped 44 Hz
//!   wheel-on-track mode lies below cut-on and is evanescent (decay ≈ 1.3 /m), so the
//!   sponge, e^(−10) away, does not damp its ringing.
//! - Time: Newmark average acceleration (trapezoidal rule: unconditionally stable, no
//!   numerical damping, period error (ωΔt)²/12 ≈ 5·10⁻⁵ at 1 kHz and Δt = 4 µs), with Δt an
//!   integer fraction of τ = Δx/V so that every kink of the piecewise-linear excitation lies
//!   on a step.
//! - Contact: the effective matrix K + (2/Δt)C + (4/Δt²)M is constant, so it is factored once
//!   (banded Cholesky); each step's response is affine in the contact force,
//!   x = x_free + F·g, and so is the wheel's, which leaves one scalar equation per step:
//!   solved directly for the linear spring, by Newton on the compression δ (monotone from
//!   above: ψ(δ) = δ + a·C_H·δ^{3/2} − D is increasing and convex) for Hertz.
//! - Summary: extremes of the step values, refined by a parabola where no kink lies at the
//!   extreme; contact-loss time from the linearly interpolated sign changes of δ (Hertz) or
//!   of F + Q (linear, the engine's definition).
//!
//! Convergence (test `reference_is_converged`) halves Δt, halves h and doubles the clean
//! zone and the sponge, and bounds how far the reference moves.

use rayon::prelude::*;
use std::sync::OnceLock;
use weldforce::model::{Engine, ForceSummary, ModelParams, RailPreset, TrackPreset};

/// Sample spacing of every excitation (m): on the engine's interval grid exactly.
const DX_M: f64 = 0.005;

/// The contact law of a reference run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Law {
    /// F = k_H·(δ − δ0), bilateral.
    Linear,
    /// P = C_H·δ^{3/2} for δ > 0, else 0.
    Hertz,
}

/// Discretisation of the reference.
#[derive(Clone, Copy, Debug)]
struct Disc {
    /// Element length (m).
    element_m: f64,
    /// Largest time step (s); the step used is τ divided by an integer.
    step_s: f64,
    /// Undamped rail on each side of the wheel before the sponge starts (m).
    clean_m: f64,
    /// Sponge length on each side (m).
    sponge_m: f64,
    /// Mass-proportional damping rate at the rail ends (1/s).
    sponge_rate_per_s: f64,
}

/// The discretisation the comparisons use.
const BASE: Disc = Disc {
    element_m: 0.05,
    step_s: 4e-6,
    clean_m: 8.0,
    sponge_m: 16.0,
    sponge_rate_per_s: 8000.0,
};

/// A symmetric band matrix, lower band stored by rows: entry (i, j), 0 ≤ i − j ≤ b, at
/// `a[i·(b+1) + i − j]`.
struct Band {
    n: usize,
    b: usize,
    a: Vec<f64>,
}

impl Band {
    /// An n×n zero matrix of half-bandwidth b.
    fn zeros(n: usize, b: usize) -> Self {
        Self {
            n,
            b,
            a: vec![0.0; n * (b + 1)],
        }
    }

    /// Adds v at (i, j) of the full matrix; the upper triangle is implied, so only i ≥ j is
    /// stored (looping over a whole symmetric element matrix then adds each entry once).
    fn add(&mut self, i: usize, j: usize, v: f64) {
        if i >= j {
            assert!(i - j <= self.b, "({i}, {j}) outside the band");
            self.a[i * (self.b + 1) + i - j] += v;
        }
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i * (self.b + 1) + i - j]
    }

    /// y += A·x.
    fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        let w = self.b + 1;
        for i in 0..self.n {
            let row = &self.a[i * w..(i + 1) * w];
            let mut s = row[0] * x[i];
            let xi = x[i];
            for (d, &aij) in row.iter().enumerate().skip(1).take(i.min(self.b)) {
                let j = i - d;
                s += aij * x[j];
                y[j] += aij * xi;
            }
            y[i] += s;
        }
    }

    /// A + α·B + β·C (same shape).
    fn combine(a: &Band, alpha: f64, b: &Band, beta: f64, c: &Band) -> Band {
        let mut out = Band::zeros(a.n, a.b);
        for (k, o) in out.a.iter_mut().enumerate() {
            *o = a.a[k] + alpha * b.a[k] + beta * c.a[k];
        }
        out
    }

    /// The Cholesky factor L (A = L·Lᵀ) in the same storage, with 1/L_ii aside.
    fn cholesky(mut self) -> Factor {
        let (n, b) = (self.n, self.b);
        let mut inv = vec![0.0; n];
        for i in 0..n {
            let lo = i.saturating_sub(b);
            for j in lo..=i {
                let mut s = self.at(i, j);
                for k in lo..j {
                    s -= self.at(i, k) * self.at(j, k);
                }
                let v = if i == j {
                    assert!(s > 0.0, "effective matrix not positive definite at {i}");
                    inv[i] = 1.0 / s.sqrt();
                    s.sqrt()
                } else {
                    s * inv[j]
                };
                self.a[i * (b + 1) + i - j] = v;
            }
        }
        Factor { l: self, inv }
    }
}

/// A banded Cholesky factor.
struct Factor {
    l: Band,
    inv: Vec<f64>,
}

impl Factor {
    /// Solves L·Lᵀ·x = r in place, both sweeps along the stored rows.
    fn solve(&self, r: &mut [f64]) {
        let (n, b, w) = (self.l.n, self.l.b, self.l.b + 1);
        let a = &self.l.a;
        for i in 0..n {
            let row = &a[i * w..(i + 1) * w];
            let mut s = r[i];
            for d in 1..=i.min(b) {
                s -= row[d] * r[i - d];
            }
            r[i] = s * self.inv[i];
        }
        for i in (0..n).rev() {
            let row = &a[i * w..(i + 1) * w];
            let xi = r[i] * self.inv[i];
            r[i] = xi;
            for d in 1..=i.min(b) {
                r[i - d] -= row[d] * xi;
            }
        }
    }
}

/// The assembled track: mass, damping and stiffness, and the rail DOF under the wheel.
struct Track {
    m: Band,
    c: Band,
    k: Band,
    contact: usize,
}

/// Hermite beam stiffness ∫N''ᵀN'' for an element of length h (times EI gives K_e).
fn bending(h: f64) -> [[f64; 4]; 4] {
    let s = 1.0 / (h * h * h);
    let (a, b, c, d) = (12.0 * s, 6.0 * h * s, 4.0 * h * h * s, 2.0 * h * h * s);
    [[a, b, -a, b], [b, c, -b, d], [-a, -b, a, -b], [b, d, -b, c]]
}

/// Hermite consistent matrix ∫NᵀN for an element of length h (times ρA gives M_e).
fn overlap(h: f64) -> [[f64; 4]; 4] {
    let s = h / 420.0;
    [
        [156.0 * s, 22.0 * h * s, 54.0 * s, -13.0 * h * s],
        [
            22.0 * h * s,
            4.0 * h * h * s,
            13.0 * h * s,
            -3.0 * h * h * s,
        ],
        [54.0 * s, 13.0 * h * s, 156.0 * s, -22.0 * h * s],
        [
            -13.0 * h * s,
            -3.0 * h * h * s,
            -22.0 * h * s,
            4.0 * h * h * s,
        ],
    ]
}

/// Assembles the finite rail and its support for `p` with discretisation `d`.
fn assemble(p: &ModelParams, d: &Disc) -> Track {
    let t = &p.track;
    let half = d.clean_m + d.sponge_m;
    let ne_half = (half / d.element_m).round() as usize;
    let h = half / ne_half as f64;
    let ne = 2 * ne_half;
    let two = t.sleeper_mass_kg_per_m > 0.0;
    // Node DOFs: rail (w, θ), then sleeper field (v, ψ) for two layers.
    let per = if two { 4 } else { 2 };
    let n = (ne + 1) * per;
    let b = 2 * per - 1;
    let (mut m, mut c, mut k) = (Band::zeros(n, b), Band::zeros(n, b), Band::zeros(n, b));
    let kb = bending(h);
    let nn = overlap(h);
    let (ei, rho_a) = (t.bending_stiffness_n_m2, t.rail_mass_kg_per_m);
    let (kp, cp) = (t.support_stiffness_n_per_m2, t.support_damping_n_s_per_m2);
    for e in 0..ne {
        let xm = -half + (e as f64 + 0.5) * h;
        let s = ((xm.abs() - d.clean_m) / d.sponge_m).clamp(0.0, 1.0);
        let alpha = d.sponge_rate_per_s * s * s;
        let rail = [e * per, e * per + 1, (e + 1) * per, (e + 1) * per + 1];
        for i in 0..4 {
            for j in 0..4 {
                let o = nn[i][j];
                k.add(rail[i], rail[j], ei * kb[i][j] + kp * o);
                m.add(rail[i], rail[j], rho_a * o);
                c.add(rail[i], rail[j], (cp + alpha * rho_a) * o);
            }
        }
        if two {
            let sl = rail.map(|i| i + 2);
            let (ms, kbal, cbal) = (
                t.sleeper_mass_kg_per_m,
                t.ballast_stiffness_n_per_m2,
                t.ballast_damping_n_s_per_m2,
            );
            for i in 0..4 {
                for j in 0..4 {
                    let o = nn[i][j];
                    // Both off-diagonal blocks of the element matrix are visited; `add`
                    // keeps the entries of the lower triangle, each once.
                    k.add(sl[i], rail[j], -kp * o);
                    k.add(rail[i], sl[j], -kp * o);
                    c.add(sl[i], rail[j], -cp * o);
                    c.add(rail[i], sl[j], -cp * o);
                    k.add(sl[i], sl[j], (kp + kbal) * o);
                    c.add(sl[i], sl[j], (cp + cbal) * o);
                    m.add(sl[i], sl[j], ms * o);
                }
            }
        }
    }
    Track {
        m,
        c,
        k,
        contact: ne_half * per,
    }
}

/// What one reference run gives: the engine's summary quantities (SI).
#[derive(Clone, Copy, Debug)]
struct Outcome {
    /// Largest dynamic force F (N).
    max_n: f64,
    /// Its time (s).
    time_of_max_s: f64,
    /// Smallest dynamic force (N); −Q while the wheel is off the rail (Hertz).
    min_n: f64,
    /// Its time (s).
    time_of_min_s: f64,
    /// Time without contact (s): P = 0 (Hertz) or F < −Q (linear).
    contact_loss_s: f64,
}

/// Height (m) at step `i` of `sub` steps per sample interval: z_k − z_0 interpolated.
fn excitation(z: &[f64], i: usize, sub: usize) -> f64 {
    let k = i / sub;
    if k + 1 >= z.len() {
        return z[z.len() - 1] - z[0];
    }
    let f = (i % sub) as f64 / sub as f64;
    z[k] + f * (z[k + 1] - z[k]) - z[0]
}

/// The extreme of `f` at index `i` refined by a parabola through its neighbours, unless a
/// kink of the excitation (every `sub` steps) lies on it or it is an end point.
fn refine(f: &[f64], i: usize, sub: usize, dt: f64) -> (f64, f64) {
    let t = i as f64 * dt;
    if i == 0 || i + 1 >= f.len() || i.is_multiple_of(sub) {
        return (f[i], t);
    }
    let (a, b, c) = (f[i - 1], f[i], f[i + 1]);
    let curv = a - 2.0 * b + c;
    if curv == 0.0 {
        return (b, t);
    }
    let off = (0.5 * (a - c) / curv).clamp(-0.5, 0.5);
    (b - 0.25 * (a - c) * off, t + off * dt)
}

/// The reference: heights `z_m` (m) at [`DX_M`] passed at `v` m/s with contact law `law`.
fn simulate(p: &ModelParams, z_m: &[f64], v: f64, law: Law, d: &Disc) -> Outcome {
    let track = assemble(p, d);
    let tau = DX_M / v;
    let sub = ((tau / d.step_s) - 1e-9).ceil().max(1.0) as usize;
    let dt = tau / sub as f64;
    let (a0, a1, a2) = (4.0 / (dt * dt), 2.0 / dt, 4.0 / dt);
    let keff = Band::combine(&track.k, a1, &track.c, a0, &track.m).cholesky();
    let n = track.m.n;
    let cdof = track.contact;
    // Response to a unit upward contact force on the wheel, i.e. −1 on the rail.
    let mut g = vec![0.0; n];
    g[cdof] = -1.0;
    keff.solve(&mut g);
    let rail_compliance = -g[cdof];
    let (mw, k1) = (p.vehicle.wheel_mass_kg, p.vehicle.primary_stiffness_n_per_m);
    let wheel_compliance = 1.0 / (k1 + a0 * mw);
    let compliance = rail_compliance + wheel_compliance;
    let kh = p.hertz_stiffness();
    let q = p.vehicle.wheel_load_n;
    let delta0 = 1.5 * q / kh;
    let ch = q / delta0.powf(1.5);

    let steps = (z_m.len() - 1) * sub;
    let (mut x, mut vel, mut acc) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut u, mut ud, mut udd) = (0.0f64, 0.0f64, 0.0f64);
    let mut rhs = vec![0.0; n];
    let mut tmp = vec![0.0; n];
    let mut force = Vec::with_capacity(steps + 1);
    // Positive while in contact: δ for Hertz, F + Q for the linear law (the engine's measure).
    let mut gap = Vec::with_capacity(steps + 1);
    force.push(0.0);
    gap.push(match law {
        Law::Linear => q,
        Law::Hertz => delta0,
    });
    for i in 1..=steps {
        for j in 0..n {
            tmp[j] = a0 * x[j] + a2 * vel[j] + acc[j];
            rhs[j] = 0.0;
        }
        track.m.mul_add(&tmp, &mut rhs);
        for j in 0..n {
            tmp[j] = a1 * x[j] + vel[j];
        }
        track.c.mul_add(&tmp, &mut rhs);
        keff.solve(&mut rhs);
        let u_free = wheel_compliance * mw * (a0 * u + a2 * ud + udd);
        // Compression deviation without contact force this step; the force removes a·F.
        let e = excitation(z_m, i, sub) + rhs[cdof] - u_free;
        let (f, open) = match law {
            Law::Linear => {
                let f = kh * e / (1.0 + kh * compliance);
                (f, f + q)
            }
            Law::Hertz => {
                let big_d = delta0 + e + compliance * q;
                if big_d <= 0.0 {
                    (-q, big_d)
                } else {
                    let mut delta = big_d;
                    for _ in 0..100 {
                        let r = delta.sqrt();
                        let psi = delta + compliance * ch * delta * r - big_d;
                        let step = psi / (1.0 + 1.5 * compliance * ch * r);
                        delta -= step;
                        if step.abs() <= 1e-15 * big_d {
                            break;
                        }
                    }
                    (ch * delta.powf(1.5) - q, delta)
                }
            }
        };
        force.push(f);
        gap.push(open);
        for j in 0..n {
            let xn = rhs[j] + f * g[j];
            let an = a0 * (xn - x[j]) - a2 * vel[j] - acc[j];
            vel[j] += 0.5 * dt * (acc[j] + an);
            acc[j] = an;
            x[j] = xn;
        }
        let un = u_free + wheel_compliance * f;
        let udn = a0 * (un - u) - a2 * ud - udd;
        ud += 0.5 * dt * (udd + udn);
        udd = udn;
        u = un;
    }
    let imax = (0..force.len())
        .max_by(|&a, &b| force[a].total_cmp(&force[b]))
        .unwrap_or(0);
    let imin = (0..force.len())
        .min_by(|&a, &b| force[a].total_cmp(&force[b]))
        .unwrap_or(0);
    let (max_n, time_of_max_s) = refine(&force, imax, sub, dt);
    let neg: Vec<f64> = force.iter().map(|f| -f).collect();
    let (nmin, time_of_min_s) = refine(&neg, imin, sub, dt);
    let mut min_n = -nmin;
    if law == Law::Hertz {
        min_n = min_n.max(-q);
    }
    let contact_loss_s = gap
        .windows(2)
        .map(|w| {
            let (lo, hi) = (w[0].min(w[1]), w[0].max(w[1]));
            if hi <= 0.0 {
                dt
            } else if lo >= 0.0 {
                0.0
            } else {
                dt * -lo / (hi - lo)
            }
        })
        .sum();
    Outcome {
        max_n,
        time_of_max_s,
        min_n,
        time_of_min_s,
        contact_loss_s,
    }
}

/// A Gaussian bump (a > 0, m) or dip (a < 0) of half-width `w_m` at the centre of a 1 m
/// record at 5 mm.
fn gaussian(a_m: f64, w_m: f64) -> Vec<f64> {
    (0..201)
        .map(|i| {
            let x = i as f64 * DX_M - 0.5;
            a_m * (-(x / w_m).powi(2)).exp()
        })
        .collect()
}

/// A single ramp: flat for `lead_m`, then slope `theta` (rad, negative = down) over
/// `basis_m`, then flat, `total_m` long, at 5 mm.
fn ramp(theta: f64, lead_m: f64, basis_m: f64, total_m: f64) -> Vec<f64> {
    let n = (total_m / DX_M).round() as usize + 1;
    (0..n)
        .map(|i| theta * (i as f64 * DX_M - lead_m).clamp(0.0, basis_m))
        .collect()
}

/// Synthetic weld `index` (< 300) of `weldforce::synth::profiles(2008, ·)`, 5-point running
/// mean over its valid window (the analysis' contact-patch filter), in m.
fn synthetic(index: usize) -> Vec<f64> {
    static LIST: OnceLock<Vec<weldforce::geometry::Profile>> = OnceLock::new();
    let list = LIST.get_or_init(|| weldforce::synth::profiles(2008, 300));
    let p = &list[index];
    assert_eq!(p.dx_mm, 5.0, "synthetic profiles are at 5 mm");
    weldforce::geometry::smooth(&p.z_mm, 5)
        .iter()
        .map(|z| z * 1e-3)
        .collect()
}

/// The paper's vehicle and 54E1 rail on the named track preset's support.
fn preset(name: &str) -> ModelParams {
    let preset: TrackPreset = name.parse().expect("known preset");
    let mut p = ModelParams::default();
    p.track = preset.apply(p.track);
    p
}

/// The ballasted-concrete preset: damped pad, sleeper mass, damped ballast.
fn ballasted() -> ModelParams {
    preset("ballasted-concrete")
}

/// Relative difference of `a` from the engine's `e` (in %).
fn rel(a: f64, e: f64) -> f64 {
    100.0 * (a - e) / e.abs().max(1e-300)
}

/// One comparison: a parameter set, an excitation and a speed.
struct Case {
    name: String,
    params: ModelParams,
    z_m: Vec<f64>,
    speed_kmh: f64,
}

/// A [`Case`] (speed in km/h).
fn case(name: &str, params: ModelParams, z_m: Vec<f64>, speed_kmh: f64) -> Case {
    Case {
        name: name.to_string(),
        params,
        z_m,
        speed_kmh,
    }
}

/// The engine's and the reference's results of every case (in parallel, order kept).
fn run(cases: &[Case], law: Law) -> Vec<(ForceSummary, Outcome)> {
    cases
        .par_iter()
        .map(|c| {
            let v = c.speed_kmh / 3.6;
            let engine = Engine::new(c.params).expect("valid parameters");
            let e = match law {
                Law::Linear => engine.force_summary(&c.z_m, DX_M, v),
                Law::Hertz => engine.hertz_summary(&c.z_m, DX_M, v),
            }
            .expect("engine computes");
            (e, simulate(&c.params, &c.z_m, v, law, &BASE))
        })
        .collect()
}

/// Appends one formatted line to a table that is printed at once (tests run in parallel).
macro_rules! row {
    ($table:expr, $($arg:tt)*) => {{
        $table.push_str(&format!($($arg)*));
        $table.push('\n');
    }};
}

#[test]
fn linear_reference_matches_force_summary() {
    let paper = ModelParams::default();
    let e60 = ModelParams::with_rail(RailPreset::E60E1);
    let bal = ballasted();
    let cases = [
        case(
            "paper, dip 0.1 mm / 40 mm",
            paper,
            gaussian(-1e-4, 0.04),
            80.0,
        ),
        case(
            "paper, peak 0.1 mm / 30 mm",
            paper,
            gaussian(1e-4, 0.03),
            140.0,
        ),
        case("paper, synthetic 5", paper, synthetic(5), 200.0),
        case("paper, synthetic 3", paper, synthetic(3), 300.0),
        case("60E1, synthetic 3", e60, synthetic(3), 80.0),
        case("60E1, synthetic 3", e60, synthetic(3), 140.0),
        case(
            "60E1, dip 0.2 mm / 30 mm",
            e60,
            gaussian(-2e-4, 0.03),
            300.0,
        ),
        case("slab, synthetic 5", preset("slab"), synthetic(5), 200.0),
        case("ballasted, synthetic 5", bal, synthetic(5), 80.0),
        case(
            "ballasted, ramp 2 mrad / 25 mm",
            bal,
            ramp(2e-3, 0.2, 0.025, 0.6),
            140.0,
        ),
        case(
            "ballasted, dip 0.1 mm / 40 mm",
            bal,
            gaussian(-1e-4, 0.04),
            200.0,
        ),
        case("ballasted, synthetic 171", bal, synthetic(171), 300.0),
    ];
    let results = run(&cases, Law::Linear);
    let mut table = String::new();
    row!(
        table,
        "linear law: engine force_summary vs FE reference (kN; error of the reference)"
    );
    row!(
        table,
        "{:34} {:>5} | {:>8} {:>8} {:>7} | {:>8} {:>8} {:>7} | {:>7} {:>7} {:>7} {:>7}",
        "case",
        "km/h",
        "max eng",
        "max ref",
        "err %",
        "min eng",
        "min ref",
        "err %",
        "tmax e",
        "tmax r",
        "tmin e",
        "tmin r"
    );
    let mut worst: f64 = 0.0;
    let mut failures = Vec::new();
    for (c, (e, r)) in cases.iter().zip(&results) {
        let (dmax, dmin) = (rel(r.max_n, e.max_n), rel(r.min_n, e.min_n));
        row!(table,
            "{:34} {:5.0} | {:8.2} {:8.2} {:+7.3} | {:8.2} {:8.2} {:+7.3} | {:7.3} {:7.3} {:7.3} {:7.3}",
            c.name,
            c.speed_kmh,
            e.max_n / 1e3,
            r.max_n / 1e3,
            dmax,
            e.min_n / 1e3,
            r.min_n / 1e3,
            dmin,
            e.time_of_max_s * 1e3,
            r.time_of_max_s * 1e3,
            e.time_of_min_s * 1e3,
            r.time_of_min_s * 1e3
        );
        worst = worst.max(dmax.abs()).max(dmin.abs());
        if dmax.abs() > 0.5 || dmin.abs() > 0.5 {
            failures.push(format!("{} at {} km/h", c.name, c.speed_kmh));
        }
    }
    row!(table, "worst: {worst:.3} %");
    eprint!("{table}");
    assert!(failures.is_empty(), "off by more than 0.5 %: {failures:?}");
}

#[test]
fn hertz_reference_matches_hertz_summary() {
    let paper = ModelParams::default();
    let bal = ballasted();
    let q = paper.vehicle.wheel_load_n;
    // Welds that lose contact (all well beyond the linear law's validity), then welds that
    // do not: synthetic 123 at 300 km/h goes below −Q with the linear law but keeps contact.
    let cases = [
        case("paper, synthetic 152", paper, synthetic(152), 300.0),
        case("paper, synthetic 211", paper, synthetic(211), 200.0),
        case(
            "paper, peak 0.3 mm / 25 mm",
            paper,
            gaussian(3e-4, 0.025),
            300.0,
        ),
        case(
            "paper, ramp -10 mrad / 25 mm",
            paper,
            ramp(-1e-2, 0.2, 0.025, 0.6),
            300.0,
        ),
        case("ballasted, synthetic 171", bal, synthetic(171), 200.0),
        case("ballasted, synthetic 156", bal, synthetic(156), 300.0),
        case(
            "ballasted, ramp -10 mrad / 25 mm",
            bal,
            ramp(-1e-2, 0.2, 0.025, 0.6),
            300.0,
        ),
        case("paper, synthetic 123", paper, synthetic(123), 300.0),
        case(
            "paper, dip 0.1 mm / 40 mm",
            paper,
            gaussian(-1e-4, 0.04),
            200.0,
        ),
        case(
            "ballasted, peak 0.3 mm / 25 mm",
            bal,
            gaussian(3e-4, 0.025),
            300.0,
        ),
    ];
    let results = run(&cases, Law::Hertz);
    let mut table = String::new();
    row!(
        table,
        "Hertz law: engine hertz_summary vs FE reference (kN, ms; error of the reference)"
    );
    row!(
        table,
        "{:34} {:>5} | {:>8} {:>8} {:>7} | {:>8} {:>8} | {:>7} {:>7} {:>7} | {:>7} {:>7}",
        "case",
        "km/h",
        "max eng",
        "max ref",
        "err %",
        "min eng",
        "min ref",
        "loss e",
        "loss r",
        "err %",
        "tmax e",
        "tmax r"
    );
    let mut failures = Vec::new();
    let mut losing = 0;
    for (c, (e, r)) in cases.iter().zip(&results) {
        let dmax = rel(r.max_n, e.max_n);
        let dloss = if e.contact_loss_s > 0.0 {
            rel(r.contact_loss_s, e.contact_loss_s)
        } else {
            0.0
        };
        row!(table,
            "{:34} {:5.0} | {:8.2} {:8.2} {:+7.3} | {:8.2} {:8.2} | {:7.4} {:7.4} {:+7.2} | {:7.3} {:7.3}",
            c.name,
            c.speed_kmh,
            e.max_n / 1e3,
            r.max_n / 1e3,
            dmax,
            e.min_n / 1e3,
            r.min_n / 1e3,
            e.contact_loss_s * 1e3,
            r.contact_loss_s * 1e3,
            dloss,
            e.time_of_max_s * 1e3,
            r.time_of_max_s * 1e3
        );
        let loses = e.contact_loss_s > 0.0 || r.contact_loss_s > 0.0;
        if loses {
            losing += 1;
        }
        // Without loss both must report exactly none; with loss the durations within 10 %,
        // and the minimum is −Q in both (the wheel is in the air).
        let ok = dmax.abs() <= 1.0
            && if loses {
                dloss.abs() <= 10.0
                    && e.contact_loss_s > 0.0
                    && r.contact_loss_s > 0.0
                    && (e.min_n + q).abs() < 1e-6 * q
            } else {
                e.contact_loss_s == 0.0 && r.contact_loss_s == 0.0
            };
        if !ok {
            failures.push(format!("{} at {} km/h", c.name, c.speed_kmh));
        }
    }
    eprint!("{table}");
    assert!(losing >= 4, "only {losing} cases lose contact");
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}

#[test]
fn reference_is_converged() {
    let paper = ModelParams::default();
    let e60 = ModelParams::with_rail(RailPreset::E60E1);
    let bal = ballasted();
    // A late maximum after a long window (the sponge's test), and two losses of contact.
    let cases = [
        (
            case("60E1, synthetic 3", e60, synthetic(3), 80.0),
            Law::Linear,
        ),
        (
            case("paper, synthetic 152", paper, synthetic(152), 300.0),
            Law::Hertz,
        ),
        (
            case("ballasted, synthetic 171", bal, synthetic(171), 200.0),
            Law::Hertz,
        ),
    ];
    let variants = [
        ("base", BASE),
        (
            "dt / 2",
            Disc {
                step_s: BASE.step_s / 2.0,
                ..BASE
            },
        ),
        (
            "h / 2",
            Disc {
                element_m: BASE.element_m / 2.0,
                ..BASE
            },
        ),
        (
            "rail and sponge x 2",
            Disc {
                clean_m: 2.0 * BASE.clean_m,
                sponge_m: 2.0 * BASE.sponge_m,
                ..BASE
            },
        ),
    ];
    let jobs: Vec<(usize, usize)> = (0..cases.len())
        .flat_map(|c| (0..variants.len()).map(move |v| (c, v)))
        .collect();
    let out: Vec<Outcome> = jobs
        .par_iter()
        .map(|&(ci, vi)| {
            let (c, law) = &cases[ci];
            simulate(&c.params, &c.z_m, c.speed_kmh / 3.6, *law, &variants[vi].1)
        })
        .collect();
    let mut table = String::new();
    row!(
        table,
        "reference convergence: change from the base discretisation ({BASE:?})"
    );
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for (ci, (c, law)) in cases.iter().enumerate() {
        let base = out[ci * variants.len()];
        for (vi, (vname, _)) in variants.iter().enumerate().skip(1) {
            let o = out[ci * variants.len() + vi];
            let dmax = rel(o.max_n, base.max_n);
            let dmin = rel(o.min_n, base.min_n);
            let dloss = if base.contact_loss_s > 0.0 {
                rel(o.contact_loss_s, base.contact_loss_s)
            } else {
                0.0
            };
            row!(table,
                "{:26} {:4.0} km/h {:?} {:20}: max {:+.4} %, min {:+.4} %, loss {:+.3} % (base max {:.2} kN, loss {:.4} ms)",
                c.name,
                c.speed_kmh,
                law,
                vname,
                dmax,
                dmin,
                dloss,
                base.max_n / 1e3,
                base.contact_loss_s * 1e3
            );
            worst = (
                worst.0.max(dmax.abs()),
                worst.1.max(dmin.abs()),
                worst.2.max(dloss.abs()),
            );
        }
    }
    row!(
        table,
        "worst change: max {:.4} %, min {:.4} %, loss {:.3} %",
        worst.0,
        worst.1,
        worst.2
    );
    eprint!("{table}");
    // A tenth of the comparison tolerances (0.5 % linear, 1 % Hertz max, 10 % loss).
    assert!(worst.0 < 0.05 && worst.1 < 0.05, "{worst:?}");
    assert!(worst.2 < 1.0, "{worst:?}");
}
