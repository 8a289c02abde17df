//! MuJoCo as the filters' nominal model (docs/nominal-model.md): the plant's own MJCF file
//! compiled a second time with the nominal parameters, stepped over one control period Ts in
//! **one** MuJoCo step on a scratch `MjData` of its own, with F = ∂x⁺/∂x by forward
//! differences over that step — for the two-link arm ([`MujocoProcess::new`]) and for an arm of
//! n = 1…7 hinge joints ([`MujocoProcess::for_arm`]), with the factory of the filters on it
//! ([`joint_estimator`]).
//!
//! It lives with the plant (it is MuJoCo physics) and implements the estimators'
//! [`Propagate<N>`](crate::estimator::Propagate) for N = 2n, so the dependency points from the
//! plant to the estimators' trait, as the plant's finite-difference bound already does.

use super::mujoco::{ArmMap, Integrator, configure_model, fd_applies, object_name, warning_count};
use super::{JointChoice, PlantOverrides};
use crate::estimator::{
    ArekfConfig, ArekfRule, EkfRule, Estimator, HuberConfig, HuberRule, IaeConfig, IaeRule, JointRaw,
    JointTruth, Kalman, KalmanCore, MAX_JOINTS, MeasureMode, Propagate, SageHusaConfig, SageHusaRule,
    StfConfig, StfRule, Tuning, UkfConfig, UkfRule, VbakfConfig, VbakfRule, VbrConfig, VbrRule,
};
use crate::math::{Mat4, State, Vec2};
use crate::{Error, Result};
use mujoco_rs::mujoco_c::{
    _mjtObjBase as mjtObj, mjtBias, mjtDisableBit, mjtDyn, mjtGain, mjtJoint, mjtState, mjtTrn,
};
use mujoco_rs::prelude::{MjData, MjModel, MjtStage};
use nalgebra::{SMatrix, SVector};
use std::cell::RefCell;

mod augmented;
pub use augmented::{
    JOINT_AUGMENTED, JointAugmentedEkf, JointAugmentedTuning, JointImm, MujocoAugmented,
    joint_augmented_estimator, joint_imm,
};

/// The forward-difference step of the nominal model's Jacobian, in the state's own units
/// (rad, rad/s): ε = 1e-6, as the MuJoCo MPC estimators use.
pub const NOMINAL_FD_EPSILON: f64 = 1e-6;

/// What a step reads of the data and the reset restores: MuJoCo's whole integration state
/// (time, qpos, qvel, act, warm start, ctrl, applied forces, equality flags, mocap, user data,
/// plugin state) except the actuator history, which a model the nominal model accepts has
/// none (no delays) and whose `mj_setState` path would copy the buffer on the heap.
const RESET_SPEC: u32 = mjtState::mjSTATE_INTEGRATION as u32 & !(mjtState::mjSTATE_HISTORY as u32);

/// How the torque enters: through one actuator per joint (ctrl = u / gear), or, with the
/// model's actuation disabled (`plant.actuators = "bypass"`), as `qfrc_applied`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drive {
    /// The actuator of each joint, joint 1 first.
    actuator: [usize; MAX_JOINTS],
    /// Its gear (the first entry; the others are 0).
    gear: [f64; MAX_JOINTS],
}

/// The scratch data one propagation steps, where the arm's n joints are in it, and the data's
/// integration state just after `mj_resetData` (what every step starts from).
#[derive(Debug, Clone)]
struct Scratch {
    data: MjData<Box<MjModel>>,
    /// The number of joints n.
    n: usize,
    /// `qpos` addresses, joint 1 first.
    qpos: [usize; MAX_JOINTS],
    /// `qvel` (dof) addresses.
    dof: [usize; MAX_JOINTS],
    /// The actuators, or None when the torques enter as applied forces.
    drive: Option<Drive>,
    initial: Box<[f64]>,
    /// The model's integrator (Euler or implicitfast), for a step that skips the position stage.
    integrator: Integrator,
}

impl Scratch {
    /// A scratch data for `model` (already configured), reset, with its initial state.
    fn new(
        model: MjModel,
        n: usize,
        qpos: [usize; MAX_JOINTS],
        dof: [usize; MAX_JOINTS],
        drive: Option<Drive>,
    ) -> Self {
        let integrator = Integrator::from_mujoco(model.opt().integrator).unwrap_or(Integrator::Euler);
        let mut data = MjData::new(Box::new(model));
        data.set_const();
        data.reset();
        let initial = data.state(RESET_SPEC);
        Self { data, n, qpos, dof, drive, initial, integrator }
    }

    /// One MuJoCo step from a reset data at (q, q̇) = `x` (N = 2n entries) with the torque `u`
    /// (n entries) written as the plant writes it (ctrl = u / gear, or `qfrc_applied` when
    /// actuation is bypassed): x⁺, or None when MuJoCo could not integrate the state (it
    /// counted a bad-state warning). The caller has checked N = 2n and u's length.
    ///
    /// The reset writes back the integration state `mj_resetData` leaves ([`RESET_SPEC`]:
    /// time 0, zero warm start, activations, controls and applied forces) with `mj_setState`;
    /// the warning counters stay 0 because a failed step resets the data fully. That is what
    /// `mj_resetData` does for everything a step reads, without its memset of the whole arena
    /// (95% of a propagation's instructions when it was used: docs/nominal-model.md).
    #[inline]
    fn step<const N: usize>(&mut self, x: &SVector<f64, N>, u: &[f64]) -> Option<SVector<f64, N>> {
        self.step_from::<N>(x, u, false)
    }

    /// [`Self::step`]; with `same_positions`, the caller promises that the data's last
    /// position stage was computed at `x`'s positions (a step from a state with the same q
    /// came just before), and the step skips it: `mj_step`'s own sequence — the position and
    /// velocity checks, `mj_forwardSkip` from the velocity stage on, the acceleration check,
    /// the integrator (Euler, or implicit for implicitfast) — which gives the same bits as a
    /// full `mj_step`, because the position stage is a function of q alone (kinematics, mass
    /// matrix and its factor, the constraints' rows). What a forward-difference column of a
    /// velocity costs less than one of a position (docs/nominal-model.md).
    #[inline]
    fn step_from<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
        same_positions: bool,
    ) -> Option<SVector<f64, N>> {
        let n = self.n;
        self.load(x);
        let data = &mut self.data;
        match &self.drive {
            Some(d) => {
                for (k, uk) in u.iter().enumerate().take(n) {
                    data.ctrl_mut()[d.actuator[k]] = uk / d.gear[k];
                    data.qfrc_applied_mut()[self.dof[k]] = 0.0;
                }
            }
            None => {
                for (k, uk) in u.iter().enumerate().take(n) {
                    data.qfrc_applied_mut()[self.dof[k]] = *uk;
                }
            }
        }
        self.finish(same_positions)
    }

    /// The start of a step: the data reset to [`RESET_SPEC`]'s state and (q, q̇) = the first
    /// 2n entries of `x` written; the torques are the caller's to write, then
    /// [`Self::finish`].
    #[inline(always)]
    fn load<const N: usize>(&mut self, x: &SVector<f64, N>) {
        let n = self.n;
        let data = &mut self.data;
        // The length is the model's state size by construction, so this cannot fail.
        let _ = data.set_state(&self.initial, RESET_SPEC);
        for k in 0..n {
            data.qpos_mut()[self.qpos[k]] = x[k];
            data.qvel_mut()[self.dof[k]] = x[n + k];
        }
    }

    /// The rest of a step after [`Self::load`] and the torques: `mj_step` (or its sequence
    /// without the position stage, `same_positions` as [`Self::step_from`]), then the first 2n
    /// entries of x⁺ (zeros after them), or None — the data fully reset — when MuJoCo counted
    /// a bad-state warning.
    #[inline(always)]
    fn finish<const N: usize>(&mut self, same_positions: bool) -> Option<SVector<f64, N>> {
        let n = self.n;
        let data = &mut self.data;
        if same_positions {
            data.check_pos();
            data.check_vel();
            data.forward_skip(MjtStage::mjSTAGE_POS, false);
            data.check_acc();
            match self.integrator {
                Integrator::Euler => data.euler(),
                _ => data.implicit(),
            }
        } else {
            data.step();
        }
        if warning_count(data) != 0 {
            data.reset();
            return None;
        }
        let (q, v) = (data.qpos(), data.qvel());
        let mut out = SVector::<f64, N>::zeros();
        for k in 0..n {
            out[k] = q[self.qpos[k]];
            out[n + k] = v[self.dof[k]];
        }
        Some(out)
    }

    /// x⁺ and F by forward differences: 2n + 1 steps, F's columns written in place. NaN
    /// entries when a step failed.
    #[inline]
    fn propagate<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let nan = || (SVector::repeat(f64::NAN), SMatrix::repeat(f64::NAN));
        let Some(x1) = self.step(x, u) else { return nan() };
        let mut f = SMatrix::<f64, N, N>::zeros();
        // The velocity columns first, while the data's position stage is x's (from the step
        // just taken, and left so by each of them); then the position columns, in full.
        let n = self.n;
        for j in (n..N).chain(0..n) {
            let mut xj = *x;
            xj[j] += NOMINAL_FD_EPSILON;
            // The perturbation as represented, not ε itself: exact in the quotient.
            let dx = xj[j] - x[j];
            let Some(yj) = self.step_from(&xj, u, j >= n) else { return nan() };
            for i in 0..N {
                f[(i, j)] = (yj[i] - x1[i]) / dx;
            }
        }
        (x1, f)
    }
}

/// The MuJoCo nominal process model of an arm with n hinge joints: x⁺ = one `mj_step` of Ts
/// from (q, q̇) with the torque held, F = ∂x⁺/∂x by forward differences of
/// [`NOMINAL_FD_EPSILON`] (2n + 1 steps per propagation, no heap allocation after
/// construction). The two-link arm's is built by [`MujocoProcess::new`] (with the plant's
/// joint choice and overrides), any arm's by [`MujocoProcess::for_arm`].
///
/// Each value owns its scratch `MjData` (a copy of the model with it): the plant's data is
/// never touched, and every step starts from the integration state of a freshly reset data
/// (time, warm start, activations, controls, applied forces), so x⁺ depends on (x, u) alone. [`Propagate::propagate_n`] takes `&self`; the scratch is behind a [`RefCell`]
/// (the value is `Send`, not `Sync`, as an [`Estimator`](crate::estimator::Estimator) must be;
/// the `&mut self` methods reach it without a run-time borrow).
#[derive(Debug, Clone)]
pub struct MujocoProcess {
    scratch: RefCell<Scratch>,
    ts: f64,
    integrator: Integrator,
}

/// Refuses a period that is not a finite positive number and an integrator other than Euler or
/// implicitfast (before any MuJoCo call: RK4 would abort `mjd_transitionFD`).
fn check_period_and_integrator(ts: f64, integrator: Integrator) -> Result<()> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::scenario("ts", format!("{ts} is not allowed: must be > 0 s")));
    }
    if !matches!(integrator, Integrator::Euler | Integrator::Implicitfast) {
        return Err(Error::scenario(
            "nominal.integrator",
            format!(
                "{} is not allowed: the nominal model takes one euler or implicitfast step per period",
                integrator_name(integrator)
            ),
        ));
    }
    Ok(())
}

/// The one-line [`Error::Model`] of the nominal model.
fn model_error(message: String) -> Error {
    Error::Model { source_name: "nominal".into(), message }
}

/// What makes actuator `i` something other than a plain torque source (ctrl × gear is the
/// joint torque): activation dynamics, a gain other than a fixed 1, a bias (a position or
/// velocity servo), actuator damping, a delay; None for a plain one. Control, force and joint
/// actuator-force limits are accepted: they clamp the torque, a function of u alone.
#[allow(clippy::float_cmp)] // a gain of exactly 1 is what "plain" means
fn not_plain(model: &MjModel, i: usize) -> Option<String> {
    let b = &model.actuator_biasprm()[i];
    if model.actuator_biastype()[i] == mjtBias::mjBIAS_AFFINE && (b[1] != 0.0 || b[2] != 0.0) {
        let kind = if b[1] != 0.0 { "a position servo" } else { "a velocity servo" };
        return Some(format!("is {kind} (bias {} {} {})", b[0], b[1], b[2]));
    }
    if model.actuator_biastype()[i] != mjtBias::mjBIAS_NONE && b.iter().any(|v| *v != 0.0) {
        return Some(format!("has a bias (biasprm {} {} {})", b[0], b[1], b[2]));
    }
    if model.actuator_dyntype()[i] != mjtDyn::mjDYN_NONE || model.actuator_actnum()[i] != 0 {
        return Some("has activation dynamics".into());
    }
    if model.actuator_gaintype()[i] != mjtGain::mjGAIN_FIXED || model.actuator_gainprm()[i][0] != 1.0 {
        return Some(format!("has a gain other than a fixed 1 (gainprm {})", model.actuator_gainprm()[i][0]));
    }
    if model.actuator_damping()[i] != 0.0 {
        return Some(format!("has damping {}", model.actuator_damping()[i]));
    }
    if model.actuator_delay()[i] != 0.0 {
        return Some(format!("has a delay of {} s", model.actuator_delay()[i]));
    }
    let gear = &model.actuator_gear()[i];
    if !(gear[0] != 0.0 && gear[0].is_finite()) || gear[1..].iter().any(|g| *g != 0.0) {
        return Some(format!("has gear {:?}: expected a finite nonzero first entry and zeros", gear));
    }
    None
}

impl MujocoProcess {
    /// The nominal model from a loaded `model` (the plant's own file, loaded again:
    /// [`MujocoPlant::load_model_for`](super::MujocoPlant::load_model_for)), with the nominal
    /// parameters given as `nominal` overrides and applied exactly as the plant applies its
    /// own (so a mismatch is the difference of two parameter sets on one file), the arm's
    /// joints chosen by `choice`, `timestep = ts` and MuJoCo's `integrator`.
    ///
    /// # Errors
    /// [`Error::Scenario`] for a period that is not a finite positive number, an integrator
    /// other than Euler or implicitfast, or an override out of range (keys `nominal.*`);
    /// [`Error::Model`] when the model's step is not a smooth map of the arm's (q, q̇) and the
    /// torque alone (constraints, activation states, other joints, or actuators that are not
    /// plain torque sources), which forward differences of one step could not represent.
    pub fn new(
        model: MjModel,
        choice: &JointChoice,
        nominal: &PlantOverrides,
        ts: f64,
        integrator: Integrator,
    ) -> Result<Self> {
        check_period_and_integrator(ts, integrator)?;
        let (model, arm) = configure_model(model, choice, nominal, Some(ts), Some(integrator), "nominal")?;
        if !fd_applies(&model, &arm) {
            return Err(model_error("its step is not a smooth map of the arm's (q, q̇) and torque alone (constraints, activations, other joints or actuators that are not plain torque sources): no finite-difference process model".into()));
        }
        let ArmMap { qpos, dof, drive, .. } = arm;
        let mut q = [0; MAX_JOINTS];
        let mut d = [0; MAX_JOINTS];
        q[..2].copy_from_slice(&qpos);
        d[..2].copy_from_slice(&dof);
        let drive = drive.map(|(a, g)| {
            let mut actuator = [0; MAX_JOINTS];
            let mut gear = [1.0; MAX_JOINTS];
            actuator[..2].copy_from_slice(&a);
            gear[..2].copy_from_slice(&g);
            Drive { actuator, gear }
        });
        Ok(Self { scratch: RefCell::new(Scratch::new(model, 2, q, d, drive)), ts, integrator })
    }

    /// The nominal model of an arm of n = 1…7 hinge joints from an already configured `model`
    /// (the caller has applied the nominal payload and overrides to it), stepped with
    /// `timestep = ts` and MuJoCo's `integrator` (both set here). The state is (q1…qn, q̇1…q̇n)
    /// in the model's joint order; the torque u (n entries) enters through the one actuator on
    /// each joint as ctrl = u / gear, or as `qfrc_applied` when the model's actuation is
    /// disabled (`plant.actuators = "bypass"`). The model's own constraints (joint limits, or
    /// contacts where it has them) are part of its step (docs/nominal-model.md).
    ///
    /// # Errors
    /// [`Error::Scenario`] (before any MuJoCo call) for a period that is not a finite positive
    /// number or an integrator other than Euler or implicitfast (key `nominal.integrator`);
    /// [`Error::Model`], one line, for a model without joints or with more than 7, a joint
    /// that is not a hinge (named), activation states, or a joint without exactly one plain
    /// torque actuator (named, with what makes it not plain: a position or velocity servo, a
    /// gain, activation dynamics, damping, a delay).
    pub fn for_arm(mut model: MjModel, ts: f64, integrator: Integrator) -> Result<Self> {
        check_period_and_integrator(ts, integrator)?;
        let m = model.ffi();
        let (njnt, nq, nv, na) = (m.njnt as usize, m.nq as usize, m.nv as usize, m.na as usize);
        if njnt == 0 {
            return Err(model_error(
                "has no joints: the nominal model needs an arm of 1 to 7 hinge joints".into(),
            ));
        }
        let others: Vec<String> = (0..njnt)
            .filter(|&j| model.jnt_type()[j] != mjtJoint::mjJNT_HINGE)
            .map(|j| format!("{} ({:?})", object_name(&model, mjtObj::mjOBJ_JOINT, j), model.jnt_type()[j]))
            .collect();
        if !others.is_empty() {
            return Err(model_error(format!(
                "joints {} are not hinges: the nominal model needs an arm of hinge joints only",
                others.join(", ")
            )));
        }
        if njnt > MAX_JOINTS || nq != njnt || nv != njnt {
            return Err(model_error(format!(
                "has {njnt} joints (nq = {nq}, nv = {nv}): the nominal model takes at most {MAX_JOINTS} hinge joints"
            )));
        }
        if na != 0 {
            return Err(model_error(format!(
                "has {na} activation states: the nominal model's state is the arm's (q, q̇) alone"
            )));
        }
        let n = njnt;
        let mut qpos = [0; MAX_JOINTS];
        let mut dof = [0; MAX_JOINTS];
        for j in 0..n {
            qpos[j] = model.jnt_qposadr()[j] as usize;
            dof[j] = model.jnt_dofadr()[j] as usize;
        }
        let bypass = model.opt().disableflags & mjtDisableBit::mjDSBL_ACTUATION as i32 != 0;
        let drive = if bypass {
            None
        } else {
            let mut actuator = [0; MAX_JOINTS];
            let mut gear = [1.0; MAX_JOINTS];
            for j in 0..n {
                let on: Vec<usize> = (0..m.nu as usize)
                    .filter(|&a| {
                        model.actuator_trntype()[a] == mjtTrn::mjTRN_JOINT
                            && model.actuator_trnid()[a][0] as usize == j
                    })
                    .collect();
                let name = object_name(&model, mjtObj::mjOBJ_JOINT, j);
                let [a] = on.as_slice() else {
                    return Err(model_error(format!(
                        "joint {name} has {} actuators: the nominal model needs exactly one plain torque actuator per joint",
                        on.len()
                    )));
                };
                if let Some(why) = not_plain(&model, *a) {
                    return Err(model_error(format!(
                        "actuator {} on joint {name} {why}: the nominal model needs plain torque actuators (ctrl = u / gear)",
                        object_name(&model, mjtObj::mjOBJ_ACTUATOR, *a)
                    )));
                }
                actuator[j] = *a;
                gear[j] = model.actuator_gear()[*a][0];
            }
            let extra = m.nu as usize - n;
            if extra != 0 {
                return Err(model_error(format!(
                    "has {extra} actuators besides one on each joint: the nominal model needs exactly one plain torque actuator per joint"
                )));
            }
            Some(Drive { actuator, gear })
        };
        model.opt_mut().timestep = ts;
        model.opt_mut().integrator = integrator.to_mujoco() as i32;
        Ok(Self { scratch: RefCell::new(Scratch::new(model, n, qpos, dof, drive)), ts, integrator })
    }

    /// The period Ts one propagation covers, s (the model's timestep).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// The number of joints n (the state has 2n entries, the torque n).
    pub fn joints(&self) -> usize {
        self.scratch.borrow().n
    }

    /// MuJoCo's integrator of the nominal model (Euler or implicitfast).
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// The nominal model as compiled (after the nominal overrides): a copy, for inspection.
    pub fn model(&self) -> MjModel {
        self.scratch.borrow().data.model().clone()
    }

    /// x⁺ of one period of the two-link arm from `x` (q, q̇: rad, rad/s) under torque `u`
    /// (N·m) held: one `mj_step`. NaN entries when MuJoCo cannot integrate the state (or the
    /// arm does not have two joints).
    pub fn step_arm(&mut self, x: &State, u: &Vec2) -> State {
        self.step_n_mut(x, u.as_slice())
    }

    /// x⁺ and F = ∂x⁺/∂x of one period of the two-link arm (forward differences, 5 steps).
    /// NaN entries when MuJoCo cannot integrate a state (or the arm does not have two joints).
    pub fn propagate_arm(&mut self, x: &State, u: &Vec2) -> (State, Mat4) {
        self.propagate_n_mut(x, u.as_slice())
    }

    /// x⁺ of one period for N = 2n states from `x` under torque `u` (n entries): one
    /// `mj_step`. NaN entries when MuJoCo cannot integrate the state, or when N ≠ 2n or u does
    /// not have n entries.
    pub fn step_n_mut<const N: usize>(&mut self, x: &SVector<f64, N>, u: &[f64]) -> SVector<f64, N> {
        let s = self.scratch.get_mut();
        if 2 * s.n != N || u.len() != s.n {
            return SVector::repeat(f64::NAN);
        }
        s.step(x, u).unwrap_or_else(|| SVector::repeat(f64::NAN))
    }

    /// x⁺ and F = ∂x⁺/∂x of one period for N = 2n states (forward differences, 2n + 1
    /// steps). NaN entries as [`Self::step_n_mut`] says.
    pub fn propagate_n_mut<const N: usize>(
        &mut self,
        x: &SVector<f64, N>,
        u: &[f64],
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let s = self.scratch.get_mut();
        if 2 * s.n != N || u.len() != s.n {
            return (SVector::repeat(f64::NAN), SMatrix::repeat(f64::NAN));
        }
        s.propagate(x, u)
    }

    /// [`Self::propagate_n_mut`] on slices: `x` (2n entries: q then q̇) and `u` (n) in, x⁺
    /// into `x_next` (2n) and F into `f` ((2n)², column-major: `f[i + 2n j]` = ∂x⁺ᵢ/∂xⱼ).
    ///
    /// # Errors
    /// [`Error::Usage`] naming the slice whose length is wrong.
    pub fn propagate_into(&mut self, x: &[f64], u: &[f64], x_next: &mut [f64], f: &mut [f64]) -> Result<()> {
        let n = self.joints();
        for (name, len, want) in [
            ("x", x.len(), 2 * n),
            ("u", u.len(), n),
            ("x_next", x_next.len(), 2 * n),
            ("f", f.len(), 4 * n * n),
        ] {
            if len != want {
                return Err(Error::Usage(format!(
                    "MujocoProcess::propagate_into: {name} has {len} entries, expected {want}"
                )));
            }
        }
        macro_rules! into {
            ($($j:literal => $nn:literal),+) => {
                match n {
                    $($j => {
                        let (xn, jac) = self.propagate_n_mut(&SVector::<f64, $nn>::from_column_slice(x), u);
                        x_next.copy_from_slice(xn.as_slice());
                        f.copy_from_slice(jac.as_slice());
                    })+
                    _ => unreachable!("n is 1 to 7 by construction"),
                }
            };
        }
        into!(1 => 2, 2 => 4, 3 => 6, 4 => 8, 5 => 10, 6 => 12, 7 => 14);
        Ok(())
    }
}

/// The scenario spelling of an integrator.
fn integrator_name(i: Integrator) -> &'static str {
    match i {
        Integrator::Euler => "euler",
        Integrator::Rk4 => "rk4",
        Integrator::Implicit => "implicit",
        Integrator::Implicitfast => "implicitfast",
    }
}

/// `Propagate<N>` for N = 2n, n = 1…7: one MuJoCo step and its forward-difference Jacobian.
/// The model was compiled for one period: `h` must be Ts exactly, otherwise every entry is
/// NaN (a filter's time update then fails as non-finite instead of stepping the wrong period);
/// so is a state size other than 2n or a torque of other than n entries.
macro_rules! mujoco_propagate {
    ($($nn:literal)+) => {$(
        impl Propagate<$nn> for MujocoProcess {
            #[allow(clippy::float_cmp)] // the one period the model was compiled for
            #[inline]
            fn propagate_n(&self, x: &SVector<f64, $nn>, u: &[f64], h: f64) -> (SVector<f64, $nn>, SMatrix<f64, $nn, $nn>) {
                let mut s = self.scratch.borrow_mut();
                if h != self.ts || 2 * s.n != $nn || u.len() != s.n {
                    return (SVector::repeat(f64::NAN), SMatrix::repeat(f64::NAN));
                }
                s.propagate(x, u)
            }

            #[inline(always)]
            fn ts(&self) -> f64 {
                self.ts
            }

            #[allow(clippy::float_cmp)] // the one period the model was compiled for
            #[inline]
            fn step_n(&self, x: &SVector<f64, $nn>, u: &[f64], h: f64) -> SVector<f64, $nn> {
                let mut s = self.scratch.borrow_mut();
                if h != self.ts || 2 * s.n != $nn || u.len() != s.n {
                    return SVector::repeat(f64::NAN);
                }
                s.step(x, u).unwrap_or_else(|| SVector::repeat(f64::NAN))
            }
        }
    )+};
}
mujoco_propagate!(2 4 6 8 10 12 14);

/// The estimator names [`joint_estimator`] builds for an arm of n joints on the MuJoCo nominal
/// model: `ekf`, `ukf`, the adaptive and robust rules, `raw`, `truth`, and `dekf`, `dmekf`,
/// `imm` ([`joint_augmented_estimator`]).
pub const JOINT_ESTIMATORS: &[&str] = &[
    "ekf", "ukf", "arekf", "huber", "sagehusa", "stf", "vbakf", "vbr", "iae", "raw", "truth", "dekf",
    "dmekf", "imm",
];

/// Why each other built-in estimator is not available for arms with n ≠ 2 joints yet (the list
/// docs/estimators.md gives).
pub const JOINT_REFUSALS: &[(&str, &str)] = &[];

/// What the filters of [`joint_estimator`] are tuned with: each one's `[estimator.<name>]`
/// table, read as the two-link filter's own tuning type (every key keeps its meaning for n
/// joints: docs/estimators.md), and the run's measurement mode (where the VB-AKF's prior of R
/// starts: m = 2n in full mode, n in position mode). The defaults are each tuning's defaults
/// and the full mode.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointTunings {
    /// The mode the run reads in.
    pub measure: MeasureMode,
    /// `[estimator.ukf]`.
    pub ukf: UkfConfig,
    /// `[estimator.arekf]`.
    pub arekf: ArekfConfig,
    /// `[estimator.huber]`.
    pub huber: HuberConfig,
    /// `[estimator.sagehusa]`.
    pub sagehusa: SageHusaConfig,
    /// `[estimator.stf]`.
    pub stf: StfConfig,
    /// `[estimator.vbakf]`.
    pub vbakf: VbakfConfig,
    /// `[estimator.vbr]`.
    pub vbr: VbrConfig,
    /// `[estimator.iae]`.
    pub iae: IaeConfig,
}

/// The estimator `name` for an arm of `n` joints (1…7) on the MuJoCo nominal model: the
/// Kalman-type filters of [`JOINT_ESTIMATORS`] (`ekf`, `ukf` and the adaptive and robust rules)
/// as `Kalman<_, 2n, MujocoProcess>` over the model `nominal` builds (called once, only for
/// those; its joint count must be n and its period `ts`), with Q = diag(`q`) and R = diag(`r`)
/// (2n entries each; a reading uses the first m of R: 2n in full mode, n in position mode) and
/// their tunings from `tuning`; `raw` and `truth` as [`JointRaw`] and [`JointTruth`]; `dekf`,
/// `dmekf` and `imm` as [`joint_augmented_estimator`] builds them, at their default tuning.
/// The size is dispatched here, once: n maps to the const N = 2n.
///
/// # Errors
/// [`Error::Usage`] for another name (one line: "`dekf` is not available for arms with
/// n ≠ 2 joints yet: …", or unknown), [`Error::Scenario`] for n outside 1…7, a period that is
/// not > 0, Q or R of the wrong length or with an entry that is not finite and > 0, or a tuning
/// its type refuses (a UKF κ ≤ −2n among them); what `nominal` returns; [`Error::Model`] when
/// the nominal model's joints are not n or its period is not `ts`.
pub fn joint_estimator(
    name: &str,
    n: usize,
    ts: f64,
    nominal: impl FnOnce() -> Result<MujocoProcess>,
    q: &[f64],
    r: &[f64],
    tuning: &JointTunings,
) -> Result<Box<dyn Estimator + Send>> {
    if let Some((_, why)) = JOINT_REFUSALS.iter().find(|(k, _)| *k == name) {
        return Err(Error::Usage(format!("`{name}` is not available for arms with n ≠ 2 joints yet: {why}")));
    }
    if !JOINT_ESTIMATORS.contains(&name) {
        return Err(Error::Usage(format!(
            "`{name}` is not available for arms with n ≠ 2 joints: expected one of {}",
            JOINT_ESTIMATORS.join(", ")
        )));
    }
    if JOINT_AUGMENTED.contains(&name) {
        return joint_augmented_estimator(name, n, ts, nominal, q, r, &JointAugmentedTuning::default());
    }
    if !(1..=MAX_JOINTS).contains(&n) {
        return Err(Error::scenario(
            "plant.model",
            format!("an arm of {n} joints is not allowed: the estimators take 1 to {MAX_JOINTS} joints"),
        ));
    }
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::scenario("ts", format!("{ts} is not allowed: must be > 0 s")));
    }
    match name {
        "raw" => return Ok(Box::new(JointRaw::new(n, ts))),
        "truth" => return Ok(Box::new(JointTruth::new(n))),
        _ => {}
    }
    check_filter_noise(n, q, r)?;
    match name {
        "ukf" => tuning.ukf.validate_for(2 * n)?,
        "arekf" => tuning.arekf.validate()?,
        "huber" => tuning.huber.validate()?,
        "sagehusa" => tuning.sagehusa.validate()?,
        "stf" => tuning.stf.validate()?,
        "vbakf" => tuning.vbakf.validate()?,
        "vbr" => tuning.vbr.validate()?,
        "iae" => tuning.iae.validate()?,
        _ => {}
    }
    let process = nominal()?;
    check_nominal(&process, n, ts)?;
    fn build<const N: usize>(
        name: &str,
        process: MujocoProcess,
        q: &[f64],
        r: &[f64],
        t: &JointTunings,
    ) -> Box<dyn Estimator + Send>
    where
        MujocoProcess: Propagate<N>,
        Kalman<EkfRule, N, MujocoProcess>: Estimator,
        Kalman<UkfRule, N, MujocoProcess>: Estimator,
        Kalman<ArekfRule<N>, N, MujocoProcess>: Estimator,
        Kalman<HuberRule<N>, N, MujocoProcess>: Estimator,
        Kalman<SageHusaRule<N>, N, MujocoProcess>: Estimator,
        Kalman<StfRule<N>, N, MujocoProcess>: Estimator,
        Kalman<VbakfRule<N>, N, MujocoProcess>: Estimator,
        Kalman<VbrRule<N>, N, MujocoProcess>: Estimator,
        Kalman<IaeRule<N>, N, MujocoProcess>: Estimator,
    {
        let (q, r) = (
            SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::from_column_slice(q)),
            SVector::<f64, N>::from_column_slice(r),
        );
        let core = KalmanCore::<N, MujocoProcess>::new(process, q, r);
        match name {
            "ukf" => Box::new(Kalman::from_parts(core, UkfRule::new(t.ukf))),
            "arekf" => Box::new(Kalman::from_parts(core, ArekfRule::<N>::new(t.arekf))),
            "huber" => Box::new(Kalman::from_parts(core, HuberRule::<N>::new(t.huber))),
            "sagehusa" => Box::new(Kalman::from_parts(core, SageHusaRule::<N>::new(t.sagehusa, r))),
            "stf" => Box::new(Kalman::from_parts(core, StfRule::<N>::new(t.stf))),
            "vbakf" => {
                let m = t.measure.dim_for(N / 2);
                Box::new(Kalman::from_parts(core, VbakfRule::<N>::new(t.vbakf, r, m)))
            }
            "vbr" => Box::new(Kalman::from_parts(core, VbrRule::<N>::new(t.vbr, r))),
            "iae" => Box::new(Kalman::from_parts(core, IaeRule::<N>::new(t.iae, q, r))),
            _ => Box::new(Kalman::from_parts(core, EkfRule)),
        }
    }
    Ok(match n {
        1 => build::<2>(name, process, q, r, tuning),
        2 => build::<4>(name, process, q, r, tuning),
        3 => build::<6>(name, process, q, r, tuning),
        4 => build::<8>(name, process, q, r, tuning),
        5 => build::<10>(name, process, q, r, tuning),
        6 => build::<12>(name, process, q, r, tuning),
        _ => build::<14>(name, process, q, r, tuning),
    })
}

/// Refuses filter noise Q and R (`noise.process_filter`, `noise.measurement_filter`) that do
/// not have 2n entries, each finite and > 0.
fn check_filter_noise(n: usize, q: &[f64], r: &[f64]) -> Result<()> {
    for (key, d) in [("noise.process_filter", q), ("noise.measurement_filter", r)] {
        if d.len() != 2 * n {
            return Err(Error::scenario(
                key,
                format!("{} entries are not allowed: an arm of {n} joints needs 2n = {}", d.len(), 2 * n),
            ));
        }
        if let Some(v) = d.iter().find(|v| !(**v > 0.0 && v.is_finite())) {
            return Err(Error::scenario(
                key,
                format!(
                    "{} is not allowed: every variance must be a finite number > 0",
                    crate::format::number(*v)
                ),
            ));
        }
    }
    Ok(())
}

/// Refuses a nominal model whose joint count is not the arm's n or whose period is not `ts`.
fn check_nominal(process: &MujocoProcess, n: usize, ts: f64) -> Result<()> {
    if process.joints() != n {
        return Err(model_error(format!(
            "has {} joints, the arm {n}: the nominal model must be the plant's arm",
            process.joints()
        )));
    }
    if process.ts().to_bits() != ts.to_bits() {
        return Err(model_error(format!(
            "steps {} s, the loop's period is {} s: the nominal model takes one step of Ts",
            crate::format::number(process.ts()),
            crate::format::number(ts)
        )));
    }
    Ok(())
}
