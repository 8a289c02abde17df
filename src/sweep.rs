//! `sweep`: every cell of a grid × estimators × seeds, in parallel, on the long-run engine
//! ([`crate::longrun`]): a lock on the output folder, a journal of finished runs, stop and
//! `--resume`, `--shard I/N`, and one publish of every result file at the end (the output
//! does not depend on `--jobs`, on stops and resumes, or on sharding + `merge`).

use crate::aggregate::{
    AggregateRow, GridStat, PairedRow, RunRecord, aggregate_cell, grid_metrics, grid_stats,
};
use crate::app::manifest;
use crate::longrun::{self, Jobs, Options, Outcome, OutputLock};
use crate::metrics::Metric;
use crate::output::Manifest;
use crate::output::{self, Publisher};
use crate::runner::Plan;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

pub use crate::longrun::parse_shard;

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Run only shard `(i, n)` of the jobs.
    pub shard: Option<(usize, usize)>,
    /// Metric of the report and figures (one of [`crate::aggregate::grid_metrics`]).
    pub metric: Metric,
    /// Continue the journal in the folder.
    pub resume: bool,
    /// Take over a lock that names another host.
    pub force_lock: bool,
    /// Also write one trace CSV per run (`traces/cell{N}_{estimator}_seed{S}.csv`) and the
    /// trace figures.
    pub traces: bool,
}

impl Default for SweepOptions {
    /// All cores, no shard, [`DEFAULT_METRIC`], a new sweep, no traces.
    fn default() -> Self {
        Self {
            threads: 0,
            shard: None,
            metric: DEFAULT_METRIC,
            resume: false,
            force_lock: false,
            traces: false,
        }
    }
}

/// The hidden folder inside a sweep's output folder that collects the traces of journaled
/// runs (kept across stops and `--resume`, moved into `traces/` at the publish).
pub const TRACES_WORK: &str = ".arekf-traces";

/// The default `--metric`, also assumed for a manifest that records none.
pub const DEFAULT_METRIC: Metric = Metric::EstRmseQ1;

/// A sweep's jobs for the engine: the plan's runs, each writing its trace into `traces`
/// when given.
struct SweepJobs<'a> {
    plan: &'a Plan,
    traces: Option<PathBuf>,
}

/// The trace file name of job `i` (`cell{N}_{estimator}_seed{S}.csv`).
fn trace_name(plan: &Plan, i: usize) -> std::ffi::OsString {
    plan.trace_path(Path::new(""), &plan.job(i))
        .file_name()
        .map(std::ffi::OsStr::to_os_string)
        .unwrap_or_default()
}

impl longrun::Jobs for SweepJobs<'_> {
    fn len(&self) -> usize {
        self.plan.job_count()
    }
    fn key(&self, i: usize) -> longrun::JobKey {
        longrun::Jobs::key(self.plan, i)
    }
    fn run(&self, i: usize) -> Result<RunRecord> {
        let path = self.traces.as_ref().map(|d| d.join(trace_name(self.plan, i)));
        self.plan.run_job(&self.plan.job(i), path.as_deref())
    }
}

/// The manifest a sweep (or shard, or merge) publishes: the plan's, with the report's
/// metric and, for a sweep with traces, `traces: true`.
fn sweep_manifest(plan: &Plan, shard: Option<(usize, usize)>, metric: Metric, traces: bool) -> Manifest {
    Manifest { metric: Some(metric.name().to_string()), traces, ..manifest(plan, shard) }
}

/// How a sweep ended.
#[derive(Debug)]
pub enum SweepOutcome {
    /// Published; the text for the terminal.
    Done(String),
    /// Stopped by a signal; `done` of `total` runs are in the journal.
    Stopped {
        /// Runs in the journal.
        done: usize,
        /// Runs of the sweep (or shard).
        total: usize,
    },
}

/// The grid metric named `name` ([`crate::aggregate::grid_metrics`]).
fn grid_metric(name: &str) -> Result<Metric> {
    Metric::parse(name).filter(|m| grid_metrics().any(|g| g == *m)).ok_or_else(|| {
        let names: Vec<&str> = grid_metrics().map(Metric::name).collect();
        Error::Usage(format!("--metric `{name}`: expected one of {}", names.join(", ")))
    })
}

/// Runs a sweep (or one shard of it) into `out`.
///
/// # Errors
/// Bad input, a folder in use, a plan that differs when resuming, or I/O, named; a diverging
/// run is a flagged row, not an error.
pub fn sweep(plan: &Plan, out: &Path, opts: &SweepOptions) -> Result<SweepOutcome> {
    grid_metric(opts.metric.name())?;
    output::prepare_dir(out)?;
    let lock = OutputLock::acquire(out, opts.force_lock)?;
    // The report's metric is not part of the plan (a resume may change it); traces are.
    let plan_json =
        Manifest { command: Some("sweep".into()), traces: opts.traces, ..manifest(plan, opts.shard) };
    let work = out.join(TRACES_WORK);
    let traces = if opts.traces {
        // Traces of an unfinished sweep are kept for its resume; otherwise start empty.
        let unfinished = out.join(longrun::PLAN_FILE).exists() && out.join(longrun::JOURNAL_FILE).exists();
        if !unfinished {
            let _ = std::fs::remove_dir_all(&work);
        }
        if unfinished && !opts.resume {
            None // the engine refuses the folder below
        } else {
            std::fs::create_dir_all(&work).map_err(|e| Error::io(&work, e))?;
            Some(work.clone())
        }
    } else {
        None
    };
    let jobs = SweepJobs { plan, traces };
    let run = Options { out, threads: opts.threads, shard: opts.shard, resume: opts.resume, what: "sweep" };
    let records = match longrun::execute(&jobs, &plan_json, &lock, &run)? {
        Outcome::Done(records) => records,
        Outcome::Stopped { done, total } => return Ok(SweepOutcome::Stopped { done, total }),
    };
    let publisher = Publisher::new(out)?;
    stage_runs(&publisher, plan, &records)?;
    if opts.traces {
        let range = longrun::shard_range(plan.job_count(), opts.shard);
        gather_traces(&publisher, plan, range, &work, true)?;
        output::figures::plot_traces(publisher.dir())?;
    }
    let text = if let Some((i, n)) = opts.shard {
        format!("shard {i}/{n}: {} written to {}\n", output::count(records.len(), "run"), out.display())
    } else {
        let (rows, paired) = aggregate_in_order(plan, &records);
        let stats = grid_stats(&records, plan.cells.len(), &plan.estimators, opts.metric);
        stage_reports(&publisher, plan, &rows, &paired, &stats, opts.metric)?;
        report_text(plan, &rows, &paired)
    };
    publisher.publish(sweep_manifest(plan, opts.shard, opts.metric, opts.traces))?;
    longrun::clear(out);
    let _ = std::fs::remove_dir_all(&work);
    drop(lock);
    Ok(SweepOutcome::Done(text))
}

/// Stages the traces of jobs `range` from folder `from` into `traces/`: by a rename when
/// `by_rename` (the sweep's own work folder), else by a hard link or a copy (a shard's).
///
/// # Errors
/// A trace that is missing, named, or I/O.
fn gather_traces(
    publisher: &Publisher,
    plan: &Plan,
    range: std::ops::Range<usize>,
    from: &Path,
    by_rename: bool,
) -> Result<()> {
    let to = publisher.dir().join("traces");
    std::fs::create_dir_all(&to).map_err(|e| Error::io(&to, e))?;
    for i in range {
        let name = trace_name(plan, i);
        let (src, dst) = (from.join(&name), to.join(&name));
        if !src.is_file() {
            return Err(Error::Usage(format!("{}: missing (the trace of a finished run)", src.display())));
        }
        let moved = if by_rename {
            std::fs::rename(&src, &dst)
        } else {
            std::fs::hard_link(&src, &dst).or_else(|_| std::fs::copy(&src, &dst).map(|_| ()))
        };
        moved.map_err(|e| Error::io(&dst, e))?;
    }
    Ok(())
}

/// Aggregates records in job order (cell-major), one cell at a time.
fn aggregate_in_order(plan: &Plan, records: &[RunRecord]) -> (Vec<AggregateRow>, Vec<PairedRow>) {
    let (mut rows, mut paired) = (Vec::new(), Vec::new());
    let mut start = 0;
    while start < records.len() {
        let cell = records[start].cell;
        let end = start + records[start..].iter().take_while(|r| r.cell == cell).count();
        // This cell only: the cost per cell does not grow with the cells before it.
        let (r, p) = aggregate_cell(&records[start..end], cell, &plan.estimators);
        rows.extend(r);
        paired.extend(p);
        start = end;
    }
    (rows, paired)
}

/// Stages `summary.csv` and `timing.csv` of `records` (in job order).
fn stage_runs(publisher: &Publisher, plan: &Plan, records: &[RunRecord]) -> Result<()> {
    let labels = plan.labels();
    let name = &plan.scenario_name;
    publisher.add("summary.csv", output::summary_csv(name, &labels, records).as_bytes())?;
    publisher.add("timing.csv", output::timing_csv(name, &labels, records).as_bytes())
}

/// Stages aggregate, paired, report.md and the grid figures.
fn stage_reports(
    publisher: &Publisher,
    plan: &Plan,
    rows: &[AggregateRow],
    paired: &[PairedRow],
    stats: &[GridStat],
    metric: Metric,
) -> Result<()> {
    let labels = plan.labels();
    let name = &plan.scenario_name;
    publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, rows).as_bytes())?;
    publisher.add("paired.csv", output::paired_csv(name, &labels, paired).as_bytes())?;
    publisher.add("report.md", report_markdown(plan, rows, paired, stats, metric).as_bytes())?;
    output::figures::plot_grid(publisher.dir(), plan, stats, metric)?;
    Ok(())
}

fn report_text(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow]) -> String {
    let lookup = crate::table::Lookup::new(rows, paired);
    let mut s = String::new();
    for c in 0..plan.cells.len() {
        s.push_str(&crate::table::cell_text(plan, &lookup, c));
        s.push('\n');
    }
    s
}

/// The markdown report: one table of the chosen metric over the grid (the figures' median
/// over seeds with a diverged seed as +∞, with its interval, and the divergence rate per
/// estimator; paired ratio to the first estimator), then each cell's tables — the same
/// tables `sweep` prints (mean ± CI), formatted by [`crate::table`].
pub fn report_markdown(
    plan: &Plan,
    rows: &[AggregateRow],
    paired: &[PairedRow],
    stats: &[GridStat],
    metric: Metric,
) -> String {
    use std::fmt::Write as _;
    let lookup = crate::table::Lookup::new(rows, paired);
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep report: scenario `{}`\n", plan.scenario_name);
    let _ = writeln!(
        s,
        "{} × {} × {} (seeds {}–{}). Over the grid, as in the figures: the median over seeds with a diverged seed counted as ∞ (so ∞ when half the seeds or more diverged) and its 95% interval [low, high] (order statistics; the range below 6 seeds); diverged = share of seeds with its 95% Wilson interval; ratio = mean of per-seed ratios to `{}` over the [n] seeds where both completed; win = share of those seeds with the lower value, ties half. Each cell's tables give the mean ± 95% CI over seeds instead, in which a diverged run counts the steps before it.\n",
        output::count(plan.cells.len(), "cell"),
        output::count(plan.estimators.len(), "estimator"),
        output::count(plan.seeds.len(), "seed"),
        plan.seeds.first().copied().unwrap_or(0),
        plan.seeds.last().copied().unwrap_or(0),
        plan.estimators[0]
    );
    if metric == Metric::Diverged {
        let _ = writeln!(s, "## Divergence rate over the grid\n");
    } else {
        let _ = writeln!(s, "## `{metric}` over the grid: median, diverged = ∞\n");
    }
    s.push_str(&crate::table::grid_table(plan, &lookup, stats, metric).markdown());
    let _ = writeln!(s, "\n## Each cell\n");
    for c in 0..plan.cells.len() {
        s.push_str(&crate::table::cell_markdown(plan, &lookup, c));
        s.push('\n');
    }
    s
}

/// Parses a `summary.csv` back into records; `key(i)` is the identity of the i-th row the
/// file must hold (`n` rows). Floats were written in shortest round-trip form, so the values
/// are bit-identical to the originals.
///
/// # Errors
/// A malformed file, or rows that are not exactly the expected ones, named.
pub fn read_summary(path: &Path, keys: &[longrun::JobKey]) -> Result<Vec<RunRecord>> {
    let bad = |m: String| Error::Usage(format!("{}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let rows: Vec<output::SummaryRow> = output::read_csv(&text, "summary.csv").map_err(bad)?;
    let mut out = Vec::with_capacity(keys.len());
    for (k, row) in rows.iter().enumerate() {
        let line = k + 2;
        let Some(key) = keys.get(k) else {
            return Err(bad(format!(
                "row {line}: an extra row (this shard holds {})",
                output::count(keys.len(), "run")
            )));
        };
        if (row.scenario.as_str(), row.cell.as_str(), row.estimator.as_str(), row.seed)
            != (key.scenario.as_str(), key.cell.as_str(), key.estimator.as_str(), key.seed)
        {
            return Err(bad(format!(
                "row {line}: expected the run of cell `{}`, estimator {}, seed {} (a row is missing, extra or out of order)",
                key.cell, key.estimator, key.seed
            )));
        }
        out.push(row.record(key.cell_index, 0.0));
    }
    if out.len() < keys.len() {
        let key = &keys[out.len()];
        return Err(bad(format!(
            "{} of {} rows: the run of cell `{}`, estimator {}, seed {} and later are missing",
            out.len(),
            keys.len(),
            key.cell,
            key.estimator,
            key.seed
        )));
    }
    Ok(out)
}

/// Reads a shard folder's `timing.csv` rows.
fn read_timing(dir: &Path) -> Result<Vec<output::TimingRow>> {
    let path = dir.join("timing.csv");
    let t = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    output::read_csv(&t, "timing.csv").map_err(|m| Error::Usage(format!("{}: {m}", path.display())))
}

/// `merge`: joins shard folders (any order) into `out`, identical to the unsharded sweep
/// (summary, aggregate, paired, report, figures, traces, manifest; timing.csv concatenated).
/// Each shard must hold exactly its slice of the job list. The model file is not needed.
/// The report and figures are of `metric`, or without it of the `--metric` the shards were
/// run with (recorded in their manifests).
///
/// # Errors
/// Missing, incomplete or inconsistent shards, named.
pub fn merge(
    registry: &crate::registry::Registry,
    dirs: &[PathBuf],
    out: &Path,
    metric: Option<Metric>,
    force_lock: bool,
) -> Result<String> {
    if let Some(m) = metric {
        grid_metric(m.name())?;
    }
    let mut shards = Vec::new();
    let mut metrics = Vec::new();
    for d in dirs {
        let path = d.join(output::MANIFEST);
        let mut m: Manifest = output::manifest::read(&path)?;
        let shard = m
            .shard
            .take()
            .ok_or_else(|| Error::Usage(format!("{}: not a shard (no `shard` entry)", path.display())))?;
        m.files = None;
        // Shards of one sweep may have been run with different --metric (it does not
        // change their runs); checked below.
        metrics.push(m.metric.take().unwrap_or(DEFAULT_METRIC.name().into()));
        shards.push((shard.index as u64, shard.count as u64, m, d.clone()));
    }
    let order: Vec<PathBuf> = shards.iter().map(|s| s.3.clone()).collect();
    let n = crate::longrun::check_shards(&mut shards, "sweep")?;
    let metric = match metric {
        Some(m) => m,
        None => {
            if let Some(k) = (1..metrics.len()).find(|&k| metrics[k] != metrics[0]) {
                return Err(Error::Usage(format!(
                    "the shards were run with different --metric: `{}` in {}, `{}` in {}; choose one with merge --metric",
                    metrics[0],
                    order[0].display(),
                    metrics[k],
                    order[k].display()
                )));
            }
            let recorded = metrics.first().map_or(DEFAULT_METRIC.name(), String::as_str);
            grid_metric(recorded)
                .map_err(|e| Error::Usage(format!("{} (recorded in the shards' manifests)", e)))?
        }
    };
    let traces = shards[0].2.traces;
    let plan = Plan::from_manifest(registry, &shards[0].2)?;
    output::prepare_dir(out)?;
    let lock = OutputLock::acquire(out, force_lock)?;
    let mut records = Vec::with_capacity(plan.job_count());
    let mut timing = Vec::new();
    for s in &shards {
        let range = longrun::shard_range(plan.job_count(), Some((s.0 as usize, n as usize)));
        let keys: Vec<longrun::JobKey> = range.map(|i| plan.key(i)).collect();
        records.extend(read_summary(&s.3.join("summary.csv"), &keys)?);
        timing.extend(read_timing(&s.3)?);
    }
    let (rows, paired) = aggregate_in_order(&plan, &records);
    let stats = grid_stats(&records, plan.cells.len(), &plan.estimators, metric);
    let publisher = Publisher::new(out)?;
    stage_runs(&publisher, &plan, &records)?;
    publisher.add("timing.csv", output::csv_file(&timing).as_bytes())?;
    if traces {
        for s in &shards {
            let range = longrun::shard_range(plan.job_count(), Some((s.0 as usize, n as usize)));
            gather_traces(&publisher, &plan, range, &s.3.join("traces"), false)?;
        }
        output::figures::plot_traces(publisher.dir())?;
    }
    stage_reports(&publisher, &plan, &rows, &paired, &stats, metric)?;
    publisher.publish(sweep_manifest(&plan, None, metric, traces))?;
    drop(lock);
    Ok(format!(
        "merged {} ({}) into {}\n",
        output::count(shards.len(), "shard"),
        output::count(records.len(), "run"),
        out.display()
    ))
}
