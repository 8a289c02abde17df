//! Closed-loop tests (docs/loop.md, docs/metrics.md): the sliding controller's Lyapunov function along the
//! MuJoCo loop, χ² consistency of the EKF in the loop, common random numbers, the analytic
//! engine against MuJoCo, and divergence as a result rather than a crash.
//!
//! Everything here calls the library directly ([`Plan`], [`run_episode`]) with a recorder that
//! keeps what each test needs. Numbers quoted in comments were measured with the code as it was
//! when the tests were written (MuJoCo 3.17.0, RK4, timestep 1 ms, Ts = 5 ms).

use arekf_bench::ArmParams;
use arekf_bench::estimator::Estimator;
use arekf_bench::plant::make_plant;
use arekf_bench::scenario::{Grid, ScenarioSource};
use arekf_bench::testing::math::{positions, velocities};
use arekf_bench::testing::runner::{Plan, plant_spec};
use arekf_bench::{Metric, RunMetrics};
use arekf_bench::{Recorder, StepRecord, run_episode};
use arekf_bench::{State, Vec2};

/// What one step of the loop looked like, as far as these tests care.
#[derive(Debug, Clone, Copy)]
struct Step {
    /// True state x_{k+1}.
    x: State,
    /// Reading y_{k+1} (None on a dropout).
    y: Option<State>,
    /// σ as the controller computed it at t_{k+1}.
    sigma: Vec2,
    /// q_d(t_{k+1}).
    qd: Vec2,
    /// q̇_d(t_{k+1}).
    dqd: Vec2,
}

/// A recorder keeping every step.
#[derive(Debug, Default)]
struct Steps(Vec<Step>);

impl Recorder for Steps {
    fn record(&mut self, r: &StepRecord<'_>) {
        self.0.push(Step {
            x: *r.x,
            y: r.y.map(crate::support::y4),
            sigma: r.control.sigma,
            qd: r.reference.q,
            dqd: r.reference.dq,
        });
    }
}

/// A validated plan of preset `scenario` with `--set` assignments `sets`.
fn plan(scenario: &str, sets: &[&str], estimators: &[&str], seeds: std::ops::Range<u64>) -> Plan {
    let src = ScenarioSource::load(scenario).expect("preset loads");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let est = estimators.iter().map(|s| s.to_string()).collect();
    Plan::new(&arekf_bench::estimator::Registry::new(), &src, &sets, Grid::default(), est, seeds.collect())
        .expect("valid plan")
}

/// One episode of the plan's single cell, recorded by `rec`.
fn episode<R: Recorder>(plan: &Plan, estimator: &str, seed: u64, rec: &mut R) -> RunMetrics {
    let cell = &plan.cells[0];
    let sc = &cell.scenario;
    let mut est = crate::support::build_for(estimator, sc);
    let mut raw = crate::support::build_for("raw", sc);
    let mut plant = make_plant(&plant_spec(sc, &cell.timing)).expect("plant builds");
    run_episode(
        sc,
        &cell.timing,
        plant.as_mut(),
        est.as_mut(),
        Some(raw.as_mut() as &mut dyn Estimator),
        seed,
        rec,
    )
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Theorem 1 along the real loop: with the controller fed the true state and a nominal model
/// equal to the plant, V = ½ σᵀ D(q) σ strictly decreases from one control period to the next
/// whenever ‖σ‖ is well outside the boundary layer, even under a constant load ‖d‖ < k_d.
///
/// Continuous time: with the exact model, D σ̇ + C σ = −k_d s(σ) + d, and skew-symmetry of
/// Ḋ − 2C gives V̇ = −k_d σᵀ s(σ) + σᵀ d ≤ −(k_d − ‖d‖) ‖σ‖ < 0 for ‖σ‖ ≥ φ.
///
/// Discrete time: u (and with it s(σ_k)) is held over Ts, so during a period σ(t) drifts from
/// σ_k by up to Δ ≈ Ts ‖D⁻¹‖ (k_d + ‖d‖), about 0.4 rad/s here (λ_min(D) ≈ 0.12 kg·m²) —
/// eight boundary layers. Writing σ(t) = σ_k + δ, ‖δ‖ ≤ Δ:
/// V̇ ≤ −k_d (‖σ_k‖ − Δ) + ‖d‖ (‖σ_k‖ + Δ), negative over the whole period once
/// ‖σ_k‖ > Δ (k_d + ‖d‖)/(k_d − ‖d‖) ≈ 0.53 rad/s. That is the threshold used; below it the
/// sampled loop may overshoot (inside the layer the sampled gain Ts k_d/(φ λ_min(D)) > 2, so
/// σ chatters at the few-φ scale and V can grow from one sample to the next — measured: the
/// largest ‖σ_k‖ at which V_{k+1} ≥ V_k is 0.12 rad/s). The assumption ‖σ_{k+1} − σ_k‖ ≤ Δ is
/// itself checked on the steps used (measured maximum over the whole run: 0.37 rad/s).
///
/// Process noise is switched off: Theorem 1 is about the deterministic loop, and a noise kick
/// of ~1e-2 rad/s in σ per period would add a random term to ΔV unrelated to the controller.
#[test]
fn lyapunov_function_decreases_outside_the_boundary_layer_with_truth_feedback() {
    let p = plan(
        "nominal",
        &[
            "controller.feedback=truth",
            "noise.process_true=0",
            "disturbance.kind=constant",
            "disturbance.torque=[1.0, 0.5]",
            "duration=3",
        ],
        &["ekf"],
        0..1,
    );
    let sc = &p.cells[0].scenario;
    let truth = sc.plant.overrides().apply_to(&ArmParams::table_i());
    assert_eq!(truth, sc.nominal.params(), "premise: the nominal model is the plant");
    let (kd, lambda, phi, ts) = (sc.controller.kd, sc.controller.lambda, sc.controller.boundary, sc.ts);
    let dnorm = Vec2::from(sc.disturbance.torque).norm();
    assert!(dnorm < kd, "premise of Theorem 1: ‖d‖ < k_d");

    let mut rec = Steps::default();
    let m = episode(&p, "ekf", 0, &mut rec);
    assert!(!m.diverged);
    let steps = rec.0;

    // σ from the TRUE state and the reference, and V with the plant's D(q).
    let v: Vec<(Vec2, f64)> = steps
        .iter()
        .map(|s| {
            let q = positions(&s.x);
            let sigma = (velocities(&s.x) - s.dqd) + (q - s.qd) * lambda;
            assert!(
                (sigma - s.sigma).amax() <= 1e-12,
                "with truth feedback the controller's σ is the true σ: {sigma} vs {}",
                s.sigma
            );
            (sigma, 0.5 * sigma.dot(&(truth.mass_matrix(&q) * sigma)))
        })
        .collect();

    // λ_min(D(q)) over q2 (D does not depend on q1).
    let lambda_min = (0..=720)
        .map(|i| {
            let q2 = -std::f64::consts::PI + i as f64 * std::f64::consts::PI / 360.0;
            truth.mass_matrix(&Vec2::new(0.0, q2)).symmetric_eigenvalues().min()
        })
        .fold(f64::INFINITY, f64::min);
    let delta = ts * (kd + dnorm) / lambda_min;
    let threshold = delta * (kd + dnorm) / (kd - dnorm);
    assert!(threshold > phi, "the threshold is outside the boundary layer ({threshold} vs φ = {phi})");

    let mut checked = 0;
    for (k, w) in v.windows(2).enumerate() {
        let ((s0, v0), (s1, v1)) = (w[0], w[1]);
        if s0.norm() > threshold {
            checked += 1;
            assert!(
                (s1 - s0).norm() <= delta,
                "step {k}: σ moved {} in one period, more than Δ = {delta}",
                (s1 - s0).norm()
            );
            assert!(v1 < v0, "step {k}: ‖σ‖ = {} > {threshold} but V went {v0} -> {v1}", s0.norm());
        }
    }
    // The reaching phase from σ_0 ≈ (−1, −3) lasts about 40 periods (measured: 43 with ‖σ‖ > 0.5).
    assert!(checked >= 20, "only {checked} steps outside {threshold} rad/s: the test checked too little");
    // And the loop does reach the layer's neighbourhood: σ ends small.
    let tail = v[v.len() - 200..].iter().map(|(s, _)| s.norm()).fold(0.0, f64::max);
    assert!(tail < threshold, "σ not ultimately small: max ‖σ‖ over the last second {tail}");
}

/// In the `nominal` scenario (plant = model, true Q and R told to the filter) the EKF closing
/// the MuJoCo loop is χ²-consistent: ANEES ≈ 1 and ANIS ≈ 1.
///
/// Band: one 10 s run has N = 2000 steps, so an i.i.d. χ²(4N)/(4N) would have standard
/// deviation √(2/4N) ≈ 0.016 — but successive NEES values share most of their error (the
/// filter's memory), so that band is too tight. Measured over 8 seeds the per-seed ANEES has
/// a spread of s ≈ 0.043 (0.954 … 1.079: an effective ~1000 independent samples per run), the
/// per-seed ANIS s ≈ 0.011 (0.985 … 1.017; innovations are nearly white). The test asks
/// (a) each seed within [0.8, 1.25] — the usual consistency band: it tolerates a covariance
/// off by at most 25 % either way, about 5 s (ANEES) from 1 at the measured spread, so a correct
/// filter passes with margin and a clearly over- or under-confident one fails — and (b) the mean over
/// seeds within its 95 % Student-t confidence interval of 1 (t_{0.975, 7} = 2.365), i.e.
/// |mean − 1| ≤ 2.365 s / √8, using the spread actually observed. Measured means: ANEES
/// 1.001, ANIS 1.000.
#[test]
fn ekf_is_chi_square_consistent_in_the_nominal_mujoco_loop() {
    const SEEDS: u64 = 8;
    const T_975_7: f64 = 2.365;
    let p = plan("nominal", &[], &["ekf"], 0..SEEDS);
    assert_eq!(p.cells[0].timing.steps, 2000);
    let (mut anees, mut anis) = (Vec::new(), Vec::new());
    for seed in 0..SEEDS {
        let m = episode(&p, "ekf", seed, &mut arekf_bench::NoRecord);
        assert!(!m.diverged, "seed {seed} diverged");
        anees.push(m.anees);
        anis.push(m.anis);
    }
    for (name, v) in [("ANEES", &anees), ("ANIS", &anis)] {
        for (seed, x) in v.iter().enumerate() {
            assert!((0.8..=1.25).contains(x), "seed {seed}: {name} = {x} outside [0.8, 1.25] (all: {v:?})");
        }
        let (mean, sd) = mean_sd(v);
        let half = T_975_7 * sd / (SEEDS as f64).sqrt();
        assert!((mean - 1.0).abs() <= half, "{name} mean {mean} ± {half} excludes 1 (all: {v:?})");
    }
}

/// Common random numbers (docs/loop.md): two estimators in one seed see the same noise. With truth
/// feedback the plant does not depend on the estimator, so the true trajectory and every
/// reading y are bit-identical between the EKF and the AREKF runs; another seed differs.
#[test]
fn estimators_in_one_seed_see_bit_identical_measurements() {
    let p = plan("paper", &["controller.feedback=truth", "duration=1"], &["ekf", "arekf"], 3..5);
    let (mut a, mut b, mut c) = (Steps::default(), Steps::default(), Steps::default());
    episode(&p, "ekf", 3, &mut a);
    episode(&p, "arekf", 3, &mut b);
    episode(&p, "ekf", 4, &mut c);
    assert_eq!(a.0.len(), 200);
    assert_eq!(a.0.len(), b.0.len());
    for (k, (sa, sb)) in a.0.iter().zip(&b.0).enumerate() {
        let bits = |v: &State| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&sa.x), bits(&sb.x), "step {k}: true state differs");
        let (ya, yb) = (sa.y.expect("no dropouts"), sb.y.expect("no dropouts"));
        assert_eq!(bits(&ya), bits(&yb), "step {k}: reading differs");
    }
    let first_y = |s: &Steps| s.0[0].y.expect("reading");
    assert_ne!(first_y(&a), first_y(&c), "seeds 3 and 4 drew the same measurement noise");
}

/// The `analytic` engine runs and, for the built-in model, is the same ODE as MuJoCo (RK4 at
/// 1 ms on Table I): the nominal EKF's RMSE agrees between the two plants. Measured: equal to
/// ~1e-15 relative on every component; the tolerance 1e-6 leaves room for round-off growth
/// along 10 s of closed loop while failing on any real model or integrator difference (the
/// per-step RK4 error alone would be ~1e-12, and a parameter error far larger).
#[test]
fn analytic_engine_gives_the_same_ekf_rmse_as_mujoco_on_the_nominal_scenario() {
    let mj = plan("nominal", &[], &["ekf"], 0..2);
    let an = plan("nominal", &["plant.engine=analytic"], &["ekf"], 0..2);
    assert_eq!(an.cells[0].timing, mj.cells[0].timing);
    for seed in 0..2 {
        let a = episode(&mj, "ekf", seed, &mut arekf_bench::NoRecord);
        let b = episode(&an, "ekf", seed, &mut arekf_bench::NoRecord);
        assert!(!a.diverged && !b.diverged);
        assert_eq!(a.steps, b.steps);
        for i in 0..4 {
            let rel = (a.est_rmse[i] - b.est_rmse[i]).abs() / a.est_rmse[i];
            assert!(
                rel < 1e-6,
                "seed {seed} component {i}: MuJoCo {} vs analytic {}",
                a.est_rmse[i],
                b.est_rmse[i]
            );
        }
        assert!((a.anees - b.anees).abs() < 1e-6 * a.anees);
    }
}

/// A diverging filter is a result (docs/metrics.md, docs/scenarios.md): in the paper scenario the EKF (Q = 1e-9,
/// unmodelled payload and load) loses track on some seeds — measured: seeds 0, 2, 3, 4, 5, 7 of
/// 0…7, at steps 1176…1309 — which is flagged with the step, while the metrics cover exactly
/// the steps before it and are finite; the other jobs of the same batch complete.
#[test]
fn diverging_ekf_in_paper_scenario_is_flagged_with_finite_metrics_before_it() {
    let p = plan("paper", &[], &["ekf"], 0..4);
    let records = p.run_jobs(&p.jobs(), 2, None).expect("a divergence is not an error");
    assert_eq!(records.len(), 4);
    let mut diverged = 0;
    for r in &records {
        let m = &r.metrics;
        if m.diverged {
            diverged += 1;
            let step = m.diverged_step.expect("diverged_step is set");
            assert_eq!(m.steps, step - 1, "seed {}: metrics cover the steps before divergence", r.seed);
            assert!(m.steps > 0);
        } else {
            assert_eq!(m.diverged_step, None);
            assert_eq!(m.steps, 2000);
        }
        for metric in
            Metric::ALL.into_iter().filter(|m| ![Metric::RobustFraction, Metric::DivergedStep].contains(m))
        {
            assert!(m.get(metric).is_finite(), "seed {}: {metric} = {}", r.seed, m.get(metric));
        }
    }
    assert!(diverged >= 1, "expected the paper EKF to diverge on some of seeds 0..4: {records:?}");

    // The recorder saw exactly the steps the metrics cover.
    let mut rec = Steps::default();
    let m = episode(&p, "ekf", 0, &mut rec);
    assert_eq!(rec.0.len(), m.steps);
}

/// A hopeless initial estimate (x̂_0 off by 100 rad) diverges at step 1 — a flagged result
/// with no steps covered and NaN metrics, never a panic.
#[test]
fn huge_initial_estimate_error_diverges_at_step_one_without_panicking() {
    let p = plan(
        "nominal",
        &["estimator.x0_error=[100.0, 0.0, 0.0, 0.0]", "duration=1"],
        &["ekf", "arekf"],
        0..1,
    );
    for e in ["ekf", "arekf"] {
        let m = episode(&p, e, 0, &mut arekf_bench::NoRecord);
        assert!(m.diverged, "{e}: {m:?}");
        assert_eq!(m.diverged_step, Some(1), "{e}");
        assert_eq!(m.steps, 0, "{e}");
        assert!(m.est_rmse.iter().all(|v| v.is_nan()), "{e}: no steps, no RMSE: {m:?}");
    }
}

/// The `raw` baseline has no state that could run away: in positions-only sensing its
/// backward-difference velocity is noisy (√(2·1e-3)/0.005 ≈ 9 rad/s) but never "diverged".
#[test]
fn raw_baseline_with_position_sensing_is_not_flagged_diverged() {
    use arekf_bench::scenario::{Grid, ScenarioSource};
    use arekf_bench::testing::runner::Plan;
    let src = ScenarioSource::load("paper").unwrap();
    let sets = ["duration=2".to_string(), "sensor.measure=position".to_string()];
    let plan = Plan::new(
        &arekf_bench::estimator::Registry::new(),
        &src,
        &sets,
        Grid::default(),
        vec!["raw".into()],
        vec![0, 1],
    )
    .unwrap();
    for r in plan.run_jobs(&plan.jobs(), 1, None).unwrap() {
        assert!(!r.metrics.diverged, "seed {}: {:?}", r.seed, r.metrics);
        assert_eq!(r.metrics.steps, 400);
        assert!(r.metrics.est_rmse[2] > 1.0, "velocity noise really is large: {:?}", r.metrics.est_rmse);
    }
}

/// Paired comparisons never compare a truncated (diverged) run with a full one: ratio and
/// win rate use only seeds where both completed; divergence of one side is counted apart.
#[test]
fn paired_ratios_skip_diverged_seeds_and_count_them_apart() {
    use arekf_bench::RunMetrics;
    use arekf_bench::testing::aggregate::{RunRecord, aggregate};
    let run = |estimator: &str, seed: u64, rmse: f64, diverged: bool| RunRecord {
        cell: 0,
        estimator: estimator.into(),
        seed,
        metrics: RunMetrics {
            est_rmse: [rmse; 4],
            track_rmse: [rmse; 2],
            anees: 1.0,
            anis: 1.0,
            robust_fraction: f64::NAN,
            u_rms: 1.0,
            max_abs_u: 1.0,
            diverged,
            diverged_step: diverged.then_some(10),
            diverged_reason: diverged.then_some(arekf_bench::DivergedReason::Threshold),
            steps: if diverged { 9 } else { 100 },
            learned: arekf_bench::Learned::default(),
            bound: [f64::NAN; 4],
            bound_flag: arekf_bench::BoundFlag::NotApplicable,
            ljung_box: [f64::NAN; 2],
            prediction: arekf_bench::Prediction::NONE,
        },
        wall_s: 0.0,
        filter_s: 0.0,
        joints: None,
    };
    // Seed 0: both complete, b better. Seed 1: a diverged early with a small (truncated) RMSE.
    let records = vec![
        run("a", 0, 2.0, false),
        run("b", 0, 1.0, false),
        run("a", 1, 0.1, true),
        run("b", 1, 1.0, false),
    ];
    let (_, paired) = aggregate(&records, 1, &["a".to_string(), "b".to_string()]);
    let p = paired
        .iter()
        .find(|p| p.estimator == "b" && p.baseline == "a" && p.metric == Metric::EstRmseQ1)
        .unwrap();
    assert_eq!(p.ratio.n, 1, "only seed 0 is comparable");
    assert!((p.ratio.mean - 0.5).abs() < 1e-15);
    assert!((p.win_rate - 1.0).abs() < 1e-15, "b wins seed 0, the one seed both completed");
    assert_eq!((p.seeds, p.completed), (2, 1));
    assert_eq!((p.estimator_only_diverged, p.baseline_only_diverged), (0, 1), "a alone diverged on seed 1");
}
