//! A synthetic run record, shared by `tests/aggregate.rs` and `benches/aggregate.rs` (which
//! includes this file with `#[path]`).

use arekf_bench::testing::aggregate::RunRecord;
use arekf_bench::{BoundFlag, DivergedReason, Learned, RunMetrics};

/// A run of `estimator` on `seed` in `cell` with every error metric `rmse`.
pub(crate) fn run(cell: usize, estimator: &str, seed: u64, rmse: f64, diverged: bool) -> RunRecord {
    RunRecord {
        cell,
        estimator: estimator.into(),
        seed,
        metrics: RunMetrics {
            est_rmse: [rmse; 4],
            track_rmse: [rmse; 2],
            anees: 4.0 * rmse,
            anis: 1.0,
            robust_fraction: f64::NAN,
            u_rms: 1.0 + rmse,
            max_abs_u: 2.0,
            diverged,
            diverged_step: diverged.then_some(10),
            diverged_reason: diverged.then_some(DivergedReason::Threshold),
            learned: Learned::default(),
            bound: [f64::NAN; 4],
            bound_flag: BoundFlag::NotApplicable,
            ljung_box: [f64::NAN; 2],
            prediction: arekf_bench::Prediction::NONE,
            steps: if diverged { 9 } else { 100 },
        },
        wall_s: 0.0,
        filter_s: 0.0,
        joints: None,
    }
}
