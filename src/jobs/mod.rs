//! The durable worker queue and the bounded CPU pool.
//!
//! Uploads commit their measurements and one task per measurement in one transaction
//! ([`queue::create_job`]). Workers ([`start_workers`]) claim tasks with a lease, compute on
//! the [`Compute`] pool (never on the async executor), extend the lease while computing,
//! and write results plus completion in one transaction. A reaper re-queues expired leases.

/// The durable queue of computation tasks (its SQL lives in the store).
pub use crate::store::queue;
mod worker;

pub use worker::{start_workers, WorkerHandle};

use crate::store::Db;
use tokio::sync::Notify;

use crate::analysis::{AnalysisConfig, AnalysisError, WeldAnalysis};
use crate::geometry::Profile;
use crate::model::{
    CacheUsage, ContactChoice, Engine, KernelCache, ModelError, ModelParams, ParamsKey,
};
use quick_cache::sync::Cache;
use quick_cache::Weighter;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Default bound of the compute caches (kernels and engines) of [`Compute::new`], bytes.
pub const DEFAULT_COMPUTE_CACHE_BYTES: u64 = 224 << 20;
/// Share of the compute caches' bound given to engines (their ramp tables, 2 MB for
/// ordinary welds, more for long overpasses at low speed); the rest holds kernels.
const ENGINE_SHARE: f64 = 0.3;

/// Settings of the workers (from the service configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerSettings {
    /// Lease of a claimed task (seconds); extended while computing.
    pub lease_secs: u64,
    /// Attempts before a task is marked failed.
    pub max_attempts: u32,
    /// Tasks one worker claims at a time.
    pub claim_batch: usize,
    /// Speeds computed for every weld (km/h), besides its section's line speed.
    pub speeds_kmh: Vec<f64>,
}

/// Observer of each finished computation: its duration (s) and whether it succeeded.
pub type ComputationObserver = Arc<dyn Fn(f64, bool) + Send + Sync>;

/// What the workers need, handed down by the layer above (the workers know no HTTP and no
/// application state).
#[derive(Clone)]
pub struct WorkerContext {
    /// The database (the writer task opens its own connection with the same options).
    pub db: Db,
    /// The compute pool and the engine cache.
    pub compute: Arc<Compute>,
    /// Woken when new tasks are queued, so idle workers claim at once.
    pub queue_notify: Arc<Notify>,
    /// Leases, attempts, claim size and speeds.
    pub settings: Arc<WorkerSettings>,
    /// Called once per computed measurement (the service counts them for `/metrics`).
    pub on_computed: ComputationObserver,
}

impl std::fmt::Debug for WorkerContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkerContext")
            .field("compute", &self.compute)
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

/// A computation that could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ComputeError {
    /// The analysis rejected its input.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The engine could not be built for the parameters.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The computation panicked (a bug); the message is kept for the job's errors.
    #[error("computation panicked: {0}")]
    Panicked(String),
    /// The pool was shut down before the work ran.
    #[error("compute pool unavailable")]
    PoolGone,
}

/// Sizes of the pools and the bound of the caches of a [`Compute`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ComputeOptions {
    /// Threads computing uploads (at least 1).
    pub threads: usize,
    /// Threads for the CPU work of reads (history, statistics, pages; at least 1).
    pub read_threads: usize,
    /// Bound of the kernel and engine caches together (bytes).
    pub cache_bytes: u64,
}

impl ComputeOptions {
    /// `threads` compute threads, the default read pool and cache bound.
    pub fn with_threads(threads: usize) -> Self {
        Self {
            threads,
            read_threads: default_read_threads(),
            cache_bytes: DEFAULT_COMPUTE_CACHE_BYTES,
        }
    }
}

/// Read threads by default: half the cores, at least one. Reads then never take more than
/// half the machine from uploads (on 2 cores: 2 compute threads and 1 read thread, so a
/// saturated read pool leaves computations at least 2/3 of the CPU), and a lone read still
/// gets a thread of its own.
pub fn default_read_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get() / 2)
        .unwrap_or(1)
        .max(1)
}

/// Sizes of the caches of a [`Compute`] (see [`Compute::cache_stats`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct CacheStats {
    /// Kernel spectra per (parameter set, snapped interval, speed, FFT size).
    pub kernels: CacheUsage,
    /// Engines (ramp tables) per parameter set.
    pub engines: CacheUsage,
}

/// An engine with the weight it was admitted at (quick_cache needs fixed weights; an engine
/// whose tables grew is re-inserted with its new weight).
#[derive(Clone)]
struct EngineEntry {
    engine: Arc<Engine>,
    bytes: u64,
}

/// Weighs engines by their bytes at admission.
#[derive(Clone, Copy)]
struct EngineWeighter;

impl Weighter<ParamsKey, EngineEntry> for EngineWeighter {
    fn weight(&self, _key: &ParamsKey, e: &EngineEntry) -> u64 {
        e.bytes
    }
}

/// The bounded CPU pools (computations and reads) and the engine and kernel caches.
pub struct Compute {
    pool: Option<rayon::ThreadPool>,
    read_pool: Option<rayon::ThreadPool>,
    engines: Cache<ParamsKey, EngineEntry, EngineWeighter>,
    engines_capacity: u64,
    kernels: Arc<KernelCache>,
    /// Smoothing, QI table and the default contact law of every analysis (a section may choose
    /// another contact law: [`Compute::config_for`]).
    pub config: AnalysisConfig,
    threads: usize,
    read_threads: usize,
    /// Computations submitted and not finished ([`Compute::run`]).
    busy: AtomicUsize,
    /// True while a read runs on the idle compute pool (at most one does: see `run_on`).
    lent: AtomicBool,
}

/// Marks the end of a job of [`Compute::run_on`] however it ends: a computation is no longer
/// busy, a lent compute pool is returned.
struct JobDone {
    compute: Arc<Compute>,
    lent: bool,
    computation: bool,
}

impl Drop for JobDone {
    fn drop(&mut self) {
        if self.computation {
            self.compute.busy.fetch_sub(1, Ordering::AcqRel);
        }
        if self.lent {
            self.compute.lent.store(false, Ordering::Release);
        }
    }
}

impl std::fmt::Debug for Compute {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Compute")
            .field("threads", &self.threads)
            .finish_non_exhaustive()
    }
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

fn build_pool(threads: usize, name: &'static str) -> Option<rayon::ThreadPool> {
    // Building a rayon pool only fails when threads cannot be spawned; then work runs on
    // tokio's blocking pool instead (see `run_on`), still off the async threads.
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(move |i| format!("weldforce-{name}-{i}"))
        .build()
        .ok()
}

impl Compute {
    /// A pool of `threads` compute threads (at least 1), the default read pool and cache bound.
    pub fn new(threads: usize, config: AnalysisConfig) -> Self {
        Self::with_options(ComputeOptions::with_threads(threads), config)
    }

    /// Pools and caches as `options` say.
    pub fn with_options(options: ComputeOptions, config: AnalysisConfig) -> Self {
        let threads = options.threads.max(1);
        let read_threads = options.read_threads.max(1);
        let engines_capacity = (options.cache_bytes as f64 * ENGINE_SHARE) as u64;
        let kernels_capacity = options.cache_bytes.saturating_sub(engines_capacity);
        // Engines weigh about 2 MB: the estimate gives small caches a single shard, so one
        // engine fits whenever the bound allows it.
        let estimated_engines = (engines_capacity / (2 << 20)).max(1) as usize;
        Self {
            pool: build_pool(threads, "compute"),
            read_pool: build_pool(read_threads, "read"),
            engines: Cache::with_weighter(estimated_engines, engines_capacity, EngineWeighter),
            engines_capacity,
            kernels: Arc::new(KernelCache::new(kernels_capacity)),
            config,
            threads,
            read_threads,
            busy: AtomicUsize::new(0),
            lent: AtomicBool::new(false),
        }
    }

    /// Entries, bytes and bounds of the kernel and engine caches now.
    pub fn cache_stats(&self) -> CacheStats {
        CacheStats {
            kernels: self.kernels.usage(),
            engines: CacheUsage {
                entries: self.engines.len() as u64,
                bytes: self.engines.weight(),
                capacity_bytes: self.engines_capacity,
            },
        }
    }

    /// Number of threads of the read pool.
    pub fn read_threads(&self) -> usize {
        self.read_threads
    }

    /// Number of compute threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs CPU work on the pool and awaits its result; panics become [`ComputeError::Panicked`].
    pub async fn run<R, F>(self: &Arc<Self>, f: F) -> Result<R, ComputeError>
    where
        R: Send + 'static,
        F: FnOnce(&Compute) -> R + Send + 'static,
    {
        self.run_on(false, f).await
    }

    /// Runs CPU work of a read request (history, statistics, dashboard pages) and awaits it.
    /// Reads get their own bounded pool (`read_threads`) so that however many are queued,
    /// the computation of uploads keeps its own threads.
    pub async fn run_read<R, F>(self: &Arc<Self>, f: F) -> Result<R, ComputeError>
    where
        R: Send + 'static,
        F: FnOnce(&Compute) -> R + Send + 'static,
    {
        self.run_on(true, f).await
    }

    async fn run_on<R, F>(self: &Arc<Self>, read: bool, f: F) -> Result<R, ComputeError>
    where
        R: Send + 'static,
        F: FnOnce(&Compute) -> R + Send + 'static,
    {
        // A read borrows the compute pool when no computation is running or queued, one read
        // at a time and never the only compute thread: a lone statistics answer then uses the
        // whole machine (on 2 cores the read pool has one thread: ~1.7x slower), and a
        // computation arriving meanwhile waits for that one read at most.
        let lent = read
            && self.threads >= 2
            && self.busy.load(Ordering::Acquire) == 0
            && self
                .lent
                .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
                .is_ok();
        if !read {
            self.busy.fetch_add(1, Ordering::AcqRel);
        }
        let done = JobDone {
            compute: Arc::clone(self),
            lent,
            computation: !read,
        };
        let (tx, rx) = tokio::sync::oneshot::channel();
        let job = move || {
            let r = catch_unwind(AssertUnwindSafe(|| f(&done.compute))).map_err(panic_message);
            drop(done);
            let _ = tx.send(r);
        };
        let pool = if read && !lent {
            &self.read_pool
        } else {
            &self.pool
        };
        match pool {
            Some(p) => p.spawn(job),
            None => {
                tokio::task::spawn_blocking(job);
            }
        }
        match rx.await {
            Ok(Ok(r)) => Ok(r),
            Ok(Err(msg)) => Err(ComputeError::Panicked(msg)),
            Err(_) => Err(ComputeError::PoolGone),
        }
    }

    /// Maps `f` over `items` in parallel on the pool the caller runs on (call from inside
    /// [`Compute::run`] or [`Compute::run_read`]: reads stay on the read pool).
    pub fn par_map<T: Sync, R: Send>(
        &self,
        items: &[T],
        f: impl Fn(&T) -> R + Sync + Send,
    ) -> Vec<R> {
        use rayon::prelude::*;
        let on_read_pool = self
            .read_pool
            .as_ref()
            .is_some_and(|p| p.current_thread_index().is_some());
        let pool = if on_read_pool {
            &self.read_pool
        } else {
            &self.pool
        };
        match pool {
            Some(p) => p.install(|| items.par_iter().map(&f).collect()),
            None => items.iter().map(f).collect(),
        }
    }

    /// The engine for `params`, built on first use (a few ms) and cached by `cache_key`;
    /// its kernels go to the shared, bounded kernel cache. Call from pool threads: building
    /// is CPU work.
    pub fn engine(&self, params: &ModelParams) -> Result<Arc<Engine>, ModelError> {
        let key = params.cache_key();
        if let Some(e) = self.engines.get(&key) {
            // Long overpasses extend an engine's tables: re-admit it at its new weight, so
            // the bound counts what is really held.
            let now = e.engine.memory_bytes();
            if now != e.bytes {
                self.engines.insert(
                    key,
                    EngineEntry {
                        engine: Arc::clone(&e.engine),
                        bytes: now,
                    },
                );
            }
            return Ok(e.engine);
        }
        params.validate()?;
        let built: Result<EngineEntry, ModelError> = self.engines.get_or_insert_with(&key, || {
            let engine = Arc::new(Engine::with_kernel_cache(
                *params,
                Arc::clone(&self.kernels),
            )?);
            let bytes = engine.memory_bytes();
            Ok(EngineEntry { engine, bytes })
        });
        built.map(|e| e.engine)
    }

    /// The configuration a section with contact choice `contact` (its `contact_model`; `None`
    /// = the service's default) is computed with: the service's smoothing and QI table with
    /// that contact law. Its fingerprint is the one the section's results carry.
    pub fn config_for(&self, contact: Option<ContactChoice>) -> AnalysisConfig {
        AnalysisConfig {
            contact: contact.unwrap_or(self.config.contact),
            ..self.config.clone()
        }
    }

    /// Analyses one profile with the section's parameters at `speeds_kmh` under the service's
    /// configuration (pool threads only).
    pub fn analyze(
        &self,
        params: &ModelParams,
        profile: &Profile,
        speeds_kmh: &[f64],
    ) -> Result<WeldAnalysis, ComputeError> {
        self.analyze_with(params, &self.config, profile, speeds_kmh)
    }

    /// Analyses one profile with the section's parameters at `speeds_kmh` under `config`
    /// (a section's [`Compute::config_for`]; pool threads only).
    pub fn analyze_with(
        &self,
        params: &ModelParams,
        config: &AnalysisConfig,
        profile: &Profile,
        speeds_kmh: &[f64],
    ) -> Result<WeldAnalysis, ComputeError> {
        let engine = self.engine(params)?;
        catch_unwind(AssertUnwindSafe(|| {
            engine.analyze(profile, config, speeds_kmh)
        }))
        .map_err(|p| ComputeError::Panicked(panic_message(p)))?
        .map_err(ComputeError::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    fn small(cache_bytes: u64) -> Arc<Compute> {
        Arc::new(Compute::with_options(
            ComputeOptions {
                threads: 1,
                read_threads: 1,
                cache_bytes,
            },
            AnalysisConfig::default(),
        ))
    }

    fn rt() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap()
    }

    #[test]
    fn reads_run_on_their_own_pool_and_par_map_stays_there() {
        let c = small(16 << 20);
        rt().block_on(async {
            let names = c
                .run_read(|c| {
                    let me = std::thread::current().name().map(str::to_string);
                    let inner = c.par_map(&[1, 2, 3], |_| {
                        std::thread::current().name().map(str::to_string)
                    });
                    (me, inner)
                })
                .await
                .unwrap();
            assert!(names.0.unwrap().starts_with("weldforce-read-"));
            assert!(names
                .1
                .iter()
                .all(|n| n.as_deref().unwrap().starts_with("weldforce-read-")));
            let name = c
                .run(|c| c.par_map(&[1], |_| std::thread::current().name().map(str::to_string)))
                .await
                .unwrap();
            assert!(name[0]
                .as_deref()
                .unwrap()
                .starts_with("weldforce-compute-"));
        });
    }

    #[test]
    fn a_lone_read_borrows_the_idle_compute_pool_and_only_then() {
        let c = Arc::new(Compute::with_options(
            ComputeOptions {
                threads: 2,
                read_threads: 1,
                cache_bytes: 16 << 20,
            },
            AnalysisConfig::default(),
        ));
        let pool_of = |c: &Arc<Compute>| {
            let c = Arc::clone(c);
            async move {
                c.run_read(|_| std::thread::current().name().unwrap_or("").to_string())
                    .await
                    .unwrap()
            }
        };
        rt().block_on(async {
            assert!(pool_of(&c).await.starts_with("weldforce-compute-"));
            // While a computation runs, reads keep to their own pool.
            let (release_tx, release_rx) = mpsc::channel::<()>();
            let (started_tx, started_rx) = tokio::sync::oneshot::channel::<()>();
            let computation = tokio::spawn({
                let c = Arc::clone(&c);
                async move {
                    c.run(move |_| {
                        let _ = started_tx.send(());
                        release_rx.recv().is_ok()
                    })
                    .await
                }
            });
            started_rx.await.unwrap();
            assert!(pool_of(&c).await.starts_with("weldforce-read-"));
            release_tx.send(()).unwrap();
            assert!(computation.await.unwrap().unwrap());
            // Idle again: the next read borrows, and gives the pool back.
            assert!(pool_of(&c).await.starts_with("weldforce-compute-"));
            assert!(pool_of(&c).await.starts_with("weldforce-compute-"));
        });
    }

    #[test]
    fn a_blocked_read_pool_does_not_hold_computations() {
        let c = small(16 << 20);
        let (release_tx, release_rx) = mpsc::channel::<()>();
        let (started_tx, started_rx) = tokio::sync::oneshot::channel::<()>();
        rt().block_on(async {
            // The only read thread waits until released; more reads queue behind it.
            let blocked = tokio::spawn({
                let c = Arc::clone(&c);
                async move {
                    c.run_read(move |_| {
                        let _ = started_tx.send(());
                        release_rx.recv().is_ok()
                    })
                    .await
                }
            });
            let queued: Vec<_> = (0..8)
                .map(|i| {
                    let c = Arc::clone(&c);
                    tokio::spawn(async move { c.run_read(move |_| i).await })
                })
                .collect();
            started_rx.await.unwrap();
            // A computation still runs (it would wait forever on a shared pool).
            let p = ModelParams::default();
            let profile =
                Profile::from_heights(5.0, vec![0.0, -0.1, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
                    .unwrap();
            let r = c
                .run(move |c| c.analyze(&p, &profile, &[80.0]).map(|a| a.results.len()))
                .await
                .unwrap()
                .unwrap();
            assert_eq!(r, 2);
            assert!(queued.iter().all(|q| !q.is_finished()));
            release_tx.send(()).unwrap();
            assert!(blocked.await.unwrap().unwrap());
            for (i, q) in queued.into_iter().enumerate() {
                assert_eq!(q.await.unwrap().unwrap(), i);
            }
        });
    }

    #[test]
    fn engines_are_cached_within_their_bound() {
        // 30 MB: 9 MB for engines (four of 2 MB), the rest for kernels.
        let c = small(30 << 20);
        let profile =
            Profile::from_heights(5.0, (0..241).map(|i| 1e-3 * i as f64).collect()).unwrap();
        let p0 = ModelParams::default();
        let first = c.engine(&p0).unwrap();
        assert!(Arc::ptr_eq(&first, &c.engine(&p0).unwrap()), "a hit");
        let reference = c.analyze(&p0, &profile, &[40.0, 140.0]).unwrap();
        for round in 0..2 {
            for k in 0..10 {
                let mut p = ModelParams::default();
                p.track.support_stiffness_n_per_m2 *= 1.0 + 0.1 * k as f64;
                let a = c.analyze(&p, &profile, &[40.0, 140.0]).unwrap();
                if k == 0 {
                    assert_eq!(a, reference, "round {round}: eviction changes no number");
                }
                let s = c.cache_stats();
                assert!(s.engines.bytes <= s.engines.capacity_bytes, "{s:?}");
                assert!(s.engines.entries <= 4, "{s:?}");
                assert!(s.kernels.bytes <= s.kernels.capacity_bytes, "{s:?}");
            }
        }
    }

    #[test]
    fn an_engine_whose_tables_grew_is_weighed_again() {
        let c = small(64 << 20);
        let p = ModelParams::default();
        let e = c.engine(&p).unwrap();
        let first = c.cache_stats().engines.bytes;
        // 5 m at 10 km/h: the tables grow far beyond the 0.25 s built up front.
        let z: Vec<f64> = (0..1001).map(|i| 1e-4 * (i as f64 * 0.05).sin()).collect();
        e.force_summary(&z, 0.005, 10.0 / 3.6).unwrap();
        c.engine(&p).unwrap();
        let s = c.cache_stats();
        assert!(s.engines.bytes > 4 * first, "{s:?} vs {first}");
        assert!(s.engines.bytes <= s.engines.capacity_bytes);
        assert_eq!(s.engines.bytes, e.memory_bytes());
    }
}
