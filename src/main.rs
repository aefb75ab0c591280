use clap::Parser;

fn main() {
    let cli = match weldforce::cli::Cli::try_parse() {
        Ok(cli) => cli,
        // clap's whole message: the error, the usage line and "try '--help'" (exit 2), or
        // --help/--version on stdout (exit 0).
        Err(e) => e.exit(),
    };
    if let Err(e) = weldforce::cli::run(cli) {
        if e.exit_code() != 0 {
            eprintln!("weldforce: {e}");
        }
        std::process::exit(e.exit_code());
    }
}
