//! Plug-in estimators over a pipe: `arekf-bench plugin NAME` gives byte-identical metrics to
//! the in-process estimator for every built-in; results do not depend on `--jobs`; crashes,
//! garbage, short replies and timeouts fail only their run (exit 1, files published); a
//! reported filter failure is a divergence; no child outlives the harness; the Python helper's
//! arm model matches the Rust model to round-off, and FilterPy's EKF through it lands within
//! 1% of the built-in `ekf`.

use crate::support::{BIN, bench, read, s};
use arekf_bench::estimator::{Discretization, ProcessModel};
use arekf_bench::{State, Vec2};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::{Gate, TempDir, estimator_names, gate};

/// The summary rows of `estimator`, without the estimator column.
fn rows_of(summary: &str, estimator: &str) -> Vec<String> {
    // The last two columns, ljung_box_q and ljung_box_p, need the innovation and its
    // covariance, which the protocol does not carry (a plug-in sends its NIS): empty for
    // plug-ins (docs/plugin-protocol.md), so left out of the comparison.
    let whiteness = summary.lines().next().map_or(0, |h| h.split(',').count() - 2);
    summary
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) == Some(estimator))
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != 2 && *i < whiteness)
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

/// The column `name` of summary row `row` (of the rows of `estimator`).
fn field(summary: &str, estimator: &str, name: &str) -> Vec<String> {
    let header: Vec<&str> = summary.lines().next().unwrap_or_default().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    summary
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) == Some(estimator))
        .map(|l| l.split(',').nth(i).unwrap_or_default().to_string())
        .collect()
}

fn misbehave() -> String {
    format!("{}/tests/plugins/misbehave.py", env!("CARGO_MANIFEST_DIR"))
}

/// The test venv's Python (made by scripts/test-deps); a missing venv fails the test loudly.
fn venv_python() -> String {
    let p = format!("{}/.venv-test/bin/python", env!("CARGO_MANIFEST_DIR"));
    assert!(Path::new(&p).exists(), "{p} is missing: run scripts/test-deps (scripts/test does) to create it");
    p
}

/// Every built-in but the `truth` oracle (which needs the true state, never sent to a plug-in).
fn builtins() -> Vec<&'static str> {
    estimator_names().into_iter().filter(|n| *n != "truth").collect()
}

#[test]
fn served_builtins_give_byte_identical_metrics_and_jobs_do_not_matter() {
    let tmp = TempDir::new("identity");
    // Dropouts and outliers exercise the no-reading frame and the robust branches.
    let mut args = vec![
        "run",
        "--scenario",
        "paper",
        "--seeds",
        "2",
        "--set",
        "duration=1",
        "--set",
        "sensor.dropout_probability=0.1",
        "--set",
        "sensor.outlier_probability=0.02",
        "--set",
        "sensor.outlier_size=0.5",
    ];
    let builtins = builtins();
    let specs: Vec<String> = builtins.iter().map(|b| format!("exec:{BIN} plugin {b}")).collect();
    for (b, spec) in builtins.iter().zip(&specs) {
        args.extend(["--estimator", b, "--estimator", spec.as_str()]);
    }
    let mut summaries = Vec::new();
    for jobs in ["1", "2"] {
        let out = tmp.path(&format!("j{jobs}"));
        let mut a = args.clone();
        a.extend(["--jobs", jobs, "--out", s(&out)]);
        let o = bench(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        summaries.push(read(out.join("summary.csv")));
    }
    assert_eq!(summaries[0], summaries[1], "summary.csv differs between --jobs 1 and 2");
    for b in builtins {
        let (inproc, served) = (rows_of(&summaries[0], b), rows_of(&summaries[0], &format!("plugin-{b}")));
        assert_eq!(inproc.len(), 2);
        assert_eq!(inproc, served, "{b} served over the protocol differs from in-process");
    }
    // Position-only readings (m = 2) too, over protocol version 1 (a frame without the period).
    let v1 = format!("exec:{BIN} plugin ekf --protocol 1");
    let out = tmp.path("pos");
    let o = bench(&[
        "run",
        "--scenario",
        "nominal",
        "--seeds",
        "1",
        "--set",
        "duration=1",
        "--set",
        "sensor.measure=position",
        "--estimator",
        "ekf",
        "--estimator",
        &v1,
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sum = read(out.join("summary.csv"));
    assert_eq!(rows_of(&sum, "ekf"), rows_of(&sum, "plugin-ekf"));
}

#[test]
fn broken_plugins_fail_their_runs_only_and_exit_1() {
    let tmp = TempDir::new("faults");
    let out = tmp.path("out");
    let py = |name: &str, mode: &str, at: usize| format!("exec:python3 {} {name} {mode} {at}", misbehave());
    let specs = [
        py("crashy", "crash", 40),
        py("noisy", "garbage", 30),
        py("shorty", "short", 20),
        py("sleepy", "hang", 10),
    ];
    let mut args =
        vec!["run", "--scenario", "nominal", "--seeds", "2", "--set", "duration=0.5", "--jobs", "2"];
    args.extend(["--plugin-timeout", "20,0.5", "--estimator", "ekf", "--out", s(&out)]);
    for sp in &specs {
        args.extend(["--estimator", sp.as_str()]);
    }
    let start = Instant::now();
    let o = bench(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr:\n{err}");
    assert!(start.elapsed() < Duration::from_secs(30), "took {:?}", start.elapsed());
    let sum = read(out.join("summary.csv"));
    assert!(out.join("aggregate.csv").exists() && out.join("manifest.json").exists());
    assert_eq!(field(&sum, "ekf", "diverged"), ["0", "0"]);
    for (name, step) in [("crashy", "40"), ("noisy", "30"), ("shorty", "20"), ("sleepy", "10")] {
        assert_eq!(field(&sum, name, "diverged"), ["1", "1"], "{name}:\n{sum}");
        assert_eq!(field(&sum, name, "diverged_step"), [step, step], "{name}");
        assert_eq!(field(&sum, name, "diverged_reason"), ["plugin", "plugin"], "{name}");
        assert_eq!(
            field(&sum, name, "steps"),
            vec![(step.parse::<usize>().unwrap() - 1).to_string(); 2],
            "{name}"
        );
        assert!(err.contains(&format!("plug-in `{name}`")), "no line naming {name}:\n{err}");
    }
    // The one line carries the tail of the plug-in's stderr, and its stderr was forwarded.
    assert!(err.contains("its stderr ended: crashy: something broke at step 40"), "{err}");
    assert!(err.contains("[crashy] crashy: something broke"), "{err}");
    assert!(err.contains("no answer to a step request within 0.5 s"), "{err}");
    assert!(err.contains("exited (exit status: 3)"), "{err}");
}

#[test]
fn a_reported_filter_failure_is_a_divergence() {
    let tmp = TempDir::new("fail");
    let out = tmp.path("out");
    let spec = format!("exec:python3 {} failing fail 25", misbehave());
    let o = bench(&[
        "run",
        "--scenario",
        "nominal",
        "--seeds",
        "1",
        "--set",
        "duration=0.5",
        "--estimator",
        &spec,
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sum = read(out.join("summary.csv"));
    assert_eq!(field(&sum, "failing", "diverged"), ["1"]);
    assert_eq!(field(&sum, "failing", "diverged_step"), ["25"]);
    assert_eq!(field(&sum, "failing", "diverged_reason"), ["covariance"]);
}

#[test]
fn plugin_names_and_commands_are_checked_before_any_run() {
    let tmp = TempDir::new("names");
    let out = tmp.path("out");
    let cases = [
        (format!("exec:python3 {} ekf crash 1", misbehave()), "built-in estimator's name"),
        (format!("exec:python3 {} Bad.Name crash 1", misbehave()), "not a plain name"),
        ("exec:/nonexistent/filter".to_string(), "cannot start `/nonexistent/filter`"),
        ("exec:'unbalanced".to_string(), "--estimator `exec:'unbalanced`"),
        ("exec:".to_string(), "no command after exec:"),
    ];
    for (spec, msg) in cases {
        let o = bench(&[
            "run",
            "--scenario",
            "nominal",
            "--seeds",
            "1",
            "--set",
            "duration=0.1",
            "--estimator",
            &spec,
            "--out",
            s(&out),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{spec}: {err}");
        assert!(err.contains(msg), "{spec}: {err}");
        assert_eq!(err.lines().filter(|l| l.starts_with("error:")).count(), 1, "{err}");
        assert!(!out.join("summary.csv").exists());
    }
    let o = bench(&["run", "--plugin-timeout", "0", "--estimator", "ekf"]);
    assert_eq!(o.status.code(), Some(2));
}

fn alive(pid: u32) -> bool {
    // A zombie left to init is not running; anything else under /proc is.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat.rsplit(')').next().unwrap_or_default().trim_start().starts_with('Z'),
        Err(_) => false,
    }
}

fn wait_for_pids(file: &Path, n: usize) -> Vec<u32> {
    let start = Instant::now();
    loop {
        let pids: Vec<u32> = std::fs::read_to_string(file)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| l.trim().parse().ok())
            .collect();
        if pids.len() >= n || start.elapsed() > Duration::from_secs(20) {
            return pids;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn children_do_not_outlive_the_harness_on_ctrl_c_or_kill() {
    use nix::sys::signal::{Signal, kill, killpg};
    use nix::unistd::Pid;
    use std::os::unix::process::CommandExt;
    for sig in [Signal::SIGINT, Signal::SIGKILL] {
        let tmp = TempDir::new("orphans");
        let pidfile = tmp.path("pids");
        // A plug-in that hangs in its first step: the harness is blocked in a read when the
        // signal comes.
        let spec = format!("exec:python3 {} sleepy hang 1 {}", misbehave(), s(&pidfile));
        let mut harness = Command::new(BIN)
            .args(["run", "--scenario", "nominal", "--seeds", "4", "--jobs", "2", "--estimator", &spec])
            .args(["--out", s(&tmp.path("out"))])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .expect("start harness");
        // The probe child, then one per worker.
        let pids = wait_for_pids(&pidfile, 3);
        assert!(pids.len() >= 3, "children did not start: {pids:?}");
        std::thread::sleep(Duration::from_millis(200));
        let pgid = Pid::from_raw(i32::try_from(harness.id()).unwrap());
        if sig == Signal::SIGINT {
            // What a terminal's Ctrl-C does: SIGINT to the foreground process group (the
            // harness's; the children have their own).
            killpg(pgid, sig).unwrap();
        } else {
            kill(pgid, sig).unwrap();
        }
        let status = harness.wait().unwrap();
        assert!(!status.success());
        let start = Instant::now();
        while pids.iter().any(|p| alive(*p)) && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let left: Vec<_> = pids.iter().filter(|p| alive(**p)).collect();
        assert!(left.is_empty(), "{sig:?}: children outlived the harness: {left:?}");
    }
}

/// f(x, u) and F of the Python arm model at `cases`, as printed by Python's repr (exact).
fn python_model(cfg: &str, cases: &[(State, Vec2)]) -> Vec<(State, Vec<f64>)> {
    let dir = format!("{}/python", env!("CARGO_MANIFEST_DIR"));
    let xs: Vec<String> = cases
        .iter()
        .map(|(x, u)| format!("[[{:?},{:?},{:?},{:?}],[{:?},{:?}]]", x[0], x[1], x[2], x[3], u[0], u[1]))
        .collect();
    let script = format!(
        "import sys, json; sys.path.insert(0, {dir:?}); from arekf_bench_arm import ArmModel\n\
         arm = ArmModel(json.loads({cfg:?}))\n\
         for x, u in [{}]:\n    xn, F = arm.propagate(x, u)\n    print(json.dumps([list(map(float, xn)), [float(v) for v in F.flatten()]]))\n",
        xs.join(",")
    );
    let out = Command::new(venv_python()).args(["-c", &script]).output().expect("python runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: (Vec<f64>, Vec<f64>) = serde_json::from_str(l).expect("json");
            (State::from_column_slice(&v.0), v.1)
        })
        .collect()
}

#[test]
#[ignore = "needs the test venv .venv-test (AREKF_TEST_PYTHON=1)"]
fn python_arm_model_matches_the_rust_model_to_round_off() {
    gate(Gate::Python);
    let cases: Vec<(State, Vec2)> = (0..20)
        .map(|i| {
            let t = f64::from(i);
            (
                State::new(
                    (0.7 * t).sin() * 2.0,
                    (1.3 * t).cos() * 2.5,
                    3.0 * (0.4 * t).sin(),
                    -2.0 * (0.9 * t).cos(),
                ),
                Vec2::new(5.0 * (0.3 * t).sin(), -3.0 + 0.2 * t),
            )
        })
        .collect();
    // Table I's form, and an arm in its own frames (the additive init keys).
    let frames = [
        ("", (0.0, 0.0, -std::f64::consts::FRAC_PI_2, [0.0, 0.0], [1.0, 1.0])),
        (
            r#", "lc1_perp": 0.02, "lc2_perp": -0.03, "gravity_angle": -1.2, "offset": [0.1, -0.4], "sign": [1.0, -1.0]"#,
            (0.02, -0.03, -1.2, [0.1, -0.4], [1.0, -1.0]),
        ),
    ];
    for (disc, name) in [
        (Discretization::Euler, "euler"),
        (Discretization::Rk4, "rk4"),
        (Discretization::SemiImplicit, "semi-implicit"),
    ] {
        for (keys, (lc1_perp, lc2_perp, gravity_angle, offset, sign)) in frames {
            let mut params = arekf_bench::ArmParams::table_i();
            params.m2 = 1.5;
            params.damping = [0.1, 0.05];
            params.armature = [0.01, 0.02];
            params = arekf_bench::ArmParams { lc1_perp, lc2_perp, gravity_angle, offset, sign, ..params };
            let model = ProcessModel { params, ts: 0.005, discretization: disc };
            let cfg = format!(
                r#"{{"ts": 0.005, "discretization": "{name}", "m": 4, "nominal": {{"m1": 1.0, "m2": 1.5, "I1": 0.25, "I2": 0.25, "l1": 0.5, "lc1": 0.25, "lc2": 0.25, "g": 9.81, "damping": [0.1, 0.05], "armature": [0.01, 0.02]{keys}}}}}"#
            );
            for ((x, u), (xn_py, f_py)) in cases.iter().zip(python_model(&cfg, &cases)) {
                let (xn, f) = model.propagate(x, u);
                for i in 0..4 {
                    assert!(
                        (xn[i] - xn_py[i]).abs() <= 1e-13 * (1.0 + xn[i].abs()),
                        "{name} x {x:?}: {xn} vs {xn_py}"
                    );
                    for j in 0..4 {
                        let (a, b) = (f[(i, j)], f_py[4 * i + j]);
                        assert!(
                            (a - b).abs() <= 1e-12 * (1.0 + a.abs()),
                            "{name} F[{i},{j}] at {x:?}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
#[ignore = "needs the test venv .venv-test (AREKF_TEST_PYTHON=1)"]
fn filterpy_ekf_through_the_helper_is_within_one_percent_of_builtin_ekf() {
    gate(Gate::Python);
    let tmp = TempDir::new("filterpy");
    let out = tmp.path("out");
    let spec =
        format!("exec:{} {}/examples/python/filterpy_ekf.py", venv_python(), env!("CARGO_MANIFEST_DIR"));
    let o = bench(&[
        "run",
        "--scenario",
        "nominal",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--estimator",
        "ekf",
        "--estimator",
        &spec,
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sum = read(out.join("summary.csv"));
    for m in ["est_rmse_q1", "est_rmse_q2", "est_rmse_dq1", "est_rmse_dq2"] {
        for (a, b) in field(&sum, "ekf", m).iter().zip(field(&sum, "filterpy-ekf", m)) {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            assert!((a - b).abs() <= 0.01 * a, "{m}: ekf {a} vs filterpy-ekf {b}");
        }
    }
}

fn armhold() -> String {
    format!("{}/tests/plugins/armhold.py", env!("CARGO_MANIFEST_DIR"))
}

/// The summary rows and the joints.csv rows of `estimator` (without the estimator column and
/// the whiteness columns, as [`rows_of`]).
fn joint_rows_of(out: &Path, estimator: &str) -> (Vec<String>, Vec<String>) {
    let joints = read(out.join("joints.csv"));
    let per_joint = joints
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) == Some(estimator))
        .map(|l| {
            l.split(',').enumerate().filter(|(i, _)| *i != 2).map(|(_, f)| f).collect::<Vec<_>>().join(",")
        })
        .collect();
    (rows_of(&read(out.join("summary.csv")), estimator), per_joint)
}

#[test]
fn served_builtins_on_an_arm_of_n_joints_are_byte_identical() {
    let tmp = TempDir::new("arm-identity");
    let specs: Vec<String> = ["ekf", "ukf", "raw"].iter().map(|b| format!("exec:{BIN} plugin {b}")).collect();
    for (measure, jobs) in [("full", "1"), ("position", "2")] {
        let out = tmp.path(measure);
        let m = format!("sensor.measure={measure}");
        let mut args = vec!["run", "--scenario", "panda-payload", "--seeds", "2", "--jobs", jobs];
        args.extend(["--set", "duration=0.4", "--set", "sensor.dropout_probability=0.1", "--set", &m]);
        for (b, spec) in ["ekf", "ukf", "raw"].iter().zip(&specs) {
            args.extend(["--estimator", b, "--estimator", spec.as_str()]);
        }
        args.extend(["--out", s(&out)]);
        let o = bench(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for b in ["ekf", "ukf", "raw"] {
            let (inproc, served) = (joint_rows_of(&out, b), joint_rows_of(&out, &format!("plugin-{b}")));
            assert_eq!(inproc.0.len(), 2, "{measure} {b}");
            assert_eq!(inproc.1.len(), 14, "{measure} {b}: 7 joints x 2 seeds");
            assert_eq!(inproc, served, "{measure}: {b} served over the protocol differs from in-process");
        }
    }
}

#[test]
fn plugins_on_an_arm_of_n_joints_get_its_model_and_fail_by_name() {
    let tmp = TempDir::new("arm-faults");
    let out = tmp.path("out");
    let cfg = tmp.path("init.jsonl");
    let crashy = format!("exec:python3 {} crashy 40", armhold());
    let holder = format!("exec:python3 {} holder 0 {}", armhold(), s(&cfg));
    let v1 = format!("exec:{BIN} plugin ekf --protocol 1");
    let o = bench(&[
        "run",
        "--scenario",
        "panda-payload",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--set",
        "duration=0.3",
        "--set",
        "sensor.measure=position",
        "--estimator",
        "ekf",
        "--estimator",
        &crashy,
        "--estimator",
        &holder,
        "--estimator",
        &v1,
        "--out",
        s(&out),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr:\n{err}");
    let sum = read(out.join("summary.csv"));
    assert_eq!(field(&sum, "ekf", "diverged"), ["0", "0"]);
    assert_eq!(field(&sum, "holder", "diverged"), ["0", "0"]);
    assert_eq!(field(&sum, "crashy", "diverged_reason"), ["plugin", "plugin"]);
    assert_eq!(field(&sum, "crashy", "diverged_step"), ["40", "40"]);
    assert_eq!(field(&sum, "crashy", "steps"), ["39", "39"]);
    assert!(
        err.contains("plug-in `crashy`") && err.contains("crashy: broke at step 40 with 7 torques"),
        "{err}"
    );
    assert_eq!(field(&sum, "plugin-ekf", "diverged_reason"), ["plugin", "plugin"]);
    assert!(err.contains("speaks protocol version 1 only") && err.contains("this arm has 7 joints"), "{err}");
    // An estimate-only plug-in is scored like the built-ins: err_q, err_dq and joints.csv.
    let err_q = field(&sum, "holder", "err_q");
    assert!(err_q.iter().all(|v| v.parse::<f64>().is_ok_and(|v| v > 0.0 && v < 0.01)), "{err_q:?}");
    assert_eq!(joint_rows_of(&out, "holder").1.len(), 14);
    // What the init told it: the arm (7 joints, named from the MJCF) and its nominal model.
    let init: serde_json::Value =
        serde_json::from_str(read(&cfg).lines().next().expect("an init line")).expect("json");
    assert_eq!(init["protocol"], 2);
    assert_eq!(init["joints"], 7);
    let names: Vec<String> = (1..=7).map(|i| format!("joint{i}")).collect();
    assert_eq!(init["joint_names"], serde_json::json!(names));
    assert_eq!(init["model"]["mjcf"].as_str(), Some(arekf_bench::plant::PANDA_MODEL));
    assert_eq!(init["model"]["source"], "panda");
    assert_eq!(init["model"]["payload"], 0.0);
    assert!(init["model"]["end_effector"].is_string() && init["model"]["integrator"].is_string());
    assert_eq!(init["m"], 7);
    for key in ["x0", "q", "r"] {
        assert_eq!(init[key].as_array().map(Vec::len), Some(14), "{key}");
    }
    let p0 = init["p0"].as_array().expect("p0 rows");
    assert!(p0.len() == 14 && p0.iter().all(|r| r.as_array().map(Vec::len) == Some(14)));
    assert!(init.get("nominal").is_none(), "the two-link parameters are not an n-joint arm's");
}

#[test]
fn two_link_init_names_its_joints_and_carries_no_mjcf() {
    let tmp = TempDir::new("two-link-init");
    let cfg = tmp.path("init.jsonl");
    let holder = format!("exec:python3 {} holder 0 {}", armhold(), s(&cfg));
    let o = bench(&[
        "run",
        "--scenario",
        "nominal",
        "--seeds",
        "1",
        "--set",
        "duration=0.05",
        "--estimator",
        &holder,
        "--out",
        s(&tmp.path("out")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let init: serde_json::Value =
        serde_json::from_str(read(&cfg).lines().next().expect("an init line")).expect("json");
    assert_eq!(init["joints"], 2);
    assert_eq!(init["joint_names"], serde_json::json!(["q1", "q2"]));
    assert!(init["model"].is_null());
    assert!(init["nominal"]["m2"].is_number());
}

/// A Python model built from the init message of `cfg` (a JSON file), stepped at `cases`
/// (x, u): x⁺ and F row-major, as printed by Python's repr (exact).
fn python_mujoco_model(cfg: &Path, cases: &[(Vec<f64>, Vec<f64>)]) -> Vec<(Vec<f64>, Vec<f64>)> {
    let dir = format!("{}/python", env!("CARGO_MANIFEST_DIR"));
    let script = format!(
        "import sys, json; sys.path.insert(0, {dir:?}); from arekf_bench.mujoco_model import MujocoModel\n\
         model = MujocoModel(json.load(open({cfg:?})))\n\
         for x, u in json.loads(sys.stdin.read()):\n    xn, F = model.propagate(x, u)\n    print(json.dumps([list(map(float, xn)), [float(v) for v in F.flatten()]]))\n",
        cfg = s(cfg)
    );
    let mut child = Command::new(venv_python())
        .args(["-c", &script])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python runs");
    let input = serde_json::to_string(cases).expect("json");
    std::io::Write::write_all(&mut child.stdin.take().expect("stdin"), input.as_bytes()).expect("write");
    let out = child.wait_with_output().expect("python ends");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).expect("json")).collect()
}

#[test]
#[ignore = "needs the test venv .venv-test (AREKF_TEST_PYTHON=1)"]
fn python_mujoco_model_steps_the_panda_as_the_rust_nominal_model() {
    gate(Gate::Python);
    use crate::support::{PANDA_HOME as home, panda_model};
    use arekf_bench::plant::{Integrator, MujocoProcess, PANDA_MODEL};
    let tmp = TempDir::new("mujoco-model");
    let panda = panda_model();
    let cases: Vec<(Vec<f64>, Vec<f64>)> = (0..12)
        .map(|i| {
            let t = f64::from(i);
            let x = (0..14)
                .map(|j| {
                    let w = (0.7 * t + 1.3 * j as f64).sin();
                    if j < 7 { home[j] + 0.3 * w } else { 1.5 * w }
                })
                .collect();
            let u = (0..7).map(|j| 10.0 * (0.4 * t - 0.9 * j as f64).cos()).collect();
            (x, u)
        })
        .collect();
    for (integrator, name, payload) in
        [(Integrator::Euler, "euler", 0.0), (Integrator::Implicitfast, "implicitfast", 1.5)]
    {
        let mut model = panda.clone();
        let arm = arekf_bench::plant::JointArm::of(&model).expect("an arm");
        arekf_bench::plant::add_end_effector_payload(&mut model, &arm, payload);
        let mut rust = MujocoProcess::for_arm(model, 0.004, integrator).expect("the nominal model");
        let cfg = tmp.path(&format!("{name}.json"));
        let init = serde_json::json!({
            "ts": 0.004, "joints": 7, "m": 14,
            "model": {"mjcf": PANDA_MODEL, "source": "panda", "integrator": name,
                      "end_effector": arm.end_effector_name, "payload": payload},
        });
        std::fs::write(&cfg, init.to_string()).expect("write the init");
        let (mut worst_x, mut worst_f, mut differ) = (0.0_f64, 0.0_f64, 0);
        for ((x, u), (xn_py, f_py)) in cases.iter().zip(python_mujoco_model(&cfg, &cases)) {
            let (mut xn, mut f) = (vec![0.0; 14], vec![0.0; 196]);
            rust.propagate_into(x, u, &mut xn, &mut f).expect("sizes");
            for i in 0..14 {
                worst_x = worst_x.max((xn[i] - xn_py[i]).abs() / (1.0 + xn[i].abs()));
                differ += usize::from(xn[i].to_bits() != xn_py[i].to_bits());
                for j in 0..14 {
                    // Rust's F is column-major, Python's row-major.
                    let (a, b) = (f[i + 14 * j], f_py[14 * i + j]);
                    worst_f = worst_f.max((a - b).abs() / (1.0 + a.abs()));
                    differ += usize::from(a.to_bits() != b.to_bits());
                }
            }
        }
        eprintln!("{name}: max relative |x+ py - rust| = {worst_x:e}, |F py - rust| = {worst_f:e}");
        // One MuJoCo version (3.17.0 on both sides), one model text, the same calls in the same
        // order: the same bits.
        assert_eq!(differ, 0, "{name}: {differ} entries differ (x+ by {worst_x:e}, F by {worst_f:e})");
    }
}

#[test]
#[ignore = "needs the test venv .venv-test (AREKF_TEST_PYTHON=1)"]
fn filterpy_ekf_on_the_panda_matches_the_builtin_ekf() {
    gate(Gate::Python);
    let tmp = TempDir::new("filterpy-panda");
    let out = tmp.path("out");
    let diffs = tmp.path("diffs.txt");
    // The pair plug-in returns FilterPy's estimate and feeds the same init and frames to the
    // served built-in `ekf`, recording the largest difference of the two estimates.
    let pair = format!(
        "exec:{} {}/tests/plugins/pair.py {} {BIN} plugin ekf",
        venv_python(),
        env!("CARGO_MANIFEST_DIR"),
        s(&diffs)
    );
    let o = bench(&[
        "run",
        "--scenario",
        "panda-nominal",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--set",
        "duration=2",
        "--estimator",
        "ekf",
        "--estimator",
        &pair,
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs: Vec<(f64, usize)> = read(&diffs)
        .lines()
        .map(|l| {
            let w: Vec<&str> = l.split(' ').collect();
            (w[1].parse().expect("a difference"), w[2].parse().expect("steps"))
        })
        .collect();
    assert_eq!(runs.len(), 2, "{runs:?}");
    for (diff, steps) in &runs {
        eprintln!("max |x_py - x_rust| over {steps} steps: {diff:e}");
        assert_eq!(*steps, 500);
        assert!(*diff < 1e-9, "max |x_py - x_rust| = {diff:e}");
    }
    let sum = read(out.join("summary.csv"));
    for m in ["err_q", "err_dq"] {
        for (a, b) in field(&sum, "ekf", m).iter().zip(field(&sum, "pair-ekf", m)) {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            eprintln!("{m}: ekf {a:e}, FilterPy {b:e}");
            assert!((a - b).abs() <= 1e-6 * a, "{m}: ekf {a} vs FilterPy {b}");
        }
    }
}
