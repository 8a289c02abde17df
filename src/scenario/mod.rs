//! Scenarios: the TOML schema, the built-in presets, `--set KEY=VALUE` overrides, `--grid`
//! expansion and validation (every key, its unit and allowed range: `docs/scenarios.md`).
//! Every default is the paper's setup, so `scenarios/paper.toml` only restates what an empty
//! file means.

mod grid;

pub use grid::{Grid, GridAxis, MAX_CELLS};

use crate::arm::ArmParams;
use crate::control::{ControllerConfig, ReferenceConfig};
use crate::error::one_line;
use crate::estimator::{Discretization, EstimatorConfig, ProcessModel, Registry, Tuning};
use crate::math::State;
use crate::plant::{ActuatorPolicy, Integrator, PerJoint, PlantOverrides, builtin_model};
use crate::sensor::{Disturbance, DisturbanceConfig, SensorConfig};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The built-in presets, name and TOML text (also in `scenarios/`).
pub const PRESETS: &[(&str, &str)] = &[
    ("paper", include_str!("../../scenarios/paper.toml")),
    ("nominal", include_str!("../../scenarios/nominal.toml")),
    ("matched", include_str!("../../scenarios/matched.toml")),
    ("realistic", include_str!("../../scenarios/realistic.toml")),
];

/// A variance given as a scalar (× I4) or a diagonal of 4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Variance {
    /// σ² × I4.
    Scalar(f64),
    /// diag(σ1², σ2², σ3², σ4²).
    Diagonal([f64; 4]),
}

impl<'de> Deserialize<'de> for Variance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(match NumberOrList::<4>::deserialize(d)?.0 {
            Ok(v) => Self::Scalar(v),
            Err(v) => Self::Diagonal(v),
        })
    }
}

/// A scenario value that is a number or a list of `N` numbers: `Ok` the number, `Err` the list.
/// Anything else (a list of another length, a string) is an error saying "a number or a list of
/// N", where serde's untagged enums would say only that no variant matched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumberOrList<const N: usize>(pub std::result::Result<f64, [f64; N]>);

impl<'de, const N: usize> Deserialize<'de> for NumberOrList<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visit<const N: usize>;
        impl<'de, const N: usize> serde::de::Visitor<'de> for Visit<N> {
            type Value = NumberOrList<N>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "a number or a list of {N}")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<Self::Value, E> {
                Ok(NumberOrList(Ok(v)))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Self::Value, E> {
                Ok(NumberOrList(Ok(v as f64)))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Self::Value, E> {
                Ok(NumberOrList(Ok(v as f64)))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                let mut out = [0.0; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                let mut len = N;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    len += 1;
                }
                if len != N {
                    return Err(serde::de::Error::invalid_length(len, &self));
                }
                Ok(NumberOrList(Err(out)))
            }
        }
        d.deserialize_any(Visit::<N>)
    }
}

/// A number as an error message shows it: plain for everyday magnitudes, in exponent form for
/// very large or very small ones (`1e300`, not a 301-digit integer).
pub fn number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Variance {
    /// The diagonal as a state-shaped vector.
    pub fn diag(&self) -> State {
        match *self {
            Self::Scalar(v) => State::repeat(v),
            Self::Diagonal(d) => State::from(d),
        }
    }

    fn validate(&self, key: &str) -> Result<()> {
        let d = self.diag();
        if let Some(v) = d.iter().find(|v| !(v.is_finite() && (0.0..=MAX_VARIANCE).contains(*v))) {
            return Err(Error::scenario(
                key,
                format!("{} is not allowed: variances must be between 0 and {MAX_VARIANCE:e}", number(*v)),
            ));
        }
        Ok(())
    }
}

/// Largest variance a scenario may give (any noise, P_0).
pub const MAX_VARIANCE: f64 = 1e6;

/// Which engine is the true plant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// MuJoCo, an independent physics engine (the point of the harness).
    #[default]
    Mujoco,
    /// The analytic model itself, RK4 at the plant timestep.
    Analytic,
}

/// `[plant]`: the true plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// `mujoco` or `analytic`.
    pub engine: Engine,
    /// MJCF file (default: the built-in model). A relative path is relative to the scenario file.
    /// A built-in model name (`two_link`, `two_link_realistic`) is the model embedded in the
    /// binary and resolves from any folder.
    pub model: Option<PathBuf>,
    /// `torque` (default): the model's actuators must be plain torque sources, so that `ctrl`
    /// is exactly the torque the controller computed. `as-modelled`: the model's actuator
    /// dynamics and limits are part of the true plant (`u_rms` and `max_abs_u` then measure
    /// the commanded torque; traces add the applied torque). MuJoCo engine only.
    pub actuators: ActuatorPolicy,
    /// Plant timestep, s (default: the model's; 0.001 for the built-in and analytic plants).
    pub timestep: Option<f64>,
    /// MuJoCo integrator (default: the model's; RK4 for the built-in model).
    pub integrator: Option<Integrator>,
    /// Initial true state x(0) = (q1, q2, q̇1, q̇2).
    pub initial_state: [f64; 4],
    /// True link-1 mass, kg.
    pub m1: Option<f64>,
    /// True link-2 mass, kg (the paper preset: 1.5, a payload).
    pub m2: Option<f64>,
    /// True link-1 inertia, kg·m².
    #[serde(rename = "I1")]
    pub i1: Option<f64>,
    /// True link-2 inertia, kg·m².
    #[serde(rename = "I2")]
    pub i2: Option<f64>,
    /// True link-1 COM distance, m.
    pub lc1: Option<f64>,
    /// True link-2 COM distance, m.
    pub lc2: Option<f64>,
    /// Joint damping, N·m·s/rad: a number for both joints or one per joint.
    pub damping: Option<PerJoint>,
    /// Joint dry friction, N·m (MuJoCo only): a number for both joints or one per joint.
    pub frictionloss: Option<PerJoint>,
    /// Joint armature, kg·m²: a number for both joints or one per joint.
    pub armature: Option<PerJoint>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            engine: Engine::Mujoco,
            model: None,
            actuators: ActuatorPolicy::Torque,
            timestep: None,
            integrator: None,
            initial_state: [0.0; 4],
            m1: None,
            m2: Some(1.5),
            i1: None,
            i2: None,
            lc1: None,
            lc2: None,
            damping: None,
            frictionloss: None,
            armature: None,
        }
    }
}

impl PlantConfig {
    /// The true-plant overrides of this section.
    pub fn overrides(&self) -> PlantOverrides {
        PlantOverrides {
            m1: self.m1,
            m2: self.m2,
            i1: self.i1,
            i2: self.i2,
            lc1: self.lc1,
            lc2: self.lc2,
            damping: self.damping,
            frictionloss: self.frictionloss,
            armature: self.armature,
        }
    }
}

/// `[nominal]`: the parameters the estimators and the controller believe (Table I by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalConfig {
    /// Link-1 mass, kg.
    pub m1: f64,
    /// Link-2 mass, kg.
    pub m2: f64,
    /// Link-1 inertia, kg·m².
    #[serde(rename = "I1")]
    pub i1: f64,
    /// Link-2 inertia, kg·m².
    #[serde(rename = "I2")]
    pub i2: f64,
    /// Link-1 length, m.
    pub l1: f64,
    /// Link-1 COM distance, m.
    pub lc1: f64,
    /// Link-2 COM distance, m.
    pub lc2: f64,
    /// Modelled viscous damping, N·m·s/rad: a number for both joints or one per joint.
    pub damping: PerJoint,
    /// Modelled dry friction: must be 0 (the analytic model has none).
    pub frictionloss: f64,
    /// Modelled armature, kg·m²: a number for both joints or one per joint.
    pub armature: PerJoint,
}

impl Default for NominalConfig {
    fn default() -> Self {
        let p = ArmParams::table_i();
        Self {
            m1: p.m1,
            m2: p.m2,
            i1: p.i1,
            i2: p.i2,
            l1: p.l1,
            lc1: p.lc1,
            lc2: p.lc2,
            damping: PerJoint::Both(0.0),
            frictionloss: 0.0,
            armature: PerJoint::Both(0.0),
        }
    }
}

impl NominalConfig {
    /// As analytic-model parameters.
    pub fn params(&self) -> ArmParams {
        ArmParams {
            m1: self.m1,
            m2: self.m2,
            i1: self.i1,
            i2: self.i2,
            l1: self.l1,
            lc1: self.lc1,
            lc2: self.lc2,
            damping: self.damping.joints(),
            armature: self.armature.joints(),
            ..ArmParams::table_i()
        }
    }

    fn validate(&self) -> Result<()> {
        let positive = [("m1", self.m1), ("m2", self.m2), ("I1", self.i1), ("I2", self.i2), ("l1", self.l1)];
        for (k, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::scenario(
                    format!("nominal.{k}"),
                    format!("{} is not allowed: must be > 0", number(v)),
                ));
            }
        }
        let [b1, b2] = self.damping.joints();
        let [a1, a2] = self.armature.joints();
        for (k, v) in [
            ("lc1", self.lc1),
            ("lc2", self.lc2),
            ("damping", b1),
            ("damping", b2),
            ("armature", a1),
            ("armature", a2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::scenario(
                    format!("nominal.{k}"),
                    format!("{} is not allowed: must be >= 0", number(v)),
                ));
            }
        }
        if self.frictionloss != 0.0 {
            return Err(Error::scenario(
                "nominal.frictionloss",
                format!(
                    "{} is not allowed: the analytic model has no dry friction, only 0",
                    number(self.frictionloss)
                ),
            ));
        }
        Ok(())
    }
}

/// `[noise]`: true and assumed noise levels, per control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Q_true: process noise added to (qpos, qvel) each period.
    pub process_true: Variance,
    /// R_true: measurement noise (first m entries used).
    pub measurement_true: Variance,
    /// Q the filters assume.
    pub process_filter: Variance,
    /// R the filters assume.
    pub measurement_filter: Variance,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            process_true: Variance::Scalar(1e-5),
            measurement_true: Variance::Scalar(1e-3),
            process_filter: Variance::Scalar(1e-9),
            measurement_filter: Variance::Scalar(1e-1),
        }
    }
}

/// `[estimator]`: the settings shared by all estimators, and each estimator's own table.
///
/// `[estimator.<name>]` is estimator `<name>`'s tuning, read and checked by its own
/// [`Tuning`] type (the [`Registry`] row says which); [`ScenarioSource::resolve`] fills in
/// every tuned estimator's table with its defaults, so a resolved scenario (and the manifest)
/// records every resolved tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstimatorSection {
    /// Discretization of the process model: `euler` (default) or `rk4`.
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
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            discretization: Discretization::default(),
            x0_error: [0.0; 4],
            p0: Variance::Scalar(1e-2),
            plugin: std::collections::BTreeMap::new(),
            tuning: std::collections::BTreeMap::new(),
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
}

/// `[metrics]`: metric settings (docs/metrics.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Tracking RMSE counts steps with t ≥ t_settle, s.
    pub t_settle: f64,
    /// A run diverged when ‖x̂ − x‖∞ exceeds this, rad or rad/s.
    pub divergence_threshold: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self { t_settle: 2.0, divergence_threshold: std::f64::consts::PI }
    }
}

/// A whole scenario. Every field has the paper's default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name, used in the summary's `scenario` column.
    pub name: String,
    /// One line saying what the scenario is for.
    pub description: String,
    /// Duration T, s.
    pub duration: f64,
    /// Control period Ts, s (an integer multiple of the plant timestep).
    pub ts: f64,
    /// True plant.
    pub plant: PlantConfig,
    /// Nominal model.
    pub nominal: NominalConfig,
    /// Noise levels.
    pub noise: NoiseConfig,
    /// Sensor and faults.
    pub sensor: SensorConfig,
    /// Disturbance profile.
    pub disturbance: DisturbanceConfig,
    /// Reference trajectory.
    pub reference: ReferenceConfig,
    /// Controller.
    pub controller: ControllerConfig,
    /// Estimator settings.
    pub estimator: EstimatorSection,
    /// Metric settings.
    pub metrics: MetricsConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "paper".into(),
            description: String::new(),
            duration: 10.0,
            ts: 0.005,
            plant: PlantConfig::default(),
            nominal: NominalConfig::default(),
            noise: NoiseConfig::default(),
            sensor: SensorConfig::default(),
            disturbance: DisturbanceConfig::default(),
            reference: ReferenceConfig::default(),
            controller: ControllerConfig::default(),
            estimator: EstimatorSection::default(),
            metrics: MetricsConfig::default(),
        }
    }
}

/// The `[plant]` parameter overrides (m1 … armature), the keys of the override rule.
pub const PLANT_OVERRIDE_KEYS: [&str; 9] =
    ["m1", "m2", "I1", "I2", "lc1", "lc2", "damping", "frictionloss", "armature"];

/// Where a `[plant]` value of a scenario came from, for the override rule (docs/scenarios.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// A file of the base chain: 0 the file loaded, 1 its `base`, 2 that one's `base`, …
    Layer(usize),
    /// `--set`.
    Set,
    /// `--grid`.
    Grid,
}

/// The unparsed source of a scenario: TOML text plus where it came from.
#[derive(Debug, Clone, Default)]
pub struct ScenarioSource {
    /// The TOML table, with any `--set` already applied.
    pub table: toml::Table,
    /// The file it came from (None for a preset), to resolve a relative `plant.model`.
    pub file: Option<PathBuf>,
    /// The scenarios of the base chain as messages name them, the one loaded first (a file by
    /// its path, a built-in one as ``scenario `NAME` ``). Empty for a table given directly.
    pub layers: Vec<String>,
    /// The origin of `plant.model` and of each `[plant]` parameter override in `table`. A key
    /// not listed here was given with the table (a manifest's resolved scenario) and applies.
    pub plant_origins: std::collections::BTreeMap<String, Origin>,
}

/// A `[plant]` parameter override that the override rule leaves out (docs/scenarios.md).
#[derive(Debug, Clone, PartialEq)]
pub struct DroppedOverride {
    /// The key, `plant.m2` ….
    pub key: String,
    /// The value the scenario gave.
    pub value: toml::Value,
    /// The scenario it came from (a file path or ``scenario `NAME` ``).
    pub from: String,
    /// The model, as the scenario names it.
    pub model: String,
    /// What named the model: a file path, ``scenario `NAME` ``, `--set` or `--grid`.
    pub model_from: String,
}

impl std::fmt::Display for DroppedOverride {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} from {} is not applied to the model {} ({} names it): ",
            self.key, self.value, self.from, self.model, self.model_from
        )?;
        if self.model_from.starts_with("--") {
            write!(
                f,
                "with the model given on the command line, only --set and --grid override its parameters"
            )
        } else {
            write!(f, "only that scenario, one based on it, --set and --grid override the model's parameters")
        }
    }
}

fn tracked_plant_key(k: &str) -> bool {
    k == "model" || PLANT_OVERRIDE_KEYS.contains(&k)
}

impl ScenarioSource {
    /// A preset name or a file path; a path to an existing file wins over a preset name.
    ///
    /// # Errors
    /// An unreadable file, malformed TOML, or an unknown name.
    ///
    /// A top-level `base = "NAME"` key (a preset name, or a file path relative to the file that
    /// names it) starts the scenario from that one: its tables are merged key by key, this
    /// file's values winning (arrays and scalars are replaced whole). Bases may chain.
    pub fn load(name_or_file: &str) -> Result<Self> {
        let mut src = Self::load_one(name_or_file)?;
        src.note_layer(layer_name(name_or_file, src.file.is_some()), &src.table.clone());
        let mut seen = vec![name_or_file.to_string()];
        while let Some(base) = src.table.remove("base") {
            let toml::Value::String(base) = base else {
                return Err(Error::scenario("base", "must be a string: a preset name or a file path"));
            };
            let near = src.file.as_deref().and_then(Path::parent).map(|dir| dir.join(&base));
            let parent_name = match near {
                Some(p) if p.is_file() => p.to_string_lossy().into_owned(),
                _ => base.clone(),
            };
            if seen.contains(&parent_name) || seen.len() > 16 {
                return Err(Error::scenario(
                    "base",
                    format!("`{base}` makes a cycle ({} -> {base})", seen.join(" -> ")),
                ));
            }
            seen.push(parent_name.clone());
            let mut parent = Self::load_one(&parent_name)
                .map_err(|e| Error::scenario("base", format!("`{base}`: {e}")))?;
            src.note_layer(layer_name(&parent_name, parent.file.is_some()), &parent.table);
            merge_tables(&mut parent.table, std::mem::take(&mut src.table));
            src.table = parent.table;
        }
        Ok(src)
    }

    /// Records the next layer of the base chain: its name, and as the origin of each of its
    /// `[plant]` keys that no layer above it (nearer the file loaded) set.
    fn note_layer(&mut self, name: String, table: &toml::Table) {
        let layer = self.layers.len();
        self.layers.push(name);
        if let Some(toml::Value::Table(plant)) = table.get("plant") {
            for k in plant.keys().filter(|k| tracked_plant_key(k)) {
                self.plant_origins.entry(k.clone()).or_insert(Origin::Layer(layer));
            }
        }
    }

    fn load_one(name_or_file: &str) -> Result<Self> {
        let path = Path::new(name_or_file);
        if path.is_file() {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            let mut table = parse_toml(&text, name_or_file)?;
            // A relative `plant.model` in a file is relative to that file; one given later by
            // `--set` or `--grid` is relative to the current folder (resolved in `resolve`).
            if let Some(toml::Value::Table(plant)) = table.get_mut("plant")
                && let Some(toml::Value::String(model)) = plant.get_mut("model")
                && Path::new(model.as_str()).is_relative()
                && builtin_model(std::ffi::OsStr::new(model.as_str())).is_none()
            {
                let joined = path.parent().unwrap_or(Path::new(".")).join(model.as_str());
                *model = joined.to_string_lossy().into_owned();
            }
            // A file without a `name` is named after itself, not after the default (`paper`).
            if !table.contains_key("name")
                && let Some(stem) = path.file_stem()
            {
                table.insert("name".into(), toml::Value::String(stem.to_string_lossy().into_owned()));
            }
            return Ok(Self { table, file: Some(path.to_path_buf()), ..Self::default() });
        }
        match PRESETS.iter().chain(crate::suite::SUITE_PRESETS).find(|(n, _)| *n == name_or_file) {
            Some((n, text)) => Ok(Self { table: parse_toml(text, n)?, ..Self::default() }),
            None => {
                let names: Vec<&str> =
                    PRESETS.iter().chain(crate::suite::SUITE_PRESETS).map(|(n, _)| *n).collect();
                if path.is_dir() {
                    return Err(Error::Usage(format!(
                        "scenario {name_or_file}: is a folder, not a scenario file (a TOML file or a preset name)"
                    )));
                }
                if name_or_file.contains(['/', '\\']) || name_or_file.ends_with(".toml") {
                    return Err(Error::Usage(format!(
                        "scenario file {name_or_file}: no such file (nor a preset name: {})",
                        names.join(", ")
                    )));
                }
                Err(Error::Usage(format!(
                    "unknown scenario `{name_or_file}`: not a file and not a preset ({})",
                    names.join(", ")
                )))
            }
        }
    }

    /// A scenario from TOML text (`name` names it in errors); a missing `name` key defaults to
    /// the paper preset's, as for presets.
    ///
    /// # Errors
    /// Malformed TOML, with line and column.
    pub fn from_toml(text: &str, name: &str) -> Result<Self> {
        let mut src = Self { table: parse_toml(text, name)?, ..Self::default() };
        src.note_layer(format!("scenario `{name}`"), &src.table.clone());
        Ok(src)
    }

    /// Applies `KEY=VALUE`, KEY a dotted path; VALUE is a TOML value (`1.5`, `[1, 0.5]`,
    /// `"sign"`), or a bare word taken as a string (`sign`).
    ///
    /// # Errors
    /// A malformed assignment.
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| Error::Usage(format!("--set `{assignment}`: expected KEY=VALUE")))?;
        self.set_value(key.trim(), parse_value(value.trim()))
    }

    /// Sets one dotted key to a TOML value, creating tables on the way, as a `--set` does.
    ///
    /// # Errors
    /// When a path component is not a table.
    pub fn set_value(&mut self, key: &str, value: toml::Value) -> Result<()> {
        self.set_value_as(key, value, Origin::Set)
    }

    /// [`Self::set_value`], recording `origin` (`--set` or `--grid`) for a `[plant]` key.
    ///
    /// # Errors
    /// When a path component is not a table.
    pub fn set_value_as(&mut self, key: &str, value: toml::Value, origin: Origin) -> Result<()> {
        if key == "plant" {
            self.plant_origins.clear();
            if let toml::Value::Table(t) = &value {
                for k in t.keys().filter(|k| tracked_plant_key(k)) {
                    self.plant_origins.insert(k.clone(), origin);
                }
            }
        } else if let Some(k) = key.strip_prefix("plant.")
            && tracked_plant_key(k)
        {
            self.plant_origins.insert(k.to_string(), origin);
        }
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(Error::scenario(key, "is not a valid dotted key"));
        }
        let mut table = &mut self.table;
        for p in &parts[..parts.len() - 1] {
            let entry = table.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table =
                entry.as_table_mut().ok_or_else(|| Error::scenario(key, format!("`{p}` is not a table")))?;
        }
        table.insert(parts[parts.len() - 1].to_string(), value);
        Ok(())
    }

    /// Deserializes and validates; each `[estimator.<name>]` table is read by the tuning type
    /// of `registry`'s row `<name>`, and every tuned estimator of `registry` gets its resolved
    /// table.
    ///
    /// # Errors
    /// [`Error::Scenario`] naming the first unknown key, wrong type or out-of-range value.
    pub fn resolve(&self, registry: &Registry) -> Result<Scenario> {
        for (section, old, new) in RENAMED {
            if self.table.get(*section).and_then(|t| t.as_table()).is_some_and(|t| t.contains_key(*old)) {
                return Err(Error::scenario(
                    format!("{section}.{old}"),
                    format!("was renamed: use `{section}.{new}`"),
                ));
            }
        }
        let mut table = self.table.clone();
        let dropped = self.dropped_plant_overrides();
        let mut model_given = false;
        if let Some(toml::Value::Table(plant)) = table.get_mut("plant") {
            for d in &dropped {
                plant.remove(d.key.trim_start_matches("plant."));
            }
            model_given = plant.contains_key("model");
        }
        check_estimator_tables(&mut table, registry)?;
        let value = toml::Value::Table(table.clone());
        let mut sc: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            Error::scenario(
                if path == "." { "(top level)".into() } else { path },
                one_line(&e.inner().to_string()),
            )
        })?;
        // The paper's payload (m2 = 1.5 kg when no scenario gives m2) belongs to the built-in
        // model: a model file keeps its own m2 unless an override that applies sets it.
        if model_given
            && !table.get("plant").and_then(toml::Value::as_table).is_some_and(|p| p.contains_key("m2"))
        {
            sc.plant.m2 = None;
        }
        // Store the model path absolute, so the manifest (and `merge`) work from any folder.
        if let Some(model) = &sc.plant.model
            && model.is_relative()
            && builtin_model(model.as_os_str()).is_none()
            && let Ok(abs) = std::path::absolute(model)
        {
            sc.plant.model = Some(abs);
        }
        sc.validate()?;
        Ok(sc)
    }

    /// What the override rule of docs/scenarios.md leaves out: when a scenario names
    /// `plant.model`, a `[plant]` parameter override applies only if it comes from `--set` or
    /// `--grid`, or from the scenario file that names the model or one based on it; an override
    /// inherited through `base` from a scenario written for another model (or for the built-in
    /// one) is dropped. With the model from `--set` or `--grid`, only `--set` and `--grid`
    /// overrides apply. Without `plant.model`, every override applies to the built-in model.
    pub fn dropped_plant_overrides(&self) -> Vec<DroppedOverride> {
        let Some(toml::Value::Table(plant)) = self.table.get("plant") else { return Vec::new() };
        let Some(model) = plant.get("model") else { return Vec::new() };
        let Some(&model_origin) = self.plant_origins.get("model") else { return Vec::new() };
        let mut dropped = Vec::new();
        for k in PLANT_OVERRIDE_KEYS {
            let (Some(value), Some(&origin)) = (plant.get(k), self.plant_origins.get(k)) else { continue };
            let Origin::Layer(j) = origin else { continue };
            let applies = matches!(model_origin, Origin::Layer(i) if j <= i);
            if !applies {
                dropped.push(DroppedOverride {
                    key: format!("plant.{k}"),
                    value: value.clone(),
                    from: self.origin_name(origin),
                    model: model.as_str().map_or_else(|| model.to_string(), str::to_string),
                    model_from: self.origin_name(model_origin),
                });
            }
        }
        dropped
    }

    /// Where each `[plant]` parameter override that applies came from (after the override
    /// rule), by key (`m2` …): a file path, ``scenario `NAME` ``, `--set`, `--grid`, or
    /// `scenario` for a table given directly.
    pub fn plant_sources(&self) -> std::collections::BTreeMap<&'static str, String> {
        let dropped = self.dropped_plant_overrides();
        let plant = self.table.get("plant").and_then(toml::Value::as_table);
        PLANT_OVERRIDE_KEYS
            .into_iter()
            .filter(|k| plant.is_some_and(|p| p.contains_key(*k)))
            .filter(|k| !dropped.iter().any(|d| d.key.strip_prefix("plant.") == Some(*k)))
            .map(|k| {
                let name = self
                    .plant_origins
                    .get(k)
                    .map_or_else(|| "scenario".to_string(), |o| self.origin_name(*o));
                (k, name)
            })
            .collect()
    }

    fn origin_name(&self, origin: Origin) -> String {
        match origin {
            Origin::Layer(i) => self.layers.get(i).cloned().unwrap_or_else(|| "scenario".into()),
            Origin::Set => "--set".into(),
            Origin::Grid => "--grid".into(),
        }
    }
}

/// A `[plant]` parameter override that changed a value of the model file, as the manifest's
/// `plant_overrides` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantChange {
    /// The key, `plant.m2` ….
    pub key: String,
    /// The model file's value (for damping, frictionloss and armature, one per joint).
    pub file: serde_json::Value,
    /// The true plant's value, in the same form.
    pub value: serde_json::Value,
    /// Where the override came from: `--set`, `--grid`, a scenario file's path, a built-in
    /// scenario (``scenario `NAME` ``), or `default` (the paper's payload on the built-in model).
    pub source: String,
    /// The grid cell (sweeps with a grid only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
}

/// The overrides of `sc` that change a value of its model file, whose parameters are `file`;
/// `sources` names where each override came from ([`ScenarioSource::plant_sources`]), `cell`
/// labels the grid cell.
#[allow(clippy::float_cmp)] // "changed" means any change: the manifest shows both values
pub fn plant_changes(
    sc: &Scenario,
    file: &crate::plant::ModelParams,
    sources: &std::collections::BTreeMap<&'static str, String>,
    cell: Option<&str>,
) -> Vec<PlantChange> {
    let o = sc.plant.overrides();
    let one = |v: Option<f64>| v.map(|v| vec![v]);
    let joints = |v: Option<PerJoint>| v.map(|v| v.joints().to_vec());
    let rows = [
        ("m1", one(o.m1), vec![file.m[0]]),
        ("m2", one(o.m2), vec![file.m[1]]),
        ("I1", one(o.i1), vec![file.inertia[0]]),
        ("I2", one(o.i2), vec![file.inertia[1]]),
        ("lc1", one(o.lc1), vec![file.lc[0]]),
        ("lc2", one(o.lc2), vec![file.lc[1]]),
        ("damping", joints(o.damping), file.damping.to_vec()),
        ("frictionloss", joints(o.frictionloss), file.frictionloss.to_vec()),
        ("armature", joints(o.armature), file.armature.to_vec()),
    ];
    let json = |v: &[f64]| if v.len() == 1 { serde_json::json!(v[0]) } else { serde_json::json!(v) };
    rows.into_iter()
        .filter_map(|(k, value, was)| {
            let value = value?;
            (value != was).then(|| PlantChange {
                key: format!("plant.{k}"),
                file: json(&was),
                value: json(&value),
                source: sources.get(k).cloned().unwrap_or_else(|| "default".into()),
                cell: cell.map(str::to_string),
            })
        })
        .collect()
}

/// How a layer of the base chain is named in messages: a file by its path, a built-in
/// scenario as ``scenario `NAME` ``.
fn layer_name(name_or_file: &str, is_file: bool) -> String {
    if is_file { name_or_file.to_string() } else { format!("scenario `{name_or_file}`") }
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

/// Merges `over` into `base`: tables key by key (recursively), anything else replaced.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn parse_toml(text: &str, name: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let at = e.span().map_or(String::new(), |span| {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!(" at line {line}, column {column}")
        });
        Error::Usage(format!("scenario {name}: malformed TOML{at}: {}", one_line(e.message())))
    })
}

/// Keys renamed since earlier versions: (section, old name, new name).
const RENAMED: &[(&str, &str, &str)] = &[("disturbance", "frequency", "frequency_hz")];

/// A `--set`/`--grid` value: TOML if it parses, else a bare string.
pub fn parse_value(text: &str) -> toml::Value {
    match format!("v = {text}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    }
}

/// Largest mass a scenario may give, kg.
pub const MAX_MASS: f64 = 1e4;
/// Largest inertia or armature, kg·m².
pub const MAX_INERTIA: f64 = 1e4;
/// Largest length or centre-of-mass distance, m.
pub const MAX_LENGTH: f64 = 100.0;
/// Largest viscous damping, N·m·s/rad.
pub const MAX_DAMPING: f64 = 1e6;
/// Largest torque (disturbances, friction, torque limit), N·m.
pub const MAX_TORQUE: f64 = 1e6;
/// Largest magnitude of an angle, angular velocity or reference value, rad or rad/s.
pub const MAX_ANGLE: f64 = 1e6;
/// Largest frequency, Hz or rad/s.
pub const MAX_FREQUENCY: f64 = 1e6;
/// Largest controller gain.
pub const MAX_GAIN: f64 = 1e9;

/// Most plant steps per control period a scenario may ask for.
pub const MAX_SUBSTEPS: usize = 1_000_000;
/// Most control periods one run may have (10⁸ periods of 5 ms is almost six days).
pub const MAX_STEPS: usize = 100_000_000;

/// Numbers derived from a validated scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Control periods N = T / Ts.
    pub steps: usize,
    /// Plant steps per control period, Ts / timestep.
    pub substeps: usize,
    /// Plant timestep, s.
    pub timestep: f64,
}

impl Scenario {
    /// Range checks of every section (docs/scenarios.md), naming the key.
    ///
    /// # Errors
    /// [`Error::Scenario`] for the first value out of range.
    pub fn validate(&self) -> Result<()> {
        let pos = |k: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::scenario(k, format!("{v} is not allowed: must be a finite number > 0")))
            }
        };
        let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_');
        if self.name.is_empty() || self.name == "." || self.name == ".." || !self.name.chars().all(plain) {
            return Err(Error::scenario(
                "name",
                format!(
                    "`{}` is not allowed: a scenario name is a plain file name (letters, digits, `.`, `-`, `_`; not empty, not `.` or `..`)",
                    self.name.escape_debug()
                ),
            ));
        }
        pos("duration", self.duration)?;
        pos("ts", self.ts)?;
        if let Some(dt) = self.plant.timestep {
            pos("plant.timestep", dt)?;
        }
        if self.plant.initial_state.iter().any(|v| !v.is_finite()) {
            return Err(Error::scenario("plant.initial_state", "must be 4 finite numbers"));
        }
        self.plant.overrides().validate("plant")?;
        if self.plant.engine == Engine::Analytic {
            // The analytic plant is the nominal-form model (Table I with the plant overrides):
            // refuse, rather than silently ignore, what it cannot represent.
            if self.plant.frictionloss.is_some_and(|f| f != 0.0) {
                return Err(Error::scenario(
                    "plant.frictionloss",
                    "the analytic plant has no dry friction: only 0 (use plant.engine = \"mujoco\")",
                ));
            }
            if self.plant.actuators == ActuatorPolicy::AsModelled {
                return Err(Error::scenario(
                    "plant.actuators",
                    "\"as-modelled\" needs the MuJoCo engine: the analytic plant applies the commanded torque exactly",
                ));
            }
            if let Some(model) = &self.plant.model {
                return Err(Error::scenario(
                    "plant.model",
                    format!(
                        "{}: the analytic plant integrates Table I with the plant.* overrides and cannot take a model file (use plant.engine = \"mujoco\")",
                        model.display()
                    ),
                ));
            }
        }
        self.nominal.validate()?;
        self.check_ranges()?;
        self.noise.process_true.validate("noise.process_true")?;
        self.noise.measurement_true.validate("noise.measurement_true")?;
        self.noise.process_filter.validate("noise.process_filter")?;
        self.noise.measurement_filter.validate("noise.measurement_filter")?;
        self.estimator.p0.validate("estimator.p0")?;
        let p0 = self.estimator.p0.diag();
        if p0.iter().any(|v| *v <= 0.0) {
            return Err(Error::scenario("estimator.p0", "must be > 0 (P_0 is positive definite)"));
        }
        if self.estimator.x0_error.iter().any(|v| !v.is_finite()) {
            return Err(Error::scenario("estimator.x0_error", "must be 4 finite numbers"));
        }
        self.sensor.validate()?;
        Disturbance::validate(&self.disturbance)?;
        let r = &self.reference;
        if r.amplitude.iter().chain(&r.frequency).chain(&r.phase).chain(&r.setpoint).any(|v| !v.is_finite()) {
            return Err(Error::scenario("reference", "values must be finite numbers"));
        }
        self.controller.validate()?;
        // The filters' shared checks (Ts, the assumed Q and R > 0): one validator, shared with
        // anyone who builds an estimator configuration directly (each filter's tuning is
        // checked by its own type when the scenario is resolved).
        self.estimator_config().validate()?;
        // t_settle beyond the duration is allowed (short smoke runs keep the default 2 s);
        // track_rmse is then empty (NaN), as no step is settled.
        if !(self.metrics.t_settle.is_finite() && self.metrics.t_settle >= 0.0) {
            return Err(Error::scenario("metrics.t_settle", "must be a finite number >= 0"));
        }
        pos("metrics.divergence_threshold", self.metrics.divergence_threshold)?;
        Ok(())
    }

    /// Bounds on physical values, so that an absurd value (a mass of 1e300 kg, a torque of
    /// 1e308 N·m) is an error naming the allowed range rather than a run of overflows.
    fn check_ranges(&self) -> Result<()> {
        let within = |key: &str, v: f64, lo: f64, hi: f64, unit: &str| -> Result<()> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                let v = number(v);
                let (lo, hi) =
                    (if lo.abs() >= 1e6 { format!("{lo:e}") } else { format!("{lo}") }, format!("{hi:e}"));
                let range = format!("between {lo} and {hi} {unit}");
                Err(Error::scenario(key, format!("{v} is not allowed: must be {}", range.trim_end())))
            }
        };
        let p = &self.plant;
        let n = &self.nominal;
        let one = |v: Option<f64>| v.map(PerJoint::Both);
        for (section, m1, m2, i1, i2, lc1, lc2, damping, frictionloss, armature) in [
            (
                "plant",
                one(p.m1),
                one(p.m2),
                one(p.i1),
                one(p.i2),
                one(p.lc1),
                one(p.lc2),
                p.damping,
                p.frictionloss,
                p.armature,
            ),
            (
                "nominal",
                one(Some(n.m1)),
                one(Some(n.m2)),
                one(Some(n.i1)),
                one(Some(n.i2)),
                one(Some(n.lc1)),
                one(Some(n.lc2)),
                Some(n.damping),
                one(Some(n.frictionloss)),
                Some(n.armature),
            ),
        ] {
            let values = [
                ("m1", m1, MAX_MASS, "kg"),
                ("m2", m2, MAX_MASS, "kg"),
                ("I1", i1, MAX_INERTIA, "kg m^2"),
                ("I2", i2, MAX_INERTIA, "kg m^2"),
                ("lc1", lc1, MAX_LENGTH, "m"),
                ("lc2", lc2, MAX_LENGTH, "m"),
                ("damping", damping, MAX_DAMPING, "N m s/rad"),
                ("frictionloss", frictionloss, MAX_TORQUE, "N m"),
                ("armature", armature, MAX_INERTIA, "kg m^2"),
            ];
            for (k, v, hi, unit) in values {
                match v {
                    Some(PerJoint::Both(v)) => within(&format!("{section}.{k}"), v, 0.0, hi, unit)?,
                    Some(PerJoint::Each(v)) => {
                        for (j, v) in v.iter().enumerate() {
                            within(&format!("{section}.{k}[{j}]"), *v, 0.0, hi, unit)?;
                        }
                    }
                    None => {}
                }
            }
        }
        within("nominal.l1", n.l1, 0.0, MAX_LENGTH, "m")?;
        for (k, v) in self.plant.initial_state.iter().enumerate() {
            within(&format!("plant.initial_state[{k}]"), *v, -MAX_ANGLE, MAX_ANGLE, "rad or rad/s")?;
        }
        for (k, v) in self.estimator.x0_error.iter().enumerate() {
            within(&format!("estimator.x0_error[{k}]"), *v, -MAX_ANGLE, MAX_ANGLE, "rad or rad/s")?;
        }
        let d = &self.disturbance;
        for (key, vals) in [("torque", d.torque), ("amplitude", d.amplitude), ("bound", d.bound)] {
            for (k, v) in vals.iter().enumerate() {
                within(&format!("disturbance.{key}[{k}]"), *v, -MAX_TORQUE, MAX_TORQUE, "N m")?;
            }
        }
        within("disturbance.frequency_hz", d.frequency_hz, -MAX_FREQUENCY, MAX_FREQUENCY, "Hz")?;
        within("disturbance.bandwidth", d.bandwidth, 0.0, MAX_FREQUENCY, "Hz")?;
        let r = &self.reference;
        for (key, vals, hi) in [
            ("amplitude", r.amplitude, MAX_ANGLE),
            ("frequency", r.frequency, MAX_FREQUENCY),
            ("phase", r.phase, MAX_ANGLE),
            ("setpoint", r.setpoint, MAX_ANGLE),
        ] {
            for (k, v) in vals.iter().enumerate() {
                within(&format!("reference.{key}[{k}]"), *v, -hi, hi, "")?;
            }
        }
        let c = &self.controller;
        within("controller.kd", c.kd, 0.0, MAX_GAIN, "")?;
        within("controller.lambda", c.lambda, 0.0, MAX_GAIN, "")?;
        if let Some(l) = c.torque_limit {
            within("controller.torque_limit", l, 0.0, MAX_TORQUE, "N m")?;
        }
        within(
            "metrics.divergence_threshold",
            self.metrics.divergence_threshold,
            0.0,
            MAX_ANGLE,
            "rad or rad/s",
        )?;
        Ok(())
    }

    /// Steps and substeps for a plant timestep `timestep` (s).
    ///
    /// # Errors
    /// When Ts is not an integer multiple of the timestep, or T is not one of Ts.
    pub fn timing(&self, timestep: f64) -> Result<Timing> {
        let ratio = self.ts / timestep;
        if ratio.is_nan() || ratio > MAX_SUBSTEPS as f64 {
            return Err(Error::scenario(
                "plant.timestep",
                format!("{timestep} s gives more than {MAX_SUBSTEPS} plant steps per control period"),
            ));
        }
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
            return Err(Error::scenario(
                "ts",
                format!("{} s is not an integer multiple of the plant timestep {timestep} s", self.ts),
            ));
        }
        let n = self.duration / self.ts;
        if n.is_nan() || n > MAX_STEPS as f64 {
            return Err(Error::scenario(
                "duration",
                format!("{} s is more than {MAX_STEPS} control periods of {} s", self.duration, self.ts),
            ));
        }
        let steps = n.round();
        if steps < 1.0 || (n - steps).abs() > 1e-6 * n.max(1.0) {
            return Err(Error::scenario(
                "duration",
                format!("{} s is not an integer multiple of ts = {} s", self.duration, self.ts),
            ));
        }
        Ok(Timing { steps: steps as usize, substeps: substeps as usize, timestep })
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
