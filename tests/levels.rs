//! Issue 12 over real HTTP on a real SQLite file: intervention levels (thresholds inclusive),
//! per-weld trends against hand-computed least squares, the maintenance list's `level`,
//! `sort=level` and `reaching_level` filters, its exports matching the filtered list, and the
//! 4xx answers of bad input.
//!
//! Profiles: 1 m records at 5 mm, heights 0 except a 40 mm wide dip in the middle; the QI and
//! every slope scale with the dip's depth, so a weld's QI is proportional to its depth.

mod common;

use common::{dip, Live};
use serde_json::{json, Value};

const LINE_KMH: f64 = 140.0;

fn item(weld: &str, at: &str, depth: f64) -> Value {
    json!({
        "measurement_id": format!("{weld}.{at}"),
        "weld_id": weld,
        "measured_at": format!("{at}T10:00:00Z"),
        "position_km": 1.0,
        "rail_side": "left",
        "sample_interval_mm": 5.0,
        "heights_mm": dip(depth),
    })
}

/// Days since 1970 of a YYYY-MM-DD date (the test's own arithmetic).
fn days(date: &str) -> f64 {
    let p: Vec<i64> = date.split('-').map(|x| x.parse().unwrap()).collect();
    let (y, m, d) = (p[0], p[1], p[2]);
    // Days from civil (Howard Hinnant's algorithm).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    (era * 146_097 + doe - 719_468) as f64
}

/// Least squares slope (per day) and the value at `t` of (day, value) points.
fn ls(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let tm = points.iter().map(|p| p.0).sum::<f64>() / n;
    let vm = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - tm) * (p.1 - vm)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - tm) * (p.0 - tm)).sum();
    (sxy / sxx, tm, vm)
}

async fn setup() -> (Live, Value) {
    let live = Live::start(|_| {}).await;
    live.ok(
        "POST",
        "/api/v1/sections",
        &live.admin(),
        Some(&json!({"section_id": "L1", "name": "Levels", "line_speed_kmh": LINE_KMH})),
    )
    .await;
    // A ladder of depths (one measurement each), a weld measured three times and growing, one
    // measured twice a year apart, and one ground in between (improving).
    let mut items: Vec<Value> = [0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.16, 0.20]
        .iter()
        .enumerate()
        .map(|(i, d)| item(&format!("ladder-{i}"), "2025-03-01", *d))
        .collect();
    items.push(item("grow3", "2024-03-01", 0.040));
    items.push(item("grow3", "2024-09-01", 0.044));
    items.push(item("grow3", "2025-03-01", 0.050));
    items.push(item("grow2", "2024-03-01", 0.040));
    items.push(item("grow2", "2025-03-01", 0.050));
    items.push(item("ground", "2024-03-01", 0.150));
    items.push(item("ground", "2025-03-01", 0.030));
    let r = live
        .ok(
            "POST",
            "/api/v1/sections/L1/measurements",
            &live.live.app.ingest,
            Some(&json!({ "measurements": items })),
        )
        .await;
    live.wait_job(r["job_id"].as_str().unwrap()).await;
    let list = live
        .get("/api/v1/sections/L1/welds?sort=weld_id&limit=1000")
        .await;
    (live, list)
}

fn by_id<'a>(list: &'a Value, weld: &str) -> &'a Value {
    list["items"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["weld_id"] == weld)
        .unwrap_or_else(|| panic!("{weld} not listed"))
}

fn level_of(qi: f64, (a, i, m): (f64, f64, f64)) -> &'static str {
    if qi >= m {
        "immediate"
    } else if qi >= i {
        "intervention"
    } else if qi >= a {
        "alert"
    } else {
        "ok"
    }
}

fn ids(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r["weld_id"].as_str().unwrap().to_string())
        .collect()
}

#[tokio::test]
async fn levels_trends_filters_and_exports() {
    let (live, list) = setup().await;
    let items = list["items"].as_array().unwrap();
    assert_eq!(items.len(), 11);
    assert_eq!(
        list["levels"],
        json!({"basis": "qi", "alert": 0.8, "intervention": 1.0, "immediate": 1.5})
    );
    // Every listed level is the QI's by the default thresholds; the ladder spans all four.
    let mut seen = std::collections::BTreeSet::new();
    for r in items {
        let qi = r["qi"].as_f64().unwrap();
        assert_eq!(r["level"], level_of(qi, (0.8, 1.0, 1.5)), "{r}");
        seen.insert(r["level"].as_str().unwrap().to_string());
    }
    assert_eq!(seen.len(), 4, "the ladder spans every level: {seen:?}");
    // A measurement's answer carries the same level.
    for r in items {
        let m = live
            .get(&format!(
                "/api/v1/measurements/{}",
                r["measurement_id"].as_str().unwrap()
            ))
            .await;
        assert_eq!(m["level"], r["level"], "{}", r["weld_id"]);
    }

    // Thresholds are inclusive: set the section's intervention exactly at ladder-4's QI.
    let q4 = by_id(&list, "ladder-4")["qi"].as_f64().unwrap();
    let q3 = by_id(&list, "ladder-3")["qi"].as_f64().unwrap();
    let q6 = by_id(&list, "ladder-6")["qi"].as_f64().unwrap();
    let patched = live
        .ok(
            "PATCH",
            "/api/v1/sections/L1",
            &live.admin(),
            Some(&json!({"levels": {"alert": q3, "intervention": q4, "immediate": q6}})),
        )
        .await;
    assert_eq!(
        patched["recompute_job_id"],
        Value::Null,
        "levels recompute nothing"
    );
    let l = live.get("/api/v1/sections/L1/welds?sort=weld_id").await;
    assert_eq!(by_id(&l, "ladder-4")["level"], "intervention");
    assert_eq!(by_id(&l, "ladder-3")["level"], "alert");
    assert_eq!(by_id(&l, "ladder-6")["level"], "immediate");
    assert_eq!(by_id(&l, "ladder-5")["level"], "intervention");
    // Back to the service's default.
    live.ok(
        "PATCH",
        "/api/v1/sections/L1",
        &live.admin(),
        Some(&json!({"levels": null})),
    )
    .await;

    // The level filter and the counts per level agree with the rows.
    let detail = live.get("/api/v1/sections/L1").await;
    assert_eq!(detail["levels"], Value::Null);
    for level in ["ok", "alert", "intervention", "immediate"] {
        let f = live
            .get(&format!(
                "/api/v1/sections/L1/welds?level={level}&limit=1000"
            ))
            .await;
        let want: Vec<String> = items
            .iter()
            .filter(|r| r["level"] == level)
            .map(|r| r["weld_id"].as_str().unwrap().to_string())
            .collect();
        let mut got = ids(&f["items"]);
        got.sort();
        assert_eq!(got, want, "level={level}");
        assert_eq!(detail["welds_per_level"][level], want.len(), "{level}");
    }
    let two = live
        .get("/api/v1/sections/L1/welds?level=intervention,immediate&limit=1000")
        .await;
    assert!(two["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["qi"].as_f64().unwrap() >= 1.0));
    // sort=-level: by level, then by QI, worst first.
    let s = live.get("/api/v1/sections/L1/welds?sort=-level").await;
    let qis: Vec<f64> = s["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["qi"].as_f64().unwrap())
        .collect();
    assert!(qis.windows(2).all(|w| w[0] >= w[1]), "{qis:?}");
    assert_eq!(s["sort"], "-level");

    // Trend of the weld measured three times, against the test's own least squares.
    let w = live.get("/api/v1/sections/L1/welds/grow3").await;
    let ms = w["measurements"].as_array().unwrap();
    assert_eq!(ms.len(), 3);
    let pts = |key: &str| -> Vec<(f64, f64)> {
        ms.iter()
            .map(|m| {
                (
                    days(&m["measured_at"].as_str().unwrap()[..10]) + 10.0 / 24.0,
                    m[key].as_f64().unwrap(),
                )
            })
            .collect()
    };
    let t = &w["trend"];
    for (key, rate) in [
        (
            "max_abs_inclination_25mm_mrad",
            "inclination_rate_mrad_per_year",
        ),
        ("max_abs_force_kn", "force_rate_kn_per_year"),
        ("qi", "qi_rate_per_year"),
    ] {
        let (slope, _, _) = ls(&pts(key));
        let got = t[rate].as_f64().unwrap();
        assert!(
            (got - slope * 365.25).abs() <= 1e-9 * got.abs().max(1.0),
            "{rate}: {got} vs {}",
            slope * 365.25
        );
    }
    let (slope, tm, vm) = ls(&pts("qi"));
    let current = ms[2]["qi"].as_f64().unwrap();
    for (level, threshold) in [("alert", 0.8), ("intervention", 1.0), ("immediate", 1.5)] {
        let got = &t["projected_level_dates"][level];
        if current >= threshold {
            assert_eq!(*got, Value::Null, "{level}: already there");
        } else {
            let day = tm + (threshold - vm) / slope;
            let got = days(got.as_str().unwrap());
            assert_eq!(got, day.floor(), "{level}: {day}");
        }
    }
    assert_eq!(w["level"], level_of(current, (0.8, 1.0, 1.5)));
    // Two measurements exactly 365 days apart at the same hour: the line through them.
    let w2 = live.get("/api/v1/sections/L1/welds/grow2").await;
    let m2 = w2["measurements"].as_array().unwrap();
    let (a, b) = (m2[0]["qi"].as_f64().unwrap(), m2[1]["qi"].as_f64().unwrap());
    let rate = w2["trend"]["qi_rate_per_year"].as_f64().unwrap();
    assert!((rate - (b - a) * 365.25 / 365.0).abs() < 1e-12, "{rate}");
    // Improving and single-measurement welds: no projection; one measurement: no rates.
    let g = live.get("/api/v1/sections/L1/welds/ground").await;
    assert!(g["trend"]["qi_rate_per_year"].as_f64().unwrap() < 0.0);
    assert_eq!(
        g["trend"]["projected_level_dates"],
        json!({"alert": null, "intervention": null, "immediate": null})
    );
    let one = live.get("/api/v1/sections/L1/welds/ladder-0").await;
    assert_eq!(one["trend"]["inclination_rate_mrad_per_year"], Value::Null);

    // reaching_level: the welds below intervention whose projected date is within the horizon.
    let all: Vec<(String, Value)> = {
        let mut v = Vec::new();
        for id in ids(&list["items"]) {
            let d = live.get(&format!("/api/v1/sections/L1/welds/{id}")).await;
            v.push((id, d));
        }
        v
    };
    for (as_of, within) in [
        ("2025-03-01", 365.0),
        ("2024-01-01", 30.0),
        ("2030-01-01", 3650.0),
    ] {
        let until = days(as_of) + within;
        let mut want: Vec<String> = all
            .iter()
            .filter(|(_, d)| {
                d["trend"]["projected_level_dates"]["intervention"]
                    .as_str()
                    .is_some_and(|s| days(s) <= until)
            })
            .map(|(id, _)| id.clone())
            .collect();
        want.sort();
        let f = live
            .get(&format!(
                "/api/v1/sections/L1/welds?reaching_level=intervention&within_days={within}&as_of={as_of}&sort=weld_id"
            ))
            .await;
        assert_eq!(ids(&f["items"]), want, "as_of {as_of} +{within}");
        for r in f["items"].as_array().unwrap() {
            assert!(r["reaching_level_date"].is_string(), "{r}");
            assert_ne!(r["level"], "intervention");
        }
    }
    let grow = live
        .get("/api/v1/sections/L1/welds?reaching_level=intervention&within_days=3650&as_of=2025-03-01")
        .await;
    assert!(ids(&grow["items"]).contains(&"grow3".to_string()), "{grow}");

    // The exports hold exactly the filtered list, in its order, every page.
    let query = "level=ok,alert&sort=-qi";
    let mut paged = Vec::new();
    let mut cursor = String::new();
    loop {
        let p = live
            .get(&format!(
                "/api/v1/sections/L1/welds?{query}&limit=2{cursor}"
            ))
            .await;
        paged.extend(ids(&p["items"]));
        match p["next_cursor"].as_str() {
            Some(c) => cursor = format!("&cursor={c}"),
            None => break,
        }
    }
    assert!(paged.len() >= 3, "{paged:?}");
    let json_export: Value = serde_json::from_str(
        &live
            .text(&format!("/api/v1/sections/L1/welds.json?{query}"))
            .await,
    )
    .unwrap();
    assert_eq!(ids(&json_export), paged);
    let csv = live
        .text(&format!("/api/v1/sections/L1/welds.csv?{query}"))
        .await;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[1], "weld_id");
    let level_col = header.iter().position(|h| *h == "level").unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let csv_ids: Vec<String> = rows.iter().map(|r| r[1].to_string()).collect();
    assert_eq!(csv_ids, paged);
    assert!(rows.iter().all(|r| ["ok", "alert"].contains(&r[level_col])));
    // A filter that selects nothing: the header alone / an empty array.
    let none = live.text("/api/v1/sections/L1/welds.json?qi_gt=1000").await;
    assert_eq!(serde_json::from_str::<Value>(&none).unwrap(), json!([]));
}

#[tokio::test]
async fn bad_level_input_is_a_4xx_naming_the_field() {
    let live = Live::start(|_| {}).await;
    live.ok(
        "POST",
        "/api/v1/sections",
        &live.admin(),
        Some(&json!({"section_id": "B1", "name": "B", "line_speed_kmh": LINE_KMH})),
    )
    .await;
    let token = live.read();
    for (query, field) in [
        ("level=urgent", "level"),
        ("level=,", "level"),
        ("reaching_level=ok", "reaching_level"),
        ("reaching_level=soon", "reaching_level"),
        ("within_days=30", "reaching_level"),
        ("reaching_level=alert&within_days=0", "within_days"),
        ("reaching_level=alert&as_of=2025-02-30", "as_of"),
        ("reaching_level=alert&as_of=yesterday", "as_of"),
        ("sort=-urgency", "sort"),
    ] {
        let r = live
            .raw(
                "GET",
                &format!("/api/v1/sections/B1/welds?{query}"),
                &token,
                None,
            )
            .await;
        assert_eq!(
            r.status,
            422,
            "{query}: {}",
            String::from_utf8_lossy(&r.body)
        );
        let body = String::from_utf8_lossy(&r.body).to_string();
        assert!(body.contains(field), "{query}: {body}");
    }
    let r = live
        .raw("GET", "/api/v1/sections/B1/welds.csv?limit=5", &token, None)
        .await;
    assert_eq!(r.status, 422);
    let r = live
        .raw("GET", "/api/v1/sections/B1/welds/nope", &token, None)
        .await;
    assert_eq!(r.status, 404);
    let r = live
        .raw("GET", "/api/v1/sections/NOPE/welds.json", &token, None)
        .await;
    assert_eq!(r.status, 404);
    for levels in [
        json!({"alert": 1.2}),
        json!({"basis": "force"}),
        json!({"alert": 0.5, "intervention": 0.4}),
        json!({"alert": -1}),
        json!({"urgent": 2}),
        json!("qi"),
    ] {
        let r = live
            .raw(
                "PATCH",
                "/api/v1/sections/B1",
                &live.admin(),
                Some(&json!({ "levels": levels })),
            )
            .await;
        assert_eq!(r.status, 422, "{levels}");
        assert!(
            String::from_utf8_lossy(&r.body).contains("levels"),
            "{levels}"
        );
    }
    // Nothing stored changed; a valid scheme on the DAF basis is kept as given.
    let s = live.get("/api/v1/sections/B1").await;
    assert_eq!(s["levels"], Value::Null);
    let p = live
        .ok(
            "PATCH",
            "/api/v1/sections/B1",
            &live.admin(),
            Some(&json!({"levels": {"basis": "daf", "immediate": 3.0}})),
        )
        .await;
    assert_eq!(
        p["levels"],
        json!({"basis": "daf", "alert": 1.5, "intervention": 2.0, "immediate": 3.0})
    );
    let l = live.get("/api/v1/sections/B1/welds?sort=-level").await;
    assert_eq!(l["levels"]["basis"], "daf");
}
