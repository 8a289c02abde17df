//! Plans and executes runs: grid cells × seeds × estimators, in parallel on a rayon pool,
//! results in a fixed order whatever the thread count.

use crate::aggregate::RunRecord;
use crate::episode::{NoRecord, run_episode};
use crate::estimator::{self, Estimator};
use crate::output::TraceWriter;
use crate::plant::ModelParams;
use crate::plant::{AnalyticPlant, MujocoPlant, Plant};
use crate::plugin::Timeouts;
use crate::registry::{self, EstimatorSpec, Registry, RunContext};
use crate::scenario::{
    Engine, Grid, Origin, PlantChange, PlantConfig, Scenario, ScenarioSource, Timing, parse_value,
    plant_changes,
};
use crate::{Error, Result};
use rayon::prelude::*;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Plant timestep of the analytic engine when the scenario gives none, s.
pub const DEFAULT_TIMESTEP: f64 = 0.001;

/// One grid cell: its label and resolved, validated scenario.
#[derive(Debug, Clone)]
pub struct Cell {
    /// `key=value;…` (empty for a plain run).
    pub label: String,
    /// The scenario of this cell.
    pub scenario: Scenario,
    /// Its steps and substeps.
    pub timing: Timing,
    /// The parameters of its MuJoCo model file as loaded, before the overrides (None for the
    /// analytic engine and for a plan rebuilt from a manifest).
    pub model: Option<ModelParams>,
}

/// Everything a run or sweep will do, checked before anything runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Scenario name (summary's `scenario` column).
    pub scenario_name: String,
    /// The base scenario (after `--set`, before the grid).
    pub base: Scenario,
    /// The grid.
    pub grid: Grid,
    /// Cells, in grid order.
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

impl Plan {
    /// Resolves `source` with `sets` and every grid cell, validates everything (scenario
    /// values, timing, model file and its conventions, estimator names), so that bad input
    /// fails before any work. Prints one warning line per `[plant]` override the override rule
    /// drops and per unused `[estimator.plugin.NAME]` table.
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
        Self::build(registry, source, sets, grid, estimators, seeds, None, Timeouts::default(), None)
    }

    /// [`Plan::new`] with the plug-ins' time limits. Every `exec:` estimator is started once
    /// here to learn its name.
    ///
    /// # Errors
    /// The first problem found, naming it.
    pub fn new_with(
        registry: &Registry,
        source: &ScenarioSource,
        sets: &[String],
        grid: Grid,
        estimators: Vec<String>,
        seeds: Vec<u64>,
        timeouts: Timeouts,
    ) -> Result<Self> {
        Self::build(registry, source, sets, grid, estimators, seeds, None, timeouts, None)
    }

    /// [`Plan::new`], with the cells' timing given (from a manifest: no model file needed),
    /// and the plug-ins' names when known (from a manifest: no child is started).
    #[allow(clippy::too_many_arguments)]
    fn build(
        registry: &Registry,
        source: &ScenarioSource,
        sets: &[String],
        grid: Grid,
        estimators: Vec<String>,
        seeds: Vec<u64>,
        timings: Option<&[Timing]>,
        timeouts: Timeouts,
        names: Option<Vec<String>>,
    ) -> Result<Self> {
        let mut src = source.clone();
        for s in sets {
            src.set(s)?;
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
        let base = src.resolve(registry)?;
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
        let n_cells = grid.len();
        let n_jobs = n_cells.checked_mul(seeds.len()).and_then(|n| n.checked_mul(estimators.len()));
        if n_jobs.is_none_or(|n| n > MAX_JOBS) {
            return Err(Error::Usage(format!(
                "{} × {} × {} is more than {MAX_JOBS} runs",
                crate::output::count(n_cells, "cell"),
                crate::output::count(seeds.len(), "seed"),
                crate::output::count(estimators.len(), "estimator")
            )));
        }
        if timings.is_some_and(|t| t.len() != n_cells) {
            return Err(Error::Usage("manifest.json: cell_timing does not match the grid".into()));
        }
        let mut cells = Vec::with_capacity(n_cells);
        let (mut warnings, mut plant_overrides, mut models) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n_cells {
            let mut cs = src.clone();
            for (k, v) in grid.cell(i) {
                cs.set_value_as(&k, parse_value(&v), Origin::Grid)?;
            }
            let scenario = cs.resolve(registry).map_err(|e| in_cell(e, &grid, i))?;
            let label = grid.label(i);
            let (timing, model) = match timings {
                Some(t) => (t[i], None),
                None => {
                    let model = model_params(&scenario, &mut models).map_err(|e| in_cell(e, &grid, i))?;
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
                    let file =
                        model.map_or_else(|| ModelParams::of_arm(&crate::arm::ArmParams::table_i()), |m| m.1);
                    let cell = (!grid.axes.is_empty()).then_some(label.as_str());
                    plant_overrides.extend(plant_changes(&scenario, &file, &cs.plant_sources(), cell));
                    (timing, model.map(|m| m.1))
                }
            };
            cells.push(Cell { label, scenario, timing, model });
        }
        let (estimators, specs) = match names {
            Some(names) => registry::resolve_named(registry, &estimators, names, timeouts)?,
            None => registry::resolve(registry, &estimators, timeouts)?.into_iter().unzip(),
        };
        if timings.is_none() {
            let plugins: Vec<&str> = estimators
                .iter()
                .zip(&specs)
                .filter(|(_, s)| matches!(s, EstimatorSpec::Plugin(_)))
                .map(|(n, _)| n.as_str())
                .collect();
            for k in base.estimator.plugin.keys().filter(|k| !plugins.contains(&k.as_str())) {
                warnings.push(format!(
                    "warning: [estimator.plugin.{k}] is not used: no plug-in of this run is called `{k}` ({})",
                    if plugins.is_empty() { "it has none".to_string() } else { format!("its plug-ins: {}", plugins.join(", ")) }
                ));
            }
            for w in &warnings {
                eprintln!("{w}");
            }
        }
        Ok(Self {
            scenario_name: base.name.clone(),
            base,
            grid,
            cells,
            estimators,
            specs,
            seeds,
            plant_overrides,
        })
    }

    /// Rebuilds a plan from a `manifest.json` (for `merge`).
    ///
    /// # Errors
    /// A manifest that does not describe a valid plan.
    pub fn from_manifest(registry: &Registry, m: &crate::output::Manifest) -> Result<Self> {
        let bad = |e: String| Error::Usage(format!("manifest.json: {e}"));
        let table = match toml::Value::try_from(&m.scenario).map_err(|e| bad(e.to_string()))? {
            toml::Value::Table(t) => t,
            _ => return Err(bad("scenario is not a table".into())),
        };
        let grid = Grid { axes: m.grid.clone() };
        // Plug-ins are recorded by command (`exec:…`) beside their names.
        let estimators = m.estimator_specs.clone().unwrap_or_else(|| m.estimators.clone());
        let timings: Vec<Timing> = m
            .cell_timing
            .iter()
            .map(|t| Timing { steps: t.steps, substeps: t.substeps, timestep: t.plant_timestep })
            .collect();
        let mut plan = Self::build(
            registry,
            &ScenarioSource { table, ..ScenarioSource::default() },
            &[],
            grid,
            estimators,
            m.seeds.clone(),
            Some(&timings),
            Timeouts::default(),
            Some(m.estimators.clone()),
        )?;
        // Recorded when the sweep ran, from the model file the merge does not need.
        plan.plant_overrides = m.plant_overrides.clone();
        Ok(plan)
    }

    /// Number of jobs (cells × seeds × estimators; bounded by [`MAX_JOBS`] in [`Plan::new`]).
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
        let mut v = Vec::with_capacity(self.cells.len() * self.seeds.len() * self.estimators.len());
        for cell in 0..self.cells.len() {
            for seed in 0..self.seeds.len() {
                for estimator in 0..self.estimators.len() {
                    v.push(Job { cell, estimator, seed });
                }
            }
        }
        v
    }

    /// Cell labels in order.
    pub fn labels(&self) -> Vec<String> {
        self.cells.iter().map(|c| c.label.clone()).collect()
    }

    /// The trace file of a job: `traces/{cell{N}_}{estimator}_seed{seed}.csv`.
    pub fn trace_path(&self, dir: &Path, job: &Job) -> PathBuf {
        let prefix = if self.grid.axes.is_empty() { String::new() } else { format!("cell{}_", job.cell) };
        dir.join("traces")
            .join(format!("{prefix}{}_seed{}.csv", self.estimators[job.estimator], self.seeds[job.seed]))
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
            scenario_name: &self.scenario_name,
            cell: &cell.label,
            scenario: sc,
            seed,
            steps: cell.timing.steps,
        };
        let (mut est, fault) = registry::build(name, &self.specs[job.estimator], &ctx)?;
        let mut raw = match sc.controller.feedback {
            crate::control::Feedback::Raw => {
                Some(Box::new(estimator::Raw::new(cfg.process.ts)) as Box<dyn Estimator>)
            }
            _ => None,
        };
        let (metrics, wall_s) = with_plant(sc, &cell.timing, |plant| {
            let start = Instant::now();
            let raw = raw.as_mut().map(|r| r.as_mut() as &mut dyn Estimator);
            let metrics = match trace {
                Some(path) => {
                    let file_m2 = cell.model.map_or(crate::arm::ArmParams::table_i().m2, |m| m.m[1]);
                    let m2_true = sc.plant.m2.unwrap_or(file_m2);
                    let mut w = TraceWriter::create_for(
                        path,
                        sc.sensor.measure,
                        &est.extras(),
                        &sc.nominal.params(),
                        m2_true,
                    )?;
                    let m = run_episode(sc, &cell.timing, plant, est.as_mut(), raw, seed, &mut w);
                    w.finish()?;
                    m
                }
                None => run_episode(sc, &cell.timing, plant, est.as_mut(), raw, seed, &mut NoRecord),
            };
            Ok((metrics, start.elapsed().as_secs_f64()))
        })?;
        drop(est);
        let mut metrics = metrics;
        if let Some(f) = fault.and_then(|slot| slot.lock().ok().and_then(|mut f| f.take())) {
            crate::plugin::record_failure(&f, &cell.label, seed);
            metrics.diverged = true;
            metrics.diverged_reason = Some(crate::metrics::DivergedReason::Plugin);
        }
        Ok(RunRecord { cell: job.cell, estimator: name.clone(), seed, metrics, wall_s })
    }

    /// Runs `jobs` on a pool of `threads` threads; results in the order of `jobs`.
    ///
    /// # Errors
    /// The first job error (in job order).
    pub fn run_jobs(&self, jobs: &[Job], threads: usize, traces: Option<&Path>) -> Result<Vec<RunRecord>> {
        let never = AtomicBool::new(false);
        let records = self.run_jobs_until(jobs, threads, traces, &never, &|_| {})?;
        records.ok_or_else(|| Error::Usage("internal: runs stopped without a stop".into()))
    }

    /// [`Plan::run_jobs`] that takes no new job once `stop` is set (the jobs in flight
    /// finish) and calls `done(k)` after each finished job, `k` the number finished so far.
    /// `None` when stopped before every job finished.
    ///
    /// # Errors
    /// The first job error (in job order).
    pub fn run_jobs_until(
        &self,
        jobs: &[Job],
        threads: usize,
        traces: Option<&Path>,
        stop: &AtomicBool,
        done: &(dyn Fn(usize) + Sync),
    ) -> Result<Option<Vec<RunRecord>>> {
        let threads = if threads == 0 { 0 } else { threads.min(jobs.len().max(1)) };
        let pool = pool(threads)?;
        let finished = AtomicUsize::new(0);
        let records: Vec<Option<RunRecord>> = pool.install(|| {
            jobs.par_iter()
                .map(|j| {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(None);
                    }
                    let path = traces.map(|d| self.trace_path(d, j));
                    let r = self.run_job(j, path.as_deref())?;
                    done(finished.fetch_add(1, Ordering::Relaxed) + 1);
                    Ok(Some(r))
                })
                .collect::<Result<_>>()
        })?;
        Ok(records.into_iter().collect())
    }
}

/// Most runs (cells × seeds × estimators) one plan may have.
pub const MAX_JOBS: usize = 100_000_000;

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

impl crate::longrun::Jobs for Plan {
    fn len(&self) -> usize {
        self.job_count()
    }
    fn key(&self, i: usize) -> crate::longrun::JobKey {
        let j = self.job(i);
        crate::longrun::JobKey {
            scenario: self.scenario_name.clone(),
            cell: self.cells[j.cell].label.clone(),
            cell_index: j.cell,
            estimator: self.estimators[j.estimator].clone(),
            seed: self.seeds[j.seed],
        }
    }
    fn run(&self, i: usize) -> Result<RunRecord> {
        self.run_job(&self.job(i), None)
    }
}

/// Most worker threads `--jobs` may ask for.
pub const MAX_THREADS: usize = 1024;

/// A rayon pool of `threads` threads (0: all cores).
///
/// # Errors
/// When the pool cannot be built.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    if threads > MAX_THREADS {
        return Err(Error::Usage(format!("--jobs {threads} is more than {MAX_THREADS}")));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Usage(format!("cannot start {threads} worker threads: {e}")))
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
    seen: &mut Vec<(PlantConfig, f64, ModelParams)>,
) -> Result<Option<(f64, ModelParams)>> {
    if sc.plant.engine != Engine::Mujoco {
        return Ok(None);
    }
    let same = |p: &PlantConfig| p.model == sc.plant.model && p.actuators == sc.plant.actuators;
    if let Some((_, dt, m)) = seen.iter().find(|(p, ..)| same(p)) {
        return Ok(Some((*dt, *m)));
    }
    let model = MujocoPlant::load_model_with(sc.plant.model.as_deref(), sc.plant.actuators)?;
    let broken = crate::plant::conventions(&model, sc.nominal.params().g);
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
    let found = (model.opt().timestep, ModelParams::read(&model));
    seen.push((sc.plant.clone(), found.0, found.1));
    Ok(Some(found))
}

/// The plant timestep of a scenario: `plant.timestep`, else the model's (MuJoCo), else 1 ms.
///
/// # Errors
/// A model file that fails to load.
pub fn plant_timestep(sc: &Scenario) -> Result<f64> {
    if let Some(dt) = sc.plant.timestep {
        return Ok(dt);
    }
    match sc.plant.engine {
        Engine::Analytic => Ok(DEFAULT_TIMESTEP),
        Engine::Mujoco => {
            Ok(MujocoPlant::load_model_with(sc.plant.model.as_deref(), sc.plant.actuators)?.opt().timestep)
        }
    }
}

thread_local! {
    /// This worker's MuJoCo plant and the plant settings it was built for: one model and data
    /// per worker, reused (after `mj_resetData`) by every run of a cell with the same plant.
    static WORKER_PLANT: RefCell<Option<(PlantConfig, Timing, MujocoPlant)>> = const { RefCell::new(None) };
}

/// Runs `f` on the true plant of a scenario. A MuJoCo plant is the worker's own, rebuilt only
/// when the plant settings change and reset to MuJoCo's initial data before every run (which
/// leaves the run bit-identical to one on a freshly built plant); an analytic plant is cheap
/// and built anew.
///
/// # Errors
/// A model that fails to load, an override out of range, or an error of `f`.
pub fn with_plant<T>(sc: &Scenario, tm: &Timing, f: impl FnOnce(&mut dyn Plant) -> Result<T>) -> Result<T> {
    if sc.plant.engine != Engine::Mujoco {
        return f(make_plant(sc, tm)?.as_mut());
    }
    // One construction of a MuJoCo plant: `mujoco_plant`, shared with `make_plant`.
    WORKER_PLANT.with(|cache| {
        let mut cache = cache.borrow_mut();
        let hit = matches!(&*cache, Some((pc, t, _)) if pc == &sc.plant && t == tm);
        if !hit {
            *cache = None;
            *cache = Some((sc.plant.clone(), *tm, mujoco_plant(sc, tm)?));
        }
        let Some((_, _, plant)) = cache.as_mut() else {
            return Err(Error::Usage("internal: worker plant missing".into()));
        };
        plant.reset();
        f(plant)
    })
}

/// Builds the true plant of a scenario.
///
/// # Errors
/// A model that fails to load or an override out of range.
pub fn make_plant(sc: &Scenario, tm: &Timing) -> Result<Box<dyn Plant + Send>> {
    Ok(match sc.plant.engine {
        Engine::Mujoco => Box::new(mujoco_plant(sc, tm)?),
        Engine::Analytic => {
            let params = sc.plant.overrides().apply_to(&crate::arm::ArmParams::table_i());
            Box::new(AnalyticPlant::new(params, tm.timestep, tm.substeps))
        }
    })
}

/// The MuJoCo true plant of a scenario: its model with the overrides, timestep, integrator
/// and substeps.
fn mujoco_plant(sc: &Scenario, tm: &Timing) -> Result<MujocoPlant> {
    let model = MujocoPlant::load_model_with(sc.plant.model.as_deref(), sc.plant.actuators)?;
    MujocoPlant::new(model, &sc.plant.overrides(), Some(tm.timestep), sc.plant.integrator, tm.substeps)
}
