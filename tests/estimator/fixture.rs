// Per-step outputs of every Kalman-type filter on one recorded (u, y) sequence, against a
// fixture written by the code *before* the Kalman-core refactor (commit "fixture: per-step
// filter outputs before the Kalman core"). The closed loop is chaotic, so end-to-end summaries
// cannot show that a refactor only moved round-off; a fixed input sequence can: the filters
// are contractive on it, so a change of the last bits in one step stays in the last bits.
//
// The inputs (`tests/fixtures/core_inputs.csv`) come from a paper-like open-loop run on the
// analytic plant (payload m2 = 1.5, load d = (1, 0.5) N·m, process noise 1e-5, measurement
// noise 1e-3), one reading in 17 dropped, in both measurement modes. The outputs
// (`tests/fixtures/core_outputs.csv`) are x̂ and the upper triangle of P after each period.
// Regenerate both (only ever with the reference code) with
// `AREKF_WRITE_FIXTURE=1 cargo test --test main fixture -- --ignored`.

use crate::support::Arm2;
use super::common::{normal_state, reading};
use arekf_bench::arm::ArmParams;
use arekf_bench::estimator::{
    ArekfConfig, ArekfVariant, Estimator, EstimatorConfig, MeasureMode, Measurement, SwitchTest, build,
};
use arekf_bench::math::{Mat4, State, Vec2};
use arekf_bench::plant::{AnalyticPlant, Plant};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;

const STEPS: usize = 200;
const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");

fn mode_name(mode: MeasureMode) -> &'static str {
    match mode {
        MeasureMode::Full => "full",
        MeasureMode::Position => "position",
    }
}

/// The filters of the fixture: label and configuration, each built by name.
fn filters(mode: MeasureMode) -> Vec<(&'static str, &'static str, EstimatorConfig)> {
    let base = EstimatorConfig { mode, ..EstimatorConfig::default() };
    let arekf = |variant, test| EstimatorConfig {
        arekf: ArekfConfig { variant, test, ..ArekfConfig::default() },
        ..base
    };
    vec![
        ("ekf", "ekf", base),
        ("arekf", "arekf", base),
        ("arekf_literal_eig", "arekf", arekf(ArekfVariant::Literal, SwitchTest::Eig)),
        ("arekf_hinf", "arekf", arekf(ArekfVariant::Hinf, SwitchTest::Trace)),
        ("ukf", "ukf", base),
        ("huber", "huber", base),
        ("sagehusa", "sagehusa", base),
    ]
}

/// The recorded input sequence of one mode: (u_k, reading or dropout).
fn record_inputs(mode: MeasureMode) -> Vec<(Vec2, Option<Measurement>)> {
    let truth_params = ArmParams { m2: 1.5, ..ArmParams::table_i() };
    let nominal = ArmParams::table_i();
    let mut plant = AnalyticPlant::new(truth_params, 0.001, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let d = Vec2::new(1.0, 0.5);
    let mut out = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        let x = plant.state();
        let t = k as f64 * 0.005;
        let q = Vec2::new(x[0], x[1]);
        let u = nominal.gravity_torque(&q) + Vec2::new(2.0 * (3.0 * t).sin(), 1.5 * (2.0 * t).cos())
            - Vec2::new(2.0 * x[2], 2.0 * x[3]);
        plant.step_period(&u, &d);
        plant.perturb(&normal_state(&mut rng, &State::repeat(1e-5_f64.sqrt())));
        let truth = plant.state();
        let z = reading(&truth, &normal_state(&mut rng, &State::repeat(1e-3_f64.sqrt())), mode);
        out.push((u, (k % 17 != 16).then_some(z)));
    }
    out
}

/// Runs `f` over `inputs` from x̂0 = (0.05, −0.05, 0, 0), P0 = 1e-2 I; x̂ and the upper
/// triangle of P after each period (NaN rows after a filter error).
fn run(f: &mut dyn Estimator, inputs: &[(Vec2, Option<Measurement>)]) -> Vec<[f64; 14]> {
    f.reset4(&State::new(0.05, -0.05, 0.0, 0.0), &(Mat4::identity() * 1e-2));
    let mut rows = Vec::with_capacity(inputs.len());
    let mut failed = false;
    for (u, z) in inputs {
        failed = failed || f.predict4(u).is_err();
        if !failed && let Some(z) = z {
            failed = f.update(z).is_err();
        }
        let mut row = [f64::NAN; 14];
        if !failed {
            let (x, p) = (f.x4(), f.p4());
            row[..4].copy_from_slice(x.as_slice());
            let mut n = 4;
            for i in 0..4 {
                for j in i..4 {
                    row[n] = p[(i, j)];
                    n += 1;
                }
            }
        }
        rows.push(row);
    }
    rows
}

fn parse_row(line: &str) -> Vec<String> {
    line.split(',').map(str::to_string).collect()
}

/// Writes the fixture with the code in the tree (run only with the reference code).
#[test]
#[ignore = "writes the fixture; run with AREKF_WRITE_FIXTURE=1 on the reference code only"]
fn write_fixture() {
    if std::env::var_os("AREKF_WRITE_FIXTURE").is_none() {
        return;
    }
    let (mut inputs, mut outputs) = (String::new(), String::new());
    inputs.push_str("mode,step,u1,u2,reading,y1,y2,y3,y4\n");
    outputs.push_str("mode,filter,step,x1,x2,x3,x4,p11,p12,p13,p14,p22,p23,p24,p33,p34,p44\n");
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let seq = record_inputs(mode);
        for (k, (u, z)) in seq.iter().enumerate() {
            let y = z.map_or(State::zeros(), |z| crate::support::y4(&z));
            let _ = writeln!(
                inputs,
                "{},{k},{:?},{:?},{},{:?},{:?},{:?},{:?}",
                mode_name(mode),
                u[0],
                u[1],
                u8::from(z.is_some()),
                y[0],
                y[1],
                y[2],
                y[3]
            );
        }
        for (label, name, cfg) in filters(mode) {
            let mut f = build(name, &cfg).unwrap();
            for (k, row) in run(f.as_mut(), &seq).iter().enumerate() {
                let _ = write!(outputs, "{},{label},{k}", mode_name(mode));
                for v in row {
                    let _ = write!(outputs, ",{v:?}");
                }
                outputs.push('\n');
            }
        }
    }
    std::fs::create_dir_all(DIR).unwrap();
    std::fs::write(format!("{DIR}/core_inputs.csv"), inputs).unwrap();
    std::fs::write(format!("{DIR}/core_outputs.csv"), outputs).unwrap();
}

/// Every filter's per-step x̂ and P on the recorded inputs agree with the fixture to 1e-12
/// (relative to the entry's size, floored at 1 for x̂ and at 1e-2 = P0 for P; the UKF to its
/// round-off floor 2e-9, see below); a filter that failed in the fixture fails at the same
/// step.
#[test]
fn filters_reproduce_the_fixture_of_the_code_before_the_kalman_core() {
    let inputs = std::fs::read_to_string(format!("{DIR}/core_inputs.csv")).unwrap();
    let outputs = std::fs::read_to_string(format!("{DIR}/core_outputs.csv")).unwrap();
    let mut worst = 0.0_f64;
    for mode in [MeasureMode::Full, MeasureMode::Position] {
        let seq: Vec<(Vec2, Option<Measurement>)> = inputs
            .lines()
            .skip(1)
            .map(parse_row)
            .filter(|r| r[0] == mode_name(mode))
            .map(|r| {
                let v = |i: usize| r[i].parse::<f64>().unwrap();
                let z = (r[4] == "1").then(|| Measurement::new(mode, &[v(5), v(6), v(7), v(8)]));
                (Vec2::new(v(2), v(3)), z)
            })
            .collect();
        assert_eq!(seq.len(), STEPS);
        for (label, name, cfg) in filters(mode) {
            let want: Vec<Vec<f64>> = outputs
                .lines()
                .skip(1)
                .map(parse_row)
                .filter(|r| r[0] == mode_name(mode) && r[1] == label)
                .map(|r| r[3..].iter().map(|s| s.parse::<f64>().unwrap()).collect())
                .collect();
            assert_eq!(want.len(), STEPS, "{label}");
            let mut f = build(name, &cfg).unwrap();
            let got = run(f.as_mut(), &seq);
            let mut worst_f = 0.0_f64;
            // The UKF's mean is a second difference of f with step s·σ (s² = 4e-6), which
            // amplifies a last-bit change of its sigma points (a different Cholesky summation
            // order) by 1/(2s²) = 1.25e5: ≈ 1e-11 per step, ≈ 1e-9 over the 200 steps. That is
            // the UKF's own round-off floor (its module docs), not a change of algorithm.
            let tol = if name == "ukf" { 2e-9 } else { 1e-12 };
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                for (i, (a, b)) in g.iter().zip(w).enumerate() {
                    assert_eq!(a.is_nan(), b.is_nan(), "{label} {mode:?} step {k} entry {i}");
                    if a.is_nan() {
                        continue;
                    }
                    let scale = b.abs().max(if i < 4 { 1.0 } else { 1e-2 });
                    let rel = (a - b).abs() / scale;
                    worst_f = worst_f.max(rel);
                    assert!(rel <= tol, "{label} {mode:?} step {k} entry {i}: {a} vs {b} ({rel:e} > {tol:e})");
                }
            }
            println!("{label} {mode:?}: {worst_f:e}");
            worst = worst.max(worst_f);
        }
    }
    println!("largest relative difference to the fixture: {worst:e}");
}
