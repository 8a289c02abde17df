//! Cost of one control period of the true plant (docs/loop.md steps 1–2, Ts = 5 ms, 1 ms timestep):
//! write u to `ctrl` and d to `qfrc_applied`, take 5 plant steps, then add process noise to
//! (qpos, qvel) and recompute (`mj_forward` for MuJoCo). u comes from a cheap PD law so the
//! arm stays bounded; `control_law_alone` measures that law by itself. MuJoCo with RK4 (the shipped model's
//! integrator) and with semi-implicit Euler, and the analytic plant (RK4 on the closed-form
//! model), each on the Table I arm.
//!
//! Run: `cargo bench --bench plant -- --warm-up-time 1 --measurement-time 3`.

use arekf_bench::ArmParams;
use arekf_bench::plant::{AnalyticPlant, Integrator, MujocoPlant, Plant, PlantOverrides};
use arekf_bench::{State, Vec2};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::hint::black_box;

/// Plant steps per control period (Ts / timestep = 5 ms / 1 ms).
const SUBSTEPS: usize = 5;

/// Process-noise samples w ~ N(0, 1e-5 I4) (the `paper` scenario's Q_true), as antithetic pairs
/// (w, −w) so that cycling through them adds no net drift however long criterion runs.
fn noise() -> Vec<State> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let normal = Normal::new(0.0, 1e-5_f64.sqrt()).expect("valid normal");
    let mut w = Vec::with_capacity(1024);
    for _ in 0..512 {
        let s = State::from_fn(|_, _| normal.sample(&mut rng));
        w.push(s);
        w.push(-s);
    }
    w
}

/// A gravity-compensated PD law holding the arm at `Q_REF` (Kp = 20 N·m/rad, Kd = 5 N·m·s/rad):
/// it keeps the arm in a bounded region however long criterion runs, under the `paper`
/// scenario's constant load torque and the process noise (a constant open-loop torque does
/// not: once link 1 swings over the top it gains energy every revolution and spins up).
fn control(p: &ArmParams, x: &State) -> Vec2 {
    const Q_REF: [f64; 2] = [0.5, -0.5];
    let (q, dq) = (Vec2::new(x[0], x[1]), Vec2::new(x[2], x[3]));
    p.gravity_torque(&q) + (Vec2::from(Q_REF) - q) * 20.0 - dq * 5.0
}

/// Benchmarks one control period of `plant`: u from the control law at the current state,
/// step the plant through the period with u and d, add process noise (state write + recompute).
fn bench_period(c: &mut Criterion, name: &str, plant: &mut dyn Plant) {
    let p = ArmParams::table_i();
    let d = Vec2::new(1.0, 0.5);
    let w = noise();
    plant.set_state(&State::zeros());
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let u = control(&p, &plant.state());
            plant.step_period(black_box(&u), black_box(&d));
            plant.perturb(black_box(&w[k % w.len()]));
            k += 1;
        });
    });
    let x = plant.state();
    assert!(
        x.iter().all(|v| v.is_finite() && v.abs() < 10.0),
        "{name}: the arm left the bounded region: {x:?}"
    );
}

/// The control law alone, to subtract from the period numbers.
fn bench_control(c: &mut Criterion) {
    let p = ArmParams::table_i();
    let x = State::new(0.4, -0.3, 0.1, -0.2);
    c.bench_function("control_law_alone", |b| b.iter(|| control(black_box(&p), black_box(&x))));
}

fn mujoco(integrator: Integrator) -> MujocoPlant {
    let model = MujocoPlant::load_model(None).expect("built-in model loads");
    MujocoPlant::new(model, &PlantOverrides::default(), None, Some(integrator), SUBSTEPS)
        .expect("valid plant")
}

fn plant_period(c: &mut Criterion) {
    bench_period(c, "mujoco_rk4_period", &mut mujoco(Integrator::Rk4));
    bench_period(c, "mujoco_euler_period", &mut mujoco(Integrator::Euler));
    bench_period(c, "analytic_rk4_period", &mut AnalyticPlant::new(ArmParams::table_i(), 1e-3, SUBSTEPS));
    bench_control(c);
}

criterion_group!(benches, plant_period);
criterion_main!(benches);
