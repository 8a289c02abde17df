//! `arekf-bench`: parse the command line, call the library, map errors to exit codes
//! (0 success, 1 a check beyond tolerance, 2 bad input).

use arekf_bench::arm::ArmParams;
use arekf_bench::check::{Tolerances, check_model};
use arekf_bench::cli::{Cli, Command, CommonArgs, RunArgs};
use arekf_bench::plant::MujocoPlant;
use arekf_bench::scenario::{Grid, GridAxis};
use arekf_bench::{app, bench, longrun, output, suite, sweep};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            say(&e.render().to_string());
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's first line (`error: …`) and where to look.
            let text = e.render().to_string();
            let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("error: bad arguments");
            eprintln!("{} (see --help)", first.trim_end());
            return ExitCode::from(2);
        }
    };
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
        force_lock: false,
    }));
    match command {
        Command::Run(args) => {
            let (table, out) = app::run(&args)?;
            say(&format!("{table}results in {}\n", out.display()));
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { model, states } => {
            if !(1..=1_000_000).contains(&states) {
                return Err(arekf_bench::Error::Usage(format!("--states {states}: allowed 1 to 1000000")));
            }
            let m = MujocoPlant::load_model(model.as_deref())?;
            let report = check_model(m, &ArmParams::table_i(), states, Tolerances::default())?;
            say(&format!("{report}\n"));
            Ok(if report.ok() { ExitCode::SUCCESS } else { ExitCode::from(1) })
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
            let opts = sweep::SweepOptions {
                threads: args.common.jobs,
                shard,
                metric: args.metric.clone(),
                resume: args.resume,
                force_lock: args.force_lock,
            };
            match sweep::sweep(&plan, &args.out, &opts)? {
                sweep::SweepOutcome::Done(report) => {
                    say(&format!("{report}results in {}\n", args.out.display()));
                    Ok(ExitCode::SUCCESS)
                }
                sweep::SweepOutcome::Stopped { done, total } => {
                    eprintln!(
                        "stopped: {done} of {total} runs are kept in {}; resume with: {}",
                        args.out.join(longrun::JOURNAL_FILE).display(),
                        longrun::resume_hint()
                    );
                    Ok(ExitCode::from(longrun::STOPPED_EXIT))
                }
            }
        }
        Command::Suite(args) => suite::command(&args, &say),
        Command::Merge { out, dirs, metric, force_lock } => {
            let text = match suite::merge(&dirs, &out, force_lock)? {
                Some(text) => text,
                None => sweep::merge(&dirs, &out, &metric, force_lock)?,
            };
            say(&text);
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
            if !(10..=10_000_000).contains(&args.steps) {
                return Err(arekf_bench::Error::Usage(format!(
                    "--steps {}: allowed 10 to 10000000",
                    args.steps
                )));
            }
            if !(1..=1000).contains(&args.repeats) {
                return Err(arekf_bench::Error::Usage(format!(
                    "--repeats {}: allowed 1 to 1000",
                    args.repeats
                )));
            }
            let plan = app::plan(&common, Grid::default())?;
            let names: Vec<&str> = args.estimators.iter().map(String::as_str).collect();
            let names = if names.is_empty() { vec!["ekf", "arekf"] } else { names };
            say(&format!("{}\n", bench::bench(&plan.cells[0], &names, args.steps, args.repeats)?));
            Ok(ExitCode::SUCCESS)
        }
    }
}
