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
