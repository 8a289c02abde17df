//! One integration-test binary with a module tree (faster to build than many test files).
//! Each test is named after the physics or interface fact it checks.

mod cli;
mod closed_loop;
mod estimator;
mod plant;
mod plugin;
mod scenario;
