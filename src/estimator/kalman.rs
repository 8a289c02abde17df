//! One Kalman-type filter = a [`KalmanCore`] (process model, Q, R, x̂, P, the shared steps)
//! and an [`UpdateRule`] (what the filter does differently): [`Kalman`] writes the
//! scaffolding once — construction, `reset`, `predict` (the EKF's by default), the dispatch
//! on the measurement mode, the accessors, the NEES — and each filter file keeps its docs,
//! its tuning and its rule. The EKF is `Kalman<EkfRule>`; "the EKF with my twist" is a new
//! rule (docs/library.md).

use super::core::{Innovation, KalmanCore, record_diagnostics};
use super::process::{ProcessModel, Propagate};
use super::{Diagnostics, Estimator, EstimatorConfig, Extras, FilterError, Measurement};
use crate::math::{Mat4, Vec2};
use nalgebra::{DMatrixView, SMatrix, SVector};

/// What a Kalman-type filter over N states with process model `P` does differently from the
/// EKF: its measurement update (required), and optionally its time update, its own state
/// (reset with the core), the prior of the appended states, and its extras. The defaults
/// (N = 4, the analytic [`ProcessModel`]) are the two-link filters'.
///
/// The hooks are handed the filter's [`KalmanCore`]: its shared steps
/// ([`KalmanCore::ekf_predict`], [`KalmanCore::innovation`], [`KalmanCore::joseph`],
/// [`KalmanCore::update_with`], [`KalmanCore::kalman_update`], …) are the building blocks.
///
/// ```
/// use arekf_bench::estimator::{Estimator, EstimatorConfig, FilterError, Innovation, Kalman, KalmanCore, UpdateRule};
/// use arekf_bench::State;
///
/// /// The EKF with R inflated by a constant factor.
/// #[derive(Debug, Clone, Copy)]
/// struct Inflated(f64);
///
/// impl UpdateRule for Inflated {
///     fn update<const M: usize>(&mut self, core: &mut KalmanCore<4>, y: &State) -> Result<Innovation<M>, FilterError> {
///         let inn = core.innovation::<M>(y)?; // what the diagnostics report
///         let (p, r) = (*core.p(), core.r * self.0);
///         core.update_with::<M, State>(&p, &r, &inn.nu)?; // P_y with the other R, then Joseph
///         Ok(inn)
///     }
/// }
///
/// let mut filter = Kalman::with_rule(&EstimatorConfig::default(), Inflated(4.0));
/// filter.predict(&[0.0, 0.0], 0.005).unwrap();
/// assert_eq!(filter.estimate().len(), 4);
/// ```
pub trait UpdateRule<const N: usize = 4, P: Propagate<N> = ProcessModel>:
    Clone + std::fmt::Debug + Send
{
    /// The measurement update of the core's prior with reading `y` (padded to N entries, the
    /// first `M` meaningful: M = 2n or n by the reading's mode): replaces x̂ and P and returns
    /// the innovation the diagnostics report (ν, P_y⁻, NIS; for the EKF the prior's own).
    ///
    /// # Errors
    /// A [`FilterError`] on a non-finite value or a covariance that is not positive definite.
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<N, P>,
        y: &SVector<f64, N>,
    ) -> Result<Innovation<M>, FilterError>;

    /// The time update over `dt` seconds with torque `u` (n entries) held; the EKF's
    /// ([`KalmanCore::ekf_predict`]) unless overridden.
    ///
    /// # Errors
    /// A [`FilterError`] on a non-finite value or a covariance that is not positive definite.
    #[inline(always)]
    fn predict(&mut self, core: &mut KalmanCore<N, P>, u: &[f64], dt: f64) -> Result<(), FilterError> {
        core.ekf_predict(u, dt)
    }

    /// Restarts the rule's own state (adaptive statistics, counters, an adapted Q or R in the
    /// core), after the core was reset to (x̂0, P0). Nothing by default.
    fn reset(&mut self, core: &mut KalmanCore<N, P>) {
        let _ = core;
    }

    /// Initial values and prior variances of the entries after the arm's 2n (an augmented
    /// state); none by default.
    fn augmented_prior(&self) -> (&[f64], &[f64]) {
        (&[], &[])
    }

    /// The filter's extras; none by default.
    fn extras(&self, core: &KalmanCore<N, P>) -> Extras {
        let _ = core;
        Extras::default()
    }
}

/// A Kalman-type filter: a [`KalmanCore`] over N states with process model `P` driven by an
/// [`UpdateRule`]. It implements [`Estimator`] (for N = 2, 4, 6, 7, 8, 10, 12, 14: the arm's
/// 2n for n = 1…7 and the analytic augmented 6 and 7): the estimate and covariance it reports
/// are the (q, q̇) marginal; the NEES reuses P's factor.
#[derive(Debug, Clone, Copy)]
pub struct Kalman<U, const N: usize = 4, P = ProcessModel> {
    core: KalmanCore<N, P>,
    rule: U,
}

impl<U, const N: usize, P> Kalman<U, N, P> {
    /// A filter from its core (model, Q, R; started at x̂ = 0, P = 1e-2 I until
    /// [`Estimator::reset`]) and its rule.
    pub fn from_parts(core: KalmanCore<N, P>, rule: U) -> Self {
        Self { core, rule }
    }

    /// The Kalman core: x̂, P, Q, R, the process model.
    pub fn core(&self) -> &KalmanCore<N, P> {
        &self.core
    }

    /// The update rule and its state.
    pub fn rule(&self) -> &U {
        &self.rule
    }

    /// The process model the filter propagates with.
    pub fn model(&self) -> &P {
        &self.core.model
    }
}

impl<U> Kalman<U, 4> {
    /// A filter over the arm's four states with the configuration's process model,
    /// Q = diag(`cfg.q`) and R = diag(first m entries of `cfg.r`), and rule `rule`.
    pub fn with_rule(cfg: &EstimatorConfig, rule: U) -> Self {
        Self::from_parts(KalmanCore::new(cfg.process, Mat4::from_diagonal(&cfg.q), cfg.r), rule)
    }
}

impl<U: UpdateRule<N, P>, const N: usize, P: Propagate<N>> Kalman<U, N, P> {
    /// The time update with a static two-link torque (what [`Estimator::predict`] runs with
    /// the slice).
    ///
    /// # Errors
    /// As the rule's [`UpdateRule::predict`].
    #[inline(always)]
    pub fn predict_arm(&mut self, u: &Vec2, dt: f64) -> Result<(), FilterError> {
        self.rule.predict(&mut self.core, u.as_slice(), dt)
    }

    /// The measurement update of dimension `M` without recording the diagnostics: the
    /// rule's update, returning its innovation (what an IMM bank weighs the mode by).
    ///
    /// # Errors
    /// As the rule's [`UpdateRule::update`].
    #[inline]
    pub fn update_arm<const M: usize>(&mut self, y: &SVector<f64, N>) -> Result<Innovation<M>, FilterError> {
        self.rule.update::<M>(&mut self.core, y)
    }

    /// Restarts from the arm's (x̂0, P0) (and the rule's prior of any appended states).
    #[inline]
    fn restart(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>) {
        let (tail, tail_var) = self.rule.augmented_prior();
        self.core.reset_arm_from(x0, p0, tail, tail_var);
        self.rule.reset(&mut self.core);
    }

    /// Replaces x̂ and P (an IMM's mixed prior), leaving the rule's own state as it is.
    #[inline]
    pub(crate) fn mix_in(&mut self, x: &SMatrix<f64, N, 1>, p: &SMatrix<f64, N, N>) {
        self.core.reset(x, p);
    }

    #[inline(always)]
    fn update_m<const M: usize>(&mut self, y: &SVector<f64, N>) -> Result<(), FilterError> {
        let inn = self.rule.update::<M>(&mut self.core, y)?;
        record_diagnostics(&mut self.core.diag, &inn);
        Ok(())
    }
}

/// `Estimator` for `Kalman<U, N, P>` at each state size N in use, with the measurement sizes M
/// a reading can have there (M = 2n in full mode, n in position mode, for the arm's 2n of the
/// process model: 2n = N for MuJoCo's nominal model, 4 for the analytic model and its augmented
/// 6 and 7). One impl per N because the dispatch from a reading's m to the const M must list
/// the sizes; a size not listed is never instantiated (docs/architecture.md).
macro_rules! kalman_estimator {
    ($($n:literal => [$($m:literal),+];)+) => {$(
        impl<U: UpdateRule<$n, P>, P: Propagate<$n> + Send + std::fmt::Debug> Estimator for Kalman<U, $n, P> {
            fn reset(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>) {
                self.restart(x0, p0);
            }

            fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
                self.rule.predict(&mut self.core, u, dt)
            }

            /// The rule's update with the reading's m (2n in full mode, n in position mode);
            /// a reading of another size is [`FilterError::NonFinite`].
            fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
                let Some(m) = z.dim_for_arm(self.core.arm_states()) else {
                    return Err(FilterError::NonFinite);
                };
                let y = z.padded::<$n>();
                match m {
                    $($m => self.update_m::<$m>(&y),)+
                    _ => Err(FilterError::NonFinite),
                }
            }

            fn estimate(&self) -> &[f64] {
                self.core.state()
            }

            fn covariance(&self) -> Option<DMatrixView<'_, f64>> {
                Some(self.core.covariance())
            }

            fn diagnostics(&self) -> &Diagnostics {
                &self.core.diag
            }

            fn nees(&self, e: &[f64]) -> Option<f64> {
                self.core.nees(e)
            }

            fn extras(&self) -> Extras {
                self.rule.extras(&self.core)
            }
        }
    )+};
}

kalman_estimator! {
    2 => [1, 2];
    4 => [4, 2];
    6 => [4, 2, 6, 3];
    7 => [4, 2];
    8 => [8, 4];
    10 => [10, 5];
    12 => [12, 6];
    14 => [14, 7];
}
