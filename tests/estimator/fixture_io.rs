//! The golden fixture's files, shared by the test (`fixture.rs`) and its writer
//! (`examples/write_fixture.rs`): which filters it holds, how a filter is run over the
//! recorded inputs, and how the files are read.
//!
//! `tests/fixtures/core_inputs.csv` holds a recorded (u, y) sequence per measurement mode;
//! `tests/fixtures/core_outputs.csv` holds, per mode, filter label and period, x̂ and the upper
//! triangle of P after the period (NaN after a filter error).

use crate::support::{Arm2, build, covariance, filter_config, filter_names, predict, update};
use arekf_bench::estimator::{EstimatorConfig, MeasureMode, Measurement};
use arekf_bench::{Mat4, State, Vec2};

/// Periods per mode.
pub(crate) const STEPS: usize = 200;
/// The fixture folder.
pub(crate) const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");
/// The header of `core_outputs.csv`.
pub(crate) const OUTPUTS_HEADER: &str =
    "mode,filter,step,x1,x2,x3,x4,p11,p12,p13,p14,p22,p23,p24,p33,p34,p44";
/// Both measurement modes, in the files' order.
pub(crate) const MODES: [MeasureMode; 2] = [MeasureMode::Full, MeasureMode::Position];

/// One row of outputs: x̂ (4) and the upper triangle of P (10).
pub(crate) type Row = [f64; 14];

/// One recorded period: the torque u_k, N·m, and the reading (None for a dropout).
pub(crate) type Input = (Vec2, Option<Measurement>);

/// The mode's name in the files.
pub(crate) fn mode_name(mode: MeasureMode) -> &'static str {
    match mode {
        MeasureMode::Full => "full",
        MeasureMode::Position => "position",
    }
}

/// The fixture's filters: (label, registry name, tuning as the `[estimator.<name>]` body).
/// Every Kalman-type filter of the registry at its defaults (labelled by its name), then two
/// more AREKF variants.
pub(crate) fn labels() -> Vec<(String, &'static str, &'static str)> {
    let mut v: Vec<(String, &'static str, &'static str)> =
        filter_names().into_iter().map(|n| (n.to_string(), n, "")).collect();
    v.push(("arekf_literal_eig".into(), "arekf", "variant = \"literal\"\ntest = \"eig\""));
    v.push(("arekf_hinf".into(), "arekf", "variant = \"hinf\"\ntest = \"trace\""));
    v
}

/// The configuration of filter `name` with `tuning` in `mode` (the paper's setup otherwise).
pub(crate) fn config(name: &str, tuning: &str, mode: MeasureMode) -> crate::support::Tuned {
    filter_config(name, tuning, &EstimatorConfig { mode, ..EstimatorConfig::default() })
}

/// Runs filter `name` with `tuning` over `inputs` from x̂0 = (0.05, −0.05, 0, 0),
/// P0 = 1e-2 I; x̂ and the upper triangle of P after each period (NaN rows after a filter
/// error).
pub(crate) fn run(name: &str, tuning: &str, mode: MeasureMode, inputs: &[Input]) -> Vec<Row> {
    let mut f = build(name, &config(name, tuning, mode));
    f.reset4(&State::new(0.05, -0.05, 0.0, 0.0), &(Mat4::identity() * 1e-2));
    let mut rows = Vec::with_capacity(inputs.len());
    let mut failed = false;
    for (u, z) in inputs {
        failed = failed || predict(f.as_mut(), u).is_err();
        if !failed && let Some(z) = z {
            failed = update(f.as_mut(), z).is_err();
        }
        let mut row = [f64::NAN; 14];
        if !failed {
            let p = covariance(f.as_ref()).expect("a Kalman-type filter has a covariance");
            row[..4].copy_from_slice(f.estimate());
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

/// The recorded inputs of `mode` from the text of `core_inputs.csv`.
pub(crate) fn parse_inputs(text: &str, mode: MeasureMode) -> Vec<Input> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[0] == mode_name(mode))
        .map(|r| {
            let v = |i: usize| r[i].parse::<f64>().unwrap();
            let z = (r[4] == "1").then(|| Measurement::new(mode, &[v(5), v(6), v(7), v(8)][..mode.dim()]));
            (Vec2::new(v(2), v(3)), z)
        })
        .collect()
}

/// The rows of `mode` and `label` from the text of `core_outputs.csv`, in period order.
pub(crate) fn parse_outputs(text: &str, mode: MeasureMode, label: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[0] == mode_name(mode) && r[1] == label)
        .map(|r| r[3..].iter().map(|s| s.parse::<f64>().unwrap()).collect())
        .collect()
}

/// `rows` of `mode` and `label` as lines of `core_outputs.csv` (shortest round-trip floats).
pub(crate) fn output_lines(mode: MeasureMode, label: &str, rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    for (k, row) in rows.iter().enumerate() {
        let _ = write!(out, "{},{label},{k}", mode_name(mode));
        for v in row {
            let _ = write!(out, ",{v:?}");
        }
        out.push('\n');
    }
    out
}
