//! The unscented Kalman filter with Wan & van der Merwe's scaled sigma points, on the shared
//! [`ProcessModel`](super::ProcessModel) state map f(x, u) (or any [`Propagate`] model: MuJoCo's
//! nominal model for n joints, 2N + 1 sigma points for N = 2n) (its Jacobian is not used) with additive Q and R.
//!
//! ```text
//! sigma points (n = 4):  s² = n + λ = α²(n + κ);  L Lᵀ = P (Cholesky);
//!                        χ₀ = x̂,  χ_j± = x̂ ± s·L_j  (L_j the j-th column of L)
//! weights:               W₀ᵐ = λ/(n + λ),  W₀ᶜ = W₀ᵐ + 1 − α² + β,  W_i = 1/(2(n + λ))
//! predict:               Y_i = f(χ_i, u);  x⁻ = Σ Wᵢᵐ Y_i;  P⁻ = Σ Wᵢᶜ (Y_i − x⁻)(Y_i − x⁻)ᵀ + Q
//! update (g(x) = G x):   ỹ = y − G x⁻;  P_y = G P⁻ Gᵀ + R;  P_xy = P⁻ Gᵀ;
//!                        K = P_xy P_y⁻¹;  x̂ = x⁻ + K ỹ;  P = P⁻ − K P_y Kᵀ
//!                        (computed in Joseph form, (I − K G) P⁻ (I − K G)ᵀ + K R Kᵀ)
//! ```
//!
//! **Defaults** α = 1e-3, β = 2 (optimal for a Gaussian prior), κ = 0: Wan & van der Merwe's
//! recommended values. For n = 4 they give s² = 4e-6 (sigma points 2e-3 standard deviations
//! from the mean), W_i = 1.25e5 and W₀ᵐ = −999 999: the filter samples f very locally (an EKF
//! with a derivative-free linearization plus the second-order mean correction), which suits
//! a 5 ms map that is close to linear over one standard deviation.
//!
//! **Numerics.** Summed as printed, those weights cancel catastrophically. The sums are
//! therefore taken about the central image Y₀: with d_i = Y_i − Y₀ (d₀ = 0), the same
//! formulas read exactly (using Σ Wᵢᵐ = 1 and Σ_{i≥1} W_i = 1 − W₀ᵐ)
//!
//! ```text
//! δ = Σ_{i≥1} W_i d_i;  x⁻ = Y₀ + δ;  P⁻ = Σ_{i≥1} W_i d_i d_iᵀ + (β − α²) δ δᵀ + Q
//! ```
//!
//! in which every weight is positive when β ≥ α² (the defaults), so P⁻ − Q is positive
//! semidefinite by construction. What remains is intrinsic to a small α: δ is a second
//! difference of f with step s·σ, so round-off in f (≈ ε_mach·|f|) reaches the mean amplified
//! by 1/(2s²) = 1.25e5 — about 1e-10 rad per step for |x| ≈ 1 rad (4e-10 relative at worst
//! over 200 steps on the linear arm, in the tests), far below any sensor noise here.
//!
//! **Update.** g is linear, so the unscented transform of g through sigma points redrawn from
//! (x⁻, P⁻) is exact: ŷ = G x⁻, P_yy = G P⁻ Gᵀ + R and P_xy = P⁻ Gᵀ (in exact arithmetic the
//! redrawn points reproduce x⁻ and P⁻, and G maps them linearly). The update is therefore the
//! standard linear one on the sigma-point statistics (x⁻, P⁻), computed with the EKF's
//! building blocks (Cholesky solves, Joseph form, symmetrized), so on a linear process model
//! — where the unscented transform is exact too — the UKF is the Kalman filter.
//!
//! A P without a Cholesky factor (no sigma points) is [`FilterError::CovarianceNotPositiveDefinite`].
//! Everything is statically sized: predict and update touch no heap.
//!
//! ## Reference
//! E. A. Wan and R. van der Merwe, "The unscented Kalman filter for nonlinear estimation",
//! Proc. IEEE Adaptive Systems for Signal Processing, Communications, and Control Symposium
//! (AS-SPCC), 2000, pp. 153–158. S. J. Julier, "The scaled unscented transformation",
//! Proc. American Control Conference, 2002, pp. 4555–4559.

use super::core::{Factor, Innovation, KalmanCore, cholesky};
use super::kalman::{Kalman, UpdateRule};
use super::process::Propagate;
use super::{EstimatorConfig, FilterError, Tuning};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// State dimension n.
const TWO_LINK_N: f64 = 4.0;

/// UKF tuning (scenario keys `estimator.ukf.*`). Defaults: Wan & van der Merwe's α = 1e-3,
/// β = 2, κ = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UkfConfig {
    /// Spread α ∈ (0, 1] of the sigma points (s² = α²(n + κ)).
    pub alpha: f64,
    /// Prior-distribution parameter β ≥ 0 (2 is optimal for a Gaussian): the weight of the
    /// mean shift in P⁻ is β − α².
    pub beta: f64,
    /// Secondary scaling κ > −4 (so that n + κ > 0).
    pub kappa: f64,
}

impl Default for UkfConfig {
    /// α = 1e-3, β = 2, κ = 0.
    fn default() -> Self {
        Self { alpha: 1e-3, beta: 2.0, kappa: 0.0 }
    }
}

impl Tuning for UkfConfig {
    /// Checks α ∈ (0, 1], β ≥ 0 finite, κ > −4 finite.
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.ukf.<name>` and the range.
    fn validate(&self) -> crate::Result<()> {
        let bad = |key: &str, v: f64, range: &str| {
            crate::Error::scenario(
                format!("estimator.ukf.{key}"),
                format!("{} is not allowed: {key} must be {range}", crate::format::number(v)),
            )
        };
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("alpha", self.alpha, "in (0, 1]"));
        }
        if !(self.beta >= 0.0 && self.beta.is_finite()) {
            return Err(bad("beta", self.beta, "a finite number >= 0"));
        }
        if !(self.kappa > -TWO_LINK_N && self.kappa.is_finite()) {
            return Err(bad("kappa", self.kappa, "a finite number > -4 (n + kappa > 0)"));
        }
        Ok(())
    }
}

impl UkfConfig {
    /// s² = n + λ = α²(n + κ) for the state dimension n = `n`.
    #[inline(always)]
    fn spread_sq_n(&self, n: f64) -> f64 {
        self.alpha * self.alpha * (n + self.kappa)
    }

    /// Checks κ > −n for a state of dimension `n` (what [`Tuning::validate`] checks at n = 4).
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming `estimator.ukf.kappa`.
    pub fn validate_for(&self, n: usize) -> crate::Result<()> {
        self.validate()?;
        if self.kappa <= -(n as f64) {
            return Err(crate::Error::scenario(
                "estimator.ukf.kappa",
                format!(
                    "{} is not allowed: kappa must be a finite number > -{n} (n + kappa > 0, n = {n} states)",
                    crate::format::number(self.kappa)
                ),
            ));
        }
        Ok(())
    }
}

/// Unscented time update about the central image (see the module docs), for a state of any
/// dimension N with 2N + 1 sigma points: x⁻ = Y₀ + δ, P⁻ = Σ_{i≥1} W_i d_i d_iᵀ + (β − α²) δδᵀ + Q
/// (the core symmetrizes, checks and factors it), each point stepped by `step` (x⁺ = f(χ, u)
/// over the period). Written once: the analytic two-link model steps its points with its
/// parameters' form tested once, MuJoCo's nominal model with one `mj_step` each
/// ([`Propagate::unscented`](super::Propagate::unscented)).
///
/// # Errors
/// [`FilterError::NonFinite`] on a non-finite torque `u`.
#[inline(always)]
pub(crate) fn unscented_predict<const N: usize>(
    cfg: &UkfConfig,
    x: &SVector<f64, N>,
    factor: &Factor<N>,
    q: &SMatrix<f64, N, N>,
    u: &[f64],
    mut step: impl FnMut(&SVector<f64, N>) -> SVector<f64, N>,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), FilterError> {
    if !u.iter().all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let s2 = cfg.spread_sq_n(N as f64);
    let s = s2.sqrt();
    let l = factor.l();
    let y0 = step(x);
    let mut sum_d = SVector::<f64, N>::zeros();
    let mut sum_dd = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let dx = l.column(j) * s;
        for chi in [x + dx, x - dx] {
            let d = step(&chi) - y0;
            sum_d += d;
            sum_dd += d * d.transpose();
        }
    }
    let w = 1.0 / (2.0 * s2);
    let delta = sum_d * w;
    let xp = y0 + delta;
    let pp = sum_dd * w + delta * delta.transpose() * (cfg.beta - cfg.alpha * cfg.alpha) + q;
    Ok((xp, pp))
}

/// The UKF's rule: the unscented time update, drawing its sigma points from the factor of P
/// the core kept from its positive-definiteness check, and the linear Kalman update on the
/// sigma-point statistics (the EKF's, [`KalmanCore::kalman_update`]).
#[derive(Debug, Clone, Copy)]
pub struct UkfRule {
    cfg: UkfConfig,
}

/// The unscented Kalman filter (scaled sigma points, additive noise, linear measurement).
pub type Ukf = Kalman<UkfRule>;

impl Ukf {
    /// A filter with the configuration's process model, Q = diag(`cfg.q`), R = diag(first m
    /// entries of `cfg.r`) and tuning `tuning` (assumed validated), started at x̂ = 0,
    /// P = 1e-2 I4 until [`Estimator::reset`](super::Estimator::reset) is called.
    pub fn new(cfg: &EstimatorConfig, tuning: &UkfConfig) -> Self {
        Self::with_rule(cfg, UkfRule::new(*tuning))
    }

    /// The tuning in force.
    pub fn config(&self) -> &UkfConfig {
        &self.rule().cfg
    }
}

impl UkfRule {
    /// The rule with tuning `cfg` (assumed validated).
    pub fn new(cfg: UkfConfig) -> Self {
        Self { cfg }
    }
}

impl<const N: usize, P: Propagate<N>> UpdateRule<N, P> for UkfRule {
    #[inline(always)]
    fn predict(&mut self, core: &mut KalmanCore<N, P>, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let factor = match core.factor {
            Some(f) => f,
            None => {
                if !core.x.iter().all(|v| v.is_finite()) {
                    return Err(FilterError::NonFinite);
                }
                cholesky(core.p).ok_or(FilterError::CovarianceNotPositiveDefinite)?
            }
        };
        let q = core.process_noise(dt);
        let (x, p) = core.model.unscented(&self.cfg, &core.x, &factor, &q, u, dt)?;
        core.set_prior(x, &p)
    }

    #[inline(always)]
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<N, P>,
        y: &SVector<f64, N>,
    ) -> Result<Innovation<M>, FilterError> {
        core.kalman_update::<M>(y)
    }
}
