use super::common::random_state;
use arekf_bench::ArmParams;
use arekf_bench::estimator::{Discretization, ProcessModel};
use arekf_bench::{Mat4, State, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Central-difference step, in rad and rad/s.
const H: f64 = 1e-5;

/// Central finite-difference Jacobian of `model.propagate`'s state at (x, u).
fn central_difference(model: &ProcessModel, x: &State, u: &Vec2) -> Mat4 {
    let mut j = Mat4::zeros();
    for c in 0..4 {
        let mut xp = *x;
        let mut xm = *x;
        xp[c] += H;
        xm[c] -= H;
        let col = (model.propagate(&xp, u).0 - model.propagate(&xm, u).0) / (2.0 * H);
        j.set_column(c, &col);
    }
    j
}

/// Largest entrywise |F − F_fd| over 500 random states (angles in [−π, π], velocities in
/// [−5, 5]) and torques in [−20, 20] N·m, with the model `discretization`, and the largest
/// entry of |F − I| (the part of F the dynamics contribute, ~Ts·|A|).
fn worst_error(discretization: Discretization, seed: u64) -> (f64, f64) {
    let model = ProcessModel { params: ArmParams::table_i(), ts: 0.005, discretization };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut worst, mut scale) = (0.0_f64, 0.0_f64);
    for _ in 0..500 {
        let x = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
        let (_, f) = model.propagate(&x, &u);
        let fd = central_difference(&model, &x, &u);
        worst = worst.max((f - fd).abs().max());
        scale = scale.max((f - Mat4::identity()).abs().max());
    }
    (worst, scale)
}

// Tolerance: the central difference's truncation error is H²/6·|∂³f| and its rounding error
// ≈ ε·|f|/H ≈ 2.2e-16·5/1e-5 ≈ 1e-10; ∂³f is Ts times third derivatives of q̈ of order
// 10²  (velocities up to 5 rad/s squared times the O(1) inertia ratios), so both are
// ≲ 1e-10. 1e-8 leaves two orders of margin, while a wrong or missing term in F is of order
// Ts·|A| (≈ 1e-2 here) for Euler and Ts²·|A|² (≈ 1e-4) for an RK4 stage left out of the chain
// rule — four orders above the tolerance.
const TOL: f64 = 1e-8;

/// The Euler process model's analytic Jacobian F = I + Ts·A(x) equals central finite
/// differences of f(x, u) = x + Ts·ẋ to 1e-8 at 500 random states and torques.
#[test]
fn euler_jacobian_matches_central_differences() {
    let (worst, scale) = worst_error(Discretization::Euler, 11);
    assert!(worst < TOL, "max |F − F_fd| = {worst:e} (max |F − I| = {scale:e})");
    assert!(scale > 1e-3, "the test states must exercise the dynamics: max |F − I| = {scale:e}");
}

/// The RK4 process model's chain-rule Jacobian equals central finite differences of the RK4
/// step to 1e-8 at 500 random states and torques.
#[test]
fn rk4_jacobian_matches_central_differences() {
    let (worst, scale) = worst_error(Discretization::Rk4, 12);
    assert!(worst < TOL, "max |F − F_fd| = {worst:e} (max |F − I| = {scale:e})");
    assert!(scale > 1e-3, "the test states must exercise the dynamics: max |F − I| = {scale:e}");
}

/// The semi-implicit Euler process model's Jacobian (velocity rows I + Ts·A, position rows
/// Eq + Ts·(velocity rows): the Ts² ∂q̈/∂q block included) equals central finite differences
/// of q̇⁺ = q̇ + Ts q̈, q⁺ = q + Ts q̇⁺ to 1e-8 at 500 random states and torques. A missing Ts²
/// term would be off by Ts²·|∂q̈/∂q| ≈ 1e-3 here, a wrong sign by twice that.
#[test]
fn semi_implicit_jacobian_matches_central_differences() {
    let (worst, scale) = worst_error(Discretization::SemiImplicit, 14);
    assert!(worst < TOL, "max |F − F_fd| = {worst:e} (max |F − I| = {scale:e})");
    assert!(scale > 1e-3, "the test states must exercise the dynamics: max |F − I| = {scale:e}");
}

/// The semi-implicit state is the velocity first, then the position with the new velocity,
/// written out from the arm's accelerations (bit for bit), and its Jacobian differs from
/// explicit Euler's only in the position rows, by Ts times the velocity rows of F − I.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the fact under test
fn semi_implicit_state_is_velocity_first_then_position() {
    let model = ProcessModel { discretization: Discretization::SemiImplicit, ..ProcessModel::default() };
    let euler = ProcessModel { discretization: Discretization::Euler, ..ProcessModel::default() };
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for _ in 0..200 {
        let x = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
        let h = model.ts;
        let a = model.params.forward_dynamics(&Vec2::new(x[0], x[1]), &Vec2::new(x[2], x[3]), &u);
        let (w1, w2) = (x[2] + a[0] * h, x[3] + a[1] * h);
        let want = State::new(x[0] + w1 * h, x[1] + w2 * h, w1, w2);
        let (xs, fs) = model.propagate(&x, &u);
        assert_eq!(xs, want, "at {x:?}");
        let (_, fe) = euler.propagate(&x, &u);
        let mut expect = fe;
        for i in 0..2 {
            for j in 0..4 {
                let velocity_row = fe[(2 + i, j)] - if j == 2 + i { 1.0 } else { 0.0 };
                expect[(i, j)] = fe[(i, j)] + h * velocity_row;
            }
        }
        assert!((fs - expect).abs().max() < 1e-15, "F at {x:?}: {fs} vs {expect}");
    }
}

/// The RK4 process model's state is exactly `ArmParams::rk4_step` over Ts (bit for bit), and
/// the Euler one is exactly x + Ts·ẋ.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the fact under test
fn process_model_states_equal_the_arm_integrators_bit_for_bit() {
    let params = ArmParams::table_i();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for _ in 0..200 {
        let x = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
        let rk4 = ProcessModel { params, ts: 0.005, discretization: Discretization::Rk4 };
        assert_eq!(rk4.propagate(&x, &u).0, params.rk4_step(&x, &u, 0.005));
        let euler = ProcessModel { params, ts: 0.005, discretization: Discretization::Euler };
        assert_eq!(euler.propagate(&x, &u).0, x + params.state_derivative(&x, &u) * 0.005);
    }
}
