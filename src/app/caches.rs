//! The statistics cache of one service (one database): computed statistics answers by
//! population filter, each under the fingerprint it was computed at (a write changes the
//! fingerprint, so an entry is recomputed, never served stale).

use super::statistics::StatisticsAnswer;
use crate::model::CacheUsage;
use crate::store::population::PopulationFilter;
use quick_cache::sync::Cache;
use quick_cache::Weighter;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Default byte bound of the cached statistics answers; the service sets it from
/// `--cache-mb` (1/8 of it). A 100 000-weld population holds about 8 MB (its chart samples).
pub const DEFAULT_STATISTICS_CACHE_BYTES: u64 = 32 << 20;

/// A cached answer: the fingerprint it was computed at and the answer.
pub type CachedAnswer = (String, Arc<StatisticsAnswer>);

/// Weighs an answer by the bytes it holds, its fingerprint and key.
#[derive(Debug, Clone, Copy)]
struct AnswerWeighter;

impl Weighter<PopulationFilter, CachedAnswer> for AnswerWeighter {
    fn weight(&self, f: &PopulationFilter, (fp, answer): &CachedAnswer) -> u64 {
        let key = f.section_ids.iter().map(|s| s.len() + 24).sum::<usize>()
            + f.measured_from.as_ref().map_or(0, String::len)
            + f.measured_to.as_ref().map_or(0, String::len);
        (key + fp.len() + answer.bytes() + 128) as u64
    }
}

/// The statistics cache of one [`super::AppState`], used alike by the API and the dashboard.
pub struct StatisticsCache {
    answers: Cache<PopulationFilter, CachedAnswer, AnswerWeighter>,
    /// What the answers' forecast uncertainties (bootstrap replicates, filled after an answer
    /// is cached and so outside its weight) may hold together.
    uncertainty: Arc<ByteBudget>,
    capacity_bytes: u64,
}

/// Share of the statistics bound the forecast uncertainties may use (the answers get the rest).
const UNCERTAINTY_SHARE: u64 = 4;

/// A shared bound on bytes that are kept outside a cache's own weights: a holder reserves
/// before keeping and releases when it drops what it kept.
#[derive(Debug)]
pub struct ByteBudget {
    used: AtomicU64,
    capacity: u64,
}

impl ByteBudget {
    /// A budget of `capacity` bytes.
    pub fn new(capacity: u64) -> Self {
        Self {
            used: AtomicU64::new(0),
            capacity,
        }
    }

    /// Reserves `bytes` if they fit; false (nothing reserved) if not.
    pub fn try_reserve(&self, bytes: u64) -> bool {
        self.used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |u| {
                u.checked_add(bytes).filter(|n| *n <= self.capacity)
            })
            .is_ok()
    }

    /// Gives back `bytes` reserved before.
    pub fn release(&self, bytes: u64) {
        let _ = self
            .used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |u| {
                Some(u.saturating_sub(bytes))
            });
    }

    /// Bytes reserved now.
    pub fn used(&self) -> u64 {
        self.used.load(Ordering::Acquire)
    }
}

impl std::fmt::Debug for StatisticsCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StatisticsCache")
            .field("usage", &self.usage())
            .finish_non_exhaustive()
    }
}

impl StatisticsCache {
    /// A cache bounded to `capacity_bytes` of answers (CLOCK-Pro eviction).
    pub fn new(capacity_bytes: u64) -> Self {
        let uncertainty = capacity_bytes / UNCERTAINTY_SHARE;
        Self {
            // 32 estimated entries: one shard, so one answer may use (almost) its whole share.
            answers: Cache::with_weighter(32, capacity_bytes - uncertainty, AnswerWeighter),
            uncertainty: Arc::new(ByteBudget::new(uncertainty)),
            capacity_bytes,
        }
    }

    /// The answer for `filter` if it was computed at fingerprint `fp`.
    pub fn answer(&self, filter: &PopulationFilter, fp: &str) -> Option<Arc<StatisticsAnswer>> {
        self.answers
            .get(filter)
            .and_then(|(f, a)| (f == fp).then_some(a))
    }

    /// Keeps the answer for `filter` computed at fingerprint `fp`.
    pub fn keep_answer(&self, filter: PopulationFilter, fp: String, answer: Arc<StatisticsAnswer>) {
        self.answers.insert(filter, (fp, answer));
    }

    /// The budget the answers' forecast uncertainties share.
    pub fn uncertainty_budget(&self) -> Arc<ByteBudget> {
        Arc::clone(&self.uncertainty)
    }

    /// Empties the cache (benchmarks measure the uncached path with it).
    pub fn clear(&self) {
        self.answers.clear();
    }

    /// Entries, bytes and bound of the cache now.
    pub fn usage(&self) -> CacheUsage {
        CacheUsage {
            entries: self.answers.len() as u64,
            bytes: self.answers.weight() + self.uncertainty.used(),
            capacity_bytes: self.capacity_bytes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::statistics::{PopulationSamples, Scope, StatisticsResponse};

    fn answer(body_bytes: usize) -> Arc<StatisticsAnswer> {
        Arc::new(StatisticsAnswer {
            response: StatisticsResponse {
                scope: Scope {
                    section_ids: None,
                    measured_from: None,
                    measured_to: None,
                },
                pending_measurements: 0,
                stale_measurements: 0,
                nonlinear_welds: 0,
                nonlinear_welds_any_speed: 0,
                statistics: crate::stats::population_statistics(
                    &crate::stats::PopulationInput::default(),
                    crate::stats::StatsOptions::default(),
                ),
            },
            body: bytes::Bytes::from(vec![b' '; body_bytes]),
            samples: PopulationSamples::default(),
            uncertainty: Default::default(),
        })
    }

    #[test]
    fn answers_are_served_only_at_their_fingerprint_and_within_the_bound() {
        let c = StatisticsCache::new(8192);
        let f = PopulationFilter::default();
        c.keep_answer(f.clone(), "fp1".into(), answer(2));
        assert!(c.answer(&f, "fp1").is_some());
        assert!(c.answer(&f, "fp2").is_none());
        for i in 0..100 {
            let g = PopulationFilter {
                section_ids: vec![format!("S{i}")],
                ..PopulationFilter::default()
            };
            c.keep_answer(g, "fp".into(), answer(500));
        }
        assert!(c.usage().bytes <= 8192, "{:?}", c.usage());
        assert!(c.answers.weight() <= 8192 - 8192 / UNCERTAINTY_SHARE);
        c.clear();
        assert_eq!(c.usage().entries, 0);
    }

    #[test]
    fn the_budget_reserves_only_what_fits_and_takes_back_what_is_released() {
        let b = ByteBudget::new(100);
        assert!(b.try_reserve(60));
        assert!(!b.try_reserve(41), "over the bound: nothing reserved");
        assert_eq!(b.used(), 60);
        assert!(b.try_reserve(40));
        b.release(60);
        assert_eq!(b.used(), 40);
        b.release(1000);
        assert_eq!(b.used(), 0, "never below zero");
    }
}
