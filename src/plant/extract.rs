//! The planar two-link model of any MJCF arm: reads the compiled `mjModel` (at the drawn pose,
//! qpos = qpos0, after `mj_kinematics`) and returns the analytic model's parameter set
//! ([`ArmParams`]) with what it cannot hold (dry friction) beside it, whatever frames the file
//! was drawn in (docs/conventions.md).
//!
//! The arm is two hinge joints in a serial chain about parallel axes. Its plane is the one
//! normal to joint 1's axis n (world, at the drawn pose); rotation is positive about n.
//! - **Links.** Link 2 is every body in the subtree of joint 2's body (a welded fingertip
//!   counts); link 1 is every body in the subtree of joint 1's body that is not in link 2.
//!   Bodies fixed to the world (no joint between them and the world) carry no dynamics. Each
//!   link's mass is the sum of its bodies', its centre of mass their mass-weighted mean, and
//!   its inertia I_i the inertia about the axis parallel to n through that centre of mass:
//!   Σ_b nᵀ R_b diag(I_b) R_bᵀ n + m_b |r_b⊥|² (parallel-axis theorem, r_b⊥ the in-plane offset
//!   of body b's centre of mass from the link's). Only that component of the full tensor
//!   matters for planar motion; the others are ignored.
//! - **Geometry.** l1 is the in-plane distance between the two joint anchors; link 1's line at
//!   the drawn pose runs from anchor 1 to anchor 2 and is the reference direction e_x
//!   (e_y = n × e_x). At the drawn pose link 2's line is taken along link 1's (the arm as drawn
//!   is the straight arm, θ2 = 0). Each centre of mass is given relative to its joint's anchor,
//!   along its link line (`lc`) and across it (`lc_perp`, positive along e_y).
//! - **Joint readings.** The state is the model's own qpos: θ_i = s_i (q_i − o_i) with o_i the
//!   joint's qpos0 (its `ref`), s1 = +1 (n is joint 1's own axis) and s2 = +1 when joint 2's
//!   axis points along n, −1 when against it.
//! - **Gravity** projected on the plane: g is its length (0 for a horizontal arm, gravity along
//!   n) and `gravity_angle` its direction from e_x (0 when g = 0).
//! - **Per joint**: armature, damping and dry friction (`frictionloss`) of the joint's dof.
//!
//! Joints outside the subtree of joint 1's body (a target's slide joints) are uncoupled from
//! the arm, listed in [`ArmExtract::uncoupled`] and left to MuJoCo; the arm's state is read at
//! its joints' `jnt_qposadr` / `jnt_dofadr`. What the planar model cannot represent is refused
//! in one line naming why: non-parallel axes, a third joint in the arm's chain, ball or free
//! joints on the arm, a joint between the world and the arm (a moving base), equality
//! constraints, tendons.

use super::mujoco::object_name;
use crate::arm::ArmParams;
use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtJoint, mjtTrn};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{Matrix3, Vector3};

/// The arm's two joints, as `plant.joints` names them or as found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JointChoice {
    /// The one serial chain of two hinges with an actuator on each joint (or, when no two
    /// hinges have actuators, the one serial chain of two hinges).
    Auto,
    /// Joint names, joint 1 (nearer the world) first.
    Named([String; 2]),
}

/// The planar two-link model of an MJCF arm, in the model's own joint readings.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmExtract {
    /// The analytic model's parameters: m, I, l1, lc, lc_perp, g, gravity_angle, offsets,
    /// signs, armature and damping (l2, for drawing only, is twice link 2's centre-of-mass
    /// distance).
    pub params: ArmParams,
    /// Dry friction per joint (MuJoCo's `frictionloss`), N·m: not in the analytic model.
    pub frictionloss: [f64; 2],
    /// The arm's joint ids, joint 1 first.
    pub joints: [usize; 2],
    /// The arm's joint names (`#id` when unnamed), as `object_name` writes them.
    pub joint_names: [String; 2],
    /// Each arm joint's address in `qpos`.
    pub qpos_adr: [usize; 2],
    /// Each arm joint's address in `qvel` (its dof).
    pub dof_adr: [usize; 2],
    /// The actuators acting on each arm joint (transmission `joint`), in model order.
    pub actuators: [Vec<usize>; 2],
    /// Joints uncoupled from the arm (in other subtrees of the world), by name: left to MuJoCo.
    pub uncoupled: Vec<String>,
    /// The bodies lumped into each link, by name.
    pub link_bodies: [Vec<String>; 2],
    /// The same bodies by id.
    pub link_body_ids: [Vec<usize>; 2],
    /// The plane's normal n in the world at the drawn pose (joint 1's axis, unit).
    pub normal: [f64; 3],
    /// Link 1's line at the drawn pose in the world (the reference direction e_x, unit, in the
    /// plane).
    pub line: [f64; 3],
}

impl ArmExtract {
    /// Extracts the arm of `model` (see the module docs).
    ///
    /// # Errors
    /// One line naming what cannot be represented or which joints are ambiguous.
    pub fn from_model(model: &MjModel, choice: &JointChoice) -> Result<Self, String> {
        let m = model.ffi();
        if m.neq > 0 {
            return Err(format!(
                "has {} equality constraint(s), which the planar two-link model cannot represent",
                m.neq
            ));
        }
        if m.ntendon > 0 {
            return Err(format!(
                "has {} tendon(s), which the planar two-link model cannot represent",
                m.ntendon
            ));
        }
        let joint_name = |j: usize| object_name(model, mjtObj::mjOBJ_JOINT, j);
        let body_name = |b: usize| object_name(model, mjtObj::mjOBJ_BODY, b);
        let [j1, j2] = choose_joints(model, choice)?;
        let body = |j: usize| model.jnt_bodyid()[j] as usize;
        let (b1, b2) = (body(j1), body(j2));
        for j in [j1, j2] {
            if model.jnt_type()[j] != mjtJoint::mjJNT_HINGE {
                return Err(format!(
                    "joint {}: is a {:?}, not a hinge; the planar two-link arm needs two hinges",
                    joint_name(j),
                    model.jnt_type()[j]
                ));
            }
        }
        if !is_ancestor(model, b1, b2) || b1 == b2 {
            return Err(format!(
                "joints {} and {}: not a serial chain (joint 2's body must be below joint 1's)",
                joint_name(j1),
                joint_name(j2)
            ));
        }
        // Nothing moves between the world and the arm.
        let mut b = model.body_parentid()[b1] as usize;
        while b != 0 {
            if model.body_jntnum()[b] > 0 {
                let j = model.body_jntadr()[b] as usize;
                return Err(format!(
                    "joint {} on body {} moves the arm's base (a {:?} between the world and joint {}): the planar two-link model needs a base fixed to the world",
                    joint_name(j),
                    body_name(b),
                    model.jnt_type()[j],
                    joint_name(j1)
                ));
            }
            b = model.body_parentid()[b] as usize;
        }
        // No other joint in the arm's subtree.
        let mut uncoupled = Vec::new();
        for j in 0..m.njnt as usize {
            if j == j1 || j == j2 {
                continue;
            }
            if is_ancestor(model, b1, body(j)) {
                return Err(format!(
                    "joint {} (a {:?} on body {}): a third joint in the arm's chain, which the planar two-link model cannot represent",
                    joint_name(j),
                    model.jnt_type()[j],
                    body_name(body(j))
                ));
            }
            uncoupled.push(joint_name(j));
        }
        let mut data = MjData::new(model);
        data.reset(); // qpos = qpos0: the drawn pose
        data.kinematics();
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let n = v3(data.xaxis()[j1]).normalize();
        let a2 = v3(data.xaxis()[j2]).normalize();
        if a2.cross(&n).norm() > 1e-9 {
            return Err(format!(
                "joint {}: axis ({:.4}, {:.4}, {:.4}) in the world is not parallel to joint {}'s ({:.4}, {:.4}, {:.4}); a planar arm needs parallel hinge axes",
                joint_name(j2),
                a2[0],
                a2[1],
                a2[2],
                joint_name(j1),
                n[0],
                n[1],
                n[2]
            ));
        }
        let sign2 = if a2.dot(&n) < 0.0 { -1.0 } else { 1.0 };
        let in_plane = |v: Vector3<f64>| v - n * v.dot(&n);
        let (anchor1, anchor2) = (v3(data.xanchor()[j1]), v3(data.xanchor()[j2]));
        let link1 = in_plane(anchor2 - anchor1);
        let l1 = link1.norm();
        if l1.is_nan() || l1 <= 1e-9 {
            return Err(format!(
                "joints {} and {}: their axes coincide (l1 = {l1:e} m); a two-link arm needs link 1 of some length",
                joint_name(j1),
                joint_name(j2)
            ));
        }
        let ex = link1 / l1;
        let ey = n.cross(&ex);
        // Bodies of each link.
        let nbody = m.nbody as usize;
        let in2: Vec<usize> = (1..nbody).filter(|&b| is_ancestor(model, b2, b)).collect();
        let in1: Vec<usize> =
            (1..nbody).filter(|&b| is_ancestor(model, b1, b) && !in2.contains(&b)).collect();
        let lump = |bodies: &[usize], anchor: Vector3<f64>| -> (f64, f64, f64, f64) {
            let mass: f64 = bodies.iter().map(|&b| model.body_mass()[b]).sum();
            let com = if bodies.len() == 1 {
                v3(data.xipos()[bodies[0]])
            } else if mass > 0.0 {
                bodies
                    .iter()
                    .fold(Vector3::zeros(), |acc, &b| acc + v3(data.xipos()[b]) * model.body_mass()[b])
                    / mass
            } else {
                anchor
            };
            let mut inertia = 0.0;
            for &b in bodies {
                let r = data.ximat()[b];
                let rot = Matrix3::new(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]);
                let local = rot.transpose() * n;
                let i = model.body_inertia()[b];
                inertia +=
                    i[0] * local[0] * local[0] + i[1] * local[1] * local[1] + i[2] * local[2] * local[2];
                if bodies.len() > 1 {
                    let off = in_plane(v3(data.xipos()[b]) - com);
                    inertia += model.body_mass()[b] * off.dot(&off);
                }
            }
            let d = in_plane(com - anchor);
            (mass, inertia, d.dot(&ex), d.dot(&ey))
        };
        let (m1, i1, lc1, lc1_perp) = lump(&in1, anchor1);
        let (m2, i2, lc2, lc2_perp) = lump(&in2, anchor2);
        if m2.is_nan() || m2 <= 0.0 {
            return Err(format!("link 2 (body {} and below) has no mass", body_name(b2)));
        }
        let gw = v3(model.opt().gravity);
        let gp = in_plane(gw);
        let (mut g, mut gravity_angle) = (gp.norm(), gp.dot(&ey).atan2(gp.dot(&ex)));
        if g <= 1e-12 * gw.norm() {
            (g, gravity_angle) = (0.0, 0.0);
        }
        let dof = [model.jnt_dofadr()[j1] as usize, model.jnt_dofadr()[j2] as usize];
        let qadr = [model.jnt_qposadr()[j1] as usize, model.jnt_qposadr()[j2] as usize];
        let per_dof = |v: &[f64]| [v[dof[0]], v[dof[1]]];
        let params = ArmParams {
            m1,
            m2,
            i1,
            i2,
            l1,
            l2: 2.0 * lc2.hypot(lc2_perp),
            lc1,
            lc2,
            g,
            damping: per_dof(model.dof_damping()),
            armature: per_dof(model.dof_armature()),
            lc1_perp,
            lc2_perp,
            gravity_angle,
            offset: [model.qpos0()[qadr[0]], model.qpos0()[qadr[1]]],
            sign: [1.0, sign2],
        };
        let mut actuators = [Vec::new(), Vec::new()];
        for (a, (t, id)) in model.actuator_trntype().iter().zip(model.actuator_trnid()).enumerate() {
            if *t == mjtTrn::mjTRN_JOINT {
                for (k, j) in [j1, j2].into_iter().enumerate() {
                    if id[0] as usize == j {
                        actuators[k].push(a);
                    }
                }
            }
        }
        let names = |bodies: &[usize]| bodies.iter().map(|&b| body_name(b)).collect();
        Ok(Self {
            params,
            frictionloss: per_dof(model.dof_frictionloss()),
            joints: [j1, j2],
            joint_names: [joint_name(j1), joint_name(j2)],
            qpos_adr: qadr,
            dof_adr: dof,
            actuators,
            uncoupled,
            link_bodies: [names(&in1), names(&in2)],
            link_body_ids: [in1, in2],
            normal: [n[0], n[1], n[2]],
            line: [ex[0], ex[1], ex[2]],
        })
    }

    /// The extraction's own report, one line each: which joints and bodies make the arm, what is
    /// left to MuJoCo, and what of the model the planar model ignores.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = vec![format!(
            "arm: joints {} (qpos[{}]) and {} (qpos[{}]); link 1 = bodies {}, link 2 = bodies {}",
            self.joint_names[0],
            self.qpos_adr[0],
            self.joint_names[1],
            self.qpos_adr[1],
            self.link_bodies[0].join(", "),
            self.link_bodies[1].join(", ")
        )];
        if !self.uncoupled.is_empty() {
            notes.push(format!(
                "uncoupled from the arm, left to MuJoCo: joints {}",
                self.uncoupled.join(", ")
            ));
        }
        if self.params.sign[1] < 0.0 {
            notes.push(format!(
                "joint {} turns against joint {}'s axis: its sign is -1",
                self.joint_names[1], self.joint_names[0]
            ));
        }
        notes.push(
            "inertia: only the component about the hinge-parallel axis through each link's centre of mass matters for planar motion".into(),
        );
        notes
    }
}

/// True when body `a` is `b` or one of its ancestors.
fn is_ancestor(model: &MjModel, a: usize, mut b: usize) -> bool {
    loop {
        if b == a {
            return true;
        }
        if b == 0 {
            return false;
        }
        b = model.body_parentid()[b] as usize;
    }
}

/// The arm's joints, joint 1 first.
fn choose_joints(model: &MjModel, choice: &JointChoice) -> Result<[usize; 2], String> {
    let njnt = model.ffi().njnt as usize;
    let body = |j: usize| model.jnt_bodyid()[j] as usize;
    if let JointChoice::Named(names) = choice {
        let all = || {
            let listed: Vec<String> = (0..njnt)
                .map(|j| {
                    format!("{} ({:?})", object_name(model, mjtObj::mjOBJ_JOINT, j), model.jnt_type()[j])
                })
                .collect();
            if listed.is_empty() { "none".to_string() } else { listed.join(", ") }
        };
        let mut ids = [0; 2];
        for (k, name) in names.iter().enumerate() {
            ids[k] = model.name_to_id(mjtObj::mjOBJ_JOINT, name).ok_or_else(|| {
                format!("plant.joints: no joint named `{name}`; the file's joints are {}", all())
            })?;
        }
        if ids[0] == ids[1] {
            return Err(format!(
                "plant.joints: names joint `{}` twice; name the arm's two joints (the file's joints are {})",
                names[0],
                all()
            ));
        }
        if is_ancestor(model, body(ids[1]), body(ids[0])) && body(ids[0]) != body(ids[1]) {
            ids.swap(0, 1);
        }
        return Ok(ids);
    }
    let hinges: Vec<usize> = (0..njnt).filter(|&j| model.jnt_type()[j] == mjtJoint::mjJNT_HINGE).collect();
    let actuated: Vec<usize> = hinges
        .iter()
        .copied()
        .filter(|&j| {
            model
                .actuator_trntype()
                .iter()
                .zip(model.actuator_trnid())
                .any(|(t, id)| *t == mjtTrn::mjTRN_JOINT && id[0] as usize == j)
        })
        .collect();
    let chains = |set: &[usize]| -> Vec<[usize; 2]> {
        let mut found = Vec::new();
        for &a in set {
            for &b in set {
                if a != b && body(a) != body(b) && is_ancestor(model, body(a), body(b)) {
                    found.push([a, b]);
                }
            }
        }
        found
    };
    let mut found = chains(&actuated);
    if found.is_empty() {
        found = chains(&hinges);
    }
    let name = |j: usize| object_name(model, mjtObj::mjOBJ_JOINT, j);
    match found.as_slice() {
        [one] => Ok(*one),
        [] => Err(format!(
            "expected two hinge joints in a serial chain (the second on a body below the first), found {} joint(s), {} of them hinges",
            njnt,
            hinges.len()
        )),
        many => Err(format!(
            "{} serial chains of two hinges ({}): name the arm's joints with plant.joints = [\"J1\", \"J2\"]",
            many.len(),
            many.iter().map(|[a, b]| format!("{} and {}", name(*a), name(*b))).collect::<Vec<_>>().join("; ")
        )),
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // values read from the file, compared exactly
mod tests {
    use super::*;
    use nalgebra::{Quaternion, UnitQuaternion};

    fn load(xml: &str) -> MjModel {
        MjModel::from_xml_string(xml).unwrap_or_else(|e| panic!("{e}: {xml}"))
    }

    fn extract(xml: &str) -> Result<ArmExtract, String> {
        ArmExtract::from_model(&load(xml), &JointChoice::Auto)
    }

    /// Every field of two parameter sets, named, so a failure says which one differs.
    fn fields(p: &ArmParams) -> Vec<(&'static str, f64)> {
        vec![
            ("m1", p.m1),
            ("m2", p.m2),
            ("I1", p.i1),
            ("I2", p.i2),
            ("l1", p.l1),
            ("l2", p.l2),
            ("lc1", p.lc1),
            ("lc2", p.lc2),
            ("lc1_perp", p.lc1_perp),
            ("lc2_perp", p.lc2_perp),
            ("g", p.g),
            ("gravity_angle", p.gravity_angle),
            ("offset1", p.offset[0]),
            ("offset2", p.offset[1]),
            ("sign1", p.sign[0]),
            ("sign2", p.sign[1]),
            ("damping1", p.damping[0]),
            ("damping2", p.damping[1]),
            ("armature1", p.armature[0]),
            ("armature2", p.armature[1]),
        ]
    }

    fn assert_close(a: &ArmParams, b: &ArmParams, tol: f64) {
        for ((name, x), (_, y)) in fields(a).into_iter().zip(fields(b)) {
            assert!((x - y).abs() <= tol, "{name}: {x} vs {y} (|diff| {:e} > {tol:e})", (x - y).abs());
        }
    }

    /// The shipped Table I model extracts to Table I exactly, bit for bit (so a run with
    /// `nominal.from_model` on it is the Table I run).
    #[test]
    fn table_i_model_extracts_to_table_i_exactly() {
        let e = extract(crate::plant::BUILTIN_MODEL).unwrap();
        assert_eq!(e.params, ArmParams::table_i());
        assert!(e.params.is_table_form());
        assert_eq!((e.qpos_adr, e.dof_adr, e.actuators.clone()), ([0, 1], [0, 1], [vec![0], vec![1]]));
        assert!(e.uncoupled.is_empty());
    }

    /// One part of a link: its frame (position and rotation in the parent's frame) and its
    /// inertial (centre of mass in its own frame, mass, full tensor about the centre of mass).
    struct Part {
        pos: [f64; 3],
        quat: [f64; 4],
        ipos: [f64; 3],
        mass: f64,
        /// ixx iyy izz ixy ixz iyz
        inertia: [f64; 6],
    }

    fn rot(q: [f64; 4]) -> Matrix3<f64> {
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
            .to_rotation_matrix()
            .into_inner()
    }

    fn tensor(i: [f64; 6]) -> Matrix3<f64> {
        Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2])
    }

    fn list(v: &[f64]) -> String {
        v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(" ")
    }

    fn arm_xml(link2: &str) -> String {
        format!(
            r#"<mujoco><compiler angle="radian" inertiafromgeom="false"/>
            <option gravity="0 0 -9.81"/>
            <worldbody>
              <body name="link1" quat="0.7071067811865476 0.7071067811865476 0 0">
                <joint name="q1" axis="0 0 1"/>
                <inertial pos="0.25 0.01 0.02" mass="1.0" fullinertia="0.2 0.25 0.3 0.01 0.002 0.003"/>
                <body name="link2" pos="0.5 0.03 0.01" quat="0.9238795325112867 0 0 0.3826834323650898">
                  <joint name="q2" axis="0 0 1"/>
                  {link2}
                </body>
              </body>
            </worldbody>
            <actuator><motor joint="q1"/><motor joint="q2"/></actuator></mujoco>"#
        )
    }

    /// The test that stops a narrow extraction: link 2 split into three welded bodies (nested,
    /// each in a rotated frame, each centre of mass off every axis, full tensors) gives the same
    /// planar parameter set as the single body that is their 3-D sum (mass, centre of mass, and
    /// full tensor by the parallel-axis theorem in 3-D, computed here independently), to 1e-12.
    #[test]
    fn link_split_into_welded_bodies_extracts_as_its_single_body_equivalent() {
        let a = Part {
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            ipos: [0.1, 0.02, -0.015],
            mass: 0.4,
            inertia: [0.01, 0.012, 0.011, 0.001, -0.0005, 0.0007],
        };
        let b = Part {
            pos: [0.2, -0.03, 0.01],
            quat: [0.8, 0.0, 0.6, 0.0],
            ipos: [0.05, 0.01, 0.03],
            mass: 0.35,
            inertia: [0.004, 0.005, 0.006, -0.0003, 0.0002, 0.0001],
        };
        let c = Part {
            pos: [0.1, 0.02, -0.04],
            quat: [0.5, 0.5, 0.5, 0.5],
            ipos: [-0.02, 0.04, 0.01],
            mass: 0.25,
            inertia: [0.002, 0.0025, 0.003, 0.0001, 0.0, -0.0002],
        };
        let inertial = |p: &Part| {
            format!(
                r#"<inertial pos="{}" mass="{}" fullinertia="{}"/>"#,
                list(&p.ipos),
                p.mass,
                list(&p.inertia)
            )
        };
        let split = arm_xml(&format!(
            r#"{}<body name="b" pos="{}" quat="{}">{}<body name="c" pos="{}" quat="{}">{}</body></body>"#,
            inertial(&a),
            list(&b.pos),
            list(&b.quat),
            inertial(&b),
            list(&c.pos),
            list(&c.quat),
            inertial(&c)
        ));
        // Each part's frame in link 2's frame: b in link 2, c in b.
        let (rb, tb) = (rot(b.quat), Vector3::from(b.pos));
        let (rc, tc) = (rb * rot(c.quat), tb + rb * Vector3::from(c.pos));
        let parts = [(&a, Matrix3::identity(), Vector3::zeros()), (&b, rb, tb), (&c, rc, tc)];
        let mass: f64 = parts.iter().map(|(p, ..)| p.mass).sum();
        let com =
            parts.iter().fold(Vector3::zeros(), |s, (p, r, t)| s + (t + r * Vector3::from(p.ipos)) * p.mass)
                / mass;
        let mut total = Matrix3::zeros();
        for (p, r, t) in parts {
            let d = t + r * Vector3::from(p.ipos) - com;
            total += r * tensor(p.inertia) * r.transpose()
                + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * p.mass;
        }
        let single = arm_xml(&format!(
            r#"<inertial pos="{}" mass="{mass}" fullinertia="{}"/>"#,
            list(com.as_slice()),
            list(&[total[(0, 0)], total[(1, 1)], total[(2, 2)], total[(0, 1)], total[(0, 2)], total[(1, 2)]])
        ));
        let (s, o) = (extract(&split).unwrap(), extract(&single).unwrap());
        assert_eq!(s.link_bodies[1].len(), 3);
        assert!(s.params.lc2_perp.abs() > 1e-3 && s.params.lc1_perp.abs() > 1e-3);
        assert_close(&s.params, &o.params, 1e-12);
    }

    /// A fixed base body, rotated frames and a centre of mass along the joint axis change
    /// nothing: the extracted set is Table I's (to round-off); joint refs are the offsets.
    #[test]
    fn frames_bases_and_refs_are_read_through() {
        let base = extract(include_str!("../../tests/arms/base.xml")).unwrap();
        assert_close(&base.params, &ArmParams::table_i(), 1e-15);
        let rotated = extract(include_str!("../../tests/arms/rotated.xml")).unwrap();
        assert_close(&rotated.params, &ArmParams::table_i(), 1e-15);
        let r = extract(include_str!("../../tests/arms/joint_ref.xml")).unwrap();
        assert_eq!(r.params.offset, [0.3, -0.2]);
        assert_close(&r.params, &ArmParams { offset: [0.3, -0.2], ..ArmParams::table_i() }, 1e-15);
        let h = extract(include_str!("../../tests/arms/horizontal.xml")).unwrap();
        assert_eq!((h.params.g, h.params.gravity_angle), (0.0, 0.0));
        assert_eq!(h.params.armature, [1.0, 1.0]);
        let t = extract(include_str!("../../tests/arms/tilted.xml")).unwrap();
        assert!((t.params.g - 9.81 * (std::f64::consts::PI / 6.0).cos()).abs() < 1e-12, "{}", t.params.g);
        assert!((t.params.gravity_angle + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    /// A target's slide joints declared before the arm are uncoupled and listed; the arm is
    /// found at its own qpos/qvel addresses.
    #[test]
    fn uncoupled_joints_are_listed_and_the_arm_indexed_by_address() {
        let e = extract(include_str!("../../tests/arms/target.xml")).unwrap();
        assert_eq!((e.qpos_adr, e.dof_adr), ([2, 3], [2, 3]));
        assert_eq!(e.uncoupled, ["`target_x`", "`target_z`"]);
        assert_close(&e.params, &ArmParams::table_i(), 1e-15);
        let all = extract(include_str!("../../tests/arms/all.xml")).unwrap();
        assert_eq!(all.params.sign, [1.0, -1.0]);
        assert_eq!(all.params.offset, [0.1, -0.4]);
        assert_eq!(all.actuators, [vec![1], vec![0]]);
        assert_eq!(all.frictionloss, [0.05, 0.02]);
        assert_eq!(all.link_bodies[1], ["`fore`", "`tip`"]);
    }

    fn two_hinges(joint2: &str, extra: &str) -> String {
        format!(
            r#"<mujoco><worldbody>{extra}<body name="l1"><joint name="a" axis="0 -1 0"/><geom size="0.1"/>
            <body name="l2" pos="0.5 0 0">{joint2}<geom size="0.1"/></body></body></worldbody>
            <actuator><motor joint="a"/><motor joint="b"/></actuator></mujoco>"#
        )
    }

    /// What the planar model cannot hold is refused in one line naming why.
    #[test]
    fn what_cannot_be_represented_is_refused_naming_why() {
        let cases = [
            (two_hinges(r#"<joint name="b" axis="1 0 0"/>"#, ""), "not parallel"),
            (
                two_hinges(
                    r#"<joint name="b" axis="0 -1 0"/><body pos="0.5 0 0"><joint name="c" axis="0 -1 0"/><geom size="0.1"/></body>"#,
                    "",
                ),
                "a third joint in the arm's chain",
            ),
            (
                two_hinges(r#"<joint name="b" axis="0 -1 0"/><joint name="c" type="ball"/>"#, ""),
                "a third joint",
            ),
            (
                r#"<mujoco><worldbody><body><freejoint name="f"/><geom size="0.1"/><body name="l1"><joint name="a" axis="0 -1 0"/><geom size="0.1"/>
                <body name="l2" pos="0.5 0 0"><joint name="b" axis="0 -1 0"/><geom size="0.1"/></body></body></body></worldbody>
                <actuator><motor joint="a"/><motor joint="b"/></actuator></mujoco>"#
                    .to_string(),
                "moves the arm's base",
            ),
            (
                two_hinges(r#"<joint name="b" axis="0 -1 0"/>"#, "")
                    .replace("</worldbody>", "</worldbody><equality><joint joint1=\"a\" joint2=\"b\"/></equality>"),
                "equality constraint",
            ),
            (
                two_hinges(r#"<joint name="b" axis="0 -1 0"/>"#, "").replace(
                    "</worldbody>",
                    "</worldbody><tendon><fixed name=\"t\"><joint joint=\"a\" coef=\"1\"/></fixed></tendon>",
                ),
                "tendon",
            ),
            (two_hinges(r#"<joint name="b" type="slide" axis="1 0 0"/>"#, ""), "expected two hinge joints"),
        ];
        for (xml, why) in cases {
            let e = extract(&xml).expect_err(why);
            assert!(e.contains(why), "{e:?} should say {why:?}");
            assert!(!e.contains('\n'), "{e:?} is not one line");
        }
    }
}
