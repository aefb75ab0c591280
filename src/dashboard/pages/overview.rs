//! The network overview (`/dashboard`): sections, worst welds and the Section 8 forecast.

use super::{nav, pooled_gamma_text, stale_notice, statistics_of, DirChoice};
use crate::app::statistics::StatisticsAnswer;
use crate::app::statistics::{ForecastAnswer, ForecastRequest, ForecastScope};
use crate::app::AppError;
use crate::app::AppState;
use crate::dashboard::layout::{
    cards, contact_cell, figure, flags, level_badge, num, page, pct, qi_cell, section_href,
    url_encode, weld_href,
};
use crate::dashboard::svg::{colour, Chart, LegendPos, Mark, Series};
use crate::dashboard::{html_response, reader, PageError};
use crate::http::RequireRead;
use crate::stats::forecast::{Dispersion, Forecast, GammaSource};
use crate::stats::{Level, LevelCounts};
use crate::stats::{PopulationStatistics, DEFAULT_BOOTSTRAP_RESAMPLES, DEFAULT_BOOTSTRAP_SEED};
use crate::store::views::{self as queries, Progress, SectionOverview, WorstWeld};
use axum::extract::{OriginalUri, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use maud::{html, Markup};
use std::sync::Arc;

/// Worst welds on the overview.
const WORST: i64 = 15;

/// Everything the overview shows.
struct OverviewData {
    /// Signed in with a token (the sign-out button).
    signed_in: bool,
    sections: Vec<SectionOverview>,
    progress: Progress,
    /// Measurements whose results were computed by an older model (being recomputed).
    stale: i64,
    worst: Vec<WorstWeld>,
    /// Statistics of the whole network.
    net: Arc<StatisticsAnswer>,
    /// Statistics per section, in the order of `sections`.
    per_section: Vec<Arc<StatisticsAnswer>>,
    /// Welds per intervention level per section, in the order of `sections`.
    levels: Vec<LevelCounts>,
    /// Welds of the network.
    n_welds_total: i64,
    forecast: ForecastView,
}

/// The Section 8 forecast of the network, or why there is none.
enum ForecastView {
    /// No computed welds: no mean and spread to forecast from.
    NoWelds,
    /// The forecast rejected its input.
    Failed(String),
    /// The forecast (the API's answer to the same request) and the inclination summary it
    /// came from.
    Ready {
        mean: f64,
        sd: Option<f64>,
        n: usize,
        answer: Box<ForecastAnswer>,
    },
}

/// `GET /dashboard`: sections, worst welds and the Section 8 forecast for the network.
pub(crate) async fn overview(
    State(state): State<AppState>,
    uri: OriginalUri,
    headers: HeaderMap,
    auth: Result<RequireRead, AppError>,
) -> Result<Response, PageError> {
    let signed_in = reader(auth, &uri, &headers)?;
    let data = load(&state, signed_in).await?;
    Ok(html_response(StatusCode::OK, render(&data)))
}

/// Fetches what the overview shows (the data side; no HTML here).
async fn load(state: &AppState, signed_in: bool) -> Result<OverviewData, PageError> {
    let db = &state.db;
    let sections = queries::sections_overview(db).await?;
    let progress = queries::progress(db).await?;
    let stale = crate::app::staleness::stale_measurements(state, None).await?;
    let worst = queries::worst_welds(db, None, WORST).await?;
    // The network's and each section's statistics: cached, shared with the API.
    let net = statistics_of(state, None).await?;
    let mut per_section = Vec::with_capacity(sections.len());
    let mut levels = Vec::with_capacity(sections.len());
    for s in &sections {
        per_section.push(statistics_of(state, Some(&s.section_id)).await?);
        // A section deleted since the overview was read counts no welds.
        levels.push(
            match crate::store::sections::get(db, &s.section_id).await? {
                Some(sec) => crate::app::maintenance::level_counts(state, &sec).await?,
                None => LevelCounts::default(),
            },
        );
    }
    let n_welds_total: i64 = sections.iter().map(|s| s.welds).sum();
    let forecast = forecast_view(state, &net, &sections, n_welds_total).await?;
    Ok(OverviewData {
        signed_in,
        sections,
        progress,
        stale,
        worst,
        net,
        per_section,
        levels,
        n_welds_total,
        forecast,
    })
}

/// The network's forecast at the configured speeds and every section's line speed, from the
/// network's inclination mean and sd, through the forecast use case the API answers
/// `GET /api/v1/forecast` with (the network's own pooled γ when it has enough welds; the
/// default bootstrap), so the page shows the API's numbers.
async fn forecast_view(
    state: &AppState,
    net: &StatisticsAnswer,
    sections: &[SectionOverview],
    welds: i64,
) -> Result<ForecastView, PageError> {
    let Some(sum) = net.response.statistics.inclination.summary.as_ref() else {
        return Ok(ForecastView::NoWelds);
    };
    let mut speeds = state.config.speeds_kmh.clone();
    speeds.extend(sections.iter().map(|s| s.line_speed_kmh));
    speeds.retain(|v| v.is_finite() && (5.0..=500.0).contains(v));
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let dispersion = match sum.sd {
        Some(sd) if sd > 0.0 => Dispersion::Sd(sd),
        _ => Dispersion::Table2Cov,
    };
    let req = ForecastRequest {
        mean_inclination_mrad: sum.mean,
        dispersion,
        speeds_kmh: speeds,
        threshold_kn: crate::stats::STATIC_WHEEL_LOAD_KN,
        welds: u64::try_from(welds).ok().filter(|w| *w > 0),
        gamma: None,
        scope: ForecastScope::Network,
        bootstrap_resamples: DEFAULT_BOOTSTRAP_RESAMPLES,
        seed: DEFAULT_BOOTSTRAP_SEED,
    };
    Ok(match crate::app::statistics::forecast(state, req).await {
        Ok(answer) => ForecastView::Ready {
            mean: sum.mean,
            sd: sum.sd,
            n: sum.n,
            answer: Box::new(answer),
        },
        Err(AppError::Unprocessable(detail, _)) => ForecastView::Failed(detail),
        Err(e) => return Err(e.into()),
    })
}

/// Renders the overview from its data (no I/O here).
fn render(d: &OverviewData) -> Markup {
    let qi_over: i64 = d.sections.iter().map(|s| s.qi_over_1).sum();
    let loss: i64 = d.sections.iter().map(|s| s.contact_loss).sum();
    let warned: i64 = d.sections.iter().map(|s| s.welds_with_warnings).sum();
    let computed: i64 = d.sections.iter().map(|s| s.computed).sum();
    let share = |k: i64| (computed > 0).then(|| k as f64 / computed as f64);
    let net = &d.net.response.statistics;
    let net_mean = net.inclination.summary.as_ref().map(|s| s.mean);
    let body = html! {
        h1 { "Weld network" }
        p class="lead" {
            "Dynamic wheel–rail contact forces at rail welds, per track section, from the latest \
             measurement of each weld."
        }
        (progress_notice(&d.progress))
        (stale_notice(d.stale))
        (cards(&[
            ("Track sections", d.sections.len().to_string()),
            ("Welds", d.n_welds_total.to_string()),
            ("Measurements", d.progress.measurements.to_string()),
            ("Mean max inclination", format!("{} mrad", num(net_mean, 2))),
            (
                "Pooled γ (kN per m/s·mrad)",
                pooled_gamma_text(net, DirChoice::Forward),
            ),
            ("QI > 1 at line speed", pct(share(qi_over))),
            ("Contact loss at line speed", pct(share(loss))),
            (
                "Welds needing nonlinear contact",
                nonlinear_text(d.net.response.nonlinear_welds, d.net.response.nonlinear_welds_any_speed),
            ),
            ("Welds with data-quality warnings", warned.to_string()),
            (
                "Welds at intervention / immediate",
                format!(
                    "{} / {}",
                    d.levels.iter().map(|c| c.intervention).sum::<i64>(),
                    d.levels.iter().map(|c| c.immediate).sum::<i64>()
                ),
            ),
        ]))
        h2 { "Track sections" }
        (sections_table(&d.sections, &d.per_section, &d.levels))
        h2 id="worst" { "Worst welds" }
        p class="lead" {
            "Largest dynamic force at each section's line speed (either running direction), \
             latest measurement. Contact: the law that made the force — Hertz where the linear \
             spring (Eq. 36) is not valid and the wheel may leave the rail."
        }
        (worst_table(&d.worst, true))
        h2 id="forecast" { "Forecast for the network (Section 8)" }
        (forecast_block(&d.forecast, net))
        h2 { "Exports" }
        p {
            a href="/api/v1/export/welds.csv" { "All welds as CSV" } " · "
            a href="/api/v1/export/welds.json" { "as JSON" } " (one row per weld and speed)."
        }
    };
    let nav_items: Vec<(String, String)> = d
        .sections
        .iter()
        .map(|s| (section_href(&s.section_id), s.name.clone()))
        .collect();
    page("Network", &nav(&nav_items), d.signed_in, body)
}

/// A notice while results are still being computed.
fn progress_notice(p: &Progress) -> Markup {
    html! {
        @if p.measurements > 0 && p.computed < p.measurements {
            p class="notice" {
                (format!(
                    "Computing: {} of {} measurements have results ({:.0} %). ",
                    p.computed,
                    p.measurements,
                    100.0 * p.computed as f64 / p.measurements as f64
                ))
                "Figures cover the computed welds; reload for more."
            }
        }
    }
}

fn sections_table(
    sections: &[SectionOverview],
    stats: &[Arc<StatisticsAnswer>],
    levels: &[LevelCounts],
) -> Markup {
    html! {
        div class="scroll" {
            table {
                thead {
                    tr {
                        th class="l" { "Section" }
                        th { "Line speed (km/h)" }
                        th class="l" { "Rail" }
                        th { "Welds" }
                        th { "Measurements" }
                        th { "Computed" }
                        th { "Mean max inclination (mrad)" }
                        th { "Pooled γ (kN per m/s·mrad)" }
                        @for l in Level::ALL.iter().rev() {
                            th { (level_badge(Some(*l))) }
                        }
                        th { "QI > 1" }
                        th { "Contact loss" }
                        th { "Nonlinear contact" }
                        th { "Welds with warnings" }
                    }
                }
                tbody {
                    @for ((s, st), lc) in sections.iter().zip(stats).zip(levels) {
                        @let sh = |k: i64| (s.computed > 0).then(|| k as f64 / s.computed as f64);
                        tr {
                            td class="l" {
                                a href=(section_href(&s.section_id)) { (s.name) }
                                br;
                                span class="muted" { (s.section_id) }
                            }
                            td { (num(Some(s.line_speed_kmh), 0)) }
                            td class="l" { (s.rail) }
                            td { (s.welds) }
                            td { (s.measurements) }
                            td { (s.computed) }
                            td { (num(s.mean_inclination_mrad, 2)) }
                            td { (pooled_gamma_text(&st.response.statistics, DirChoice::Forward)) }
                            @for l in Level::ALL.iter().rev() {
                                td {
                                    a href={
                                        (section_href(&s.section_id)) "?level=" (url_encode(l.as_str()))
                                        "#maintenance"
                                    } title={ "welds of " (s.name) " at " (l.as_str()) } {
                                        (lc.get(*l))
                                    }
                                }
                            }
                            td { (pct(sh(s.qi_over_1))) }
                            td { (pct(sh(s.contact_loss))) }
                            td { (st.response.nonlinear_welds) }
                            @if s.welds_with_warnings > 0 {
                                td class="bad" {
                                    a href={
                                        (section_href(&s.section_id)) "?warnings=true#maintenance"
                                    } { (s.welds_with_warnings) }
                                }
                            } @else {
                                td { "0" }
                            }
                        }
                    }
                    @if sections.is_empty() {
                        tr {
                            td class="l muted" colspan="16" {
                                "No sections yet: create one with POST /api/v1/sections."
                            }
                        }
                    }
                }
            }
        }
    }
}

fn worst_table(worst: &[WorstWeld], with_section: bool) -> Markup {
    html! {
        div class="scroll" {
            table {
                thead {
                    tr {
                        th { "#" }
                        @if with_section {
                            th class="l" { "Section" }
                        }
                        th class="l" { "Weld" }
                        th { "Position (km)" }
                        th class="l" { "Rail" }
                        th class="l" { "Measured" }
                        th { "Max inclination (mrad)" }
                        th { "Line speed (km/h)" }
                        th { "Max |F| (kN)" }
                        th class="l" { "Contact" }
                        th { "QI" }
                        th class="l" { "Flags" }
                    }
                }
                tbody {
                    @for (i, w) in worst.iter().enumerate() {
                        tr {
                            td { (i + 1) }
                            @if with_section {
                                td class="l" {
                                    a href=(section_href(&w.section_id)) { (w.section_id) }
                                }
                            }
                            td class="l" {
                                a href=(weld_href(&w.section_id, &w.weld_id)) { (w.weld_id) }
                            }
                            td { (num(w.position_km, 3)) }
                            td class="l" { (w.rail_side.as_deref().unwrap_or("–")) }
                            td class="l" { (w.measured_at.get(..10).unwrap_or(&w.measured_at)) }
                            td { (num(Some(w.max_abs_inclination_mrad), 2)) }
                            td { (num(Some(w.line_speed_kmh), 0)) }
                            td { (num(Some(w.max_abs_force_kn), 1)) }
                            (contact_cell(Some(w.contact_model)))
                            (qi_cell(Some(w.qi)))
                            td class="l" {
                                (flags(
                                    w.contact_loss,
                                    w.outside_linear_range,
                                    w.contact_model,
                                    Some(w.contact_loss_ms),
                                ))
                            }
                        }
                    }
                    @if worst.is_empty() {
                        tr { td class="l muted" colspan="12" { "No computed welds yet." } }
                    }
                }
            }
        }
    }
}

/// γ with its interval, `0.163 (0.160–0.167)`.
fn gamma_with_interval(g: Option<f64>, lo: Option<f64>, hi: Option<f64>) -> String {
    match (g, lo, hi) {
        (Some(g), Some(lo), Some(hi)) => format!("{g:.3} ({lo:.3}–{hi:.3})"),
        (Some(g), _, _) => format!("{g:.3}"),
        _ => "–".into(),
    }
}

fn forecast_block(view: &ForecastView, net: &PopulationStatistics) -> Markup {
    let (mean, sd, n, a) = match view {
        ForecastView::NoWelds => {
            return html! {
                p class="muted" {
                    "No computed welds yet: the forecast needs the mean and spread of the max \
                     inclination."
                }
            }
        }
        ForecastView::Failed(e) => return html! { p class="muted" { "No forecast: " (e) } },
        ForecastView::Ready {
            mean,
            sd,
            n,
            answer,
        } => (*mean, *sd, *n, answer.as_ref()),
    };
    let f = &a.forecast;
    let src = match f.gamma_source {
        GammaSource::NetworkPooledFit => "the network's own pooled fit",
        GammaSource::PopulationPooledFit => "the population's own pooled fit",
        GammaSource::PaperDefault => "the paper's 0.19 (fewer than 30 computed welds)",
        GammaSource::Request => "the request",
    };
    let observed: Vec<(f64, f64)> = net
        .mean_force_vs_speed
        .forward
        .points
        .iter()
        .map(|p| (p.speed_kmh, p.mean_kn))
        .collect();
    let boot = f.gamma_bootstrap.as_ref();
    let scatter = f.speeds.iter().any(|s| s.force_with_scatter.is_some());
    let boot_label = match boot {
        Some(b) => format!(
            "bootstrap 95 % interval over welds, {} resamples, seed {}",
            b.resamples, b.seed
        ),
        None => "bootstrap 95 % interval over welds: none".into(),
    };
    html! {
        p class="lead" {
            (format!(
                "From only the mean ({mean:.2} mrad) and standard deviation ({} mrad) of the max \
                 inclination of {n} welds, with γ = {:.3} kN per (m/s·mrad) from {src}. \
                 Threshold: the static wheel load Q = {:.1} kN (contact loss).",
                num(sd, 2),
                f.gamma_kn_per_mps_mrad,
                f.threshold_kn
            ))
        }
        p id="forecast-methods" {
            "Which is which: "
            strong { "paper Section 8 algebra" }
            " — F = γ·V·θ exactly, so the force is lognormal with the inclination's σ; it \
             leaves out how welds of one inclination scatter about the line and understates the \
             spread. "
            strong { "With the welds' scatter about the regression" }
            @if scatter {
                (format!(
                    " — the mean and spread of the log residuals of this network's {} computed \
                     welds about its pooled line added at each speed (what the table shows \
                     first). ",
                    a.population.welds_with_results
                ))
            } @else {
                " — not available: the network needs at least 30 computed welds. "
            }
            strong { (boot_label) }
            " — of P(F > Q) with scatter, and of γ."
        }
        div class="scroll" {
            table id="forecast-table" {
                thead {
                    tr {
                        th {}
                        th colspan="6" { "With the welds' scatter about the regression" }
                        th colspan="2" { "Paper Section 8 algebra" }
                        th {}
                    }
                    tr {
                        th { "Speed (km/h)" }
                        th { "Mean F (kN)" }
                        th { "SD (kN)" }
                        th { "P95 (kN)" }
                        th { "P(F > Q)" }
                        th title=(boot_label) { "P(F > Q), 95 % (bootstrap)" }
                        th { "Welds above Q" }
                        th { "Mean F (kN)" }
                        th { "SD (kN)" }
                        th { "Observed mean F (kN)" }
                    }
                }
                tbody {
                    @for s in &f.speeds {
                        @let fit = &s.force.fit;
                        @let w = s.force_with_scatter.as_ref();
                        @let wf = w.map(|w| &w.force.fit);
                        @let ci = s.bootstrap.as_ref().map(|b| {
                            (b.probability_above_threshold_ci95_low, b.probability_above_threshold_ci95_high)
                        });
                        @let obs = observed
                            .iter()
                            .find(|(v, _)| (v - s.speed_kmh).abs() < 1e-9)
                            .map(|o| o.1);
                        tr data-speed=(num(Some(s.speed_kmh), 0)) {
                            td { (num(Some(s.speed_kmh), 0)) }
                            td { (num(wf.map(|f| f.mean()), 1)) }
                            td { (num(wf.map(|f| f.sd()), 1)) }
                            td { (num(wf.and_then(|f| f.quantile(0.95)), 1)) }
                            td { (w.map_or("–".into(), |w| format_prob(w.probability_above_threshold))) }
                            td {
                                (match ci {
                                    Some((lo, hi)) => format!("{}–{}", format_prob(lo), format_prob(hi)),
                                    None => "–".into(),
                                })
                            }
                            td { (num(w.and_then(|w| w.expected_welds_above_threshold), 1)) }
                            td { (num(Some(fit.mean()), 1)) }
                            td { (num(Some(fit.sd()), 1)) }
                            td { (num(obs, 1)) }
                        }
                    }
                }
            }
        }
        @if let Some(b) = boot {
            p id="forecast-gamma" {
                (format!(
                    "γ of the network: {} kN per (m/s·mrad), {}.",
                    gamma_with_interval(
                        Some(b.gamma_kn_per_mps_mrad),
                        b.gamma_ci95_low_kn_per_mps_mrad,
                        b.gamma_ci95_high_kn_per_mps_mrad
                    ),
                    boot_label
                ))
            }
        }
        @if !a.gamma_by_rail_profile.is_empty() {
            p id="gamma-by-rail" {
                "γ per rail profile (kN per m/s·mrad, " (boot_label) "): "
                @for (i, g) in a.gamma_by_rail_profile.iter().enumerate() {
                    @if i > 0 { " · " }
                    span data-rail=(g.rail_profile) {
                        (format!(
                            "{} {} ({} welds)",
                            g.rail_profile,
                            gamma_with_interval(
                                g.gamma_kn_per_mps_mrad,
                                g.gamma_ci95_low_kn_per_mps_mrad,
                                g.gamma_ci95_high_kn_per_mps_mrad
                            ),
                            g.welds_with_results
                        ))
                    }
                }
                "."
            }
        }
        div class="charts" {
            (forecast_mean_chart(f, observed))
            (forecast_density_chart(f))
        }
    }
}

/// Fig. 18: mean force against speed, forecast and observed.
fn forecast_mean_chart(f: &Forecast, observed: Vec<(f64, f64)>) -> Markup {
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
    let scatter_mean: Vec<(f64, f64)> = f
        .speeds
        .iter()
        .filter_map(|s| Some((s.speed_kmh, s.force_with_scatter.as_ref()?.force.fit.mean())))
        .collect();
    let scatter_p95: Vec<(f64, f64)> = f
        .speeds
        .iter()
        .filter_map(|s| {
            let q = s.force_with_scatter.as_ref()?.force.fit.quantile(0.95)?;
            Some((s.speed_kmh, q))
        })
        .collect();
    let chart = Chart::new(
        "Mean max dynamic force against speed (Fig. 18)",
        "train speed (km/h)",
        "max |dynamic force| (kN)",
    )
    .id("forecast-mean")
    .series(Series {
        name: "paper algebra mean".into(),
        colour: colour(0).into(),
        mark: Mark::Line,
        points: mean_line,
        links: vec![],
    })
    .series(Series {
        name: "paper algebra 95 % quantile".into(),
        colour: colour(0).into(),
        mark: Mark::Dashed,
        points: p95_line,
        links: vec![],
    })
    .series(Series {
        name: "with scatter mean".into(),
        colour: colour(2).into(),
        mark: Mark::Line,
        points: scatter_mean,
        links: vec![],
    })
    .series(Series {
        name: "with scatter 95 % quantile".into(),
        colour: colour(2).into(),
        mark: Mark::Dashed,
        points: scatter_p95,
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
    figure(
        chart.render(),
        "Lines: the forecast from the inclination's mean and spread, by the paper's Section 8 \
         algebra and with the welds' scatter about the regression; points: the computed welds.",
    )
}

/// Fig. 17: the forecast densities.
fn forecast_density_chart(f: &Forecast) -> Markup {
    let mut dens = Chart::new(
        "Forecast densities of the max dynamic force (Fig. 17)",
        "max |dynamic force| (kN)",
        "probability density (1/kN)",
    )
    .id("forecast-densities")
    .legend(LegendPos::TopRight);
    for (i, s) in f.speeds.iter().enumerate() {
        if let Some(d) = &s.density {
            dens = dens.series(Series::speed_density(i, s.speed_kmh, &d.x, &d.pdf));
        }
    }
    figure(
        dens.render(),
        "Lognormal densities of the forecast force per speed (paper Section 8 algebra).",
    )
}

/// The count of welds that needed the nonlinear contact at the line speed, with the count at
/// any speed when it is larger.
pub(super) fn nonlinear_text(line_speed: usize, any_speed: usize) -> String {
    if any_speed > line_speed {
        format!("{line_speed} at line speed ({any_speed} at any speed)")
    } else {
        format!("{line_speed} at line speed")
    }
}

/// A probability to three significant digits (as a percentage from 0.01 %), so that a narrow
/// bootstrap interval of a large network still shows its two ends apart.
fn format_prob(p: f64) -> String {
    if p <= 0.0 {
        "0".into()
    } else if p < 1e-4 {
        format!("{p:.2e}")
    } else {
        let pc = 100.0 * p;
        let digits = (2 - pc.log10().floor() as i64).clamp(0, 4) as usize;
        format!("{pc:.digits$} %")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nonlinear_count_names_any_speed_only_when_it_differs() {
        assert_eq!(nonlinear_text(3, 3), "3 at line speed");
        assert_eq!(nonlinear_text(3, 7), "3 at line speed (7 at any speed)");
    }

    #[test]
    fn probabilities_format() {
        assert_eq!(format_prob(0.0), "0");
        assert_eq!(format_prob(0.0123), "1.23 %");
        assert_eq!(format_prob(0.000998), "0.0998 %");
        assert_eq!(format_prob(0.5444), "54.4 %");
        assert_eq!(format_prob(1.0), "100 %");
        assert_eq!(format_prob(2e-6), "2.00e-6");
    }

    #[test]
    fn tables_escape_names_and_link_welds() {
        let w = WorstWeld {
            section_id: "s<1>".into(),
            weld_id: "w/\"2\"".into(),
            measurement_id: "m".into(),
            measured_at: "2025-01-02T03:04:05Z".into(),
            position_km: Some(1.5),
            rail_side: None,
            line_speed_kmh: 140.0,
            max_abs_inclination_mrad: 2.0,
            max_abs_force_kn: 30.0,
            qi: 1.2,
            contact_loss: true,
            outside_linear_range: false,
            contact_model: crate::model::ContactModel::Hertz,
            contact_loss_ms: 1.25,
        };
        let t = worst_table(&[w], true).into_string();
        assert!(t.contains("flag hertz") && t.contains("for 1.25 ms"), "{t}");
        assert!(t.contains("s&lt;1&gt;") && t.contains("w/&quot;2&quot;"));
        assert!(t.contains("href=\"/dashboard/sections/s%3C1%3E/welds/w%2F%222%22\""));
        assert!(t.contains("<td class=\"bad\">1.20</td>") && t.contains("2025-01-02<"));
        assert!(worst_table(&[], true)
            .into_string()
            .contains("No computed welds yet."));
    }
}
