//! The statistics behind every report (docs/metrics.md), each written once: the 0.975
//! quantiles of the normal and Student-t distributions, the mean with its t interval
//! ([`Stats::of`]), the Wilson score interval of a rate ([`wilson95`], [`Stats::proportion`]),
//! the median with its distribution-free interval from order statistics ([`median`],
//! [`median_ci95`]), and the central interval of χ² that bounds a consistent filter's ANEES
//! ([`chi_square95`], [`anees_band`]); between estimators on paired seeds the Wilcoxon
//! signed-rank test, Holm's adjustment and the suite's rank groups ([`paired_rank_groups`]);
//! and the Ljung–Box whiteness test of a filter's innovations ([`LjungBox`], [`ljung_box`]).
//!
//! Every function takes a sample as a slice (or counts) and returns plain numbers or a small
//! `Copy` value; the intervals are 95% two-sided. The paired tests take the per-seed
//! differences or errors as slices (`fn(&[f64]) -> …`); the whiteness test is also a running
//! sum ([`LjungBox::push`], one step at a time, allocation-free) for the loop and for a replay
//! of logged innovations. Tests against reference values (statrs, scipy, an independent Python
//! computation, published tables) are at the end of this file.

use crate::{Error, Result};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF, StudentsT};

/// The 0.975 quantile of the standard normal distribution (two-sided 95%).
pub(crate) const Z_975: f64 = 1.959_963_984_540_054;

/// The 0.975 quantile of Student's t with `dof` degrees of freedom (two-sided 95%); NaN
/// when `dof` is not positive.
pub(crate) fn t_975(dof: f64) -> f64 {
    StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |d| d.inverse_cdf(0.975))
}

/// The central 95% interval of χ² with `dof` degrees of freedom: its 0.025 and 0.975
/// quantiles. Above 10⁵ degrees of freedom by Wilson–Hilferty — (X/k)^(1/3) is close to normal
/// with mean 1 − 2/(9k) and variance 2/(9k) — exact to many digits at that size. NaNs when
/// `dof` is not positive.
pub(crate) fn chi_square95(dof: f64) -> (f64, f64) {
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
/// is χ² with `dim · samples`, so the band is its `chi_square95` interval over `samples`.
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
pub(crate) fn wilson95(successes: usize, n: usize) -> (f64, f64) {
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

/// Two-sided p-value of the Wilcoxon signed-rank test that paired differences `d` are
/// symmetric about 0 (e.g. `d_i = a_i − b_i`, one per seed).
///
/// Zero differences are dropped (Wilcoxon's convention), and so are `NaN`s (`∞ − ∞`: both
/// diverged, a tie); an infinite difference (one of the two diverged) is the largest in
/// magnitude. Tied magnitudes get their average rank. Without tied magnitudes and with at
/// most [`WILCOXON_EXACT_MAX`] differences left, the p-value is exact (the null distribution of
/// W⁺ by counting subsets of ranks); otherwise it is the normal approximation with the tie
/// correction of the variance and a continuity correction of ½. With no difference left the
/// p-value is one. The exact test's smallest p-value with n differences is 2/2ⁿ (0.25 at
/// n = 3, 0.0625 at n = 5), so with few seeds no pair can be significant.
pub(crate) fn wilcoxon_signed_rank(d: &[f64]) -> f64 {
    let mut v: Vec<f64> = d.iter().copied().filter(|x| !x.is_nan() && *x != 0.0).collect();
    let n = v.len();
    if n == 0 {
        return 1.0;
    }
    v.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    // Average ranks over runs of equal magnitude; W⁺ and the tie term Σ(t³ − t).
    let (mut w_plus, mut ties, mut tied) = (0.0, 0.0, false);
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        // Ties are exact equality of magnitudes (equal errors, or both infinite).
        while j < n && v[j].abs().total_cmp(&v[i].abs()).is_eq() {
            j += 1;
        }
        let rank = (i + 1 + j) as f64 / 2.0;
        let t = (j - i) as f64;
        if j - i > 1 {
            tied = true;
            ties += t * t * t - t;
        }
        w_plus += rank * v[i..j].iter().filter(|x| **x > 0.0).count() as f64;
        i = j;
    }
    let nf = n as f64;
    if !tied && n <= WILCOXON_EXACT_MAX {
        // counts[s] = number of subsets of {1, …, n} with sum s; W⁺ is such a sum.
        let max = n * (n + 1) / 2;
        let mut counts = vec![0.0_f64; max + 1];
        counts[0] = 1.0;
        for k in 1..=n {
            for s in (k..=max).rev() {
                counts[s] += counts[s - k];
            }
        }
        let total = 2f64.powi(n as i32);
        let w = w_plus.round() as usize;
        let below: f64 = counts[..=w].iter().sum::<f64>() / total;
        let above: f64 = counts[w..].iter().sum::<f64>() / total;
        return (2.0 * below.min(above)).min(1.0);
    }
    let mean = nf * (nf + 1.0) / 4.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
    if var <= 0.0 {
        return 1.0;
    }
    let z = ((w_plus - mean).abs() - 0.5).max(0.0) / var.sqrt();
    statrs::function::erf::erfc(z / std::f64::consts::SQRT_2).min(1.0)
}

/// The largest number of (untied) differences for which [`wilcoxon_signed_rank`] computes the
/// exact p-value; above it the normal approximation is within 1e-3 of it.
pub(crate) const WILCOXON_EXACT_MAX: usize = 50;

/// Holm's step-down adjustment of `p` (one p-value per comparison of a family): the adjusted
/// p-values, in the order given. Rejecting where the adjusted value is below α controls the
/// family-wise error rate at α.
pub(crate) fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![1.0; m];
    let mut running = 0.0_f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// Rank groups of `n` entries listed best first: entries `i < j` are in one group when
/// `tied(best, j)` holds for the group's best (first) entry `best` and for every entry
/// between them (a group is a contiguous run from its best entry down). Returns, per entry,
/// its group's index (0 for the top group) and its group's mean rank (the mean of the
/// 1-based positions of its members).
pub(crate) fn rank_groups(n: usize, tied: impl Fn(usize, usize) -> bool) -> Vec<(usize, f64)> {
    let mut out = Vec::with_capacity(n);
    let (mut start, mut group) = (0, 0);
    while start < n {
        let mut end = start + 1;
        while end < n && tied(start, end) {
            end += 1;
        }
        let mean_rank = (start + 1 + end) as f64 / 2.0;
        out.extend((start..end).map(|_| (group, mean_rank)));
        start = end;
        group += 1;
    }
    out
}

/// Significance level of the suite's pairwise tests ([`paired_rank_groups`]).
pub(crate) const RANK_ALPHA: f64 = 0.05;

/// Equivalence margin of [`paired_rank_groups`]: two estimators whose median per-seed error
/// ratio lies within 1 ± this are tied whatever the test says.
pub(crate) const EQUIVALENCE_MARGIN: f64 = 0.01;

/// The ratio a / b of two errors of one seed, +∞ allowed: 1 when both are equal (two diverged
/// seeds, or two zeros), +∞ or 0 when one of them is +∞ or 0.
fn paired_ratio(a: f64, b: f64) -> f64 {
    if a.total_cmp(&b).is_eq() {
        1.0
    } else if b == 0.0 || a.is_infinite() {
        f64::INFINITY
    } else if b.is_infinite() {
        0.0
    } else {
        a / b
    }
}

/// The rank groups of estimators compared on paired seeds: `errors[i]` holds estimator i's
/// error on each seed (the same seeds in the same order for all; +∞ for a diverged seed).
///
/// Estimators are listed best first by the median of their errors (equal medians keep the
/// order given). Every pair (a, b) gets the two-sided [`wilcoxon_signed_rank`] p-value of the
/// per-seed differences a − b (a diverged seed differs from a finite one by +∞; two diverged
/// seeds are a zero difference, dropped), Holm-adjusted ([`holm`]) over all n(n − 1)/2 pairs.
/// A pair is tied when its adjusted p-value is at least [`RANK_ALPHA`] **or** the median of its
/// per-seed ratios a / b lies in [1 − m, 1 + m], m = [`EQUIVALENCE_MARGIN`] (equal errors, two
/// diverged seeds included, have ratio 1). Groups are formed greedily from the top
/// ([`rank_groups`]): the best estimator not yet grouped and every following one tied with it,
/// stopping at the first that is not. Returns, in the order of `errors`, each estimator's
/// group (0: the top group) and the group's mean rank.
///
/// With N seeds the smallest possible p-value is 2/2ᴺ, and Holm multiplies the smallest by
/// the number of pairs: with 3 seeds (p ≥ 0.25) or few seeds for many estimators
/// ([`separable`]) every pair ties and every estimator shares the one mean rank (n + 1)/2.
pub(crate) fn paired_rank_groups(errors: &[&[f64]]) -> Vec<(usize, f64)> {
    let n = errors.len();
    let medians: Vec<f64> = errors.iter().map(|e| median(e)).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| medians[a].total_cmp(&medians[b]));
    let mut pairs = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    let mut p = Vec::with_capacity(pairs.capacity());
    let mut equivalent = Vec::with_capacity(pairs.capacity());
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (errors[order[i]], errors[order[j]]);
            let d: Vec<f64> =
                a.iter().zip(b).map(|(x, y)| if x.total_cmp(y).is_eq() { 0.0 } else { x - y }).collect();
            let ratios: Vec<f64> = a.iter().zip(b).map(|(x, y)| paired_ratio(*x, *y)).collect();
            let r = median(&ratios);
            pairs.push((i, j));
            p.push(wilcoxon_signed_rank(&d));
            equivalent.push((1.0 - EQUIVALENCE_MARGIN..=1.0 + EQUIVALENCE_MARGIN).contains(&r));
        }
    }
    let adjusted = holm(&p);
    let mut tied = vec![false; n * n];
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let t = adjusted[k] >= RANK_ALPHA || equivalent[k];
        tied[i * n + j] = t;
        tied[j * n + i] = t;
    }
    let groups = rank_groups(n, |a, b| tied[a * n + b]);
    let mut out = vec![(0, f64::NAN); n];
    for (pos, &i) in order.iter().enumerate() {
        out[i] = groups[pos];
    }
    out
}

/// Whether `estimators` compared on `seeds` paired seeds can be told apart at all by
/// [`paired_rank_groups`]: the smallest Holm-adjusted p-value, (number of pairs) · 2/2ᴺ, is
/// below [`RANK_ALPHA`]. False with 5 seeds or fewer for any two estimators, and with 10 seeds
/// for 8 estimators or more.
pub(crate) fn separable(estimators: usize, seeds: usize) -> bool {
    let pairs = (estimators * estimators.saturating_sub(1) / 2) as f64;
    estimators >= 2 && pairs * 2f64.powi(1 - seeds.min(1000) as i32) < RANK_ALPHA
}

/// The lags of the whiteness test of the innovations: 1 … 20 ([`LjungBox`]).
pub(crate) const LJUNG_BOX_LAGS: usize = 20;

/// The largest number of components [`LjungBox`] takes (the arm's readings: 2 or 4).
pub(crate) const LJUNG_BOX_MAX_COMPONENTS: usize = 4;

/// A Ljung–Box whiteness test's result ([`LjungBox::finish`], [`ljung_box`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Whiteness {
    /// Q = Σ over components of n(n + 2) Σₖ r_k² / (n − k), k = 1 … lags.
    pub(crate) q: f64,
    /// Degrees of freedom of its χ² reference: components × lags.
    pub(crate) dof: usize,
    /// P(χ²_dof > Q): small when the sequence is not white.
    pub(crate) p: f64,
    /// Samples per component.
    pub(crate) n: usize,
}

impl Whiteness {
    /// No test (too few samples, or a non-finite one): NaN statistic and p-value.
    pub(crate) const NONE: Self = Self { q: f64::NAN, dof: 0, p: f64::NAN, n: 0 };
}

/// The Ljung–Box portmanteau test of whiteness, from running sums over a sequence of vectors
/// (a filter's whitened innovations L⁻¹ν, L the Cholesky factor of the innovation covariance:
/// white with unit covariance when the filter is consistent). Per component j the sample
/// autocorrelation at lag k is r_k = c_k / c_0 with c_k = Σ_{t=k}^{n−1} (x_t − x̄)(x_{t−k} − x̄);
/// Q_j = n(n + 2) Σ_{k=1}^{h} r_k² / (n − k) (Ljung and Box, Biometrika 65, 1978), and the
/// components' Q_j are summed against χ² with m·h degrees of freedom. The sum treats the
/// components as independent, which whitened innovations are at lag 0; cross-correlations
/// between components at other lags are not tested (the multivariate portmanteau would).
///
/// [`LjungBox::push`] takes one vector per step and allocates nothing: it keeps Σx, Σx², the
/// lagged products Σ x_t x_{t−k} for k ≤ h, the first h and the last h values, so the
/// mean-corrected c_k are exact at [`LjungBox::finish`]. Fewer than h + 2 samples, or a
/// non-finite one pushed, give [`Whiteness::NONE`].
#[derive(Debug, Clone)]
pub(crate) struct LjungBox {
    m: usize,
    lags: usize,
    n: usize,
    finite: bool,
    sum: [f64; LJUNG_BOX_MAX_COMPONENTS],
    sum_sq: [f64; LJUNG_BOX_MAX_COMPONENTS],
    /// lagged[j][k − 1] = Σ_{t ≥ k} x_t x_{t−k} of component j.
    lagged: [[f64; LJUNG_BOX_LAGS]; LJUNG_BOX_MAX_COMPONENTS],
    /// The first h values of each component.
    first: [[f64; LJUNG_BOX_LAGS]; LJUNG_BOX_MAX_COMPONENTS],
    /// The last h values of each component, a ring indexed by n mod h.
    ring: [[f64; LJUNG_BOX_LAGS]; LJUNG_BOX_MAX_COMPONENTS],
}

impl LjungBox {
    /// A test of `m` components (at most [`LJUNG_BOX_MAX_COMPONENTS`]; more are cut) over
    /// lags 1 … `lags` (at most [`LJUNG_BOX_LAGS`], at least 1).
    pub(crate) fn new(m: usize, lags: usize) -> Self {
        let zero = [[0.0; LJUNG_BOX_LAGS]; LJUNG_BOX_MAX_COMPONENTS];
        Self {
            m: m.min(LJUNG_BOX_MAX_COMPONENTS),
            lags: lags.clamp(1, LJUNG_BOX_LAGS),
            n: 0,
            finite: true,
            sum: [0.0; LJUNG_BOX_MAX_COMPONENTS],
            sum_sq: [0.0; LJUNG_BOX_MAX_COMPONENTS],
            lagged: zero,
            first: zero,
            ring: zero,
        }
    }

    /// One sample: its first `m` components (missing ones count as 0).
    pub(crate) fn push(&mut self, x: &[f64]) {
        let h = self.lags;
        let n = self.n;
        for j in 0..self.m {
            let v = x.get(j).copied().unwrap_or(0.0);
            self.finite &= v.is_finite();
            self.sum[j] += v;
            self.sum_sq[j] += v * v;
            // x_{n−k} sits in the ring at (n − k) mod h, for k = 1 … min(n, h).
            for k in 1..=n.min(h) {
                self.lagged[j][k - 1] += v * self.ring[j][(n - k) % h];
            }
            if n < h {
                self.first[j][n] = v;
            }
            self.ring[j][n % h] = v;
        }
        self.n += 1;
    }

    /// The test over every sample pushed.
    pub(crate) fn finish(&self) -> Whiteness {
        let (h, n) = (self.lags, self.n);
        if !self.finite || self.m == 0 || n < h + 2 {
            return Whiteness::NONE;
        }
        let nf = n as f64;
        let mut q = 0.0;
        for j in 0..self.m {
            let mean = self.sum[j] / nf;
            let c0 = self.sum_sq[j] - nf * mean * mean;
            if c0 <= 0.0 {
                return Whiteness::NONE;
            }
            // Σ_{t<k} x_t (the first k values) and Σ_{t>n−1−k} x_t (the last k), growing with k.
            let (mut head, mut tail) = (0.0, 0.0);
            let mut qj = 0.0;
            for k in 1..=h {
                head += self.first[j][k - 1];
                tail += self.ring[j][(n - k) % h];
                let ck = self.lagged[j][k - 1] - mean * ((self.sum[j] - head) + (self.sum[j] - tail))
                    + (n - k) as f64 * mean * mean;
                let r = ck / c0;
                qj += r * r / (nf - k as f64);
            }
            q += nf * (nf + 2.0) * qj;
        }
        let dof = self.m * h;
        let p = ChiSquared::new(dof as f64).map_or(f64::NAN, |d| d.sf(q));
        Whiteness { q, dof, p, n }
    }
}

/// The sample autocorrelation r_1 … r_lags of `x` ([`LjungBox`]'s: mean-corrected, over the
/// lag-0 sum of squares), two-pass; empty when `x` has fewer than 2 values or no spread.
pub(crate) fn autocorrelation(x: &[f64], lags: usize) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let c0: f64 = x.iter().map(|v| (v - mean) * (v - mean)).sum();
    if !(c0 > 0.0 && c0.is_finite()) {
        return Vec::new();
    }
    (1..=lags.min(n - 1))
        .map(|k| (k..n).map(|t| (x[t] - mean) * (x[t - k] - mean)).sum::<f64>() / c0)
        .collect()
}

/// The Ljung–Box test ([`LjungBox`]) of one sequence `x` over lags 1 … `lags`.
#[cfg_attr(
    not(test),
    expect(dead_code, reason = "the replay of logged innovations (issue 20) is its first caller")
)]
pub(crate) fn ljung_box(x: &[f64], lags: usize) -> Whiteness {
    let mut t = LjungBox::new(1, lags);
    for v in x {
        t.push(std::slice::from_ref(v));
    }
    t.finish()
}

/// Ranks of `xs` (lower is better, 1 = best); equal values share the mean of their ranks.
pub(crate) fn mean_ranks(xs: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut ranks = vec![0.0; xs.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && same(xs[order[j + 1]], xs[order[i]]) {
            j += 1;
        }
        // positions i..=j (0-based) share rank mean(i+1 ..= j+1)
        let r = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = r;
        }
        i = j + 1;
    }
    ranks
}

#[allow(clippy::float_cmp)] // a tie is exact equality of two headlines (+∞ included)
fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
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
    /// Exact two-sided p-values against scipy 1.x `wilcoxon(d, method="exact")`.
    #[test]
    fn wilcoxon_exact_matches_scipy() {
        let n20: Vec<f64> = (1..=20)
            .map(|k| ((f64::from(k) * 1.7).sin() * 3.0 + 0.8) * 1e4)
            .map(|x| x.round() / 1e4)
            .collect();
        for (d, want) in [
            (vec![0.1, 0.2, 0.3], 0.25),
            (vec![1.5, -0.4, 2.2, 3.1, -0.9], 0.3125),
            (vec![0.8, -1.3, 2.1, 0.4, 1.7, -0.2, 3.3, 1.1, -0.6, 2.6], 0.083_984_375),
            (n20, 0.058_258_056_640_625),
        ] {
            let p = wilcoxon_signed_rank(&d);
            assert!(close(p, want, 1e-12), "{d:?}: {p} vs {want}");
        }
    }

    /// With tied magnitudes or more than WILCOXON_EXACT_MAX differences: the normal
    /// approximation with tie and continuity corrections, against scipy's `method="approx",
    /// correction=True` (to 1e-10: statrs' erfc and scipy's differ in the 12th digit); the exact
    /// p-value at n = 60 is 0.190259…, within 2e-3.
    #[test]
    fn wilcoxon_approximation_matches_scipy() {
        let ties = [1.0, 1.0, -1.0, 2.0, 2.0, 3.0, -3.0, 4.0, 4.0, 4.0, 5.0];
        let p = wilcoxon_signed_rank(&ties);
        assert!(close(p, 0.031_994_298_364_187_73, 1e-10), "{p}");
        let n60: Vec<f64> = (1..=60)
            .map(|k| ((f64::from(k) * 0.9).cos() * 2.0 + 0.3) * 1e5)
            .map(|x| x.round() / 1e5)
            .collect();
        let p = wilcoxon_signed_rank(&n60);
        assert!(close(p, 0.188_830_678_954_192_14, 1e-10), "{p}");
        assert!(close(p, 0.190_259_493_667_326_1, 2e-3));
    }

    /// Zeros and both-diverged pairs (NaN) are dropped; one diverged (±∞) is the largest
    /// difference; nothing left is p = 1; 3 seeds can never reach 0.05.
    #[test]
    fn wilcoxon_edge_cases() {
        assert_eq!(wilcoxon_signed_rank(&[]), 1.0);
        assert_eq!(wilcoxon_signed_rank(&[0.0, f64::NAN]), 1.0);
        assert_eq!(wilcoxon_signed_rank(&[f64::INFINITY, 0.1, 0.2, 0.0, f64::NAN]), 0.25);
        assert_eq!(
            wilcoxon_signed_rank(&[-f64::INFINITY, 0.1, 0.2]),
            wilcoxon_signed_rank(&[-3.0, 0.1, 0.2])
        );
        assert_eq!(wilcoxon_signed_rank(&[1.0, 2.0, 3.0]), 0.25);
        assert_eq!(wilcoxon_signed_rank(&[1.0, 2.0, 3.0, 4.0, 5.0]), 0.0625);
        assert!(wilcoxon_signed_rank(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) < 0.05);
        // Symmetric in sign.
        let d = [0.8, -1.3, 2.1, 0.4, 1.7, -0.2];
        let neg: Vec<f64> = d.iter().map(|x| -x).collect();
        assert_eq!(wilcoxon_signed_rank(&d), wilcoxon_signed_rank(&neg));
    }

    /// Holm's adjusted p-values: sorted ascending, (m − k) p_(k) made monotone, capped at 1,
    /// returned in input order.
    #[test]
    fn holm_adjusts_step_down() {
        let adj = holm(&[0.01, 0.04, 0.03, 0.005]);
        for (a, want) in adj.iter().zip([0.03, 0.06, 0.06, 0.02]) {
            assert!(close(*a, want, 1e-15), "{adj:?}");
        }
        assert_eq!(holm(&[0.6, 0.9]), vec![1.0, 1.0]);
        assert!(holm(&[]).is_empty());
    }

    /// Groups are contiguous runs tied with their best entry; mean ranks are the mean of the
    /// members' positions.
    #[test]
    fn rank_groups_are_runs_tied_with_their_best() {
        // 0 ~ 1 ~ 2 (via 0), 3 alone, 4 ~ 5; 2 ~ 4 does not join them across 3.
        let tied = |a: usize, b: usize| matches!((a, b), (0, 1) | (0, 2) | (4, 5) | (2, 4));
        let g = rank_groups(6, tied);
        assert_eq!(g, vec![(0, 2.0), (0, 2.0), (0, 2.0), (1, 4.0), (2, 5.5), (2, 5.5)]);
        // Everything tied: one group, mean rank (n + 1)/2.
        assert_eq!(rank_groups(3, |_, _| true), vec![(0, 2.0); 3]);
        assert!(rank_groups(0, |_, _| true).is_empty());
    }

    /// Centred uniform values of a 64-bit LCG (the same sequence as the Python reference's).
    fn lcg(n: usize) -> Vec<f64> {
        let mut s: u64 = 1;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    /// Ljung–Box against an independent two-pass computation in Python (mean-corrected
    /// autocovariances summed directly, χ² survival function in closed form for even degrees
    /// of freedom): white noise passes, an AR(1) with φ = 0.5 does not; two components sum
    /// their Q against m·h degrees of freedom.
    #[test]
    fn ljung_box_matches_a_two_pass_reference() {
        let white = lcg(500);
        let mut ar = white.clone();
        for t in 1..ar.len() {
            ar[t] = 0.5 * ar[t - 1] + white[t];
        }
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let w = ljung_box(&white, LJUNG_BOX_LAGS);
        assert!(rel(w.q, 14.521_214_583_065_928) < 1e-10, "{w:?}");
        assert!(rel(w.p, 0.803_117_338_900_969_6) < 1e-9, "{w:?}");
        assert_eq!((w.dof, w.n), (20, 500));
        let a = ljung_box(&ar, LJUNG_BOX_LAGS);
        assert!(rel(a.q, 148.673_862_010_778_38) < 1e-10, "{a:?}");
        assert!(rel(a.p, 1.127_511_764_301_823_3e-21) < 1e-6, "{a:?}");
        let mut two = LjungBox::new(2, LJUNG_BOX_LAGS);
        for t in 0..250 {
            two.push(&[white[t], ar[t]]);
        }
        let t = two.finish();
        assert!(rel(t.q, 95.513_421_396_805_6) < 1e-10, "{t:?}");
        assert!(rel(t.p, 1.938_431_096_394_103_8e-6) < 1e-8, "{t:?}");
        assert_eq!((t.dof, t.n), (40, 250));
        // The running sums give the Q of the two-pass autocorrelation the figures draw.
        let r = autocorrelation(&ar, LJUNG_BOX_LAGS);
        let n = ar.len() as f64;
        let q: f64 =
            n * (n + 2.0) * r.iter().enumerate().map(|(k, r)| r * r / (n - 1.0 - k as f64)).sum::<f64>();
        assert!(rel(q, a.q) < 1e-10, "{q} vs {}", a.q);
        assert!(autocorrelation(&[1.0; 5], 3).is_empty() && autocorrelation(&[1.0], 3).is_empty());
    }

    /// Too few samples, a constant or a non-finite sequence: no test.
    #[test]
    fn ljung_box_edge_cases() {
        let none = |w: Whiteness| w.q.is_nan() && w.p.is_nan() && w.dof == 0;
        assert!(none(ljung_box(&lcg(21), 20)), "n < h + 2");
        assert!(!none(ljung_box(&lcg(22), 20)), "n = h + 2");
        assert!(none(ljung_box(&[1.0; 100], 20)), "constant");
        let mut x = lcg(100);
        x[50] = f64::INFINITY;
        assert!(none(ljung_box(&x, 20)), "∞");
        x[50] = f64::NAN;
        assert!(none(ljung_box(&x, 20)), "NaN");
        // Lag 1 only: Q = n(n + 2) r₁²/(n − 1) on a hand case, x = 1, −1, 1, −1 (r₁ = −3/4).
        let w = ljung_box(&[1.0, -1.0, 1.0, -1.0], 1);
        assert!((w.q - 4.0 * 6.0 * (0.75f64 * 0.75) / 3.0).abs() < 1e-12, "{w:?}");
    }

    /// The suite's rank rule: a real difference separates, noise and differences inside the
    /// equivalence margin tie, Holm over all pairs, diverged seeds +∞.
    #[test]
    fn paired_rank_groups_know_noise_from_difference() {
        // 20 seeds: a and b differ by 1e-6 relative (tiny but consistent: p = 2/2²⁰ unadjusted),
        // tied by the margin; c is 5% worse on every seed (significant, outside the margin);
        // d diverges on every seed.
        let base: Vec<f64> = (0..20).map(|k| 0.01 + 1e-4 * f64::from(k % 7)).collect();
        let a = base.clone();
        let b: Vec<f64> = base.iter().map(|x| x * (1.0 + 1e-6)).collect();
        let c: Vec<f64> = base.iter().map(|x| x * 1.05).collect();
        let d = vec![f64::INFINITY; 20];
        let g = paired_rank_groups(&[&d, &c, &b, &a]);
        assert_eq!(g, vec![(2, 4.0), (1, 3.0), (0, 1.5), (0, 1.5)]);
        // Noise: c against a noisy copy of itself (differences of both signs) ties.
        let noisy: Vec<f64> =
            c.iter().enumerate().map(|(k, x)| x * if k % 2 == 0 { 1.03 } else { 0.97 }).collect();
        assert_eq!(paired_rank_groups(&[&c, &noisy]), vec![(0, 1.5), (0, 1.5)]);
        // 3 seeds: the smallest p is 0.25, everything ties, whatever the sizes.
        let three = [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [f64::INFINITY; 3]];
        let g = paired_rank_groups(&three.iter().map(|x| &x[..]).collect::<Vec<_>>());
        assert_eq!(g, vec![(0, 2.0); 3]);
        assert!(!separable(2, 3) && !separable(2, 5) && separable(2, 6));
        assert!(!separable(13, 10) && separable(13, 13) && !separable(1, 100));
        // Two estimators diverging on every seed tie (ratio 1, no difference left).
        let inf = vec![f64::INFINITY; 20];
        assert_eq!(paired_rank_groups(&[&inf, &inf, &a]), vec![(1, 2.5), (1, 2.5), (0, 1.0)]);
        // Holm over all pairs: three estimators, each pair 2–4% apart per seed (additive steps,
        // so every pair has the same signs and magnitude order) with the signs
        // of seeds 9, 14 and 19 reversed (W⁻ = 10 + 15 + 20 = 45: exact p = 0.024 each),
        // would be three groups unadjusted; Holm makes the smallest 3 · 0.024 > 0.05: one group.
        let step = |x: &[f64]| -> Vec<f64> {
            let sign = |k: usize| if k % 5 == 4 && k > 4 { -1.0 } else { 1.0 };
            x.iter().enumerate().map(|(k, v)| v + 0.01 * sign(k) * (0.02 + 0.001 * k as f64)).collect()
        };
        let flat = vec![0.01; 20];
        let (e1, e2) = (step(&flat), step(&step(&flat)));
        let d: Vec<f64> = e1.iter().zip(&flat).map(|(x, y)| x - y).collect();
        assert!((wilcoxon_signed_rank(&d) - 0.023_950_576_782_226_562).abs() < 1e-12);
        assert_eq!(paired_rank_groups(&[&e2, &e1, &flat]), vec![(0, 2.0); 3]);
    }
}
