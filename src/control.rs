//! Reference trajectories and the Lyapunov-based sliding controller of eq. (26).

use crate::arm::ArmParams;
use crate::math::{State, Vec2, positions, velocities};
use crate::plant::dynamics::MujocoDynamics;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// The reference q_d(t) with its analytic derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// `sincos` (q_d,i = a_i sin(ω_i t + φ_i); the paper's (sin t, cos t) by default) or
    /// `constant` (a set-point).
    pub kind: ReferenceKind,
    /// Amplitudes a_i, rad.
    pub amplitude: [f64; 2],
    /// Angular frequencies ω_i, rad/s.
    pub frequency: [f64; 2],
    /// Phases φ_i, rad (φ2 = π/2 turns sin into the paper's cos).
    pub phase: [f64; 2],
    /// Set-point for `constant`, rad.
    pub setpoint: [f64; 2],
}

/// Shape of the reference.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// Sinusoids per joint.
    #[default]
    Sincos,
    /// A constant set-point.
    Constant,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            kind: ReferenceKind::Sincos,
            amplitude: [1.0, 1.0],
            frequency: [1.0, 1.0],
            phase: [0.0, std::f64::consts::FRAC_PI_2],
            setpoint: [0.0, 0.0],
        }
    }
}

/// The reference and its first two derivatives at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RefSample {
    /// q_d, rad.
    pub q: Vec2,
    /// q̇_d, rad/s.
    pub dq: Vec2,
    /// q̈_d, rad/s².
    pub ddq: Vec2,
}

impl ReferenceConfig {
    /// q_d(t), q̇_d(t), q̈_d(t) at time `t` (s).
    #[inline]
    pub fn sample(&self, t: f64) -> RefSample {
        match self.kind {
            ReferenceKind::Constant => RefSample { q: Vec2::from(self.setpoint), ..RefSample::default() },
            ReferenceKind::Sincos => {
                let mut r = RefSample::default();
                for i in 0..2 {
                    let (a, w) = (self.amplitude[i], self.frequency[i]);
                    let (s, c) = (w * t + self.phase[i]).sin_cos();
                    r.q[i] = a * s;
                    r.dq[i] = a * w * c;
                    r.ddq[i] = -a * w * w * s;
                }
                r
            }
        }
    }
}

/// Switching function s(σ) of the controller.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Switching {
    /// σ / max(‖σ‖₂, φ): the boundary-layer saturation the paper uses against chattering.
    #[default]
    Sat,
    /// σ / ‖σ‖₂ (0 at σ = 0): the discontinuous law of eq. (17).
    Sign,
}

/// Which state the controller feeds back.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Feedback {
    /// The estimator under test (the paper's setup).
    #[default]
    Estimator,
    /// The true state (an oracle; isolates estimation from control).
    Truth,
    /// The raw measurement (no filter).
    Raw,
}

/// Gains and options of the controller, eq. (26).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Switching gain k_d (K_D = k_d I₂), N·m; must exceed the disturbance bound δ (Theorem 1).
    pub kd: f64,
    /// Sliding-surface slope λ (Λ = λ I₂), 1/s.
    pub lambda: f64,
    /// Switching function.
    pub switching: Switching,
    /// Boundary-layer width φ of `sat`, rad/s; typically 0.01–0.1.
    pub boundary: f64,
    /// Symmetric torque limit per joint, N·m (none: unlimited).
    pub torque_limit: Option<f64>,
    /// State fed back.
    pub feedback: Feedback,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kd: 9.0,
            lambda: 3.0,
            switching: Switching::Sat,
            boundary: 0.05,
            torque_limit: None,
            feedback: Feedback::Estimator,
        }
    }
}

/// Output of one controller evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControlOutput {
    /// Joint torque u, N·m (after any torque limit).
    pub u: Vec2,
    /// Sliding variable σ = (q̂̇ − q̇_d) + Λ (q̂ − q_d), rad/s.
    pub sigma: Vec2,
}

impl ControllerConfig {
    /// Eq. (26) on the fed-back state `x` with the nominal model `model`:
    ///
    /// ```text
    /// q̃ = q̂ − q_d;  σ = (q̂̇ − q̇_d) + Λ q̃;  ζ̇ = q̇_d − Λ q̃;  ζ̈ = q̈_d − Λ (q̂̇ − q̇_d)
    /// u = D(q̂) ζ̈ + C(q̂, q̂̇) ζ̇ + G(q̂) − K_D s(σ)
    /// ```
    #[inline]
    pub fn control(&self, model: &ArmParams, x: &State, r: &RefSample) -> ControlOutput {
        let (q, dq) = (positions(x), velocities(x));
        let e = q - r.q;
        let de = dq - r.dq;
        let sigma = de + e * self.lambda;
        let dzeta = r.dq - e * self.lambda;
        let ddzeta = r.ddq - de * self.lambda;
        let norm = sigma.norm();
        let s = match self.switching {
            Switching::Sign if norm > 0.0 => sigma / norm,
            Switching::Sign => Vec2::zeros(),
            Switching::Sat => sigma / norm.max(self.boundary),
        };
        let trig = model.trig(&q);
        let mut u = model.mass_matrix_at(&trig) * ddzeta
            + model.coriolis_matrix_at(&trig, &dq) * dzeta
            + model.gravity_torque_at(&trig)
            - model.passive_torque(&dq)
            - s * self.kd;
        if let Some(lim) = self.torque_limit {
            u = u.map(|v| v.clamp(-lim, lim));
        }
        ControlOutput { u, sigma }
    }

    /// Range checks, naming the key.
    ///
    /// # Errors
    /// [`crate::Error::Scenario`] for a value out of range.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |k: &str, v: f64, what: &str| {
            Err(crate::Error::scenario(
                format!("controller.{k}"),
                format!("{} is not allowed: must be {what}", crate::format::number(v)),
            ))
        };
        if !(self.kd.is_finite() && self.kd >= 0.0) {
            return bad("kd", self.kd, "a finite number >= 0");
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return bad("lambda", self.lambda, "a finite number > 0");
        }
        if !(self.boundary.is_finite() && self.boundary > 0.0) {
            return bad("boundary", self.boundary, "a finite number > 0");
        }
        if let Some(l) = self.torque_limit
            && !(l.is_finite() && l > 0.0)
        {
            return bad("torque_limit", l, "a finite number > 0");
        }
        Ok(())
    }
}

/// The reference of an arm with n joints at one instant, as slices of n entries each.
#[derive(Debug, Clone, Copy)]
pub struct JointReference<'a> {
    /// q_d, rad.
    pub q: &'a [f64],
    /// q̇_d, rad/s.
    pub dq: &'a [f64],
    /// q̈_d, rad/s².
    pub ddq: &'a [f64],
}

/// Per-joint gains and limits of eq. (26) for an arm with n joints: K_D = diag(`kd`),
/// Λ = diag(`lambda`).
#[derive(Debug, Clone, PartialEq)]
pub struct JointGains {
    /// Switching gain per joint, N·m (each ≥ 0).
    pub kd: DVector<f64>,
    /// Sliding-surface slope per joint, 1/s (each > 0).
    pub lambda: DVector<f64>,
    /// Switching function.
    pub switching: Switching,
    /// Boundary-layer width φ of `sat`, rad/s.
    pub boundary: f64,
    /// Symmetric torque limit per joint, N·m (`f64::INFINITY`: none).
    pub torque_limit: DVector<f64>,
}

impl JointGains {
    /// The two-link controller's scalar gains on every one of `n` joints: K_D = k_d I,
    /// Λ = λ I, the same torque limit (or none) on each.
    pub fn uniform(cfg: &ControllerConfig, n: usize) -> Self {
        Self {
            kd: DVector::from_element(n, cfg.kd),
            lambda: DVector::from_element(n, cfg.lambda),
            switching: cfg.switching,
            boundary: cfg.boundary,
            torque_limit: DVector::from_element(n, cfg.torque_limit.unwrap_or(f64::INFINITY)),
        }
    }

    /// Checks the sizes against `n` joints and the ranges, naming the key.
    ///
    /// # Errors
    /// [`crate::Error::Scenario`] for a vector of the wrong length or a value out of range.
    pub fn validate(&self, n: usize) -> crate::Result<()> {
        let vectors = [("kd", &self.kd), ("lambda", &self.lambda), ("torque_limit", &self.torque_limit)];
        for (key, v) in vectors {
            if v.len() != n {
                return Err(crate::Error::scenario(
                    format!("controller.{key}"),
                    format!("has {} entries; the arm has {}", v.len(), crate::format::count(n, "joint")),
                ));
            }
        }
        let bad = |k: &str, v: f64, what: &str| {
            Err(crate::Error::scenario(
                format!("controller.{k}"),
                format!("{} is not allowed: must be {what}", crate::format::number(v)),
            ))
        };
        if let Some(v) = self.kd.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return bad("kd", *v, "a finite number >= 0");
        }
        if let Some(v) = self.lambda.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return bad("lambda", *v, "a finite number > 0");
        }
        if !(self.boundary.is_finite() && self.boundary > 0.0) {
            return bad("boundary", self.boundary, "a finite number > 0");
        }
        if let Some(v) = self.torque_limit.iter().find(|v| v.is_nan() || **v <= 0.0) {
            return bad("torque_limit", *v, "a number > 0 (infinite: no limit)");
        }
        Ok(())
    }
}

/// Eq. (26) for an arm with n hinge joints, its D ζ̈, C(q̂, q̂̇) ζ̇ and G(q̂) built from MuJoCo
/// alone ([`MujocoDynamics`], on the law's own scratch data). The same law as
/// [`ControllerConfig::control`], per-joint gains, and the same passive term: the analytic law
/// adds back the damping torque (−`passive_torque`), this one MuJoCo's whole `qfrc_passive`
/// at (q̂, q̂̇) (dampers, springs, gravity compensation, fluid forces). Dry friction, joint
/// limits and actuator dynamics are not compensated, as in the analytic law. Every vector is
/// preallocated: [`Self::control`] allocates nothing.
#[derive(Debug)]
pub struct MujocoSliding {
    gains: JointGains,
    dynamics: MujocoDynamics,
    /// q̃ = q̂ − q_d.
    e: DVector<f64>,
    /// q̂̇ − q̇_d.
    de: DVector<f64>,
    /// σ = (q̂̇ − q̇_d) + Λ q̃.
    sigma: DVector<f64>,
    /// ζ̇ = q̇_d − Λ q̃.
    dzeta: DVector<f64>,
    /// ζ̈ = q̈_d − Λ (q̂̇ − q̇_d).
    ddzeta: DVector<f64>,
    /// C(q̂, q̂̇) ζ̇.
    coriolis: DVector<f64>,
}

impl MujocoSliding {
    /// The law with `gains` on the evaluator `dynamics` (which it keeps).
    ///
    /// # Errors
    /// [`crate::Error::Scenario`] when a gain vector does not have one entry per joint of the
    /// model or a gain is out of range.
    pub fn new(dynamics: MujocoDynamics, gains: JointGains) -> crate::Result<Self> {
        let n = dynamics.joints();
        gains.validate(n)?;
        let zeros = || DVector::zeros(n);
        Ok(Self {
            gains,
            dynamics,
            e: zeros(),
            de: zeros(),
            sigma: zeros(),
            dzeta: zeros(),
            ddzeta: zeros(),
            coriolis: zeros(),
        })
    }

    /// The number of joints n.
    pub fn joints(&self) -> usize {
        self.dynamics.joints()
    }

    /// The gains.
    pub fn gains(&self) -> &JointGains {
        &self.gains
    }

    /// σ of the last [`Self::control`], rad/s.
    pub fn sigma(&self) -> &[f64] {
        self.sigma.as_slice()
    }

    /// Eq. (26) on the fed-back state `x` = (q̂, q̂̇) (2n entries) and the reference `r`,
    /// writing the torque (after the limits) to `u` (n entries), N·m:
    ///
    /// ```text
    /// q̃ = q̂ − q_d;  σ = (q̂̇ − q̇_d) + Λ q̃;  ζ̇ = q̇_d − Λ q̃;  ζ̈ = q̈_d − Λ (q̂̇ − q̇_d)
    /// u = D(q̂) ζ̈ + C(q̂, q̂̇) ζ̇ + G(q̂) − qfrc_passive(q̂, q̂̇) − K_D s(σ)
    /// ```
    ///
    /// # Panics
    /// If `x` does not have 2n entries, or `u` or a reference slice n.
    pub fn control(&mut self, x: &[f64], r: &JointReference<'_>, u: &mut [f64]) {
        let n = self.joints();
        assert!(x.len() == 2 * n && u.len() == n, "state: 2n entries, torque: n");
        assert!(r.q.len() == n && r.dq.len() == n && r.ddq.len() == n, "reference: n entries each");
        let (q, dq) = x.split_at(n);
        let g = &self.gains;
        for i in 0..n {
            self.e[i] = q[i] - r.q[i];
            self.de[i] = dq[i] - r.dq[i];
            self.sigma[i] = self.de[i] + self.e[i] * g.lambda[i];
            self.dzeta[i] = r.dq[i] - self.e[i] * g.lambda[i];
            self.ddzeta[i] = r.ddq[i] - self.de[i] * g.lambda[i];
        }
        let norm = self.sigma.norm();
        // s(σ) = σ / denominator; `sign` at σ = 0 is 0 (the only case of a zero denominator).
        let denominator = match g.switching {
            Switching::Sign => norm,
            Switching::Sat => norm.max(g.boundary),
        };
        self.dynamics.at(q, dq);
        self.dynamics.mul_mass(self.ddzeta.as_slice(), u);
        self.dynamics.coriolis(dq, self.dzeta.as_slice(), self.coriolis.as_mut_slice());
        let (gravity, passive) = (self.dynamics.gravity(), self.dynamics.passive());
        for i in 0..n {
            let s = if denominator > 0.0 { self.sigma[i] / denominator } else { 0.0 };
            let lim = g.torque_limit[i];
            u[i] = (u[i] + self.coriolis[i] + gravity[i] - passive[i] - s * g.kd[i]).clamp(-lim, lim);
        }
    }
}
