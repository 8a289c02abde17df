//! Figures of one metric over a sweep's grid, drawn from its [`GridStat`]s (the median over
//! seeds with a diverged seed counted as +∞, or the divergence rate): a line figure over one
//! axis (with 95% interval bars), a heatmap per estimator over two axes.

use std::collections::HashMap;
use std::error::Error as StdError;
use std::fs;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{
    MARGIN, MISSING_GREY, PALETTE, TickedAxis, X_LABEL_AREA, Y_LABEL_AREA, format_tick, format_value,
    text_colour_on, thin_ticks, tick_label, title_font, viridis, widen,
};
use super::{drawing_error, file_safe, plural, write_atomically};
use crate::aggregate::GridStat;
use crate::format::NumberStyle;
use crate::metrics::Metric;
use crate::scenario::Grid;
use crate::{Error, Result};

/// Size of a line figure over the grid, in SVG pixels.
const GRID_LINE_SIZE: (u32, u32) = (900, 560);
/// Size of a heatmap over a two-axis grid, in SVG pixels.
const HEATMAP_SIZE: (u32, u32) = (900, 640);
/// Width of the colour bar strip right of a heatmap, in SVG pixels.
const COLOUR_BAR_WIDTH: u32 = 130;

/// Writes figures of `metric` over the grid of `plan`, from the [`GridStat`]s of a sweep
/// ([`crate::aggregate::grid_stats`]), into `DIR/figures/`, and returns the paths written.
/// The value drawn is the median over seeds with a diverged seed counted as +∞, with its
/// 95% order-statistic interval; for `diverged`, the divergence rate with its Wilson
/// interval (a divergence map).
///
/// - **One grid axis**: `grid_{metric}.svg`, the value over the axis values,
///   one line per estimator with markers and 95% interval bars. If every axis value
///   parses as a finite number the x axis is numeric (ticks at the values, labelled
///   with the values as typed); otherwise the values are evenly spaced categories
///   labelled with their strings. With several estimators the markers and error bars
///   are offset slightly sideways so they do not hide each other.
/// - **Two grid axes**: one heatmap per estimator, `grid_{metric}_{estimator}.svg`,
///   with the second axis across, the first axis up, the value as colour (viridis,
///   with a colour bar; one scale shared by all estimators' heatmaps, from the lowest
///   to the highest finite value; 0–100% for `diverged`) and written in each cell,
///   together with its interval and the divergence rate when it is above zero. A cell
///   whose median is +∞ (half the seeds or more diverged) is hatched in black on the
///   colour of the scale's worst end and labelled `div N%`. Cells without any value are
///   grey and marked `n/a`.
/// - **Three or more axes**: one line figure over the first axis (as for one axis) per
///   combination of the other axes' values, `grid_{metric}_{i}.svg`, where `i` counts
///   the combinations in grid order (last axis fastest) from 0; the title names the
///   fixed values.
/// - **No grid axis** (a plain run): nothing to draw, `Ok(vec![])`.
///
/// In the line figures, a point whose divergence rate is above zero is annotated
/// `div N%` in the estimator's colour; an interval reaching +∞ runs to the top of the
/// plot; a point whose median is +∞ is left out of the line and marked `∞, div N%` at the
/// bottom, one without any value `n/a`. A missing row counts as no value. Estimators keep the colours of [`super::plot_traces`] (sorted name
/// order).
///
/// All figures are drawn before any is written; each is written to a temporary name
/// and renamed into place.
///
/// # Errors
/// [`Error::Usage`] if the plan's cells do not match its grid; [`Error::Io`] if
/// `DIR/figures/` or a figure cannot be written or drawing fails.
pub(crate) fn plot_grid(
    dir: &Path,
    plan: &GridFigure,
    rows: &[GridStat],
    metric: Metric,
) -> Result<Vec<PathBuf>> {
    let grid = &plan.grid;
    if grid.axes.is_empty() {
        return Ok(Vec::new());
    }
    if plan.cells != grid.len() {
        return Err(Error::Usage(format!(
            "grid figures: the plan has {} cells but its grid has {}",
            plan.cells,
            grid.len()
        )));
    }
    let table = StatsTable::new(rows);
    let rate_map = metric == Metric::Diverged;
    let mut sorted: Vec<&str> = plan.estimators.iter().map(String::as_str).collect();
    sorted.sort_unstable();
    sorted.dedup();
    let colour_of = |estimator: &str| {
        let index = sorted.iter().position(|e| *e == estimator).unwrap_or(0);
        PALETTE[index % PALETTE.len()]
    };
    let seeds = plan.seeds;
    let figures_dir = dir.join("figures");
    let metric_file = file_safe(metric.name());
    let mut figures: Vec<(PathBuf, String)> = Vec::new();

    if let [rows_axis, columns_axis] = grid.axes.as_slice() {
        let columns = columns_axis.values.len();
        // One colour scale for all estimators, so their heatmaps compare at a glance.
        let (lo, hi) = (0..plan.cells)
            .flat_map(|cell| plan.estimators.iter().map(move |e| (cell, e)))
            .map(|(cell, e)| table.point(cell, e).mean)
            .filter(|m| m.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| (lo.min(m), hi.max(m)));
        let scale = if rate_map { (0.0, 1.0) } else { widen(lo, hi) };
        for estimator in &plan.estimators {
            let path = figures_dir.join(format!("grid_{metric_file}_{}.svg", file_safe(estimator)));
            let cells = (0..rows_axis.values.len())
                .map(|r| (0..columns).map(|c| table.point(r * columns + c, estimator)).collect())
                .collect();
            let title = if rate_map {
                format!(
                    "divergence rate of {estimator} over {seeds} seed{} (scenario {})",
                    plural(seeds),
                    plan.scenario_name
                )
            } else {
                format!(
                    "{metric} of {estimator} – median over {seeds} seed{}, diverged = ∞ (scenario {})",
                    plural(seeds),
                    plan.scenario_name
                )
            };
            let heatmap = Heatmap {
                title,
                rate_map,
                metric: metric_label(metric),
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
                            ..table.point(i * combinations + combination, estimator)
                        })
                        .collect();
                    points.sort_by(|a, b| a.x.total_cmp(&b.x));
                    GridSeries { label: estimator.clone(), colour: colour_of(estimator), points }
                })
                .collect();
            let statistic = if rate_map { "rate" } else { "median, diverged = ∞" };
            let lines = GridLines {
                title: format!(
                    "{metric} over {}{fixed} – {statistic}, 95% interval, {seeds} seed{} ({})",
                    axis.key,
                    plural(seeds),
                    plan.scenario_name
                ),
                x_desc: axis.key.clone(),
                y_desc: metric_label(metric),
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

/// The name of `metric` with its unit, for an axis: `est_rmse_q1 [rad]`, `anees (no unit)`.
fn metric_label(metric: Metric) -> String {
    if metric == Metric::Diverged {
        return "diverged (share)".into();
    }
    match metric.unit() {
        "" => format!("{metric} (no unit)"),
        unit => format!("{metric} [{unit}]"),
    }
}

/// The axis values as numbers, if every one parses as a finite `f64`.
fn axis_positions(values: &[String]) -> Option<Vec<f64>> {
    values.iter().map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite())).collect()
}

/// Grid statistics looked up by (cell, estimator).
#[derive(Debug)]
struct StatsTable<'a> {
    stats: HashMap<(usize, &'a str), &'a GridStat>,
}

impl<'a> StatsTable<'a> {
    fn new(rows: &'a [GridStat]) -> Self {
        let stats = rows.iter().map(|r| ((r.cell, r.estimator.as_str()), r)).collect();
        Self { stats }
    }

    /// The value, its interval and the divergence rate of one (cell, estimator), with `x`
    /// zero; NaN for whatever is missing.
    fn point(&self, cell: usize, estimator: &str) -> GridPoint {
        self.stats.get(&(cell, estimator)).map_or(
            GridPoint { x: 0.0, mean: f64::NAN, low: f64::NAN, high: f64::NAN, diverged: f64::NAN },
            |s| GridPoint { x: 0.0, mean: s.value, low: s.low, high: s.high, diverged: s.rate() },
        )
    }
}

/// One point of a metric over the grid.
#[derive(Debug, Clone, Copy)]
struct GridPoint {
    /// Position on the x axis (a heatmap leaves it zero).
    x: f64,
    /// The value: the median over seeds (+∞ when half of them diverged or more, NaN when
    /// there is none), or the divergence rate.
    mean: f64,
    /// Lower end of the 95% interval (NaN if unknown).
    low: f64,
    /// Upper end of the 95% interval (+∞ when it reaches a diverged seed, NaN if unknown).
    high: f64,
    /// Divergence rate, 0–1 (NaN if unknown).
    diverged: f64,
}

impl GridPoint {
    /// The interval (low, high) if the value is finite and the interval is known and not a
    /// single point.
    fn interval(&self) -> Option<(f64, f64)> {
        (self.mean.is_finite() && !self.low.is_nan() && !self.high.is_nan() && self.low < self.high)
            .then_some((self.low, self.high))
    }

    /// The divergence rate if it is above zero.
    fn diverged(&self) -> Option<f64> {
        (self.diverged > 0.0).then_some(self.diverged)
    }

    /// Whether half the seeds or more diverged (the median is +∞).
    fn infinite(&self) -> bool {
        self.mean == f64::INFINITY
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
    /// Whether the value is the divergence rate (cells read `N%`).
    rate_map: bool,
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

/// What the grid figures need of a sweep's plan (built by the sweep from its plan, so this
/// layer does not depend on the runner).
#[derive(Debug, Clone)]
pub(crate) struct GridFigure {
    /// The sweep's grid.
    pub grid: Grid,
    /// Number of cells of the plan (must be the grid's).
    pub cells: usize,
    /// The estimators, in the plan's order.
    pub estimators: Vec<String>,
    /// Number of seeds per cell.
    pub seeds: usize,
    /// The scenario's name, for the titles.
    pub scenario_name: String,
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
                y0 = y0.min(point.mean);
                y1 = y1.max(point.mean);
                if let Some((low, high)) = point.interval() {
                    y0 = y0.min(low);
                    if high.is_finite() {
                        y1 = y1.max(high);
                    }
                }
            }
        }
        let (y0, y1) = widen(y0, y1);
        // Room above the data for the legend (about 19 px per entry) and the
        // divergence notes, below it for `n/a` notes.
        let legend_fraction =
            ((14.0 + 19.0 * count as f64 + 18.0 + 13.0 * count as f64) / plot_height).min(0.6);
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
            // Translucent lines and one marker shape per estimator (circle, triangle,
            // square, in turn), so where estimators coincide none hides the others.
            let line_style = ShapeStyle { color: colour.mix(0.75), filled: false, stroke_width: 2 };
            let bar_style = ShapeStyle { color: colour.mix(0.8), filled: false, stroke_width: 2 };
            let marker_style = colour.filled();
            let shape = k % 3;
            let at = |p: &GridPoint| (p.x + dx, p.mean);

            // Interval bars with caps; one reaching +∞ runs to the top without a cap.
            let top = y_range.end;
            let bars = series.points.iter().filter_map(|p| Some((at(p).0, p.interval()?)));
            chart
                .draw_series(bars.clone().map(|(x, (low, high))| {
                    PathElement::new(vec![(x, low), (x, high.min(top))], bar_style)
                }))?;
            chart.draw_series(bars.flat_map(|(x, (low, high))| {
                [Some(low), high.is_finite().then_some(high)].into_iter().flatten().map(move |end| {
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
                    let drawn = drawn.label(series.label.as_str());
                    let line = move |(x, y): (i32, i32)| {
                        EmptyElement::at((x, y)) + PathElement::new(vec![(0, 0), (20, 0)], line_style)
                    };
                    match shape {
                        0 => drawn.legend(move |c| line(c) + Circle::new((10, 0), 4, marker_style)),
                        1 => drawn.legend(move |c| line(c) + TriangleMarker::new((10, 0), 5, marker_style)),
                        _ => {
                            drawn.legend(move |c| line(c) + Rectangle::new([(6, -4), (14, 4)], marker_style))
                        }
                    };
                }
            }
            let finite = series.points.iter().filter(|p| p.mean.is_finite());
            match shape {
                0 => chart.draw_series(finite.map(|p| Circle::new(at(p), 4, marker_style)))?,
                1 => chart.draw_series(finite.map(|p| TriangleMarker::new(at(p), 5, marker_style)))?,
                _ => chart
                    .draw_series(finite.map(|p| {
                        EmptyElement::at(at(p)) + Rectangle::new([(-4, -4), (4, 4)], marker_style)
                    }))?,
            };

            // Divergence notes above the interval bar; `∞, div N%` or `n/a` at the bottom for
            // a point without a finite value.
            let note_style = TextStyle::from(("sans-serif", 12).into_font())
                .color(&colour)
                .pos(Pos::new(HPos::Center, VPos::Bottom));
            chart.draw_series(series.points.iter().filter_map(|p| {
                let diverged = p.diverged();
                let (x, y, text) = if p.mean.is_finite() {
                    let rate = diverged?;
                    let above = p.interval().map_or(p.mean, |(_, high)| high.min(y_range.end));
                    (p.x + dx, above, format!("div {:.0}%", 100.0 * rate))
                } else {
                    let text = match diverged {
                        Some(rate) if p.infinite() => format!("∞, div {:.0}%", 100.0 * rate),
                        Some(rate) => format!("n/a, div {:.0}%", 100.0 * rate),
                        None => "n/a".to_owned(),
                    };
                    (p.x + dx, y_range.start, text)
                };
                // One text row per estimator, so notes of neighbouring points do not overlap.
                let lift = if p.mean.is_finite() { -6 - 13 * k as i32 } else { -4 - 14 * k as i32 };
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

/// The text of one heatmap cell: the median, its interval `[low, high]` (if `with_ci`) and
/// `div N%`; `div N%` alone for a median of +∞; `N%` for a divergence map.
fn cell_lines(point: &GridPoint, with_ci: bool, rate_map: bool) -> Vec<String> {
    let percent = |rate: f64| format!("{:.0}%", 100.0 * rate);
    if rate_map {
        if !point.mean.is_finite() {
            return vec!["n/a".into()];
        }
        let mut lines = vec![percent(point.mean)];
        if let Some((low, high)) = point.interval().filter(|_| with_ci) {
            lines.push(format!("[{}, {}]", percent(low), percent(high)));
        }
        return lines;
    }
    if point.infinite() {
        return vec![format!("div {}", percent(point.diverged))];
    }
    let mut lines = vec![format_value(point.mean)];
    if let Some((low, high)) = point.interval().filter(|_| with_ci) {
        let end = |v: f64| if v.is_finite() { NumberStyle::FIGURE.significant(v, 2) } else { "∞".into() };
        lines.push(format!("[{}, {}]", end(low), end(high)));
    }
    if let Some(rate) = point.diverged() {
        lines.push(format!("div {}", percent(rate)));
    }
    lines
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

        // In-cell text: the mean, the CI half-width and the divergence rate, in the largest
        // font up to 16 px that fits every cell; the CI line goes first when space is
        // short, and below 9 px the numbers are left out (they would run into each other;
        // aggregate.csv has them) and a cell whose runs diverged is outlined in black.
        let (main_w, main_h) = main.dim_in_pixel();
        let cell_w = f64::from(main_w.saturating_sub(2 * MARGIN + Y_LABEL_AREA)) / columns.max(1) as f64;
        let cell_h = f64::from(main_h.saturating_sub(2 * MARGIN + X_LABEL_AREA)) / rows.max(1) as f64;
        let texts = |with_ci: bool| -> Vec<Vec<Vec<String>>> {
            map.cells
                .iter()
                .map(|row| row.iter().map(|point| cell_lines(point, with_ci, map.rate_map)).collect())
                .collect()
        };
        let fitting_font = |texts: &[Vec<Vec<String>>]| {
            let lines = texts.iter().flatten();
            let chars = lines.clone().flatten().map(|l| l.chars().count()).max().unwrap_or(1).max(1);
            let count = lines.map(Vec::len).max().unwrap_or(1).max(1);
            ((cell_w - 6.0) / (0.6 * chars as f64)).min((cell_h - 4.0) / (1.25 * count as f64)).min(16.0)
        };
        let full = texts(true);
        let (cell_texts, font) = match fitting_font(&full) {
            font if font >= 9.0 => (Some(full), font),
            _ => {
                let short = texts(false);
                match fitting_font(&short) {
                    font if font >= 9.0 => (Some(short), font),
                    font => (None, font),
                }
            }
        };
        let line_height = (font * 1.25).round() as i32;
        for (r, row) in map.cells.iter().enumerate() {
            for (c, point) in row.iter().enumerate() {
                let (x, y) = (c as f64, r as f64);
                // A median of +∞ takes the colour of the scale's worst end, hatched in black.
                let fill = if point.infinite() { viridis(1.0) } else { colour_of(point.mean) };
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    fill.filled(),
                )))?;
                if point.infinite() {
                    let hatch = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 2 };
                    chart.draw_series((-4..=4).map(|k| {
                        let d = f64::from(k) * 0.25;
                        let (u0, u1) = ((-0.5_f64).max(-0.5 - d), 0.5_f64.min(0.5 - d));
                        PathElement::new(vec![(x + u0, y + u0 + d), (x + u1, y + u1 + d)], hatch)
                    }))?;
                }
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    ShapeStyle { color: WHITE.to_rgba(), filled: false, stroke_width: 2 },
                )))?;
                let Some(cell_texts) = &cell_texts else {
                    if point.diverged().is_some() {
                        // A path, not a rectangle: plotters' SVG rectangles ignore the width.
                        let (a, b) = (0.42, -0.42);
                        let corners = vec![
                            (x + b, y + b),
                            (x + a, y + b),
                            (x + a, y + a),
                            (x + b, y + a),
                            (x + b, y + b),
                        ];
                        chart.draw_series(std::iter::once(PathElement::new(
                            corners,
                            ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 2 },
                        )))?;
                    }
                    continue;
                };
                let lines = cell_texts[r][c].clone();
                if point.infinite() {
                    // A white box behind the label, so it reads over the hatching.
                    let chars = lines.iter().map(|l| l.chars().count()).max().unwrap_or(1) as f64;
                    let (half_w, half_h) = ((0.32 * font * chars + 4.0) as i32, (0.5 * font + 3.0) as i32);
                    let half_h = half_h + (lines.len() as i32 - 1) * line_height / 2;
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((x, y))
                            + Rectangle::new([(-half_w, -half_h), (half_w, half_h)], WHITE.filled()),
                    ))?;
                }
                let ink = if point.infinite() { BLACK } else { text_colour_on(fill) };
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
        if map.cells.iter().flatten().any(GridPoint::infinite) {
            bar.draw(&Text::new(
                "hatched: ∞",
                (bar_width / 2, bottom - 18),
                TextStyle::from(("sans-serif", 13).into_font()).pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
        }
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_svg, has_text, svg_names, temp_dir, texts};
    use super::*;

    /// A plan of the `paper` preset over `axes` (each `KEY=V1,V2,…`), for ekf and arekf.
    fn grid_plan(axes: &[&str]) -> GridFigure {
        let grid = crate::scenario::Grid {
            axes: axes.iter().map(|a| crate::scenario::GridAxis::parse(a).unwrap()).collect(),
        };
        GridFigure {
            cells: grid.len(),
            grid,
            estimators: vec!["ekf".into(), "arekf".into()],
            seeds: 4,
            scenario_name: "paper".into(),
        }
    }

    /// Synthetic grid statistics of 4 seeds: value `value(cell, estimator index)` with an
    /// interval of ±5%, and the divergence rate `diverged(cell, estimator index)`.
    fn grid_rows(
        plan: &GridFigure,
        _metric: Metric,
        value: impl Fn(usize, usize) -> f64,
        diverged: impl Fn(usize, usize) -> f64,
    ) -> Vec<GridStat> {
        let mut rows = Vec::new();
        for cell in 0..plan.cells {
            for (k, estimator) in plan.estimators.iter().enumerate() {
                let value = value(cell, k);
                let (low, high) = (value - 0.05 * value.abs(), value + 0.05 * value.abs());
                let diverged = (4.0 * diverged(cell, k)).round() as usize;
                rows.push(GridStat {
                    cell,
                    estimator: estimator.clone(),
                    value,
                    low,
                    high,
                    diverged,
                    runs: 4,
                });
            }
        }
        rows
    }

    #[test]
    fn one_axis_grid_is_a_line_figure() {
        let dir = temp_dir("grid1");
        let plan = grid_plan(&["plant.m2=1.0,1.5,2.0"]);
        let rows = grid_rows(
            &plan,
            Metric::EstRmseQ1,
            |c, k| 0.1 + 0.05 * c as f64 + 0.2 * k as f64,
            |c, k| {
                if c == 2 && k == 0 { 0.25 } else { 0.0 }
            },
        );
        let written = plot_grid(&dir, &plan, &rows, Metric::EstRmseQ1).unwrap();
        let path = dir.join("figures/grid_est_rmse_q1.svg");
        assert_eq!(written, vec![path.clone()]);
        let svg = fs::read_to_string(&path).unwrap();
        assert_svg(&svg, "grid_est_rmse_q1.svg");
        for text in ["plant.m2", "est_rmse_q1 [rad]", "ekf", "arekf", "1.0", "1.5", "2.0", "div 25%"] {
            assert!(has_text(&svg, text), "line figure lacks {text}: {:?}", texts(&svg));
        }
        assert!(has_text(
            &svg,
            "est_rmse_q1 over plant.m2 – median, diverged = ∞, 95% interval, 4 seeds (paper)"
        ));
        // One line and one set of markers per estimator, in its trace-figure colour.
        assert!(svg.contains("<polyline"));
        assert!(svg.contains("#1F77B4") && svg.contains("#D62728"));
        // ekf draws circles, arekf (the second series) triangles: coinciding points stay apart.
        assert!(svg.contains("<circle") && svg.contains("<polygon"));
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
            Metric::Anees,
            |c, k| if c == 1 && k == 1 { f64::NAN } else { 2.0 },
            |c, _| {
                if c == 1 { 1.0 } else { 0.0 }
            },
        );
        rows.retain(|r| !(r.cell == 1 && r.estimator == "ekf"));
        let written = plot_grid(&dir, &plan, &rows, Metric::Anees).unwrap();
        assert_eq!(written.len(), 1);
        let svg = fs::read_to_string(&written[0]).unwrap();
        assert_svg(&svg, "grid_anees.svg");
        for text in ["sat", "sign", "controller.switching", "anees (no unit)", "n/a, div 100%", "n/a"] {
            assert!(has_text(&svg, text), "categorical figure lacks {text}: {:?}", texts(&svg));
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn two_axis_grid_is_one_heatmap_per_estimator() {
        let dir = temp_dir("grid2");
        let plan = grid_plan(&["plant.m2=1.0,1.5,2.0", "controller.kd=5,9"]);
        assert_eq!(plan.cells, 6);
        let rows = grid_rows(
            &plan,
            Metric::EstRmseDq1,
            |c, k| if c == 5 && k == 1 { f64::NAN } else { 0.5 + 0.125 * c as f64 + k as f64 },
            |c, k| if c == 4 && k == 0 { 0.5 } else { 0.0 },
        );
        let mut written = plot_grid(&dir, &plan, &rows, Metric::EstRmseDq1).unwrap();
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
            for text in ["plant.m2", "controller.kd", "est_rmse_dq1 [rad/s]", "1.5", "9"] {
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
    fn dense_heatmap_drops_in_cell_numbers() {
        let dir = temp_dir("griddense");
        let many = |n: usize| (0..n).map(|i| format!("{}", 1 + i)).collect::<Vec<_>>().join(",");
        let plan = grid_plan(&[&format!("plant.m2={}", many(6)), &format!("controller.kd={}", many(30))]);
        let rows = grid_rows(
            &plan,
            Metric::URms,
            |c, _| 1.0 + c as f64 / 7.0,
            |c, _| if c == 3 { 0.5 } else { 0.0 },
        );
        let written = plot_grid(&dir, &plan, &rows, Metric::URms).unwrap();
        let svg = fs::read_to_string(&written[0]).unwrap();
        assert_svg(&svg, "dense heatmap");
        // 30 columns of ~18 px: no number in the cells, the axis labels and colour bar remain.
        assert!(
            !texts(&svg).iter().any(|t| t.starts_with('[') || t.starts_with("div ")),
            "{:?}",
            texts(&svg)
        );
        assert!(!has_text(&svg, "1.429"), "cell values are left out");
        assert!(has_text(&svg, "u_rms [N·m]") && has_text(&svg, "30"));
        // The cell whose runs diverged is outlined in black instead.
        assert!(svg.contains(r##"stroke="#000000" stroke-width="2""##));

        // A moderate grid keeps the means but drops the CI line first.
        let plan = grid_plan(&[&format!("plant.m2={}", many(6)), &format!("controller.kd={}", many(18))]);
        let rows = grid_rows(&plan, Metric::URms, |c, _| 1.0 + c as f64 / 7.0, |_, _| 0.0);
        let svg = fs::read_to_string(&plot_grid(&dir, &plan, &rows, Metric::URms).unwrap()[0]).unwrap();
        assert!(has_text(&svg, "1.143"), "{:?}", texts(&svg));
        assert!(!texts(&svg).iter().any(|t| t.starts_with('[')));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn three_axes_give_one_line_figure_per_combination() {
        let dir = temp_dir("grid3");
        let plan = grid_plan(&["plant.m2=1.0,2.0", "controller.kd=5,9,15", "controller.switching=sat,sign"]);
        let rows = grid_rows(&plan, Metric::URms, |c, k| 1.0 + c as f64 + k as f64, |_, _| 0.0);
        let written = plot_grid(&dir, &plan, &rows, Metric::URms).unwrap();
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
        let rows = grid_rows(&plan, Metric::EstRmseQ1, |_, _| 1.0, |_, _| 0.0);
        assert!(plot_grid(&dir, &plan, &rows, Metric::EstRmseQ1).unwrap().is_empty());
        assert!(!dir.join("figures").exists());

        let plan = grid_plan(&["plant.m2=1.0,2.0"]);
        fs::write(dir.join("figures"), "a file where the folder should be").unwrap();
        let err = plot_grid(&dir, &plan, &[], Metric::EstRmseQ1).unwrap_err();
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
        assert_eq!(file_safe("a/b c.d"), "a_b_c.d");
    }
}
