//! `journal.csv`: one row per finished run, appended in completion order.
//!
//! A row is the job's index in the plan, its `summary.csv` fields, its wall time, and a
//! checksum (64-bit FNV-1a, hex) of everything before it on the line. A last line without its
//! newline, or whose checksum does not match, is a row torn by a kill and is dropped; a bad
//! line before the last one means the file was damaged otherwise and is an error.

use crate::aggregate::RunRecord;
use crate::output::{csv_line, num, parse_metrics, summary_columns, summary_fields};
use crate::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The journal's file name in the output folder.
pub const JOURNAL_FILE: &str = "journal.csv";

/// The identity of one job: the first `summary.csv` fields and the cell (or scenario) index
/// that [`RunRecord::cell`] holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobKey {
    /// `scenario` column.
    pub scenario: String,
    /// `cell` column (grid cell label; empty outside a sweep).
    pub cell: String,
    /// Index stored in [`RunRecord::cell`].
    pub cell_index: usize,
    /// Estimator name.
    pub estimator: String,
    /// Seed.
    pub seed: u64,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3))
}

fn header() -> String {
    let mut cols = vec!["job"];
    cols.extend(summary_columns());
    cols.extend(["wall_s", "check"]);
    csv_line(cols)
}

/// One journal line for job `index`.
pub(super) fn row(index: usize, key: &JobKey, r: &RunRecord) -> String {
    let mut fields = vec![index.to_string()];
    fields.extend(summary_fields(&key.scenario, &key.cell, r));
    fields.push(num(r.wall_s));
    let body = csv_line(&fields);
    let body = body.trim_end_matches('\n');
    format!("{body},{:016x}\n", fnv1a(body.as_bytes()))
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
}

/// What reading a journal found.
#[derive(Debug, Default)]
pub struct Loaded {
    /// (job index, record), in file order.
    pub rows: Vec<(usize, RunRecord)>,
    /// Whether a torn last row was dropped.
    pub dropped_torn: bool,
    /// Byte length of the good part (the file is cut there before appending).
    pub good_len: u64,
}

impl Journal {
    /// Creates a new, empty journal in `dir` (replacing any).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn create(dir: &Path) -> Result<Self> {
        let path = dir.join(JOURNAL_FILE);
        let mut file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        file.write_all(header().as_bytes())
            .and_then(|()| file.sync_all())
            .map_err(|e| Error::io(&path, e))?;
        Ok(Self { file, path })
    }

    /// Opens the journal in `dir` for appending after `good_len` bytes (dropping a torn tail).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn reopen(dir: &Path, good_len: u64) -> Result<Self> {
        let path = dir.join(JOURNAL_FILE);
        let file = OpenOptions::new().write(true).open(&path).map_err(|e| Error::io(&path, e))?;
        file.set_len(good_len).map_err(|e| Error::io(&path, e))?;
        let file = OpenOptions::new().append(true).open(&path).map_err(|e| Error::io(&path, e))?;
        Ok(Self { file, path })
    }

    /// Appends one row (one `write`; on disk after the next [`Journal::sync`]).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn append(&mut self, line: &str) -> Result<()> {
        self.file.write_all(line.as_bytes()).map_err(|e| Error::io(&self.path, e))
    }

    /// Forces the rows written so far to disk.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync_data().map_err(|e| Error::io(&self.path, e))
    }

    /// Reads the journal in `dir`; `key(i)` is the identity of job `i` (None when `i` is not a
    /// job of this plan or shard).
    ///
    /// # Errors
    /// A missing or damaged journal, naming the line.
    pub fn load(dir: &Path, key: &dyn Fn(usize) -> Option<JobKey>) -> Result<Loaded> {
        let path = dir.join(JOURNAL_FILE);
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let bad = |line: usize, m: &str| Error::Usage(format!("{} line {line}: {m}", path.display()));
        let head = header();
        if !bytes.starts_with(head.as_bytes()) {
            return Err(bad(1, "not a journal of this version (header differs)"));
        }
        let mut out = Loaded { good_len: head.len() as u64, ..Loaded::default() };
        let mut seen = std::collections::HashSet::new();
        let mut pos = head.len();
        let mut line_no = 1;
        while pos < bytes.len() {
            line_no += 1;
            let Some(nl) = bytes[pos..].iter().position(|b| *b == b'\n') else {
                out.dropped_torn = true;
                break;
            };
            let line = &bytes[pos..pos + nl];
            let last = pos + nl + 1 == bytes.len();
            match parse_row(line, key) {
                Ok((i, r)) => {
                    if !seen.insert(i) {
                        return Err(bad(line_no, &format!("job {i} appears twice")));
                    }
                    out.rows.push((i, r));
                }
                Err(_) if last => {
                    out.dropped_torn = true;
                    break;
                }
                Err(m) => return Err(bad(line_no, &m)),
            }
            pos += nl + 1;
            out.good_len = pos as u64;
        }
        Ok(out)
    }
}

fn parse_row(
    line: &[u8],
    key: &dyn Fn(usize) -> Option<JobKey>,
) -> std::result::Result<(usize, RunRecord), String> {
    let text = std::str::from_utf8(line).map_err(|_| "not UTF-8".to_string())?;
    let (body, check) = text.rsplit_once(',').ok_or("no checksum")?;
    if u64::from_str_radix(check, 16).ok() != Some(fnv1a(body.as_bytes())) || check.len() != 16 {
        return Err("checksum mismatch (damaged row)".into());
    }
    let mut rdr = csv::ReaderBuilder::new().has_headers(false).from_reader(body.as_bytes());
    let rec = rdr.records().next().ok_or("empty row")?.map_err(|e| e.to_string())?;
    let fields: Vec<&str> = rec.iter().collect();
    let n = summary_columns().len();
    if fields.len() != n + 2 {
        return Err(format!("{} fields, expected {}", fields.len(), n + 2));
    }
    let i: usize = fields[0].parse().map_err(|_| format!("bad job index `{}`", fields[0]))?;
    let k = key(i).ok_or_else(|| format!("job {i} is not part of this plan"))?;
    if fields[1] != k.scenario
        || fields[2] != k.cell
        || fields[3] != k.estimator
        || fields[4] != k.seed.to_string()
    {
        return Err(format!("job {i} does not match the plan (scenario, cell, estimator or seed differ)"));
    }
    let metrics = parse_metrics(&fields[5..=n])?;
    let wall_s: f64 = fields[n + 1].parse().map_err(|_| "bad wall_s".to_string())?;
    Ok((i, RunRecord { cell: k.cell_index, estimator: k.estimator, seed: k.seed, metrics, wall_s }))
}
