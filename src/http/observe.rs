//! Request ids, access logs and request counts, shared by every route.
//!
//! - **Request id** (tower-http `SetRequestIdLayer`/`PropagateRequestIdLayer`): the client's
//!   `x-request-id` when it is sane (short, plain characters, not token-shaped), else one from
//!   [`Metrics::next_request_id`]; echoed in the answer.
//! - **Access log** (tower-http `TraceLayer`): one INFO span per request with the request id,
//!   method, matched route and the path with secrets redacted ([`loggable_path`]; never the
//!   query string), and one `request` event in it with status and latency (target
//!   `weldforce::http`; WARN for 5xx, INFO otherwise). With the level at WARN there is no
//!   span, and a 5xx line carries those fields itself. `weldforce demo` sets this target to
//!   WARN unless `RUST_LOG` says otherwise, so its sign-in link is not buried under requests.
//! - **Counts** ([`count_requests`]): `weldforce_http_requests_total{method,route,status}`.

use crate::app::{AppState, Metrics};
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, Method, Response};
use axum::middleware::Next;
use axum::Router;
use std::sync::Arc;
use std::time::Duration;
use tower::ServiceBuilder;
use tower_http::request_id::{
    MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer,
};
use tower_http::trace::{MakeSpan, OnResponse, TraceLayer};
use tracing::Span;

/// Header carrying the request id (taken from the client when sane, else generated).
pub const REQUEST_ID_HEADER: &str = "x-request-id";

/// What stands in the log for a redacted path segment.
pub const REDACTED: &str = "[redacted]";

/// Longest path written to the log (characters); longer ones are cut, marked with `…`.
const MAX_LOGGED_PATH_CHARS: usize = 512;

/// Route label of a request no route matched (a bounded label, whatever the path).
const UNMATCHED: &str = "unmatched";

/// Whether a client's request id may be kept: short, plain characters, and not shaped like
/// a token (the id is logged: a token sent as request id by mistake is replaced, not written).
fn sane_request_id(v: &HeaderValue) -> bool {
    v.to_str().is_ok_and(|s| {
        !s.is_empty()
            && s.len() <= 128
            && s.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-_.:".contains(&b))
            && !looks_like_token(s)
    })
}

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

/// The method as a label and log value: standard methods by name, anything else `OTHER`
/// (arbitrary extension methods would grow the counter map, and the scrape, without bound).
fn method_label(m: &Method) -> &'static str {
    match *m {
        Method::GET => "GET",
        Method::HEAD => "HEAD",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::PATCH => "PATCH",
        Method::DELETE => "DELETE",
        Method::OPTIONS => "OPTIONS",
        Method::TRACE => "TRACE",
        Method::CONNECT => "CONNECT",
        _ => "OTHER",
    }
}

fn route_of<B>(req: &Request<B>) -> &str {
    req.extensions()
        .get::<MatchedPath>()
        .map_or(UNMATCHED, MatchedPath::as_str)
}

/// Removes a client's request id that is not [`sane_request_id`], so one is generated
/// instead (tower-http keeps any id already present).
fn drop_unusable_request_id<B>(mut req: Request<B>) -> Request<B> {
    if req
        .headers()
        .get(REQUEST_ID_HEADER)
        .is_some_and(|v| !sane_request_id(v))
    {
        req.headers_mut().remove(REQUEST_ID_HEADER);
    }
    req
}

/// New request ids from the service's sequence ([`Metrics::next_request_id`]).
#[derive(Debug, Clone)]
pub struct RequestIds(pub Arc<Metrics>);

impl MakeRequestId for RequestIds {
    fn make_request_id<B>(&mut self, _request: &Request<B>) -> Option<RequestId> {
        HeaderValue::from_str(&self.0.next_request_id())
            .ok()
            .map(RequestId::new)
    }
}

/// The request's span: request id, method, route and the redacted path.
#[derive(Debug, Clone, Copy)]
pub struct RequestSpan;

impl<B> MakeSpan<B> for RequestSpan {
    fn make_span(&mut self, req: &Request<B>) -> Span {
        // The values are only computed when the span is enabled (INFO and finer): at WARN,
        // a request costs no span, and a 5xx line carries its fields itself (LogResponse).
        tracing::info_span!(
            target: "weldforce::http",
            "request",
            request_id = req
                .headers()
                .get(REQUEST_ID_HEADER)
                .and_then(|v| v.to_str().ok())
                .unwrap_or(""),
            method = method_label(req.method()),
            route = route_of(req),
            path = %loggable_path(req.uri().path()),
        )
    }
}

/// What a 5xx line needs when the request's span is disabled (a log level of WARN):
/// attached to the answer by [`count_requests`], for 5xx answers only.
#[derive(Debug, Clone)]
struct ServerErrorContext {
    request_id: String,
    method: &'static str,
    route: String,
    path: String,
}

/// The access-log line: status and latency, in the request's span.
#[derive(Debug, Clone, Copy)]
pub struct LogResponse;

impl<B> OnResponse<B> for LogResponse {
    fn on_response(self, resp: &Response<B>, latency: Duration, span: &Span) {
        let status = resp.status().as_u16();
        let latency_ms = latency.as_secs_f64() * 1e3;
        if status < 500 {
            tracing::info!(target: "weldforce::http", status, latency_ms, "request");
            return;
        }
        match resp.extensions().get::<ServerErrorContext>() {
            Some(c) if span.is_disabled() => tracing::warn!(
                target: "weldforce::http",
                request_id = c.request_id,
                method = c.method,
                route = c.route,
                path = c.path,
                status,
                latency_ms,
                "request"
            ),
            _ => tracing::warn!(target: "weldforce::http", status, latency_ms, "request"),
        }
    }
}

/// Middleware: counts every answered request by method, matched route and status, and
/// attaches to a 5xx answer what its log line needs ([`ServerErrorContext`]).
pub async fn count_requests(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> axum::response::Response {
    let method = method_label(req.method());
    let route = route_of(&req).to_string();
    // Cheap clones (shared bytes); read again only for a 5xx answer.
    let uri = req.uri().clone();
    let request_id = req.headers().get(REQUEST_ID_HEADER).cloned();
    let mut resp = next.run(req).await;
    let status = resp.status();
    state.metrics.count_request(method, &route, status.as_u16());
    if status.is_server_error() {
        let request_id = request_id
            .and_then(|v| v.to_str().ok().map(str::to_string))
            .unwrap_or_default();
        let path = loggable_path(uri.path());
        resp.extensions_mut().insert(ServerErrorContext {
            request_id,
            method,
            route,
            path,
        });
    }
    resp
}

/// `router` with request ids, the access log and request counts on every route (and on
/// the fallbacks, whose route is `unmatched`).
pub fn layer(router: Router<AppState>, state: &AppState) -> Router<AppState> {
    router.layer(
        ServiceBuilder::new()
            .map_request(drop_unusable_request_id::<axum::body::Body>)
            .layer(SetRequestIdLayer::x_request_id(RequestIds(
                state.metrics.clone(),
            )))
            .layer(PropagateRequestIdLayer::x_request_id())
            .layer(
                TraceLayer::new_for_http()
                    .make_span_with(RequestSpan)
                    .on_request(())
                    .on_response(LogResponse)
                    .on_body_chunk(())
                    .on_eos(())
                    // 5xx answers are logged by LogResponse; a second line would say less.
                    .on_failure(()),
            )
            .layer(axum::middleware::from_fn_with_state(
                state.clone(),
                count_requests,
            )),
    )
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
        assert!(!sane_request_id(&HeaderValue::from_static("wf_0a1b_ffee")));
        assert!(sane_request_id(&HeaderValue::from_static("req-42")));
        let long = format!("/{}", "a".repeat(5000));
        assert!(loggable_path(&long).chars().count() <= MAX_LOGGED_PATH_CHARS + 1);
    }

    #[test]
    fn unusable_client_ids_are_dropped_and_sane_ones_kept() {
        let req = |id: &'static str| {
            Request::builder()
                .header(REQUEST_ID_HEADER, id)
                .body(())
                .unwrap()
        };
        let kept = drop_unusable_request_id(req("trolley-7.abc"));
        assert_eq!(kept.headers()[REQUEST_ID_HEADER], "trolley-7.abc");
        for bad in ["wf_0a1b_ffee", "a b", ""] {
            let r = drop_unusable_request_id(req(bad));
            assert!(r.headers().get(REQUEST_ID_HEADER).is_none(), "{bad:?}");
        }
        assert_eq!(method_label(&Method::from_bytes(b"BREW").unwrap()), "OTHER");
    }

    /// A log writer into a shared buffer.
    #[derive(Clone, Default)]
    struct Buf(Arc<std::sync::Mutex<Vec<u8>>>);

    impl std::io::Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// The log of one request through the shared layers at `level`, and the answer's id.
    async fn logged(state: &AppState, level: tracing::Level, path: &str) -> (String, String) {
        use tower::ServiceExt;
        let router: Router = layer(
            Router::new().route(
                "/boom/{code}",
                axum::routing::get(|| async { crate::app::AppError::internal("kaput") }),
            ),
            state,
        )
        .with_state(state.clone());
        let buf = Buf::default();
        let writer = buf.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_max_level(level)
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .finish();
        let _guard = tracing::subscriber::set_default(subscriber);
        let req = Request::get(path)
            .header(REQUEST_ID_HEADER, "wf_0a1b_ffee")
            .body(axum::body::Body::empty())
            .unwrap();
        let resp = router.oneshot(req).await.unwrap();
        assert_eq!(resp.status(), 500);
        let id = resp.headers()[REQUEST_ID_HEADER]
            .to_str()
            .unwrap()
            .to_string();
        let log = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        (log, id)
    }

    #[tokio::test]
    async fn a_5xx_line_has_its_fields_at_warn_and_in_its_span_at_info() {
        let dir = tempfile::tempdir().unwrap();
        let state = crate::app::test_state(&dir.path().join("o.db"))
            .await
            .unwrap();
        for level in [tracing::Level::WARN, tracing::Level::INFO] {
            let (log, id) = logged(&state, level, "/boom/wf_0a1b_ffee00?token=secret").await;
            // A token-shaped client id is replaced by one of ours, and echoed.
            assert!(id.starts_with(crate::app::metrics::instance_id()), "{id}");
            let line = log
                .lines()
                .find(|l| l.contains("status=500"))
                .unwrap_or_else(|| panic!("no request line at {level}: {log}"));
            for field in [
                id.as_str(),
                "GET",
                "/boom/{code}",
                "/boom/[redacted]",
                "latency_ms=",
            ] {
                assert!(line.contains(field), "{field} missing at {level}: {line}");
            }
            assert!(line.contains("WARN"), "{line}");
            assert!(!log.contains("ffee00") && !log.contains("secret"), "{log}");
        }
    }
}
