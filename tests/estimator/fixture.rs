//! Per-step outputs of every Kalman-type filter on one recorded (u, y) sequence, against a
//! golden fixture (`tests/fixtures/`, format in `fixture_io.rs`). The closed loop is chaotic, so
//! end-to-end summaries cannot show that a refactor only moved round-off; a fixed input
//! sequence can: the filters are contractive on it, so a change of the last bits in one step
//! stays in the last bits.
//!
//! The inputs come from a paper-like open-loop run on the analytic plant (payload m2 = 1.5,
//! load d = (1, 0.5) N·m, process noise 1e-5, measurement noise 1e-3), one reading in 17
//! dropped, in both measurement modes. Each filter's rows were written by the code before the
//! refactor they guard: the EKF, the AREKF variants, the UKF, Huber and Sage–Husa by the code
//! before the Kalman core (commit "Fixture: per-step x̂ and P of every Kalman-type filter"),
//! the others by the code before the one-registry rework. A filter the registry lists and the
//! fixture lacks fails here until its rows are recorded, with the code before the change to
//! be guarded: `cargo run --example write_fixture` (it adds the missing rows and keeps the
//! rest).

use super::fixture_io::{
    DIR, MODES, OUTPUTS_HEADER, Row, STEPS, labels, output_lines, parse_inputs, parse_outputs, run,
};

fn read(file: &str) -> String {
    std::fs::read_to_string(format!("{DIR}/{file}")).unwrap_or_else(|e| panic!("{DIR}/{file}: {e}"))
}

/// Every filter's per-step x̂ and P on the recorded inputs agree with the fixture to 1e-12
/// (relative to the entry's size, floored at 1 for x̂ and at 1e-2 = P0 for P; the UKF to its
/// round-off floor 2e-9, see below); a filter that failed in the fixture fails at the same
/// step.
#[test]
fn filters_reproduce_the_fixture_of_the_code_before_the_refactor() {
    let (inputs, outputs) = (read("core_inputs.csv"), read("core_outputs.csv"));
    let mut worst = 0.0_f64;
    for mode in MODES {
        let seq = parse_inputs(&inputs, mode);
        assert_eq!(seq.len(), STEPS);
        for (label, name, tuning) in labels() {
            let want = parse_outputs(&outputs, mode, &label);
            assert_eq!(
                want.len(),
                STEPS,
                "{label} {mode:?}: the fixture has {} of {STEPS} rows; record them with the code before \
                 your change: `cargo run --example write_fixture`",
                want.len()
            );
            let got = run(name, tuning, mode, &seq);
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
                    assert!(
                        rel <= tol,
                        "{label} {mode:?} step {k} entry {i}: {a} vs {b} ({rel:e} > {tol:e})"
                    );
                }
            }
            println!("{label} {mode:?}: {worst_f:e}");
            worst = worst.max(worst_f);
        }
    }
    println!("largest relative difference to the fixture: {worst:e}");
}

/// The writer's format is the fixture's: every row of `core_outputs.csv` read and written
/// again is the same line, and every row belongs to a filter the test checks.
#[test]
fn fixture_rows_round_trip_through_the_writer_format() {
    let outputs = read("core_outputs.csv");
    assert_eq!(outputs.lines().next(), Some(OUTPUTS_HEADER));
    let lines: std::collections::HashSet<&str> = outputs.lines().collect();
    let mut written = 0;
    for mode in MODES {
        for (label, _, _) in labels() {
            let rows: Vec<Row> = parse_outputs(&outputs, mode, &label)
                .iter()
                .map(|r| r.as_slice().try_into().unwrap())
                .collect();
            let text = output_lines(mode, &label, &rows);
            for line in text.lines() {
                assert!(lines.contains(line), "{line} is not a line of the fixture");
            }
            written += rows.len();
        }
    }
    assert_eq!(written, outputs.lines().count() - 1, "rows of filters the test does not check");
}
