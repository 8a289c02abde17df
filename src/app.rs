//! The subcommands `run`, `sweep`, `suite` and `merge` as library functions the binary calls
//! (so tests can call them too), each taking its domain options ([`RunOptions`],
//! [`SweepOptions`], [`SuiteOptions`], [`MergeOptions`]; the CLI layer maps its arguments to
//! them once).
//!
//! The three commands are one flow: a [`Plan`] (a grid's cells or the battery's scenarios ×
//! seeds × estimators), executed by [`longrun::execute`] on the engine's worker pool — with a
//! journal for `sweep` and `suite` (stop, `--resume`, `--shard`), without one for `run` —
//! then one publish of the command's files ([`Publish`]). `merge` rebuilds the plan from the
//! shards' manifests, reads their rows back and stages the same files through the same
//! function, so a merged result is the one a single process would have published.

use crate::aggregate::{aggregate, grid_stats};
use crate::longrun::{self, Journaling, Outcome as Executed, OutputLock};
use crate::metrics::Metric;
use crate::output::manifest::{self, Manifest, ManifestHead, SuiteManifest};
use crate::output::{self, Publisher, TimingRow};
use crate::registry::Registry;
use crate::runner::{Plan, PlanJobs, PlanOptions, check_threads};
use crate::scenario::Grid;
use crate::sweep::{self, DEFAULT_METRIC, TRACES_WORK};
use crate::{Error, Result};
use std::path::{Path, PathBuf};

pub(crate) use crate::suite::SuiteOptions;
pub(crate) use crate::sweep::SweepOptions;

/// `run`'s options.
#[derive(Debug, Clone, Default)]
pub(crate) struct RunOptions {
    /// Scenario, estimators, seeds, overrides, plug-in limits.
    pub plan: PlanOptions,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Also write one trace CSV per run and the figures.
    pub traces: bool,
    /// Output folder (None: `results/<scenario name>`).
    pub out: Option<PathBuf>,
    /// Take over a lock that names another host.
    pub force_lock: bool,
}

/// `replay`'s options.
#[derive(Debug, Clone, Default)]
pub(crate) struct ReplayOptions {
    /// Scenario, estimators, overrides, plug-in limits (one seed: `plan.seed`).
    pub plan: PlanOptions,
    /// The log files, in order.
    pub logs: Vec<PathBuf>,
    /// The longest period a log may have, s.
    pub max_gap: f64,
    /// `--map`: the logs' columns for the format's quantities, with scales.
    pub map: Vec<String>,
    /// `--truth-from`: the precise encoder's columns `q1=COLUMN[*SCALE],q2=…` (empty: none).
    pub truth_from: Vec<String>,
    /// `--decimate`: a reading made from the precise encoder every this many rows.
    pub decimate: u64,
    /// `--reading-noise`: the standard deviation of the noise added to those readings, rad.
    pub reading_noise: f64,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Also write each run's estimates (`traces/log{N}_{estimator}.csv`).
    pub traces: bool,
    /// Output folder (None: `results/replay`).
    pub out: Option<PathBuf>,
    /// Take over a lock that names another host.
    pub force_lock: bool,
}

/// `merge`'s options.
#[derive(Debug, Clone)]
pub(crate) struct MergeOptions {
    /// The shard folders, in any order.
    pub dirs: Vec<PathBuf>,
    /// The output folder.
    pub out: PathBuf,
    /// A sweep's report metric (None: the one the shards were run with).
    pub metric: Option<Metric>,
    /// Take over a lock that names another host.
    pub force_lock: bool,
}

/// How `run`, `sweep` or `suite` ended.
#[derive(Debug)]
pub(crate) enum Outcome {
    /// Published: the text for the terminal and the folder.
    Done {
        /// The comparison table (`run`), the report (`sweep`), the leaderboard (`suite`), or a
        /// shard's one line.
        text: String,
        /// The output folder.
        out: PathBuf,
    },
    /// Stopped by SIGINT/SIGTERM before every run finished. `run`: nothing was published,
    /// the staging folder and the lock are gone, the folder holds what it held before;
    /// `sweep`, `suite`: the journal holds `done` runs for `--resume`.
    Stopped {
        /// Runs finished (journaled) when it stopped.
        done: usize,
        /// Runs of the command (or shard).
        total: usize,
        /// The output folder.
        out: PathBuf,
    },
}

/// What a command publishes after its runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Publish {
    /// `run`: summary, aggregate, paired, timing (traces and their figures).
    Run {
        /// Traces were written.
        traces: bool,
    },
    /// `sweep`: summary, timing, traces; unsharded also aggregate, paired, report and figures
    /// of `metric`.
    Sweep {
        /// The report's metric.
        metric: Metric,
        /// Traces were written.
        traces: bool,
    },
    /// `suite`: summary, timing; unsharded also aggregate, leaderboard and report.
    Suite,
    /// `replay`: summary and aggregate with a `log` column, timing, leaderboard (and the
    /// estimates with their figures).
    Replay {
        /// Each run's estimates were written (and their figures drawn).
        traces: bool,
    },
}

/// `run`: runs the plan, publishes the outputs (under the folder's lock, all files at once),
/// returns the comparison table text and the folder. Progress and stop as in `sweep`
/// ([`crate::longrun`]): a progress line on stderr, and after Ctrl-C or SIGTERM no new run is
/// started, the runs in flight finish and nothing is published.
///
/// # Errors
/// Bad input, a folder in use, or an output folder that cannot be written.
pub(crate) fn run(registry: &Registry, opts: &RunOptions) -> Result<Outcome> {
    check_threads(opts.threads)?;
    let plan = Plan::from_options(registry, &opts.plan, Grid::default())?;
    let out = opts.out.clone().unwrap_or_else(|| Path::new("results").join(&plan.scenario_name));
    let exec =
        Exec { out: &out, threads: opts.threads, shard: None, resume: false, force_lock: opts.force_lock };
    execute(&plan, &exec, Publish::Run { traces: opts.traces })
}

/// `replay`: every log × estimator, open loop, on the same executor as `run` (no journal; all
/// files published at once, nothing on bad input or a stop).
///
/// # Errors
/// Bad input (a log's problem names its file, line and column), a folder in use, or I/O.
pub(crate) fn replay(registry: &Registry, opts: &ReplayOptions) -> Result<Outcome> {
    check_threads(opts.threads)?;
    let map = crate::replay::ColumnMap::parse(&opts.map)?;
    let truth_from =
        crate::replay::TruthFrom::parse(&opts.truth_from, opts.decimate, opts.reading_noise, opts.plan.seed)?;
    let plan = Plan::replay(registry, &opts.plan, &opts.logs, opts.max_gap, &map, truth_from.as_ref())?;
    let out = opts.out.clone().unwrap_or_else(|| Path::new("results").join("replay"));
    let exec =
        Exec { out: &out, threads: opts.threads, shard: None, resume: false, force_lock: opts.force_lock };
    execute(&plan, &exec, Publish::Replay { traces: opts.traces })
}

/// `sweep`: every cell of the grid × estimators × seeds (or one shard of them) into
/// `opts.out`, on the long-run engine: a lock on the folder, a journal of finished runs, stop
/// and `--resume`, and one publish at the end (the output does not depend on `--jobs`, on
/// stops and resumes, or on sharding + `merge`).
///
/// # Errors
/// Bad input, a folder in use, a plan that differs when resuming, or I/O, named; a diverging
/// run is a flagged row, not an error.
pub(crate) fn sweep(registry: &Registry, opts: &SweepOptions) -> Result<Outcome> {
    check_threads(opts.threads)?;
    let plan = Plan::from_options(registry, &opts.plan, opts.grid.clone())?;
    sweep::grid_metric(opts.metric.name())?;
    let exec = Exec {
        out: &opts.out,
        threads: opts.threads,
        shard: opts.shard,
        resume: opts.resume,
        force_lock: opts.force_lock,
    };
    execute(&plan, &exec, Publish::Sweep { metric: opts.metric, traces: opts.traces })
}

/// `suite`: the battery × estimators × seeds (or one shard of them) into `opts.out` on the
/// long-run engine, as `sweep`, then scored into the leaderboard.
///
/// # Errors
/// Bad input, a folder in use, a plan that differs when resuming, or I/O, named; a diverging
/// run is a result, not an error.
pub(crate) fn suite(registry: &Registry, opts: &SuiteOptions) -> Result<Outcome> {
    let plan = crate::suite::plan(registry, opts)?;
    let exec = Exec {
        out: &opts.out,
        threads: opts.threads,
        shard: opts.shard,
        resume: opts.resume,
        force_lock: opts.force_lock,
    };
    execute(&plan, &exec, Publish::Suite)
}

/// Where and how to execute a plan.
struct Exec<'a> {
    out: &'a Path,
    threads: usize,
    shard: Option<(usize, usize)>,
    resume: bool,
    force_lock: bool,
}

/// The one executor of `run`, `sweep` and `suite`: lock, (journal,) runs, publish.
fn execute(plan: &Plan, e: &Exec<'_>, what: Publish) -> Result<Outcome> {
    let out = e.out;
    let _prepared = output::prepare_dir(out)?;
    // The handlers are in place before the lock and the staging folder exist, so a stop
    // always removes both (the publisher and the lock are dropped on the way out).
    let _ = longrun::stop_flag();
    let lock = OutputLock::acquire(out, e.force_lock)?;
    // The plan that `plan.json` holds and `--resume` compares (the report's metric is not
    // part of it: a resume may change it; traces are).
    let plan_json = match what {
        Publish::Run { .. } | Publish::Replay { .. } => None,
        Publish::Sweep { traces, .. } => {
            Some(json(Manifest { command: Some("sweep".into()), traces, ..plan.manifest(e.shard) }))
        }
        Publish::Suite => Some(json(crate::suite::manifest(plan, e.shard))),
    };
    // `run` keeps no journal: its traces go straight into the staging folder, published
    // with the rest (those of an earlier command are removed only if its manifest lists
    // them); a stop drops it.
    let early = match what {
        Publish::Run { .. } | Publish::Replay { .. } => {
            longrun::refuse_unfinished(out)?;
            Some(Publisher::new(out)?)
        }
        _ => None,
    };
    let work = out.join(TRACES_WORK);
    let traces = match (what, &early) {
        (Publish::Run { traces: true } | Publish::Replay { traces: true }, Some(p)) => {
            Some(p.dir().join("traces"))
        }
        (Publish::Sweep { traces: true, .. }, _) => {
            // Traces of an unfinished sweep are kept for its resume; otherwise start empty.
            let unfinished =
                out.join(longrun::PLAN_FILE).exists() && out.join(longrun::JOURNAL_FILE).exists();
            if !unfinished {
                let _ = std::fs::remove_dir_all(&work);
            }
            // An unfinished sweep without --resume: the engine refuses the folder.
            (!unfinished || e.resume).then(|| work.clone())
        }
        _ => None,
    };
    if let Some(dir) = &traces {
        std::fs::create_dir_all(dir).map_err(|err| Error::io(dir, err))?;
    }
    let jobs = PlanJobs { plan, traces: traces.as_deref() };
    let journal = plan_json.as_ref().map(|p| Journaling { out, plan: p, resume: e.resume, lock: &lock });
    let name = match what {
        Publish::Run { .. } => "run",
        Publish::Sweep { .. } => "sweep",
        Publish::Suite => "suite",
        Publish::Replay { .. } => "replay",
    };
    let opts = longrun::Options { threads: e.threads, shard: e.shard, what: name, journal };
    let records = match longrun::execute(&jobs, &opts)? {
        Executed::Done(records) => records,
        Executed::Stopped { done, total } => {
            return Ok(Outcome::Stopped { done, total, out: out.to_path_buf() });
        }
    };
    let publisher = match early {
        Some(p) => p,
        None => Publisher::new(out)?,
    };
    if matches!(what, Publish::Sweep { traces: true, .. }) {
        let range = longrun::shard_range(plan.job_count(), e.shard);
        sweep::gather_traces(&publisher, plan, range, &work, true)?;
    }
    let timing = plan.timing_rows(&records);
    let text = stage(&publisher, plan, &records, &timing, what, e.shard, out)?;
    match what {
        Publish::Run { .. } => publisher.publish(plan.manifest(None))?,
        Publish::Replay { .. } => {
            publisher.publish(Manifest { command: Some("replay".into()), ..plan.manifest(None) })?
        }
        Publish::Sweep { metric, traces } => publisher.publish(Manifest {
            metric: Some(metric.name().to_string()),
            traces,
            ..plan.manifest(e.shard)
        })?,
        Publish::Suite => publisher.publish(crate::suite::manifest(plan, e.shard))?,
    };
    if plan_json.is_some() {
        longrun::clear(out);
    }
    let _ = std::fs::remove_dir_all(&work);
    drop(lock);
    Ok(Outcome::Done { text, out: out.to_path_buf() })
}

fn json<T: serde::Serialize>(m: T) -> serde_json::Value {
    serde_json::to_value(m).unwrap_or_default()
}

/// Stages the result files of `records` (every job of `plan`, or of `shard`, in job order)
/// and `timing` (their `timing.csv` rows); the one path of a command and of `merge`. Returns
/// the text for the terminal. Traces, when written, are already in the staging folder.
fn stage(
    publisher: &Publisher,
    plan: &Plan,
    records: &[crate::aggregate::RunRecord],
    timing: &[TimingRow],
    what: Publish,
    shard: Option<(usize, usize)>,
    out: &Path,
) -> Result<String> {
    let summary = plan.summary_csv(records);
    let timing = output::csv_file(timing);
    let runs = output::count(records.len(), "run");
    match what {
        Publish::Run { traces } if plan.has_joint_arm() => {
            let (rows, paired) = aggregate(records, plan.cells.len(), &plan.estimators);
            let (labels, name) = (plan.labels(), &plan.scenario_name);
            publisher.add("summary.csv", summary.as_bytes())?;
            publisher.add("joints.csv", plan.joints_csv(records).as_bytes())?;
            let joint = crate::aggregate::aggregate_joint_errors(
                records.iter().map(|r| (r.cell, r.estimator.as_str(), r.seed, r.joint_err())),
                plan.cells.len(),
                &plan.estimators,
            );
            publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, &rows, &joint).as_bytes())?;
            publisher.add("paired.csv", output::paired_csv(name, &labels, &paired).as_bytes())?;
            publisher.add("timing.csv", timing.as_bytes())?;
            if traces {
                output::figures::plot_traces(publisher.dir())?;
            }
            let c = &plan.cells[0];
            let n = c.joints.as_ref().map_or(2, |j| j.joints());
            let title = format!(
                "scenario {} ({}, {n} joints, T = {} s, Ts = {} ms, {} plant steps per period)",
                name,
                output::count(plan.seeds.len(), "seed"),
                c.scenario.duration,
                c.scenario.ts * 1e3,
                c.timing.substeps
            );
            Ok(crate::table::joints_text(&title, &plan.estimators, records))
        }
        Publish::Run { traces } => {
            let (rows, paired) = aggregate(records, plan.cells.len(), &plan.estimators);
            let (labels, name) = (plan.labels(), &plan.scenario_name);
            publisher.add("summary.csv", summary.as_bytes())?;
            publisher.add("aggregate.csv", output::aggregate_csv(name, &labels, &rows, &[]).as_bytes())?;
            publisher.add("paired.csv", output::paired_csv(name, &labels, &paired).as_bytes())?;
            publisher.add("timing.csv", timing.as_bytes())?;
            if traces {
                output::figures::plot_traces(publisher.dir())?;
            }
            Ok(crate::table::cell_text(plan, &crate::table::Lookup::new(&rows, &paired), 0))
        }
        Publish::Replay { traces } => {
            if traces {
                output::figures::plot_replay(publisher.dir())?;
            }
            let (rows, _) = aggregate(records, plan.cells.len(), &plan.estimators);
            let labels = plan.labels();
            publisher.add("summary.csv", crate::replay_report::summary_csv(plan, records).as_bytes())?;
            let agg = output::aggregate_csv(&plan.scenario_name, &labels, &rows, &[]);
            publisher.add("aggregate.csv", crate::replay::log_header(&agg).as_bytes())?;
            publisher.add("timing.csv", crate::replay::log_header(&timing).as_bytes())?;
            let board = crate::replay_report::Board::new(plan, records);
            publisher.add("leaderboard.md", board.markdown().as_bytes())?;
            Ok(crate::replay_report::text(plan, records, &board))
        }
        Publish::Sweep { metric, traces } => {
            publisher.add("summary.csv", summary.as_bytes())?;
            publisher.add("timing.csv", timing.as_bytes())?;
            if traces {
                output::figures::plot_traces(publisher.dir())?;
            }
            if let Some((i, n)) = shard {
                return Ok(format!("shard {i}/{n}: {runs} written to {}\n", out.display()));
            }
            let (rows, paired) = sweep::aggregate_in_order(plan, records);
            let stats = grid_stats(records, plan.cells.len(), &plan.estimators, metric);
            sweep::stage_reports(publisher, plan, &rows, &paired, &stats, metric)?;
            Ok(sweep::report_text(plan, &rows, &paired))
        }
        Publish::Suite => {
            if plan.has_joint_arm() {
                publisher.add("joints.csv", plan.joints_csv(records).as_bytes())?;
            }
            if let Some((i, n)) = shard {
                publisher.add("summary.csv", summary.as_bytes())?;
                publisher.add("timing.csv", timing.as_bytes())?;
                return Ok(format!("suite shard {i}/{n}: {runs} written to {}\n", out.display()));
            }
            let md = crate::suite::stage_results(publisher, &summary, &timing, plan)?;
            Ok(format!("{md}\nresults in {} (report.html, leaderboard.md, summary.csv)\n", out.display()))
        }
    }
}

/// Gives each record of a shard (`keys`, in job order) that ran an arm with n joints its
/// per-joint metrics from the shard's `joints.csv` at `path`.
///
/// # Errors
/// A missing or unreadable file, or a run of such an arm without its rows, named.
fn attach_joints(
    plan: &Plan,
    path: &Path,
    keys: &[longrun::JobKey],
    records: &mut [crate::aggregate::RunRecord],
) -> Result<()> {
    let bad = |m: String| Error::Usage(format!("{}: {m}", path.display()));
    if !keys.iter().any(|k| plan.cells[k.cell_index].joints.is_some()) {
        return Ok(());
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut runs = output::joints::read_joints_csv(&text).map_err(bad)?;
    for (k, r) in keys.iter().zip(records) {
        if plan.cells[k.cell_index].joints.is_none() {
            continue;
        }
        let id = (k.scenario.clone(), k.cell.clone(), k.estimator.clone(), k.seed);
        let m = runs.remove(&id).ok_or_else(|| {
            bad(format!("no rows for scenario `{}`, estimator {}, seed {}", k.scenario, k.estimator, k.seed))
        })?;
        r.joints = Some(Box::new(m));
    }
    Ok(())
}

/// A shard's manifest, of a sweep or a suite, without its `shard` and `files` entries.
enum ShardManifest {
    Sweep(Box<Manifest>),
    Suite(Box<SuiteManifest>),
}

impl serde::Serialize for ShardManifest {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Self::Sweep(m) => m.serialize(s),
            Self::Suite(m) => m.serialize(s),
        }
    }
}

/// `merge`: joins the shard folders of one sweep or one suite (any order) into `out`,
/// identical to the unsharded command (`timing.csv` concatenated; the manifest is the
/// shards' own, without its shard). Each shard must hold exactly its slice of the job list.
/// The model file is not needed. A sweep's report and figures are of `metric`, or without
/// it of the `--metric` the shards were run with (recorded in their manifests).
///
/// # Errors
/// Missing, incomplete or inconsistent shards, named; I/O.
pub(crate) fn merge(registry: &Registry, opts: &MergeOptions) -> Result<String> {
    let (dirs, out) = (&opts.dirs, opts.out.as_path());
    longrun::check_merge_folders(dirs, out)?;
    if let Some(m) = opts.metric {
        sweep::grid_metric(m.name())?;
    }
    let head = |d: &Path| -> Result<ManifestHead> { manifest::read(&d.join(output::MANIFEST)) };
    let suite = match dirs.first() {
        Some(d) => head(d)?.command.as_deref() == Some("suite"),
        None => false,
    };
    let what = if suite { "suite" } else { "sweep" };
    let mut shards = Vec::with_capacity(dirs.len());
    let mut metrics = Vec::new();
    for d in dirs {
        let path = d.join(output::MANIFEST);
        if (head(d)?.command.as_deref() == Some("suite")) != suite {
            return Err(Error::Usage(format!(
                "{}: not a {what} shard (merge joins one {what})",
                path.display()
            )));
        }
        let not_shard = || Error::Usage(format!("{}: not a shard (no `shard` entry)", path.display()));
        let (shard, m) = if suite {
            let mut m: SuiteManifest = manifest::read(&path)?;
            let shard = m.shard.take().ok_or_else(not_shard)?;
            m.files = None;
            (shard, ShardManifest::Suite(Box::new(m)))
        } else {
            let mut m: Manifest = manifest::read(&path)?;
            let shard = m.shard.take().ok_or_else(not_shard)?;
            m.files = None;
            // Shards of one sweep may have been run with different --metric (it does not
            // change their runs); checked below.
            metrics.push(m.metric.take().unwrap_or(DEFAULT_METRIC.name().into()));
            (shard, ShardManifest::Sweep(Box::new(m)))
        };
        shards.push((shard.index as u64, shard.count as u64, m, d.clone()));
    }
    let order: Vec<PathBuf> = shards.iter().map(|s| s.3.clone()).collect();
    let n = longrun::check_shards(&mut shards, what)?;
    let (plan, what) = match &shards[0].2 {
        ShardManifest::Suite(m) => (Plan::from_suite_manifest(registry, m)?, Publish::Suite),
        ShardManifest::Sweep(m) => {
            let metric = match opts.metric {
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
                    sweep::grid_metric(recorded)
                        .map_err(|e| Error::Usage(format!("{e} (recorded in the shards' manifests)")))?
                }
            };
            (Plan::from_manifest(registry, m)?, Publish::Sweep { metric, traces: m.traces })
        }
    };
    let _prepared = output::prepare_dir(out)?;
    let lock = OutputLock::acquire(out, opts.force_lock)?;
    let mut records = Vec::with_capacity(plan.job_count());
    let mut timing = Vec::new();
    let ranges: Vec<_> = shards
        .iter()
        .map(|s| longrun::shard_range(plan.job_count(), Some((s.0 as usize, n as usize))))
        .collect();
    for (s, range) in shards.iter().zip(&ranges) {
        let keys: Vec<longrun::JobKey> = range.clone().map(|i| plan.key(i)).collect();
        let mut read = sweep::read_summary(&s.3.join("summary.csv"), &keys)?;
        if plan.has_joint_arm() {
            attach_joints(&plan, &s.3.join("joints.csv"), &keys, &mut read)?;
        }
        records.extend(read);
        timing.extend(sweep::read_timing(&s.3)?);
    }
    let publisher = Publisher::new(out)?;
    if matches!(what, Publish::Sweep { traces: true, .. }) {
        for (s, range) in shards.iter().zip(&ranges) {
            sweep::gather_traces(&publisher, &plan, range.clone(), &s.3.join("traces"), false)?;
        }
    }
    stage(&publisher, &plan, &records, &timing, what, None, out)?;
    match (shards.swap_remove(0).2, what) {
        (ShardManifest::Sweep(m), Publish::Sweep { metric, .. }) => {
            publisher.publish(Manifest { metric: Some(metric.name().to_string()), ..*m })?
        }
        (ShardManifest::Suite(m), _) => publisher.publish(*m)?,
        (ShardManifest::Sweep(m), _) => publisher.publish(*m)?,
    };
    drop(lock);
    Ok(format!(
        "merged {} ({}) into {}\n",
        output::count(n as usize, if suite { "suite shard" } else { "shard" }),
        output::count(records.len(), "run"),
        out.display()
    ))
}
