//! Bad input, completed: every case of the long-runs issue's measured list as a regression
//! test (duplicates, scenario names that leave the folder, unbounded sizes, absurd physical
//! values, renamed keys, TOML and clap error lines), and a property test feeding random and
//! mutated inputs to the scenario loader, `--set` and `--grid` parsing.

use crate::support::expect_bad_input;
use arekf_bench::scenario::{Grid, GridAxis, PRESETS, ScenarioSource};
use proptest::prelude::*;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("arekf-bench-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Duplicate grid values, a key given in two `--grid`s, and an estimator given twice are
/// errors (they double-counted seeds and mislabelled cells).
#[test]
fn duplicates_in_grid_and_estimators_are_errors() {
    let dir = tmp("dups");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep", "--set", "duration=0.1", "--seeds", "1", "--out", o];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let cases: [(&str, &str, Vec<String>); 5] = [
        ("duplicate grid value", "1.0", sweep(&["--grid", "plant.m2=1.0,2.0,1.0"])),
        ("duplicate grid value, other spelling", "plant.m2", sweep(&["--grid", "plant.m2=1,2.0,1.0"])),
        ("grid key twice", "plant.m2", sweep(&["--grid", "plant.m2=1.0", "--grid", "plant.m2=2.0"])),
        (
            "estimator twice",
            "ekf",
            sweep(&["--grid", "plant.m2=1.0", "--estimator", "ekf", "--estimator", "ekf"]),
        ),
        (
            "estimator twice in run",
            "ekf",
            ["run", "--set", "duration=0.1", "--estimator", "ekf", "--estimator", "ekf", "--out", o]
                .iter()
                .map(|s| s.to_string())
                .collect(),
        ),
    ];
    for (_what, names, args) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        expect_bad_input(&a, &[names]);
    }
    assert!(!out.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario name must be a plain file name: `../../x`, an absolute path, a name with `/`,
/// an empty name and `..` are errors; nothing is written outside (or inside) results/.
#[test]
fn scenario_names_that_are_not_plain_file_names_are_errors() {
    let dir = tmp("names");
    for name in ["../../x", "/tmp/abs", "a/b", "", "..", "sp ace"] {
        let file = dir.join("s.toml");
        std::fs::write(&file, format!("name = \"{name}\"\nduration = 0.1\n")).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
            .current_dir(&dir)
            .args(["run", "--scenario", file.to_str().unwrap(), "--seeds", "1"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("`name`") && err.contains("plain file name"), "{name}: {err}");
        assert!(!dir.join("results").exists() && !dir.parent().unwrap().join("x").exists());
        // And through --set.
        let set = format!("name={name:?}");
        expect_bad_input(
            &["run", "--set", "duration=0.1", "--set", &set, "--out", "/nonexistent/x"],
            &["`name`"],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every numeric argument is bounded (huge values exit 2 at once instead of panicking,
/// aborting on allocation or never ending) and zero means something or is an error.
#[test]
fn numeric_arguments_are_bounded_and_zeros_are_errors() {
    let huge = "18446744073709551615";
    let grid40: Vec<String> = (0..40).map(|i| format!("--grid=axis{i}=[{i},0],[{i},1]")).collect();
    let many_axes: Vec<String> =
        ["plant.m1", "plant.m2", "plant.I1", "plant.I2", "plant.lc1", "plant.lc2", "controller.kd"]
            .iter()
            .map(|k| format!("--grid={k}=1,2,3,4,5,6,7,8,9"))
            .collect();
    let mut cases: Vec<(&str, &str, Vec<String>)> = vec![
        ("bench --repeats u64::MAX", "--repeats", vec!["bench".into(), "--repeats".into(), huge.into()]),
        ("bench --repeats 4e9", "--repeats", vec!["bench".into(), "--repeats".into(), "4000000000".into()]),
        ("bench --repeats 0", "--repeats", vec!["bench".into(), "--repeats".into(), "0".into()]),
        ("bench --steps 0", "--steps", vec!["bench".into(), "--steps".into(), "0".into()]),
        ("bench --steps huge", "--steps", vec!["bench".into(), "--steps".into(), huge.into()]),
        ("check --states huge", "--states", vec!["check".into(), "--states".into(), huge.into()]),
        ("check --states 1e9", "--states", vec!["check".into(), "--states".into(), "1000000000".into()]),
        ("--seeds huge", "--seeds", vec!["run".into(), "--seeds".into(), huge.into()]),
        (
            "--shard 0/0",
            "--shard",
            vec![
                "sweep".into(),
                "--grid".into(),
                "plant.m2=1".into(),
                "--shard".into(),
                "0/0".into(),
                "--out".into(),
                "/nonexistent/x".into(),
            ],
        ),
    ];
    let mut g40 =
        vec!["sweep".to_string(), "--seeds".into(), "1".into(), "--out".into(), "/nonexistent/x".into()];
    g40.extend(grid40);
    cases.push(("40 grid axes", "cells", g40));
    let mut g7 =
        vec!["sweep".to_string(), "--seeds".into(), "1".into(), "--out".into(), "/nonexistent/x".into()];
    g7.extend(many_axes);
    cases.push(("9^7 cells", "cells", g7));
    for (what, names, args) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let start = std::time::Instant::now();
        expect_bad_input(&a, &[names]);
        assert!(start.elapsed().as_secs() < 10, "{what} took {:?}", start.elapsed());
    }
    // 64 axes of 2 values overflow a 64-bit cell count: an error, not a hang or a zero.
    let mut g = Grid::default();
    for i in 0..64 {
        g.axes.push(GridAxis::parse(&format!("estimator.x0_error=[{i},0,0,0],[{i},1,0,0]")).unwrap());
        g.axes[i].key = format!("k{i}");
    }
    assert_eq!(g.len(), usize::MAX);
    assert!(g.validate().unwrap_err().to_string().contains("cells"));
}

/// Absurd physical values are rejected naming the key and the allowed range; the old
/// `disturbance.frequency` is rejected with a hint to `frequency_hz`; `noise.process_filter
/// = 0` is rejected like the filters' own validator does.
#[test]
fn absurd_values_and_renamed_keys_are_errors_naming_the_range() {
    for (kv, key, range) in [
        ("plant.m2=1e300", "`plant.m2`", "between 0 and 1e4"),
        ("nominal.m2=1e300", "`nominal.m2`", "between 0 and 1e4"),
        ("disturbance.torque=[1e308,0]", "`disturbance.torque[0]`", "1e6"),
        ("disturbance.amplitude=[0,-1e308]", "`disturbance.amplitude[1]`", "1e6"),
        ("controller.torque_limit=1e308", "`controller.torque_limit`", "1e6"),
        ("plant.initial_state=[1e10,0,0,0]", "`plant.initial_state[0]`", "1e6"),
        ("noise.process_true=1e300", "`noise.process_true`", "1e6"),
        ("disturbance.frequency=2", "`disturbance.frequency`", "frequency_hz"),
        ("noise.process_filter=0", "`noise.process_filter`", "> 0"),
    ] {
        expect_bad_input(&["run", "--set", kv, "--out", "/nonexistent/x"], &[key]);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
            .args(["run", "--set", kv, "--out", "/nonexistent/x"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(range), "{kv}: {err}");
    }
    // The new name works.
    let mut src = ScenarioSource::load("paper").unwrap();
    src.set("disturbance.frequency_hz=2").unwrap();
    assert!(
        (src.resolve(&arekf_bench::estimator::Registry::new()).unwrap().disturbance.frequency_hz - 2.0).abs()
            < 1e-15
    );
}

/// Malformed TOML names the line and column, and no error line shows Rust Debug syntax;
/// clap's usage errors are one line.
#[test]
fn toml_errors_give_line_and_column_and_clap_errors_are_one_line() {
    let dir = tmp("toml");
    let file = dir.join("broken.toml");
    std::fs::write(&file, "duration = 1.0\n[plant]\nm2 = = 3\n").unwrap();
    expect_bad_input(&["run", "--scenario", file.to_str().unwrap()], &["line 3, column"]);
    for kv in ["noise.process_true=[1,2,3,-4]", "estimator.p0=-1", "plant.m2=heavy", "sensor.measure=x"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
            .args(["run", "--set", kv])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        for debug in ["Scalar(", "Diagonal(", "Some(", "None", "Error {", "\\n"] {
            assert!(!err.contains(debug), "{kv}: Debug syntax `{debug}` in {err}");
        }
    }
    for args in
        [vec!["run", "--seeds", "x"], vec!["sweep"], vec!["frobnicate"], vec!["run", "--no-such-flag"]]
    {
        expect_bad_input(&args, &["error:"]);
    }
    // A missing required argument is named on that one line, not cut off after the colon.
    expect_bad_input(&["sweep"], &["--grid"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `scripts/run` keeps the caller's folder (a relative `--scenario` and `--out` resolve
/// against it, not the repository).
#[test]
fn scripts_run_keeps_the_callers_folder() {
    let script = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/run")).unwrap();
    let code: Vec<&str> = script.lines().filter(|l| !l.trim_start().starts_with('#')).collect();
    assert!(!code.iter().any(|l| l.trim_start().starts_with("cd ")), "scripts/run changes folder:\n{script}");
    // The build runs inside the clone in a subshell; the binary runs where the caller is.
    assert!(code.iter().any(|l| l.trim_start().starts_with("(cd \"$root\" && cargo build")), "{script}");
    assert!(
        code.iter().any(|l| l.trim_start().starts_with("exec \"$root/target/release/arekf-bench\"")),
        "{script}"
    );
}

/// The keys the fuzz inputs set: every section, nested and list values, and malformed paths.
const FUZZ_KEYS: [&str; 32] = [
    "duration",
    "ts",
    "name",
    "plant.m2",
    "plant.timestep",
    "plant.initial_state",
    "plant.engine",
    "plant.integrator",
    "nominal.m1",
    "nominal.frictionloss",
    "noise.process_true",
    "noise.measurement_filter",
    "sensor.measure",
    "sensor.quantization",
    "disturbance.kind",
    "disturbance.torque",
    "disturbance.frequency_hz",
    "controller.kd",
    "controller.switching",
    "controller.torque_limit",
    "estimator.arekf.rho",
    "estimator.arekf.variant",
    "estimator.p0",
    "estimator.ukf.alpha",
    "metrics.t_settle",
    "reference.kind",
    "x",
    "plant",
    "plant.m2.x",
    "",
    ".",
    "a..b",
];

/// The values they are set to: extremes, wrong types, malformed TOML.
const FUZZ_VALUES: [&str; 23] = [
    "1",
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "1.5",
    "[1,2]",
    "[1,2,3,4]",
    "[[1]]",
    "\"s\"",
    "sign",
    "",
    "[",
    "]",
    "{a=1}",
    "true",
    "18446744073709551616",
    "0.005",
    "[1e-3,-1,0,nan]",
    "'x'",
    "=",
];

/// The characters a mutation inserts or writes over.
const FUZZ_CHARS: &str = "[]{}=,.\"'#\n 0123456789e-+abcxyz_\u{e9}\u{1F600}";

/// One edit of a text: remove (0), insert (1) or overwrite (2) at a position (taken modulo
/// the length) with the `FUZZ_CHARS` character of an index.
type Edit = (u8, usize, usize);

/// One fuzz input: a preset's text with edits, a `--set KEY=VALUE` (edited or not), or a
/// `--grid KEY=V1,…` (edited or not), by indices into the tables above.
#[derive(Debug, Clone)]
enum FuzzInput {
    Preset(usize, Vec<Edit>),
    Set(usize, usize, Option<Vec<Edit>>),
    Grid(usize, Vec<usize>, Option<Vec<Edit>>),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    proptest::collection::vec((0u8..3, any::<usize>(), 0..FUZZ_CHARS.chars().count()), 1..4)
}

fn fuzz_input() -> impl Strategy<Value = FuzzInput> {
    prop_oneof![
        (0..PRESETS.len(), edits()).prop_map(|(p, e)| FuzzInput::Preset(p, e)),
        (0..FUZZ_KEYS.len(), 0..FUZZ_VALUES.len(), proptest::option::weighted(0.3, edits()))
            .prop_map(|(k, v, e)| FuzzInput::Set(k, v, e)),
        (
            0..FUZZ_KEYS.len(),
            proptest::collection::vec(0..FUZZ_VALUES.len(), 1..5),
            proptest::option::of(edits())
        )
            .prop_map(|(k, v, e)| FuzzInput::Grid(k, v, e)),
    ]
}

/// `text` with `edits` applied.
fn mutate(text: &str, edits: &[Edit]) -> String {
    let chars: Vec<char> = FUZZ_CHARS.chars().collect();
    let mut c: Vec<char> = text.chars().collect();
    for &(kind, at, ch) in edits {
        let at = if c.is_empty() { 0 } else { at % c.len() };
        match kind {
            0 if !c.is_empty() => {
                c.remove(at);
            }
            1 => c.insert(at, chars[ch]),
            2 if !c.is_empty() => c[at] = chars[ch],
            _ => {}
        }
    }
    c.into_iter().collect()
}

/// Feeds `input` to the scenario loader, `--set` or `--grid` parsing; returns its kind (0, 1,
/// 2) and whether it was accepted.
fn feed(input: &FuzzInput) -> (usize, bool) {
    let edited =
        |text: String, e: &Option<Vec<Edit>>| e.as_ref().map_or_else(|| text.clone(), |e| mutate(&text, e));
    match input {
        FuzzInput::Preset(p, e) => {
            let text = mutate(PRESETS[*p].1, e);
            (
                0,
                ScenarioSource::from_toml(&text, "fuzz")
                    .and_then(|s| s.resolve(&arekf_bench::estimator::Registry::new()))
                    .is_ok(),
            )
        }
        FuzzInput::Set(k, v, e) => {
            let kv = edited(format!("{}={}", FUZZ_KEYS[*k], FUZZ_VALUES[*v]), e);
            let mut src = ScenarioSource::load("paper").unwrap();
            (1, src.set(&kv).and_then(|()| src.resolve(&arekf_bench::estimator::Registry::new())).is_ok())
        }
        FuzzInput::Grid(k, vs, e) => {
            let vs: Vec<&str> = vs.iter().map(|v| FUZZ_VALUES[*v]).collect();
            let text = edited(format!("{}={}", FUZZ_KEYS[*k], vs.join(",")), e);
            let ok = GridAxis::parse(&text)
                .and_then(|a| {
                    let g = Grid { axes: vec![a] };
                    g.validate()?;
                    let mut src = ScenarioSource::load("paper").unwrap();
                    for (k, v) in g.cell(g.len() - 1) {
                        src.set_value(&k, arekf_bench::scenario::parse_value(&v))?;
                    }
                    let _ = g.label(0);
                    src.resolve(&arekf_bench::estimator::Registry::new())
                })
                .is_ok();
            (2, ok)
        }
    }
}

/// Random and mutated inputs to the scenario loader, `--set` and `--grid` parsing (no MJCF is
/// loaded), 6 000 by proptest (a failure is shrunk to a smallest input): each is accepted or
/// rejected with an error, none panics; and the generator reaches valid inputs of each kind.
#[test]
fn scenario_set_and_grid_parsing_never_panic_on_random_input() {
    use proptest::test_runner::TestRunner;
    let accepted: [std::sync::atomic::AtomicUsize; 3] = Default::default();
    let mut runner = TestRunner::new(crate::support::proptest_config(6_000));
    runner
        .run(&fuzz_input(), |input| {
            let (kind, ok) = feed(&input);
            accepted[kind].fetch_add(usize::from(ok), std::sync::atomic::Ordering::Relaxed);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    let accepted = accepted.map(std::sync::atomic::AtomicUsize::into_inner);
    println!("accepted per kind: {accepted:?}");
    assert!(accepted.iter().all(|a| *a > 20), "accepted per kind: {accepted:?}");
}

/// `--out` naming an existing file is bad input that says so (not "File exists (os error 17)"),
/// for `run` and `sweep`, and the file is left as it was.
#[test]
fn out_that_is_a_file_is_named_as_such() {
    let dir = tmp("outfile");
    let file = dir.join("afile");
    std::fs::write(&file, b"mine").unwrap();
    let f = file.to_str().unwrap();
    expect_bad_input(&["run", "--set", "duration=0.1", "--seeds", "1", "--out", f], &["is a file"]);
    expect_bad_input(
        &["sweep", "--set", "duration=0.1", "--seeds", "1", "--grid", "plant.m2=1,2", "--out", f],
        &["is a file"],
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"mine");
    let _ = std::fs::remove_dir_all(&dir);
}
