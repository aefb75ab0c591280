//! A section's track-model page (`/dashboard/sections/{id}/track-model`): its model
//! parameters (Table 1), the contact force per unit irregularity over frequency with the
//! support stiffness ±50 % (Fig. 3), and P1 and P2 of 2 mrad ramps of 25 and 400 mm against
//! speed (Figs. 5–6) as a chart and a table.

use super::{bad_query, nav, Pairs};
use crate::analysis::studies::RampRow;
use crate::app::studies::{
    self, TrackModel, RAMP_BASES_MM, RAMP_INCLINATION_MRAD, SPECTRUM_MAX_HZ,
};
use crate::app::AppError;
use crate::app::AppState;
use crate::dashboard::layout::{num, page, section_href};
use crate::dashboard::svg::{colour, Chart, LegendPos, Mark, Scale, Series};
use crate::dashboard::{html_response, reader, PageError};
use crate::http::RequireRead;
use axum::extract::{OriginalUri, Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use maud::{html, Markup};

/// Lowest frequency drawn (Hz): below the wheel's antiresonance √(k₁/m_w)/2π ≈ 7.5 Hz of
/// Table 1, above the quasi-static plateau.
const SPECTRUM_MIN_HZ: f64 = 5.0;

/// The link to a section's track-model page.
pub(crate) fn track_model_href(section_id: &str) -> String {
    format!("{}/track-model", section_href(section_id))
}

/// `GET /dashboard/sections/{section_id}/track-model`.
pub(crate) async fn track_model(
    State(state): State<AppState>,
    uri: OriginalUri,
    headers: HeaderMap,
    auth: Result<RequireRead, AppError>,
    Path(section_id): Path<String>,
    q: Pairs,
) -> Result<Response, PageError> {
    let signed_in = reader(auth, &uri, &headers)?;
    bad_query(&q)?;
    let model = studies::track_model(&state, &section_id).await?;
    Ok(html_response(
        StatusCode::OK,
        render(&model, &section_id, signed_in),
    ))
}

/// The rows of one basis, in speed order.
fn rows_of(m: &TrackModel, basis_mm: f64) -> Vec<&RampRow> {
    m.ramps
        .iter()
        .filter(|r| (r.basis_mm - basis_mm).abs() < 1e-9)
        .collect()
}

/// Renders the page (no I/O here).
fn render(m: &TrackModel, section_id: &str, signed_in: bool) -> Markup {
    let sec = &m.section;
    let back = section_href(section_id);
    let period_ms = m.resonance_hz.map(|f| 1e3 / f);
    let body = html! {
        h1 { "Track model · " (sec.name) }
        p class="lead" {
            "Section " code { (sec.section_id) } " · "
            a href=(back) id="section-link" { "back to the section page" }
            " · the model of the paper's Section 2 with this section's rail, support and \
             vehicle, studied as in its Section 7 (linear contact spring, Eq. 36)."
        }
        h2 id="parameters" { "Model parameters (Table 1)" }
        (parameter_table(m, period_ms))
        h2 id="spectrum" { "Contact force per unit irregularity (Fig. 3)" }
        div class="charts" {
            (spectrum_figure(m))
        }
        (peak_table(m))
        h2 id="ramps" { "P1 and P2 of a single ramp against speed (Figs. 5–6)" }
        (definitions(period_ms))
        div class="charts" {
            (ramp_chart(m))
        }
        (ramp_table(m))
        p { a href=(back) { "← back to the section page" } }
    };
    let nav_items = vec![
        (back.clone(), sec.name.clone()),
        (track_model_href(section_id), "Track model".to_string()),
    ];
    page(
        &format!("Track model · {}", sec.name),
        &nav(&nav_items),
        signed_in,
        body,
    )
}

/// Table 1 of this section, in the trade's units.
fn parameter_table(m: &TrackModel, period_ms: Option<f64>) -> Markup {
    let (t, v) = (&m.params.track, &m.params.vehicle);
    let two_layer = t.sleeper_mass_kg_per_m > 0.0;
    let kh_source = if v.hertz_stiffness_n_per_m.is_some() {
        "given"
    } else {
        "Eq. 36"
    };
    let pad = if two_layer { " (rail pad)" } else { "" };
    // (quantity, symbol, value, unit)
    let mut rows: Vec<(String, &str, String, &str)> = vec![
        ("Rail".into(), "", m.section.rail.clone(), ""),
        (
            "Rail bending stiffness".into(),
            "EI",
            num(Some(t.bending_stiffness_n_m2 / 1e6), 3),
            "MN·m²",
        ),
        (
            "Rail mass".into(),
            "ρA",
            num(Some(t.rail_mass_kg_per_m), 1),
            "kg/m",
        ),
        ("Support".into(), "", t.support_summary(), ""),
        (
            format!("Support stiffness{pad}"),
            "k_f",
            num(Some(t.support_stiffness_n_per_m2 / 1e6), 1),
            "MN/m²",
        ),
        (
            format!("Support damping{pad}"),
            "c_f",
            num(Some(t.support_damping_n_s_per_m2 / 1e3), 1),
            "kN·s/m²",
        ),
    ];
    if two_layer {
        rows.extend([
            (
                "Sleeper mass".into(),
                "m_s",
                num(Some(t.sleeper_mass_kg_per_m), 0),
                "kg/m",
            ),
            (
                "Ballast stiffness".into(),
                "k_b",
                num(Some(t.ballast_stiffness_n_per_m2 / 1e6), 1),
                "MN/m²",
            ),
            (
                "Ballast damping".into(),
                "c_b",
                num(Some(t.ballast_damping_n_s_per_m2 / 1e3), 1),
                "kN·s/m²",
            ),
        ]);
    }
    rows.extend([
        (
            "Static support stiffness".into(),
            "",
            num(Some(t.static_support_stiffness_n_per_m2() / 1e6), 1),
            "MN/m²",
        ),
        (
            "Static wheel load".into(),
            "Q",
            num(Some(v.wheel_load_n / 1e3), 1),
            "kN",
        ),
        (
            "Wheel mass".into(),
            "m_w",
            num(Some(v.wheel_mass_kg), 0),
            "kg",
        ),
        (
            "Primary suspension stiffness".into(),
            "k_1",
            num(Some(v.primary_stiffness_n_per_m / 1e6), 2),
            "MN/m",
        ),
        (
            "Wheel radius".into(),
            "R_wheel",
            num(Some(v.wheel_radius_m * 1e3), 0),
            "mm",
        ),
        (
            "Railhead radius".into(),
            "R_railhead",
            num(Some(v.railhead_radius_m * 1e3), 0),
            "mm",
        ),
        (
            format!("Linearised Hertz stiffness ({kh_source})"),
            "k_H",
            num(Some(m.hertz_stiffness_n_per_m / 1e6), 0),
            "MN/m",
        ),
        (
            "Wheel-on-track resonance (Fig. 3's low peak)".into(),
            "f₂",
            num(m.resonance_hz, 1),
            "Hz",
        ),
        ("Its period".into(), "T₂", num(period_ms, 2), "ms"),
        (
            "Line speed".into(),
            "",
            num(Some(m.section.line_speed_kmh), 0),
            "km/h",
        ),
    ]);
    html! {
        div class="scroll" {
            table id="model-params" {
                thead {
                    tr {
                        th class="l" { "Quantity" }
                        th class="l" { "Symbol" }
                        th { "Value" }
                        th class="l" { "Unit" }
                    }
                }
                tbody {
                    @for (q, sym, val, unit) in &rows {
                        tr {
                            td class="l" { (q) }
                            td class="l" { (sym) }
                            td data-symbol=(sym) { (val) }
                            td class="l" { (unit) }
                        }
                    }
                }
            }
        }
    }
}

/// The legend text of a spectrum curve.
fn curve_name(factor: f64) -> String {
    if (factor - 1.0).abs() < 1e-12 {
        "this section's support".into()
    } else {
        format!("support stiffness ×{factor}")
    }
}

/// Fig. 3: |F̃/z̃| (MN/m, the same number as kN/mm) against frequency on log–log axes, three
/// curves (the support stiffness ×1, ×1.5, ×0.5) with their peaks marked.
fn spectrum_figure(m: &TrackModel) -> Markup {
    let mut chart = Chart::new(
        "Contact force per unit irregularity (Fig. 3)",
        "frequency (Hz, log scale)",
        "|F/z| (MN/m = kN/mm, log scale)",
    )
    .id("spectrum-chart")
    .size(760.0, 420.0)
    .x_scale(Scale::Log)
    .y_scale(Scale::Log)
    .x_range(SPECTRUM_MIN_HZ, SPECTRUM_MAX_HZ)
    .legend(LegendPos::Below);
    for (i, c) in m.spectra.iter().enumerate() {
        let pts: Vec<(f64, f64)> = c
            .spectrum
            .frequencies_hz
            .iter()
            .zip(&c.spectrum.force_per_irregularity_n_per_m)
            .filter(|(f, _)| **f >= SPECTRUM_MIN_HZ)
            .map(|(f, v)| (*f, v * 1e-6))
            .collect();
        chart = chart.series(Series {
            name: curve_name(c.support_factor),
            colour: colour(i).into(),
            // The paper's Fig. 3: the reference solid, the variations dashed.
            mark: if i == 0 { Mark::Line } else { Mark::Dashed },
            points: pts,
            links: vec![],
        });
    }
    for (i, c) in m.spectra.iter().enumerate() {
        chart = chart.series(Series {
            name: String::new(),
            colour: colour(i).into(),
            mark: Mark::Points(3.5),
            points: c
                .spectrum
                .peaks_hz
                .iter()
                .zip(&c.peak_values_n_per_m)
                .map(|(f, v)| (*f, v * 1e-6))
                .collect(),
            links: vec![],
        });
    }
    html! {
        figure {
            (chart.render())
            figcaption {
                "|F̃/z̃| of Eq. 20 on s = iω, every 1 Hz up to 3000 Hz; both axes logarithmic so \
                 that the sharp wheel-on-track peak and the broad high-frequency maximum show \
                 together. Dots mark the local maxima (listed below). The variations scale every \
                 support stiffness (pad and ballast on a two-layer support), damping unchanged."
            }
        }
    }
}

/// The peaks of each spectrum, lowest first.
fn peak_table(m: &TrackModel) -> Markup {
    html! {
        div class="scroll" {
            table id="spectrum-peaks" {
                thead {
                    tr {
                        th class="l" { "Curve" }
                        th { "k_f (MN/m²)" }
                        th class="l" { "Peaks (Hz)" }
                        th class="l" { "|F/z| at the peaks (MN/m)" }
                    }
                }
                tbody {
                    @for c in &m.spectra {
                        tr data-support-factor=(c.support_factor) {
                            td class="l" { (curve_name(c.support_factor)) }
                            td { (num(Some(c.support_stiffness_n_per_m2 / 1e6), 1)) }
                            td class="l peaks" {
                                @if c.spectrum.peaks_hz.is_empty() { "none" }
                                (c.spectrum.peaks_hz.iter().map(|f| format!("{f:.1}"))
                                    .collect::<Vec<_>>().join(" · "))
                            }
                            td class="l" {
                                (c.peak_values_n_per_m.iter().map(|v| format!("{:.0}", v * 1e-6))
                                    .collect::<Vec<_>>().join(" · "))
                            }
                        }
                    }
                }
            }
        }
    }
}

/// What P1 and P2 are, as the table computes them.
fn definitions(period_ms: Option<f64>) -> Markup {
    let t2 = period_ms.map_or_else(String::new, |t| format!(" ({t:.2} ms here)"));
    html! {
        p class="definitions" {
            (format!(
                "A ramp of {RAMP_INCLINATION_MRAD} mrad over the basis length, flat before and \
                 after, run over at each speed (linear contact, time step 2 µs). "
            ))
            strong { "P1" }
            " is the first local maximum of the dynamic contact force after the ramp starts \
             (the rail and wheel masses reacting through the contact, about 0.2–0.3 ms in). "
            strong { "P2" }
            (format!(
                " is the largest local maximum within [T₂/8, T₂/2] after the ramp starts while \
                 the ramp still rises, T₂ being the period of the wheel-on-track resonance{t2}; \
                 — where it does not develop (the ramp is over before that broad maximum forms: \
                 always at 25 mm, at high speeds at 400 mm). The paper finds P1 of the 25 mm ramp \
                 proportional to the speed (Fig. 5, P1 = 0.36·V) and P2 above P1 on a 400 mm ramp \
                 (Fig. 6)."
            ))
        }
    }
}

/// P1/V of the 25 mm ramp (kN per m/s), the mean over the speeds: Eq. 39's 0.36.
fn p1_per_speed(m: &TrackModel) -> Option<f64> {
    let r = rows_of(m, RAMP_BASES_MM[0]);
    (!r.is_empty())
        .then(|| r.iter().map(|r| r.p1_kn / (r.speed_kmh / 3.6)).sum::<f64>() / r.len() as f64)
}

/// Figs. 5–6: P1 and P2 (kN) against speed for both bases; P2 breaks where it does not develop.
fn ramp_chart(m: &TrackModel) -> Markup {
    let mut chart = Chart::new(
        &format!("P1 and P2 of a {RAMP_INCLINATION_MRAD} mrad ramp against speed"),
        "train speed (km/h)",
        "dynamic contact force (kN)",
    )
    .id("ramp-chart")
    .size(760.0, 420.0)
    .y_at_least(0.0)
    .legend(LegendPos::Below)
    .vline(m.section.line_speed_kmh, "line speed");
    let mut k = 0;
    for basis in RAMP_BASES_MM {
        let rows = rows_of(m, basis);
        let p1: Vec<(f64, f64)> = rows.iter().map(|r| (r.speed_kmh, r.p1_kn)).collect();
        let p2: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.speed_kmh, r.p2_kn.unwrap_or(f64::NAN)))
            .collect();
        let developed = p2.iter().filter(|p| p.1.is_finite()).count();
        for (name, pts, dashed) in [
            (format!("P1, {basis:.0} mm"), p1, false),
            (
                if developed == 0 {
                    format!("P2, {basis:.0} mm: does not develop")
                } else {
                    format!("P2, {basis:.0} mm")
                },
                p2,
                true,
            ),
        ] {
            if dashed && developed == 0 {
                // A legend line for the record, nothing to draw.
                chart = chart.series(Series {
                    name,
                    colour: colour(k).into(),
                    mark: Mark::Dashed,
                    points: vec![],
                    links: vec![],
                });
                k += 1;
                continue;
            }
            chart = chart
                .series(Series {
                    name,
                    colour: colour(k).into(),
                    mark: if dashed { Mark::Dashed } else { Mark::Line },
                    points: pts.clone(),
                    links: vec![],
                })
                .series(Series {
                    name: String::new(),
                    colour: colour(k).into(),
                    // P1 is the same on both bases: the first basis's dots larger, under the
                    // second's, so both show.
                    mark: Mark::Points(if k == 0 { 5.0 } else { 3.0 }),
                    points: pts.into_iter().filter(|p| p.1.is_finite()).collect(),
                    links: vec![],
                });
            k += 1;
        }
    }
    let gamma = p1_per_speed(m).map_or_else(String::new, |g| {
        format!(
            " P1/V of the 25 mm ramp: {g:.3} kN per m/s (γ = P1/(V·θ) = {:.3}; the paper: 0.36 \
             and 0.18).",
            g / RAMP_INCLINATION_MRAD
        )
    });
    html! {
        figure {
            (chart.render())
            figcaption {
                "Lines join the computed speeds; a P2 line breaks where P2 does not develop. P1 \
                 needs only about 10 mm of basis (Fig. 6), so the two P1 lines coincide."
                (gamma)
            }
        }
    }
}

/// The numbers of the ramp chart: kN and ms, "—" where P2 does not develop.
fn ramp_table(m: &TrackModel) -> Markup {
    let [short, long] = RAMP_BASES_MM;
    let opt = |v: Option<f64>, d: usize| v.map_or_else(|| "—".to_string(), |x| num(Some(x), d));
    html! {
        div class="scroll" {
            table id="ramp-table" {
                thead {
                    tr {
                        th rowspan="2" { "Speed (km/h)" }
                        th colspan="4" { (format!("{short:.0} mm ramp")) }
                        th colspan="6" { (format!("{long:.0} mm ramp")) }
                    }
                    tr {
                        th { "P1 (kN)" }
                        th { "t P1 (ms)" }
                        th { "P1/V (kN·s/m)" }
                        th { "P2 (kN)" }
                        th { "P1 (kN)" }
                        th { "t P1 (ms)" }
                        th { "P2 (kN)" }
                        th { "t P2 (ms)" }
                        th { "max F (kN)" }
                        th { "min F (kN)" }
                    }
                }
                tbody {
                    @for v in &m.speeds_kmh {
                        @let find = |b: f64| m.ramps.iter().find(|r| {
                            (r.basis_mm - b).abs() < 1e-9 && (r.speed_kmh - v).abs() < 1e-9
                        });
                        @let (a, b) = (find(short), find(long));
                        @let line = (v - m.section.line_speed_kmh).abs() < 1e-9;
                        tr data-speed-kmh=(v) class=[line.then_some("line-speed")] {
                            td {
                                (num(Some(*v), 0))
                                @if line { " (line speed)" }
                            }
                            td data-col="p1_25_kn" { (opt(a.map(|r| r.p1_kn), 2)) }
                            td data-col="p1_25_ms" { (opt(a.map(|r| r.p1_time_ms), 3)) }
                            td data-col="p1_per_v_25" { (opt(a.map(|r| r.p1_kn / (v / 3.6)), 3)) }
                            td data-col="p2_25_kn" { (opt(a.and_then(|r| r.p2_kn), 2)) }
                            td data-col="p1_400_kn" { (opt(b.map(|r| r.p1_kn), 2)) }
                            td data-col="p1_400_ms" { (opt(b.map(|r| r.p1_time_ms), 3)) }
                            td data-col="p2_400_kn" { (opt(b.and_then(|r| r.p2_kn), 2)) }
                            td data-col="p2_400_ms" { (opt(b.and_then(|r| r.p2_time_ms), 2)) }
                            td data-col="max_400_kn" { (opt(b.map(|r| r.max_force_kn), 2)) }
                            td data-col="min_400_kn" { (opt(b.map(|r| r.min_force_kn), 2)) }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn track_model_links_are_under_the_section() {
        assert_eq!(
            track_model_href("a b"),
            "/dashboard/sections/a%20b/track-model"
        );
        assert_eq!(curve_name(1.0), "this section's support");
        assert_eq!(curve_name(1.5), "support stiffness ×1.5");
    }
}
