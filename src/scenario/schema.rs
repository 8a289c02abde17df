//! The schema: one type per TOML section, with serde's `deny_unknown_fields` and every
//! default the paper's setup, and how a number-or-list value is spelt.

use crate::arm::ArmParams;
use crate::control::{ControllerConfig, ReferenceConfig};
use crate::math::State;
use crate::plant::{ActuatorPolicy, Integrator, PerJoint, PlantOverrides};
use crate::sensor::{DisturbanceConfig, SensorConfig};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use super::EstimatorSection;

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

/// A per-joint value is a number (both joints) or a list of two.
impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(match NumberOrList::<2>::deserialize(d)?.0 {
            Ok(v) => Self::Both(v),
            Err(v) => Self::Each(v),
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

impl Variance {
    /// The diagonal as a state-shaped vector.
    pub fn diag(&self) -> State {
        match *self {
            Self::Scalar(v) => State::repeat(v),
            Self::Diagonal(d) => State::from(d),
        }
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
