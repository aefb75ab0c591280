//! Descriptive statistics (Table 2): n, mean, standard deviation, CoV, min, max, percentiles.

use super::{finite, Outcome, Unit};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

/// Descriptive statistics of one quantity over a population.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Unit of every value field.
    pub unit: Unit,
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1, as in Table 2); `None` for n < 2.
    pub sd: Option<f64>,
    /// Coefficient of variation sd / mean; `None` when sd is or the mean is zero.
    pub cov: Option<f64>,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Median (percentiles by linear interpolation between order statistics, Hyndman–Fan type 7).
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// One line per `null` field, saying why.
    pub notes: Vec<String>,
}

impl Serialize for Summary {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let u = self.unit;
        let mut m = serializer.serialize_map(Some(12))?;
        m.serialize_entry("n", &self.n)?;
        m.serialize_entry(&u.key("mean"), &self.mean)?;
        m.serialize_entry(&u.key("sd"), &self.sd)?;
        m.serialize_entry("cov", &self.cov)?;
        m.serialize_entry(&u.key("min"), &self.min)?;
        m.serialize_entry(&u.key("max"), &self.max)?;
        m.serialize_entry(&u.key("p50"), &self.p50)?;
        m.serialize_entry(&u.key("p90"), &self.p90)?;
        m.serialize_entry(&u.key("p95"), &self.p95)?;
        m.serialize_entry(&u.key("p99"), &self.p99)?;
        m.serialize_entry("notes", &self.notes)?;
        m.end()
    }
}

/// Percentile `p` ∈ [0, 1] of ascending-sorted finite values, by linear interpolation between
/// order statistics (Hyndman–Fan type 7, the default of R and NumPy). `None` for an empty slice.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 || !(0.0..=1.0).contains(&p) {
        return None;
    }
    let h = (n - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Mean of a slice (caller guarantees it is not empty).
pub(crate) fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Descriptive statistics of ascending-sorted finite values.
pub fn summary(sorted: &[f64], unit: Unit) -> Outcome<Summary> {
    let n = sorted.len();
    if n == 0 {
        return Outcome::unavailable("no values in this population");
    }
    debug_assert!(sorted.windows(2).all(|w| w[0] <= w[1]));
    let mean = mean(sorted);
    let mut notes = Vec::new();
    // Two-pass variance: exact enough for any realistic spread and magnitude.
    let sd = if n < 2 {
        notes.push(format!(
            "sd_{} and cov need at least 2 values (n = {n})",
            unit.suffix()
        ));
        None
    } else {
        let ss: f64 = sorted.iter().map(|x| (x - mean) * (x - mean)).sum();
        finite((ss / (n - 1) as f64).sqrt())
    };
    let cov = match sd {
        Some(s) if mean != 0.0 && s > 0.0 => finite(s / mean),
        Some(_) => {
            notes.push(if mean == 0.0 {
                "cov is undefined: the mean is zero".to_string()
            } else {
                "cov is undefined: all values are equal (zero variance)".to_string()
            });
            None
        }
        None => None,
    };
    let q = |p| percentile(sorted, p).unwrap_or(sorted[0]);
    Outcome::Available(Summary {
        unit,
        n,
        mean,
        sd,
        cov,
        min: sorted[0],
        max: sorted[n - 1],
        p50: q(0.50),
        p90: q(0.90),
        p95: q(0.95),
        p99: q(0.99),
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn percentiles_match_type7_by_hand() {
        // 1..=10: h = 9p. p90: h = 8.1 → 9 + 0.1·1 = 9.1; p95: h = 8.55 → 9.55; p99: 9.91; p50: 5.5.
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert!(close(percentile(&v, 0.5).unwrap(), 5.5, 1e-12));
        assert!(close(percentile(&v, 0.9).unwrap(), 9.1, 1e-12));
        assert!(close(percentile(&v, 0.95).unwrap(), 9.55, 1e-12));
        assert!(close(percentile(&v, 0.99).unwrap(), 9.91, 1e-12));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 1.0), Some(10.0));
        assert_eq!(percentile(&[], 0.5), None);
        assert_eq!(percentile(&v, 1.5), None);
    }

    #[test]
    fn summary_of_a_fixed_sample() {
        // By hand: sample 2,4,4,4,5,5,7,9 has mean 5 and sum of squared deviations 32,
        // so sd = sqrt(32/7) = 2.138089935...
        let v = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let s = summary(&v, Unit::Mrad).ok().unwrap();
        assert_eq!(s.n, 8);
        assert!(close(s.mean, 5.0, 1e-12));
        assert!(close(s.sd.unwrap(), (32.0f64 / 7.0).sqrt(), 1e-12));
        assert!(close(s.cov.unwrap(), (32.0f64 / 7.0).sqrt() / 5.0, 1e-12));
        assert_eq!((s.min, s.max), (2.0, 9.0));
        // type 7: p50 h = 3.5 → 4.5; p90 h = 6.3 → 7 + 0.3·2 = 7.6; p95 h = 6.65 → 8.3; p99 h = 6.93 → 8.86
        assert!(close(s.p50, 4.5, 1e-12));
        assert!(close(s.p90, 7.6, 1e-12));
        assert!(close(s.p95, 8.3, 1e-12));
        assert!(close(s.p99, 8.86, 1e-12));
        assert!(s.notes.is_empty());
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(j["mean_mrad"], 5.0);
        assert_eq!(
            j["p90_mrad"].as_f64().map(|x| close(x, 7.6, 1e-12)),
            Some(true)
        );
    }

    #[test]
    fn small_and_degenerate_populations_say_why() {
        assert!(!summary(&[], Unit::Kn).is_available());
        let one = summary(&[3.0], Unit::Kn).ok().unwrap();
        assert_eq!(one.sd, None);
        assert_eq!(one.cov, None);
        assert_eq!(one.notes.len(), 1);
        let flat = summary(&[2.0, 2.0, 2.0], Unit::Kn).ok().unwrap();
        assert_eq!(flat.sd, Some(0.0));
        assert_eq!(flat.cov, None);
        assert!(flat.notes[0].contains("zero variance"));
        let zero_mean = summary(&[-1.0, 1.0], Unit::Kn).ok().unwrap();
        assert_eq!(zero_mean.cov, None);
        let j = serde_json::to_string(&one).unwrap();
        assert!(j.contains("\"sd_kn\":null"));
    }
}
