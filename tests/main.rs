//! One integration-test binary with a module tree (faster to build than many test files).
//! Each test is named after the physics or interface fact it checks.

mod aggregate;
mod arms;
mod badinput;
mod bound;
mod builtin_arms;
mod check;
mod check_joints;
mod cli;
mod closed_loop;
mod docs;
mod estimator;
mod gates;
mod joint_traces;
mod joints;
mod knobs;
mod layers;
mod longrun;
mod mujoco_control;
mod panda;
mod plant;
mod plugin;
mod records;
mod replay;
mod scenario;
mod shard_auto;
mod silent_check;
mod silent_newuser;
mod silent_plugin;
mod silent_runcli;
mod silent_scenario;
mod silent_sweepmerge;
mod suite;
mod suite_cli;
mod support;
mod wheel;
