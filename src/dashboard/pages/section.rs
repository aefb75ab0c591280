//! A section page (`/dashboard/sections/{id}`): Figs. 11/12/13–17, Table 2, the regressions
//! and the maintenance list; its track model has a page of its own (`…/track-model`).

use super::track_model::track_model_href;
use super::{
    bad_query, nav, param, pooled_gamma_text, stale_notice, statistics_of, DirChoice, Pairs,
};
use crate::app::maintenance::{WeldListQuery, WeldPage};
use crate::app::statistics::{PopulationSamples, StatisticsAnswer};
use crate::app::validate::decode_cursor;
use crate::app::AppError;
use crate::app::AppState;
use crate::dashboard::layout::{
    cards, cards_markup, contact_cell, figure, flags, level_badge, level_meaning, num, page,
    qi_cell, section_href, url_encode, weld_href,
};
use crate::dashboard::svg::{colour, Chart, LegendPos, Mark, Series};
use crate::dashboard::{html_response, reader, PageError};
use crate::http::RequireRead;
use crate::model::ContactChoice;
use crate::model::ContactModel;
use crate::stats::{DirectionStats, PopulationStatistics, QuantityStats};
use crate::stats::{Level, LevelCounts};
use crate::store;
use crate::store::sections::Section;
use crate::store::views as queries;
use crate::store::welds::{BasisPoints, WeldRow};
use axum::extract::{OriginalUri, Path, Query, State};
use axum::http::{HeaderMap, StatusCode, Uri};
use axum::response::Response;
use maud::{html, Markup};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Arc;

/// Rows of the maintenance list per page (unless the query names a `limit`).
const LIST_PAGE: i64 = 50;
/// Most points drawn in one scatter chart (the fits use every weld).
const MAX_SCATTER_POINTS: usize = 2000;
/// Welds of the "crossing intervention within a year" list shown on the page (the link to the
/// filtered list has them all).
const CROSSING_SHOWN: usize = 10;
/// Welds the crossing list counts at most (one page of the list).
const CROSSING_COUNTED: i64 = 1000;
/// The section page's own query keys; every other key is the maintenance list's, named and
/// checked as the API's `GET /api/v1/sections/{id}/welds` names and checks them.
const PAGE_KEYS: [&str; 1] = ["direction"];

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
    /// Welds per intervention level at the line speed.
    levels: LevelCounts,
    /// The section's statistics (cached, the API's numbers) and the welds behind them.
    answer: Arc<StatisticsAnswer>,
    /// The scatter of each speed of the statistics, in their order.
    scatters: Vec<Scatter>,
    /// Weld id per measurement row id of the points drawn (links from the charts).
    weld_ids: HashMap<i64, String>,
    /// The maintenance list as the page's query asks (the API's answer).
    list: WeldPage,
    /// The list's query pairs, normalised (the links and the export carry them).
    list_pairs: Vec<(String, String)>,
    /// Rows before this page (numbering).
    offset: i64,
    /// Welds not at intervention yet whose trend crosses it within a year (first page).
    crossing: WeldPage,
    /// Each weld's inclinations on the 5 mm and 25 mm bases (Fig. 12), a bounded sample.
    bases: BasisPoints,
    dir: DirChoice,
}

/// `GET /dashboard/sections/{section_id}`: the maintenance list (the API's query parameters),
/// then Figs. 11/13–17, Table 2 and the regressions.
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
    let pairs = q.map(|q| q.0).unwrap_or_default();
    let list_pairs = list_pairs(&pairs);
    let data = load(&state, section_id, dir, list_pairs, signed_in).await?;
    Ok(html_response(StatusCode::OK, render(&data)))
}

/// The maintenance list's part of the page's query, normalised: the page's own keys left out,
/// empty values dropped (an empty form field means "any"), repeated `level` values (the
/// form's checkboxes) joined with commas as the API takes them. Other keys stay as given, so
/// a repeated or unknown one fails as it does in the API.
fn list_pairs(pairs: &[(String, String)]) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for (k, v) in pairs {
        if PAGE_KEYS.contains(&k.as_str()) || v.trim().is_empty() {
            continue;
        }
        match out.iter_mut().find(|(ok, _)| k == "level" && ok == "level") {
            Some((_, levels)) => {
                levels.push(',');
                levels.push_str(v);
            }
            None => out.push((k.clone(), v.clone())),
        }
    }
    out
}

/// `pairs` as a query string (percent-encoded, no leading `?`).
fn query_string(pairs: &[(String, String)]) -> String {
    pairs
        .iter()
        .map(|(k, v)| format!("{}={}", url_encode(k), url_encode(v)))
        .collect::<Vec<_>>()
        .join("&")
}

/// `pairs` without the keys `drop`, with `(key, value)` of `set` replacing or appended.
fn with_pairs(
    pairs: &[(String, String)],
    drop: &[&str],
    set: &[(&str, &str)],
) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = pairs
        .iter()
        .filter(|(k, _)| !drop.contains(&k.as_str()) && !set.iter().any(|(s, _)| s == k))
        .cloned()
        .collect();
    out.extend(set.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    out
}

/// The section page with the list's current query, `set` replacing or added (from the first
/// page).
fn list_link(d: &SectionData, set: &[(&str, &str)]) -> String {
    let pairs = with_pairs(&d.list_pairs, &["cursor"], set);
    format!(
        "{}?{}#maintenance",
        section_href(&d.section_id),
        query_string(&pairs)
    )
}

/// The list query of `pairs`, read exactly as the API reads its query string (same names,
/// same checks); a bad one is a 400 page.
fn list_query(pairs: &[(String, String)]) -> Result<WeldListQuery, PageError> {
    let uri: Uri = format!("/?{}", query_string(pairs))
        .parse()
        .map_err(|e| PageError::BadRequest(format!("query string: {e}")))?;
    Query::<WeldListQuery>::try_from_uri(&uri)
        .map(|q| q.0)
        .map_err(|e| PageError::BadRequest(format!("query string: {}", e.body_text())))
}

/// Fetches what a section page shows (the data side; no HTML here).
async fn load(
    state: &AppState,
    section_id: String,
    dir: DirChoice,
    list_pairs: Vec<(String, String)>,
    signed_in: bool,
) -> Result<SectionData, PageError> {
    let db = &state.db;
    let Some(sec) = store::sections::get(db, &section_id).await? else {
        return Err(PageError::NotFound(format!("no section '{section_id}'")));
    };
    // The list first: a bad parameter is reported before any statistics are computed.
    let mut query = list_query(&list_pairs)?;
    query.limit = query.limit.or(Some(LIST_PAGE));
    let offset = decode_cursor(query.cursor.as_deref())?;
    let list = crate::app::maintenance::list(state, &section_id, query).await?;
    let crossing = crate::app::maintenance::list(
        state,
        &section_id,
        WeldListQuery {
            reaching_level: Some(Level::Intervention.as_str().into()),
            within_days: Some(365.0),
            limit: Some(CROSSING_COUNTED),
            ..WeldListQuery::default()
        },
    )
    .await?;
    let levels = crate::app::maintenance::level_counts(state, &sec).await?;
    let (n_meas, n_welds) = store::sections::counts(db, &section_id).await?;
    let n_stale = crate::app::staleness::stale_measurements(state, Some(&section_id)).await?;
    let n_warned = queries::welds_with_warnings(db, &section_id).await?;
    let bases = crate::app::studies::inclination_bases(state, &section_id).await?;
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
    Ok(SectionData {
        signed_in,
        section_id,
        sec,
        default_contact: state.compute.config.contact,
        n_meas,
        n_welds,
        n_stale,
        n_warned,
        levels,
        answer,
        scatters,
        weld_ids,
        list,
        list_pairs,
        offset,
        crossing,
        bases,
        dir,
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
            " · "
            a href=(track_model_href(section_id)) id="track-model-link" {
                "track model (Figs. 3–6)"
            }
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
        (level_cards(d))
        (maintenance_list(d))
        (crossing_block(d))
        h2 id="population" { "The section's population" }
        // Direction selector (works without JS; the select also submits itself with JS). The
        // list's query travels along, so the list stays as it was.
        form class="inline" method="get" action=(section_href(section_id)) {
            @for (k, v) in &d.list_pairs {
                input type="hidden" name=(k) value=(v);
            }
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
            (basis_chart(&d.bases, &links_to))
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

/// Link to the section page with the list query `pairs` (and the page's direction).
fn list_href(d: &SectionData, pairs: &[(String, String)]) -> String {
    let mut all = Vec::new();
    if d.dir != DirChoice::Forward {
        all.push(("direction".to_string(), d.dir.as_str().to_string()));
    }
    all.extend_from_slice(pairs);
    let base = section_href(&d.section_id);
    match query_string(&all) {
        q if q.is_empty() => format!("{base}#maintenance"),
        q => format!("{base}?{q}#maintenance"),
    }
}

/// Link to the API's export of every weld the list's filters select (no paging keys).
fn export_href(d: &SectionData, ext: &str) -> String {
    let pairs = with_pairs(&d.list_pairs, &["limit", "cursor"], &[]);
    let base = format!("/api/v1/sections/{}/welds.{ext}", url_encode(&d.section_id));
    match query_string(&pairs) {
        q if q.is_empty() => base,
        q => format!("{base}?{q}"),
    }
}

/// The value of `key` in the list's query.
/// A labelled any / with / without select for the boolean filter `name`, `current` chosen.
fn with_without(label: &str, name: &str, current: &str) -> Markup {
    html! {
        label {
            (label)
            select name=(name) {
                option value="" selected[current.is_empty()] { "any" }
                option value="true" selected[current == "true"] { "with" }
                option value="false" selected[current == "false"] { "without" }
            }
        }
    }
}

fn list_value<'a>(d: &'a SectionData, key: &str) -> Option<&'a str> {
    d.list_pairs
        .iter()
        .rev()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// Welds per level, each count linking to the list filtered by that level.
fn level_cards(d: &SectionData) -> Markup {
    let items: Vec<(String, Markup)> = Level::ALL
        .iter()
        .rev()
        .map(|&l| {
            let href = list_href(d, &[("level".into(), l.as_str().into())]);
            (
                format!("Welds at {} ({})", l.as_str(), level_meaning(l)),
                html! { a href=(href) { (d.levels.get(l)) } " " (level_badge(Some(l))) },
            )
        })
        .collect();
    let refs: Vec<(&str, Markup)> = items.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    cards_markup(&refs)
}

/// A sortable column header: a link that sorts by `key` (toggling the direction when the list
/// is sorted by it already), marked with `aria-sort` when it is the current sort.
fn sort_header(d: &SectionData, key: &str, first_desc: bool, label: &str, left: bool) -> Markup {
    let current = d.list.sort.as_str();
    let (active, desc) = match current.strip_prefix('-') {
        Some(k) => (k == key, true),
        None => (current.trim_start_matches('+') == key, false),
    };
    let next_desc = if active { !desc } else { first_desc };
    let value = if next_desc {
        format!("-{key}")
    } else {
        key.to_string()
    };
    let href = list_href(
        d,
        &with_pairs(&d.list_pairs, &["cursor"], &[("sort", value.as_str())]),
    );
    let aria = active.then_some(if desc { "descending" } else { "ascending" });
    let arrow = match (active, desc) {
        (false, _) => "",
        (true, true) => " ▼",
        (true, false) => " ▲",
    };
    html! {
        th class=[left.then_some("l")] aria-sort=[aria] {
            a href=(href) data-sort=(key) title={ "sort by " (key) } { (label) (arrow) }
        }
    }
}

/// The filter form: GET with the API's parameter names; works without JavaScript.
fn filter_form(d: &SectionData) -> Markup {
    let levels: Vec<&str> = list_value(d, "level")
        .map(|v| v.split(',').map(str::trim).collect())
        .unwrap_or_default();
    let tri = |key: &str| list_value(d, key).unwrap_or("");
    // Keys the form has no field for travel as hidden fields (the sort, a page size, a speed).
    let fields = [
        "level",
        "qi_gt",
        "force_gt_kn",
        "contact_loss",
        "warnings",
        "reaching_level",
        "within_days",
        "cursor",
    ];
    html! {
        form class="inline filters" id="filters" method="get"
            action={ (section_href(&d.section_id)) "#maintenance" } {
            @if d.dir != DirChoice::Forward {
                input type="hidden" name="direction" value=(d.dir.as_str());
            }
            @for (k, v) in d.list_pairs.iter().filter(|(k, _)| !fields.contains(&k.as_str())) {
                input type="hidden" name=(k) value=(v);
            }
            fieldset {
                legend { "Level" }
                @for l in Level::ALL {
                    label class="check" {
                        input type="checkbox" name="level" value=(l.as_str())
                            checked[levels.contains(&l.as_str())];
                        (level_badge(Some(l)))
                    }
                }
            }
            label {
                "QI above"
                input type="number" name="qi_gt" step="any" min="0" size="6"
                    value=[list_value(d, "qi_gt")];
            }
            label {
                "Max |F| above (kN)"
                input type="number" name="force_gt_kn" step="any" size="6"
                    value=[list_value(d, "force_gt_kn")];
            }
            (with_without("Contact loss", "contact_loss", tri("contact_loss")))
            (with_without("Data-quality warnings", "warnings", tri("warnings")))
            label {
                "Trend crosses"
                select name="reaching_level" {
                    option value="" selected[tri("reaching_level").is_empty()] { "–" }
                    @for l in [Level::Alert, Level::Intervention, Level::Immediate] {
                        option value=(l.as_str()) selected[tri("reaching_level") == l.as_str()] {
                            (l.as_str())
                        }
                    }
                }
            }
            label {
                "within (days, default 365)"
                input type="number" name="within_days" step="any" min="1" size="5"
                    placeholder="365" value=[list_value(d, "within_days")];
            }
            button class="primary" type="submit" { "Filter" }
            a href=(list_href(d, &[])) { "clear" }
        }
    }
}

/// The non-linear model note of a list row: the force came from the linear spring with a DAF
/// above 2, the range where the stored results flag `outside_linear_range`
/// ([`crate::analysis::SpeedResult`]).
fn row_outside_linear_range(w: &WeldRow) -> bool {
    w.contact_model == Some(ContactModel::Linear)
        && w.daf.is_some_and(crate::model::daf_outside_linear_range)
}

/// The maintenance list: the API's list for the page's query — sortable headers, the filter
/// form, paging with the cursor, exports of exactly what is filtered.
fn maintenance_list(d: &SectionData) -> Markup {
    let section_id = d.section_id.as_str();
    let reaching = list_value(d, "reaching_level");
    let first_page = with_pairs(&d.list_pairs, &["cursor"], &[]);
    let next_page = d
        .list
        .next_cursor
        .as_deref()
        .map(|c| with_pairs(&d.list_pairs, &[], &[("cursor", c)]));
    let cols = if reaching.is_some() { 14 } else { 13 };
    html! {
        h2 id="maintenance" { "Maintenance list" }
        p class="lead" {
            (format!(
                "One row per weld (its latest measurement) at {} km/h{}, sorted by {}. Levels \
                 on {} at the line speed: alert from {}, intervention from {}, immediate from {} \
                 (guidance, not a standard). Contact: the law that made the force.",
                num(Some(d.list.speed_kmh), 0),
                if (d.list.speed_kmh - d.sec.line_speed_kmh).abs() < 1e-9 { " (line speed)" } else { "" },
                d.list.sort,
                d.list.levels.basis.as_str(),
                d.list.levels.alert,
                d.list.levels.intervention,
                d.list.levels.immediate,
            ))
        }
        (filter_form(d))
        p class="muted" {
            "Quick filters: "
            a href=(list_link(d, &[("warnings", "true")])) {
                (format!("with warnings ({})", d.n_warned))
            }
            " · "
            a href=(list_link(d, &[("warnings", "false")])) { "without warnings" }
            " · "
            a href=(list_link(d, &[("level", "intervention,immediate")])) { "intervention or immediate" }
        }
        div class="scroll" {
            table id="weld-list" {
                thead {
                    tr {
                        th { "#" }
                        (sort_header(d, "weld_id", false, "Weld", true))
                        (sort_header(d, "level", true, "Level", true))
                        (sort_header(d, "position_km", false, "Position (km)", false))
                        th class="l" { "Rail" }
                        (sort_header(d, "measured_at", true, "Measured", true))
                        th { "Measurements" }
                        th { "Max inclination 25 mm (mrad)" }
                        (sort_header(d, "max_abs_force_kn", true, "Max |F| (kN)", false))
                        th class="l" { "Contact" }
                        (sort_header(d, "daf", true, "DAF", false))
                        (sort_header(d, "qi", true, "QI", false))
                        @if let Some(l) = reaching {
                            th class="l" { "Reaches " (l) }
                        }
                        th class="l" { "Flags" }
                        th { "Warnings" }
                    }
                }
                tbody {
                    @for (i, w) in d.list.items.iter().enumerate() {
                        tr data-weld=(w.weld_id) {
                            td { (d.offset + i as i64 + 1) }
                            td class="l" {
                                a href=(weld_href(section_id, &w.weld_id)) { (w.weld_id) }
                            }
                            td class="l" { (level_badge(w.level)) }
                            td { (num(w.position_km, 3)) }
                            td class="l" { (w.rail_side.as_deref().unwrap_or("–")) }
                            td class="l" { (w.measured_at.get(..10).unwrap_or(&w.measured_at)) }
                            td { (w.measurement_count) }
                            td { (num(Some(w.max_abs_inclination_25mm_mrad), 2)) }
                            td { (num(w.max_abs_force_kn, 1)) }
                            (contact_cell(w.contact_model))
                            td { (num(w.daf, 2)) }
                            (qi_cell(w.qi))
                            @if reaching.is_some() {
                                td class="l" {
                                    a href={ (weld_href(section_id, &w.weld_id)) "#trend" } {
                                        (w.reaching_level_date.as_deref().unwrap_or("–"))
                                    }
                                }
                            }
                            td class="l" {
                                @if w.computed_at.is_none() {
                                    span class="muted" { "queued" }
                                } @else {
                                    (flags(
                                        w.contact_loss.unwrap_or(false),
                                        row_outside_linear_range(w),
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
                    @if d.list.items.is_empty() {
                        tr { td class="l muted" colspan=(cols) { "No welds match these filters." } }
                    }
                }
            }
        }
        p class="pager" {
            @if d.offset > 0 {
                a href=(list_href(d, &first_page)) rel="first" { "← first page" }
            }
            @if let Some(next) = &next_page {
                a href=(list_href(d, next)) rel="next" { "next page →" }
            }
            "Export exactly these welds (every page): "
            a href=(export_href(d, "csv")) id="export-csv" { "CSV" } " · "
            a href=(export_href(d, "json")) id="export-json" { "JSON" }
        }
    }
}

/// The welds whose trend crosses the intervention level within a year: the first few, and a
/// link to the list filtered that way with their count.
fn crossing_block(d: &SectionData) -> Markup {
    let items = &d.crossing.items;
    let count = if d.crossing.next_cursor.is_some() {
        format!("more than {}", items.len())
    } else {
        items.len().to_string()
    };
    let href = list_href(
        d,
        &[
            ("reaching_level".into(), "intervention".into()),
            ("within_days".into(), "365".into()),
        ],
    );
    html! {
        h2 id="crossing" { "Crossing intervention within a year" }
        p class="lead" {
            "Welds not at intervention yet whose trend over their measurements (least squares of "
            (d.crossing.levels.basis.as_str()) " at the line speed) reaches it within 365 days: "
            a href=(href) id="crossing-link" { (count) " weld(s)" }
            ". Welds measured once have no trend."
        }
        @if !items.is_empty() {
            div class="scroll" {
                table {
                    thead {
                        tr {
                            th class="l" { "Weld" }
                            th class="l" { "Level" }
                            th { "QI" }
                            th { "Measurements" }
                            th class="l" { "Reaches intervention" }
                        }
                    }
                    tbody {
                        @for w in items.iter().take(CROSSING_SHOWN) {
                            tr {
                                td class="l" {
                                    a href=(weld_href(&d.section_id, &w.weld_id)) { (w.weld_id) }
                                }
                                td class="l" { (level_badge(w.level)) }
                                (qi_cell(w.qi))
                                td { (w.measurement_count) }
                                td class="l" {
                                    a href={ (weld_href(&d.section_id, &w.weld_id)) "#trend" } {
                                        (w.reaching_level_date.as_deref().unwrap_or("–"))
                                    }
                                }
                            }
                        }
                    }
                }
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
    /// The page of weld `weld_id` of this section.
    fn weld(&self, weld_id: &str) -> String {
        weld_href(self.section_id, weld_id)
    }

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

/// Fig. 12: each weld's max absolute inclination on the 25 mm basis (the QI's numerator)
/// against the one on the sample basis, with y = x and the count of welds above it.
fn basis_chart(b: &BasisPoints, links_to: &WeldLinks<'_>) -> Markup {
    let above = |p: &&store::welds::BasisPoint| {
        p.max_abs_inclination_25mm_mrad
            > p.max_abs_inclination_mrad + crate::app::studies::BASIS_TOLERANCE_MRAD
    };
    let (over, under): (Vec<_>, Vec<_>) = b.points.iter().partition(above);
    let xy = |p: &store::welds::BasisPoint| {
        (p.max_abs_inclination_mrad, p.max_abs_inclination_25mm_mrad)
    };
    let top = b
        .points
        .iter()
        .map(|p| {
            p.max_abs_inclination_mrad
                .max(p.max_abs_inclination_25mm_mrad)
        })
        .fold(0.0, f64::max);
    let shown = under.len();
    let name = if b.stride > 1 {
        format!(
            "welds: 1 in {} by weld id, {shown} of n = {} shown",
            b.stride, b.welds
        )
    } else {
        format!("welds (n = {})", b.welds)
    };
    let mut chart = Chart::new(
        "Max inclination: 25 mm basis against 5 mm basis (Fig. 12)",
        "max absolute inclination, sample basis (5 mm) (mrad)",
        "max absolute inclination, 25 mm basis (mrad)",
    )
    .id("basis-scatter")
    .y_at_least(0.0)
    .series(Series {
        name,
        colour: colour(0).into(),
        mark: Mark::Points(2.5),
        points: under.iter().map(|p| xy(p)).collect(),
        links: under.iter().map(|p| links_to.weld(&p.weld_id)).collect(),
    });
    if !over.is_empty() {
        chart = chart.series(Series {
            name: format!("above y = x (data errors): {}", b.above),
            colour: colour(1).into(),
            mark: Mark::Points(3.5),
            points: over.iter().map(|p| xy(p)).collect(),
            links: over.iter().map(|p| links_to.weld(&p.weld_id)).collect(),
        });
    }
    if top > 0.0 {
        chart = chart.series(Series {
            name: "y = x".into(),
            colour: colour(6).into(),
            mark: Mark::Dashed,
            points: vec![(0.0, 0.0), (top, top)],
            links: vec![],
        });
    }
    html! {
        figure {
            (chart.render())
            figcaption {
                "Latest measurement per weld, 5-point-smoothed signal. The 25 mm slope is the mean \
                 of five 5 mm slopes, so it can only be equal or smaller (the paper, Fig. 12): \
                 welds above the line: "
                span id="basis-above" class=[(b.above > 0).then_some("bad")] { (b.above) }
                (format!(" of {}.", b.welds))
                @if b.stride > 1 {
                    (format!(
                        " At most {} welds are drawn (1 in {} by weld id), the welds above the \
                         line always; the count covers every weld.",
                        crate::app::studies::MAX_BASIS_POINTS, b.stride
                    ))
                }
                " Click a point for its weld."
            }
        }
    }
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
    fn the_list_query_is_the_apis_with_the_forms_checkboxes_joined() {
        let p = |v: &[(&str, &str)]| -> Vec<(String, String)> {
            v.iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let got = list_pairs(&p(&[
            ("direction", "both"),
            ("level", "alert"),
            ("qi_gt", ""),
            ("level", "immediate"),
            ("sort", "-qi"),
        ]));
        assert_eq!(got, p(&[("level", "alert,immediate"), ("sort", "-qi")]));
        assert_eq!(query_string(&got), "level=alert%2Cimmediate&sort=-qi");
        let q = list_query(&got).expect("the API's names");
        assert_eq!(q.level.as_deref(), Some("alert,immediate"));
        assert!(matches!(
            list_query(&p(&[("colour", "red")])),
            Err(PageError::BadRequest(_))
        ));
        let next = with_pairs(&got, &["sort"], &[("cursor", "abc")]);
        assert_eq!(next, p(&[("level", "alert,immediate"), ("cursor", "abc")]));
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
