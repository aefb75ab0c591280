//! Goodness of fit for the normal and the lognormal hypothesis (the paper's probability tests,
//! Figs. 15–16): probability-plot correlation coefficient, Anderson–Darling, Kolmogorov–Smirnov,
//! and the probability-plot points for charts.
//!
//! Each hypothesis is tested against its own maximum-likelihood fit: the normal on x, the
//! lognormal as the normal on ln x. Because the parameters are estimated from the same data,
//! the Kolmogorov–Smirnov p-value (asymptotic Kolmogorov distribution) is conservative
//! (Lilliefors); statrs's Anderson–Darling p-value is Stephens' formula for the normal with
//! estimated mean and variance, the case at hand.

use super::{finite, Outcome, Unit};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};
use statrs::statistics::{Max, Min};
use statrs::stats_tests::anderson_darling::anderson_darling;
use statrs::stats_tests::ks_test::{ks_onesample, KSOneSampleAlternativeMethod};
use statrs::stats_tests::NaNPolicy;

/// Plotting position used for the standard normal variable of the i-th smallest of n values.
pub const PLOTTING_POSITION: &str = "blom: (i - 3/8) / (n + 1/4)";

/// Fewest values for which the goodness-of-fit tests are reported.
pub const MIN_N_FOR_FIT_TESTS: usize = 3;

/// One test's statistic and p-value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TestResult {
    /// The test statistic (A² unadjusted, or D).
    pub statistic: f64,
    /// The p-value of the hypothesis.
    pub p_value: f64,
    /// True when a value lay so deep in a tail of the fitted distribution that its cdf rounds to
    /// 0 or 1 in double precision: the statistic shown is then a lower bound (the fit is rejected).
    pub statistic_is_lower_bound: bool,
}

/// The tests of one hypothesis (normal on x, or normal on ln x = lognormal).
#[derive(Clone, Debug, PartialEq)]
pub struct HypothesisTest {
    /// Unit of x.
    pub unit: Unit,
    /// True for the lognormal hypothesis (tests run on ln x).
    pub on_ln: bool,
    /// Location of the fitted normal (mean of x, or μ of ln x).
    pub location: f64,
    /// Scale of the fitted normal (maximum likelihood).
    pub scale: f64,
    /// Probability-plot correlation coefficient: Pearson r between the sorted (ln) values and
    /// their standard normal plotting positions. 1 = a straight probability plot.
    pub ppcc: Option<f64>,
    /// Values the Anderson–Darling and Kolmogorov–Smirnov tests ran on (see [`test_hypothesis`]).
    pub tested_n: usize,
    /// Anderson–Darling (statrs `stats_tests::anderson_darling`).
    pub anderson_darling: Outcome<TestResult>,
    /// Kolmogorov–Smirnov, two-sided asymptotic (statrs `stats_tests::ks_test::ks_onesample`).
    pub kolmogorov_smirnov: Outcome<TestResult>,
}

impl Serialize for HypothesisTest {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let u = self.unit;
        let mut m = serializer.serialize_map(Some(6))?;
        m.serialize_entry("tested_on", if self.on_ln { "ln_x" } else { "x" })?;
        if self.on_ln {
            m.serialize_entry(&format!("mu_ln_{}", u.suffix()), &self.location)?;
            m.serialize_entry("sigma_ln", &self.scale)?;
        } else {
            m.serialize_entry(&u.key("mean"), &self.location)?;
            m.serialize_entry(&u.key("sd"), &self.scale)?;
        }
        m.serialize_entry("ppcc", &self.ppcc)?;
        m.serialize_entry("tested_n", &self.tested_n)?;
        m.serialize_entry("anderson_darling", &self.anderson_darling)?;
        m.serialize_entry("kolmogorov_smirnov", &self.kolmogorov_smirnov)?;
        m.end()
    }
}

/// Goodness of fit of both hypotheses.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GoodnessOfFit {
    /// How the standard normal variable of each order statistic is chosen.
    pub plotting_position: &'static str,
    /// Normal hypothesis on x.
    pub normal: Outcome<HypothesisTest>,
    /// Lognormal hypothesis (normal on ln x).
    pub lognormal: Outcome<HypothesisTest>,
}

/// Standard normal plotting positions z_i = Φ⁻¹((i − 3/8)/(n + 1/4)), i = 1..n (Blom).
pub fn blom_positions(n: usize) -> Vec<f64> {
    let std = Normal::standard();
    let nf = n as f64;
    (1..=n)
        .map(|i| std.inverse_cdf((i as f64 - 0.375) / (nf + 0.25)))
        .collect()
}

/// Pearson correlation of two equally long slices; `None` if either has zero variance.
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x[..n].iter().zip(&y[..n]) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx > 0.0 && syy > 0.0 {
        finite(sxy / (sxx * syy).sqrt()).map(|r| r.clamp(-1.0, 1.0))
    } else {
        None
    }
}

/// A normal cdf kept inside (0, 1) so that ln(cdf) and ln(1 − cdf) stay finite; records whether
/// it had to clamp (then A² is a lower bound).
struct ClampedNormal {
    inner: Normal,
    clamped: std::cell::Cell<bool>,
}

impl Min<f64> for ClampedNormal {
    fn min(&self) -> f64 {
        self.inner.min()
    }
}
impl Max<f64> for ClampedNormal {
    fn max(&self) -> f64 {
        self.inner.max()
    }
}
impl ContinuousCDF<f64, f64> for ClampedNormal {
    fn cdf(&self, x: f64) -> f64 {
        // 1 − cdf is computed by the test as a subtraction, so the upper bound is 1 − ε.
        let c = self.inner.cdf(x);
        let lo = f64::MIN_POSITIVE;
        let hi = 1.0 - f64::EPSILON;
        if c < lo || c > hi {
            self.clamped.set(true);
        }
        c.clamp(lo, hi)
    }
    fn inverse_cdf(&self, p: f64) -> f64 {
        self.inner.inverse_cdf(p)
    }
}

/// Anderson–Darling of sorted values against Normal(location, scale).
fn anderson_darling_test(sorted: &[f64], normal: Normal) -> Outcome<TestResult> {
    let d = ClampedNormal {
        inner: normal,
        clamped: std::cell::Cell::new(false),
    };
    match anderson_darling(sorted, &d) {
        Ok((a2, p)) if a2.is_finite() => {
            let n = sorted.len() as f64;
            // Stephens' small-sample adjustment, as statrs applies it before its p-value formula.
            let a2_adj = a2 * (1.0 + 0.75 / n + 2.25 / (n * n));
            // statrs's exponential p-value approximation turns upward beyond its minimum at
            // A*² ≈ 153; there the true p-value is far below double precision anyway.
            let p = if a2_adj >= 150.0 {
                0.0
            } else {
                finite(p).unwrap_or(0.0).clamp(0.0, 1.0)
            };
            Outcome::Available(TestResult {
                statistic: a2,
                p_value: p,
                statistic_is_lower_bound: d.clamped.get(),
            })
        }
        Ok(_) => Outcome::unavailable("Anderson–Darling statistic out of numerical range"),
        Err(e) => Outcome::unavailable(format!("Anderson–Darling: {e}")),
    }
}

/// Kolmogorov–Smirnov of sorted values against Normal(location, scale).
fn ks_test(sorted: &[f64], normal: &Normal) -> Outcome<TestResult> {
    match ks_onesample(
        sorted.to_vec(),
        normal,
        KSOneSampleAlternativeMethod::TwoSidedAsymptotic,
        NaNPolicy::Error,
    ) {
        Ok((d, p)) => match (finite(d), finite(p)) {
            (Some(d), Some(p)) => Outcome::Available(TestResult {
                statistic: d,
                p_value: p,
                statistic_is_lower_bound: false,
            }),
            _ => Outcome::unavailable("Kolmogorov–Smirnov statistic out of numerical range"),
        },
        Err(e) => Outcome::unavailable(format!("Kolmogorov–Smirnov: {e}")),
    }
}

/// Tests of sorted (possibly logged) values against their maximum-likelihood normal.
/// `z` holds the plotting positions for this n.
///
/// Above `max_test_n` values the Anderson–Darling and Kolmogorov–Smirnov tests run on a
/// stratified systematic subsample of `max_test_n` order statistics (the middle one of each of
/// `max_test_n` equal rank blocks), still against the fit to all values: their cost stays bounded
/// for a whole network, and at such sizes any test rejects the slightest departure anyway.
/// The fit and the probability-plot correlation always use every value.
pub fn test_hypothesis(
    sorted: &[f64],
    z: &[f64],
    unit: Unit,
    on_ln: bool,
    max_test_n: usize,
) -> Outcome<HypothesisTest> {
    let n = sorted.len();
    if n < MIN_N_FOR_FIT_TESTS {
        return Outcome::unavailable(format!(
            "goodness-of-fit tests need at least {MIN_N_FOR_FIT_TESTS} values (n = {n})"
        ));
    }
    let mean = sorted.iter().sum::<f64>() / n as f64;
    let var = sorted.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
    let sd = var.sqrt();
    let normal = match (finite(mean), finite(sd)) {
        (Some(m), Some(s)) if s > 0.0 => Normal::new(m, s).ok(),
        _ => None,
    };
    let Some(normal) = normal else {
        return Outcome::unavailable("goodness-of-fit tests need values that are not all equal");
    };
    let m = max_test_n.max(MIN_N_FOR_FIT_TESTS);
    let sub: Vec<f64>;
    let tested: &[f64] = if n > m {
        sub = (0..m)
            .map(|k| sorted[(((k as f64 + 0.5) * n as f64 / m as f64) as usize).min(n - 1)])
            .collect();
        &sub
    } else {
        sorted
    };
    Outcome::Available(HypothesisTest {
        unit,
        on_ln,
        location: mean,
        scale: sd,
        ppcc: pearson(sorted, z),
        tested_n: tested.len(),
        anderson_darling: anderson_darling_test(tested, normal),
        kolmogorov_smirnov: ks_test(tested, &normal),
    })
}

/// Both hypotheses for ascending-sorted values; `ln_sorted` is `Some` when all values are > 0.
pub fn goodness_of_fit(
    sorted: &[f64],
    ln_sorted: Option<&[f64]>,
    z: &[f64],
    unit: Unit,
    max_test_n: usize,
) -> GoodnessOfFit {
    let lognormal = match ln_sorted {
        Some(ln) => test_hypothesis(ln, z, unit, true, max_test_n),
        None => Outcome::unavailable("the lognormal hypothesis needs positive values only"),
    };
    GoodnessOfFit {
        plotting_position: PLOTTING_POSITION,
        normal: test_hypothesis(sorted, z, unit, false, max_test_n),
        lognormal,
    }
}

/// Probability-plot points (Figs. 15–16), thinned to at most a given number for charts.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbabilityPlot {
    /// Unit of the values.
    pub unit: Unit,
    /// Population size (the points are a rank-even subset when n is larger than the limit).
    pub n: usize,
    /// 1-based ranks of the points shown.
    pub rank: Vec<usize>,
    /// Standard normal variable of each point.
    pub z: Vec<f64>,
    /// The value.
    pub value: Vec<f64>,
    /// ln of the value (`None` where the value is not positive).
    pub ln_value: Vec<Option<f64>>,
}

impl Serialize for ProbabilityPlot {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let u = self.unit;
        let mut m = serializer.serialize_map(Some(6))?;
        m.serialize_entry("n", &self.n)?;
        m.serialize_entry("plotting_position", PLOTTING_POSITION)?;
        m.serialize_entry("rank", &self.rank)?;
        m.serialize_entry("z", &self.z)?;
        m.serialize_entry(&u.key("value"), &self.value)?;
        m.serialize_entry(&format!("ln_value_{}", u.suffix()), &self.ln_value)?;
        m.end()
    }
}

/// Probability-plot points of sorted values (at most `max_points`, always the extremes).
pub fn probability_plot(
    sorted: &[f64],
    z: &[f64],
    unit: Unit,
    max_points: usize,
) -> Outcome<ProbabilityPlot> {
    let n = sorted.len();
    if n < 2 || z.len() != n {
        return Outcome::unavailable(format!(
            "a probability plot needs at least 2 values (n = {n})"
        ));
    }
    let m = max_points.clamp(2, n);
    let mut ranks: Vec<usize> = (0..m)
        .map(|k| ((k as f64) * (n - 1) as f64 / (m - 1) as f64).round() as usize)
        .collect();
    ranks.dedup();
    let value: Vec<f64> = ranks.iter().map(|&i| sorted[i]).collect();
    Outcome::Available(ProbabilityPlot {
        unit,
        n,
        z: ranks.iter().map(|&i| z[i]).collect(),
        ln_value: value
            .iter()
            .map(|&v| if v > 0.0 { finite(v.ln()) } else { None })
            .collect(),
        value,
        rank: ranks.iter().map(|i| i + 1).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values computed independently in Python 3 (src/stats/reference_values.py),
    // from the textbook formulas: A² = −n − (1/n) Σ (2i−1)[ln F(x_i) + ln(1 − F(x_{n+1−i}))],
    // D = max_i max(i/n − F(x_i), F(x_i) − (i−1)/n), z_i = Φ⁻¹((i − 3/8)/(n + 1/4)).
    const SAMPLE: [f64; 10] = [1.2, 2.3, 2.9, 3.1, 3.8, 4.4, 5.0, 6.7, 8.9, 12.5];

    #[test]
    fn blom_positions_match_reference() {
        let z = blom_positions(10);
        // Φ⁻¹(0.625/10.25) = Φ⁻¹(0.0609756...) = −1.546635...
        assert!((z[0] + 1.546_635).abs() < 1e-5, "{}", z[0]);
        assert!((z[9] - 1.546_635).abs() < 1e-5);
        assert!((z[4] + 0.122_580_8).abs() < 1e-6, "{}", z[4]);
    }

    #[test]
    fn normal_and_lognormal_tests_match_reference() {
        let z = blom_positions(SAMPLE.len());
        let ln: Vec<f64> = SAMPLE.iter().map(|x| x.ln()).collect();
        let g = goodness_of_fit(&SAMPLE, Some(&ln), &z, Unit::Mrad, 20_000);
        let n = g.normal.as_ref().unwrap();
        let l = g.lognormal.as_ref().unwrap();
        assert!((n.location - 5.08).abs() < 1e-12);
        assert!((n.scale - REF_NORMAL_SD).abs() < 1e-9);
        assert!(
            (n.ppcc.unwrap() - REF_NORMAL_PPCC).abs() < 1e-6,
            "{:?}",
            n.ppcc
        );
        assert!((l.ppcc.unwrap() - REF_LN_PPCC).abs() < 1e-6, "{:?}", l.ppcc);
        let nad = n.anderson_darling.as_ref().unwrap();
        let lad = l.anderson_darling.as_ref().unwrap();
        assert!(
            (nad.statistic - REF_NORMAL_A2).abs() < 1e-6,
            "{}",
            nad.statistic
        );
        assert!(
            (lad.statistic - REF_LN_A2).abs() < 1e-6,
            "{}",
            lad.statistic
        );
        assert!(!nad.statistic_is_lower_bound);
        let nks = n.kolmogorov_smirnov.as_ref().unwrap();
        let lks = l.kolmogorov_smirnov.as_ref().unwrap();
        assert!(
            (nks.statistic - REF_NORMAL_D).abs() < 1e-6,
            "{}",
            nks.statistic
        );
        assert!((lks.statistic - REF_LN_D).abs() < 1e-6, "{}", lks.statistic);
        // This right-skewed sample is closer to lognormal than to normal.
        assert!(l.ppcc > n.ppcc);
        assert!(lad.statistic < nad.statistic);
    }

    // From src/stats/reference_values.py (an independent Python 3 stdlib implementation).
    const REF_NORMAL_SD: f64 = 3.253244534307251;
    const REF_NORMAL_PPCC: f64 = 0.9427171169589291;
    const REF_NORMAL_A2: f64 = 0.49200757301962383;
    const REF_NORMAL_D: f64 = 0.20980933520364342;
    const REF_LN_PPCC: f64 = 0.9932283759929624;
    const REF_LN_A2: f64 = 0.12728514272606972;
    const REF_LN_D: f64 = 0.0884818081841956;

    #[test]
    fn large_samples_are_tested_on_a_stratified_subsample() {
        // 1..=10 with a cap of 5: the middle of each block of 2 ranks → indices 1, 3, 5, 7, 9.
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        let z = blom_positions(10);
        let full = test_hypothesis(&v, &z, Unit::Mrad, false, 20_000)
            .ok()
            .unwrap();
        let capped = test_hypothesis(&v, &z, Unit::Mrad, false, 5).ok().unwrap();
        assert_eq!((full.tested_n, capped.tested_n), (10, 5));
        // The fit and the PPCC still use all values.
        assert_eq!(full.location, capped.location);
        assert_eq!(full.ppcc, capped.ppcc);
        let sub = [2.0, 4.0, 6.0, 8.0, 10.0];
        let d = Normal::new(full.location, full.scale).unwrap();
        let (a2, _) = anderson_darling(&sub, &d).unwrap();
        let ad = capped.anderson_darling.as_ref().unwrap();
        assert!((ad.statistic - a2).abs() < 1e-12);
    }

    #[test]
    fn far_tail_gives_a_lower_bound_not_infinity() {
        // One value √200 ≈ 14 sd out: its normal cdf rounds to 1, so ln(1 − F) would be −∞.
        let mut v: Vec<f64> = (0..200).map(|i| 1.0 + (i % 7) as f64 * 0.01).collect();
        v.push(1e6);
        v.sort_by(f64::total_cmp);
        let z = blom_positions(v.len());
        let t = test_hypothesis(&v, &z, Unit::Kn, false, 20_000);
        let ad = t.as_ref().unwrap().anderson_darling.as_ref().unwrap();
        assert!(ad.statistic.is_finite() && ad.statistic_is_lower_bound);
        assert!(ad.p_value < 1e-6);
        let json = serde_json::to_string(&t).unwrap();
        assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
    }

    #[test]
    fn degenerate_inputs_are_explained() {
        let z = blom_positions(2);
        assert!(test_hypothesis(&[1.0, 2.0], &z, Unit::Kn, false, 20_000)
            .reason()
            .unwrap()
            .contains("at least 3"));
        let z = blom_positions(4);
        assert!(test_hypothesis(&[1.0; 4], &z, Unit::Kn, false, 20_000)
            .reason()
            .unwrap()
            .contains("not all equal"));
        let g = goodness_of_fit(&[-1.0, 0.0, 1.0, 2.0], None, &z, Unit::Kn, 20_000);
        assert!(g.lognormal.reason().unwrap().contains("positive"));
        assert!(g.normal.is_available());
    }

    #[test]
    fn probability_plot_thins_by_rank_and_keeps_extremes() {
        let v: Vec<f64> = (1..=1000).map(f64::from).collect();
        let z = blom_positions(v.len());
        let p = probability_plot(&v, &z, Unit::Mrad, 11).ok().unwrap();
        assert_eq!(p.rank.len(), 11);
        assert_eq!(p.rank[0], 1);
        assert_eq!(*p.rank.last().unwrap(), 1000);
        assert_eq!(p.value[5], 501.0); // index round(5·999/10) = round(499.5) = 500, rank 501
        assert!((p.z[0] - z[0]).abs() < 1e-15);
        let small = probability_plot(&[1.0, 2.0, 3.0], &blom_positions(3), Unit::Mrad, 200)
            .ok()
            .unwrap();
        assert_eq!(small.rank, vec![1, 2, 3]);
        assert!(!probability_plot(&[1.0], &blom_positions(1), Unit::Mrad, 10).is_available());
    }
}
