//! The application's error: what a use case can fail with, by kind (not found, invalid,
//! conflicting, unavailable, internal), with the failing fields, rows or batch indexes.
//! The HTTP edge (`crate::http::error`) maps each kind to a status and a problem+json body.

use serde::{Deserialize, Serialize};

/// Most characters of an input value echoed in an error answer; a longer value is cut
/// with an ellipsis and its length, so an absurd input is never sent back whole.
pub const MAX_ECHO_CHARS: usize = 100;

/// A quoted echo longer than this is clipped by [`clip_echoes`]: the allowance above
/// [`MAX_ECHO_CHARS`] leaves a value already cut by [`clip`] (ellipsis and length) as it is.
const ECHO_CLIP_THRESHOLD: usize = MAX_ECHO_CHARS + 30;

/// Most characters of a whole `detail` or `reason`, the last guard against echoes that
/// were not quoted.
pub const MAX_MESSAGE_CHARS: usize = 2_000;

/// At most [`MAX_ECHO_CHARS`] characters of `value` for an error message; a longer value
/// ends in `…` and states its original length in characters.
pub fn clip(value: &str) -> String {
    clip_to(value, MAX_ECHO_CHARS)
}

/// At most `max` characters of `value`, then `… (N characters)`.
fn clip_to(value: &str, max: usize) -> String {
    match value.char_indices().nth(max) {
        Some((at, _)) => format!("{}… ({} characters)", &value[..at], value.chars().count()),
        None => value.to_string(),
    }
}

/// `msg` with every quoted segment (`'…'`, `"…"` or `` `…` ``, as handlers and serde quote
/// input) longer than the threshold clipped by [`clip`], and the whole message cut at
/// [`MAX_MESSAGE_CHARS`]. Applied to every answer centrally, so a value echoed by a library
/// message (serde, axum rejections) or a handler that forgot [`clip`] stays bounded.
pub fn clip_echoes(msg: &str) -> String {
    const QUOTES: [char; 3] = ['\'', '"', '`'];
    let mut out = String::with_capacity(msg.len().min(4 * MAX_MESSAGE_CHARS));
    let mut rest = msg;
    while let Some(open) = rest.find(QUOTES) {
        let q = rest[open..].chars().next().unwrap_or('"');
        let body_start = open + q.len_utf8();
        out.push_str(&rest[..body_start]);
        rest = &rest[body_start..];
        // Unterminated: not an echo we can delimit; the total cap below still applies.
        let Some(close) = rest.find(q) else { break };
        let content = &rest[..close];
        if content.chars().nth(ECHO_CLIP_THRESHOLD).is_some() {
            out.push_str(&clip(content));
        } else {
            out.push_str(content);
        }
        out.push(q);
        rest = &rest[close + q.len_utf8()..];
        if out.len() > 4 * MAX_MESSAGE_CHARS {
            break;
        }
    }
    out.push_str(rest);
    clip_to(&out, MAX_MESSAGE_CHARS)
}

/// One failing item of a validation error: which field, file row or batch index, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct FieldError {
    /// Name of the failing field (JSON path-like, e.g. `measurements[3].heights_mm`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// 1-based row of an uploaded text file (CSV or RAILPROF) where the problem is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub row: Option<usize>,
    /// 0-based index of the item in a JSON batch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub index: Option<usize>,
    /// What is wrong, in words.
    pub reason: String,
}

impl FieldError {
    /// An error naming a field.
    pub fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: Some(field.into()),
            reason: reason.into(),
            ..Self::default()
        }
    }
    /// An error naming a 1-based file row.
    pub fn row(row: usize, reason: impl Into<String>) -> Self {
        Self {
            row: Some(row),
            reason: reason.into(),
            ..Self::default()
        }
    }
    /// An error naming a 0-based batch index (and optionally a field of that item).
    pub fn index(index: usize, field: Option<&str>, reason: impl Into<String>) -> Self {
        Self {
            index: Some(index),
            field: field.map(str::to_string),
            reason: reason.into(),
            ..Self::default()
        }
    }
}

/// A failure of a use case or of a request; `crate::http` answers it as problem+json.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// 400: the request cannot be parsed (malformed JSON/CSV, bad query string).
    #[error("bad request: {0}")]
    BadRequest(String, Vec<FieldError>),
    /// 401: no token, or an unknown or revoked one.
    #[error("unauthorized: {0}")]
    Unauthorized(String),
    /// 403: a valid token without the needed scope.
    #[error("forbidden: {0}")]
    Forbidden(String),
    /// 404: the resource does not exist.
    #[error("not found: {0}")]
    NotFound(String),
    /// 405: the path exists without this method.
    #[error("method not allowed: {0}")]
    MethodNotAllowed(String),
    /// 409: conflicts with stored state (same id, other content).
    #[error("conflict: {0}")]
    Conflict(String, Vec<FieldError>),
    /// 408: the body did not arrive within the body deadline (`--body-timeout-secs`).
    #[error("request timeout: {0}")]
    RequestTimeout(String),
    /// 413: the body is over the configured limit.
    #[error("payload too large: {0}")]
    PayloadTooLarge(String),
    /// 415: the content type is not one this endpoint takes.
    #[error("unsupported media type: {0}")]
    UnsupportedMediaType(String),
    /// 422: well-formed but invalid content; `errors` names every failing item.
    #[error("unprocessable: {0}")]
    Unprocessable(String, Vec<FieldError>),
    /// 503: the service cannot answer now (database unreachable, shutting down).
    #[error("unavailable: {0}")]
    Unavailable(String),
    /// 500: a bug or an unexpected storage failure; details are logged, not sent.
    #[error("internal: {0}")]
    Internal(String),
}

impl AppError {
    /// 400 with a detail.
    pub fn bad_request(detail: impl Into<String>) -> Self {
        Self::BadRequest(detail.into(), Vec::new())
    }
    /// 401 with a detail.
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        Self::Unauthorized(detail.into())
    }
    /// 403 with a detail.
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::Forbidden(detail.into())
    }
    /// 404 with a detail.
    pub fn not_found(detail: impl Into<String>) -> Self {
        Self::NotFound(detail.into())
    }
    /// 409 with a detail and the conflicting items.
    pub fn conflict(detail: impl Into<String>, errors: Vec<FieldError>) -> Self {
        Self::Conflict(detail.into(), errors)
    }
    /// 413 with a detail.
    pub fn payload_too_large(detail: impl Into<String>) -> Self {
        Self::PayloadTooLarge(detail.into())
    }
    /// 415 with a detail.
    pub fn unsupported_media_type(detail: impl Into<String>) -> Self {
        Self::UnsupportedMediaType(detail.into())
    }
    /// 422 with a detail and the failing items.
    pub fn unprocessable(detail: impl Into<String>, errors: Vec<FieldError>) -> Self {
        Self::Unprocessable(detail.into(), errors)
    }
    /// 422 for one failing field.
    pub fn invalid_field(field: &str, reason: impl Into<String>) -> Self {
        let reason = reason.into();
        Self::Unprocessable(
            format!("{}: {reason}", clip(field)),
            vec![FieldError::field(field, reason)],
        )
    }
    /// 500; the message is logged and replaced by a generic detail in the answer.
    pub fn internal(detail: impl Into<String>) -> Self {
        Self::Internal(detail.into())
    }
}

impl From<sqlx::Error> for AppError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            // The pool could not hand out a connection in time, or the server went away.
            sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed | sqlx::Error::Io(_) => {
                AppError::Unavailable(format!("database unavailable: {e}"))
            }
            sqlx::Error::Database(ref d) if transient(d.as_ref()) => {
                AppError::Unavailable(format!("the database is busy, retry later: {e}"))
            }
            other => AppError::Internal(format!("database: {other}")),
        }
    }
}

/// True for a database error that says "overloaded, retry", not "broken": SQLite's
/// SQLITE_BUSY / SQLITE_LOCKED (and their extended codes) after the busy timeout; on
/// PostgreSQL a serialization failure or deadlock (40001, 40P01), a lock not available
/// (55P03), a cancelled statement (57014: the statement timeout), too many connections
/// (53300) or a server shutting down (57P01–57P03).
fn transient(d: &dyn sqlx::error::DatabaseError) -> bool {
    let Some(code) = d.code() else {
        return false;
    };
    if d.try_downcast_ref::<sqlx::sqlite::SqliteError>().is_some() {
        return code.parse::<i64>().is_ok_and(|c| matches!(c & 0xff, 5 | 6));
    }
    matches!(
        code.as_ref(),
        "40001" | "40P01" | "55P03" | "57014" | "53300" | "57P01" | "57P02" | "57P03"
    )
}

impl From<crate::store::StoreError> for AppError {
    fn from(e: crate::store::StoreError) -> Self {
        match e {
            crate::store::StoreError::Db(e) => e.into(),
            other => AppError::Internal(other.to_string()),
        }
    }
}
