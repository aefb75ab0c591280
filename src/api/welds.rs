//! `GET /api/v1/sections/{section_id}/welds`: the maintenance list, worst first.

use super::validate::{check_limit, check_range, clip, decode_cursor, encode_cursor};
use super::{ApiPath, ApiQuery, AppError, AppState, RequireRead};
use crate::store::sections;
use crate::store::welds::{self, WeldQuery, WeldRow, WeldSort};
use axum::extract::State;
use axum::Json;
use serde::{Deserialize, Serialize};

/// Query of the weld list.
#[derive(Debug, Deserialize)]
// A misspelt filter or parameter must not be silently ignored.
#[serde(deny_unknown_fields)]
pub struct WeldListQuery {
    speed_kmh: Option<f64>,
    sort: Option<String>,
    qi_gt: Option<f64>,
    force_gt_kn: Option<f64>,
    contact_loss: Option<bool>,
    limit: Option<i64>,
    cursor: Option<String>,
}

/// A page of the weld list.
#[derive(Debug, Serialize)]
pub struct WeldPage {
    section_id: String,
    speed_kmh: f64,
    sort: String,
    items: Vec<WeldRow>,
    next_cursor: Option<String>,
}

/// One row per weld (its latest measurement) with the results at one speed.
pub async fn list(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WeldListQuery>,
) -> Result<Json<WeldPage>, AppError> {
    let section = sections::get(&state.db, &section_id)
        .await?
        .ok_or_else(|| {
            AppError::not_found(format!("section '{}' does not exist", clip(&section_id)))
        })?;
    let computed = state.config.speeds_for(section.line_speed_kmh);
    let speed_kmh = q.speed_kmh.unwrap_or(section.line_speed_kmh);
    if !computed.contains(&speed_kmh) {
        return Err(AppError::invalid_field(
            "speed_kmh",
            format!("{speed_kmh} km/h is not computed for this section; computed: {computed:?}"),
        ));
    }
    let sort_text = q.sort.clone().unwrap_or_else(|| "-max_abs_force_kn".into());
    let sort = WeldSort::parse(&sort_text).ok_or_else(|| {
        AppError::invalid_field(
            "sort",
            format!("'{}' is not one of max_abs_force_kn, qi, weld_id, measured_at, position_km (prefix - for descending)", clip(&sort_text)),
        )
    })?;
    for (name, v) in [("qi_gt", q.qi_gt), ("force_gt_kn", q.force_gt_kn)] {
        if let Some(v) = v {
            check_range(v, -1e9, 1e9).map_err(|e| AppError::invalid_field(name, e))?;
        }
    }
    let limit = check_limit(q.limit, 100, 1000)?;
    let offset = decode_cursor(q.cursor.as_deref())?;
    let query = WeldQuery {
        section_id: section_id.clone(),
        speed_kmh,
        sort,
        qi_gt: q.qi_gt,
        force_gt_kn: q.force_gt_kn,
        contact_loss: q.contact_loss,
        limit: limit + 1,
        offset,
    };
    let mut items = welds::list(&state.db, &query).await?;
    let next_cursor = (items.len() as i64 > limit).then(|| encode_cursor(offset + limit));
    items.truncate(limit as usize);
    Ok(Json(WeldPage {
        section_id,
        speed_kmh,
        sort: sort_text,
        items,
        next_cursor,
    }))
}
