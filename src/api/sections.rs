//! Track sections over HTTP: create, list, read, change ([`crate::app::sections`] holds the
//! use cases; a change of parameters or line speed re-queues the section's computations).

use super::validate::{check_limit, decode_cursor, encode_cursor};
use super::{ApiJson, ApiPath, ApiQuery, AppError, AppState, RequireAdmin, RequireRead};
use crate::app::sections::{
    self as use_case, SectionCreate, SectionDetail, SectionPatch, SectionPatched,
};
use crate::store::sections::{self, Section};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::Json;
use serde::{Deserialize, Serialize};

/// Query of the section list.
#[derive(Debug, Deserialize)]
// A misspelt filter or parameter must not be silently ignored.
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    limit: Option<i64>,
    cursor: Option<String>,
}

/// A page of sections.
#[derive(Debug, Serialize)]
pub struct SectionPage {
    items: Vec<Section>,
    next_cursor: Option<String>,
}

/// `POST /api/v1/sections`.
pub async fn create(
    State(state): State<AppState>,
    _admin: RequireAdmin,
    ApiJson(body): ApiJson<SectionCreate>,
) -> Result<(StatusCode, HeaderMap, Json<Section>), AppError> {
    let section = use_case::create(&state, body).await?;
    let mut headers = HeaderMap::new();
    if let Ok(v) = HeaderValue::from_str(&format!("/api/v1/sections/{}", section.section_id)) {
        headers.insert(header::LOCATION, v);
    }
    Ok((StatusCode::CREATED, headers, Json(section)))
}

/// `GET /api/v1/sections`.
pub async fn list(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> Result<Json<SectionPage>, AppError> {
    let limit = check_limit(q.limit, 100, 1000)?;
    let offset = decode_cursor(q.cursor.as_deref())?;
    let mut items = sections::list(&state.db, limit + 1, offset).await?;
    let next_cursor = (items.len() as i64 > limit).then(|| encode_cursor(offset + limit));
    items.truncate(limit as usize);
    Ok(Json(SectionPage { items, next_cursor }))
}

/// `GET /api/v1/sections/{section_id}`.
pub async fn get_one(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
) -> Result<Json<SectionDetail>, AppError> {
    Ok(Json(use_case::detail(&state, &section_id).await?))
}

/// `PATCH /api/v1/sections/{section_id}`.
pub async fn patch(
    State(state): State<AppState>,
    _admin: RequireAdmin,
    ApiPath(section_id): ApiPath<String>,
    ApiJson(body): ApiJson<SectionPatch>,
) -> Result<Json<SectionPatched>, AppError> {
    Ok(Json(use_case::patch(&state, &section_id, body).await?))
}
