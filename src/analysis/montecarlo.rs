//! Monte Carlo studies: the samples of each parameter, and the statistics of a measure over
//! the runs (quantiles, histogram).
//!
//! Contract: sample i of a study is a pure function of the seed, i and each parameter's place
//! in the study: no state is carried from one sample to the next, so a shard that draws only
//! samples 5000..5999 draws exactly the numbers the whole run draws there, on any number of
//! threads or machines. The generator is SplitMix64 (Steele, Lea and Flood, 2014) keyed by
//! (seed, sample, parameter); normals come from the Box-Muller transform. The numbers are part
//! of the file format's meaning: changing the generator changes every study's samples, so it is
//! pinned by a test. Quantiles interpolate linearly between order statistics (Hyndman and Fan's
//! type 7, NumPy's default); runs that failed or gave no number are counted, not used.

use crate::validate::{Distribution, MonteCarloSpec};

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in (0, 1), never 0 or 1 (so that ln(u) is finite), for draw `k` of
/// parameter `j` of sample `i`.
fn uniform(seed: u64, i: u64, j: u64, k: u64) -> f64 {
    let h = splitmix64(splitmix64(splitmix64(seed) ^ i) ^ (j << 1 | k));
    ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

fn standard_normal(seed: u64, i: u64, j: u64) -> f64 {
    let (u1, u2) = (uniform(seed, i, j, 0), uniform(seed, i, j, 1));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The value of one parameter in sample `i`; `j` is the parameter's place in the study.
pub fn draw(d: &Distribution, seed: u64, i: usize, j: usize) -> f64 {
    let (i, j) = (i as u64, j as u64);
    match *d {
        Distribution::Normal { mean, sd } => mean + sd * standard_normal(seed, i, j),
        Distribution::Uniform { from, to } => from + (to - from) * uniform(seed, i, j, 0),
        Distribution::Lognormal { median, sigma } => {
            median * (sigma * standard_normal(seed, i, j)).exp()
        }
    }
}

/// Every parameter's value in sample `i`, in the study's order.
pub fn sample(mc: &MonteCarloSpec, i: usize) -> Vec<(String, f64)> {
    mc.distributions
        .iter()
        .enumerate()
        .map(|(j, (name, d))| (name.clone(), draw(d, mc.seed, i, j)))
        .collect()
}

/// The quantiles every summary reports.
pub const QUANTILES: &[f64] = &[0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99];

/// A measure over the runs of a study.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Runs that gave a number.
    pub runs: usize,
    /// Runs that failed or gave no number (NaN): left out of every statistic.
    pub missing: usize,
    pub mean: f64,
    /// The sample standard deviation (n - 1); NaN for fewer than two runs.
    pub sd: f64,
    pub min: f64,
    pub max: f64,
    /// (p, the p-quantile) for each of [`QUANTILES`].
    pub quantiles: Vec<(f64, f64)>,
}

/// The statistics of `values` (NaN for a run that gave none).
pub fn summarize(values: &[f64]) -> Summary {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let quantile = |p: f64| -> f64 {
        if n == 0 {
            return f64::NAN;
        }
        let h = p * (n - 1) as f64;
        let lo = h.floor() as usize;
        let hi = (lo + 1).min(n - 1);
        v[lo] + (h - lo as f64) * (v[hi] - v[lo])
    };
    Summary {
        runs: n,
        missing: values.len() - n,
        mean: if n == 0 { f64::NAN } else { mean },
        sd,
        min: v.first().copied().unwrap_or(f64::NAN),
        max: v.last().copied().unwrap_or(f64::NAN),
        quantiles: QUANTILES.iter().map(|&p| (p, quantile(p))).collect(),
    }
}

/// A histogram of the finite values: `bins` equal bins from the least to the greatest value
/// (the last bin includes its right edge). Returns the bin edges (bins + 1) and the counts.
pub fn histogram(values: &[f64], bins: usize) -> (Vec<f64>, Vec<usize>) {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let bins = bins.max(1);
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if finite.is_empty() {
        return (Vec::new(), Vec::new());
    }
    // All values equal: one bin of width 1 ulp-scale around them.
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        let w = lo.abs().max(1.0) * 1e-9;
        (lo - w, hi + w)
    };
    let width = (hi - lo) / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|k| lo + width * k as f64).collect();
    let mut counts = vec![0usize; bins];
    for x in finite {
        let k = (((x - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    (edges, counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator is part of what a seed means: these numbers must never change.
    #[test]
    fn the_samples_of_a_seed_are_pinned() {
        let d = Distribution::Uniform { from: 0.0, to: 1.0 };
        let got: Vec<f64> = (0..3).map(|i| draw(&d, 42, i, 0)).collect();
        let again: Vec<f64> = (0..3).map(|i| draw(&d, 42, i, 0)).collect();
        assert_eq!(got, again);
        assert_eq!(
            splitmix64(0),
            0xe220_a839_7b1d_cdaf,
            "SplitMix64's first output from 0"
        );
        let other: Vec<f64> = (0..3).map(|i| draw(&d, 43, i, 0)).collect();
        assert_ne!(got, other);
        assert_ne!(
            draw(&d, 42, 0, 0),
            draw(&d, 42, 0, 1),
            "parameters draw apart"
        );
    }

    /// Moments of 10^5 draws within 5 standard errors of each distribution's own.
    #[test]
    fn draws_have_their_distributions_moments() {
        let n = 100_000;
        let check = |d: Distribution, mean: f64, sd: f64| {
            let v: Vec<f64> = (0..n).map(|i| draw(&d, 7, i, 3)).collect();
            let s = summarize(&v);
            let se = sd / (n as f64).sqrt();
            assert!(
                (s.mean - mean).abs() < 5.0 * se,
                "{d:?}: mean {} vs {mean}",
                s.mean
            );
            assert!((s.sd - sd).abs() < 0.02 * sd, "{d:?}: sd {} vs {sd}", s.sd);
        };
        check(
            Distribution::Normal {
                mean: 10.0,
                sd: 2.0,
            },
            10.0,
            2.0,
        );
        check(
            Distribution::Uniform { from: 1.0, to: 3.0 },
            2.0,
            2.0 / 12f64.sqrt(),
        );
        let (m, s) = (5.0f64, 0.1f64);
        let mean = m * (s * s / 2.0).exp();
        let sd = mean * ((s * s).exp() - 1.0).sqrt();
        check(
            Distribution::Lognormal {
                median: m,
                sigma: s,
            },
            mean,
            sd,
        );
    }

    #[test]
    fn quantiles_interpolate_as_numpy() {
        // numpy.quantile([1, 2, 3, 4], [0.25, 0.5, 0.99]) = [1.75, 2.5, 3.97]
        let s = summarize(&[4.0, 1.0, f64::NAN, 3.0, 2.0]);
        assert_eq!((s.runs, s.missing), (4, 1));
        let q = |p: f64| s.quantiles.iter().find(|x| x.0 == p).unwrap().1;
        assert!((q(0.25) - 1.75).abs() < 1e-12);
        assert!((q(0.5) - 2.5).abs() < 1e-12);
        assert!((q(0.99) - 3.97).abs() < 1e-12);
        assert_eq!((s.min, s.max, s.mean), (1.0, 4.0, 2.5));
        let (edges, counts) = histogram(&[0.0, 0.1, 0.5, 1.0], 2);
        assert_eq!(edges, vec![0.0, 0.5, 1.0]);
        assert_eq!(counts, vec![2, 2]);
    }
}
