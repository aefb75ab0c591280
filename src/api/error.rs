//! The one error type at the HTTP edge: every failure becomes an RFC 9457
//! `application/problem+json` answer with a clear `detail` and, for validation, the
//! failing fields, rows or batch indexes.

use axum::extract::rejection::{BytesRejection, JsonRejection, QueryRejection};
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

/// Media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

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

/// An HTTP-level failure; its `IntoResponse` writes a problem+json body.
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

    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            Self::BadRequest(..) => StatusCode::BAD_REQUEST,
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::Forbidden(_) => StatusCode::FORBIDDEN,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            Self::Conflict(..) => StatusCode::CONFLICT,
            Self::RequestTimeout(_) => StatusCode::REQUEST_TIMEOUT,
            Self::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Self::Unprocessable(..) => StatusCode::UNPROCESSABLE_ENTITY,
            Self::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    fn slug(&self) -> &'static str {
        match self {
            Self::BadRequest(..) => "bad-request",
            Self::Unauthorized(_) => "unauthorized",
            Self::Forbidden(_) => "forbidden",
            Self::NotFound(_) => "not-found",
            Self::MethodNotAllowed(_) => "method-not-allowed",
            Self::Conflict(..) => "conflict",
            Self::RequestTimeout(_) => "request-timeout",
            Self::PayloadTooLarge(_) => "payload-too-large",
            Self::UnsupportedMediaType(_) => "unsupported-media-type",
            Self::Unprocessable(..) => "validation",
            Self::Unavailable(_) => "unavailable",
            Self::Internal(_) => "internal",
        }
    }

    /// The problem document sent for this error.
    pub fn problem(&self) -> Problem {
        let status = self.status();
        let (detail, errors) = match self {
            Self::BadRequest(d, e) | Self::Conflict(d, e) | Self::Unprocessable(d, e) => {
                (d.clone(), e.clone())
            }
            Self::Internal(_) => (
                "an internal error occurred; it has been logged".to_string(),
                Vec::new(),
            ),
            Self::Unauthorized(d)
            | Self::Forbidden(d)
            | Self::NotFound(d)
            | Self::MethodNotAllowed(d)
            | Self::RequestTimeout(d)
            | Self::PayloadTooLarge(d)
            | Self::UnsupportedMediaType(d)
            | Self::Unavailable(d) => (d.clone(), Vec::new()),
        };
        // Every echo is bounded here, whatever the handler wrote (issue 8).
        let errors = errors
            .into_iter()
            .map(|e| FieldError {
                field: e.field.map(|f| clip(&f)),
                reason: clip_echoes(&e.reason),
                ..e
            })
            .collect();
        Problem {
            r#type: format!("urn:weldforce:problem:{}", self.slug()),
            title: status.canonical_reason().unwrap_or("Error").to_string(),
            status: status.as_u16(),
            detail: clip_echoes(&detail),
            errors,
        }
    }
}

/// An RFC 9457 problem document.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Problem {
    /// URI naming the kind of problem.
    pub r#type: String,
    /// Short human-readable summary of the kind (the status reason phrase).
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong in this case.
    pub detail: String,
    /// The failing fields, rows or batch indexes (empty when not a validation error).
    pub errors: Vec<FieldError>,
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        if let Self::Internal(msg) = &self {
            tracing::error!(error = %msg, "internal error");
        }
        let status = self.status();
        let body = serde_json::to_vec(&self.problem()).unwrap_or_else(|_| b"{}".to_vec());
        let mut resp = (status, body).into_response();
        resp.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if status == StatusCode::SERVICE_UNAVAILABLE {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        }
        if status == StatusCode::UNAUTHORIZED {
            resp.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"weldforce\""),
            );
        }
        resp
    }
}

impl From<sqlx::Error> for AppError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed => {
                AppError::Unavailable(format!("database unavailable: {e}"))
            }
            // SQLITE_BUSY / SQLITE_LOCKED (and their extended codes) after the busy timeout:
            // the database is overloaded, not broken; the client may retry.
            sqlx::Error::Database(ref d)
                if d.code()
                    .and_then(|c| c.parse::<i64>().ok())
                    .is_some_and(|c| matches!(c & 0xff, 5 | 6)) =>
            {
                AppError::Unavailable(format!("the database is busy, retry later: {e}"))
            }
            other => AppError::Internal(format!("database: {other}")),
        }
    }
}

impl From<crate::store::StoreError> for AppError {
    fn from(e: crate::store::StoreError) -> Self {
        match e {
            crate::store::StoreError::Db(e) => e.into(),
            other => AppError::Internal(other.to_string()),
        }
    }
}

impl From<JsonRejection> for AppError {
    fn from(r: JsonRejection) -> Self {
        let status = r.status();
        let text = r.body_text();
        match status {
            StatusCode::PAYLOAD_TOO_LARGE => AppError::payload_too_large(text),
            StatusCode::UNSUPPORTED_MEDIA_TYPE => AppError::unsupported_media_type(
                "expected a request with Content-Type: application/json",
            ),
            StatusCode::UNPROCESSABLE_ENTITY => AppError::unprocessable(text.clone(), vec![]),
            _ => AppError::bad_request(text),
        }
    }
}

/// Whether reading the body failed on the edge's body deadline (tower-http's
/// `RequestBodyDeadline`), somewhere in the rejection's chain of causes.
fn body_timed_out(r: &BytesRejection) -> bool {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = std::error::Error::source(r);
    while let Some(e) = cause {
        if e.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        cause = e.source();
    }
    false
}

impl From<BytesRejection> for AppError {
    fn from(r: BytesRejection) -> Self {
        if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
            AppError::payload_too_large("the request body is over the configured limit")
        } else if body_timed_out(&r) {
            AppError::RequestTimeout(
                "the request body did not arrive within the body deadline; nothing was stored"
                    .to_string(),
            )
        } else {
            AppError::bad_request(r.body_text())
        }
    }
}

impl From<QueryRejection> for AppError {
    fn from(r: QueryRejection) -> Self {
        AppError::bad_request(format!("invalid query string: {}", r.body_text()))
    }
}

/// `axum::Json` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiJson<T>(pub T);

impl<T, S> FromRequest<S> for ApiJson<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = AppError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let axum::Json(v) = axum::Json::<T>::from_request(req, state).await?;
        Ok(ApiJson(v))
    }
}

/// `axum::extract::Query` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiQuery<T>(pub T);

impl<T, S> axum::extract::FromRequestParts<S> for ApiQuery<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = AppError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Self::Rejection> {
        let axum::extract::Query(v) =
            axum::extract::Query::<T>::from_request_parts(parts, state).await?;
        Ok(ApiQuery(v))
    }
}

/// `axum::extract::Path` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiPath<T>(pub T);

impl<T, S> axum::extract::FromRequestParts<S> for ApiPath<T>
where
    T: serde::de::DeserializeOwned + Send,
    S: Send + Sync,
{
    type Rejection = AppError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Self::Rejection> {
        match axum::extract::Path::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Path(v)) => Ok(ApiPath(v)),
            Err(r) => Err(AppError::bad_request(format!(
                "invalid path parameter: {}",
                r.body_text()
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_keeps_short_values_and_cuts_long_ones_with_their_length() {
        assert_eq!(clip("abc"), "abc");
        let long = "é".repeat(30_000);
        let c = clip(&long);
        assert!(c.starts_with(&"é".repeat(MAX_ECHO_CHARS)));
        assert!(c.ends_with("… (30000 characters)"), "{c}");
        assert!(c.chars().count() < MAX_ECHO_CHARS + 30);
    }

    #[test]
    fn quoted_echoes_are_clipped_once_and_messages_are_capped() {
        let v = "x".repeat(30_000);
        for q in ['\'', '"', '`'] {
            let msg = format!("invalid value: {q}{v}{q}, expected a number");
            let c = clip_echoes(&msg);
            assert!(c.len() < 200, "{c}");
            assert!(
                c.ends_with(&format!("… (30000 characters){q}, expected a number")),
                "{c}"
            );
        }
        // Already clipped by a handler: left as it is (the length stays the original one).
        let once = format!("'{}' is not a side", clip(&v));
        assert_eq!(clip_echoes(&once), once);
        // Short quotes and apostrophes are untouched.
        let plain = "the batch's item 'm-1' isn't valid";
        assert_eq!(clip_echoes(plain), plain);
        // Unquoted echoes are bounded by the total cap.
        let bare = format!("bad: {v}");
        assert!(clip_echoes(&bare).chars().count() < MAX_MESSAGE_CHARS + 30);
    }

    #[test]
    fn problems_clip_detail_fields_and_reasons() {
        let v = "y".repeat(30_000);
        let e = AppError::invalid_field(&v, format!("'{v}' is wrong"));
        let p = e.problem();
        let body = serde_json::to_string(&p).unwrap();
        assert!(body.len() < 1_000, "{} bytes", body.len());
        assert!(p.detail.contains("(30000 characters)"));
        assert!(p.errors[0].reason.contains("(30000 characters)"));
        assert!(p.errors[0]
            .field
            .as_deref()
            .is_some_and(|f| f.ends_with("(30000 characters)")));
    }
}
