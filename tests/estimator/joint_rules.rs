//! The adaptive and robust rules for an arm of n joints on MuJoCo's nominal model (the Panda,
//! n = 7, N = 14; docs/estimators.md "Arms with n joints"): each keeps the identity with the
//! EKF that its two-link filter has (tests/estimator/arekf.rs, extra.rs, mismatch.rs), over one
//! recorded run with model error (the plant carries 2 kg more at the hand than the filters
//! know), in both measurement modes; with their default tuning each one does adapt on that
//! run, so the identities are not vacuous.

use crate::support::{
    PANDA_HOME as HOME, panda_gravity_at_home, panda_model, panda_noise as noise, panda_nominal,
};
use arekf_bench::estimator::{
    ArekfConfig, ArekfRule, ArekfVariant, Branch, EkfRule, Estimator, FilterError, HuberConfig, HuberRule,
    IaeConfig, IaeRule, Kalman, KalmanCore, MeasureMode, Measurement, SageHusaConfig, SageHusaRule,
    StfConfig, StfRule, SwitchTest, UpdateRule, VbakfConfig, VbakfRule, VbrConfig,
};
use arekf_bench::plant::{Integrator, JointTunings, MujocoProcess, joint_estimator};
use nalgebra::{DMatrix, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The period, s: the shipped model's own 2 ms step.
const TS: f64 = 0.002;
/// Periods of the recorded run.
const STEPS: usize = 150;
const MODES: [MeasureMode; 2] = [MeasureMode::Full, MeasureMode::Position];

type X = SVector<f64, 14>;
type Core = KalmanCore<14, MujocoProcess>;

fn nominal() -> MujocoProcess {
    panda_nominal(TS)
}

/// A filter of the factory with the given tunings.
fn built(name: &str, tuning: &JointTunings) -> Box<dyn Estimator + Send> {
    let (q, r) = noise();
    joint_estimator(name, 7, TS, || Ok(nominal()), &q, &r, tuning).unwrap()
}

/// A core as the factory builds it (for the rules built directly, whose state a test reads).
fn core() -> Core {
    let (q, r) = noise();
    KalmanCore::new(nominal(), SMatrix::from_diagonal(&X::from_column_slice(&q)), X::from_column_slice(&r))
}

/// The start: x̂0 = (home, 0), P0 = diag(1e-6, 1e-4).
fn start(f: &mut dyn Estimator) {
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { HOME[i] } else { 0.0 }).collect();
    let p0: Vec<f64> = (0..14).map(|i| if i < 7 { 1e-6 } else { 1e-4 }).collect();
    f.reset(&x0, DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&p0)).as_view());
}

/// One recorded run with model error: the plant is the Panda with 2 kg more on the hand body
/// (the filters' nominal model has none), stepped one period at a time from (home, 0) with
/// w ~ N(0, Q) added, torques gravity at home plus a PD hold on the true state, readings
/// y = x + v with v ~ N(0, R), the first m entries. Returns (u, y) per period.
fn recorded(mode: MeasureMode, seed: u64) -> Vec<([f64; 7], Vec<f64>)> {
    let mut m = panda_model();
    let hand = m.body_mass().len() - 1;
    m.body_mass_mut()[hand] += 2.0;
    let plant = MujocoProcess::for_arm(m, TS, Integrator::Euler).unwrap();
    let (q, r) = noise();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = |var: f64| var.sqrt() * rng.sample::<f64, _>(StandardNormal);
    let g = panda_gravity_at_home();
    let mut x = X::from_fn(|i, _| if i < 7 { HOME[i] } else { 0.0 });
    let n = mode.dim_for(7);
    (0..STEPS)
        .map(|_| {
            let u: [f64; 7] = std::array::from_fn(|j| {
                let (kp, kd) = if j < 5 { (50.0, 5.0) } else { (5.0, 0.5) };
                g[j] + kp * (HOME[j] - x[j]) - kd * x[7 + j]
            });
            x = arekf_bench::estimator::Propagate::<14>::step_n(&plant, &x, &u, TS);
            for i in 0..14 {
                x[i] += normal(q[i]);
            }
            let y = (0..n).map(|i| x[i] + normal(r[i])).collect();
            (u, y)
        })
        .collect()
}

/// Feeds the run to `a` and `b` in lockstep (both started at [`start`]) and calls `check` after
/// each period with the period's index.
fn lockstep(
    a: &mut dyn Estimator,
    b: &mut dyn Estimator,
    mode: MeasureMode,
    run: &[([f64; 7], Vec<f64>)],
    mut check: impl FnMut(usize, &dyn Estimator, &dyn Estimator),
) {
    start(a);
    start(b);
    for (k, (u, y)) in run.iter().enumerate() {
        let z = Measurement::new(mode, y);
        a.step(u, TS, Some(&z)).unwrap();
        b.step(u, TS, Some(&z)).unwrap();
        check(k, a, b);
    }
}

/// x̂ and P of two filters are the same bits.
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn same(a: &dyn Estimator, b: &dyn Estimator, what: &str) {
    assert_eq!(a.estimate(), b.estimate(), "{what}: x̂");
    assert_eq!(a.covariance().unwrap(), b.covariance().unwrap(), "{what}: P");
    assert_eq!(a.diagnostics(), b.diagnostics(), "{what}: diagnostics");
}

/// The largest |x̂_a − x̂_b| over the run's end.
fn dx(a: &dyn Estimator, b: &dyn Estimator) -> f64 {
    a.estimate().iter().zip(b.estimate()).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
}

/// The AREKF whose switch never fires (α = 1e-12: the EKF branch while tr P_y⁻ > α tr P̄, or
/// the eig test's λ_max ≤ 1/α) equals the EKF bit for bit at n = 7, for every variant and
/// both tests; `fading` and `literal` with λ = 1 equal it with the robust branch forced on
/// every step (α = 1e12); and Table II's AREKF switches on this run and then differs.
#[test]
fn panda_arekf_without_its_switch_is_the_ekf_bit_for_bit() {
    for mode in MODES {
        let run = recorded(mode, 1);
        let mut ekf = built("ekf", &JointTunings::default());
        for variant in [ArekfVariant::Fading, ArekfVariant::Literal, ArekfVariant::Hinf] {
            for test in [SwitchTest::Trace, SwitchTest::Eig] {
                let arekf = ArekfConfig { alpha: 1e-12, variant, test, ..ArekfConfig::default() };
                let mut f = built("arekf", &JointTunings { arekf, ..JointTunings::default() });
                lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |k, a, b| {
                    assert_eq!(b.extras().branch, Branch::Ekf);
                    same(a, b, &format!("{mode:?} {variant:?} {test:?} period {k}"));
                });
            }
        }
        for variant in [ArekfVariant::Fading, ArekfVariant::Literal] {
            let arekf = ArekfConfig { alpha: 1e12, lambda: 1.0, variant, ..ArekfConfig::default() };
            let mut f = built("arekf", &JointTunings { arekf, ..JointTunings::default() });
            lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |k, a, b| {
                assert_eq!(b.extras().branch, Branch::Robust);
                same(a, b, &format!("{mode:?} {variant:?} λ = 1, period {k}"));
            });
        }
        let mut f = built("arekf", &JointTunings::default());
        let mut robust = 0;
        lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |_, _, b| {
            robust += usize::from(b.extras().branch == Branch::Robust);
        });
        assert!(robust > 0 && robust < STEPS, "{mode:?}: robust on {robust} of {STEPS}");
        assert!(dx(ekf.as_ref(), f.as_ref()) > 0.0, "{mode:?}");
    }
}

/// A robust step at n = 7 is an EKF update with the variant's prior: `fading` Ξ = P⁻/λ, on the
/// first period with the robust branch forced (the EKF with P⁻/λ built as a core of its own).
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn panda_robust_step_is_an_ekf_update_with_the_faded_prior() {
    for mode in MODES {
        let run = recorded(mode, 2);
        let cfg = ArekfConfig { alpha: 1e12, ..ArekfConfig::default() };
        let mut arekf = Kalman::from_parts(core(), ArekfRule::<14>::new(cfg));
        start(&mut arekf);
        let (u, y) = &run[0];
        arekf.predict(u, TS).unwrap();
        let mut prior = arekf.core().clone();
        let (x, p) = (*prior.x(), prior.p() / cfg.lambda);
        prior.set_prior(x, &p).unwrap();
        let z = Measurement::new(mode, y);
        arekf.update(&z).unwrap();
        assert_eq!(arekf.extras().branch, Branch::Robust);
        let y = pad(y);
        let m = mode.dim_for(7);
        let inn = if m == 14 {
            UpdateRule::<14, MujocoProcess>::update::<14>(&mut EkfRule, &mut prior, &y).map(|_| ())
        } else {
            UpdateRule::<14, MujocoProcess>::update::<7>(&mut EkfRule, &mut prior, &y).map(|_| ())
        };
        inn.unwrap();
        assert_eq!(arekf.core().x(), prior.x(), "{mode:?}");
        assert_eq!(arekf.core().p(), prior.p(), "{mode:?}");
    }
}

fn pad(y: &[f64]) -> X {
    X::from_fn(|i, _| y.get(i).copied().unwrap_or(0.0))
}

/// The Huber EKF with c = 1e12 (every weight 1) equals the EKF bit for bit at n = 7, one IRLS
/// update per reading; with the default c = 1.345 it reweights on this run.
#[test]
fn panda_huber_with_a_huge_threshold_is_the_ekf_bit_for_bit() {
    for mode in MODES {
        let run = recorded(mode, 3);
        let mut ekf = built("ekf", &JointTunings::default());
        let mut f = Kalman::from_parts(core(), HuberRule::<14>::new(HuberConfig { c: 1e12, iterations: 10 }));
        lockstep(ekf.as_mut(), &mut f, mode, &run, |k, a, b| same(a, b, &format!("{mode:?} period {k}")));
        assert_eq!(f.weights(), &X::repeat(1.0));
        assert_eq!(f.iterations(), 1);
        let mut f = Kalman::from_parts(core(), HuberRule::<14>::new(HuberConfig::default()));
        let mut reweighted = 0;
        start(&mut f);
        for (u, y) in &run {
            f.step(u, TS, Some(&Measurement::new(mode, y))).unwrap();
            reweighted += usize::from(f.weights().iter().any(|w| *w < 1.0));
        }
        assert!(reweighted > 0, "{mode:?}: no weight below 1");
    }
}

/// Sage–Husa at n = 7 follows its recursion: at update k the filter is the EKF with
/// R = R̂_k, r̂_i = (1 − d_k) r̂_i + d_k (ν_i² − P⁻_ii) for i < m where that is > 0 (else the
/// previous value), d_k = (1 − b)/(1 − b^{k+1}): each update equals, bit for bit, the EKF
/// update of a copy of its prior whose R is set to that R̂ by this test; and R̂ moves.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn panda_sagehusa_is_the_ekf_with_its_recursive_r() {
    for mode in MODES {
        let run = recorded(mode, 4);
        let b = SageHusaConfig::default().b;
        let (_, r) = noise();
        let mut f = Kalman::from_parts(
            core(),
            SageHusaRule::<14>::new(SageHusaConfig { b }, X::from_column_slice(&r)),
        );
        start(&mut f);
        let mut r_hat = X::from_column_slice(&r);
        let m = mode.dim_for(7);
        let mut b_pow = b;
        for (k, (u, y)) in run.iter().enumerate() {
            f.predict(u, TS).unwrap();
            let mut prior = f.core().clone();
            let d = (1.0 - b) / (1.0 - b_pow);
            b_pow *= b;
            for i in 0..m {
                let nu = y[i] - prior.x()[i];
                let c = (1.0 - d) * r_hat[i] + d * (nu * nu - prior.p()[(i, i)]);
                if c > 0.0 && c.is_finite() {
                    r_hat[i] = c;
                }
            }
            prior.r = r_hat;
            f.update(&Measurement::new(mode, y)).unwrap();
            let yp = pad(y);
            if m == 14 {
                UpdateRule::<14, MujocoProcess>::update::<14>(&mut EkfRule, &mut prior, &yp).unwrap();
            } else {
                UpdateRule::<14, MujocoProcess>::update::<7>(&mut EkfRule, &mut prior, &yp).unwrap();
            }
            assert_eq!(f.core().r, r_hat, "{mode:?} update {k}");
            assert_eq!(f.core().x(), prior.x(), "{mode:?} update {k}");
            assert_eq!(f.core().p(), prior.p(), "{mode:?} update {k}");
        }
        assert!((0..m).any(|i| r_hat[i] != r[i]), "{mode:?}: R̂ never moved");
    }
}

/// STF with β = 1e12 (tr N < 0, so λ = 1 on every update) equals the EKF bit for bit at
/// n = 7; with the default β it fades on this run.
#[test]
fn panda_stf_without_fading_is_the_ekf_bit_for_bit() {
    for mode in MODES {
        let run = recorded(mode, 5);
        let mut ekf = built("ekf", &JointTunings::default());
        let stf = StfConfig { beta: 1e12, ..StfConfig::default() };
        let mut f = built("stf", &JointTunings { stf, ..JointTunings::default() });
        lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |k, a, b| {
            assert_eq!(b.extras().fading, Some(1.0));
            same(a, b, &format!("{mode:?} period {k}"));
        });
        let mut f = Kalman::from_parts(core(), StfRule::<14>::new(StfConfig::default()));
        let mut faded = 0;
        start(&mut f);
        for (u, y) in &run {
            f.step(u, TS, Some(&Measurement::new(mode, y))).unwrap();
            faded += usize::from(f.lambda() > 1.0);
        }
        assert!(faded > 0, "{mode:?}: λ never exceeded 1");
    }
}

/// VB-R with a very strong prior (α0 = 1e12, ρ = 1) stays the EKF at n = 7 to 1e-8 in x̂ (its
/// R̂ moves by O(k/α0)), and VB-AKF with τ = 1e12 and ρ = 1 (P̂⁻ = (τ P̃⁻ + A)/(τ + 1) and
/// R̂ → R̃) to the same; with their defaults both differ from the EKF on this run.
#[test]
fn panda_vb_filters_with_strong_priors_are_the_ekf() {
    for mode in MODES {
        let run = recorded(mode, 6);
        let mut ekf = built("ekf", &JointTunings::default());
        let strong = JointTunings {
            measure: mode,
            vbr: VbrConfig { rho: 1.0, alpha0: 1e12, iterations: 3 },
            vbakf: VbakfConfig { rho: 1.0, tau: 1e12, iterations: 10 },
            ..JointTunings::default()
        };
        for name in ["vbr", "vbakf"] {
            let mut f = built(name, &strong);
            let mut worst = 0.0_f64;
            lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |_, a, b| worst = worst.max(dx(a, b)));
            assert!(worst < 1e-8, "{name} {mode:?}: {worst:e}");
            let mut f = built(name, &JointTunings { measure: mode, ..JointTunings::default() });
            lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |_, _, _| {});
            assert!(dx(ekf.as_ref(), f.as_ref()) > 1e-6, "{name} {mode:?}: the default is the EKF");
        }
    }
}

/// VB-AKF's first R̂ at n = 7 (ρ = 1, one iteration) is (τ R̃ + B)/(τ + 1), B from the prior
/// (e = y − H x⁻, B = e eᵀ + H P̃⁻ Hᵀ), and R̂ stays symmetric positive definite.
#[test]
fn panda_vbakf_first_r_estimate_and_positive_definiteness() {
    for mode in MODES {
        let run = recorded(mode, 7);
        let (_, r) = noise();
        let m = mode.dim_for(7);
        let cfg = VbakfConfig { rho: 1.0, iterations: 1, tau: 3.0 };
        let mut f = Kalman::from_parts(core(), VbakfRule::<14>::new(cfg, X::from_column_slice(&r), m));
        start(&mut f);
        for (k, (u, y)) in run.iter().enumerate() {
            f.predict(u, TS).unwrap();
            let (x, p) = (*f.core().x(), *f.core().p());
            f.update(&Measurement::new(mode, y)).unwrap();
            let got = f.r_estimate();
            let got = got.view((0, 0), (m, m)).clone_owned();
            if k == 0 {
                let e = nalgebra::DVector::from_fn(m, |i, _| y[i] - x[i]);
                let r0 = DMatrix::from_fn(m, m, |i, j| if i == j { 3.0 * r[i] } else { 0.0 });
                let want = (r0 + &e * e.transpose() + p.view((0, 0), (m, m))) / 4.0;
                assert!((&got - &want).amax() < 1e-12 * want.amax(), "{mode:?}: {got} vs {want}");
            }
            assert!(got == got.transpose() && got.cholesky().is_some(), "{mode:?} update {k}");
        }
    }
}

/// IAE equals the EKF bit for bit at n = 7 until its window is full (the first N = 20
/// updates), then adapts, keeping every R̂ variance ≥ r_min.
#[test]
#[allow(clippy::float_cmp)] // "R̂ moved" is any change of its bits
fn panda_iae_is_the_ekf_until_the_window_fills() {
    for mode in MODES {
        let run = recorded(mode, 8);
        let mut ekf = built("ekf", &JointTunings::default());
        let iae = IaeConfig { window: 20, ..IaeConfig::default() };
        let mut f = built("iae", &JointTunings { iae, ..JointTunings::default() });
        let mut differed = false;
        lockstep(ekf.as_mut(), f.as_mut(), mode, &run, |k, a, b| {
            if k < 20 {
                same(a, b, &format!("{mode:?} update {}", k + 1));
            } else {
                differed |= a.estimate() != b.estimate();
            }
        });
        assert!(differed, "{mode:?}: IAE never adapted");
        let (q, r) = noise();
        let mut f = Kalman::from_parts(
            core(),
            IaeRule::<14>::new(
                iae,
                SMatrix::from_diagonal(&X::from_column_slice(&q)),
                X::from_column_slice(&r),
            ),
        );
        start(&mut f);
        for (u, y) in &run {
            f.step(u, TS, Some(&Measurement::new(mode, y))).unwrap();
        }
        let m = mode.dim_for(7);
        assert!(f.core().r.iter().take(m).all(|v| *v >= arekf_bench::estimator::IAE_R_MIN));
        assert!(f.core().r.iter().take(m).zip(&r).any(|(a, b)| a != b), "{mode:?}: R̂ never moved");
    }
}

/// Every rule at n = 7 refuses a reading of another size and a torque of another length, as
/// the EKF does, and a bad tuning with the key's one-line error.
#[test]
fn panda_rules_refuse_bad_readings_and_tunings() {
    for name in ["arekf", "huber", "sagehusa", "stf", "vbakf", "vbr", "iae"] {
        let mut f = built(name, &JointTunings::default());
        start(f.as_mut());
        f.predict(&[0.0; 7], TS).unwrap();
        assert_eq!(
            f.update(&Measurement::new(MeasureMode::Position, &[0.0; 14])),
            Err(FilterError::NonFinite)
        );
        assert_eq!(f.predict(&[0.0; 6], TS), Err(FilterError::NonFinite), "{name}");
    }
    let (q, r) = noise();
    let bad = |t: JointTunings, name: &str| {
        joint_estimator(name, 7, TS, || Ok(nominal()), &q, &r, &t).map(|_| ()).unwrap_err().to_string()
    };
    let d = JointTunings::default();
    assert!(
        bad(JointTunings { arekf: ArekfConfig { rho: 2.0, ..d.arekf }, ..d }, "arekf")
            .contains("estimator.arekf.rho")
    );
    assert!(
        bad(JointTunings { huber: HuberConfig { c: -1.0, ..d.huber }, ..d }, "huber")
            .contains("estimator.huber.c")
    );
    assert!(
        bad(JointTunings { sagehusa: SageHusaConfig { b: 0.0 }, ..d }, "sagehusa")
            .contains("estimator.sagehusa.b")
    );
    assert!(
        bad(JointTunings { stf: StfConfig { beta: 0.0, ..d.stf }, ..d }, "stf")
            .contains("estimator.stf.beta")
    );
    assert!(
        bad(JointTunings { vbakf: VbakfConfig { tau: 0.0, ..d.vbakf }, ..d }, "vbakf")
            .contains("estimator.vbakf.tau")
    );
    assert!(
        bad(JointTunings { vbr: VbrConfig { alpha0: 0.0, ..d.vbr }, ..d }, "vbr")
            .contains("estimator.vbr.alpha0")
    );
    assert!(
        bad(JointTunings { iae: IaeConfig { window: 1, ..d.iae }, ..d }, "iae")
            .contains("estimator.iae.window")
    );
}
