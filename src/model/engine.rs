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

use super::hertz::HertzKernel;
use super::params::{ModelParams, ParamError, ParamsKey};
use super::response::RampResponse;
use super::transfer::Transfer;
use num_complex::Complex64;
use quick_cache::sync::Cache;
use quick_cache::Weighter;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, RwLock};

/// Longest sub-step of the evaluation grid (s). The P1 peak lasts 0.2–0.3 ms; cubic pieces
/// of this length, with exact re-evaluation, give max |F| within 0.01 % of the slow
/// reference (tests/engine_reference.rs); 500 µs gave 0.4 %.
pub const MAX_SUBSTEP_S: f64 = 250e-6;
/// Table duration built up front (s): a 1.2 m profile at 20 km/h.
const DEFAULT_DURATION_S: f64 = 0.25;

/// Relative step of the logarithmic grid sample intervals are snapped to (see
/// [`snap_interval_m`]): neighbouring grid intervals differ by a factor e^(5·10⁻⁵), so snapping
/// moves an interval by at most ε = 2.5·10⁻⁵ of itself.
///
/// Why this size: the interval of a profile is derived from its x positions, (x_last −
/// x_first)/(n − 1), so files of one trolley differ in the 5th digit (x read to ±0.01 mm over a
/// 1.2 m record gives ±1.7·10⁻⁵; steps of 5 mm ± 0.01 mm each, a spread of about 7·10⁻⁵), and
/// the interval itself is known no better than the trolley's odometer calibration (~10⁻³).
/// With the heights kept, a relative change ε of the interval changes max |F| by about ε
/// (median over demo welds at 40–300 km/h), 2.2·ε (95th percentile) and at worst 7·ε (40 km/h,
/// a peak in the ringing after the weld; `snapping_moves_max_force_by_less_than_the_engine_error`).
/// So snapping adds typically 0.003 % and at most 0.018 % to max |F|: less than the engine's own
/// 0.02 % distance from the independent reference, far less than what the interval's own
/// uncertainty does to the force, and three orders below the uncertainty of the track
/// parameters (10–25 %). Jittered files then fall on a handful of grid intervals.
pub const INTERVAL_GRID_STEP: f64 = 5e-5;
/// The grid of [`snap_interval_m`] passes exactly through the field standard 5 mm.
const INTERVAL_GRID_ANCHOR_M: f64 = 0.005;
/// Default byte bound of the kernel cache of an engine built with [`Engine::new`] (CLI,
/// benchmarks); the service shares one cache sized by `--cache-mb` among its engines.
pub const DEFAULT_KERNEL_CACHE_BYTES: u64 = 64 << 20;

/// The sample interval (m) the engine computes with: `dx_m` snapped to the logarithmic grid
/// 5 mm · e^(k·[`INTERVAL_GRID_STEP`]), so intervals that agree within measurement precision
/// share one set of kernels. Non-finite or non-positive values are returned as they are (the
/// engine rejects them).
pub fn snap_interval_m(dx_m: f64) -> f64 {
    if !(dx_m.is_finite() && dx_m > 0.0) {
        return dx_m;
    }
    let k = ((dx_m / INTERVAL_GRID_ANCHOR_M).ln() / INTERVAL_GRID_STEP).round();
    if k == 0.0 {
        // Exactly the anchor (no rounding through exp/ln): nominal 5 mm stays 0.005.
        return INTERVAL_GRID_ANCHOR_M;
    }
    INTERVAL_GRID_ANCHOR_M * (k * INTERVAL_GRID_STEP).exp()
}

/// Size of a bounded cache: entries, their weight in bytes and the bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct CacheUsage {
    /// Entries held.
    pub entries: u64,
    /// Bytes held (the sum of the entries' weights).
    pub bytes: u64,
    /// The configured bound (bytes).
    pub capacity_bytes: u64,
}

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
    /// Time without contact (s): with the linear law the time F < −Q, where the wheel would
    /// have left the rail; with the Hertz law the time P = 0.
    pub contact_loss_s: f64,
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

impl Kernel {
    /// Heap and inline bytes of this kernel (the FFT plans are shared by the planner).
    fn bytes(&self) -> u64 {
        let spectra = (self.g.capacity() + self.d.capacity()) * std::mem::size_of::<Complex64>();
        (spectra + std::mem::size_of::<Self>() + std::mem::size_of::<KernelKey>() + 64) as u64
    }
}

/// Kernel key: parameter set ([`ModelParams::cache_key`]), interval and speed bits, FFT size.
type KernelKey = (ParamsKey, u64, u64, usize);

/// Weighs kernels by their bytes.
#[derive(Clone, Copy, Debug)]
struct KernelWeighter;

impl Weighter<KernelKey, Arc<Kernel>> for KernelWeighter {
    fn weight(&self, _key: &KernelKey, k: &Arc<Kernel>) -> u64 {
        k.bytes()
    }
}

/// Hertz kernel key: parameter set, interval and speed bits, number of weights.
type HertzKey = (ParamsKey, u64, u64, usize);

/// Weighs Hertz kernels by their bytes.
#[derive(Clone, Copy, Debug)]
struct HertzWeighter;

impl Weighter<HertzKey, Arc<HertzKernel>> for HertzWeighter {
    fn weight(&self, _key: &HertzKey, k: &Arc<HertzKernel>) -> u64 {
        k.bytes()
    }
}

/// The kernels of one or more engines (shared by every parameter set of a service), bounded
/// in bytes with quick_cache's CLOCK-Pro eviction, and the FFT planner they are built with.
/// A quarter of the bound holds the nonlinear solver's weights ([`HertzKernel`]).
pub struct KernelCache {
    map: Cache<KernelKey, Arc<Kernel>, KernelWeighter>,
    hertz: Cache<HertzKey, Arc<HertzKernel>, HertzWeighter>,
    planner: Mutex<FftPlanner<f64>>,
    capacity: u64,
}

impl fmt::Debug for KernelCache {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("KernelCache")
            .field("usage", &self.usage())
            .finish()
    }
}

impl KernelCache {
    /// An empty cache holding at most `capacity_bytes` of kernels.
    pub fn new(capacity_bytes: u64) -> Self {
        // A 1.2 m weld at 5 mm has kernels of 16–32 kB; the estimate only sizes the shards
        // (quick_cache keeps ≥ 32 per shard, so small caches get one shard and can hold
        // kernels up to almost their whole bound).
        let hertz_bytes = capacity_bytes / 4;
        let linear_bytes = capacity_bytes - hertz_bytes;
        let estimated = (linear_bytes / (32 << 10)).max(1) as usize;
        Self {
            map: Cache::with_weighter(estimated, linear_bytes, KernelWeighter),
            hertz: Cache::with_weighter(
                (hertz_bytes / (16 << 10)).max(1) as usize,
                hertz_bytes,
                HertzWeighter,
            ),
            planner: Mutex::new(FftPlanner::new()),
            capacity: capacity_bytes,
        }
    }

    /// Entries, bytes and bound of the cache now.
    pub fn usage(&self) -> CacheUsage {
        CacheUsage {
            entries: (self.map.len() + self.hertz.len()) as u64,
            bytes: self.map.weight() + self.hertz.weight(),
            capacity_bytes: self.capacity,
        }
    }

    /// Drops every kernel.
    pub fn clear(&self) {
        self.map.clear();
        self.hertz.clear();
    }

    /// The Hertz kernel of `key` for (Δx, V, len), built by `build` if missing.
    pub(crate) fn hertz_kernel(
        &self,
        key: ParamsKey,
        dx_m: f64,
        v: f64,
        len: usize,
        build: impl FnOnce() -> Result<Arc<HertzKernel>, ModelError>,
    ) -> Result<Arc<HertzKernel>, ModelError> {
        self.hertz
            .get_or_insert_with(&(key, dx_m.to_bits(), v.to_bits(), len), build)
    }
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
    key: ParamsKey,
    transfer: Transfer,
    ramp: RwLock<Arc<RampResponse>>,
    kernels: Arc<KernelCache>,
}

impl fmt::Debug for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Engine")
            .field("params", &self.params)
            .finish()
    }
}

impl Engine {
    /// Validates the parameters and tabulates the ramp responses; kernels go to a cache of
    /// its own bounded by [`DEFAULT_KERNEL_CACHE_BYTES`].
    pub fn new(params: ModelParams) -> Result<Self, ModelError> {
        Self::with_kernel_cache(
            params,
            Arc::new(KernelCache::new(DEFAULT_KERNEL_CACHE_BYTES)),
        )
    }

    /// Like [`Engine::new`], keeping kernels in `kernels` (shared with other engines; keys
    /// carry the parameter set).
    pub fn with_kernel_cache(
        params: ModelParams,
        kernels: Arc<KernelCache>,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        let transfer = Transfer::new(&params);
        let ramp = RampResponse::compute(&transfer, DEFAULT_DURATION_S);
        Ok(Self {
            key: params.cache_key(),
            params,
            transfer,
            ramp: RwLock::new(Arc::new(ramp)),
            kernels,
        })
    }

    /// Bytes this engine holds itself (its ramp tables, which grow for long overpasses;
    /// kernels are counted by their [`KernelCache`]).
    pub fn memory_bytes(&self) -> u64 {
        let duration = self
            .ramp
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .duration_s();
        // Four tables of f64 of duration/TABLE_DT_S + 4 samples each (see RampResponse).
        let samples = (duration / super::response::TABLE_DT_S).ceil() as u64 + 4;
        4 * 8 * samples
            + std::mem::size_of::<Self>() as u64
            + std::mem::size_of::<Transfer>() as u64
    }

    /// The kernel cache this engine uses.
    pub fn kernel_cache(&self) -> &Arc<KernelCache> {
        &self.kernels
    }

    /// The parameters of this engine.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// The key of this parameter set in the kernel caches.
    pub(crate) fn cache_key(&self) -> ParamsKey {
        self.key
    }

    /// The transfer functions of this parameter set.
    pub(crate) fn transfer(&self) -> &Transfer {
        &self.transfer
    }

    /// Linearised Hertz stiffness in use (N/m).
    pub fn hertz_stiffness(&self) -> f64 {
        self.transfer.hertz()
    }

    /// Ramp tables covering at least `duration_s`, extended (doubling) when needed.
    pub(super) fn ramp(&self, duration_s: f64) -> Arc<RampResponse> {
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
        let key = (self.key, dx_m.to_bits(), v.to_bits(), size);
        // One thread builds a missing kernel; others asking for it wait for that one.
        let built: Result<Arc<Kernel>, std::convert::Infallible> = self
            .kernels
            .map
            .get_or_insert_with(&key, || Ok(self.build_kernel(dx_m, v, size)));
        match built {
            Ok(k) => k,
            Err(never) => match never {},
        }
    }

    /// Samples and transforms the unit-ramp responses for one (Δx, V, size).
    fn build_kernel(&self, dx_m: f64, v: f64, size: usize) -> Arc<Kernel> {
        let tau = dx_m / v;
        // Sub-steps no longer than MAX_SUBSTEP_S (the tolerance guards against 3.0000001 → 4).
        let q = ((tau / MAX_SUBSTEP_S - 1e-9).ceil() as usize).max(1);
        let half = size / 2;
        let ramp = self.ramp(half as f64 * tau);
        let (fft, ifft) = {
            let mut planner = self
                .kernels
                .planner
                .lock()
                .unwrap_or_else(|e| e.into_inner());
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
        Arc::new(Kernel {
            tau,
            q,
            size,
            fft,
            ifft,
            g,
            d,
        })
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
    /// computed once and serves every speed. The spacing is snapped with
    /// [`snap_interval_m`] (slopes, kernels and times all use the snapped value).
    pub fn force_summaries(
        &self,
        zs: &[&[f64]],
        dx_m: f64,
        speeds_mps: &[f64],
    ) -> Result<Vec<Vec<ForceSummary>>, ModelError> {
        self.summaries_at(zs, snap_interval_m(dx_m), speeds_mps)
    }

    /// [`Engine::force_summaries`] at exactly `dx_m` (not snapped).
    fn summaries_at(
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
        let q_n = self.params.vehicle.wheel_load_n;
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
                        extremes(
                            kernel, &ramp, &dtheta[e], v, val, der, stride, intervals, q_n,
                        )
                    })
                    .collect();
                out.push(per);
            }
            Ok(out)
        })
    }

    pub(crate) fn check(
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

    /// Force, wheel, rail and excitation histories at `points` instants over [0, L/V], with
    /// the spacing snapped like [`Engine::force_summaries`] (so both agree).
    pub fn time_history(
        &self,
        z_m: &[f64],
        dx_m: f64,
        v: f64,
        points: usize,
    ) -> Result<TimeHistory, ModelError> {
        let dx_m = snap_interval_m(dx_m);
        let n = self.check(std::iter::once(z_m.len()), dx_m, v)?;
        let tau = dx_m / v;
        let end = (n - 1) as f64 * tau;
        let ramp = self.ramp(end + tau);
        let c = kink_rates(z_m, dx_m, v);
        let points = points.max(2);
        let mut h = TimeHistory::with_capacity(points);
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
            h.t_s.push(t);
            h.force_n.push(f);
            h.wheel_m.push(u);
            h.rail_m.push(w);
            h.excitation_m.push(excitation_at(z_m, tau, t));
        }
        Ok(h)
    }
}

impl TimeHistory {
    /// Empty histories with room for `points` instants.
    pub(crate) fn with_capacity(points: usize) -> Self {
        Self {
            t_s: Vec::with_capacity(points),
            force_n: Vec::with_capacity(points),
            wheel_m: Vec::with_capacity(points),
            rail_m: Vec::with_capacity(points),
            excitation_m: Vec::with_capacity(points),
        }
    }
}

/// The excitation z(t) − z_0 at time `t` (s): heights `z_m` (at least 2) interpolated linearly
/// between sample instants kτ (Eqs. 30–32), the last height held after the record.
pub(crate) fn excitation_at(z_m: &[f64], tau: f64, t: f64) -> f64 {
    let n = z_m.len();
    let x = (t / tau).clamp(0.0, (n - 1) as f64);
    let j = (x as usize).min(n - 2);
    let frac = x - j as f64;
    z_m[j] + frac * (z_m[j + 1] - z_m[j]) - z_m[0]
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
/// interior candidates re-evaluated exactly; and the time F < −`q_n` (linear between grid
/// points: sub-steps of at most [`MAX_SUBSTEP_S`] against losses of milliseconds).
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
    q_n: f64,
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
    let mut below_s = 0.0;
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
            below_s += h * fraction_below(fa + q_n, fb + q_n);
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
        contact_loss_s: below_s,
    }
}

/// Share of a step where a quantity varying linearly from `a` to `b` is negative.
pub(crate) fn fraction_below(a: f64, b: f64) -> f64 {
    match (a < 0.0, b < 0.0) {
        (true, true) => 1.0,
        (false, false) => 0.0,
        (true, false) => a / (a - b),
        (false, true) => b / (b - a),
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

/// The maximum of `f` bracketed in [a, b] (one peak inside), by `iterations` golden-section
/// steps.
pub(crate) fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, iterations: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..iterations {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

/// Frequency (Hz) of the low-frequency peak of the unit-pulse spectrum (Fig. 3): the
/// wheel-on-track (P2) resonance. Undamped on the paper's support it is a pole below the rail's
/// cut-off, found by bisection; on a damped or two-layer support it is the maximum of |F̃|,
/// found on a fine logarithmic scan refined by golden-section search.
pub fn low_frequency_peak_hz(params: &ModelParams) -> Result<f64, ModelError> {
    params.validate()?;
    let tr = Transfer::new(params);
    let two_pi = 2.0 * std::f64::consts::PI;
    let f_wheel =
        (params.vehicle.primary_stiffness_n_per_m / params.vehicle.wheel_mass_kg).sqrt() / two_pi;
    if !params.track.is_paper_support() {
        let mag = |f: f64| tr.force(Complex64::new(0.0, two_pi * f)).norm();
        let (lo, hi) = (f_wheel * 1.01, 1_000.0f64);
        let n = 4_000;
        let at = |i: usize| lo * (hi / lo).powf(i as f64 / n as f64);
        // The first local maximum above the wheel antiresonance.
        let i = (1..n)
            .find(|&i| mag(at(i)) >= mag(at(i - 1)) && mag(at(i)) >= mag(at(i + 1)))
            .ok_or_else(|| {
                ModelError::Input(
                    "no low-frequency resonance below 1 kHz for these parameters".into(),
                )
            })?;
        return Ok(golden_max(mag, at(i - 1), at(i + 1), 100));
    }
    // Below the cut-off sqrt(k_f/ρA) the denominator of Eq. 20 is real: find its sign change
    // above the wheel antiresonance sqrt(k_1/m_w).
    let den = |f: f64| {
        let s = Complex64::new(0.0, two_pi * f);
        (tr.wheel_receptance(s) + tr.rail_receptance(s) + 1.0 / tr.hertz()).re
    };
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

    /// A weld-like excitation (m) at spacing `dx_m`: a 0.3 mm dip with a kink and ripple.
    fn weld(dx_m: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let x = (i as f64 - (n / 2) as f64) * dx_m;
                -3e-4 * (-(x / 0.015).powi(2)).exp()
                    + 4e-4 * (x / 0.2).clamp(-1.0, 0.0)
                    + 1e-5 * (i as f64 * 0.9).sin()
            })
            .collect()
    }

    #[test]
    fn snapping_keeps_5_mm_and_moves_any_interval_by_at_most_2_5e_5() {
        assert_eq!(snap_interval_m(0.005), 0.005);
        let mut last = 0.0;
        for i in 0..=20_000 {
            // 0.5–50 mm, the accepted range, on a grid finer than the snapping grid.
            let dx = 5e-4 * (i as f64 * 100f64.ln() / 20_000.0).exp();
            let s = snap_interval_m(dx);
            assert!((s / dx - 1.0).abs() <= 2.5001e-5, "{dx} -> {s}");
            assert_eq!(snap_interval_m(s), s, "snapping is idempotent at {dx}");
            assert!(s >= last, "snapping is monotone at {dx}");
            last = s;
        }
        assert!(snap_interval_m(f64::NAN).is_nan());
        assert_eq!(snap_interval_m(-1.0), -1.0);
        assert_eq!(snap_interval_m(0.0), 0.0);
    }

    #[test]
    fn snapping_moves_max_force_by_less_than_the_engine_error() {
        // The largest move snapping makes (half a grid step, ε) on 200 synthetic welds of the
        // demo network (smoothed like the analysis does) at 40–300 km/h.
        let e = engine();
        let eps = (0.5 * INTERVAL_GRID_STEP).exp_m1();
        let kmh = [40.0, 80.0, 140.0, 200.0, 300.0];
        let speeds: Vec<f64> = kmh.iter().map(|k| k / 3.6).collect();
        let mut g = crate::synth::WeldGenerator::new(8);
        let mut worst = [0.0f64; 5];
        let mut all = Vec::new();
        for _ in 0..200 {
            let p = g.next_profile();
            let z: Vec<f64> = crate::geometry::smooth(&p.z_mm, 5)
                .iter()
                .map(|z| z * 1e-3)
                .collect();
            let dx = p.dx_mm * 1e-3;
            let a = e.summaries_at(&[&z], dx, &speeds).unwrap();
            let b = e.summaries_at(&[&z], dx * (1.0 + eps), &speeds).unwrap();
            for (w, (sa, sb)) in worst.iter_mut().zip(a.iter().zip(&b)) {
                let fa = sa[0].max_n.abs().max(sa[0].min_n.abs());
                let fb = sb[0].max_n.abs().max(sb[0].min_n.abs());
                *w = w.max((fb / fa - 1.0).abs());
                all.push((fb / fa - 1.0).abs() / eps);
            }
        }
        all.sort_by(f64::total_cmp);
        // Measured: max |F| moves by about 1·ε (median), 2.2·ε (95th percentile) and at worst
        // 7·ε (40 km/h, where the peak lies in the ringing after the weld): at most 1.8e-4.
        for (k, w) in kmh.iter().zip(worst) {
            assert!(w < 2e-4, "{k} km/h: max |F| moved by {w:e}");
        }
        let median = all[all.len() / 2];
        assert!(median < 1.5, "median sensitivity {median}");
    }

    #[test]
    fn snapped_results_are_those_of_the_snapped_interval() {
        let e = engine();
        let z = weld(0.005, 241);
        let dx = 0.005 * (1.0 + 1e-5);
        let got = e.force_summary(&z, dx, 30.0).unwrap();
        let exact = e.summaries_at(&[&z], snap_interval_m(dx), &[30.0]).unwrap()[0][0];
        assert_eq!(got, exact);
        // The history uses the same interval: its duration is (n − 1)·snapped dx / V.
        let h = e.time_history(&z, dx, 30.0, 11).unwrap();
        let end = h.t_s.last().copied().unwrap();
        assert!((end - 240.0 * 0.005 / 30.0).abs() < 1e-15, "{end}");
    }

    #[test]
    fn jittered_intervals_share_kernels() {
        let e = engine();
        let speeds = [40.0 / 3.6, 140.0 / 3.6, 300.0 / 3.6];
        // Derived intervals of 5 mm ± 0.01 mm steps over 240 steps spread by ~7e-5: at most
        // four grid cells of 5e-5.
        for i in 0..50 {
            let dx = 0.005 * (1.0 + 7e-5 * ((i as f64 * 0.77).sin()));
            let z = weld(dx, 241);
            e.force_summaries(&[&z], dx, &speeds).unwrap();
        }
        let u = e.kernel_cache().usage();
        assert!(u.entries <= 4 * speeds.len() as u64, "{u:?}");
    }

    #[test]
    fn the_kernel_cache_stays_within_its_bound_and_eviction_changes_no_number() {
        let small = Arc::new(KernelCache::new(600 << 10));
        let e = Engine::with_kernel_cache(ModelParams::default(), Arc::clone(&small)).unwrap();
        let big = engine();
        let speeds = [40.0 / 3.6, 140.0 / 3.6];
        for i in 0..40 {
            let dx = 0.002 + 1e-5 * i as f64;
            let z = weld(dx, 401);
            let a = e.force_summaries(&[&z], dx, &speeds).unwrap();
            let b = big.force_summaries(&[&z], dx, &speeds).unwrap();
            assert_eq!(a, b);
            let u = small.usage();
            assert!(u.bytes <= u.capacity_bytes, "{u:?}");
        }
        assert!(small.usage().entries > 0);
        assert_eq!(big.kernel_cache().usage().entries, 80);
        // Kernels are keyed by parameter set: two engines share one cache without mixing.
        let mut p = ModelParams::default();
        p.track.support_stiffness_n_per_m2 *= 2.0;
        let other = Engine::with_kernel_cache(p, Arc::clone(big.kernel_cache())).unwrap();
        let z = weld(0.005, 241);
        let alone = Engine::new(p).unwrap();
        assert_eq!(
            other.force_summary(&z, 0.005, 30.0).unwrap(),
            alone.force_summary(&z, 0.005, 30.0).unwrap()
        );
    }

    #[test]
    fn memory_bytes_counts_the_tables_and_grows_with_them() {
        let e = engine();
        let before = e.memory_bytes();
        // 0.25 s of four f64 tables at 4 µs: about 2 MB.
        assert!((1_900_000..2_200_000).contains(&before), "{before}");
        let z: Vec<f64> = (0..1001).map(|i| 1e-4 * (i as f64 * 0.05).sin()).collect();
        e.force_summary(&z, 0.005, 10.0 / 3.6).unwrap();
        assert!(e.memory_bytes() > 4 * before);
    }

    #[test]
    fn damping_shortens_the_ringing_and_keeps_p1() {
        use crate::model::TrackPreset;
        // A 2 mrad ramp over 400 mm at 40 km/h, then 1.2 m flat: the undamped P2 mode rings on.
        let z = ramp(2e-3, 0.4, 0.005, 1.6);
        let v = 40.0 / 3.6;
        let tail = |e: &Engine| {
            let h = e.time_history(&z, 0.005, v, 3001).unwrap();
            let t_end_ramp = 0.4 / v;
            // Largest |F| more than 50 ms after the ramp ends.
            h.t_s
                .iter()
                .zip(&h.force_n)
                .filter(|(t, _)| **t > t_end_ramp + 0.05)
                .fold(0.0f64, |m, (_, f)| m.max(f.abs()))
        };
        let undamped = tail(&engine());
        // Ballast (η 1.0) damps the P2 mode strongly; slab fastenings (η 0.2) much less.
        for (preset, most) in [
            (TrackPreset::BallastedConcrete, 0.3),
            (TrackPreset::Slab, 0.75),
        ] {
            let mut p = ModelParams::default();
            p.track = preset.apply(p.track);
            let e = Engine::new(p).unwrap();
            let damped = tail(&e);
            eprintln!("{preset}: ringing {damped} N vs {undamped} N undamped");
            assert!(damped < most * undamped, "{preset}: {damped} vs {undamped}");
            // P1 of a 25 mm ramp stays of the paper's order, 0.36·V (it is set by the rail and
            // contact spring and the support's high-frequency stiffness: a stiff pad raises it).
            let s = e
                .force_summary(&ramp(2e-3, 0.025, 0.005, 0.05), 0.005, 140.0 / 3.6)
                .unwrap();
            let p1 = s.max_n * 1e-3 / (140.0 / 3.6);
            eprintln!("{preset}: P1/V {p1}");
            assert!((0.3..0.7).contains(&p1), "{preset}: P1/V {p1}");
            assert!(low_frequency_peak_hz(&p).unwrap() > 20.0);
        }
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
