//! `arekf-bench`: parse the command line, call the library, map errors to exit codes
//! (0 success, 1 a check beyond tolerance, 2 bad input).

use arekf_bench::arm::ArmParams;
use arekf_bench::check::{Tolerances, check_model};
use arekf_bench::cli::{Cli, Command};
use arekf_bench::plant::MujocoPlant;
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> arekf_bench::Result<ExitCode> {
    match cli.command {
        Command::Check { model, states } => {
            let m = MujocoPlant::load_model(model.as_deref())?;
            let report = check_model(m, &ArmParams::table_i(), states, Tolerances::default())?;
            println!("{report}");
            Ok(if report.ok() { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
    }
}
