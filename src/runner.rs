//! The one plan of `run`, `sweep` and `suite`, and how a job of it runs. A plan is cells ×
//! seeds × estimators; a cell is a grid cell (`run` has one, `sweep` the grid's) or a battery
//! scenario (`suite`). Every check of the command's input is made here, before any work,
//! with the limits ([`MAX_SEEDS`], [`MAX_JOBS`], [`MAX_THREADS`]) in one place. The jobs run
//! on the long-run engine's worker pool ([`crate::longrun::execute`]), results in a fixed
//! order whatever the thread count.

use crate::aggregate::RunRecord;
use crate::episode::{NoRecord, timed_episode};
use crate::estimator::{self, Estimator};
use crate::output::manifest::{CellTiming, Manifest, Shard, SuiteManifest, Versions};
use crate::output::{SummaryRow, TimingRow, TraceWriter};
use crate::plant::{DEFAULT_TIMESTEP, ModelParams, MujocoPlant, PlantSpec, with_plant};
use crate::plugin::Timeouts;
use crate::registry::{self, EstimatorSpec, Registry, RunContext};
use crate::replay::{self, LogHead};
use crate::scenario::{
    Engine, Grid, Origin, PlantChange, PlantConfig, Scenario, ScenarioSource, Timing, parse_value,
    plant_changes,
};
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Most worker threads `--jobs` may ask for.
pub(crate) const MAX_THREADS: usize = 1024;

/// Most seeds one command may ask for.
pub(crate) const MAX_SEEDS: u64 = 10_000_000;

/// Most runs (cells × seeds × estimators) one plan may have.
pub(crate) const MAX_JOBS: usize = 100_000_000;

/// Estimators `run`, `sweep` and `bench` run when none is given.
pub(crate) const DEFAULT_ESTIMATORS: [&str; 2] = ["ekf", "arekf"];

/// What `run`, `sweep` and `bench` are asked to plan (the command line's scenario, estimator,
/// seed and plug-in options, mapped once by the CLI layer).
#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// Preset name or scenario TOML file.
    pub scenario: String,
    /// Estimators (built-in, registered, or `exec:COMMAND`); empty: [`DEFAULT_ESTIMATORS`].
    pub estimators: Vec<String>,
    /// The first seed.
    pub seed: u64,
    /// Number of seeds (1 to [`MAX_SEEDS`]).
    pub seeds: u64,
    /// `KEY=VALUE` overrides of the scenario.
    pub sets: Vec<String>,
    /// The plug-ins' time limits.
    pub timeouts: Timeouts,
    /// Where the bound's Jacobian comes from (`--bound`).
    pub bound: crate::bound::BoundMode,
}

impl Default for PlanOptions {
    /// The paper benchmark: scenario `paper`, ekf and arekf, seeds 0–9.
    fn default() -> Self {
        Self {
            scenario: "paper".into(),
            estimators: Vec::new(),
            seed: 0,
            seeds: 10,
            sets: Vec::new(),
            timeouts: Timeouts::default(),
            bound: crate::bound::BoundMode::default(),
        }
    }
}

/// Checks `--jobs` against [`MAX_THREADS`].
///
/// # Errors
/// [`Error::Usage`] above it.
pub(crate) fn check_threads(threads: usize) -> Result<()> {
    if threads > MAX_THREADS {
        return Err(Error::Usage(format!("--jobs {threads} is more than {MAX_THREADS}")));
    }
    Ok(())
}

/// The seeds `first`, `first` + 1, …, `first` + `count` − 1, checked (1 to [`MAX_SEEDS`] of
/// them, the last one a u64).
///
/// # Errors
/// [`Error::Usage`] naming the limit.
pub(crate) fn seeds(first: u64, count: u64) -> Result<Vec<u64>> {
    if count == 0 {
        return Err(Error::Usage("--seeds must be at least 1".into()));
    }
    let last = first
        .checked_add(count - 1)
        .ok_or_else(|| Error::Usage("--seed + --seeds − 1 exceeds the largest seed".into()))?;
    if count > MAX_SEEDS {
        return Err(Error::Usage(format!("--seeds {count} is more than {MAX_SEEDS}")));
    }
    Ok((first..=last).collect())
}

/// One cell of a plan: a grid cell (`run`'s one, `sweep`'s) or a battery scenario (`suite`),
/// with its resolved, validated scenario.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The scenario's name (`summary.csv`'s `scenario` column): the plan's for a grid cell,
    /// the battery scenario's in a suite.
    pub name: String,
    /// `key=value;…` (empty for a plain run and a battery scenario).
    pub label: String,
    /// The scenario of this cell.
    pub scenario: Scenario,
    /// Its steps and substeps.
    pub timing: Timing,
    /// The parameters of its MuJoCo model file as loaded, before the overrides (None for the
    /// analytic engine and for a plan rebuilt from a manifest).
    pub model: Option<ModelParams>,
    /// The log this cell replays (`replay`: one cell per log; None for the closed loop).
    pub(crate) log: Option<LogHead>,
    /// The resolved setup of an arm with n joints (None for the two-link arm).
    pub joints: Option<Box<crate::joints::JointSetup>>,
}

impl Cell {
    /// The true plant of this cell's runs.
    pub fn plant_spec(&self) -> PlantSpec {
        plant_spec(&self.scenario, &self.timing)
    }
}

/// The true plant of scenario `sc` run with timing `tm`: its engine, model, overrides,
/// timestep, integrator and substeps.
pub fn plant_spec(sc: &Scenario, tm: &Timing) -> PlantSpec {
    match sc.plant.engine {
        Engine::Mujoco => PlantSpec::Mujoco {
            model: sc.plant.model.clone(),
            actuators: sc.plant.actuators,
            joints: sc.plant.joint_choice(),
            overrides: sc.plant.overrides(),
            timestep: tm.timestep,
            integrator: sc.plant.integrator,
            substeps: tm.substeps,
        },
        Engine::Analytic => PlantSpec::Analytic {
            params: sc.plant.overrides().apply_to(&crate::arm::ArmParams::table_i()),
            timestep: tm.timestep,
            substeps: tm.substeps,
        },
    }
}

/// What a plan's cells are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanKind {
    /// The cells of a grid (one cell without axes): `run` and `sweep`.
    Grid,
    /// The battery's scenarios, one cell each: `suite` (`quick`: its `--quick` form).
    Battery {
        /// A `--quick` suite.
        quick: bool,
        /// The battery's version (`suite_version`).
        version: u32,
    },
    /// One cell per recorded log, the scenario's settings in each: `replay`.
    Replay {
        /// The longest period a log may have, s.
        max_gap: f64,
    },
}

/// Everything a run, sweep or suite will do, checked before anything runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Scenario name (summary's `scenario` column of a grid plan; the first battery
    /// scenario's in a suite, where each cell has its own).
    pub scenario_name: String,
    /// The base scenario (after `--set`, before the grid; the first battery scenario).
    pub base: Scenario,
    /// The grid (no axes in a suite).
    pub grid: Grid,
    /// Whether the cells are a grid's or the battery's.
    pub kind: PlanKind,
    /// Cells, in grid (or battery) order.
    pub cells: Vec<Cell>,
    /// Estimators' names as shown in the outputs (a plug-in's from its hello), in
    /// command-line order.
    pub estimators: Vec<String>,
    /// What each of [`Plan::estimators`] is (built-in, registered, or plug-in command).
    pub specs: Vec<EstimatorSpec>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Every `[plant]` override that changed a value of the model file, cell by cell (the
    /// manifest's `plant_overrides`).
    pub plant_overrides: Vec<PlantChange>,
    /// Where the Cramér–Rao bound's Jacobian comes from (`--bound`; default analytic).
    pub bound: crate::bound::BoundMode,
    /// The arm a suite's battery runs on when `suite --set plant.model=…` gives one (None: the
    /// battery's own arms, Table I and the realistic arm).
    pub arm: Option<String>,
}

/// One run of the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// Cell index.
    pub cell: usize,
    /// Estimator index.
    pub estimator: usize,
    /// Seed index.
    pub seed: usize,
}

/// What [`Plan::build`] makes a plan of.
struct Build<'a> {
    /// The estimators by name (the built-ins and a user's), with their tuning types.
    registry: &'a Registry,
    /// The scenario sources with their names (a grid plan: one, named by its scenario).
    sources: &'a [(Option<String>, ScenarioSource)],
    sets: &'a [String],
    grid: Grid,
    estimators: Vec<String>,
    seeds: Vec<u64>,
    /// The cells' timing, from a manifest (no model file needed).
    timings: Option<&'a [Timing]>,
    timeouts: Timeouts,
    /// The estimators' names as shown, from a manifest (no plug-in is started).
    names: Option<Vec<String>>,
    kind: PlanKind,
}

impl Plan {
    /// Resolves `source` with `sets` and every grid cell, validates everything (scenario
    /// values, timing, model file and its conventions, estimator names), so that bad input
    /// fails before any work. Prints one warning line per `[plant]` override the override rule
    /// drops and per unused `[estimator.plugin.NAME]` table. Plug-ins get the default time
    /// limits ([`Plan::from_options`] takes others).
    ///
    /// # Errors
    /// The first problem found, naming it.
    pub fn new(
        registry: &Registry,
        source: &ScenarioSource,
        sets: &[String],
        grid: Grid,
        estimators: Vec<String>,
        seeds: Vec<u64>,
    ) -> Result<Self> {
        Self::build(Build {
            registry,
            sources: &[(None, source.clone())],
            sets,
            grid,
            estimators,
            seeds,
            timings: None,
            timeouts: Timeouts::default(),
            names: None,
            kind: PlanKind::Grid,
        })
    }

    /// The plan of `run`, `sweep` or `bench`: `opts` over `grid` (no axes: one cell). Every
    /// `exec:` estimator is started once here to learn its name.
    ///
    /// # Errors
    /// The first problem found, naming it.
    pub fn from_options(registry: &Registry, opts: &PlanOptions, grid: Grid) -> Result<Self> {
        let source = ScenarioSource::load(&opts.scenario)?;
        let estimators = if opts.estimators.is_empty() {
            DEFAULT_ESTIMATORS.iter().map(|s| s.to_string()).collect()
        } else {
            opts.estimators.clone()
        };
        let mut plan = Self::build(Build {
            registry,
            sources: &[(None, source)],
            sets: &opts.sets,
            grid,
            estimators,
            seeds: seeds(opts.seed, opts.seeds)?,
            timings: None,
            timeouts: opts.timeouts,
            names: None,
            kind: PlanKind::Grid,
        })?;
        plan.bound = opts.bound;
        Ok(plan)
    }

    /// The plan of a suite: one cell per battery scenario (`battery`: names and sources, in
    /// order), each with `sets` applied and built exactly as `run` builds its one cell, so the
    /// suite accepts every estimator that `run` accepts; `kind` is the suite's [`PlanKind::Battery`].
    ///
    /// # Errors
    /// The first problem found, naming it.
    pub fn battery(
        registry: &Registry,
        battery: &[(String, ScenarioSource)],
        sets: &[String],
        estimators: Vec<String>,
        seeds: Vec<u64>,
        timeouts: Timeouts,
        kind: PlanKind,
    ) -> Result<Self> {
        let sources: Vec<(Option<String>, ScenarioSource)> =
            battery.iter().map(|(n, s)| (Some(n.clone()), s.clone())).collect();
        Self::build(Build {
            registry,
            sources: &sources,
            sets,
            grid: Grid::default(),
            estimators,
            seeds,
            timings: None,
            timeouts,
            names: None,
            kind,
        })
    }

    /// The plan of `replay`: the scenario of `opts` with its overrides, one cell per log of
    /// `logs` (each read through once here, so a bad row fails before any work), one seed.
    ///
    /// # Errors
    /// The first problem found, naming it (a log's: its file, line and column).
    pub(crate) fn replay(
        registry: &Registry,
        opts: &PlanOptions,
        logs: &[PathBuf],
        max_gap: f64,
        map: &replay::ColumnMap,
        truth_from: Option<&replay::TruthFrom>,
    ) -> Result<Self> {
        if logs.is_empty() {
            return Err(Error::Usage("replay needs at least one log file".into()));
        }
        if !(max_gap > 0.0 && max_gap.is_finite()) {
            return Err(Error::Usage(format!(
                "--max-gap {} is not allowed: must be a finite number of seconds > 0",
                crate::format::number(max_gap)
            )));
        }
        for (k, l) in logs.iter().enumerate() {
            if logs[..k].contains(l) {
                return Err(Error::Usage(format!("log {} is given twice", l.display())));
            }
        }
        let mut plan = Self::from_options(registry, opts, Grid::default())?;
        plan.kind = PlanKind::Replay { max_gap };
        let Some(cell) = plan.cells.pop() else {
            return Err(Error::Usage("no scenario to replay with".into()));
        };
        let settings = replay::settings(&cell.scenario, max_gap);
        let map = map.over(&cell.scenario.replay.columns);
        for path in logs {
            let head = LogHead::scan(path, &map, truth_from, settings)?;
            plan.cells.push(Cell {
                label: head.file.name.clone(),
                timing: Timing { steps: head.steps, ..cell.timing },
                log: Some(head),
                ..cell.clone()
            });
        }
        let oracle = plan
            .specs
            .iter()
            .zip(&plan.estimators)
            .find(|(s, _)| matches!(s, EstimatorSpec::Named(e) if e.name() == "truth"));
        if let (Some((_, name)), Some(c)) =
            (oracle, plan.cells.iter().find(|c| c.log.as_ref().is_some_and(|l| !l.has_truth)))
        {
            return Err(Error::Usage(format!(
                "--estimator {name} hands over the true state, which {} does not have (q1, q2, dq1, dq2)",
                c.label
            )));
        }
        plan.seeds = vec![opts.seed];
        Ok(plan)
    }

    /// The one constructor: sources × grid cells, every check of the plan's input.
    fn build(b: Build<'_>) -> Result<Self> {
        let Build { registry, sources, sets, grid, estimators, seeds, timings, timeouts, names, kind } = b;
        let mut srcs = Vec::with_capacity(sources.len());
        for (name, source) in sources {
            let mut src = source.clone();
            for s in sets {
                src.set(s)?;
            }
            srcs.push((name, src));
        }
        for axis in &grid.axes {
            let under = |a: &str, b: &str| a == b || a.starts_with(&format!("{b}."));
            if let Some(s) = sets.iter().find(|s| {
                let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
                under(key, &axis.key) || under(&axis.key, key)
            }) {
                return Err(Error::Usage(format!(
                    "{} is both a grid axis and a --set (`--set {s}`): give it in one of them",
                    axis.key
                )));
            }
        }
        let Some((_, first)) = srcs.first() else {
            return Err(Error::Usage("no scenario to run".into()));
        };
        let base = first.resolve(registry)?;
        for (k, e) in estimators.iter().enumerate() {
            if estimators[..k].contains(e) {
                return Err(Error::Usage(format!("--estimator {e} is given twice")));
            }
        }
        if estimators.is_empty() {
            return Err(Error::Usage("no estimator given".into()));
        }
        if seeds.is_empty() {
            return Err(Error::Usage("--seeds must be at least 1".into()));
        }
        grid.validate()?;
        let n_cells = grid.len().saturating_mul(srcs.len());
        let n_jobs = n_cells.checked_mul(seeds.len()).and_then(|n| n.checked_mul(estimators.len()));
        if n_jobs.is_none_or(|n| n > MAX_JOBS) {
            let noun = if kind == PlanKind::Grid { "cell" } else { "scenario" };
            return Err(Error::Usage(format!(
                "{} × {} × {} is more than {MAX_JOBS} runs",
                crate::output::count(n_cells, noun),
                crate::output::count(seeds.len(), "seed"),
                crate::output::count(estimators.len(), "estimator")
            )));
        }
        if timings.is_some_and(|t| t.len() != n_cells) {
            return Err(Error::Usage("manifest.json: cell_timing does not match the grid".into()));
        }
        let mut cells = Vec::with_capacity(n_cells);
        let (mut warnings, mut plant_overrides, mut models) = (Vec::new(), Vec::new(), Vec::new());
        for (name, src) in &srcs {
            for i in 0..grid.len() {
                let mut cs = src.clone();
                for (k, v) in grid.cell(i) {
                    cs.set_value_as(&k, parse_value(&v), Origin::Grid)?;
                }
                let mut scenario = cs.resolve(registry).map_err(|e| in_cell(e, &grid, i))?;
                let label = grid.label(i);
                if let Some(arm) = crate::joints::joint_model(&scenario).map_err(|e| in_cell(e, &grid, i))? {
                    let setup = crate::joints::JointSetup::resolve(&scenario, &arm)
                        .map_err(|e| in_cell(e, &grid, i))?;
                    // The payload keys not given follow the end-effector body's nominal mass.
                    let mass = setup.nominal_end_effector_mass();
                    scenario.estimator.complete_payload_keys(mass).map_err(|e| in_cell(e, &grid, i))?;
                    if matches!(kind, PlanKind::Replay { .. }) || !grid.axes.is_empty() {
                        return Err(Error::Usage(format!(
                            "{}: an arm with {} joints runs with `run` and `suite` only for now (sweeps and replays of it are not built yet)",
                            scenario.name,
                            setup.joints()
                        )));
                    }
                    let timing = match timings {
                        Some(t) => t[cells.len()],
                        None => scenario.timing(setup.timestep).map_err(|e| in_cell(e, &grid, i))?,
                    };
                    let name = name.as_ref().map_or_else(|| base.name.clone(), String::clone);
                    cells.push(Cell {
                        name,
                        label,
                        scenario,
                        timing,
                        model: None,
                        log: None,
                        joints: Some(Box::new(setup)),
                    });
                    continue;
                }
                if let Some(key) = crate::joints::joint_only_key(&scenario) {
                    return Err(in_cell(
                        Error::scenario(
                            key,
                            "applies to arms with n joints only (docs/arms.md); the two-link arm's filters and controller believe the [nominal] parameters, its per-joint values are pairs",
                        ),
                        &grid,
                        i,
                    ));
                }
                // A two-link file: the payload keys not given follow its link 2's nominal mass
                // (`resolve` has done it already for every other two-link scenario).
                let m2 = scenario.nominal.params().m2;
                scenario.estimator.complete_payload_keys(m2).map_err(|e| in_cell(e, &grid, i))?;
                let (timing, model) = match timings {
                    Some(t) => (t[cells.len()], None),
                    None => {
                        let model = model_params(&scenario, &mut models, &mut warnings)
                            .map_err(|e| in_cell(e, &grid, i))?;
                        let timestep = match (scenario.plant.timestep, model) {
                            (Some(dt), _) => dt,
                            (None, Some((dt, _))) => dt,
                            (None, None) => DEFAULT_TIMESTEP,
                        };
                        let timing = scenario.timing(timestep).map_err(|e| in_cell(e, &grid, i))?;
                        for d in cs.dropped_plant_overrides() {
                            let line = format!("warning: {d}");
                            if !warnings.contains(&line) {
                                warnings.push(line);
                            }
                        }
                        let file = model
                            .map_or_else(|| ModelParams::of_arm(&crate::arm::ArmParams::table_i()), |m| m.1);
                        let cell = (!grid.axes.is_empty()).then_some(label.as_str());
                        plant_overrides.extend(plant_changes(&scenario, &file, &cs.plant_sources(), cell));
                        (timing, model.map(|m| m.1))
                    }
                };
                let name = name.as_ref().map_or_else(|| base.name.clone(), String::clone);
                cells.push(Cell { name, label, scenario, timing, model, log: None, joints: None });
            }
        }
        let (estimators, specs) = match names {
            Some(names) => registry::resolve_named(registry, &estimators, names, timeouts)?,
            None => registry::resolve(registry, &estimators, timeouts)?.into_iter().unzip(),
        };
        for cell in &cells {
            let Some(setup) = cell.joints.as_deref() else { continue };
            for (name, spec) in estimators.iter().zip(&specs) {
                crate::registry::joint_estimator_available(name, spec, setup.joints()).map_err(
                    |e| match e {
                        Error::Usage(m) if matches!(kind, PlanKind::Battery { .. }) => {
                            Error::Usage(format!("battery scenario `{}`: {m}", cell.name))
                        }
                        e => e,
                    },
                )?;
            }
        }
        if timings.is_none() {
            let plugins: Vec<&str> = estimators
                .iter()
                .zip(&specs)
                .filter(|(_, s)| matches!(s, EstimatorSpec::Plugin(_)))
                .map(|(n, _)| n.as_str())
                .collect();
            let tables = cells.iter().flat_map(|c| c.scenario.estimator.plugin.keys());
            for k in tables.filter(|k| !plugins.contains(&k.as_str())) {
                let line = format!(
                    "warning: [estimator.plugin.{k}] is not used: no plug-in of this run is called `{k}` ({})",
                    if plugins.is_empty() {
                        "it has none".to_string()
                    } else {
                        format!("its plug-ins: {}", plugins.join(", "))
                    }
                );
                if !warnings.contains(&line) {
                    warnings.push(line);
                }
            }
            for w in &warnings {
                eprintln!("{w}");
            }
        }
        // An arm's payload keys are completed per cell, from its model: the manifest's base
        // scenario of a run (one source, no grid for an arm) is that cell's.
        let base = match cells.first() {
            Some(c) if c.joints.is_some() && srcs.len() == 1 && grid.axes.is_empty() => c.scenario.clone(),
            _ => base,
        };
        Ok(Self {
            scenario_name: base.name.clone(),
            base,
            grid,
            kind,
            cells,
            estimators,
            specs,
            seeds,
            plant_overrides,
            bound: crate::bound::BoundMode::default(),
            arm: None,
        })
    }

    /// Rebuilds the plan of a `run` or `sweep` from its `manifest.json` (for `merge`).
    ///
    /// # Errors
    /// A manifest that does not describe a valid plan.
    pub fn from_manifest(registry: &Registry, m: &Manifest) -> Result<Self> {
        let source = source_of(&m.scenario)?;
        let timings: Vec<Timing> = m
            .cell_timing
            .iter()
            .map(|t| Timing { steps: t.steps, substeps: t.substeps, timestep: t.plant_timestep })
            .collect();
        let mut plan = Self::build(Build {
            registry,
            sources: &[(None, source)],
            sets: &[],
            grid: Grid { axes: m.grid.clone() },
            // Plug-ins are recorded by command (`exec:…`) beside their names.
            estimators: m.estimator_specs.clone().unwrap_or_else(|| m.estimators.clone()),
            seeds: m.seeds.clone(),
            timings: Some(&timings),
            timeouts: Timeouts::default(),
            names: Some(m.estimators.clone()),
            kind: PlanKind::Grid,
        })?;
        // Recorded when the sweep ran, from the model file the merge does not need.
        plan.plant_overrides = m.plant_overrides.clone();
        plan.bound = m.bound;
        Ok(plan)
    }

    /// Rebuilds the plan of a suite from its `manifest.json` (for `merge`).
    ///
    /// # Errors
    /// A manifest that does not describe a valid plan.
    pub fn from_suite_manifest(registry: &Registry, m: &SuiteManifest) -> Result<Self> {
        let mut sources = Vec::with_capacity(m.scenarios.len());
        for s in &m.scenarios {
            sources.push((Some(s.name.clone()), source_of(&s.scenario)?));
        }
        let timings: Vec<Timing> = m
            .scenarios
            .iter()
            .map(|s| Timing { steps: s.steps, substeps: s.substeps, timestep: s.plant_timestep })
            .collect();
        let mut plan = Self::build(Build {
            registry,
            sources: &sources,
            sets: &[],
            grid: Grid::default(),
            estimators: m.estimator_specs.clone().unwrap_or_else(|| m.estimators.clone()),
            seeds: m.seeds.clone(),
            timings: Some(&timings),
            timeouts: Timeouts::default(),
            names: Some(m.estimators.clone()),
            kind: PlanKind::Battery { quick: m.quick, version: m.suite_version },
        })?;
        plan.bound = m.bound;
        plan.arm = m.arm.clone();
        Ok(plan)
    }

    /// The manifest of a grid plan (`run`, `sweep`): resolved scenario, grid, cells, seeds,
    /// versions, git revision (and the shard); the publish adds the list of files.
    pub fn manifest(&self, shard: Option<(usize, usize)>) -> Manifest {
        Manifest {
            versions: Versions::current(),
            command: None,
            scenario: self.base.clone(),
            grid: self.grid.axes.clone(),
            cells: self.labels(),
            cell_timing: self
                .cells
                .iter()
                .map(|c| CellTiming {
                    steps: c.timing.steps,
                    substeps: c.timing.substeps,
                    plant_timestep: c.timing.timestep,
                })
                .collect(),
            estimators: self.estimators.clone(),
            estimator_specs: self.estimator_specs(),
            seeds: self.seeds.clone(),
            plant_overrides: self.plant_overrides.clone(),
            shard: shard.map(Shard::new),
            metric: None,
            traces: false,
            bound: self.bound,
            files: None,
        }
    }

    /// Every estimator's command-line argument, when a plug-in runs (else None).
    pub fn estimator_specs(&self) -> Option<Vec<String>> {
        let plugin = self.specs.iter().any(|s| matches!(s, EstimatorSpec::Plugin(_)));
        plugin.then(|| self.specs.iter().map(EstimatorSpec::argument).collect())
    }

    /// Number of jobs (cells × seeds × estimators; bounded by [`MAX_JOBS`]).
    pub fn job_count(&self) -> usize {
        self.cells.len() * self.seeds.len() * self.estimators.len()
    }

    /// Job `i` of [`Plan::jobs`] without building the list.
    pub fn job(&self, i: usize) -> Job {
        let (ne, ns) = (self.estimators.len(), self.seeds.len());
        Job { cell: i / (ne * ns), seed: i / ne % ns, estimator: i % ne }
    }

    /// All jobs in output order: cell, then seed, then estimator.
    pub fn jobs(&self) -> Vec<Job> {
        (0..self.job_count()).map(|i| self.job(i)).collect()
    }

    /// The identity of job `i`: the first fields of its `summary.csv` row.
    pub fn key(&self, i: usize) -> crate::longrun::JobKey {
        let j = self.job(i);
        let cell = &self.cells[j.cell];
        crate::longrun::JobKey {
            scenario: cell.name.clone(),
            cell: cell.label.clone(),
            cell_index: j.cell,
            estimator: self.estimators[j.estimator].clone(),
            seed: self.seeds[j.seed],
        }
    }

    /// Cell labels in order.
    pub fn labels(&self) -> Vec<String> {
        self.cells.iter().map(|c| c.label.clone()).collect()
    }

    /// The trace file name of a job: `{cell{N}_}{estimator}_seed{seed}.csv` (the cell prefix
    /// when the grid has axes).
    pub fn trace_name(&self, job: &Job) -> String {
        if matches!(self.kind, PlanKind::Replay { .. }) {
            return format!("log{}_{}.csv", job.cell, self.estimators[job.estimator]);
        }
        let prefix = if self.grid.axes.is_empty() { String::new() } else { format!("cell{}_", job.cell) };
        format!("{prefix}{}_seed{}.csv", self.estimators[job.estimator], self.seeds[job.seed])
    }

    /// The `summary.csv` text of `records` (in job order).
    pub fn summary_csv(&self, records: &[RunRecord]) -> String {
        let rows: Vec<SummaryRow> = records
            .iter()
            .map(|r| SummaryRow::new(&self.cells[r.cell].name, &self.cells[r.cell].label, r))
            .collect();
        let text = crate::output::csv_file(&rows);
        if self.has_joint_arm() { crate::output::joints::with_joint_columns(&text, records) } else { text }
    }

    /// The `joints.csv` text of `records`: the per-joint metrics of the runs of arms with n
    /// joints, long format.
    pub(crate) fn joints_csv(&self, records: &[RunRecord]) -> String {
        crate::output::joints::joints_csv(records, |c| {
            (self.cells[c].name.as_str(), self.cells[c].label.as_str())
        })
    }

    /// The `timing.csv` rows of `records` (in job order).
    pub fn timing_rows(&self, records: &[RunRecord]) -> Vec<TimingRow> {
        records
            .iter()
            .map(|r| TimingRow::new(&self.cells[r.cell].name, &self.cells[r.cell].label, r))
            .collect()
    }

    /// Runs one job; with `trace` the trace CSV is written to that path.
    ///
    /// # Errors
    /// Only for I/O on the trace file or a model that fails to load (validated earlier).
    pub fn run_job(&self, job: &Job, trace: Option<&Path>) -> Result<RunRecord> {
        let cell = &self.cells[job.cell];
        let sc = &cell.scenario;
        let name = &self.estimators[job.estimator];
        let seed = self.seeds[job.seed];
        let cfg = sc.estimator_config();
        let ctx = RunContext {
            scenario_name: &cell.name,
            cell: &cell.label,
            scenario: sc,
            seed,
            steps: cell.timing.steps,
        };
        let (mut est, fault) = registry::build(name, &self.specs[job.estimator], &ctx)?;
        if let (Some(log), PlanKind::Replay { max_gap }) = (&cell.log, self.kind) {
            let start = Instant::now();
            let (mut metrics, filter_s) = match trace {
                Some(path) => {
                    let mut w = crate::output::ReplayTraceWriter::create(path)?;
                    let m = replay::replay_log(sc, log, max_gap, est.as_mut(), Some(&mut w))?;
                    w.finish()?;
                    m
                }
                None => replay::replay_log(sc, log, max_gap, est.as_mut(), None)?,
            };
            let wall_s = start.elapsed().as_secs_f64();
            drop(est);
            plugin_fault(fault, &cell.label, seed, &mut metrics);
            return Ok(RunRecord {
                cell: job.cell,
                estimator: name.clone(),
                seed,
                metrics,
                wall_s,
                filter_s,
                joints: None,
            });
        }
        if let Some(setup) = &cell.joints {
            drop(est);
            return self.run_joint_job(job, setup, &ctx, trace);
        }
        let mut raw = match sc.controller.feedback {
            crate::control::Feedback::Raw => {
                Some(Box::new(estimator::Raw::new(cfg.process.ts)) as Box<dyn Estimator>)
            }
            _ => None,
        };
        let ((metrics, filter_s), wall_s) = with_plant(&cell.plant_spec(), |plant| {
            let start = Instant::now();
            let raw = raw.as_mut().map(|r| r.as_mut() as &mut dyn Estimator);
            let metrics = match trace {
                Some(path) => {
                    let file_m2 = cell.model.map_or(crate::arm::ArmParams::table_i().m2, |m| m.m[1]);
                    let m2_true = sc.plant.m2.unwrap_or(file_m2) + sc.plant.payload.unwrap_or(0.0);
                    let mut w = TraceWriter::create_for(
                        path,
                        sc.sensor.measure,
                        &est.extras(),
                        &sc.nominal.params(),
                        m2_true,
                    )?;
                    let m =
                        timed_episode(sc, &cell.timing, plant, est.as_mut(), raw, seed, self.bound, &mut w);
                    w.finish()?;
                    m
                }
                None => {
                    timed_episode(sc, &cell.timing, plant, est.as_mut(), raw, seed, self.bound, &mut NoRecord)
                }
            };
            Ok((metrics, start.elapsed().as_secs_f64()))
        })?;
        drop(est);
        let mut metrics = metrics;
        plugin_fault(fault, &cell.label, seed, &mut metrics);
        Ok(RunRecord {
            cell: job.cell,
            estimator: name.clone(),
            seed,
            metrics,
            wall_s,
            filter_s,
            joints: None,
        })
    }

    /// Runs one job of an arm with n joints (`setup`): the plant, the MuJoCo-built controller and
    /// the estimator on the MuJoCo nominal model, built for this run.
    fn run_joint_job(
        &self,
        job: &Job,
        setup: &crate::joints::JointSetup,
        ctx: &RunContext<'_>,
        trace: Option<&Path>,
    ) -> Result<RunRecord> {
        let cell = &self.cells[job.cell];
        let sc = &cell.scenario;
        let name = &self.estimators[job.estimator];
        let seed = self.seeds[job.seed];
        let (mut plant, mut ctrl) = setup.plant_and_controller(cell.timing.substeps)?;
        let (mut est, fault) =
            crate::registry::joint_run_estimator(name, &self.specs[job.estimator], ctx, setup)?;
        let start = Instant::now();
        let (mut metrics, joints, filter_s) = match trace {
            Some(path) => {
                let m = sc.sensor.measure.dim_for(setup.joints());
                let extras = est.extras();
                let d_hat = est.joint_disturbance().is_some();
                let mut w = crate::output::JointTraceWriter::create(
                    path,
                    &setup.arm.names,
                    m,
                    &extras,
                    d_hat,
                    plant.end_effector_mass(),
                )?;
                let r = crate::joints::run_joint_episode_recorded(
                    sc,
                    setup,
                    &cell.timing,
                    &mut plant,
                    &mut ctrl,
                    est.as_mut(),
                    seed,
                    &mut w,
                );
                w.finish()?;
                r
            }
            None => crate::joints::run_joint_episode(
                sc,
                setup,
                &cell.timing,
                &mut plant,
                &mut ctrl,
                est.as_mut(),
                seed,
            ),
        };
        let wall_s = start.elapsed().as_secs_f64();
        drop(est);
        plugin_fault(fault, &cell.label, seed, &mut metrics);
        Ok(RunRecord {
            cell: job.cell,
            estimator: name.clone(),
            seed,
            metrics,
            wall_s,
            filter_s,
            joints: Some(Box::new(joints)),
        })
    }

    /// Whether a cell of the plan is an arm with n joints.
    pub fn has_joint_arm(&self) -> bool {
        self.cells.iter().any(|c| c.joints.is_some())
    }

    /// Runs `jobs` on the worker pool ([`crate::longrun::pool`]) of `threads` threads (0: all
    /// cores), with neither journal nor stop; with `traces`, each job writes its trace file
    /// ([`Plan::trace_name`]) into that folder. Results in the order of `jobs`.
    ///
    /// # Errors
    /// More than [`MAX_THREADS`] threads, or the first job error.
    pub fn run_jobs(&self, jobs: &[Job], threads: usize, traces: Option<&Path>) -> Result<Vec<RunRecord>> {
        check_threads(threads)?;
        let todo: Vec<usize> = (0..jobs.len()).collect();
        let mut slots: Vec<Option<RunRecord>> = Vec::new();
        slots.resize_with(jobs.len(), || None);
        let never = AtomicBool::new(false);
        let run = |k: usize| {
            let path = traces.map(|d| d.join(self.trace_name(&jobs[k])));
            self.run_job(&jobs[k], path.as_deref())
        };
        crate::longrun::pool(&todo, threads, &never, &run, &mut |k, r| {
            slots[k] = Some(r);
            Ok(())
        })?;
        Ok(slots.into_iter().flatten().collect())
    }
}

/// The jobs of a plan as the long-run engine runs them: job `i` of the plan, writing its
/// trace file ([`Plan::trace_name`]) into `traces` when given.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlanJobs<'a> {
    /// The plan.
    pub plan: &'a Plan,
    /// The folder the trace files go in; None: no traces.
    pub traces: Option<&'a Path>,
}

impl crate::longrun::Jobs for PlanJobs<'_> {
    fn len(&self) -> usize {
        self.plan.job_count()
    }
    fn key(&self, i: usize) -> crate::longrun::JobKey {
        self.plan.key(i)
    }
    fn run(&self, i: usize) -> Result<RunRecord> {
        let job = self.plan.job(i);
        let path: Option<PathBuf> = self.traces.map(|d| d.join(self.plan.trace_name(&job)));
        self.plan.run_job(&job, path.as_deref())
    }
}

/// A plug-in's failure during a run (in its fault slot) reported and the run flagged.
fn plugin_fault(
    fault: Option<crate::plugin::FaultSlot>,
    label: &str,
    seed: u64,
    metrics: &mut crate::metrics::RunMetrics,
) {
    if let Some(f) = fault.and_then(|slot| slot.lock().ok().and_then(|mut f| f.take())) {
        crate::plugin::record_failure(&f, label, seed);
        metrics.diverged = true;
        metrics.diverged_reason = Some(crate::metrics::DivergedReason::Plugin);
    }
}

/// A resolved scenario (from a manifest) as a source to build a plan from.
fn source_of(sc: &Scenario) -> Result<ScenarioSource> {
    let bad = |e: String| Error::Usage(format!("manifest.json: {e}"));
    match toml::Value::try_from(sc).map_err(|e| bad(e.to_string()))? {
        toml::Value::Table(table) => Ok(ScenarioSource { table, ..ScenarioSource::default() }),
        _ => Err(bad("scenario is not a table".into())),
    }
}

/// Names the grid cell of an error in a sweep.
fn in_cell(e: Error, grid: &Grid, i: usize) -> Error {
    if grid.axes.is_empty() {
        return e;
    }
    match e {
        Error::Scenario { key, message } => {
            Error::Scenario { key, message: format!("{message} (in grid cell {})", grid.label(i)) }
        }
        e => e,
    }
}

/// The MuJoCo model of a scenario's cell, checked for the conventions of
/// [`crate::plant::conventions`] that the estimators' and the controller's model assumes: its
/// timestep, s, and its parameters before the overrides; None for the analytic engine. `seen`
/// keeps the models already loaded by this plan.
///
/// # Errors
/// A model file that fails to load, or breaks a convention (named).
fn model_params(
    sc: &Scenario,
    seen: &mut Vec<(PlantConfig, f64, ModelParams, JointRanges)>,
    warnings: &mut Vec<String>,
) -> Result<Option<(f64, ModelParams)>> {
    if sc.plant.engine != Engine::Mujoco {
        return Ok(None);
    }
    let same = |p: &PlantConfig| {
        p.model == sc.plant.model && p.actuators == sc.plant.actuators && p.joints == sc.plant.joints
    };
    if let Some((_, dt, m, ranges)) = seen.iter().find(|(p, ..)| same(p)) {
        reference_warnings(sc, ranges, warnings);
        torque_warnings(sc, ranges, warnings);
        return Ok(Some((*dt, *m)));
    }
    let choice = sc.plant.joint_choice();
    let model = MujocoPlant::load_model_for(sc.plant.model.as_deref(), sc.plant.actuators, &choice)?;
    // With the nominal model read from the file, it is in the file's frames already.
    let broken = if sc.nominal.from_model {
        Vec::new()
    } else {
        crate::plant::conventions(&model, sc.nominal.params().g)
    };
    if let Some(first) = broken.first() {
        let more = match broken.len() {
            1 => String::new(),
            n => format!(" (and {} more; `arekf-bench check` lists them)", n - 1),
        };
        return Err(Error::Model {
            source_name: sc
                .plant
                .model
                .as_deref()
                .map_or_else(|| "built-in".into(), |p| p.display().to_string()),
            message: format!(
                "breaks the convention {first}{more}; run, sweep and suite take only a model that passes check's conventions case, since the estimators and the controller use the two-link model in those frames (docs/conventions.md)"
            ),
        });
    }
    // The file's values in the analytic model's terms: read in Table I's frames when it keeps
    // them (as before arms in other frames existed), else from its extracted arm.
    let conventional = crate::plant::conventions(&model, sc.nominal.params().g).is_empty();
    let params = match crate::plant::ArmExtract::from_model(&model, &choice) {
        Ok(e) if !conventional => ModelParams::of_extract(&e, &model),
        _ => ModelParams::read(&model),
    };
    let found = (model.opt().timestep, params);
    let ranges = joint_ranges(&model, &choice);
    reference_warnings(sc, &ranges, warnings);
    torque_warnings(sc, &ranges, warnings);
    seen.push((sc.plant.clone(), found.0, found.1, ranges));
    Ok(Some(found))
}

/// The arm's joints by name with their ranges, rad, and the torque range the model's
/// actuators can apply at each, N·m (None: not limited).
type JointRanges = [(String, Option<[f64; 2]>, Option<[f64; 2]>); 2];

/// The ranges of the arm's joints in `model` and their actuators' torque limits (none when the
/// arm cannot be found: the plant itself then refuses the model). The torque limit is the
/// tightest of gear × ctrlrange (a gain-1 actuator without bias), gear × forcerange and the
/// joint's actuatorfrcrange, for the actuators on that joint.
fn joint_ranges(model: &mujoco_rs::prelude::MjModel, choice: &crate::plant::JointChoice) -> JointRanges {
    let none = || (String::new(), None, None);
    let Ok(arm) = crate::plant::ArmExtract::from_model(model, choice) else {
        return [none(), none()];
    };
    let scaled = |g: f64, r: [f64; 2]| [(g * r[0]).min(g * r[1]), (g * r[0]).max(g * r[1])];
    let tighter = |a: Option<[f64; 2]>, b: [f64; 2]| Some(a.map_or(b, |a| [a[0].max(b[0]), a[1].min(b[1])]));
    let range = |k: usize| {
        let j = arm.joints[k];
        let mut torque = model.jnt_actfrclimited()[j].then(|| model.jnt_actfrcrange()[j]);
        for &a in &arm.actuators[k] {
            let gear = model.actuator_gear()[a][0];
            #[allow(clippy::float_cmp)] // a gain of exactly 1 maps ctrl to force one to one
            let plain = model.actuator_gainprm()[a][0] == 1.0
                && model.actuator_biastype()[a] == mujoco_rs::mujoco_c::mjtBias::mjBIAS_NONE;
            if model.actuator_ctrllimited()[a] && plain {
                torque = tighter(torque, scaled(gear, model.actuator_ctrlrange()[a]));
            }
            if model.actuator_forcelimited()[a] {
                torque = tighter(torque, scaled(gear, model.actuator_forcerange()[a]));
            }
        }
        (arm.joint_names[k].clone(), model.jnt_limited()[j].then(|| model.jnt_range()[j]), torque)
    };
    [range(0), range(1)]
}

/// One warning per arm joint whose actuators, taken as modelled, clip the controller's torque:
/// `controller.torque_limit` unset, or beyond the torque range the model applies at that joint.
fn torque_warnings(sc: &Scenario, ranges: &JointRanges, warnings: &mut Vec<String>) {
    if sc.plant.actuators != crate::plant::ActuatorPolicy::AsModelled {
        return;
    }
    for (k, (name, _, torque)) in ranges.iter().enumerate() {
        let Some([lo, hi]) = *torque else { continue };
        let limit = sc.controller.torque_limit;
        if limit.is_some_and(|t| -t >= lo && t <= hi) {
            continue;
        }
        let asked = limit.map_or_else(
            || "controller.torque_limit is not set".to_string(),
            |t| format!("controller.torque_limit is {} N m", crate::format::number(t)),
        );
        let line = format!(
            "warning: the model's actuators apply at most [{}, {}] N m at joint {} (joint {name}) and {asked}: larger torques are clipped by the plant, which the controller does not know",
            crate::format::number(lo),
            crate::format::number(hi),
            k + 1
        );
        if !warnings.contains(&line) {
            warnings.push(line);
        }
    }
}

/// One warning per arm joint whose range the reference leaves (it would drive the arm into its
/// limit, which MuJoCo enforces and the analytic model does not know): the reference's extent is
/// ±amplitude for `sincos` and the set-point for `constant`.
fn reference_warnings(sc: &Scenario, ranges: &JointRanges, warnings: &mut Vec<String>) {
    use crate::control::ReferenceKind;
    let r = &sc.reference;
    for (k, (name, range, _)) in ranges.iter().enumerate() {
        let Some([lo, hi]) = *range else { continue };
        let (a, b) = match r.kind {
            ReferenceKind::Sincos => (-r.amplitude[k].abs(), r.amplitude[k].abs()),
            ReferenceKind::Constant => (r.setpoint[k], r.setpoint[k]),
        };
        if a < lo || b > hi {
            let line = format!(
                "warning: the reference for joint {} spans [{}, {}] rad, beyond the model's joint range [{}, {}] rad: the arm will meet its limit, which the analytic model does not know",
                k + 1,
                crate::format::number(a),
                crate::format::number(b),
                crate::format::number(lo),
                crate::format::number(hi)
            );
            let line = format!("{line} (joint {name})");
            if !warnings.contains(&line) {
                warnings.push(line);
            }
        }
    }
}
