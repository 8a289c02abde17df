//! Every knob a battery scenario (or its documentation) turns does what docs/loop.md,
//! docs/scenarios.md and docs/metrics.md say, measured in the real loop ([`run_episode`]): sensor
//! outliers (rate and size), dropouts (rate, and "no reading, hence no update"), quantization
//! (step, and its place after the noise and outliers), the step, sinusoid and random
//! disturbances (their definitions, and that the plant feels them as joint torques),
//! `controller.torque_limit`, the constant reference, and the `metrics.t_settle` boundary.
//!
//! Rates are checked against binomial bounds of ±5 standard deviations around the stated
//! probability: a correct implementation fails such a bound with probability below 1e-6 per
//! check (and the seeds are fixed, so a pass is reproducible), while a wrong rate — per reading
//! instead of per component, or doubled — lands 10 or more standard deviations away. Where the
//! knob is about the sensor or the disturbance rather than the physics, the analytic plant is
//! used (it is cheaper, and MuJoCo adds nothing to the knob).

// Exact comparisons are meant: the loop must pass these values through unchanged.
#![allow(clippy::float_cmp)]

use crate::support::Arm2;
use crate::support::crate_file;
use arekf_bench::RunMetrics;
use arekf_bench::estimator::{Branch, Estimator};
use arekf_bench::plant::make_plant;
use arekf_bench::scenario::ControllerConfig;
use arekf_bench::scenario::{DisturbanceConfig, DisturbanceKind};
use arekf_bench::scenario::{Grid, ScenarioSource};
use arekf_bench::testing::control::RefSample;
use arekf_bench::testing::math::positions;
use arekf_bench::testing::runner::{Plan, plant_spec};
use arekf_bench::testing::sensor::Disturbance;
use arekf_bench::{Mat4, State, Vec2};
use arekf_bench::{Recorder, StepRecord, run_episode};

/// One recorded step of the loop.
#[derive(Debug, Clone, Copy)]
struct Step {
    /// Step index k + 1.
    step: usize,
    /// t_{k+1}, s.
    t: f64,
    /// True state x_{k+1}.
    x: State,
    /// Reading y_{k+1}; None on a dropout.
    y: Option<State>,
    /// Estimate x̂_{k+1}.
    xhat: State,
    /// P_{k+1}.
    p: Option<Mat4>,
    /// Reference at t_{k+1}.
    reference: RefSample,
    /// u_k, held over the period ending at t_{k+1}.
    u: Vec2,
    /// d(t_k), held over the same period.
    d: Vec2,
    /// The branch recorded for this step.
    branch: Branch,
    /// u_{k+1}, computed at t_{k+1}.
    u_next: Vec2,
}

/// A recorder keeping every step.
#[derive(Debug, Default)]
struct Steps(Vec<Step>);

impl Recorder for Steps {
    fn record(&mut self, r: &StepRecord<'_>) {
        self.0.push(Step {
            step: r.step,
            t: r.t,
            x: *r.x,
            y: r.y.map(crate::support::y4),
            xhat: *r.xhat,
            p: r.p.map(arekf_bench::estimator::mat4_of),
            reference: *r.reference,
            u: *r.u,
            d: *r.d,
            branch: r.branch,
            u_next: r.control.u,
        });
    }
}

/// A validated one-cell plan of `scenario` (preset or file) with `--set` assignments `sets`.
fn plan(scenario: &str, sets: &[&str]) -> Plan {
    let src = ScenarioSource::load(scenario).unwrap_or_else(|e| panic!("{scenario}: {e}"));
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Plan::new(
        &arekf_bench::estimator::Registry::new(),
        &src,
        &sets,
        Grid::default(),
        vec!["ekf".into()],
        vec![0],
    )
    .unwrap_or_else(|e| panic!("{scenario} with {sets:?}: {e}"))
}

/// The battery scenario `name` (a file under `scenarios/suite/`).
fn battery(name: &str) -> String {
    crate_file(&format!("scenarios/suite/{name}.toml"))
}

/// One episode of `estimator` on the plan's cell with `seed`, every step recorded.
fn episode(plan: &Plan, estimator: &str, seed: u64) -> (RunMetrics, Vec<Step>) {
    let cell = &plan.cells[0];
    let sc = &cell.scenario;
    let mut est = crate::support::build_for(estimator, sc);
    let mut raw = crate::support::build_for("raw", sc);
    let mut plant = make_plant(&plant_spec(sc, &cell.timing)).expect("plant builds");
    let mut rec = Steps::default();
    let m = run_episode(
        sc,
        &cell.timing,
        plant.as_mut(),
        est.as_mut(),
        Some(raw.as_mut() as &mut dyn Estimator),
        seed,
        &mut rec,
    );
    assert!(!m.diverged, "premise: the run completes ({:?})", m.diverged_reason);
    assert_eq!(rec.0.len(), cell.timing.steps);
    (m, rec.0)
}

/// `count` out of `n` trials is within 5 standard deviations of a binomial(n, p).
fn assert_binomial(what: &str, count: usize, n: usize, p: f64) {
    let mean = n as f64 * p;
    let sd = (n as f64 * p * (1.0 - p)).sqrt();
    let (lo, hi) = (mean - 5.0 * sd, mean + 5.0 * sd);
    assert!(
        (lo..=hi).contains(&(count as f64)),
        "{what}: {count} of {n}, expected {mean:.1} ± 5·{sd:.1} (binomial, p = {p})"
    );
}

/// The `outliers` battery scenario: each reading component, independently, is off by exactly
/// ±`outlier_size` with probability `outlier_probability`, either sign equally likely
/// (docs/loop.md step 3, docs/decisions.md "Faults"). With the true measurement noise off, y − x is
/// the fault itself, so every component of every reading is classified exactly. The battery's
/// p = 0.01 over its 10 s (8 000 components) and a denser p = 0.2 in position mode (2 components
/// per reading; the unmeasured velocity slots must stay untouched) are both counted.
#[test]
fn outliers_hit_each_reading_component_at_the_stated_rate_and_size() {
    for (sets, p, size, m) in [
        (vec!["noise.measurement_true=0"], 0.01, 0.5, 4),
        (
            vec![
                "noise.measurement_true=0",
                "sensor.outlier_probability=0.2",
                "sensor.outlier_size=0.125",
                "sensor.measure=position",
                "duration=2",
            ],
            0.2,
            0.125,
            2,
        ),
    ] {
        let mut sets = sets;
        sets.push("plant.engine=analytic");
        let pl = plan(&battery("outliers"), &sets);
        let sc = &pl.cells[0].scenario;
        assert_eq!((sc.sensor.outlier_probability, sc.sensor.outlier_size), (p, size));
        let (_, steps) = episode(&pl, "ekf", 0);
        let (mut n, mut hits, mut positive) = (0, 0, 0);
        for s in &steps {
            let y = s.y.expect("no dropouts in this scenario");
            for i in 0..4 {
                let e = y[i] - s.x[i];
                if i >= m {
                    assert_eq!(y[i], 0.0, "step {}: unmeasured component {i} is not zero", s.step);
                    continue;
                }
                n += 1;
                if e == 0.0 {
                    continue;
                }
                assert!(
                    (e.abs() - size).abs() <= 1e-12,
                    "step {} component {i}: reading off by {e}, not 0 or ±{size}",
                    s.step
                );
                hits += 1;
                positive += usize::from(e > 0.0);
            }
        }
        assert_eq!(n, steps.len() * m);
        assert_binomial("outlier components", hits, n, p);
        assert_binomial("positive outliers among the outliers", positive, hits, 0.5);
    }
}

/// The `dropouts` battery scenario: a whole reading is missed with probability
/// `dropout_probability` (0.2, over 2 000 readings), and a missed reading means "no reading,
/// hence no update" (docs/loop.md step 4): the recorded estimate and covariance are exactly the
/// EKF's prediction from the previous step with the held torque — checked by replaying that
/// prediction on a fresh EKF — while a step with a reading is not (the update moved it).
#[test]
fn dropouts_skip_the_update_at_the_stated_rate() {
    let pl = plan(&battery("dropouts"), &["plant.engine=analytic"]);
    let sc = &pl.cells[0].scenario;
    assert_eq!(sc.sensor.dropout_probability, 0.2);
    let (_, steps) = episode(&pl, "ekf", 1);
    let dropped = steps.iter().filter(|s| s.y.is_none()).count();
    assert_binomial("dropped readings", dropped, steps.len(), 0.2);

    let mut replay = crate::support::build_for("ekf", sc);
    let (mut moved_by_update, mut updates) = (0, 0);
    for w in steps.windows(2) {
        let (prev, s) = (&w[0], &w[1]);
        replay.reset4(&prev.xhat, &prev.p.expect("the EKF has a covariance"));
        replay.predict4(&s.u).expect("prediction succeeds");
        let same = replay.x4() == s.xhat && Some(replay.p4()) == s.p;
        if s.y.is_none() {
            assert!(same, "step {}: a dropout must leave the prediction alone", s.step);
            assert_eq!(s.branch, Branch::None, "step {}: no update, no branch", s.step);
        } else {
            updates += 1;
            moved_by_update += usize::from(!same);
        }
    }
    assert_eq!(moved_by_update, updates, "every reading must update the estimate");
}

/// Fault settings never shift the noise (docs/decisions.md "Noise"): with the controller fed the true
/// state, the true trajectory does not depend on the readings, so two runs that differ only in
/// their fault settings see the same x; their readings must then differ only where a fault
/// acted — by exactly ±outlier_size on the hit components — and the dropout draws must not move
/// the noise of the readings that arrive.
#[test]
fn sensor_faults_never_shift_the_measurement_noise() {
    let base = ["plant.engine=analytic", "controller.feedback=truth", "duration=2"];
    let clean = plan("nominal", &base);
    let mut sets = base.to_vec();
    sets.extend([
        "sensor.outlier_probability=0.1",
        "sensor.outlier_size=0.25",
        "sensor.dropout_probability=0.3",
    ]);
    let faulty = plan("nominal", &sets);
    let (_, a) = episode(&clean, "ekf", 2);
    let (_, b) = episode(&faulty, "ekf", 2);
    let (mut compared, mut hit, mut dropped) = (0, 0, 0);
    for (sa, sb) in a.iter().zip(&b) {
        assert_eq!(sa.x, sb.x, "step {}: truth feedback makes x independent of the sensor", sa.step);
        let ya = sa.y.expect("no faults in the clean run");
        let Some(yb) = sb.y else {
            dropped += 1;
            continue;
        };
        for i in 0..4 {
            let diff = yb[i] - ya[i];
            assert!(
                diff == 0.0 || (diff.abs() - 0.25).abs() <= 1e-12,
                "step {} component {i}: the faults moved the reading by {diff}",
                sa.step
            );
            compared += 1;
            hit += usize::from(diff != 0.0);
        }
    }
    // 400 readings, 30% dropped, 10% of the remaining components hit (about 120 and 110).
    assert!(
        compared > 1000 && hit > 50 && dropped > 50,
        "premise: both kinds of fault acted ({compared} compared, {hit} hit, {dropped} dropped)"
    );
}

/// The `quantized` battery scenario rounds the position readings to multiples of the step
/// (2π/4096 rad) and leaves the velocity readings alone. With the noise off the reading is
/// exactly round(q/step)·step, within step/2 of the truth. With noise and outliers on, the
/// positions are still exact multiples: quantization comes last, after the noise and the
/// outliers (the order of `Sensor::read`: y = h(x) + v, then outliers, then quantization).
#[test]
fn quantization_rounds_positions_to_the_step_after_noise_and_outliers() {
    let step = std::f64::consts::TAU / 4096.0;
    let pl =
        plan(&battery("quantized"), &["plant.engine=analytic", "noise.measurement_true=0", "duration=2"]);
    assert_eq!(pl.cells[0].scenario.sensor.quantization, step);
    let (_, steps) = episode(&pl, "ekf", 0);
    let mut distinct = std::collections::BTreeSet::new();
    for s in &steps {
        let y = s.y.expect("no dropouts");
        for i in 0..2 {
            assert_eq!(
                y[i],
                (s.x[i] / step).round() * step,
                "step {}: q{} not rounded to the step",
                s.step,
                i + 1
            );
            assert!((y[i] - s.x[i]).abs() <= step / 2.0 + 1e-15);
            distinct.insert((y[i] / step).round() as i64);
        }
        assert_eq!((y[2], y[3]), (s.x[2], s.x[3]), "step {}: velocities are not quantized", s.step);
    }
    assert!(distinct.len() > 100, "premise: the arm moved over many steps ({})", distinct.len());

    let pl = plan(
        &battery("quantized"),
        &["plant.engine=analytic", "duration=2", "sensor.outlier_probability=0.2", "sensor.outlier_size=0.5"],
    );
    let (_, steps) = episode(&pl, "ekf", 0);
    let mut far = 0;
    for s in &steps {
        let y = s.y.expect("no dropouts");
        for i in 0..2 {
            let n = y[i] / step;
            assert!(
                (n - n.round()).abs() < 1e-9,
                "step {}: q{} reading {} is not a multiple",
                s.step,
                i + 1,
                y[i]
            );
            far += usize::from((y[i] - s.x[i]).abs() > 0.25);
        }
        assert_ne!(y[2], (y[2] / step).round() * step, "step {}: a velocity reading got quantized", s.step);
    }
    assert!(far > 50, "premise: outliers acted ({far})");
}

/// Steps of `steps` replayed on a fresh plant of the same scenario: from x_k with (u_k, d_k)
/// the plant reaches exactly the recorded x_{k+1} (process noise off), from x_k with
/// (u_k + d_k, 0) the same state to rounding (d is a joint torque beside u, same sign), and
/// from x_k with (u_k, 0) a different state wherever d_k ≠ 0 (the plant feels d).
fn assert_plant_feels_d(pl: &Plan, steps: &[Step], exact: f64) {
    let cell = &pl.cells[0];
    let mut plant = make_plant(&cell.plant_spec()).expect("plant");
    let mut x = State::from(cell.scenario.plant.initial_state);
    let mut felt = 0;
    for s in steps {
        let run = |plant: &mut Box<dyn arekf_bench::plant::Plant + Send>, u: Vec2, d: Vec2| {
            plant.set_state(&x);
            plant.step_period(&u, &d);
            plant.perturb(&State::zeros());
            plant.state()
        };
        let with_d = run(&mut plant, s.u, s.d);
        assert!((with_d - s.x).amax() <= exact, "step {}: replay {with_d} vs loop {}", s.step, s.x);
        let summed = run(&mut plant, s.u + s.d, Vec2::zeros());
        assert!((summed - s.x).amax() <= 1e-9, "step {}: d is not a torque beside u", s.step);
        if s.d != Vec2::zeros() {
            let without = run(&mut plant, s.u, Vec2::zeros());
            assert_ne!(without, s.x, "step {}: the plant did not feel d = {}", s.step, s.d);
            felt += 1;
        }
        x = s.x;
    }
    assert!(felt > 0, "premise: some d was not zero");
}

/// The `load-sinusoid` battery scenario: d_i(t) = amplitude_i sin(2π f t) with f =
/// `frequency_hz` in hertz (0.5 Hz: period 2 s), held over each period from t_k, and felt by the
/// plant (replayed on MuJoCo, the battery's engine). Checked against the formula, and against
/// what the formula means: the peak is the amplitude, reached a quarter period after 0, and
/// d repeats after 1/f seconds (a reading of `frequency_hz` as rad/s would repeat after 4π s).
#[test]
fn sinusoid_disturbance_has_its_amplitude_and_frequency_in_hertz() {
    let pl = plan(&battery("load-sinusoid"), &["noise.process_true=0", "duration=4"]);
    let sc = &pl.cells[0].scenario;
    let (amp, f) = (Vec2::from(sc.disturbance.amplitude), sc.disturbance.frequency_hz);
    assert_eq!((sc.disturbance.kind, amp, f), (DisturbanceKind::Sinusoid, Vec2::new(1.0, 0.5), 0.5));
    let (_, steps) = episode(&pl, "ekf", 0);
    for s in &steps {
        let tk = (s.step - 1) as f64 * sc.ts;
        assert_eq!(s.d, amp * (std::f64::consts::TAU * f * tk).sin(), "step {}", s.step);
    }
    // t = 0.5 s (k = 100) is a quarter period: d = amplitude; one period (400 steps) later d repeats.
    assert!((steps[100].d - amp).amax() < 1e-12, "peak {} at t = 0.5 s", steps[100].d);
    let peak = steps.iter().map(|s| s.d[0].abs()).fold(0.0, f64::max);
    assert!((peak - 1.0).abs() < 1e-12, "peak |d1| {peak}");
    for k in 0..400 {
        assert!((steps[k].d - steps[k + 400].d).amax() < 1e-9, "not periodic with 1/f at step {k}");
    }
    assert_plant_feels_d(&pl, &steps[..200], 1e-9);
}

/// A step disturbance is 0 before t0 and `torque` from t0 on (d = torque for t ≥ t0), felt by
/// the plant. The onset is checked on a grid point t0 = 0.5 s, and with Ts = 9 ms and
/// t0 = 27 ms: 3 × 0.009 is 0.026999999999999996 in floating point, so a bare `t >= t0` would
/// start the step one period late (the same boundary `metrics.t_settle` already treats with a
/// tolerance).
#[test]
fn step_disturbance_switches_on_at_t0() {
    for (ts, t0, onset) in [(0.005, 0.5, 100), (0.009, 0.027, 3)] {
        let pl = plan(
            "nominal",
            &[
                "plant.engine=analytic",
                "noise.process_true=0",
                "duration=0.9",
                &format!("ts={ts}"),
                "disturbance.kind=step",
                "disturbance.torque=[2, -1]",
                &format!("disturbance.t0={t0}"),
            ],
        );
        let (_, steps) = episode(&pl, "ekf", 0);
        for s in &steps {
            let k = s.step - 1;
            let want = if k >= onset { Vec2::new(2.0, -1.0) } else { Vec2::zeros() };
            assert_eq!(s.d, want, "Ts = {ts}, t0 = {t0}: d(t_{k}) at t_k = {}", k as f64 * ts);
        }
        assert_plant_feels_d(&pl, &steps, 0.0);
    }
}

/// The `random` disturbance (docs/decisions.md): |d_i| ≤ bound_i by construction, band-limited
/// to `bandwidth` Hz, proportional to `bound`, drawn from the seed, and exactly what the loop
/// holds over each period. Band limit, both ways: a signal whose frequencies are at most
/// B = 2π·bandwidth rad/s and which is bounded by b has |ḋ| ≤ B·b (Bernstein's inequality), so
/// the largest slope over 100 s must stay below it; and the RMS of ḋ over the RMS of d (the
/// power-weighted mean angular frequency) must lie above bandwidth (rad/s), which it could
/// not if `bandwidth` were read as rad/s. Measured here (seeds 0 and 1, bandwidth 2 Hz): peak
/// |d_i| 0.77–0.94 of the bound, slope up to 0.43–0.55 of B·b, RMS ratio 6.9–9.0 rad/s.
#[test]
fn random_disturbance_is_bounded_band_limited_and_scales_with_bound() {
    let cfg = DisturbanceConfig {
        kind: DisturbanceKind::Random,
        bound: [1.0, 0.5],
        bandwidth: 2.0,
        ..Default::default()
    };
    let omega = std::f64::consts::TAU * cfg.bandwidth;
    let h = 1e-3;
    for seed in [0, 1] {
        let d = Disturbance::new(cfg, seed);
        let doubled = Disturbance::new(DisturbanceConfig { bound: [2.0, 1.0], ..cfg }, seed);
        let (mut peak, mut slope, mut sum_d2, mut sum_dd2) = ([0.0_f64; 2], [0.0_f64; 2], [0.0; 2], [0.0; 2]);
        let mut prev = d.at(0.0);
        for k in 1..=100_000 {
            let t = k as f64 * h;
            let now = d.at(t);
            assert_eq!(doubled.at(t), now * 2.0, "seed {seed}: d is not proportional to the bound");
            for i in 0..2 {
                let b = cfg.bound[i];
                assert!(now[i].abs() <= b, "seed {seed}: |d{}({t})| = {} beyond {b}", i + 1, now[i]);
                let rate = (now[i] - prev[i]) / h;
                peak[i] = peak[i].max(now[i].abs() / b);
                slope[i] = slope[i].max(rate.abs() / (omega * b));
                sum_d2[i] += now[i] * now[i];
                sum_dd2[i] += rate * rate;
            }
            prev = now;
        }
        for i in 0..2 {
            let ratio = (sum_dd2[i] / sum_d2[i]).sqrt();
            eprintln!(
                "seed {seed} joint {}: peak {:.3} slope {:.3} rms ratio {ratio:.2}",
                i + 1,
                peak[i],
                slope[i]
            );
            assert!(peak[i] > 0.4, "seed {seed}: d{} never comes near its bound ({})", i + 1, peak[i]);
            assert!(slope[i] <= 1.0 + 1e-6, "seed {seed}: d{} is faster than {} Hz", i + 1, cfg.bandwidth);
            assert!(
                ratio > cfg.bandwidth && ratio < omega,
                "seed {seed}: d{} RMS frequency {ratio} rad/s",
                i + 1
            );
        }
        assert_ne!(d.at(1.0), Disturbance::new(cfg, seed + 7).at(1.0), "the seed draws the profile");
    }

    // In the loop: the held d is the seed's profile at t_k, and the plant feels it.
    let pl = plan(
        "nominal",
        &[
            "plant.engine=analytic",
            "noise.process_true=0",
            "duration=1",
            "disturbance.kind=random",
            "disturbance.bound=[1, 0.5]",
            "disturbance.bandwidth=2",
        ],
    );
    let sc = &pl.cells[0].scenario;
    let (_, steps) = episode(&pl, "ekf", 3);
    let profile = Disturbance::new(sc.disturbance, 3);
    for s in &steps {
        assert_eq!(s.d, profile.at((s.step - 1) as f64 * sc.ts), "step {}", s.step);
    }
    assert_plant_feels_d(&pl, &steps, 0.0);
}

/// `controller.torque_limit` clips each joint's torque to [−limit, limit] (docs/loop.md): the
/// torque the controller hands to the plant is exactly the unlimited eq. (26) torque, computed
/// again here from the recorded estimate and reference, clamped per component; it is held over
/// the next period; the limit is reached (the paper's load and payload need more than 4 N·m
/// at times), and `max_abs_u` is then the limit.
#[test]
fn torque_limit_clips_each_joint_torque_and_is_reached() {
    let lim = 4.0;
    let pl = plan("paper", &["duration=3", &format!("controller.torque_limit={lim}")]);
    let sc = &pl.cells[0].scenario;
    let nominal = sc.nominal.params();
    let unlimited = ControllerConfig { torque_limit: None, ..sc.controller };
    let (m, steps) = episode(&pl, "ekf", 0);
    let mut clipped = [0, 0];
    for w in steps.windows(2) {
        let s = &w[0];
        let free = unlimited.control(&nominal, &s.xhat, &s.reference).u;
        assert_eq!(s.u_next, free.map(|v| v.clamp(-lim, lim)), "step {}", s.step);
        assert_eq!(w[1].u, s.u_next, "step {}: the plant gets the clipped torque", s.step);
        for i in 0..2 {
            assert!(s.u_next[i].abs() <= lim);
            clipped[i] += usize::from(free[i].abs() > lim);
        }
    }
    assert!(clipped[0] + clipped[1] > 10, "premise: the limit was active ({clipped:?})");
    assert_eq!(m.max_abs_u, lim);
}

/// `reference.kind = "constant"` holds q_d = `setpoint` with q̇_d = q̈_d = 0 at every step
/// (whatever the sinusoid's keys say), and the loop regulates the arm to it. To see the
/// reference and the controller alone, the controller is fed the true state and the process
/// noise is off (its random walk of ~3e-3 rad per period, and with estimator feedback the
/// filter's ~1e-2 rad error, would keep the arm moving by about a centiradian): the
/// tracking error over the last second is then below 1e-2 rad (measured 2.3e-3 rad, the
/// sampled boundary layer's chatter; a sinusoidal q_d would leave errors of ~1 rad).
#[test]
fn constant_reference_holds_the_setpoint_with_zero_derivatives() {
    let pl = plan(
        "nominal",
        &[
            "reference.kind=constant",
            "reference.setpoint=[0.5, -0.3]",
            "reference.amplitude=[2, 2]",
            "noise.process_true=0",
            "controller.feedback=truth",
            "duration=4",
        ],
    );
    let sc = &pl.cells[0].scenario;
    let setpoint = Vec2::new(0.5, -0.3);
    assert_eq!(sc.reference.sample(0.0).q, setpoint);
    let (_, steps) = episode(&pl, "ekf", 0);
    for s in &steps {
        assert_eq!(
            (s.reference.q, s.reference.dq, s.reference.ddq),
            (setpoint, Vec2::zeros(), Vec2::zeros()),
            "step {}",
            s.step
        );
    }
    let tail =
        steps[steps.len() - 200..].iter().map(|s| (positions(&s.x) - setpoint).amax()).fold(0.0, f64::max);
    eprintln!("constant reference: max |q − q_d| over the last second {tail:.2e}");
    assert!(tail < 1e-2, "the arm does not settle at the set-point: {tail} rad");
}

/// `track_rmse` is taken over exactly the steps with t_k ≥ `metrics.t_settle` (docs/metrics.md),
/// boundary step included. The run starts at rest at 0 while q_d(0) = (0, 1) rad, so the
/// tracking error changes a lot from step to step early on and the boundary step moves the
/// value: the metric must equal the RMS over steps from the boundary on, and differ from the
/// RMS without it. Boundaries: t_settle = 0 (every step), a grid point, the last step alone,
/// Ts = 9 ms with t_settle = 27 ms (3 × 0.009 is just below 0.027 in floating point), and a
/// t_settle past the end (no step: NaN, "empty").
#[test]
fn track_rmse_covers_exactly_the_steps_from_t_settle_on() {
    for (ts, t_settle, first) in
        [(0.005, 0.0, 1), (0.005, 0.05, 10), (0.005, 0.1, 20), (0.009, 0.027, 3), (0.005, 0.105, 21)]
    {
        let duration = if ts == 0.005 { 0.1 } else { 0.09 };
        let pl = plan(
            "nominal",
            &[
                "plant.engine=analytic",
                &format!("ts={ts}"),
                &format!("duration={duration}"),
                &format!("metrics.t_settle={t_settle}"),
            ],
        );
        let (m, steps) = episode(&pl, "ekf", 0);
        let rms = |from: usize| -> [f64; 2] {
            let e: Vec<Vec2> =
                steps.iter().filter(|s| s.step >= from).map(|s| positions(&s.x) - s.reference.q).collect();
            std::array::from_fn(|i| (e.iter().map(|v| v[i] * v[i]).sum::<f64>() / e.len() as f64).sqrt())
        };
        if first > steps.len() {
            assert!(m.track_rmse.iter().all(|v| v.is_nan()), "t_settle past the end: {:?}", m.track_rmse);
            continue;
        }
        let (with, without) = (rms(first), rms(first + 1));
        for i in 0..2 {
            assert!(
                (m.track_rmse[i] - with[i]).abs() <= 1e-12 * with[i],
                "Ts = {ts}, t_settle = {t_settle}: track_rmse_q{} = {} but the RMS from step {first} is {}",
                i + 1,
                m.track_rmse[i],
                with[i]
            );
            if first < steps.len() {
                assert!(
                    (without[i] - with[i]).abs() > 1e-6 * with[i],
                    "the boundary step does not move q{}'s RMS: the case cannot tell",
                    i + 1
                );
            }
        }
        assert!(
            steps[first - 1].t >= t_settle - 1e-12 && (first == 1 || steps[first - 2].t < t_settle - 1e-12)
        );
    }
}
