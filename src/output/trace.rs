//! Per-run trace CSV (docs/outputs.md columns, plus σ1, σ2 for Fig. 6). Missing values (no
//! covariance, a dropped reading) are written `NaN`.
//!
//! Estimators that learn more than the state add columns at the end (see
//! [`TraceWriter::create_for`]): `d1_hat,d2_hat,d1_lump,d2_lump` for a disturbance estimate
//! (d_lump = D_nom(q) q̈ + C_nom(q, q̇) q̇ + G_nom(q) − u from the true state and MuJoCo's q̈:
//! what d̂ can converge to without a payload state), `m2_hat,m2_true` for a payload estimate,
//! `mu1…muM` for mode probabilities.

use super::{PendingFile, tmp_name};
use crate::arm::ArmParams;
use crate::episode::{Recorder, StepRecord};
use crate::estimator::{Branch, Extras, MeasureMode};
use crate::{Error, Result};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes one run's trace to a temporary file; [`TraceWriter::finish`] renames it into place.
#[derive(Debug)]
pub struct TraceWriter {
    out: Option<BufWriter<std::fs::File>>,
    tmp: PathBuf,
    dest: PathBuf,
    m: usize,
    line: String,
    error: Option<std::io::Error>,
    /// Extras layout and the nominal model (for d_lump) and true payload.
    learned: Option<(Extras, ArmParams, f64)>,
}

impl TraceWriter {
    /// Starts `dest` for a sensor measuring `mode`.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub fn create(dest: &Path, mode: MeasureMode) -> Result<Self> {
        Self::create_for(dest, mode, &Extras::default(), &ArmParams::table_i(), f64::NAN)
    }

    /// Starts `dest` for a sensor measuring `mode` and an estimator whose [`Extras`] have the
    /// layout of `layout`; `nominal` is the model the filters believe (for d_lump) and
    /// `m2_true` the plant's payload, kg.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub fn create_for(
        dest: &Path,
        mode: MeasureMode,
        layout: &Extras,
        nominal: &ArmParams,
        m2_true: f64,
    ) -> Result<Self> {
        let tmp = tmp_name(dest);
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut out = BufWriter::new(f);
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
        header.push('\n');
        let error = out.write_all(header.as_bytes()).err();
        let learned = layout.has_columns().then_some((*layout, *nominal, m2_true));
        Ok(Self { out: Some(out), tmp, dest: dest.to_path_buf(), m, line: String::new(), error, learned })
    }

    /// Flushes and renames the file into place.
    ///
    /// # Errors
    /// The first I/O error met while writing.
    pub fn finish(mut self) -> Result<()> {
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

impl Recorder for TraceWriter {
    fn record(&mut self, r: &StepRecord<'_>) {
        if self.error.is_some() {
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
        l.push('\n');
        if let Some(out) = self.out.as_mut()
            && let Err(e) = out.write_all(l.as_bytes())
        {
            self.error = Some(e);
        }
    }
}
