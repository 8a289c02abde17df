// The seven estimators that answer model mismatch (stf, vbakf, vbr, imm, dekf, dmekf, iae):
// their identities with the EKF, the augmented Jacobians against central differences, and
// what d̂ and m̂2 converge to in the closed loop (their covariance health is in properties.rs).

use super::common::{normal_state, random_state, reading};
use crate::support::Arm2;
use arekf_bench::ArmParams;
use arekf_bench::estimator::{
    Dekf, DekfConfig, Dmekf, DmekfConfig, Ekf, Estimator, EstimatorConfig, Iae, IaeConfig, Imm, ImmConfig,
    ImmModeKind, MeasureMode, Measurement, ModeList, ProcessModel, Stf, StfConfig, Tuning, Ukf, UkfConfig,
    Vbr, VbrConfig, augmented_derivative, augmented_propagate, lumped_disturbance,
};
use arekf_bench::plant::{AnalyticPlant, Plant};
use arekf_bench::{Mat4, State, Vec2};
use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A paper-like open-loop run on the analytic plant (payload 1.5 kg, load (1, 0.5) N·m):
/// calls `step(u, z)` with the torque and reading of every period.
fn mismatch_run(mode: MeasureMode, n: usize, seed: u64, mut step: impl FnMut(&Vec2, &Measurement)) {
    let truth = ArmParams { m2: 1.5, ..ArmParams::table_i() };
    let nominal = ArmParams::table_i();
    let mut plant = AnalyticPlant::new(truth, 0.001, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for k in 0..n {
        let x = plant.state();
        let t = k as f64 * 0.005;
        let u = nominal.gravity_torque(&Vec2::new(x[0], x[1]))
            + Vec2::new(2.0 * (3.0 * t).sin(), 1.5 * (2.0 * t).cos())
            - Vec2::new(2.0 * x[2], 2.0 * x[3]);
        plant.step_period(&u, &Vec2::new(1.0, 0.5));
        plant.perturb(&normal_state(&mut rng, &State::repeat(1e-5_f64.sqrt())));
        let z = reading(&plant.state(), &normal_state(&mut rng, &State::repeat(1e-3_f64.sqrt())), mode);
        step(&u, &z);
    }
}

fn start(f: &mut dyn Estimator) {
    f.reset4(&State::new(0.05, -0.05, 0.0, 0.0), &(Mat4::identity() * 1e-2));
}

/// (b) STF with λ never above 1 (β huge makes tr N < 0) equals the EKF bit for bit.
#[test]
fn stf_without_fading_is_the_ekf_bit_for_bit() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let tuning = StfConfig { beta: 1e12, ..StfConfig::default() };
        let (mut ekf, mut stf) = (Ekf::new(&cfg), Stf::new(&cfg, &tuning));
        start(&mut ekf);
        start(&mut stf);
        mismatch_run(mode, 600, 1, |u, z| {
            ekf.predict4(u).unwrap();
            stf.predict4(u).unwrap();
            ekf.update(z).unwrap();
            stf.update(z).unwrap();
            assert!(stf.lambda() <= 1.0);
            assert_eq!(ekf.x4(), stf.x4(), "{mode:?}");
            assert_eq!(ekf.p4(), stf.p4(), "{mode:?}");
        });
        // With the default β the filter does fade on this run, and then differs.
        let mut stf = Stf::new(&EstimatorConfig { mode, ..Default::default() }, &StfConfig::default());
        start(&mut stf);
        let mut faded = 0;
        mismatch_run(mode, 600, 1, |u, z| {
            stf.predict4(u).unwrap();
            stf.update(z).unwrap();
            faded += usize::from(stf.lambda() > 1.0);
            // λ is STF's own extra; it is not a switch, so it reports no branch.
            let x = stf.extras();
            assert_eq!(x.fading, Some(stf.lambda()));
            assert_eq!(x.branch, arekf_bench::estimator::Branch::None);
        });
        assert!(faded > 0, "{mode:?}: λ never exceeded 1");
    }
}

/// (a) An IMM of identical EKFs equals one EKF: every mode's mixed state is the same, so the
/// bank reproduces the EKF to round-off (the mixing sums weights that add to 1 up to 1 ulp).
#[test]
fn imm_of_identical_ekfs_is_the_ekf() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let m2 = ModeList::try_from(vec![1.0, 1.0, 1.0]).unwrap();
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let tuning = ImmConfig { m2, p_stay: 0.9, ..ImmConfig::default() };
        let (mut ekf, mut imm) = (Ekf::new(&cfg), Imm::new(&cfg, &tuning));
        start(&mut ekf);
        start(&mut imm);
        let mut worst = 0.0_f64;
        mismatch_run(mode, 600, 2, |u, z| {
            ekf.predict4(u).unwrap();
            imm.predict4(u).unwrap();
            ekf.update(z).unwrap();
            imm.update(z).unwrap();
            worst = worst.max((ekf.x4() - imm.x4()).amax());
            let dp = (ekf.p4() - imm.p4()).amax() / ekf.p4().amax();
            assert!(dp < 1e-12, "{mode:?}: P differs by {dp:e}");
            let mu = imm.mode_probabilities();
            assert!(mu.iter().all(|m| (m - 1.0 / 3.0).abs() < 1e-12), "{mu:?}");
        });
        assert!(worst < 1e-12, "{mode:?}: x̂ differs by {worst:e}");
    }
}

/// An IMM of identical UKFs (`mode = "ukf"`, through the factory) equals one UKF: the bank
/// holds any Kalman-type mode, and with every mode alike the mixing is an identity up to
/// round-off — which the UKF amplifies (its mean is a second difference of f, module docs of
/// the UKF: ≈ 2e-9 in x̂ over these 600 steps), hence a tolerance of 1e-7, far below the
/// UKF–EKF difference on this run (≈ 4e-3), which the test also checks, so EKF modes fail.
#[test]
fn imm_of_identical_ukfs_is_the_ukf() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let m2 = ModeList::try_from(vec![1.0, 1.0, 1.0]).unwrap();
        let imm_cfg = ImmConfig { m2, p_stay: 0.9, mode: ImmModeKind::Ukf };
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let (mut ukf, mut ekf) = (Ukf::new(&cfg, &UkfConfig::default()), Ekf::new(&cfg));
        let mut imm = arekf_bench::estimator::imm(&cfg, &imm_cfg);
        start(&mut ukf);
        start(&mut ekf);
        start(imm.as_mut());
        let (mut worst, mut worst_p, mut ukf_vs_ekf) = (0.0_f64, 0.0_f64, 0.0_f64);
        mismatch_run(mode, 600, 2, |u, z| {
            ukf.predict4(u).unwrap();
            ekf.predict4(u).unwrap();
            imm.predict4(u).unwrap();
            ukf.update(z).unwrap();
            ekf.update(z).unwrap();
            imm.update(z).unwrap();
            worst = worst.max((ukf.x4() - imm.x4()).amax());
            worst_p = worst_p.max((ukf.p4() - imm.p4()).amax() / ukf.p4().amax());
            ukf_vs_ekf = ukf_vs_ekf.max((ukf.x4() - ekf.x4()).amax());
            let mu = imm.extras();
            assert!(mu.modes().iter().all(|m| (m - 1.0 / 3.0).abs() < 1e-6), "{mu:?}");
        });
        assert!(worst < 1e-7, "{mode:?}: x̂ differs by {worst:e}");
        assert!(worst_p < 1e-7, "{mode:?}: P differs by {worst_p:e}");
        assert!(ukf_vs_ekf > 1e4 * worst, "{mode:?}: the UKF is the EKF to {ukf_vs_ekf:e}");
    }
}

/// (g) With p_stay → 1 and distinct payloads the bank favours the true payload (1.5 kg) on the
/// mismatch run, and its m̂2 is the μ-weighted mean of the bank's payloads.
#[test]
fn imm_favours_the_true_payload_and_reports_the_weighted_mean() {
    let cfg = EstimatorConfig { q: State::repeat(1e-5), r: State::repeat(1e-3), ..Default::default() };
    let mut imm = Imm::new(&cfg, &ImmConfig::default());
    start(&mut imm);
    mismatch_run(MeasureMode::Full, 1000, 3, |u, z| {
        imm.predict4(u).unwrap();
        imm.update(z).unwrap();
    });
    let mu = imm.mode_probabilities().to_vec();
    assert!(mu[1] > mu[0] && mu[1] > mu[2], "{mu:?}");
    let want: f64 = mu.iter().zip([1.0, 1.5, 2.0]).map(|(m, v)| m * v).sum();
    assert_eq!(imm.extras().m2_hat, Some(want));
    assert_eq!(imm.extras().modes(), &mu[..]);
}

/// A reading so far from every mode that each mode's likelihood underflows (NIS ≈ 1500 with
/// R ≈ 2e-5 on q1: L_j ≈ e^-750) still gives finite mode probabilities summing to 1, from the
/// log-likelihoods: found by the covariance property test (the shrunk case, second update).
#[test]
fn imm_mode_probabilities_survive_underflowing_likelihoods() {
    let q = State::new(3.394457021454e-4, 7.746696630490e-4, 1.964418496666e-4, 1.017851494381e-5);
    let r = State::new(2.326037715267e-5, 3.020622288716e-3, 7.426240319527e-2, 3.967670377555e-3);
    let cfg = EstimatorConfig { q, r, ..Default::default() };
    let mut imm = Imm::new(&cfg, &ImmConfig::default());
    let mut p0 = Mat4::from_diagonal(&State::new(
        3.376582232087e-3,
        7.862849401071e-4,
        7.006990578362e-5,
        3.706180544917e-3,
    ));
    for (i, j, v) in [(0, 1, 2.925883281336e-4), (0, 3, 9.528177014474e-4)] {
        p0[(i, j)] = v;
        p0[(j, i)] = v;
    }
    imm.reset4(&State::new(0.0, 0.4350360203453, 0.0, 0.0), &p0);
    let v = State::new(0.7119113193852, -0.9385599721652, -0.6562849163194, 0.0);
    for _ in 0..2 {
        imm.predict4(&Vec2::zeros()).unwrap();
        let y = imm.x4() + v;
        imm.update(&Measurement::new(MeasureMode::Full, y.as_slice())).unwrap();
        let mu = imm.mode_probabilities();
        assert!(mu.iter().all(|m| m.is_finite() && *m >= 0.0), "{mu:?}");
        assert!((mu.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{mu:?}");
        assert!(imm.x4().iter().all(|x| x.is_finite()));
    }
}

/// (c) The augmented EKF with a tiny P_d0 and Q_d = 0 equals the EKF on (q, q̇) to 1e-9: the
/// d̂ block never moves away from 0 by more than √P_d0 and its coupling is O(P_d0).
#[test]
fn augmented_ekf_with_a_frozen_disturbance_is_the_ekf() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let dekf_cfg = DekfConfig { p_d0: 1e-20, q_d: 0.0 };
        let dmekf_cfg =
            DmekfConfig { p_d0: 1e-20, q_d: 0.0, p_m0: 1e-20, q_m: 0.0, ..DmekfConfig::default() };
        let (mut ekf, mut dekf, mut dmekf) =
            (Ekf::new(&cfg), Dekf::new(&cfg, &dekf_cfg), Dmekf::new(&cfg, &dmekf_cfg));
        for f in [&mut ekf as &mut dyn Estimator, &mut dekf, &mut dmekf] {
            start(f);
        }
        mismatch_run(mode, 600, 4, |u, z| {
            for f in [&mut ekf as &mut dyn Estimator, &mut dekf, &mut dmekf] {
                f.predict4(u).unwrap();
                f.update(z).unwrap();
            }
            for f in [&dekf as &dyn Estimator, &dmekf] {
                let dx = (ekf.x4() - f.x4()).amax();
                let dp = (ekf.p4() - f.p4()).amax() / ekf.p4().amax();
                assert!(dx < 1e-9 && dp < 1e-9, "{f:?} {mode:?}: {dx:e} {dp:e}");
            }
        });
    }
}

/// (i) The augmented Jacobians (6 and 7 states, Euler and RK4) against central differences.
#[test]
fn augmented_jacobians_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let p = ArmParams::table_i();
    for disc in [arekf_bench::estimator::Discretization::Euler, arekf_bench::estimator::Discretization::Rk4] {
        let model = ProcessModel { discretization: disc, ..ProcessModel::default() };
        for _ in 0..100 {
            let x = random_state(&mut rng);
            let xa = SVector::<f64, 7>::from_fn(|i, _| match i {
                0..4 => x[i],
                4 | 5 => 2.0 * rand::Rng::random_range(&mut rng, -1.0..1.0),
                _ => rand::Rng::random_range(&mut rng, 0.3..3.0),
            });
            let u = Vec2::new(3.0, -1.0);
            let (_, a) = augmented_derivative::<7>(&p, &xa, &u);
            let (_, f) = augmented_propagate::<7>(&model, &xa, &u);
            let h = 1e-6;
            for j in 0..7 {
                let mut e = SVector::<f64, 7>::zeros();
                e[j] = h;
                let da = (augmented_derivative::<7>(&p, &(xa + e), &u).0
                    - augmented_derivative::<7>(&p, &(xa - e), &u).0)
                    / (2.0 * h);
                let df = (augmented_propagate::<7>(&model, &(xa + e), &u).0
                    - augmented_propagate::<7>(&model, &(xa - e), &u).0)
                    / (2.0 * h);
                for i in 0..7 {
                    let tol = 1e-6 * (1.0 + a[(i, j)].abs());
                    assert!((da[i] - a[(i, j)]).abs() < tol, "A[{i},{j}] {} vs {}", a[(i, j)], da[i]);
                    assert!(
                        (df[i] - f[(i, j)]).abs() < 1e-6 * (1.0 + f[(i, j)].abs()),
                        "{disc:?} F[{i},{j}]"
                    );
                }
            }
            // The 6-state model is the 7-state one at the nominal payload, less its last row and column.
            let x6 = SVector::<f64, 6>::from_fn(|i, _| xa[i]);
            let (_, a6) = augmented_derivative::<6>(&p, &x6, &u);
            let mut x7 = xa;
            x7[6] = p.m2;
            let (_, a7) = augmented_derivative::<7>(&p, &x7, &u);
            assert_eq!(a6, a7.fixed_view::<6, 6>(0, 0).into_owned());
        }
    }
}

/// (d) IAE equals the EKF bit for bit until the window is full (the first N updates), then
/// adapts.
#[test]
fn iae_is_the_ekf_until_the_window_fills() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let tuning = IaeConfig { window: 20, ..IaeConfig::default() };
        let (mut ekf, mut iae) = (Ekf::new(&cfg), Iae::new(&cfg, &tuning));
        start(&mut ekf);
        start(&mut iae);
        let mut k = 0;
        let mut differed = false;
        mismatch_run(mode, 60, 5, |u, z| {
            k += 1;
            ekf.predict4(u).unwrap();
            iae.predict4(u).unwrap();
            ekf.update(z).unwrap();
            iae.update(z).unwrap();
            if k <= 20 {
                assert_eq!(ekf.x4(), iae.x4(), "{mode:?} update {k}");
                assert_eq!(ekf.p4(), iae.p4(), "{mode:?} update {k}");
            } else {
                differed |= ekf.x4() != iae.x4();
            }
        });
        assert!(differed, "{mode:?}: IAE never adapted");
        assert!(iae.r_estimate().iter().take(mode.dim()).all(|r| *r >= arekf_bench::estimator::IAE_R_MIN));
    }
}

/// (e) VB-R with a very strong prior (α0 = 1e12) and ρ = 1 stays the EKF with the told R:
/// R̂ᵢ = (α0 R̃ᵢ + ½ Σ sᵢ)/(α0 + k/2) moves by O(k/α0) ≈ 1e-9 relative over 600 updates, and the
/// estimate by less than that times the innovation (≤ 1 here), so agreement to 1e-8 holds.
#[test]
fn vbr_with_a_strong_prior_is_the_ekf() {
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let cfg = EstimatorConfig { mode, ..Default::default() };
        let tuning = VbrConfig { rho: 1.0, alpha0: 1e12, iterations: 3 };
        let (mut ekf, mut vbr) = (Ekf::new(&cfg), Vbr::new(&cfg, &tuning));
        start(&mut ekf);
        start(&mut vbr);
        mismatch_run(mode, 600, 6, |u, z| {
            ekf.predict4(u).unwrap();
            vbr.predict4(u).unwrap();
            ekf.update(z).unwrap();
            vbr.update(z).unwrap();
            let dx = (ekf.x4() - vbr.x4()).amax();
            assert!(dx < 1e-8, "{mode:?}: {dx:e}");
        });
        let r = vbr.r_estimate();
        assert!((0..mode.dim()).all(|i| (r[i] / cfg.r[i] - 1.0).abs() < 1e-8), "{r:?}");
    }
}

/// (f) VBAKF: with ρ = 1 and one iteration, the first R̂ equals (τ R̃ + B)/(τ + 1) with B from
/// the prior (x⁽⁰⁾ = x⁻, P⁽⁰⁾ = P̃⁻), and R̂ stays symmetric positive definite.
#[test]
fn vbakf_first_r_estimate_and_positive_definiteness() {
    let cfg = EstimatorConfig::default();
    let tuning = arekf_bench::estimator::VbakfConfig { rho: 1.0, iterations: 1, tau: 3.0 };
    let mut f = arekf_bench::estimator::Vbakf::new(&cfg, &tuning);
    start(&mut f);
    let mut first = true;
    mismatch_run(MeasureMode::Full, 300, 7, |u, z| {
        f.predict4(u).unwrap();
        let (x, p) = (f.x4(), f.p4());
        f.update(z).unwrap();
        let r = f.r_estimate();
        if first {
            let e = crate::support::y4(z) - x;
            let want = (Mat4::from_diagonal(&cfg.r) * 3.0 + e * e.transpose() + p) / 4.0;
            assert!((r - want).amax() < 1e-12 * want.amax(), "{r} vs {want}");
            first = false;
        }
        assert!(r == r.transpose() && r.cholesky().is_some());
    });
}

/// Invalid tuning is a one-line scenario error naming the key.
#[test]
fn bad_tuning_names_the_key() {
    let bad: [(arekf_bench::Result<()>, &str); 7] = [
        (StfConfig { rho: 0.0, ..StfConfig::default() }.validate(), "estimator.stf.rho"),
        (ImmConfig { p_stay: 1.0, ..ImmConfig::default() }.validate(), "estimator.imm.p_stay"),
        (
            ImmConfig { m2: ModeList::try_from(vec![1.0]).unwrap(), ..ImmConfig::default() }.validate(),
            "estimator.imm.m2",
        ),
        (DekfConfig { p_d0: 0.0, q_d: 0.0 }.validate(), "estimator.dekf.p_d0"),
        (DmekfConfig { m2_min: 2.0, ..DmekfConfig::default() }.validate(), "estimator.dmekf.m2_0"),
        (IaeConfig { window: 1, ..IaeConfig::default() }.validate(), "estimator.iae.window"),
        (VbrConfig { iterations: 0, ..VbrConfig::default() }.validate(), "estimator.vbr.iterations"),
    ];
    for (result, key) in bad {
        let e = result.unwrap_err().to_string();
        assert!(e.contains(key) && !e.contains('\n'), "{key}: {e}");
    }
}

/// The closed loop on MuJoCo, `matched` (payload 1.5 kg, load (1, 0.5) N·m, true Q and R):
/// `dmekf`'s m̂2 converges to the true payload and its d̂ to the injected load; `dekf`'s d̂
/// tracks the lumped disturbance computed from the true state and MuJoCo's q̈.
///
/// Tolerances: m̂2 within 0.1 kg of 1.5 at the end (the stand-in study reached 1.46 after 6 s;
/// a joint EKF can be biased, Ljung 1979) and d̂ within 0.15 N·m of d. d̂ of `dekf` is a
/// random-walk estimate, a low-pass of d_lump (which jitters with the switching controller):
/// over t ≥ 2 s its mean equals d_lump's within 0.1 N·m per joint, and it stays within 0.3 N·m
/// RMS of d_lump low-passed with a 0.4 s time constant (against an RMS of d_lump of ≈ 1.7 and
/// 0.4 N·m).
#[test]
fn dmekf_learns_the_payload_and_dekf_tracks_the_lumped_disturbance() {
    use arekf_bench::plant::make_plant;
    use arekf_bench::scenario::{Grid, ScenarioSource};
    use arekf_bench::testing::runner::{Plan, plant_spec};
    use arekf_bench::{Recorder, StepRecord, run_episode};
    struct Rec {
        nominal: ArmParams,
        rows: Vec<(f64, Vec2, Vec2, Option<f64>)>,
    }
    impl Recorder for Rec {
        fn record(&mut self, r: &StepRecord<'_>) {
            let lump = lumped_disturbance(&self.nominal, r.x, r.qacc, r.u);
            let d = r.extras.d_hat.unwrap_or(Vec2::repeat(f64::NAN));
            self.rows.push((r.t, d, lump, r.extras.m2_hat));
        }
    }
    let src = ScenarioSource::load("matched").unwrap();
    let plan = Plan::new(
        &arekf_bench::estimator::Registry::new(),
        &src,
        &[],
        Grid::default(),
        vec!["dekf".into(), "dmekf".into()],
        vec![0],
    )
    .unwrap();
    let cell = &plan.cells[0];
    let sc = &cell.scenario;
    let mut plant = make_plant(&plant_spec(sc, &cell.timing)).unwrap();
    let mut run = |name: &str| {
        let mut est = crate::support::build_for(name, sc);
        let mut rec = Rec { nominal: sc.nominal.params(), rows: Vec::new() };
        let m = run_episode(sc, &cell.timing, plant.as_mut(), est.as_mut(), None, 0, &mut rec);
        assert!(!m.diverged, "{name}");
        (rec.rows, m)
    };
    let (rows, m) = run("dmekf");
    let (_, d, _, m2) = rows.last().copied().unwrap();
    let m2 = m2.unwrap();
    assert!((m2 - 1.5).abs() < 0.1, "m̂2 = {m2}");
    assert_eq!(m.learned.m2_hat, Some(m2));
    assert!((d - Vec2::new(1.0, 0.5)).amax() < 0.15, "d̂ = {d:?}");

    let (rows, _) = run("dekf");
    let late: Vec<_> = rows.iter().filter(|r| r.0 >= 2.0).collect();
    let n = late.len() as f64;
    let mut lp = rows[0].2;
    let a = 0.005 / 0.4;
    let mut sq = Vec2::zeros();
    for r in &rows {
        lp += (r.2 - lp) * a;
        if r.0 >= 2.0 {
            let e = r.1 - lp;
            sq += e.component_mul(&e);
        }
    }
    for i in 0..2 {
        let mean_hat = late.iter().map(|r| r.1[i]).sum::<f64>() / n;
        let mean_lump = late.iter().map(|r| r.2[i]).sum::<f64>() / n;
        assert!((mean_hat - mean_lump).abs() < 0.1, "joint {i}: mean d̂ {mean_hat} vs d_lump {mean_lump}");
        let rms = (sq[i] / n).sqrt();
        assert!(rms < 0.3, "joint {i}: d̂ is {rms} N·m RMS from the low-passed d_lump");
    }
    // It is the lumped disturbance, not the injected load, that d̂ follows.
    let mean1 = late.iter().map(|r| r.1[0]).sum::<f64>() / n;
    assert!((mean1 - 1.0).abs() > 1.0, "d̂1 = {mean1} should differ from the injected 1 N·m");
}

/// On `paper` the VB filters absorb the model error into R̂ and run away: a flagged divergence
/// of the run (error threshold or a typed filter error), never a panic and never a NaN in the
/// metrics of the steps before.
#[test]
fn vb_runaway_on_paper_is_a_flagged_divergence() {
    use arekf_bench::plant::make_plant;
    use arekf_bench::scenario::{Grid, ScenarioSource};
    use arekf_bench::testing::runner::{Plan, plant_spec};
    use arekf_bench::{NoRecord, run_episode};
    let src = ScenarioSource::load("paper").unwrap();
    let plan = Plan::new(
        &arekf_bench::estimator::Registry::new(),
        &src,
        &[],
        Grid::default(),
        vec!["vbakf".into(), "vbr".into()],
        vec![0],
    )
    .unwrap();
    let cell = &plan.cells[0];
    let sc = &cell.scenario;
    let mut plant = make_plant(&plant_spec(sc, &cell.timing)).unwrap();
    for name in ["vbakf", "vbr"] {
        let mut est = crate::support::build_for(name, sc);
        let m = run_episode(sc, &cell.timing, plant.as_mut(), est.as_mut(), None, 0, &mut NoRecord);
        assert!(m.diverged && m.diverged_reason.is_some(), "{name}: {m:?}");
        assert!(m.est_rmse.iter().all(|v| v.is_finite()), "{name}: {m:?}");
    }
}
