#![doc = include_str!("../README.md")]

pub mod aggregate;
pub mod app;
pub mod arm;
pub mod bench;
pub mod check;
pub mod cli;
pub mod control;
mod entry;
pub mod episode;
pub mod error;
pub mod estimator;
pub mod longrun;
pub mod math;
pub mod metrics;
pub mod output;
pub mod plant;
pub mod plugin;
pub mod registry;
pub mod runner;
pub mod scenario;
pub mod sensor;
pub mod suite;
pub mod sweep;
pub mod table;

pub use error::{Error, Result};
