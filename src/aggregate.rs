//! Aggregation over seeds (docs/metrics.md): mean, standard deviation and 95% confidence interval per
//! (cell, estimator, metric), the divergence rate with a binomial (Wilson score) interval,
//! and paired comparisons between estimators on the same seeds.
//!
//! Aggregation is linear in the number of records: records are grouped by (cell,
//! estimator) in one pass, each group is sorted by seed once, and two estimators are
//! paired by merging their sorted groups.

use std::collections::HashMap;

use crate::metrics::{Metric, RunMetrics};
pub use crate::stats::Stats;
use crate::stats::{median, median_ci95};

/// Metrics aggregated and compared: every metric but the bookkeeping ones (`diverged`,
/// `diverged_step`, `steps`, [`Metric::BOOKKEEPING`]), in [`Metric::ALL`] order.
pub const AGGREGATED: &[Metric] = &{
    let mut out = [Metric::EstRmseQ1; Metric::ALL.len() - Metric::BOOKKEEPING.len()];
    let (mut i, mut k) = (0, 0);
    while i < Metric::ALL.len() {
        let m = Metric::ALL[i];
        if !matches!(m, Metric::Diverged | Metric::DivergedStep | Metric::Steps) {
            out[k] = m;
            k += 1;
        }
        i += 1;
    }
    out
};

/// The metrics a sweep's grid report and figures can show ([`grid_stats`]): the
/// [`AGGREGATED`] ones, then `diverged` for the divergence rate.
pub(crate) fn grid_metrics() -> impl Iterator<Item = Metric> {
    AGGREGATED.iter().copied().chain([Metric::Diverged])
}

/// Metrics where lower is better, used for paired ratios and win rates.
pub(crate) const PAIRED: [Metric; 8] = [
    Metric::EstRmseQ1,
    Metric::EstRmseQ2,
    Metric::EstRmseDq1,
    Metric::EstRmseDq2,
    Metric::TrackRmseQ1,
    Metric::TrackRmseQ2,
    Metric::URms,
    Metric::MaxAbsU,
];

/// One run's identity and metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Grid cell index (0 for a plain run).
    pub cell: usize,
    /// Estimator name.
    pub estimator: String,
    /// Seed.
    pub seed: u64,
    /// The run's metrics.
    pub metrics: RunMetrics,
    /// Wall time of the run, s (for timing.csv only).
    pub wall_s: f64,
    /// Wall time the estimator spent in its own predict and update, s (for timing.csv only).
    pub filter_s: f64,
    /// The per-joint metrics of an arm with n joints (`joints.csv`; None for the two-link arm).
    pub joints: Option<Box<crate::joints::JointMetrics>>,
}

impl RunRecord {
    /// For an arm with n joints, the run's `err_q` and `err_dq` (RMS over the joints of each
    /// joint's position and velocity estimation RMSE: [`crate::joints::JointMetrics::err_q`],
    /// [`crate::joints::JointMetrics::err_dq`]); None for the two-link arm.
    pub fn joint_err(&self) -> Option<[f64; 2]> {
        self.joints.as_ref().map(|j| [j.err_q(), j.err_dq()])
    }
}

/// The columns of `summary.csv` an arm with n joints adds, in the order of
/// [`RunRecord::joint_err`]: aggregated over seeds too ([`aggregate_joint_errors`]).
pub(crate) const JOINT_COLUMNS: [&str; 2] = ["err_q", "err_dq"];

/// Statistics of `err_q` or `err_dq` ([`JOINT_COLUMNS`]) of one (cell, estimator) of an arm
/// with n joints: rows of `aggregate.csv` beside the [`AggregateRow`]s, whose metrics are the
/// two-link arm's.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointErrorRow {
    /// Grid cell.
    pub(crate) cell: usize,
    /// Estimator.
    pub(crate) estimator: String,
    /// `err_q` or `err_dq`.
    pub(crate) column: &'static str,
    /// The statistics over seeds, as an [`AggregateRow`]'s (a diverged run counts with the
    /// error of the steps before it).
    pub(crate) stats: Stats,
}

/// [`JointErrorRow`]s of `runs` — (cell, estimator, seed, [`RunRecord::joint_err`]) in any
/// order — for cells `0..cells` and `estimators` (in that order), `err_q` then `err_dq`:
/// only for a (cell, estimator) with a run of an arm with n joints, so a two-link plan has
/// none. Each group is taken in seed order, as [`aggregate_cell`] takes its records.
pub(crate) fn aggregate_joint_errors<'a>(
    runs: impl IntoIterator<Item = (usize, &'a str, u64, Option<[f64; 2]>)>,
    cells: usize,
    estimators: &[String],
) -> Vec<JointErrorRow> {
    let index: HashMap<&str, usize> = estimators.iter().enumerate().map(|(i, e)| (e.as_str(), i)).collect();
    let mut groups: Vec<Vec<(u64, [f64; 2])>> = vec![Vec::new(); cells * estimators.len()];
    for (cell, estimator, seed, err) in runs {
        if let (Some(err), Some(&e)) = (err, index.get(estimator))
            && cell < cells
        {
            groups[cell * estimators.len() + e].push((seed, err));
        }
    }
    let mut rows = Vec::new();
    for (k, group) in groups.iter_mut().enumerate().filter(|(_, g)| !g.is_empty()) {
        group.sort_by_key(|(seed, _)| *seed);
        let (cell, estimator) = (k / estimators.len(), &estimators[k % estimators.len()]);
        for (i, column) in JOINT_COLUMNS.into_iter().enumerate() {
            let stats = Stats::of(group.iter().map(|(_, e)| e[i]));
            rows.push(JointErrorRow { cell, estimator: estimator.clone(), column, stats });
        }
    }
    rows
}

/// Statistics of one metric of one (cell, estimator).
#[derive(Debug, Clone, PartialEq)]
pub struct AggregateRow {
    /// Grid cell.
    pub cell: usize,
    /// Estimator.
    pub estimator: String,
    /// The metric (`diverged` gives the divergence rate, with its Wilson interval).
    pub metric: Metric,
    /// The statistics.
    pub stats: Stats,
}

/// A paired comparison of `estimator` against `baseline` on one metric over common seeds.
///
/// Divergence and accuracy are reported apart: `estimator_only_diverged` and
/// `baseline_only_diverged` count the common seeds where just one of the two diverged,
/// and the ratio and the win rate are taken over the seeds where both completed (a
/// diverged run's metrics cover a shorter window and are not comparable).
#[derive(Debug, Clone, PartialEq)]
pub struct PairedRow {
    /// Grid cell.
    pub cell: usize,
    /// The estimator compared.
    pub estimator: String,
    /// The estimator it is compared with.
    pub baseline: String,
    /// The metric.
    pub metric: Metric,
    /// Statistics of the per-seed ratio estimator/baseline, over the seeds where both
    /// completed with finite values and a non-zero baseline (`ratio.n` says how many).
    pub ratio: Stats,
    /// Share of the `completed` seeds where the estimator had the lower value; ties (values
    /// within 1% of each other, [`WIN_TIE_TOLERANCE`]) count one half. NaN if no seed
    /// completed in both.
    pub win_rate: f64,
    /// Seeds both estimators ran.
    pub seeds: usize,
    /// Common seeds where both completed with finite values of the metric.
    pub completed: usize,
    /// Common seeds where the estimator diverged and the baseline did not.
    pub estimator_only_diverged: usize,
    /// Common seeds where the baseline diverged and the estimator did not.
    pub baseline_only_diverged: usize,
}

/// Aggregates `records` of cells `0..cells`: rows per cell, estimator (in `estimators`
/// order) and metric, then paired rows for each later estimator against each earlier one.
/// Records of other cells or estimators are ignored. Linear in the number of records
/// (plus sorting each group by seed).
pub fn aggregate(
    records: &[RunRecord],
    cells: usize,
    estimators: &[String],
) -> (Vec<AggregateRow>, Vec<PairedRow>) {
    let mut by_cell: Vec<Vec<&RunRecord>> = vec![Vec::new(); cells];
    for r in records {
        if let Some(group) = by_cell.get_mut(r.cell) {
            group.push(r);
        }
    }
    let (mut rows, mut paired) = (Vec::new(), Vec::new());
    for (cell, group) in by_cell.iter().enumerate() {
        let (r, p) = aggregate_cell(group.iter().copied(), cell, estimators);
        rows.extend(r);
        paired.extend(p);
    }
    (rows, paired)
}

/// Aggregates the records of one `cell` (records of other cells are ignored), as
/// [`aggregate`] does for each cell: a sweep calls this as each cell completes.
pub fn aggregate_cell<'a>(
    records: impl IntoIterator<Item = &'a RunRecord>,
    cell: usize,
    estimators: &[String],
) -> (Vec<AggregateRow>, Vec<PairedRow>) {
    let index: HashMap<&str, usize> = estimators.iter().enumerate().map(|(i, e)| (e.as_str(), i)).collect();
    let mut groups: Vec<Vec<&RunRecord>> = vec![Vec::new(); estimators.len()];
    for r in records {
        if r.cell == cell
            && let Some(&i) = index.get(r.estimator.as_str())
        {
            groups[i].push(r);
        }
    }
    for group in &mut groups {
        // Stable: among equal seeds (which a valid plan never has) job order is kept.
        group.sort_by_key(|r| r.seed);
    }
    let mut rows = Vec::with_capacity(estimators.len() * (AGGREGATED.len() + 1));
    for (e, runs) in estimators.iter().zip(&groups) {
        for m in AGGREGATED {
            let stats = Stats::of(runs.iter().map(|r| r.metrics.get(*m)));
            rows.push(AggregateRow { cell, estimator: e.clone(), metric: *m, stats });
        }
        let diverged = runs.iter().filter(|r| r.metrics.diverged).count();
        let stats = Stats::proportion(diverged, runs.len());
        rows.push(AggregateRow { cell, estimator: e.clone(), metric: Metric::Diverged, stats });
    }
    let mut paired = Vec::new();
    for (i, a) in estimators.iter().enumerate() {
        for (j, b) in estimators[..i].iter().enumerate() {
            let pairs = common_seeds(&groups[i], &groups[j]);
            let estimator_only_diverged =
                pairs.iter().filter(|(x, y)| x.metrics.diverged && !y.metrics.diverged).count();
            let baseline_only_diverged =
                pairs.iter().filter(|(x, y)| !x.metrics.diverged && y.metrics.diverged).count();
            for m in PAIRED {
                let mut ratios = Vec::new();
                let (mut wins, mut completed) = (0.0_f64, 0usize);
                for (x, y) in &pairs {
                    if x.metrics.diverged || y.metrics.diverged {
                        continue;
                    }
                    let (va, vb) = (x.metrics.get(m), y.metrics.get(m));
                    if !(va.is_finite() && vb.is_finite()) {
                        continue;
                    }
                    completed += 1;
                    wins += win(va, vb);
                    if vb != 0.0 {
                        ratios.push(va / vb);
                    }
                }
                let win_rate = if completed == 0 { f64::NAN } else { wins / completed as f64 };
                paired.push(PairedRow {
                    cell,
                    estimator: a.clone(),
                    baseline: b.clone(),
                    metric: m,
                    ratio: Stats::of(ratios),
                    win_rate,
                    seeds: pairs.len(),
                    completed,
                    estimator_only_diverged,
                    baseline_only_diverged,
                });
            }
        }
    }
    (rows, paired)
}

/// Relative tolerance of a paired win: two values within it of each other are a tie (the
/// suite's equivalence margin, [`crate::stats::EQUIVALENCE_MARGIN`]).
pub(crate) const WIN_TIE_TOLERANCE: f64 = crate::stats::EQUIVALENCE_MARGIN;

/// A's share of a win over b on one seed (lower is better): 1, 0, or ½ for a tie, values
/// within [`WIN_TIE_TOLERANCE`] relative of each other (|a − b| ≤ tol · max(|a|, |b|)).
fn win(a: f64, b: f64) -> f64 {
    if (a - b).abs() <= WIN_TIE_TOLERANCE * a.abs().max(b.abs()) {
        0.5
    } else if a < b {
        1.0
    } else {
        0.0
    }
}

/// The (a, b) pairs of runs on the same seed, from two lists sorted by seed (a merge).
fn common_seeds<'a>(a: &[&'a RunRecord], b: &[&'a RunRecord]) -> Vec<(&'a RunRecord, &'a RunRecord)> {
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len().min(b.len()));
    while i < a.len() && j < b.len() {
        match a[i].seed.cmp(&b[j].seed) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push((a[i], b[j]));
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// The statistic a sweep's grid figures and its report's grid table show for one (cell,
/// estimator): for a metric, the median over seeds with a diverged seed counted as +∞ (the
/// benchmark suite's headline rule), so a cell where half the seeds or more diverged has an
/// infinite value; for `diverged`, the divergence rate.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GridStat {
    /// Grid cell.
    pub cell: usize,
    /// Estimator.
    pub estimator: String,
    /// The median (+∞ when half the seeds or more diverged; NaN without any value), or the
    /// divergence rate for `diverged`.
    pub value: f64,
    /// Lower end of its 95% interval: the order-statistic interval of the median
    /// ([`median_ci95`]; below 6 seeds the range), the Wilson interval of a rate.
    pub low: f64,
    /// Upper end of that interval (+∞ when it reaches a diverged seed).
    pub high: f64,
    /// Seeds that diverged.
    pub diverged: usize,
    /// Seeds run.
    pub runs: usize,
}

impl GridStat {
    /// The divergence rate (NaN without runs).
    pub(crate) fn rate(&self) -> f64 {
        if self.runs == 0 { f64::NAN } else { self.diverged as f64 / self.runs as f64 }
    }
}

/// [`GridStat`]s of `metric` for every cell `0..cells` and estimator (cell-major, estimators
/// in order). A completed run whose value is NaN (e.g. `anees` of `raw`) is left out; a
/// diverged run counts +∞ whatever its value.
pub(crate) fn grid_stats(
    records: &[RunRecord],
    cells: usize,
    estimators: &[String],
    metric: Metric,
) -> Vec<GridStat> {
    let index: HashMap<&str, usize> = estimators.iter().enumerate().map(|(i, e)| (e.as_str(), i)).collect();
    let ne = estimators.len();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); cells * ne];
    let mut counts = vec![(0usize, 0usize); cells * ne];
    for r in records {
        let Some(&e) = index.get(r.estimator.as_str()) else { continue };
        if r.cell >= cells {
            continue;
        }
        let k = r.cell * ne + e;
        counts[k].1 += 1;
        if r.metrics.diverged {
            counts[k].0 += 1;
            values[k].push(f64::INFINITY);
        } else {
            let v = r.metrics.get(metric);
            if !v.is_nan() {
                values[k].push(v);
            }
        }
    }
    let mut out = Vec::with_capacity(cells * ne);
    for cell in 0..cells {
        for (e, name) in estimators.iter().enumerate() {
            let k = cell * ne + e;
            let (diverged, runs) = counts[k];
            let (value, low, high) = if metric == Metric::Diverged {
                let s = Stats::proportion(diverged, runs);
                (s.mean, s.low, s.high)
            } else {
                let (low, high, _) = median_ci95(&values[k]);
                (median(&values[k]), low, high)
            };
            out.push(GridStat { cell, estimator: name.clone(), value, low, high, diverged, runs });
        }
    }
    out
}
