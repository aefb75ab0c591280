//! The maintenance list: one row per weld of a section (its latest measurement), with the
//! results at one speed, filtered, sorted worst first and paginated.

use super::StoreError;
use serde::Serialize;
use sqlx::SqlitePool;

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
    /// When the results were computed; null while queued.
    pub computed_at: Option<String>,
}

/// One page of the weld list.
pub async fn list(pool: &SqlitePool, q: &WeldQuery) -> Result<Vec<WeldRow>, StoreError> {
    let (key, desc) = q.sort;
    let sql = format!(
        "WITH latest AS (
            SELECT measurement_id, weld_id, measured_at, position_km, rail_side,
                   max_abs_inclination_25mm_mrad, computed_at,
                   COUNT(*) OVER (PARTITION BY weld_id) AS measurement_count,
                   ROW_NUMBER() OVER (PARTITION BY weld_id ORDER BY measured_at DESC, measurement_id DESC) AS rn
            FROM measurements WHERE section_id = ?1
        ), rows AS (
            SELECT l.weld_id, l.measurement_id, l.measured_at, l.position_km, l.rail_side,
                   l.measurement_count, l.max_abs_inclination_25mm_mrad, l.computed_at,
                   MAX(r.max_abs_force_kn) AS max_abs_force_kn, MAX(r.daf) AS daf, MAX(r.qi) AS qi,
                   MAX(r.contact_loss) AS contact_loss
            FROM latest l
            LEFT JOIN results r ON r.measurement_id = l.measurement_id AND r.speed_kmh = ?2
            WHERE l.rn = 1
            GROUP BY l.measurement_id
        )
        SELECT * FROM rows
        WHERE (?3 IS NULL OR qi > ?3) AND (?4 IS NULL OR max_abs_force_kn > ?4)
          AND (?5 IS NULL OR contact_loss = ?5)
        ORDER BY {col} {dir} NULLS LAST, weld_id ASC
        LIMIT ?6 OFFSET ?7",
        col = key.column(),
        dir = if desc { "DESC" } else { "ASC" },
    );
    Ok(sqlx::query_as(&sql)
        .bind(&q.section_id)
        .bind(q.speed_kmh)
        .bind(q.qi_gt)
        .bind(q.force_gt_kn)
        .bind(q.contact_loss)
        .bind(q.limit)
        .bind(q.offset)
        .fetch_all(pool)
        .await?)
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
