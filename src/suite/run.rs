//! `suite`'s plan and scoring: the battery × estimators × seeds as one [`Plan`] (a cell per
//! battery scenario, see [`crate::runner`]), run by [`crate::app::suite`] on the long-run
//! engine ([`crate::longrun`]: lock, journal, stop and `--resume`, `--shard I/N`), then one
//! publish of `summary.csv`, `aggregate.csv`, `timing.csv`, `leaderboard.md`, `report.html`
//! and `manifest.json` ([`stage_results`]).
//!
//! Each battery scenario becomes a cell built exactly as `run` builds its one (the same
//! estimator-name resolution and validation), so the suite accepts every estimator that
//! `run` and `sweep` accept. Job order is the plan's: scenario-major, then seed, then
//! estimator. That order is the order of `summary.csv`, whatever `--jobs`, stops, resumes or
//! shards.
//!
//! The result files are made from the text of `summary.csv` and `timing.csv` (parsed back:
//! floats are written in shortest round-trip form), by the one function that `merge` uses
//! too, so a merged suite is the same as one made by a single process.

use super::{
    Battery, DEFAULT_SEEDS, ORACLE, Provenance, QUICK_DURATION, QUICK_SEEDS, ReportMeta, SuiteRun,
    attach_timing, leaderboard_csv, leaderboard_md, parse_summary, report_html, score,
};
use crate::aggregate::{RunRecord, aggregate};
use crate::output::manifest::{Shard, SuiteManifest, SuiteScenario, Versions};
use crate::output::{self, Publisher};
use crate::plugin::Timeouts;
use crate::registry::Registry;
use crate::runner::{Plan, PlanKind, check_threads, seeds};
use crate::{Error, Result};
use std::path::PathBuf;

/// The estimators of a suite without `--estimator`: the registry's rows flagged for the
/// suite (every built-in filter and `raw`; not the oracle `truth`, a registered estimator or
/// a plug-in).
pub fn default_estimators(registry: &Registry) -> Vec<String> {
    registry.suite_names()
}

/// How to run a suite.
#[derive(Debug, Clone)]
pub(crate) struct SuiteOptions {
    /// Estimators (empty: [`default_estimators`]).
    pub estimators: Vec<String>,
    /// The plug-ins' time limits.
    pub timeouts: Timeouts,
    /// Seeds per (scenario, estimator), 0 to N−1 (None: [`DEFAULT_SEEDS`], or
    /// [`QUICK_SEEDS`] with `quick`).
    pub seeds: Option<u64>,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Output folder.
    pub out: PathBuf,
    /// A smoke test: [`QUICK_SEEDS`] seeds and [`QUICK_DURATION`] s runs.
    pub quick: bool,
    /// Only these battery scenarios (empty: all).
    pub only: Vec<String>,
    /// `--set` assignments that put the battery on another arm ([`ARM_KEYS`] only).
    pub sets: Vec<String>,
    /// Continue the journal in the folder.
    pub resume: bool,
    /// Run only shard `(i, n)` of the jobs.
    pub shard: Option<(usize, usize)>,
    /// Take over a lock that names another host.
    pub force_lock: bool,
    /// Where the bound's Jacobian comes from (`--bound`).
    pub bound: crate::bound::BoundMode,
    /// Which battery (`--battery`; v2 by default).
    pub battery: super::Battery,
}

impl Default for SuiteOptions {
    /// The whole battery with the default estimators and seeds into `results/suite`.
    fn default() -> Self {
        Self {
            estimators: Vec::new(),
            timeouts: Timeouts::default(),
            seeds: None,
            threads: 0,
            out: PathBuf::from("results/suite"),
            quick: false,
            only: Vec::new(),
            sets: Vec::new(),
            resume: false,
            shard: None,
            force_lock: false,
            bound: crate::bound::BoundMode::default(),
            battery: super::Battery::default(),
        }
    }
}

/// The scenarios of `which` to run: `only` (checked: each name once, every one in the
/// battery), or the whole battery.
fn battery(registry: &Registry, which: Battery, only: &[String]) -> Result<Vec<super::BatteryScenario>> {
    for (k, o) in only.iter().enumerate() {
        if only[..k].contains(o) {
            return Err(Error::Usage(format!("--only {o} is given twice")));
        }
    }
    super::select(registry, which, only)
}

/// The text of `suite --list` of battery `which` for `only` (all of it when empty).
///
/// # Errors
/// A name given twice or not in the battery.
pub(crate) fn list(registry: &Registry, which: Battery, only: &[String]) -> Result<String> {
    Ok(super::list_of(which, &battery(registry, which, only)?))
}

/// The suite's plan: one cell per battery scenario, every estimator and seed.
///
/// # Errors
/// Bad input, named.
pub(crate) fn plan(registry: &Registry, opts: &SuiteOptions) -> Result<Plan> {
    let n = opts.seeds.unwrap_or(if opts.quick { QUICK_SEEDS } else { DEFAULT_SEEDS } as u64);
    let seeds = seeds(0, n)?;
    check_threads(opts.threads)?;
    let estimators =
        if opts.estimators.is_empty() { default_estimators(registry) } else { opts.estimators.clone() };
    if estimators.iter().all(|e| e == ORACLE) {
        return Err(Error::Usage(format!(
            "--estimator {ORACLE} alone: `{ORACLE}` is an oracle and is not scored; add an estimator"
        )));
    }
    let chosen = battery(registry, opts.battery, &opts.only)?;
    if !opts.sets.is_empty() && chosen.iter().any(|b| super::ARM_SECTION.contains(&b.name)) {
        return Err(Error::Usage(format!(
            "suite --set {}: the battery on your arm is the two-link section; add --battery v1 (or --only its scenarios)",
            opts.sets[0]
        )));
    }
    let battery: Vec<(String, crate::scenario::ScenarioSource)> =
        chosen.into_iter().map(|b| (b.name.to_string(), b.source)).collect();
    let mut sets = if opts.quick { vec![format!("duration={QUICK_DURATION:?}")] } else { vec![] };
    let mut arm = None;
    for s in &opts.sets {
        let (key, value) = s.split_once('=').map_or((s.trim(), ""), |(k, v)| (k.trim(), v.trim()));
        if !ARM_KEYS.contains(&key) {
            return Err(Error::Usage(format!(
                "suite --set {key}: the battery is fixed; --set takes only the arm's keys ({}) to run it on your arm",
                ARM_KEYS.join(", ")
            )));
        }
        if key == "plant.model" {
            arm = Some(value.trim_matches('"').to_string());
        }
        sets.push(s.clone());
    }
    let kind = PlanKind::Battery { quick: opts.quick, version: opts.battery.version() };
    let mut plan = Plan::battery(registry, &battery, &sets, estimators, seeds, opts.timeouts, kind)?;
    plan.bound = opts.bound;
    // The model as the manifest stores it (absolute), else as given.
    plan.arm = arm.map(|given| {
        plan.cells
            .first()
            .and_then(|c| c.scenario.plant.model.as_ref())
            .map_or(given, |m| m.display().to_string())
    });
    Ok(plan)
}

/// The keys `suite --set` takes: those that say which arm the battery runs on.
pub(crate) const ARM_KEYS: [&str; 6] = [
    "plant.model",
    "plant.joints",
    "plant.actuators",
    "plant.timestep",
    "plant.integrator",
    "nominal.from_model",
];

/// The note on every report of a battery run on another arm.
pub(crate) fn arm_note(arm: &str) -> String {
    format!(
        "Arm: {arm} (suite --set plant.model). These numbers are not comparable with the battery on Table I."
    )
}

/// The manifest of a suite's plan (and, with the shard, the plan that `--resume` compares):
/// versions, battery version, every resolved scenario with its timing, estimators, seeds.
pub(crate) fn manifest(plan: &Plan, shard: Option<(usize, usize)>) -> SuiteManifest {
    SuiteManifest {
        versions: Versions::current(),
        command: "suite".into(),
        suite_version: battery_version(plan),
        quick: matches!(plan.kind, PlanKind::Battery { quick: true, .. }),
        scenarios: plan
            .cells
            .iter()
            .map(|c| SuiteScenario {
                name: c.name.clone(),
                scenario: c.scenario.clone(),
                steps: c.timing.steps,
                substeps: c.timing.substeps,
                plant_timestep: c.timing.timestep,
            })
            .collect(),
        estimators: plan.estimators.clone(),
        estimator_specs: plan.estimator_specs(),
        seeds: plan.seeds.clone(),
        shard: shard.map(Shard::new),
        bound: plan.bound,
        arm: plan.arm.clone(),
        arm_note: plan.arm.as_deref().map(arm_note),
        files: None,
    }
}

/// The battery version of a suite's plan (the current one for another plan).
pub(crate) fn battery_version(plan: &Plan) -> u32 {
    match plan.kind {
        PlanKind::Battery { version, .. } => version,
        _ => super::SUITE_VERSION,
    }
}

/// Stages every result file of a whole suite (`plan`: its estimators, seeds, `--quick`, arm
/// and battery version) from its `summary.csv` and `timing.csv` text; returns
/// `leaderboard.md`. The one path of both a suite and `merge`.
///
/// # Errors
/// Rows that cannot be scored, or I/O.
pub(crate) fn stage_results(
    publisher: &Publisher,
    summary: &str,
    timing: &str,
    plan: &Plan,
) -> Result<String> {
    publisher.add("summary.csv", summary.as_bytes())?;
    publisher.add("timing.csv", timing.as_bytes())?;
    let mut runs = parse_summary(summary)?;
    attach_timing(&mut runs, timing)?;
    publisher.add("aggregate.csv", aggregate_text(&runs, &plan.estimators).as_bytes())?;
    let lb = score(&runs)?;
    let meta = ReportMeta {
        provenance: Provenance::current(&plan.seeds),
        arm: plan.arm.clone(),
        suite_version: battery_version(plan),
        ..ReportMeta::new(matches!(plan.kind, PlanKind::Battery { quick: true, .. }))
    };
    let md = leaderboard_md(&lb, &meta);
    publisher.add("leaderboard.md", md.as_bytes())?;
    publisher.add("leaderboard.csv", leaderboard_csv(&lb, &meta).as_bytes())?;
    publisher.add("report.html", report_html(&lb, &meta).as_bytes())?;
    Ok(md)
}

/// `aggregate.csv`: per scenario (in run order), mean ± 95% CI of every metric per estimator
/// (and of `err_q`, `err_dq` in a scenario of an arm with n joints).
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
                filter_s: f64::NAN,
                joints: None,
            })
            .collect();
        let (rows, _) = aggregate(&records, 1, estimators);
        let joint = crate::aggregate::aggregate_joint_errors(
            runs[start..end].iter().map(|r| (0, r.estimator.as_str(), r.seed, r.joint_err)),
            1,
            estimators,
        );
        let csv = output::aggregate_csv(name, &[String::new()], &rows, &joint);
        if text.is_empty() {
            text = csv;
        } else {
            text.push_str(csv.split_once('\n').map_or("", |(_, rest)| rest));
        }
        start = end;
    }
    text
}
