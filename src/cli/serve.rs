//! `weldforce serve`: the HTTP service over SQLite with background workers.

use super::CliError;
use crate::analysis::{AnalysisConfig, MAX_SPEED_KMH, MIN_SPEED_KMH};
use crate::app::{self, AppState, ServiceConfig, DEFAULT_BODY_LIMIT_BYTES};
use crate::geometry::{check_smoothing, QiTable};
use crate::http::server::{self, EdgeLimits};
use crate::model::ContactChoice;
use crate::stats::{LevelBasis, LevelScheme};
use crate::store::Database;
use std::net::SocketAddr;
use std::time::Duration;

/// Arguments of `weldforce serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address and port to listen on.
    #[arg(
        long,
        env = "WELDFORCE_LISTEN",
        default_value = "127.0.0.1:8080",
        value_name = "ADDR:PORT"
    )]
    pub listen: String,
    /// SQLite database file (created if missing), or a postgres:// URL of a database that
    /// several instances share; migrated on start.
    #[arg(
        long,
        env = "WELDFORCE_DATABASE",
        default_value = "weldforce.db",
        value_name = "PATH|URL"
    )]
    pub database: Database,
    /// Computation threads (default: the number of cores).
    #[arg(long, env = "WELDFORCE_WORKERS", value_name = "N")]
    pub workers: Option<usize>,
    /// Speeds computed for every weld, km/h, comma-separated; each section's line speed is always added.
    #[arg(
        long,
        env = "WELDFORCE_SPEEDS_KMH",
        default_value = "40,80,140,200,300",
        value_name = "LIST"
    )]
    pub speeds_kmh: String,
    /// QI limit table: admissible 25 mm inclination per speed, `SPEED_KMH:MRAD,...`.
    #[arg(
        long,
        env = "WELDFORCE_QI_LIMITS",
        default_value = "40:3.2,300:1.0",
        value_name = "TABLE"
    )]
    pub qi_limits: String,
    /// Width of the contact-patch running average (odd, 1–51).
    #[arg(
        long,
        env = "WELDFORCE_SMOOTHING_POINTS",
        default_value_t = 5,
        value_name = "N"
    )]
    pub smoothing_points: usize,
    /// Contact law of sections that choose none: `linear` (the paper's, Eq. 36), `hertz` (nonlinear, with loss of contact) or `auto` (linear, Hertz where the linear result leaves its validity).
    #[arg(
        long,
        env = "WELDFORCE_CONTACT",
        default_value = "auto",
        value_name = "linear|hertz|auto"
    )]
    pub contact: String,
    /// Intervention levels on the QI at the line speed, for sections that set none: thresholds (inclusive) `alert:0.8,intervention:1.0,immediate:1.5`; a level left out keeps its default.
    #[arg(
        long,
        env = "WELDFORCE_QI_LEVELS",
        value_name = "LEVELS",
        conflicts_with = "daf_levels"
    )]
    pub qi_levels: Option<String>,
    /// Intervention levels on the dynamic amplification factor (Q + max F)/Q at the line speed instead of the QI: `alert:1.5,intervention:2.0,immediate:2.5` (the defaults).
    #[arg(long, env = "WELDFORCE_DAF_LEVELS", value_name = "LEVELS")]
    pub daf_levels: Option<String>,
    /// Largest accepted request body in bytes (larger: 413).
    #[arg(long, env = "WELDFORCE_BODY_LIMIT_BYTES", default_value_t = DEFAULT_BODY_LIMIT_BYTES, value_name = "BYTES")]
    pub body_limit_bytes: usize,
    /// Most measurements in one upload batch.
    #[arg(
        long,
        env = "WELDFORCE_MAX_BATCH",
        default_value_t = 10_000,
        value_name = "N"
    )]
    pub max_batch: usize,
    /// Allow reads (GET of sections, measurements, welds, jobs, statistics, dashboard) without a token.
    #[arg(long, env = "WELDFORCE_PUBLIC_READ", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false, num_args = 0..=1, default_missing_value = "true")]
    pub public_read: bool,
    /// Lease of a claimed computation (seconds); extended while computing, re-queued when expired.
    #[arg(
        long,
        env = "WELDFORCE_LEASE_SECS",
        default_value_t = 30,
        value_name = "SECONDS"
    )]
    pub lease_secs: u64,
    /// Attempts before a measurement's computation is marked failed.
    #[arg(
        long,
        env = "WELDFORCE_MAX_ATTEMPTS",
        default_value_t = 3,
        value_name = "N"
    )]
    pub max_attempts: u32,
    /// Bound of the in-memory caches in MiB (engine kernels and engines 7/8, statistics answers 1/8), 16–1048576.
    #[arg(long, env = "WELDFORCE_CACHE_MB", default_value_t = app::DEFAULT_CACHE_MB, value_name = "MIB")]
    pub cache_mb: u64,
    /// Threads for the CPU work of reads (histories, statistics, dashboard pages), apart from the computation threads (default: half the cores, at least 1).
    #[arg(long, env = "WELDFORCE_READ_THREADS", value_name = "N")]
    pub read_threads: Option<usize>,
    /// Log format: `text` or `json` (level from RUST_LOG, default info).
    #[arg(
        long,
        env = "WELDFORCE_LOG_FORMAT",
        default_value = "text",
        value_name = "FORMAT"
    )]
    pub log_format: String,
    /// Seconds a client has to send a complete request head (from connecting, or from the previous answer).
    #[arg(long, env = "WELDFORCE_HEADER_TIMEOUT_SECS", default_value_t = server::DEFAULT_HEADER_TIMEOUT.as_secs(), value_name = "SECONDS")]
    pub header_timeout_secs: u64,
    /// Seconds a client has to send a complete request body (from the end of its head); a stalled upload stores nothing.
    #[arg(long, env = "WELDFORCE_BODY_TIMEOUT_SECS", default_value_t = server::DEFAULT_BODY_TIMEOUT.as_secs(), value_name = "SECONDS")]
    pub body_timeout_secs: u64,
    /// Seconds a kept-alive connection may stay idle (no request in hand, no byte moved) before it is closed.
    #[arg(long, env = "WELDFORCE_IDLE_TIMEOUT_SECS", default_value_t = server::DEFAULT_IDLE_TIMEOUT.as_secs(), value_name = "SECONDS")]
    pub idle_timeout_secs: u64,
    /// Connections served at once; beyond, a few more get health answers or 503 + Retry-After, the rest are closed.
    #[arg(long, env = "WELDFORCE_MAX_CONNECTIONS", default_value_t = server::DEFAULT_MAX_CONNECTIONS, value_name = "N")]
    pub max_connections: usize,
    /// Uploads (POST …/measurements) in flight at once; beyond, 503 + Retry-After.
    #[arg(long, env = "WELDFORCE_MAX_UPLOADS", default_value_t = server::DEFAULT_MAX_UPLOADS, value_name = "N")]
    pub max_uploads: usize,
}

/// Parses a comma-separated speed list (km/h).
pub fn parse_speeds(s: &str) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let v: f64 = part
            .parse()
            .map_err(|_| format!("speed '{part}' is not a number"))?;
        if !(v.is_finite() && (MIN_SPEED_KMH..=MAX_SPEED_KMH).contains(&v)) {
            return Err(format!(
                "speed {v} km/h is outside {MIN_SPEED_KMH}–{MAX_SPEED_KMH} km/h"
            ));
        }
        out.push(v);
    }
    if out.is_empty() {
        return Err("the speed list is empty".into());
    }
    out.sort_by(f64::total_cmp);
    out.dedup();
    Ok(out)
}

impl ServeArgs {
    /// The service configuration these arguments describe.
    pub fn config(&self) -> Result<ServiceConfig, CliError> {
        let listen: SocketAddr = self
            .listen
            .parse()
            .map_err(|_| CliError::Usage(format!("--listen '{}' is not ADDR:PORT", self.listen)))?;
        let speeds_kmh = parse_speeds(&self.speeds_kmh)
            .map_err(|e| CliError::Usage(format!("--speeds-kmh: {e}")))?;
        let qi_table = QiTable::parse(&self.qi_limits)
            .map_err(|e| CliError::Usage(format!("--qi-limits: {e}")))?;
        check_smoothing(self.smoothing_points)
            .map_err(|e| CliError::Usage(format!("--smoothing-points: {e}")))?;
        let contact: ContactChoice = self.contact.parse().map_err(|_| {
            CliError::Usage(format!(
                "--contact '{}' is not one of {}",
                self.contact,
                ContactChoice::NAMES.join(", ")
            ))
        })?;
        let levels = match (&self.qi_levels, &self.daf_levels) {
            (_, Some(d)) => LevelScheme::parse(LevelBasis::Daf, d)
                .map_err(|e| CliError::Usage(format!("--daf-levels: {e}")))?,
            (Some(q), None) => LevelScheme::parse(LevelBasis::Qi, q)
                .map_err(|e| CliError::Usage(format!("--qi-levels: {e}")))?,
            (None, None) => LevelScheme::default(),
        };
        let defaults = ServiceConfig::default();
        let workers = self.workers.unwrap_or(defaults.workers);
        if !(1..=256).contains(&workers) {
            return Err(CliError::Usage(format!(
                "--workers {workers} is outside 1–256"
            )));
        }
        if self.body_limit_bytes < 1024 {
            return Err(CliError::Usage(
                "--body-limit-bytes must be at least 1024".into(),
            ));
        }
        if !(1..=1_000_000).contains(&self.max_batch) {
            return Err(CliError::Usage("--max-batch must be 1–1000000".into()));
        }
        if !(2..=86_400).contains(&self.lease_secs) {
            return Err(CliError::Usage("--lease-secs must be 2–86400".into()));
        }
        if !(1..=100).contains(&self.max_attempts) {
            return Err(CliError::Usage("--max-attempts must be 1–100".into()));
        }
        if !matches!(self.log_format.as_str(), "text" | "json") {
            return Err(CliError::Usage(format!(
                "--log-format '{}' is not text or json",
                self.log_format
            )));
        }
        if !(16..=1 << 20).contains(&self.cache_mb) {
            return Err(CliError::Usage(format!(
                "--cache-mb {} is outside 16–1048576",
                self.cache_mb
            )));
        }
        let read_threads = self.read_threads.unwrap_or(defaults.read_threads);
        if !(1..=256).contains(&read_threads) {
            return Err(CliError::Usage(format!(
                "--read-threads {read_threads} is outside 1–256"
            )));
        }
        let edge = self.edge_limits()?;
        Ok(ServiceConfig {
            listen,
            database: self.database.clone(),
            workers,
            speeds_kmh,
            analysis: AnalysisConfig {
                smoothing_points: self.smoothing_points,
                qi_table,
                contact,
            },
            body_limit_bytes: self.body_limit_bytes,
            max_batch_measurements: self.max_batch,
            public_read: self.public_read,
            lease_secs: self.lease_secs,
            max_attempts: self.max_attempts,
            cache_mb: self.cache_mb,
            read_threads,
            edge,
            levels,
            ..defaults
        })
    }

    /// The timeouts and caps of the HTTP edge these arguments describe.
    fn edge_limits(&self) -> Result<EdgeLimits, CliError> {
        let secs = |name: &str, v: u64, max: u64| {
            if (1..=max).contains(&v) {
                Ok(Duration::from_secs(v))
            } else {
                Err(CliError::Usage(format!("--{name} must be 1–{max}")))
            }
        };
        let header_timeout = secs("header-timeout-secs", self.header_timeout_secs, 3600)?;
        let body_timeout = secs("body-timeout-secs", self.body_timeout_secs, 86_400)?;
        let idle_timeout = secs("idle-timeout-secs", self.idle_timeout_secs, 3600)?;
        // hyper's header timer also runs while a kept-alive connection waits for its next
        // request, so a longer idle timeout would silently not apply.
        if idle_timeout > header_timeout {
            return Err(CliError::Usage(format!(
                "--idle-timeout-secs {} exceeds --header-timeout-secs {}: the wait for the next request head is bounded by both; raise both",
                self.idle_timeout_secs, self.header_timeout_secs
            )));
        }
        if !(1..=1_000_000).contains(&self.max_connections) {
            return Err(CliError::Usage(
                "--max-connections must be 1–1000000".into(),
            ));
        }
        if !(1..=100_000).contains(&self.max_uploads) {
            return Err(CliError::Usage("--max-uploads must be 1–100000".into()));
        }
        let defaults = EdgeLimits::default();
        Ok(EdgeLimits {
            header_timeout,
            body_timeout,
            idle_timeout,
            max_connections: self.max_connections,
            max_uploads: self.max_uploads,
            // A probe sends its request at once: never wait longer than for any other head.
            overflow_header_timeout: defaults.overflow_header_timeout.min(header_timeout),
            ..defaults
        })
    }
}

/// Installs the log subscriber (text or JSON lines on stderr, level from RUST_LOG).
pub fn init_logging(format: &str) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    // A second initialisation (tests, demo) keeps the first subscriber.
    let _ = if format == "json" {
        builder.json().try_init()
    } else {
        builder.with_ansi(false).try_init()
    };
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
    tracing::info!("shutdown signal received: no new requests or jobs; finishing the ones in hand");
}

/// How long open requests and computations in hand may take after SIGINT/SIGTERM.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(30);

/// Binds `listen` with an error that says what to do when the port is taken.
pub async fn bind(listen: SocketAddr) -> Result<tokio::net::TcpListener, CliError> {
    tokio::net::TcpListener::bind(listen).await.map_err(|e| {
        let hint = if e.kind() == std::io::ErrorKind::AddrInUse {
            "; another process listens there: stop it, or choose another address with \
             --listen ADDR:PORT or WELDFORCE_LISTEN (port 0 picks a free one)"
        } else {
            ""
        };
        CliError::Runtime(format!("cannot listen on {listen}: {e}{hint}"))
    })
}

/// The address for links: a wildcard listen address is reached on loopback.
pub fn link_addr(addr: SocketAddr) -> SocketAddr {
    if addr.ip().is_unspecified() {
        let ip = if addr.is_ipv4() {
            std::net::IpAddr::from([127, 0, 0, 1])
        } else {
            std::net::IpAddr::from(std::net::Ipv6Addr::LOCALHOST)
        };
        SocketAddr::new(ip, addr.port())
    } else {
        addr
    }
}

/// Serves `config` until SIGINT/SIGTERM: HTTP, workers and a graceful stop.
pub async fn serve(config: ServiceConfig) -> Result<(), CliError> {
    let listen = config.listen;
    // Bind first: a taken port fails before the database is opened or migrated.
    let listener = bind(listen).await?;
    let addr = listener.local_addr().unwrap_or(listen);
    let state = AppState::new(config)
        .await
        .map_err(|e| CliError::Runtime(format!("cannot open the database: {e}")))?;
    let workers = crate::jobs::start_workers(&state);
    tracing::info!(%addr, database = %state.config.database, backend = state.db.backend(), workers = state.config.workers, "weldforce serving");
    // The real port (also with --listen …:0), and where a person starts: the dashboard.
    println!(
        "weldforce serve: listening on http://{addr}, dashboard http://{}/dashboard",
        link_addr(addr)
    );
    serve_until_signal(listener, crate::web::router(state.clone()), &state, workers).await;
    state.db.close().await;
    Ok(())
}

/// Serves `app` on `listener` through the edge of [`server::serve_listener`] until SIGINT or
/// SIGTERM, then drains open requests and stops `workers`, each within [`SHUTDOWN_GRACE`].
/// One signal drives both halves: the HTTP server stops accepting and drains, and the
/// workers stop claiming at once (not only after the last connection has closed).
pub async fn serve_until_signal(
    listener: tokio::net::TcpListener,
    app: axum::Router,
    state: &AppState,
    workers: crate::jobs::WorkerHandle,
) {
    let (signal_tx, signal_rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        shutdown_signal().await;
        let _ = signal_tx.send(true);
    });
    let mut http_rx = signal_rx.clone();
    let server = server::serve_listener(listener, app, state.config.edge.clone(), async move {
        let _ = http_rx.wait_for(|stop| *stop).await.is_ok();
    });
    tokio::pin!(server);
    let mut rx = signal_rx;
    tokio::select! {
        _ = &mut server => {},
        _ = async { let _ = rx.wait_for(|stop| *stop).await.is_ok(); } => {
            workers.stop_claiming();
            // A client that never finishes its request must not hold the shutdown forever.
            if tokio::time::timeout(SHUTDOWN_GRACE, &mut server).await.is_err() {
                tracing::warn!("open requests did not finish within {SHUTDOWN_GRACE:?}; closing them");
            }
        }
    };
    workers.shutdown(SHUTDOWN_GRACE).await;
}

/// Runs `weldforce serve`.
pub fn run(args: ServeArgs) -> Result<(), CliError> {
    let config = args.config()?;
    init_logging(&args.log_format);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(format!("cannot start the runtime: {e}")))?;
    rt.block_on(serve(config))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn serve_args(extra: &[&str]) -> ServeArgs {
        let argv = ["weldforce", "serve"].iter().chain(extra).copied();
        match crate::cli::Cli::try_parse_from(argv).map(|c| c.command) {
            Ok(crate::cli::Command::Serve(a)) => a,
            other => panic!("not a serve command line: {other:?}"),
        }
    }

    #[test]
    fn edge_flags_reach_the_config_with_defaults() {
        let c = serve_args(&[]).config().unwrap();
        assert_eq!(c.edge, EdgeLimits::default());
        let c = serve_args(&[
            "--header-timeout-secs",
            "20",
            "--body-timeout-secs",
            "300",
            "--idle-timeout-secs",
            "15",
            "--max-connections",
            "100",
            "--max-uploads",
            "4",
        ])
        .config()
        .unwrap();
        assert_eq!(c.edge.header_timeout, Duration::from_secs(20));
        assert_eq!(c.edge.body_timeout, Duration::from_secs(300));
        assert_eq!(c.edge.idle_timeout, Duration::from_secs(15));
        assert_eq!((c.edge.max_connections, c.edge.max_uploads), (100, 4));
        assert_eq!(c.analysis.contact, ContactChoice::Auto, "the default");
        // A short header timeout also shortens the overflow's.
        let c = serve_args(&["--header-timeout-secs", "1", "--idle-timeout-secs", "1"])
            .config()
            .unwrap();
        assert_eq!(c.edge.overflow_header_timeout, Duration::from_secs(1));
    }

    #[test]
    fn the_contact_flag_sets_the_service_default() {
        for (flag, want) in [
            ("linear", ContactChoice::Linear),
            ("hertz", ContactChoice::Hertz),
            ("auto", ContactChoice::Auto),
        ] {
            let c = serve_args(&["--contact", flag]).config().unwrap();
            assert_eq!(c.analysis.contact, want, "{flag}");
        }
    }

    #[test]
    fn the_level_flags_set_the_service_default() {
        assert_eq!(
            serve_args(&[]).config().unwrap().levels,
            LevelScheme::default()
        );
        let c = serve_args(&["--qi-levels", "alert:0.7,intervention:1.0,immediate:2"])
            .config()
            .unwrap();
        assert_eq!(
            (c.levels.basis, c.levels.alert, c.levels.immediate),
            (LevelBasis::Qi, 0.7, 2.0)
        );
        let c = serve_args(&["--daf-levels", "immediate:3"])
            .config()
            .unwrap();
        assert_eq!(
            (c.levels.basis, c.levels.alert, c.levels.immediate),
            (LevelBasis::Daf, 1.5, 3.0)
        );
        let e = serve_args(&["--qi-levels", "alert:1.2"])
            .config()
            .unwrap_err();
        assert!(
            matches!(&e, CliError::Usage(m) if m.starts_with("--qi-levels")),
            "{e}"
        );
        let both = [
            "weldforce",
            "serve",
            "--qi-levels",
            "alert:1",
            "--daf-levels",
            "alert:1",
        ];
        assert!(
            crate::cli::Cli::try_parse_from(both).is_err(),
            "the two bases conflict"
        );
    }

    #[test]
    fn bad_edge_flags_are_usage_errors() {
        for bad in [
            &["--header-timeout-secs", "0"][..],
            &["--body-timeout-secs", "0"],
            &["--idle-timeout-secs", "0"],
            &["--idle-timeout-secs", "11"],
            &["--max-connections", "0"],
            &["--max-uploads", "0"],
            &["--contact", "quadratic"],
        ] {
            assert!(
                matches!(serve_args(bad).config(), Err(CliError::Usage(_))),
                "{bad:?} was accepted"
            );
        }
    }
}
