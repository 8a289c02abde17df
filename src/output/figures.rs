//! SVG figures in the style of the paper's Figs. 2–7, drawn from the per-run trace CSVs
//! that `run --traces` writes into `DIR/traces/` ([`plot_traces`]), and figures of one
//! metric over a sweep's grid, drawn from its aggregated rows ([`plot_grid`]).
//!
//! Traces are grouped by (cell prefix, seed): every estimator of one seed sees the same
//! noise, so one figure compares all estimators of that seed. Under feedback the true
//! trajectories of the estimators differ, so the state figures draw the truth of each
//! estimator (thin line) next to its estimate (bold, translucent band), one colour per
//! estimator.
//!
//! Text is written as SVG `<text>` elements in the generic `sans-serif` family; the
//! viewer renders it with its own fonts. No font file and no system font library is
//! needed at build or run time (plotters is built without its `ttf` feature; its
//! built-in size estimate lays the labels out).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::error::Error as StdError;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::aggregate::{AggregateRow, Stats};
use crate::runner::Plan;
use crate::{Error, Result};

/// Columns the figures read from a trace CSV (located by header name; other columns,
/// such as `y1…y4`, `p11…p44`, `d1`, `d2` and `robust`, are ignored).
const REQUIRED_COLUMNS: [&str; 15] = [
    "t", "q1", "q2", "dq1", "dq2", "q1_hat", "q2_hat", "dq1_hat", "dq2_hat", "q1_d", "q2_d", "u1", "u2",
    "sigma1", "sigma2",
];

/// One colour per estimator (the "tab10" palette), assigned in sorted name order over
/// all traces so an estimator keeps its colour across groups.
const PALETTE: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Margin around each chart, in SVG pixels.
const MARGIN: u32 = 12;
/// Height of the area below a chart for tick labels and `t [s]`, in SVG pixels.
const X_LABEL_AREA: u32 = 45;

/// Colour of the reference trajectory.
const REFERENCE_GREY: RGBColor = RGBColor(120, 120, 120);

/// Size of a single-panel figure (Figs. 2–5), in SVG pixels.
const SINGLE_SIZE: (u32, u32) = (900, 560);
/// Size of a two-panel figure (Figs. 6–7), in SVG pixels.
const DOUBLE_SIZE: (u32, u32) = (900, 820);

/// Reads every `DIR/traces/*.csv`, groups the traces by (cell prefix, seed) from the
/// file name `{prefix}{estimator}_seed{seed}.csv` (the prefix is empty or `cell{N}_`),
/// and writes six SVGs per group into `DIR/figures/`:
/// `{prefix}seed{seed}_fig2_q1.svg`, `_fig3_dq1.svg`, `_fig4_q2.svg`, `_fig5_dq2.svg`,
/// `_fig6_sigma.svg` and `_fig7_u.svg`. Returns the paths written, group by group.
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
pub fn plot_traces(dir: &Path) -> Result<Vec<PathBuf>> {
    let traces_dir = dir.join("traces");
    let mut files = Vec::new();
    for entry in fs::read_dir(&traces_dir).map_err(|e| Error::io(&traces_dir, e))? {
        let path = entry.map_err(|e| Error::io(&traces_dir, e))?.path();
        if path.extension().is_some_and(|ext| ext == "csv") && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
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
        let columns = read_trace(path)?;
        groups.entry(name.key).or_default().push(Trace { estimator: name.estimator, columns });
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

/// One run's trace: the estimator's name and the required columns.
#[derive(Debug)]
struct Trace {
    estimator: String,
    columns: HashMap<&'static str, Vec<f64>>,
}

impl Trace {
    /// The finite `(t, column)` points.
    fn points(&self, column: &str) -> Vec<(f64, f64)> {
        let t = &self.columns["t"];
        let v = &self.columns[column];
        t.iter().zip(v).filter(|(t, v)| t.is_finite() && v.is_finite()).map(|(t, v)| (*t, *v)).collect()
    }
}

/// Reads the [`REQUIRED_COLUMNS`] of one trace CSV, by header name.
fn read_trace(path: &Path) -> Result<HashMap<&'static str, Vec<f64>>> {
    let malformed = |message: String| Error::Usage(format!("{}: {message}", path.display()));
    let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
    let headers = reader.headers().map_err(|e| malformed(format!("bad CSV header: {e}")))?.clone();
    let mut indices = Vec::with_capacity(REQUIRED_COLUMNS.len());
    for name in REQUIRED_COLUMNS {
        let index = headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| malformed(format!("missing column `{name}`")))?;
        indices.push((name, index));
    }
    let mut columns: HashMap<&'static str, Vec<f64>> =
        REQUIRED_COLUMNS.iter().map(|name| (*name, Vec::new())).collect();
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
            columns.get_mut(name).expect("column map holds every required column").push(value);
        }
    }
    Ok(columns)
}

/// Writes `bytes` to `path` with the crate's one atomic writer.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    super::write_atomically(path, bytes)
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
    fn panels(&self, traces: &[&Trace], colour_of: &dyn Fn(&str) -> RGBColor) -> Vec<Panel> {
        match self.kind {
            FigureKind::State { truth, estimate, reference, y_desc } => {
                let mut lines = Vec::new();
                // Bold translucent estimates first, thin truths on top, so both stay visible.
                for trace in traces {
                    lines.push(Line {
                        label: format!("{} estimate {estimate}", trace.estimator),
                        colour: colour_of(&trace.estimator).mix(0.55),
                        width: 3,
                        dashed: false,
                        points: trace.points(estimate),
                    });
                }
                for trace in traces {
                    lines.push(Line {
                        label: format!("{} true {truth}", trace.estimator),
                        colour: colour_of(&trace.estimator).to_rgba(),
                        width: 1,
                        dashed: false,
                        points: trace.points(truth),
                    });
                }
                if let (Some(reference), Some(first)) = (reference, traces.first()) {
                    lines.push(Line {
                        label: format!("reference {reference}"),
                        colour: REFERENCE_GREY.to_rgba(),
                        width: 2,
                        dashed: true,
                        points: first.points(reference),
                    });
                }
                vec![Panel { y_desc: y_desc.to_owned(), lines }]
            }
            FigureKind::Pair { columns, y_descs } => columns
                .iter()
                .zip(y_descs)
                .map(|(column, y_desc)| Panel {
                    y_desc: y_desc.to_owned(),
                    lines: traces
                        .iter()
                        .map(|trace| Line {
                            label: trace.estimator.clone(),
                            colour: colour_of(&trace.estimator).to_rgba(),
                            width: 2,
                            dashed: false,
                            points: trace.points(column),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

/// One chart of a figure.
#[derive(Debug)]
struct Panel {
    y_desc: String,
    lines: Vec<Line>,
}

/// One labelled line of a chart.
#[derive(Debug)]
struct Line {
    label: String,
    colour: RGBAColor,
    width: u32,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

/// Draws `panels` stacked under `title` into an SVG string.
fn render_svg(
    title: &str,
    panels: &[Panel],
    size: (u32, u32),
) -> std::result::Result<String, Box<dyn StdError>> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(title, ("sans-serif", 24))?;
        let areas = body.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(&areas) {
            draw_panel(area, panel)?;
        }
        root.present()?;
    }
    Ok(svg)
}

/// Draws one panel: axes with labels, the lines, and a legend.
fn draw_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    panel: &Panel,
) -> std::result::Result<(), Box<dyn StdError>> {
    // Leave room above the data for the legend (about 19 px per entry).
    let plot_height = f64::from(area.dim_in_pixel().1.saturating_sub(2 * MARGIN + X_LABEL_AREA));
    let legend_height = 14.0 + 19.0 * panel.lines.len() as f64;
    let legend_fraction = (legend_height / plot_height.max(1.0)).min(0.6);
    let (x_range, y_range) = ranges(panel, legend_fraction);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(70)
        .build_cartesian_2d(x_range, y_range)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.y_desc.as_str())
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    for line in &panel.lines {
        let style = ShapeStyle { color: line.colour, filled: false, stroke_width: line.width };
        let legend_style = style;
        if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(line.points.iter().copied(), 8, 5, style))?
                .label(line.label.as_str())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (7, 0)], legend_style)
                        + PathElement::new(vec![(12, 0), (20, 0)], legend_style)
                });
        } else {
            chart
                .draw_series(LineSeries::new(line.points.iter().copied(), style))?
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_style));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(("sans-serif", 14))
        .draw()?;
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
    let widen = |lo: f64, hi: f64| {
        if !(lo.is_finite() && hi.is_finite()) {
            (0.0, 1.0)
        } else if hi - lo > f64::EPSILON * hi.abs().max(lo.abs()).max(1.0) {
            (lo, hi)
        } else {
            let pad = 0.1 * lo.abs().max(1.0);
            (lo - pad, hi + pad)
        }
    };
    let (x0, x1) = widen(x0, x1);
    let (y0, y1) = widen(y0, y1);
    let span = y1 - y0;
    let (bottom, top) = (y0 - 0.05 * span, y1 + 0.05 * span);
    let headroom = (top - bottom) * legend_fraction / (1.0 - legend_fraction);
    (x0..x1, bottom..(top + headroom))
}

/// Size of a line figure over the grid, in SVG pixels.
const GRID_LINE_SIZE: (u32, u32) = (900, 560);
/// Size of a heatmap over a two-axis grid, in SVG pixels.
const HEATMAP_SIZE: (u32, u32) = (900, 640);
/// Width of the colour bar strip right of a heatmap, in SVG pixels.
const COLOUR_BAR_WIDTH: u32 = 130;
/// Width of the area left of a chart for tick labels and the axis name, in SVG pixels.
const Y_LABEL_AREA: u32 = 80;
/// Fill of a heatmap cell without a finite mean.
const MISSING_GREY: RGBColor = RGBColor(200, 200, 200);
/// Anchors of the viridis colour map, evenly spaced from low to high.
const VIRIDIS: [RGBColor; 5] = [
    RGBColor(68, 1, 84),
    RGBColor(59, 82, 139),
    RGBColor(33, 145, 140),
    RGBColor(94, 201, 98),
    RGBColor(253, 231, 37),
];

/// Writes figures of `metric` over the grid of `plan`, from the aggregated `rows` of a
/// sweep, into `DIR/figures/`, and returns the paths written.
///
/// - **One grid axis**: `grid_{metric}.svg`, the metric's mean over the axis values,
///   one line per estimator with markers and 95% CI error bars. If every axis value
///   parses as a finite number the x axis is numeric (ticks at the values, labelled
///   with the values as typed); otherwise the values are evenly spaced categories
///   labelled with their strings. With several estimators the markers and error bars
///   are offset slightly sideways so they do not hide each other.
/// - **Two grid axes**: one heatmap per estimator, `grid_{metric}_{estimator}.svg`,
///   with the second axis across, the first axis up, the mean as colour (viridis,
///   with a colour bar; one scale shared by all estimators' heatmaps, from the lowest
///   to the highest finite mean) and written in each cell, together with the CI
///   half-width and the divergence rate when it is above zero. Cells without a finite
///   mean are grey and marked `n/a`.
/// - **Three or more axes**: one line figure over the first axis (as for one axis) per
///   combination of the other axes' values, `grid_{metric}_{i}.svg`, where `i` counts
///   the combinations in grid order (last axis fastest) from 0; the title names the
///   fixed values.
/// - **No grid axis** (a plain run): nothing to draw, `Ok(vec![])`.
///
/// In the line figures, a point whose divergence rate is above zero is annotated
/// `div N%` in the estimator's colour; a point without a finite mean is left out of the
/// line (and marked `n/a` at the bottom if runs diverged there). A missing row counts
/// as a non-finite mean. Estimators keep the colours of [`plot_traces`] (sorted name
/// order).
///
/// All figures are drawn before any is written; each is written to a temporary name
/// and renamed into place.
///
/// # Errors
/// [`Error::Usage`] if the plan's cells do not match its grid; [`Error::Io`] if
/// `DIR/figures/` or a figure cannot be written or drawing fails.
pub fn plot_grid(dir: &Path, plan: &Plan, rows: &[AggregateRow], metric: &str) -> Result<Vec<PathBuf>> {
    let grid = &plan.grid;
    if grid.axes.is_empty() {
        return Ok(Vec::new());
    }
    if plan.cells.len() != grid.len() {
        return Err(Error::Usage(format!(
            "grid figures: the plan has {} cells but its grid has {}",
            plan.cells.len(),
            grid.len()
        )));
    }
    let table = StatsTable::new(rows);
    let mut sorted: Vec<&str> = plan.estimators.iter().map(String::as_str).collect();
    sorted.sort_unstable();
    sorted.dedup();
    let colour_of = |estimator: &str| {
        let index = sorted.iter().position(|e| *e == estimator).unwrap_or(0);
        PALETTE[index % PALETTE.len()]
    };
    let seeds = plan.seeds.len();
    let figures_dir = dir.join("figures");
    let metric_file = file_safe(metric);
    let mut figures: Vec<(PathBuf, String)> = Vec::new();

    if let [rows_axis, columns_axis] = grid.axes.as_slice() {
        let columns = columns_axis.values.len();
        // One colour scale for all estimators, so their heatmaps compare at a glance.
        let (lo, hi) = (0..plan.cells.len())
            .flat_map(|cell| plan.estimators.iter().map(move |e| (cell, e)))
            .map(|(cell, e)| table.point(cell, e, metric).mean)
            .filter(|m| m.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| (lo.min(m), hi.max(m)));
        let scale = widen(lo, hi);
        for estimator in &plan.estimators {
            let path = figures_dir.join(format!("grid_{metric_file}_{}.svg", file_safe(estimator)));
            let cells = (0..rows_axis.values.len())
                .map(|r| (0..columns).map(|c| table.point(r * columns + c, estimator, metric)).collect())
                .collect();
            let heatmap = Heatmap {
                title: format!(
                    "{metric} of {estimator} – mean over {seeds} seed{} (scenario {})",
                    plural(seeds),
                    plan.scenario_name
                ),
                metric: metric.to_owned(),
                x_desc: columns_axis.key.clone(),
                y_desc: rows_axis.key.clone(),
                x_labels: columns_axis.values.clone(),
                y_labels: rows_axis.values.clone(),
                cells,
                scale,
            };
            let svg = render_heatmap(&heatmap).map_err(|e| drawing_error(&path, &*e))?;
            figures.push((path, svg));
        }
    } else {
        let axis = &grid.axes[0];
        let combinations: usize = grid.axes[1..].iter().map(|a| a.values.len()).product();
        let positions = axis_positions(&axis.values);
        let numeric = positions.is_some();
        let positions = positions.unwrap_or_else(|| (0..axis.values.len()).map(|i| i as f64).collect());
        let mut ticks: Vec<(f64, String)> =
            positions.iter().copied().zip(axis.values.iter().cloned()).collect();
        ticks.sort_by(|a, b| a.0.total_cmp(&b.0));
        for combination in 0..combinations {
            let (file_name, fixed) = if grid.axes.len() == 1 {
                (format!("grid_{metric_file}.svg"), String::new())
            } else {
                // Cell `combination` has the first axis at its first value and the other
                // axes at this combination's values.
                let fixed: Vec<String> =
                    grid.cell(combination)[1..].iter().map(|(k, v)| format!("{k}={v}")).collect();
                (format!("grid_{metric_file}_{combination}.svg"), format!(", {}", fixed.join(", ")))
            };
            let path = figures_dir.join(file_name);
            let series = plan
                .estimators
                .iter()
                .map(|estimator| {
                    let mut points: Vec<GridPoint> = positions
                        .iter()
                        .enumerate()
                        .map(|(i, &x)| GridPoint {
                            x,
                            ..table.point(i * combinations + combination, estimator, metric)
                        })
                        .collect();
                    points.sort_by(|a, b| a.x.total_cmp(&b.x));
                    GridSeries { label: estimator.clone(), colour: colour_of(estimator), points }
                })
                .collect();
            let lines = GridLines {
                title: format!(
                    "{metric} over {}{fixed} – mean ± 95% CI, {seeds} seed{} ({})",
                    axis.key,
                    plural(seeds),
                    plan.scenario_name
                ),
                x_desc: axis.key.clone(),
                y_desc: metric.to_owned(),
                ticks: ticks.clone(),
                numeric,
                series,
            };
            let svg = render_grid_lines(&lines).map_err(|e| drawing_error(&path, &*e))?;
            figures.push((path, svg));
        }
    }

    fs::create_dir_all(&figures_dir).map_err(|e| Error::io(&figures_dir, e))?;
    let mut written = Vec::with_capacity(figures.len());
    for (path, svg) in figures {
        write_atomically(&path, svg.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// `s` with every character other than ASCII letters, digits, `-`, `_` and `.` replaced
/// by `_`, for use in a file name.
fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect()
}

/// `"s"` unless `n` is 1.
fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// The error for a figure that could not be drawn.
fn drawing_error(path: &Path, e: &dyn StdError) -> Error {
    Error::io(path, io::Error::other(format!("drawing failed: {e}")))
}

/// The axis values as numbers, if every one parses as a finite `f64`.
fn axis_positions(values: &[String]) -> Option<Vec<f64>> {
    values.iter().map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite())).collect()
}

/// Aggregated statistics looked up by (cell, estimator, metric).
#[derive(Debug)]
struct StatsTable<'a> {
    stats: HashMap<(usize, &'a str, &'a str), &'a Stats>,
}

impl<'a> StatsTable<'a> {
    fn new(rows: &'a [AggregateRow]) -> Self {
        let stats = rows.iter().map(|r| ((r.cell, r.estimator.as_str(), r.metric), &r.stats)).collect();
        Self { stats }
    }

    /// Mean and CI of `metric` and the divergence rate of one (cell, estimator), with
    /// `x` zero; NaN for whatever is missing.
    fn point(&self, cell: usize, estimator: &str, metric: &str) -> GridPoint {
        let (mean, ci95) =
            self.get(cell, estimator, metric).map_or((f64::NAN, f64::NAN), |s| (s.mean, s.ci95));
        let diverged = self.get(cell, estimator, "diverged").map_or(f64::NAN, |s| s.mean);
        GridPoint { x: 0.0, mean, ci95, diverged }
    }

    /// The statistics of one (cell, estimator, metric), if there is a row for it.
    fn get(&self, cell: usize, estimator: &str, metric: &str) -> Option<Stats> {
        self.stats.get(&(cell, estimator, metric)).map(|s| **s)
    }
}

/// One point of a metric over the grid.
#[derive(Debug, Clone, Copy)]
struct GridPoint {
    /// Position on the x axis (a heatmap leaves it zero).
    x: f64,
    /// Mean over seeds (NaN if none is finite or the row is missing).
    mean: f64,
    /// Half-width of the 95% CI (NaN with fewer than two finite values).
    ci95: f64,
    /// Divergence rate, 0–1 (NaN if unknown).
    diverged: f64,
}

impl GridPoint {
    /// The CI half-width if it is finite and the mean is too.
    fn ci(&self) -> Option<f64> {
        (self.mean.is_finite() && self.ci95.is_finite()).then_some(self.ci95.abs())
    }

    /// The divergence rate if it is above zero.
    fn diverged(&self) -> Option<f64> {
        (self.diverged > 0.0).then_some(self.diverged)
    }
}

/// A line figure of a metric over one grid axis.
#[derive(Debug)]
struct GridLines {
    title: String,
    x_desc: String,
    y_desc: String,
    /// Tick positions and labels, sorted by position.
    ticks: Vec<(f64, String)>,
    /// Whether the positions are the axis values (else category indices).
    numeric: bool,
    series: Vec<GridSeries>,
}

/// One estimator's line over a grid axis.
#[derive(Debug)]
struct GridSeries {
    label: String,
    colour: RGBColor,
    /// Sorted by `x`.
    points: Vec<GridPoint>,
}

/// A heatmap of one estimator's metric over a two-axis grid.
#[derive(Debug)]
struct Heatmap {
    title: String,
    metric: String,
    x_desc: String,
    y_desc: String,
    x_labels: Vec<String>,
    y_labels: Vec<String>,
    /// `cells[row][column]`, row = index on the first axis, column = on the second.
    cells: Vec<Vec<GridPoint>>,
    /// The means at the two ends of the colour scale (low < high).
    scale: (f64, f64),
}

/// A linear `f64` axis with ticks exactly at the given positions (plotters'
/// `WithKeyPoints` does not take a label formatter on an `f64` axis).
#[derive(Debug, Clone)]
struct TickedAxis {
    range: std::ops::Range<f64>,
    ticks: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        RangedCoordf64::from(self.range.clone()).map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        // Bold lines (and labels) at the ticks, no light lines.
        if hint.weight().allow_light_points() { Vec::new() } else { self.ticks.clone() }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.clone()
    }
}

/// A number for a label: four significant digits, scientific notation when very large
/// or very small, `n/a` when not finite.
fn format_value(v: f64) -> String {
    format_significant(v, 4)
}

/// `v` to `digits` significant digits (scientific notation outside 1e-3–1e5), `n/a`
/// when not finite.
fn format_significant(v: f64, digits: i32) -> String {
    if !v.is_finite() {
        return "n/a".to_owned();
    }
    let magnitude = v.abs();
    if magnitude == 0.0 {
        "0".to_owned()
    } else if !(1e-3..1e5).contains(&magnitude) {
        let decimals = (digits - 1).max(0) as usize;
        format!("{v:.decimals$e}")
    } else {
        let decimals = (digits - 1 - magnitude.log10().floor() as i32).clamp(0, 8) as usize;
        format!("{v:.decimals$}")
    }
}

/// A tick label: like [`format_value`], without trailing zeros (`0.15`, not `0.1500`).
fn format_tick(v: f64) -> String {
    let text = format_value(v);
    if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

/// `lo..hi` itself if it has a usable width, else a small range around it; `0..1` if
/// either end is not finite.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo > f64::EPSILON * hi.abs().max(lo.abs()).max(1.0) {
        (lo, hi)
    } else {
        let pad = 0.1 * lo.abs().max(1.0);
        (lo - pad, hi + pad)
    }
}

/// The ticks to label, from those sorted by position: a tick is dropped when its label
/// would run into the previous label's (about 8 px per character at 14 px).
fn thin_ticks(ticks: &[(f64, String)], range: &std::ops::Range<f64>, plot_width: f64) -> Vec<f64> {
    let scale = plot_width / (range.end - range.start);
    let mut kept: Vec<(f64, usize)> = Vec::new();
    for (x, label) in ticks {
        let width = label.chars().count();
        let fits = kept
            .last()
            .is_none_or(|&(last, last_width)| (x - last) * scale >= 4.0 * (width + last_width) as f64 + 10.0);
        if fits {
            kept.push((*x, width));
        }
    }
    kept.into_iter().map(|(x, _)| x).collect()
}

/// The label of the tick nearest to `v`.
fn tick_label(ticks: &[(f64, String)], v: f64) -> String {
    ticks
        .iter()
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map(|(_, label)| label.clone())
        .unwrap_or_default()
}

/// Draws a line figure over one grid axis into an SVG string.
fn render_grid_lines(fig: &GridLines) -> std::result::Result<String, Box<dyn StdError>> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, GRID_LINE_SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(&fig.title, ("sans-serif", title_font(&fig.title)))?;
        let (width, height) = body.dim_in_pixel();
        let plot_width = f64::from(width.saturating_sub(2 * MARGIN + Y_LABEL_AREA)).max(1.0);
        let plot_height = f64::from(height.saturating_sub(2 * MARGIN + X_LABEL_AREA)).max(1.0);

        let (lo, hi) = match (fig.ticks.first(), fig.ticks.last()) {
            (Some(first), Some(last)) => (first.0, last.0),
            _ => (0.0, 0.0),
        };
        let x_range = if fig.numeric {
            let (lo, hi) = widen(lo, hi);
            let pad = 0.06 * (hi - lo);
            (lo - pad)..(hi + pad)
        } else {
            (lo - 0.5)..(hi + 0.5)
        };
        // Sideways offset of each estimator's markers, so error bars do not overlap.
        let count = fig.series.len();
        let step = if fig.numeric { 0.012 * (x_range.end - x_range.start) } else { 0.08 };
        let offset = |k: usize| (k as f64 - (count as f64 - 1.0) / 2.0) * step;

        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for point in fig.series.iter().flat_map(|s| &s.points) {
            if point.mean.is_finite() {
                let ci = point.ci().unwrap_or(0.0);
                y0 = y0.min(point.mean - ci);
                y1 = y1.max(point.mean + ci);
            }
        }
        let (y0, y1) = widen(y0, y1);
        // Room above the data for the legend (about 19 px per entry) and the
        // divergence notes, below it for `n/a` notes.
        let legend_fraction = ((14.0 + 19.0 * count as f64 + 18.0) / plot_height).min(0.6);
        let span = y1 - y0;
        let (bottom, top) = (y0 - 0.08 * span, y1 + 0.05 * span);
        let headroom = (top - bottom) * legend_fraction / (1.0 - legend_fraction);
        let y_range = bottom..(top + headroom);

        let key_points = thin_ticks(&fig.ticks, &x_range, plot_width);
        let x_label = |v: &f64| tick_label(&fig.ticks, *v);
        let mut chart = ChartBuilder::on(&body)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(TickedAxis { range: x_range, ticks: key_points }, y_range.clone())?;
        chart
            .configure_mesh()
            .x_desc(fig.x_desc.as_str())
            .y_desc(fig.y_desc.as_str())
            .x_label_formatter(&x_label)
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;

        for (k, series) in fig.series.iter().enumerate() {
            let dx = offset(k);
            let colour = series.colour;
            let line_style = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: 2 };
            let bar_style = ShapeStyle { color: colour.mix(0.8), filled: false, stroke_width: 2 };
            let marker_style = colour.filled();
            let at = |p: &GridPoint| (p.x + dx, p.mean);

            // Error bars with caps.
            let bars = series.points.iter().filter_map(|p| Some((at(p), p.ci()?)));
            chart.draw_series(
                bars.clone().map(|((x, y), ci)| PathElement::new(vec![(x, y - ci), (x, y + ci)], bar_style)),
            )?;
            chart.draw_series(bars.flat_map(|((x, y), ci)| {
                [y - ci, y + ci].map(|end| {
                    EmptyElement::at((x, end)) + PathElement::new(vec![(-5, 0), (5, 0)], bar_style)
                })
            }))?;

            // The line, broken where the mean is not finite; the first piece carries
            // the legend entry (an empty one if there is no finite point at all).
            let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for p in &series.points {
                if p.mean.is_finite() {
                    if let Some(piece) = pieces.last_mut() {
                        piece.push(at(p));
                    }
                } else if pieces.last().is_some_and(|piece| !piece.is_empty()) {
                    pieces.push(Vec::new());
                }
            }
            for (i, piece) in pieces.into_iter().enumerate() {
                let drawn = chart.draw_series(LineSeries::new(piece, line_style))?;
                if i == 0 {
                    drawn.label(series.label.as_str()).legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (20, 0)], line_style)
                            + Circle::new((10, 0), 4, marker_style)
                    });
                }
            }
            chart.draw_series(
                series
                    .points
                    .iter()
                    .filter(|p| p.mean.is_finite())
                    .map(|p| Circle::new(at(p), 4, marker_style)),
            )?;

            // Divergence notes above the error bar; `n/a` at the bottom for a point
            // without a finite mean.
            let note_style = TextStyle::from(("sans-serif", 12).into_font())
                .color(&colour)
                .pos(Pos::new(HPos::Center, VPos::Bottom));
            chart.draw_series(series.points.iter().filter_map(|p| {
                let diverged = p.diverged();
                let (x, y, text) = if p.mean.is_finite() {
                    let rate = diverged?;
                    (p.x + dx, p.mean + p.ci().unwrap_or(0.0), format!("div {:.0}%", 100.0 * rate))
                } else {
                    let text = match diverged {
                        Some(rate) => format!("n/a, div {:.0}%", 100.0 * rate),
                        None => "n/a".to_owned(),
                    };
                    (p.x + dx, y_range.start, text)
                };
                let lift = if p.mean.is_finite() { -6 } else { -4 - 14 * k as i32 };
                Some(EmptyElement::at((x, y)) + Text::new(text, (0, lift), note_style.clone()))
            }))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 14))
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}

/// Font size of a grid figure's title: 20 px, smaller for a long title so that it fits.
fn title_font(title: &str) -> f64 {
    let length = title.chars().count().max(1) as f64;
    (20.0 * 84.0 / length).clamp(11.0, 20.0)
}

/// The viridis colour of `t` in 0–1 (clamped).
fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let scaled = t * (VIRIDIS.len() - 1) as f64;
    let i = (scaled.floor() as usize).min(VIRIDIS.len() - 2);
    let f = scaled - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + f * (f64::from(y) - f64::from(x))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white, whichever reads better on `fill`.
fn text_colour_on(fill: RGBColor) -> RGBColor {
    let luminance = 0.299 * f64::from(fill.0) + 0.587 * f64::from(fill.1) + 0.114 * f64::from(fill.2);
    if luminance > 140.0 { BLACK } else { WHITE }
}

/// Draws a heatmap with its colour bar into an SVG string.
fn render_heatmap(map: &Heatmap) -> std::result::Result<String, Box<dyn StdError>> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, HEATMAP_SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(&map.title, ("sans-serif", title_font(&map.title)))?;
        let (width, height) = body.dim_in_pixel();
        let (main, bar) = body.split_horizontally(width.saturating_sub(COLOUR_BAR_WIDTH));
        let (columns, rows) = (map.x_labels.len(), map.y_labels.len());

        let (lo, hi) = map.scale;
        let colour_of = |mean: f64| {
            if mean.is_finite() { viridis((mean - lo) / (hi - lo)) } else { MISSING_GREY }
        };

        let index_ticks = |n: usize| -> Vec<f64> { (0..n).map(|i| i as f64).collect() };
        let label_at = |labels: &[String], v: f64| {
            let i = v.round();
            if i >= 0.0 { labels.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
        };
        let x_label = |v: &f64| label_at(&map.x_labels, *v);
        let y_label = |v: &f64| label_at(&map.y_labels, *v);
        let mut chart = ChartBuilder::on(&main)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(
                TickedAxis { range: -0.5..columns as f64 - 0.5, ticks: index_ticks(columns) },
                TickedAxis { range: -0.5..rows as f64 - 0.5, ticks: index_ticks(rows) },
            )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(map.x_desc.as_str())
            .y_desc(map.y_desc.as_str())
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 14))
            .draw()?;

        let cell_pixels = f64::from(main.dim_in_pixel().0.saturating_sub(2 * MARGIN + Y_LABEL_AREA))
            / columns.max(1) as f64;
        let font = (cell_pixels / 9.0).clamp(10.0, 16.0);
        let line_height = (font * 1.25).round() as i32;
        for (r, row) in map.cells.iter().enumerate() {
            for (c, point) in row.iter().enumerate() {
                let (x, y) = (c as f64, r as f64);
                let fill = colour_of(point.mean);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    fill.filled(),
                )))?;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    ShapeStyle { color: WHITE.to_rgba(), filled: false, stroke_width: 2 },
                )))?;
                let mut lines = vec![format_value(point.mean)];
                if let Some(ci) = point.ci() {
                    lines.push(format!("± {}", format_significant(ci, 2)));
                }
                if let Some(rate) = point.diverged() {
                    lines.push(format!("div {:.0}%", 100.0 * rate));
                }
                let ink = text_colour_on(fill);
                let style = TextStyle::from(("sans-serif", font).into_font())
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                let first = -(lines.len() as i32 - 1) * line_height / 2;
                chart.draw_series(lines.into_iter().enumerate().map(|(i, text)| {
                    EmptyElement::at((x, y))
                        + Text::new(text, (0, first + i as i32 * line_height), style.clone())
                }))?;
            }
        }

        // The colour bar, aligned with the heatmap's plotting area.
        let mut scale = ChartBuilder::on(&bar)
            .margin(MARGIN)
            .margin_left(8)
            .x_label_area_size(X_LABEL_AREA)
            .right_y_label_area_size(75)
            .build_cartesian_2d(0.0..1.0, lo..hi)?;
        scale
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_formatter(&|v| format_tick(*v))
            .label_style(("sans-serif", 13))
            .draw()?;
        const STEPS: usize = 64;
        scale.draw_series((0..STEPS).map(|k| {
            let (a, b) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
            Rectangle::new(
                [(0.0, lo + a * (hi - lo)), (1.0, lo + b * (hi - lo))],
                viridis((a + b) / 2.0).filled(),
            )
        }))?;
        scale.draw_series(std::iter::once(Rectangle::new(
            [(0.0, lo), (1.0, hi)],
            ShapeStyle { color: RGBColor(120, 120, 120).to_rgba(), filled: false, stroke_width: 1 },
        )))?;
        let bar_width = i32::try_from(bar.dim_in_pixel().0).unwrap_or(0);
        let bottom =
            i32::try_from(height).unwrap_or(0) - i32::try_from(MARGIN + X_LABEL_AREA / 2).unwrap_or(0);
        bar.draw(&Text::new(
            map.metric.as_str(),
            (bar_width / 2, bottom),
            TextStyle::from(("sans-serif", 14).into_font()).pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh, empty folder under the system temp dir, unique per test and process.
    fn temp_dir(name: &str) -> PathBuf {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("arekf-figures-{name}-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("traces")).unwrap();
        dir
    }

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

    fn svg_names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir.join("figures"))
            .map(|entries| entries.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        names.sort();
        names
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
        assert!(fig2.contains("arekf estimate q1_hat"));
        assert!(fig2.contains("ekf true q1"));
        assert!(fig2.contains("q1 [rad]"));
        let fig7 = fs::read_to_string(dir.join("figures/seed1_fig7_u.svg")).unwrap();
        assert!(fig7.contains("u1 [N·m]") && fig7.contains("u2 [N·m]"));
        let fig6 = fs::read_to_string(dir.join("figures/seed1_fig6_sigma.svg")).unwrap();
        assert!(fig6.contains("σ1 [rad/s]") && fig6.contains("σ2 [rad/s]"));
        // No temporary files are left behind.
        assert_eq!(svg_names(&dir).len(), 18);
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
    /// A plan of the `paper` preset over `axes` (each `KEY=V1,V2,…`), for ekf and arekf.
    fn grid_plan(axes: &[&str]) -> Plan {
        let grid = crate::scenario::Grid {
            axes: axes.iter().map(|a| crate::scenario::GridAxis::parse(a).unwrap()).collect(),
        };
        let source = crate::scenario::ScenarioSource::load("paper").unwrap();
        Plan::new(&source, &[], grid, vec!["ekf".into(), "arekf".into()], vec![1, 2, 3, 4]).unwrap()
    }

    /// Synthetic aggregate rows: `metric` with mean `value(cell, estimator index)` and a
    /// CI, and the divergence rate `diverged(cell, estimator index)`.
    fn grid_rows(
        plan: &Plan,
        metric: &'static str,
        value: impl Fn(usize, usize) -> f64,
        diverged: impl Fn(usize, usize) -> f64,
    ) -> Vec<AggregateRow> {
        let mut rows = Vec::new();
        for cell in 0..plan.cells.len() {
            for (k, estimator) in plan.estimators.iter().enumerate() {
                let mean = value(cell, k);
                let stats = Stats { n: 4, mean, std: 0.1, ci95: 0.05 * mean.abs() };
                rows.push(AggregateRow { cell, estimator: estimator.clone(), metric, stats });
                let rate = diverged(cell, k);
                let stats = Stats { n: 4, mean: rate, std: 0.0, ci95: 0.0 };
                rows.push(AggregateRow { cell, estimator: estimator.clone(), metric: "diverged", stats });
            }
        }
        rows
    }

    /// The contents of the SVG's `<text>` elements, trimmed.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|part| Some(part.split_once('>')?.1.split_once("</text>")?.0.trim().to_owned()))
            .collect()
    }

    /// Whether the SVG has a `<text>` element reading exactly `text`.
    fn has_text(svg: &str, text: &str) -> bool {
        texts(svg).iter().any(|t| t == text)
    }

    fn assert_svg(svg: &str, name: &str) {
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{name}");
        assert!(svg.trim_end().ends_with("</svg>"), "{name} is not closed");
        assert!(svg.contains("<text"), "{name} has no text");
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{name} has a non-finite number");
    }

    #[test]
    fn one_axis_grid_is_a_line_figure() {
        let dir = temp_dir("grid1");
        let plan = grid_plan(&["plant.m2=1.0,1.5,2.0"]);
        let rows = grid_rows(
            &plan,
            "est_rmse_q1",
            |c, k| 0.1 + 0.05 * c as f64 + 0.2 * k as f64,
            |c, k| {
                if c == 2 && k == 0 { 0.25 } else { 0.0 }
            },
        );
        let written = plot_grid(&dir, &plan, &rows, "est_rmse_q1").unwrap();
        let path = dir.join("figures/grid_est_rmse_q1.svg");
        assert_eq!(written, vec![path.clone()]);
        let svg = fs::read_to_string(&path).unwrap();
        assert_svg(&svg, "grid_est_rmse_q1.svg");
        for text in ["plant.m2", "est_rmse_q1", "ekf", "arekf", "1.0", "1.5", "2.0", "div 25%"] {
            assert!(has_text(&svg, text), "line figure lacks {text}: {:?}", texts(&svg));
        }
        assert!(has_text(&svg, "est_rmse_q1 over plant.m2 – mean ± 95% CI, 4 seeds (paper)"));
        // One line and one set of markers per estimator, in its trace-figure colour.
        assert!(svg.contains("<polyline"));
        assert!(svg.contains("#1F77B4") && svg.contains("#D62728"));
        assert_eq!(svg_names(&dir), ["grid_est_rmse_q1.svg"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn categorical_axis_with_missing_points() {
        let dir = temp_dir("gridcat");
        let plan = grid_plan(&["controller.switching=sat,sign"]);
        // arekf has no finite mean in the second cell, and ekf has no rows at all there.
        let mut rows = grid_rows(
            &plan,
            "anees",
            |c, k| if c == 1 && k == 1 { f64::NAN } else { 2.0 },
            |c, _| {
                if c == 1 { 1.0 } else { 0.0 }
            },
        );
        rows.retain(|r| !(r.cell == 1 && r.estimator == "ekf"));
        let written = plot_grid(&dir, &plan, &rows, "anees").unwrap();
        assert_eq!(written.len(), 1);
        let svg = fs::read_to_string(&written[0]).unwrap();
        assert_svg(&svg, "grid_anees.svg");
        for text in ["sat", "sign", "controller.switching", "anees", "n/a, div 100%", "n/a"] {
            assert!(has_text(&svg, text), "categorical figure lacks {text}: {:?}", texts(&svg));
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn two_axis_grid_is_one_heatmap_per_estimator() {
        let dir = temp_dir("grid2");
        let plan = grid_plan(&["plant.m2=1.0,1.5,2.0", "controller.kd=5,9"]);
        assert_eq!(plan.cells.len(), 6);
        let rows = grid_rows(
            &plan,
            "est_rmse_dq1",
            |c, k| if c == 5 && k == 1 { f64::NAN } else { 0.5 + 0.125 * c as f64 + k as f64 },
            |c, k| if c == 4 && k == 0 { 0.5 } else { 0.0 },
        );
        let mut written = plot_grid(&dir, &plan, &rows, "est_rmse_dq1").unwrap();
        written.sort();
        let expected: Vec<PathBuf> = ["grid_est_rmse_dq1_arekf.svg", "grid_est_rmse_dq1_ekf.svg"]
            .iter()
            .map(|name| dir.join("figures").join(name))
            .collect();
        assert_eq!(written, expected);
        let ekf = fs::read_to_string(&expected[1]).unwrap();
        let arekf = fs::read_to_string(&expected[0]).unwrap();
        for (svg, name) in [(&ekf, "ekf"), (&arekf, "arekf")] {
            assert_svg(svg, name);
            for text in ["plant.m2", "controller.kd", "est_rmse_dq1", "1.5", "9"] {
                assert!(has_text(svg, text), "{name} heatmap lacks {text}: {:?}", texts(svg));
            }
            assert!(svg.contains("<rect"), "{name} heatmap has no cells");
            assert!(svg.contains(&format!("est_rmse_dq1 of {name} ")), "{name} title");
        }
        // Values in the cells (cell 3 of ekf: 0.875), the divergence rate where > 0, the
        // grey of the cell without a finite mean.
        assert!(has_text(&ekf, "0.8750") && has_text(&ekf, "div 50%"));
        assert!(!arekf.contains("div "));
        assert!(arekf.contains("#C8C8C8") && has_text(&arekf, "n/a"));
        assert!(!ekf.contains("#C8C8C8"));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn three_axes_give_one_line_figure_per_combination() {
        let dir = temp_dir("grid3");
        let plan = grid_plan(&["plant.m2=1.0,2.0", "controller.kd=5,9,15", "controller.switching=sat,sign"]);
        let rows = grid_rows(&plan, "u_rms", |c, k| 1.0 + c as f64 + k as f64, |_, _| 0.0);
        let written = plot_grid(&dir, &plan, &rows, "u_rms").unwrap();
        assert_eq!(written.len(), 6);
        for (i, path) in written.iter().enumerate() {
            assert_eq!(path, &dir.join(format!("figures/grid_u_rms_{i}.svg")));
            assert_svg(&fs::read_to_string(path).unwrap(), &format!("grid_u_rms_{i}.svg"));
        }
        let last = fs::read_to_string(&written[5]).unwrap();
        assert!(last.contains("controller.kd=15, controller.switching=sign"), "title names the fixed values");
        assert!(has_text(&last, "ekf") && has_text(&last, "2.0"));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn no_grid_draws_nothing_and_unwritable_folder_is_an_error() {
        let dir = temp_dir("grid0");
        let plan = grid_plan(&[]);
        let rows = grid_rows(&plan, "est_rmse_q1", |_, _| 1.0, |_, _| 0.0);
        assert!(plot_grid(&dir, &plan, &rows, "est_rmse_q1").unwrap().is_empty());
        assert!(!dir.join("figures").exists());

        let plan = grid_plan(&["plant.m2=1.0,2.0"]);
        fs::write(dir.join("figures"), "a file where the folder should be").unwrap();
        let err = plot_grid(&dir, &plan, &[], "est_rmse_q1").unwrap_err();
        assert!(matches!(err, Error::Io { .. }), "{err}");
        assert!(err.to_string().contains("figures"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn grid_helpers() {
        assert_eq!(axis_positions(&["1".into(), "1.5".into(), "2e1".into()]), Some(vec![1.0, 1.5, 20.0]));
        assert_eq!(axis_positions(&["1".into(), "sat".into()]), None);
        assert_eq!(axis_positions(&["[1,0.5]".into()]), None);
        assert_eq!(axis_positions(&["inf".into()]), None);
        assert_eq!(format_value(0.123456), "0.1235");
        assert_eq!(format_value(12.0), "12.00");
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(f64::NAN), "n/a");
        assert_eq!(format_value(2.5e-5), "2.500e-5");
        assert_eq!(format_significant(0.008968, 2), "0.0090");
        assert_eq!(format_tick(0.15), "0.15");
        assert_eq!(format_tick(2.0), "2");
        assert_eq!(file_safe("a/b c.d"), "a_b_c.d");
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[4]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
        // Crowded ticks are thinned: 1.00 and 1.01 would overlap on a 0..10 axis.
        let ticks: Vec<(f64, String)> =
            [(1.0, "1.00"), (1.01, "1.01"), (5.0, "5"), (9.0, "9")].map(|(x, s)| (x, s.to_owned())).into();
        assert_eq!(thin_ticks(&ticks, &(0.0..10.0), 800.0), vec![1.0, 5.0, 9.0]);
        assert_eq!(tick_label(&ticks, 4.9), "5");
    }
}
