//! State estimators behind one trait (SPEC §5): the EKF (eqs. 8–12), the adaptive robust EKF
//! (eqs. 13–16, read as SPEC §5 decides), and the baselines `raw` and `truth`.
//!
//! All filters share one process model, [`ProcessModel`]: the nominal analytic dynamics
//! discretized over Ts, with its Jacobian F = ∂f/∂x.

use crate::math::{Mat4, State, Vec2};
use serde::{Deserialize, Serialize};

/// What the sensor measures (SPEC §2 step 3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeasureMode {
    /// Encoders and tachometers: y = x + v, G = I4 (the paper's setup).
    #[default]
    Full,
    /// Encoders only: y = (q1, q2) + v, G = [I2 0].
    Position,
}

impl MeasureMode {
    /// Measurement dimension m.
    pub const fn dim(self) -> usize {
        match self {
            Self::Full => 4,
            Self::Position => 2,
        }
    }
}

/// One sensor reading: the first [`MeasureMode::dim`] entries of `y` are meaningful
/// (positions first, rad; then velocities, rad/s); the rest are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The reading, padded with zeros to 4 entries.
    pub y: State,
    /// What it measures.
    pub mode: MeasureMode,
}

/// Which branch of the AREKF's switch ran at a step (SPEC §5).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Branch {
    /// No switch (an estimator without one, or a step without an update).
    #[default]
    None,
    /// Innovations as predicted: the plain EKF update, Ξ = P⁻.
    Ekf,
    /// The robust branch ran.
    Robust,
}

/// Per-step diagnostics of the last update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Diagnostics {
    /// Innovation ỹ = y − g(x⁻); first m entries meaningful.
    pub innovation: State,
    /// Its predicted covariance P_y⁻ = G P⁻ Gᵀ + R (the top-left m×m block is meaningful).
    pub innovation_cov: Mat4,
    /// Normalized innovation squared ỹᵀ (P_y⁻)⁻¹ ỹ (NaN for estimators without a covariance).
    pub nis: f64,
    /// Measurement dimension m of the last update (0 before any update).
    pub m: usize,
    /// Which AREKF branch ran.
    pub branch: Branch,
    /// The γ in force (hinf variant, after any raise); NaN where not applicable.
    pub gamma: f64,
}

/// A numerical failure inside a filter: a result (the run is flagged diverged), never a panic
/// and never a NaN carried on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FilterError {
    /// The state covariance P stopped being symmetric positive definite.
    #[error("state covariance is not positive definite")]
    CovarianceNotPositiveDefinite,
    /// The innovation covariance P_y stopped being positive definite.
    #[error("innovation covariance is not positive definite")]
    InnovationNotPositiveDefinite,
    /// A state, input or measurement held a NaN or infinity.
    #[error("non-finite value in the estimator")]
    NonFinite,
}

/// A state estimator driven by the closed loop: predict with the torque applied over the
/// period, then (unless the reading dropped out) update with the new reading.
pub trait Estimator: Send + std::fmt::Debug {
    /// Short name (`ekf`, `arekf`, `raw`, `truth`, …), as used on the command line.
    fn name(&self) -> &'static str;
    /// Restarts from estimate `x0` with covariance `p0`.
    fn reset(&mut self, x0: &State, p0: &Mat4);
    /// Time update over one control period with the control torque `u` (N·m) held.
    ///
    /// # Errors
    /// A [`FilterError`] when the result is not finite or P is not positive definite.
    fn predict(&mut self, u: &Vec2) -> Result<(), FilterError>;
    /// Measurement update with reading `z`. `truth` is the true state, used only by the
    /// `truth` oracle baseline; filters must ignore it.
    ///
    /// # Errors
    /// A [`FilterError`] when the innovation covariance or P is not positive definite.
    fn update(&mut self, z: &Measurement, truth: &State) -> Result<(), FilterError>;
    /// The current estimate x̂ = (q̂1, q̂2, q̂̇1, q̂̇2).
    fn estimate(&self) -> &State;
    /// The current covariance P (zeros for baselines without one).
    fn covariance(&self) -> &Mat4;
    /// Whether [`Estimator::covariance`] is meaningful (NEES/NIS are NaN otherwise).
    fn has_covariance(&self) -> bool {
        true
    }
    /// Diagnostics of the last update.
    fn diagnostics(&self) -> &Diagnostics;
}
