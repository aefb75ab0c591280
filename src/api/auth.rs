//! Bearer-token authentication and scope checks as extractors.
//!
//! A token comes from `Authorization: Bearer <token>`. For read access only, the dashboard's
//! HttpOnly SameSite cookie [`TOKEN_COOKIE`] is accepted too: it carries a server-side session
//! id ([`crate::store::sessions`]), never a token, so a stolen cookie is no API token and a
//! session id is no bearer token. Cookies never authorise writes (no CSRF surface). With
//! `public_read` on, reads need no token at all; a token or session that is presented must
//! still be valid.

use super::{AppError, AppState};
use crate::store::sessions;
use crate::store::tokens::{self, Scope, TokenInfo};
use axum::extract::FromRequestParts;
use axum::http::header::{AUTHORIZATION, COOKIE};
use axum::http::request::Parts;
use axum::http::HeaderMap;

/// Name of the dashboard cookie; its value is a session id (the name is kept from the
/// versions that stored the token itself, so old cookies are simply refused and cleared).
pub const TOKEN_COOKIE: &str = "weldforce_token";

/// Who is calling: the verified token, or `None` for an anonymous public read.
#[derive(Debug, Clone)]
pub struct Caller {
    /// The presented, verified token.
    pub token: Option<TokenInfo>,
}

fn bearer(parts: &Parts) -> Result<Option<String>, AppError> {
    let Some(v) = parts.headers.get(AUTHORIZATION) else {
        return Ok(None);
    };
    let v = v
        .to_str()
        .map_err(|_| AppError::unauthorized("the Authorization header is not ASCII"))?;
    let mut it = v.splitn(2, ' ');
    match (it.next(), it.next()) {
        (Some(s), Some(t)) if s.eq_ignore_ascii_case("bearer") && !t.trim().is_empty() => {
            Ok(Some(t.trim().to_string()))
        }
        _ => Err(AppError::unauthorized(
            "the Authorization header must be 'Bearer <token>'",
        )),
    }
}

/// The value of the dashboard cookie (a session id), if the request carries a non-empty one.
pub(crate) fn session_cookie(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == TOKEN_COOKIE)
        .map(|(_, v)| v.trim().trim_matches('"').to_string())
        .filter(|v| !v.is_empty())
}

/// Verifies the presented token, if any (`allow_cookie`: else the session of the cookie).
async fn presented(
    parts: &Parts,
    state: &AppState,
    allow_cookie: bool,
) -> Result<Option<TokenInfo>, AppError> {
    if let Some(token) = bearer(parts)? {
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
    parts: &Parts,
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
