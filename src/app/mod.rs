//! The application layer between the edges (api, dashboard, cli) and what lies below
//! (store, jobs, analysis, stats, model): the service's configuration and its shared state
//! (database pool, compute and read pools, caches, metrics, upload permits, the database
//! lock). The edges translate HTTP, HTML or argv to it and back; nothing below imports it.

pub mod caches;
pub mod config;
pub mod error;
pub mod history;
pub mod ingest;
pub mod maintenance;
pub mod metrics;
pub mod sections;
pub mod sign_in;
pub mod staleness;
mod state;
pub mod statistics;
pub mod studies;
pub mod validate;
pub mod welds;

pub use caches::StatisticsCache;
pub use config::{
    AuthSettings, EdgeLimits, ServiceConfig, DEFAULT_BODY_LIMIT_BYTES, DEFAULT_CACHE_MB,
    DEFAULT_SPEEDS_KMH,
};
pub use error::{clip, AppError, FieldError};
pub use metrics::Metrics;
pub use state::{create_token, test_state, test_state_with, AppState};
