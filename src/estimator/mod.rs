//! State estimators behind one trait (docs/estimators.md): the EKF (eqs. 8–12), the adaptive robust EKF
//! (eqs. 13–16, read as docs/estimators.md decides), the further filters users expect — the unscented
//! Kalman filter, the Huber-robust EKF and the Sage–Husa adaptive EKF — and the baselines
//! `raw` and `truth`.
//!
//! All filters share one process model, [`ProcessModel`]: the nominal analytic dynamics
//! discretized over Ts, with its Jacobian F = ∂f/∂x.

mod arekf;
mod augmented;
mod baseline;
mod core;
mod ekf;
mod huber;
mod iae;
mod imm;
mod kalman;
mod process;
mod registry;
mod sagehusa;
mod stf;
mod ukf;
mod vb;

pub use arekf::{Arekf, ArekfConfig, ArekfRule, ArekfVariant, HINF_GAMMA_RAISE, SwitchTest};
pub use augmented::{
    AugmentedEkf, AugmentedRule, Dekf, DekfConfig, Dmekf, DmekfConfig, augmented_derivative,
    augmented_propagate, augmented_propagate_over, lumped_disturbance,
};
pub use baseline::{JointRaw, JointTruth, Raw, Truth};
pub use core::{
    Diagonal, Factor, FadingCovariance, Innovation, KalmanCore, LargestEigenvalue, MeasurementNoise,
    Posterior, all_finite, cholesky, diag_m, innovation, innovation_cov, joseph_update, joseph_update_with,
    quadratic_form, symmetrize,
};
pub use ekf::{Ekf, EkfRule};
pub use huber::{HUBER_WEIGHT_TOL, Huber, HuberConfig, HuberRule};
pub use iae::{IAE_MAX_WINDOW, IAE_Q_MIN, IAE_R_MIN, Iae, IaeConfig, IaeRule};
pub use imm::{Imm, ImmConfig, ImmModeKind, ModeList, imm};
pub use kalman::{Kalman, UpdateRule};
pub use process::{Discretization, ProcessModel, Propagate, discretize};
pub(crate) use registry::resolved_table;
pub use registry::{Entry, NoTuning, Registry, SHARED_KEYS, Tuning};
pub use sagehusa::{SageHusa, SageHusaConfig, SageHusaRule};
pub use stf::{Stf, StfConfig, StfRule};
pub use ukf::{Ukf, UkfConfig, UkfRule};
pub use vb::{VB_RHO, Vbakf, VbakfConfig, VbakfRule, Vbr, VbrConfig, VbrRule};

use crate::math::{Mat4, State, Vec2};
use nalgebra::{DMatrixView, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Most joints an arm may have (n ≤ 7: the state has at most 2n = 14 entries).
pub const MAX_JOINTS: usize = 7;

/// Most entries of a reading: 2n for n = [`MAX_JOINTS`] joints in [`MeasureMode::Full`].
pub const MAX_READING: usize = 2 * MAX_JOINTS;

/// What the sensor measures (docs/loop.md step 3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeasureMode {
    /// Encoders and tachometers: y = x + v, G = I_2n (the paper's setup).
    #[default]
    Full,
    /// Encoders only: y = q + v, G = [I_n 0].
    Position,
}

impl MeasureMode {
    /// Measurement dimension m of the two-link arm (4 in full mode, 2 in position mode).
    pub const fn dim(self) -> usize {
        self.dim_for(2)
    }

    /// Measurement dimension m for an arm of `n` joints: 2n in full mode, n in position mode.
    pub const fn dim_for(self, n: usize) -> usize {
        match self {
            Self::Full => 2 * n,
            Self::Position => n,
        }
    }
}

/// One sensor reading of an arm with n joints: the n positions (rad), then, in
/// [`MeasureMode::Full`], the n velocities (rad/s). [`Measurement::y`] is its m entries (2n in
/// full mode, n in position mode; the two-link arm's m = [`MeasureMode::dim`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The reading, padded with zeros to [`MAX_READING`] entries (inside the crate; users read
    /// [`Measurement::y`], which does not fix the length).
    pub(crate) y: SVector<f64, MAX_READING>,
    /// Its meaningful entries m (n or 2n).
    pub(crate) m: usize,
    /// What it measures.
    pub(crate) mode: MeasureMode,
}

impl Measurement {
    /// A reading of `mode` with values `y`, all of them meaningful: y = (q1…qn) in position
    /// mode (m = n entries), (q1…qn, q̇1…q̇n) in full mode (m = 2n); at most [`MAX_READING`]
    /// entries are kept. A filter refuses a reading whose m does not fit its arm (full mode:
    /// m = 2n, position mode: m = n) with [`FilterError::NonFinite`], so a two-link reading
    /// is (q1, q2, q̇1, q̇2) in full mode and (q1, q2) in position mode (decision in
    /// docs/estimators.md: the length says m, nothing is padded).
    pub fn new(mode: MeasureMode, y: &[f64]) -> Self {
        let m = y.len().min(MAX_READING);
        let mut v = SVector::<f64, MAX_READING>::zeros();
        v.as_mut_slice()[..m].copy_from_slice(&y[..m]);
        Self { y: v, m, mode }
    }

    /// The two-link reading of a 4-entry `y` (its first m = `mode.dim()` entries used).
    #[inline]
    pub(crate) fn two_link(mode: MeasureMode, y: &State) -> Self {
        let mut v = SVector::<f64, MAX_READING>::zeros();
        v.fixed_rows_mut::<4>(0).copy_from(y);
        if mode == MeasureMode::Position {
            v[2] = 0.0;
            v[3] = 0.0;
        }
        Self { y: v, m: mode.dim(), mode }
    }

    /// The m meaningful entries: (q[, q̇]), rad and rad/s.
    pub fn y(&self) -> &[f64] {
        &self.y.as_slice()[..self.m]
    }

    /// What the reading measures.
    pub fn mode(&self) -> MeasureMode {
        self.mode
    }

    /// The number of joints n it reads (m in position mode, m/2 in full mode).
    pub fn joints(&self) -> usize {
        match self.mode {
            MeasureMode::Full => self.m / 2,
            MeasureMode::Position => self.m,
        }
    }

    /// The reading's m meaningful entries for a filter over `arm` = 2n arm states, or None
    /// when m does not fit (full mode: m = 2n; position mode: m = n).
    #[inline(always)]
    pub(crate) fn dim_for_arm(&self, arm: usize) -> Option<usize> {
        let want = match self.mode {
            MeasureMode::Full => arm,
            MeasureMode::Position => arm / 2,
        };
        (self.m == want).then_some(want)
    }

    /// The first `N` entries of the padded reading (zeros past m; N ≤ [`MAX_READING`] reads
    /// the reading, larger N pads with zeros).
    #[inline(always)]
    pub(crate) fn padded<const N: usize>(&self) -> SVector<f64, N> {
        if N <= MAX_READING {
            SVector::<f64, N>::from_fn(|i, _| self.y[i])
        } else {
            SVector::<f64, N>::from_fn(|i, _| if i < MAX_READING { self.y[i] } else { 0.0 })
        }
    }
}

/// Which branch of the AREKF's switch ran at a step (docs/estimators.md), reported in the
/// AREKF's [`Extras`].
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

/// The name of the oracle estimator, which reads the true state: a bound, not scored.
pub(crate) const ORACLE: &str = "truth";

/// Per-step diagnostics of the last update: what every filter with an innovation reports
/// alike. Filter-specific data (the AREKF's branch and γ, STF's fading factor) is in the
/// filter's [`Extras`].
///
/// Only the first m entries (m×m block) are meaningful; the rest of the storage is not
/// cleared between updates (an update writes m + m² values, not the whole 14 + 14² block), and
/// equality compares the meaningful part only.
#[derive(Debug, Clone, Copy)]
pub struct Diagnostics {
    /// Innovation ỹ = y − g(x⁻), the first m entries meaningful.
    pub(crate) innovation: SVector<f64, MAX_READING>,
    /// Its predicted covariance P_y⁻ = G P⁻ Gᵀ + R, the top-left m×m block meaningful.
    pub(crate) innovation_cov: SMatrix<f64, MAX_READING, MAX_READING>,
    /// ỹᵀ (P_y⁻)⁻¹ ỹ, where the estimator has a covariance.
    pub(crate) nis: Option<f64>,
    /// Measurement dimension m of the last update (0 before any update).
    pub(crate) m: usize,
}

impl Default for Diagnostics {
    fn default() -> Self {
        Self::NONE
    }
}

impl PartialEq for Diagnostics {
    /// The same m, NIS, innovation and innovation covariance (the meaningful entries).
    fn eq(&self, other: &Self) -> bool {
        self.m == other.m
            && self.nis == other.nis
            && self.innovation() == other.innovation()
            && self.innovation_cov() == other.innovation_cov()
    }
}

impl Diagnostics {
    /// Before any update: m = 0, no innovation, no NIS.
    pub const NONE: Self = Self {
        innovation: SVector::from_array_storage(nalgebra::ArrayStorage([[0.0; MAX_READING]; 1])),
        innovation_cov: SMatrix::from_array_storage(nalgebra::ArrayStorage(
            [[0.0; MAX_READING]; MAX_READING],
        )),
        nis: None,
        m: 0,
    };

    /// An update with innovation `innovation` (m = its length, at most [`MAX_READING`]), its
    /// predicted covariance `innovation_cov` (m×m, column-major) and NIS `nis`.
    pub fn new(innovation: &[f64], innovation_cov: DMatrixView<'_, f64>, nis: Option<f64>) -> Self {
        let m = innovation.len().min(MAX_READING);
        let mut d = Self { m, nis, ..Self::NONE };
        d.innovation.as_mut_slice()[..m].copy_from_slice(&innovation[..m]);
        for i in 0..m.min(innovation_cov.nrows()) {
            for j in 0..m.min(innovation_cov.ncols()) {
                d.innovation_cov[(i, j)] = innovation_cov[(i, j)];
            }
        }
        d
    }

    /// An update of dimension `m` by an estimator without a covariance (no innovation
    /// statistics, no NIS).
    pub const fn without_covariance(m: usize) -> Self {
        let mut d = Self::NONE;
        d.m = m;
        d
    }

    /// Records, in place, an update of dimension `M` with innovation `nu`, its predicted
    /// covariance `py` and NIS `nis` (writes m + m² entries; what a filter's update calls).
    #[inline(always)]
    pub(crate) fn record<const M: usize>(&mut self, nu: &SVector<f64, M>, py: &SMatrix<f64, M, M>, nis: f64) {
        self.innovation.fixed_rows_mut::<M>(0).copy_from(nu);
        self.innovation_cov.fixed_view_mut::<M, M>(0, 0).copy_from(py);
        self.nis = Some(nis);
        self.m = M;
    }

    /// Records, in place, an update of dimension `m` without a covariance (a baseline's).
    #[inline(always)]
    pub(crate) fn record_without_covariance(&mut self, m: usize) {
        self.nis = None;
        self.m = m;
    }

    /// Back to [`Diagnostics::NONE`]'s meaning (m = 0, no NIS) without clearing the storage.
    #[inline(always)]
    pub(crate) fn clear(&mut self) {
        self.nis = None;
        self.m = 0;
    }

    /// The innovation ỹ of the last update (m entries; empty before any).
    pub fn innovation(&self) -> &[f64] {
        &self.innovation.as_slice()[..self.m]
    }

    /// Its predicted covariance P_y⁻ (m×m; zeros for an estimator without a covariance).
    pub fn innovation_cov(&self) -> DMatrixView<'_, f64> {
        DMatrixView::from_slice_with_strides_generic(
            &self.innovation_cov.as_slice()[..self.m * MAX_READING],
            nalgebra::Dyn(self.m),
            nalgebra::Dyn(self.m),
            nalgebra::U1,
            nalgebra::Dyn(MAX_READING),
        )
    }

    /// The normalized innovation squared ỹᵀ (P_y⁻)⁻¹ ỹ; None without a covariance or
    /// before any update.
    pub fn nis(&self) -> Option<f64> {
        self.nis
    }

    /// Measurement dimension m of the last update (0 before any update).
    pub fn m(&self) -> usize {
        self.m
    }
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

/// Most mode probabilities an [`Extras`] carries (an IMM bank larger than this is refused).
pub const MAX_MODES: usize = 8;

/// A filter's extras: what it reports besides the arm's state and covariance, for traces and
/// summaries — what it learns (the disturbance-torque estimate d̂, the payload estimate m̂2,
/// the mode probabilities μ of a multiple-model bank) and its own per-step data (the AREKF's
/// branch and γ, STF's fading factor λ). Each field is `None` (`n_modes` = 0,
/// [`Branch::None`]) for a filter that does not have it.
///
/// Which of `d_hat`, `m2_hat` and the modes are present must not change over an estimator's
/// life (the loop reads the layout once, after construction, to fix the trace columns).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Extras {
    /// Disturbance torque estimate d̂ = (d̂1, d̂2), N·m.
    pub d_hat: Option<Vec2>,
    /// Payload (link-2 mass) estimate m̂2, kg.
    pub m2_hat: Option<f64>,
    /// Mode probabilities μ1…μM (the first `n_modes` entries; they sum to 1).
    pub mu: [f64; MAX_MODES],
    /// Number of modes M (0: not a multiple-model filter).
    pub n_modes: usize,
    /// Which branch of a switching filter (the AREKF) ran in the last update; counted in
    /// `robust_fraction`.
    pub branch: Branch,
    /// The AREKF's γ in force in the last update (hinf variant, after any raise).
    pub gamma: Option<f64>,
    /// STF's fading factor λ of the last update (≥ 1; 1 is the plain EKF).
    pub fading: Option<f64>,
}

impl Extras {
    /// The mode probabilities μ1…μM as a slice (empty for a single-model filter).
    pub fn modes(&self) -> &[f64] {
        &self.mu[..self.n_modes.min(MAX_MODES)]
    }

    /// Whether any of the learned quantities with trace columns (d̂, m̂2, μ) is present.
    pub fn has_columns(&self) -> bool {
        self.d_hat.is_some() || self.m2_hat.is_some() || self.n_modes > 0
    }
}

/// The path by which an oracle baseline is handed the true state. Only oracles (the `truth`
/// baseline) implement it; an estimator proper never sees the truth, and the loop calls
/// [`TruthOracle::observe_truth`] only on what [`Estimator::oracle`] returns.
pub trait TruthOracle {
    /// The true state x_{k+1} (rad, rad/s; 2n entries) of the period that just ended, handed
    /// over after [`Estimator::predict`] and before [`Estimator::update`] (also on a period
    /// whose reading dropped out).
    fn observe_truth(&mut self, x: &[f64]);
}

/// A state estimator driven by the closed loop.
///
/// # Contract
///
/// **Shapes.** The arm's state is x = (q, q̇) with 2n entries for n joints (n = 2 today:
/// (q1, q2, q̇1, q̇2)); vectors cross this trait as slices and matrices as column-major
/// [`DMatrixView`]s, so the trait does not fix n, while the built-in filters keep static
/// nalgebra sizes inside (docs/architecture.md). An estimator's `estimate` has 2n entries and
/// its covariance is 2n×2n (the (q, q̇) marginal for a filter that augments its state).
///
/// **Units.** rad, rad/s (q1 from the horizontal, q2 relative to link 1, positive lifting
/// against gravity); torques N·m; covariances in the squares of those units; time in s.
///
/// **Call order.** For every run the loop calls
///
/// ```text
/// reset(x̂0, P0)  ( predict(u_k, dt_k)  [oracle().observe_truth(x_{k+1})]  [update(z_{k+1})] )*
/// ```
///
/// `predict` once per control period with the torque held over it and the period's length
/// dt (s; the scenario's Ts in the closed loop, irregular for recorded logs); `update` after
/// it with the reading taken at the end of that period, skipped when the reading dropped out
/// (so two `predict`s may follow each other, never two `update`s). The accessors
/// (`estimate`, `covariance`, `diagnostics`, `nees`, `extras`) may be called at any time
/// after `reset` and describe the state after the last call. An estimator is reused for many
/// runs: `reset` must forget everything of the previous run (adaptive statistics included).
///
/// **Failure.** A numerical failure is returned as a [`FilterError`] (never a panic, never a
/// NaN carried on); the loop then ends the run and flags it diverged, and calls nothing but
/// the accessors (or `reset`) afterwards.
///
/// **Truth.** `update` is given the reading only. The one oracle baseline that needs the true
/// state gets it through [`Estimator::oracle`], which every estimator proper leaves `None`.
///
/// **Speed.** The loop calls `predict` and `update` once per period: they should not allocate
/// (the built-in filters allocate nothing; `tests/alloc.rs` checks).
pub trait Estimator: Send + std::fmt::Debug {
    /// Restarts from estimate `x0` (2n entries) with covariance `p0` (2n×2n).
    fn reset(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>);
    /// Time update over `dt` seconds with the control torque `u` (N·m, n entries) held.
    ///
    /// # Errors
    /// A [`FilterError`] when the result is not finite or P is not positive definite.
    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError>;
    /// Measurement update with reading `z` (taken at the end of the period just predicted).
    ///
    /// # Errors
    /// A [`FilterError`] when the innovation covariance or P is not positive definite.
    fn update(&mut self, z: &Measurement) -> Result<(), FilterError>;
    /// One control period: [`Estimator::predict`] with `u` over `dt`, then
    /// [`Estimator::update`] with `z` unless the reading dropped out (`None`). The loop calls
    /// this (after handing an oracle the period's true state); an estimator that needs the
    /// whole period at once (a plug-in: one round trip per period) overrides it.
    ///
    /// # Errors
    /// The first [`FilterError`] of the two calls.
    fn step(&mut self, u: &[f64], dt: f64, z: Option<&Measurement>) -> Result<(), FilterError> {
        self.predict(u, dt)?;
        match z {
            Some(z) => self.update(z),
            None => Ok(()),
        }
    }
    /// The current estimate x̂ = (q̂, q̂̇), 2n entries.
    fn estimate(&self) -> &[f64];
    /// The current covariance P of x̂ (2n×2n); None for an estimator without one (the
    /// baselines), whose NEES and NIS are then empty.
    fn covariance(&self) -> Option<DMatrixView<'_, f64>>;
    /// Diagnostics of the last update.
    fn diagnostics(&self) -> &Diagnostics;
    /// Normalized estimation error squared eᵀ P⁻¹ e of an estimation error `e` = x̂ − x
    /// (None without a covariance, or when P has no Cholesky factor). Filters override it to
    /// reuse the factor of their positive-definiteness check.
    fn nees(&self, e: &[f64]) -> Option<f64> {
        let p = self.covariance()?;
        if p.nrows() == 4 && p.ncols() == 4 && e.len() == 4 {
            let e = State::from_column_slice(e);
            return mat4_of(p).cholesky().map(|f| e.dot(&f.solve(&e)));
        }
        let e = nalgebra::DVector::from_column_slice(e);
        p.clone_owned().cholesky().map(|f| e.dot(&f.solve(&e)))
    }
    /// The filter's extras (what it learns, its own per-step data); nothing by default. The
    /// layout of the learned quantities is fixed for the estimator's life.
    fn extras(&self) -> Extras {
        Extras::default()
    }
    /// The per-joint disturbance-torque estimate d̂ (n entries, N·m) of a filter that learns
    /// one on an arm of n joints (`dekf`, `dmekf`), for its trace; None by default. Present or
    /// not for the estimator's whole life, as [`Estimator::extras`]' layout is.
    fn joint_disturbance(&self) -> Option<&[f64]> {
        None
    }
    /// The oracle path: `Some` only for a baseline that is handed the true state (`truth`).
    /// Estimators proper keep the default `None`.
    fn oracle(&mut self) -> Option<&mut dyn TruthOracle> {
        None
    }
}

/// A (column-major) view of a 4×4 matrix, as [`Estimator::covariance`] returns it.
#[inline]
pub fn view4(p: &Mat4) -> DMatrixView<'_, f64> {
    DMatrixView::from_slice(p.as_slice(), 4, 4)
}

/// The arm's state as a static vector, from an [`Estimator::estimate`] of 4 entries.
#[inline]
pub fn state_of(x: &[f64]) -> State {
    // An array copy: fewer instructions per call than `from_column_slice`'s element loop.
    let a: [f64; 4] = x[..4].try_into().unwrap_or([f64::NAN; 4]);
    State::from(a)
}

/// A covariance view of 4×4 as a static matrix.
#[inline]
pub fn mat4_of(p: DMatrixView<'_, f64>) -> Mat4 {
    Mat4::from_fn(|i, j| p[(i, j)])
}

/// eᵀ P⁻¹ e with the same Cholesky routine the built-in filters use for their NEES, for an
/// estimator that only reports P (a plug-in); None when P is not positive definite.
pub fn nees_of(p: &Mat4, e: &State) -> Option<f64> {
    core::cholesky(*p).map(|f| core::quadratic_form(f.l_dirty(), e))
}

/// Whether `p` passes the positive-definiteness test of the built-in filters (a Cholesky
/// factor of its lower triangle exists; NaN fails), for an estimator that only reports P.
pub fn is_positive_definite(p: &Mat4) -> bool {
    core::cholesky(*p).is_some()
}

/// The settings every estimator shares, given to every factory of the [`Registry`]: the
/// process model (nominal parameters, Ts, discretization), the assumed Q and R, and the
/// measurement mode. Each estimator's own tuning is its [`Tuning`] type, read from
/// `[estimator.<name>]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// The shared process model (nominal parameters, Ts, discretization).
    pub process: ProcessModel,
    /// Diagonal of the filter's process-noise covariance Q (eq. 9), per period: rad², rad²,
    /// (rad/s)², (rad/s)².
    pub q: State,
    /// Diagonal of the filter's measurement-noise covariance R (eq. 10): rad², rad², (rad/s)²,
    /// (rad/s)²; only the first m entries are used.
    pub r: State,
    /// The measurement mode the sensor is configured with. Each update follows the mode of the
    /// [`Measurement`] it is given (a reading says what it measures); this is the mode the
    /// loop is expected to feed.
    pub mode: MeasureMode,
}

impl Default for EstimatorConfig {
    /// The paper's filter setup (docs/scenarios.md): Table I model, Ts = 5 ms, Euler, Q = 1e-9 I4,
    /// R = 1e-1 I4, full measurements.
    fn default() -> Self {
        Self {
            process: ProcessModel::default(),
            q: State::repeat(1e-9),
            r: State::repeat(1e-1),
            mode: MeasureMode::Full,
        }
    }
}

impl EstimatorConfig {
    /// Checks Ts > 0 and every Q and R entry finite and > 0 (each estimator's tuning is
    /// checked by its [`Tuning`] type).
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key (`ts`, `noise.process_filter`,
    /// `noise.measurement_filter`) and the allowed range.
    pub fn validate(&self) -> crate::Result<()> {
        let ts = self.process.ts;
        if !(ts > 0.0 && ts.is_finite()) {
            return Err(crate::Error::scenario(
                "ts",
                format!("{} is not allowed: must be a finite number > 0", crate::format::number(ts)),
            ));
        }
        for (key, d) in [("noise.process_filter", &self.q), ("noise.measurement_filter", &self.r)] {
            if let Some(v) = d.iter().find(|v| !(**v > 0.0 && v.is_finite())) {
                return Err(crate::Error::scenario(
                    key,
                    format!(
                        "{} is not allowed: every variance must be a finite number > 0",
                        crate::format::number(*v)
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The built-in rows of the [`Registry`]: the one list of the built-in estimators (name,
/// one-line summary, in the suite's default list, factory from the shared settings and the
/// estimator's own [`Tuning`]), in the order the command line lists them. A new filter is one
/// module and one row here.
pub(crate) fn builtins(r: &mut Registry) {
    r.builtin("ekf", "extended Kalman filter (the paper's eqs. 8–12)", true, |c, _: &NoTuning| {
        Box::new(Ekf::new(c))
    });
    r.builtin("arekf", "the paper's adaptive robust EKF (eqs. 13–16)", true, |c, t| {
        Box::new(Arekf::new(c, t))
    });
    r.builtin("ukf", "unscented Kalman filter, scaled sigma points", true, |c, t| Box::new(Ukf::new(c, t)));
    r.builtin("huber", "Huber-robust EKF (iterated M-estimate of the update)", true, |c, t| {
        Box::new(Huber::new(c, t))
    });
    r.builtin("sagehusa", "Sage–Husa EKF adapting R with a fading factor", true, |c, t| {
        Box::new(SageHusa::new(c, t))
    });
    r.builtin(
        "stf",
        "strong tracking filter: one fading factor on F P Fᵀ (Zhou & Frank 1996)",
        true,
        |c, t| Box::new(Stf::new(c, t)),
    );
    r.builtin(
        "vbakf",
        "variational-Bayes filter for inaccurate Q and R (Huang et al. 2018)",
        true,
        |c, t| Box::new(Vbakf::new(c, t)),
    );
    r.builtin(
        "vbr",
        "variational-Bayes filter for a diagonal R (Särkkä & Nummenmaa 2009)",
        true,
        |c, t| Box::new(Vbr::new(c, t)),
    );
    r.builtin(
        "imm",
        "a bank of EKFs (or UKFs) over payloads m2, mixed as FilterPy's `IMMEstimator`",
        true,
        |c, t| imm(c, t),
    );
    r.builtin("dekf", "EKF with a random-walk disturbance-torque state (6 states)", true, |c, t| {
        Box::new(Dekf::new(c, t))
    });
    r.builtin("dmekf", "EKF with the disturbance and the payload m2 as states (7 states)", true, |c, t| {
        Box::new(Dmekf::new(c, t))
    });
    r.builtin(
        "iae",
        "innovation-based adaptive estimation of R and Q over a window (Mohamed & Schwarz 1999)",
        true,
        |c, t| Box::new(Iae::new(c, t)),
    );
    r.builtin(
        "raw",
        "the reading itself where the sensor measures it (no filter)",
        true,
        |c, _: &NoTuning| Box::new(Raw::new(c.process.ts)),
    );
    r.builtin(
        ORACLE,
        "an oracle: the true state at each reading, held between readings (a bound, not an estimator)",
        false,
        |_, _: &NoTuning| Box::new(Truth::new()),
    );
}
