//! The paper's controller (eq. 26) from MuJoCo alone (docs/loop.md, "The controller from MuJoCo
//! alone"): D ζ̈ from `mj_mulM`, G as `qfrc_bias` at rest, C(q, a) b by the polarization of
//! c(q, v) = `qfrc_bias`(q, v) − G(q), on the law's own scratch data.
//!
//! On Table I (the built-in model) each term is held against the analytic model of src/arm.rs
//! at 200 seeded random states ([`random_state`]: angles in [−π, π], rates in [−5, 5] rad/s),
//! and the MuJoCo-built law against the analytic eq. (26). On a three-joint spatial chain,
//! written here, the terms are held against MuJoCo's own dense mass matrix and its derivatives,
//! and the law against MuJoCo's forward dynamics. Magnitudes on Table I: |D| ≤ 1.4 kg·m²,
//! |C(q, a) b| ≲ 8 N·m, |G| ≲ 10 N·m, |u| ≲ 100 N·m, so round-off is ≈1e-15 to 1e-14; each
//! tolerance is noted against what is measured (printed with `--nocapture`).

use arekf_bench::plant::{MujocoPlant, PerJoint, PlantOverrides};
use arekf_bench::scenario::{ControllerConfig, ReferenceConfig, Switching};
use arekf_bench::testing::check::random_state;
use arekf_bench::testing::control::{JointGains, JointReference, MujocoSliding};
use arekf_bench::testing::math::{positions, velocities};
use arekf_bench::testing::plant::MujocoDynamics;
use arekf_bench::{ArmParams, Vec2};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STATES: usize = 200;

/// The evaluator on the built-in Table I model with `overrides`, and the analytic parameters
/// with the same overrides.
fn table_i_with(overrides: &PlantOverrides) -> (MujocoDynamics, ArmParams) {
    let model = MujocoPlant::load_model(None).unwrap();
    let plant = MujocoPlant::new(model, overrides, None, None, 1).unwrap();
    let dynamics = MujocoDynamics::new(plant.model()).unwrap();
    (dynamics, overrides.apply_to(&ArmParams::table_i()))
}

fn table_i() -> (MujocoDynamics, ArmParams) {
    table_i_with(&PlantOverrides::default())
}

/// Damping and armature, the two extras of the analytic model, on both joints.
fn damped() -> PlantOverrides {
    PlantOverrides {
        damping: Some(PerJoint::Each([0.3, 0.1])),
        armature: Some(PerJoint::Each([0.05, 0.02])),
        ..PlantOverrides::default()
    }
}

fn random_vec2(rng: &mut ChaCha8Rng, r: f64) -> Vec2 {
    Vec2::new(rng.random_range(-r..r), rng.random_range(-r..r))
}

/// C(q, a) b by the evaluator, as a Vec2.
fn polarized(dyn_: &mut MujocoDynamics, a: &Vec2, b: &Vec2) -> Vec2 {
    let mut out = Vec2::zeros();
    dyn_.coriolis(a.as_slice(), b.as_slice(), out.as_mut_slice());
    out
}

/// ¼ [c(q, a + b) − c(q, a − b)] without scaling a and b first.
fn polarized_unscaled(dyn_: &mut MujocoDynamics, a: &Vec2, b: &Vec2) -> Vec2 {
    let (mut plus, mut minus) = (Vec2::zeros(), Vec2::zeros());
    dyn_.velocity_product((a + b).as_slice(), plus.as_mut_slice());
    dyn_.velocity_product((a - b).as_slice(), minus.as_mut_slice());
    (plus - minus) * 0.25
}

/// On Table I, the polarization ¼ [c(q, a + b) − c(q, a − b)] (a, b at unit norm) equals the
/// analytic Christoffel product C(q, a) b at 200 random (q, a, b), within 1e-13 N·m
/// (measured 2.2e-15).
#[test]
fn polarization_of_the_bias_equals_the_christoffel_product_on_table_i() {
    let (mut mj, arm) = table_i();
    let mut rng = ChaCha8Rng::seed_from_u64(2601);
    let mut worst = 0.0_f64;
    for _ in 0..STATES {
        let x = random_state(&mut rng);
        let (q, a) = (positions(&x), velocities(&x));
        let b = random_vec2(&mut rng, 5.0);
        mj.at(q.as_slice(), a.as_slice());
        let c = polarized(&mut mj, &a, &b);
        worst = worst.max((c - arm.coriolis_matrix(&q, &a) * b).abs().max());
    }
    eprintln!("Table I: max |C(q,a)b − polarization| = {worst:.2e} N·m over {STATES} states");
    assert!(worst <= 1e-13, "max |C(q,a)b − polarization| = {worst:e}");
}

/// On Table I with damping and armature, `mj_mulM` gives D(q) ζ̈ (armature included), the bias
/// at rest gives G(q), the bias less G gives C(q, q̇) q̇, and `qfrc_passive` gives the analytic
/// passive torque −B q̇, each within 1e-12 at 200 random states (measured: D ζ̈ 1.4e-14,
/// G 2.7e-15, C q̇ 1.8e-15, passive 0).
#[test]
fn mass_product_gravity_and_passive_force_equal_the_analytic_ones_on_table_i() {
    let (mut mj, arm) = table_i_with(&damped());
    let mut rng = ChaCha8Rng::seed_from_u64(2602);
    let (mut dm, mut dg, mut dc, mut dp) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..STATES {
        let x = random_state(&mut rng);
        let (q, dq) = (positions(&x), velocities(&x));
        let ddz = random_vec2(&mut rng, 50.0);
        mj.at(q.as_slice(), dq.as_slice());
        let mut out = Vec2::zeros();
        mj.mul_mass(ddz.as_slice(), out.as_mut_slice());
        dm = dm.max((out - arm.mass_matrix(&q) * ddz).abs().max());
        dg = dg.max((Vec2::from_column_slice(mj.gravity()) - arm.gravity_torque(&q)).abs().max());
        dp = dp.max((Vec2::from_column_slice(mj.passive()) - arm.passive_torque(&dq)).abs().max());
        mj.velocity_product(dq.as_slice(), out.as_mut_slice());
        dc = dc.max((out - arm.coriolis_matrix(&q, &dq) * dq).abs().max());
    }
    eprintln!("Table I: max |ΔDζ̈| {dm:.2e}, |ΔG| {dg:.2e}, |ΔCq̇| {dc:.2e}, |Δpassive| {dp:.2e}");
    assert!(dm <= 1e-12 && dg <= 1e-12 && dc <= 1e-12 && dp <= 1e-12, "{dm:e} {dg:e} {dc:e} {dp:e}");
}

/// The MuJoCo-built eq. (26) equals the analytic eq. (26) of src/control.rs on Table I, at
/// 200 random states and reference instants each, to 1e-12 of |u| (measured ≤ 3.3e-15,
/// a few ulp): with `sat` and `sign`, with a torque limit that clips, and on the damped arm with
/// armature (the passive term). A real error is far larger: the gravity term alone is ~10 N·m.
#[test]
fn mujoco_built_sliding_law_equals_the_analytic_eq_26_on_table_i() {
    let reference = ReferenceConfig::default();
    let base = ControllerConfig::default();
    let cases = [
        ("sat", PlantOverrides::default(), base),
        ("sign", PlantOverrides::default(), ControllerConfig { switching: Switching::Sign, ..base }),
        ("limit 5 N·m", PlantOverrides::default(), ControllerConfig { torque_limit: Some(5.0), ..base }),
        ("damped, armature", damped(), ControllerConfig { kd: 4.0, lambda: 7.0, ..base }),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(2603);
    for (name, overrides, cfg) in cases {
        let (mj, arm) = table_i_with(&overrides);
        let mut law = MujocoSliding::new(mj, JointGains::uniform(&cfg, 2)).unwrap();
        let (mut worst, mut clipped) = (0.0_f64, 0);
        for _ in 0..STATES {
            let x = random_state(&mut rng);
            let r = reference.sample(rng.random_range(0.0..20.0));
            let want = cfg.control(&arm, &x, &r);
            let mut u = Vec2::zeros();
            let jr = JointReference { q: r.q.as_slice(), dq: r.dq.as_slice(), ddq: r.ddq.as_slice() };
            law.control(x.as_slice(), &jr, u.as_mut_slice());
            let scale = want.u.abs().max().max(1.0);
            worst = worst.max((u - want.u).abs().max() / scale);
            let sigma = Vec2::from_column_slice(law.sigma());
            assert!((sigma - want.sigma).abs().max() <= 1e-14 * (1.0 + want.sigma.abs().max()), "{name}: σ");
            clipped += usize::from(want.u.abs().max() >= 5.0);
        }
        eprintln!("{name}: max |u_mujoco − u_eq26| / max(|u|, 1) = {worst:.2e} over {STATES} states");
        assert!(worst <= 1e-12, "{name}: relative deviation {worst:e}");
        if cfg.torque_limit.is_some() {
            assert!(clipped > STATES / 4, "{name}: the limit clipped only {clipped} of {STATES}");
        }
    }
}

/// With |a| = 10 rad/s and |b| = 1e-8 rad/s (ζ̇ ≪ q̂̇ near the reference), the polarization
/// with a and b scaled to unit norm keeps C(q, a) b to round-off while the unscaled
/// ¼ [c(q, a + b) − c(q, a − b)] loses about seven digits (b is mostly rounded away in a ± b).
/// Errors relative to |a| |b| (the bilinear form's scale, C(q, a) b itself can vanish) at 200
/// random states, measured: scaled 1.2e-16, unscaled 2.9e-8.
#[test]
fn unit_norm_scaling_keeps_the_polarization_exact_when_one_rate_is_tiny() {
    let (mut mj, arm) = table_i();
    let mut rng = ChaCha8Rng::seed_from_u64(2604);
    let (mut scaled, mut unscaled) = (0.0_f64, 0.0_f64);
    for _ in 0..STATES {
        let x = random_state(&mut rng);
        let q = positions(&x);
        let a = velocities(&x).normalize() * 10.0;
        let b = random_vec2(&mut rng, 1.0).normalize() * 1e-8;
        mj.at(q.as_slice(), a.as_slice());
        let want = arm.coriolis_matrix(&q, &a) * b;
        let size = a.norm() * b.norm();
        scaled = scaled.max((polarized(&mut mj, &a, &b) - want).norm() / size);
        unscaled = unscaled.max((polarized_unscaled(&mut mj, &a, &b) - want).norm() / size);
    }
    eprintln!("|a| = 10, |b| = 1e-8: relative error scaled {scaled:.2e}, unscaled {unscaled:.2e}");
    assert!(scaled <= 1e-13, "scaled: {scaled:e}");
    assert!(unscaled >= 1e-9, "the unscaled polarization should lose digits here: {unscaled:e}");
}

/// C(q, a) b is exactly 0 when a = 0 or b = 0 (no division by a zero norm).
#[test]
fn the_christoffel_product_with_a_zero_rate_is_exactly_zero() {
    let (mut mj, _) = table_i();
    mj.at(&[0.3, -1.1], &[2.0, 1.0]);
    let v = [1.5, -0.7];
    for (a, b) in [([0.0; 2], v), (v, [0.0; 2]), ([0.0; 2], [0.0; 2])] {
        let mut out = [f64::NAN; 2];
        mj.coriolis(&a, &b, &mut out);
        assert!(out.iter().all(|c| *c == 0.0), "C({a:?}) {b:?} = {out:?}");
    }
}

/// A spatial chain of three hinges about different axes, with full inertia tensors off the
/// joint axes, armature, damping and a spring: nothing of Table I's planar structure.
const THREE_JOINTS: &str = r#"
<mujoco model="three_joint_chain">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"><flag contact="disable"/></option>
  <worldbody>
    <body name="b1">
      <joint name="j1" type="hinge" axis="0 0 1" armature="0.02" damping="0.5"/>
      <inertial pos="0.05 0.02 0.1" mass="2.0" fullinertia="0.03 0.02 0.015 0.002 -0.001 0.003"/>
      <body name="b2" pos="0 0.05 0.3" quat="0.9659 0.2588 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" damping="0.3" stiffness="2" springref="0.1"/>
        <inertial pos="0.2 0 0.01" mass="1.5" fullinertia="0.01 0.04 0.035 0.001 0.002 -0.0005"/>
        <body name="b3" pos="0.4 0 0">
          <joint name="j3" type="hinge" axis="1 0 1" armature="0.01"/>
          <inertial pos="0.1 0.03 -0.02" mass="0.8" fullinertia="0.005 0.006 0.004 0.0003 0.0002 -0.0001"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"#;

const N3: usize = 3;

fn three_joints() -> MjModel {
    MjModel::from_xml_string(THREE_JOINTS).unwrap()
}

fn random_vec(rng: &mut ChaCha8Rng, r: f64) -> DVector<f64> {
    DVector::from_fn(N3, |_, _| rng.random_range(-r..r))
}

fn full_mass(mj: &MujocoDynamics) -> DMatrix<f64> {
    let mut m = vec![0.0; N3 * N3];
    mj.full_mass(&mut m);
    DMatrix::from_row_slice(N3, N3, &m)
}

/// The matrix C(q, a), column j = C(q, a) e_j by polarization.
fn coriolis_matrix(mj: &mut MujocoDynamics, a: &DVector<f64>) -> DMatrix<f64> {
    let mut c = DMatrix::zeros(N3, N3);
    for j in 0..N3 {
        let e = DVector::from_fn(N3, |i, _| if i == j { 1.0 } else { 0.0 });
        let mut col = DVector::zeros(N3);
        mj.coriolis(a.as_slice(), e.as_slice(), col.as_mut_slice());
        c.set_column(j, &col);
    }
    c
}

/// ∂D/∂q_k at q by central differences of `mj_fullM` (step 1e-5 rad), k = 0 … n − 1.
fn mass_slopes(mj: &mut MujocoDynamics, q: &DVector<f64>) -> Vec<DMatrix<f64>> {
    let h = 1e-5;
    let zero = [0.0; N3];
    let slopes = (0..N3)
        .map(|k| {
            let mut at = |s: f64| {
                let mut qk = q.clone();
                qk[k] += s * h;
                mj.at(qk.as_slice(), &zero);
                full_mass(mj)
            };
            (at(1.0) - at(-1.0)) / (2.0 * h)
        })
        .collect();
    mj.at(q.as_slice(), &zero);
    slopes
}

/// On a three-joint spatial chain, at 200 random states: `mj_fullM` times x equals `mj_mulM`
/// (within 1e-13, measured 2.2e-16); the polarization C(q, a) b equals the Christoffel
/// product Σ_jk Γ_ijk a_k b_j with Γ_ijk = ½ (∂D_ij/∂q_k + ∂D_ik/∂q_j − ∂D_jk/∂q_i) from
/// finite differences of `mj_fullM` (within 1e-7, measured 2.8e-10); the matrices C(q, a) and
/// C(q, b) assembled column by column give C(q, a) b = C(q, b) a (the symmetry the
/// polarization rests on, within 1e-13, measured 1.8e-15); and Ḋ − 2 C(q, q̇) is skew-symmetric (Property 2,
/// within 1e-7, measured 3.0e-10).
#[test]
fn christoffel_identities_hold_on_a_three_joint_spatial_chain() {
    let mut mj = MujocoDynamics::new(&three_joints()).unwrap();
    assert_eq!(mj.joints(), N3);
    let mut rng = ChaCha8Rng::seed_from_u64(2605);
    let (mut dmul, mut dgamma, mut dsym, mut dskew) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..STATES {
        let q = random_vec(&mut rng, std::f64::consts::PI);
        let (a, b) = (random_vec(&mut rng, 5.0), random_vec(&mut rng, 5.0));
        let x = random_vec(&mut rng, 50.0);
        let slopes = mass_slopes(&mut mj, &q);
        mj.at(q.as_slice(), a.as_slice());
        let mut out = DVector::zeros(N3);
        mj.mul_mass(x.as_slice(), out.as_mut_slice());
        dmul = dmul.max((&out - full_mass(&mj) * &x).amax());
        mj.coriolis(a.as_slice(), b.as_slice(), out.as_mut_slice());
        let christoffel = DVector::from_fn(N3, |i, _| {
            let mut s = 0.0;
            for j in 0..N3 {
                for k in 0..N3 {
                    let g = 0.5 * (slopes[k][(i, j)] + slopes[j][(i, k)] - slopes[i][(j, k)]);
                    s += g * a[k] * b[j];
                }
            }
            s
        });
        dgamma = dgamma.max((&out - christoffel).amax());
        let (ca, cb) = (coriolis_matrix(&mut mj, &a), coriolis_matrix(&mut mj, &b));
        dsym = dsym.max((&ca * &b - &cb * &a).amax()).max((&ca * &b - &out).amax());
        let d_dot = slopes.iter().zip(a.iter()).fold(DMatrix::zeros(N3, N3), |acc, (s, ak)| acc + s * *ak);
        let n = d_dot - 2.0 * ca;
        dskew = dskew.max((&n + n.transpose()).amax());
    }
    eprintln!(
        "3 joints: |fullM x − mulM x| {dmul:.2e}, |polarization − Γ a b| {dgamma:.2e}, \
         |C(a)b − C(b)a| {dsym:.2e}, |N + Nᵀ| {dskew:.2e}"
    );
    assert!(dmul <= 1e-13, "mj_fullM x vs mj_mulM x: {dmul:e}");
    assert!(dgamma <= 1e-7, "polarization vs Christoffel symbols of mj_fullM: {dgamma:e}");
    assert!(dsym <= 1e-13, "C(q,a)b vs C(q,b)a: {dsym:e}");
    assert!(dskew <= 1e-7, "Ddot − 2C not skew: {dskew:e}");
}

/// On the three-joint chain, the torque of the MuJoCo-built law, applied to a separate plant's
/// data (`qfrc_applied`, `mj_forward`), gives the sliding dynamics of Theorem 1's proof,
/// D (q̈ − ζ̈) + C(q, q̇) σ + K_D s(σ) = 0 with q̈ MuJoCo's own forward dynamics (dampers and the
/// spring included): within 1e-10 of |u| at 200 random states (measured 2.3e-15), per-joint
/// K_D and Λ.
#[test]
fn mujoco_built_sliding_law_gives_the_sliding_dynamics_on_three_joints() {
    let model = three_joints();
    let gains = JointGains {
        kd: DVector::from_column_slice(&[9.0, 5.0, 2.0]),
        lambda: DVector::from_column_slice(&[3.0, 4.0, 6.0]),
        switching: Switching::Sat,
        boundary: 0.05,
        torque_limit: DVector::from_element(N3, f64::INFINITY),
    };
    let mut law = MujocoSliding::new(MujocoDynamics::new(&model).unwrap(), gains.clone()).unwrap();
    let mut terms = MujocoDynamics::new(&model).unwrap();
    let mut plant = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(2606);
    let mut worst = 0.0_f64;
    for _ in 0..STATES {
        let (q, dq) = (random_vec(&mut rng, std::f64::consts::PI), random_vec(&mut rng, 5.0));
        let (qd, dqd, ddqd) =
            (random_vec(&mut rng, 1.0), random_vec(&mut rng, 1.0), random_vec(&mut rng, 1.0));
        let x: Vec<f64> = q.iter().chain(dq.iter()).copied().collect();
        let r = JointReference { q: qd.as_slice(), dq: dqd.as_slice(), ddq: ddqd.as_slice() };
        let mut u = DVector::zeros(N3);
        law.control(&x, &r, u.as_mut_slice());
        plant.qpos_mut().copy_from_slice(q.as_slice());
        plant.qvel_mut().copy_from_slice(dq.as_slice());
        plant.qfrc_applied_mut().copy_from_slice(u.as_slice());
        plant.forward();
        let ddq = DVector::from_column_slice(plant.qacc());
        let e = &q - &qd;
        let sigma = (&dq - &dqd) + gains.lambda.component_mul(&e);
        let ddzeta = &ddqd - gains.lambda.component_mul(&(&dq - &dqd));
        let s = &sigma / sigma.norm().max(gains.boundary);
        terms.at(q.as_slice(), dq.as_slice());
        let mut dterm = DVector::zeros(N3);
        terms.mul_mass((&ddq - &ddzeta).as_slice(), dterm.as_mut_slice());
        let mut cterm = DVector::zeros(N3);
        terms.coriolis(dq.as_slice(), sigma.as_slice(), cterm.as_mut_slice());
        let residual = dterm + cterm + gains.kd.component_mul(&s);
        assert!((DVector::from_column_slice(law.sigma()) - &sigma).amax() <= 1e-13, "σ");
        worst = worst.max(residual.amax() / u.amax().max(1.0));
    }
    eprintln!("3 joints: max |D(q̈ − ζ̈) + Cσ + K_D s| / max(|u|, 1) = {worst:.2e}");
    assert!(worst <= 1e-10, "sliding dynamics residual {worst:e}");
}

/// The evaluator refuses a model with a joint that is not a hinge, naming it.
#[test]
fn the_controller_dynamics_refuse_a_joint_that_is_not_a_hinge() {
    let model = MjModel::from_xml_string(
        r#"<mujoco><worldbody><body><joint name="slider" type="slide"/>
           <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    let err = MujocoDynamics::new(&model).unwrap_err();
    assert!(err.contains("`slider`") && err.contains("not a hinge"), "{err}");
}

/// Gain vectors of the wrong length are refused with the key and the joint count.
#[test]
fn per_joint_gains_of_the_wrong_length_are_refused() {
    let (mj, _) = table_i();
    let gains = JointGains::uniform(&ControllerConfig::default(), 3);
    let err = MujocoSliding::new(mj, gains).unwrap_err().to_string();
    assert!(err.contains("controller.kd") && err.contains("2 joints"), "{err}");
}
