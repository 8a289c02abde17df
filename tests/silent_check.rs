//! `check` gives no silently wrong verdict: its open-loop case steps the analytic model by the
//! model's own integrator (so a bit-exact Table I arm passes under every MuJoCo integrator), a
//! failing case says what failed, bad input never leaves an earlier JUnit report in place, and
//! `--set`s that check would ignore are refused.

use crate::support::{code, expect_bad_input};
use std::path::Path;

use crate::support::TempDir;

const BUILTIN: &str = include_str!("../models/two_link.xml");

/// The Table I arm without its `<option>` element (MuJoCo's defaults: Euler, 2 ms), with
/// `option` put in its place, and with joint `damping` and `armature` when given.
fn table_i_arm(option: &str, damping_armature: Option<(f64, f64)>) -> String {
    let start = BUILTIN.find("  <option").expect("built-in has <option>");
    let end = BUILTIN.find("</option>\n").expect("built-in closes <option>") + "</option>\n".len();
    let mut xml = format!("{}{option}{}", &BUILTIN[..start], &BUILTIN[end..]);
    if let Some((b, a)) = damping_armature {
        xml = xml.replace("type=\"hinge\"", &format!("type=\"hinge\" damping=\"{b}\" armature=\"{a}\""));
    }
    xml
}

/// The `trajectory` case of a `--format json` report: (ok, max deviation).
fn trajectory_case(json: &serde_json::Value) -> (bool, f64) {
    let case = json["cases"].as_array().unwrap().iter().find(|c| c["name"] == "trajectory").unwrap();
    (case["ok"].as_bool().unwrap(), case["max_abs_deviation"].as_f64().unwrap())
}

/// The bit-exact Table I arm passes `check` under each MuJoCo integrator — no `<option>` (Euler,
/// 2 ms, as most MJCF files are written), Euler with `eulerdamp` disabled, implicitfast,
/// implicit, RK4 — with and without joint damping and armature: the open-loop state stays
/// within 1e-8 of the analytic model stepped by the same scheme over 1 s, and the report names
/// the scheme. (An RK4 reference is 7.5e-3 away from the Euler path.)
#[test]
fn table_i_arm_passes_the_open_loop_case_under_every_mujoco_integrator() {
    let tmp = TempDir::new("schemes");
    let variants = [
        ("euler-default", "", "Euler (semi-implicit"),
        ("implicitfast", "  <option integrator=\"implicitfast\"/>\n", "implicitfast"),
        ("implicit", "  <option integrator=\"implicit\" timestep=\"0.001\"/>\n", "implicit"),
        ("rk4", "  <option integrator=\"RK4\" timestep=\"0.002\"/>\n", "RK4"),
        ("euler-no-eulerdamp", "  <option><flag eulerdamp=\"disable\"/></option>\n", "Euler (semi-implicit)"),
    ];
    for (name, option, scheme) in variants {
        for damped in [None, Some((0.3, 0.02))] {
            let file = tmp.file(&format!("{name}-{}.xml", damped.is_some()), &table_i_arm(option, damped));
            let mut args = vec!["check", "--model", &file, "--states", "200", "--format", "json"];
            if damped.is_some() {
                args.extend(["--set", "nominal.damping=0.3", "--set", "nominal.armature=0.02"]);
            }
            let (c, out, err) = code(&args);
            let json: serde_json::Value =
                serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
            let (ok, dev) = trajectory_case(&json);
            assert!(ok && dev < 1e-8, "{name}, damped {damped:?}: open loop {dev:e}\n{out}");
            assert_eq!(c, Some(0), "{name}, damped {damped:?}: {out}{err}");
            let named = json["integrator"].as_str().unwrap_or_default();
            assert!(named.starts_with(scheme), "{name}: the report names {named:?}, not {scheme:?}");
            if name == "euler-default" && damped.is_some() {
                assert!(named.contains("eulerdamp"), "damping is implicit under eulerdamp: {named}");
            }
        }
    }
    // The same with the built-in model switched to another integrator on the command line.
    for integrator in ["euler", "implicitfast", "implicit"] {
        let set = format!("plant.integrator={integrator}");
        let (c, out, err) = code(&["check", "--set", &set, "--states", "200"]);
        assert_eq!(c, Some(0), "{set}: {out}{err}");
        assert!(out.contains("all within tolerance"), "{out}");
    }
}

/// A failing open-loop case says what failed — the quantity, the deviation, the tolerance, the
/// scheme, and where the largest deviation occurred — in the text report and in the JUnit
/// failure body, which is never empty (here no parameter differs and nothing is unmodelled).
#[test]
fn failing_open_loop_case_names_quantity_deviation_tolerance_and_scheme() {
    let tmp = TempDir::new("trajfail");
    let model = tmp.file("arm.xml", &table_i_arm("", None));
    let junit = tmp.path("j.xml");
    let junit = junit.to_str().unwrap();
    let (c, out, err) =
        code(&["check", "--model", &model, "--states", "50", "--tol-traj", "0", "--junit", junit]);
    assert_eq!(c, Some(1), "{out}{err}");
    assert!(out.contains("open loop") && out.contains("FAIL"), "{out}");
    assert!(out.contains("largest in ") && out.contains(" at t = "), "where it failed: {out}");
    assert!(out.contains("Euler (semi-implicit)") && out.contains("0.002 s"), "the scheme: {out}");

    let text = std::fs::read_to_string(junit).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let case = doc
        .descendants()
        .find(|n| n.has_tag_name("testcase") && n.attribute("name") == Some("trajectory"))
        .unwrap();
    let failure = case.children().find(|n| n.has_tag_name("failure")).expect("trajectory fails");
    let body = failure.text().unwrap_or_default();
    for needle in
        ["open loop", "max |deviation| =", "tolerance 0.0e0", "Euler (semi-implicit)", "largest in "]
    {
        assert!(body.contains(needle), "JUnit failure body lacks {needle:?}: {body:?}");
    }
    let message = failure.attribute("message").unwrap();
    assert!(message.contains("exceeds the tolerance"), "{message}");
    assert_eq!(
        doc.descendants()
            .find(|n| n.has_tag_name("property") && n.attribute("name") == Some("integrator"))
            .and_then(|n| n.attribute("value")),
        Some("Euler (semi-implicit)")
    );
}

/// The JUnit file after bad input (exit 2) is a fresh report with one `<error>` case carrying
/// the message printed on stderr, whatever the file held before — for a bad model, a bad
/// `--set` and a flag clap refuses alike — so a CI job never publishes an earlier run's result.
#[test]
fn bad_input_replaces_an_old_junit_file_with_an_error_case() {
    let tmp = TempDir::new("junit-bad");
    let junit = tmp.path("j.xml");
    let j = junit.to_str().unwrap();
    let pos = tmp.file(
        "pos.xml",
        &BUILTIN.replace(
            "<motor name=\"u2\" joint=\"q2\" gear=\"1\"/>",
            "<position name=\"u2\" joint=\"q2\" kp=\"50\"/>",
        ),
    );
    let cases: [Vec<&str>; 4] = [
        vec!["check", "--model", &pos, "--junit", j],
        vec!["check", "--model", "no-such-model.xml", "--junit", j],
        vec!["check", "--set", "duration=5", "--junit", j],
        vec!["check", "--states", "many", "--junit", j],
    ];
    for args in cases {
        std::fs::write(&junit, "<old/>").unwrap();
        let (c, _, err) = code(&args);
        assert_eq!(c, Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        let text = std::fs::read_to_string(&junit).unwrap();
        assert!(!text.contains("<old/>"), "{args:?} left the old JUnit file in place");
        let doc = roxmltree::Document::parse(&text).expect("well-formed XML");
        let suite = doc.root_element();
        assert_eq!(suite.attribute("errors"), Some("1"), "{text}");
        assert_eq!(suite.attribute("failures"), Some("0"), "{text}");
        let error = doc.descendants().find(|n| n.has_tag_name("error")).expect("an <error> case");
        assert_eq!(error.attribute("message"), Some(err.trim_end()), "{text}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&tmp.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// A `--junit` path that is itself the bad input — a folder, a missing folder, a place that
/// cannot be written — is one line naming `--junit`, exit 2, and nothing is written there, also
/// when other input is bad too.
#[test]
fn unusable_junit_path_is_named_and_nothing_is_written() {
    let tmp = TempDir::new("junit-path");
    let dir = tmp.path("reports");
    std::fs::create_dir(&dir).unwrap();
    let d = dir.to_str().unwrap();
    for extra in [&[][..], &["--model", "no-such-model.xml"][..], &["--states", "many"][..]] {
        let mut args = vec!["check", "--states", "10", "--junit", d];
        args.extend_from_slice(extra);
        expect_bad_input(&args, &["--junit", "folder"]);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "{args:?} wrote into the folder");
    }
    let missing = tmp.path("missing/j.xml");
    expect_bad_input(&["check", "--junit", missing.to_str().unwrap()], &["--junit", "does not exist"]);
    assert!(!tmp.path("missing").exists());
    // /proc takes no new files, not even from root.
    expect_bad_input(&["check", "--states", "10", "--junit", "/proc/arekf-check.xml"], &["--junit"]);
    assert!(!Path::new("/proc/arekf-check.xml").exists());
}

/// `check --set` outside `nominal.*` and `plant.*` (which check would ignore), the start state
/// check does not use, and the analytic engine (no MuJoCo model to check) are refused in one
/// line; `plant.engine = "mujoco"` is accepted.
#[test]
fn check_refuses_sets_it_would_ignore_and_the_analytic_engine() {
    for set in ["duration=5", "estimator.ekf.q_scale=2", "sensor.sigma_q=0.01", "seed=3"] {
        expect_bad_input(&["check", "--set", set], &["check uses only nominal.* and plant.*"]);
    }
    expect_bad_input(
        &["check", "--set", "plant.initial_state=[0.1, 0, 0, 0]"],
        &["plant.initial_state", "check uses only"],
    );
    expect_bad_input(
        &["check", "--set", "plant.engine=analytic"],
        &["plant.engine", "analytic", "no MuJoCo model"],
    );
    let tmp = TempDir::new("engine");
    let scenario = tmp.file("an.toml", "[plant]\nengine = \"analytic\"\n");
    expect_bad_input(&["check", "--scenario", &scenario], &["plant.engine", "analytic"]);
    let (c, out, err) = code(&["check", "--set", "plant.engine=mujoco", "--states", "50"]);
    assert_eq!(c, Some(0), "{out}{err}");
}

/// MuJoCo's load error is shown whole, on one line, with the line number it names (the
/// bindings' 100-character buffer cut it before the line).
#[test]
fn mujoco_load_error_is_shown_whole_with_its_line_number() {
    let tmp = TempDir::new("loaderr");
    let xml = BUILTIN.replace(
        "<joint name=\"q2\" type=\"hinge\"",
        "<joint name=\"q2\" type=\"hinge\" springyness_of_the_joint_in_newton_metres=\"3\"",
    );
    let line = xml.lines().position(|l| l.contains("springyness")).unwrap() + 1;
    let model = tmp.file("typo.xml", &xml);
    let err = expect_bad_input(&["check", "--model", &model], &["springyness_of_the_joint_in_newton_metres"]);
    assert!(err.contains(&format!("line {line}")), "no line number {line}: {err}");
    let out = tmp.path("out");
    let set = format!("plant.model={model}");
    let err = expect_bad_input(&["run", "--set", &set, "--seeds", "1", "--out", out.to_str().unwrap()], &[]);
    assert!(err.contains(&format!("line {line}")), "run: {err}");
}
