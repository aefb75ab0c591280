//! The HTTP service: one [`AppState`], one [`router`], handlers by resource, bearer-token
//! auth, problem+json errors, Prometheus metrics and request logs.

pub mod auth;
pub mod error;
pub mod export;
mod health;
mod jobs;
mod measurements;
pub mod metrics;
mod sections;
pub mod server;
pub mod statistics;
mod tokens;
mod validate;
mod welds;

pub use auth::{Caller, RequireAdmin, RequireIngest, RequireJobRead, RequireRead, TOKEN_COOKIE};
pub use error::{ApiJson, ApiPath, ApiQuery, AppError, FieldError, Problem};
pub use metrics::Metrics;

use crate::analysis::AnalysisConfig;
use crate::jobs::Compute;
use crate::store::tokens::Scope;
use axum::extract::DefaultBodyLimit;
use axum::routing::{delete, get, post};
use axum::Router;
use sqlx::SqlitePool;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tokio::sync::{Notify, Semaphore};

/// Default speed set (km/h); each section's line speed is always added.
pub const DEFAULT_SPEEDS_KMH: [f64; 5] = [40.0, 80.0, 140.0, 200.0, 300.0];
/// Default request body limit: 32 MiB.
pub const DEFAULT_BODY_LIMIT_BYTES: usize = 32 * 1024 * 1024;
/// Default bound of the caches (`--cache-mb`), MiB.
pub const DEFAULT_CACHE_MB: u64 = 256;

/// Configuration of the service (from `weldforce serve` flags and environment).
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// SQLite database file.
    pub database: PathBuf,
    /// Computation threads (the bounded CPU pool), default: the number of cores.
    pub workers: usize,
    /// Speeds computed for every weld (km/h), besides the section's line speed.
    pub speeds_kmh: Vec<f64>,
    /// Smoothing and QI limit table.
    pub analysis: AnalysisConfig,
    /// Largest accepted request body (bytes); larger bodies get 413.
    pub body_limit_bytes: usize,
    /// Most measurements in one upload batch.
    pub max_batch_measurements: usize,
    /// Reads (GET of sections, measurements, welds, jobs, statistics) allowed without a token.
    pub public_read: bool,
    /// Lease of a claimed task (seconds); extended while computing.
    pub lease_secs: u64,
    /// Attempts before a task is marked failed.
    pub max_attempts: u32,
    /// Tasks one worker claims at a time.
    pub claim_batch: usize,
    /// Bound of the caches in MiB (engine kernels and engines 7/8, statistics answers 1/8).
    pub cache_mb: u64,
    /// Threads for the CPU work of reads (history, statistics, dashboard), apart from `workers`.
    pub read_threads: usize,
    /// Timeouts and caps of the HTTP edge (connections, uploads in flight).
    pub edge: server::EdgeLimits,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            database: PathBuf::from("weldforce.db"),
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
            speeds_kmh: DEFAULT_SPEEDS_KMH.to_vec(),
            analysis: AnalysisConfig::default(),
            body_limit_bytes: DEFAULT_BODY_LIMIT_BYTES,
            max_batch_measurements: 10_000,
            public_read: false,
            lease_secs: 30,
            max_attempts: 3,
            claim_batch: 64,
            cache_mb: DEFAULT_CACHE_MB,
            read_threads: crate::jobs::default_read_threads(),
            edge: server::EdgeLimits::default(),
        }
    }
}

impl ServiceConfig {
    /// The speeds computed for a section with this line speed: the configured set plus
    /// the line speed, ascending, without repeats.
    pub fn speeds_for(&self, line_speed_kmh: f64) -> Vec<f64> {
        let mut v = self.speeds_kmh.clone();
        v.push(line_speed_kmh);
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
}

/// Authentication settings.
#[derive(Debug, Clone, Copy, Default)]
pub struct AuthSettings {
    /// Reads allowed without a token (off by default).
    pub public_read: bool,
}

/// Everything a handler needs; cheap to clone.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The SQLite pool.
    pub db: SqlitePool,
    /// Service configuration.
    pub config: Arc<ServiceConfig>,
    /// The bounded CPU pool and the engine cache (one engine per parameter set).
    pub compute: Arc<Compute>,
    /// Prometheus counters.
    pub metrics: Arc<Metrics>,
    /// Authentication settings.
    pub auth: AuthSettings,
    /// Woken when new tasks are queued, so idle workers claim at once.
    pub queue_notify: Arc<Notify>,
    /// Uploads parsed at once (one per compute thread): parsing is CPU work off the async
    /// threads, and this bounds it (and the memory of parsed batches) under many uploads.
    pub parse_permits: Arc<Semaphore>,
    /// Uploads in flight at once (`edge.max_uploads`); beyond, 503 before the body is read.
    pub upload_permits: Arc<Semaphore>,
    /// This process's exclusive hold of the database (taken by [`AppState::new`]; `None`
    /// over a pool from [`AppState::with_pool`]). Released when the last clone is dropped.
    pub db_lock: Option<Arc<crate::store::DbLock>>,
}

impl AppState {
    /// Opens (creating and migrating) the database and builds the state. Workers are not
    /// started: see [`crate::jobs::start_workers`].
    pub async fn new(config: ServiceConfig) -> Result<Self, crate::store::StoreError> {
        // Only one process may serve a database: the lock is taken before anything is
        // opened, and a second `serve` on the same file fails here with StoreError::Locked.
        let lock = crate::store::DbLock::acquire(&config.database)?;
        // Readers and writers share the pool; writers serialise on BEGIN IMMEDIATE.
        let db = crate::store::open(&config.database, 8).await?;
        // Under the lock every task still `running` belongs to a dead process: compute it
        // again now rather than after its lease.
        let (requeued, failed) = crate::jobs::queue::recover(&db, config.max_attempts).await?;
        if requeued + failed > 0 {
            tracing::warn!(requeued, failed, "tasks of an earlier process recovered");
        }
        let mut state = Self::with_pool(db, config);
        state.db_lock = Some(Arc::new(lock));
        Ok(state)
    }

    /// Builds the state over an open, migrated pool.
    pub fn with_pool(db: SqlitePool, config: ServiceConfig) -> Self {
        let cache_bytes = config.cache_mb.saturating_mul(1 << 20);
        statistics::set_cache_bytes(cache_bytes / 8);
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
pub async fn test_state(db_path: &Path) -> Result<AppState, crate::store::StoreError> {
    test_state_with(db_path, |_| {}).await
}

/// Like [`test_state`], with the configuration adjusted by `adjust` first.
pub async fn test_state_with(
    db_path: &Path,
    adjust: impl FnOnce(&mut ServiceConfig),
) -> Result<AppState, crate::store::StoreError> {
    let mut config = ServiceConfig {
        database: db_path.to_path_buf(),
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

/// The whole service: every route of this module, of statistics, export and the dashboard,
/// with body limit, metrics and request logging.
pub fn router(state: AppState) -> Router {
    let limit = state.config.body_limit_bytes;
    Router::new()
        .route("/healthz", get(health::healthz))
        .route("/readyz", get(health::readyz))
        .route("/openapi.yaml", get(health::openapi))
        .route("/metrics", get(metrics::metrics_handler))
        .route(
            "/api/v1/sections",
            get(sections::list).post(sections::create),
        )
        .route(
            "/api/v1/sections/{section_id}",
            get(sections::get_one).patch(sections::patch),
        )
        .route(
            "/api/v1/sections/{section_id}/measurements",
            post(measurements::ingest).route_layer(axum::middleware::from_fn_with_state(
                state.clone(),
                server::upload_gate,
            )),
        )
        .route("/api/v1/sections/{section_id}/welds", get(welds::list))
        .route(
            "/api/v1/measurements/{measurement_id}",
            get(measurements::get_one),
        )
        .route(
            "/api/v1/measurements/{measurement_id}/history",
            get(measurements::history),
        )
        .route("/api/v1/jobs/{job_id}", get(jobs::get_one))
        .route("/api/v1/tokens", get(tokens::list).post(tokens::create))
        .route("/api/v1/tokens/{token_id}", delete(tokens::revoke))
        .merge(statistics::routes())
        .merge(export::routes())
        .merge(crate::dashboard::routes())
        .fallback(health::not_found)
        .method_not_allowed_fallback(health::method_not_allowed)
        .layer(DefaultBodyLimit::max(limit))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            metrics::observe,
        ))
        .with_state(state)
}
