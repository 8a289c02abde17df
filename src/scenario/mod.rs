//! Scenarios: the TOML schema, the built-in presets, `--set KEY=VALUE` overrides, `--grid`
//! expansion and validation (every key, its unit and allowed range: `docs/scenarios.md`).
//! Every default is the paper's setup, so `scenarios/paper.toml` only restates what an empty
//! file means.
//!
//! One file per concern: `schema.rs` (: the sections' types and defaults),
//! `presets.rs` (the built-in scenario texts, the battery's included), `load.rs` (base chains,
//! `--set`, provenance of overrides, resolution), `grid.rs` (`--grid`), `validate.rs` (bounds and
//! the checks of a resolved scenario); this file holds the `[estimator]` section and its mapping
//! to the estimators' configuration.

mod arms;
mod grid;
mod load;
mod presets;
mod schema;
mod validate;

pub use crate::control::{ControllerConfig, Feedback, ReferenceConfig, ReferenceKind, Switching};
pub use crate::format::number;
pub use crate::sensor::{DisturbanceConfig, DisturbanceKind, SensorConfig};
pub use arms::{ARMS_TABLE_HEADER, arms_table};
pub use grid::{Grid, GridAxis, MAX_CELLS};
pub use load::{
    DroppedOverride, Origin, PlantChange, RELATIVE_PLANT_KEYS, ScenarioSource, parse_value, plant_changes,
};
pub use presets::{PRESETS, SUITE_PRESETS, builtin, builtin_names};
pub use schema::{
    Engine, JointsConfig, LOG_COLUMNS, MAX_VARIANCE, MetricsConfig, NoiseConfig, NominalConfig, NumberOrList,
    PLANT_OVERRIDE_KEYS, PerJointN, PlantConfig, ReplayColumn, ReplayConfig, Scenario, Timing, Variance,
};
pub use validate::{
    MAX_ANGLE, MAX_DAMPING, MAX_FREQUENCY, MAX_GAIN, MAX_INERTIA, MAX_LENGTH, MAX_MASS, MAX_STEPS,
    MAX_SUBSTEPS, MAX_TORQUE,
};

use crate::error::one_line;
use crate::estimator::{Discretization, EstimatorConfig, ProcessModel, Registry, Tuning};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// `[estimator]`: the settings shared by all estimators, and each estimator's own table.
///
/// `[estimator.<name>]` is estimator `<name>`'s tuning, read and checked by its own
/// [`Tuning`] type (the [`Registry`] row says which); [`ScenarioSource::resolve`] fills in
/// every tuned estimator's table with its defaults, so a resolved scenario (and the manifest)
/// records every resolved tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstimatorSection {
    /// Discretization of the process model: `euler` (default), `rk4` or `semi-implicit`.
    pub discretization: Discretization,
    /// Initial estimate error: x̂_0 = x(0) + x0_error.
    pub x0_error: [f64; 4],
    /// Initial covariance P_0.
    pub p0: Variance,
    /// Plug-in tuning: `[estimator.plugin.<name>]` is passed verbatim (as JSON) to the
    /// plug-in called `<name>` in every run's init message.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub plugin: std::collections::BTreeMap<String, toml::Table>,
    /// Each registered estimator's `[estimator.<name>]` table, by name (resolved: checked and
    /// completed with the defaults; an estimator without tuning has none).
    #[serde(flatten)]
    pub tuning: std::collections::BTreeMap<String, toml::Table>,
    /// Which of the keys that name a payload mass the scenario itself sets (the others follow
    /// the nominal model's mass: [`EstimatorSection::complete_payload_keys`]).
    #[serde(skip)]
    pub(crate) mass_keys: MassKeysGiven,
}

/// The mass keys of `dmekf` and `imm` a scenario sets itself, by [`ScenarioSource::resolve`]
/// from its layers (files, presets, `--set`, `--grid`). Bookkeeping of where a value came
/// from, not part of what the scenario is: equal whatever it holds (a manifest's scenario,
/// read back, sets every key, with the values these completed).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MassKeysGiven {
    dmekf_m2_0: bool,
    dmekf_m2_min: bool,
    dmekf_m2_max: bool,
    imm_m2: bool,
}

impl PartialEq for MassKeysGiven {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl MassKeysGiven {
    /// The keys `estimator` (a scenario's layered `[estimator]` table) sets.
    pub(crate) fn of(estimator: Option<&toml::Table>) -> Self {
        let has = |name: &str, key: &str| {
            estimator
                .and_then(|e| e.get(name))
                .and_then(toml::Value::as_table)
                .is_some_and(|t| t.contains_key(key))
        };
        Self {
            dmekf_m2_0: has("dmekf", "m2_0"),
            dmekf_m2_min: has("dmekf", "m2_min"),
            dmekf_m2_max: has("dmekf", "m2_max"),
            imm_m2: has("imm", "m2"),
        }
    }
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            discretization: Discretization::default(),
            x0_error: [0.0; 4],
            p0: Variance::Scalar(1e-2),
            plugin: std::collections::BTreeMap::new(),
            tuning: std::collections::BTreeMap::new(),
            mass_keys: MassKeysGiven::default(),
        }
    }
}

impl EstimatorSection {
    /// Estimator `name`'s tuning as its type `T` (the defaults when the section has no table
    /// for it).
    ///
    /// # Errors
    /// [`Error::Scenario`] when the table does not read as `T`.
    pub fn tuning_of<T: Tuning>(&self, name: &str) -> Result<T> {
        let table = self.tuning.get(name).cloned().unwrap_or_default();
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            Error::scenario(format!("estimator.{name}.{}", e.path()), one_line(&e.inner().to_string()))
        })
    }

    /// Completes the keys that name a payload mass — `dmekf.m2_0`, `m2_min`, `m2_max` and
    /// `imm.m2` — that the scenario does not set, from the nominal model's mass `m` (kg) of the
    /// body the payload sits on (link 2 of the two-link arm, an arm's end-effector body):
    /// [`DmekfConfig::for_nominal_mass`](crate::estimator::DmekfConfig::for_nominal_mass),
    /// [`ImmConfig::for_nominal_mass`](crate::estimator::ImmConfig::for_nominal_mass). A key
    /// the scenario sets is kept. Tables this section has no entry for (an estimator the
    /// registry does not hold) are left alone.
    ///
    /// # Errors
    /// [`Error::Scenario`] when the completed tuning is out of range (a given `m2_max` below
    /// the nominal mass, say), naming the key.
    pub(crate) fn complete_payload_keys(&mut self, m: f64) -> Result<()> {
        use crate::estimator::{DmekfConfig, ImmConfig, resolved_table};
        let given = self.mass_keys;
        if self.tuning.contains_key("dmekf") {
            let mut c: DmekfConfig = self.tuning_of("dmekf")?;
            let d = DmekfConfig::for_nominal_mass(m);
            for (set, value, default) in [
                (given.dmekf_m2_0, &mut c.m2_0, d.m2_0),
                (given.dmekf_m2_min, &mut c.m2_min, d.m2_min),
                (given.dmekf_m2_max, &mut c.m2_max, d.m2_max),
            ] {
                if !set {
                    *value = default;
                }
            }
            if !given.dmekf_m2_0 && c.m2_min < c.m2_max {
                // m2_0 follows the nominal mass: a given clamp that excludes it is the error.
                let (key, bound) = if c.m2_min > m { ("m2_min", c.m2_min) } else { ("m2_max", c.m2_max) };
                if !(c.m2_min <= m && m <= c.m2_max) {
                    return Err(Error::scenario(
                        format!("estimator.dmekf.{key}"),
                        format!(
                            "{} kg leaves out the nominal mass {} kg of the payload body, where m̂2 starts when estimator.dmekf.m2_0 is not set",
                            number(bound),
                            number(m)
                        ),
                    ));
                }
            }
            c.validate()?;
            self.tuning.insert("dmekf".into(), resolved_table("dmekf", &c)?);
        }
        if self.tuning.contains_key("imm") && !given.imm_m2 {
            let mut c: ImmConfig = self.tuning_of("imm")?;
            c.m2 = ImmConfig::for_nominal_mass(m).m2;
            c.validate()?;
            self.tuning.insert("imm".into(), resolved_table("imm", &c)?);
        }
        Ok(())
    }

    /// The tunings of the filters for an arm with n joints (`ukf`, the adaptive and robust
    /// rules) from this section, for a run that reads in mode `measure`.
    ///
    /// # Errors
    /// What [`EstimatorSection::tuning_of`] returns for any of them.
    pub fn joint_tunings(
        &self,
        measure: crate::estimator::MeasureMode,
    ) -> Result<crate::plant::JointTunings> {
        Ok(crate::plant::JointTunings {
            measure,
            ukf: self.tuning_of("ukf")?,
            arekf: self.tuning_of("arekf")?,
            huber: self.tuning_of("huber")?,
            sagehusa: self.tuning_of("sagehusa")?,
            stf: self.tuning_of("stf")?,
            vbakf: self.tuning_of("vbakf")?,
            vbr: self.tuning_of("vbr")?,
            iae: self.tuning_of("iae")?,
        })
    }
}

/// `[estimator.X]` tables: each estimator's table is read, checked and completed by its own
/// tuning type (`registry`'s row); a table named after no estimator is an error naming it and
/// the known names.
///
/// # Errors
/// [`Error::Scenario`] for a table of an unknown estimator, or one its estimator refuses.
fn check_estimator_tables(table: &mut toml::Table, registry: &Registry) -> Result<()> {
    let est = table.entry("estimator").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(est) = est.as_table_mut() else { return Ok(()) };
    registry.resolve_tunings(est)
}

impl Scenario {
    /// The model file of this scenario when it may be an arm with n joints (it is one when its
    /// model is, which `joints::joint_model` loads it to see): a built-in arm or an existing
    /// MJCF file stepped by MuJoCo, with no `plant.joints` (which chooses two joints of a file
    /// for the two-link arm). `None`: certainly the two-link arm.
    pub(crate) fn arm_model_candidate(&self) -> Option<&std::path::Path> {
        let path = self.plant.model.as_deref()?;
        if self.plant.engine != Engine::Mujoco || self.plant.joints.is_some() {
            return None;
        }
        let is_builtin = crate::plant::builtin_arm(path.as_os_str()).is_some();
        if !is_builtin && (crate::plant::builtin_model(path.as_os_str()).is_some() || !path.is_file()) {
            return None; // a built-in two-link model; the two-link loader names a missing file
        }
        Some(path)
    }

    /// The settings every estimator shares: nominal model, Ts, the assumed Q and R, the
    /// measurement mode (each estimator's tuning is in [`EstimatorSection::tuning`]).
    pub fn estimator_config(&self) -> EstimatorConfig {
        EstimatorConfig {
            process: ProcessModel {
                params: self.nominal.params(),
                ts: self.ts,
                discretization: self.estimator.discretization,
            },
            q: self.noise.process_filter.diag(),
            r: self.noise.measurement_filter.diag(),
            mode: self.sensor.measure,
        }
    }
}
