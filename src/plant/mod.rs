//! The true plant: the arm that the estimators observe but do not own. Two engines behind one
//! trait: [`MujocoPlant`] (an independent physics engine, the default) and [`AnalyticPlant`]
//! (the estimators' own model integrated with RK4, to show how much rosier a filter looks
//! when tested against itself).

mod analytic;
pub(crate) mod mujoco;

pub use analytic::{AnalyticPlant, Scheme};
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
    /// Viscous damping on both joints, N·m·s/rad (unmodeled unless the nominal model has it).
    pub damping: Option<f64>,
    /// Dry friction loss on both joints, N·m (MuJoCo only; never in the analytic model).
    pub frictionloss: Option<f64>,
    /// Rotor armature on both joints, kg·m².
    pub armature: Option<f64>,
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
            q.damping = [b; 2];
        }
        if let Some(a) = self.armature {
            q.armature = [a; 2];
        }
        q
    }

    /// Checks every given value is finite and physically meaningful; names the key if not.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        let checks = [
            ("m1", self.m1, true),
            ("m2", self.m2, true),
            ("I1", self.i1, true),
            ("I2", self.i2, true),
            ("lc1", self.lc1, false),
            ("lc2", self.lc2, false),
            ("damping", self.damping, false),
            ("frictionloss", self.frictionloss, false),
            ("armature", self.armature, false),
        ];
        for (key, value, strictly_positive) in checks {
            let Some(v) = value else { continue };
            let ok = v.is_finite() && if strictly_positive { v > 0.0 } else { v >= 0.0 };
            if !ok {
                let bound = if strictly_positive { "> 0" } else { ">= 0" };
                return Err(crate::Error::scenario(
                    format!("{prefix}.{key}"),
                    format!("{v} is not allowed: must be a finite number {bound}"),
                ));
            }
        }
        Ok(())
    }
}
