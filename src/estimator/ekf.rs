//! The extended Kalman filter, the paper's eqs. (8)–(12), with the numerics docs/estimators.md asks for:
//! a symmetric covariance, a Joseph-form update, Cholesky solves instead of explicit inverses,
//! and a typed [`FilterError`] instead of a panic or a NaN carried on.
//!
//! The measurement model is linear, g(x) = G x with G = [I_m 0]: G = I4 (m = 4) for
//! [`MeasureMode::Full`] and G = [I2 0] (m = 2) for [`MeasureMode::Position`]. The update is
//! generic over the const measurement dimension `M`, so every matrix lives on the stack and
//! neither predict nor update touches the heap. The same building blocks ([`predict_step`],
//! [`innovation`], [`gain_update`]) are used by the AREKF, so an AREKF whose robust branch
//! never fires equals this filter bit for bit.

use super::process::ProcessModel;
use super::{Branch, Diagnostics, Estimator, EstimatorConfig, FilterError, MeasureMode, Measurement};
use crate::math::{Mat4, State, Vec2};
use nalgebra::{Cholesky, Const, SMatrix, SVector};

/// The innovation of one reading and its predicted statistics, for measurement dimension `M`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Innovation<const M: usize> {
    /// ỹ = y − G x⁻ (rad, rad/s).
    pub(crate) nu: SVector<f64, M>,
    /// P_y = G Ξ Gᵀ + R (for the EKF and the test: Ξ = P⁻).
    pub(crate) py: SMatrix<f64, M, M>,
    /// Cholesky factor of `py`.
    pub(crate) chol: Cholesky<f64, Const<M>>,
    /// ỹᵀ P_y⁻¹ ỹ.
    pub(crate) nis: f64,
}

/// Cholesky factor of a 4×4 covariance: the positive-definiteness check's by-product, kept
/// so that the NEES of the same P needs no second factorization.
pub(crate) type Factor = Cholesky<f64, Const<4>>;

/// The Cholesky factor of a symmetric `a` (only its lower triangle is read), or None when `a`
/// is not positive definite (a pivot ≤ 0 or NaN). The same algorithm as nalgebra's
/// `Cholesky::new`, written as const-size loops the compiler unrolls: three factorizations
/// per filter step made it the filters' largest cost. The strictly upper triangle is left as
/// it was (nalgebra's "dirty" layout; every solve reads the lower triangle only).
#[inline]
pub(crate) fn cholesky<const N: usize>(a: SMatrix<f64, N, N>) -> Option<Cholesky<f64, Const<N>>> {
    let mut l = a;
    for j in 0..N {
        let mut d = l[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        for i in j + 1..N {
            let mut v = l[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / djj;
        }
    }
    Some(Cholesky::pack_dirty(l))
}

/// eᵀ P⁻¹ e from a stored factor of P, or from a fresh one when none is stored.
#[inline]
pub(crate) fn nees_with(factor: Option<&Factor>, p: &Mat4, e: &State) -> Option<f64> {
    match factor {
        Some(f) => Some(quadratic_form(f.l_dirty(), e)),
        None => cholesky(*p).map(|f| quadratic_form(f.l_dirty(), e)),
    }
}

/// Forward substitution: z = L⁻¹ B for a lower-triangular `l` (only its lower triangle is
/// read, so nalgebra's `l_dirty()` factor can be passed as is). Const sizes let the compiler
/// unroll it; this is the hot inner loop of every update.
#[inline]
fn forward_substitute<const M: usize, const C: usize>(
    l: &SMatrix<f64, M, M>,
    b: &SMatrix<f64, M, C>,
) -> SMatrix<f64, M, C> {
    let mut z = *b;
    for c in 0..C {
        for i in 0..M {
            let mut v = z[(i, c)];
            for k in 0..i {
                v -= l[(i, k)] * z[(k, c)];
            }
            z[(i, c)] = v / l[(i, i)];
        }
    }
    z
}

/// Back substitution: x = L⁻ᵀ Z for a lower-triangular `l` (lower triangle read only).
#[inline]
fn back_substitute<const M: usize, const C: usize>(
    l: &SMatrix<f64, M, M>,
    z: &SMatrix<f64, M, C>,
) -> SMatrix<f64, M, C> {
    let mut x = *z;
    for c in 0..C {
        for i in (0..M).rev() {
            let mut v = x[(i, c)];
            for k in i + 1..M {
                v -= l[(k, i)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
    }
    x
}

/// A⁻¹ B for A = L Lᵀ (two triangular solves, no inverse formed).
#[inline]
pub(crate) fn cholesky_solve<const M: usize, const C: usize>(
    l: &SMatrix<f64, M, M>,
    b: &SMatrix<f64, M, C>,
) -> SMatrix<f64, M, C> {
    back_substitute(l, &forward_substitute(l, b))
}

/// vᵀ A⁻¹ v = ‖L⁻¹ v‖² for A = L Lᵀ: one triangular solve.
#[inline]
pub(crate) fn quadratic_form<const M: usize>(l: &SMatrix<f64, M, M>, v: &SVector<f64, M>) -> f64 {
    forward_substitute(l, v).norm_squared()
}

/// A B for small static matrices, as plain const-bound loops that the compiler unrolls and
/// vectorizes (nalgebra's generic product is not unrolled for 4×4 and showed up as the
/// filters' largest cost in profiles).
#[inline]
pub(crate) fn mat_mul<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let mut out = SMatrix::<f64, R, C>::zeros();
    for c in 0..C {
        for k in 0..K {
            let bkc = b[(k, c)];
            for r in 0..R {
                out[(r, c)] += a[(r, k)] * bkc;
            }
        }
    }
    out
}

/// A B Aᵀ for a 4×4 `a` and a symmetric 4×4 `b`.
#[inline]
pub(crate) fn sandwich(a: &Mat4, b: &Mat4) -> Mat4 {
    mat_mul(&mat_mul(a, b), &a.transpose())
}

/// The `Estimator` methods that every Kalman-type filter here implements alike, from its
/// fields `x` (estimate), `p` (covariance), `factor` (Cholesky factor of `p`, if known) and
/// `diag` (last diagnostics), and its `update_m::<M>` for measurement dimension M:
/// `update` (dispatch on the measurement mode), `estimate`, `covariance`, `diagnostics`, `nees`.
macro_rules! kalman_state_methods {
    () => {
        fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
            match z.mode {
                MeasureMode::Full => self.update_m::<4>(&z.y),
                MeasureMode::Position => self.update_m::<2>(&z.y),
            }
        }

        fn estimate(&self) -> &State {
            &self.x
        }

        fn covariance(&self) -> &Mat4 {
            &self.p
        }

        fn diagnostics(&self) -> &Diagnostics {
            &self.diag
        }

        fn nees(&self, e: &State) -> Option<f64> {
            $crate::estimator::ekf::nees_with(self.factor.as_ref(), &self.p, e)
        }
    };
}
pub(crate) use kalman_state_methods;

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

/// Time update, the paper's eq. (9): x⁻ = f(x̂, u), P⁻ = F P Fᵀ + Q, symmetrized.
///
/// # Errors
/// [`FilterError::NonFinite`] on a non-finite input or result,
/// [`FilterError::CovarianceNotPositiveDefinite`] when P⁻ is not positive definite.
#[inline]
pub(crate) fn predict_step(
    model: &ProcessModel,
    x: &State,
    p: &Mat4,
    q: &Mat4,
    u: &Vec2,
) -> Result<(State, Mat4, Factor), FilterError> {
    if !u.iter().all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let (xp, f) = model.propagate(x, u);
    if !xp.iter().chain(f.iter()).all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let pp = symmetrize(&(sandwich(&f, p) + q));
    if !pp.iter().all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let factor = cholesky(pp).ok_or(FilterError::CovarianceNotPositiveDefinite)?;
    Ok((xp, pp, factor))
}

/// The innovation covariance G Ξ Gᵀ + R for G = [I_M 0] and R = diag(r₁ … r_M).
#[inline]
pub(crate) fn innovation_cov<const M: usize>(xi: &Mat4, r: &State) -> SMatrix<f64, M, M> {
    xi.fixed_view::<M, M>(0, 0).into_owned() + diag_m::<M>(r)
}

/// Innovation ỹ = y − G x⁻ and its predicted covariance P_y⁻ = G P⁻ Gᵀ + R (eq. 10's
/// denominator), factorized, with the normalized innovation squared ỹᵀ (P_y⁻)⁻¹ ỹ.
///
/// # Errors
/// [`FilterError::NonFinite`] for a non-finite reading,
/// [`FilterError::InnovationNotPositiveDefinite`] when P_y⁻ has no Cholesky factor.
#[inline]
pub(crate) fn innovation<const M: usize>(
    x_prior: &State,
    p_prior: &Mat4,
    r: &State,
    y: &State,
) -> Result<Innovation<M>, FilterError> {
    let nu = y.fixed_rows::<M>(0) - x_prior.fixed_rows::<M>(0);
    if !nu.iter().all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let py = innovation_cov::<M>(p_prior, r);
    let chol = cholesky(py).ok_or(FilterError::InnovationNotPositiveDefinite)?;
    let nis = quadratic_form(chol.l_dirty(), &nu);
    if !nis.is_finite() {
        return Err(FilterError::NonFinite);
    }
    Ok(Innovation { nu, py, chol, nis })
}

/// Measurement update with prior covariance Ξ (Ξ = P⁻ for the EKF), eqs. (10)–(12):
/// K = Ξ Gᵀ P_y⁻¹ (by a Cholesky solve with the factor `chol_py` of P_y = G Ξ Gᵀ + R),
/// x̂ = x⁻ + K ỹ, and the Joseph form P = (I − K G) Ξ (I − K G)ᵀ + K R Kᵀ, symmetrized. With
/// the optimal gain this equals (Ξ⁻¹ + Gᵀ R⁻¹ G)⁻¹ algebraically and stays positive definite
/// numerically.
///
/// # Errors
/// [`FilterError::NonFinite`] on a non-finite result,
/// [`FilterError::CovarianceNotPositiveDefinite`] when the posterior P is not positive definite.
#[inline]
pub(crate) fn gain_update<const M: usize>(
    x_prior: &State,
    xi: &Mat4,
    r: &State,
    nu: &SVector<f64, M>,
    chol_py: &Cholesky<f64, Const<M>>,
) -> Result<(State, Mat4, Factor), FilterError> {
    // Kᵀ = P_y⁻¹ G Ξ (Ξ and P_y symmetric); G Ξ = the first M rows of Ξ.
    let kt: SMatrix<f64, M, 4> = cholesky_solve(chol_py.l_dirty(), &xi.fixed_view::<M, 4>(0, 0).into_owned());
    let k: SMatrix<f64, 4, M> = kt.transpose();
    let x = x_prior + k * nu;
    let mut ikg = Mat4::identity();
    {
        let mut block = ikg.fixed_view_mut::<4, M>(0, 0);
        block -= k;
    }
    // K R Kᵀ with R diagonal: scale K's columns by r instead of multiplying by diag(r).
    let mut kr = k;
    for (j, mut col) in kr.column_iter_mut().enumerate() {
        col *= r[j];
    }
    let p = symmetrize(&(sandwich(&ikg, xi) + mat_mul(&kr, &kt)));
    if !x.iter().chain(p.iter()).all(|v| v.is_finite()) {
        return Err(FilterError::NonFinite);
    }
    let factor = cholesky(p).ok_or(FilterError::CovarianceNotPositiveDefinite)?;
    Ok((x, p, factor))
}

/// The plain EKF measurement update, eqs. (10)–(12), of (x⁻, P⁻) with reading `y`: the
/// innovation, the Joseph-form update with the optimal gain, and the diagnostics (no switch).
/// Shared by every filter whose update is the EKF's (the EKF itself and the UKF, whose
/// linear measurement makes the unscented update this one).
///
/// # Errors
/// As [`innovation`] and [`gain_update`].
#[inline]
pub(crate) fn kalman_update<const M: usize>(
    x: &State,
    p: &Mat4,
    r: &State,
    y: &State,
) -> Result<(State, Mat4, Factor, Diagnostics), FilterError> {
    let inn = innovation::<M>(x, p, r, y)?;
    let (x, p, factor) = gain_update::<M>(x, p, r, &inn.nu, &inn.chol)?;
    Ok((x, p, factor, diagnostics_of(&inn, Branch::None, f64::NAN)))
}

/// Diagnostics of an update with measurement dimension `M`: the innovation and its
/// predicted covariance padded to 4 entries.
#[inline]
pub(crate) fn diagnostics_of<const M: usize>(inn: &Innovation<M>, branch: Branch, gamma: f64) -> Diagnostics {
    let mut innovation = State::zeros();
    innovation.fixed_rows_mut::<M>(0).copy_from(&inn.nu);
    let mut innovation_cov = Mat4::zeros();
    innovation_cov.fixed_view_mut::<M, M>(0, 0).copy_from(&inn.py);
    Diagnostics { innovation, innovation_cov, nis: inn.nis, m: M, branch, gamma }
}

/// Diagnostics before any update: m = 0, NIS and γ NaN.
pub(crate) fn initial_diagnostics() -> Diagnostics {
    Diagnostics { nis: f64::NAN, gamma: f64::NAN, ..Diagnostics::default() }
}

/// The extended Kalman filter, eqs. (8)–(12), on the shared [`ProcessModel`].
#[derive(Debug, Clone, Copy)]
pub struct Ekf {
    model: ProcessModel,
    q: Mat4,
    r: State,
    x: State,
    p: Mat4,
    factor: Option<Factor>,
    diag: Diagnostics,
}

impl Ekf {
    /// A filter with the configuration's process model, Q = diag(`cfg.q`) and
    /// R = diag(first m entries of `cfg.r`), started at x̂ = 0, P = 1e-2 I4 (docs/loop.md) until
    /// [`Estimator::reset`] is called.
    pub fn new(cfg: &EstimatorConfig) -> Self {
        Self {
            model: cfg.process,
            q: Mat4::from_diagonal(&cfg.q),
            r: cfg.r,
            x: State::zeros(),
            p: Mat4::identity() * 1e-2,
            factor: None,
            diag: initial_diagnostics(),
        }
    }

    /// The process model the filter propagates with.
    pub fn model(&self) -> &ProcessModel {
        &self.model
    }

    fn update_m<const M: usize>(&mut self, y: &State) -> Result<(), FilterError> {
        let (x, p, factor, diag) = kalman_update::<M>(&self.x, &self.p, &self.r, y)?;
        (self.x, self.p, self.factor, self.diag) = (x, p, Some(factor), diag);
        Ok(())
    }
}

impl Estimator for Ekf {
    fn name(&self) -> &str {
        "ekf"
    }

    fn reset(&mut self, x0: &State, p0: &Mat4) {
        self.x = *x0;
        self.p = symmetrize(p0);
        self.factor = None;
        self.diag = initial_diagnostics();
    }

    fn predict(&mut self, u: &Vec2) -> Result<(), FilterError> {
        let (x, p, factor) = predict_step(&self.model, &self.x, &self.p, &self.q, u)?;
        self.x = x;
        self.p = p;
        self.factor = Some(factor);
        Ok(())
    }

    kalman_state_methods!();
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The unrolled factorization agrees with nalgebra's `Cholesky::new` to round-off on random
    /// positive-definite matrices, its factor reproduces the matrix, and it refuses matrices
    /// that are not positive definite (indefinite, singular, or NaN).
    #[test]
    fn unrolled_cholesky_matches_nalgebra_and_rejects_non_positive_definite() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..500 {
            let b = Mat4::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let a = b * b.transpose() + Mat4::identity() * 1e-3;
            let ours = cholesky(a).expect("positive definite").unpack();
            let theirs = Cholesky::new(a).expect("positive definite").unpack();
            assert!((ours - theirs).amax() <= 1e-12 * theirs.amax(), "{ours} vs {theirs}");
            assert!((ours * ours.transpose() - a).amax() <= 1e-12 * a.amax());
            let v = State::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let direct = v.dot(&Cholesky::new(a).unwrap().solve(&v));
            let ours_q = quadratic_form(cholesky(a).unwrap().l_dirty(), &v);
            assert!((ours_q - direct).abs() <= 1e-9 * direct.abs().max(1.0));
        }
        let indefinite = Mat4::from_diagonal(&State::new(1.0, -1.0, 1.0, 1.0));
        assert!(cholesky(indefinite).is_none());
        assert!(cholesky(Mat4::zeros()).is_none());
        let mut nan = Mat4::identity();
        nan[(2, 2)] = f64::NAN;
        assert!(cholesky(nan).is_none());
    }
}
