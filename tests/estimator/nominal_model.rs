use super::common::random_state;
use super::fixture_io::{DIR, MODES, mode_name, parse_inputs};
use arekf_bench::estimator::{
    Discretization, EkfRule, Estimator, EstimatorConfig, FilterError, Innovation, Kalman, KalmanCore,
    ProcessModel, Propagate, UpdateRule,
};
use arekf_bench::plant::{Integrator, JointChoice, MujocoProcess};
use arekf_bench::{ArmParams, Mat4, MujocoPlant, PlantOverrides, State, Vec2};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Ts, s.
const TS: f64 = 0.005;

/// The MuJoCo nominal model of the shipped Table I arm with the nominal `overrides`, one
/// Euler step of Ts.
fn mujoco_model(overrides: &PlantOverrides) -> MujocoProcess {
    let model = MujocoPlant::load_model(None).unwrap();
    MujocoProcess::new(model, &JointChoice::Auto, overrides, TS, Integrator::Euler).unwrap()
}

/// The analytic model with `params` and the semi-implicit discretization over Ts.
fn semi_implicit(params: ArmParams) -> ProcessModel {
    ProcessModel { params, ts: TS, discretization: Discretization::SemiImplicit }
}

/// 200 seeded random states (angles in [−π, π], velocities in [−5, 5] rad/s) and torques in
/// [−20, 20] N·m.
fn samples(seed: u64) -> Vec<(State, Vec2)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..200)
        .map(|_| {
            let x = random_state(&mut rng);
            (x, Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0)))
        })
        .collect()
}

/// Largest |x⁺_mujoco − x⁺_analytic| / max(1, |x⁺|∞) over the samples, with the given
/// nominal overrides on the file and the same overrides applied to Table I analytically.
fn worst_step_difference(overrides: &PlantOverrides, seed: u64) -> f64 {
    let mut mj = mujoco_model(overrides);
    let analytic = semi_implicit(overrides.apply_to(&ArmParams::table_i()));
    let mut worst = 0.0_f64;
    for (x, u) in samples(seed) {
        let (a, b) = (mj.step_arm(&x, &u), analytic.step(&x, &u));
        worst = worst.max((a - b).amax() / b.amax().max(1.0));
    }
    worst
}

// The round-off of one step: MuJoCo and the analytic model compute q̈ = D⁻¹(u − C q̇ − G) by
// different operation orders (MuJoCo's RNE and LDLᵀ factor, the analytic closed form and
// 2×2 solve), then both take q̇ + h q̈ and q + h q̇⁺ in the same order. Measured (--nocapture):
// 2.8e-16 at the nominal parameters, 6.5e-16 with overrides. 1e-14 leaves margin for another
// platform's libm; explicit Euler's state differs from the semi-implicit one by h² q̈ ≈ 1e-3.
const STEP_TOL: f64 = 1e-14;

/// MuJoCo's Euler step of the shipped Table I arm (timestep = Ts = 5 ms, no damping) is the
/// analytic semi-implicit Euler step to round-off at 200 random states and torques.
#[test]
fn mujoco_euler_step_equals_the_analytic_semi_implicit_step_to_round_off() {
    let worst = worst_step_difference(&PlantOverrides::default(), 21);
    println!("MuJoCo Euler vs analytic semi-implicit x⁺, Table I: max relative difference {worst:.3e}");
    assert!(worst < STEP_TOL, "max relative |Δx⁺| = {worst:e}");
    // The identity needs the right reference: explicit Euler is not it.
    let mut mj = mujoco_model(&PlantOverrides::default());
    let euler = ProcessModel { discretization: Discretization::Euler, ..semi_implicit(ArmParams::table_i()) };
    let off =
        samples(21).iter().map(|(x, u)| (mj.step_arm(x, u) - euler.step(x, u)).amax()).fold(0.0, f64::max);
    assert!(off > 1e4 * STEP_TOL, "explicit Euler should differ by ~h² q̈: {off:e}");
}

/// The nominal parameters reach the MuJoCo model through the plant's own override mechanism:
/// with m2, I2, lc2, lc1 and armature overridden on the file, MuJoCo's step equals the analytic
/// semi-implicit step of Table I with the same overrides applied (`PlantOverrides::apply_to`).
#[test]
fn nominal_overrides_reach_the_mujoco_model_as_they_reach_the_plant() {
    let overrides = PlantOverrides {
        m2: Some(1.4),
        i2: Some(0.3),
        lc1: Some(0.2),
        lc2: Some(0.3),
        armature: Some(arekf_bench::plant::PerJoint::Each([0.01, 0.02])),
        ..PlantOverrides::default()
    };
    let worst = worst_step_difference(&overrides, 22);
    println!("MuJoCo Euler vs analytic semi-implicit x⁺, overridden: max relative difference {worst:.3e}");
    assert!(worst < STEP_TOL, "max relative |Δx⁺| = {worst:e}");
    // And the overrides matter: the Table I analytic model is far from it.
    let mut mj = mujoco_model(&overrides);
    let table_i = semi_implicit(ArmParams::table_i());
    let off =
        samples(22).iter().map(|(x, u)| (mj.step_arm(x, u) - table_i.step(x, u)).amax()).fold(0.0, f64::max);
    assert!(off > 1e-3, "the overrides should change the step: {off:e}");
}

/// Largest |F_mujoco − F_analytic| entry over the samples, for the analytic `discretization`.
fn worst_jacobian_difference(discretization: Discretization, seed: u64) -> f64 {
    let mut mj = mujoco_model(&PlantOverrides::default());
    let analytic = ProcessModel { discretization, ..semi_implicit(ArmParams::table_i()) };
    let mut worst = 0.0_f64;
    for (x, u) in samples(seed) {
        let ((_, a), (_, b)) = (mj.propagate_arm(&x, &u), analytic.propagate(&x, &u));
        worst = worst.max((a - b).amax());
    }
    worst
}

// The forward difference's error: truncation ε/2·|∂²x⁺/∂x²| (x⁺'s second derivatives are h
// and h² times those of q̈, O(10²) at 5 rad/s: ≲ 1e-6·0.5·0.5) and rounding ≈ 2.2e-16·|x⁺|/ε
// ≈ 1e-9. Measured (--nocapture): 1.7e-7 (F's entries are O(1) on the diagonal, h in the
// q–q̇ block). 1e-6 is above it by 6×, while a missing h² ∂q̈/∂q block (explicit Euler's F)
// or one with the wrong sign is off by h²|∂q̈/∂q| (measured 1.1e-3): checked ≥ 100× the bound.
const JACOBIAN_TOL: f64 = 1e-6;

/// MuJoCo's F by forward differences (ε = 1e-6, 5 steps) equals the analytic semi-implicit
/// Jacobian to the finite-difference error at 200 random states and torques; explicit Euler's
/// F (the h² ∂q̈/∂q and h² ∂q̈/∂q̇ terms missing) is far outside that bound.
#[test]
fn mujoco_fd_jacobian_equals_the_analytic_semi_implicit_jacobian_to_the_fd_error() {
    let worst = worst_jacobian_difference(Discretization::SemiImplicit, 23);
    let euler = worst_jacobian_difference(Discretization::Euler, 23);
    println!(
        "MuJoCo FD F vs analytic semi-implicit F: max |ΔF| {worst:.3e} (vs explicit Euler's F: {euler:.3e})"
    );
    assert!(worst < JACOBIAN_TOL, "max |ΔF| = {worst:e}");
    assert!(euler > 100.0 * JACOBIAN_TOL, "the bound must catch a missing h² term: {euler:e}");
}

/// A step depends on (x, u) alone: the same (x, u) after other states and torques gives the
/// same bits (the scratch data is fully reset), the `Propagate<4>` path (through `&self`)
/// equals the `&mut` one and the slice one, and a period other than Ts is refused as NaN.
#[test]
#[allow(clippy::float_cmp)] // bit-for-bit equality is the claim
fn mujoco_process_steps_depend_on_x_and_u_alone() {
    let mut mj = mujoco_model(&PlantOverrides::default());
    let s = samples(24);
    let first = mj.propagate_arm(&s[0].0, &s[0].1);
    for (x, u) in &s[1..20] {
        let _ = mj.propagate_arm(x, u);
    }
    assert_eq!(mj.propagate_arm(&s[0].0, &s[0].1), first);
    assert_eq!(mj.propagate_n(&s[0].0, s[0].1.as_slice(), TS), first);
    let (mut xn, mut f) = ([0.0; 4], [0.0; 16]);
    mj.propagate_into(s[0].0.as_slice(), s[0].1.as_slice(), &mut xn, &mut f).unwrap();
    assert_eq!((State::from(xn), Mat4::from_column_slice(&f)), first);
    let err = mj.propagate_into(&[0.0; 3], &[0.0; 2], &mut xn, &mut f).unwrap_err().to_string();
    assert_eq!(err, "MujocoProcess::propagate_into: x has 3 entries, expected 4");
    // A state MuJoCo cannot integrate gives NaN, and the next step is as if it never was.
    let (x, f) = mj.propagate_arm(&State::new(f64::NAN, 0.0, 0.0, 0.0), &s[0].1);
    assert!(x.iter().chain(f.iter()).all(|v| v.is_nan()), "a bad state must give NaN");
    assert_eq!(mj.propagate_arm(&s[0].0, &s[0].1), first);
    let (x, f) = mj.propagate_n(&s[0].0, s[0].1.as_slice(), 0.001);
    assert!(x.iter().chain(f.iter()).all(|v| v.is_nan()), "h ≠ Ts must be refused");
    fn send<T: Send>(_: &T) {}
    send(&mj);
}

/// The nominal model refuses what one forward-differenced step cannot be, each in one line:
/// RK4 (whose `mjd_transitionFD` would abort the process) and implicit, a non-positive
/// period, and a model whose step is not a smooth map of (q, q̇) and u (the realistic arm:
/// motor lag, dry friction, joint limits).
#[test]
fn mujoco_process_refuses_rk4_implicit_bad_periods_and_non_smooth_models() {
    let build = |integrator, ts| {
        let model = MujocoPlant::load_model(None).unwrap();
        MujocoProcess::new(model, &JointChoice::Auto, &PlantOverrides::default(), ts, integrator)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        build(Integrator::Rk4, TS),
        "scenario key `nominal.integrator`: rk4 is not allowed: the nominal model takes one euler or implicitfast step per period"
    );
    assert!(
        build(Integrator::Implicit, TS).starts_with("scenario key `nominal.integrator`: implicit is not")
    );
    assert_eq!(build(Integrator::Euler, 0.0), "scenario key `ts`: 0 is not allowed: must be > 0 s");
    let realistic = MujocoPlant::load_model_with(
        Some(std::path::Path::new("two_link_realistic")),
        arekf_bench::plant::ActuatorPolicy::AsModelled,
    )
    .unwrap();
    let err =
        MujocoProcess::new(realistic, &JointChoice::Auto, &PlantOverrides::default(), TS, Integrator::Euler)
            .map(|_| ())
            .unwrap_err()
            .to_string();
    assert!(err.starts_with("model nominal: its step is not a smooth map"), "{err}");
    assert!(!err.contains('\n'), "{err}");
    // implicitfast is accepted and, on an undamped arm, is the same semi-implicit step.
    let model = MujocoPlant::load_model(None).unwrap();
    let mut fast = MujocoProcess::new(
        model,
        &JointChoice::Auto,
        &PlantOverrides::default(),
        TS,
        Integrator::Implicitfast,
    )
    .unwrap();
    let analytic = semi_implicit(ArmParams::table_i());
    for (x, u) in samples(25).iter().take(20) {
        let (a, b) = (fast.step_arm(x, u), analytic.step(x, u));
        assert!((a - b).amax() / b.amax().max(1.0) < STEP_TOL, "{a} vs {b}");
    }
}

/// The EKF whose time update propagates with the MuJoCo nominal model (x⁻ = one MuJoCo step,
/// P⁻ = F P Fᵀ + Q with the forward-difference F) and whose measurement update is the EKF's.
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

/// [`MujocoPredict`] with F by central differences of the MuJoCo step (ε = 1e-6, 9 steps, here
/// in the test): the control that tells the forward difference's truncation error from a
/// difference of the models.
#[derive(Debug, Clone)]
struct MujocoCentral(MujocoProcess);

impl UpdateRule<4> for MujocoCentral {
    fn update<const M: usize>(
        &mut self,
        core: &mut KalmanCore<4>,
        y: &State,
    ) -> Result<Innovation<M>, FilterError> {
        UpdateRule::<4>::update::<M>(&mut EkfRule, core, y)
    }

    fn predict(&mut self, core: &mut KalmanCore<4>, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let x = *core.x();
        let u = &Vec2::from_column_slice(u);
        let mut f = Mat4::zeros();
        for j in 0..4 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += 1e-6;
            xm[j] -= 1e-6;
            f.set_column(j, &((self.0.step_arm(&xp, u) - self.0.step_arm(&xm, u)) / (xp[j] - xm[j])));
        }
        let xn = self.0.step_arm(&x, u);
        core.time_update(xn, &f, dt)
    }
}

/// Per period: the largest |Δx̂| and the largest |ΔP| relative to max |P| between the analytic
/// semi-implicit EKF and the MuJoCo-model EKF (forward differences, or central with `central`).
fn ekf_differences(mode: arekf_bench::estimator::MeasureMode, central: bool) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(format!("{DIR}/core_inputs.csv")).unwrap();
    let inputs = parse_inputs(&text, mode);
    let cfg =
        EstimatorConfig { mode, process: semi_implicit(ArmParams::table_i()), ..EstimatorConfig::default() };
    let mut analytic = Kalman::with_rule(&cfg, EkfRule);
    let mut mj: Box<dyn Estimator> = if central {
        Box::new(Kalman::with_rule(&cfg, MujocoCentral(mujoco_model(&PlantOverrides::default()))))
    } else {
        Box::new(Kalman::with_rule(&cfg, MujocoPredict(mujoco_model(&PlantOverrides::default()))))
    };
    let (x0, p0) = ([0.05, -0.05, 0.0, 0.0], DMatrix::<f64>::identity(4, 4) * 1e-2);
    analytic.reset(&x0, p0.as_view());
    mj.reset(&x0, p0.as_view());
    let mut out = Vec::with_capacity(inputs.len());
    for (u, z) in &inputs {
        analytic.predict(u.as_slice(), TS).unwrap();
        mj.predict(u.as_slice(), TS).unwrap();
        if let Some(z) = z {
            analytic.update(z).unwrap();
            mj.update(z).unwrap();
        }
        let dx =
            analytic.estimate().iter().zip(mj.estimate()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let pa = analytic.core().p();
        let pm = mj.covariance().unwrap();
        let dp = (0..16).map(|k| (pa[k] - pm[(k % 4, k / 4)]).abs()).fold(0.0, f64::max);
        out.push((dx, dp / pa.amax()));
    }
    out
}

// The filters differ only in F (the forward difference's truncation error, ~1.7e-7 at most
// against O(1) entries, of one sign along a trajectory: ε/2 times x⁺'s second derivative) and
// in x⁻ by round-off. The bias of F biases P⁻, so the gain, so x̂: the differences grow over
// the filter's memory and then slowly with the run. Measured (--nocapture, 200 periods):
// full mode x̂ ≤ 6.2e-7, P ≤ 1.7e-6 relative; position mode x̂ ≤ 1.1e-6, P ≤ 7.4e-7. With F by
// central differences instead (the truncation error ε²/6·x⁺‴ ≈ 1e-13, rounding ≈ 1e-10) both
// fall to ≤ 1e-9: what is left with forward differences is their own error, not a difference
// of the models. Bounds: 1e-5 for forward (≥ 6× the measured), 1e-8 for central (≥ 10×).
const EKF_TOL: f64 = 1e-5;
const EKF_CENTRAL_TOL: f64 = 1e-8;

/// The two-link EKF with the MuJoCo nominal model, fed the recorded (u, y) of
/// tests/fixtures/core_inputs.csv (both modes, 200 periods each), gives the x̂ and P of the
/// analytic EKF with the semi-implicit discretization to the finite-difference error at every
/// period (and to ~1e-10 with central differences, the control). The per-period largest
/// differences go to target/nominal-model/ekf_identity.csv.
#[test]
fn mujoco_model_ekf_equals_the_analytic_semi_implicit_ekf_to_the_fd_error() {
    let mut csv = String::from("mode,step,max_abs_dx,max_rel_dp,central_max_abs_dx,central_max_rel_dp\n");
    let mut worst = Vec::new();
    for mode in MODES {
        let d = ekf_differences(mode, false);
        let c = ekf_differences(mode, true);
        let max =
            |d: &[(f64, f64)]| d.iter().fold((0.0_f64, 0.0_f64), |(a, b), (x, p)| (a.max(*x), b.max(*p)));
        let ((wx, wp), (cx, cp)) = (max(&d), max(&c));
        println!(
            "MuJoCo-model EKF vs analytic semi-implicit EKF ({}): max |Δx̂| {wx:.3e}, max |ΔP|/|P| {wp:.3e}; with central differences {cx:.3e}, {cp:.3e}",
            mode_name(mode)
        );
        worst.push((mode_name(mode), wx, wp, cx, cp));
        for (k, ((x, p), (xc, pc))) in d.iter().zip(&c).enumerate() {
            csv.push_str(&format!("{},{k},{x:e},{p:e},{xc:e},{pc:e}\n", mode_name(mode)));
        }
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/nominal-model");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("ekf_identity.csv"), csv).unwrap();
    for (mode, wx, wp, cx, cp) in worst {
        assert!(wx < EKF_TOL && wp < EKF_TOL, "{mode}: |Δx̂| {wx:e}, |ΔP| {wp:e}");
        assert!(cx < EKF_CENTRAL_TOL && cp < EKF_CENTRAL_TOL, "{mode} (central): |Δx̂| {cx:e}, |ΔP| {cp:e}");
    }
}
