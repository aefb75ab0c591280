//! Loads a weld population for the statistics: the latest measurement of every weld of a
//! section, of a list of sections or of the whole network, optionally only measurements taken
//! within a date range, with every stored result of those measurements.
//!
//! The service reads the compact form `measurement_forces` (migration 0002: one BLOB of
//! (speed, direction, max abs force) per computed measurement, written with the results) with
//! [`load_compact`]; [`load`] and [`load_with_speeds`] read the `results` table itself and are
//! the reference the compact path is tested against.

use super::db::{on, push_in, Ex};
use super::{Db, StoreError};
use crate::stats::{PopulationInput, SpeedColumn};
use futures_util::TryStreamExt;
use sqlx::{Connection, QueryBuilder, Row, SqlitePool};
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
    /// Row id of each weld's measurement, per weld index (the key that names the weld).
    pub measurement_rowids: Vec<i64>,
    /// Latest measurements whose results are not written yet (queued or failed).
    pub pending: usize,
    /// Latest measurements whose results are stale (computed by another model than their
    /// section's current one, being recomputed): included in the statistics, and counted so
    /// that an answer never mixes two models without saying so.
    pub stale: usize,
    /// True when loaded one row per weld (pivoted by speed, or the compact form), false when
    /// one row per result.
    pub pivoted: bool,
    /// True when loaded from the compact form (`measurement_forces`).
    pub compact: bool,
    /// Welds whose measurement has a result at its line speed (either direction) made with the
    /// nonlinear Hertz contact (migration 0007).
    pub nonlinear_welds: usize,
    /// Welds whose measurement has any result made with the nonlinear Hertz contact.
    pub nonlinear_welds_any_speed: usize,
}

/// Which results of one measurement were made with the nonlinear Hertz contact (the
/// `nonlinear_*` columns of `measurement_forces`, migration 0007).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Nonlinear {
    /// A result at the measurement's line speed, either direction.
    pub line_speed: bool,
    /// Any result.
    pub any_speed: bool,
}

impl Nonlinear {
    /// Adds one result at `at_line_speed` made with Hertz (`hertz`) or not.
    pub fn add(&mut self, hertz: bool, at_line_speed: bool) {
        self.any_speed |= hertz;
        self.line_speed |= hertz && at_line_speed;
    }
}

/// Pushes `WHERE ...` of the filter on `measurements` (aliased `m`).
fn push_filter<'args, DB: sqlx::Database>(qb: &mut QueryBuilder<'args, DB>, f: &PopulationFilter)
where
    String: sqlx::Encode<'args, DB> + sqlx::Type<DB>,
{
    qb.push(" WHERE 1 = 1");
    if !f.section_ids.is_empty() {
        push_in(qb, " AND m.section_id", f.section_ids.iter().cloned());
    }
    if let Some(from) = &f.measured_from {
        qb.push(" AND m.measured_at >= ").push_bind(from.clone());
    }
    if let Some(to) = &f.measured_to {
        qb.push(" AND m.measured_at <= ").push_bind(to.clone());
    }
}

/// The latest measurement per weld (weld = section + weld id) within the filter, as
/// `latest(mid, measurement_id, inc, computed, lsp)` (`lsp`: the line speed of its results): the one with the largest `measured_at`, ties
/// broken by the largest `measurement_id` (the order of the weld list). `NOT EXISTS` on the
/// (section_id, weld_id, measured_at) index is faster here than a window function.
fn push_latest_cte<'args, DB: sqlx::Database>(
    qb: &mut QueryBuilder<'args, DB>,
    f: &PopulationFilter,
) where
    String: sqlx::Encode<'args, DB> + sqlx::Type<DB>,
{
    qb.push("WITH latest AS (");
    qb.push(
        "
            SELECT m.rowid AS mid, m.measurement_id, m.max_abs_inclination_mrad AS inc,
                   m.computed_at IS NOT NULL AS computed, m.line_speed_kmh AS lsp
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
pub async fn load(ex: impl Into<Ex<'_>>, f: &PopulationFilter) -> Result<Population, StoreError> {
    let mut inc: Vec<f64> = Vec::new();
    let mut index: HashMap<i64, usize> = HashMap::new();
    let mut pending = 0usize;
    let mut records: Vec<(usize, f64, bool, f64)> = Vec::new();
    let mut nonlinear: Vec<Nonlinear> = Vec::new();
    let stale = on!(ex, c => {
        // One statement, so the welds and their results come from one consistent snapshot.
        // Unordered (sorting a million result rows costs more than mapping them): each weld
        // gets the next index at its first row.
        let mut qb = QueryBuilder::<Backend>::new("");
        push_latest_cte(&mut qb, f);
        qb.push(
            "SELECT l.mid, l.inc, l.computed, r.speed_kmh, r.direction = 'forward' AS fwd,
                    r.max_abs_force_kn, r.contact_model = 'hertz', r.speed_kmh = l.lsp
             FROM latest l LEFT JOIN results r ON r.measurement_id = l.measurement_id",
        );
        let mut rows = qb.build().fetch(&mut *c);
        while let Some(row) = rows.try_next().await? {
            let mid: i64 = row.try_get(0)?;
            let i = match index.get(&mid) {
                Some(&i) => i,
                None => {
                    inc.push(row.try_get::<f64, _>(1)?);
                    nonlinear.push(Nonlinear::default());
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
                nonlinear[i].add(
                    row.try_get::<Option<bool>, _>(6)?.unwrap_or(false),
                    row.try_get::<Option<bool>, _>(7)?.unwrap_or(false),
                );
            }
        }
        drop(rows);
        super::staleness::count_stale_latest(&mut *c, f).await?
    });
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
        measurement_rowids: order.iter().map(|(mid, _)| *mid).collect(),
        pending,
        stale,
        pivoted: false,
        compact: false,
        nonlinear_welds: nonlinear.iter().filter(|n| n.line_speed).count(),
        nonlinear_welds_any_speed: nonlinear.iter().filter(|n| n.any_speed).count(),
    })
}

/// Most distinct speeds for which [`load_with_speeds`] pivots in SQL.
const MAX_PIVOT_SPEEDS: usize = 12;

/// Like [`load`], faster when the stored results are at known speeds: `expected_speeds_kmh`
/// (the service's configured set) plus the line speeds of the filtered sections. SQLite then
/// returns one row per weld with one column per speed and direction (primary-key lookups)
/// instead of one row per result — a tenth of the rows to decode. If any weld has a result at
/// another speed (the configuration changed since it was computed), it falls back to [`load`],
/// so the answer is always the same. (A reference path now: still ~1.8 s for 100 000 welds,
/// against ~70 ms for [`load_compact`].)
pub async fn load_with_speeds(
    ex: impl Into<Ex<'_>>,
    f: &PopulationFilter,
    expected_speeds_kmh: &[f64],
) -> Result<Population, StoreError> {
    let mut welds: Vec<(i64, f64, Vec<Option<f64>>)> = Vec::new();
    let mut pending = 0usize;
    let (mut nonlinear_line, mut nonlinear_any) = (0usize, 0usize);
    let (speeds, stale) = on!(ex, c => {
        let mut qb =
            QueryBuilder::<Backend>::new("SELECT DISTINCT line_speed_kmh FROM sections");
        if !f.section_ids.is_empty() {
            push_in(&mut qb, " WHERE section_id", f.section_ids.iter().cloned());
        }
        let line: Vec<(f64,)> = qb.build_query_as().fetch_all(&mut *c).await?;
        let mut speeds: Vec<f64> = expected_speeds_kmh
            .iter()
            .copied()
            .chain(line.into_iter().map(|(v,)| v))
            .filter(|v| v.is_finite())
            .collect();
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        if speeds.is_empty() || speeds.len() > MAX_PIVOT_SPEEDS {
            return load(&mut *c, f).await;
        }
        let mut qb = QueryBuilder::<Backend>::new("");
        push_latest_cte(&mut qb, f);
        // The flags as integers (CASE, not MAX of a boolean: PostgreSQL has no MAX(boolean)).
        qb.push(
            "SELECT l.mid, l.inc, l.computed,
                    (SELECT COUNT(*) FROM results r WHERE r.measurement_id = l.measurement_id),
                    (SELECT CAST(COALESCE(MAX(CASE WHEN r.contact_model = 'hertz'
                                                        AND r.speed_kmh = l.lsp
                                                   THEN 1 ELSE 0 END), 0)
                                 + 2 * COALESCE(MAX(CASE WHEN r.contact_model = 'hertz'
                                                         THEN 1 ELSE 0 END), 0) AS BIGINT)
                       FROM results r WHERE r.measurement_id = l.measurement_id)",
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
        let mut rows = qb.build().fetch(&mut *c);
        let k = speeds.len();
        while let Some(row) = rows.try_next().await? {
            let stored: i64 = row.try_get(3)?;
            let mut forces = Vec::with_capacity(2 * k);
            for j in 0..2 * k {
                forces.push(row.try_get::<Option<f64>, _>(5 + j)?);
            }
            let matched = forces.iter().filter(|x| x.is_some()).count() as i64;
            if matched != stored {
                // A result at a speed outside the expected set: read every row instead.
                drop(rows);
                return load(&mut *c, f).await;
            }
            if !row.try_get::<bool, _>(2)? {
                pending += 1;
            }
            // Bit 0: a Hertz result at the line speed; bit 1: a Hertz result at any speed.
            let flags: i64 = row.try_get(4)?;
            nonlinear_line += usize::from(flags & 1 != 0);
            nonlinear_any += usize::from(flags & 2 != 0);
            welds.push((row.try_get(0)?, row.try_get(1)?, forces));
        }
        drop(rows);
        (speeds, super::staleness::count_stale_latest(&mut *c, f).await?)
    });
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
    let mut rowids = Vec::with_capacity(n);
    for (i, (rowid, theta, forces)) in welds.into_iter().enumerate() {
        inc.push(theta);
        rowids.push(rowid);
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
        measurement_rowids: rowids,
        pending,
        stale,
        pivoted: true,
        compact: false,
        nonlinear_welds: nonlinear_line,
        nonlinear_welds_any_speed: nonlinear_any,
    })
}

/// A cheap fingerprint of everything the population's statistics depend on, read from the
/// index of `measurements` and the small `jobs` table only. It changes when a measurement of
/// the filtered sections is stored (count, largest rowid) and whenever results are written:
/// results are only written when tasks finish, in the same transaction as their job's
/// `done`/`failed` counts and `updated_at`, and a parameter change creates a new job.
pub async fn fingerprint(
    ex: impl Into<Ex<'_>>,
    f: &PopulationFilter,
) -> Result<String, StoreError> {
    let fingerprint = on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new(
            "SELECT COUNT(*), COALESCE(MAX(m.rowid), 0) FROM measurements m",
        );
        push_filter(&mut qb, f);
        let row = qb.build().fetch_one(&mut *c).await?;
        let count: i64 = row.try_get(0)?;
        let max_rowid: i64 = row.try_get(1)?;
        // Integer sums (SQLite's TOTAL was a float: the same digits for whole numbers).
        let mut qb = QueryBuilder::<Backend>::new(
            "SELECT COUNT(*), CAST(COALESCE(SUM(done), 0) AS BIGINT), \
             CAST(COALESCE(SUM(failed), 0) AS BIGINT), COALESCE(MAX(updated_at), '') \
             FROM jobs",
        );
        if !f.section_ids.is_empty() {
            push_in(&mut qb, " WHERE section_id", f.section_ids.iter().cloned());
        }
        let row = qb.build().fetch_one(&mut *c).await?;
        let jobs: i64 = row.try_get(0)?;
        let done: i64 = row.try_get(1)?;
        let failed: i64 = row.try_get(2)?;
        let updated: String = row.try_get(3)?;
        format!("{count}:{max_rowid}:{jobs}:{done}:{failed}:{updated}")
    });
    Ok(fingerprint)
}

/// Sections among `ids` that do not exist.
pub async fn missing_sections(
    ex: impl Into<Ex<'_>>,
    ids: &[String],
) -> Result<Vec<String>, StoreError> {
    if ids.is_empty() {
        return Ok(Vec::new());
    }
    let found: Vec<(String,)> = on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new("SELECT section_id FROM sections");
        push_in(&mut qb, " WHERE section_id", ids.iter().cloned());
        qb.build_query_as().fetch_all(&mut *c).await?
    });
    Ok(ids
        .iter()
        .filter(|id| !found.iter().any(|(f,)| f == *id))
        .cloned()
        .collect())
}

/// The rail profiles of the sections among `ids` (every section when empty), each with its
/// sections, both sorted: the populations of the forecast's per-profile γ and `rail_profile`.
pub async fn sections_by_rail(
    ex: impl Into<Ex<'_>>,
    ids: &[String],
) -> Result<Vec<(String, Vec<String>)>, StoreError> {
    let rows: Vec<(String, String)> = on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new("SELECT rail, section_id FROM sections");
        if !ids.is_empty() {
            push_in(&mut qb, " WHERE section_id", ids.iter().cloned());
        }
        qb.push(" ORDER BY rail, section_id");
        qb.build_query_as().fetch_all(&mut *c).await?
    });
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for (rail, id) in rows {
        match out.last_mut() {
            Some((r, v)) if *r == rail => v.push(id),
            _ => out.push((rail, vec![id])),
        }
    }
    Ok(out)
}

/// The network's pooled γ for the forecast: welds (latest measurement each) with results, and
/// the slope through the origin of the forward max abs force on V·θ over all their (weld,
/// speed) points — the estimator of `PooledGamma::all_points` (forward) of the statistics,
/// summed in the same order, kN per (m/s · mrad). Read from the compact form.
pub async fn network_gamma(db: &Db) -> Result<(usize, Option<f64>), StoreError> {
    let pop = load_compact(db, &PopulationFilter::default()).await?;
    let input = &pop.input;
    let inc = &input.inclinations_mrad;
    let welds = (0..inc.len())
        .filter(|&i| {
            input.speeds.iter().any(|c| {
                c.forward_kn.get(i).is_some_and(Option::is_some)
                    || c.reverse_kn.get(i).is_some_and(Option::is_some)
            })
        })
        .count();
    let (mut sxy, mut sxx) = (0.0f64, 0.0f64);
    for c in &input.speeds {
        let v = crate::stats::kmh_to_mps(c.speed_kmh);
        for (theta, force) in inc.iter().zip(&c.forward_kn) {
            if let Some(f) = force.filter(|f| f.is_finite() && theta.is_finite()) {
                let x = v * theta;
                sxy += x * f;
                sxx += x * x;
            }
        }
    }
    let gamma = (sxx > 0.0)
        .then(|| sxy / sxx)
        .filter(|g| g.is_finite() && *g > 0.0);
    Ok((welds, gamma))
}

/// Bytes per result in `measurement_forces.forces`: speed_kmh f64 LE, direction u8
/// (0 forward, 1 reverse), max_abs_force_kn f64 LE (migrations/0002_measurement_forces.sql).
pub const FORCE_RECORD_BYTES: usize = 17;

/// One result in the compact form: (speed km/h, forward?, max abs force kN).
pub type CompactForce = (f64, bool, f64);

/// Encodes results as a `measurement_forces.forces` BLOB.
pub fn encode_forces(forces: &[CompactForce]) -> Vec<u8> {
    let mut out = Vec::with_capacity(forces.len() * FORCE_RECORD_BYTES);
    for (speed, forward, force) in forces {
        out.extend_from_slice(&speed.to_le_bytes());
        out.push(if *forward { 0 } else { 1 });
        out.extend_from_slice(&force.to_le_bytes());
    }
    out
}

fn f64_le(b: &[u8]) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    f64::from_le_bytes(a)
}

/// Decodes a `measurement_forces.forces` BLOB, appending to `out`.
fn decode_into(blob: &[u8], out: &mut Vec<CompactForce>) -> Result<(), StoreError> {
    if !blob.len().is_multiple_of(FORCE_RECORD_BYTES) {
        return Err(StoreError::Corrupt(format!(
            "forces blob of {} bytes is not a multiple of {FORCE_RECORD_BYTES}",
            blob.len()
        )));
    }
    for r in blob.chunks_exact(FORCE_RECORD_BYTES) {
        let forward = match r[8] {
            0 => true,
            1 => false,
            d => {
                return Err(StoreError::Corrupt(format!(
                    "forces blob direction byte {d}"
                )))
            }
        };
        out.push((f64_le(&r[..8]), forward, f64_le(&r[9..])));
    }
    Ok(())
}

/// Decodes a `measurement_forces.forces` BLOB.
pub fn decode_forces(blob: &[u8]) -> Result<Vec<CompactForce>, StoreError> {
    let mut out = Vec::with_capacity(blob.len() / FORCE_RECORD_BYTES);
    decode_into(blob, &mut out)?;
    Ok(out)
}

/// Measurements per statement of [`write_compact_forces`].
const COMPACT_CHUNK: usize = 200;

/// Writes (upserts) the compact form of the given measurements from their stored results, on
/// `ex`: the transaction that has just written those results, so both always agree (a
/// recomputation overwrites it). A measurement without results gets an empty BLOB; unknown
/// ids are skipped.
pub async fn write_compact_forces<'a>(
    ex: impl Into<Ex<'_>>,
    measurement_ids: impl IntoIterator<Item = &'a str>,
) -> Result<(), StoreError> {
    let mut ids: Vec<&str> = measurement_ids.into_iter().collect();
    // One upsert may not touch a row twice.
    ids.sort_unstable();
    ids.dedup();
    on!(ex, c => {
        for chunk in ids.chunks(COMPACT_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "SELECT r.measurement_id, r.speed_kmh, r.direction = 'forward', \
                 r.max_abs_force_kn, r.contact_model = 'hertz', \
                 r.speed_kmh IS NOT DISTINCT FROM m.line_speed_kmh \
                 FROM results r JOIN measurements m ON m.measurement_id = r.measurement_id \
                 WHERE ",
            );
            push_in(&mut qb, "r.measurement_id", chunk.iter().copied());
            qb.push(" ORDER BY r.measurement_id, r.speed_kmh, r.direction");
            let rows: Vec<(String, f64, bool, f64, bool, bool)> =
                qb.build_query_as().fetch_all(&mut *c).await?;
            let mut by_id: HashMap<&str, (Vec<CompactForce>, Nonlinear)> = chunk
                .iter()
                .map(|id| (*id, (Vec::new(), Nonlinear::default())))
                .collect();
            for (id, speed, forward, force, hertz, at_line) in &rows {
                if let Some((v, n)) = by_id.get_mut(id.as_str()) {
                    v.push((*speed, *forward, *force));
                    n.add(*hertz, *at_line);
                }
            }
            let blobs: Vec<(&str, Vec<u8>, Nonlinear)> = chunk
                .iter()
                .map(|id| match by_id.get(id) {
                    Some((v, n)) => (*id, encode_forces(v), *n),
                    None => (*id, Vec::new(), Nonlinear::default()),
                })
                .collect();
            upsert_compact_forces(&mut *c, &blobs).await?;
        }
    });
    Ok(())
}

/// Upserts the compact forces `blobs` (measurement id, encoded forces, which results were
/// nonlinear) with the measurement's metadata in one statement; ids must be distinct (one
/// upsert may not touch a row twice).
pub(crate) async fn upsert_compact_forces(
    ex: impl Into<Ex<'_>>,
    blobs: &[(&str, Vec<u8>, Nonlinear)],
) -> Result<(), StoreError> {
    if blobs.is_empty() {
        return Ok(());
    }
    on!(ex, c => {
        let mut qb = QueryBuilder::<Backend>::new(
            "INSERT INTO measurement_forces (measurement_id, section_id, weld_id, measured_at, \
             max_abs_inclination_mrad, forces, nonlinear_line_speed, nonlinear_any_speed) \
             SELECT m.measurement_id, m.section_id, m.weld_id, m.measured_at, \
             m.max_abs_inclination_mrad, v.column2, v.column3, v.column4 FROM (",
        );
        // The flags bound as 0/1 integers (the columns are integers on both backends).
        qb.push_values(blobs, |mut b, (id, blob, n)| {
            b.push_bind(*id)
                .push_bind(blob.as_slice())
                .push_bind(i64::from(n.line_speed))
                .push_bind(i64::from(n.any_speed));
        });
        // `WHERE true`: an upsert's SELECT with a join needs a WHERE to parse unambiguously.
        qb.push(
            ") AS v JOIN measurements m ON m.measurement_id = v.column1 WHERE true \
             ON CONFLICT (measurement_id) DO UPDATE SET section_id = excluded.section_id, \
             weld_id = excluded.weld_id, measured_at = excluded.measured_at, \
             max_abs_inclination_mrad = excluded.max_abs_inclination_mrad, \
             forces = excluded.forces, nonlinear_line_speed = excluded.nonlinear_line_speed, \
             nonlinear_any_speed = excluded.nonlinear_any_speed",
        );
        qb.build().execute(&mut *c).await?;
    });
    Ok(())
}

/// Measurements per transaction of [`backfill_compact_forces`].
const BACKFILL_CHUNK: usize = 2000;

/// One-time step at start-up: writes the compact form of every computed measurement that has
/// none (databases from before migration 0002; SQL cannot write the f64 bytes itself).
/// Returns how many were written. Cheap when there is nothing to do (an index scan).
pub async fn backfill_compact_forces(db: &Db) -> Result<usize, StoreError> {
    let ids: Vec<(String,)> = on!(db, c => {
        // SQLite: the covering index, measured; PostgreSQL has no index hints.
        let hint = if PG { "" } else { " INDEXED BY measurements_latest" };
        sqlx::query_as(&format!(
            "SELECT m.measurement_id FROM measurements m{hint} \
             WHERE m.computed_at IS NOT NULL AND NOT EXISTS \
             (SELECT 1 FROM measurement_forces f WHERE f.measurement_id = m.measurement_id)"
        ))
        .fetch_all(&mut *c)
        .await?
    });
    for chunk in ids.chunks(BACKFILL_CHUNK) {
        let mut tx = super::begin_write(db).await?;
        write_compact_forces(&mut tx, chunk.iter().map(|(id,)| id.as_str())).await?;
        tx.commit().await?;
    }
    Ok(ids.len())
}

/// One weld as scanned: measurement rowid, inclination, pending, its range in the forces,
/// which of its results were nonlinear.
struct ScannedWeld {
    rowid: i64,
    inc: f64,
    pending: bool,
    forces: std::ops::Range<usize>,
    nonlinear: Nonlinear,
}

/// What [`raw::scan`] and [`pg::scan`] read: the latest measurement of every weld and the
/// forces of all.
#[derive(Default)]
struct Scanned {
    welds: Vec<ScannedWeld>,
    forces: Vec<CompactForce>,
}

/// The `WHERE` of the filter on a table with `section_id` and `measured_at`, and its binds.
fn filter_sql(f: &PopulationFilter) -> (String, Vec<&str>) {
    let mut sql = String::from(" WHERE 1 = 1");
    let mut binds: Vec<&str> = Vec::new();
    if !f.section_ids.is_empty() {
        sql.push_str(" AND section_id IN (");
        sql.push_str(&vec!["?"; f.section_ids.len()].join(", "));
        sql.push(')');
        binds.extend(f.section_ids.iter().map(String::as_str));
    }
    if let Some(from) = &f.measured_from {
        sql.push_str(" AND measured_at >= ?");
        binds.push(from);
    }
    if let Some(to) = &f.measured_to {
        sql.push_str(" AND measured_at <= ?");
        binds.push(to);
    }
    (sql, binds)
}

/// Loads the population (as [`load`], the same `PopulationInput` to the last bit) from the
/// compact form, for the endpoints: the covering index `measurements_latest` and
/// `measurement_forces`, both in (section, weld, measured_at, measurement_id) order, are scanned
/// side by side in one read transaction and merged, keeping the last measurement of each
/// weld ([`scan_row`]).
///
/// SQLite: rows are stepped through the SQLite C API on the locked pooled connection (sqlx
/// costs about 2 µs per row, ten times SQLite's own scan), on a blocking thread, and the two
/// scans are merged here. PostgreSQL: one statement, a merge join of the same two orders
/// ([`pg::scan`]), streamed in a repeatable-read snapshot shared with the stale count.
///
/// Falls back to [`load`] if a computed measurement has no compact form (not expected:
/// results are only written by `results::write`, which writes it, and start-up backfills).
pub async fn load_compact(db: &Db, f: &PopulationFilter) -> Result<Population, StoreError> {
    let scanned = match db {
        Db::Sqlite(pool) => scan_sqlite(pool, f).await?,
        Db::Postgres(pool) => pg::scan_counted(pool, f).await?,
    };
    match scanned {
        (Some(s), stale) => Ok(Population {
            stale,
            ..assemble(s)
        }),
        (None, _) => {
            tracing::warn!("computed measurement without compact forces: reading results");
            load(db, f).await
        }
    }
}

/// The SQLite scan of [`load_compact`] ([`raw::scan`]) and the stale count of its snapshot.
async fn scan_sqlite(
    pool: &SqlitePool,
    f: &PopulationFilter,
) -> Result<(Option<Scanned>, usize), StoreError> {
    let mut conn = pool.acquire().await?;
    let filter = f.clone();
    let rt = tokio::runtime::Handle::current();
    let scanned = tokio::task::spawn_blocking(move || {
        rt.block_on(async move {
            let mut tx = conn.begin().await?;
            let scanned = {
                let mut handle = tx.lock_handle().await?;
                raw::scan(&mut handle, &filter)
            };
            // In the scan's read transaction: the count is of the same snapshot.
            let stale = super::staleness::count_stale_latest(&mut *tx, &filter).await;
            tx.rollback().await?;
            Ok::<_, StoreError>((scanned?, stale?))
        })
    })
    .await
    .map_err(|_| StoreError::Db(sqlx::Error::WorkerCrashed))??;
    Ok(scanned)
}

/// One measurement as scanned, in (section, weld, measured_at, measurement_id) order.
struct ScanRow<'a> {
    section: &'a [u8],
    weld: &'a [u8],
    rowid: i64,
    inc: f64,
    computed: bool,
}

/// The latest measurement so far of the weld being scanned.
#[derive(Default)]
struct Current {
    section: Vec<u8>,
    weld: Vec<u8>,
    rowid: i64,
    inc: f64,
    computed: bool,
    has_forces: bool,
    forces_start: usize,
    nonlinear: Nonlinear,
}

/// Records the weld of `cur`; false when its latest measurement is computed but has no
/// compact form.
fn push(cur: &Current, out: &mut Scanned) -> bool {
    if cur.computed && !cur.has_forces {
        return false;
    }
    out.welds.push(ScannedWeld {
        rowid: cur.rowid,
        inc: cur.inc,
        pending: !cur.computed,
        forces: cur.forces_start..out.forces.len(),
        nonlinear: cur.nonlinear,
    });
    true
}

/// The merge of both scans, one measurement at a time (the same for both backends): `row`
/// with its compact form (`forces`: the BLOB and its nonlinear flags) if it has one. A later
/// measurement of the weld of `cur` replaces it; another weld records it ([`push`]). False
/// when the recorded weld's latest measurement is computed but has no compact form.
fn scan_row(
    cur: &mut Option<Current>,
    out: &mut Scanned,
    row: ScanRow<'_>,
    forces: Option<(&[u8], Nonlinear)>,
) -> Result<bool, StoreError> {
    let same_weld = cur
        .as_ref()
        .is_some_and(|c| row.section == c.section && row.weld == c.weld);
    if let (false, Some(c)) = (same_weld, &*cur) {
        if !push(c, out) {
            return Ok(false);
        }
    }
    let c = cur.get_or_insert_with(Current::default);
    if same_weld {
        // A later measurement of the same weld replaces the previous one.
        out.forces.truncate(c.forces_start);
    } else {
        c.section.clear();
        c.section.extend_from_slice(row.section);
        c.weld.clear();
        c.weld.extend_from_slice(row.weld);
    }
    c.forces_start = out.forces.len();
    c.rowid = row.rowid;
    c.inc = row.inc;
    c.computed = row.computed;
    c.has_forces = forces.is_some();
    c.nonlinear = Nonlinear::default();
    if let Some((blob, nonlinear)) = forces {
        decode_into(blob, &mut out.forces)?;
        c.nonlinear = nonlinear;
    }
    Ok(true)
}

/// The end of the merge: records the last weld; `None` when a computed measurement has no
/// compact form.
fn scan_end(cur: Option<Current>, mut out: Scanned) -> Option<Scanned> {
    if let Some(c) = &cur {
        if !push(c, &mut out) {
            return None;
        }
    }
    Some(out)
}

/// The PostgreSQL scan of [`load_compact`].
mod pg {
    use super::{scan_end, scan_row, Nonlinear, PopulationFilter, ScanRow, Scanned, StoreError};
    use futures_util::TryStreamExt;
    use sqlx::postgres::PgPool;
    use sqlx::{PgConnection, Row};

    /// The scan and the stale count, in one read-only repeatable-read transaction (so of one
    /// snapshot, as on SQLite).
    pub(super) async fn scan_counted(
        pool: &PgPool,
        f: &PopulationFilter,
    ) -> Result<(Option<Scanned>, usize), StoreError> {
        let mut tx = pool
            .begin_with("BEGIN ISOLATION LEVEL REPEATABLE READ, READ ONLY")
            .await?;
        let scanned = scan(&mut tx, f).await?;
        let stale = match scanned {
            Some(_) => super::super::staleness::count_stale_latest(&mut *tx, f).await?,
            None => 0,
        };
        tx.rollback().await?;
        Ok((scanned, stale))
    }

    /// The statement of [`scan`]: every measurement of the filter (the index
    /// `measurements_latest`: an index-only scan when it carries the rowid, as every SQLite
    /// index does) merge-joined with its compact form (the primary key of
    /// `measurement_forces`), in their common order, so nothing is sorted or hashed; the
    /// filter is repeated on `f` so that its scan starts where the filter does. Sections as
    /// `= ANY($1)`, not `IN ($1)`: one section in an `IN` list becomes an equality constant
    /// that PostgreSQL then drops from the merge order, and it would sort `measurement_forces`
    /// instead of reading its primary key in order.
    pub(super) fn sql(f: &PopulationFilter) -> String {
        let mut conds: Vec<String> = Vec::new();
        let mut n = 0;
        if !f.section_ids.is_empty() {
            n += 1;
            conds.push(format!("section_id = ANY(${n})"));
        }
        if f.measured_from.is_some() {
            n += 1;
            conds.push(format!("measured_at >= ${n}"));
        }
        if f.measured_to.is_some() {
            n += 1;
            conds.push(format!("measured_at <= ${n}"));
        }
        let on =
            |alias: &str| -> String { conds.iter().map(|c| format!(" AND {alias}.{c}")).collect() };
        let (on_m, on_f) = (on("m"), on("f"));
        format!(
            "SELECT m.section_id, m.weld_id, m.rowid, m.max_abs_inclination_mrad, \
             m.computed_at IS NOT NULL, f.forces, f.nonlinear_line_speed, f.nonlinear_any_speed \
             FROM measurements m LEFT JOIN measurement_forces f \
             ON f.section_id = m.section_id AND f.weld_id = m.weld_id \
             AND f.measured_at = m.measured_at AND f.measurement_id = m.measurement_id{on_f} \
             WHERE 1 = 1{on_m} \
             ORDER BY m.section_id, m.weld_id, m.measured_at, m.measurement_id"
        )
    }

    /// Scans the filtered population, streamed; `None` when a computed measurement has no
    /// compact form.
    pub(super) async fn scan(
        conn: &mut PgConnection,
        f: &PopulationFilter,
    ) -> Result<Option<Scanned>, StoreError> {
        let sql = sql(f);
        let mut q = sqlx::query(&sql);
        if !f.section_ids.is_empty() {
            q = q.bind(f.section_ids.as_slice());
        }
        if let Some(from) = &f.measured_from {
            q = q.bind(from.as_str());
        }
        if let Some(to) = &f.measured_to {
            q = q.bind(to.as_str());
        }
        let mut rows = q.fetch(&mut *conn);
        let mut out = Scanned::default();
        let mut cur = None;
        while let Some(row) = rows.try_next().await? {
            let section: &str = row.try_get(0)?;
            let weld: &str = row.try_get(1)?;
            let forces = match row.try_get::<Option<&[u8]>, _>(5)? {
                Some(blob) => Some((
                    blob,
                    Nonlinear {
                        line_speed: row.try_get::<Option<i64>, _>(6)?.unwrap_or(0) != 0,
                        any_speed: row.try_get::<Option<i64>, _>(7)?.unwrap_or(0) != 0,
                    },
                )),
                None => None,
            };
            let scanned = ScanRow {
                section: section.as_bytes(),
                weld: weld.as_bytes(),
                rowid: row.try_get(2)?,
                inc: row.try_get(3)?,
                computed: row.try_get(4)?,
            };
            if !scan_row(&mut cur, &mut out, scanned, forces)? {
                return Ok(None);
            }
        }
        Ok(scan_end(cur, out))
    }
}

/// Columns of the scanned welds, in rowid order like [`load`].
fn assemble(s: Scanned) -> Population {
    let mut welds = s.welds;
    welds.sort_unstable_by_key(|w| w.rowid);
    let n = welds.len();
    let mut cols: Vec<SpeedColumn> = Vec::new();
    let mut index: HashMap<u64, usize> = HashMap::new();
    let mut inc = Vec::with_capacity(n);
    let mut pending = 0usize;
    let (mut nonlinear_line, mut nonlinear_any) = (0usize, 0usize);
    for (i, w) in welds.iter().enumerate() {
        inc.push(w.inc);
        pending += usize::from(w.pending);
        nonlinear_line += usize::from(w.nonlinear.line_speed);
        nonlinear_any += usize::from(w.nonlinear.any_speed);
        // Every weld stores the same speeds in the same order: try the next column first.
        let mut hint = 0usize;
        for &(speed, forward, force) in &s.forces[w.forces.clone()] {
            let key = speed.to_bits();
            let c = if cols.get(hint).is_some_and(|c| c.speed_kmh.to_bits() == key) {
                hint
            } else if let Some(&c) = index.get(&key) {
                c
            } else {
                index.insert(key, cols.len());
                cols.push(SpeedColumn {
                    speed_kmh: speed,
                    forward_kn: vec![None; n],
                    reverse_kn: vec![None; n],
                });
                cols.len() - 1
            };
            if forward {
                cols[c].forward_kn[i] = Some(force);
                hint = c;
            } else {
                cols[c].reverse_kn[i] = Some(force);
                hint = c + 1;
            }
        }
    }
    cols.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));
    Population {
        input: PopulationInput {
            inclinations_mrad: inc,
            speeds: cols,
        },
        measurement_rowids: welds.iter().map(|w| w.rowid).collect(),
        pending,
        stale: 0,
        pivoted: true,
        compact: true,
        nonlinear_welds: nonlinear_line,
        nonlinear_welds_any_speed: nonlinear_any,
    }
}

/// Statement stepping through the SQLite C API on a connection locked out of sqlx.
mod raw {
    use super::{
        filter_sql, scan_end, scan_row, Nonlinear, PopulationFilter, ScanRow, Scanned, StoreError,
    };
    use libsqlite3_sys as ffi;
    use sqlx::sqlite::LockedSqliteHandle;
    use std::ffi::{c_int, CStr};
    use std::ptr::NonNull;

    fn error(db: NonNull<ffi::sqlite3>, what: &str) -> StoreError {
        // SAFETY: `db` is the open handle of a locked connection; errmsg returns a
        // NUL-terminated string owned by SQLite, copied here before any other call.
        let msg = unsafe { CStr::from_ptr(ffi::sqlite3_errmsg(db.as_ptr())) }
            .to_string_lossy()
            .into_owned();
        StoreError::Db(sqlx::Error::Protocol(format!("sqlite {what}: {msg}")))
    }

    fn too_long(what: &str) -> StoreError {
        StoreError::Db(sqlx::Error::Protocol(format!("{what} too long for SQLite")))
    }

    /// A prepared statement, finalized on drop. Statements live only inside [`scan`], which
    /// holds the connection's lock (`&mut LockedSqliteHandle`) throughout.
    struct Stmt {
        db: NonNull<ffi::sqlite3>,
        stmt: NonNull<ffi::sqlite3_stmt>,
    }

    impl Stmt {
        fn prepare(
            db: NonNull<ffi::sqlite3>,
            sql: &str,
            binds: &[&str],
        ) -> Result<Self, StoreError> {
            let len = c_int::try_from(sql.len()).map_err(|_| too_long("statement"))?;
            let mut stmt = std::ptr::null_mut();
            // SAFETY: valid handle; `sql` is valid for `len` bytes during the call (SQLite
            // copies what it needs); `stmt` receives the new statement or null.
            let rc = unsafe {
                ffi::sqlite3_prepare_v2(
                    db.as_ptr(),
                    sql.as_ptr().cast(),
                    len,
                    &mut stmt,
                    std::ptr::null_mut(),
                )
            };
            let stmt = match NonNull::new(stmt) {
                Some(s) if rc == ffi::SQLITE_OK => s,
                Some(s) => {
                    // SAFETY: a statement SQLite returned, finalized once.
                    unsafe { ffi::sqlite3_finalize(s.as_ptr()) };
                    return Err(error(db, "prepare"));
                }
                None => return Err(error(db, "prepare")),
            };
            let s = Stmt { db, stmt };
            for (i, b) in binds.iter().enumerate() {
                let n = c_int::try_from(b.len()).map_err(|_| too_long("parameter"))?;
                let idx = c_int::try_from(i + 1).map_err(|_| too_long("parameter list"))?;
                // SAFETY: valid statement; SQLITE_TRANSIENT makes SQLite copy the bytes
                // before returning.
                let rc = unsafe {
                    ffi::sqlite3_bind_text(
                        s.stmt.as_ptr(),
                        idx,
                        b.as_ptr().cast(),
                        n,
                        ffi::SQLITE_TRANSIENT(),
                    )
                };
                if rc != ffi::SQLITE_OK {
                    return Err(error(db, "bind"));
                }
            }
            Ok(s)
        }

        /// Advances to the next row; false when done.
        fn step(&mut self) -> Result<bool, StoreError> {
            // SAFETY: valid statement of the locked connection.
            match unsafe { ffi::sqlite3_step(self.stmt.as_ptr()) } {
                ffi::SQLITE_ROW => Ok(true),
                ffi::SQLITE_DONE => Ok(false),
                _ => Err(error(self.db, "step")),
            }
        }

        /// Column `i` of the current row as bytes (TEXT or BLOB, empty for NULL), valid until
        /// the next `step` (which needs `&mut self`, so the borrow ends first).
        fn bytes(&self, i: c_int) -> &[u8] {
            // SAFETY: called after a SQLITE_ROW step; blob-then-bytes is the documented order;
            // the buffer is owned by the statement until the next step or finalize.
            unsafe {
                let p = ffi::sqlite3_column_blob(self.stmt.as_ptr(), i);
                let n = ffi::sqlite3_column_bytes(self.stmt.as_ptr(), i);
                match usize::try_from(n) {
                    Ok(n) if n > 0 && !p.is_null() => std::slice::from_raw_parts(p.cast::<u8>(), n),
                    _ => &[],
                }
            }
        }

        fn int64(&self, i: c_int) -> i64 {
            // SAFETY: called after a SQLITE_ROW step.
            unsafe { ffi::sqlite3_column_int64(self.stmt.as_ptr(), i) }
        }

        fn double(&self, i: c_int) -> f64 {
            // SAFETY: called after a SQLITE_ROW step.
            unsafe { ffi::sqlite3_column_double(self.stmt.as_ptr(), i) }
        }
    }

    impl Drop for Stmt {
        fn drop(&mut self) {
            // SAFETY: the statement is finalized exactly once, while the lock is held.
            unsafe { ffi::sqlite3_finalize(self.stmt.as_ptr()) };
        }
    }

    /// Scans the filtered population; `None` when a computed measurement has no compact form.
    /// The caller holds a read transaction on the locked connection.
    ///
    /// Both statements return rows in (section, weld, measured_at, measurement_id) order
    /// (the index's and the primary key's: no sort), and the compact rows are a subsequence of
    /// the measurements, so one cursor each suffices: a measurement has a compact form when it
    /// is the next compact row. Any disagreement between the two (not expected) shows as a
    /// computed measurement without one, hence the fallback, never a wrong answer.
    pub(super) fn scan(
        handle: &mut LockedSqliteHandle<'_>,
        f: &PopulationFilter,
    ) -> Result<Option<Scanned>, StoreError> {
        let db = handle.as_raw_handle();
        let (filter, binds) = filter_sql(f);
        const ORDER: &str = " ORDER BY section_id, weld_id, measured_at, measurement_id";
        let mut a = Stmt::prepare(
            db,
            &format!(
                "SELECT section_id, weld_id, measurement_id, rowid, max_abs_inclination_mrad, \
                 computed_at IS NOT NULL \
                 FROM measurements INDEXED BY measurements_latest{filter}{ORDER}"
            ),
            &binds,
        )?;
        let mut b = Stmt::prepare(
            db,
            &format!(
                "SELECT measurement_id, forces, nonlinear_line_speed, nonlinear_any_speed \
                 FROM measurement_forces{filter}{ORDER}"
            ),
            &binds,
        )?;
        let mut out = Scanned::default();
        let mut b_row = b.step()?;
        let mut cur = None;
        while a.step()? {
            let has_forces = b_row && b.bytes(0) == a.bytes(2);
            let forces = has_forces.then(|| {
                (
                    b.bytes(1),
                    Nonlinear {
                        line_speed: b.int64(2) != 0,
                        any_speed: b.int64(3) != 0,
                    },
                )
            });
            let row = ScanRow {
                section: a.bytes(0),
                weld: a.bytes(1),
                rowid: a.int64(3),
                inc: a.double(4),
                computed: a.int64(5) != 0,
            };
            if !scan_row(&mut cur, &mut out, row, forces)? {
                return Ok(None);
            }
            if has_forces {
                b_row = b.step()?;
            }
        }
        Ok(scan_end(cur, out))
    }
}
