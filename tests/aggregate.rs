//! Aggregation over seeds: statistics against known values, the divergence interval, the
//! pairing of seeds (the timing of aggregating very many seeds and cells is
//! `benches/aggregate.rs`).

use crate::records::run;
use arekf_bench::Metric;
use arekf_bench::testing::aggregate::aggregate;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Mean, sample standard deviation (n − 1) and the Student-t 95% interval with the 0.975
/// quantile of t(n − 1): for 2, 4, 4, 4, 5, 5, 7, 9 the mean is 5, s = √(32/7) and
/// t(7; 0.975) = 2.364624, so the half-width is 1.78750 (the 0.95 quantile would give 1.4322).
#[test]
fn stats_of_match_known_mean_sd_and_t_interval() {
    use arekf_bench::testing::aggregate::Stats;
    let s = Stats::of([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0, f64::NAN, f64::INFINITY]);
    assert_eq!(s.n, 8, "non-finite values are skipped");
    assert!(close(s.mean, 5.0, 1e-15), "{s:?}");
    assert!(close(s.std, (32.0f64 / 7.0).sqrt(), 1e-12), "{s:?}");
    assert!(close(s.ci95, 2.364_624_251_6 * (32.0f64 / 7.0).sqrt() / 8f64.sqrt(), 1e-8), "{s:?}");
    assert!(close(s.ci95, 1.787_488, 1e-6), "{s:?}");
    assert!(close(s.low, 5.0 - s.ci95, 1e-15) && close(s.high, 5.0 + s.ci95, 1e-15));
    // Two values: t(1; 0.975) = 12.7062, s = √2 for 1 and 3, half-width 12.7062.
    let s = Stats::of([1.0, 3.0]);
    assert!(close(s.ci95, 12.706_204_736, 1e-6), "{s:?}");
    // One value: a mean, no spread; none: nothing.
    let s = Stats::of([4.0]);
    assert_eq!(s.n, 1);
    assert!(close(s.mean, 4.0, 0.0) && s.std.is_nan() && s.ci95.is_nan() && s.low.is_nan());
    let s = Stats::of([f64::NAN]);
    assert_eq!(s.n, 0);
    assert!(s.mean.is_nan());
}

/// The divergence rate's interval is the Wilson score interval: inside 0–1, and not empty
/// at 0 or n of n (the Student-t interval gave `0 ± 0` for 0 of 10 and `0.5 ± 6.353` for
/// 1 of 2).
#[test]
fn divergence_rate_has_a_wilson_interval() {
    use arekf_bench::testing::aggregate::Stats;
    let cases = [
        (1, 2, 0.5, 0.094_531, 0.905_469),
        (0, 10, 0.0, 0.0, 0.277_533),
        (10, 10, 1.0, 0.722_467, 1.0),
        (5, 20, 0.25, 0.111_862, 0.468_701),
    ];
    for (k, n, p, low, high) in cases {
        let s = Stats::proportion(k, n);
        assert_eq!(s.n, n);
        assert!(close(s.mean, p, 1e-15), "{k}/{n}: {s:?}");
        assert!(close(s.low, low, 1e-5) && close(s.high, high, 1e-5), "{k}/{n}: {s:?}");
        assert!(s.ci95.is_nan(), "no symmetric half-width for a proportion");
    }
    assert!(Stats::proportion(0, 0).mean.is_nan());
    // aggregate() uses it for `diverged`: 1 of 2 seeds.
    let records = vec![run(0, "ekf", 0, 0.1, true), run(0, "ekf", 1, 0.2, false)];
    let (rows, _) = aggregate(&records, 1, &["ekf".to_string()]);
    let d = rows.iter().find(|r| r.metric == Metric::Diverged).unwrap();
    assert!(close(d.stats.low, 0.094_531, 1e-5) && close(d.stats.high, 0.905_469, 1e-5), "{d:?}");
}

/// Seeds are paired by value, whatever the order of the records and with seeds missing on
/// either side; divergence is counted apart from the comparison on completed seeds.
#[test]
fn pairing_is_by_seed_and_divergence_is_reported_apart() {
    let estimators = ["a".to_string(), "b".to_string()];
    // Seeds 0–5 for a, 1–6 for b (common: 1–5), in scrambled order, two cells.
    let mut records = Vec::new();
    for cell in [1, 0] {
        for seed in [5u64, 0, 3, 1, 4, 2] {
            records.push(run(cell, "a", seed, 1.0 + seed as f64, seed == 2));
        }
        for seed in [6u64, 2, 4, 1, 5, 3] {
            // b is better on odd seeds, worse on even ones; it diverges on seed 3.
            let rmse = if seed % 2 == 1 { 0.5 * (1.0 + seed as f64) } else { 2.0 * (1.0 + seed as f64) };
            records.push(run(cell, "b", seed, rmse, seed == 3));
        }
    }
    let (rows, paired) = aggregate(&records, 2, &estimators);
    assert_eq!(rows.len(), 2 * 2 * (arekf_bench::testing::aggregate::AGGREGATED.len() + 1));
    for cell in 0..2 {
        let p = paired.iter().find(|p| p.cell == cell && p.metric == Metric::EstRmseQ1).unwrap();
        assert_eq!((p.estimator.as_str(), p.baseline.as_str()), ("b", "a"));
        assert_eq!(p.seeds, 5, "common seeds 1–5");
        assert_eq!(p.estimator_only_diverged, 1, "seed 3");
        assert_eq!(p.baseline_only_diverged, 1, "seed 2");
        // Completed in both: seeds 1, 4, 5. b better on 1 and 5 (ratio 0.5), worse on 4 (2).
        assert_eq!(p.completed, 3);
        assert_eq!(p.ratio.n, 3);
        assert!(close(p.ratio.mean, 1.0, 1e-15), "{p:?}");
        assert!(close(p.win_rate, 2.0 / 3.0, 1e-15), "{p:?}");
    }
    // One cell at a time (as a sweep does) gives the same rows.
    let (rows1, paired1) = arekf_bench::testing::aggregate::aggregate_cell(&records, 1, &estimators);
    // (Compared as text: NaN, the mean of `robust_fraction` here, is not equal to itself.)
    let text = |x: &dyn std::fmt::Debug| format!("{x:?}");
    assert_eq!(text(&rows1), text(&rows.iter().filter(|r| r.cell == 1).collect::<Vec<_>>()));
    assert_eq!(text(&paired1), text(&paired.iter().filter(|p| p.cell == 1).collect::<Vec<_>>()));
}

/// A paired win needs a difference beyond the 1% tie tolerance: values 1e-6 apart tie (one
/// half each), a halving wins.
#[test]
fn paired_wins_count_differences_below_one_percent_as_ties() {
    let mut records = Vec::new();
    for seed in 0..4 {
        records.push(run(0, "a", seed, 0.01, false));
        let b = if seed == 0 { 0.005 } else { 0.01 * (1.0 + 1e-6) };
        records.push(run(0, "b", seed, b, false));
    }
    let (_, paired) = aggregate(&records, 1, &["a".to_string(), "b".to_string()]);
    let p = paired.iter().find(|p| p.metric == Metric::EstRmseQ1).expect("b against a");
    assert!(close(p.win_rate, (1.0 + 3.0 * 0.5) / 4.0, 1e-15), "{p:?}");
    // A 2% difference is beyond the tolerance: b (worse) wins none.
    let records: Vec<_> =
        (0..4).flat_map(|s| [run(0, "a", s, 0.01, false), run(0, "b", s, 0.0102, false)]).collect();
    let (_, paired) = aggregate(&records, 1, &["a".to_string(), "b".to_string()]);
    let p = paired.iter().find(|p| p.metric == Metric::EstRmseQ1).expect("b against a");
    assert!(close(p.win_rate, 0.0, 0.0), "{p:?}");
}

/// Checks `aggregate` (`aggregate.csv` text) against `summary` (`summary.csv` text) for the
/// runs of `estimator` in `scenario`, an arm with n joints: after its `diverged` row come
/// `err_q` and `err_dq`, each with n = the runs, the mean, the sample standard deviation and the
/// Student-t 95% interval (t(n − 1; 0.975) from `t975`) of `summary.csv`'s column of that
/// name, computed here by hand.
pub(crate) fn assert_joint_errors_aggregated(
    summary: &str,
    aggregate: &str,
    scenario: &str,
    estimator: &str,
    t975: f64,
) {
    let header: Vec<&str> = summary.lines().next().expect("a header").split(',').collect();
    let rows: Vec<Vec<&str>> = summary
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[0] == scenario && r[2] == estimator)
        .collect();
    assert!(rows.len() >= 2, "{scenario} {estimator}: {} runs", rows.len());
    let mine: Vec<&str> =
        aggregate.lines().filter(|l| l.starts_with(&format!("{scenario},,{estimator},"))).collect();
    let metric = |l: &str| l.split(',').nth(3).expect("a metric").to_string();
    let at = mine.iter().position(|l| metric(l) == "diverged").expect("a diverged row");
    assert_eq!(mine.len(), at + 3, "{scenario} {estimator}: err_q, err_dq end the rows: {mine:?}");
    for (k, column) in ["err_q", "err_dq"].into_iter().enumerate() {
        let i = header.iter().position(|h| *h == column).expect("the column");
        let v: Vec<f64> = rows.iter().map(|r| r[i].parse().expect("a number")).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let half = t975 * sd / n.sqrt();
        let f: Vec<&str> = mine[at + 1 + k].split(',').collect();
        assert_eq!(f[3], column);
        assert_eq!(f[4], v.len().to_string(), "{column}: n");
        let got: Vec<f64> = f[5..9].iter().map(|x| x.parse().expect("a number")).collect();
        for (g, w) in got.iter().zip([mean, sd, mean - half, mean + half]) {
            assert!((g - w).abs() <= 1e-12 * w.abs().max(mean), "{scenario} {estimator} {column}: {got:?}");
        }
        assert!(mean > 0.0 && sd > 0.0, "{column}: the seeds differ");
    }
}

/// `run` on an arm with n joints (the Panda with its 2 kg payload, 3 seeds) aggregates
/// summary.csv's `err_q` and `err_dq` over seeds for every estimator; a two-link run has no such
/// rows (its file is the battery's, which `scripts/compare-outputs` keeps byte-identical).
#[test]
fn run_on_an_arm_aggregates_err_q_and_err_dq() {
    use crate::support::{TempDir, ok, read, s};
    let tmp = TempDir::new("arm-aggregate");
    let out = tmp.path("out");
    ok(&[
        "run",
        "--scenario",
        "panda-payload",
        "--seeds",
        "3",
        "--set",
        "duration=0.3",
        "--estimator",
        "ekf",
        "--estimator",
        "raw",
        "--out",
        s(&out),
    ]);
    let (summary, agg) = (read(out.join("summary.csv")), read(out.join("aggregate.csv")));
    // t(2; 0.975), from the tables.
    for e in ["ekf", "raw"] {
        assert_joint_errors_aggregated(&summary, &agg, "panda-payload", e, 4.302_652_729_749_464);
    }
    let two = tmp.path("two");
    ok(&["run", "--scenario", "nominal", "--seeds", "2", "--set", "duration=0.1", "--out", s(&two)]);
    let agg = read(two.join("aggregate.csv"));
    assert!(agg.lines().all(|l| !l.contains(",err_q,") && !l.contains(",err_dq,")), "{agg}");
}
