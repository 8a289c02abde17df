use super::common::{config, is_spd, normal_state, reading};
use crate::support::Arm2;
use arekf_bench::ArmParams;
use arekf_bench::estimator::{
    ArekfConfig, Ekf, Estimator, EstimatorConfig, FilterError, Huber, HuberConfig, MeasureMode, Measurement,
    SageHusa, SageHusaConfig, Ukf, UkfConfig,
};
use arekf_bench::plant::{AnalyticPlant, Plant};
use arekf_bench::scenario::ScenarioSource;
use arekf_bench::{Mat4, State, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The exactly linear arm of `linear.rs`: no gravity, link 2's COM on joint 2.
fn linear_params() -> ArmParams {
    ArmParams { g: 0.0, lc2: 0.0, ..ArmParams::table_i() }
}

/// A random correlated SPD P₀ = A Aᵀ + 1e-3 I with A's entries in [−0.2, 0.2].
fn correlated_p0(rng: &mut ChaCha8Rng) -> Mat4 {
    let a = Mat4::from_fn(|_, _| rng.random_range(-0.2..0.2));
    a * a.transpose() + Mat4::identity() * 1e-3
}

/// The analytic plant with true parameters `truth_params`, RK4 at 1 ms, 5 substeps per
/// Ts = 5 ms, load `d`, process noise N(0, 1e-5 I4) per period and readings with noise
/// N(0, `r_true` I4); open-loop torque (gravity compensation at the nominal parameters, a small
/// sinusoid and damping). Calls `step` with (u, truth, reading) for `n` periods.
fn plant_run(
    truth_params: ArmParams,
    d: Vec2,
    r_true: f64,
    mode: MeasureMode,
    n: usize,
    seed: u64,
    mut step: impl FnMut(&Vec2, &State, &Measurement),
) {
    let nominal = ArmParams::table_i();
    let mut plant = AnalyticPlant::new(truth_params, 0.001, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for k in 0..n {
        let x = plant.state();
        let t = k as f64 * 0.005;
        let u = nominal.gravity_torque(&Vec2::new(x[0], x[1]))
            + Vec2::new(0.5 * t.sin(), 0.3 * (2.0 * t).cos())
            - Vec2::new(2.0 * x[2], 2.0 * x[3]);
        plant.step_period(&u, &d);
        plant.perturb(&normal_state(&mut rng, &State::repeat(1e-5_f64.sqrt())));
        let truth = plant.state();
        let z = reading(&truth, &normal_state(&mut rng, &State::repeat(r_true.sqrt())), mode);
        step(&u, &truth, &z);
    }
}

/// The unscented transform is exact for a linear map: on the linear arm (x⁺ = Φ x + B u) the
/// UKF's prediction is Φ P Φᵀ + Q and its update is the linear Kalman update, so over 200
/// predict + update steps from a random correlated P₀ it equals the EKF — which
/// `linear::ekf_equals_textbook_kalman_filter_on_linear_arm` checks against the textbook
/// Kalman filter — in both measurement modes. With α = 1e-3 the sigma points sit 2e-3σ from
/// the mean and the mean correction is a second difference of f weighted by 1/(2α²n) =
/// 1.25e5, so round-off in f reaches x⁻ amplified by that much: the measured worst relative
/// differences are 4.2e-10 in x̂ and 1.5e-11 in P (tolerances 2e-9 and 1e-10). With α = 1
/// (weights 1/8, no amplification) they are 1.6e-15 and 1.6e-14 (tolerance 1e-13).
#[test]
fn ukf_equals_kalman_filter_on_linear_arm() {
    for (alpha, tol_x, tol_p) in [(1e-3, 2e-9, 1e-10), (1.0, 1e-13, 1e-13)] {
        for mode in [MeasureMode::Full, MeasureMode::Position] {
            let (q, r) = (1e-4, 1e-2);
            let mut cfg = config(q, r, mode, ArekfConfig::default());
            cfg.process.params = linear_params();
            let ukf_cfg = UkfConfig { alpha, ..UkfConfig::default() };
            let mut ekf = Ekf::new(&cfg);
            let mut ukf = Ukf::new(&cfg, &ukf_cfg);
            let mut rng = ChaCha8Rng::seed_from_u64(51);
            let p0 = correlated_p0(&mut rng);
            let x0 = State::new(0.3, -0.2, 0.5, -1.0);
            ekf.reset4(&x0, &p0);
            ukf.reset4(&x0, &p0);
            let model = cfg.process;
            let mut truth = x0;
            let (mut worst_x, mut worst_p) = (0.0_f64, 0.0_f64);
            for k in 0..200 {
                let u = Vec2::new((k as f64 * 0.05).sin(), 0.5 * (k as f64 * 0.03).cos());
                truth = model.propagate(&truth, &u).0 + normal_state(&mut rng, &State::repeat(q.sqrt()));
                let z = reading(&truth, &normal_state(&mut rng, &State::repeat(r.sqrt())), mode);
                ekf.predict4(&u).unwrap();
                ukf.predict4(&u).unwrap();
                let dp = (ukf.p4() - ekf.p4()).abs().max() / ekf.p4().abs().max();
                worst_p = worst_p.max(dp);
                ekf.update(&z).unwrap();
                ukf.update(&z).unwrap();
                let dx = (ukf.x4() - ekf.x4()).abs().max() / ekf.x4().abs().max();
                let dp = (ukf.p4() - ekf.p4()).abs().max() / ekf.p4().abs().max();
                worst_x = worst_x.max(dx);
                worst_p = worst_p.max(dp);
            }
            eprintln!("α = {alpha:e} {mode:?}: worst relative |Δx| = {worst_x:e}, |ΔP| = {worst_p:e}");
            assert!(worst_x < tol_x && worst_p < tol_p, "α = {alpha:e} {mode:?}: {worst_x:e}, {worst_p:e}");
        }
    }
}

/// On the nonlinear arm (gravity, Coriolis; nominal parameters, true Q = 1e-5 I4 and
/// R = 1e-3 I4 told to both filters) the UKF is not the EKF: its estimate differs by far more
/// than the ≈ 1e-10 round-off seen on the linear arm (measured over 4000 steps: up to 2.6e-5
/// with full readings, 1.1e-3 with positions only), because the sigma points see the curvature
/// of f. It is no worse for it: per channel its RMSE against the truth is within 2 % of the
/// EKF's (measured: within 0.31 %). This is the check that the
/// linear-arm equality above is not the UKF secretly running the EKF's Jacobian.
#[test]
fn ukf_differs_from_ekf_on_nonlinear_arm_but_is_as_accurate() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = config(1e-5, 1e-3, mode, ArekfConfig::default());
        let mut ekf = Ekf::new(&cfg);
        let mut ukf = Ukf::new(&cfg, &UkfConfig::default());
        let p0 = Mat4::identity() * 1e-2;
        ekf.reset4(&State::zeros(), &p0);
        ukf.reset4(&State::zeros(), &p0);
        let mut worst = 0.0_f64;
        let (mut se_ekf, mut se_ukf) = (State::zeros(), State::zeros());
        plant_run(ArmParams::table_i(), Vec2::zeros(), 1e-3, mode, 4000, 52, |u, truth, z| {
            ekf.predict4(u).unwrap();
            ukf.predict4(u).unwrap();
            ekf.update(z).unwrap();
            ukf.update(z).unwrap();
            assert!(is_spd(&ukf.p4()));
            worst = worst.max((ukf.x4() - ekf.x4()).abs().max());
            se_ekf += (ekf.x4() - truth).map(|e| e * e);
            se_ukf += (ukf.x4() - truth).map(|e| e * e);
        });
        let ratio = State::from_fn(|i, _| (se_ukf[i] / se_ekf[i]).sqrt());
        eprintln!("{mode:?}: worst |x̂_ukf − x̂_ekf| = {worst:e}; RMSE ukf/ekf = {:?}", ratio.as_slice());
        assert!(worst > 1e-8, "{mode:?}: the UKF is the EKF to {worst:e}");
        assert!(ratio.iter().all(|r| (r - 1.0).abs() < 0.02), "{mode:?}: RMSE ratios {ratio}");
    }
}

/// A P without a Cholesky factor cannot give sigma points: predict is the typed error and the
/// filter is left as it was.
#[test]
fn ukf_without_cholesky_factor_is_a_typed_error() {
    let mut ukf = Ukf::new(&EstimatorConfig::default(), &UkfConfig::default());
    let mut p = Mat4::identity() * 1e-2;
    p[(3, 3)] = -1e-3;
    ukf.reset4(&State::new(0.1, 0.2, 0.0, 0.0), &p);
    assert_eq!(ukf.predict4(&Vec2::new(1.0, 0.0)), Err(FilterError::CovarianceNotPositiveDefinite));
    assert_eq!(ukf.p4(), p);
    assert_eq!(ukf.x4(), State::new(0.1, 0.2, 0.0, 0.0));
}

/// With the paper's R = 1e-1 I4 told against readings of variance 1e-3 (nominal analytic plant,
/// Q = 1e-5 I4 as true) every whitened innovation stays below c = 1.345 (checked at every step;
/// the largest measured is 0.42), so IRLS stops after one update with all weights 1 and the
/// Huber EKF equals the EKF bit for bit over 2000 steps, in both measurement modes. (On the
/// paper's mismatched run with Q = 1e-9 the premise fails: innovations reach 1.4 whitened σ.)
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality of the two filters is the fact under test
fn huber_equals_ekf_bit_for_bit_on_small_innovations() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = config(1e-5, 1e-1, mode, ArekfConfig::default());
        let c = HuberConfig::default().c;
        let mut ekf = Ekf::new(&cfg);
        let mut huber = Huber::new(&cfg, &HuberConfig::default());
        let p0 = Mat4::identity() * 1e-2;
        ekf.reset4(&State::zeros(), &p0);
        huber.reset4(&State::zeros(), &p0);
        let mut largest = 0.0_f64;
        plant_run(ArmParams::table_i(), Vec2::zeros(), 1e-3, mode, 2000, 53, |u, _truth, z| {
            ekf.predict4(u).unwrap();
            huber.predict4(u).unwrap();
            let prior = huber.x4();
            for i in 0..mode.dim() {
                let e = ((crate::support::y4(z)[i] - prior[i]) / cfg.r[i].sqrt()).abs();
                assert!(e < c, "whitened innovation {e} ≥ c: the premise of the test fails");
                largest = largest.max(e);
            }
            ekf.update(z).unwrap();
            huber.update(z).unwrap();
            assert_eq!(huber.weights(), &State::repeat(1.0));
            assert_eq!(huber.iterations(), 1);
            assert_eq!(ekf.x4(), huber.x4());
            assert_eq!(ekf.p4(), huber.p4());
            assert_eq!(ekf.nis4(), huber.nis4());
        });
        eprintln!("{mode:?}: largest whitened innovation {largest:.3} (c = {c})");
    }
}

/// One reading with a 1 rad outlier on q1 (R = 1e-3: about 32 standard deviations): the EKF
/// moves q̂1 most of the way to it, the Huber EKF a small fraction of that; the other channels
/// are updated essentially as the EKF does. The result is Huber's M-estimate: the gradient of
/// J(x) = ½(x − x⁻)ᵀP⁻⁻¹(x − x⁻) + Σ ρ_c(e_i), computed here with an explicit inverse, vanishes
/// at it, while it does not at the EKF's estimate.
#[test]
fn huber_moves_much_less_than_ekf_on_an_outlier() {
    let cfg = config(1e-5, 1e-3, MeasureMode::Full, ArekfConfig::default());
    let c = HuberConfig::default().c;
    let x0 = State::new(0.3, -0.2, 0.1, 0.0);
    let p0 = Mat4::identity() * 1e-3;
    let mut ekf = Ekf::new(&cfg);
    let mut huber = Huber::new(&cfg, &HuberConfig::default());
    ekf.reset4(&x0, &p0);
    huber.reset4(&x0, &p0);
    let u = Vec2::new(2.0, 0.5);
    ekf.predict4(&u).unwrap();
    huber.predict4(&u).unwrap();
    let (x_prior, p_prior) = (huber.x4(), huber.p4());
    let mut y = x_prior + State::new(0.0, 0.01, -0.02, 0.01);
    y[0] += 1.0;
    let z = Measurement::new(MeasureMode::Full, y.as_slice());
    ekf.update(&z).unwrap();
    huber.update(&z).unwrap();
    let ekf_move = (ekf.x4() - x_prior).abs();
    let huber_move = (huber.x4() - x_prior).abs();
    eprintln!(
        "q1 moves: EKF {:.4} rad, Huber {:.4} rad; weights {:?}; {} IRLS updates",
        ekf_move[0],
        huber_move[0],
        huber.weights().as_slice(),
        huber.iterations()
    );
    assert!(ekf_move[0] > 0.4, "EKF moved q̂1 by {}", ekf_move[0]);
    assert!(huber_move[0] < 0.1 * ekf_move[0], "Huber moved q̂1 by {} vs EKF {}", huber_move[0], ekf_move[0]);
    assert!(
        huber.weights()[0] < 0.1 && huber.weights().iter().skip(1).all(|w| w.to_bits() == 1.0_f64.to_bits())
    );
    assert!(huber.iterations() < HuberConfig::default().iterations, "IRLS did not converge");
    assert!(is_spd(&huber.p4()));
    let grad = |x: &State| {
        let mut g = p_prior.try_inverse().unwrap() * (x - x_prior);
        for i in 0..4 {
            let s = cfg.r[i].sqrt();
            g[i] -= ((y[i] - x[i]) / s).clamp(-c, c) / s;
        }
        g
    };
    let g_huber = grad(&huber.x4()).abs().max();
    let g_ekf = grad(&ekf.x4()).abs().max();
    eprintln!("|∇J| at the Huber estimate {g_huber:e}, at the EKF estimate {g_ekf:e}");
    assert!(g_huber < 1e-6 * g_ekf, "|∇J| = {g_huber:e} (EKF: {g_ekf:e})");
}

/// Sage–Husa with R told 100× too large (1e-1 against readings of variance 1e-3) on the
/// analytic plant with the nominal parameters, the true Q = 1e-5 I4 and no load: the R
/// estimate falls from 1e-1 to the true 1e-3. Over steps 2000–6000 of each of 4 runs, the
/// time-averaged estimate of every measured channel is within 10 % of 1e-3 (measured: within
/// 4.1 %, both modes); single-step values scatter with a standard deviation of 17–21 % of
/// 1e-3 (b = 0.97 remembers about 33 readings), so a single-step check would need ±60 %.
/// Unmeasured channels (position mode) keep the configured value.
#[test]
fn sagehusa_r_estimate_converges_to_true_r() {
    let r_true = 1e-3;
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        for seed in 0..4 {
            let cfg = config(1e-5, 1e-1, mode, ArekfConfig::default());
            let mut sh = SageHusa::new(&cfg, &SageHusaConfig::default());
            sh.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
            let (mut sum, mut sum_sq, mut n, mut k) = (State::zeros(), State::zeros(), 0.0, 0);
            plant_run(ArmParams::table_i(), Vec2::zeros(), r_true, mode, 6000, 54 + seed, |u, _truth, z| {
                sh.predict4(u).unwrap();
                sh.update(z).unwrap();
                assert!(sh.r_estimate().iter().all(|r| *r > 0.0));
                if k >= 2000 {
                    sum += sh.r_estimate();
                    sum_sq += sh.r_estimate().map(|r| r * r);
                    n += 1.0;
                }
                k += 1;
            });
            let mean = sum / n;
            let rel = State::from_fn(|i, _| mean[i] / r_true - 1.0);
            let sd = State::from_fn(|i, _| (sum_sq[i] / n - mean[i] * mean[i]).sqrt() / r_true);
            eprintln!(
                "{mode:?} seed {seed}: mean R̂ / R_true − 1 = {:?}, sd/R_true {:?}",
                rel.as_slice(),
                sd.as_slice()
            );
            for i in 0..mode.dim() {
                assert!(rel[i].abs() < 0.10, "{mode:?} seed {seed} channel {i}: mean R̂ = {:e}", mean[i]);
            }
            for i in mode.dim()..4 {
                assert_eq!(sh.r_estimate()[i].to_bits(), 1e-1_f64.to_bits(), "unmeasured channel adapted");
            }
        }
    }
}

/// The Sage–Husa recursion, checked step by step against the formula evaluated here:
/// d_k = (1 − b)/(1 − b^{k+1}), r̂ ← (1 − d_k) r̂ + d_k (ỹ_i² − P⁻_ii), with the fallback to the
/// previous value whenever that is ≤ 0. The first update (d_0 = 1) of a reading equal to the
/// prediction would set r̂ = −P⁻_ii < 0, so it falls back to the configured R exactly; `reset`
/// starts the recursion over.
#[test]
fn sagehusa_follows_its_recursion_and_falls_back_on_nonpositive_r() {
    let cfg = config(1e-2, 1e-2, MeasureMode::Full, ArekfConfig::default());
    let tuning = SageHusaConfig { b: 0.5 };
    let b = tuning.b;
    let mut sh = SageHusa::new(&cfg, &tuning);
    let mut fallbacks = 0;
    for _ in 0..2 {
        sh.reset4(&State::zeros(), &(Mat4::identity() * 1e-2));
        sh.predict4(&Vec2::zeros()).unwrap();
        let prior = sh.x4();
        sh.update(&Measurement::new(MeasureMode::Full, prior.as_slice())).unwrap();
        assert_eq!(sh.r_estimate(), &cfg.r, "the first update's fallback");
        let mut want = cfg.r;
        let mut k = 1;
        plant_run(ArmParams::table_i(), Vec2::zeros(), 1e-3, MeasureMode::Full, 200, 55, |u, _truth, z| {
            sh.predict4(u).unwrap();
            let (x_prior, p_prior) = (sh.x4(), sh.p4());
            sh.update(z).unwrap();
            let d = (1.0 - b) / (1.0 - b.powi(k + 1));
            for i in 0..4 {
                let nu = crate::support::y4(z)[i] - x_prior[i];
                let cand = (1.0 - d) * want[i] + d * (nu * nu - p_prior[(i, i)]);
                if cand > 0.0 {
                    want[i] = cand;
                } else {
                    fallbacks += 1;
                }
            }
            let got = sh.r_estimate();
            assert!((got - want).abs().max() <= 1e-12 * want.abs().max(), "k = {k}: {got} vs {want}");
            k += 1;
        });
    }
    eprintln!("fallbacks in 2 × 200 steps: {fallbacks}");
    assert!(fallbacks > 0, "the fallback branch was not exercised");
}

/// The new sections read from a scenario with defaults, pass into the estimators'
/// configuration, and are range-checked with the key named; unknown keys are rejected.
#[test]
fn extra_estimator_tuning_reads_from_scenario_and_is_validated() {
    let resolve = |sets: &[&str]| {
        let mut src = ScenarioSource::load("paper").unwrap();
        for s in sets {
            src.set(s).unwrap();
        }
        src.resolve(&arekf_bench::estimator::Registry::new())
    };
    let tunings = |sc: arekf_bench::scenario::Scenario| {
        let e = &sc.estimator;
        (
            e.tuning_of::<UkfConfig>("ukf").unwrap(),
            e.tuning_of::<HuberConfig>("huber").unwrap(),
            e.tuning_of::<SageHusaConfig>("sagehusa").unwrap(),
        )
    };
    let (ukf, huber, sagehusa) = tunings(resolve(&[]).unwrap());
    assert_eq!(ukf, UkfConfig::default());
    assert_eq!(huber, HuberConfig::default());
    assert_eq!(sagehusa, SageHusaConfig::default());
    assert_eq!((ukf.alpha, ukf.beta, ukf.kappa), (1e-3, 2.0, 0.0));
    assert_eq!((huber.c, huber.iterations, sagehusa.b), (1.345, 10, 0.97));
    let (ukf, huber, sagehusa) = tunings(
        resolve(&[
            "estimator.ukf.alpha=0.5",
            "estimator.ukf.kappa=-1",
            "estimator.huber.c=2",
            "estimator.huber.iterations=3",
            "estimator.sagehusa.b=1",
        ])
        .unwrap(),
    );
    assert_eq!(ukf, UkfConfig { alpha: 0.5, kappa: -1.0, ..UkfConfig::default() });
    assert_eq!(huber, HuberConfig { c: 2.0, iterations: 3 });
    assert_eq!(sagehusa, SageHusaConfig { b: 1.0 });
    for (set, key) in [
        ("estimator.ukf.alpha=0", "estimator.ukf.alpha"),
        ("estimator.ukf.alpha=1.5", "estimator.ukf.alpha"),
        ("estimator.ukf.beta=-1", "estimator.ukf.beta"),
        ("estimator.ukf.kappa=-4", "estimator.ukf.kappa"),
        ("estimator.huber.c=0", "estimator.huber.c"),
        ("estimator.huber.c=nan", "estimator.huber.c"),
        ("estimator.huber.iterations=0", "estimator.huber.iterations"),
        ("estimator.sagehusa.b=0", "estimator.sagehusa.b"),
        ("estimator.sagehusa.b=1.01", "estimator.sagehusa.b"),
        ("estimator.huber.k=1", "estimator.huber"),
    ] {
        match resolve(&[set]) {
            Err(arekf_bench::Error::Scenario { key: k, .. }) => assert!(k.starts_with(key), "{set}: key {k}"),
            other => panic!("{set}: {other:?}"),
        }
    }
}

/// The Jacobian-free state map `ProcessModel::step` (used by the UKF's sigma points) is
/// bit-identical to the state half of `propagate`, for every discretization.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn process_step_equals_propagate_state_bit_for_bit() {
    use arekf_bench::estimator::{Discretization, ProcessModel};
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for discretization in [Discretization::Euler, Discretization::Rk4, Discretization::SemiImplicit] {
        let model = ProcessModel { discretization, ..ProcessModel::default() };
        for _ in 0..200 {
            let x = State::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(-5.0..5.0),
            );
            let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
            assert_eq!(model.step(&x, &u), model.propagate(&x, &u).0, "{discretization:?} at {x:?}");
        }
    }
}
