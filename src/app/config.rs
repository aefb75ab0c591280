//! The service's configuration: what `weldforce serve` flags and the environment set.

use crate::analysis::AnalysisConfig;
use crate::stats::LevelScheme;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Default header-read timeout: a real client sends its head in one packet; 10 s tolerates
/// slow mobile links and is the bound most servers use (Go's `ReadHeaderTimeout` guides, nginx).
pub const DEFAULT_HEADER_TIMEOUT: Duration = Duration::from_secs(10);
/// Default request-body deadline: a 32 MiB body (the default body limit) needs at least
/// 4.5 Mbit/s; typical batches (1 000 welds ≈ 2 MB) need a fraction of that.
pub const DEFAULT_BODY_TIMEOUT: Duration = Duration::from_secs(60);
/// Default keep-alive idle timeout: long enough for a client's next request in a burst, short
/// enough that idle connections do not hold slots (the usual 5 s of Node.js and Apache).
pub const DEFAULT_IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// Default connection cap: well below the common soft `RLIMIT_NOFILE` of 1 024 (with room for
/// the overflow, the database and logs), and far above the clients a depot has.
pub const DEFAULT_MAX_CONNECTIONS: usize = 512;
/// Default cap on uploads in flight: above the 50 concurrent clients of the load test; the
/// buffered bodies are bounded by `max_uploads × body limit` for at most the body timeout.
pub const DEFAULT_MAX_UPLOADS: usize = 64;
/// Connections served beyond the cap (one request each: health answers, others 503).
pub const DEFAULT_OVERFLOW: usize = 64;
/// Header-read timeout of an overflow connection: a probe sends its request at once.
pub const DEFAULT_OVERFLOW_HEADER_TIMEOUT: Duration = Duration::from_secs(2);
/// Timeouts and caps of the HTTP edge (see `http::server`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdgeLimits {
    /// Time for a complete request head, counted from when the connection waits for it.
    pub header_timeout: Duration,
    /// Time for a complete request body, counted from the end of its head.
    pub body_timeout: Duration,
    /// A connection with no request in hand and no byte moved for this long is closed.
    pub idle_timeout: Duration,
    /// Connections served normally at once.
    pub max_connections: usize,
    /// Uploads (`POST …/measurements`) in flight at once; beyond: 503 + `Retry-After`.
    pub max_uploads: usize,
    /// Connections beyond the cap served one request each (health answers, others 503).
    pub overflow: usize,
    /// Header-read timeout of an overflow connection.
    pub overflow_header_timeout: Duration,
}

impl Default for EdgeLimits {
    fn default() -> Self {
        Self {
            header_timeout: DEFAULT_HEADER_TIMEOUT,
            body_timeout: DEFAULT_BODY_TIMEOUT,
            idle_timeout: DEFAULT_IDLE_TIMEOUT,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            max_uploads: DEFAULT_MAX_UPLOADS,
            overflow: DEFAULT_OVERFLOW,
            overflow_header_timeout: DEFAULT_OVERFLOW_HEADER_TIMEOUT,
        }
    }
}

/// Default speed set (km/h); each section's line speed is always added.
pub const DEFAULT_SPEEDS_KMH: [f64; 5] = [40.0, 80.0, 140.0, 200.0, 300.0];
/// Default request body limit: 32 MiB.
pub const DEFAULT_BODY_LIMIT_BYTES: usize = 32 * 1024 * 1024;
/// Default bound of the caches (`--cache-mb`), MiB.
pub const DEFAULT_CACHE_MB: u64 = 256;

/// Configuration of the service (from `weldforce serve` flags and environment).
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// The database: an SQLite file or a PostgreSQL URL.
    pub database: crate::store::Database,
    /// Computation threads (the bounded CPU pool), default: the number of cores.
    pub workers: usize,
    /// Speeds computed for every weld (km/h), besides the section's line speed.
    pub speeds_kmh: Vec<f64>,
    /// Smoothing and QI limit table.
    pub analysis: AnalysisConfig,
    /// Largest accepted request body (bytes); larger bodies get 413.
    pub body_limit_bytes: usize,
    /// Most measurements in one upload batch.
    pub max_batch_measurements: usize,
    /// Reads (GET of sections, measurements, welds, jobs, statistics) allowed without a token.
    pub public_read: bool,
    /// Lease of a claimed task (seconds); extended while computing.
    pub lease_secs: u64,
    /// Attempts before a task is marked failed.
    pub max_attempts: u32,
    /// Tasks one worker claims at a time.
    pub claim_batch: usize,
    /// Bound of the caches in MiB (engine kernels and engines 7/8, statistics answers 1/8).
    pub cache_mb: u64,
    /// Threads for the CPU work of reads (history, statistics, dashboard), apart from `workers`.
    pub read_threads: usize,
    /// Timeouts and caps of the HTTP edge (connections, uploads in flight).
    pub edge: EdgeLimits,
    /// Intervention levels of sections that set none (`serve --qi-levels` / `--daf-levels`).
    pub levels: LevelScheme,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            database: crate::store::Database::Sqlite(PathBuf::from("weldforce.db")),
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2),
            speeds_kmh: DEFAULT_SPEEDS_KMH.to_vec(),
            analysis: AnalysisConfig::default(),
            body_limit_bytes: DEFAULT_BODY_LIMIT_BYTES,
            max_batch_measurements: 10_000,
            public_read: false,
            lease_secs: 30,
            max_attempts: 3,
            claim_batch: 64,
            cache_mb: DEFAULT_CACHE_MB,
            read_threads: crate::jobs::default_read_threads(),
            edge: EdgeLimits::default(),
            levels: LevelScheme::default(),
        }
    }
}

impl ServiceConfig {
    /// The speeds computed for a section with this line speed: the configured set plus
    /// the line speed, ascending, without repeats.
    pub fn speeds_for(&self, line_speed_kmh: f64) -> Vec<f64> {
        let mut v = self.speeds_kmh.clone();
        v.push(line_speed_kmh);
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }
}

/// Authentication settings.
#[derive(Debug, Clone, Copy, Default)]
pub struct AuthSettings {
    /// Reads allowed without a token (off by default).
    pub public_read: bool,
}
