//! The closed loop of an arm with n joints (docs/arms.md) on the shipped Franka Panda: the
//! MuJoCo-built controller fed the true state tracks its reference, a payload the controller
//! does not know shows as a tracking error, and the loop is deterministic.

use arekf_bench::estimator::{Diagnostics, Estimator, FilterError, Measurement, TruthOracle};
use arekf_bench::scenario::ScenarioSource;
use arekf_bench::testing::control::MujocoSliding;
use arekf_bench::testing::joints::{JointSetup, joint_model, run_joint_episode};
use arekf_bench::testing::plant::MujocoDynamics;
use arekf_bench::{Registry, RunMetrics};
use nalgebra::DMatrixView;

/// A test oracle of 2n states: the estimate is the true state it is handed.
#[derive(Debug)]
struct Oracle {
    x: Vec<f64>,
    diag: Diagnostics,
}

impl TruthOracle for Oracle {
    fn observe_truth(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }
}

impl Estimator for Oracle {
    fn reset(&mut self, x0: &[f64], _p0: DMatrixView<'_, f64>) {
        self.x = x0.to_vec();
    }
    fn predict(&mut self, _u: &[f64], _dt: f64) -> Result<(), FilterError> {
        Ok(())
    }
    fn update(&mut self, _z: &Measurement) -> Result<(), FilterError> {
        Ok(())
    }
    fn estimate(&self) -> &[f64] {
        &self.x
    }
    fn covariance(&self) -> Option<DMatrixView<'_, f64>> {
        None
    }
    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }
    fn oracle(&mut self) -> Option<&mut dyn TruthOracle> {
        Some(self)
    }
}

/// A preset (with `--set` assignments) resolved for its arm with n joints.
pub(crate) fn setup(preset: &str, sets: &[&str]) -> (arekf_bench::Scenario, JointSetup, arekf_bench::Timing) {
    let mut src = ScenarioSource::load(preset).unwrap();
    for s in sets {
        src.set(s).unwrap();
    }
    let sc = src.resolve(&Registry::new()).unwrap();
    let model = joint_model(&sc).unwrap().expect("a built-in arm with n joints");
    let setup = JointSetup::resolve(&sc, &model).unwrap();
    let tm = sc.timing(setup.timestep).unwrap();
    (sc, setup, tm)
}

/// One closed-loop episode of the registry's estimator `name` on an arm set up by [`setup`]:
/// its err_q and its last m̂2 (the end-effector body's mass), the run required not to diverge.
pub(crate) fn episode(
    (sc, setup, tm): &(arekf_bench::Scenario, JointSetup, arekf_bench::Timing),
    name: &str,
    seed: u64,
) -> (f64, Option<f64>) {
    let (mut plant, mut ctrl) = setup.plant_and_controller(tm.substeps).unwrap();
    let mut est = arekf_bench::testing::joints::joint_estimator(name, sc, setup).unwrap();
    let (m, j, _) = run_joint_episode(sc, setup, tm, &mut plant, &mut ctrl, est.as_mut(), seed);
    assert!(!m.diverged, "{name} seed {seed}");
    (j.err_q(), est.extras().m2_hat)
}

/// One episode of a preset with the controller fed the true state (the oracle).
pub(crate) fn run(
    preset: &str,
    sets: &[&str],
    seed: u64,
) -> (RunMetrics, arekf_bench::testing::joints::JointMetrics) {
    let (sc, setup, tm) = setup(preset, sets);
    let mut plant =
        arekf_bench::plant::JointPlant::new(setup.plant_model().unwrap(), setup.arm.clone(), tm.substeps)
            .unwrap();
    let dynamics = MujocoDynamics::new(&setup.nominal_model().unwrap()).unwrap();
    let mut ctrl = MujocoSliding::new(dynamics, setup.gains.clone()).unwrap();
    let mut est = Oracle { x: Vec::new(), diag: Diagnostics::default() };
    let (m, j, _) = run_joint_episode(&sc, &setup, &tm, &mut plant, &mut ctrl, &mut est, seed);
    (m, j)
}

/// The Panda's setup: 7 joints named from the file, the `home` keyframe, the motors' limits.
#[test]
#[allow(clippy::float_cmp)] // values read from the file and the preset, exactly
fn the_panda_setup_reads_the_arm_from_its_file() {
    let (_, s, tm) = setup("panda-payload", &[]);
    assert_eq!(s.joints(), 7);
    assert_eq!(s.arm.names[0], "joint1");
    assert_eq!(s.arm.end_effector_name, "right_hand");
    assert_eq!(s.arm.torque_limit, vec![80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0]);
    assert!((s.arm.home[3] + 2.617993877991494).abs() < 1e-15);
    assert_eq!((tm.substeps, tm.steps), (2, 2500));
    assert_eq!(s.payload, 2.0);
}

/// Fed the true state, the controller built from MuJoCo alone tracks the reference on the
/// nominal Panda; the unknown 2 kg payload leaves a larger tracking error; nothing diverges.
#[test]
fn the_truth_fed_controller_tracks_and_the_payload_shows() {
    let (nominal, jn) = run("panda-nominal", &["duration=4"], 1);
    let (payload, jp) = run("panda-payload", &["duration=4"], 1);
    assert!(!nominal.diverged && !payload.diverged);
    let worst =
        |j: &arekf_bench::testing::joints::JointMetrics| j.track_rmse_q.iter().cloned().fold(0.0, f64::max);
    println!("track rmse nominal {:?}\npayload {:?}", jn.track_rmse_q, jp.track_rmse_q);
    assert!(worst(&jn) < 0.01, "{:?}", jn.track_rmse_q);
    assert!(worst(&jp) > worst(&jn), "{:?} vs {:?}", jp.track_rmse_q, jn.track_rmse_q);
    assert!(jn.est_rmse_q.iter().all(|e| *e == 0.0), "the oracle's estimate is the truth");
}

/// The same scenario and seed give the same numbers; another seed other ones.
#[test]
fn the_loop_is_deterministic() {
    let a = run("panda-payload", &["duration=3"], 7);
    let b = run("panda-payload", &["duration=3"], 7);
    let c = run("panda-payload", &["duration=3"], 8);
    // Debug text, so the NaN of the two-link columns compares equal to itself.
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_ne!(a.1.track_rmse_q, c.1.track_rmse_q);
}

/// Bad input on an arm with n joints: one line, exit 2, naming the problem, before any run.
#[test]
fn bad_joint_input_is_refused_when_planned() {
    use crate::support::expect_bad_input;
    let run = ["run", "--scenario", "panda-payload", "--seeds", "1"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> { [&run[..], extra].concat() };
    expect_bad_input(&with(&["--estimator", "kalmanx"]), &["unknown estimator `kalmanx`"]);
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "joints.amplitude=[0.1, 0.2]"]),
        &["joints.amplitude", "2 entries", "7 joints"],
    );
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "joints.amplitude=1.0"]),
        &["joints.amplitude", "joint4", "range"],
    );
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "joints.process_true=[1e-8, 1e-8]"]),
        &["joints.process_true", "14 state entries"],
    );
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "disturbance.kind=\"constant\""]),
        &["disturbance.kind", "two-link", "joints.disturbance"],
    );
    expect_bad_input(&with(&["--estimator", "ekf", "--set", "plant.m2=2"]), &["plant.m2", "plant.payload"]);
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "noise.process_true=[1, 1, 1, 1]"]),
        &["noise.process_true", "list of 4"],
    );
    expect_bad_input(&with(&["--estimator", "ekf", "--set", "joints.kd=-1"]), &["joints.kd", "-1"]);
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "nominal.model=\"two_link\""]),
        &["nominal.model", "joint1", "by name and in order"],
    );
    expect_bad_input(
        &with(&["--estimator", "ekf", "--set", "nominal.payload=-1"]),
        &["nominal.payload", "-1 kg"],
    );
    expect_bad_input(
        &["run", "--scenario", "nominal", "--estimator", "ekf", "--set", "nominal.payload=1"],
        &["nominal.payload", "n joints only"],
    );
    expect_bad_input(
        &[
            "sweep",
            "--scenario",
            "panda-payload",
            "--estimator",
            "ekf",
            "--grid",
            "plant.payload=1,2",
            "--out",
            "/nonexistent/x",
        ],
        &["panda-payload", "7 joints", "`run` and `suite` only"],
    );
}

/// The χ² consistency of a matched filter, on 7 joints: on `panda-nominal` (nominal model =
/// the plant's file, Q and R the true ones) the EKF on MuJoCo's one-step nominal model has
/// ANEES (per state entry) and ANIS (per reading entry) near 1 in both sensor modes, and
/// beats the raw reading; the UKF agrees with it (the arm is near linear over one period).
#[test]
fn the_matched_panda_ekf_is_chi_square_consistent_and_beats_raw() {
    use arekf_bench::testing::joints::joint_estimator;
    for measure in ["full", "position"] {
        let set = format!("sensor.measure=\"{measure}\"");
        let sets = ["duration=4", set.as_str()];
        let (sc, setup, tm) = setup("panda-nominal", &sets);
        let run_with = |name: &str, seed: u64| {
            let mut plant = arekf_bench::plant::JointPlant::new(
                setup.plant_model().unwrap(),
                setup.arm.clone(),
                tm.substeps,
            )
            .unwrap();
            let dynamics = MujocoDynamics::new(&setup.nominal_model().unwrap()).unwrap();
            let mut ctrl = MujocoSliding::new(dynamics, setup.gains.clone()).unwrap();
            let mut est = joint_estimator(name, &sc, &setup).unwrap();
            let (m, j, _) = run_joint_episode(&sc, &setup, &tm, &mut plant, &mut ctrl, est.as_mut(), seed);
            assert!(!m.diverged, "{name} {measure}: {m:?}");
            (m, j)
        };
        let (mut anees, mut anis) = (0.0, 0.0);
        for seed in 0..3 {
            let (ekf, je) = run_with("ekf", seed);
            let (_, jr) = run_with("raw", seed);
            let (ukf, ju) = run_with("ukf", seed);
            anees += ekf.anees / 3.0;
            anis += ekf.anis / 3.0;
            assert!(je.err_q() < 0.5 * jr.err_q(), "{measure}: ekf {} vs raw {}", je.err_q(), jr.err_q());
            assert!(
                (ju.err_q() - je.err_q()).abs() < 0.01 * je.err_q(),
                "{measure}: ukf {} vs ekf {}",
                ju.err_q(),
                je.err_q()
            );
            assert!(
                (ukf.anees - ekf.anees).abs() < 0.05 * ekf.anees,
                "{measure}: {} vs {}",
                ukf.anees,
                ekf.anees
            );
        }
        println!("{measure}: ANEES {anees:.4}, ANIS {anis:.4}");
        assert!((0.85..1.2).contains(&anees), "{measure}: ANEES {anees}");
        assert!((0.93..1.07).contains(&anis), "{measure}: ANIS {anis}");
    }
}

/// An arm's summary.csv carries what the filters learn and how the AREKF switched, as the
/// two-link one does (docs/outputs.md): `dmekf`'s `m2_hat_final` is the end-effector body's
/// mass (the Panda's 0.5 kg plus what it learned of the 2 kg payload), `imm`'s its
/// mode-weighted mass, the AREKF's `robust_fraction` a share in [0, 1] that is above 0 when a
/// payload it does not know makes its test fire; the others leave both empty.
#[test]
fn an_arms_summary_records_the_learned_mass_and_the_robust_share() {
    let tmp = crate::support::TempDir::new("arm-learned");
    let out = tmp.0.join("out");
    let mut args = vec!["run", "--scenario", "panda-payload", "--seeds", "1", "--set", "duration=3"];
    for e in ["ekf", "arekf", "dmekf", "imm"] {
        args.extend(["--estimator", e]);
    }
    args.extend(["--out", out.to_str().unwrap()]);
    let o = crate::support::bench(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (est, robust, m2) = (col("estimator"), col("robust_fraction"), col("m2_hat_final"));
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let value = |i: usize| f[i].parse::<f64>().ok();
        match f[est] {
            "ekf" => assert_eq!((value(robust), value(m2)), (None, None), "{line}"),
            "arekf" => {
                let r = value(robust).unwrap();
                assert!(r > 0.0 && r <= 1.0, "{line}");
                assert_eq!(value(m2), None, "{line}");
            }
            "dmekf" => assert!((1.5..3.0).contains(&value(m2).unwrap()), "{line}"),
            "imm" => assert!((0.5..1.5 + 1e-9).contains(&value(m2).unwrap()), "{line}"),
            e => panic!("{e}"),
        }
    }
}
