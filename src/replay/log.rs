//! The log file `replay` reads (docs/replay.md): a CSV of time, the torques applied and the
//! readings, optionally the true state, read one row at a time (nothing grows with the row
//! count), each problem a one-line error naming the file, the line and the column.
//!
//! Two conventions, told apart by the header:
//!
//! - **A log**: row i is time t_i, the torques `u1…un` held from t_i to t_{i+1}, the readings
//!   `y1…ym` taken at t_i (empty or `NaN`: none), and optionally the true state
//!   `q1…qn,dq1…dqn` and the true disturbance `d1…dn` (never given to the filters). The first
//!   row starts the estimate; step i ≥ 1 predicts over t_i − t_{i−1} with u_{i−1}, then updates
//!   with y_i.
//! - **A trace** written by `run --traces` (its header holds `q1_hat`): row k is t_k = k·Ts,
//!   the true state, the readings at t_k (`NaN` when dropped) and the torque held over the
//!   period *ending* at t_k; the row at t = 0 is implicit (the scenario's initial state). Step
//!   k predicts over t_k − t_{k−1} with that row's own torque, then updates with its reading.
//!   Its other columns (the run's own estimates among them) are not read.

use crate::estimator::MeasureMode;
use crate::math::{State, Vec2};
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// The joints of the arm replay feeds (the two-link arm).
pub(crate) const JOINTS: usize = 2;

/// The column of a trace that marks the trace convention.
const TRACE_MARK: &str = "q1_hat";

/// How the rows of a file are read (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Convention {
    /// A log: the torque of a row is held from it to the next; the first row starts.
    Log,
    /// A `run --traces` trace: the torque of a row is held over the period ending at it; the
    /// row at t = 0 is implicit.
    Trace,
}

/// Where a quantity is in a row: its field (0-based) and the scale its values are multiplied
/// by (1 unless `--map` gives one).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Col {
    i: usize,
    scale: f64,
}

/// Where each quantity is in a row.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Columns {
    t: Col,
    u: [Col; JOINTS],
    y: Vec<Col>,
    truth: Option<[Col; 2 * JOINTS]>,
    /// `--truth-from`'s precise positions (the readings are made from them).
    precise: Option<[Col; JOINTS]>,
}

/// The quantities a log's columns hold, by their names in the log format (docs/replay.md).
const QUANTITIES: [&str; 13] = crate::scenario::LOG_COLUMNS;

/// One `--map` entry: the quantity `name` is the file's column `column` times `scale`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mapping {
    /// The quantity, a name of the log format (`y1`, `t`, …).
    pub name: String,
    /// The file's column that holds it.
    pub column: String,
    /// What its values are multiplied by (unit conversion), finite and not 0.
    pub scale: f64,
    /// Where it was given: `--map`, `--truth-from` or `[replay.columns]`.
    pub by: &'static str,
}

/// The column mapping of `--map` (empty: the file uses the format's names).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct ColumnMap(pub Vec<Mapping>);

impl ColumnMap {
    /// Parses `--map` entries `NAME=COLUMN` or `NAME=COLUMN*SCALE` (each `--map` may hold
    /// several, comma-separated).
    ///
    /// # Errors
    /// [`Error::Usage`] for an entry without `=`, a name that is not a quantity of the format,
    /// a name mapped twice, or a scale that is not a finite number other than 0.
    pub(crate) fn parse(entries: &[String]) -> Result<Self> {
        Self::parse_for("--map", entries)
    }

    /// [`ColumnMap::parse`] of the entries of option `flag` (named in its errors).
    fn parse_for(flag: &'static str, entries: &[String]) -> Result<Self> {
        let mut map: Vec<Mapping> = Vec::new();
        let known = || QUANTITIES.join(", ");
        for e in entries.iter().flat_map(|e| e.split(',')).map(str::trim).filter(|e| !e.is_empty()) {
            let Some((name, rhs)) = e.split_once('=') else {
                return Err(Error::Usage(format!(
                    "{flag} `{e}`: expected NAME=COLUMN or NAME=COLUMN*SCALE (e.g. y1=joint1_pos*0.001534)"
                )));
            };
            let (name, rhs) = (name.trim(), rhs.trim());
            if !QUANTITIES.contains(&name) {
                return Err(Error::Usage(format!(
                    "{flag} `{e}`: `{name}` is not a column of the log format: one of {}",
                    known()
                )));
            }
            if map.iter().any(|m| m.name == name) {
                return Err(Error::Usage(format!("{flag}: `{name}` is mapped twice")));
            }
            let (column, scale) = match rhs.rsplit_once('*') {
                Some((c, k)) => {
                    let scale: f64 = k.trim().parse().map_err(|_| {
                        Error::Usage(format!("{flag} `{e}`: scale `{}` is not a number", k.trim()))
                    })?;
                    if !(scale.is_finite() && scale != 0.0) {
                        return Err(Error::Usage(format!(
                            "{flag} `{e}`: scale {} is not allowed: a finite number other than 0",
                            k.trim()
                        )));
                    }
                    (c.trim(), scale)
                }
                None => (rhs, 1.0),
            };
            if column.is_empty() {
                return Err(Error::Usage(format!("{flag} `{e}`: no column name after `=`")));
            }
            map.push(Mapping { name: name.to_string(), column: column.to_string(), scale, by: flag });
        }
        Ok(Self(map))
    }

    /// The mapping of a scenario's `[replay.columns]` (checked when the scenario was
    /// validated) with this one's entries winning for a quantity both name.
    pub(crate) fn over(
        &self,
        columns: &std::collections::BTreeMap<String, crate::scenario::ReplayColumn>,
    ) -> Self {
        let mut map = self.0.clone();
        for (name, c) in columns {
            if self.get(name).is_none() {
                map.push(Mapping {
                    name: name.clone(),
                    column: c.column.clone(),
                    scale: c.scale,
                    by: "[replay.columns]",
                });
            }
        }
        Self(map)
    }

    fn get(&self, name: &str) -> Option<&Mapping> {
        self.0.iter().find(|m| m.name == name)
    }
}

/// `--truth-from` (docs/replay.md): the log's more precise (or higher-rate) position encoder
/// is the truth for the position errors, and the filter's readings are made from it: one
/// every `every` rows (the first row's among them), each plus Gaussian noise of standard
/// deviation `noise_sd`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TruthFrom {
    /// The file's columns of the precise q1 and q2, with their scales to rad.
    pub q: [Mapping; JOINTS],
    /// Every how many rows the filter gets a reading (1: every row), ≥ 1.
    pub every: u64,
    /// Standard deviation of the noise added to each reading, rad (0: none).
    pub noise_sd: f64,
    /// The seed of the noise (stream `truth_from_noise`, `--seed`).
    pub seed: u64,
}

impl TruthFrom {
    /// The `--truth-from` entries `q1=COLUMN[*SCALE],q2=COLUMN[*SCALE]` with `--decimate`
    /// `every` and `--reading-noise` `noise_sd`; None without entries.
    ///
    /// # Errors
    /// [`Error::Usage`] for an entry as [`ColumnMap::parse`] refuses it, a name other than
    /// q1, q2, one of them missing, `every` 0, a noise that is not a finite number ≥ 0, or
    /// `--decimate`/`--reading-noise` without `--truth-from`.
    pub(crate) fn parse(entries: &[String], every: u64, noise_sd: f64, seed: u64) -> Result<Option<Self>> {
        let map = ColumnMap::parse_for("--truth-from", entries)?;
        if map.0.is_empty() {
            if every != 1 || noise_sd != 0.0 {
                return Err(Error::Usage(
                    "--decimate and --reading-noise make the readings of --truth-from's precise encoder: give --truth-from q1=COLUMN,q2=COLUMN".into(),
                ));
            }
            return Ok(None);
        }
        if let Some(m) = map.0.iter().find(|m| m.name != "q1" && m.name != "q2") {
            return Err(Error::Usage(format!(
                "--truth-from: `{}` is not a position: it names the precise encoder's columns as q1=COLUMN,q2=COLUMN",
                m.name
            )));
        }
        let (Some(q1), Some(q2)) = (map.get("q1"), map.get("q2")) else {
            return Err(Error::Usage(
                "--truth-from needs both joints' precise positions: q1=COLUMN,q2=COLUMN".into(),
            ));
        };
        if every == 0 {
            return Err(Error::Usage("--decimate 0 is not allowed: a reading every N ≥ 1 rows".into()));
        }
        if !(noise_sd.is_finite() && noise_sd >= 0.0) {
            return Err(Error::Usage(format!(
                "--reading-noise {} is not allowed: a finite standard deviation ≥ 0, rad",
                crate::format::number(noise_sd)
            )));
        }
        Ok(Some(Self { q: [q1.clone(), q2.clone()], every, noise_sd, seed }))
    }
}

/// One predict (and update) step of a log: the period, the torque held over it, the reading
/// at its end and the true state there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// The line of the row that ends the period (1-based, the header is line 1).
    pub line: u64,
    /// Time at the end of the period, s.
    pub t: f64,
    /// Its length, s: the scenario's Ts itself when within 1e-9·Ts of it.
    pub dt: f64,
    /// The torque held over it, N·m.
    pub u: Vec2,
    /// The reading at its end (positions, then velocities in full mode; padded), if any.
    pub y: Option<State>,
    /// The true state at its end, if the file has it.
    pub truth: Option<State>,
    /// The true positions at its end, from `--truth-from`'s precise encoder.
    pub positions: Option<Vec2>,
}

/// What a file starts from: the true state and the reading at the first time, where known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Start {
    /// The true state at the start (a trace: the scenario's initial state).
    pub truth: Option<State>,
    /// The reading at the start (a log's first row; None for a trace).
    pub y: Option<State>,
}

/// What [`LogReader::open`] needs of the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LogSettings {
    /// What the sensor measures (fixes the reading columns).
    pub mode: MeasureMode,
    /// The control period Ts, s.
    pub ts: f64,
    /// The longest period accepted, s.
    pub max_gap: f64,
    /// The scenario's initial true state (a trace's implicit first row).
    pub initial: State,
}

/// A file to read: its path, its name in messages and outputs, and its column mapping.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LogFile {
    /// The file.
    pub path: PathBuf,
    /// Its name in the outputs and messages (the path as given).
    pub name: String,
    /// `--map`.
    pub map: ColumnMap,
    /// `--truth-from` (with `--decimate`, `--reading-noise`).
    pub truth_from: Option<TruthFrom>,
}

/// A log opened for reading, one step at a time.
#[derive(Debug)]
pub(crate) struct LogReader {
    /// The file as the user named it.
    name: String,
    rdr: csv::Reader<std::fs::File>,
    rec: csv::StringRecord,
    header: csv::StringRecord,
    cols: Columns,
    convention: Convention,
    settings: LogSettings,
    /// Time and torque of the previous row.
    prev_t: f64,
    prev_u: Vec2,
    /// The rows read (the first is row 0).
    row: u64,
    /// `--truth-from`'s decimation and the stream of its noise.
    truth_from: Option<(u64, f64, rand_chacha::ChaCha8Rng)>,
}

/// The names of `y1…ym` etc.
fn names(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("{prefix}{i}")).collect()
}

/// Whether `name` is `prefix` followed by a positive integer.
fn is_numbered(name: &str, prefix: &str) -> bool {
    name.strip_prefix(prefix)
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) && !n.starts_with('0'))
}

impl LogReader {
    /// Opens `path` (named `name` in messages), reads its header and, for a log, its first
    /// row; returns the reader, positioned at the first step, and what the file starts from.
    ///
    /// # Errors
    /// A file that cannot be read, a header without the columns the scenario needs (naming
    /// them and the ones the file has), or a bad first row; each one line naming the file.
    pub(crate) fn open(file: &LogFile, settings: LogSettings) -> Result<(Self, Start)> {
        let (path, name) = (file.path.as_path(), file.name.as_str());
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut rdr = csv::ReaderBuilder::new().has_headers(true).trim(csv::Trim::All).from_reader(f);
        let header = rdr.headers().map_err(|e| csv_error(name, &e))?.clone();
        let (cols, convention) = columns(name, &header, settings.mode, &file.map, file.truth_from.as_ref())?;
        let mut reader = Self {
            name: name.to_string(),
            rdr,
            rec: csv::StringRecord::new(),
            header,
            cols,
            convention,
            settings,
            prev_t: 0.0,
            prev_u: Vec2::zeros(),
            row: 0,
            truth_from: file
                .truth_from
                .as_ref()
                .map(|f| (f.every, f.noise_sd, crate::sensor::stream(f.seed, "truth_from_noise"))),
        };
        let start = match convention {
            Convention::Trace => Start { truth: Some(settings.initial), y: None },
            Convention::Log => {
                if !reader.read()? {
                    return Err(Error::Usage(format!("{name}: no rows after the header")));
                }
                let line = reader.line();
                let (t, u) = (reader.time(line)?, reader.torque(line)?);
                let (y, _) = reader.readings(line)?;
                let truth = reader.truth(line)?;
                if y.is_none() && truth.is_none() {
                    return Err(Error::Usage(format!(
                        "{name}:{line}: the first row has no reading and the file no true state: the estimate starts from the first reading (docs/replay.md)"
                    )));
                }
                (reader.prev_t, reader.prev_u) = (t, u);
                Start { truth, y }
            }
        };
        Ok((reader, start))
    }

    /// The convention of the file.
    pub(crate) fn convention(&self) -> Convention {
        self.convention
    }

    /// Whether the file has the true state.
    pub(crate) fn has_truth(&self) -> bool {
        self.cols.truth.is_some()
    }

    /// Whether the true positions come from `--truth-from`'s precise encoder.
    pub(crate) fn has_positions(&self) -> bool {
        self.cols.precise.is_some()
    }

    /// The next step, or None at the end of the file.
    ///
    /// # Errors
    /// A row that breaks the format (module docs), naming the file, the line and the column.
    pub(crate) fn next_step(&mut self) -> Result<Option<Step>> {
        if !self.read()? {
            return Ok(None);
        }
        let line = self.line();
        let t = self.time(line)?;
        let (ts, max_gap) = (self.settings.ts, self.settings.max_gap);
        let raw_dt = t - self.prev_t;
        if raw_dt.is_nan() || raw_dt <= 0.0 {
            let (name, prev) = (&self.name, crate::format::number(self.prev_t));
            return Err(Error::Usage(format!(
                "{name}:{line}: column `t`: {} does not follow {prev}: t must be strictly increasing",
                crate::format::number(t)
            )));
        }
        if raw_dt > max_gap {
            return Err(Error::Usage(format!(
                "{}:{line}: a gap of {} s after t = {} is more than --max-gap {} s",
                self.name,
                crate::format::number(raw_dt),
                crate::format::number(self.prev_t),
                crate::format::number(max_gap)
            )));
        }
        let dt = if (raw_dt - ts).abs() <= 1e-9 * ts { ts } else { raw_dt };
        let u_row = self.torque(line)?;
        let (y, positions) = self.readings(line)?;
        let truth = self.truth(line)?;
        let u = match self.convention {
            Convention::Log => self.prev_u,
            Convention::Trace => u_row,
        };
        (self.prev_t, self.prev_u) = (t, u_row);
        Ok(Some(Step { line, t, dt, u, y, truth, positions }))
    }

    /// Reads the next record, counting the rows; false at the end.
    fn read(&mut self) -> Result<bool> {
        let more = self.rdr.read_record(&mut self.rec).map_err(|e| csv_error(&self.name, &e))?;
        if more {
            self.row += 1;
        }
        Ok(more)
    }

    /// The reading of the current row and, with `--truth-from`, the precise positions it is
    /// made from: a reading on every `every`-th row (the first row's among them), the
    /// positions plus the noise.
    fn readings(&mut self, line: u64) -> Result<(Option<State>, Option<Vec2>)> {
        let Some(p) = self.cols.precise else {
            return Ok((self.reading(line)?, None));
        };
        let what = "a precise position (--truth-from)";
        let q = Vec2::new(self.finite(p[0], line, what)?, self.finite(p[1], line, what)?);
        let Some((every, sd, rng)) = self.truth_from.as_mut() else {
            return Ok((None, Some(q)));
        };
        if !(self.row - 1).is_multiple_of(*every) {
            return Ok((None, Some(q)));
        }
        let mut y = State::new(q[0], q[1], 0.0, 0.0);
        if *sd > 0.0 {
            use rand::Rng as _;
            for v in y.iter_mut().take(JOINTS) {
                let z: f64 = rng.sample(rand_distr::StandardNormal);
                *v += *sd * z;
            }
        }
        Ok((Some(y), Some(q)))
    }

    /// The line of the current record.
    fn line(&self) -> u64 {
        self.rec.position().map_or(0, csv::Position::line)
    }

    /// Field `c` of the current record as a number times its scale (NaN for an empty field).
    fn number(&self, c: Col, line: u64) -> Result<f64> {
        let i = c.i;
        let s = self.rec.get(i).unwrap_or("");
        if s.is_empty() {
            return Ok(f64::NAN);
        }
        s.parse::<f64>().map(|v| v * c.scale).map_err(|_| {
            Error::Usage(format!(
                "{}:{line}: column `{}`: `{}` is not a number",
                self.name,
                self.header.get(i).unwrap_or(""),
                crate::error::one_line(s)
            ))
        })
    }

    /// The error of field `i` holding a value that is not `allowed`.
    fn not_allowed(&self, i: usize, line: u64, allowed: &str) -> Error {
        Error::Usage(format!(
            "{}:{line}: column `{}`: {allowed}, not `{}`",
            self.name,
            self.header.get(i).unwrap_or(""),
            crate::error::one_line(self.rec.get(i).unwrap_or(""))
        ))
    }

    /// Field `c` as a finite number.
    fn finite(&self, c: Col, line: u64, what: &str) -> Result<f64> {
        let v = self.number(c, line)?;
        if !v.is_finite() {
            return Err(self.not_allowed(c.i, line, &format!("{what} must be a finite number")));
        }
        Ok(v)
    }

    fn time(&self, line: u64) -> Result<f64> {
        self.finite(self.cols.t, line, "the time")
    }

    fn torque(&self, line: u64) -> Result<Vec2> {
        Ok(Vec2::new(
            self.finite(self.cols.u[0], line, "a torque")?,
            self.finite(self.cols.u[1], line, "a torque")?,
        ))
    }

    /// The reading of the current row: all present, or none (empty or NaN).
    fn reading(&self, line: u64) -> Result<Option<State>> {
        let mut y = State::zeros();
        let mut present = 0;
        for (k, &c) in self.cols.y.iter().enumerate() {
            let v = self.number(c, line)?;
            if v.is_nan() {
                continue;
            }
            if !v.is_finite() {
                return Err(self.not_allowed(c.i, line, "a reading must be a finite number, empty or NaN"));
            }
            y[k] = v;
            present += 1;
        }
        if present == 0 {
            return Ok(None);
        }
        if present < self.cols.y.len() {
            let missing: Vec<&str> = self
                .cols
                .y
                .iter()
                .filter(|&&c| self.number(c, line).is_ok_and(f64::is_nan))
                .map(|c| self.header.get(c.i).unwrap_or(""))
                .collect();
            return Err(Error::Usage(format!(
                "{}:{line}: some readings are missing ({}) and others given: a row has all its readings or none",
                self.name,
                missing.join(", ")
            )));
        }
        Ok(Some(y))
    }

    fn truth(&self, line: u64) -> Result<Option<State>> {
        let Some(cols) = self.cols.truth else {
            return Ok(None);
        };
        let mut x = State::zeros();
        for (k, &c) in cols.iter().enumerate() {
            x[k] = self.finite(c, line, "the true state")?;
        }
        Ok(Some(x))
    }
}

/// A CSV error as one line naming the file (and the line where the reader knows it).
fn csv_error(name: &str, e: &csv::Error) -> Error {
    match e.kind() {
        csv::ErrorKind::UnequalLengths { pos, expected_len, len } => Error::Usage(format!(
            "{name}:{}: {len} fields where the header has {expected_len}",
            pos.as_ref().map_or(0, csv::Position::line)
        )),
        csv::ErrorKind::Io(io) => Error::Usage(format!("{name}: {io}")),
        csv::ErrorKind::Utf8 { pos, .. } => {
            Error::Usage(format!("{name}:{}: not UTF-8 text", pos.as_ref().map_or(0, csv::Position::line)))
        }
        _ => Error::Usage(format!("{name}: {}", crate::error::one_line(&e.to_string()))),
    }
}

/// The columns of `header` for a sensor measuring `mode`, with the mapping `map`, and the
/// file's convention.
///
/// A quantity `map` names is read from the file's column it gives (times its scale); the
/// others from the column of their own name. Without a mapping a column the format does not
/// know is refused (a misspelt name); with one the file's other columns are ignored (a
/// driver's export holds more than the log needs).
///
/// # Errors
/// A missing, doubled or unknown column, naming it and the columns the file has.
fn columns(
    name: &str,
    header: &csv::StringRecord,
    mode: MeasureMode,
    map: &ColumnMap,
    truth_from: Option<&TruthFrom>,
) -> Result<(Columns, Convention)> {
    let listing = || header.iter().collect::<Vec<_>>().join(",");
    if let Some((i, h)) = header.iter().enumerate().find(|(i, h)| header.iter().take(*i).any(|g| g == *h)) {
        return Err(Error::Usage(format!(
            "{name}: column `{h}` appears twice (the second is field {})",
            i + 1
        )));
    }
    // The quantities the file holds: those mapped, and the columns named as quantities that
    // no mapping replaces.
    let held = |q: &str| map.get(q).is_some() || header.iter().any(|h| h == q);
    let find = |q: &str| -> Result<Col> {
        match map.get(q) {
            Some(m) => {
                header.iter().position(|h| h == m.column).map(|i| Col { i, scale: m.scale }).ok_or_else(
                    || {
                        Error::Usage(format!(
                            "{name}: no column `{}` (mapped to {q} by {}; the file has: {})",
                            m.column,
                            m.by,
                            listing()
                        ))
                    },
                )
            }
            None => header.iter().position(|h| h == q).map(|i| Col { i, scale: 1.0 }).ok_or_else(|| {
                Error::Usage(format!("{name}: no column `{q}` (the file has: {})", listing()))
            }),
        }
    };
    let numbered = |prefix: &str| -> usize {
        let own = header.iter().filter(|h| is_numbered(h, prefix) && map.get(h).is_none()).count();
        own + map.0.iter().filter(|m| is_numbered(&m.name, prefix)).count()
    };
    let convention = if map.0.is_empty() && truth_from.is_none() && header.iter().any(|h| h == TRACE_MARK) {
        Convention::Trace
    } else {
        Convention::Log
    };
    let m = mode.dim();
    const TRUTH: [&str; 4] = ["q1", "q2", "dq1", "dq2"];
    if convention == Convention::Log && map.0.is_empty() && truth_from.is_none() {
        let known = |h: &str| {
            h == "t"
                || is_numbered(h, "y")
                || is_numbered(h, "u")
                || TRUTH.contains(&h)
                || names("d", JOINTS).iter().any(|d| d == h)
        };
        if let Some(h) = header.iter().find(|h| !known(h)) {
            return Err(Error::Usage(format!(
                "{name}: unknown column `{h}`: a log has t, u1, u2, {}, optionally q1, q2, dq1, dq2 and d1, d2; map a file's own names with --map (docs/replay.md)",
                names("y", m).join(", ")
            )));
        }
    }
    if let Some(tf) = truth_from {
        return truth_from_columns(name, header, mode, map, tf, &find, &listing);
    }
    let ys = numbered("y");
    if ys != m {
        return Err(Error::Usage(format!(
            "{name}: {} reading columns (y1…), but sensor.measure = \"{}\" reads {m} ({}); set sensor.measure to the log's",
            ys,
            match mode {
                MeasureMode::Full => "full",
                MeasureMode::Position => "position",
            },
            names("y", m).join(", ")
        )));
    }
    let us = numbered("u");
    if us != JOINTS {
        return Err(Error::Usage(format!(
            "{name}: {us} torque columns (u1…), but the arm has {JOINTS} joints (u1, u2)"
        )));
    }
    let y = names("y", m).iter().map(|c| find(c)).collect::<Result<Vec<_>>>()?;
    let u = [find("u1")?, find("u2")?];
    let truth_names = TRUTH;
    let present: Vec<&str> = truth_names.iter().copied().filter(|c| held(c)).collect();
    let truth = match present.len() {
        0 => None,
        4 => Some([find("q1")?, find("q2")?, find("dq1")?, find("dq2")?]),
        _ => {
            let missing: Vec<&str> = truth_names.iter().copied().filter(|c| !held(c)).collect();
            return Err(Error::Usage(format!(
                "{name}: the true state needs all of q1, q2, dq1, dq2; {} missing (the file has: {})",
                missing.join(", "),
                listing()
            )));
        }
    };
    if convention == Convention::Trace && truth.is_none() {
        return Err(Error::Usage(format!(
            "{name}: a trace (it has `{TRACE_MARK}`) without the true state q1, q2, dq1, dq2"
        )));
    }
    Ok((Columns { t: find("t")?, u, y, truth, precise: None }, convention))
}

/// The columns of a log read with `--truth-from` `tf` (as [`columns`], whose `find` and
/// `listing` it is given): time and torques as for any log, the precise positions from
/// `tf`'s columns; no reading and no true-state column is read (the readings are made from
/// the precise positions), so the sensor must measure positions.
fn truth_from_columns(
    name: &str,
    header: &csv::StringRecord,
    mode: MeasureMode,
    map: &ColumnMap,
    tf: &TruthFrom,
    find: &dyn Fn(&str) -> Result<Col>,
    listing: &dyn Fn() -> String,
) -> Result<(Columns, Convention)> {
    if mode != MeasureMode::Position {
        return Err(Error::Usage(format!(
            "{name}: --truth-from makes position readings from the precise encoder: set sensor.measure = \"position\""
        )));
    }
    if let Some(m) = map.0.iter().find(|m| is_numbered(&m.name, "y")) {
        return Err(Error::Usage(format!(
            "{name}: --map {}: with --truth-from the readings are made from the precise encoder, not read",
            m.name
        )));
    }
    let precise = |m: &Mapping| -> Result<Col> {
        header.iter().position(|h| h == m.column).map(|i| Col { i, scale: m.scale }).ok_or_else(|| {
            Error::Usage(format!(
                "{name}: no column `{}` (the precise {} of --truth-from; the file has: {})",
                m.column,
                m.name,
                listing()
            ))
        })
    };
    let cols = Columns {
        t: find("t")?,
        u: [find("u1")?, find("u2")?],
        y: Vec::new(),
        truth: None,
        precise: Some([precise(&tf.q[0])?, precise(&tf.q[1])?]),
    };
    Ok((cols, Convention::Log))
}

/// The file name as messages show it: the path as given.
pub(crate) fn display_name(path: &Path) -> String {
    path.display().to_string()
}

/// A scan of a whole file: every row checked, the steps counted (what a plan checks before
/// any work).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LogHead {
    /// The file, its name and its column mapping.
    pub file: LogFile,
    /// How its rows are read.
    pub convention: Convention,
    /// Whether it has the true state.
    pub has_truth: bool,
    /// Whether its true positions come from `--truth-from`.
    pub has_positions: bool,
    /// Its steps (predict and update pairs).
    pub steps: usize,
    /// The readings it has.
    pub readings: usize,
}

impl LogHead {
    /// Reads the whole of `path` once, checking every row.
    ///
    /// # Errors
    /// The first problem, as [`LogReader::open`] and [`LogReader::next_step`].
    pub(crate) fn scan(
        path: &Path,
        map: &ColumnMap,
        truth_from: Option<&TruthFrom>,
        settings: LogSettings,
    ) -> Result<Self> {
        let file = LogFile {
            path: path.to_path_buf(),
            name: display_name(path),
            map: map.clone(),
            truth_from: truth_from.cloned(),
        };
        let name = file.name.clone();
        let (mut r, start) = LogReader::open(&file, settings)?;
        let (mut steps, mut readings) = (0, usize::from(start.y.is_some()));
        while let Some(s) = r.next_step()? {
            steps += 1;
            readings += usize::from(s.y.is_some());
        }
        if steps == 0 {
            return Err(Error::Usage(format!(
                "{name}: no step to replay (one row or none after the header)"
            )));
        }
        Ok(Self {
            file,
            convention: r.convention(),
            has_truth: r.has_truth(),
            has_positions: r.has_positions(),
            steps,
            readings,
        })
    }
}
