//! Records the golden fixture of the estimator tests (`tests/fixtures/`, checked by
//! `tests/estimator/fixture.rs`) with the code in the tree:
//!
//! ```text
//! cargo run --example write_fixture
//! ```
//!
//! It adds the rows of every filter the fixture lacks (a filter new in the registry) and keeps
//! the rows already there, which were written by older code: that is the point of a golden
//! file. Run it with the code *before* the change the fixture is to guard, then make the
//! change. Without `core_inputs.csv` it records the inputs first (a paper-like open-loop run
//! on the analytic plant, seed 77).

#[allow(dead_code)]
#[path = "../tests/estimator/common.rs"]
mod common;
#[allow(dead_code)]
#[path = "../tests/estimator/fixture_io.rs"]
mod fixture_io;
#[allow(dead_code)]
#[path = "../tests/support.rs"]
mod support;

use arekf_bench::ArmParams;
use arekf_bench::estimator::MeasureMode;
use arekf_bench::plant::{AnalyticPlant, Plant};
use arekf_bench::{State, Vec2};
use common::{normal_state, reading};
use fixture_io::{
    DIR, Input, MODES, OUTPUTS_HEADER, STEPS, labels, mode_name, output_lines, parse_inputs, parse_outputs,
    run,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;

/// The recorded input sequence of one mode: payload m2 = 1.5, load d = (1, 0.5) N·m, process
/// noise 1e-5, measurement noise 1e-3, one reading in 17 dropped.
fn record_inputs(mode: MeasureMode) -> Vec<Input> {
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

fn write_inputs(path: &str) {
    let mut text = String::from("mode,step,u1,u2,reading,y1,y2,y3,y4\n");
    for mode in MODES {
        for (k, (u, z)) in record_inputs(mode).iter().enumerate() {
            let y = z.map_or(State::zeros(), |z| crate::support::y4(&z));
            let _ = writeln!(
                text,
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
    }
    std::fs::write(path, text).unwrap_or_else(|e| panic!("{path}: {e}"));
    println!("recorded {path}");
}

fn main() {
    std::fs::create_dir_all(DIR).expect("create the fixture folder");
    let (inputs_path, outputs_path) = (format!("{DIR}/core_inputs.csv"), format!("{DIR}/core_outputs.csv"));
    if !std::path::Path::new(&inputs_path).exists() {
        write_inputs(&inputs_path);
    }
    let inputs = std::fs::read_to_string(&inputs_path).unwrap_or_else(|e| panic!("{inputs_path}: {e}"));
    let mut outputs =
        std::fs::read_to_string(&outputs_path).unwrap_or_else(|_| format!("{OUTPUTS_HEADER}\n"));
    let mut added = Vec::new();
    for mode in MODES {
        let seq = parse_inputs(&inputs, mode);
        assert_eq!(seq.len(), STEPS, "{inputs_path}: {} periods of {}", seq.len(), mode_name(mode));
        for (label, name, tuning) in labels() {
            match parse_outputs(&outputs, mode, &label).len() {
                0 => {
                    outputs.push_str(&output_lines(mode, &label, &run(name, tuning, mode, &seq)));
                    added.push(format!("{label} ({})", mode_name(mode)));
                }
                STEPS => {}
                n => panic!("{outputs_path}: {label} ({}) has {n} of {STEPS} rows", mode_name(mode)),
            }
        }
    }
    std::fs::write(&outputs_path, outputs).unwrap_or_else(|e| panic!("{outputs_path}: {e}"));
    if added.is_empty() {
        println!("{outputs_path}: every filter is there already");
    } else {
        println!("{outputs_path}: added {}", added.join(", "));
    }
}
