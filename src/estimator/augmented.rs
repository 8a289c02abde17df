//! Augmented-state EKFs that estimate what the nominal model lacks: `dekf` the lumped joint
//! disturbance torque d̂ (a random walk), `dmekf` d̂ and the payload m̂2 (a joint
//! state–parameter EKF).
//!
//! ```text
//! dekf:   x_a = (q, q̇, d̂) ∈ ℝ⁶          dmekf:  x_p = (q, q̇, d̂, m̂2) ∈ ℝ⁷
//! f_a(x_a, u) = ( q + Ts q̇,  q̇ + Ts q̈(q, q̇, u + d̂; m̂2),  d̂,  m̂2 )   (Euler; RK4 optional)
//! q̈ = D(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)),  τ = u + d̂,  D, C, G with m2 = m̂2 (dmekf) or nominal
//! Q_a = blkdiag(Q, Q_d I₂ [, Q_m]),  P_a0 = blkdiag(P0, P_d0 I₂ [, P_m0]),  d̂0 = 0, m̂2_0
//! y = H_a x_a + v,  H_a = [H 0]  (the arm's q, q̇ are the first four entries)
//! ```
//!
//! The continuous Jacobian A_a = ∂ẋ_a/∂x_a has the arm's A(x) (evaluated at τ = u + d̂ and
//! m̂2) in its top-left block, ∂q̈/∂d = D⁻¹, and for `dmekf`
//! ∂q̈/∂m2 = D⁻¹(−(∂D/∂m2) q̈ − ∂(C q̇)/∂m2 − ∂G/∂m2) with (I2, lc2 fixed)
//!
//! ```text
//! ∂D/∂m2     = [[l1² + lc2² + 2 l1 lc2 cos q2, lc2² + l1 lc2 cos q2], [lc2² + l1 lc2 cos q2, lc2²]]
//! ∂(C q̇)/∂m2 = [−l1 lc2 sin q2 (2 q̇1 q̇2 + q̇2²),  l1 lc2 sin q2 q̇1²]
//! ∂G/∂m2     = [g (l1 cos q1 + lc2 cos(q1 + q2)),  g lc2 cos(q1 + q2)]
//! ```
//!
//! pushed through the discretization like the arm's own Jacobian (Euler F = I + Ts A_a; RK4 by
//! the chain rule through the stages). The update is the Kalman core's Joseph form; the
//! harness scores the (q, q̇) marginal. After each update m̂2 is clamped to
//! [`m2_min`, `m2_max`] (default [0.05, 10] kg at Table I's m2 = 1 kg): a negative mass makes D
//! indefinite.
//!
//! **What d̂ converges to.** Without m̂2, d̂ estimates the *lumped* disturbance in the nominal
//! model's coordinates, d_lump = D_nom(q) q̈ + C_nom q̇ + G_nom − u computed from the true
//! motion — not the injected load torque: the payload's extra gravity and inertia land in it.
//!
//! Defaults (design choices, not from a paper): P_d0 = 1 (N·m)² (‖d‖ = 1.12 is about one σ),
//! Q_d = 1e-4 (N·m)² per step, m̂2_0 = the nominal m2 (no payload; 1 kg in Table I), P_m0 =
//! 0.25 kg², Q_m = 1e-6 kg² per step ([`DmekfConfig::for_nominal_mass`]).
//!
//! ## References
//! B. Friedland, "Treatment of bias in recursive filtering", *IEEE Trans. Automatic Control*
//! 14(4), 1969, pp. 359–367 (augmenting a constant bias). C. D. Johnson, "Accommodation of
//! external disturbances in linear regulator and servomechanism problems", *IEEE TAC* 16(6),
//! 1971, pp. 635–644. J. Hu and R. Xiong, "Contact force estimation for robot manipulator using
//! semiparametric model and disturbance Kalman filter", *IEEE Trans. Industrial Electronics*
//! 65(4), 2018, pp. 3365–3375. L. Ljung, "Asymptotic behavior of the extended Kalman filter as a
//! parameter estimator for linear systems", *IEEE TAC* 24(1), 1979, pp. 36–50 (joint
//! state–parameter EKF and its bias).

use super::core::{Innovation, KalmanCore};
use super::kalman::{Kalman, UpdateRule};
use super::process::{ProcessModel, Propagate, discretize};
use super::{EstimatorConfig, Extras, FilterError, Tuning};
use crate::arm::{ArmParams, solve2};
use crate::math::{Mat2, State, Vec2};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Disturbance-estimating EKF tuning (scenario keys `estimator.dekf.*`, and the d̂ part of
/// `estimator.dmekf.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DekfConfig {
    /// Prior variance of each d̂ component, (N·m)² (> 0).
    pub p_d0: f64,
    /// Random-walk variance of each d̂ component per control period, (N·m)² (≥ 0).
    pub q_d: f64,
}

impl Default for DekfConfig {
    /// P_d0 = 1, Q_d = 1e-4.
    fn default() -> Self {
        Self { p_d0: 1.0, q_d: 1e-4 }
    }
}

/// Disturbance-and-payload EKF tuning (scenario keys `estimator.dmekf.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DmekfConfig {
    /// Prior variance of each d̂ component, (N·m)² (> 0).
    pub p_d0: f64,
    /// Random-walk variance of each d̂ component per period, (N·m)² (≥ 0).
    pub q_d: f64,
    /// Initial payload estimate m̂2_0, kg.
    pub m2_0: f64,
    /// Prior variance of m̂2, kg² (> 0).
    pub p_m0: f64,
    /// Random-walk variance of m̂2 per period, kg² (≥ 0).
    pub q_m: f64,
    /// Lower clamp of m̂2, kg (≥ 0: a massless end-effector body's nominal 0 kg is allowed).
    pub m2_min: f64,
    /// Upper clamp of m̂2, kg.
    pub m2_max: f64,
}

impl Default for DmekfConfig {
    /// P_d0 = 1, Q_d = 1e-4, m̂2_0 = 1, P_m0 = 0.25, Q_m = 1e-6, m̂2 ∈ [0.05, 10]: the
    /// defaults of [`DmekfConfig::for_nominal_mass`] at Table I's m2 = 1 kg.
    fn default() -> Self {
        Self::for_nominal_mass(1.0)
    }
}

impl DmekfConfig {
    /// The defaults for a nominal model whose payload body (link 2, or an arm's end-effector
    /// body) weighs `m` kg: m̂2_0 = m (no payload), m̂2 ∈ [0.05 m, m + 9 kg]; P_d0 = 1,
    /// Q_d = 1e-4, P_m0 = 0.25, Q_m = 1e-6 whatever m.
    pub fn for_nominal_mass(m: f64) -> Self {
        Self { p_d0: 1.0, q_d: 1e-4, m2_0: m, p_m0: 0.25, q_m: 1e-6, m2_min: 0.05 * m, m2_max: m + 9.0 }
    }
}

fn bad(prefix: &str, key: &str, v: f64, range: &str) -> crate::Error {
    crate::Error::scenario(
        format!("estimator.{prefix}.{key}"),
        format!("{} is not allowed: {key} must be {range}", crate::format::number(v)),
    )
}

fn check_d(prefix: &str, p_d0: f64, q_d: f64) -> crate::Result<()> {
    if !(p_d0 > 0.0 && p_d0.is_finite()) {
        return Err(bad(prefix, "p_d0", p_d0, "a finite number > 0"));
    }
    if !(q_d >= 0.0 && q_d.is_finite()) {
        return Err(bad(prefix, "q_d", q_d, "a finite number >= 0"));
    }
    Ok(())
}

impl Tuning for DekfConfig {
    /// Checks P_d0 > 0 and Q_d ≥ 0, finite.
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.dekf.<name>`.
    fn validate(&self) -> crate::Result<()> {
        check_d("dekf", self.p_d0, self.q_d)
    }
}

impl Tuning for DmekfConfig {
    /// Checks [`Tuning::validate_keys`], then m2_min < m2_max and m̂2_0 within them.
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.dmekf.<name>`.
    fn validate(&self) -> crate::Result<()> {
        self.validate_keys()?;
        if self.m2_max <= self.m2_min {
            return Err(bad("dmekf", "m2_max", self.m2_max, "> m2_min"));
        }
        if !(self.m2_0 >= self.m2_min && self.m2_0 <= self.m2_max) {
            return Err(bad("dmekf", "m2_0", self.m2_0, "within [m2_min, m2_max]"));
        }
        Ok(())
    }

    /// Checks P_d0, P_m0 > 0; Q_d, Q_m ≥ 0; m2_0, m2_min, m2_max finite and ≥ 0 (how they
    /// relate is checked once those not given follow the nominal mass).
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.dmekf.<name>`.
    fn validate_keys(&self) -> crate::Result<()> {
        check_d("dmekf", self.p_d0, self.q_d)?;
        if !(self.p_m0 > 0.0 && self.p_m0.is_finite()) {
            return Err(bad("dmekf", "p_m0", self.p_m0, "a finite number > 0"));
        }
        if !(self.q_m >= 0.0 && self.q_m.is_finite()) {
            return Err(bad("dmekf", "q_m", self.q_m, "a finite number >= 0"));
        }
        for (key, v) in [("m2_0", self.m2_0), ("m2_min", self.m2_min), ("m2_max", self.m2_max)] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad("dmekf", key, v, "a finite number >= 0"));
            }
        }
        Ok(())
    }
}

/// The continuous augmented dynamics ẋ_a and Jacobian A_a = ∂ẋ_a/∂x_a (N = 6: d̂; N = 7: d̂
/// and m̂2 in entry 6) for nominal parameters `params` and torque `u`.
pub fn augmented_derivative<const N: usize>(
    params: &ArmParams,
    xa: &SVector<f64, N>,
    u: &Vec2,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let mut p = *params;
    if N >= 7 {
        p.m2 = xa[6];
    }
    let x = State::new(xa[0], xa[1], xa[2], xa[3]);
    let tau = u + Vec2::new(xa[4], xa[5]);
    let (xdot, a) = p.derivative_and_jacobian(&x, &tau);
    let mut f = SVector::<f64, N>::zeros();
    f.fixed_rows_mut::<4>(0).copy_from(&xdot);
    let mut j = SMatrix::<f64, N, N>::zeros();
    j.fixed_view_mut::<4, 4>(0, 0).copy_from(&a);
    let t = p.trig(&Vec2::new(x[0], x[1]));
    let d = p.mass_matrix_at(&t);
    // ∂q̈/∂d = D⁻¹ (columns by 2×2 solves).
    let c1 = solve2(&d, &Vec2::new(1.0, 0.0));
    let c2 = solve2(&d, &Vec2::new(0.0, 1.0));
    j[(2, 4)] = c1[0];
    j[(3, 4)] = c1[1];
    j[(2, 5)] = c2[0];
    j[(3, 5)] = c2[1];
    if N >= 7 && !p.is_table_form() {
        // D, C q̇ and G are affine in m2: their m2 derivative is the difference at m2 = 1 and 0.
        let ddq = Vec2::new(xdot[2], xdot[3]);
        let dq = Vec2::new(x[2], x[3]);
        let (one, zero) = (ArmParams { m2: 1.0, ..p }, ArmParams { m2: 0.0, ..p });
        let (t1, t0) = (one.trig(&Vec2::new(x[0], x[1])), zero.trig(&Vec2::new(x[0], x[1])));
        let dd = one.mass_matrix_at(&t1) - zero.mass_matrix_at(&t0);
        let dcq = one.coriolis_matrix_at(&t1, &dq) * dq - zero.coriolis_matrix_at(&t0, &dq) * dq;
        let dg = one.gravity_torque_at(&t1) - zero.gravity_torque_at(&t0);
        let cm = solve2(&d, &(-(dd * ddq) - dcq - dg));
        j[(2, 6)] = cm[0];
        j[(3, 6)] = cm[1];
    } else if N >= 7 {
        let (l1, lc2, g) = (p.l1, p.lc2, p.g);
        let ddq = Vec2::new(xdot[2], xdot[3]);
        let (w1, w2) = (x[2], x[3]);
        let e = lc2 * lc2 + l1 * lc2 * t.c2;
        let dd = Mat2::new(l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * t.c2, e, e, lc2 * lc2);
        let dcq = Vec2::new(-l1 * lc2 * t.s2 * (2.0 * w1 * w2 + w2 * w2), l1 * lc2 * t.s2 * w1 * w1);
        let dg = Vec2::new(g * (l1 * t.c1 + lc2 * t.c12), g * lc2 * t.c12);
        let cm = solve2(&d, &(-(dd * ddq) - dcq - dg));
        j[(2, 6)] = cm[0];
        j[(3, 6)] = cm[1];
    }
    (f, j)
}

/// The discretized augmented model over Ts: x_a⁺ and F_a = ∂x_a⁺/∂x_a (Euler or RK4, as the
/// arm's [`ProcessModel::propagate`]).
pub fn augmented_propagate<const N: usize>(
    model: &ProcessModel,
    xa: &SVector<f64, N>,
    u: &Vec2,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    augmented_propagate_over(model, xa, u, model.ts)
}

/// [`augmented_propagate`] over a period of `h` seconds instead of Ts (the same bits for
/// h = Ts): the shared [`discretize`] of [`augmented_derivative`].
pub fn augmented_propagate_over<const N: usize>(
    model: &ProcessModel,
    xa: &SVector<f64, N>,
    u: &Vec2,
    h: f64,
) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let p = &model.params;
    discretize(model.discretization, xa, h, |x| augmented_derivative(p, x, u))
}

impl Propagate<6> for ProcessModel {
    #[inline]
    fn propagate_n(&self, x: &SVector<f64, 6>, u: &[f64], h: f64) -> (SVector<f64, 6>, SMatrix<f64, 6, 6>) {
        augmented_propagate_over(self, x, &super::process::vec2_of(u), h)
    }

    #[inline(always)]
    fn ts(&self) -> f64 {
        self.ts
    }

    #[inline(always)]
    fn arm_states(&self) -> usize {
        4
    }
}

impl Propagate<7> for ProcessModel {
    #[inline]
    fn propagate_n(&self, x: &SVector<f64, 7>, u: &[f64], h: f64) -> (SVector<f64, 7>, SMatrix<f64, 7, 7>) {
        augmented_propagate_over(self, x, &super::process::vec2_of(u), h)
    }

    #[inline(always)]
    fn ts(&self) -> f64 {
        self.ts
    }

    #[inline(always)]
    fn arm_states(&self) -> usize {
        4
    }
}

/// The augmented filters' rule over N states: the EKF's time update (on the augmented model,
/// [`Propagate`]) and update, with m̂2 clamped after it (N = 7), the appended states' prior,
/// and d̂, m̂2 as extras.
#[derive(Debug, Clone, Copy)]
pub struct AugmentedRule<const N: usize> {
    /// Initial values and prior variances of the appended states.
    tail0: [f64; 3],
    tail_var: [f64; 3],
    /// m̂2 clamp.
    m2_range: (f64, f64),
}

/// The augmented EKF over N states: N = 6 is `dekf` (d̂), N = 7 is `dmekf` (d̂ and m̂2).
pub type AugmentedEkf<const N: usize> = Kalman<AugmentedRule<N>, N>;

/// The disturbance-estimating EKF (6 states).
pub type Dekf = AugmentedEkf<6>;
/// The disturbance-and-payload EKF (7 states).
pub type Dmekf = AugmentedEkf<7>;

impl<const N: usize> AugmentedRule<N> {
    fn with(
        cfg: &EstimatorConfig,
        q_d: f64,
        tail0: [f64; 3],
        tail_var: [f64; 3],
        q_m: f64,
        m2_range: (f64, f64),
    ) -> AugmentedEkf<N> {
        let mut q = SMatrix::<f64, N, N>::zeros();
        for i in 0..4 {
            q[(i, i)] = cfg.q[i];
        }
        q[(4, 4)] = q_d;
        q[(5, 5)] = q_d;
        if N >= 7 {
            q[(6, 6)] = q_m;
        }
        Kalman::from_parts(
            KalmanCore::new(
                cfg.process,
                q,
                SVector::<f64, N>::from_fn(|i, _| if i < 4 { cfg.r[i] } else { 0.0 }),
            ),
            Self { tail0, tail_var, m2_range },
        )
    }
}

impl<const N: usize> AugmentedEkf<N> {
    /// The full augmented estimate (q, q̇, d̂[, m̂2]).
    pub fn augmented_state(&self) -> &SVector<f64, N> {
        self.core().x()
    }

    /// The full augmented covariance.
    pub fn augmented_covariance(&self) -> &SMatrix<f64, N, N> {
        self.core().p()
    }
}

impl<const N: usize> UpdateRule<N> for AugmentedRule<N>
where
    ProcessModel: Propagate<N>,
{
    #[inline(always)]
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<N>,
        y: &SVector<f64, N>,
    ) -> Result<Innovation<M>, FilterError> {
        let inn = core.kalman_update::<M>(y)?;
        if N >= 7 {
            let (lo, hi) = self.m2_range;
            if !(core.x[6] >= lo && core.x[6] <= hi) {
                let mut x = core.x;
                x[6] = x[6].clamp(lo, hi);
                let p = core.p;
                core.set_prior(x, &p)?;
            }
        }
        Ok(inn)
    }

    fn augmented_prior(&self) -> (&[f64], &[f64]) {
        let k = N - 4;
        (&self.tail0[..k], &self.tail_var[..k])
    }

    fn extras(&self, core: &KalmanCore<N>) -> Extras {
        let x = &core.x;
        Extras { d_hat: Some(Vec2::new(x[4], x[5])), m2_hat: (N >= 7).then(|| x[6]), ..Extras::default() }
    }
}

impl Dekf {
    /// A `dekf` with the configuration's process model, Q, R and `tuning` (assumed
    /// validated), started at x̂ = 0 until [`Estimator::reset`](super::Estimator::reset).
    pub fn new(cfg: &EstimatorConfig, tuning: &DekfConfig) -> Self {
        let c = *tuning;
        AugmentedRule::with(cfg, c.q_d, [0.0; 3], [c.p_d0, c.p_d0, 0.0], 0.0, (0.0, 0.0))
    }
}

impl Dmekf {
    /// A `dmekf` with the configuration's process model, Q, R and `tuning` (assumed
    /// validated), started at x̂ = 0 until [`Estimator::reset`](super::Estimator::reset).
    pub fn new(cfg: &EstimatorConfig, tuning: &DmekfConfig) -> Self {
        let c = *tuning;
        AugmentedRule::with(
            cfg,
            c.q_d,
            [0.0, 0.0, c.m2_0],
            [c.p_d0, c.p_d0, c.p_m0],
            c.q_m,
            (c.m2_min, c.m2_max),
        )
    }
}

/// The lumped disturbance in the nominal model's coordinates, d_lump = D_nom(q) q̈ +
/// C_nom(q, q̇) q̇ + G_nom(q) − u (N·m; with the nominal damping, − its passive torque), from
/// the true state `x`, the true acceleration `qacc` and the torque `u` held over the period:
/// the joint torque the nominal model is missing, which `dekf`'s d̂ tracks.
pub fn lumped_disturbance(nominal: &ArmParams, x: &State, qacc: &Vec2, u: &Vec2) -> Vec2 {
    let (q, dq) = (Vec2::new(x[0], x[1]), Vec2::new(x[2], x[3]));
    nominal.mass_matrix(&q) * qacc + nominal.bias_force(&q, &dq) - nominal.passive_torque(&dq) - u
}
