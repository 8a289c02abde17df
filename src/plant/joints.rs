//! The true plant of an arm with n hinge joints (docs/arms.md): a MuJoCo model whose every
//! joint is a hinge of one serial chain, driven by one plain torque motor per joint, stepped
//! as the two-link plant is (the torque and the load torque held over a control period of
//! `substeps` model steps, then the process noise added to (q, q̇) and `mj_forward`).
//!
//! [`JointArm`] reads what the loop needs of such a model (joint names and addresses, motors
//! and their gears, torque limits from `ctrlrange`, joint ranges, the start pose, the
//! end-effector body); [`add_end_effector_payload`] puts a payload mass at the end-effector body's centre
//! of mass; [`JointPlant`] steps it on its own `MjData`, allocating nothing per period.

use super::mujoco::object_name;
use crate::{Error, Result};
use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtJoint, mjtTrn, mjtWarning};
use mujoco_rs::prelude::{MjData, MjModel};

/// An arm with n joints built into the binary: its `plant.model` name, its MJCF text and what
/// docs/arms.md's table says of where it comes from (the rest of the table is read from the
/// compiled model and the arm's presets).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BuiltinArm {
    /// The name `plant.model` and `nominal.model` take (and the presets' prefix).
    pub name: &'static str,
    /// The MJCF text (`models/NAME.xml`).
    pub text: &'static str,
    /// What the model is, in a few words.
    pub what: &'static str,
    /// Where it comes from: package, version and path.
    pub source: &'static str,
    /// The source's license (its notice ships beside the file).
    pub license: &'static str,
    /// Where the `home` keyframe (the start pose) comes from.
    pub start_pose: &'static str,
}

/// The arms with n joints built into the binary, by `plant.model` name.
pub const JOINT_ARMS: &[BuiltinArm] = &[
    BuiltinArm {
        name: "panda",
        text: super::PANDA_MODEL,
        what: "Franka Emika Panda, no gripper (approximate inertials: round masses, isotropic tensors)",
        source: "robosuite 1.5.2 (PyPI), `robosuite/models/assets/robots/panda/robot.xml`",
        license: "MIT",
        start_pose: "robosuite's `init_qpos` (`panda_robot.py`)",
    },
    BuiltinArm {
        name: "iiwa7",
        text: super::IIWA7_MODEL,
        what: "KUKA LBR iiwa 7 R800, no gripper (the source's `iiwa7`; not the iiwa 14)",
        source: "robosuite 1.5.2 (PyPI), `robosuite/models/assets/robots/iiwa/robot.xml`",
        license: "MIT",
        start_pose: "robosuite's `init_qpos` (`iiwa_robot.py`)",
    },
    BuiltinArm {
        name: "ur5e",
        text: super::UR5E_MODEL,
        what: "Universal Robots UR5e, no gripper (link masses of the earlier UR5)",
        source: "robosuite 1.5.2 (PyPI), `robosuite/models/assets/robots/ur5e/robot.xml`",
        license: "MIT",
        start_pose: "robosuite's `init_qpos` (`ur5e_robot.py`)",
    },
];

/// The most joints an arm may have (the filters' sizes are compiled for n = 1…7).
pub const MAX_JOINTS: usize = 7;

/// The MJCF text of a built-in arm name with n joints (`panda`, `iiwa7`, `ur5e`), if it is one.
pub fn builtin_arm(name: &std::ffi::OsStr) -> Option<&'static str> {
    JOINT_ARMS.iter().find(|a| std::ffi::OsStr::new(a.name) == name).map(|a| a.text)
}

/// Loads the model of `plant.model` = `spec` for the n-joint loop: a built-in arm name or an
/// MJCF file.
///
/// # Errors
/// [`Error::Model`] when the file cannot be read or compiled.
pub fn load_arm_model(spec: &std::path::Path) -> Result<MjModel> {
    let name = spec.display().to_string();
    let builtin = builtin_arm(spec.as_os_str()).or_else(|| super::builtin_model(spec.as_os_str()));
    let model = match builtin {
        Some(text) => MjModel::from_xml_string(text),
        None => {
            if !spec.is_file() {
                return Err(Error::Model { source_name: name, message: "no such file".into() });
            }
            MjModel::from_xml(spec)
        }
    };
    model.map_err(|e| Error::Model { source_name: name, message: e.to_string().trim().to_string() })
}

/// Whether `model` is an arm for the n-joint loop rather than the two-link one: every joint a
/// hinge, a number of them other than two, in one serial chain (a file of several arms is the
/// two-link loader's, which chooses two joints by `plant.joints`).
pub fn is_joint_arm(model: &MjModel) -> bool {
    let m = model.ffi();
    let n = m.njnt as usize;
    let body = |j: usize| model.jnt_bodyid()[j] as usize;
    // One serial chain: each joint's body at or below the previous joint's.
    let below = |j: usize| {
        let mut b = body(j);
        while b != 0 && b != body(j - 1) {
            b = model.body_parentid()[b] as usize;
        }
        b == body(j - 1)
    };
    n != 2 && n > 0 && model.jnt_type().iter().all(|t| *t == mjtJoint::mjJNT_HINGE) && (1..n).all(below)
}

/// What the loop needs of an arm with n hinge joints.
#[derive(Debug, Clone, PartialEq)]
pub struct JointArm {
    /// The joints' names, in model order (`#k` for an unnamed one).
    pub names: Vec<String>,
    /// The `qpos` address of each joint.
    pub qpos: Vec<usize>,
    /// The `qvel` (dof) address of each joint.
    pub dof: Vec<usize>,
    /// The motor driving each joint.
    pub actuator: Vec<usize>,
    /// Its gear (ctrl = u / gear).
    pub gear: Vec<f64>,
    /// Symmetric torque limit per joint from the motor's `ctrlrange` × gear, N·m (infinite when
    /// the control is not limited).
    pub torque_limit: Vec<f64>,
    /// Each joint's range (lower, upper), rad; (−∞, ∞) for an unlimited joint.
    pub range: Vec<[f64; 2]>,
    /// The start pose: the keyframe `home` if the model has one, else `qpos0`, rad.
    pub home: Vec<f64>,
    /// The end-effector body: the last body of the chain below the last joint.
    pub end_effector: usize,
    /// Its name.
    pub end_effector_name: String,
}

impl JointArm {
    /// The number of joints n.
    pub fn joints(&self) -> usize {
        self.names.len()
    }

    /// Reads the arm of `model`.
    ///
    /// # Errors
    /// A one-line reason when the model is not an arm of n = 1…7 hinge joints in one serial
    /// chain, each driven by exactly one plain torque motor (a `<motor>`: no gain, bias,
    /// dynamics or activation), with no other actuator.
    pub fn of(model: &MjModel) -> std::result::Result<Self, String> {
        let m = model.ffi();
        let n = m.njnt as usize;
        if n == 0 || n > MAX_JOINTS {
            return Err(format!("has {n} joints; an arm here has 1 to {MAX_JOINTS} hinge joints"));
        }
        let joint_name = |j: usize| object_name(model, mjtObj::mjOBJ_JOINT, j);
        for (j, kind) in model.jnt_type().iter().enumerate() {
            if *kind != mjtJoint::mjJNT_HINGE {
                return Err(format!(
                    "joint {}: is a {kind:?}, not a hinge; an arm here has hinge joints only",
                    joint_name(j)
                ));
            }
        }
        if m.nq as usize != n || m.nv as usize != n {
            return Err(format!(
                "nq = {} and nv = {}: expected one position and velocity per joint",
                m.nq, m.nv
            ));
        }
        // One serial chain: each joint's body descends from the previous joint's body.
        let body = |j: usize| model.jnt_bodyid()[j] as usize;
        for j in 1..n {
            let mut b = body(j);
            while b != 0 && b != body(j - 1) {
                b = model.body_parentid()[b] as usize;
            }
            if b == 0 && body(j - 1) != 0 {
                return Err(format!(
                    "joint {} is not below joint {}: an arm here is one serial chain",
                    joint_name(j),
                    joint_name(j - 1)
                ));
            }
        }
        let mut actuator = vec![usize::MAX; n];
        for (a, (t, id)) in model.actuator_trntype().iter().zip(model.actuator_trnid()).enumerate() {
            let j = id[0];
            if *t != mjtTrn::mjTRN_JOINT || j < 0 || j as usize >= n {
                return Err(format!(
                    "actuator {}: drives no joint of the arm; an arm here has one torque motor per joint",
                    object_name(model, mjtObj::mjOBJ_ACTUATOR, a)
                ));
            }
            if actuator[j as usize] != usize::MAX {
                return Err(format!(
                    "joint {}: has two actuators; an arm here has one torque motor per joint",
                    joint_name(j as usize)
                ));
            }
            // A control range is the motor's torque limit, which the controller clamps to.
            let mut sources = super::mujoco::torque_sources(model, a);
            sources.retain(|s| !matches!(s, super::mujoco::TorqueSource::CtrlLimit(_)));
            if !sources.is_empty() {
                return Err(format!(
                    "actuator {}: is not a plain torque motor ({}); an arm here has one `<motor>` per joint",
                    object_name(model, mjtObj::mjOBJ_ACTUATOR, a),
                    sources.iter().map(|s| format!("{s:?}")).collect::<Vec<_>>().join(", ")
                ));
            }
            actuator[j as usize] = a;
        }
        if let Some(j) = actuator.iter().position(|a| *a == usize::MAX) {
            return Err(format!(
                "joint {}: has no actuator; an arm here has one torque motor per joint",
                joint_name(j)
            ));
        }
        let gear: Vec<f64> = actuator.iter().map(|&a| model.actuator_gear()[a][0]).collect();
        let torque_limit = actuator
            .iter()
            .zip(&gear)
            .map(|(&a, g)| {
                if model.actuator_ctrllimited()[a] {
                    let [lo, hi] = model.actuator_ctrlrange()[a];
                    lo.abs().min(hi.abs()) * g.abs()
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        let range = (0..n)
            .map(|j| {
                if model.jnt_limited()[j] { model.jnt_range()[j] } else { [f64::NEG_INFINITY, f64::INFINITY] }
            })
            .collect();
        let home = match model.name_to_id(mjtObj::mjOBJ_KEY, "home") {
            Some(k) => model.key_qpos()[k * n..(k + 1) * n].to_vec(),
            None => model.qpos0().to_vec(),
        };
        // The end effector: from the last joint's body down while the chain does not branch.
        let mut ee = body(n - 1);
        loop {
            let children: Vec<usize> =
                (1..m.nbody as usize).filter(|&c| model.body_parentid()[c] as usize == ee).collect();
            match children.as_slice() {
                [one] => ee = *one,
                _ => break,
            }
        }
        Ok(Self {
            names: (0..n)
                .map(|j| {
                    model.id_to_name(mjtObj::mjOBJ_JOINT, j).map_or_else(|| format!("#{j}"), str::to_string)
                })
                .collect(),
            qpos: (0..n).map(|j| model.jnt_qposadr()[j] as usize).collect(),
            dof: (0..n).map(|j| model.jnt_dofadr()[j] as usize).collect(),
            actuator,
            gear,
            torque_limit,
            range,
            home,
            end_effector: ee,
            end_effector_name: model
                .id_to_name(mjtObj::mjOBJ_BODY, ee)
                .map_or_else(|| format!("#{ee}"), str::to_string),
        })
    }
}

/// Adds a payload of `kg` at the centre of mass of the arm's end-effector body: its mass grows
/// by `kg`, its centre of mass and inertia tensor about it stay (a point mass at the centre of
/// mass), as `plant.payload` does on the two-link arm's link 2.
///
/// A massless end-effector body (a flange frame with no `<inertial>` and no geom, as robosuite's
/// iiwa and UR5e have) has no centre of mass: MuJoCo's compiler leaves its inertial frame at
/// the body's own offset from its parent, a point that carries nothing while the body is
/// massless. The payload then goes at the body's origin, the flange: its inertial frame is
/// moved there, with a zero inertia tensor, whatever `kg` — moving the frame of a body that
/// weighs nothing changes no dynamics, and every model of the arm (the plant's, the nominal
/// model, `dmekf`'s m̂ and each `imm` mode, which change `body_mass` alone, a plug-in's) then
/// puts a payload at the same point.
pub fn add_end_effector_payload(model: &mut MjModel, arm: &JointArm, kg: f64) {
    add_body_payload(model, arm.end_effector, kg);
}

/// [`add_end_effector_payload`] on body `b`.
fn add_body_payload(model: &mut MjModel, b: usize, kg: f64) {
    if model.body_mass()[b] == 0.0 {
        model.body_ipos_mut()[b] = [0.0; 3];
        model.body_iquat_mut()[b] = [1.0, 0.0, 0.0, 0.0];
        model.body_inertia_mut()[b] = [0.0; 3];
    }
    model.body_mass_mut()[b] += kg;
}

/// The nominal model a plug-in's init message describes (docs/plugin-protocol.md): the MJCF
/// text `mjcf` compiled, with `payload` kg added at body `end_effector` as
/// [`add_end_effector_payload`] adds it.
///
/// # Errors
/// [`Error::Model`] (source `nominal`) when the text does not compile or has no such body, or
/// the payload is not a finite number ≥ 0.
pub fn nominal_from_mjcf(mjcf: &str, end_effector: &str, payload: f64) -> Result<MjModel> {
    let bad = |message: String| Error::Model { source_name: "nominal".into(), message };
    if end_effector.contains('\0') {
        return Err(bad("the end-effector name holds a NUL byte".into()));
    }
    let mut model = MjModel::from_xml_string(mjcf).map_err(|e| bad(e.to_string().trim().to_string()))?;
    let Some(ee) = model.name_to_id(mjtObj::mjOBJ_BODY, end_effector) else {
        return Err(bad(format!("has no body `{end_effector}` (the end effector)")));
    };
    if !(payload.is_finite() && payload >= 0.0) {
        return Err(bad(format!("payload {payload} kg: must be a finite number >= 0")));
    }
    add_body_payload(&mut model, ee, payload);
    Ok(model)
}

/// The true plant of an arm with n joints on its own `MjData`.
#[derive(Debug)]
pub struct JointPlant {
    data: MjData<Box<MjModel>>,
    arm: JointArm,
    substeps: usize,
}

impl JointPlant {
    /// The plant of `model` (already configured: payload, timestep) whose arm is `arm`,
    /// stepping `substeps` model steps per control period.
    ///
    /// # Errors
    /// [`Error::Model`] when MuJoCo cannot allocate the data.
    pub fn new(model: MjModel, arm: JointArm, substeps: usize) -> Result<Self> {
        let data = MjData::try_new(Box::new(model))
            .map_err(|e| Error::Model { source_name: "plant".into(), message: e.to_string() })?;
        Ok(Self { data, arm, substeps })
    }

    /// The arm.
    pub fn arm(&self) -> &JointArm {
        &self.arm
    }

    /// Resets the data and sets (q, q̇) = `x` (2n entries), then `mj_forward`.
    pub fn set_state(&mut self, x: &[f64]) {
        self.data.reset();
        self.write_state(x);
    }

    fn write_state(&mut self, x: &[f64]) {
        let n = self.arm.joints();
        for k in 0..n {
            self.data.qpos_mut()[self.arm.qpos[k]] = x[k];
            self.data.qvel_mut()[self.arm.dof[k]] = x[n + k];
        }
        self.data.forward();
    }

    /// One control period: torque `u` (ctrl = u / gear; MuJoCo clamps it to `ctrlrange`) and
    /// the load torque `d` (`qfrc_applied`) held over `substeps` model steps.
    pub fn step_period(&mut self, u: &[f64], d: &[f64]) {
        for k in 0..self.arm.joints() {
            self.data.ctrl_mut()[self.arm.actuator[k]] = u[k] / self.arm.gear[k];
            self.data.qfrc_applied_mut()[self.arm.dof[k]] = d[k];
        }
        for _ in 0..self.substeps {
            self.data.step();
        }
    }

    /// Adds `w` (2n entries) to (q, q̇), then `mj_forward`.
    pub fn perturb(&mut self, w: &[f64]) {
        let n = self.arm.joints();
        for k in 0..n {
            self.data.qpos_mut()[self.arm.qpos[k]] += w[k];
            self.data.qvel_mut()[self.arm.dof[k]] += w[n + k];
        }
        self.data.forward();
    }

    /// Writes (q, q̇) into `x` (2n entries).
    pub fn state_into(&self, x: &mut [f64]) {
        let n = self.arm.joints();
        for k in 0..n {
            x[k] = self.data.qpos()[self.arm.qpos[k]];
            x[n + k] = self.data.qvel()[self.arm.dof[k]];
        }
    }

    /// Writes the joint torque the motors applied at the current state into `out` (n entries,
    /// N·m): MuJoCo's `qfrc_actuator` from the last `mj_forward`, the command clamped to the
    /// motor's `ctrlrange` × gear.
    pub fn applied_torque_into(&self, out: &mut [f64]) {
        for (o, &dof) in out.iter_mut().zip(&self.arm.dof) {
            *o = self.data.qfrc_actuator()[dof];
        }
    }

    /// The true mass of the arm's end-effector body, kg (the model's, its payload included).
    pub fn end_effector_mass(&self) -> f64 {
        self.data.model().body_mass()[self.arm.end_effector]
    }

    /// Whether MuJoCo flagged the state as bad (it then resets the data itself).
    pub fn unstable(&self) -> bool {
        let w = self.data.warning();
        [mjtWarning::mjWARN_BADQPOS, mjtWarning::mjWARN_BADQVEL, mjtWarning::mjWARN_BADQACC]
            .iter()
            .any(|k| w[*k as usize].number != 0)
    }
}
