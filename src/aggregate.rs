//! Aggregation over seeds (docs/metrics.md): mean, standard deviation and 95% confidence interval per
//! (cell, estimator, metric), the divergence rate, and paired comparisons between estimators
//! on the same seeds.

use crate::metrics::{METRIC_NAMES, RunMetrics};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Metrics aggregated and compared: all metrics of docs/metrics.md but the bookkeeping ones (`diverged`,
/// `diverged_step`, `steps`), which close [`METRIC_NAMES`].
pub const AGGREGATED: &[&str] = METRIC_NAMES.split_at(METRIC_NAMES.len() - 3).0;

/// Metrics where lower is better, used for paired ratios and win rates.
pub const PAIRED: [&str; 8] = [
    "est_rmse_q1",
    "est_rmse_q2",
    "est_rmse_dq1",
    "est_rmse_dq2",
    "track_rmse_q1",
    "track_rmse_q2",
    "u_rms",
    "max_abs_u",
];

/// Unit of a metric (`rad`, `rad/s`, `N·m`), empty for a metric without one.
pub fn unit(metric: &str) -> &'static str {
    match metric {
        "est_rmse_q1" | "est_rmse_q2" | "track_rmse_q1" | "track_rmse_q2" => "rad",
        "est_rmse_dq1" | "est_rmse_dq2" => "rad/s",
        "u_rms" | "max_abs_u" => "N·m",
        _ => "",
    }
}

/// Mean, standard deviation and 95% CI of a sample (non-finite values skipped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Number of finite values.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for n < 2.
    pub std: f64,
    /// Half-width of the Student-t 95% confidence interval of the mean; NaN for n < 2.
    pub ci95: f64,
}

impl Stats {
    /// Statistics of the finite values of `xs`.
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self { n, mean: f64::NAN, std: f64::NAN, ci95: f64::NAN };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Self { n, mean, std: f64::NAN, ci95: f64::NAN };
        }
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let std = var.sqrt();
        let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).map_or(f64::NAN, |d| d.inverse_cdf(0.975));
        Self { n, mean, std, ci95: t * std / (n as f64).sqrt() }
    }
}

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
}

/// Statistics of one metric of one (cell, estimator).
#[derive(Debug, Clone, PartialEq)]
pub struct AggregateRow {
    /// Grid cell.
    pub cell: usize,
    /// Estimator.
    pub estimator: String,
    /// Metric name (`diverged` gives the divergence rate).
    pub metric: &'static str,
    /// The statistics.
    pub stats: Stats,
}

/// A paired comparison of `estimator` against `baseline` on one metric over common seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedRow {
    /// Grid cell.
    pub cell: usize,
    /// The estimator compared.
    pub estimator: String,
    /// The estimator it is compared with.
    pub baseline: String,
    /// Metric name.
    pub metric: &'static str,
    /// Statistics of the per-seed ratio estimator/baseline, over the seeds where neither run
    /// diverged (`ratio.n` says how many).
    pub ratio: Stats,
    /// Share of common seeds where the estimator did better: lower value, or it completed
    /// while the baseline diverged; ties (and both diverged) count one half.
    pub win_rate: f64,
}

/// Aggregates records of one cell: rows per estimator (in `estimators` order) and metric,
/// then paired rows for each later estimator against each earlier one.
pub fn aggregate(
    records: &[RunRecord],
    cells: usize,
    estimators: &[String],
) -> (Vec<AggregateRow>, Vec<PairedRow>) {
    let mut rows = Vec::new();
    let mut paired = Vec::new();
    for cell in 0..cells {
        let of = |e: &str| -> Vec<&RunRecord> {
            records.iter().filter(|r| r.cell == cell && r.estimator == e).collect()
        };
        for e in estimators {
            let runs = of(e);
            for m in AGGREGATED.iter().chain(&["diverged"]) {
                let stats = Stats::of(runs.iter().map(|r| r.metrics.get(m)));
                rows.push(AggregateRow { cell, estimator: e.clone(), metric: m, stats });
            }
        }
        for (i, a) in estimators.iter().enumerate() {
            for b in &estimators[..i] {
                let (ra, rb) = (of(a), of(b));
                for m in PAIRED {
                    // Ratios only over seeds where both runs completed (a diverged run's
                    // metrics cover a shorter window and are not comparable). The win rate
                    // counts every common seed: a run that diverged loses to one that did not,
                    // and a tie (equal values, or both diverged) counts one half.
                    let mut ratios = Vec::new();
                    let (mut wins, mut seeds) = (0.0_f64, 0usize);
                    for x in &ra {
                        if let Some(y) = rb.iter().find(|y| y.seed == x.seed) {
                            let (va, vb) = (x.metrics.get(m), y.metrics.get(m));
                            let (da, db) = (x.metrics.diverged, y.metrics.diverged);
                            let win = match (da, db) {
                                (false, true) => 1.0,
                                (true, false) => 0.0,
                                (true, true) => 0.5,
                                (false, false) if !(va.is_finite() && vb.is_finite()) => continue,
                                (false, false) if va < vb => 1.0,
                                (false, false) if va > vb => 0.0,
                                (false, false) => 0.5,
                            };
                            wins += win;
                            seeds += 1;
                            if !da && !db && vb != 0.0 {
                                ratios.push(va / vb);
                            }
                        }
                    }
                    let win_rate = if seeds == 0 { f64::NAN } else { wins / seeds as f64 };
                    paired.push(PairedRow {
                        cell,
                        estimator: a.clone(),
                        baseline: b.clone(),
                        metric: m,
                        ratio: Stats::of(ratios),
                        win_rate,
                    });
                }
            }
        }
    }
    (rows, paired)
}
