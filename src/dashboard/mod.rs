//! The dashboard: server-rendered HTML pages with inline SVG charts (read scope), usable
//! without JavaScript and with nothing loaded from elsewhere.
//!
//! Pages: the network overview (`/dashboard`), a section (`/dashboard/sections/{id}`), its
//! track model (`/dashboard/sections/{id}/track-model`) and a weld
//! (`/dashboard/sections/{id}/welds/{weld_id}`). A person signs in once with a read
//! token (`/dashboard/sign-in`); the service then starts a server-side session
//! ([`crate::store::sessions`]) and puts its random id — never the token — into the HttpOnly,
//! SameSite=Strict cookie [`crate::http::TOKEN_COOKIE`] that the API's read extractor also
//! accepts. Sign-out ends the session; revoking the token ends all of its sessions. With the
//! service's public-read flag on, no sign-in is needed. `weldforce demo` prints a one-time
//! link (`/dashboard/sign-in/{code}`, see [`one_time_link`]) that signs the browser in directly.
//!
//! The HTML is written with maud templates ([`layout`], `pages/`, [`svg`]): text from data is
//! escaped by default. The stylesheet and script are files under `assets/`, built in.

pub mod layout;
mod pages;
mod sign_in;
pub mod svg;

use crate::app::AppError;
use crate::app::AppState;
use crate::http::{RequireRead, TOKEN_COOKIE};
use axum::extract::OriginalUri;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::Router;
use layout::{page, BASE};
use maud::{html, Markup};
use sign_in::session_cookie_header;
use std::time::Duration;

/// Lifetime of a dashboard session and its cookie (12 h): long enough for a working day.
pub const SESSION_TTL: Duration = Duration::from_secs(12 * 3600);

pub use crate::store::sign_in_codes::MAX_PENDING as MAX_PENDING_SIGN_IN_CODES;

/// Routes of the dashboard pages, its assets, the sign-in flow and `/` (a redirect here).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/", get(|| async { Redirect::to(BASE) }))
        .route(BASE, get(pages::overview))
        .route("/dashboard/sections/{section_id}", get(pages::section))
        .route(
            "/dashboard/sections/{section_id}/track-model",
            get(pages::track_model),
        )
        .route(
            "/dashboard/sections/{section_id}/welds/{weld_id}",
            get(pages::weld),
        )
        .route(
            "/dashboard/sign-in",
            get(sign_in::sign_in_form).post(sign_in::sign_in),
        )
        .route("/dashboard/sign-in/{code}", get(sign_in::sign_in_link))
        .route(
            "/dashboard/sign-out",
            axum::routing::post(sign_in::sign_out),
        )
        .route(layout::CSS_PATH, get(css))
        .route(layout::JS_PATH, get(js))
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
            // A parameter the page passed on to a use case (the list's filters, a cursor).
            AppError::BadRequest(m, _) | AppError::Unprocessable(m, _) => PageError::BadRequest(m),
            other => PageError::Denied(other.status(), other.to_string()),
        }
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let (status, title, text) = match self {
            PageError::SignIn { next, clear_cookie } => {
                let to = format!("{BASE}/sign-in?next={}", layout::url_encode(&next));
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
        let body = html! {
            h1 { (title) }
            p class="error" { (text) }
            p { a href=(BASE) { "Back to the network overview" } }
        };
        html_response(status, page(title, &[], false, body))
    }
}

/// An HTML answer with the dashboard's security headers.
pub(crate) fn html_response(status: StatusCode, body: Markup) -> Response {
    let mut r = (status, body.into_string()).into_response();
    let h = r.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/html; charset=utf-8"),
    );
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(layout::CSP),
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
    asset("text/css; charset=utf-8", layout::CSS)
}

async fn js() -> Response {
    asset("text/javascript; charset=utf-8", layout::JS)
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

/// Registers a one-time sign-in code for `token`, valid for `ttl` in every instance on this
/// database; the path `/dashboard/sign-in/{code}` then signs a browser in once. Returns that
/// path.
pub async fn one_time_link(
    state: &AppState,
    token: &str,
    ttl: Duration,
) -> Result<String, crate::store::StoreError> {
    let code = crate::app::sign_in::issue(state, token, ttl).await?;
    Ok(format!("{BASE}/sign-in/{code}"))
}
