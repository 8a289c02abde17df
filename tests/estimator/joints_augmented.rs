//! `dekf`, `dmekf` and `imm` for arms with n joints on MuJoCo as the nominal model
//! (docs/estimators.md, "Arms with n joints"): the identities with the n-joint EKF at n = 7
//! (the Panda) and n = 2 (the Table I file), the disturbance and payload columns of F against
//! central differences, and `dmekf` learning the Panda's 2 kg payload in the closed loop.

use super::fixture_io::{DIR, MODES, parse_inputs};
use crate::support::{PANDA_HOME as HOME, panda_gravity_at_home, panda_model, panda_noise, panda_nominal};
use arekf_bench::MujocoPlant;
use arekf_bench::estimator::{
    DekfConfig, DmekfConfig, Estimator, EstimatorConfig, ImmModeKind, MeasureMode, Measurement,
};
use arekf_bench::plant::{
    Integrator, JointAugmentedTuning, JointTunings, MujocoAugmented, MujocoProcess, NOMINAL_FD_EPSILON,
    joint_augmented_estimator, joint_estimator, joint_imm,
};
use nalgebra::{DMatrix, DVector, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The Panda's period here: its own 2 ms step.
const PANDA_TS: f64 = 0.002;
/// The two-link arm's period, s.
const TS: f64 = 0.005;
/// The mass of the Panda's end-effector body `right_hand` in models/panda.xml, kg.
const PANDA_EE_MASS: f64 = 0.5;

fn panda() -> MujocoProcess {
    panda_nominal(PANDA_TS)
}

fn two_link() -> MujocoProcess {
    MujocoProcess::for_arm(MujocoPlant::load_model(None).unwrap(), TS, Integrator::Euler).unwrap()
}

/// (u, reading) of `steps` periods of the Panda: the nominal model with a 1 kg payload (so the
/// filters' model is wrong and their states move) stepped from (home, 0) under gravity at home
/// plus a PD hold and a sinusoid, the readings y = x + v (R's noise), every 7th dropped.
fn panda_inputs(mode: MeasureMode, seed: u64, steps: usize) -> Vec<(Vec<f64>, Option<Measurement>)> {
    let mut model = panda_model();
    let ee = model.body_mass().len() - 1;
    model.body_mass_mut()[ee] += 1.0;
    let mut plant = MujocoProcess::for_arm(model, PANDA_TS, Integrator::Euler).unwrap();
    let (_, r) = panda_noise();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = SVector::<f64, 14>::from_fn(|i, _| if i < 7 { HOME[i] } else { 0.0 });
    let g = panda_gravity_at_home();
    (0..steps)
        .map(|k| {
            let t = k as f64 * PANDA_TS;
            let u: Vec<f64> = (0..7)
                .map(|j| {
                    let (kp, kd) = if j < 5 { (50.0, 5.0) } else { (5.0, 0.5) };
                    g[j] + kp * (HOME[j] - x[j]) - kd * x[7 + j] + 2.0 * (3.0 * t + j as f64).sin()
                })
                .collect();
            x = plant.step_n_mut(&x, &u);
            let m = mode.dim_for(7);
            let y: Vec<f64> =
                (0..m).map(|i| x[i] + r[i].sqrt() * rng.sample::<f64, _>(StandardNormal)).collect();
            (u, (k % 7 != 6).then(|| Measurement::new(mode, &y)))
        })
        .collect()
}

/// The largest differences of `b` from the reference `a` after each period: estimate,
/// covariance (relative to its largest entry), NIS and NEES (relative).
#[derive(Debug, Default, Clone, Copy)]
struct Gap {
    x: f64,
    p: f64,
    nis: f64,
    nees: f64,
}

impl Gap {
    fn is_zero(&self) -> bool {
        self.x == 0.0 && self.p == 0.0 && self.nis == 0.0 && self.nees == 0.0
    }
}

/// Runs `a` and `b` in lockstep over `inputs` from (x0, P0) and returns the largest gaps.
fn lockstep(
    a: &mut dyn Estimator,
    b: &mut dyn Estimator,
    x0: &[f64],
    p0: &DMatrix<f64>,
    dt: f64,
    inputs: &[(Vec<f64>, Option<Measurement>)],
) -> Gap {
    a.reset(x0, p0.as_view());
    b.reset(x0, p0.as_view());
    let mut g = Gap::default();
    let e: Vec<f64> = (0..x0.len()).map(|i| 1e-3 * (i as f64 + 1.0).sin()).collect();
    for (u, z) in inputs {
        a.step(u, dt, z.as_ref()).unwrap();
        b.step(u, dt, z.as_ref()).unwrap();
        let (xa, xb) = (a.estimate(), b.estimate());
        g.x = xa.iter().zip(xb).map(|(p, q)| (p - q).abs()).fold(g.x, f64::max);
        let (pa, pb) = (a.covariance().unwrap().clone_owned(), b.covariance().unwrap().clone_owned());
        g.p = g.p.max((&pa - &pb).amax() / pa.amax());
        if let (Some(na), Some(nb)) = (a.diagnostics().nis(), b.diagnostics().nis()) {
            g.nis = g.nis.max((na - nb).abs() / na);
        }
        let (ea, eb) = (a.nees(&e).unwrap(), b.nees(&e).unwrap());
        g.nees = g.nees.max((ea - eb).abs() / ea);
    }
    g
}

/// A frozen prior variance: small enough that everything it adds to P⁻ is below half an ulp
/// of the entry it is added to (P's (q, q̇) entries are ≳ 1e-12 here, their ulps ≳ 1e-28).
const FROZEN: f64 = 1e-40;

fn frozen_d(p_d0: f64) -> DekfConfig {
    DekfConfig { p_d0, q_d: 0.0 }
}

/// The n-joint `dekf` with a frozen disturbance (d̂0 = 0, Q_d = 0, P_d0 = 1e-40: zero itself
/// is not a covariance the core can factor) gives the n-joint EKF's (q, q̇) estimate,
/// covariance, NIS and NEES bit for bit, at n = 7 (the Panda, a mismatched payload, with
/// dropouts) and n = 2 (the Table I file, the recorded inputs), in both modes. Why bits: with
/// d̂ = 0 every MuJoCo step is the EKF's (the same state, ctrl, and 0 in `qfrc_applied`), so
/// x⁻ and F's (q, q̇) block are the same bits; H reads no d̂, so the update's products over the
/// d̂ entries add exact zeros; and what d̂'s prior adds to P⁻ (F_d P_d F_dᵀ ≈ P_d0·(Ts/M)², and
/// the d̂ it lets move) is below half an ulp of every entry. With P_d0 = 1e-20 (the two-link
/// test's) that last term is not (P's position entries reach 1e-10, ulp 1e-26): one ulp of P⁻
/// differs once, and every later step differs at the level the forward differences amplify
/// rounding to (an ulp of x⁺ over ε = 1e-6 in F): measured over 400 periods 1.5e-10 in x̂ and
/// 2.5e-9 relative in P (full), 2.0e-9 and 3.2e-8 (position) (printed; asserted < 1e-8, 1e-6) —
/// the finite-difference error, not a modelling one.
#[test]
fn joint_dekf_with_a_frozen_disturbance_is_the_joint_ekf() {
    let (q, r) = panda_noise();
    let tuning = JointAugmentedTuning { dekf: frozen_d(FROZEN), ..Default::default() };
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { HOME[i] + 0.01 } else { 0.0 }).collect();
    let p0 = DMatrix::from_diagonal(&DVector::from_fn(14, |i, _| if i < 7 { 1e-6 } else { 1e-4 }));
    for mode in MODES {
        let inputs = panda_inputs(mode, 3, 400);
        let mut ekf =
            joint_estimator("ekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &JointTunings::default()).unwrap();
        let mut dekf =
            joint_augmented_estimator("dekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &tuning).unwrap();
        let g = lockstep(ekf.as_mut(), dekf.as_mut(), &x0, &p0, PANDA_TS, &inputs);
        assert!(g.is_zero(), "n = 7 {mode:?}: {g:?}");
        let loose = JointAugmentedTuning { dekf: frozen_d(1e-20), ..Default::default() };
        let mut dekf =
            joint_augmented_estimator("dekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &loose).unwrap();
        let g = lockstep(ekf.as_mut(), dekf.as_mut(), &x0, &p0, PANDA_TS, &inputs);
        println!("dekf with P_d0 = 1e-20, n = 7 {mode:?}: {g:?}");
        assert!(g.x < 1e-8 && g.p < 1e-6, "n = 7 {mode:?}: {g:?}");
    }
    let text = std::fs::read_to_string(format!("{DIR}/core_inputs.csv")).unwrap();
    for mode in MODES {
        let inputs: Vec<_> =
            parse_inputs(&text, mode).into_iter().map(|(u, z)| (u.as_slice().to_vec(), z)).collect();
        let cfg = EstimatorConfig { mode, ..EstimatorConfig::default() };
        let (q, r) = (cfg.q.as_slice(), cfg.r.as_slice());
        let mut ekf =
            joint_estimator("ekf", 2, TS, || Ok(two_link()), q, r, &JointTunings::default()).unwrap();
        let mut dekf = joint_augmented_estimator("dekf", 2, TS, || Ok(two_link()), q, r, &tuning).unwrap();
        let (x0, p0) = ([0.05, -0.05, 0.0, 0.0], DMatrix::<f64>::identity(4, 4) * 1e-2);
        let g = lockstep(ekf.as_mut(), dekf.as_mut(), &x0, &p0, TS, &inputs);
        assert!(g.is_zero(), "n = 2 {mode:?}: {g:?}");
    }
}

/// The n-joint `dmekf` with m̂ frozen at the nominal mass (m2_0 = the end-effector body's
/// nominal mass, Q_m = 0, P_m0 = 1e-40) and the `dekf`'s d̂ tuning is that `dekf`, bit for bit,
/// on the Panda in both modes: with m̂ = 0 the body mass written is the nominal one, so every
/// step is `dekf`'s, and m̂'s column enters P⁻ only through P_m0 (below half an ulp, as
/// `dekf`'s d̂ above; the m̂ it lets move, ~1e-40 kg, leaves 0.5 kg + m̂ = 0.5 kg).
#[test]
fn joint_dmekf_with_a_frozen_payload_is_the_joint_dekf() {
    let (q, r) = panda_noise();
    let d = DekfConfig::default();
    let tuning = JointAugmentedTuning {
        dekf: d,
        dmekf: DmekfConfig {
            p_d0: d.p_d0,
            q_d: d.q_d,
            m2_0: PANDA_EE_MASS,
            p_m0: FROZEN,
            q_m: 0.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { HOME[i] + 0.01 } else { 0.0 }).collect();
    let p0 = DMatrix::from_diagonal(&DVector::from_fn(14, |i, _| if i < 7 { 1e-6 } else { 1e-4 }));
    for mode in MODES {
        let inputs = panda_inputs(mode, 4, 400);
        let mut dekf =
            joint_augmented_estimator("dekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &tuning).unwrap();
        let mut dmekf =
            joint_augmented_estimator("dmekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &tuning).unwrap();
        let g = lockstep(dekf.as_mut(), dmekf.as_mut(), &x0, &p0, PANDA_TS, &inputs);
        assert!(g.is_zero(), "{mode:?}: {g:?}");
        assert_eq!(dmekf.extras().m2_hat, Some(PANDA_EE_MASS), "{mode:?}");
    }
}

/// The n-joint `imm` with one mode at the nominal end-effector mass is the n-joint EKF bit for
/// bit (μ = 1, the mixing weight 1, so the mixed prior is the mode's own and the combination
/// its posterior), at n = 7 and n = 2, in both modes; with two modes (nominal and +1 kg) on
/// inputs from a +1 kg plant, μ moves to the right one.
#[test]
fn joint_imm_with_one_nominal_mode_is_the_joint_ekf() {
    let (q, r) = panda_noise();
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { HOME[i] + 0.01 } else { 0.0 }).collect();
    let p0 = DMatrix::from_diagonal(&DVector::from_fn(14, |i, _| if i < 7 { 1e-6 } else { 1e-4 }));
    for mode in MODES {
        let inputs = panda_inputs(mode, 5, 400);
        let mut ekf =
            joint_estimator("ekf", 7, PANDA_TS, || Ok(panda()), &q, &r, &JointTunings::default()).unwrap();
        let mut imm = joint_imm(panda(), 7, &[PANDA_EE_MASS], 0.98, ImmModeKind::Ekf, &q, &r).unwrap();
        let g = lockstep(ekf.as_mut(), imm.as_mut(), &x0, &p0, PANDA_TS, &inputs);
        assert!(g.is_zero(), "n = 7 {mode:?}: {g:?}");
        let mut two =
            joint_imm(panda(), 7, &[PANDA_EE_MASS, PANDA_EE_MASS + 1.0], 0.98, ImmModeKind::Ekf, &q, &r)
                .unwrap();
        two.reset(&x0, p0.as_view());
        for (u, z) in &inputs {
            two.step(u, PANDA_TS, z.as_ref()).unwrap();
        }
        let mu = two.extras().mu;
        println!("imm {mode:?}: μ = {:?} after {} periods on a +1 kg plant", &mu[..2], inputs.len());
        assert!(mu[1] > 0.7, "{mode:?}: {mu:?}");
    }
    let text = std::fs::read_to_string(format!("{DIR}/core_inputs.csv")).unwrap();
    let m2 = two_link().model().body_mass()[2];
    for mode in MODES {
        let inputs: Vec<_> =
            parse_inputs(&text, mode).into_iter().map(|(u, z)| (u.as_slice().to_vec(), z)).collect();
        let cfg = EstimatorConfig { mode, ..EstimatorConfig::default() };
        let (q, r) = (cfg.q.as_slice(), cfg.r.as_slice());
        let mut ekf =
            joint_estimator("ekf", 2, TS, || Ok(two_link()), q, r, &JointTunings::default()).unwrap();
        let mut imm = joint_imm(two_link(), 2, &[m2], 0.98, ImmModeKind::Ekf, q, r).unwrap();
        let (x0, p0) = ([0.05, -0.05, 0.0, 0.0], DMatrix::<f64>::identity(4, 4) * 1e-2);
        let g = lockstep(ekf.as_mut(), imm.as_mut(), &x0, &p0, TS, &inputs);
        assert!(g.is_zero(), "n = 2 {mode:?}: {g:?}");
    }
}

/// `dmekf`'s payload column of F (a forward difference in `body_mass`, ε = 1e-6 kg) and
/// the disturbance columns (forward differences in the applied torque) against central
/// differences of x⁺ (h = 1e-4), at 20 Panda states with m̂ ∈ [−0.3, 3] kg: the forward
/// difference's error is its truncation ε/2·|∂²x⁺/∂m̂²| (the second difference measures it)
/// plus rounding ≈ 2.2e-16·|x⁺|/ε ≈ 7e-10, so |F_m − central| ≤ ε·|∂²x⁺/∂m̂²| + 2e-9; a column
/// off by a factor or by one integration term is far outside. The model's mass is the
/// nominal one after each propagation. Measured (--nocapture): max 5.0e-10 for the payload
/// column (max |∂²x⁺/∂m̂²| = 1.0e-3, so truncation ≤ 5e-10 and rounding of the same size),
/// 4.2e-10 for the disturbance columns.
#[test]
#[allow(clippy::float_cmp)] // the restored mass and the random walk's rows are exact
fn payload_and_disturbance_columns_match_central_differences() {
    let mut model = MujocoAugmented::with_payload(panda()).unwrap();
    let (body, nominal) = model.payload_body().unwrap();
    assert_eq!(nominal, PANDA_EE_MASS);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let h = 1e-4;
    let (mut worst, mut worst_d, mut second) = (0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..20 {
        let x = SVector::<f64, 22>::from_fn(|i, _| match i {
            0..7 => HOME[i] + rng.random_range(-0.2..0.2),
            7..14 => rng.random_range(-0.5..0.5),
            14..21 => rng.random_range(-2.0..2.0),
            _ => rng.random_range(-0.3..3.0),
        });
        let u: Vec<f64> = (0..7)
            .map(|j| if j < 5 { rng.random_range(-5.0..5.0) } else { rng.random_range(-1.0..1.0) })
            .collect();
        let (x1, f) = model.propagate_n_mut(&x, &u);
        assert_eq!(model.body_mass(body), nominal);
        let at = |model: &mut MujocoAugmented, j: usize, dv: f64| {
            let mut xj = x;
            xj[j] += dv;
            model.propagate_n_mut(&xj, &u).0
        };
        let (plus, minus) = (at(&mut model, 21, h), at(&mut model, 21, -h));
        for i in 0..14 {
            let central = (plus[i] - minus[i]) / (2.0 * h);
            let curvature = (plus[i] - 2.0 * x1[i] + minus[i]) / (h * h);
            let bound = NOMINAL_FD_EPSILON * curvature.abs() + 2e-9;
            let err = (f[(i, 21)] - central).abs();
            assert!(err <= bound, "∂x⁺{i}/∂m̂: forward {} central {central} (bound {bound:e})", f[(i, 21)]);
            worst = worst.max(err);
            second = second.max(curvature.abs());
        }
        for k in 14..21 {
            let (p, m) = (at(&mut model, k, h), at(&mut model, k, -h));
            for i in 0..14 {
                let central = (p[i] - m[i]) / (2.0 * h);
                let err = (f[(i, k)] - central).abs();
                assert!(err <= 1e-6, "∂x⁺{i}/∂d{}: forward {} central {central}", k - 14, f[(i, k)]);
                worst_d = worst_d.max(err);
            }
        }
        for k in 14..22 {
            assert_eq!(x1[k], x[k]);
            assert_eq!(f[(k, k)], 1.0);
        }
    }
    println!(
        "payload column: max |forward − central| = {worst:e}, max |∂²x⁺/∂m̂²| = {second:e}; disturbance columns: {worst_d:e}"
    );
}

/// In the closed loop of `panda-payload` (the plant carries 2 kg at the end effector the
/// filters do not know), `dmekf` learns the payload: m̂ = m̂2 − 0.5 kg (the nominal body mass)
/// at the end of 10 s, mean over 3 seeds, within 0.4 kg of 2 kg, and its err_q beats the
/// EKF's. Measured (--nocapture): m̂ = 1.9989, 1.9859, 2.0069 kg (mean 1.9973); err_q
/// 3.1e-4 rad against the EKF's 6.9e-3.
#[test]
fn joint_dmekf_learns_the_panda_payload() {
    let arm = crate::joints::setup("panda-payload", &["duration=10"]);
    let run = |name: &str, seed: u64| crate::joints::episode(&arm, name, seed);
    let (mut payload, mut err_d, mut err_e) = (0.0, 0.0, 0.0);
    for seed in 0..3 {
        let (e, m2) = run("dmekf", seed);
        let (ee, _) = run("ekf", seed);
        let m = m2.unwrap() - PANDA_EE_MASS;
        println!("seed {seed}: dmekf m̂ = {m:.4} kg, err_q {e:.3e}; ekf err_q {ee:.3e}");
        payload += m / 3.0;
        err_d += e / 3.0;
        err_e += ee / 3.0;
    }
    println!("mean m̂ = {payload:.4} kg (true 2 kg); err_q dmekf {err_d:.3e}, ekf {err_e:.3e}");
    assert!((payload - 2.0).abs() < 0.4, "{payload}");
    assert!(err_d < err_e, "{err_d} vs {err_e}");
}

/// On an arm whose end-effector body is not 1 kg — the UR5e's is a massless flange — the mass
/// keys not given follow that body's nominal mass (docs/estimators.md): `dmekf` starts at no
/// payload and `imm`'s first mode is the nominal model, so on `ur5e-nominal` (nothing wrong)
/// both stay within 1.5× of the EKF's err_q over 2 seeds, m̂ ends within 0.1 kg of 0, and `run`
/// records the completed values in its manifest. Measured (--nocapture): err_q ekf 3.001e-4,
/// dmekf 3.122e-4, imm 3.001e-4 (seed 0). With the two-link values (1 kg, {1, 1.5, 2} kg) the
/// default suite at b455c18 had dmekf at 66× the EKF's headline there and imm at 843×.
#[test]
fn arm_mass_keys_follow_the_end_effector_body() {
    let arm = crate::joints::setup("ur5e-nominal", &["duration=4"]);
    let mass = arm.1.nominal_end_effector_mass();
    assert!((mass - 1.0).abs() > 0.5, "the UR5e's end-effector body: {mass} kg");
    let run = |name: &str, seed: u64| crate::joints::episode(&arm, name, seed);
    for seed in 0..2 {
        let (ekf, _) = run("ekf", seed);
        let (dmekf, m2) = run("dmekf", seed);
        let (imm, _) = run("imm", seed);
        let payload = m2.unwrap() - mass;
        println!("seed {seed}: err_q ekf {ekf:.3e}, dmekf {dmekf:.3e}, imm {imm:.3e}; m̂ {payload:.4} kg");
        assert!(dmekf < 1.5 * ekf && imm < 1.5 * ekf, "seed {seed}: {ekf} {dmekf} {imm}");
        assert!(payload.abs() < 0.1, "seed {seed}: m̂ = {payload}");
    }
    let tmp = crate::support::TempDir::new("arm-mass-keys");
    let out = tmp.0.join("out");
    let o = crate::support::bench(&[
        "run",
        "--scenario",
        "ur5e-nominal",
        "--estimator",
        "dmekf",
        "--seeds",
        "1",
        "--set",
        "duration=0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let dm = &manifest["scenario"]["estimator"]["dmekf"];
    assert_eq!(dm["m2_0"].as_f64(), Some(mass), "{dm}");
    assert_eq!(dm["m2_max"].as_f64(), Some(mass + 9.0), "{dm}");
    let bank: Vec<f64> = manifest["scenario"]["estimator"]["imm"]["m2"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(bank, [mass, mass + 0.5, mass + 1.0]);
}

/// A payload on a massless flange (the UR5e's and the iiwa 7's end-effector body) sits at the
/// flange's origin in every model of the arm: the plant's (`plant.payload`), and the nominal
/// model's, where `dmekf`'s m̂ and the `imm` modes change `body_mass` alone — so its inertial
/// frame is there even with no nominal payload. Before, the nominal model kept the compiler's
/// frame (98 mm beyond the UR5e's flange) and `dmekf` on `ur5e-payload` ran m̂ to its 9 kg
/// clamp (err_q 1.8e-2 rad against dekf's 3.2e-4). Now it tracks as `dekf` does (measured,
/// --nocapture: err_q 3.09e-4 and 3.11e-4 over 2 seeds, m̂ 1.33 and 1.31 kg after 10 s).
#[test]
#[allow(clippy::float_cmp)] // exact: the frames are set, not computed
fn a_payload_on_a_massless_flange_sits_at_the_flange_in_every_model() {
    for preset in ["ur5e-payload", "iiwa7-payload"] {
        let (_, setup, _) = crate::joints::setup(preset, &[]);
        let ee = setup.arm.end_effector;
        let (plant, nominal) = (setup.plant_model().unwrap(), setup.nominal_model().unwrap());
        assert_eq!(nominal.body_mass()[ee], 0.0, "{preset}: a massless flange");
        assert_eq!(plant.body_ipos()[ee], [0.0; 3], "{preset}");
        assert_eq!(nominal.body_ipos()[ee], plant.body_ipos()[ee], "{preset}");
    }
    let arm = crate::joints::setup("ur5e-payload", &["duration=10"]);
    let run = |name: &str, seed: u64| crate::joints::episode(&arm, name, seed);
    for seed in 0..2 {
        let (dmekf, m2) = run("dmekf", seed);
        let (dekf, _) = run("dekf", seed);
        let m2 = m2.unwrap();
        println!("seed {seed}: err_q dmekf {dmekf:.3e}, dekf {dekf:.3e}; m̂ {m2:.3} kg");
        assert!(dmekf < 1.5 * dekf, "seed {seed}: {dmekf} vs {dekf}");
        assert!((0.5..3.0).contains(&m2), "seed {seed}: m̂ = {m2}");
    }
}
