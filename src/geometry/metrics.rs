//! Weld geometry metrics of Section 7: the contact-patch filter, maximum absolute
//! inclinations on the sample and the 25 mm basis, and the speed-dependent Quality Index.

use serde::{Deserialize, Serialize};

/// Basis of the QI inclination (mm): each 5th point of a 5 mm signal.
pub const QI_BASIS_MM: f64 = 25.0;

/// Why a geometry setting was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// The running-average width must be an odd number from 1 to 51.
    #[error("smoothing points must be an odd number from 1 to 51, got {0}")]
    Smoothing(usize),
    /// The QI limit table is malformed.
    #[error("QI limit table: {0}")]
    QiTable(String),
}

/// Checks a running-average width: odd (so the filter stays centred), 1 (none) to 51.
pub fn check_smoothing(points: usize) -> Result<(), GeometryError> {
    if points == 0 || points > 51 || points.is_multiple_of(2) {
        return Err(GeometryError::Smoothing(points));
    }
    Ok(())
}

/// Centred running average over `points` samples (the contact-patch filter of Section 7).
/// Near the ends the window shrinks symmetrically, so a straight line stays straight.
pub fn smooth(z: &[f64], points: usize) -> Vec<f64> {
    let n = z.len();
    let half = points / 2;
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    let mut acc = 0.0;
    for &v in z {
        acc += v;
        prefix.push(acc);
    }
    (0..n)
        .map(|i| {
            let r = half.min(i).min(n - 1 - i);
            let (lo, hi) = (i - r, i + r + 1);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Maximum absolute slope (mrad) of differences `lag` samples apart, z and dx in mm.
fn max_abs_slope_mrad(z_mm: &[f64], dx_mm: f64, lag: usize) -> f64 {
    if z_mm.len() <= lag {
        return 0.0;
    }
    let basis = dx_mm * lag as f64;
    z_mm.windows(lag + 1)
        .map(|w| ((w[lag] - w[0]) / basis).abs())
        .fold(0.0, f64::max)
        * 1e3
}

/// Geometry metrics of a smoothed weld signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InclinationMetrics {
    /// Max absolute inclination on the sample basis (mrad).
    pub max_abs_inclination_mrad: f64,
    /// Max absolute inclination on the 25 mm basis, sliding differences (mrad).
    pub max_abs_inclination_25mm_mrad: f64,
}

/// Number of samples spanning the 25 mm QI basis at spacing `dx_mm` (at least 1).
pub fn qi_lag(dx_mm: f64) -> usize {
    ((QI_BASIS_MM / dx_mm).round() as usize).max(1)
}

/// Max absolute inclinations of an (already smoothed) signal.
pub fn inclinations(smoothed_mm: &[f64], dx_mm: f64) -> InclinationMetrics {
    InclinationMetrics {
        max_abs_inclination_mrad: max_abs_slope_mrad(smoothed_mm, dx_mm, 1),
        max_abs_inclination_25mm_mrad: max_abs_slope_mrad(smoothed_mm, dx_mm, qi_lag(dx_mm)),
    }
}

/// Admissible 25 mm inclination against speed, piecewise linear through its points and held
/// constant outside them (the Dutch force-based weld standard by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QiTable {
    /// (speed km/h, admissible inclination mrad), strictly increasing in speed.
    points: Vec<(f64, f64)>,
}

impl Default for QiTable {
    fn default() -> Self {
        Self {
            points: vec![(40.0, 3.2), (300.0, 1.0)],
        }
    }
}

impl QiTable {
    /// A table from (speed km/h, admissible mrad) points, speeds strictly increasing.
    pub fn new(points: Vec<(f64, f64)>) -> Result<Self, GeometryError> {
        if points.is_empty() {
            return Err(GeometryError::QiTable("needs at least one point".into()));
        }
        for (i, &(v, a)) in points.iter().enumerate() {
            if !(v.is_finite() && v > 0.0 && a.is_finite() && a > 0.0) {
                return Err(GeometryError::QiTable(format!(
                    "point {} ({v} km/h, {a} mrad) must be positive and finite",
                    i + 1
                )));
            }
            if i > 0 && v <= points[i - 1].0 {
                return Err(GeometryError::QiTable(
                    "speeds must be strictly increasing".into(),
                ));
            }
        }
        Ok(Self { points })
    }

    /// Parses `40:3.2,300:1.0` (speed km/h : admissible mrad).
    pub fn parse(s: &str) -> Result<Self, GeometryError> {
        let mut pts = Vec::new();
        for part in s.split(',').filter(|p| !p.trim().is_empty()) {
            let (v, a) = part
                .split_once(':')
                .ok_or_else(|| GeometryError::QiTable(format!("'{part}' is not SPEED_KMH:MRAD")))?;
            let num = |t: &str| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| GeometryError::QiTable(format!("'{t}' is not a number")))
            };
            pts.push((num(v)?, num(a)?));
        }
        Self::new(pts)
    }

    /// The points of the table.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Admissible max 25 mm inclination at `speed_kmh` (mrad).
    pub fn admissible_mrad(&self, speed_kmh: f64) -> f64 {
        let p = &self.points;
        let (first, last) = (p[0], p[p.len() - 1]);
        if speed_kmh <= first.0 {
            return first.1;
        }
        if speed_kmh >= last.0 {
            return last.1;
        }
        for w in p.windows(2) {
            let ((v0, a0), (v1, a1)) = (w[0], w[1]);
            if speed_kmh <= v1 {
                return a0 + (a1 - a0) * (speed_kmh - v0) / (v1 - v0);
            }
        }
        last.1
    }

    /// Quality index QI(V) = θ_max,25mm / θ_adm(V); above 1 the weld fails.
    pub fn qi(&self, max_abs_inclination_25mm_mrad: f64, speed_kmh: f64) -> f64 {
        max_abs_inclination_25mm_mrad / self.admissible_mrad(speed_kmh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_lines_and_averages_five_points() {
        let z: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
        let s = smooth(&z, 5);
        for (a, b) in s.iter().zip(&z) {
            assert!((a - b).abs() < 1e-12);
        }
        let mut spike = vec![0.0; 11];
        spike[5] = 5.0;
        let s = smooth(&spike, 5);
        assert!((s[5] - 1.0).abs() < 1e-12 && (s[3] - 1.0).abs() < 1e-12 && s[2] == 0.0);
        assert_eq!(smooth(&spike, 1), spike);
        assert!(check_smoothing(4).is_err() && check_smoothing(0).is_err());
        assert!(check_smoothing(5).is_ok());
    }

    #[test]
    fn inclinations_of_a_ramp_and_the_25mm_bound() {
        // 1 mm step over 5 mm: 200 mrad on 5 mm, 40 mrad on 25 mm.
        let mut z = vec![0.0; 30];
        for v in z.iter_mut().skip(15) {
            *v = 1.0;
        }
        let m = inclinations(&z, 5.0);
        assert!((m.max_abs_inclination_mrad - 200.0).abs() < 1e-9);
        assert!((m.max_abs_inclination_25mm_mrad - 40.0).abs() < 1e-9);
        // Sliding 25 mm differences are averages of 5 mm slopes: never larger.
        let z: Vec<f64> = (0..200)
            .map(|i| ((i * 37 % 11) as f64 * 0.03).sin())
            .collect();
        let m = inclinations(&smooth(&z, 5), 5.0);
        assert!(m.max_abs_inclination_25mm_mrad <= m.max_abs_inclination_mrad + 1e-12);
        assert_eq!(qi_lag(5.0), 5);
        assert_eq!(qi_lag(1.0), 25);
        assert_eq!(qi_lag(50.0), 1);
    }

    #[test]
    fn qi_table_interpolates_and_holds() {
        let t = QiTable::default();
        assert_eq!(t.admissible_mrad(20.0), 3.2);
        assert_eq!(t.admissible_mrad(40.0), 3.2);
        assert!((t.admissible_mrad(170.0) - 2.1).abs() < 1e-12);
        assert_eq!(t.admissible_mrad(350.0), 1.0);
        assert!((t.qi(2.1, 170.0) - 1.0).abs() < 1e-12);
        let t = QiTable::parse("40:3.2, 160:2.0 ,300:1.0").unwrap();
        assert!((t.admissible_mrad(100.0) - 2.6).abs() < 1e-12);
        assert!(QiTable::parse("300:1,40:3").is_err());
        assert!(QiTable::parse("40:-1").is_err());
        assert!(QiTable::parse("x").is_err());
        assert!(QiTable::parse("").is_err());
    }
}
