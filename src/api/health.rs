//! Liveness, readiness and the OpenAPI document (the fallbacks for unknown routes are
//! shared plumbing: [`crate::http::fallbacks`]).

use super::{AppError, AppState};
use axum::extract::State;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;

/// The OpenAPI 3.1 description of every route, embedded at build time.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// `GET /healthz`: the process is alive.
pub async fn healthz() -> Json<serde_json::Value> {
    Json(json!({"status": "ok"}))
}

/// `GET /readyz`: the database answers and every migration is applied.
pub async fn readyz(State(state): State<AppState>) -> Result<Json<serde_json::Value>, AppError> {
    match crate::store::ready(&state.db).await {
        Ok(true) => Ok(Json(json!({"status": "ready"}))),
        Ok(false) => Err(AppError::Unavailable(
            "database migrations are not all applied".into(),
        )),
        Err(e) => Err(AppError::Unavailable(format!("database unreachable: {e}"))),
    }
}

/// `GET /openapi.yaml`.
pub async fn openapi() -> Response {
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/yaml"),
        )],
        OPENAPI_YAML,
    )
        .into_response()
}
