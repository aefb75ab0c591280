//! Sign-in and sign-out of the dashboard: the token form, the one-time link, the session
//! cookie. A verified read token starts a server-side session; only its id goes into the
//! cookie.

use super::layout::{page, BASE};
use super::{PageError, SESSION_TTL};
use crate::app::AppState;
use crate::http::session_cookie;
use crate::store::sessions;
use crate::store::tokens::{self, Scope, TokenInfo};
use axum::extract::{Form, Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use maud::{html, Markup};
use serde::Deserialize;
use std::time::Duration;

/// What the sign-in form shows.
struct SignInData<'a> {
    /// Where to return after signing in.
    next: &'a str,
    /// Why the last attempt failed, if it did.
    error: Option<&'a str>,
    /// Public reads are on: offer to continue without a token.
    public_read: bool,
}

/// The sign-in page.
fn render(d: &SignInData<'_>) -> Markup {
    let body = html! {
        div class="signin" {
            h1 { "Sign in" }
            p class="lead" {
                "Paste a token with the " code { "read" } " scope (created with "
                code { "weldforce token create --scope read" } "). It starts a session of 12 hours \
                 in this browser; the token itself is not kept."
            }
            @if d.public_read {
                p class="notice" {
                    "Public reads are on: you can also "
                    a href=(d.next) { "continue without a token" } "."
                }
            }
            @if let Some(e) = d.error {
                p class="error" { (e) }
            }
            form method="post" action={ (BASE) "/sign-in" } {
                label {
                    "Token"
                    input type="password" name="token" autocomplete="off" required autofocus;
                }
                input type="hidden" name="next" value=(d.next);
                button class="primary" type="submit" { "Sign in" }
            }
        }
    };
    page("Sign in", &[], false, body)
}

/// The sign-in page with a status and, after a failed attempt, why.
fn sign_in_page(
    status: StatusCode,
    next: &str,
    error: Option<&str>,
    public_read: bool,
) -> Response {
    let data = SignInData {
        next,
        error,
        public_read,
    };
    super::html_response(status, render(&data))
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
pub(super) fn session_cookie_header(session_id: &str, headers: &HeaderMap) -> Option<HeaderValue> {
    // SameSite=Strict also suits the one-time link: it is opened from a terminal or typed
    // (no cross-site initiator), and its redirect to the dashboard is then same-site.
    let max_age = if session_id.is_empty() {
        Duration::ZERO
    } else {
        SESSION_TTL
    };
    crate::http::session_set_cookie(session_id, max_age, headers)
}

/// Query of the sign-in form.
#[derive(Debug, Deserialize)]
pub(super) struct NextQuery {
    next: Option<String>,
}

/// `GET /dashboard/sign-in`: the token form.
pub(super) async fn sign_in_form(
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
pub(super) struct SignInForm {
    token: String,
    next: Option<String>,
}

/// `POST /dashboard/sign-in`: verifies the token and starts a session.
pub(super) async fn sign_in(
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

/// `POST /dashboard/sign-out`: ends the session and clears the cookie.
pub(super) async fn sign_out(State(state): State<AppState>, headers: HeaderMap) -> Response {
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

/// `GET /dashboard/sign-in/{code}`: redeems a one-time link and starts a session.
pub(super) async fn sign_in_link(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(code): Path<String>,
) -> Response {
    match crate::app::sign_in::redeem(&state, &code).await {
        Err(e) => PageError::from(e).into_response(),
        Ok(Some(token_id)) => {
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
        assert!(c.to_str().unwrap().contains("; Secure"));
    }
}
