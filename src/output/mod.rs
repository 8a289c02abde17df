//! Output files (described in `docs/outputs.md`): `summary.csv`, `aggregate.csv`,
//! `paired.csv`, `timing.csv`, `manifest.json`, traces and figures. Every file is written to
//! a unique temporary name and renamed into place ([`PendingFile`], the crate's one atomic
//! writer), so a failure never leaves a half-written file; the files of one command are
//! staged and published together ([`Publisher`]).

pub(crate) mod figures;
pub(crate) mod joints;
pub(crate) mod manifest;
mod publish;
pub(crate) mod rows;
mod trace;

pub(crate) use publish::MANIFEST;
pub use publish::Publisher;
pub(crate) use rows::{
    SummaryRow, TimingRow, csv_file, csv_header, csv_record, per_step_us, read_csv, read_csv_with, spelling,
};
pub(crate) use trace::{JointTraceWriter, ReplayTraceWriter, TraceWriter};

use crate::aggregate::{AggregateRow, JointErrorRow, PairedRow, RunRecord};
use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Formats a float for CSV: Rust's shortest round-trip form (deterministic), `NaN` as empty.
pub(crate) fn num(v: f64) -> String {
    if v.is_nan() { String::new() } else { format!("{v}") }
}

/// [`crate::format::count`], where it is defined (kept here for the callers of this path).
pub(crate) use crate::format::count;

/// A file being written under a temporary name; [`PendingFile::commit`] renames it into place,
/// dropping it uncommitted removes it.
#[derive(Debug)]
pub(crate) struct PendingFile {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl PendingFile {
    /// Writes `bytes` to a temporary sibling of `dest`.
    ///
    /// # Errors
    /// [`Error::Io`] naming `dest` (the file the user asked for, not the temporary name).
    pub(crate) fn write(dest: &Path, bytes: &[u8]) -> Result<Self> {
        let tmp = tmp_name(dest);
        let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(dest, e))?;
        let pending = Self { tmp, dest: dest.to_path_buf(), done: false };
        f.write_all(bytes).map_err(|e| Error::io(dest, e))?;
        f.sync_all().map_err(|e| Error::io(dest, e))?;
        Ok(pending)
    }

    /// An already written temporary file `tmp` that becomes `dest` on commit.
    pub(crate) fn adopt(tmp: PathBuf, dest: PathBuf) -> Self {
        Self { tmp, dest, done: false }
    }

    /// Renames the file into place.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub(crate) fn commit(mut self) -> Result<()> {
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

/// `dir/.name.PID-N.partial`: hidden, so a crash never leaves something that looks like a
/// result, and unique (process id and a per-process counter), so two writers never share one.
pub(crate) fn tmp_name(dest: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dest.with_file_name(format!(".{name}.{}-{n}.partial", std::process::id()))
}

/// Writes `bytes` to `dest` atomically: a unique temporary sibling, fsync, rename.
///
/// # Errors
/// [`Error::Io`] naming the file; `dest` is then untouched.
pub(crate) fn write_atomically(dest: &Path, bytes: &[u8]) -> Result<()> {
    PendingFile::write(dest, bytes)?.commit()
}

/// One CSV record (RFC 4180 quoting where needed, `\n` terminated), written with the `csv`
/// crate.
pub(crate) fn csv_line<I, T>(fields: I) -> String
where
    I: IntoIterator<Item = T>,
    T: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    // Writing into a Vec cannot fail.
    let _ = w.write_record(fields);
    let bytes = w.into_inner().unwrap_or_default();
    String::from_utf8(bytes).unwrap_or_default()
}

/// Creates `dir` (and parents) and proves it is writable, before any work is done.
///
/// The returned [`PreparedDir`] removes again the folders this call created if they are
/// still empty when it is dropped, so a command that fails or is stopped before it
/// publishes leaves no empty `--out` behind (it is declared before the folder's lock, so it
/// is dropped after it).
///
/// # Errors
/// [`Error::Usage`] when `dir` is a file; [`Error::Io`] naming the folder otherwise.
pub(crate) fn prepare_dir(dir: &Path) -> Result<PreparedDir> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::Usage(format!(
            "--out {}: is a file, not a folder: choose another --out",
            dir.display()
        )));
    }
    let named =
        |e: std::io::Error| Error::Usage(format!("--out {}: cannot be written there: {e}", dir.display()));
    // The folders that do not exist yet, innermost first.
    let created: Vec<PathBuf> = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .map(Path::to_path_buf)
        .collect();
    std::fs::create_dir_all(dir).map_err(named)?;
    let prepared = PreparedDir { created };
    let probe = dir.join(".arekf-bench-write-probe");
    std::fs::write(&probe, b"").map_err(named)?;
    let _ = std::fs::remove_file(&probe);
    Ok(prepared)
}

/// The folders [`prepare_dir`] created; dropping it removes those still empty.
#[derive(Debug)]
#[must_use = "dropping it at once removes the folder it created"]
pub(crate) struct PreparedDir {
    created: Vec<PathBuf>,
}

impl Drop for PreparedDir {
    fn drop(&mut self) {
        // `remove_dir` removes only an empty folder: a published one stays.
        for d in &self.created {
            if std::fs::remove_dir(d).is_err() {
                break;
            }
        }
    }
}

/// The header of `summary.csv` (the fields of `SummaryRow`).
pub fn summary_header() -> String {
    csv_header::<SummaryRow>()
}

/// One `summary.csv` row.
pub fn summary_row(scenario: &str, cell_label: &str, r: &RunRecord) -> String {
    csv_record(&SummaryRow::new(scenario, cell_label, r))
}

/// `aggregate.csv` text: `rows` (grouped by cell and estimator, each group's `diverged` row
/// last, as [`crate::aggregate::aggregate`] gives them), each group followed by its rows of
/// `joint` (an arm with n joints' `err_q`, `err_dq`: [`crate::aggregate::aggregate_joint_errors`],
/// in the same cell and estimator order; empty for the two-link arm).
pub(crate) fn aggregate_csv(
    scenario: &str,
    labels: &[String],
    rows: &[AggregateRow],
    joint: &[JointErrorRow],
) -> String {
    let mut s =
        csv_line(["scenario", "cell", "estimator", "metric", "n", "mean", "std", "ci95_low", "ci95_high"]);
    let line = |cell: usize, estimator: &str, metric: &str, st: &crate::aggregate::Stats| {
        csv_line([
            scenario.to_string(),
            labels[cell].clone(),
            estimator.to_string(),
            metric.to_string(),
            st.n.to_string(),
            num(st.mean),
            num(st.std),
            num(st.low),
            num(st.high),
        ])
    };
    let mut joint = joint.iter().peekable();
    for r in rows {
        s.push_str(&line(r.cell, &r.estimator, r.metric.name(), &r.stats));
        if r.metric == crate::metrics::Metric::Diverged {
            while let Some(j) = joint.next_if(|j| j.cell == r.cell && j.estimator == r.estimator) {
                s.push_str(&line(j.cell, &j.estimator, j.column, &j.stats));
            }
        }
    }
    s
}

/// `paired.csv` text.
pub(crate) fn paired_csv(scenario: &str, labels: &[String], rows: &[PairedRow]) -> String {
    let mut s = csv_line([
        "scenario",
        "cell",
        "estimator",
        "baseline",
        "metric",
        "n",
        "mean_ratio",
        "ci95_low",
        "ci95_high",
        "win_rate",
        "seeds",
        "completed",
        "estimator_only_diverged",
        "baseline_only_diverged",
    ]);
    for r in rows {
        let st = &r.ratio;
        s.push_str(&csv_line([
            scenario.to_string(),
            labels[r.cell].clone(),
            r.estimator.clone(),
            r.baseline.clone(),
            r.metric.to_string(),
            st.n.to_string(),
            num(st.mean),
            num(st.low),
            num(st.high),
            num(r.win_rate),
            r.seeds.to_string(),
            r.completed.to_string(),
            r.estimator_only_diverged.to_string(),
            r.baseline_only_diverged.to_string(),
        ]));
    }
    s
}

/// Header of `timing.csv` (the fields of `TimingRow`).
pub const TIMING_HEADER: &str =
    "scenario,cell,estimator,seed,steps,wall_s,us_per_step,filter_s,filter_us_per_step\n";

/// One `timing.csv` row: wall time of the run and per control step.
pub fn timing_row(scenario: &str, cell_label: &str, r: &RunRecord) -> String {
    csv_record(&TimingRow::new(scenario, cell_label, r))
}
