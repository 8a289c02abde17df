//! The plant factory: what a run's true plant is ([`PlantSpec`]), how it is built
//! ([`make_plant`]), and the per-worker MuJoCo plant that every run of a worker reuses
//! ([`with_plant`]).

use super::{ActuatorPolicy, AnalyticPlant, Integrator, JointChoice, MujocoPlant, Plant, PlantOverrides};
use crate::Result;
use crate::arm::ArmParams;
use std::cell::RefCell;
use std::path::PathBuf;

/// Plant timestep of the analytic engine when the scenario gives none, s.
pub const DEFAULT_TIMESTEP: f64 = 0.001;

/// Everything the true plant of a run is built from (the runner maps a scenario's `[plant]`
/// section and its timing to it).
#[derive(Debug, Clone, PartialEq)]
pub enum PlantSpec {
    /// The estimators' own model integrated with RK4 ([`AnalyticPlant`]).
    Analytic {
        /// The arm's parameters (Table I with the `[plant]` overrides).
        params: ArmParams,
        /// Plant timestep, s.
        timestep: f64,
        /// Plant steps per control period.
        substeps: usize,
    },
    /// MuJoCo ([`MujocoPlant`]).
    Mujoco {
        /// MJCF file, or None for the built-in model.
        model: Option<PathBuf>,
        /// How the model's actuators are used.
        actuators: ActuatorPolicy,
        /// The arm's joints (`plant.joints`).
        joints: JointChoice,
        /// The true-plant overrides applied to the model.
        overrides: PlantOverrides,
        /// Plant timestep, s.
        timestep: f64,
        /// MuJoCo's integrator, or None for the model's.
        integrator: Option<Integrator>,
        /// Plant steps per control period.
        substeps: usize,
    },
}

/// Builds the true plant of `spec`.
///
/// # Errors
/// A model that fails to load or an override out of range.
pub fn make_plant(spec: &PlantSpec) -> Result<Box<dyn Plant + Send>> {
    Ok(match spec {
        PlantSpec::Mujoco { .. } => Box::new(mujoco_plant(spec)?),
        PlantSpec::Analytic { params, timestep, substeps } => {
            Box::new(AnalyticPlant::new(*params, *timestep, *substeps))
        }
    })
}

/// The MuJoCo true plant of `spec` (a `Mujoco` spec): its model with the overrides, timestep,
/// integrator and substeps.
fn mujoco_plant(spec: &PlantSpec) -> Result<MujocoPlant> {
    let PlantSpec::Mujoco { model, actuators, joints, overrides, timestep, integrator, substeps } = spec
    else {
        return Err(crate::Error::Usage("internal: a MuJoCo plant of an analytic spec".into()));
    };
    let loaded = MujocoPlant::load_model_for(model.as_deref(), *actuators, joints)?;
    MujocoPlant::new_for(loaded, joints, overrides, Some(*timestep), *integrator, *substeps)
}

thread_local! {
    /// This worker's MuJoCo plant and the spec it was built for: one model and data per
    /// worker, reused (after `mj_resetData`) by every run with the same spec.
    static WORKER_PLANT: RefCell<Option<(PlantSpec, MujocoPlant)>> = const { RefCell::new(None) };
}

/// Runs `f` on the true plant of `spec`. A MuJoCo plant is the worker thread's own, rebuilt
/// only when the spec changes and reset to MuJoCo's initial data before every run (which
/// leaves the run bit-identical to one on a freshly built plant); an analytic plant is cheap
/// and built anew.
///
/// # Errors
/// A model that fails to load, an override out of range, or an error of `f`.
pub fn with_plant<T>(spec: &PlantSpec, f: impl FnOnce(&mut dyn Plant) -> Result<T>) -> Result<T> {
    if !matches!(spec, PlantSpec::Mujoco { .. }) {
        return f(make_plant(spec)?.as_mut());
    }
    // One construction of a MuJoCo plant: `mujoco_plant`, shared with `make_plant`.
    WORKER_PLANT.with(|cache| {
        let mut cache = cache.borrow_mut();
        let hit = matches!(&*cache, Some((s, _)) if s == spec);
        if !hit {
            *cache = None;
            *cache = Some((spec.clone(), mujoco_plant(spec)?));
        }
        let Some((_, plant)) = cache.as_mut() else {
            return Err(crate::Error::Usage("internal: worker plant missing".into()));
        };
        plant.reset();
        f(plant)
    })
}
