use super::common::{config, normal_state, reading};
use crate::support::Arm2;
use arekf_bench::ArmParams;
use arekf_bench::estimator::{ArekfConfig, Ekf, Estimator, MeasureMode, ProcessModel};
use arekf_bench::{Mat2, Mat4, State, Vec2};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TS: f64 = 0.005;

fn linear_params() -> ArmParams {
    ArmParams { g: 0.0, lc2: 0.0, ..ArmParams::table_i() }
}

/// Φ and B of the linear arm, by hand.
fn phi_and_b() -> (Mat4, nalgebra::SMatrix<f64, 4, 2>) {
    let p = linear_params();
    let d11 = p.m1 * p.lc1 * p.lc1 + p.m2 * p.l1 * p.l1 + p.i1 + p.i2;
    let d = Mat2::new(d11, p.i2, p.i2, p.i2);
    let dinv = d.try_inverse().unwrap();
    let mut phi = Mat4::identity();
    phi[(0, 2)] = TS;
    phi[(1, 3)] = TS;
    let mut b = nalgebra::SMatrix::<f64, 4, 2>::zeros();
    b.fixed_view_mut::<2, 2>(2, 0).copy_from(&(dinv * TS));
    (phi, b)
}

/// One textbook Kalman step with explicit inverses (dynamic matrices, the reference).
fn textbook_step(x: &State, p: &Mat4, u: &Vec2, y: &State, q: f64, r: f64, m: usize) -> (State, Mat4) {
    let (phi, b) = phi_and_b();
    let xm = phi * x + b * u;
    let pm = phi * p * phi.transpose() + Mat4::identity() * q;
    let h = DMatrix::<f64>::from_fn(m, 4, |i, j| if i == j { 1.0 } else { 0.0 });
    let pm_d = DMatrix::from_column_slice(4, 4, pm.as_slice());
    let s = &h * &pm_d * h.transpose() + DMatrix::<f64>::identity(m, m) * r;
    let k = &pm_d * h.transpose() * s.try_inverse().unwrap();
    let xm_d = DVector::from_column_slice(xm.as_slice());
    let yd = DVector::from_iterator(m, y.iter().take(m).copied());
    let xn = &xm_d + &k * (yd - &h * &xm_d);
    let pn = (DMatrix::<f64>::identity(4, 4) - &k * &h) * &pm_d;
    (State::from_column_slice(xn.as_slice()), Mat4::from_column_slice(pn.as_slice()))
}

/// On the linear arm the process model's Jacobian is exactly Φ = [[I, Ts I], [0, I]] and its
/// state is Φ x + B u to round-off.
#[test]
fn linear_arm_process_model_is_phi_x_plus_b_u() {
    let model = ProcessModel { params: linear_params(), ..ProcessModel::default() };
    let (phi, b) = phi_and_b();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..50 {
        let x = super::common::random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
        let (xn, f) = model.propagate(&x, &u);
        assert!((f - phi).abs().max() < 1e-15, "F = {f}");
        let want = phi * x + b * u;
        assert!((xn - want).abs().max() < 1e-14, "{xn} vs {want}");
    }
}

/// On the linear arm the EKF (predict + update, both measurement modes) equals the textbook
/// Kalman filter to round-off (relative 1e-10) over 200 steps from a random correlated P₀.
#[test]
fn ekf_equals_textbook_kalman_filter_on_linear_arm() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let (q, r) = (1e-4, 1e-2);
        let mut cfg = config(q, r, mode, ArekfConfig::default());
        cfg.process.params = linear_params();
        let mut ekf = Ekf::new(&cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let a = Mat4::from_fn(|_, _| rng.random_range(-0.2..0.2));
        let p0 = a * a.transpose() + Mat4::identity() * 1e-3;
        let x0 = State::new(0.3, -0.2, 0.5, -1.0);
        ekf.reset4(&x0, &p0);
        let (mut x_ref, mut p_ref) = (x0, p0);
        let mut truth = x0;
        let (phi, b) = phi_and_b();
        for k in 0..200 {
            let u = Vec2::new((k as f64 * 0.05).sin(), 0.5 * (k as f64 * 0.03).cos());
            truth = phi * truth + b * u + normal_state(&mut rng, &State::repeat(q.sqrt()));
            let z = reading(&truth, &normal_state(&mut rng, &State::repeat(r.sqrt())), mode);
            ekf.predict4(&u).unwrap();
            ekf.update(&z).unwrap();
            (x_ref, p_ref) = textbook_step(&x_ref, &p_ref, &u, &crate::support::y4(&z), q, r, mode.dim());
            let dx = (ekf.x4() - x_ref).abs().max() / x_ref.abs().max();
            let dp = (ekf.p4() - p_ref).abs().max() / p_ref.abs().max();
            assert!(dx < 1e-10 && dp < 1e-10, "{mode:?} step {k}: relative |Δx| = {dx:e}, |ΔP| = {dp:e}");
        }
        // The reference covariance really is a Kalman steady state, not the prior carried on.
        assert!(p_ref[(0, 0)] < p0[(0, 0)].max(r));
    }
}
