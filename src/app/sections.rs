//! The section use cases: create, read and change a track section. A change of its
//! parameters, contact law or line speed re-queues the computation of every measurement of the
//! section.

use super::validate::{check_id, check_label, check_range, clip};
use super::{AppError, AppState, FieldError};
use crate::analysis::{MAX_SPEED_KMH, MIN_SPEED_KMH};
use crate::geometry::Profile;
use crate::jobs::ComputeError;
use crate::model::{
    ContactChoice, ModelParams, RailPreset, TrackParams, TrackPreset, VehicleParams,
};
use crate::stats::{LevelBasis, LevelCounts, LevelScheme};
use crate::store::queue::{self, JobKind};
use crate::store::sections::{self, Section};
use crate::store::{begin_write, measurements, now_text};
use serde::{Deserialize, Serialize};

/// Overrides of single track parameters (SI, unit in the name).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackOverrides {
    /// Rail bending stiffness EI (N·m²).
    pub bending_stiffness_n_m2: Option<f64>,
    /// Rail mass per metre (kg/m).
    pub rail_mass_kg_per_m: Option<f64>,
    /// Support stiffness per metre of rail (N/m²); the rail pad's on a two-layer support.
    pub support_stiffness_n_per_m2: Option<f64>,
    /// Support viscous damping per metre of rail (N·s/m²); the pad's on a two-layer support.
    pub support_damping_n_s_per_m2: Option<f64>,
    /// Sleeper mass per metre of rail (kg/m); > 0 makes the support two-layer.
    pub sleeper_mass_kg_per_m: Option<f64>,
    /// Ballast stiffness per metre of rail (N/m²), two-layer only.
    pub ballast_stiffness_n_per_m2: Option<f64>,
    /// Ballast viscous damping per metre of rail (N·s/m²), two-layer only.
    pub ballast_damping_n_s_per_m2: Option<f64>,
    /// Support model preset (`paper`, `ballasted-concrete`, `slab`): sets every support field
    /// (the rail's stay); the single fields of the same object apply on top.
    pub preset: Option<String>,
}

/// Overrides of single vehicle parameters (SI, unit in the name).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleOverrides {
    /// Static wheel load Q (N).
    pub wheel_load_n: Option<f64>,
    /// Wheel radius (m).
    pub wheel_radius_m: Option<f64>,
    /// Railhead radius (m).
    pub railhead_radius_m: Option<f64>,
    /// Unsprung wheel mass (kg).
    pub wheel_mass_kg: Option<f64>,
    /// Primary suspension stiffness (N/m).
    pub primary_stiffness_n_per_m: Option<f64>,
    /// Linearised Hertz stiffness k_H (N/m); absent = from Eq. 36.
    pub hertz_stiffness_n_per_m: Option<f64>,
}

fn apply_track(t: &mut TrackParams, o: &TrackOverrides) -> Result<(), AppError> {
    if let Some(name) = &o.preset {
        let preset: TrackPreset = name.parse().map_err(|_| {
            AppError::invalid_field(
                "track.preset",
                format!(
                    "unknown track preset '{}' (known: {})",
                    clip(name),
                    TrackPreset::NAMES.join(", ")
                ),
            )
        })?;
        *t = preset.apply(*t);
    }
    if let Some(v) = o.bending_stiffness_n_m2 {
        t.bending_stiffness_n_m2 = v;
    }
    if let Some(v) = o.rail_mass_kg_per_m {
        t.rail_mass_kg_per_m = v;
    }
    if let Some(v) = o.support_stiffness_n_per_m2 {
        t.support_stiffness_n_per_m2 = v;
    }
    if let Some(v) = o.support_damping_n_s_per_m2 {
        t.support_damping_n_s_per_m2 = v;
    }
    if let Some(v) = o.sleeper_mass_kg_per_m {
        t.sleeper_mass_kg_per_m = v;
    }
    if let Some(v) = o.ballast_stiffness_n_per_m2 {
        t.ballast_stiffness_n_per_m2 = v;
    }
    if let Some(v) = o.ballast_damping_n_s_per_m2 {
        t.ballast_damping_n_s_per_m2 = v;
    }
    Ok(())
}

fn apply_vehicle(p: &mut VehicleParams, o: &VehicleOverrides) {
    if let Some(v) = o.wheel_load_n {
        p.wheel_load_n = v;
    }
    if let Some(v) = o.wheel_radius_m {
        p.wheel_radius_m = v;
    }
    if let Some(v) = o.railhead_radius_m {
        p.railhead_radius_m = v;
    }
    if let Some(v) = o.wheel_mass_kg {
        p.wheel_mass_kg = v;
    }
    if let Some(v) = o.primary_stiffness_n_per_m {
        p.primary_stiffness_n_per_m = v;
    }
    if o.hertz_stiffness_n_per_m.is_some() {
        p.hertz_stiffness_n_per_m = o.hertz_stiffness_n_per_m;
    }
}

/// Body of `POST /api/v1/sections`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionCreate {
    /// Section id.
    pub section_id: String,
    /// Name.
    pub name: String,
    /// Line speed (km/h).
    pub line_speed_kmh: f64,
    /// Rail preset (54E1, 60E1); default 54E1.
    #[serde(default)]
    pub rail: Option<String>,
    /// Track parameters overriding the preset's.
    #[serde(default)]
    pub track: Option<TrackOverrides>,
    /// Vehicle parameters overriding Table 1's.
    #[serde(default)]
    pub vehicle: Option<VehicleOverrides>,
    /// Contact law `linear`, `hertz` or `auto`; absent or null = the service's default.
    /// Any JSON value is taken here so that a wrong one is a 422 naming this field.
    #[serde(default, deserialize_with = "present")]
    pub contact_model: Option<serde_json::Value>,
    /// Intervention levels `{"basis": "qi"|"daf", "alert", "intervention", "immediate"}`
    /// (thresholds left out keep the basis's defaults); absent or null = the service's default.
    #[serde(default, deserialize_with = "present")]
    pub levels: Option<serde_json::Value>,
}

/// A field that is present in the body, even as `null` (`Some(Value::Null)`), told from an
/// absent one (`None`, by `#[serde(default)]`).
fn present<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<serde_json::Value>, D::Error> {
    serde_json::Value::deserialize(d).map(Some)
}

/// The contact choice a body's `contact_model` names: `Ok(None)` for null (the service's
/// default); the reason for the field's 422 for anything but `linear`, `hertz`, `auto`.
fn parse_contact(v: &serde_json::Value) -> Result<Option<ContactChoice>, String> {
    let known = ContactChoice::NAMES.join(", ");
    match v {
        serde_json::Value::Null => Ok(None),
        serde_json::Value::String(name) => name
            .parse()
            .map(Some)
            .map_err(|_| format!("unknown contact model '{}' (known: {known})", clip(name))),
        other => Err(format!(
            "must be one of {known} or null, not {}",
            clip(&other.to_string())
        )),
    }
}

/// Body of `PATCH /api/v1/sections/{section_id}`: every field optional.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionPatch {
    /// New name.
    #[serde(default)]
    pub name: Option<String>,
    /// New line speed (km/h).
    #[serde(default)]
    pub line_speed_kmh: Option<f64>,
    /// New rail preset (resets the track to it; `track` applies on top).
    #[serde(default)]
    pub rail: Option<String>,
    /// Track parameters to change.
    #[serde(default)]
    pub track: Option<TrackOverrides>,
    /// Vehicle parameters to change.
    #[serde(default)]
    pub vehicle: Option<VehicleOverrides>,
    /// New contact law `linear`, `hertz` or `auto`; null = back to the service's default;
    /// absent = unchanged.
    #[serde(default, deserialize_with = "present")]
    pub contact_model: Option<serde_json::Value>,
    /// New intervention levels (as in the create body); null = back to the service's default;
    /// absent = unchanged. Levels are read from stored results, so a change recomputes nothing.
    #[serde(default, deserialize_with = "present")]
    pub levels: Option<serde_json::Value>,
}

/// The levels a body's `levels` names: `Ok(None)` for null (the service's default); the
/// reason for the field's 422 otherwise.
fn parse_levels(v: &serde_json::Value) -> Result<Option<LevelScheme>, String> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Body {
        #[serde(default)]
        basis: Option<LevelBasis>,
        alert: Option<f64>,
        intervention: Option<f64>,
        immediate: Option<f64>,
    }
    if v.is_null() {
        return Ok(None);
    }
    let b: Body = serde_json::from_value(v.clone()).map_err(|e| {
        format!(
            "must be null or {{\"basis\": \"qi\"|\"daf\", \"alert\", \"intervention\", \"immediate\"}}: {}",
            clip(&e.to_string())
        )
    })?;
    let mut scheme = LevelScheme::defaults(b.basis.unwrap_or(LevelBasis::Qi));
    scheme.alert = b.alert.unwrap_or(scheme.alert);
    scheme.intervention = b.intervention.unwrap_or(scheme.intervention);
    scheme.immediate = b.immediate.unwrap_or(scheme.immediate);
    scheme.validated().map(Some).map_err(|e| e.to_string())
}

/// A section with its stored counts.
#[derive(Debug, Serialize)]
pub struct SectionDetail {
    /// The section.
    #[serde(flatten)]
    pub section: Section,
    /// Stored measurements.
    pub measurement_count: i64,
    /// Distinct welds.
    pub weld_count: i64,
    /// The levels its welds are judged by: its own `levels`, or the service's default.
    pub effective_levels: LevelScheme,
    /// Its welds per level at the line speed (latest measurements; not yet computed: none).
    pub welds_per_level: LevelCounts,
}

/// A changed section and the re-computation it queued, if any.
#[derive(Debug, Serialize)]
pub struct SectionPatched {
    /// The section.
    #[serde(flatten)]
    pub section: Section,
    /// The job recomputing every measurement, when the change needs one.
    pub recompute_job_id: Option<String>,
}

fn parse_rail(rail: &str) -> Result<RailPreset, AppError> {
    rail.parse::<RailPreset>().map_err(|_| {
        AppError::invalid_field(
            "rail",
            format!("unknown rail '{}' (known: 54E1, 60E1)", clip(rail)),
        )
    })
}

/// Plausible ranges of every parameter (SI): wide enough for any railway, narrow enough to
/// reject typing errors such as a wheel load in kN or an absurd 1e300.
/// Support-layer fields may be 0 (no damping, no sleeper layer).
const PARAM_RANGES: [(&str, f64, f64); 13] = [
    ("wheel_load_n", 1e3, 1e6),
    ("wheel_radius_m", 0.1, 2.0),
    ("railhead_radius_m", 0.05, 5.0),
    ("wheel_mass_kg", 10.0, 1e5),
    ("primary_stiffness_n_per_m", 1e3, 1e10),
    ("hertz_stiffness_n_per_m", 1e7, 1e12),
    ("bending_stiffness_n_m2", 1e4, 1e9),
    ("rail_mass_kg_per_m", 5.0, 500.0),
    ("support_stiffness_n_per_m2", 1e5, 1e11),
    ("support_damping_n_s_per_m2", 0.0, 1e8),
    ("sleeper_mass_kg_per_m", 0.0, 5e3),
    ("ballast_stiffness_n_per_m2", 0.0, 1e11),
    ("ballast_damping_n_s_per_m2", 0.0, 1e8),
];

fn check_ranges(p: &ModelParams) -> Vec<FieldError> {
    let v = &p.vehicle;
    let t = &p.track;
    let values = [
        ("vehicle.wheel_load_n", Some(v.wheel_load_n)),
        ("vehicle.wheel_radius_m", Some(v.wheel_radius_m)),
        ("vehicle.railhead_radius_m", Some(v.railhead_radius_m)),
        ("vehicle.wheel_mass_kg", Some(v.wheel_mass_kg)),
        (
            "vehicle.primary_stiffness_n_per_m",
            Some(v.primary_stiffness_n_per_m),
        ),
        ("vehicle.hertz_stiffness_n_per_m", v.hertz_stiffness_n_per_m),
        (
            "track.bending_stiffness_n_m2",
            Some(t.bending_stiffness_n_m2),
        ),
        ("track.rail_mass_kg_per_m", Some(t.rail_mass_kg_per_m)),
        (
            "track.support_stiffness_n_per_m2",
            Some(t.support_stiffness_n_per_m2),
        ),
        (
            "track.support_damping_n_s_per_m2",
            Some(t.support_damping_n_s_per_m2),
        ),
        ("track.sleeper_mass_kg_per_m", Some(t.sleeper_mass_kg_per_m)),
        (
            "track.ballast_stiffness_n_per_m2",
            Some(t.ballast_stiffness_n_per_m2),
        ),
        (
            "track.ballast_damping_n_s_per_m2",
            Some(t.ballast_damping_n_s_per_m2),
        ),
    ];
    values
        .iter()
        .zip(PARAM_RANGES)
        .filter_map(|((field, value), (_, lo, hi))| {
            let value = (*value)?;
            check_range(value, lo, hi)
                .err()
                .map(|e| FieldError::field(*field, e))
        })
        .collect()
}

/// Checks the parameters and that the model computes with them and the section's contact law
/// `contact` (a short trial weld), so a section never holds parameters its measurements cannot
/// be computed with.
async fn check_params(
    state: &AppState,
    params: ModelParams,
    contact: Option<ContactChoice>,
    line_speed_kmh: f64,
) -> Result<(), AppError> {
    let errors = check_ranges(&params);
    if !errors.is_empty() {
        return Err(AppError::unprocessable(
            "model parameters out of range",
            errors,
        ));
    }
    params.validate().map_err(|e| {
        AppError::unprocessable(
            format!("parameters: {e}"),
            vec![FieldError::field("track/vehicle", e.to_string())],
        )
    })?;
    let trial = state
        .compute
        .run(move |c| {
            let z: Vec<f64> = (0..121)
                .map(|i| if (55..65).contains(&i) { -0.1 } else { 0.0 })
                .collect();
            let profile = Profile::from_heights(5.0, z).map_err(|e| e.to_string())?;
            c.analyze_with(&params, &c.config_for(contact), &profile, &[line_speed_kmh])
                .map(|_| ())
                .map_err(|e| e.to_string())
        })
        .await;
    // A panic of the trial (caught on the pool) comes from these parameters: refuse them.
    let trial = match trial {
        Ok(r) => r,
        Err(ComputeError::Panicked(msg)) => Err(msg),
        Err(e) => return Err(AppError::internal(e.to_string())),
    };
    trial.map_err(|e| {
        AppError::unprocessable(
            format!("the model cannot compute with these parameters: {e}"),
            vec![FieldError::field("track/vehicle", e)],
        )
    })
}

fn check_line_speed(v: f64) -> Result<(), AppError> {
    check_range(v, MIN_SPEED_KMH, MAX_SPEED_KMH)
        .map_err(|e| AppError::invalid_field("line_speed_kmh", e))
}

/// Creates a section: checks every field, the parameters and that the model computes with
/// them; a section id already taken is a conflict.
pub async fn create(state: &AppState, body: SectionCreate) -> Result<Section, AppError> {
    let mut errors = Vec::new();
    if let Err(e) = check_id(&body.section_id) {
        errors.push(FieldError::field("section_id", e));
    }
    if let Err(e) = check_label(&body.name, 200) {
        errors.push(FieldError::field("name", e));
    }
    if let Err(e) = check_range(body.line_speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH) {
        errors.push(FieldError::field("line_speed_kmh", e));
    }
    let contact_model = match body.contact_model.as_ref().map(parse_contact).transpose() {
        Ok(c) => c.flatten(),
        Err(e) => {
            errors.push(FieldError::field("contact_model", e));
            None
        }
    };
    let levels = match body.levels.as_ref().map(parse_levels).transpose() {
        Ok(l) => l.flatten(),
        Err(e) => {
            errors.push(FieldError::field("levels", e));
            None
        }
    };
    let rail = match body.rail.as_deref().map(parse_rail).transpose() {
        Ok(r) => r.unwrap_or_default(),
        Err(_) => {
            errors.push(FieldError::field(
                "rail",
                format!(
                    "unknown rail '{}' (known: 54E1, 60E1)",
                    clip(body.rail.as_deref().unwrap_or_default())
                ),
            ));
            RailPreset::default()
        }
    };
    if !errors.is_empty() {
        return Err(AppError::unprocessable("the section is invalid", errors));
    }
    let mut params = ModelParams::with_rail(rail);
    if let Some(t) = &body.track {
        apply_track(&mut params.track, t)?;
    }
    if let Some(v) = &body.vehicle {
        apply_vehicle(&mut params.vehicle, v);
    }
    check_params(state, params, contact_model, body.line_speed_kmh).await?;
    let now = now_text();
    let section = Section {
        section_id: body.section_id,
        name: body.name,
        line_speed_kmh: body.line_speed_kmh,
        rail: rail.as_str().to_string(),
        vehicle: params.vehicle,
        track: params.track,
        contact_model,
        levels,
        created_at: now.clone(),
        updated_at: now,
    };
    // The row and the fingerprint its results will have, in one transaction: a section
    // never exists without its expected model (its results would not be judged stale).
    let fingerprint =
        super::staleness::expected_fingerprint(state, &section.params(), section.contact_model);
    let mut tx = begin_write(&state.db).await?;
    if !sections::insert(&mut tx, &section).await? {
        tx.rollback().await?;
        return Err(AppError::conflict(
            format!("section '{}' already exists", section.section_id),
            vec![FieldError::field("section_id", "already exists")],
        ));
    }
    crate::store::staleness::set_section_fingerprint(&mut tx, &section.section_id, &fingerprint)
        .await?;
    tx.commit().await?;
    Ok(section)
}

/// A section with its counts of measurements and welds.
pub async fn detail(state: &AppState, section_id: &str) -> Result<SectionDetail, AppError> {
    let section = sections::get(&state.db, section_id).await?.ok_or_else(|| {
        AppError::not_found(format!("section '{}' does not exist", clip(section_id)))
    })?;
    let (measurement_count, weld_count) = sections::counts(&state.db, section_id).await?;
    Ok(SectionDetail {
        effective_levels: state.levels_of(&section),
        welds_per_level: super::maintenance::level_counts(state, &section).await?,
        section,
        measurement_count,
        weld_count,
    })
}

/// Changes a section; a change of its parameters, contact law or line speed re-queues the
/// computation of every measurement of the section (the recompute job, in the same
/// transaction).
pub async fn patch(
    state: &AppState,
    section_id: &str,
    body: SectionPatch,
) -> Result<SectionPatched, AppError> {
    let original = sections::get(&state.db, section_id).await?.ok_or_else(|| {
        AppError::not_found(format!("section '{}' does not exist", clip(section_id)))
    })?;
    let mut section = original.clone();
    // The contact law the section computes with: its own, or the service's default. Choosing
    // explicitly the law it already follows changes no result, so it queues nothing.
    let effective = |c: Option<ContactChoice>| c.unwrap_or(state.compute.config.contact);
    let before = (
        section.params(),
        effective(section.contact_model),
        section.line_speed_kmh,
    );
    if let Some(name) = &body.name {
        check_label(name, 200).map_err(|e| AppError::invalid_field("name", e))?;
        section.name = name.clone();
    }
    if let Some(v) = body.line_speed_kmh {
        check_line_speed(v)?;
        section.line_speed_kmh = v;
    }
    if let Some(v) = &body.contact_model {
        section.contact_model =
            parse_contact(v).map_err(|e| AppError::invalid_field("contact_model", e))?;
    }
    if let Some(v) = &body.levels {
        section.levels = parse_levels(v).map_err(|e| AppError::invalid_field("levels", e))?;
    }
    let mut params = section.params();
    if let Some(rail) = &body.rail {
        // A new rail resets the track to that preset; track overrides in the same body apply on top.
        let preset = parse_rail(rail)?;
        params.track = preset.track();
        section.rail = preset.as_str().to_string();
    }
    if let Some(t) = &body.track {
        apply_track(&mut params.track, t)?;
    }
    if let Some(v) = &body.vehicle {
        apply_vehicle(&mut params.vehicle, v);
    }
    // A new contact law changes the results as a new parameter does: the same recompute.
    let changed = (
        params,
        effective(section.contact_model),
        section.line_speed_kmh,
    ) != before;
    if changed {
        check_params(state, params, section.contact_model, section.line_speed_kmh).await?;
    }
    section.vehicle = params.vehicle;
    section.track = params.track;
    section.updated_at = now_text();
    let mut tx = begin_write(&state.db).await?;
    // The change was computed from `original` outside the write lock (the trial computation
    // must not hold it): if another PATCH committed meanwhile, refuse rather than lose it.
    if sections::get(&mut tx, section_id).await?.as_ref() != Some(&original) {
        tx.rollback().await?;
        return Err(AppError::conflict(
            format!(
                "section '{}' was changed by another request meanwhile; nothing was changed, retry",
                clip(section_id)
            ),
            vec![],
        ));
    }
    sections::update(&mut tx, &section).await?;
    // New parameters, new expected model: the section's results are stale (the API says so)
    // until the recompute job below has written them again.
    let fingerprint =
        super::staleness::expected_fingerprint(state, &section.params(), section.contact_model);
    crate::store::staleness::set_section_fingerprint(&mut tx, section_id, &fingerprint).await?;
    let mut recompute_job_id = None;
    if changed {
        let ids = measurements::ids_of_section(&mut tx, section_id).await?;
        if !ids.is_empty() {
            let refs: Vec<&str> = ids.iter().map(String::as_str).collect();
            recompute_job_id =
                Some(queue::create_job(&mut tx, JobKind::Recompute, section_id, &refs).await?);
        }
    }
    tx.commit().await?;
    if recompute_job_id.is_some() {
        state.queue_notify.notify_waiters();
    }
    Ok(SectionPatched {
        section,
        recompute_job_id,
    })
}
