//! Track sections and their model parameters.

use super::db::{on, Ex};
use super::StoreError;
use crate::model::{ContactChoice, ModelParams, TrackParams, VehicleParams};
use crate::stats::LevelScheme;
use serde::{Deserialize, Serialize};

/// A stored track section (edge units; parameters SI with the unit in each field name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// The client's key.
    pub section_id: String,
    /// Human-readable name.
    pub name: String,
    /// Line speed (km/h); always computed besides the configured speeds.
    pub line_speed_kmh: f64,
    /// Rail preset name ("54E1", "60E1").
    pub rail: String,
    /// Effective vehicle parameters (SI).
    pub vehicle: VehicleParams,
    /// Effective track parameters (SI).
    pub track: TrackParams,
    /// The section's contact law (`linear`, `hertz`, `auto`); `None` = the service's default
    /// (`serve --contact`).
    pub contact_model: Option<ContactChoice>,
    /// The section's intervention levels; `None` = the service's default (`serve --qi-levels`).
    pub levels: Option<LevelScheme>,
    /// When the section was created (UTC RFC 3339).
    pub created_at: String,
    /// When it was last changed (UTC RFC 3339).
    pub updated_at: String,
}

impl Section {
    /// The model parameters of this section.
    pub fn params(&self) -> ModelParams {
        ModelParams {
            vehicle: self.vehicle,
            track: self.track,
        }
    }
}

#[derive(sqlx::FromRow)]
struct SectionRow {
    section_id: String,
    name: String,
    line_speed_kmh: f64,
    rail: String,
    vehicle: String,
    track: String,
    contact_model: Option<ContactChoice>,
    levels: Option<String>,
    created_at: String,
    updated_at: String,
}

impl TryFrom<SectionRow> for Section {
    type Error = StoreError;
    fn try_from(r: SectionRow) -> Result<Self, StoreError> {
        let vehicle = serde_json::from_str(&r.vehicle)
            .map_err(|e| StoreError::Corrupt(format!("section {} vehicle: {e}", r.section_id)))?;
        let track = serde_json::from_str(&r.track)
            .map_err(|e| StoreError::Corrupt(format!("section {} track: {e}", r.section_id)))?;
        let levels = r
            .levels
            .as_deref()
            .map(serde_json::from_str)
            .transpose()
            .map_err(|e| StoreError::Corrupt(format!("section {} levels: {e}", r.section_id)))?;
        Ok(Section {
            section_id: r.section_id,
            name: r.name,
            line_speed_kmh: r.line_speed_kmh,
            rail: r.rail,
            vehicle,
            track,
            contact_model: r.contact_model,
            levels,
            created_at: r.created_at,
            updated_at: r.updated_at,
        })
    }
}

const COLUMNS: &str =
    "section_id, name, line_speed_kmh, rail, vehicle, track, contact_model, levels, created_at, \
     updated_at";

fn json(v: &impl Serialize) -> Result<String, StoreError> {
    serde_json::to_string(v).map_err(|e| StoreError::Corrupt(e.to_string()))
}

/// A section's columns stored as JSON.
struct Encoded {
    vehicle: String,
    track: String,
    levels: Option<String>,
}

impl Encoded {
    fn of(s: &Section) -> Result<Encoded, StoreError> {
        Ok(Encoded {
            vehicle: json(&s.vehicle)?,
            track: json(&s.track)?,
            levels: s.levels.as_ref().map(json).transpose()?,
        })
    }
}

type Query<'q, DB> = sqlx::query::Query<'q, DB, <DB as sqlx::Database>::Arguments<'q>>;

/// Binds what `insert` and `update` both write, in this order: name, line speed, rail,
/// vehicle, track, contact model, levels.
fn bind_fields<'q, DB: sqlx::Database>(
    q: Query<'q, DB>,
    s: &'q Section,
    e: &'q Encoded,
) -> Query<'q, DB>
where
    String: sqlx::Encode<'q, DB> + sqlx::Type<DB>,
    f64: sqlx::Encode<'q, DB> + sqlx::Type<DB>,
    Option<&'q str>: sqlx::Encode<'q, DB> + sqlx::Type<DB>,
    Option<String>: sqlx::Encode<'q, DB> + sqlx::Type<DB>,
{
    let contact_model: Option<&'q str> = s.contact_model.map(ContactChoice::as_str);
    q.bind(&s.name)
        .bind(s.line_speed_kmh)
        .bind(&s.rail)
        .bind(&e.vehicle)
        .bind(&e.track)
        .bind(contact_model)
        .bind(&e.levels)
}

/// Inserts a new section; `false` when the id is taken.
pub async fn insert(ex: impl Into<Ex<'_>>, s: &Section) -> Result<bool, StoreError> {
    let e = Encoded::of(s)?;
    let r = on!(ex, c => bind_fields(
        sqlx::query(
            "INSERT INTO sections (section_id, name, line_speed_kmh, rail, vehicle, track, contact_model,
                               levels, created_at, updated_at)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) ON CONFLICT (section_id) DO NOTHING",
        )
        .bind(&s.section_id),
        s,
        &e,
    )
    .bind(&s.created_at)
    .bind(&s.updated_at)
    .execute(&mut *c)
    .await?
    .rows_affected());
    Ok(r == 1)
}

/// Rewrites a section's mutable fields, on the caller's transaction; when the line speed
/// changes, the line-speed summaries of its welds follow in it (empty until the
/// re-computation writes results at the new speed).
pub async fn update(ex: impl Into<Ex<'_>>, s: &Section) -> Result<(), StoreError> {
    let e = Encoded::of(s)?;
    on!(ex, c => {
        bind_fields(
            sqlx::query(
                "UPDATE sections SET name = $1, line_speed_kmh = $2, rail = $3, vehicle = $4,
                    track = $5, contact_model = $6, levels = $7, updated_at = $8
             WHERE section_id = $9",
            ),
            s,
            &e,
        )
        .bind(&s.updated_at)
        .bind(&s.section_id)
        .execute(&mut *c)
        .await?;
        super::welds::refresh_line_speed(&mut *c, &s.section_id).await?;
    });
    Ok(())
}

/// One section by id.
pub async fn get(ex: impl Into<Ex<'_>>, section_id: &str) -> Result<Option<Section>, StoreError> {
    let row: Option<SectionRow> = on!(ex, c => sqlx::query_as(&format!(
        "SELECT {COLUMNS} FROM sections WHERE section_id = $1"
    ))
    .bind(section_id)
    .fetch_optional(&mut *c)
    .await?);
    row.map(Section::try_from).transpose()
}

/// Sections in id order, `limit` from `offset`.
pub async fn list(
    ex: impl Into<Ex<'_>>,
    limit: i64,
    offset: i64,
) -> Result<Vec<Section>, StoreError> {
    let rows: Vec<SectionRow> = on!(ex, c => sqlx::query_as(&format!(
        "SELECT {COLUMNS} FROM sections ORDER BY section_id LIMIT $1 OFFSET $2"
    ))
    .bind(limit)
    .bind(offset)
    .fetch_all(&mut *c)
    .await?);
    rows.into_iter().map(Section::try_from).collect()
}

/// Counts of a section's stored measurements and distinct welds.
pub async fn counts(ex: impl Into<Ex<'_>>, section_id: &str) -> Result<(i64, i64), StoreError> {
    let (m, w): (i64, i64) = on!(ex, c => sqlx::query_as(
        "SELECT COUNT(*), COUNT(DISTINCT weld_id) FROM measurements WHERE section_id = $1",
    )
    .bind(section_id)
    .fetch_one(&mut *c)
    .await?);
    Ok((m, w))
}
