//! Writes sample charts of the suite's report (score heatmaps with 16 and 5 scenarios, the
//! mean ± 95% CI chart on linear and log axes, the consistency chart) to a folder, for a look
//! in a viewer:
//!
//! ```text
//! cargo run --example suite_samples -- /tmp/samples
//! ```

use arekf_bench::testing::output::{
    CiChart, CiPoint, ConsistencyChart, ConsistencySeries, HeatCell, ScoreHeatmap, ci_chart_svg,
    consistency_svg, score_heatmap_svg,
};
use arekf_bench::testing::stats::anees_band;

fn main() {
    let Some(dir) = std::env::args_os().nth(1).map(std::path::PathBuf::from) else {
        eprintln!("usage: cargo run --example suite_samples -- FOLDER");
        std::process::exit(2);
    };
    std::fs::create_dir_all(&dir).unwrap();
    let estimators = ["ekf", "arekf", "ukf", "huber", "sagehusa", "raw", "plugin_kf"];
    let scenarios: Vec<String> = [
        "nominal",
        "paper",
        "matched",
        "mass_low",
        "mass_high",
        "friction",
        "outliers",
        "dropouts",
        "quantization",
        "sinusoid",
        "step_disturbance",
        "random_disturbance",
        "torque_limit",
        "constant_ref",
        "fast_sampling",
        "realistic",
    ]
    .map(String::from)
    .into();
    let cells: Vec<Vec<HeatCell>> = (0..estimators.len())
        .map(|r| {
            (0..scenarios.len())
                .map(|c| {
                    let v = 10f64.powf(((r * 7 + c * 3) % 11) as f64 / 5.0 - 1.0);
                    match (r, c) {
                        (3, 1) | (4, 1) => HeatCell { value: f64::INFINITY, diverged: 1.0, failed: (0, 0) },
                        (0, 15) => HeatCell { value: v, diverged: 0.3, failed: (0, 0) },
                        (5, _) => HeatCell { value: 1.0, diverged: 0.0, failed: (0, 0) },
                        _ => HeatCell { value: v, diverged: 0.0, failed: (0, 0) },
                    }
                })
                .collect()
        })
        .collect();
    let map = ScoreHeatmap {
        title: "err_q / err_q(raw), median over 20 seeds".into(),
        value_label: "ratio to raw".into(),
        rows: estimators.map(String::from).into(),
        columns: scenarios.clone(),
        cells,
        centre: 1.0,
    };
    std::fs::write(dir.join("heatmap16.svg"), score_heatmap_svg(&map).unwrap()).unwrap();
    let small = ScoreHeatmap {
        columns: scenarios[..5].to_vec(),
        cells: map.cells.iter().map(|r| r[..5].to_vec()).collect(),
        ..map.clone()
    };
    std::fs::write(dir.join("heatmap5.svg"), score_heatmap_svg(&small).unwrap()).unwrap();
    let points = estimators
        .iter()
        .enumerate()
        .map(|(i, e)| CiPoint {
            label: (*e).into(),
            colour: i,
            mean: if i == 3 { f64::NAN } else { 0.01 * (1.0 + i as f64 * 1.7) },
            ci95: 0.003 * (1.0 + i as f64),
            diverged: if i == 3 {
                1.0
            } else if i == 1 {
                0.1
            } else {
                0.0
            },
        })
        .collect();
    let points: Vec<CiPoint> = points;
    for log_y in [false, true] {
        let chart = CiChart {
            title: "paper: est_rmse_q1, mean ± 95% CI over 20 seeds".into(),
            y_label: "est_rmse_q1 [rad]".into(),
            log_y,
            points: points.clone(),
            reference: Some(("raw".into(), 0.0314)),
        };
        std::fs::write(dir.join(format!("ci_log{log_y}.svg")), ci_chart_svg(&chart).unwrap()).unwrap();
    }
    let series = estimators[..5]
        .iter()
        .enumerate()
        .map(|(i, e)| ConsistencySeries {
            label: (*e).into(),
            colour: i,
            values: (0..scenarios.len())
                .map(|c| 10f64.powf(((i * 5 + c * 2) % 9) as f64 / 2.0 + 0.3))
                .collect(),
            seeds: (0..scenarios.len()).map(|c| if (i + c) % 4 == 3 { 7 } else { 20 }).collect(),
        })
        .collect();
    let chart = ConsistencyChart {
        title: "Consistency: ANEES per filter and scenario".into(),
        scenarios,
        series,
        band: anees_band(4, 20).unwrap(),
        seeds: 20,
        expected: 4.0,
    };
    std::fs::write(dir.join("consistency.svg"), consistency_svg(&chart).unwrap()).unwrap();
    println!("sample charts written to {}", dir.display());
}
