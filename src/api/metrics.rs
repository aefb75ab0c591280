//! Prometheus metrics (`GET /metrics`, text format 0.0.4) and structured request logs with
//! request ids: one middleware times every request, counts it by route and status, logs it
//! and echoes `x-request-id`.

use crate::app::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::fmt::Write;
use std::time::Instant;

/// Header carrying the request id (taken from the client when sane, else generated).
pub const REQUEST_ID_HEADER: &str = "x-request-id";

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
            (
                "statistics",
                super::statistics::statistics_cache_usage(&state),
            ),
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
}
