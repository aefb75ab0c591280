//! `GET /api/v1/sections/{section_id}/welds`: the maintenance list, worst first
//! ([`crate::app::maintenance`]); `…/welds.csv` and `…/welds.json`: every weld the same
//! filters select, for a spreadsheet or a work order; `…/welds/{weld_id}`: one weld with its
//! measurements over time and its trend ([`crate::app::welds`]).

use super::export::{csv_bool, csv_num, csv_text, csv_writer};
use super::{ApiPath, ApiQuery, AppError, AppState, RequireRead};
use crate::app::maintenance::{self, WeldListQuery, WeldPage};
use crate::app::welds::{self, WeldDetail};
use crate::store::welds::WeldRow;
use axum::body::Body;
use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::Json;
use bytes::Bytes;
use futures_util::StreamExt;

/// One row per weld (its latest measurement) with the results at one speed.
pub async fn list(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WeldListQuery>,
) -> Result<Json<WeldPage>, AppError> {
    Ok(Json(maintenance::list(&state, &section_id, q).await?))
}

/// One weld with every measurement and its trend.
pub async fn get_one(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath((section_id, weld_id)): ApiPath<(String, String)>,
) -> Result<Json<WeldDetail>, AppError> {
    Ok(Json(welds::detail(&state, &section_id, &weld_id).await?))
}

/// The columns of the list's CSV export, in order.
pub const LIST_CSV_HEADER: [&str; 20] = [
    "section_id",
    "weld_id",
    "measurement_id",
    "measured_at",
    "position_km",
    "rail_side",
    "measurement_count",
    "max_abs_inclination_25mm_mrad",
    "speed_kmh",
    "max_abs_force_kn",
    "daf",
    "qi",
    "level",
    "reaching_level_date",
    "contact_loss",
    "contact_model",
    "contact_loss_ms",
    "warnings_count",
    "computed_at",
    "stale",
];

fn csv_fields(section_id: &str, speed_kmh: f64, r: &WeldRow) -> [String; 20] {
    [
        csv_text(section_id),
        csv_text(&r.weld_id),
        csv_text(&r.measurement_id),
        r.measured_at.clone(),
        csv_num(r.position_km),
        r.rail_side.clone().unwrap_or_default(),
        r.measurement_count.to_string(),
        csv_num(Some(r.max_abs_inclination_25mm_mrad)),
        csv_num(Some(speed_kmh)),
        csv_num(r.max_abs_force_kn),
        csv_num(r.daf),
        csv_num(r.qi),
        r.level.map(|l| l.as_str().to_string()).unwrap_or_default(),
        r.reaching_level_date.clone().unwrap_or_default(),
        csv_bool(r.contact_loss),
        r.contact_model
            .map(|m| m.as_str().to_string())
            .unwrap_or_default(),
        csv_num(r.contact_loss_ms),
        r.warnings_count.map(|n| n.to_string()).unwrap_or_default(),
        r.computed_at.clone().unwrap_or_default(),
        r.stale.to_string(),
    ]
}

/// Page size of the export's reads.
const EXPORT_PAGE: i64 = 1000;

/// Export format.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Format {
    Csv,
    Json,
}

/// `…/welds.csv`: every weld the list's filters select, in its order.
pub async fn export_csv(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WeldListQuery>,
) -> Result<Response, AppError> {
    export(state, section_id, q, Format::Csv).await
}

/// `…/welds.json`: the same as a JSON array of the list's items.
pub async fn export_json(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    ApiQuery(q): ApiQuery<WeldListQuery>,
) -> Result<Response, AppError> {
    export(state, section_id, q, Format::Json).await
}

fn format_page(format: Format, page: &WeldPage, first: bool) -> Vec<u8> {
    match format {
        Format::Csv => {
            let mut w = csv_writer();
            if first {
                let _ = w.write_record(LIST_CSV_HEADER);
            }
            for r in &page.items {
                // Writing to memory cannot fail.
                let _ = w.write_record(csv_fields(&page.section_id, page.speed_kmh, r));
            }
            w.into_inner().unwrap_or_default()
        }
        Format::Json => {
            let mut out = Vec::new();
            if first {
                out.extend_from_slice(b"[");
            }
            for (i, r) in page.items.iter().enumerate() {
                if !(first && i == 0) {
                    out.extend_from_slice(b",");
                }
                out.extend_from_slice(b"\n");
                // A row of plain fields always serialises.
                out.extend(serde_json::to_vec(r).unwrap_or_default());
            }
            if page.next_cursor.is_none() {
                out.extend_from_slice(b"\n]\n");
            }
            out
        }
    }
}

async fn export(
    state: AppState,
    section_id: String,
    mut q: WeldListQuery,
    format: Format,
) -> Result<Response, AppError> {
    if q.limit.is_some() || q.cursor.is_some() {
        return Err(AppError::invalid_field(
            if q.limit.is_some() { "limit" } else { "cursor" },
            "the export writes every weld the filters select; limit and cursor page the list only",
        ));
    }
    q.limit = Some(EXPORT_PAGE);
    // The first page is read before the answer starts, so a bad filter is a 4xx, not a
    // truncated body.
    let first = maintenance::list(&state, &section_id, q.clone()).await?;
    let (ctype, name) = match format {
        Format::Csv => ("text/csv; charset=utf-8", "csv"),
        Format::Json => ("application/json", "json"),
    };
    let head = format_page(format, &first, true);
    let next = first.next_cursor.clone();
    let rest = futures_util::stream::unfold(
        (state, section_id.clone(), q, next),
        move |(state, section_id, mut q, cursor)| async move {
            let cursor = cursor?;
            q.cursor = Some(cursor);
            match maintenance::list(&state, &section_id, q.clone()).await {
                Ok(page) => {
                    let next = page.next_cursor.clone();
                    let out = format_page(format, &page, false);
                    Some((
                        Ok::<_, std::io::Error>(Bytes::from(out)),
                        (state, section_id, q, next),
                    ))
                }
                Err(e) => {
                    // Headers are gone already: abort the body so the client sees a truncated
                    // transfer rather than a silently short export.
                    tracing::error!(error = %e, "weld list export failed");
                    Some((
                        Err(std::io::Error::other(e.to_string())),
                        (state, section_id, q, None),
                    ))
                }
            }
        },
    );
    let body =
        futures_util::stream::once(async move { Ok::<_, std::io::Error>(Bytes::from(head)) })
            .chain(rest);
    let mut resp = Body::from_stream(body).into_response();
    let h = resp.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(ctype));
    let file = format!("{}-welds.{name}", section_id.replace(['"', '\\'], "_"));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{file}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    Ok(resp)
}
