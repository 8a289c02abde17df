//! The MuJoCo plant: the shipped MJCF model (or a user's file) stepped by MuJoCo 3.17.0.

use super::{Plant, PlantOverrides};
use crate::math::{Mat2, State, Vec2};
use crate::{Error, Result};
use mujoco_rs::mujoco_c::{mjtIntegrator, mjtJoint, mjtTrn, mjtWarning};
use mujoco_rs::prelude::{MjData, MjModel};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shipped model `models/two_link.xml`, built into the binary so `run` and `check` work
/// from any folder.
pub const BUILTIN_MODEL: &str = include_str!("../../models/two_link.xml");

/// MuJoCo's numerical integrator (`<option integrator=…>`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Semi-implicit Euler.
    Euler,
    /// Classical 4th-order Runge–Kutta (the shipped model's choice).
    #[default]
    Rk4,
    /// Implicit in velocity.
    Implicit,
    /// Implicit in velocity, without the RNE derivative.
    Implicitfast,
}

impl Integrator {
    fn to_mujoco(self) -> mjtIntegrator {
        match self {
            Self::Euler => mjtIntegrator::mjINT_EULER,
            Self::Rk4 => mjtIntegrator::mjINT_RK4,
            Self::Implicit => mjtIntegrator::mjINT_IMPLICIT,
            Self::Implicitfast => mjtIntegrator::mjINT_IMPLICITFAST,
        }
    }
}

/// The MuJoCo true plant.
#[derive(Debug)]
pub struct MujocoPlant {
    data: MjData<Box<MjModel>>,
    substeps: usize,
}

impl MujocoPlant {
    /// Loads an MJCF model: `None` is the built-in `models/two_link.xml`. Checks it is the arm
    /// this harness drives: two hinge joints (nq = nv = 2) and two actuators on them.
    ///
    /// # Errors
    /// [`Error::Model`] naming the file and the problem.
    pub fn load_model(path: Option<&Path>) -> Result<MjModel> {
        silence_mujoco_warnings();
        let name = path.map_or_else(|| "built-in".to_string(), |p| p.display().to_string());
        let err = |message: String| Error::Model { source_name: name.clone(), message };
        let model = match path {
            None => MjModel::from_xml_string(BUILTIN_MODEL),
            Some(p) => {
                if !p.is_file() {
                    return Err(err("no such file".into()));
                }
                MjModel::from_xml(p)
            }
        }
        .map_err(|e| err(crate::error::one_line(&e.to_string())))?;
        validate_shape(&model).map_err(err)?;
        Ok(model)
    }

    /// Builds a plant from a loaded model: applies the true-plant `overrides` to the model,
    /// sets the plant `timestep` (s) and `integrator` when given, then `mj_setConst`.
    /// One control period is `substeps` plant steps.
    ///
    /// # Errors
    /// [`Error::Scenario`] for an override that is not finite or out of range.
    pub fn new(
        mut model: MjModel,
        overrides: &PlantOverrides,
        timestep: Option<f64>,
        integrator: Option<Integrator>,
        substeps: usize,
    ) -> Result<Self> {
        overrides.validate("plant")?;
        if let Some(dt) = timestep {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::scenario("plant.timestep", format!("{dt} is not allowed: must be > 0")));
            }
            model.opt_mut().timestep = dt;
        }
        if let Some(i) = integrator {
            model.opt_mut().integrator = i.to_mujoco() as i32;
        }
        let body = [model.jnt_bodyid()[0] as usize, model.jnt_bodyid()[1] as usize];
        let per_link =
            [(overrides.m1, overrides.i1, overrides.lc1), (overrides.m2, overrides.i2, overrides.lc2)];
        for (b, (m, i, lc)) in body.into_iter().zip(per_link) {
            if let Some(m) = m {
                model.body_mass_mut()[b] = m;
            }
            if let Some(i) = i {
                // Planar motion about the hinge axis (body y) sees only the y component;
                // all three are set so the inertia stays valid (triangle inequality).
                model.body_inertia_mut()[b] = [i; 3];
            }
            if let Some(lc) = lc {
                model.body_ipos_mut()[b][0] = lc;
            }
        }
        for j in 0..2 {
            if let Some(v) = overrides.damping {
                model.dof_damping_mut()[j] = v;
            }
            if let Some(v) = overrides.frictionloss {
                model.dof_frictionloss_mut()[j] = v;
            }
            if let Some(v) = overrides.armature {
                model.dof_armature_mut()[j] = v;
            }
        }
        let mut data = MjData::new(Box::new(model));
        data.set_const();
        data.forward();
        Ok(Self { data, substeps: substeps.max(1) })
    }

    /// The built-in model with no overrides, `substeps` steps per period.
    ///
    /// # Errors
    /// Only if the built-in model fails to load, which the tests rule out.
    pub fn builtin(substeps: usize) -> Result<Self> {
        Self::new(Self::load_model(None)?, &PlantOverrides::default(), None, None, substeps)
    }

    /// Resets the data to MuJoCo's initial state (`mj_resetData`: qpos0, zero velocities,
    /// controls, applied forces, time and warning counters) and runs `mj_forward`.
    pub fn reset(&mut self) {
        self.data.reset();
        self.data.forward();
    }

    /// The plant timestep, s.
    pub fn timestep(&self) -> f64 {
        self.data.model().opt().timestep
    }

    /// The integrator the model steps with (None for one this harness does not name).
    pub fn integrator(&self) -> Option<Integrator> {
        [Integrator::Euler, Integrator::Rk4, Integrator::Implicit, Integrator::Implicitfast]
            .into_iter()
            .find(|i| i.to_mujoco() as i32 == self.data.model().opt().integrator)
    }

    /// Runs `mj_forward` (positions, velocities, forces, accelerations) at the current state.
    pub fn forward(&mut self) {
        self.data.forward();
    }

    /// Writes `ctrl` (u) and `qfrc_applied` (d), N·m, without stepping.
    pub fn set_torques(&mut self, u: &Vec2, d: &Vec2) {
        self.data.ctrl_mut().copy_from_slice(u.as_slice());
        self.data.qfrc_applied_mut().copy_from_slice(d.as_slice());
    }

    /// MuJoCo's dense joint-space mass matrix (`mj_fullM`), kg·m², valid after [`Self::forward`].
    pub fn mass_matrix(&self) -> Mat2 {
        let mut m = [0.0; 4];
        // Sizes are right by construction (nv = 2, checked at load), so this cannot fail.
        let _ = self.data.full_m(&mut m);
        Mat2::from_row_slice(&m)
    }

    /// MuJoCo's `qfrc_bias` (Coriolis, centrifugal and gravity: C q̇ + G), N·m.
    pub fn bias_force(&self) -> Vec2 {
        Vec2::from_column_slice(self.data.qfrc_bias())
    }

    /// MuJoCo's `qfrc_passive` (damping and springs), N·m.
    pub fn passive_force(&self) -> Vec2 {
        Vec2::from_column_slice(self.data.qfrc_passive())
    }

    /// MuJoCo's `qacc`, rad/s², valid after [`Self::forward`].
    pub fn acceleration(&self) -> Vec2 {
        Vec2::from_column_slice(self.data.qacc())
    }

    /// One bare MuJoCo step (`mj_step`), for benchmarks and tests.
    pub fn step_once(&mut self) {
        self.data.step();
    }
}

impl Plant for MujocoPlant {
    fn set_state(&mut self, x: &State) {
        self.data.qpos_mut().copy_from_slice(&x.as_slice()[..2]);
        self.data.qvel_mut().copy_from_slice(&x.as_slice()[2..]);
        self.data.forward();
    }

    fn true_acceleration(&self) -> Vec2 {
        self.acceleration()
    }

    fn state(&self) -> State {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        State::new(q[0], q[1], v[0], v[1])
    }

    fn step_period(&mut self, u: &Vec2, d: &Vec2) {
        self.set_torques(u, d);
        for _ in 0..self.substeps {
            self.data.step();
        }
    }

    fn time(&self) -> f64 {
        self.data.time()
    }

    fn unstable(&self) -> bool {
        // MuJoCo resets the data (bad qpos/qvel/qacc) or zeroes ctrl (bad ctrl) and counts a
        // warning instead of failing; any of those means the plant state is no longer real.
        let w = self.data.warning();
        [
            mjtWarning::mjWARN_BADQPOS,
            mjtWarning::mjWARN_BADQVEL,
            mjtWarning::mjWARN_BADQACC,
            mjtWarning::mjWARN_BADCTRL,
        ]
        .iter()
        .any(|k| w[*k as usize].number > 0)
    }
}

/// MuJoCo's default warning handler prints to stdout and appends to `MUJOCO_LOG.TXT` in the
/// current folder. The harness reads MuJoCo's warning counters instead (see
/// [`Plant::unstable`]): an unstable plant is a flagged run, not a log file left in the
/// user's folder. So the handler is replaced, once per process, by one that drops the text.
fn silence_mujoco_warnings() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    extern "C" fn drop_warning(_message: *const std::os::raw::c_char) {}
    ONCE.call_once(|| {
        // SAFETY: `mju_user_warning` is MuJoCo's documented hook for a warning callback. It is
        // written once, under `Once`, before any model is loaded by this process, and the
        // callback reads nothing.
        #[allow(unsafe_code)]
        unsafe {
            mujoco_rs::mujoco_c::mju_user_warning = Some(drop_warning);
        }
    });
}

fn validate_shape(model: &MjModel) -> std::result::Result<(), String> {
    let m = model.ffi();
    if m.njnt != 2 || m.nq != 2 || m.nv != 2 {
        return Err(format!(
            "expected exactly two hinge joints (nq = nv = 2), found {} joints with nq = {}, nv = {}",
            m.njnt, m.nq, m.nv
        ));
    }
    if model.jnt_type().iter().any(|t| *t != mjtJoint::mjJNT_HINGE) {
        return Err("expected both joints to be hinges".into());
    }
    if m.nu != 2 {
        return Err(format!("expected two actuators, found {}", m.nu));
    }
    let on_joints = model.actuator_trntype().iter().all(|t| *t == mjtTrn::mjTRN_JOINT);
    let ids: Vec<i32> = model.actuator_trnid().iter().map(|t| t[0]).collect();
    if !on_joints || ids != [0, 1] {
        return Err("expected actuator 0 on joint 0 and actuator 1 on joint 1".into());
    }
    // ctrl is the joint torque in N·m: gear 1 and no control limits (limits are the
    // controller's `torque_limit`, so the harness knows about them).
    #[allow(clippy::float_cmp)] // the gear must be exactly 1, as written in the MJCF
    let unit_gear = model.actuator_gear().iter().all(|g| g[0] == 1.0 && g[1..].iter().all(|v| *v == 0.0));
    if !unit_gear {
        return Err("expected both actuators to have gear 1 (ctrl = joint torque in N m)".into());
    }
    if model.actuator_ctrllimited().iter().any(|l| *l) {
        return Err("expected unlimited actuators (use controller.torque_limit for torque limits)".into());
    }
    Ok(())
}
