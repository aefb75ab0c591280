//! `weldforce bench`: engine throughput on synthetic 1 m / 5 mm welds at 5 speeds ×
//! 2 directions, on every core. One evaluation = one weld, one speed, one direction, with the
//! full summary at the engine's stated accuracy, under the chosen contact law (`--contact`:
//! the paper's linear engine by default, `hertz` for the nonlinear solver alone, `auto` for
//! the service's mix).

use super::model_args::{ContactArg, ModelArgs};
use super::CliError;
use crate::analysis::AnalysisConfig;
use crate::model::{ContactModel, Engine};
use rayon::prelude::*;
use std::time::Instant;

/// Arguments of `weldforce bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Number of distinct synthetic welds (generated with a fixed seed).
    #[arg(long, default_value_t = 20_000)]
    pub welds: usize,
    /// Repeat over the welds until at least this many seconds have passed.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON line instead of a sentence.
    #[arg(long)]
    pub json: bool,
    /// Contact law of every evaluation (linear = the paper's engine alone).
    #[arg(long, value_enum, value_name = "linear|hertz|auto", default_value_t = ContactArg::Linear)]
    pub contact: ContactArg,
    /// Rail, track (support) and vehicle parameters (the cost does not depend on them).
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Runs `weldforce bench`.
pub fn run(args: BenchArgs) -> Result<(), CliError> {
    if args.welds == 0 || !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(CliError::Usage(
            "--welds and --seconds must be positive".into(),
        ));
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    let speeds = [40.0, 80.0, 140.0, 200.0, 300.0];
    let profiles = crate::synth::profiles(2008, args.welds);
    let engine = Engine::new(args.model.params()?).map_err(|e| CliError::Usage(e.to_string()))?;
    let config = AnalysisConfig {
        contact: args.contact.into(),
        ..AnalysisConfig::default()
    };
    // Warm-up: kernels for these speeds, thread-local buffers.
    pool.install(|| {
        profiles.par_iter().take(threads * 4).for_each(|p| {
            let _ = engine.analyze(p, &config, &speeds);
        })
    });
    let start = Instant::now();
    let mut evaluations = 0usize;
    let mut hertz = 0usize;
    let mut checksum = 0.0;
    while start.elapsed().as_secs_f64() < args.seconds {
        let (n, h, sum) = pool.install(|| {
            profiles
                .par_iter()
                .map(|p| match engine.analyze(p, &config, &speeds) {
                    Ok(a) => (
                        a.results.len(),
                        a.results
                            .iter()
                            .filter(|r| r.contact_model == ContactModel::Hertz)
                            .count(),
                        a.results.iter().map(|r| r.max_abs_force_kn).sum::<f64>(),
                    ),
                    Err(_) => (0, 0, 0.0),
                })
                .reduce(|| (0, 0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
        });
        evaluations += n;
        hertz += h;
        checksum += sum;
    }
    let secs = start.elapsed().as_secs_f64();
    let rate = evaluations as f64 / secs;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "evaluations_per_second": rate.round(),
                "evaluations": evaluations,
                "seconds": secs,
                "threads": threads,
                "welds": args.welds,
                "speeds_kmh": speeds,
                "directions": 2,
                "contact": config.contact.as_str(),
                "hertz_evaluations": hertz,
                "mean_max_abs_force_kn": checksum / evaluations.max(1) as f64,
            })
        );
    } else {
        println!(
            "{rate:.0} evaluations/s, contact {} ({evaluations} evaluations of {} welds × 5 speeds × 2 directions in {secs:.2} s on {threads} threads; {hertz} with the Hertz law)",
            config.contact.as_str(),
            args.welds
        );
    }
    Ok(())
}
