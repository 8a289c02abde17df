//! `suite`: the battery × estimators × seeds as one plan of jobs on the long-run engine
//! ([`crate::longrun`]: lock, journal, stop and `--resume`, `--shard I/N`), then one publish of
//! `summary.csv`, `aggregate.csv`, `timing.csv`, `leaderboard.md`, `report.html` and
//! `manifest.json`; and the `merge` of suite shards.
//!
//! Each battery scenario becomes a one-cell [`Plan`] built exactly as `run` builds one (the
//! same estimator-name resolution and validation), so the suite accepts every estimator that
//! `run` and `sweep` accept. Job `i` of the suite is job `i mod J` of scenario `i div J`'s plan
//! (`J` = seeds × estimators): scenario-major, then seed, then estimator. That order is the
//! order of `summary.csv`, whatever `--jobs`, stops, resumes or shards.
//!
//! The result files are made from the text of `summary.csv` and `timing.csv` (parsed back:
//! floats are written in shortest round-trip form), by the one function that `merge` uses
//! too, so a merged suite is the same as one made by a single process.

use super::{
    DEFAULT_SEEDS, ORACLE, QUICK_DURATION, QUICK_SEEDS, ReportMeta, SUITE_VERSION, SuiteRun, attach_timing,
    leaderboard_md, parse_summary, report_html, score,
};
use crate::aggregate::{RunRecord, aggregate};
use crate::cli::SuiteArgs;
use crate::longrun::{self, JobKey, Jobs, Options, Outcome, OutputLock};
use crate::output::manifest::{self, ManifestHead, Shard, SuiteScenario};
use crate::output::{self, Publisher, SuiteManifest, SummaryRow, TimingRow};
use crate::registry::Registry;
use crate::runner::{MAX_JOBS, MAX_THREADS, Plan};
use crate::scenario::Grid;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The estimators of a suite without `--estimator`: the registry's rows flagged for the
/// suite (every built-in filter and `raw`; not the oracle `truth`, a registered estimator or
/// a plug-in).
pub fn default_estimators(registry: &Registry) -> Vec<String> {
    registry.suite_names()
}

/// How a suite ended.
#[derive(Debug)]
pub enum SuiteOutcome {
    /// Published; the text for the terminal (the leaderboard, or a shard's line).
    Done(String),
    /// Stopped by a signal; `done` of `total` runs are in the journal.
    Stopped {
        /// Runs in the journal.
        done: usize,
        /// Runs of the suite (or shard).
        total: usize,
    },
}

/// The suite's plan: one single-cell plan per battery scenario, same estimators and seeds.
struct SuitePlan {
    names: Vec<&'static str>,
    plans: Vec<Plan>,
    estimators: Vec<String>,
    seeds: Vec<u64>,
    quick: bool,
}

/// The battery scenarios to run: `only` (checked: each name once, every one in the battery),
/// or the whole battery.
fn battery(registry: &Registry, only: &[String]) -> Result<Vec<super::BatteryScenario>> {
    for (k, o) in only.iter().enumerate() {
        if only[..k].contains(o) {
            return Err(Error::Usage(format!("--only {o} is given twice")));
        }
    }
    super::select(registry, only)
}

impl SuitePlan {
    fn build(registry: &Registry, args: &SuiteArgs) -> Result<Self> {
        let n = args.seeds.unwrap_or(if args.quick { QUICK_SEEDS } else { DEFAULT_SEEDS } as u64);
        if n == 0 {
            return Err(Error::Usage("--seeds must be at least 1".into()));
        }
        if n > crate::app::MAX_SEEDS {
            return Err(Error::Usage(format!("--seeds {n} is more than {}", crate::app::MAX_SEEDS)));
        }
        if args.jobs > MAX_THREADS {
            return Err(Error::Usage(format!("--jobs {} is more than {MAX_THREADS}", args.jobs)));
        }
        let estimators =
            if args.estimators.is_empty() { default_estimators(registry) } else { args.estimators.clone() };
        if estimators.iter().all(|e| e == ORACLE) {
            return Err(Error::Usage(format!(
                "--estimator {ORACLE} alone: `{ORACLE}` is an oracle and is not scored; add an estimator"
            )));
        }
        let timeouts = crate::plugin::Timeouts::parse(&args.plugin_timeout)?;
        let battery = battery(registry, &args.only)?;
        let seeds: Vec<u64> = (0..n).collect();
        let per = (seeds.len() as u128) * (estimators.len() as u128);
        if per * battery.len() as u128 > MAX_JOBS as u128 {
            return Err(Error::Usage(format!(
                "{} × {} × {} is more than {MAX_JOBS} runs",
                output::count(battery.len(), "scenario"),
                output::count(n as usize, "seed"),
                output::count(estimators.len(), "estimator")
            )));
        }
        let sets = if args.quick { vec![format!("duration={QUICK_DURATION:?}")] } else { vec![] };
        let mut plans = Vec::with_capacity(battery.len());
        for b in &battery {
            plans.push(Plan::new_with(
                registry,
                &b.source,
                &sets,
                Grid::default(),
                estimators.clone(),
                seeds.clone(),
                timeouts,
            )?);
        }
        // A plug-in's name comes from the plan (its hello), the same in every scenario.
        let estimators = plans.first().map_or(estimators, |p| p.estimators.clone());
        Ok(Self {
            names: battery.iter().map(|b| b.name).collect(),
            plans,
            estimators,
            seeds,
            quick: args.quick,
        })
    }

    fn per(&self) -> usize {
        self.estimators.len() * self.seeds.len()
    }

    /// The manifest (and, with the shard, the plan that `--resume` compares): versions,
    /// battery version, every resolved scenario with its timing, estimators, seeds.
    fn manifest(&self, shard: Option<(usize, usize)>) -> SuiteManifest {
        let base = crate::app::manifest(&self.plans[0], None);
        let scenarios = self
            .names
            .iter()
            .zip(&self.plans)
            .map(|(name, p)| {
                let t = &p.cells[0].timing;
                SuiteScenario {
                    name: (*name).to_string(),
                    scenario: p.cells[0].scenario.clone(),
                    steps: t.steps,
                    substeps: t.substeps,
                    plant_timestep: t.timestep,
                }
            })
            .collect();
        SuiteManifest {
            versions: base.versions,
            command: "suite".into(),
            suite_version: SUITE_VERSION,
            quick: self.quick,
            scenarios,
            estimators: self.estimators.clone(),
            estimator_specs: base.estimator_specs,
            seeds: self.seeds.clone(),
            shard: shard.map(Shard::new),
            files: None,
        }
    }
}

impl Jobs for SuitePlan {
    fn len(&self) -> usize {
        self.plans.len() * self.per()
    }
    fn key(&self, i: usize) -> JobKey {
        let (s, j) = (i / self.per(), i % self.per());
        let k = Jobs::key(&self.plans[s], j);
        JobKey { scenario: self.names[s].to_string(), cell: String::new(), cell_index: s, ..k }
    }
    fn run(&self, i: usize) -> Result<RunRecord> {
        let (s, j) = (i / self.per(), i % self.per());
        let mut r = Jobs::run(&self.plans[s], j)?;
        r.cell = s;
        Ok(r)
    }
}

/// `summary.csv` and `timing.csv` text of `records` (in job order; `cell` = scenario index).
fn runs_text(names: &[&str], records: &[RunRecord]) -> (String, String) {
    let summary: Vec<SummaryRow> = records.iter().map(|r| SummaryRow::new(names[r.cell], "", r)).collect();
    let timing: Vec<TimingRow> = records.iter().map(|r| TimingRow::new(names[r.cell], "", r)).collect();
    (output::csv_file(&summary), output::csv_file(&timing))
}

/// Stages every result file of a whole suite from its `summary.csv` and `timing.csv` text;
/// returns `leaderboard.md`. The one path of both a suite and `merge`.
fn stage_results(
    publisher: &Publisher,
    summary: &str,
    timing: &str,
    estimators: &[String],
    quick: bool,
) -> Result<String> {
    publisher.add("summary.csv", summary.as_bytes())?;
    publisher.add("timing.csv", timing.as_bytes())?;
    let mut runs = parse_summary(summary)?;
    attach_timing(&mut runs, timing)?;
    publisher.add("aggregate.csv", aggregate_text(&runs, estimators).as_bytes())?;
    let lb = score(&runs)?;
    let meta = ReportMeta::new(quick);
    let md = leaderboard_md(&lb, &meta);
    publisher.add("leaderboard.md", md.as_bytes())?;
    publisher.add("report.html", report_html(&lb, &meta).as_bytes())?;
    Ok(md)
}

/// `aggregate.csv`: per scenario (in run order), mean ± 95% CI of every metric per estimator.
fn aggregate_text(runs: &[SuiteRun], estimators: &[String]) -> String {
    let mut text = String::new();
    let mut start = 0;
    while start < runs.len() {
        let name = &runs[start].scenario;
        let end = start + runs[start..].iter().take_while(|r| &r.scenario == name).count();
        let records: Vec<RunRecord> = runs[start..end]
            .iter()
            .map(|r| RunRecord {
                cell: 0,
                estimator: r.estimator.clone(),
                seed: r.seed,
                metrics: r.metrics,
                wall_s: f64::NAN,
            })
            .collect();
        let (rows, _) = aggregate(&records, 1, estimators);
        let csv = output::aggregate_csv(name, &[String::new()], &rows);
        if text.is_empty() {
            text = csv;
        } else {
            text.push_str(csv.split_once('\n').map_or("", |(_, rest)| rest));
        }
        start = end;
    }
    text
}

/// Runs the suite (or one shard of it) into `args.out`.
///
/// # Errors
/// Bad input, a folder in use, a plan that differs when resuming, or I/O, named; a diverging
/// run is a result, not an error.
pub fn run(registry: &Registry, args: &SuiteArgs) -> Result<SuiteOutcome> {
    let shard = args.shard.as_deref().map(longrun::parse_shard).transpose()?;
    let plan = SuitePlan::build(registry, args)?;
    let out = args.out.as_path();
    output::prepare_dir(out)?;
    let lock = OutputLock::acquire(out, args.force_lock)?;
    let opts = Options { out, threads: args.jobs, shard, resume: args.resume, what: "suite" };
    let records = match longrun::execute(&plan, &plan.manifest(shard), &lock, &opts)? {
        Outcome::Done(records) => records,
        Outcome::Stopped { done, total } => return Ok(SuiteOutcome::Stopped { done, total }),
    };
    let publisher = Publisher::new(out)?;
    let (summary, timing) = runs_text(&plan.names, &records);
    let text = if let Some((i, n)) = shard {
        publisher.add("summary.csv", summary.as_bytes())?;
        publisher.add("timing.csv", timing.as_bytes())?;
        format!("suite shard {i}/{n}: {} written to {}\n", output::count(records.len(), "run"), out.display())
    } else {
        let md = stage_results(&publisher, &summary, &timing, &plan.estimators, plan.quick)?;
        format!("{md}\nresults in {} (report.html, leaderboard.md, summary.csv)\n", out.display())
    };
    publisher.publish(plan.manifest(shard))?;
    longrun::clear(out);
    drop(lock);
    Ok(SuiteOutcome::Done(text))
}

/// The `suite` subcommand: `--list`, or [`run`] with its terminal output (`say` prints to
/// stdout); the exit status.
///
/// # Errors
/// What [`run`] returns.
pub fn command(registry: &Registry, args: &SuiteArgs, say: &dyn Fn(&str)) -> Result<ExitCode> {
    if args.list {
        say(&super::list_of(&battery(registry, &args.only)?));
        return Ok(ExitCode::SUCCESS);
    }
    match run(registry, args)? {
        SuiteOutcome::Done(text) => {
            say(&text);
            Ok(ExitCode::SUCCESS)
        }
        SuiteOutcome::Stopped { done, total } => {
            eprintln!(
                "stopped: {done} of {} are kept in {}; resume with: {}",
                crate::output::count(total, "run"),
                args.out.join(longrun::JOURNAL_FILE).display(),
                longrun::resume_hint()
            );
            Ok(ExitCode::from(longrun::STOPPED_EXIT))
        }
    }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

fn read_head(dir: &Path) -> Result<ManifestHead> {
    manifest::read(&dir.join(output::MANIFEST))
}

/// The rows of CSV file `path` (a shard's `summary.csv` or `timing.csv`).
fn read_rows<T: for<'de> serde::Deserialize<'de> + serde::Serialize + Default>(
    path: &Path,
    what: &str,
) -> Result<Vec<T>> {
    output::read_csv(&read(path)?, what).map_err(|m| Error::Usage(format!("{}: {m}", path.display())))
}

/// `merge` of suite shards: `None` when `dirs[0]` is not a suite shard (a sweep's then).
/// Joins the shards (any order) into `out` with the same files as one process would have
/// written; each shard must hold exactly its slice of the jobs.
///
/// # Errors
/// Missing, incomplete or inconsistent shards, named; I/O.
pub fn merge(dirs: &[PathBuf], out: &Path, force_lock: bool) -> Result<Option<String>> {
    let Some(first) = dirs.first() else { return Ok(None) };
    if read_head(first)?.command.as_deref() != Some("suite") {
        return Ok(None);
    }
    let mut shards = Vec::with_capacity(dirs.len());
    for d in dirs {
        let path = d.join(output::MANIFEST);
        if read_head(d)?.command.as_deref() != Some("suite") {
            return Err(Error::Usage(format!(
                "{}: not a suite shard (merge joins one suite)",
                path.display()
            )));
        }
        let mut m: SuiteManifest = manifest::read(&path)?;
        let shard = m
            .shard
            .take()
            .ok_or_else(|| Error::Usage(format!("{}: not a shard (no `shard` entry)", path.display())))?;
        m.files = None;
        shards.push((shard.index as u64, shard.count as u64, m, d.clone()));
    }
    let n = crate::longrun::check_shards(&mut shards, "suite")?;
    let m = shards[0].2.clone();
    let bad = |what: &str| Error::Usage(format!("{}: {what}", shards[0].3.join(output::MANIFEST).display()));
    let names: Vec<&str> = m.scenarios.iter().map(|s| s.name.as_str()).collect();
    let (estimators, seeds, quick) = (&m.estimators, &m.seeds, m.quick);
    let (ne, per) = (estimators.len(), estimators.len() * seeds.len());
    let total = names.len() * per;
    if total == 0 {
        return Err(bad("a suite without runs"));
    }
    let key = |i: usize| (names[i / per], estimators[i % ne].as_str(), seeds[i % per / ne]);
    output::prepare_dir(out)?;
    let lock = OutputLock::acquire(out, force_lock)?;
    let (mut summary, mut timing) = (Vec::new(), Vec::new());
    for s in &shards {
        let range = longrun::shard_range(total, Some((s.0 as usize, n as usize)));
        let path = s.3.join("summary.csv");
        let runs: Vec<SummaryRow> = read_rows(&path, "summary.csv")?;
        if runs.len() != range.len() {
            return Err(Error::Usage(format!(
                "{}: {}, shard {}/{n} of this suite has {}",
                path.display(),
                output::count(runs.len(), "run"),
                s.0,
                range.len()
            )));
        }
        for (r, i) in runs.iter().zip(range) {
            let (sc, e, seed) = key(i);
            if (r.scenario.as_str(), r.estimator.as_str(), r.seed) != (sc, e, seed) {
                return Err(Error::Usage(format!(
                    "{}: run {} is ({}, {}, seed {}), expected ({sc}, {e}, seed {seed})",
                    path.display(),
                    i,
                    r.scenario,
                    r.estimator,
                    r.seed
                )));
            }
        }
        summary.extend(runs);
        timing.extend(read_rows::<TimingRow>(&s.3.join("timing.csv"), "timing.csv")?);
    }
    let (summary, timing) = (output::csv_file(&summary), output::csv_file(&timing));
    let publisher = Publisher::new(out)?;
    stage_results(&publisher, &summary, &timing, estimators, quick)?;
    publisher.publish(m)?;
    drop(lock);
    Ok(Some(format!(
        "merged {} ({}) into {}\n",
        output::count(shards.len(), "suite shard"),
        output::count(total, "run"),
        out.display()
    )))
}
