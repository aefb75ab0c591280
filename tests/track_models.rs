//! The support models beyond the paper (issue 10): what damping does to the numbers on the
//! demo network and to a single ramp, and the support parameters through the CLI and the API.
//!
//! `cargo test --release --test track_models -- --nocapture` prints the figures of the README
//! "Track models" section.

mod common;

use common::App;
use serde_json::json;
use weldforce::analysis::AnalysisConfig;
use weldforce::geometry::Profile;
use weldforce::model::{ContactChoice, Engine, ModelParams, TrackPreset};
use weldforce::stats::regression::fit_through_origin;
use weldforce::synth::{demo_sections, network_of, NetworkConfig, Population};

const PRESETS: [TrackPreset; 3] = [
    TrackPreset::Paper,
    TrackPreset::BallastedConcrete,
    TrackPreset::Slab,
];

fn params(rail: weldforce::model::RailPreset, preset: TrackPreset) -> ModelParams {
    let mut p = ModelParams::with_rail(rail);
    p.track = preset.apply(p.track);
    p
}

/// The paper's support with a viscous damper of loss factor 0.25 at its ~44 Hz P2 mode
/// (c = η·k_f/ω): the "typical pad loss factor" case of the issue.
fn paper_damped(rail: weldforce::model::RailPreset) -> ModelParams {
    let mut p = ModelParams::with_rail(rail);
    p.track.support_damping_n_s_per_m2 =
        0.25 * p.track.support_stiffness_n_per_m2 / (2.0 * std::f64::consts::PI * 44.4);
    p
}

/// Heights (m) of a ramp of `slope` over `basis_m` from x = 5 mm, flat to `total_m`, at 5 mm.
fn ramp_m(slope: f64, basis_m: f64, total_m: f64) -> Vec<f64> {
    let n = (total_m / 0.005).round() as usize + 1;
    (0..n)
        .map(|i| slope * (i as f64 * 0.005 - 0.005).clamp(0.0, basis_m))
        .collect()
}

/// `x.pipe(f)` = `f(x)`, to end a fold.
trait Pipe: Sized {
    fn pipe<R>(self, f: impl FnOnce(Self) -> R) -> R {
        f(self)
    }
}
impl<T> Pipe for T {}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn damping_brings_the_peaks_back_to_the_weld_and_gamma_towards_the_paper() {
    // The demo network's layout with the paper's Table 2 welds on every section (the demo
    // draws tighter welds on its 200 and 300 km/h lines): the study compares with Table 2.
    let mut sections = demo_sections();
    for s in &mut sections {
        s.population = Population::TABLE_2;
    }
    let net = network_of(
        sections,
        &NetworkConfig {
            welds_per_section: 300,
            ..NetworkConfig::default()
        },
    );
    let speeds = [40.0, 80.0, 140.0, 300.0];
    // The support study is made with the paper's linear contact, like the paper's own tables.
    let cfg = AnalysisConfig {
        contact: ContactChoice::Linear,
        ..AnalysisConfig::default()
    };
    let mut gamma40 = Vec::new();
    let mut mean40 = Vec::new();
    let mut median40 = Vec::new();
    type Case = (
        &'static str,
        fn(weldforce::model::RailPreset) -> ModelParams,
    );
    let cases: [Case; 4] = [
        ("paper", |r| params(r, TrackPreset::Paper)),
        ("ballasted-concrete", |r| {
            params(r, TrackPreset::BallastedConcrete)
        }),
        ("slab", |r| params(r, TrackPreset::Slab)),
        ("paper + η 0.25 at P2", paper_damped),
    ];
    for (preset, make) in cases {
        // θ (sample basis) and the larger max |F| of the two directions, per speed.
        let mut theta = Vec::new();
        let mut force = vec![Vec::new(); speeds.len()];
        let mut position = vec![Vec::new(); speeds.len()];
        let mut centre_offsets = Vec::new();
        for sec in &net.sections {
            let e = Engine::new(make(sec.rail)).unwrap();
            for m in net.section_measurements(&sec.section_id) {
                let p = Profile::from_heights(m.sample_interval_mm, m.heights_mm.clone()).unwrap();
                let a = e.analyze(&p, &cfg, &speeds).unwrap();
                theta.push(a.max_abs_inclination_mrad);
                centre_offsets.push(p.length_mm() / 2.0);
                for (k, pair) in a.results.chunks(2).enumerate() {
                    let r = if pair[0].max_abs_force_kn >= pair[1].max_abs_force_kn {
                        &pair[0]
                    } else {
                        &pair[1]
                    };
                    force[k].push(r.max_abs_force_kn);
                    // Position of the forward peak relative to the record's start.
                    position[k].push(pair[0].position_of_max_mm - p.x0_mm);
                }
            }
        }
        let centre = median(centre_offsets);
        let mut line = format!("{preset:>18}:");
        for (k, kmh) in speeds.iter().enumerate() {
            let fit = fit_through_origin(&theta, &force[k], "mrad", "kn")
                .ok()
                .unwrap();
            let gamma = fit.slope / (kmh / 3.6);
            let beyond = position[k].iter().filter(|x| **x > centre + 150.0).count() as f64
                / theta.len() as f64;
            let med = median(position[k].clone());
            let mean_f = force[k].iter().sum::<f64>() / force[k].len() as f64;
            line += &format!(
                "  {kmh:.0} km/h γ {gamma:.3}, mean {mean_f:.1} kN, median peak at {med:.0} mm, {:.0} % beyond {:.0} mm;",
                100.0 * beyond,
                centre + 150.0
            );
            if k == 0 {
                gamma40.push(gamma);
                mean40.push(mean_f);
                median40.push((med - centre).abs());
            }
        }
        eprintln!("{line}");
    }
    eprintln!(
        "40 km/h: γ {gamma40:.3?}, mean |F| {mean40:.2?} kN, median |peak − centre| {median40:.0?} mm"
    );
    // Undamped, the 40 km/h peaks lie in the ringing after the weld; damped, they move back.
    assert!(median40[0] > 150.0, "undamped {median40:?}");
    assert!(median40[1] < 0.5 * median40[0], "ballasted {median40:?}");
    assert!(median40[3] < 0.5 * median40[0], "paper damped {median40:?}");
    // The paper's support with a typical loss factor: γ and the mean force at 40 km/h fall
    // towards the paper's Table 2 (9.6 kN) and γ ≈ 0.19.
    assert!(gamma40[3] < 0.85 * gamma40[0], "{gamma40:?}");
    assert!(mean40[3] < 0.85 * mean40[0], "{mean40:?}");
}

#[test]
fn ramp_peaks_and_ringing_decay_per_preset() {
    for preset in PRESETS {
        let p = params(weldforce::model::RailPreset::E54E1, preset);
        let e = Engine::new(p).unwrap();
        let v140 = 140.0 / 3.6;
        // P1/V: 2 mrad over 25 mm (Fig. 5); P2: 2 mrad over 400 mm (Fig. 6), at 140 km/h.
        let p1 = e
            .force_summary(&ramp_m(2e-3, 0.025, 0.3), 0.005, v140)
            .unwrap()
            .max_n;
        // P2: the broad later maximum (after 3 ms; P1 is over by 1 ms) on a record that ends
        // with the ramp, as in Fig. 6.
        let h2 = e
            .time_history(&ramp_m(2e-3, 0.4, 0.405), 0.005, v140, 4001)
            .unwrap();
        let p2 = h2
            .t_s
            .iter()
            .zip(&h2.force_n)
            .filter(|(t, _)| **t > 3e-3)
            .fold(f64::NEG_INFINITY, |m, (_, f)| m.max(*f));
        // Ringing after a 400 mm ramp at 40 km/h: half the peak-to-peak force within ±12.5 ms
        // (a P2 period) of 50, 100 and 200 ms after the ramp's end. (F settles at k_1·0.8 mm,
        // not 0: the raised wheel compresses the primary spring.)
        let v40 = 40.0 / 3.6;
        let z = ramp_m(2e-3, 0.4, 0.4 + 0.25 * v40 + 0.01);
        let h = e.time_history(&z, 0.005, v40, 8001).unwrap();
        let t_end = 0.405 / v40;
        let amp = |at: f64| {
            h.t_s
                .iter()
                .zip(&h.force_n)
                .filter(|(t, _)| (**t - t_end - at).abs() <= 0.0125)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, f)| {
                    (lo.min(*f), hi.max(*f))
                })
                .pipe(|(lo, hi)| 0.5 * (hi - lo))
        };
        let (a50, a100, a200) = (amp(0.05), amp(0.1), amp(0.2));
        eprintln!(
            "{preset:>18}: P1/V {:.3} kN/(m/s), P2 {:.1} kN at 140 km/h; ringing at 40 km/h {:.2} / {:.2} / {:.2} kN at 50 / 100 / 200 ms",
            p1 * 1e-3 / v140,
            p2 * 1e-3,
            a50 * 1e-3,
            a100 * 1e-3,
            a200 * 1e-3
        );
        assert!(p1 > 0.0 && p2 > 0.0);
        if preset == TrackPreset::Paper {
            // Fig. 5: P1 ≈ 0.36·V; and the undamped ringing hardly decays.
            assert!((p1 * 1e-3 / v140 / 0.3627 - 1.0).abs() < 0.01);
            assert!((p2 * 1e-3 / 18.38 - 1.0).abs() < 0.02, "P2 {p2}");
            assert!(a200 > 0.5 * a50, "{a50} {a200}");
        } else {
            // Ballast (η 1.0) damps the P2 mode within 100 ms; slab fastenings (η 0.2) slowly.
            let most = if preset == TrackPreset::Slab {
                0.6
            } else {
                0.05
            };
            assert!(a200 < most * a50, "{preset}: {a50} {a200}");
        }
    }
}

#[tokio::test]
async fn a_section_takes_a_track_preset_and_support_fields() {
    let app = App::new().await;
    let body = json!({
        "section_id": "ballasted",
        "name": "Ballasted",
        "line_speed_kmh": 140.0,
        "track": {"preset": "ballasted-concrete", "ballast_damping_n_s_per_m2": 1.0e5}
    });
    let r = app
        .json("POST", "/api/v1/sections", Some(&app.admin), &body)
        .await;
    assert_eq!(r.status, 201, "{}", r.text());
    let t = &r.json()["track"];
    let want = TrackPreset::BallastedConcrete.apply(ModelParams::default().track);
    assert_eq!(
        t["sleeper_mass_kg_per_m"],
        json!(want.sleeper_mass_kg_per_m)
    );
    assert_eq!(
        t["support_stiffness_n_per_m2"],
        json!(want.support_stiffness_n_per_m2)
    );
    assert_eq!(t["ballast_damping_n_s_per_m2"], json!(1.0e5));
    // Unknown presets, negative dampings and a ballast without sleepers are 422 with the field.
    for (track, field) in [
        (json!({"preset": "gravel"}), "track.preset"),
        (
            json!({"support_damping_n_s_per_m2": -1.0}),
            "track.support_damping_n_s_per_m2",
        ),
        (
            json!({"ballast_stiffness_n_per_m2": 8.0e7}),
            "track/vehicle",
        ),
    ] {
        let body =
            json!({"section_id": "bad", "name": "Bad", "line_speed_kmh": 80.0, "track": track});
        let r = app
            .json("POST", "/api/v1/sections", Some(&app.admin), &body)
            .await;
        assert_eq!(r.status, 422, "{track}: {}", r.text());
        assert!(r.text().contains(field), "{track}: {}", r.text());
    }
    // A patch to the paper's support queues the recompute.
    let r = app
        .json(
            "PATCH",
            "/api/v1/sections/ballasted",
            Some(&app.admin),
            &json!({"track": {"preset": "paper"}}),
        )
        .await;
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["track"]["sleeper_mass_kg_per_m"], json!(0.0));
}

#[test]
fn the_cli_takes_every_parameter_and_names_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("w.csv");
    let mut text = String::from("x_mm,z_mm\n");
    for i in 0..201 {
        let x = i as f64 * 5.0;
        let z = -0.3 * (-((x - 500.0) / 40.0f64).powi(2)).exp();
        text += &format!("{x},{z}\n");
    }
    std::fs::write(&csv, text).unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_weldforce"))
            .args(["compute", "--input"])
            .arg(&csv)
            .args(["--format", "json", "--speeds-kmh", "40"])
            .args(extra)
            .output()
            .unwrap()
    };
    let max_force = |o: &std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["results"][0]["max_abs_force_kn"].as_f64().unwrap()
    };
    let paper = max_force(&run(&[]));
    let ballasted = max_force(&run(&["--track-preset", "ballasted-concrete"]));
    let custom = max_force(&run(&[
        "--sleeper-mass",
        "270",
        "--ballast-stiffness",
        "83e6",
        "--ballast-damping",
        "150e3",
        "--support-stiffness",
        "583e6",
        "--support-damping",
        "44.5e3",
        "--bending-stiffness",
        "4.25e6",
        "--rail-mass",
        "54.4",
        "--wheel-load",
        "112.5e3",
        "--wheel-radius",
        "0.46",
        "--railhead-radius",
        "0.3",
        "--primary-stiffness",
        "2e6",
        "--hertz-stiffness",
        "1.495e9",
        "--wheel-mass",
        "900",
    ]));
    assert!(
        (ballasted - paper).abs() > 0.01 * paper,
        "{paper} {ballasted}"
    );
    assert!(
        (custom / ballasted - 1.0).abs() < 0.01,
        "{custom} {ballasted}"
    );
    for (bad, flag) in [
        (vec!["--track-preset", "gravel"], "--track-preset"),
        (vec!["--support-damping", "-1"], "--support-damping"),
        (vec!["--rail-mass", "0"], "--rail-mass"),
    ] {
        let o = run(&bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag), "{bad:?}: {err}");
    }
}
