//! A section page (`/dashboard/sections/{id}`): Figs. 11/13–17, Table 2, the regressions
//! and the maintenance list.

use super::{
    bad_query, nav, param, pooled_gamma_text, stale_notice, statistics_of, DirChoice, Pairs,
};
use crate::app::maintenance::WeldListQuery;
use crate::app::statistics::{PopulationSamples, StatisticsAnswer};
use crate::app::validate::encode_cursor;
use crate::app::AppError;
use crate::app::AppState;
use crate::dashboard::layout::{
    cards, contact_cell, figure, flags, num, page, qi_cell, section_href, url_encode, weld_href,
};
use crate::dashboard::svg::{colour, Chart, LegendPos, Mark, Series};
use crate::dashboard::{html_response, reader, PageError};
use crate::http::RequireRead;
use crate::model::ContactChoice;
use crate::stats::{DirectionStats, PopulationStatistics, QuantityStats};
use crate::store;
use crate::store::sections::Section;
use crate::store::views as queries;
use crate::store::welds::WeldRow;
use axum::extract::{OriginalUri, Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use maud::{html, Markup};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Arc;

/// Rows of the maintenance list per page.
const LIST_PAGE: i64 = 50;
/// Most points drawn in one scatter chart (the fits use every weld).
const MAX_SCATTER_POINTS: usize = 2000;

/// Everything a section page shows.
struct SectionData {
    /// Signed in with a token (the sign-out button).
    signed_in: bool,
    /// The section id as requested (the links use it).
    section_id: String,
    sec: Section,
    /// The service's contact law, which the section uses when it chooses none.
    default_contact: ContactChoice,
    /// Stored measurements and distinct welds of the section.
    n_meas: i64,
    n_welds: i64,
    /// Measurements of the section whose results were computed by an older model.
    n_stale: i64,
    /// Welds whose latest measurement has data-quality warnings.
    n_warned: i64,
    /// The section's statistics (cached, the API's numbers) and the welds behind them.
    answer: Arc<StatisticsAnswer>,
    /// The scatter of each speed of the statistics, in their order.
    scatters: Vec<Scatter>,
    /// Weld id per measurement row id of the points drawn (links from the charts).
    weld_ids: HashMap<i64, String>,
    /// One page of the maintenance list.
    list: Vec<WeldRow>,
    page_no: i64,
    dir: DirChoice,
    /// The list's data-quality filter (`warnings=true|false`), if any.
    warnings: Option<bool>,
}

/// `GET /dashboard/sections/{section_id}`: Figs. 11/13–17, Table 2 and the maintenance list.
pub(crate) async fn section(
    State(state): State<AppState>,
    uri: OriginalUri,
    headers: HeaderMap,
    auth: Result<RequireRead, AppError>,
    Path(section_id): Path<String>,
    q: Pairs,
) -> Result<Response, PageError> {
    let signed_in = reader(auth, &uri, &headers)?;
    bad_query(&q)?;
    let dir = DirChoice::parse(param(&q, "direction"))?;
    let page_no: i64 = match param(&q, "page") {
        None => 0,
        Some(p) => p
            .parse::<i64>()
            .ok()
            .filter(|p| (0..=1_000_000).contains(p))
            .ok_or_else(|| PageError::BadRequest(format!("page '{p}' is not a page number")))?,
    };
    let warnings = match param(&q, "warnings") {
        None => None,
        Some("true") => Some(true),
        Some("false") => Some(false),
        Some(o) => {
            return Err(PageError::BadRequest(format!(
                "warnings '{o}' is not one of true, false"
            )))
        }
    };
    let data = load(&state, section_id, dir, page_no, warnings, signed_in).await?;
    Ok(html_response(StatusCode::OK, render(&data)))
}

/// Fetches what a section page shows (the data side; no HTML here).
async fn load(
    state: &AppState,
    section_id: String,
    dir: DirChoice,
    page_no: i64,
    warnings: Option<bool>,
    signed_in: bool,
) -> Result<SectionData, PageError> {
    let db = &state.db;
    let Some(sec) = store::sections::get(db, &section_id).await? else {
        return Err(PageError::NotFound(format!("no section '{section_id}'")));
    };
    let (n_meas, n_welds) = store::sections::counts(db, &section_id).await?;
    let n_stale = crate::app::staleness::stale_measurements(state, Some(&section_id)).await?;
    let n_warned = queries::welds_with_warnings(db, &section_id).await?;
    let answer = statistics_of(state, Some(&section_id)).await?;
    // Thin the scatters first, then name only the welds drawn.
    let scatters: Vec<Scatter> = answer
        .response
        .statistics
        .speeds
        .iter()
        .map(|s| scatter(&answer.samples, s.speed_kmh, dir))
        .collect();
    let mut drawn: Vec<i64> = scatters
        .iter()
        .flat_map(|s| s.rowids.iter().copied())
        .collect();
    drawn.sort_unstable();
    drawn.dedup();
    let weld_ids = weld_ids_of(state, &section_id, &drawn).await?;
    // The maintenance list of the API, worst first at the line speed.
    let list = crate::app::maintenance::list(
        state,
        &section_id,
        WeldListQuery {
            limit: Some(LIST_PAGE),
            cursor: (page_no > 0).then(|| encode_cursor(page_no * LIST_PAGE)),
            warnings,
            ..WeldListQuery::default()
        },
    )
    .await?
    .items;
    Ok(SectionData {
        signed_in,
        section_id,
        sec,
        default_contact: state.compute.config.contact,
        n_meas,
        n_welds,
        n_stale,
        n_warned,
        answer,
        scatters,
        weld_ids,
        list,
        page_no,
        dir,
        warnings,
    })
}

/// The section's contact law in words: its own choice, or the service's default it follows.
fn contact_choice_text(own: Option<ContactChoice>, default: ContactChoice) -> String {
    let words = |c: ContactChoice| match c {
        ContactChoice::Linear => "linear (Eq. 36)",
        ContactChoice::Hertz => "nonlinear Hertz",
        ContactChoice::Auto => "auto (linear; Hertz where the linear result is not valid)",
    };
    match own {
        Some(c) => words(c).to_string(),
        None => format!("{} — the service's default", words(default)),
    }
}

/// Weld ids of the measurement row ids `rowids` (sorted) of a section.
async fn weld_ids_of(
    state: &AppState,
    section_id: &str,
    rowids: &[i64],
) -> Result<HashMap<i64, String>, PageError> {
    if rowids.is_empty() {
        return Ok(HashMap::new());
    }
    // Only the drawn points are named (a few thousand primary-key lookups, not the section).
    let ids = queries::welds_of_rowids(&state.db, rowids).await?;
    Ok(ids
        .into_iter()
        .filter(|(_, (s, _))| s == section_id)
        .map(|(k, (_, w))| (k, w))
        .collect())
}

/// Renders a section page from its data (no I/O here).
fn render(d: &SectionData) -> Markup {
    let (sec, st, dir) = (&d.sec, &d.answer.response.statistics, d.dir);
    let section_id = d.section_id.as_str();
    let links_to = WeldLinks {
        section_id,
        weld_ids: &d.weld_ids,
    };
    let inc = st.inclination.summary.as_ref();
    let line = st
        .speeds
        .iter()
        .find(|s| (s.speed_kmh - sec.line_speed_kmh).abs() < 1e-9);
    let line_mean = line.and_then(|s| {
        dir.pick(&s.directions)
            .force
            .summary
            .as_ref()
            .map(|m| m.mean)
    });
    let force_sets: Vec<(String, &QuantityStats)> = st
        .speeds
        .iter()
        .map(|s| {
            (
                format!("{:.0} km/h", s.speed_kmh),
                &dir.pick(&s.directions).force,
            )
        })
        .collect();
    let enc = url_encode(section_id);
    let body = html! {
        h1 { (sec.name) }
        p class="lead" {
            "Section " code { (sec.section_id) }
            (format!(
                " · line speed {} km/h · rail {} · support {} · wheel load {:.1} kN",
                num(Some(sec.line_speed_kmh), 0),
                sec.rail,
                sec.track.support_summary(),
                sec.vehicle.wheel_load_n / 1e3
            ))
            " · contact " (contact_choice_text(sec.contact_model, d.default_contact))
        }
        @if st.welds_with_results < d.n_welds as usize {
            p class="notice" {
                (format!(
                    "{} of {} welds have results; the figures cover those. Reload for more.",
                    st.welds_with_results, d.n_welds
                ))
            }
        }
        (stale_notice(d.n_stale))
        (cards(&[
            ("Welds", d.n_welds.to_string()),
            ("Measurements", d.n_meas.to_string()),
            ("Welds with data-quality warnings", d.n_warned.to_string()),
            (
                "Mean max inclination",
                format!("{} mrad", num(inc.map(|s| s.mean), 2)),
            ),
            ("CoV of max inclination", num(inc.and_then(|s| s.cov), 2)),
            ("Pooled γ (kN per m/s·mrad)", pooled_gamma_text(st, dir)),
            (
                "Mean max |F| at line speed",
                format!("{} kN", num(line_mean, 1)),
            ),
            (
                "Welds needing nonlinear contact",
                super::overview::nonlinear_text(
                    d.answer.response.nonlinear_welds,
                    d.answer.response.nonlinear_welds_any_speed,
                ),
            ),
        ]))
        // Direction selector (works without JS; the select also submits itself with JS).
        form class="inline" method="get" action=(section_href(section_id)) {
            label {
                "Running direction"
                select name="direction" data-autosubmit {
                    @for c in [DirChoice::Forward, DirChoice::Reverse, DirChoice::Both] {
                        option value=(c.as_str()) selected[c == dir] { (c.label()) }
                    }
                }
            }
            button class="primary" type="submit" { "Show" }
        }
        // Fig. 11: scatter per speed with both lines.
        h2 id="scatter" { "Force against inclination (Figs. 11, 13, 14)" }
        div class="charts" {
            @for (s, sc) in st.speeds.iter().zip(&d.scatters) {
                (scatter_chart(sc, &links_to, dir, dir.pick(&s.directions)))
            }
            @if st.speeds.is_empty() {
                p class="muted" { "No computed results yet." }
            }
        }
        // Fig. 17 densities and Figs. 15–16 probability plots.
        h2 id="distributions" { "Distributions (Figs. 15–17)" }
        div class="charts" {
            (inclination_density_chart(&d.answer.samples, &st.inclination))
            (force_density_chart(st, dir))
            (probability_chart(
                "Lognormal probability plot of the max inclination (Fig. 15b)",
                "ln(max inclination / 1 mrad)",
                "prob-inclination",
                &[("inclination".to_string(), &st.inclination)],
            ))
            (probability_chart(
                "Lognormal probability plot of the max dynamic force (Fig. 16b)",
                "ln(max |dynamic force| / 1 kN)",
                "prob-force",
                &force_sets,
            ))
        }
        // Table 2 and the regressions.
        h2 id="statistics" { "Statistics (Table 2)" }
        (table2(st, dir))
        p {
            (format!(
                "Contact: {} of {} welds with results needed the nonlinear Hertz contact at the \
                 line speed ({} at any speed); their forces in these figures are the nonlinear \
                 ones.",
                d.answer.response.nonlinear_welds,
                st.welds_with_results,
                d.answer.response.nonlinear_welds_any_speed
            ))
        }
        h2 id="regression" { "Regression of force on inclination" }
        (regression_table(st, dir))
        (maintenance_list(d))
        p {
            "Export this section: "
            a href={ "/api/v1/export/welds.csv?section_id=" (enc) } { "CSV" } " · "
            a href={ "/api/v1/export/welds.json?section_id=" (enc) } { "JSON" } " · "
            a href={ "/api/v1/sections/" (enc) "/statistics" } { "statistics (JSON)" }
        }
    };
    let nav_items = vec![(section_href(section_id), sec.name.clone())];
    page(&sec.name, &nav(&nav_items), d.signed_in, body)
}

/// The maintenance list: one page of welds, worst first, with links to the next pages.
fn maintenance_list(d: &SectionData) -> Markup {
    let section_id = d.section_id.as_str();
    let base = section_href(section_id);
    let dir = d.dir.as_str();
    // The filter travels with the page links.
    let filter = match d.warnings {
        Some(w) => format!("&warnings={w}"),
        None => String::new(),
    };
    let shown = match d.warnings {
        Some(true) => " Only welds with data-quality warnings.",
        Some(false) => " Only welds without data-quality warnings.",
        None => "",
    };
    html! {
        h2 id="maintenance" { "Maintenance list" }
        p class="lead" {
            (format!(
                "Welds by largest dynamic force at the line speed ({} km/h, either direction), \
                 latest measurement, worst first (Contact: the law that made the force). \
                 Page {}.{shown}",
                num(Some(d.sec.line_speed_kmh), 0),
                d.page_no + 1
            ))
            " Show: "
            a href={ (base) "?direction=" (dir) "#maintenance" } { "all" } " · "
            a href={ (base) "?direction=" (dir) "&warnings=true#maintenance" } {
                (format!("with warnings ({})", d.n_warned))
            } " · "
            a href={ (base) "?direction=" (dir) "&warnings=false#maintenance" } { "without" }
        }
        div class="scroll" {
            table {
                thead {
                    tr {
                        th { "#" }
                        th class="l" { "Weld" }
                        th { "Position (km)" }
                        th class="l" { "Rail" }
                        th class="l" { "Measured" }
                        th { "Measurements" }
                        th { "Max inclination 25 mm (mrad)" }
                        th { "Max |F| (kN)" }
                        th class="l" { "Contact" }
                        th { "DAF" }
                        th { "QI" }
                        th class="l" { "Flags" }
                        th { "Warnings" }
                    }
                }
                tbody {
                    @for (i, w) in d.list.iter().enumerate() {
                        tr {
                            td { (d.page_no * LIST_PAGE + i as i64 + 1) }
                            td class="l" {
                                a href=(weld_href(section_id, &w.weld_id)) { (w.weld_id) }
                            }
                            td { (num(w.position_km, 3)) }
                            td class="l" { (w.rail_side.as_deref().unwrap_or("–")) }
                            td class="l" { (w.measured_at.get(..10).unwrap_or(&w.measured_at)) }
                            td { (w.measurement_count) }
                            td { (num(Some(w.max_abs_inclination_25mm_mrad), 2)) }
                            td { (num(w.max_abs_force_kn, 1)) }
                            (contact_cell(w.contact_model))
                            td { (num(w.daf, 2)) }
                            (qi_cell(w.qi))
                            td class="l" {
                                @if w.computed_at.is_none() {
                                    span class="muted" { "queued" }
                                } @else {
                                    (flags(
                                        w.contact_loss.unwrap_or(false),
                                        false,
                                        w.contact_model.unwrap_or_default(),
                                        w.contact_loss_ms,
                                    ))
                                }
                            }
                            @match w.warnings_count {
                                None => td class="muted" { "not checked" },
                                Some(0) => td class="muted" { "0" },
                                Some(n) => td class="bad" {
                                    a href={ (weld_href(section_id, &w.weld_id)) "#warnings" } { (n) }
                                },
                            }
                        }
                    }
                    @if d.list.is_empty() {
                        tr { td class="l muted" colspan="13" { "No welds on this page." } }
                    }
                }
            }
        }
        p {
            @if d.page_no > 0 {
                a href={ (base) "?direction=" (dir) (filter) "&page=" (d.page_no - 1) } { "← previous page" }
                " "
            }
            @if d.list.len() as i64 == LIST_PAGE {
                a href={ (base) "?direction=" (dir) (filter) "&page=" (d.page_no + 1) } { "next page →" }
            }
        }
    }
}

/// Links from a section's charts to its weld pages, by measurement row id.
struct WeldLinks<'a> {
    section_id: &'a str,
    weld_ids: &'a HashMap<i64, String>,
}

impl WeldLinks<'_> {
    fn href(&self, mkey: i64) -> String {
        match self.weld_ids.get(&mkey) {
            Some(w) => weld_href(self.section_id, w),
            None => section_href(self.section_id),
        }
    }
}

/// Points (θ, F) of one speed and direction choice, with the measurement row id of each.
/// "Both" takes the larger force of welds computed in both directions, as the statistics do.
fn scatter_points(
    samples: &PopulationSamples,
    speed: f64,
    dir: DirChoice,
) -> (Vec<(f64, f64)>, Vec<i64>) {
    let mut pts = Vec::new();
    let mut keys = Vec::new();
    let Some(col) = samples
        .speeds
        .iter()
        .find(|c| (c.speed_kmh - speed).abs() <= 1e-9)
    else {
        return (pts, keys);
    };
    // NaN marks "no result in this direction".
    let force = |v: &[f32], i: usize| v.get(i).map(|&f| f64::from(f)).filter(|f| f.is_finite());
    for (i, (&key, &theta)) in samples
        .measurement_rowids
        .iter()
        .zip(&samples.inclinations_mrad)
        .enumerate()
    {
        let (f, r) = (force(&col.forward_kn, i), force(&col.reverse_kn, i));
        let v = match dir {
            DirChoice::Forward => f,
            DirChoice::Reverse => r,
            DirChoice::Both => f.zip(r).map(|(a, b)| a.max(b)),
        };
        if let Some(v) = v {
            pts.push((f64::from(theta), v));
            keys.push(key);
        }
    }
    (pts, keys)
}

/// The points of one speed's scatter chart, thinned for drawing.
struct Scatter {
    speed_kmh: f64,
    /// Welds with a result at this speed and direction choice (before thinning).
    n_all: usize,
    /// Largest inclination of all of them (the fitted lines end there).
    xmax: f64,
    /// The points drawn, (θ, F), and the measurement row id of each.
    points: Vec<(f64, f64)>,
    rowids: Vec<i64>,
}

fn scatter(samples: &PopulationSamples, speed: f64, dir: DirChoice) -> Scatter {
    let (all_pts, all_keys) = scatter_points(samples, speed, dir);
    let kept = thin_indices(&all_pts, MAX_SCATTER_POINTS);
    Scatter {
        speed_kmh: speed,
        n_all: all_pts.len(),
        xmax: all_pts.iter().map(|p| p.0).fold(0.0, f64::max),
        points: kept.iter().map(|&i| all_pts[i]).collect(),
        rowids: kept.iter().map(|&i| all_keys[i]).collect(),
    }
}

/// Keeps a chart drawable for large sections: every k-th point plus the largest forces (the
/// welds a reader looks for), at most about `max` in all. Returns the kept indices, in order.
fn thin_indices(pts: &[(f64, f64)], max: usize) -> Vec<usize> {
    if pts.len() <= max {
        return (0..pts.len()).collect();
    }
    let top = max / 10;
    let mut by_force: Vec<usize> = (0..pts.len()).collect();
    by_force.sort_by(|&a, &b| pts[b].1.total_cmp(&pts[a].1));
    let mut keep = vec![false; pts.len()];
    for &i in by_force.iter().take(top) {
        keep[i] = true;
    }
    let stride = pts.len().div_ceil(max - top);
    for i in (0..pts.len()).step_by(stride.max(1)) {
        keep[i] = true;
    }
    (0..pts.len()).filter(|&i| keep[i]).collect()
}

fn scatter_chart(
    sc: &Scatter,
    links_to: &WeldLinks<'_>,
    dir: DirChoice,
    ds: &DirectionStats,
) -> Markup {
    let (speed, n_all, xmax) = (sc.speed_kmh, sc.n_all, sc.xmax);
    let pts = sc.points.clone();
    let links: Vec<String> = sc.rowids.iter().map(|&k| links_to.href(k)).collect();
    let mut chart = Chart::new(
        &format!("{speed:.0} km/h: max |F| against max inclination"),
        "max absolute inclination (mrad)",
        "max |dynamic force| (kN)",
    )
    .id(&format!("scatter-{speed:.0}"))
    .y_at_least(0.0)
    .series(Series {
        name: if pts.len() < n_all {
            format!("welds ({} of n = {n_all} shown)", pts.len())
        } else {
            format!("welds (n = {n_all})")
        },
        colour: colour(0).into(),
        mark: Mark::Points(2.5),
        points: pts,
        links,
    });
    let mut caption = String::new();
    if let Some(o) = ds.through_origin.as_ref() {
        let r2 = o
            .r_squared
            .map(|r| format!("{r:.2}"))
            .unwrap_or_else(|| "–".into());
        chart = chart.series(Series {
            name: format!("F = {:.2}·θ, R² = {r2}", o.slope),
            colour: colour(1).into(),
            mark: Mark::Line,
            points: vec![(0.0, 0.0), (xmax, o.slope * xmax)],
            links: vec![],
        });
        let _ = write!(
            caption,
            "Line through the origin: slope {:.2} kN/mrad",
            o.slope
        );
        if let Some(g) = ds.gamma.as_ref() {
            let _ = write!(caption, ", γ = {:.3} kN per (m/s·mrad)", g.gamma);
        }
        caption.push_str(". ");
    }
    if let Some(o) = ds.ols.as_ref() {
        let r2 = o
            .r_squared
            .map(|r| format!("{r:.2}"))
            .unwrap_or_else(|| "–".into());
        chart = chart.series(Series {
            name: format!("F = {:.1} + {:.2}·θ, R² = {r2}", o.intercept, o.slope),
            colour: colour(2).into(),
            mark: Mark::Dashed,
            points: vec![(0.0, o.intercept), (xmax, o.intercept + o.slope * xmax)],
            links: vec![],
        });
    }
    let _ = write!(
        caption,
        "Direction: {}. Click a point for its weld.",
        dir.label()
    );
    figure(chart.render(), &caption)
}

fn inclination_density_chart(samples: &PopulationSamples, q: &QuantityStats) -> Markup {
    let mut chart = Chart::new(
        "Max inclination: histogram and lognormal fit (Fig. 17)",
        "max absolute inclination (mrad)",
        "probability density (1/mrad)",
    )
    .id("density-inclination")
    .legend(LegendPos::TopRight);
    let vals: Vec<f64> = samples
        .inclinations_mrad
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    if let Some(d) = q.density.as_ref() {
        let top = d.x.last().copied().unwrap_or(0.0);
        if top > 0.0 && !vals.is_empty() {
            let bins = 30usize;
            let w = top / bins as f64;
            let mut counts = vec![0usize; bins];
            for v in &vals {
                let b = (v / w).floor();
                if b >= 0.0 && (b as usize) < bins {
                    counts[b as usize] += 1;
                }
            }
            let n = vals.len() as f64;
            let mut step = vec![(0.0, 0.0)];
            for (i, c) in counts.iter().enumerate() {
                let h = *c as f64 / (n * w);
                step.push((i as f64 * w, h));
                step.push(((i + 1) as f64 * w, h));
            }
            step.push((top, 0.0));
            chart = chart.series(Series {
                name: format!("histogram (n = {})", vals.len()),
                colour: "#888888".into(),
                mark: Mark::Area,
                points: step,
                links: vec![],
            });
        }
        let label = match q.lognormal.as_ref() {
            Some(f) => format!("lognormal μ = {:.2}, σ = {:.2}", f.mu, f.sigma),
            None => "lognormal".into(),
        };
        chart = chart.series(Series {
            name: label,
            colour: colour(0).into(),
            mark: Mark::Line,
            points: d.x.iter().copied().zip(d.pdf.iter().copied()).collect(),
            links: vec![],
        });
    }
    figure(
        chart.render(),
        "Max absolute inclination of the 5-point-smoothed 5 mm signal, latest measurement per weld.",
    )
}

fn force_density_chart(st: &PopulationStatistics, dir: DirChoice) -> Markup {
    let mut chart = Chart::new(
        "Max dynamic force: lognormal densities per speed (Fig. 17)",
        "max |dynamic force| (kN)",
        "probability density (1/kN)",
    )
    .id("density-force")
    .legend(LegendPos::TopRight);
    for (i, s) in st.speeds.iter().enumerate() {
        if let Some(d) = dir.pick(&s.directions).force.density.as_ref() {
            chart = chart.series(Series::speed_density(i, s.speed_kmh, &d.x, &d.pdf));
        }
    }
    figure(
        chart.render(),
        &format!("Fitted lognormal densities, {}.", dir.label()),
    )
}

fn probability_chart(
    title: &str,
    y_label: &str,
    id: &str,
    sets: &[(String, &QuantityStats)],
) -> Markup {
    let mut chart = Chart::new(title, "standard normal variable z (–)", y_label).id(id);
    for (i, (name, q)) in sets.iter().enumerate() {
        let Some(pp) = q.probability_plot.as_ref() else {
            continue;
        };
        let pts: Vec<(f64, f64)> =
            pp.z.iter()
                .zip(&pp.ln_value)
                .filter_map(|(z, l)| l.map(|l| (*z, l)))
                .collect();
        let (zmin, zmax) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.0), a.1.max(p.0))
        });
        chart = chart.series(Series {
            name: name.clone(),
            colour: colour(i).into(),
            mark: Mark::Points(2.0),
            points: pts,
            links: vec![],
        });
        if let Some(f) = q.lognormal.as_ref() {
            if zmin.is_finite() {
                chart = chart.series(Series {
                    name: String::new(),
                    colour: colour(i).into(),
                    mark: Mark::Line,
                    points: vec![(zmin, f.mu + f.sigma * zmin), (zmax, f.mu + f.sigma * zmax)],
                    links: vec![],
                });
            }
        }
    }
    figure(
        chart.render(),
        "Points on a straight line mean a lognormal distribution; lines: the maximum-likelihood fit.",
    )
}

fn quantity_row(label: &str, q: &QuantityStats, digits: usize) -> Markup {
    let s = q.summary.as_ref();
    let ln = q.goodness_of_fit.lognormal.as_ref();
    let fit = q.lognormal.as_ref();
    html! {
        tr {
            td class="l" { (label) }
            td { (s.map(|s| s.n).unwrap_or(0)) }
            td { (num(s.map(|s| s.mean), digits)) }
            td { (num(s.and_then(|s| s.sd), digits)) }
            td { (num(s.and_then(|s| s.cov), 2)) }
            td { (num(s.map(|s| s.p50), digits)) }
            td { (num(s.map(|s| s.p95), digits)) }
            td { (num(s.map(|s| s.p99), digits)) }
            td { (num(fit.map(|f| f.mu), 3)) }
            td { (num(fit.map(|f| f.sigma), 3)) }
            td { (num(ln.and_then(|t| t.ppcc), 3)) }
            td { (num(ln.and_then(|t| t.anderson_darling.as_ref().map(|a| a.p_value)), 3)) }
        }
    }
}

fn table2(st: &PopulationStatistics, dir: DirChoice) -> Markup {
    html! {
        div class="scroll" {
            table {
                thead {
                    tr {
                        th class="l" { "Quantity" }
                        th { "n" }
                        th { "Mean" }
                        th { "SD" }
                        th { "CoV" }
                        th { "P50" }
                        th { "P95" }
                        th { "P99" }
                        th { "μ (ln)" }
                        th { "σ (ln)" }
                        th { "PPCC (ln)" }
                        th { "AD p (ln)" }
                    }
                }
                tbody {
                    (quantity_row("Max absolute inclination (mrad)", &st.inclination, 2))
                    @for s in &st.speeds {
                        (quantity_row(
                            &format!("Max |force| at {:.0} km/h (kN)", s.speed_kmh),
                            &dir.pick(&s.directions).force,
                            1,
                        ))
                    }
                }
            }
        }
        p class="muted" {
            "Paper (239 welds): inclination 3.75 mrad, SD 2.7, CoV 0.72; forces 9.6 / 15.0 / 28.4 \
             / 41.5 / 58.8 kN at 40 / 80 / 140 / 200 / 300 km/h. PPCC: correlation of the \
             lognormal probability plot; AD p: Anderson–Darling on ln x."
        }
    }
}

fn regression_table(st: &PopulationStatistics, dir: DirChoice) -> Markup {
    let pooled = dir.pick(&st.pooled_gamma);
    let from_slopes = pooled
        .from_speed_slopes
        .as_ref()
        .map(|g| format!("{:.3}", g.gamma))
        .unwrap_or_else(|| "–".into());
    html! {
        div class="scroll" {
            table {
                thead {
                    tr {
                        th { "Speed (km/h)" }
                        th { "n" }
                        th { "Slope through origin (kN/mrad)" }
                        th { "R² (origin)" }
                        th { "OLS intercept (kN)" }
                        th { "OLS slope (kN/mrad)" }
                        th { "R² (OLS)" }
                        th { "γ (kN per m/s·mrad)" }
                        th { "γ 95 % interval" }
                    }
                }
                tbody {
                    @for s in &st.speeds {
                        @let d = dir.pick(&s.directions);
                        @let o = d.through_origin.as_ref();
                        @let l = d.ols.as_ref();
                        @let g = d.gamma.as_ref();
                        tr {
                            td { (num(Some(s.speed_kmh), 0)) }
                            td { (d.n) }
                            td { (num(o.map(|o| o.slope), 3)) }
                            td { (num(o.and_then(|o| o.r_squared), 3)) }
                            td { (num(l.map(|l| l.intercept), 2)) }
                            td { (num(l.map(|l| l.slope), 3)) }
                            td { (num(l.and_then(|l| l.r_squared), 3)) }
                            td { (num(g.map(|g| g.gamma), 3)) }
                            td {
                                (g.and_then(|g| g.ci95)
                                    .map(|(a, b)| format!("{a:.3}–{b:.3}"))
                                    .unwrap_or_else(|| "–".into()))
                            }
                        }
                    }
                }
            }
        }
        p {
            (format!(
                "Pooled γ over {} speeds: {} (all points) · {from_slopes} (from the per-speed \
                 slopes). The paper finds γ ≈ 0.19 for 54E1 rail.",
                pooled.speeds,
                pooled_gamma_text(st, dir),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::statistics::SampleColumn;

    #[test]
    fn scatter_points_follow_the_samples() {
        // Weld 7 computed both ways, weld 9 forward only.
        let samples = PopulationSamples {
            measurement_rowids: vec![7, 9],
            inclinations_mrad: vec![2.0, 2.0],
            speeds: vec![SampleColumn {
                speed_kmh: 40.0,
                forward_kn: vec![5.0, 7.0],
                reverse_kn: vec![6.0, f32::NAN],
            }],
        };
        let ids: HashMap<i64, String> = [(7, "a".to_string()), (9, "b/c".to_string())]
            .into_iter()
            .collect();
        let l = WeldLinks {
            section_id: "s",
            weld_ids: &ids,
        };
        let (f, keys) = scatter_points(&samples, 40.0, DirChoice::Forward);
        assert_eq!(f, vec![(2.0, 5.0), (2.0, 7.0)]);
        assert_eq!(l.href(keys[1]), "/dashboard/sections/s/welds/b%2Fc");
        let (b, keys) = scatter_points(&samples, 40.0, DirChoice::Both);
        assert_eq!(b, vec![(2.0, 6.0)], "only welds computed both ways");
        assert_eq!(keys, vec![7]);
        assert_eq!(l.href(7), "/dashboard/sections/s/welds/a");
        let (r, _) = scatter_points(&samples, 40.0, DirChoice::Reverse);
        assert_eq!(r, vec![(2.0, 6.0)]);
        assert!(scatter_points(&samples, 80.0, DirChoice::Forward)
            .0
            .is_empty());
        // A weld without a name links to its section.
        assert_eq!(l.href(11), "/dashboard/sections/s");
    }

    #[test]
    fn scatters_are_thinned_before_welds_are_named() {
        let n = 3 * MAX_SCATTER_POINTS;
        let samples = PopulationSamples {
            measurement_rowids: (0..n as i64).collect(),
            inclinations_mrad: (0..n).map(|i| (i % 97) as f32).collect(),
            speeds: vec![SampleColumn {
                speed_kmh: 140.0,
                forward_kn: (0..n).map(|i| (i % 101) as f32).collect(),
                reverse_kn: vec![f32::NAN; n],
            }],
        };
        let sc = scatter(&samples, 140.0, DirChoice::Forward);
        assert_eq!(sc.n_all, n);
        assert!(sc.rowids.len() <= MAX_SCATTER_POINTS);
        assert_eq!(sc.rowids.len(), sc.points.len());
        assert_eq!(sc.xmax, 96.0);
    }

    #[test]
    fn large_scatters_are_thinned_keeping_the_worst() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, ((i * 7919) % 10_007) as f64))
            .collect();
        let k = thin_indices(&pts, 2000);
        assert!(k.len() <= 2000 && k.len() > 1500, "{}", k.len());
        assert!(k.windows(2).all(|w| w[0] < w[1]));
        let worst = (0..pts.len())
            .max_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1))
            .unwrap();
        assert!(k.contains(&worst));
        assert_eq!(thin_indices(&pts[..10], 2000).len(), 10);
    }
}
