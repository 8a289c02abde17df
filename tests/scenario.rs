//! Scenario tests (docs/scenarios.md, docs/outputs.md): the presets say what they claim, every documented `--set` key
//! is accepted and lands where it should, unknown keys are named, and `--grid` splits on the
//! right commas.

// Exact float comparison is meant here: a value parsed from the text `1.5` must be exactly 1.5.
#![allow(clippy::float_cmp)]

use crate::support::crate_file;
use arekf_bench::Error;
use arekf_bench::estimator::{
    ArekfConfig, ArekfVariant, DekfConfig, Discretization, DmekfConfig, HuberConfig, IaeConfig, ImmConfig,
    ImmModeKind, MeasureMode, SageHusaConfig, StfConfig, SwitchTest, Tuning, UkfConfig, VbakfConfig,
    VbrConfig,
};
use arekf_bench::plant::{ActuatorPolicy, Integrator};
use arekf_bench::scenario::DisturbanceKind;
use arekf_bench::scenario::{Engine, Grid, GridAxis, PerJointN, Scenario, ScenarioSource, Variance};
use arekf_bench::scenario::{Feedback, ReferenceKind, Switching};
use arekf_bench::testing::runner::Plan;

/// Resolves preset or file `name` with `sets` applied.
fn resolve(name: &str, sets: &[&str]) -> arekf_bench::Result<Scenario> {
    let mut src = ScenarioSource::load(name)?;
    for s in sets {
        src.set(s)?;
    }
    src.resolve(&arekf_bench::estimator::Registry::new())
}

/// Estimator `name`'s resolved tuning in `s`.
fn tuned<T: Tuning>(s: &Scenario, name: &str) -> T {
    s.estimator.tuning_of(name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `scenarios/paper.toml` only restates the built-in defaults: resolved from the file or from
/// the embedded preset, it is exactly an empty scenario resolved (docs/scenarios.md),
/// description aside — the file describes itself, the default has no description; and that is
/// `Scenario::default()` with every tuned estimator's default table of the registry filled in.
#[test]
fn paper_preset_resolves_to_the_default_scenario() {
    let registry = arekf_bench::estimator::Registry::new();
    let empty = ScenarioSource::default().resolve(&registry).expect("an empty scenario resolves");
    for source in [crate_file("scenarios/paper.toml"), "paper".to_string()] {
        let mut sc = resolve(&source, &[]).expect("paper resolves");
        assert!(!sc.description.is_empty(), "{source}: the preset describes itself");
        sc.description.clear();
        assert_eq!(sc, empty, "{source}");
    }
    let mut bare = empty.clone();
    bare.estimator.tuning.clear();
    assert_eq!(bare, Scenario::default());
    let tuned: Vec<&str> =
        registry.entries().iter().filter(|e| !e.keys().is_empty()).map(|e| e.name()).collect();
    assert_eq!(empty.estimator.tuning.keys().map(String::as_str).collect::<Vec<_>>(), {
        let mut t = tuned.clone();
        t.sort_unstable();
        t
    });
    // And the default is the paper's setup.
    let d = Scenario::default();
    assert_eq!((d.plant.m2, d.plant.payload), (None, Some(0.5)));
    assert_eq!(d.nominal.m2, 1.0);
    assert_eq!(d.disturbance.kind, DisturbanceKind::Constant);
    assert_eq!(d.disturbance.torque, [1.0, 0.5]);
    assert_eq!(d.noise.process_filter, Variance::Scalar(1e-9));
    assert_eq!(d.noise.measurement_filter, Variance::Scalar(1e-1));
    assert_eq!((d.duration, d.ts), (10.0, 0.005));
}

/// The `nominal` preset is the consistency case of docs/scenarios.md: true m2 = 1.0 (Table I plant, so
/// plant = nominal model), no disturbance, and filters told the true noise
/// (Q = Q_true = 1e-5 I4, R = R_true = 1e-3 I4).
#[test]
fn nominal_preset_has_table_i_plant_no_disturbance_and_true_filter_noise() {
    let sc = resolve("nominal", &[]).expect("nominal resolves");
    assert_eq!(sc.name, "nominal");
    assert_eq!((sc.plant.m2, sc.plant.payload), (None, Some(0.0)));
    assert_eq!(sc.nominal.m2, 1.0);
    assert_eq!(sc.disturbance.kind, DisturbanceKind::None);
    assert_eq!(sc.noise.process_filter.diag(), sc.noise.process_true.diag());
    assert_eq!(sc.noise.measurement_filter.diag(), sc.noise.measurement_true.diag());
    assert_eq!(sc.noise.process_true, Variance::Scalar(1e-5));
    assert_eq!(sc.noise.measurement_true, Variance::Scalar(1e-3));
}

/// The keys of the first markdown table after `heading` in `doc`: a row is `| section | keys |`,
/// the section `top level` or `` `name` ``, the keys the backquoted words outside parentheses
/// and brackets (inside them are the allowed values and ranges).
fn documented_keys(doc: &str, heading: &str) -> Vec<String> {
    let text = std::fs::read_to_string(crate_file(doc)).unwrap_or_else(|e| panic!("{doc}: {e}"));
    let after = text.split_once(heading).unwrap_or_else(|| panic!("{doc}: no `{heading}`")).1;
    let mut keys = Vec::new();
    for line in after.lines().skip_while(|l| !l.starts_with('|')).take_while(|l| l.starts_with('|')) {
        let line = line.replace("\\|", "¦");
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let [section, list] = cells[..] else { panic!("{doc}: row `{line}` has not 2 cells") };
        if section == "section" || section.starts_with("---") {
            continue;
        }
        let prefix =
            if section == "top level" { String::new() } else { format!("{}.", section.trim_matches('`')) };
        let (mut depth, mut word, mut in_word) = (0, String::new(), false);
        for c in list.chars() {
            match c {
                '`' if depth == 0 && in_word => {
                    keys.push(format!("{prefix}{word}"));
                    word.clear();
                    in_word = false;
                }
                '`' if depth == 0 => in_word = true,
                // Intervals mix brackets — `(0, 1e4]` — so any opener and closer count.
                '(' | '[' if !in_word => depth += 1,
                ')' | ']' if !in_word => depth -= 1,
                _ if in_word => word.push(c),
                _ => {}
            }
        }
    }
    assert!(keys.len() > 50, "{doc}: parsed only {} keys: {keys:?}", keys.len());
    keys
}

/// Every key docs/scenarios.md lists (parsed from its table, so that a newly documented key
/// without a case here fails this test) is accepted by `--set`, validates, lands in the field
/// it names and changes the scenario. `base` is
/// the one key that only a file can give (it is resolved while loading): it is checked with a
/// file, and `--set base=…` must be refused.
#[test]
fn every_documented_key_is_accepted_by_set_and_lands_in_its_field() {
    type Check = fn(&Scenario) -> bool;
    let model = std::path::absolute("models/two_link.xml").expect("absolute path");
    #[rustfmt::skip]
    let table: &[(&str, Check)] = &[
        ("name=other", |s| s.name == "other"),
        ("description=\"a test\"", |s| s.description == "a test"),
        ("duration=2", |s| s.duration == 2.0),
        ("ts=0.01", |s| s.ts == 0.01),
        ("plant.engine=analytic", |s| s.plant.engine == Engine::Analytic),
        ("plant.model=models/two_link.xml", |s| {
            s.plant.model.as_deref() == Some(std::path::absolute("models/two_link.xml").unwrap().as_path())
        }),
        ("plant.actuators=as-modelled", |s| s.plant.actuators == ActuatorPolicy::AsModelled),
        ("plant.timestep=0.0005", |s| s.plant.timestep == Some(0.0005)),
        ("plant.integrator=euler", |s| s.plant.integrator == Some(Integrator::Euler)),
        ("plant.initial_state=[0.1, -0.2, 0.3, 0]", |s| s.plant.initial_state == [0.1, -0.2, 0.3, 0.0]),
        ("plant.m1=1.2", |s| s.plant.m1 == Some(1.2)),
        ("plant.m2=2.5", |s| s.plant.m2 == Some(2.5)),
        ("plant.I1=0.3", |s| s.plant.i1 == Some(0.3)),
        ("plant.I2=0.2", |s| s.plant.i2 == Some(0.2)),
        ("plant.lc1=0.2", |s| s.plant.lc1 == Some(0.2)),
        ("plant.lc2=0.3", |s| s.plant.lc2 == Some(0.3)),
        ("plant.damping=0.1", |s| s.plant.damping == Some(0.1.into())),
        ("plant.frictionloss=0.05", |s| s.plant.frictionloss == Some(0.05.into())),
        ("plant.armature=0.01", |s| s.plant.armature == Some(0.01.into())),
        ("nominal.m1=1.1", |s| s.nominal.m1 == 1.1),
        ("nominal.m2=1.5", |s| s.nominal.m2 == 1.5),
        ("nominal.I1=0.3", |s| s.nominal.i1 == 0.3),
        ("nominal.I2=0.2", |s| s.nominal.i2 == 0.2),
        ("nominal.l1=1.1", |s| s.nominal.l1 == 1.1),
        ("nominal.lc1=0.2", |s| s.nominal.lc1 == 0.2),
        ("nominal.lc2=0.3", |s| s.nominal.lc2 == 0.3),
        ("nominal.damping=0.1", |s| s.nominal.damping == 0.1),
        // The analytic model has no dry friction: 0 is the only value it accepts.
        ("nominal.frictionloss=0", |s| s.nominal.frictionloss == 0.0),
        ("nominal.armature=0.01", |s| s.nominal.armature == 0.01),
        ("nominal.lc1_perp=0.01", |s| s.nominal.lc1_perp == 0.01),
        ("nominal.lc2_perp=-0.02", |s| s.nominal.lc2_perp == -0.02),
        ("nominal.g=0", |s| s.nominal.g == 0.0),
        ("nominal.gravity_angle=-1.2", |s| s.nominal.gravity_angle == -1.2),
        ("nominal.offset=[0.1,-0.4]", |s| s.nominal.offset == [0.1, -0.4]),
        ("nominal.sign=[1,-1]", |s| s.nominal.sign == [1.0, -1.0]),
        // The built-in model's extracted arm is Table I: the nominal stays Table I's.
        ("nominal.from_model=true", |s| s.nominal.from_model && s.nominal.params() == arekf_bench::ArmParams::table_i()),
        ("noise.process_true=2e-5", |s| s.noise.process_true.diag() == Variance::Scalar(2e-5).diag()),
        ("noise.measurement_true=[1e-3, 1e-3, 2e-3, 2e-3]", |s| {
            s.noise.measurement_true == Variance::Diagonal([1e-3, 1e-3, 2e-3, 2e-3])
        }),
        ("noise.process_filter=1e-6", |s| s.noise.process_filter == Variance::Scalar(1e-6)),
        ("noise.measurement_filter=[0.1, 0.1, 0.2, 0.2]", |s| {
            s.noise.measurement_filter == Variance::Diagonal([0.1, 0.1, 0.2, 0.2])
        }),
        ("sensor.measure=position", |s| s.sensor.measure == MeasureMode::Position),
        ("sensor.outlier_probability=0.05", |s| s.sensor.outlier_probability == 0.05),
        ("sensor.outlier_size=0.5", |s| s.sensor.outlier_size == 0.5),
        ("sensor.dropout_probability=0.2", |s| s.sensor.dropout_probability == 0.2),
        ("sensor.quantization=0.001", |s| s.sensor.quantization == 0.001),
        ("disturbance.kind=none", |s| s.disturbance.kind == DisturbanceKind::None),
        ("disturbance.torque=[2, 1]", |s| s.disturbance.torque == [2.0, 1.0]),
        ("disturbance.t0=1.5", |s| s.disturbance.t0 == 1.5),
        ("disturbance.amplitude=[2, 1]", |s| s.disturbance.amplitude == [2.0, 1.0]),
        ("disturbance.frequency_hz=2", |s| s.disturbance.frequency_hz == 2.0),
        ("disturbance.bound=[2, 1]", |s| s.disturbance.bound == [2.0, 1.0]),
        ("disturbance.bandwidth=3", |s| s.disturbance.bandwidth == 3.0),
        ("reference.kind=constant", |s| s.reference.kind == ReferenceKind::Constant),
        ("reference.amplitude=[0.5, 0.25]", |s| s.reference.amplitude == [0.5, 0.25]),
        ("reference.frequency=[2, 3]", |s| s.reference.frequency == [2.0, 3.0]),
        ("reference.phase=[0.1, 0]", |s| s.reference.phase == [0.1, 0.0]),
        ("reference.setpoint=[0.1, 0.2]", |s| s.reference.setpoint == [0.1, 0.2]),
        ("controller.kd=12", |s| s.controller.kd == 12.0),
        ("controller.lambda=4", |s| s.controller.lambda == 4.0),
        ("controller.switching=sign", |s| s.controller.switching == Switching::Sign),
        ("controller.boundary=0.1", |s| s.controller.boundary == 0.1),
        ("controller.torque_limit=20", |s| s.controller.torque_limit == Some(20.0)),
        ("controller.feedback=truth", |s| s.controller.feedback == Feedback::Truth),
        ("estimator.discretization=rk4", |s| s.estimator.discretization == Discretization::Rk4),
        ("estimator.discretization=semi-implicit", |s| {
            s.estimator.discretization == Discretization::SemiImplicit
        }),
        ("estimator.x0_error=[0.1, 0, 0, 0]", |s| s.estimator.x0_error == [0.1, 0.0, 0.0, 0.0]),
        ("estimator.p0=1e-3", |s| s.estimator.p0 == Variance::Scalar(1e-3)),
        ("estimator.arekf.rho=0.9", |s| tuned::<ArekfConfig>(s, "arekf").rho == 0.9),
        ("estimator.arekf.alpha=0.8", |s| tuned::<ArekfConfig>(s, "arekf").alpha == 0.8),
        ("estimator.arekf.lambda=0.5", |s| tuned::<ArekfConfig>(s, "arekf").lambda == 0.5),
        ("estimator.arekf.gamma=0.01", |s| tuned::<ArekfConfig>(s, "arekf").gamma == 0.01),
        ("estimator.arekf.variant=hinf", |s| tuned::<ArekfConfig>(s, "arekf").variant == ArekfVariant::Hinf),
        ("estimator.arekf.variant=literal", |s| tuned::<ArekfConfig>(s, "arekf").variant == ArekfVariant::Literal),
        ("estimator.arekf.test=eig", |s| tuned::<ArekfConfig>(s, "arekf").test == SwitchTest::Eig),
        ("estimator.ukf.alpha=0.5", |s| tuned::<UkfConfig>(s, "ukf").alpha == 0.5),
        ("estimator.ukf.beta=1", |s| tuned::<UkfConfig>(s, "ukf").beta == 1.0),
        ("estimator.ukf.kappa=1", |s| tuned::<UkfConfig>(s, "ukf").kappa == 1.0),
        ("estimator.huber.c=2", |s| tuned::<HuberConfig>(s, "huber").c == 2.0),
        ("estimator.huber.iterations=3", |s| tuned::<HuberConfig>(s, "huber").iterations == 3),
        ("estimator.sagehusa.b=0.9", |s| tuned::<SageHusaConfig>(s, "sagehusa").b == 0.9),
        ("estimator.stf.rho=0.9", |s| tuned::<StfConfig>(s, "stf").rho == 0.9),
        ("estimator.stf.beta=2", |s| tuned::<StfConfig>(s, "stf").beta == 2.0),
        ("estimator.stf.lambda_max=100", |s| tuned::<StfConfig>(s, "stf").lambda_max == 100.0),
        ("estimator.vbakf.tau=4", |s| tuned::<VbakfConfig>(s, "vbakf").tau == 4.0),
        ("estimator.vbakf.rho=0.9", |s| tuned::<VbakfConfig>(s, "vbakf").rho == 0.9),
        ("estimator.vbakf.iterations=5", |s| tuned::<VbakfConfig>(s, "vbakf").iterations == 5),
        ("estimator.vbr.rho=0.9", |s| tuned::<VbrConfig>(s, "vbr").rho == 0.9),
        ("estimator.vbr.iterations=5", |s| tuned::<VbrConfig>(s, "vbr").iterations == 5),
        ("estimator.vbr.alpha0=2", |s| tuned::<VbrConfig>(s, "vbr").alpha0 == 2.0),
        ("estimator.imm.m2=[1.0,3.0]", |s| tuned::<ImmConfig>(s, "imm").m2.as_slice() == [1.0, 3.0]),
        ("estimator.imm.p_stay=0.9", |s| tuned::<ImmConfig>(s, "imm").p_stay == 0.9),
        ("estimator.imm.mode=ukf", |s| tuned::<ImmConfig>(s, "imm").mode == ImmModeKind::Ukf),
        ("estimator.dekf.p_d0=2", |s| tuned::<DekfConfig>(s, "dekf").p_d0 == 2.0),
        ("estimator.dekf.q_d=1e-3", |s| tuned::<DekfConfig>(s, "dekf").q_d == 1e-3),
        ("estimator.dmekf.p_d0=2", |s| tuned::<DmekfConfig>(s, "dmekf").p_d0 == 2.0),
        ("estimator.dmekf.q_d=1e-3", |s| tuned::<DmekfConfig>(s, "dmekf").q_d == 1e-3),
        ("estimator.dmekf.m2_0=1.2", |s| tuned::<DmekfConfig>(s, "dmekf").m2_0 == 1.2),
        ("estimator.dmekf.p_m0=0.5", |s| tuned::<DmekfConfig>(s, "dmekf").p_m0 == 0.5),
        ("estimator.dmekf.q_m=1e-5", |s| tuned::<DmekfConfig>(s, "dmekf").q_m == 1e-5),
        ("estimator.dmekf.m2_min=0.1", |s| tuned::<DmekfConfig>(s, "dmekf").m2_min == 0.1),
        ("estimator.dmekf.m2_max=5", |s| tuned::<DmekfConfig>(s, "dmekf").m2_max == 5.0),
        ("estimator.iae.window=20", |s| tuned::<IaeConfig>(s, "iae").window == 20),
        ("estimator.iae.adapt_r=false", |s| !tuned::<IaeConfig>(s, "iae").adapt_r),
        ("estimator.iae.adapt_q=false", |s| !tuned::<IaeConfig>(s, "iae").adapt_q),
        ("metrics.t_settle=1", |s| s.metrics.t_settle == 1.0),
        ("metrics.divergence_threshold=1", |s| s.metrics.divergence_threshold == 1.0),
        ("nominal.model=\"panda\"", |s| s.nominal.model.as_deref() == Some(std::path::Path::new("panda"))),
        ("nominal.payload=1.5", |s| s.nominal.payload == Some(1.5)),
        ("joints.amplitude=0.2", |s| s.joints.amplitude == Some(PerJointN::All(0.2))),
        ("joints.frequency=[1.0,2.0]", |s| s.joints.frequency == Some(PerJointN::Each(vec![1.0, 2.0]))),
        ("joints.phase=0.5", |s| s.joints.phase == Some(PerJointN::All(0.5))),
        ("joints.disturbance=[0.5,0.0]", |s| s.joints.disturbance == Some(PerJointN::Each(vec![0.5, 0.0]))),
        ("joints.added_damping=0.5", |s| s.joints.added_damping == Some(PerJointN::All(0.5))),
        ("joints.added_frictionloss=[0.3,0.1]", |s| {
            s.joints.added_frictionloss == Some(PerJointN::Each(vec![0.3, 0.1]))
        }),
        ("joints.kd=12", |s| s.joints.kd == Some(PerJointN::All(12.0))),
        ("joints.lambda=4", |s| s.joints.lambda == Some(PerJointN::All(4.0))),
        ("joints.process_true=1e-8", |s| s.joints.process_true == Some(PerJointN::All(1e-8))),
        ("joints.measurement_true=1e-6", |s| s.joints.measurement_true == Some(PerJointN::All(1e-6))),
        ("joints.process_filter=1e-7", |s| s.joints.process_filter == Some(PerJointN::All(1e-7))),
        ("joints.measurement_filter=1e-5", |s| s.joints.measurement_filter == Some(PerJointN::All(1e-5))),
        ("replay.columns={ y1 = { column = \"enc1\", scale = 0.5 } }", |s| {
            s.replay.columns.get("y1").is_some_and(|c| c.column == "enc1" && c.scale == 0.5)
        }),
    ];
    // Keys only a scenario file can give.
    let file_only = ["base"];

    let documented = documented_keys("docs/scenarios.md", "## Keys, units and ranges");
    let tested: std::collections::BTreeSet<&str> =
        table.iter().map(|(a, _)| a.split_once('=').expect("KEY=VALUE").0).chain(file_only).collect();
    let listed: std::collections::BTreeSet<&str> = documented.iter().map(String::as_str).collect();
    assert_eq!(documented.len(), listed.len(), "docs/scenarios.md lists a key twice: {documented:?}");
    let untested: Vec<_> = listed.difference(&tested).collect();
    let undocumented: Vec<_> = tested.difference(&listed).collect();
    assert!(untested.is_empty(), "documented keys without a case here: {untested:?}");
    assert!(undocumented.is_empty(), "cases for keys docs/scenarios.md does not list: {undocumented:?}");
    let paper = resolve("paper", &[]).expect("paper");
    for (assignment, check) in table {
        let sc = resolve("paper", &[assignment]).unwrap_or_else(|e| panic!("--set {assignment}: {e}"));
        assert!(check(&sc), "--set {assignment} did not land in its field");
        // (0 is the only allowed nominal.frictionloss, and already the default.)
        if *assignment != "nominal.frictionloss=0" {
            assert_ne!(sc, paper, "--set {assignment} changed nothing");
        }
        // The whole plan (timing, model) accepts it too, but for a nominal g other than the
        // model's gravity, which `run` refuses naming the gravity convention (the nominal model
        // would not be the file's arm in Table I's frames; `nominal.from_model` takes the file's).
        let src = ScenarioSource::load("paper").expect("paper");
        let plan = Plan::new(
            &arekf_bench::estimator::Registry::new(),
            &src,
            &[assignment.to_string()],
            Grid::default(),
            vec!["ekf".into()],
            vec![0],
        );
        if *assignment == "nominal.g=0" {
            let e = plan.expect_err("nominal.g = 0 against the built-in model's gravity").to_string();
            assert!(e.contains("gravity"), "{e}");
        } else if ["nominal.model", "nominal.payload", "joints."].iter().any(|k| assignment.starts_with(k)) {
            // Keys of arms with n joints: the two-link plan refuses them rather than ignore them.
            let e = plan.expect_err("a key of arms with n joints on the two-link arm").to_string();
            assert!(e.contains("n joints only"), "{e}");
        } else {
            plan.unwrap_or_else(|e| panic!("plan with --set {assignment}: {e}"));
        }
    }
    assert_eq!(
        resolve("paper", &["plant.model=models/two_link.xml"]).expect("model").plant.model,
        Some(model)
    );

    // `base`: a file starting from `nominal` is `nominal` but for what it changes; `--set base`
    // is refused with the key named.
    let dir = std::env::temp_dir().join(format!("arekf-knobs-base-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("based.toml");
    std::fs::write(&file, "base = \"nominal\"\nname = \"based\"\n[plant]\nm2 = 2.5\n").expect("write");
    let based = resolve(file.to_str().expect("utf-8 path"), &[]).expect("a file with base");
    let mut want = resolve("nominal", &["name=based", "plant.m2=2.5"]).expect("nominal");
    want.description.clone_from(&based.description);
    assert_eq!(based, want, "base = \"nominal\" is nominal with the file's changes");
    let err = resolve("paper", &["base=nominal"]).expect_err("--set base");
    assert!(err.to_string().contains("base"), "{err}");
    std::fs::remove_dir_all(&dir).expect("clean up");
}

/// An unknown key is an error that names the full dotted key, at any depth.
#[test]
fn unknown_key_error_names_the_key() {
    for key in ["plant.m3", "m3", "estimator.arekf.zeta", "controller.gain"] {
        let err = resolve("paper", &[&format!("{key}=1")]).expect_err(key);
        assert!(matches!(err, Error::Scenario { .. }), "{key}: {err:?}");
        let text = err.to_string();
        assert!(text.contains(&format!("`{key}`")), "{key}: error does not name it: {text}");
        assert!(!text.contains('\n'), "one line: {text}");
    }
}

/// The payload keys of `dmekf` and `imm` not given follow the nominal model's link-2 mass
/// (docs/estimators.md): at Table I's 1 kg they are the documented defaults; a nominal
/// m2 = 2 kg moves m2_0, the clamp and the bank with it; a key the scenario gives is kept, and
/// a given clamp that the followed m2_0 falls outside of is an error naming the key.
#[test]
fn payload_keys_not_given_follow_the_nominal_mass() {
    let table_i = resolve("nominal", &[]).unwrap();
    assert_eq!(tuned::<DmekfConfig>(&table_i, "dmekf"), DmekfConfig::default());
    assert_eq!(tuned::<ImmConfig>(&table_i, "imm"), ImmConfig::default());
    let d = DmekfConfig::default();
    assert_eq!((d.m2_0, d.m2_min, d.m2_max), (1.0, 0.05, 10.0));
    assert_eq!(ImmConfig::default().m2.as_slice(), [1.0, 1.5, 2.0]);

    let heavy = resolve("nominal", &["nominal.m2=2.0"]).unwrap();
    let d: DmekfConfig = tuned(&heavy, "dmekf");
    assert_eq!((d.m2_0, d.m2_min, d.m2_max), (2.0, 0.1, 11.0));
    assert_eq!(tuned::<ImmConfig>(&heavy, "imm").m2.as_slice(), [2.0, 2.5, 3.0]);

    let given =
        resolve("nominal", &["nominal.m2=2.0", "estimator.dmekf.m2_0=1.5", "estimator.imm.m2=[1.0, 3.0]"])
            .unwrap();
    let d: DmekfConfig = tuned(&given, "dmekf");
    assert_eq!((d.m2_0, d.m2_min, d.m2_max), (1.5, 0.1, 11.0));
    assert_eq!(tuned::<ImmConfig>(&given, "imm").m2.as_slice(), [1.0, 3.0]);

    let err = resolve("nominal", &["nominal.m2=2.0", "estimator.dmekf.m2_max=1.5"]).unwrap_err();
    assert!(
        err.to_string().contains("`estimator.dmekf.m2_max`: 1.5 kg leaves out the nominal mass 2 kg"),
        "{err}"
    );
    // A clamp given without m2_0 is checked against the m2_0 that follows the nominal mass.
    let d: DmekfConfig =
        tuned(&resolve("nominal", &["nominal.m2=2.0", "estimator.dmekf.m2_min=1.5"]).unwrap(), "dmekf");
    assert_eq!((d.m2_0, d.m2_min, d.m2_max), (2.0, 1.5, 11.0));
    let err = resolve("nominal", &["estimator.dmekf.m2_min=1.5"]).unwrap_err();
    assert!(
        err.to_string().contains("`estimator.dmekf.m2_min`: 1.5 kg leaves out the nominal mass 1 kg"),
        "{err}"
    );
}

/// `--grid` splits values on commas outside brackets, so list values survive
/// (`disturbance.torque=[1,0.5],[2,1]` is two cells), and each cell resolves to its value.
#[test]
fn grid_values_in_brackets_keep_their_commas() {
    let axis = GridAxis::parse("disturbance.torque=[1,0.5],[2,1]").expect("parses");
    assert_eq!(axis.key, "disturbance.torque");
    assert_eq!(axis.values, vec!["[1,0.5]".to_string(), "[2,1]".to_string()]);

    let masses = GridAxis::parse("plant.m2=1, 1.5,2").expect("parses");
    assert_eq!(masses.values, vec!["1", "1.5", "2"]);

    let grid = Grid { axes: vec![axis, masses] };
    assert_eq!(grid.len(), 6);
    assert_eq!(grid.label(4), "disturbance.torque=[2,1];plant.m2=1.5");
    let src = ScenarioSource::load("paper").expect("paper");
    let plan = Plan::new(
        &arekf_bench::estimator::Registry::new(),
        &src,
        &["duration=1".into()],
        grid,
        vec!["ekf".into()],
        vec![0],
    )
    .expect("plan");
    let cells: Vec<([f64; 2], Option<f64>)> =
        plan.cells.iter().map(|c| (c.scenario.disturbance.torque, c.scenario.plant.m2)).collect();
    assert_eq!(
        cells,
        vec![
            ([1.0, 0.5], Some(1.0)),
            ([1.0, 0.5], Some(1.5)),
            ([1.0, 0.5], Some(2.0)),
            ([2.0, 1.0], Some(1.0)),
            ([2.0, 1.0], Some(1.5)),
            ([2.0, 1.0], Some(2.0)),
        ]
    );

    for bad in ["plant.m2", "plant.m2=", "plant.m2=1,,2"] {
        assert!(GridAxis::parse(bad).is_err(), "`{bad}` should not parse");
    }
}

/// A Rust user's estimator reads its own `[estimator.<name>]` table through its own tuning type:
/// defaults when the scenario has none, the given values otherwise (recorded in the resolved
/// scenario, hence the manifest); an unknown key is one line naming it and the estimator's keys;
/// a range error is the tuning type's. The suite's default list never holds it.
#[test]
fn registered_estimator_reads_its_own_tuning_table() {
    use arekf_bench::estimator::{EstimatorConfig, Registry};
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Gains {
        alpha: f64,
        beta: f64,
    }
    impl Default for Gains {
        fn default() -> Self {
            Self { alpha: 0.5, beta: 0.1 }
        }
    }
    impl Tuning for Gains {
        fn validate(&self) -> arekf_bench::Result<()> {
            if self.alpha > 0.0 {
                Ok(())
            } else {
                Err(arekf_bench::Error::scenario(
                    "estimator.gains.alpha",
                    format!("{} is not > 0", self.alpha),
                ))
            }
        }
    }
    let mut registry = Registry::new();
    registry
        .register::<Gains>("gains", "a test filter", |cfg: &EstimatorConfig, t: &Gains| {
            assert!(t.alpha > 0.0);
            Box::new(arekf_bench::estimator::Raw::new(cfg.process.ts))
        })
        .expect("a new name");
    assert!(
        registry
            .register::<Gains>("ekf", "taken", |c, _| Box::new(arekf_bench::estimator::Raw::new(
                c.process.ts
            )))
            .is_err()
    );
    assert!(
        registry
            .register::<Gains>("plugin", "a section key", |c, _| Box::new(arekf_bench::estimator::Raw::new(
                c.process.ts
            )))
            .is_err()
    );
    let resolve = |sets: &[&str]| {
        let mut src = ScenarioSource::load("paper").expect("paper");
        for s in sets {
            src.set(s).expect("set");
        }
        src.resolve(&registry)
    };
    let sc = resolve(&[]).expect("defaults");
    assert_eq!(sc.estimator.tuning_of::<Gains>("gains").unwrap(), Gains::default());
    let sc = resolve(&["estimator.gains.alpha=0.25"]).expect("given");
    assert_eq!(sc.estimator.tuning_of::<Gains>("gains").unwrap(), Gains { alpha: 0.25, beta: 0.1 });
    let json = serde_json::to_value(&sc).expect("serializes");
    assert_eq!(json["estimator"]["gains"]["alpha"], serde_json::json!(0.25), "recorded resolved: {json}");
    assert!(json["estimator"]["arekf"].is_object(), "built-in tunings are recorded beside it");
    let e = resolve(&["estimator.gains.gamma=1"]).unwrap_err().to_string();
    assert!(
        e.contains("estimator.gains.gamma") && e.contains("alpha, beta") && !e.contains('\n'),
        "unknown key: {e}"
    );
    let e = resolve(&["estimator.gains.alpha=-1"]).unwrap_err().to_string();
    assert!(e.contains("estimator.gains.alpha") && e.contains("-1"), "range: {e}");
    let e = resolve(&["estimator.nosuch.alpha=1"]).unwrap_err().to_string();
    assert!(e.contains("no estimator is called `nosuch`") && e.contains("gains"), "{e}");
    // The stock registry does not know the table.
    let mut src = ScenarioSource::load("paper").unwrap();
    src.set("estimator.gains.alpha=0.25").unwrap();
    assert!(src.resolve(&Registry::new()).is_err());
    assert!(!registry.suite_names().contains(&"gains".to_string()));
    assert!(!registry.suite_names().contains(&"truth".to_string()));
    assert!(registry.suite_names().contains(&"raw".to_string()));
    let help = match arekf_bench::testing::cli::parse_with(&registry, ["arekf-bench", "run", "--help"]) {
        Err(e) => e.render().to_string(),
        Ok(_) => panic!("--help is not a command"),
    };
    assert!(help.contains("gains") && help.contains("vbakf"), "run --help lists the registry: {help}");
}
