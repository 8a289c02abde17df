//! `dekf`, `dmekf` and `imm` for an arm of n joints on MuJoCo's nominal model
//! (docs/estimators.md, "Arms with n joints"):
//!
//! ```text
//! dekf:   x = (q, q̇, d̂) ∈ ℝ³ⁿ           dmekf:  x = (q, q̇, d̂, m̂) ∈ ℝ³ⁿ⁺¹
//! (q, q̇)⁺ = one mj_step of Ts from (q, q̇), ctrl = u / gear, qfrc_applied = d̂,
//!           the end-effector body's mass = its nominal mass + m̂ (dmekf);  d̂⁺ = d̂, m̂⁺ = m̂
//! F by forward differences (ε = 1e-6): the (q, q̇) columns as MujocoProcess's, a d̂ column
//!   by perturbing that joint's applied torque, the m̂ column by perturbing body_mass
//! Q = blkdiag(Q, Q_d Iₙ [, Q_m]),  P0 = blkdiag(P0, P_d0 Iₙ [, P_m0]),  d̂0 = 0
//! imm:    a bank of EKFs (or UKFs), mode j the nominal model with the end-effector body's
//!         mass m2_j, mixed and weighed as the two-link `imm` does (FilterPy's order)
//! ```
//!
//! d̂ enters as `qfrc_applied`, where the plant's load torque enters, so a saturated motor
//! (`ctrlrange`) clamps u and never d̂. m̂ is the payload above the nominal end-effector mass;
//! the tuning keys named m2 (`m2_0`, `m2_min`, `m2_max`, `imm.m2`) are that body's absolute
//! mass, as the two-link keys are link 2's (the body the two-link payload sits on); those a
//! scenario does not set follow the body's nominal mass (`DmekfConfig::for_nominal_mass`,
//! `ImmConfig::for_nominal_mass`, completed by the plan). A payload
//! at the body's centre of mass leaves its centre of mass and its inertia about it unchanged
//! (`add_end_effector_payload`), so only `body_mass` changes; no `mj_setConst` is needed for
//! the dynamics: the constants it recomputes from the masses (`body_subtreemass`, the
//! inverse weights) enter the step only as the origin of the centre-of-mass frame the
//! composite-inertia and recursive Newton–Euler passes use (any origin gives the same q̈,
//! up to rounding) and the constraint solver's regularization (joint limits, when one is
//! active). Each use restores the scratch model's mass; the plant's model is never touched.

use super::{MujocoProcess, NOMINAL_FD_EPSILON, Scratch, check_filter_noise, check_nominal};
use crate::estimator::{
    DekfConfig, Diagnostics, DmekfConfig, EkfRule, Estimator, Extras, FilterError, ImmConfig, ImmModeKind,
    Innovation, Kalman, KalmanCore, MAX_JOINTS, MAX_MODES, Measurement, Propagate, Tuning, UkfConfig,
    UkfRule, UpdateRule, cholesky, innovation, quadratic_form,
};
use crate::plant::JointArm;
use crate::{Error, Result};
use nalgebra::{DMatrixView, SMatrix, SVector};
use std::cell::RefCell;

/// The estimators of this module, as `joint_estimator` names them.
pub const JOINT_AUGMENTED: &[&str] = &["dekf", "dmekf", "imm"];

/// The tuning of `dekf`, `dmekf` and `imm` on an arm of n joints: the two-link keys, applied
/// per joint (`p_d0`, `q_d`) and to the end-effector body (`m2_0`, `m2_min`, `m2_max`,
/// `p_m0`, `q_m`; `imm.m2`, `p_stay`, `mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointAugmentedTuning {
    /// `estimator.dekf`.
    pub dekf: DekfConfig,
    /// `estimator.dmekf`.
    pub dmekf: DmekfConfig,
    /// `estimator.imm`.
    pub imm: ImmConfig,
}

/// The payload body of `dmekf`: the end-effector body and its nominal mass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PayloadBody {
    body: usize,
    mass: f64,
}

/// MuJoCo's nominal model with appended random-walk states: a per-joint disturbance torque d̂
/// (N = 3n) and, with a payload body, the payload m̂ at the end effector (N = 3n + 1). x⁺ is
/// one `mj_step` of Ts from (q, q̇) with ctrl = u / gear, `qfrc_applied` = d̂ (u + d̂ when the
/// actuation is bypassed) and the end-effector mass + m̂; F by forward differences (3n + 1
/// steps, 3n + 2 with m̂). No heap allocation after construction.
#[derive(Debug, Clone)]
pub struct MujocoAugmented {
    scratch: RefCell<Scratch>,
    ts: f64,
    payload: Option<PayloadBody>,
}

impl MujocoAugmented {
    /// `dekf`'s model: `process` with a disturbance state per joint.
    pub fn disturbance(process: MujocoProcess) -> Self {
        Self { scratch: process.scratch, ts: process.ts, payload: None }
    }

    /// `dmekf`'s model: `process` with a disturbance state per joint and the payload m̂ at
    /// the end-effector body (the body `plant.payload` uses: [`JointArm::end_effector`]).
    ///
    /// # Errors
    /// [`Error::Model`] when the nominal model is not an arm [`JointArm::of`] reads.
    pub fn with_payload(process: MujocoProcess) -> Result<Self> {
        let body = end_effector(&process)?;
        let mass = process.scratch.borrow().data.model().body_mass()[body];
        Ok(Self { scratch: process.scratch, ts: process.ts, payload: Some(PayloadBody { body, mass }) })
    }

    /// The number of joints n.
    pub fn joints(&self) -> usize {
        self.scratch.borrow().n
    }

    /// The number of states: 3n, or 3n + 1 with the payload.
    pub fn states(&self) -> usize {
        3 * self.joints() + usize::from(self.payload.is_some())
    }

    /// The payload body and its nominal mass (kg), for `dmekf`'s model.
    pub fn payload_body(&self) -> Option<(usize, f64)> {
        self.payload.map(|p| (p.body, p.mass))
    }

    /// The scratch model's mass of `body` now, kg (the nominal one between uses).
    pub fn body_mass(&self, body: usize) -> f64 {
        self.scratch.borrow().data.model().body_mass()[body]
    }
}

/// The end-effector body of the nominal model's arm.
fn end_effector(process: &MujocoProcess) -> Result<usize> {
    JointArm::of(process.scratch.borrow().data.model())
        .map(|a| a.end_effector)
        .map_err(|why| super::model_error(format!("{why}: no end-effector body for the payload")))
}

/// Sets `body`'s mass in the scratch's model.
fn set_body_mass(s: &mut Scratch, body: usize, kg: f64) {
    #[allow(unsafe_code)]
    // SAFETY: one value of an existing array changes; no size or address does, so the data
    // made for the model stays valid for it.
    unsafe {
        s.data.model_mut().body_mass_mut()[body] = kg;
    }
}

impl Scratch {
    /// One MuJoCo step from a reset data at (q, q̇) = the first 2n entries of `x`, with
    /// torque `u` (ctrl = u / gear) and the applied torque `d` (`qfrc_applied`; u + d when the
    /// actuation is bypassed): the first 2n entries of x⁺ (zeros after them), or None when
    /// MuJoCo could not integrate the state. `same_positions` as [`Scratch::step_from`].
    #[inline]
    fn step_applied<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
        d: &[f64; MAX_JOINTS],
        same_positions: bool,
    ) -> Option<SVector<f64, N>> {
        let n = self.n;
        self.load(x);
        let data = &mut self.data;
        match &self.drive {
            Some(drive) => {
                for (k, uk) in u.iter().enumerate().take(n) {
                    data.ctrl_mut()[drive.actuator[k]] = uk / drive.gear[k];
                    data.qfrc_applied_mut()[self.dof[k]] = d[k];
                }
            }
            None => {
                for (k, uk) in u.iter().enumerate().take(n) {
                    data.qfrc_applied_mut()[self.dof[k]] = uk + d[k];
                }
            }
        }
        self.finish(same_positions)
    }

    /// x⁺ and F of the augmented model ([`MujocoAugmented`]) with the payload body's mass
    /// already set to its nominal mass + m̂ (when there is one). None when a step failed.
    fn propagate_augmented<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
        payload: Option<(usize, f64)>,
    ) -> Option<(SVector<f64, N>, SMatrix<f64, N, N>)> {
        let n = self.n;
        let mut d = [0.0; MAX_JOINTS];
        for k in 0..n {
            d[k] = x[2 * n + k];
        }
        let mut x1 = self.step_applied(x, u, &d, false)?;
        let mut f = SMatrix::<f64, N, N>::zeros();
        for i in 2 * n..N {
            x1[i] = x[i];
            f[(i, i)] = 1.0;
        }
        // The velocity columns and the torque columns while the data's position stage is
        // x's (the torque does not enter it); then m̂'s and the positions', in full.
        for j in n..2 * n {
            let mut xj = *x;
            xj[j] += NOMINAL_FD_EPSILON;
            let dx = xj[j] - x[j];
            let yj = self.step_applied(&xj, u, &d, true)?;
            for i in 0..2 * n {
                f[(i, j)] = (yj[i] - x1[i]) / dx;
            }
        }
        for k in 0..n {
            let mut dk = d;
            dk[k] += NOMINAL_FD_EPSILON;
            let dd = dk[k] - d[k];
            let yj = self.step_applied(x, u, &dk, true)?;
            for i in 0..2 * n {
                f[(i, 2 * n + k)] = (yj[i] - x1[i]) / dd;
            }
        }
        if let Some((body, mass)) = payload {
            let bumped = mass + NOMINAL_FD_EPSILON;
            set_body_mass(self, body, bumped);
            let yj = self.step_applied(x, u, &d, false);
            set_body_mass(self, body, mass);
            let yj = yj?;
            let dm = bumped - mass;
            for i in 0..2 * n {
                f[(i, 3 * n)] = (yj[i] - x1[i]) / dm;
            }
        }
        for j in 0..n {
            let mut xj = *x;
            xj[j] += NOMINAL_FD_EPSILON;
            let dx = xj[j] - x[j];
            let yj = self.step_applied(&xj, u, &d, false)?;
            for i in 0..2 * n {
                f[(i, j)] = (yj[i] - x1[i]) / dx;
            }
        }
        Some((x1, f))
    }
}

impl MujocoAugmented {
    /// x⁺ and F over one period (NaN entries when a step failed, N is not this model's state
    /// size, u does not have n entries or `h` is not Ts); the payload body's mass is the
    /// nominal one again afterwards.
    #[allow(clippy::float_cmp)] // the one period the model was compiled for
    #[inline]
    fn propagate_checked<const N: usize>(
        &self,
        x: &SVector<f64, N>,
        u: &[f64],
        h: f64,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let nan = || (SVector::repeat(f64::NAN), SMatrix::repeat(f64::NAN));
        let mut s = self.scratch.borrow_mut();
        let n = s.n;
        if h != self.ts || N != 3 * n + usize::from(self.payload.is_some()) || u.len() != n {
            return nan();
        }
        let out = match self.payload {
            None => s.propagate_augmented(x, u, None),
            Some(p) => {
                let mass = p.mass + x[3 * n];
                set_body_mass(&mut s, p.body, mass);
                let out = s.propagate_augmented(x, u, Some((p.body, mass)));
                set_body_mass(&mut s, p.body, p.mass);
                out
            }
        };
        out.unwrap_or_else(nan)
    }

    /// x⁺ and F = ∂x⁺/∂x of one period (forward differences), for inspection and tests:
    /// NaN entries as the time update would see them.
    pub fn propagate_n_mut<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        self.propagate_checked(x, u, self.ts)
    }
}

/// `Propagate<N>` for dekf's N = 3n and dmekf's N = 3n + 1, n = 1…7 (disjoint lists).
macro_rules! augmented_propagate {
    ($($nn:literal)+) => {$(
        impl Propagate<$nn> for MujocoAugmented {
            #[inline]
            fn propagate_n(&self, x: &SVector<f64, $nn>, u: &[f64], h: f64) -> (SVector<f64, $nn>, SMatrix<f64, $nn, $nn>) {
                self.propagate_checked(x, u, h)
            }

            #[inline(always)]
            fn ts(&self) -> f64 {
                self.ts
            }

            #[inline(always)]
            fn arm_states(&self) -> usize {
                2 * self.scratch.borrow().n
            }
        }
    )+};
}
augmented_propagate!(3 6 9 12 15 18 21 4 7 10 13 16 19 22);

/// `dekf` (N = 3n) or `dmekf` (N = 3n + 1) for an arm of n joints: the EKF on
/// [`MujocoAugmented`], m̂ clamped after each update so the end-effector mass stays in
/// [`m2_min`, `m2_max`]. It reports the (q, q̇) marginal; its extras carry m̂2 as the
/// end-effector body's mass (nominal + m̂) and, for n = 2, d̂.
#[derive(Debug, Clone)]
pub struct JointAugmentedEkf<const N: usize> {
    core: KalmanCore<N, MujocoAugmented>,
    /// Initial values and prior variances of the appended states (n d̂ entries, then m̂).
    tail0: [f64; MAX_JOINTS + 1],
    tail_var: [f64; MAX_JOINTS + 1],
    /// The clamp of m̂, kg (relative to the nominal end-effector mass).
    payload_range: (f64, f64),
}

impl<const N: usize> JointAugmentedEkf<N>
where
    MujocoAugmented: Propagate<N>,
{
    /// `dekf` on `model` (without a payload body) or `dmekf` (with one): Q = diag(`q`, Q_d,
    /// [Q_m]), R = diag(`r`) (`q`, `r`: 2n entries, checked by the caller), the tuning
    /// assumed validated; started at x̂ = 0 until [`Estimator::reset`].
    fn new(model: MujocoAugmented, q: &[f64], r: &[f64], dekf: &DekfConfig, dmekf: &DmekfConfig) -> Self {
        let n = model.joints();
        let payload = model.payload_body();
        let (p_d0, q_d) = if payload.is_some() { (dmekf.p_d0, dmekf.q_d) } else { (dekf.p_d0, dekf.q_d) };
        let mut qm = SMatrix::<f64, N, N>::zeros();
        let mut rv = SVector::<f64, N>::zeros();
        for i in 0..2 * n {
            qm[(i, i)] = q[i];
            rv[i] = r[i];
        }
        let (mut tail0, mut tail_var) = ([0.0; MAX_JOINTS + 1], [0.0; MAX_JOINTS + 1]);
        for k in 0..n {
            qm[(2 * n + k, 2 * n + k)] = q_d;
            tail_var[k] = p_d0;
        }
        let mut payload_range = (0.0, 0.0);
        if let Some((_, mass)) = payload {
            qm[(3 * n, 3 * n)] = dmekf.q_m;
            tail0[n] = dmekf.m2_0 - mass;
            tail_var[n] = dmekf.p_m0;
            payload_range = (dmekf.m2_min - mass, dmekf.m2_max - mass);
        }
        Self { core: KalmanCore::new(model, qm, rv), tail0, tail_var, payload_range }
    }

    /// The Kalman core (the full augmented x̂ and P).
    pub fn core(&self) -> &KalmanCore<N, MujocoAugmented> {
        &self.core
    }

    /// The measurement update of dimension M: the EKF's, then m̂'s clamp.
    #[inline]
    fn update_m<const M: usize>(&mut self, y: &SVector<f64, N>) -> Result<(), FilterError> {
        let inn: Innovation<M> = self.core.kalman_update::<M>(y)?;
        if self.core.model.payload_body().is_some() {
            let i = 3 * self.core.model.joints();
            let (lo, hi) = self.payload_range;
            if !(self.core.x[i] >= lo && self.core.x[i] <= hi) {
                let mut x = self.core.x;
                x[i] = x[i].clamp(lo, hi);
                let p = self.core.p;
                self.core.set_prior(x, &p)?;
            }
        }
        self.core.diag.record(&inn.nu, &inn.py, inn.nis);
        Ok(())
    }
}

/// `Estimator` for the augmented filters at each N, with the arm's 2n and the reading sizes
/// M = 2n and n. The NEES is that of the (q, q̇) marginal P₂ₙ, whose Cholesky factor is the
/// leading 2n×2n block of P's (the same operations on the same entries, so the same bits).
macro_rules! augmented_estimator {
    ($($nn:literal, $arm:literal => [$($m:literal),+];)+) => {$(
        impl Estimator for JointAugmentedEkf<$nn> {
            fn reset(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>) {
                let k = $nn - self.core.arm_states();
                self.core.reset_arm_from(x0, p0, &self.tail0[..k], &self.tail_var[..k]);
            }

            fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
                self.core.ekf_predict(u, dt)
            }

            fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
                let y = z.padded::<$nn>();
                match z.dim_for_arm(self.core.arm_states()) {
                    $(Some($m) => self.update_m::<$m>(&y),)+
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
                if e.len() != $arm {
                    return None;
                }
                let e = SVector::<f64, $arm>::from_column_slice(e);
                let leading = |l: &SMatrix<f64, $nn, $nn>| l.fixed_view::<$arm, $arm>(0, 0).into_owned();
                match self.core.factor() {
                    Some(f) => Some(quadratic_form(&leading(f.l_dirty()), &e)),
                    None => cholesky(self.core.p.fixed_view::<$arm, $arm>(0, 0).into_owned())
                        .map(|f| quadratic_form(f.l_dirty(), &e)),
                }
            }

            fn extras(&self) -> Extras {
                let n = self.core.model.joints();
                let x = &self.core.x;
                Extras {
                    d_hat: (n == 2).then(|| crate::math::Vec2::new(x[4], x[5])),
                    m2_hat: self.core.model.payload_body().map(|(_, mass)| mass + x[3 * n]),
                    ..Extras::default()
                }
            }

            fn joint_disturbance(&self) -> Option<&[f64]> {
                let n = self.core.model.joints();
                Some(&self.core.x.as_slice()[2 * n..3 * n])
            }
        }
    )+};
}
augmented_estimator! {
    3, 2 => [2, 1]; 6, 4 => [4, 2]; 9, 6 => [6, 3]; 12, 8 => [8, 4]; 15, 10 => [10, 5];
    18, 12 => [12, 6]; 21, 14 => [14, 7];
    4, 2 => [2, 1]; 7, 4 => [4, 2]; 10, 6 => [6, 3]; 13, 8 => [8, 4]; 16, 10 => [10, 5];
    19, 12 => [12, 6]; 22, 14 => [14, 7];
}

/// The IMM bank for an arm of n joints (N = 2n): mode j a Kalman-type filter of rule `U`
/// (the EKF or the UKF) on the nominal model whose end-effector body has the mass m2_j, mixed,
/// weighed and combined in the two-link `imm`'s order (FilterPy's `IMMEstimator`; see
/// `arekf_bench::estimator::Imm`). Reports the combined estimate; m̂2 = Σ μ_j m2_j and μ as
/// extras.
#[derive(Debug, Clone)]
pub struct JointImm<U, const N: usize> {
    modes: Box<[Kalman<U, N, MujocoProcess>]>,
    m2: [f64; MAX_MODES],
    r: SVector<f64, N>,
    /// Markov matrix M (row = from).
    trans: [[f64; MAX_MODES]; MAX_MODES],
    mu: [f64; MAX_MODES],
    cbar: [f64; MAX_MODES],
    omega: [[f64; MAX_MODES]; MAX_MODES],
    likelihood: [f64; MAX_MODES],
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    diag: Diagnostics,
}

impl<U: UpdateRule<N, MujocoProcess>, const N: usize> JointImm<U, N>
where
    MujocoProcess: Propagate<N>,
    Kalman<U, N, MujocoProcess>: Estimator,
{
    /// A bank of `modes` (1…[`MAX_MODES`] filters, mode j's model with end-effector mass
    /// `m2[j]`), R = diag(`r`), staying in a mode with probability `p_stay` per period;
    /// started at x̂ = 0, P = 1e-2 I until [`Estimator::reset`].
    fn new(modes: Vec<Kalman<U, N, MujocoProcess>>, m2: &[f64], r: &[f64], p_stay: f64) -> Self {
        let n = modes.len();
        let mut masses = [0.0; MAX_MODES];
        masses[..n].copy_from_slice(&m2[..n]);
        let mut trans = [[0.0; MAX_MODES]; MAX_MODES];
        let off = if n > 1 { (1.0 - p_stay) / (n - 1) as f64 } else { 0.0 };
        for (i, row) in trans.iter_mut().enumerate().take(n) {
            for (j, v) in row.iter_mut().enumerate().take(n) {
                *v = if i == j { p_stay } else { off };
            }
        }
        let mut f = Self {
            modes: modes.into_boxed_slice(),
            m2: masses,
            r: SVector::<f64, N>::from_fn(|i, _| r.get(i).copied().unwrap_or(0.0)),
            trans,
            mu: [0.0; MAX_MODES],
            cbar: [0.0; MAX_MODES],
            omega: [[0.0; MAX_MODES]; MAX_MODES],
            likelihood: [0.0; MAX_MODES],
            x: SVector::zeros(),
            p: SMatrix::identity() * 1e-2,
            diag: Diagnostics::NONE,
        };
        let p0 = SMatrix::<f64, N, N>::identity() * 1e-2;
        f.restart(SVector::<f64, N>::zeros().as_slice(), DMatrixView::from_slice(p0.as_slice(), N, N));
        f
    }

    /// Mode probabilities μ.
    pub fn mode_probabilities(&self) -> &[f64] {
        &self.mu[..self.modes.len()]
    }

    /// The modes' filters.
    pub fn modes(&self) -> &[Kalman<U, N, MujocoProcess>] {
        &self.modes
    }

    fn restart(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>) {
        let n = self.modes.len();
        for f in self.modes.iter_mut() {
            f.reset(x0, p0);
        }
        let w = 1.0 / n as f64;
        let mut sum = 0.0;
        for j in 0..n {
            self.mu[j] = w;
            sum += w;
        }
        for j in 0..n {
            self.mu[j] /= sum;
        }
        self.likelihood = [0.0; MAX_MODES];
        self.mixing();
        let _ = self.combine();
        self.diag = Diagnostics::NONE;
    }

    /// FilterPy's `_compute_mixing_probabilities`.
    fn mixing(&mut self) {
        let n = self.modes.len();
        for j in 0..n {
            let mut c = 0.0;
            for i in 0..n {
                c += self.mu[i] * self.trans[i][j];
            }
            self.cbar[j] = c;
        }
        for i in 0..n {
            for j in 0..n {
                self.omega[i][j] = (self.trans[i][j] * self.mu[i]) / self.cbar[j];
            }
        }
    }

    /// FilterPy's `_compute_state_estimate` (weights μ).
    fn combine(&mut self) -> Result<(), FilterError> {
        let mut x = SVector::<f64, N>::zeros();
        for (f, mu) in self.modes.iter().zip(&self.mu) {
            x += f.core().x() * *mu;
        }
        let mut p = SMatrix::<f64, N, N>::zeros();
        for (f, mu) in self.modes.iter().zip(&self.mu) {
            let c = f.core();
            let y = c.x() - x;
            p += (y * y.transpose() + c.p()) * *mu;
        }
        if !x.iter().chain(p.iter()).all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    fn predict_bank(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let n = self.modes.len();
        let mut xs = [SVector::<f64, N>::zeros(); MAX_MODES];
        let mut ps = [SMatrix::<f64, N, N>::zeros(); MAX_MODES];
        for j in 0..n {
            let mut x = SVector::<f64, N>::zeros();
            for i in 0..n {
                x += self.modes[i].core().x() * self.omega[i][j];
            }
            let mut p = SMatrix::<f64, N, N>::zeros();
            for i in 0..n {
                let c = self.modes[i].core();
                let y = c.x() - x;
                p += (y * y.transpose() + c.p()) * self.omega[i][j];
            }
            xs[j] = x;
            ps[j] = p;
        }
        for (j, f) in self.modes.iter_mut().enumerate() {
            f.mix_in(&xs[j], &ps[j]);
            f.predict(u, dt)?;
        }
        self.combine()
    }

    fn update_m<const M: usize>(&mut self, y: &SVector<f64, N>) -> Result<(), FilterError> {
        let n = self.modes.len();
        let inn0 = innovation::<N, M>(&self.x, &self.p, &self.r, y)?;
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        let mut loglike = [0.0; MAX_MODES];
        for (j, f) in self.modes.iter_mut().enumerate() {
            let inn = f.update_arm::<M>(y)?;
            let l = inn.chol.l_dirty();
            let logdet: f64 = (0..M).map(|i| l[(i, i)].ln()).sum::<f64>() * 2.0;
            loglike[j] = -0.5 * (M as f64 * ln2pi + logdet + inn.nis);
            let like = loglike[j].exp();
            self.likelihood[j] = if like == 0.0 { f64::MIN_POSITIVE } else { like };
        }
        let mut sum = 0.0;
        for j in 0..n {
            self.mu[j] = self.cbar[j] * self.likelihood[j];
            sum += self.mu[j];
        }
        if !(sum >= f64::MIN_POSITIVE && sum.is_finite()) {
            let top = loglike[..n].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            sum = 0.0;
            for ((mu, cbar), ll) in self.mu.iter_mut().zip(&self.cbar).zip(&loglike).take(n) {
                *mu = cbar * (ll - top).exp();
                sum += *mu;
            }
        }
        for mu in &mut self.mu[..n] {
            *mu /= sum;
        }
        if !self.mu[..n].iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.mixing();
        self.combine()?;
        self.diag.record(&inn0.nu, &inn0.py, inn0.nis);
        Ok(())
    }
}

/// `Estimator` for the n-joint IMM at N = 2n, with the reading sizes M = 2n and n.
macro_rules! imm_estimator {
    ($($nn:literal => [$($m:literal),+];)+) => {$(
        impl<U: UpdateRule<$nn, MujocoProcess>> Estimator for JointImm<U, $nn>
        where
            Kalman<U, $nn, MujocoProcess>: Estimator,
        {
            fn reset(&mut self, x0: &[f64], p0: DMatrixView<'_, f64>) {
                self.restart(x0, p0);
            }

            fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
                self.predict_bank(u, dt)
            }

            fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
                let y = z.padded::<$nn>();
                match z.dim_for_arm($nn) {
                    $(Some($m) => self.update_m::<$m>(&y),)+
                    _ => Err(FilterError::NonFinite),
                }
            }

            fn estimate(&self) -> &[f64] {
                self.x.as_slice()
            }

            fn covariance(&self) -> Option<DMatrixView<'_, f64>> {
                Some(DMatrixView::from_slice(self.p.as_slice(), $nn, $nn))
            }

            fn diagnostics(&self) -> &Diagnostics {
                &self.diag
            }

            fn nees(&self, e: &[f64]) -> Option<f64> {
                if e.len() != $nn {
                    return None;
                }
                let e = SVector::<f64, $nn>::from_column_slice(e);
                cholesky(self.p).map(|f| quadratic_form(f.l_dirty(), &e))
            }

            fn extras(&self) -> Extras {
                let n = self.modes.len();
                let mut mu = [0.0; MAX_MODES];
                mu[..n].copy_from_slice(&self.mu[..n]);
                let m2_hat = (0..n).map(|j| self.mu[j] * self.m2[j]).sum();
                Extras { m2_hat: Some(m2_hat), mu, n_modes: n, ..Extras::default() }
            }
        }
    )+};
}
imm_estimator! {
    2 => [2, 1]; 4 => [4, 2]; 6 => [6, 3]; 8 => [8, 4]; 10 => [10, 5]; 12 => [12, 6]; 14 => [14, 7];
}

/// The nominal model of IMM mode j: `process`'s model with the end-effector body's mass
/// `m2` kg, compiled into its own [`MujocoProcess`] (with `mj_setConst`, as every nominal
/// model is).
fn mode_process(process: &MujocoProcess, body: usize, m2: f64) -> Result<MujocoProcess> {
    let mut model = process.model();
    model.body_mass_mut()[body] = m2;
    MujocoProcess::for_arm(model, process.ts(), process.integrator())
}

/// The n-joint IMM bank over `process`'s model (n joints) with the end-effector body's masses
/// `m2` (1…[`MAX_MODES`] modes, kg, each > 0: the caller validates), staying in a mode with
/// probability `p_stay`, EKF or UKF modes (`mode`), Q = diag(`q`), R = diag(`r`) (2n entries).
/// Every mode's model is compiled from `process`'s with its mass (`mj_setConst` included), so
/// a mode at the nominal mass is `process`'s model exactly.
///
/// # Errors
/// [`Error::Scenario`] for a mode count outside 1…[`MAX_MODES`]; [`Error::Model`] when the
/// model has no end-effector body or a mode's model is not a nominal model.
pub fn joint_imm(
    process: MujocoProcess,
    n: usize,
    m2: &[f64],
    p_stay: f64,
    mode: ImmModeKind,
    q: &[f64],
    r: &[f64],
) -> Result<Box<dyn Estimator + Send>> {
    if m2.is_empty() || m2.len() > MAX_MODES {
        return Err(Error::scenario(
            "estimator.imm.m2",
            format!("{} values are not allowed: the bank needs 1 to {MAX_MODES} masses", m2.len()),
        ));
    }
    let body = end_effector(&process)?;
    fn bank<U, const N: usize>(
        process: &MujocoProcess,
        body: usize,
        m2: &[f64],
        p_stay: f64,
        q: &[f64],
        r: &[f64],
        rule: U,
    ) -> Result<Box<dyn Estimator + Send>>
    where
        U: UpdateRule<N, MujocoProcess> + 'static,
        MujocoProcess: Propagate<N>,
        Kalman<U, N, MujocoProcess>: Estimator,
        JointImm<U, N>: Estimator,
    {
        let mut modes = Vec::with_capacity(m2.len());
        for kg in m2 {
            let core = KalmanCore::<N, MujocoProcess>::new(
                mode_process(process, body, *kg)?,
                SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::from_column_slice(q)),
                SVector::<f64, N>::from_column_slice(r),
            );
            modes.push(Kalman::from_parts(core, rule.clone()));
        }
        Ok(Box::new(JointImm::new(modes, m2, r, p_stay)))
    }
    macro_rules! dispatch {
        ($($j:literal => $nn:literal),+) => {
            match (n, mode) {
                $(
                    ($j, ImmModeKind::Ekf) => bank::<_, $nn>(&process, body, m2, p_stay, q, r, EkfRule),
                    ($j, ImmModeKind::Ukf) => {
                        bank::<_, $nn>(&process, body, m2, p_stay, q, r, UkfRule::new(UkfConfig::default()))
                    }
                )+
                _ => unreachable!("n is 1 to 7, checked by the caller"),
            }
        };
    }
    dispatch!(1 => 2, 2 => 4, 3 => 6, 4 => 8, 5 => 10, 6 => 12, 7 => 14)
}

/// `dekf`, `dmekf` or `imm` for an arm of `n` joints (1…7) on the MuJoCo nominal model
/// `nominal` builds (its joints n, its period `ts`), with Q = diag(`q`), R = diag(`r`) (2n
/// entries each) for the arm's states and `tuning` for the rest. The size is dispatched here,
/// once: N = 3n (`dekf`), 3n + 1 (`dmekf`), 2n (`imm`'s modes).
///
/// # Errors
/// [`Error::Usage`] for another name; [`Error::Scenario`] for n outside 1…7, a period that is
/// not > 0, Q or R of the wrong length or not finite and > 0, a tuning its type refuses (or a
/// UKF κ ≤ −2n for UKF modes); what `nominal` returns; [`Error::Model`] when the nominal model
/// is not the arm's or has no end-effector body.
pub fn joint_augmented_estimator(
    name: &str,
    n: usize,
    ts: f64,
    nominal: impl FnOnce() -> Result<MujocoProcess>,
    q: &[f64],
    r: &[f64],
    tuning: &JointAugmentedTuning,
) -> Result<Box<dyn Estimator + Send>> {
    if !JOINT_AUGMENTED.contains(&name) {
        return Err(Error::Usage(format!(
            "`{name}` is not one of {}: no augmented n-joint estimator of that name",
            JOINT_AUGMENTED.join(", ")
        )));
    }
    if !(1..=MAX_JOINTS).contains(&n) {
        return Err(Error::scenario(
            "plant.model",
            format!("an arm of {n} joints is not allowed: the estimators take 1 to {MAX_JOINTS} joints"),
        ));
    }
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::scenario("ts", format!("{ts} is not allowed: must be > 0 s")));
    }
    check_filter_noise(n, q, r)?;
    match name {
        "dekf" => tuning.dekf.validate()?,
        "dmekf" => tuning.dmekf.validate()?,
        _ => {
            tuning.imm.validate()?;
            if tuning.imm.mode == ImmModeKind::Ukf {
                UkfConfig::default().validate_for(2 * n)?;
            }
        }
    }
    let process = nominal()?;
    check_nominal(&process, n, ts)?;
    if name == "imm" {
        let t = &tuning.imm;
        return joint_imm(process, n, t.m2.as_slice(), t.p_stay, t.mode, q, r);
    }
    let model = if name == "dmekf" {
        MujocoAugmented::with_payload(process)?
    } else {
        MujocoAugmented::disturbance(process)
    };
    let (dekf, dmekf) = (&tuning.dekf, &tuning.dmekf);
    macro_rules! dispatch {
        ($($j:literal => $d:literal, $m:literal),+) => {
            match (n, name) {
                $(
                    ($j, "dekf") => Box::new(JointAugmentedEkf::<$d>::new(model, q, r, dekf, dmekf)) as Box<dyn Estimator + Send>,
                    ($j, _) => Box::new(JointAugmentedEkf::<$m>::new(model, q, r, dekf, dmekf)),
                )+
                _ => unreachable!("n is 1 to 7, checked above"),
            }
        };
    }
    Ok(dispatch!(1 => 3, 4, 2 => 6, 7, 3 => 9, 10, 4 => 12, 13, 5 => 15, 16, 6 => 18, 19, 7 => 21, 22))
}
