//! Plant-vs-model consistency: how far MuJoCo's dynamics of a model file are from the
//! analytic model of docs/conventions.md with given (by default Table I) parameters. The identities
//! hold to round-off for the shipped model; an edited model (say, a different link-2 mass)
//! fails them.

use crate::Result;
use crate::arm::ArmParams;
use crate::math::{State, Vec2, positions, velocities};
use crate::plant::{AnalyticPlant, MujocoPlant, Plant, PlantOverrides};
use mujoco_rs::prelude::MjModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::fmt;

/// Tolerances of [`check_model`], each in the unit of its quantity. The dynamic quantities are
/// O(1–10), so 1e-9 leaves five orders of magnitude above the ≈1e-14 round-off observed
/// while still catching any parameter edit (a 1 g mass change moves D by 6e-5 kg·m²).
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// Mass matrix, kg·m².
    pub mass_matrix: f64,
    /// Bias force, N·m.
    pub bias: f64,
    /// Forward acceleration, rad/s².
    pub acceleration: f64,
    /// Open-loop state after 1 s, rad or rad/s. Both sides integrate the same ODE with the same
    /// RK4 tableau and step, so only round-off separates them.
    pub trajectory: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self { mass_matrix: 1e-9, bias: 1e-9, acceleration: 1e-9, trajectory: 1e-8 }
    }
}

/// One line of the consistency report.
#[derive(Debug, Clone)]
pub struct CheckLine {
    /// What was compared.
    pub name: &'static str,
    /// Largest absolute deviation found.
    pub max_abs: f64,
    /// Allowed deviation.
    pub tolerance: f64,
    /// Unit of both numbers.
    pub unit: &'static str,
}

impl CheckLine {
    /// Within tolerance (a NaN deviation fails).
    pub fn ok(&self) -> bool {
        self.max_abs <= self.tolerance
    }
}

/// The full consistency report.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// Number of random states sampled.
    pub states: usize,
    /// One line per compared quantity.
    pub lines: Vec<CheckLine>,
}

impl CheckReport {
    /// True when every line is within its tolerance.
    pub fn ok(&self) -> bool {
        self.lines.iter().all(CheckLine::ok)
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "plant-vs-model consistency over {} random states (MuJoCo vs analytic, Table I)",
            self.states
        )?;
        writeln!(f, "{:<44} {:>12} {:>12}", "quantity", "max |dev|", "tolerance")?;
        for l in &self.lines {
            let status = if l.ok() { "ok" } else { "FAIL" };
            writeln!(
                f,
                "{:<44} {:>12.3e} {:>12.1e}  {} [{}]",
                l.name, l.max_abs, l.tolerance, status, l.unit
            )?;
        }
        write!(f, "{}", if self.ok() { "all within tolerance" } else { "OUT OF TOLERANCE" })
    }
}

/// A random state: angles uniform in [−π, π] rad, velocities uniform in [−5, 5] rad/s.
pub fn random_state(rng: &mut impl Rng) -> State {
    State::new(
        rng.random_range(-PI..PI),
        rng.random_range(-PI..PI),
        rng.random_range(-5.0..5.0),
        rng.random_range(-5.0..5.0),
    )
}

/// Compares MuJoCo's dynamics of `model` with the analytic model with parameters `params`:
/// mass matrix (`mj_fullM` vs D), bias (`qfrc_bias` vs C q̇ + G), forward acceleration under
/// random torques and disturbances (`qacc` vs D⁻¹(u + d − C q̇ − G)) at `states` random
/// states, and a 1 s open-loop trajectory under a constant torque.
///
/// # Errors
/// Only when the plant cannot be built from the model.
pub fn check_model(
    model: MjModel,
    params: &ArmParams,
    states: usize,
    tol: Tolerances,
) -> Result<CheckReport> {
    let mut plant = MujocoPlant::new(model, &PlantOverrides::default(), None, None, 1)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0x636865636b);
    let (mut dm, mut db, mut da) = (0.0_f64, 0.0_f64, 0.0_f64);
    for _ in 0..states {
        let x = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
        let d = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
        plant.set_torques(&u, &d);
        plant.set_state(&x);
        let (q, dq) = (positions(&x), velocities(&x));
        dm = worse(dm, (plant.mass_matrix() - params.mass_matrix(&q)).abs().max());
        db = worse(db, (plant.bias_force() - params.bias_force(&q, &dq)).abs().max());
        da = worse(da, (plant.acceleration() - params.forward_dynamics(&q, &dq, &(u + d))).abs().max());
    }
    let dt = plant.timestep();
    let steps = (1.0 / dt).round() as usize;
    let x0 = State::new(0.3, -0.5, 0.0, 0.0);
    let (u, d) = (Vec2::new(2.0, -1.0), Vec2::new(0.5, 0.25));
    let mut twin = AnalyticPlant::new(*params, dt, 1);
    plant.set_state(&x0);
    twin.set_state(&x0);
    let mut dtraj = 0.0_f64;
    for _ in 0..steps {
        plant.step_period(&u, &d);
        twin.step_period(&u, &d);
        dtraj = worse(dtraj, (plant.state() - twin.state()).abs().max());
    }
    let lines = vec![
        CheckLine {
            name: "mass matrix  mj_fullM - D(q)",
            max_abs: dm,
            tolerance: tol.mass_matrix,
            unit: "kg m^2",
        },
        CheckLine {
            name: "bias force   qfrc_bias - (C(q,dq) dq + G(q))",
            max_abs: db,
            tolerance: tol.bias,
            unit: "N m",
        },
        CheckLine {
            name: "forward dyn  qacc - D^-1 (u + d - C dq - G)",
            max_abs: da,
            tolerance: tol.acceleration,
            unit: "rad/s^2",
        },
        CheckLine {
            name: "open loop    1 s, state MuJoCo - analytic RK4",
            max_abs: dtraj,
            tolerance: tol.trajectory,
            unit: "rad, rad/s",
        },
    ];
    Ok(CheckReport { states, lines })
}

/// The larger of two deviations, where NaN (a non-finite result) is worse than anything.
fn worse(a: f64, b: f64) -> f64 {
    if b.is_nan() || b > a { b } else { a }
}
