//! Command-line definitions (clap derive). The interface is SPEC §8's and kept stable.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// MuJoCo-in-the-loop benchmark harness for robot-arm state estimators.
#[derive(Debug, Parser)]
#[command(name = "arekf-bench", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plant-vs-model consistency report: MuJoCo's mass matrix, bias force and acceleration vs
    /// the analytic model (Table I). Exits 1 beyond tolerance.
    Check {
        /// MJCF model file (default: the built-in models/two_link.xml).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Number of random states to compare at.
        #[arg(long, default_value_t = 10_000)]
        states: usize,
    },
}
