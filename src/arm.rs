//! The analytic model of the planar elbow arm (Spong), docs/conventions.md, the paper's eqs. (1) and (4):
//!
//! ```text
//! D(q) q̈ + C(q, q̇) q̇ + G(q) = u + d
//! ```
//!
//! Written in the model file's own joint readings q (MuJoCo's `qpos`): with joint offsets o and
//! signs s, the link angles are θ_i = s_i (q_i − o_i), link 1's line at θ1 = 0 is the reference
//! direction, and each centre of mass has a component along its link line (`lc`) and across it
//! (`lc_perp`, positive towards positive rotation). Gravity g acts in the plane at
//! `gravity_angle` from that reference direction. Table I is the special case with zero
//! offsets, signs +1, centres of mass on the link lines and gravity at −π/2 (the vertical
//! plane); for it every function runs the Table I expressions in their original operation
//! order ([`ArmParams::is_table_form`]), so its results stay bit-identical.
//!
//! Used by the estimators' process model, the controller and the `analytic` plant. With the
//! shipped MJCF model, MuJoCo's mass matrix equals [`ArmParams::mass_matrix`] and its
//! `qfrc_bias` equals [`ArmParams::bias_force`] to round-off; `arekf-bench check` and the
//! test suite hold the two to that.

use crate::math::{Mat2, Mat4, State, Vec2, positions, velocities};
use serde::{Deserialize, Serialize};

/// Standard gravity used by the paper and the MJCF model, m/s².
pub(crate) const GRAVITY: f64 = 9.81;

/// Table I's gravity direction, rad from link 1's line at q1 = 0: straight down in the
/// vertical plane, −π/2.
pub(crate) const TABLE_I_GRAVITY_ANGLE: f64 = -std::f64::consts::FRAC_PI_2;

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
    /// Link 1's centre of mass across its link line, m (0 in Table I), positive in the direction
    /// of positive rotation.
    pub lc1_perp: f64,
    /// Link 2's centre of mass across its link line, m (0 in Table I).
    pub lc2_perp: f64,
    /// Direction of the in-plane gravity, rad from link 1's line at θ1 = 0, positive in the
    /// direction of positive rotation (Table I: −π/2).
    pub gravity_angle: f64,
    /// Each joint's reading at its zero link angle, rad (MuJoCo's `qpos0`, a joint's `ref`;
    /// 0 in Table I): θ_i = sign_i (q_i − offset_i).
    pub offset: [f64; 2],
    /// Each joint's sense against the plane's positive rotation, +1 or −1 (+1 in Table I).
    pub sign: [f64; 2],
}

/// Evaluates `$body` with `$form` a `const bool`: true when `$arm` has Table I's form
/// ([`ArmParams::is_table_form`]). The public functions test the form once per call this way
/// and pass it down to the private helpers as their `TABLE` parameter, so a call runs one
/// form's expressions only (and, in Table I's, only the sines and cosines those use), each
/// formula still written once.
macro_rules! in_form {
    ($arm:ident, $form:ident => $body:expr) => {
        if $arm.is_table_form() {
            const $form: bool = true;
            $body
        } else {
            const $form: bool = false;
            $body
        }
    };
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
            lc1_perp: 0.0,
            lc2_perp: 0.0,
            gravity_angle: TABLE_I_GRAVITY_ANGLE,
            offset: [0.0; 2],
            sign: [1.0; 2],
        }
    }

    /// True when the parameters have Table I's form: zero offsets, signs +1, centres of mass on
    /// the link lines and gravity at exactly −π/2. Every function then evaluates Table I's
    /// expressions in their original operation order (bit-identical to the model before the
    /// general form existed); otherwise the general expressions, which reduce to the same
    /// values up to round-off.
    #[inline]
    #[allow(clippy::float_cmp)] // the exact special case is what keeps Table I bit-identical
    pub fn is_table_form(&self) -> bool {
        self.lc1_perp == 0.0
            && self.lc2_perp == 0.0
            && self.gravity_angle == TABLE_I_GRAVITY_ANGLE
            && self.offset == [0.0; 2]
            && self.sign == [1.0; 2]
    }

    /// The sines and cosines the `_at` functions need at configuration `q`, rad: of q in Table
    /// I's form (`Trig::new`); otherwise of ψ1 = θ1 − gravity_angle − π/2 (link 1's angle
    /// from the in-plane horizontal), θ2 and ψ1 + θ2.
    #[inline]
    pub fn trig(&self, q: &Vec2) -> Trig {
        in_form!(self, T => self.trig_in::<T>(q))
    }

    /// [`ArmParams::trig`] in the form `TABLE` (the value of [`ArmParams::is_table_form`]).
    #[inline(always)]
    fn trig_in<const TABLE: bool>(&self, q: &Vec2) -> Trig {
        if TABLE {
            return Trig::new(q);
        }
        let theta = self.link_angles(q);
        let psi1 = theta[0] - self.gravity_angle - std::f64::consts::FRAC_PI_2;
        let (s1, c1) = psi1.sin_cos();
        let (s2, c2) = theta[1].sin_cos();
        let (s12, c12) = (psi1 + theta[1]).sin_cos();
        Trig { s1, c1, s2, c2, s12, c12 }
    }

    /// The link angles θ_i = sign_i (q_i − offset_i), rad.
    #[inline]
    pub fn link_angles(&self, q: &Vec2) -> Vec2 {
        Vec2::new(self.sign[0] * (q[0] - self.offset[0]), self.sign[1] * (q[1] - self.offset[1]))
    }

    /// s1 · s2: the sign of the coupling terms of D and C in the joint readings.
    #[inline]
    fn sign12(&self) -> f64 {
        self.sign[0] * self.sign[1]
    }

    /// Mass (inertia) matrix D(q), kg·m² (eq. 1):
    ///
    /// ```text
    /// d11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2
    /// d12 = d21 = m2 (lc2² + l1 lc2 cos q2) + I2
    /// d22 = m2 lc2² + I2
    /// ```
    ///
    /// In general (θ2 the relative link angle, r_i² = lc_i² + lc_i_perp²,
    /// k = lc2 cos θ2 − lc2_perp sin θ2), in the link angles, then d12 times s1 s2:
    ///
    /// ```text
    /// d11 = m1 r1² + m2 (l1² + r2² + 2 l1 k) + I1 + I2
    /// d12 = m2 (r2² + l1 k) + I2
    /// d22 = m2 r2² + I2
    /// ```
    #[inline]
    pub fn mass_matrix(&self, q: &Vec2) -> Mat2 {
        in_form!(self, T => self.mass_matrix_in::<T>(&self.trig_in::<T>(q)))
    }

    /// [`ArmParams::mass_matrix`] from precomputed sines and cosines ([`ArmParams::trig`]).
    #[inline]
    pub fn mass_matrix_at(&self, t: &Trig) -> Mat2 {
        in_form!(self, T => self.mass_matrix_in::<T>(t))
    }

    #[inline(always)]
    fn mass_matrix_in<const TABLE: bool>(&self, t: &Trig) -> Mat2 {
        if TABLE {
            let c2 = t.c2;
            let d11 = self.m1 * self.lc1 * self.lc1
                + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c2)
                + self.i1
                + self.i2
                + self.armature[0];
            let d12 = self.m2 * (self.lc2 * self.lc2 + self.l1 * self.lc2 * c2) + self.i2;
            let d22 = self.m2 * self.lc2 * self.lc2 + self.i2 + self.armature[1];
            return Mat2::new(d11, d12, d12, d22);
        }
        let r1 = self.lc1 * self.lc1 + self.lc1_perp * self.lc1_perp;
        let r2 = self.lc2 * self.lc2 + self.lc2_perp * self.lc2_perp;
        let k = self.lc2 * t.c2 - self.lc2_perp * t.s2;
        let d11 = self.m1 * r1
            + self.m2 * (self.l1 * self.l1 + r2 + 2.0 * self.l1 * k)
            + self.i1
            + self.i2
            + self.armature[0];
        let d12 = (self.m2 * (r2 + self.l1 * k) + self.i2) * self.sign12();
        let d22 = self.m2 * r2 + self.i2 + self.armature[1];
        Mat2::new(d11, d12, d12, d22)
    }

    /// `h = −m2 l1 lc2 sin q2` (in general `−m2 l1 (lc2 sin θ2 + lc2_perp cos θ2)` = ∂d12/∂θ2),
    /// the Coriolis coefficient, kg·m².
    #[inline(always)]
    fn coriolis_coefficient_in<const TABLE: bool>(&self, t: &Trig) -> f64 {
        if TABLE {
            -self.m2 * self.l1 * self.lc2 * t.s2
        } else {
            -self.m2 * self.l1 * (self.lc2 * t.s2 + self.lc2_perp * t.c2)
        }
    }

    /// ∂h/∂θ2 = −m2 l1 (lc2 cos θ2 − lc2_perp sin θ2), kg·m².
    #[inline(always)]
    fn coriolis_coefficient_rate_in<const TABLE: bool>(&self, t: &Trig) -> f64 {
        if TABLE {
            -self.m2 * self.l1 * self.lc2 * t.c2
        } else {
            -self.m2 * self.l1 * (self.lc2 * t.c2 - self.lc2_perp * t.s2)
        }
    }

    /// ∂(C(q, q̇) q̇)/∂q̇, kg·m²/s: with ω = S q̇, `S h [[2ω2, 2(ω1 + ω2)], [−2ω1, 0]] S`.
    #[inline]
    pub fn coriolis_velocity_jacobian_at(&self, t: &Trig, dq: &Vec2) -> Mat2 {
        in_form!(self, T => self.coriolis_velocity_jacobian_in::<T>(t, dq))
    }

    #[inline(always)]
    fn coriolis_velocity_jacobian_in<const TABLE: bool>(&self, t: &Trig, dq: &Vec2) -> Mat2 {
        let h = self.coriolis_coefficient_in::<TABLE>(t);
        let w = Vec2::new(self.sign[0] * dq[0], self.sign[1] * dq[1]);
        let s12 = self.sign12();
        Mat2::new(2.0 * h * w[1], 2.0 * h * (w[0] + w[1]) * s12, -2.0 * h * w[0] * s12, 0.0)
    }

    /// Coriolis/centripetal matrix C(q, q̇), kg·m²/s, in the Christoffel form that makes
    /// Ḋ − 2C skew-symmetric: `[[h q̇2, h (q̇1 + q̇2)], [−h q̇1, 0]]`, `h = −m2 l1 lc2 sin q2`.
    #[inline]
    pub fn coriolis_matrix(&self, q: &Vec2, dq: &Vec2) -> Mat2 {
        in_form!(self, T => self.coriolis_matrix_in::<T>(&self.trig_in::<T>(q), dq))
    }

    /// [`ArmParams::coriolis_matrix`] from precomputed sines and cosines ([`ArmParams::trig`]).
    /// In general the same matrix in the link rates ω = S q̇, its off-diagonal entries times
    /// s1 s2.
    #[inline]
    pub fn coriolis_matrix_at(&self, t: &Trig, dq: &Vec2) -> Mat2 {
        in_form!(self, T => self.coriolis_matrix_in::<T>(t, dq))
    }

    #[inline(always)]
    fn coriolis_matrix_in<const TABLE: bool>(&self, t: &Trig, dq: &Vec2) -> Mat2 {
        let h = self.coriolis_coefficient_in::<TABLE>(t);
        if TABLE {
            return Mat2::new(h * dq[1], h * (dq[0] + dq[1]), -h * dq[0], 0.0);
        }
        let w = Vec2::new(self.sign[0] * dq[0], self.sign[1] * dq[1]);
        let s12 = self.sign12();
        Mat2::new(h * w[1], h * (w[0] + w[1]) * s12, -h * w[0] * s12, 0.0)
    }

    /// Gravity torque G(q), N·m:
    /// `[(m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2), m2 lc2 g cos(q1 + q2)]`.
    ///
    /// In general, with ψ1 link 1's angle from the in-plane horizontal ([`ArmParams::trig`]),
    /// `G_θ2 = m2 g (lc2 cos ψ12 − lc2_perp sin ψ12)`,
    /// `G_θ1 = (m1 lc1 + m2 l1) g cos ψ1 − m1 lc1_perp g sin ψ1 + G_θ2`, and G = S G_θ.
    #[inline]
    pub fn gravity_torque(&self, q: &Vec2) -> Vec2 {
        in_form!(self, T => self.gravity_torque_in::<T>(&self.trig_in::<T>(q)))
    }

    /// [`ArmParams::gravity_torque`] from precomputed sines and cosines ([`ArmParams::trig`]).
    #[inline]
    pub fn gravity_torque_at(&self, t: &Trig) -> Vec2 {
        in_form!(self, T => self.gravity_torque_in::<T>(t))
    }

    #[inline(always)]
    fn gravity_torque_in<const TABLE: bool>(&self, t: &Trig) -> Vec2 {
        if TABLE {
            let g2 = self.m2 * self.lc2 * self.g * t.c12;
            return Vec2::new((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.c1 + g2, g2);
        }
        let g2 = self.m2 * self.g * (self.lc2 * t.c12 - self.lc2_perp * t.s12);
        let g1 = (self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.c1
            - self.m1 * self.lc1_perp * self.g * t.s1
            + g2;
        Vec2::new(self.sign[0] * g1, self.sign[1] * g2)
    }

    /// −∂G/∂q1 and −∂G/∂q2 (N·m/rad), the gravity part of the Jacobian.
    #[inline(always)]
    fn gravity_gradient_in<const TABLE: bool>(&self, t: &Trig) -> (Vec2, Vec2) {
        if TABLE {
            let gs = self.m2 * self.lc2 * self.g * t.s12;
            let db1 = Vec2::new((self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.s1 + gs, gs);
            return (db1, Vec2::new(gs, gs));
        }
        // −∂G_θ/∂θ (both columns), then −∂G/∂q_j = S (−∂G_θ/∂θ_j) s_j.
        let gs = self.m2 * self.g * (self.lc2 * t.s12 + self.lc2_perp * t.c12);
        let g1 = (self.m1 * self.lc1 + self.m2 * self.l1) * self.g * t.s1
            + self.m1 * self.lc1_perp * self.g * t.c1
            + gs;
        let (s1, s2) = (self.sign[0], self.sign[1]);
        (Vec2::new(s1 * g1 * s1, s2 * gs * s1), Vec2::new(s1 * gs * s2, s2 * gs * s2))
    }

    /// Bias force C(q, q̇) q̇ + G(q), N·m: what MuJoCo calls `qfrc_bias`.
    #[inline]
    pub fn bias_force(&self, q: &Vec2, dq: &Vec2) -> Vec2 {
        in_form!(self, T => {
            let t = self.trig_in::<T>(q);
            self.coriolis_matrix_in::<T>(&t, dq) * dq + self.gravity_torque_in::<T>(&t)
        })
    }

    /// Passive joint torque −damping ⊙ q̇, N·m (MuJoCo's `qfrc_passive` for viscous damping).
    #[inline]
    pub fn passive_torque(&self, dq: &Vec2) -> Vec2 {
        Vec2::new(-self.damping[0] * dq[0], -self.damping[1] * dq[1])
    }

    /// Time derivative of the mass matrix along the motion, Ḋ(q, q̇), kg·m²/s.
    #[inline]
    pub fn mass_matrix_rate(&self, q: &Vec2, dq: &Vec2) -> Mat2 {
        in_form!(self, T => {
            let h = self.coriolis_coefficient_in::<T>(&self.trig_in::<T>(q));
            if T {
                Mat2::new(2.0 * h * dq[1], h * dq[1], h * dq[1], 0.0)
            } else {
                // Ḋ = S Ḋ_θ S, Ḋ_θ = [[2h ω2, h ω2], [h ω2, 0]], ω2 = s2 q̇2.
                let w2 = self.sign[1] * dq[1];
                Mat2::new(2.0 * h * w2, h * w2 * self.sign12(), h * w2 * self.sign12(), 0.0)
            }
        })
    }

    /// ∂D/∂q2, kg·m²/rad (D depends on q2 only).
    #[inline(always)]
    fn mass_matrix_slope_in<const TABLE: bool>(&self, t: &Trig) -> Mat2 {
        let h = self.coriolis_coefficient_in::<TABLE>(t);
        if TABLE {
            return Mat2::new(2.0 * h, h, h, 0.0);
        }
        let s2 = self.sign[1];
        Mat2::new(2.0 * h * s2, h * s2 * self.sign12(), h * s2 * self.sign12(), 0.0)
    }

    /// Forward dynamics q̈ = D(q)⁻¹ (τ − C(q, q̇) q̇ − G(q) − damping ⊙ q̇), rad/s², where τ is the
    /// total applied joint torque u + d, N·m. D is 2×2 and uniformly positive definite
    /// (Property 1), so the closed-form solve is exact and cheap.
    #[inline]
    pub fn forward_dynamics(&self, q: &Vec2, dq: &Vec2, tau: &Vec2) -> Vec2 {
        in_form!(self, T => self.forward_dynamics_in::<T>(&self.trig_in::<T>(q), dq, tau))
    }

    /// [`ArmParams::forward_dynamics`] from precomputed sines and cosines.
    #[inline]
    pub fn forward_dynamics_at(&self, t: &Trig, dq: &Vec2, tau: &Vec2) -> Vec2 {
        in_form!(self, T => self.forward_dynamics_in::<T>(t, dq, tau))
    }

    #[inline(always)]
    fn forward_dynamics_in<const TABLE: bool>(&self, t: &Trig, dq: &Vec2, tau: &Vec2) -> Vec2 {
        let d = self.mass_matrix_in::<TABLE>(t);
        let bias = self.coriolis_matrix_in::<TABLE>(t, dq) * dq + self.gravity_torque_in::<TABLE>(t);
        let rhs = tau - bias + self.passive_torque(dq);
        solve2(&d, &rhs)
    }

    /// State derivative ẋ = (q̇, q̈) under total joint torque τ = u + d.
    #[inline]
    pub fn state_derivative(&self, x: &State, tau: &Vec2) -> State {
        in_form!(self, T => self.state_derivative_in::<T>(x, tau))
    }

    /// [`ArmParams::state_derivative`] in the form `TABLE`, which must be the value of
    /// [`ArmParams::is_table_form`]: for a caller that evaluates ẋ many times with the same
    /// parameters (the UKF's sigma points) and tests the form once.
    #[inline(always)]
    pub(crate) fn state_derivative_in<const TABLE: bool>(&self, x: &State, tau: &Vec2) -> State {
        debug_assert_eq!(TABLE, self.is_table_form());
        let (q, dq) = (positions(x), velocities(x));
        let ddq = self.forward_dynamics_in::<TABLE>(&self.trig_in::<TABLE>(&q), &dq, tau);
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
        in_form!(self, T => self.derivative_and_jacobian_in::<T>(x, tau))
    }

    #[inline(always)]
    fn derivative_and_jacobian_in<const TABLE: bool>(&self, x: &State, tau: &Vec2) -> (State, Mat4) {
        let (q, dq) = (positions(x), velocities(x));
        let t = self.trig_in::<TABLE>(&q);
        let d = self.mass_matrix_in::<TABLE>(&t);
        let ddq = self.forward_dynamics_in::<TABLE>(&t, &dq, tau);
        let (db_dq1, db_dq2, db_dw1, db_dw2) = if TABLE {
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
            (db_dq1, db_dq2, db_dw1, db_dw2)
        } else {
            // C q̇ = S h(θ2) (2ω1ω2 + ω2², −ω1²), ω = S q̇, so ∂(C q̇)/∂q2 = s2 S h'(θ2) (…).
            let dh = self.coriolis_coefficient_rate_in::<TABLE>(&t);
            let (s1, s2) = (self.sign[0], self.sign[1]);
            let (w1, w2) = (s1 * dq[0], s2 * dq[1]);
            let dc_dq2 = Vec2::new(s1 * dh * (2.0 * w1 * w2 + w2 * w2) * s2, -s2 * dh * w1 * w1 * s2);
            let (dg1, dg2) = self.gravity_gradient_in::<TABLE>(&t);
            let db_dq2 = -dc_dq2 + dg2 - self.mass_matrix_slope_in::<TABLE>(&t) * ddq;
            // ∂b/∂q̇ = −∂(C q̇)/∂q̇ − B
            let dcdw = self.coriolis_velocity_jacobian_in::<TABLE>(&t, &dq);
            let db_dw1 = Vec2::new(-dcdw[(0, 0)] - self.damping[0], -dcdw[(1, 0)]);
            let db_dw2 = Vec2::new(-dcdw[(0, 1)], -dcdw[(1, 1)] - self.damping[1]);
            (dg1, db_dq2, db_dw1, db_dw2)
        };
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
    /// Zero potential at the horizontal; conserved by the torque-free, undamped arm. In general
    /// the potential is `g (m1 (lc1 sin ψ1 + lc1_perp cos ψ1) + m2 (l1 sin ψ1 + lc2 sin ψ12 +
    /// lc2_perp cos ψ12))` ([`ArmParams::trig`]).
    pub fn energy(&self, x: &State) -> f64 {
        let (q, dq) = (positions(x), velocities(x));
        in_form!(self, T => {
            let t = self.trig_in::<T>(&q);
            let kinetic = 0.5 * dq.dot(&(self.mass_matrix_in::<T>(&t) * dq));
            if T {
                let potential = self.m1 * self.g * self.lc1 * q[0].sin()
                    + self.m2 * self.g * (self.l1 * q[0].sin() + self.lc2 * (q[0] + q[1]).sin());
                kinetic + potential
            } else {
                let potential = self.g
                    * (self.m1 * (self.lc1 * t.s1 + self.lc1_perp * t.c1)
                        + self.m2 * (self.l1 * t.s1 + self.lc2 * t.s12 + self.lc2_perp * t.c12));
                kinetic + potential
            }
        })
    }

    /// One classical RK4 step of the continuous dynamics over `dt` seconds, τ held constant.
    #[inline]
    pub fn rk4_step(&self, x: &State, tau: &Vec2, dt: f64) -> State {
        in_form!(self, T => self.rk4_step_in::<T>(x, tau, dt))
    }

    /// [`ArmParams::rk4_step`] in the form `TABLE`, which must be the value of
    /// [`ArmParams::is_table_form`] ([`ArmParams::state_derivative_in`]).
    #[inline(always)]
    pub(crate) fn rk4_step_in<const TABLE: bool>(&self, x: &State, tau: &Vec2, dt: f64) -> State {
        let k1 = self.state_derivative_in::<TABLE>(x, tau);
        let k2 = self.state_derivative_in::<TABLE>(&(x + k1 * (0.5 * dt)), tau);
        let k3 = self.state_derivative_in::<TABLE>(&(x + k2 * (0.5 * dt)), tau);
        let k4 = self.state_derivative_in::<TABLE>(&(x + k3 * dt), tau);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
    }
}

/// sin and cos of q1, q2 and q1 + q2, computed once per configuration and shared by D, C, G
/// and the Jacobian (the trigonometry is most of the analytic model's cost). Made by
/// [`ArmParams::trig`], which for parameters other than Table I's form holds the angles ψ1, θ2
/// and ψ1 + θ2 instead; [`Trig::new`] is Table I's.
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
pub(crate) fn solve2(a: &Mat2, b: &Vec2) -> Vec2 {
    let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
    Vec2::new((a[(1, 1)] * b[0] - a[(0, 1)] * b[1]) / det, (a[(0, 0)] * b[1] - a[(1, 0)] * b[0]) / det)
}
