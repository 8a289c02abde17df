//! The `analytic` plant: the arm's analytic model itself (with the true-plant parameters),
//! integrated by classical RK4 at the plant timestep. Testing an estimator against its own
//! model shows how much rosier it looks than against an independent engine.
//!
//! [`Scheme`] also integrates the analytic model the way each MuJoCo integrator steps a model,
//! so that `check` can compare a MuJoCo trajectory with the analytic model stepped by the same
//! scheme at the same timestep.

use super::Plant;
use crate::arm::{ArmParams, solve2};
use crate::math::{Mat2, State, Vec2, positions, velocities};
use std::fmt;

/// One step of the analytic model as a MuJoCo integrator takes it (MuJoCo's
/// `engine_forward.c`: `mj_Euler`, `mj_implicit`, `mj_RungeKutta`). Every scheme but RK4 is
/// semi-implicit: the velocity first, `v' = v + h a`, then the position with the new
/// velocity, `q' = q + h v'`; they differ in the acceleration `a`, the solution of
/// `(D(q) − h ∂f/∂q̇) a = f(q, q̇)`, `f = τ − C(q, q̇) q̇ − G(q) − B q̇`, with the part of the
/// velocity derivative ∂f/∂q̇ that each treats implicitly (B = diag(damping); armature is in D).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// MuJoCo `RK4`: classical 4th-order Runge–Kutta on (q, q̇).
    Rk4,
    /// MuJoCo `Euler` without implicit damping (no joint damping, or the `eulerdamp` flag
    /// disabled): `a = D⁻¹ f`.
    Euler,
    /// MuJoCo `Euler` with a damped joint and `eulerdamp` enabled (the default): the damping
    /// implicit, `(D + h B) a = f`.
    EulerDamp,
    /// MuJoCo `implicitfast`: the velocity derivative of the passive and actuator forces
    /// (symmetrized), without the Coriolis/centrifugal part: for torque motors `(D + h B) a = f`.
    Implicitfast,
    /// MuJoCo `implicit`: the full velocity derivative, the Coriolis/centrifugal part included:
    /// `(D + h (B + ∂(C q̇)/∂q̇)) a = f`.
    Implicit,
}

impl Scheme {
    /// One step of `h` seconds from `x` under the total joint torque `tau` (held constant).
    pub fn step(self, p: &ArmParams, x: &State, tau: &Vec2, h: f64) -> State {
        let implicit_part = match self {
            Self::Rk4 => return p.rk4_step(x, tau, h),
            Self::Euler => None,
            Self::EulerDamp | Self::Implicitfast => Some(Mat2::from_diagonal(&Vec2::from(p.damping))),
            Self::Implicit if !p.is_table_form() => {
                let (q, w) = (positions(x), velocities(x));
                let dcdw = p.coriolis_velocity_jacobian_at(&p.trig(&q), &w);
                Some(Mat2::from_diagonal(&Vec2::from(p.damping)) + dcdw)
            }
            Self::Implicit => {
                let (q, w) = (positions(x), velocities(x));
                let hc = -p.m2 * p.l1 * p.lc2 * q[1].sin();
                // ∂(C q̇)/∂q̇ of C q̇ = (h (2 q̇1 q̇2 + q̇2²), −h q̇1²), h = −m2 l1 lc2 sin q2.
                let dcdw = Mat2::new(2.0 * hc * w[1], 2.0 * hc * (w[0] + w[1]), -2.0 * hc * w[0], 0.0);
                Some(Mat2::from_diagonal(&Vec2::from(p.damping)) + dcdw)
            }
        };
        let (q, w) = (positions(x), velocities(x));
        let t = p.trig(&q);
        let a = match implicit_part {
            None => p.forward_dynamics_at(&t, &w, tau),
            Some(k) => {
                let f =
                    tau - p.coriolis_matrix_at(&t, &w) * w - p.gravity_torque_at(&t) + p.passive_torque(&w);
                solve2(&(p.mass_matrix_at(&t) + k * h), &f)
            }
        };
        let w1 = w + a * h;
        let q1 = q + w1 * h;
        State::new(q1[0], q1[1], w1[0], w1[1])
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Rk4 => "RK4",
            Self::Euler => "Euler (semi-implicit)",
            Self::EulerDamp => "Euler (semi-implicit, damping implicit: eulerdamp)",
            Self::Implicitfast => "implicitfast",
            Self::Implicit => "implicit",
        })
    }
}

/// Integration of [`ArmParams::state_derivative`], by RK4 unless [`AnalyticPlant::with_scheme`]
/// says otherwise.
#[derive(Debug, Clone)]
pub struct AnalyticPlant {
    params: ArmParams,
    scheme: Scheme,
    timestep: f64,
    substeps: usize,
    x: State,
    time: f64,
    /// Total torque u + d of the last period.
    tau: Vec2,
}

impl AnalyticPlant {
    /// A plant with the given true parameters, timestep (s) and steps per control period.
    pub fn new(params: ArmParams, timestep: f64, substeps: usize) -> Self {
        Self {
            params,
            scheme: Scheme::Rk4,
            timestep,
            substeps: substeps.max(1),
            x: State::zeros(),
            time: 0.0,
            tau: Vec2::zeros(),
        }
    }

    /// The same plant stepped by `scheme` instead of RK4.
    #[must_use]
    pub fn with_scheme(mut self, scheme: Scheme) -> Self {
        self.scheme = scheme;
        self
    }

    /// The true parameters this plant integrates.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }
}

impl Plant for AnalyticPlant {
    fn set_state(&mut self, x: &State) {
        self.x = *x;
    }

    fn state(&self) -> State {
        self.x
    }

    fn true_acceleration(&self) -> Vec2 {
        self.params.forward_dynamics(
            &Vec2::new(self.x[0], self.x[1]),
            &Vec2::new(self.x[2], self.x[3]),
            &self.tau,
        )
    }

    fn step_period(&mut self, u: &Vec2, d: &Vec2) {
        let tau = u + d;
        self.tau = tau;
        for _ in 0..self.substeps {
            self.x = self.scheme.step(&self.params, &self.x, &tau, self.timestep);
            self.time += self.timestep;
        }
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn prepare_fd(&mut self) -> bool {
        true
    }

    fn fd_jacobian(&mut self, x: &State, u: &Vec2, d: &Vec2) -> Option<crate::math::Mat4> {
        let tau = u + d;
        let (p, scheme, h, n) = (&self.params, self.scheme, self.timestep, self.substeps);
        Some(crate::bound::central_difference_jacobian(x, |x0| {
            (0..n).fold(*x0, |x, _| scheme.step(p, &x, &tau, h))
        }))
    }

    fn smooth(&self) -> Option<super::SmoothPlant> {
        (self.scheme == Scheme::Rk4).then_some(super::SmoothPlant {
            params: self.params,
            timestep: self.timestep,
            substeps: self.substeps,
        })
    }
}
