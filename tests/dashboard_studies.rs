//! The dashboard's study views over real HTTP (issue 13): a section's track-model page shows
//! the parameters its welds are computed with, the Fig. 3 spectra with their peaks and the
//! P1/P2 table of `analysis::studies::ramp_study` for those parameters (Figs. 5–6); the
//! section page draws Fig. 12, one point per weld with the line y = x and the count of welds
//! above it.

mod common;

use common::Live;
use serde_json::{json, Value};
use weldforce::analysis::studies::{ramp_study, RampRow};
use weldforce::app::studies::{study_speeds_kmh, BASIS_TOLERANCE_MRAD};
use weldforce::model::{Engine, ModelParams};

/// A service with no workers: these views need parameters and geometry, not results.
async fn live() -> Live {
    let mut live = Live::start(|_| {}).await;
    live.stop_workers().await;
    live
}

async fn create_section(live: &Live, body: Value) {
    live.ok("POST", "/api/v1/sections", &live.admin(), Some(&body))
        .await;
}

/// The section's parameters as the API states them.
async fn params_of(live: &Live, section_id: &str) -> (ModelParams, f64) {
    let s = live.get(&format!("/api/v1/sections/{section_id}")).await;
    let params = ModelParams {
        vehicle: serde_json::from_value(s["vehicle"].clone()).expect("vehicle"),
        track: serde_json::from_value(s["track"].clone()).expect("track"),
    };
    (params, s["line_speed_kmh"].as_f64().expect("line speed"))
}

/// The inner HTML of the element that opens with `<tag …marker…>` (first match).
fn element<'a>(html: &'a str, tag: &str, marker: &str) -> &'a str {
    let at = html
        .find(marker)
        .unwrap_or_else(|| panic!("{marker} on the page"));
    let open = at + html[at..].find('>').expect("tag end") + 1;
    let close = format!("</{tag}>");
    let end = open + html[open..].find(&close).expect("closing tag");
    &html[open..end]
}

/// The text of cell `col` (`<td data-col="col">`) of the ramp table's row at `speed`.
fn cell(html: &str, speed: f64, col: &str) -> String {
    let table = element(html, "table", "id=\"ramp-table\"");
    let row = element(table, "tr", &format!("data-speed-kmh=\"{speed}\""));
    element(row, "td", &format!("data-col=\"{col}\"")).to_string()
}

/// `shown` (a table cell) is `value` rounded to `digits`, or "—" for none.
fn assert_shown(shown: &str, value: Option<f64>, digits: i32, what: &str) {
    match value {
        None => assert_eq!(shown, "—", "{what}"),
        Some(v) => {
            let got: f64 = shown
                .parse()
                .unwrap_or_else(|_| panic!("{what}: '{shown}' is a number"));
            // Half a unit of the last digit, and a little for the cached engine's tables.
            let tol = 0.5 * 10f64.powi(-digits) + 1e-6 * v.abs() + 1e-9;
            assert!(
                (got - v).abs() <= tol,
                "{what}: shown {shown}, computed {v}"
            );
        }
    }
}

/// Every number of the page's ramp table against `ramp_study` for `params`.
fn check_table(html: &str, params: ModelParams, line_speed_kmh: f64) -> Vec<RampRow> {
    let speeds = study_speeds_kmh(line_speed_kmh);
    let engine = Engine::new(params).expect("engine");
    let rows = ramp_study(&engine, 2.0, &[25.0, 400.0], &speeds).expect("ramp study");
    assert_eq!(rows.len(), 2 * speeds.len());
    for r in &rows {
        let b = r.basis_mm as u32;
        let what = |c: &str| format!("{b} mm at {} km/h: {c}", r.speed_kmh);
        let at = |c: &str| cell(html, r.speed_kmh, &format!("{c}_{b}_{}", "kn"));
        assert_shown(&at("p1"), Some(r.p1_kn), 2, &what("P1"));
        assert_shown(&at("p2"), r.p2_kn, 2, &what("P2"));
        assert_shown(
            &cell(html, r.speed_kmh, &format!("p1_{b}_ms")),
            Some(r.p1_time_ms),
            3,
            &what("t P1"),
        );
        if b == 400 {
            assert_shown(
                &cell(html, r.speed_kmh, "p2_400_ms"),
                r.p2_time_ms,
                2,
                &what("t P2"),
            );
            assert_shown(
                &cell(html, r.speed_kmh, "max_400_kn"),
                Some(r.max_force_kn),
                2,
                &what("max"),
            );
        }
    }
    rows
}

/// The peaks listed for the spectrum with support factor `factor`, in Hz.
fn peaks(html: &str, factor: &str) -> Vec<f64> {
    let table = element(html, "table", "id=\"spectrum-peaks\"");
    let row = element(table, "tr", &format!("data-support-factor=\"{factor}\""));
    element(row, "td", "class=\"l peaks\"")
        .split('·')
        .filter_map(|f| f.trim().parse().ok())
        .collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn the_track_model_page_shows_the_ramp_study_of_the_sections_parameters() {
    let live = live().await;
    create_section(
        &live,
        json!({"section_id": "paper", "name": "Paper track", "line_speed_kmh": 140.0, "rail": "54E1"}),
    )
    .await;
    create_section(
        &live,
        json!({"section_id": "ballast", "name": "Ballasted", "line_speed_kmh": 130.0,
               "rail": "54E1", "track": {"preset": "ballasted-concrete"}}),
    )
    .await;

    // The section page links to its track model, and the track model back.
    let section = live.text("/dashboard/sections/paper").await;
    let link = common::href_with(&section, "id=\"track-model-link\"").expect("link");
    assert_eq!(link, "/dashboard/sections/paper/track-model");
    let page = live.text(&link).await;
    assert_eq!(
        common::href_with(&page, "id=\"section-link\"").as_deref(),
        Some("/dashboard/sections/paper")
    );

    // The paper's numbers (Table 1 on 54E1): P1 = 14.10 kN and P2 = 18.38 kN at 140 km/h.
    assert_eq!(cell(&page, 140.0, "p1_25_kn"), "14.10");
    assert_eq!(cell(&page, 140.0, "p2_400_kn"), "18.38");
    assert_eq!(
        cell(&page, 140.0, "p2_25_kn"),
        "—",
        "a 25 mm ramp has no P2"
    );
    let (params, line) = params_of(&live, "paper").await;
    assert_eq!(params, ModelParams::default(), "the paper's Table 1");
    let paper = check_table(&page, params, line);
    // Figs. 5–6 on the chart: P1 of 25 mm at every speed, P2 of 400 mm where it develops.
    let chart = element(&page, "svg", "id=\"ramp-chart\"");
    let developed = paper
        .iter()
        .filter(|r| r.basis_mm == 400.0 && r.p2_kn.is_some())
        .count();
    assert!(developed > 3 && developed < 15, "{developed}");
    assert!(
        chart.contains(&format!("data-n=\"{developed}\"")),
        "P2 points"
    );
    assert!(chart.contains("P2, 25 mm: does not develop"));
    // Fig. 3: the wheel-on-track peak at 44.4 Hz, 34.7 Hz on half the support stiffness.
    let p = peaks(&page, "1");
    assert!(p.contains(&44.4), "{p:?}");
    assert!(peaks(&page, "0.5").contains(&34.7));
    assert!(peaks(&page, "1.5")[0] > 44.4);
    let spectrum = element(&page, "svg", "id=\"spectrum-chart\"");
    assert_eq!(spectrum.matches("class=\"series line\"").count(), 3);
    assert!(spectrum.contains("support stiffness ×1.5") && spectrum.contains("×0.5"));
    assert!(page.contains("data-symbol=\"k_H\">1495<"), "k_H of Eq. 36");

    // A damped two-layer support: other numbers, still the ramp study of its parameters,
    // and its line speed (off the 20 km/h grid) in the table.
    let ballast = live.text("/dashboard/sections/ballast/track-model").await;
    let (bp, bline) = params_of(&live, "ballast").await;
    assert!(bp.track.sleeper_mass_kg_per_m > 0.0);
    let rows = check_table(&ballast, bp, bline);
    assert!(ballast.contains("data-speed-kmh=\"130\" class=\"line-speed\""));
    let at140 = |rows: &[RampRow], b: f64| {
        rows.iter()
            .find(|r| r.basis_mm == b && r.speed_kmh == 140.0)
            .cloned()
            .expect("140 km/h")
    };
    let (a, b) = (at140(&paper, 25.0), at140(&rows, 25.0));
    assert!((a.p1_kn - b.p1_kn).abs() > 0.05, "{a:?} {b:?}");
    assert_ne!(cell(&ballast, 140.0, "p1_25_kn"), "14.10");
    assert_ne!(peaks(&ballast, "1"), p);
    assert!(ballast.contains("ballasted-concrete") && ballast.contains("data-symbol=\"m_s\""));

    // An unknown section: the 404 page, not a 500.
    let r = live
        .raw(
            "GET",
            "/dashboard/sections/nowhere/track-model",
            &live.read(),
            None,
        )
        .await;
    assert_eq!(r.status, 404);
    assert!(r
        .header("content-type")
        .is_some_and(|c| c.starts_with("text/html")));
    assert!(String::from_utf8_lossy(&r.body).contains("nowhere"));
}

#[tokio::test(flavor = "multi_thread")]
async fn the_api_answers_the_track_model_with_the_pages_numbers() {
    let live = live().await;
    create_section(
        &live,
        json!({"section_id": "slab", "name": "Slab", "line_speed_kmh": 250.0,
               "rail": "60E1", "track": {"preset": "slab"}}),
    )
    .await;
    // `live.get` checks the answer against openapi.yaml.
    let v = live.get("/api/v1/sections/slab/track-model").await;
    let (params, line) = params_of(&live, "slab").await;
    let speeds = study_speeds_kmh(line);
    let engine = Engine::new(params).expect("engine");
    let rows = ramp_study(&engine, 2.0, &[25.0, 400.0], &speeds).expect("ramp study");
    // Equal to round-off: the service's engine may hold longer (re-inverted) ramp tables.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
    let api = v["ramps"].as_array().expect("ramps");
    assert_eq!(api.len(), rows.len());
    for (r, want) in api.iter().zip(&rows) {
        let at = |k: &str| r[k].as_f64();
        assert_eq!(at("basis_mm"), Some(want.basis_mm));
        assert_eq!(at("speed_kmh"), Some(want.speed_kmh));
        for (k, w) in [
            ("p1_kn", Some(want.p1_kn)),
            ("p1_time_ms", Some(want.p1_time_ms)),
            ("p2_kn", want.p2_kn),
            ("p2_time_ms", want.p2_time_ms),
            ("max_force_kn", Some(want.max_force_kn)),
            ("min_force_kn", Some(want.min_force_kn)),
        ] {
            match (at(k), w) {
                (Some(a), Some(b)) => assert!(close(a, b), "{k}: {a} vs {b} in {r}"),
                (None, None) => assert!(r[k].is_null(), "{k} in {r}"),
                (a, b) => panic!("{k}: {a:?} vs {b:?} in {r}"),
            }
        }
    }
    assert_eq!(v["vehicle"], serde_json::to_value(params.vehicle).unwrap());
    assert_eq!(v["track"], serde_json::to_value(params.track).unwrap());
    let spectra = v["spectra"].as_array().expect("spectra");
    let factors: Vec<f64> = spectra
        .iter()
        .map(|s| s["support_factor"].as_f64().unwrap())
        .collect();
    assert_eq!(factors, [1.0, 1.5, 0.5]);
    assert_eq!(spectra[0]["frequencies_hz"].as_array().unwrap().len(), 3000);
    // The page lists the same peaks, to one decimal.
    let page = live.text("/dashboard/sections/slab/track-model").await;
    let api_peaks: Vec<f64> = spectra[0]["peaks_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f.as_f64().unwrap() * 10.0).round() / 10.0)
        .collect();
    assert_eq!(peaks(&page, "1"), api_peaks);
    let r = live
        .raw(
            "GET",
            "/api/v1/sections/nowhere/track-model",
            &live.read(),
            None,
        )
        .await;
    assert_eq!(r.status, 404);
    assert!(r
        .header("content-type")
        .is_some_and(|c| c.starts_with("application/problem+json")));
}

/// The `<svg id="basis-scatter">` of a section page.
fn basis_svg(html: &str) -> &str {
    element(html, "svg", "id=\"basis-scatter\"")
}

#[tokio::test(flavor = "multi_thread")]
async fn fig12_draws_every_weld_below_y_equals_x_and_shows_a_planted_error() {
    let live = live().await;
    create_section(
        &live,
        json!({"section_id": "fig12", "name": "Fig. 12", "line_speed_kmh": 140.0}),
    )
    .await;
    let n = 40;
    let batch = common::json_batch("f12", n, 12);
    let r = live
        .raw(
            "POST",
            "/api/v1/sections/fig12/measurements",
            &live.live.app.ingest,
            Some(&batch),
        )
        .await;
    assert_eq!(r.status, 202, "{}", String::from_utf8_lossy(&r.body));

    let page = live.text("/dashboard/sections/fig12").await;
    let svg = basis_svg(&page);
    assert_eq!(svg.matches("class=\"pt\"").count(), n, "one point per weld");
    assert!(svg.contains(&format!("welds (n = {n})")));
    assert!(svg.contains(">y = x<"), "the line and its legend");
    assert_eq!(element(&page, "span", "id=\"basis-above\""), "0");
    assert!(!svg.contains("data errors"));
    // Each point is a weld: its link is that weld's page.
    assert!(svg.contains("href=\"/dashboard/sections/fig12/welds/f12-w7\""));

    // Nothing above the line in the store either, and a bounded sample is deterministic.
    let db = &live.live.app.state.db;
    let all = weldforce::store::welds::basis_points(db, "fig12", 5000, 500, BASIS_TOLERANCE_MRAD)
        .await
        .expect("points");
    assert_eq!((all.welds, all.above, all.stride), (n as i64, 0, 1));
    assert!(all
        .points
        .iter()
        .all(|p| p.max_abs_inclination_25mm_mrad <= p.max_abs_inclination_mrad + 1e-9));
    assert!(all.points.iter().any(|p| p.max_abs_inclination_mrad > 0.5));
    let few = weldforce::store::welds::basis_points(db, "fig12", 7, 500, BASIS_TOLERANCE_MRAD)
        .await
        .expect("sample");
    assert_eq!(few.stride, 6);
    assert_eq!(few.points.len(), 7, "every 6th of 40");
    assert_eq!(few.points[1].weld_id, all.points[6].weld_id);

    // A data error (25 mm above 5 mm) is counted and drawn apart, whatever the sample.
    db.execute_sql(
        "UPDATE welds SET max_abs_inclination_25mm_mrad = max_abs_inclination_mrad + 1 \
         WHERE section_id = 'fig12' AND weld_id = 'f12-w3'",
    )
    .await
    .expect("plant");
    let page = live.text("/dashboard/sections/fig12").await;
    assert_eq!(element(&page, "span", "id=\"basis-above\""), "1");
    assert!(basis_svg(&page).contains("above y = x (data errors): 1"));
    assert_eq!(basis_svg(&page).matches("class=\"pt\"").count(), n);
    let few = weldforce::store::welds::basis_points(db, "fig12", 7, 500, BASIS_TOLERANCE_MRAD)
        .await
        .expect("sample");
    assert_eq!(few.above, 1);
    assert!(few.points.iter().any(|p| p.weld_id == "f12-w3"));
}
