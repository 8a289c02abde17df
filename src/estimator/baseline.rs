//! Baselines that keep the comparison honest (docs/estimators.md): `raw` (the sensor reading itself, no
//! filter) and `truth` (an oracle handing over the true state). Neither has a covariance:
//! [`Estimator::covariance`] is None and [`Diagnostics::nis`] is None.

use super::{
    Diagnostics, Estimator, FilterError, MAX_JOINTS, MAX_READING, MeasureMode, Measurement, TruthOracle,
};
use crate::math::{State, Vec2};

/// Diagnostics of a covariance-free baseline after an update of dimension `m`.
fn baseline_diagnostics(m: usize) -> Diagnostics {
    Diagnostics::without_covariance(m)
}

/// The `raw` baseline: the estimate is the measurement where the sensor measures it.
///
/// - [`MeasureMode::Full`]: x̂ = y.
/// - [`MeasureMode::Position`]: q̂ = y, and q̂̇ is the backward difference of the two most
///   recent position readings, (y_k − y_j) / ((k − j)·Ts), rad/s, where k − j is the number of
///   control periods (calls to [`Estimator::predict`]; with periods other than Ts, the sum of
///   their dt replaces (k − j)·Ts) since the previous reading, so a
///   dropped reading does not halve the velocity. Before the first reading the previous
///   positions are those of the `x0` given to [`Estimator::reset`].
///
/// [`Estimator::predict`] holds the estimate (no model).
#[derive(Debug, Clone, Copy)]
pub struct Raw {
    ts: f64,
    x: State,
    /// Positions of the previous reading (or of x0), rad.
    prev_q: Vec2,
    /// Control periods since the previous reading.
    periods: u32,
    /// Seconds since the previous reading.
    elapsed: f64,
    /// Whether a period since the previous reading differed from `ts`.
    irregular: bool,
    diag: Diagnostics,
}

impl Raw {
    /// A `raw` baseline for control period `ts` (s), used by the velocity backward difference.
    pub fn new(ts: f64) -> Self {
        Self {
            ts,
            x: State::zeros(),
            prev_q: Vec2::zeros(),
            periods: 0,
            elapsed: 0.0,
            irregular: false,
            diag: baseline_diagnostics(0),
        }
    }
}

impl Estimator for Raw {
    fn reset(&mut self, x0: &[f64], _p0: nalgebra::DMatrixView<'_, f64>) {
        let x0 = &super::state_of(x0);
        self.x = *x0;
        self.prev_q = Vec2::new(x0[0], x0[1]);
        self.periods = 0;
        self.elapsed = 0.0;
        self.irregular = false;
        self.diag = baseline_diagnostics(0);
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        let u = &Vec2::from_column_slice(&u[..2]);
        if !u.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.periods = self.periods.saturating_add(1);
        self.elapsed += dt;
        self.irregular |= dt.to_bits() != self.ts.to_bits();
        Ok(())
    }

    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        let Some(m) = z.dim_for_arm(4) else { return Err(FilterError::NonFinite) };
        let y = z.padded::<4>();
        if !y.iter().take(m).all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let q = Vec2::new(y[0], y[1]);
        let x = match z.mode {
            MeasureMode::Full => y,
            MeasureMode::Position => {
                // Periods of Ts: the count times Ts (the same bits as before periods were
                // passed in); irregular periods: their sum.
                let dt = if self.irregular && self.elapsed > 0.0 {
                    self.elapsed
                } else {
                    f64::from(self.periods.max(1)) * self.ts
                };
                let dq = (q - self.prev_q) / dt;
                State::new(q[0], q[1], dq[0], dq[1])
            }
        };
        if !x.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = x;
        self.prev_q = q;
        self.periods = 0;
        self.elapsed = 0.0;
        self.irregular = false;
        self.diag.record_without_covariance(m);
        Ok(())
    }

    fn estimate(&self) -> &[f64] {
        self.x.as_slice()
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        None
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }
}

/// The `truth` oracle: the estimate is the true state the loop handed over through
/// [`Estimator::oracle`] ([`TruthOracle::observe_truth`]), taken over at each
/// [`Estimator::update`] (so between readings it holds the last one, like a filter that only
/// learns at a reading). The upper bound of what feedback could achieve.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    x: State,
    /// The true state last observed (NaN before any).
    seen: State,
    diag: Diagnostics,
}

impl Truth {
    /// A `truth` oracle.
    pub fn new() -> Self {
        Self { x: State::zeros(), seen: State::repeat(f64::NAN), diag: baseline_diagnostics(0) }
    }
}

impl Default for Truth {
    fn default() -> Self {
        Self::new()
    }
}

impl TruthOracle for Truth {
    fn observe_truth(&mut self, x: &[f64]) {
        self.seen = super::state_of(x);
    }
}

impl Estimator for Truth {
    fn reset(&mut self, x0: &[f64], _p0: nalgebra::DMatrixView<'_, f64>) {
        let x0 = &super::state_of(x0);
        self.x = *x0;
        self.seen = State::repeat(f64::NAN);
        self.diag = baseline_diagnostics(0);
    }

    fn predict(&mut self, _u: &[f64], _dt: f64) -> Result<(), FilterError> {
        Ok(())
    }

    /// Takes over the true state observed for this period; [`FilterError::NonFinite`] when
    /// it is not finite (or none was handed over since the reset).
    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        if !self.seen.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = self.seen;
        self.diag.record_without_covariance(z.mode.dim());
        Ok(())
    }

    fn estimate(&self) -> &[f64] {
        self.x.as_slice()
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        None
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn oracle(&mut self) -> Option<&mut dyn TruthOracle> {
        Some(self)
    }
}

/// The `raw` baseline for an arm of n joints (n = 1…[`MAX_JOINTS`]), as [`Raw`] says for the
/// two-link arm: x̂ = y in full mode; in position mode q̂ = y and q̂̇ the backward difference
/// (y_k − y_j) / ((k − j)·Ts) of the two most recent readings (the sum of the periods' dt when
/// one differed from Ts), the positions of `x0` before the first reading. Fixed-size storage,
/// no heap. A torque or reading of another size than the arm's is
/// [`FilterError::NonFinite`].
#[derive(Debug, Clone, Copy)]
pub struct JointRaw {
    n: usize,
    ts: f64,
    x: [f64; MAX_READING],
    prev_q: [f64; MAX_JOINTS],
    periods: u32,
    elapsed: f64,
    irregular: bool,
    diag: Diagnostics,
}

impl JointRaw {
    /// A `raw` baseline for `n` joints (clamped to 1…[`MAX_JOINTS`]) and control period `ts` (s).
    pub fn new(n: usize, ts: f64) -> Self {
        Self {
            n: n.clamp(1, MAX_JOINTS),
            ts,
            x: [0.0; MAX_READING],
            prev_q: [0.0; MAX_JOINTS],
            periods: 0,
            elapsed: 0.0,
            irregular: false,
            diag: baseline_diagnostics(0),
        }
    }

    /// The number of joints n.
    pub fn joints(&self) -> usize {
        self.n
    }
}

impl Estimator for JointRaw {
    fn reset(&mut self, x0: &[f64], _p0: nalgebra::DMatrixView<'_, f64>) {
        let n = self.n;
        for i in 0..2 * n {
            self.x[i] = x0.get(i).copied().unwrap_or(f64::NAN);
        }
        self.prev_q[..n].copy_from_slice(&self.x[..n]);
        self.periods = 0;
        self.elapsed = 0.0;
        self.irregular = false;
        self.diag.clear();
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        if u.len() != self.n || !u.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.periods = self.periods.saturating_add(1);
        self.elapsed += dt;
        self.irregular |= dt.to_bits() != self.ts.to_bits();
        Ok(())
    }

    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        let n = self.n;
        let Some(m) = z.dim_for_arm(2 * n) else { return Err(FilterError::NonFinite) };
        let y = z.y();
        if !y.iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        let mut x = [0.0; MAX_READING];
        match z.mode {
            MeasureMode::Full => x[..m].copy_from_slice(y),
            MeasureMode::Position => {
                let dt = if self.irregular && self.elapsed > 0.0 {
                    self.elapsed
                } else {
                    f64::from(self.periods.max(1)) * self.ts
                };
                for i in 0..n {
                    x[i] = y[i];
                    x[n + i] = (y[i] - self.prev_q[i]) / dt;
                }
            }
        }
        if !x[..2 * n].iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = x;
        self.prev_q[..n].copy_from_slice(&x[..n]);
        self.periods = 0;
        self.elapsed = 0.0;
        self.irregular = false;
        self.diag.record_without_covariance(m);
        Ok(())
    }

    fn estimate(&self) -> &[f64] {
        &self.x[..2 * self.n]
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        None
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }
}

/// The `truth` oracle for an arm of n joints, as [`Truth`] says for the two-link arm: the true
/// state handed over through [`TruthOracle::observe_truth`] (2n entries), taken over at each
/// update. Fixed-size storage, no heap.
#[derive(Debug, Clone, Copy)]
pub struct JointTruth {
    n: usize,
    x: [f64; MAX_READING],
    seen: [f64; MAX_READING],
    diag: Diagnostics,
}

impl JointTruth {
    /// A `truth` oracle for `n` joints (clamped to 1…[`MAX_JOINTS`]).
    pub fn new(n: usize) -> Self {
        Self {
            n: n.clamp(1, MAX_JOINTS),
            x: [0.0; MAX_READING],
            seen: [f64::NAN; MAX_READING],
            diag: baseline_diagnostics(0),
        }
    }
}

impl TruthOracle for JointTruth {
    fn observe_truth(&mut self, x: &[f64]) {
        for i in 0..2 * self.n {
            self.seen[i] = x.get(i).copied().unwrap_or(f64::NAN);
        }
    }
}

impl Estimator for JointTruth {
    fn reset(&mut self, x0: &[f64], _p0: nalgebra::DMatrixView<'_, f64>) {
        for i in 0..2 * self.n {
            self.x[i] = x0.get(i).copied().unwrap_or(f64::NAN);
        }
        self.seen = [f64::NAN; MAX_READING];
        self.diag.clear();
    }

    fn predict(&mut self, _u: &[f64], _dt: f64) -> Result<(), FilterError> {
        Ok(())
    }

    /// Takes over the true state observed for this period; [`FilterError::NonFinite`] when
    /// it is not finite (or none was handed over since the reset).
    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        let n = 2 * self.n;
        if !self.seen[..n].iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        self.x = self.seen;
        self.diag.record_without_covariance(z.m);
        Ok(())
    }

    fn estimate(&self) -> &[f64] {
        &self.x[..2 * self.n]
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        None
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn oracle(&mut self) -> Option<&mut dyn TruthOracle> {
        Some(self)
    }
}
