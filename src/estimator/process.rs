//! The shared process model of every filter (docs/estimators.md): the nominal analytic arm dynamics of
//! docs/conventions.md (the paper's eqs. 1 and 4, with the disturbance d unknown and therefore absent)
//! discretized over one control period Ts, together with its Jacobian F = ∂f/∂x used in the
//! covariance prediction P⁻ = F P Fᵀ + Q (the paper's eq. 9).

use crate::arm::ArmParams;
use crate::math::{Mat4, State, Vec2};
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
        match self.discretization {
            Discretization::Euler => x + self.params.state_derivative(x, u) * h,
            Discretization::Rk4 => self.params.rk4_step(x, u, h),
        }
    }

    /// Propagates state `x` (rad, rad/s) over one period Ts with control torque `u` (N·m)
    /// held, returning x⁺ = f(x, u) and the analytic Jacobian F = ∂f/∂x (dimensionless in
    /// the q–q and q̇–q̇ blocks, s in the q–q̇ block, 1/s in the q̇–q block).
    ///
    /// The Jacobian is the hand-derived [`ArmParams::state_jacobian`] A(x) = ∂a/∂x, pushed
    /// through the discretization: Euler `F = I + Ts·A(x)`; RK4 by the chain rule through the
    /// stages, `Kᵢ = A(xᵢ) (I + cᵢ Ts Kᵢ₋₁)`, `F = I + Ts/6 (K₁ + 2K₂ + 2K₃ + K₄)`. No heap
    /// allocation. The RK4 state is computed exactly as [`ArmParams::rk4_step`] does, so it
    /// equals that function bit for bit.
    #[inline]
    pub fn propagate(&self, x: &State, u: &Vec2) -> (State, Mat4) {
        self.propagate_over(x, u, self.ts)
    }

    /// [`ProcessModel::propagate`] over a period of `h` seconds instead of Ts (the same bits
    /// for h = Ts): what a filter's `predict(u, dt)` runs.
    #[inline]
    pub fn propagate_over(&self, x: &State, u: &Vec2, h: f64) -> (State, Mat4) {
        let p = &self.params;
        match self.discretization {
            Discretization::Euler => {
                let (xdot, a) = p.derivative_and_jacobian(x, u);
                (x + xdot * h, Mat4::identity() + a * h)
            }
            Discretization::Rk4 => {
                let eye = Mat4::identity();
                let (k1, j1) = p.derivative_and_jacobian(x, u);
                let x2 = x + k1 * (0.5 * h);
                let (k2, a2) = p.derivative_and_jacobian(&x2, u);
                let j2 = a2 * (eye + j1 * (0.5 * h));
                let x3 = x + k2 * (0.5 * h);
                let (k3, a3) = p.derivative_and_jacobian(&x3, u);
                let j3 = a3 * (eye + j2 * (0.5 * h));
                let x4 = x + k3 * h;
                let (k4, a4) = p.derivative_and_jacobian(&x4, u);
                let j4 = a4 * (eye + j3 * h);
                let xn = x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
                let f = eye + (j1 + (j2 + j3) * 2.0 + j4) * (h / 6.0);
                (xn, f)
            }
        }
    }
}
