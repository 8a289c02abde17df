use arekf_bench::estimator::{
    ArekfConfig, ArekfVariant, EstimatorConfig, MeasureMode, Measurement, SwitchTest,
};
use arekf_bench::{Mat4, State};
use nalgebra::DMatrix;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// A state with angles uniform in [−π, π] rad and velocities uniform in [−5, 5] rad/s.
pub(crate) fn random_state(rng: &mut ChaCha8Rng) -> State {
    State::from_column_slice(&random_state_n(rng, 2))
}

/// A state of an arm of `n` joints (2n entries) with angles uniform in [−π, π] rad and
/// velocities uniform in [−5, 5] rad/s, drawn in that order.
pub(crate) fn random_state_n(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    (0..2 * n).map(|i| if i < n { rng.random_range(-pi..pi) } else { rng.random_range(-5.0..5.0) }).collect()
}

/// A vector of independent standard normal draws scaled entrywise by `sd`.
pub(crate) fn normal_state(rng: &mut ChaCha8Rng, sd: &State) -> State {
    State::from_fn(|i, _| sd[i] * rng.sample::<f64, _>(StandardNormal))
}

/// The shared settings of a test and the AREKF tuning it runs with (the shared settings are
/// what every filter's constructor takes; `arekf` is [`arekf_bench::estimator::Arekf`]'s own).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Paper {
    pub(crate) shared: EstimatorConfig,
    pub(crate) arekf: ArekfConfig,
}

impl std::ops::Deref for Paper {
    type Target = EstimatorConfig;
    fn deref(&self) -> &EstimatorConfig {
        &self.shared
    }
}

impl std::ops::DerefMut for Paper {
    fn deref_mut(&mut self) -> &mut EstimatorConfig {
        &mut self.shared
    }
}

/// The paper's filter setup with the given noise diagonals, mode and AREKF tuning.
pub(crate) fn config(q: f64, r: f64, mode: MeasureMode, arekf: ArekfConfig) -> Paper {
    Paper {
        shared: EstimatorConfig {
            q: State::repeat(q),
            r: State::repeat(r),
            mode,
            ..EstimatorConfig::default()
        },
        arekf,
    }
}

/// Table II tuning with another variant, switch test and α.
pub(crate) fn tuning(variant: ArekfVariant, test: SwitchTest, alpha: f64) -> ArekfConfig {
    ArekfConfig { variant, test, alpha, ..ArekfConfig::default() }
}

/// A reading of `x + v` in `mode` (zero-padded in position mode).
pub(crate) fn reading(x: &State, v: &State, mode: MeasureMode) -> Measurement {
    let mut y = x + v;
    if mode == MeasureMode::Position {
        y[2] = 0.0;
        y[3] = 0.0;
    }
    Measurement::new(mode, &y.as_slice()[..mode.dim()])
}

/// Whether `p` is exactly symmetric and has a Cholesky factor with a positive smallest
/// eigenvalue.
pub(crate) fn is_spd(p: &Mat4) -> bool {
    is_spd_n(&DMatrix::from_column_slice(4, 4, p.as_slice()))
}

/// [`is_spd`] for a matrix of any size (an arm of n joints: 2n or more).
pub(crate) fn is_spd_n(p: &DMatrix<f64>) -> bool {
    p.iter().all(|v| v.is_finite())
        && *p == p.transpose()
        && p.clone().cholesky().is_some()
        && p.clone().symmetric_eigenvalues().min() > 0.0
}
