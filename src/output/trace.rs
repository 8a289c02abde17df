//! Per-run trace CSV (docs/outputs.md columns, plus σ1, σ2 for Fig. 6). Missing values (no
//! covariance, a dropped reading) are written `NaN`.

use super::{PendingFile, tmp_name};
use crate::episode::{Recorder, StepRecord};
use crate::estimator::{Branch, MeasureMode};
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
}

impl TraceWriter {
    /// Starts `dest` for a sensor measuring `mode`.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created.
    pub fn create(dest: &Path, mode: MeasureMode) -> Result<Self> {
        let tmp = tmp_name(dest);
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut out = BufWriter::new(f);
        let m = mode.dim();
        let mut header = String::from("t,q1,q2,dq1,dq2");
        for i in 1..=m {
            let _ = write!(header, ",y{i}");
        }
        header.push_str(
            ",q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,q1_d,q2_d,u1,u2,d1,d2,robust,sigma1,sigma2,u1_applied,u2_applied\n",
        );
        let error = out.write_all(header.as_bytes()).err();
        Ok(Self { out: Some(out), tmp, dest: dest.to_path_buf(), m, line: String::new(), error })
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
        let _ = writeln!(
            l,
            ",{robust},{},{},{},{}",
            r.control.sigma[0], r.control.sigma[1], r.u_applied[0], r.u_applied[1]
        );
        if let Some(out) = self.out.as_mut()
            && let Err(e) = out.write_all(l.as_bytes())
        {
            self.error = Some(e);
        }
    }
}
