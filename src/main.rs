//! `arekf-bench`: parse the command line, call the library, map errors to exit codes
//! (0 success, 1 a check beyond tolerance, 2 bad input).

use arekf_bench::cli::{Cli, Command, CommonArgs, RunArgs};
use arekf_bench::scenario::{Grid, GridAxis};
use arekf_bench::{app, bench, check, output, sweep};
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

/// Writes to stdout; a closed pipe (`| head`) is not an error — the results are on disk.
fn say(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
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
            say(&format!("{table}results in {}\n", out.display()));
            Ok(ExitCode::SUCCESS)
        }
        Command::Check(args) => {
            let (stdout, ok) = check::run(&args)?;
            say(&stdout);
            Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Command::Plot { dir } => {
            for p in output::figures::plot_traces(&dir)? {
                say(&format!("{}\n", p.display()));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep(args) => {
            let mut grid = Grid::default();
            for g in &args.grids {
                grid.axes.push(GridAxis::parse(g)?);
            }
            let shard = args.shard.as_deref().map(sweep::parse_shard).transpose()?;
            let plan = app::plan(&args.common, grid)?;
            let report = sweep::sweep(&plan, &args.out, args.common.jobs, shard, &args.metric)?;
            say(&format!("{report}results in {}\n", args.out.display()));
            Ok(ExitCode::SUCCESS)
        }
        Command::Merge { out, dirs, metric } => {
            say(&sweep::merge(&dirs, &out, &metric)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => {
            let common = CommonArgs {
                scenario: args.scenario.clone(),
                estimators: vec!["ekf".into()],
                seeds: 1,
                seed: 0,
                sets: args.sets.clone(),
                jobs: 1,
            };
            let plan = app::plan(&common, Grid::default())?;
            let names: Vec<&str> = args.estimators.iter().map(String::as_str).collect();
            let names = if names.is_empty() { vec!["ekf", "arekf"] } else { names };
            say(&format!("{}\n", bench::bench(&plan.cells[0], &names, args.steps, args.repeats)?));
            Ok(ExitCode::SUCCESS)
        }
    }
}
