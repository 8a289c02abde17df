//! The paper's Figs. 2–7, and a consistency figure per run, drawn from the per-run trace CSVs
//! that `run --traces` writes.
//!
//! Traces are grouped by (cell prefix, seed): every estimator of one seed sees the same
//! noise, so one figure compares all estimators of that seed. Under feedback the true
//! trajectories of the estimators differ, so the state figures draw the truth of each
//! estimator (thin line) next to its estimate (bold, translucent band), one colour per
//! estimator.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::error::Error as StdError;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{MARGIN, PALETTE, X_LABEL_AREA, format_tick, widen};
use super::{file_safe, write_atomically};
use crate::stats::{LJUNG_BOX_LAGS, Z_975, autocorrelation, chi_square95};
use crate::{Error, Result};

/// Columns the figures read from a trace CSV (located by header name; other columns,
/// such as `y1…y4`, `p11…p44`, `d1`, `d2` and `robust`, are ignored).
const REQUIRED_COLUMNS: [&str; 15] = [
    "t", "q1", "q2", "dq1", "dq2", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat", "q1_d", "q2_d", "u1", "u2",
    "sigma1", "sigma2",
];

/// Columns read when present, for the consistency figure (traces written before they existed
/// have none of them, and get no consistency figure).
const OPTIONAL_COLUMNS: [&str; 10] = ["p11", "p22", "p33", "p44", "nees", "nis", "w1", "w2", "w3", "w4"];

/// Size of the consistency figure (seven panels), in SVG pixels.
const CONSISTENCY_SIZE: (u32, u32) = (900, 2000);

/// Colour of the reference trajectory.
const REFERENCE_GREY: RGBColor = RGBColor(120, 120, 120);

/// Size of a single-panel figure (Figs. 2–5), in SVG pixels.
const SINGLE_SIZE: (u32, u32) = (900, 560);
/// Size of a two-panel figure (Figs. 6–7), in SVG pixels.
const DOUBLE_SIZE: (u32, u32) = (900, 820);

/// The `*.csv` files of a traces folder, sorted by name.
fn trace_csvs(traces_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in fs::read_dir(traces_dir).map_err(|e| Error::io(traces_dir, e))? {
        let path = entry.map_err(|e| Error::io(traces_dir, e))?.path();
        if path.extension().is_some_and(|ext| ext == "csv") && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// Reads every `DIR/traces/*.csv`, groups the traces by (cell prefix, seed) from the
/// file name `{prefix}{estimator}_seed{seed}.csv` (the prefix is empty or `cell{N}_`),
/// and writes six SVGs per group into `DIR/figures/`:
/// `{prefix}seed{seed}_fig2_q1.svg`, `_fig3_dq1.svg`, `_fig4_q2.svg`, `_fig5_dq2.svg`,
/// `_fig6_sigma.svg` and `_fig7_u.svg`; and per trace of an estimator with a covariance (and
/// the `nees` column) `{prefix}seed{seed}_{estimator}_consistency.svg` ([`consistency_panels`]).
/// Returns the paths written, group by group.
///
/// The traces of an arm with n joints (a header whose second column is `q_<joint>`) get four
/// figures of small multiples instead, one panel per joint ([`joint_figures`]):
/// `{prefix}seed{seed}_q.svg`, `_dq.svg`, `_sigma.svg` and `_u.svg`, and their consistency
/// figure has an error panel per state. A group mixing arms is an error.
///
/// Columns are found by header name, so position-only traces (without `y3`, `y4`) work
/// too. Non-finite values (`NaN`, `inf`, or an empty field) are left out of the lines.
///
/// All CSVs are read and checked before any figure is written. Each SVG is written to
/// a temporary name in `DIR/figures/` and renamed into place, so a failure never leaves
/// a half-written figure behind.
///
/// # Errors
/// [`Error::Io`] if `DIR/traces/` or a trace cannot be read or a figure cannot be
/// written; [`Error::Usage`] naming the file if there are no traces, a file name does
/// not follow the pattern, or a CSV is malformed (missing column, bad number, ragged
/// row).
pub(crate) fn plot_traces(dir: &Path) -> Result<Vec<PathBuf>> {
    let traces_dir = dir.join("traces");
    let files = trace_csvs(&traces_dir)?;
    if files.is_empty() {
        return Err(Error::Usage(format!("{}: no trace CSVs (*.csv) found", traces_dir.display())));
    }

    let mut groups: BTreeMap<GroupKey, Vec<Trace>> = BTreeMap::new();
    for path in &files {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        let name = parse_trace_name(stem).ok_or_else(|| {
            Error::Usage(format!(
                "{}: file name does not match {{prefix}}{{estimator}}_seed{{seed}}.csv",
                path.display()
            ))
        })?;
        let (columns, joints) = read_trace(path)?;
        groups.entry(name.key).or_default().push(Trace {
            estimator: name.estimator,
            columns,
            stop: None,
            joints,
        });
    }

    for (key, traces) in groups.iter_mut() {
        mark_stops(traces);
        if let Some(other) = traces.iter().find(|t| t.joints != traces[0].joints) {
            let arm = |t: &Trace| t.joints.as_ref().map_or("the two-link arm".to_owned(), |j| j.join(", "));
            return Err(Error::Usage(format!(
                "{}: the traces of {} ({}) and {} ({}) of {} are of different arms",
                traces_dir.display(),
                traces[0].estimator,
                arm(&traces[0]),
                other.estimator,
                arm(other),
                key.describe()
            )));
        }
    }
    let estimators: BTreeSet<&str> =
        groups.values().flatten().map(|trace| trace.estimator.as_str()).collect();
    let colour_of = |estimator: &str| {
        let index = estimators.iter().position(|e| *e == estimator).unwrap_or(0);
        PALETTE[index % PALETTE.len()]
    };

    let figures_dir = dir.join("figures");
    fs::create_dir_all(&figures_dir).map_err(|e| Error::io(&figures_dir, e))?;

    let mut written = Vec::new();
    for (key, traces) in &groups {
        let mut traces: Vec<&Trace> = traces.iter().collect();
        traces.sort_by(|a, b| a.estimator.cmp(&b.estimator));
        if let Some(joints) = traces.first().and_then(|t| t.joints.as_ref()) {
            for (suffix, title, panels) in joint_figures(&traces, &colour_of, joints) {
                let path = figures_dir.join(format!("{}seed{}_{suffix}.svg", key.prefix, key.seed));
                let title = format!("{title} ({})", key.describe());
                let size = joint_size(panels.len().div_ceil(JOINT_COLUMNS));
                let svg = render_grid(&title, &[(panels.as_slice(), JOINT_COLUMNS)], size)
                    .map_err(|e| Error::io(&path, io::Error::other(format!("drawing failed: {e}"))))?;
                write_atomically(&path, svg.as_bytes())?;
                written.push(path);
            }
            continue;
        }
        for figure in FIGURES {
            let file_name = format!("{}seed{}_{}.svg", key.prefix, key.seed, figure.suffix);
            let path = figures_dir.join(file_name);
            let title = format!("{} ({})", figure.title, key.describe());
            let panels = figure.panels(&traces, &colour_of);
            let size = if panels.len() == 1 { SINGLE_SIZE } else { DOUBLE_SIZE };
            let svg = render_svg(&title, &panels, size)
                .map_err(|e| Error::io(&path, io::Error::other(format!("drawing failed: {e}"))))?;
            write_atomically(&path, svg.as_bytes())?;
            written.push(path);
        }
    }
    // The consistency figure of every run whose estimator has a covariance.
    for (key, traces) in &groups {
        for trace in traces {
            let Some(panels) = consistency_panels(trace, colour_of(&trace.estimator)) else { continue };
            let file_name =
                format!("{}seed{}_{}_consistency.svg", key.prefix, key.seed, file_safe(&trace.estimator));
            let path = figures_dir.join(file_name);
            let title = format!("Consistency of {} ({})", trace.estimator, key.describe());
            let svg = match &trace.joints {
                None => render_svg(&title, &panels, CONSISTENCY_SIZE),
                Some(joints) => {
                    let (errors, rest) = panels.split_at(panels.len().saturating_sub(3));
                    render_grid(&title, &[(errors, 2), (rest, 1)], joint_size(joints.len() + rest.len()))
                }
            }
            .map_err(|e| Error::io(&path, io::Error::other(format!("drawing failed: {e}"))))?;
            write_atomically(&path, svg.as_bytes())?;
            written.push(path);
        }
    }
    // What the filters learned (d̂, m̂2) against the truth, where a trace has them.
    written.extend(super::learned::plot_learned(dir)?);
    Ok(written)
}

/// Sort and identity key of a group of traces: cell number (none first), the prefix
/// exactly as spelled in the file names, and the seed.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct GroupKey {
    cell: Option<u64>,
    prefix: String,
    seed_number: u64,
    seed: String,
}

impl GroupKey {
    /// Human-readable group description for figure titles, e.g. `cell 2, seed 7`.
    fn describe(&self) -> String {
        match self.cell {
            Some(_) => format!("{}, seed {}", self.prefix.trim_end_matches('_'), self.seed),
            None => format!("seed {}", self.seed),
        }
    }
}

/// A parsed trace file name.
#[derive(Debug, Clone, PartialEq, Eq)]
struct TraceName {
    key: GroupKey,
    estimator: String,
}

/// Splits `{prefix}{estimator}_seed{seed}` (without `.csv`); `None` if it does not fit.
fn parse_trace_name(stem: &str) -> Option<TraceName> {
    let at = stem.rfind("_seed")?;
    let seed = &stem[at + "_seed".len()..];
    if seed.is_empty() || !seed.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let seed_number = seed.parse().ok()?;
    let head = &stem[..at];
    let (cell, prefix, estimator) = match split_cell_prefix(head) {
        Some((cell, prefix, estimator)) => (Some(cell), prefix, estimator),
        None => (None, "", head),
    };
    if estimator.is_empty() {
        return None;
    }
    Some(TraceName {
        key: GroupKey { cell, prefix: prefix.to_owned(), seed_number, seed: seed.to_owned() },
        estimator: estimator.to_owned(),
    })
}

/// `cell{N}_{rest}` → `(N, "cell{N}_", rest)`.
fn split_cell_prefix(head: &str) -> Option<(u64, &str, &str)> {
    let digits_and_rest = head.strip_prefix("cell")?;
    let digits = digits_and_rest.bytes().take_while(u8::is_ascii_digit).count();
    if digits == 0 || digits_and_rest.as_bytes().get(digits) != Some(&b'_') {
        return None;
    }
    let cell = digits_and_rest[..digits].parse().ok()?;
    let prefix_len = "cell".len() + digits + 1;
    Some((cell, &head[..prefix_len], &head[prefix_len..]))
}

/// One run's trace: the estimator's name, the required columns, and whether the run
/// stopped at divergence (set once the whole group is read).
#[derive(Debug)]
struct Trace {
    estimator: String,
    columns: HashMap<String, Vec<f64>>,
    stop: Option<Stop>,
    /// The joints' column names of an arm with n joints (None: the two-link arm).
    joints: Option<Vec<String>>,
}

/// Where a run stopped at divergence. A diverged run's trace ends with the last step
/// before the divergence, so a trace with no row diverged at step 1, and one that ends
/// before the longest trace of its group (every run of a group has the same duration)
/// stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stop {
    /// The step at which the run diverged (1 = the first).
    step: usize,
    /// Time of the last recorded step, s (`None` if no step was recorded).
    last_t: Option<f64>,
}

impl Stop {
    /// `diverged at t = 6.23 s` / `diverged at step 1, nothing to draw`.
    fn describe(&self) -> String {
        match self.last_t {
            Some(t) => format!("diverged after t = {} s", format_tick(t)),
            None => format!("diverged at step {}, nothing to draw", self.step),
        }
    }
}

impl Trace {
    /// The finite `(t, column)` points.
    fn points(&self, column: &str) -> Vec<(f64, f64)> {
        let t = &self.columns["t"];
        let v = &self.columns[column];
        t.iter().zip(v).filter(|(t, v)| t.is_finite() && v.is_finite()).map(|(t, v)| (*t, *v)).collect()
    }

    /// Time of the last row with a finite `t`.
    fn last_t(&self) -> Option<f64> {
        self.columns["t"].iter().rev().copied().find(|t| t.is_finite())
    }
}

/// Marks the traces of one group that stopped at divergence (see [`Stop`]).
fn mark_stops(traces: &mut [Trace]) {
    let end = traces.iter().filter_map(Trace::last_t).fold(f64::NEG_INFINITY, f64::max);
    for trace in traces {
        let rows = trace.columns["t"].len();
        let last_t = trace.last_t();
        let stopped = match last_t {
            None => true,
            // Times are written in shortest round-trip form: equal ends compare equal.
            Some(t) => t < end - 1e-9 * end.abs().max(1.0),
        };
        trace.stop = stopped.then_some(Stop { step: rows + 1, last_t });
    }
}

/// A trace's columns by header name.
type Columns = HashMap<String, Vec<f64>>;

/// Reads the [`REQUIRED_COLUMNS`] of one trace CSV, and those of [`OPTIONAL_COLUMNS`] it has,
/// by header name.
fn read_trace(path: &Path) -> Result<(Columns, Option<Vec<String>>)> {
    let joints = trace_joints(path)?;
    let columns = match &joints {
        None => read_columns(path, &REQUIRED_COLUMNS, &OPTIONAL_COLUMNS)?,
        Some(names) => {
            let per_joint = |prefixes: &[&str]| -> Vec<String> {
                prefixes.iter().flat_map(|p| names.iter().map(move |j| format!("{p}{j}"))).collect()
            };
            let mut required = vec!["t".to_owned()];
            required.extend(per_joint(&["q_", "dq_", "q_hat_", "dq_hat_", "q_d_", "u_", "sigma_"]));
            let mut optional = per_joint(&["p_q_", "p_dq_"]);
            optional.extend(["nees", "nis"].map(str::to_owned));
            optional.extend((1..=2 * names.len()).map(|i| format!("w{i}")));
            fn as_str(v: &[String]) -> Vec<&str> {
                v.iter().map(String::as_str).collect()
            }
            read_columns(path, &as_str(&required), &as_str(&optional))?
        }
    };
    Ok((columns, joints))
}

/// The joints of the trace of an arm with n joints (its header's `q_<joint>` columns, those
/// between `t` and the first `dq_` column), or None for a two-link trace (`q1` after `t`).
fn trace_joints(path: &Path) -> Result<Option<Vec<String>>> {
    let malformed = |message: String| Error::Usage(format!("{}: {message}", path.display()));
    let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
    let headers = reader.headers().map_err(|e| malformed(format!("bad CSV header: {e}")))?;
    if headers.get(1).is_some_and(|h| h.starts_with("q_")) {
        let names: Vec<String> = headers
            .iter()
            .skip(1)
            .take_while(|h| !h.starts_with("dq_"))
            .map(|h| {
                h.strip_prefix("q_").map(str::to_owned).ok_or_else(|| {
                    malformed(format!(
                        "column `{h}` between `t` and the first `dq_` column is not a joint's `q_` column"
                    ))
                })
            })
            .collect::<Result<_>>()?;
        return Ok(Some(names));
    }
    Ok(None)
}

/// Reads the columns `required` of one trace CSV, and those of `optional` it has, by header
/// name.
fn read_columns(path: &Path, required: &[&str], optional: &[&str]) -> Result<HashMap<String, Vec<f64>>> {
    let malformed = |message: String| Error::Usage(format!("{}: {message}", path.display()));
    let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
    let headers = reader.headers().map_err(|e| malformed(format!("bad CSV header: {e}")))?.clone();
    let mut indices = Vec::with_capacity(required.len());
    for &name in required {
        let index = headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| malformed(format!("missing column `{name}`")))?;
        indices.push((name, index));
    }
    for &name in optional {
        if let Some(index) = headers.iter().position(|h| h == name) {
            indices.push((name, index));
        }
    }
    let mut columns: HashMap<String, Vec<f64>> =
        indices.iter().map(|(name, _)| ((*name).to_owned(), Vec::new())).collect();
    for record in reader.records() {
        let record = record.map_err(|e| malformed(format!("bad CSV row: {e}")))?;
        let line = record.position().map_or(0, csv::Position::line);
        for &(name, index) in &indices {
            let field = record.get(index).unwrap_or_default();
            // An empty field is a missing value (the trace writer's spelling of NaN).
            let value: f64 = if field.is_empty() {
                f64::NAN
            } else {
                field
                    .parse()
                    .map_err(|_| malformed(format!("line {line}, column `{name}`: bad number `{field}`")))?
            };
            columns.get_mut(name).expect("column map holds every column read").push(value);
        }
    }
    Ok(columns)
}

/// One figure of the set written per group.
#[derive(Debug, Clone, Copy)]
struct Figure {
    /// File name suffix, e.g. `fig2_q1`.
    suffix: &'static str,
    /// Title, as the paper names the figure.
    title: &'static str,
    kind: FigureKind,
}

/// What a figure shows.
#[derive(Debug, Clone, Copy)]
enum FigureKind {
    /// One state: truth and estimate per estimator, plus the reference if there is one.
    State {
        truth: &'static str,
        estimate: &'static str,
        reference: Option<&'static str>,
        y_desc: &'static str,
    },
    /// Two stacked panels, one column each, one line per estimator.
    Pair { columns: [&'static str; 2], y_descs: [&'static str; 2] },
}

/// The six figures, in the paper's order.
const FIGURES: [Figure; 6] = [
    Figure {
        suffix: "fig2_q1",
        title: "Fig. 2 – position of the first joint",
        kind: FigureKind::State {
            truth: "q1",
            estimate: "q1_hat",
            reference: Some("q1_d"),
            y_desc: "q1 [rad]",
        },
    },
    Figure {
        suffix: "fig3_dq1",
        title: "Fig. 3 – velocity of the first joint",
        kind: FigureKind::State { truth: "dq1", estimate: "dq1_hat", reference: None, y_desc: "dq1 [rad/s]" },
    },
    Figure {
        suffix: "fig4_q2",
        title: "Fig. 4 – position of the second joint",
        kind: FigureKind::State {
            truth: "q2",
            estimate: "q2_hat",
            reference: Some("q2_d"),
            y_desc: "q2 [rad]",
        },
    },
    Figure {
        suffix: "fig5_dq2",
        title: "Fig. 5 – velocity of the second joint",
        kind: FigureKind::State { truth: "dq2", estimate: "dq2_hat", reference: None, y_desc: "dq2 [rad/s]" },
    },
    Figure {
        suffix: "fig6_sigma",
        title: "Fig. 6 – evaluation of σ with respect to time",
        kind: FigureKind::Pair { columns: ["sigma1", "sigma2"], y_descs: ["σ1 [rad/s]", "σ2 [rad/s]"] },
    },
    Figure {
        suffix: "fig7_u",
        title: "Fig. 7 – control input signals",
        kind: FigureKind::Pair { columns: ["u1", "u2"], y_descs: ["u1 [N·m]", "u2 [N·m]"] },
    },
];

impl Figure {
    /// The panels of this figure for one group of traces (sorted by estimator).
    ///
    /// Drawing order keeps every series visible: in the state figures the bold translucent
    /// estimates go first and the thin truths on top; in the two-panel figures every line
    /// is thin and translucent, and the roughest (largest mean change per step) is drawn first,
    /// so a smooth line is not buried under a chattering one. The legend keeps name order.
    /// A trace that stopped at divergence ends in a cross, and its legend entry says when.
    fn panels(&self, traces: &[&Trace], colour_of: &dyn Fn(&str) -> RGBColor) -> Vec<Panel> {
        match self.kind {
            FigureKind::State { truth, estimate, reference, y_desc } => {
                vec![state_panel(traces, colour_of, truth, estimate, reference, y_desc.to_owned())]
            }
            FigureKind::Pair { columns, y_descs } => columns
                .iter()
                .zip(y_descs)
                .map(|(column, y_desc)| line_panel(traces, colour_of, column, y_desc.to_owned()))
                .collect(),
        }
    }
}

/// The legend label of a trace: its estimator, and when it stopped at divergence.
fn legend_label(trace: &Trace) -> String {
    match trace.stop {
        Some(stop) => format!("{} – {}", trace.estimator, stop.describe()),
        None => trace.estimator.clone(),
    }
}

/// A state panel: per estimator its estimate (bold, translucent) and its truth (thin, on top),
/// and the reference (dashed grey) of a run that completed, if `reference` names one.
fn state_panel(
    traces: &[&Trace],
    colour_of: &dyn Fn(&str) -> RGBColor,
    truth: &str,
    estimate: &str,
    reference: Option<&str>,
    y_desc: String,
) -> Panel {
    let mut lines = Vec::new();
    let mut legend = Vec::new();
    for trace in traces {
        let colour = colour_of(&trace.estimator);
        legend.push(LegendEntry { label: legend_label(trace), glyph: Glyph::Pair(colour) });
        lines.push(Line {
            colour: colour.mix(0.55),
            width: 3,
            dashed: false,
            points: trace.points(estimate),
            stopped: trace.stop.is_some(),
        });
    }
    for trace in traces {
        lines.push(Line {
            colour: colour_of(&trace.estimator).mix(0.9),
            width: 1,
            dashed: false,
            points: trace.points(truth),
            stopped: trace.stop.is_some(),
        });
    }
    legend.push(LegendEntry {
        label: format!("bold: estimate {estimate}, thin: true {truth}"),
        glyph: Glyph::None,
    });
    if let (Some(reference), Some(first)) = (reference, traces.first()) {
        // The reference of a run that completed (it is the same in every run).
        let source = traces.iter().find(|t| t.stop.is_none()).unwrap_or(first);
        legend.push(LegendEntry { label: format!("reference {reference}"), glyph: Glyph::Dashed });
        lines.push(Line {
            colour: REFERENCE_GREY.to_rgba(),
            width: 2,
            dashed: true,
            points: source.points(reference),
            stopped: false,
        });
    }
    Panel { x_desc: "t [s]", y_desc, lines, legend, legend_box: true }
}

/// A panel of one column, one thin translucent line per estimator, the roughest drawn first.
fn line_panel(
    traces: &[&Trace],
    colour_of: &dyn Fn(&str) -> RGBColor,
    column: &str,
    y_desc: String,
) -> Panel {
    let legend = traces
        .iter()
        .map(|trace| LegendEntry {
            label: legend_label(trace),
            glyph: Glyph::Line(colour_of(&trace.estimator)),
        })
        .collect();
    let mut lines: Vec<(f64, Line)> = traces
        .iter()
        .map(|trace| {
            let points = trace.points(column);
            // Mean change per step (not the total: a run cut short by
            // divergence is not smoother for being shorter).
            let steps = points.len().saturating_sub(1).max(1) as f64;
            let variation: f64 = points.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum::<f64>() / steps;
            let line = Line {
                colour: colour_of(&trace.estimator).mix(0.6),
                width: 1,
                dashed: false,
                points,
                stopped: trace.stop.is_some(),
            };
            (variation, line)
        })
        .collect();
    // Roughest first; a stable sort keeps name order among equals.
    lines.sort_by(|a, b| b.0.total_cmp(&a.0));
    Panel {
        x_desc: "t [s]",
        y_desc,
        lines: lines.into_iter().map(|(_, line)| line).collect(),
        legend,
        legend_box: true,
    }
}

/// The figures of a group of traces of an arm with the joints `joints` (column names), as
/// small multiples: one panel per joint, in two columns, the legend in the first panel only.
/// (file suffix, title, panels) of the positions (as Figs. 2 and 4), the velocities (Figs. 3
/// and 5), σ (Fig. 6) and u (Fig. 7).
fn joint_figures(
    traces: &[&Trace],
    colour_of: &dyn Fn(&str) -> RGBColor,
    joints: &[String],
) -> Vec<(&'static str, &'static str, Vec<Panel>)> {
    let state = |truth: &str, reference: bool, unit: &str| -> Vec<Panel> {
        let panels = joints
            .iter()
            .map(|j| {
                let (t, e, r) = (format!("{truth}_{j}"), format!("{truth}_hat_{j}"), format!("q_d_{j}"));
                let mut p = state_panel(
                    traces,
                    colour_of,
                    &t,
                    &e,
                    reference.then_some(r.as_str()),
                    format!("{t} [{unit}]"),
                );
                if let Some(entry) = p.legend.iter_mut().find(|e| matches!(e.glyph, Glyph::None)) {
                    entry.label = format!("bold: estimate {truth}_hat, thin: true {truth}");
                }
                if let Some(entry) = p.legend.iter_mut().find(|e| matches!(e.glyph, Glyph::Dashed)) {
                    entry.label = "reference q_d".into();
                }
                p
            })
            .collect();
        legend_once(panels)
    };
    let lines = |column: &str, y: &str, unit: &str| -> Vec<Panel> {
        legend_once(
            joints
                .iter()
                .map(|j| line_panel(traces, colour_of, &format!("{column}_{j}"), format!("{y} {j} [{unit}]")))
                .collect(),
        )
    };
    vec![
        ("q", "Joint positions (as Figs. 2 and 4)", state("q", true, "rad")),
        ("dq", "Joint velocities (as Figs. 3 and 5)", state("dq", false, "rad/s")),
        ("sigma", "σ of each joint (as Fig. 6)", lines("sigma", "σ", "rad/s")),
        ("u", "Control input of each joint (as Fig. 7)", lines("u", "u", "N·m")),
    ]
}

/// `panels` with the legend of the first only (small multiples share one).
fn legend_once(mut panels: Vec<Panel>) -> Vec<Panel> {
    for p in panels.iter_mut().skip(1) {
        p.legend.clear();
        p.legend_box = false;
    }
    panels
}

/// Panels per row of an n-joint figure's small multiples.
const JOINT_COLUMNS: usize = 2;

/// The size of a figure of `rows` rows of small multiples (1200 px wide, 280 px a row and the
/// title's 60), in SVG pixels.
fn joint_size(rows: usize) -> (u32, u32) {
    (1200, u32::try_from(60 + 280 * rows).unwrap_or(u32::MAX))
}

/// The consistency figure of one run, or None when its estimator has no covariance (or the
/// trace predates the columns): per state the error x̂ − x with ±2σ (dashed) and ±3σ (thin) of
/// the filter's own P; NEES over time with the 95% interval of χ²(4); NIS per reading component
/// with that of χ²(m)/m; and the autocorrelation of each component of the whitened innovation
/// L⁻¹ν over lags 1…20 with the ±1.96/√n band of white noise (the Ljung–Box test of
/// summary.csv sums these).
///
/// For an arm with n joints the same with 2n error panels (q of each joint, then its q̇: n rows
/// of two, the legend in the first), NEES against χ²(2n) and the autocorrelation of the m
/// components under one legend entry when m > 4.
fn consistency_panels(trace: &Trace, colour: RGBColor) -> Option<Vec<Panel>> {
    let has = |c: &str| trace.columns.get(c).is_some_and(|v| v.iter().any(|x| x.is_finite()));
    let (states, w_columns): (Vec<[String; 3]>, Vec<String>) = match &trace.joints {
        None => (
            [
                ("q1", "q1_hat", "p11"),
                ("q2", "q2_hat", "p22"),
                ("dq1", "dq1_hat", "p33"),
                ("dq2", "dq2_hat", "p44"),
            ]
            .iter()
            .map(|(a, b, c)| [(*a).to_owned(), (*b).to_owned(), (*c).to_owned()])
            .collect(),
            (1..=4).map(|i| format!("w{i}")).collect(),
        ),
        Some(joints) => (
            joints
                .iter()
                .flat_map(|j| {
                    ["q", "dq"].map(|x| [format!("{x}_{j}"), format!("{x}_hat_{j}"), format!("p_{x}_{j}")])
                })
                .collect(),
            (1..=2 * joints.len()).map(|i| format!("w{i}")).collect(),
        ),
    };
    if !(has(&states[0][2]) && has("nees")) {
        return None;
    }
    let t = &trace.columns["t"];
    let (t0, t1) = (t.first().copied().unwrap_or(0.0), trace.last_t().unwrap_or(0.0));
    let grey = |level: u8| RGBColor(level, level, level).to_rgba();
    let flat = |v: f64| vec![(t0, v), (t1, v)];
    let line = |colour: RGBAColor, width: u32, dashed: bool, points: Vec<(f64, f64)>| Line {
        colour,
        width,
        dashed,
        points,
        stopped: false,
    };
    let entry = |label: String, glyph: Glyph| LegendEntry { label, glyph };
    let mut panels = Vec::new();
    for (k, [truth, estimate, var]) in states.iter().enumerate() {
        let unit = if truth.starts_with("dq") { "rad/s" } else { "rad" };
        let Some(p) = trace.columns.get(var) else { continue };
        let (x, xhat) = (&trace.columns[truth], &trace.columns[estimate]);
        let at = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..t.len()).map(|k| (t[k], f(k))).filter(|(a, b)| a.is_finite() && b.is_finite()).collect()
        };
        let mut lines = Vec::new();
        for (n, width, dashed) in [(3.0, 1, false), (2.0, 2, true)] {
            for sign in [1.0, -1.0] {
                lines.push(line(grey(150), width, dashed, at(&|k| sign * n * p[k].sqrt())));
            }
        }
        lines.push(line(colour.to_rgba(), 1, false, at(&|k| xhat[k] - x[k])));
        let legend_empty = trace.joints.is_some() && k > 0;
        let legend = if legend_empty {
            Vec::new()
        } else if trace.joints.is_some() {
            vec![
                entry("error x̂ − x".into(), Glyph::Line(colour)),
                entry("±2σ (dashed), ±3σ (thin) of the filter's P".into(), Glyph::Dashed),
            ]
        } else {
            vec![
                entry(format!("error {estimate} − {truth}"), Glyph::Line(colour)),
                entry("±2σ (dashed), ±3σ (thin) of the filter's P".into(), Glyph::Dashed),
            ]
        };
        panels.push(Panel {
            x_desc: "t [s]",
            // An arm's joint names are long: its panels name the state, the legend says x̂ − x.
            y_desc: if trace.joints.is_some() {
                format!("{truth} [{unit}]")
            } else {
                format!("{estimate} − {truth} [{unit}]")
            },
            lines,
            legend,
            legend_box: !legend_empty,
        });
    }
    let dof = states.len();
    let (lo, hi) = chi_square95(dof as f64);
    panels.push(Panel {
        x_desc: "t [s]",
        y_desc: "NEES".into(),
        lines: vec![
            line(colour.to_rgba(), 1, false, trace.points("nees")),
            line(grey(120), 2, true, flat(lo)),
            line(grey(120), 2, true, flat(hi)),
        ],
        legend: vec![
            entry("NEES (x̂ − x)ᵀ P⁻¹ (x̂ − x)".into(), Glyph::Line(colour)),
            entry(format!("95% of χ²({dof}): {}–{}", format_tick(lo), format_tick(hi)), Glyph::Dashed),
        ],
        legend_box: true,
    });
    let m = w_columns.iter().filter(|w| trace.columns.contains_key(w.as_str())).count().max(1);
    let (lo, hi) = chi_square95(m as f64);
    let (lo, hi) = (lo / m as f64, hi / m as f64);
    panels.push(Panel {
        x_desc: "t [s]",
        y_desc: "NIS / m".into(),
        lines: vec![
            line(colour.to_rgba(), 1, false, if has("nis") { trace.points("nis") } else { Vec::new() }),
            line(grey(120), 2, true, flat(lo)),
            line(grey(120), 2, true, flat(hi)),
        ],
        legend: vec![
            entry(format!("NIS per component (m = {m})"), Glyph::Line(colour)),
            entry(format!("95% of χ²({m})/{m}: {}–{}", format_tick(lo), format_tick(hi)), Glyph::Dashed),
        ],
        legend_box: true,
    });
    let mut lines = Vec::new();
    let mut legend = Vec::new();
    let mut n_min = usize::MAX;
    let one_entry = w_columns.len() > 4;
    for (j, name) in w_columns.iter().enumerate().filter(|(_, c)| has(c)) {
        let w: Vec<f64> = trace.columns[name.as_str()].iter().copied().filter(|v| v.is_finite()).collect();
        n_min = n_min.min(w.len());
        let r = autocorrelation(&w, LJUNG_BOX_LAGS);
        let c = PALETTE[j % PALETTE.len()];
        lines.push(line(
            c.to_rgba(),
            2,
            false,
            r.iter().enumerate().map(|(k, r)| ((k + 1) as f64, *r)).collect(),
        ));
        if !one_entry {
            legend.push(entry(format!("component {} of L⁻¹ν", j + 1), Glyph::Line(c)));
        } else if legend.is_empty() {
            legend.push(entry(format!("components 1…{m} of L⁻¹ν, one colour each"), Glyph::Line(c)));
        }
    }
    if n_min != usize::MAX && n_min > 0 {
        let band = Z_975 / (n_min as f64).sqrt();
        let edge = vec![(1.0, band), (LJUNG_BOX_LAGS as f64, band)];
        let low = vec![(1.0, -band), (LJUNG_BOX_LAGS as f64, -band)];
        lines.push(line(grey(120), 2, true, edge));
        lines.push(line(grey(120), 2, true, low));
        legend.push(entry(format!("±1.96/√n = ±{} (white noise, 95%)", format_tick(band)), Glyph::Dashed));
    }
    panels.push(Panel {
        x_desc: "lag [periods]",
        y_desc: "autocorrelation of L⁻¹ν".into(),
        lines,
        legend,
        legend_box: true,
    });
    Some(panels)
}

/// One chart of a figure.
#[derive(Debug)]
struct Panel {
    /// Name of the x axis (`t [s]`, or `lag` for an autocorrelation).
    x_desc: &'static str,
    y_desc: String,
    /// The lines, in drawing order.
    lines: Vec<Line>,
    /// The legend, in display order.
    legend: Vec<LegendEntry>,
    /// Whether the legend is drawn with its room above the data (false: a small multiple after
    /// the first, whose legend the first panel shows).
    legend_box: bool,
}

/// One line of a chart.
#[derive(Debug)]
struct Line {
    colour: RGBAColor,
    width: u32,
    dashed: bool,
    points: Vec<(f64, f64)>,
    /// The run stopped at divergence: a cross marks the line's last point.
    stopped: bool,
}

/// One legend entry.
#[derive(Debug)]
struct LegendEntry {
    label: String,
    glyph: Glyph,
}

/// The sample drawn beside a legend label.
#[derive(Debug, Clone, Copy)]
enum Glyph {
    /// A line in the colour.
    Line(RGBColor),
    /// A bold translucent line with a thin one on it (estimate and truth).
    Pair(RGBColor),
    /// The grey dashed reference.
    Dashed,
    /// Text only.
    None,
}

/// The columns the figures of a `replay` trace read (docs/replay.md).
const REPLAY_COLUMNS: [&str; 9] = ["t", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat", "q1", "q2", "dq1", "dq2"];

/// The most points a line of a `replay` figure has: a longer line is decimated
/// ([`decimate`]), so a figure's size is bounded whatever the log's length.
const MAX_LINE_POINTS: usize = 2000;

/// Reads every `DIR/traces/log{N}_{estimator}.csv` that `replay --traces` wrote and writes,
/// per log N, the state figures of `run` (Figs. 2–5: each estimator's estimate, bold, and the
/// log's true state, thin, where it has one; no reference) into
/// `DIR/figures/log{N}_fig2_q1.svg` … `_fig5_dq2.svg`, every line decimated to at most
/// [`MAX_LINE_POINTS`] points. Returns the paths written.
///
/// # Errors
/// As [`plot_traces`]: a folder or file that cannot be read or written, a file name that is
/// not `log{N}_{estimator}.csv`, or a malformed CSV, named.
pub(crate) fn plot_replay(dir: &Path) -> Result<Vec<PathBuf>> {
    let traces_dir = dir.join("traces");
    let files = trace_csvs(&traces_dir)?;
    let mut groups: BTreeMap<u64, Vec<Trace>> = BTreeMap::new();
    for path in &files {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        let parsed = stem.strip_prefix("log").and_then(|rest| {
            let (n, estimator) = rest.split_once('_')?;
            if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) || estimator.is_empty() {
                return None;
            }
            Some((n.parse::<u64>().ok()?, estimator.to_owned()))
        });
        let Some((log, estimator)) = parsed else {
            return Err(Error::Usage(format!(
                "{}: file name does not match log{{N}}_{{estimator}}.csv",
                path.display()
            )));
        };
        let columns = read_columns(path, &REPLAY_COLUMNS, &OPTIONAL_COLUMNS)?;
        groups.entry(log).or_default().push(Trace { estimator, columns, stop: None, joints: None });
    }
    for traces in groups.values_mut() {
        mark_stops(traces);
    }
    let estimators: BTreeSet<&str> =
        groups.values().flatten().map(|trace| trace.estimator.as_str()).collect();
    let colour_of = |estimator: &str| {
        let index = estimators.iter().position(|e| *e == estimator).unwrap_or(0);
        PALETTE[index % PALETTE.len()]
    };
    let figures_dir = dir.join("figures");
    if !groups.is_empty() {
        fs::create_dir_all(&figures_dir).map_err(|e| Error::io(&figures_dir, e))?;
    }
    let mut written = Vec::new();
    for (log, traces) in &groups {
        let mut traces: Vec<&Trace> = traces.iter().collect();
        traces.sort_by(|a, b| a.estimator.cmp(&b.estimator));
        for figure in FIGURES {
            let FigureKind::State { truth, estimate, y_desc, .. } = figure.kind else { continue };
            let figure =
                Figure { kind: FigureKind::State { truth, estimate, reference: None, y_desc }, ..figure };
            let path = figures_dir.join(format!("log{log}_{}.svg", figure.suffix));
            let title = format!("{} (log{log})", figure.title);
            let mut panels = figure.panels(&traces, &colour_of);
            let no_truth = traces.iter().all(|t| t.points(truth).is_empty());
            for panel in &mut panels {
                for line in &mut panel.lines {
                    line.points = decimate(&line.points, MAX_LINE_POINTS);
                }
                if no_truth && let Some(last) = panel.legend.last_mut() {
                    last.label = format!("estimate {estimate} (the log has no true {truth})");
                }
            }
            let svg = render_svg(&title, &panels, SINGLE_SIZE)
                .map_err(|e| Error::io(&path, io::Error::other(format!("drawing failed: {e}"))))?;
            write_atomically(&path, svg.as_bytes())?;
            written.push(path);
        }
    }
    Ok(written)
}

/// At most `max` (≥ 2) of `points`, in their order: a longer line is cut into
/// ⌈n / (max/2)⌉-point buckets, each giving its lowest and its highest point (in the order they
/// come), so the line keeps its envelope — a spike survives — with a bounded number of points.
fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let max = max.max(2);
    if points.len() <= max {
        return points.to_vec();
    }
    let bucket = points.len().div_ceil(max / 2);
    let mut out = Vec::with_capacity(max);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// Draws `panels` stacked under `title` into an SVG string.
fn render_svg(
    title: &str,
    panels: &[Panel],
    size: (u32, u32),
) -> std::result::Result<String, Box<dyn StdError>> {
    render_grid(title, &[(panels, 1)], size)
}

/// Draws `sections` under `title` into an SVG string, one under the other: each section's
/// panels (row by row) in a grid of its number of columns, the height shared in proportion to
/// the sections' rows. One section of one column is [`render_svg`]'s stack.
fn render_grid(
    title: &str,
    sections: &[(&[Panel], usize)],
    size: (u32, u32),
) -> std::result::Result<String, Box<dyn StdError>> {
    let rows = |(panels, cols): &(&[Panel], usize)| panels.len().div_ceil((*cols).max(1)).max(1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(title, ("sans-serif", 24))?;
        let mut rest = body;
        for (i, section) in sections.iter().enumerate() {
            let (panels, cols) = *section;
            let area = if i + 1 == sections.len() {
                rest.clone()
            } else {
                let height = rest.dim_in_pixel().1;
                let remaining: usize = sections[i..].iter().map(rows).sum();
                let share =
                    u32::try_from(rows(section) * height as usize / remaining.max(1)).unwrap_or(height);
                let (top, bottom) = rest.split_vertically(share);
                rest = bottom;
                top
            };
            let areas = area.split_evenly((rows(section), cols.max(1)));
            for (panel, area) in panels.iter().zip(&areas) {
                draw_panel(area, panel)?;
            }
        }
        root.present()?;
    }
    Ok(svg)
}

/// Draws one panel: axes with labels, the lines, divergence crosses, and a legend; a
/// panel with nothing to draw says so in its middle.
fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    panel: &Panel,
) -> std::result::Result<(), Box<dyn StdError>> {
    // Leave room above the data for the legend (about 19 px per entry).
    let plot_height = f64::from(area.dim_in_pixel().1.saturating_sub(2 * MARGIN + X_LABEL_AREA));
    // (None for a panel without a legend: a small multiple after the first.)
    let legend_height = if panel.legend_box { 14.0 + 19.0 * panel.legend.len() as f64 } else { 0.0 };
    let legend_fraction = (legend_height / plot_height.max(1.0)).min(0.6);
    let (x_range, y_range) = ranges(panel, legend_fraction);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(70)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    chart
        .configure_mesh()
        .x_desc(panel.x_desc)
        .y_desc(panel.y_desc.as_str())
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    // Legend entries first (as empty series), so their order is the legend's.
    for entry in &panel.legend {
        let anno =
            chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?.label(entry.label.as_str());
        match entry.glyph {
            Glyph::Line(colour) => {
                let style = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: 2 };
                anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
            Glyph::Pair(colour) => {
                let bold = ShapeStyle { color: colour.mix(0.55), filled: false, stroke_width: 5 };
                let thin = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: 1 };
                anno.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], bold)
                        + PathElement::new(vec![(0, 0), (20, 0)], thin)
                });
            }
            Glyph::Dashed => {
                let style = ShapeStyle { color: REFERENCE_GREY.to_rgba(), filled: false, stroke_width: 2 };
                anno.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (7, 0)], style)
                        + PathElement::new(vec![(12, 0), (20, 0)], style)
                });
            }
            Glyph::None => {
                anno.legend(|(x, y)| EmptyElement::at((x, y)));
            }
        }
    }
    for line in &panel.lines {
        let style = ShapeStyle { color: line.colour, filled: false, stroke_width: line.width };
        if line.dashed {
            chart.draw_series(DashedLineSeries::new(line.points.iter().copied(), 8, 5, style))?;
        } else {
            chart.draw_series(LineSeries::new(line.points.iter().copied(), style))?;
        }
    }
    // Crosses where runs stopped at divergence, on top of every line.
    for line in panel.lines.iter().filter(|line| line.stopped) {
        if let Some(&end) = line.points.last() {
            let opaque = RGBAColor(line.colour.0, line.colour.1, line.colour.2, 1.0);
            let style = ShapeStyle { color: opaque, filled: false, stroke_width: 2 };
            chart.draw_series(std::iter::once(Cross::new(end, 6, style)))?;
        }
    }
    if panel.lines.iter().all(|line| line.points.is_empty()) {
        let centre = ((x_range.start + x_range.end) / 2.0, (y_range.start + y_range.end) / 2.0);
        let style = TextStyle::from(("sans-serif", 18).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
        let text = if panel.legend.iter().any(|e| e.label.contains("diverged at step")) {
            "no step to draw: the runs diverged at their first step"
        } else {
            "no finite value to draw"
        };
        chart.draw_series(std::iter::once(Text::new(text, centre, style)))?;
    }
    if panel.legend_box {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    Ok(())
}

/// Axis ranges covering every finite point of the panel, with the top
/// `legend_fraction` of the vertical range left free for the legend. Degenerate or
/// empty data get a unit range.
fn ranges(panel: &Panel, legend_fraction: f64) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = panel.lines.iter().flat_map(|line| &line.points);
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (x0, x1) = widen(x0, x1);
    let (y0, y1) = widen(y0, y1);
    let span = y1 - y0;
    let (bottom, top) = (y0 - 0.05 * span, y1 + 0.05 * span);
    let headroom = (top - bottom) * legend_fraction / (1.0 - legend_fraction);
    (x0..x1, bottom..(top + headroom))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{svg_names, temp_dir};
    use super::*;
    use std::fmt::Write as _;

    /// A synthetic trace: `offset` shifts the estimator's trajectory; `position_only`
    /// leaves out `y3`, `y4`; `drop` removes one column; the covariance is NaN.
    fn trace_csv(offset: f64, position_only: bool, drop: Option<&str>) -> String {
        let mut header: Vec<&str> = vec![
            "t", "q1", "q2", "dq1", "dq2", "y1", "y2", "y3", "y4", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat",
            "p11", "p22", "p33", "p44", "q1_d", "q2_d", "u1", "u2", "d1", "d2", "robust", "sigma1", "sigma2",
        ];
        if position_only {
            header.retain(|h| *h != "y3" && *h != "y4");
        }
        header.retain(|h| Some(*h) != drop);
        let mut out = header.join(",");
        out.push('\n');
        for k in 0..200 {
            let t = k as f64 * 0.005;
            let value = |name: &str| -> String {
                let v = match name {
                    "t" => t,
                    "q1" | "y1" => (t + offset).sin(),
                    "q2" | "y2" => (2.0 * t).cos() + offset,
                    "dq1" | "y3" => (t + offset).cos(),
                    "dq2" | "y4" => -2.0 * (2.0 * t).sin(),
                    "q1_hat" => (t + offset).sin() + 0.05 * (40.0 * t).sin(),
                    "q2_hat" => (2.0 * t).cos() + offset + 0.05,
                    "dq1_hat" => (t + offset).cos() - 0.1,
                    "dq2_hat" => -2.0 * (2.0 * t).sin() + 0.1,
                    "p11" | "p22" | "p33" | "p44" => f64::NAN,
                    "q1_d" => t.sin(),
                    "q2_d" => (2.0 * t).cos(),
                    "u1" => 3.0 * (5.0 * t).sin() + offset,
                    "u2" => -(3.0 * t).cos(),
                    "d1" | "d2" => 0.5,
                    "robust" => f64::from(u8::from(k % 7 == 0)),
                    "sigma1" => (-3.0 * t).exp() * (1.0 + offset),
                    "sigma2" => -(-2.0 * t).exp(),
                    other => panic!("unknown column {other}"),
                };
                format!("{v}")
            };
            let row: Vec<String> = header.iter().map(|h| value(h)).collect();
            writeln!(out, "{}", row.join(",")).unwrap();
        }
        out
    }

    fn write_trace(dir: &Path, name: &str, csv: &str) {
        fs::write(dir.join("traces").join(name), csv).unwrap();
    }

    #[test]
    fn six_svgs_per_cell_and_seed() {
        let dir = temp_dir("six");
        write_trace(&dir, "ekf_seed1.csv", &trace_csv(0.0, false, None));
        write_trace(&dir, "arekf_seed1.csv", &trace_csv(0.1, false, None));
        write_trace(&dir, "cell2_ekf_seed1.csv", &trace_csv(0.0, true, None));
        write_trace(&dir, "cell2_arekf_seed1.csv", &trace_csv(0.2, true, None));
        write_trace(&dir, "ekf_seed12.csv", &trace_csv(0.3, false, None));
        fs::write(dir.join("traces").join("notes.txt"), "not a trace").unwrap();

        let written = plot_traces(&dir).unwrap();
        assert_eq!(written.len(), 18);
        let suffixes = ["fig2_q1", "fig3_dq1", "fig4_q2", "fig5_dq2", "fig6_sigma", "fig7_u"];
        for prefix in ["seed1", "seed12", "cell2_seed1"] {
            for suffix in suffixes {
                let path = dir.join("figures").join(format!("{prefix}_{suffix}.svg"));
                assert!(written.contains(&path), "{} not returned", path.display());
                let svg = fs::read_to_string(&path).unwrap();
                assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{prefix}_{suffix}");
                assert!(svg.contains("<polyline") || svg.contains("<path"), "{prefix}_{suffix}");
                assert!(svg.contains("<text"), "{prefix}_{suffix} has no text");
                assert!(svg.contains("ekf"), "{prefix}_{suffix} legend lacks ekf");
                if prefix != "seed12" {
                    assert!(svg.contains("arekf"), "{prefix}_{suffix} legend lacks arekf");
                }
                assert!(svg.contains("t [s]"));
                assert!(!svg.contains("NaN"));
            }
        }
        let fig2 = fs::read_to_string(dir.join("figures/cell2_seed1_fig2_q1.svg")).unwrap();
        assert!(fig2.contains("Fig. 2 – position of the first joint"));
        assert!(fig2.contains("cell2, seed 1"));
        assert!(fig2.contains("reference q1_d"));
        assert!(fig2.contains("bold: estimate q1_hat, thin: true q1"));
        // Runs of equal length: none is marked as diverged.
        assert!(!fig2.contains("diverged"));
        assert!(fig2.contains("q1 [rad]"));
        let fig7 = fs::read_to_string(dir.join("figures/seed1_fig7_u.svg")).unwrap();
        assert!(fig7.contains("u1 [N·m]") && fig7.contains("u2 [N·m]"));
        let fig6 = fs::read_to_string(dir.join("figures/seed1_fig6_sigma.svg")).unwrap();
        assert!(fig6.contains("σ1 [rad/s]") && fig6.contains("σ2 [rad/s]"));
        // No temporary files are left behind.
        assert_eq!(svg_names(&dir).len(), 18);
        fs::remove_dir_all(&dir).unwrap();
    }

    /// `csv` cut to its header and the first `rows` rows.
    fn truncated(csv: &str, rows: usize) -> String {
        csv.lines().take(rows + 1).map(|l| format!("{l}\n")).collect()
    }

    #[test]
    fn a_trace_that_stops_early_is_marked_diverged() {
        let dir = temp_dir("stopped");
        write_trace(&dir, "ekf_seed1.csv", &truncated(&trace_csv(0.0, false, None), 120));
        write_trace(&dir, "arekf_seed1.csv", &trace_csv(0.1, false, None));
        plot_traces(&dir).unwrap();
        for suffix in ["fig2_q1", "fig5_dq2", "fig7_u"] {
            let svg = fs::read_to_string(dir.join(format!("figures/seed1_{suffix}.svg"))).unwrap();
            // Row 120 is at t = 119 × 0.005 s.
            assert!(svg.contains("ekf – diverged after t = 0.595 s"), "{suffix}");
            assert!(!svg.contains("arekf – diverged"), "{suffix}");
            // The cross at the last point: two strokes in ekf's colour (palette index 1).
            // Elsewhere that style is only the legend sample of the two-panel figures.
            let cross = svg.matches(r##"stroke="#D62728" stroke-width="2""##).count();
            let expected = if suffix == "fig7_u" { 2 * (2 + 1) } else { 2 * 2 };
            assert_eq!(cross, expected, "{suffix}: cross markers");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn runs_that_diverged_at_step_one_say_so() {
        let dir = temp_dir("step1");
        let header_only = truncated(&trace_csv(0.0, false, None), 0);
        write_trace(&dir, "ekf_seed2.csv", &header_only);
        write_trace(&dir, "arekf_seed2.csv", &header_only);
        write_trace(&dir, "ekf_seed3.csv", &header_only);
        write_trace(&dir, "arekf_seed3.csv", &trace_csv(0.0, false, None));
        plot_traces(&dir).unwrap();
        let all = fs::read_to_string(dir.join("figures/seed2_fig2_q1.svg")).unwrap();
        assert!(all.contains("no step to draw: the runs diverged at their first step"));
        assert!(all.contains("ekf – diverged at step 1, nothing to draw"));
        assert!(all.contains("arekf – diverged at step 1, nothing to draw"));
        let one = fs::read_to_string(dir.join("figures/seed3_fig6_sigma.svg")).unwrap();
        assert!(one.contains("ekf – diverged at step 1, nothing to draw"));
        assert!(!one.contains("no step to draw") && !one.contains("arekf – diverged"));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn non_finite_values_are_skipped() {
        let dir = temp_dir("nan");
        let csv = trace_csv(0.0, false, None);
        let mut lines: Vec<String> = csv.lines().map(str::to_owned).collect();
        // Replace q1_hat (column 9) in a few rows with NaN, ±inf and an empty field.
        for (row, bad) in [(5, "NaN"), (6, "inf"), (7, "-inf"), (8, "")] {
            let mut fields: Vec<&str> = lines[row].split(',').collect();
            fields[9] = bad;
            lines[row] = fields.join(",");
        }
        write_trace(&dir, "ekf_seed3.csv", &(lines.join("\n") + "\n"));
        let written = plot_traces(&dir).unwrap();
        assert_eq!(written.len(), 6);
        for path in written {
            let svg = fs::read_to_string(&path).unwrap();
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{}", path.display());
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_column_is_an_error_naming_it() {
        let dir = temp_dir("missing");
        write_trace(&dir, "ekf_seed1.csv", &trace_csv(0.0, false, None));
        write_trace(&dir, "arekf_seed1.csv", &trace_csv(0.0, false, Some("sigma2")));
        let err = plot_traces(&dir).unwrap_err();
        let message = err.to_string();
        assert!(matches!(err, Error::Usage(_)), "{message}");
        assert!(message.contains("`sigma2`"), "{message}");
        assert!(message.contains("arekf_seed1.csv"), "{message}");
        assert!(!message.contains('\n'));
        // Everything is checked before anything is drawn: no figure at all.
        assert!(svg_names(&dir).is_empty(), "{:?}", svg_names(&dir));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_number_is_an_error_naming_file_and_column() {
        let dir = temp_dir("badnum");
        let csv = trace_csv(0.0, true, None).replacen("\n0.005,", "\n0.005x,", 1);
        write_trace(&dir, "cell1_ekf_seed4.csv", &csv);
        let message = plot_traces(&dir).unwrap_err().to_string();
        assert!(message.contains("cell1_ekf_seed4.csv"), "{message}");
        assert!(message.contains("`t`") && message.contains("0.005x"), "{message}");
        assert!(message.contains("line 3"), "{message}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ragged_row_is_an_error() {
        let dir = temp_dir("ragged");
        let csv = trace_csv(0.0, false, None) + "1.0,2.0\n";
        write_trace(&dir, "ekf_seed1.csv", &csv);
        let message = plot_traces(&dir).unwrap_err().to_string();
        assert!(message.contains("ekf_seed1.csv"), "{message}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn no_traces_or_no_folder_is_an_error() {
        let dir = temp_dir("empty");
        let err = plot_traces(&dir).unwrap_err();
        assert!(matches!(err, Error::Usage(_)));
        assert!(err.to_string().contains("no trace CSVs"), "{err}");

        fs::remove_dir_all(dir.join("traces")).unwrap();
        let err = plot_traces(&dir).unwrap_err();
        assert!(matches!(err, Error::Io { .. }), "{err}");
        assert!(err.to_string().contains("traces"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn badly_named_trace_is_an_error() {
        let dir = temp_dir("badname");
        write_trace(&dir, "ekf.csv", &trace_csv(0.0, false, None));
        let message = plot_traces(&dir).unwrap_err().to_string();
        assert!(message.contains("ekf.csv") && message.contains("_seed"), "{message}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn trace_names_parse() {
        let name = parse_trace_name("ekf_seed7").unwrap();
        assert_eq!(name.estimator, "ekf");
        assert_eq!((name.key.cell, name.key.prefix.as_str(), name.key.seed_number), (None, "", 7));
        let name = parse_trace_name("cell12_arekf_seed0").unwrap();
        assert_eq!(name.estimator, "arekf");
        assert_eq!(name.key.cell, Some(12));
        assert_eq!(name.key.prefix, "cell12_");
        assert_eq!(name.key.seed, "0");
        let name = parse_trace_name("cell3_ekf_joseph_seed42").unwrap();
        assert_eq!(name.estimator, "ekf_joseph");
        // Not a cell prefix: the whole head is the estimator name.
        assert_eq!(parse_trace_name("cellular_seed1").unwrap().estimator, "cellular");
        for bad in ["ekf", "ekf_seed", "ekf_seedx", "_seed1", "cell2__seed1"] {
            assert!(parse_trace_name(bad).is_none(), "{bad}");
        }
    }

    /// A `replay` trace of `rows` rows (t = k·1 ms, a sine estimate, the truth beside it).
    fn replay_trace_csv(rows: usize) -> String {
        let mut s =
            String::from("t,q1_hat,q2_hat,dq1_hat,dq2_hat,p11,p22,p33,p44,nis,robust,q1,q2,dq1,dq2\n");
        for k in 1..=rows {
            let t = k as f64 * 1e-3;
            let (a, b) = ((t * 3.0).sin(), (t * 2.0).cos());
            let _ = writeln!(
                s,
                "{t},{a},{b},{},{},1e-4,1e-4,1e-3,1e-3,0.9,0,{},{},{},{}",
                3.0 * b,
                -2.0 * a,
                a + 0.01,
                b,
                3.0 * b,
                -2.0 * a
            );
        }
        s
    }

    /// The points of every `<polyline>` of an SVG.
    fn polyline_points(svg: &str) -> Vec<usize> {
        svg.split("<polyline")
            .skip(1)
            .map(|p| {
                let points = p.split("points=\"").nth(1).and_then(|r| r.split('"').next()).unwrap_or("");
                points.split_whitespace().count()
            })
            .collect()
    }

    /// A figure of a 10⁵-row log is bounded: each line at most [`MAX_LINE_POINTS`] points,
    /// the file no larger than a figure of a log a tenth as long allows (within 10 %), where
    /// the same lines undecimated would be 10⁵ points each.
    #[test]
    fn a_long_log_figure_has_a_bounded_size() {
        let size_of = |rows: usize| {
            let dir = temp_dir(&format!("replay-{rows}"));
            fs::write(dir.join("traces/log0_ekf.csv"), replay_trace_csv(rows)).unwrap();
            fs::write(dir.join("traces/log0_arekf.csv"), replay_trace_csv(rows)).unwrap();
            let written = plot_replay(&dir).unwrap();
            assert_eq!(svg_names(&dir).len(), 4, "{rows} rows: {written:?}");
            let svg = fs::read_to_string(dir.join("figures/log0_fig2_q1.svg")).unwrap();
            let lines = polyline_points(&svg);
            assert!(lines.len() >= 4, "{rows} rows: {} polylines", lines.len());
            assert!(lines.iter().all(|&n| n <= MAX_LINE_POINTS), "{rows} rows: {lines:?}");
            let _ = fs::remove_dir_all(&dir);
            (svg.len(), lines.into_iter().max().unwrap_or(0))
        };
        let (short, short_points) = size_of(10_000);
        let (long, long_points) = size_of(100_000);
        assert!(short_points > MAX_LINE_POINTS / 2, "the 10⁴-row line has only {short_points} points");
        assert!(long_points <= MAX_LINE_POINTS, "{long_points}");
        assert!(long as f64 <= 1.1 * short as f64, "10⁵ rows: {long} bytes, 10⁴ rows: {short} bytes");
        assert!(long < 400_000, "10⁵ rows: {long} bytes");
    }

    /// Decimation keeps a line's envelope: a one-sample spike in a long flat line survives,
    /// and the points stay in time order.
    #[test]
    fn decimation_keeps_a_spike_and_the_order() {
        let mut points: Vec<(f64, f64)> = (0..50_000).map(|k| (k as f64, 0.0)).collect();
        points[31_337].1 = 5.0;
        let d = decimate(&points, 1000);
        assert!(d.len() <= 1000, "{}", d.len());
        assert!(d.contains(&(31_337.0, 5.0)), "the spike was lost");
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "out of order");
        assert_eq!(decimate(&points[..10], 1000), points[..10].to_vec());
    }
}
