//! Interacting multiple model (IMM) estimator over a bank of Kalman-type filters of one type
//! (EKFs by default, UKFs with `mode = "ukf"`) that differ only in the payload m2, computed in exactly the order of FilterPy's `IMMEstimator`
//! (`filterpy/kalman/IMM.py`, v1.4.5 = PyPI filterpy 2.0.0), so a user can replay it there.
//!
//! Markov matrix: M_ii = p_stay, M_ij = (1 − p_stay)/(N − 1); rows are "from", columns "to"
//! (c̄_j = Σ_i μ_i M_ij — what FilterPy's code computes; its docstring states the transpose).
//!
//! ```text
//! reset:    every filter j: (x̂0, P0);  μ = μ0/Σμ0 (uniform);  mixing(μ);  combine(μ)
//! mixing:   c̄_j = Σ_i μ_i M_ij;  ω_ij = M_ij μ_i / c̄_j
//! predict:  x0_j = Σ_i ω_ij x_i;  P0_j = Σ_i ω_ij [(x_i − x0_j)(x_i − x0_j)ᵀ + P_i]   (all j first)
//!           filter j ← (x0_j, P0_j), its predict (EKF or UKF) with its own model (m2_j), same u
//!           combine(μ)                     ← the previous posterior μ, not c̄ (FilterPy's order)
//! update:   filter j: its update (Joseph); L_j = N(ν_j; 0, S_j) with S_j = H P⁻_j Hᵀ + R,
//!           floored at 2.2250738585072014e−308 (f64::MIN_POSITIVE) when it underflows to 0
//!           μ_j = c̄_j L_j / Σ_l c̄_l L_l;  mixing(μ);  combine(μ)
//! combine:  x = Σ_j μ_j x_j;  P = Σ_j μ_j [(x_j − x)(x_j − x)ᵀ + P_j]   (never fed back)
//! ```
//!
//! A dropout skips the update: μ, c̄ and ω stay as they are. The reported estimate and
//! covariance are the combined ones; the payload estimate m̂2 = Σ_j μ_j m2_j; the mode
//! probabilities μ1…μN go to the trace. The bank has no single innovation: the diagnostics
//! report ν = y − H x_prior and P_y = H P_prior Hᵀ + R of the combined prior (a design choice).
//! Defaults: m2 ∈ {1.0, 1.5, 2.0} kg, p_stay = 0.98, μ0 uniform. p_stay < 1 keeps every mode's
//! probability above about (1 − p_stay)/(N − 1) after mixing, so no mode is locked out and no
//! 0/0 can occur.
//!
//! ## References
//! H. A. P. Blom and Y. Bar-Shalom, "The interacting multiple model algorithm for systems with
//! Markovian switching coefficients", *IEEE Trans. Automatic Control* 33(8), 1988,
//! pp. 780–783. R. Labbe, FilterPy, `filterpy.kalman.IMMEstimator`.

use super::core::{cholesky, innovation, quadratic_form, record_diagnostics};
use super::kalman::{Kalman, UpdateRule};
use super::{
    Diagnostics, Ekf, Estimator, EstimatorConfig, Extras, FilterError, MAX_MODES, Measurement, Tuning, Ukf,
};
use crate::math::{Mat4, State, Vec2};
use serde::{Deserialize, Serialize};

/// A list of at most [`MAX_MODES`] payload values, kg (a TOML array in the scenario).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct ModeList {
    vals: [f64; MAX_MODES],
    n: usize,
}

impl ModeList {
    /// The values as a slice.
    pub fn as_slice(&self) -> &[f64] {
        &self.vals[..self.n]
    }
}

impl TryFrom<Vec<f64>> for ModeList {
    type Error = String;
    fn try_from(v: Vec<f64>) -> Result<Self, String> {
        if v.len() > MAX_MODES {
            return Err(format!("{} values: at most {MAX_MODES} modes", v.len()));
        }
        let mut vals = [0.0; MAX_MODES];
        vals[..v.len()].copy_from_slice(&v);
        Ok(Self { vals, n: v.len() })
    }
}

impl From<ModeList> for Vec<f64> {
    fn from(m: ModeList) -> Self {
        m.as_slice().to_vec()
    }
}

/// The filter every mode of an IMM bank runs (`[estimator.imm] mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImmModeKind {
    /// The EKF ([`Ekf`]; the default).
    #[default]
    Ekf,
    /// The UKF ([`Ukf`], with `[estimator.ukf]`'s tuning).
    Ukf,
}

/// IMM tuning (scenario keys `estimator.imm.*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImmConfig {
    /// The bank's payload values m2_j, kg (absolute, 2…8 of them).
    pub m2: ModeList,
    /// Probability p_stay ∈ (0, 1) of staying in a mode per period.
    pub p_stay: f64,
    /// The filter each mode runs.
    pub mode: ImmModeKind,
}

impl Default for ImmConfig {
    /// m2 ∈ {1.0, 1.5, 2.0}, p_stay = 0.98, EKF modes: [`ImmConfig::for_nominal_mass`] at
    /// Table I's m2 = 1 kg.
    fn default() -> Self {
        Self::for_nominal_mass(1.0)
    }
}

impl ImmConfig {
    /// The defaults for a nominal model whose payload body weighs `m` kg: the bank
    /// {m, m + 0.5, m + 1} kg (no payload, half a kilogram, one), p_stay = 0.98, EKF modes.
    pub fn for_nominal_mass(m: f64) -> Self {
        let mut vals = [0.0; MAX_MODES];
        vals[..3].copy_from_slice(&[m, m + 0.5, m + 1.0]);
        Self { m2: ModeList { vals, n: 3 }, p_stay: 0.98, mode: ImmModeKind::Ekf }
    }
}

impl Tuning for ImmConfig {
    /// Checks 2…8 payload values, each finite and ≥ 0 (0 kg: a massless end-effector body),
    /// and p_stay ∈ (0, 1).
    ///
    /// # Errors
    /// A [`crate::Error::Scenario`] naming the key `estimator.imm.<name>`.
    fn validate(&self) -> crate::Result<()> {
        if self.m2.n < 2 {
            return Err(crate::Error::scenario(
                "estimator.imm.m2",
                format!(
                    "{} is not allowed: the bank needs 2 to {MAX_MODES} payload values",
                    crate::format::count(self.m2.n, "value")
                ),
            ));
        }
        if let Some(v) = self.m2.as_slice().iter().find(|v| !(**v >= 0.0 && v.is_finite())) {
            return Err(crate::Error::scenario(
                "estimator.imm.m2",
                format!(
                    "{} is not allowed: every payload must be a finite number >= 0 kg",
                    crate::format::number(*v)
                ),
            ));
        }
        if !(self.p_stay > 0.0 && self.p_stay < 1.0) {
            return Err(crate::Error::scenario(
                "estimator.imm.p_stay",
                format!("{} is not allowed: p_stay must be in (0, 1)", self.p_stay),
            ));
        }
        Ok(())
    }
}

/// The IMM bank over payload values, each mode a Kalman-type filter of type `M` (the EKF by
/// default; modes differ only in their process model's m2).
#[derive(Debug, Clone, Copy)]
pub struct Imm<M = Ekf> {
    m2: [f64; MAX_MODES],
    n: usize,
    r: State,
    /// Markov matrix M (row = from).
    trans: [[f64; MAX_MODES]; MAX_MODES],
    modes: [M; MAX_MODES],
    mu: [f64; MAX_MODES],
    cbar: [f64; MAX_MODES],
    omega: [[f64; MAX_MODES]; MAX_MODES],
    likelihood: [f64; MAX_MODES],
    x: State,
    p: Mat4,
    diag: Diagnostics,
}

impl Imm {
    /// A bank of EKFs ([`Imm::with_modes`] with [`Ekf::new`]) with the configuration's process
    /// model (m2 replaced per mode), Q, R and `tuning` (assumed validated), started at
    /// x̂ = 0, P = 1e-2 I4 until [`Estimator::reset`]. `tuning.mode` is not read: [`imm`]
    /// builds the bank it names.
    pub fn new(cfg: &EstimatorConfig, tuning: &ImmConfig) -> Self {
        Self::with_modes(cfg, tuning, Ekf::new)
    }
}

/// The IMM bank `tuning.mode` names: EKF modes ([`Imm`]) or UKF modes (`Imm<Ukf>`, each at
/// the UKF's default tuning).
pub fn imm(cfg: &EstimatorConfig, tuning: &ImmConfig) -> Box<dyn Estimator> {
    match tuning.mode {
        ImmModeKind::Ekf => Box::new(Imm::new(cfg, tuning)),
        ImmModeKind::Ukf => {
            Box::new(Imm::<Ukf>::with_modes(cfg, tuning, |c| Ukf::new(c, &super::UkfConfig::default())))
        }
    }
}

impl<U: UpdateRule<4>> Imm<Kalman<U>> {
    /// A bank whose mode j is `mode(cfg_j)`, with `cfg_j` the configuration with the process
    /// model's m2 replaced by `tuning.m2[j]` (`tuning` assumed validated), started at
    /// x̂ = 0, P = 1e-2 I4 until [`Estimator::reset`].
    pub fn with_modes(
        cfg: &EstimatorConfig,
        tuning: &ImmConfig,
        mode: impl Fn(&EstimatorConfig) -> Kalman<U>,
    ) -> Self {
        let n = tuning.m2.n.clamp(1, MAX_MODES);
        let mut m2 = [0.0; MAX_MODES];
        let modes = std::array::from_fn(|j| {
            let mut c = *cfg;
            if let Some(v) = tuning.m2.as_slice().get(j).filter(|_| j < n) {
                c.process.params.m2 = *v;
                m2[j] = *v;
            }
            mode(&c)
        });
        let mut trans = [[0.0; MAX_MODES]; MAX_MODES];
        let off = if n > 1 { (1.0 - tuning.p_stay) / (n - 1) as f64 } else { 0.0 };
        for (i, row) in trans.iter_mut().enumerate().take(n) {
            for (j, v) in row.iter_mut().enumerate().take(n) {
                *v = if i == j { tuning.p_stay } else { off };
            }
        }
        let mut f = Self {
            m2,
            n,
            r: cfg.r,
            trans,
            modes,
            mu: [0.0; MAX_MODES],
            cbar: [0.0; MAX_MODES],
            omega: [[0.0; MAX_MODES]; MAX_MODES],
            likelihood: [0.0; MAX_MODES],
            x: State::zeros(),
            p: Mat4::identity() * 1e-2,
            diag: Diagnostics::NONE,
        };
        f.reset(State::zeros().as_slice(), super::view4(&(Mat4::identity() * 1e-2)));
        f
    }

    /// Mode probabilities μ (first N entries).
    pub fn mode_probabilities(&self) -> &[f64] {
        &self.mu[..self.n]
    }

    /// The last likelihoods L_j (first N entries).
    pub fn likelihoods(&self) -> &[f64] {
        &self.likelihood[..self.n]
    }

    /// The modes' filters (first N entries).
    pub fn modes(&self) -> &[Kalman<U>] {
        &self.modes[..self.n]
    }

    /// FilterPy's `_compute_mixing_probabilities`.
    fn mixing(&mut self) {
        let n = self.n;
        for j in 0..n {
            let mut c = 0.0;
            for i in 0..n {
                c += self.mu[i] * self.trans[i][j];
            }
            self.cbar[j] = c;
        }
        for i in 0..n {
            for j in 0..n {
                self.omega[i][j] = (self.trans[i][j] * self.mu[i]) / self.cbar[j];
            }
        }
    }

    /// FilterPy's `_compute_state_estimate` (weights μ).
    fn combine(&mut self) -> Result<(), FilterError> {
        let mut x = State::zeros();
        for j in 0..self.n {
            x += self.modes[j].core().x() * self.mu[j];
        }
        let mut p = Mat4::zeros();
        for j in 0..self.n {
            let c = self.modes[j].core();
            let y = c.x() - x;
            p += (y * y.transpose() + c.p()) * self.mu[j];
        }
        if !x.iter().chain(p.iter()).all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    #[allow(clippy::needless_range_loop, reason = "j indexes the modes' filters and four arrays")]
    fn update_m<const M: usize>(&mut self, y: &State) -> Result<(), FilterError> {
        // Diagnostics of the combined prior.
        let inn0 = innovation::<4, M>(&self.x, &self.p, &self.r, y)?;
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        let mut loglike = [0.0; MAX_MODES];
        for j in 0..self.n {
            let inn = self.modes[j].update_arm::<M>(y)?;
            let l = inn.chol.l_dirty();
            let logdet: f64 = (0..M).map(|i| l[(i, i)].ln()).sum::<f64>() * 2.0;
            loglike[j] = -0.5 * (M as f64 * ln2pi + logdet + inn.nis);
            let like = loglike[j].exp();
            self.likelihood[j] = if like == 0.0 { f64::MIN_POSITIVE } else { like };
        }
        let mut sum = 0.0;
        for j in 0..self.n {
            self.mu[j] = self.cbar[j] * self.likelihood[j];
            sum += self.mu[j];
        }
        if !(sum >= f64::MIN_POSITIVE && sum.is_finite()) {
            // Every c̄_j L_j underflowed (a reading far outside every mode's innovation
            // covariance): normalise in the log domain, relative to the largest log-likelihood.
            let top = loglike[..self.n].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            sum = 0.0;
            for ((mu, cbar), ll) in self.mu.iter_mut().zip(&self.cbar).zip(&loglike).take(self.n) {
                *mu = cbar * (ll - top).exp();
                sum += *mu;
            }
        }
        for j in 0..self.n {
            self.mu[j] /= sum;
        }
        if !self.mu[..self.n].iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.mixing();
        self.combine()?;
        record_diagnostics(&mut self.diag, &inn0);
        Ok(())
    }
}

impl<U: UpdateRule<4>> Estimator for Imm<Kalman<U>> {
    fn reset(&mut self, x0: &[f64], p0: nalgebra::DMatrixView<'_, f64>) {
        for f in self.modes.iter_mut().take(self.n) {
            f.reset(x0, p0);
        }
        let w = 1.0 / self.n as f64;
        let mut sum = 0.0;
        for j in 0..self.n {
            self.mu[j] = w;
            sum += w;
        }
        for j in 0..self.n {
            self.mu[j] /= sum;
        }
        self.likelihood = [0.0; MAX_MODES];
        self.mixing();
        let _ = self.combine();
        self.diag = Diagnostics::NONE;
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let u = &Vec2::from_column_slice(&u[..2]);
        let n = self.n;
        let mut xs = [State::zeros(); MAX_MODES];
        let mut ps = [Mat4::zeros(); MAX_MODES];
        for j in 0..n {
            let mut x = State::zeros();
            for i in 0..n {
                x += self.modes[i].core().x() * self.omega[i][j];
            }
            let mut p = Mat4::zeros();
            for i in 0..n {
                let c = self.modes[i].core();
                let y = c.x() - x;
                p += (y * y.transpose() + c.p()) * self.omega[i][j];
            }
            xs[j] = x;
            ps[j] = p;
        }
        for j in 0..n {
            self.modes[j].mix_in(&xs[j], &ps[j]);
            self.modes[j].predict_arm(u, dt)?;
        }
        self.combine()
    }

    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        let y = z.padded::<4>();
        match z.dim_for_arm(4) {
            Some(4) => self.update_m::<4>(&y),
            Some(2) => self.update_m::<2>(&y),
            _ => Err(FilterError::NonFinite),
        }
    }

    fn estimate(&self) -> &[f64] {
        self.x.as_slice()
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        Some(super::view4(&self.p))
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn nees(&self, e: &[f64]) -> Option<f64> {
        cholesky(self.p).map(|f| quadratic_form(f.l_dirty(), &super::state_of(e)))
    }

    fn extras(&self) -> Extras {
        let mut mu = [0.0; MAX_MODES];
        mu[..self.n].copy_from_slice(&self.mu[..self.n]);
        let m2_hat = (0..self.n).map(|j| self.mu[j] * self.m2[j]).sum();
        Extras { m2_hat: Some(m2_hat), mu, n_modes: self.n, ..Extras::default() }
    }
}
