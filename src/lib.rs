//! # arekf-bench
//!
//! A benchmark harness for robot state estimators with MuJoCo as the true plant: a two-link
//! arm (the seed paper's Table I) is stepped by MuJoCo under load torques, process noise and
//! parameters the estimators do not know; the estimators see noisy joint readings only, and
//! a Lyapunov-based sliding controller closes the loop on their estimates. This crate is the
//! whole harness as a library; the `arekf-bench` binary is [`main_with`] with the
//! built-in estimators. The user guide is the repository's `docs/` folder.
//!
//! ## The public API
//!
//! Three public modules, and the items a user needs most re-exported flat at the root:
//!
//! - [`estimator`]: the [`Estimator`] trait every filter implements (predict with the torque
//!   held over a control period, update with the reading at its end, the estimate and its
//!   covariance) with its [`Measurement`], [`MeasureMode`], [`Diagnostics`] and [`Extras`],
//!   [`FilterError`] for a numerical failure (a divergence, never a panic), the shared
//!   [`EstimatorConfig`], the built-in filters and the Kalman building blocks
//!   ([`estimator::Kalman`], [`estimator::KalmanCore`], [`estimator::UpdateRule`], …).
//! - The [`Registry`]: the one list of estimators (name, one-line summary, factory, each with
//!   its own [`Tuning`] read from `[estimator.<name>]`, or [`NoTuning`]); [`main_with`] runs
//!   the whole command line (`run`, `sweep`, `suite`, `check`, …) with a registry, so a user's
//!   binary gets every command with its own filters beside the built-ins.
//! - [`ArmParams`]: the analytic model (D, C, G, forward dynamics and its Jacobian), with the
//!   nalgebra aliases of its signatures ([`State`], [`Vec2`], [`Mat2`], [`Mat4`]).
//! - [`scenario`]: the scenario file ([`ScenarioSource`]: presets, files, `--set` overrides),
//!   the resolved [`Scenario`] and its sections' types, its [`Timing`] and `--grid`.
//! - [`plant`]: the true plant ([`Plant`], [`MujocoPlant`], [`AnalyticPlant`],
//!   [`PlantOverrides`]); [`run_episode`] the closed loop of one run (with a [`Recorder`] of
//!   each [`StepRecord`], or [`NoRecord`]); [`RunMetrics`] its metrics ([`Metric`],
//!   [`DivergedReason`], [`Learned`]): for users who drive the loop themselves.
//! - [`Error`] and [`Result`].
//!
//! Everything else (the commands, the plan and its executor, the output files, the suite's
//! scoring, plug-ins) is private, reached through [`main_with`]. The crate's own tests, benches
//! and tool examples reach a few internals through a hidden `testing` module, which is not part
//! of the API.
//!
//! ## Your own estimator
//!
//! A filter that holds the last position reading and differences it for the velocity,
//! registered under a name. `main_with(registry)` would then run every command with it; here
//! the filter is stepped by hand:
//!
//! ```
//! use arekf_bench::estimator::{Diagnostics, Estimator, FilterError, MeasureMode, Measurement};
//! use arekf_bench::{NoTuning, Registry};
//! use nalgebra::DMatrixView;
//!
//! /// Any number of joints: the state is (q, q̇), 2n entries.
//! #[derive(Debug)]
//! struct Hold { x: Vec<f64>, elapsed: f64, diag: Diagnostics }
//!
//! impl Estimator for Hold {
//!     fn reset(&mut self, x0: &[f64], _p0: DMatrixView<'_, f64>) {
//!         self.x = x0.to_vec();
//!         self.elapsed = 0.0;
//!     }
//!     fn predict(&mut self, _u: &[f64], dt: f64) -> Result<(), FilterError> {
//!         self.elapsed += dt;
//!         Ok(())
//!     }
//!     fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
//!         let n = self.x.len() / 2;
//!         for j in 0..n {
//!             self.x[j + n] = (z.y()[j] - self.x[j]) / self.elapsed;
//!             self.x[j] = z.y()[j];
//!         }
//!         self.elapsed = 0.0;
//!         self.diag = Diagnostics::without_covariance(z.y().len());
//!         Ok(())
//!     }
//!     fn estimate(&self) -> &[f64] { &self.x }
//!     fn covariance(&self) -> Option<DMatrixView<'_, f64>> { None }
//!     fn diagnostics(&self) -> &Diagnostics { &self.diag }
//! }
//!
//! let mut registry = Registry::new();
//! registry
//!     .register("hold", "holds the last position reading", |_cfg, _: &NoTuning| {
//!         Box::new(Hold { x: vec![0.0; 4], elapsed: 0.0, diag: Diagnostics::NONE })
//!     })
//!     .unwrap();
//! assert!(registry.names().any(|n| n == "hold"));
//!
//! // One period of 5 ms by hand: a reading 0.01 rad above the start gives q̇ = 0.01 / 0.005.
//! let mut f = Hold { x: vec![0.0; 4], elapsed: 0.0, diag: Diagnostics::NONE };
//! let p0 = nalgebra::DMatrix::<f64>::identity(4, 4);
//! f.reset(&[0.0; 4], p0.as_view());
//! let reading = Measurement::new(MeasureMode::Position, &[0.01, 0.0]);
//! f.step(&[0.0, 0.0], 0.005, Some(&reading)).unwrap();
//! assert!((f.estimate()[2] - 2.0).abs() < 1e-12);
//! assert_eq!(f.diagnostics().nis(), None);
//! ```
//!
//! ## The analytic model
//!
//! [`arm::ArmParams::table_i`] is the paper's arm; its mass matrix D(q) is symmetric and
//! positive definite at every configuration (the identity MuJoCo's `mj_fullM` is checked
//! against, by `arekf-bench check`):
//!
//! ```
//! use arekf_bench::ArmParams;
//! use arekf_bench::Vec2;
//!
//! let arm = ArmParams::table_i();
//! let d = arm.mass_matrix(&Vec2::new(0.3, -1.2));
//! assert!((d[(0, 1)] - d[(1, 0)]).abs() < 1e-15);
//! assert!(d.cholesky().is_some());
//! // d22 = m2 lc2² + I2 whatever the configuration.
//! assert!((d[(1, 1)] - (1.0 * 0.25 * 0.25 + 0.25)).abs() < 1e-15);
//! ```
//!
//! ## A scenario
//!
//! Presets load by name, and `--set` overrides are [`scenario::ScenarioSource::set`]; resolving
//! reads each `[estimator.<name>]` table with the registry's tuning type of `<name>`:
//!
//! ```
//! use arekf_bench::estimator::ArekfConfig;
//! use arekf_bench::Registry;
//! use arekf_bench::scenario::ScenarioSource;
//!
//! let mut source = ScenarioSource::load("nominal").unwrap();
//! source.set("plant.m2=2.0").unwrap();
//! source.set("estimator.arekf.alpha=0.8").unwrap();
//! let scenario = source.resolve(&Registry::new()).unwrap();
//! assert_eq!(scenario.plant.m2, Some(2.0));
//! assert_eq!(scenario.estimator.tuning_of::<ArekfConfig>("arekf").unwrap().alpha, 0.8);
//! ```

mod aggregate;
mod app;
mod arm;
mod bench;
mod bound;
mod check;
mod cli;
mod control;
mod entry;
mod episode;
mod error;
pub mod estimator;
mod format;
mod joints;
mod longrun;
mod math;
mod metrics;
mod output;
pub mod plant;
mod plugin;
mod registry;
mod replay;
mod replay_report;
mod runner;
pub mod scenario;
mod sensor;
mod stats;
mod suite;
mod sweep;
mod table;
#[doc(hidden)]
pub mod testing;

pub use arm::ArmParams;
pub use bound::{BoundMode, FD_EPSILON};
pub use entry::main_with;
pub use episode::{NoRecord, Recorder, StepRecord, run_episode, run_episode_with_bound};
pub use error::{Error, Result};
pub use estimator::{
    Diagnostics, Estimator, EstimatorConfig, Extras, FilterError, MeasureMode, Measurement, NoTuning,
    Registry, Tuning,
};
pub use math::{Mat2, Mat4, State, Vec2};
pub use metrics::{BoundFlag, DivergedReason, Learned, Metric, Prediction, RunMetrics};
pub use plant::{AnalyticPlant, MujocoPlant, Plant, PlantOverrides};
pub use scenario::{Scenario, ScenarioSource, Timing};
