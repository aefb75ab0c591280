//! The maintenance list: one row per weld of a section (its latest measurement), with the
//! results at one speed, filtered, sorted worst first and paginated.

use super::db::{on, push_in, Ex};
use super::StoreError;
use crate::model::ContactModel;
use crate::stats::Level;
use serde::Serialize;
use sqlx::QueryBuilder;
use std::collections::BTreeSet;

/// Sortable columns of the weld list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeldSort {
    /// Largest absolute force at the chosen speed (either direction).
    MaxAbsForce,
    /// Quality index at the chosen speed.
    Qi,
    /// Weld id.
    WeldId,
    /// Date of the latest measurement.
    MeasuredAt,
    /// Line position.
    PositionKm,
    /// Dynamic amplification factor at the chosen speed.
    Daf,
}

impl WeldSort {
    /// Parses a sort key such as `-max_abs_force_kn`; the bool is "descending".
    pub fn parse(s: &str) -> Option<(WeldSort, bool)> {
        let (desc, name) = match s.strip_prefix('-') {
            Some(n) => (true, n),
            None => (false, s.strip_prefix('+').unwrap_or(s)),
        };
        let key = match name {
            "max_abs_force_kn" => WeldSort::MaxAbsForce,
            "qi" => WeldSort::Qi,
            "weld_id" => WeldSort::WeldId,
            "measured_at" => WeldSort::MeasuredAt,
            "position_km" => WeldSort::PositionKm,
            "daf" => WeldSort::Daf,
            _ => return None,
        };
        Some((key, desc))
    }

    fn column(self) -> &'static str {
        match self {
            WeldSort::MaxAbsForce => "max_abs_force_kn",
            WeldSort::Qi => "qi",
            WeldSort::WeldId => "weld_id",
            WeldSort::MeasuredAt => "measured_at",
            WeldSort::PositionKm => "position_km",
            WeldSort::Daf => "daf",
        }
    }
}

/// Query of the weld list.
#[derive(Debug, Clone)]
pub struct WeldQuery {
    /// Section.
    pub section_id: String,
    /// Speed whose results are listed (km/h).
    pub speed_kmh: f64,
    /// Sort key and descending flag.
    pub sort: (WeldSort, bool),
    /// Only welds with QI above this.
    pub qi_gt: Option<f64>,
    /// Only welds with max |F| above this (kN).
    pub force_gt_kn: Option<f64>,
    /// Only welds with (or without) contact loss.
    pub contact_loss: Option<bool>,
    /// Only welds whose latest measurement has (true) or has no (false) data-quality warnings
    /// (welds not checked yet match neither).
    pub warnings: Option<bool>,
    /// Only welds whose `range_column` value lies in one of these `[lower, upper)` ranges
    /// (a bound of `None` is open; NULL values match none): the levels asked for.
    pub ranges: Vec<(Option<f64>, Option<f64>)>,
    /// The column `ranges` apply to (`qi` or `daf`).
    pub range_column: WeldSort,
    /// Only these welds (the ones whose trend reaches a level); `None` = every weld.
    pub only_weld_ids: Option<Vec<String>>,
    /// Page size.
    pub limit: i64,
    /// Rows to skip.
    pub offset: i64,
}

/// One row of the maintenance list.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct WeldRow {
    /// The weld.
    pub weld_id: String,
    /// Its latest measurement.
    pub measurement_id: String,
    /// When that was measured.
    pub measured_at: String,
    /// Line position (km).
    pub position_km: Option<f64>,
    /// `left` or `right`.
    pub rail_side: Option<String>,
    /// How many measurements of this weld are stored.
    pub measurement_count: i64,
    /// Geometry metric of the latest measurement (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
    /// Largest absolute force at the speed, either direction (kN); null until computed.
    pub max_abs_force_kn: Option<f64>,
    /// Largest dynamic amplification at the speed; null until computed.
    pub daf: Option<f64>,
    /// QI at the speed; null until computed.
    pub qi: Option<f64>,
    /// Contact loss at the speed in either direction; null until computed.
    pub contact_loss: Option<bool>,
    /// The contact law that produced `max_abs_force_kn` (the result of the direction with the
    /// larger force): `linear` or `hertz`; null until computed.
    pub contact_model: Option<ContactModel>,
    /// The longer time without contact of the two directions at the speed (ms); null until
    /// computed.
    pub contact_loss_ms: Option<f64>,
    /// When the results were computed; null while queued.
    pub computed_at: Option<String>,
    /// Data-quality warnings of the latest measurement; null while not checked (migration 0006).
    pub warnings_count: Option<i64>,
    /// The results were computed by another model than the section's current one and are
    /// being recomputed (migration 0005). Absent from a query = false.
    #[sqlx(default)]
    pub stale: bool,
    /// The weld's intervention level at the line speed (set by the application from `qi` or
    /// `daf` and the section's levels); null until computed.
    #[sqlx(skip)]
    pub level: Option<Level>,
    /// With `reaching_level`: the date (YYYY-MM-DD) its trend reaches that level.
    #[sqlx(skip)]
    pub reaching_level_date: Option<String>,
}

/// The contact law of the largest `max_abs_force_kn` among the results `r` of one group (the
/// law that made the listed force): `hertz` when a Hertz result reaches the maximum (ties go to
/// Hertz), `linear` when there are results and none does, NULL without results. Aggregates
/// only, no lookup per row. A macro so that `concat!` can put it into the statements below.
macro_rules! argmax_contact_model {
    () => {
        "CASE WHEN MAX(CASE WHEN r.contact_model = 'hertz' THEN r.max_abs_force_kn END) \
         >= MAX(r.max_abs_force_kn) THEN 'hertz' \
         WHEN COUNT(r.max_abs_force_kn) > 0 THEN 'linear' END"
    };
}

/// The derivation of `welds` rows (migration 0004) for the keys `k(section_id, weld_id)`
/// given by the `WITH` prefix the caller puts in front: the current measurement of each weld
/// (largest `measured_at`, ties by largest `measurement_id`), its count, and its results at
/// the section's line speed, its model fingerprint and whether its results are stale
/// (migration 0005: the rule of `store::staleness`). The one definition of "latest measurement
/// per weld"; every write to measurements, results or a section's line speed runs it in that
/// write's transaction (a change of the section's fingerprint alone updates `stale` in
/// `store::staleness::set_section_fingerprint`).
///
/// `$warnings` is the warning count of `m` in the backend's JSON dialect. Grouped by both
/// primary keys of the non-aggregated columns (PostgreSQL's functional dependency; SQLite's
/// plan is the same as by `m.measurement_id` alone).
macro_rules! refresh {
    ($warnings:expr) => {
        concat!(
            "
    INSERT INTO welds (section_id, weld_id, measurement_id, measured_at, position_km, rail_side,
                       measurement_count, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad,
                       computed_at, line_speed_kmh, max_abs_force_kn, daf, qi, contact_loss,
                       warnings_count, model_fingerprint, stale, contact_model, contact_loss_ms)
    SELECT m.section_id, m.weld_id, m.measurement_id, m.measured_at, m.position_km, m.rail_side,
           (SELECT COUNT(*) FROM measurements c
             WHERE c.section_id = m.section_id AND c.weld_id = m.weld_id),
           m.max_abs_inclination_mrad, m.max_abs_inclination_25mm_mrad, m.computed_at,
           s.line_speed_kmh, MAX(r.max_abs_force_kn), MAX(r.daf), MAX(r.qi), MAX(r.contact_loss),
           ",
            $warnings,
            ", m.model_fingerprint,
           CASE WHEN m.computed_at IS NOT NULL AND s.model_fingerprint IS NOT NULL
             AND m.model_fingerprint IS DISTINCT FROM s.model_fingerprint THEN 1 ELSE 0 END,
           ",
            argmax_contact_model!(),
            ", MAX(r.contact_loss_ms)
    FROM k
    JOIN measurements m ON m.measurement_id = (
        SELECT x.measurement_id FROM measurements x
         WHERE x.section_id = k.section_id AND x.weld_id = k.weld_id
         ORDER BY x.measured_at DESC, x.measurement_id DESC LIMIT 1)
    JOIN sections s ON s.section_id = m.section_id
    LEFT JOIN results r ON r.measurement_id = m.measurement_id AND r.speed_kmh = s.line_speed_kmh
    WHERE true
    GROUP BY m.measurement_id, s.section_id
    ON CONFLICT (section_id, weld_id) DO UPDATE SET
        measurement_id = excluded.measurement_id, measured_at = excluded.measured_at,
        position_km = excluded.position_km, rail_side = excluded.rail_side,
        measurement_count = excluded.measurement_count,
        max_abs_inclination_mrad = excluded.max_abs_inclination_mrad,
        max_abs_inclination_25mm_mrad = excluded.max_abs_inclination_25mm_mrad,
        computed_at = excluded.computed_at, line_speed_kmh = excluded.line_speed_kmh,
        max_abs_force_kn = excluded.max_abs_force_kn, daf = excluded.daf, qi = excluded.qi,
        contact_loss = excluded.contact_loss, warnings_count = excluded.warnings_count,
        model_fingerprint = excluded.model_fingerprint, stale = excluded.stale,
        contact_model = excluded.contact_model, contact_loss_ms = excluded.contact_loss_ms"
        )
    };
}

/// [`refresh!`] on SQLite.
const REFRESH_SQLITE: &str = refresh!("json_array_length(m.warnings)");
/// [`refresh!`] on PostgreSQL (`warnings` is TEXT there too: cast to `json` to measure it).
const REFRESH_PG: &str = refresh!("json_array_length(m.warnings::json)");

/// The refresh statement of the backend.
fn refresh_sql(pg: bool) -> &'static str {
    if pg {
        REFRESH_PG
    } else {
        REFRESH_SQLITE
    }
}

/// Welds per refresh statement (2 bound values each).
const KEY_CHUNK: usize = 400;
/// Measurements per refresh statement (1 bound value each).
const ID_CHUNK: usize = 500;

/// First key of the advisory locks that serialise the refresh of a section's welds.
const REFRESH_LOCK: i32 = 0x5745_4c44; // "WELD"

/// PostgreSQL: takes the transaction-scoped advisory lock of each section, in id order (so
/// two transactions cannot deadlock on them). Under READ COMMITTED every statement sees
/// what committed before it began, so a refresh that follows the lock sees every upload and
/// results write of those sections that committed before it, and a concurrent transaction
/// of another instance can no longer leave a weld's summary at an older measurement (on
/// SQLite, writers are serialised already). Nothing on SQLite.
pub(crate) async fn lock_sections<'s>(
    ex: impl Into<Ex<'_>>,
    sections: impl IntoIterator<Item = &'s str>,
) -> Result<(), StoreError> {
    let sections: BTreeSet<&str> = sections.into_iter().collect();
    on!(ex, c => {
        if PG {
            for s in sections {
                sqlx::query("SELECT pg_advisory_xact_lock($1, hashtext($2))")
                    .bind(REFRESH_LOCK)
                    .bind(s)
                    .execute(&mut *c)
                    .await?;
            }
        }
    });
    Ok(())
}

/// Rewrites the `welds` rows of the given (section_id, weld_id) keys (after an upload).
pub async fn refresh_keys(ex: impl Into<Ex<'_>>, keys: &[(&str, &str)]) -> Result<(), StoreError> {
    let keys: BTreeSet<(&str, &str)> = keys.iter().copied().collect();
    let keys: Vec<(&str, &str)> = keys.into_iter().collect();
    on!(ex, c => {
        lock_sections(&mut *c, keys.iter().map(|(s, _)| *s)).await?;
        for chunk in keys.chunks(KEY_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new("WITH k(section_id, weld_id) AS (");
            qb.push_values(chunk, |mut b, (s, w)| {
                b.push_bind(*s).push_bind(*w);
            });
            qb.push(")");
            qb.push(refresh_sql(PG));
            qb.build().execute(&mut *c).await?;
        }
    });
    Ok(())
}

/// Rewrites the `welds` rows of the welds of the given measurements (after their results
/// were written).
pub async fn refresh_measurements(
    ex: impl Into<Ex<'_>>,
    measurement_ids: &[&str],
) -> Result<(), StoreError> {
    on!(ex, c => {
        if PG {
            let mut sections: Vec<String> = Vec::new();
            for chunk in measurement_ids.chunks(ID_CHUNK) {
                let mut qb = QueryBuilder::<Backend>::new(
                    "SELECT DISTINCT section_id FROM measurements WHERE ",
                );
                push_in(&mut qb, "measurement_id", chunk.iter().copied());
                let rows: Vec<(String,)> = qb.build_query_as().fetch_all(&mut *c).await?;
                sections.extend(rows.into_iter().map(|(s,)| s));
            }
            lock_sections(&mut *c, sections.iter().map(String::as_str)).await?;
        }
        for chunk in measurement_ids.chunks(ID_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "WITH k(section_id, weld_id) AS (SELECT DISTINCT section_id, weld_id \
                 FROM measurements WHERE ",
            );
            push_in(&mut qb, "measurement_id", chunk.iter().copied());
            qb.push(")");
            qb.push(refresh_sql(PG));
            qb.build().execute(&mut *c).await?;
        }
    });
    Ok(())
}

/// Rewrites the `welds` rows of a section whose summary is not at its current line speed
/// (after the line speed changed; the re-computation then writes the new results).
pub async fn refresh_line_speed(ex: impl Into<Ex<'_>>, section_id: &str) -> Result<(), StoreError> {
    on!(ex, c => {
        lock_sections(&mut *c, [section_id]).await?;
        let sql = format!(
            "WITH k(section_id, weld_id) AS (SELECT w.section_id, w.weld_id FROM welds w \
             JOIN sections s ON s.section_id = w.section_id \
             WHERE w.section_id = $1 AND w.line_speed_kmh IS DISTINCT FROM s.line_speed_kmh) {}",
            refresh_sql(PG)
        );
        sqlx::query(&sql)
            .bind(section_id)
            .execute(&mut *c)
            .await?;
    });
    Ok(())
}

/// The columns of a [`WeldRow`] in `welds` (or in the per-speed derived table `t` of
/// [`list`], which has the same names). The 0/1 flags are compared to become booleans
/// (`bool` on PostgreSQL, 0/1 on SQLite; NULL stays NULL).
const ROW_COLUMNS: &str = "weld_id, measurement_id, measured_at, position_km, rail_side, \
     measurement_count, max_abs_inclination_25mm_mrad, max_abs_force_kn, daf, qi, \
     contact_loss <> 0 AS contact_loss, contact_model, contact_loss_ms, computed_at, \
     warnings_count, stale <> 0 AS stale";

/// One page of the weld list. At the section's line speed it reads `welds` alone, in the
/// order of one of its indexes (the first page reads about a page of rows, whatever the
/// section's size); at another speed it joins the results at that speed.
pub async fn list(ex: impl Into<Ex<'_>>, q: &WeldQuery) -> Result<Vec<WeldRow>, StoreError> {
    // One bound JSON array for `only_weld_ids`, however many welds.
    let only_ids = q
        .only_weld_ids
        .as_ref()
        .map(serde_json::to_string)
        .transpose()
        .map_err(|e| StoreError::Corrupt(e.to_string()))?;
    let (key, desc) = q.sort;
    let order = order_by(key, desc);
    let rows = on!(ex, c => {
        let line_speed: Option<(f64,)> =
            sqlx::query_as("SELECT line_speed_kmh FROM sections WHERE section_id = $1")
                .bind(&q.section_id)
                .fetch_optional(&mut *c)
                .await?;
        let mut qb = QueryBuilder::<Backend>::new("SELECT ");
        qb.push(ROW_COLUMNS);
        if line_speed.is_some_and(|(v,)| v == q.speed_kmh) {
            qb.push(" FROM welds WHERE section_id = ");
            qb.push_bind(q.section_id.as_str());
        } else {
            qb.push(concat!(
                " FROM (SELECT w.weld_id, w.measurement_id, w.measured_at, w.position_km, \
                 w.rail_side, w.measurement_count, w.max_abs_inclination_25mm_mrad, \
                 MAX(r.max_abs_force_kn) AS max_abs_force_kn, MAX(r.daf) AS daf, \
                 MAX(r.qi) AS qi, MAX(r.contact_loss) AS contact_loss, ",
                argmax_contact_model!(),
                " AS contact_model, MAX(r.contact_loss_ms) AS contact_loss_ms, \
                 w.computed_at, w.warnings_count, w.stale \
                 FROM welds w LEFT JOIN results r \
                 ON r.measurement_id = w.measurement_id AND r.speed_kmh = ",
            ));
            qb.push_bind(q.speed_kmh);
            qb.push(" WHERE w.section_id = ");
            qb.push_bind(q.section_id.as_str());
            qb.push(" GROUP BY w.section_id, w.weld_id) AS t WHERE true");
        }
        // A filter on another column than the sort's is checked row by row (SQLite: `+col`,
        // no index range on it), so that SQLite reads the rows in the order of the sort's
        // index and stops after a page; on the sort's own column it bounds that index's
        // range. `contact_loss` leads an index with each worst-first sort. PostgreSQL plans
        // by its statistics and has no such hint.
        let plus = if PG { "" } else { "+" };
        let loss_index = desc && matches!(key, WeldSort::MaxAbsForce | WeldSort::Qi);
        let term = |col: &str| {
            if col == key.column() || (col == "contact_loss" && loss_index) {
                format!(" AND {col}")
            } else {
                format!(" AND {plus}{col}")
            }
        };
        if let Some(v) = q.qi_gt {
            qb.push(term("qi")).push(" > ").push_bind(v);
        }
        if let Some(v) = q.force_gt_kn {
            qb.push(term("max_abs_force_kn")).push(" > ").push_bind(v);
        }
        if let Some(v) = q.contact_loss {
            // The column is a 0/1 integer (BIGINT on PostgreSQL): bind the integer.
            qb.push(term("contact_loss")).push(" = ").push_bind(i64::from(v));
        }
        // Written as the partial indexes `welds_warned_*` (migration 0006) are, literal and
        // without `+`, so that `warnings=true` reads one of them; `false` is most rows,
        // checked row by row along the sort's index.
        match q.warnings {
            Some(true) => {
                qb.push(" AND warnings_count > 0");
            }
            Some(false) => {
                qb.push(format!(" AND {plus}warnings_count = 0"));
            }
            None => {}
        }
        if !q.ranges.is_empty() {
            let col = term(q.range_column.column());
            let col = col.trim_start_matches(" AND ");
            qb.push(" AND (false");
            for (lo, hi) in &q.ranges {
                qb.push(" OR (").push(col).push(" IS NOT NULL");
                if let Some(lo) = lo {
                    qb.push(" AND ").push(col).push(" >= ").push_bind(*lo);
                }
                if let Some(hi) = hi {
                    qb.push(" AND ").push(col).push(" < ").push_bind(*hi);
                }
                qb.push(")");
            }
            qb.push(")");
        }
        if let Some(ids) = &only_ids {
            qb.push(if PG {
                " AND weld_id IN (SELECT value FROM jsonb_array_elements_text(CAST("
            } else {
                " AND +weld_id IN (SELECT value FROM json_each("
            })
            .push_bind(ids.as_str())
            .push(if PG { " AS jsonb)))" } else { "))" });
        }
        qb.push(" ORDER BY ").push(&order);
        qb.push(" LIMIT ").push_bind(q.limit);
        qb.push(" OFFSET ").push_bind(q.offset);
        qb.build_query_as().fetch_all(&mut *c).await?
    });
    Ok(rows)
}

/// One measurement of a weld with its results at the section's line speed (the larger of both
/// directions): a point of the weld's trend.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct WeldPoint {
    /// The weld.
    pub weld_id: String,
    /// The measurement.
    pub measurement_id: String,
    /// When it was measured (UTC RFC 3339).
    pub measured_at: String,
    /// Max absolute inclination, sample basis (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination, 25 mm basis (mrad): what the QI is made of.
    pub max_abs_inclination_25mm_mrad: f64,
    /// Largest absolute force at the line speed (kN); null until computed.
    pub max_abs_force_kn: Option<f64>,
    /// Largest DAF at the line speed; null until computed.
    pub daf: Option<f64>,
    /// QI at the line speed; null until computed.
    pub qi: Option<f64>,
    /// Contact loss at the line speed in either direction; null until computed.
    pub contact_loss: Option<bool>,
    /// Data-quality warnings; null while not checked.
    pub warnings_count: Option<i64>,
    /// When its results were computed; null while queued.
    pub computed_at: Option<String>,
}

/// The measurements (oldest first, per weld in weld-id order) of the welds of `section_id`
/// measured more than once — or of the one weld `weld_id` — each with its results at the
/// section's line speed.
pub async fn points(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    weld_id: Option<&str>,
) -> Result<Vec<WeldPoint>, StoreError> {
    // Welds first (CROSS JOIN fixes the order on SQLite): the re-measured ones through the
    // partial index `welds_remeasured` (migration 0008, whose literal condition this repeats),
    // then their measurements and line-speed results; not every measurement of the section.
    // Grouped by the measurement's primary key: its columns are functionally dependent on it
    // (PostgreSQL), the rest are aggregates.
    let rows = on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new(
            "SELECT m.weld_id, m.measurement_id, m.measured_at, m.max_abs_inclination_mrad, \
             m.max_abs_inclination_25mm_mrad, MAX(r.max_abs_force_kn) AS max_abs_force_kn, \
             MAX(r.daf) AS daf, MAX(r.qi) AS qi, MAX(r.contact_loss) <> 0 AS contact_loss, ",
        );
        qb.push(if PG {
            // int4 on PostgreSQL: BIGINT like the column it is a copy of.
            "CAST(json_array_length(m.warnings::json) AS BIGINT)"
        } else {
            "json_array_length(m.warnings)"
        });
        qb.push(
            " AS warnings_count, m.computed_at \
             FROM sections s CROSS JOIN welds w CROSS JOIN measurements m \
             LEFT JOIN results r ON r.measurement_id = m.measurement_id \
             AND r.speed_kmh = s.line_speed_kmh \
             WHERE m.section_id = w.section_id AND m.weld_id = w.weld_id AND s.section_id = ",
        );
        qb.push_bind(section_id)
            .push(" AND w.section_id = ")
            .push_bind(section_id);
        match weld_id {
            Some(w) => {
                qb.push(" AND w.weld_id = ").push_bind(w);
            }
            None => {
                qb.push(" AND w.measurement_count >= 2");
            }
        }
        qb.push(" GROUP BY m.measurement_id ORDER BY m.weld_id, m.measured_at, m.measurement_id");
        qb.build_query_as().fetch_all(&mut *c).await?
    });
    Ok(rows)
}

/// Welds of `section_id` whose `column` value (at the line speed) lies in each of the
/// `[lower, upper)` ranges (the levels' bounds), in order; NULL values count in none.
pub async fn count_in_ranges(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    column: WeldSort,
    ranges: &[(Option<f64>, Option<f64>)],
) -> Result<Vec<i64>, StoreError> {
    if ranges.is_empty() {
        return Ok(Vec::new());
    }
    let col = column.column();
    let counts = on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new("SELECT ");
        for (i, (lo, hi)) in ranges.iter().enumerate() {
            if i > 0 {
                qb.push(", ");
            }
            qb.push("COUNT(*) FILTER (WHERE ")
                .push(col)
                .push(" IS NOT NULL");
            if let Some(lo) = lo {
                qb.push(" AND ").push(col).push(" >= ").push_bind(*lo);
            }
            if let Some(hi) = hi {
                qb.push(" AND ").push(col).push(" < ").push_bind(*hi);
            }
            qb.push(")");
        }
        qb.push(" FROM welds WHERE section_id = ")
            .push_bind(section_id);
        let row = qb.build().fetch_one(&mut *c).await?;
        (0..ranges.len())
            .map(|i| sqlx::Row::try_get::<i64, _>(&row, i))
            .collect::<Result<Vec<i64>, sqlx::Error>>()?
    });
    Ok(counts)
}

/// One weld's row of the list (its latest measurement at the line speed), if it exists.
pub async fn get(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    weld_id: &str,
) -> Result<Option<WeldRow>, StoreError> {
    let row = on!(ex, c => sqlx::query_as(&format!(
        "SELECT {ROW_COLUMNS} FROM welds WHERE section_id = $1 AND weld_id = $2"
    ))
    .bind(section_id)
    .bind(weld_id)
    .fetch_optional(&mut *c)
    .await?);
    Ok(row)
}

/// `ORDER BY` of a sort, NULLs last, ties by ascending weld id, written as the `welds`
/// indexes are (migration 0004) so that SQLite reads the first page in index order. The null
/// order is explicit, the same on both backends: `DESC NULLS LAST` is SQLite's own order for
/// DESC (same plan) and that of the PostgreSQL indexes; ascending sorts put NULLs last by
/// `col IS NULL` first (false before true on both).
fn order_by(key: WeldSort, desc: bool) -> String {
    let col = key.column();
    match (key, desc) {
        (WeldSort::WeldId, true) => "weld_id DESC".into(),
        (WeldSort::WeldId, false) => "weld_id ASC".into(),
        (_, true) => format!("{col} DESC NULLS LAST, weld_id ASC"),
        (WeldSort::MeasuredAt, false) => "measured_at ASC, weld_id ASC".into(),
        (_, false) => format!("{col} IS NULL, {col} ASC, weld_id ASC"),
    }
}

/// One weld's max absolute inclinations on the two bases (its latest measurement), mrad.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct BasisPoint {
    /// The weld.
    pub weld_id: String,
    /// On the sample basis (5 mm for the usual records).
    pub max_abs_inclination_mrad: f64,
    /// On the 25 mm basis (the QI's numerator).
    pub max_abs_inclination_25mm_mrad: f64,
}

/// The two inclinations of the welds of a section (Fig. 12), bounded for a chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BasisPoints {
    /// Welds of the section.
    pub welds: i64,
    /// Welds whose 25 mm inclination exceeds the sample-basis one by more than the tolerance.
    pub above: i64,
    /// Every `stride`-th weld in weld-id order, then up to the bound of the welds above.
    pub points: Vec<BasisPoint>,
    /// The sampling step of `points` (1 = every weld).
    pub stride: i64,
}

/// The inclinations of at most about `max_points` welds of `section_id` (a deterministic
/// sample: every k-th weld in weld-id order) plus up to `max_above` of the welds whose 25 mm
/// value exceeds the sample-basis one by more than `tol_mrad` (drawn whatever the sample,
/// being data errors), with the counts over all welds.
pub async fn basis_points(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    max_points: i64,
    max_above: i64,
    tol_mrad: f64,
) -> Result<BasisPoints, StoreError> {
    let out = on!(ex, c => {
        let (welds, above): (i64, i64) = sqlx::query_as(
            "SELECT COUNT(*), COUNT(*) FILTER (WHERE max_abs_inclination_25mm_mrad > \
             max_abs_inclination_mrad + $1) FROM welds WHERE section_id = $2",
        )
        .bind(tol_mrad)
        .bind(section_id)
        .fetch_one(&mut *c)
        .await?;
        let stride = if welds <= max_points.max(1) {
            1
        } else {
            (welds + max_points - 1) / max_points.max(1)
        };
        // Every stride-th weld id in primary-key order, each found from the one before by a
        // seek and a skip along the index (a window's ROW_NUMBER over the section costs 4× as
        // much: 80 against 19 ms for 100 000 welds): the same sample on every read of the
        // same data.
        let mut points: Vec<BasisPoint> = sqlx::query_as(
            "WITH RECURSIVE s(weld_id) AS ( \
               SELECT (SELECT weld_id FROM welds WHERE section_id = $1 ORDER BY weld_id LIMIT 1) \
               UNION ALL \
               SELECT (SELECT x.weld_id FROM welds x WHERE x.section_id = $1 \
                       AND x.weld_id > s.weld_id ORDER BY x.weld_id LIMIT 1 OFFSET $2) \
               FROM s WHERE s.weld_id IS NOT NULL) \
             SELECT w.weld_id, w.max_abs_inclination_mrad, w.max_abs_inclination_25mm_mrad \
             FROM s JOIN welds w ON w.section_id = $1 AND w.weld_id = s.weld_id \
             ORDER BY w.weld_id",
        )
        .bind(section_id)
        .bind(stride - 1)
        .fetch_all(&mut *c)
        .await?;
        if above > 0 && stride > 1 {
            let extra: Vec<BasisPoint> = sqlx::query_as(
                "SELECT weld_id, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad \
                 FROM welds WHERE section_id = $1 \
                 AND max_abs_inclination_25mm_mrad > max_abs_inclination_mrad + $2 \
                 ORDER BY weld_id LIMIT $3",
            )
            .bind(section_id)
            .bind(tol_mrad)
            .bind(max_above)
            .fetch_all(&mut *c)
            .await?;
            let have: BTreeSet<String> = points.iter().map(|p| p.weld_id.clone()).collect();
            points.extend(extra.into_iter().filter(|p| !have.contains(&p.weld_id)));
        }
        BasisPoints {
            welds,
            above,
            points,
            stride,
        }
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sort_keys_parse_with_direction() {
        assert_eq!(
            WeldSort::parse("-max_abs_force_kn"),
            Some((WeldSort::MaxAbsForce, true))
        );
        assert_eq!(WeldSort::parse("qi"), Some((WeldSort::Qi, false)));
        assert_eq!(WeldSort::parse("drop table"), None);
    }
}
