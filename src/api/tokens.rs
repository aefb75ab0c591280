//! Token administration over HTTP (admin scope): create, list, revoke.

use super::{ApiJson, ApiPath, AppError, AppState, FieldError, RequireAdmin};
use crate::store::tokens::{self, Scope, TokenInfo};
use axum::extract::State;
use axum::http::StatusCode;
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::json;

/// Body of `POST /api/v1/tokens`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenCreate {
    scope: String,
    #[serde(default)]
    name: Option<String>,
}

/// A new token: the secret appears here once and is never stored.
#[derive(Debug, Serialize)]
pub struct TokenCreated {
    token: String,
    #[serde(flatten)]
    info: TokenInfo,
}

/// `POST /api/v1/tokens`.
pub async fn create(
    State(state): State<AppState>,
    _admin: RequireAdmin,
    ApiJson(body): ApiJson<TokenCreate>,
) -> Result<(StatusCode, Json<TokenCreated>), AppError> {
    let scope: Scope = body.scope.parse().map_err(|e: String| {
        AppError::unprocessable(e.clone(), vec![FieldError::field("scope", e)])
    })?;
    let name = body.name.unwrap_or_default();
    if name.chars().count() > 200 || name.chars().any(char::is_control) {
        return Err(AppError::invalid_field(
            "name",
            "at most 200 characters, no control characters",
        ));
    }
    let (token, info) = tokens::create(&state.db, scope, &name).await?;
    Ok((StatusCode::CREATED, Json(TokenCreated { token, info })))
}

/// `GET /api/v1/tokens`.
pub async fn list(
    State(state): State<AppState>,
    _admin: RequireAdmin,
) -> Result<Json<serde_json::Value>, AppError> {
    let items = tokens::list(&state.db).await?;
    Ok(Json(json!({ "items": items })))
}

/// `DELETE /api/v1/tokens/{token_id}`.
pub async fn revoke(
    State(state): State<AppState>,
    _admin: RequireAdmin,
    ApiPath(token_id): ApiPath<String>,
) -> Result<StatusCode, AppError> {
    if tokens::revoke(&state.db, &token_id).await? {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(AppError::not_found(format!(
            "no unrevoked token with id '{}'",
            super::validate::clip(&token_id)
        )))
    }
}
