//! Lognormal fits (Section 8, Figs. 15–17): maximum likelihood, moment conversion, densities.

use super::{finite, Outcome, Unit};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use statrs::distribution::{Continuous, ContinuousCDF, LogNormal};

/// A lognormal distribution of a quantity: ln(x / 1 unit) ~ Normal(μ, σ²).
#[derive(Clone, Debug, PartialEq)]
pub struct LognormalFit {
    /// Unit of x.
    pub unit: Unit,
    /// Number of values fitted (0 for a distribution given by moments, as in the forecast).
    pub n: usize,
    /// μ: mean of ln x (x in `unit`).
    pub mu: f64,
    /// σ: standard deviation of ln x (maximum likelihood: divisor n).
    pub sigma: f64,
}

impl LognormalFit {
    /// The statrs distribution (σ > 0 is guaranteed by construction).
    pub fn distribution(&self) -> Option<LogNormal> {
        LogNormal::new(self.mu, self.sigma).ok()
    }

    /// Mean exp(μ + σ²/2).
    pub fn mean(&self) -> f64 {
        (self.mu + 0.5 * self.sigma * self.sigma).exp()
    }

    /// Standard deviation mean · sqrt(exp(σ²) − 1).
    pub fn sd(&self) -> f64 {
        self.mean() * (self.sigma * self.sigma).exp_m1().sqrt()
    }

    /// Median exp(μ).
    pub fn median(&self) -> f64 {
        self.mu.exp()
    }

    /// Quantile at probability p ∈ (0, 1).
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if !(p > 0.0 && p < 1.0) {
            return None;
        }
        self.distribution().and_then(|d| finite(d.inverse_cdf(p)))
    }

    /// The lognormal with the given mean and standard deviation (σ² = ln(1 + CoV²)).
    pub fn from_mean_sd(unit: Unit, mean: f64, sd: f64) -> Outcome<LognormalFit> {
        if !(mean.is_finite() && mean > 0.0) {
            return Outcome::unavailable("a lognormal needs a positive, finite mean");
        }
        if !(sd.is_finite() && sd > 0.0) {
            return Outcome::unavailable("a lognormal needs a positive, finite standard deviation");
        }
        let cov = sd / mean;
        let sigma2 = (cov * cov).ln_1p();
        let sigma = sigma2.sqrt();
        let mu = mean.ln() - 0.5 * sigma2;
        match (finite(mu), finite(sigma)) {
            (Some(mu), Some(sigma)) if sigma > 0.0 => Outcome::Available(LognormalFit {
                unit,
                n: 0,
                mu,
                sigma,
            }),
            _ => Outcome::unavailable("mean and standard deviation out of numerical range"),
        }
    }
}

impl Serialize for LognormalFit {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let u = self.unit;
        let mut m = serializer.serialize_map(Some(8))?;
        m.serialize_entry("n", &self.n)?;
        m.serialize_entry(&format!("mu_ln_{}", u.suffix()), &self.mu)?;
        m.serialize_entry("sigma_ln", &self.sigma)?;
        m.serialize_entry(&u.key("mean"), &finite(self.mean()))?;
        m.serialize_entry(&u.key("sd"), &finite(self.sd()))?;
        m.serialize_entry("cov", &finite(self.sd() / self.mean()))?;
        m.serialize_entry(&u.key("median"), &finite(self.median()))?;
        m.end()
    }
}

/// Maximum-likelihood lognormal fit: μ = mean(ln x), σ² = mean((ln x − μ)²).
///
/// Needs n ≥ 2, every value > 0 and ln x not all equal.
pub fn fit_mle(values: &[f64], unit: Unit) -> Outcome<LognormalFit> {
    let n = values.len();
    if n < 2 {
        return Outcome::unavailable(format!("a lognormal fit needs at least 2 values (n = {n})"));
    }
    let non_positive = values.iter().filter(|x| x.is_nan() || **x <= 0.0).count();
    if non_positive > 0 {
        return Outcome::unavailable(format!(
            "a lognormal needs positive values: {non_positive} of {n} are zero or negative"
        ));
    }
    let ln: Vec<f64> = values.iter().map(|x| x.ln()).collect();
    fit_mle_ln(&ln, unit)
}

/// [`fit_mle`] on values already logged (all finite).
pub(crate) fn fit_mle_ln(ln: &[f64], unit: Unit) -> Outcome<LognormalFit> {
    let n = ln.len();
    if n < 2 {
        return Outcome::unavailable(format!("a lognormal fit needs at least 2 values (n = {n})"));
    }
    let mu = ln.iter().sum::<f64>() / n as f64;
    let var = ln.iter().map(|l| (l - mu) * (l - mu)).sum::<f64>() / n as f64;
    let sigma = var.sqrt();
    if !(sigma > 0.0 && sigma.is_finite() && mu.is_finite()) {
        return Outcome::unavailable("a lognormal fit needs values that are not all equal");
    }
    Outcome::Available(LognormalFit { unit, n, mu, sigma })
}

/// A fitted probability density on a grid, for charts (Fig. 17).
#[derive(Clone, Debug, PartialEq)]
pub struct Density {
    /// Unit of x (the pdf is per unit).
    pub unit: Unit,
    /// Grid of x values, ascending.
    pub x: Vec<f64>,
    /// pdf(x), per unit of x.
    pub pdf: Vec<f64>,
}

impl Serialize for Density {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let u = self.unit;
        let mut m = serializer.serialize_map(Some(3))?;
        m.serialize_entry("distribution", "lognormal")?;
        m.serialize_entry(&format!("x_{}", u.suffix()), &self.x)?;
        m.serialize_entry(&format!("pdf_per_{}", u.suffix()), &self.pdf)?;
        m.end()
    }
}

/// The fitted lognormal pdf on `points` equally spaced x from 0 to the 99.5 % quantile.
pub fn density(fit: &LognormalFit, points: usize) -> Outcome<Density> {
    let Some(d) = fit.distribution() else {
        return Outcome::unavailable("no valid lognormal to draw");
    };
    let points = points.clamp(2, 2000);
    let Some(top) = fit.quantile(0.995).filter(|t| *t > 0.0) else {
        return Outcome::unavailable("the 99.5 % quantile is out of numerical range");
    };
    let mut x = Vec::with_capacity(points);
    let mut pdf = Vec::with_capacity(points);
    for i in 0..points {
        let xi = top * i as f64 / (points - 1) as f64;
        // statrs gives pdf(0) = 0 for the lognormal; keep any non-finite value out of JSON.
        x.push(xi);
        pdf.push(finite(d.pdf(xi)).unwrap_or(0.0));
    }
    Outcome::Available(Density {
        unit: fit.unit,
        x,
        pdf,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use statrs::distribution::Normal;

    #[test]
    fn mle_by_hand() {
        // ln x = 0, 1, 2 → μ = 1, σ² = (1 + 0 + 1)/3 = 2/3.
        let v = [1.0, std::f64::consts::E, std::f64::consts::E.powi(2)];
        let f = fit_mle(&v, Unit::Mrad).ok().unwrap();
        assert!((f.mu - 1.0).abs() < 1e-12);
        assert!((f.sigma - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((f.median() - std::f64::consts::E).abs() < 1e-12);
        assert!((f.mean() - (1.0 + 1.0 / 3.0f64).exp()).abs() < 1e-12);
        let j = serde_json::to_value(&f).unwrap();
        assert!(j.get("mu_ln_mrad").is_some() && j.get("mean_mrad").is_some());
    }

    #[test]
    fn table2_moments_to_parameters() {
        // Table 2: mean 3.75 mrad, CoV 0.72 → σ² = ln(1.5184) = 0.417657..., μ = ln 3.75 − σ²/2.
        let f = LognormalFit::from_mean_sd(Unit::Mrad, 3.75, 0.72 * 3.75)
            .ok()
            .unwrap();
        let s2 = 1.5184f64.ln();
        assert!((f.sigma - s2.sqrt()).abs() < 1e-12);
        assert!((f.mu - (3.75f64.ln() - s2 / 2.0)).abs() < 1e-12);
        // and back
        assert!((f.mean() - 3.75).abs() < 1e-12);
        assert!((f.sd() - 2.7).abs() < 1e-12);
        assert!(!LognormalFit::from_mean_sd(Unit::Mrad, 0.0, 1.0).is_available());
        assert!(!LognormalFit::from_mean_sd(Unit::Mrad, 1.0, 0.0).is_available());
        assert!(!LognormalFit::from_mean_sd(Unit::Mrad, f64::NAN, 1.0).is_available());
    }

    #[test]
    fn mle_recovers_known_lognormal() {
        // A population drawn by inverse-transform sampling from LogNormal(1.11, 0.646)
        // (Table 2's distribution) with a fixed seed; n = 20 000.
        let (mu, sigma) = (1.11, 0.646);
        let std_normal = Normal::standard();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
        let n = 20_000;
        let v: Vec<f64> = (0..n)
            .map(|_| {
                let u: f64 = rng.random_range(1e-12..1.0);
                (mu + sigma * std_normal.inverse_cdf(u)).exp()
            })
            .collect();
        let f = fit_mle(&v, Unit::Mrad).ok().unwrap();
        // Standard errors: σ/√n = 0.0046 for μ, σ/√(2n) = 0.0032 for σ: allow 4 standard errors.
        assert!(
            (f.mu - mu).abs() < 4.0 * sigma / (n as f64).sqrt(),
            "mu {}",
            f.mu
        );
        assert!(
            (f.sigma - sigma).abs() < 4.0 * sigma / (2.0 * n as f64).sqrt(),
            "sigma {}",
            f.sigma
        );
    }

    #[test]
    fn unfit_populations_say_why() {
        assert!(fit_mle(&[1.0], Unit::Kn)
            .reason()
            .unwrap()
            .contains("at least 2"));
        assert!(fit_mle(&[1.0, 0.0, 2.0], Unit::Kn)
            .reason()
            .unwrap()
            .contains("1 of 3"));
        assert!(fit_mle(&[2.0, 2.0], Unit::Kn)
            .reason()
            .unwrap()
            .contains("not all equal"));
        assert!(fit_mle(&[1.0, f64::NAN], Unit::Kn).reason().is_some());
    }

    #[test]
    fn density_integrates_to_about_one() {
        let f = LognormalFit {
            unit: Unit::Kn,
            n: 0,
            mu: 3.0,
            sigma: 0.6,
        };
        let d = density(&f, 401).ok().unwrap();
        let dx = d.x[1] - d.x[0];
        let area: f64 = d.pdf.iter().sum::<f64>() * dx;
        // trapezoid ≈ 0.995 of the mass lies below the top of the grid
        assert!((area - 0.995).abs() < 0.005, "area {area}");
        assert_eq!(d.pdf[0], 0.0);
        let j = serde_json::to_value(&d).unwrap();
        assert!(j.get("x_kn").is_some() && j.get("pdf_per_kn").is_some());
    }
}
