use super::common::{config, is_spd, tuning};
use crate::support::Arm2;
use arekf_bench::estimator::{Arekf, ArekfVariant, Ekf, Estimator, MeasureMode, Measurement, SwitchTest};
use arekf_bench::math::{Mat4, State, Vec2};
use proptest::prelude::*;

/// A random symmetric positive definite 4×4 matrix A Aᵀ·10^s + 10^t I with A's entries in
/// [−1, 1], s ∈ [−6, 0] and t ∈ [−8, −3]: scales from 1e-8 to ~4 and condition numbers up to
/// ~1e8.
fn spd() -> impl Strategy<Value = Mat4> {
    (proptest::collection::vec(-1.0..1.0_f64, 16), -6.0..0.0_f64, -8.0..-3.0_f64).prop_map(|(a, s, t)| {
        let a = Mat4::from_column_slice(&a);
        a * a.transpose() * 10f64.powf(s) + Mat4::identity() * 10f64.powf(t)
    })
}

fn state() -> impl Strategy<Value = State> {
    let pi = std::f64::consts::PI;
    (-pi..pi, -pi..pi, -5.0..5.0_f64, -5.0..5.0_f64).prop_map(|(a, b, c, d)| State::new(a, b, c, d))
}

/// Diagonal variances 10^e, e ∈ [lo, hi].
fn variances(lo: f64, hi: f64) -> impl Strategy<Value = State> {
    proptest::collection::vec(lo..hi, 4).prop_map(|e| State::from_fn(|i, _| 10f64.powf(e[i])))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Predict + update from a random SPD P with random diagonal Q (1e-9 … 1e-1) and R
    /// (1e-6 … 1), a random state, torque and reading (within ±1 of the state) keeps P exactly
    /// symmetric and positive definite — never an error — for the EKF and every AREKF variant
    /// with both switch tests and α forcing either branch or leaving it to the test, in both
    /// measurement modes.
    #[test]
    fn predict_update_keeps_p_symmetric_positive_definite(
        p0 in spd(),
        q in variances(-9.0, -1.0),
        r in variances(-6.0, 0.0),
        x0 in state(),
        u in (-20.0..20.0_f64, -20.0..20.0_f64),
        v in proptest::collection::vec(-1.0..1.0_f64, 4),
        steps in 1usize..4,
    ) {
        let u = Vec2::new(u.0, u.1);
        let v = State::from_column_slice(&v);
        for mode in [MeasureMode::Full, MeasureMode::Position] {
            let mut base = config(1.0, 1.0, mode, Default::default());
            base.q = q;
            base.r = r;
            let mut filters: Vec<Box<dyn Estimator>> = vec![Box::new(Ekf::new(&base))];
            for variant in [ArekfVariant::Fading, ArekfVariant::Literal, ArekfVariant::Hinf] {
                for test in [SwitchTest::Trace, SwitchTest::Eig] {
                    for alpha in [1e-12, 0.9, 1e12] {
                        let mut cfg = base;
                        cfg.arekf = tuning(variant, test, alpha);
                        filters.push(Box::new(Arekf::new(&cfg)));
                    }
                }
            }
            for f in &mut filters {
                f.reset4(&x0, &p0);
                for _ in 0..steps {
                    f.predict4(&u).map_err(|e| TestCaseError::fail(format!("predict: {e}")))?;
                    let mut y = f.x4() + v;
                    if mode == MeasureMode::Position {
                        y[2] = 0.0;
                        y[3] = 0.0;
                    }
                    let z = Measurement::new(mode, y.as_slice());
                    f.update(&z)
                        .map_err(|e| TestCaseError::fail(format!("{:?} update: {e}", f.extras().branch)))?;
                    prop_assert!(is_spd(&f.p4()), "{mode:?} {f:?}");
                    prop_assert!(f.x4().iter().all(|x| x.is_finite()));
                }
            }
        }
    }
}
