use clap::Parser;

fn main() {
    let cli = match weldforce::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return;
        }
        Err(e) => {
            // One line for the person at the terminal; clap's full text carries usage hints.
            let text = e.render().to_string();
            let line = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("invalid arguments");
            eprintln!("weldforce: {}", line.trim_start_matches("error: "));
            std::process::exit(2);
        }
    };
    if let Err(e) = weldforce::cli::run(cli) {
        eprintln!("weldforce: {e}");
        std::process::exit(e.exit_code());
    }
}
