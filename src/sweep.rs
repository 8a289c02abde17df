//! `sweep`'s pieces: its options ([`SweepOptions`]), its report (`report.md`, the grid
//! table and figures of one metric), and the traces and rows of journaled runs and shards.
//! The command itself is [`crate::app::sweep`]: the one plan and executor of `run`, `sweep`
//! and `suite` on the long-run engine ([`crate::longrun`]: a lock on the output folder, a
//! journal of finished runs, stop and `--resume`, `--shard I/N`, and one publish of every
//! result file at the end; the output does not depend on `--jobs`, on stops and resumes, or
//! on sharding + `merge`).

use crate::aggregate::{AggregateRow, GridStat, PairedRow, RunRecord, aggregate_cell, grid_metrics};
use crate::longrun;
use crate::metrics::Metric;
use crate::output::{self, Publisher};
use crate::runner::{Plan, PlanOptions};
use crate::scenario::Grid;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// How to run a sweep.
#[derive(Debug, Clone)]
pub(crate) struct SweepOptions {
    /// Scenario, estimators, seeds, overrides, plug-in limits.
    pub plan: PlanOptions,
    /// The grid.
    pub grid: Grid,
    /// Output folder.
    pub out: PathBuf,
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

impl SweepOptions {
    /// A sweep of `plan` over `grid` into `out`: all cores, no shard, [`DEFAULT_METRIC`], a
    /// new sweep, no traces.
    pub(crate) fn new(plan: PlanOptions, grid: Grid, out: PathBuf) -> Self {
        Self {
            plan,
            grid,
            out,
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
pub(crate) const TRACES_WORK: &str = ".arekf-traces";

/// The default `--metric`, also assumed for a manifest that records none.
pub(crate) const DEFAULT_METRIC: Metric = Metric::EstRmseQ1;

/// The grid metric named `name` ([`crate::aggregate::grid_metrics`]).
///
/// # Errors
/// [`Error::Usage`] naming the metrics a grid report can show.
pub(crate) fn grid_metric(name: &str) -> Result<Metric> {
    Metric::parse(name).filter(|m| grid_metrics().any(|g| g == *m)).ok_or_else(|| {
        let names: Vec<&str> = grid_metrics().map(Metric::name).collect();
        Error::Usage(format!("--metric `{name}`: expected one of {}", names.join(", ")))
    })
}

/// Stages the traces of jobs `range` from folder `from` into `traces/`: by a rename when
/// `by_rename` (the sweep's own work folder), else by a hard link or a copy (a shard's).
///
/// # Errors
/// A trace that is missing, named, or I/O.
pub(crate) fn gather_traces(
    publisher: &Publisher,
    plan: &Plan,
    range: std::ops::Range<usize>,
    from: &Path,
    by_rename: bool,
) -> Result<()> {
    let to = publisher.dir().join("traces");
    std::fs::create_dir_all(&to).map_err(|e| Error::io(&to, e))?;
    for i in range {
        let name = plan.trace_name(&plan.job(i));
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
pub(crate) fn aggregate_in_order(plan: &Plan, records: &[RunRecord]) -> (Vec<AggregateRow>, Vec<PairedRow>) {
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

/// Stages aggregate, paired, report.md and the grid figures.
pub(crate) fn stage_reports(
    publisher: &Publisher,
    plan: &Plan,
    rows: &[AggregateRow],
    paired: &[PairedRow],
    stats: &[GridStat],
    metric: Metric,
) -> Result<()> {
    let labels = plan.labels();
    let name = &plan.scenario_name;
    publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, rows, &[]).as_bytes())?;
    publisher.add("paired.csv", output::paired_csv(name, &labels, paired).as_bytes())?;
    publisher.add("report.md", report_markdown(plan, rows, paired, stats, metric).as_bytes())?;
    let figure = output::figures::GridFigure {
        grid: plan.grid.clone(),
        cells: plan.cells.len(),
        estimators: plan.estimators.clone(),
        seeds: plan.seeds.len(),
        scenario_name: plan.scenario_name.clone(),
    };
    output::figures::plot_grid(publisher.dir(), &figure, stats, metric)?;
    Ok(())
}

/// The text `sweep` prints: each cell's tables.
pub(crate) fn report_text(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow]) -> String {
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
pub(crate) fn report_markdown(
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
        "{} × {} × {} (seeds {}–{}). Over the grid, as in the figures: the median over seeds with a diverged seed counted as ∞ (so ∞ when half the seeds or more diverged) and its 95% interval [low, high] (order statistics; the range below 6 seeds); diverged = share of seeds with its 95% Wilson interval; ratio = mean of per-seed ratios to `{}` over the [n] seeds where both completed; win = share of those seeds with the lower value, ties (within 1%) half. Each cell's tables give the mean ± 95% CI over seeds instead, in which a diverged run counts the steps before it.\n",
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
pub(crate) fn read_summary(path: &Path, keys: &[longrun::JobKey]) -> Result<Vec<RunRecord>> {
    let bad = |m: String| Error::Usage(format!("{}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let rows: Vec<output::SummaryRow> =
        output::read_csv_with(&text, "summary.csv", &output::joints::JOINT_COLUMNS).map_err(bad)?;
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
        out.push(row.record(key.cell_index, 0.0, 0.0));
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
pub(crate) fn read_timing(dir: &Path) -> Result<Vec<output::TimingRow>> {
    let path = dir.join("timing.csv");
    let t = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    output::read_csv(&t, "timing.csv").map_err(|m| Error::Usage(format!("{}: {m}", path.display())))
}
