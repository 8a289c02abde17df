//! The frame conventions of the two-link analytic model, read from a loaded MuJoCo model, and
//! the model's parameters in the analytic model's terms. `check` reports a broken convention as
//! its `conventions` case; `run`, `sweep` and `suite` refuse such a model, since the estimators
//! and the controller use the analytic model, which holds only in these frames.
//!
//! The conventions a model must follow (the analytic model assumes them):
//! - **hinge axes**: both joints are hinges whose axes are (0, −1, 0) in the world at q = 0, so
//!   the arm moves in the x–z plane and a positive angle lifts it against gravity;
//! - **gravity**: (0, 0, −g) with the analytic model's g (9.81 m/s²);
//! - **zero angle = horizontal**: the link bodies are not rotated against the world (link 1) or
//!   link 1 (link 2), and the joints have no reference offset (`ref`), so q = 0 is the arm
//!   stretched out along +x;
//! - **joints at the body origins**: each joint sits at its body's origin;
//! - **link 2 at (l1, 0, 0)** in link 1's frame;
//! - **centre of mass on the link's x axis**: at (l_ci, 0, 0) in the body frame, with the hinge
//!   axis (body y) a principal axis of the link's inertia (the analytic I_i is the inertia about
//!   it);
//! - **two massive bodies**: only the two links carry mass.
//!
//! Each broken convention is one message that starts with the convention's name.

use super::mujoco::{TorqueSource, body_rotation, joint_axis_world, object_name, torque_sources};
use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtDyn};
use mujoco_rs::prelude::MjModel;
use nalgebra::{Matrix3, Vector3};

/// The physical parameters read from a loaded MuJoCo model (after any overrides), in the
/// analytic model's terms, plus what the analytic model lacks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelParams {
    /// Link masses, kg.
    pub m: [f64; 2],
    /// Link inertias about the COM and the hinge axis (body y), kg·m².
    pub inertia: [f64; 2],
    /// COM distances along the link (body x), m.
    pub lc: [f64; 2],
    /// Link 2's body position along link 1's x axis, m.
    pub l1: f64,
    /// Joint viscous damping, N·m·s/rad.
    pub damping: [f64; 2],
    /// Joint armature, kg·m².
    pub armature: [f64; 2],
    /// Joint dry friction (frictionloss), N·m.
    pub frictionloss: [f64; 2],
    /// Gravity vector, m/s².
    pub gravity: [f64; 3],
}

impl ModelParams {
    /// The parameters of the analytic arm `p` in these terms (no dry friction): what the analytic
    /// plant starts from, as a model file would.
    pub fn of_arm(p: &crate::arm::ArmParams) -> Self {
        Self {
            m: [p.m1, p.m2],
            inertia: [p.i1, p.i2],
            lc: [p.lc1, p.lc2],
            l1: p.l1,
            damping: p.damping,
            armature: p.armature,
            frictionloss: [0.0; 2],
            gravity: [0.0, 0.0, -p.g],
        }
    }

    /// The parameters of an extracted arm ([`super::ArmExtract`]) in these terms, with the
    /// model's gravity vector.
    pub fn of_extract(e: &super::ArmExtract, model: &MjModel) -> Self {
        let p = &e.params;
        Self {
            m: [p.m1, p.m2],
            inertia: [p.i1, p.i2],
            lc: [p.lc1, p.lc2],
            l1: p.l1,
            damping: p.damping,
            armature: p.armature,
            frictionloss: e.frictionloss,
            gravity: model.opt().gravity,
        }
    }

    /// Reads the parameters of a model that passed the shape validation (two hinges in a chain).
    pub fn read(model: &MjModel) -> Self {
        let b = [model.jnt_bodyid()[0] as usize, model.jnt_bodyid()[1] as usize];
        let i_yy = |body: usize| inertia_in_body(model, body)[(1, 1)];
        let dof = |v: &[f64]| [v[0], v[1]];
        Self {
            m: [model.body_mass()[b[0]], model.body_mass()[b[1]]],
            inertia: [i_yy(b[0]), i_yy(b[1])],
            lc: [model.body_ipos()[b[0]][0], model.body_ipos()[b[1]][0]],
            l1: model.body_pos()[b[1]][0],
            damping: dof(model.dof_damping()),
            armature: dof(model.dof_armature()),
            frictionloss: dof(model.dof_frictionloss()),
            gravity: model.opt().gravity,
        }
    }
}

/// A body's inertia tensor about its COM in the body frame, kg·m².
pub(crate) fn inertia_in_body(model: &MjModel, body: usize) -> Matrix3<f64> {
    let [w, x, y, z] = model.body_iquat()[body];
    let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let rm = r.to_rotation_matrix().into_inner();
    let d = Matrix3::from_diagonal(&Vector3::from(model.body_inertia()[body]));
    rm * d * rm.transpose()
}

/// The conventions of the module docs that `model` breaks, one message each (empty: all kept).
/// `g` is the analytic model's gravity, m/s².
pub fn conventions(model: &MjModel, g: f64) -> Vec<String> {
    let mut broken = Vec::new();
    let joint = |j: usize| object_name(model, mjtObj::mjOBJ_JOINT, j);
    let body_name = |b: usize| object_name(model, mjtObj::mjOBJ_BODY, b);
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
    for j in 0..2 {
        let a = joint_axis_world(model, j);
        if !(near(a[0], 0.0) && near(a[1], -1.0) && near(a[2], 0.0)) {
            broken.push(format!(
                "hinge axes: joint {} turns about ({:.4}, {:.4}, {:.4}) in the world, not (0, -1, 0)",
                joint(j),
                a[0],
                a[1],
                a[2]
            ));
        }
        if model.jnt_pos()[j].iter().any(|v| !near(*v, 0.0)) {
            let p = model.jnt_pos()[j];
            broken.push(format!(
                "joints at the body origins: joint {} sits at ({}, {}, {}) in its body frame, not (0, 0, 0)",
                joint(j),
                p[0],
                p[1],
                p[2]
            ));
        }
        if !near(model.qpos0()[j], 0.0) {
            broken.push(format!(
                "zero angle = horizontal: joint {} has a reference angle (ref) of {} rad",
                joint(j),
                model.qpos0()[j]
            ));
        }
    }
    let gr = model.opt().gravity;
    if !(near(gr[0], 0.0) && near(gr[1], 0.0) && near(gr[2], -g)) {
        broken.push(format!(
            "gravity: the model's gravity is ({}, {}, {}), not (0, 0, -{g})",
            gr[0], gr[1], gr[2]
        ));
    }
    let b = [model.jnt_bodyid()[0] as usize, model.jnt_bodyid()[1] as usize];
    for (i, body) in b.into_iter().enumerate() {
        let rot = if i == 0 {
            body_rotation(model, body)
        } else {
            body_rotation(model, body) / body_rotation(model, b[0])
        };
        if rot.angle() > 1e-9 {
            let axis = rot.axis().map_or([0.0; 3], |a| [a[0], a[1], a[2]]);
            broken.push(format!(
                "zero angle = horizontal: body {} is rotated by {:.4} rad about ({:.3}, {:.3}, {:.3}) against {}",
                body_name(body),
                rot.angle(),
                axis[0],
                axis[1],
                axis[2],
                if i == 0 { "the world".to_string() } else { body_name(b[0]) }
            ));
        }
        let c = model.body_ipos()[body];
        if !(near(c[1], 0.0) && near(c[2], 0.0)) {
            broken.push(format!(
                "centre of mass on the link's x axis: body {} has its centre of mass at ({}, {}, {})",
                body_name(body),
                c[0],
                c[1],
                c[2]
            ));
        }
        let inertia = inertia_in_body(model, body);
        let scale = inertia.amax().max(1e-12);
        if inertia[(0, 1)].abs().max(inertia[(1, 2)].abs()) > 1e-9 * scale {
            broken.push(format!(
                "centre of mass on the link's x axis: the hinge axis (body y) is not a principal axis of body {}'s inertia (products of inertia {:.3e}, {:.3e} kg m^2)",
                body_name(body),
                inertia[(0, 1)],
                inertia[(1, 2)]
            ));
        }
    }
    let p = model.body_pos()[b[1]];
    if !(near(p[1], 0.0) && near(p[2], 0.0)) || p[0] <= 0.0 {
        broken.push(format!(
            "link 2 at (l1, 0, 0): body {} sits at ({}, {}, {}) in {}'s frame",
            body_name(b[1]),
            p[0],
            p[1],
            p[2],
            body_name(b[0])
        ));
    }
    for (body, m) in model.body_mass().iter().enumerate().skip(1) {
        if !b.contains(&body) && *m > 0.0 {
            broken.push(format!(
                "two massive bodies: body {} carries {m} kg, which the two-link analytic model does not have",
                body_name(body)
            ));
        }
    }
    broken
}

/// What `model` has that the analytic model lacks, one note each (for `check`'s report; the
/// numbers show the effect): dry friction, joint limits and springs, and of the actuators'
/// torque sources (read once, by `plant::mujoco::torque_sources`, for the default actuator
/// policy too) those an `as-modelled` plant keeps: activation dynamics, force and control
/// limits.
pub fn unmodelled(model: &MjModel) -> Vec<String> {
    unmodelled_for(model, &super::JointChoice::Auto)
}

/// [`unmodelled`] with the arm's joints chosen by `choice` (`plant.joints`).
pub fn unmodelled_for(model: &MjModel, choice: &super::JointChoice) -> Vec<String> {
    let mut notes = Vec::new();
    let Ok(arm) = super::mujoco::ArmMap::of(model, choice) else { return notes };
    for (j, dof) in arm.joint.into_iter().zip(arm.dof) {
        let joint = object_name(model, mjtObj::mjOBJ_JOINT, j);
        if model.dof_frictionloss()[dof] > 0.0 {
            notes.push(format!(
                "joint {joint}: dry friction {} N m (frictionloss)",
                model.dof_frictionloss()[dof]
            ));
        }
        if model.jnt_limited()[j] {
            let r = model.jnt_range()[j];
            notes.push(format!("joint {joint}: limits [{}, {}] rad", r[0], r[1]));
        }
        if model.jnt_stiffness()[j] != 0.0 {
            notes.push(format!("joint {joint}: spring stiffness {} N m/rad", model.jnt_stiffness()[j]));
        }
    }
    for i in arm.actuators() {
        let act = object_name(model, mjtObj::mjOBJ_ACTUATOR, i);
        let sources = torque_sources(model, i);
        for s in &sources {
            if let TorqueSource::Activation(d, time_constant) = s
                && *d != mjtDyn::mjDYN_NONE
            {
                notes.push(format!(
                    "actuator {act}: activation dynamics {d:?}, time constant {time_constant} s (the random states take the activation at its steady state; the open-loop path has the lag)"
                ));
            }
        }
        for s in &sources {
            if let TorqueSource::ForceLimit(r) = s {
                notes.push(format!("actuator {act}: force limited to [{}, {}] N m", r[0], r[1]));
            }
        }
        for s in &sources {
            if let TorqueSource::CtrlLimit(r) = s {
                notes.push(format!("actuator {act}: control limited to [{}, {}]", r[0], r[1]));
            }
        }
    }
    notes
}
