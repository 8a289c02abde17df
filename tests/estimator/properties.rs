//! Property tests: covariance health of every Kalman-type filter the registry lists
//! ([`filter_names`]), at its default tuning and at the extremes of its knobs, under random
//! inputs. A new filter is covered by its registry row alone.

use super::common::{is_spd, random_state};
use crate::support::{Arm2, build, covariance, filter_config, filter_names, predict, update};
use arekf_bench::estimator::{EstimatorConfig, MeasureMode, Measurement};
use arekf_bench::{Mat4, State, Vec2};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Tunings beyond the defaults (the body of `[estimator.<name>]`) that the properties cover
/// too: every AREKF variant with both switch tests and α forcing either branch or leaving it
/// to the test, the UKF's α = 1e-3 and 1, the Huber EKF with 10 IRLS updates and 1, and
/// Sage–Husa with b = 0.97 and 1. A filter not named here is covered at its defaults.
fn knob_extremes() -> Vec<(&'static str, String)> {
    let mut v = Vec::new();
    for variant in ["fading", "literal", "hinf"] {
        for test in ["trace", "eig"] {
            for alpha in ["1e-12", "0.9", "1e12"] {
                v.push(("arekf", format!("variant = \"{variant}\"\ntest = \"{test}\"\nalpha = {alpha}")));
            }
        }
    }
    for alpha in ["1e-3", "1.0"] {
        v.push(("ukf", format!("alpha = {alpha}")));
    }
    for iterations in [10, 1] {
        v.push(("huber", format!("iterations = {iterations}")));
    }
    for b in ["0.97", "1.0"] {
        v.push(("sagehusa", format!("b = {b}")));
    }
    v
}

/// Every registry filter at its defaults, then the knob extremes: (name, tuning).
fn cases() -> Vec<(&'static str, String)> {
    let mut v: Vec<(&'static str, String)> = filter_names().into_iter().map(|n| (n, String::new())).collect();
    v.extend(knob_extremes());
    v
}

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

/// `y` as a reading in `mode` (velocities zeroed in position mode).
fn reading(mut y: State, mode: MeasureMode) -> Measurement {
    if mode == MeasureMode::Position {
        y[2] = 0.0;
        y[3] = 0.0;
    }
    Measurement::new(mode, &y.as_slice()[..mode.dim()])
}

/// From a random start, with readings anywhere in the state space (not near the estimate) and
/// one reading in 7 dropped, over 60 periods: each step either succeeds with a finite,
/// exactly symmetric, positive definite P and a finite estimate, or returns a typed error —
/// never a panic or a NaN.
fn wild_case(mode: MeasureMode, seed: u64, dropout: u32) -> Result<(), TestCaseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let base = EstimatorConfig { mode, ..EstimatorConfig::default() };
    for (name, tuning) in cases() {
        let mut f = build(name, &filter_config(name, &tuning, &base));
        f.reset4(&random_state(&mut rng), &(Mat4::identity() * 1e-2));
        for k in 0..60 {
            let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
            if predict(f.as_mut(), &u).is_err() {
                break;
            }
            if k % 7 != dropout % 7 && update(f.as_mut(), &reading(random_state(&mut rng), mode)).is_err() {
                break;
            }
            let p = covariance(f.as_ref()).expect("a Kalman-type filter has a covariance");
            prop_assert!(p.iter().all(|v| v.is_finite()), "{name} {tuning}: non-finite P");
            prop_assert!(p == p.transpose(), "{name} {tuning}: P not symmetric");
            prop_assert!(p.cholesky().is_some(), "{name} {tuning}: P not positive definite");
            prop_assert!(f.estimate().iter().all(|v| v.is_finite()), "{name} {tuning}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(crate::support::proptest_config(512))]

    /// Predict + update from a random SPD P with random diagonal Q (1e-9 … 1e-1) and R
    /// (1e-6 … 1), a random state, torque and reading (within ±1 of the estimate) keeps P
    /// exactly symmetric and positive definite and the estimate finite — never an error — for
    /// every filter of the registry at its defaults and at the knob extremes above, in both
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
            let base = EstimatorConfig { q, r, mode, ..EstimatorConfig::default() };
            for (name, tuning) in cases() {
                let mut f = build(name, &filter_config(name, &tuning, &base));
                f.reset4(&x0, &p0);
                for _ in 0..steps {
                    predict(f.as_mut(), &u)
                        .map_err(|e| TestCaseError::fail(format!("{name} {tuning} predict: {e}")))?;
                    let z = reading(f.x4() + v, mode);
                    update(f.as_mut(), &z)
                        .map_err(|e| TestCaseError::fail(format!("{name} {tuning} update: {e}")))?;
                    let p = covariance(f.as_ref()).expect("a Kalman-type filter has a covariance");
                    prop_assert!(is_spd(&p), "{name} {tuning} {mode:?}: {p}");
                    prop_assert!(f.estimate().iter().all(|x| x.is_finite()), "{name} {tuning}");
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(crate::support::proptest_config(12))]

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_full(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(MeasureMode::Full, seed, dropout)?;
    }

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_position(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(MeasureMode::Position, seed, dropout)?;
    }
}
