//! The statistics use cases: the statistics of a population (a section, a list of sections,
//! the whole network, optionally a date range) and the Section 8 forecast. One cached
//! computation serves the API's JSON and the dashboard's pages alike: the same
//! [`StatisticsAnswer`] (numbers, their JSON and the samples the charts draw), computed once
//! per population and data version (fingerprint), so an API answer and a page always show
//! the same numbers.

use super::caches::ByteBudget;
use super::{AppError, AppState};
use crate::stats::forecast::{
    forecast as forecast_of, Dispersion, Forecast, ForecastInput, GammaSource,
    MIN_WELDS_FOR_NETWORK_GAMMA, PAPER_GAMMA,
};
use crate::stats::{
    population_statistics, PopulationStatistics, PopulationUncertainty, RegressionData,
    StatsOptions, MAX_BOOTSTRAP_RESAMPLES,
};
use crate::store::population::{self, Population, PopulationFilter};
use bytes::Bytes;
use serde::Serialize;
use std::sync::{Arc, Mutex};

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
    /// The forecast's scatter and bootstrap of this population, filled on first use.
    pub uncertainty: UncertaintyCache,
}

/// Most (resamples, seed) pairs whose bootstrap one answer keeps.
const UNCERTAINTY_ENTRIES: usize = 4;

/// The scatter and bootstrap replicates of one answer's population per (resamples, seed).
/// They depend only on the population (the answer's data version) and on those two, never
/// on a request's inclination moments, so they live and expire with the answer. Filled
/// after the answer is cached, they are bounded apart from its weight: each kept entry
/// reserves its bytes in the statistics cache's [`ByteBudget`] and gives them back when
/// dropped (an entry that does not fit is computed and answered, not kept).
#[derive(Default)]
pub struct UncertaintyCache {
    entries: Mutex<Vec<UncertaintyEntry>>,
    budget: Option<Arc<ByteBudget>>,
}

/// One kept (resamples, seed), its uncertainty (`None`: the population has none) and the
/// bytes it reserved.
type UncertaintyEntry = ((usize, u64), Option<Arc<PopulationUncertainty>>, u64);

impl UncertaintyCache {
    /// An empty cache whose entries reserve their bytes in `budget`.
    pub fn with_budget(budget: Arc<ByteBudget>) -> Self {
        Self {
            entries: Mutex::default(),
            budget: Some(budget),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<UncertaintyEntry>> {
        match self.entries.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        }
    }

    fn find(&self, key: (usize, u64)) -> Option<Option<Arc<PopulationUncertainty>>> {
        self.lock()
            .iter()
            .find(|(k, _, _)| *k == key)
            .map(|(_, u, _)| u.clone())
    }

    /// Keeps `u` under `key` if the budget has room (the oldest of
    /// [`UNCERTAINTY_ENTRIES`] entries goes first).
    fn keep(&self, key: (usize, u64), u: &Option<Arc<PopulationUncertainty>>) {
        let bytes = (u.as_ref().map_or(0, |u| u.bytes()) + 64) as u64;
        let mut kept = self.lock();
        if kept.iter().any(|(k, _, _)| *k == key) {
            return;
        }
        if kept.len() >= UNCERTAINTY_ENTRIES {
            let (_, _, old) = kept.remove(0);
            if let Some(b) = &self.budget {
                b.release(old);
            }
        }
        if self.budget.as_ref().is_none_or(|b| b.try_reserve(bytes)) {
            kept.push((key, u.clone(), bytes));
        }
    }
}

impl Drop for UncertaintyCache {
    fn drop(&mut self) {
        if let Some(b) = &self.budget {
            let held: u64 = self.lock().iter().map(|(_, _, n)| *n).sum();
            b.release(held);
        }
    }
}

impl std::fmt::Debug for UncertaintyCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UncertaintyCache")
            .field("entries", &self.lock().len())
            .finish()
    }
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

    /// The population's scatter about its pooled γ and, with `resamples` > 0, its bootstrap
    /// from `seed`; `None` below [`MIN_WELDS_FOR_NETWORK_GAMMA`] welds with results or without
    /// a population speed. Kept in this answer; CPU work when not kept yet (call it on the
    /// read pool).
    pub fn uncertainty(&self, resamples: usize, seed: u64) -> Option<Arc<PopulationUncertainty>> {
        let gamma = self.forecast_gamma()?;
        // Without resamples the seed plays no part: one entry serves every seed.
        let key = (resamples, if resamples == 0 { 0 } else { seed });
        if let Some(u) = self.uncertainty.find(key) {
            return u;
        }
        // Computed outside the lock: a concurrent request for another seed need not wait.
        let u = self
            .regression_data()
            .uncertainty(gamma, resamples, seed)
            .map(Arc::new);
        self.uncertainty.keep(key, &u);
        u
    }

    /// The samples' forward forces as the scatter and the bootstrap read them (f32 samples:
    /// 7 significant digits, far below any statistical uncertainty).
    fn regression_data(&self) -> RegressionData {
        let s = &self.samples;
        let thetas: Vec<f64> = s.inclinations_mrad.iter().map(|&t| f64::from(t)).collect();
        let speeds: Vec<f64> = s.speeds.iter().map(|c| c.speed_kmh).collect();
        RegressionData::new(&thetas, &speeds, |i, k| {
            let f = *s.speeds[k].forward_kn.get(i)?;
            f.is_finite().then(|| f64::from(f))
        })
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
        uncertainty: UncertaintyCache::with_budget(state.statistics_cache.uncertainty_budget()),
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

/// Which welds a forecast takes its γ, scatter and bootstrap from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ForecastScope {
    /// Every weld of the network.
    Network,
    /// The welds of one section.
    Section(String),
    /// The network's welds on sections of one rail profile (`54E1`, `60E1`).
    RailProfile(String),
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
    /// γ to use; None = the population's pooled γ when it has enough welds, else the paper's.
    pub gamma: Option<f64>,
    /// The population.
    pub scope: ForecastScope,
    /// Bootstrap resamples (0 = none, at most [`MAX_BOOTSTRAP_RESAMPLES`]).
    pub bootstrap_resamples: usize,
    /// Bootstrap seed.
    pub seed: u64,
}

/// The population a forecast used.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastPopulation {
    /// `network`, `section` or `rail_profile`.
    pub scope: &'static str,
    /// The section, for `section`.
    pub section_id: Option<String>,
    /// The rail profile, for `rail_profile`.
    pub rail_profile: Option<String>,
    /// Its welds with results (what decides whether its own γ is used).
    pub welds_with_results: usize,
}

/// γ of the welds of one rail profile of the population, with its bootstrap interval.
#[derive(Debug, Clone, Serialize)]
pub struct RailProfileGamma {
    /// The rail profile.
    pub rail_profile: String,
    /// Its welds with results.
    pub welds_with_results: usize,
    /// Its pooled γ (forward, all points), kN per (m/s · mrad).
    pub gamma_kn_per_mps_mrad: Option<f64>,
    /// 2.5 % bootstrap percentile (null with 0 resamples or fewer than 30 welds).
    pub gamma_ci95_low_kn_per_mps_mrad: Option<f64>,
    /// 97.5 % bootstrap percentile.
    pub gamma_ci95_high_kn_per_mps_mrad: Option<f64>,
}

/// A forecast, the population it used and the size of the network.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastAnswer {
    /// The forecast.
    #[serde(flatten)]
    pub forecast: Forecast,
    /// Welds of the network with results.
    pub network_welds_with_results: usize,
    /// The population γ, scatter and bootstrap came from.
    pub population: ForecastPopulation,
    /// γ per rail profile when the population has welds of two or more (else empty).
    pub gamma_by_rail_profile: Vec<RailProfileGamma>,
}

/// The cached statistics of the sections `ids` (none when empty: not the whole network).
async fn statistics_of_sections(
    state: &AppState,
    ids: &[String],
) -> Result<Option<Arc<StatisticsAnswer>>, AppError> {
    if ids.is_empty() {
        return Ok(None);
    }
    let filter = PopulationFilter {
        section_ids: ids.to_vec(),
        ..PopulationFilter::default()
    };
    Ok(Some(statistics(state, filter).await?.0))
}

/// The statistics of each rail profile among the sections `ids` (all when empty) that has
/// welds with results, when there are two or more such profiles.
async fn rail_profile_answers(
    state: &AppState,
    ids: &[String],
) -> Result<Vec<(String, Arc<StatisticsAnswer>)>, AppError> {
    let groups = population::sections_by_rail(&state.db, ids).await?;
    if groups.len() < 2 {
        return Ok(Vec::new());
    }
    let mut out = Vec::with_capacity(groups.len());
    for (rail, sections) in groups {
        if let Some(a) = statistics_of_sections(state, &sections).await? {
            if a.response.statistics.welds_with_results > 0 {
                out.push((rail, a));
            }
        }
    }
    if out.len() < 2 {
        out.clear();
    }
    Ok(out)
}

/// The forecast of Section 8 for the population of [`ForecastRequest::scope`], with γ chosen
/// as [`ForecastRequest::gamma`] says: the paper's algebra, the forecast with the welds'
/// scatter about the regression, and bootstrap intervals over welds. Unknown section: 404.
pub async fn forecast(state: &AppState, req: ForecastRequest) -> Result<ForecastAnswer, AppError> {
    if req.bootstrap_resamples > MAX_BOOTSTRAP_RESAMPLES {
        return Err(AppError::invalid_field(
            "bootstrap_resamples",
            format!("at most {MAX_BOOTSTRAP_RESAMPLES}"),
        ));
    }
    // The network's statistics are looked up whatever the scope, to report its size.
    let (net, _) = statistics(state, PopulationFilter::default()).await?;
    let network_welds = net.response.statistics.welds_with_results;
    let (answer, population_sections, scope) = match &req.scope {
        ForecastScope::Network => (Some(net.clone()), Vec::new(), ("network", None, None)),
        ForecastScope::Section(id) => {
            let ids = vec![id.clone()];
            let a = statistics_of_sections(state, &ids).await?;
            (a, ids, ("section", Some(id.clone()), None))
        }
        ForecastScope::RailProfile(rail) => {
            let ids = population::sections_by_rail(&state.db, &[])
                .await?
                .into_iter()
                .find(|(r, _)| r == rail)
                .map(|(_, ids)| ids)
                .unwrap_or_default();
            // No section of that rail: an empty population (the paper's γ), not the network.
            let a = statistics_of_sections(state, &ids).await?;
            (a, ids, ("rail_profile", None, Some(rail.clone())))
        }
    };
    // One rail per section: only the network (or a future multi-section scope) can split.
    let profiles = match req.scope {
        ForecastScope::Network => rail_profile_answers(state, &population_sections).await?,
        _ => Vec::new(),
    };
    let population_gamma = answer.as_ref().and_then(|a| a.forecast_gamma());
    let (gamma, gamma_source) = match (req.gamma, population_gamma) {
        (Some(g), _) => (g, GammaSource::Request),
        (None, Some(g)) if req.scope == ForecastScope::Network => {
            (g, GammaSource::NetworkPooledFit)
        }
        (None, Some(g)) => (g, GammaSource::PopulationPooledFit),
        (None, None) => (PAPER_GAMMA, GammaSource::PaperDefault),
    };
    let population = ForecastPopulation {
        scope: scope.0,
        section_id: scope.1,
        rail_profile: scope.2,
        welds_with_results: answer
            .as_ref()
            .map_or(0, |a| a.response.statistics.welds_with_results),
    };
    let mut input = ForecastInput {
        mean_inclination_mrad: req.mean_inclination_mrad,
        dispersion: req.dispersion,
        speeds_kmh: req.speeds_kmh,
        threshold_kn: req.threshold_kn,
        welds: req.welds,
        gamma,
        gamma_source,
        density_points: 61,
        uncertainty: None,
    };
    let (resamples, seed) = (req.bootstrap_resamples, req.seed);
    // The bootstrap, densities and distributions are CPU work of a read: on the read pool.
    let (f, gamma_by_rail_profile) = state
        .compute
        .run_read(move |_| {
            // The paper's algebra first: it checks every field before any resampling.
            let paper = forecast_of(&input)?;
            let profiles: Vec<RailProfileGamma> = profiles
                .iter()
                .map(|(rail, a)| {
                    let ci = (resamples > 0)
                        .then(|| a.uncertainty(resamples, seed))
                        .flatten()
                        .and_then(|u| u.bootstrap.as_ref().and_then(|b| b.gamma_ci95()));
                    RailProfileGamma {
                        rail_profile: rail.clone(),
                        welds_with_results: a.response.statistics.welds_with_results,
                        gamma_kn_per_mps_mrad: a.response.statistics.pooled_gamma_for_forecast(1),
                        gamma_ci95_low_kn_per_mps_mrad: ci.map(|c| c.0),
                        gamma_ci95_high_kn_per_mps_mrad: ci.map(|c| c.1),
                    }
                })
                .collect();
            input.uncertainty = answer.and_then(|a| a.uncertainty(resamples, seed));
            let f = match input.uncertainty {
                Some(_) => forecast_of(&input)?,
                None => paper,
            };
            Ok((f, profiles))
        })
        .await
        .map_err(|e| AppError::internal(format!("forecast: {e}")))?
        .map_err(|e: crate::stats::ForecastError| {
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
        population,
        gamma_by_rail_profile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_uncertainties_stay_within_the_budget_and_give_it_back_when_dropped() {
        let budget = Arc::new(ByteBudget::new(150));
        let c = UncertaintyCache::with_budget(Arc::clone(&budget));
        c.keep((200, 1), &None);
        c.keep((200, 2), &None);
        assert_eq!(budget.used(), 128);
        assert!(c.find((200, 1)).is_some() && c.find((200, 2)).is_some());
        // A third does not fit: answered by the caller, not kept.
        c.keep((200, 3), &None);
        assert!(c.find((200, 3)).is_none());
        assert_eq!(budget.used(), 128);
        // Keeping the same key twice reserves once.
        c.keep((200, 1), &None);
        assert_eq!(budget.used(), 128);
        drop(c);
        assert_eq!(budget.used(), 0, "a dropped answer gives its bytes back");
    }
}
