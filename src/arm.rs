//! The analytic model of the planar elbow arm (Spong), docs/conventions.md, the paper's eqs. (1) and (4):
//!
//! ```text
//! D(q) q̈ + C(q, q̇) q̇ + G(q) = u + d
//! ```
//!
//! Used by the estimators' process model, the controller and the `analytic` plant. With the
//! shipped MJCF model, MuJoCo's mass matrix equals [`ArmParams::mass_matrix`] and its
//! `qfrc_bias` equals [`ArmParams::bias_force`] to round-off; `arekf-bench check` and the
//! test suite hold the two to that.

use crate::math::{Mat2, Mat4, State, Vec2, positions, velocities};
use serde::{Deserialize, Serialize};

/// Standard gravity used by the paper and the MJCF model, m/s².
pub const GRAVITY: f64 = 9.81;

/// Physical parameters of the two-link arm. Defaults are the seed paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    /// Mass of link 1, kg.
    pub m1: f64,
    /// Mass of link 2, kg.
    pub m2: f64,
    /// Moment of inertia of link 1 about its COM, perpendicular to the plane, kg·m².
    pub i1: f64,
    /// Moment of inertia of link 2 about its COM, perpendicular to the plane, kg·m².
    pub i2: f64,
    /// Length of link 1 (joint 1 to joint 2), m.
    pub l1: f64,
    /// Length of link 2, m (only used for drawing; the dynamics do not depend on it).
    pub l2: f64,
    /// Distance from joint 1 to link 1's COM, m.
    pub lc1: f64,
    /// Distance from joint 2 to link 2's COM, m.
    pub lc2: f64,
    /// Gravitational acceleration, m/s².
    pub g: f64,
    /// Viscous joint damping per joint, N·m·s/rad (0 in Table I): adds `damping ⊙ q̇` to the bias.
    pub damping: [f64; 2],
    /// Rotor armature per joint, kg·m² (0 in Table I): adds `diag(armature)` to D(q).
    pub armature: [f64; 2],
}

impl Default for ArmParams {
    fn default() -> Self {
        Self::table_i()
    }
}

impl ArmParams {
    /// The seed paper's Table I: m = 1 kg, I = 0.25 kg·m², l = 0.5 m, lc = 0.25 m for both links.
    pub const fn table_i() -> Self {
        Self {
            m1: 1.0,
            m2: 1.0,
            i1: 0.25,
            i2: 0.25,
            l1: 0.5,
            l2: 0.5,
            lc1: 0.25,
            lc2: 0.25,
            g: GRAVITY,
            damping: [0.0; 2],
            armature: [0.0; 2],
        }
    }

    /// Mass (inertia) matrix D(q), kg·m² (eq. 1):
    ///
    /// ```text
    /// d11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2
    /// d12 = d21 = m2 (lc2² + l1 lc2 cos q2) + I2
    /// d22 = m2 lc2² + I2
    /// ```
    #[inline]
    pub fn mass_matrix(&self, q: &Vec2) -> Mat2 {
        self.mass_matrix_at(&Trig::new(q))
    }

    /// [`ArmParams::mass_matrix`] from precomputed sines and cosines.
    #[inline]
    pub fn mass_matrix_at(&self, t: &Trig) -> Mat2 {
        let c2 = t.c2;
        let d11 = self.m1 * self.lc1 * self.lc1
            + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c2)
            + self.i1
            + self.i2
            + self.armature[0];
        let d12 = self.m2 * (self.lc2 * self.lc2 + self.l1 * self.lc2 * c2) + self.i2;
        let d22 = self.m2 * self.lc2 * self.lc2 + self.i2 + self.armature[1];
        Mat2::new(d11, d12, d12, d22)
    }

    /// `h = −m2 l1 lc2 sin q2`, the Coriolis coefficient, kg·m².
    #[inline]
    fn coriolis_coefficient(&self, t: &Trig) -> f64 {
        -self.m2 * self.l1 * self.lc2 * t.s2
    }

    /// Coriolis/centripetal matrix C(q, q̇), kg·m²/s, in the Christoffel form that makes
    /// Ḋ − 2C skew-symmetric: `[[h q̇2, h (q̇1 + q̇2)], [−h q̇1, 0]]`, `h = −m2 l1 lc2 sin q2`.
    #[inline]
    pub fn coriolis_matrix(&self, q: &Vec2, dq: &Vec2) -> Mat2 {
        self.coriolis_matrix_at(&Trig::new(q), dq)
    }

    /// [`ArmParams::coriolis_matrix`] from precomputed sines and cosines.
    #[inline]
    pub fn coriolis_matrix_at(&self, t: &Trig, dq: &Vec2) -> Mat2 {
        let h = self.coriolis_coefficient(t);
        Mat2::new(h * dq[1], h * (dq[0] + dq[1]), -h * dq[0], 0.0)
    }

    /// Gravity torque G(q), N·m:
    /// `[(m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2), m2 lc2 g cos(q1 + q2)]`.
    #[inline]
    pub fn gravity_torque(&self, q: &Vec2) -> Vec2 {
        self.gravity_torque_at(&Trig::new(q))
    }

    /// [`ArmParams::gravity_torque`] from precomputed sines and cosines.
    #[inline]
    pub fn gravity_torque_at(&self, t: &Trig) -> Vec2 {
        let g2 = self.m2 * self.lc2 * self.g * t.c12;
        Vec2::new((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.c1 + g2, g2)
    }

    /// Bias force C(q, q̇) q̇ + G(q), N·m: what MuJoCo calls `qfrc_bias`.
    #[inline]
    pub fn bias_force(&self, q: &Vec2, dq: &Vec2) -> Vec2 {
        let t = Trig::new(q);
        self.coriolis_matrix_at(&t, dq) * dq + self.gravity_torque_at(&t)
    }

    /// Passive joint torque −damping ⊙ q̇, N·m (MuJoCo's `qfrc_passive` for viscous damping).
    #[inline]
    pub fn passive_torque(&self, dq: &Vec2) -> Vec2 {
        Vec2::new(-self.damping[0] * dq[0], -self.damping[1] * dq[1])
    }

    /// Time derivative of the mass matrix along the motion, Ḋ(q, q̇), kg·m²/s.
    #[inline]
    pub fn mass_matrix_rate(&self, q: &Vec2, dq: &Vec2) -> Mat2 {
        let h = self.coriolis_coefficient(&Trig::new(q));
        Mat2::new(2.0 * h * dq[1], h * dq[1], h * dq[1], 0.0)
    }

    /// Forward dynamics q̈ = D(q)⁻¹ (τ − C(q, q̇) q̇ − G(q) − damping ⊙ q̇), rad/s², where τ is the
    /// total applied joint torque u + d, N·m. D is 2×2 and uniformly positive definite
    /// (Property 1), so the closed-form solve is exact and cheap.
    #[inline]
    pub fn forward_dynamics(&self, q: &Vec2, dq: &Vec2, tau: &Vec2) -> Vec2 {
        self.forward_dynamics_at(&Trig::new(q), dq, tau)
    }

    /// [`ArmParams::forward_dynamics`] from precomputed sines and cosines.
    #[inline]
    pub fn forward_dynamics_at(&self, t: &Trig, dq: &Vec2, tau: &Vec2) -> Vec2 {
        let d = self.mass_matrix_at(t);
        let bias = self.coriolis_matrix_at(t, dq) * dq + self.gravity_torque_at(t);
        let rhs = tau - bias + self.passive_torque(dq);
        solve2(&d, &rhs)
    }

    /// State derivative ẋ = (q̇, q̈) under total joint torque τ = u + d.
    #[inline]
    pub fn state_derivative(&self, x: &State, tau: &Vec2) -> State {
        let (q, dq) = (positions(x), velocities(x));
        let ddq = self.forward_dynamics_at(&Trig::new(&q), &dq, tau);
        State::new(dq[0], dq[1], ddq[0], ddq[1])
    }

    /// Jacobian A(x) = ∂ẋ/∂x of [`ArmParams::state_derivative`] at constant τ; see
    /// [`ArmParams::derivative_and_jacobian`].
    pub fn state_jacobian(&self, x: &State, tau: &Vec2) -> Mat4 {
        self.derivative_and_jacobian(x, tau).1
    }

    /// ẋ (bit-identical to [`ArmParams::state_derivative`]) and its Jacobian A(x) = ∂ẋ/∂x at
    /// constant τ, sharing one evaluation of the sines, cosines, D and q̈. Derived by hand:
    /// `∂q̈/∂q = D⁻¹ (∂b/∂q − ∂D/∂q q̈)`, `∂q̈/∂q̇ = D⁻¹ ∂b/∂q̇`, with `b = τ − C q̇ − G − B q̇`.
    /// Checked against central finite differences in the tests.
    pub fn derivative_and_jacobian(&self, x: &State, tau: &Vec2) -> (State, Mat4) {
        let (q, dq) = (positions(x), velocities(x));
        let t = Trig::new(&q);
        let d = self.mass_matrix_at(&t);
        let ddq = self.forward_dynamics_at(&t, &dq, tau);
        let h = -self.m2 * self.l1 * self.lc2 * t.s2;
        let dh = -self.m2 * self.l1 * self.lc2 * t.c2; // ∂h/∂q2
        let (w1, w2) = (dq[0], dq[1]);
        // ∂b/∂q1 = −∂G/∂q1
        let gs = self.m2 * self.lc2 * self.g * t.s12;
        let db_dq1 = Vec2::new((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.s1 + gs, gs);
        // ∂b/∂q2 = −∂(C q̇)/∂q2 − ∂G/∂q2 − ∂D/∂q2 q̈
        let dd_dq2 = Mat2::new(2.0 * h, h, h, 0.0);
        let db_dq2 = Vec2::new(-dh * (2.0 * w1 * w2 + w2 * w2) + gs, dh * w1 * w1 + gs) - dd_dq2 * ddq;
        // ∂b/∂q̇ = −∂(C q̇)/∂q̇ − B
        let db_dw1 = Vec2::new(-2.0 * h * w2 - self.damping[0], 2.0 * h * w1);
        let db_dw2 = Vec2::new(-2.0 * h * (w1 + w2), -self.damping[1]);
        let c1 = solve2(&d, &db_dq1);
        let c2v = solve2(&d, &db_dq2);
        let c3 = solve2(&d, &db_dw1);
        let c4 = solve2(&d, &db_dw2);
        #[rustfmt::skip]
        let a = Mat4::new(
            0.0,    0.0,    1.0,   0.0,
            0.0,    0.0,    0.0,   1.0,
            c1[0], c2v[0], c3[0], c4[0],
            c1[1], c2v[1], c3[1], c4[1],
        );
        (State::new(dq[0], dq[1], ddq[0], ddq[1]), a)
    }

    /// Total mechanical energy ½ q̇ᵀ D q̇ + m1 g lc1 sin q1 + m2 g (l1 sin q1 + lc2 sin(q1 + q2)), J.
    /// Zero potential at the horizontal; conserved by the torque-free, undamped arm.
    pub fn energy(&self, x: &State) -> f64 {
        let (q, dq) = (positions(x), velocities(x));
        let kinetic = 0.5 * dq.dot(&(self.mass_matrix(&q) * dq));
        let potential = self.m1 * self.g * self.lc1 * q[0].sin()
            + self.m2 * self.g * (self.l1 * q[0].sin() + self.lc2 * (q[0] + q[1]).sin());
        kinetic + potential
    }

    /// One classical RK4 step of the continuous dynamics over `dt` seconds, τ held constant.
    #[inline]
    pub fn rk4_step(&self, x: &State, tau: &Vec2, dt: f64) -> State {
        let k1 = self.state_derivative(x, tau);
        let k2 = self.state_derivative(&(x + k1 * (0.5 * dt)), tau);
        let k3 = self.state_derivative(&(x + k2 * (0.5 * dt)), tau);
        let k4 = self.state_derivative(&(x + k3 * dt), tau);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
    }
}

/// sin and cos of q1, q2 and q1 + q2, computed once per configuration and shared by D, C, G
/// and the Jacobian (the trigonometry is most of the analytic model's cost).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trig {
    /// sin q1.
    pub s1: f64,
    /// cos q1.
    pub c1: f64,
    /// sin q2.
    pub s2: f64,
    /// cos q2.
    pub c2: f64,
    /// sin(q1 + q2).
    pub s12: f64,
    /// cos(q1 + q2).
    pub c12: f64,
}

impl Trig {
    /// The sines and cosines at configuration `q`, rad.
    #[inline]
    pub fn new(q: &Vec2) -> Self {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Self { s1, c1, s2, c2, s12, c12 }
    }
}

/// Solves the 2×2 system `a z = b` in closed form (Cramer's rule). The caller guarantees
/// `a` is non-singular (here: a mass matrix, positive definite by Property 1).
#[inline]
pub fn solve2(a: &Mat2, b: &Vec2) -> Vec2 {
    let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
    Vec2::new((a[(1, 1)] * b[0] - a[(0, 1)] * b[1]) / det, (a[(0, 0)] * b[1] - a[(1, 0)] * b[0]) / det)
}
