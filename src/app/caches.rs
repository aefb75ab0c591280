//! The statistics caches of one service (one database): serialised statistics answers by
//! population filter, and the network's pooled γ, each under the fingerprint it was
//! computed at (a write changes the fingerprint, so an entry is recomputed, never served stale).

use crate::model::CacheUsage;
use crate::store::population::PopulationFilter;
use bytes::Bytes;
use quick_cache::sync::Cache;
use quick_cache::Weighter;
use std::sync::Mutex;

/// Default byte bound of the cached statistics answers (a few hundred kB each); the service
/// sets it from `--cache-mb` (1/8 of it).
pub const DEFAULT_STATISTICS_CACHE_BYTES: u64 = 32 << 20;

/// A cached answer: the fingerprint it was computed at and its JSON body.
pub type CachedAnswer = (String, Bytes);
/// The network's welds with results and its pooled γ (None below the minimum of welds).
pub type NetworkGamma = (usize, Option<f64>);

/// Weighs an answer by the bytes of its body, fingerprint and key.
#[derive(Debug, Clone, Copy)]
struct AnswerWeighter;

impl Weighter<PopulationFilter, CachedAnswer> for AnswerWeighter {
    fn weight(&self, f: &PopulationFilter, (fp, body): &CachedAnswer) -> u64 {
        let key = f.section_ids.iter().map(|s| s.len() + 24).sum::<usize>()
            + f.measured_from.as_ref().map_or(0, String::len)
            + f.measured_to.as_ref().map_or(0, String::len);
        (key + fp.len() + body.len() + 128) as u64
    }
}

/// The statistics caches of one [`super::AppState`], used alike by the API and the dashboard.
pub struct StatisticsCache {
    answers: Cache<PopulationFilter, CachedAnswer, AnswerWeighter>,
    capacity_bytes: u64,
    /// The network's (welds with results, pooled γ) under the network's fingerprint.
    network_gamma: Mutex<Option<(String, NetworkGamma)>>,
}

impl std::fmt::Debug for StatisticsCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StatisticsCache")
            .field("usage", &self.usage())
            .finish_non_exhaustive()
    }
}

impl StatisticsCache {
    /// Caches bounded to `capacity_bytes` of answers (CLOCK-Pro eviction).
    pub fn new(capacity_bytes: u64) -> Self {
        Self {
            // 32 estimated entries: one shard, so one answer may use (almost) the whole bound.
            answers: Cache::with_weighter(32, capacity_bytes, AnswerWeighter),
            capacity_bytes,
            network_gamma: Mutex::new(None),
        }
    }

    /// The answer for `filter` if it was computed at fingerprint `fp`.
    pub fn answer(&self, filter: &PopulationFilter, fp: &str) -> Option<Bytes> {
        self.answers
            .get(filter)
            .and_then(|(f, body)| (f == fp).then_some(body))
    }

    /// Keeps the answer for `filter` computed at fingerprint `fp`.
    pub fn keep_answer(&self, filter: PopulationFilter, fp: String, body: Bytes) {
        self.answers.insert(filter, (fp, body));
    }

    /// The network's pooled γ if it was computed at fingerprint `fp`.
    pub fn network_gamma(&self, fp: &str) -> Option<NetworkGamma> {
        let g = self.network_gamma.lock().unwrap_or_else(|e| e.into_inner());
        g.as_ref().and_then(|(f, v)| (f == fp).then_some(*v))
    }

    /// Keeps the network's pooled γ computed at fingerprint `fp`.
    pub fn keep_network_gamma(&self, fp: String, value: NetworkGamma) {
        *self.network_gamma.lock().unwrap_or_else(|e| e.into_inner()) = Some((fp, value));
    }

    /// Empties the caches (benchmarks measure the uncached path with it).
    pub fn clear(&self) {
        self.answers.clear();
        *self.network_gamma.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    /// Entries, bytes and bound of the answers cache now.
    pub fn usage(&self) -> CacheUsage {
        CacheUsage {
            entries: self.answers.len() as u64,
            bytes: self.answers.weight(),
            capacity_bytes: self.capacity_bytes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_served_only_at_their_fingerprint_and_within_the_bound() {
        let c = StatisticsCache::new(4096);
        let f = PopulationFilter::default();
        c.keep_answer(f.clone(), "fp1".into(), Bytes::from_static(b"{}"));
        assert_eq!(c.answer(&f, "fp1").as_deref(), Some(&b"{}"[..]));
        assert!(c.answer(&f, "fp2").is_none());
        for i in 0..100 {
            let g = PopulationFilter {
                section_ids: vec![format!("S{i}")],
                ..PopulationFilter::default()
            };
            c.keep_answer(g, "fp".into(), Bytes::from(vec![b' '; 500]));
        }
        assert!(c.usage().bytes <= 4096, "{:?}", c.usage());
        c.keep_network_gamma("n1".into(), (40, Some(0.19)));
        assert_eq!(c.network_gamma("n1"), Some((40, Some(0.19))));
        assert_eq!(c.network_gamma("n2"), None);
        c.clear();
        assert_eq!(c.usage().entries, 0);
        assert_eq!(c.network_gamma("n1"), None);
    }
}
