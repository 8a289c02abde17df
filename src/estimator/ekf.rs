//! The extended Kalman filter, the paper's eqs. (8)–(12): the time update
//! x⁻ = f(x̂, u), P⁻ = F P Fᵀ + Q on the shared [`ProcessModel`](super::ProcessModel), and the
//! measurement update K = P⁻ Gᵀ (G P⁻ Gᵀ + R)⁻¹, x̂ = x⁻ + K (y − G x⁻), P in Joseph form —
//! both exactly the [`KalmanCore`]'s, so the rule is one line.
//!
//! The measurement model is linear, g(x) = G x with G = [I_m 0]: G = I4 (m = 4) for
//! [`MeasureMode::Full`](super::MeasureMode::Full) and G = [I2 0] (m = 2) for position mode.
//! Every matrix lives on the stack; neither predict nor update touches the heap.

use super::core::{Innovation, KalmanCore};
use super::kalman::{Kalman, UpdateRule};
use super::process::Propagate;
use super::{EstimatorConfig, FilterError};
use nalgebra::SVector;

/// The EKF's measurement update: [`KalmanCore::kalman_update`] (the time update is the
/// default one).
#[derive(Debug, Clone, Copy, Default)]
pub struct EkfRule;

impl<const N: usize, P: Propagate<N>> UpdateRule<N, P> for EkfRule {
    #[inline(always)]
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<N, P>,
        y: &SVector<f64, N>,
    ) -> Result<Innovation<M>, FilterError> {
        core.kalman_update::<M>(y)
    }
}

/// The extended Kalman filter, eqs. (8)–(12), on the shared process model.
pub type Ekf = Kalman<EkfRule>;

impl Ekf {
    /// A filter with the configuration's process model, Q = diag(`cfg.q`) and
    /// R = diag(first m entries of `cfg.r`), started at x̂ = 0, P = 1e-2 I4 until
    /// [`Estimator::reset`](super::Estimator::reset) is called.
    pub fn new(cfg: &EstimatorConfig) -> Self {
        Self::with_rule(cfg, EkfRule)
    }
}
