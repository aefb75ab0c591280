//! Statistics of a weld population: per quantity (Table 2, Figs. 15–17), per speed and running
//! direction (Figs. 11, 14), pooled γ (Fig. 13, Eq. 41) and the mean force against speed (Fig. 18).

use super::descriptive::{summary, Summary};
use super::fit::{
    blom_positions, goodness_of_fit, probability_plot, GoodnessOfFit, ProbabilityPlot,
};
use super::lognormal::{density, fit_mle, fit_mle_ln, Density, LognormalFit};
use super::regression::{
    fit_ols, fit_through_origin, gamma_at_speed, pooled_gamma_all_points, pooled_gamma_from_slopes,
    GammaEstimate, LineFit,
};
use super::{finite, kmh_to_mps, Outcome, Unit};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// A train's running direction over a weld.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunDirection {
    /// Along increasing x.
    Forward,
    /// Along decreasing x.
    Reverse,
}

/// One computed result of one weld (for [`PopulationInput::from_records`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceRecord {
    /// Index of the weld in `inclinations_mrad`.
    pub weld: usize,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Running direction.
    pub direction: RunDirection,
    /// Max absolute dynamic force over the overpass, kN.
    pub max_abs_force_kn: f64,
}

/// Results at one speed, one entry per weld (`None` where not computed).
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedColumn {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Max abs force passing forward, kN, per weld.
    pub forward_kn: Vec<Option<f64>>,
    /// Max abs force passing in reverse, kN, per weld.
    pub reverse_kn: Vec<Option<f64>>,
}

/// A weld population, column-wise: one inclination per weld and, per speed, its forces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PopulationInput {
    /// Max absolute inclination of the smoothed profile (sample basis), mrad, per weld.
    pub inclinations_mrad: Vec<f64>,
    /// Per speed (any order), the forces of every weld.
    pub speeds: Vec<SpeedColumn>,
}

/// Speeds closer than this (km/h) are the same speed.
const SPEED_KEY_SCALE: f64 = 1e6;

fn speed_key(speed_kmh: f64) -> i64 {
    (speed_kmh * SPEED_KEY_SCALE).round() as i64
}

impl PopulationInput {
    /// Builds the columns from row-wise records (records naming an unknown weld are ignored).
    pub fn from_records(inclinations_mrad: Vec<f64>, records: &[ForceRecord]) -> Self {
        let n = inclinations_mrad.len();
        let mut cols: HashMap<i64, SpeedColumn> = HashMap::new();
        for r in records.iter().filter(|r| r.weld < n) {
            let c = cols
                .entry(speed_key(r.speed_kmh))
                .or_insert_with(|| SpeedColumn {
                    speed_kmh: r.speed_kmh,
                    forward_kn: vec![None; n],
                    reverse_kn: vec![None; n],
                });
            let slot = match r.direction {
                RunDirection::Forward => &mut c.forward_kn[r.weld],
                RunDirection::Reverse => &mut c.reverse_kn[r.weld],
            };
            *slot = Some(r.max_abs_force_kn);
        }
        let mut speeds: Vec<SpeedColumn> = cols.into_values().collect();
        speeds.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));
        PopulationInput {
            inclinations_mrad,
            speeds,
        }
    }
}

/// Tuning of the chart data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StatsOptions {
    /// Most probability-plot points per quantity.
    pub plot_points: usize,
    /// Grid points per density.
    pub density_points: usize,
    /// Most values the Anderson–Darling and Kolmogorov–Smirnov tests run on (see
    /// [`crate::stats::fit::test_hypothesis`]).
    pub max_test_n: usize,
}

impl Default for StatsOptions {
    fn default() -> Self {
        StatsOptions {
            plot_points: 200,
            density_points: 101,
            max_test_n: 20_000,
        }
    }
}

/// Everything about one quantity's distribution.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QuantityStats {
    /// Table 2 statistics and percentiles.
    pub summary: Outcome<Summary>,
    /// Maximum-likelihood lognormal.
    pub lognormal: Outcome<LognormalFit>,
    /// Normal and lognormal probability tests.
    pub goodness_of_fit: GoodnessOfFit,
    /// Probability-plot points.
    pub probability_plot: Outcome<ProbabilityPlot>,
    /// Fitted lognormal density (Fig. 17).
    pub density: Outcome<Density>,
}

/// Values of one statistic for one-direction and both-direction passes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ByDirection<T> {
    /// Trains passing forward only (the paper's Fig. 11).
    pub forward: T,
    /// Trains passing in reverse only.
    pub reverse: T,
    /// The larger of both directions per weld (Fig. 14); only welds computed both ways.
    pub both: T,
}

/// Force statistics at one speed for one direction choice.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DirectionStats {
    /// Welds with a result.
    pub n: usize,
    /// Distribution of the max abs dynamic force.
    pub force: QuantityStats,
    /// F = a·θ (Fig. 11).
    pub through_origin: Outcome<LineFit>,
    /// F = b + a·θ.
    pub ols: Outcome<LineFit>,
    /// γ = a / V of the line through the origin.
    pub gamma: Outcome<GammaEstimate>,
}

/// Statistics at one speed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpeedStats {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Mean force over both directions divided by the forward mean (the paper: 1.05–1.10).
    pub both_over_forward_mean_ratio: Option<f64>,
    /// Per direction choice.
    #[serde(flatten)]
    pub directions: ByDirection<DirectionStats>,
}

/// γ pooled over all speeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PooledGamma {
    /// Speeds contributing.
    pub speeds: usize,
    /// One line through the origin of F against V·θ over every (weld, speed) point.
    pub all_points: Outcome<GammaEstimate>,
    /// The per-speed slopes a(V) fitted as γ·V (Fig. 13b).
    pub from_speed_slopes: Outcome<GammaEstimate>,
}

/// One point of Fig. 18.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeanForcePoint {
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Welds.
    pub n: usize,
    /// Mean max abs dynamic force, kN.
    pub mean_kn: f64,
    /// Its standard deviation, kN.
    pub sd_kn: Option<f64>,
}

/// Mean force against speed (Fig. 18) with its lines.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeanForceVsSpeed {
    /// One point per speed with results.
    pub points: Vec<MeanForcePoint>,
    /// mean F = b + a·V (V in m/s).
    pub ols: Outcome<LineFit>,
    /// mean F = a·V.
    pub through_origin: Outcome<LineFit>,
}

/// The statistics of a weld population.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PopulationStatistics {
    /// Welds in the population (latest measurement each).
    pub welds: usize,
    /// Welds with at least one computed result.
    pub welds_with_results: usize,
    /// Distribution of the max abs inclination (5 mm basis, smoothed), mrad.
    pub inclination: QuantityStats,
    /// Per speed, ascending.
    pub speeds: Vec<SpeedStats>,
    /// γ pooled over speeds.
    pub pooled_gamma: ByDirection<PooledGamma>,
    /// Fig. 18.
    pub mean_force_vs_speed: ByDirection<MeanForceVsSpeed>,
}

impl PopulationStatistics {
    /// The pooled γ (one running direction, all points) when at least `min_welds` welds
    /// have results; what the forecast uses when the request gives none.
    pub fn pooled_gamma_for_forecast(&self, min_welds: usize) -> Option<f64> {
        if self.welds_with_results < min_welds {
            return None;
        }
        self.pooled_gamma
            .forward
            .all_points
            .as_ref()
            .map(|g| g.gamma)
            .filter(|g| g.is_finite() && *g > 0.0)
    }
}

/// Standard normal plotting positions shared by every quantity of the same size.
#[derive(Default)]
struct ZCache(Mutex<HashMap<usize, Arc<Vec<f64>>>>);

impl ZCache {
    fn get(&self, n: usize) -> Arc<Vec<f64>> {
        // Held while computing, so that parallel sets of the same n compute it once.
        let mut m = match self.0.lock() {
            Ok(m) => m,
            Err(poisoned) => poisoned.into_inner(),
        };
        m.entry(n)
            .or_insert_with(|| Arc::new(blom_positions(n)))
            .clone()
    }
}

fn quantity_stats(
    mut values: Vec<f64>,
    unit: Unit,
    z: &ZCache,
    opt: StatsOptions,
) -> QuantityStats {
    values.sort_unstable_by(f64::total_cmp);
    let sorted = values;
    let n = sorted.len();
    let zs = z.get(n);
    let positive = n > 0 && sorted[0] > 0.0;
    let ln_sorted: Option<Vec<f64>> = positive.then(|| sorted.iter().map(|v| v.ln()).collect());
    let lognormal = match &ln_sorted {
        Some(ln) => fit_mle_ln(ln, unit),
        None => fit_mle(&sorted, unit),
    };
    let density = match &lognormal {
        Outcome::Available(f) => density(f, opt.density_points),
        Outcome::Unavailable(r) => Outcome::unavailable(format!("no lognormal fit: {r}")),
    };
    QuantityStats {
        summary: summary(&sorted, unit),
        goodness_of_fit: goodness_of_fit(&sorted, ln_sorted.as_deref(), &zs, unit, opt.max_test_n),
        probability_plot: probability_plot(&sorted, &zs, unit, opt.plot_points),
        lognormal,
        density,
    }
}

/// One (speed, direction) set for pooling: V in m/s, the inclinations and the forces.
type SetData = (f64, Vec<f64>, Vec<f64>);

/// Pairs (θ, F) of one direction choice at one speed.
fn pairs(inc: &[f64], col: &SpeedColumn, dir: Option<RunDirection>) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(inc.len());
    let mut y = Vec::with_capacity(inc.len());
    for (i, &theta) in inc.iter().enumerate() {
        let f = col.forward_kn.get(i).copied().flatten();
        let r = col.reverse_kn.get(i).copied().flatten();
        let v = match dir {
            Some(RunDirection::Forward) => f,
            Some(RunDirection::Reverse) => r,
            None => match (f, r) {
                (Some(a), Some(b)) => Some(a.max(b)),
                _ => None,
            },
        };
        if let Some(v) = v.filter(|v| v.is_finite()) {
            if theta.is_finite() {
                x.push(theta);
                y.push(v);
            }
        }
    }
    (x, y)
}

fn direction_stats(
    x: Vec<f64>,
    y: Vec<f64>,
    speed_mps: f64,
    z: &ZCache,
    opt: StatsOptions,
) -> DirectionStats {
    let through_origin = fit_through_origin(&x, &y, "mrad", "kn");
    let ols = fit_ols(&x, &y, "mrad", "kn");
    let gamma = match &through_origin {
        Outcome::Available(o) => gamma_at_speed(o, speed_mps),
        Outcome::Unavailable(r) => Outcome::unavailable(format!("no line through the origin: {r}")),
    };
    DirectionStats {
        n: y.len(),
        force: quantity_stats(y, Unit::Kn, z, opt),
        through_origin,
        ols,
        gamma,
    }
}

/// Pooled γ of one direction choice from the (V, θ, F) sets of every speed and their slopes.
fn pooled(inputs: &[SetData], slopes: &[(f64, f64)]) -> PooledGamma {
    let (mut vt, mut f) = (Vec::new(), Vec::new());
    for (v, x, y) in inputs {
        vt.extend(x.iter().map(|t| v * t));
        f.extend_from_slice(y);
    }
    let (sv, sa): (Vec<f64>, Vec<f64>) = slopes.iter().copied().unzip();
    PooledGamma {
        speeds: inputs.iter().filter(|(_, x, _)| !x.is_empty()).count(),
        all_points: if f.is_empty() {
            Outcome::unavailable("no computed forces in this population")
        } else {
            pooled_gamma_all_points(&vt, &f)
        },
        from_speed_slopes: pooled_gamma_from_slopes(&sv, &sa),
    }
}

fn mean_force_vs_speed(points: Vec<MeanForcePoint>) -> MeanForceVsSpeed {
    let x: Vec<f64> = points.iter().map(|p| p.speed_mps).collect();
    let y: Vec<f64> = points.iter().map(|p| p.mean_kn).collect();
    let (ols, through_origin) = if points.len() < 2 {
        let r = format!(
            "the line of mean force against speed needs at least 2 speeds ({} available)",
            points.len()
        );
        (Outcome::unavailable(r.clone()), Outcome::unavailable(r))
    } else {
        (
            fit_ols(&x, &y, "mps", "kn"),
            fit_through_origin(&x, &y, "mps", "kn"),
        )
    };
    MeanForceVsSpeed {
        points,
        ols,
        through_origin,
    }
}

/// Computes every statistic of a population (parallel over speeds and directions).
pub fn population_statistics(input: &PopulationInput, opt: StatsOptions) -> PopulationStatistics {
    let inc = &input.inclinations_mrad;
    let z = ZCache::default();
    let mut cols: Vec<&SpeedColumn> = input.speeds.iter().collect();
    cols.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));

    let welds_with_results = (0..inc.len())
        .filter(|&i| {
            cols.iter().any(|c| {
                c.forward_kn.get(i).copied().flatten().is_some()
                    || c.reverse_kn.get(i).copied().flatten().is_some()
            })
        })
        .count();

    const DIRS: [Option<RunDirection>; 3] = [
        Some(RunDirection::Forward),
        Some(RunDirection::Reverse),
        None,
    ];

    // All (speed, direction) sets and the inclination at once, in parallel.
    let (inclination, per_speed): (QuantityStats, Vec<Vec<(DirectionStats, SetData)>>) =
        rayon::join(
            || {
                let v: Vec<f64> = inc.iter().copied().filter(|v| v.is_finite()).collect();
                quantity_stats(v, Unit::Mrad, &z, opt)
            },
            || {
                cols.par_iter()
                    .map(|c| {
                        let v = kmh_to_mps(c.speed_kmh);
                        DIRS.par_iter()
                            .map(|d| {
                                let (x, y) = pairs(inc, c, *d);
                                let s = direction_stats(x.clone(), y.clone(), v, &z, opt);
                                (s, (v, x, y))
                            })
                            .collect()
                    })
                    .collect()
            },
        );

    let mut speeds = Vec::with_capacity(cols.len());
    // Per direction index: (V, x, y) for pooling, the slope at each speed, and Fig. 18 points.
    let mut pool_in: [Vec<SetData>; 3] = Default::default();
    let mut slopes: [Vec<(f64, f64)>; 3] = Default::default();
    let mut means: [Vec<MeanForcePoint>; 3] = Default::default();
    for (c, mut sets) in cols.iter().zip(per_speed) {
        let speed_mps = kmh_to_mps(c.speed_kmh);
        for (k, (s, (v, x, y))) in sets.iter_mut().enumerate() {
            if let Some(o) = s.through_origin.as_ref() {
                slopes[k].push((*v, o.slope));
            }
            if let Some(sm) = s.force.summary.as_ref() {
                means[k].push(MeanForcePoint {
                    speed_kmh: c.speed_kmh,
                    speed_mps,
                    n: sm.n,
                    mean_kn: sm.mean,
                    sd_kn: sm.sd,
                });
            }
            pool_in[k].push((*v, std::mem::take(x), std::mem::take(y)));
        }
        let mut it = sets.into_iter().map(|(s, _)| s);
        let (Some(forward), Some(reverse), Some(both)) = (it.next(), it.next(), it.next()) else {
            continue;
        };
        let ratio = match (forward.force.summary.as_ref(), both.force.summary.as_ref()) {
            (Some(f), Some(b)) if f.mean > 0.0 => finite(b.mean / f.mean),
            _ => None,
        };
        speeds.push(SpeedStats {
            speed_kmh: c.speed_kmh,
            speed_mps,
            both_over_forward_mean_ratio: ratio,
            directions: ByDirection {
                forward,
                reverse,
                both,
            },
        });
    }

    let pooled_gamma = ByDirection {
        forward: pooled(&pool_in[0], &slopes[0]),
        reverse: pooled(&pool_in[1], &slopes[1]),
        both: pooled(&pool_in[2], &slopes[2]),
    };
    let [m0, m1, m2] = means;
    PopulationStatistics {
        welds: inc.len(),
        welds_with_results,
        inclination,
        speeds,
        pooled_gamma,
        mean_force_vs_speed: ByDirection {
            forward: mean_force_vs_speed(m0),
            reverse: mean_force_vs_speed(m1),
            both: mean_force_vs_speed(m2),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use statrs::distribution::{ContinuousCDF, Normal};

    /// Table 2's inclination distribution (mean 3.75 mrad, CoV 0.72) and forces
    /// F = γ·V·θ·e^(ε) with ln-noise ε ~ N(−s²/2, s²) (mean 1), reverse a little lower.
    fn synthetic(n: usize, gamma: f64, seed: u64) -> PopulationInput {
        let s2 = (1.0f64 + 0.72 * 0.72).ln();
        let (mu, sigma) = (3.75f64.ln() - s2 / 2.0, s2.sqrt());
        let std = Normal::standard();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut draw =
            |m: f64, s: f64| (m + s * std.inverse_cdf(rng.random_range(1e-12..1.0))).exp();
        let inc: Vec<f64> = (0..n).map(|_| draw(mu, sigma)).collect();
        let noise = 0.2f64;
        let mut recs = Vec::new();
        for v_kmh in [40.0, 80.0, 140.0, 200.0, 300.0] {
            let v = v_kmh / 3.6;
            for (i, t) in inc.iter().enumerate() {
                let f = gamma * v * t * draw(-noise * noise / 2.0, noise);
                let r = gamma * v * t * draw(-noise * noise / 2.0 - 0.05, noise);
                recs.push(ForceRecord {
                    weld: i,
                    speed_kmh: v_kmh,
                    direction: RunDirection::Forward,
                    max_abs_force_kn: f,
                });
                recs.push(ForceRecord {
                    weld: i,
                    speed_kmh: v_kmh,
                    direction: RunDirection::Reverse,
                    max_abs_force_kn: r,
                });
            }
        }
        PopulationInput::from_records(inc, &recs)
    }

    #[test]
    fn synthetic_population_recovers_its_parameters() {
        let p = synthetic(3000, 0.19, 7);
        let s = population_statistics(&p, StatsOptions::default());
        assert_eq!(s.welds, 3000);
        assert_eq!(s.welds_with_results, 3000);
        assert_eq!(s.speeds.len(), 5);
        // Inclination: lognormal with σ = 0.646, mean 3.75 (sampling error ≈ 1.3 % of the mean).
        let fit = s.inclination.lognormal.as_ref().unwrap();
        assert!((fit.sigma - 0.6463).abs() < 0.03, "sigma {}", fit.sigma);
        let sm = s.inclination.summary.as_ref().unwrap();
        assert!((sm.mean - 3.75).abs() < 0.15, "mean {}", sm.mean);
        // Lognormal hypothesis fits far better than the normal one (Fig. 15).
        let g = &s.inclination.goodness_of_fit;
        let (n, l) = (g.normal.as_ref().unwrap(), g.lognormal.as_ref().unwrap());
        assert!(l.ppcc.unwrap() > 0.998 && n.ppcc.unwrap() < l.ppcc.unwrap());
        assert!(l.anderson_darling.as_ref().unwrap().p_value > 0.01);
        assert!(n.anderson_darling.as_ref().unwrap().p_value < 1e-6);
        // γ recovered per speed and pooled (true 0.19; forward noise has mean 1).
        for sp in &s.speeds {
            let gmm = sp.directions.forward.gamma.as_ref().unwrap();
            assert!(
                (gmm.gamma - 0.19).abs() < 0.01,
                "{} km/h: {}",
                sp.speed_kmh,
                gmm.gamma
            );
            let (lo, hi) = gmm.ci95.unwrap();
            assert!(lo < gmm.gamma && gmm.gamma < hi);
            let ratio = sp.both_over_forward_mean_ratio.unwrap();
            assert!(ratio > 1.0 && ratio < 1.2, "{ratio}");
        }
        let pooled = s.pooled_gamma.forward.all_points.as_ref().unwrap();
        assert!((pooled.gamma - 0.19).abs() < 0.005, "{}", pooled.gamma);
        let (lo, hi) = pooled.ci95.unwrap();
        assert!(lo < pooled.gamma && pooled.gamma < hi && hi - lo < 0.01);
        let slopes = s.pooled_gamma.forward.from_speed_slopes.as_ref().unwrap();
        assert!((slopes.gamma - 0.19).abs() < 0.005);
        assert!(s.pooled_gamma.reverse.all_points.as_ref().unwrap().gamma < pooled.gamma);
        assert!(s.pooled_gamma.both.all_points.as_ref().unwrap().gamma > pooled.gamma);
        assert_eq!(s.pooled_gamma_for_forecast(30), Some(pooled.gamma));
        // Fig. 18: mean force linear in speed, through the origin.
        let m = &s.mean_force_vs_speed.forward;
        assert_eq!(m.points.len(), 5);
        let ols = m.ols.as_ref().unwrap();
        assert!(ols.r_squared.unwrap() > 0.999);
        assert!((m.through_origin.as_ref().unwrap().slope - 0.19 * sm.mean).abs() < 0.03);
        // JSON: finite numbers only.
        let j = serde_json::to_string(&s).unwrap();
        assert!(!j.contains("NaN") && !j.contains("inf"));
        assert!(j.contains("\"gamma_kn_per_mps_mrad\""));
    }

    #[test]
    fn degenerate_populations_answer_with_reasons() {
        let opt = StatsOptions::default();
        // Empty.
        let e = population_statistics(&PopulationInput::default(), opt);
        assert_eq!(e.welds, 0);
        assert!(!e.inclination.summary.is_available());
        assert!(e.pooled_gamma.forward.all_points.reason().is_some());
        assert_eq!(e.pooled_gamma_for_forecast(30), None);
        // One weld with results.
        let one = PopulationInput::from_records(
            vec![2.0],
            &[ForceRecord {
                weld: 0,
                speed_kmh: 140.0,
                direction: RunDirection::Forward,
                max_abs_force_kn: 15.0,
            }],
        );
        let s = population_statistics(&one, opt);
        assert_eq!(s.welds_with_results, 1);
        let d = &s.speeds[0].directions;
        assert_eq!(d.forward.n, 1);
        assert_eq!(d.reverse.n, 0);
        assert!(d
            .forward
            .through_origin
            .reason()
            .unwrap()
            .contains("at least 2"));
        assert!(d.both.force.summary.reason().is_some());
        assert!(s
            .mean_force_vs_speed
            .forward
            .ols
            .reason()
            .unwrap()
            .contains("2 speeds"));
        // Equal values and zero forces.
        let flat = PopulationInput::from_records(
            vec![1.0; 4],
            &(0..4)
                .map(|i| ForceRecord {
                    weld: i,
                    speed_kmh: 80.0,
                    direction: RunDirection::Forward,
                    max_abs_force_kn: 0.0,
                })
                .collect::<Vec<_>>(),
        );
        let s = population_statistics(&flat, opt);
        assert!(s
            .inclination
            .lognormal
            .reason()
            .unwrap()
            .contains("not all equal"));
        let f = &s.speeds[0].directions.forward;
        assert!(f
            .force
            .lognormal
            .reason()
            .unwrap()
            .contains("zero or negative"));
        assert!(f.ols.reason().unwrap().contains("equal"));
        assert_eq!(f.through_origin.as_ref().unwrap().slope, 0.0);
        for st in [&e, &s] {
            let j = serde_json::to_string(st).unwrap();
            assert!(!j.contains("NaN"), "{j}");
        }
    }

    #[test]
    fn records_are_grouped_by_speed_and_unknown_welds_ignored() {
        let p = PopulationInput::from_records(
            vec![1.0, 2.0],
            &[
                ForceRecord {
                    weld: 1,
                    speed_kmh: 140.0,
                    direction: RunDirection::Reverse,
                    max_abs_force_kn: 3.0,
                },
                ForceRecord {
                    weld: 0,
                    speed_kmh: 40.0,
                    direction: RunDirection::Forward,
                    max_abs_force_kn: 1.0,
                },
                ForceRecord {
                    weld: 5,
                    speed_kmh: 40.0,
                    direction: RunDirection::Forward,
                    max_abs_force_kn: 9.0,
                },
            ],
        );
        assert_eq!(p.speeds.len(), 2);
        assert_eq!(p.speeds[0].speed_kmh, 40.0);
        assert_eq!(p.speeds[0].forward_kn, vec![Some(1.0), None]);
        assert_eq!(p.speeds[1].reverse_kn, vec![None, Some(3.0)]);
    }
}
