#![doc = include_str!("../README.md")]

pub mod arm;
pub mod check;
pub mod cli;
pub mod error;
pub mod estimator;
pub mod math;
pub mod plant;

pub use error::{Error, Result};
