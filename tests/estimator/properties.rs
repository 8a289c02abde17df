//! Property tests: covariance health of every Kalman-type filter the registry lists
//! ([`filter_names`]), at its default tuning and at the extremes of its knobs, under random
//! inputs, on the two-link arm (n = 2: the registry's two-link filters) and on the Panda
//! (n = 7: the registry's n-joint filters on MuJoCo's nominal model, as a run of
//! `panda-nominal` builds them). A new filter is covered by its registry row alone.

use super::common::{is_spd_n, random_state_n};
use crate::support::{PANDA_RUN_TS, TS, build, filter_config, filter_names, panda_filter, panda_noise};
use arekf_bench::State;
use arekf_bench::estimator::{Estimator, EstimatorConfig, MeasureMode, Measurement};
use nalgebra::DMatrix;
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

/// The arms the properties run on, each with the registry's filters for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arm {
    /// The two-link arm (n = 2): the registry's two-link filters at Ts = 5 ms.
    TwoLink,
    /// The Panda (n = 7): the registry's n-joint filters on MuJoCo's nominal model, as a run
    /// of `panda-nominal` builds them (Ts = 4 ms).
    Panda,
}

impl Arm {
    /// Joints n.
    fn n(self) -> usize {
        match self {
            Self::TwoLink => 2,
            Self::Panda => 7,
        }
    }

    /// The control period, s.
    fn ts(self) -> f64 {
        match self {
            Self::TwoLink => TS,
            Self::Panda => PANDA_RUN_TS,
        }
    }

    /// The filter `name` of the registry with `tuning` (its `[estimator.<name>]` lines), told
    /// Q = diag(`q`) and R = diag(`r`) (2n entries), reading in `mode`.
    fn filter(self, name: &str, tuning: &str, q: &[f64], r: &[f64], mode: MeasureMode) -> Box<dyn Estimator> {
        match self {
            Self::TwoLink => {
                let (q, r) = (State::from_column_slice(q), State::from_column_slice(r));
                let base = EstimatorConfig { q, r, mode, ..EstimatorConfig::default() };
                build(name, &filter_config(name, tuning, &base))
            }
            Self::Panda => panda_filter(name, tuning, q, r, mode),
        }
    }

    /// The Q and R the wild runs tell the filters: the two-link defaults, the Panda tests'.
    fn noise(self) -> (Vec<f64>, Vec<f64>) {
        match self {
            Self::TwoLink => {
                let c = EstimatorConfig::default();
                (c.q.as_slice().to_vec(), c.r.as_slice().to_vec())
            }
            Self::Panda => {
                let (q, r) = panda_noise();
                (q.to_vec(), r.to_vec())
            }
        }
    }
}

/// A random symmetric positive definite d×d matrix A Aᵀ·10^s + 10^t I with A's entries in
/// [−1, 1], s ∈ [−6, 0] and t ∈ [−8, −3]: scales from 1e-8 to ~d and condition numbers up to
/// ~1e8.
fn spd(d: usize) -> impl Strategy<Value = DMatrix<f64>> {
    (proptest::collection::vec(-1.0..1.0_f64, d * d), -6.0..0.0_f64, -8.0..-3.0_f64).prop_map(
        move |(a, s, t)| {
            let a = DMatrix::from_column_slice(d, d, &a);
            &a * a.transpose() * 10f64.powf(s) + DMatrix::identity(d, d) * 10f64.powf(t)
        },
    )
}

/// A state of an arm of n joints: angles in [−π, π] rad, velocities in [−5, 5] rad/s.
fn state(n: usize) -> impl Strategy<Value = Vec<f64>> {
    let pi = std::f64::consts::PI;
    (proptest::collection::vec(-pi..pi, n), proptest::collection::vec(-5.0..5.0_f64, n)).prop_map(
        |(mut q, dq)| {
            q.extend(dq);
            q
        },
    )
}

/// d diagonal variances 10^e, e ∈ [lo, hi].
fn variances(lo: f64, hi: f64, d: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(lo..hi, d).prop_map(|e| e.into_iter().map(|e| 10f64.powf(e)).collect())
}

/// The first m entries of `y` (2n of an arm of n joints) as a reading in `mode`.
fn reading(y: &[f64], n: usize, mode: MeasureMode) -> Measurement {
    Measurement::new(mode, &y[..mode.dim_for(n)])
}

/// The filter's covariance P and the first 2n entries of its estimate (the arm's state).
fn posterior(f: &dyn Estimator, n: usize) -> (DMatrix<f64>, Vec<f64>) {
    let p = f.covariance().expect("a Kalman-type filter has a covariance").clone_owned();
    (p, f.estimate()[..2 * n].to_vec())
}

/// One case of the first property on `arm`: for every filter of the registry at its defaults
/// and at the knob extremes, in both modes, from (x0, P0), `steps` predict + update with
/// torque `u` and a reading `v` from the estimate keep P exactly symmetric and positive
/// definite and the estimate finite, never an error.
#[allow(clippy::too_many_arguments)]
fn predict_update_case(
    arm: Arm,
    p0: &DMatrix<f64>,
    q: &[f64],
    r: &[f64],
    x0: &[f64],
    u: &[f64],
    v: &[f64],
    steps: usize,
) -> Result<(), TestCaseError> {
    let n = arm.n();
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        for (name, tuning) in cases() {
            let mut f = arm.filter(name, &tuning, q, r, mode);
            f.reset(x0, p0.as_view());
            for _ in 0..steps {
                f.predict(u, arm.ts())
                    .map_err(|e| TestCaseError::fail(format!("n = {n} {name} {tuning} predict: {e}")))?;
                let y: Vec<f64> = f.estimate()[..2 * n].iter().zip(v).map(|(x, v)| x + v).collect();
                f.update(&reading(&y, n, mode))
                    .map_err(|e| TestCaseError::fail(format!("n = {n} {name} {tuning} update: {e}")))?;
                let (p, x) = posterior(f.as_ref(), n);
                prop_assert!(is_spd_n(&p), "n = {n} {name} {tuning} {mode:?}: {p}");
                prop_assert!(x.iter().all(|x| x.is_finite()), "n = {n} {name} {tuning}");
            }
        }
    }
    Ok(())
}

/// From a random start, with readings anywhere in the state space (not near the estimate) and
/// one reading in 7 dropped, over `periods` periods on `arm`: each step either succeeds with a
/// finite, exactly symmetric, positive definite P and a finite estimate, or returns a typed
/// error — never a panic or a NaN.
fn wild_case(
    arm: Arm,
    mode: MeasureMode,
    seed: u64,
    dropout: u32,
    periods: u32,
) -> Result<(), TestCaseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (q, r) = arm.noise();
    let n = arm.n();
    let p0 = DMatrix::identity(2 * n, 2 * n) * 1e-2;
    for (name, tuning) in cases() {
        let mut f = arm.filter(name, &tuning, &q, &r, mode);
        f.reset(&random_state_n(&mut rng, n), p0.as_view());
        for k in 0..periods {
            let u: Vec<f64> = (0..n).map(|_| rng.random_range(-20.0..20.0)).collect();
            if f.predict(&u, arm.ts()).is_err() {
                break;
            }
            if k % 7 != dropout % 7 && f.update(&reading(&random_state_n(&mut rng, n), n, mode)).is_err() {
                break;
            }
            let (p, x) = posterior(f.as_ref(), n);
            prop_assert!(p.iter().all(|v| v.is_finite()), "n = {n} {name} {tuning}: non-finite P");
            prop_assert!(p == p.transpose(), "n = {n} {name} {tuning}: P not symmetric");
            prop_assert!(p.cholesky().is_some(), "n = {n} {name} {tuning}: P not positive definite");
            prop_assert!(x.iter().all(|v| v.is_finite()), "n = {n} {name} {tuning}");
        }
    }
    Ok(())
}

/// The first property's random inputs for an arm of n joints: (P0, Q, R, x0, u, v, steps) with
/// P0 a random SPD matrix ([`spd`]), diagonal Q (1e-9 … 1e-1) and R (1e-6 … 1), a random
/// state, torques in ±20 N·m, a reading within ±1 of the estimate, and 1 to 3 steps.
#[allow(clippy::type_complexity)]
fn inputs(
    n: usize,
) -> impl Strategy<Value = (DMatrix<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, usize)> {
    (
        spd(2 * n),
        variances(-9.0, -1.0, 2 * n),
        variances(-6.0, 0.0, 2 * n),
        state(n),
        proptest::collection::vec(-20.0..20.0_f64, n),
        proptest::collection::vec(-1.0..1.0_f64, 2 * n),
        1usize..4,
    )
}

proptest! {
    #![proptest_config(crate::support::proptest_config(512))]

    /// Predict + update from a random SPD P with random diagonal Q (1e-9 … 1e-1) and R
    /// (1e-6 … 1), a random state, torque and reading (within ±1 of the estimate) keeps P
    /// exactly symmetric and positive definite and the estimate finite — never an error — for
    /// every filter of the registry at its defaults and at the knob extremes above, in both
    /// measurement modes, on the two-link arm.
    #[test]
    fn predict_update_keeps_p_symmetric_positive_definite(
        (p0, q, r, x0, u, v, steps) in inputs(2),
    ) {
        predict_update_case(Arm::TwoLink, &p0, &q, &r, &x0, &u, &v, steps)?;
    }
}

proptest! {
    // Each case builds and steps the 29 filters and tunings in both modes on the Panda, whose
    // MuJoCo steps (15 to 45 per predict) cost ~100 times a two-link step: fewer cases.
    #![proptest_config(crate::support::proptest_config(PANDA_CASES))]

    /// The same property on the Panda (n = 7), every registered filter as a run of
    /// `panda-nominal` builds it.
    #[test]
    fn predict_update_keeps_p_symmetric_positive_definite_panda(
        (p0, q, r, x0, u, v, steps) in inputs(7),
    ) {
        predict_update_case(Arm::Panda, &p0, &q, &r, &x0, &u, &v, steps)?;
    }
}

/// Cases of the first property on the Panda.
const PANDA_CASES: u32 = 16;

proptest! {
    #![proptest_config(crate::support::proptest_config(12))]

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_full(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(Arm::TwoLink, MeasureMode::Full, seed, dropout, 60)?;
    }

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_position(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(Arm::TwoLink, MeasureMode::Position, seed, dropout, 60)?;
    }
}

proptest! {
    // The Panda's filters cost more per step (see above): fewer cases and periods.
    #![proptest_config(crate::support::proptest_config(2))]

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_panda_full(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(Arm::Panda, MeasureMode::Full, seed, dropout, 30)?;
    }

    #[test]
    fn wild_readings_leave_p_positive_definite_or_fail_typed_panda_position(seed in 0u64..1_000_000, dropout in 0u32..7) {
        wild_case(Arm::Panda, MeasureMode::Position, seed, dropout, 30)?;
    }
}
