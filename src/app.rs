//! The subcommands, as library functions the binary calls (so tests can call them too).

use crate::aggregate::{AggregateRow, PairedRow, aggregate, unit};
use crate::cli::{CommonArgs, RunArgs};
use crate::longrun::OutputLock;
use crate::output::{self, Publisher};
use crate::runner::Plan;
use crate::scenario::{Grid, ScenarioSource};
use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Most seeds one command may ask for.
pub const MAX_SEEDS: u64 = 10_000_000;

/// Estimators run when none is given.
pub const DEFAULT_ESTIMATORS: [&str; 2] = ["ekf", "arekf"];

/// Builds the plan of `run`/`sweep` from the common options and a grid.
///
/// # Errors
/// Any bad input, named.
pub fn plan(common: &CommonArgs, grid: Grid) -> Result<Plan> {
    let source = ScenarioSource::load(&common.scenario)?;
    let estimators = if common.estimators.is_empty() {
        DEFAULT_ESTIMATORS.iter().map(|s| s.to_string()).collect()
    } else {
        common.estimators.clone()
    };
    if common.jobs > crate::runner::MAX_THREADS {
        return Err(Error::Usage(format!(
            "--jobs {} is more than {}",
            common.jobs,
            crate::runner::MAX_THREADS
        )));
    }
    if common.seeds == 0 {
        return Err(Error::Usage("--seeds must be at least 1".into()));
    }
    let last = common
        .seed
        .checked_add(common.seeds - 1)
        .ok_or_else(|| Error::Usage("--seed + --seeds − 1 exceeds the largest seed".into()))?;
    if common.seeds > MAX_SEEDS {
        return Err(Error::Usage(format!("--seeds {} is more than {MAX_SEEDS}", common.seeds)));
    }
    Plan::new(&source, &common.sets, grid, estimators, (common.seed..=last).collect())
}

/// `run`: runs the plan, publishes the outputs (under the folder's lock, all files at once),
/// returns the comparison table text and the folder.
///
/// # Errors
/// Bad input, a folder in use, or an output folder that cannot be written.
pub fn run(args: &RunArgs) -> Result<(String, std::path::PathBuf)> {
    let plan = plan(&args.common, Grid::default())?;
    let out = args.out.clone().unwrap_or_else(|| Path::new("results").join(&plan.scenario_name));
    output::prepare_dir(&out)?;
    let lock = OutputLock::acquire(&out, args.force_lock)?;
    let publisher = Publisher::new(&out)?;
    // Traces and figures are written into the staging folder and published with the rest;
    // those of an earlier command are removed only if its manifest lists them.
    let traces = if args.traces {
        let dir = publisher.dir().join("traces");
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Some(publisher.dir())
    } else {
        None
    };
    let records = plan.run_jobs(&plan.jobs(), args.common.jobs, traces)?;
    let (rows, paired) = aggregate(&records, plan.cells.len(), &plan.estimators);
    let labels = plan.labels();
    let name = &plan.scenario_name;
    let mut summary = output::summary_header();
    for r in &records {
        summary.push_str(&output::summary_row(name, &labels[r.cell], r));
    }
    publisher.add("summary.csv", summary.as_bytes())?;
    publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, &rows).as_bytes())?;
    publisher.add("paired.csv", output::paired_csv(name, &labels, &paired).as_bytes())?;
    publisher.add("timing.csv", output::timing_csv(name, &labels, &records).as_bytes())?;
    if args.traces {
        output::figures::plot_traces(publisher.dir())?;
    }
    publisher.publish(manifest_value(&plan, None))?;
    drop(lock);
    Ok((table(&plan, &rows, &paired, 0), out))
}

/// The manifest: resolved scenario, grid, cells, seeds, versions, git revision (and the
/// shard); the publish adds the list of files.
pub fn manifest_value(plan: &Plan, shard: Option<(usize, usize)>) -> serde_json::Value {
    let mut m = serde_json::json!({
        "tool": "arekf-bench",
        "version": env!("CARGO_PKG_VERSION"),
        "mujoco": mujoco_rs::mujoco_version(),
        "mujoco_rs": "7.0.0",
        "git_revision": env!("AREKF_GIT_REVISION"),
        "scenario": plan.base,
        "grid": plan.grid.axes.iter().map(|a| serde_json::json!({"key": a.key, "values": a.values})).collect::<Vec<_>>(),
        "cells": plan.labels(),
        "cell_timing": plan.cells.iter().map(|c| serde_json::json!({
            "steps": c.timing.steps,
            "substeps": c.timing.substeps,
            "plant_timestep": c.timing.timestep,
        })).collect::<Vec<_>>(),
        "estimators": plan.estimators,
        "seeds": plan.seeds,
    });
    if let Some((i, n)) = shard {
        m["shard"] = serde_json::json!({"index": i, "count": n});
    }
    m
}

/// The readable comparison table of one cell: mean ± 95% CI per estimator, then the paired
/// ratio of each estimator to the first one (mean ratio and win rate over common seeds).
pub fn table(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow], cell: usize) -> String {
    let c = &plan.cells[cell];
    let sc = &c.scenario;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scenario {} ({} seeds, T = {} s, Ts = {} ms, plant {:?}, {} plant steps per period){}",
        plan.scenario_name,
        plan.seeds.len(),
        sc.duration,
        sc.ts * 1e3,
        sc.plant.engine,
        c.timing.substeps,
        if c.label.is_empty() { String::new() } else { format!(", cell {}", c.label) }
    );
    let _ = writeln!(
        s,
        "mean ± 95% CI over seeds (a diverged run counts the steps before it); ratio = mean of per-seed ratios to {}\n\
         over the [n] seeds where neither diverged; win = share of seeds better (lower, or not diverged), ties half",
        plan.estimators[0]
    );
    let mut header = format!("{:<22}", "metric");
    for e in &plan.estimators {
        let _ = write!(header, " {:>22}", e);
    }
    for e in plan.estimators.iter().skip(1) {
        let _ = write!(header, " {:>24}", format!("{e}/{} [n] win", plan.estimators[0]));
    }
    let _ = writeln!(s, "{header}");
    let metrics = crate::aggregate::AGGREGATED.iter().chain(&["diverged"]);
    for m in metrics {
        let label = if unit(m).is_empty() { m.to_string() } else { format!("{m} [{}]", unit(m)) };
        let mut line = format!("{label:<22}");
        let mut any = false;
        for e in &plan.estimators {
            let r = rows.iter().find(|r| r.cell == cell && r.estimator == *e && r.metric == *m);
            let cellv = match r {
                Some(r) if r.stats.n > 0 => {
                    any = true;
                    if r.stats.ci95.is_finite() {
                        format!("{} ± {}", sig(r.stats.mean), sig(r.stats.ci95))
                    } else {
                        sig(r.stats.mean)
                    }
                }
                _ => "-".into(),
            };
            let _ = write!(line, " {cellv:>22}");
        }
        for e in plan.estimators.iter().skip(1) {
            let p = paired.iter().find(|p| {
                p.cell == cell && p.estimator == *e && p.baseline == plan.estimators[0] && p.metric == *m
            });
            let v = match p {
                Some(p) => paired_cell(p),
                _ => "-".into(),
            };
            let _ = write!(line, " {v:>24}");
        }
        if any {
            let _ = writeln!(s, "{line}");
        }
    }
    s
}

/// `ratio [n] win%` of a paired comparison (`-` for the ratio when no seed completed in both).
pub fn paired_cell(p: &PairedRow) -> String {
    let ratio = if p.ratio.n > 0 { format!("{:.3}", p.ratio.mean) } else { "-".into() };
    let win = if p.win_rate.is_finite() { format!("{:.0}%", 100.0 * p.win_rate) } else { "-".into() };
    format!("{ratio} [{}] {win}", p.ratio.n)
}

/// Four significant digits, compact.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor();
    if (-3.0..4.0).contains(&mag) {
        let decimals = (3.0 - mag).max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}
