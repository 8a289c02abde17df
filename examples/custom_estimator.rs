//! Your own estimator in the whole `arekf-bench` command line: an alpha–beta filter on the
//! joint angles, registered as `alphabeta` beside the built-ins.
//!
//! ```text
//! cargo run --release --example custom_estimator -- run --scenario nominal --estimator ekf --estimator alphabeta
//! ```
//!
//! The filter predicts q⁺ = q + Ts q̇ (q̇ held), then corrects with the position residual
//! r = y_q − q⁺: q += α r, q̇ += (β / Ts) r (velocities read by the sensor are ignored, so it
//! works with `sensor.measure=position` too). It has no covariance, so NEES/NIS are not
//! computed for it, like the `raw` baseline.

use arekf_bench::estimator::{Diagnostics, Estimator, EstimatorConfig, FilterError, Measurement};
use arekf_bench::math::{Mat4, State, Vec2};
use arekf_bench::registry::Registry;
use std::process::ExitCode;

#[derive(Debug, Clone)]
struct AlphaBeta {
    alpha: f64,
    beta: f64,
    ts: f64,
    x: State,
    zeros: Mat4,
    diag: Diagnostics,
}

impl AlphaBeta {
    fn new(cfg: &EstimatorConfig) -> Self {
        Self {
            alpha: 0.5,
            beta: 0.1,
            ts: cfg.process.ts,
            x: State::zeros(),
            zeros: Mat4::zeros(),
            diag: Diagnostics { nis: f64::NAN, gamma: f64::NAN, ..Diagnostics::default() },
        }
    }
}

impl Estimator for AlphaBeta {
    fn name(&self) -> &str {
        "alphabeta"
    }
    fn reset(&mut self, x0: &State, _p0: &Mat4) {
        self.x = *x0;
    }
    fn predict(&mut self, _u: &Vec2) -> Result<(), FilterError> {
        self.x[0] += self.ts * self.x[2];
        self.x[1] += self.ts * self.x[3];
        Ok(())
    }
    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        for j in 0..2 {
            let r = z.y[j] - self.x[j];
            self.x[j] += self.alpha * r;
            self.x[j + 2] += self.beta / self.ts * r;
        }
        if self.x.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(FilterError::NonFinite) }
    }
    fn estimate(&self) -> &State {
        &self.x
    }
    fn covariance(&self) -> &Mat4 {
        &self.zeros
    }
    fn has_covariance(&self) -> bool {
        false
    }
    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }
}

fn main() -> ExitCode {
    let mut registry = Registry::new();
    if let Err(e) = registry.register("alphabeta", |cfg| Box::new(AlphaBeta::new(cfg))) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    arekf_bench::cli::main_with(registry)
}
