//! Forecast of Section 8: from the mean and spread of the max absolute inclination of a weld
//! population (a geometry scan, no forces computed), the lognormal distribution of the max
//! dynamic force per speed through F = γ·V·θ: the same σ, μ shifted by ln(γ·V).

use super::lognormal::{density, Density, LognormalFit};
use super::{finite, kmh_to_mps, Outcome, Unit};
use crate::analysis::{MAX_SPEED_KMH, MIN_SPEED_KMH};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use statrs::distribution::ContinuousCDF;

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

/// The forecast at one speed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpeedForecast {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Distribution of the max abs dynamic force, kN.
    pub force: ForecastDistribution,
    /// P(F > threshold) for one weld.
    pub probability_above_threshold: f64,
    /// welds × P(F > threshold), when `welds` was given.
    pub expected_welds_above_threshold: Option<f64>,
    /// The force density (Fig. 17/18).
    pub density: Option<Density>,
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
    /// Per speed, in the order asked.
    pub speeds: Vec<SpeedForecast>,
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
        let p = fit
            .distribution()
            .map(|d| d.sf(t))
            .and_then(finite)
            .unwrap_or(0.0)
            .clamp(0.0, 1.0);
        speeds.push(SpeedForecast {
            speed_kmh: v_kmh,
            speed_mps: v,
            probability_above_threshold: p,
            expected_welds_above_threshold: input.welds.map(|w| w as f64 * p),
            density: (input.density_points > 0)
                .then(|| density(&fit, input.density_points).ok())
                .flatten(),
            force: ForecastDistribution { fit },
        });
    }
    Ok(Forecast {
        gamma_kn_per_mps_mrad: g,
        gamma_source: input.gamma_source,
        threshold_kn: t,
        welds: input.welds,
        dispersion_source,
        inclination: ForecastDistribution { fit: inclination },
        speeds,
    })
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
