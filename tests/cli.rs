//! `weldforce compute` and `weldforce bench` through the real binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn weldforce(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_weldforce"))
        .args(args)
        .output()
        .expect("the weldforce binary runs")
}

/// A weld with a dip and a small misalignment step, 1 m at 5 mm, as CSV.
fn weld_csv(dir: &Path, name: &str) -> PathBuf {
    let mut s = String::from("x_mm,z_mm\n");
    for i in 0..201 {
        let x = i as f64 * 5.0;
        let z = -0.3 * (-((x - 500.0) / 60.0f64).powi(2)).exp()
            + 0.2 * (0.5 + 0.5 * ((x - 470.0) / 8.0).tanh());
        s.push_str(&format!("{x},{z:.5}\n"));
    }
    let p = dir.join(name);
    std::fs::write(&p, s).unwrap();
    p
}

#[test]
fn json_output_has_the_contract_fields_for_every_speed_and_direction() {
    let dir = tempfile::tempdir().unwrap();
    let input = weld_csv(dir.path(), "w.csv");
    let out = weldforce(&[
        "compute",
        "--input",
        input.to_str().unwrap(),
        "--speeds-kmh",
        "40,140,300",
        "--format",
        "json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.trim().lines().count(), 1, "exactly one JSON object");
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    assert_eq!(v["samples"], 201);
    assert_eq!(v["sample_interval_mm"], 5.0);
    let i5 = v["max_abs_inclination_mrad"].as_f64().unwrap();
    let i25 = v["max_abs_inclination_25mm_mrad"].as_f64().unwrap();
    assert!(i5 > 0.0 && i25 <= i5);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 6);
    let fields = [
        "speed_kmh",
        "direction",
        "max_force_kn",
        "min_force_kn",
        "max_abs_force_kn",
        "time_of_max_ms",
        "position_of_max_mm",
        "daf",
        "contact_loss",
        "outside_linear_range",
        "qi",
    ];
    for (i, r) in results.iter().enumerate() {
        for f in fields {
            assert!(r.get(f).is_some(), "result {i} lacks {f}");
        }
        assert_eq!(
            r["direction"],
            if i % 2 == 0 { "forward" } else { "reverse" }
        );
        let (mx, mn, abs) = (
            r["max_force_kn"].as_f64().unwrap(),
            r["min_force_kn"].as_f64().unwrap(),
            r["max_abs_force_kn"].as_f64().unwrap(),
        );
        assert!((abs - mx.abs().max(mn.abs())).abs() < 1e-12);
        let daf = r["daf"].as_f64().unwrap();
        assert!((daf - (112.5 + mx) / 112.5).abs() < 1e-12);
        let x = r["position_of_max_mm"].as_f64().unwrap();
        assert!((0.0..=1000.0).contains(&x));
    }
    // Forces grow with speed for this weld.
    let f = |i: usize| results[i]["max_abs_force_kn"].as_f64().unwrap();
    assert!(f(4) > f(2) && f(2) > f(0));
}

#[test]
fn table_is_the_default_and_railprof_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = String::from("x vert hor\n");
    for i in 0..241 {
        let x = -600.0 + 5.0 * i as f64;
        s.push_str(&format!(
            "{x:.1} {:.4} 0.0\n",
            0.2 * (-(x / 50.0f64).powi(2)).exp()
        ));
    }
    let p = dir.path().join("weld.txt");
    std::fs::write(&p, s).unwrap();
    let out = weldforce(&["compute", "--input", p.to_str().unwrap(), "--rail", "60E1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("241 samples"), "{text}");
    assert_eq!(text.lines().filter(|l| l.contains("forward")).count(), 5);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let good = weld_csv(dir.path(), "good.csv");
    let good = good.to_str().unwrap();
    let cases: Vec<(Vec<String>, &str)> = {
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p.to_str().unwrap().to_string()
        };
        let few = write("few.csv", "x_mm,z_mm\n0,0\n5,0\n10,0\n");
        let nan = write(
            "nan.csv",
            &(0..20)
                .map(|i| {
                    format!(
                        "{},{}\n",
                        i * 5,
                        if i == 7 {
                            "NaN".into()
                        } else {
                            "0".to_string()
                        }
                    )
                })
                .fold("x_mm,z_mm\n".to_string(), |a, b| a + &b),
        );
        let back = write(
            "back.csv",
            &(0..20)
                .map(|i| format!("{},0\n", if i == 9 { 3 } else { i * 5 }))
                .fold("x_mm,z_mm\n".to_string(), |a, b| a + &b),
        );
        let big = write(
            "big.csv",
            &(0..20)
                .map(|i| format!("{},{}\n", i * 5, if i == 4 { 25 } else { 0 }))
                .fold("x_mm,z_mm\n".to_string(), |a, b| a + &b),
        );
        let binary = write("bin.csv", "\u{0}\u{1}\u{2}garbage,,,\n\u{7f}");
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        vec![
            (s(&["compute", "--input", &few]), "at least 10"),
            (s(&["compute", "--input", &nan]), "row 9"),
            (s(&["compute", "--input", &back]), "row 11"),
            (s(&["compute", "--input", &big]), "row 6"),
            (s(&["compute", "--input", &binary]), "bin.csv"),
            (
                s(&["compute", "--input", "/does/not/exist.csv"]),
                "cannot read",
            ),
            (
                s(&["compute", "--input", good, "--rail", "49E1"]),
                "unknown rail",
            ),
            (
                s(&["compute", "--input", good, "--support-stiffness", "-5"]),
                "--support-stiffness",
            ),
            (
                s(&["compute", "--input", good, "--wheel-mass", "0"]),
                "--wheel-mass",
            ),
            (
                s(&["compute", "--input", good, "--smoothing-points", "4"]),
                "odd",
            ),
            (
                s(&["compute", "--input", good, "--speeds-kmh", "0"]),
                "outside",
            ),
        ]
    };
    for (args, needle) in cases {
        let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let out = weldforce(&refs);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: one line, got {err}"
        );
        assert!(err.contains(needle), "{args:?}: '{needle}' not in {err}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
}

#[test]
fn usage_errors_keep_clap_s_whole_message_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let good = weld_csv(dir.path(), "good.csv");
    let good = good.to_str().unwrap();
    for (args, needles) in [
        (
            &["compute"][..],
            &["required arguments", "--input", "Usage:", "--help"][..],
        ),
        (
            &["compute", "--input", good, "--speeds-kmh", "fast"],
            &["invalid value 'fast'", "--speeds-kmh", "--help"],
        ),
        (
            &["serve", "--no-such-flag"],
            &["--no-such-flag", "Usage:", "--help"],
        ),
        (&[], &["Usage:", "compute", "serve", "demo"]),
    ] {
        let out = weldforce(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: '{n}' not in {err}");
        }
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
    // Help and version are answers, not errors: stdout, exit 0.
    for args in [&["--help"][..], &["compute", "--help"], &["--version"]] {
        let out = weldforce(args);
        assert_eq!(out.status.code(), Some(0), "{args:?}");
        assert!(!out.stdout.is_empty() && out.stderr.is_empty(), "{args:?}");
    }
}

/// A port some other process listens on: `serve` and `demo` name the flag and the env to change.
#[test]
fn a_port_in_use_names_listen_and_its_env_and_exits_1() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("p.db");
    let db = db.to_str().unwrap();
    for args in [
        &["serve", "--listen", &addr, "--database", db][..],
        &["demo", "--listen", &addr, "--database", db],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_weldforce"))
            .args(args)
            .env_remove("WELDFORCE_LISTEN")
            .env_remove("WELDFORCE_DATABASE")
            .output()
            .expect("the weldforce binary runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        for n in [addr.as_str(), "in use", "--listen", "WELDFORCE_LISTEN"] {
            assert!(err.contains(n), "{args:?}: '{n}' not in {err}");
        }
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        // Bound before anything is created: nothing left behind.
        assert!(!Path::new(db).exists(), "{args:?} created the database");
    }
    drop(taken);
}

#[test]
fn history_files_and_folder_mode() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    weld_csv(&input, "a.csv");
    weld_csv(&input, "b.csv");
    let hist = dir.path().join("hist");
    let out = weldforce(&[
        "compute",
        "--input",
        input.to_str().unwrap(),
        "--speeds-kmh",
        "140",
        "--format",
        "json",
        "--history",
        hist.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["files"].as_array().unwrap().len(), 2);
    let csv = std::fs::read_to_string(hist.join("a_140kmh_reverse.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t_ms,force_kn,wheel_mm,rail_mm,excitation_mm")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 500);
    // The history's extreme matches the summary to within its sampling.
    let peak = rows.iter().map(|r| r[1].abs()).fold(0.0, f64::max);
    let summary = v["files"][0]["results"][1]["max_abs_force_kn"]
        .as_f64()
        .unwrap();
    assert!(
        peak <= summary * 1.0001 && peak > summary * 0.97,
        "{peak} vs {summary}"
    );
    assert!(hist.join("b_140kmh_forward.csv").exists());
}

#[test]
fn bench_prints_one_json_line() {
    let out = weldforce(&["bench", "--welds", "50", "--seconds", "0.2", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["evaluations_per_second"].as_f64().unwrap() > 0.0);
    assert_eq!(v["evaluations"].as_u64().unwrap() % 10, 0);
}

/// A deep narrow dip (1 mm over ±30 mm, 1 m at 5 mm): the wheel leaves the rail at 300 km/h.
fn deep_dip_csv(dir: &Path) -> PathBuf {
    let mut s = String::from("x_mm,z_mm\n");
    for i in 0..201 {
        let x = i as f64 * 5.0;
        let depth_mm = 1.0;
        let z = -depth_mm * (-((x - 500.0) / 30.0f64).powi(2)).exp();
        s.push_str(&format!("{x},{z:.6}\n"));
    }
    let p = dir.join("dip.csv");
    std::fs::write(&p, s).unwrap();
    p
}

fn results_with(input: &Path, speeds: &str, contact: &str) -> Vec<serde_json::Value> {
    let out = weldforce(&[
        "compute",
        "--input",
        input.to_str().unwrap(),
        "--speeds-kmh",
        speeds,
        "--contact",
        contact,
        "--format",
        "json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["results"].as_array().unwrap().clone()
}

#[test]
fn contact_models_linear_hertz_and_auto() {
    let dir = tempfile::tempdir().unwrap();
    let dip = deep_dip_csv(dir.path());
    let num = |r: &serde_json::Value, f: &str| r[f].as_f64().unwrap();
    // The paper's linear spring: the force goes below −Q and that time is reported.
    for r in results_with(&dip, "300", "linear") {
        assert_eq!(r["contact_model"], "linear");
        assert!(num(&r, "min_force_kn") < -112.5, "{r}");
        assert!(num(&r, "contact_loss_ms") > 0.0 && r["contact_loss"] == true);
    }
    // Hertz, and auto (which finds the linear result invalid): −Q exactly while lifted.
    let hertz = results_with(&dip, "300", "hertz");
    for (h, a) in hertz.iter().zip(results_with(&dip, "300", "auto")) {
        assert_eq!(h["contact_model"], "hertz");
        assert_eq!(h, &a, "auto recomputes invalid results with hertz");
        assert_eq!(num(h, "min_force_kn"), -112.5);
        assert!(num(h, "contact_loss_ms") > 0.1, "{h}");
        assert_eq!(h["contact_loss"], true);
    }
    // At 40 km/h the same weld is within the linear range: auto keeps the linear numbers.
    for r in results_with(&dip, "40", "auto") {
        assert_eq!(r["contact_model"], "linear");
        assert_eq!(num(&r, "contact_loss_ms"), 0.0);
    }
    // The table names the model of every row.
    let out = weldforce(&[
        "compute",
        "--input",
        dip.to_str().unwrap(),
        "--speeds-kmh",
        "40,300",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("contact") && text.contains("loss ms"),
        "{text}"
    );
    assert!(
        text.contains(" hertz ") && text.contains(" linear "),
        "{text}"
    );
    // A bad value is clap's usage error: exit 2, naming the flag and its values.
    let out = weldforce(&["compute", "--input", "x.csv", "--contact", "elastic"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--contact") && err.contains("linear|hertz|auto"),
        "{err}"
    );
}

#[test]
fn bench_reports_the_hertz_throughput() {
    let out = weldforce(&[
        "bench",
        "--welds",
        "20",
        "--seconds",
        "0.2",
        "--contact",
        "hertz",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["contact"], "hertz");
    assert!(v["evaluations_per_second"].as_f64().unwrap() > 0.0);
    assert_eq!(v["hertz_evaluations"], v["evaluations"]);
}
