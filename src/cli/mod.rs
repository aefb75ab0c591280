//! Command-line interface: one subcommand per job. `main.rs` only calls [`run`].

pub mod bench;
pub mod compute;
pub mod demo;
pub mod model_args;
pub mod serve;
pub mod studies;
pub mod token;

use clap::{Parser, Subcommand};

/// A failed command: a one-line message and the process exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input or arguments: exit code 2.
    #[error("{0}")]
    Usage(String),
    /// The command could not complete for another reason: exit code 1.
    #[error("{0}")]
    Runtime(String),
    /// The reader of standard output went away (`| head`): stop quietly, exit code 0.
    #[error("output closed")]
    OutputClosed,
}

impl CliError {
    /// Process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Runtime(_) => 1,
            CliError::OutputClosed => 0,
        }
    }

    /// A failed write to standard output: [`CliError::OutputClosed`] for a closed pipe.
    pub fn output(e: std::io::Error) -> Self {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            CliError::OutputClosed
        } else {
            CliError::Runtime(e.to_string())
        }
    }

    /// A failed JSON write to standard output (see [`CliError::output`]).
    pub fn json_output(e: serde_json::Error) -> Self {
        match e.io_error_kind() {
            Some(std::io::ErrorKind::BrokenPipe) => CliError::OutputClosed,
            _ => CliError::Runtime(e.to_string()),
        }
    }
}

/// weldforce: dynamic wheel–rail contact forces at rail welds (Steenbergen 2008).
#[derive(Debug, Parser)]
#[command(name = "weldforce", version, about)]
pub struct Cli {
    /// The job to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Compute geometry metrics and contact forces of weld profile files.
    Compute(compute::ComputeArgs),
    /// Measure engine throughput (evaluations per second) on synthetic welds.
    Bench(bench::BenchArgs),
    /// Run the HTTP service over SQLite.
    Serve(serve::ServeArgs),
    /// Manage API tokens.
    Token(token::TokenArgs),
    /// Start the service on a fresh database seeded with a synthetic demo network.
    Demo(demo::DemoArgs),
    /// P1 and P2 of a single ramp against basis, speed and one parameter (Figs. 4–8).
    Ramp(studies::RampArgs),
    /// The contact force per unit irregularity over frequency (Fig. 3).
    Spectrum(studies::SpectrumArgs),
}

/// Parses the command line and runs the chosen subcommand.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Compute(a) => compute::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Serve(a) => serve::run(a),
        Command::Token(a) => token::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Ramp(a) => studies::run_ramp(a),
        Command::Spectrum(a) => studies::run_spectrum(a),
    }
}
