//! The HTTP edge composed: the API's and the dashboard's routes (siblings) in one router,
//! with the fallbacks and the layers every route shares ([`crate::http`]).

use crate::app::AppState;
use axum::Router;

/// The whole service over `state`: every route of the API and of the dashboard.
pub fn router(state: AppState) -> Router {
    let routes = crate::api::routes(&state).merge(crate::dashboard::routes());
    crate::http::shared_layers(crate::http::fallbacks(routes), &state).with_state(state)
}
