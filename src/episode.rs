//! The closed loop of docs/loop.md, written once: plant → process noise → sensor → estimator →
//! controller → record, generic over the plant; recording goes through a [`Recorder`] whose
//! methods default to no-ops, so the maths never tangles with output.

use crate::bound::{BoundMode, Crb, rk4_period_jacobian};
use crate::control::{ControlOutput, Feedback, RefSample};
use crate::estimator::{Branch, Diagnostics, Estimator, Extras, FilterError, Measurement, state_of, view4};
use crate::math::{Mat4, State, Vec2, positions};
use crate::metrics::{BoundFlag, DivergedReason, MetricsAccumulator, RunMetrics};
use crate::plant::Plant;
use crate::scenario::{Scenario, Timing};
use crate::sensor::{Disturbance, Sensor, gaussian, stream};
use crate::stats::{LJUNG_BOX_LAGS, LjungBox};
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
    /// The Cramér–Rao bound's covariance at t_{k+1} along the true trajectory
    /// ([`crate::RunMetrics::bound`]), where the bound applies.
    pub bound: Option<&'a Mat4>,
    /// The estimator's NEES (x̂ − x)ᵀ P⁻¹ (x̂ − x) at t_{k+1}, if it has a covariance.
    pub nees: Option<f64>,
    /// Its NIS per reading component at t_{k+1}, if it has one and a reading arrived.
    pub nis: Option<f64>,
    /// The update's whitened innovation L⁻¹ν (L the Cholesky factor of the predicted
    /// innovation covariance; entries past the reading's dimension 0), where there was one.
    pub whitened: Option<State>,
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

/// Whether a step ended the run, and why: the filter's error, a non-finite estimate (or true
/// state `x`), or — for an estimator with a covariance (`has_cov`) and where the truth is
/// known — a lost track, ‖x̂ − x‖∞ > `threshold` (docs/metrics.md). Baselines without a
/// covariance (`raw`, `truth`) carry no state that could run away — a noisy reading is not a
/// divergence — so for them only non-finite values count. The closed loop checks the plant's
/// own warning first; `replay` has no plant.
#[inline]
pub(crate) fn divergence(
    filter: Result<(), FilterError>,
    x: Option<&State>,
    xhat: &State,
    has_cov: bool,
    threshold: f64,
) -> Option<DivergedReason> {
    let err = x.map(|x| (xhat - x).amax());
    let lost = has_cov && err.is_some_and(|e| e.is_nan() || e > threshold);
    if let Err(e) = filter {
        Some(match e {
            FilterError::NonFinite => DivergedReason::NonFinite,
            _ => DivergedReason::Covariance,
        })
    } else if !x.into_iter().flatten().chain(xhat.iter()).all(|v| v.is_finite()) {
        Some(DivergedReason::NonFinite)
    } else if lost {
        Some(DivergedReason::Threshold)
    } else {
        None
    }
}

/// The branch and the NIS divided by m of the step just taken by `est` (with its `extras`):
/// none without an update (`updated` false) or, for the NIS, without a covariance.
#[inline]
pub(crate) fn update_stats(est: &dyn Estimator, extras: &Extras, updated: bool) -> (Branch, Option<f64>) {
    let diag = est.diagnostics();
    let branch = if updated { extras.branch } else { Branch::None };
    let nis = if updated && diag.m > 0 { diag.nis.map(|n| n / diag.m as f64) } else { None };
    (branch, nis)
}

/// The whitened innovation L⁻¹ν of the step just taken by `est` (None without an update, or
/// without a covariance), also fed into the run's Ljung–Box test `lb` (started at the first
/// update, over the reading's m components): one definition for the loop and for `replay`.
#[inline]
pub(crate) fn whiten_into(est: &dyn Estimator, updated: bool, lb: &mut Option<LjungBox>) -> Option<State> {
    let diag = est.diagnostics();
    let white = if updated && diag.nis.is_some() { whitened(diag) } else { None };
    if let Some(e) = &white {
        lb.get_or_insert_with(|| LjungBox::new(diag.m, LJUNG_BOX_LAGS)).push(&e.as_slice()[..diag.m]);
    }
    white
}

/// Runs one episode: scenario `sc` with timing `tm`, true plant `plant`, estimator `est`
/// (reset here), noise from `seed`. `raw` is the `raw` baseline used when the controller
/// feeds back the raw measurement (it is updated with the same readings). A diverging
/// filter ends the run early and is flagged in the metrics; it is never an error.
///
/// Beside the estimator, the loop runs the Cramér–Rao bound of the run's true trajectory
/// (the `bound` module; docs/metrics.md) when the plant is a smooth map ([`Plant::smooth`]; with
/// [`run_episode_with_bound`] also by finite differences, [`Plant::fd_jacobian`]): each
/// period the true plant's Jacobian at the true state with the torque and disturbance held, the
/// true Q and R, the sensor's mode, no update at a dropout, P₀ as the filters start; flagged
/// loose with outliers or quantization. The estimator never sees it.
// Never inlined: `scripts/callgrind-loop` counts the instructions of this function's calls.
#[inline(never)]
pub fn run_episode<P: Plant + ?Sized, R: Recorder>(
    sc: &Scenario,
    tm: &Timing,
    plant: &mut P,
    est: &mut dyn Estimator,
    raw: Option<&mut dyn Estimator>,
    seed: u64,
    rec: &mut R,
) -> RunMetrics {
    timed_episode(sc, tm, plant, est, raw, seed, BoundMode::Analytic, rec).0
}

/// [`run_episode`] with the bound's Jacobian taken as `bound` says ([`BoundMode`]; `run_episode`
/// takes the analytic one).
#[allow(clippy::too_many_arguments)] // the loop's inputs, as run_episode's plus one
pub fn run_episode_with_bound<P: Plant + ?Sized, R: Recorder>(
    sc: &Scenario,
    tm: &Timing,
    plant: &mut P,
    est: &mut dyn Estimator,
    raw: Option<&mut dyn Estimator>,
    seed: u64,
    bound: BoundMode,
    rec: &mut R,
) -> RunMetrics {
    timed_episode(sc, tm, plant, est, raw, seed, bound, rec).0
}

/// [`run_episode`], and the wall time in seconds the estimator spent in its own predict and
/// update (summed over the periods): its cost without the plant's, the controller's, the
/// bound's or the recorder's (`timing.csv`'s `filter_s`). The bound's Jacobian is taken as
/// `bound` says.
#[allow(clippy::too_many_arguments)] // the loop's inputs
pub(crate) fn timed_episode<P: Plant + ?Sized, R: Recorder>(
    sc: &Scenario,
    tm: &Timing,
    plant: &mut P,
    est: &mut dyn Estimator,
    mut raw: Option<&mut dyn Estimator>,
    seed: u64,
    bound: BoundMode,
    rec: &mut R,
) -> (RunMetrics, f64) {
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
    let smooth = if bound == BoundMode::Analytic { plant.smooth() } else { None };
    let fd = bound == BoundMode::Fd && plant.prepare_fd();
    let mut crb = (smooth.is_some() || fd)
        .then(|| Crb::new(&p0, &q_true, &sc.noise.measurement_true.diag(), sc.sensor.measure));
    let loose =
        sc.sensor.outlier_probability > 0.0 && sc.sensor.outlier_size > 0.0 || sc.sensor.quantization > 0.0;
    let mut x_prev = x0;
    let mut filter_time = std::time::Duration::ZERO;
    let mut whiteness: Option<LjungBox> = None;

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
        let start = std::time::Instant::now();
        let filter = est.step(u.as_slice(), sc.ts, y.as_ref());
        filter_time += start.elapsed();
        if let Some(r) = raw.as_deref_mut() {
            let _ = r.predict(u.as_slice(), sc.ts);
            if let Some(z) = &y {
                let _ = r.update(z);
            }
        }
        let xhat = state_of(est.estimate());
        let p = est.covariance();
        let reason = if plant.unstable() {
            Some(DivergedReason::MujocoWarning)
        } else {
            divergence(filter, Some(&x), &xhat, p.is_some(), threshold)
        };
        if let Some(reason) = reason {
            diverged = Some((k + 1, reason));
            break;
        }
        // The bound's period: the Jacobian at the true state x_k under u_k + d(t_k).
        if let Some(c) = crb.as_mut() {
            let f = match &smooth {
                Some(m) => rk4_period_jacobian(&m.params, &x_prev, &(u + d), m.timestep, m.substeps).1,
                None => plant.fd_jacobian(&x_prev, &u, &d).unwrap_or_else(|| Mat4::repeat(f64::NAN)),
            };
            c.step(&f, y.is_some(), true);
        }
        x_prev = x;
        // 5. Controller on the fed-back state, nominal parameters, reference at t_{k+1}.
        let reference = sc.reference.sample(t_next);
        let fb = match ctrl.feedback {
            Feedback::Estimator => xhat,
            Feedback::Truth => x,
            Feedback::Raw => raw.as_deref().map_or(xhat, |r| state_of(r.estimate())),
        };
        out = ctrl.control(&nominal, &fb, &reference);
        // 6. Record.
        let extras = est.extras();
        let (branch, nis) = update_stats(est, &extras, y.is_some());
        let settled = t_next >= sc.metrics.t_settle - 1e-12;
        let nees = est.nees((xhat - x).as_slice());
        let white = whiten_into(est, y.is_some(), &mut whiteness);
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
            bound: crb.as_ref().map(Crb::covariance),
            nees,
            nis,
            whitened: white,
        });
    }
    let mut metrics = acc.finish(diverged);
    metrics.learned = crate::metrics::Learned {
        m2_hat: last_extras.m2_hat,
        d_hat: last_extras.d_hat.map(|d| [d[0], d[1]]),
    };
    if let Some(c) = &crb {
        metrics.bound = c.rms().into();
        metrics.bound_flag = if loose { BoundFlag::Loose } else { BoundFlag::Ok };
    }
    if let Some(w) = whiteness.map(|w| w.finish()) {
        metrics.ljung_box = [w.q, w.p];
    }
    (metrics, filter_time.as_secs_f64())
}

/// The whitened innovation L⁻¹ν of an update (L the Cholesky factor of its predicted
/// covariance; entries past the reading's m are 0), or None when that covariance is not
/// positive definite. Fixed-size: allocates nothing.
fn whitened(d: &Diagnostics) -> Option<State> {
    let m = d.m.min(4);
    if m == 0 {
        return None;
    }
    let mut s = Mat4::identity();
    let mut v = State::zeros();
    for i in 0..m {
        v[i] = d.innovation[i];
        for j in 0..m {
            s[(i, j)] = d.innovation_cov[(i, j)];
        }
    }
    s.cholesky()?.l().solve_lower_triangular(&v)
}
