//! Honest record ends (issue 10) at the edges: the smoothed signal exists only where the whole
//! running-average window lies inside the record, `compute` says how many samples that left, a
//! record too short for the window is the caller's error (CLI exit 2, API 422), and the
//! history's geometry leaves the smoothed heights empty where the window does not fit.

mod common;

use common::App;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn weldforce(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_weldforce"))
        .args(args)
        .output()
        .expect("the weldforce binary runs")
}

/// `n` samples at 5 mm of a 0.3 mm dip at x = 250 mm, as CSV; `outlier_mm` added to sample 0.
fn csv(dir: &Path, name: &str, n: usize, outlier_mm: f64) -> PathBuf {
    let mut s = String::from("x_mm,z_mm\n");
    for i in 0..n {
        let x = i as f64 * 5.0;
        let mut z = -0.3 * (-((x - 250.0) / 40.0f64).powi(2)).exp();
        if i == 0 {
            z += outlier_mm;
        }
        s.push_str(&format!("{x},{z:.6}\n"));
    }
    let p = dir.join(name);
    std::fs::write(&p, s).unwrap();
    p
}

fn compute_json(input: &Path, smoothing: &str) -> Value {
    let out = weldforce(&[
        "compute",
        "--input",
        input.to_str().unwrap(),
        "--speeds-kmh",
        "140",
        "--smoothing-points",
        smoothing,
        "--format",
        "json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

#[test]
fn compute_reports_the_smoothed_samples_and_filters_the_first_one() {
    let dir = tempfile::tempdir().unwrap();
    let clean = csv(dir.path(), "clean.csv", 101, 0.0);
    let outlier = csv(dir.path(), "outlier.csv", 101, 0.05);
    for (points, expected) in [("1", 101), ("5", 97), ("51", 51)] {
        let a = compute_json(&clean, points);
        assert_eq!(a["samples"], 101);
        assert_eq!(a["smoothed_samples"], expected, "{points} points");
    }
    // A 50 µm outlier on the first sample adds h/5 over 5 mm (2 mrad) at most; with the old
    // shrunk window it added 2h/3 (6.7 mrad), more than this dip's own 6.0 mrad.
    let (a, b) = (compute_json(&clean, "5"), compute_json(&outlier, "5"));
    let incl = |v: &Value| v["max_abs_inclination_mrad"].as_f64().unwrap();
    assert!(
        (incl(&a) - incl(&b)).abs() < 1e-9,
        "{} vs {}",
        incl(&a),
        incl(&b)
    );
    // Positions are in the profile's own x coordinates, inside the smoothed span.
    for r in b["results"].as_array().unwrap() {
        let x = r["position_of_max_mm"].as_f64().unwrap();
        assert!((10.0..=490.0).contains(&x), "{r}");
    }
}

#[test]
fn compute_rejects_a_profile_too_short_for_the_window_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let short = csv(dir.path(), "short.csv", 20, 0.0);
    let out = weldforce(&[
        "compute",
        "--input",
        short.to_str().unwrap(),
        "--smoothing-points",
        "21",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("short.csv") && err.contains("20 samples") && err.contains("at least 22"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

fn item(id: &str, heights: Vec<f64>) -> Value {
    json!({
        "measurement_id": id,
        "weld_id": format!("w-{id}"),
        "measured_at": "2026-03-01T10:00:00Z",
        "sample_interval_mm": 5.0,
        "heights_mm": heights,
    })
}

fn dip(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| -0.3 * (-((i as f64 * 5.0 - 250.0) / 40.0f64).powi(2)).exp())
        .collect()
}

async fn section(app: &App) {
    let r = app
        .json(
            "POST",
            "/api/v1/sections",
            Some(&app.admin),
            &json!({"section_id": "S1", "name": "Section 1", "line_speed_kmh": 140.0, "rail": "54E1"}),
        )
        .await;
    assert_eq!(r.status, 201, "{}", r.text());
}

#[tokio::test]
async fn an_upload_too_short_for_the_window_is_a_422_field_error() {
    let app = App::with(|c| c.analysis.smoothing_points = 31).await;
    section(&app).await;
    let batch = json!({"measurements": [item("long", dip(101)), item("short", dip(25))]});
    let r = app
        .json(
            "POST",
            "/api/v1/sections/S1/measurements",
            Some(&app.ingest),
            &batch,
        )
        .await;
    assert_eq!(r.status, 422, "{}", r.text());
    let p = r.json();
    let errors = p["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1, "{p}");
    assert_eq!(errors[0]["index"], 1);
    assert_eq!(errors[0]["field"], "heights_mm");
    let reason = errors[0]["reason"].as_str().unwrap();
    assert!(
        reason.contains("25 samples") && reason.contains("at least 32"),
        "{reason}"
    );
    // Atomic: the good item of the batch is not stored either.
    let (n,): (i64,) = app
        .state
        .db
        .fetch_one_as("SELECT COUNT(*) FROM measurements")
        .await
        .unwrap();
    assert_eq!(n, 0);
}

#[tokio::test]
async fn the_history_geometry_has_no_smoothed_heights_where_the_window_does_not_fit() {
    let app = App::new().await;
    section(&app).await;
    let batch = json!({"measurements": [item("m1", dip(101))]});
    let r = app
        .json(
            "POST",
            "/api/v1/sections/S1/measurements",
            Some(&app.ingest),
            &batch,
        )
        .await;
    assert_eq!(r.status, 202, "{}", r.text());
    let r = app
        .get(
            "/api/v1/measurements/m1/history?speed_kmh=140&direction=reverse&points=50",
            Some(&app.read),
        )
        .await;
    assert_eq!(r.status, 200, "{}", r.text());
    let h = r.json();
    let g = &h["geometry"];
    let smoothed = g["smoothed_mm"].as_array().unwrap();
    assert_eq!(g["x_mm"].as_array().unwrap().len(), 101);
    assert_eq!(smoothed.len(), 101);
    let empty: Vec<usize> = (0..101).filter(|&i| smoothed[i].is_null()).collect();
    assert_eq!(empty, [0, 1, 99, 100]);
    // Sample 50 is the dip's bottom: the mean of samples 48..=52.
    let z = dip(101);
    let mean = z[48..=52].iter().sum::<f64>() / 5.0;
    assert!((smoothed[50].as_f64().unwrap() - mean).abs() < 1e-12);
    // The excitation starts at the first smoothed sample in running direction, relative to it.
    assert_eq!(h["t_ms"][0], 0.0);
    assert_eq!(h["excitation_mm"][0], 0.0);
}
