//! Output files (SPEC §8): `summary.csv`, `aggregate.csv`, `paired.csv`, `timing.csv`,
//! `manifest.json`, traces and figures. Every file is written to a temporary name in the
//! output folder and renamed into place, so a failure never leaves a half-written file.

pub mod figures;
mod trace;

pub use trace::TraceWriter;

use crate::aggregate::{AggregateRow, PairedRow, RunRecord};
use crate::metrics::METRIC_NAMES;
use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Formats a float for CSV: Rust's shortest round-trip form (deterministic), `NaN` as empty.
pub fn num(v: f64) -> String {
    if v.is_nan() { String::new() } else { format!("{v}") }
}

/// A file being written under a temporary name; [`PendingFile::commit`] renames it into place,
/// dropping it uncommitted removes it.
#[derive(Debug)]
pub struct PendingFile {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl PendingFile {
    /// Writes `bytes` to a temporary sibling of `dest`.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn write(dest: &Path, bytes: &[u8]) -> Result<Self> {
        let tmp = tmp_name(dest);
        let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let pending = Self { tmp, dest: dest.to_path_buf(), done: false };
        f.write_all(bytes).map_err(|e| Error::io(&pending.tmp, e))?;
        f.sync_all().map_err(|e| Error::io(&pending.tmp, e))?;
        Ok(pending)
    }

    /// An already written temporary file `tmp` that becomes `dest` on commit.
    pub fn adopt(tmp: PathBuf, dest: PathBuf) -> Self {
        Self { tmp, dest, done: false }
    }

    /// Renames the file into place.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn commit(mut self) -> Result<()> {
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| Error::io(&self.dest, e))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// `dir/.name.partial`: hidden, so a crash never leaves something that looks like a result.
pub fn tmp_name(dest: &Path) -> PathBuf {
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dest.with_file_name(format!(".{name}.partial"))
}

/// Creates `dir` (and parents) and proves it is writable, before any work is done.
///
/// # Errors
/// [`Error::Io`] naming the folder.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let probe = dir.join(".arekf-bench-write-probe");
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The header of `summary.csv`.
pub fn summary_header() -> String {
    let mut h = String::from("scenario,cell,estimator,seed");
    for m in METRIC_NAMES {
        h.push(',');
        h.push_str(m);
    }
    h.push('\n');
    h
}

/// One `summary.csv` row.
pub fn summary_row(scenario: &str, cell_label: &str, r: &RunRecord) -> String {
    let m = &r.metrics;
    let mut s = format!("{},{},{},{}", csv_field(scenario), csv_field(cell_label), r.estimator, r.seed);
    for name in METRIC_NAMES {
        s.push(',');
        match name {
            "diverged" => s.push_str(if m.diverged { "1" } else { "0" }),
            "diverged_step" => {
                if let Some(k) = m.diverged_step {
                    s.push_str(&k.to_string());
                }
            }
            "steps" => s.push_str(&m.steps.to_string()),
            _ => s.push_str(&num(m.get(name))),
        }
    }
    s.push('\n');
    s
}

/// Quotes a CSV field when it needs it.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// `aggregate.csv` text.
pub fn aggregate_csv(scenario: &str, labels: &[String], rows: &[AggregateRow]) -> String {
    let mut s = String::from("scenario,cell,estimator,metric,n,mean,std,ci95_low,ci95_high\n");
    for r in rows {
        let st = &r.stats;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            csv_field(scenario),
            csv_field(&labels[r.cell]),
            r.estimator,
            r.metric,
            st.n,
            num(st.mean),
            num(st.std),
            num(st.low),
            num(st.high)
        ));
    }
    s
}

/// `paired.csv` text.
pub fn paired_csv(scenario: &str, labels: &[String], rows: &[PairedRow]) -> String {
    let mut s = String::from(
        "scenario,cell,estimator,baseline,metric,n,mean_ratio,ci95_low,ci95_high,win_rate,seeds,completed,estimator_only_diverged,baseline_only_diverged\n",
    );
    for r in rows {
        let st = &r.ratio;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            csv_field(scenario),
            csv_field(&labels[r.cell]),
            r.estimator,
            r.baseline,
            r.metric,
            st.n,
            num(st.mean),
            num(st.low),
            num(st.high),
            num(r.win_rate),
            r.seeds,
            r.completed,
            r.estimator_only_diverged,
            r.baseline_only_diverged
        ));
    }
    s
}

/// Header of `timing.csv`.
pub const TIMING_HEADER: &str = "scenario,cell,estimator,seed,steps,wall_s,us_per_step\n";

/// One `timing.csv` row: wall time of the run and per control step.
pub fn timing_row(scenario: &str, cell_label: &str, r: &RunRecord) -> String {
    let per = if r.metrics.steps > 0 { r.wall_s * 1e6 / r.metrics.steps as f64 } else { f64::NAN };
    format!(
        "{},{},{},{},{},{:.6},{:.3}\n",
        csv_field(scenario),
        csv_field(cell_label),
        r.estimator,
        r.seed,
        r.metrics.steps,
        r.wall_s,
        per
    )
}

/// `timing.csv` text.
pub fn timing_csv(scenario: &str, labels: &[String], records: &[RunRecord]) -> String {
    let mut s = String::from(TIMING_HEADER);
    for r in records {
        s.push_str(&timing_row(scenario, &labels[r.cell], r));
    }
    s
}
