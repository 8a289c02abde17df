//! Command-line tests (docs/outputs.md, docs/scenarios.md): the built `arekf-bench` binary run as a user would, its
//! output files, reproducibility across `--jobs` and shards, and bad input.
//!
//! Every test works in its own folder under the system temp dir, removed when the test ends
//! (also when it fails). Runs are kept short (0.5–1 s of simulated time).

use crate::support::{bench, expect_bad_input, ok, read, s};
use std::path::Path;
use std::process::Command;

/// The docs/metrics.md metric names, in `summary.csv` order.
const METRICS: [&str; 14] = [
    "est_rmse_q1",
    "est_rmse_q2",
    "est_rmse_dq1",
    "est_rmse_dq2",
    "track_rmse_q1",
    "track_rmse_q2",
    "anees",
    "anis",
    "robust_fraction",
    "u_rms",
    "max_abs_u",
    "diverged",
    "diverged_step",
    "steps",
];

use crate::support::TempDir;

/// Every file (hidden ones included) below `dir`, relative paths, sorted.
fn files_below(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap_or(&p).display().to_string());
            }
        }
    }
    out.sort();
    out
}

/// The run table of all seven built-in estimators fits a 100-column terminal: rows are
/// estimators, and the metric columns wrap into blocks.
#[test]
fn run_table_of_seven_estimators_fits_100_columns() {
    let tmp = TempDir::new("seven");
    let out = tmp.path("out");
    let mut args = vec!["run", "--set", "duration=0.2", "--seeds", "2", "--out", s(&out)];
    for e in ["ekf", "arekf", "ukf", "huber", "sagehusa", "raw", "truth"] {
        args.extend(["--estimator", e]);
    }
    let stdout = ok(&args);
    let widest = stdout.lines().map(|l| l.chars().count()).max().unwrap_or(0);
    assert!(widest <= 100, "{widest} columns:\n{stdout}");
    for e in ["ekf", "arekf", "ukf", "huber", "sagehusa", "raw", "truth"] {
        assert!(stdout.lines().any(|l| l.starts_with(e)), "no row for {e}:\n{stdout}");
    }
    for m in ["est_rmse_q1 [rad]", "u_rms [N·m]", "anees", "diverged [95% CI]", "only ekf diverged"] {
        assert!(stdout.contains(m), "no column {m}:\n{stdout}");
    }
}

/// `run --set duration=1 --seeds 2 --out DIR` prints the comparison table and writes
/// summary.csv (header = scenario, cell, estimator, seed + the docs/metrics.md metric names),
/// aggregate.csv, paired.csv, timing.csv and a manifest.json naming MuJoCo 3.17.0 and the seeds.
#[test]
fn run_prints_table_and_writes_summary_aggregate_paired_timing_and_manifest() {
    let tmp = TempDir::new("run");
    let out = tmp.path("out");
    let stdout = ok(&["run", "--set", "duration=1", "--seeds", "2", "--out", s(&out)]);
    assert!(stdout.contains("est_rmse_q1 [rad]"), "{stdout}");
    assert!(stdout.contains("vs ekf") && stdout.contains("diverged [95% CI]"), "{stdout}");

    let summary = read(out.join("summary.csv"));
    let mut lines = summary.lines();
    let header: Vec<&str> = ["scenario", "cell", "estimator", "seed"]
        .into_iter()
        .chain(METRICS)
        .chain(["diverged_reason", "m2_hat_final", "d1_hat_final", "d2_hat_final"])
        .chain(["bound_q1", "bound_q2", "bound_dq1", "bound_dq2", "efficiency_q", "bound_flag"])
        .chain(["ljung_box_q", "ljung_box_p"])
        .collect();
    assert_eq!(lines.next(), Some(header.join(",").as_str()));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4, "2 seeds × 2 estimators:\n{summary}");
    let mut runs: Vec<(&str, &str)> = rows.iter().map(|r| (r[2], r[3])).collect();
    runs.sort();
    assert_eq!(runs, vec![("arekf", "0"), ("arekf", "1"), ("ekf", "0"), ("ekf", "1")]);
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert_eq!(r[0], "paper");
        assert_eq!(r[4 + METRICS.len() - 1], "200", "1 s / 5 ms steps");
        assert_eq!(r[4 + METRICS.len()], "", "no divergence reason for a completed run");
        assert_eq!(
            &r[4 + METRICS.len() + 1..4 + METRICS.len() + 4],
            ["", "", ""],
            "ekf and arekf learn no d̂ or m̂2"
        );
    }

    for (file, head) in [
        ("aggregate.csv", "scenario,cell,estimator,metric"),
        ("paired.csv", "scenario,cell,estimator,baseline,metric"),
        ("timing.csv", "scenario,cell,estimator,seed"),
    ] {
        let text = read(out.join(file));
        assert!(text.starts_with(head), "{file}: {text}");
        assert!(text.lines().count() > 1, "{file} has no rows");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&read(out.join("manifest.json"))).expect("valid JSON");
    assert_eq!(manifest["mujoco"], "3.17.0");
    assert_eq!(manifest["seeds"], serde_json::json!([0, 1]));
    assert_eq!(manifest["scenario"]["duration"], 1.0);
    assert!(files_below(&out).iter().all(|f| !f.contains("partial")), "{:?}", files_below(&out));
}

/// `--traces` writes one CSV per run with the docs/outputs.md columns (plus σ1, σ2) and one row per
/// control period, and the paper's figures as SVG.
#[test]
fn traces_have_spec_columns_and_figures_are_drawn() {
    let tmp = TempDir::new("traces");
    let out = tmp.path("out");
    ok(&["run", "--set", "duration=0.5", "--seeds", "1", "--traces", "--out", s(&out)]);
    let header = "t,q1,q2,dq1,dq2,y1,y2,y3,y4,q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,\
                  q1_d,q2_d,u1,u2,d1,d2,robust,sigma1,sigma2,u1_applied,u2_applied,b11,b22,b33,b44,nees,nis,w1,w2,w3,w4";
    for e in ["ekf", "arekf"] {
        let text = read(out.join(format!("traces/{e}_seed0.csv")));
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(header), "{e}");
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), 100, "{e}: 0.5 s / 5 ms");
        assert!(rows.iter().all(|r| r.split(',').count() == 38));
        // Plain torque sources: the applied torque is the commanded one, bit for bit.
        for r in &rows {
            let f: Vec<&str> = r.split(',').collect();
            assert_eq!((f[19], f[20]), (f[26], f[27]), "{e}: applied torque differs from u: {r}");
        }
        assert!(rows[0].starts_with("0.005,"), "{e}: first row at t_1 = Ts: {}", rows[0]);
    }
    let svgs: Vec<String> =
        files_below(&out.join("figures")).into_iter().filter(|f| f.ends_with(".svg")).collect();
    assert!(!svgs.is_empty(), "no figures: {:?}", files_below(&out));
    for f in &svgs {
        assert!(read(out.join("figures").join(f)).contains("<svg"), "{f} is not an SVG");
    }
    // The consistency figure of each run (both filters have a covariance): the error with its
    // ±2σ and ±3σ of P per state, NEES and NIS with their χ² intervals, the whitened
    // innovation's autocorrelation with its white-noise band.
    for e in ["ekf", "arekf"] {
        let svg = read(out.join(format!("figures/seed0_{e}_consistency.svg")));
        for text in [
            format!("Consistency of {e} (seed 0)"),
            "q1_hat − q1 [rad]".into(),
            "dq2_hat − dq2 [rad/s]".into(),
            "95% of χ²(4): 0.4844–11.14".into(),
            "95% of χ²(4)/4: 0.1211–2.786".into(),
            "lag [periods]".into(),
            "component 4 of L⁻¹ν".into(),
            "±1.96/√n = ±0.196".into(),
        ] {
            assert!(svg.contains(&text), "{e}: `{text}` missing");
        }
    }
}

/// Results do not depend on the thread count: `run` with `--jobs 1` and `--jobs 2` writes
/// byte-identical summary, aggregate and paired files, and so does `sweep`.
#[test]
fn outputs_are_byte_identical_for_one_and_two_jobs() {
    let tmp = TempDir::new("jobs");
    let (a, b) = (tmp.path("run1"), tmp.path("run2"));
    for (dir, jobs) in [(&a, "1"), (&b, "2")] {
        ok(&["run", "--set", "duration=0.5", "--seeds", "3", "--jobs", jobs, "--out", s(dir)]);
    }
    for f in ["summary.csv", "aggregate.csv", "paired.csv"] {
        assert_eq!(read(a.join(f)), read(b.join(f)), "run {f} depends on --jobs");
    }
    let (a, b) = (tmp.path("sweep1"), tmp.path("sweep2"));
    for (dir, jobs) in [(&a, "1"), (&b, "2")] {
        let args =
            ["sweep", "--set", "duration=0.5", "--grid", "plant.m2=1,1.5", "--seeds", "2", "--jobs", jobs];
        let mut args = args.to_vec();
        args.extend(["--out", s(dir)]);
        ok(&args);
    }
    for f in ["summary.csv", "aggregate.csv", "paired.csv", "report.md"] {
        assert_eq!(read(a.join(f)), read(b.join(f)), "sweep {f} depends on --jobs");
    }
}

/// `sweep --shard 0/2` and `--shard 1/2` joined by `merge` give the unsharded sweep's
/// summary, aggregate, paired, manifest and report, byte for byte.
#[test]
fn merged_shards_equal_the_unsharded_sweep() {
    let tmp = TempDir::new("shards");
    let sweep = |dir: &Path, shard: Option<&str>| {
        let mut args = vec![
            "sweep",
            "--set",
            "duration=0.5",
            "--grid",
            "plant.m2=1,1.5",
            "--grid",
            "disturbance.torque=[1,0.5],[2,1]",
            "--seeds",
            "2",
            "--out",
            s(dir),
        ];
        if let Some(sh) = shard {
            args.extend(["--shard", sh]);
        }
        ok(&args);
    };
    let (full, s0, s1, merged) = (tmp.path("full"), tmp.path("s0"), tmp.path("s1"), tmp.path("merged"));
    sweep(&full, None);
    sweep(&s1, Some("1/2"));
    sweep(&s0, Some("0/2"));
    // Shards given out of order on purpose.
    ok(&["merge", "--out", s(&merged), s(&s1), s(&s0)]);
    for f in ["summary.csv", "aggregate.csv", "paired.csv", "manifest.json", "report.md"] {
        assert_eq!(read(full.join(f)), read(merged.join(f)), "merged {f} differs from the unsharded sweep");
    }
    // 4 cells × 2 seeds × 2 estimators, split between the shards.
    let rows = |d: &Path| read(d.join("summary.csv")).lines().count() - 1;
    assert_eq!(rows(&full), 16);
    assert_eq!(rows(&s0) + rows(&s1), 16);
    assert!(rows(&s0) > 0 && rows(&s1) > 0);
}

/// A broken MJCF file.
const MALFORMED_MJCF: &str = "<mujoco model=\"broken\"><worldbody><body name=\"a\"></worldbody>";

/// A valid MJCF with a single hinge joint and a single motor.
const ONE_HINGE_MJCF: &str = r#"<mujoco model="one_link">
  <option timestep="0.001"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.25 0 0" mass="1.0" diaginertia="0.25 0.25 0.25"/>
    </body>
  </worldbody>
  <actuator><motor name="u1" joint="q1" gear="1"/></actuator>
</mujoco>
"#;

/// Every docs/scenarios.md bad input exits 2 with exactly one line on stderr, starting `error:`, no
/// panic, and leaves no file at all (not even a hidden `.partial`) in the output folder.
#[test]
fn bad_input_exits_2_with_one_line_and_leaves_no_output_file() {
    let tmp = TempDir::new("bad");
    let inputs = tmp.path("inputs");
    std::fs::create_dir_all(&inputs).expect("inputs dir");
    let write = |name: &str, text: &str| {
        let p = inputs.join(name);
        std::fs::write(&p, text).expect("write input");
        p.to_str().expect("utf-8").to_string()
    };
    let broken_xml = write("broken.xml", MALFORMED_MJCF);
    let one_hinge = write("one_hinge.xml", ONE_HINGE_MJCF);
    let broken_toml = write("broken.toml", "duration = [1.0,\n[plant\nm2 = ");
    let regular_file = write("regular_file", "not a folder");
    let under_file = format!("{regular_file}/out");

    let owned = |v: &[&str]| v.iter().map(|a| a.to_string()).collect::<Vec<String>>();
    let set = |kv: &str| owned(&["run", "--set", "duration=0.1", "--seeds", "1", "--set", kv]);
    let cases: Vec<(&str, &str, Vec<String>)> = vec![
        ("missing model file", "/nonexistent.xml", set("plant.model=/nonexistent.xml")),
        ("malformed MJCF", "broken.xml", set(&format!("plant.model=\"{broken_xml}\""))),
        ("model without two hinge joints", "one_hinge.xml", set(&format!("plant.model=\"{one_hinge}\""))),
        ("unknown key", "`plant.m3`", set("plant.m3=1")),
        ("wrong type", "`plant.m2`", set("plant.m2=heavy")),
        ("ts = 0", "`ts`", set("ts=0")),
        ("ts < 0", "`ts`", set("ts=-0.005")),
        ("ts not a multiple of the timestep", "`ts`", set("ts=0.0025")),
        ("rho > 1", "`estimator.arekf.rho`", set("estimator.arekf.rho=1.5")),
        ("rho = 0", "`estimator.arekf.rho`", set("estimator.arekf.rho=0")),
        ("fading lambda > 1", "`estimator.arekf.lambda`", set("estimator.arekf.lambda=1.5")),
        ("fading lambda = 0", "`estimator.arekf.lambda`", set("estimator.arekf.lambda=0")),
        ("negative covariance", "`noise.process_true`", set("noise.process_true=-1")),
        (
            "negative covariance entry",
            "`noise.measurement_true`",
            set("noise.measurement_true=[1e-3, -1e-3, 1e-3, 1e-3]"),
        ),
        ("NaN", "`plant.m2`", set("plant.m2=nan")),
        (
            "unknown estimator",
            "kalman",
            owned(&["run", "--set", "duration=0.1", "--seeds", "1", "--estimator", "kalman"]),
        ),
        (
            "unknown scenario name",
            "no_such_preset",
            owned(&["run", "--scenario", "no_such_preset", "--seeds", "1"]),
        ),
        (
            "malformed scenario TOML",
            "broken.toml",
            owned(&["run", "--scenario", &broken_toml, "--seeds", "1"]),
        ),
        (
            "sweep with a bad grid value",
            "`plant.m2`",
            owned(&["sweep", "--set", "duration=0.1", "--grid", "plant.m2=1,nan", "--seeds", "1"]),
        ),
    ];
    for (i, (what, names, args)) in cases.iter().enumerate() {
        let out = tmp.path(&format!("out{i}"));
        let mut args: Vec<&str> = args.iter().map(String::as_str).collect();
        args.extend(["--out", s(&out)]);
        expect_bad_input(&args, &[names]);
        assert!(files_below(&out).is_empty(), "{what}: left files {:?}", files_below(&out));
    }

    // Unwritable output folders: under /proc, and a path below a regular file.
    for (what, out) in
        [("out under /proc", "/proc/forbidden"), ("out below a regular file", under_file.as_str())]
    {
        expect_bad_input(&["run", "--set", "duration=0.1", "--seeds", "1", "--out", out], &[out]);
        assert!(!Path::new(out).exists(), "{what}: {out} was created");
    }
    assert_eq!(read(Path::new(&regular_file)), "not a folder");
    let left: Vec<String> = files_below(&inputs);
    assert_eq!(
        left,
        vec!["broken.toml", "broken.xml", "one_hinge.xml", "regular_file"],
        "stray files in inputs"
    );
}

/// `check --model` on a model whose link-2 mass was edited fails the consistency check (exit
/// 1); on a missing file it is bad input (exit 2, one line); on the built-in model it passes.
#[test]
fn check_exits_1_on_an_edited_model_and_2_on_a_missing_file() {
    let tmp = TempDir::new("check");
    let model = arekf_bench::plant::BUILTIN_MODEL;
    let link2 = model.find("<body name=\"link2\"").expect("link2 in the built-in model");
    let (head, tail) = model.split_at(link2);
    let edited = format!("{head}{}", tail.replacen("mass=\"1.0\"", "mass=\"1.2\"", 1));
    assert_ne!(edited, model);
    let path = tmp.path("edited.xml");
    std::fs::write(&path, edited).expect("write model");

    let out = bench(&["check", "--model", s(&path), "--scenario", "nominal", "--states", "200"]);
    assert_eq!(out.status.code(), Some(1), "edited model: {}", String::from_utf8_lossy(&out.stdout));

    expect_bad_input(&["check", "--model", s(&tmp.path("missing.xml")), "--states", "200"], &["missing.xml"]);
    ok(&["check", "--states", "200"]);
}

/// `bench --steps 50 --repeats 1` runs and prints the per-period ratio lines (timings
/// themselves are machine-dependent and not checked).
#[test]
fn bench_prints_bare_and_full_loop_ratio_lines() {
    let stdout = ok(&["bench", "--steps", "50", "--repeats", "1"]);
    assert!(stdout.contains("ratio"), "{stdout}");
    assert!(stdout.contains("bare MuJoCo"), "{stdout}");
    for e in ["ekf", "arekf"] {
        assert!(stdout.lines().any(|l| l.contains("full loop") && l.contains(e)), "{e}: {stdout}");
    }
}

/// Runaway sizes are bad input, not a hang: a plant timestep giving more than a million steps
/// per period, a duration of more than 10⁸ periods, `--jobs` beyond 1024, `--seeds 0` and
/// `check --states 0` exit 2 with one line; the largest seed itself is a valid single seed.
#[test]
fn runaway_sizes_exit_2_and_the_largest_seed_is_valid() {
    let tmp = TempDir::new("sizes");
    let out = tmp.path("out");
    for args in [
        vec!["run", "--set", "plant.timestep=1e-300", "--out", s(&out)],
        vec!["run", "--set", "duration=1e300", "--out", s(&out)],
        vec!["run", "--jobs", "5000", "--out", s(&out)],
        vec!["run", "--seeds", "0", "--out", s(&out)],
        vec!["check", "--states", "0"],
    ] {
        let r = bench(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        assert_eq!(String::from_utf8_lossy(&r.stderr).lines().count(), 1, "{args:?}");
    }
    assert!(files_below(&out).is_empty(), "{:?}", files_below(&out));
    let stdout = ok(&[
        "run",
        "--seed",
        "18446744073709551615",
        "--seeds",
        "1",
        "--estimator",
        "ekf",
        "--set",
        "duration=0.1",
        "--out",
        s(&out),
    ]);
    assert!(stdout.contains("est_rmse_q1"));
}

/// A relative `plant.model` inside a scenario file is relative to that file; one given by
/// `--set` is relative to the current folder; the manifest stores it absolute.
#[test]
fn relative_model_paths_resolve_against_the_file_or_the_current_folder() {
    let tmp = TempDir::new("relmodel");
    std::fs::create_dir_all(tmp.path("sc/m")).unwrap();
    std::fs::write(tmp.path("sc/m/arm.xml"), include_str!("../models/two_link.xml")).unwrap();
    std::fs::write(tmp.path("sc/rel.toml"), "[plant]\nmodel = \"m/arm.xml\"\n").unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_arekf-bench")).current_dir(&tmp.0).args(args).output().unwrap()
    };
    let a =
        run(&["run", "--scenario", "sc/rel.toml", "--set", "duration=0.1", "--seeds", "1", "--out", "o1"]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = run(&[
        "run",
        "--scenario",
        "sc/rel.toml",
        "--set",
        "plant.model=sc/m/arm.xml",
        "--set",
        "duration=0.1",
        "--seeds",
        "1",
        "--out",
        "o2",
    ]);
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let manifest: serde_json::Value = serde_json::from_str(&read(tmp.path("o2/manifest.json"))).unwrap();
    let model = manifest["scenario"]["plant"]["model"].as_str().unwrap().to_string();
    assert!(Path::new(&model).is_absolute() && Path::new(&model).is_file(), "{model}");
    // The scenario is named after its file when it has no `name`.
    assert!(read(tmp.path("o1/summary.csv")).lines().nth(1).unwrap().starts_with("rel,"));
}

/// A closed stdout (`arekf-bench run | head -1`) is not a crash: exit 0, results on disk.
#[test]
fn closed_stdout_is_not_a_crash() {
    use std::process::Stdio;
    let tmp = TempDir::new("pipe");
    let out = tmp.path("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
        .args(["run", "--set", "duration=0.2", "--seeds", "1", "--out", s(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before anything is written
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{status:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.join("summary.csv").is_file());
}

/// A model whose actuators are not plain joint torques (control limits) is rejected with one
/// line, since ctrl would no longer be the torque the controller computed; a plain motor with
/// gear 2 is a torque source (ctrl = τ / gear) and passes `check`.
#[test]
fn model_with_geared_or_limited_actuators_is_rejected() {
    let tmp = TempDir::new("gear");
    let base = include_str!("../models/two_link.xml");
    for (name, edited) in [
        (
            "limited.xml",
            base.replace("joint=\"q1\" gear=\"1\"", "joint=\"q1\" gear=\"1\" ctrlrange=\"-5 5\""),
        ),
        (
            "forcelimited.xml",
            base.replace("joint=\"q2\" gear=\"1\"", "joint=\"q2\" gear=\"2\" forcerange=\"-5 5\""),
        ),
    ] {
        assert_ne!(edited, base, "{name}: the edit must apply");
        let path = tmp.path(name);
        std::fs::write(&path, edited).unwrap();
        let r = bench(&["check", "--model", s(&path)]);
        assert_eq!(r.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("actuator"), "{err}");
    }
    let geared = tmp.path("gear.xml");
    std::fs::write(&geared, base.replace("joint=\"q2\" gear=\"1\"", "joint=\"q2\" gear=\"2\"")).unwrap();
    let r = bench(&["check", "--model", s(&geared), "--states", "200"]);
    assert_eq!(r.status.code(), Some(0), "{}", String::from_utf8_lossy(&r.stdout));
}

/// `run --traces` twice into one folder: the second run's figures and traces are its own
/// (stale traces of the first run are removed, not plotted).
#[test]
fn second_traced_run_does_not_plot_stale_traces() {
    let tmp = TempDir::new("stale");
    let out = tmp.path("out");
    ok(&["run", "--traces", "--set", "duration=0.2", "--seeds", "1", "--out", s(&out)]);
    assert!(out.join("traces/arekf_seed0.csv").is_file());
    ok(&[
        "run",
        "--traces",
        "--estimator",
        "ekf",
        "--seed",
        "3",
        "--seeds",
        "1",
        "--set",
        "duration=0.2",
        "--out",
        s(&out),
    ]);
    let traces = files_below(&out.join("traces"));
    assert_eq!(traces, vec!["ekf_seed3.csv".to_string()]);
    assert!(files_below(&out.join("figures")).iter().all(|f| f.starts_with("seed3_")));
}

/// A scenario that makes MuJoCo's integration blow up (a huge initial velocity) is a flagged,
/// diverged run (reason `mujoco-warning`): exit 0, no MuJoCo WARNING text on the terminal, no
/// MUJOCO_LOG.TXT left in the current folder.
#[test]
fn unstable_plant_is_a_flagged_run_without_mujoco_log_files() {
    let tmp = TempDir::new("unstable");
    let out = Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
        .current_dir(&tmp.0)
        .args(["run", "--set", "plant.initial_state=[0,0,1e6,1e6]", "--seeds", "1", "--out", "o"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!text.contains("WARNING"), "{text}");
    assert!(!tmp.path("MUJOCO_LOG.TXT").exists());
    let summary = read(tmp.path("o/summary.csv"));
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for row in summary.lines().skip(1) {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f[col("diverged")], "1", "diverged: {row}");
        assert_eq!(f[col("diverged_reason")], "mujoco-warning", "reason: {row}");
    }
}
