use super::common::normal_state;
use crate::support::Arm2;
use arekf_bench::ArmParams;
use arekf_bench::estimator::{Discretization, Ekf, Estimator, EstimatorConfig, MeasureMode, Measurement};
use arekf_bench::plant::{AnalyticPlant, Plant};
use arekf_bench::{Mat4, State, Vec2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// z for the 97.5 % quantile of the standard normal.
const Z975: f64 = 1.959_963_984_540_054;

/// Wilson–Hilferty approximation of the χ² quantile with `k` degrees of freedom at the
/// standard-normal quantile `z`.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Monte Carlo NEES/NIS statistics.
#[derive(Debug)]
struct Consistency {
    /// Fraction of steps whose M-run average NEES lies in the two-sided 95% band.
    inside: f64,
    /// Fraction of steps whose average NEES is above / below the band.
    above: f64,
    below: f64,
    /// Mean NEES / 4 over all runs and steps (1 for a consistent filter).
    anees: f64,
    /// Mean NIS / m over all runs and steps.
    anis: f64,
    /// The 95 % band of ε̄ₖ/4 at one step, for M runs.
    band: (f64, f64),
}

fn monte_carlo(
    seed0: u64,
    runs: usize,
    steps: usize,
    q: f64,
    discretization: Discretization,
    mode: MeasureMode,
) -> Consistency {
    let nominal = ArmParams::table_i();
    let cfg = EstimatorConfig {
        process: arekf_bench::estimator::ProcessModel { params: nominal, ts: 0.005, discretization },
        q: State::repeat(q),
        r: State::repeat(1e-3),
        mode,
    };
    let p0 = Mat4::identity() * 1e-2;
    let mut sum_nees = vec![0.0; steps];
    let (mut total_nees, mut total_nis) = (0.0, 0.0);
    for run in 0..runs {
        let seed = seed0 + run as u64;
        let mut init_rng = ChaCha8Rng::seed_from_u64(seed * 3);
        let mut w_rng = ChaCha8Rng::seed_from_u64(seed * 3 + 1);
        let mut v_rng = ChaCha8Rng::seed_from_u64(seed * 3 + 2);
        let mut plant = AnalyticPlant::new(nominal, 0.001, 5);
        plant.set_state(&State::zeros());
        let mut ekf = Ekf::new(&cfg);
        ekf.reset4(&normal_state(&mut init_rng, &State::repeat(0.1)), &p0);
        for (k, sum) in sum_nees.iter_mut().enumerate() {
            let t = k as f64 * 0.005;
            let x = plant.state();
            let u = nominal.gravity_torque(&Vec2::new(x[0], x[1]))
                + Vec2::new(0.3 * (1.0 * t).sin(), 0.2 * (1.3 * t).cos());
            plant.step_period(&u, &Vec2::zeros());
            plant.perturb(&normal_state(&mut w_rng, &State::repeat(1e-5_f64.sqrt())));
            let truth = plant.state();
            let mut y = truth + normal_state(&mut v_rng, &State::repeat(1e-3_f64.sqrt()));
            if mode == MeasureMode::Position {
                y[2] = 0.0;
                y[3] = 0.0;
            }
            ekf.predict4(&u).unwrap();
            ekf.update(&Measurement::new(mode, &y.as_slice()[..mode.dim()])).unwrap();
            let e = ekf.x4() - truth;
            let nees = e.dot(&ekf.p4().cholesky().unwrap().solve(&e));
            *sum += nees;
            total_nees += nees;
            total_nis += ekf.nis4() / mode.dim() as f64;
        }
    }
    let dof = 4.0 * runs as f64;
    let lo = chi2_quantile(dof, -Z975) / runs as f64;
    let hi = chi2_quantile(dof, Z975) / runs as f64;
    let n = steps as f64;
    let avg = sum_nees.iter().map(|s| s / runs as f64);
    let above = avg.clone().filter(|a| *a > hi).count() as f64 / n;
    let below = avg.filter(|a| *a < lo).count() as f64 / n;
    Consistency {
        inside: 1.0 - above - below,
        above,
        below,
        anees: total_nees / (4.0 * runs as f64 * n),
        anis: total_nis / (runs as f64 * n),
        band: (lo / 4.0, hi / 4.0),
    }
}

/// Wilson–Hilferty reproduces tabulated χ² quantiles (χ²₄(0.975) = 11.143, χ²₂₀₀(0.025) =
/// 162.728, χ²₂₀₀(0.975) = 241.058) to 0.5 % at 4 and 0.01 % at 200 degrees of freedom.
#[test]
fn wilson_hilferty_matches_chi2_tables() {
    assert!((chi2_quantile(4.0, Z975) / 11.143 - 1.0).abs() < 5e-3);
    assert!((chi2_quantile(200.0, -Z975) / 162.728 - 1.0).abs() < 1e-4);
    assert!((chi2_quantile(200.0, Z975) / 241.058 - 1.0).abs() < 1e-4);
}

/// M = 100 runs of N = 2000 steps (T = 10 s, docs/scenarios.md).
const RUNS: usize = 100;
const STEPS: usize = 2000;
/// Required fraction of steps inside the per-step 95 % band. It is 0.95 in expectation; the
/// fraction over N = 2000 time-correlated steps scatters around it (0.934–0.959 over six
/// disjoint seed sets for the full-mode Euler filter), while a filter told Q off by a factor
/// of 2 either way lands 0.4–4 % inside (see the control test below).
const MIN_INSIDE: f64 = 0.90;

fn report(label: &str, c: &Consistency) {
    let pooled = 4.0 * (RUNS * STEPS) as f64;
    let pooled_band = (chi2_quantile(pooled, -Z975) / pooled, chi2_quantile(pooled, Z975) / pooled);
    eprintln!(
        "{label}: {:.1} % of steps inside the per-step band [{:.3}, {:.3}] ({:.1} % above, {:.1} % below); \
         ANEES {:.4} (pooled 4MN band [{:.4}, {:.4}], not asserted: serial correlation), ANIS {:.4}",
        100.0 * c.inside,
        c.band.0,
        c.band.1,
        100.0 * c.above,
        100.0 * c.below,
        c.anees,
        pooled_band.0,
        pooled_band.1,
        c.anis
    );
}

/// The EKF with the default Euler process model, full measurements, told the true Q and R,
/// on its own (nominal, analytic RK4) plant is χ²-consistent: the M-run average NEES lies in
/// its two-sided 95 % band (4M degrees of freedom) at ≥ 90 % of the 2000 steps (≈ 95 %
/// expected). Euler's model error (≈ Ts²/2·|q̈| ≈ 1e-5 rad per step, against √Q ≈ 3e-3) is
/// invisible here because the velocities are measured.
#[test]
fn ekf_is_chi2_consistent_on_its_own_model() {
    let c = monte_carlo(1000, RUNS, STEPS, 1e-5, Discretization::Euler, MeasureMode::Full);
    report("ekf euler full", &c);
    assert!(c.inside >= MIN_INSIDE, "{c:?}");
}

/// In position-only mode the EKF is χ²-consistent with the RK4 process model (≥ 90 % of
/// steps in the per-step 95 % band) — but not with Euler: there the velocities are inferred
/// through the model, Euler's missing Ts²/2·q̈ position term biases them, and the filter is
/// optimistic (average NEES above the band at well over the 2.5 % expected; ANEES > 1).
#[test]
fn position_only_ekf_is_consistent_with_rk4_and_optimistic_with_euler() {
    let rk4 = monte_carlo(1000, RUNS, STEPS, 1e-5, Discretization::Rk4, MeasureMode::Position);
    report("ekf rk4 position", &rk4);
    assert!(rk4.inside >= MIN_INSIDE, "{rk4:?}");
    let euler = monte_carlo(1000, RUNS, STEPS, 1e-5, Discretization::Euler, MeasureMode::Position);
    report("ekf euler position", &euler);
    assert!(euler.above > 0.05 && euler.anees > 1.0, "{euler:?}");
}

/// The consistency criterion has teeth: a filter told Q/2 (optimistic) or 2Q (pessimistic)
/// fails it, with the average NEES above resp. below the band at most steps.
#[test]
fn consistency_check_rejects_a_filter_told_the_wrong_q() {
    let low = monte_carlo(1000, RUNS, STEPS, 5e-6, Discretization::Euler, MeasureMode::Full);
    report("ekf told Q/2", &low);
    assert!(low.inside < MIN_INSIDE && low.above > 0.5, "{low:?}");
    let high = monte_carlo(1000, RUNS, STEPS, 2e-5, Discretization::Euler, MeasureMode::Full);
    report("ekf told 2Q", &high);
    assert!(high.inside < MIN_INSIDE && high.below > 0.5, "{high:?}");
}
