//! Synthetic rail welds and a synthetic track network, reproducible from a seed.
//!
//! Used by `weldforce demo`, by tests and by benchmarks, so that everybody works on the same
//! realistic population without shipping measured data.
//!
//! # Weld profiles
//! A profile is a 1 m digital-straightedge record at 5 mm (201 samples, heights in mm relative
//! to the chord between its end points, like a RAILPROF export). Its shape is one of the weld
//! types Section 7 of the paper describes, with the weld near the centre:
//! - **dip**: a hollow left by grinding or by non-homogeneous shrinkage, sometimes with a
//!   narrow proud crown in its centre (the paper's first weld in Fig. 10);
//! - **peak**: a proud, insufficiently ground weld;
//! - **step**: misaligned rail ends, a height step over 5–25 mm (the paper's second weld);
//!
//! plus, on many welds, **grinding marks** (a short, windowed undulation of 15–50 mm
//! wavelength around the weld), always **micro-roughness** (white noise on the 5 mm scale,
//! which the 5-point contact-patch filter mostly removes), and a gentle bow of the rail.
//!
//! The size is set by a [`Population`]: the maximum absolute inclination of the
//! 5-point-smoothed signal ([`crate::geometry::smoothed`], the same the analysis uses: the
//! average only where its whole window lies inside the record) is lognormal, by default with
//! the statistics of Table 2 (mean 3.75 mrad, coefficient of variation ≈ 0.7).
//! Each weld first draws its target inclination from that lognormal, then builds a shape, then
//! scales the shape so that its smoothed max inclination equals the target exactly (smoothing
//! and slopes are linear, so the max absolute slope scales with the heights).
//!
//! # Populations by line class
//! The paper's welds (Table 2) lie on conventional lines, and the conventional demo sections
//! (80 and 140 km/h) keep that population, so the paper's studies stay valid on them. Welds of
//! faster lines are accepted and ground to tighter straightness tolerances (EN 14730-2 and
//! EN 14587 set tighter weld geometry tolerances for faster lines) and the admissible inclination
//! falls with speed (3.2 mrad at 40 km/h to 1.0 at 300 km/h), so Table 2 on a 300 km/h line
//! would put 92 % of its welds over the limit. [`Population::UPGRADED`] (200 km/h: mean
//! 1.6 mrad, CoV 0.5) and [`Population::HIGH_SPEED`] (300 km/h: 0.8 mrad, CoV 0.5; three
//! quarters dips, as flash-butt welds with profile grinding leave few proud welds or steps)
//! are a plausible choice, not values quoted from a standard or measured on a network: they
//! are set so that, at the line speed, about 70–75 % of the welds are below 0.8 of the
//! admissible inclination, 10–15 % between 1.0 and 1.5 of it and 2–5 % above 1.5, the mix of
//! a maintained network.
//!
//! # Network
//! [`network`] lays out several track sections with different line speeds and rail types, a
//! few thousand welds along them (position in km, rail side; each weld drawn from its section's
//! population), and re-measures a share of the welds on a later date with slightly worse
//! geometry (the same shape, grown by 3–25 %, fresh roughness), as a trolley campaign a year
//! later would find.

use crate::geometry::{inclinations, smooth, Profile, ProfileError, MAX_ABS_HEIGHT_MM};
use crate::model::RailPreset;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;
use std::f64::consts::PI;

/// Sample interval of the synthetic straightedge (mm).
pub const SAMPLE_INTERVAL_MM: f64 = 5.0;
/// Samples per profile: 1 m at 5 mm, both ends included.
pub const SAMPLES: usize = 201;
/// Running-average width of the contact-patch filter the targets refer to.
pub const SMOOTHING_POINTS: usize = 5;
/// Mean of the max absolute inclination of the population (mrad, Table 2).
pub const MEAN_INCLINATION_MRAD: f64 = 3.75;
/// Coefficient of variation of the max absolute inclination (Table 2 gives 0.72).
pub const COV_INCLINATION: f64 = 0.7;
/// Default seed of the demo network and of tests (the paper's year).
pub const DEFAULT_SEED: u64 = 2008;

// Draws outside this band are drawn again: below it a weld is flatter than any straightedge
// resolves, above it the geometry is a broken rail rather than a weld (tail mass < 1e-4).
const MIN_TARGET_MRAD: f64 = 0.3;
const MAX_TARGET_MRAD: f64 = 40.0;

/// Parameters (μ, σ) of ln θ for a lognormal with the given mean and coefficient of variation.
pub fn lognormal_params(mean: f64, cov: f64) -> (f64, f64) {
    let s2 = (1.0 + cov * cov).ln();
    (mean.ln() - 0.5 * s2, s2.sqrt())
}

/// A weld population: the lognormal of the smoothed max inclination and the mix of weld types.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Population {
    /// Mean of the 5-point-smoothed max absolute inclination (mrad).
    pub mean_inclination_mrad: f64,
    /// Coefficient of variation of that inclination.
    pub cov_inclination: f64,
    /// Share of dips among the welds (0..=1).
    pub dip_share: f64,
    /// Share of proud welds (0..=1); the rest, 1 − dips − peaks, are misalignment steps.
    pub peak_share: f64,
}

impl Population {
    /// The paper's Table 2: conventional lines (mean 3.75 mrad, CoV 0.7), half of the welds
    /// dips, a quarter proud, a quarter steps.
    pub const TABLE_2: Self = Self {
        mean_inclination_mrad: MEAN_INCLINATION_MRAD,
        cov_inclination: COV_INCLINATION,
        dip_share: 0.5,
        peak_share: 0.25,
    };

    /// An upgraded line (160–250 km/h): welds accepted and ground to a tighter straightness
    /// than on conventional lines. A plausible choice, not a quoted standard (module docs).
    pub const UPGRADED: Self = Self {
        mean_inclination_mrad: 1.6,
        cov_inclination: 0.5,
        dip_share: 0.6,
        peak_share: 0.2,
    };

    /// A high-speed line (above 250 km/h): mostly flash-butt welds, profile-ground, with few
    /// proud welds and steps. A plausible choice, not a quoted standard (module docs).
    pub const HIGH_SPEED: Self = Self {
        mean_inclination_mrad: 0.8,
        cov_inclination: 0.5,
        dip_share: 0.75,
        peak_share: 0.15,
    };

    /// The population of a line class by its line speed: up to 160 km/h conventional (Table 2),
    /// up to 250 km/h upgraded, above that high-speed.
    pub fn for_line_speed(line_speed_kmh: f64) -> Self {
        if line_speed_kmh <= 160.0 {
            Self::TABLE_2
        } else if line_speed_kmh <= 250.0 {
            Self::UPGRADED
        } else {
            Self::HIGH_SPEED
        }
    }
}

/// A standard normal draw (Box–Muller; one of the pair is enough here).
fn standard_normal(rng: &mut impl Rng) -> f64 {
    // 1 - u lies in (0, 1], so the logarithm is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// Which weld type a shape represents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WeldKind {
    /// A hollow, possibly with a narrow crown in its centre.
    Dip,
    /// A proud weld.
    Peak,
    /// Misaligned rail ends.
    Step,
}

/// The deterministic part of a weld's shape (everything except the roughness), in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct WeldShape {
    /// The weld type.
    pub kind: WeldKind,
    /// Position of the weld centre along the record (mm from the first sample).
    pub centre_mm: f64,
    /// Amplitude of the main feature (mm; negative for a dip).
    pub amplitude_mm: f64,
    /// Width of the main feature (mm): Gaussian σ for a dip, half-width for a peak, ramp
    /// length for a step.
    pub width_mm: f64,
    /// Amplitude of the central crown of a dip (mm, 0 when none).
    pub crown_mm: f64,
    /// Amplitude of the grinding marks (mm, 0 when none).
    pub grinding_mm: f64,
    /// Wavelength of the grinding marks (mm).
    pub grinding_wavelength_mm: f64,
    /// Half-length of the ground zone (mm).
    pub grinding_half_length_mm: f64,
    /// Phase of the grinding marks (rad).
    pub grinding_phase: f64,
    /// Mid-record sag of the rail bow (mm).
    pub bow_mm: f64,
    /// Roughness as a fraction of the feature's smoothed max inclination (slope 3σ ≈ fraction).
    pub roughness_fraction: f64,
}

impl WeldShape {
    /// Draws a shape of the Table 2 mix of types: type, dimensions and the optional components.
    pub fn random(rng: &mut impl Rng) -> Self {
        Self::random_of(rng, &Population::TABLE_2)
    }

    /// Draws a shape with the mix of weld types of `population`.
    pub fn random_of(rng: &mut impl Rng, population: &Population) -> Self {
        let u: f64 = rng.random();
        let kind = if u < population.dip_share {
            WeldKind::Dip
        } else if u < population.dip_share + population.peak_share {
            WeldKind::Peak
        } else {
            WeldKind::Step
        };
        let (amplitude_mm, width_mm) = match kind {
            WeldKind::Dip => (-rng.random_range(0.1..0.6), rng.random_range(15.0..60.0)),
            WeldKind::Peak => (rng.random_range(0.05..0.4), rng.random_range(10.0..35.0)),
            WeldKind::Step => {
                let a: f64 = rng.random_range(0.1..1.5);
                let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                (sign * a, rng.random_range(5.0..25.0))
            }
        };
        let crown_mm = if kind == WeldKind::Dip && rng.random::<f64>() < 0.35 {
            rng.random_range(0.05..0.4) * amplitude_mm.abs()
        } else {
            0.0
        };
        let grinding_mm = if rng.random::<f64>() < 0.55 {
            rng.random_range(0.05..0.3) * amplitude_mm.abs()
        } else {
            0.0
        };
        Self {
            kind,
            centre_mm: 500.0 + rng.random_range(-30.0..30.0),
            amplitude_mm,
            width_mm,
            crown_mm,
            grinding_mm,
            grinding_wavelength_mm: rng.random_range(15.0..50.0),
            grinding_half_length_mm: rng.random_range(50.0..150.0),
            grinding_phase: rng.random_range(0.0..2.0 * PI),
            bow_mm: rng.random_range(-0.15..0.15),
            roughness_fraction: rng.random_range(0.05..0.4),
        }
    }

    /// Heights of the deterministic part at x (mm from the first sample).
    fn height_at(&self, x: f64) -> f64 {
        let d = x - self.centre_mm;
        let main = match self.kind {
            WeldKind::Dip => {
                let g = (-0.5 * (d / self.width_mm).powi(2)).exp();
                let crown = (-0.5 * (d / 6.0).powi(2)).exp();
                self.amplitude_mm * g + self.crown_mm * crown
            }
            // A plateau with smooth flanks: 4th-power Gaussian.
            WeldKind::Peak => self.amplitude_mm * (-(d / self.width_mm).powi(4)).exp(),
            // A smooth step from 0 to amplitude over width_mm.
            WeldKind::Step => 0.5 * self.amplitude_mm * (1.0 + (2.0 * d / self.width_mm).tanh()),
        };
        let window = (-0.5 * (d / self.grinding_half_length_mm).powi(2) * 4.0).exp();
        let grinding = self.grinding_mm
            * window
            * (2.0 * PI * d / self.grinding_wavelength_mm + self.grinding_phase).sin();
        let t = x / 1000.0;
        let bow = -4.0 * self.bow_mm * t * (1.0 - t);
        main + grinding + bow
    }

    /// Renders the shape with fresh roughness, relative to the end-point chord (unscaled).
    pub fn render(&self, rng: &mut impl Rng) -> Vec<f64> {
        let mut z: Vec<f64> = (0..SAMPLES)
            .map(|i| self.height_at(i as f64 * SAMPLE_INTERVAL_MM))
            .collect();
        let feature = smoothed_max_inclination_mrad(&z);
        // Smoothed 5-point noise of std r has slope std ≈ 0.283 r / 5 mm; its max over a record
        // is about 3 std: set r so that max ≈ roughness_fraction × feature inclination.
        let r = self.roughness_fraction * feature * 1e-3 * SAMPLE_INTERVAL_MM / (3.0 * 0.283);
        for v in z.iter_mut() {
            *v += r * standard_normal(rng);
        }
        remove_chord(&mut z);
        z
    }
}

/// Subtracts the line through the first and last sample (heights relative to the chord).
fn remove_chord(z: &mut [f64]) {
    let n = z.len();
    if n < 2 {
        return;
    }
    let (a, b) = (z[0], z[n - 1]);
    for (i, v) in z.iter_mut().enumerate() {
        *v -= a + (b - a) * i as f64 / (n - 1) as f64;
    }
}

/// Max absolute inclination (mrad) of the 5-point-smoothed 5 mm signal, smoothed by the rule
/// the analysis applies ([`smooth`] is the slice form of [`crate::geometry::smoothed`]).
pub fn smoothed_max_inclination_mrad(z_mm: &[f64]) -> f64 {
    inclinations(&smooth(z_mm, SMOOTHING_POINTS), SAMPLE_INTERVAL_MM).max_abs_inclination_mrad
}

/// A generated weld: its shape, target inclination and the validated profile.
#[derive(Debug, Clone)]
pub struct SynthWeld {
    /// The deterministic shape.
    pub shape: WeldShape,
    /// The smoothed max absolute inclination the profile was scaled to (mrad).
    pub target_inclination_mrad: f64,
    /// The profile (201 samples at 5 mm).
    pub profile: Profile,
}

/// Generator of weld profiles with lognormal max inclinations, reproducible from a seed.
#[derive(Debug, Clone)]
pub struct WeldGenerator {
    rng: Pcg64,
    population: Population,
    mu: f64,
    sigma: f64,
}

impl WeldGenerator {
    /// A generator of the Table 2 population (mean 3.75 mrad, CoV 0.7).
    pub fn new(seed: u64) -> Self {
        Self::with_population(seed, Population::TABLE_2)
    }

    /// A generator whose max inclinations have the given mean (mrad) and CoV (Table 2's mix
    /// of weld types).
    pub fn with_distribution(seed: u64, mean_mrad: f64, cov: f64) -> Self {
        Self::with_population(
            seed,
            Population {
                mean_inclination_mrad: mean_mrad,
                cov_inclination: cov,
                ..Population::TABLE_2
            },
        )
    }

    /// A generator of the given population.
    pub fn with_population(seed: u64, population: Population) -> Self {
        let mut g = Self {
            rng: Pcg64::seed_from_u64(seed),
            population,
            mu: 0.0,
            sigma: 0.0,
        };
        g.set_population(population);
        g
    }

    /// Draws the next welds from another population, continuing the same random stream (so
    /// that what was drawn before does not change).
    pub fn set_population(&mut self, population: Population) {
        let (mu, sigma) =
            lognormal_params(population.mean_inclination_mrad, population.cov_inclination);
        self.population = population;
        self.mu = mu;
        self.sigma = sigma;
    }

    /// The population the next welds are drawn from.
    pub fn population(&self) -> &Population {
        &self.population
    }

    /// Draws a target inclination (mrad) from the lognormal, within the plausible band.
    pub fn draw_target_mrad(&mut self) -> f64 {
        loop {
            let t = (self.mu + self.sigma * standard_normal(&mut self.rng)).exp();
            if (MIN_TARGET_MRAD..=MAX_TARGET_MRAD).contains(&t) {
                return t;
            }
        }
    }

    /// The next weld of the population.
    pub fn next_weld(&mut self) -> SynthWeld {
        let target = self.draw_target_mrad();
        loop {
            let shape = WeldShape::random_of(&mut self.rng, &self.population);
            if let Ok(w) = self.realise(shape, target) {
                return w;
            }
        }
    }

    /// The next profile of the population.
    pub fn next_profile(&mut self) -> Profile {
        self.next_weld().profile
    }

    /// The same weld measured again later: its shape grown by `growth` (e.g. 1.1 = 10 %
    /// steeper), fresh roughness. Falls back to the unchanged target if growth overflows.
    pub fn remeasure(&mut self, weld: &SynthWeld, growth: f64) -> SynthWeld {
        let target = (weld.target_inclination_mrad * growth).min(MAX_TARGET_MRAD);
        for _ in 0..8 {
            if let Ok(w) = self.realise(weld.shape.clone(), target) {
                return w;
            }
        }
        weld.clone()
    }

    /// Renders a shape and scales it to the target inclination; errors if it cannot validate.
    fn realise(&mut self, shape: WeldShape, target: f64) -> Result<SynthWeld, ProfileError> {
        let mut z = shape.render(&mut self.rng);
        let current = smoothed_max_inclination_mrad(&z);
        if !(current.is_finite() && current > 0.0) {
            return Err(ProfileError {
                row: None,
                reason: "degenerate shape".into(),
            });
        }
        let k = target / current;
        for v in z.iter_mut() {
            *v *= k;
        }
        if z.iter().any(|v| v.abs() > MAX_ABS_HEIGHT_MM) {
            return Err(ProfileError {
                row: None,
                reason: "heights out of range".into(),
            });
        }
        let profile = Profile::from_heights(SAMPLE_INTERVAL_MM, z)?;
        Ok(SynthWeld {
            shape,
            target_inclination_mrad: target,
            profile,
        })
    }
}

/// `n` profiles of the Table 2 population from `seed` (for benchmarks and tests).
pub fn profiles(seed: u64, n: usize) -> Vec<Profile> {
    let mut g = WeldGenerator::new(seed);
    (0..n).map(|_| g.next_profile()).collect()
}

/// A track section of the synthetic network, serialisable as the body that creates it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthSection {
    /// Section identifier.
    pub section_id: String,
    /// Human-readable name.
    pub name: String,
    /// Line speed (km/h).
    pub line_speed_kmh: f64,
    /// Rail type.
    pub rail: RailPreset,
    /// Kilometre post where the section begins.
    #[serde(skip)]
    pub start_km: f64,
    /// The population its welds are drawn from (by line class).
    #[serde(skip)]
    pub population: Population,
}

/// One weld measurement, serialisable as an item of a JSON measurement upload.
#[derive(Debug, Clone, Serialize)]
pub struct SynthMeasurement {
    /// Client key of the measurement.
    pub measurement_id: String,
    /// Weld identifier (the same for re-measurements of a weld).
    pub weld_id: String,
    /// Section the weld lies in.
    #[serde(skip)]
    pub section_id: String,
    /// When it was measured (RFC 3339, UTC).
    pub measured_at: String,
    /// Position along the line (km).
    pub position_km: f64,
    /// Which rail: "left" or "right".
    pub rail_side: String,
    /// Sample interval (mm).
    pub sample_interval_mm: f64,
    /// Heights (mm).
    pub heights_mm: Vec<f64>,
    /// Smoothed max absolute inclination the heights were generated for (mrad).
    #[serde(skip)]
    pub target_inclination_mrad: f64,
}

/// The whole synthetic network: sections and their measurements (oldest first per weld).
#[derive(Debug, Clone)]
pub struct Network {
    /// The track sections.
    pub sections: Vec<SynthSection>,
    /// All measurements, in section order, each weld's first measurement before its repeat.
    pub measurements: Vec<SynthMeasurement>,
}

impl Network {
    /// The measurements of one section.
    pub fn section_measurements<'a>(
        &'a self,
        section_id: &'a str,
    ) -> impl Iterator<Item = &'a SynthMeasurement> + 'a {
        self.measurements
            .iter()
            .filter(move |m| m.section_id == section_id)
    }

    /// Number of distinct welds.
    pub fn weld_count(&self) -> usize {
        let mut ids: Vec<&str> = self
            .measurements
            .iter()
            .map(|m| m.weld_id.as_str())
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }
}

/// How to lay out the synthetic network.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Welds per section (each measured once, some twice).
    pub welds_per_section: usize,
    /// Share of welds measured again a year later (0..=1).
    pub remeasured_share: f64,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        Self {
            seed: DEFAULT_SEED,
            welds_per_section: 500,
            remeasured_share: 0.15,
        }
    }
}

/// The five sections of the demo network: a spread of line speeds and both rail types.
pub fn demo_sections() -> Vec<SynthSection> {
    let s = |id: &str, name: &str, v: f64, rail: RailPreset, km: f64| SynthSection {
        section_id: id.into(),
        name: name.into(),
        line_speed_kmh: v,
        rail,
        start_km: km,
        population: Population::for_line_speed(v),
    };
    vec![
        s(
            "regional-north",
            "Regional line North",
            80.0,
            RailPreset::E54E1,
            12.0,
        ),
        s(
            "intercity-east",
            "Intercity line East",
            140.0,
            RailPreset::E54E1,
            3.5,
        ),
        s(
            "intercity-west",
            "Intercity line West",
            140.0,
            RailPreset::E60E1,
            41.0,
        ),
        s(
            "upgraded-south",
            "Upgraded line South",
            200.0,
            RailPreset::E60E1,
            78.2,
        ),
        s(
            "highspeed-link",
            "High-speed link",
            300.0,
            RailPreset::E60E1,
            0.8,
        ),
    ]
}

/// Formats a UNIX time (s) as RFC 3339 in UTC.
fn rfc3339(unix_s: i64) -> String {
    time::OffsetDateTime::from_unix_timestamp(unix_s)
        .ok()
        .and_then(|t| {
            t.format(&time::format_description::well_known::Rfc3339)
                .ok()
        })
        .unwrap_or_else(|| "1970-01-01T00:00:00Z".into())
}

// First campaign: spring 2024; repeat campaign: spring 2025 (UNIX seconds).
const CAMPAIGN_1_START: i64 = 1_709_280_000; // 2024-03-01T08:00:00Z
const CAMPAIGN_2_START: i64 = 1_740_816_000; // 2025-03-01T08:00:00Z
const CAMPAIGN_DAYS: i64 = 90;

/// Generates the demo network ([`demo_sections`]) with the given layout.
pub fn network(config: &NetworkConfig) -> Network {
    network_of(demo_sections(), config)
}

/// Generates a network of the given sections, each weld drawn from its section's population.
pub fn network_of(sections: Vec<SynthSection>, config: &NetworkConfig) -> Network {
    let mut gen = WeldGenerator::new(config.seed);
    let mut layout = Pcg64::seed_from_u64(config.seed ^ 0x5EC7_1075);
    let mut measurements = Vec::new();
    for (si, sec) in sections.iter().enumerate() {
        // One random stream for the whole network: the conventional sections come first and
        // draw exactly the welds they drew before line classes had their own populations.
        gen.set_population(sec.population);
        let mut km = sec.start_km;
        // Each section is measured along the line over the campaign, a stretch a day.
        let day_offset = (si as i64 * 11) % CAMPAIGN_DAYS;
        for wi in 0..config.welds_per_section {
            // Thermite welds every 20–120 m along the line, on one rail or the other.
            km += layout.random_range(0.02..0.12);
            let rail_side = if layout.random::<bool>() {
                "left"
            } else {
                "right"
            };
            let weld_id = format!("{}-{:05}", sec.section_id, wi + 1);
            let day = (day_offset
                + wi as i64 * CAMPAIGN_DAYS / config.welds_per_section.max(1) as i64)
                % CAMPAIGN_DAYS;
            let t1 = CAMPAIGN_1_START + day * 86_400 + layout.random_range(0..8 * 3600);
            let weld = gen.next_weld();
            let position_km = (km * 1000.0).round() / 1000.0;
            let mk = |w: &SynthWeld, id: String, t: i64| SynthMeasurement {
                measurement_id: id,
                weld_id: weld_id.clone(),
                section_id: sec.section_id.clone(),
                measured_at: rfc3339(t),
                position_km,
                rail_side: rail_side.to_string(),
                sample_interval_mm: w.profile.dx_mm,
                heights_mm: w.profile.z_mm.clone(),
                target_inclination_mrad: w.target_inclination_mrad,
            };
            measurements.push(mk(&weld, format!("{weld_id}-2024"), t1));
            if layout.random::<f64>() < config.remeasured_share {
                let growth = layout.random_range(1.03..1.25);
                let again = gen.remeasure(&weld, growth);
                let t2 = CAMPAIGN_2_START + day * 86_400 + layout.random_range(0..8 * 3600);
                measurements.push(mk(&again, format!("{weld_id}-2025"), t2));
            }
        }
    }
    Network {
        sections,
        measurements,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_sd(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, v.sqrt())
    }

    #[test]
    fn lognormal_parameters_match_mean_and_cov() {
        let (mu, s) = lognormal_params(3.75, 0.7);
        let mean = (mu + 0.5 * s * s).exp();
        let cov = ((s * s).exp() - 1.0).sqrt();
        assert!((mean - 3.75).abs() < 1e-12 && (cov - 0.7).abs() < 1e-12);
    }

    #[test]
    fn population_recovers_table2_distribution() {
        let mut g = WeldGenerator::new(7);
        let n = 4000;
        let mut theta = Vec::with_capacity(n);
        for _ in 0..n {
            let w = g.next_weld();
            // The profile itself, measured as the analysis measures it, must hit the target.
            let got = crate::geometry::smoothed(&w.profile, SMOOTHING_POINTS)
                .expect("201 samples")
                .inclinations()
                .max_abs_inclination_mrad;
            assert!((got - w.target_inclination_mrad).abs() < 1e-9 * got.max(1.0));
            theta.push(got);
        }
        let (m, sd) = mean_sd(&theta);
        // Standard errors for n = 4000: mean ≈ 0.04 mrad, CoV ≈ 0.025.
        assert!((m - 3.75).abs() < 0.2, "mean {m}");
        assert!((sd / m - 0.7).abs() < 0.1, "cov {}", sd / m);
        let ln: Vec<f64> = theta.iter().map(|t| t.ln()).collect();
        let (lm, ls) = mean_sd(&ln);
        let (mu, s) = lognormal_params(3.75, 0.7);
        assert!((lm - mu).abs() < 0.05, "mu {lm} vs {mu}");
        assert!((ls - s).abs() < 0.04, "sigma {ls} vs {s}");
        // Lognormal, not just the right moments: the median is e^μ.
        theta.sort_by(f64::total_cmp);
        let median = theta[n / 2];
        assert!((median / mu.exp() - 1.0).abs() < 0.05, "median {median}");
    }

    /// The smoothed max inclinations (as the analysis measures them) and the weld types of `n`
    /// welds of a population.
    fn sample(population: Population, seed: u64, n: usize) -> (Vec<f64>, [usize; 3]) {
        let mut g = WeldGenerator::with_population(seed, population);
        let mut kinds = [0usize; 3];
        let theta = (0..n)
            .map(|_| {
                let w = g.next_weld();
                kinds[w.shape.kind as usize] += 1;
                crate::geometry::smoothed(&w.profile, SMOOTHING_POINTS)
                    .expect("201 samples")
                    .inclinations()
                    .max_abs_inclination_mrad
            })
            .collect();
        (theta, kinds)
    }

    #[test]
    fn each_line_class_has_its_population_and_high_speed_is_tighter() {
        let sections = demo_sections();
        for s in &sections {
            let want = match s.line_speed_kmh as u32 {
                80 | 140 => Population::TABLE_2,
                200 => Population::UPGRADED,
                _ => Population::HIGH_SPEED,
            };
            assert_eq!(s.population, want, "{}", s.section_id);
        }
        let n = 3000;
        let mut moments = Vec::new();
        for (pop, seed) in [
            (Population::TABLE_2, 21),
            (Population::UPGRADED, 22),
            (Population::HIGH_SPEED, 23),
        ] {
            let (theta, kinds) = sample(pop, seed, n);
            let (m, sd) = mean_sd(&theta);
            // Standard errors for n = 3000: mean ≈ 1.3 % (CoV 0.7), CoV ≈ 0.03. The 0.3 mrad
            // floor redraws ~3 % of the high-speed population: its mean rises by ~1 %.
            assert!(
                (m / pop.mean_inclination_mrad - 1.0).abs() < 0.05,
                "{pop:?}: mean {m}"
            );
            assert!(
                (sd / m - pop.cov_inclination).abs() < 0.08,
                "{pop:?}: cov {}",
                sd / m
            );
            let dips = kinds[WeldKind::Dip as usize] as f64 / n as f64;
            assert!((dips - pop.dip_share).abs() < 0.04, "{pop:?}: dips {dips}");
            moments.push((m, sd));
        }
        // Smaller mean and spread with speed, the high-speed link well inside Table 2.
        assert!(moments
            .windows(2)
            .all(|w| w[1].0 < w[0].0 && w[1].1 < w[0].1));
        assert!(moments[2].0 < 0.3 * moments[0].0 && moments[2].1 < 0.2 * moments[0].1);

        // On the demo network: the conventional sections keep drawing Table 2, and the share of
        // welds over the QI limit at the line speed is a maintained network's, not a crisis.
        let net = network(&NetworkConfig::default());
        let qi = crate::geometry::QiTable::default();
        let over = |id: &str| {
            let sec = net
                .sections
                .iter()
                .find(|s| s.section_id == id)
                .expect("demo section");
            let q: Vec<f64> = net
                .section_measurements(id)
                .filter(|m| m.measurement_id.ends_with("-2024"))
                .map(|m| {
                    let p = Profile::from_heights(m.sample_interval_mm, m.heights_mm.clone())
                        .expect("valid");
                    let i = crate::geometry::smoothed(&p, SMOOTHING_POINTS)
                        .expect("201 samples")
                        .inclinations();
                    qi.qi(i.max_abs_inclination_25mm_mrad, sec.line_speed_kmh)
                })
                .collect();
            q.iter().filter(|&&v| v > 1.0).count() as f64 / q.len() as f64
        };
        // Measured (seed 2008): 41 % / 57 % on Table 2 at 80 / 140 km/h, 17 % at 200, 13 % at
        // 300 km/h (91 % when the high-speed link drew Table 2).
        assert!((0.3..0.7).contains(&over("intercity-east")));
        for id in ["upgraded-south", "highspeed-link"] {
            assert!((0.05..0.3).contains(&over(id)), "{id}: {}", over(id));
        }
    }

    #[test]
    fn every_profile_validates_with_mixed_shapes() {
        let mut g = WeldGenerator::new(11);
        let mut kinds = [0usize; 3];
        for _ in 0..1500 {
            let w = g.next_weld();
            let p = &w.profile;
            assert_eq!(p.z_mm.len(), SAMPLES);
            assert_eq!(p.dx_mm, SAMPLE_INTERVAL_MM);
            Profile::from_heights(p.dx_mm, p.z_mm.clone()).expect("valid profile");
            assert!(p.z_mm[0].abs() < 1e-12 && p.z_mm[SAMPLES - 1].abs() < 1e-12);
            kinds[w.shape.kind as usize] += 1;
        }
        assert!(kinds.iter().all(|&k| k > 200), "{kinds:?}");
    }

    #[test]
    fn generation_is_deterministic_for_a_seed() {
        assert_eq!(profiles(42, 20), profiles(42, 20));
        assert_ne!(profiles(42, 5), profiles(43, 5));
        let cfg = NetworkConfig {
            welds_per_section: 40,
            ..NetworkConfig::default()
        };
        let (a, b) = (network(&cfg), network(&cfg));
        assert_eq!(a.measurements.len(), b.measurements.len());
        for (x, y) in a.measurements.iter().zip(&b.measurements) {
            assert_eq!(x.measurement_id, y.measurement_id);
            assert_eq!(x.measured_at, y.measured_at);
            assert_eq!(x.heights_mm, y.heights_mm);
        }
    }

    #[test]
    fn network_layout_and_remeasurements() {
        let net = network(&NetworkConfig::default());
        assert_eq!(net.sections.len(), 5);
        assert_eq!(net.weld_count(), 2500);
        let speeds: Vec<f64> = net.sections.iter().map(|s| s.line_speed_kmh).collect();
        assert!(speeds.contains(&80.0) && speeds.contains(&300.0));
        assert!(net.sections.iter().any(|s| s.rail == RailPreset::E54E1));
        assert!(net.sections.iter().any(|s| s.rail == RailPreset::E60E1));
        let repeats: Vec<&SynthMeasurement> = net
            .measurements
            .iter()
            .filter(|m| m.measurement_id.ends_with("-2025"))
            .collect();
        let share = repeats.len() as f64 / 2500.0;
        assert!((0.1..0.2).contains(&share), "share {share}");
        let mut ids: Vec<&str> = net
            .measurements
            .iter()
            .map(|m| m.measurement_id.as_str())
            .collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(
            ids.len(),
            net.measurements.len(),
            "measurement ids are unique"
        );
        for r in &repeats {
            let first = net
                .measurements
                .iter()
                .find(|m| m.weld_id == r.weld_id && m.measurement_id.ends_with("-2024"))
                .expect("first measurement");
            assert!(r.target_inclination_mrad > first.target_inclination_mrad);
            assert!(r.measured_at > first.measured_at);
            assert_eq!(r.position_km, first.position_km);
            assert_eq!(r.rail_side, first.rail_side);
            assert!(time::OffsetDateTime::parse(
                &r.measured_at,
                &time::format_description::well_known::Rfc3339
            )
            .is_ok());
        }
        // Positions increase along each section; sides are both used.
        for s in &net.sections {
            let pos: Vec<f64> = net
                .section_measurements(&s.section_id)
                .filter(|m| m.measurement_id.ends_with("-2024"))
                .map(|m| m.position_km)
                .collect();
            assert!(pos.windows(2).all(|w| w[1] > w[0]));
            assert!(pos[0] > s.start_km);
        }
        assert!(net.measurements.iter().any(|m| m.rail_side == "left"));
        assert!(net.measurements.iter().any(|m| m.rail_side == "right"));
        let json = serde_json::to_value(&net.measurements[0]).expect("serialise");
        assert!(json.get("heights_mm").is_some() && json.get("section_id").is_none());
    }
}

/// The level mix the README quotes: `cargo test --release --lib level_mix -- --ignored
/// --nocapture`. Per section, the latest measurement of each weld, QI at the line speed.
#[cfg(test)]
mod level_mix {
    use super::*;
    use crate::geometry::{smoothed, QiTable};

    /// Shares (%) ok / alert / intervention / immediate and of QI > 1, per section and for
    /// the network. The default levels (0.8 / 1.0 / 1.5 of θ_adm, lower bounds inclusive) are
    /// repeated here: the levels live in `stats`, above this layer.
    fn report(label: &str, sections: Vec<SynthSection>) {
        let net = network_of(sections, &NetworkConfig::default());
        let table = QiTable::default();
        let pct = |c: &[usize; 5], n: usize| c.map(|k| 100.0 * k as f64 / n.max(1) as f64);
        let (mut total, mut welds) = ([0usize; 5], 0);
        eprintln!("{label}: section, θ mean / CoV (mrad), QI > 1, ok / alert / intervention / immediate (%)");
        for s in &net.sections {
            let ms: Vec<&SynthMeasurement> = net.section_measurements(&s.section_id).collect();
            let (mut c, mut theta) = ([0usize; 5], Vec::new());
            for (i, m) in ms.iter().enumerate() {
                if ms.get(i + 1).is_some_and(|next| next.weld_id == m.weld_id) {
                    continue;
                }
                let p = Profile::from_heights(m.sample_interval_mm, m.heights_mm.clone())
                    .expect("valid");
                let inc = smoothed(&p, SMOOTHING_POINTS)
                    .expect("201 samples")
                    .inclinations();
                let q = table.qi(inc.max_abs_inclination_25mm_mrad, s.line_speed_kmh);
                theta.push(inc.max_abs_inclination_mrad);
                c[[0.8, 1.0, 1.5].iter().filter(|&&l| q >= l).count()] += 1;
                c[4] += usize::from(q > 1.0);
            }
            let n = theta.len() as f64;
            let mean = theta.iter().sum::<f64>() / n;
            let sd = (theta.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let f = pct(&c, theta.len());
            eprintln!(
                "  {:>15} {:>3} km/h: θ {mean:.2} / {:.2}, QI>1 {:.1}, {:.1} / {:.1} / {:.1} / {:.1}",
                s.section_id, s.line_speed_kmh, sd / mean, f[4], f[0], f[1], f[2], f[3]
            );
            (0..5).for_each(|k| total[k] += c[k]);
            welds += theta.len();
        }
        let f = pct(&total, welds);
        eprintln!(
            "  {:>24}: QI>1 {:.1}, {:.1} / {:.1} / {:.1} / {:.1}",
            "network", f[4], f[0], f[1], f[2], f[3]
        );
    }

    #[test]
    #[ignore = "prints the README's figures"]
    fn print_level_mix_per_section() {
        report("demo populations by line class", demo_sections());
        let mut table2 = demo_sections();
        table2
            .iter_mut()
            .for_each(|s| s.population = Population::TABLE_2);
        report("Table 2 on every section (before)", table2);
    }
}
