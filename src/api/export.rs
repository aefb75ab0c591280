//! Exports for BI tools and other dashboards (read scope):
//! `GET /api/v1/export/welds.csv` and `GET /api/v1/export/welds.json`.
//!
//! One row per weld (its latest measurement, or every measurement with `measurements=all`)
//! and speed: metadata, geometry metrics, forces of both running directions, QI and flags,
//! the contact law behind the force (`contact_model`, `contact_loss_ms`), and `stale` (the
//! results were computed by an older model and are being recomputed; the last CSV column, so
//! that positional readers of the former columns keep working).
//! A measurement not computed yet gets one row with empty speed and force fields, so no weld
//! goes missing from an export. Rows are read page by page in key order (keyset pagination)
//! and streamed, so a large network never sits in memory.
//!
//! Query parameters: `section_id` (repeatable, or comma-separated; default every section),
//! `measurements=latest|all` (default latest), `speed_kmh` (only that speed).

use super::validate::clip;
use super::{ApiQuery, AppError, AppState, FieldError, RequireRead};
use crate::model::ContactModel;
use crate::store::views::{
    export_page, unknown_sections, ExportCursor, ExportMeasurement, ExportResult, ExportScope,
};
use crate::store::Db;
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Measurements read from the database per page of the stream.
const PAGE: i64 = 500;

/// Routes of the export endpoints.
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/api/v1/export/welds.csv", get(welds_csv))
        .route("/api/v1/export/welds.json", get(welds_json))
}

/// One exported row: one measurement at one speed, both running directions combined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportRow {
    /// Track section.
    pub section_id: String,
    /// Rail preset of the section.
    pub rail: String,
    /// Line speed of the section (km/h).
    pub line_speed_kmh: f64,
    /// Weld.
    pub weld_id: String,
    /// Measurement.
    pub measurement_id: String,
    /// When measured (UTC RFC 3339).
    pub measured_at: String,
    /// Measurements stored for this weld.
    pub measurement_count: i64,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// "left" or "right".
    pub rail_side: Option<String>,
    /// Max absolute inclination of the smoothed signal, sample basis (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination of the smoothed signal, 25 mm basis (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// When the results were computed (null while queued).
    pub computed_at: Option<String>,
    /// Speed (km/h; null while queued).
    pub speed_kmh: Option<f64>,
    /// True when the speed is the section's line speed.
    pub is_line_speed: Option<bool>,
    /// Quality index at the speed.
    pub qi: Option<f64>,
    /// Largest absolute dynamic force over both directions (kN).
    pub max_abs_force_kn: Option<f64>,
    /// Largest dynamic force over both directions (kN).
    pub max_force_kn: Option<f64>,
    /// Smallest dynamic force over both directions (kN).
    pub min_force_kn: Option<f64>,
    /// Largest dynamic amplification factor over both directions.
    pub daf: Option<f64>,
    /// Contact loss in either direction.
    pub contact_loss: Option<bool>,
    /// DAF above 2 in either direction.
    pub outside_linear_range: Option<bool>,
    /// Largest absolute force, forward direction (kN).
    pub forward_max_abs_force_kn: Option<f64>,
    /// Where it occurs, forward direction (mm along the profile).
    pub forward_position_of_max_mm: Option<f64>,
    /// Largest absolute force, reverse direction (kN).
    pub reverse_max_abs_force_kn: Option<f64>,
    /// Where it occurs, reverse direction (mm along the profile).
    pub reverse_position_of_max_mm: Option<f64>,
    /// The contact law that produced `max_abs_force_kn` (the direction with the larger
    /// force): `linear` or `hertz`.
    pub contact_model: Option<ContactModel>,
    /// The longer time without contact of the two directions (ms).
    pub contact_loss_ms: Option<f64>,
    /// The results were computed by an older model than the section's current one and are
    /// being recomputed (false while not computed).
    pub stale: bool,
}

/// CSV header, in the field order of [`ExportRow`].
pub const CSV_HEADER: [&str; 28] = [
    "section_id",
    "rail",
    "line_speed_kmh",
    "weld_id",
    "measurement_id",
    "measured_at",
    "measurement_count",
    "position_km",
    "rail_side",
    "max_abs_inclination_mrad",
    "max_abs_inclination_25mm_mrad",
    "computed_at",
    "speed_kmh",
    "is_line_speed",
    "qi",
    "max_abs_force_kn",
    "max_force_kn",
    "min_force_kn",
    "daf",
    "contact_loss",
    "outside_linear_range",
    "forward_max_abs_force_kn",
    "forward_position_of_max_mm",
    "reverse_max_abs_force_kn",
    "reverse_position_of_max_mm",
    "contact_model",
    "contact_loss_ms",
    "stale",
];

/// Characters that make a spreadsheet read a cell as a formula (or, for tab and CR, that
/// hide a formula after them): `=`, `+`, `-`, `@`, tab, CR.
const FORMULA_STARTS: [char; 6] = ['=', '+', '-', '@', '\t', '\r'];

/// A text field, defused against formula injection: a leading `'` (which spreadsheets show
/// as nothing and which makes the cell text) when it starts with one of [`FORMULA_STARTS`],
/// e.g. the weld id `-2+3+cmd|' /C calc'!A0`. Only text columns pass through here: a number
/// such as `-1.25` in a numeric column is data and is written as it is. Quoting is left to
/// the csv writer.
pub(super) fn csv_text(s: &str) -> String {
    if s.starts_with(FORMULA_STARTS) {
        format!("'{s}")
    } else {
        s.to_string()
    }
}

pub(super) fn csv_num(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => String::new(),
    }
}

pub(super) fn csv_bool(v: Option<bool>) -> String {
    v.map(|b| b.to_string()).unwrap_or_default()
}

impl ExportRow {
    /// The row as CSV fields, in [`CSV_HEADER`] order: text fields defused against formula
    /// injection, not yet quoted (the csv writer quotes what needs it).
    pub fn csv_fields(&self) -> [String; 28] {
        [
            csv_text(&self.section_id),
            csv_text(&self.rail),
            csv_num(Some(self.line_speed_kmh)),
            csv_text(&self.weld_id),
            csv_text(&self.measurement_id),
            csv_text(&self.measured_at),
            self.measurement_count.to_string(),
            csv_num(self.position_km),
            self.rail_side.as_deref().map(csv_text).unwrap_or_default(),
            csv_num(Some(self.max_abs_inclination_mrad)),
            csv_num(Some(self.max_abs_inclination_25mm_mrad)),
            self.computed_at
                .as_deref()
                .map(csv_text)
                .unwrap_or_default(),
            csv_num(self.speed_kmh),
            csv_bool(self.is_line_speed),
            csv_num(self.qi),
            csv_num(self.max_abs_force_kn),
            csv_num(self.max_force_kn),
            csv_num(self.min_force_kn),
            csv_num(self.daf),
            csv_bool(self.contact_loss),
            csv_bool(self.outside_linear_range),
            csv_num(self.forward_max_abs_force_kn),
            csv_num(self.forward_position_of_max_mm),
            csv_num(self.reverse_max_abs_force_kn),
            csv_num(self.reverse_position_of_max_mm),
            self.contact_model
                .map(|m| m.as_str().to_string())
                .unwrap_or_default(),
            csv_num(self.contact_loss_ms),
            self.stale.to_string(),
        ]
    }
}

/// Finite or nothing (JSON has no NaN).
fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The rows of one measurement: one per speed (optionally only `speed`), or one empty row.
pub fn rows_of(
    m: &ExportMeasurement,
    results: Option<&Vec<ExportResult>>,
    speed: Option<f64>,
) -> Vec<ExportRow> {
    let base = ExportRow {
        section_id: m.section_id.clone(),
        rail: m.rail.clone(),
        line_speed_kmh: m.line_speed_kmh,
        weld_id: m.weld_id.clone(),
        measurement_id: m.measurement_id.clone(),
        measured_at: m.measured_at.clone(),
        measurement_count: m.measurement_count,
        position_km: m.position_km,
        rail_side: m.rail_side.clone(),
        max_abs_inclination_mrad: m.max_abs_inclination_mrad,
        max_abs_inclination_25mm_mrad: m.max_abs_inclination_25mm_mrad,
        computed_at: m.computed_at.clone(),
        speed_kmh: None,
        is_line_speed: None,
        qi: None,
        max_abs_force_kn: None,
        max_force_kn: None,
        min_force_kn: None,
        daf: None,
        contact_loss: None,
        outside_linear_range: None,
        forward_max_abs_force_kn: None,
        forward_position_of_max_mm: None,
        reverse_max_abs_force_kn: None,
        reverse_position_of_max_mm: None,
        contact_model: None,
        contact_loss_ms: None,
        stale: m.stale,
    };
    let Some(rs) = results.filter(|r| !r.is_empty()) else {
        // Not computed yet: with a speed filter there is nothing at that speed to show.
        return if speed.is_some() {
            Vec::new()
        } else {
            vec![base]
        };
    };
    let mut by_speed: Vec<(f64, Vec<&ExportResult>)> = Vec::new();
    for r in rs {
        if speed.is_some_and(|s| (s - r.speed_kmh).abs() > 1e-9) {
            continue;
        }
        match by_speed.iter_mut().find(|(v, _)| *v == r.speed_kmh) {
            Some((_, list)) => list.push(r),
            None => by_speed.push((r.speed_kmh, vec![r])),
        }
    }
    by_speed.sort_by(|a, b| a.0.total_cmp(&b.0));
    by_speed
        .into_iter()
        .map(|(v, list)| {
            let fwd = list.iter().find(|r| r.direction == "forward");
            let rev = list.iter().find(|r| r.direction == "reverse");
            let fold = |f: fn(&ExportResult) -> f64, pick: fn(f64, f64) -> f64| {
                list.iter().map(|r| f(r)).reduce(pick).and_then(fin)
            };
            // The law of the larger force (ties go to Hertz), as the maintenance list says.
            let contact_model = list
                .iter()
                .max_by(|a, b| {
                    a.max_abs_force_kn.total_cmp(&b.max_abs_force_kn).then(
                        (a.contact_model == ContactModel::Hertz)
                            .cmp(&(b.contact_model == ContactModel::Hertz)),
                    )
                })
                .map(|r| r.contact_model);
            ExportRow {
                speed_kmh: Some(v),
                is_line_speed: Some((v - m.line_speed_kmh).abs() < 1e-9),
                qi: fold(|r| r.qi, f64::max),
                max_abs_force_kn: fold(|r| r.max_abs_force_kn, f64::max),
                max_force_kn: fold(|r| r.max_force_kn, f64::max),
                min_force_kn: fold(|r| r.min_force_kn, f64::min),
                daf: fold(|r| r.daf, f64::max),
                contact_loss: Some(list.iter().any(|r| r.contact_loss)),
                outside_linear_range: Some(list.iter().any(|r| r.outside_linear_range)),
                forward_max_abs_force_kn: fwd.and_then(|r| fin(r.max_abs_force_kn)),
                forward_position_of_max_mm: fwd.and_then(|r| fin(r.position_of_max_mm)),
                reverse_max_abs_force_kn: rev.and_then(|r| fin(r.max_abs_force_kn)),
                reverse_position_of_max_mm: rev.and_then(|r| fin(r.position_of_max_mm)),
                contact_model,
                contact_loss_ms: fold(|r| r.contact_loss_ms, f64::max),
                ..base.clone()
            }
        })
        .collect()
}

/// Output format of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// RFC 4180 CSV with a header row.
    Csv,
    /// A JSON array of row objects.
    Json,
}

/// Parsed query of an export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportQuery {
    /// Sections (empty: all).
    pub section_ids: Vec<String>,
    /// Latest measurement per weld, or all.
    pub scope: ExportScope,
    /// Only this speed.
    pub speed_kmh: Option<f64>,
}

/// Most sections one export may name: bounds the work (and the SQL) of one request.
pub const MAX_EXPORT_SECTIONS: usize = 1_000;

/// Parses the query pairs; every problem is reported at once.
pub fn parse_query(pairs: &[(String, String)]) -> Result<ExportQuery, AppError> {
    let mut q = ExportQuery {
        section_ids: Vec::new(),
        scope: ExportScope::Latest,
        speed_kmh: None,
    };
    let mut errors = Vec::new();
    for (k, v) in pairs {
        match k.as_str() {
            "section_id" => {
                for s in v.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                    if q.section_ids.len() >= MAX_EXPORT_SECTIONS {
                        errors.push(FieldError::field(
                            "section_id",
                            format!("more than {MAX_EXPORT_SECTIONS} sections in one export"),
                        ));
                        break;
                    }
                    if !q.section_ids.iter().any(|x| x == s) {
                        q.section_ids.push(s.to_string());
                    }
                }
            }
            "measurements" => match v.as_str() {
                "latest" => q.scope = ExportScope::Latest,
                "all" => q.scope = ExportScope::All,
                _ => errors.push(FieldError::field(
                    "measurements",
                    format!("'{}' is not one of latest, all", clip(v)),
                )),
            },
            "speed_kmh" => match v.trim().parse::<f64>() {
                Ok(s) if s.is_finite() && s > 0.0 => q.speed_kmh = Some(s),
                _ => errors.push(FieldError::field(
                    "speed_kmh",
                    format!("'{}' is not a positive speed in km/h", clip(v)),
                )),
            },
            other => errors.push(FieldError::field(
                other,
                "unknown query parameter (known: section_id, measurements, speed_kmh)",
            )),
        }
    }
    if errors.is_empty() {
        Ok(q)
    } else {
        Err(AppError::BadRequest("invalid export query".into(), errors))
    }
}

async fn welds_csv(
    State(state): State<AppState>,
    _caller: RequireRead,
    ApiQuery(pairs): ApiQuery<Vec<(String, String)>>,
) -> Result<Response, AppError> {
    export(state, &pairs, Format::Csv).await
}

async fn welds_json(
    State(state): State<AppState>,
    _caller: RequireRead,
    ApiQuery(pairs): ApiQuery<Vec<(String, String)>>,
) -> Result<Response, AppError> {
    export(state, &pairs, Format::Json).await
}

async fn export(
    state: AppState,
    pairs: &[(String, String)],
    format: Format,
) -> Result<Response, AppError> {
    let q = parse_query(pairs)?;
    let unknown = unknown_sections(&state.db, &q.section_ids).await?;
    if !unknown.is_empty() {
        let n = unknown.len();
        let named: Vec<String> = unknown
            .iter()
            .take(10)
            .map(|s| format!("'{}'", clip(s)))
            .collect();
        let more = if n > named.len() {
            format!(" and {} more", n - named.len())
        } else {
            String::new()
        };
        return Err(AppError::not_found(format!(
            "unknown section(s): {}{more}",
            named.join(", ")
        )));
    }
    let (ctype, name) = match format {
        Format::Csv => ("text/csv; charset=utf-8", "welds.csv"),
        Format::Json => ("application/json", "welds.json"),
    };
    let body = Body::from_stream(stream(state.db.clone(), q, format));
    let mut resp = body.into_response();
    let h = resp.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(ctype));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{name}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    Ok(resp)
}

/// Where the stream is.
enum Phase {
    Start,
    Rows,
    Done,
}

struct StreamState {
    pool: Db,
    q: ExportQuery,
    format: Format,
    cursor: ExportCursor,
    phase: Phase,
    rows_written: u64,
}

/// A CSV writer of RFC 4180 records (CRLF, fields quoted when they hold a comma, a quote
/// or a line break) into memory, one per page of the stream.
pub(super) fn csv_writer() -> csv::Writer<Vec<u8>> {
    csv::WriterBuilder::new()
        .terminator(csv::Terminator::CRLF)
        .from_writer(Vec::new())
}

/// The CSV header line.
fn csv_header() -> Vec<u8> {
    let mut w = csv_writer();
    // Writing to memory cannot fail.
    let _ = w.write_record(CSV_HEADER);
    w.into_inner().unwrap_or_default()
}

/// Formats one page of rows.
fn format_rows(
    format: Format,
    rows_written: &mut u64,
    page: &[ExportMeasurement],
    results: &HashMap<String, Vec<ExportResult>>,
    speed: Option<f64>,
) -> Vec<u8> {
    let mut csv = (format == Format::Csv).then(csv_writer);
    let mut out = String::new();
    for m in page {
        for row in rows_of(m, results.get(&m.measurement_id), speed) {
            match &mut csv {
                Some(w) => {
                    // Writing to memory cannot fail.
                    let _ = w.write_record(row.csv_fields());
                }
                None => {
                    if *rows_written > 0 {
                        out.push_str(",\n");
                    }
                    // A struct of strings, numbers and booleans always serialises.
                    let _ = write!(out, "{}", serde_json::to_string(&row).unwrap_or_default());
                }
            }
            *rows_written += 1;
        }
    }
    match csv {
        Some(w) => w.into_inner().unwrap_or_default(),
        None => out.into_bytes(),
    }
}

/// The body: header (or `[`), then a chunk per page, then the closing `]`.
fn stream(
    pool: Db,
    q: ExportQuery,
    format: Format,
) -> impl futures_util::Stream<Item = Result<Bytes, std::io::Error>> + Send {
    let st = StreamState {
        pool,
        q,
        format,
        cursor: ExportCursor::default(),
        phase: Phase::Start,
        rows_written: 0,
    };
    futures_util::stream::unfold(st, |mut st| async move {
        match st.phase {
            Phase::Start => {
                st.phase = Phase::Rows;
                let head = match st.format {
                    Format::Csv => csv_header(),
                    Format::Json => b"[\n".to_vec(),
                };
                Some((Ok(Bytes::from(head)), st))
            }
            Phase::Rows => {
                match export_page(&st.pool, &st.q.section_ids, st.q.scope, &st.cursor, PAGE).await {
                    Ok((page, results)) => {
                        if let Some(last) = page.last() {
                            st.cursor = ExportCursor {
                                section_id: last.section_id.clone(),
                                weld_id: last.weld_id.clone(),
                                measured_at: last.measured_at.clone(),
                                measurement_id: last.measurement_id.clone(),
                            };
                        }
                        if (page.len() as i64) < PAGE {
                            st.phase = Phase::Done;
                        }
                        let (format, speed) = (st.format, st.q.speed_kmh);
                        let mut out =
                            format_rows(format, &mut st.rows_written, &page, &results, speed);
                        if matches!(st.phase, Phase::Done) && st.format == Format::Json {
                            out.extend_from_slice(b"\n]\n");
                        }
                        Some((Ok(Bytes::from(out)), st))
                    }
                    Err(e) => {
                        // Headers are gone already: abort the body so the client sees a
                        // truncated transfer rather than a silently short export.
                        tracing::error!(error = %e, "export stream failed");
                        st.phase = Phase::Done;
                        Some((Err(std::io::Error::other(e.to_string())), st))
                    }
                }
            }
            Phase::Done => None,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meas(computed: bool) -> ExportMeasurement {
        ExportMeasurement {
            section_id: "s1".into(),
            rail: "54E1".into(),
            line_speed_kmh: 140.0,
            weld_id: "=w,1".into(),
            measurement_id: "m1".into(),
            measured_at: "2024-03-01T08:00:00Z".into(),
            measurement_count: 2,
            position_km: Some(12.5),
            rail_side: Some("left".into()),
            max_abs_inclination_mrad: 3.5,
            max_abs_inclination_25mm_mrad: 2.9,
            computed_at: computed.then(|| "2024-03-02T00:00:00Z".into()),
            stale: computed,
        }
    }

    fn res(speed: f64, dir: &str, fmax: f64, fmin: f64, loss: bool) -> ExportResult {
        ExportResult {
            measurement_id: "m1".into(),
            speed_kmh: speed,
            direction: dir.into(),
            max_force_kn: fmax,
            min_force_kn: fmin,
            max_abs_force_kn: fmax.abs().max(fmin.abs()),
            position_of_max_mm: 500.0,
            daf: 1.0 + fmax / 112.5,
            contact_loss: loss,
            outside_linear_range: false,
            qi: 1.2,
            contact_model: if loss {
                ContactModel::Hertz
            } else {
                ContactModel::Linear
            },
            contact_loss_ms: if loss { 1.5 } else { 0.0 },
        }
    }

    #[test]
    fn rows_combine_directions_per_speed() {
        let rs = vec![
            res(140.0, "forward", 30.0, -20.0, false),
            res(140.0, "reverse", 25.0, -40.0, true),
            res(40.0, "forward", 9.0, -5.0, false),
            res(40.0, "reverse", 8.0, -6.0, false),
        ];
        let rows = rows_of(&meas(true), Some(&rs), None);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].speed_kmh, Some(40.0));
        assert_eq!(rows[0].is_line_speed, Some(false));
        let r = &rows[1];
        assert_eq!(r.is_line_speed, Some(true));
        assert_eq!(r.max_abs_force_kn, Some(40.0));
        assert_eq!(r.max_force_kn, Some(30.0));
        assert_eq!(r.min_force_kn, Some(-40.0));
        assert_eq!(r.contact_loss, Some(true));
        assert_eq!(r.forward_max_abs_force_kn, Some(30.0));
        assert_eq!(r.reverse_max_abs_force_kn, Some(40.0));
        // The larger force (reverse) was made with Hertz; the loss time is the longer one.
        assert_eq!(r.contact_model, Some(ContactModel::Hertz));
        assert_eq!(r.contact_loss_ms, Some(1.5));
        assert_eq!(rows[0].contact_model, Some(ContactModel::Linear));
        assert_eq!(rows[0].contact_loss_ms, Some(0.0));
        let only = rows_of(&meas(true), Some(&rs), Some(40.0));
        assert_eq!(only.len(), 1);
        // Queued: one empty row, none when filtering by speed.
        let q = rows_of(&meas(false), None, None);
        assert_eq!(q.len(), 1);
        assert!(q[0].speed_kmh.is_none() && q[0].computed_at.is_none());
        assert!(rows_of(&meas(false), None, Some(40.0)).is_empty());
    }

    #[test]
    fn csv_and_json_carry_the_same_columns() {
        let rs = vec![res(140.0, "forward", 30.0, -20.0, false)];
        let row = rows_of(&meas(true), Some(&rs), None).remove(0);
        let json = serde_json::to_value(&row).unwrap();
        let keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut header = CSV_HEADER.to_vec();
        header.sort_unstable();
        let mut keys_sorted = keys.clone();
        keys_sorted.sort_unstable();
        assert_eq!(keys_sorted, header);
        let fields = row.csv_fields();
        // The weld id starts with '=' and holds a comma: defused here, quoted by the writer.
        assert_eq!(fields[3], "'=w,1");
        assert_eq!(fields[15], "30");
        assert_eq!(fields[21], "30");
        assert_eq!(fields[23], "", "no reverse result");
        assert_eq!(fields[25], "linear");
        assert_eq!(fields[26], "0");
        assert_eq!(fields[27], "true", "stale, the last column");
        assert_eq!(json["stale"], true);
    }

    #[test]
    fn csv_defuses_formulas_in_text_only_and_quotes_round_trip() {
        let mut m = meas(true);
        let rs = vec![res(140.0, "forward", 30.0, -1.25, false)];
        let mut page = Vec::new();
        for weld in [
            "-2+3+cmd|' /C calc'!A0",
            "=1+1",
            "+1",
            "@SUM(A1)",
            "\tx",
            "\rx",
            "W 1,\"north\"",
        ] {
            m.weld_id = weld.into();
            page.push(m.clone());
        }
        let mut results = HashMap::new();
        results.insert("m1".to_string(), rs);
        let mut n = 0;
        let mut bytes = csv_header();
        bytes.extend(format_rows(Format::Csv, &mut n, &page, &results, None));
        let mut r = csv::Reader::from_reader(bytes.as_slice());
        let header = r.headers().unwrap().clone();
        assert_eq!(header.iter().collect::<Vec<_>>(), CSV_HEADER.to_vec());
        let col = |name: &str| CSV_HEADER.iter().position(|h| *h == name).unwrap();
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 7);
        for (row, weld) in rows.iter().zip(&page) {
            let got = &row[col("weld_id")];
            if weld.weld_id.starts_with('W') {
                assert_eq!(got, weld.weld_id, "quotes and commas round-trip");
            } else {
                assert_eq!(got, format!("'{}", weld.weld_id), "defused");
            }
            // Numbers are data: a negative force is not a formula.
            assert_eq!(&row[col("min_force_kn")], "-1.25");
        }
    }

    #[test]
    fn query_parsing_reports_every_problem() {
        let p = |v: &[(&str, &str)]| {
            parse_query(
                &v.iter()
                    .map(|(a, b)| (a.to_string(), b.to_string()))
                    .collect::<Vec<_>>(),
            )
        };
        let q = p(&[
            ("section_id", "a,b"),
            ("section_id", "a"),
            ("measurements", "all"),
        ])
        .unwrap();
        assert_eq!(q.section_ids, vec!["a", "b"]);
        assert_eq!(q.scope, ExportScope::All);
        let e = p(&[("speed_kmh", "fast"), ("measurements", "x"), ("foo", "1")]).unwrap_err();
        match e {
            AppError::BadRequest(_, errs) => assert_eq!(errs.len(), 3),
            other => panic!("{other:?}"),
        }
    }
}
