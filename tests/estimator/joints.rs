//! Filters for arms with n joints on MuJoCo as the nominal model (docs/nominal-model.md,
//! docs/estimators.md): the n-joint EKF at n = 2 against the two-link MuJoCo-model EKF, the
//! Panda's forward-difference F against central differences, χ² consistency of the Panda EKF
//! on its own model, the UKF against the EKF, the n-joint baselines, and the refusals.

use super::fixture_io::{DIR, MODES, parse_inputs};
use crate::support::{
    PANDA_HOME as HOME, panda_gravity_at_home as gravity_at_home, panda_model, panda_noise as noise,
    panda_nominal,
};
use arekf_bench::estimator::{
    EkfRule, Estimator, EstimatorConfig, FilterError, Innovation, JointRaw, JointTruth, Kalman, KalmanCore,
    MeasureMode, Measurement, Propagate, UpdateRule,
};
use arekf_bench::plant::{Integrator, JointChoice, JointTunings, MujocoProcess, joint_estimator};
use arekf_bench::{MujocoPlant, PlantOverrides, State};
use mujoco_rs::prelude::MjModel;
use nalgebra::{DMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The two-link arm's period, s.
const TS: f64 = 0.005;
/// The Panda's period here: its own 2 ms step.
const PANDA_TS: f64 = 0.002;
fn panda(ts: f64) -> MujocoProcess {
    panda_nominal(ts)
}

/// The two-link EKF whose time update propagates with the MuJoCo nominal model through
/// `Propagate<4>` (the rule of tests/estimator/nominal_model.rs).
#[derive(Debug, Clone)]
struct MujocoPredict(MujocoProcess);

impl UpdateRule<4> for MujocoPredict {
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<4>,
        y: &State,
    ) -> Result<Innovation<M>, FilterError> {
        UpdateRule::<4>::update::<M>(&mut EkfRule, core, y)
    }

    fn predict(&mut self, core: &mut KalmanCore<4>, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let (xp, f) = self.0.propagate_n(core.x(), u, dt);
        core.time_update(xp, &f, dt)
    }
}

/// The n-joint EKF at n = 2 (`joint_estimator("ekf", 2, …)` over `MujocoProcess::for_arm` of
/// the Table I file) gives the two-link MuJoCo-model EKF's x̂, P, NIS and NEES bit for bit
/// over the recorded (u, y) of tests/fixtures/core_inputs.csv, in both modes: the same MuJoCo
/// steps (the two-link path disables the constraint stage, which has no rows on this arm),
/// the same forward differences, the same core.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn joint_ekf_at_two_joints_is_the_two_link_mujoco_ekf_bit_for_bit() {
    let text = std::fs::read_to_string(format!("{DIR}/core_inputs.csv")).unwrap();
    for mode in MODES {
        let inputs = parse_inputs(&text, mode);
        let cfg = EstimatorConfig { mode, ..EstimatorConfig::default() };
        let two_link = MujocoProcess::new(
            MujocoPlant::load_model(None).unwrap(),
            &JointChoice::Auto,
            &PlantOverrides::default(),
            TS,
            Integrator::Euler,
        )
        .unwrap();
        let mut reference = Kalman::with_rule(&cfg, MujocoPredict(two_link));
        let nominal =
            || MujocoProcess::for_arm(MujocoPlant::load_model(None).unwrap(), TS, Integrator::Euler);
        let mut joint = joint_estimator(
            "ekf",
            2,
            TS,
            nominal,
            cfg.q.as_slice(),
            cfg.r.as_slice(),
            &JointTunings::default(),
        )
        .unwrap();
        let (x0, p0) = ([0.05, -0.05, 0.0, 0.0], DMatrix::<f64>::identity(4, 4) * 1e-2);
        reference.reset(&x0, p0.as_view());
        joint.reset(&x0, p0.as_view());
        for (k, (u, z)) in inputs.iter().enumerate() {
            reference.step(u.as_slice(), TS, z.as_ref()).unwrap();
            joint.step(u.as_slice(), TS, z.as_ref()).unwrap();
            assert_eq!(reference.estimate(), joint.estimate(), "{mode:?} period {k}");
            assert_eq!(reference.covariance().unwrap(), joint.covariance().unwrap(), "{mode:?} period {k}");
            assert_eq!(reference.diagnostics(), joint.diagnostics(), "{mode:?} period {k}");
            let e = [1e-3, -2e-3, 3e-2, -1e-2];
            assert_eq!(reference.nees(&e), joint.nees(&e), "{mode:?} period {k}");
        }
    }
}

/// Seeded Panda states near `home` (±0.2 rad, ±0.5 rad/s) and torques (±5 N·m, ±1 N·m on the
/// wrist's last two joints), away from the joint limits.
fn panda_samples(seed: u64, count: usize) -> Vec<(SVector<f64, 14>, [f64; 7])> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let x = SVector::<f64, 14>::from_fn(|i, _| {
                if i < 7 { HOME[i] + rng.random_range(-0.2..0.2) } else { rng.random_range(-0.5..0.5) }
            });
            let u = std::array::from_fn(|j| {
                if j < 5 { rng.random_range(-5.0..5.0) } else { rng.random_range(-1.0..1.0) }
            });
            (x, u)
        })
        .collect()
}

// The forward difference's error against central differences (both ε = 1e-6): truncation
// ε/2·|∂²x⁺/∂x²| plus rounding ≈ 2.2e-16·|x⁺|/ε ≈ 7e-10 (|x⁺| ≲ 3 rad); central's own error
// is ε²/6·|x⁺‴| and rounding, ≲ 1e-9. Measured (--nocapture): printed below. F's entries are
// O(1) on the diagonal and Ts = 2 ms in the q–q̇ block; a column of F that missed one
// integration term (h ∂q̈/∂q, of order h·|M⁻¹ ∂τ/∂q| ≈ 1e-2 here) is far outside the bound.
const PANDA_JACOBIAN_TOL: f64 = 1e-6;

/// At n = 7 on the Panda, the EKF's F (forward differences, 2n + 1 = 15 steps, written into
/// the static 14×14 F) equals a central-difference Jacobian of the same MuJoCo step
/// (29 steps) to the finite-difference error at 50 seeded states and torques; x⁺ is the
/// step itself, and the slice form equals the static one.
#[test]
#[allow(clippy::float_cmp)] // x⁺ is the same step: equality is the claim
fn panda_forward_difference_jacobian_equals_central_differences() {
    let mut mj = panda(PANDA_TS);
    assert_eq!((mj.joints(), mj.ts()), (7, PANDA_TS));
    let (mut worst, mut coupling) = (0.0_f64, 0.0_f64);
    for (x, u) in panda_samples(71, 50) {
        let (xn, f) = mj.propagate_n_mut(&x, &u);
        assert_eq!(xn, mj.step_n_mut(&x, &u));
        let mut central = nalgebra::SMatrix::<f64, 14, 14>::zeros();
        for j in 0..14 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += 1e-6;
            xm[j] -= 1e-6;
            central.set_column(j, &((mj.step_n_mut(&xp, &u) - mj.step_n_mut(&xm, &u)) / (xp[j] - xm[j])));
        }
        worst = worst.max((f - central).amax());
        // The velocity rows' position columns (h ∂q̈/∂q): what the bound must be able to see.
        coupling = coupling.max(central.view((7, 0), (7, 7)).amax());
        let (mut xs, mut fs) = ([0.0; 14], [0.0; 196]);
        mj.propagate_into(x.as_slice(), &u, &mut xs, &mut fs).unwrap();
        assert_eq!((xs.as_slice(), fs.as_slice()), (xn.as_slice(), f.as_slice()));
    }
    println!(
        "Panda F: forward vs central differences max |ΔF| {worst:.3e} (largest h ∂q̈/∂q entry {coupling:.3e})"
    );
    assert!(worst < PANDA_JACOBIAN_TOL, "max |ΔF| = {worst:e}");
    assert!(coupling > 100.0 * PANDA_JACOBIAN_TOL, "the bound must see the coupling: {coupling:e}");
}

/// z for the 97.5 % quantile of the standard normal.
const Z975: f64 = 1.959_963_984_540_054;

/// Wilson–Hilferty χ² quantile with `k` degrees of freedom at the standard-normal quantile `z`
/// (as tests/estimator/consistency.rs).
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// One matched run's per-step NEES, NIS and m (`filter` over `steps` periods): the plant is the
/// nominal model itself stepped from x(0) = (home, 0) with w ~ N(0, Q) added each period, the
/// readings y = x + v with v ~ N(0, R), and the torque gravity at home plus a PD hold on the
/// true state (the filter is given u, so how u is chosen does not matter for consistency). The
/// estimate starts from a draw of N(x(0), P0), P0 = diag(1e-6, 1e-4).
fn matched_run(
    filter: &mut dyn Estimator,
    mode: MeasureMode,
    seed: u64,
    steps: usize,
) -> Vec<(f64, f64, usize)> {
    let mut plant = panda(PANDA_TS);
    let (q, r) = noise();
    let g = gravity_at_home();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = |var: f64| var.sqrt() * rng.sample::<f64, _>(StandardNormal);
    let mut x = SVector::<f64, 14>::from_fn(|i, _| if i < 7 { HOME[i] } else { 0.0 });
    let p0: [f64; 14] = std::array::from_fn(|i| if i < 7 { 1e-6 } else { 1e-4 });
    let x0: Vec<f64> = (0..14).map(|i| x[i] + normal(p0[i])).collect();
    filter.reset(&x0, DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&p0)).as_view());
    let m = mode.dim_for(7);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let u: [f64; 7] = std::array::from_fn(|j| {
            let (kp, kd) = if j < 5 { (50.0, 5.0) } else { (5.0, 0.5) };
            g[j] + kp * (HOME[j] - x[j]) - kd * x[7 + j]
        });
        x = plant.step_n_mut(&x, &u);
        for i in 0..14 {
            x[i] += normal(q[i]);
        }
        let y: Vec<f64> = (0..m).map(|i| x[i] + normal(r[i])).collect();
        filter.step(&u, PANDA_TS, Some(&Measurement::new(mode, &y))).unwrap();
        let e: Vec<f64> = filter.estimate().iter().zip(x.iter()).map(|(a, b)| a - b).collect();
        let d = filter.diagnostics();
        out.push((filter.nees(&e).unwrap(), d.nis().unwrap(), d.m()));
    }
    out
}

/// NEES and NIS statistics of M matched runs of the Panda EKF told Q·`q_scale`.
#[derive(Debug)]
struct Chi2 {
    /// Mean NEES / 14 over all runs and steps, and the half-width of its 95 % confidence
    /// interval from the spread of the M runs' own means (runs are independent; a run's steps
    /// are not).
    anees: f64,
    anees_ci: f64,
    /// Fraction of steps whose M-run average NEES lies in its per-step 95 % band (reported).
    inside: f64,
    /// Mean NIS / m over all runs and steps, and its pooled 95 % band.
    anis: f64,
    nis_band: (f64, f64),
}

fn chi2_runs(mode: MeasureMode, runs: usize, steps: usize, q_scale: f64) -> Chi2 {
    let (q, r) = noise();
    let told: Vec<f64> = q.iter().map(|v| v * q_scale).collect();
    let mut per_step = vec![0.0; steps];
    let mut run_means = Vec::with_capacity(runs);
    let (mut nis, mut dof) = (0.0, 0.0);
    for run in 0..runs {
        let mut ekf =
            joint_estimator("ekf", 7, PANDA_TS, || Ok(panda(PANDA_TS)), &told, &r, &JointTunings::default())
                .unwrap();
        let mut sum = 0.0;
        for (k, (e, s, m)) in
            matched_run(ekf.as_mut(), mode, 7000 + run as u64, steps).into_iter().enumerate()
        {
            per_step[k] += e / runs as f64;
            sum += e / 14.0;
            nis += s;
            dof += m as f64;
        }
        run_means.push(sum / steps as f64);
    }
    let mf = runs as f64;
    let anees = run_means.iter().sum::<f64>() / mf;
    let sd = (run_means.iter().map(|v| (v - anees).powi(2)).sum::<f64>() / (mf - 1.0)).sqrt();
    let k = 14.0 * mf;
    let (lo, hi) = (chi2_quantile(k, -Z975) / mf, chi2_quantile(k, Z975) / mf);
    let inside = per_step.iter().filter(|e| (lo..=hi).contains(*e)).count() as f64 / steps as f64;
    Chi2 {
        anees,
        anees_ci: Z975 * sd / mf.sqrt(),
        inside,
        anis: nis / dof,
        nis_band: (chi2_quantile(dof, -Z975) / dof, chi2_quantile(dof, Z975) / dof),
    }
}

/// The Panda EKF (n = 7, N = 14, nominal = plant) on its own model with the true Q and R is
/// χ²-consistent in both modes, over M = 50 independent runs of 200 periods: the mean NEES / 2n
/// is 1 within its 95 % confidence interval (from the M runs' own means: the runs are
/// independent, a run's steps are correlated through the filter's memory), and the mean NIS / m
/// lies in its pooled 95 % band (χ² with m·M·K degrees of freedom; the innovations of a
/// consistent filter are white, so pooling is exact for the NIS). The fraction of steps whose
/// M-run average NEES is in its per-step band (95 % expected) is reported, not asserted: over
/// 200 correlated steps it scatters too much for a threshold (measured 96.5 % full, 86.5 %
/// position, with as many steps above the band as below). Measured (--nocapture): ANEES 0.986
/// ± 0.035 (full), 0.990 ± 0.037 (position); ANIS 0.9930 in [0.9926, 1.0074] (full), 0.9975 in
/// [0.9896, 1.0105] (position). The full-mode NIS is near its band's edge by chance, not
/// pessimism: 300 runs give ANIS 1.0003 in [0.9970, 1.0030] and ANEES 0.989 ± 0.016 (full),
/// 0.9989 and 0.987 ± 0.015 (position). Control: told Q/4 the filter is optimistic (ANEES 1.76)
/// and told 4Q pessimistic (0.73), both outside the interval.
#[test]
fn panda_ekf_is_chi2_consistent_on_its_own_model() {
    for mode in MODES {
        let c = chi2_runs(mode, 50, 200, 1.0);
        println!("Panda EKF {mode:?}: {c:?}; {:.1} % of steps in the per-step band", 100.0 * c.inside);
        assert!((c.anees - 1.0).abs() <= c.anees_ci, "{mode:?}: {c:?}");
        assert!((c.nis_band.0..=c.nis_band.1).contains(&c.anis), "{mode:?}: {c:?}");
    }
    let low = chi2_runs(MeasureMode::Full, 20, 200, 0.25);
    let high = chi2_runs(MeasureMode::Full, 20, 200, 4.0);
    println!("Panda EKF told Q/4: {low:?}; told 4Q: {high:?}");
    assert!(low.anees - 1.0 > low.anees_ci, "{low:?}");
    assert!(1.0 - high.anees > high.anees_ci, "{high:?}");
}

// Over 100 periods near home the MuJoCo step is close to linear across a few standard
// deviations, so the UKF (α = 1e-3: sigma points 1e-3·√14 σ from the mean, a derivative-free
// linearization plus the second-order mean term) and the EKF (forward differences of ε = 1e-6)
// differ by their linearizations' errors only. Measured (--nocapture): |Δx̂|/σ 1.6e-4 (full),
// 1.1e-3 (position, where the velocities are inferred through the model); |ΔP|/max|P| 1.0e-8
// (full), 4.6e-7 (position). Bounds ≈ 10× and 20× the larger: 1 % of a standard deviation.
const UKF_EKF_TOL_X: f64 = 1e-2;
const UKF_EKF_TOL_P: f64 = 1e-5;

/// At n = 7 the UKF (2n + 1 = 29 sigma points, each one MuJoCo step) agrees with the EKF on a
/// near-linear run: the largest |x̂_ukf − x̂_ekf| in units of the EKF's standard deviations and
/// the largest |ΔP| relative to max |P|, over 100 periods of a matched run, both modes.
#[test]
fn panda_ukf_agrees_with_the_ekf_on_a_near_linear_run() {
    let (q, r) = noise();
    for mode in MODES {
        let build = |name| {
            joint_estimator(name, 7, PANDA_TS, || Ok(panda(PANDA_TS)), &q, &r, &JointTunings::default())
                .unwrap()
        };
        let (mut ekf, mut ukf) = (build("ekf"), build("ukf"));
        matched_run(ekf.as_mut(), mode, 99, 100);
        matched_run(ukf.as_mut(), mode, 99, 100);
        let (pe, pu) = (ekf.covariance().unwrap().clone_owned(), ukf.covariance().unwrap().clone_owned());
        let dx = (0..14)
            .map(|i| (ekf.estimate()[i] - ukf.estimate()[i]).abs() / pe[(i, i)].sqrt())
            .fold(0.0, f64::max);
        let dp = (&pe - &pu).amax() / pe.amax();
        println!(
            "Panda UKF vs EKF {mode:?} after 100 periods: max |Δx̂|/σ {dx:.3e}, max |ΔP|/max|P| {dp:.3e}"
        );
        assert!(dx < UKF_EKF_TOL_X && dp < UKF_EKF_TOL_P, "{mode:?}: {dx:e}, {dp:e}");
    }
}

/// The n-joint baselines: `raw` is the reading in full mode and, in position mode, q̂ = y with
/// q̂̇ the backward difference over the periods since the previous reading (a dropout doubles
/// the interval, not the velocity); `truth` takes over the true state at each reading. Both
/// refuse a reading or torque of another size than the arm's.
#[test]
fn joint_baselines_follow_the_two_link_rules_for_seven_joints() {
    let ts = 0.004;
    let x0: Vec<f64> = (0..14).map(|i| 0.1 * i as f64).collect();
    let p0 = DMatrix::<f64>::identity(14, 14);
    let mut raw = JointRaw::new(7, ts);
    raw.reset(&x0, p0.as_view());
    let u = [0.0; 7];
    raw.predict(&u, ts).unwrap();
    let y: Vec<f64> = (0..7).map(|i| x0[i] + 1e-3 * (i + 1) as f64).collect();
    raw.update(&Measurement::new(MeasureMode::Position, &y)).unwrap();
    for (i, yi) in y.iter().enumerate() {
        assert!((raw.estimate()[i] - yi).abs() == 0.0);
        assert!((raw.estimate()[7 + i] - 1e-3 * (i + 1) as f64 / ts).abs() < 1e-9);
    }
    raw.predict(&u, ts).unwrap();
    raw.predict(&u, ts).unwrap();
    let y2: Vec<f64> = y.iter().map(|v| v + 2e-3).collect();
    raw.update(&Measurement::new(MeasureMode::Position, &y2)).unwrap();
    assert!((raw.estimate()[7] - 2e-3 / (2.0 * ts)).abs() < 1e-9, "{:?}", raw.estimate());
    let full: Vec<f64> = (0..14).map(|i| -0.01 * i as f64).collect();
    raw.predict(&u, ts).unwrap();
    raw.update(&Measurement::new(MeasureMode::Full, &full)).unwrap();
    assert_eq!(raw.estimate(), full.as_slice());
    assert_eq!((raw.diagnostics().m(), raw.diagnostics().nis()), (14, None));
    assert_eq!(raw.update(&Measurement::new(MeasureMode::Full, &full[..4])), Err(FilterError::NonFinite));
    assert_eq!(raw.predict(&[0.0; 2], ts), Err(FilterError::NonFinite));
    let mut truth = JointTruth::new(7);
    truth.reset(&x0, p0.as_view());
    let seen: Vec<f64> = (0..14).map(|i| 1.0 + i as f64).collect();
    truth.oracle().unwrap().observe_truth(&seen);
    truth.update(&Measurement::new(MeasureMode::Position, &y)).unwrap();
    assert_eq!(truth.estimate(), seen.as_slice());
    assert!(truth.covariance().is_none());
}

/// The factory refuses, in one line each: every other registered estimator (with its reason),
/// an unknown name, n outside 1…7, Q or R of the wrong length; the n-joint filters refuse a
/// reading of another size; and a two-link reading of the old padded form is refused, not
/// misread.
#[test]
fn joint_estimator_refuses_what_it_does_not_offer() {
    let (q, r) = noise();
    let make = |name: &str, n: usize, q: &[f64], r: &[f64]| {
        joint_estimator(name, n, PANDA_TS, || Ok(panda(PANDA_TS)), q, r, &JointTunings::default()).map(|_| ())
    };
    let registry = arekf_bench::estimator::Registry::new();
    for name in registry.names() {
        let got = make(name, 7, &q, &r);
        if arekf_bench::plant::JOINT_ESTIMATORS.contains(&name) {
            got.unwrap();
        } else {
            let err = got.unwrap_err().to_string();
            assert!(
                err.starts_with(&format!("`{name}` is not available for arms with n ≠ 2 joints yet: ")),
                "{err}"
            );
            assert!(!err.contains('\n'), "{err}");
        }
    }
    assert_eq!(
        make("kalman", 7, &q, &r).unwrap_err().to_string(),
        "`kalman` is not available for arms with n ≠ 2 joints: expected one of ekf, ukf, arekf, huber, sagehusa, stf, vbakf, vbr, iae, raw, truth, dekf, dmekf, imm"
    );
    assert_eq!(
        make("ekf", 8, &q, &r).unwrap_err().to_string(),
        "scenario key `plant.model`: an arm of 8 joints is not allowed: the estimators take 1 to 7 joints"
    );
    assert_eq!(
        make("ekf", 7, &q[..4], &r).unwrap_err().to_string(),
        "scenario key `noise.process_filter`: 4 entries are not allowed: an arm of 7 joints needs 2n = 14"
    );
    assert_eq!(
        make("ekf", 6, &q[..12], &r[..12]).unwrap_err().to_string(),
        "model nominal: has 7 joints, the arm 6: the nominal model must be the plant's arm"
    );
    let mut ekf =
        joint_estimator("ekf", 7, PANDA_TS, || Ok(panda(PANDA_TS)), &q, &r, &JointTunings::default())
            .unwrap();
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { HOME[i] } else { 0.0 }).collect();
    ekf.reset(&x0, DMatrix::<f64>::identity(14, 14).as_view());
    ekf.predict(&[0.0; 7], PANDA_TS).unwrap();
    assert_eq!(ekf.update(&Measurement::new(MeasureMode::Position, &x0)), Err(FilterError::NonFinite));
    assert_eq!(ekf.predict(&[0.0; 6], PANDA_TS), Err(FilterError::NonFinite));
    let mut two = arekf_bench::estimator::Ekf::new(&EstimatorConfig::default());
    two.predict(&[0.0, 0.0], TS).unwrap();
    assert_eq!(two.update(&Measurement::new(MeasureMode::Position, &[0.0; 4])), Err(FilterError::NonFinite));
}

/// Builds the nominal model of an MJCF text.
fn for_arm_of(xml: &str, integrator: Integrator) -> Result<MujocoProcess, String> {
    MujocoProcess::for_arm(MjModel::from_xml_string(xml).unwrap(), 0.002, integrator)
        .map_err(|e| e.to_string())
}

/// A chain of `n` hinges, each with a motor, or with `actuator` on the first joint.
fn chain(n: usize, first_actuator: &str, slide: bool) -> String {
    let mut bodies = String::new();
    let mut close = String::new();
    for j in 0..n {
        let kind = if slide && j == 1 { "slide" } else { "hinge" };
        bodies.push_str(&format!(
            "<body name=\"b{j}\" pos=\"0 0 0.1\"><inertial pos=\"0 0 0.05\" mass=\"1\" diaginertia=\"0.01 0.01 0.01\"/><joint name=\"j{j}\" type=\"{kind}\" axis=\"0 1 0\"/>"
        ));
        close.push_str("</body>");
    }
    let mut acts = String::new();
    for j in 0..n {
        if j == 0 && !first_actuator.is_empty() {
            acts.push_str(first_actuator);
        } else {
            acts.push_str(&format!("<motor name=\"m{j}\" joint=\"j{j}\"/>"));
        }
    }
    format!("<mujoco><worldbody>{bodies}{close}</worldbody><actuator>{acts}</actuator></mujoco>")
}

/// `MujocoProcess::for_arm` refuses, each in one line: a slide joint (named), 8 joints, a
/// position-servo actuator (named), and RK4 (before any MuJoCo call: `mjd_transitionFD` would
/// abort the process); it accepts a plain chain of 1…7 hinges and the Panda.
#[test]
fn for_arm_refuses_slides_eight_joints_servos_and_rk4() {
    let one_line = |e: String| {
        assert!(!e.contains('\n'), "{e}");
        e
    };
    let slide = one_line(for_arm_of(&chain(3, "", true), Integrator::Euler).map(|_| ()).unwrap_err());
    assert!(slide.starts_with("model nominal: joints `j1` (mjJNT_SLIDE) are not hinges"), "{slide}");
    let eight = one_line(for_arm_of(&chain(8, "", false), Integrator::Euler).map(|_| ()).unwrap_err());
    assert_eq!(
        eight,
        "model nominal: has 8 joints (nq = 8, nv = 8): the nominal model takes at most 7 hinge joints"
    );
    let servo = one_line(
        for_arm_of(&chain(2, "<position name=\"servo\" joint=\"j0\" kp=\"100\"/>", false), Integrator::Euler)
            .map(|_| ())
            .unwrap_err(),
    );
    assert!(
        servo.starts_with("model nominal: actuator `servo` on joint `j0` is a position servo"),
        "{servo}"
    );
    let rk4 = one_line(
        MujocoProcess::for_arm(panda_model(), 0.002, Integrator::Rk4).map(|_| ()).unwrap_err().to_string(),
    );
    assert_eq!(
        rk4,
        "scenario key `nominal.integrator`: rk4 is not allowed: the nominal model takes one euler or implicitfast step per period"
    );
    for n in 1..=7 {
        let mj = for_arm_of(&chain(n, "", false), Integrator::Implicitfast).unwrap();
        assert_eq!(mj.joints(), n);
    }
}
