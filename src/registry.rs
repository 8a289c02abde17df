//! Estimators by name for the commands: the [`Registry`] (the built-ins and the estimators a
//! user's binary registers, handed to [`crate::main_with`] and passed down to every
//! command) and plug-ins (`exec:COMMAND`) — what every command (`run`, `sweep`, `suite`,
//! `bench`, `plugin`) builds its estimators from.

pub(crate) use crate::estimator::{Entry, Registry};

use crate::estimator::Estimator;
use crate::plugin::{self, FaultSlot, PluginEstimator, PluginSpec, Timeouts};
use crate::scenario::Scenario;
use crate::{Error, Result};
use std::sync::{Arc, Mutex};

/// What an `--estimator` argument names, resolved before any run.
#[derive(Debug, Clone)]
pub enum EstimatorSpec {
    /// A built-in or registered estimator: its registry row.
    Named(Entry),
    /// A plug-in child.
    Plugin(Arc<PluginSpec>),
}

impl EstimatorSpec {
    /// The argument as given on the command line (`exec:…` for a plug-in).
    pub fn argument(&self) -> String {
        match self {
            Self::Named(e) => e.name().to_string(),
            Self::Plugin(p) => format!("{}{}", plugin::EXEC_PREFIX, p.command),
        }
    }
}

impl PartialEq for EstimatorSpec {
    /// The same argument (a registry row is its name).
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Named(a), Self::Named(b)) => a.name() == b.name(),
            (Self::Plugin(a), Self::Plugin(b)) => a == b,
            _ => false,
        }
    }
}

/// Resolves `--estimator` arguments against `registry`: names must be known; each `exec:`
/// command is started once to learn its name, which must be plain, differ from every other
/// estimator's, and not be a registered one's. Returns (name shown in outputs, spec) per
/// argument.
///
/// # Errors
/// [`Error::Usage`] naming the problem.
pub(crate) fn resolve(
    registry: &Registry,
    args: &[String],
    timeouts: Timeouts,
) -> Result<Vec<(String, EstimatorSpec)>> {
    let mut out: Vec<(String, EstimatorSpec)> = Vec::with_capacity(args.len());
    for a in args {
        let (name, spec) = match PluginSpec::parse(a, timeouts) {
            Some(spec) => {
                let spec = Arc::new(spec?);
                let name = plugin::probe_name(&spec)?;
                if registry.knows(&name) {
                    return Err(Error::Usage(format!(
                        "plug-in exec:{} calls itself `{name}`, which is a built-in estimator's name: plug-ins need a name of their own",
                        spec.command
                    )));
                }
                (name, EstimatorSpec::Plugin(spec))
            }
            None => match registry.get(a) {
                Some(e) => (a.clone(), EstimatorSpec::Named(e.clone())),
                None => {
                    return Err(Error::Usage(format!(
                        "unknown estimator `{a}`: expected one of {}, or exec:COMMAND for a plug-in",
                        registry.names().collect::<Vec<_>>().join(", ")
                    )));
                }
            },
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
pub(crate) fn resolve_named(
    registry: &Registry,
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
            None => match registry.get(a) {
                Some(e) if a == n => EstimatorSpec::Named(e.clone()),
                _ => return Err(Error::Usage(format!("manifest.json: unknown estimator `{a}`"))),
            },
        });
    }
    Ok((names, specs))
}

/// Where one run's estimator is used: for a plug-in's init message.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunContext<'a> {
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
/// [`Error::Scenario`] for a tuning table the estimator refuses (resolved earlier, so only on
/// misuse).
pub(crate) fn build(
    name: &str,
    spec: &EstimatorSpec,
    ctx: &RunContext<'_>,
) -> Result<(Box<dyn Estimator>, Option<FaultSlot>)> {
    match spec {
        EstimatorSpec::Named(e) => {
            let est =
                e.build(&ctx.scenario.estimator_config(), ctx.scenario.estimator.tuning.get(e.name()))?;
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

/// Checks at plan time that `name` (resolved as `spec`) runs on an arm with `n` joints: the
/// built-in [`crate::plant::JOINT_ESTIMATORS`], with the reason of
/// [`crate::plant::JOINT_REFUSALS`] for the other built-ins; every plug-in (protocol version 2
/// describes the arm to it).
///
/// # Errors
/// [`Error::Usage`] with the reason for an estimator that does not.
pub(crate) fn joint_estimator_available(name: &str, spec: &EstimatorSpec, n: usize) -> Result<()> {
    use crate::plant::{JOINT_ESTIMATORS, JOINT_REFUSALS};
    let available = JOINT_ESTIMATORS.join(", ");
    match spec {
        EstimatorSpec::Named(e) if JOINT_ESTIMATORS.contains(&e.name()) => Ok(()),
        EstimatorSpec::Named(e) => {
            let why =
                JOINT_REFUSALS.iter().find(|(k, _)| *k == e.name()).map_or(
                    "a registered estimator is built for the two-link arm's four states",
                    |(_, why)| *why,
                );
            Err(Error::Usage(format!(
                "--estimator {name}: not available for an arm with {n} joints: {why} (available: {available}, or a plug-in)"
            )))
        }
        EstimatorSpec::Plugin(_) => Ok(()),
    }
}

/// Builds estimator `name` (checked at plan time, resolved as `spec`) for the arm of `setup`
/// in the run `ctx`: a built-in on MuJoCo's nominal model stepped once per period
/// ([`crate::plant::MujocoProcess::for_arm`]), with the setup's Q and R and the scenario's
/// `[estimator.ukf]` tuning; a plug-in told the arm (its joints and the nominal model's MJCF
/// text), with the slot where a protocol fault lands.
///
/// # Errors
/// A nominal model MuJoCo cannot step as the filters need, a file that can no longer be read,
/// or a bad tuning, named.
pub(crate) fn joint_run_estimator(
    name: &str,
    spec: &EstimatorSpec,
    ctx: &RunContext<'_>,
    setup: &crate::joints::JointSetup,
) -> Result<(Box<dyn Estimator>, Option<FaultSlot>)> {
    let sc = ctx.scenario;
    if let EstimatorSpec::Plugin(p) = spec {
        let mjcf = setup.nominal_mjcf()?;
        let integrator = match setup.nominal_integrator {
            crate::plant::Integrator::Implicitfast => "implicitfast",
            _ => "euler",
        };
        let source = setup.nominal_file.display().to_string();
        let model = plugin::NominalMjcf {
            mjcf: &mjcf,
            source: &source,
            integrator,
            end_effector: &setup.nominal_arm.end_effector_name,
            payload: setup.nominal_payload,
        };
        let init = plugin::joint_init_message(
            ctx.scenario_name,
            ctx.cell,
            sc,
            ctx.seed,
            ctx.steps,
            name,
            setup.joints(),
            &setup.q_filter,
            &setup.r_filter,
            &model,
        );
        let arm = plugin::PluginArm { names: setup.arm.names.clone() };
        let slot: FaultSlot = Arc::new(Mutex::new(None));
        let est = PluginEstimator::for_arm(p.clone(), name, init, arm, slot.clone());
        return Ok((Box::new(est), Some(slot)));
    }
    Ok((joint_estimator(name, sc, setup)?, None))
}

/// Builds the built-in estimator `name` (checked at plan time) for the arm of `setup`
/// in scenario `sc`: on MuJoCo's nominal model stepped once per period
/// ([`crate::plant::MujocoProcess::for_arm`]), with the setup's Q and R, the scenario's
/// measurement mode and its `[estimator.<name>]` tunings (`dekf`, `dmekf`, `imm`: through
/// [`crate::plant::joint_augmented_estimator`]).
///
/// # Errors
/// A nominal model MuJoCo cannot step as the filters need, or a bad tuning, named.
pub fn joint_estimator(
    name: &str,
    sc: &Scenario,
    setup: &crate::joints::JointSetup,
) -> Result<Box<dyn Estimator>> {
    let nominal =
        || crate::plant::MujocoProcess::for_arm(setup.nominal_model()?, sc.ts, setup.nominal_integrator);
    if crate::plant::JOINT_AUGMENTED.contains(&name) {
        let mut tuning = crate::plant::JointAugmentedTuning::default();
        // The mass keys not given follow the end-effector body's nominal mass (the plan has
        // done it already for the manifest; doing it again gives the same values).
        let mut section = sc.estimator.clone();
        if name != "dekf" {
            section.complete_payload_keys(setup.nominal_end_effector_mass())?;
        }
        match name {
            "dekf" => tuning.dekf = section.tuning_of("dekf")?,
            "dmekf" => tuning.dmekf = section.tuning_of("dmekf")?,
            _ => tuning.imm = section.tuning_of("imm")?,
        }
        let (n, q, r) = (setup.joints(), &setup.q_filter, &setup.r_filter);
        return Ok(crate::plant::joint_augmented_estimator(name, n, sc.ts, nominal, q, r, &tuning)?);
    }
    let tuning = sc.estimator.joint_tunings(sc.sensor.measure)?;
    let est = crate::plant::joint_estimator(
        name,
        setup.joints(),
        sc.ts,
        nominal,
        &setup.q_filter,
        &setup.r_filter,
        &tuning,
    )?;
    Ok(est)
}
