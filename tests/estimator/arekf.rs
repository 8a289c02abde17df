use super::common::{config, is_spd, normal_state, reading, tuning};
use crate::support::Arm2;
use crate::support::build;
use arekf_bench::ArmParams;
use arekf_bench::estimator::Tuning;
use arekf_bench::estimator::{
    Arekf, ArekfConfig, ArekfVariant, Branch, Ekf, Estimator, EstimatorConfig, HINF_GAMMA_RAISE, MeasureMode,
    SwitchTest,
};
use arekf_bench::plant::{AnalyticPlant, Plant};
use arekf_bench::{Mat4, State, Vec2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// α so small that tr(P_y⁻) > α·tr(P̄) (trace test) and λ_max(…) ≤ 1/α (eig test) always
/// hold: the EKF branch every step.
const ALPHA_NEVER_ROBUST: f64 = 1e-12;
/// α so large that the robust branch runs every step.
const ALPHA_ALWAYS_ROBUST: f64 = 1e12;

/// The paper's filter noise (Q = 1e-9 I4, R = 1e-1 I4) with a 1.5 kg true m2 and a constant
/// load d = (1, 0.5) N·m, on the analytic plant with RK4 at 1 ms: a run with real innovation
/// mismatch. Calls `step` with (u, reading, truth) for `n` periods.
fn paper_like_run(
    mode: MeasureMode,
    n: usize,
    seed: u64,
    mut step: impl FnMut(&Vec2, &State, &arekf_bench::estimator::Measurement),
) {
    let truth_params = ArmParams { m2: 1.5, ..ArmParams::table_i() };
    let nominal = ArmParams::table_i();
    let mut plant = AnalyticPlant::new(truth_params, 0.001, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d = Vec2::new(1.0, 0.5);
    for k in 0..n {
        let x = plant.state();
        let t = k as f64 * 0.005;
        let q = Vec2::new(x[0], x[1]);
        let u = nominal.gravity_torque(&q) + Vec2::new(0.5 * t.sin(), 0.3 * (2.0 * t).cos())
            - Vec2::new(2.0 * x[2], 2.0 * x[3]);
        plant.step_period(&u, &d);
        plant.perturb(&normal_state(&mut rng, &State::repeat(1e-5_f64.sqrt())));
        let truth = plant.state();
        let z = reading(&truth, &normal_state(&mut rng, &State::repeat(1e-3_f64.sqrt())), mode);
        step(&u, &truth, &z);
    }
}

fn paper_cfg(mode: MeasureMode, arekf: ArekfConfig) -> super::common::Paper {
    config(1e-9, 1e-1, mode, arekf)
}

/// An AREKF whose switch always picks the EKF branch (α = 1e-12, trace and eig tests, every
/// variant, both measurement modes) equals the EKF bit for bit over 2000 steps of a run with
/// model mismatch and a load disturbance.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality of the two filters is the fact under test
fn arekf_that_never_switches_equals_ekf_bit_for_bit() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        for test in [SwitchTest::Trace, SwitchTest::Eig] {
            for variant in [ArekfVariant::Fading, ArekfVariant::Literal, ArekfVariant::Hinf] {
                let cfg = paper_cfg(mode, tuning(variant, test, ALPHA_NEVER_ROBUST));
                let mut ekf = Ekf::new(&cfg);
                let mut arekf = Arekf::new(&cfg, &cfg.arekf);
                let p0 = Mat4::identity() * 1e-2;
                ekf.reset4(&State::zeros(), &p0);
                arekf.reset4(&State::zeros(), &p0);
                paper_like_run(mode, 2000, 31, |u, _truth, z| {
                    ekf.predict4(u).unwrap();
                    arekf.predict4(u).unwrap();
                    ekf.update(z).unwrap();
                    arekf.update(z).unwrap();
                    assert_eq!(arekf.extras().branch, Branch::Ekf);
                    assert_eq!(ekf.x4(), arekf.x4());
                    assert_eq!(ekf.p4(), arekf.p4());
                    assert_eq!(ekf.nis4(), arekf.nis4());
                });
            }
        }
    }
}

/// With the paper's tuning (Table II) on a run with model mismatch, the robust branch does
/// fire on some steps and not on others (so the never-switching test above is not vacuous),
/// and the AREKF then differs from the EKF.
#[test]
fn table_ii_arekf_uses_both_branches_on_a_mismatched_run() {
    for test in [SwitchTest::Trace, SwitchTest::Eig] {
        let cfg = paper_cfg(MeasureMode::Full, tuning(ArekfVariant::Fading, test, 0.9));
        let mut ekf = Ekf::new(&cfg);
        let mut arekf = Arekf::new(&cfg, &cfg.arekf);
        ekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
        arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
        let (mut robust, mut steps) = (0, 0);
        paper_like_run(MeasureMode::Full, 2000, 32, |u, _truth, z| {
            ekf.predict4(u).unwrap();
            arekf.predict4(u).unwrap();
            ekf.update(z).unwrap();
            arekf.update(z).unwrap();
            steps += 1;
            robust += usize::from(arekf.extras().branch == Branch::Robust);
        });
        assert!(robust > 0 && robust < steps, "{test:?}: robust on {robust} of {steps} steps");
        assert!((ekf.x4() - arekf.x4()).abs().max() > 0.0);
    }
}

/// `fading` with λ = 1 (Ξ = P⁻/1 = P⁻) equals the EKF bit for bit, even with the robust
/// branch forced on every step (α = 1e12): division by 1 is exact in IEEE arithmetic and the
/// robust branch shares the EKF's update code. The same holds for `literal` (Ξ = 1·P⁻).
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality of the two filters is the fact under test
fn fading_and_literal_with_lambda_one_equal_ekf_bit_for_bit() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        for variant in [ArekfVariant::Fading, ArekfVariant::Literal] {
            let arekf_cfg =
                ArekfConfig { lambda: 1.0, ..tuning(variant, SwitchTest::Trace, ALPHA_ALWAYS_ROBUST) };
            let cfg = paper_cfg(mode, arekf_cfg);
            let mut ekf = Ekf::new(&cfg);
            let mut arekf = Arekf::new(&cfg, &cfg.arekf);
            ekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
            arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
            paper_like_run(mode, 1000, 33, |u, _truth, z| {
                ekf.predict4(u).unwrap();
                arekf.predict4(u).unwrap();
                ekf.update(z).unwrap();
                arekf.update(z).unwrap();
                assert_eq!(arekf.extras().branch, Branch::Robust);
                assert_eq!(ekf.x4(), arekf.x4());
                assert_eq!(ekf.p4(), arekf.p4());
            });
        }
    }
}

/// A robust `fading` step is exactly an EKF update with prior covariance P⁻/λ, and a robust
/// `literal` step one with prior λP⁻ (docs/estimators.md), bit for bit, in both modes.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the fact under test
fn robust_step_is_an_ekf_update_with_the_variants_prior() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        for variant in [ArekfVariant::Fading, ArekfVariant::Literal] {
            let cfg = paper_cfg(mode, tuning(variant, SwitchTest::Trace, ALPHA_ALWAYS_ROBUST));
            let lambda = cfg.arekf.lambda;
            let mut arekf = Arekf::new(&cfg, &cfg.arekf);
            arekf.reset4(&State::new(0.1, 0.2, 0.0, 0.0), &(Mat4::identity() * 1e-2));
            paper_like_run(mode, 300, 34, |u, _truth, z| {
                arekf.predict4(u).unwrap();
                let (x_prior, p_prior) = (arekf.x4(), arekf.p4());
                let xi = match variant {
                    ArekfVariant::Fading => p_prior / lambda,
                    _ => p_prior * lambda,
                };
                let mut ekf = Ekf::new(&cfg);
                ekf.reset4(&x_prior, &xi);
                ekf.update(z).unwrap();
                arekf.update(z).unwrap();
                assert_eq!(arekf.extras().branch, Branch::Robust);
                assert_eq!(ekf.x4(), arekf.x4());
                assert_eq!(ekf.p4(), arekf.p4());
            });
        }
    }
}

/// `hinf` with Table II's γ = 0.001 is infeasible for P ~ 1e-2 (γ² = 1e-6 ≤ λ_max(P⁻)), so
/// every robust step raises γ to 1.1·√λ_max(P⁻) and records it; the posterior equals
/// the information form ((P⁻⁻¹ − γ⁻² I) + Gᵀ R⁻¹ G)⁻¹ to round-off, and P stays symmetric
/// positive definite over 2000 steps in both modes.
#[test]
fn hinf_raises_infeasible_gamma_and_keeps_p_positive_definite() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = paper_cfg(mode, tuning(ArekfVariant::Hinf, SwitchTest::Trace, ALPHA_ALWAYS_ROBUST));
        assert_eq!(cfg.arekf.gamma.to_bits(), 0.001_f64.to_bits());
        let r = cfg.r;
        let mut arekf = Arekf::new(&cfg, &cfg.arekf);
        arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
        let m = mode.dim();
        paper_like_run(mode, 2000, 35, |u, _truth, z| {
            arekf.predict4(u).unwrap();
            let p_prior = arekf.p4();
            let lmax = p_prior.symmetric_eigenvalues().max();
            arekf.update(z).unwrap();
            let d = arekf.extras();
            let d_gamma = d.gamma.unwrap_or(f64::NAN);
            assert_eq!(d.branch, Branch::Robust);
            assert!(0.001_f64.powi(2) <= lmax);
            let want = HINF_GAMMA_RAISE * lmax.sqrt();
            assert!((d_gamma - want).abs() <= 1e-12 * want, "γ = {d_gamma} vs {want}");
            let p = arekf.p4();
            assert!(is_spd(&p), "P = {p}");
            // Information form with explicit inverses, as an independent reference.
            let info = p_prior.try_inverse().unwrap() - Mat4::identity() / (d_gamma * d_gamma)
                + Mat4::from_fn(|i, j| if i == j && i < m { 1.0 / r[i] } else { 0.0 });
            let p_ref = info.try_inverse().unwrap();
            let rel = (p - p_ref).abs().max() / p_ref.abs().max();
            assert!(rel < 1e-8, "relative |P − P_info| = {rel:e}");
        });
    }
}

/// `hinf` with a feasible γ (γ² > λ_max(P⁻)) keeps that γ and uses Ξ = (P⁻⁻¹ − γ⁻² I)⁻¹.
#[test]
fn hinf_keeps_feasible_gamma() {
    let cfg = paper_cfg(
        MeasureMode::Full,
        ArekfConfig { gamma: 1.0, ..tuning(ArekfVariant::Hinf, SwitchTest::Trace, ALPHA_ALWAYS_ROBUST) },
    );
    let mut arekf = Arekf::new(&cfg, &cfg.arekf);
    arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
    paper_like_run(MeasureMode::Full, 200, 36, |u, _truth, z| {
        arekf.predict4(u).unwrap();
        let p_prior = arekf.p4();
        let x_prior = arekf.x4();
        arekf.update(z).unwrap();
        assert_eq!(arekf.extras().gamma.unwrap_or(f64::NAN).to_bits(), 1.0_f64.to_bits());
        let xi = (p_prior.try_inverse().unwrap() - Mat4::identity()).try_inverse().unwrap();
        let mut ekf = Ekf::new(&cfg);
        ekf.reset4(&x_prior, &xi);
        ekf.update(z).unwrap();
        let rel = (ekf.p4() - arekf.p4()).abs().max() / ekf.p4().abs().max();
        assert!(rel < 1e-10, "relative |ΔP| = {rel:e}");
    });
}

/// P̄ follows docs/estimators.md: P̄_0 = ỹỹᵀ on the first update, then P̄_t = (ρ P̄_{t−1} + ỹỹᵀ)/(ρ + 1),
/// and `reset` starts it over.
#[test]
fn innovation_estimate_follows_the_spec_recursion() {
    let cfg = paper_cfg(MeasureMode::Full, ArekfConfig::default());
    let rho = cfg.arekf.rho;
    let mut arekf = Arekf::new(&cfg, &cfg.arekf);
    for _ in 0..2 {
        arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
        let mut want = Mat4::zeros();
        let mut first = true;
        paper_like_run(MeasureMode::Full, 50, 37, |u, _truth, z| {
            arekf.predict4(u).unwrap();
            arekf.update(z).unwrap();
            let nu = State::from_column_slice(arekf.diagnostics().innovation());
            let yy = nu * nu.transpose();
            want = if first { yy } else { (want * rho + yy) / (rho + 1.0) };
            first = false;
            let got = arekf.innovation_estimate();
            assert!((got - want).abs().max() <= 1e-15 * want.abs().max());
        });
    }
}

/// The trace test picks the EKF branch exactly when tr(P_y⁻) > α·tr(P̄_t): a reading far off
/// the prediction turns the robust branch on.
#[test]
fn trace_test_switches_on_a_large_innovation() {
    let cfg = paper_cfg(MeasureMode::Full, ArekfConfig::default());
    let mut arekf = Arekf::new(&cfg, &cfg.arekf);
    arekf.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
    arekf.predict4(&Vec2::new(0.0, 0.0)).unwrap();
    let x = arekf.x4();
    let near = reading(&x, &State::repeat(1e-3), MeasureMode::Full);
    arekf.update(&near).unwrap();
    assert_eq!(arekf.extras().branch, Branch::Ekf);
    arekf.predict4(&Vec2::new(0.0, 0.0)).unwrap();
    let x = arekf.x4();
    let far = reading(&x, &State::repeat(2.0), MeasureMode::Full);
    arekf.update(&far).unwrap();
    assert_eq!(arekf.extras().branch, Branch::Robust);
}

/// Out-of-range AREKF tuning is rejected with the scenario key named; Table II passes.
#[test]
fn arekf_config_validation_names_the_key() {
    assert!(ArekfConfig::default().validate().is_ok());
    let cases = [
        (ArekfConfig { rho: 0.0, ..ArekfConfig::default() }, "estimator.arekf.rho"),
        (ArekfConfig { rho: 1.5, ..ArekfConfig::default() }, "estimator.arekf.rho"),
        (ArekfConfig { alpha: -1.0, ..ArekfConfig::default() }, "estimator.arekf.alpha"),
        (ArekfConfig { lambda: 1.2, ..ArekfConfig::default() }, "estimator.arekf.lambda"),
        (ArekfConfig { gamma: f64::NAN, ..ArekfConfig::default() }, "estimator.arekf.gamma"),
        (ArekfConfig { rho: f64::NAN, ..ArekfConfig::default() }, "estimator.arekf.rho"),
    ];
    for (cfg, key) in cases {
        match cfg.validate() {
            Err(arekf_bench::Error::Scenario { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{cfg:?}: {other:?}"),
        }
    }
    let hinf = ArekfConfig { lambda: 1.2, variant: ArekfVariant::Hinf, ..ArekfConfig::default() };
    assert!(hinf.validate().is_ok(), "λ > 1 is allowed for hinf, which does not use it");
}

/// The AREKF tuning reads from TOML with lowercase enum names, fills missing keys from
/// Table II, and rejects unknown keys.
#[test]
fn arekf_config_deserializes_with_defaults_and_rejects_unknown_keys() {
    let cfg: ArekfConfig = toml::from_str("variant = \"hinf\"\ntest = \"eig\"\nrho = 0.5").unwrap();
    assert_eq!(
        cfg,
        ArekfConfig {
            variant: ArekfVariant::Hinf,
            test: SwitchTest::Eig,
            rho: 0.5,
            ..ArekfConfig::default()
        }
    );
    assert!(toml::from_str::<ArekfConfig>("rh0 = 0.5").is_err());
    assert!(toml::from_str::<ArekfConfig>("variant = \"Fading\"").is_err());
}

/// A non-finite reading is a typed error that leaves the filter's state untouched (no NaN
/// carried on), for every estimator the factory builds; an unknown name builds nothing.
#[test]
fn nonfinite_reading_is_an_error_and_changes_nothing() {
    let cfg = EstimatorConfig::default();
    for name in crate::support::estimator_names() {
        let mut e = build(name, &cfg);
        e.reset4(&State::new(0.1, 0.2, 0.3, 0.4), &(Mat4::identity() * 1e-2));
        e.predict4(&Vec2::new(1.0, 0.0)).unwrap();
        let (x, p) = (e.x4(), e.covariance().map(arekf_bench::estimator::mat4_of));
        let mut y = State::repeat(0.1);
        y[1] = f64::NAN;
        let z = arekf_bench::estimator::Measurement::new(MeasureMode::Full, y.as_slice());
        if let Some(o) = e.oracle() {
            o.observe_truth(y.as_slice());
        }
        assert!(e.update(&z).is_err(), "{name}");
        assert_eq!(e.x4(), x, "{name}");
        assert_eq!(e.covariance().map(arekf_bench::estimator::mat4_of), p, "{name}");
        assert!(e.predict4(&Vec2::new(f64::INFINITY, 0.0)).is_err() || e.covariance().is_none(), "{name}");
    }
    assert!(arekf_bench::estimator::Registry::new().build("no-such-estimator", &cfg, None).is_err());
}

/// The baselines: `raw` returns the reading (full mode) or the reading with backward-difference
/// velocities over the periods since the last reading (position mode); `truth` returns the true
/// state; neither has a covariance and both report NaN NIS.
#[test]
fn baselines_return_reading_or_truth() {
    let cfg = EstimatorConfig::default();
    let ts = cfg.process.ts;
    let mut raw = build("raw", &cfg);
    let x0 = State::new(0.1, 0.2, 0.0, 0.0);
    raw.reset4(&x0, &Mat4::identity());
    raw.predict4(&Vec2::zeros()).unwrap();
    let y = State::new(0.11, 0.18, 0.0, 0.0);
    raw.update(&arekf_bench::estimator::Measurement::new(MeasureMode::Position, &y.as_slice()[..2])).unwrap();
    let want = State::new(0.11, 0.18, (0.11 - 0.1) / ts, (0.18 - 0.2) / ts);
    assert!((raw.x4() - want).abs().max() < 1e-12);
    raw.predict4(&Vec2::zeros()).unwrap();
    raw.predict4(&Vec2::zeros()).unwrap(); // a dropped reading in between
    let y2 = State::new(0.13, 0.18, 0.0, 0.0);
    raw.update(&arekf_bench::estimator::Measurement::new(MeasureMode::Position, &y2.as_slice()[..2]))
        .unwrap();
    assert!((raw.x4()[2] - 0.02 / (2.0 * ts)).abs() < 1e-9);
    let full = State::new(1.0, 2.0, 3.0, 4.0);
    raw.update(&arekf_bench::estimator::Measurement::new(MeasureMode::Full, full.as_slice())).unwrap();
    assert_eq!(raw.x4(), full);
    assert!(raw.covariance().is_none() && raw.nis4().is_nan());

    let mut truth = build("truth", &cfg);
    truth.reset4(&x0, &Mat4::identity());
    truth.predict4(&Vec2::zeros()).unwrap();
    let x = State::new(-1.0, 0.5, 0.25, 2.0);
    truth.oracle().expect("truth is an oracle").observe_truth(x.as_slice());
    truth.update(&arekf_bench::estimator::Measurement::new(MeasureMode::Full, full.as_slice())).unwrap();
    assert_eq!(truth.x4(), x);
    // Between readings the oracle holds the state of the last one.
    truth.predict4(&Vec2::zeros()).unwrap();
    truth.oracle().expect("truth is an oracle").observe_truth(full.as_slice());
    assert_eq!(truth.x4(), x);
    // Only the oracle has the truth path.
    assert!(raw.oracle().is_none() && build("ekf", &cfg).oracle().is_none());
    assert!(truth.covariance().is_none() && truth.nis4().is_nan());
}
