//! The dashboard: server-rendered HTML pages with inline SVG charts (read scope), usable
//! without JavaScript and with nothing loaded from elsewhere.
//!
//! Pages: the network overview (`/dashboard`), a section (`/dashboard/sections/{id}`) and a
//! weld (`/dashboard/sections/{id}/welds/{weld_id}`). A person signs in once with a read
//! token (`/dashboard/sign-in`); the service then starts a server-side session
//! ([`crate::store::sessions`]) and puts its random id — never the token — into the HttpOnly,
//! SameSite=Strict cookie [`crate::api::TOKEN_COOKIE`] that the API's read extractor also
//! accepts. Sign-out ends the session; revoking the token ends all of its sessions. With the
//! service's public-read flag on, no sign-in is needed. `weldforce demo` prints a one-time
//! link (`/dashboard/sign-in/{code}`, see [`one_time_link`]) that signs the browser in directly.

pub mod html;
mod pages;
pub mod svg;

use crate::api::auth::session_cookie;
use crate::api::{AppError, RequireRead, TOKEN_COOKIE};
use crate::app::AppState;
use crate::store::sessions;
use crate::store::tokens::{self, Scope, TokenInfo};
use axum::extract::{Form, OriginalUri, Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::Router;
use html::{page, BASE};
use serde::Deserialize;
use std::time::Duration;
use svg::escape;

/// Lifetime of a dashboard session and its cookie (12 h): long enough for a working day.
pub const SESSION_TTL: Duration = Duration::from_secs(12 * 3600);

pub use crate::app::sign_in::MAX_PENDING_SIGN_IN_CODES;

/// Routes of the dashboard pages, its assets, the sign-in flow and `/` (a redirect here).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/", get(|| async { Redirect::to(BASE) }))
        .route(BASE, get(pages::overview))
        .route("/dashboard/sections/{section_id}", get(pages::section))
        .route(
            "/dashboard/sections/{section_id}/welds/{weld_id}",
            get(pages::weld),
        )
        .route("/dashboard/sign-in", get(sign_in_form).post(sign_in))
        .route("/dashboard/sign-in/{code}", get(sign_in_link))
        .route("/dashboard/sign-out", axum::routing::post(sign_out))
        .route(html::CSS_PATH, get(css))
        .route(html::JS_PATH, get(js))
}

/// Why a page cannot be shown; rendered as an HTML page with the matching status.
#[derive(Debug)]
pub(crate) enum PageError {
    /// No valid read token: go to the sign-in form, then back to `next`; a stale cookie
    /// (revoked or unknown token) is cleared on the way, so public reads work again.
    SignIn {
        /// Where to return after signing in.
        next: String,
        /// The request carried a token cookie that did not verify.
        clear_cookie: bool,
    },
    /// A token without read scope, or another 4xx from the API layer.
    Denied(StatusCode, String),
    /// The section or weld does not exist.
    NotFound(String),
    /// A query parameter is invalid.
    BadRequest(String),
    /// Storage or computation failed (logged; a generic text is shown).
    Internal(String),
    /// The service cannot answer now.
    Unavailable(String),
}

impl From<crate::store::StoreError> for PageError {
    fn from(e: crate::store::StoreError) -> Self {
        PageError::from(AppError::from(e))
    }
}

impl From<AppError> for PageError {
    fn from(e: AppError) -> Self {
        match e {
            AppError::Internal(m) => PageError::Internal(m),
            AppError::Unavailable(m) => PageError::Unavailable(m),
            AppError::NotFound(m) => PageError::NotFound(m),
            other => PageError::Denied(other.status(), other.to_string()),
        }
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let (status, title, text) = match self {
            PageError::SignIn { next, clear_cookie } => {
                let to = format!("{BASE}/sign-in?next={}", html::url_encode(&next));
                let mut r = Redirect::to(&to).into_response();
                if clear_cookie {
                    if let Some(c) = session_cookie_header("", &HeaderMap::new()) {
                        r.headers_mut().insert(header::SET_COOKIE, c);
                    }
                }
                return r;
            }
            PageError::Denied(s, m) => (s, "Access denied", m),
            PageError::NotFound(m) => (StatusCode::NOT_FOUND, "Not found", m),
            PageError::BadRequest(m) => (StatusCode::BAD_REQUEST, "Bad request", m),
            PageError::Internal(m) => {
                tracing::error!(error = %m, "dashboard page failed");
                (
                    StatusCode::INTERNAL_SERVER_ERROR,
                    "Something went wrong",
                    "The page could not be built; the error has been logged.".to_string(),
                )
            }
            PageError::Unavailable(m) => (StatusCode::SERVICE_UNAVAILABLE, "Unavailable", m),
        };
        let body = format!(
            "<h1>{}</h1><p class=\"error\">{}</p><p><a href=\"{BASE}\">Back to the network overview</a></p>",
            escape(title),
            escape(&text)
        );
        html_response(status, page(title, &[], false, &body))
    }
}

/// An HTML answer with the dashboard's security headers.
pub(crate) fn html_response(status: StatusCode, body: String) -> Response {
    let mut r = (status, body).into_response();
    let h = r.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/html; charset=utf-8"),
    );
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(html::CSP),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("same-origin"),
    );
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

/// Checks read access for a page; failures become a redirect to the sign-in form or an
/// HTML error. Returns whether the reader is signed in with a token (for the sign-out button).
pub(crate) fn reader(
    auth: Result<RequireRead, AppError>,
    uri: &OriginalUri,
    headers: &HeaderMap,
) -> Result<bool, PageError> {
    match auth {
        Ok(RequireRead(c)) => Ok(c.token.is_some()),
        Err(AppError::Unauthorized(_)) => Err(PageError::SignIn {
            clear_cookie: has_token_cookie(headers),
            next: uri
                .0
                .path_and_query()
                .map(|p| p.as_str().to_string())
                .unwrap_or_else(|| BASE.to_string()),
        }),
        Err(e) => Err(e.into()),
    }
}

async fn css() -> Response {
    asset("text/css; charset=utf-8", html::CSS)
}

async fn js() -> Response {
    asset("text/javascript; charset=utf-8", html::JS)
}

fn asset(ctype: &'static str, body: &'static str) -> Response {
    let mut r = body.into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(ctype));
    h.insert(
        header::CACHE_CONTROL,
        HeaderValue::from_static("public, max-age=3600"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    r
}

/// True when the request carries the token cookie at all.
fn has_token_cookie(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .any(|kv| kv.trim().starts_with(&format!("{TOKEN_COOKIE}=")))
}

/// A local path to return to after signing in; anything else falls back to the overview.
fn safe_next(next: Option<&str>) -> String {
    match next {
        Some(n)
            if n.starts_with(BASE)
                && !n.starts_with("//")
                && !n.contains('\\')
                && !n.chars().any(|c| c.is_control()) =>
        {
            n.to_string()
        }
        _ => BASE.to_string(),
    }
}

/// Rejects cross-site form posts: when the browser sends an Origin, it must be this host.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) else {
        return true;
    };
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let origin_host = origin
        .split_once("://")
        .map(|(_, rest)| rest)
        .unwrap_or(origin);
    !host.is_empty() && origin_host.eq_ignore_ascii_case(host)
}

/// The Set-Cookie value carrying a session id (empty: delete the cookie).
fn session_cookie_header(session_id: &str, headers: &HeaderMap) -> Option<HeaderValue> {
    // Behind a TLS proxy the cookie is marked Secure; on plain http (the demo) it cannot be.
    let secure = headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|p| p.eq_ignore_ascii_case("https"));
    let max_age = if session_id.is_empty() {
        0
    } else {
        SESSION_TTL.as_secs()
    };
    // SameSite=Strict also suits the one-time link: it is opened from a terminal or typed
    // (no cross-site initiator), and its redirect to the dashboard is then same-site.
    HeaderValue::from_str(&format!(
        "{TOKEN_COOKIE}={session_id}; Path=/; HttpOnly; SameSite=Strict; Max-Age={max_age}{}",
        if secure { "; Secure" } else { "" }
    ))
    .ok()
}

fn sign_in_page(
    status: StatusCode,
    next: &str,
    error: Option<&str>,
    public_read: bool,
) -> Response {
    let mut body = String::from("<div class=\"signin\"><h1>Sign in</h1>");
    body.push_str(
        "<p class=\"lead\">Paste a token with the <code>read</code> scope (created with \
         <code>weldforce token create --scope read</code>). It starts a session of 12 hours \
         in this browser; the token itself is not kept.</p>",
    );
    if public_read {
        body.push_str(&format!(
            "<p class=\"notice\">Public reads are on: you can also <a href=\"{}\">continue without a token</a>.</p>",
            escape(next)
        ));
    }
    if let Some(e) = error {
        body.push_str(&format!("<p class=\"error\">{}</p>", escape(e)));
    }
    body.push_str(&format!(
        "<form method=\"post\" action=\"{BASE}/sign-in\">\
         <label>Token<input type=\"password\" name=\"token\" autocomplete=\"off\" required autofocus></label>\
         <input type=\"hidden\" name=\"next\" value=\"{}\">\
         <button class=\"primary\" type=\"submit\">Sign in</button></form></div>",
        escape(next)
    ));
    html_response(status, page("Sign in", &[], false, &body))
}

/// Query of the sign-in form.
#[derive(Debug, Deserialize)]
struct NextQuery {
    next: Option<String>,
}

async fn sign_in_form(
    State(state): State<AppState>,
    q: Result<axum::extract::Query<NextQuery>, axum::extract::rejection::QueryRejection>,
) -> Response {
    let next = q.ok().and_then(|q| q.0.next);
    sign_in_page(
        StatusCode::OK,
        &safe_next(next.as_deref()),
        None,
        state.auth.public_read,
    )
}

/// Body of the sign-in form.
#[derive(Debug, Deserialize)]
struct SignInForm {
    token: String,
    next: Option<String>,
}

async fn sign_in(
    State(state): State<AppState>,
    headers: HeaderMap,
    form: Result<Form<SignInForm>, axum::extract::rejection::FormRejection>,
) -> Response {
    let public = state.auth.public_read;
    if !same_origin(&headers) {
        return sign_in_page(
            StatusCode::FORBIDDEN,
            BASE,
            Some("cross-site sign-in refused"),
            public,
        );
    }
    let Ok(Form(f)) = form else {
        return sign_in_page(
            StatusCode::BAD_REQUEST,
            BASE,
            Some("the form was incomplete"),
            public,
        );
    };
    let next = safe_next(f.next.as_deref());
    let token = f.token.trim();
    match tokens::verify(&state.db, token).await {
        Ok(Some(info)) if info.scope.allows(Scope::Read) => {
            start_session(&state, &info, &next, &headers).await
        }
        Ok(Some(info)) => sign_in_page(
            StatusCode::FORBIDDEN,
            &next,
            Some(&format!(
                "this token has scope {}; the dashboard needs read (or admin)",
                info.scope
            )),
            public,
        ),
        Ok(None) => sign_in_page(
            StatusCode::UNAUTHORIZED,
            &next,
            Some("unknown or revoked token"),
            public,
        ),
        Err(e) => PageError::from(e).into_response(),
    }
}

/// Starts a session for a verified reader and redirects to `next` with its cookie.
async fn start_session(
    state: &AppState,
    info: &TokenInfo,
    next: &str,
    headers: &HeaderMap,
) -> Response {
    // The browser's previous session, if any, is replaced: end it rather than orphan it.
    if let Some(old) = session_cookie(headers) {
        if let Err(e) = sessions::revoke(&state.db, &old).await {
            return PageError::from(e).into_response();
        }
    }
    match sessions::create(&state.db, info, SESSION_TTL).await {
        Ok(id) => signed_in_redirect(&id, next, headers),
        Err(e) => PageError::from(e).into_response(),
    }
}

fn signed_in_redirect(session_id: &str, next: &str, headers: &HeaderMap) -> Response {
    let mut r = Redirect::to(next).into_response();
    if let Some(c) = session_cookie_header(session_id, headers) {
        r.headers_mut().insert(header::SET_COOKIE, c);
    }
    let h = r.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    // The one-time link's code is in the URL of this answer: never pass it on as a referrer.
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    r
}

async fn sign_out(State(state): State<AppState>, headers: HeaderMap) -> Response {
    if !same_origin(&headers) {
        return PageError::Denied(StatusCode::FORBIDDEN, "cross-site sign-out refused".into())
            .into_response();
    }
    // End the session on the server too: a copy of the cookie must stop working at once.
    if let Some(id) = session_cookie(&headers) {
        if let Err(e) = sessions::revoke(&state.db, &id).await {
            return PageError::from(e).into_response();
        }
    }
    let mut r = Redirect::to(&format!("{BASE}/sign-in")).into_response();
    if let Some(c) = session_cookie_header("", &headers) {
        r.headers_mut().insert(header::SET_COOKIE, c);
    }
    r
}

/// Registers a one-time sign-in code for `token`, valid for `ttl` in this service; the path
/// `/dashboard/sign-in/{code}` then signs a browser in once. Returns that path.
pub fn one_time_link(state: &AppState, token: &str, ttl: Duration) -> String {
    format!("{BASE}/sign-in/{}", state.sign_in_codes.issue(token, ttl))
}

async fn sign_in_link(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(code): Path<String>,
) -> Response {
    match state.sign_in_codes.redeem(&code) {
        Some(token_id) => {
            // The token may have been revoked since the link was made.
            match tokens::active_by_id(&state.db, &token_id).await {
                Ok(Some(info)) if info.scope.allows(Scope::Read) => {
                    start_session(&state, &info, BASE, &headers).await
                }
                Ok(_) => sign_in_page(
                    StatusCode::UNAUTHORIZED,
                    BASE,
                    Some("the token of this link is no longer valid"),
                    state.auth.public_read,
                ),
                Err(e) => PageError::from(e).into_response(),
            }
        }
        _ => sign_in_page(
            StatusCode::NOT_FOUND,
            BASE,
            Some(
                "this sign-in link has expired or was used already; sign in with the token instead",
            ),
            state.auth.public_read,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_must_stay_on_the_dashboard() {
        assert_eq!(
            safe_next(Some("/dashboard/sections/a")),
            "/dashboard/sections/a"
        );
        assert_eq!(safe_next(Some("https://evil.example/")), BASE);
        assert_eq!(safe_next(Some("//evil.example")), BASE);
        assert_eq!(safe_next(Some("/api/v1/tokens")), BASE);
        assert_eq!(safe_next(None), BASE);
    }

    #[test]
    fn origin_check() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, HeaderValue::from_static("127.0.0.1:8080"));
        assert!(same_origin(&h));
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://127.0.0.1:8080"),
        );
        assert!(same_origin(&h));
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://evil.example"),
        );
        assert!(!same_origin(&h));
    }

    #[test]
    fn cookie_is_httponly_strict() {
        let mut h = HeaderMap::new();
        let c = session_cookie_header("00ff", &h).unwrap();
        let s = c.to_str().unwrap();
        assert!(s.starts_with("weldforce_token=00ff;"));
        assert!(s.contains("HttpOnly") && s.contains("SameSite=Strict") && s.contains("Path=/"));
        assert!(s.contains("Max-Age=43200") && !s.contains("Secure"));
        let gone = session_cookie_header("", &h).unwrap();
        assert!(gone.to_str().unwrap().contains("Max-Age=0"));
        // Behind a TLS-terminating proxy the cookie is Secure.
        h.insert("x-forwarded-proto", HeaderValue::from_static("https"));
        let c = session_cookie_header("00ff", &h).unwrap();
        assert!(c.to_str().unwrap().ends_with("; Secure"));
    }
}
