//! The dynamics terms of the paper's eq. (26) for an arm with n hinge joints, from MuJoCo alone
//! (docs/loop.md, "The controller from MuJoCo alone"):
//!
//! ```text
//! D(q) x            mj_mulM at q
//! G(q)              qfrc_bias at (q, 0)
//! c(q, v) = C(q, v) v = qfrc_bias(q, v) − G(q)
//! C(q, a) b = |a| |b| · ¼ [c(q, â + b̂) − c(q, â − b̂)],   â = a / |a|, b̂ = b / |b|
//! ```
//!
//! The last line is the polarization identity of the quadratic form c(q, ·): the Christoffel
//! C(q, v) = Σ_k Γ_ijk v_k has Γ_ijk symmetric in j and k, so C(q, a) b = C(q, b) a is a
//! symmetric bilinear form and c(q, v) its quadratic form (G cancels in the difference). The
//! velocity passes that give c run with gravity switched off in the evaluator's copy of the
//! model, so `qfrc_bias` is c itself: the same quantity, without the round-off of G
//! (≈1e-16 |G| per pass, times |a| |b| / 2 after polarization; measured on Table I at 200
//! states: 2.3e-14 N·m subtracting G, 2.2e-15 with gravity off).
//! Scaling a and b to unit norm first and multiplying back keeps the difference from cancelling
//! when |b| ≪ |a| (the controller's ζ̇ ≪ q̂̇ near the reference); a = 0 or b = 0 gives exactly 0.
//!
//! The evaluator owns a copy of the model and its own scratch `MjData`; it never touches a
//! plant's data. It runs the position stage of `mj_forward` (`mj_fwdPosition`) once per
//! configuration and the velocity stage (`mj_fwdVelocity`) once per velocity: those two stages
//! compute everything read here (the mass matrix, `qfrc_bias`, `qfrc_passive`); the actuation,
//! acceleration and constraint stages of `mj_forward` do not enter them and are not run.
//! Nothing is allocated after [`MujocoDynamics::new`].

use super::mujoco::object_name;
use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtDisableBit, mjtJoint};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::DVector;

/// MuJoCo's D(q), C(q, a) b, G(q) and passive force at one configuration of an arm whose
/// joints are all hinges (n = nq = nv), on its own scratch data.
#[derive(Debug)]
pub struct MujocoDynamics {
    /// The scratch data, with its own copy of the model.
    data: MjData<Box<MjModel>>,
    /// G(q) at the configuration of the last [`Self::at`], N·m.
    gravity: DVector<f64>,
    /// `qfrc_passive` at the state of the last [`Self::at`], N·m.
    passive: DVector<f64>,
    /// The velocity written to the scratch data for one velocity pass, rad/s.
    velocity: DVector<f64>,
    /// `qfrc_bias` of the first of two velocity passes, N·m.
    first: DVector<f64>,
}

impl MujocoDynamics {
    /// An evaluator for `model`, with its own copy of the model and its own `MjData`, at the
    /// model's `qpos0` at rest.
    ///
    /// # Errors
    /// One line naming the joint when the model has a joint that is not a hinge, or saying so
    /// when it has no joints.
    pub fn new(model: &MjModel) -> Result<Self, String> {
        let m = model.ffi();
        if m.njnt == 0 {
            return Err("has no joints; the controller needs an arm of hinge joints".into());
        }
        for (j, kind) in model.jnt_type().iter().enumerate() {
            if *kind != mjtJoint::mjJNT_HINGE {
                return Err(format!(
                    "joint {}: is a {kind:?}, not a hinge; the controller needs an arm of hinge joints",
                    object_name(model, mjtObj::mjOBJ_JOINT, j)
                ));
            }
        }
        // Hinges only: one qpos and one dof per joint.
        let n = m.nv as usize;
        let data = MjData::try_new(Box::new(model.clone()))
            .map_err(|e| format!("MuJoCo could not allocate the controller's data: {e}"))?;
        let zeros = || DVector::zeros(n);
        let mut out = Self { data, gravity: zeros(), passive: zeros(), velocity: zeros(), first: zeros() };
        let q0: Vec<f64> = model.qpos0().to_vec();
        out.at(&q0, &vec![0.0; n]);
        Ok(out)
    }

    /// The number of joints n (= nq = nv).
    pub fn joints(&self) -> usize {
        self.gravity.len()
    }

    /// Moves the evaluator to the configuration `q` (rad) and velocity `v` (rad/s): runs the
    /// position stage at `q`, then G(q) = `qfrc_bias` at zero velocity and the passive force
    /// `qfrc_passive` at (q, v). Every other method evaluates at this `q`.
    ///
    /// # Panics
    /// If `q` or `v` does not have n entries.
    pub fn at(&mut self, q: &[f64], v: &[f64]) {
        let n = self.joints();
        assert!(q.len() == n && v.len() == n, "state: one position and one velocity per joint");
        self.data.qpos_mut().copy_from_slice(q);
        self.data.qvel_mut().fill(0.0);
        self.data.fwd_position();
        self.data.fwd_velocity();
        self.gravity.copy_from_slice(self.data.qfrc_bias());
        self.data.qvel_mut().copy_from_slice(v);
        self.data.fwd_velocity();
        self.passive.copy_from_slice(self.data.qfrc_passive());
    }

    /// G(q), N·m: `qfrc_bias` at zero velocity (gravity, and nothing else at rest).
    pub fn gravity(&self) -> &[f64] {
        self.gravity.as_slice()
    }

    /// MuJoCo's passive force `qfrc_passive` at (q, v), N·m: joint springs and dampers,
    /// gravity compensation and fluid forces, with MuJoCo's sign (a damper gives −b v).
    pub fn passive(&self) -> &[f64] {
        self.passive.as_slice()
    }

    /// `out` = D(q) x, kg·m² × rad/s² (`mj_mulM`; D includes the joints' armature).
    ///
    /// # Panics
    /// If `x` or `out` does not have n entries.
    pub fn mul_mass(&self, x: &[f64], out: &mut [f64]) {
        let n = self.joints();
        assert!(x.len() == n && out.len() == n, "mass product: one entry per joint");
        let m = self.data.model().ffi();
        #[allow(unsafe_code)]
        // SAFETY: `m` is the model `self.data` was made for, the position stage has filled
        // its mass matrix, and `x` and `out` are distinct slices of nv entries each.
        unsafe {
            mujoco_rs::mujoco_c::mj_mulM(m, self.data.ffi(), out.as_mut_ptr(), x.as_ptr());
        }
    }

    /// `out` = the dense mass matrix D(q), row-major n × n (`mj_fullM`).
    ///
    /// # Panics
    /// If `out` does not have n² entries.
    pub fn full_mass(&self, out: &mut [f64]) {
        let n = self.joints();
        assert_eq!(out.len(), n * n, "mass matrix: n × n entries");
        // The size is checked above, so the wrapper cannot refuse it.
        let _ = self.data.full_m(out);
    }

    /// `out` = c(q, v) = C(q, v) v = `qfrc_bias`(q, v) − G(q), N·m (one velocity pass, with
    /// gravity switched off in the evaluator's copy of the model, so G is absent rather than
    /// subtracted and leaves no round-off).
    ///
    /// # Panics
    /// If `v` or `out` does not have n entries.
    pub fn velocity_product(&mut self, v: &[f64], out: &mut [f64]) {
        let n = self.joints();
        assert!(v.len() == n && out.len() == n, "velocity product: one entry per joint");
        velocity_pass(&mut self.data, v);
        out.copy_from_slice(self.data.qfrc_bias());
    }

    /// `out` = C(q, a) b, N·m, by polarization with a and b scaled to unit norm:
    /// `|a| |b| · ¼ [c(q, â + b̂) − c(q, â − b̂)]` (two velocity passes,
    /// [`Self::velocity_product`]). Exactly 0 when a = 0 or b = 0.
    ///
    /// # Panics
    /// If `a`, `b` or `out` does not have n entries.
    pub fn coriolis(&mut self, a: &[f64], b: &[f64], out: &mut [f64]) {
        let n = self.joints();
        assert!(a.len() == n && b.len() == n && out.len() == n, "Coriolis product: one entry per joint");
        let norm = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (na, nb) = (norm(a), norm(b));
        if na == 0.0 || nb == 0.0 {
            out.fill(0.0);
            return;
        }
        for ((w, x), y) in self.velocity.iter_mut().zip(a).zip(b) {
            *w = x / na + y / nb;
        }
        velocity_pass(&mut self.data, self.velocity.as_slice());
        self.first.copy_from_slice(self.data.qfrc_bias());
        for ((w, x), y) in self.velocity.iter_mut().zip(a).zip(b) {
            *w = x / na - y / nb;
        }
        velocity_pass(&mut self.data, self.velocity.as_slice());
        let scale = 0.25 * na * nb;
        for ((o, p), m) in out.iter_mut().zip(self.first.iter()).zip(self.data.qfrc_bias()) {
            *o = scale * (p - m);
        }
    }
}

/// The velocity stage at (q, v) with gravity switched off in the evaluator's copy of the model,
/// so `qfrc_bias` is c(q, v) = `qfrc_bias`(q, v) − G(q) itself: the same quantity as the
/// difference, without the round-off of G (≈1e-16 × |G| per entry, times |a| |b| / 2 in the
/// polarization) that the difference would leave behind. The model's flags are restored after
/// the pass.
fn velocity_pass(data: &mut MjData<Box<MjModel>>, v: &[f64]) {
    let flags = data.model().opt().disableflags;
    data.model_opt_mut().disableflags = flags | mjtDisableBit::mjDSBL_GRAVITY as i32;
    data.qvel_mut().copy_from_slice(v);
    data.fwd_velocity();
    data.model_opt_mut().disableflags = flags;
}
