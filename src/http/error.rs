//! [`AppError`] at the HTTP edge: every failure becomes an RFC 9457
//! `application/problem+json` answer with a clear `detail` and, for validation, the failing
//! fields, rows or batch indexes. Extractor rejections are mapped here too, so a malformed
//! body, query or path answers like any other error.

use axum::extract::rejection::{BytesRejection, JsonRejection, PathRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts};
use axum::http::{header, HeaderValue, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::Router;
use serde::{Deserialize, Serialize};

pub use crate::app::error::{
    clip, clip_echoes, AppError, FieldError, MAX_ECHO_CHARS, MAX_MESSAGE_CHARS,
};
use crate::app::AppState;

/// Media type of every error body.
pub const PROBLEM_JSON: &str = "application/problem+json";

impl AppError {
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

impl From<PathRejection> for AppError {
    fn from(r: PathRejection) -> Self {
        AppError::bad_request(format!("invalid path parameter: {}", r.body_text()))
    }
}

/// `axum::Json` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default, FromRequest)]
#[from_request(via(axum::Json), rejection(AppError))]
pub struct ApiJson<T>(pub T);

/// `axum::extract::Query` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default, FromRequestParts)]
#[from_request(via(axum::extract::Query), rejection(AppError))]
pub struct ApiQuery<T>(pub T);

/// `axum::extract::Path` whose rejections are problem+json [`AppError`]s.
#[derive(Debug, Clone, Copy, Default, FromRequestParts)]
#[from_request(via(axum::extract::Path), rejection(AppError))]
pub struct ApiPath<T>(pub T);

/// Fallback for unknown paths: 404 problem+json.
pub async fn not_found(uri: Uri) -> AppError {
    AppError::not_found(format!("no route for {}", uri.path()))
}

/// Fallback for a known path with another method: 405 problem+json.
pub async fn method_not_allowed(uri: Uri) -> AppError {
    AppError::MethodNotAllowed(format!("{} does not take this method", uri.path()))
}

/// `router` with the problem+json answers of paths and methods no route has (404, 405),
/// for the API's and the dashboard's paths alike.
pub fn fallbacks(router: Router<AppState>) -> Router<AppState> {
    router
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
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

    #[tokio::test]
    async fn derived_extractors_answer_with_problems() {
        use axum::body::Body;
        use axum::extract::Request;
        use axum::http::request::Parts;
        let json = |ct: &str, body: &'static str| {
            Request::builder()
                .header(header::CONTENT_TYPE, ct)
                .body(Body::from(body))
                .unwrap()
        };
        let ok = ApiJson::<serde_json::Value>::from_request(json("application/json", "{}"), &())
            .await
            .unwrap();
        assert_eq!(ok.0, serde_json::json!({}));
        let e = ApiJson::<serde_json::Value>::from_request(json("text/plain", "{}"), &())
            .await
            .unwrap_err();
        assert_eq!(e.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
        let e = ApiJson::<serde_json::Value>::from_request(json("application/json", "{"), &())
            .await
            .unwrap_err();
        assert_eq!(e.status(), StatusCode::BAD_REQUEST);
        let e = ApiJson::<Vec<u8>>::from_request(json("application/json", "{}"), &())
            .await
            .unwrap_err();
        assert_eq!(e.status(), StatusCode::UNPROCESSABLE_ENTITY);
        let mut parts: Parts = Request::builder()
            .uri("/x?limit=abc")
            .body(())
            .unwrap()
            .into_parts()
            .0;
        #[derive(Debug, Deserialize)]
        struct Limit {
            #[allow(dead_code)]
            limit: u32,
        }
        let e = ApiQuery::<Limit>::from_request_parts(&mut parts, &())
            .await
            .unwrap_err();
        assert_eq!(e.status(), StatusCode::BAD_REQUEST);
        assert!(e.problem().detail.starts_with("invalid query string"));
    }
}
