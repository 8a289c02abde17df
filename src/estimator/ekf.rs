//! The extended Kalman filter, the paper's eqs. (8)–(12): the time update
//! x⁻ = f(x̂, u), P⁻ = F P Fᵀ + Q on the shared [`ProcessModel`], and the measurement update
//! K = P⁻ Gᵀ (G P⁻ Gᵀ + R)⁻¹, x̂ = x⁻ + K (y − G x⁻), P in Joseph form — both exactly the
//! [`KalmanCore`]'s, so this module holds only the wiring.
//!
//! The measurement model is linear, g(x) = G x with G = [I_m 0]: G = I4 (m = 4) for
//! [`MeasureMode::Full`](super::MeasureMode::Full) and G = [I2 0] (m = 2) for position mode.
//! Every matrix lives on the stack; neither predict nor update touches the heap.

use super::core::{KalmanCore, kalman_state_methods};
use super::process::ProcessModel;
use super::{Estimator, EstimatorConfig, FilterError};
use crate::math::{Mat4, State, Vec2};

impl ProcessModel {
    /// The EKF time update of `core` with torque `u` and process noise `q`:
    /// x⁻ = f(x̂, u), P⁻ = F P Fᵀ + Q with F = ∂f/∂x at x̂.
    ///
    /// # Errors
    /// [`FilterError::NonFinite`] on a non-finite input or result,
    /// [`FilterError::CovarianceNotPositiveDefinite`] when P⁻ is not positive definite.
    #[inline]
    pub(crate) fn ekf_predict(
        &self,
        core: &mut KalmanCore<4>,
        q: &Mat4,
        u: &Vec2,
        dt: f64,
    ) -> Result<(), FilterError> {
        if !u.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let (xp, f) = self.propagate_over(&core.x, u, dt);
        core.time_update(xp, &f, q)
    }
}

/// The extended Kalman filter, eqs. (8)–(12), on the shared [`ProcessModel`].
#[derive(Debug, Clone, Copy)]
pub struct Ekf {
    model: ProcessModel,
    q: Mat4,
    r: State,
    core: KalmanCore<4>,
}

impl Ekf {
    /// A filter with the configuration's process model, Q = diag(`cfg.q`) and
    /// R = diag(first m entries of `cfg.r`), started at x̂ = 0, P = 1e-2 I4 until
    /// [`Estimator::reset`] is called.
    pub fn new(cfg: &EstimatorConfig) -> Self {
        Self { model: cfg.process, q: Mat4::from_diagonal(&cfg.q), r: cfg.r, core: KalmanCore::new() }
    }

    /// The process model the filter propagates with.
    pub fn model(&self) -> &ProcessModel {
        &self.model
    }

    fn update_m<const M: usize>(&mut self, y: &State) -> Result<(), FilterError> {
        self.core.kalman_update::<M>(&self.r, y)
    }
}

impl Estimator for Ekf {
    fn reset(&mut self, x0: &[f64], p0: nalgebra::DMatrixView<'_, f64>) {
        let (x0, p0) = (&super::state_of(x0), &super::mat4_of(p0));
        self.core.reset(x0, p0);
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let u = &Vec2::from_column_slice(&u[..2]);
        self.model.ekf_predict(&mut self.core, &self.q, u, dt)
    }

    kalman_state_methods!();
}
