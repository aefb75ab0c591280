//! Network statistics of weld populations (Sections 7–8, Table 2 of Steenbergen 2008).
//!
//! Pure: plain slices and structs in, `Serialize` structs out; no SQL, no HTTP.
//! Every quantity carries its unit in its JSON field names (`_mrad`, `_kn`, `_kmh`, `_mps`).
//! A statistic that a population cannot support (too few values, zero variance, non-positive
//! values for a lognormal) is an [`Outcome::Unavailable`] with a reason, never NaN or infinity.
//!
//! Distributions, quantiles and the Anderson–Darling / Kolmogorov–Smirnov tests come from statrs.

pub mod descriptive;
pub mod fit;
pub mod forecast;
pub mod levels;
pub mod lognormal;
pub mod population;
pub mod regression;
pub mod trend;
pub mod uncertainty;

pub use descriptive::{percentile, Summary};
pub use fit::{GoodnessOfFit, HypothesisTest, ProbabilityPlot, TestResult};
pub use forecast::{
    forecast, Dispersion, Forecast, ForecastError, ForecastInput, ForecastMethods, GammaBootstrap,
    GammaSource, ScatterForecast, SpeedBootstrap, SpeedForecast, MIN_WELDS_FOR_NETWORK_GAMMA,
    PAPER_GAMMA, STATIC_WHEEL_LOAD_KN,
};
pub use levels::{Level, LevelBasis, LevelCounts, LevelError, LevelScheme};
pub use lognormal::{Density, LognormalFit};
pub use population::{
    population_statistics, ByDirection, DirectionStats, ForceRecord, MeanForceVsSpeed, PooledGamma,
    PopulationInput, PopulationStatistics, QuantityStats, RunDirection, SpeedColumn, SpeedStats,
    StatsOptions,
};
pub use regression::{GammaEstimate, LineFit};
pub use trend::{LinearTrend, DAYS_PER_YEAR, MIN_TREND_SPAN_DAYS};
pub use uncertainty::{
    Bootstrap, PopulationUncertainty, RegressionData, ScatterModel, DEFAULT_BOOTSTRAP_RESAMPLES,
    DEFAULT_BOOTSTRAP_SEED, MAX_BOOTSTRAP_RESAMPLES,
};

use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

/// Physical unit of a quantity; its suffix names every JSON field that carries the quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unit {
    /// Inclination, milliradians.
    Mrad,
    /// Force, kilonewtons.
    Kn,
}

impl Unit {
    /// The suffix used in field names (`mrad`, `kn`).
    pub fn suffix(self) -> &'static str {
        match self {
            Unit::Mrad => "mrad",
            Unit::Kn => "kn",
        }
    }

    /// `name_suffix`, e.g. `mean_kn`.
    pub(crate) fn key(self, name: &str) -> String {
        format!("{name}_{}", self.suffix())
    }
}

/// A statistic that is either computed or explained away (never NaN in JSON).
///
/// Serialises as `{"available": true, ...fields}` or `{"available": false, "reason": "..."}`.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome<T> {
    /// The statistic and its fields.
    Available(T),
    /// Why the population cannot support it.
    Unavailable(String),
}

impl<T> Outcome<T> {
    /// An unavailable outcome with this reason.
    pub fn unavailable(reason: impl Into<String>) -> Self {
        Outcome::Unavailable(reason.into())
    }

    /// The value, if available.
    pub fn as_ref(&self) -> Option<&T> {
        match self {
            Outcome::Available(v) => Some(v),
            Outcome::Unavailable(_) => None,
        }
    }

    /// The value, if available.
    pub fn ok(self) -> Option<T> {
        match self {
            Outcome::Available(v) => Some(v),
            Outcome::Unavailable(_) => None,
        }
    }

    /// The reason, if unavailable.
    pub fn reason(&self) -> Option<&str> {
        match self {
            Outcome::Available(_) => None,
            Outcome::Unavailable(r) => Some(r),
        }
    }

    /// True when computed.
    pub fn is_available(&self) -> bool {
        matches!(self, Outcome::Available(_))
    }
}

impl<T: Serialize> Serialize for Outcome<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Outcome::Available(v) => {
                #[derive(Serialize)]
                struct Wrap<'a, T> {
                    available: bool,
                    #[serde(flatten)]
                    inner: &'a T,
                }
                Wrap {
                    available: true,
                    inner: v,
                }
                .serialize(serializer)
            }
            Outcome::Unavailable(reason) => {
                let mut m = serializer.serialize_map(Some(2))?;
                m.serialize_entry("available", &false)?;
                m.serialize_entry("reason", reason)?;
                m.end()
            }
        }
    }
}

/// `Some(x)` when finite: the one gate between arithmetic and JSON.
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// km/h → m/s (the paper's V in Eq. 41).
pub fn kmh_to_mps(speed_kmh: f64) -> f64 {
    speed_kmh / 3.6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcome_serialises_flat_or_with_reason() {
        #[derive(Serialize)]
        struct P {
            x: f64,
        }
        let a = serde_json::to_value(Outcome::Available(P { x: 1.5 })).unwrap();
        assert_eq!(a, serde_json::json!({"available": true, "x": 1.5}));
        let u = serde_json::to_value(Outcome::<P>::unavailable("n < 2")).unwrap();
        assert_eq!(
            u,
            serde_json::json!({"available": false, "reason": "n < 2"})
        );
    }

    #[test]
    fn speed_conversion() {
        assert!((kmh_to_mps(140.0) - 38.888_888_9).abs() < 1e-6);
    }
}
