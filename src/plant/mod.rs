//! The true plant: the arm that the estimators observe but do not own. Two engines behind one
//! trait: [`MujocoPlant`] (an independent physics engine, the default) and [`AnalyticPlant`]
//! (the estimators' own model integrated with RK4, to show how much rosier a filter looks
//! when tested against itself). A run's plant is described by a [`PlantSpec`] and built by
//! [`make_plant`]; [`with_plant`] keeps one MuJoCo plant per worker thread across runs.

mod analytic;
mod factory;
mod frames;
pub(crate) mod mujoco;

pub use analytic::{AnalyticPlant, Scheme};
pub use factory::{DEFAULT_TIMESTEP, PlantSpec, make_plant, with_plant};
pub use frames::{ModelParams, conventions, unmodelled};
pub use mujoco::{
    BUILTIN_MODEL, BUILTIN_MODELS, Integrator, MujocoPlant, REALISTIC_MODEL, builtin_model, unneeded_stages,
};

use crate::math::{State, Vec2};
use serde::{Deserialize, Serialize};

/// One control period of the true plant, docs/loop.md steps 1–2.
pub trait Plant {
    /// Sets the state (q1, q2, q̇1, q̇2) and recomputes everything derived from it.
    fn set_state(&mut self, x: &State);
    /// The current state (q1, q2, q̇1, q̇2).
    fn state(&self) -> State;
    /// Holds control torque `u` and disturbance torque `d` (N·m) for one control period and
    /// steps the plant through it (`substeps` steps of the plant timestep).
    fn step_period(&mut self, u: &Vec2, d: &Vec2);
    /// Adds process noise `w` to (qpos, qvel) and recomputes (MuJoCo: `mj_forward`).
    fn perturb(&mut self, w: &State) {
        let x = self.state() + w;
        self.set_state(&x);
    }
    /// Simulation time, s.
    fn time(&self) -> f64;
    /// The true joint acceleration q̈ (rad/s²) at the current state under the torques of the
    /// last period (MuJoCo's `qacc` after its forward pass); NaN where the engine has none.
    fn true_acceleration(&self) -> Vec2 {
        Vec2::repeat(f64::NAN)
    }
    /// True once the engine has met a state it could not integrate (MuJoCo's bad
    /// qpos/qvel/qacc/ctrl warnings, after which it resets): the run is then flagged diverged.
    fn unstable(&self) -> bool {
        false
    }
    /// The joint torque the actuators applied at the end of the last period, N·m (MuJoCo's
    /// `actuator_force` after the state update). Equal to the commanded `u` for a plain torque
    /// source; differs when the scenario accepts actuator dynamics and limits as part of the
    /// true plant (`plant.actuators = "as-modelled"`).
    fn applied_torque(&self, commanded: &Vec2) -> Vec2 {
        *commanded
    }
}

/// How strictly the MJCF model's actuators are held to "ctrl is the joint torque the
/// controller computed".
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActuatorPolicy {
    /// Plain torque sources only (the default): gear 1, gain 1, no bias, no activation
    /// dynamics, no delay, no force, control or activation limits. Anything else is refused.
    #[default]
    #[serde(rename = "torque")]
    Torque,
    /// Actuator dynamics and limits are part of the true plant: the model's actuators are taken
    /// as written (the controller's torque is written to `ctrl`; what reaches the joint is
    /// MuJoCo's `actuator_force`). The actuators must still act on joints 1 and 2.
    #[serde(rename = "as-modelled")]
    AsModelled,
}

/// A joint parameter given as one number for both joints or as one value per joint, `[q1, q2]`
/// (joint damping, dry friction, armature). In a scenario: `damping = 0.3` or
/// `damping = [0.3, 0.1]`; anything else is an error saying "a number or a list of 2".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value on both joints.
    Both(f64),
    /// One value per joint, joint 1 first.
    Each([f64; 2]),
}

impl PerJoint {
    /// The value of each joint, joint 1 first.
    pub fn joints(&self) -> [f64; 2] {
        match *self {
            Self::Both(v) => [v; 2],
            Self::Each(v) => v,
        }
    }
}

impl From<f64> for PerJoint {
    fn from(v: f64) -> Self {
        Self::Both(v)
    }
}

impl From<[f64; 2]> for PerJoint {
    fn from(v: [f64; 2]) -> Self {
        Self::Each(v)
    }
}

/// `value == x`: every joint's value is `x` (so `damping != 0.0` means some joint has damping).
#[allow(clippy::float_cmp)] // exact comparison is what `==` on a number means
impl PartialEq<f64> for PerJoint {
    fn eq(&self, x: &f64) -> bool {
        self.joints().iter().all(|v| v == x)
    }
}

/// True-plant parameter overrides (docs/scenarios.md). `None` keeps the loaded model's value.
/// Scalars apply to both joints/links where the name has no index.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantOverrides {
    /// Link 1 mass, kg.
    pub m1: Option<f64>,
    /// Link 2 mass, kg.
    pub m2: Option<f64>,
    /// Link 1 inertia about its COM (perpendicular to the plane), kg·m².
    #[serde(rename = "I1")]
    pub i1: Option<f64>,
    /// Link 2 inertia about its COM, kg·m².
    #[serde(rename = "I2")]
    pub i2: Option<f64>,
    /// Joint-1-to-COM distance of link 1, m.
    pub lc1: Option<f64>,
    /// Joint-2-to-COM distance of link 2, m.
    pub lc2: Option<f64>,
    /// Viscous joint damping, both joints or one per joint, N·m·s/rad (unmodelled unless the
    /// nominal model has it).
    pub damping: Option<PerJoint>,
    /// Dry friction loss, both joints or one per joint, N·m (MuJoCo only; never in the analytic
    /// model).
    pub frictionloss: Option<PerJoint>,
    /// Rotor armature, both joints or one per joint, kg·m².
    pub armature: Option<PerJoint>,
}

impl PlantOverrides {
    /// Applies the overrides to a parameter set (the analytic plant's way of taking them).
    pub fn apply_to(&self, p: &crate::arm::ArmParams) -> crate::arm::ArmParams {
        let mut q = *p;
        q.m1 = self.m1.unwrap_or(q.m1);
        q.m2 = self.m2.unwrap_or(q.m2);
        q.i1 = self.i1.unwrap_or(q.i1);
        q.i2 = self.i2.unwrap_or(q.i2);
        q.lc1 = self.lc1.unwrap_or(q.lc1);
        q.lc2 = self.lc2.unwrap_or(q.lc2);
        if let Some(b) = self.damping {
            q.damping = b.joints();
        }
        if let Some(a) = self.armature {
            q.armature = a.joints();
        }
        q
    }

    /// Checks every given value is finite and physically meaningful; names the key if not.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        let one = |v: Option<f64>| v.map(|v| vec![v]);
        let joints = |v: Option<PerJoint>| v.map(|v| v.joints().to_vec());
        let checks = [
            ("m1", one(self.m1), true),
            ("m2", one(self.m2), true),
            ("I1", one(self.i1), true),
            ("I2", one(self.i2), true),
            ("lc1", one(self.lc1), false),
            ("lc2", one(self.lc2), false),
            ("damping", joints(self.damping), false),
            ("frictionloss", joints(self.frictionloss), false),
            ("armature", joints(self.armature), false),
        ];
        for (key, values, strictly_positive) in checks {
            for v in values.unwrap_or_default() {
                let ok = v.is_finite() && if strictly_positive { v > 0.0 } else { v >= 0.0 };
                if !ok {
                    let bound = if strictly_positive { "> 0" } else { ">= 0" };
                    return Err(crate::Error::scenario(
                        format!("{prefix}.{key}"),
                        format!(
                            "{} is not allowed: must be a finite number {bound}",
                            crate::format::number(v)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
