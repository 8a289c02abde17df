//! The `analytic` plant: the arm's analytic model itself (with the true-plant parameters),
//! integrated by classical RK4 at the plant timestep. Testing an estimator against its own
//! model shows how much rosier it looks than against an independent engine.

use super::Plant;
use crate::arm::ArmParams;
use crate::math::{State, Vec2};

/// RK4 integration of [`ArmParams::state_derivative`].
#[derive(Debug, Clone)]
pub struct AnalyticPlant {
    params: ArmParams,
    timestep: f64,
    substeps: usize,
    x: State,
    time: f64,
    /// Total torque u + d of the last period.
    tau: Vec2,
}

impl AnalyticPlant {
    /// A plant with the given true parameters, timestep (s) and steps per control period.
    pub fn new(params: ArmParams, timestep: f64, substeps: usize) -> Self {
        Self { params, timestep, substeps: substeps.max(1), x: State::zeros(), time: 0.0, tau: Vec2::zeros() }
    }

    /// The true parameters this plant integrates.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }
}

impl Plant for AnalyticPlant {
    fn set_state(&mut self, x: &State) {
        self.x = *x;
    }

    fn state(&self) -> State {
        self.x
    }

    fn true_acceleration(&self) -> Vec2 {
        self.params.forward_dynamics(
            &Vec2::new(self.x[0], self.x[1]),
            &Vec2::new(self.x[2], self.x[3]),
            &self.tau,
        )
    }

    fn step_period(&mut self, u: &Vec2, d: &Vec2) {
        let tau = u + d;
        self.tau = tau;
        for _ in 0..self.substeps {
            self.x = self.params.rk4_step(&self.x, &tau, self.timestep);
            self.time += self.timestep;
        }
    }

    fn time(&self) -> f64 {
        self.time
    }
}
