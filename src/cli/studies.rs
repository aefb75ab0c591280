//! `weldforce ramp` and `weldforce spectrum`: the paper's studies of the model (Section 7) on
//! the command line — P1 and P2 of a single ramp against basis length, speed and any one
//! track or vehicle parameter (Figs. 4–8), and the force spectrum (Fig. 3).

use super::compute::fmt_speed;
use super::model_args::ModelArgs;
use super::CliError;
use crate::analysis::studies::{ramp_history, ramp_study, RampHistory, RampRow};
use crate::analysis::AnalysisError;
use crate::model::{
    force_spectrum, Engine, MAX_RAMP_BASIS_M, MIN_RAMP_BASIS_M, MIN_SPECTRUM_STEP_HZ,
};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Output formats of `ramp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RampFormat {
    /// Human-readable table.
    Table,
    /// One JSON object.
    Json,
}

/// Output formats of `spectrum`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SpectrumFormat {
    /// One JSON object.
    Json,
    /// `frequency_hz,force_per_irregularity_n_per_m` rows (the peaks go to stderr).
    Csv,
}

/// `--vary NAME=V1,V2,...`: one model parameter and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// Flag name without dashes (`support-stiffness`).
    pub name: String,
    /// Values as given.
    pub values: Vec<String>,
}

fn parse_vary(s: &str) -> Result<Vary, String> {
    let (name, values) = s
        .split_once('=')
        .ok_or_else(|| "expected NAME=V1,V2,... (e.g. support-stiffness=25e6,50e6)".to_string())?;
    let name = name.trim().trim_start_matches("--").to_string();
    if !ModelArgs::NAMES.contains(&name.as_str()) {
        return Err(format!(
            "unknown parameter '{name}'; one of {}",
            ModelArgs::NAMES.join(", ")
        ));
    }
    let values: Vec<String> = values
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if values.is_empty() || values.len() > 100 {
        return Err("give 1 to 100 values after '='".into());
    }
    // Every value is checked now, so a bad one fails before any computation.
    for v in &values {
        ModelArgs::default().with(&name, v)?;
    }
    Ok(Vary { name, values })
}

/// Arguments of `weldforce ramp`.
#[derive(Debug, clap::Args)]
pub struct RampArgs {
    /// Inclination of the ramp (mrad); forces scale linearly with it.
    #[arg(
        long,
        value_name = "MRAD",
        default_value_t = 2.0,
        allow_hyphen_values = true
    )]
    pub inclination_mrad: f64,
    /// Basis lengths of the ramp (mm), comma-separated; 1 mm to 2 m.
    #[arg(
        long,
        value_name = "MM,...",
        value_delimiter = ',',
        default_value = "25,400"
    )]
    pub basis_mm: Vec<f64>,
    /// Train speeds (km/h), comma-separated.
    #[arg(
        long,
        value_name = "KMH,...",
        value_delimiter = ',',
        default_value = "40,80,140,200,300"
    )]
    pub speeds_kmh: Vec<f64>,
    /// Rail, track (support) and vehicle parameters.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Repeat the study for several values of one parameter (a flag name above without its
    /// dashes): e.g. support-stiffness=25e6,50e6,100e6 or rail=54E1,60E1; overrides that flag.
    #[arg(long, value_name = "NAME=V1,V2,...", value_parser = parse_vary)]
    pub vary: Option<Vary>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = RampFormat::Table)]
    pub format: RampFormat,
    /// Also write each time history (t_ms, force_kn, wheel_mm, rail_mm, excitation_mm) as CSV here.
    #[arg(long, value_name = "DIR")]
    pub history: Option<PathBuf>,
}

/// One row of `ramp`'s answer: the ramp's peaks and, with `--vary`, the parameter's value.
#[derive(Debug, Serialize)]
struct Row {
    #[serde(skip_serializing_if = "Option::is_none")]
    varied_parameter: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    varied_value: Option<serde_json::Value>,
    /// The varied value as given, for the table.
    #[serde(skip)]
    label: String,
    #[serde(flatten)]
    peaks: RampRow,
}

/// One parameter set of the study: its label (the varied value) and its engine.
struct Case {
    value: Option<String>,
    engine: Engine,
}

fn cases(args: &RampArgs) -> Result<Vec<Case>, CliError> {
    let engine = |m: &ModelArgs| {
        let p = m.params()?;
        Engine::new(p).map_err(|e| CliError::Usage(e.to_string()))
    };
    match &args.vary {
        None => Ok(vec![Case {
            value: None,
            engine: engine(&args.model)?,
        }]),
        Some(v) => v
            .values
            .iter()
            .map(|x| {
                let m = args
                    .model
                    .with(&v.name, x)
                    .map_err(|e| CliError::Usage(format!("--vary: {e}")))?;
                let engine = engine(&m)
                    .map_err(|e| CliError::Usage(format!("--vary {}={x}: {e}", v.name)))?;
                Ok(Case {
                    value: Some(x.clone()),
                    engine,
                })
            })
            .collect(),
    }
}

fn check_ramp_args(args: &RampArgs) -> Result<(), CliError> {
    let i = args.inclination_mrad;
    if !(i.is_finite() && i > 0.0 && i <= 1000.0) {
        return Err(CliError::Usage(format!(
            "--inclination-mrad: must be a number > 0 and <= 1000, got {i}"
        )));
    }
    let (lo, hi) = (MIN_RAMP_BASIS_M * 1e3, MAX_RAMP_BASIS_M * 1e3);
    if let Some(b) = args
        .basis_mm
        .iter()
        .find(|b| !(b.is_finite() && (lo..=hi).contains(*b)))
    {
        return Err(CliError::Usage(format!(
            "--basis-mm: {b} must be within {lo}–{hi} mm"
        )));
    }
    Ok(())
}

/// Runs `weldforce ramp`.
pub fn run_ramp(args: RampArgs) -> Result<(), CliError> {
    check_ramp_args(&args)?;
    let cases = cases(&args)?;
    if let Some(dir) = &args.history {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Usage(format!("{}: cannot create: {e}", dir.display())))?;
    }
    let mut rows = Vec::new();
    for case in &cases {
        let peaks = ramp_study(
            &case.engine,
            args.inclination_mrad,
            &args.basis_mm,
            &args.speeds_kmh,
        )
        .map_err(study_error)?;
        for p in peaks {
            if let Some(dir) = &args.history {
                let h = ramp_history(&case.engine, args.inclination_mrad, p.basis_mm, p.speed_kmh)
                    .map_err(study_error)?;
                let name = history_name(&args, case.value.as_deref(), &p);
                write_history(&dir.join(name), &h)?;
            }
            let name = args.vary.as_ref().map(|v| v.name.clone());
            rows.push(Row {
                varied_value: case.value.as_ref().map(|x| {
                    // Presets stay names ("60E1" would parse as 600); the rest are numbers.
                    let preset = matches!(name.as_deref(), Some("rail" | "track-preset"));
                    x.parse::<f64>()
                        .ok()
                        .filter(|_| !preset)
                        .and_then(|n| serde_json::Number::from_f64(n).map(Into::into))
                        .unwrap_or_else(|| x.clone().into())
                }),
                varied_parameter: name,
                label: case.value.clone().unwrap_or_default(),
                peaks: p,
            });
        }
    }
    let mut out = std::io::stdout().lock();
    let w = CliError::output;
    match args.format {
        RampFormat::Json => {
            let answer = serde_json::json!({
                "inclination_mrad": args.inclination_mrad,
                "results": rows,
            });
            serde_json::to_writer(&mut out, &answer).map_err(CliError::json_output)?;
            writeln!(out).map_err(w)?;
        }
        RampFormat::Table => write!(out, "{}", ramp_table(&args, &rows)).map_err(w)?,
    }
    Ok(())
}

/// A study's error as a usage error; a bad speed names its flag.
fn study_error(e: AnalysisError) -> CliError {
    match e {
        AnalysisError::Speed(_) => CliError::Usage(format!("--speeds-kmh: {e}")),
        e => CliError::Usage(e.to_string()),
    }
}

/// `ramp_<basis>mm_<speed>kmh[_<name>-<value>].csv`.
fn history_name(args: &RampArgs, value: Option<&str>, p: &RampRow) -> String {
    let vary = match (&args.vary, value) {
        (Some(v), Some(x)) => format!("_{}-{}", v.name, x.replace(['/', '\\'], "_")),
        _ => String::new(),
    };
    format!(
        "ramp_{}mm_{}kmh{vary}.csv",
        fmt_speed(p.basis_mm),
        fmt_speed(p.speed_kmh)
    )
}

fn write_history(path: &Path, h: &RampHistory) -> Result<(), CliError> {
    let csv = super::compute::history_csv(
        &h.t_ms,
        &h.force_kn,
        &h.wheel_mm,
        &h.rail_mm,
        &h.excitation_mm,
    );
    std::fs::write(path, csv)
        .map_err(|e| CliError::Runtime(format!("{}: cannot write: {e}", path.display())))
}

fn ramp_table(args: &RampArgs, rows: &[Row]) -> String {
    let mut s = format!(
        "ramp of {} mrad; P1 = first maximum after the ramp starts, P2 = broad maximum while it rises (— : does not develop)\n",
        fmt_speed(args.inclination_mrad)
    );
    let vary = args.vary.as_ref().map(|v| v.name.as_str());
    if let Some(n) = vary {
        s.push_str(&format!("{n:>18} "));
    }
    s.push_str(&format!(
        "{:>9} {:>9} {:>9} {:>7} {:>9} {:>7} {:>9} {:>9}\n",
        "basis mm", "km/h", "P1 kN", "P1 ms", "P2 kN", "P2 ms", "max kN", "min kN"
    ));
    for r in rows {
        if vary.is_some() {
            s.push_str(&format!("{:>18} ", r.label));
        }
        let p = &r.peaks;
        let opt = |x: Option<f64>, d: usize| x.map_or("—".to_string(), |v| format!("{v:.d$}"));
        s.push_str(&format!(
            "{:>9} {:>9} {:>9.2} {:>7.3} {:>9} {:>7} {:>9.2} {:>9.2}\n",
            fmt_speed(p.basis_mm),
            fmt_speed(p.speed_kmh),
            p.p1_kn,
            p.p1_time_ms,
            opt(p.p2_kn, 2),
            opt(p.p2_time_ms, 2),
            p.max_force_kn,
            p.min_force_kn
        ));
    }
    s
}

/// Arguments of `weldforce spectrum`.
#[derive(Debug, clap::Args)]
pub struct SpectrumArgs {
    /// Rail, track (support) and vehicle parameters.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Highest frequency (Hz).
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 3000.0,
        allow_hyphen_values = true
    )]
    pub max_hz: f64,
    /// Frequency step (Hz), also the lowest frequency.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    pub step_hz: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = SpectrumFormat::Json)]
    pub format: SpectrumFormat,
}

/// Runs `weldforce spectrum`.
pub fn run_spectrum(args: SpectrumArgs) -> Result<(), CliError> {
    let params = args.model.params()?;
    let flag = if args.step_hz.is_finite() && args.step_hz >= MIN_SPECTRUM_STEP_HZ {
        "--max-hz"
    } else {
        "--step-hz"
    };
    let s = force_spectrum(&params, args.max_hz, args.step_hz)
        .map_err(|e| CliError::Usage(format!("{flag}: {e}")))?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let w = CliError::output;
    match args.format {
        SpectrumFormat::Json => {
            serde_json::to_writer(&mut out, &s).map_err(CliError::json_output)?;
            writeln!(out).map_err(w)?;
        }
        SpectrumFormat::Csv => {
            writeln!(out, "frequency_hz,force_per_irregularity_n_per_m").map_err(w)?;
            for (f, m) in s
                .frequencies_hz
                .iter()
                .zip(&s.force_per_irregularity_n_per_m)
            {
                writeln!(out, "{f},{m:.6e}").map_err(w)?;
            }
            let peaks: Vec<String> = s.peaks_hz.iter().map(|f| format!("{f:.2}")).collect();
            eprintln!("peaks (Hz): {}", peaks.join(", "));
        }
    }
    out.flush().map_err(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_names_a_flag_and_its_values() {
        let v = parse_vary("support-stiffness=25e6, 50e6,100e6").unwrap();
        assert_eq!(v.name, "support-stiffness");
        assert_eq!(v.values, ["25e6", "50e6", "100e6"]);
        assert_eq!(parse_vary("rail=54E1,60E1").unwrap().values.len(), 2);
        for bad in [
            "support-stiffness",
            "stiffness=1",
            "support-stiffness=",
            "support-stiffness=abc",
        ] {
            assert!(parse_vary(bad).is_err(), "{bad}");
        }
    }
}
