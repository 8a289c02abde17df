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

mod grid;
mod load;
mod presets;
mod schema;
mod validate;

pub use crate::format::number;
pub use grid::{Grid, GridAxis, MAX_CELLS};
pub use load::{DroppedOverride, Origin, PlantChange, ScenarioSource, parse_value, plant_changes};
pub use presets::{PRESETS, SUITE_PRESETS, builtin, builtin_names};
pub use schema::{
    Engine, MAX_VARIANCE, MetricsConfig, NoiseConfig, NominalConfig, NumberOrList, PLANT_OVERRIDE_KEYS,
    PlantConfig, Scenario, Timing, Variance,
};
pub use validate::{
    MAX_ANGLE, MAX_DAMPING, MAX_FREQUENCY, MAX_GAIN, MAX_INERTIA, MAX_LENGTH, MAX_MASS, MAX_STEPS,
    MAX_SUBSTEPS, MAX_TORQUE,
};

use crate::estimator::{
    ArekfConfig, DekfConfig, Discretization, DmekfConfig, EstimatorConfig, HuberConfig, IaeConfig, ImmConfig,
    ProcessModel, SageHusaConfig, StfConfig, UkfConfig, VbakfConfig, VbrConfig,
};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// `[estimator]`: settings shared by all estimators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Discretization of the process model: `euler` (default) or `rk4`.
    pub discretization: Discretization,
    /// Initial estimate error: x̂_0 = x(0) + x0_error.
    pub x0_error: [f64; 4],
    /// Initial covariance P_0.
    pub p0: Variance,
    /// AREKF tuning (Table II).
    pub arekf: ArekfConfig,
    /// UKF sigma-point parameters.
    pub ukf: UkfConfig,
    /// Huber-EKF tuning.
    pub huber: HuberConfig,
    /// Sage–Husa tuning.
    pub sagehusa: SageHusaConfig,
    /// Strong tracking filter tuning.
    pub stf: StfConfig,
    /// VB adaptive KF (Q and R) tuning.
    pub vbakf: VbakfConfig,
    /// VB adaptive KF (diagonal R) tuning.
    pub vbr: VbrConfig,
    /// IMM bank tuning.
    pub imm: ImmConfig,
    /// Disturbance-estimating EKF tuning.
    pub dekf: DekfConfig,
    /// Disturbance-and-payload EKF tuning.
    pub dmekf: DmekfConfig,
    /// IAE tuning.
    pub iae: IaeConfig,
    /// Plug-in tuning: `[estimator.plugin.<name>]` is passed verbatim (as JSON) to the
    /// plug-in called `<name>` in every run's init message.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub plugin: std::collections::BTreeMap<String, toml::Table>,
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            discretization: Discretization::default(),
            x0_error: [0.0; 4],
            p0: Variance::Scalar(1e-2),
            arekf: ArekfConfig::default(),
            ukf: UkfConfig::default(),
            huber: HuberConfig::default(),
            sagehusa: SageHusaConfig::default(),
            stf: StfConfig::default(),
            vbakf: VbakfConfig::default(),
            vbr: VbrConfig::default(),
            imm: ImmConfig::default(),
            dekf: DekfConfig::default(),
            dmekf: DmekfConfig::default(),
            iae: IaeConfig::default(),
            plugin: std::collections::BTreeMap::new(),
        }
    }
}

/// `[estimator.X]` tables: the shared settings and each tunable estimator's own table are
/// the schema's; a table named after a known estimator that has no tuning is accepted when
/// empty (a scenario may carry one for an estimator the run does not use) and removed here;
/// a table named after no estimator is an error naming it and the known names.
///
/// # Errors
/// [`Error::Scenario`] for a table of an unknown estimator, or keys for an estimator without
/// tuning.
fn check_estimator_tables(table: &mut toml::Table) -> Result<()> {
    let Some(toml::Value::Table(est)) = table.get_mut("estimator") else { return Ok(()) };
    let fields: Vec<String> = match toml::Value::try_from(EstimatorSection::default()) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().chain(["plugin".to_string()]).collect(),
        _ => Vec::new(),
    };
    let extra: Vec<String> =
        est.iter().filter(|(k, v)| v.is_table() && !fields.contains(k)).map(|(k, _)| k.clone()).collect();
    for k in extra {
        if crate::registry::knows(&k) {
            if let Some(first) = est.get(&k).and_then(toml::Value::as_table).and_then(|t| t.keys().next()) {
                return Err(Error::scenario(
                    format!("estimator.{k}.{first}"),
                    format!("`{k}` has no tuning keys"),
                ));
            }
            est.remove(&k);
        } else {
            return Err(Error::scenario(
                format!("estimator.{k}"),
                format!(
                    "no estimator is called `{k}`; the estimators are {} (a plug-in's tuning goes in [estimator.plugin.NAME])",
                    crate::registry::names().join(", ")
                ),
            ));
        }
    }
    Ok(())
}

impl Scenario {
    /// The estimators' configuration: nominal model, Ts, the assumed Q and R.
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
            arekf: self.estimator.arekf,
            ukf: self.estimator.ukf,
            huber: self.estimator.huber,
            sagehusa: self.estimator.sagehusa,
            stf: self.estimator.stf,
            vbakf: self.estimator.vbakf,
            vbr: self.estimator.vbr,
            imm: self.estimator.imm,
            dekf: self.estimator.dekf,
            dmekf: self.estimator.dmekf,
            iae: self.estimator.iae,
        }
    }
}
