//! The Kalman core every Kalman-type filter here is built on: one place that owns the state
//! x̂ and covariance P of any dimension N, the Cholesky factor of P (the by-product of its
//! positive-definiteness check, reused for the NEES and, by the UKF, for its sigma points),
//! the diagnostics of the last update, the EKF time update and the Joseph-form measurement
//! update.
//!
//! The state's first four entries are always the arm's (q1, q2, q̇1, q̇2); filters that
//! augment it (a disturbance d̂, a payload m̂2) append their entries after those, and the
//! harness scores the (q, q̇) marginal: the top-left 4×4 block of P, whose Cholesky factor is
//! the top-left block of P's. The measurement is linear and reads the first m entries,
//! g(x) = H x with H = [I_m 0] (m = 4 in [`MeasureMode::Full`](super::MeasureMode::Full), 2 in
//! position mode), whatever N is. Everything is sized by const generics (N, and m = `M`):
//! nalgebra static matrices, no heap.
//!
//! Numerics: P is kept exactly symmetric ((A + Aᵀ)/2 after every step), gains come from
//! Cholesky solves (no explicit inverse), the update is in Joseph form
//! P = (I − K H) Ξ (I − K H)ᵀ + K R Kᵀ, and any non-finite value or loss of positive
//! definiteness is a typed [`FilterError`], never a panic and never a NaN carried on.

use super::{Diagnostics, FilterError};
use crate::math::{Mat4, State};
use nalgebra::{Cholesky, Const, SMatrix, SVector};

/// Cholesky factor of an N×N covariance.
pub(crate) type Factor<const N: usize> = Cholesky<f64, Const<N>>;

/// The innovation of one reading and its predicted statistics, for measurement dimension `M`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Innovation<const M: usize> {
    /// ν = y − H x⁻ (rad, rad/s).
    pub(crate) nu: SVector<f64, M>,
    /// P_y = H Ξ Hᵀ + R (for the EKF and the AREKF's test: Ξ = P⁻).
    pub(crate) py: SMatrix<f64, M, M>,
    /// Cholesky factor of `py`.
    pub(crate) chol: Cholesky<f64, Const<M>>,
    /// νᵀ P_y⁻¹ ν.
    pub(crate) nis: f64,
}

/// The symmetric part (A + Aᵀ)/2.
#[inline]
pub(crate) fn symmetrize<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (a + a.transpose()) * 0.5
}

/// The diagonal matrix of the first `M` entries of `d`.
#[inline]
pub(crate) fn diag_m<const M: usize>(d: &State) -> SMatrix<f64, M, M> {
    SMatrix::<f64, M, M>::from_diagonal(&d.fixed_rows::<M>(0).into_owned())
}

/// Whether every entry is finite.
#[inline]
pub(crate) fn all_finite<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// vᵀ A⁻¹ v = ‖L⁻¹ v‖² for A = L Lᵀ (only the lower triangle of `l` is read).
#[inline]
pub(crate) fn quadratic_form<const M: usize>(l: &SMatrix<f64, M, M>, v: &SVector<f64, M>) -> f64 {
    l.solve_lower_triangular(v).map_or(f64::NAN, |z| z.norm_squared())
}

/// The Cholesky factor of a symmetric `a` (its lower triangle is read), or None when `a` is
/// not positive definite (or holds a NaN).
#[inline]
pub(crate) fn cholesky<const N: usize>(a: SMatrix<f64, N, N>) -> Option<Factor<N>> {
    if !all_finite(&a) {
        return None;
    }
    Cholesky::new(a)
}

/// The innovation covariance H Ξ Hᵀ + R for H = [I_M 0] and R = diag(r₁ … r_M).
#[inline]
pub(crate) fn innovation_cov<const N: usize, const M: usize>(
    xi: &SMatrix<f64, N, N>,
    r: &State,
) -> SMatrix<f64, M, M> {
    xi.fixed_view::<M, M>(0, 0).into_owned() + diag_m::<M>(r)
}

/// Innovation ν = y − H x⁻ and its predicted covariance P_y⁻ = H Ξ Hᵀ + R, factorized, with
/// the normalized innovation squared νᵀ (P_y⁻)⁻¹ ν.
///
/// # Errors
/// [`FilterError::NonFinite`] for a non-finite reading,
/// [`FilterError::InnovationNotPositiveDefinite`] when P_y⁻ has no Cholesky factor.
#[inline]
pub(crate) fn innovation<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    xi: &SMatrix<f64, N, N>,
    r: &State,
    y: &State,
) -> Result<Innovation<M>, FilterError> {
    let nu = y.fixed_rows::<M>(0) - x_prior.fixed_rows::<M>(0);
    if !all_finite(&nu) {
        return Err(FilterError::NonFinite);
    }
    let py = innovation_cov::<N, M>(xi, r);
    let chol = cholesky(py).ok_or(FilterError::InnovationNotPositiveDefinite)?;
    let nis = quadratic_form(chol.l_dirty(), &nu);
    if !nis.is_finite() {
        return Err(FilterError::NonFinite);
    }
    Ok(Innovation { nu, py, chol, nis })
}

/// Joseph-form measurement update with prior (x⁻, Ξ), diagonal R = diag(r₁ … r_M), innovation
/// ν and the factor of P_y = H Ξ Hᵀ + R: K = Ξ Hᵀ P_y⁻¹ (a Cholesky solve), x̂ = x⁻ + K ν,
/// P = (I − K H) Ξ (I − K H)ᵀ + K R Kᵀ, symmetrized, with P's factor. With the optimal gain
/// this equals (Ξ⁻¹ + Hᵀ R⁻¹ H)⁻¹ algebraically and stays positive definite numerically.
///
/// # Errors
/// [`FilterError::NonFinite`] on a non-finite result,
/// [`FilterError::CovarianceNotPositiveDefinite`] when the posterior P is not positive definite.
#[inline]
#[allow(clippy::type_complexity)]
pub(crate) fn joseph_update<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    xi: &SMatrix<f64, N, N>,
    r: &State,
    nu: &SVector<f64, M>,
    chol_py: &Cholesky<f64, Const<M>>,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>, Factor<N>), FilterError> {
    joseph_update_r::<N, M>(x_prior, xi, &diag_m::<M>(r), nu, chol_py)
}

/// [`joseph_update`] with a full (symmetric positive definite) measurement covariance `r`.
///
/// # Errors
/// As [`joseph_update`].
#[inline]
#[allow(clippy::type_complexity)]
pub(crate) fn joseph_update_r<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    xi: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    nu: &SVector<f64, M>,
    chol_py: &Cholesky<f64, Const<M>>,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>, Factor<N>), FilterError> {
    // Kᵀ = P_y⁻¹ H Ξ (Ξ and P_y symmetric); H Ξ = the first M rows of Ξ.
    let kt: SMatrix<f64, M, N> = chol_py.solve(&xi.fixed_view::<M, N>(0, 0).into_owned());
    let k: SMatrix<f64, N, M> = kt.transpose();
    let x = x_prior + k * nu;
    let mut ikh = SMatrix::<f64, N, N>::identity();
    {
        let mut block = ikh.fixed_view_mut::<N, M>(0, 0);
        block -= k;
    }
    let p = symmetrize(&(ikh * xi * ikh.transpose() + k * r * kt));
    if !all_finite(&x) || !all_finite(&p) {
        return Err(FilterError::NonFinite);
    }
    let factor = cholesky(p).ok_or(FilterError::CovarianceNotPositiveDefinite)?;
    Ok((x, p, factor))
}

/// Diagnostics of an update with measurement dimension `M`: the innovation and its
/// predicted covariance padded to 4 entries.
#[inline]
pub(crate) fn diagnostics_of<const M: usize>(inn: &Innovation<M>) -> Diagnostics {
    let mut innovation = State::zeros();
    innovation.fixed_rows_mut::<M>(0).copy_from(&inn.nu);
    let mut innovation_cov = Mat4::zeros();
    innovation_cov.fixed_view_mut::<M, M>(0, 0).copy_from(&inn.py);
    Diagnostics { innovation, innovation_cov, nis: Some(inn.nis), m: M }
}

/// Diagnostics before any update: m = 0, no NIS.
pub(crate) fn initial_diagnostics() -> Diagnostics {
    Diagnostics::NONE
}

/// The Kalman state of an N-dimensional filter (N ≥ 4, the first four entries the arm's):
/// x̂, P, P's Cholesky factor when known, the diagnostics of the last update, and copies of
/// the (q, q̇) marginal that the harness reads.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KalmanCore<const N: usize> {
    /// The estimate x̂.
    pub(crate) x: SVector<f64, N>,
    /// Its covariance P (exactly symmetric).
    pub(crate) p: SMatrix<f64, N, N>,
    /// Cholesky factor of `p` (None until a step has checked it).
    pub(crate) factor: Option<Factor<N>>,
    /// Diagnostics of the last update.
    pub(crate) diag: Diagnostics,
    /// x̂'s first four entries.
    xs: State,
    /// P's top-left 4×4 block.
    ps: Mat4,
}

impl<const N: usize> KalmanCore<N> {
    /// A core at x̂ = 0, P = 1e-2 I (the default start, until [`KalmanCore::reset`]).
    pub(crate) fn new() -> Self {
        let mut c = Self {
            x: SVector::zeros(),
            p: SMatrix::identity() * 1e-2,
            factor: None,
            diag: initial_diagnostics(),
            xs: State::zeros(),
            ps: Mat4::zeros(),
        };
        c.sync();
        c
    }

    /// Restarts from x̂ = `x0` and P = `p0` (symmetrized); the factor is unknown until the
    /// next step and the diagnostics are those before any update.
    pub(crate) fn reset(&mut self, x0: &SVector<f64, N>, p0: &SMatrix<f64, N, N>) {
        self.x = *x0;
        self.p = symmetrize(p0);
        self.factor = None;
        self.diag = initial_diagnostics();
        self.sync();
    }

    /// Restarts an augmented core: the arm's (x̂0, P0) in the first four entries, `tail` and
    /// `tail_var` (a diagonal prior covariance, uncorrelated with the arm's) in the rest.
    pub(crate) fn reset_augmented(&mut self, x0: &State, p0: &Mat4, tail: &[f64], tail_var: &[f64]) {
        let mut x = SVector::<f64, N>::zeros();
        let mut p = SMatrix::<f64, N, N>::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(x0);
        p.fixed_view_mut::<4, 4>(0, 0).copy_from(p0);
        for (i, (v, s)) in tail.iter().zip(tail_var).enumerate().take(N.saturating_sub(4)) {
            x[4 + i] = *v;
            p[(4 + i, 4 + i)] = *s;
        }
        self.reset(&x, &p);
    }

    /// Refreshes the (q, q̇) marginal copies after x̂ or P changed.
    #[inline]
    fn sync(&mut self) {
        self.xs = self.x.fixed_rows::<4>(0).into_owned();
        self.ps = self.p.fixed_view::<4, 4>(0, 0).into_owned();
    }

    /// Takes over a state and covariance computed elsewhere, with the factor of `p`.
    #[inline]
    pub(crate) fn set(&mut self, x: SVector<f64, N>, p: SMatrix<f64, N, N>, factor: Factor<N>) {
        self.x = x;
        self.p = p;
        self.factor = Some(factor);
        self.sync();
    }

    /// Checks and factors a prior (x⁻, P⁻) computed elsewhere (P⁻ symmetrized here), then
    /// takes it over.
    ///
    /// # Errors
    /// [`FilterError::NonFinite`] on a non-finite entry,
    /// [`FilterError::CovarianceNotPositiveDefinite`] when P⁻ is not positive definite.
    #[inline]
    pub(crate) fn set_prior(
        &mut self,
        x: SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
    ) -> Result<(), FilterError> {
        let p = symmetrize(p);
        if !all_finite(&x) || !all_finite(&p) {
            return Err(FilterError::NonFinite);
        }
        let factor = cholesky(p).ok_or(FilterError::CovarianceNotPositiveDefinite)?;
        self.set(x, p, factor);
        Ok(())
    }

    /// EKF time update with a propagated state `xp` = f(x̂, u) and Jacobian `f` = ∂f/∂x at x̂:
    /// x⁻ = xp, P⁻ = F P Fᵀ + Q, symmetrized and factored.
    ///
    /// # Errors
    /// [`FilterError::NonFinite`] on a non-finite input or result,
    /// [`FilterError::CovarianceNotPositiveDefinite`] when P⁻ is not positive definite.
    #[inline]
    pub(crate) fn time_update(
        &mut self,
        xp: SVector<f64, N>,
        f: &SMatrix<f64, N, N>,
        q: &SMatrix<f64, N, N>,
    ) -> Result<(), FilterError> {
        if !all_finite(&xp) || !all_finite(f) {
            return Err(FilterError::NonFinite);
        }
        self.set_prior(xp, &(f * self.p * f.transpose() + q))
    }

    /// The innovation of reading `y` against the current prior (Ξ = P⁻) with R = diag(`r`).
    ///
    /// # Errors
    /// As [`innovation`].
    #[inline]
    pub(crate) fn innovation<const M: usize>(
        &self,
        r: &State,
        y: &State,
    ) -> Result<Innovation<M>, FilterError> {
        innovation::<N, M>(&self.x, &self.p, r, y)
    }

    /// Joseph-form update of the current prior x⁻ with prior covariance `xi` (Ξ = P⁻ for the
    /// EKF), R = diag(`r`), and the factor `chol_py` of H Ξ Hᵀ + R; the result replaces x̂, P.
    ///
    /// # Errors
    /// As [`joseph_update`].
    #[inline]
    pub(crate) fn joseph<const M: usize>(
        &mut self,
        xi: &SMatrix<f64, N, N>,
        r: &State,
        nu: &SVector<f64, M>,
        chol_py: &Cholesky<f64, Const<M>>,
    ) -> Result<(), FilterError> {
        let (x, p, factor) = joseph_update::<N, M>(&self.x, xi, r, nu, chol_py)?;
        self.set(x, p, factor);
        Ok(())
    }

    /// The plain EKF measurement update of the current prior with reading `y` and
    /// R = diag(`r`): innovation, Joseph form with the optimal gain, diagnostics (no switch).
    ///
    /// # Errors
    /// As [`innovation`] and [`joseph_update`].
    #[inline]
    pub(crate) fn kalman_update<const M: usize>(&mut self, r: &State, y: &State) -> Result<(), FilterError> {
        let inn = self.innovation::<M>(r, y)?;
        let p = self.p;
        self.joseph::<M>(&p, r, &inn.nu, &inn.chol)?;
        self.diag = diagnostics_of(&inn);
        Ok(())
    }

    /// x̂'s (q, q̇) entries.
    #[inline]
    pub(crate) fn state(&self) -> &State {
        &self.xs
    }

    /// The (q, q̇) marginal of P.
    #[inline]
    pub(crate) fn covariance(&self) -> &Mat4 {
        &self.ps
    }

    /// eᵀ P₄⁻¹ e for an error `e` of the (q, q̇) entries, P₄ the (q, q̇) marginal, from the
    /// stored factor (its top-left block is P₄'s factor) or a fresh one.
    #[inline]
    pub(crate) fn nees(&self, e: &State) -> Option<f64> {
        match &self.factor {
            Some(f) => {
                let l: Mat4 = f.l_dirty().fixed_view::<4, 4>(0, 0).into_owned();
                Some(quadratic_form(&l, e))
            }
            None => cholesky(self.ps).map(|f| quadratic_form(f.l_dirty(), e)),
        }
    }
}

/// The `Estimator` methods that every filter built on a [`KalmanCore`] in the field `core`
/// implements alike, given its `update_m::<M>` for measurement dimension M: `update`
/// (dispatch on the measurement mode), `estimate`, `covariance`, `diagnostics`, `nees`.
macro_rules! kalman_state_methods {
    () => {
        fn update(
            &mut self,
            z: &$crate::estimator::Measurement,
        ) -> Result<(), $crate::estimator::FilterError> {
            match z.mode {
                $crate::estimator::MeasureMode::Full => self.update_m::<4>(&z.y),
                $crate::estimator::MeasureMode::Position => self.update_m::<2>(&z.y),
            }
        }

        fn estimate(&self) -> &[f64] {
            self.core.state().as_slice()
        }

        fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
            Some($crate::estimator::view4(self.core.covariance()))
        }

        fn diagnostics(&self) -> &$crate::estimator::Diagnostics {
            &self.core.diag
        }

        fn nees(&self, e: &[f64]) -> Option<f64> {
            self.core.nees(&$crate::estimator::state_of(e))
        }
    };
}
pub(crate) use kalman_state_methods;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The NEES of an augmented state's (q, q̇) marginal from the top-left block of the full
    /// factor equals the one from a fresh factor of the marginal.
    #[test]
    fn marginal_nees_from_the_leading_factor_block() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..100 {
            let b = SMatrix::<f64, 7, 7>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let p = b * b.transpose() + SMatrix::<f64, 7, 7>::identity() * 1e-2;
            let mut core = KalmanCore::<7>::new();
            core.set(SVector::zeros(), p, cholesky(p).unwrap());
            let e = State::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let want = e.dot(&core.covariance().cholesky().unwrap().solve(&e));
            let got = core.nees(&e).unwrap();
            assert!((got - want).abs() <= 1e-9 * want.max(1.0), "{got} vs {want}");
        }
    }

    /// A matrix that is not positive definite, or holds a NaN, has no factor.
    #[test]
    fn cholesky_rejects_non_positive_definite() {
        assert!(cholesky(Mat4::from_diagonal(&State::new(1.0, -1.0, 1.0, 1.0))).is_none());
        assert!(cholesky(Mat4::zeros()).is_none());
        let mut nan = Mat4::identity();
        nan[(2, 2)] = f64::NAN;
        assert!(cholesky(nan).is_none());
    }
}
