//! Computed results: one row per (measurement, speed, direction), written by upsert.

use super::db::{on, push_in, Ex};
use super::StoreError;
use crate::analysis::{SpeedResult, WeldAnalysis};
use crate::model::{ContactModel, Direction};
use sqlx::QueryBuilder;
use std::collections::{HashMap, HashSet};

/// Rows per multi-row upsert (15 columns each).
const UPSERT_CHUNK: usize = 200;

/// The stored name of a direction (equal to its JSON form).
pub fn direction_str(d: Direction) -> &'static str {
    match d {
        Direction::Forward => "forward",
        Direction::Reverse => "reverse",
    }
}

/// Parses a stored or query-string direction.
pub fn parse_direction(s: &str) -> Option<Direction> {
    match s {
        "forward" => Some(Direction::Forward),
        "reverse" => Some(Direction::Reverse),
        _ => None,
    }
}

/// One computed measurement, ready to be written.
#[derive(Debug, Clone)]
pub struct Computed {
    /// The measurement.
    pub measurement_id: String,
    /// The section line speed the computation included (km/h).
    pub line_speed_kmh: f64,
    /// Geometry metrics and results.
    pub analysis: WeldAnalysis,
    /// Fingerprint of the model that computed them (`crate::analysis::model_fingerprint`),
    /// stored with them; `None` = unknown (stored NULL: stale once the section has one).
    pub model_fingerprint: Option<String>,
}

/// Measurements per multi-row compact-form upsert (2 bound values each).
const COMPACT_CHUNK: usize = 500;

/// Measurements per multi-row metrics update (7 bound values each).
const UPDATE_CHUNK: usize = 500;

/// Writes the results of computed measurements: deletes rows of speeds no longer in the
/// set, upserts the new ones and updates the measurements' metrics, all on `ex`
/// (the caller's transaction, which also records job completion). Set-based: a few
/// statements per few hundred measurements, not a few per measurement.
pub async fn write(
    ex: impl Into<Ex<'_>>,
    items: &[&Computed],
    computed_at: &str,
) -> Result<(), StoreError> {
    // Measurements computed at the same speeds (nearly always all of them) share one DELETE.
    let mut by_speeds: HashMap<Vec<u64>, Vec<&str>> = HashMap::new();
    for c in items {
        let mut speeds: Vec<u64> = c
            .analysis
            .results
            .iter()
            .map(|r| r.speed_kmh.to_bits())
            .collect();
        speeds.sort_unstable();
        speeds.dedup();
        by_speeds
            .entry(speeds)
            .or_default()
            .push(c.measurement_id.as_str());
    }
    let line_qis: Vec<Option<f64>> = items
        .iter()
        .map(|c| {
            c.analysis
                .results
                .iter()
                .find(|r| r.speed_kmh == c.line_speed_kmh)
                .map(|r| r.qi)
        })
        .collect();
    // One row per key, the last one given: what SQLite's row-by-row upsert keeps, where
    // PostgreSQL refuses a statement that touches a row twice.
    let mut seen = HashSet::new();
    let mut rows: Vec<(&str, &SpeedResult)> = items
        .iter()
        .rev()
        .flat_map(|c| {
            c.analysis
                .results
                .iter()
                .rev()
                .map(move |r| (c.measurement_id.as_str(), r))
        })
        .filter(|(id, r)| {
            seen.insert((
                *id,
                r.speed_kmh.to_bits(),
                r.direction == Direction::Forward,
            ))
        })
        .collect();
    rows.reverse();
    // The summaries of their welds (where they are the current measurement) follow, with
    // their fingerprint and stale flag.
    let ids: Vec<&str> = items.iter().map(|c| c.measurement_id.as_str()).collect();
    on!(ex, c => {
        for (speeds, ids) in &by_speeds {
            for ids in ids.chunks(UPDATE_CHUNK) {
                let mut qb = QueryBuilder::<Backend>::new("DELETE FROM results WHERE ");
                push_in(&mut qb, "measurement_id", ids.iter().copied());
                // No speeds: every row goes (PostgreSQL has no empty `NOT IN ()`).
                if !speeds.is_empty() {
                    push_in(
                        &mut qb,
                        " AND speed_kmh NOT",
                        speeds.iter().map(|s| f64::from_bits(*s)),
                    );
                }
                qb.build().execute(&mut *c).await?;
            }
        }
        for (chunk, line_qis) in items.chunks(UPDATE_CHUNK).zip(line_qis.chunks(UPDATE_CHUNK)) {
            let mut qb = QueryBuilder::<Backend>::new(
                "UPDATE measurements SET max_abs_inclination_mrad = v.column2, \
                 max_abs_inclination_25mm_mrad = v.column3, line_speed_kmh = v.column4, \
                 line_speed_qi = v.column5, computed_at = v.column6, model_fingerprint = v.column7 \
                 FROM (",
            );
            qb.push_values(chunk.iter().zip(line_qis), |mut b, (m, line_qi)| {
                b.push_bind(m.measurement_id.as_str())
                    .push_bind(m.analysis.max_abs_inclination_mrad)
                    .push_bind(m.analysis.max_abs_inclination_25mm_mrad)
                    .push_bind(m.line_speed_kmh)
                    .push_bind(*line_qi)
                    .push_bind(computed_at)
                    .push_bind(m.model_fingerprint.as_deref());
            });
            qb.push(") AS v WHERE measurements.measurement_id = v.column1");
            qb.build().execute(&mut *c).await?;
        }
        for chunk in rows.chunks(UPSERT_CHUNK) {
            let mut qb = QueryBuilder::<Backend>::new(
                "INSERT INTO results (measurement_id, speed_kmh, direction, max_force_kn, \
                 min_force_kn, max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, \
                 contact_loss, outside_linear_range, qi, contact_model, contact_loss_ms, \
                 computed_at) ",
            );
            qb.push_values(chunk, |mut b, (id, r)| {
                b.push_bind(*id)
                    .push_bind(r.speed_kmh)
                    .push_bind(direction_str(r.direction))
                    .push_bind(r.max_force_kn)
                    .push_bind(r.min_force_kn)
                    .push_bind(r.max_abs_force_kn)
                    .push_bind(r.time_of_max_ms)
                    .push_bind(r.position_of_max_mm)
                    .push_bind(r.daf)
                    .push_bind(i64::from(r.contact_loss))
                    .push_bind(i64::from(r.outside_linear_range))
                    .push_bind(r.qi)
                    .push_bind(r.contact_model.as_str())
                    .push_bind(r.contact_loss_ms)
                    .push_bind(computed_at);
            });
            qb.push(
                " ON CONFLICT (measurement_id, speed_kmh, direction) DO UPDATE SET \
                 max_force_kn = excluded.max_force_kn, min_force_kn = excluded.min_force_kn, \
                 max_abs_force_kn = excluded.max_abs_force_kn, \
                 time_of_max_ms = excluded.time_of_max_ms, \
                 position_of_max_mm = excluded.position_of_max_mm, daf = excluded.daf, \
                 contact_loss = excluded.contact_loss, \
                 outside_linear_range = excluded.outside_linear_range, \
                 qi = excluded.qi, contact_model = excluded.contact_model, \
                 contact_loss_ms = excluded.contact_loss_ms, computed_at = excluded.computed_at",
            );
            qb.build().execute(&mut *c).await?;
        }
        write_compact(&mut *c, items).await?;
        super::welds::refresh_measurements(&mut *c, &ids).await?;
    });
    Ok(())
}

/// The compact form of one measurement's results, as
/// [`super::population::write_compact_forces`] derives it from the stored rows: ordered by
/// speed, then forward before reverse.
pub fn compact_forces(c: &Computed) -> Vec<super::population::CompactForce> {
    let mut v: Vec<super::population::CompactForce> = c
        .analysis
        .results
        .iter()
        .map(|r| {
            (
                r.speed_kmh,
                r.direction == Direction::Forward,
                r.max_abs_force_kn,
            )
        })
        .collect();
    // `!forward`: false (forward) sorts first, as 'forward' < 'reverse' in SQL.
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then((!a.1).cmp(&!b.1)));
    v
}

/// Which results of one measurement were made with the nonlinear Hertz contact, as
/// [`super::population::write_compact_forces`] derives it from the stored rows.
pub fn nonlinear(c: &Computed) -> super::population::Nonlinear {
    let mut n = super::population::Nonlinear::default();
    for r in &c.analysis.results {
        n.add(
            r.contact_model == ContactModel::Hertz,
            r.speed_kmh == c.line_speed_kmh,
        );
    }
    n
}

/// Upserts the compact form of `items` from memory, on the transaction that has just
/// written their results. The same rows as [`super::population::write_compact_forces`]
/// writes by reading those results back (a test checks they agree), without the read: it
/// was a third of the commit time of a chunk of results.
async fn write_compact(ex: impl Into<Ex<'_>>, items: &[&Computed]) -> Result<(), StoreError> {
    // One upsert may not touch a row twice; the caller writes each measurement once, but
    // keep the guarantee local.
    let mut seen = HashSet::new();
    let blobs: Vec<(&str, Vec<u8>, super::population::Nonlinear)> = items
        .iter()
        .filter(|c| seen.insert(c.measurement_id.as_str()))
        .map(|c| {
            (
                c.measurement_id.as_str(),
                super::population::encode_forces(&compact_forces(c)),
                nonlinear(c),
            )
        })
        .collect();
    on!(ex, c => {
        for chunk in blobs.chunks(COMPACT_CHUNK) {
            super::population::upsert_compact_forces(&mut *c, chunk).await?;
        }
    });
    Ok(())
}

#[derive(sqlx::FromRow)]
struct ResultRow {
    speed_kmh: f64,
    direction: String,
    max_force_kn: f64,
    min_force_kn: f64,
    max_abs_force_kn: f64,
    time_of_max_ms: f64,
    position_of_max_mm: f64,
    daf: f64,
    /// 0/1 (BIGINT on PostgreSQL).
    contact_loss: i64,
    outside_linear_range: i64,
    qi: f64,
    contact_model: ContactModel,
    contact_loss_ms: f64,
}

/// The stored results of one measurement, by speed then forward before reverse.
pub async fn for_measurement(
    ex: impl Into<Ex<'_>>,
    measurement_id: &str,
) -> Result<Vec<SpeedResult>, StoreError> {
    let rows: Vec<ResultRow> = on!(ex, c => sqlx::query_as(
        "SELECT speed_kmh, direction, max_force_kn, min_force_kn, max_abs_force_kn, time_of_max_ms, \
         position_of_max_mm, daf, contact_loss, outside_linear_range, qi, contact_model, \
         contact_loss_ms FROM results WHERE measurement_id = $1 ORDER BY speed_kmh, direction",
    )
    .bind(measurement_id)
    .fetch_all(&mut *c)
    .await?);
    rows.into_iter()
        .map(|r| {
            let direction = parse_direction(&r.direction)
                .ok_or_else(|| StoreError::Corrupt(format!("direction '{}'", r.direction)))?;
            Ok(SpeedResult {
                speed_kmh: r.speed_kmh,
                direction,
                max_force_kn: r.max_force_kn,
                min_force_kn: r.min_force_kn,
                max_abs_force_kn: r.max_abs_force_kn,
                time_of_max_ms: r.time_of_max_ms,
                position_of_max_mm: r.position_of_max_mm,
                daf: r.daf,
                contact_loss: r.contact_loss != 0,
                outside_linear_range: r.outside_linear_range != 0,
                contact_model: r.contact_model,
                contact_loss_ms: r.contact_loss_ms,
                qi: r.qi,
            })
        })
        .collect()
}
