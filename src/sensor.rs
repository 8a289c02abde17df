//! Seeded random streams, the sensor (noise and faults) and the disturbance profiles.
//!
//! Every random source is its own ChaCha8 stream, keyed by (seed, stream name): the output of
//! `rand_chacha` is fixed by its version, so a seed means the same numbers on any machine, and
//! every estimator in one seed sees the same noise (common random numbers).

use crate::estimator::{MeasureMode, Measurement};
use crate::math::{State, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// A ChaCha8 stream for `(seed, name)`: the seed picks the key, the name's FNV-1a hash the
/// stream number.
pub(crate) fn stream(seed: u64, name: &str) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    rng.set_stream(h);
    rng
}

/// A zero-mean Gaussian vector with diagonal covariance `var` (entries ≥ 0).
#[inline]
pub(crate) fn gaussian(rng: &mut ChaCha8Rng, var: &State) -> State {
    State::from_fn(|i, _| {
        let z: f64 = rng.sample(StandardNormal);
        var[i].sqrt() * z
    })
}

/// Sensor model and faults (docs/loop.md step 3, docs/scenarios.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// What is measured: `full` (q and q̇) or `position` (q only).
    pub measure: MeasureMode,
    /// Probability per reading component of an outlier.
    pub outlier_probability: f64,
    /// Size of an outlier: ± this much (random sign) is added, rad or rad/s.
    pub outlier_size: f64,
    /// Probability that a whole reading is missed (the estimator only predicts that period).
    pub dropout_probability: f64,
    /// Quantization step of the position readings (encoder resolution), rad; 0 = none.
    pub quantization: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            measure: MeasureMode::Full,
            outlier_probability: 0.0,
            outlier_size: 0.0,
            dropout_probability: 0.0,
            quantization: 0.0,
        }
    }
}

/// The largest `sensor.outlier_size`, rad or rad/s (the bound of the other magnitudes).
pub(crate) const MAX_OUTLIER: f64 = 1e6;

impl SensorConfig {
    /// Range checks, naming the key.
    ///
    /// # Errors
    /// [`crate::Error::Scenario`] for a value out of range.
    pub fn validate(&self) -> crate::Result<()> {
        for (k, v) in [
            ("outlier_probability", self.outlier_probability),
            ("dropout_probability", self.dropout_probability),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(crate::Error::scenario(
                    format!("sensor.{k}"),
                    format!("{} is not allowed: must be in [0, 1]", crate::format::number(v)),
                ));
            }
        }
        // An outlier beyond MAX_OUTLIER could make a reading's square overflow to +inf: the
        // raw reading's RMSE would be inf, which the aggregates drop as not a number.
        if !(0.0..=MAX_OUTLIER).contains(&self.outlier_size) {
            return Err(crate::Error::scenario(
                "sensor.outlier_size",
                format!(
                    "{} is not allowed: must be between 0 and 1e6 rad or rad/s",
                    crate::format::number(self.outlier_size)
                ),
            ));
        }
        let q = self.quantization;
        if !(q.is_finite() && q >= 0.0) {
            return Err(crate::Error::scenario(
                "sensor.quantization",
                format!("{} is not allowed: must be a finite number >= 0", crate::format::number(q)),
            ));
        }
        Ok(())
    }
}

/// The sensor: measurement noise and fault streams of one run.
#[derive(Debug, Clone)]
pub struct Sensor {
    cfg: SensorConfig,
    r_true: State,
    noise: ChaCha8Rng,
    faults: ChaCha8Rng,
}

impl Sensor {
    /// A sensor with true measurement-noise variances `r_true` (diagonal, first m used), seeded
    /// from `seed` (streams `measurement` and `sensor_faults`).
    pub fn new(cfg: SensorConfig, r_true: State, seed: u64) -> Self {
        Self { cfg, r_true, noise: stream(seed, "measurement"), faults: stream(seed, "sensor_faults") }
    }

    /// Reads the state `x`: y = h(x) + v, then outliers and quantization; `None` on a dropout.
    /// The same number of draws is made every call, so fault settings never shift the noise.
    #[inline]
    pub fn read(&mut self, x: &State) -> Option<Measurement> {
        let m = self.cfg.measure.dim();
        let v = gaussian(&mut self.noise, &self.r_true);
        let mut y = State::zeros();
        for i in 0..m {
            y[i] = x[i] + v[i];
        }
        for yi in y.iter_mut().take(m) {
            let u: f64 = self.faults.random();
            let sign = if self.faults.random::<bool>() { 1.0 } else { -1.0 };
            if u < self.cfg.outlier_probability {
                *yi += sign * self.cfg.outlier_size;
            }
        }
        let q = self.cfg.quantization;
        if q > 0.0 {
            for yi in y.iter_mut().take(2) {
                *yi = (*yi / q).round() * q;
            }
        }
        let drop: f64 = self.faults.random();
        if drop < self.cfg.dropout_probability {
            return None;
        }
        Some(Measurement::two_link(self.cfg.measure, &y))
    }
}

/// Load-torque disturbance d(t) added to the joints (`qfrc_applied`), docs/scenarios.md.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// Profile: `none`, `constant`, `step`, `sinusoid` or `random`.
    pub kind: DisturbanceKind,
    /// Torque of `constant` and `step`, N·m.
    pub torque: [f64; 2],
    /// Onset time of `step`, s.
    pub t0: f64,
    /// Amplitude of `sinusoid`, N·m.
    pub amplitude: [f64; 2],
    /// Frequency of `sinusoid`, Hz (`frequency_hz`; the reference's `frequency` is rad/s).
    pub frequency_hz: f64,
    /// Bound |d_i| ≤ bound_i of `random`, N·m.
    pub bound: [f64; 2],
    /// Highest frequency in `random`, Hz.
    pub bandwidth: f64,
}

/// Shape of the disturbance.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DisturbanceKind {
    /// d = 0.
    None,
    /// d = torque (the paper's constant load torque).
    #[default]
    Constant,
    /// d = torque for t ≥ t0, 0 before.
    Step,
    /// d_i = amplitude_i sin(2π f t).
    Sinusoid,
    /// Band-limited bounded random: a sum of 8 sinusoids with random frequencies in
    /// (0, bandwidth] Hz and random phases, weights summing to 1, times the bound — so
    /// |d_i(t)| ≤ bound_i holds by construction (stream `disturbance`).
    Random,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Constant,
            torque: [1.0, 0.5],
            t0: 0.0,
            amplitude: [1.0, 0.5],
            frequency_hz: 0.5,
            bound: [1.0, 0.5],
            bandwidth: 2.0,
        }
    }
}

const RANDOM_COMPONENTS: usize = 8;

/// A disturbance profile ready to evaluate at any time, allocation-free.
#[derive(Debug, Clone)]
pub struct Disturbance {
    cfg: DisturbanceConfig,
    /// Per joint and component: (weight, angular frequency rad/s, phase rad).
    components: [[(f64, f64, f64); RANDOM_COMPONENTS]; 2],
}

impl Disturbance {
    /// Builds the profile; `random` draws its frequencies and phases from `(seed, "disturbance")`.
    pub fn new(cfg: DisturbanceConfig, seed: u64) -> Self {
        let mut components = [[(0.0, 0.0, 0.0); RANDOM_COMPONENTS]; 2];
        if cfg.kind == DisturbanceKind::Random {
            let mut rng = stream(seed, "disturbance");
            for joint in &mut components {
                let mut total = 0.0;
                for c in joint.iter_mut() {
                    let w: f64 = rng.random_range(0.1..1.0);
                    let f: f64 = rng.random_range(0.0..1.0);
                    let p: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                    *c = (w, std::f64::consts::TAU * cfg.bandwidth * (1.0 - f), p);
                    total += w;
                }
                for c in joint.iter_mut() {
                    c.0 /= total;
                }
            }
        }
        Self { cfg, components }
    }

    /// d(t), N·m.
    #[inline]
    pub fn at(&self, t: f64) -> Vec2 {
        let c = &self.cfg;
        match c.kind {
            DisturbanceKind::None => Vec2::zeros(),
            DisturbanceKind::Constant => Vec2::from(c.torque),
            // The loop's t_k = k·Ts carries rounding (3 × 0.009 < 0.027): the same 1e-12 s
            // tolerance as `metrics.t_settle`, so a step at t0 = k·Ts starts at step k.
            DisturbanceKind::Step if t >= c.t0 - 1e-12 => Vec2::from(c.torque),
            DisturbanceKind::Step => Vec2::zeros(),
            DisturbanceKind::Sinusoid => {
                Vec2::from(c.amplitude) * (std::f64::consts::TAU * c.frequency_hz * t).sin()
            }
            DisturbanceKind::Random => Vec2::from_fn(|i, _| {
                c.bound[i] * self.components[i].iter().map(|(w, om, ph)| w * (om * t + ph).sin()).sum::<f64>()
            }),
        }
    }

    /// Range checks, naming the key.
    ///
    /// # Errors
    /// [`crate::Error::Scenario`] for a non-finite value or a negative bound/bandwidth.
    pub fn validate(cfg: &DisturbanceConfig) -> crate::Result<()> {
        let all =
            cfg.torque.iter().chain(&cfg.amplitude).chain(&cfg.bound).chain([&cfg.t0, &cfg.frequency_hz]);
        if all.clone().any(|v| !v.is_finite()) {
            return Err(crate::Error::scenario("disturbance", "values must be finite numbers"));
        }
        if cfg.bound.iter().any(|b| *b < 0.0) {
            return Err(crate::Error::scenario("disturbance.bound", "must be >= 0"));
        }
        if !(cfg.bandwidth.is_finite() && cfg.bandwidth > 0.0) {
            return Err(crate::Error::scenario("disturbance.bandwidth", "must be a finite number > 0 (Hz)"));
        }
        Ok(())
    }
}
