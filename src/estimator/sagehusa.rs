//! The Sage–Husa adaptive EKF: the EKF with its measurement-noise covariance R estimated
//! online from the innovations, with a fading memory of factor b.
//!
//! At the k-th update (k = 0, 1, …), with the EKF prior (x⁻, P⁻) and innovation ỹ = y − G x⁻:
//!
//! ```text
//! d_k = (1 − b)/(1 − b^{k+1})                     (d_0 = 1; b = 1 gives d_k = 1/(k + 1))
//! R̂_k = (1 − d_k) R̂_{k−1} + d_k (ỹ ỹᵀ − G P⁻ Gᵀ)  (R̂_{−1} = the configured R)
//! P_y = G P⁻ Gᵀ + R̂_k;  K = P⁻ Gᵀ P_y⁻¹;  x̂ = x⁻ + K ỹ;  P = (I − K G) P⁻ (I − K G)ᵀ + K R̂_k Kᵀ
//! ```
//!
//! The weights d_k make R̂_k the exponentially weighted average Σ_j d_k b^{k−j} (ỹ_j ỹ_jᵀ −
//! G P⁻_j Gᵀ), normalized so the weights sum to 1 at every k; E[ỹỹᵀ] = G P⁻ Gᵀ + R for a
//! consistent filter, so each term is an unbiased sample of R. Since d_0 = 1, the configured
//! R carries no weight once a variance has been accepted; until then it is the fallback.
//!
//! **Diagonal R.** The benchmark's sensor noise is independent per channel and R is diagonal
//! everywhere in the filters, so only the diagonal of the recursion is kept:
//! r̂_i ← (1 − d_k) r̂_i + d_k (ỹ_i² − (P⁻)_ii) for i < m (the other entries are not touched).
//!
//! **Safeguard.** The term ỹỹᵀ − G P⁻ Gᵀ is not positive semidefinite, so R̂_k can lose
//! positive definiteness. For a diagonal R that means a variance ≤ 0 (or non-finite); such a
//! component keeps its previous value R̂_{k−1,ii} (the standard fallback to the previous R,
//! applied per variance since they are independent). R̂ therefore stays positive definite.
//!
//! The diagnostics report the innovation statistics *before* the reading is used,
//! P_y⁻ = G P⁻ Gᵀ + R̂_{k−1} and its NIS, so that the NIS is not fitted to the innovation
//! it normalizes. Q is not adapted (Sage & Husa's Q recursion is left out: it loses positive
//! definiteness far more easily, and the benchmark's Q is a design choice). No heap.
//!
//! ## Reference
//! A. P. Sage and G. W. Husa, "Adaptive filtering with unknown prior statistics", *Proc. Joint
//! Automatic Control Conference*, 1969, pp. 760–769.

use super::core::{KalmanCore, cholesky, diagnostics_of, innovation_cov, kalman_state_methods};
use super::process::ProcessModel;
use super::{Estimator, EstimatorConfig, FilterError, Tuning};
use crate::math::{Mat4, State, Vec2};
use serde::{Deserialize, Serialize};

/// Sage–Husa tuning (scenario keys `estimator.sagehusa.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SageHusaConfig {
    /// Fading factor b ∈ (0, 1]: the effective memory is about 1/(1 − b) readings.
    pub b: f64,
}

impl Default for SageHusaConfig {
    /// b = 0.97 (a memory of about 33 readings).
    fn default() -> Self {
        Self { b: 0.97 }
    }
}

impl Tuning for SageHusaConfig {
    /// Checks b ∈ (0, 1].
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.sagehusa.b` and the range.
    fn validate(&self) -> crate::Result<()> {
        if !(self.b > 0.0 && self.b <= 1.0) {
            return Err(crate::Error::scenario(
                "estimator.sagehusa.b",
                format!("{} is not allowed: b must be in (0, 1]", self.b),
            ));
        }
        Ok(())
    }
}

/// The Sage–Husa adaptive EKF (R estimated online).
#[derive(Debug, Clone, Copy)]
pub struct SageHusa {
    model: ProcessModel,
    q: Mat4,
    /// The configured R (diagonal), R̂_{−1}.
    r0: State,
    /// The current estimate R̂ (diagonal).
    r: State,
    cfg: SageHusaConfig,
    /// Updates made since the last reset: the k of the next update.
    k: u64,
    /// b^{k+1} for the next update.
    b_pow: f64,
    core: KalmanCore<4>,
}

impl SageHusa {
    /// A filter with the configuration's process model, Q = diag(`cfg.q`), initial R̂ =
    /// diag(first m entries of `cfg.r`) and tuning `tuning` (assumed validated), started
    /// at x̂ = 0, P = 1e-2 I4 until [`Estimator::reset`] is called.
    pub fn new(cfg: &EstimatorConfig, tuning: &SageHusaConfig) -> Self {
        Self {
            model: cfg.process,
            q: Mat4::from_diagonal(&cfg.q),
            r0: cfg.r,
            r: cfg.r,
            cfg: *tuning,
            k: 0,
            b_pow: tuning.b,
            core: KalmanCore::new(),
        }
    }

    /// The tuning in force.
    pub fn config(&self) -> &SageHusaConfig {
        &self.cfg
    }

    /// The current estimate of R's diagonal (the configured R before any update; only the
    /// first m entries adapt).
    pub fn r_estimate(&self) -> &State {
        &self.r
    }

    /// The fading weight d_k of the next update.
    fn next_weight(&self) -> f64 {
        let b = self.cfg.b;
        if b < 1.0 { (1.0 - b) / (1.0 - self.b_pow) } else { 1.0 / (self.k as f64 + 1.0) }
    }

    fn update_m<const M: usize>(&mut self, y: &State) -> Result<(), FilterError> {
        let inn = self.core.innovation::<M>(&self.r, y)?;
        let p_prior = self.core.p;
        let d = self.next_weight();
        let mut r = self.r;
        for i in 0..M {
            let candidate = (1.0 - d) * self.r[i] + d * (inn.nu[i] * inn.nu[i] - p_prior[(i, i)]);
            if candidate > 0.0 && candidate.is_finite() {
                r[i] = candidate;
            }
        }
        let chol = cholesky(innovation_cov::<4, M>(&p_prior, &r))
            .ok_or(FilterError::InnovationNotPositiveDefinite)?;
        self.core.joseph::<M>(&p_prior, &r, &inn.nu, &chol)?;
        self.r = r;
        self.k += 1;
        self.b_pow *= self.cfg.b;
        self.core.diag = diagnostics_of(&inn);
        Ok(())
    }
}

impl Estimator for SageHusa {
    fn reset(&mut self, x0: &[f64], p0: nalgebra::DMatrixView<'_, f64>) {
        let (x0, p0) = (&super::state_of(x0), &super::mat4_of(p0));
        self.core.reset(x0, p0);
        self.r = self.r0;
        self.k = 0;
        self.b_pow = self.cfg.b;
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let u = &Vec2::from_column_slice(&u[..2]);
        self.model.ekf_predict(&mut self.core, &self.q, u, dt)
    }

    kalman_state_methods!();
}
