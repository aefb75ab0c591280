//! The statistics use cases: the statistics of a population (a section, a list of sections,
//! the whole network, optionally a date range) and the Section 8 forecast. One cached
//! computation serves the API's JSON and the dashboard's pages alike: the same
//! [`StatisticsAnswer`] (numbers, their JSON and the samples the charts draw), computed once
//! per population and data version (fingerprint), so an API answer and a page always show
//! the same numbers.

use super::{AppError, AppState};
use crate::stats::forecast::{
    forecast as forecast_of, Dispersion, Forecast, ForecastInput, GammaSource,
    MIN_WELDS_FOR_NETWORK_GAMMA, PAPER_GAMMA,
};
use crate::stats::{population_statistics, PopulationStatistics, StatsOptions};
use crate::store::population::{self, Population, PopulationFilter};
use bytes::Bytes;
use serde::Serialize;
use std::sync::Arc;

/// What a statistics answer was computed over.
#[derive(Debug, Clone, Serialize)]
pub struct Scope {
    /// The sections; `null` for the whole network.
    pub section_ids: Option<Vec<String>>,
    /// Lower bound of `measured_at` (stored form), if any.
    pub measured_from: Option<String>,
    /// Upper bound of `measured_at` (stored form), if any.
    pub measured_to: Option<String>,
}

/// A statistics answer as the API serialises it.
#[derive(Debug, Clone, Serialize)]
pub struct StatisticsResponse {
    /// What it covers.
    pub scope: Scope,
    /// Latest measurements still waiting for their results (not in the force statistics).
    pub pending_measurements: usize,
    /// Latest measurements whose results were computed by an older model and are being
    /// recomputed: included in the statistics (their forces are the best known until the
    /// recomputation writes new ones), and counted here so that two models are never mixed
    /// silently.
    pub stale_measurements: usize,
    /// Welds whose latest measurement has a result at the line speed (either direction) made
    /// with the nonlinear Hertz contact: where the linear model left its validity (`auto`), or
    /// every computed weld of a section set to `hertz`.
    pub nonlinear_welds: usize,
    /// Welds whose latest measurement has a result at any speed made with the nonlinear Hertz
    /// contact.
    pub nonlinear_welds_any_speed: usize,
    /// The statistics.
    #[serde(flatten)]
    pub statistics: PopulationStatistics,
}

/// Per speed, the max absolute force of every weld (f32 is plenty for a chart; NaN = no
/// result in that direction).
#[derive(Debug, Clone, Default)]
pub struct SampleColumn {
    /// The speed (km/h).
    pub speed_kmh: f64,
    /// Forward running direction, per weld index (kN).
    pub forward_kn: Vec<f32>,
    /// Reverse running direction, per weld index (kN).
    pub reverse_kn: Vec<f32>,
}

/// The population behind an answer, compactly, for the dashboard's charts (scatter,
/// densities): the same welds, in the same order, as the statistics.
#[derive(Debug, Clone, Default)]
pub struct PopulationSamples {
    /// Row id of each weld's measurement, per weld index (`store::views::welds_of_rowids` names it).
    pub measurement_rowids: Vec<i64>,
    /// Max absolute inclination per weld index (mrad).
    pub inclinations_mrad: Vec<f32>,
    /// Per speed, ascending.
    pub speeds: Vec<SampleColumn>,
}

impl PopulationSamples {
    fn of(pop: &Population) -> Self {
        let f32s = |v: &[Option<f64>]| -> Vec<f32> {
            v.iter().map(|x| x.map_or(f32::NAN, |f| f as f32)).collect()
        };
        Self {
            measurement_rowids: pop.measurement_rowids.clone(),
            inclinations_mrad: pop
                .input
                .inclinations_mrad
                .iter()
                .map(|&x| x as f32)
                .collect(),
            speeds: pop
                .input
                .speeds
                .iter()
                .map(|c| SampleColumn {
                    speed_kmh: c.speed_kmh,
                    forward_kn: f32s(&c.forward_kn),
                    reverse_kn: f32s(&c.reverse_kn),
                })
                .collect(),
        }
    }

    /// Bytes held (for the cache's bound).
    fn bytes(&self) -> usize {
        let n = self.measurement_rowids.len();
        n * 8 + n * 4 + self.speeds.len() * (n * 8 + 32)
    }
}

/// One computed population: the numbers, their JSON, and the samples the charts draw.
#[derive(Debug)]
pub struct StatisticsAnswer {
    /// The numbers (what the API serialises).
    pub response: StatisticsResponse,
    /// The JSON of `response`, serialised once.
    pub body: Bytes,
    /// The welds behind the numbers, for charts.
    pub samples: PopulationSamples,
}

impl StatisticsAnswer {
    /// Bytes held (for the cache's bound): the body, the samples and the typed numbers
    /// (estimated as large as their JSON).
    pub fn bytes(&self) -> usize {
        2 * self.body.len() + self.samples.bytes() + 256
    }

    /// The pooled γ the forecast uses (None below [`MIN_WELDS_FOR_NETWORK_GAMMA`] welds).
    pub fn forecast_gamma(&self) -> Option<f64> {
        self.response
            .statistics
            .pooled_gamma_for_forecast(MIN_WELDS_FOR_NETWORK_GAMMA)
    }
}

/// Whether an answer came from the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Served from the cache (computed earlier at the same data version).
    Hit,
    /// Computed now.
    Miss,
}

impl CacheOutcome {
    /// `hit` or `miss`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Hit => "hit",
            Self::Miss => "miss",
        }
    }
}

/// The statistics of the population `filter` selects, from the cache when the data has not
/// changed since they were computed. Unknown sections are a 404.
pub async fn statistics(
    state: &AppState,
    filter: PopulationFilter,
) -> Result<(Arc<StatisticsAnswer>, CacheOutcome), AppError> {
    let missing = population::missing_sections(&state.db, &filter.section_ids).await?;
    if !missing.is_empty() {
        return Err(AppError::not_found(format!(
            "section(s) not found: {}",
            missing.join(", ")
        )));
    }
    // Read the fingerprint before the data: a write in between makes the entry stale-marked
    // (recomputed next time), never stale-served.
    let fp = population::fingerprint(&state.db, &filter).await?;
    if let Some(a) = state.statistics_cache.answer(&filter, &fp) {
        return Ok((a, CacheOutcome::Hit));
    }
    let answer = Arc::new(compute(state, &filter).await?);
    state
        .statistics_cache
        .keep_answer(filter, fp, answer.clone());
    Ok((answer, CacheOutcome::Miss))
}

/// Computes the statistics of `filter` (uncached): loads the population and fits it on the
/// read pool.
pub async fn compute(
    state: &AppState,
    filter: &PopulationFilter,
) -> Result<StatisticsAnswer, AppError> {
    let pop = population::load_compact(&state.db, filter).await?;
    let (pending, stale) = (pop.pending, pop.stale);
    let (nonlinear_welds, nonlinear_welds_any_speed) =
        (pop.nonlinear_welds, pop.nonlinear_welds_any_speed);
    // CPU work of a read: on the read pool, never in the way of computations.
    let (statistics, samples) = state
        .compute
        .run_read(move |_| {
            let st = population_statistics(&pop.input, StatsOptions::default());
            (st, PopulationSamples::of(&pop))
        })
        .await
        .map_err(|e| AppError::internal(format!("statistics: {e}")))?;
    let response = StatisticsResponse {
        scope: Scope {
            section_ids: (!filter.section_ids.is_empty()).then(|| filter.section_ids.clone()),
            measured_from: filter.measured_from.clone(),
            measured_to: filter.measured_to.clone(),
        },
        pending_measurements: pending,
        stale_measurements: stale,
        nonlinear_welds,
        nonlinear_welds_any_speed,
        statistics,
    };
    let body = Bytes::from(
        serde_json::to_vec(&response)
            .map_err(|e| AppError::internal(format!("statistics json: {e}")))?,
    );
    Ok(StatisticsAnswer {
        response,
        body,
        samples,
    })
}

/// The network's welds with results and the pooled γ its forecast uses (None below
/// [`MIN_WELDS_FOR_NETWORK_GAMMA`]), from the network's cached statistics.
pub async fn network_gamma(state: &AppState) -> Result<(usize, Option<f64>), AppError> {
    let (net, _) = statistics(state, PopulationFilter::default()).await?;
    Ok((
        net.response.statistics.welds_with_results,
        net.forecast_gamma(),
    ))
}

/// A forecast request (Section 8): the inclinations of a population of welds and where to
/// forecast their forces.
#[derive(Debug, Clone)]
pub struct ForecastRequest {
    /// Mean max absolute inclination (mrad).
    pub mean_inclination_mrad: f64,
    /// Its spread.
    pub dispersion: Dispersion,
    /// Speeds to forecast at (km/h).
    pub speeds_kmh: Vec<f64>,
    /// Force threshold for the exceedance probabilities (kN).
    pub threshold_kn: f64,
    /// Number of welds for expected counts, if given.
    pub welds: Option<u64>,
    /// γ to use; None = the network's pooled γ when it has enough welds, else the paper's.
    pub gamma: Option<f64>,
}

/// A forecast and the size of the network whose γ it may have used.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastAnswer {
    /// The forecast.
    #[serde(flatten)]
    pub forecast: Forecast,
    /// Welds of the network with results (what decides whether its own γ is used).
    pub network_welds_with_results: usize,
}

/// The forecast of Section 8 with γ chosen as [`ForecastRequest::gamma`] says.
pub async fn forecast(state: &AppState, req: ForecastRequest) -> Result<ForecastAnswer, AppError> {
    // The network's own γ is looked up even when one is given, to report its size.
    let (network_welds, network_gamma) = network_gamma(state).await?;
    let (gamma, gamma_source) = match (req.gamma, network_gamma) {
        (Some(g), _) => (g, GammaSource::Request),
        (None, Some(g)) => (g, GammaSource::NetworkPooledFit),
        (None, None) => (PAPER_GAMMA, GammaSource::PaperDefault),
    };
    let input = ForecastInput {
        mean_inclination_mrad: req.mean_inclination_mrad,
        dispersion: req.dispersion,
        speeds_kmh: req.speeds_kmh,
        threshold_kn: req.threshold_kn,
        welds: req.welds,
        gamma,
        gamma_source,
        density_points: 61,
    };
    // The density and the per-speed distributions are CPU work of a read: on the read pool.
    let f = state
        .compute
        .run_read(move |_| forecast_of(&input))
        .await
        .map_err(|e| AppError::internal(format!("forecast: {e}")))?
        .map_err(|e| {
            AppError::unprocessable(
                e.to_string(),
                e.problems
                    .iter()
                    .map(|p| super::FieldError::field(p.field.clone(), p.reason.clone()))
                    .collect(),
            )
        })?;
    Ok(ForecastAnswer {
        forecast: f,
        network_welds_with_results: network_welds,
    })
}
