//! The subcommands, as library functions the binary calls (so tests can call them too).

use crate::aggregate::{AggregateRow, PairedRow, aggregate};
use crate::cli::{CommonArgs, RunArgs};
use crate::longrun::{self, OutputLock};
use crate::output::manifest::{CellTiming, Manifest, Shard, Versions};
use crate::output::{self, Publisher};
use crate::registry::Registry;
use crate::runner::Plan;
use crate::scenario::{Grid, ScenarioSource};
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Most seeds one command may ask for.
pub const MAX_SEEDS: u64 = 10_000_000;

/// Estimators run when none is given.
pub const DEFAULT_ESTIMATORS: [&str; 2] = ["ekf", "arekf"];

/// Builds the plan of `run`/`sweep` from the common options and a grid.
///
/// # Errors
/// Any bad input, named.
pub fn plan(registry: &Registry, common: &CommonArgs, grid: Grid) -> Result<Plan> {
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
    let timeouts = crate::plugin::Timeouts::parse(&common.plugin_timeout)?;
    Plan::new_with(
        registry,
        &source,
        &common.sets,
        grid,
        estimators,
        (common.seed..=last).collect(),
        timeouts,
    )
}

/// How [`run`] ended.
#[derive(Debug)]
pub enum RunOutcome {
    /// Published: the comparison table text and the folder.
    Done {
        /// The comparison table.
        table: String,
        /// The output folder.
        out: PathBuf,
    },
    /// Stopped by SIGINT/SIGTERM before every run finished: nothing was published, the
    /// staging folder and the lock are gone, the folder holds what it held before.
    Stopped {
        /// Runs finished when it stopped.
        done: usize,
        /// Runs of the command.
        total: usize,
        /// The output folder.
        out: PathBuf,
    },
}

/// `run`: runs the plan, publishes the outputs (under the folder's lock, all files at once),
/// returns the comparison table text and the folder. Progress and stop as in `sweep`
/// ([`crate::longrun`]): a progress line on stderr, and after Ctrl-C or SIGTERM no new run is
/// started, the runs in flight finish and nothing is published.
///
/// # Errors
/// Bad input, a folder in use, or an output folder that cannot be written.
pub fn run(registry: &Registry, args: &RunArgs) -> Result<RunOutcome> {
    let plan = plan(registry, &args.common, Grid::default())?;
    let out = args.out.clone().unwrap_or_else(|| Path::new("results").join(&plan.scenario_name));
    output::prepare_dir(&out)?;
    // The handlers are in place before the lock and the staging folder exist, so a stop
    // always removes both (the publisher and the lock are dropped on the way out).
    let stop = longrun::stop_flag();
    let lock = OutputLock::acquire(&out, args.force_lock)?;
    longrun::refuse_unfinished(&out)?;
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
    let jobs = plan.jobs();
    let progress = longrun::Progress::new("run", jobs.len(), 0);
    let finished = AtomicUsize::new(0);
    let tick = |k: usize| {
        finished.fetch_max(k, Ordering::Relaxed);
        progress.tick(k);
    };
    let records = plan.run_jobs_until(&jobs, args.common.jobs, traces, stop, &tick);
    progress.finish();
    let Some(records) = records? else {
        let done = finished.load(Ordering::Relaxed);
        drop(publisher);
        drop(lock);
        return Ok(RunOutcome::Stopped { done, total: jobs.len(), out });
    };
    let (rows, paired) = aggregate(&records, plan.cells.len(), &plan.estimators);
    let labels = plan.labels();
    let name = &plan.scenario_name;
    publisher.add("summary.csv", output::summary_csv(name, &labels, &records).as_bytes())?;
    publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, &rows).as_bytes())?;
    publisher.add("paired.csv", output::paired_csv(name, &labels, &paired).as_bytes())?;
    publisher.add("timing.csv", output::timing_csv(name, &labels, &records).as_bytes())?;
    if args.traces {
        output::figures::plot_traces(publisher.dir())?;
    }
    publisher.publish(manifest(&plan, None))?;
    drop(lock);
    Ok(RunOutcome::Done { table: table(&plan, &rows, &paired, 0), out })
}

/// The manifest: resolved scenario, grid, cells, seeds, versions, git revision (and the
/// shard); the publish adds the list of files.
pub fn manifest(plan: &Plan, shard: Option<(usize, usize)>) -> Manifest {
    let plugin = plan.specs.iter().any(|s| matches!(s, crate::registry::EstimatorSpec::Plugin(_)));
    Manifest {
        versions: Versions::current(),
        command: None,
        scenario: plan.base.clone(),
        grid: plan.grid.axes.clone(),
        cells: plan.labels(),
        cell_timing: plan
            .cells
            .iter()
            .map(|c| CellTiming {
                steps: c.timing.steps,
                substeps: c.timing.substeps,
                plant_timestep: c.timing.timestep,
            })
            .collect(),
        estimators: plan.estimators.clone(),
        estimator_specs: plugin.then(|| plan.specs.iter().map(|s| s.argument()).collect()),
        seeds: plan.seeds.clone(),
        plant_overrides: plan.plant_overrides.clone(),
        shard: shard.map(Shard::new),
        metric: None,
        traces: false,
        files: None,
    }
}

/// The readable comparison table of one cell (see [`crate::table`]): statistics per
/// estimator, the paired comparison with the first estimator on the seeds where both
/// completed, and the seeds where only one of a pair diverged; at most 100 columns wide.
pub fn table(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow], cell: usize) -> String {
    crate::table::cell_text(plan, &crate::table::Lookup::new(rows, paired), cell)
}
