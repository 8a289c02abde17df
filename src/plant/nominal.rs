//! MuJoCo as the filters' nominal model (docs/nominal-model.md): the plant's own MJCF file
//! compiled a second time with the nominal parameters, stepped over one control period Ts in
//! **one** MuJoCo step on a scratch `MjData` of its own, with F = ∂x⁺/∂x by forward
//! differences over that step.
//!
//! It lives with the plant (it is MuJoCo physics) and implements the estimators'
//! [`Propagate<4>`](crate::estimator::Propagate), so the dependency points from the plant to
//! the estimators' trait, as the plant's finite-difference bound already does.

use super::mujoco::{ArmMap, Integrator, configure_model, fd_applies, warning_count, write_torques};
use super::{JointChoice, PlantOverrides};
use crate::estimator::Propagate;
use crate::math::{Mat4, State, Vec2};
use crate::{Error, Result};
use mujoco_rs::mujoco_c::mjtState;
use mujoco_rs::prelude::{MjData, MjModel};
use std::cell::RefCell;

/// The forward-difference step of the nominal model's Jacobian, in the state's own units
/// (rad, rad/s): ε = 1e-6, as the MuJoCo MPC estimators use.
pub const NOMINAL_FD_EPSILON: f64 = 1e-6;

/// What a step reads of the data and the reset restores: MuJoCo's whole integration state
/// (time, qpos, qvel, act, warm start, ctrl, applied forces, equality flags, mocap, user data,
/// plugin state) except the actuator history, which a model the nominal model accepts has
/// none (no delays) and whose `mj_setState` path would copy the buffer on the heap.
const RESET_SPEC: u32 = mjtState::mjSTATE_INTEGRATION as u32 & !(mjtState::mjSTATE_HISTORY as u32);

/// The scratch data one propagation steps, where the arm is in it, and the data's integration
/// state just after `mj_resetData` (what every step starts from).
#[derive(Debug, Clone)]
struct Scratch {
    data: MjData<Box<MjModel>>,
    arm: ArmMap,
    initial: Box<[f64]>,
}

impl Scratch {
    /// One MuJoCo step from a reset data at (q, q̇) = `x` with the torque `u` written as the
    /// plant writes it (ctrl = u / gear, or `qfrc_applied` when actuation is bypassed): x⁺, or
    /// None when MuJoCo could not integrate the state (it counted a bad-state warning).
    ///
    /// The reset writes back the integration state `mj_resetData` leaves ([`RESET_SPEC`]:
    /// time 0, zero warm start, activations, controls and applied forces) with `mj_setState`;
    /// the warning counters stay 0 because a failed step resets the data fully. That is what
    /// `mj_resetData` does for everything a step reads, without its memset of the whole arena
    /// (95% of a propagation's instructions when it was used: docs/nominal-model.md).
    #[inline]
    fn step(&mut self, x: &State, u: &Vec2) -> Option<State> {
        let (data, arm) = (&mut self.data, self.arm);
        // The length is the model's state size by construction, so this cannot fail.
        let _ = data.set_state(&self.initial, RESET_SPEC);
        for k in 0..2 {
            data.qpos_mut()[arm.qpos[k]] = x[k];
            data.qvel_mut()[arm.dof[k]] = x[2 + k];
        }
        write_torques(&arm, data, u, &Vec2::zeros());
        data.step();
        if warning_count(data) != 0 {
            data.reset();
            return None;
        }
        let (q, v) = (data.qpos(), data.qvel());
        Some(State::new(q[arm.qpos[0]], q[arm.qpos[1]], v[arm.dof[0]], v[arm.dof[1]]))
    }

    /// x⁺ and F by forward differences: 2n + 1 = 5 steps. NaN entries when a step failed.
    #[inline]
    fn propagate(&mut self, x: &State, u: &Vec2) -> (State, Mat4) {
        let nan = (State::repeat(f64::NAN), Mat4::repeat(f64::NAN));
        let Some(x1) = self.step(x, u) else { return nan };
        let mut f = Mat4::zeros();
        for j in 0..4 {
            let mut xj = *x;
            xj[j] += NOMINAL_FD_EPSILON;
            // The perturbation as represented, not ε itself: exact in the quotient.
            let dx = xj[j] - x[j];
            let Some(yj) = self.step(&xj, u) else { return nan };
            f.set_column(j, &((yj - x1) / dx));
        }
        (x1, f)
    }
}

/// The MuJoCo nominal process model of the two-link arm: x⁺ = one `mj_step` of Ts from
/// (q, q̇) with the torque held, F = ∂x⁺/∂x by forward differences of
/// [`NOMINAL_FD_EPSILON`] (2n + 1 = 5 steps per propagation, no heap allocation after
/// construction).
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
        let (model, arm) = configure_model(model, choice, nominal, Some(ts), Some(integrator), "nominal")?;
        if !fd_applies(&model, &arm) {
            return Err(Error::Model {
                source_name: "nominal".into(),
                message: "its step is not a smooth map of the arm's (q, q̇) and torque alone (constraints, activations, other joints or actuators that are not plain torque sources): no finite-difference process model".into(),
            });
        }
        let mut data = MjData::new(Box::new(model));
        data.set_const();
        data.reset();
        let initial = data.state(RESET_SPEC);
        Ok(Self { scratch: RefCell::new(Scratch { data, arm, initial }), ts, integrator })
    }

    /// The period Ts one propagation covers, s (the model's timestep).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// MuJoCo's integrator of the nominal model (Euler or implicitfast).
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// The nominal model as compiled (after the nominal overrides): a copy, for inspection.
    pub fn model(&self) -> MjModel {
        self.scratch.borrow().data.model().clone()
    }

    /// x⁺ of one period from `x` (q, q̇: rad, rad/s) under torque `u` (N·m) held: one
    /// `mj_step`. NaN entries when MuJoCo cannot integrate the state.
    pub fn step_arm(&mut self, x: &State, u: &Vec2) -> State {
        self.scratch.get_mut().step(x, u).unwrap_or_else(|| State::repeat(f64::NAN))
    }

    /// x⁺ and F = ∂x⁺/∂x of one period (forward differences, 5 steps). NaN entries when
    /// MuJoCo cannot integrate a state.
    pub fn propagate_arm(&mut self, x: &State, u: &Vec2) -> (State, Mat4) {
        self.scratch.get_mut().propagate(x, u)
    }

    /// [`Self::propagate_arm`] on slices: `x` (2n = 4 entries: q then q̇) and `u` (n = 2) in,
    /// x⁺ into `x_next` (4) and F into `f` (16, column-major: `f[i + 4 j]` = ∂x⁺ᵢ/∂xⱼ).
    ///
    /// # Errors
    /// [`Error::Usage`] naming the slice whose length is wrong.
    pub fn propagate_into(&mut self, x: &[f64], u: &[f64], x_next: &mut [f64], f: &mut [f64]) -> Result<()> {
        for (name, len, want) in
            [("x", x.len(), 4), ("u", u.len(), 2), ("x_next", x_next.len(), 4), ("f", f.len(), 16)]
        {
            if len != want {
                return Err(Error::Usage(format!(
                    "MujocoProcess::propagate_into: {name} has {len} entries, expected {want}"
                )));
            }
        }
        let (xn, jac) = self.propagate_arm(&State::from_column_slice(x), &Vec2::from_column_slice(u));
        x_next.copy_from_slice(xn.as_slice());
        f.copy_from_slice(jac.as_slice());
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

impl Propagate<4> for MujocoProcess {
    /// One MuJoCo step and its forward-difference Jacobian. The model was compiled for one
    /// period: `h` must be Ts exactly, otherwise every entry is NaN (a filter's time update
    /// then fails as non-finite instead of stepping the wrong period).
    #[allow(clippy::float_cmp)] // the one period the model was compiled for
    fn propagate_n(&self, x: &State, u: &Vec2, h: f64) -> (State, Mat4) {
        if h != self.ts {
            return (State::repeat(f64::NAN), Mat4::repeat(f64::NAN));
        }
        self.scratch.borrow_mut().propagate(x, u)
    }
}
