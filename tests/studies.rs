//! `weldforce ramp` and `weldforce spectrum` through the real binary: the paper's Figs. 3–8
//! as numbers, the `--vary` sweep, histories, and usage errors.

use serde_json::Value;
use std::process::{Command, Output};

fn weldforce(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_weldforce"))
        .args(args)
        .output()
        .expect("the weldforce binary runs")
}

fn json(args: &[&str]) -> Value {
    let out = weldforce(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn rows(v: &Value) -> &Vec<Value> {
    v["results"].as_array().expect("results")
}

fn num(r: &Value, k: &str) -> f64 {
    r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"))
}

#[test]
fn ramp_gives_fig5_p1_proportional_to_speed_and_fig6_p1_p2_of_400_mm() {
    let v = json(&[
        "ramp",
        "--inclination-mrad",
        "2",
        "--basis-mm",
        "25,400",
        "--speeds-kmh",
        "40,80,140,200,300",
        "--format",
        "json",
    ]);
    let r = rows(&v);
    assert_eq!(r.len(), 10, "bases × speeds");
    let fields = [
        "basis_mm",
        "speed_kmh",
        "p1_kn",
        "p1_time_ms",
        "p2_kn",
        "p2_time_ms",
        "max_force_kn",
        "min_force_kn",
    ];
    for row in r {
        for f in fields {
            assert!(row.get(f).is_some(), "{f} missing in {row}");
        }
        assert!(row.get("varied_parameter").is_none());
    }
    // Fig. 5: P1 = 0.36·V (V in m/s) for 2 mrad over 25 mm, at every speed, within 1 %.
    for row in r.iter().filter(|x| num(x, "basis_mm") == 25.0) {
        let v = num(row, "speed_kmh") / 3.6;
        let ratio = num(row, "p1_kn") / v;
        assert!((ratio / 0.36 - 1.0).abs() < 0.01, "{row}");
        assert!((0.2..0.26).contains(&num(row, "p1_time_ms")), "{row}");
        assert!(
            row["p2_kn"].is_null() && row["p2_time_ms"].is_null(),
            "{row}"
        );
    }
    // Fig. 6: 400 mm at 140 km/h.
    let r140 = r
        .iter()
        .find(|x| num(x, "basis_mm") == 400.0 && num(x, "speed_kmh") == 140.0)
        .unwrap();
    assert!((num(r140, "p1_kn") - 14.10).abs() < 0.01, "{r140}");
    assert!((num(r140, "p2_kn") - 18.38).abs() < 0.01, "{r140}");
    assert!((5.0..6.5).contains(&num(r140, "p2_time_ms")), "{r140}");
    assert!(num(r140, "max_force_kn") >= num(r140, "p2_kn"));
}

#[test]
fn bases_go_down_to_1_mm_and_p1_needs_about_10_mm() {
    let v = json(&[
        "ramp",
        "--basis-mm",
        "1,2.5,10,25",
        "--speeds-kmh",
        "140",
        "--format",
        "json",
    ]);
    let p1: Vec<f64> = rows(&v).iter().map(|r| num(r, "p1_kn")).collect();
    // Below the contact patch the ramp ends before P1 peaks; from ~10 mm P1 is its own.
    assert!(p1[0] < p1[1] && p1[1] < p1[2], "{p1:?}");
    assert!((p1[2] / p1[3] - 1.0).abs() < 0.01, "{p1:?}");
}

#[test]
fn vary_reproduces_fig7_support_stiffness_raises_p2_not_p1() {
    let v = json(&[
        "ramp",
        "--basis-mm",
        "400",
        "--speeds-kmh",
        "140",
        "--vary",
        "support-stiffness=25e6,50e6,100e6",
        "--format",
        "json",
    ]);
    let r = rows(&v);
    assert_eq!(r.len(), 3);
    for (row, kf) in r.iter().zip([25e6, 50e6, 100e6]) {
        assert_eq!(row["varied_parameter"], "support-stiffness");
        assert_eq!(num(row, "varied_value"), kf);
    }
    let p1: Vec<f64> = r.iter().map(|x| num(x, "p1_kn")).collect();
    let p2: Vec<f64> = r.iter().map(|x| num(x, "p2_kn")).collect();
    assert!(p2[0] < p2[1] && p2[1] < p2[2], "{p2:?}");
    assert!(p2[2] > 1.1 * p2[1]);
    assert!((p1[2] / p1[1] - 1.0).abs() < 0.02 && (p1[0] / p1[1] - 1.0).abs() < 0.02);
    // The middle value is the default: the same numbers as without --vary.
    let plain = json(&[
        "ramp",
        "--basis-mm",
        "400",
        "--speeds-kmh",
        "140",
        "--format",
        "json",
    ]);
    assert_eq!(rows(&plain)[0]["p2_kn"], r[1]["p2_kn"]);
    // Fig. 8b: rail mass raises P1 strongly and lowers P2 slightly; a preset varies too.
    let m = json(&[
        "ramp",
        "--basis-mm",
        "400",
        "--speeds-kmh",
        "140",
        "--vary",
        "rail-mass=54.4,81.6",
        "--format",
        "json",
    ]);
    let m = rows(&m);
    assert!(num(&m[1], "p1_kn") > 1.1 * num(&m[0], "p1_kn"));
    assert!(num(&m[1], "p2_kn") < num(&m[0], "p2_kn"));
    let rails = json(&["ramp", "--vary", "rail=54E1,60E1", "--format", "json"]);
    assert_eq!(rows(&rails).len(), 20);
    assert_eq!(rows(&rails)[10]["varied_value"], "60E1");
}

#[test]
fn ramp_table_and_histories() {
    let dir = tempfile::tempdir().unwrap();
    let out = weldforce(&[
        "ramp",
        "--basis-mm",
        "400",
        "--speeds-kmh",
        "140",
        "--vary",
        "support-stiffness=50e6,100e6",
        "--history",
        dir.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("P1 kN") && text.contains("support-stiffness"),
        "{text}"
    );
    assert!(text.contains("14.10") && text.contains("18.38"), "{text}");
    let csv = std::fs::read_to_string(
        dir.path()
            .join("ramp_400mm_140kmh_support-stiffness-50e6.csv"),
    )
    .unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t_ms,force_kn,wheel_mm,rail_mm,excitation_mm")
    );
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // The record runs one resonance period (≈ 22.5 ms) past the ramp's end (10.3 ms); the
    // excitation ends at 2 mrad × 400 mm = 0.8 mm.
    assert!(
        (last[0] - (0.4 / (140.0 / 3.6) * 1e3 + 22.5)).abs() < 0.1,
        "{last:?}"
    );
    assert!((last[4] - 0.8).abs() < 1e-9, "{last:?}");
    let peak = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap())
        .fold(f64::MIN, f64::max);
    assert!(peak > 18.0);
    assert!(dir
        .path()
        .join("ramp_400mm_140kmh_support-stiffness-100e6.csv")
        .exists());
}

#[test]
fn spectrum_peaks_at_44_4_hz_and_moves_with_the_support() {
    let v = json(&["spectrum", "--format", "json"]);
    let f = v["frequencies_hz"].as_array().unwrap();
    let m = v["force_per_irregularity_n_per_m"].as_array().unwrap();
    assert_eq!(f.len(), 3000);
    assert_eq!(m.len(), 3000);
    let peaks: Vec<f64> = v["peaks_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((peaks[0] - 44.4).abs() < 0.05, "{peaks:?}");
    assert!(peaks.windows(2).all(|w| w[0] < w[1]), "{peaks:?}");
    let soft = json(&["spectrum", "--support-stiffness", "25e6", "--max-hz", "200"]);
    let p0 = soft["peaks_hz"][0].as_f64().unwrap();
    assert!((p0 - 34.7).abs() < 0.05, "{p0}");
    // CSV: a header and one row per frequency; the peaks on stderr.
    let out = weldforce(&["spectrum", "--max-hz", "100", "--format", "csv"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("frequency_hz,force_per_irregularity_n_per_m")
    );
    assert_eq!(lines.count(), 100);
    assert!(String::from_utf8_lossy(&out.stderr).contains("44.4"));
}

#[test]
fn bad_study_arguments_exit_2_with_a_clear_message() {
    for (args, needle) in [
        (vec!["ramp", "--basis-mm", "0.5"], "--basis-mm"),
        (vec!["ramp", "--basis-mm", "20000"], "--basis-mm"),
        (
            vec!["ramp", "--inclination-mrad", "0"],
            "--inclination-mrad",
        ),
        (
            vec!["ramp", "--inclination-mrad", "-2"],
            "--inclination-mrad",
        ),
        (vec!["ramp", "--speeds-kmh", "500"], "500"),
        (vec!["ramp", "--vary", "gauge=1435"], "gauge"),
        (vec!["ramp", "--vary", "support-stiffness"], "--vary"),
        (
            vec!["ramp", "--vary", "support-stiffness=-5"],
            "--support-stiffness",
        ),
        (vec!["ramp", "--vary", "rail=49E1"], "--rail"),
        (vec!["ramp", "--format", "xml"], "--format"),
        (vec!["spectrum", "--max-hz", "-1"], "--max-hz"),
        (vec!["spectrum", "--step-hz", "0"], "--step-hz"),
        (vec!["spectrum", "--format", "table"], "--format"),
        (vec!["spectrum", "--wheel-mass", "0"], "--wheel-mass"),
    ] {
        let out = weldforce(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
