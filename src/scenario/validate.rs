//! Validation: the bounds of every value (docs/scenarios.md: each key's unit and range) and
//! the checks across sections that a resolved scenario must pass, naming the key.

use super::{Engine, MAX_VARIANCE, NominalConfig, Scenario, Timing, Variance};
use crate::format::number;
use crate::plant::{ActuatorPolicy, PerJoint};
use crate::sensor::Disturbance;
use crate::{Error, Result};

/// Largest mass a scenario may give, kg.
pub const MAX_MASS: f64 = 1e4;
/// Largest inertia or armature, kg·m².
pub const MAX_INERTIA: f64 = 1e4;
/// Largest length or centre-of-mass distance, m.
pub const MAX_LENGTH: f64 = 100.0;
/// Largest viscous damping, N·m·s/rad.
pub const MAX_DAMPING: f64 = 1e6;
/// Largest torque (disturbances, friction, torque limit), N·m.
pub const MAX_TORQUE: f64 = 1e6;
/// Largest magnitude of an angle, angular velocity or reference value, rad or rad/s.
pub const MAX_ANGLE: f64 = 1e6;
/// Largest frequency, Hz or rad/s.
pub const MAX_FREQUENCY: f64 = 1e6;
/// Largest controller gain.
pub const MAX_GAIN: f64 = 1e9;

/// Most plant steps per control period a scenario may ask for.
pub const MAX_SUBSTEPS: usize = 1_000_000;
/// Most control periods one run may have (10⁸ periods of 5 ms is almost six days).
pub const MAX_STEPS: usize = 100_000_000;

impl Scenario {
    /// Range checks of every section (docs/scenarios.md), naming the key.
    ///
    /// # Errors
    /// [`Error::Scenario`] for the first value out of range.
    pub fn validate(&self) -> Result<()> {
        let pos = |k: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::scenario(k, format!("{v} is not allowed: must be a finite number > 0")))
            }
        };
        let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_');
        if self.name.is_empty() || self.name == "." || self.name == ".." || !self.name.chars().all(plain) {
            return Err(Error::scenario(
                "name",
                format!(
                    "`{}` is not allowed: a scenario name is a plain file name (letters, digits, `.`, `-`, `_`; not empty, not `.` or `..`)",
                    self.name.escape_debug()
                ),
            ));
        }
        pos("duration", self.duration)?;
        pos("ts", self.ts)?;
        if let Some(dt) = self.plant.timestep {
            pos("plant.timestep", dt)?;
        }
        if self.plant.initial_state.iter().any(|v| !v.is_finite()) {
            return Err(Error::scenario("plant.initial_state", "must be 4 finite numbers"));
        }
        self.plant.overrides().validate("plant")?;
        if self.plant.engine == Engine::Analytic {
            // The analytic plant is the nominal-form model (Table I with the plant overrides):
            // refuse, rather than silently ignore, what it cannot represent.
            if self.plant.frictionloss.is_some_and(|f| f != 0.0) {
                return Err(Error::scenario(
                    "plant.frictionloss",
                    "the analytic plant has no dry friction: only 0 (use plant.engine = \"mujoco\")",
                ));
            }
            if self.plant.actuators != ActuatorPolicy::Torque {
                let name =
                    if self.plant.actuators == ActuatorPolicy::Bypass { "bypass" } else { "as-modelled" };
                return Err(Error::scenario(
                    "plant.actuators",
                    format!(
                        "\"{name}\" needs the MuJoCo engine: the analytic plant applies the commanded torque exactly"
                    ),
                ));
            }
            if let Some(model) = &self.plant.model {
                return Err(Error::scenario(
                    "plant.model",
                    format!(
                        "{}: the analytic plant integrates Table I with the plant.* overrides and cannot take a model file (use plant.engine = \"mujoco\")",
                        model.display()
                    ),
                ));
            }
        }
        self.nominal.validate()?;
        self.check_ranges()?;
        self.noise.process_true.validate("noise.process_true")?;
        self.noise.measurement_true.validate("noise.measurement_true")?;
        self.noise.process_filter.validate("noise.process_filter")?;
        self.noise.measurement_filter.validate("noise.measurement_filter")?;
        self.estimator.p0.validate("estimator.p0")?;
        let p0 = self.estimator.p0.diag();
        if p0.iter().any(|v| *v <= 0.0) {
            return Err(Error::scenario("estimator.p0", "must be > 0 (P_0 is positive definite)"));
        }
        if self.estimator.x0_error.iter().any(|v| !v.is_finite()) {
            return Err(Error::scenario("estimator.x0_error", "must be 4 finite numbers"));
        }
        self.sensor.validate()?;
        Disturbance::validate(&self.disturbance)?;
        let r = &self.reference;
        if r.amplitude.iter().chain(&r.frequency).chain(&r.phase).chain(&r.setpoint).any(|v| !v.is_finite()) {
            return Err(Error::scenario("reference", "values must be finite numbers"));
        }
        self.controller.validate()?;
        // The filters' shared checks (Ts, the assumed Q and R > 0): one validator, shared with
        // anyone who builds an estimator configuration directly (each filter's tuning is
        // checked by its own type when the scenario is resolved).
        self.estimator_config().validate()?;
        // t_settle beyond the duration is allowed (short smoke runs keep the default 2 s);
        // track_rmse is then empty (NaN), as no step is settled.
        if !(self.metrics.t_settle.is_finite() && self.metrics.t_settle >= 0.0) {
            return Err(Error::scenario("metrics.t_settle", "must be a finite number >= 0"));
        }
        pos("metrics.divergence_threshold", self.metrics.divergence_threshold)?;
        for (name, c) in &self.replay.columns {
            let key = format!("replay.columns.{name}");
            if !super::LOG_COLUMNS.contains(&name.as_str()) {
                return Err(Error::scenario(
                    key,
                    format!("not a column of the log format: one of {}", super::LOG_COLUMNS.join(", ")),
                ));
            }
            if c.column.is_empty() {
                return Err(Error::scenario(key, "an empty column name"));
            }
            if !(c.scale.is_finite() && c.scale != 0.0) {
                return Err(Error::scenario(
                    format!("{key}.scale"),
                    format!("{} is not allowed: a finite number other than 0", number(c.scale)),
                ));
            }
        }
        Ok(())
    }

    /// Bounds on physical values, so that an absurd value (a mass of 1e300 kg, a torque of
    /// 1e308 N·m) is an error naming the allowed range rather than a run of overflows.
    fn check_ranges(&self) -> Result<()> {
        let within = |key: &str, v: f64, lo: f64, hi: f64, unit: &str| -> Result<()> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                let v = number(v);
                let (lo, hi) =
                    (if lo.abs() >= 1e6 { format!("{lo:e}") } else { format!("{lo}") }, format!("{hi:e}"));
                let range = format!("between {lo} and {hi} {unit}");
                Err(Error::scenario(key, format!("{v} is not allowed: must be {}", range.trim_end())))
            }
        };
        let p = &self.plant;
        let n = &self.nominal;
        let one = |v: Option<f64>| v.map(PerJoint::Both);
        for (section, m1, m2, i1, i2, lc1, lc2, damping, frictionloss, armature) in [
            (
                "plant",
                one(p.m1),
                one(p.m2),
                one(p.i1),
                one(p.i2),
                one(p.lc1),
                one(p.lc2),
                p.damping,
                p.frictionloss,
                p.armature,
            ),
            (
                "nominal",
                one(Some(n.m1)),
                one(Some(n.m2)),
                one(Some(n.i1)),
                one(Some(n.i2)),
                one(Some(n.lc1)),
                one(Some(n.lc2)),
                Some(n.damping),
                one(Some(n.frictionloss)),
                Some(n.armature),
            ),
        ] {
            let values = [
                ("m1", m1, MAX_MASS, "kg"),
                ("m2", m2, MAX_MASS, "kg"),
                ("I1", i1, MAX_INERTIA, "kg m^2"),
                ("I2", i2, MAX_INERTIA, "kg m^2"),
                ("lc1", lc1, MAX_LENGTH, "m"),
                ("lc2", lc2, MAX_LENGTH, "m"),
                ("damping", damping, MAX_DAMPING, "N m s/rad"),
                ("frictionloss", frictionloss, MAX_TORQUE, "N m"),
                ("armature", armature, MAX_INERTIA, "kg m^2"),
            ];
            for (k, v, hi, unit) in values {
                match v {
                    Some(PerJoint::Both(v)) => within(&format!("{section}.{k}"), v, 0.0, hi, unit)?,
                    Some(PerJoint::Each(v)) => {
                        for (j, v) in v.iter().enumerate() {
                            within(&format!("{section}.{k}[{j}]"), *v, 0.0, hi, unit)?;
                        }
                    }
                    None => {}
                }
            }
        }
        within("nominal.l1", n.l1, 0.0, MAX_LENGTH, "m")?;
        for (k, v) in self.plant.initial_state.iter().enumerate() {
            within(&format!("plant.initial_state[{k}]"), *v, -MAX_ANGLE, MAX_ANGLE, "rad or rad/s")?;
        }
        for (k, v) in self.estimator.x0_error.iter().enumerate() {
            within(&format!("estimator.x0_error[{k}]"), *v, -MAX_ANGLE, MAX_ANGLE, "rad or rad/s")?;
        }
        let d = &self.disturbance;
        for (key, vals) in [("torque", d.torque), ("amplitude", d.amplitude), ("bound", d.bound)] {
            for (k, v) in vals.iter().enumerate() {
                within(&format!("disturbance.{key}[{k}]"), *v, -MAX_TORQUE, MAX_TORQUE, "N m")?;
            }
        }
        within("disturbance.frequency_hz", d.frequency_hz, -MAX_FREQUENCY, MAX_FREQUENCY, "Hz")?;
        within("disturbance.bandwidth", d.bandwidth, 0.0, MAX_FREQUENCY, "Hz")?;
        let r = &self.reference;
        for (key, vals, hi) in [
            ("amplitude", r.amplitude, MAX_ANGLE),
            ("frequency", r.frequency, MAX_FREQUENCY),
            ("phase", r.phase, MAX_ANGLE),
            ("setpoint", r.setpoint, MAX_ANGLE),
        ] {
            for (k, v) in vals.iter().enumerate() {
                within(&format!("reference.{key}[{k}]"), *v, -hi, hi, "")?;
            }
        }
        let c = &self.controller;
        within("controller.kd", c.kd, 0.0, MAX_GAIN, "")?;
        within("controller.lambda", c.lambda, 0.0, MAX_GAIN, "")?;
        if let Some(l) = c.torque_limit {
            within("controller.torque_limit", l, 0.0, MAX_TORQUE, "N m")?;
        }
        within(
            "metrics.divergence_threshold",
            self.metrics.divergence_threshold,
            0.0,
            MAX_ANGLE,
            "rad or rad/s",
        )?;
        Ok(())
    }

    /// Steps and substeps for a plant timestep `timestep` (s).
    ///
    /// # Errors
    /// When Ts is not an integer multiple of the timestep, or T is not one of Ts.
    pub fn timing(&self, timestep: f64) -> Result<Timing> {
        let ratio = self.ts / timestep;
        if ratio.is_nan() || ratio > MAX_SUBSTEPS as f64 {
            return Err(Error::scenario(
                "plant.timestep",
                format!("{timestep} s gives more than {MAX_SUBSTEPS} plant steps per control period"),
            ));
        }
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio.max(1.0) {
            return Err(Error::scenario(
                "ts",
                format!(
                    "{} s is not an integer multiple of the plant timestep {timestep} s: set ts to one (e.g. --set ts={}) or the plant timestep to a divisor of it (e.g. --set plant.timestep={})",
                    self.ts,
                    crate::format::number((self.ts / timestep).ceil() * timestep),
                    crate::format::number(self.ts / (self.ts / timestep).ceil())
                ),
            ));
        }
        let n = self.duration / self.ts;
        if n.is_nan() || n > MAX_STEPS as f64 {
            return Err(Error::scenario(
                "duration",
                format!("{} s is more than {MAX_STEPS} control periods of {} s", self.duration, self.ts),
            ));
        }
        let steps = n.round();
        if steps < 1.0 || (n - steps).abs() > 1e-6 * n.max(1.0) {
            return Err(Error::scenario(
                "duration",
                format!("{} s is not an integer multiple of ts = {} s", self.duration, self.ts),
            ));
        }
        Ok(Timing { steps: steps as usize, substeps: substeps as usize, timestep })
    }
}

impl Variance {
    /// Every entry of the diagonal finite and in [0, [`MAX_VARIANCE`]], naming `key`.
    pub(super) fn validate(&self, key: &str) -> Result<()> {
        let d = self.diag();
        if let Some(v) = d.iter().find(|v| !(v.is_finite() && (0.0..=MAX_VARIANCE).contains(*v))) {
            return Err(Error::scenario(
                key,
                format!("{} is not allowed: variances must be between 0 and {MAX_VARIANCE:e}", number(*v)),
            ));
        }
        Ok(())
    }
}

impl NominalConfig {
    #[allow(clippy::float_cmp)] // a sign is exactly 1 or -1
    /// Every parameter finite, positive where it must be, and no dry friction.
    pub(super) fn validate(&self) -> Result<()> {
        for (k, v, lo, hi) in [
            ("lc1_perp", self.lc1_perp, -MAX_LENGTH, MAX_LENGTH),
            ("lc2_perp", self.lc2_perp, -MAX_LENGTH, MAX_LENGTH),
            ("g", self.g, 0.0, 1e3),
            ("gravity_angle", self.gravity_angle, -MAX_ANGLE, MAX_ANGLE),
            ("offset[0]", self.offset[0], -MAX_ANGLE, MAX_ANGLE),
            ("offset[1]", self.offset[1], -MAX_ANGLE, MAX_ANGLE),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(Error::scenario(
                    format!("nominal.{k}"),
                    format!(
                        "{} is not allowed: must be between {} and {}",
                        number(v),
                        number(lo),
                        number(hi)
                    ),
                ));
            }
        }
        for (j, v) in self.sign.iter().enumerate() {
            if !(*v == 1.0 || *v == -1.0) {
                return Err(Error::scenario(
                    format!("nominal.sign[{j}]"),
                    format!("{} is not allowed: a joint's sign is 1 or -1", number(*v)),
                ));
            }
        }
        let positive = [("m1", self.m1), ("m2", self.m2), ("I1", self.i1), ("I2", self.i2), ("l1", self.l1)];
        for (k, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::scenario(
                    format!("nominal.{k}"),
                    format!("{} is not allowed: must be > 0", number(v)),
                ));
            }
        }
        let [b1, b2] = self.damping.joints();
        let [a1, a2] = self.armature.joints();
        for (k, v) in [
            ("lc1", self.lc1),
            ("lc2", self.lc2),
            ("damping", b1),
            ("damping", b2),
            ("armature", a1),
            ("armature", a2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::scenario(
                    format!("nominal.{k}"),
                    format!("{} is not allowed: must be >= 0", number(v)),
                ));
            }
        }
        if self.frictionloss != 0.0 {
            return Err(Error::scenario(
                "nominal.frictionloss",
                format!(
                    "{} is not allowed: the analytic model has no dry friction, only 0",
                    number(self.frictionloss)
                ),
            ));
        }
        Ok(())
    }
}
