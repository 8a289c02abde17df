//! The MuJoCo plant: the shipped MJCF model (or a user's file) stepped by MuJoCo 3.17.0.

use super::{ActuatorPolicy, Plant, PlantOverrides, Scheme};
use crate::math::{Mat2, State, Vec2};
use crate::{Error, Result};
use mujoco_rs::mujoco_c::{
    _mjtObjBase as mjtObj, mjtBias, mjtDisableBit, mjtDyn, mjtGain, mjtIntegrator, mjtJoint, mjtTrn,
    mjtWarning,
};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shipped model `models/two_link.xml`, built into the binary so `run` and `check` work
/// from any folder.
pub const BUILTIN_MODEL: &str = include_str!("../../models/two_link.xml");

/// The shipped model `models/two_link_realistic.xml`: Table I inertials plus what a real arm
/// has and the textbook model does not (rotor inertia, viscous and dry joint friction, motors
/// with a first-order lag and torque saturation, soft joint limits). Built into the binary.
pub const REALISTIC_MODEL: &str = include_str!("../../models/two_link_realistic.xml");

/// The built-in models by name, as `plant.model` and `check --model` accept them from any
/// folder: `two_link` (Table I, the default) and `two_link_realistic`.
pub const BUILTIN_MODELS: &[(&str, &str)] =
    &[("two_link", BUILTIN_MODEL), ("two_link_realistic", REALISTIC_MODEL)];

/// The MJCF text of a built-in model name (`two_link`, `two_link_realistic`), if it is one.
pub fn builtin_model(name: &std::ffi::OsStr) -> Option<&'static str> {
    BUILTIN_MODELS.iter().find(|(n, _)| std::ffi::OsStr::new(n) == name).map(|(_, text)| *text)
}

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
    /// Loads an MJCF model with plain torque-source actuators (the default policy): `None` is
    /// the built-in `models/two_link.xml`. See [`Self::load_model_with`].
    ///
    /// # Errors
    /// [`Error::Model`] naming the file and the problem.
    pub fn load_model(path: Option<&Path>) -> Result<MjModel> {
        Self::load_model_with(path, ActuatorPolicy::Torque)
    }

    /// Loads an MJCF model: `None` is the built-in `models/two_link.xml`; a built-in model
    /// name (`two_link`, `two_link_realistic`) is the embedded model, from any folder; anything
    /// else is a file. Checks it is the arm this harness drives: a serial chain of two hinge
    /// joints about parallel axes (nq = nv = 2), actuator i on joint i, and — under
    /// [`ActuatorPolicy::Torque`] — actuators that are plain torque sources.
    ///
    /// # Errors
    /// [`Error::Model`] naming the file and, in one line, the joint or actuator and the problem.
    pub fn load_model_with(path: Option<&Path>, policy: ActuatorPolicy) -> Result<MjModel> {
        silence_mujoco_warnings();
        let name = path.map_or_else(|| "built-in".to_string(), |p| p.display().to_string());
        let err = |message: String| Error::Model { source_name: name.clone(), message };
        let builtin = path.and_then(|p| builtin_model(p.as_os_str()));
        let model = match (path, builtin) {
            (None, _) => MjModel::from_xml_string(BUILTIN_MODEL),
            (Some(_), Some(text)) => MjModel::from_xml_string(text),
            (Some(p), None) => {
                if p.is_dir() {
                    return Err(err("is a folder, not an MJCF model file".into()));
                }
                if !p.is_file() {
                    return Err(err("no such file".into()));
                }
                MjModel::from_xml(p).map_err(|e| match full_load_error(p) {
                    Some(message) => mujoco_rs::error::MjModelError::LoadFailed(message),
                    None => e,
                })
            }
        }
        .map_err(|e| err(crate::error::one_line(&e.to_string())))?;
        validate_shape(&model).map_err(err)?;
        if policy == ActuatorPolicy::Torque {
            validate_torque_sources(&model).map_err(err)?;
        }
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
        refuse_frame_overrides(&model, overrides)?;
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
                model.dof_damping_mut()[j] = v.joints()[j];
            }
            if let Some(v) = overrides.frictionloss {
                model.dof_frictionloss_mut()[j] = v.joints()[j];
            }
            if let Some(v) = overrides.armature {
                model.dof_armature_mut()[j] = v.joints()[j];
            }
        }
        model.opt_mut().disableflags |= unneeded_stages(&model);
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

    /// The MuJoCo pipeline stages this plant switched off as unneeded (see [`unneeded_stages`]),
    /// by MuJoCo's flag names, together with any the model itself disabled.
    pub fn disabled_stages(&self) -> Vec<&'static str> {
        let flags = self.data.model().opt().disableflags;
        STAGES.iter().filter(|(bit, _)| flags & *bit as i32 != 0).map(|(_, n)| *n).collect()
    }

    /// The loaded model (after the overrides).
    pub fn model(&self) -> &MjModel {
        self.data.model()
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

    /// How MuJoCo steps this model, as the [`Scheme`] that steps the analytic model the same
    /// way (None for an integrator this harness does not name). Euler treats the joint damping
    /// implicitly unless the model disables `eulerdamp` (or `damper`) or has no damping.
    pub fn scheme(&self) -> Option<Scheme> {
        let model = self.data.model();
        Some(match self.integrator()? {
            Integrator::Rk4 => Scheme::Rk4,
            Integrator::Implicit => Scheme::Implicit,
            Integrator::Implicitfast => Scheme::Implicitfast,
            Integrator::Euler => {
                let flags = model.opt().disableflags;
                let off = |b: mjtDisableBit| flags & b as i32 != 0;
                let damped = model.dof_damping().iter().chain(model.actuator_damping()).any(|b| *b != 0.0);
                if damped && !off(mjtDisableBit::mjDSBL_EULERDAMP) && !off(mjtDisableBit::mjDSBL_DAMPER) {
                    Scheme::EulerDamp
                } else {
                    Scheme::Euler
                }
            }
        })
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

    /// Sets each first-order (filter) actuator's activation to its steady state for the current
    /// `ctrl` (act = ctrl), so that a following [`Self::forward`] applies the commanded torque
    /// through the actuator's gain, bias and limits without its lag. Actuators of other kinds
    /// keep their activation.
    pub fn settle_activations(&mut self) {
        for i in 0..2 {
            let adr = self.data.model().actuator_actadr()[i];
            let dynamic = self.data.model().actuator_dyntype()[i];
            if adr >= 0 && matches!(dynamic, mjtDyn::mjDYN_FILTER | mjtDyn::mjDYN_FILTEREXACT) {
                let u = self.data.ctrl()[i];
                self.data.act_mut()[adr as usize] = u;
            }
        }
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

    fn applied_torque(&self, _commanded: &Vec2) -> Vec2 {
        // qfrc_actuator: the actuator forces mapped to the joints (after gear, gain, bias,
        // activation and any force limit), from the last `mj_forward` at the current state.
        Vec2::from_column_slice(self.data.qfrc_actuator())
    }
}

/// The `plant.lc*` and `plant.I*` overrides write the centre of mass along body x and an
/// isotropic inertia tensor, which is the link's l_ci and I_i only in the frames of
/// [`super::conventions`]: on a model that breaks a frame convention they are refused, naming it.
fn refuse_frame_overrides(model: &MjModel, o: &PlantOverrides) -> Result<()> {
    let given = [("lc1", o.lc1), ("lc2", o.lc2), ("I1", o.i1), ("I2", o.i2)];
    let Some((key, _)) = given.iter().find(|(_, v)| v.is_some()) else { return Ok(()) };
    // Gravity is not a frame convention.
    let broken = super::conventions(model, crate::arm::ArmParams::table_i().g);
    if let Some(broken) = broken.iter().find(|b| !b.starts_with("gravity:")) {
        return Err(Error::scenario(
            format!("plant.{key}"),
            format!(
                "cannot be applied to this model, which breaks the convention {broken}: the override writes along body x and sets an isotropic inertia, right only in the conventional frames (docs/conventions.md)"
            ),
        ));
    }
    Ok(())
}

/// MuJoCo's disable flags by their MJCF names (`<option><flag NAME="disable"/>`).
const STAGES: [(mjtDisableBit, &str); 13] = [
    (mjtDisableBit::mjDSBL_CONSTRAINT, "constraint"),
    (mjtDisableBit::mjDSBL_EQUALITY, "equality"),
    (mjtDisableBit::mjDSBL_FRICTIONLOSS, "frictionloss"),
    (mjtDisableBit::mjDSBL_LIMIT, "limit"),
    (mjtDisableBit::mjDSBL_CONTACT, "contact"),
    (mjtDisableBit::mjDSBL_WARMSTART, "warmstart"),
    (mjtDisableBit::mjDSBL_FILTERPARENT, "filterparent"),
    (mjtDisableBit::mjDSBL_REFSAFE, "refsafe"),
    (mjtDisableBit::mjDSBL_SENSOR, "sensor"),
    (mjtDisableBit::mjDSBL_MIDPHASE, "midphase"),
    (mjtDisableBit::mjDSBL_EULERDAMP, "eulerdamp"),
    (mjtDisableBit::mjDSBL_NATIVECCD, "nativeccd"),
    (mjtDisableBit::mjDSBL_ISLAND, "island"),
];

/// The disable flags of the MuJoCo pipeline stages that the final model (after the scenario's
/// overrides, integrator and timestep) provably does not need; switching them off leaves every
/// step bit-identical and saves their bookkeeping (about 14% of a Table I period):
/// - collision (filterparent, midphase, nativeccd) when no contact can occur: contacts are
///   disabled, or no geom has a contact type or affinity;
/// - equality when there are no equality constraints, frictionloss when no joint has dry
///   friction, limit when no joint is limited (tendons and flexes keep everything);
/// - the whole constraint stage, with its solver's warmstart, refsafe and island settings,
///   when none of the above can create a constraint row — a model with dry friction or joint
///   limits keeps them;
/// - sensor when the model has no sensors;
/// - eulerdamp unless the integrator is Euler and a joint or actuator has damping (the only
///   case it acts in).
pub fn unneeded_stages(model: &MjModel) -> i32 {
    let m = model.ffi();
    let flags = model.opt().disableflags;
    let bit = |b: mjtDisableBit| b as i32;
    let off = |b: mjtDisableBit| flags & bit(b) != 0;
    let structural = m.ntendon > 0 || m.nflex > 0;
    let contacts = !off(mjtDisableBit::mjDSBL_CONTACT)
        && (model.geom_contype().iter().zip(model.geom_conaffinity()).any(|(t, a)| *t != 0 || *a != 0)
            || structural);
    let equality = m.neq > 0;
    let friction = model.dof_frictionloss().iter().any(|f| *f != 0.0);
    let limits = model.jnt_limited().iter().any(|l| *l);
    let mut d = 0;
    if !contacts {
        d |= bit(mjtDisableBit::mjDSBL_FILTERPARENT) | bit(mjtDisableBit::mjDSBL_MIDPHASE);
        d |= bit(mjtDisableBit::mjDSBL_NATIVECCD);
    }
    if !structural {
        if !equality {
            d |= bit(mjtDisableBit::mjDSBL_EQUALITY);
        }
        if !friction {
            d |= bit(mjtDisableBit::mjDSBL_FRICTIONLOSS);
        }
        if !limits {
            d |= bit(mjtDisableBit::mjDSBL_LIMIT);
        }
        if !(contacts || equality || friction || limits) {
            d |= bit(mjtDisableBit::mjDSBL_CONSTRAINT) | bit(mjtDisableBit::mjDSBL_WARMSTART);
            d |= bit(mjtDisableBit::mjDSBL_REFSAFE) | bit(mjtDisableBit::mjDSBL_ISLAND);
        }
    }
    if m.nsensor == 0 {
        d |= bit(mjtDisableBit::mjDSBL_SENSOR);
    }
    let damped = model.dof_damping().iter().chain(model.actuator_damping()).any(|b| *b != 0.0);
    if !(model.opt().integrator == mjtIntegrator::mjINT_EULER as i32 && damped) {
        d |= bit(mjtDisableBit::mjDSBL_EULERDAMP);
    }
    d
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

/// MuJoCo's whole load error for the MJCF file `path` (mujoco-rs keeps only its first 99
/// characters, which cuts off the line number), by loading it again with a large error
/// buffer; None if it loads this time or the message is empty.
fn full_load_error(path: &Path) -> Option<String> {
    const LEN: usize = 8192;
    let c_path = std::ffi::CString::new(path.to_str()?).ok()?;
    let mut buffer = vec![0 as std::os::raw::c_char; LEN];
    // SAFETY: `c_path` is a NUL-terminated string and `buffer` a writable array of LEN bytes
    // whose length is passed along, so MuJoCo writes at most LEN bytes, NUL-terminated. A model
    // it returns is owned here and freed at once.
    #[allow(unsafe_code)]
    let message = unsafe {
        let model = mujoco_rs::mujoco_c::mj_loadXML(
            c_path.as_ptr(),
            std::ptr::null(),
            buffer.as_mut_ptr(),
            LEN as std::os::raw::c_int,
        );
        if !model.is_null() {
            mujoco_rs::mujoco_c::mj_deleteModel(model);
            return None;
        }
        std::ffi::CStr::from_ptr(buffer.as_ptr()).to_string_lossy().into_owned()
    };
    (!message.trim().is_empty()).then_some(message)
}

/// The name of object `id` of kind `kind`, or `#id` when it has none.
pub(crate) fn object_name(model: &MjModel, kind: mjtObj, id: usize) -> String {
    match model.id_to_name(kind, id) {
        Some(n) if !n.is_empty() => format!("`{n}`"),
        _ => format!("#{id}"),
    }
}

/// A body's orientation in the world at q = 0 (the product of the body quaternions).
pub(crate) fn body_rotation(model: &MjModel, body: usize) -> UnitQuaternion<f64> {
    let mut r = UnitQuaternion::identity();
    let mut b = body;
    while b != 0 {
        let [w, x, y, z] = model.body_quat()[b];
        r = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)) * r;
        b = model.body_parentid()[b] as usize;
    }
    r
}

/// A joint's axis in world coordinates at q = 0.
pub(crate) fn joint_axis_world(model: &MjModel, joint: usize) -> Vector3<f64> {
    let [x, y, z] = model.jnt_axis()[joint];
    body_rotation(model, model.jnt_bodyid()[joint] as usize) * Vector3::new(x, y, z)
}

fn validate_shape(model: &MjModel) -> std::result::Result<(), String> {
    let m = model.ffi();
    if m.njnt != 2 || m.nq != 2 || m.nv != 2 {
        return Err(format!(
            "expected exactly two hinge joints (nq = nv = 2), found {} joints with nq = {}, nv = {}",
            m.njnt, m.nq, m.nv
        ));
    }
    for (j, t) in model.jnt_type().iter().enumerate() {
        if *t != mjtJoint::mjJNT_HINGE {
            return Err(format!(
                "joint {}: expected both joints to be hinges, found a {t:?}",
                object_name(model, mjtObj::mjOBJ_JOINT, j)
            ));
        }
    }
    let (b1, b2) = (model.jnt_bodyid()[0] as usize, model.jnt_bodyid()[1] as usize);
    if model.body_parentid()[b1] != 0 || b2 == b1 || model.body_parentid()[b2] as usize != b1 {
        return Err(format!(
            "joint {}: expected a serial chain, joint 1 on a body of the world and joint 2 on a child body of it",
            object_name(model, mjtObj::mjOBJ_JOINT, 1)
        ));
    }
    let (a1, a2) = (joint_axis_world(model, 0), joint_axis_world(model, 1));
    if a1.cross(&a2).norm() > 1e-9 || a1.dot(&a2) < 0.0 {
        return Err(format!(
            "joint {}: axis ({:.4}, {:.4}, {:.4}) in the world is not parallel to joint {}'s ({:.4}, {:.4}, {:.4}); a planar arm needs parallel hinge axes of the same sense",
            object_name(model, mjtObj::mjOBJ_JOINT, 1),
            a2[0],
            a2[1],
            a2[2],
            object_name(model, mjtObj::mjOBJ_JOINT, 0),
            a1[0],
            a1[1],
            a1[2]
        ));
    }
    if m.nu != 2 {
        return Err(format!("expected two actuators, found {}", m.nu));
    }
    let on_joints = model.actuator_trntype().iter().all(|t| *t == mjtTrn::mjTRN_JOINT);
    let ids: Vec<i32> = model.actuator_trnid().iter().map(|t| t[0]).collect();
    if !on_joints || ids != [0, 1] {
        return Err("expected actuator 0 on joint 0 and actuator 1 on joint 1".into());
    }
    Ok(())
}

/// What makes an actuator's torque on its joint differ from its ctrl: the one reading of these
/// features, which the default actuator policy refuses (the first one found, in this order) and
/// `check` reports as not in the analytic model ([`super::unmodelled`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TorqueSource {
    /// Activation dynamics (or activation state): the type and its first parameter, the time
    /// constant, s.
    Activation(mjtDyn, f64),
    /// A gain type other than fixed.
    StateGain(mjtGain),
    /// A fixed gain other than 1.
    Gain(f64),
    /// A bias force (biasprm), as a position or velocity servo has.
    Bias([f64; 3]),
    /// A gear other than 1 (its first entry).
    Gear(f64),
    /// A control range, ctrl units.
    CtrlLimit([f64; 2]),
    /// A force range, N·m.
    ForceLimit([f64; 2]),
    /// An activation range.
    ActLimit,
    /// A control delay, s.
    Delay(f64),
    /// Actuator damping, N·m·s/rad.
    Damping(f64),
    /// A limit of the actuator force at the joint (actuatorfrcrange), N·m.
    JointForceLimit([f64; 2]),
}

/// The [`TorqueSource`]s of actuator `i` (of a model that passed the shape validation), in
/// their declared order.
#[allow(clippy::float_cmp)] // gains and gears must be exactly 1 and biases exactly 0, as written
pub(crate) fn torque_sources(model: &MjModel, i: usize) -> Vec<TorqueSource> {
    let mut found = Vec::new();
    if model.actuator_dyntype()[i] != mjtDyn::mjDYN_NONE || model.actuator_actnum()[i] != 0 {
        found.push(TorqueSource::Activation(model.actuator_dyntype()[i], model.actuator_dynprm()[i][0]));
    }
    if model.actuator_gaintype()[i] != mjtGain::mjGAIN_FIXED {
        found.push(TorqueSource::StateGain(model.actuator_gaintype()[i]));
    }
    if model.actuator_gainprm()[i][0] != 1.0 {
        found.push(TorqueSource::Gain(model.actuator_gainprm()[i][0]));
    }
    let b = &model.actuator_biasprm()[i];
    if model.actuator_biastype()[i] != mjtBias::mjBIAS_NONE && b.iter().any(|v| *v != 0.0) {
        found.push(TorqueSource::Bias([b[0], b[1], b[2]]));
    }
    let gear = &model.actuator_gear()[i];
    if gear[0] != 1.0 || gear[1..].iter().any(|g| *g != 0.0) {
        found.push(TorqueSource::Gear(gear[0]));
    }
    if model.actuator_ctrllimited()[i] {
        found.push(TorqueSource::CtrlLimit(model.actuator_ctrlrange()[i]));
    }
    if model.actuator_forcelimited()[i] {
        found.push(TorqueSource::ForceLimit(model.actuator_forcerange()[i]));
    }
    if model.actuator_actlimited()[i] {
        found.push(TorqueSource::ActLimit);
    }
    if model.actuator_delay()[i] != 0.0 {
        found.push(TorqueSource::Delay(model.actuator_delay()[i]));
    }
    if model.actuator_damping()[i] != 0.0 {
        found.push(TorqueSource::Damping(model.actuator_damping()[i]));
    }
    if model.jnt_actfrclimited()[i] {
        found.push(TorqueSource::JointForceLimit(model.jnt_actfrcrange()[i]));
    }
    found
}

/// The default actuator policy: ctrl is the joint torque in N·m, exactly. Anything that makes
/// the applied torque differ from ctrl is named, with the way to accept it.
fn validate_torque_sources(model: &MjModel) -> std::result::Result<(), String> {
    for i in 0..2 {
        let Some(first) = torque_sources(model, i).into_iter().next() else { continue };
        let p = match first {
            TorqueSource::Activation(d, _) => format!("has activation dynamics ({d:?})"),
            TorqueSource::StateGain(g) => format!("has a state-dependent gain ({g:?})"),
            TorqueSource::Gain(g) => format!("has gain {g} (gainprm), not 1"),
            TorqueSource::Bias(b) => {
                format!(
                    "has a bias force (biasprm {} {} {}, as a position or velocity servo has)",
                    b[0], b[1], b[2]
                )
            }
            TorqueSource::Gear(g) => format!("has gear {g}, not 1"),
            TorqueSource::CtrlLimit(r) => format!("limits the control to [{}, {}] (ctrlrange)", r[0], r[1]),
            TorqueSource::ForceLimit(r) => format!("limits the force to [{}, {}] (forcerange)", r[0], r[1]),
            TorqueSource::ActLimit => "limits its activation (actrange)".to_string(),
            TorqueSource::Delay(t) => format!("delays the control by {t} s"),
            TorqueSource::Damping(b) => format!("adds damping {b}"),
            TorqueSource::JointForceLimit(r) => {
                format!("is limited at its joint to [{}, {}] (actuatorfrcrange)", r[0], r[1])
            }
        };
        return Err(format!(
            "actuator {} {p}: ctrl would not be the joint torque the controller computed; use a plain \
             <motor gear=\"1\"/> (torque limits belong in controller.torque_limit), or set \
             plant.actuators = \"as-modelled\" to make it part of the true plant",
            object_name(model, mjtObj::mjOBJ_ACTUATOR, i)
        ));
    }
    Ok(())
}
