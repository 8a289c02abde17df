//! What a new-user pass found after the silent-wrong fixes: `check --junit` never overwrites
//! the model or parameter file it reads; `run` and `merge` never publish beside a stopped sweep's
//! plan and journal; an unusable `--out` or `plot` folder is named in the error.

use crate::support::{bench, expect_bad_input};

use crate::support::TempDir;

/// `check --junit` pointing at the model or the scenario file is refused before anything is
/// written, whether the check would pass, fail, or find bad input: the file stays as it was.
#[test]
fn check_junit_never_overwrites_the_model_or_the_scenario_it_reads() {
    let tmp = TempDir::new("junit-input");
    let model_text = include_str!("../docs/examples/arm.xml");
    let scenario_text = include_str!("../docs/examples/arm.toml");
    let model = tmp.file("arm.xml", model_text);
    let scenario = tmp.file("arm.toml", scenario_text);
    expect_bad_input(
        &["check", "--model", &model, "--junit", &model, "--states", "10"],
        &["--junit", "input file"],
    );
    expect_bad_input(
        &["check", "--model", &model, "--set", "plant.m7=1", "--junit", &model],
        &["--junit", "input file"],
    );
    expect_bad_input(
        &["check", "--model", &model, "--scenario", &scenario, "--junit", &scenario, "--states", "10"],
        &["--junit", "input file"],
    );
    // A clap-level error (a malformed number) with the model as --junit: refused too.
    expect_bad_input(
        &["check", "--model", &model, "--states", "x", "--junit", &model],
        &["--junit", "input file"],
    );
    assert_eq!(std::fs::read_to_string(&model).unwrap(), model_text);
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), scenario_text);
}

/// A folder holding a stopped sweep (its plan.json and journal.csv) is refused by `run` and by
/// `merge --out`, as `sweep` and `suite` refuse it without `--resume`: fresh results are never
/// published beside a stale plan.
#[test]
fn run_and_merge_refuse_a_folder_holding_a_stopped_sweep() {
    let tmp = TempDir::new("stopped-sweep");
    let busy = tmp.path("busy");
    std::fs::create_dir_all(&busy).unwrap();
    std::fs::write(busy.join("plan.json"), "{}").unwrap();
    std::fs::write(busy.join("journal.csv"), "").unwrap();
    let busy_s = busy.to_str().unwrap();
    expect_bad_input(
        &["run", "--seeds", "1", "--set", "duration=0.1", "--out", busy_s],
        &["busy", "unfinished"],
    );
    let shard = tmp.path("s0");
    let shard_s = shard.to_str().unwrap();
    let sweep = bench(&[
        "sweep",
        "--scenario",
        "nominal",
        "--grid",
        "plant.m2=1,2",
        "--estimator",
        "ekf",
        "--seeds",
        "1",
        "--set",
        "duration=0.1",
        "--shard",
        "0/1",
        "--out",
        shard_s,
    ]);
    assert!(sweep.status.success(), "{}", String::from_utf8_lossy(&sweep.stderr));
    expect_bad_input(&["merge", "--out", busy_s, shard_s], &["busy", "unfinished"]);
    let names: Vec<_> = std::fs::read_dir(&busy).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "the stopped sweep's folder changed: {names:?}");
}

/// An `--out` that cannot be a folder, and a `plot` folder that does not hold traces, are
/// named in the one-line error (not a bare OS message).
#[test]
fn unusable_out_and_plot_folders_are_named() {
    expect_bad_input(
        &["run", "--seeds", "1", "--set", "duration=0.1", "--out", "/proc/arekf-no"],
        &["--out", "/proc/arekf-no"],
    );
    expect_bad_input(
        &["run", "--seeds", "1", "--set", "duration=0.1", "--out", "/etc/passwd/sub"],
        &["--out"],
    );
    expect_bad_input(&["plot", "/nonexistent-arekf"], &["plot", "no such folder"]);
    expect_bad_input(&["plot", "/etc/passwd"], &["plot", "not a folder"]);
    let tmp = TempDir::new("plot-empty");
    expect_bad_input(&["plot", tmp.0.to_str().unwrap()], &["plot", "traces/"]);
}

/// A command that fails or is stopped before it publishes leaves no new `--out` behind: a
/// `merge` whose shard lacks its `summary.csv` (refused before anything is written), and the
/// parents it would have created with it.
#[test]
fn a_refused_merge_leaves_no_new_out_folder() {
    let tmp = TempDir::new("merge-no-out");
    let shard = |i: usize| {
        let dir = tmp.path(&format!("s{i}"));
        let r = bench(&[
            "sweep",
            "--scenario",
            "nominal",
            "--grid",
            "plant.m2=1,2",
            "--estimator",
            "ekf",
            "--seeds",
            "1",
            "--set",
            "duration=0.05",
            "--shard",
            &format!("{i}/2"),
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        dir
    };
    let (s0, s1) = (shard(0), shard(1));
    std::fs::remove_file(s1.join("summary.csv")).unwrap();
    let out = tmp.path("new/merged");
    expect_bad_input(
        &["merge", "--out", out.to_str().unwrap(), s0.to_str().unwrap(), s1.to_str().unwrap()],
        &["summary.csv"],
    );
    assert!(!tmp.path("new").exists(), "a refused merge left its --out (or a parent) behind");
}

/// `--scenario` reads any existing path that is not a folder: a pipe such as `<(…)` or
/// /dev/stdin, not only a regular file (it was "no such file").
#[test]
fn a_scenario_can_come_from_a_pipe() {
    use std::io::Write;
    let tmp = TempDir::new("scenario-pipe");
    let out = tmp.path("out");
    let mut child = std::process::Command::new(crate::support::BIN)
        .args(["run", "--scenario", "/dev/stdin", "--estimator", "raw", "--seeds", "1", "--out"])
        .arg(&out)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"base = \"nominal\"\nduration = 0.05\n").unwrap();
    let r = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(stdout.starts_with("scenario stdin (1 seed, T = 0.05 s"), "{stdout}");
}

/// An outlier so large that a reading's square overflows made the raw reading's RMSE +inf,
/// which the aggregates (means of the finite values) silently dropped: `--seeds 8` printed a
/// mean over 7. `sensor.outlier_size` is now bounded like the other magnitudes (1e6).
#[test]
fn an_outlier_size_beyond_1e6_is_refused() {
    for v in ["1e300", "1e7", "nan", "-1"] {
        expect_bad_input(
            &["run", "--seeds", "1", "--set", "duration=0.05", "--set", &format!("sensor.outlier_size={v}")],
            &["sensor.outlier_size"],
        );
    }
}
