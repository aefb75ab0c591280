//! The three dashboard pages: network overview, section, weld.

use super::html::{
    self, cards, figure, flags, num, page, pct, qi_cell, section_href, weld_href, NavItem, BASE,
};
use super::svg::{colour, escape, Chart, LegendPos, Mark, Series};
use super::{html_response, reader, PageError};
use crate::analysis::History;
use crate::api::{AppError, RequireRead};
use crate::app::AppState;
use crate::geometry::{smooth, Profile};
use crate::model::Direction;
use crate::stats::forecast::{forecast, Dispersion, ForecastInput, GammaSource, PAPER_GAMMA};
use crate::stats::{
    population_statistics, ByDirection, DirectionStats, ForceRecord, PopulationInput,
    PopulationStatistics, QuantityStats, RunDirection, StatsOptions,
};
use crate::store;
use crate::store::views::{self as queries, PopulationRow};
use crate::store::welds::{WeldQuery, WeldSort};
use axum::extract::{OriginalUri, Path, Query, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use std::fmt::Write as _;

/// Rows of the maintenance list per page.
const LIST_PAGE: i64 = 50;
/// Worst welds on the overview.
const WORST: i64 = 15;
/// Instants of a force history on the weld page.
const HISTORY_POINTS: usize = 1500;
/// Most points drawn in one scatter chart (the fits use every weld).
const MAX_SCATTER_POINTS: usize = 2000;

type Pairs = Result<Query<Vec<(String, String)>>, axum::extract::rejection::QueryRejection>;

fn param<'a>(q: &'a Pairs, key: &str) -> Option<&'a str> {
    q.as_ref()
        .ok()
        .and_then(|q| q.0.iter().rev().find(|(k, _)| k == key))
        .map(|(_, v)| v.as_str())
        .filter(|v| !v.is_empty())
}

fn bad_query(q: &Pairs) -> Result<(), PageError> {
    match q {
        Ok(_) => Ok(()),
        Err(e) => Err(PageError::BadRequest(format!("query string: {e}"))),
    }
}

/// Which running directions a chart shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DirChoice {
    Forward,
    Reverse,
    Both,
}

impl DirChoice {
    fn parse(s: Option<&str>) -> Result<Self, PageError> {
        match s {
            None | Some("forward") => Ok(Self::Forward),
            Some("reverse") => Ok(Self::Reverse),
            Some("both") => Ok(Self::Both),
            Some(o) => Err(PageError::BadRequest(format!(
                "direction '{o}' is not one of forward, reverse, both"
            ))),
        }
    }
    fn as_str(self) -> &'static str {
        match self {
            Self::Forward => "forward",
            Self::Reverse => "reverse",
            Self::Both => "both",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Self::Forward => "trains passing forward",
            Self::Reverse => "trains passing in reverse",
            Self::Both => "max over both directions",
        }
    }
    fn pick<T>(self, b: &ByDirection<T>) -> &T {
        match self {
            Self::Forward => &b.forward,
            Self::Reverse => &b.reverse,
            Self::Both => &b.both,
        }
    }
}

/// A population built from stored rows, with each weld's key kept for charts.
struct Population {
    input: PopulationInput,
    /// Measurement row id per weld index.
    keys: Vec<i64>,
    /// Rows (kept for scatter points).
    rows: Vec<PopulationRow>,
    /// Weld index per row.
    row_weld: Vec<usize>,
}

fn build_population(rows: Vec<PopulationRow>) -> Population {
    let mut inc = Vec::new();
    let mut keys: Vec<i64> = Vec::new();
    let mut records = Vec::with_capacity(rows.len());
    let mut row_weld = Vec::with_capacity(rows.len());
    for r in &rows {
        if keys.last() != Some(&r.mkey) {
            keys.push(r.mkey);
            inc.push(r.max_abs_inclination_mrad);
        }
        let idx = keys.len() - 1;
        row_weld.push(idx);
        records.push(ForceRecord {
            weld: idx,
            speed_kmh: r.speed_kmh,
            direction: if r.reverse {
                RunDirection::Reverse
            } else {
                RunDirection::Forward
            },
            max_abs_force_kn: r.max_abs_force_kn,
        });
    }
    Population {
        input: PopulationInput::from_records(inc, &records),
        keys,
        rows,
        row_weld,
    }
}

/// Population statistics on the bounded read pool (CPU work, a few ms to a few hundred).
async fn statistics(
    state: &AppState,
    input: PopulationInput,
) -> Result<PopulationStatistics, PageError> {
    state
        .compute
        .run_read(move |_| population_statistics(&input, StatsOptions::default()))
        .await
        .map_err(|e| PageError::Internal(format!("statistics task: {e}")))
}

fn nav(extra: &[(String, String)]) -> Vec<NavItem> {
    let mut v = vec![NavItem {
        href: BASE.into(),
        text: "Network".into(),
    }];
    for (h, t) in extra {
        v.push(NavItem {
            href: h.clone(),
            text: t.clone(),
        });
    }
    v
}

fn pooled_gamma_text(s: &PopulationStatistics, d: DirChoice) -> String {
    match d.pick(&s.pooled_gamma).all_points.as_ref() {
        Some(g) => match g.ci95 {
            Some((lo, hi)) => format!("{:.3} ({:.3}–{:.3})", g.gamma, lo, hi),
            None => format!("{:.3}", g.gamma),
        },
        None => "–".into(),
    }
}

fn progress_notice(p: &queries::Progress) -> String {
    if p.measurements > 0 && p.computed < p.measurements {
        format!(
            "<p class=\"notice\">Computing: {} of {} measurements have results ({:.0} %). \
             Figures cover the computed welds; reload for more.</p>",
            p.computed,
            p.measurements,
            100.0 * p.computed as f64 / p.measurements as f64
        )
    } else {
        String::new()
    }
}

// ---------------------------------------------------------------------------------------------
// Network overview

/// `GET /dashboard`: sections, worst welds and the Section 8 forecast for the network.
pub(crate) async fn overview(
    State(state): State<AppState>,
    uri: OriginalUri,
    headers: HeaderMap,
    auth: Result<RequireRead, AppError>,
) -> Result<Response, PageError> {
    let signed_in = reader(auth, &uri, &headers)?;
    let db = &state.db;
    let sections = queries::sections_overview(db).await?;
    let progress = queries::progress(db).await?;
    let worst = queries::worst_welds(db, None, WORST).await?;
    // One population per section (numbers only); the network is their union.
    let mut all_rows: Vec<PopulationRow> = Vec::new();
    let mut per_section_inputs = Vec::with_capacity(sections.len());
    for s in &sections {
        let rows = queries::population_rows(db, &s.section_id).await?;
        all_rows.extend_from_slice(&rows);
        per_section_inputs.push(build_population(rows).input);
    }
    let pop = build_population(all_rows);
    let n_welds_total: i64 = sections.iter().map(|s| s.welds).sum();

    let net_input = pop.input.clone();
    let (net, per_section) = state
        .compute
        .run_read(move |_| {
            let opt = StatsOptions::default();
            let net = population_statistics(&net_input, opt);
            let per: Vec<PopulationStatistics> = per_section_inputs
                .iter()
                .map(|i| population_statistics(i, opt))
                .collect();
            (net, per)
        })
        .await
        .map_err(|e| PageError::Internal(format!("statistics task: {e}")))?;

    let mut body = String::new();
    body.push_str("<h1>Weld network</h1><p class=\"lead\">Dynamic wheel–rail contact forces at rail welds, per track section, from the latest measurement of each weld.</p>");
    body.push_str(&progress_notice(&progress));
    let qi_over: i64 = sections.iter().map(|s| s.qi_over_1).sum();
    let loss: i64 = sections.iter().map(|s| s.contact_loss).sum();
    let computed: i64 = sections.iter().map(|s| s.computed).sum();
    let share = |k: i64| (computed > 0).then(|| k as f64 / computed as f64);
    let net_mean = net.inclination.summary.as_ref().map(|s| s.mean);
    body.push_str(&cards(&[
        ("Track sections", sections.len().to_string()),
        ("Welds", n_welds_total.to_string()),
        ("Measurements", progress.measurements.to_string()),
        ("Mean max inclination", format!("{} mrad", num(net_mean, 2))),
        (
            "Pooled γ (kN per m/s·mrad)",
            pooled_gamma_text(&net, DirChoice::Forward),
        ),
        ("QI > 1 at line speed", pct(share(qi_over))),
        ("Contact loss at line speed", pct(share(loss))),
    ]));

    // Sections table.
    body.push_str("<h2>Track sections</h2><div class=\"scroll\"><table><thead><tr>\
        <th class=\"l\">Section</th><th>Line speed (km/h)</th><th class=\"l\">Rail</th><th>Welds</th>\
        <th>Measurements</th><th>Computed</th><th>Mean max inclination (mrad)</th>\
        <th>Pooled γ (kN per m/s·mrad)</th><th>QI &gt; 1</th><th>Contact loss</th></tr></thead><tbody>");
    for (s, st) in sections.iter().zip(&per_section) {
        let sh = |k: i64| (s.computed > 0).then(|| k as f64 / s.computed as f64);
        let _ = write!(
            body,
            "<tr><td class=\"l\"><a href=\"{}\">{}</a><br><span class=\"muted\">{}</span></td><td>{}</td><td class=\"l\">{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&section_href(&s.section_id)),
            escape(&s.name),
            escape(&s.section_id),
            num(Some(s.line_speed_kmh), 0),
            escape(&s.rail),
            s.welds,
            s.measurements,
            s.computed,
            num(s.mean_inclination_mrad, 2),
            pooled_gamma_text(st, DirChoice::Forward),
            pct(sh(s.qi_over_1)),
            pct(sh(s.contact_loss)),
        );
    }
    if sections.is_empty() {
        body.push_str("<tr><td class=\"l muted\" colspan=\"10\">No sections yet: create one with POST /api/v1/sections.</td></tr>");
    }
    body.push_str("</tbody></table></div>");

    // Worst welds.
    body.push_str("<h2 id=\"worst\">Worst welds</h2><p class=\"lead\">Largest dynamic force at each section's line speed (either running direction), latest measurement.</p>");
    body.push_str(&worst_table(&worst, true));

    // Forecast (Section 8).
    body.push_str("<h2 id=\"forecast\">Forecast for the network (Section 8)</h2>");
    body.push_str(&forecast_block(&state, &net, &sections, n_welds_total));

    let _ = write!(
        body,
        "<h2>Exports</h2><p><a href=\"/api/v1/export/welds.csv\">All welds as CSV</a> · \
         <a href=\"/api/v1/export/welds.json\">as JSON</a> (one row per weld and speed).</p>"
    );
    let nav_items: Vec<(String, String)> = sections
        .iter()
        .map(|s| (section_href(&s.section_id), s.name.clone()))
        .collect();
    Ok(html_response(
        StatusCode::OK,
        page("Network", &nav(&nav_items), signed_in, &body),
    ))
}

fn worst_table(worst: &[queries::WorstWeld], with_section: bool) -> String {
    let mut out = String::from("<div class=\"scroll\"><table><thead><tr><th>#</th>");
    if with_section {
        out.push_str("<th class=\"l\">Section</th>");
    }
    out.push_str(
        "<th class=\"l\">Weld</th><th>Position (km)</th><th class=\"l\">Rail</th><th class=\"l\">Measured</th>\
         <th>Max inclination (mrad)</th><th>Line speed (km/h)</th><th>Max |F| (kN)</th><th>QI</th><th class=\"l\">Flags</th></tr></thead><tbody>",
    );
    for (i, w) in worst.iter().enumerate() {
        let _ = write!(out, "<tr><td>{}</td>", i + 1);
        if with_section {
            let _ = write!(
                out,
                "<td class=\"l\"><a href=\"{}\">{}</a></td>",
                escape(&section_href(&w.section_id)),
                escape(&w.section_id)
            );
        }
        let _ = write!(
            out,
            "<td class=\"l\"><a href=\"{}\">{}</a></td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td>\
             <td>{}</td><td>{}</td><td>{}</td>{}<td class=\"l\">{}</td></tr>",
            escape(&weld_href(&w.section_id, &w.weld_id)),
            escape(&w.weld_id),
            num(w.position_km, 3),
            escape(w.rail_side.as_deref().unwrap_or("–")),
            escape(w.measured_at.get(..10).unwrap_or(&w.measured_at)),
            num(Some(w.max_abs_inclination_mrad), 2),
            num(Some(w.line_speed_kmh), 0),
            num(Some(w.max_abs_force_kn), 1),
            qi_cell(Some(w.qi)),
            flags(w.contact_loss, w.outside_linear_range),
        );
    }
    if worst.is_empty() {
        out.push_str("<tr><td class=\"l muted\" colspan=\"11\">No computed welds yet.</td></tr>");
    }
    out.push_str("</tbody></table></div>");
    out
}

fn forecast_block(
    state: &AppState,
    net: &PopulationStatistics,
    sections: &[queries::SectionOverview],
    welds: i64,
) -> String {
    let Some(sum) = net.inclination.summary.as_ref() else {
        return "<p class=\"muted\">No computed welds yet: the forecast needs the mean and spread of the max inclination.</p>".into();
    };
    let mut speeds = state.config.speeds_kmh.clone();
    speeds.extend(sections.iter().map(|s| s.line_speed_kmh));
    speeds.retain(|v| v.is_finite() && (5.0..=500.0).contains(v));
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let (gamma, source) =
        match net.pooled_gamma_for_forecast(crate::stats::MIN_WELDS_FOR_NETWORK_GAMMA) {
            Some(g) => (g, GammaSource::NetworkPooledFit),
            None => (PAPER_GAMMA, GammaSource::PaperDefault),
        };
    let dispersion = match sum.sd {
        Some(sd) if sd > 0.0 => Dispersion::Sd(sd),
        _ => Dispersion::Table2Cov,
    };
    let input = ForecastInput {
        mean_inclination_mrad: sum.mean,
        dispersion,
        speeds_kmh: speeds,
        threshold_kn: crate::stats::STATIC_WHEEL_LOAD_KN,
        welds: u64::try_from(welds).ok().filter(|w| *w > 0),
        gamma,
        gamma_source: source,
        density_points: 121,
    };
    let f = match forecast(&input) {
        Ok(f) => f,
        Err(e) => {
            return format!(
                "<p class=\"muted\">No forecast: {}</p>",
                escape(&e.to_string())
            )
        }
    };
    let src = match f.gamma_source {
        GammaSource::NetworkPooledFit => "the network's own pooled fit",
        GammaSource::PaperDefault => "the paper's 0.19 (fewer than 30 computed welds)",
        GammaSource::Request => "the request",
    };
    let mut out = format!(
        "<p class=\"lead\">From only the mean ({:.2} mrad) and standard deviation ({} mrad) of the max inclination of \
         {} welds: F = γ·V·θ with γ = {:.3} kN per (m/s·mrad) from {}; the force is lognormal with the inclination's σ. \
         Threshold: the static wheel load {:.1} kN (contact loss).</p>",
        sum.mean,
        num(sum.sd, 2),
        sum.n,
        f.gamma_kn_per_mps_mrad,
        src,
        f.threshold_kn
    );
    out.push_str("<div class=\"scroll\"><table><thead><tr><th>Speed (km/h)</th><th>Mean F (kN)</th><th>SD (kN)</th>\
        <th>Median (kN)</th><th>P95 (kN)</th><th>P99 (kN)</th><th>P(F &gt; Q)</th><th>Expected welds above Q</th>\
        <th>Observed mean F (kN)</th></tr></thead><tbody>");
    let observed: Vec<(f64, f64)> = net
        .mean_force_vs_speed
        .forward
        .points
        .iter()
        .map(|p| (p.speed_kmh, p.mean_kn))
        .collect();
    for s in &f.speeds {
        let fit = &s.force.fit;
        let obs = observed
            .iter()
            .find(|(v, _)| (v - s.speed_kmh).abs() < 1e-9)
            .map(|o| o.1);
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            num(Some(s.speed_kmh), 0),
            num(Some(fit.mean()), 1),
            num(Some(fit.sd()), 1),
            num(Some(fit.median()), 1),
            num(fit.quantile(0.95), 1),
            num(fit.quantile(0.99), 1),
            format_prob(s.probability_above_threshold),
            num(s.expected_welds_above_threshold, 1),
            num(obs, 1),
        );
    }
    out.push_str("</tbody></table></div><div class=\"charts\">");
    // Fig. 18: mean force against speed, forecast and observed.
    let mean_line: Vec<(f64, f64)> = f
        .speeds
        .iter()
        .map(|s| (s.speed_kmh, s.force.fit.mean()))
        .collect();
    let p95_line: Vec<(f64, f64)> = f
        .speeds
        .iter()
        .filter_map(|s| s.force.fit.quantile(0.95).map(|q| (s.speed_kmh, q)))
        .collect();
    let chart = Chart::new(
        "Mean max dynamic force against speed (Fig. 18)",
        "train speed (km/h)",
        "max |dynamic force| (kN)",
    )
    .id("forecast-mean")
    .series(Series {
        name: "forecast mean".into(),
        colour: colour(0).into(),
        mark: Mark::Line,
        points: mean_line,
        links: vec![],
    })
    .series(Series {
        name: "forecast 95 % quantile".into(),
        colour: colour(0).into(),
        mark: Mark::Dashed,
        points: p95_line,
        links: vec![],
    })
    .series(Series {
        name: "observed mean (forward)".into(),
        colour: colour(1).into(),
        mark: Mark::Points(4.0),
        points: observed,
        links: vec![],
    })
    .hline(f.threshold_kn, "static wheel load Q")
    .x_range(0.0, 350.0);
    out.push_str(&figure(
        &chart.render(),
        "Lines: the forecast from the inclination's mean and spread; points: the computed welds.",
    ));
    // Fig. 17: the forecast densities.
    let mut dens = Chart::new(
        "Forecast densities of the max dynamic force (Fig. 17)",
        "max |dynamic force| (kN)",
        "probability density (1/kN)",
    )
    .id("forecast-densities")
    .legend(LegendPos::TopRight);
    for (i, s) in f.speeds.iter().enumerate() {
        if let Some(d) = &s.density {
            dens = dens.series(Series {
                name: format!("{:.0} km/h", s.speed_kmh),
                colour: colour(i).into(),
                mark: Mark::Line,
                points: d.x.iter().copied().zip(d.pdf.iter().copied()).collect(),
                links: vec![],
            });
        }
    }
    out.push_str(&figure(
        &dens.render(),
        "Lognormal densities of the forecast force per speed.",
    ));
    out.push_str("</div>");
    out
}

fn format_prob(p: f64) -> String {
    if p <= 0.0 {
        "0".into()
    } else if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{:.2} %", 100.0 * p)
    }
}

// ---------------------------------------------------------------------------------------------
// Section page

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
    let db = &state.db;
    let Some(sec) = store::sections::get(db, &section_id).await? else {
        return Err(PageError::NotFound(format!("no section '{section_id}'")));
    };
    let (n_meas, n_welds) = store::sections::counts(db, &section_id).await?;
    let pop = build_population(queries::population_rows(db, &section_id).await?);
    let weld_ids = queries::weld_keys(db, &section_id).await?;
    let links_to = WeldLinks {
        section_id: &section_id,
        weld_ids: &weld_ids,
    };
    let st = statistics(&state, pop.input.clone()).await?;
    let list = store::welds::list(
        db,
        &WeldQuery {
            section_id: section_id.clone(),
            speed_kmh: sec.line_speed_kmh,
            sort: (WeldSort::MaxAbsForce, true),
            qi_gt: None,
            force_gt_kn: None,
            contact_loss: None,
            limit: LIST_PAGE,
            offset: page_no * LIST_PAGE,
        },
    )
    .await?;

    let mut body = String::new();
    let _ = write!(
        body,
        "<h1>{}</h1><p class=\"lead\">Section <code>{}</code> · line speed {} km/h · rail {} · \
         support stiffness {:.0} MN/m² · wheel load {:.1} kN</p>",
        escape(&sec.name),
        escape(&sec.section_id),
        num(Some(sec.line_speed_kmh), 0),
        escape(&sec.rail),
        sec.track.support_stiffness_n_per_m2 / 1e6,
        sec.vehicle.wheel_load_n / 1e3
    );
    if st.welds < n_welds as usize {
        let _ = write!(
            body,
            "<p class=\"notice\">{} of {} welds have results; the figures cover those. Reload for more.</p>",
            st.welds, n_welds
        );
    }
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
    body.push_str(&cards(&[
        ("Welds", n_welds.to_string()),
        ("Measurements", n_meas.to_string()),
        (
            "Mean max inclination",
            format!("{} mrad", num(inc.map(|s| s.mean), 2)),
        ),
        ("CoV of max inclination", num(inc.and_then(|s| s.cov), 2)),
        ("Pooled γ (kN per m/s·mrad)", pooled_gamma_text(&st, dir)),
        (
            "Mean max |F| at line speed",
            format!("{} kN", num(line_mean, 1)),
        ),
    ]));

    // Direction selector (works without JS; the select also submits itself with JS).
    let _ = write!(
        body,
        "<form class=\"inline\" method=\"get\" action=\"{}\"><label>Running direction<select name=\"direction\" data-autosubmit>",
        escape(&section_href(&section_id))
    );
    for d in [DirChoice::Forward, DirChoice::Reverse, DirChoice::Both] {
        let _ = write!(
            body,
            "<option value=\"{}\"{}>{}</option>",
            d.as_str(),
            if d == dir { " selected" } else { "" },
            d.label()
        );
    }
    body.push_str(
        "</select></label><button class=\"primary\" type=\"submit\">Show</button></form>",
    );

    // Fig. 11: scatter per speed with both lines.
    body.push_str("<h2 id=\"scatter\">Force against inclination (Figs. 11, 13, 14)</h2><div class=\"charts\">");
    for s in &st.speeds {
        let ds = dir.pick(&s.directions);
        body.push_str(&scatter_chart(&pop, &links_to, s.speed_kmh, dir, ds));
    }
    if st.speeds.is_empty() {
        body.push_str("<p class=\"muted\">No computed results yet.</p>");
    }
    body.push_str("</div>");

    // Fig. 17 densities and Figs. 15–16 probability plots.
    body.push_str(
        "<h2 id=\"distributions\">Distributions (Figs. 15–17)</h2><div class=\"charts\">",
    );
    body.push_str(&inclination_density_chart(&pop, &st.inclination));
    body.push_str(&force_density_chart(&st, dir));
    body.push_str(&probability_chart(
        "Lognormal probability plot of the max inclination (Fig. 15b)",
        "ln(max inclination / 1 mrad)",
        "prob-inclination",
        &[("inclination".to_string(), &st.inclination)],
    ));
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
    body.push_str(&probability_chart(
        "Lognormal probability plot of the max dynamic force (Fig. 16b)",
        "ln(max |dynamic force| / 1 kN)",
        "prob-force",
        &force_sets,
    ));
    body.push_str("</div>");

    // Table 2 and the regressions.
    body.push_str("<h2 id=\"statistics\">Statistics (Table 2)</h2>");
    body.push_str(&table2(&st, dir));
    body.push_str("<h2 id=\"regression\">Regression of force on inclination</h2>");
    body.push_str(&regression_table(&st, dir));

    // Maintenance list.
    let _ = write!(
        body,
        "<h2 id=\"maintenance\">Maintenance list</h2><p class=\"lead\">Welds by largest dynamic force at the line speed ({} km/h, either direction), \
         latest measurement, worst first. Page {}.</p>",
        num(Some(sec.line_speed_kmh), 0),
        page_no + 1
    );
    body.push_str("<div class=\"scroll\"><table><thead><tr><th>#</th><th class=\"l\">Weld</th><th>Position (km)</th>\
        <th class=\"l\">Rail</th><th class=\"l\">Measured</th><th>Measurements</th><th>Max inclination 25 mm (mrad)</th>\
        <th>Max |F| (kN)</th><th>DAF</th><th>QI</th><th class=\"l\">Flags</th></tr></thead><tbody>");
    for (i, w) in list.iter().enumerate() {
        let _ = write!(
            body,
            "<tr><td>{}</td><td class=\"l\"><a href=\"{}\">{}</a></td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}<td class=\"l\">{}</td></tr>",
            page_no * LIST_PAGE + i as i64 + 1,
            escape(&weld_href(&section_id, &w.weld_id)),
            escape(&w.weld_id),
            num(w.position_km, 3),
            escape(w.rail_side.as_deref().unwrap_or("–")),
            escape(w.measured_at.get(..10).unwrap_or(&w.measured_at)),
            w.measurement_count,
            num(Some(w.max_abs_inclination_25mm_mrad), 2),
            num(w.max_abs_force_kn, 1),
            num(w.daf, 2),
            qi_cell(w.qi),
            if w.computed_at.is_none() {
                "<span class=\"muted\">queued</span>".to_string()
            } else {
                flags(w.contact_loss.unwrap_or(false), false)
            },
        );
    }
    if list.is_empty() {
        body.push_str("<tr><td class=\"l muted\" colspan=\"11\">No welds on this page.</td></tr>");
    }
    body.push_str("</tbody></table></div><p>");
    let base = section_href(&section_id);
    if page_no > 0 {
        let _ = write!(
            body,
            "<a href=\"{}?direction={}&amp;page={}\">← previous page</a> ",
            escape(&base),
            dir.as_str(),
            page_no - 1
        );
    }
    if list.len() as i64 == LIST_PAGE {
        let _ = write!(
            body,
            "<a href=\"{}?direction={}&amp;page={}\">next page →</a>",
            escape(&base),
            dir.as_str(),
            page_no + 1
        );
    }
    let enc = html::url_encode(&section_id);
    let _ = write!(
        body,
        "</p><p>Export this section: <a href=\"/api/v1/export/welds.csv?section_id={enc}\">CSV</a> · \
         <a href=\"/api/v1/export/welds.json?section_id={enc}\">JSON</a> · \
         <a href=\"/api/v1/sections/{enc}/statistics\">statistics (JSON)</a></p>"
    );
    let nav_items = vec![(section_href(&section_id), sec.name.clone())];
    Ok(html_response(
        StatusCode::OK,
        page(&sec.name, &nav(&nav_items), signed_in, &body),
    ))
}

/// Links from a section's charts to its weld pages, by measurement row id.
struct WeldLinks<'a> {
    section_id: &'a str,
    weld_ids: &'a std::collections::HashMap<i64, String>,
}

impl WeldLinks<'_> {
    fn href(&self, mkey: i64) -> String {
        match self.weld_ids.get(&mkey) {
            Some(w) => weld_href(self.section_id, w),
            None => section_href(self.section_id),
        }
    }
}

/// Points (θ, F) of one speed and direction choice, with links to the weld pages. "Both"
/// takes the larger force of welds computed in both directions, as the statistics do.
fn scatter_points(
    pop: &Population,
    links_to: &WeldLinks<'_>,
    speed: f64,
    dir: DirChoice,
) -> (Vec<(f64, f64)>, Vec<String>) {
    // Per weld: (θ, forward force, reverse force).
    type Entry = (f64, Option<f64>, Option<f64>);
    let mut per_weld: Vec<Option<Entry>> = vec![None; pop.keys.len()];
    for (r, &w) in pop.rows.iter().zip(&pop.row_weld) {
        if (r.speed_kmh - speed).abs() > 1e-9 {
            continue;
        }
        let e = per_weld[w].get_or_insert((r.max_abs_inclination_mrad, None, None));
        if r.reverse {
            e.2 = Some(r.max_abs_force_kn);
        } else {
            e.1 = Some(r.max_abs_force_kn);
        }
    }
    let mut pts = Vec::new();
    let mut links = Vec::new();
    for (i, e) in per_weld.iter().enumerate() {
        let Some((theta, f, r)) = e else { continue };
        let v = match dir {
            DirChoice::Forward => *f,
            DirChoice::Reverse => *r,
            DirChoice::Both => f.zip(*r).map(|(a, b)| a.max(b)),
        };
        if let Some(v) = v.filter(|v| v.is_finite()) {
            pts.push((*theta, v));
            links.push(links_to.href(pop.keys[i]));
        }
    }
    (pts, links)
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
    pop: &Population,
    links_to: &WeldLinks<'_>,
    speed: f64,
    dir: DirChoice,
    ds: &DirectionStats,
) -> String {
    let (all_pts, all_links) = scatter_points(pop, links_to, speed, dir);
    let n_all = all_pts.len();
    let kept = thin_indices(&all_pts, MAX_SCATTER_POINTS);
    let pts: Vec<(f64, f64)> = kept.iter().map(|&i| all_pts[i]).collect();
    let links: Vec<String> = kept.iter().map(|&i| all_links[i].clone()).collect();
    let xmax = all_pts.iter().map(|p| p.0).fold(0.0, f64::max);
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
    figure(&chart.render(), &caption)
}

fn inclination_density_chart(pop: &Population, q: &QuantityStats) -> String {
    let mut chart = Chart::new(
        "Max inclination: histogram and lognormal fit (Fig. 17)",
        "max absolute inclination (mrad)",
        "probability density (1/mrad)",
    )
    .id("density-inclination")
    .legend(LegendPos::TopRight);
    let vals: Vec<f64> = pop.input.inclinations_mrad.clone();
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
        &chart.render(),
        "Max absolute inclination of the 5-point-smoothed 5 mm signal, latest measurement per weld.",
    )
}

fn force_density_chart(st: &PopulationStatistics, dir: DirChoice) -> String {
    let mut chart = Chart::new(
        "Max dynamic force: lognormal densities per speed (Fig. 17)",
        "max |dynamic force| (kN)",
        "probability density (1/kN)",
    )
    .id("density-force")
    .legend(LegendPos::TopRight);
    for (i, s) in st.speeds.iter().enumerate() {
        if let Some(d) = dir.pick(&s.directions).force.density.as_ref() {
            chart = chart.series(Series {
                name: format!("{:.0} km/h", s.speed_kmh),
                colour: colour(i).into(),
                mark: Mark::Line,
                points: d.x.iter().copied().zip(d.pdf.iter().copied()).collect(),
                links: vec![],
            });
        }
    }
    figure(
        &chart.render(),
        &format!("Fitted lognormal densities, {}.", dir.label()),
    )
}

fn probability_chart(
    title: &str,
    y_label: &str,
    id: &str,
    sets: &[(String, &QuantityStats)],
) -> String {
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
        &chart.render(),
        "Points on a straight line mean a lognormal distribution; lines: the maximum-likelihood fit.",
    )
}

fn quantity_row(label: &str, q: &QuantityStats, digits: usize) -> String {
    let s = q.summary.as_ref();
    let ln = q.goodness_of_fit.lognormal.as_ref();
    let fit = q.lognormal.as_ref();
    format!(
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
         <td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        escape(label),
        s.map(|s| s.n.to_string()).unwrap_or_else(|| "0".into()),
        num(s.map(|s| s.mean), digits),
        num(s.and_then(|s| s.sd), digits),
        num(s.and_then(|s| s.cov), 2),
        num(s.map(|s| s.p50), digits),
        num(s.map(|s| s.p95), digits),
        num(s.map(|s| s.p99), digits),
        num(fit.map(|f| f.mu), 3),
        num(fit.map(|f| f.sigma), 3),
        num(ln.and_then(|t| t.ppcc), 3),
        num(ln.and_then(|t| t.anderson_darling.as_ref().map(|a| a.p_value)), 3),
    )
}

fn table2(st: &PopulationStatistics, dir: DirChoice) -> String {
    let mut out = String::from(
        "<div class=\"scroll\"><table><thead><tr><th class=\"l\">Quantity</th><th>n</th><th>Mean</th><th>SD</th><th>CoV</th>\
         <th>P50</th><th>P95</th><th>P99</th><th>μ (ln)</th><th>σ (ln)</th><th>PPCC (ln)</th><th>AD p (ln)</th></tr></thead><tbody>",
    );
    out.push_str(&quantity_row(
        "Max absolute inclination (mrad)",
        &st.inclination,
        2,
    ));
    for s in &st.speeds {
        out.push_str(&quantity_row(
            &format!("Max |force| at {:.0} km/h (kN)", s.speed_kmh),
            &dir.pick(&s.directions).force,
            1,
        ));
    }
    out.push_str("</tbody></table></div><p class=\"muted\">Paper (239 welds): inclination 3.75 mrad, SD 2.7, CoV 0.72; \
        forces 9.6 / 15.0 / 28.4 / 41.5 / 58.8 kN at 40 / 80 / 140 / 200 / 300 km/h. \
        PPCC: correlation of the lognormal probability plot; AD p: Anderson–Darling on ln x.</p>");
    out
}

fn regression_table(st: &PopulationStatistics, dir: DirChoice) -> String {
    let mut out = String::from(
        "<div class=\"scroll\"><table><thead><tr><th>Speed (km/h)</th><th>n</th><th>Slope through origin (kN/mrad)</th>\
         <th>R² (origin)</th><th>OLS intercept (kN)</th><th>OLS slope (kN/mrad)</th><th>R² (OLS)</th>\
         <th>γ (kN per m/s·mrad)</th><th>γ 95 % interval</th></tr></thead><tbody>",
    );
    for s in &st.speeds {
        let d = dir.pick(&s.directions);
        let o = d.through_origin.as_ref();
        let l = d.ols.as_ref();
        let g = d.gamma.as_ref();
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            num(Some(s.speed_kmh), 0),
            d.n,
            num(o.map(|o| o.slope), 3),
            num(o.and_then(|o| o.r_squared), 3),
            num(l.map(|l| l.intercept), 2),
            num(l.map(|l| l.slope), 3),
            num(l.and_then(|l| l.r_squared), 3),
            num(g.map(|g| g.gamma), 3),
            g.and_then(|g| g.ci95)
                .map(|(a, b)| format!("{a:.3}–{b:.3}"))
                .unwrap_or_else(|| "–".into()),
        );
    }
    let pooled = dir.pick(&st.pooled_gamma);
    let _ = write!(
        out,
        "</tbody></table></div><p>Pooled γ over {} speeds: {} (all points) · {} (from the per-speed slopes). The paper finds γ ≈ 0.19 for 54E1 rail.</p>",
        pooled.speeds,
        pooled_gamma_text(st, dir),
        pooled
            .from_speed_slopes
            .as_ref()
            .map(|g| format!("{:.3}", g.gamma))
            .unwrap_or_else(|| "–".into())
    );
    out
}

// ---------------------------------------------------------------------------------------------
// Weld page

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
    let chosen = match param(&q, "measurement_id") {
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
    let Some(input) = store::measurements::load_one_for_compute(db, &chosen.measurement_id).await?
    else {
        return Err(PageError::NotFound(format!(
            "no measurement '{}'",
            chosen.measurement_id
        )));
    };
    let results = store::results::for_measurement(db, &chosen.measurement_id).await?;
    let speeds = state.config.speeds_for(sec.line_speed_kmh);
    let speed = match param(&q, "speed_kmh") {
        None => sec.line_speed_kmh,
        Some(s) => s
            .parse::<f64>()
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
            })?,
    };
    let direction = match param(&q, "direction") {
        None | Some("forward") => Direction::Forward,
        Some("reverse") => Direction::Reverse,
        Some(o) => {
            return Err(PageError::BadRequest(format!(
                "direction '{o}' is not one of forward, reverse"
            )))
        }
    };

    // The history is computed on demand (a few ms): CPU work on the bounded read pool.
    let params = input.params;
    let z = input.heights_mm.clone();
    let (dx, x0) = (input.sample_interval_mm, input.x0_mm);
    let hist: Result<History, String> = state
        .compute
        .run_read(move |compute| {
            let mut profile = Profile::from_heights(dx, z).map_err(|e| e.to_string())?;
            profile.x0_mm = x0;
            let engine = compute.engine(&params).map_err(|e| e.to_string())?;
            engine
                .history(&profile, &compute.config, speed, direction, HISTORY_POINTS)
                .map_err(|e| e.to_string())
        })
        .await
        .map_err(|e| PageError::Internal(format!("history task: {e}")))?;
    let hist = hist
        .map_err(|e| PageError::Internal(format!("history of {}: {e}", chosen.measurement_id)))?;

    let mut body = String::new();
    let _ = write!(
        body,
        "<h1>Weld {}</h1><p class=\"lead\">Section <a href=\"{}\">{}</a> · position {} km · {} rail · \
         measured {} · measurement <code>{}</code></p>",
        escape(&weld_id),
        escape(&section_href(&section_id)),
        escape(&sec.name),
        num(meta.position_km, 3),
        escape(meta.rail_side.as_deref().unwrap_or("–")),
        escape(&meta.measured_at),
        escape(&meta.measurement_id),
    );
    if meta.computed_at.is_none() {
        body.push_str("<p class=\"notice\">The stored results of this measurement are still being computed; the charts below are computed on demand.</p>");
    }
    let fmax = hist
        .force_kn
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let fmin = hist.force_kn.iter().copied().fold(f64::INFINITY, f64::min);
    let line_qi = results
        .iter()
        .filter(|r| (r.speed_kmh - sec.line_speed_kmh).abs() < 1e-9)
        .map(|r| r.qi)
        .reduce(f64::max);
    body.push_str(&cards(&[
        (
            "Max inclination (5 mm)",
            format!("{} mrad", num(Some(meta.max_abs_inclination_mrad), 2)),
        ),
        (
            "Max inclination (25 mm)",
            format!("{} mrad", num(Some(meta.max_abs_inclination_25mm_mrad), 2)),
        ),
        ("QI at line speed", num(line_qi, 2)),
        (
            "Force range at this speed",
            format!("{} … {} kN", num(Some(fmin), 1), num(Some(fmax), 1)),
        ),
    ]));

    // Selection form.
    let _ = write!(
        body,
        "<form class=\"inline\" method=\"get\" action=\"{}\">",
        escape(&weld_href(&section_id, &weld_id))
    );
    if history_list.len() > 1 {
        body.push_str("<label>Measurement<select name=\"measurement_id\" data-autosubmit>");
        for m in &history_list {
            let _ = write!(
                body,
                "<option value=\"{}\"{}>{} ({})</option>",
                escape(&m.measurement_id),
                if m.measurement_id == chosen.measurement_id {
                    " selected"
                } else {
                    ""
                },
                escape(m.measured_at.get(..10).unwrap_or(&m.measured_at)),
                escape(&m.measurement_id)
            );
        }
        body.push_str("</select></label>");
    } else {
        let _ = write!(
            body,
            "<input type=\"hidden\" name=\"measurement_id\" value=\"{}\">",
            escape(&chosen.measurement_id)
        );
    }
    body.push_str("<label>Speed (km/h)<select name=\"speed_kmh\" data-autosubmit>");
    let mut speed_opts = speeds.clone();
    if !speed_opts.iter().any(|v| (v - speed).abs() < 1e-9) {
        speed_opts.push(speed);
        speed_opts.sort_by(f64::total_cmp);
    }
    for v in &speed_opts {
        let _ = write!(
            body,
            "<option value=\"{v}\"{}>{v:.0}{}</option>",
            if (v - speed).abs() < 1e-9 {
                " selected"
            } else {
                ""
            },
            if (v - sec.line_speed_kmh).abs() < 1e-9 {
                " (line speed)"
            } else {
                ""
            }
        );
    }
    body.push_str("</select></label><label>Direction<select name=\"direction\" data-autosubmit>");
    for d in [Direction::Forward, Direction::Reverse] {
        let _ = write!(
            body,
            "<option value=\"{0}\"{1}>{0}</option>",
            d.as_str(),
            if d == direction { " selected" } else { "" }
        );
    }
    body.push_str(
        "</select></label><button class=\"primary\" type=\"submit\">Show</button></form>",
    );

    body.push_str("<div class=\"charts\">");
    body.push_str(&geometry_chart(
        &input.heights_mm,
        dx,
        x0,
        state.compute.config.smoothing_points,
    ));
    body.push_str(&force_chart(&hist, sec.vehicle.wheel_load_n / 1e3));
    body.push_str(&displacement_chart(&hist));
    body.push_str("</div>");

    // Results per speed.
    body.push_str("<h2 id=\"results\">Results per speed</h2><div class=\"scroll\"><table><thead><tr><th>Speed (km/h)</th>\
        <th class=\"l\">Direction</th><th>Max F (kN)</th><th>Min F (kN)</th><th>Max |F| (kN)</th><th>Time of max (ms)</th>\
        <th>Position of max (mm)</th><th>DAF</th><th>QI</th><th class=\"l\">Flags</th><th class=\"l\"></th></tr></thead><tbody>");
    for r in &results {
        let href = format!(
            "{}?measurement_id={}&speed_kmh={}&direction={}",
            weld_href(&section_id, &weld_id),
            html::url_encode(&chosen.measurement_id),
            r.speed_kmh,
            r.direction.as_str()
        );
        let _ = write!(
            body,
            "<tr><td>{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}<td class=\"l\">{}</td>\
             <td class=\"l\"><a href=\"{}\">history</a></td></tr>",
            num(Some(r.speed_kmh), 0),
            r.direction.as_str(),
            num(Some(r.max_force_kn), 1),
            num(Some(r.min_force_kn), 1),
            num(Some(r.max_abs_force_kn), 1),
            num(Some(r.time_of_max_ms), 2),
            num(Some(r.position_of_max_mm), 0),
            num(Some(r.daf), 2),
            qi_cell(Some(r.qi)),
            flags(r.contact_loss, r.outside_linear_range),
            escape(&href),
        );
    }
    if results.is_empty() {
        body.push_str("<tr><td class=\"l muted\" colspan=\"11\">Not computed yet.</td></tr>");
    }
    body.push_str("</tbody></table></div>");

    // Re-measurements.
    body.push_str("<h2>Measurements of this weld</h2><div class=\"scroll\"><table><thead><tr><th class=\"l\">Measured</th>\
        <th class=\"l\">Measurement</th><th>Max inclination (mrad)</th><th>Max inclination 25 mm (mrad)</th><th>QI at line speed</th></tr></thead><tbody>");
    for m in history_list.iter().rev() {
        let href = format!(
            "{}?measurement_id={}",
            weld_href(&section_id, &weld_id),
            html::url_encode(&m.measurement_id)
        );
        let _ = write!(
            body,
            "<tr><td class=\"l\">{}</td><td class=\"l\"><a href=\"{}\">{}</a></td><td>{}</td><td>{}</td>{}</tr>",
            escape(&m.measured_at),
            escape(&href),
            escape(&m.measurement_id),
            num(Some(m.max_abs_inclination_mrad), 2),
            num(Some(m.max_abs_inclination_25mm_mrad), 2),
            qi_cell(m.line_speed_qi),
        );
    }
    body.push_str("</tbody></table></div>");
    let enc = html::url_encode(&chosen.measurement_id);
    let _ = write!(
        body,
        "<p>API: <a href=\"/api/v1/measurements/{enc}\">measurement (JSON)</a> · \
         <a href=\"/api/v1/measurements/{enc}/history?speed_kmh={speed}&amp;direction={}\">history (JSON)</a></p>",
        direction.as_str()
    );
    let nav_items = vec![
        (section_href(&section_id), sec.name.clone()),
        (weld_href(&section_id, &weld_id), format!("Weld {weld_id}")),
    ];
    Ok(html_response(
        StatusCode::OK,
        page(
            &format!("Weld {weld_id}"),
            &nav(&nav_items),
            signed_in,
            &body,
        ),
    ))
}

fn geometry_chart(z: &[f64], dx: f64, x0: f64, points: usize) -> String {
    let s = smooth(z, points);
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
        points: xs(z),
        links: vec![],
    })
    .series(Series {
        name: format!("{points}-point smoothed (model input)"),
        colour: colour(0).into(),
        mark: Mark::Line,
        points: xs(&s),
        links: vec![],
    });
    figure(
        &chart.render(),
        "Heights relative to the chord of the straightedge; the running average models the contact patch.",
    )
}

fn force_chart(h: &History, wheel_load_kn: f64) -> String {
    let pts: Vec<(f64, f64)> = h
        .t_ms
        .iter()
        .copied()
        .zip(h.force_kn.iter().copied())
        .collect();
    let fmin = h.force_kn.iter().copied().fold(f64::INFINITY, f64::min);
    let mut chart = Chart::new(
        &format!(
            "Dynamic contact force at {:.0} km/h, {}",
            h.speed_kmh,
            h.direction.as_str()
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
    let mut caption =
        "Dynamic component of the wheel–rail contact force (positive: more compression)."
            .to_string();
    // The contact-loss line only where the force comes near it, so small forces stay readable.
    if fmin < -0.5 * wheel_load_kn {
        chart = chart.hline(-wheel_load_kn, "−Q: contact loss below");
    } else {
        let _ = write!(
            caption,
            " Contact loss would need F below −Q = −{wheel_load_kn:.1} kN."
        );
    }
    figure(&chart.render(), &caption)
}

fn displacement_chart(h: &History) -> String {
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
        &chart.render(),
        "Where rail − wheel follows the excitation the response is quasi-static; where it departs, inertia contributes.",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(key: i64, speed: f64, dir: &str, f: f64) -> PopulationRow {
        PopulationRow {
            mkey: key,
            max_abs_inclination_mrad: 2.0,
            speed_kmh: speed,
            reverse: dir == "reverse",
            max_abs_force_kn: f,
        }
    }

    #[test]
    fn population_groups_rows_by_weld() {
        let pop = build_population(vec![
            row(7, 40.0, "forward", 5.0),
            row(7, 40.0, "reverse", 6.0),
            row(9, 40.0, "forward", 7.0),
        ]);
        assert_eq!(pop.keys, vec![7, 9]);
        assert_eq!(pop.input.inclinations_mrad.len(), 2);
        let ids: std::collections::HashMap<i64, String> =
            [(7, "a".to_string()), (9, "b/c".to_string())]
                .into_iter()
                .collect();
        let l = WeldLinks {
            section_id: "s",
            weld_ids: &ids,
        };
        let (f, links) = scatter_points(&pop, &l, 40.0, DirChoice::Forward);
        assert_eq!(f, vec![(2.0, 5.0), (2.0, 7.0)]);
        assert_eq!(links[1], "/dashboard/sections/s/welds/b%2Fc");
        let (b, links) = scatter_points(&pop, &l, 40.0, DirChoice::Both);
        assert_eq!(b, vec![(2.0, 6.0)], "only welds computed both ways");
        assert_eq!(links, vec!["/dashboard/sections/s/welds/a".to_string()]);
        let (r, _) = scatter_points(&pop, &l, 40.0, DirChoice::Reverse);
        assert_eq!(r, vec![(2.0, 6.0)]);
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

    #[test]
    fn probabilities_format() {
        assert_eq!(format_prob(0.0), "0");
        assert_eq!(format_prob(0.0123), "1.23 %");
        assert_eq!(format_prob(2e-6), "2.0e-6");
    }
}
