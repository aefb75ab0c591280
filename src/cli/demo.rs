//! `weldforce demo`: the service on a fresh database seeded with the synthetic network of
//! [`crate::synth`], so that a newcomer sees every page with one command.
//!
//! The network is uploaded through the service's own API (in-process), exactly as a trolley
//! would upload it; the workers then compute the forces in the background while the
//! dashboard is already up. The command prints a one-time sign-in link that opens the
//! dashboard directly, the plain dashboard URL and a read token.

use super::serve::{bind, link_addr, serve_until_signal};
use super::CliError;
use crate::app::{AppState, ServiceConfig};
use crate::store::tokens::{self, Scope};
use crate::store::Database;
use crate::synth::{self, NetworkConfig, SynthMeasurement};
use axum::body::Body;
use axum::http::{header, Method, Request, StatusCode};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tower::ServiceExt;

/// Measurements per upload batch while seeding.
const SEED_BATCH: usize = 500;
/// Lifetime of the printed one-time sign-in link.
const LINK_TTL: Duration = Duration::from_secs(24 * 3600);

/// Arguments of `weldforce demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Address and port to listen on (port 0: any free port; the URL shows the real one).
    #[arg(
        long,
        env = "WELDFORCE_LISTEN",
        default_value = "127.0.0.1:8080",
        value_name = "ADDR:PORT"
    )]
    pub listen: String,
    /// SQLite database file to create; it must not exist yet (default: a new file in the
    /// system's temporary directory). Or a postgres:// URL of an empty database.
    #[arg(long, env = "WELDFORCE_DATABASE", value_name = "PATH|URL")]
    pub database: Option<Database>,
    /// Welds per track section (5 sections; about 15 % are measured twice).
    #[arg(long, default_value_t = 500, value_name = "N")]
    pub welds_per_section: usize,
    /// Seed of the synthetic network (the same seed gives the same network).
    #[arg(long, default_value_t = synth::DEFAULT_SEED, value_name = "SEED")]
    pub seed: u64,
    /// Computation threads (default: the number of cores).
    #[arg(long, env = "WELDFORCE_WORKERS", value_name = "N")]
    pub workers: Option<usize>,
    /// Also allow reads without a token.
    #[arg(long, env = "WELDFORCE_PUBLIC_READ", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false, num_args = 0..=1, default_missing_value = "true")]
    pub public_read: bool,
}

/// A database path that does not exist yet in the temporary directory.
fn fresh_temp_path() -> PathBuf {
    let stamp = time::OffsetDateTime::now_utc().unix_timestamp();
    std::env::temp_dir().join(format!(
        "weldforce-demo-{}-{stamp}-{}.db",
        std::process::id(),
        crate::store::random_hex(3)
    ))
}

/// Refuses to seed into an existing, non-empty file: the demo never mixes with real data.
fn check_fresh(path: &Path) -> Result<(), CliError> {
    match std::fs::metadata(path) {
        Ok(m) if m.len() > 0 => Err(CliError::Usage(format!(
            "database {} exists; the demo seeds a fresh database: remove it or pass another --database",
            path.display()
        ))),
        _ => Ok(()),
    }
}

/// Sends one request through the router in-process and checks its status.
async fn call(
    app: &axum::Router,
    method: Method,
    uri: &str,
    token: &str,
    body: Vec<u8>,
    ok: &[StatusCode],
) -> Result<(), CliError> {
    let req = Request::builder()
        .method(method)
        .uri(uri)
        .header(header::AUTHORIZATION, format!("Bearer {token}"))
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body))
        .map_err(|e| CliError::Runtime(format!("seed request: {e}")))?;
    let resp = app
        .clone()
        .oneshot(req)
        .await
        .map_err(|e| CliError::Runtime(format!("seed request {uri}: {e}")))?;
    let status = resp.status();
    if ok.contains(&status) {
        return Ok(());
    }
    let bytes = axum::body::to_bytes(resp.into_body(), 64 * 1024)
        .await
        .unwrap_or_default();
    Err(CliError::Runtime(format!(
        "seeding failed: {uri} answered {status}: {}",
        String::from_utf8_lossy(&bytes)
    )))
}

/// Uploads the synthetic network through the API; returns (sections, measurements).
async fn seed(
    app: &axum::Router,
    token: &str,
    cfg: &NetworkConfig,
) -> Result<(usize, usize), CliError> {
    let net = tokio::task::spawn_blocking({
        let cfg = cfg.clone();
        move || synth::network(&cfg)
    })
    .await
    .map_err(|e| CliError::Runtime(format!("generating the network: {e}")))?;
    let to_json = |v: &serde_json::Value| serde_json::to_vec(v).unwrap_or_default();
    for s in &net.sections {
        let body = serde_json::to_value(s).map_err(|e| CliError::Runtime(e.to_string()))?;
        call(
            app,
            Method::POST,
            "/api/v1/sections",
            token,
            to_json(&body),
            &[StatusCode::CREATED, StatusCode::OK],
        )
        .await?;
    }
    for s in &net.sections {
        let items: Vec<&SynthMeasurement> = net.section_measurements(&s.section_id).collect();
        for chunk in items.chunks(SEED_BATCH) {
            let body = serde_json::json!({ "measurements": chunk });
            call(
                app,
                Method::POST,
                &format!("/api/v1/sections/{}/measurements", s.section_id),
                token,
                to_json(&body),
                &[StatusCode::ACCEPTED, StatusCode::OK, StatusCode::CREATED],
            )
            .await?;
        }
    }
    Ok((net.sections.len(), net.measurements.len()))
}

/// Logs computation progress until every measurement has results, then says so on stdout.
async fn report_progress(state: AppState) {
    let mut last = -1;
    loop {
        tokio::time::sleep(Duration::from_secs(2)).await;
        let Ok(p) = crate::store::views::progress(&state.db).await else {
            continue;
        };
        if p.computed != last {
            eprintln!("computed {} of {} measurements", p.computed, p.measurements);
            last = p.computed;
        }
        if p.measurements > 0 && p.computed >= p.measurements {
            println!("all {} measurements computed", p.measurements);
            return;
        }
    }
}

/// Removes a database file and its WAL companions (errors ignored: they may not exist).
fn remove_database(path: &Path) {
    for suffix in ["", "-wal", "-shm"] {
        let mut p = path.to_path_buf().into_os_string();
        p.push(suffix);
        let _ = std::fs::remove_file(PathBuf::from(p));
    }
}

/// The demo: bind, then create, seed and serve; a database the demo chose is removed at the end.
async fn demo(args: DemoArgs, config: ServiceConfig) -> Result<(), CliError> {
    // Bind before anything is created: a taken port fails with nothing left behind.
    let listener = bind(config.listen).await?;
    let addr = link_addr(listener.local_addr().unwrap_or(config.listen));
    let db_path = config.database.clone();
    let owned_db = args.database.is_none();
    let result = seed_and_serve(&args, config, listener, addr).await;
    if owned_db {
        // A database the demo chose itself is not kept (pass --database to keep one), and
        // one left by a failed start would only fill the temporary directory.
        if let Some(path) = db_path.sqlite_path() {
            remove_database(path);
            if result.is_ok() {
                eprintln!("removed the demo database {}", path.display());
            }
        }
    }
    result
}

/// Creates and seeds the database, then serves on `listener` until SIGINT/SIGTERM.
async fn seed_and_serve(
    args: &DemoArgs,
    config: ServiceConfig,
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
) -> Result<(), CliError> {
    let db_path = config.database.clone();
    let state = AppState::new(config)
        .await
        .map_err(|e| CliError::Runtime(format!("cannot create the database: {e}")))?;
    // The demo never mixes with real data: a PostgreSQL database must hold no section yet
    // (an SQLite file was checked before it was created).
    let served = match crate::store::sections::list(&state.db, 1, 0).await {
        Ok(existing) if existing.is_empty() => {
            run_demo(args, &state, listener, addr, &db_path).await
        }
        Ok(_) => Err(CliError::Usage(format!(
            "database {db_path} holds sections already; the demo seeds a fresh database: \
             pass an empty one"
        ))),
        Err(e) => Err(CliError::Runtime(format!("cannot read the database: {e}"))),
    };
    state.db.close().await;
    served
}

/// Seeds the open database, starts the workers and serves until SIGINT/SIGTERM.
async fn run_demo(
    args: &DemoArgs,
    state: &AppState,
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    db_path: &Database,
) -> Result<(), CliError> {
    let (admin, _) = tokens::create(&state.db, Scope::Admin, "demo seeding")
        .await
        .map_err(|e| CliError::Runtime(format!("cannot create a token: {e}")))?;
    let (read, _) = tokens::create(&state.db, Scope::Read, "demo dashboard")
        .await
        .map_err(|e| CliError::Runtime(format!("cannot create a token: {e}")))?;
    let app = crate::web::router(state.clone());
    let net_cfg = NetworkConfig {
        seed: args.seed,
        welds_per_section: args.welds_per_section,
        ..NetworkConfig::default()
    };
    let (n_sections, n_meas) = seed(&app, &admin, &net_cfg).await?;
    let link = crate::dashboard::one_time_link(state, &read, LINK_TTL)
        .await
        .map_err(|e| CliError::Runtime(format!("cannot make a sign-in link: {e}")))?;
    // The link first: it is what a newcomer came for (request logs are quiet, see init_logging).
    println!("open the dashboard (one-time sign-in link, valid 24 h): http://{addr}{link}");
    println!(
        "weldforce demo: {n_sections} track sections, {} welds, {n_meas} measurements seeded into {}",
        n_sections * args.welds_per_section,
        db_path
    );
    println!("dashboard: http://{addr}/dashboard");
    println!("read token: {read}");
    println!(
        "forces are computed in the background; pages fill in as results arrive. Ctrl-C stops."
    );
    // After the printing: the workers' start-up logs (stale-result scan) follow the link.
    let workers = crate::jobs::start_workers(state);
    let progress = tokio::spawn(report_progress(state.clone()));
    // The same edge (timeouts and caps) and the same graceful stop as `serve`.
    serve_until_signal(listener, app, state, workers).await;
    progress.abort();
    Ok(())
}

/// Default log filter of the demo: warnings only. Per-request lines (target `weldforce::http`,
/// INFO) and the start-up notes would bury the sign-in link, which comes first; 5xx answers and
/// failures are WARN or ERROR and still shown. `RUST_LOG=info` brings the request log back.
const DEMO_LOG_FILTER: &str = "warn";

/// Installs the demo's log subscriber: text on stderr, `RUST_LOG` or [`DEMO_LOG_FILTER`].
fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEMO_LOG_FILTER));
    // A second initialisation (tests) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .try_init();
}

/// Runs `weldforce demo`.
pub fn run(args: DemoArgs) -> Result<(), CliError> {
    let listen: SocketAddr = args
        .listen
        .parse()
        .map_err(|_| CliError::Usage(format!("--listen '{}' is not ADDR:PORT", args.listen)))?;
    if !(1..=100_000).contains(&args.welds_per_section) {
        return Err(CliError::Usage(
            "--welds-per-section must be 1–100000".into(),
        ));
    }
    let defaults = ServiceConfig::default();
    let workers = args.workers.unwrap_or(defaults.workers);
    if !(1..=256).contains(&workers) {
        return Err(CliError::Usage(format!(
            "--workers {workers} is outside 1–256"
        )));
    }
    let database = match &args.database {
        Some(d) => {
            if let Some(p) = d.sqlite_path() {
                check_fresh(p)?;
            }
            d.clone()
        }
        None => Database::Sqlite(fresh_temp_path()),
    };
    let config = ServiceConfig {
        listen,
        database,
        workers,
        public_read: args.public_read,
        ..defaults
    };
    init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(format!("cannot start the runtime: {e}")))?;
    rt.block_on(demo(args, config))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcard_listen_links_to_loopback() {
        let a: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        assert_eq!(link_addr(a).to_string(), "127.0.0.1:8080");
        let b: SocketAddr = "192.0.2.1:9".parse().unwrap();
        assert_eq!(link_addr(b), b);
    }

    #[test]
    fn existing_database_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.db");
        assert!(check_fresh(&p).is_ok());
        std::fs::write(&p, b"data").unwrap();
        assert!(matches!(check_fresh(&p), Err(CliError::Usage(_))));
    }
}
