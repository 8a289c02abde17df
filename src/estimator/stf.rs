//! The strong tracking filter (STF) with one scalar suboptimal fading factor: the EKF with the
//! propagated part of the prior covariance multiplied by λ_k ≥ 1, chosen so that the actual
//! innovation covariance matches the predicted one (the orthogonality principle).
//!
//! ```text
//! predict(u):  F = ∂f/∂x(x̂⁺, u);  x⁻ = f(x̂⁺, u);  A = F P⁺ Fᵀ;  P⁻ = A + Q   (provisional, λ = 1)
//! update(y):   γ = y − H x⁻
//!              V = γγᵀ (first update);  V = (ρ V + γγᵀ)/(1 + ρ) afterwards
//!              N = V − H Q Hᵀ − β R;   M = H A Hᵀ;   λ0 = tr N / tr M
//!              λ = min(λ_max, max(1, λ0))          (λ = 1 when tr M ≤ 1e-300)
//!              P⁻ = λ A + Q   (λ multiplies F P Fᵀ only, never Q)
//!              EKF update (Joseph form) with (x⁻, P⁻, R)
//! ```
//!
//! γ does not depend on λ (x⁻ does not depend on P), so computing λ in the update is the
//! published order. With λ = 1 the prior is the EKF's bit for bit, so a run in which λ never
//! exceeds 1 equals the EKF exactly. λ of the last update is reported in the filter's
//! [`Extras::fading`](super::Extras::fading).
//!
//! The V recursion has weights ρ/(1+ρ) and 1/(1+ρ): with ρ = 0.95 its memory is about two
//! samples, as the published formula implies. Defaults: ρ = 0.95, β = 1 (the told R is
//! already larger than the truth here; published codes use 4.5–20), λ_max = 1e4 (a numerical
//! guard, not in the paper).
//!
//! ## Reference
//! D. H. Zhou and P. M. Frank, "Strong tracking filtering of nonlinear time-varying stochastic
//! systems with coloured noise: application to parameter estimation and empirical robustness
//! analysis", *International Journal of Control* 65(2), 1996, pp. 295–307.

use super::core::{KalmanCore, cholesky, diagnostics_of, innovation_cov, kalman_state_methods};
use super::process::ProcessModel;
use super::{Estimator, EstimatorConfig, Extras, FilterError, Tuning};
use crate::math::{Mat4, State, Vec2};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// STF tuning (scenario keys `estimator.stf.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StfConfig {
    /// Forgetting factor ρ ∈ (0, 1] of the innovation covariance V.
    pub rho: f64,
    /// Softening factor β > 0 on R in N (≥ 1 in the literature).
    pub beta: f64,
    /// Largest fading factor λ_max ≥ 1.
    pub lambda_max: f64,
}

impl Default for StfConfig {
    /// ρ = 0.95, β = 1, λ_max = 1e4.
    fn default() -> Self {
        Self { rho: 0.95, beta: 1.0, lambda_max: 1e4 }
    }
}

impl Tuning for StfConfig {
    /// Checks ρ ∈ (0, 1], β > 0 finite, λ_max ≥ 1 finite.
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.stf.<name>` and the range.
    fn validate(&self) -> crate::Result<()> {
        let bad = |key: &str, v: f64, range: &str| {
            crate::Error::scenario(
                format!("estimator.stf.{key}"),
                format!("{} is not allowed: {key} must be {range}", crate::scenario::number(v)),
            )
        };
        if !(self.rho > 0.0 && self.rho <= 1.0) {
            return Err(bad("rho", self.rho, "in (0, 1]"));
        }
        if !(self.beta > 0.0 && self.beta.is_finite()) {
            return Err(bad("beta", self.beta, "a finite number > 0"));
        }
        if !(self.lambda_max >= 1.0 && self.lambda_max.is_finite()) {
            return Err(bad("lambda_max", self.lambda_max, "a finite number >= 1"));
        }
        Ok(())
    }
}

/// The strong tracking filter.
#[derive(Debug, Clone, Copy)]
pub struct Stf {
    model: ProcessModel,
    q: Mat4,
    r: State,
    cfg: StfConfig,
    core: KalmanCore<4>,
    /// A = F P⁺ Fᵀ of the last predict.
    a: Mat4,
    /// V (top-left `v_m`×`v_m` block meaningful).
    v: Mat4,
    /// Dimension of V (0 before the first update).
    v_m: usize,
    /// λ of the last update (1 before any).
    lambda: f64,
}

impl Stf {
    /// A filter with the configuration's process model, Q, R and `tuning` (assumed
    /// validated), started at x̂ = 0, P = 1e-2 I4 until [`Estimator::reset`].
    pub fn new(cfg: &EstimatorConfig, tuning: &StfConfig) -> Self {
        Self {
            model: cfg.process,
            q: Mat4::from_diagonal(&cfg.q),
            r: cfg.r,
            cfg: *tuning,
            core: KalmanCore::new(),
            a: Mat4::zeros(),
            v: Mat4::zeros(),
            v_m: 0,
            lambda: 1.0,
        }
    }

    /// The fading factor λ of the last update.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    fn update_m<const M: usize>(&mut self, y: &State) -> Result<(), FilterError> {
        let inn = self.core.innovation::<M>(&self.r, y)?;
        let gg: SMatrix<f64, M, M> = inn.nu * inn.nu.transpose();
        let v: SMatrix<f64, M, M> = if self.v_m == M {
            let rho = self.cfg.rho;
            (self.v.fixed_view::<M, M>(0, 0) * rho + gg) / (1.0 + rho)
        } else {
            gg
        };
        let tr_n = v.trace()
            - (0..M).map(|i| self.q[(i, i)]).sum::<f64>()
            - self.cfg.beta * (0..M).map(|i| self.r[i]).sum::<f64>();
        let tr_m = (0..M).map(|i| self.a[(i, i)]).sum::<f64>();
        let lambda = if tr_m > 1e-300 { (tr_n / tr_m).max(1.0).min(self.cfg.lambda_max) } else { 1.0 };
        if !lambda.is_finite() {
            return Err(FilterError::NonFinite);
        }
        if lambda > 1.0 {
            let x = self.core.x;
            self.core.set_prior(x, &(self.a * lambda + self.q))?;
            let p = self.core.p;
            let chol = cholesky(innovation_cov::<4, M>(&p, &self.r))
                .ok_or(FilterError::InnovationNotPositiveDefinite)?;
            self.core.joseph::<M>(&p, &self.r, &inn.nu, &chol)?;
        } else {
            let p = self.core.p;
            self.core.joseph::<M>(&p, &self.r, &inn.nu, &inn.chol)?;
        }
        self.v = Mat4::zeros();
        self.v.fixed_view_mut::<M, M>(0, 0).copy_from(&v);
        self.v_m = M;
        self.lambda = lambda;
        self.core.diag = diagnostics_of(&inn);
        Ok(())
    }
}

impl Estimator for Stf {
    fn reset(&mut self, x0: &[f64], p0: nalgebra::DMatrixView<'_, f64>) {
        let (x0, p0) = (&super::state_of(x0), &super::mat4_of(p0));
        self.core.reset(x0, p0);
        self.a = Mat4::zeros();
        self.v = Mat4::zeros();
        self.v_m = 0;
        self.lambda = 1.0;
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let u = &Vec2::from_column_slice(&u[..2]);
        if !u.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let (xp, f) = self.model.propagate_over(&self.core.x, u, dt);
        if !xp.iter().chain(f.iter()).all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        // The same product as the EKF's time update, so P⁻ = A + Q is its prior bit for bit.
        self.a = f * self.core.p * f.transpose();
        self.core.set_prior(xp, &(self.a + self.q))
    }

    kalman_state_methods!();

    /// The fading factor λ of the last update.
    fn extras(&self) -> Extras {
        Extras { fading: Some(self.lambda), ..Extras::default() }
    }
}
