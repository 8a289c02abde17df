//! Plant-vs-model consistency (`arekf-bench check`): how far MuJoCo's dynamics of a model file
//! are from the analytic model with given parameters (by default Table I, or a scenario's
//! `[nominal]` section), for a team that keeps such checks in its CI.
//!
//! The report has one case per quantity — the model's conventions, the mass matrix, the bias
//! force, the forward acceleration and a 1 s open-loop trajectory — each with its largest
//! deviation, tolerance and unit, and where the largest deviation occurred, as text, JSON or
//! JUnit XML. The open-loop case steps the analytic model by the model's own integrator at the
//! model's own timestep ([`Scheme`]: MuJoCo's semi-implicit Euler, with the damping implicit
//! under `eulerdamp`; implicitfast; implicit; RK4), so that only round-off separates the two
//! trajectories of a matching model; the report names the scheme. The identities hold to round-off
//! (≈1e-14) for the shipped Table I model; any parameter edit (a 1 g mass change moves the
//! mass matrix by 6e-5 kg·m²) fails them.
//!
//! The conventions a model must follow are those of [`crate::plant::conventions()`]; a model that
//! breaks one fails the `conventions` case with a message naming the convention.

use crate::arm::ArmParams;
use crate::cli::CheckArgs;
use crate::math::{State, Vec2, positions, velocities};
use crate::plant::mujoco::object_name;
use crate::plant::{AnalyticPlant, Integrator, MujocoPlant, PerJoint, Plant, PlantOverrides, Scheme};
pub use crate::plant::{ModelParams, conventions};
use crate::scenario::{Engine, ScenarioSource};
use crate::{Error, Result};
use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtDyn, mjtIntegrator};
use mujoco_rs::prelude::MjModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::fmt::{self, Write as _};
use std::path::Path;

/// Most random states one check may ask for.
pub const MAX_STATES: usize = 1_000_000;

/// Tolerances of [`check_model`], each in the unit of its quantity. The dynamic quantities are
/// O(1–10), so 1e-9 leaves five orders of magnitude above the ≈1e-14 round-off observed
/// while still catching any parameter edit (a 1 g mass change moves D by 6e-5 kg·m²).
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// Mass matrix, kg·m².
    pub mass_matrix: f64,
    /// Bias force, N·m.
    pub bias: f64,
    /// Forward acceleration, rad/s².
    pub acceleration: f64,
    /// Open-loop state over 1 s, rad or rad/s. Both sides integrate the same ODE by the same
    /// scheme (the model's integrator) and step, so only round-off separates them.
    pub trajectory: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self { mass_matrix: 1e-9, bias: 1e-9, acceleration: 1e-9, trajectory: 1e-8 }
    }
}

/// One quantity of the consistency report.
#[derive(Debug, Clone)]
pub struct CheckLine {
    /// Short name: the JUnit test case and JSON key (`mass_matrix`, `bias`, `qacc`, `trajectory`).
    pub key: &'static str,
    /// What was compared.
    pub name: &'static str,
    /// Largest absolute deviation found.
    pub max_abs: f64,
    /// Allowed deviation.
    pub tolerance: f64,
    /// Unit of both numbers.
    pub unit: &'static str,
    /// Where the largest deviation occurred (which component, at which state or time, both
    /// values); empty when no deviation was measured.
    pub detail: String,
}

impl CheckLine {
    /// Within tolerance (a NaN deviation fails).
    pub fn ok(&self) -> bool {
        self.max_abs <= self.tolerance
    }
}

impl ModelParams {
    /// (label, model value, analytic value) rows for the report.
    fn rows(&self, p: &ArmParams) -> Vec<(&'static str, f64, f64)> {
        vec![
            ("m1 [kg]", self.m[0], p.m1),
            ("m2 [kg]", self.m[1], p.m2),
            ("I1 [kg m^2]", self.inertia[0], p.i1),
            ("I2 [kg m^2]", self.inertia[1], p.i2),
            ("l1 [m]", self.l1, p.l1),
            ("lc1 [m]", self.lc[0], p.lc1),
            ("lc2 [m]", self.lc[1], p.lc2),
            ("damping q1 [N m s/rad]", self.damping[0], p.damping[0]),
            ("damping q2 [N m s/rad]", self.damping[1], p.damping[1]),
            ("armature q1 [kg m^2]", self.armature[0], p.armature[0]),
            ("armature q2 [kg m^2]", self.armature[1], p.armature[1]),
            ("frictionloss q1 [N m]", self.frictionloss[0], 0.0),
            ("frictionloss q2 [N m]", self.frictionloss[1], 0.0),
        ]
    }
}

/// What the model has that the analytic model lacks (for the report; the numbers show the effect).
fn unmodelled(model: &MjModel) -> Vec<String> {
    let mut notes = Vec::new();
    for j in 0..2 {
        let joint = object_name(model, mjtObj::mjOBJ_JOINT, j);
        if model.dof_frictionloss()[j] > 0.0 {
            notes.push(format!(
                "joint {joint}: dry friction {} N m (frictionloss)",
                model.dof_frictionloss()[j]
            ));
        }
        if model.jnt_limited()[j] {
            let r = model.jnt_range()[j];
            notes.push(format!("joint {joint}: limits [{}, {}] rad", r[0], r[1]));
        }
        if model.jnt_stiffness()[j] != 0.0 {
            notes.push(format!("joint {joint}: spring stiffness {} N m/rad", model.jnt_stiffness()[j]));
        }
    }
    for i in 0..2 {
        let act = object_name(model, mjtObj::mjOBJ_ACTUATOR, i);
        if model.actuator_dyntype()[i] != mjtDyn::mjDYN_NONE {
            notes.push(format!(
                "actuator {act}: activation dynamics {:?}, time constant {} s (the random states take the activation at its steady state; the open-loop path has the lag)",
                model.actuator_dyntype()[i],
                model.actuator_dynprm()[i][0]
            ));
        }
        if model.actuator_forcelimited()[i] {
            let r = model.actuator_forcerange()[i];
            notes.push(format!("actuator {act}: force limited to [{}, {}] N m", r[0], r[1]));
        }
        if model.actuator_ctrllimited()[i] {
            let r = model.actuator_ctrlrange()[i];
            notes.push(format!("actuator {act}: control limited to [{}, {}]", r[0], r[1]));
        }
    }
    notes
}

/// The full consistency report.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The model checked (file path or built-in name).
    pub model_name: String,
    /// What the analytic model is (`Table I`, or the scenario's name).
    pub against: String,
    /// Number of random states sampled.
    pub states: usize,
    /// How both sides of the open-loop case were stepped: the MuJoCo model's integrator, as
    /// the analytic model reproduces it.
    pub scheme: Scheme,
    /// The plant timestep of the open-loop case, s.
    pub timestep: f64,
    /// Conventions the model breaks (empty: none).
    pub conventions: Vec<String>,
    /// One line per compared quantity.
    pub lines: Vec<CheckLine>,
    /// The model's parameters as read from MuJoCo (after overrides).
    pub model_params: ModelParams,
    /// The analytic model's parameters.
    pub analytic: ArmParams,
    /// What the model has that the analytic model lacks.
    pub notes: Vec<String>,
}

impl CheckReport {
    /// True when every convention holds and every line is within its tolerance.
    pub fn ok(&self) -> bool {
        self.conventions.is_empty() && self.lines.iter().all(CheckLine::ok)
    }

    /// The report as JSON (what `--format json` prints).
    pub fn to_json(&self) -> serde_json::Value {
        let params: Vec<serde_json::Value> = self
            .model_params
            .rows(&self.analytic)
            .into_iter()
            .map(|(k, m, a)| serde_json::json!({"parameter": k, "model": m, "analytic": a}))
            .collect();
        serde_json::json!({
            "tool": "arekf-bench check",
            "model": self.model_name,
            "analytic_model": self.against,
            "states": self.states,
            "integrator": self.scheme.to_string(),
            "timestep": self.timestep,
            "ok": self.ok(),
            "cases": std::iter::once(serde_json::json!({
                "name": "conventions",
                "ok": self.conventions.is_empty(),
                "broken": self.conventions,
            }))
            .chain(self.lines.iter().map(|l| serde_json::json!({
                "name": l.key,
                "quantity": l.name,
                "ok": l.ok(),
                "max_abs_deviation": if l.max_abs.is_finite() { serde_json::json!(l.max_abs) } else { serde_json::json!(l.max_abs.to_string()) },
                "tolerance": l.tolerance,
                "unit": l.unit,
                "largest_at": l.detail,
            })))
            .collect::<Vec<_>>(),
            "parameters": params,
            "unmodelled": self.notes,
        })
    }

    /// The report as JUnit XML: one test suite, one test case per quantity (conventions first),
    /// a failing case carrying the deviation, tolerance and unit in its message.
    pub fn to_junit(&self) -> String {
        let failures =
            usize::from(!self.conventions.is_empty()) + self.lines.iter().filter(|l| !l.ok()).count();
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            s,
            "<testsuite name=\"arekf-bench check {}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"0\">",
            xml(&self.model_name),
            self.lines.len() + 1
        );
        s.push_str("  <properties>\n");
        for (k, v) in [
            ("model", self.model_name.clone()),
            ("analytic_model", self.against.clone()),
            ("states", self.states.to_string()),
            ("integrator", self.scheme.to_string()),
            ("timestep", format!("{} s", self.timestep)),
        ] {
            let _ = writeln!(s, "    <property name=\"{k}\" value=\"{}\"/>", xml(&v));
        }
        s.push_str("  </properties>\n");
        let class = "arekf-bench.check";
        if self.conventions.is_empty() {
            let _ = writeln!(s, "  <testcase classname=\"{class}\" name=\"conventions\"/>");
        } else {
            let _ = writeln!(s, "  <testcase classname=\"{class}\" name=\"conventions\">");
            let _ = writeln!(
                s,
                "    <failure type=\"convention\" message=\"{}\">{}</failure>",
                xml(&format!(
                    "the model breaks {} convention(s): {}",
                    self.conventions.len(),
                    self.conventions[0]
                )),
                xml_text(&self.conventions.join("\n"))
            );
            s.push_str("  </testcase>\n");
        }
        for l in &self.lines {
            if l.ok() {
                let _ = writeln!(s, "  <testcase classname=\"{class}\" name=\"{}\"/>", l.key);
            } else {
                let _ = writeln!(s, "  <testcase classname=\"{class}\" name=\"{}\">", l.key);
                let (title, formula) = l.name.split_once("  ").unwrap_or((l.name, ""));
                let message = format!(
                    "{title}: max |{}| = {:.3e} {} exceeds the tolerance {:.1e} {}",
                    formula.trim(),
                    l.max_abs,
                    l.unit,
                    l.tolerance,
                    l.unit
                );
                let mut body = format!(
                    "quantity: {}\nmax |deviation| = {:.3e} {}, tolerance {:.1e} {}\n",
                    l.name.split_whitespace().collect::<Vec<_>>().join(" "),
                    l.max_abs,
                    l.unit,
                    l.tolerance,
                    l.unit
                );
                if !l.detail.is_empty() {
                    let _ = writeln!(body, "largest {}", l.detail);
                }
                if l.key == "trajectory" {
                    let _ = writeln!(body, "{}", self.scheme_line());
                }
                for (k, m, a) in self.model_params.rows(&self.analytic) {
                    if (m - a).abs() > 1e-12 * (1.0 + a.abs()) {
                        let _ = writeln!(body, "{k}: model {m}, analytic {a}");
                    }
                }
                for n in &self.notes {
                    let _ = writeln!(body, "unmodelled: {n}");
                }
                let _ = writeln!(
                    s,
                    "    <failure type=\"tolerance\" message=\"{}\">{}</failure>",
                    xml(&message),
                    xml_text(body.trim_end())
                );
                s.push_str("  </testcase>\n");
            }
        }
        s.push_str("</testsuite>\n");
        s
    }
}

/// Escapes text for an XML element (line breaks kept).
fn xml_text(s: &str) -> String {
    s.split('\n').map(xml).collect::<Vec<_>>().join("\n")
}

/// Escapes text for an XML attribute (line breaks as character references).
fn xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            c if (c as u32) < 0x20 && c != '\t' => {}
            c => out.push(c),
        }
    }
    out
}

impl CheckReport {
    /// The open-loop case's integration, in one line.
    fn scheme_line(&self) -> String {
        format!(
            "open loop: 1 s from q = (0.3, -0.5) rad at rest under constant torques, MuJoCo and the analytic model both stepped by {} at {} s",
            self.scheme, self.timestep
        )
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "plant-vs-model consistency of {} over {} random states (MuJoCo vs analytic, {})",
            self.model_name, self.states, self.against
        )?;
        writeln!(f, "{:<52} {:>10} {:>10}", "quantity", "max |dev|", "tolerance")?;
        if self.conventions.is_empty() {
            writeln!(f, "{:<52} {:>10} {:>10}  ok", "conventions (axes, frames, COM, gravity)", "-", "-")?;
        } else {
            writeln!(f, "{:<52} {:>10} {:>10}  FAIL", "conventions (axes, frames, COM, gravity)", "-", "-")?;
            for c in &self.conventions {
                writeln!(f, "  broken convention: {c}")?;
            }
        }
        for l in &self.lines {
            let status = if l.ok() { "ok" } else { "FAIL" };
            writeln!(
                f,
                "{:<52} {:>10.3e} {:>10.1e}  {} [{}]",
                l.name, l.max_abs, l.tolerance, status, l.unit
            )?;
            if !l.ok() && !l.detail.is_empty() {
                writeln!(f, "  largest {}", l.detail)?;
            }
        }
        writeln!(f, "{}", self.scheme_line())?;
        let rows = self.model_params.rows(&self.analytic);
        let differ: Vec<_> =
            rows.iter().filter(|(_, m, a)| (m - a).abs() > 1e-12 * (1.0 + a.abs())).collect();
        if !differ.is_empty() {
            writeln!(f, "{:<52} {:>10} {:>10}", "parameter that differs", "model", "analytic")?;
            for (k, m, a) in differ {
                writeln!(f, "{k:<52} {m:>10} {a:>10}")?;
            }
        }
        for n in &self.notes {
            writeln!(f, "not in the analytic model: {n}")?;
        }
        write!(f, "{}", if self.ok() { "all within tolerance" } else { "OUT OF TOLERANCE" })
    }
}

/// A random state: angles uniform in [−π, π] rad, velocities uniform in [−5, 5] rad/s.
pub fn random_state(rng: &mut impl Rng) -> State {
    State::new(
        rng.random_range(-PI..PI),
        rng.random_range(-PI..PI),
        rng.random_range(-5.0..5.0),
        rng.random_range(-5.0..5.0),
    )
}

/// How [`check_model`] builds the plant from the model and how closely it looks.
#[derive(Debug, Clone, Copy)]
pub struct CheckOptions {
    /// True-plant overrides applied to the model (default: none).
    pub overrides: PlantOverrides,
    /// Plant timestep, s (default: the model's own).
    pub timestep: Option<f64>,
    /// Integrator (default: the model's own).
    pub integrator: Option<Integrator>,
    /// Random states to compare at (default 10 000, as `check --states`).
    pub states: usize,
    /// Tolerances.
    pub tol: Tolerances,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            overrides: PlantOverrides::default(),
            timestep: None,
            integrator: None,
            states: 10_000,
            tol: Tolerances::default(),
        }
    }
}

/// Compares MuJoCo's dynamics of `model` (with the true-plant overrides, plant timestep and
/// integrator of `opts` when given) with the analytic model with parameters `params`: the conventions,
/// the mass matrix (`mj_fullM` vs D), the bias (`qfrc_bias` vs C q̇ + G), the forward
/// acceleration under random torques and disturbances (`qacc` vs D⁻¹(u + d − C q̇ − G − b q̇)) at
/// `opts.states` random states, and a 1 s open-loop trajectory under a constant torque against the
/// analytic model stepped by the model's own integrator ([`MujocoPlant::scheme`]) at the same
/// timestep.
///
/// # Errors
/// When the plant cannot be built from the model, or the timestep makes 1 s more than 10⁷ steps.
pub fn check_model(model: MjModel, params: &ArmParams, opts: &CheckOptions) -> Result<CheckReport> {
    let CheckOptions { overrides, timestep, integrator, states, tol } = *opts;
    let mut plant = MujocoPlant::new(model, &overrides, timestep, integrator, 1)?;
    let dt = plant.timestep();
    let steps = (1.0 / dt).round();
    if !(1.0..=1e7).contains(&steps) {
        return Err(Error::scenario("plant.timestep", format!("{dt} s makes 1 s more than 10^7 steps")));
    }
    let scheme = plant.scheme().ok_or_else(|| {
        let n = plant.model().opt().integrator;
        let name = if n == mjtIntegrator::mjINT_DISCRETE as i32 { "discrete".to_string() } else { format!("#{n}") };
        Error::scenario(
            "plant.integrator",
            format!(
                "the model's integrator `{name}`: check steps the analytic model only as MuJoCo's euler, implicitfast, implicit and rk4 do (choose one with --set plant.integrator=NAME)"
            ),
        )
    })?;
    let model = plant.model();
    let conventions = conventions(model, params.g);
    let model_params = ModelParams::read(model);
    let notes = unmodelled(model);
    let mut rng = ChaCha8Rng::seed_from_u64(0x636865636b);
    let (mut dm, mut db, mut da) = (Worst::default(), Worst::default(), Worst::default());
    for _ in 0..states {
        let x = random_state(&mut rng);
        let u = Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
        let d = Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
        plant.set_torques(&u, &d);
        plant.settle_activations();
        plant.set_state(&x);
        let (q, dq) = (positions(&x), velocities(&x));
        let at = || format!("q = ({:.4}, {:.4}) rad, dq = ({:.4}, {:.4}) rad/s", x[0], x[1], x[2], x[3]);
        let (mj, an) = (plant.mass_matrix(), params.mass_matrix(&q));
        dm.see(&mj, &an, |(i, j)| format!("in D[{}][{}] at {}", i + 1, j + 1, at()));
        let (mj, an) = (plant.bias_force(), params.bias_force(&q, &dq));
        db.see(&mj, &an, |(i, _)| format!("in joint {} at {}", i + 1, at()));
        let (mj, an) = (plant.acceleration(), params.forward_dynamics(&q, &dq, &(u + d)));
        da.see(&mj, &an, |(i, _)| {
            format!("in joint {} at {}, u + d = ({:.4}, {:.4}) N m", i + 1, at(), u[0] + d[0], u[1] + d[1])
        });
    }
    let x0 = State::new(0.3, -0.5, 0.0, 0.0);
    let (u, d) = (Vec2::new(2.0, -1.0), Vec2::new(0.5, 0.25));
    let mut twin = AnalyticPlant::new(*params, dt, 1).with_scheme(scheme);
    plant.reset(); // activations (if any) back to 0: the path starts with the motors at rest
    plant.set_state(&x0);
    twin.set_state(&x0);
    let mut dtraj = Worst::default();
    const COMPONENT: [&str; 4] = ["q1 [rad]", "q2 [rad]", "dq1 [rad/s]", "dq2 [rad/s]"];
    for k in 1..=steps as usize {
        plant.step_period(&u, &d);
        twin.step_period(&u, &d);
        dtraj.see(&plant.state(), &twin.state(), |(i, _)| {
            format!("in {} at t = {:.4} s", COMPONENT[i], k as f64 * dt)
        });
    }
    let lines = vec![
        CheckLine {
            key: "mass_matrix",
            name: "mass matrix  mj_fullM - D(q)",
            max_abs: dm.dev,
            tolerance: tol.mass_matrix,
            unit: "kg m^2",
            detail: dm.at,
        },
        CheckLine {
            key: "bias",
            name: "bias force   qfrc_bias - (C(q,dq) dq + G(q))",
            max_abs: db.dev,
            tolerance: tol.bias,
            unit: "N m",
            detail: db.at,
        },
        CheckLine {
            key: "qacc",
            name: "forward dyn  qacc - D^-1 (u + d - C dq - G - b dq)",
            max_abs: da.dev,
            tolerance: tol.acceleration,
            unit: "rad/s^2",
            detail: da.at,
        },
        CheckLine {
            key: "trajectory",
            name: "open loop    state MuJoCo - analytic, same scheme",
            max_abs: dtraj.dev,
            tolerance: tol.trajectory,
            unit: "rad, rad/s",
            detail: dtraj.at,
        },
    ];
    Ok(CheckReport {
        model_name: "model".into(),
        against: "Table I".into(),
        states,
        scheme,
        timestep: dt,
        conventions,
        lines,
        model_params,
        analytic: *params,
        notes,
    })
}

/// The largest deviation seen so far and where it occurred; NaN (a non-finite result) is
/// worse than anything, and only the first NaN is kept.
#[derive(Debug, Default)]
struct Worst {
    dev: f64,
    at: String,
}

impl Worst {
    /// Compares MuJoCo's `mj` with the analytic `an` entry by entry; `at` describes the entry
    /// (row, column) where a new largest deviation occurred (called only then).
    fn see<const R: usize, const C: usize>(
        &mut self,
        mj: &nalgebra::SMatrix<f64, R, C>,
        an: &nalgebra::SMatrix<f64, R, C>,
        at: impl Fn((usize, usize)) -> String,
    ) {
        if self.dev.is_nan() {
            return;
        }
        for j in 0..C {
            for i in 0..R {
                let dev = (mj[(i, j)] - an[(i, j)]).abs();
                if dev.is_nan() || dev > self.dev {
                    self.dev = dev;
                    self.at = format!("{}: MuJoCo {}, analytic {}", at((i, j)), mj[(i, j)], an[(i, j)]);
                    if dev.is_nan() {
                        return;
                    }
                }
            }
        }
    }
}

/// The true-plant override keys `check --set plant.KEY=V` applies to both sides.
const OVERRIDE_KEYS: [&str; 9] =
    ["m1", "m2", "I1", "I2", "lc1", "lc2", "damping", "frictionloss", "armature"];

/// The overrides of `all` whose keys are in `keys` (the others `None`).
fn only(all: &PlantOverrides, keys: &[&str]) -> PlantOverrides {
    let pick = |k: &str, v: Option<f64>| if keys.contains(&k) { v } else { None };
    let pick_joints = |k: &str, v: Option<PerJoint>| if keys.contains(&k) { v } else { None };
    PlantOverrides {
        m1: pick("m1", all.m1),
        m2: pick("m2", all.m2),
        i1: pick("I1", all.i1),
        i2: pick("I2", all.i2),
        lc1: pick("lc1", all.lc1),
        lc2: pick("lc2", all.lc2),
        damping: pick_joints("damping", all.damping),
        frictionloss: pick_joints("frictionloss", all.frictionloss),
        armature: pick_joints("armature", all.armature),
    }
}

fn tolerance(flag: &str, given: Option<f64>, all: Option<f64>, default: f64) -> Result<f64> {
    let v = given.or(all).unwrap_or(default);
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        let name = if given.is_some() { flag } else { "--tolerance" };
        Err(Error::Usage(format!("{name} {v}: a tolerance must be a finite number >= 0")))
    }
}

/// `arekf-bench check`: builds the analytic model from the scenario and `--set`s, checks the
/// model, writes `--junit` (atomically) and returns the stdout text and whether it passed.
/// On bad input with a usable `--junit` path, the JUnit file is written all the same, with one
/// `<error>` case carrying the message, so a CI job never publishes an earlier run's report.
///
/// # Errors
/// Bad input (exit 2): a bad flag, scenario, override or model, or a `--junit` path that is a
/// folder or cannot be written (then no file is written).
pub fn run(args: &CheckArgs, registry: &crate::estimator::Registry) -> Result<(String, bool)> {
    if let Some(path) = &args.junit {
        let mut inputs: Vec<&Path> = args.model.iter().map(|p| p.as_path()).collect();
        inputs.extend(args.scenario.iter().map(Path::new));
        junit_target(path, &inputs)?;
    }
    match report_for(args, registry) {
        Ok(report) => {
            if let Some(path) = &args.junit {
                write_junit(path, &report.to_junit())?;
            }
            let stdout = if args.format == "json" {
                let mut s = serde_json::to_string_pretty(&report.to_json()).unwrap_or_default();
                s.push('\n');
                s
            } else {
                format!("{report}\n")
            };
            Ok((stdout, report.ok()))
        }
        Err(e) => {
            if let Some(path) = &args.junit {
                let model = args.model.as_deref().map(|p| p.display().to_string());
                write_junit(path, &error_junit(model.as_deref(), &format!("error: {e}")))?;
            }
            Err(e)
        }
    }
}

/// Writes the `<error>` JUnit report of a `check` command line that clap refused (an unknown
/// flag, a malformed number), when `argv` is a `check` command with a usable `--junit` path;
/// does nothing otherwise. `message` is the one line printed on stderr.
///
/// # Errors
/// When the `--junit` path is a folder or cannot be written (the message names `--junit`).
pub fn junit_after_bad_arguments(argv: &[std::ffi::OsString], message: &str) -> Result<()> {
    let mut rest = argv.iter().skip(1).map(|a| a.to_string_lossy());
    if rest.by_ref().find(|a| !a.starts_with('-')).as_deref() != Some("check") {
        return Ok(());
    }
    let rest: Vec<_> = rest.take_while(|a| a != "--").collect();
    let value = |flag: &str| {
        let mut found = None;
        for (i, a) in rest.iter().enumerate() {
            if let Some(v) = a.strip_prefix(&format!("{flag}=")) {
                found = Some(v.to_string());
            } else if a == flag {
                found = rest.get(i + 1).map(|v| v.to_string());
            }
        }
        found
    };
    let inputs: Vec<String> = ["--model", "--scenario"].into_iter().filter_map(value).collect();
    let inputs: Vec<&Path> = inputs.iter().map(Path::new).collect();
    match value("--junit") {
        Some(p) if !p.is_empty() && !p.starts_with('-') => {
            let path = Path::new(&p);
            junit_target(path, &inputs)?;
            write_junit(path, &error_junit(None, message))
        }
        _ => Ok(()),
    }
}

/// Refuses a `--junit` path that is a folder, one of the command's input files (`inputs`: the
/// model, the scenario), or whose folder is missing or not writable, in one line naming
/// `--junit`, before any work is done (nothing is written).
fn junit_target(path: &Path, inputs: &[&Path]) -> Result<()> {
    let flag = |what: String| Error::Usage(format!("--junit {}: {what}", path.display()));
    if path.as_os_str().is_empty() {
        return Err(flag("an empty path: give a file name, e.g. --junit check.xml".into()));
    }
    if let Ok(target) = path.canonicalize() {
        for input in inputs {
            if input.canonicalize().is_ok_and(|i| i == target) {
                return Err(flag(format!(
                    "is the input file {}: the report would overwrite it; give another file name, e.g. check.xml",
                    input.display()
                )));
            }
        }
    }
    if path.is_dir() {
        return Err(flag("is a folder, not a file: give a file name, e.g. check.xml inside it".into()));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(flag(format!("the folder {} does not exist", parent.display())));
    }
    // A probe under the writer's own temporary name, removed on drop: the file is untouched.
    crate::output::PendingFile::write(path, b"")
        .map_err(|e| flag(format!("cannot be written: {}", io_cause(&e))))?;
    Ok(())
}

/// Writes the JUnit report atomically (a temporary sibling renamed into place).
fn write_junit(path: &Path, xml: &str) -> Result<()> {
    crate::output::write_atomically(path, xml.as_bytes())
        .map_err(|e| Error::Usage(format!("--junit {}: cannot be written: {}", path.display(), io_cause(&e))))
}

/// The I/O cause of an error (its whole text for another kind).
fn io_cause(e: &Error) -> String {
    match e {
        Error::Io { source, .. } => source.to_string(),
        other => other.to_string(),
    }
}

/// The JUnit report of a check that could not run: one test case `input` with an `<error>`
/// carrying the message.
fn error_junit(model: Option<&str>, message: &str) -> String {
    let name = model.map_or_else(|| "arekf-bench check".to_string(), |m| format!("arekf-bench check {m}"));
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"{}\" tests=\"1\" failures=\"0\" errors=\"1\" skipped=\"0\">\n  <testcase classname=\"arekf-bench.check\" name=\"input\">\n    <error type=\"bad input\" message=\"{}\">{}</error>\n  </testcase>\n</testsuite>\n",
        xml(&name),
        xml(message),
        xml_text(message)
    )
}

/// Refuses a `check --set` that check would ignore: keys outside `nominal.*` and `plant.*`,
/// and `plant.initial_state` (the open-loop case starts at a fixed state).
fn check_set_key(assignment: &str) -> Result<()> {
    let key = assignment.split_once('=').map_or(assignment, |(k, _)| k).trim();
    if key == "plant.initial_state" {
        return Err(Error::Usage(format!(
            "--set {key}: not used by check, whose open-loop case starts at a fixed state (check uses only nominal.* and the plant.* keys of the model: model, actuators, timestep, integrator, m1 m2 I1 I2 lc1 lc2 damping armature)"
        )));
    }
    if !(key.starts_with("nominal.") || key.starts_with("plant.")) {
        return Err(Error::Usage(format!(
            "--set {key}: check uses only nominal.* and plant.* (nominal.* states the analytic model, plant.* the MuJoCo model); {key} belongs to a benchmark run"
        )));
    }
    Ok(())
}

/// The report of `check` (everything but writing it).
fn report_for(args: &CheckArgs, registry: &crate::estimator::Registry) -> Result<CheckReport> {
    if !(1..=MAX_STATES).contains(&args.states) {
        return Err(Error::Usage(format!("--states {}: must be between 1 and {MAX_STATES}", args.states)));
    }
    let d = Tolerances::default();
    let tol = Tolerances {
        mass_matrix: tolerance("--tol-mass", args.tol_mass, args.tolerance, d.mass_matrix)?,
        bias: tolerance("--tol-bias", args.tol_bias, args.tolerance, d.bias)?,
        acceleration: tolerance("--tol-qacc", args.tol_qacc, args.tolerance, d.acceleration)?,
        trajectory: tolerance("--tol-traj", args.tol_traj, args.tolerance, d.trajectory)?,
    };
    for s in &args.sets {
        check_set_key(s)?;
    }
    let mut source = match &args.scenario {
        Some(s) => ScenarioSource::load(s)?,
        None => ScenarioSource::default(),
    };
    let mut plant_keys = Vec::new();
    for s in &args.sets {
        source.set(s)?;
        if let Some((key, _)) = s.split_once('=')
            && let Some(k) = key.trim().strip_prefix("plant.")
            && let Some(k) = OVERRIDE_KEYS.iter().find(|o| **o == k)
        {
            plant_keys.push(*k);
        }
    }
    let sc = source.resolve(registry)?;
    if sc.plant.engine == Engine::Analytic {
        return Err(Error::scenario(
            "plant.engine",
            "\"analytic\" has no MuJoCo model to check: check compares a MuJoCo model with the analytic model, so it uses only nominal.* and plant.* of the MuJoCo engine",
        ));
    }
    // Only the overrides given here are checked: a scenario file's own [plant] values describe
    // a benchmark's mismatch on purpose (the paper's payload), not the model under test.
    let overrides = only(&sc.plant.overrides(), &plant_keys);
    if overrides.frictionloss.is_some_and(|f| f != 0.0) {
        return Err(Error::scenario(
            "plant.frictionloss",
            "the analytic model has no dry friction, so MuJoCo with it cannot be checked against an analytic model with the same value (put it in the model file to see how far it is)",
        ));
    }
    let model_path = args.model.clone().or_else(|| sc.plant.model.clone());
    let model = MujocoPlant::load_model_with(model_path.as_deref(), sc.plant.actuators)?;
    let params = overrides.apply_to(&sc.nominal.params());
    let opts = CheckOptions {
        overrides,
        timestep: sc.plant.timestep,
        integrator: sc.plant.integrator,
        states: args.states,
        tol,
    };
    let mut report = check_model(model, &params, &opts)?;
    report.model_name = model_path.map_or_else(|| "two_link (built-in)".into(), |p| p.display().to_string());
    report.against = match &args.scenario {
        Some(_) => format!("nominal of scenario {}", sc.name),
        None if args.sets.iter().any(|s| s.starts_with("nominal.")) => {
            "Table I with --set nominal values".into()
        }
        None => "Table I".into(),
    };
    if !plant_keys.is_empty() {
        report.against.push_str(&format!(", with plant.{} on both sides", plant_keys.join(", plant.")));
    }
    Ok(report)
}
