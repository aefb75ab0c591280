//! The shared state of the service: database pool, compute pools and caches, metrics,
//! configuration; built once and handed to every edge (API, dashboard, CLI).

use super::caches::StatisticsCache;
use super::config::{AuthSettings, ServiceConfig};
use super::metrics::Metrics;
use crate::jobs::Compute;
use crate::store::tokens::Scope;
use crate::store::Db;
use std::sync::Arc;
use tokio::sync::{Notify, Semaphore};

/// Everything a handler needs; cheap to clone.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The database (SQLite or PostgreSQL pool).
    pub db: Db,
    /// Service configuration.
    pub config: Arc<ServiceConfig>,
    /// The bounded CPU pool and the engine cache (one engine per parameter set).
    pub compute: Arc<Compute>,
    /// Prometheus counters.
    pub metrics: Arc<Metrics>,
    /// Statistics answers and the network's γ, shared by the API and the dashboard.
    pub statistics_cache: Arc<StatisticsCache>,
    /// Authentication settings.
    pub auth: AuthSettings,
    /// Woken when new tasks are queued, so idle workers claim at once.
    pub queue_notify: Arc<Notify>,
    /// Uploads parsed at once (one per compute thread): parsing is CPU work off the async
    /// threads, and this bounds it (and the memory of parsed batches) under many uploads.
    pub parse_permits: Arc<Semaphore>,
    /// Uploads in flight at once (`edge.max_uploads`); beyond, 503 before the body is read.
    pub upload_permits: Arc<Semaphore>,
    /// This process's exclusive hold of an SQLite database (taken by [`AppState::new`];
    /// `None` on PostgreSQL, which many instances share, and over a pool from
    /// [`AppState::with_pool`]). Released when the last clone is dropped.
    pub db_lock: Option<Arc<crate::store::DbLock>>,
}

impl AppState {
    /// The intervention levels of `section`: its own, or the service's default.
    pub fn levels_of(
        &self,
        section: &crate::store::sections::Section,
    ) -> crate::stats::LevelScheme {
        section.levels.unwrap_or(self.config.levels)
    }

    /// Opens (creating and migrating) the database and builds the state, and queues the
    /// recomputation of results made by another model ([`super::staleness::requeue_stale`]).
    /// Workers are not started: see [`crate::jobs::start_workers`].
    pub async fn new(config: ServiceConfig) -> Result<Self, crate::store::StoreError> {
        // Only one process may serve an SQLite database: the lock is taken before anything
        // is opened, and a second `serve` on the same file fails here with
        // StoreError::Locked. PostgreSQL is shared by any number of instances.
        let lock = match config.database.sqlite_path() {
            Some(path) => Some(crate::store::DbLock::acquire(path)?),
            None => None,
        };
        // Readers and writers share the pool; on SQLite writers serialise on BEGIN IMMEDIATE.
        let db = crate::store::open(&config.database, 8).await?;
        // SQLite, under the lock: every task still `running` belongs to a dead process, so it
        // is computed again now rather than after its lease. PostgreSQL: only expired leases
        // (another instance may hold the others).
        let (requeued, failed) = crate::store::queue::recover(&db, config.max_attempts).await?;
        if requeued + failed > 0 {
            tracing::warn!(requeued, failed, "tasks of an earlier process recovered");
        }
        let mut state = Self::with_pool(db, config);
        state.db_lock = lock.map(Arc::new);
        // This binary's model may differ from the one that wrote the results (a new engine
        // version, another smoothing or QI table): mark them stale and queue them again.
        super::staleness::requeue_stale(&state).await?;
        Ok(state)
    }

    /// Builds the state over an open, migrated pool.
    pub fn with_pool(db: impl Into<Db>, config: ServiceConfig) -> Self {
        let db = db.into();
        let cache_bytes = config.cache_mb.saturating_mul(1 << 20);
        let compute = Arc::new(Compute::with_options(
            crate::jobs::ComputeOptions {
                threads: config.workers,
                read_threads: config.read_threads,
                cache_bytes: cache_bytes - cache_bytes / 8,
            },
            config.analysis.clone(),
        ));
        let parse_permits = Arc::new(Semaphore::new(config.workers.max(1)));
        let upload_permits = Arc::new(Semaphore::new(config.edge.max_uploads));
        Self {
            db,
            auth: AuthSettings {
                public_read: config.public_read,
            },
            config: Arc::new(config),
            compute,
            metrics: Arc::new(Metrics::default()),
            statistics_cache: Arc::new(StatisticsCache::new(cache_bytes / 8)),
            queue_notify: Arc::new(Notify::new()),
            parse_permits,
            upload_permits,
            db_lock: None,
        }
    }
}

/// The workers' share of the state: pool, compute, queue wake-up, their settings, and the
/// metrics counter of computations.
impl From<&AppState> for crate::jobs::WorkerContext {
    fn from(state: &AppState) -> Self {
        let metrics = Arc::clone(&state.metrics);
        Self {
            db: state.db.clone(),
            compute: Arc::clone(&state.compute),
            queue_notify: Arc::clone(&state.queue_notify),
            settings: Arc::new(crate::jobs::WorkerSettings {
                lease_secs: state.config.lease_secs,
                max_attempts: state.config.max_attempts,
                claim_batch: state.config.claim_batch,
                speeds_kmh: state.config.speeds_kmh.clone(),
            }),
            on_computed: Arc::new(move |secs, ok| metrics.observe_computation(secs, ok)),
        }
    }
}

/// For tests in any file: a state over a fresh migrated database at `db_path`
/// (default configuration, 2 compute threads, no workers running).
pub async fn test_state(
    db_path: impl Into<crate::store::Database>,
) -> Result<AppState, crate::store::StoreError> {
    test_state_with(db_path, |_| {}).await
}

/// Like [`test_state`], with the configuration adjusted by `adjust` first.
pub async fn test_state_with(
    db_path: impl Into<crate::store::Database>,
    adjust: impl FnOnce(&mut ServiceConfig),
) -> Result<AppState, crate::store::StoreError> {
    let mut config = ServiceConfig {
        database: db_path.into(),
        workers: 2,
        ..ServiceConfig::default()
    };
    adjust(&mut config);
    AppState::new(config).await
}

/// For tests and tools: creates a token of `scope` and returns it (the secret string).
pub async fn create_token(
    state: &AppState,
    scope: Scope,
) -> Result<String, crate::store::StoreError> {
    let (token, _) = crate::store::tokens::create(&state.db, scope, "test").await?;
    Ok(token)
}
