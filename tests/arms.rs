//! The test set of arms (tests/arms/*.xml), each drawn in its own frames: the planar two-link
//! parameters extracted from each (docs/conventions.md) make the analytic model agree with
//! MuJoCo, and the analytic model keeps its physics identities at those parameters.
//!
//! Tolerances: the quantities are O(1–10) on these arms, so round-off is ≈1e-14; MuJoCo's
//! mass matrix and bias are held to 1e-9 (the bound; measured ≲ 1e-13), the identities
//! to 1e-12.

use arekf_bench::plant::{ArmExtract, JointChoice};
use arekf_bench::testing::check::random_state;
use arekf_bench::testing::math::{positions, velocities};
use arekf_bench::{ArmParams, Mat2, State, Vec2};
use mujoco_rs::prelude::{MjData, MjModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

const STATES: usize = 500;

/// Every arm of the test set, by file name.
pub(crate) fn arm_files() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    files.sort();
    assert!(files.len() >= 14, "the test set has {} arms", files.len());
    files
}

fn load(path: &std::path::Path) -> (MjModel, ArmExtract) {
    let model = MjModel::from_xml(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let arm = ArmExtract::from_model(&model, &JointChoice::Auto)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (model, arm)
}

/// MuJoCo's arm block of the mass matrix and its bias at the arm state `x` (the other joints at
/// qpos0 and at rest), and the largest coupling entry between the arm and the other dofs.
fn mujoco_at(data: &mut MjData<&MjModel>, arm: &ArmExtract, x: &State) -> (Mat2, Vec2, f64) {
    data.reset();
    for k in 0..2 {
        data.qpos_mut()[arm.qpos_adr[k]] = x[k];
        data.qvel_mut()[arm.dof_adr[k]] = x[2 + k];
    }
    data.forward();
    let nv = data.qvel().len();
    let mut m = vec![0.0; nv * nv];
    data.full_m(&mut m).unwrap();
    let [a, b] = arm.dof_adr;
    let d = Mat2::new(m[a * nv + a], m[a * nv + b], m[b * nv + a], m[b * nv + b]);
    let bias = Vec2::new(data.qfrc_bias()[a], data.qfrc_bias()[b]);
    let mut coupling = 0.0_f64;
    for i in [a, b] {
        for j in (0..nv).filter(|j| *j != a && *j != b) {
            coupling = coupling.max(m[i * nv + j].abs());
        }
    }
    (d, bias, coupling)
}

/// A state around the arm's drawn pose: angles within ±π of the offsets.
fn state_near(p: &ArmParams, rng: &mut ChaCha8Rng) -> State {
    let x = random_state(rng);
    State::new(x[0] + p.offset[0], x[1] + p.offset[1], x[2], x[3])
}

/// At its extracted parameters, every arm's analytic D(q) and C(q, q̇) q̇ + G(q) equal MuJoCo's
/// `mj_fullM` block and `qfrc_bias` at the arm's own qpos/qvel addresses, within 1e-9, and the
/// arm is uncoupled (zero mass-matrix entries) from any other joint.
#[test]
fn every_test_arm_matches_mujoco_at_its_extracted_parameters() {
    for path in arm_files() {
        let (model, arm) = load(&path);
        let p = arm.params;
        let mut data = MjData::new(&model);
        let mut rng = ChaCha8Rng::seed_from_u64(18);
        let (mut dm, mut db, mut dc) = (0.0_f64, 0.0_f64, 0.0_f64);
        for _ in 0..STATES {
            let x = state_near(&p, &mut rng);
            let (q, dq) = (positions(&x), velocities(&x));
            let (d, bias, coupling) = mujoco_at(&mut data, &arm, &x);
            dm = dm.max((d - p.mass_matrix(&q)).abs().max());
            db = db.max((bias - p.bias_force(&q, &dq)).abs().max());
            dc = dc.max(coupling);
        }
        eprintln!("{}: max |dD| {dm:.2e}, max |dbias| {db:.2e}", path.display());
        assert!(dm <= 1e-9 && db <= 1e-9, "{}: |dD| {dm:e}, |dbias| {db:e}", path.display());
        assert!(dc <= 1e-12, "{}: the arm is coupled to another joint ({dc:e})", path.display());
    }
}

/// Ḋ − 2C is skew-symmetric on every arm (the passivity property of the Christoffel form),
/// whatever its offsets, signs and centres of mass.
#[test]
fn d_dot_minus_two_c_is_skew_on_every_test_arm() {
    for path in arm_files() {
        let (_, arm) = load(&path);
        let p = arm.params;
        let mut rng = ChaCha8Rng::seed_from_u64(19);
        for _ in 0..STATES {
            let x = state_near(&p, &mut rng);
            let (q, dq) = (positions(&x), velocities(&x));
            let n = p.mass_matrix_rate(&q, &dq) - 2.0 * p.coriolis_matrix(&q, &dq);
            assert!(
                (n + n.transpose()).abs().max() <= 1e-12,
                "{}: N + N^T = {}",
                path.display(),
                n + n.transpose()
            );
            // Ḋ is the derivative of D along the motion.
            let e = 1e-6;
            let fd = (p.mass_matrix(&(q + dq * e)) - p.mass_matrix(&(q - dq * e))) / (2.0 * e);
            assert!((fd - p.mass_matrix_rate(&q, &dq)).abs().max() <= 1e-7, "{}: Ddot", path.display());
        }
    }
}

/// G = ∂V/∂q (the gravity torque is the gradient of the energy's potential) and, torque-free
/// and undamped, the energy is conserved along an RK4 path, on every arm.
#[test]
fn energy_is_conserved_and_gravity_is_its_gradient_on_every_test_arm() {
    for path in arm_files() {
        let (_, arm) = load(&path);
        let p = ArmParams { damping: [0.0; 2], ..arm.params };
        let mut rng = ChaCha8Rng::seed_from_u64(20);
        for _ in 0..50 {
            let x = state_near(&p, &mut rng);
            let q = positions(&x);
            let v = |q: Vec2| p.energy(&State::new(q[0], q[1], 0.0, 0.0));
            let e = 1e-6;
            for k in 0..2 {
                let dqk = Vec2::new(if k == 0 { e } else { 0.0 }, if k == 1 { e } else { 0.0 });
                let grad = (v(q + dqk) - v(q - dqk)) / (2.0 * e);
                let g = p.gravity_torque(&q)[k];
                assert!(
                    (grad - g).abs() <= 1e-7 * (1.0 + g.abs()),
                    "{}: dV/dq{} {grad} vs G {g}",
                    path.display(),
                    k + 1
                );
            }
        }
        let mut x = State::new(p.offset[0] + 0.3, p.offset[1] - 0.5, 1.0, -2.0);
        let e0 = p.energy(&x);
        for _ in 0..2000 {
            x = p.rk4_step(&x, &Vec2::zeros(), 1e-4);
        }
        let drift = (p.energy(&x) - e0).abs();
        assert!(drift <= 1e-9 * (1.0 + e0.abs()), "{}: energy drift {drift:e} of {e0}", path.display());
    }
}

/// The analytic Jacobian ∂ẋ/∂x equals central differences on every arm, and ẋ from
/// `derivative_and_jacobian` is bit-identical to `state_derivative`.
#[test]
fn jacobian_matches_central_differences_on_every_test_arm() {
    for path in arm_files() {
        let (_, arm) = load(&path);
        let p = arm.params;
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for _ in 0..100 {
            let x = state_near(&p, &mut rng);
            let tau = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            let (f, a) = p.derivative_and_jacobian(&x, &tau);
            assert_eq!(f, p.state_derivative(&x, &tau));
            let e = 1e-6;
            for j in 0..4 {
                let mut dx = State::zeros();
                dx[j] = e;
                let fd =
                    (p.state_derivative(&(x + dx), &tau) - p.state_derivative(&(x - dx), &tau)) / (2.0 * e);
                for i in 0..4 {
                    let scale = 1.0 + fd[i].abs();
                    assert!(
                        (fd[i] - a[(i, j)]).abs() <= 1e-5 * scale,
                        "{}: A[{i}][{j}] {} vs FD {}",
                        path.display(),
                        a[(i, j)],
                        fd[i]
                    );
                }
            }
        }
    }
}

fn bench(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arekf-bench")).args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A team's CI check: `check --model arm.xml` on an arm drawn in its own frames passes at its
/// extracted parameters and prints them as a `[nominal]` block; pinned in a scenario file, the
/// same file passes, and a drifted file (link 2 heavier) fails, exit 1, naming the parameter
/// and the base parameters behind it, in the text and the JUnit report.
#[test]
fn check_pins_an_arms_extracted_parameters_and_catches_drift() {
    let dir = std::env::temp_dir().join(format!("arekf-bench-pin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let arm = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/all_motors.xml");
    let arm_s = arm.to_str().unwrap();
    let (c, out, err) = bench(&["check", "--model", arm_s, "--states", "300"]);
    assert_eq!(c, Some(0), "{out}{err}");
    let block: String = out
        .lines()
        .skip_while(|l| !l.starts_with("[nominal]"))
        .take_while(|l| !l.starts_with("all within"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(block.contains("sign = [1.0, -1.0]") && block.contains("offset = [0.1, -0.4]"), "{block}");
    let pinned = dir.join("pinned.toml");
    std::fs::write(&pinned, &block).unwrap();
    let pinned_s = pinned.to_str().unwrap();
    let (c, out, err) = bench(&["check", "--model", arm_s, "--scenario", pinned_s, "--states", "300"]);
    assert_eq!(c, Some(0), "the pinned numbers hold: {out}{err}");

    let drifted = dir.join("drifted.xml");
    let xml = std::fs::read_to_string(&arm).unwrap();
    let heavier = xml.replacen("mass=\"0.6\"", "mass=\"0.62\"", 1);
    assert_ne!(heavier, xml);
    std::fs::write(&drifted, heavier).unwrap();
    let junit = dir.join("check.xml");
    let (c, out, err) = bench(&[
        "check",
        "--model",
        drifted.to_str().unwrap(),
        "--scenario",
        pinned_s,
        "--states",
        "300",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(c, Some(1), "{out}{err}");
    let report = std::fs::read_to_string(&junit).unwrap();
    for needle in ["m2 [kg]", "base: m2 l1 lc2 [kg m^2]"] {
        assert!(out.contains(needle) && report.contains(needle), "{needle}: {out}\n{report}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run --set plant.model=ARM --set nominal.from_model=true` runs the benchmark on an arm drawn
/// in its own frames (uncoupled target, reversed joint, gears −1 and 50 in reverse order) with
/// no hand edits; on the built-in model the extracted set is Table I exactly, so the summary is
/// byte-identical to the plain run's.
#[test]
fn run_takes_the_nominal_model_from_the_arm_file() {
    let dir = std::env::temp_dir().join(format!("arekf-bench-from-model-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let arm = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/all_motors.xml");
    let model = format!("plant.model={}", arm.display());
    let out = dir.join("arm");
    let common = ["--set", "duration=0.5", "--seeds", "1", "--estimator", "ekf", "--estimator", "arekf"];
    // The file's 2 ms step does not divide the 5 ms period: the error says so (both ways out).
    let (c, _, err) =
        bench(&["run", "--set", &model, "--set", "nominal.from_model=true", "--set", "duration=0.01"]);
    assert_eq!(c, Some(2), "{err}");
    assert!(err.contains("ts") && err.contains("plant.timestep=") && err.lines().count() == 1, "{err}");
    let mut args =
        vec!["run", "--set", &model, "--set", "nominal.from_model=true", "--set", "plant.timestep=0.001"];
    args.extend(common);
    args.extend(["--out", out.to_str().unwrap()]);
    let (c, stdout, err) = bench(&args);
    assert_eq!(c, Some(0), "{stdout}{err}");
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"from_model\": true") && manifest.contains("all_motors.xml"), "{manifest}");
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(!summary.contains(",true,"), "a run diverged: {summary}");

    let (plain, from) = (dir.join("plain"), dir.join("from"));
    let mut a = vec!["run"];
    a.extend(common);
    a.extend(["--out", plain.to_str().unwrap()]);
    assert_eq!(bench(&a).0, Some(0));
    let mut b = vec!["run", "--set", "nominal.from_model=true"];
    b.extend(common);
    b.extend(["--out", from.to_str().unwrap()]);
    assert_eq!(bench(&b).0, Some(0));
    assert_eq!(
        std::fs::read(plain.join("summary.csv")).unwrap(),
        std::fs::read(from.join("summary.csv")).unwrap(),
        "Table I extracted is Table I"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every arm of the test set runs (`run` with `nominal.from_model`, exit 0, a summary with a
/// row per estimator) with only the opt-in it needs: `bypass` for the files that ship servos,
/// `as-modelled` for control-limited motors; the plant timestep is set to 1 ms so that it
/// divides the 5 ms period whatever the file's own.
#[test]
fn every_test_arm_runs_with_the_opt_in_it_needs() {
    let dir = std::env::temp_dir().join(format!("arekf-bench-arms-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for path in arm_files() {
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        let xml = std::fs::read_to_string(&path).unwrap();
        let opt_in = if xml.contains("<position") {
            Some("plant.actuators=bypass")
        } else if xml.contains("ctrlrange") {
            Some("plant.actuators=as-modelled")
        } else {
            None
        };
        let model = format!("plant.model={}", path.display());
        let out = dir.join(&stem);
        let mut args = vec![
            "run",
            "--set",
            &model,
            "--set",
            "nominal.from_model=true",
            "--set",
            "plant.timestep=0.001",
            "--set",
            "duration=0.2",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(o) = opt_in {
            args.extend(["--set", o]);
        }
        let (c, stdout, err) = bench(&args);
        assert_eq!(c, Some(0), "{stem}: {stdout}{err}");
        let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        assert_eq!(summary.lines().count(), 2, "{stem}: {summary}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Position servos are refused under every policy but `bypass` (they take positions, not
/// torques); under `bypass` the model's actuators are off, the torque enters through
/// `qfrc_applied`, and `check` at the extracted parameters passes every case.
#[test]
fn servos_are_refused_and_bypassed() {
    let arm = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/servos.xml");
    let arm_s = arm.to_str().unwrap();
    for policy in [None, Some("plant.actuators=as-modelled")] {
        let mut args = vec!["check", "--model", arm_s, "--states", "100"];
        if let Some(p) = policy {
            args.extend(["--set", p]);
        }
        let (c, out, err) = bench(&args);
        assert_eq!(c, Some(2), "{policy:?}: {out}{err}");
        assert!(
            err.contains("position servo") && err.contains("bypass") && err.lines().count() == 1,
            "{err}"
        );
    }
    let (c, out, err) =
        bench(&["check", "--model", arm_s, "--states", "300", "--set", "plant.actuators=bypass"]);
    assert_eq!(c, Some(0), "{out}{err}");
}

/// Dry friction is not in the analytic model: `check` fails the q̈ and trajectory cases and
/// lists it (exit 1); `--allow-unmodelled` compares them with it switched off in MuJoCo and
/// passes, still listing it, apart.
#[test]
fn allow_unmodelled_switches_off_what_the_analytic_model_lacks() {
    let arm = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/all.xml");
    let arm_s = arm.to_str().unwrap();
    let base = ["check", "--model", arm_s, "--states", "300", "--set", "plant.actuators=bypass"];
    let (c, out, err) = bench(&base);
    assert_eq!(c, Some(1), "{out}{err}");
    assert!(out.contains("not in the analytic model: joint `R1`: dry friction"), "{out}");
    let mut allowed = base.to_vec();
    allowed.push("--allow-unmodelled");
    let (c, out, err) = bench(&allowed);
    assert_eq!(c, Some(0), "{out}{err}");
    assert!(out.contains("switched off in MuJoCo") && out.contains("dry friction"), "{out}");
}

/// A rotation matrix from an MJCF quaternion (w, x, y, z).
fn rotation(q: [f64; 4]) -> nalgebra::Matrix3<f64> {
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

/// An MJCF `fullinertia` (ixx iyy izz ixy ixz iyz) as a matrix.
fn full_inertia(i: [f64; 6]) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2])
}

/// One body of a link, in the frame of the link's joint body: its centre of mass, its mass and
/// its inertia tensor about its centre of mass, all in that frame.
struct Part {
    com: nalgebra::Vector3<f64>,
    mass: f64,
    inertia: nalgebra::Matrix3<f64>,
}

/// The planar mass, centre of mass (x, y) and inertia about the z axis through the centre of
/// mass of the parts of one link, when z (of the joint body's frame) is the joint axis: the
/// parallel-axis theorem, written out here independently of the extraction (which works in
/// world coordinates from MuJoCo's principal inertias).
fn lumped(parts: &[Part]) -> (f64, f64, f64, f64) {
    let mass: f64 = parts.iter().map(|p| p.mass).sum();
    let x = parts.iter().map(|p| p.mass * p.com.x).sum::<f64>() / mass;
    let y = parts.iter().map(|p| p.mass * p.com.y).sum::<f64>() / mass;
    let izz = parts
        .iter()
        .map(|p| p.inertia[(2, 2)] + p.mass * ((p.com.x - x).powi(2) + (p.com.y - y).powi(2)))
        .sum();
    (mass, x, y, izz)
}

/// Every field of a parameter set, named, for a comparison that says which one differs.
fn named(p: &ArmParams) -> [(&'static str, f64); 20] {
    [
        ("m1", p.m1),
        ("m2", p.m2),
        ("I1", p.i1),
        ("I2", p.i2),
        ("l1", p.l1),
        ("l2", p.l2),
        ("lc1", p.lc1),
        ("lc2", p.lc2),
        ("lc1_perp", p.lc1_perp),
        ("lc2_perp", p.lc2_perp),
        ("g", p.g),
        ("gravity_angle", p.gravity_angle),
        ("offset1", p.offset[0]),
        ("offset2", p.offset[1]),
        ("sign1", p.sign[0]),
        ("sign2", p.sign[1]),
        ("damping1", p.damping[0]),
        ("damping2", p.damping[1]),
        ("armature1", p.armature[0]),
        ("armature2", p.armature[1]),
    ]
}

fn assert_params_close(file: &str, got: &ArmParams, want: &ArmParams, tol: f64) {
    for ((name, a), (_, b)) in named(got).into_iter().zip(named(want)) {
        assert!(
            (a - b).abs() <= tol,
            "{file}: {name} extracted {a}, expected {b} (|diff| {:e})",
            (a - b).abs()
        );
    }
}

/// The system-identified bench (tests/arms/sysid_bench.xml): its planar set by hand. Link 1's
/// frame turns about body z, so in that frame the planar quantities are the x–y components and
/// the zz entries: link 1 = the link body and the welded motor of joint 2 (its tensor turned by
/// its own 45° frame, its centre of mass moved into link 1's frame), link 2 its one body; l1 the
/// x–y distance to joint 2 (0.3 m; the 0.052 m along the axis does not count); gravity, turned
/// into link 1's frame, is (0, −9.81, 0): along −y, straight down the plane, −π/2.
#[test]
#[allow(clippy::float_cmp)] // frictionloss is read from the file as written, compared exactly
fn the_system_identified_bench_extracts_to_its_parallel_axis_sums() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/sysid_bench.xml");
    let (_, arm) = load(&path);
    let v = nalgebra::Vector3::new;
    let motor_frame = rotation([0.9238795325112867, 0.3826834323650898, 0.0, 0.0]);
    let motor_tensor = full_inertia([0.0004, 0.0003, 0.0002, 0.00001, 0.0, 0.00002]);
    let link1 = [
        Part {
            com: v(0.128, 0.004, 0.026),
            mass: 1.12,
            inertia: full_inertia([0.0021, 0.0112, 0.0105, 0.0003, -0.0002, 0.0001]),
        },
        Part {
            com: v(0.3, 0.002, 0.045) + motor_frame * v(0.005, 0.0, -0.01),
            mass: 0.35,
            inertia: motor_frame * motor_tensor * motor_frame.transpose(),
        },
    ];
    let link2 = [Part {
        com: v(0.095, -0.003, 0.018),
        mass: 0.54,
        inertia: full_inertia([0.0009, 0.0041, 0.0038, -0.0001, 0.00005, 0.00002]),
    }];
    let (m1, lc1, lc1_perp, i1) = lumped(&link1);
    let (m2, lc2, lc2_perp, i2) = lumped(&link2);
    let want = ArmParams {
        m1,
        m2,
        i1,
        i2,
        l1: 0.3,
        l2: 2.0 * lc2.hypot(lc2_perp),
        lc1,
        lc2,
        g: 9.81,
        damping: [0.05, 0.02],
        armature: [0.011, 0.006],
        lc1_perp,
        lc2_perp,
        gravity_angle: -std::f64::consts::FRAC_PI_2,
        offset: [0.0; 2],
        sign: [1.0; 2],
    };
    eprintln!("sysid_bench: {:?}", arm.params);
    assert_params_close("sysid_bench", &arm.params, &want, 1e-12);
    assert_eq!(arm.frictionloss, [0.03, 0.015]);
    assert_eq!(arm.joint_names, ["`R1`", "`R2`"]);
    assert_eq!(arm.actuators, [vec![1], vec![0]], "actuator 0 drives joint 2");
    assert_eq!(arm.link_bodies, [vec!["`link1`", "`motor2`"], vec!["`link2`"]]);
    assert!(arm.uncoupled.is_empty());
}

/// The RL-benchmark reacher (tests/arms/reacher.xml): its planar set by hand from the geoms
/// (density 1000): a capsule of radius r and length h weighs ρπr²(h + 4r/3) and has, about a
/// transverse axis through its centre, the cylinder's m_c (3r² + h²)/12 plus the two
/// hemispheres' m_s (2r²/5 + h²/4 + 3hr/8); the fingertip sphere (2/5) m r². Link 2 is the
/// capsule and the fingertip, lumped by the parallel-axis theorem; the root geom on the world
/// and the target carry nothing; gravity is along the axis, so g = 0 in the plane.
#[test]
fn the_rl_reacher_extracts_to_its_geoms_parallel_axis_sums() {
    use std::f64::consts::PI;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/reacher.xml");
    let (_, arm) = load(&path);
    let (rho, r, h) = (1000.0, 0.01, 0.1);
    let (m_cyl, m_sph) = (rho * PI * r * r * h, rho * 4.0 / 3.0 * PI * r * r * r);
    let transverse =
        m_cyl * (3.0 * r * r + h * h) / 12.0 + m_sph * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
    let capsule = |x: f64| Part {
        com: nalgebra::Vector3::new(x, 0.0, 0.0),
        mass: m_cyl + m_sph,
        inertia: nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.0, transverse, transverse)),
    };
    let tip = Part {
        com: nalgebra::Vector3::new(0.11, 0.0, 0.0),
        mass: m_sph,
        inertia: nalgebra::Matrix3::identity() * (0.4 * m_sph * r * r),
    };
    let (m1, lc1, lc1_perp, i1) = lumped(&[capsule(0.05)]);
    let (m2, lc2, lc2_perp, i2) = lumped(&[capsule(0.05), tip]);
    let want = ArmParams {
        m1,
        m2,
        i1,
        i2,
        l1: 0.1,
        l2: 2.0 * lc2,
        lc1,
        lc2,
        g: 0.0,
        damping: [1.0; 2],
        armature: [1.0; 2],
        lc1_perp,
        lc2_perp,
        gravity_angle: 0.0,
        offset: [0.0; 2],
        sign: [1.0; 2],
    };
    eprintln!("reacher: {:?}", arm.params);
    assert_params_close("reacher", &arm.params, &want, 1e-12);
    assert_eq!((arm.qpos_adr, arm.dof_adr), ([0, 1], [0, 1]));
    assert_eq!(arm.uncoupled, ["`target_x`", "`target_y`"]);
    assert_eq!(arm.link_bodies[1], ["`body1`", "`fingertip`"]);
}

/// Both real-arm cases through `check` and `run` as a new user meets them: the bench's servos
/// are refused naming `bypass`; under `bypass` its dry friction fails q̈ and the open loop
/// (exit 1) until `--allow-unmodelled` (exit 0); the reacher's ctrl-limited gear-200 motors
/// are refused naming `as-modelled` and the torque limit gear × ctrlrange; under it the control
/// and joint limits are listed as unmodelled (exit 1) until `--allow-unmodelled` (exit 0); its
/// 10 ms step does not divide the 5 ms period, and the error names both ways out. Then each
/// runs with `nominal.from_model` and only its opt-in.
#[test]
fn the_two_real_arm_cases_check_and_run() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms");
    let bench_xml = dir.join("sysid_bench.xml");
    let reacher_xml = dir.join("reacher.xml");
    let (b, r) = (bench_xml.to_str().unwrap(), reacher_xml.to_str().unwrap());
    let one_line = |err: &str| err.lines().count() == 1;

    let (c, out, err) = bench(&["check", "--model", b, "--states", "200"]);
    assert_eq!(c, Some(2), "{out}{err}");
    assert!(err.contains("position servo") && err.contains("bypass") && one_line(&err), "{err}");
    let bypass = ["check", "--model", b, "--states", "200", "--set", "plant.actuators=bypass"];
    let (c, out, err) = bench(&bypass);
    assert_eq!(c, Some(1), "{out}{err}");
    assert!(out.contains("dry friction") && out.contains("lc1_perp = "), "{out}");
    let (c, out, err) = bench(&[&bypass[..], &["--allow-unmodelled"]].concat());
    assert_eq!(c, Some(0), "{out}{err}");

    let (c, out, err) = bench(&["check", "--model", r, "--states", "200"]);
    assert_eq!(c, Some(2), "{out}{err}");
    for needle in ["ctrlrange", "gear 200", "[-200, 200] N m", "as-modelled"] {
        assert!(err.contains(needle) && one_line(&err), "{needle}: {err}");
    }
    let modelled = ["check", "--model", r, "--states", "200", "--set", "plant.actuators=as-modelled"];
    let (c, out, err) = bench(&modelled);
    assert_eq!(c, Some(1), "{out}{err}");
    assert!(out.contains("uncoupled from the arm") && out.contains("g = 0.0"), "{out}");
    let (c, out, err) = bench(&[&modelled[..], &["--allow-unmodelled"]].concat());
    assert_eq!(c, Some(0), "{out}{err}");

    let tmp = std::env::temp_dir().join(format!("arekf-bench-real-arms-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (m_b, m_r) = (format!("plant.model={b}"), format!("plant.model={r}"));
    let (c, _, err) = bench(&[
        "run",
        "--set",
        &m_r,
        "--set",
        "nominal.from_model=true",
        "--set",
        "plant.actuators=as-modelled",
        "--set",
        "duration=0.1",
    ]);
    assert_eq!(c, Some(2), "{err}");
    assert!(err.contains("--set ts=") && err.contains("--set plant.timestep=") && one_line(&err), "{err}");
    for (model, opt_in, extra, stem) in [
        (&m_b, "plant.actuators=bypass", "duration=0.5", "bench"),
        (&m_r, "plant.actuators=as-modelled", "ts=0.01", "reacher"),
    ] {
        let out = tmp.join(stem);
        let (c, stdout, err) = bench(&[
            "run",
            "--set",
            model,
            "--set",
            "nominal.from_model=true",
            "--set",
            opt_in,
            "--set",
            extra,
            "--set",
            "duration=0.5",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(c, Some(0), "{stem}: {stdout}{err}");
        let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        assert_eq!(summary.lines().count(), 2, "{stem}: {summary}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The bench's pinned CI check (tests/arms/sysid_bench.toml, the block `check` printed, pasted
/// with the opt-in its servos need): the file passes against it; with the elbow motor 20 g
/// heavier it fails (exit 1), and the JUnit report names link 1's mass and the base parameters
/// it moves (m1 (lc1² + lc1_perp²) + I1 + m2 l1² and (m1 lc1 + m2 l1) g), not link 2's.
#[test]
fn the_benchs_pinned_check_passes_and_catches_a_heavier_elbow_motor() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms");
    let (xml, pinned) = (dir.join("sysid_bench.xml"), dir.join("sysid_bench.toml"));
    let pinned = pinned.to_str().unwrap();
    let check = |model: &str, junit: Option<&str>| {
        let mut args =
            vec!["check", "--model", model, "--scenario", pinned, "--allow-unmodelled", "--states", "300"];
        if let Some(j) = junit {
            args.extend(["--junit", j]);
        }
        bench(&args)
    };
    let (c, out, err) = check(xml.to_str().unwrap(), None);
    assert_eq!(c, Some(0), "{out}{err}");
    let tmp = std::env::temp_dir().join(format!("arekf-bench-pinned-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let text = std::fs::read_to_string(&xml).unwrap();
    let heavier = text.replacen("mass=\"0.35\"", "mass=\"0.37\"", 1);
    assert_ne!(heavier, text);
    let drifted = tmp.join("sysid_bench.xml");
    std::fs::write(&drifted, heavier).unwrap();
    let junit = tmp.join("check.xml");
    let (c, out, err) = check(drifted.to_str().unwrap(), Some(junit.to_str().unwrap()));
    assert_eq!(c, Some(1), "{out}{err}");
    let report = std::fs::read_to_string(&junit).unwrap();
    for needle in ["m1 [kg]", "base: m1 (lc1^2 + lc1_perp^2) + I1 + m2 l1^2", "base: (m1 lc1 + m2 l1) g"] {
        assert!(report.contains(needle), "{needle}: {report}");
    }
    assert!(!report.contains("m2 [kg]"), "link 2 did not change: {report}");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Plant overrides on an arm in its own frames act in the plane: on the bench's link 2 (one
/// body, turned 90°), `m2`, `lc2` and `I2` become the extracted m2, lc2 and I2 (to 1e-12) and
/// change nothing else of the set (lc2_perp, link 1, the geometry); an I2 beyond the tensor's
/// triangle inequality is refused naming `plant.I2`; on link 1, which has the elbow motor
/// welded to it, they are refused naming the bodies.
#[test]
fn plant_overrides_on_an_arm_in_its_own_frames_act_in_the_plane() {
    use arekf_bench::{MujocoPlant, PlantOverrides};
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/sysid_bench.xml");
    let (model, before) = load(&path);
    let o = PlantOverrides { m2: Some(0.7), lc2: Some(0.12), i2: Some(0.0045), ..PlantOverrides::default() };
    let plant = MujocoPlant::new(model, &o, None, None, 1).expect("overrides on a one-body link");
    let after = ArmExtract::from_model(plant.model(), &JointChoice::Auto).unwrap();
    let want = ArmParams {
        m2: 0.7,
        lc2: 0.12,
        i2: 0.0045,
        l2: 2.0 * 0.12_f64.hypot(before.params.lc2_perp),
        ..before.params
    };
    assert_params_close("sysid_bench with overrides", &after.params, &want, 1e-12);
    let (model, _) = load(&path);
    let o = PlantOverrides { i2: Some(0.006), ..PlantOverrides::default() };
    let err = MujocoPlant::new(model, &o, None, None, 1).expect_err("I2 > Ixx + Iyy").to_string();
    assert!(err.contains("plant.I2") && err.contains("no valid inertia tensor"), "{err}");
    let (model, _) = load(&path);
    let o = PlantOverrides { m1: Some(2.0), ..PlantOverrides::default() };
    let err =
        MujocoPlant::new(model, &o, None, None, 1).expect_err("link 1 has two massive bodies").to_string();
    assert!(err.contains("plant.m1") && err.contains("`motor2`") && !err.contains('\n'), "{err}");
}

/// `plant.payload` is relative and means the same on any arm: on every arm of the test set a
/// 0.4 kg payload at link 2's centre of mass, and one 0.6 kg at (0.05, -0.03) m from it, make
/// MuJoCo's extracted link 2 what the analytic rule predicts (mass up by the payload; with the
/// offset the centre of mass moved to the mass-weighted mean and I2 up by the parallel-axis
/// term), to 1e-12, whether link 2 is one body or several welded ones; link 1 and the geometry
/// are untouched. Without an offset, on a one-body link 2 the mass is the only number that
/// changes (Table I: 1.0 + 0.5 = 1.5 kg exactly).
#[test]
fn a_payload_adds_the_same_mass_on_every_test_arm() {
    use arekf_bench::{MujocoPlant, PlantOverrides};
    for path in arm_files() {
        for (payload, offset) in [(0.4, None), (0.6, Some([0.05, -0.03]))] {
            let (model, before) = load(&path);
            let o = PlantOverrides {
                payload: Some(payload),
                payload_offset: offset,
                ..PlantOverrides::default()
            };
            let plant = MujocoPlant::new(model, &o, None, None, 1)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let after = ArmExtract::from_model(plant.model(), &JointChoice::Auto).unwrap();
            let want = o.apply_to(&before.params);
            let want = ArmParams { l2: after.params.l2, ..want };
            let name = format!("{} with {payload} kg at {offset:?}", path.display());
            assert_params_close(&name, &after.params, &want, 1e-12);
            assert!((want.m2 - before.params.m2 - payload).abs() < 1e-15, "{name}");
        }
    }
    let builtin = MujocoPlant::load_model(None).unwrap();
    let o = PlantOverrides { payload: Some(0.5), ..PlantOverrides::default() };
    let plant = MujocoPlant::new(builtin, &o, None, None, 1).unwrap();
    let table_i = MujocoPlant::load_model(None).unwrap();
    let m2 = PlantOverrides { m2: Some(1.5), ..PlantOverrides::default() };
    let same = MujocoPlant::new(table_i, &m2, None, None, 1).unwrap();
    assert_eq!(plant.model().body_mass(), same.model().body_mass());
    assert_eq!(plant.model().body_ipos(), same.model().body_ipos());
    assert_eq!(plant.model().body_inertia(), same.model().body_inertia());
    assert_eq!(plant.model().body_iquat(), same.model().body_iquat());
}

/// `plant.joints` chooses the arm: a file with two actuated two-hinge arms is refused without
/// it, naming both chains and the key; named, the right arm is read (its own parameters, at
/// qpos[2], qpos[3]), matches MuJoCo there within 1e-9, and `check --model` and `run` on it
/// pass; a bad name or the same joint twice is a one-line error naming it and listing the
/// file's joints.
#[test]
fn plant_joints_chooses_the_arm_by_name() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/choice/two_arms.xml");
    let model = MjModel::from_xml(&path).unwrap();
    let err = ArmExtract::from_model(&model, &JointChoice::Auto).expect_err("two chains");
    assert!(err.contains("2 serial chains") && err.contains("`r_shoulder` and `r_elbow`"), "{err}");
    assert!(err.contains("plant.joints"), "{err}");
    let named = |a: &str, b: &str| JointChoice::Named([a.to_string(), b.to_string()]);
    let arm = ArmExtract::from_model(&model, &named("r_shoulder", "r_elbow")).expect("named arm");
    assert_eq!((arm.qpos_adr, arm.uncoupled.len()), ([2, 3], 2), "{arm:?}");
    let p = arm.params;
    let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(near(p.m2, 1.3) && near(p.l1, 0.4) && near(p.lc2, 0.2) && near(p.i2, 0.1), "{p:?}");
    // Joint 2 named first: the chain decides the order.
    assert_eq!(ArmExtract::from_model(&model, &named("r_elbow", "r_shoulder")).unwrap().qpos_adr, [2, 3]);
    let mut data = MjData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    for _ in 0..100 {
        let x = state_near(&p, &mut rng);
        let (d, bias, coupling) = mujoco_at(&mut data, &arm, &x);
        let (q, dq) = (positions(&x), velocities(&x));
        assert!((d - p.mass_matrix(&q)).amax() < 1e-9 && coupling == 0.0);
        assert!((bias - p.bias_force(&q, &dq)).amax() < 1e-9);
    }
    for (choice, bad) in
        [(named("r_shoulder", "nope"), "`nope`"), (named("l_elbow", "l_elbow"), "`l_elbow` twice")]
    {
        let err = ArmExtract::from_model(&model, &choice).expect_err("bad name");
        assert!(err.contains(bad) && err.contains("`r_elbow`") && !err.contains('\n'), "{err}");
    }
    let err = ArmExtract::from_model(&model, &named("l_shoulder", "r_elbow")).expect_err("two arms");
    assert!(err.contains("not a serial chain"), "{err}");

    let joints = "plant.joints=[\"r_shoulder\", \"r_elbow\"]";
    let file = path.to_str().unwrap();
    let (c, stdout, err) = bench(&["check", "--model", file, "--set", joints, "--states", "100"]);
    assert_eq!(c, Some(0), "{stdout}{err}");
    assert!(stdout.contains("m2 = 1.3"), "{stdout}");
    let (c, stdout, err) = bench(&["check", "--model", file]);
    assert_eq!(c, Some(2), "{stdout}{err}");
    assert!(err.contains("plant.joints") && err.lines().count() == 1, "{err}");
    let dir = std::env::temp_dir().join(format!("arekf-bench-joints-{}", std::process::id()));
    let model_set = format!("plant.model={file}");
    let out = dir.to_str().unwrap();
    let (c, stdout, err) = bench(&[
        "run",
        "--set",
        &model_set,
        "--set",
        joints,
        "--set",
        "nominal.from_model=true",
        "--set",
        "duration=0.2",
        "--seeds",
        "1",
        "--estimator",
        "ekf",
        "--out",
        out,
    ]);
    assert_eq!(c, Some(0), "{stdout}{err}");
    let (c, _, err) = bench(&[
        "run",
        "--set",
        &model_set,
        "--set",
        "plant.joints=[\"r_shoulder\", \"elbow\"]",
        "--set",
        "nominal.from_model=true",
        "--seeds",
        "1",
        "--estimator",
        "ekf",
        "--out",
        out,
    ]);
    assert_eq!(c, Some(2), "{err}");
    assert!(err.contains("`elbow`") && err.contains("`l_shoulder`") && err.lines().count() == 1, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reference beyond the file's joint range is a warning on stderr, not a silent clip: the
/// reacher's elbow is limited to ±3 rad, and a 3.5 rad amplitude runs (exit 0) with one warning
/// line naming the joint, the reference's span and the range; the default ±1 rad gives none.
#[test]
fn a_reference_beyond_the_joint_range_is_a_warning() {
    let reacher = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/reacher.xml");
    let model = format!("plant.model={}", reacher.display());
    let tmp = std::env::temp_dir().join(format!("arekf-bench-range-warning-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let run = |extra: &[&str], out: &str| {
        let out = tmp.join(out);
        let mut args = vec![
            "run",
            "--set",
            &model,
            "--set",
            "nominal.from_model=true",
            "--set",
            "plant.actuators=as-modelled",
            "--set",
            "ts=0.01",
            "--set",
            "duration=0.1",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
        ];
        args.extend_from_slice(extra);
        let out = out.to_str().unwrap().to_string();
        let mut args: Vec<String> = args.into_iter().map(String::from).collect();
        args.extend(["--out".to_string(), out]);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        bench(&refs)
    };
    let (c, out, err) = run(&["--set", "reference.amplitude=[1.0,3.5]"], "wide");
    assert_eq!(c, Some(0), "{out}{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("joint range")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    for needle in ["warning: the reference for joint 2", "[-3.5, 3.5] rad", "[-3, 3] rad", "`joint1`"] {
        assert!(warnings[0].contains(needle), "{needle}: {err}");
    }
    let (c, out, err) = run(&[], "default");
    assert_eq!(c, Some(0), "{out}{err}");
    assert!(!err.contains("joint range"), "{err}");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A controller torque beyond what the file's actuators apply is a warning on stderr under
/// `as-modelled`, not a silent clip: the reacher's motors give gear 200 × ctrlrange ±1 =
/// ±200 N m at each joint, so an unset `controller.torque_limit` or 250 N m warns once per
/// joint, naming the range, and 150 N m does not.
#[test]
fn a_torque_beyond_the_actuators_limits_is_a_warning() {
    let reacher = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/arms/reacher.xml");
    let model = format!("plant.model={}", reacher.display());
    let tmp = std::env::temp_dir().join(format!("arekf-bench-torque-warning-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    for (limit, warned) in [(None, true), (Some("250"), true), (Some("150"), false)] {
        let out = tmp.join(limit.unwrap_or("unset"));
        let set_limit = limit.map(|l| format!("controller.torque_limit={l}"));
        let mut args = vec![
            "run",
            "--set",
            &model,
            "--set",
            "nominal.from_model=true",
            "--set",
            "plant.actuators=as-modelled",
            "--set",
            "ts=0.01",
            "--set",
            "duration=0.1",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(s) = &set_limit {
            args.extend(["--set", s]);
        }
        let (c, stdout, err) = bench(&args);
        assert_eq!(c, Some(0), "{limit:?}: {stdout}{err}");
        let lines: Vec<&str> = err.lines().filter(|l| l.contains("the model's actuators apply")).collect();
        if warned {
            assert_eq!(lines.len(), 2, "{limit:?}: {err}");
            assert!(lines.iter().all(|l| l.contains("[-200, 200] N m")), "{err}");
        } else {
            assert!(lines.is_empty(), "{limit:?}: {err}");
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
