//! The HTTP API: handlers by resource ([`routes`]), on the shared plumbing of
//! [`crate::http`] (auth, problem+json errors, request logs, the accept loop), whose modules
//! are re-exported here under their former paths.

pub mod export;
mod health;
mod jobs;
mod measurements;
pub mod metrics;
mod sections;
pub mod statistics;
mod studies;
mod tokens;
mod validate;
mod welds;

pub use crate::app::{
    create_token, test_state, test_state_with, AppState, AuthSettings, Metrics, ServiceConfig,
    DEFAULT_BODY_LIMIT_BYTES, DEFAULT_CACHE_MB, DEFAULT_SPEEDS_KMH,
};
pub use crate::app::{AppError, FieldError};
pub use crate::http::{auth, error, fallbacks, server};
pub use crate::http::{
    ApiJson, ApiPath, ApiQuery, Caller, Problem, RequireAdmin, RequireIngest, RequireJobRead,
    RequireRead, TOKEN_COOKIE,
};

use axum::routing::{delete, get, post};
use axum::Router;

/// The API's routes (health, metrics, openapi, `/api/v1`, statistics, exports), without
/// state, fallbacks or the shared layers: `web::router` composes them with the
/// dashboard's.
pub fn routes(state: &AppState) -> Router<AppState> {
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
        .route(
            "/api/v1/sections/{section_id}/track-model",
            get(studies::track_model),
        )
        .route("/api/v1/sections/{section_id}/welds", get(welds::list))
        .route(
            "/api/v1/sections/{section_id}/welds.csv",
            get(welds::export_csv),
        )
        .route(
            "/api/v1/sections/{section_id}/welds.json",
            get(welds::export_json),
        )
        .route(
            "/api/v1/sections/{section_id}/welds/{weld_id}",
            get(welds::get_one),
        )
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
}
