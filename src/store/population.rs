//! Loads a weld population for the statistics: the latest measurement of every weld of a
//! section, of a list of sections or of the whole network, optionally only measurements taken
//! within a date range, with every stored result of those measurements.

use super::StoreError;
use crate::stats::{PopulationInput, SpeedColumn};
use futures_util::TryStreamExt;
use sqlx::{QueryBuilder, Row, Sqlite, SqlitePool};
use std::collections::HashMap;

/// Which welds form the population.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct PopulationFilter {
    /// Sections; empty = the whole network.
    pub section_ids: Vec<String>,
    /// Only measurements taken at or after this time (stored form, UTC RFC 3339).
    pub measured_from: Option<String>,
    /// Only measurements taken at or before this time (stored form, UTC RFC 3339).
    pub measured_to: Option<String>,
}

/// A loaded population and what it was drawn from.
#[derive(Debug, Clone, Default)]
pub struct Population {
    /// Column-wise input of `crate::stats::population_statistics`.
    pub input: PopulationInput,
    /// Latest measurements whose results are not written yet (queued or failed).
    pub pending: usize,
    /// True when loaded one row per weld (pivoted by speed), false when one row per result.
    pub pivoted: bool,
}

/// Pushes `WHERE ...` of the filter on `measurements` (aliased `m`).
fn push_filter(qb: &mut QueryBuilder<'_, Sqlite>, f: &PopulationFilter) {
    qb.push(" WHERE 1 = 1");
    if !f.section_ids.is_empty() {
        qb.push(" AND m.section_id IN (");
        let mut sep = qb.separated(", ");
        for s in &f.section_ids {
            sep.push_bind(s.clone());
        }
        qb.push(")");
    }
    if let Some(from) = &f.measured_from {
        qb.push(" AND m.measured_at >= ").push_bind(from.clone());
    }
    if let Some(to) = &f.measured_to {
        qb.push(" AND m.measured_at <= ").push_bind(to.clone());
    }
}

/// The latest measurement per weld (weld = section + weld id) within the filter, as
/// `latest(mid, measurement_id, inc, computed)`: the one with the largest `measured_at`, ties
/// broken by the largest `measurement_id` (the order of the weld list). `NOT EXISTS` on the
/// (section_id, weld_id, measured_at) index is faster here than a window function.
fn push_latest_cte(qb: &mut QueryBuilder<'_, Sqlite>, f: &PopulationFilter, materialized: bool) {
    qb.push(if materialized {
        "WITH latest AS MATERIALIZED ("
    } else {
        "WITH latest AS ("
    });
    qb.push(
        "
            SELECT m.rowid AS mid, m.measurement_id, m.max_abs_inclination_mrad AS inc,
                   m.computed_at IS NOT NULL AS computed
            FROM measurements m",
    );
    push_filter(qb, f);
    qb.push(
        " AND NOT EXISTS (SELECT 1 FROM measurements m2
                WHERE m2.section_id = m.section_id AND m2.weld_id = m.weld_id",
    );
    if let Some(from) = &f.measured_from {
        qb.push(" AND m2.measured_at >= ").push_bind(from.clone());
    }
    if let Some(to) = &f.measured_to {
        qb.push(" AND m2.measured_at <= ").push_bind(to.clone());
    }
    qb.push(
        " AND (m2.measured_at > m.measured_at
                     OR (m2.measured_at = m.measured_at AND m2.measurement_id > m.measurement_id)))) ",
    );
}

/// Loads the population: one inclination per weld and, per speed and direction, its
/// max absolute force (results of the latest measurement only).
pub async fn load(pool: &SqlitePool, f: &PopulationFilter) -> Result<Population, StoreError> {
    // One statement, so the welds and their results come from one consistent snapshot.
    // Unordered (sorting a million result rows costs more than mapping them): each weld gets
    // the next index at its first row.
    let mut qb = QueryBuilder::<Sqlite>::new("");
    push_latest_cte(&mut qb, f, false);
    qb.push(
        "SELECT l.mid, l.inc, l.computed, r.speed_kmh, r.direction = 'forward' AS fwd, r.max_abs_force_kn
         FROM latest l LEFT JOIN results r ON r.measurement_id = l.measurement_id",
    );
    let mut rows = qb.build().fetch(pool);
    let mut inc: Vec<f64> = Vec::new();
    let mut index: HashMap<i64, usize> = HashMap::new();
    let mut pending = 0usize;
    let mut records: Vec<(usize, f64, bool, f64)> = Vec::new();
    while let Some(row) = rows.try_next().await? {
        let mid: i64 = row.try_get(0)?;
        let i = match index.get(&mid) {
            Some(&i) => i,
            None => {
                inc.push(row.try_get::<f64, _>(1)?);
                if !row.try_get::<bool, _>(2)? {
                    pending += 1;
                }
                index.insert(mid, inc.len() - 1);
                inc.len() - 1
            }
        };
        if let (Some(speed), Some(fwd), Some(force)) = (
            row.try_get::<Option<f64>, _>(3)?,
            row.try_get::<Option<bool>, _>(4)?,
            row.try_get::<Option<f64>, _>(5)?,
        ) {
            records.push((i, speed, fwd, force));
        }
    }
    drop(rows);
    // Weld order by rowid, so the same population always sums in the same order (answers are
    // then reproducible to the last bit, whatever order SQLite returned the rows in).
    let mut order: Vec<(i64, usize)> = index.into_iter().collect();
    order.sort_unstable();
    let mut new_index = vec![0usize; inc.len()];
    for (pos, (_, old)) in order.iter().enumerate() {
        new_index[*old] = pos;
    }
    let inc: Vec<f64> = order.iter().map(|(_, old)| inc[*old]).collect();
    let n = inc.len();
    let mut cols: HashMap<u64, SpeedColumn> = HashMap::new();
    for (i, speed, fwd, force) in records {
        let i = new_index[i];
        let c = cols.entry(speed.to_bits()).or_insert_with(|| SpeedColumn {
            speed_kmh: speed,
            forward_kn: vec![None; n],
            reverse_kn: vec![None; n],
        });
        if fwd {
            c.forward_kn[i] = Some(force);
        } else {
            c.reverse_kn[i] = Some(force);
        }
    }
    let mut speeds: Vec<SpeedColumn> = cols.into_values().collect();
    speeds.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));
    Ok(Population {
        input: PopulationInput {
            inclinations_mrad: inc,
            speeds,
        },
        pending,
        pivoted: false,
    })
}

/// Most distinct speeds for which [`load_with_speeds`] pivots in SQL.
const MAX_PIVOT_SPEEDS: usize = 12;

/// Like [`load`], faster when the stored results are at known speeds: `expected_speeds_kmh`
/// (the service's configured set) plus the line speeds of the filtered sections. SQLite then
/// returns one row per weld with one column per speed and direction (primary-key lookups)
/// instead of one row per result — a tenth of the rows to decode. If any weld has a result at
/// another speed (the configuration changed since it was computed), it falls back to [`load`],
/// so the answer is always the same.
pub async fn load_with_speeds(
    pool: &SqlitePool,
    f: &PopulationFilter,
    expected_speeds_kmh: &[f64],
) -> Result<Population, StoreError> {
    let mut qb = QueryBuilder::<Sqlite>::new("SELECT DISTINCT line_speed_kmh FROM sections");
    if !f.section_ids.is_empty() {
        qb.push(" WHERE section_id IN (");
        let mut sep = qb.separated(", ");
        for s in &f.section_ids {
            sep.push_bind(s.clone());
        }
        qb.push(")");
    }
    let line: Vec<(f64,)> = qb.build_query_as().fetch_all(pool).await?;
    let mut speeds: Vec<f64> = expected_speeds_kmh
        .iter()
        .copied()
        .chain(line.into_iter().map(|(v,)| v))
        .filter(|v| v.is_finite())
        .collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    if speeds.is_empty() || speeds.len() > MAX_PIVOT_SPEEDS {
        return load(pool, f).await;
    }
    let mut qb = QueryBuilder::<Sqlite>::new("");
    push_latest_cte(&mut qb, f, false);
    qb.push(
        "SELECT l.mid, l.inc, l.computed,
                (SELECT COUNT(*) FROM results r WHERE r.measurement_id = l.measurement_id)",
    );
    for v in &speeds {
        for dir in ["forward", "reverse"] {
            qb.push(
                ", (SELECT r.max_abs_force_kn FROM results r
                    WHERE r.measurement_id = l.measurement_id AND r.speed_kmh = ",
            )
            .push_bind(*v)
            .push(" AND r.direction = ")
            .push_bind(dir)
            .push(")");
        }
    }
    qb.push(" FROM latest l");
    let mut rows = qb.build().fetch(pool);
    let k = speeds.len();
    let mut welds: Vec<(i64, f64, Vec<Option<f64>>)> = Vec::new();
    let mut pending = 0usize;
    while let Some(row) = rows.try_next().await? {
        let stored: i64 = row.try_get(3)?;
        let mut forces = Vec::with_capacity(2 * k);
        for c in 0..2 * k {
            forces.push(row.try_get::<Option<f64>, _>(4 + c)?);
        }
        let matched = forces.iter().filter(|x| x.is_some()).count() as i64;
        if matched != stored {
            // A result at a speed outside the expected set: read every row instead.
            drop(rows);
            return load(pool, f).await;
        }
        if !row.try_get::<bool, _>(2)? {
            pending += 1;
        }
        welds.push((row.try_get(0)?, row.try_get(1)?, forces));
    }
    drop(rows);
    welds.sort_unstable_by_key(|w| w.0);
    let n = welds.len();
    let mut cols: Vec<SpeedColumn> = speeds
        .iter()
        .map(|&v| SpeedColumn {
            speed_kmh: v,
            forward_kn: vec![None; n],
            reverse_kn: vec![None; n],
        })
        .collect();
    let mut inc = Vec::with_capacity(n);
    for (i, (_, theta, forces)) in welds.into_iter().enumerate() {
        inc.push(theta);
        for (s, col) in cols.iter_mut().enumerate() {
            col.forward_kn[i] = forces[2 * s];
            col.reverse_kn[i] = forces[2 * s + 1];
        }
    }
    // Speeds nobody has results at are not part of the population (as in `load`).
    cols.retain(|c| {
        c.forward_kn
            .iter()
            .chain(&c.reverse_kn)
            .any(Option::is_some)
    });
    Ok(Population {
        input: PopulationInput {
            inclinations_mrad: inc,
            speeds: cols,
        },
        pending,
        pivoted: true,
    })
}

/// A cheap fingerprint of everything the population's statistics depend on, read from the
/// index of `measurements` and the small `jobs` table only. It changes when a measurement of
/// the filtered sections is stored (count, largest rowid) and whenever results are written:
/// results are only written when tasks finish, in the same transaction as their job's
/// `done`/`failed` counts and `updated_at`, and a parameter change creates a new job.
pub async fn fingerprint(pool: &SqlitePool, f: &PopulationFilter) -> Result<String, StoreError> {
    let mut qb = QueryBuilder::<Sqlite>::new(
        "SELECT COUNT(*), COALESCE(MAX(m.rowid), 0) FROM measurements m",
    );
    push_filter(&mut qb, f);
    let row = qb.build().fetch_one(pool).await?;
    let count: i64 = row.try_get(0)?;
    let max_rowid: i64 = row.try_get(1)?;
    let mut qb = QueryBuilder::<Sqlite>::new(
        "SELECT COUNT(*), TOTAL(done), TOTAL(failed), COALESCE(MAX(updated_at), '') FROM jobs",
    );
    if !f.section_ids.is_empty() {
        qb.push(" WHERE section_id IN (");
        let mut sep = qb.separated(", ");
        for s in &f.section_ids {
            sep.push_bind(s.clone());
        }
        qb.push(")");
    }
    let row = qb.build().fetch_one(pool).await?;
    let jobs: i64 = row.try_get(0)?;
    let done: f64 = row.try_get(1)?;
    let failed: f64 = row.try_get(2)?;
    let updated: String = row.try_get(3)?;
    Ok(format!(
        "{count}:{max_rowid}:{jobs}:{done}:{failed}:{updated}"
    ))
}

/// Sections among `ids` that do not exist.
pub async fn missing_sections(
    pool: &SqlitePool,
    ids: &[String],
) -> Result<Vec<String>, StoreError> {
    if ids.is_empty() {
        return Ok(Vec::new());
    }
    let mut qb =
        QueryBuilder::<Sqlite>::new("SELECT section_id FROM sections WHERE section_id IN (");
    let mut sep = qb.separated(", ");
    for s in ids {
        sep.push_bind(s.clone());
    }
    qb.push(")");
    let found: Vec<(String,)> = qb.build_query_as().fetch_all(pool).await?;
    Ok(ids
        .iter()
        .filter(|id| !found.iter().any(|(f,)| f == *id))
        .cloned()
        .collect())
}

/// The network's pooled γ for the forecast, in SQL so that no population is loaded: welds
/// (latest measurement each) with results, and the slope through the origin of the forward
/// max abs force on V·θ over all their (weld, speed) points — the estimator of
/// `PooledGamma::all_points` (forward) of the statistics, kN per (m/s · mrad).
pub async fn network_gamma(pool: &SqlitePool) -> Result<(usize, Option<f64>), StoreError> {
    let mut qb = QueryBuilder::<Sqlite>::new("");
    // Materialised so the NOT EXISTS runs once per measurement, not once per result row.
    push_latest_cte(&mut qb, &PopulationFilter::default(), true);
    qb.push(
        "SELECT (SELECT COUNT(*) FROM latest l
                 WHERE EXISTS (SELECT 1 FROM results r WHERE r.measurement_id = l.measurement_id)),
                TOTAL(CASE WHEN r.direction = 'forward'
                      THEN r.max_abs_force_kn * (r.speed_kmh / 3.6) * l.inc END),
                TOTAL(CASE WHEN r.direction = 'forward'
                      THEN (r.speed_kmh / 3.6) * l.inc * (r.speed_kmh / 3.6) * l.inc END)
         FROM latest l CROSS JOIN results r ON r.measurement_id = l.measurement_id",
    );
    let row = qb.build().fetch_one(pool).await?;
    let welds: i64 = row.try_get(0)?;
    let sxy: f64 = row.try_get(1)?;
    let sxx: f64 = row.try_get(2)?;
    let gamma = (sxx > 0.0)
        .then(|| sxy / sxx)
        .filter(|g| g.is_finite() && *g > 0.0);
    Ok((usize::try_from(welds).unwrap_or(0), gamma))
}
