//! Prometheus metrics (`GET /metrics`, text format 0.0.4) and structured request logs with
//! request ids: one middleware times every request, counts it by route and status, logs it
//! and echoes `x-request-id`.

use super::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Header carrying the request id (taken from the client when sane, else generated).
pub const REQUEST_ID_HEADER: &str = "x-request-id";

/// Upper bounds (seconds) of the computation latency histogram buckets.
const LATENCY_BUCKETS_S: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

/// A fixed-bucket histogram.
#[derive(Debug)]
struct Histogram {
    counts: [AtomicU64; LATENCY_BUCKETS_S.len() + 1],
    sum_micros: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: std::array::from_fn(|_| AtomicU64::new(0)),
            sum_micros: AtomicU64::new(0),
        }
    }
}

impl Histogram {
    fn observe(&self, seconds: f64) {
        let i = LATENCY_BUCKETS_S
            .iter()
            .position(|b| seconds <= *b)
            .unwrap_or(LATENCY_BUCKETS_S.len());
        self.counts[i].fetch_add(1, Ordering::Relaxed);
        self.sum_micros
            .fetch_add((seconds * 1e6).max(0.0) as u64, Ordering::Relaxed);
    }

    fn render(&self, out: &mut String, name: &str) {
        let mut cum = 0;
        for (i, b) in LATENCY_BUCKETS_S.iter().enumerate() {
            cum += self.counts[i].load(Ordering::Relaxed);
            let _ = writeln!(out, "{name}_bucket{{le=\"{b}\"}} {cum}");
        }
        cum += self.counts[LATENCY_BUCKETS_S.len()].load(Ordering::Relaxed);
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {cum}");
        let sum = self.sum_micros.load(Ordering::Relaxed) as f64 * 1e-6;
        let _ = writeln!(out, "{name}_sum {sum}");
        let _ = writeln!(out, "{name}_count {cum}");
    }
}

/// The service's counters.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), u64>>,
    measurements_ingested: AtomicU64,
    measurements_computed: AtomicU64,
    computations_failed: AtomicU64,
    computation_latency: Histogram,
    request_seq: AtomicU64,
}

impl Metrics {
    /// Counts newly stored measurements.
    pub fn add_ingested(&self, n: u64) {
        self.measurements_ingested.fetch_add(n, Ordering::Relaxed);
    }
    /// Records one measurement's computation (all speeds and directions) and its duration.
    pub fn observe_computation(&self, seconds: f64, ok: bool) {
        self.computation_latency.observe(seconds);
        if ok {
            self.measurements_computed.fetch_add(1, Ordering::Relaxed);
        } else {
            self.computations_failed.fetch_add(1, Ordering::Relaxed);
        }
    }
    fn count_request(&self, method: &str, route: &str, status: u16) {
        if let Ok(mut m) = self.requests.lock() {
            *m.entry((method.to_string(), route.to_string(), status))
                .or_insert(0) += 1;
        }
    }
    fn next_request_id(&self) -> String {
        let n = self.request_seq.fetch_add(1, Ordering::Relaxed);
        format!("{}-{n:08x}", instance_id())
    }

    /// Renders every metric in Prometheus text format; `queue` are (kind, status, count)
    /// gauges read from the database at scrape time.
    pub fn render(&self, queue: &[(String, String, i64)]) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP weldforce_http_requests_total HTTP requests by method, route and status.\n",
        );
        out.push_str("# TYPE weldforce_http_requests_total counter\n");
        if let Ok(m) = self.requests.lock() {
            for ((method, route, status), n) in m.iter() {
                let _ = writeln!(
                    out,
                    "weldforce_http_requests_total{{method=\"{method}\",route=\"{}\",status=\"{status}\"}} {n}",
                    escape(route)
                );
            }
        }
        out.push_str(
            "# HELP weldforce_measurements_ingested_total Measurements newly stored by uploads.\n",
        );
        out.push_str("# TYPE weldforce_measurements_ingested_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_measurements_ingested_total {}",
            self.measurements_ingested.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_measurements_computed_total Measurements computed by workers (all speeds, both directions).\n");
        out.push_str("# TYPE weldforce_measurements_computed_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_measurements_computed_total {}",
            self.measurements_computed.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_computations_failed_total Measurement computations that returned an error.\n");
        out.push_str("# TYPE weldforce_computations_failed_total counter\n");
        let _ = writeln!(
            out,
            "weldforce_computations_failed_total {}",
            self.computations_failed.load(Ordering::Relaxed)
        );
        out.push_str("# HELP weldforce_computation_seconds Time to compute one measurement at every speed and direction.\n");
        out.push_str("# TYPE weldforce_computation_seconds histogram\n");
        self.computation_latency
            .render(&mut out, "weldforce_computation_seconds");
        out.push_str("# HELP weldforce_jobs Jobs by status (from the database).\n");
        out.push_str("# TYPE weldforce_jobs gauge\n");
        for (_, status, n) in queue.iter().filter(|q| q.0 == "jobs") {
            let _ = writeln!(out, "weldforce_jobs{{status=\"{status}\"}} {n}");
        }
        out.push_str("# HELP weldforce_tasks Per-measurement tasks of the queue by status (from the database).\n");
        out.push_str("# TYPE weldforce_tasks gauge\n");
        for (_, status, n) in queue.iter().filter(|q| q.0 == "tasks") {
            let _ = writeln!(out, "weldforce_tasks{{status=\"{status}\"}} {n}");
        }
        out
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// A random id of this process, prefixing request ids so they are unique across restarts.
pub fn instance_id() -> &'static str {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| crate::store::random_hex(4))
}

fn sane_request_id(v: &HeaderValue) -> Option<String> {
    let s = v.to_str().ok()?;
    (!s.is_empty()
        && s.len() <= 128
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:".contains(&b))
        // The id is logged: a token sent as request id (by mistake) is replaced, not written.
        && !looks_like_token(s))
    .then(|| s.to_string())
}

/// What stands in the log for a redacted path segment.
pub const REDACTED: &str = "[redacted]";

/// Longest path written to the log (characters); longer ones are cut, marked with `…`.
const MAX_LOGGED_PATH_CHARS: usize = 512;

/// True when a path segment holds something shaped like an API token (`wf_<hex>_<hex>`),
/// also percent-encoded: a client that put its token into a URL must not find it in logs.
fn looks_like_token(segment: &str) -> bool {
    let s = segment.to_ascii_lowercase().replace("%5f", "_");
    let hex_run = |t: &str| t.bytes().take_while(u8::is_ascii_hexdigit).count();
    s.match_indices("wf_").any(|(i, _)| {
        let rest = &s[i + 3..];
        let id = hex_run(rest);
        id > 0 && rest[id..].starts_with('_') && hex_run(&rest[id + 1..]) > 0
    })
}

/// The request path as written to the request log: the one-time sign-in code
/// (`/dashboard/sign-in/{code}`) and any token-shaped segment replaced by [`REDACTED`],
/// clipped to a bounded length.
pub fn loggable_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len().min(MAX_LOGGED_PATH_CHARS + 16));
    let mut after_sign_in = false;
    for (i, seg) in path.split('/').enumerate() {
        if i > 0 {
            out.push('/');
        }
        if (after_sign_in && !seg.is_empty()) || looks_like_token(seg) {
            out.push_str(REDACTED);
        } else {
            out.push_str(seg);
        }
        // Everything below /dashboard/sign-in/ is a code; the form itself has no segment after.
        after_sign_in =
            after_sign_in || (i == 2 && seg == "sign-in" && path.starts_with("/dashboard/"));
    }
    if out.chars().count() > MAX_LOGGED_PATH_CHARS {
        out = out.chars().take(MAX_LOGGED_PATH_CHARS).collect();
        out.push('…');
    }
    out
}

/// Middleware: request id, timing, per-route counters and one structured log line per request.
pub async fn observe(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let start = Instant::now();
    let request_id = req
        .headers()
        .get(REQUEST_ID_HEADER)
        .and_then(sane_request_id)
        .unwrap_or_else(|| state.metrics.next_request_id());
    // Only standard methods become label values: arbitrary extension methods would grow the
    // counter map (and the scrape) without bound.
    let method = match req.method().as_str() {
        m @ ("GET" | "HEAD" | "POST" | "PUT" | "PATCH" | "DELETE" | "OPTIONS" | "TRACE"
        | "CONNECT") => m.to_string(),
        _ => "OTHER".to_string(),
    };
    // The path only (a query string may hold anything), with secrets redacted.
    let path = loggable_path(req.uri().path());
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "unmatched".to_string());
    let mut resp = next.run(req).await;
    let status = resp.status().as_u16();
    state.metrics.count_request(&method, &route, status);
    let latency_ms = start.elapsed().as_secs_f64() * 1e3;
    if let Ok(v) = HeaderValue::from_str(&request_id) {
        resp.headers_mut().insert(REQUEST_ID_HEADER, v);
    }
    if status >= 500 {
        tracing::warn!(target: "weldforce::http", request_id, method, route, path, status, latency_ms, "request");
    } else {
        tracing::info!(target: "weldforce::http", request_id, method, route, path, status, latency_ms, "request");
    }
    resp
}

/// Appends the size gauges of the bounded caches: entries, bytes held and the bound.
pub fn render_caches(out: &mut String, caches: &[(&str, crate::model::CacheUsage)]) {
    for (name, help, get) in [
        (
            "weldforce_cache_entries",
            "Entries held by each bounded cache.",
            (|u: &crate::model::CacheUsage| u.entries) as fn(&crate::model::CacheUsage) -> u64,
        ),
        (
            "weldforce_cache_bytes",
            "Bytes held by each bounded cache.",
            |u| u.bytes,
        ),
        (
            "weldforce_cache_capacity_bytes",
            "Configured byte bound of each cache (--cache-mb).",
            |u| u.capacity_bytes,
        ),
    ] {
        let _ = writeln!(out, "# HELP {name} {help}");
        let _ = writeln!(out, "# TYPE {name} gauge");
        for (cache, u) in caches {
            let _ = writeln!(out, "{name}{{cache=\"{cache}\"}} {}", get(u));
        }
    }
}

/// `GET /metrics`: Prometheus text exposition.
pub async fn metrics_handler(State(state): State<AppState>) -> Response {
    let queue = crate::jobs::queue::status_counts(&state.db)
        .await
        .unwrap_or_default();
    let mut body = state.metrics.render(&queue);
    let c = state.compute.cache_stats();
    render_caches(
        &mut body,
        &[
            ("kernels", c.kernels),
            ("engines", c.engines),
            ("statistics", super::statistics::statistics_cache_usage()),
        ],
    );
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        body,
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secrets_are_redacted_from_logged_paths() {
        assert_eq!(
            loggable_path("/dashboard/sign-in/2e1986ef2a5e2c36"),
            "/dashboard/sign-in/[redacted]"
        );
        assert_eq!(
            loggable_path("/dashboard/sign-in/abc/def"),
            "/dashboard/sign-in/[redacted]/[redacted]"
        );
        assert_eq!(loggable_path("/dashboard/sign-in"), "/dashboard/sign-in");
        assert_eq!(loggable_path("/dashboard/sign-in/"), "/dashboard/sign-in/");
        assert_eq!(
            loggable_path("/api/v1/measurements/wf_0a1b_ffee00"),
            "/api/v1/measurements/[redacted]"
        );
        assert_eq!(
            loggable_path("/api/v1/measurements/x-WF%5F0a1b%5Fffee"),
            "/api/v1/measurements/[redacted]"
        );
        // Public token ids and ordinary ids stay readable.
        assert_eq!(
            loggable_path("/api/v1/tokens/0a1b2c3d4e5f6a7b"),
            "/api/v1/tokens/0a1b2c3d4e5f6a7b"
        );
        assert_eq!(
            loggable_path("/api/v1/measurements/wf_weld_7"),
            "/api/v1/measurements/wf_weld_7"
        );
        assert_eq!(
            loggable_path("/dashboard/sections/sign-in/welds/a"),
            "/dashboard/sections/sign-in/welds/a"
        );
        assert!(sane_request_id(&HeaderValue::from_static("wf_0a1b_ffee")).is_none());
        assert!(sane_request_id(&HeaderValue::from_static("req-42")).is_some());
        let long = format!("/{}", "a".repeat(5000));
        assert!(loggable_path(&long).chars().count() <= MAX_LOGGED_PATH_CHARS + 1);
    }

    #[test]
    fn histogram_is_cumulative() {
        let m = Metrics::default();
        m.observe_computation(0.0007, true);
        m.observe_computation(0.02, true);
        m.observe_computation(20.0, false);
        m.count_request("GET", "/healthz", 200);
        let text = m.render(&[("jobs".into(), "queued".into(), 3)]);
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"0.001\"} 1"));
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"0.025\"} 2"));
        assert!(text.contains("weldforce_computation_seconds_bucket{le=\"+Inf\"} 3"));
        assert!(text.contains("weldforce_measurements_computed_total 2"));
        assert!(text.contains(
            "weldforce_http_requests_total{method=\"GET\",route=\"/healthz\",status=\"200\"} 1"
        ));
        assert!(text.contains("weldforce_jobs{status=\"queued\"} 3"));
    }
}
