//! `GET /api/v1/forecast` with honest uncertainty (issue 13), over real HTTP: synthetic welds
//! on two rail profiles uploaded through the API and computed by the real engine, then the
//! forecast with the welds' scatter about the regression checked against an independent
//! computation from the forces read back through the export, the bootstrap's seeding, the
//! per-profile γ, the populations and the bad parameters; and the dashboard's forecast table
//! against the API's answer to the same request. Every answer is checked against openapi.yaml.

mod common;

use common::Live;
use serde_json::{json, Value};
use std::collections::HashMap;

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// `n` synthetic welds with Table 2's inclination distribution (mean 3.75 mrad, CoV 0.72).
fn batch(prefix: &str, n: usize, seed: u64) -> Value {
    let mut g = weldforce::synth::WeldGenerator::with_distribution(seed, 3.75, 0.72);
    let items: Vec<Value> = (0..n)
        .map(|i| {
            let p = g.next_profile();
            json!({
                "measurement_id": format!("{prefix}-{i}"),
                "weld_id": format!("{prefix}-w{i}"),
                "measured_at": "2026-03-01T10:00:00Z",
                "position_km": i as f64 * 0.05,
                "rail_side": "left",
                "sample_interval_mm": p.dx_mm,
                "heights_mm": p.z_mm,
            })
        })
        .collect();
    json!({ "measurements": items })
}

/// Sections (id, line speed, rail, welds): two 40-weld sections of either rail and a small one.
const SECTIONS: [(&str, f64, &str, usize); 3] = [
    ("east", 140.0, "54E1", 40),
    ("west", 100.0, "60E1", 40),
    ("spur", 160.0, "54E1", 10),
];

/// A live service with the sections of [`SECTIONS`] uploaded and computed.
async fn network() -> Live {
    let s = Live::start(|_| {}).await;
    let admin = s.admin();
    let ingest = s.live.app.ingest.clone();
    for (k, (id, line, rail, n)) in SECTIONS.iter().enumerate() {
        s.ok(
            "POST",
            "/api/v1/sections",
            &admin,
            Some(&json!({"section_id": id, "name": id, "line_speed_kmh": line, "rail": rail})),
        )
        .await;
        let r = s
            .ok(
                "POST",
                &format!("/api/v1/sections/{id}/measurements"),
                &ingest,
                Some(&batch(id, *n, 130 + k as u64)),
            )
            .await;
        s.wait_job(r["job_id"].as_str().expect("job id")).await;
    }
    s
}

/// One weld's θ and forward forces per speed, read back through the export.
#[derive(Default, Clone)]
struct Weld {
    rail: String,
    theta: f64,
    forward: HashMap<u64, f64>,
}

async fn welds(s: &Live) -> Vec<Weld> {
    let rows = s.get("/api/v1/export/welds.json").await;
    let mut by: HashMap<(String, String), Weld> = HashMap::new();
    for r in rows.as_array().expect("rows") {
        let key = (
            r["section_id"].as_str().unwrap().to_string(),
            r["weld_id"].as_str().unwrap().to_string(),
        );
        let w = by.entry(key).or_default();
        w.rail = r["rail"].as_str().unwrap().to_string();
        w.theta = f(&r["max_abs_inclination_mrad"]);
        if let (Some(v), Some(force)) = (
            r["speed_kmh"].as_f64(),
            r["forward_max_abs_force_kn"].as_f64(),
        ) {
            w.forward.insert(v.to_bits(), force);
        }
    }
    by.into_values().collect()
}

/// Independently of the service: γ̂ (line through the origin of F on V·θ over every forward
/// point) and, per speed with at least 30 residuals, the mean and variance (n − 1) of
/// ln F − ln(γ̂·V·θ).
fn reference(welds: &[&Weld]) -> (f64, Vec<(f64, usize, f64, f64)>) {
    let (mut num, mut den) = (0.0, 0.0);
    let mut speeds: Vec<f64> = Vec::new();
    for w in welds {
        for (bits, force) in &w.forward {
            let v = f64::from_bits(*bits);
            let x = v / 3.6 * w.theta;
            num += x * force;
            den += x * x;
            if !speeds.contains(&v) {
                speeds.push(v);
            }
        }
    }
    let gamma = num / den;
    speeds.sort_by(f64::total_cmp);
    let mut per_speed = Vec::new();
    for v in speeds {
        let r: Vec<f64> = welds
            .iter()
            .filter_map(|w| {
                let force = w.forward.get(&v.to_bits())?;
                Some(force.ln() - (gamma * v / 3.6 * w.theta).ln())
            })
            .collect();
        if r.len() < 30 {
            continue;
        }
        let m = r.iter().sum::<f64>() / r.len() as f64;
        let var = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
        per_speed.push((v, r.len(), m, var));
    }
    (gamma, per_speed)
}

/// m_V, s_V², welds and the speeds used at `v`: linear between population speeds, held beyond.
fn interpolate(per_speed: &[(f64, usize, f64, f64)], v: f64) -> (f64, f64, usize, Vec<f64>) {
    let first = per_speed.first().unwrap();
    let last = per_speed.last().unwrap();
    if v <= first.0 {
        return (first.2, first.3, first.1, vec![first.0]);
    }
    if v >= last.0 {
        return (last.2, last.3, last.1, vec![last.0]);
    }
    if let Some(p) = per_speed.iter().find(|p| p.0 == v) {
        return (p.2, p.3, p.1, vec![p.0]);
    }
    let hi = per_speed.iter().position(|p| p.0 > v).unwrap();
    let (a, b) = (&per_speed[hi - 1], &per_speed[hi]);
    let w = (v - a.0) / (b.0 - a.0);
    (
        (1.0 - w) * a.2 + w * b.2,
        (1.0 - w) * a.3 + w * b.3,
        a.1.min(b.1),
        vec![a.0, b.0],
    )
}

/// The with-scatter forecast of `answer` against the reference at every speed, for θ of
/// Table 2 (mean 3.75 mrad, CoV 0.72) and γ = `gamma`.
fn check_with_scatter(answer: &Value, per_speed: &[(f64, usize, f64, f64)], gamma: f64) {
    let s2t = (1.0f64 + 0.72 * 0.72).ln();
    let mu_t = 3.75f64.ln() - s2t / 2.0;
    let normal = statrs::distribution::Normal::standard();
    for sp in answer["speeds"].as_array().unwrap() {
        let v = f(&sp["speed_kmh"]);
        let w = &sp["force_with_scatter"];
        let (m, var, n, used) = interpolate(per_speed, v);
        let mu = mu_t + (gamma * v / 3.6).ln() + m;
        let sigma = (s2t + var).sqrt();
        // The service reads the forces as f32 samples: agreement to about 1e-7.
        assert!(
            (f(&w["mu_ln_kn"]) - mu).abs() < 1e-5,
            "{v} km/h: {w} vs μ {mu}"
        );
        assert!((f(&w["sigma_ln"]) - sigma).abs() < 1e-5, "{v} km/h σ");
        assert!((f(&w["log_residual_mean"]) - m).abs() < 1e-5);
        assert!((f(&w["log_residual_sd"]) - var.sqrt()).abs() < 1e-5);
        assert_eq!(w["residual_welds"], n, "{v} km/h");
        let got: Vec<f64> = w["residual_speeds_kmh"]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .collect();
        assert_eq!(got, used, "{v} km/h");
        let mean = (mu + sigma * sigma / 2.0).exp();
        assert!((f(&w["mean_kn"]) - mean).abs() < 1e-4 * mean);
        let sd = mean * (sigma * sigma).exp_m1().sqrt();
        assert!((f(&w["sd_kn"]) - sd).abs() < 1e-4 * sd);
        use statrs::distribution::ContinuousCDF;
        let p = 1.0 - normal.cdf((f(&answer["threshold_kn"]).ln() - mu) / sigma);
        assert!((f(&w["probability_above_threshold"]) - p).abs() < 1e-5);
        assert!((f(&w["expected_welds_above_threshold"]) - 1000.0 * p).abs() < 1e-2);
        // The scatter widens the paper algebra's distribution.
        assert!(f(&w["sigma_ln"]) > f(&sp["force"]["sigma_ln"]));
    }
}

const Q: &str =
    "mean_inclination_mrad=3.75&cov_inclination=0.72&speeds_kmh=20,40,120,140,150,250,380&welds=1000&threshold_kn=25";

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_forecast_with_scatter_is_the_independent_computation_and_the_bootstrap_is_seeded() {
    let s = network().await;
    let all = welds(&s).await;
    assert_eq!(all.len(), 90);
    let refs: Vec<&Weld> = all.iter().collect();
    let (gamma, per_speed) = reference(&refs);
    let speeds: Vec<f64> = per_speed.iter().map(|p| p.0).collect();
    // 160 km/h has only the spur's 10 welds: it joins the line, not the scatter.
    assert_eq!(speeds, vec![40.0, 80.0, 100.0, 140.0, 200.0, 300.0]);

    let fc = s.get(&format!("/api/v1/forecast?{Q}")).await;
    assert_eq!(fc["gamma_source"], "network_pooled_fit");
    assert!((f(&fc["gamma_kn_per_mps_mrad"]) - gamma).abs() < 1e-9 * gamma);
    let st = s.get("/api/v1/statistics").await;
    assert_eq!(
        fc["gamma_kn_per_mps_mrad"],
        st["pooled_gamma"]["forward"]["all_points"]["gamma_kn_per_mps_mrad"]
    );
    assert_eq!(
        fc["population"],
        json!({"scope": "network", "section_id": null, "rail_profile": null, "welds_with_results": 90})
    );
    assert_eq!(fc["network_welds_with_results"], 90);
    check_with_scatter(&fc, &per_speed, gamma);
    assert!(fc["methods"]["force"]
        .as_str()
        .unwrap()
        .contains("Section 8 algebra"));
    assert!(fc["methods"]["bootstrap"]
        .as_str()
        .unwrap()
        .contains("200 resamples"));

    // The default bootstrap: 200 resamples, seed 1; γ's interval around γ̂, every speed's
    // exceedance interval around its point value.
    let gb = &fc["gamma_bootstrap"];
    assert_eq!(
        (gb["resamples"].as_u64(), gb["seed"].as_u64()),
        (Some(200), Some(1))
    );
    assert_eq!(gb["gamma_kn_per_mps_mrad"], fc["gamma_kn_per_mps_mrad"]);
    let (lo, hi) = (
        f(&gb["gamma_ci95_low_kn_per_mps_mrad"]),
        f(&gb["gamma_ci95_high_kn_per_mps_mrad"]),
    );
    assert!(
        lo < gamma && gamma < hi && hi - lo < 0.3 * gamma,
        "{lo} {gamma} {hi}"
    );
    for sp in fc["speeds"].as_array().unwrap() {
        let p = f(&sp["force_with_scatter"]["probability_above_threshold"]);
        let b = &sp["bootstrap"];
        let (plo, phi) = (
            f(&b["probability_above_threshold_ci95_low"]),
            f(&b["probability_above_threshold_ci95_high"]),
        );
        assert!(plo <= p && p <= phi, "{}: {plo} {p} {phi}", sp["speed_kmh"]);
    }

    // Seeded: the same seed gives the same intervals, another seed others; 0 resamples none.
    let again = s.get(&format!("/api/v1/forecast?{Q}&seed=1")).await;
    assert_eq!(again, fc);
    let other = s.get(&format!("/api/v1/forecast?{Q}&seed=2")).await;
    assert_ne!(other["gamma_bootstrap"], fc["gamma_bootstrap"]);
    assert_ne!(
        other["speeds"][1]["bootstrap"],
        fc["speeds"][1]["bootstrap"]
    );
    assert_eq!(
        other["speeds"][1]["force_with_scatter"],
        fc["speeds"][1]["force_with_scatter"]
    );
    let more = s
        .get(&format!(
            "/api/v1/forecast?{Q}&bootstrap_resamples=500&seed=7"
        ))
        .await;
    assert_eq!(more["gamma_bootstrap"]["resamples"], 500);
    assert_eq!(more["gamma_bootstrap"]["seed"], 7);
    let none = s
        .get(&format!("/api/v1/forecast?{Q}&bootstrap_resamples=0"))
        .await;
    assert_eq!(none["gamma_bootstrap"], Value::Null);
    for (a, b) in none["speeds"]
        .as_array()
        .unwrap()
        .iter()
        .zip(fc["speeds"].as_array().unwrap())
    {
        assert_eq!(a["bootstrap"], Value::Null);
        assert_eq!(a["force_with_scatter"], b["force_with_scatter"]);
        assert_eq!(a["force"], b["force"], "the paper algebra is untouched");
    }

    // Two rail profiles: one γ each, the independent fit of its welds, with its interval.
    let by = fc["gamma_by_rail_profile"].as_array().unwrap();
    assert_eq!(by.len(), 2, "{by:?}");
    for (entry, rail, n) in [(&by[0], "54E1", 50), (&by[1], "60E1", 40)] {
        assert_eq!(entry["rail_profile"], rail);
        assert_eq!(entry["welds_with_results"], n);
        let mine: Vec<&Weld> = all.iter().filter(|w| w.rail == rail).collect();
        let (g, _) = reference(&mine);
        assert!((f(&entry["gamma_kn_per_mps_mrad"]) - g).abs() < 1e-9 * g);
        let (lo, hi) = (
            f(&entry["gamma_ci95_low_kn_per_mps_mrad"]),
            f(&entry["gamma_ci95_high_kn_per_mps_mrad"]),
        );
        assert!(lo < g && g < hi, "{rail}: {lo} {g} {hi}");
    }
    for e in none["gamma_by_rail_profile"].as_array().unwrap() {
        assert_eq!(e["gamma_ci95_low_kn_per_mps_mrad"], Value::Null);
    }

    // One rail profile as the population: its own γ and scatter.
    let west: Vec<&Weld> = all.iter().filter(|w| w.rail == "60E1").collect();
    let (g60, per60) = reference(&west);
    let r60 = s
        .get(&format!("/api/v1/forecast?{Q}&rail_profile=60E1"))
        .await;
    assert_eq!(r60["gamma_source"], "population_pooled_fit");
    assert_eq!(
        r60["population"],
        json!({"scope": "rail_profile", "section_id": null, "rail_profile": "60E1", "welds_with_results": 40})
    );
    assert_eq!(r60["network_welds_with_results"], 90);
    assert!((f(&r60["gamma_kn_per_mps_mrad"]) - g60).abs() < 1e-9 * g60);
    assert_eq!(r60["gamma_by_rail_profile"], json!([]));
    check_with_scatter(&r60, &per60, g60);
    // A request's γ is used in the scatter forecast too (residuals still about γ̂).
    let given = s
        .get(&format!(
            "/api/v1/forecast?{Q}&rail_profile=60E1&gamma=0.25"
        ))
        .await;
    assert_eq!(given["gamma_source"], "request");
    check_with_scatter(&given, &per60, 0.25);

    // One section.
    let east: Vec<&Weld> = all
        .iter()
        .filter(|w| w.rail == "54E1" && w.forward.len() == 5)
        .collect();
    assert_eq!(east.len(), 40, "east: 5 speeds (140 is its line speed)");
    let (ge, pere) = reference(&east);
    let sec = s
        .get(&format!("/api/v1/forecast?{Q}&section_id=east"))
        .await;
    assert_eq!(sec["population"]["scope"], "section");
    assert_eq!(sec["population"]["section_id"], "east");
    assert!((f(&sec["gamma_kn_per_mps_mrad"]) - ge).abs() < 1e-9 * ge);
    check_with_scatter(&sec, &pere, ge);
    assert_eq!(sec["gamma_by_rail_profile"], json!([]));

    // Too few welds for its own γ: the paper's, and no scatter or bootstrap.
    let spur = s
        .get(&format!("/api/v1/forecast?{Q}&section_id=spur"))
        .await;
    assert_eq!(spur["gamma_source"], "paper_default");
    assert_eq!(spur["population"]["welds_with_results"], 10);
    assert_eq!(spur["gamma_bootstrap"], Value::Null);
    for sp in spur["speeds"].as_array().unwrap() {
        assert_eq!(sp["force_with_scatter"], Value::Null);
        assert_eq!(sp["bootstrap"], Value::Null);
    }
    assert!(spur["methods"]["force_with_scatter"]
        .as_str()
        .unwrap()
        .contains("not available"));

    // Bad parameters: 422 problem+json naming the field; an unknown section 404.
    let read = s.read();
    for (q, field) in [
        ("bootstrap_resamples=2001", "bootstrap_resamples"),
        ("bootstrap_resamples=-1", "bootstrap_resamples"),
        ("bootstrap_resamples=1.5", "bootstrap_resamples"),
        ("seed=-1", "seed"),
        ("seed=abc", "seed"),
        ("seed=18446744073709551616", "seed"),
        ("rail_profile=S49", "rail_profile"),
        ("rail_profile=54E1&section_id=east", "rail_profile"),
        ("section_id=bad%20id", "section_id"),
    ] {
        let r = s
            .raw(
                "GET",
                &format!("/api/v1/forecast?mean_inclination_mrad=3.75&{q}"),
                &read,
                None,
            )
            .await;
        assert_eq!(r.status, 422, "{q}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.header("content-type"), Some("application/problem+json"));
        assert_eq!(r.json()["errors"][0]["field"], field, "{q}");
    }
    let r = s
        .raw(
            "GET",
            "/api/v1/forecast?mean_inclination_mrad=3.75&section_id=nope",
            &read,
            None,
        )
        .await;
    assert_eq!(r.status, 404);
    assert!(r.json()["detail"].as_str().unwrap().contains("nope"));
    // The largest seed is a seed.
    s.get("/api/v1/forecast?mean_inclination_mrad=3.75&seed=18446744073709551615&bootstrap_resamples=2000")
        .await;
}

/// `p` as the dashboard prints a probability: three significant digits.
fn prob(p: f64) -> String {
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

/// The `<td>` texts of the forecast table's row of `speed`.
fn forecast_row(html: &str, speed: &str) -> Vec<String> {
    let key = format!("<tr data-speed=\"{speed}\">");
    let at = html
        .find(&key)
        .unwrap_or_else(|| panic!("no forecast row for {speed}"));
    let row = html[at..].split("</tr>").next().unwrap();
    row.split("<td")
        .skip(1)
        .filter_map(|c| c.split_once('>').map(|(_, rest)| rest))
        .map(|c| c.split("</td>").next().unwrap_or("").to_string())
        .collect()
}

/// The dashboard's forecast table shows the API's numbers for the same request, and says
/// which of the three methods each column is.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_dashboard_forecast_shows_the_apis_three_methods() {
    let s = network().await;
    let html = s.text("/dashboard").await;
    // The overview forecasts from the network's own inclination mean and sd, at the configured
    // speeds and every line speed, for the network's welds.
    let st = s.get("/api/v1/statistics").await;
    let mean = f(&st["inclination"]["summary"]["mean_mrad"]);
    let sd = f(&st["inclination"]["summary"]["sd_mrad"]);
    let fc = s
        .get(&format!(
            "/api/v1/forecast?mean_inclination_mrad={mean}&sd_inclination_mrad={sd}\
             &speeds_kmh=40,80,100,140,160,200,300&welds=90"
        ))
        .await;
    for label in [
        "paper Section 8 algebra",
        "With the welds&#39; scatter about the regression",
        "bootstrap 95 % interval over welds, 200 resamples, seed 1",
    ] {
        assert!(
            html.contains(label) || html.contains(&label.replace("&#39;", "'")),
            "'{label}' on the page"
        );
    }
    for sp in fc["speeds"].as_array().unwrap() {
        let v = format!("{:.0}", f(&sp["speed_kmh"]));
        let cells = forecast_row(&html, &v);
        let w = &sp["force_with_scatter"];
        let b = &sp["bootstrap"];
        let expected = vec![
            v.clone(),
            format!("{:.1}", f(&w["mean_kn"])),
            format!("{:.1}", f(&w["sd_kn"])),
            format!("{:.1}", f(&w["p95_kn"])),
            prob(f(&w["probability_above_threshold"])),
            format!(
                "{}–{}",
                prob(f(&b["probability_above_threshold_ci95_low"])),
                prob(f(&b["probability_above_threshold_ci95_high"]))
            ),
            format!("{:.1}", f(&w["expected_welds_above_threshold"])),
            format!("{:.1}", f(&sp["force"]["mean_kn"])),
            format!("{:.1}", f(&sp["force"]["sd_kn"])),
        ];
        assert_eq!(&cells[..9], &expected[..], "{v} km/h");
    }
    let gb = &fc["gamma_bootstrap"];
    assert!(html.contains(&format!(
        "γ of the network: {:.3} ({:.3}–{:.3}) kN per (m/s·mrad)",
        f(&gb["gamma_kn_per_mps_mrad"]),
        f(&gb["gamma_ci95_low_kn_per_mps_mrad"]),
        f(&gb["gamma_ci95_high_kn_per_mps_mrad"])
    )));
    for e in fc["gamma_by_rail_profile"].as_array().unwrap() {
        let text = format!(
            "{} {:.3} ({:.3}–{:.3}) ({} welds)",
            e["rail_profile"].as_str().unwrap(),
            f(&e["gamma_kn_per_mps_mrad"]),
            f(&e["gamma_ci95_low_kn_per_mps_mrad"]),
            f(&e["gamma_ci95_high_kn_per_mps_mrad"]),
            e["welds_with_results"]
        );
        assert!(html.contains(&text), "'{text}' on the page");
    }
}
