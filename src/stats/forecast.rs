//! Forecast of Section 8: from the mean and spread of the max absolute inclination of a weld
//! population (a geometry scan, no forces computed), the lognormal distribution of the max
//! dynamic force per speed through F = γ·V·θ: the same σ, μ shifted by ln(γ·V).
//!
//! That algebra (the paper's, kept as `force`) leaves out the scatter of the welds about the
//! regression line, so it understates the spread (Table 2: SD 9.2 kN at 40 km/h where the
//! algebra gives 5.7 kN). With a population's [`PopulationUncertainty`] the forecast adds
//! `force_with_scatter` (ln F ~ N(μ_θ + ln(γ·V) + m_V, σ_θ² + s_V²)) and bootstrap intervals
//! of γ and of the exceedance probability (see [`super::uncertainty`]).

use super::lognormal::{density, Density, LognormalFit};
use super::uncertainty::{percentile_ci95, PopulationUncertainty};
use super::{finite, kmh_to_mps, Outcome, Unit};
use crate::analysis::{MAX_SPEED_KMH, MIN_SPEED_KMH};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};
use std::sync::Arc;

/// γ of Eq. 41 for rail welds on 54E1 rail, kN per (m/s · mrad).
pub const PAPER_GAMMA: f64 = 0.19;
/// Table 1's static wheel load Q, kN: a dynamic force beyond it means contact loss.
pub const STATIC_WHEEL_LOAD_KN: f64 = 112.5;
/// Table 2's coefficient of variation of the max abs inclination (used when no spread is given).
pub const TABLE2_INCLINATION_COV: f64 = 0.72;
/// Table 2's speeds, km/h (used when none are given).
pub const TABLE2_SPEEDS_KMH: [f64; 5] = [40.0, 80.0, 140.0, 200.0, 300.0];
/// Welds with results a network needs before its own pooled γ is used.
pub const MIN_WELDS_FOR_NETWORK_GAMMA: usize = 30;

/// How the spread of the inclination is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dispersion {
    /// Standard deviation, mrad.
    Sd(f64),
    /// Coefficient of variation sd / mean.
    Cov(f64),
    /// Not given: Table 2's CoV 0.72.
    Table2Cov,
}

/// Where γ came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GammaSource {
    /// Given in the request.
    Request,
    /// The network's own pooled fit (≥ 30 welds with results).
    NetworkPooledFit,
    /// The pooled fit of the chosen population (one section or one rail profile, ≥ 30 welds
    /// with results).
    PopulationPooledFit,
    /// The paper's 0.19 (Eq. 41).
    PaperDefault,
}

/// What a forecast needs.
#[derive(Clone, Debug, PartialEq)]
pub struct ForecastInput {
    /// Mean of the max abs inclination, mrad.
    pub mean_inclination_mrad: f64,
    /// Its spread.
    pub dispersion: Dispersion,
    /// Speeds, km/h.
    pub speeds_kmh: Vec<f64>,
    /// Force threshold, kN.
    pub threshold_kn: f64,
    /// Number of welds for the expected count (optional).
    pub welds: Option<u64>,
    /// γ, kN per (m/s · mrad).
    pub gamma: f64,
    /// Where γ came from.
    pub gamma_source: GammaSource,
    /// Grid points of each density (0 = none).
    pub density_points: usize,
    /// The population's scatter about its pooled line and its bootstrap (None: the paper's
    /// algebra only, e.g. fewer than [`MIN_WELDS_FOR_NETWORK_GAMMA`] welds with results).
    pub uncertainty: Option<Arc<PopulationUncertainty>>,
}

/// One invalid input field.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FieldProblem {
    /// Field (query parameter) name.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

/// The forecast's input was invalid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("invalid forecast input: {}", .problems.iter().map(|p| format!("{}: {}", p.field, p.reason)).collect::<Vec<_>>().join("; "))]
pub struct ForecastError {
    /// Every problem found.
    pub problems: Vec<FieldProblem>,
}

/// A lognormal with its percentiles, for one quantity of the forecast.
#[derive(Clone, Debug, PartialEq)]
pub struct ForecastDistribution {
    /// The distribution.
    pub fit: LognormalFit,
}

impl Serialize for ForecastDistribution {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let f = &self.fit;
        let u = f.unit;
        let mut m = serializer.serialize_map(Some(10))?;
        m.serialize_entry(&format!("mu_ln_{}", u.suffix()), &f.mu)?;
        m.serialize_entry("sigma_ln", &f.sigma)?;
        m.serialize_entry(&u.key("mean"), &finite(f.mean()))?;
        m.serialize_entry(&u.key("sd"), &finite(f.sd()))?;
        m.serialize_entry("cov", &finite(f.sd() / f.mean()))?;
        m.serialize_entry(&u.key("median"), &finite(f.median()))?;
        for (name, p) in [("p90", 0.90), ("p95", 0.95), ("p99", 0.99), ("p999", 0.999)] {
            m.serialize_entry(&u.key(name), &f.quantile(p))?;
        }
        m.end()
    }
}

/// The forecast at one speed with the welds' scatter about the regression.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScatterForecast {
    /// Distribution of the max abs dynamic force, kN: ln F ~ N(μ_θ + ln(γ·V) + m_V, σ_θ² + s_V²).
    #[serde(flatten)]
    pub force: ForecastDistribution,
    /// P(F > threshold) for one weld.
    pub probability_above_threshold: f64,
    /// welds × P(F > threshold), when `welds` was given.
    pub expected_welds_above_threshold: Option<f64>,
    /// m_V: mean log residual about the population's pooled line.
    pub log_residual_mean: f64,
    /// s_V: standard deviation of the log residuals.
    pub log_residual_sd: f64,
    /// Welds with residuals at the speed used (the fewer of the two when interpolating).
    pub residual_welds: usize,
    /// The one or two population speeds m_V and s_V come from, km/h.
    pub residual_speeds_kmh: Vec<f64>,
}

/// Bootstrap interval of the with-scatter exceedance probability at one speed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpeedBootstrap {
    /// 2.5 % percentile of P(F > threshold) over the resamples.
    pub probability_above_threshold_ci95_low: f64,
    /// 97.5 % percentile.
    pub probability_above_threshold_ci95_high: f64,
}

/// Bootstrap interval of the population's γ.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GammaBootstrap {
    /// Resamples drawn.
    pub resamples: usize,
    /// Their seed.
    pub seed: u64,
    /// The population's γ̂ (pooled, forward, all points), kN per (m/s · mrad).
    pub gamma_kn_per_mps_mrad: f64,
    /// 2.5 % percentile of γ* over the resamples.
    pub gamma_ci95_low_kn_per_mps_mrad: Option<f64>,
    /// 97.5 % percentile of γ*.
    pub gamma_ci95_high_kn_per_mps_mrad: Option<f64>,
}

/// One sentence per forecast method, so that a reader of the JSON knows which is which.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForecastMethods {
    /// What `force` (and the per-speed probability, count and density beside it) is.
    pub force: String,
    /// What `force_with_scatter` is.
    pub force_with_scatter: String,
    /// What `bootstrap` and `gamma_bootstrap` are.
    pub bootstrap: String,
}

/// The forecast at one speed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpeedForecast {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Distribution of the max abs dynamic force, kN (the paper's Section 8 algebra).
    pub force: ForecastDistribution,
    /// P(F > threshold) for one weld (paper algebra).
    pub probability_above_threshold: f64,
    /// welds × P(F > threshold), when `welds` was given (paper algebra).
    pub expected_welds_above_threshold: Option<f64>,
    /// The force density (Fig. 17/18; paper algebra).
    pub density: Option<Density>,
    /// The forecast with the welds' scatter about the regression (None without a population).
    pub force_with_scatter: Option<ScatterForecast>,
    /// Bootstrap interval of the with-scatter exceedance (None with 0 resamples).
    pub bootstrap: Option<SpeedBootstrap>,
}

/// The forecast.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Forecast {
    /// γ used.
    pub gamma_kn_per_mps_mrad: f64,
    /// Where it came from.
    pub gamma_source: GammaSource,
    /// Threshold, kN.
    pub threshold_kn: f64,
    /// The number of welds the expected counts refer to.
    pub welds: Option<u64>,
    /// How the inclination's spread was given: `sd`, `cov` or `table2_cov`.
    pub dispersion_source: &'static str,
    /// Distribution of the max abs inclination, mrad.
    pub inclination: ForecastDistribution,
    /// Which number is which method.
    pub methods: ForecastMethods,
    /// Bootstrap interval of the population's γ (None with 0 resamples or no population).
    pub gamma_bootstrap: Option<GammaBootstrap>,
    /// Per speed, in the order asked.
    pub speeds: Vec<SpeedForecast>,
}

/// P(F > t) of a lognormal with these parameters, in [0, 1] (0 when undefined).
fn exceedance(mu: f64, sigma: f64, t: f64) -> f64 {
    if !(mu.is_finite() && sigma.is_finite() && sigma > 0.0) {
        return 0.0;
    }
    Normal::standard().sf((t.ln() - mu) / sigma).clamp(0.0, 1.0)
}

/// The method sentences for this input.
fn methods(input: &ForecastInput) -> ForecastMethods {
    let boot = input
        .uncertainty
        .as_ref()
        .and_then(|u| u.bootstrap.as_ref());
    ForecastMethods {
        force: "Paper Section 8 algebra (Eqs. 38–41, Table 2, Figs. 17–18): F = γ·V·θ exactly, \
                so ln F has the inclination's σ and μ + ln(γ·V); each speed's `force`, \
                `probability_above_threshold`, `expected_welds_above_threshold` and `density` \
                are this."
            .into(),
        force_with_scatter: match &input.uncertainty {
            Some(u) => format!(
                "With the welds' scatter about the regression: ln F ~ N(μ_θ + ln(γ·V) + m_V, \
                 σ_θ² + s_V²), m_V and s_V the mean and sd of the log residuals \
                 ln F − ln(γ̂·V·θ) of the population's {} welds (forward) at each population \
                 speed, linear in V between them and constant beyond.",
                u.welds
            ),
            None => format!(
                "With the welds' scatter about the regression: not available (the population \
                 needs at least {MIN_WELDS_FOR_NETWORK_GAMMA} welds with results)."
            ),
        },
        bootstrap: match boot {
            Some(b) => format!(
                "Bootstrap 95 % percentile interval over welds: {} resamples of whole welds \
                 with replacement, seed {}, each refitting γ*, m*_V and s*_V; the exceedance \
                 uses the request's γ if given, else γ*.",
                b.resamples, b.seed
            ),
            None => "No bootstrap (bootstrap_resamples = 0, or no population with scatter).".into(),
        },
    }
}

fn problem(field: &str, reason: impl Into<String>) -> FieldProblem {
    FieldProblem {
        field: field.to_string(),
        reason: reason.into(),
    }
}

/// Checks every field and computes the forecast.
pub fn forecast(input: &ForecastInput) -> Result<Forecast, ForecastError> {
    let mut problems = Vec::new();
    let m = input.mean_inclination_mrad;
    if !(m.is_finite() && m > 0.0 && m <= 1000.0) {
        problems.push(problem(
            "mean_inclination_mrad",
            "must be a number > 0 and <= 1000",
        ));
    }
    let (sd, dispersion_source) = match input.dispersion {
        Dispersion::Sd(s) => {
            if !(s.is_finite() && s > 0.0 && s <= 1000.0) {
                problems.push(problem(
                    "sd_inclination_mrad",
                    "must be a number > 0 and <= 1000",
                ));
            }
            (s, "sd")
        }
        Dispersion::Cov(c) => {
            if !(c.is_finite() && c > 0.0 && c <= 10.0) {
                problems.push(problem("cov_inclination", "must be a number > 0 and <= 10"));
            }
            (c * m, "cov")
        }
        Dispersion::Table2Cov => (TABLE2_INCLINATION_COV * m, "table2_cov"),
    };
    if input.speeds_kmh.is_empty() || input.speeds_kmh.len() > 50 {
        problems.push(problem("speeds_kmh", "give 1 to 50 speeds"));
    }
    for (i, v) in input.speeds_kmh.iter().enumerate() {
        if !(v.is_finite() && (MIN_SPEED_KMH..=MAX_SPEED_KMH).contains(v)) {
            problems.push(problem(
                "speeds_kmh",
                format!(
                    "speed {} ({v}) must be within {MIN_SPEED_KMH}–{MAX_SPEED_KMH} km/h",
                    i + 1
                ),
            ));
        }
    }
    let t = input.threshold_kn;
    if !(t.is_finite() && t > 0.0 && t <= 1e6) {
        problems.push(problem("threshold_kn", "must be a number > 0 and <= 1e6"));
    }
    if let Some(w) = input.welds {
        if w == 0 || w > 1_000_000_000 {
            problems.push(problem("welds", "must be an integer within 1..=1000000000"));
        }
    }
    let g = input.gamma;
    if !(g.is_finite() && g > 0.0 && g <= 10.0) {
        problems.push(problem("gamma", "must be a number > 0 and <= 10"));
    }
    if !problems.is_empty() {
        return Err(ForecastError { problems });
    }
    let inclination = match LognormalFit::from_mean_sd(Unit::Mrad, m, sd) {
        Outcome::Available(f) => f,
        Outcome::Unavailable(r) => {
            return Err(ForecastError {
                problems: vec![problem("sd_inclination_mrad", r)],
            })
        }
    };
    let mut speeds = Vec::with_capacity(input.speeds_kmh.len());
    for &v_kmh in &input.speeds_kmh {
        let v = kmh_to_mps(v_kmh);
        let fit = LognormalFit {
            unit: Unit::Kn,
            n: 0,
            mu: inclination.mu + (g * v).ln(),
            sigma: inclination.sigma,
        };
        let p = exceedance(fit.mu, fit.sigma, t);
        let (force_with_scatter, bootstrap) = match &input.uncertainty {
            Some(u) => with_scatter(input, u, &inclination, v_kmh),
            None => (None, None),
        };
        speeds.push(SpeedForecast {
            speed_kmh: v_kmh,
            speed_mps: v,
            probability_above_threshold: p,
            expected_welds_above_threshold: input.welds.map(|w| w as f64 * p),
            density: (input.density_points > 0)
                .then(|| density(&fit, input.density_points).ok())
                .flatten(),
            force: ForecastDistribution { fit },
            force_with_scatter,
            bootstrap,
        });
    }
    let gamma_bootstrap = input.uncertainty.as_ref().and_then(|u| {
        u.bootstrap.as_ref().map(|b| {
            let ci = b.gamma_ci95();
            GammaBootstrap {
                resamples: b.resamples,
                seed: b.seed,
                gamma_kn_per_mps_mrad: u.scatter.gamma,
                gamma_ci95_low_kn_per_mps_mrad: ci.map(|c| c.0),
                gamma_ci95_high_kn_per_mps_mrad: ci.map(|c| c.1),
            }
        })
    });
    Ok(Forecast {
        gamma_kn_per_mps_mrad: g,
        gamma_source: input.gamma_source,
        threshold_kn: t,
        welds: input.welds,
        dispersion_source,
        inclination: ForecastDistribution { fit: inclination },
        methods: methods(input),
        gamma_bootstrap,
        speeds,
    })
}

/// The with-scatter forecast at one speed and its bootstrap interval.
fn with_scatter(
    input: &ForecastInput,
    u: &PopulationUncertainty,
    inclination: &LognormalFit,
    v_kmh: f64,
) -> (Option<ScatterForecast>, Option<SpeedBootstrap>) {
    let Some(at) = u.scatter.at(v_kmh) else {
        return (None, None);
    };
    let (g, t) = (input.gamma, input.threshold_kn);
    let v = kmh_to_mps(v_kmh);
    let s2_theta = inclination.sigma * inclination.sigma;
    let fit = LognormalFit {
        unit: Unit::Kn,
        n: 0,
        mu: inclination.mu + (g * v).ln() + at.mean,
        sigma: (s2_theta + at.variance).sqrt(),
    };
    let p = exceedance(fit.mu, fit.sigma, t);
    let scatter = ScatterForecast {
        probability_above_threshold: p,
        expected_welds_above_threshold: input.welds.map(|w| w as f64 * p),
        log_residual_mean: at.mean,
        log_residual_sd: at.variance.sqrt(),
        residual_welds: at.welds,
        residual_speeds_kmh: at.speeds_kmh,
        force: ForecastDistribution { fit },
    };
    // Per resample: its own m*_V and s*_V², with the request's γ if given, else its γ*.
    let fixed = (input.gamma_source == GammaSource::Request).then_some(g);
    let boot = u.bootstrap.as_ref().and_then(|b| {
        let ps: Vec<f64> = b
            .at(v_kmh)
            .iter()
            .map(|r| {
                let gr = fixed.unwrap_or(r.gamma);
                let mu = inclination.mu + (gr * v).ln() + r.mean;
                let sd = (s2_theta + r.variance).sqrt();
                if mu.is_finite() && sd.is_finite() {
                    exceedance(mu, sd, t)
                } else {
                    f64::NAN
                }
            })
            .collect();
        percentile_ci95(ps).map(|(lo, hi)| SpeedBootstrap {
            probability_above_threshold_ci95_low: lo,
            probability_above_threshold_ci95_high: hi,
        })
    });
    (Some(scatter), boot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::distribution::Normal;

    fn table2() -> ForecastInput {
        ForecastInput {
            mean_inclination_mrad: 3.75,
            dispersion: Dispersion::Sd(2.7),
            speeds_kmh: vec![140.0],
            threshold_kn: STATIC_WHEEL_LOAD_KN,
            welds: Some(10_000),
            gamma: PAPER_GAMMA,
            gamma_source: GammaSource::PaperDefault,
            density_points: 11,
            uncertainty: None,
        }
    }

    #[test]
    fn forecast_by_hand_at_140() {
        let f = forecast(&table2()).unwrap();
        let s = &f.speeds[0];
        let v = 140.0 / 3.6;
        // Mean and sd scale by γ·V exactly: 0.19 · 38.889 · 3.75 = 27.708 kN (Table 2: 28.4).
        assert!((s.force.fit.mean() - 0.19 * v * 3.75).abs() < 1e-9);
        assert!((s.force.fit.sd() - 0.19 * v * 2.7).abs() < 1e-9);
        assert!((s.force.fit.sigma - f.inclination.fit.sigma).abs() < 1e-15);
        // P(F > 112.5) = 1 − Φ((ln 112.5 − μ_F)/σ), with σ² = ln(1 + 0.72²), μ_F = ln(γV·3.75) − σ²/2.
        let s2 = (1.0f64 + 0.72 * 0.72).ln();
        let mu_f = (0.19 * v * 3.75).ln() - s2 / 2.0;
        let zscore = (112.5f64.ln() - mu_f) / s2.sqrt();
        let p = 1.0 - Normal::standard().cdf(zscore);
        assert!((s.probability_above_threshold - p).abs() < 1e-12);
        // Python stdlib (NormalDist): z = 2.491317, P = 0.0063635: 0.64 % of welds lose contact.
        assert!((zscore - 2.491_317_2).abs() < 1e-6, "{zscore}");
        assert!((p - 0.006_363_52).abs() < 1e-7, "{p}");
        assert!((s.expected_welds_above_threshold.unwrap() - 10_000.0 * p).abs() < 1e-9);
        let j = serde_json::to_value(&f).unwrap();
        assert_eq!(j["gamma_source"], "paper_default");
        assert!(j["speeds"][0]["force"].get("p99_kn").is_some());
        assert!(j["inclination"].get("mean_mrad").is_some());
    }

    #[test]
    fn cov_and_default_spread_agree_with_sd() {
        let a = forecast(&table2()).unwrap();
        let mut i = table2();
        i.dispersion = Dispersion::Cov(0.72);
        let b = forecast(&i).unwrap();
        i.dispersion = Dispersion::Table2Cov;
        let c = forecast(&i).unwrap();
        assert!((a.inclination.fit.sigma - b.inclination.fit.sigma).abs() < 1e-12);
        assert!((b.inclination.fit.sigma - c.inclination.fit.sigma).abs() < 1e-15);
        assert_eq!(c.dispersion_source, "table2_cov");
    }

    #[test]
    fn force_mean_rises_linearly_with_speed() {
        let mut i = table2();
        i.speeds_kmh = TABLE2_SPEEDS_KMH.to_vec();
        let f = forecast(&i).unwrap();
        for s in &f.speeds {
            assert!((s.force.fit.mean() / s.speed_mps - 0.19 * 3.75).abs() < 1e-9);
        }
        let p: Vec<f64> = f
            .speeds
            .iter()
            .map(|s| s.probability_above_threshold)
            .collect();
        assert!(p.windows(2).all(|w| w[0] < w[1]));
    }

    /// A small population (θ and F per weld at 40 and 140 km/h) and its uncertainty.
    fn population(resamples: usize) -> (Vec<f64>, Vec<[f64; 2]>, Arc<PopulationUncertainty>) {
        use crate::stats::uncertainty::RegressionData;
        let n = 40;
        // Deterministic spread: θ over 1–8 mrad, F = 0.2·V·θ·(1 ± a weld- and speed-wise wobble).
        let thetas: Vec<f64> = (0..n)
            .map(|i| 1.0 + 7.0 * (i as f64) / (n - 1) as f64)
            .collect();
        let forces: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let w = ((i * 37 % 11) as f64 - 5.0) / 12.0;
                let e = ((i * 13 % 7) as f64 - 3.0) / 10.0;
                [
                    0.2 * (40.0 / 3.6) * thetas[i] * (1.0 + w + e),
                    0.2 * (140.0 / 3.6) * thetas[i] * (1.0 + w - 0.5 * e),
                ]
            })
            .collect();
        let d = RegressionData::new(&thetas, &[40.0, 140.0], |i, s| Some(forces[i][s]));
        let g = d.gamma().unwrap();
        let u = d.uncertainty(g, resamples, 9).unwrap();
        (thetas, forces, Arc::new(u))
    }

    #[test]
    fn forecast_with_scatter_against_its_closed_form() {
        let (thetas, forces, u) = population(0);
        // Independent: γ̂, the residuals at 40 and 140 km/h, their mean and sd (n − 1).
        let (mut num, mut den) = (0.0, 0.0);
        for (t, f) in thetas.iter().zip(&forces) {
            for (s, v) in [40.0f64, 140.0].iter().enumerate() {
                num += v / 3.6 * t * f[s];
                den += (v / 3.6 * t).powi(2);
            }
        }
        let g_hat = num / den;
        let resid = |s: usize, v: f64| -> (f64, f64) {
            let r: Vec<f64> = thetas
                .iter()
                .zip(&forces)
                .map(|(t, f)| f[s].ln() - (g_hat * v / 3.6 * t).ln())
                .collect();
            let m = r.iter().sum::<f64>() / r.len() as f64;
            let var = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
            (m, var)
        };
        let (m40, v40) = resid(0, 40.0);
        let (m140, v140) = resid(1, 140.0);
        let mut i = table2();
        i.speeds_kmh = vec![40.0, 65.0, 140.0, 300.0];
        i.uncertainty = Some(u);
        let f = forecast(&i).unwrap();
        // θ: Table 2's mean 3.75 and sd 2.7 → σ_θ² = ln(1 + 0.72²), μ_θ = ln 3.75 − σ_θ²/2.
        let s2t = (1.0f64 + (2.7f64 / 3.75).powi(2)).ln();
        let mut_ = 3.75f64.ln() - s2t / 2.0;
        let n = Normal::standard();
        for (s, (m, var, used)) in f.speeds.iter().zip([
            (m40, v40, vec![40.0]),
            (
                0.75 * m40 + 0.25 * m140,
                0.75 * v40 + 0.25 * v140,
                vec![40.0, 140.0],
            ),
            (m140, v140, vec![140.0]),
            (m140, v140, vec![140.0]),
        ]) {
            let w = s.force_with_scatter.as_ref().unwrap();
            let mu = mut_ + (0.19 * s.speed_kmh / 3.6).ln() + m;
            let sigma = (s2t + var).sqrt();
            assert!((w.force.fit.mu - mu).abs() < 1e-6, "{} km/h", s.speed_kmh);
            assert!((w.force.fit.sigma - sigma).abs() < 1e-6);
            // Lognormal moments: mean e^(μ+σ²/2), sd mean·√(e^(σ²) − 1).
            let mean = (mu + sigma * sigma / 2.0).exp();
            assert!((w.force.fit.mean() - mean).abs() < 1e-5 * mean);
            assert!(
                (w.force.fit.sd() - mean * (sigma * sigma).exp_m1().sqrt()).abs() < 1e-5 * mean
            );
            let p = 1.0 - n.cdf((112.5f64.ln() - mu) / sigma);
            assert!((w.probability_above_threshold - p).abs() < 1e-6);
            assert!((w.expected_welds_above_threshold.unwrap() - 10_000.0 * p).abs() < 1e-2);
            assert_eq!(w.residual_speeds_kmh, used);
            assert_eq!(w.residual_welds, 40);
            assert!((w.log_residual_sd - var.sqrt()).abs() < 1e-6);
            // The scatter widens the paper's distribution, never narrows it.
            assert!(w.force.fit.sigma > s.force.fit.sigma);
            assert!(s.bootstrap.is_none(), "no resamples, no interval");
        }
        assert!(f.gamma_bootstrap.is_none());
        let j = serde_json::to_value(&f).unwrap();
        let w = &j["speeds"][1]["force_with_scatter"];
        for k in [
            "mu_ln_kn",
            "sd_kn",
            "p95_kn",
            "probability_above_threshold",
            "residual_speeds_kmh",
        ] {
            assert!(w.get(k).is_some(), "{k} in {w}");
        }
        assert!(j["methods"]["force"]
            .as_str()
            .unwrap()
            .contains("Section 8"));
    }

    #[test]
    fn the_population_moments_reproduce_its_forces() {
        let (thetas, forces, u) = population(0);
        // μ, σ of ln θ fed straight in: the with-scatter μ at a population speed is the mean
        // of ln F there exactly (ln F = ln θ + ln V + ln F − ln(V·θ), averaged).
        let ln_t: Vec<f64> = thetas.iter().map(|t| t.ln()).collect();
        let mu_t = ln_t.iter().sum::<f64>() / 40.0;
        let var_t = ln_t.iter().map(|x| (x - mu_t).powi(2)).sum::<f64>() / 39.0;
        let incl = LognormalFit {
            unit: Unit::Mrad,
            n: 0,
            mu: mu_t,
            sigma: var_t.sqrt(),
        };
        let mut i = table2();
        i.gamma = u.scatter.gamma;
        i.gamma_source = GammaSource::PopulationPooledFit;
        i.uncertainty = Some(u);
        let (w, _) = with_scatter(&i, i.uncertainty.as_ref().unwrap(), &incl, 140.0);
        let w = w.unwrap();
        let ln_f: Vec<f64> = forces.iter().map(|f| f[1].ln()).collect();
        let mean_ln_f = ln_f.iter().sum::<f64>() / 40.0;
        assert!(
            (w.force.fit.mu - mean_ln_f).abs() < 1e-6,
            "{} vs {mean_ln_f}",
            w.force.fit.mu
        );
        // The variance of ln F adds up to within the covariance of ln θ and the residuals.
        let var_f = ln_f.iter().map(|x| (x - mean_ln_f).powi(2)).sum::<f64>() / 39.0;
        assert!((w.force.fit.sigma.powi(2) - var_f).abs() < 0.1 * var_f);
    }

    #[test]
    fn bootstrap_intervals_bracket_the_point_forecast() {
        let (_, _, u) = population(300);
        let mut i = table2();
        i.speeds_kmh = vec![40.0, 140.0];
        i.threshold_kn = 20.0;
        i.gamma = u.scatter.gamma;
        i.gamma_source = GammaSource::PopulationPooledFit;
        i.uncertainty = Some(u.clone());
        let f = forecast(&i).unwrap();
        let gb = f.gamma_bootstrap.as_ref().unwrap();
        assert_eq!((gb.resamples, gb.seed), (300, 9));
        let (lo, hi) = (
            gb.gamma_ci95_low_kn_per_mps_mrad.unwrap(),
            gb.gamma_ci95_high_kn_per_mps_mrad.unwrap(),
        );
        assert!(lo < gb.gamma_kn_per_mps_mrad && gb.gamma_kn_per_mps_mrad < hi);
        for s in &f.speeds {
            let p = s
                .force_with_scatter
                .as_ref()
                .unwrap()
                .probability_above_threshold;
            let b = s.bootstrap.as_ref().unwrap();
            assert!(
                b.probability_above_threshold_ci95_low <= p
                    && p <= b.probability_above_threshold_ci95_high,
                "{p} {b:?}"
            );
            assert!(
                b.probability_above_threshold_ci95_low < b.probability_above_threshold_ci95_high
            );
        }
        assert!(
            f.methods.bootstrap.contains("300 resamples") && f.methods.bootstrap.contains("seed 9")
        );
        // A request's γ is held fixed in every resample: a narrower interval than with γ*.
        i.gamma_source = GammaSource::Request;
        let fixed = forecast(&i).unwrap();
        assert_ne!(fixed.speeds[1].bootstrap, f.speeds[1].bootstrap);
    }

    #[test]
    fn bad_input_lists_every_problem() {
        let mut i = table2();
        i.mean_inclination_mrad = -1.0;
        i.dispersion = Dispersion::Sd(f64::NAN);
        i.speeds_kmh = vec![140.0, 600.0];
        i.threshold_kn = 0.0;
        i.welds = Some(0);
        i.gamma = f64::INFINITY;
        let e = forecast(&i).unwrap_err();
        let fields: Vec<&str> = e.problems.iter().map(|p| p.field.as_str()).collect();
        for f in [
            "mean_inclination_mrad",
            "sd_inclination_mrad",
            "speeds_kmh",
            "threshold_kn",
            "welds",
            "gamma",
        ] {
            assert!(fields.contains(&f), "{f} missing in {fields:?}");
        }
        i = table2();
        i.speeds_kmh.clear();
        assert!(forecast(&i).is_err());
    }
}
