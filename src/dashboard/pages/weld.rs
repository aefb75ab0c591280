//! A weld page (`/dashboard/sections/{id}/welds/{weld_id}`): geometry (Fig. 10), force
//! history, wheel and rail displacement (Fig. 9), results per speed, re-measurements.

use super::{bad_query, nav, param, Pairs};
use crate::analysis::{History, SpeedResult};
use crate::app::history::{self, MAX_HISTORY_WORK};
use crate::app::welds::{self as weld_use_case, WeldDetail};
use crate::app::AppError;
use crate::app::AppState;
use crate::dashboard::layout::{
    cards, cards_markup, contact_cell, contact_model_text, figure, flags, level_badge,
    level_meaning, num, page, qi_cell, section_href, url_encode, weld_href,
};
use crate::dashboard::svg::{colour, Chart, LegendPos, Mark, Series};
use crate::dashboard::{html_response, reader, PageError};
use crate::geometry::{Profile, QualityWarning, Smoothed};
use crate::http::RequireRead;
use crate::model::{ContactModel, Direction};
use crate::stats::Level;
use crate::store;
use crate::store::measurements::MeasurementMeta;
use crate::store::sections::Section;
use crate::store::views::{self as queries, WeldMeasurement};
use axum::extract::{OriginalUri, Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use maud::{html, Markup};
use std::fmt::Write as _;

/// Instants of a force history on the weld page.
const HISTORY_POINTS: usize = 1500;

/// What the page asks for: a measurement of the weld (latest if none), a speed, a direction.
/// Parsed up front, but reported only after the weld was found (a 404 before a 400, as ever).
struct Selection {
    measurement_id: Option<String>,
    speed_kmh: Result<Option<f64>, PageError>,
    direction: Result<Direction, PageError>,
}

/// Everything a weld page shows.
struct WeldData {
    /// Signed in with a token (the sign-out button).
    signed_in: bool,
    section_id: String,
    weld_id: String,
    sec: Section,
    /// Every measurement of the weld, oldest first.
    history_list: Vec<WeldMeasurement>,
    /// The measurement shown.
    chosen: WeldMeasurement,
    meta: MeasurementMeta,
    /// Its stored results, per speed and direction.
    results: Vec<SpeedResult>,
    /// Speeds offered in the selector.
    speeds: Vec<f64>,
    /// The overpass shown.
    speed: f64,
    direction: Direction,
    /// Its force and displacement histories.
    hist: History,
    /// The measured profile and its smoothed heights (mm), the model's input.
    profile: Profile,
    smoothed: Smoothed,
    /// Points of the running average (the chart's legend says so).
    smoothing_points: usize,
    /// The weld over time: its latest row, level, measurements with their levels, trend.
    detail: WeldDetail,
}

/// `GET /dashboard/sections/{section_id}/welds/{weld_id}`: geometry (Fig. 10), force history,
/// wheel and rail displacement (Fig. 9), results per speed, re-measurements.
pub(crate) async fn weld(
    State(state): State<AppState>,
    uri: OriginalUri,
    headers: HeaderMap,
    auth: Result<RequireRead, AppError>,
    Path((section_id, weld_id)): Path<(String, String)>,
    q: Pairs,
) -> Result<Response, PageError> {
    let signed_in = reader(auth, &uri, &headers)?;
    bad_query(&q)?;
    let selection = Selection {
        measurement_id: param(&q, "measurement_id").map(str::to_string),
        speed_kmh: param(&q, "speed_kmh").map(parse_speed).transpose(),
        direction: parse_direction(param(&q, "direction")),
    };
    let data = load(&state, section_id, weld_id, selection, signed_in).await?;
    Ok(html_response(StatusCode::OK, render(&data)))
}

fn parse_speed(s: &str) -> Result<f64, PageError> {
    s.parse::<f64>()
        .ok()
        .filter(|v| {
            v.is_finite()
                && (crate::analysis::MIN_SPEED_KMH..=crate::analysis::MAX_SPEED_KMH).contains(v)
        })
        .ok_or_else(|| {
            PageError::BadRequest(format!(
                "speed_kmh '{s}' is not a speed within {}–{} km/h",
                crate::analysis::MIN_SPEED_KMH,
                crate::analysis::MAX_SPEED_KMH
            ))
        })
}

fn parse_direction(s: Option<&str>) -> Result<Direction, PageError> {
    match s {
        None | Some("forward") => Ok(Direction::Forward),
        Some("reverse") => Ok(Direction::Reverse),
        Some(o) => Err(PageError::BadRequest(format!(
            "direction '{o}' is not one of forward, reverse"
        ))),
    }
}

/// Fetches what a weld page shows (the data side; no HTML here).
async fn load(
    state: &AppState,
    section_id: String,
    weld_id: String,
    selection: Selection,
    signed_in: bool,
) -> Result<WeldData, PageError> {
    let db = &state.db;
    let Some(sec) = store::sections::get(db, &section_id).await? else {
        return Err(PageError::NotFound(format!("no section '{section_id}'")));
    };
    let history_list = queries::weld_measurements(db, &section_id, &weld_id).await?;
    let Some(latest) = history_list.last() else {
        return Err(PageError::NotFound(format!(
            "no weld '{weld_id}' in section '{section_id}'"
        )));
    };
    let chosen = match selection.measurement_id.as_deref() {
        None => latest.clone(),
        Some(id) => history_list
            .iter()
            .find(|m| m.measurement_id == id)
            .cloned()
            .ok_or_else(|| {
                PageError::NotFound(format!("weld '{weld_id}' has no measurement '{id}'"))
            })?,
    };
    let Some(meta) = store::measurements::get_meta(db, &chosen.measurement_id).await? else {
        return Err(PageError::NotFound(format!(
            "no measurement '{}'",
            chosen.measurement_id
        )));
    };
    let results = store::results::for_measurement(db, &chosen.measurement_id).await?;
    let detail = weld_use_case::detail(state, &section_id, &weld_id).await?;
    let speeds = state.config.speeds_for(sec.line_speed_kmh);
    let speed = selection.speed_kmh?.unwrap_or(sec.line_speed_kmh);
    let direction = selection.direction?;

    // Computed on demand (a few ms, on the read pool); fewer instants for very long
    // profiles, so that the history stays within the use case's work limit.
    let samples = usize::try_from(meta.samples).unwrap_or(1).max(1);
    let points = HISTORY_POINTS.min(MAX_HISTORY_WORK / samples).max(2);
    let wh = history::history(state, &chosen.measurement_id, speed, direction, points).await?;
    let smoothing_points = state.compute.config.smoothing_points;
    Ok(WeldData {
        signed_in,
        section_id,
        weld_id,
        sec,
        history_list,
        chosen,
        meta,
        results,
        speeds,
        speed,
        direction,
        hist: wh.history,
        profile: wh.profile,
        smoothed: wh.smoothed,
        smoothing_points,
        detail,
    })
}

/// Renders a weld page from its data (no I/O here).
fn render(d: &WeldData) -> Markup {
    let (sec, meta, hist) = (&d.sec, &d.meta, &d.hist);
    let (section_id, weld_id) = (d.section_id.as_str(), d.weld_id.as_str());
    let here = weld_href(section_id, weld_id);
    // The card shows the stored result of the speed and direction shown — the numbers of the
    // results table — and the plotted history (sampled instants) only where none is stored.
    let stored = d
        .results
        .iter()
        .find(|r| (r.speed_kmh - d.speed).abs() < 1e-9 && r.direction == d.direction);
    let force_range = match stored {
        Some(r) => format!(
            "{} … {} kN",
            num(Some(r.min_force_kn), 1),
            num(Some(r.max_force_kn), 1)
        ),
        None => {
            let fmax = hist
                .force_kn
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let fmin = hist.force_kn.iter().copied().fold(f64::INFINITY, f64::min);
            format!(
                "{} … {} kN (plotted history, not stored)",
                num(Some(fmin), 1),
                num(Some(fmax), 1)
            )
        }
    };
    let chosen_level = d
        .detail
        .measurements
        .iter()
        .find(|m| m.point.measurement_id == d.chosen.measurement_id)
        .and_then(|m| m.level);
    let is_latest = d.detail.latest.measurement_id == d.chosen.measurement_id;
    let line_qi = d
        .results
        .iter()
        .filter(|r| (r.speed_kmh - sec.line_speed_kmh).abs() < 1e-9)
        .map(|r| r.qi)
        .reduce(f64::max);
    let mut speed_opts = d.speeds.clone();
    if !speed_opts.iter().any(|v| (v - d.speed).abs() < 1e-9) {
        speed_opts.push(d.speed);
        speed_opts.sort_by(f64::total_cmp);
    }
    let enc = url_encode(&d.chosen.measurement_id);
    let body = html! {
        h1 { "Weld " (weld_id) }
        p class="lead" {
            "Section " a href=(section_href(section_id)) { (sec.name) }
            (format!(
                " · position {} km · {} rail · measured {} · measurement ",
                num(meta.position_km, 3),
                meta.rail_side.as_deref().unwrap_or("–"),
                meta.measured_at
            ))
            code { (meta.measurement_id) }
            (format!(" · support {}", sec.track.support_summary()))
        }
        @if meta.computed_at.is_none() {
            p class="notice" {
                "The stored results of this measurement are still being computed; the charts \
                 below are computed on demand."
            }
        }
        @if meta.stale {
            p class="notice stale" {
                "The results of this measurement were computed by an older model and are \
                 being recomputed: the table of results below is that model's until the new \
                 results are written; the charts are computed on demand with the current model."
            }
        }
        (cards_markup(&[
            (
                if is_latest { "Level at line speed" } else { "Level of this measurement" },
                html! {
                    (level_badge(chosen_level))
                    @if !is_latest {
                        " (latest: " (level_badge(d.detail.latest.level)) ")"
                    }
                },
            ),
        ]))
        (cards(&[
            (
                "Max inclination (5 mm)",
                format!("{} mrad", num(Some(meta.max_abs_inclination_mrad), 2)),
            ),
            (
                "Max inclination (25 mm)",
                format!("{} mrad", num(Some(meta.max_abs_inclination_25mm_mrad), 2)),
            ),
            ("QI at line speed", num(line_qi, 2)),
            ("Force range at this speed", force_range),
            ("Contact model at this speed", contact_model_text(hist.contact_model).to_string()),
        ]))
        (trend_block(d))
        h2 id="measurement" { "This measurement" }
        // Selection form.
        form class="inline" method="get" action=(here) {
            @if d.history_list.len() > 1 {
                label {
                    "Measurement"
                    select name="measurement_id" data-autosubmit {
                        @for m in &d.history_list {
                            option value=(m.measurement_id)
                                selected[m.measurement_id == d.chosen.measurement_id] {
                                (m.measured_at.get(..10).unwrap_or(&m.measured_at))
                                " (" (m.measurement_id) ")"
                            }
                        }
                    }
                }
            } @else {
                input type="hidden" name="measurement_id" value=(d.chosen.measurement_id);
            }
            label {
                "Speed (km/h)"
                select name="speed_kmh" data-autosubmit {
                    @for v in &speed_opts {
                        option value=(v) selected[(v - d.speed).abs() < 1e-9] {
                            (format!("{v:.0}"))
                            @if (v - sec.line_speed_kmh).abs() < 1e-9 { " (line speed)" }
                        }
                    }
                }
            }
            label {
                "Direction"
                select name="direction" data-autosubmit {
                    @for dir in [Direction::Forward, Direction::Reverse] {
                        option value=(dir.as_str()) selected[dir == d.direction] { (dir.as_str()) }
                    }
                }
            }
            button class="primary" type="submit" { "Show" }
        }
        (warnings_block(meta.warnings.as_deref()))
        div class="charts" {
            (geometry_chart(d))
            (force_chart(hist, sec.vehicle.wheel_load_n / 1e3))
            (displacement_chart(hist))
        }
        // Results per speed.
        h2 id="results" { "Results per speed" }
        p class="lead" {
            "Contact model: the law that made each row's numbers. Time without contact: with \
             Hertz the time the wheel is off the rail (the force is −Q then); with the linear \
             spring the time its force is below −Q, where that spring is not physical."
        }
        div class="scroll" {
            table {
                thead {
                    tr {
                        th { "Speed (km/h)" }
                        th class="l" { "Direction" }
                        th { "Max F (kN)" }
                        th { "Min F (kN)" }
                        th { "Max |F| (kN)" }
                        th { "Time of max (ms)" }
                        th { "Position of max (mm)" }
                        th { "DAF" }
                        th { "QI" }
                        th class="l" { "Contact model" }
                        th { "Time without contact (ms)" }
                        th class="l" { "Flags" }
                        th class="l" {}
                    }
                }
                tbody {
                    @for r in &d.results {
                        tr {
                            td { (num(Some(r.speed_kmh), 0)) }
                            td class="l" { (r.direction.as_str()) }
                            td { (num(Some(r.max_force_kn), 1)) }
                            td { (num(Some(r.min_force_kn), 1)) }
                            td { (num(Some(r.max_abs_force_kn), 1)) }
                            td { (num(Some(r.time_of_max_ms), 2)) }
                            td { (num(Some(r.position_of_max_mm), 0)) }
                            td { (num(Some(r.daf), 2)) }
                            (qi_cell(Some(r.qi)))
                            (contact_cell(Some(r.contact_model)))
                            td { (num(Some(r.contact_loss_ms), 2)) }
                            td class="l" {
                                (flags(
                                    r.contact_loss,
                                    r.outside_linear_range,
                                    r.contact_model,
                                    Some(r.contact_loss_ms),
                                ))
                            }
                            td class="l" {
                                a href={
                                    (here) "?measurement_id=" (enc) "&speed_kmh=" (r.speed_kmh)
                                    "&direction=" (r.direction.as_str())
                                } { "history" }
                            }
                        }
                    }
                    @if d.results.is_empty() {
                        tr { td class="l muted" colspan="13" { "Not computed yet." } }
                    }
                }
            }
        }
        p {
            "API: "
            a href={
                "/api/v1/sections/" (url_encode(section_id)) "/welds/" (url_encode(weld_id))
            } { "weld with trend (JSON)" }
            " · "
            a href={ "/api/v1/measurements/" (enc) } { "measurement (JSON)" }
            " · "
            a href={
                "/api/v1/measurements/" (enc) "/history?speed_kmh=" (d.speed)
                "&direction=" (d.direction.as_str())
            } { "history (JSON)" }
        }
    };
    let nav_items = vec![
        (section_href(section_id), sec.name.clone()),
        (here.clone(), format!("Weld {weld_id}")),
    ];
    page(
        &format!("Weld {weld_id}"),
        &nav(&nav_items),
        d.signed_in,
        body,
    )
}

/// Years drawn past the latest measurement at most: later crossings are in the table only.
const PROJECTION_YEARS_DRAWN: f64 = 10.0;

/// A calendar year with its fraction (the trend chart's x axis) of days since 1970-01-01.
fn year_of(days: f64) -> f64 {
    1970.0 + days / 365.25
}

/// A rate per year with its sign and unit; "–" without a trend.
fn rate_text(v: Option<f64>, digits: usize, unit: &str) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:+.digits$}{unit} per year"),
        _ => "–".into(),
    }
}

/// The weld's level and trend: rates, projected level dates, the chart of the level basis
/// over time with the level lines and the projection, and every measurement.
fn trend_block(d: &WeldData) -> Markup {
    let (dt, levels) = (&d.detail.trend, &d.detail.levels);
    let here = weld_href(&d.section_id, &d.weld_id);
    let latest_level = d.detail.latest.level;
    let basis = levels.basis.as_str();
    let why_none = if dt.measurements < 2 {
        "measured once: a trend needs two measurements at least 30 days apart"
    } else if dt.span_days < 30.0 {
        "its measurements are less than 30 days apart"
    } else {
        "no trend of the level basis yet (results not computed)"
    };
    let date_cell = |l: Level| -> Markup {
        match (dt.projected_level_dates.get(l), latest_level) {
            (Some(date), _) => html! { span class="projected" data-level=(l.as_str()) { (date) } },
            (None, Some(now)) if now >= l => html! { span class="muted" { "reached" } },
            (None, _) if dt.basis.is_some() => {
                html! { span class="muted" { "not reached (flat or falling)" } }
            }
            (None, _) => html! { span class="muted" { "–" } },
        }
    };
    html! {
        h2 id="trend" { "Level and trend" }
        p class="lead" {
            (format!(
                "Levels on {basis} at the line speed ({} km/h): alert from {}, intervention from \
                 {}, immediate from {} — guidance for planning, not a standard. The trend is the \
                 least-squares line over the weld's {} measurement(s) ({:.0} days).",
                num(Some(d.detail.line_speed_kmh), 0),
                levels.alert,
                levels.intervention,
                levels.immediate,
                dt.measurements,
                dt.span_days,
            ))
            @if let Some(l) = latest_level {
                " Now: " (level_badge(Some(l))) " — " (level_meaning(l)) "."
            }
        }
        (cards(&[
            (
                "Inclination trend (25 mm)",
                rate_text(dt.inclination_rate_mrad_per_year, 2, " mrad"),
            ),
            ("Force trend (line speed)", rate_text(dt.force_rate_kn_per_year, 1, " kN")),
            ("QI trend", rate_text(dt.qi_rate_per_year, 3, "")),
            ("DAF trend", rate_text(dt.daf_rate_per_year, 3, "")),
        ]))
        @if dt.basis.is_none() {
            p class="muted" id="no-trend" { "No projection: " (why_none) "." }
        }
        div class="scroll" {
            table id="projected-dates" {
                thead {
                    tr {
                        @for l in [Level::Alert, Level::Intervention, Level::Immediate] {
                            th class="l" { "Reaches " (level_badge(Some(l))) }
                        }
                    }
                }
                tbody {
                    tr {
                        @for l in [Level::Alert, Level::Intervention, Level::Immediate] {
                            td class="l" { (date_cell(l)) }
                        }
                    }
                }
            }
        }
        @if let Some(chart) = trend_chart(d) {
            div class="charts" { (chart) }
        }
        h3 { "Measurements of this weld" }
        div class="scroll" {
            table id="weld-measurements" {
                thead {
                    tr {
                        th class="l" { "Measured" }
                        th class="l" { "Measurement" }
                        th { "Max inclination (mrad)" }
                        th { "Max inclination 25 mm (mrad)" }
                        th { "Max |F| at line speed (kN)" }
                        th { "DAF" }
                        th { "QI" }
                        th class="l" { "Level" }
                        th class="l" { "Contact loss" }
                        th { "Warnings" }
                    }
                }
                tbody {
                    @for m in d.detail.measurements.iter().rev() {
                        @let p = &m.point;
                        tr {
                            td class="l" { (p.measured_at) }
                            td class="l" {
                                a href={ (here) "?measurement_id=" (url_encode(&p.measurement_id)) } {
                                    (p.measurement_id)
                                }
                                @if p.measurement_id == d.chosen.measurement_id {
                                    " " span class="muted" { "(shown)" }
                                }
                            }
                            td { (num(Some(p.max_abs_inclination_mrad), 2)) }
                            td { (num(Some(p.max_abs_inclination_25mm_mrad), 2)) }
                            td { (num(p.max_abs_force_kn, 1)) }
                            td { (num(p.daf, 2)) }
                            (qi_cell(p.qi))
                            td class="l" { (level_badge(m.level)) }
                            td class="l" {
                                @match p.contact_loss {
                                    Some(true) => span class="flag bad" { "contact loss" },
                                    Some(false) => span class="muted" { "no" },
                                    None => span class="muted" { "–" },
                                }
                            }
                            td { (p.warnings_count.map(|n| n.to_string()).unwrap_or_else(|| "–".into())) }
                        }
                    }
                }
            }
        }
    }
}

/// The level basis per measurement over time with the level lines and, with a trend, the
/// projection: from the latest measurement to the fitted line's crossing of each level at the
/// projected dates of the answer. `None` while no measurement has the basis computed.
fn trend_chart(d: &WeldData) -> Option<Markup> {
    let (dt, levels) = (&d.detail.trend, &d.detail.levels);
    let basis = levels.basis.as_str();
    let pts: Vec<(f64, f64)> = d
        .detail
        .measurements
        .iter()
        .filter_map(|m| {
            let t = weld_use_case::days_of(&m.point.measured_at)?;
            let v = levels.value_of(m.point.qi, m.point.daf)?;
            Some((year_of(t), v))
        })
        .collect();
    let &(x_last, v_last) = pts.last()?;
    let x_first = pts.first().map_or(x_last, |p| p.0);
    let crossings: Vec<(f64, f64)> = [Level::Alert, Level::Intervention, Level::Immediate]
        .into_iter()
        .filter_map(|l| {
            let date = dt.projected_level_dates.get(l)?;
            let t = weld_use_case::days_of_date(date)?;
            Some((year_of(t), levels.threshold(l)?))
        })
        .collect();
    // The projection as drawn: cut where it leaves the drawn years.
    let x_end = x_last + PROJECTION_YEARS_DRAWN;
    let mut projection = vec![(x_last, v_last)];
    for &(x, v) in &crossings {
        let &(px, pv) = projection.last()?;
        if x <= x_end {
            projection.push((x, v));
        } else {
            if x > px {
                projection.push((x_end, pv + (v - pv) * (x_end - px) / (x - px)));
            }
            break;
        }
    }
    let shown: Vec<(f64, f64)> = crossings.iter().copied().filter(|c| c.0 <= x_end).collect();
    let x_hi = projection
        .iter()
        .map(|p| p.0)
        .fold(x_last, f64::max)
        .max(x_last + 0.5);
    let mut chart = Chart::new(
        &format!(
            "{} per measurement, levels and projection",
            basis.to_uppercase()
        ),
        "year",
        &format!("{basis} at the line speed (–)"),
    )
    .id("trend")
    .legend(LegendPos::Below)
    .x_range(x_first - 0.25, x_hi + 0.25)
    .y_at_least(0.0)
    .series(Series {
        name: format!("{basis} per measurement"),
        colour: colour(0).into(),
        mark: Mark::Points(4.0),
        points: pts,
        links: vec![],
    });
    if projection.len() > 1 {
        chart = chart.series(Series {
            name: "projection (trend)".into(),
            colour: colour(1).into(),
            mark: Mark::Dashed,
            points: projection,
            links: vec![],
        });
    }
    if !shown.is_empty() {
        chart = chart.series(Series {
            name: "projected level dates".into(),
            colour: colour(1).into(),
            mark: Mark::Points(3.0),
            points: shown,
            links: vec![],
        });
    }
    for l in [Level::Alert, Level::Intervention, Level::Immediate] {
        if let Some(t) = levels.threshold(l) {
            chart = chart.hline(t, &format!("{} {t}", l.as_str()));
        }
    }
    let caption = match dt.basis {
        Some(_) => format!(
            "Points: the {basis} of each measurement. Dashed: from the latest measurement to the \
             fitted line's crossing of each level at its projected date (drawn up to \
             {PROJECTION_YEARS_DRAWN:.0} years ahead)."
        ),
        None => format!("Points: the {basis} of each measurement; no trend to project."),
    };
    Some(figure(chart.render(), &caption))
}

/// The data-quality warnings of the measurement shown: a table when there are any, one line
/// when it is clean or was never checked.
fn warnings_block(warnings: Option<&[QualityWarning]>) -> Markup {
    html! {
        h2 id="warnings" { "Data-quality warnings" }
        @match warnings {
            None => p class="muted" {
                "Not checked: stored before the data-quality checks existed."
            },
            Some([]) => p class="muted" { "None: the record passed every data-quality check." },
            Some(list) => {
                p class="notice" {
                    (format!(
                        "{} warning(s) on this record: its results are computed all the same, \
                         but check the trolley data (marked on the geometry chart).",
                        list.len()
                    ))
                }
                div class="scroll" {
                    table {
                        thead {
                            tr {
                                th class="l" { "Code" }
                                th { "Position (mm)" }
                                th class="l" { "Detail" }
                            }
                        }
                        tbody {
                            @for w in list {
                                tr {
                                    td class="l" { code { (w.code.as_str()) } }
                                    td { (num(Some(w.position_mm), 1)) }
                                    td class="l" { (w.detail) }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Where the warnings sit on the measured profile: (position, measured height at the nearest
/// sample), so that the marks lie on the measured points.
fn warning_marks(profile: &Profile, warnings: &[QualityWarning]) -> Vec<(f64, f64)> {
    let last = profile.z_mm.len().saturating_sub(1);
    warnings
        .iter()
        .filter(|w| w.position_mm.is_finite() && profile.dx_mm > 0.0)
        .filter_map(|w| {
            let i = ((w.position_mm - profile.x0_mm) / profile.dx_mm).round();
            let i = (i.max(0.0) as usize).min(last);
            profile.z_mm.get(i).map(|z| (w.position_mm, *z))
        })
        .collect()
}

fn geometry_chart(d: &WeldData) -> Markup {
    let (dx, x0, points) = (d.profile.dx_mm, d.profile.x0_mm, d.smoothing_points);
    let xs = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .map(|(i, h)| (x0 + i as f64 * dx, *h))
            .collect()
    };
    let chart = Chart::new(
        "Weld geometry (Fig. 10)",
        "position along the rail (mm)",
        "height (mm)",
    )
    .id("geometry")
    .legend(LegendPos::Below)
    .series(Series {
        name: format!("measured ({dx} mm)"),
        colour: "#7a7a7a".into(),
        mark: Mark::Points(1.6),
        points: xs(&d.profile.z_mm),
        links: vec![],
    })
    .series(Series {
        name: format!("{points}-point smoothed (model input)"),
        colour: colour(0).into(),
        mark: Mark::Line,
        // At its own positions: the average exists only where its window fits the record.
        points: (0..d.smoothed.len())
            .map(|i| (d.smoothed.x_mm(i), d.smoothed.z_mm[i]))
            .collect(),
        links: vec![],
    });
    let marks = warning_marks(&d.profile, d.meta.warnings.as_deref().unwrap_or_default());
    let chart = if marks.is_empty() {
        chart
    } else {
        chart.series(Series {
            name: "data-quality warning".into(),
            colour: "#c62828".into(),
            mark: Mark::Points(5.0),
            points: marks,
            links: vec![],
        })
    };
    figure(
        chart.render(),
        "Heights relative to the chord of the straightedge; the running average models the contact patch.",
    )
}

fn force_chart(h: &History, wheel_load_kn: f64) -> Markup {
    let pts: Vec<(f64, f64)> = h
        .t_ms
        .iter()
        .copied()
        .zip(h.force_kn.iter().copied())
        .collect();
    let fmin = h.force_kn.iter().copied().fold(f64::INFINITY, f64::min);
    let mut chart = Chart::new(
        &format!(
            "Dynamic contact force at {:.0} km/h, {}: {}",
            h.speed_kmh,
            h.direction.as_str(),
            contact_model_text(h.contact_model)
        ),
        "time since the wheel entered the profile (ms)",
        "dynamic contact force (kN)",
    )
    .id("force-history")
    .legend(LegendPos::Below)
    .series(Series {
        name: "F(t)".into(),
        colour: colour(1).into(),
        mark: Mark::Line,
        points: pts,
        links: vec![],
    });
    let mut caption = format!(
        "Dynamic component of the wheel–rail contact force (positive: more compression), \
         computed with the {}.",
        contact_model_text(h.contact_model)
    );
    if h.contact_model == ContactModel::Hertz {
        caption.push_str(
            " The Hertz law cannot pull: where the wheel leaves the rail the force is −Q.",
        );
    }
    // The contact-loss line only where the force comes near it, so small forces stay readable.
    if fmin < -0.5 * wheel_load_kn {
        chart = chart.hline(-wheel_load_kn, "−Q: contact loss below");
    } else {
        let _ = write!(
            caption,
            " Contact loss would need F below −Q = −{wheel_load_kn:.1} kN."
        );
    }
    figure(chart.render(), &caption)
}

fn displacement_chart(h: &History) -> Markup {
    let zip =
        |v: &[f64]| -> Vec<(f64, f64)> { h.t_ms.iter().copied().zip(v.iter().copied()).collect() };
    let diff: Vec<f64> = h
        .rail_mm
        .iter()
        .zip(&h.wheel_mm)
        .map(|(r, w)| r - w)
        .collect();
    let chart = Chart::new(
        "Wheel and rail displacement (Fig. 9)",
        "time since the wheel entered the profile (ms)",
        "displacement (mm, positive up)",
    )
    .id("displacements")
    .legend(LegendPos::Below)
    .series(Series {
        name: "wheel u(t)".into(),
        colour: colour(0).into(),
        mark: Mark::Line,
        points: zip(&h.wheel_mm),
        links: vec![],
    })
    .series(Series {
        name: "rail w(0, t)".into(),
        colour: colour(2).into(),
        mark: Mark::Line,
        points: zip(&h.rail_mm),
        links: vec![],
    })
    .series(Series {
        name: "rail − wheel".into(),
        colour: colour(3).into(),
        mark: Mark::Dashed,
        points: zip(&diff),
        links: vec![],
    })
    .series(Series {
        name: "excitation z(t)".into(),
        colour: "#444444".into(),
        mark: Mark::Line,
        points: zip(&h.excitation_mm),
        links: vec![],
    });
    figure(
        chart.render(),
        "Where rail − wheel follows the excitation the response is quasi-static; where it departs, inertia contributes.",
    )
}
