//! The weld use case: one weld with all its measurements over time and its trend — least-squares
//! rates of its inclination, force, QI and DAF at the line speed, and when the fitted line of the
//! level basis (QI by default) reaches each intervention level. The maintenance list's
//! `reaching_level` filter uses the same trend ([`crossing_dates`]).

use super::{clip, AppError, AppState};
use crate::stats::{Level, LevelBasis, LevelScheme, LinearTrend};
use crate::store::sections;
use crate::store::welds::{self, WeldPoint, WeldRow};
use serde::Serialize;
use std::collections::HashMap;
use time::format_description::well_known::Rfc3339;
use time::{Date, OffsetDateTime};

/// Projections further than this past the latest measurement are reported as never (null):
/// a rail is renewed long before.
const MAX_PROJECTION_DAYS: f64 = 100.0 * 365.25;

/// One measurement of the weld with its line-speed results and level.
#[derive(Debug, Clone, Serialize)]
pub struct WeldMeasurement {
    /// The measurement and its line-speed results.
    #[serde(flatten)]
    pub point: WeldPoint,
    /// Its intervention level by the section's levels; null until computed.
    pub level: Option<Level>,
}

/// When the fitted line of the level basis reaches each level (YYYY-MM-DD): null if the weld
/// is already at that level, if the line is flat or falling, or without a trend.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ProjectedLevelDates {
    /// Reaches `alert`.
    pub alert: Option<String>,
    /// Reaches `intervention`.
    pub intervention: Option<String>,
    /// Reaches `immediate`.
    pub immediate: Option<String>,
}

impl ProjectedLevelDates {
    /// The date of `level` (none for `ok`).
    pub fn get(&self, level: Level) -> Option<&str> {
        match level {
            Level::Ok => None,
            Level::Alert => self.alert.as_deref(),
            Level::Intervention => self.intervention.as_deref(),
            Level::Immediate => self.immediate.as_deref(),
        }
    }
}

/// A weld's trend over its measurements (line speed; each rate over the measurements that have
/// the quantity; null with fewer than two of them or less than 30 days between first and last).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trend {
    /// Measurements of the weld.
    pub measurements: usize,
    /// Days from its first to its latest measurement.
    pub span_days: f64,
    /// Rate of the max absolute 25 mm inclination (the QI's numerator), mrad per year.
    pub inclination_rate_mrad_per_year: Option<f64>,
    /// Rate of the max absolute force at the line speed (larger direction), kN per year.
    pub force_rate_kn_per_year: Option<f64>,
    /// Rate of the QI at the line speed, per year.
    pub qi_rate_per_year: Option<f64>,
    /// Rate of the DAF at the line speed, per year.
    pub daf_rate_per_year: Option<f64>,
    /// The quantity the projection follows (the levels' basis).
    pub basis: Option<LevelBasis>,
    /// When the fitted basis line reaches each level.
    pub projected_level_dates: ProjectedLevelDates,
}

/// A weld with its measurements over time and its trend.
#[derive(Debug, Clone, Serialize)]
pub struct WeldDetail {
    /// The section.
    pub section_id: String,
    /// The section's line speed (km/h), where levels and trends are judged.
    pub line_speed_kmh: f64,
    /// The levels the weld is judged by (the section's or the service's default).
    pub levels: LevelScheme,
    /// The weld as the maintenance list shows it (its latest measurement, line speed).
    #[serde(flatten)]
    pub latest: WeldRow,
    /// Every measurement, oldest first.
    pub measurements: Vec<WeldMeasurement>,
    /// Rates and projected level dates.
    pub trend: Trend,
}

/// Days since 1970-01-01 of an RFC 3339 time.
pub fn days_of(rfc3339: &str) -> Option<f64> {
    OffsetDateTime::parse(rfc3339, &Rfc3339)
        .ok()
        .map(|t| t.unix_timestamp() as f64 / 86_400.0)
}

/// Days since 1970-01-01 of a `YYYY-MM-DD` date (its midnight, UTC).
pub fn days_of_date(date: &str) -> Option<f64> {
    let mut parts = date.trim().splitn(3, '-');
    let mut next = || parts.next().filter(|p| !p.is_empty() && p.len() <= 4);
    let (y, m, d) = (next()?, next()?, next()?);
    let month = time::Month::try_from(m.parse::<u8>().ok()?).ok()?;
    Date::from_calendar_date(y.parse().ok()?, month, d.parse().ok()?)
        .ok()
        .map(|d| d.midnight().assume_utc().unix_timestamp() as f64 / 86_400.0)
}

/// The `YYYY-MM-DD` date (UTC) of a day count since 1970-01-01; `None` if not representable.
pub fn date_of(days: f64) -> Option<String> {
    let secs = (days * 86_400.0).floor();
    if !secs.is_finite() || secs.abs() > 1e12 {
        return None;
    }
    let d = OffsetDateTime::from_unix_timestamp(secs as i64)
        .ok()?
        .date();
    Some(format!(
        "{:04}-{:02}-{:02}",
        d.year(),
        u8::from(d.month()),
        d.day()
    ))
}

/// Today (UTC) in days since 1970-01-01, at midnight.
pub fn today_days() -> f64 {
    let d = OffsetDateTime::now_utc().date();
    d.midnight().assume_utc().unix_timestamp() as f64 / 86_400.0
}

/// The trend of one weld's measurements (oldest first; the last is its latest, whose value
/// decides "already at the level").
pub fn trend_of(points: &[WeldPoint], levels: &LevelScheme) -> Trend {
    let t: Vec<Option<f64>> = points.iter().map(|p| days_of(&p.measured_at)).collect();
    let fit = |value: &dyn Fn(&WeldPoint) -> Option<f64>| {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .zip(&t)
            .filter_map(|(p, t)| Some(((*t)?, value(p)?)))
            .collect();
        LinearTrend::fit(&pts)
    };
    let incl = fit(&|p| Some(p.max_abs_inclination_25mm_mrad));
    let force = fit(&|p| p.max_abs_force_kn);
    let qi = fit(&|p| p.qi);
    let daf = fit(&|p| p.daf);
    let span_days = match (t.iter().flatten().next(), t.iter().flatten().last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    let basis_fit = match levels.basis {
        LevelBasis::Qi => qi,
        LevelBasis::Daf => daf,
    };
    let mut projected = ProjectedLevelDates::default();
    let current = points.last().and_then(|p| levels.value_of(p.qi, p.daf));
    let last_day = t.last().copied().flatten();
    if let (Some(fit), Some(current), Some(last_day)) = (basis_fit, current, last_day) {
        let date = |level: Level| {
            let threshold = levels.threshold(level)?;
            let day = fit.crossing_day(threshold, current)?;
            (day - last_day <= MAX_PROJECTION_DAYS)
                .then(|| date_of(day))
                .flatten()
        };
        projected = ProjectedLevelDates {
            alert: date(Level::Alert),
            intervention: date(Level::Intervention),
            immediate: date(Level::Immediate),
        };
    }
    Trend {
        measurements: points.len(),
        span_days,
        inclination_rate_mrad_per_year: incl.map(|f| f.rate_per_year()),
        force_rate_kn_per_year: force.map(|f| f.rate_per_year()),
        qi_rate_per_year: qi.map(|f| f.rate_per_year()),
        daf_rate_per_year: daf.map(|f| f.rate_per_year()),
        basis: basis_fit.map(|_| levels.basis),
        projected_level_dates: projected,
    }
}

/// One weld of a section with every measurement and its trend.
pub async fn detail(
    state: &AppState,
    section_id: &str,
    weld_id: &str,
) -> Result<WeldDetail, AppError> {
    let section = sections::get(&state.db, section_id).await?.ok_or_else(|| {
        AppError::not_found(format!("section '{}' does not exist", clip(section_id)))
    })?;
    let mut latest = welds::get(&state.db, section_id, weld_id)
        .await?
        .ok_or_else(|| {
            AppError::not_found(format!(
                "weld '{}' has no measurement in section '{}'",
                clip(weld_id),
                clip(section_id)
            ))
        })?;
    let levels = state.levels_of(&section);
    latest.level = levels.level_of(latest.qi, latest.daf);
    let points = welds::points(&state.db, section_id, Some(weld_id)).await?;
    let trend = trend_of(&points, &levels);
    let measurements = points
        .into_iter()
        .map(|p| WeldMeasurement {
            level: levels.level_of(p.qi, p.daf),
            point: p,
        })
        .collect();
    Ok(WeldDetail {
        section_id: section.section_id,
        line_speed_kmh: section.line_speed_kmh,
        levels,
        latest,
        measurements,
        trend,
    })
}

/// The welds of a section not yet at `level` whose trend reaches it by `until_days` (days since
/// 1970), each with that date — dates before today included: the trend says they are there
/// already, which calls for a measurement, not for waiting.
pub async fn crossing_dates(
    state: &AppState,
    section_id: &str,
    levels: &LevelScheme,
    level: Level,
    until_days: f64,
) -> Result<HashMap<String, String>, AppError> {
    let points = welds::points(&state.db, section_id, None).await?;
    let mut out = HashMap::new();
    for weld in points.chunk_by(|a, b| a.weld_id == b.weld_id) {
        let trend = trend_of(weld, levels);
        if let Some(date) = trend.projected_level_dates.get(level) {
            if days_of_date(date).is_some_and(|d| d <= until_days) {
                out.insert(weld[0].weld_id.clone(), date.to_string());
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(at: &str, incl: f64, force: Option<f64>, qi: Option<f64>) -> WeldPoint {
        WeldPoint {
            weld_id: "w".into(),
            measurement_id: at.into(),
            measured_at: at.into(),
            max_abs_inclination_mrad: incl,
            max_abs_inclination_25mm_mrad: incl,
            max_abs_force_kn: force,
            daf: force.map(|f| 1.0 + f / 100.0),
            qi,
            contact_loss: Some(false),
            warnings_count: Some(0),
            computed_at: None,
        }
    }

    #[test]
    fn dates_round_trip() {
        let d = days_of_date("2025-03-01").unwrap();
        assert_eq!(date_of(d).unwrap(), "2025-03-01");
        assert_eq!(days_of("2025-03-01T00:00:00Z"), Some(d));
        assert_eq!(date_of(d + 365.0).unwrap(), "2026-03-01");
        assert!(days_of_date("2025-13-01").is_none());
        assert!(date_of(f64::INFINITY).is_none());
    }

    #[test]
    fn the_trend_of_two_measurements_a_year_apart() {
        // 2024-03-01 → 2025-03-01 is 365 days. QI 0.9 → 0.95: +0.05 per 365 days; the fitted
        // line reaches 1.0 another 365 days later (2026-03-01) and 1.5 after 11·365 days.
        let levels = LevelScheme::default();
        let pts = [
            point("2024-03-01T00:00:00Z", 2.0, Some(100.0), Some(0.9)),
            point("2025-03-01T00:00:00Z", 2.5, Some(130.0), Some(0.95)),
        ];
        let t = trend_of(&pts, &levels);
        let per_year = 365.25 / 365.0;
        assert!((t.inclination_rate_mrad_per_year.unwrap() - 0.5 * per_year).abs() < 1e-9);
        assert!((t.force_rate_kn_per_year.unwrap() - 30.0 * per_year).abs() < 1e-9);
        assert!((t.qi_rate_per_year.unwrap() - 0.05 * per_year).abs() < 1e-9);
        assert_eq!(t.span_days, 365.0);
        let d = &t.projected_level_dates;
        assert_eq!(d.alert, None, "already at alert");
        assert_eq!(d.intervention.as_deref(), Some("2026-03-01"));
        // 0.95 + 0.05·n = 1.5 at n = 11 years of 365 days: 4015 days after 2025-03-01.
        let want = date_of(days_of_date("2025-03-01").unwrap() + 4015.0).unwrap();
        assert_eq!(d.immediate.as_deref(), Some(want.as_str()));
        assert_eq!(t.basis, Some(LevelBasis::Qi));
    }

    #[test]
    fn no_trend_without_two_measurements_30_days_apart_or_when_improving() {
        let levels = LevelScheme::default();
        let one = [point("2024-03-01T00:00:00Z", 2.0, Some(100.0), Some(0.5))];
        let t = trend_of(&one, &levels);
        assert_eq!(t.inclination_rate_mrad_per_year, None);
        assert_eq!(t.projected_level_dates, ProjectedLevelDates::default());
        let close = [
            point("2024-03-01T00:00:00Z", 2.0, Some(100.0), Some(0.5)),
            point("2024-03-20T00:00:00Z", 2.5, Some(120.0), Some(0.6)),
        ];
        assert_eq!(trend_of(&close, &levels).qi_rate_per_year, None);
        // Ground in between: falling, never reaches a level.
        let ground = [
            point("2024-03-01T00:00:00Z", 3.0, Some(150.0), Some(0.9)),
            point("2025-03-01T00:00:00Z", 1.0, Some(60.0), Some(0.3)),
        ];
        let t = trend_of(&ground, &levels);
        assert!(t.qi_rate_per_year.unwrap() < 0.0);
        assert_eq!(t.projected_level_dates, ProjectedLevelDates::default());
        // Not computed yet: geometry rate only.
        let queued = [
            point("2024-03-01T00:00:00Z", 2.0, None, None),
            point("2025-03-01T00:00:00Z", 2.5, None, None),
        ];
        let t = trend_of(&queued, &levels);
        assert!(t.inclination_rate_mrad_per_year.is_some());
        assert_eq!((t.force_rate_kn_per_year, t.basis), (None, None));
    }

    #[test]
    fn the_daf_basis_projects_the_daf() {
        let levels = LevelScheme::defaults(LevelBasis::Daf);
        // DAF 1.8 → 1.9 in 365 days: 2.0 another 365 days on.
        let pts = [
            point("2024-03-01T00:00:00Z", 2.0, Some(80.0), Some(0.1)),
            point("2025-03-01T00:00:00Z", 2.5, Some(90.0), Some(0.1)),
        ];
        let t = trend_of(&pts, &levels);
        assert_eq!(
            t.projected_level_dates.intervention.as_deref(),
            Some("2026-03-01")
        );
        assert_eq!(t.basis, Some(LevelBasis::Daf));
    }
}
