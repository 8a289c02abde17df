//! The closed loop of docs/loop.md, written once: plant → process noise → sensor → estimator →
//! controller → record, generic over the plant; recording goes through a [`Recorder`] whose
//! methods default to no-ops, so the maths never tangles with output.

use crate::control::{ControlOutput, Feedback, RefSample};
use crate::estimator::{Branch, Estimator, Extras, FilterError, Measurement, state_of, view4};
use crate::math::{Mat4, State, Vec2, positions};
use crate::metrics::{DivergedReason, MetricsAccumulator, RunMetrics};
use crate::plant::Plant;
use crate::scenario::{Scenario, Timing};
use crate::sensor::{Disturbance, Sensor, gaussian, stream};
use nalgebra::DMatrixView;

/// What one step of the loop produced, for traces and tests.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// Step index k + 1 (1…N).
    pub step: usize,
    /// Time t_{k+1}, s.
    pub t: f64,
    /// True state x_{k+1}.
    pub x: &'a State,
    /// The reading y_{k+1} (None on a dropout).
    pub y: Option<&'a Measurement>,
    /// Estimate x̂_{k+1}.
    pub xhat: &'a State,
    /// Covariance P_{k+1} (the (q, q̇) marginal), if the estimator has one.
    pub p: Option<DMatrixView<'a, f64>>,
    /// Reference at t_{k+1}.
    pub reference: &'a RefSample,
    /// Torque u_k held over the period ending at t_{k+1}, N·m.
    pub u: &'a Vec2,
    /// Disturbance d(t_k) held over the same period, N·m.
    pub d: &'a Vec2,
    /// The joint torque the actuators applied at t_{k+1} for the command u_k, N·m (MuJoCo's
    /// `qfrc_actuator`): equal to `u` for plain torque sources, lagged or saturated when the
    /// scenario takes the model's actuators as modelled.
    pub u_applied: &'a Vec2,
    /// Which branch of a switching filter (the AREKF) ran in this update.
    pub branch: Branch,
    /// Controller output at t_{k+1} (σ, and the next torque u_{k+1}).
    pub control: &'a ControlOutput,
    /// The plant's true joint acceleration q̈ at x_{k+1} under (u_k, d(t_k)), rad/s² (MuJoCo's
    /// `qacc`; NaN where the engine has none).
    pub qacc: &'a Vec2,
    /// The estimator's extras (d̂, m̂2, μ, its own per-step data).
    pub extras: &'a Extras,
}

/// Observer of the loop. Every method has a no-op default.
pub trait Recorder {
    /// Called once per step, after the controller.
    fn record(&mut self, _r: &StepRecord<'_>) {}
}

/// The recorder that records nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoRecord;
impl Recorder for NoRecord {}

/// Runs one episode: scenario `sc` with timing `tm`, true plant `plant`, estimator `est`
/// (reset here), noise from `seed`. `raw` is the `raw` baseline used when the controller
/// feeds back the raw measurement (it is updated with the same readings). A diverging
/// filter ends the run early and is flagged in the metrics; it is never an error.
// Never inlined: `scripts/callgrind-loop` counts the instructions of this function's calls.
#[inline(never)]
pub fn run_episode<P: Plant + ?Sized, R: Recorder>(
    sc: &Scenario,
    tm: &Timing,
    plant: &mut P,
    est: &mut dyn Estimator,
    mut raw: Option<&mut dyn Estimator>,
    seed: u64,
    rec: &mut R,
) -> RunMetrics {
    let nominal = sc.nominal.params();
    let ctrl = &sc.controller;
    let q_true = sc.noise.process_true.diag();
    let mut process = stream(seed, "process");
    let mut sensor = Sensor::new(sc.sensor, sc.noise.measurement_true.diag(), seed);
    let disturbance = Disturbance::new(sc.disturbance, seed);
    let threshold = sc.metrics.divergence_threshold;

    let x0 = State::from(sc.plant.initial_state);
    plant.set_state(&x0);
    let xhat0 = x0 + State::from(sc.estimator.x0_error);
    let p0 = Mat4::from_diagonal(&sc.estimator.p0.diag());
    est.reset(xhat0.as_slice(), view4(&p0));
    if let Some(r) = raw.as_deref_mut() {
        r.reset(xhat0.as_slice(), view4(&p0));
    }
    let feedback0 = if ctrl.feedback == Feedback::Truth { x0 } else { xhat0 };
    let mut out = ctrl.control(&nominal, &feedback0, &sc.reference.sample(0.0));
    let mut acc = MetricsAccumulator::default();
    let mut diverged = None;
    let mut last_extras = est.extras();

    for k in 0..tm.steps {
        let t = k as f64 * sc.ts;
        let t_next = (k + 1) as f64 * sc.ts;
        let u = out.u;
        // 1. Plant: hold u_k and d(t_k) over one period.
        let d = disturbance.at(t);
        plant.step_period(&u, &d);
        // 2. Process noise, then mj_forward.
        plant.perturb(&gaussian(&mut process, &q_true));
        let x = plant.state();
        let u_applied = plant.applied_torque(&u);
        // 3. Sensor.
        let y = sensor.read(&x);
        // 4. Estimator: predict with u_k, update with y_{k+1}.
        //    Only an oracle baseline is handed the true state, on its own path (before the
        //    period's step; an oracle's predict does nothing).
        if let Some(o) = est.oracle() {
            o.observe_truth(x.as_slice());
        }
        let filter = est.step(u.as_slice(), sc.ts, y.as_ref());
        if let Some(r) = raw.as_deref_mut() {
            let _ = r.predict(u.as_slice(), sc.ts);
            if let Some(z) = &y {
                let _ = r.update(z);
            }
        }
        let xhat = state_of(est.estimate());
        let p = est.covariance();
        // A filter has lost track when ‖x̂ − x‖∞ > threshold (docs/metrics.md). Baselines without a
        // covariance (`raw`, `truth`) carry no state that could run away — a noisy reading
        // is not a divergence — so for them only non-finite values count.
        let err = (xhat - x).amax();
        let lost = p.is_some() && (err.is_nan() || err > threshold);
        let reason = if plant.unstable() {
            Some(DivergedReason::MujocoWarning)
        } else if let Err(e) = filter {
            Some(match e {
                FilterError::NonFinite => DivergedReason::NonFinite,
                _ => DivergedReason::Covariance,
            })
        } else if !x.iter().chain(xhat.iter()).all(|v| v.is_finite()) {
            Some(DivergedReason::NonFinite)
        } else if lost {
            Some(DivergedReason::Threshold)
        } else {
            None
        };
        if let Some(reason) = reason {
            diverged = Some((k + 1, reason));
            break;
        }
        // 5. Controller on the fed-back state, nominal parameters, reference at t_{k+1}.
        let reference = sc.reference.sample(t_next);
        let fb = match ctrl.feedback {
            Feedback::Estimator => xhat,
            Feedback::Truth => x,
            Feedback::Raw => raw.as_deref().map_or(xhat, |r| state_of(r.estimate())),
        };
        out = ctrl.control(&nominal, &fb, &reference);
        // 6. Record.
        let diag = est.diagnostics();
        let extras = est.extras();
        let branch = if y.is_some() { extras.branch } else { Branch::None };
        let nis = if y.is_some() && diag.m > 0 { diag.nis.map(|n| n / diag.m as f64) } else { None };
        let settled = t_next >= sc.metrics.t_settle - 1e-12;
        let nees = est.nees((xhat - x).as_slice());
        acc.add(&x, &xhat, nees, nis, branch, &(positions(&x) - reference.q), settled, &out.u);
        last_extras = extras;
        let qacc = plant.true_acceleration();
        rec.record(&StepRecord {
            step: k + 1,
            t: t_next,
            x: &x,
            y: y.as_ref(),
            xhat: &xhat,
            p,
            reference: &reference,
            u: &u,
            d: &d,
            u_applied: &u_applied,
            branch,
            control: &out,
            qacc: &qacc,
            extras: &extras,
        });
    }
    let mut metrics = acc.finish(diverged);
    metrics.learned = crate::metrics::Learned {
        m2_hat: last_extras.m2_hat,
        d_hat: last_extras.d_hat.map(|d| [d[0], d[1]]),
    };
    metrics
}
