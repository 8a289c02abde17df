//! Your own estimator in the whole `arekf-bench` command line: an alpha–beta filter on the
//! joint angles, registered as `alphabeta` beside the built-ins, with its own tuning type read
//! from the scenario's `[estimator.alphabeta]` table (`alpha`, `beta`; checked, recorded in the
//! manifest like a built-in's).
//!
//! ```text
//! cargo run --release --example custom_estimator -- run --scenario nominal --estimator ekf --estimator alphabeta
//! cargo run --release --example custom_estimator -- run --estimator alphabeta --set estimator.alphabeta.alpha=0.3
//! ```
//!
//! The filter predicts q⁺ = q + Ts q̇ (q̇ held), then corrects with the position residual
//! r = y_q − q⁺: q += α r, q̇ += (β / Ts) r (velocities read by the sensor are ignored, so it
//! works with `sensor.measure=position` too). It has no covariance, so NEES/NIS are not
//! computed for it, like the `raw` baseline.

use arekf_bench::estimator::{Diagnostics, Estimator, EstimatorConfig, FilterError, Measurement};
use arekf_bench::{Registry, Tuning};
use nalgebra::DMatrixView;
use serde::{Deserialize, Serialize};
use std::process::ExitCode;

/// `[estimator.alphabeta]`: the filter's gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct AlphaBetaConfig {
    /// Position gain α (dimensionless, 0 < α ≤ 1).
    alpha: f64,
    /// Velocity gain β (dimensionless, 0 ≤ β < 2), applied as β / Ts.
    beta: f64,
}

impl Default for AlphaBetaConfig {
    fn default() -> Self {
        Self { alpha: 0.5, beta: 0.1 }
    }
}

impl Tuning for AlphaBetaConfig {
    fn validate(&self) -> arekf_bench::Result<()> {
        let bad = |key: &str, v: f64, range: &str| {
            arekf_bench::Error::scenario(
                format!("estimator.alphabeta.{key}"),
                format!("{v} is not allowed: {key} must be {range}"),
            )
        };
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("alpha", self.alpha, "in (0, 1]"));
        }
        if !(0.0..2.0).contains(&self.beta) {
            return Err(bad("beta", self.beta, "in [0, 2)"));
        }
        Ok(())
    }
}

/// An alpha–beta filter on the joint angles, for any number of joints n (state (q, q̇), 2n
/// entries).
#[derive(Debug, Clone)]
struct AlphaBeta {
    /// Position gain α (dimensionless, 0 < α < 1).
    alpha: f64,
    /// Velocity gain β (dimensionless), applied as β / Ts.
    beta: f64,
    /// The control period Ts, s.
    ts: f64,
    x: Vec<f64>,
    diag: Diagnostics,
}

impl AlphaBeta {
    fn new(cfg: &EstimatorConfig, tuning: &AlphaBetaConfig) -> Self {
        let AlphaBetaConfig { alpha, beta } = *tuning;
        Self { alpha, beta, ts: cfg.process.ts, x: vec![0.0; 4], diag: Diagnostics::NONE }
    }
}

impl Estimator for AlphaBeta {
    fn reset(&mut self, x0: &[f64], _p0: DMatrixView<'_, f64>) {
        self.x.clear();
        self.x.extend_from_slice(x0);
        self.diag = Diagnostics::NONE;
    }

    fn predict(&mut self, _u: &[f64], dt: f64) -> Result<(), FilterError> {
        let n = self.x.len() / 2;
        for j in 0..n {
            self.x[j] += dt * self.x[j + n];
        }
        Ok(())
    }

    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        let n = self.x.len() / 2;
        for j in 0..n {
            let r = z.y()[j] - self.x[j];
            self.x[j] += self.alpha * r;
            self.x[j + n] += self.beta / self.ts * r;
        }
        self.diag = Diagnostics::without_covariance(z.y().len());
        if self.x.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(FilterError::NonFinite) }
    }

    fn estimate(&self) -> &[f64] {
        &self.x
    }

    fn covariance(&self) -> Option<DMatrixView<'_, f64>> {
        None
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }
}

fn main() -> ExitCode {
    let mut registry = Registry::new();
    if let Err(e) = registry.register::<AlphaBetaConfig>(
        "alphabeta",
        "alpha–beta filter on the joint angles (no covariance)",
        |cfg, tuning| Box::new(AlphaBeta::new(cfg, tuning)),
    ) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    arekf_bench::main_with(registry)
}
