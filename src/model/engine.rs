//! The force engine: superposition of elementary ramp responses (Eq. 34) on a time grid
//! chosen from the physics, with piecewise-cubic peak location and exact refinement.
//!
//! A weld's excitation z(t) is piecewise linear with kinks at the sample instants t_k = kτ,
//! τ = Δx/V (Eqs. 30–32), so F(t) = Σ_k c_k g(t − t_k) with c_k the change of slope rate
//! (m/s) and g the unit-ramp response. F is smooth between kinks and has slope jumps
//! c_k·k_H at them. We evaluate F and its one-sided derivative at the sample instants and
//! q sub-steps per interval — a discrete convolution, done as one FFT of the weld's slope
//! changes (both directions packed) times cached kernel spectra per speed — locate extrema
//! on cubic Hermite pieces between grid points, and re-evaluate the interior candidates
//! exactly by direct superposition.

use super::params::{ModelParams, ParamError};
use super::response::RampResponse;
use super::transfer::Transfer;
use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, RwLock};

/// Longest sub-step of the evaluation grid (s). The P1 peak lasts 0.2–0.3 ms; cubic pieces
/// of this length, with exact re-evaluation, give max |F| within 0.01 % of the slow
/// reference (tests/engine_reference.rs); 500 µs gave 0.4 %.
pub const MAX_SUBSTEP_S: f64 = 250e-6;
/// Table duration built up front (s): a 1.2 m profile at 20 km/h.
const DEFAULT_DURATION_S: f64 = 0.25;

/// Running direction over a profile: `forward` in increasing x, `reverse` the other way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// In the direction of increasing x.
    Forward,
    /// In the direction of decreasing x.
    Reverse,
}

impl Direction {
    /// Both directions, forward first.
    pub const BOTH: [Direction; 2] = [Direction::Forward, Direction::Reverse];

    /// "forward" or "reverse".
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Reverse => "reverse",
        }
    }
}

impl fmt::Display for Direction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Direction {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "forward" => Ok(Direction::Forward),
            "reverse" => Ok(Direction::Reverse),
            other => Err(ModelError::Input(format!(
                "direction must be 'forward' or 'reverse', got '{other}'"
            ))),
        }
    }
}

/// Why the model could not compute.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is invalid.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The excitation is unusable.
    #[error("{0}")]
    Input(String),
}

/// Extremes of the dynamic contact force over one overpass (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceSummary {
    /// Largest force (N).
    pub max_n: f64,
    /// Time of the largest force (s).
    pub time_of_max_s: f64,
    /// Smallest force (N).
    pub min_n: f64,
    /// Time of the smallest force (s).
    pub time_of_min_s: f64,
    /// Time of the largest absolute force (s).
    pub time_of_max_abs_s: f64,
}

/// Sampled time histories of one overpass (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct TimeHistory {
    /// Times (s).
    pub t_s: Vec<f64>,
    /// Contact force (N).
    pub force_n: Vec<f64>,
    /// Wheel displacement (m, up).
    pub wheel_m: Vec<f64>,
    /// Rail displacement at the contact point (m, up).
    pub rail_m: Vec<f64>,
    /// Excitation z(t) (m).
    pub excitation_m: Vec<f64>,
}

/// Unit-ramp responses on the grid of one (Δx, V), as spectra for FFT convolution:
/// g and g' at t = mτ + rτ/q for m < size/2, zero beyond (so a circular convolution of
/// this size is the causal linear one for every output up to `max_intervals`).
struct Kernel {
    tau: f64,
    q: usize,
    /// FFT size.
    size: usize,
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
    /// Spectra of g, row r at [r·size ..].
    g: Vec<Complex64>,
    /// Spectra of the right derivative g', row r at [r·size ..].
    d: Vec<Complex64>,
}

impl fmt::Debug for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Kernel")
            .field("tau", &self.tau)
            .field("q", &self.q)
            .field("size", &self.size)
            .finish()
    }
}

/// The model for one parameter set, with its cached responses. Share it in an `Arc`.
pub struct Engine {
    params: ModelParams,
    transfer: Transfer,
    ramp: RwLock<Arc<RampResponse>>,
    kernels: Mutex<HashMap<(u64, u64, usize), Arc<Kernel>>>,
    planner: Mutex<FftPlanner<f64>>,
}

impl fmt::Debug for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Engine")
            .field("params", &self.params)
            .finish()
    }
}

impl Engine {
    /// Validates the parameters and tabulates the ramp responses.
    pub fn new(params: ModelParams) -> Result<Self, ModelError> {
        params.validate()?;
        let transfer = Transfer::new(&params);
        let ramp = RampResponse::compute(&transfer, DEFAULT_DURATION_S);
        Ok(Self {
            params,
            transfer,
            ramp: RwLock::new(Arc::new(ramp)),
            kernels: Mutex::new(HashMap::new()),
            planner: Mutex::new(FftPlanner::new()),
        })
    }

    /// The parameters of this engine.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// Linearised Hertz stiffness in use (N/m).
    pub fn hertz_stiffness(&self) -> f64 {
        self.transfer.hertz()
    }

    /// Ramp tables covering at least `duration_s`, extended (doubling) when needed.
    fn ramp(&self, duration_s: f64) -> Arc<RampResponse> {
        {
            let r = self.ramp.read().unwrap_or_else(|e| e.into_inner());
            if r.duration_s() >= duration_s {
                return Arc::clone(&r);
            }
        }
        let mut w = self.ramp.write().unwrap_or_else(|e| e.into_inner());
        if w.duration_s() < duration_s {
            let d = duration_s.max(2.0 * w.duration_s());
            *w = Arc::new(RampResponse::compute(&self.transfer, d));
            // Cached kernels sampled the old tables over their own range, which stays valid.
        }
        Arc::clone(&w)
    }

    /// Kernel for spacing `dx_m` at speed `v` with FFT length `size` (see [`fft_size`]).
    fn kernel(&self, dx_m: f64, v: f64, size: usize) -> Arc<Kernel> {
        let key = (dx_m.to_bits(), v.to_bits(), size);
        {
            let map = self.kernels.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(k) = map.get(&key) {
                return Arc::clone(k);
            }
        }
        let tau = dx_m / v;
        // Sub-steps no longer than MAX_SUBSTEP_S (the tolerance guards against 3.0000001 → 4).
        let q = ((tau / MAX_SUBSTEP_S - 1e-9).ceil() as usize).max(1);
        let half = size / 2;
        let ramp = self.ramp(half as f64 * tau);
        let (fft, ifft) = {
            let mut planner = self.planner.lock().unwrap_or_else(|e| e.into_inner());
            (
                planner.plan_fft_forward(size),
                planner.plan_fft_inverse(size),
            )
        };
        let mut g = vec![Complex64::new(0.0, 0.0); q * size];
        let mut d = vec![Complex64::new(0.0, 0.0); q * size];
        let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        for r in 0..q {
            let (gr, dr) = (
                &mut g[r * size..(r + 1) * size],
                &mut d[r * size..(r + 1) * size],
            );
            for m in 0..half {
                let t = (m as f64 + r as f64 / q as f64) * tau;
                gr[m] = Complex64::new(ramp.force(t), 0.0);
                dr[m] = Complex64::new(ramp.force_rate(t), 0.0);
            }
            fft.process_with_scratch(gr, &mut scratch);
            fft.process_with_scratch(dr, &mut scratch);
        }
        let k = Arc::new(Kernel {
            tau,
            q,
            size,
            fft,
            ifft,
            g,
            d,
        });
        let mut map = self.kernels.lock().unwrap_or_else(|e| e.into_inner());
        map.insert(key, Arc::clone(&k));
        k
    }

    /// Force extremes for one excitation (heights in m at spacing `dx_m`) passed at `v` m/s.
    pub fn force_summary(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
    ) -> Result<ForceSummary, ModelError> {
        Ok(self.force_summaries(&[z_m], dx_m, &[v])?[0][0])
    }

    /// Force extremes for a forward and a reverse excitation of equal length at one speed.
    pub fn force_summary_pair(
        &self,
        forward: &[f64],
        reverse: &[f64],
        dx_m: f64,
        v: f64,
    ) -> Result<(ForceSummary, ForceSummary), ModelError> {
        let s = self.force_summaries(&[forward, reverse], dx_m, &[v])?;
        Ok((s[0][0], s[0][1]))
    }

    /// Force extremes of one or two excitations of equal length (heights in m, spacing
    /// `dx_m`) at each speed (m/s): `[speed][excitation]`. The excitations' spectrum is
    /// computed once and serves every speed.
    pub fn force_summaries(
        &self,
        zs: &[&[f64]],
        dx_m: f64,
        speeds_mps: &[f64],
    ) -> Result<Vec<Vec<ForceSummary>>, ModelError> {
        if zs.is_empty() || zs.len() > 2 {
            return Err(ModelError::Input("one or two excitations per call".into()));
        }
        let mut n = 0;
        for &v in speeds_mps {
            n = self.check(zs.iter().map(|z| z.len()), dx_m, v)?;
        }
        if speeds_mps.is_empty() {
            return Ok(Vec::new());
        }
        if zs.iter().any(|z| z.iter().any(|x| !x.is_finite())) {
            return Err(ModelError::Input(
                "excitation has a non-finite height".into(),
            ));
        }
        let intervals = n - 1;
        let size = fft_size(intervals);
        // Slope changes per unit speed; c_k = V·Δθ_k.
        let dtheta: Vec<Vec<f64>> = zs.iter().map(|z| kink_rates(z, dx_m, 1.0)).collect();
        let kernels: Vec<Arc<Kernel>> = speeds_mps
            .iter()
            .map(|&v| self.kernel(dx_m, v, size))
            .collect();
        let longest = kernels.iter().map(|k| k.tau).fold(0.0, f64::max) * (intervals + 1) as f64;
        let ramp = self.ramp(longest);
        BUFFERS.with(|cell| {
            let mut b = cell.borrow_mut();
            let b = &mut *b;
            spectrum_of(&kernels[0], &dtheta, &mut b.packed, &mut b.scratch);
            let mut out = Vec::with_capacity(speeds_mps.len());
            for (kernel, &v) in kernels.iter().zip(speeds_mps) {
                convolve(kernel, v, intervals, zs.len(), b);
                let stride = intervals + 1;
                let per: Vec<ForceSummary> = (0..zs.len())
                    .map(|e| {
                        let (val, der) = if e == 0 {
                            (&b.val_a, &b.der_a)
                        } else {
                            (&b.val_b, &b.der_b)
                        };
                        extremes(kernel, &ramp, &dtheta[e], v, val, der, stride, intervals)
                    })
                    .collect();
                out.push(per);
            }
            Ok(out)
        })
    }

    fn check(
        &self,
        lens: impl Iterator<Item = usize>,
        dx_m: f64,
        v: f64,
    ) -> Result<usize, ModelError> {
        if !(dx_m.is_finite() && dx_m > 0.0) {
            return Err(ModelError::Input(format!(
                "sample spacing {dx_m} m must be positive"
            )));
        }
        if !(v.is_finite() && v > 0.0) {
            return Err(ModelError::Input(format!("speed {v} m/s must be positive")));
        }
        let mut n = None;
        for l in lens {
            if l < 2 {
                return Err(ModelError::Input(
                    "an excitation needs at least 2 samples".into(),
                ));
            }
            match n {
                None => n = Some(l),
                Some(m) if m != l => {
                    return Err(ModelError::Input("excitations differ in length".into()))
                }
                _ => {}
            }
        }
        n.ok_or_else(|| ModelError::Input("no excitation given".into()))
    }

    /// Force, wheel, rail and excitation histories at `points` instants over [0, L/V].
    pub fn time_history(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
        points: usize,
    ) -> Result<TimeHistory, ModelError> {
        let n = self.check(std::iter::once(z_m.len()), dx_m, v)?;
        let tau = dx_m / v;
        let end = (n - 1) as f64 * tau;
        let ramp = self.ramp(end + tau);
        let c = kink_rates(z_m, dx_m, v);
        let points = points.max(2);
        let mut h = TimeHistory {
            t_s: Vec::with_capacity(points),
            force_n: Vec::with_capacity(points),
            wheel_m: Vec::with_capacity(points),
            rail_m: Vec::with_capacity(points),
            excitation_m: Vec::with_capacity(points),
        };
        for i in 0..points {
            let t = end * i as f64 / (points - 1) as f64;
            let (mut f, mut u, mut w) = (0.0, 0.0, 0.0);
            for (k, &ck) in c.iter().enumerate() {
                let dt = t - k as f64 * tau;
                if dt <= 0.0 {
                    break;
                }
                f += ck * ramp.force(dt);
                u += ck * ramp.wheel(dt);
                w += ck * ramp.rail(dt);
            }
            let x = (t / tau).min((n - 1) as f64);
            let j = (x as usize).min(n - 2);
            let frac = x - j as f64;
            let z = z_m[j] + frac * (z_m[j + 1] - z_m[j]) - z_m[0];
            h.t_s.push(t);
            h.force_n.push(f);
            h.wheel_m.push(u);
            h.rail_m.push(w);
            h.excitation_m.push(z);
        }
        Ok(h)
    }
}

/// Changes of the excitation rate at each sample instant, c_k = V(θ_k − θ_{k−1}) (m/s),
/// for k = 0..N−1 with θ_{−1} = 0: z(t) = Σ c_k (t − t_k) H(t − t_k) on [0, Nτ] (Eq. 31).
fn kink_rates(z: &[f64], dx_m: f64, v: f64) -> Vec<f64> {
    let mut prev = 0.0;
    z.windows(2)
        .map(|w| {
            let theta = (w[1] - w[0]) / dx_m;
            let c = v * (theta - prev);
            prev = theta;
            c
        })
        .collect()
}

/// FFT length for an excitation of `intervals` sample intervals: outputs j ≤ N need g on
/// [0, N] with no wrap-around, so at least 2(N + 1).
fn fft_size(intervals: usize) -> usize {
    (2 * (intervals + 1)).next_power_of_two().max(256)
}

/// Reusable buffers of one worker thread: FFT work space and the grids of F and F'.
#[derive(Default)]
struct Buffers {
    packed: Vec<Complex64>,
    work: Vec<Complex64>,
    scratch: Vec<Complex64>,
    /// F on the grid for excitation a, laid out [r][j] with j = 0..=N; der_a is F'(·+).
    val_a: Vec<f64>,
    der_a: Vec<f64>,
    val_b: Vec<f64>,
    der_b: Vec<f64>,
}

thread_local! {
    static BUFFERS: std::cell::RefCell<Buffers> = std::cell::RefCell::new(Buffers::default());
}

/// Spectrum of one or two slope-change sequences packed as a + i·b (zero-padded).
fn spectrum_of(
    kernel: &Kernel,
    dtheta: &[Vec<f64>],
    packed: &mut Vec<Complex64>,
    scratch: &mut Vec<Complex64>,
) {
    let zero = Complex64::new(0.0, 0.0);
    packed.clear();
    packed.resize(kernel.size, zero);
    for (i, slot) in packed.iter_mut().enumerate().take(dtheta[0].len()) {
        let b = dtheta.get(1).map_or(0.0, |k| k[i]);
        *slot = Complex64::new(dtheta[0][i], b);
    }
    let len = kernel
        .fft
        .get_inplace_scratch_len()
        .max(kernel.ifft.get_inplace_scratch_len());
    if scratch.len() < len {
        scratch.resize(len, zero);
    }
    kernel.fft.process_with_scratch(packed, &mut scratch[..]);
}

/// F(jτ + rτ/q) and F'(·+) on the grid: the causal discrete convolution of Eq. 34 as
/// spectrum × kernel spectrum and one inverse FFT per sub-step and quantity. The kernels are
/// real, so the two packed excitations come back separated in re and im.
fn convolve(kernel: &Kernel, v: f64, intervals: usize, count: usize, b: &mut Buffers) {
    let stride = intervals + 1;
    let (q, size) = (kernel.q, kernel.size);
    let len = q * stride;
    for grid in [&mut b.val_a, &mut b.der_a, &mut b.val_b, &mut b.der_b] {
        grid.resize(len, 0.0);
    }
    b.work.resize(size, Complex64::new(0.0, 0.0));
    let scale = v / size as f64;
    for r in 0..q {
        for is_rate in [false, true] {
            let spectra = if is_rate { &kernel.d } else { &kernel.g };
            let row = &spectra[r * size..(r + 1) * size];
            for ((w, a), k) in b.work.iter_mut().zip(b.packed.iter()).zip(row) {
                *w = a * k;
            }
            kernel
                .ifft
                .process_with_scratch(&mut b.work[..], &mut b.scratch[..]);
            let (ga, gb) = if is_rate {
                (&mut b.der_a, &mut b.der_b)
            } else {
                (&mut b.val_a, &mut b.val_b)
            };
            let w = &b.work[..stride];
            for (o, x) in ga[r * stride..(r + 1) * stride].iter_mut().zip(w) {
                *o = x.re * scale;
            }
            if count == 2 {
                for (o, x) in gb[r * stride..(r + 1) * stride].iter_mut().zip(w) {
                    *o = x.im * scale;
                }
            }
        }
    }
}

/// An extreme candidate: value and time; `exact` when it lies on the grid.
#[derive(Clone, Copy)]
struct Candidate {
    value: f64,
    t: f64,
    exact: bool,
}

/// Exact F(t) by direct superposition (Eq. 34) with the tabulated ramp response.
fn force_at(ramp: &RampResponse, kinks: &[f64], tau: f64, t: f64) -> f64 {
    let mut f = 0.0;
    for (k, &c) in kinks.iter().enumerate() {
        let dt = t - k as f64 * tau;
        if dt <= 0.0 {
            break;
        }
        f += c * ramp.force(dt);
    }
    f
}

/// Max and min of F over [0, Nτ] from the grid: cubic Hermite on each sub-step, then the
/// interior candidates re-evaluated exactly.
#[allow(clippy::too_many_arguments)]
fn extremes(
    kernel: &Kernel,
    ramp: &RampResponse,
    dtheta: &[f64],
    v: f64,
    val: &[f64],
    der: &[f64],
    stride: usize,
    intervals: usize,
) -> ForceSummary {
    let q = kernel.q;
    let tau = kernel.tau;
    let h = tau / q as f64;
    let kh = ramp.hertz();
    let point_time = |j: usize, r: usize| (j as f64 + r as f64 / q as f64) * tau;
    // Grid values are exact: start from their extremes.
    let mut max = Candidate {
        value: 0.0,
        t: 0.0,
        exact: true,
    };
    let mut min = max;
    for r in 0..q {
        let outputs = if r == 0 { intervals + 1 } else { intervals };
        for (j, &f) in val[r * stride..r * stride + outputs].iter().enumerate() {
            if f > max.value {
                max = Candidate {
                    value: f,
                    t: point_time(j, r),
                    exact: true,
                };
            }
            if f < min.value {
                min = Candidate {
                    value: f,
                    t: point_time(j, r),
                    exact: true,
                };
            }
        }
    }
    let (grid_max, grid_min) = (max, min);
    // Cubic Hermite pieces between consecutive grid points. An interior extreme of a piece
    // lies within (4/27)·h·(|m_a| + |m_b|) of its end values: most pieces are skipped.
    for j in 0..intervals {
        for r in 0..q {
            let (ia, ib) = (
                r * stride + j,
                if r + 1 < q {
                    (r + 1) * stride + j
                } else {
                    j + 1
                },
            );
            let (fa, ma, fb) = (val[ia], der[ia], val[ib]);
            // Left limit at the next kink: remove that kink's own slope jump c·k_H.
            let mb = if r + 1 < q || j + 1 >= intervals {
                der[ib]
            } else {
                der[ib] - v * dtheta[j + 1] * kh
            };
            let reach = 0.15 * h * (ma.abs() + mb.abs());
            if fa.max(fb) + reach <= max.value && fa.min(fb) - reach >= min.value {
                continue;
            }
            // p(u) = fa + a1 u + a2 u² + a3 u³ on u ∈ [0, 1].
            let a1 = h * ma;
            let a2 = 3.0 * (fb - fa) - h * (2.0 * ma + mb);
            let a3 = 2.0 * (fa - fb) + h * (ma + mb);
            for u in stationary_points(a1, 2.0 * a2, 3.0 * a3) {
                let value = fa + u * (a1 + u * (a2 + u * a3));
                let t = point_time(j, r) + u * h;
                if value > max.value {
                    max = Candidate {
                        value,
                        t,
                        exact: false,
                    };
                }
                if value < min.value {
                    min = Candidate {
                        value,
                        t,
                        exact: false,
                    };
                }
            }
        }
    }
    // Interior candidates are re-evaluated exactly; a grid value never loses to its estimate.
    if !max.exact {
        max.value = v * force_at(ramp, dtheta, tau, max.t);
        if max.value < grid_max.value {
            max = grid_max;
        }
    }
    if !min.exact {
        min.value = v * force_at(ramp, dtheta, tau, min.t);
        if min.value > grid_min.value {
            min = grid_min;
        }
    }
    let time_of_max_abs_s = if max.value.abs() >= min.value.abs() {
        max.t
    } else {
        min.t
    };
    ForceSummary {
        max_n: max.value,
        time_of_max_s: max.t,
        min_n: min.value,
        time_of_min_s: min.t,
        time_of_max_abs_s,
    }
}

/// Roots in (0, 1) of b0 + b1 u + b2 u².
fn stationary_points(b0: f64, b1: f64, b2: f64) -> impl Iterator<Item = f64> {
    let mut roots = [f64::NAN; 2];
    let scale = b0.abs().max(b1.abs()).max(b2.abs());
    if scale > 0.0 {
        if b2.abs() <= 1e-12 * scale {
            if b1 != 0.0 {
                roots[0] = -b0 / b1;
            }
        } else {
            let disc = b1 * b1 - 4.0 * b2 * b0;
            if disc >= 0.0 {
                // Numerically stable quadratic roots.
                let sq = disc.sqrt();
                let qq = -0.5 * (b1 + b1.signum() * sq);
                if qq != 0.0 {
                    roots[0] = qq / b2;
                    roots[1] = b0 / qq;
                } else {
                    roots[0] = 0.0;
                }
            }
        }
    }
    roots.into_iter().filter(|u| *u > 0.0 && *u < 1.0)
}

/// |F̃(ω)| for a unit pulse excitation z̃ = 1 (Fig. 3), at the given frequencies (Hz).
pub fn pulse_force_spectrum(
    params: &ModelParams,
    freqs_hz: &[f64],
) -> Result<Vec<f64>, ModelError> {
    params.validate()?;
    let tr = Transfer::new(params);
    Ok(freqs_hz
        .iter()
        .map(|f| {
            tr.force(Complex64::new(1e-3, 2.0 * std::f64::consts::PI * f))
                .norm()
        })
        .collect())
}

/// Frequency (Hz) of the narrow low-frequency peak of the unit-pulse spectrum (Fig. 3):
/// the undamped wheel-on-track resonance below the rail's cut-off, located on a fine scan.
pub fn low_frequency_peak_hz(params: &ModelParams) -> Result<f64, ModelError> {
    params.validate()?;
    let tr = Transfer::new(params);
    // Below the cut-off sqrt(k_f/ρA) the denominator of Eq. 20 is real: find its sign change
    // above the wheel antiresonance sqrt(k_1/m_w).
    let den = |f: f64| {
        let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
        (tr.wheel_receptance(s) + tr.rail_receptance(s) + 1.0 / tr.hertz()).re
    };
    let two_pi = 2.0 * std::f64::consts::PI;
    let f_wheel =
        (params.vehicle.primary_stiffness_n_per_m / params.vehicle.wheel_mass_kg).sqrt() / two_pi;
    let f_cut =
        (params.track.support_stiffness_n_per_m2 / params.track.rail_mass_kg_per_m).sqrt() / two_pi;
    let (mut a, mut b) = (f_wheel * 1.000_001, f_cut * 0.999_999);
    if !(den(a) < 0.0 && den(b) > 0.0) {
        return Err(ModelError::Input(
            "no low-frequency resonance below the rail cut-off for these parameters".into(),
        ));
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if den(m) < 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(0.5 * (a + b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Heights (m) of a ramp: `slope` over `basis_m`, flat after, spacing `dx_m`.
    fn ramp(slope: f64, basis_m: f64, dx_m: f64, total_m: f64) -> Vec<f64> {
        let n = (total_m / dx_m).round() as usize + 1;
        (0..n)
            .map(|i| slope * (i as f64 * dx_m).min(basis_m))
            .collect()
    }

    fn engine() -> Engine {
        Engine::new(ModelParams::default()).unwrap()
    }

    #[test]
    fn p1_of_a_25mm_ramp_is_0_36_v_at_0_23_ms() {
        let e = engine();
        for kmh in [40.0, 140.0, 300.0] {
            let v = kmh / 3.6;
            let s = e
                .force_summary(&ramp(2e-3, 0.025, 0.005, 0.05), 0.005, v)
                .unwrap();
            assert!(
                (s.max_n * 1e-3 / v / 0.3627 - 1.0).abs() < 2e-3,
                "{kmh}: {}",
                s.max_n
            );
            assert!(
                (s.time_of_max_s - 0.23e-3).abs() < 0.01e-3,
                "{}",
                s.time_of_max_s
            );
        }
    }

    #[test]
    fn forces_scale_with_the_profile_and_do_not_depend_on_its_offset() {
        let e = engine();
        let z: Vec<f64> = (0..201)
            .map(|i| 3e-4 * ((i as f64 - 100.0) / 12.0).tanh() + 1e-5 * (i as f64 * 0.7).sin())
            .collect();
        let a = e.force_summary(&z, 0.005, 30.0).unwrap();
        let scaled: Vec<f64> = z.iter().map(|v| -2.5 * v + 1e-3).collect();
        let b = e.force_summary(&scaled, 0.005, 30.0).unwrap();
        // Negated and scaled: max and min swap, times stay.
        assert!((b.max_n + 2.5 * a.min_n).abs() < 1e-9 * a.min_n.abs());
        assert!((b.min_n + 2.5 * a.max_n).abs() < 1e-9 * a.max_n.abs());
        assert!((b.time_of_max_s - a.time_of_min_s).abs() < 1e-12);
    }

    #[test]
    fn a_symmetric_weld_gives_equal_forces_both_ways_and_finer_sampling_agrees() {
        let e = engine();
        let z: Vec<f64> = (0..201)
            .map(|i| -4e-4 * (-((i as f64 - 100.0) / 15.0).powi(2)).exp())
            .collect();
        let rev: Vec<f64> = z.iter().rev().copied().collect();
        let (f, r) = e.force_summary_pair(&z, &rev, 0.005, 38.9).unwrap();
        assert!((f.max_n - r.max_n).abs() < 1e-9 * f.max_n.abs());
        // The same smooth shape sampled at 1 mm: the piecewise-linear excitation converges.
        let fine: Vec<f64> = (0..1001)
            .map(|i| -4e-4 * (-((i as f64 / 5.0 - 100.0) / 15.0).powi(2)).exp())
            .collect();
        let g = e.force_summary(&fine, 0.001, 38.9).unwrap();
        assert!(
            (g.max_n / f.max_n - 1.0).abs() < 0.01,
            "{} vs {}",
            g.max_n,
            f.max_n
        );
    }

    #[test]
    fn stationary_points_solve_the_quadratic_inside_the_unit_interval() {
        let r: Vec<f64> = stationary_points(-0.25, 0.0, 1.0).collect();
        assert_eq!(r, vec![0.5]);
        let mut r: Vec<f64> = stationary_points(0.06, -0.5, 1.0).collect();
        r.sort_by(f64::total_cmp);
        assert!((r[0] - 0.2).abs() < 1e-12 && (r[1] - 0.3).abs() < 1e-12);
        assert_eq!(stationary_points(1.0, 1.0, 1.0).count(), 0);
        assert_eq!(
            stationary_points(-0.5, 1.0, 0.0).collect::<Vec<_>>(),
            vec![0.5]
        );
        assert_eq!(stationary_points(0.0, 0.0, 0.0).count(), 0);
    }

    #[test]
    fn bad_excitations_are_errors_not_panics() {
        let e = engine();
        assert!(e.force_summary(&[0.0], 0.005, 30.0).is_err());
        assert!(e.force_summary(&[0.0, f64::NAN, 0.0], 0.005, 30.0).is_err());
        assert!(e.force_summary(&[0.0; 20], 0.0, 30.0).is_err());
        assert!(e.force_summary(&[0.0; 20], 0.005, -1.0).is_err());
        assert!(e
            .force_summary_pair(&[0.0; 20], &[0.0; 21], 0.005, 30.0)
            .is_err());
        assert!(e
            .time_history(&[0.0; 20], 0.005, f64::INFINITY, 10)
            .is_err());
        assert!("sideways".parse::<Direction>().is_err());
        assert_eq!("reverse".parse::<Direction>().unwrap(), Direction::Reverse);
        let mut p = ModelParams::default();
        p.vehicle.wheel_mass_kg = -1.0;
        assert!(Engine::new(p).is_err());
    }

    #[test]
    fn long_overpasses_extend_the_tables() {
        let e = engine();
        // 5 m at 10 km/h: 1.8 s, beyond the tables built up front.
        let z: Vec<f64> = (0..1001)
            .map(|i| 1e-4 * ((i as f64) * 0.05).sin())
            .collect();
        let s = e.force_summary(&z, 0.005, 10.0 / 3.6).unwrap();
        assert!(s.max_n.is_finite() && s.max_n > 0.0);
    }
}
