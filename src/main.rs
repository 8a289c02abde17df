//! `arekf-bench`: the command line of the library ([`arekf_bench::main_with`]) with the
//! built-in estimators only.

fn main() -> std::process::ExitCode {
    arekf_bench::main_with(arekf_bench::Registry::new())
}
