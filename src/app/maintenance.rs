//! The maintenance list use case: the welds of a section worst first (or in any other
//! order the list offers), filtered, one page at a time.

use super::validate::{check_limit, check_range, clip, decode_cursor, encode_cursor};
use super::{AppError, AppState};
use crate::stats::{Level, LevelBasis, LevelCounts, LevelScheme};
use crate::store::sections;
use crate::store::welds::{self, WeldQuery, WeldRow, WeldSort};
use serde::{Deserialize, Serialize};

/// Query of the weld list (the API's query string).
#[derive(Debug, Clone, Default, Deserialize)]
// A misspelt filter or parameter must not be silently ignored.
#[serde(deny_unknown_fields)]
pub struct WeldListQuery {
    /// Speed of the results (km/h); default the line speed.
    pub speed_kmh: Option<f64>,
    /// Sort key, `-` prefix for descending; default `-max_abs_force_kn`.
    pub sort: Option<String>,
    /// Only welds with QI above this.
    pub qi_gt: Option<f64>,
    /// Only welds with max |F| above this (kN).
    pub force_gt_kn: Option<f64>,
    /// Only welds with (true) or without (false) contact loss.
    pub contact_loss: Option<bool>,
    /// Only welds whose latest measurement has (true) or has no (false) data-quality warnings.
    pub warnings: Option<bool>,
    /// Only welds at these levels (comma-separated: `ok`, `alert`, `intervention`,
    /// `immediate`), judged at the listed speed.
    pub level: Option<String>,
    /// Only welds not yet at this level whose trend reaches it within `within_days` of
    /// `as_of` (or earlier: the trend says they are there already).
    pub reaching_level: Option<String>,
    /// Horizon of `reaching_level` (days, 1–36525, default 365).
    pub within_days: Option<f64>,
    /// Start of the horizon (YYYY-MM-DD, default today, UTC).
    pub as_of: Option<String>,
    /// Page size (1–1000, default 100).
    pub limit: Option<i64>,
    /// Opaque cursor of the next page.
    pub cursor: Option<String>,
}

/// A page of the weld list.
#[derive(Debug, Serialize)]
pub struct WeldPage {
    /// The section.
    pub section_id: String,
    /// Speed of the results (km/h).
    pub speed_kmh: f64,
    /// The sort applied.
    pub sort: String,
    /// The levels the welds are judged by (the section's or the service's default).
    pub levels: LevelScheme,
    /// The welds of this page.
    pub items: Vec<WeldRow>,
    /// Cursor of the next page, if any.
    pub next_cursor: Option<String>,
    /// Welds of the section (every page, whatever the filters) whose listed measurement has
    /// stale results (`stale: true` rows: computed by an older model, being recomputed).
    pub stale_measurements: i64,
}

/// One page of the maintenance list of `section_id`: one row per weld (its latest
/// measurement, from the `welds` table) with its results at one speed, sorted and filtered
/// as `q` asks.
pub async fn list(
    state: &AppState,
    section_id: &str,
    q: WeldListQuery,
) -> Result<WeldPage, AppError> {
    let section = sections::get(&state.db, section_id).await?.ok_or_else(|| {
        AppError::not_found(format!("section '{}' does not exist", clip(section_id)))
    })?;
    let computed = state.config.speeds_for(section.line_speed_kmh);
    let speed_kmh = q.speed_kmh.unwrap_or(section.line_speed_kmh);
    if !computed.contains(&speed_kmh) {
        return Err(AppError::invalid_field(
            "speed_kmh",
            format!("{speed_kmh} km/h is not computed for this section; computed: {computed:?}"),
        ));
    }
    let levels = state.levels_of(&section);
    let basis_column = basis_column(&levels);
    let sort_text = q.sort.clone().unwrap_or_else(|| "-max_abs_force_kn".into());
    // Levels follow the basis quantity, so sorting by level is sorting by it.
    let sort = match sort_text.trim_start_matches(['-', '+']) {
        "level" => Some((basis_column, sort_text.starts_with('-'))),
        _ => WeldSort::parse(&sort_text),
    }
    .ok_or_else(|| {
        AppError::invalid_field(
            "sort",
            format!("'{}' is not one of level, max_abs_force_kn, qi, daf, weld_id, measured_at, position_km (prefix - for descending)", clip(&sort_text)),
        )
    })?;
    let mut ranges = Vec::new();
    if let Some(text) = &q.level {
        let mut wanted = text
            .split(',')
            .filter(|p| !p.trim().is_empty())
            .map(str::parse::<Level>)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| AppError::invalid_field("level", e.to_string()))?;
        if wanted.is_empty() {
            return Err(AppError::invalid_field("level", "names no level"));
        }
        wanted.sort();
        wanted.dedup();
        ranges = wanted.into_iter().map(|l| levels.bounds(l)).collect();
    }
    let reaching = q
        .reaching_level
        .as_deref()
        .map(|text| match text.parse::<Level>() {
            Ok(Level::Ok) | Err(_) => Err(AppError::invalid_field(
                "reaching_level",
                format!(
                    "'{}' is not one of alert, intervention, immediate",
                    clip(text)
                ),
            )),
            Ok(l) => Ok(l),
        })
        .transpose()?;
    let within_days = q.within_days.unwrap_or(365.0);
    check_range(within_days, 1.0, 36_525.0)
        .map_err(|e| AppError::invalid_field("within_days", e))?;
    let as_of_days = match q.as_of.as_deref() {
        Some(d) => super::welds::days_of_date(d).ok_or_else(|| {
            AppError::invalid_field("as_of", format!("'{}' is not a date YYYY-MM-DD", clip(d)))
        })?,
        None => super::welds::today_days(),
    };
    if (q.within_days.is_some() || q.as_of.is_some()) && reaching.is_none() {
        return Err(AppError::invalid_field(
            "reaching_level",
            "within_days and as_of apply to reaching_level, which is missing",
        ));
    }
    let crossings = match reaching {
        Some(level) => Some(
            super::welds::crossing_dates(
                state,
                section_id,
                &levels,
                level,
                as_of_days + within_days,
            )
            .await?,
        ),
        None => None,
    };
    for (name, v) in [("qi_gt", q.qi_gt), ("force_gt_kn", q.force_gt_kn)] {
        if let Some(v) = v {
            check_range(v, -1e9, 1e9).map_err(|e| AppError::invalid_field(name, e))?;
        }
    }
    let limit = check_limit(q.limit, 100, 1000)?;
    let offset = decode_cursor(q.cursor.as_deref())?;
    let query = WeldQuery {
        section_id: section_id.to_string(),
        speed_kmh,
        sort,
        qi_gt: q.qi_gt,
        force_gt_kn: q.force_gt_kn,
        contact_loss: q.contact_loss,
        warnings: q.warnings,
        ranges,
        range_column: basis_column,
        only_weld_ids: crossings.as_ref().map(|c| c.keys().cloned().collect()),
        limit: limit + 1,
        offset,
    };
    let mut items = welds::list(&state.db, &query).await?;
    let next_cursor = (items.len() as i64 > limit).then(|| encode_cursor(offset + limit));
    items.truncate(limit as usize);
    for row in &mut items {
        row.level = levels.level_of(row.qi, row.daf);
        row.reaching_level_date = crossings
            .as_ref()
            .and_then(|c| c.get(&row.weld_id).cloned());
    }
    let stale_measurements =
        crate::store::staleness::count_stale_welds(&state.db, section_id).await?;
    Ok(WeldPage {
        section_id: section_id.to_string(),
        speed_kmh,
        sort: sort_text,
        levels,
        items,
        next_cursor,
        stale_measurements,
    })
}

/// Welds of a section per intervention level at its line speed (welds not computed yet count
/// in none).
pub async fn level_counts(
    state: &AppState,
    section: &sections::Section,
) -> Result<LevelCounts, AppError> {
    let levels = state.levels_of(section);
    let ranges: Vec<_> = Level::ALL.iter().map(|l| levels.bounds(*l)).collect();
    let n = welds::count_in_ranges(
        &state.db,
        &section.section_id,
        basis_column(&levels),
        &ranges,
    )
    .await?;
    let mut counts = LevelCounts::default();
    for (level, n) in Level::ALL.iter().zip(n) {
        counts.set(*level, n);
    }
    Ok(counts)
}

/// The `welds` column the levels are judged on.
fn basis_column(levels: &LevelScheme) -> WeldSort {
    match levels.basis {
        LevelBasis::Qi => WeldSort::Qi,
        LevelBasis::Daf => WeldSort::Daf,
    }
}
