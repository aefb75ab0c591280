//! A weld's trend over its measurements: least-squares straight lines of a quantity against
//! time, their rates per year and when the fitted line reaches a threshold.

use serde::Serialize;

/// Fewest days between the first and last measurement for a trend: closer measurements
/// differ by the trolley's repeatability more than by wear.
pub const MIN_TREND_SPAN_DAYS: f64 = 30.0;

/// Days per year of the rates (Julian year).
pub const DAYS_PER_YEAR: f64 = 365.25;

/// A least-squares line `value(t) = mean + slope·(t − t_mean)`, t in days.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearTrend {
    /// Mean time of the points (days, on the caller's time axis).
    pub t_mean_days: f64,
    /// Mean value of the points.
    pub mean: f64,
    /// Slope (value per day).
    pub slope_per_day: f64,
    /// Number of points.
    pub points: usize,
    /// Days from the first to the last point.
    pub span_days: f64,
}

impl LinearTrend {
    /// The least-squares line through `(t_days, value)` points; `None` with fewer than two
    /// finite points or a span under [`MIN_TREND_SPAN_DAYS`].
    pub fn fit(points: &[(f64, f64)]) -> Option<Self> {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .collect();
        if pts.len() < 2 {
            return None;
        }
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        if hi - lo < MIN_TREND_SPAN_DAYS {
            return None;
        }
        let n = pts.len() as f64;
        let t_mean = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let mean = pts.iter().map(|p| p.1).sum::<f64>() / n;
        // Centred sums: no cancellation however far the time axis's origin is.
        let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(sxy, sxx), &(t, v)| {
            let dt = t - t_mean;
            (sxy + dt * (v - mean), sxx + dt * dt)
        });
        Some(Self {
            t_mean_days: t_mean,
            mean,
            slope_per_day: sxy / sxx,
            points: pts.len(),
            span_days: hi - lo,
        })
    }

    /// The fitted value at `t_days`.
    pub fn value_at(&self, t_days: f64) -> f64 {
        self.mean + self.slope_per_day * (t_days - self.t_mean_days)
    }

    /// The rate per year.
    pub fn rate_per_year(&self) -> f64 {
        self.slope_per_day * DAYS_PER_YEAR
    }

    /// When the fitted line reaches `threshold` (days) for a weld whose latest value is
    /// `current`: `None` if it already has (`current ≥ threshold`) or never will (a flat or
    /// falling line). The day may lie before the latest measurement: the line says the weld
    /// should be there already, which is a reason to measure it again, not to wait.
    pub fn crossing_day(&self, threshold: f64, current: f64) -> Option<f64> {
        if current >= threshold || self.slope_per_day <= 0.0 || !self.slope_per_day.is_finite() {
            return None;
        }
        Some(self.t_mean_days + (threshold - self.mean) / self.slope_per_day)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_points_give_the_line_through_them() {
        // 0.8 on day 100, 0.9 on day 465 (365 days): 0.1 per 365 days.
        let t = LinearTrend::fit(&[(100.0, 0.8), (465.0, 0.9)]).unwrap();
        assert!((t.rate_per_year() - 0.1 * 365.25 / 365.0).abs() < 1e-12);
        assert!((t.value_at(100.0) - 0.8).abs() < 1e-12);
        // Reaches 1.0 another 365 days after the second point.
        let day = t.crossing_day(1.0, 0.9).unwrap();
        assert!((day - 830.0).abs() < 1e-9, "{day}");
        // Already there, or falling: no date.
        assert_eq!(t.crossing_day(0.9, 0.9), None);
        let falling = LinearTrend::fit(&[(0.0, 1.0), (400.0, 0.9)]).unwrap();
        assert_eq!(falling.crossing_day(1.5, 0.9), None);
    }

    #[test]
    fn three_points_match_the_hand_computed_least_squares() {
        // t = 0, 100, 400; v = 1, 2, 4: t̄ = 500/3, v̄ = 7/3,
        // Sxy = Σ(t−t̄)(v−v̄) = 1900/3, Sxx = Σ(t−t̄)² = 260000/3 → slope = 19/2600 per day.
        let t = LinearTrend::fit(&[(0.0, 1.0), (100.0, 2.0), (400.0, 4.0)]).unwrap();
        assert!((t.slope_per_day - 19.0 / 2600.0).abs() < 1e-15);
        assert!((t.mean - 7.0 / 3.0).abs() < 1e-12);
        // Crosses 5 at t̄ + (5 − v̄)/slope = 500/3 + (8/3)(2600/19) = 30300/57 days.
        let day = t.crossing_day(5.0, 4.0).unwrap();
        assert!((day - 30300.0 / 57.0).abs() < 1e-9, "{day}");
        assert_eq!((t.points, t.span_days), (3, 400.0));
    }

    #[test]
    fn too_few_or_too_close_points_give_no_trend() {
        assert!(LinearTrend::fit(&[]).is_none());
        assert!(LinearTrend::fit(&[(0.0, 1.0)]).is_none());
        assert!(LinearTrend::fit(&[(0.0, 1.0), (29.9, 2.0)]).is_none());
        assert!(LinearTrend::fit(&[(0.0, 1.0), (30.0, 2.0)]).is_some());
        assert!(LinearTrend::fit(&[(0.0, 1.0), (f64::NAN, 2.0), (10.0, 1.0)]).is_none());
        // Far from the origin (days since 1970, ~20 000) the centred sums stay exact.
        let t = LinearTrend::fit(&[(20_000.0, 1.0), (20_365.25, 1.5)]).unwrap();
        assert!((t.rate_per_year() - 0.5).abs() < 1e-12);
    }
}
