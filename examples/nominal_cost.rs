//! Cost of one process-model propagation (x⁺ and F): the MuJoCo nominal model (one `mj_step`
//! and a forward-difference Jacobian, 5 steps) against the analytic model (RK4 and its
//! chain-rule Jacobian, the filters' `rk4`; `euler` and `semi-implicit` too), counted by
//! callgrind (docs/nominal-model.md):
//!
//! ```text
//! cargo build --release --example nominal_cost
//! valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.%p \
//!   --toggle-collect='nominal_cost::propagate_*' target/release/examples/nominal_cost KIND 1000
//! ```
//!
//! `KIND` is `mujoco`, `rk4`, `euler` or `semi-implicit`; the total of the collected
//! instructions divided by the count is the cost of one propagation. Prints a checksum so the
//! work is not optimised away.

use arekf_bench::estimator::{Discretization, ProcessModel};
use arekf_bench::plant::{Integrator, JointChoice, MujocoProcess};
use arekf_bench::{Mat4, MujocoPlant, PlantOverrides, State, Vec2};
use std::hint::black_box;

/// One MuJoCo-model propagation.
#[inline(never)]
fn propagate_mujoco(model: &mut MujocoProcess, x: &State, u: &Vec2) -> (State, Mat4) {
    model.propagate_arm(x, u)
}

/// One analytic propagation.
#[inline(never)]
fn propagate_analytic(model: &ProcessModel, x: &State, u: &Vec2) -> (State, Mat4) {
    model.propagate(x, u)
}

fn main() -> arekf_bench::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        || arekf_bench::Error::Usage("usage: nominal_cost mujoco|rk4|euler|semi-implicit COUNT".into());
    let kind = args.get(1).ok_or_else(usage)?.as_str();
    let count: usize = args.get(2).and_then(|s| s.parse().ok()).ok_or_else(usage)?;
    let analytic = |discretization| ProcessModel { discretization, ..ProcessModel::default() };
    let mut sum = 0.0;
    let mut x = State::new(0.3, -0.4, 0.5, -0.2);
    let u = Vec2::new(9.0, 3.0);
    match kind {
        "mujoco" => {
            let model = MujocoPlant::load_model(None)?;
            let mut m = MujocoProcess::new(
                model,
                &JointChoice::Auto,
                &PlantOverrides::default(),
                0.005,
                Integrator::Euler,
            )?;
            for k in 0..count {
                x[0] = 0.3 + 1e-4 * k as f64;
                let (xn, f) = propagate_mujoco(&mut m, black_box(&x), black_box(&u));
                sum += xn[0] + f[(0, 2)];
            }
        }
        "rk4" | "euler" | "semi-implicit" => {
            let m = analytic(match kind {
                "rk4" => Discretization::Rk4,
                "euler" => Discretization::Euler,
                _ => Discretization::SemiImplicit,
            });
            for k in 0..count {
                x[0] = 0.3 + 1e-4 * k as f64;
                let (xn, f) = propagate_analytic(black_box(&m), black_box(&x), black_box(&u));
                sum += xn[0] + f[(0, 2)];
            }
        }
        _ => return Err(usage()),
    }
    println!("{kind} {count}: checksum {sum}");
    Ok(())
}
