//! The shared process model of every filter (docs/estimators.md): the nominal analytic arm dynamics of
//! docs/conventions.md (the paper's eqs. 1 and 4, with the disturbance d unknown and therefore absent)
//! discretized over one control period Ts, together with its Jacobian F = ∂f/∂x used in the
//! covariance prediction P⁻ = F P Fᵀ + Q (the paper's eq. 9).

use crate::arm::ArmParams;
use crate::math::{Mat4, State, Vec2};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// How the continuous dynamics ẋ = a(x, u) are discretized over Ts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Discretization {
    /// Explicit Euler, x⁺ = x + Ts·a(x, u), F = I + Ts·A(x) (the default, docs/estimators.md).
    #[default]
    Euler,
    /// One classical RK4 step of length Ts; F by the chain rule through the four stages.
    Rk4,
    /// Semi-implicit (symplectic) Euler, the velocity first and then the position with the new
    /// velocity: q̇⁺ = q̇ + Ts·q̈(x, u), q⁺ = q + Ts·q̇⁺ (MuJoCo's `Euler` integrator on a
    /// model without damping; docs/nominal-model.md). Scenario value `semi-implicit`.
    #[serde(rename = "semi-implicit")]
    SemiImplicit,
}

/// The filters' discrete-time process model x⁺ = f(x, u) (the paper's eq. 8 without noise).
///
/// The model knows the *nominal* parameters only and ignores the load disturbance d: the
/// filter does not know it (it is what the AREKF's robust branch is for).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProcessModel {
    /// Nominal arm parameters the filter believes (docs/conventions.md, Table I by default).
    pub params: ArmParams,
    /// Control period Ts, s (docs/loop.md: 0.005 s).
    pub ts: f64,
    /// Discretization of the continuous dynamics over Ts.
    pub discretization: Discretization,
}

impl Default for ProcessModel {
    /// Table I parameters, Ts = 5 ms, explicit Euler.
    fn default() -> Self {
        Self { params: ArmParams::table_i(), ts: 0.005, discretization: Discretization::Euler }
    }
}

impl ProcessModel {
    /// The discretized state map f(x, u) alone (no Jacobian): bit-identical to
    /// `propagate(x, u).0`, for filters that never use F (the UKF's sigma points).
    pub fn step(&self, x: &State, u: &Vec2) -> State {
        self.step_over(x, u, self.ts)
    }

    /// [`ProcessModel::step`] over a period of `h` seconds instead of Ts (the same bits for
    /// h = Ts).
    #[inline]
    pub fn step_over(&self, x: &State, u: &Vec2, h: f64) -> State {
        if self.params.is_table_form() {
            self.step_over_in::<true>(x, u, h)
        } else {
            self.step_over_in::<false>(x, u, h)
        }
    }

    /// [`ProcessModel::step_over`] with the parameters' form decided by the caller: `TABLE`
    /// must be `self.params.is_table_form()`. For a caller that steps many states with one
    /// model (the UKF's sigma points) and tests the form once.
    #[inline(always)]
    pub(crate) fn step_over_in<const TABLE: bool>(&self, x: &State, u: &Vec2, h: f64) -> State {
        match self.discretization {
            Discretization::Euler => x + self.params.state_derivative_in::<TABLE>(x, u) * h,
            Discretization::Rk4 => self.params.rk4_step_in::<TABLE>(x, u, h),
            Discretization::SemiImplicit => {
                let mut xn = x + self.params.state_derivative_in::<TABLE>(x, u) * h;
                semi_implicit_positions(x, &mut xn, h);
                xn
            }
        }
    }

    /// Propagates state `x` (rad, rad/s) over one period Ts with control torque `u` (N·m)
    /// held, returning x⁺ = f(x, u) and the analytic Jacobian F = ∂f/∂x (dimensionless in
    /// the q–q and q̇–q̇ blocks, s in the q–q̇ block, 1/s in the q̇–q block).
    ///
    /// The Jacobian is the hand-derived [`ArmParams::state_jacobian`] A(x) = ∂a/∂x, pushed
    /// through the discretization: Euler `F = I + Ts·A(x)`; semi-implicit Euler as
    /// [`discretize`] says; RK4 by the chain rule through the
    /// stages, `Kᵢ = A(xᵢ) (I + cᵢ Ts Kᵢ₋₁)`, `F = I + Ts/6 (K₁ + 2K₂ + 2K₃ + K₄)`. No heap
    /// allocation. The RK4 state is computed exactly as [`ArmParams::rk4_step`] does, so it
    /// equals that function bit for bit.
    #[inline]
    pub fn propagate(&self, x: &State, u: &Vec2) -> (State, Mat4) {
        self.propagate_over(x, u, self.ts)
    }

    /// [`ProcessModel::propagate`] over a period of `h` seconds instead of Ts (the same bits
    /// for h = Ts): what a filter's `predict(u, dt)` runs.
    #[inline(always)]
    pub fn propagate_over(&self, x: &State, u: &Vec2, h: f64) -> (State, Mat4) {
        let p = &self.params;
        discretize(self.discretization, x, h, |x| p.derivative_and_jacobian(x, u))
    }
}

/// One step of length `h` of ẋ = a(x) and its Jacobian F = ∂x⁺/∂x, from `a_and_jacobian`,
/// which returns (a(x), A(x) = ∂a/∂x) for any state of dimension N: the arm's (N = 4) and the
/// augmented filters' (N = 6, 7) share it. Euler: x⁺ = x + h a(x), F = I + h A(x). RK4: the
/// classical four stages, F by the chain rule through them, `Kᵢ = A(xᵢ) (I + cᵢ h Kᵢ₋₁)`,
/// `F = I + h/6 (K₁ + 2K₂ + 2K₃ + K₄)`; the state is computed exactly as
/// [`ArmParams::rk4_step`](crate::arm::ArmParams::rk4_step) does. Semi-implicit Euler (the
/// state laid out as the arm's (q, q̇) first, entries 0–1 the positions whose derivative is
/// entries 2–3, any appended entries stepped by explicit Euler): q̇⁺ = q̇ + h q̈, q⁺ = q + h q̇⁺,
/// so F's velocity rows (and those of the appended entries) are explicit Euler's, I + h A, and
/// its position rows are Eq + h (I + h A)_velocity rows; in blocks for the arm
/// `F = [[I + h² ∂q̈/∂q, h (I + h ∂q̈/∂q̇)], [h ∂q̈/∂q, I + h ∂q̈/∂q̇]]`. It is computed as explicit
/// Euler's step followed by that change of the position entries and rows, so the two share one
/// evaluation of `a_and_jacobian` in the code (a third arm that called it again changed how the
/// RK4 and Euler paths of every filter were compiled: up to +6% instructions per period,
/// `scripts/callgrind-loop`). No heap.
#[inline(always)]
pub fn discretize<const N: usize>(
    how: Discretization,
    x: &SVector<f64, N>,
    h: f64,
    a_and_jacobian: impl Fn(&SVector<f64, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>),
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let eye = SMatrix::<f64, N, N>::identity();
    match how {
        Discretization::Euler => {
            let (xdot, a) = a_and_jacobian(x);
            (x + xdot * h, eye + a * h)
        }
        Discretization::SemiImplicit => {
            let (xdot, a) = a_and_jacobian(x);
            let (mut xn, mut f) = (x + xdot * h, eye + a * h);
            semi_implicit_rows(x, &mut xn, &mut f, h);
            (xn, f)
        }
        Discretization::Rk4 => {
            let (k1, j1) = a_and_jacobian(x);
            let x2 = x + k1 * (0.5 * h);
            let (k2, a2) = a_and_jacobian(&x2);
            let j2 = a2 * (eye + j1 * (0.5 * h));
            let x3 = x + k2 * (0.5 * h);
            let (k3, a3) = a_and_jacobian(&x3);
            let j3 = a3 * (eye + j2 * (0.5 * h));
            let x4 = x + k3 * h;
            let (k4, a4) = a_and_jacobian(&x4);
            let j4 = a4 * (eye + j3 * h);
            let xn = x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let f = eye + (j1 + (j2 + j3) * 2.0 + j4) * (h / 6.0);
            (xn, f)
        }
    }
}

/// The semi-implicit Euler positions from explicit Euler's step `xn` = x + h·ẋ (whose
/// velocity entries 2–3 are already q̇⁺ = q̇ + h·q̈): q⁺ = q + h·q̇⁺, in MuJoCo's operation order
/// (`mj_Euler`: qvel += h qacc, then `mj_integratePos`: qpos += h qvel).
#[inline(always)]
fn semi_implicit_positions<const N: usize>(x: &SVector<f64, N>, xn: &mut SVector<f64, N>, h: f64) {
    for i in 0..2 {
        xn[i] = x[i] + xn[2 + i] * h;
    }
}

/// Turns explicit Euler's step (`xn`, `f` = I + h A) into the semi-implicit one: the positions
/// by [`semi_implicit_positions`], and F's position rows h × its velocity rows plus the unit
/// entry. Kept out of line and cold: the default discretizations never run it.
#[cold]
#[inline(never)]
fn semi_implicit_rows<const N: usize>(
    x: &SVector<f64, N>,
    xn: &mut SVector<f64, N>,
    f: &mut SMatrix<f64, N, N>,
    h: f64,
) {
    semi_implicit_positions(x, xn, h);
    for i in 0..2 {
        let velocity_row = f.row(2 + i) * h;
        let mut row = f.row_mut(i);
        row.copy_from(&velocity_row);
        row[i] += 1.0;
    }
}

/// The discretized process model over N states with its Jacobian: what the EKF time update
/// of a [`KalmanCore`](super::KalmanCore)`<N, P>` propagates with. The analytic process model
/// implements it for the two-link arm's state (N = 4, [`ProcessModel::propagate_over`]) and the
/// augmented filters' (N = 6: d̂; N = 7: d̂ and m̂2,
/// [`augmented_propagate_over`](super::augmented_propagate_over)); MuJoCo's nominal model
/// (`arekf_bench::plant::MujocoProcess`) for an arm of n joints at N = 2n.
pub trait Propagate<const N: usize> {
    /// x⁺ = f(x, u) over `h` seconds with torque `u` (n entries, N·m) held, and F = ∂f/∂x at x.
    fn propagate_n(&self, x: &SVector<f64, N>, u: &[f64], h: f64) -> (SVector<f64, N>, SMatrix<f64, N, N>);

    /// The control period Ts the model is built for, s (Q is per Ts: a predict over dt uses
    /// Q·dt/Ts).
    fn ts(&self) -> f64;

    /// The number 2n of the arm's entries, the first of the state (the rest are appended
    /// states, such as the augmented filters' d̂ and m̂2); N unless the model says otherwise.
    #[inline(always)]
    fn arm_states(&self) -> usize {
        N
    }

    /// x⁺ = f(x, u) alone (no Jacobian), what the UKF steps each sigma point with; by default
    /// [`Propagate::propagate_n`]'s state.
    #[inline]
    fn step_n(&self, x: &SVector<f64, N>, u: &[f64], h: f64) -> SVector<f64, N> {
        self.propagate_n(x, u, h).0
    }

    /// The UKF's unscented time update through this model: the sigma points of (x, P = L Lᵀ,
    /// `factor`) stepped by [`Propagate::step_n`] (`unscented_predict`, written
    /// once, in `ukf.rs`); the analytic two-link model overrides it only to test its
    /// parameters' form once for the 2N + 1 steps.
    ///
    /// # Errors
    /// [`FilterError`](super::FilterError)`::NonFinite` on a non-finite torque.
    #[inline(always)]
    fn unscented(
        &self,
        cfg: &super::UkfConfig,
        x: &SVector<f64, N>,
        factor: &super::Factor<N>,
        q: &SMatrix<f64, N, N>,
        u: &[f64],
        h: f64,
    ) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), super::FilterError> {
        super::ukf::unscented_predict(cfg, x, factor, q, u, |chi| self.step_n(chi, u, h))
    }
}

/// The two-link torque of a torque slice (its first two entries; NaN where it is shorter, so
/// the step is non-finite rather than a panic).
#[inline(always)]
pub(crate) fn vec2_of(u: &[f64]) -> Vec2 {
    match u {
        [a, b, ..] => Vec2::new(*a, *b),
        _ => Vec2::repeat(f64::NAN),
    }
}

impl Propagate<4> for ProcessModel {
    #[inline(always)]
    fn propagate_n(&self, x: &State, u: &[f64], h: f64) -> (State, Mat4) {
        self.propagate_over(x, &vec2_of(u), h)
    }

    #[inline(always)]
    fn ts(&self) -> f64 {
        self.ts
    }

    #[inline(always)]
    fn arm_states(&self) -> usize {
        4
    }

    #[inline]
    fn step_n(&self, x: &State, u: &[f64], h: f64) -> State {
        self.step_over(x, &vec2_of(u), h)
    }

    #[inline(always)]
    fn unscented(
        &self,
        cfg: &super::UkfConfig,
        x: &State,
        factor: &super::Factor<4>,
        q: &Mat4,
        u: &[f64],
        h: f64,
    ) -> Result<(State, Mat4), super::FilterError> {
        let u2 = vec2_of(u);
        if self.params.is_table_form() {
            super::ukf::unscented_predict(cfg, x, factor, q, u, |chi| self.step_over_in::<true>(chi, &u2, h))
        } else {
            super::ukf::unscented_predict(cfg, x, factor, q, u, |chi| self.step_over_in::<false>(chi, &u2, h))
        }
    }
}
