//! Network statistics endpoints (read scope):
//! `GET /api/v1/sections/{section_id}/statistics`, `GET /api/v1/statistics` (a list of
//! sections or the whole network) and `GET /api/v1/forecast` (Section 8 of the paper).

use super::validate::check_id;
use super::{ApiPath, AppError, AppState, FieldError, RequireRead};
use crate::app::statistics::{self as app_statistics, ForecastRequest, ForecastScope};
use crate::model::{CacheUsage, RailPreset};
use crate::stats::forecast::{Dispersion, STATIC_WHEEL_LOAD_KN, TABLE2_SPEEDS_KMH};
use crate::stats::{DEFAULT_BOOTSTRAP_RESAMPLES, DEFAULT_BOOTSTRAP_SEED, MAX_BOOTSTRAP_RESAMPLES};
use crate::store::population::PopulationFilter;
use axum::extract::{Query, RawQuery, State};
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};

/// Most section ids in one statistics request.
const MAX_SECTIONS: usize = 200;

/// Routes of the statistics endpoints.
pub fn routes() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/sections/{section_id}/statistics",
            get(section_statistics),
        )
        .route("/api/v1/statistics", get(statistics))
        .route("/api/v1/forecast", get(forecast_handler))
}

pub use crate::app::statistics::{ForecastAnswer as ForecastResponse, Scope, StatisticsResponse};

/// Query-string pairs; repeated keys are kept in order (`section_id=A&section_id=B`).
type Pairs = Vec<(String, String)>;

fn parse_pairs(raw: Option<&str>) -> Result<Pairs, AppError> {
    let Some(raw) = raw.filter(|r| !r.is_empty()) else {
        return Ok(Vec::new());
    };
    let uri: axum::http::Uri = format!("/?{raw}")
        .parse()
        .map_err(|_| AppError::bad_request("invalid query string"))?;
    let Query(pairs) = Query::<Pairs>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request(format!("invalid query string: {}", e.body_text())))?;
    Ok(pairs)
}

fn reject_unknown(pairs: &Pairs, known: &[&str]) -> Result<(), AppError> {
    let unknown: Vec<FieldError> = pairs
        .iter()
        .filter(|(k, _)| !known.contains(&k.as_str()))
        .map(|(k, _)| {
            FieldError::field(
                k.clone(),
                format!("unknown parameter; known: {}", known.join(", ")),
            )
        })
        .collect();
    if unknown.is_empty() {
        Ok(())
    } else {
        Err(AppError::BadRequest(
            "unknown query parameter".into(),
            unknown,
        ))
    }
}

fn single<'a>(pairs: &'a Pairs, key: &str) -> Result<Option<&'a str>, AppError> {
    let mut it = pairs.iter().filter(|(k, _)| k == key);
    let first = it.next().map(|(_, v)| v.as_str());
    if it.next().is_some() {
        return Err(AppError::BadRequest(
            format!("{key} given more than once"),
            vec![FieldError::field(key, "give this parameter at most once")],
        ));
    }
    Ok(first.filter(|v| !v.trim().is_empty()))
}

fn parse_number(key: &str, v: &str) -> Result<f64, AppError> {
    v.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| {
            AppError::BadRequest(
                format!("{key}: '{v}' is not a number"),
                vec![FieldError::field(
                    key,
                    format!("'{v}' is not a finite number"),
                )],
            )
        })
}

/// A date (`YYYY-MM-DD`, the whole day) or an RFC 3339 timestamp, in the stored form.
fn parse_bound(key: &str, v: &str, end_of_day: bool) -> Result<String, AppError> {
    let v = v.trim();
    let full = if v.len() == 10 && v.as_bytes().get(4) == Some(&b'-') {
        if end_of_day {
            format!("{v}T23:59:59Z")
        } else {
            format!("{v}T00:00:00Z")
        }
    } else {
        v.to_string()
    };
    crate::store::parse_time(&full).map_err(|e| AppError::invalid_field(key, e))
}

fn date_range(pairs: &Pairs) -> Result<(Option<String>, Option<String>), AppError> {
    let from = single(pairs, "measured_from")?
        .map(|v| parse_bound("measured_from", v, false))
        .transpose()?;
    let to = single(pairs, "measured_to")?
        .map(|v| parse_bound("measured_to", v, true))
        .transpose()?;
    if let (Some(f), Some(t)) = (&from, &to) {
        if f > t {
            return Err(AppError::invalid_field(
                "measured_to",
                format!("{t} is before measured_from {f}"),
            ));
        }
    }
    Ok((from, to))
}

/// Header saying whether a statistics answer came from the cache (`hit`) or was computed.
pub const CACHE_HEADER: &str = "x-statistics-cache";

/// Entries, bytes and bound of the statistics answers cache of `state`.
pub fn statistics_cache_usage(state: &AppState) -> CacheUsage {
    state.statistics_cache.usage()
}

/// Empties the statistics caches of `state` (benchmarks measure the uncached path with it).
pub fn clear_statistics_cache(state: &AppState) {
    state.statistics_cache.clear();
}

/// The cached statistics of `filter` as JSON, with the cache header.
async fn answer(state: &AppState, filter: PopulationFilter) -> Result<Response, AppError> {
    let (a, outcome) = app_statistics::statistics(state, filter).await?;
    Ok((
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            ),
            (
                HeaderName::from_static(CACHE_HEADER),
                HeaderValue::from_static(outcome.as_str()),
            ),
        ],
        a.body.clone(),
    )
        .into_response())
}

/// `GET /api/v1/sections/{section_id}/statistics?measured_from=&measured_to=`.
pub async fn section_statistics(
    State(state): State<AppState>,
    _auth: RequireRead,
    ApiPath(section_id): ApiPath<String>,
    RawQuery(raw): RawQuery,
) -> Result<Response, AppError> {
    let pairs = parse_pairs(raw.as_deref())?;
    reject_unknown(&pairs, &["measured_from", "measured_to"])?;
    check_id(&section_id).map_err(|e| AppError::invalid_field("section_id", e))?;
    let (measured_from, measured_to) = date_range(&pairs)?;
    let filter = PopulationFilter {
        section_ids: vec![section_id],
        measured_from,
        measured_to,
    };
    answer(&state, filter).await
}

/// `GET /api/v1/statistics?section_id=A&section_id=B&measured_from=&measured_to=`
/// (no section ids: the whole network).
pub async fn statistics(
    State(state): State<AppState>,
    _auth: RequireRead,
    RawQuery(raw): RawQuery,
) -> Result<Response, AppError> {
    let pairs = parse_pairs(raw.as_deref())?;
    reject_unknown(&pairs, &["section_id", "measured_from", "measured_to"])?;
    let mut section_ids: Vec<String> = Vec::new();
    let mut errors = Vec::new();
    for (_, v) in pairs.iter().filter(|(k, _)| k == "section_id") {
        // Comma lists are accepted too: section_id=A,B.
        for id in v.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match check_id(id) {
                Ok(()) if !section_ids.iter().any(|s| s == id) => section_ids.push(id.to_string()),
                Ok(()) => {}
                Err(e) => errors.push(FieldError::field("section_id", format!("'{id}': {e}"))),
            }
        }
    }
    if !errors.is_empty() {
        return Err(AppError::unprocessable("invalid section_id", errors));
    }
    if section_ids.len() > MAX_SECTIONS {
        return Err(AppError::invalid_field(
            "section_id",
            format!("at most {MAX_SECTIONS} sections per request (omit section_id for the whole network)"),
        ));
    }
    let (measured_from, measured_to) = date_range(&pairs)?;
    let filter = PopulationFilter {
        section_ids,
        measured_from,
        measured_to,
    };
    answer(&state, filter).await
}

/// A whole number of `key` within `0..=max` (422 naming the field otherwise; `what` says
/// what is expected).
fn parse_count(key: &str, v: &str, max: u64, what: &str) -> Result<u64, AppError> {
    match v.trim().parse::<u64>() {
        Ok(n) if n <= max => Ok(n),
        _ => Err(AppError::invalid_field(
            key,
            format!("'{}' is not {what}", crate::app::clip(v)),
        )),
    }
}

/// The forecast's population from `section_id` or `rail_profile` (not both).
fn forecast_scope(pairs: &Pairs) -> Result<ForecastScope, AppError> {
    let section = single(pairs, "section_id")?;
    let rail = single(pairs, "rail_profile")?;
    match (section, rail) {
        (Some(_), Some(_)) => Err(AppError::invalid_field(
            "rail_profile",
            "give section_id or rail_profile, not both",
        )),
        (Some(id), None) => {
            let id = id.trim();
            check_id(id).map_err(|e| AppError::invalid_field("section_id", e))?;
            Ok(ForecastScope::Section(id.to_string()))
        }
        (None, Some(r)) => r
            .trim()
            .parse::<RailPreset>()
            .map(|p| ForecastScope::RailProfile(p.as_str().to_string()))
            .map_err(|_| {
                AppError::invalid_field(
                    "rail_profile",
                    format!(
                        "unknown rail profile '{}' (known: 54E1, 60E1)",
                        crate::app::clip(r)
                    ),
                )
            }),
        (None, None) => Ok(ForecastScope::Network),
    }
}

/// `GET /api/v1/forecast?mean_inclination_mrad=&sd_inclination_mrad=|cov_inclination=
/// &speeds_kmh=&threshold_kn=&welds=&gamma=&section_id=|rail_profile=&bootstrap_resamples=&seed=`.
pub async fn forecast_handler(
    State(state): State<AppState>,
    _auth: RequireRead,
    RawQuery(raw): RawQuery,
) -> Result<Json<ForecastResponse>, AppError> {
    let pairs = parse_pairs(raw.as_deref())?;
    reject_unknown(
        &pairs,
        &[
            "mean_inclination_mrad",
            "sd_inclination_mrad",
            "cov_inclination",
            "speeds_kmh",
            "threshold_kn",
            "welds",
            "gamma",
            "section_id",
            "rail_profile",
            "bootstrap_resamples",
            "seed",
        ],
    )?;
    let num = |key: &str| -> Result<Option<f64>, AppError> {
        single(&pairs, key)?
            .map(|v| parse_number(key, v))
            .transpose()
    };
    let mean = num("mean_inclination_mrad")?.ok_or_else(|| {
        AppError::invalid_field(
            "mean_inclination_mrad",
            "required: the mean max abs inclination of the welds, mrad",
        )
    })?;
    let dispersion = match (num("sd_inclination_mrad")?, num("cov_inclination")?) {
        (Some(_), Some(_)) => {
            return Err(AppError::invalid_field(
                "cov_inclination",
                "give sd_inclination_mrad or cov_inclination, not both",
            ))
        }
        (Some(sd), None) => Dispersion::Sd(sd),
        (None, Some(c)) => Dispersion::Cov(c),
        (None, None) => Dispersion::Table2Cov,
    };
    let mut speeds_kmh = Vec::new();
    for (_, v) in pairs.iter().filter(|(k, _)| k == "speeds_kmh") {
        for s in v.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            speeds_kmh.push(parse_number("speeds_kmh", s)?);
        }
    }
    if speeds_kmh.is_empty() {
        speeds_kmh = TABLE2_SPEEDS_KMH.to_vec();
    }
    let threshold_kn = num("threshold_kn")?.unwrap_or(STATIC_WHEEL_LOAD_KN);
    let welds = match single(&pairs, "welds")? {
        None => None,
        Some(v) => Some(v.trim().parse::<u64>().map_err(|_| {
            AppError::BadRequest(
                format!("welds: '{v}' is not a whole number"),
                vec![FieldError::field(
                    "welds",
                    format!("'{v}' is not a whole number"),
                )],
            )
        })?),
    };
    let gamma = num("gamma")?;
    let scope = forecast_scope(&pairs)?;
    let bootstrap_resamples = match single(&pairs, "bootstrap_resamples")? {
        Some(v) => parse_count(
            "bootstrap_resamples",
            v,
            MAX_BOOTSTRAP_RESAMPLES as u64,
            &format!("a whole number within 0..={MAX_BOOTSTRAP_RESAMPLES}"),
        )?,
        None => DEFAULT_BOOTSTRAP_RESAMPLES as u64,
    };
    let seed = match single(&pairs, "seed")? {
        Some(v) => parse_count("seed", v, u64::MAX, "an unsigned 64-bit integer")?,
        None => DEFAULT_BOOTSTRAP_SEED,
    };
    let answer = app_statistics::forecast(
        &state,
        ForecastRequest {
            mean_inclination_mrad: mean,
            dispersion,
            speeds_kmh,
            threshold_kn,
            welds,
            gamma,
            scope,
            // At most MAX_BOOTSTRAP_RESAMPLES (2000): fits any usize.
            bootstrap_resamples: usize::try_from(bootstrap_resamples)
                .unwrap_or(MAX_BOOTSTRAP_RESAMPLES),
            seed,
        },
    )
    .await?;
    Ok(Json(answer))
}
