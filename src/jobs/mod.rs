//! The durable worker queue and the bounded CPU pool.
//!
//! Uploads commit their measurements and one task per measurement in one transaction
//! ([`queue::create_job`]). Workers ([`start_workers`]) claim tasks with a lease, compute on
//! the [`Compute`] pool (never on the async executor), extend the lease while computing,
//! and write results plus completion in one transaction. A reaper re-queues expired leases.

pub mod queue;
mod worker;

pub use worker::{start_workers, WorkerHandle};

use crate::analysis::{AnalysisConfig, AnalysisError, WeldAnalysis};
use crate::geometry::Profile;
use crate::model::{Engine, ModelError, ModelParams};
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};

/// Most distinct parameter sets whose engines are kept; the cache is emptied beyond it.
const ENGINE_CACHE_LIMIT: usize = 64;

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

/// The bounded CPU pool (one thread per configured worker) and the engine cache.
pub struct Compute {
    pool: Option<rayon::ThreadPool>,
    engines: Mutex<HashMap<[u64; 9], Arc<Engine>>>,
    /// Smoothing and QI table used by every analysis.
    pub config: AnalysisConfig,
    threads: usize,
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

impl Compute {
    /// A pool of `threads` threads (at least 1).
    pub fn new(threads: usize, config: AnalysisConfig) -> Self {
        let threads = threads.max(1);
        // Building a rayon pool only fails when threads cannot be spawned; then work runs
        // on tokio's blocking pool instead (see `run`), still off the async threads.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("weldforce-compute-{i}"))
            .build()
            .ok();
        Self {
            pool,
            engines: Mutex::new(HashMap::new()),
            config,
            threads,
        }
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
        let (tx, rx) = tokio::sync::oneshot::channel();
        let me = Arc::clone(self);
        let job = move || {
            let r = catch_unwind(AssertUnwindSafe(|| f(&me))).map_err(panic_message);
            let _ = tx.send(r);
        };
        match &self.pool {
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

    /// Maps `f` over `items` in parallel on this pool (call from inside [`Compute::run`]).
    pub fn par_map<T: Sync, R: Send>(
        &self,
        items: &[T],
        f: impl Fn(&T) -> R + Sync + Send,
    ) -> Vec<R> {
        use rayon::prelude::*;
        match &self.pool {
            Some(p) => p.install(|| items.par_iter().map(&f).collect()),
            None => items.iter().map(f).collect(),
        }
    }

    /// The engine for `params`, built on first use (a few ms) and cached by `cache_key`.
    /// Call from pool threads: building is CPU work.
    pub fn engine(&self, params: &ModelParams) -> Result<Arc<Engine>, ModelError> {
        let key = params.cache_key();
        if let Some(e) = self.engines.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok(e);
        }
        params.validate()?;
        let engine = Arc::new(Engine::new(*params)?);
        if let Ok(mut m) = self.engines.lock() {
            if m.len() >= ENGINE_CACHE_LIMIT {
                m.clear();
            }
            // Another thread may have built the same engine meanwhile; keep the first.
            return Ok(Arc::clone(m.entry(key).or_insert(engine)));
        }
        Ok(engine)
    }

    /// Analyses one profile with the section's parameters at `speeds_kmh` (pool threads only).
    pub fn analyze(
        &self,
        params: &ModelParams,
        profile: &Profile,
        speeds_kmh: &[f64],
    ) -> Result<WeldAnalysis, ComputeError> {
        let engine = self.engine(params)?;
        let config = &self.config;
        catch_unwind(AssertUnwindSafe(|| {
            engine.analyze(profile, config, speeds_kmh)
        }))
        .map_err(|p| ComputeError::Panicked(panic_message(p)))?
        .map_err(ComputeError::from)
    }
}
