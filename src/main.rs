//! `arekf-bench`: parse the command line, call the library, map errors to exit codes
//! (0 success, 1 a check beyond tolerance, 2 bad input).

use arekf_bench::arm::ArmParams;
use arekf_bench::check::{Tolerances, check_model};
use arekf_bench::cli::{Cli, Command, CommonArgs, RunArgs};
use arekf_bench::plant::MujocoPlant;
use arekf_bench::{app, output};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> arekf_bench::Result<ExitCode> {
    let command = cli.command.unwrap_or(Command::Run(RunArgs {
        common: CommonArgs {
            scenario: "paper".into(),
            estimators: vec![],
            seeds: 10,
            seed: 0,
            sets: vec![],
            jobs: 0,
        },
        traces: false,
        out: None,
    }));
    match command {
        Command::Run(args) => {
            let (table, out) = app::run(&args)?;
            print!("{table}");
            println!("results in {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { model, states } => {
            let m = MujocoPlant::load_model(model.as_deref())?;
            let report = check_model(m, &ArmParams::table_i(), states, Tolerances::default())?;
            println!("{report}");
            Ok(if report.ok() { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Plot { dir } => {
            for p in output::figures::plot_traces(&dir)? {
                println!("{}", p.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep(_) | Command::Bench(_) | Command::Merge { .. } => {
            Err(arekf_bench::Error::Usage("this subcommand is not built yet".into()))
        }
    }
}
