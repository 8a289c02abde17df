//! `run --traces` on an arm with n joints (docs/outputs.md, docs/arms.md): one trace per run
//! with per-joint columns named from the model file, values that agree with `summary.csv`, the
//! learned extras of `dekf`, `dmekf` and `imm`, the same bytes whatever `--jobs`, and the figures
//! as small multiples.

use crate::support::{TempDir, ok, read, s};
use std::collections::HashMap;
use std::path::Path;

/// A trace CSV as its header and columns by name.
fn columns(path: &Path) -> (Vec<String>, HashMap<String, Vec<f64>>) {
    let text = read(path);
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let mut cols: HashMap<String, Vec<f64>> = header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), header.len(), "{}: ragged row {line}", path.display());
        for (h, f) in header.iter().zip(fields) {
            cols.get_mut(h).unwrap().push(f.parse().unwrap_or_else(|_| panic!("{h}: `{f}`")));
        }
    }
    (header, cols)
}

/// The value of `column` in the row of `summary.csv` of `estimator`.
fn summary_value(dir: &Path, estimator: &str, column: &str) -> f64 {
    let text = read(dir.join("summary.csv"));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (e, c) = (
        header.iter().position(|h| *h == "estimator").unwrap(),
        header.iter().position(|h| *h == column).unwrap(),
    );
    let row = lines.map(|l| l.split(',').collect::<Vec<_>>()).find(|r| r[e] == estimator).unwrap();
    row[c].parse().unwrap()
}

const PANDA_JOINTS: [&str; 7] = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"];

/// The Panda's traces: per-joint columns named from the file, err_q and the ANEES of
/// `summary.csv` recomputed from the trace, the extras of the augmented filters (m̂2 of
/// `dmekf` ends near the plant's end-effector mass), the same bytes with 1 and 2 jobs, and the
/// figures written.
#[test]
fn panda_traces_have_named_columns_agree_with_the_summary_and_draw() {
    let tmp = TempDir::new("joint-traces");
    let run = |jobs: &str, out: &Path| {
        ok(&[
            "run",
            "--scenario",
            "panda-payload",
            "--estimator",
            "ekf",
            "--estimator",
            "dekf",
            "--estimator",
            "dmekf",
            "--estimator",
            "imm",
            "--estimator",
            "raw",
            "--seeds",
            "1",
            "--set",
            "duration=3",
            "--jobs",
            jobs,
            "--traces",
            "--out",
            s(out),
        ])
    };
    let (a, b) = (tmp.path("a"), tmp.path("b"));
    run("1", &a);
    run("2", &b);
    for name in ["ekf", "dekf", "dmekf", "imm", "raw"] {
        let file = format!("traces/{name}_seed0.csv");
        assert!(read(a.join(&file)) == read(b.join(&file)), "{file} depends on --jobs");
    }

    let (header, ekf) = columns(&a.join("traces/ekf_seed0.csv"));
    let named = |prefix: &str| PANDA_JOINTS.map(|j| format!("{prefix}{j}"));
    let mut expected = vec!["t".to_owned()];
    for prefix in ["q_", "dq_"] {
        expected.extend(named(prefix));
    }
    expected.extend((1..=14).map(|i| format!("y{i}")));
    for prefix in ["q_hat_", "dq_hat_", "p_q_", "p_dq_", "q_d_", "u_", "d_"] {
        expected.extend(named(prefix));
    }
    expected.push("robust".into());
    expected.extend(named("sigma_"));
    expected.extend(named("u_applied_"));
    expected.extend(["nees", "nis"].map(str::to_owned));
    expected.extend((1..=14).map(|i| format!("w{i}")));
    assert_eq!(header, expected);

    // err_q = √(mean over joints of each joint's mean squared error) = the RMS of every
    // q error of the trace (one row per step, every step of the run).
    let steps = ekf["t"].len();
    assert_eq!(steps.to_string(), summary_value(&a, "ekf", "steps").to_string());
    let (mut sse_q, mut nees) = (0.0, 0.0);
    for j in PANDA_JOINTS {
        for (x, xhat) in ekf[&format!("q_{j}")].iter().zip(&ekf[&format!("q_hat_{j}")]) {
            sse_q += (xhat - x).powi(2);
        }
    }
    for v in &ekf["nees"] {
        nees += v / 14.0;
    }
    let err_q = (sse_q / (7 * steps) as f64).sqrt();
    let want = summary_value(&a, "ekf", "err_q");
    assert!((err_q - want).abs() <= 1e-12 * want, "trace {err_q} vs summary {want}");
    let anees = nees / steps as f64;
    let want = summary_value(&a, "ekf", "anees");
    assert!((anees - want).abs() <= 1e-12 * want, "trace ANEES {anees} vs summary {want}");
    // |L⁻¹ν|² = νᵀ S⁻¹ ν = m · NIS per component, row by row, and the ANIS is the NIS's mean.
    let mut nis_sum = 0.0;
    for (k, &nis) in ekf["nis"].iter().enumerate() {
        let w2: f64 = (1..=14).map(|i| ekf[&format!("w{i}")][k].powi(2)).sum();
        assert!((w2 - 14.0 * nis).abs() <= 1e-9 * w2, "row {k}: |w|² {w2} vs 14 NIS {}", 14.0 * nis);
        nis_sum += nis;
    }
    let want = summary_value(&a, "ekf", "anis");
    assert!((nis_sum / steps as f64 - want).abs() <= 1e-12 * want, "trace ANIS vs summary {want}");
    // The applied torque is u within the motors' limits (12 N·m on the wrist).
    for (u, applied) in ekf["u_joint7"].iter().zip(&ekf["u_applied_joint7"]) {
        assert!((applied - u.clamp(-12.0, 12.0)).abs() < 1e-9, "{u} → {applied}");
    }

    // The learned extras.
    let (h, dekf) = columns(&a.join("traces/dekf_seed0.csv"));
    assert!(named("d_hat_").iter().all(|c| h.contains(c)), "{h:?}");
    assert!(!h.contains(&"m2_hat".to_owned()));
    // Without a payload state d̂ takes up the payload's gravity torque: the shoulder-lift
    // joint's estimate ends far from 0.
    assert!(dekf["d_hat_joint2"].last().unwrap().abs() > 1.0, "{:?}", dekf["d_hat_joint2"].last());
    let (h, dmekf) = columns(&a.join("traces/dmekf_seed0.csv"));
    assert!(named("d_hat_").iter().all(|c| h.contains(c)));
    let (m_hat, m_true) = (*dmekf["m2_hat"].last().unwrap(), dmekf["m2_true"][0]);
    println!("dmekf: m2_hat {} → {m_hat}, m2_true {m_true}", dmekf["m2_hat"][0]);
    // The plant's end-effector mass is the file's plus the 2 kg payload; m̂2 starts at the
    // tuning's m2_0 and ends within 0.1 kg of it.
    assert!(dmekf["m2_true"].iter().all(|m| m.to_bits() == m_true.to_bits()) && m_true > 2.0, "{m_true}");
    assert!((m_hat - m_true).abs() < 0.1, "m̂2 = {m_hat} vs {m_true}");
    assert!((m_hat - m_true).abs() < 0.5 * (dmekf["m2_hat"][0] - m_true).abs(), "m̂2 does not converge");
    let (h, imm) = columns(&a.join("traces/imm_seed0.csv"));
    assert!(h.iter().any(|c| c == "mu1") && h.contains(&"m2_hat".to_owned()));
    let modes = h.iter().filter(|c| c.starts_with("mu")).count();
    for (k, _) in imm["t"].iter().enumerate() {
        let sum: f64 = (1..=modes).map(|i| imm[&format!("mu{i}")][k]).sum();
        assert!((sum - 1.0).abs() < 1e-9, "row {k}: Σμ = {sum}");
    }
    // A baseline without a covariance: NaN variances, NEES and whitened innovations.
    let (_, raw) = columns(&a.join("traces/raw_seed0.csv"));
    assert!(raw["p_q_joint1"].iter().chain(&raw["nees"]).chain(&raw["w1"]).all(|v| v.is_nan()));

    // The figures: small multiples per joint, and consistency and learned figures.
    for f in ["seed0_q", "seed0_dq", "seed0_sigma", "seed0_u", "seed0_ekf_consistency", "dmekf_seed0_learned"]
    {
        let svg = read(a.join(format!("figures/{f}.svg")));
        assert!(svg.contains("</svg>"), "{f}");
        assert!(!svg.contains("NaN"), "{f}");
    }
    let q = read(a.join("figures/seed0_q.svg"));
    for j in PANDA_JOINTS {
        assert!(q.contains(&format!("q_{j} [rad]")), "no panel of {j}");
    }
    let consistency = read(a.join("figures/seed0_ekf_consistency.svg"));
    assert!(consistency.contains("χ²(14)") && consistency.contains("dq_joint7 [rad/s]"));
    assert!(!a.join("figures/seed0_raw_consistency.svg").exists());
    assert!(read(a.join("figures/dekf_seed0_learned.svg")).contains("joint2 torque"));
    // `plot` redraws the same figures from the traces.
    let before = read(a.join("figures/seed0_u.svg"));
    std::fs::remove_dir_all(a.join("figures")).unwrap();
    ok(&["plot", s(&a)]);
    assert!(read(a.join("figures/seed0_u.svg")) == before);
}

/// The UR5e in position-only mode: its joint names (from robosuite's file) head the columns,
/// with m = n readings and whitened components.
#[test]
fn ur5e_position_traces_name_its_joints() {
    let tmp = TempDir::new("joint-traces-ur5e");
    let out = tmp.path("o");
    ok(&[
        "run",
        "--scenario",
        "ur5e-nominal",
        "--estimator",
        "ekf",
        "--seeds",
        "1",
        "--set",
        "duration=0.5",
        "--set",
        "sensor.measure=\"position\"",
        "--traces",
        "--out",
        s(&out),
    ]);
    let (header, cols) = columns(&out.join("traces/ekf_seed0.csv"));
    let n = header.iter().filter(|h| h.starts_with("q_hat_")).count();
    assert_eq!(n, 6, "{header:?}");
    assert!(header.contains(&"y6".to_owned()) && !header.contains(&"y7".to_owned()));
    assert!(header.contains(&"w6".to_owned()) && !header.contains(&"w7".to_owned()));
    assert!(header[1].starts_with("q_") && header[1] != "q_1", "{}", header[1]);
    assert!(cols["w1"].iter().all(|v| v.is_finite()));
    assert!(out.join("figures/seed0_ekf_consistency.svg").exists());
}
