//! Plant tests: MuJoCo vs the analytic model (docs/conventions.md), parameter overrides (docs/scenarios.md), the
//! consistency check and bad models (docs/scenarios.md).
//!
//! Every test is named after the physics or interface fact it checks. Random states come from
//! [`random_state`] (angles uniform in [−π, π], velocities uniform in [−5, 5] rad/s) driven by a
//! seeded `ChaCha8Rng`, so every run sees the same states.
//!
//! Magnitudes that the tolerances are measured against, for Table I over that state box:
//! |D| ≤ 1.4 kg·m², |C q̇ + G| ≲ 20 N·m, |q̈| ≲ 400 rad/s² under the random torques below,
//! cond(D) ≲ 20. Round-off in a double-precision evaluation of these is therefore
//! ≈ 1e-16 × magnitude × a few operations ≈ 1e-14 to 1e-13; the tolerances below sit about
//! three orders of magnitude above what is measured (noted in each test) and many orders below
//! what any parameter error produces (a 1 g change in m2 moves D by ≈ 6e-5 kg·m²).

use arekf_bench::ArmParams;
use arekf_bench::Error;
use arekf_bench::plant::{
    AnalyticPlant, BUILTIN_MODEL, Integrator, MujocoPlant, PerJoint, Plant, PlantOverrides,
};
use arekf_bench::testing::check::{CheckOptions, check_model, random_state};
use arekf_bench::testing::math::{positions, velocities};
use arekf_bench::{Mat2, State, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Number of random states per consistency test (the brief asks for at least 1000).
const STATES: usize = 2000;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// The built-in model with `overrides`, one MuJoCo step per period.
fn mujoco_with(overrides: &PlantOverrides) -> MujocoPlant {
    let model = MujocoPlant::load_model(None).expect("built-in model loads");
    MujocoPlant::new(model, overrides, None, None, 1).expect("valid overrides")
}

/// The built-in model with a given timestep and integrator, one step per period.
fn mujoco_stepping(dt: f64, integrator: Integrator) -> MujocoPlant {
    let model = MujocoPlant::load_model(None).expect("built-in model loads");
    MujocoPlant::new(model, &PlantOverrides::default(), Some(dt), Some(integrator), 1).expect("valid plant")
}

/// A random actuator torque u ∈ [−20, 20]² and disturbance d ∈ [−5, 5]², N·m.
fn random_torques(rng: &mut impl Rng) -> (Vec2, Vec2) {
    let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
    let d = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
    (u, d)
}

/// Largest absolute deviations of MuJoCo from an analytic parameter set over random states.
#[derive(Debug, Default, Clone, Copy)]
struct Deviation {
    /// max |mj_fullM − D(q)|, kg·m².
    mass: f64,
    /// max |qfrc_bias − (C q̇ + G)|, N·m.
    bias: f64,
    /// max |qfrc_passive − (−b q̇)|, N·m.
    passive: f64,
    /// max |qacc − analytic forward dynamics|, rad/s².
    acc: f64,
    /// max |qacc|, rad/s² (to show the comparison is not vacuous).
    acc_scale: f64,
}

/// `max` where a NaN (a non-finite result) wins, so a NaN can never pass a `<=` check.
fn worse(a: f64, b: f64) -> f64 {
    if b.is_nan() || a.is_nan() { f64::NAN } else { a.max(b) }
}

/// Compares `plant` with the analytic model `params` at `n` random states under random
/// torques u (ctrl) and disturbances d (qfrc_applied).
fn deviation(plant: &mut MujocoPlant, params: &ArmParams, seed: u64, n: usize) -> Deviation {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dev = Deviation::default();
    for _ in 0..n {
        let x = random_state(&mut rng);
        let (u, d) = random_torques(&mut rng);
        plant.set_torques(&u, &d);
        plant.set_state(&x); // mj_forward
        let (q, dq) = (positions(&x), velocities(&x));
        dev.mass = worse(dev.mass, (plant.mass_matrix() - params.mass_matrix(&q)).abs().max());
        dev.bias = worse(dev.bias, (plant.bias_force() - params.bias_force(&q, &dq)).abs().max());
        dev.passive = worse(dev.passive, (plant.passive_force() - params.passive_torque(&dq)).abs().max());
        let expected = params.forward_dynamics(&q, &dq, &(u + d));
        dev.acc = worse(dev.acc, (plant.acceleration() - expected).abs().max());
        dev.acc_scale = worse(dev.acc_scale, plant.acceleration().abs().max());
    }
    dev
}

/// A file in the system temp folder with a unique name, removed when dropped (also when the
/// test fails), so no test leaves files behind.
struct TempModel {
    path: PathBuf,
}

impl TempModel {
    fn new(tag: &str, contents: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let name = format!("arekf-bench-plant-test-{}-{n}-{tag}.xml", std::process::id());
        let path = std::env::temp_dir().join(name);
        std::fs::write(&path, contents).expect("temp dir is writable");
        Self { path }
    }

    fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempModel {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The built-in model with link 2's `<inertial … mass="1.0" …>` set to `mass`.
fn builtin_with_link2_mass(mass: &str) -> String {
    let link2 = BUILTIN_MODEL.find("<body name=\"link2\"").expect("link2 body in built-in model");
    let (head, tail) = BUILTIN_MODEL.split_at(link2);
    assert_eq!(tail.matches("mass=\"1.0\"").count(), 1, "exactly one mass=\"1.0\" in link 2");
    let edited = format!("{head}{}", tail.replacen("mass=\"1.0\"", &format!("mass=\"{mass}\""), 1));
    assert_ne!(edited, BUILTIN_MODEL);
    edited
}

// ---------------------------------------------------------------------------------------------
// 1–2. MuJoCo = analytic model (Table I)
// ---------------------------------------------------------------------------------------------

/// MuJoCo's joint-space mass matrix (`mj_fullM`) equals the analytic D(q), and its `qfrc_bias`
/// equals C(q, q̇) q̇ + G(q), at 2000 random states of the built-in (Table I) model.
///
/// Tolerance 1e-10 (kg·m² and N·m): MuJoCo computes these with the composite-rigid-body and
/// recursive Newton–Euler algorithms in 3-D spatial algebra, the analytic side with Spong's
/// closed forms, so only round-off separates them. Measured: 6.7e-16 kg·m² for D (3 ulp of
/// |D| ≈ 1.4) and 5.3e-15 N·m for the bias (|bias| ≲ 20), i.e. at the ≈ 1e-16 × magnitude
/// level; 1e-10 is still five orders of magnitude below the effect of a 1 g mass change.
#[test]
fn mujoco_mass_matrix_and_bias_equal_analytic_d_and_c_dq_plus_g() {
    let mut plant = mujoco_with(&PlantOverrides::default());
    let dev = deviation(&mut plant, &ArmParams::table_i(), 1, STATES);
    eprintln!("Table I: |mj_fullM - D| = {:.3e}, |qfrc_bias - (Cdq + G)| = {:.3e}", dev.mass, dev.bias);
    assert!(dev.mass <= 1e-10, "mass matrix deviates by {:e} kg m^2", dev.mass);
    assert!(dev.bias <= 1e-10, "bias deviates by {:e} N m", dev.bias);
    // The nominal model has no damping or springs: qfrc_passive is exactly zero.
    assert!(dev.passive <= 0.0, "nominal model has passive force {:e}", dev.passive);
}

/// MuJoCo's forward acceleration `qacc` under random actuator torques u (written to `ctrl`) and
/// disturbances d (written to `qfrc_applied`) equals the analytic forward dynamics
/// D(q)⁻¹ (u + d − C q̇ − G) at 2000 random states: the motor actuators have gear 1 and
/// `qfrc_applied` enters the same joint-space balance.
///
/// Tolerance 1e-10 rad/s²: |q̈| reaches ≈ 400 rad/s² here and cond(D) ≈ 20, so round-off in the
/// solve is ≈ 1e-16 × 400 × 20 ≈ 1e-12. Measured 1.7e-13 rad/s² (max |q̈| 212 rad/s²). A wrong
/// actuator gear or sign would show up at the O(1–100) rad/s² level.
#[test]
fn mujoco_qacc_equals_analytic_forward_dynamics_under_torques_and_disturbances() {
    let mut plant = mujoco_with(&PlantOverrides::default());
    let dev = deviation(&mut plant, &ArmParams::table_i(), 2, STATES);
    eprintln!("Table I: |qacc - D^-1(u + d - Cdq - G)| = {:.3e} (max |qacc| {:.1})", dev.acc, dev.acc_scale);
    assert!(dev.acc_scale > 50.0, "the torques should produce large accelerations, got {}", dev.acc_scale);
    assert!(dev.acc <= 1e-10, "qacc deviates by {:e} rad/s^2", dev.acc);

    // u and d enter separately: u alone and d alone each give the matching acceleration, so
    // neither channel is silently dropped (a dropped d would pass a test with u + d only if d = 0).
    let x = State::new(0.4, -1.1, 1.5, -2.0);
    let p = ArmParams::table_i();
    let (q, dq) = (positions(&x), velocities(&x));
    for (u, d) in [(Vec2::new(3.0, -2.0), Vec2::zeros()), (Vec2::zeros(), Vec2::new(3.0, -2.0))] {
        plant.set_torques(&u, &d);
        plant.set_state(&x);
        let err = (plant.acceleration() - p.forward_dynamics(&q, &dq, &(u + d))).abs().max();
        assert!(err <= 1e-10, "u = {u:?}, d = {d:?}: qacc deviates by {err:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 3–4. Overrides
// ---------------------------------------------------------------------------------------------

/// A true-plant override applied to MuJoCo's model (then `mj_setConst`) changes MuJoCo exactly
/// as the analytic model with the same parameter predicts: mass matrix, bias and `qacc` agree
/// with `overrides.apply_to(Table I)` to round-off, while they differ from Table I by far more,
/// so the override really took effect. Checked for each of m1, m2, I1, I2, lc1, lc2 alone and
/// for all of them together (m2 = 1.5 kg was the `paper` scenario's payload, now
/// `payload = 0.5`), and for a payload at link 2's centre of mass and one off it.
///
/// Tolerances as for Table I (1e-10; measured D ≤ 8.9e-16, bias ≤ 7.1e-15, qacc ≤ 1.4e-13 over
/// all seven cases). The "differs" bound, 1e-3, is far below
/// the smallest change these overrides make (I2 + 0.1 kg·m² moves d22 by 0.1) and far above
/// round-off (measured against Table I: D moves by 1.9e-2 (m1) to 2.8e-1 (m2), qacc by 4.4 to
/// 36 rad/s²).
#[test]
fn mass_and_geometry_overrides_change_mujoco_as_the_analytic_model_predicts() {
    let cases = [
        ("m2 = 1.5", PlantOverrides { m2: Some(1.5), ..Default::default() }),
        ("lc2 = 0.35", PlantOverrides { lc2: Some(0.35), ..Default::default() }),
        ("I2 = 0.35", PlantOverrides { i2: Some(0.35), ..Default::default() }),
        ("m1 = 1.3", PlantOverrides { m1: Some(1.3), ..Default::default() }),
        ("lc1 = 0.2", PlantOverrides { lc1: Some(0.2), ..Default::default() }),
        ("I1 = 0.4", PlantOverrides { i1: Some(0.4), ..Default::default() }),
        ("payload 0.5", PlantOverrides { payload: Some(0.5), ..Default::default() }),
        (
            "payload 0.8 at (0.1, -0.05) on lc2 = 0.3",
            PlantOverrides {
                payload: Some(0.8),
                payload_offset: Some([0.1, -0.05]),
                lc2: Some(0.3),
                ..Default::default()
            },
        ),
        (
            "all six",
            PlantOverrides {
                m1: Some(0.8),
                m2: Some(1.5),
                i1: Some(0.2),
                i2: Some(0.3),
                lc1: Some(0.3),
                lc2: Some(0.2),
                ..Default::default()
            },
        ),
    ];
    for (seed, (name, overrides)) in (10..).zip(cases) {
        let truth = overrides.apply_to(&ArmParams::table_i());
        assert_ne!(truth, ArmParams::table_i(), "{name}: apply_to must change the parameters");
        let mut plant = mujoco_with(&overrides);
        let same = deviation(&mut plant, &truth, seed, 500);
        let nominal = deviation(&mut plant, &ArmParams::table_i(), seed, 500);
        eprintln!(
            "{name}: vs overridden analytic D {:.1e} bias {:.1e} qacc {:.1e}; vs Table I D {:.2e} bias {:.2e} qacc {:.2e}",
            same.mass, same.bias, same.acc, nominal.mass, nominal.bias, nominal.acc
        );
        assert!(same.mass <= 1e-10, "{name}: mass matrix deviates by {:e}", same.mass);
        assert!(same.bias <= 1e-10, "{name}: bias deviates by {:e}", same.bias);
        assert!(same.acc <= 1e-10, "{name}: qacc deviates by {:e}", same.acc);
        // The gravity term of I overrides is unchanged, so only require each override to move
        // D and qacc (inertia) — and m/lc overrides to move the bias too.
        assert!(nominal.mass > 1e-3, "{name}: mass matrix did not change ({:e})", nominal.mass);
        assert!(nominal.acc > 1e-3, "{name}: qacc did not change ({:e})", nominal.acc);
        if overrides.i1.is_none() && overrides.i2.is_none() {
            assert!(nominal.bias > 1e-3, "{name}: bias did not change ({:e})", nominal.bias);
        }
    }
}

/// Viscous joint damping b added to MuJoCo appears in `qfrc_passive` as −b q̇ and not in
/// `qfrc_bias` (which stays C q̇ + G of Table I); the analytic model given the same damping
/// (`ArmParams::damping`) predicts the same `qacc`. Without the damping in the analytic model
/// the accelerations differ by ≈ D⁻¹ b q̇ (checked, so the override really took effect).
///
/// Tolerance 1e-10 as for Table I (measured: qfrc_passive exactly −b q̇, the same single IEEE
/// product on both sides; bias 5.3e-15; qacc 1.7e-13). The damping effect is O(1) here
/// (b = 0.7 N·m·s/rad, |q̇| ≤ 5 rad/s: |qfrc_passive| up to 3.5 N·m, qacc moved by up to 32 rad/s²).
#[test]
fn damping_appears_in_qfrc_passive_not_in_qfrc_bias_and_matches_analytic_damping() {
    let overrides = PlantOverrides { damping: Some(PerJoint::from(0.7)), ..Default::default() };
    let truth = overrides.apply_to(&ArmParams::table_i());
    assert_eq!(truth.damping.map(f64::to_bits), [0.7_f64.to_bits(); 2], "apply_to copies b bit for bit");
    let mut plant = mujoco_with(&overrides);
    let same = deviation(&mut plant, &truth, 20, STATES);
    let undamped = deviation(&mut plant, &ArmParams::table_i(), 20, STATES);
    eprintln!(
        "damping 0.7: passive {:.1e} bias {:.1e} qacc {:.1e}; vs undamped model: passive {:.2e} qacc {:.2e}",
        same.passive, same.bias, same.acc, undamped.passive, undamped.acc
    );
    assert!(same.passive <= 1e-10, "qfrc_passive deviates from -b dq by {:e}", same.passive);
    assert!(same.bias <= 1e-10, "qfrc_bias must not contain the damping; deviates by {:e}", same.bias);
    assert!(same.mass <= 1e-10, "damping must not change the mass matrix; deviates by {:e}", same.mass);
    assert!(same.acc <= 1e-10, "qacc deviates from the damped analytic model by {:e}", same.acc);
    assert!(undamped.passive > 1.0, "qfrc_passive should be O(b |dq|), got {:e}", undamped.passive);
    assert!(undamped.acc > 1.0, "damping should change qacc by O(1), got {:e}", undamped.acc);
}

/// Rotor armature a added to MuJoCo appears on the diagonal of its mass matrix (D + diag(a)),
/// not in the bias, and the analytic model with the same armature (`ArmParams::armature`)
/// predicts the same `qacc`.
///
/// Tolerance 1e-10 as for Table I (measured D 6.7e-16, bias 5.6e-15, qacc 8.5e-14). The check
/// that the off-diagonal entry
/// is untouched is separate, so a "diag + off-diag" mistake cannot hide in a max norm.
#[test]
fn armature_appears_on_the_mass_matrix_diagonal_and_matches_analytic_armature() {
    let overrides = PlantOverrides { armature: Some(PerJoint::from(0.05)), ..Default::default() };
    let truth = overrides.apply_to(&ArmParams::table_i());
    assert_eq!(truth.armature.map(f64::to_bits), [0.05_f64.to_bits(); 2], "apply_to copies a bit for bit");
    let mut plant = mujoco_with(&overrides);
    let same = deviation(&mut plant, &truth, 30, STATES);
    eprintln!("armature 0.05: D {:.1e} bias {:.1e} qacc {:.1e}", same.mass, same.bias, same.acc);
    assert!(same.mass <= 1e-10, "mass matrix deviates from D + diag(a) by {:e}", same.mass);
    assert!(same.bias <= 1e-10, "armature must not enter the bias; deviates by {:e}", same.bias);
    assert!(same.passive <= 0.0, "armature must not create a passive force ({:e})", same.passive);
    assert!(same.acc <= 1e-10, "qacc deviates by {:e}", same.acc);

    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for _ in 0..100 {
        let x = random_state(&mut rng);
        plant.set_state(&x);
        let extra = plant.mass_matrix() - ArmParams::table_i().mass_matrix(&positions(&x));
        let expected = Mat2::new(0.05, 0.0, 0.0, 0.05);
        assert!(
            (extra - expected).abs().max() <= 1e-10,
            "armature changed D by {extra:?}, expected {expected:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 5–6. Trajectories and energy
// ---------------------------------------------------------------------------------------------

/// The MuJoCo plant (RK4, 1 ms) and the analytic plant (the same ODE integrated with the same
/// classical RK4 tableau and step), started from one state and driven by the same constant
/// u (ctrl) and d (qfrc_applied), stay together over 1 s open loop: 16 random initial states
/// and torques.
///
/// Tolerance 1e-10 (rad and rad/s): only round-off separates the two sides — the derivative
/// evaluations differ by ≈ 1e-13 rad/s² (test above), i.e. ≈ 1e-16 per step in the state,
/// accumulated over 1000 steps and amplified by the double pendulum's sensitivity to its state.
/// Measured: max 6.8e-14 over the 16 runs (1.8e-15 in the least sensitive one), so the
/// tolerance leaves a factor ≈ 1500 for other seeds, platforms and libm versions while staying
/// seven orders of magnitude below an O(dt) integrator mismatch: MuJoCo's semi-implicit Euler
/// ends 3.8e-3 away from the analytic RK4 (checked, so the test does see which integrator ran).
#[test]
fn mujoco_and_analytic_rk4_plants_agree_over_one_second_open_loop() {
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let dt = 1e-3;
    let steps = 1000;
    let (mut worst, mut best, mut travelled) = (0.0_f64, f64::INFINITY, f64::INFINITY);
    for _ in 0..16 {
        let x0 = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-2.0..2.0));
        let d = Vec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let mut mj = mujoco_stepping(dt, Integrator::Rk4);
        let mut an = AnalyticPlant::new(ArmParams::table_i(), dt, 1);
        mj.set_state(&x0);
        an.set_state(&x0);
        let mut dev = 0.0_f64;
        for _ in 0..steps {
            mj.step_period(&u, &d);
            an.step_period(&u, &d);
            dev = worse(dev, (mj.state() - an.state()).abs().max());
        }
        assert!((mj.time() - 1.0).abs() < 1e-12 && (an.time() - 1.0).abs() < 1e-12);
        travelled = travelled.min((an.state() - x0).abs().max());
        worst = worse(worst, dev);
        best = best.min(dev);
    }
    eprintln!(
        "open loop 1 s, RK4: max |x_mj - x_an| = {worst:.3e} (best run {best:.3e}); min travel {travelled:.2}"
    );
    assert!(travelled > 0.1, "the arm should move; smallest state change over 1 s is {travelled}");
    assert!(worst <= 1e-10, "MuJoCo and analytic RK4 differ by {worst:e} after 1 s");

    // The same comparison against MuJoCo's Euler integrator fails the tolerance by far: the
    // agreement above is RK4 matching RK4, not a comparison too loose to notice.
    let x0 = State::new(0.3, -0.5, 0.0, 0.0);
    let (u, d) = (Vec2::new(2.0, -1.0), Vec2::new(0.5, 0.25));
    let mut mj = mujoco_stepping(dt, Integrator::Euler);
    let mut an = AnalyticPlant::new(ArmParams::table_i(), dt, 1);
    mj.set_state(&x0);
    an.set_state(&x0);
    for _ in 0..steps {
        mj.step_period(&u, &d);
        an.step_period(&u, &d);
    }
    let euler = (mj.state() - an.state()).abs().max();
    eprintln!("open loop 1 s, MuJoCo Euler vs analytic RK4: {euler:.3e}");
    assert!(euler > 1e-4, "Euler should differ from RK4 at O(dt), got {euler:e}");
}

/// Maximum |E(t) − E(0)| (J) over a 5 s passive swing (zero torque, no damping) of MuJoCo's RK4
/// started at rest with both links horizontal, with timestep `dt`.
fn mujoco_energy_drift(dt: f64) -> f64 {
    let p = ArmParams::table_i();
    let mut plant = mujoco_stepping(dt, Integrator::Rk4);
    let x0 = State::new(0.0, 0.0, 0.0, 0.0);
    plant.set_state(&x0);
    let e0 = p.energy(&x0);
    let steps = (5.0 / dt).round() as usize;
    let mut drift = 0.0_f64;
    for _ in 0..steps {
        plant.step_period(&Vec2::zeros(), &Vec2::zeros());
        drift = worse(drift, (p.energy(&plant.state()) - e0).abs());
    }
    drift
}

/// The same for the analytic plant.
fn analytic_energy_drift(dt: f64) -> f64 {
    let p = ArmParams::table_i();
    let mut plant = AnalyticPlant::new(p, dt, 1);
    let x0 = State::zeros();
    plant.set_state(&x0);
    let e0 = p.energy(&x0);
    let steps = (5.0 / dt).round() as usize;
    let mut drift = 0.0_f64;
    for _ in 0..steps {
        plant.step_period(&Vec2::zeros(), &Vec2::zeros());
        drift = worse(drift, (p.energy(&plant.state()) - e0).abs());
    }
    drift
}

/// A passive swing (zero torque, no damping) conserves the mechanical energy
/// `ArmParams::energy` (the analytic model's, i.e. an independent check that MuJoCo's dynamics
/// are conservative with the same D and potential) up to RK4's truncation error, which is
/// O(dt⁴) over a fixed time: halving dt divides the drift by ≈ 16.
///
/// The swing starts at rest with both links horizontal (E = 0) and falls through the bottom,
/// so the truncation error dominates the round-off of the energy evaluation (a few ulp of the
/// ≈ 7 J kinetic/potential exchange, ≈ 1e-15 J) at every dt used. Measured max |ΔE| over 5 s:
/// dt = 4 ms: 1.19e-8 J, 2 ms: 7.57e-10 J, 1 ms: 4.77e-11 J, 0.5 ms: 2.99e-12 J — ratios 15.7,
/// 15.9, 16.0 (order 3.97–4.00), and MuJoCo's RK4 and the analytic RK4 give the same drift to
/// 1e-3 relative (the difference at 0.5 ms, 3e-15 J, is the energy's own round-off): they
/// integrate the same ODE with the same tableau, so MuJoCo's RK4 energy error does *not* behave
/// differently. Bounds: drift at 1 ms in (1e-12, 1e-9] J (the measured value × 20, and above
/// round-off), each ratio in [14, 18] (order 4 ± 0.2; order 3 gives 8, order 5 gives 32), and
/// MuJoCo within 1 % of analytic.
#[test]
fn passive_swing_conserves_energy_to_rk4_error_scaling_as_dt_to_the_fourth() {
    let dts = [4e-3, 2e-3, 1e-3, 5e-4];
    let drifts: Vec<f64> = dts.iter().map(|&dt| mujoco_energy_drift(dt)).collect();
    let analytic: Vec<f64> = dts.iter().map(|&dt| analytic_energy_drift(dt)).collect();
    for ((dt, mj), an) in dts.iter().zip(&drifts).zip(&analytic) {
        eprintln!("energy drift over 5 s, dt = {:.1} ms: MuJoCo {mj:.3e} J, analytic {an:.3e} J", dt * 1e3);
    }
    let one_ms = drifts[2];
    assert!(one_ms <= 1e-9, "energy drift at dt = 1 ms is {one_ms:e} J");
    assert!(one_ms > 1e-12, "drift {one_ms:e} J is at round-off: the swing is too gentle to see RK4's error");
    for w in drifts.windows(2) {
        let ratio = w[0] / w[1];
        eprintln!("ratio {ratio:.2}");
        assert!((14.0..=18.0).contains(&ratio), "halving dt divided the drift by {ratio}, expected ~16");
    }
    for (mj, an) in drifts.iter().zip(&analytic) {
        assert!((mj - an).abs() <= 1e-2 * an, "MuJoCo {mj:e} vs analytic {an:e}: same ODE, same RK4");
    }
}

// ---------------------------------------------------------------------------------------------
// 7. Ḋ − 2C skew-symmetry
// ---------------------------------------------------------------------------------------------

/// N = Ḋ(q, q̇) − 2 C(q, q̇) is skew-symmetric (N + Nᵀ = 0) at random states: the passivity
/// property the paper's Lyapunov argument (20) relies on, which holds for the Christoffel
/// form of C. Also q̇ᵀ N q̇ = 0 follows; and a C that is right only as the product C q̇ (say,
/// h q̇2 moved between columns) breaks it.
///
/// Tolerance 1e-13: every entry of N + Nᵀ is an exact cancellation of products of the same
/// three floats, so only ≈ 1e-16 × |N| ≈ 1e-15 round-off remains (measured 8.9e-16 with
/// max |N| = 5.4).
#[test]
fn d_dot_minus_two_c_is_skew_symmetric() {
    let mut rng = ChaCha8Rng::seed_from_u64(70);
    let mut sym = 0.0_f64;
    let mut scale = 0.0_f64;
    for _ in 0..STATES {
        let p = ArmParams {
            m2: rng.random_range(0.5..2.0),
            lc2: rng.random_range(0.1..0.5),
            ..ArmParams::table_i()
        };
        let x = random_state(&mut rng);
        let (q, dq) = (positions(&x), velocities(&x));
        let n = p.mass_matrix_rate(&q, &dq) - 2.0 * p.coriolis_matrix(&q, &dq);
        sym = worse(sym, (n + n.transpose()).abs().max());
        scale = worse(scale, n.abs().max());
    }
    eprintln!("max |N + N^T| = {sym:.3e} with max |N| = {scale:.2}");
    assert!(scale > 1.0, "N should be O(1) at these velocities, got {scale}");
    assert!(sym <= 1e-13, "Ddot - 2C is not skew-symmetric: |N + N^T| = {sym:e}");
}

/// `ArmParams::mass_matrix_rate` is the time derivative of D along the motion:
/// Ḋ(q, q̇) = d/dt D(q(t)) = (D(q + ε q̇) − D(q − ε q̇)) / (2ε) + O(ε²). Checked for the analytic
/// D and for MuJoCo's `mj_fullM`, at random states.
///
/// Tolerance per state (ε = 1e-5): the central difference's truncation error is
/// ε²/6 · max|d³/ds³ D(q + s q̇)| ≤ ε²/6 · 2 m2 l1 lc2 |q̇2|³ (only cos q2 varies; ≤ 5.2e-10 here),
/// plus round-off δD/ε, δD being the error of one evaluation of D (1e-15 for the closed form,
/// 2e-15 for MuJoCo's CRB). Measured: at most 0.83 (analytic) and 0.71 (MuJoCo) of that bound,
/// attained where |sin q2| ≈ 1 and |q̇2| ≈ 5, i.e. the FD error there *is* the predicted
/// truncation term — a wrong Ḋ (e.g. a missing factor 2 in ḋ11) would miss by ≈ 0.6 kg·m²/s.
#[test]
fn mass_matrix_rate_equals_central_difference_of_d_along_dq() {
    // Error of one evaluation of D (kg·m²): a few ulps of |D| ≤ 1.4 for the closed form; MuJoCo's
    // CRB takes more operations (it differs from the closed form by up to 7e-16 measured).
    const ROUND_OFF_ANALYTIC: f64 = 1e-15;
    const ROUND_OFF_MUJOCO: f64 = 2e-15;
    let p = ArmParams::table_i();
    let mut plant = mujoco_with(&PlantOverrides::default());
    let mut rng = ChaCha8Rng::seed_from_u64(71);
    let eps = 1e-5;
    let (mut worst_ratio, mut worst_ratio_mj, mut scale) = (0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..STATES {
        let x = random_state(&mut rng);
        let (q, dq) = (positions(&x), velocities(&x));
        let rate = p.mass_matrix_rate(&q, &dq);
        let fd = (p.mass_matrix(&(q + dq * eps)) - p.mass_matrix(&(q - dq * eps))) / (2.0 * eps);
        let mut mujoco_d = |qq: Vec2| {
            plant.set_state(&State::new(qq[0], qq[1], 0.0, 0.0));
            plant.mass_matrix()
        };
        let fd_mj = (mujoco_d(q + dq * eps) - mujoco_d(q - dq * eps)) / (2.0 * eps);
        let truncation = eps * eps / 6.0 * 2.0 * p.m2 * p.l1 * p.lc2 * dq[1].abs().powi(3);
        let analytic_err = (rate - fd).abs().max() / (truncation + ROUND_OFF_ANALYTIC / eps);
        let mujoco_err = (rate - fd_mj).abs().max() / (truncation + ROUND_OFF_MUJOCO / eps);
        worst_ratio = worse(worst_ratio, analytic_err);
        worst_ratio_mj = worse(worst_ratio_mj, mujoco_err);
        scale = worse(scale, rate.abs().max());
    }
    eprintln!(
        "max |Ddot - FD| / bound: analytic D {worst_ratio:.3}, MuJoCo D {worst_ratio_mj:.3} (max |Ddot| {scale:.2})"
    );
    assert!(scale > 1.0, "Ddot should be O(1) at these velocities, got {scale}");
    assert!(worst_ratio <= 1.0, "Ddot misses the FD of analytic D by {worst_ratio} x its error bound");
    assert!(worst_ratio_mj <= 1.0, "Ddot misses the FD of MuJoCo's D by {worst_ratio_mj} x its error bound");
}

// ---------------------------------------------------------------------------------------------
// 8–10. check_model, bad models, override validation
// ---------------------------------------------------------------------------------------------

/// [`check_model`] of the model as it is, at `n` random states, with the default tolerances.
fn states(n: usize) -> CheckOptions {
    CheckOptions { states: n, ..CheckOptions::default() }
}

/// `check_model` passes for the built-in model against Table I and fails, on every line
/// (mass matrix, bias, acceleration, trajectory), for a copy whose link-2 mass was edited by
/// 1 g (1.001 kg), loaded from a file: its default tolerances (1e-9) see a 1 g payload.
#[test]
fn check_model_passes_builtin_and_fails_for_edited_link2_mass() {
    let builtin = MujocoPlant::load_model(None).expect("built-in model loads");
    let report = check_model(builtin, &ArmParams::table_i(), &states(1000)).unwrap();
    eprintln!("{report}");
    assert!(report.ok(), "built-in model fails its own check:\n{report}");
    assert_eq!(report.lines.len(), 4);

    // The unedited model loaded from a file passes too (the file route is not the failure).
    let same = TempModel::new("unedited", BUILTIN_MODEL);
    let model = MujocoPlant::load_model(Some(same.path())).expect("unedited copy loads");
    assert!(check_model(model, &ArmParams::table_i(), &states(200)).unwrap().ok());

    let edited = TempModel::new("m2-1.001", &builtin_with_link2_mass("1.001"));
    let model = MujocoPlant::load_model(Some(edited.path())).expect("edited copy loads");
    let report = check_model(model, &ArmParams::table_i(), &states(1000)).unwrap();
    eprintln!("{report}");
    assert!(!report.ok(), "edited model passes the check:\n{report}");
    for line in &report.lines {
        assert!(!line.ok(), "line `{}` passes for a 1 g mass edit:\n{report}", line.name);
    }
    assert!(report.to_string().contains("FAIL"));
    // The edited model is the analytic model with m2 = 1.001: that passes again.
    let model = MujocoPlant::load_model(Some(edited.path())).unwrap();
    let p = ArmParams { m2: 1.001, ..ArmParams::table_i() };
    assert!(check_model(model, &p, &states(200)).unwrap().ok());
    let path = edited.path().to_path_buf();
    drop(edited);
    assert!(!path.exists(), "temp model not removed");
}

/// Loads `xml` (via a temp file) and expects `Err(Error::Model { .. })` with a one-line message
/// whose text contains `needle`.
fn expect_model_error(tag: &str, xml: &str, needle: &str) {
    let file = TempModel::new(tag, xml);
    expect_load_error(file.path(), needle);
}

fn expect_load_error(path: &Path, needle: &str) {
    let result = std::panic::catch_unwind(|| MujocoPlant::load_model(Some(path)));
    let result = result.unwrap_or_else(|_| panic!("{}: load_model panicked", path.display()));
    let err = match result {
        Ok(_) => panic!("{}: bad model loaded", path.display()),
        Err(e) => e,
    };
    assert!(matches!(err, Error::Model { .. }), "{}: expected Error::Model, got {err:?}", path.display());
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(!msg.contains('\n') && !msg.contains('\r'), "message is not one line: {msg:?}");
    assert!(!msg.trim().is_empty());
    assert!(
        msg.to_lowercase().contains(&needle.to_lowercase()),
        "message {msg:?} does not mention {needle:?}"
    );
}

const ONE_HINGE: &str = r#"<mujoco>
  <option integrator="RK4" timestep="0.001"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
    </body>
  </worldbody>
  <actuator><motor joint="q1"/></actuator>
</mujoco>"#;

const TWO_JOINTS_ONE_ACTUATOR: &str = r#"<mujoco>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.25 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="q1"/></actuator>
</mujoco>"#;

const SLIDE_JOINT: &str = r#"<mujoco>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="q2" type="slide" axis="1 0 0"/>
        <inertial pos="0.25 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="q1"/><motor joint="q2"/></actuator>
</mujoco>"#;

/// Bad model files — missing, malformed XML, one hinge joint, two joints but one actuator, a
/// slide joint — make `MujocoPlant::load_model` return `Err(Error::Model { .. })` whose message
/// is one line naming the problem; it never panics (checked with `catch_unwind`).
#[test]
fn bad_models_are_one_line_model_errors_not_panics() {
    let missing = std::env::temp_dir().join(format!("arekf-bench-no-such-model-{}.xml", std::process::id()));
    assert!(!missing.exists());
    expect_load_error(&missing, "no such file");
    // A path with an interior NUL cannot reach MuJoCo's C string (mujoco-rs would panic there).
    expect_load_error(Path::new("two\0link.xml"), "no such file");
    // A folder is not a model file, and is named as a folder.
    expect_load_error(&std::env::temp_dir(), "is a folder");

    // Malformed XML, several ways: MuJoCo's multi-line parser messages are folded to one line.
    expect_model_error("truncated", &BUILTIN_MODEL[..BUILTIN_MODEL.len() / 2], "");
    expect_model_error("not-xml", "this is not XML at all\n{\n", "");
    expect_model_error("empty", "", "");
    expect_model_error("unknown-attr", &BUILTIN_MODEL.replace("mass=\"1.0\"", "mass=\"heavy\""), "");

    expect_model_error("one-hinge", ONE_HINGE, "two hinge joints");
    expect_model_error("one-actuator", TWO_JOINTS_ONE_ACTUATOR, "two actuators");
    expect_model_error("slide", SLIDE_JOINT, "hinge");
}

/// `PlantOverrides::validate` rejects negative, zero, NaN and infinite masses and inertias
/// (and negative or NaN lengths, damping, friction, armature) with `Error::Scenario` naming the
/// dotted key; valid overrides pass; `MujocoPlant::new` refuses the same overrides.
#[test]
fn plant_overrides_validate_rejects_bad_values_naming_the_key() {
    let bad: [(&str, PlantOverrides); 15] = [
        ("plant.m1", PlantOverrides { m1: Some(-1.0), ..Default::default() }),
        ("plant.m2", PlantOverrides { m2: Some(f64::NAN), ..Default::default() }),
        ("plant.m2", PlantOverrides { m2: Some(-0.5), ..Default::default() }),
        ("plant.m2", PlantOverrides { m2: Some(0.0), ..Default::default() }),
        ("plant.m1", PlantOverrides { m1: Some(f64::INFINITY), ..Default::default() }),
        ("plant.I1", PlantOverrides { i1: Some(-0.1), ..Default::default() }),
        ("plant.I2", PlantOverrides { i2: Some(f64::NAN), ..Default::default() }),
        ("plant.lc2", PlantOverrides { lc2: Some(f64::NAN), ..Default::default() }),
        ("plant.lc1", PlantOverrides { lc1: Some(-0.25), ..Default::default() }),
        ("plant.damping", PlantOverrides { damping: Some(PerJoint::from(-1.0)), ..Default::default() }),
        (
            "plant.frictionloss",
            PlantOverrides { frictionloss: Some(PerJoint::from(f64::NAN)), ..Default::default() },
        ),
        ("plant.armature", PlantOverrides { armature: Some(PerJoint::from(-0.01)), ..Default::default() }),
        ("plant.payload", PlantOverrides { payload: Some(-0.5), ..Default::default() }),
        ("plant.payload", PlantOverrides { payload: Some(f64::NAN), ..Default::default() }),
        (
            "plant.payload_offset",
            PlantOverrides {
                payload: Some(0.5),
                payload_offset: Some([0.1, f64::NAN]),
                ..Default::default()
            },
        ),
    ];
    for (key, o) in bad {
        match o.validate("plant") {
            Err(Error::Scenario { key: k, message }) => {
                assert_eq!(k, key, "wrong key for {o:?} ({message})");
                assert!(!message.contains('\n'));
            }
            other => panic!("{o:?}: expected a scenario error naming {key}, got {other:?}"),
        }
        let err = o.validate("plant").unwrap_err().to_string();
        assert!(err.contains(key), "message {err:?} does not name {key}");
        let model = MujocoPlant::load_model(None).unwrap();
        assert!(
            matches!(MujocoPlant::new(model, &o, None, None, 1), Err(Error::Scenario { .. })),
            "MujocoPlant::new accepted {o:?}"
        );
    }
    // The prefix is the caller's (nominal parameters use the same checks).
    let o = PlantOverrides { m2: Some(-1.0), ..Default::default() };
    assert!(matches!(o.validate("nominal"), Err(Error::Scenario { key, .. }) if key == "nominal.m2"));

    let good = PlantOverrides {
        m1: Some(0.8),
        m2: Some(1.5),
        i1: Some(0.2),
        i2: Some(0.3),
        lc1: Some(0.0),
        lc2: Some(0.3),
        damping: Some(PerJoint::from(0.0)),
        frictionloss: Some(PerJoint::from(0.1)),
        armature: Some(PerJoint::from(0.0)),
        payload: Some(0.0),
        payload_offset: Some([0.1, -0.2]),
    };
    assert!(good.validate("plant").is_ok());
    assert!(PlantOverrides::default().validate("plant").is_ok());
}

// ---------------------------------------------------------------------------------------------
// 11. Pipeline stages the plant switches off
// ---------------------------------------------------------------------------------------------

/// Steps `plant` (one MuJoCo step per call) and a raw `MjData` of `reference` side by side from
/// the same state under the same random torques for `n` steps; true when every state is
/// bit-identical.
fn same_trajectory(plant: &mut MujocoPlant, reference: mujoco_rs::prelude::MjModel, n: usize) -> bool {
    let mut data = mujoco_rs::prelude::MjData::new(Box::new(reference));
    data.set_const();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let x0 = State::new(0.4, -0.7, 1.0, -2.0);
    plant.set_state(&x0);
    data.qpos_mut().copy_from_slice(&[x0[0], x0[1]]);
    data.qvel_mut().copy_from_slice(&[x0[2], x0[3]]);
    data.forward();
    for k in 0..n {
        let (u, d) = random_torques(&mut rng);
        plant.step_period(&u, &d);
        data.ctrl_mut().copy_from_slice(u.as_slice());
        data.qfrc_applied_mut().copy_from_slice(d.as_slice());
        data.step();
        let x = plant.state();
        let y = [data.qpos()[0], data.qpos()[1], data.qvel()[0], data.qvel()[1]];
        if x.as_slice().iter().zip(y).any(|(a, b)| a.to_bits() != b.to_bits()) {
            eprintln!("differs at step {k}: {x:?} vs {y:?}");
            return false;
        }
    }
    true
}

/// The plant switches off exactly the stages the model does not need: all twelve for Table I;
/// for the realistic arm (dry friction, limits) the constraint stage and its solver settings
/// stay on; a frictionloss override keeps constraint and frictionloss; Euler with damping keeps
/// eulerdamp. Each plant's trajectory (3000 steps under random torques, through limits and
/// friction) is bit-identical to MuJoCo's with every stage on, while switching the constraint
/// stage off on the realistic arm does change it (so the comparison can fail).
#[test]
fn unneeded_pipeline_stages_are_off_and_steps_stay_bit_identical() {
    use arekf_bench::plant::{ActuatorPolicy, REALISTIC_MODEL};
    use mujoco_rs::prelude::MjModel;
    let all = [
        "constraint",
        "equality",
        "frictionloss",
        "limit",
        "contact",
        "warmstart",
        "filterparent",
        "refsafe",
        "sensor",
        "midphase",
        "eulerdamp",
        "nativeccd",
        "island",
    ];
    let mut table_i = mujoco_with(&PlantOverrides::default());
    assert_eq!(table_i.disabled_stages(), all, "contact is the model's own");
    assert!(same_trajectory(&mut table_i, MjModel::from_xml_string(BUILTIN_MODEL).unwrap(), 3000));

    let realistic =
        || MujocoPlant::load_model_with(Some(Path::new("two_link_realistic")), ActuatorPolicy::AsModelled);
    let mut plant =
        MujocoPlant::new(realistic().unwrap(), &PlantOverrides::default(), None, None, 1).unwrap();
    let kept = ["constraint", "frictionloss", "limit", "warmstart", "refsafe", "island"];
    let off = plant.disabled_stages();
    assert!(kept.iter().all(|k| !off.contains(k)), "{off:?}");
    assert_eq!(off, ["equality", "contact", "filterparent", "sensor", "midphase", "eulerdamp", "nativeccd"]);
    assert!(same_trajectory(&mut plant, MjModel::from_xml_string(REALISTIC_MODEL).unwrap(), 3000));
    let mut no_constraint = MjModel::from_xml_string(REALISTIC_MODEL).unwrap();
    no_constraint.opt_mut().disableflags |= 1; // mjDSBL_CONSTRAINT
    let mut plant =
        MujocoPlant::new(realistic().unwrap(), &PlantOverrides::default(), None, None, 1).unwrap();
    assert!(!same_trajectory(&mut plant, no_constraint, 3000), "friction and limits must matter");

    let fric = PlantOverrides { frictionloss: Some(PerJoint::from(0.2)), ..Default::default() };
    let off = mujoco_with(&fric).disabled_stages();
    assert!(
        !off.contains(&"constraint") && !off.contains(&"frictionloss") && off.contains(&"limit"),
        "{off:?}"
    );

    let damped = PlantOverrides { damping: Some(PerJoint::from(0.3)), ..Default::default() };
    let model = MujocoPlant::load_model(None).unwrap();
    let mut euler = MujocoPlant::new(model, &damped, None, Some(Integrator::Euler), 1).unwrap();
    assert!(!euler.disabled_stages().contains(&"eulerdamp"));
    let mut reference = MjModel::from_xml_string(BUILTIN_MODEL).unwrap();
    reference.opt_mut().integrator = 0; // mjINT_EULER
    for j in 0..2 {
        reference.dof_damping_mut()[j] = 0.3;
    }
    assert!(same_trajectory(&mut euler, reference, 3000));
}
