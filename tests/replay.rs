//! `replay` (docs/replay.md): the estimators open loop over a recorded log. The identities
//! that prove it: a `run --traces` trace replays to the closed loop's estimates bit for bit
//! (every built-in and a plug-in, both sensor modes, with dropouts); the golden fixture's
//! recorded inputs replay to its outputs; a jittered log with missing readings gives the EKF
//! exactly what a hand-written loop with per-row dt gives. And bad logs: one-line errors
//! naming the file, the line and the column, exit status 2, no output folder.

use crate::support::{BIN, TempDir, estimator_names, expect_bad_input, ok, read, s};
use arekf_bench::estimator::{Ekf, Estimator, MeasureMode, Measurement};
use arekf_bench::scenario::ScenarioSource;
use arekf_bench::{Mat4, Registry, State};
use std::fmt::Write as _;
use std::path::Path;

/// The rows of CSV text as (header, rows of fields).
fn table(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("").split(',').map(String::from).collect();
    (header, lines.map(|l| l.split(',').map(String::from).collect()).collect())
}

/// Column `name` of a table.
fn column(t: &(Vec<String>, Vec<Vec<String>>), name: &str) -> Vec<String> {
    let i = t.0.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {:?}", t.0));
    t.1.iter().map(|r| r[i].clone()).collect()
}

/// The `summary.csv` row of `estimator` as column → value.
fn summary_row(path: &Path, estimator: &str) -> std::collections::BTreeMap<String, String> {
    let t = table(&read(path));
    let i = t.0.iter().position(|h| h == "estimator").unwrap();
    let row = t.1.iter().find(|r| r[i] == estimator).unwrap_or_else(|| panic!("no row {estimator}"));
    t.0.iter().cloned().zip(row.iter().cloned()).collect()
}

/// The metrics of the estimator that a replay computes as the loop does.
const SAME_METRICS: [&str; 12] = [
    "est_rmse_q1",
    "est_rmse_q2",
    "est_rmse_dq1",
    "est_rmse_dq2",
    "anees",
    "anis",
    "robust_fraction",
    "ljung_box_q",
    "ljung_box_p",
    "diverged",
    "diverged_step",
    "steps",
];

/// A `run --traces` trace, replayed with the same scenario, gives the closed loop's estimates
/// and covariance diagonal bit for bit (the columns compare as text: both are the shortest
/// round-trip spelling) and the same estimation metrics, for every built-in estimator and the
/// reference plug-in, in both sensor modes, with 10 % of the readings dropped.
#[test]
fn a_run_trace_replays_to_the_closed_loop_estimates_bit_for_bit() {
    let tmp = TempDir::new("replay-identity");
    let plugin = format!("exec:{BIN} plugin ekf");
    for mode in ["full", "position"] {
        let sets = [
            "duration=0.5".to_string(),
            "sensor.dropout_probability=0.1".into(),
            format!("sensor.measure={mode}"),
        ];
        let run_out = tmp.path(&format!("run-{mode}"));
        let mut args: Vec<String> = vec!["run".into(), "--seeds".into(), "1".into(), "--traces".into()];
        args.extend(["--out".into(), s(&run_out).into()]);
        for set in &sets {
            args.extend(["--set".into(), set.clone()]);
        }
        let mut names: Vec<String> = estimator_names().iter().map(|n| n.to_string()).collect();
        for n in &names {
            args.extend(["--estimator".into(), n.clone()]);
        }
        args.extend(["--estimator".into(), plugin.clone()]);
        ok(&args);
        names.push("plugin-ekf".into());
        for name in &names {
            let trace = run_out.join("traces").join(format!("{name}_seed0.csv"));
            let out = tmp.path(&format!("replay-{mode}-{name}"));
            let est = if name == "plugin-ekf" { plugin.clone() } else { name.clone() };
            let mut args: Vec<String> = vec!["replay".into(), s(&trace).into(), "--traces".into()];
            args.extend(["--estimator".into(), est, "--out".into(), s(&out).into()]);
            for set in &sets {
                args.extend(["--set".into(), set.clone()]);
            }
            ok(&args);
            let closed = table(&read(&trace));
            let open = table(&read(out.join("traces").join(format!("log0_{name}.csv"))));
            let dropped = column(&closed, "y1").iter().filter(|v| *v == "NaN").count();
            assert!(dropped > 0, "{mode}: no dropout in the trace of {name}");
            for c in ["t", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat", "p11", "p22", "p33", "p44", "robust"] {
                assert_eq!(column(&closed, c), column(&open, c), "{mode} {name}: column {c}");
            }
            let (a, b) = (
                summary_row(&run_out.join("summary.csv"), name),
                summary_row(&out.join("summary.csv"), name),
            );
            for m in SAME_METRICS {
                assert_eq!(a[m], b[m], "{mode} {name}: {m}");
            }
            assert_eq!(b["log"], s(&trace), "{mode} {name}: the log column");
        }
    }
}

/// The golden fixture's recorded (u, y) sequences (tests/fixtures/core_inputs.csv), written as
/// logs, replay to its per-step x̂ and P diagonal (core_outputs.csv) within the fixture test's
/// own tolerances, for every Kalman-type filter at its defaults.
#[test]
fn the_fixture_inputs_replay_to_the_fixture_outputs() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");
    let inputs = read(format!("{dir}/core_inputs.csv"));
    let outputs = read(format!("{dir}/core_outputs.csv"));
    let tmp = TempDir::new("replay-fixture");
    for mode in ["full", "position"] {
        let m = if mode == "full" { 4 } else { 2 };
        let rows: Vec<Vec<&str>> = inputs
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|r| r[0] == mode)
            .collect();
        // Row 0 starts the estimate at the fixture's x̂0 = (0.05, −0.05, 0, 0); row j ≥ 1 is
        // the reading of period j − 1 and the torque of period j.
        let mut log = String::from("t,u1,u2");
        for i in 1..=m {
            let _ = write!(log, ",y{i}");
        }
        log.push('\n');
        let start = ["0.05", "-0.05", "0", "0"];
        let _ = writeln!(log, "0,{},{},{}", rows[0][2], rows[0][3], start[..m].join(","));
        for j in 1..=rows.len() {
            let (u1, u2) = rows.get(j).map_or(("0", "0"), |r| (r[2], r[3]));
            let prev = &rows[j - 1];
            let y: Vec<&str> = if prev[4] == "1" { prev[5..5 + m].to_vec() } else { vec![""; m] };
            let _ = writeln!(log, "{},{u1},{u2},{}", j as f64 * 0.005, y.join(","));
        }
        let path = tmp.file(&format!("{mode}.csv"), &log);
        let out = tmp.path(&format!("out-{mode}"));
        let filters = crate::support::filter_names();
        let mut args: Vec<String> =
            vec!["replay".into(), path.clone(), "--traces".into(), "--out".into(), s(&out).into()];
        for set in ["noise.process_filter=1e-9", "noise.measurement_filter=1e-1", "estimator.p0=1e-2"] {
            args.extend(["--set".into(), set.into()]);
        }
        args.extend(["--set".into(), format!("sensor.measure={mode}")]);
        for f in &filters {
            args.extend(["--estimator".into(), f.to_string()]);
        }
        ok(&args);
        for f in &filters {
            let got = table(&read(out.join("traces").join(format!("log0_{f}.csv"))));
            let want: Vec<Vec<f64>> = outputs
                .lines()
                .map(|l| l.split(',').collect::<Vec<_>>())
                .filter(|r| r[0] == mode && r[1] == *f)
                .map(|r| r[3..].iter().map(|v| v.parse::<f64>().unwrap()).collect())
                .collect();
            assert_eq!(want.len(), 200, "{mode} {f}");
            let tol = if *f == "ukf" { 2e-9 } else { 1e-12 };
            // Entries of x̂ (0–3) and of P's diagonal in the fixture's upper-triangle order.
            let pairs = [
                ("q1_hat", 0),
                ("q2_hat", 1),
                ("dq1_hat", 2),
                ("dq2_hat", 3),
                ("p11", 4),
                ("p22", 8),
                ("p33", 11),
                ("p44", 13),
            ];
            let failed_at = want.iter().position(|r| r[0].is_nan());
            assert_eq!(got.1.len(), failed_at.map_or(200, |k| k + 1), "{mode} {f}: rows replayed");
            for (c, i) in pairs {
                for (k, v) in column(&got, c).iter().enumerate().take(failed_at.unwrap_or(200)) {
                    let (a, b) = (v.parse::<f64>().unwrap(), want[k][i]);
                    let scale = b.abs().max(if i < 4 { 1.0 } else { 1e-2 });
                    assert!((a - b).abs() / scale <= tol, "{mode} {f} step {k} {c}: {a} vs {b}");
                }
            }
        }
    }
}

/// A log with jittered t (±20 % of Ts) and 10 % of its readings missing gives, for the EKF,
/// exactly (as text, so bit for bit) what a hand-written loop over the rows gives: x̂0 the
/// first reading, then per row its own dt (in ⌈dt/Ts⌉ equal sub-steps above Ts), the torque of
/// the row before, an update where the row has a reading. The reference plug-in over protocol
/// version 2 (each frame's period; a sub-step a frame without a reading) gives the in-process
/// EKF's trace bit for bit; over version 1 (no period in the frame) the run fails, naming why.
#[test]
fn a_jittered_log_with_missing_readings_is_the_ekf_of_a_hand_loop() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    let ts = 0.005;
    let mut log = String::from("t,u1,u2,y1,y2,y3,y4\n");
    let mut rows = Vec::new();
    let mut t = 0.0_f64;
    for i in 0..400 {
        if i > 0 {
            t += ts * (1.0 + rng.random_range(-0.2..0.2));
        }
        let u = [10.0 * (t * 3.0).sin() + 9.81, 4.0 * (t * 2.0).cos()];
        let truth = [0.3 * t.sin(), -0.2 * t.cos(), 0.3 * t.cos(), 0.2 * t.sin()];
        let y = (i == 0 || rng.random_range(0.0..1.0) >= 0.1)
            .then(|| truth.map(|v| v + 0.01 * rng.random_range(-1.0..1.0)));
        let cells = y.map_or(",,,".to_string(), |y| y.map(|v| v.to_string()).join(","));
        let _ = writeln!(log, "{t},{},{},{cells}", u[0], u[1]);
        rows.push((t, u, y));
    }
    assert!(rows.iter().filter(|r| r.2.is_none()).count() > 20);
    let tmp = TempDir::new("replay-jitter");
    let path = tmp.file("jitter.csv", &log);
    let out = tmp.path("out");
    let plugin = format!("exec:{BIN} plugin ekf");
    ok(&["replay", &path, "--estimator", "ekf", "--estimator", &plugin, "--traces", "--out", s(&out)]);
    let got = table(&read(out.join("traces").join("log0_ekf.csv")));
    let served = read(out.join("traces").join("log0_plugin-ekf.csv"));
    assert_eq!(read(out.join("traces").join("log0_ekf.csv")), served, "plugin-ekf over version 2");
    let (a, b) =
        (summary_row(&out.join("summary.csv"), "ekf"), summary_row(&out.join("summary.csv"), "plugin-ekf"));
    // A plug-in's whiteness columns are empty: its reply carries the NIS, not the innovation.
    for m in SAME_METRICS.iter().filter(|m| !m.starts_with("ljung_box")) {
        assert_eq!(a[*m], b[*m], "plugin-ekf over version 2: {m}");
    }
    assert!(
        !a["ljung_box_q"].is_empty() && b["ljung_box_q"].is_empty(),
        "whiteness: ekf's, not the plug-in's"
    );
    let v1 = format!("exec:{BIN} plugin ekf --protocol 1");
    let o = crate::support::bench(&["replay", &path, "--estimator", &v1, "--out", s(&tmp.path("v1"))]);
    assert_eq!(o.status.code(), Some(1), "a version 1 plug-in on a jittered log");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("protocol version 1") && err.contains("a period other than Ts"), "{err}");
    let v1_summary = summary_row(&tmp.path("v1").join("summary.csv"), "plugin-ekf");
    assert_eq!(v1_summary["diverged_reason"], "plugin");

    let sc = ScenarioSource::load("paper").unwrap().resolve(&Registry::new()).unwrap();
    let mut ekf = Ekf::new(&sc.estimator_config());
    let p0 = Mat4::from_diagonal(&sc.estimator.p0.diag());
    let x0 = State::from(rows[0].2.unwrap());
    ekf.reset(x0.as_slice(), arekf_bench::estimator::view4(&p0));
    let mut want = Vec::new();
    for k in 1..rows.len() {
        let dt = rows[k].0 - rows[k - 1].0;
        let n = if dt <= ts { 1 } else { (dt / ts - 1e-9).ceil() as usize };
        let h = dt / n as f64;
        for _ in 0..n {
            ekf.predict(&rows[k - 1].1, h).unwrap();
        }
        if let Some(y) = rows[k].2 {
            ekf.update(&Measurement::new(MeasureMode::Full, &y)).unwrap();
        }
        want.push(ekf.estimate().iter().map(|v| v.to_string()).collect::<Vec<_>>());
    }
    assert_eq!(got.1.len(), want.len());
    for (i, c) in ["q1_hat", "q2_hat", "dq1_hat", "dq2_hat"].iter().enumerate() {
        let w: Vec<String> = want.iter().map(|r| r[i].clone()).collect();
        assert_eq!(column(&got, c), w, "{c}");
    }
}

/// Each malformed log is refused before any work: exit status 2, one line naming the file,
/// the line and what is wrong, and no output folder.
#[test]
fn bad_logs_are_refused_naming_the_file_line_and_column() {
    let tmp = TempDir::new("replay-bad");
    let head = "t,u1,u2,y1,y2,y3,y4\n";
    let ok_row = |t: &str| format!("{t},1,2,0.1,0.2,0.3,0.4\n");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "back.csv",
            format!("{head}{}{}{}", ok_row("0"), ok_row("0.01"), ok_row("0.005")),
            vec!["back.csv:4", "`t`", "strictly increasing"],
        ),
        (
            "partial.csv",
            format!("{head}{}0.005,1,2,0.1,,0.3,0.4\n", ok_row("0")),
            vec!["partial.csv:3", "y2", "all its readings or none"],
        ),
        ("width.csv", format!("{head}{}0.005,1,2,0.1\n", ok_row("0")), vec!["width.csv:3", "4 fields", "7"]),
        ("gap.csv", format!("{head}{}{}", ok_row("0"), ok_row("2.5")), vec!["gap.csv:3", "--max-gap 1 s"]),
        (
            "nan.csv",
            format!("{head}{}0.005,x,2,0.1,0.2,0.3,0.4\n", ok_row("0")),
            vec!["nan.csv:3", "`u1`", "`x` is not a number"],
        ),
        (
            "torque.csv",
            "t,u1,y1,y2,y3,y4\n0,1,0.1,0.2,0.3,0.4\n".to_string(),
            vec!["torque.csv", "1 torque column", "2 joints"],
        ),
        (
            "readings.csv",
            "t,u1,u2,y1,y2\n0,1,2,0.1,0.2\n".to_string(),
            vec!["readings.csv", "2 reading columns", "sensor.measure"],
        ),
        (
            "unknown.csv",
            format!("t,u1,u2,y1,y2,y3,y4,temp\n{}", ok_row("0")),
            vec!["unknown.csv", "unknown column `temp`"],
        ),
        (
            "notime.csv",
            "u1,u2,y1,y2,y3,y4\n1,2,0.1,0.2,0.3,0.4\n".to_string(),
            vec!["notime.csv", "no column `t`", "u1,u2,y1"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = tmp.file(name, &text);
        let out = tmp.path(&format!("out-{name}"));
        expect_bad_input(&["replay", &path, "--out", s(&out)], &needles);
        assert!(!out.exists(), "{name}: an output folder was made");
    }
    let path = tmp.file("plain.csv", &format!("{head}{}{}", ok_row("0"), ok_row("0.005")));
    expect_bad_input(&["replay", &path, "--estimator", "truth"], &["truth", "plain.csv", "true state"]);
}

/// A log in the format's names with readings in rad, and the same data as a driver would
/// export it (its own column names, readings as twice their value, so that the scale 0.5
/// gives back the same bits, and a column the log does not use): `--map` replays the export
/// to the same estimates bit for bit. A mapped column the file lacks is refused, listing the
/// file's columns; without `--map` the export's names are refused as unknown.
#[test]
fn a_mapped_export_replays_as_the_log_it_was_made_from() {
    let tmp = TempDir::new("replay-map");
    let mut log = String::from("t,u1,u2,y1,y2\n");
    let mut export = String::from("time_s,tau1,tau2,pos1_x2,pos2_x2,temp_c\n");
    for i in 0..200 {
        let t = i as f64 * 0.005 + if i % 7 == 3 { 0.0015 } else { 0.0 };
        let (u1, u2) = (12.0 + (t * 2.0).sin(), 5.0 * (t * 3.0).cos());
        let (y1, y2) = (0.2 * (t * 1.5).sin() + 0.01 * ((i * 37) % 11) as f64 / 11.0, -0.1 * t.cos());
        if i % 9 == 5 {
            let _ = writeln!(log, "{t},{u1},{u2},,");
            let _ = writeln!(export, "{t},{u1},{u2},,,40.5");
        } else {
            let _ = writeln!(log, "{t},{u1},{u2},{y1},{y2}");
            let _ = writeln!(export, "{t},{u1},{u2},{},{},40.5", 2.0 * y1, 2.0 * y2);
        }
    }
    let (log, export) = (tmp.file("log.csv", &log), tmp.file("export.csv", &export));
    let pos = "sensor.measure=position";
    let (a, b) = (tmp.path("a"), tmp.path("b"));
    ok(&[
        "replay",
        &log,
        "--set",
        pos,
        "--estimator",
        "ekf",
        "--estimator",
        "arekf",
        "--traces",
        "--out",
        s(&a),
    ]);
    let map = "t=time_s,u1=tau1,u2=tau2,y1=pos1_x2*0.5";
    ok(&[
        "replay",
        &export,
        "--set",
        pos,
        "--map",
        map,
        "--map",
        "y2=pos2_x2*0.5",
        "--estimator",
        "ekf",
        "--estimator",
        "arekf",
        "--traces",
        "--out",
        s(&b),
    ]);
    for f in ["log0_ekf.csv", "log0_arekf.csv"] {
        let (x, y) = (read(a.join("traces").join(f)), read(b.join("traces").join(f)));
        assert_eq!(x, y, "{f}: the mapped export differs from the log");
    }
    expect_bad_input(
        &["replay", &export, "--set", pos, "--map", "t=time_s,u1=tau1,u2=tau2,y1=pos1,y2=pos2_x2*0.5"],
        &["export.csv", "no column `pos1`", "mapped to y1", "time_s,tau1,tau2,pos1_x2,pos2_x2,temp_c"],
    );
    expect_bad_input(&["replay", &export, "--set", pos], &["export.csv", "unknown column `time_s`", "--map"]);
    expect_bad_input(
        &["replay", &log, "--map", "y1=pos*0"],
        &["--map", "y1=pos*0", "finite number other than 0"],
    );
    expect_bad_input(&["replay", &log, "--map", "z9=pos"], &["--map", "`z9`", "y1"]);
}

/// The readings' one-step-ahead prediction error of the EKF is its innovation: on a log with
/// irregular time and missing readings, `pred_rmse_y*` is the RMS of y − x̂⁻ from a
/// hand-written loop, and the ANIS band is χ²'s over m·n. Two logs, one with the true state
/// and one without, make a leaderboard ranked by err_q on the first and by pred_rmse_q on the
/// second.
#[test]
fn prediction_errors_and_the_leaderboard_of_several_logs() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let ts = 0.005;
    let (mut with, mut without) =
        (String::from("t,u1,u2,y1,y2,y3,y4,q1,q2,dq1,dq2\n"), String::from("t,u1,u2,y1,y2,y3,y4\n"));
    let mut rows = Vec::new();
    let mut t = 0.0_f64;
    for i in 0..300 {
        if i > 0 {
            t += ts * (1.0 + rng.random_range(-0.2..0.3));
        }
        let u = [11.0 + 2.0 * (t * 3.0).sin(), 4.0 * (t * 2.0).cos()];
        let x = [0.3 * t.sin(), -0.2 * t.cos(), 0.3 * t.cos(), 0.2 * t.sin()];
        let y = (i == 0 || rng.random_range(0.0..1.0) >= 0.1)
            .then(|| x.map(|v| v + 0.02 * rng.random_range(-1.0..1.0)));
        let cells = y.map_or(",,,".to_string(), |y| y.map(|v| v.to_string()).join(","));
        let truth = x.map(|v| v.to_string()).join(",");
        let _ = writeln!(with, "{t},{},{},{cells},{truth}", u[0], u[1]);
        let _ = writeln!(without, "{t},{},{},{cells}", u[0], u[1]);
        rows.push((t, u, y));
    }
    let tmp = TempDir::new("replay-board");
    let (p1, p2) = (tmp.file("with.csv", &with), tmp.file("without.csv", &without));
    let out = tmp.path("out");
    let ests = ["ekf", "arekf", "ukf", "raw"];
    let mut args: Vec<&str> = vec!["replay", &p1, &p2, "--scenario", "nominal", "--out", s(&out)];
    for e in &ests {
        args.extend(["--estimator", e]);
    }
    let text = ok(&args);
    assert!(text.contains("leaderboard"), "{text}");

    // The EKF's innovations by hand.
    let sc = ScenarioSource::load("nominal").unwrap().resolve(&Registry::new()).unwrap();
    let mut ekf = Ekf::new(&sc.estimator_config());
    let p0 = Mat4::from_diagonal(&sc.estimator.p0.diag());
    ekf.reset(&rows[0].2.unwrap(), arekf_bench::estimator::view4(&p0));
    let (mut sse, mut n) = ([0.0; 4], 0);
    for k in 1..rows.len() {
        let dt = rows[k].0 - rows[k - 1].0;
        let steps = if dt <= ts { 1 } else { (dt / ts - 1e-9).ceil() as usize };
        for _ in 0..steps {
            ekf.predict(&rows[k - 1].1, dt / steps as f64).unwrap();
        }
        if let Some(y) = rows[k].2 {
            let prior = ekf.estimate().to_vec();
            for i in 0..4 {
                sse[i] += (y[i] - prior[i]) * (y[i] - prior[i]);
            }
            n += 1;
            ekf.update(&Measurement::new(MeasureMode::Full, &y)).unwrap();
        }
    }
    let summary = table(&read(out.join("summary.csv")));
    let logs = column(&summary, "log");
    let est = column(&summary, "estimator");
    let row = |log: &str, e: &str| logs.iter().zip(&est).position(|(l, x)| l == log && x == e).unwrap();
    for (i, c) in ["pred_rmse_y1", "pred_rmse_y2", "pred_rmse_y3", "pred_rmse_y4"].iter().enumerate() {
        let want = (sse[i] / n as f64).sqrt();
        // The log without the true state starts, as the hand loop, from the first reading.
        let got: f64 = column(&summary, c)[row(&p2, "ekf")].parse().unwrap();
        assert!((got - want).abs() <= 1e-12 * want, "{c}: {got} vs the innovations' {want}");
    }
    assert!(
        column(&summary, "diverged").iter().all(|d| d == "0"),
        "a run diverged: the ranks below assume none"
    );
    let (lo, hi): (f64, f64) = (
        column(&summary, "anis_low")[row(&p2, "ekf")].parse().unwrap(),
        column(&summary, "anis_high")[row(&p2, "ekf")].parse().unwrap(),
    );
    // anees_band(dim, n) is χ²(dim·n)'s interval over n; the ANIS is a mean over dim too.
    let band = arekf_bench::testing::stats::anees_band(4, n as u64).unwrap();
    let band = (band.0 / 4.0, band.1 / 4.0);
    assert!((lo - band.0).abs() < 1e-12 && (hi - band.1).abs() < 1e-12, "{lo} {hi} vs {band:?}");
    assert_eq!(column(&summary, "anis_low")[row(&p1, "raw")], "", "raw has no covariance");
    assert_eq!(column(&summary, "est_rmse_q1")[row(&p2, "ekf")], "", "no truth, no est_rmse");

    // The leaderboard: per log, the ranks follow err_q (with truth) or pred_rmse_q (without).
    let board = read(out.join("leaderboard.md"));
    assert!(board.contains("log0 err_q") && board.contains("log1 pred_rmse_q"), "{board}");
    let f = |log: &str, e: &str, c: &str| -> f64 { column(&summary, c)[row(log, e)].parse().unwrap() };
    let err_q =
        |e: &str| ((f(&p1, e, "est_rmse_q1").powi(2) + f(&p1, e, "est_rmse_q2").powi(2)) / 2.0).sqrt();
    let mut by_truth = ests.to_vec();
    by_truth.sort_by(|a, b| err_q(a).total_cmp(&err_q(b)));
    let mut by_pred = ests.to_vec();
    by_pred.sort_by(|a, b| f(&p2, a, "pred_rmse_q").total_cmp(&f(&p2, b, "pred_rmse_q")));
    let rank_in = |line: &str, i: usize| -> String {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let cell = cells[3 + 2 * i];
        cell[cell.rfind('(').unwrap() + 1..cell.len() - 1].to_string()
    };
    for (i, order) in [by_truth, by_pred].iter().enumerate() {
        for (r, e) in order.iter().enumerate() {
            let line = board.lines().find(|l| l.split('|').nth(1).map(str::trim) == Some(e)).unwrap();
            assert_eq!(rank_in(line, i), (r + 1).to_string(), "log{i}: rank of {e} in\n{board}");
        }
    }
}

/// The Python helper over protocol version 2: a `predict(self, u, dt)` gets each step's period
/// (a log's own dt; a gap cut into sub-steps, each of its length), a `predict(self, u)` fails
/// the run on a step that is not Ts naming the fix, and offered only version 1 the helper's
/// plug-in fails the run with the harness's message; all three replay a Ts-sampled log.
#[test]
fn the_python_helper_passes_each_steps_period() {
    let tmp = TempDir::new("replay-periods");
    let script = format!("{}/tests/plugins/periods.py", env!("CARGO_MANIFEST_DIR"));
    let head = "t,u1,u2,y1,y2,y3,y4\n";
    let times = ["0", "0.004", "0.009", "0.021", "0.026"];
    let mut jitter = String::from(head);
    for t in times {
        let _ = writeln!(jitter, "{t},1,2,0.1,0.2,0.3,0.4");
    }
    let mut regular = String::from(head);
    for k in 0..5 {
        let _ = writeln!(regular, "{},1,2,0.1,0.2,0.3,0.4", k as f64 * 0.005);
    }
    let (jitter, regular) = (tmp.file("jitter.csv", &jitter), tmp.file("regular.csv", &regular));
    let spec = |mode: &str| format!("exec:python3 {script} py-{mode} {mode}");
    let out = tmp.path("dt");
    ok(&["replay", &jitter, "--estimator", &spec("dt"), "--traces", "--out", s(&out)]);
    let got = column(&table(&read(out.join("traces").join("log0_py-dt.csv"))), "dq1_hat");
    // 4 ms, 5 ms (Ts itself), 12 ms in 3 sub-steps of 4 ms (the last one's), 5 ms.
    let want = [0.004, 0.005, 0.004, 0.005];
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        let g: f64 = g.parse().unwrap();
        assert!((g - w).abs() < 1e-15, "step {k}: dt {g}, want {w}");
    }
    for mode in ["ts", "v1"] {
        let o = crate::support::bench(&[
            "replay",
            &jitter,
            "--estimator",
            &spec(mode),
            "--out",
            s(&tmp.path(mode)),
        ]);
        assert_eq!(o.status.code(), Some(1), "{mode}");
        let err = String::from_utf8_lossy(&o.stderr);
        let needle = if mode == "ts" { "define predict(self, u, dt)" } else { "protocol version 1" };
        assert!(err.contains(needle), "{mode}: {err}");
        ok(&["replay", &regular, "--estimator", &spec(mode), "--out", s(&tmp.path(&format!("{mode}-ts")))]);
    }
}

/// `--truth-from`: a log's precise encoder is the truth of the position errors and the source
/// of the filter's readings. Decimated by 3 without noise, the replay is bit for bit the
/// replay of a log whose readings are the encoder's on every third row (blank between);
/// `est_rmse_q*` is √mean (q̂ − q_precise)² over the steps, while `est_rmse_dq*` and `anees`
/// stay empty. The noise is seeded (same seed, same estimates; another seed, others), and
/// each misuse is a one-line error.
#[test]
fn truth_from_a_precise_encoder_scores_positions_of_decimated_readings() {
    let tmp = TempDir::new("replay-truth-from");
    let mut precise = String::from("t,u1,u2,enc1,enc2,coarse1\n");
    let mut plain = String::from("t,u1,u2,y1,y2\n");
    let mut enc: Vec<(f64, f64)> = Vec::new();
    for i in 0..150 {
        let t = i as f64 * 0.004 + if i % 5 == 2 { 0.0013 } else { 0.0 };
        let (u1, u2) = (14.0 + (t * 2.0).sin(), 6.0 * (t * 3.0).cos());
        let (q1, q2) = (0.3 * (t * 1.7).sin(), -0.2 * (t * 2.3).cos() + 0.2);
        enc.push((q1, q2));
        let _ = writeln!(precise, "{t},{u1},{u2},{q1},{q2},{}", (q1 * 100.0).round() / 100.0);
        if i % 3 == 0 {
            let _ = writeln!(plain, "{t},{u1},{u2},{q1},{q2}");
        } else {
            let _ = writeln!(plain, "{t},{u1},{u2},,");
        }
    }
    let (precise, plain) = (tmp.file("precise.csv", &precise), tmp.file("plain.csv", &plain));
    let pos = "sensor.measure=position";
    let tf = "q1=enc1,q2=enc2";
    let replay = |log: &str, out: &Path, extra: &[&str]| {
        let mut args = vec!["replay", log, "--set", pos, "--estimator", "ekf", "--estimator", "arekf"];
        args.extend(["--traces", "--out", s(out)]);
        args.extend(extra);
        ok(&args);
    };
    let (a, b) = (tmp.path("a"), tmp.path("b"));
    replay(&precise, &a, &["--truth-from", tf, "--decimate", "3"]);
    replay(&plain, &b, &[]);
    for name in ["ekf", "arekf"] {
        let f = format!("log0_{name}.csv");
        let (x, y) = (read(a.join("traces").join(&f)), read(b.join("traces").join(&f)));
        let (trace, plain_trace) = (table(&x), table(&y));
        for c in ["t", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat", "p11", "p22", "p33", "p44", "nis", "robust"]
        {
            assert_eq!(
                column(&trace, c),
                column(&plain_trace, c),
                "{name}: column {c} of --truth-from --decimate 3 differs from the log of its readings"
            );
        }
        // The trace's true state: the precise positions, no velocities.
        let q1: Vec<String> = enc[1..].iter().map(|q| q.0.to_string()).collect();
        assert_eq!(column(&trace, "q1"), q1, "{name}: the trace's q1");
        assert!(column(&trace, "dq1").iter().all(|v| v == "NaN"), "{name}: a true velocity");
        assert!(column(&plain_trace, "q1").iter().all(|v| v == "NaN"), "{name}: a truth without one");
        let nis = column(&trace, "nis");
        for (k, v) in nis.iter().enumerate() {
            // Trace row k is the log's row k + 1: a reading on the rows 0, 3, 6, …
            assert_eq!(v != "NaN", (k + 1) % 3 == 0, "{name}: step {} nis {v}", k + 1);
        }
        let (ra, rb) = (summary_row(&a.join("summary.csv"), name), summary_row(&b.join("summary.csv"), name));
        for (i, c) in ["q1_hat", "q2_hat"].into_iter().enumerate() {
            let est: Vec<f64> = column(&trace, c).iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(est.len(), enc.len() - 1);
            let sse: f64 = est
                .iter()
                .zip(&enc[1..])
                .map(|(e, q)| {
                    let d = e - if i == 0 { q.0 } else { q.1 };
                    d * d
                })
                .sum();
            let want = (sse / est.len() as f64).sqrt();
            let got: f64 = ra[&format!("est_rmse_q{}", i + 1)].parse().unwrap();
            assert!((got - want).abs() <= 1e-12 * want, "{name} est_rmse_q{}: {got} vs {want}", i + 1);
            assert_eq!(rb[&format!("est_rmse_q{}", i + 1)], "", "{name}: the plain log has no truth");
        }
        for m in ["est_rmse_dq1", "est_rmse_dq2", "anees"] {
            assert_eq!(ra[m], "", "{name}: {m} with true positions only");
        }
        for m in ["anis", "pred_rmse_q", "steps", "diverged"] {
            assert_eq!(ra[m], rb[m], "{name}: {m}");
        }
    }
    // Seeded noise: the same seed gives the same readings, another seed others.
    let noisy = |out: &Path, seed: &str| {
        replay(
            &precise,
            out,
            &["--truth-from", tf, "--decimate", "3", "--reading-noise", "0.01", "--seed", seed],
        );
        read(out.join("traces").join("log0_ekf.csv"))
    };
    let (n1, n2, n3) =
        (noisy(&tmp.path("n1"), "3"), noisy(&tmp.path("n2"), "3"), noisy(&tmp.path("n3"), "4"));
    assert_eq!(n1, n2, "the same seed gave other readings");
    assert_ne!(n1, n3, "another seed gave the same readings");
    assert_ne!(n1, read(a.join("traces").join("log0_ekf.csv")), "the noise changed nothing");
    // The figures of the traces: the state figures of `run`, per log.
    for f in ["log0_fig2_q1.svg", "log0_fig3_dq1.svg", "log0_fig4_q2.svg", "log0_fig5_dq2.svg"] {
        let svg = read(a.join("figures").join(f));
        assert!(svg.contains("ekf") && svg.contains("arekf"), "{f}: no legend of the estimators");
    }
    // Misuse.
    expect_bad_input(
        &["replay", &precise, "--truth-from", tf],
        &["precise.csv", "sensor.measure", "position"],
    );
    expect_bad_input(&["replay", &plain, "--set", pos, "--decimate", "2"], &["--decimate", "--truth-from"]);
    expect_bad_input(&["replay", &precise, "--set", pos, "--truth-from", "q1=enc1"], &["--truth-from", "q2"]);
    expect_bad_input(
        &["replay", &precise, "--set", pos, "--truth-from", "q1=enc1,q2=enc9"],
        &["precise.csv", "no column `enc9`", "t,u1,u2,enc1,enc2,coarse1"],
    );
    expect_bad_input(
        &["replay", &precise, "--set", pos, "--truth-from", "dq1=enc1"],
        &["`dq1`", "q1=COLUMN"],
    );
    expect_bad_input(
        &["replay", &precise, "--set", pos, "--truth-from", tf, "--decimate", "0"],
        &["--decimate 0"],
    );
    expect_bad_input(
        &["replay", &precise, "--set", pos, "--truth-from", tf, "--estimator", "truth"],
        &["truth", "precise.csv"],
    );
}

/// A scenario's `[replay.columns]` table is `--map` written down: the export of a log, read
/// through it, replays to the log's estimates bit for bit; a `--map` entry wins over the
/// table's for the same quantity; an unknown quantity, an unknown key of an entry and a bad
/// scale are one-line errors naming the key.
#[test]
fn a_scenario_columns_table_maps_an_export_as_map_does() {
    let tmp = TempDir::new("replay-columns");
    let mut log = String::from("t,u1,u2,y1,y2\n");
    let mut export = String::from("time_s,tau1,tau2,pos1_x2,pos2_x2,pos2_x4,temp_c\n");
    for i in 0..150 {
        let t = i as f64 * 0.005 + if i % 6 == 1 { 0.002 } else { 0.0 };
        let (u1, u2) = (10.0 + (t * 2.5).sin(), 4.0 * (t * 1.5).cos());
        let (y1, y2) = (0.25 * (t * 1.2).sin(), 0.1 - 0.15 * t.cos());
        let _ = writeln!(log, "{t},{u1},{u2},{y1},{y2}");
        let _ = writeln!(export, "{t},{u1},{u2},{},{},{},39", 2.0 * y1, 2.0 * y2, 4.0 * y2);
    }
    let (log, export) = (tmp.file("log.csv", &log), tmp.file("export.csv", &export));
    let scenario = tmp.file(
        "driver.toml",
        "[sensor]\nmeasure = \"position\"\n\n[replay.columns]\nt = \"time_s\"\nu1 = \"tau1\"\nu2 = { column = \"tau2\" }\n\
         y1 = { column = \"pos1_x2\", scale = 0.5 }\ny2 = { column = \"pos2_x2\", scale = 0.5 }\n",
    );
    let (a, b, c) = (tmp.path("a"), tmp.path("b"), tmp.path("c"));
    let est = ["--estimator", "ekf", "--estimator", "arekf", "--traces"];
    let mut args = vec!["replay", log.as_str(), "--set", "sensor.measure=position", "--out", s(&a)];
    args.extend(est);
    ok(&args);
    let mut args = vec!["replay", export.as_str(), "--scenario", scenario.as_str(), "--out", s(&b)];
    args.extend(est);
    ok(&args);
    // --map's y2 (another column, another scale: the same values) wins over the table's.
    let mut args = vec!["replay", export.as_str(), "--scenario", &scenario, "--map", "y2=pos2_x4*0.25"];
    args.extend(["--out", s(&c)]);
    args.extend(est);
    ok(&args);
    for f in ["log0_ekf.csv", "log0_arekf.csv"] {
        let want = read(a.join("traces").join(f));
        assert_eq!(want, read(b.join("traces").join(f)), "{f}: [replay.columns] differs from the log");
        assert_eq!(want, read(c.join("traces").join(f)), "{f}: --map over [replay.columns] differs");
    }
    let manifest = read(b.join("manifest.json"));
    assert!(manifest.contains("pos1_x2"), "the manifest does not record [replay.columns]");
    // Without the table (and without --map) the export's names are unknown columns.
    expect_bad_input(
        &["replay", &export, "--set", "sensor.measure=position"],
        &["export.csv", "unknown column `time_s`"],
    );
    // A mapped column the file lacks names the table as its source.
    expect_bad_input(
        &["replay", &export, "--scenario", &scenario, "--set", "replay.columns.y1=\"pos1\""],
        &["export.csv", "no column `pos1`", "[replay.columns]", "time_s,tau1"],
    );
    let bad = [
        ("[replay.columns]\nz9 = \"a\"\n", vec!["replay.columns.z9", "y1"]),
        ("[replay.columns]\ny1 = { column = \"a\", scal = 2 }\n", vec!["replay.columns.y1", "scal"]),
        (
            "[replay.columns]\ny1 = { column = \"a\", scale = 0 }\n",
            vec!["replay.columns.y1.scale", "other than 0"],
        ),
        ("[replay.columns]\ny1 = 3\n", vec!["replay.columns.y1", "column name"]),
        ("[replay]\ncolums = { y1 = \"a\" }\n", vec!["replay", "colums"]),
    ];
    for (k, (text, needles)) in bad.into_iter().enumerate() {
        let file = tmp.file(&format!("bad{k}.toml"), text);
        expect_bad_input(&["replay", &log, "--scenario", &file], &needles);
    }
}
