//! Regression of force on inclination (Fig. 11/13): the line through the origin F = a·θ and the
//! ordinary least-squares line, each with R² and a 95 % confidence interval of the slope
//! (Student's t), and γ = a / V (Eq. 41) per speed and pooled over speeds.
//!
//! The intervals assume independent, equally scattered residuals. The paper's scatter grows with
//! the inclination and, pooled over speeds, each weld appears once per speed, so read them as a
//! measure of fit quality rather than exact coverage.

use super::{finite, Outcome};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Two-sided 95 % Student's t quantile for `df` degrees of freedom.
pub fn t975(df: usize) -> Option<f64> {
    if df == 0 {
        return None;
    }
    StudentsT::new(0.0, 1.0, df as f64)
        .ok()
        .and_then(|t| finite(t.inverse_cdf(0.975)))
}

/// A straight line y = intercept + slope·x fitted to pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct LineFit {
    /// Unit of x as it appears in field names (e.g. `mrad`, `mps`).
    pub x_unit: &'static str,
    /// Unit of y (e.g. `kn`).
    pub y_unit: &'static str,
    /// True for the line through the origin (intercept fixed at 0).
    pub through_origin: bool,
    /// Number of pairs.
    pub n: usize,
    /// Slope.
    pub slope: f64,
    /// Intercept (0 through the origin).
    pub intercept: f64,
    /// 95 % confidence interval of the slope; `None` without residual degrees of freedom.
    pub slope_ci95: Option<(f64, f64)>,
    /// Coefficient of determination 1 − SSE/Σ(y − ȳ)², comparable between both lines
    /// (through the origin it can be below the OLS value, or even negative).
    pub r_squared: Option<f64>,
    /// 1 − SSE/Σy², the convention spreadsheets use for a line forced through the origin
    /// (likely the one printed in the paper's Fig. 11); `None` for the OLS line.
    pub r_squared_uncentered: Option<f64>,
}

impl Serialize for LineFit {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let slope_key = format!("{}_per_{}", self.y_unit, self.x_unit);
        let mut m = serializer.serialize_map(Some(8))?;
        m.serialize_entry("n", &self.n)?;
        m.serialize_entry(&format!("slope_{slope_key}"), &self.slope)?;
        if !self.through_origin {
            m.serialize_entry(&format!("intercept_{}", self.y_unit), &self.intercept)?;
        }
        m.serialize_entry(
            &format!("slope_ci95_low_{slope_key}"),
            &self.slope_ci95.map(|c| c.0),
        )?;
        m.serialize_entry(
            &format!("slope_ci95_high_{slope_key}"),
            &self.slope_ci95.map(|c| c.1),
        )?;
        m.serialize_entry("r_squared", &self.r_squared)?;
        if self.through_origin {
            m.serialize_entry("r_squared_uncentered", &self.r_squared_uncentered)?;
        }
        m.end()
    }
}

fn check_pairs(x: &[f64], y: &[f64], min_n: usize) -> Result<usize, String> {
    if x.len() != y.len() {
        return Err("x and y differ in length".into());
    }
    let n = x.len();
    if n < min_n {
        return Err(format!(
            "a regression line needs at least {min_n} pairs (n = {n})"
        ));
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        return Err("non-finite value in the regression data".into());
    }
    Ok(n)
}

fn sum_sq_dev(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (m, v.iter().map(|a| (a - m) * (a - m)).sum())
}

/// Least squares through the origin: a = Σxy / Σx², se(a) = √(SSE/(n−1) / Σx²).
pub fn fit_through_origin(
    x: &[f64],
    y: &[f64],
    x_unit: &'static str,
    y_unit: &'static str,
) -> Outcome<LineFit> {
    let n = match check_pairs(x, y, 2) {
        Ok(n) => n,
        Err(e) => return Outcome::Unavailable(e),
    };
    let sxx: f64 = x.iter().map(|a| a * a).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return Outcome::unavailable("all x values are zero: no line through the origin");
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| a * b).sum();
    let slope = sxy / sxx;
    let sse: f64 = x.iter().zip(y).map(|(a, b)| (b - slope * a).powi(2)).sum();
    let syy_raw: f64 = y.iter().map(|b| b * b).sum();
    let (_, syy) = sum_sq_dev(y);
    let ci = t975(n - 1).and_then(|t| {
        let se = (sse / (n - 1) as f64 / sxx).sqrt();
        finite(t * se).map(|h| (slope - h, slope + h))
    });
    let Some(slope) = finite(slope) else {
        return Outcome::unavailable("slope out of numerical range");
    };
    Outcome::Available(LineFit {
        x_unit,
        y_unit,
        through_origin: true,
        n,
        slope,
        intercept: 0.0,
        slope_ci95: ci,
        r_squared: (syy > 0.0).then(|| 1.0 - sse / syy).and_then(finite),
        r_squared_uncentered: (syy_raw > 0.0)
            .then(|| 1.0 - sse / syy_raw)
            .and_then(finite),
    })
}

/// Ordinary least squares: b = Sxy/Sxx, a = ȳ − b x̄, R² = 1 − SSE/Syy, se(b) = √(SSE/(n−2)/Sxx).
pub fn fit_ols(
    x: &[f64],
    y: &[f64],
    x_unit: &'static str,
    y_unit: &'static str,
) -> Outcome<LineFit> {
    let n = match check_pairs(x, y, 2) {
        Ok(n) => n,
        Err(e) => return Outcome::Unavailable(e),
    };
    let (mx, sxx) = sum_sq_dev(x);
    if sxx.is_nan() || sxx <= 0.0 {
        return Outcome::unavailable(
            "all x values are equal: the least-squares slope is undefined",
        );
    }
    let (my, syy) = sum_sq_dev(y);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let sse: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - intercept - slope * a).powi(2))
        .sum();
    let ci = t975(n.saturating_sub(2)).and_then(|t| {
        let se = (sse / (n - 2) as f64 / sxx).sqrt();
        finite(t * se).map(|h| (slope - h, slope + h))
    });
    let (Some(slope), Some(intercept)) = (finite(slope), finite(intercept)) else {
        return Outcome::unavailable("line out of numerical range");
    };
    Outcome::Available(LineFit {
        x_unit,
        y_unit,
        through_origin: false,
        n,
        slope,
        intercept,
        slope_ci95: ci,
        r_squared: (syy > 0.0)
            .then(|| (1.0 - sse / syy).clamp(0.0, 1.0))
            .and_then(finite),
        r_squared_uncentered: None,
    })
}

/// γ of Eq. 41, F_dyn,max = γ·θ·V, in kN per (m/s · mrad), with its 95 % interval.
#[derive(Clone, Debug, PartialEq)]
pub struct GammaEstimate {
    /// How it was estimated.
    pub method: &'static str,
    /// Number of (weld, speed) points, or of speeds for the slope method.
    pub n: usize,
    /// γ.
    pub gamma: f64,
    /// 95 % confidence interval.
    pub ci95: Option<(f64, f64)>,
}

impl Serialize for GammaEstimate {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut m = serializer.serialize_map(Some(5))?;
        m.serialize_entry("method", self.method)?;
        m.serialize_entry("n", &self.n)?;
        m.serialize_entry("gamma_kn_per_mps_mrad", &self.gamma)?;
        m.serialize_entry("ci95_low_kn_per_mps_mrad", &self.ci95.map(|c| c.0))?;
        m.serialize_entry("ci95_high_kn_per_mps_mrad", &self.ci95.map(|c| c.1))?;
        m.end()
    }
}

/// Method name of [`gamma_at_speed`].
pub const GAMMA_PER_SPEED: &str =
    "slope through the origin of force on inclination, divided by the speed";
/// Method name of [`pooled_gamma_all_points`].
pub const GAMMA_POOLED_POINTS: &str =
    "force on speed x inclination through the origin, all speeds pooled";
/// Method name of [`pooled_gamma_from_slopes`].
pub const GAMMA_POOLED_SLOPES: &str = "per-speed slopes on speed through the origin (Fig. 13b)";

/// γ = a / V at one speed from the line through the origin (V in m/s).
pub fn gamma_at_speed(origin: &LineFit, speed_mps: f64) -> Outcome<GammaEstimate> {
    if !(speed_mps > 0.0 && speed_mps.is_finite()) {
        return Outcome::unavailable("speed must be positive");
    }
    Outcome::Available(GammaEstimate {
        method: GAMMA_PER_SPEED,
        n: origin.n,
        gamma: origin.slope / speed_mps,
        ci95: origin
            .slope_ci95
            .map(|(lo, hi)| (lo / speed_mps, hi / speed_mps)),
    })
}

/// Pooled γ from all (V·θ, F) points of all speeds, one line through the origin.
pub fn pooled_gamma_all_points(v_theta: &[f64], force_kn: &[f64]) -> Outcome<GammaEstimate> {
    match fit_through_origin(v_theta, force_kn, "mps_mrad", "kn") {
        Outcome::Available(f) => Outcome::Available(GammaEstimate {
            method: GAMMA_POOLED_POINTS,
            n: f.n,
            gamma: f.slope,
            ci95: f.slope_ci95,
        }),
        Outcome::Unavailable(r) => Outcome::Unavailable(r),
    }
}

/// Pooled γ from the per-speed slopes a(V) fitted as a = γ·V through the origin (Fig. 13b);
/// its interval reflects how well one γ serves all speeds (needs ≥ 2 speeds).
pub fn pooled_gamma_from_slopes(
    speed_mps: &[f64],
    slope_kn_per_mrad: &[f64],
) -> Outcome<GammaEstimate> {
    if speed_mps.len() < 2 {
        return Outcome::unavailable(format!(
            "needs per-speed slopes at 2 or more speeds ({} available)",
            speed_mps.len()
        ));
    }
    match fit_through_origin(speed_mps, slope_kn_per_mrad, "mps", "kn_per_mrad") {
        Outcome::Available(f) => Outcome::Available(GammaEstimate {
            method: GAMMA_POOLED_SLOPES,
            n: f.n,
            gamma: f.slope,
            ci95: f.slope_ci95,
        }),
        Outcome::Unavailable(r) => Outcome::Unavailable(r),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Hand-derived: x = 1..5, y = 2.1, 3.9, 6.2, 7.8, 10.1.
    const X: [f64; 5] = [1.0, 2.0, 3.0, 4.0, 5.0];
    const Y: [f64; 5] = [2.1, 3.9, 6.2, 7.8, 10.1];

    #[test]
    fn t_quantiles_match_table() {
        // Standard t table, two-sided 95 %.
        for (df, t) in [
            (1, 12.706_205),
            (4, 2.776_445),
            (10, 2.228_139),
            (30, 2.042_272),
        ] {
            assert!((t975(df).unwrap() - t).abs() < 1e-5, "df {df}");
        }
        assert_eq!(t975(0), None);
    }

    #[test]
    fn through_origin_by_hand() {
        // Σxy = 2.1 + 7.8 + 18.6 + 31.2 + 50.5 = 110.2; Σx² = 55 → a = 2.003636...
        let f = fit_through_origin(&X, &Y, "mrad", "kn").ok().unwrap();
        let a = 110.2 / 55.0;
        assert!((f.slope - a).abs() < 1e-12);
        let sse: f64 = X.iter().zip(&Y).map(|(x, y)| (y - a * x).powi(2)).sum();
        // SSE = Σy² − Σxy²/Σx² = 220.91 − 220.800727... = 0.109272...; Σ(y − ȳ)² = 39.708
        assert!((sse - 0.109_272_727).abs() < 1e-6, "{sse}");
        assert!((f.r_squared.unwrap() - (1.0 - sse / 39.708)).abs() < 1e-9);
        assert!((f.r_squared_uncentered.unwrap() - (1.0 - sse / 220.91)).abs() < 1e-9);
        // se = sqrt(SSE/4/55), t(4) = 2.776445
        let h = 2.776_445 * (sse / 4.0 / 55.0).sqrt();
        let (lo, hi) = f.slope_ci95.unwrap();
        assert!((lo - (a - h)).abs() < 1e-5 && (hi - (a + h)).abs() < 1e-5);
        let j = serde_json::to_value(&f).unwrap();
        assert!(j.get("slope_kn_per_mrad").is_some());
        assert!(j.get("intercept_kn").is_none());
    }

    #[test]
    fn ols_by_hand() {
        // x̄ = 3, ȳ = 6.02, Sxx = 10, Sxy = 19.9 → b = 1.99, a = 6.02 − 5.97 = 0.05
        let f = fit_ols(&X, &Y, "mrad", "kn").ok().unwrap();
        assert!((f.slope - 1.99).abs() < 1e-12);
        assert!((f.intercept - 0.05).abs() < 1e-12);
        // R² = Sxy²/(Sxx·Syy) = 396.01 / 397.08
        assert!((f.r_squared.unwrap() - 396.01 / 397.08).abs() < 1e-12);
        let sse: f64 = 39.708 - 1.99 * 19.9; // = 0.107
        let h = 3.182_446 * (sse / 3.0 / 10.0).sqrt(); // t(3) = 3.182446
        let (lo, hi) = f.slope_ci95.unwrap();
        assert!((lo - (1.99 - h)).abs() < 1e-5 && (hi - (1.99 + h)).abs() < 1e-5);
        let j = serde_json::to_value(&f).unwrap();
        assert_eq!(
            j["intercept_kn"].as_f64().map(|v| (v - 0.05).abs() < 1e-12),
            Some(true)
        );
    }

    #[test]
    fn gamma_per_speed_and_pooled() {
        // Exact proportional data F = 0.19·V·θ at three speeds → every γ is 0.19, zero width.
        let thetas = [1.0, 2.5, 4.0, 7.0];
        let speeds: [f64; 3] = [40.0 / 3.6, 140.0 / 3.6, 300.0 / 3.6];
        let (mut vt, mut f, mut slopes) = (vec![], vec![], vec![]);
        for v in speeds {
            let y: Vec<f64> = thetas.iter().map(|t| 0.19 * v * t).collect();
            let o = fit_through_origin(&thetas, &y, "mrad", "kn").ok().unwrap();
            let g = gamma_at_speed(&o, v).ok().unwrap();
            assert!((g.gamma - 0.19).abs() < 1e-12);
            slopes.push(o.slope);
            vt.extend(thetas.iter().map(|t| v * t));
            f.extend(y);
        }
        let p = pooled_gamma_all_points(&vt, &f).ok().unwrap();
        assert!((p.gamma - 0.19).abs() < 1e-12);
        let (lo, hi) = p.ci95.unwrap();
        assert!((hi - lo).abs() < 1e-9);
        let s = pooled_gamma_from_slopes(&speeds, &slopes).ok().unwrap();
        assert!((s.gamma - 0.19).abs() < 1e-12);
        assert!(!pooled_gamma_from_slopes(&speeds[..1], &slopes[..1]).is_available());
    }

    #[test]
    fn degenerate_regressions_are_explained() {
        assert!(fit_through_origin(&[1.0], &[2.0], "mrad", "kn")
            .reason()
            .unwrap()
            .contains("at least 2"));
        assert!(fit_through_origin(&[0.0, 0.0], &[1.0, 2.0], "mrad", "kn")
            .reason()
            .unwrap()
            .contains("zero"));
        assert!(fit_ols(&[2.0, 2.0, 2.0], &[1.0, 2.0, 3.0], "mrad", "kn")
            .reason()
            .unwrap()
            .contains("equal"));
        // Two points: line but no interval; constant y: no R².
        let two = fit_ols(&[1.0, 2.0], &[3.0, 3.0], "mrad", "kn")
            .ok()
            .unwrap();
        assert_eq!(two.slope_ci95, None);
        assert_eq!(two.r_squared, None);
        let j = serde_json::to_string(&two).unwrap();
        assert!(!j.contains("NaN"));
    }
}
