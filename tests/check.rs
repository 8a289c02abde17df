//! `check` for anyone's two-link arm and the model validator: the built binary run as a team's
//! CI would run it (scenario parameters, plant overrides, tolerances, JUnit and JSON reports,
//! exit codes), the conventions a model must follow, and actuators that would fool the
//! benchmark ("ctrl is the torque the controller computed") refused by `run`, `sweep` and
//! `check` unless the scenario takes them as part of the true plant.

use crate::support::{code, expect_bad_input};
use std::path::Path;
use std::process::Command;

use crate::support::TempDir;

const BUILTIN: &str = include_str!("../models/two_link.xml");

/// The built-in model with `from` replaced by `to` (the edit must apply).
fn edited(from: &str, to: &str) -> String {
    let s = BUILTIN.replacen(from, to, 1);
    assert_ne!(s, BUILTIN, "edit {from:?} -> {to:?} did not apply");
    s
}

/// A team's own arm: m2 = 2 kg, l1 = 0.6 m, lc2 = 0.3 m, I2 = 0.2 kg m², damping 0.05 on both
/// joints, and the parameter file stating exactly that.
fn team_arm() -> (String, String) {
    let link2 = BUILTIN.find("<body name=\"link2\"").unwrap();
    let (head, tail) = BUILTIN.split_at(link2);
    let tail = tail.replacen("pos=\"0.5 0 0\"", "pos=\"0.6 0 0\"", 1).replacen(
        "<inertial pos=\"0.25 0 0\" mass=\"1.0\" diaginertia=\"0.25 0.25 0.25\"/>",
        "<inertial pos=\"0.3 0 0\" mass=\"2.0\" diaginertia=\"0.2 0.2 0.2\"/>",
        1,
    );
    let xml = format!("{head}{tail}").replace("type=\"hinge\"", "type=\"hinge\" damping=\"0.05\"");
    assert_eq!(xml.matches("damping=\"0.05\"").count(), 2);
    let params = "[nominal]\nm2 = 2.0\nl1 = 0.6\nlc2 = 0.3\nI2 = 0.2\ndamping = 0.05\n".to_string();
    (xml, params)
}

/// A model with other masses and lengths passes against a scenario stating them (exit 0) and
/// fails against Table I (exit 1), naming the parameters that differ; `--set nominal.KEY=V`
/// states them as well as a file does; a loose `--tol-*` makes the Table I comparison pass
/// only for the quantity it loosens.
#[test]
fn team_model_passes_against_its_parameters_and_fails_against_table_i() {
    let tmp = TempDir::new("team");
    let (xml, params) = team_arm();
    let model = tmp.file("arm.xml", &xml);
    let scenario = tmp.file("arm.toml", &params);
    let (c, out, err) = code(&["check", "--model", &model, "--scenario", &scenario, "--states", "300"]);
    assert_eq!(c, Some(0), "{out}{err}");
    assert!(out.contains("all within tolerance"), "{out}");

    let sets =
        ["nominal.m2=2", "nominal.l1=0.6", "nominal.lc2=0.3", "nominal.I2=0.2", "nominal.damping=0.05"];
    let mut args = vec!["check", "--model", &model, "--states", "300"];
    for s in &sets {
        args.extend(["--set", s]);
    }
    assert_eq!(code(&args).0, Some(0), "--set nominal.* states the same parameters");

    let (c, out, _) = code(&["check", "--model", &model, "--scenario", "nominal", "--states", "300"]);
    assert_eq!(c, Some(1), "{out}");
    for needle in ["OUT OF TOLERANCE", "m2 [kg]", "l1 [m]", "lc2 [m]", "damping q1"] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
    // Conventions hold: only the numbers fail.
    assert!(out.lines().any(|l| l.starts_with("conventions") && l.ends_with("ok")), "{out}");
}

/// `--set plant.m2=1.5` puts the payload into MuJoCo and into the analytic model alike: it
/// passes, which it could not if the override did not reach MuJoCo (the analytic side has it);
/// an override the analytic model cannot represent (dry friction) is one line, exit 2; bad
/// tolerances and `--states` are bad input.
#[test]
fn plant_overrides_reach_mujoco_and_frictionloss_is_refused_clearly() {
    let (c, out, err) = code(&["check", "--set", "plant.m2=1.5", "--states", "300"]);
    assert_eq!(c, Some(0), "{out}{err}");
    assert!(out.contains("plant.m2"), "{out}");
    // The override is real: the same payload on the analytic side alone fails.
    assert_eq!(code(&["check", "--set", "nominal.m2=1.5", "--states", "300"]).0, Some(1));
    let (c, _, _) =
        code(&["check", "--set", "plant.m2=1.5", "--set", "plant.armature=0.02", "--states", "300"]);
    assert_eq!(c, Some(0));
    expect_bad_input(&["check", "--set", "plant.frictionloss=0.1"], &["plant.frictionloss", "dry friction"]);
    expect_bad_input(&["check", "--tol-mass=-1"], &["--tol-mass"]);
    expect_bad_input(&["check", "--tolerance", "nan"], &["--tolerance"]);
    expect_bad_input(&["check", "--states", "0"], &["--states"]);
    expect_bad_input(&["check", "--states", "1000001"], &["--states"]);
    expect_bad_input(&["check", "--scenario", "no-such-scenario"], &["no-such-scenario"]);
}

/// The analytic engine refuses, in one line, what it cannot represent instead of ignoring it:
/// dry friction, the actuator opt-in, a model file.
#[test]
fn analytic_engine_refuses_what_it_cannot_represent() {
    let tmp = TempDir::new("analytic");
    let out = tmp.path("out");
    let out = out.to_str().unwrap();
    let base =
        ["run", "--set", "plant.engine=analytic", "--set", "duration=0.1", "--seeds", "1", "--out", out];
    for (set, key) in [
        ("plant.frictionloss=0.2", "plant.frictionloss"),
        ("plant.actuators=as-modelled", "plant.actuators"),
        ("plant.model=two_link_realistic", "plant.model"),
    ] {
        let mut args = base.to_vec();
        args.extend(["--set", set]);
        expect_bad_input(&args, &[key]);
    }
    expect_bad_input(
        &["run", "--scenario", "realistic", "--set", "plant.engine=analytic", "--out", out],
        &["plant."],
    );
    assert!(!Path::new(out).exists(), "bad input left an output folder");
}

/// The JUnit file of a failing check parses as XML: one `testsuite` with five `testcase`s
/// (conventions, mass_matrix, bias, qacc, trajectory), `failures` counting the failing ones,
/// and each failure message carrying the deviation, the tolerance and the unit. The JSON
/// report on stdout has the same cases and verdicts. No temporary file is left behind.
#[test]
fn junit_and_json_reports_of_a_failing_check_parse_with_the_expected_cases() {
    let tmp = TempDir::new("junit");
    let model = tmp.file(
        "m2.xml",
        &edited(
            "mass=\"1.0\" diaginertia=\"0.25 0.25 0.25\"/>\n        <geom name=\"link2_geom\"",
            "mass=\"1.2\" diaginertia=\"0.25 0.25 0.25\"/>\n        <geom name=\"link2_geom\"",
        ),
    );
    let junit = tmp.path("report.xml");
    let (c, stdout, err) = code(&[
        "check",
        "--model",
        &model,
        "--scenario",
        "nominal",
        "--states",
        "200",
        "--tol-bias",
        "1",
        "--junit",
        junit.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert_eq!(c, Some(1), "{stdout}{err}");
    let text = std::fs::read_to_string(&junit).expect("junit written");
    let doc = roxmltree::Document::parse(&text).expect("JUnit is well-formed XML");
    let suite = doc.root_element();
    assert_eq!(suite.tag_name().name(), "testsuite");
    let cases: Vec<_> = suite.children().filter(|n| n.has_tag_name("testcase")).collect();
    let names: Vec<&str> = cases.iter().map(|c| c.attribute("name").unwrap()).collect();
    assert_eq!(names, ["conventions", "mass_matrix", "bias", "qacc", "trajectory"]);
    assert_eq!(suite.attribute("tests"), Some("5"));
    let failing: Vec<&str> = cases
        .iter()
        .filter(|c| c.children().any(|n| n.has_tag_name("failure")))
        .map(|c| c.attribute("name").unwrap())
        .collect();
    // m2 = 1.2 changes D, G (the bias, here loosened to 1 N m: 0.2 kg · 9.81 · 0.25 m ≈ 0.5 N m
    // plus velocity terms can exceed it, so bias is not asserted either way), q̈ and the path.
    for must in ["mass_matrix", "qacc", "trajectory"] {
        assert!(failing.contains(&must), "{must} should fail: {failing:?}");
    }
    assert!(!failing.contains(&"conventions"));
    assert_eq!(suite.attribute("failures"), Some(failing.len().to_string().as_str()));
    let mass = cases[1].children().find(|n| n.has_tag_name("failure")).unwrap();
    let msg = mass.attribute("message").unwrap();
    assert!(msg.contains("kg m^2") && msg.contains("exceeds the tolerance 1.0e-9"), "{msg}");
    assert!(mass.text().unwrap_or_default().contains("m2 [kg]: model 1.2, analytic 1"), "{:?}", mass.text());
    assert!(!tmp.path(".report.xml.partial").exists());

    let json: serde_json::Value = serde_json::from_str(&stdout).expect("--format json is JSON");
    assert_eq!(json["ok"], false);
    let jcases = json["cases"].as_array().unwrap();
    let jnames: Vec<&str> = jcases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(jnames, names);
    for c in jcases {
        let name = c["name"].as_str().unwrap();
        assert_eq!(c["ok"].as_bool().unwrap(), !failing.contains(&name), "{name}");
    }
    assert_eq!(jcases[2]["tolerance"], 1.0);

    // A passing check writes a JUnit file without failures; an unwritable path is bad input.
    let (c, _, _) = code(&["check", "--states", "100", "--junit", junit.to_str().unwrap()]);
    assert_eq!(c, Some(0));
    let text = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().attribute("failures"), Some("0"));
    assert!(!doc.descendants().any(|n| n.has_tag_name("failure")));
    let bad = tmp.path("no/such/dir/report.xml");
    let err =
        expect_bad_input(&["check", "--states", "10", "--junit", bad.to_str().unwrap()], &["report.xml"]);
    assert!(!err.contains(".partial"), "the error names the temporary file, not --junit: {err}");
}

/// Each broken convention fails the `conventions` case (exit 1) with a message naming it.
#[test]
fn broken_conventions_are_named() {
    let tmp = TempDir::new("conv");
    let cases = [
        (
            "axis",
            edited("name=\"q1\" type=\"hinge\" axis=\"0 -1 0\"", "name=\"q1\" type=\"hinge\" axis=\"0 1 0\"")
                .replacen(
                    "name=\"q2\" type=\"hinge\" axis=\"0 -1 0\"",
                    "name=\"q2\" type=\"hinge\" axis=\"0 1 0\"",
                    1,
                ),
            "hinge axes",
        ),
        (
            "com",
            edited("<inertial pos=\"0.25 0 0\"", "<inertial pos=\"0.25 0.1 0\""),
            "centre of mass on the link's x axis",
        ),
        (
            "link2",
            edited("<body name=\"link2\" pos=\"0.5 0 0\"", "<body name=\"link2\" pos=\"0.5 0 0.1\""),
            "link 2 at (l1, 0, 0)",
        ),
        (
            "tilted",
            edited(
                "<body name=\"link1\" pos=\"0 0 0\"",
                "<body name=\"link1\" pos=\"0 0 0\" euler=\"0 0.3 0\"",
            ),
            "zero angle = horizontal",
        ),
        (
            "ref",
            edited("name=\"q2\" type=\"hinge\"", "name=\"q2\" type=\"hinge\" ref=\"0.2\""),
            "zero angle = horizontal",
        ),
        ("gravity", edited("gravity=\"0 0 -9.81\"", "gravity=\"0 0 -9.8\""), "gravity"),
        (
            "payload",
            edited(
                "</body>\n    </body>",
                "<body name=\"payload\" pos=\"0.5 0 0\"><inertial pos=\"0 0 0\" mass=\"0.3\" diaginertia=\"0.001 0.001 0.001\"/></body>\n      </body>\n    </body>",
            ),
            "two massive bodies",
        ),
    ];
    for (tag, xml, needle) in cases {
        let model = tmp.file(&format!("{tag}.xml"), &xml);
        let (c, out, err) = code(&[
            "check",
            "--model",
            &model,
            "--scenario",
            "nominal",
            "--states",
            "50",
            "--format",
            "json",
        ]);
        assert_eq!(c, Some(1), "{tag}: {out}{err}");
        let json: serde_json::Value = serde_json::from_str(&out).unwrap();
        let broken = json["cases"][0]["broken"].as_array().unwrap();
        assert!(
            broken.iter().any(|b| b.as_str().unwrap().starts_with(needle)),
            "{tag}: no broken convention {needle:?} in {broken:?}"
        );
    }
}

/// Actuators that make ctrl differ from the applied torque: a position servo, a gain-2
/// general actuator, a force-limited motor (the three that once fooled `run` and `sweep`),
/// and activation dynamics, a control range, a bias and a joint-level force limit (a plain
/// motor with a gear is a torque source: ctrl = τ / gear).
fn fooling_models() -> Vec<(&'static str, String, &'static str)> {
    let m2 = "<motor name=\"u2\" joint=\"q2\" gear=\"1\"/>";
    vec![
        (
            "position",
            BUILTIN.replacen(m2, "<position name=\"u2\" joint=\"q2\" kp=\"50\"/>", 1),
            "position servo",
        ),
        ("gain2", BUILTIN.replacen(m2, "<general name=\"u2\" joint=\"q2\" gainprm=\"2\"/>", 1), "gain 2"),
        (
            "forcerange",
            BUILTIN.replacen(m2, "<motor name=\"u2\" joint=\"q2\" forcerange=\"-3 3\"/>", 1),
            "forcerange",
        ),
        (
            "lag",
            BUILTIN.replacen(m2, "<general name=\"u2\" joint=\"q2\" dyntype=\"filter\" dynprm=\"0.01\"/>", 1),
            "activation dynamics",
        ),
        (
            "ctrlrange",
            BUILTIN.replacen(m2, "<motor name=\"u2\" joint=\"q2\" ctrlrange=\"-5 5\"/>", 1),
            "ctrlrange",
        ),
        (
            "bias",
            BUILTIN.replacen(
                m2,
                "<general name=\"u2\" joint=\"q2\" biastype=\"affine\" biasprm=\"0 0 -1\"/>",
                1,
            ),
            "velocity servo",
        ),
        (
            "jointlimit",
            BUILTIN.replacen(
                "name=\"q2\" type=\"hinge\"",
                "name=\"q2\" type=\"hinge\" actuatorfrcrange=\"-4 4\"",
                1,
            ),
            "actuatorfrcrange",
        ),
    ]
}

/// Every fooling actuator is refused by `run` (one line naming actuator `u2` and the problem,
/// exit 2, no output folder), by `sweep` and by `check`; with `plant.actuators = "as-modelled"`
/// `run` accepts it, except a position or velocity servo (it takes positions, not torques),
/// which is refused even then, naming `bypass`, and runs with `plant.actuators = "bypass"`.
#[test]
fn fooling_actuators_are_refused_unless_the_scenario_opts_in() {
    let tmp = TempDir::new("fool");
    for (tag, xml, needle) in fooling_models() {
        assert_ne!(xml, BUILTIN, "{tag}: edit did not apply");
        let model = tmp.file(&format!("{tag}.xml"), &xml);
        let out = tmp.path(&format!("out-{tag}"));
        let out = out.to_str().unwrap();
        let set_model = format!("plant.model={model}");
        let run = [
            "run",
            "--set",
            &set_model,
            "--set",
            "duration=0.2",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
            "--out",
            out,
        ];
        let servo = needle.ends_with("servo");
        let way_out = if servo { "bypass" } else { "as-modelled" };
        expect_bad_input(&run, &["actuator `u2`", needle, way_out]);
        assert!(!Path::new(out).exists(), "{tag}: refused run left {out}");
        let mut opted = run.to_vec();
        opted.extend(["--set", "plant.actuators=as-modelled"]);
        if servo {
            expect_bad_input(&opted, &["actuator `u2`", needle, "bypass"]);
            opted.pop();
            opted.push("plant.actuators=bypass");
        }
        let (c, stdout, err) = code(&opted);
        assert_eq!(c, Some(0), "{tag}: opt-in refused: {err}");
        // Accepted: it runs (a position servo fed torques may well diverge: a result, not an error).
        assert!(
            stdout.contains("results in") && Path::new(out).join("summary.csv").is_file(),
            "{tag}: {stdout}"
        );
        if tag == "position" || tag == "forcerange" {
            let sweep_out = format!("{out}-sweep");
            expect_bad_input(
                &[
                    "sweep",
                    "--set",
                    &set_model,
                    "--set",
                    "duration=0.2",
                    "--seeds",
                    "1",
                    "--grid",
                    "plant.m2=1,1.5",
                    "--out",
                    &sweep_out,
                ],
                &["actuator `u2`", needle],
            );
            expect_bad_input(&["check", "--model", &model], &["actuator `u2`", needle]);
        }
    }
}

/// Joints must be hinges about parallel axes in a serial chain: a tilted second axis is
/// refused by `run` with one line naming the joint.
#[test]
fn non_parallel_joint_axes_are_refused() {
    let tmp = TempDir::new("axes");
    let xml =
        edited("name=\"q2\" type=\"hinge\" axis=\"0 -1 0\"", "name=\"q2\" type=\"hinge\" axis=\"0 -1 0.2\"");
    let model = tmp.file("tilted.xml", &xml);
    let set_model = format!("plant.model={model}");
    let out = tmp.path("out");
    expect_bad_input(
        &["run", "--set", &set_model, "--out", out.to_str().unwrap()],
        &["joint `q2`", "parallel"],
    );
}

/// The realistic preset runs from any folder (its model is built in), its traces show the
/// applied torque lagging and saturating at ±20 N m while `u` is the commanded torque, and
/// `check` on it (`--scenario realistic`) reports it out of tolerance with its unmodelled
/// features named, while `check --model two_link_realistic` without the opt-in is refused.
#[test]
fn realistic_preset_runs_anywhere_and_traces_the_applied_torque() {
    let tmp = TempDir::new("realistic");
    let out = tmp.path("out");
    let r = Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
        .current_dir(&tmp.0)
        .args([
            "run",
            "--scenario",
            "realistic",
            "--set",
            "duration=0.5",
            "--seeds",
            "1",
            "--estimator",
            "ekf",
        ])
        .args(["--traces", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let trace = std::fs::read_to_string(out.join("traces/ekf_seed0.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (u1, a1) = (col("u1"), col("u1_applied"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // First period: the motor has lagged behind the command (10 ms time constant, 5 ms period).
    assert!(rows[0][a1].abs() < rows[0][u1].abs() * 0.5, "no lag: u {} applied {}", rows[0][u1], rows[0][a1]);
    assert!(rows.iter().all(|r| r[a1].abs() <= 20.0 + 1e-12 && r[col("u2_applied")].abs() <= 20.0 + 1e-12));
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"two_link_realistic\"") && manifest.contains("as-modelled"), "{manifest}");

    let (c, stdout, err) = code(&["check", "--scenario", "realistic", "--states", "200"]);
    assert_eq!(c, Some(1), "{stdout}{err}");
    for needle in ["frictionloss q1", "armature q1", "activation dynamics", "force limited", "limits [-3, 3]"]
    {
        assert!(stdout.contains(needle), "{needle}: {stdout}");
    }
    expect_bad_input(&["check", "--model", "two_link_realistic"], &["actuator `u1`", "as-modelled"]);
    let (c, _, _) = code(&[
        "check",
        "--model",
        "two_link_realistic",
        "--set",
        "plant.actuators=as-modelled",
        "--states",
        "50",
    ]);
    assert_eq!(c, Some(1));
}
