//! The posterior Cramér–Rao bound (Tichavský, Muravchik and Nehorai, IEEE TSP 1998) of the
//! state (q, q̇) along one run's true trajectory, in covariance form: the error covariance no
//! estimator that knows the plant can beat, in expectation.
//!
//! With additive Gaussian noise and the one-period Jacobian F_k of the true plant taken at the
//! true state, the bound's information recursion equals a Kalman covariance recursion
//! linearized on the truth:
//!
//! ```text
//! P⁻ = F P Fᵀ + Q,        P = (P⁻⁻¹ + Hᵀ R⁻¹ H)⁻¹   (no update at a dropped reading)
//! ```
//!
//! written here without any inverse of P⁻ or Q (so zero variances are allowed): the update is
//! the Kalman gain form in Joseph's symmetric arrangement, P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ
//! with K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹. [`Crb`] holds P and the running sums for the RMS of the
//! bound's standard deviations over the scored window, the number reported beside each
//! estimator's RMS error.

use crate::arm::ArmParams;
use crate::estimator::{Discretization, MeasureMode, ProcessModel};
use crate::math::{Mat4, State, Vec2};
use nalgebra::{SMatrix, SVector};

/// Where the bound's one-period Jacobian F comes from (`--bound` of `run`, `sweep` and
/// `suite`; docs/metrics.md).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum BoundMode {
    /// The analytic Jacobian of the true parameters over the plant's own RK4 substeps, where
    /// the plant is that map ([`crate::plant::Plant::smooth`]); `n/a` elsewhere. The default.
    #[default]
    Analytic,
    /// Central differences ([`FD_EPSILON`]) of the true plant's own period, on a scratch copy
    /// of its state: also where the plant is smooth and without hidden state but not the
    /// analytic model (another integrator, springs, a user's model); `n/a` where it has dry
    /// friction, limits, contacts or actuator dynamics. Costs 8 plant periods per period.
    Fd,
    /// No bound (`n/a` everywhere).
    Off,
}

impl BoundMode {
    /// True for the default, [`BoundMode::Analytic`] (which a manifest does not record).
    pub fn is_analytic(&self) -> bool {
        *self == Self::Analytic
    }
}

/// The perturbation of each state coordinate (rad, rad/s) of the finite-difference Jacobian
/// ([`BoundMode::Fd`]): central differences, so the truncation error is O(ε²) ≈ 1e-12 and the
/// round-off ≈ 1e-16 · |x| / ε ≈ 1e-10 per entry.
pub const FD_EPSILON: f64 = 1e-6;

/// The one-period Jacobian of the map `step` at `x` by central differences of [`FD_EPSILON`]:
/// column j is (step(x + ε e_j) − step(x − ε e_j)) / 2ε. Eight calls of `step`.
pub(crate) fn central_difference_jacobian(x: &State, mut step: impl FnMut(&State) -> State) -> Mat4 {
    let mut f = Mat4::zeros();
    for j in 0..4 {
        let mut e = State::zeros();
        e[j] = FD_EPSILON;
        let col = (step(&(x + e)) - step(&(x - e))) / (2.0 * FD_EPSILON);
        f.set_column(j, &col);
    }
    f
}

/// The bound's covariance along one trajectory, and its RMS standard deviations.
#[derive(Debug, Clone)]
pub(crate) struct Crb {
    /// True process-noise covariance Q (diagonal), per period.
    q: State,
    /// True measurement-noise covariance R (diagonal; first m entries used).
    r: State,
    /// The sensor's mode (which states are read).
    mode: MeasureMode,
    /// The current bound P.
    p: Mat4,
    /// Σ P_ii over the scored periods.
    sum: State,
    /// Number of scored periods.
    count: usize,
    /// Whether P stayed finite and symmetric positive semidefinite.
    healthy: bool,
}

impl Crb {
    /// A bound starting at `p0` (the filters' initial covariance), with the true noise
    /// variances `q`, `r` and the sensor's `mode`.
    pub(crate) fn new(p0: &Mat4, q: &State, r: &State, mode: MeasureMode) -> Self {
        Self { q: *q, r: *r, mode, p: *p0, sum: State::zeros(), count: 0, healthy: true }
    }

    /// One control period: the prediction with the true plant's Jacobian `f` at the true
    /// state, then, if a reading arrived (`measured`), the measurement's information. When
    /// `scored`, the period counts towards [`Crb::rms`].
    pub(crate) fn step(&mut self, f: &Mat4, measured: bool, scored: bool) {
        let mut p = f * self.p * f.transpose() + Mat4::from_diagonal(&self.q);
        if measured {
            p = match self.mode {
                MeasureMode::Full => update::<4>(&p, &self.r),
                MeasureMode::Position => update::<2>(&p, &self.r),
            };
        }
        // Exact symmetry (the products above leave round-off asymmetry).
        self.p = (p + p.transpose()) * 0.5;
        if !self.p.iter().all(|v| v.is_finite()) {
            self.healthy = false;
        }
        if scored {
            self.sum += self.p.diagonal();
            self.count += 1;
        }
    }

    /// The current bound P.
    pub(crate) fn covariance(&self) -> &Mat4 {
        &self.p
    }

    /// RMS over the scored periods of the bound's standard deviations, per state (q1, q2, q̇1,
    /// q̇2): √(mean P_ii). NaN before any scored period or once P became non-finite.
    pub(crate) fn rms(&self) -> State {
        if self.count == 0 || !self.healthy {
            return State::repeat(f64::NAN);
        }
        (self.sum / self.count as f64).map(f64::sqrt)
    }
}

/// The one-period Jacobian F = ∂x_{k+1}/∂x_k of a plant with the true parameters `params`
/// stepped by `substeps` classical RK4 steps of `h` seconds with the torque `tau` (control
/// plus load, known to the bound) held: the chain of each substep's analytic Jacobian
/// ([`ProcessModel::propagate_over`]). Returns the state after the period too.
pub(crate) fn rk4_period_jacobian(
    params: &ArmParams,
    x: &State,
    tau: &Vec2,
    h: f64,
    substeps: usize,
) -> (State, Mat4) {
    let model = ProcessModel { params: *params, ts: h, discretization: Discretization::Rk4 };
    let (mut x, mut f) = (*x, Mat4::identity());
    for _ in 0..substeps {
        let (xn, fk) = model.propagate_over(&x, tau, h);
        x = xn;
        f = fk * f;
    }
    (x, f)
}

/// The measurement update of P⁻ with the first `M` states read with variances `r`.
fn update<const M: usize>(p: &Mat4, r: &State) -> Mat4 {
    let h = SMatrix::<f64, M, 4>::from_fn(|i, j| if i == j { 1.0 } else { 0.0 });
    let rm = SMatrix::<f64, M, M>::from_diagonal(&SVector::<f64, M>::from_fn(|i, _| r[i]));
    let s = h * p * h.transpose() + rm;
    let Some(chol) = s.cholesky() else {
        return Mat4::repeat(f64::NAN);
    };
    // K = P⁻ Hᵀ S⁻¹, from S Kᵀ = H P⁻.
    let k = chol.solve(&(h * p)).transpose();
    let a = Mat4::identity() - k * h;
    a * p * a.transpose() + k * rm * k.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stable, coupled linear map (a damped rotation of each joint's (q, q̇) with a small
    /// coupling): the plant of the test.
    fn linear_f() -> Mat4 {
        Mat4::new(
            0.999, 0.001, 0.005, 0.0, //
            0.0, 0.998, 0.0, 0.005, //
            -0.2, 0.01, 0.99, 0.002, //
            0.01, -0.3, 0.0, 0.985,
        )
    }

    /// For a linear time-invariant plant the bound is the Kalman filter's Riccati covariance:
    /// against an independent recursion in information form (P = (P⁻⁻¹ + Hᵀ R⁻¹ H)⁻¹ with
    /// explicit inverses), to 1e-12 relative, in both sensor modes and with dropouts.
    #[test]
    fn linear_plant_bound_equals_the_riccati_recursion_in_information_form() {
        let f = linear_f();
        let (q, r) = (State::new(1e-5, 2e-5, 1e-4, 3e-5), State::new(1e-3, 2e-3, 1e-2, 5e-3));
        let p0 = Mat4::identity() * 1e-2;
        for mode in [MeasureMode::Full, MeasureMode::Position] {
            let m = mode.dim();
            let mut crb = Crb::new(&p0, &q, &r, mode);
            let mut p = p0;
            let mut ht_rinv_h = Mat4::zeros();
            for i in 0..m {
                ht_rinv_h[(i, i)] = 1.0 / r[i];
            }
            for k in 0..400 {
                let measured = k % 7 != 3;
                crb.step(&f, measured, true);
                p = f * p * f.transpose() + Mat4::from_diagonal(&q);
                if measured {
                    p = (p.try_inverse().unwrap() + ht_rinv_h).try_inverse().unwrap();
                }
                let rel = (crb.covariance() - p).abs().max() / p.abs().max();
                assert!(rel < 1e-12, "{mode:?} step {k}: relative difference {rel:e}");
            }
        }
    }

    /// Position readings bound q̇ only through the dynamics: the bound on q̇ is larger than
    /// with full readings, the bound on q stays near √R; zero process noise is allowed.
    #[test]
    fn position_readings_bound_velocities_more_loosely_and_zero_q_is_allowed() {
        let f = linear_f();
        let r = State::repeat(1e-3);
        let run = |mode, q: State| {
            let mut crb = Crb::new(&(Mat4::identity() * 1e-2), &q, &r, mode);
            for k in 0..2000 {
                crb.step(&f, true, k >= 400);
            }
            crb.rms()
        };
        let (full, pos) =
            (run(MeasureMode::Full, State::repeat(1e-5)), run(MeasureMode::Position, State::repeat(1e-5)));
        assert!(pos[2] > full[2] && pos[3] > full[3], "{full} {pos}");
        assert!(full.iter().all(|s| *s > 0.0 && *s < 1e-3_f64.sqrt()), "{full}");
        let zero_q = run(MeasureMode::Full, State::zeros());
        assert!(zero_q.iter().all(|s| s.is_finite() && *s < full[0]), "{zero_q}");
    }

    /// The chained RK4 Jacobian of a 5 × 1 ms period equals central differences of the chained
    /// RK4 state map (ε = 1e-6) to 1e-7, at a state far from equilibrium with a payload.
    #[test]
    fn period_jacobian_matches_central_differences() {
        let params = ArmParams { m2: 1.5, ..ArmParams::table_i() };
        let (x, tau) = (State::new(0.7, -1.1, 2.0, -3.0), Vec2::new(4.0, -2.5));
        let (xn, f) = rk4_period_jacobian(&params, &x, &tau, 1e-3, 5);
        let step = |x0: &State| (0..5).fold(*x0, |x, _| params.rk4_step(&x, &tau, 1e-3));
        assert!((step(&x) - xn).abs().max() == 0.0, "the state is the plant's RK4 chain");
        for j in 0..4 {
            let mut e = State::zeros();
            e[j] = 1e-6;
            let col = (step(&(x + e)) - step(&(x - e))) / 2e-6;
            let err = (col - f.column(j)).abs().max();
            assert!(err < 1e-7, "column {j}: {err:e}");
        }
    }

    /// No scored period, or a P that became non-finite, gives NaN (never a wrong number).
    #[test]
    fn rms_is_nan_without_scored_periods_or_after_a_non_finite_p() {
        let mut crb =
            Crb::new(&Mat4::identity(), &State::repeat(1e-5), &State::repeat(1e-3), MeasureMode::Full);
        crb.step(&Mat4::identity(), true, false);
        assert!(crb.rms().iter().all(|v| v.is_nan()));
        crb.step(&(Mat4::identity() * f64::INFINITY), true, true);
        assert!(crb.rms().iter().all(|v| v.is_nan()));
    }
}
