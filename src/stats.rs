//! The statistics behind every report (docs/metrics.md), each written once: the 0.975
//! quantiles of the normal and Student-t distributions, the mean with its t interval
//! ([`Stats::of`]), the Wilson score interval of a rate ([`wilson95`], [`Stats::proportion`]),
//! the median with its distribution-free interval from order statistics ([`median`],
//! [`median_ci95`]), and the central interval of χ² that bounds a consistent filter's ANEES
//! ([`chi_square95`], [`anees_band`]).
//!
//! Every function takes a sample as a slice (or counts) and returns plain numbers or a small
//! `Copy` value; none allocates beyond a sorted copy of its input. All of them are 95%
//! two-sided. Tests against reference values (statrs, published tables) are at the end of
//! this file. Tests between two estimators on the same seeds (a signed-rank test on the
//! per-seed differences, a correction over many comparisons) take the same shape —
//! `fn(&[f64]) -> …` over paired differences or p-values — and belong here too.

use crate::{Error, Result};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF, StudentsT};

/// The 0.975 quantile of the standard normal distribution (two-sided 95%).
pub const Z_975: f64 = 1.959_963_984_540_054;

/// The 0.975 quantile of Student's t with `dof` degrees of freedom (two-sided 95%); NaN
/// when `dof` is not positive.
pub fn t_975(dof: f64) -> f64 {
    StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |d| d.inverse_cdf(0.975))
}

/// The central 95% interval of χ² with `dof` degrees of freedom: its 0.025 and 0.975
/// quantiles. Above 10⁵ degrees of freedom by Wilson–Hilferty — (X/k)^(1/3) is close to normal
/// with mean 1 − 2/(9k) and variance 2/(9k) — exact to many digits at that size. NaNs when
/// `dof` is not positive.
pub fn chi_square95(dof: f64) -> (f64, f64) {
    let quantile = |p: f64, z: f64| -> f64 {
        if dof <= 1e5 {
            ChiSquared::new(dof).map_or(f64::NAN, |d| d.inverse_cdf(p))
        } else {
            let v = 2.0 / (9.0 * dof);
            dof * (1.0 - v + z * v.sqrt()).powi(3)
        }
    };
    (quantile(0.025, -Z_975), quantile(0.975, Z_975))
}

/// The 95% band of the ANEES of a consistent filter: if the `samples` NEES values averaged
/// (runs × steps, taken as independent) are each χ² with `dim` degrees of freedom, their sum
/// is χ² with `dim · samples`, so the band is its [`chi_square95`] interval over `samples`.
/// Steps of one run are correlated, so with `samples` = runs × steps the band is a lower
/// bound of the spread; `samples` = runs is the conservative choice.
///
/// # Errors
/// [`Error::Usage`] if `dim` or `samples` is zero.
pub fn anees_band(dim: usize, samples: u64) -> Result<(f64, f64)> {
    if dim == 0 || samples == 0 {
        return Err(Error::Usage(format!(
            "ANEES band: dimension {dim} and samples {samples} must be positive"
        )));
    }
    let (lo, hi) = chi_square95(dim as f64 * samples as f64);
    Ok((lo / samples as f64, hi / samples as f64))
}

/// The 95% Wilson score interval of a share of `successes` in `n` trials, which stays inside
/// 0–1 and is not empty at 0 or n successes (0 of 10: 0 to 0.278; at 0 or n the end is
/// exactly 0 or 1). NaNs for `n = 0`; `successes` above `n` count as `n`.
pub fn wilson95(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (k, nf) = (successes.min(n) as f64, n as f64);
    let p = k / nf;
    let z2 = Z_975 * Z_975;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = Z_975 / (1.0 + z2 / nf) * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let (low, high) = ((centre - half).max(0.0), (centre + half).min(1.0));
    // At 0 or n successes the ends are exactly 0 or 1 (rounding aside).
    let low = if successes == 0 { 0.0 } else { low };
    let high = if successes >= n { 1.0 } else { high };
    (low, high)
}

/// The median of `xs` (any order; +∞ allowed, NaN not expected): the middle value, or for an
/// even count the mean of the two middle values (+∞ if either is). NaN for no values.
pub fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => {
            let (a, b) = (v[n / 2 - 1], v[n / 2]);
            if a.is_infinite() || b.is_infinite() { f64::INFINITY } else { (a + b) / 2.0 }
        }
    }
}

/// A distribution-free confidence interval of the median of `xs`: the order statistics
/// (x₍ₖ₎, x₍ₙ₊₁₋ₖ₎) with the largest k whose coverage 1 − 2·P(B < k), B ~ Binomial(n, ½),
/// is at least 95%. Below 6 values no such k exists and the interval is (min, max), whose
/// coverage is then less than 95%. Returns (low, high, coverage); NaNs for no values.
pub fn median_ci95(xs: &[f64]) -> (f64, f64, f64) {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let Ok(b) = Binomial::new(0.5, n as u64) else {
        return (v[0], v[n - 1], f64::NAN);
    };
    // P(B < k) = cdf(k − 1); k runs up while the tail stays within 2.5%.
    let mut k = 1;
    while k < n.div_ceil(2) && b.cdf(k as u64) <= 0.025 {
        k += 1;
    }
    let coverage = 1.0 - 2.0 * b.cdf(k as u64 - 1);
    (v[k - 1], v[n - k], coverage)
}

/// Mean, standard deviation and a 95% confidence interval of a sample (non-finite values
/// skipped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Number of finite values.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for n < 2.
    pub std: f64,
    /// Half-width of the Student-t 95% confidence interval of the mean; NaN for n < 2, and
    /// NaN for a proportion ([`Stats::proportion`]), whose interval is not symmetric.
    pub ci95: f64,
    /// Lower end of the 95% confidence interval (NaN where `ci95` is NaN for a mean).
    pub low: f64,
    /// Upper end of the 95% confidence interval.
    pub high: f64,
}

impl Stats {
    /// Statistics of the finite values of `xs`, with the Student-t interval of the mean
    /// ([`t_975`] with n − 1 degrees of freedom).
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self { n, mean: f64::NAN, std: f64::NAN, ci95: f64::NAN, low: f64::NAN, high: f64::NAN };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Self { n, mean, std: f64::NAN, ci95: f64::NAN, low: f64::NAN, high: f64::NAN };
        }
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let std = var.sqrt();
        let ci95 = t_975((n - 1) as f64) * std / (n as f64).sqrt();
        Self { n, mean, std, ci95, low: mean - ci95, high: mean + ci95 }
    }

    /// The share of `successes` in `n` trials with its 95% Wilson score interval
    /// ([`wilson95`]). `std` is the sample standard deviation of the 0/1 values; `ci95` is
    /// NaN (the interval is not symmetric about the share). `n = 0` gives NaN everywhere.
    pub fn proportion(successes: usize, n: usize) -> Self {
        if n == 0 {
            return Self { n, mean: f64::NAN, std: f64::NAN, ci95: f64::NAN, low: f64::NAN, high: f64::NAN };
        }
        let (k, nf) = (successes.min(n) as f64, n as f64);
        let p = k / nf;
        let std = if n < 2 {
            f64::NAN
        } else {
            (k * (1.0 - p) * (1.0 - p) + (nf - k) * p * p).sqrt() / (nf - 1.0).sqrt()
        };
        let (low, high) = wilson95(successes, n);
        Self { n, mean: p, std, ci95: f64::NAN, low, high }
    }
}

#[cfg(test)]
// The exact values checked are exact: order statistics are elements of the sample, and the
// Wilson ends at 0 or n successes are set to 0 and 1.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use statrs::distribution::Normal;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn z_975_is_the_normal_quantile() {
        let n = Normal::new(0.0, 1.0).unwrap();
        assert!(close(Z_975, n.inverse_cdf(0.975), 1e-12), "{}", n.inverse_cdf(0.975));
        // Tables: 1.959963985.
        assert!(close(Z_975, 1.959_963_985, 1e-9));
    }

    #[test]
    fn t_975_matches_the_t_table() {
        // Two-sided 95% critical values of t (tables, 10 digits).
        for (dof, t) in
            [(1.0, 12.706_204_736), (2.0, 4.302_652_730), (7.0, 2.364_624_252), (30.0, 2.042_272_456)]
        {
            assert!(close(t_975(dof), t, 1e-8), "t_975({dof}) = {}", t_975(dof));
        }
        // t(120) = 1.980 (tables), on its way to the normal quantile.
        assert!(close(t_975(120.0), 1.979_930, 1e-6) && t_975(120.0) > Z_975);
        assert!(t_975(0.0).is_nan());
    }

    #[test]
    fn mean_interval_is_student_t() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, s² = 32/7, half-width t(7)·s/√8.
        let s = Stats::of([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0, f64::NAN, f64::INFINITY]);
        assert_eq!((s.n, s.mean), (8, 5.0));
        let sd = (32.0_f64 / 7.0).sqrt();
        assert!(close(s.std, sd, 1e-12));
        assert!(close(s.ci95, 2.364_624_252 * sd / 8f64.sqrt(), 1e-8));
        assert_eq!((s.low, s.high), (s.mean - s.ci95, s.mean + s.ci95));
        assert!(Stats::of([1.0]).ci95.is_nan() && Stats::of([]).mean.is_nan());
    }

    #[test]
    fn wilson_matches_published_intervals() {
        // 5 of 10: 0.2366 to 0.7634; 0 of 10: 0 to 0.2775; 10 of 10: 0.7225 to 1
        // (Wilson 1927; Newcombe 1998, table I).
        let lo_hi = wilson95(5, 10);
        let (lo, hi) = lo_hi;
        assert!(close(lo, 0.2366, 1e-4) && close(hi, 0.7634, 1e-4), "{lo} {hi}");
        assert_eq!(wilson95(0, 10).0, 0.0);
        assert!(close(wilson95(0, 10).1, 0.2775, 1e-4));
        assert!(close(wilson95(10, 10).0, 0.7225, 1e-4) && wilson95(10, 10).1 == 1.0);
        // 81 of 263 (Newcombe's example): 0.2553 to 0.3662.
        let (lo, hi) = wilson95(81, 263);
        assert!(close(lo, 0.2553, 1e-4) && close(hi, 0.3662, 1e-4), "{lo} {hi}");
        assert!(wilson95(0, 0).0.is_nan());
        let p = Stats::proportion(5, 10);
        assert_eq!((p.mean, p.low, p.high), (0.5, lo_hi.0, lo_hi.1));
        assert!(p.ci95.is_nan());
    }

    #[test]
    fn median_of_odd_even_and_infinite_samples() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[1.0, f64::INFINITY, 2.0, f64::INFINITY]), f64::INFINITY);
        assert_eq!(median(&[1.0, 2.0, 3.0, f64::INFINITY]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn median_interval_is_the_order_statistic_table() {
        // n = 20: (x₍₆₎, x₍₁₅₎) with coverage 1 − 2·P(B ≤ 5) = 0.9586 (Conover, table A3).
        let xs: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        let (lo, hi, cov) = median_ci95(&xs);
        assert_eq!((lo, hi), (6.0, 15.0));
        assert!(close(cov, 0.958_610_5, 1e-6), "{cov}");
        // n = 6: (x₍₁₎, x₍₆₎), coverage 1 − 2/64.
        let (lo, hi, cov) = median_ci95(&[6.0, 5.0, 4.0, 3.0, 2.0, 1.0]);
        assert_eq!((lo, hi), (1.0, 6.0));
        assert!(close(cov, 1.0 - 2.0 / 64.0, 1e-12), "{cov}");
        // Below 6 values the range, with coverage under 95%.
        let (lo, hi, cov) = median_ci95(&[2.0, f64::INFINITY, 1.0]);
        assert_eq!((lo, hi), (1.0, f64::INFINITY));
        assert!(cov < 0.95);
        assert!(median_ci95(&[]).0.is_nan());
    }

    #[test]
    fn chi_square_band_matches_the_table() {
        // χ²(4): 0.4844 and 11.143; χ²(10): 3.247 and 20.483 (tables).
        let (lo, hi) = chi_square95(4.0);
        assert!(close(lo, 0.484_418, 1e-4) && close(hi, 11.143_29, 1e-3), "{lo} {hi}");
        let (lo, hi) = chi_square95(10.0);
        assert!(close(lo, 3.247, 1e-3) && close(hi, 20.483, 1e-3), "{lo} {hi}");
        // χ²(80)/20: 57.153/20 and 106.629/20.
        let (lo, hi) = anees_band(4, 20).unwrap();
        assert!(close(lo, 57.153 / 20.0, 1e-3) && close(hi, 106.629 / 20.0, 1e-3), "{lo} {hi}");
        // The large-count branch (Wilson–Hilferty) agrees with the exact one where they meet.
        let exact = anees_band(4, 25_000).unwrap();
        let approx = anees_band(4, 25_001).unwrap();
        assert!(close(exact.0, approx.0, 1e-4) && close(exact.1, approx.1, 1e-4), "{exact:?} {approx:?}");
        assert!(anees_band(0, 3).is_err() && anees_band(4, 0).is_err());
    }
}
