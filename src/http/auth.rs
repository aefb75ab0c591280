//! Bearer-token authentication and scope checks as extractors.
//!
//! A token comes from `Authorization: Bearer <token>`. For read access only, the dashboard's
//! HttpOnly SameSite cookie [`TOKEN_COOKIE`] is accepted too: it carries a server-side session
//! id ([`crate::store::sessions`]), never a token, so a stolen cookie is no API token and a
//! session id is no bearer token. Cookies never authorise writes (no CSRF surface). With
//! `public_read` on, reads need no token at all; a token or session that is presented must
//! still be valid.

use crate::app::{AppError, AppState};
use crate::store::sessions;
use crate::store::tokens::{self, Scope, TokenInfo};
use axum::extract::{FromRequestParts, OptionalFromRequestParts};
use axum::http::request::Parts;
use axum::http::{HeaderMap, HeaderValue};
use axum_extra::extract::cookie::{Cookie, SameSite};
use axum_extra::extract::CookieJar;
use axum_extra::headers::authorization::{Authorization, Bearer};
use axum_extra::TypedHeader;
use std::time::Duration;

/// Name of the dashboard cookie; its value is a session id (the name is kept from the
/// versions that stored the token itself, so old cookies are simply refused and cleared).
pub const TOKEN_COOKIE: &str = "weldforce_token";

/// Who is calling: the verified token, or `None` for an anonymous public read.
#[derive(Debug, Clone)]
pub struct Caller {
    /// The presented, verified token.
    pub token: Option<TokenInfo>,
}

/// The bearer token of the request, if it has an `Authorization` header; any other scheme,
/// a non-ASCII value or an empty token is refused (401), never taken as "no token".
async fn bearer(parts: &mut Parts) -> Result<Option<String>, AppError> {
    let malformed = || AppError::unauthorized("the Authorization header must be 'Bearer <token>'");
    let header =
        <TypedHeader<Authorization<Bearer>> as OptionalFromRequestParts<()>>::from_request_parts(
            parts,
            &(),
        )
        .await
        .map_err(|_| malformed())?;
    match header {
        None => Ok(None),
        Some(TypedHeader(Authorization(b))) => match b.token().trim() {
            "" => Err(malformed()),
            t => Ok(Some(t.to_string())),
        },
    }
}

/// The value of the dashboard cookie (a session id), if the request carries a non-empty one.
pub fn session_cookie(headers: &HeaderMap) -> Option<String> {
    CookieJar::from_headers(headers)
        .get(TOKEN_COOKIE)
        .map(|c| c.value_trimmed().to_string())
        .filter(|v| !v.is_empty())
}

/// The `Set-Cookie` value carrying `session_id` for `max_age` (an empty id deletes the
/// cookie: `Max-Age=0`). HttpOnly, SameSite=Strict, `Path=/`; `Secure` when the request came
/// through a TLS-terminating proxy (`X-Forwarded-Proto: https`): on plain http (the demo) a
/// Secure cookie would never be sent back.
pub fn session_set_cookie(
    session_id: &str,
    max_age: Duration,
    headers: &HeaderMap,
) -> Option<HeaderValue> {
    let secure = headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|p| p.eq_ignore_ascii_case("https"));
    let seconds = if session_id.is_empty() {
        0
    } else {
        i64::try_from(max_age.as_secs()).unwrap_or(i64::MAX)
    };
    // SameSite=Strict also suits the one-time link: it is opened from a terminal or typed
    // (no cross-site initiator), and its redirect to the dashboard is then same-site.
    let cookie = Cookie::build((TOKEN_COOKIE, session_id))
        .path("/")
        .http_only(true)
        .same_site(SameSite::Strict)
        .max_age(time::Duration::seconds(seconds))
        .secure(secure)
        .build();
    HeaderValue::from_str(&cookie.to_string()).ok()
}

/// Verifies the presented token, if any (`allow_cookie`: else the session of the cookie).
async fn presented(
    parts: &mut Parts,
    state: &AppState,
    allow_cookie: bool,
) -> Result<Option<TokenInfo>, AppError> {
    if let Some(token) = bearer(parts).await? {
        return match tokens::verify(&state.db, &token).await? {
            Some(info) => Ok(Some(info)),
            None => Err(AppError::unauthorized("unknown or revoked token")),
        };
    }
    let Some(session) = session_cookie(&parts.headers).filter(|_| allow_cookie) else {
        return Ok(None);
    };
    match sessions::verify(&state.db, &session).await? {
        Some(info) => Ok(Some(info)),
        None => Err(AppError::unauthorized(
            "unknown, expired or ended dashboard session; sign in again",
        )),
    }
}

fn check(info: TokenInfo, needed: &[Scope]) -> Result<TokenInfo, AppError> {
    if needed.iter().any(|n| info.scope.allows(*n)) {
        Ok(info)
    } else {
        let names: Vec<&str> = needed.iter().map(|s| s.as_str()).collect();
        Err(AppError::forbidden(format!(
            "a token with scope {} (or admin) is needed; this one has scope {}",
            names.join(" or "),
            info.scope
        )))
    }
}

async fn require(
    parts: &mut Parts,
    state: &AppState,
    needed: &[Scope],
    read_like: bool,
) -> Result<Caller, AppError> {
    match presented(parts, state, read_like).await? {
        Some(info) => Ok(Caller {
            token: Some(check(info, needed)?),
        }),
        None if read_like && state.auth.public_read => Ok(Caller { token: None }),
        None => {
            let names: Vec<&str> = needed.iter().map(|s| s.as_str()).collect();
            Err(AppError::unauthorized(format!(
                "a bearer token with scope {} is required",
                names.join(" or ")
            )))
        }
    }
}

/// Read access: a `read` or `admin` token (header) or session (cookie), or nothing when
/// public reads are on.
#[derive(Debug, Clone)]
pub struct RequireRead(pub Caller);

impl FromRequestParts<AppState> for RequireRead {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        Ok(Self(require(parts, state, &[Scope::Read], true).await?))
    }
}

/// Job status: what a trolley (`ingest`) or a dashboard (`read`) may follow.
#[derive(Debug, Clone)]
pub struct RequireJobRead(pub Caller);

impl FromRequestParts<AppState> for RequireJobRead {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        Ok(Self(
            require(parts, state, &[Scope::Read, Scope::Ingest], true).await?,
        ))
    }
}

/// Upload access: an `ingest` or `admin` bearer token.
#[derive(Debug, Clone)]
pub struct RequireIngest(pub TokenInfo);

impl FromRequestParts<AppState> for RequireIngest {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        let c = require(parts, state, &[Scope::Ingest], false).await?;
        c.token
            .map(Self)
            .ok_or_else(|| AppError::unauthorized("a bearer token with scope ingest is required"))
    }
}

/// Administration: an `admin` bearer token.
#[derive(Debug, Clone)]
pub struct RequireAdmin(pub TokenInfo);

impl FromRequestParts<AppState> for RequireAdmin {
    type Rejection = AppError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, AppError> {
        let c = require(parts, state, &[Scope::Admin], false).await?;
        c.token
            .map(Self)
            .ok_or_else(|| AppError::unauthorized("a bearer token with scope admin is required"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::header::{AUTHORIZATION, COOKIE};
    use axum::http::Request;

    fn parts(headers: &[(axum::http::HeaderName, &[u8])]) -> Parts {
        let mut b = Request::builder();
        for (k, v) in headers {
            b = b.header(k, HeaderValue::from_bytes(v).unwrap());
        }
        b.body(()).unwrap().into_parts().0
    }

    #[tokio::test]
    async fn bearer_takes_only_a_non_empty_bearer_token() {
        assert_eq!(bearer(&mut parts(&[])).await.unwrap(), None);
        for (ok, token) in [(b"Bearer abc".as_slice(), "abc"), (b"bearer  abc ", "abc")] {
            let got = bearer(&mut parts(&[(AUTHORIZATION, ok)])).await.unwrap();
            assert_eq!(got.as_deref(), Some(token));
        }
        for bad in [
            b"Bearer".as_slice(),
            b"Bearer ",
            b"Bearer    ",
            b"Basic dXNlcjpwYXNz",
            b"wf_00_00",
            b"Bearer wf_\xff\xfe_00",
        ] {
            let e = bearer(&mut parts(&[(AUTHORIZATION, bad)]))
                .await
                .unwrap_err();
            assert!(matches!(e, AppError::Unauthorized(_)), "{bad:?}");
        }
    }

    #[test]
    fn the_session_cookie_is_found_among_others() {
        let p = parts(&[(COOKIE, b"a=1; weldforce_token=\"00ff\"; b=2")]);
        assert_eq!(session_cookie(&p.headers).as_deref(), Some("00ff"));
        let p = parts(&[(COOKIE, b"a=1"), (COOKIE, b"weldforce_token=0a")]);
        assert_eq!(session_cookie(&p.headers).as_deref(), Some("0a"));
        assert_eq!(
            session_cookie(&parts(&[(COOKIE, b"weldforce_token=")]).headers),
            None
        );
        assert_eq!(
            session_cookie(&parts(&[(COOKIE, b"weldforce_tokens=1")]).headers),
            None
        );
    }

    #[test]
    fn the_set_cookie_is_httponly_strict_and_secure_behind_tls() {
        let ttl = Duration::from_secs(12 * 3600);
        let mut h = HeaderMap::new();
        let c = session_set_cookie("00ff", ttl, &h).unwrap();
        let s = c.to_str().unwrap();
        assert!(s.starts_with("weldforce_token=00ff;"), "{s}");
        assert!(
            s.contains("; HttpOnly") && s.contains("; SameSite=Strict"),
            "{s}"
        );
        assert!(
            s.contains("; Path=/") && s.contains("; Max-Age=43200"),
            "{s}"
        );
        assert!(!s.contains("Secure"), "{s}");
        let gone = session_set_cookie("", ttl, &h).unwrap();
        assert!(gone.to_str().unwrap().contains("; Max-Age=0"));
        h.insert("x-forwarded-proto", HeaderValue::from_static("https"));
        let c = session_set_cookie("00ff", ttl, &h).unwrap();
        assert!(c.to_str().unwrap().contains("; Secure"));
    }
}
