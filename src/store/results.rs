//! Computed results: one row per (measurement, speed, direction), written by upsert.

use super::StoreError;
use crate::analysis::{SpeedResult, WeldAnalysis};
use crate::model::Direction;
use sqlx::{QueryBuilder, Sqlite, SqliteConnection};

/// Rows per multi-row upsert (13 columns each).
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
}

/// Writes the results of computed measurements: deletes rows of speeds no longer in the
/// set, upserts the new ones and updates the measurements' metrics, all on `conn`
/// (the caller's transaction, which also records job completion).
pub async fn write(
    conn: &mut SqliteConnection,
    items: &[&Computed],
    computed_at: &str,
) -> Result<(), StoreError> {
    for c in items {
        let mut speeds: Vec<f64> = c.analysis.results.iter().map(|r| r.speed_kmh).collect();
        speeds.dedup();
        let mut qb = QueryBuilder::<Sqlite>::new("DELETE FROM results WHERE measurement_id = ");
        qb.push_bind(c.measurement_id.as_str());
        qb.push(" AND speed_kmh NOT IN (");
        let mut sep = qb.separated(", ");
        for s in &speeds {
            sep.push_bind(*s);
        }
        qb.push(")");
        qb.build().execute(&mut *conn).await?;

        let line_qi = c
            .analysis
            .results
            .iter()
            .find(|r| r.speed_kmh == c.line_speed_kmh)
            .map(|r| r.qi);
        sqlx::query(
            "UPDATE measurements SET max_abs_inclination_mrad = ?, max_abs_inclination_25mm_mrad = ?, \
             line_speed_kmh = ?, line_speed_qi = ?, computed_at = ? WHERE measurement_id = ?",
        )
        .bind(c.analysis.max_abs_inclination_mrad)
        .bind(c.analysis.max_abs_inclination_25mm_mrad)
        .bind(c.line_speed_kmh)
        .bind(line_qi)
        .bind(computed_at)
        .bind(c.measurement_id.as_str())
        .execute(&mut *conn)
        .await?;
    }
    let rows: Vec<(&str, &SpeedResult)> = items
        .iter()
        .flat_map(|c| {
            c.analysis
                .results
                .iter()
                .map(move |r| (c.measurement_id.as_str(), r))
        })
        .collect();
    for chunk in rows.chunks(UPSERT_CHUNK) {
        let mut qb = QueryBuilder::<Sqlite>::new(
            "INSERT INTO results (measurement_id, speed_kmh, direction, max_force_kn, min_force_kn, \
             max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, contact_loss, \
             outside_linear_range, qi, computed_at) ",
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
                .push_bind(r.contact_loss)
                .push_bind(r.outside_linear_range)
                .push_bind(r.qi)
                .push_bind(computed_at);
        });
        qb.push(
            " ON CONFLICT (measurement_id, speed_kmh, direction) DO UPDATE SET \
             max_force_kn = excluded.max_force_kn, min_force_kn = excluded.min_force_kn, \
             max_abs_force_kn = excluded.max_abs_force_kn, time_of_max_ms = excluded.time_of_max_ms, \
             position_of_max_mm = excluded.position_of_max_mm, daf = excluded.daf, \
             contact_loss = excluded.contact_loss, outside_linear_range = excluded.outside_linear_range, \
             qi = excluded.qi, computed_at = excluded.computed_at",
        );
        qb.build().execute(&mut *conn).await?;
    }
    super::population::write_compact_forces(conn, items.iter().map(|c| c.measurement_id.as_str()))
        .await?;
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
    contact_loss: bool,
    outside_linear_range: bool,
    qi: f64,
}

/// The stored results of one measurement, by speed then forward before reverse.
pub async fn for_measurement<'e, E: sqlx::Executor<'e, Database = Sqlite>>(
    db: E,
    measurement_id: &str,
) -> Result<Vec<SpeedResult>, StoreError> {
    let rows: Vec<ResultRow> = sqlx::query_as(
        "SELECT speed_kmh, direction, max_force_kn, min_force_kn, max_abs_force_kn, time_of_max_ms, \
         position_of_max_mm, daf, contact_loss, outside_linear_range, qi \
         FROM results WHERE measurement_id = ? ORDER BY speed_kmh, direction",
    )
    .bind(measurement_id)
    .fetch_all(db)
    .await?;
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
                contact_loss: r.contact_loss,
                outside_linear_range: r.outside_linear_range,
                qi: r.qi,
            })
        })
        .collect()
}
