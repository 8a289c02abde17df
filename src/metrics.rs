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
}

impl Metric {
    /// Every metric, in `summary.csv` order.
    pub const ALL: [Self; 14] = [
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
    ];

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
        }
    }

    /// The unit (`rad`, `rad/s`, `N·m`), empty for a metric without one.
    pub const fn unit(self) -> &'static str {
        match self {
            Self::EstRmseQ1 | Self::EstRmseQ2 | Self::TrackRmseQ1 | Self::TrackRmseQ2 => "rad",
            Self::EstRmseDq1 | Self::EstRmseDq2 => "rad/s",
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

/// Column names of the per-run metrics, in `summary.csv` order: the names of [`Metric::ALL`].
pub const METRIC_NAMES: [&str; 14] = {
    let mut names = [""; 14];
    let mut i = 0;
    while i < names.len() {
        names[i] = Metric::ALL[i].name();
        i += 1;
    }
    names
};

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
        }
    }
}

/// Running sums behind [`RunMetrics`]; `Copy`, no heap.
#[derive(Debug, Clone, Copy, Default)]
pub struct MetricsAccumulator {
    sse: State,
    n: usize,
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
        let e = xhat - x;
        self.sse += e.component_mul(&e);
        self.n += 1;
        if settled {
            self.track_sse += e_track.component_mul(e_track);
            self.track_n += 1;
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
        self.u_sq += u.norm_squared();
        self.u_n += 2;
        self.max_abs_u = self.max_abs_u.max(u.amax());
    }

    /// The metrics so far; `diverged` is the step at which the run stopped and why, if it did.
    pub fn finish(&self, diverged: Option<(usize, DivergedReason)>) -> RunMetrics {
        let ratio = |s: f64, n: usize| if n == 0 { f64::NAN } else { s / n as f64 };
        RunMetrics {
            est_rmse: std::array::from_fn(|i| ratio(self.sse[i], self.n).sqrt()),
            track_rmse: std::array::from_fn(|i| ratio(self.track_sse[i], self.track_n).sqrt()),
            anees: ratio(self.nees_sum, self.nees_n),
            anis: ratio(self.nis_sum, self.nis_n),
            robust_fraction: ratio(self.robust_n as f64, self.branch_n),
            u_rms: ratio(self.u_sq, self.u_n).sqrt(),
            max_abs_u: if self.u_n == 0 { f64::NAN } else { self.max_abs_u },
            diverged: diverged.is_some(),
            diverged_step: diverged.map(|d| d.0),
            diverged_reason: diverged.map(|d| d.1),
            steps: self.n,
            learned: Learned::default(),
        }
    }
}
