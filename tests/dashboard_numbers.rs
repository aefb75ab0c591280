//! An API answer and a dashboard page show the same numbers, from one cached computation
//! (issue 9): the section page and the overview read the statistics the API serves, and a
//! page view fills the cache the API then answers from (and the other way round).

mod common;

use serde_json::Value;
use weldforce::app::DEFAULT_SPEEDS_KMH;
use weldforce::store::tokens::Scope;

async fn get(router: &axum::Router, path: &str, token: &str) -> (u16, Option<String>, String) {
    let (status, headers, body) = common::synthetic::bearer_get(router, path, token).await;
    let cache = headers
        .get(weldforce::api::statistics::CACHE_HEADER)
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    (status, cache, String::from_utf8_lossy(&body).into_owned())
}

/// The value of the dashboard card labelled `label` (`<div class="k">label</div><div
/// class="v">value</div>`).
fn card(html: &str, label: &str) -> String {
    let key = format!("<div class=\"k\">{label}</div><div class=\"v\">");
    let start = html
        .find(&key)
        .unwrap_or_else(|| panic!("no card '{label}' on the page"))
        + key.len();
    let end = html[start..].find("</div>").expect("card closes") + start;
    html[start..end].to_string()
}

fn gamma_text(st: &Value) -> String {
    let g = &st["pooled_gamma"]["forward"]["all_points"];
    match (
        g["gamma_kn_per_mps_mrad"].as_f64(),
        g["ci95_low_kn_per_mps_mrad"].as_f64(),
        g["ci95_high_kn_per_mps_mrad"].as_f64(),
    ) {
        (Some(v), Some(lo), Some(hi)) => format!("{v:.3} ({lo:.3}–{hi:.3})"),
        (Some(v), _, _) => format!("{v:.3}"),
        _ => "–".into(),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn pages_and_the_api_show_the_same_cached_statistics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let state = weldforce::api::test_state(&dir.path().join("n.db"))
        .await
        .expect("state");
    let token = weldforce::api::create_token(&state, Scope::Read)
        .await
        .expect("token");
    for (i, (id, line, n)) in [("num-a", 160.0, 400), ("num-b", 120.0, 250)]
        .into_iter()
        .enumerate()
    {
        let mut speeds = DEFAULT_SPEEDS_KMH.to_vec();
        speeds.push(line);
        common::synthetic::fill_section(&state.db, id, line, &speeds, n, 5 + i as u64)
            .await
            .expect("fill");
    }
    let router = weldforce::web::router(state.clone());

    // Page first: it computes and caches; the API then answers from that entry.
    let (status, _, page) = get(&router, "/dashboard/sections/num-a", &token).await;
    assert_eq!(status, 200, "{page}");
    let (status, cache, api) = get(&router, "/api/v1/sections/num-a/statistics", &token).await;
    assert_eq!(status, 200, "{api}");
    assert_eq!(
        cache.as_deref(),
        Some("hit"),
        "the API reuses the page's computation"
    );
    let st: Value = serde_json::from_str(&api).expect("json");
    let mean = st["inclination"]["summary"]["mean_mrad"]
        .as_f64()
        .expect("mean");
    assert_eq!(
        card(&page, "Mean max inclination"),
        format!("{mean:.2} mrad")
    );
    assert_eq!(card(&page, "Pooled γ (kN per m/s·mrad)"), gamma_text(&st));

    // The other way round for the network: the API computes, the overview reuses it.
    let (status, cache, api) = get(&router, "/api/v1/statistics", &token).await;
    assert_eq!((status, cache.as_deref()), (200, Some("miss")), "{api}");
    let net: Value = serde_json::from_str(&api).expect("json");
    let usage = weldforce::api::statistics::statistics_cache_usage(&state);
    let (status, _, overview) = get(&router, "/dashboard", &token).await;
    assert_eq!(status, 200, "{overview}");
    let mean = net["inclination"]["summary"]["mean_mrad"]
        .as_f64()
        .expect("mean");
    assert_eq!(
        card(&overview, "Mean max inclination"),
        format!("{mean:.2} mrad")
    );
    assert_eq!(
        card(&overview, "Pooled γ (kN per m/s·mrad)"),
        gamma_text(&net)
    );
    // The overview's per-section statistics: num-a was cached by its page, num-b is new.
    let after = weldforce::api::statistics::statistics_cache_usage(&state);
    assert_eq!(after.entries, usage.entries + 1, "{usage:?} -> {after:?}");
    let (_, cache, _) = get(&router, "/api/v1/sections/num-b/statistics", &token).await;
    assert_eq!(cache.as_deref(), Some("hit"));
}

/// The `<td>` texts of the first table row of `html` whose first cells are `first` (after the
/// tag, e.g. `["80", "forward"]`).
fn row_cells(html: &str, first: &[&str]) -> Option<Vec<String>> {
    for row in html.split("<tr>").skip(1) {
        let row = row.split("</tr>").next().unwrap_or("");
        let cells: Vec<String> = row
            .split("<td")
            .skip(1)
            .filter_map(|c| c.split_once('>').map(|(_, rest)| rest))
            .map(|c| c.split("</td>").next().unwrap_or("").to_string())
            .collect();
        if cells.len() >= first.len() && cells.iter().zip(first).all(|(c, f)| c == f) {
            return Some(cells);
        }
    }
    None
}

/// The weld page's cards show the numbers of its results table and of the API (issue 12: the
/// force-range card once read −206.3…401.2 kN off the plotted history while the table said
/// −208.1/403.4 kN), and its level and trend are the API's.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_weld_pages_cards_show_the_numbers_of_its_table_and_the_api() {
    let mut s = common::Live::start(|_| {}).await;
    let admin = s.admin();
    s.ok(
        "POST",
        "/api/v1/sections",
        &admin,
        Some(
            &serde_json::json!({"section_id": "cards", "name": "Cards", "line_speed_kmh": 160,
            "rail": "54E1"}),
        ),
    )
    .await;
    // Weld c-w0 measured twice a year apart (the second profile deeper), c-w1 once.
    let mut batch = common::json_batch("c", 2, 21);
    let mut again = batch["measurements"][0].clone();
    again["measurement_id"] = "c-0-again".into();
    again["measured_at"] = "2027-03-01T10:00:00Z".into();
    let deeper: Vec<Value> = again["heights_mm"]
        .as_array()
        .expect("heights")
        .iter()
        .map(|h| (1.4 * h.as_f64().expect("height")).into())
        .collect();
    again["heights_mm"] = deeper.into();
    batch["measurements"]
        .as_array_mut()
        .expect("array")
        .push(again);
    let r = s
        .ok(
            "POST",
            "/api/v1/sections/cards/measurements",
            &admin,
            Some(&batch),
        )
        .await;
    s.wait_job(r["job_id"].as_str().expect("job")).await;
    s.stop_workers().await;

    let api = s.get("/api/v1/sections/cards/welds/c-w0").await;
    assert_eq!(
        api["measurements"].as_array().map(Vec::len),
        Some(2),
        "{api}"
    );
    let page = s.text("/dashboard/sections/cards/welds/c-w0").await;
    let m = s.get("/api/v1/measurements/c-0-again").await;
    let line = m["results"]
        .as_array()
        .expect("results")
        .iter()
        .find(|r| r["speed_kmh"] == 160.0 && r["direction"] == "forward")
        .cloned()
        .expect("line-speed forward result");
    let (max, min) = (
        line["max_force_kn"].as_f64().expect("max"),
        line["min_force_kn"].as_f64().expect("min"),
    );
    let range = format!("{min:.1} … {max:.1} kN");
    assert_eq!(card(&page, "Force range at this speed"), range);
    let cells = row_cells(&page, &["160", "forward"]).expect("the table's line-speed row");
    assert_eq!(
        (cells[2].as_str(), cells[3].as_str()),
        (format!("{max:.1}").as_str(), format!("{min:.1}").as_str())
    );
    let qi = m["results"]
        .as_array()
        .expect("results")
        .iter()
        .filter(|r| r["speed_kmh"] == 160.0)
        .filter_map(|r| r["qi"].as_f64())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(card(&page, "QI at line speed"), format!("{qi:.2}"));
    // The level and the trend are the API's.
    let level = api["level"].as_str().expect("level");
    assert!(
        card(&page, "Level at line speed").contains(&format!(">{level}<")),
        "{level}"
    );
    let rate = api["trend"]["qi_rate_per_year"].as_f64().expect("a trend");
    assert_eq!(card(&page, "QI trend"), format!("{rate:+.3} per year"));
    for l in ["alert", "intervention", "immediate"] {
        if let Some(date) = api["trend"]["projected_level_dates"][l].as_str() {
            assert!(
                page.contains(&format!("data-level=\"{l}\">{date}<")),
                "{l} on {date}"
            );
        }
    }
    assert!(page.contains("id=\"trend\""), "the trend chart");
    // An older measurement: its own stored numbers, and the latest level named.
    let older = s
        .text("/dashboard/sections/cards/welds/c-w0?measurement_id=c-0")
        .await;
    let m0 = s.get("/api/v1/measurements/c-0").await;
    let r0 = m0["results"]
        .as_array()
        .expect("results")
        .iter()
        .find(|r| r["speed_kmh"] == 160.0 && r["direction"] == "forward")
        .cloned()
        .expect("result");
    assert_eq!(
        card(&older, "Force range at this speed"),
        format!(
            "{:.1} … {:.1} kN",
            r0["min_force_kn"].as_f64().expect("min"),
            r0["max_force_kn"].as_f64().expect("max")
        )
    );
    assert!(card(&older, "Level of this measurement").contains("latest"));
    // Measured once: no trend, said so.
    let once = s.text("/dashboard/sections/cards/welds/c-w1").await;
    assert!(
        once.contains("id=\"no-trend\""),
        "no trend for one measurement"
    );
}
