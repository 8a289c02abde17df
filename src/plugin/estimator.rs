//! [`PluginEstimator`]: an [`Estimator`] whose filter runs in a plug-in child.

use super::{
    Fault, JOINTS, KIND_END, KIND_STEP, PluginProcess, PluginSpec, REPLY_BASE_LEN, REQUEST_MAX,
    STATUS_FAIL_COVARIANCE, STATUS_FAIL_NUMERIC, STATUS_NO_COVARIANCE, STATUS_OK, checkin, checkout, clip,
    request_len,
};
use crate::estimator::{Branch, Diagnostics, Estimator, Extras, FilterError, MAX_MODES, Measurement, view4};
use crate::math::{Mat4, State, Vec2};
use crate::scenario::Scenario;
use serde_json::{Map, Value, json};
use std::sync::{Arc, Mutex};

/// Where a plug-in run's fault is left for the runner (which records the run failed).
pub(crate) type FaultSlot = Arc<Mutex<Option<Fault>>>;

/// Names of the extras a plug-in may report, beside the built-ins' trace columns.
pub(crate) const EXTRA_NAMES: &[&str] =
    &["d1_hat", "d2_hat", "m2_hat", "mu1", "mu2", "mu3", "mu4", "mu5", "mu6", "mu7", "mu8"];

/// The configuration part of the init message of a run (everything but the protocol version,
/// the joint count, x̂0 and P0, which depend on the child): what the filter may know, never the
/// true plant.
pub(crate) fn init_message(
    scenario_name: &str,
    cell: &str,
    sc: &Scenario,
    seed: u64,
    steps: usize,
    name: &str,
) -> Map<String, Value> {
    let cfg = sc.estimator_config();
    let p = cfg.process.params;
    let tuning = sc
        .estimator
        .plugin
        .get(name)
        .cloned()
        .map_or(Value::Object(Map::new()), |t| serde_json::to_value(t).unwrap_or(Value::Null));
    let v = json!({
        "type": "init",
        "scenario": scenario_name,
        "cell": cell,
        "seed": seed,
        "steps": steps,
        "ts": sc.ts,
        "discretization": sc.estimator.discretization,
        "nominal": {
            "m1": p.m1, "m2": p.m2, "I1": p.i1, "I2": p.i2, "l1": p.l1, "lc1": p.lc1, "lc2": p.lc2,
            "g": p.g, "damping": p.damping, "armature": p.armature,
            "lc1_perp": p.lc1_perp, "lc2_perp": p.lc2_perp, "gravity_angle": p.gravity_angle,
            "offset": p.offset, "sign": p.sign,
        },
        "q": cfg.q.as_slice(),
        "r": cfg.r.as_slice(),
        "measure": sc.sensor.measure,
        "m": sc.sensor.measure.dim(),
        "tuning": tuning,
        "estimator": sc.estimator,
    });
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

/// Largest asymmetry |P_ij − P_ji| accepted in a plug-in's covariance, relative to its
/// largest entry (a P computed as F P Fᵀ + Q without symmetrizing is off by a few ulps).
pub(crate) const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// Whether a plug-in's P is a covariance: finite, symmetric within [`SYMMETRY_TOLERANCE`]
/// of its largest entry, and positive definite by the Cholesky test the built-in filters use.
pub(crate) fn covariance_is_valid(p: &Mat4) -> bool {
    let scale = p.amax();
    if !scale.is_finite() {
        return false;
    }
    for i in 0..4 {
        for j in 0..i {
            if (p[(i, j)] - p[(j, i)]).abs() > SYMMETRY_TOLERANCE * scale {
                return false;
            }
        }
    }
    crate::estimator::is_positive_definite(p)
}

/// What is wrong with a step reply whose status is not 0 … 3: text where a frame should be
/// (a stray print: its first bytes are printable ASCII), or an unknown status.
fn bad_status(status: f64, reply: &[u8]) -> String {
    let head = &reply[..reply.len().min(40)];
    let texty = head[..8].iter().all(|b| b.is_ascii_graphic() || matches!(b, b' ' | b'\n' | b'\r' | b'\t'));
    if texty {
        let text = String::from_utf8_lossy(head).into_owned();
        return format!(
            "the reply is text, not a frame (a print to stdout?): `{}`",
            clip(&text.escape_debug().to_string())
        );
    }
    let shown = if status.is_finite() && status.fract() == 0.0 && status.abs() < 1e15 {
        format!("{status:.0}")
    } else {
        format!("{status:e}")
    };
    format!(
        "unknown status {shown} in the reply (0 estimate and covariance, 1 estimate only, \
         2 or 3 filter failure)"
    )
}

/// The reply to an init.
#[derive(Debug, serde::Deserialize)]
struct InitReply {
    ok: bool,
    #[serde(default)]
    extras: Vec<String>,
    #[serde(default)]
    error: Option<String>,
}

/// An estimator served by a plug-in child (one per worker, reused across runs).
#[derive(Debug)]
pub(crate) struct PluginEstimator {
    spec: Arc<PluginSpec>,
    name: String,
    init: Map<String, Value>,
    proc: Option<PluginProcess>,
    fault: FaultSlot,
    x: State,
    p: Mat4,
    has_cov: bool,
    diag: Diagnostics,
    /// The branch the last reply reported (wire slot 22).
    branch: Branch,
    /// Extras of the last reply, in the order of `extra_names`.
    extras: Vec<f64>,
    extra_names: Vec<String>,
    /// The torque and the period of the predict the next frame carries.
    u: Vec2,
    dt: f64,
    k: usize,
    /// The protocol version the child speaks (from its hello; 0 before the run is open).
    version: u32,
    req: [u8; REQUEST_MAX * 8],
    reply: Vec<u8>,
    failed: bool,
    /// The control period of the configuration, s: the only period a version 1 step frame
    /// can carry.
    ts: f64,
    /// A predict is waiting for its step frame (sent by `update`).
    pending: bool,
}

impl PluginEstimator {
    /// A plug-in estimator for one run; `init` is [`init_message`]'s configuration, `fault`
    /// receives a protocol fault.
    pub(crate) fn new(spec: Arc<PluginSpec>, name: &str, init: Map<String, Value>, fault: FaultSlot) -> Self {
        let ts = init.get("ts").and_then(Value::as_f64).unwrap_or(f64::NAN);
        Self {
            spec,
            name: name.to_string(),
            init,
            proc: None,
            fault,
            x: State::zeros(),
            p: Mat4::zeros(),
            has_cov: true,
            diag: Diagnostics::NONE,
            branch: Branch::None,
            extras: Vec::new(),
            extra_names: Vec::new(),
            u: Vec2::zeros(),
            dt: ts,
            k: 0,
            version: 0,
            req: [0; REQUEST_MAX * 8],
            reply: Vec::new(),
            failed: false,
            ts,
            pending: false,
        }
    }

    /// The extras the plug-in declared for this run, and their last values.
    pub(crate) fn extra_values(&self) -> impl Iterator<Item = (&str, f64)> {
        self.extra_names.iter().map(String::as_str).zip(self.extras.iter().copied())
    }

    /// Fails the run: a version 1 step frame has no period, so `dt` (`what`) cannot be passed
    /// on.
    fn unsupported_period(&mut self, dt: f64, what: &str) -> FilterError {
        let why = format!(
            "step {}: {what} ({} s, Ts = {} s): the plug-in speaks protocol version 1, whose step frame carries no period, so it replays only logs sampled at Ts (version 2 carries the period: docs/plugin-protocol.md)",
            self.k + 1,
            crate::format::number(dt),
            crate::format::number(self.ts)
        );
        let fault = Fault::new(&self.name, &self.spec.command, why, "");
        self.fail(fault)
    }

    fn fail(&mut self, f: Fault) -> FilterError {
        if let Some(mut p) = self.proc.take() {
            p.kill();
        }
        self.failed = true;
        if let Ok(mut slot) = self.fault.lock() {
            slot.get_or_insert(f);
        }
        FilterError::NonFinite
    }

    fn open_run(&mut self, x0: &State, p0: &Mat4) -> Result<(), Fault> {
        let mut p = match self.proc.take() {
            Some(p) => p,
            None => checkout(&self.spec)?,
        };
        let limit = self.spec.timeouts.start;
        self.version = p.version;
        let len = request_len(self.version) * 8;
        if p.in_run {
            let mut end = [0u8; REQUEST_MAX * 8];
            end[..8].copy_from_slice(&KIND_END.to_le_bytes());
            p.write(&end[..len], "the end-of-run frame", limit)?;
            p.in_run = false;
        }
        let mut msg = self.init.clone();
        msg.insert("protocol".into(), json!(self.version));
        if self.version >= 2 {
            msg.insert("joints".into(), json!(JOINTS));
        }
        msg.insert("x0".into(), json!(x0.as_slice()));
        let rows: Vec<Vec<f64>> = (0..4).map(|i| (0..4).map(|j| p0[(i, j)]).collect()).collect();
        msg.insert("p0".into(), json!(rows));
        let mut line = serde_json::to_string(&Value::Object(msg)).unwrap_or_default();
        line.push('\n');
        p.write(line.as_bytes(), "the init message", limit)?;
        let reply = p.read_line(limit, "the init message")?;
        let r: InitReply = match serde_json::from_str(&reply) {
            Ok(r) => r,
            Err(e) => {
                return Err(p.fault(format!(
                    "expected an init reply like {{\"ok\": true, \"extras\": []}}, got `{}` ({e})",
                    clip(&reply)
                )));
            }
        };
        if !r.ok {
            return Err(p.fault(format!("refused the configuration: {}", r.error.unwrap_or_default())));
        }
        if let Some(bad) = r.extras.iter().find(|e| !EXTRA_NAMES.contains(&e.as_str())) {
            return Err(p.fault(format!(
                "unknown extra `{}`: expected some of {}",
                clip(bad),
                EXTRA_NAMES.join(", ")
            )));
        }
        p.in_run = true;
        self.reply.resize((REPLY_BASE_LEN + r.extras.len()) * 8, 0);
        self.extras.clear();
        self.extras.resize(r.extras.len(), f64::NAN);
        self.extra_names = r.extras;
        self.proc = Some(p);
        Ok(())
    }

    /// One round trip: the torque (and from version 2 the period) of the pending predict and
    /// the reading (or none) out, the reply in.
    fn round_trip(&mut self, z: Option<&Measurement>) -> Result<(), FilterError> {
        if self.failed {
            return Err(FilterError::NonFinite);
        }
        let Some(p) = self.proc.as_mut() else {
            return Err(FilterError::NonFinite);
        };
        self.k += 1;
        let m = z.map_or(0, |z| z.mode.dim());
        let y = z.map_or(State::zeros(), |z| z.padded::<4>());
        let v2 = [KIND_STEP, self.k as f64, self.dt, self.u[0], self.u[1], m as f64, y[0], y[1], y[2], y[3]];
        let v1 = [KIND_STEP, self.k as f64, self.u[0], self.u[1], m as f64, y[0], y[1], y[2], y[3]];
        let vals: &[f64] = if self.version >= 2 { &v2 } else { &v1 };
        for (chunk, v) in self.req.chunks_exact_mut(8).zip(vals) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        let len = request_len(self.version) * 8;
        let limit = self.spec.timeouts.step;
        let r = p
            .write(&self.req[..len], "a step request", limit)
            .and_then(|()| p.read_exact(&mut self.reply, limit, "a step request"));
        if let Err(f) = r {
            return Err(self.fail(f));
        }
        let f = |i: usize| -> f64 {
            let mut b = [0u8; 8];
            b.copy_from_slice(&self.reply[i * 8..i * 8 + 8]);
            f64::from_le_bytes(b)
        };
        let status = f(0);
        if status == STATUS_FAIL_COVARIANCE {
            return Err(FilterError::CovarianceNotPositiveDefinite);
        }
        if status == STATUS_FAIL_NUMERIC {
            return Err(FilterError::NonFinite);
        }
        if status != STATUS_OK && status != STATUS_NO_COVARIANCE {
            let what = bad_status(status, &self.reply);
            let fault = match self.proc.as_mut() {
                Some(p) => p.fault(format!("step {}: {what}", self.k)),
                None => Fault::new(&self.name, &self.spec.command, what, ""),
            };
            return Err(self.fail(fault));
        }
        self.has_cov = status == STATUS_OK;
        for i in 0..4 {
            self.x[i] = f(1 + i);
        }
        if self.has_cov {
            for i in 0..4 {
                for j in 0..4 {
                    self.p[(i, j)] = f(5 + 4 * i + j);
                }
            }
            // The built-ins' test: a covariance that is not symmetric positive definite is a
            // `covariance` divergence, whoever computed it.
            if !covariance_is_valid(&self.p) {
                return Err(FilterError::CovarianceNotPositiveDefinite);
            }
        } else {
            self.p = Mat4::zeros();
        }
        if m > 0 {
            let nis = f(21);
            self.diag.nis = nis.is_finite().then_some(nis);
            self.diag.m = m;
            self.branch = match f(22) as i64 {
                1 => Branch::Ekf,
                2 => Branch::Robust,
                _ => Branch::None,
            };
        }
        for (i, e) in self.extras.iter_mut().enumerate() {
            *e = f(REPLY_BASE_LEN + i);
        }
        Ok(())
    }
}

impl Drop for PluginEstimator {
    fn drop(&mut self) {
        if let Some(p) = self.proc.take() {
            checkin(p);
        }
    }
}

impl Estimator for PluginEstimator {
    fn reset(&mut self, x0: &[f64], p0: nalgebra::DMatrixView<'_, f64>) {
        let (x0, p0) = (&crate::estimator::state_of(x0), &crate::estimator::mat4_of(p0));
        self.x = *x0;
        self.p = *p0;
        self.has_cov = true;
        self.k = 0;
        self.dt = self.ts;
        self.failed = false;
        self.pending = false;
        self.diag = Diagnostics::NONE;
        self.branch = Branch::None;
        if let Err(f) = self.open_run(x0, p0) {
            self.fail(f);
        }
    }

    fn predict(&mut self, u: &[f64], dt: f64) -> Result<(), FilterError> {
        if self.failed {
            return Err(FilterError::NonFinite);
        }
        // One frame is one predict, then an update where it has a reading: a predict waits
        // for the update (or the next predict) to be sent in one round trip.
        if self.version >= 2 {
            // Version 2 carries the period: a second predict before an update (a sub-step of
            // a long gap) sends the first as a predict-only frame.
            if std::mem::take(&mut self.pending) {
                self.round_trip(None)?;
            }
            (self.u, self.dt, self.pending) = (Vec2::from_column_slice(&u[..JOINTS]), dt, true);
            return Ok(());
        }
        self.u = Vec2::from_column_slice(&u[..JOINTS]);
        // A version 1 frame carries no period: a plug-in predicts over Ts once per round trip.
        // A period of another length, or a second predict before that round trip (a sub-step
        // of a long gap), would be lost, so it fails the run, naming why.
        if dt.to_bits() != self.ts.to_bits() {
            return Err(self.unsupported_period(dt, "a period other than Ts"));
        }
        if std::mem::replace(&mut self.pending, true) {
            return Err(self.unsupported_period(dt, "a second predict before the step frame"));
        }
        Ok(())
    }

    fn update(&mut self, z: &Measurement) -> Result<(), FilterError> {
        self.pending = false;
        self.round_trip(Some(z))
    }

    fn step(&mut self, u: &[f64], dt: f64, z: Option<&Measurement>) -> Result<(), FilterError> {
        if self.version >= 2 && !self.failed {
            if std::mem::take(&mut self.pending) {
                self.round_trip(None)?;
            }
            (self.u, self.dt) = (Vec2::from_column_slice(&u[..JOINTS]), dt);
            return self.round_trip(z);
        }
        self.u = Vec2::from_column_slice(&u[..JOINTS]);
        if !self.failed && dt.to_bits() != self.ts.to_bits() {
            return Err(self.unsupported_period(dt, "a period other than Ts"));
        }
        if !self.failed && std::mem::take(&mut self.pending) {
            return Err(self.unsupported_period(dt, "a predict before the step frame"));
        }
        self.round_trip(z)
    }

    fn estimate(&self) -> &[f64] {
        self.x.as_slice()
    }

    fn covariance(&self) -> Option<nalgebra::DMatrixView<'_, f64>> {
        self.has_cov.then(|| view4(&self.p))
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn extras(&self) -> Extras {
        let mut x = Extras { branch: self.branch, ..Extras::default() };
        let mut d = [f64::NAN; 2];
        let mut has_d = false;
        for (name, v) in self.extra_values() {
            match name {
                "d1_hat" => (d[0], has_d) = (v, true),
                "d2_hat" => (d[1], has_d) = (v, true),
                "m2_hat" => x.m2_hat = Some(v),
                _ => {
                    if let Some(i) = name.strip_prefix("mu").and_then(|i| i.parse::<usize>().ok())
                        && (1..=MAX_MODES).contains(&i)
                    {
                        x.mu[i - 1] = v;
                        x.n_modes = x.n_modes.max(i);
                    }
                }
            }
        }
        if has_d {
            x.d_hat = Some(Vec2::new(d[0], d[1]));
        }
        x
    }

    fn nees(&self, e: &[f64]) -> Option<f64> {
        if !self.has_cov {
            return None;
        }
        crate::estimator::nees_of(&self.p, &crate::estimator::state_of(e))
    }
}
