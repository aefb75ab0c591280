//! The README's shell examples cannot rot: its blocks are `examples/compute.sh` and
//! `examples/readme.sh` verbatim, every `examples/` file it names exists, and both scripts run
//! with the built binary on PATH — the service one against a fresh `weldforce serve` and
//! against `weldforce demo`.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_weldforce");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// Longest a script may run (the service computes a few measurements; the demo's own first).
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(180);
/// Longest a service may take to print its address.
const START_TIMEOUT: Duration = Duration::from_secs(120);

fn readme() -> String {
    std::fs::read_to_string(Path::new(ROOT).join("README.md")).expect("README.md")
}

/// The fenced block after the marker line `<!-- {script} -->`, without its fences.
fn block_after_marker(readme: &str, script: &str) -> String {
    let marker = format!("<!-- {script} -->");
    let mut lines = readme.lines().skip_while(|l| l.trim() != marker);
    assert!(lines.next().is_some(), "README has no marker {marker}");
    let open = lines.next().unwrap_or_default();
    assert!(
        open.starts_with("```"),
        "a fenced block right after {marker}, got {open:?}"
    );
    let mut out = String::new();
    for l in lines.by_ref() {
        if l.starts_with("```") {
            return out;
        }
        out.push_str(l);
        out.push('\n');
    }
    panic!("the block after {marker} is not closed");
}

#[test]
fn readme_blocks_are_the_scripts_verbatim() {
    let text = readme();
    for script in ["examples/compute.sh", "examples/readme.sh"] {
        let file = std::fs::read_to_string(Path::new(ROOT).join(script)).expect(script);
        let block = block_after_marker(&text, script);
        assert!(
            block == file,
            "the README block after <!-- {script} --> differs from {script}: copy the file into it"
        );
    }
}

#[test]
fn every_example_file_the_readme_names_exists() {
    let text = readme();
    let mut named = 0;
    for (i, _) in text.match_indices("examples/") {
        let name: String = text[i..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || "/._-".contains(*c))
            .collect();
        let name = name.trim_end_matches('.');
        if name == "examples/" {
            continue;
        }
        assert!(Path::new(ROOT).join(name).is_file(), "README names {name}");
        named += 1;
    }
    assert!(named >= 6, "only {named} example paths in the README");
    // The sample moved to examples/: no reference to the old place is left.
    assert!(
        !text.contains("samples/weld"),
        "README still names samples/"
    );
}

/// PATH with the built binary's folder first, as after `cargo install --path .`.
fn path_with_binary() -> std::ffi::OsString {
    let dir = Path::new(BIN)
        .parent()
        .expect("binary folder")
        .to_path_buf();
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(dir).chain(std::env::split_paths(&rest))).expect("PATH")
}

/// Runs `bash script` from the repository root with `env`; killed after [`SCRIPT_TIMEOUT`].
fn run_script(script: &str, env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new("bash");
    cmd.arg(script)
        .current_dir(ROOT)
        .env("PATH", path_with_binary())
        .env_remove("WELDFORCE_URL")
        .env_remove("TOKEN")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let child = cmd.spawn().expect("bash runs");
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(SCRIPT_TIMEOUT) {
        Ok(out) => out.expect("script output"),
        Err(_) => {
            // Only the script's own bash: its curl children end with it or time out.
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
            panic!("{script} did not finish within {SCRIPT_TIMEOUT:?}");
        }
    }
}

/// A started `weldforce serve` or `weldforce demo`: stopped (SIGTERM, then SIGKILL) on drop.
struct Service {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Drop for Service {
    fn drop(&mut self) {
        // Graceful stop first (SIGTERM), then the hard way; always reaped.
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Service {
    fn start(args: &[&str], db: &Path) -> Service {
        let mut child = Command::new(BIN)
            .args(args)
            .arg("--database")
            .arg(db)
            .args(["--workers", "2"])
            .env_remove("WELDFORCE_LISTEN")
            .env_remove("WELDFORCE_DATABASE")
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn weldforce");
        let stdout = child.stdout.take().expect("stdout");
        let (tx, lines) = mpsc::channel();
        // Keeps draining stdout so the service never blocks on a full pipe.
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Service { child, lines }
    }

    /// The next stdout line starting with `prefix`, within [`START_TIMEOUT`].
    fn line_starting(&self, prefix: &str) -> String {
        let deadline = Instant::now() + START_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .lines
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no line starting with {prefix:?} in time"));
            if line.starts_with(prefix) {
                return line;
            }
        }
    }
}

/// An admin token made with `weldforce token create` on the database at `db`.
fn admin_token(db: &Path) -> String {
    common::cli_token(db, "admin")
}

/// `http://HOST:PORT` from the text after `http://` up to the first `/`, `,` or space.
fn base_url(after: &str) -> String {
    let at = after.find("http://").expect("a URL") + "http://".len();
    let host: String = after[at..]
        .chars()
        .take_while(|c| !"/, ".contains(*c))
        .collect();
    format!("http://{host}")
}

/// Runs examples/readme.sh against `url` with `token` and checks what each step answers.
fn check_readme_script(url: &str, token: &str) -> String {
    let out = run_script(
        "examples/readme.sh",
        &[("WELDFORCE_URL", url), ("TOKEN", token)],
    );
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "readme.sh against {url}: {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    let count = |s: &str| stdout.matches(s).count();
    assert!(count("\n## ") + 1 >= 10, "every step ran: {stdout}");
    assert_eq!(count("\"accepted_ids\""), 3, "three uploads: {stdout}");
    assert_eq!(count("\"status\":\"succeeded\""), 3, "three jobs: {stdout}");
    // The maintenance list (5 welds, the latest measurement of each) and the measurement.
    let list = stdout
        .lines()
        .find(|l| l.contains("\"sort\":\"-max_abs_force_kn\""))
        .expect("the maintenance list");
    assert_eq!(list.matches("\"weld_id\":").count(), 5, "{list}");
    assert!(stdout.contains("\"measurement_id\":\"m-2026-03-10-km10.148-R\""));
    assert!(
        stdout.contains("\"results\":[{"),
        "computed results: {stdout}"
    );
    assert!(stdout.contains("\"welds\":5"), "statistics over 5 welds");
    // The export: a header and every one of the 7 measurements at 140 km/h.
    assert!(stdout.contains("section_id,rail,line_speed_kmh,weld_id"));
    assert_eq!(count("\nA2-km10,54E1,140,"), 7, "{stdout}");
    stdout
}

#[test]
fn compute_examples_run() {
    let out = run_script("examples/compute.sh", &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "compute.sh: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.matches("## ").count(), 4, "{stdout}");
    for needle in [
        "examples/weld.csv: 201 samples",
        "\"max_abs_inclination_25mm_mrad\"",
        "examples/weld-railprof.txt: 241 samples",
        "examples/weld-contact-loss.csv: 201 samples",
        " hertz ",
    ] {
        assert!(stdout.contains(needle), "{needle} not in {stdout}");
    }
}

#[test]
fn readme_examples_run_against_a_fresh_serve() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db: PathBuf = dir.path().join("fresh.db");
    let token = admin_token(&db);
    let service = Service::start(&["serve", "--listen", "127.0.0.1:0"], &db);
    let line = service.line_starting("weldforce serve: listening on http://");
    let url = base_url(&line);
    assert!(
        line.ends_with(&format!(", dashboard {url}/dashboard")),
        "{line}"
    );
    assert!(!url.ends_with(":0"), "the real port: {line}");
    check_readme_script(&url, &token);
    // A second run changes nothing and still succeeds (the section exists, uploads are no-ops).
    let again = check_readme_script(&url, &token);
    assert!(
        !again.contains("\"line_speed_kmh\":140.0,\"rail\""),
        "{again}"
    );
}

#[test]
fn readme_examples_run_against_the_demo() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("demo.db");
    let service = Service::start(
        &[
            "demo",
            "--listen",
            "127.0.0.1:0",
            "--welds-per-section",
            "20",
        ],
        &db,
    );
    // The sign-in link comes first; the script runs once the plain dashboard URL is printed.
    let first = service
        .lines
        .recv_timeout(START_TIMEOUT)
        .expect("the demo printed in time");
    assert!(first.starts_with("open the dashboard"), "{first}");
    let url = base_url(&service.line_starting("dashboard: http://"));
    // The demo prints a read token; uploads and a new section need an admin one.
    let token = admin_token(&db);
    check_readme_script(&url, &token);
}

/// The README's Studies section shows commands (`$ …`) with their output: each is run in a
/// scratch folder and every line shown must be a line of its real output, in order (a line
/// `…` stands for lines left out).
#[test]
fn the_studies_section_shows_real_output() {
    let text = readme();
    let start = text
        .find("<!-- studies:")
        .expect("README has the studies marker");
    let end = start
        + text[start..]
            .find("### Studies on the dashboard")
            .expect("the studies section ends");
    let mut commands: Vec<(String, Vec<String>)> = Vec::new();
    let mut in_block = false;
    for l in text[start..end].lines() {
        if l.starts_with("```") {
            in_block = l.starts_with("```console");
            continue;
        }
        if !in_block {
            continue;
        }
        match l.strip_prefix("$ ") {
            Some(cmd) => commands.push((cmd.to_string(), Vec::new())),
            None => commands
                .last_mut()
                .expect("output follows a command")
                .1
                .push(l.to_string()),
        }
    }
    assert!(commands.len() >= 5, "{} commands", commands.len());
    let dir = tempfile::tempdir().unwrap();
    for (cmd, shown) in &commands {
        let out = Command::new("bash")
            .arg("-c")
            .arg(format!("set -o pipefail; {{ {cmd} ; }} 2>&1"))
            .current_dir(dir.path())
            .env("PATH", path_with_binary())
            .output()
            .expect("bash runs");
        let real = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{cmd}: {real}");
        let real: Vec<&str> = real.lines().map(str::trim_end).collect();
        let mut at = 0;
        let mut gap = false;
        for line in shown {
            if line.trim() == "…" {
                gap = true;
                continue;
            }
            let found = real[at..].iter().position(|r| *r == line.trim_end());
            match found {
                Some(0) => at += 1,
                Some(k) if gap => at += k + 1,
                _ => panic!(
                    "{cmd}: the README shows\n{line}\nbut the output is\n{}",
                    real.join("\n")
                ),
            }
            gap = false;
        }
    }
}
