//! `weldforce compute`: geometry metrics and contact forces of profile files, on the
//! command line (a file, or every `.csv`/`.txt`/`.asc` file of a folder).

use super::model_args::{ContactArg, ModelArgs};
use super::CliError;
use crate::analysis::{AnalysisConfig, WeldAnalysis};
use crate::geometry::{check_quality, parse_profile_text, Profile, QiTable, QualityWarning};
use crate::model::{Direction, Engine};
use clap::ValueEnum;
use rayon::prelude::*;
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Human-readable table.
    Table,
    /// One JSON object.
    Json,
}

/// Arguments of `weldforce compute`.
#[derive(Debug, clap::Args)]
pub struct ComputeArgs {
    /// Profile file (CSV `x_mm,z_mm` or RAILPROF ASCII `x vert hor`), or a folder of them.
    #[arg(long, value_name = "PATH")]
    pub input: PathBuf,
    /// Train speeds (km/h), comma-separated.
    #[arg(
        long,
        value_name = "KMH,...",
        value_delimiter = ',',
        default_value = "40,80,140,200,300"
    )]
    pub speeds_kmh: Vec<f64>,
    /// Width of the contact-patch running average (odd; 1 = none).
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub smoothing_points: usize,
    /// Rail, track (support) and vehicle parameters.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Contact law: linear (the paper's, Eq. 36), hertz (nonlinear, with loss of contact), or
    /// auto (linear, recomputed with hertz where DAF > 2 or the force falls below −Q).
    #[arg(long, value_enum, value_name = "linear|hertz|auto", default_value_t = ContactArg::Auto)]
    pub contact: ContactArg,
    /// Admissible 25 mm inclination against speed for the QI, as KMH:MRAD points.
    #[arg(long, value_name = "KMH:MRAD,...", default_value = "40:3.2,300:1.0")]
    pub qi_limits: String,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Also write each time history (t_ms, force_kn, wheel_mm, rail_mm, excitation_mm) as CSV here.
    #[arg(long, value_name = "DIR")]
    pub history: Option<PathBuf>,
}

/// What `compute` reports for one profile: the analysis and the profile's data-quality
/// warnings (checked here, not in the engine, so the service's computations don't repeat the
/// check it made at upload).
#[derive(Debug, Serialize)]
struct Report {
    #[serde(flatten)]
    analysis: WeldAnalysis,
    /// Data-quality warnings of the profile (empty when clean); they never stop a computation.
    warnings: Vec<QualityWarning>,
}

/// One analysed file of a folder run.
#[derive(Debug, Serialize)]
struct FileResult {
    file: String,
    #[serde(flatten)]
    report: Report,
}

/// Validated settings shared by every file.
struct Setup {
    engine: Engine,
    config: AnalysisConfig,
    speeds: Vec<f64>,
}

fn setup(args: &ComputeArgs) -> Result<Setup, CliError> {
    let usage = |e: &dyn std::fmt::Display| CliError::Usage(e.to_string());
    let params = args.model.params()?;
    let engine = Engine::new(params).map_err(|e| usage(&e))?;
    let qi_table = QiTable::parse(&args.qi_limits).map_err(|e| usage(&e))?;
    let config = AnalysisConfig {
        smoothing_points: args.smoothing_points,
        qi_table,
        contact: args.contact.into(),
    };
    crate::geometry::check_smoothing(config.smoothing_points).map_err(|e| usage(&e))?;
    if args.speeds_kmh.is_empty() {
        return Err(CliError::Usage(
            "--speeds-kmh needs at least one speed".into(),
        ));
    }
    for &v in &args.speeds_kmh {
        if !(v.is_finite()
            && (crate::analysis::MIN_SPEED_KMH..=crate::analysis::MAX_SPEED_KMH).contains(&v))
        {
            return Err(CliError::Usage(format!(
                "speed {v} km/h is outside {}–{} km/h",
                crate::analysis::MIN_SPEED_KMH,
                crate::analysis::MAX_SPEED_KMH
            )));
        }
    }
    Ok(Setup {
        engine,
        config,
        speeds: args.speeds_kmh.clone(),
    })
}

/// Reads and validates one profile file; errors name the file.
fn read_profile(path: &Path) -> Result<Profile, CliError> {
    let bytes = std::fs::read(path)
        .map_err(|e| CliError::Usage(format!("{}: cannot read: {e}", path.display())))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| CliError::Usage(format!("{}: not a UTF-8 text file", path.display())))?;
    parse_profile_text(&text).map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))
}

/// Profile files of a folder, sorted by name.
fn folder_files(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| CliError::Usage(format!("{}: cannot read folder: {e}", dir.display())))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && matches!(
                    p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()),
                    Some(ref e) if e == "csv" || e == "txt" || e == "asc"
                )
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(CliError::Usage(format!(
            "{}: no .csv, .txt or .asc profile files in this folder",
            dir.display()
        )));
    }
    Ok(files)
}

fn analyse(setup: &Setup, path: &Path) -> Result<(Profile, Report), CliError> {
    let profile = read_profile(path)?;
    let analysis = setup
        .engine
        .analyze(&profile, &setup.config, &setup.speeds)
        .map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))?;
    let warnings = check_quality(&profile);
    Ok((profile, Report { analysis, warnings }))
}

/// Runs `weldforce compute`.
pub fn run(args: ComputeArgs) -> Result<(), CliError> {
    let setup = setup(&args)?;
    if let Some(dir) = &args.history {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Usage(format!("{}: cannot create: {e}", dir.display())))?;
    }
    if args.input.is_dir() {
        return run_folder(&args, &setup);
    }
    let (profile, analysis) = analyse(&setup, &args.input)?;
    if let Some(dir) = &args.history {
        write_histories(&setup, &profile, &args.input, dir)?;
    }
    let mut out = std::io::stdout().lock();
    let written = match args.format {
        Format::Json => serde_json::to_writer(&mut out, &analysis)
            .map_err(CliError::json_output)
            .and_then(|_| writeln!(out).map_err(CliError::output)),
        Format::Table => write!(out, "{}", table(&args.input, &analysis)).map_err(CliError::output),
    };
    written
}

fn run_folder(args: &ComputeArgs, setup: &Setup) -> Result<(), CliError> {
    let files = folder_files(&args.input)?;
    let done = AtomicUsize::new(0);
    let progress = Progress::new(files.len());
    let outcomes: Vec<Result<FileResult, CliError>> = files
        .par_iter()
        .map(|path| {
            let r = analyse(setup, path).and_then(|(profile, report)| {
                if let Some(dir) = &args.history {
                    write_histories(setup, &profile, path, dir)?;
                }
                Ok(FileResult {
                    file: path.display().to_string(),
                    report,
                })
            });
            progress.tick(done.fetch_add(1, Ordering::Relaxed) + 1);
            r
        })
        .collect();
    progress.finish();
    let mut results = Vec::new();
    let mut failures = 0;
    for o in outcomes {
        match o {
            Ok(r) => results.push(r),
            Err(e) => {
                failures += 1;
                eprintln!("weldforce: {e}");
            }
        }
    }
    let mut out = std::io::stdout().lock();
    let w = CliError::output;
    match args.format {
        Format::Json => {
            serde_json::to_writer(&mut out, &serde_json::json!({ "files": results }))
                .map_err(CliError::json_output)?;
            writeln!(out).map_err(w)?;
        }
        Format::Table => {
            for r in &results {
                write!(out, "{}", table(Path::new(&r.file), &r.report)).map_err(w)?;
            }
        }
    }
    if failures > 0 {
        return Err(CliError::Usage(format!(
            "{failures} of {} files could not be computed (see above)",
            files.len()
        )));
    }
    Ok(())
}

/// A progress bar on stderr, drawn only when stderr is a terminal.
struct Progress {
    total: usize,
    enabled: bool,
}

impl Progress {
    fn new(total: usize) -> Self {
        Self {
            total,
            enabled: std::io::stderr().is_terminal(),
        }
    }

    fn tick(&self, done: usize) {
        if !self.enabled {
            return;
        }
        // Redraw about 200 times over the run, and at the end.
        let step = (self.total / 200).max(1);
        if !done.is_multiple_of(step) && done != self.total {
            return;
        }
        let width = 40;
        let filled = width * done / self.total.max(1);
        eprint!(
            "\r[{}{}] {done}/{} files",
            "=".repeat(filled),
            " ".repeat(width - filled),
            self.total
        );
    }

    fn finish(&self) {
        if self.enabled {
            eprintln!();
        }
    }
}

/// Writes one CSV per speed and direction: `<stem>_<speed>kmh_<direction>.csv`.
fn write_histories(
    setup: &Setup,
    profile: &Profile,
    input: &Path,
    dir: &Path,
) -> Result<(), CliError> {
    let stem = input
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("profile");
    for &speed in &setup.speeds {
        for direction in Direction::BOTH {
            // About one point per 10 µs of overpass, between 500 and 20 000 points.
            let overpass_s = profile.length_mm() * 1e-3 / (speed / 3.6);
            let points = ((overpass_s / 10e-6) as usize).clamp(500, 20_000);
            let h = setup
                .engine
                .history(profile, &setup.config, speed, direction, points)
                .map_err(|e| CliError::Usage(format!("{}: {e}", input.display())))?;
            let csv = history_csv(
                &h.t_ms,
                &h.force_kn,
                &h.wheel_mm,
                &h.rail_mm,
                &h.excitation_mm,
            );
            let path = dir.join(format!("{stem}_{}kmh_{direction}.csv", fmt_speed(speed)));
            std::fs::write(&path, csv)
                .map_err(|e| CliError::Runtime(format!("{}: cannot write: {e}", path.display())))?;
        }
    }
    Ok(())
}

/// A time history as CSV: `t_ms,force_kn,wheel_mm,rail_mm,excitation_mm`.
pub(super) fn history_csv(
    t_ms: &[f64],
    force_kn: &[f64],
    wheel_mm: &[f64],
    rail_mm: &[f64],
    excitation_mm: &[f64],
) -> String {
    let mut csv = String::from("t_ms,force_kn,wheel_mm,rail_mm,excitation_mm\n");
    for i in 0..t_ms.len() {
        csv.push_str(&format!(
            "{:.6},{:.6},{:.9},{:.9},{:.9}\n",
            t_ms[i], force_kn[i], wheel_mm[i], rail_mm[i], excitation_mm[i]
        ));
    }
    csv
}

/// A number for a file name or table: without decimals when whole (`140`, `2.5`).
pub(super) fn fmt_speed(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// The human-readable table.
fn table(input: &Path, report: &Report) -> String {
    let a = &report.analysis;
    let mut s = format!(
        "{}: {} samples at {} mm; max |inclination| {:.3} mrad (5 mm basis), {:.3} mrad (25 mm basis)\n",
        input.display(),
        a.samples,
        a.sample_interval_mm,
        a.max_abs_inclination_mrad,
        a.max_abs_inclination_25mm_mrad
    );
    s.push_str(&format!(
        "{:>8} {:>8} {:>10} {:>10} {:>10} {:>9} {:>9} {:>6} {:>6} {:>7} {:>8}  flags\n",
        "km/h",
        "dir",
        "max kN",
        "min kN",
        "max|F| kN",
        "t_max ms",
        "x_max mm",
        "DAF",
        "QI",
        "contact",
        "loss ms"
    ));
    for r in &a.results {
        let mut flags = Vec::new();
        if r.qi > 1.0 {
            flags.push("QI>1");
        }
        if r.contact_loss {
            flags.push("contact-loss");
        }
        if r.outside_linear_range {
            flags.push("DAF>2");
        }
        s.push_str(&format!(
            "{:>8} {:>8} {:>10.2} {:>10.2} {:>10.2} {:>9.3} {:>9.1} {:>6.3} {:>6.2} {:>7} {:>8.2}  {}\n",
            fmt_speed(r.speed_kmh),
            r.direction.as_str(),
            r.max_force_kn,
            r.min_force_kn,
            r.max_abs_force_kn,
            r.time_of_max_ms,
            r.position_of_max_mm,
            r.daf,
            r.qi,
            r.contact_model.as_str(),
            r.contact_loss_ms,
            flags.join(" ")
        ));
    }
    // Under the file's table, so a folder run keeps each file's warnings with its numbers.
    for w in &report.warnings {
        s.push_str(&format!(
            "warning: {} at {:.1} mm: {}\n",
            w.code.as_str(),
            w.position_mm,
            w.detail
        ));
    }
    s
}
