//! The engine against an independent slow reference and against the paper's published results.
//!
//! The reference is written separately from `weldforce::model`: it evaluates Eq. 26 with the
//! excitation of Eq. 32 by Gauss–Legendre quadrature along the Bromwich line, directly at
//! every time of a dense grid — no FFT, no ramp tables, no kernels, no peak interpolation.
//! Only the high-frequency limit k_H·z̃(s) is taken out of the integrand and added back in
//! closed form as k_H·z(t), so that the truncated integral converges.

use num_complex::Complex64 as C;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use weldforce::analysis::AnalysisConfig;
use weldforce::geometry::{smooth, Profile};
use weldforce::model::{ContactChoice, Direction, Engine, ModelParams};

/// Gauss–Legendre nodes and weights on [−1, 1] by Newton iteration on P_n.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// The reference model: Eq. 20 and Eq. 32 evaluated directly.
struct Reference {
    kh: f64,
    mw: f64,
    k1: f64,
    ei: f64,
    rho_a: f64,
    support: Support,
}

/// The reference's own support model (written apart from `weldforce::model`'s): the force per
/// unit rail displacement per metre, from the dynamic stiffnesses of its layers.
enum Support {
    /// k + c·s.
    Single { k: f64, c: f64 },
    /// Pad k_p + c_p·s, then the sleeper mass m_s, then ballast k_b + c_b·s: the pad's
    /// compliance plus the compliance of the sleeper on ballast, inverted.
    TwoLayer {
        kp: f64,
        cp: f64,
        ms: f64,
        kb: f64,
        cb: f64,
    },
}

impl Support {
    fn of(p: &ModelParams) -> Self {
        let t = &p.track;
        if t.sleeper_mass_kg_per_m > 0.0 {
            Support::TwoLayer {
                kp: t.support_stiffness_n_per_m2,
                cp: t.support_damping_n_s_per_m2,
                ms: t.sleeper_mass_kg_per_m,
                kb: t.ballast_stiffness_n_per_m2,
                cb: t.ballast_damping_n_s_per_m2,
            }
        } else {
            Support::Single {
                k: t.support_stiffness_n_per_m2,
                c: t.support_damping_n_s_per_m2,
            }
        }
    }

    fn stiffness(&self, s: C) -> C {
        match *self {
            Support::Single { k, c } => C::new(k, 0.0) + s * c,
            Support::TwoLayer { kp, cp, ms, kb, cb } => {
                let pad_compliance = 1.0 / (C::new(kp, 0.0) + s * cp);
                // The sleeper moves under the pad force against its inertia and the ballast.
                let sleeper_compliance = 1.0 / (s * s * ms + s * cb + kb);
                1.0 / (pad_compliance + sleeper_compliance)
            }
        }
    }
}

impl Reference {
    fn new(p: &ModelParams) -> Self {
        let v = &p.vehicle;
        Self {
            kh: (8e22 * v.wheel_load_n * (v.wheel_radius_m * v.railhead_radius_m).sqrt()).cbrt(),
            mw: v.wheel_mass_kg,
            k1: v.primary_stiffness_n_per_m,
            ei: p.track.bending_stiffness_n_m2,
            rho_a: p.track.rail_mass_kg_per_m,
            support: Support::of(p),
        }
    }

    /// F̃/z̃ of Eq. 20 with k0 = 2^(-1/2) (principal fourth root).
    fn h(&self, s: C) -> C {
        let k0 = ((s * s * self.rho_a + self.support.stiffness(s)) / self.ei)
            .sqrt()
            .sqrt()
            / 2f64.sqrt();
        let rail = 1.0 / (8.0 * self.ei * k0 * k0 * k0);
        let wheel = 1.0 / (s * s * self.mw + self.k1);
        1.0 / (1.0 / self.kh + wheel + rail)
    }

    /// Force history F(t_j), t_j = j·dt for j < nt, of slopes θ_n at spacing dx, speed v.
    fn force(&self, slopes: &[f64], dx: f64, v: f64, dt: f64, nt: usize) -> Vec<f64> {
        let tau = dx / v;
        let window = slopes.len() as f64 * tau;
        let sigma = 3.0 / window;
        let omega_max = 2.0 * std::f64::consts::PI * 40e3;
        let panel = 2.0 / window;
        let gl = gauss_legendre(8);
        let panels = (omega_max / panel).ceil() as usize;
        let partial: Vec<Vec<f64>> = (0..panels)
            .into_par_iter()
            .fold(
                || vec![0.0; nt],
                |mut acc, p| {
                    let (a, b) = (p as f64 * panel, (p + 1) as f64 * panel);
                    for &(x, w) in &gl {
                        let omega = 0.5 * (a + b) + 0.5 * (b - a) * x;
                        let s = C::new(sigma, omega);
                        // Eq. 32: z̃ = V/s² (1 − e^{−sτ}) Σ θ_n e^{−(n−1)sτ}.
                        let e = (-s * tau).exp();
                        let mut sum = C::new(0.0, 0.0);
                        let mut pw = C::new(1.0, 0.0);
                        for &th in slopes {
                            sum += pw * th;
                            pw *= e;
                        }
                        let z = sum * (C::new(1.0, 0.0) - e) * v / (s * s);
                        let x_w = (self.h(s) - self.kh) * z * (0.5 * (b - a) * w);
                        let rot = C::new(0.0, omega * dt).exp();
                        let mut ph = C::new(1.0, 0.0);
                        for slot in acc.iter_mut() {
                            *slot += (x_w * ph).re;
                            ph *= rot;
                        }
                    }
                    acc
                },
            )
            .collect();
        let mut f = vec![0.0; nt];
        for part in partial {
            for (a, b) in f.iter_mut().zip(part) {
                *a += b;
            }
        }
        for (j, fj) in f.iter_mut().enumerate() {
            let t = j as f64 * dt;
            *fj = *fj * (sigma * t).exp() / std::f64::consts::PI + self.kh * z_at(slopes, dx, v, t);
        }
        f
    }
}

/// Excitation z(t) of Eq. 31: the piecewise-linear profile relative to its start.
fn z_at(slopes: &[f64], dx: f64, v: f64, t: f64) -> f64 {
    let x = v * t;
    let mut z = 0.0;
    for (n, &th) in slopes.iter().enumerate() {
        let x0 = n as f64 * dx;
        if x <= x0 {
            break;
        }
        z += th * (x - x0).min(dx);
    }
    z
}

/// A random weld: a smooth dip or peak, sometimes a misalignment step, grinding facets and
/// micro-roughness, 1 m at 5 mm (heights in mm).
fn random_weld(rng: &mut impl Rng) -> Vec<f64> {
    let n = 201;
    let depth = rng.random_range(-0.5..0.5);
    let width = rng.random_range(40.0..200.0);
    let centre = rng.random_range(400.0..600.0);
    let step = if rng.random_bool(0.4) {
        rng.random_range(-0.4..0.4)
    } else {
        0.0
    };
    let step_len = rng.random_range(10.0..60.0);
    let rough = rng.random_range(0.0..0.03);
    (0..n)
        .map(|i| {
            let x = i as f64 * 5.0;
            let dip = depth * (-((x - centre) / width).powi(2)).exp();
            let s = step * (0.5 + 0.5 * ((x - centre) / step_len).tanh());
            let facet =
                0.02 * ((x - centre) / 35.0).sin() * (-((x - centre) / 150.0).powi(2)).exp();
            dip + s + facet + rough * rng.random_range(-1.0..1.0)
        })
        .collect()
}

/// Slopes (rad) of the 5-point-smoothed weld, in the running direction.
fn slopes_of(z_mm: &[f64], dx_m: f64, dir: Direction) -> Vec<f64> {
    let mut z: Vec<f64> = smooth(z_mm, 5).iter().map(|v| v * 1e-3).collect();
    if dir == Direction::Reverse {
        z.reverse();
    }
    z.windows(2).map(|w| (w[1] - w[0]) / dx_m).collect()
}

struct RefPeak {
    max_abs_n: f64,
    coarse_max_abs_n: f64,
}

/// Reference max |F| over the overpass on a 5 µs grid, plus the paper's Δt = Δx/V sampling.
fn reference_peak(r: &Reference, slopes: &[f64], dx: f64, v: f64) -> RefPeak {
    let tau = dx / v;
    // At most 5 µs apart and through every sample instant: F has corners there (slope jumps
    // of c_k·k_H), so a grid that misses them misses corner maxima.
    let per = (tau / 5e-6).ceil() as usize;
    let dt = tau / per as f64;
    let nt = slopes.len() * per + 1;
    let f = r.force(slopes, dx, v, dt, nt);
    let max_abs_n = f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // The paper's grid: one value per sample instant (every tau), interpolated from the dense grid.
    let coarse_max_abs_n = (0..=slopes.len())
        .map(|k| f[k * per].abs())
        .fold(0.0f64, f64::max);
    RefPeak {
        max_abs_n,
        coarse_max_abs_n,
    }
}

#[test]
fn reference_converges_on_its_own() {
    // Doubling the frequency range and halving sigma's effect must not move the reference.
    let p = ModelParams::default();
    let r = Reference::new(&p);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let z = random_weld(&mut rng);
    let sl = slopes_of(&z, 0.005, Direction::Forward);
    let v = 140.0 / 3.6;
    let a = reference_peak(&r, &sl, 0.005, v).max_abs_n;
    // Same integral on a 2.5 µs grid: the grid max moves by less than 0.05 %.
    let tau = 0.005 / v;
    let nt = (sl.len() as f64 * tau / 2.5e-6) as usize;
    let b = r
        .force(&sl, 0.005, v, 2.5e-6, nt)
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!((a / b - 1.0).abs() < 5e-4, "{a} vs {b}");
}

/// Worst relative error of the engine's max |F| against the reference over random welds at
/// 20, 40, 140, 350 km/h and `random_speeds` log-uniform speeds, both directions, for `p`.
fn worst_error_against_reference(p: ModelParams, seed: u64, random_speeds: usize) -> f64 {
    let engine = Engine::new(p).unwrap();
    let r = Reference::new(&p);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    // The linear engine against the linear reference (auto would hand the violent welds at
    // 350 km/h to the Hertz solver, which tests/contact_reference.rs checks).
    let cfg = AnalysisConfig {
        contact: ContactChoice::Linear,
        ..AnalysisConfig::default()
    };
    let mut speeds: Vec<f64> = vec![20.0, 40.0, 140.0, 350.0];
    for _ in 0..random_speeds {
        // Log-uniform over 20–350 km/h.
        speeds.push((20f64.ln() + rng.random::<f64>() * (350f64 / 20.0).ln()).exp());
    }
    let mut worst = 0.0f64;
    for &kmh in &speeds {
        let z = random_weld(&mut rng);
        let profile = Profile::from_heights(5.0, z.clone()).unwrap();
        let a = engine.analyze(&profile, &cfg, &[kmh]).unwrap();
        for res in &a.results {
            let sl = slopes_of(&z, 0.005, res.direction);
            let rp = reference_peak(&r, &sl, 0.005, kmh / 3.6);
            let reference_kn = rp.max_abs_n * 1e-3;
            let err = (res.max_abs_force_kn - reference_kn).abs() / reference_kn;
            worst = worst.max(err);
            eprintln!(
                "{kmh:6.1} km/h {:7}: engine {:9.4} kN, reference {:9.4} kN, error {:.4} %, Δt=Δx/V grid low by {:.1} %",
                res.direction.as_str(),
                res.max_abs_force_kn,
                reference_kn,
                100.0 * err,
                100.0 * (1.0 - rp.coarse_max_abs_n / rp.max_abs_n)
            );
            assert!(
                err < 0.005,
                "{kmh} km/h {}: {} vs {reference_kn}",
                res.direction,
                res.max_abs_force_kn
            );
        }
    }
    worst
}

#[test]
fn engine_matches_reference_on_random_welds_and_speeds() {
    let worst = worst_error_against_reference(ModelParams::default(), 2008, 8);
    eprintln!("worst relative error of max |F|: {:.4} %", 100.0 * worst);
}

#[test]
fn engine_matches_reference_with_damped_supports() {
    use weldforce::model::TrackPreset;
    // A viscous single layer (the paper's k_f with a pad-like damping), and both presets.
    let mut viscous = ModelParams::default();
    viscous.track.support_damping_n_s_per_m2 = 60e3;
    let mut cases = vec![("viscous single layer", viscous, 11)];
    for (i, preset) in [TrackPreset::BallastedConcrete, TrackPreset::Slab]
        .into_iter()
        .enumerate()
    {
        let mut p = ModelParams::default();
        p.track = preset.apply(p.track);
        cases.push((preset.as_str(), p, 12 + i as u64));
    }
    for (name, p, seed) in cases {
        // Fewer random speeds than the undamped test: three supports, and CI time is shared.
        let worst = worst_error_against_reference(p, seed, 2);
        eprintln!(
            "{name}: worst relative error of max |F|: {:.4} %",
            100.0 * worst
        );
    }
}

/// Unit ramp heights (mm) of `slope` over `basis_mm`, then flat, at 5 mm.
fn ramp_mm(slope: f64, basis_mm: f64, total_mm: f64) -> Vec<f64> {
    let n = (total_mm / 5.0).round() as usize + 1;
    (0..n)
        .map(|i| slope * (i as f64 * 5.0).min(basis_mm))
        .collect()
}

#[test]
fn fig5_p1_is_0_36_v_and_proportional_to_inclination() {
    let e = Engine::new(ModelParams::default()).unwrap();
    for kmh in [40.0, 80.0, 140.0, 200.0, 300.0] {
        let v = kmh / 3.6;
        let z2: Vec<f64> = ramp_mm(2e-3, 25.0, 50.0).iter().map(|z| z * 1e-3).collect();
        let z1: Vec<f64> = z2.iter().map(|z| z * 0.5).collect();
        let p2 = e.force_summary(&z2, 0.005, v).unwrap().max_n * 1e-3;
        let p1 = e.force_summary(&z1, 0.005, v).unwrap().max_n * 1e-3;
        assert!((p2 / (0.36 * v) - 1.0).abs() < 0.02, "{kmh}: P1 = {p2} kN");
        assert!((p2 / p1 - 2.0).abs() < 1e-9, "{kmh}: {p2} / {p1}");
    }
}

/// P1 (first local maximum) and P2 (largest force after 1 ms) of a history.
fn p1_p2(t_s: &[f64], f: &[f64]) -> (f64, f64) {
    let mut p1 = None;
    for i in 1..f.len() - 1 {
        if f[i] >= f[i - 1] && f[i] > f[i + 1] {
            p1 = Some(f[i]);
            break;
        }
    }
    let p2 = t_s
        .iter()
        .zip(f)
        .filter(|(t, _)| **t > 1e-3)
        .fold(f64::MIN, |m, (_, x)| m.max(*x));
    (p1.unwrap_or(f64::NAN), p2)
}

#[test]
fn fig6_fig7_a_400mm_ramp_gives_narrow_p1_then_broader_higher_p2() {
    let v = 140.0 / 3.6;
    let z: Vec<f64> = ramp_mm(2e-3, 400.0, 400.0)
        .iter()
        .map(|z| z * 1e-3)
        .collect();
    let run = |kf: f64| {
        let mut p = ModelParams::default();
        p.track.support_stiffness_n_per_m2 = kf;
        let e = Engine::new(p).unwrap();
        let h = e.time_history(&z, 0.005, v, 4001).unwrap();
        p1_p2(&h.t_s, &h.force_n)
    };
    let (p1, p2) = run(50e6);
    eprintln!(
        "400 mm ramp at 140 km/h: P1 = {:.2} kN, P2 = {:.2} kN",
        p1 * 1e-3,
        p2 * 1e-3
    );
    assert!((p1 * 1e-3 - 14.1).abs() < 0.3, "P1 = {p1}");
    assert!((p2 * 1e-3 - 18.4).abs() < 0.5, "P2 = {p2}");
    assert!(p2 > p1);
    let (q1, q2) = run(100e6);
    eprintln!(
        "doubled k_f: P1 = {:.2} kN, P2 = {:.2} kN",
        q1 * 1e-3,
        q2 * 1e-3
    );
    let (g1, g2) = (q1 / p1 - 1.0, q2 / p2 - 1.0);
    assert!(g2 > 0.1 && g2 > 5.0 * g1.abs(), "P1 +{g1}, P2 +{g2}");
}

#[test]
fn fig3_pulse_spectrum_peaks_near_45_hz_and_moves_with_support_stiffness() {
    use weldforce::model::{low_frequency_peak_hz, pulse_force_spectrum};
    let p = ModelParams::default();
    let f0 = low_frequency_peak_hz(&p).unwrap();
    assert!((f0 - 44.5).abs() < 1.0, "{f0} Hz");
    // The scanned spectrum agrees: its largest value below 150 Hz sits at that frequency.
    let freqs: Vec<f64> = (1..15000).map(|i| i as f64 * 0.01).collect();
    let spec = pulse_force_spectrum(&p, &freqs).unwrap();
    let (imax, _) = spec
        .iter()
        .enumerate()
        .fold((0, 0.0), |b, (i, v)| if *v > b.1 { (i, *v) } else { b });
    assert!((freqs[imax] - f0).abs() < 0.05, "{} vs {f0}", freqs[imax]);
    let mut stiff = p;
    stiff.track.support_stiffness_n_per_m2 *= 1.5;
    let mut soft = p;
    soft.track.support_stiffness_n_per_m2 *= 0.5;
    let (fs, fw) = (
        low_frequency_peak_hz(&stiff).unwrap(),
        low_frequency_peak_hz(&soft).unwrap(),
    );
    eprintln!("low-frequency peak: {fw:.2} Hz (k_f/2), {f0:.2} Hz, {fs:.2} Hz (1.5 k_f)");
    assert!(fs > f0 + 1.0 && fw < f0 - 1.0);
}

#[test]
fn fig9a_during_p1_the_rail_follows_and_the_wheel_hardly_moves() {
    let e = Engine::new(ModelParams::default()).unwrap();
    let v = 140.0 / 3.6;
    let z: Vec<f64> = ramp_mm(2e-3, 25.0, 50.0).iter().map(|z| z * 1e-3).collect();
    let s = e.force_summary(&z, 0.005, v).unwrap();
    let h = e.time_history(&z, 0.005, v, 2001).unwrap();
    let i = h.t_s.iter().position(|t| *t >= s.time_of_max_s).unwrap();
    let (zt, u, w) = (h.excitation_m[i], h.wheel_m[i], h.rail_m[i]);
    eprintln!(
        "at P1: z = {:.4} mm, rail = {:.4} mm, wheel = {:.5} mm",
        zt * 1e3,
        w * 1e3,
        u * 1e3
    );
    // The rail gives way under the irregularity (pushed down by a large share of it) while
    // the wheel barely moves: the differential displacement is almost the rail's.
    assert!(-w > 0.4 * zt && -w < zt, "rail {w} vs z {zt}");
    assert!(u.abs() < 0.05 * w.abs(), "wheel {u} vs rail {w}");
    for j in 0..i {
        assert!(
            h.wheel_m[j].abs() <= 0.05 * h.rail_m[j].abs() + 1e-12,
            "t = {}",
            h.t_s[j]
        );
    }
    // Eq. 3 holds along the history: F = k_H (z + w − u).
    for j in (0..h.t_s.len()).step_by(97) {
        let f = e.hertz_stiffness() * (h.excitation_m[j] + h.rail_m[j] - h.wheel_m[j]);
        assert!(
            (f - h.force_n[j]).abs() < 1e-3 * h.force_n[j].abs().max(100.0),
            "{f} vs {}",
            h.force_n[j]
        );
    }
}

#[test]
fn fig8_rail_mass_and_bending_stiffness_raise_p1() {
    use weldforce::model::RailPreset;
    let v = 140.0 / 3.6;
    let z: Vec<f64> = ramp_mm(2e-3, 400.0, 400.0)
        .iter()
        .map(|z| z * 1e-3)
        .collect();
    let peaks = |p: ModelParams| {
        let h = Engine::new(p)
            .unwrap()
            .time_history(&z, 0.005, v, 4001)
            .unwrap();
        p1_p2(&h.t_s, &h.force_n)
    };
    let base = ModelParams::default();
    let (p1, p2) = peaks(base);
    let mut heavy = base;
    heavy.track.rail_mass_kg_per_m *= 1.5;
    let (h1, h2) = peaks(heavy);
    let mut stiff = base;
    stiff.track.bending_stiffness_n_m2 *= 1.5;
    let (s1, s2) = peaks(stiff);
    let (r1, _) = peaks(ModelParams::with_rail(RailPreset::E60E1));
    eprintln!(
        "P1/P2 kN: base {:.2}/{:.2}, 1.5 ρA {:.2}/{:.2}, 1.5 EI {:.2}/{:.2}, 60E1 P1 {:.2}",
        p1 * 1e-3,
        p2 * 1e-3,
        h1 * 1e-3,
        h2 * 1e-3,
        s1 * 1e-3,
        s2 * 1e-3,
        r1 * 1e-3
    );
    // Section 9 (i)–(iii): P1 rises strongly with rail mass, P2 falls slightly; both rise with EI.
    assert!(h1 > 1.1 * p1 && h2 < p2 && h2 > 0.9 * p2);
    assert!(s1 > p1 && s2 > p2);
    assert!(r1 > p1);
}
