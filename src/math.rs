//! Type aliases used throughout: what a state, a covariance and a joint vector are is
//! defined once, here. All are nalgebra static types, so the per-step path never allocates.

use nalgebra::{SMatrix, SVector};

/// Joint-space vector (q1, q2) or (τ1, τ2): rad, rad/s, rad/s² or N·m by context.
pub type Vec2 = SVector<f64, 2>;
/// 2×2 joint-space matrix (mass matrix D in kg·m², Coriolis matrix C in kg·m²/s).
pub type Mat2 = SMatrix<f64, 2, 2>;
/// Full state x = (q1, q2, q̇1, q̇2): rad, rad, rad/s, rad/s.
pub type State = SVector<f64, 4>;
/// 4×4 state covariance or state Jacobian.
pub type Mat4 = SMatrix<f64, 4, 4>;

/// The position half (q1, q2) of a state.
#[inline]
pub fn positions(x: &State) -> Vec2 {
    Vec2::new(x[0], x[1])
}

/// The velocity half (q̇1, q̇2) of a state.
#[inline]
pub fn velocities(x: &State) -> Vec2 {
    Vec2::new(x[2], x[3])
}
