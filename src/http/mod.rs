//! The HTTP plumbing shared by the two edges, `api` and `dashboard` (siblings, composed by
//! `web`): problem+json errors and the extractors whose rejections become them
//! ([`error`]), bearer and cookie authentication ([`auth`]), request ids, access logs and
//! request counts ([`observe`]), and the accept loop with its timeouts and caps
//! ([`server`]). It sits on `app` and knows neither edge.

pub mod auth;
pub mod error;
pub mod observe;
pub mod server;

pub use auth::{
    session_cookie, session_set_cookie, Caller, RequireAdmin, RequireIngest, RequireJobRead,
    RequireRead, TOKEN_COOKIE,
};
pub use error::{fallbacks, ApiJson, ApiPath, ApiQuery, Problem, PROBLEM_JSON};

use crate::app::AppState;
use axum::extract::DefaultBodyLimit;
use axum::Router;

/// `router` with what every route shares: the body limit (`--body-limit-bytes`), request
/// ids, the access log and request counts.
pub fn shared_layers(router: Router<AppState>, state: &AppState) -> Router<AppState> {
    observe::layer(
        router.layer(DefaultBodyLimit::max(state.config.body_limit_bytes)),
        state,
    )
}
