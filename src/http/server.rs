//! The HTTP edge on a TCP listener: one hyper HTTP/1.1 connection per task, with the
//! timeouts and caps that keep the service answering under hostile or heavy load.
//!
//! - **Header-read timeout** (hyper's own): a request head must be complete within
//!   [`EdgeLimits::header_timeout`] of the moment the connection waits for it (its opening, or
//!   the end of the previous answer), so a client sending headers one byte a second is cut.
//! - **Request-body deadline** (tower-http's `RequestBodyDeadline`): the whole body must arrive
//!   within [`EdgeLimits::body_timeout`]; a stalled upload fails before it is parsed, so it
//!   stores nothing, and the memory it buffered is released.
//! - **Keep-alive idle timeout**: a connection with no request in hand and no byte moved for
//!   [`EdgeLimits::idle_timeout`] is closed.
//! - **Connection cap** with a small **overflow**: beyond [`EdgeLimits::max_connections`], up to
//!   [`EdgeLimits::overflow`] more connections are each served one request with a short header
//!   timeout and `Connection: close`: `/healthz` and `/readyz` answer normally, anything else
//!   gets 503 + `Retry-After`. When the overflow is full, its oldest connection that has not
//!   sent a request yet makes room, so a health probe (which sends its request at once) is
//!   answered however many idle connections an attacker opens.
//! - **Upload cap** ([`upload_gate`]): beyond [`EdgeLimits::max_uploads`] uploads in flight,
//!   503 + `Retry-After` before the body is read.
//!
//! On shutdown the listener closes at once, every connection is told to finish the request
//! in hand and close, and [`serve_listener`] returns when the last one has ended.

pub use crate::app::config::{
    EdgeLimits, DEFAULT_BODY_TIMEOUT, DEFAULT_HEADER_TIMEOUT, DEFAULT_IDLE_TIMEOUT,
    DEFAULT_MAX_CONNECTIONS, DEFAULT_MAX_UPLOADS, DEFAULT_OVERFLOW,
    DEFAULT_OVERFLOW_HEADER_TIMEOUT,
};
use crate::app::AppError;
use crate::app::AppState;
use axum::extract::{Request, State};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Router;
use hyper::body::Incoming;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::collections::VecDeque;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tokio::task::JoinHandle;
use tower::ServiceExt;
use tower_http::timeout::RequestBodyDeadline;

/// An overflow connection's whole life (request, answer, close) after its head is read.
const OVERFLOW_ANSWER_DEADLINE: Duration = Duration::from_secs(5);
/// Pause after a failed accept that is not the client's fault (EMFILE, ENFILE, ENOMEM), so
/// the loop does not spin while descriptors are short.
const ACCEPT_ERROR_PAUSE: Duration = Duration::from_millis(100);
/// Least time between two warnings that the caps are reached (the log stays readable under a flood).
const CAP_WARN_INTERVAL: Duration = Duration::from_secs(10);

/// Middleware of the upload route: at most `max_uploads` in flight; beyond, 503 with
/// `Retry-After` (problem+json) before the body is read, so a flood of uploads costs no memory.
pub async fn upload_gate(State(state): State<AppState>, req: Request, next: Next) -> Response {
    match state.upload_permits.clone().try_acquire_owned() {
        // The permit is held until the handler has answered: the body is read and stored by then.
        Ok(_permit) => next.run(req).await,
        Err(_) => AppError::Unavailable(format!(
            "{} uploads are in flight, the most this service takes at once; retry later",
            state.config.edge.max_uploads
        ))
        .into_response(),
    }
}

/// Serves `app` on `listener` with `limits` until `shutdown` resolves; then stops accepting,
/// lets every connection finish the request in hand, and returns when the last has closed.
pub async fn serve_listener(
    listener: TcpListener,
    app: Router,
    limits: EdgeLimits,
    shutdown: impl Future<Output = ()> + Send,
) {
    let limits = Arc::new(limits);
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let mut overflow: VecDeque<OverflowSlot> = VecDeque::with_capacity(limits.overflow);
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut last_warn: Option<Instant> = None;
    tokio::pin!(shutdown);
    loop {
        let stream = tokio::select! {
            _ = &mut shutdown => break,
            r = listener.accept() => match r {
                Ok((stream, _peer)) => stream,
                Err(e) => {
                    if !is_client_error(&e) {
                        tracing::warn!(error = %e, "accept failed; pausing");
                        tokio::time::sleep(ACCEPT_ERROR_PAUSE).await;
                    }
                    continue;
                }
            },
        };
        // Answers are small and often single writes: do not wait for Nagle's acknowledgement.
        let _ = stream.set_nodelay(true);
        if let Ok(permit) = slots.clone().try_acquire_owned() {
            let (app, limits, stop) = (app.clone(), limits.clone(), stop_rx.clone());
            tokio::spawn(async move {
                serve_regular(stream, app, &limits, stop).await;
                drop(permit);
            });
            continue;
        }
        if last_warn.is_none_or(|t| t.elapsed() >= CAP_WARN_INTERVAL) {
            last_warn = Some(Instant::now());
            tracing::warn!(
                max_connections = limits.max_connections,
                "connection cap reached: new connections get health answers or 503 only"
            );
        }
        if !make_overflow_room(&mut overflow, limits.overflow) {
            // Every overflow slot is answering a request: close at once (bounded descriptors).
            drop(stream);
            continue;
        }
        let busy = Arc::new(AtomicBool::new(false));
        let handle = tokio::spawn(serve_overflow(
            stream,
            app.clone(),
            limits.clone(),
            busy.clone(),
        ));
        overflow.push_back(OverflowSlot { handle, busy });
    }
    drop(listener);
    let _ = stop_tx.send(true);
    // Every regular connection holds a slot until it has closed: all slots back = drained.
    let all = u32::try_from(limits.max_connections).unwrap_or(u32::MAX);
    let _ = slots.acquire_many(all).await;
    for slot in overflow {
        let _ = slot.handle.await;
    }
}

/// Accept errors that concern one connection only (it was reset before accept): go on at once.
fn is_client_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionAborted
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionRefused
            | io::ErrorKind::Interrupted
    )
}

/// One overflow connection: its task and whether it has received a request head.
struct OverflowSlot {
    handle: JoinHandle<()>,
    busy: Arc<AtomicBool>,
}

/// Frees an overflow slot if there is room or an idle one to evict; false if every slot is
/// answering a request.
fn make_overflow_room(overflow: &mut VecDeque<OverflowSlot>, cap: usize) -> bool {
    overflow.retain(|s| !s.handle.is_finished());
    if overflow.len() < cap {
        return true;
    }
    // The oldest connection that has sent nothing yet makes room for the newest: a probe
    // sends its request at once, an idle connection only holds a descriptor.
    match overflow
        .iter()
        .position(|s| !s.busy.load(Ordering::Acquire))
    {
        Some(i) => {
            if let Some(old) = overflow.remove(i) {
                old.handle.abort();
            }
            true
        }
        None => false,
    }
}

/// Serves one connection under the cap: keep-alive, header timeout, body deadline, idle timeout.
async fn serve_regular(
    stream: TcpStream,
    app: Router,
    limits: &EdgeLimits,
    mut stop: watch::Receiver<bool>,
) {
    let activity = Arc::new(Activity::new());
    let io = TokioIo::new(Tracked {
        inner: stream,
        activity: activity.clone(),
    });
    let app = RequestBodyDeadline::new(app, limits.body_timeout);
    let svc = hyper::service::service_fn({
        let activity = activity.clone();
        move |req: hyper::Request<Incoming>| {
            let guard = InFlight::enter(activity.clone());
            let app = app.clone();
            async move {
                let resp = app.oneshot(req).await;
                drop(guard);
                resp
            }
        }
    });
    let mut builder = http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .keep_alive(true);
    let conn = builder.serve_connection(io, svc);
    tokio::pin!(conn);
    let mut stopping = false;
    loop {
        let check_at = activity.idle_deadline(limits.idle_timeout);
        tokio::select! {
            r = conn.as_mut() => {
                if let Err(e) = r {
                    tracing::debug!(error = %e, "connection ended");
                }
                return;
            }
            _ = stop.wait_for(|s| *s), if !stopping => {
                stopping = true;
                // Finish the request in hand, then close; idle connections close at once.
                conn.as_mut().graceful_shutdown();
            }
            _ = tokio::time::sleep_until(check_at.into()) => {
                if activity.idle_for(limits.idle_timeout) {
                    tracing::debug!("idle keep-alive connection closed");
                    return;
                }
            }
        }
    }
}

/// Serves one overflow connection: one request, short header timeout, `Connection: close`;
/// health endpoints answer normally, everything else 503 + `Retry-After`.
async fn serve_overflow(
    stream: TcpStream,
    app: Router,
    limits: Arc<EdgeLimits>,
    busy: Arc<AtomicBool>,
) {
    let max = limits.max_connections;
    let svc = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
        busy.store(true, Ordering::Release);
        let app = app.clone();
        async move {
            if matches!(req.uri().path(), "/healthz" | "/readyz") {
                app.oneshot(req).await
            } else {
                Ok(AppError::Unavailable(format!(
                    "the service is at its connection limit ({max}); retry later"
                ))
                .into_response())
            }
        }
    });
    let mut builder = http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.overflow_header_timeout)
        .keep_alive(false);
    let conn = builder.serve_connection(TokioIo::new(stream), svc);
    // A client that does not read its answer must not hold the slot: one hard deadline.
    let deadline = limits.overflow_header_timeout + OVERFLOW_ANSWER_DEADLINE;
    match tokio::time::timeout(deadline, conn).await {
        Ok(Err(e)) => tracing::debug!(error = %e, "overflow connection ended"),
        Err(_) => tracing::debug!("overflow connection timed out"),
        Ok(Ok(())) => {}
    }
}

/// When a connection last moved a byte and how many requests it has in hand.
struct Activity {
    start: Instant,
    /// Milliseconds since `start` of the last successful read or write.
    last_ms: AtomicU64,
    in_flight: AtomicUsize,
}

impl Activity {
    fn new() -> Self {
        Self {
            start: Instant::now(),
            last_ms: AtomicU64::new(0),
            in_flight: AtomicUsize::new(0),
        }
    }

    fn touch(&self) {
        let ms = u64::try_from(self.start.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.last_ms.store(ms, Ordering::Relaxed);
    }

    fn last(&self) -> Instant {
        self.start + Duration::from_millis(self.last_ms.load(Ordering::Relaxed))
    }

    /// True if no request is in hand and nothing moved for `idle`.
    fn idle_for(&self, idle: Duration) -> bool {
        self.in_flight.load(Ordering::Acquire) == 0 && self.last().elapsed() >= idle
    }

    /// When to look again: `idle` after the last byte, or `idle` from now while a request is
    /// in hand (a long computation moves no bytes and must not be cut).
    fn idle_deadline(&self, idle: Duration) -> Instant {
        if self.in_flight.load(Ordering::Acquire) > 0 {
            Instant::now() + idle
        } else {
            self.last() + idle
        }
    }
}

/// Counts a request in hand for as long as it lives (also when its connection is dropped).
struct InFlight(Arc<Activity>);

impl InFlight {
    fn enter(activity: Arc<Activity>) -> Self {
        activity.in_flight.fetch_add(1, Ordering::AcqRel);
        Self(activity)
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        // The answer is written after this: its bytes count as activity from here on.
        self.0.touch();
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A TCP stream that records every byte moved in [`Activity`] (for the idle timeout).
struct Tracked {
    inner: TcpStream,
    activity: Arc<Activity>,
}

impl AsyncRead for Tracked {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            self.activity.touch();
        }
        r
    }
}

impl AsyncWrite for Tracked {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write(cx, buf);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        r
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let r = Pin::new(&mut self.inner).poll_write_vectored(cx, bufs);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        r
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_needs_no_request_in_hand() {
        let a = Arc::new(Activity::new());
        assert!(a.idle_for(Duration::ZERO));
        let g = InFlight::enter(a.clone());
        assert!(!a.idle_for(Duration::ZERO));
        // While a request is in hand the next look is a full period away, never in the past.
        assert!(a.idle_deadline(Duration::from_secs(5)) > Instant::now());
        drop(g);
        assert!(a.idle_for(Duration::ZERO));
        assert!(!a.idle_for(Duration::from_secs(3600)));
    }

    #[tokio::test]
    async fn overflow_evicts_the_oldest_idle_connection_only() {
        let idle = || OverflowSlot {
            handle: tokio::spawn(std::future::pending::<()>()),
            busy: Arc::new(AtomicBool::new(false)),
        };
        let mut q = VecDeque::new();
        assert!(make_overflow_room(&mut q, 2));
        q.push_back(idle());
        q.push_back(idle());
        q[0].busy.store(true, Ordering::Release);
        // Full: the busy first slot stays, the idle second one is evicted.
        assert!(make_overflow_room(&mut q, 2));
        assert_eq!(q.len(), 1);
        assert!(q[0].busy.load(Ordering::Acquire));
        q.push_back(idle());
        q[1].busy.store(true, Ordering::Release);
        // Every slot answering: no room.
        assert!(!make_overflow_room(&mut q, 2));
        assert_eq!(q.len(), 2);
        for s in q {
            s.handle.abort();
        }
        assert!(!make_overflow_room(&mut VecDeque::new(), 0));
    }
}
