//! The closed loop of an arm with n joints (docs/arms.md): the loop of docs/loop.md — plant →
//! process noise → sensor → estimator → controller → record — with vectors of n joints, MuJoCo
//! as the true plant, the paper's controller built from MuJoCo alone ([`MujocoSliding`]) and
//! the estimators on MuJoCo as their nominal model.
//!
//! [`JointSetup`] is a scenario resolved for such an arm at plan time (every per-joint vector
//! checked against the arm); [`run_joint_episode`] runs one episode, allocating nothing per
//! period; [`JointMetrics`] are its per-joint metrics (`joints.csv`) and the scalar ones of
//! `summary.csv` (`err_q`, `err_dq`).

use crate::control::{JointGains, JointReference, MujocoSliding};
use crate::estimator::{Branch, Diagnostics, Estimator, Extras, FilterError, MeasureMode, Measurement};
use crate::metrics::{BoundFlag, DivergedReason, Learned, Prediction, RunMetrics};
use crate::plant::{Integrator, JointArm, JointPlant, add_end_effector_payload, load_arm_model};
use crate::scenario::{DisturbanceKind, Scenario, Timing, Variance};
use crate::sensor::stream;
use crate::{Error, Result};
use mujoco_rs::prelude::MjModel;
use nalgebra::{DMatrix, DMatrixView};
use rand::Rng;
use rand_distr::StandardNormal;
use std::path::PathBuf;

/// A scenario resolved for an arm with n joints: the model, its arm, and every per-joint vector.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSetup {
    /// `plant.model` as given (a built-in arm name or a file).
    pub model: PathBuf,
    /// The arm read from the model.
    pub arm: JointArm,
    /// The payload at the end-effector body, kg (`plant.payload`; the filters and the
    /// controller do not know it).
    pub payload: f64,
    /// Viscous damping added to each of the plant's joints, N·m·s/rad (`joints.added_damping`;
    /// not in the nominal model).
    pub added_damping: Vec<f64>,
    /// Dry friction added to each of the plant's joints, N·m (`joints.added_frictionloss`).
    pub added_frictionloss: Vec<f64>,
    /// The nominal model's file (`nominal.model`, default `plant.model`).
    pub nominal_file: PathBuf,
    /// Its arm (the same joints, by name and order, as the plant's).
    pub nominal_arm: JointArm,
    /// The payload the nominal model carries at its end effector, kg (`nominal.payload`).
    pub nominal_payload: f64,
    /// The nominal model's end-effector body mass, kg ([`Self::nominal_end_effector_mass`]).
    nominal_end_effector_mass: f64,
    /// The plant's timestep, s (`plant.timestep`, or the model's own).
    pub timestep: f64,
    /// `plant.integrator`, when given (else the model's own).
    pub integrator: Option<Integrator>,
    /// The nominal model's integrator for its one step per period (the model's own when Euler
    /// or implicitfast, else Euler).
    pub nominal_integrator: Integrator,
    /// Reference: q_d = home + amplitude ⊙ sin(frequency t + phase), rad, rad/s, rad.
    pub amplitude: Vec<f64>,
    /// Angular frequency per joint, rad/s.
    pub frequency: Vec<f64>,
    /// Phase per joint, rad.
    pub phase: Vec<f64>,
    /// Constant load torque per joint, N·m.
    pub disturbance: Vec<f64>,
    /// The controller's gains and limits.
    pub gains: JointGains,
    /// True process-noise variances per period (2n).
    pub q_true: Vec<f64>,
    /// True measurement-noise variances (2n; the first m read).
    pub r_true: Vec<f64>,
    /// The filters' Q (2n).
    pub q_filter: Vec<f64>,
    /// The filters' R (2n).
    pub r_filter: Vec<f64>,
    /// P₀'s diagonal (2n).
    pub p0: Vec<f64>,
}

/// Whether scenario `sc` runs an arm with n ≠ 2 joints (its `plant.model` names one), and the
/// loaded model if so.
///
/// # Errors
/// A built-in arm that does not compile (a file that does not is left to the two-link loader).
pub fn joint_model(sc: &Scenario) -> Result<Option<MjModel>> {
    let Some(path) = sc.arm_model_candidate() else { return Ok(None) };
    let is_builtin = crate::plant::builtin_arm(path.as_os_str()).is_some();
    // A file that does not compile is the two-link loader's to report, as it always was.
    match load_arm_model(path) {
        Ok(model) => Ok(crate::plant::is_joint_arm(&model).then_some(model)),
        Err(e) if is_builtin => Err(e),
        Err(_) => Ok(None),
    }
}

/// The first key of scenario `sc` that only an arm with n joints reads (`nominal.model`,
/// `nominal.payload`, `[joints]`), if it sets one: the two-link plan refuses it.
pub(crate) fn joint_only_key(sc: &Scenario) -> Option<String> {
    if sc.nominal.model.is_some() {
        return Some("nominal.model".into());
    }
    if sc.nominal.payload.is_some() {
        return Some("nominal.payload".into());
    }
    if sc.nominal.joints.is_some() {
        return Some("nominal.joints".into());
    }
    if sc.joints.is_empty() {
        return None;
    }
    match toml::Value::try_from(&sc.joints) {
        Ok(toml::Value::Table(t)) => t.keys().next().map(|k| format!("joints.{k}")),
        _ => Some("joints".into()),
    }
}

fn variances(
    given: &Option<crate::scenario::PerJointN>,
    fallback: &Variance,
    key: &str,
    len: usize,
) -> Result<Vec<f64>> {
    let v = match given {
        Some(g) => g.values(key, len, "state entries")?,
        None => match fallback {
            Variance::Scalar(v) => vec![*v; len],
            Variance::Diagonal(_) => {
                return Err(Error::scenario(
                    format!("noise.{key}"),
                    format!(
                        "is a list of 4, for the two-link arm; this arm has {len} state entries: give a number, or joints.{key} = a list of {len}"
                    ),
                ));
            }
        },
    };
    if let Some(bad) =
        v.iter().find(|x| !(x.is_finite() && **x >= 0.0 && **x <= crate::scenario::MAX_VARIANCE))
    {
        return Err(Error::scenario(
            format!("joints.{key}"),
            format!("{bad} is not allowed: must be in [0, {}]", crate::scenario::MAX_VARIANCE),
        ));
    }
    Ok(v)
}

impl JointSetup {
    /// Resolves scenario `sc` for the arm of `model` (what [`joint_model`] loaded).
    ///
    /// # Errors
    /// [`Error::Scenario`] naming a per-joint value of the wrong length or out of range, a
    /// reference outside a joint's range, or a two-link setting that does not apply to the arm
    /// (the two-link `[reference]`, `[disturbance]`, `[nominal]`, initial state and x̂₀ error,
    /// the sensor's outliers and quantization, the controller's torque limit); [`Error::Model`]
    /// when the model is not an arm the loop drives.
    #[allow(clippy::float_cmp)] // "not the default" is an exact comparison with the default's bits
    pub fn resolve(sc: &Scenario, model: &MjModel) -> Result<Self> {
        let path = sc.plant.model.clone().unwrap_or_default();
        let source_name = path.display().to_string();
        let arm = JointArm::of(model)
            .map_err(|message| Error::Model { source_name: source_name.clone(), message })?;
        let n = arm.joints();
        let d = Scenario::default();
        let joints = crate::format::count(n, "joint");
        let two_link = |key: &str, what: &str| {
            Err(Error::scenario(
                key,
                format!("is a two-link setting; the arm {source_name} has {joints}: {what} (docs/arms.md)"),
            ))
        };
        if sc.reference != d.reference {
            return two_link("reference", "set joints.amplitude, joints.frequency, joints.phase");
        }
        if sc.disturbance.kind != DisturbanceKind::None {
            return two_link(
                "disturbance.kind",
                "set disturbance.kind = \"none\" and joints.disturbance (a constant load torque per joint)",
            );
        }
        let nominal_params =
            crate::scenario::NominalConfig { model: None, payload: None, joints: None, ..sc.nominal.clone() };
        if sc.nominal.joints.is_some() {
            return Err(Error::scenario(
                "nominal.joints",
                "is read by `check` only: a run's nominal model has the plant's joints, by name and in order",
            ));
        }
        if nominal_params != d.nominal {
            return two_link(
                "nominal",
                "the estimators' and the controller's model is the arm's own file without the plant's overrides",
            );
        }
        if sc.plant.initial_state != d.plant.initial_state {
            return two_link("plant.initial_state", "the arm starts at rest at its `home` keyframe");
        }
        if sc.estimator.x0_error != d.estimator.x0_error {
            return two_link("estimator.x0_error", "the filters start at the true state");
        }
        if sc.sensor.outlier_probability > 0.0 || sc.sensor.quantization > 0.0 {
            return two_link(
                "sensor",
                "outliers and quantization come to arms with n joints later; readings are Gaussian, with dropouts",
            );
        }
        if sc.controller.torque_limit.is_some() {
            return two_link("controller.torque_limit", "each joint's limit is its motor's ctrlrange");
        }
        if sc.controller.feedback != crate::control::Feedback::Estimator {
            return two_link("controller.feedback", "the controller feeds back the estimate");
        }
        let o = sc.plant.overrides();
        let others = crate::plant::PlantOverrides { payload: None, payload_offset: None, ..o };
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(others)
            && let Some(key) = t.keys().next()
        {
            return two_link(
                &format!("plant.{key}"),
                "of the parameter overrides only plant.payload (kg at the end effector) applies",
            );
        }
        if o.payload_offset.is_some() {
            return two_link(
                "plant.payload_offset",
                "the payload sits at the end-effector body's centre of mass",
            );
        }
        if sc.plant.joints.is_some() || sc.plant.actuators != crate::plant::ActuatorPolicy::Torque {
            return two_link(
                "plant.joints/plant.actuators",
                "every joint of the file is the arm's, driven by its torque motor",
            );
        }
        let j = &sc.joints;
        let per_joint =
            |v: &Option<crate::scenario::PerJointN>, key: &str, default: f64| -> Result<Vec<f64>> {
                let v = match v {
                    Some(v) => v.values(key, n, "joints")?,
                    None => vec![default; n],
                };
                if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                    return Err(Error::scenario(
                        format!("joints.{key}"),
                        format!("{bad} is not allowed: must be finite"),
                    ));
                }
                Ok(v)
            };
        let amplitude = per_joint(&j.amplitude, "amplitude", 0.1)?;
        let frequency = per_joint(&j.frequency, "frequency", 1.0)?;
        let phase = per_joint(&j.phase, "phase", 0.0)?;
        let disturbance = per_joint(&j.disturbance, "disturbance", 0.0)?;
        let added_damping = per_joint(&j.added_damping, "added_damping", 0.0)?;
        let added_frictionloss = per_joint(&j.added_frictionloss, "added_frictionloss", 0.0)?;
        for (key, v, unit) in [
            ("added_damping", &added_damping, "N m s/rad"),
            ("added_frictionloss", &added_frictionloss, "N m"),
        ] {
            if let Some(bad) = v.iter().find(|x| !(0.0..=crate::scenario::MAX_TORQUE).contains(*x)) {
                return Err(Error::scenario(
                    format!("joints.{key}"),
                    format!("{bad} {unit} is not allowed: must be in [0, {}]", crate::scenario::MAX_TORQUE),
                ));
            }
        }
        for (k, name) in arm.names.iter().enumerate() {
            let [lo, hi] = arm.range[k];
            let (a, h) = (amplitude[k].abs(), arm.home[k]);
            if h - a < lo || h + a > hi {
                return Err(Error::scenario(
                    "joints.amplitude",
                    format!(
                        "joint `{name}`: the reference {h:.4} ± {a} rad leaves the joint's range [{lo}, {hi}] rad"
                    ),
                ));
            }
            if disturbance[k].abs() > crate::scenario::MAX_TORQUE {
                return Err(Error::scenario(
                    "joints.disturbance",
                    format!("{} N m is beyond ±{} N m", disturbance[k], crate::scenario::MAX_TORQUE),
                ));
            }
        }
        if sc.controller.kd != d.controller.kd && j.kd.is_some()
            || sc.controller.lambda != d.controller.lambda && j.lambda.is_some()
        {
            return Err(Error::scenario(
                "controller",
                "both controller.kd/lambda and joints.kd/lambda are given: give the per-joint ones only",
            ));
        }
        let mut gains = JointGains::uniform(&sc.controller, n);
        gains.kd = per_joint(&j.kd, "kd", sc.controller.kd)?.into();
        gains.lambda = per_joint(&j.lambda, "lambda", sc.controller.lambda)?.into();
        gains.torque_limit = arm.torque_limit.clone().into();
        // A bad per-joint gain is named by the key that gave it.
        gains.validate(n).map_err(|e| match e {
            Error::Scenario { key, message }
                if key == "controller.kd" && j.kd.is_some()
                    || key == "controller.lambda" && j.lambda.is_some() =>
            {
                Error::Scenario { key: key.replace("controller.", "joints."), message }
            }
            e => e,
        })?;
        let payload = sc.plant.payload.unwrap_or(0.0);
        let nominal_file = sc.nominal.model.clone().unwrap_or_else(|| path.clone());
        if crate::plant::is_urdf(&nominal_file) {
            return Err(Error::scenario(
                "nominal.model",
                format!(
                    "{} is a URDF, which `check` compares with the plant (docs/check.md); a run's nominal model is an MJCF with one torque motor per joint",
                    nominal_file.display()
                ),
            ));
        }
        let (nominal_arm, nominal_file_mass) = if nominal_file == path {
            (arm.clone(), model.body_mass()[arm.end_effector])
        } else {
            let nominal_name = nominal_file.display().to_string();
            let in_key = |e: Error| Error::scenario("nominal.model", crate::error::one_line(&e.to_string()));
            let m = load_arm_model(&nominal_file).map_err(in_key)?;
            let a = JointArm::of(&m)
                .map_err(|message| in_key(Error::Model { source_name: nominal_name.clone(), message }))?;
            if a.names != arm.names {
                return Err(Error::scenario(
                    "nominal.model",
                    format!(
                        "{nominal_name} has the joints {}; the plant's are {}: the nominal model must have the plant's joints, by name and in order",
                        a.names.join(", "),
                        arm.names.join(", ")
                    ),
                ));
            }
            let mass = m.body_mass()[a.end_effector];
            (a, mass)
        };
        let nominal_payload = sc.nominal.payload.unwrap_or(0.0);
        for (key, kg) in [("plant.payload", payload), ("nominal.payload", nominal_payload)] {
            if !(kg.is_finite() && (0.0..=crate::scenario::MAX_MASS).contains(&kg)) {
                return Err(Error::scenario(
                    key,
                    format!("{kg} kg is not allowed: must be in [0, {}]", crate::scenario::MAX_MASS),
                ));
            }
        }
        let timestep = sc.plant.timestep.unwrap_or(model.opt().timestep);
        let integrator = sc.plant.integrator.or_else(|| Integrator::from_mujoco(model.opt().integrator));
        let nominal_integrator = match integrator {
            Some(i @ (Integrator::Euler | Integrator::Implicitfast)) => i,
            _ => Integrator::Euler,
        };
        let len = 2 * n;
        Ok(Self {
            model: path,
            amplitude,
            frequency,
            phase,
            disturbance,
            gains,
            q_true: variances(&j.process_true, &sc.noise.process_true, "process_true", len)?,
            r_true: variances(&j.measurement_true, &sc.noise.measurement_true, "measurement_true", len)?,
            q_filter: variances(&j.process_filter, &sc.noise.process_filter, "process_filter", len)?,
            r_filter: variances(
                &j.measurement_filter,
                &sc.noise.measurement_filter,
                "measurement_filter",
                len,
            )?,
            p0: match sc.estimator.p0 {
                Variance::Scalar(v) => vec![v; len],
                Variance::Diagonal(_) => {
                    return two_link("estimator.p0", "give a number (P₀ = p0 I)");
                }
            },
            added_damping,
            added_frictionloss,
            arm,
            payload,
            nominal_file,
            nominal_arm,
            nominal_payload,
            nominal_end_effector_mass: nominal_file_mass + nominal_payload,
            timestep,
            integrator: sc.plant.integrator,
            nominal_integrator,
        })
    }

    /// The number of joints n.
    pub fn joints(&self) -> usize {
        self.arm.joints()
    }

    /// The plant's model: the file with the payload at the end effector, the added damping and
    /// dry friction on its joints, and the scenario's timestep and integrator where it gives
    /// them.
    ///
    /// # Errors
    /// A model that no longer loads.
    pub fn plant_model(&self) -> Result<MjModel> {
        let mut model = load_arm_model(&self.model)?;
        add_end_effector_payload(&mut model, &self.arm, self.payload);
        for (k, &dof) in self.arm.dof.iter().enumerate() {
            model.dof_damping_mut()[dof] += self.added_damping[k];
            model.dof_frictionloss_mut()[dof] += self.added_frictionloss[k];
        }
        model.opt_mut().timestep = self.timestep;
        if let Some(i) = self.integrator {
            model.opt_mut().integrator = i.to_mujoco() as i32;
        }
        Ok(model)
    }

    /// The nominal model (the estimators' and the controller's): `nominal.model` (default the
    /// plant's file) with `nominal.payload` at its end effector, without the plant's overrides.
    ///
    /// # Errors
    /// A model that no longer loads.
    pub fn nominal_model(&self) -> Result<MjModel> {
        let mut model = load_arm_model(&self.nominal_file)?;
        add_end_effector_payload(&mut model, &self.nominal_arm, self.nominal_payload);
        Ok(model)
    }

    /// The nominal model's mass of its end-effector body, kg (the file's, plus
    /// `nominal.payload`, as [`Self::nominal_model`] has it): the body `dmekf`'s m̂ and `imm`'s
    /// modes put a payload on.
    pub fn nominal_end_effector_mass(&self) -> f64 {
        self.nominal_end_effector_mass
    }

    /// The MJCF text of the nominal model's file (`nominal.model`): a built-in arm's own text,
    /// or the file as read. It is what [`Self::nominal_model`] compiles before the nominal
    /// payload is added (a plug-in's init message carries it: docs/plugin-protocol.md).
    ///
    /// # Errors
    /// [`Error::Model`] when the file can no longer be read.
    pub fn nominal_mjcf(&self) -> Result<String> {
        let spec = self.nominal_file.as_os_str();
        if let Some(text) = crate::plant::builtin_arm(spec).or_else(|| crate::plant::builtin_model(spec)) {
            return Ok(text.to_string());
        }
        std::fs::read_to_string(&self.nominal_file).map_err(|e| Error::Model {
            source_name: self.nominal_file.display().to_string(),
            message: format!("cannot read it: {e}"),
        })
    }

    /// The true plant of a run (stepping `substeps` model steps per period) and the controller
    /// on the nominal model: what every run of the setup builds before its loop.
    ///
    /// # Errors
    /// A model that no longer loads, or that the controller cannot evaluate.
    pub fn plant_and_controller(&self, substeps: usize) -> Result<(JointPlant, MujocoSliding)> {
        let plant = JointPlant::new(self.plant_model()?, self.arm.clone(), substeps)?;
        let dynamics =
            crate::plant::dynamics::MujocoDynamics::new(&self.nominal_model()?).map_err(|message| {
                Error::Model { source_name: self.nominal_file.display().to_string(), message }
            })?;
        Ok((plant, MujocoSliding::new(dynamics, self.gains.clone())?))
    }

    /// The start state (home pose, at rest), 2n entries.
    pub fn x0(&self) -> Vec<f64> {
        let mut x = self.arm.home.clone();
        x.resize(2 * self.joints(), 0.0);
        x
    }
}

/// The per-joint metrics of one run of an arm with n joints (`joints.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct JointMetrics {
    /// The joints' names.
    pub names: Vec<String>,
    /// √mean (q̂ − q)² per joint over the covered steps, rad.
    pub est_rmse_q: Vec<f64>,
    /// √mean (q̂̇ − q̇)² per joint, rad/s.
    pub est_rmse_dq: Vec<f64>,
    /// √mean (q − q_d)² per joint over t ≥ t_settle, rad.
    pub track_rmse_q: Vec<f64>,
    /// √mean u² per joint, N·m.
    pub u_rms: Vec<f64>,
}

impl JointMetrics {
    /// One line of text holding every value bit for bit (a JSON list of the joints, each its
    /// name and its four values in shortest round-trip form, NaN empty): the journal's field.
    pub(crate) fn encode(&self) -> String {
        let rows: Vec<(&str, [String; 4])> = (0..self.names.len())
            .map(|k| {
                let v = [self.est_rmse_q[k], self.est_rmse_dq[k], self.track_rmse_q[k], self.u_rms[k]];
                (self.names[k].as_str(), v.map(|x| if x.is_nan() { String::new() } else { format!("{x}") }))
            })
            .collect();
        serde_json::to_string(&rows).unwrap_or_default()
    }

    /// What [`JointMetrics::encode`] wrote (None for anything else).
    pub(crate) fn decode(text: &str) -> Option<Self> {
        let rows: Vec<(String, [String; 4])> = serde_json::from_str(text).ok()?;
        let mut m = Self {
            names: Vec::with_capacity(rows.len()),
            est_rmse_q: Vec::with_capacity(rows.len()),
            est_rmse_dq: Vec::with_capacity(rows.len()),
            track_rmse_q: Vec::with_capacity(rows.len()),
            u_rms: Vec::with_capacity(rows.len()),
        };
        let num = |v: &str| if v.is_empty() { Some(f64::NAN) } else { v.parse::<f64>().ok() };
        for (name, v) in rows {
            m.names.push(name);
            m.est_rmse_q.push(num(&v[0])?);
            m.est_rmse_dq.push(num(&v[1])?);
            m.track_rmse_q.push(num(&v[2])?);
            m.u_rms.push(num(&v[3])?);
        }
        Some(m)
    }

    /// RMS over joints of the position estimation errors, rad (`summary.csv`'s `err_q`).
    pub fn err_q(&self) -> f64 {
        rms(&self.est_rmse_q)
    }

    /// RMS over joints of the velocity estimation errors, rad/s (`err_dq`).
    pub fn err_dq(&self) -> f64 {
        rms(&self.est_rmse_dq)
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// The preallocated vectors of one episode (nothing is allocated per period).
struct Buffers {
    x: Vec<f64>,
    xhat: Vec<f64>,
    e: Vec<f64>,
    w: Vec<f64>,
    y: Vec<f64>,
    u: Vec<f64>,
    qd: Vec<f64>,
    dqd: Vec<f64>,
    ddqd: Vec<f64>,
    /// u_k and the applied torque, for a recorder (empty without one).
    u_held: Vec<f64>,
    u_applied: Vec<f64>,
}

/// Runs one episode of `setup` with timing `tm` on `plant` (built from
/// [`JointSetup::plant_model`]), controller `ctrl` and estimator `est` (reset here), noise from
/// `seed`; returns the run's metrics (`summary.csv`'s scalar columns: the two-link per-joint ones
/// NaN), the per-joint ones, and the seconds the estimator spent in its own steps. A diverging
/// filter ends the run early and is flagged; it is never an error.
#[allow(clippy::too_many_arguments)] // the loop's inputs
pub fn run_joint_episode(
    sc: &Scenario,
    setup: &JointSetup,
    tm: &Timing,
    plant: &mut JointPlant,
    ctrl: &mut MujocoSliding,
    est: &mut dyn Estimator,
    seed: u64,
) -> (RunMetrics, JointMetrics, f64) {
    run_joint_episode_recorded(sc, setup, tm, plant, ctrl, est, seed, &mut NoJointRecord)
}

/// One period of an arm with n joints as a [`JointRecorder`] sees it (the trace's row): every
/// slice has n entries (joints in model order) or 2n ((q, q̇)).
#[derive(Debug)]
pub(crate) struct JointStepRecord<'a> {
    /// Time t_{k+1}, s.
    pub t: f64,
    /// True state x_{k+1} (2n).
    pub x: &'a [f64],
    /// The reading y_{k+1} (m entries; None on a dropout).
    pub y: Option<&'a [f64]>,
    /// Estimate x̂_{k+1} (2n).
    pub xhat: &'a [f64],
    /// Its covariance (2n×2n), if the estimator has one.
    pub p: Option<DMatrixView<'a, f64>>,
    /// The reference positions q_d(t_{k+1}) (n).
    pub qd: &'a [f64],
    /// The torque u_k held over the period ending at t_{k+1}, N·m (n).
    pub u: &'a [f64],
    /// The load torque held over it, N·m (n).
    pub d: &'a [f64],
    /// The torque the motors applied for u_k at t_{k+1} (MuJoCo's `qfrc_actuator`: u clamped
    /// to the motor's range), N·m (n).
    pub u_applied: &'a [f64],
    /// The controller's sliding variable σ at t_{k+1} (n), rad/s.
    pub sigma: &'a [f64],
    /// The estimator's extras (m̂2, μ, the AREKF's branch).
    pub extras: &'a Extras,
    /// The per-joint disturbance estimate d̂ (n), N·m, of a filter that learns one.
    pub d_hat: Option<&'a [f64]>,
    /// NEES (x̂ − x)ᵀ P⁻¹ (x̂ − x), if the estimator has a covariance.
    pub nees: Option<f64>,
    /// NIS per reading component, if it has one and a reading arrived.
    pub nis: Option<f64>,
    /// The estimator's diagnostics of the last update (its innovation and covariance), when a
    /// reading arrived.
    pub diagnostics: Option<&'a Diagnostics>,
}

/// Observer of the n-joint loop: called once per recorded period, after the controller.
pub(crate) trait JointRecorder {
    /// Whether the loop should build records at all (false: [`NoJointRecord`], whose loop
    /// does exactly what it did without recorders).
    const ACTIVE: bool = true;
    /// Records one period.
    fn record(&mut self, r: &JointStepRecord<'_>);
}

/// The recorder that records nothing.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct NoJointRecord;

impl JointRecorder for NoJointRecord {
    const ACTIVE: bool = false;
    fn record(&mut self, _r: &JointStepRecord<'_>) {}
}

/// [`run_joint_episode`] with every period handed to `rec` (a trace: `run --traces`). The
/// recorder's buffers are allocated before the loop, so a recorder that allocates nothing per
/// call keeps the loop allocation-free.
#[allow(clippy::too_many_arguments)] // the loop's inputs
pub(crate) fn run_joint_episode_recorded<R: JointRecorder>(
    sc: &Scenario,
    setup: &JointSetup,
    tm: &Timing,
    plant: &mut JointPlant,
    ctrl: &mut MujocoSliding,
    est: &mut dyn Estimator,
    seed: u64,
    rec: &mut R,
) -> (RunMetrics, JointMetrics, f64) {
    let n = setup.joints();
    let len = 2 * n;
    let mode = sc.sensor.measure;
    let m = if mode == MeasureMode::Full { len } else { n };
    let mut process = stream(seed, "process");
    let mut noise = stream(seed, "sensor");
    let mut faults = stream(seed, "sensor-faults");
    let threshold = sc.metrics.divergence_threshold;
    let sd = |v: &[f64]| v.iter().map(|x| x.sqrt()).collect::<Vec<f64>>();
    let (q_sd, r_sd) = (sd(&setup.q_true), sd(&setup.r_true));
    let mut b = Buffers {
        x: setup.x0(),
        xhat: vec![0.0; len],
        e: vec![0.0; len],
        w: vec![0.0; len],
        y: vec![0.0; m],
        u: vec![0.0; n],
        qd: vec![0.0; n],
        dqd: vec![0.0; n],
        ddqd: vec![0.0; n],
        u_held: if R::ACTIVE { vec![0.0; n] } else { Vec::new() },
        u_applied: if R::ACTIVE { vec![0.0; n] } else { Vec::new() },
    };
    plant.set_state(&b.x);
    let p0 = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&setup.p0));
    est.reset(&b.x, p0.as_view());
    reference(setup, 0.0, &mut b);
    ctrl.control(&b.x, &JointReference { q: &b.qd, dq: &b.dqd, ddq: &b.ddqd }, &mut b.u);

    let mut sse = vec![0.0; len];
    let mut track_sse = vec![0.0; n];
    let mut u_sq = vec![0.0; n];
    let (mut nees_sum, mut nees_n, mut nis_sum, mut nis_n, mut track_n) = (0.0, 0usize, 0.0, 0usize, 0usize);
    let (mut max_abs_u, mut steps, mut branch_n, mut robust_n) = (0.0_f64, 0usize, 0usize, 0usize);
    let mut diverged = None;
    let mut filter_time = std::time::Duration::ZERO;
    for k in 0..tm.steps {
        let t_next = (k + 1) as f64 * sc.ts;
        // 1. Plant: hold u_k and the load torque over one period.
        plant.step_period(&b.u, &setup.disturbance);
        // 2. Process noise, then mj_forward.
        for (w, s) in b.w.iter_mut().zip(&q_sd) {
            *w = s * process.sample::<f64, _>(StandardNormal);
        }
        plant.perturb(&b.w);
        plant.state_into(&mut b.x);
        // 3. Sensor (the same draws every period, so a dropout never shifts the noise).
        for (i, y) in b.y.iter_mut().enumerate() {
            *y = b.x[i] + r_sd[i] * noise.sample::<f64, _>(StandardNormal);
        }
        let dropped = faults.random::<f64>() < sc.sensor.dropout_probability;
        let z = (!dropped).then(|| Measurement::new(mode, &b.y));
        // 4. Estimator.
        if let Some(o) = est.oracle() {
            o.observe_truth(&b.x);
        }
        let start = std::time::Instant::now();
        let filter = est.step(&b.u, sc.ts, z.as_ref());
        filter_time += start.elapsed();
        b.xhat.copy_from_slice(est.estimate());
        let has_cov = est.covariance().is_some();
        let mut err = 0.0_f64;
        for i in 0..len {
            b.e[i] = b.xhat[i] - b.x[i];
            err = err.max(b.e[i].abs());
        }
        let finite = b.x.iter().chain(&b.xhat).all(|v| v.is_finite());
        let reason = if plant.unstable() {
            Some(DivergedReason::MujocoWarning)
        } else if let Err(e) = filter {
            Some(match e {
                FilterError::NonFinite => DivergedReason::NonFinite,
                _ => DivergedReason::Covariance,
            })
        } else if !finite {
            Some(DivergedReason::NonFinite)
        } else if has_cov && (err.is_nan() || err > threshold) {
            Some(DivergedReason::Threshold)
        } else {
            None
        };
        if let Some(reason) = reason {
            diverged = Some((k + 1, reason));
            break;
        }
        if R::ACTIVE {
            b.u_held.copy_from_slice(&b.u);
            plant.applied_torque_into(&mut b.u_applied);
        }
        // 5. Controller on the estimate, reference at t_{k+1}.
        reference(setup, t_next, &mut b);
        ctrl.control(&b.xhat, &JointReference { q: &b.qd, dq: &b.dqd, ddq: &b.ddqd }, &mut b.u);
        // 6. Metrics.
        steps += 1;
        for (s, e) in sse.iter_mut().zip(&b.e) {
            *s += e * e;
        }
        let nees = est.nees(&b.e);
        if let Some(v) = nees
            && v.is_finite()
        {
            nees_sum += v / len as f64;
            nees_n += 1;
        }
        let diag = est.diagnostics();
        if z.is_some()
            && diag.m > 0
            && let Some(v) = diag.nis
            && v.is_finite()
        {
            nis_sum += v / diag.m as f64;
            nis_n += 1;
        }
        // The branch of this step's update (the AREKF's robust share), as the two-link loop counts it.
        if z.is_some() {
            match est.extras().branch {
                Branch::None => {}
                Branch::Ekf => branch_n += 1,
                Branch::Robust => {
                    branch_n += 1;
                    robust_n += 1;
                }
            }
        }
        if R::ACTIVE {
            let nis = diag.nis.filter(|_| z.is_some() && diag.m > 0).map(|v| v / diag.m as f64);
            rec.record(&JointStepRecord {
                t: t_next,
                x: &b.x,
                y: z.as_ref().map(|_| b.y.as_slice()),
                xhat: &b.xhat,
                p: est.covariance(),
                qd: &b.qd,
                u: &b.u_held,
                d: &setup.disturbance,
                u_applied: &b.u_applied,
                sigma: ctrl.sigma(),
                extras: &est.extras(),
                d_hat: est.joint_disturbance(),
                nees,
                nis,
                diagnostics: z.is_some().then_some(diag),
            });
        }
        if t_next >= sc.metrics.t_settle - 1e-12 {
            for ((s, x), qd) in track_sse.iter_mut().zip(&b.x).zip(&b.qd) {
                let e = x - qd;
                *s += e * e;
            }
            track_n += 1;
        }
        for (s, u) in u_sq.iter_mut().zip(&b.u) {
            *s += u * u;
            max_abs_u = max_abs_u.max(u.abs());
        }
    }
    let ratio = |s: f64, c: usize| if c == 0 { f64::NAN } else { s / c as f64 };
    let u_all: f64 = u_sq.iter().sum();
    let metrics = RunMetrics {
        est_rmse: [f64::NAN; 4],
        track_rmse: [f64::NAN; 2],
        anees: ratio(nees_sum, nees_n),
        anis: ratio(nis_sum, nis_n),
        robust_fraction: ratio(robust_n as f64, branch_n),
        u_rms: ratio(u_all, steps * n).sqrt(),
        max_abs_u: if steps == 0 { f64::NAN } else { max_abs_u },
        diverged: diverged.is_some(),
        diverged_step: diverged.map(|d| d.0),
        diverged_reason: diverged.map(|d| d.1),
        steps,
        // m̂2 is the end-effector body's mass (d̂ has a column per joint only in the trace).
        learned: Learned { m2_hat: est.extras().m2_hat, d_hat: None },
        bound: [f64::NAN; 4],
        bound_flag: BoundFlag::NotApplicable,
        ljung_box: [f64::NAN; 2],
        prediction: Prediction::NONE,
    };
    let joints = JointMetrics {
        names: setup.arm.names.clone(),
        est_rmse_q: (0..n).map(|i| ratio(sse[i], steps).sqrt()).collect(),
        est_rmse_dq: (0..n).map(|i| ratio(sse[n + i], steps).sqrt()).collect(),
        track_rmse_q: track_sse.iter().map(|s| ratio(*s, track_n).sqrt()).collect(),
        u_rms: u_sq.iter().map(|s| ratio(*s, steps).sqrt()).collect(),
    };
    (metrics, joints, filter_time.as_secs_f64())
}

/// q_d, q̇_d, q̈_d at time `t` into the buffers.
#[inline]
fn reference(setup: &JointSetup, t: f64, b: &mut Buffers) {
    setup.reference_into(t, &mut b.qd, &mut b.dqd, &mut b.ddqd);
}

impl JointSetup {
    /// The reference at time `t`: q_d, q̇_d, q̈_d into `q`, `dq`, `ddq` (n entries each).
    #[inline]
    pub fn reference_into(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        for i in 0..self.joints() {
            let (a, w) = (self.amplitude[i], self.frequency[i]);
            let (s, c) = (w * t + self.phase[i]).sin_cos();
            q[i] = self.arm.home[i] + a * s;
            dq[i] = a * w * c;
            ddq[i] = -a * w * w * s;
        }
    }
}
