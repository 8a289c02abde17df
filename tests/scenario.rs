//! Scenario tests (docs/scenarios.md, docs/outputs.md): the presets say what they claim, every documented `--set` key
//! is accepted and lands where it should, unknown keys are named, and `--grid` splits on the
//! right commas.

// Exact float comparison is meant here: a value parsed from the text `1.5` must be exactly 1.5.
#![allow(clippy::float_cmp)]

use arekf_bench::Error;
use arekf_bench::control::{Feedback, Switching};
use arekf_bench::estimator::{ArekfVariant, MeasureMode, SwitchTest};
use arekf_bench::runner::Plan;
use arekf_bench::scenario::{Grid, GridAxis, Scenario, ScenarioSource, Variance};
use arekf_bench::sensor::DisturbanceKind;

/// `path` inside the crate.
fn crate_file(path: &str) -> String {
    format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))
}

/// Resolves preset or file `name` with `sets` applied.
fn resolve(name: &str, sets: &[&str]) -> arekf_bench::Result<Scenario> {
    let mut src = ScenarioSource::load(name)?;
    for s in sets {
        src.set(s)?;
    }
    src.resolve()
}

/// `scenarios/paper.toml` only restates the built-in defaults: resolved from the file or from
/// the embedded preset, it is exactly `Scenario::default()` (docs/scenarios.md), description aside — the
/// file describes itself, the default has no description.
#[test]
fn paper_preset_resolves_to_the_default_scenario() {
    for source in [crate_file("scenarios/paper.toml"), "paper".to_string()] {
        let mut sc = resolve(&source, &[]).expect("paper resolves");
        assert!(!sc.description.is_empty(), "{source}: the preset describes itself");
        sc.description.clear();
        assert_eq!(sc, Scenario::default(), "{source}");
    }
    // And the default is the paper's setup.
    let d = Scenario::default();
    assert_eq!(d.plant.m2, Some(1.5));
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
    assert_eq!(sc.plant.m2, Some(1.0));
    assert_eq!(sc.nominal.m2, 1.0);
    assert_eq!(sc.disturbance.kind, DisturbanceKind::None);
    assert_eq!(sc.noise.process_filter.diag(), sc.noise.process_true.diag());
    assert_eq!(sc.noise.measurement_filter.diag(), sc.noise.measurement_true.diag());
    assert_eq!(sc.noise.process_true, Variance::Scalar(1e-5));
    assert_eq!(sc.noise.measurement_true, Variance::Scalar(1e-3));
}

/// Every key docs/scenarios.md lists is accepted by `--set`, validates, and changes the field it names.
#[test]
fn every_documented_key_is_accepted_by_set_and_lands_in_its_field() {
    type Check = fn(&Scenario) -> bool;
    #[rustfmt::skip]
    let table: &[(&str, Check)] = &[
        ("duration=2", |s| s.duration == 2.0),
        ("ts=0.01", |s| s.ts == 0.01),
        ("plant.timestep=0.0005", |s| s.plant.timestep == Some(0.0005)),
        ("plant.m1=1.2", |s| s.plant.m1 == Some(1.2)),
        ("plant.m2=2.5", |s| s.plant.m2 == Some(2.5)),
        ("plant.I1=0.3", |s| s.plant.i1 == Some(0.3)),
        ("plant.I2=0.2", |s| s.plant.i2 == Some(0.2)),
        ("plant.lc1=0.2", |s| s.plant.lc1 == Some(0.2)),
        ("plant.lc2=0.3", |s| s.plant.lc2 == Some(0.3)),
        ("plant.damping=0.1", |s| s.plant.damping == Some(0.1)),
        ("plant.frictionloss=0.05", |s| s.plant.frictionloss == Some(0.05)),
        ("plant.armature=0.01", |s| s.plant.armature == Some(0.01)),
        ("nominal.m1=1.1", |s| s.nominal.m1 == 1.1),
        ("nominal.m2=1.5", |s| s.nominal.m2 == 1.5),
        ("nominal.I1=0.3", |s| s.nominal.i1 == 0.3),
        ("nominal.I2=0.2", |s| s.nominal.i2 == 0.2),
        ("nominal.lc1=0.2", |s| s.nominal.lc1 == 0.2),
        ("nominal.lc2=0.3", |s| s.nominal.lc2 == 0.3),
        ("nominal.damping=0.1", |s| s.nominal.damping == 0.1),
        // The analytic model has no dry friction: 0 is the only value it accepts.
        ("nominal.frictionloss=0", |s| s.nominal.frictionloss == 0.0),
        ("nominal.armature=0.01", |s| s.nominal.armature == 0.01),
        ("noise.process_true=2e-5", |s| s.noise.process_true.diag() == Variance::Scalar(2e-5).diag()),
        ("noise.measurement_true=[1e-3, 1e-3, 2e-3, 2e-3]", |s| {
            s.noise.measurement_true == Variance::Diagonal([1e-3, 1e-3, 2e-3, 2e-3])
        }),
        ("noise.process_filter=1e-6", |s| s.noise.process_filter == Variance::Scalar(1e-6)),
        ("noise.measurement_filter=[0.1, 0.1, 0.2, 0.2]", |s| {
            s.noise.measurement_filter == Variance::Diagonal([0.1, 0.1, 0.2, 0.2])
        }),
        ("sensor.measure=position", |s| s.sensor.measure == MeasureMode::Position),
        ("disturbance.kind=none", |s| s.disturbance.kind == DisturbanceKind::None),
        ("disturbance.torque=[2, 1]", |s| s.disturbance.torque == [2.0, 1.0]),
        ("controller.kd=12", |s| s.controller.kd == 12.0),
        ("controller.lambda=4", |s| s.controller.lambda == 4.0),
        ("controller.switching=sign", |s| s.controller.switching == Switching::Sign),
        ("controller.boundary=0.1", |s| s.controller.boundary == 0.1),
        ("controller.feedback=truth", |s| s.controller.feedback == Feedback::Truth),
        ("estimator.arekf.rho=0.9", |s| s.estimator.arekf.rho == 0.9),
        ("estimator.arekf.alpha=0.8", |s| s.estimator.arekf.alpha == 0.8),
        ("estimator.arekf.lambda=0.5", |s| s.estimator.arekf.lambda == 0.5),
        ("estimator.arekf.gamma=0.01", |s| s.estimator.arekf.gamma == 0.01),
        ("estimator.arekf.variant=hinf", |s| s.estimator.arekf.variant == ArekfVariant::Hinf),
        ("estimator.arekf.variant=literal", |s| s.estimator.arekf.variant == ArekfVariant::Literal),
        ("estimator.arekf.test=eig", |s| s.estimator.arekf.test == SwitchTest::Eig),
    ];
    for (assignment, check) in table {
        let sc = resolve("paper", &[assignment]).unwrap_or_else(|e| panic!("--set {assignment}: {e}"));
        assert!(check(&sc), "--set {assignment} did not land in its field");
        // (0 is the only allowed nominal.frictionloss, and already the default.)
        if *assignment != "nominal.frictionloss=0" {
            assert_ne!(sc, resolve("paper", &[]).expect("paper"), "--set {assignment} changed nothing");
        }
        // The whole plan (timing, model) accepts it too.
        let src = ScenarioSource::load("paper").expect("paper");
        Plan::new(&src, &[assignment.to_string()], Grid::default(), vec!["ekf".into()], vec![0])
            .unwrap_or_else(|e| panic!("plan with --set {assignment}: {e}"));
    }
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
    let plan = Plan::new(&src, &["duration=1".into()], grid, vec!["ekf".into()], vec![0]).expect("plan");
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
