//! Synthetic populations for benchmarks: sections of any size filled through the store.
#![allow(dead_code)]

use weldforce::analysis::{SpeedResult, WeldAnalysis};
use weldforce::model::{Direction, TrackParams, VehicleParams};
use weldforce::store::measurements::{self, NewMeasurement};
use weldforce::store::results::{self, Computed};
use weldforce::store::sections::{self, Section};

/// A small fixed-seed generator (no dependency).
pub struct Rng(pub u64);
impl Rng {
    /// The next uniform number in [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The `p` quantile (0–1) of `v`, nearest rank.
pub fn pct(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Fills section `section_id` (created here, line speed `line_speed_kmh`) with `n` synthetic
/// welds through the store's own write functions (upload transactions, then the workers'
/// `results::write`), so the `welds` table and the compact forces are maintained as in
/// service. One weld in ten is measured twice, one measurement in twenty is left
/// uncomputed; results at `speeds_kmh` × both directions with F ≈ 0.19·V·θ·(0.8–1.2).
pub async fn fill_section(
    pool: &weldforce::store::Db,
    section_id: &str,
    line_speed_kmh: f64,
    speeds_kmh: &[f64],
    n: usize,
    seed: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    let now = weldforce::store::now_text();
    sections::insert(
        pool,
        &Section {
            section_id: section_id.into(),
            name: format!("synthetic {section_id}"),
            line_speed_kmh,
            rail: "54E1".into(),
            vehicle: VehicleParams::default(),
            track: TrackParams::default(),
            contact_model: None,
            levels: None,
            created_at: now.clone(),
            updated_at: now.clone(),
        },
    )
    .await?;
    let mut rng = Rng(seed);
    let mut all = Vec::new();
    for w in 0..n {
        let copies = if w % 10 == 0 { 2 } else { 1 };
        for c in 0..copies {
            let inc = 0.5 + 6.0 * rng.next();
            all.push(NewMeasurement {
                measurement_id: format!("{section_id}-m{w:06}-{c}"),
                section_id: section_id.into(),
                weld_id: format!("w{w:06}"),
                measured_at: format!("2026-0{}-01T10:00:00Z", 1 + c + (w % 3)),
                position_km: Some(w as f64 * 0.05),
                rail_side: Some(if w % 2 == 0 { "left" } else { "right" }.into()),
                sample_interval_mm: 5.0,
                x0_mm: 0.0,
                heights_mm: vec![0.0; 8],
                content_sha256: format!("{section_id}-{w}-{c}"),
                max_abs_inclination_mrad: inc,
                max_abs_inclination_25mm_mrad: inc * 0.8,
                warnings: Vec::new(),
            });
        }
    }
    for chunk in all.chunks(10_000) {
        let mut tx = weldforce::store::begin_write(pool).await?;
        let refs: Vec<&NewMeasurement> = chunk.iter().collect();
        measurements::insert_many(&mut tx, &refs, &now).await?;
        tx.commit().await?;
    }
    let computed: Vec<Computed> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| i % 20 != 7)
        .map(|(_, m)| {
            let mut res = Vec::new();
            for &speed in speeds_kmh {
                for direction in [Direction::Forward, Direction::Reverse] {
                    let f = 0.19 * speed * m.max_abs_inclination_mrad * (0.8 + 0.4 * rng.next());
                    res.push(SpeedResult {
                        speed_kmh: speed,
                        direction,
                        max_force_kn: 100.0 + f,
                        min_force_kn: 100.0 - f,
                        max_abs_force_kn: 100.0 + f,
                        time_of_max_ms: 1.0,
                        position_of_max_mm: 10.0,
                        daf: 1.0 + f / 100.0,
                        contact_loss: f > 100.0,
                        outside_linear_range: false,
                        contact_model: Default::default(),
                        contact_loss_ms: 0.0,
                        qi: f / 40.0,
                    });
                }
            }
            Computed {
                measurement_id: m.measurement_id.clone(),
                line_speed_kmh,
                analysis: WeldAnalysis {
                    samples: 8,
                    smoothed_samples: 8,
                    sample_interval_mm: 5.0,
                    max_abs_inclination_mrad: m.max_abs_inclination_mrad,
                    max_abs_inclination_25mm_mrad: m.max_abs_inclination_25mm_mrad,
                    results: res,
                },
                model_fingerprint: None,
            }
        })
        .collect();
    for chunk in computed.chunks(5_000) {
        let mut tx = weldforce::store::begin_write(pool).await?;
        let refs: Vec<&Computed> = chunk.iter().collect();
        results::write(&mut tx, &refs, &now).await?;
        tx.commit().await?;
    }
    Ok(())
}

/// `GET path` with a bearer token through `router` in process: status, headers, body.
pub async fn bearer_get(
    router: &axum::Router,
    path: &str,
    token: &str,
) -> (u16, axum::http::HeaderMap, bytes::Bytes) {
    use http_body_util::BodyExt;
    use tower::ServiceExt;
    let req = axum::http::Request::builder()
        .uri(path)
        .header("authorization", format!("Bearer {token}"))
        .body(axum::body::Body::empty())
        .expect("request");
    let resp = router.clone().oneshot(req).await.expect("router answers");
    let status = resp.status().as_u16();
    let headers = resp.headers().clone();
    let body = resp.into_body().collect().await.expect("body").to_bytes();
    (status, headers, body)
}
