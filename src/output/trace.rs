//! Per-run trace CSV (docs/outputs.md columns, plus σ1, σ2 for Fig. 6). Missing values (no
//! covariance, a dropped reading) are written `NaN`.
//!
//! Estimators that learn more than the state add columns at the end (see
//! [`TraceWriter::create_for`]): `d1_hat,d2_hat,d1_lump,d2_lump` for a disturbance estimate
//! (d_lump = D_nom(q) q̈ + C_nom(q, q̇) q̇ + G_nom(q) − u from the true state and MuJoCo's q̈:
//! what d̂ can converge to without a payload state), `m2_hat,m2_true` for a payload estimate,
//! `mu1…muM` for mode probabilities. Every trace ends with `b11,b22,b33,b44` (the diagonal of
//! the run's Cramér–Rao bound, NaN where it does not apply), `nees` and `nis` (per reading
//! component; NaN without a covariance or a reading), then `w1…wm`, the whitened innovation L⁻¹ν
//! of the update (NaN likewise).

use super::{PendingFile, tmp_name};
use crate::arm::ArmParams;
use crate::episode::{Recorder, StepRecord};
use crate::estimator::{Branch, Diagnostics, Extras, MAX_READING, MeasureMode};
use crate::joints::{JointRecorder, JointStepRecord};
use crate::{Error, Result};
use nalgebra::{SMatrix, SVector};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A CSV file written to a temporary name and renamed into place by
/// [`TraceFile::finish`]; the first I/O error is kept and reported there.
#[derive(Debug)]
struct TraceFile {
    out: Option<BufWriter<std::fs::File>>,
    tmp: PathBuf,
    dest: PathBuf,
    error: Option<std::io::Error>,
}

impl TraceFile {
    /// Starts `dest` with the line `header` (its newline included).
    fn create(dest: &Path, header: &str) -> Result<Self> {
        let tmp = tmp_name(dest);
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut out = BufWriter::new(f);
        let error = out.write_all(header.as_bytes()).err();
        Ok(Self { out: Some(out), tmp, dest: dest.to_path_buf(), error })
    }

    /// Whether a write failed (the rest is skipped).
    fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// Appends `line` (its newline included).
    fn write(&mut self, line: &str) {
        if let Some(out) = self.out.as_mut()
            && let Err(e) = out.write_all(line.as_bytes())
        {
            self.error = Some(e);
        }
    }

    /// Flushes and renames the file into place.
    fn finish(mut self) -> Result<()> {
        let pending = PendingFile::adopt(self.tmp.clone(), self.dest.clone());
        if let Some(mut out) = self.out.take()
            && let Err(e) = out.flush()
        {
            self.error.get_or_insert(e);
        }
        if let Some(e) = self.error.take() {
            return Err(Error::io(&self.dest, e));
        }
        pending.commit()
    }
}

/// Writes one run's trace to a temporary file; [`TraceWriter::finish`] renames it into place.
#[derive(Debug)]
pub(crate) struct TraceWriter {
    file: TraceFile,
    m: usize,
    line: String,
    /// Extras layout and the nominal model (for d_lump) and true payload.
    learned: Option<(Extras, ArmParams, f64)>,
}

impl TraceWriter {
    /// Starts `dest` for a sensor measuring `mode` and an estimator whose [`Extras`] have the
    /// layout of `layout`; `nominal` is the model the filters believe (for d_lump) and
    /// `m2_true` the plant's payload, kg.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub(crate) fn create_for(
        dest: &Path,
        mode: MeasureMode,
        layout: &Extras,
        nominal: &ArmParams,
        m2_true: f64,
    ) -> Result<Self> {
        let m = mode.dim();
        let mut header = String::from("t,q1,q2,dq1,dq2");
        for i in 1..=m {
            let _ = write!(header, ",y{i}");
        }
        header.push_str(
            ",q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,q1_d,q2_d,u1,u2,d1,d2,robust,sigma1,sigma2,u1_applied,u2_applied",
        );
        if layout.d_hat.is_some() {
            header.push_str(",d1_hat,d2_hat,d1_lump,d2_lump");
        }
        if layout.m2_hat.is_some() {
            header.push_str(",m2_hat,m2_true");
        }
        for i in 1..=layout.modes().len() {
            let _ = write!(header, ",mu{i}");
        }
        header.push_str(",b11,b22,b33,b44,nees,nis");
        for i in 1..=m {
            let _ = write!(header, ",w{i}");
        }
        header.push('\n');
        let file = TraceFile::create(dest, &header)?;
        let learned = layout.has_columns().then_some((*layout, *nominal, m2_true));
        Ok(Self { file, m, line: String::new(), learned })
    }

    /// Flushes and renames the file into place.
    ///
    /// # Errors
    /// The first I/O error met while writing.
    pub(crate) fn finish(self) -> Result<()> {
        self.file.finish()
    }
}

impl Recorder for TraceWriter {
    fn record(&mut self, r: &StepRecord<'_>) {
        if self.file.failed() {
            return;
        }
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{}", r.t);
        for v in r.x.iter() {
            let _ = write!(l, ",{}", v);
        }
        for i in 0..self.m {
            let _ = write!(l, ",{}", r.y.map_or(f64::NAN, |y| y.y[i]));
        }
        for v in r.xhat.iter() {
            let _ = write!(l, ",{}", v);
        }
        for i in 0..4 {
            let _ = write!(l, ",{}", r.p.map_or(f64::NAN, |p| p[(i, i)]));
        }
        let vals = [r.reference.q[0], r.reference.q[1], r.u[0], r.u[1], r.d[0], r.d[1]];
        for v in vals {
            let _ = write!(l, ",{}", v);
        }
        let robust = u8::from(r.branch == Branch::Robust);
        let _ = write!(
            l,
            ",{robust},{},{},{},{}",
            r.control.sigma[0], r.control.sigma[1], r.u_applied[0], r.u_applied[1]
        );
        if let Some((layout, nominal, m2_true)) = &self.learned {
            if layout.d_hat.is_some() {
                let d = r.extras.d_hat.unwrap_or(crate::math::Vec2::repeat(f64::NAN));
                let lump = crate::estimator::lumped_disturbance(nominal, r.x, r.qacc, r.u);
                let _ = write!(l, ",{},{},{},{}", d[0], d[1], lump[0], lump[1]);
            }
            if layout.m2_hat.is_some() {
                let _ = write!(l, ",{},{}", r.extras.m2_hat.unwrap_or(f64::NAN), m2_true);
            }
            for i in 0..layout.modes().len() {
                let _ = write!(l, ",{}", r.extras.modes().get(i).copied().unwrap_or(f64::NAN));
            }
        }
        for i in 0..4 {
            let _ = write!(l, ",{}", r.bound.map_or(f64::NAN, |b| b[(i, i)]));
        }
        let _ = write!(l, ",{},{}", r.nees.unwrap_or(f64::NAN), r.nis.unwrap_or(f64::NAN));
        for i in 0..self.m {
            let _ = write!(l, ",{}", r.whitened.map_or(f64::NAN, |w| w[i]));
        }
        l.push('\n');
        self.file.write(l);
    }
}

/// A joint's name as it goes into a column name: every character other than an ASCII letter,
/// digit, `_`, `-` or `.` becomes `_` (so a name never breaks the CSV header).
pub(crate) fn joint_column(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') { c } else { '_' })
        .collect()
}

/// The header of the trace of an arm with the joints `names`, a reading of `m` components and
/// an estimator with `layout`'s extras (`d_hat`: it learns a per-joint disturbance): see
/// [`JointTraceWriter`].
pub(crate) fn joint_trace_header(names: &[String], m: usize, layout: &Extras, d_hat: bool) -> String {
    let cols: Vec<String> = names.iter().map(|n| joint_column(n)).collect();
    let mut h = String::from("t");
    let per_joint = |h: &mut String, prefix: &str| {
        for c in &cols {
            let _ = write!(h, ",{prefix}{c}");
        }
    };
    per_joint(&mut h, "q_");
    per_joint(&mut h, "dq_");
    for i in 1..=m {
        let _ = write!(h, ",y{i}");
    }
    for prefix in ["q_hat_", "dq_hat_", "p_q_", "p_dq_", "q_d_", "u_", "d_"] {
        per_joint(&mut h, prefix);
    }
    h.push_str(",robust");
    per_joint(&mut h, "sigma_");
    per_joint(&mut h, "u_applied_");
    if d_hat {
        per_joint(&mut h, "d_hat_");
    }
    if layout.m2_hat.is_some() {
        h.push_str(",m2_hat,m2_true");
    }
    for i in 1..=layout.modes().len() {
        let _ = write!(h, ",mu{i}");
    }
    h.push_str(",nees,nis");
    for i in 1..=m {
        let _ = write!(h, ",w{i}");
    }
    h.push('\n');
    h
}

/// Writes one run's trace of an arm with n joints (docs/outputs.md): the two-link trace's
/// columns with one column per joint named from the model file (`q_<joint>`, `q_hat_<joint>`,
/// `p_q_<joint>` …), the learned extras (`d_hat_<joint>`, `m2_hat,m2_true`, `mu1…muM`), NEES,
/// NIS and the whitened innovation `w1…wm`; no bound columns (the bound has no n-joint form).
/// Allocates nothing per row once its line has grown to a row's length.
#[derive(Debug)]
pub(crate) struct JointTraceWriter {
    file: TraceFile,
    n: usize,
    m: usize,
    line: String,
    /// The extras' layout and whether d̂ has columns, fixed at the start.
    layout: Extras,
    d_hat: bool,
    /// The plant's end-effector mass, kg (`m2_true`).
    m2_true: f64,
}

impl JointTraceWriter {
    /// Starts `dest` for the arm with the joints `names`, a reading of `m` components, an
    /// estimator with `layout`'s extras (`d_hat`: it has a per-joint disturbance estimate) and
    /// a plant whose end-effector body weighs `m2_true` kg.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub(crate) fn create(
        dest: &Path,
        names: &[String],
        m: usize,
        layout: &Extras,
        d_hat: bool,
        m2_true: f64,
    ) -> Result<Self> {
        let header = joint_trace_header(names, m, layout, d_hat);
        let file = TraceFile::create(dest, &header)?;
        let line = String::with_capacity(64 * header.len().max(1) / 8);
        Ok(Self { file, n: names.len(), m, line, layout: *layout, d_hat, m2_true })
    }

    /// Flushes and renames the file into place.
    ///
    /// # Errors
    /// The first I/O error met while writing.
    pub(crate) fn finish(self) -> Result<()> {
        self.file.finish()
    }
}

/// The whitened innovation L⁻¹ν of `d` into `out` (m entries), L the Cholesky factor of the
/// predicted innovation covariance; false when it has none. Fixed-size: allocates nothing.
fn whiten_joint(d: &Diagnostics, out: &mut SVector<f64, MAX_READING>) -> bool {
    let m = d.m().min(MAX_READING);
    if m == 0 || d.nis().is_none() {
        return false;
    }
    let mut s = SMatrix::<f64, MAX_READING, MAX_READING>::identity();
    out.fill(0.0);
    let (nu, py) = (d.innovation(), d.innovation_cov());
    for i in 0..m {
        out[i] = nu[i];
        for j in 0..m {
            s[(i, j)] = py[(i, j)];
        }
    }
    match s.cholesky() {
        Some(f) => f.l().solve_lower_triangular_mut(out),
        None => false,
    }
}

impl JointRecorder for JointTraceWriter {
    fn record(&mut self, r: &JointStepRecord<'_>) {
        if self.file.failed() {
            return;
        }
        let (n, m) = (self.n, self.m);
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{}", r.t);
        let put = |l: &mut String, v: f64| {
            let _ = write!(l, ",{v}");
        };
        for &v in r.x {
            put(l, v);
        }
        for i in 0..m {
            put(l, r.y.map_or(f64::NAN, |y| y[i]));
        }
        for &v in r.xhat {
            put(l, v);
        }
        for i in 0..2 * n {
            put(l, r.p.as_ref().map_or(f64::NAN, |p| p[(i, i)]));
        }
        for v in r.qd.iter().chain(r.u).chain(r.d) {
            put(l, *v);
        }
        put(l, f64::from(u8::from(r.diagnostics.is_some() && r.extras.branch == Branch::Robust)));
        for v in r.sigma.iter().chain(r.u_applied) {
            put(l, *v);
        }
        if self.d_hat {
            for i in 0..n {
                put(l, r.d_hat.map_or(f64::NAN, |d| d[i]));
            }
        }
        if self.layout.m2_hat.is_some() {
            put(l, r.extras.m2_hat.unwrap_or(f64::NAN));
            put(l, self.m2_true);
        }
        for i in 0..self.layout.modes().len() {
            put(l, r.extras.modes().get(i).copied().unwrap_or(f64::NAN));
        }
        put(l, r.nees.unwrap_or(f64::NAN));
        put(l, r.nis.unwrap_or(f64::NAN));
        let mut w = SVector::<f64, MAX_READING>::zeros();
        let white = r.diagnostics.is_some_and(|d| whiten_joint(d, &mut w));
        for i in 0..m {
            put(l, if white { w[i] } else { f64::NAN });
        }
        l.push('\n');
        self.file.write(l);
    }
}

/// The estimates of one `replay` run, one row per step of the log (docs/replay.md):
/// `t,q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,nis,robust,q1,q2,dq1,dq2` — the estimate
/// columns spelt as a `run` trace spells them, so the two compare as text, then the log's true
/// state (`NaN` where it has none; the positions only with `--truth-from`) for the figures.
#[derive(Debug)]
pub(crate) struct ReplayTraceWriter {
    file: TraceFile,
    line: String,
}

/// The header of a `replay` trace.
const REPLAY_TRACE_HEADER: &str =
    "t,q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,nis,robust,q1,q2,dq1,dq2\n";

impl ReplayTraceWriter {
    /// Starts `dest`.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub(crate) fn create(dest: &Path) -> Result<Self> {
        Ok(Self { file: TraceFile::create(dest, REPLAY_TRACE_HEADER)?, line: String::new() })
    }

    /// Appends the row of time `t`: estimate `xhat`, the diagonal of `p` (NaN without one),
    /// the step's NIS (NaN without an update or a covariance), whether the robust branch ran,
    /// and the true state `truth` (NaN where unknown).
    pub(crate) fn record(
        &mut self,
        t: f64,
        xhat: &crate::math::State,
        p: Option<[f64; 4]>,
        nis: Option<f64>,
        robust: bool,
        truth: [f64; 4],
    ) {
        if self.file.failed() {
            return;
        }
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{t}");
        for v in xhat.iter() {
            let _ = write!(l, ",{v}");
        }
        for v in p.unwrap_or([f64::NAN; 4]) {
            let _ = write!(l, ",{v}");
        }
        let _ = write!(l, ",{},{}", nis.unwrap_or(f64::NAN), u8::from(robust));
        for v in truth {
            let _ = write!(l, ",{v}");
        }
        l.push('\n');
        self.file.write(l);
    }

    /// Flushes and renames the file into place.
    ///
    /// # Errors
    /// The first I/O error met while writing.
    pub(crate) fn finish(self) -> Result<()> {
        self.file.finish()
    }
}
