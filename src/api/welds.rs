//! `GET /api/v1/sections/{section_id}/welds`: the maintenance list, worst first
//! ([`crate::app::maintenance`]).

use super::{ApiPath, ApiQuery, AppError, AppState, RequireRead};
use crate::app::maintenance::{self, WeldListQuery, WeldPage};
use axum::extract::State;
use axum::Json;

/// One row per weld (its latest measurement) with the results at one speed.
pub async fn list(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WeldListQuery>,
) -> Result<Json<WeldPage>, AppError> {
    Ok(Json(maintenance::list(&state, &section_id, q).await?))
}
