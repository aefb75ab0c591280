//! The HTTP edge composed: the API's and the dashboard's routes (siblings) in one router,
//! with the body limit, metrics and request logging every route shares.

use crate::app::AppState;
use axum::extract::DefaultBodyLimit;
use axum::Router;

/// The whole service over `state`: every route of the API and of the dashboard.
pub fn router(state: AppState) -> Router {
    let limit = state.config.body_limit_bytes;
    crate::api::fallbacks(crate::api::routes(&state).merge(crate::dashboard::routes()))
        .layer(DefaultBodyLimit::max(limit))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            crate::api::metrics::observe,
        ))
        .with_state(state)
}
