//! The estimator registry: the built-ins, the estimators a user's binary registers
//! ([`crate::main_with`]), and plug-ins (`exec:COMMAND`) — one factory every command
//! (`run`, `sweep`, `bench`, `plugin`, and any that plans runs) builds its estimators from.

use crate::estimator::{self, Estimator, EstimatorConfig};
use crate::plugin::{self, FaultSlot, PluginEstimator, PluginSpec, Timeouts};
use crate::scenario::Scenario;
use crate::{Error, Result};
use std::sync::{Arc, Mutex, OnceLock};

/// Makes a user's estimator from the run's configuration (nominal model, Ts, Q, R, sensor,
/// tuning). The loop calls [`Estimator::reset`] before every run.
pub type Factory = Arc<dyn Fn(&EstimatorConfig) -> Box<dyn Estimator> + Send + Sync>;

/// Estimators added by a user's binary, by name.
#[derive(Clone, Default)]
pub struct Registry {
    entries: Vec<(String, Factory)>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.entries.iter().map(|e| &e.0)).finish()
    }
}

impl Registry {
    /// No estimators beyond the built-ins.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds estimator `name`, made by `factory`.
    ///
    /// # Errors
    /// [`Error::Usage`] when `name` is not a plain name (a lowercase letter, then lowercase
    /// letters, digits, `-` or `_`), is a built-in's, or is registered already.
    pub fn register(
        &mut self,
        name: &str,
        factory: impl Fn(&EstimatorConfig) -> Box<dyn Estimator> + Send + Sync + 'static,
    ) -> Result<&mut Self> {
        if !plugin::is_plain_name(name) {
            return Err(Error::Usage(format!(
                "estimator name `{name}` is not a plain name (a lowercase letter, then lowercase letters, digits, - or _)"
            )));
        }
        if estimator::ESTIMATOR_NAMES.contains(&name) || self.entries.iter().any(|e| e.0 == name) {
            return Err(Error::Usage(format!("estimator `{name}` is already registered")));
        }
        self.entries.push((name.to_string(), Arc::new(factory)));
        Ok(self)
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|e| e.0.as_str())
    }
}

static REGISTRY: OnceLock<Registry> = OnceLock::new();

/// Makes `registry` the process's (once; later calls are ignored and return false).
pub fn install(registry: Registry) -> bool {
    REGISTRY.set(registry).is_ok()
}

fn user() -> Option<&'static Registry> {
    REGISTRY.get()
}

/// Whether `name` is a built-in or a registered estimator.
pub fn knows(name: &str) -> bool {
    estimator::ESTIMATOR_NAMES.contains(&name) || user().is_some_and(|r| r.names().any(|n| n == name))
}

/// Every known name: the built-ins, then the registered ones.
pub fn names() -> Vec<String> {
    let mut v: Vec<String> = estimator::ESTIMATOR_NAMES.iter().map(|s| s.to_string()).collect();
    if let Some(r) = user() {
        v.extend(r.names().map(str::to_string));
    }
    v
}

/// Builds the built-in or registered estimator `name` from `cfg`.
pub fn build_named(name: &str, cfg: &EstimatorConfig) -> Option<Box<dyn Estimator>> {
    estimator::build(name, cfg).or_else(|| user()?.entries.iter().find(|e| e.0 == name).map(|e| (e.1)(cfg)))
}

/// What an `--estimator` argument names, resolved before any run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EstimatorSpec {
    /// A built-in or registered estimator.
    Named(String),
    /// A plug-in child.
    Plugin(Arc<PluginSpec>),
}

impl EstimatorSpec {
    /// The argument as given on the command line (`exec:…` for a plug-in).
    pub fn argument(&self) -> String {
        match self {
            Self::Named(n) => n.clone(),
            Self::Plugin(p) => format!("{}{}", plugin::EXEC_PREFIX, p.command),
        }
    }
}

/// Resolves `--estimator` arguments: names must be known; each `exec:` command is started
/// once to learn its name, which must be plain, differ from every other estimator's, and not
/// be a built-in's. Returns (name shown in outputs, spec) per argument.
///
/// # Errors
/// [`Error::Usage`] naming the problem.
pub fn resolve(args: &[String], timeouts: Timeouts) -> Result<Vec<(String, EstimatorSpec)>> {
    let mut out: Vec<(String, EstimatorSpec)> = Vec::with_capacity(args.len());
    for a in args {
        let (name, spec) = match PluginSpec::parse(a, timeouts) {
            Some(spec) => {
                let spec = Arc::new(spec?);
                let name = plugin::probe_name(&spec)?;
                if knows(&name) {
                    return Err(Error::Usage(format!(
                        "plug-in exec:{} calls itself `{name}`, which is a built-in estimator's name: plug-ins need a name of their own",
                        spec.command
                    )));
                }
                (name, EstimatorSpec::Plugin(spec))
            }
            None if knows(a) => (a.clone(), EstimatorSpec::Named(a.clone())),
            None => {
                return Err(Error::Usage(format!(
                    "unknown estimator `{a}`: expected one of {}, or exec:COMMAND for a plug-in",
                    names().join(", ")
                )));
            }
        };
        if out.iter().any(|(n, _)| *n == name) {
            return Err(Error::Usage(format!(
                "estimator `{name}` is given twice (plug-in names must differ)"
            )));
        }
        out.push((name, spec));
    }
    Ok(out)
}

/// Pairs `--estimator` arguments with names known already (a manifest's), without starting
/// any child.
///
/// # Errors
/// [`Error::Usage`] when the lists differ in length or an argument is not valid.
pub fn resolve_named(
    args: &[String],
    names: Vec<String>,
    timeouts: Timeouts,
) -> Result<(Vec<String>, Vec<EstimatorSpec>)> {
    if args.len() != names.len() {
        return Err(Error::Usage("manifest.json: estimators and estimator_specs differ in length".into()));
    }
    let mut specs = Vec::with_capacity(args.len());
    for (a, n) in args.iter().zip(&names) {
        specs.push(match PluginSpec::parse(a, timeouts) {
            Some(spec) => EstimatorSpec::Plugin(Arc::new(spec?)),
            None if knows(a) && a == n => EstimatorSpec::Named(a.clone()),
            None => return Err(Error::Usage(format!("manifest.json: unknown estimator `{a}`"))),
        });
    }
    Ok((names, specs))
}

/// Where one run's estimator is used: for a plug-in's init message.
#[derive(Debug, Clone, Copy)]
pub struct RunContext<'a> {
    /// Scenario name (summary's `scenario` column).
    pub scenario_name: &'a str,
    /// Cell label.
    pub cell: &'a str,
    /// The cell's scenario.
    pub scenario: &'a Scenario,
    /// Seed.
    pub seed: u64,
    /// Control periods.
    pub steps: usize,
}

/// Builds the estimator of one run; for a plug-in also the slot where a protocol fault lands.
///
/// # Errors
/// [`Error::Usage`] for an unknown name (resolved earlier, so only on misuse).
pub fn build(
    name: &str,
    spec: &EstimatorSpec,
    ctx: &RunContext<'_>,
) -> Result<(Box<dyn Estimator>, Option<FaultSlot>)> {
    match spec {
        EstimatorSpec::Named(n) => {
            let est = build_named(n, &ctx.scenario.estimator_config())
                .ok_or_else(|| Error::Usage(format!("unknown estimator `{n}`")))?;
            Ok((est, None))
        }
        EstimatorSpec::Plugin(p) => {
            let slot: FaultSlot = Arc::new(Mutex::new(None));
            let init =
                plugin::init_message(ctx.scenario_name, ctx.cell, ctx.scenario, ctx.seed, ctx.steps, name);
            Ok((Box::new(PluginEstimator::new(p.clone(), name, init, slot.clone())), Some(slot)))
        }
    }
}
