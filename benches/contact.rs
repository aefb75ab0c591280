//! What the nonlinear contact costs on the demo network: every measurement of
//! `weldforce demo`'s network computed as the service computes it (its section's rail, the
//! default speeds plus the line speed, both directions) with `--contact linear`, `auto` and
//! `hertz`, on every core: `--repeat` passes of linear and auto interleaved (best pass each; the
//! auto/linear ratio is the median of the per-pass ratios), then one pass of hertz.
//!
//! `cargo bench --bench contact [-- --repeat N --threads N --track-preset NAME]`; prints one
//! JSON object (seconds per law, evaluations/s, auto/linear ratio, share of Hertz evaluations).

use rayon::prelude::*;
use std::time::Instant;
use weldforce::analysis::AnalysisConfig;
use weldforce::app::DEFAULT_SPEEDS_KMH;
use weldforce::geometry::Profile;
use weldforce::model::{ContactChoice, ContactModel, Engine, ModelParams, TrackPreset};
use weldforce::synth::{network, NetworkConfig};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeat: usize = arg("--repeat").map_or(Ok(15), |s| s.parse())?;
    let threads: usize = arg("--threads").map_or_else(
        || Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
        |s| s.parse(),
    )?;
    let preset: TrackPreset = arg("--track-preset")
        .unwrap_or_else(|| "paper".into())
        .parse()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let net = network(&NetworkConfig::default());
    // (engine index, profile, speeds) per measurement, as the service's workers see them.
    let mut engines: Vec<(weldforce::model::RailPreset, Engine)> = Vec::new();
    let mut work: Vec<(usize, Profile, Vec<f64>)> = Vec::new();
    for sec in &net.sections {
        let e = match engines.iter().position(|(r, _)| *r == sec.rail) {
            Some(i) => i,
            None => {
                let mut p = ModelParams::with_rail(sec.rail);
                p.track = preset.apply(p.track);
                engines.push((sec.rail, Engine::new(p)?));
                engines.len() - 1
            }
        };
        let mut speeds = DEFAULT_SPEEDS_KMH.to_vec();
        speeds.push(sec.line_speed_kmh);
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        for m in net.section_measurements(&sec.section_id) {
            let p = Profile::from_heights(m.sample_interval_mm, m.heights_mm.clone())?;
            work.push((e, p, speeds.clone()));
        }
    }
    let run = |contact: ContactChoice| {
        let config = AnalysisConfig {
            contact,
            ..AnalysisConfig::default()
        };
        pool.install(|| {
            work.par_iter()
                .map(
                    |(e, p, speeds)| match engines[*e].1.analyze(p, &config, speeds) {
                        Ok(a) => (
                            a.results.len(),
                            a.results
                                .iter()
                                .filter(|r| r.contact_model == ContactModel::Hertz)
                                .count(),
                        ),
                        Err(_) => (0, 0),
                    },
                )
                .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
        })
    };
    let mut out = serde_json::Map::new();
    // Linear and auto interleaved, pass by pass, so that a noisy neighbour slows both alike; the
    // ratio is the median of the per-pass ratios (and the ratio of the best passes beside it).
    let _ = (run(ContactChoice::Linear), run(ContactChoice::Auto)); // kernels and buffers warm
    let mut passes: Vec<(f64, f64)> = Vec::new();
    let (mut lin_counts, mut auto_counts) = ((0, 0), (0, 0));
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        lin_counts = run(ContactChoice::Linear);
        let l = t.elapsed().as_secs_f64();
        let t = Instant::now();
        auto_counts = run(ContactChoice::Auto);
        passes.push((l, t.elapsed().as_secs_f64()));
    }
    let mut ratios: Vec<f64> = passes.iter().map(|(l, a)| a / l).collect();
    ratios.sort_by(f64::total_cmp);
    let best = |f: fn(&(f64, f64)) -> f64| passes.iter().map(f).fold(f64::INFINITY, f64::min);
    let (best_linear, best_auto) = (best(|p| p.0), best(|p| p.1));
    let t = Instant::now();
    let hertz_counts = run(ContactChoice::Hertz);
    let hertz_secs = t.elapsed().as_secs_f64();
    for (name, secs, counts) in [
        ("linear", best_linear, lin_counts),
        ("auto", best_auto, auto_counts),
        ("hertz", hertz_secs, hertz_counts),
    ] {
        out.insert(
            name.into(),
            serde_json::json!({
                "seconds": secs,
                "evaluations": counts.0,
                "hertz_evaluations": counts.1,
                "hertz_share": counts.1 as f64 / counts.0.max(1) as f64,
                "evaluations_per_second": (counts.0 as f64 / secs).round(),
            }),
        );
    }
    out.insert(
        "auto_over_linear".into(),
        serde_json::json!(ratios[ratios.len() / 2]),
    );
    out.insert(
        "auto_over_linear_best_passes".into(),
        serde_json::json!(best_auto / best_linear),
    );
    out.insert("passes".into(), serde_json::json!(passes.len()));
    out.insert("measurements".into(), serde_json::json!(work.len()));
    out.insert("threads".into(), serde_json::json!(threads));
    out.insert("track_preset".into(), serde_json::json!(preset.as_str()));
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}
