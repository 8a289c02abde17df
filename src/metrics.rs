//! Per-run metrics (docs/metrics.md), accumulated step by step without allocation, and their
//! aggregation over seeds.

use crate::estimator::Branch;
use crate::math::{State, Vec2};
use serde::{Deserialize, Serialize};

/// A per-run metric (docs/metrics.md): its name is the `summary.csv` column, the
/// `aggregate.csv`/`paired.csv` `metric` field and the `--metric` value, spelt only here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Metric {
    /// RMS estimation error of q₁, rad.
    EstRmseQ1,
    /// RMS estimation error of q₂, rad.
    EstRmseQ2,
    /// RMS estimation error of q̇₁, rad/s.
    EstRmseDq1,
    /// RMS estimation error of q̇₂, rad/s.
    EstRmseDq2,
    /// RMS tracking error of q₁ after the settling time, rad.
    TrackRmseQ1,
    /// RMS tracking error of q₂ after the settling time, rad.
    TrackRmseQ2,
    /// Mean NEES / 4 (≈ 1 for a consistent filter), no unit.
    Anees,
    /// Mean NIS / m over the updates, no unit.
    Anis,
    /// Share of updates where the AREKF's robust branch ran, no unit.
    RobustFraction,
    /// RMS torque over both joints, N·m.
    URms,
    /// Largest |torque| over both joints, N·m.
    MaxAbsU,
    /// Whether the run diverged (0/1; aggregated as the divergence rate).
    Diverged,
    /// The step at which the run diverged.
    DivergedStep,
    /// Steps the metrics cover.
    Steps,
    /// RMS over the covered steps of the Cramér–Rao bound's standard deviation of q₁, rad
    /// (NaN where the bound does not apply).
    BoundQ1,
    /// The bound's RMS standard deviation of q₂, rad.
    BoundQ2,
    /// The bound's RMS standard deviation of q̇₁, rad/s.
    BoundDq1,
    /// The bound's RMS standard deviation of q̇₂, rad/s.
    BoundDq2,
    /// (bound_q / err_q)², bound_q = √((bound_q1² + bound_q2²)/2), err_q likewise from
    /// est_rmse_q1 and est_rmse_q2: 1 for an estimator that attains the bound, no unit.
    EfficiencyQ,
}

impl Metric {
    /// Every metric, in `summary.csv` order.
    pub const ALL: [Self; 19] = [
        Self::EstRmseQ1,
        Self::EstRmseQ2,
        Self::EstRmseDq1,
        Self::EstRmseDq2,
        Self::TrackRmseQ1,
        Self::TrackRmseQ2,
        Self::Anees,
        Self::Anis,
        Self::RobustFraction,
        Self::URms,
        Self::MaxAbsU,
        Self::Diverged,
        Self::DivergedStep,
        Self::Steps,
        Self::BoundQ1,
        Self::BoundQ2,
        Self::BoundDq1,
        Self::BoundDq2,
        Self::EfficiencyQ,
    ];

    /// The bookkeeping metrics (whether and when a run diverged, the steps covered): in
    /// `summary.csv`, but neither aggregated nor compared.
    pub const BOOKKEEPING: [Self; 3] = [Self::Diverged, Self::DivergedStep, Self::Steps];

    /// The name: the `summary.csv` column, the `metric` field of `aggregate.csv` and
    /// `paired.csv`, the `--metric` value.
    pub const fn name(self) -> &'static str {
        match self {
            Self::EstRmseQ1 => "est_rmse_q1",
            Self::EstRmseQ2 => "est_rmse_q2",
            Self::EstRmseDq1 => "est_rmse_dq1",
            Self::EstRmseDq2 => "est_rmse_dq2",
            Self::TrackRmseQ1 => "track_rmse_q1",
            Self::TrackRmseQ2 => "track_rmse_q2",
            Self::Anees => "anees",
            Self::Anis => "anis",
            Self::RobustFraction => "robust_fraction",
            Self::URms => "u_rms",
            Self::MaxAbsU => "max_abs_u",
            Self::Diverged => "diverged",
            Self::DivergedStep => "diverged_step",
            Self::Steps => "steps",
            Self::BoundQ1 => "bound_q1",
            Self::BoundQ2 => "bound_q2",
            Self::BoundDq1 => "bound_dq1",
            Self::BoundDq2 => "bound_dq2",
            Self::EfficiencyQ => "efficiency_q",
        }
    }

    /// The unit (`rad`, `rad/s`, `N·m`), empty for a metric without one.
    pub const fn unit(self) -> &'static str {
        match self {
            Self::EstRmseQ1
            | Self::EstRmseQ2
            | Self::TrackRmseQ1
            | Self::TrackRmseQ2
            | Self::BoundQ1
            | Self::BoundQ2 => "rad",
            Self::EstRmseDq1 | Self::EstRmseDq2 | Self::BoundDq1 | Self::BoundDq2 => "rad/s",
            Self::URms | Self::MaxAbsU => "N·m",
            _ => "",
        }
    }

    /// The metric named `name` ([`Metric::name`]).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a run was flagged diverged (`summary.csv` column `diverged_reason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DivergedReason {
    /// ‖x̂ − x‖∞ exceeded `metrics.divergence_threshold`.
    Threshold,
    /// The filter's covariance (P or the innovation covariance) stopped being positive
    /// definite.
    Covariance,
    /// A state, estimate or filter quantity became NaN or infinite.
    NonFinite,
    /// MuJoCo raised an instability warning (its state was reset).
    MujocoWarning,
    /// A plug-in estimator broke the protocol (crashed, exited, replied garbage or a wrong
    /// size, or did not answer in time): the run failed; its metrics cover the steps before.
    Plugin,
}

impl DivergedReason {
    /// Every reason, in the order of the variants.
    pub const ALL: [Self; 5] =
        [Self::Threshold, Self::Covariance, Self::NonFinite, Self::MujocoWarning, Self::Plugin];

    /// The `summary.csv` spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Threshold => "threshold",
            Self::Covariance => "covariance",
            Self::NonFinite => "non-finite",
            Self::MujocoWarning => "mujoco-warning",
            Self::Plugin => "plugin",
        }
    }

    /// Parses the `summary.csv` spelling.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == s)
    }
}

/// The metrics of one run. NaN marks a metric that does not apply (e.g. ANEES of `raw`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunMetrics {
    /// √mean (x̂ − x)² per state component over k = 1…N: rad, rad, rad/s, rad/s.
    pub est_rmse: [f64; 4],
    /// √mean (q − q_d)² per joint over t_k ≥ t_settle, rad.
    pub track_rmse: [f64; 2],
    /// Mean eᵀP⁻¹e / 4 (≈ 1 for a consistent filter).
    pub anees: f64,
    /// Mean ν̃ᵀ P_y⁻¹ ν̃ / m over the updates.
    pub anis: f64,
    /// Fraction of updates where the AREKF's robust branch ran.
    pub robust_fraction: f64,
    /// √mean of u_i² over steps k = 1…N and both joints, N·m (the torques the controller
    /// computed from the estimates; u_0 from x̂_0 = x(0) is the same for every estimator).
    pub u_rms: f64,
    /// max |u_i| over steps k = 1…N and both joints, N·m.
    pub max_abs_u: f64,
    /// Whether the run diverged (non-finite value, P not positive definite, or ‖x̂ − x‖∞ too large).
    pub diverged: bool,
    /// The step at which it diverged.
    pub diverged_step: Option<usize>,
    /// Why it diverged.
    pub diverged_reason: Option<DivergedReason>,
    /// Steps the metrics cover.
    pub steps: usize,
    /// What the filter had learned at the last step it covered (d̂, m̂2), where it estimates them.
    pub learned: Learned,
    /// RMS over the covered steps of the standard deviations of the Cramér–Rao bound of the
    /// run's true trajectory (q1, q2, q̇1, q̇2; the `bound` module); NaN where it does not apply.
    pub bound: [f64; 4],
    /// Whether the bound applies, and how tight it is.
    pub bound_flag: BoundFlag,
    /// The Ljung–Box whiteness test of the whitened innovations L⁻¹ν over the updates
    /// (docs/metrics.md): [Q over lags 1…20 summed over the reading's components, its p-value];
    /// NaN without a covariance or with too few updates.
    pub ljung_box: [f64; 2],
    /// The readings predicted one step ahead, and the count behind the ANIS's χ² band: what
    /// `replay` scores without the true state (docs/replay.md); [`Prediction::NONE`] in the
    /// closed loop, whose `summary.csv` does not have these columns.
    pub prediction: Prediction,
}

/// Whether a run's Cramér–Rao bound applies (`summary.csv` column `bound_flag`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoundFlag {
    /// The Gaussian bound of a filter that knows the plant.
    #[serde(rename = "ok")]
    Ok,
    /// Still a lower bound, but a loose one: the readings are not Gaussian with the true R
    /// (outliers, quantization).
    #[serde(rename = "loose")]
    Loose,
    /// Not computed: the plant is not a smooth map the analytic model describes (dry friction,
    /// joint limits, actuator dynamics or limits, another integrator than RK4).
    #[default]
    #[serde(rename = "n/a")]
    NotApplicable,
}

/// What `replay` scores without the true state (docs/replay.md): the error of the readings
/// predicted one step ahead from the estimate, and how many NIS values the ANIS averages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Prediction {
    /// √mean (y_i − ŷ_i)² over the steps with a reading, per reading component (rad, rad,
    /// rad/s, rad/s; NaN beyond the m readings); None without any reading.
    pub rmse_y: Option<[f64; 4]>,
    /// The readings it covers.
    pub readings: usize,
    /// The reading's dimension m (0 without readings).
    pub m: usize,
    /// The NIS values the ANIS averages (its χ² band's sample count).
    pub nis_n: usize,
}

impl Prediction {
    /// No prediction scored (the closed loop).
    pub const NONE: Self = Self { rmse_y: None, readings: 0, m: 0, nis_n: 0 };

    /// The RMS prediction error of reading `i` (0-based), NaN where there is none.
    pub fn rmse(&self, i: usize) -> f64 {
        self.rmse_y.map_or(f64::NAN, |e| e[i])
    }

    /// The positions' RMS prediction error √((e_y1² + e_y2²)/2), rad: the headline of a log
    /// without the true state, as err_q is with it (NaN without readings).
    pub fn rmse_q(&self) -> f64 {
        let (a, b) = (self.rmse(0), self.rmse(1));
        ((a * a + b * b) / 2.0).sqrt()
    }

    /// The 95% band of the ANIS of a consistent filter over these `nis_n` updates of dimension
    /// m: the sum of the NIS values is then χ² with m·nis_n degrees of freedom
    /// (`stats::chi_square95`), taken as independent. NaNs without NIS values.
    pub fn anis_band(&self) -> (f64, f64) {
        let k = (self.m * self.nis_n) as f64;
        if k == 0.0 {
            return (f64::NAN, f64::NAN);
        }
        let (lo, hi) = crate::stats::chi_square95(k);
        (lo / k, hi / k)
    }
}

/// The last values of what a filter estimates besides the state (`summary.csv` columns
/// `m2_hat_final`, `d1_hat_final`, `d2_hat_final`; empty where the filter has none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Learned {
    /// Payload estimate m̂2, kg.
    pub m2_hat: Option<f64>,
    /// Disturbance estimate d̂, N·m.
    pub d_hat: Option<[f64; 2]>,
}

impl RunMetrics {
    /// err_q = √((est_rmse_q1² + est_rmse_q2²)/2), rad, of a completed run; +∞ for a diverged
    /// run (and for one whose error is not a finite number): the suite's headline, and
    /// replay's ranking with the true state.
    pub fn err_q(&self) -> f64 {
        self.err_pair(0)
    }

    /// The err_q rule over est_rmse entries i and i + 1 (0: positions, 2: velocities).
    pub(crate) fn err_pair(&self, i: usize) -> f64 {
        let e = &self.est_rmse;
        let v = ((e[i] * e[i] + e[i + 1] * e[i + 1]) / 2.0).sqrt();
        if self.diverged || !v.is_finite() { f64::INFINITY } else { v }
    }

    /// Value of `metric` as f64; `diverged` as 0/1, a missing `diverged_step` as NaN.
    pub fn get(&self, metric: Metric) -> f64 {
        match metric {
            Metric::EstRmseQ1 => self.est_rmse[0],
            Metric::EstRmseQ2 => self.est_rmse[1],
            Metric::EstRmseDq1 => self.est_rmse[2],
            Metric::EstRmseDq2 => self.est_rmse[3],
            Metric::TrackRmseQ1 => self.track_rmse[0],
            Metric::TrackRmseQ2 => self.track_rmse[1],
            Metric::Anees => self.anees,
            Metric::Anis => self.anis,
            Metric::RobustFraction => self.robust_fraction,
            Metric::URms => self.u_rms,
            Metric::MaxAbsU => self.max_abs_u,
            Metric::Diverged => f64::from(u8::from(self.diverged)),
            Metric::DivergedStep => self.diverged_step.map_or(f64::NAN, |s| s as f64),
            Metric::Steps => self.steps as f64,
            Metric::BoundQ1 => self.bound[0],
            Metric::BoundQ2 => self.bound[1],
            Metric::BoundDq1 => self.bound[2],
            Metric::BoundDq2 => self.bound[3],
            Metric::EfficiencyQ => self.efficiency_q(),
        }
    }

    /// (bound_q / err_q)² over the covered steps (not +∞-penalized for a diverged run: the
    /// bound and the error cover the same steps); +∞ for an error of 0 (`truth`), NaN where
    /// the bound does not apply.
    pub fn efficiency_q(&self) -> f64 {
        let (b, e) = (&self.bound, &self.est_rmse);
        (b[0] * b[0] + b[1] * b[1]) / (e[0] * e[0] + e[1] * e[1])
    }
}

/// Running sums behind [`RunMetrics`]; `Copy`, no heap.
#[derive(Debug, Clone, Copy, Default)]
pub struct MetricsAccumulator {
    sse: State,
    n: usize,
    steps: usize,
    track_sse: Vec2,
    track_n: usize,
    nees_sum: f64,
    nees_n: usize,
    nis_sum: f64,
    nis_n: usize,
    robust_n: usize,
    branch_n: usize,
    u_sq: f64,
    u_n: usize,
    max_abs_u: f64,
    pred_sse: State,
    pred_n: usize,
    pred_m: usize,
    /// Steps scored against true positions only (`replay --truth-from`).
    n_q: usize,
}

impl MetricsAccumulator {
    /// Adds step k: truth `x`, estimate `xhat`, NEES eᵀP⁻¹e (if the estimator has a covariance),
    /// the NIS of this step's update divided by m (if any), the branch, the tracking error
    /// `e_track` = q − q_d (counted if `settled`), and the torque `u` the controller computed
    /// at this step.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn add(
        &mut self,
        x: &State,
        xhat: &State,
        nees: Option<f64>,
        nis_per_dim: Option<f64>,
        branch: Branch,
        e_track: &Vec2,
        settled: bool,
        u: &Vec2,
    ) {
        self.add_estimate(Some(x), xhat, nees, nis_per_dim, branch);
        if settled {
            self.track_sse += e_track.component_mul(e_track);
            self.track_n += 1;
        }
        self.u_sq += u.norm_squared();
        self.u_n += 2;
        self.max_abs_u = self.max_abs_u.max(u.amax());
    }

    /// Adds the estimator's part of step k (what `replay` has without a controller): the
    /// estimation error against the truth `x` where known, the NEES, the NIS divided by m and
    /// the branch, as [`MetricsAccumulator::add`].
    #[inline]
    pub fn add_estimate(
        &mut self,
        x: Option<&State>,
        xhat: &State,
        nees: Option<f64>,
        nis_per_dim: Option<f64>,
        branch: Branch,
    ) {
        self.steps += 1;
        if let Some(x) = x {
            let e = xhat - x;
            self.sse += e.component_mul(&e);
            self.n += 1;
        }
        if let Some(nees) = nees
            && nees.is_finite()
        {
            self.nees_sum += nees / 4.0;
            self.nees_n += 1;
        }
        if let Some(nis) = nis_per_dim
            && nis.is_finite()
        {
            self.nis_sum += nis;
            self.nis_n += 1;
        }
        match branch {
            Branch::None => {}
            Branch::Ekf => self.branch_n += 1,
            Branch::Robust => {
                self.branch_n += 1;
                self.robust_n += 1;
            }
        }
    }

    /// Adds the estimator's part of a step where only the true positions `q` are known
    /// (`replay --truth-from`): the position errors, the NIS divided by m and the branch, as
    /// [`MetricsAccumulator::add_estimate`]; no velocity error and no NEES.
    #[inline]
    pub fn add_positions_estimate(
        &mut self,
        q: &Vec2,
        xhat: &State,
        nis_per_dim: Option<f64>,
        branch: Branch,
    ) {
        self.add_estimate(None, xhat, None, nis_per_dim, branch);
        for i in 0..2 {
            let e = xhat[i] - q[i];
            self.sse[i] += e * e;
        }
        self.n_q += 1;
    }

    /// Adds the error `e` = y − ŷ of a reading of dimension `m` predicted one step ahead
    /// (`replay`: [`Prediction`]); entries beyond m are ignored.
    #[inline]
    pub fn add_prediction(&mut self, e: &State, m: usize) {
        self.pred_sse += e.component_mul(e);
        self.pred_n += 1;
        self.pred_m = m;
    }

    /// The metrics so far; `diverged` is the step at which the run stopped and why, if it did.
    pub fn finish(&self, diverged: Option<(usize, DivergedReason)>) -> RunMetrics {
        let ratio = |s: f64, n: usize| if n == 0 { f64::NAN } else { s / n as f64 };
        RunMetrics {
            est_rmse: std::array::from_fn(|i| {
                let n = if i < 2 { self.n + self.n_q } else { self.n };
                ratio(self.sse[i], n).sqrt()
            }),
            track_rmse: std::array::from_fn(|i| ratio(self.track_sse[i], self.track_n).sqrt()),
            anees: ratio(self.nees_sum, self.nees_n),
            anis: ratio(self.nis_sum, self.nis_n),
            robust_fraction: ratio(self.robust_n as f64, self.branch_n),
            u_rms: ratio(self.u_sq, self.u_n).sqrt(),
            max_abs_u: if self.u_n == 0 { f64::NAN } else { self.max_abs_u },
            diverged: diverged.is_some(),
            diverged_step: diverged.map(|d| d.0),
            diverged_reason: diverged.map(|d| d.1),
            steps: self.steps,
            learned: Learned::default(),
            bound: [f64::NAN; 4],
            bound_flag: BoundFlag::NotApplicable,
            ljung_box: [f64::NAN; 2],
            prediction: if self.pred_n == 0 {
                Prediction { nis_n: self.nis_n, ..Prediction::NONE }
            } else {
                Prediction {
                    rmse_y: Some(std::array::from_fn(|i| {
                        if i < self.pred_m { ratio(self.pred_sse[i], self.pred_n).sqrt() } else { f64::NAN }
                    })),
                    readings: self.pred_n,
                    m: self.pred_m,
                    nis_n: self.nis_n,
                }
            },
        }
    }
}
