//! `replay`: the estimators run open loop over a recorded log (docs/replay.md) — no plant, no
//! controller — with the steps of the closed loop's estimator part (docs/loop.md step 4) and
//! its metrics. The log is read one row at a time ([`log::LogReader`]); a period longer than
//! Ts is predicted in ⌈dt/Ts⌉ equal sub-steps; a period within 1e-9·Ts of Ts is Ts itself, so
//! a `run --traces` trace replays to the closed loop's estimates bit for bit.

pub(crate) mod log;

use crate::episode::{divergence, update_stats, whiten_into};
use crate::estimator::{Estimator, Measurement, state_of, view4};
use crate::math::{Mat4, State};
use crate::metrics::{Learned, MetricsAccumulator, RunMetrics};
use crate::output::ReplayTraceWriter;
use crate::scenario::Scenario;
use crate::{Error, Result};
pub(crate) use log::{ColumnMap, LogHead, LogReader, LogSettings, TruthFrom};

/// The longest period a log may have by default, s (`--max-gap`).
pub(crate) const DEFAULT_MAX_GAP: f64 = 1.0;

/// What the log reader needs of scenario `sc` with gap limit `max_gap`.
pub(crate) fn settings(sc: &Scenario, max_gap: f64) -> LogSettings {
    LogSettings { mode: sc.sensor.measure, ts: sc.ts, max_gap, initial: State::from(sc.plant.initial_state) }
}

/// The sub-steps of a period `dt` for control period `ts`: their count ⌈dt/Ts⌉ (1 up to Ts, with
/// the same 1e-9·Ts tolerance the reader snaps a period to Ts with) and their length (Ts
/// itself when within that tolerance).
pub(crate) fn substeps(dt: f64, ts: f64) -> (usize, f64) {
    if dt <= ts {
        return (1, dt);
    }
    let n = (dt / ts - 1e-9).ceil().max(1.0);
    let h = dt / n;
    (n as usize, if (h - ts).abs() <= 1e-9 * ts { ts } else { h })
}

/// Replays the log `head` through `est` (reset here) with scenario `sc`: x̂0 is the true
/// initial state plus `estimator.x0_error` where the file knows the truth (a trace: the
/// scenario's initial state), else the first reading (velocities 0 in position mode; with
/// `--truth-from`, the first reading made from the precise encoder); P0 the scenario's. With
/// `--truth-from` the precise positions score the position errors and the divergence check;
/// the velocity errors and the NEES stay empty. Each step predicts over its period (in sub-steps above Ts) with the torque
/// held, then updates with its reading unless it has none; with `trace`, each step's estimate
/// is written. A diverging filter ends the replay early and is flagged, as in the loop.
///
/// Each reading is also predicted one step ahead from the estimate before it — the previous
/// x̂ carried over the period by the scenario's nominal process model, the same for every
/// estimator (plug-ins and baselines included) — and its error y − ŷ scored
/// ([`crate::metrics::Prediction`]).
///
/// # Errors
/// A log that cannot be read or breaks the format (checked before by [`LogHead::scan`]), an
/// oracle estimator on a log without the true state, or I/O on the trace.
pub(crate) fn replay_log(
    sc: &Scenario,
    head: &LogHead,
    max_gap: f64,
    est: &mut dyn Estimator,
    mut trace: Option<&mut ReplayTraceWriter>,
) -> Result<(RunMetrics, f64)> {
    let mode = sc.sensor.measure;
    let (mut reader, start) = LogReader::open(&head.file, settings(sc, max_gap))?;
    if !reader.has_truth() && est.oracle().is_some() {
        return Err(Error::Usage(format!(
            "{}: an oracle estimator (truth) needs the true state q1, q2, dq1, dq2 in the log",
            head.file.name
        )));
    }
    let xhat0 = match (start.truth, start.y) {
        (Some(x), _) => x + State::from(sc.estimator.x0_error),
        (None, Some(y)) => match mode {
            crate::estimator::MeasureMode::Full => y,
            crate::estimator::MeasureMode::Position => State::new(y[0], y[1], 0.0, 0.0),
        },
        (None, None) => {
            return Err(Error::Usage(format!("{}: nothing to start the estimate from", head.file.name)));
        }
    };
    let p0 = Mat4::from_diagonal(&sc.estimator.p0.diag());
    est.reset(xhat0.as_slice(), view4(&p0));
    let threshold = sc.metrics.divergence_threshold;
    let model = sc.estimator_config().process;
    let mut prev = xhat0;
    let mut acc = MetricsAccumulator::default();
    let mut diverged = None;
    let mut last_extras = est.extras();
    let mut k = 0;
    // The estimator's own time (its predicts and updates), as the loop's `filter_s`.
    let mut filter_time = std::time::Duration::ZERO;
    let mut whiteness = None;
    while let Some(s) = reader.next_step()? {
        k += 1;
        let z = s.y.map(|y| Measurement::new(mode, &y.as_slice()[..mode.dim()]));
        let (n, h) = substeps(s.dt, sc.ts);
        let u = s.u.as_slice();
        let mut predicted = prev;
        for _ in 0..n {
            predicted = model.step_over(&predicted, &s.u, h);
        }
        let started = std::time::Instant::now();
        let mut filter = Ok(());
        for _ in 1..n {
            filter = est.predict(u, h);
            if filter.is_err() {
                break;
            }
        }
        if filter.is_ok() {
            if let (Some(o), Some(x)) = (est.oracle(), s.truth.as_ref()) {
                o.observe_truth(x.as_slice());
            }
            filter = est.step(u, h, z.as_ref());
        }
        filter_time += started.elapsed();
        let xhat = state_of(est.estimate());
        let p = est.covariance();
        // With true positions only (`--truth-from`), the error's ∞-norm is the positions'.
        let checked = s.truth.or_else(|| s.positions.map(|q| State::new(q[0], q[1], xhat[2], xhat[3])));
        if let Some(reason) = divergence(filter, checked.as_ref(), &xhat, p.is_some(), threshold) {
            diverged = Some((k, reason));
            break;
        }
        let extras = est.extras();
        let (branch, nis) = update_stats(est, &extras, z.is_some());
        whiten_into(est, z.is_some(), &mut whiteness);
        let nees = s.truth.and_then(|x| est.nees((xhat - x).as_slice()));
        if let Some(w) = trace.as_deref_mut() {
            let pd = p.map(|p| [p[(0, 0)], p[(1, 1)], p[(2, 2)], p[(3, 3)]]);
            let nis_raw = if z.is_some() { est.diagnostics().nis() } else { None };
            let truth = match (&s.truth, &s.positions) {
                (Some(x), _) => [x[0], x[1], x[2], x[3]],
                (None, Some(q)) => [q[0], q[1], f64::NAN, f64::NAN],
                (None, None) => [f64::NAN; 4],
            };
            w.record(s.t, &xhat, pd, nis_raw, branch == crate::estimator::Branch::Robust, truth);
        }
        match (&s.truth, &s.positions) {
            (None, Some(q)) => acc.add_positions_estimate(q, &xhat, nis, branch),
            _ => acc.add_estimate(s.truth.as_ref(), &xhat, nees, nis, branch),
        }
        if let Some(y) = &s.y {
            let m = mode.dim();
            let mut e = State::zeros();
            for i in 0..m {
                e[i] = y[i] - predicted[i];
            }
            acc.add_prediction(&e, m);
        }
        prev = xhat;
        last_extras = extras;
    }
    let mut metrics = acc.finish(diverged);
    metrics.learned = Learned { m2_hat: last_extras.m2_hat, d_hat: last_extras.d_hat.map(|d| [d[0], d[1]]) };
    if let Some(w) = whiteness.map(|w: crate::stats::LjungBox| w.finish()) {
        metrics.ljung_box = [w.q, w.p];
    }
    Ok((metrics, filter_time.as_secs_f64()))
}

/// A `run`-shaped CSV of `replay` (`summary.csv`, `aggregate.csv`, `timing.csv`: the cells
/// are the logs) with its `cell` column named `log`.
pub(crate) fn log_header(csv: &str) -> String {
    match csv.split_once('\n') {
        Some((head, rest)) => {
            let head: Vec<&str> = head.split(',').map(|c| if c == "cell" { "log" } else { c }).collect();
            format!("{}\n{rest}", head.join(","))
        }
        None => csv.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::substeps;

    /// Up to Ts one step; a gap of k·Ts (up to round-off) k steps of Ts itself; otherwise
    /// ⌈dt/Ts⌉ equal steps.
    #[test]
    fn long_periods_are_cut_into_equal_substeps() {
        let ts = 0.005;
        assert_eq!(substeps(0.004, ts), (1, 0.004));
        assert_eq!(substeps(ts, ts), (1, ts));
        assert_eq!(substeps(0.01, ts), (2, ts));
        assert_eq!(substeps(0.03 - 0.02, ts), (2, ts));
        assert_eq!(substeps(0.006, ts), (2, 0.003));
        assert_eq!(substeps(0.0151, ts).0, 4);
    }
}
