//! The section page's maintenance list is the API's list (issue 12): for the same query
//! string the dashboard's table lists the same welds in the same order as
//! `GET /api/v1/sections/{id}/welds`, its form's repeated `level` checkboxes mean the API's
//! comma list, its sort headers and paging links lead to the API's sorts and pages, its export
//! links give exactly the listed welds, and a bad parameter is a 400 page, never a 500.

mod common;

use serde_json::Value;
use weldforce::store::tokens::Scope;

const SECTION: &str = "maint";

async fn get(router: &axum::Router, path: &str, token: &str) -> (u16, String) {
    let (status, _, body) = common::synthetic::bearer_get(router, path, token).await;
    (status, String::from_utf8_lossy(&body).into_owned())
}

/// The link path without its fragment.
fn path_of(href: &str) -> &str {
    href.split('#').next().unwrap_or(href)
}

async fn api_welds(router: &axum::Router, token: &str, query: &str) -> (Vec<String>, Value) {
    let (status, body) = get(
        router,
        &format!("/api/v1/sections/{SECTION}/welds?{query}"),
        token,
    )
    .await;
    assert_eq!(status, 200, "API {query}: {body}");
    let v: Value = serde_json::from_str(&body).expect("json");
    let ids = v["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|r| r["weld_id"].as_str().expect("id").to_string())
        .collect();
    (ids, v)
}

#[tokio::test(flavor = "multi_thread")]
async fn the_filtered_table_is_the_api_list_and_the_export_has_exactly_its_welds() {
    let dir = tempfile::tempdir().expect("tempdir");
    let state = weldforce::api::test_state(&dir.path().join("m.db"))
        .await
        .expect("state");
    let token = weldforce::api::create_token(&state, Scope::Read)
        .await
        .expect("token");
    // 40 welds (one page of the dashboard's 50), every tenth measured twice a month apart.
    common::synthetic::fill_section(&state.db, SECTION, 120.0, &[120.0], 40, 11)
        .await
        .expect("fill");
    let router = weldforce::web::router(state.clone());
    let page = |q: &str| format!("/dashboard/sections/{SECTION}?{q}");

    // The same query string, the same welds in the same order.
    let queries = [
        "",
        "sort=qi",
        "sort=-level&level=alert,intervention",
        "level=immediate&contact_loss=true",
        "qi_gt=1.2&force_gt_kn=150&sort=weld_id",
        "warnings=false&sort=-daf",
        "reaching_level=intervention&within_days=365&as_of=2026-01-01",
        "reaching_level=alert&within_days=3650&as_of=2025-06-01&sort=position_km",
    ];
    let mut nonempty = 0;
    for q in queries {
        let (status, html) = get(&router, &page(q), &token).await;
        assert_eq!(status, 200, "{q}: {html}");
        let (api, _) = api_welds(&router, &token, q).await;
        assert_eq!(
            common::table_welds(&html),
            api,
            "dashboard and API for '{q}'"
        );
        nonempty += usize::from(!api.is_empty());
    }
    assert!(nonempty >= 6, "the filters select something: {nonempty}");

    // What the form submits (a checkbox per level, empty fields) is the API's comma list.
    let (_, html) = get(
        &router,
        &page("level=alert&level=intervention&qi_gt=&force_gt_kn=&contact_loss=&reaching_level="),
        &token,
    )
    .await;
    let (api, _) = api_welds(&router, &token, "level=alert,intervention").await;
    assert!(!api.is_empty());
    assert_eq!(common::table_welds(&html), api);
    // The export links carry exactly the filters, normalised, and no paging.
    let csv_href = common::href_with(&html, "id=\"export-csv\"").expect("CSV link");
    assert_eq!(
        csv_href,
        format!("/api/v1/sections/{SECTION}/welds.csv?level=alert%2Cintervention")
    );

    // Sort headers: the first click sorts descending by QI, the next one ascending.
    let (_, html) = get(&router, &page("level=alert,intervention,immediate"), &token).await;
    let by_qi = common::href_with(&html, "data-sort=\"qi\"").expect("QI header");
    assert!(
        by_qi.contains("sort=-qi") && by_qi.contains("level="),
        "{by_qi}"
    );
    let (_, sorted) = get(&router, path_of(&by_qi), &token).await;
    let (api, _) = api_welds(
        &router,
        &token,
        "level=alert,intervention,immediate&sort=-qi",
    )
    .await;
    assert_eq!(common::table_welds(&sorted), api);
    assert!(sorted.contains("aria-sort=\"descending\""));
    let back = common::href_with(&sorted, "data-sort=\"qi\"").expect("QI header");
    assert!(
        back.contains("sort=qi") && !back.contains("sort=-qi"),
        "{back}"
    );

    // Paging: the next link carries the API's cursor; the first-page link drops it.
    let (_, first) = get(&router, &page("limit=7&sort=weld_id"), &token).await;
    let (api, v) = api_welds(&router, &token, "limit=7&sort=weld_id").await;
    assert_eq!(common::table_welds(&first), api);
    let next = common::href_with(&first, "rel=\"next\"").expect("next link");
    let cursor = v["next_cursor"].as_str().expect("cursor");
    assert!(next.contains(&format!("cursor={cursor}")), "{next}");
    let (_, second) = get(&router, path_of(&next), &token).await;
    let (api2, _) = api_welds(
        &router,
        &token,
        &format!("limit=7&sort=weld_id&cursor={cursor}"),
    )
    .await;
    assert_eq!(common::table_welds(&second), api2);
    assert!(
        second.contains("<td>8</td>"),
        "rows numbered on from page 1"
    );
    let back = common::href_with(&second, "rel=\"first\"").expect("first link");
    assert!(!back.contains("cursor="), "{back}");

    // The export of a filtered list has exactly the listed welds, in order, and no more.
    let q = "level=intervention,immediate&sort=qi";
    let (_, html) = get(&router, &page(q), &token).await;
    let listed = common::table_welds(&html);
    assert!(listed.len() > 2, "{listed:?}");
    let csv_href = common::href_with(&html, "id=\"export-csv\"").expect("CSV link");
    let (status, csv) = get(&router, &csv_href, &token).await;
    assert_eq!(status, 200, "{csv}");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "weld_id")
        .expect("weld_id");
    let exported: Vec<String> = lines
        .map(|l| l.split(',').nth(col).expect("field").to_string())
        .collect();
    assert_eq!(exported, listed);
    let json_href = common::href_with(&html, "id=\"export-json\"").expect("JSON link");
    let (status, json) = get(&router, &json_href, &token).await;
    assert_eq!(status, 200);
    let v: Value = serde_json::from_str(&json).expect("json");
    let ids: Vec<&str> = v
        .as_array()
        .expect("array")
        .iter()
        .filter_map(|r| r["weld_id"].as_str())
        .collect();
    assert_eq!(ids, listed);

    // Level counts on the cards link to the list of that level, with that many rows.
    let (_, html) = get(&router, &format!("/dashboard/sections/{SECTION}"), &token).await;
    for level in ["ok", "alert", "intervention", "immediate"] {
        let key = format!("href=\"/dashboard/sections/{SECTION}?level={level}#maintenance\">");
        let at = html.find(&key).unwrap_or_else(|| panic!("card of {level}")) + key.len();
        let n: usize = html[at..]
            .split('<')
            .next()
            .and_then(|n| n.trim().parse().ok())
            .expect("count");
        let (api, _) = api_welds(&router, &token, &format!("level={level}")).await;
        assert_eq!(n, api.len(), "{level}");
    }

    // Bad parameters: the dashboard's 400 page, never a 500.
    for bad in [
        "level=urgent",
        "colour=red",
        "cursor=zzz",
        "within_days=30",
        "sort=nope",
        "qi_gt=high",
        "reaching_level=ok",
        "limit=0",
    ] {
        let (status, html) = get(&router, &page(bad), &token).await;
        assert_eq!(status, 400, "{bad}: {html}");
        assert!(html.contains("<h1>Bad request</h1>"), "{bad}: {html}");
    }
}
