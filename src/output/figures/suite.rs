//! Chart primitives for the benchmark suite's report: each takes plain data and returns one
//! self-contained SVG element (no script, no external reference, text in the generic
//! `sans-serif` family), ready to be inlined in an HTML page.
//!
//! - [`score_heatmap_svg`]: an estimator × scenario heatmap of a positive score (such as
//!   err_q / err_q(raw)) on a logarithmic colour scale, with divergence marked;
//! - [`ci_chart_svg`]: one scenario's per-estimator means as points with 95% confidence
//!   interval error bars, optionally on a log axis and with a reference line (the raw
//!   encoder, say);
//! - [`consistency_svg`]: ANEES per filter and scenario on a log axis, with the band a
//!   consistent filter falls in ([`crate::stats::anees_band`]).
//!
//! Every SVG has a `viewBox`, so CSS such as `svg { max-width: 100%; height: auto }` scales
//! it to the page. Each drawn value carries an SVG `<title>` (a hover tooltip in browsers)
//! with its exact number. Colours are the palette of the other figures, picked by the
//! caller's index ([`palette_hex`]), so an estimator keeps its colour across charts.

use std::fmt::Write as _;

use super::style::{MARKERS, Marker, PALETTE, format_tick};
use crate::format::{Controls, NumberStyle, escape_markup};
use crate::{Error, Result};
use plotters::style::RGBColor;

/// One cell of a [`ScoreHeatmap`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatCell {
    /// The score; a value that is not finite and positive is drawn as missing (grey, or
    /// dark if runs diverged).
    pub value: f64,
    /// Share of runs that diverged, 0–1 (0 or NaN: none marked).
    pub diverged: f64,
    /// (k, N): k of the N runs failed by a plug-in; k > 0 marks the cell `failed k/N` (grey:
    /// no score).
    pub failed: (usize, usize),
}

/// An estimator × scenario heatmap.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreHeatmap {
    /// Title above the chart.
    pub title: String,
    /// Caption of the colour bar, e.g. `err_q / err_q(raw)`.
    pub value_label: String,
    /// Row labels (estimators), top to bottom.
    pub rows: Vec<String>,
    /// Column labels (scenarios), left to right.
    pub columns: Vec<String>,
    /// `cells[row][column]`.
    pub cells: Vec<Vec<HeatCell>>,
    /// The value drawn in the neutral (white) colour, e.g. 1 for a ratio to a baseline:
    /// lower values shade to blue, higher to red, symmetric on a log scale about it.
    pub centre: f64,
}

/// One point with its 95% confidence interval, in a [`CiChart`].
#[derive(Debug, Clone, PartialEq)]
pub struct CiPoint {
    /// Category label (an estimator).
    pub label: String,
    /// Palette index of the colour (the estimator's index in the suite, say).
    pub colour: usize,
    /// Mean; a point without a finite mean is marked `n/a`.
    pub mean: f64,
    /// Half-width of the 95% CI (not finite: no error bar).
    pub ci95: f64,
    /// Share of runs that diverged, 0–1; above zero it is written under the label.
    pub diverged: f64,
}

/// One scenario's means with 95% CI error bars, one point per estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct CiChart {
    /// Title above the chart.
    pub title: String,
    /// Name of the y axis, with its unit, e.g. `est_rmse_q1 [rad]`.
    pub y_label: String,
    /// Logarithmic y axis (every drawn value must then be positive; others are `n/a`).
    pub log_y: bool,
    /// The points, left to right.
    pub points: Vec<CiPoint>,
    /// A horizontal dashed reference line: its label and value.
    pub reference: Option<(String, f64)>,
}

/// One filter's ANEES over the scenarios, in a [`ConsistencyChart`].
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistencySeries {
    /// The filter.
    pub label: String,
    /// Palette index of the colour.
    pub colour: usize,
    /// ANEES per scenario, in the chart's scenario order (NaN: not available).
    pub values: Vec<f64>,
    /// The completed seeds each value averages, per scenario (fewer than the chart's `seeds`:
    /// drawn hollow, the band being for `seeds`).
    pub seeds: Vec<usize>,
}

/// ANEES per filter and scenario, with the band a consistent filter falls in.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistencyChart {
    /// Title above the chart.
    pub title: String,
    /// Scenario labels, left to right.
    pub scenarios: Vec<String>,
    /// One series per filter.
    pub series: Vec<ConsistencySeries>,
    /// The 95% band (low, high) of a consistent filter's ANEES, e.g. from [`crate::stats::anees_band`].
    pub band: (f64, f64),
    /// The seeds the band is for.
    pub seeds: usize,
    /// The ANEES of a consistent filter: the state dimension.
    pub expected: f64,
}

/// `#RRGGBB` of palette entry `index` (wrapping), for legends in the surrounding page.
pub(crate) fn palette_hex(index: usize) -> String {
    hex(PALETTE[index % PALETTE.len()])
}

/// The style index (colour [`palette_hex`] and marker) of estimator `name` in a report of
/// `estimators`: its place in `registered` (the registry's names, built-ins first) when it is
/// there, so that a registered estimator has the same colour and marker in every report
/// whatever the others; else (a plug-in) `registered.len()` plus its place among the
/// report's unregistered names in sorted order.
pub(crate) fn style_index(registered: &[&str], estimators: &[String], name: &str) -> usize {
    if let Some(i) = registered.iter().position(|r| *r == name) {
        return i;
    }
    let mut others: Vec<&str> =
        estimators.iter().map(String::as_str).filter(|e| !registered.contains(e)).collect();
    others.sort_unstable();
    others.dedup();
    registered.len() + others.iter().position(|e| *e == name).unwrap_or(others.len())
}

/// The marker of style index `index`.
fn marker_of(index: usize) -> Marker {
    MARKERS[index % MARKERS.len()]
}

fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// `s` with `&`, `<`, `>`, `"` and `'` escaped for SVG and HTML text and attributes (the
/// suite's charts and its report page).
pub(crate) fn esc(s: &str) -> String {
    escape_markup(s, Controls::Keep)
}

/// Approximate width of `text` at `font` px in a sans-serif face (plotters' estimate).
fn text_width(text: &str, font: f64) -> f64 {
    0.6 * font * text.chars().count() as f64
}

/// A minimal SVG writer (numbers to 0.1 px, text escaped).
struct Svg {
    out: String,
}

impl Svg {
    fn new(width: f64, height: f64) -> Self {
        let mut out = String::new();
        let _ = write!(
            out,
            r#"<svg width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" xmlns="http://www.w3.org/2000/svg" font-family="sans-serif">"#
        );
        out.push('\n');
        let _ =
            writeln!(out, r##"<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="#FFFFFF"/>"##);
        Self { out }
    }

    /// `<text>` at (x, y); `anchor` is start, middle or end; `rotate` in degrees about (x, y).
    #[allow(clippy::too_many_arguments)]
    fn text(&mut self, x: f64, y: f64, text: &str, font: f64, anchor: &str, fill: &str, rotate: f64) {
        let transform = if rotate == 0.0 {
            String::new()
        } else {
            format!(r#" transform="rotate({rotate:.0} {x:.1} {y:.1})""#)
        };
        let _ = writeln!(
            self.out,
            r#"<text x="{x:.1}" y="{y:.1}" font-size="{font:.1}" text-anchor="{anchor}" dominant-baseline="middle" fill="{fill}"{transform}>{}</text>"#,
            esc(text)
        );
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, extra: &str) {
        let _ = writeln!(
            self.out,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{fill}"{extra}/>"#
        );
    }

    /// A rectangle with a hover tooltip.
    #[allow(clippy::too_many_arguments)]
    fn rect_titled(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, extra: &str, title: &str) {
        let _ = writeln!(
            self.out,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{fill}"{extra}><title>{}</title></rect>"#,
            esc(title)
        );
    }

    fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), stroke: &str, width: f64, extra: &str) {
        let _ = writeln!(
            self.out,
            r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{stroke}" stroke-width="{width}"{extra}/>"#
        );
    }

    /// A point of style index `style` (its palette colour and marker) of about radius `r`
    /// centred at (x, y), with a tooltip; `hollow`: outlined in the colour on white instead of
    /// filled (a value over fewer seeds than the chart's reference assumes).
    #[allow(clippy::too_many_arguments)]
    fn marker(&mut self, x: f64, y: f64, r: f64, style: usize, hollow: bool, title: &str) {
        let colour = palette_hex(style);
        let paint = if hollow {
            format!(r##"fill="#FFFFFF" stroke="{colour}" stroke-width="2""##)
        } else {
            format!(r##"fill="{colour}" stroke="#FFFFFF" stroke-width="1""##)
        };
        let title = esc(title);
        let polygon = |points: &[(f64, f64)]| -> String {
            points
                .iter()
                .map(|(dx, dy)| format!("{:.1},{:.1}", x + dx * r, y + dy * r))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let shape = match marker_of(style) {
            Marker::Circle => format!(r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r}" {paint}>"#),
            Marker::Square => {
                let h = 0.9 * r;
                format!(
                    r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" {paint}>"#,
                    x - h,
                    y - h,
                    2.0 * h,
                    2.0 * h
                )
            }
            Marker::TriangleUp => {
                format!(r#"<polygon points="{}" {paint}>"#, polygon(&[(0.0, -1.2), (1.1, 0.8), (-1.1, 0.8)]))
            }
            Marker::Diamond => {
                format!(
                    r#"<polygon points="{}" {paint}>"#,
                    polygon(&[(0.0, -1.25), (1.0, 0.0), (0.0, 1.25), (-1.0, 0.0)])
                )
            }
            Marker::TriangleDown => {
                format!(r#"<polygon points="{}" {paint}>"#, polygon(&[(0.0, 1.2), (1.1, -0.8), (-1.1, -0.8)]))
            }
            Marker::Plus => {
                let (a, b) = (1.15, 0.4);
                let pts = [
                    (-b, -a),
                    (b, -a),
                    (b, -b),
                    (a, -b),
                    (a, b),
                    (b, b),
                    (b, a),
                    (-b, a),
                    (-b, b),
                    (-a, b),
                    (-a, -b),
                    (-b, -b),
                ];
                format!(r#"<polygon points="{}" {paint}>"#, polygon(&pts))
            }
            Marker::Cross => {
                let (a, b) = (0.95, 0.35);
                let pts = [
                    (-a, -a + b),
                    (-a + b, -a),
                    (0.0, -b),
                    (a - b, -a),
                    (a, -a + b),
                    (b, 0.0),
                    (a, a - b),
                    (a - b, a),
                    (0.0, b),
                    (-a + b, a),
                    (-a, a - b),
                    (-b, 0.0),
                ];
                format!(r#"<polygon points="{}" {paint}>"#, polygon(&pts))
            }
        };
        let close = match marker_of(style) {
            Marker::Circle => "</circle>",
            Marker::Square => "</rect>",
            _ => "</polygon>",
        };
        let _ = writeln!(self.out, "{shape}<title>{title}</title>{close}");
    }

    fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// Title font: 18 px, smaller for a long title so that it fits `width`.
fn title(svg: &mut Svg, width: f64, text: &str) {
    let font = (width - 20.0) / (0.6 * text.chars().count().max(1) as f64);
    svg.text(width / 2.0, 18.0, text, font.clamp(10.0, 18.0), "middle", "#000000", 0.0);
}

/// Diverging blue–white–red anchors (low, centre, high), as in ColorBrewer's RdBu.
const DIVERGING: [RGBColor; 5] = [
    RGBColor(33, 102, 172),
    RGBColor(146, 197, 222),
    RGBColor(247, 247, 247),
    RGBColor(244, 165, 130),
    RGBColor(178, 24, 43),
];

/// The diverging colour of `t` in −1…1 (clamped; 0 is the centre).
fn diverging(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(-1.0, 1.0) } else { 0.0 };
    let scaled = (t + 1.0) / 2.0 * (DIVERGING.len() - 1) as f64;
    let i = (scaled.floor() as usize).min(DIVERGING.len() - 2);
    let f = scaled - i as f64;
    let (a, b) = (DIVERGING[i], DIVERGING[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + f * (f64::from(y) - f64::from(x))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white, whichever reads better on `fill`.
fn ink_on(fill: RGBColor) -> &'static str {
    let luminance = 0.299 * f64::from(fill.0) + 0.587 * f64::from(fill.1) + 0.114 * f64::from(fill.2);
    if luminance > 140.0 { "#000000" } else { "#FFFFFF" }
}

/// Fill of a heatmap cell without a value.
const MISSING: &str = "#C8C8C8";
/// Fill of a heatmap cell without a value because its runs diverged.
const DIVERGED_FILL: &str = "#303030";

/// Draws an estimator × scenario heatmap: colour = `value` on a log scale symmetric about
/// `centre` (blue below, red above), the value written in each cell while the cells are
/// wide enough for it, a cell whose runs partly diverged outlined in black with `div N%`
/// (or just a black outline when too small for text), a cell without a value but with
/// divergence dark and marked `div`, and a colour bar. Column labels are slanted when
/// they would not fit side by side.
///
/// # Errors
/// [`Error::Usage`] if `cells` is not `rows × columns`, there is no row or column, or
/// `centre` is not finite and positive.
pub fn score_heatmap_svg(map: &ScoreHeatmap) -> Result<String> {
    let (n_rows, n_cols) = (map.rows.len(), map.columns.len());
    if n_rows == 0 || n_cols == 0 {
        return Err(Error::Usage("score heatmap: no rows or no columns".into()));
    }
    if map.cells.len() != n_rows || map.cells.iter().any(|r| r.len() != n_cols) {
        return Err(Error::Usage(format!("score heatmap: cells are not {n_rows} rows × {n_cols} columns")));
    }
    if !(map.centre.is_finite() && map.centre > 0.0) {
        return Err(Error::Usage(format!("score heatmap: centre {} is not positive", map.centre)));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    // Log half-range about the centre: the largest distance of any value, at least ×1.12.
    let half = map
        .cells
        .iter()
        .flatten()
        .filter(|c| positive(c.value))
        .map(|c| (c.value / map.centre).log10().abs())
        .fold(0.0_f64, f64::max)
        .max(0.05);
    let t_of = |v: f64| (v / map.centre).log10() / half;

    const WIDTH: f64 = 900.0;
    const BAR: f64 = 110.0;
    let label_font = 13.0;
    let left = 12.0 + map.rows.iter().map(|r| text_width(r, label_font)).fold(0.0, f64::max) + 8.0;
    let cell_w = ((WIDTH - left - BAR - 12.0) / n_cols as f64).max(4.0);
    let cell_h = cell_w.clamp(22.0, 44.0);
    let longest_col = map.columns.iter().map(|c| text_width(c, label_font)).fold(0.0, f64::max);
    let slanted = longest_col + 6.0 > cell_w;
    let top = 40.0;
    let grid_h = cell_h * n_rows as f64;
    let bottom = if slanted { longest_col * 0.72 + 24.0 } else { 28.0 };
    let height = (top + grid_h + bottom).max(top + 200.0);
    let mut svg = Svg::new(WIDTH, height);
    title(&mut svg, WIDTH, &map.title);

    // In-cell text: the value to 3 significant digits, and `div N%`, in the largest font
    // up to 13 px that fits every cell; dropped (the tooltip keeps it) below 9 px, where
    // neighbouring numbers would run into each other.
    let widest_chars = map
        .cells
        .iter()
        .flatten()
        .map(|c| {
            let (a, b) = cell_text(c);
            a.chars().count().max(b.chars().count())
        })
        .max()
        .unwrap_or(1)
        .max(1);
    let font = ((cell_w - 4.0) / (0.6 * widest_chars as f64)).min(cell_h / 2.4).min(13.0);
    let numbers = font >= 9.0;
    for (r, row) in map.cells.iter().enumerate() {
        let y = top + r as f64 * cell_h;
        svg.text(left - 6.0, y + cell_h / 2.0, &map.rows[r], label_font, "end", "#000000", 0.0);
        for (c, cell) in row.iter().enumerate() {
            let x = left + c as f64 * cell_w;
            let failed = cell.failed.0 > 0;
            let diverged = cell.diverged > 0.0 && !failed;
            let (fill, ink) = if failed {
                (MISSING.to_owned(), "#000000")
            } else if positive(cell.value) {
                let colour = diverging(t_of(cell.value));
                (hex(colour), ink_on(colour))
            } else if diverged {
                (DIVERGED_FILL.to_owned(), "#FFFFFF")
            } else {
                (MISSING.to_owned(), "#000000")
            };
            let outline = if diverged && positive(cell.value) {
                r##" stroke="#000000" stroke-width="2""##
            } else {
                r##" stroke="#FFFFFF" stroke-width="1""##
            };
            let tooltip = if failed {
                format!(
                    "{} on {}: a plug-in failed {} of {} runs (no score)",
                    map.rows[r], map.columns[c], cell.failed.0, cell.failed.1
                )
            } else {
                format!(
                    "{} on {}: {}{}",
                    map.rows[r],
                    map.columns[c],
                    if positive(cell.value) {
                        NumberStyle::FIGURE.significant(cell.value, 4)
                    } else {
                        "n/a".into()
                    },
                    if diverged {
                        format!(", diverged {:.0}%", 100.0 * cell.diverged)
                    } else {
                        String::new()
                    }
                )
            };
            let inset = if diverged && positive(cell.value) && !failed { 1.0 } else { 0.0 };
            svg.rect_titled(
                x + inset,
                y + inset,
                cell_w - 2.0 * inset,
                cell_h - 2.0 * inset,
                &fill,
                outline,
                &tooltip,
            );
            let (value_text, div_text) = cell_text(cell);
            if numbers {
                let (cx, cy) = (x + cell_w / 2.0, y + cell_h / 2.0);
                if div_text.is_empty() {
                    svg.text(cx, cy, &value_text, font, "middle", ink, 0.0);
                } else {
                    svg.text(cx, cy - 0.55 * font, &value_text, font, "middle", ink, 0.0);
                    svg.text(cx, cy + 0.6 * font, &div_text, font, "middle", ink, 0.0);
                }
            } else if (!positive(cell.value) && diverged) || failed {
                // Too small for numbers: a cross still marks the diverged (or failed) cell.
                let (cx, cy, d) = (x + cell_w / 2.0, y + cell_h / 2.0, 0.25 * cell_w.min(cell_h));
                let ink = if failed { "#000000" } else { "#FFFFFF" };
                svg.line((cx - d, cy - d), (cx + d, cy + d), ink, 1.5, "");
                svg.line((cx - d, cy + d), (cx + d, cy - d), ink, 1.5, "");
            }
        }
    }
    for (c, label) in map.columns.iter().enumerate() {
        let x = left + (c as f64 + 0.5) * cell_w;
        let y = top + grid_h + 12.0;
        if slanted {
            svg.text(x, y, label, label_font, "end", "#000000", -45.0);
        } else {
            svg.text(x, y, label, label_font, "middle", "#000000", 0.0);
        }
    }

    // Colour bar: the log scale from centre / 10^half to centre · 10^half.
    let (bx, bw, by, bh) = (WIDTH - BAR + 16.0, 18.0, top, (height - top - 60.0).max(120.0));
    const STEPS: usize = 48;
    for k in 0..STEPS {
        let t = 1.0 - 2.0 * (k as f64 + 0.5) / STEPS as f64;
        svg.rect(bx, by + k as f64 * bh / STEPS as f64, bw, bh / STEPS as f64 + 0.5, &hex(diverging(t)), "");
    }
    svg.rect(bx, by, bw, bh, "none", r##" stroke="#787878" stroke-width="1""##);
    let bar_axis = YAxis {
        lo: map.centre * 10f64.powf(-half),
        hi: map.centre * 10f64.powf(half),
        log: true,
        top: by,
        bottom: by + bh,
    };
    for v in bar_axis.ticks() {
        let y = bar_axis.px(v);
        svg.line((bx + bw, y), (bx + bw + 4.0, y), "#000000", 1.0, "");
        svg.text(bx + bw + 7.0, y, &format_tick(v), 11.0, "start", "#000000", 0.0);
    }
    svg.text(bx + bw / 2.0, by + bh + 16.0, &map.value_label, 11.0, "middle", "#000000", 0.0);
    svg.text(bx + bw / 2.0, by + bh + 30.0, "log scale", 10.0, "middle", "#555555", 0.0);
    svg.rect(bx, by + bh + 40.0, 12.0, 12.0, DIVERGED_FILL, "");
    svg.text(bx + 16.0, by + bh + 46.0, "diverged", 10.0, "start", "#000000", 0.0);
    Ok(svg.finish())
}

/// The two in-cell lines of a heatmap cell: the value (or `n/a` / `div`) and `div N%`; a
/// cell with runs a plug-in failed: `failed` and `k/N`.
fn cell_text(cell: &HeatCell) -> (String, String) {
    if cell.failed.0 > 0 {
        return ("failed".into(), format!("{}/{}", cell.failed.0, cell.failed.1));
    }
    let positive = cell.value.is_finite() && cell.value > 0.0;
    let diverged = cell.diverged > 0.0;
    match (positive, diverged) {
        (true, true) => {
            (NumberStyle::FIGURE.significant(cell.value, 3), format!("div {:.0}%", 100.0 * cell.diverged))
        }
        (true, false) => (NumberStyle::FIGURE.significant(cell.value, 3), String::new()),
        (false, true) => ("div".into(), format!("{:.0}%", 100.0 * cell.diverged)),
        (false, false) => ("n/a".into(), String::new()),
    }
}

/// A y axis, linear or log, mapping values to pixels between `top` and `bottom`.
#[derive(Debug, Clone, Copy)]
struct YAxis {
    lo: f64,
    hi: f64,
    log: bool,
    top: f64,
    bottom: f64,
}

impl YAxis {
    /// An axis covering `values` (finite, and positive on a log axis) with some margin.
    fn covering(values: impl Iterator<Item = f64>, log: bool, top: f64, bottom: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let (lo, hi) = if !lo.is_finite() {
            if log { (1.0, 10.0) } else { (0.0, 1.0) }
        } else if log {
            let (a, b) = (lo.log10(), hi.log10());
            let pad = ((b - a) * 0.08).max(0.15);
            (10f64.powf(a - pad), 10f64.powf(b + pad))
        } else {
            let span = (hi - lo).max(1e-12 * hi.abs().max(1.0));
            let lo = if lo >= 0.0 { (lo - 0.08 * span).max(0.0) } else { lo - 0.08 * span };
            (lo, hi + 0.08 * span)
        };
        Self { lo, hi, log, top, bottom }
    }

    fn px(&self, v: f64) -> f64 {
        let f = if self.log {
            (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        self.bottom - f * (self.bottom - self.top)
    }

    fn contains(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }

    /// Tick values: powers of ten (with 2 and 5 when the range is under two decades) on a
    /// log axis, about six round steps on a linear one.
    fn ticks(&self) -> Vec<f64> {
        if self.log {
            let (a, b) = (self.lo.log10().floor() as i32, self.hi.log10().ceil() as i32);
            let decades = (self.hi / self.lo).log10();
            let steps: &[f64] = if decades < 1.0 {
                &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0]
            } else if decades <= 2.5 {
                &[1.0, 2.0, 5.0]
            } else {
                &[1.0]
            };
            let every = ((b - a) as usize / 8).max(1);
            let mut out = Vec::new();
            for e in (a..=b).step_by(every) {
                for s in steps {
                    let v = s * 10f64.powi(e);
                    if v >= self.lo && v <= self.hi {
                        out.push(v);
                    }
                }
            }
            out
        } else {
            let raw = (self.hi - self.lo) / 6.0;
            let magnitude = 10f64.powf(raw.log10().floor());
            let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * magnitude).find(|s| *s >= raw).unwrap_or(raw);
            let mut v = (self.lo / step).ceil() * step;
            let mut out = Vec::new();
            while v <= self.hi + 1e-9 * step {
                out.push(if v.abs() < 1e-12 * step { 0.0 } else { v });
                v += step;
            }
            out
        }
    }

    /// Grid lines and tick labels left of `x0`, across to `x1`, and the axis name.
    fn draw(&self, svg: &mut Svg, x0: f64, x1: f64, name: &str) {
        let ticks = self.ticks();
        for (v, label) in ticks.iter().zip(tick_labels(&ticks)) {
            let y = self.px(*v);
            svg.line((x0, y), (x1, y), "#E6E6E6", 1.0, "");
            svg.text(x0 - 5.0, y, &label, 12.0, "end", "#000000", 0.0);
        }
        svg.line((x0, self.top), (x0, self.bottom), "#000000", 1.0, "");
        svg.line((x0, self.bottom), (x1, self.bottom), "#000000", 1.0, "");
        let label = if self.log { format!("{name} (log scale)") } else { name.to_owned() };
        svg.text(16.0, (self.top + self.bottom) / 2.0, &label, 13.0, "middle", "#000000", -90.0);
    }
}
/// The labels of one axis's ticks in one style: [`format_tick`]'s, unless one of them needs
/// scientific notation, and then all of them are scientific (`1e2`, `1e4`, `1e6`, not `100`,
/// `10000`, `1e6`), to three significant digits.
fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let plain: Vec<String> = ticks.iter().map(|v| format_tick(*v)).collect();
    if !plain.iter().any(|t| t.contains('e')) {
        return plain;
    }
    ticks
        .iter()
        .map(|v| {
            if *v == 0.0 {
                return "0".into();
            }
            let rounded: f64 = format!("{v:.2e}").parse().unwrap_or(*v);
            format!("{rounded:e}")
        })
        .collect()
}

/// The dashed reference line of a point chart across `x0..x1`, labelled with its value unless
/// the label is empty; nothing when it lies off the axis.
fn reference_line(svg: &mut Svg, axis: &YAxis, (x0, x1): (f64, f64), reference: Option<&(String, f64)>) {
    if let Some((label, v)) = reference
        && axis.contains(*v)
    {
        let y = axis.px(*v);
        svg.line((x0, y), (x1, y), "#787878", 1.5, r#" stroke-dasharray="6 4""#);
        if !label.is_empty() {
            let text = format!("{label} {}", NumberStyle::FIGURE.significant(*v, 3));
            svg.text(x1 - 2.0, y - 8.0, &text, 11.0, "end", "#555555", 0.0);
        }
    }
}

/// A point's label under the axis at `x` (slanted when the labels do not fit side by side)
/// and, when some of its runs diverged, their share (written upright when `div NN%` is wider
/// than the point's `slot`).
fn point_label(
    svg: &mut Svg,
    axis: &YAxis,
    (x, slot): (f64, f64),
    (label, font): (&str, f64),
    diverged: f64,
    slanted: bool,
) {
    let label_y = axis.bottom + 14.0;
    if slanted {
        svg.text(x, label_y, label, font, "end", "#000000", -45.0);
    } else {
        svg.text(x, label_y, label, font, "middle", "#000000", 0.0);
    }
    if diverged > 0.0 {
        let text = format!("div {:.0}%", 100.0 * diverged);
        if text_width(&text, 11.0) + 4.0 > slot {
            // Too narrow side by side: upright along the point's slot, from the bottom up, so
            // that neighbouring labels never run into each other.
            svg.text(x + 4.0, axis.bottom - 6.0, &text, 11.0, "start", "#B2182B", -90.0);
        } else {
            let y = if slanted { axis.bottom - 10.0 } else { label_y + 15.0 };
            svg.text(x, y, &text, 11.0, "middle", "#B2182B", 0.0);
        }
    }
}

/// Draws one scenario's means as points with 95% CI error bars, one per estimator, each
/// in its palette colour, with the estimator names under the axis and `div N%` under a
/// name whose runs partly diverged; a point without a drawable mean is marked `n/a`. The
/// optional reference is a dashed grey line labelled at the right.
///
/// # Errors
/// [`Error::Usage`] if there is no point.
pub fn ci_chart_svg(chart: &CiChart) -> Result<String> {
    if chart.points.is_empty() {
        return Err(Error::Usage("CI chart: no points".into()));
    }
    const WIDTH: f64 = 560.0;
    const HEIGHT: f64 = 340.0;
    let (x0, x1) = (78.0, WIDTH - 16.0);
    let label_font = 12.0;
    let slot = (x1 - x0) / chart.points.len() as f64;
    let longest = chart.points.iter().map(|p| text_width(&p.label, label_font)).fold(0.0, f64::max);
    let slanted = longest + 4.0 > slot;
    let bottom_area = if slanted { longest * 0.72 + 30.0 } else { 40.0 };
    let mut values: Vec<f64> = Vec::new();
    for p in &chart.points {
        let ci = if p.ci95.is_finite() { p.ci95.abs() } else { 0.0 };
        values.extend([p.mean, p.mean - ci, p.mean + ci]);
    }
    if let Some((_, v)) = &chart.reference {
        values.push(*v);
    }
    let height = HEIGHT + bottom_area - 40.0;
    let axis = YAxis::covering(values.into_iter(), chart.log_y, 38.0, height - bottom_area);
    let mut svg = Svg::new(WIDTH, height);
    title(&mut svg, WIDTH, &chart.title);
    axis.draw(&mut svg, x0, x1, &chart.y_label);
    reference_line(&mut svg, &axis, (x0, x1), chart.reference.as_ref());
    for (i, p) in chart.points.iter().enumerate() {
        let x = x0 + (i as f64 + 0.5) * slot;
        let colour = palette_hex(p.colour);
        point_label(&mut svg, &axis, (x, slot), (&p.label, label_font), p.diverged, slanted);
        if !axis.contains(p.mean) {
            svg.text(x, axis.bottom - 24.0, "n/a", 12.0, "middle", "#555555", 0.0);
            continue;
        }
        let y = axis.px(p.mean);
        if p.ci95.is_finite() {
            let (lo, hi) = (p.mean - p.ci95.abs(), p.mean + p.ci95.abs());
            // On a log axis a lower end at or below zero runs to the bottom of the chart.
            let y_lo = if axis.contains(lo) { axis.px(lo).min(axis.bottom) } else { axis.bottom };
            let y_hi = axis.px(hi).max(axis.top);
            svg.line((x, y_lo), (x, y_hi), &colour, 2.0, "");
            for yy in [y_lo, y_hi] {
                svg.line((x - 6.0, yy), (x + 6.0, yy), &colour, 2.0, "");
            }
        }
        let ci = if p.ci95.is_finite() {
            format!(" ± {}", NumberStyle::FIGURE.significant(p.ci95.abs(), 2))
        } else {
            String::new()
        };
        svg.marker(
            x,
            y,
            5.0,
            p.colour,
            false,
            &format!("{}: {}{ci}", p.label, NumberStyle::FIGURE.significant(p.mean, 4)),
        );
    }
    Ok(svg.finish())
}

/// One estimator's value with an interval that need not be symmetric and may reach +∞ (a
/// median over seeds that counts diverged seeds as +∞, with its order-statistic interval),
/// in an [`IntervalChart`].
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalPoint {
    /// Category label (an estimator).
    pub label: String,
    /// Palette index of the colour.
    pub colour: usize,
    /// The value; +∞ is drawn as `∞` at the top of the chart.
    pub value: f64,
    /// Low end of the interval (not finite: no interval).
    pub low: f64,
    /// High end; +∞ runs the bar to the top of the chart and ends it in an arrow.
    pub high: f64,
    /// Share of runs that diverged, 0–1; above zero it is written under the label.
    pub diverged: f64,
    /// (k, N): k of the N runs failed by a plug-in; k > 0 draws no point, only `failed k/N`.
    pub failed: (usize, usize),
}

/// One scenario's values with (possibly one-sided infinite) intervals, one per estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalChart {
    /// Title above the chart.
    pub title: String,
    /// Name of the y axis, with its unit.
    pub y_label: String,
    /// The points, left to right.
    pub points: Vec<IntervalPoint>,
    /// A horizontal dashed reference line: its label (empty: none written) and value.
    pub reference: Option<(String, f64)>,
    /// A solid horizontal line for a lower bound (the Cramér–Rao bound of the scenario): its
    /// label (written at the left with the value) and value.
    pub bound: Option<(String, f64)>,
}

/// Draws [`IntervalChart`] on a log y axis: a point per estimator in its palette colour with
/// its interval as an error bar; an interval reaching +∞ runs to the top and ends in an
/// arrow, an infinite value is an `∞` at the top; `div N%` under a name whose runs partly
/// diverged, as in [`ci_chart_svg`].
///
/// # Errors
/// [`Error::Usage`] if there is no point.
pub fn interval_chart_svg(chart: &IntervalChart) -> Result<String> {
    if chart.points.is_empty() {
        return Err(Error::Usage("interval chart: no points".into()));
    }
    const WIDTH: f64 = 560.0;
    const HEIGHT: f64 = 320.0;
    let (x0, x1) = (78.0, WIDTH - 16.0);
    let label_font = 12.0;
    let slot = (x1 - x0) / chart.points.len() as f64;
    let longest = chart.points.iter().map(|p| text_width(&p.label, label_font)).fold(0.0, f64::max);
    let slanted = longest + 4.0 > slot;
    let bottom_area = if slanted { longest * 0.72 + 30.0 } else { 40.0 };
    let mut values: Vec<f64> =
        chart.points.iter().filter(|p| p.failed.0 == 0).flat_map(|p| [p.value, p.low, p.high]).collect();
    if let Some((_, v)) = &chart.reference {
        values.push(*v);
    }
    if let Some((_, v)) = &chart.bound {
        values.push(*v);
    }
    let height = HEIGHT + bottom_area - 40.0;
    // Room at the top for the arrows and `∞` marks.
    let axis = YAxis::covering(values.into_iter(), true, 64.0, height - bottom_area);
    let mut svg = Svg::new(WIDTH, height);
    title(&mut svg, WIDTH, &chart.title);
    axis.draw(&mut svg, x0, x1, &chart.y_label);
    // Arrowheads of intervals reaching +∞ point at `top`; an infinite value is written above.
    let top = axis.top - 12.0;
    reference_line(&mut svg, &axis, (x0, x1), chart.reference.as_ref());
    if let Some((label, v)) = &chart.bound
        && axis.contains(*v)
    {
        let y = axis.px(*v);
        svg.line((x0, y), (x1, y), "#2a7f62", 1.5, "");
        let text = format!("{label} {}", NumberStyle::FIGURE.significant(*v, 3));
        svg.text(x0 + 4.0, y + 14.0, &text, 11.0, "start", "#2a7f62", 0.0);
    }
    for (i, p) in chart.points.iter().enumerate() {
        let x = x0 + (i as f64 + 0.5) * slot;
        let colour = palette_hex(p.colour);
        if p.failed.0 > 0 {
            // No result to draw: the runs a plug-in failed, where the point would be.
            point_label(&mut svg, &axis, (x, slot), (&p.label, label_font), 0.0, slanted);
            let text = format!("failed {}/{}", p.failed.0, p.failed.1);
            svg.text(x, axis.bottom - 24.0, &text, 12.0, "middle", "#B2182B", 0.0);
            continue;
        }
        point_label(&mut svg, &axis, (x, slot), (&p.label, label_font), p.diverged, slanted);
        if axis.contains(p.low) {
            let y_lo = axis.px(p.low).min(axis.bottom);
            let y_hi = if p.high == f64::INFINITY { top + 6.0 } else { axis.px(p.high).max(axis.top) };
            svg.line((x, y_lo), (x, y_hi), &colour, 2.0, "");
            svg.line((x - 6.0, y_lo), (x + 6.0, y_lo), &colour, 2.0, "");
            if p.high == f64::INFINITY {
                let _ = writeln!(svg.out, r#"<path d="M{:.1},{:.1}l5,8h-10z" fill="{colour}"/>"#, x, top);
            } else {
                svg.line((x - 6.0, y_hi), (x + 6.0, y_hi), &colour, 2.0, "");
            }
        }
        let interval = if axis.contains(p.low) {
            format!(", interval {} to {}", NumberStyle::FIGURE.significant(p.low, 3), bound(p.high))
        } else {
            String::new()
        };
        let tip = format!("{}: {}{interval}", p.label, bound(p.value));
        if p.value == f64::INFINITY {
            let _ = writeln!(
                svg.out,
                r##"<text x="{x:.1}" y="{:.1}" font-size="17" text-anchor="middle" dominant-baseline="middle" fill="#B2182B"><title>{}</title>∞</text>"##,
                top - 10.0,
                esc(&tip)
            );
        } else if axis.contains(p.value) {
            svg.marker(x, axis.px(p.value), 5.0, p.colour, false, &tip);
        } else {
            svg.text(x, axis.bottom - 24.0, "n/a", 12.0, "middle", "#555555", 0.0);
        }
    }
    Ok(svg.finish())
}

fn bound(v: f64) -> String {
    if v == f64::INFINITY { "∞".into() } else { NumberStyle::FIGURE.significant(v, 4) }
}

/// Draws ANEES per filter and scenario on a log axis: the consistent band shaded green,
/// the expected value dashed, one marker per (filter, scenario) in the filter's colour,
/// offset sideways per filter so none hides another, a legend at the top. Values outside
/// the axis (not finite or not positive) are left out.
///
/// # Errors
/// [`Error::Usage`] if there is no scenario, a series' length differs from the scenario
/// count, or the band is not `0 < low ≤ high`.
pub fn consistency_svg(chart: &ConsistencyChart) -> Result<String> {
    let n = chart.scenarios.len();
    if n == 0 {
        return Err(Error::Usage("consistency chart: no scenarios".into()));
    }
    if let Some(s) = chart.series.iter().find(|s| s.values.len() != n) {
        return Err(Error::Usage(format!(
            "consistency chart: series `{}` has {} values for {n} scenarios",
            s.label,
            s.values.len()
        )));
    }
    let (band_lo, band_hi) = chart.band;
    if !(band_lo > 0.0 && band_lo <= band_hi && band_hi.is_finite()) {
        return Err(Error::Usage(format!(
            "consistency chart: band {band_lo}…{band_hi} is not 0 < low ≤ high"
        )));
    }
    const WIDTH: f64 = 900.0;
    let (x0, x1) = (78.0, WIDTH - 16.0);
    let label_font = 12.0;
    let slot = (x1 - x0) / n as f64;
    let longest = chart.scenarios.iter().map(|s| text_width(s, label_font)).fold(0.0, f64::max);
    let slanted = longest + 4.0 > slot;
    let bottom_area = if slanted { longest * 0.72 + 24.0 } else { 30.0 };
    // Legend: entries flow left to right in rows above the chart.
    let mut legend_rows = 1;
    let mut x = x0;
    for s in &chart.series {
        let w = 22.0 + text_width(&s.label, 12.0) + 14.0;
        if x + w > x1 && x > x0 {
            legend_rows += 1;
            x = x0;
        }
        x += w;
    }
    let top = 48.0 + 18.0 * legend_rows as f64;
    let height = top + 280.0 + bottom_area;
    let values =
        chart.series.iter().flat_map(|s| s.values.iter().copied()).chain([band_lo, band_hi, chart.expected]);
    let axis = YAxis::covering(values, true, top, height - bottom_area);
    let mut svg = Svg::new(WIDTH, height);
    title(&mut svg, WIDTH, &chart.title);
    axis.draw(&mut svg, x0, x1, "ANEES");
    let (yb_hi, yb_lo) = (axis.px(band_hi).max(axis.top), axis.px(band_lo).min(axis.bottom));
    svg.rect(x0, yb_hi, x1 - x0, (yb_lo - yb_hi).max(1.0), "#2CA02C", r#" fill-opacity="0.18""#);
    if axis.contains(chart.expected) {
        let y = axis.px(chart.expected);
        svg.line((x0, y), (x1, y), "#2CA02C", 1.5, r#" stroke-dasharray="6 4""#);
    }
    let (mut lx, mut ly) = (x0, 44.0);
    let band_text = format!(
        "consistent: {}–{} (95%), expected {}",
        NumberStyle::FIGURE.significant(band_lo, 3),
        NumberStyle::FIGURE.significant(band_hi, 3),
        format_tick(chart.expected)
    );
    svg.text(x1, 44.0 + 18.0 * legend_rows as f64 - 4.0, &band_text, 11.0, "end", "#2C7A2C", 0.0);
    for s in &chart.series {
        let w = 22.0 + text_width(&s.label, 12.0) + 14.0;
        if lx + w > x1 && lx > x0 {
            lx = x0;
            ly += 18.0;
        }
        svg.marker(lx + 8.0, ly, 5.0, s.colour, false, &s.label);
        svg.text(lx + 18.0, ly, &s.label, 12.0, "start", "#000000", 0.0);
        lx += w;
    }
    let count = chart.series.len().max(1) as f64;
    let step = (slot * 0.7 / count).min(14.0);
    for (c, scenario) in chart.scenarios.iter().enumerate() {
        let centre = x0 + (c as f64 + 0.5) * slot;
        if c > 0 {
            let xs = x0 + c as f64 * slot;
            svg.line((xs, axis.top), (xs, axis.bottom), "#F0F0F0", 1.0, "");
        }
        let label_y = axis.bottom + 14.0;
        if slanted {
            svg.text(centre, label_y, scenario, label_font, "end", "#000000", -45.0);
        } else {
            svg.text(centre, label_y, scenario, label_font, "middle", "#000000", 0.0);
        }
        for (k, s) in chart.series.iter().enumerate() {
            let v = s.values[c];
            if axis.contains(v) {
                let x = centre + (k as f64 - (count - 1.0) / 2.0) * step;
                let seeds = s.seeds.get(c).copied().unwrap_or(chart.seeds);
                let hollow = seeds < chart.seeds;
                let tooltip = format!(
                    "{} on {scenario}: ANEES {} over {seeds} of {}",
                    s.label,
                    NumberStyle::FIGURE.significant(v, 4),
                    crate::output::count(chart.seeds, "seed")
                );
                svg.marker(x, axis.px(v), 4.5, s.colour, hollow, &tooltip);
            }
        }
    }
    Ok(svg.finish())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::texts;
    use super::*;
    use crate::stats::anees_band;

    fn heatmap(columns: usize) -> ScoreHeatmap {
        let rows = vec!["ekf".to_owned(), "arekf".to_owned(), "a<b&c".to_owned()];
        let cells = (0..rows.len())
            .map(|r| {
                (0..columns)
                    .map(|c| match (r, c) {
                        (0, 1) => HeatCell { value: f64::INFINITY, diverged: 1.0, failed: (0, 0) },
                        (1, 0) => HeatCell { value: 0.25, diverged: 0.1, failed: (0, 0) },
                        _ => HeatCell {
                            value: 0.5 + (r * columns + c) as f64 * 0.3,
                            diverged: 0.0,
                            failed: (0, 0),
                        },
                    })
                    .collect()
            })
            .collect();
        ScoreHeatmap {
            title: "err_q / err_q(raw)".into(),
            value_label: "ratio to raw".into(),
            rows,
            columns: (0..columns).map(|c| format!("scenario_{c}")).collect(),
            cells,
            centre: 1.0,
        }
    }

    fn assert_svg(svg: &str) {
        assert!(svg.starts_with("<svg ") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("viewBox="));
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "non-finite number in the SVG");
        assert!(!svg.contains("http://") || svg.matches("http://").count() == 1, "only the xmlns");
        assert!(!svg.contains("<script") && !svg.contains("href"));
    }

    #[test]
    fn heatmap_colours_marks_and_escapes() {
        let svg = score_heatmap_svg(&heatmap(4)).unwrap();
        assert_svg(&svg);
        let t = texts(&svg);
        // Escaped names, in-cell values (3 significant digits), divergence marks.
        assert!(t.contains(&"a&lt;b&amp;c".to_owned()), "{t:?}");
        assert!(t.contains(&"0.250".to_owned()) && t.contains(&"div 10%".to_owned()), "{t:?}");
        assert!(t.contains(&"div".to_owned()) && t.contains(&"100%".to_owned()), "{t:?}");
        assert!(svg.contains(DIVERGED_FILL));
        // The centre is white-ish, below it blue, above it red: 0.5 (row 0, col 0) is bluish.
        let c = diverging((0.5f64).log10() / (0.5 + 11.0 * 0.3f64).log10().abs());
        assert!(c.2 > c.0, "{c:?}");
        assert_eq!(diverging(0.0), DIVERGING[2]);
        assert_eq!(diverging(-1.0), DIVERGING[0]);
        assert_eq!(diverging(1.0), DIVERGING[4]);
        // Tooltips carry the exact values.
        assert!(svg.contains("<title>arekf on scenario_0: 0.2500, diverged 10%</title>"), "{svg}");
        // The colour bar spans the largest log distance from the centre both ways (0.25 to
        // 4 here), with round ticks inside.
        for tick in ["0.5", "1", "2"] {
            assert!(t.contains(&tick.to_owned()), "{tick}: {t:?}");
        }
    }

    #[test]
    fn dense_heatmap_drops_numbers_and_slants_labels() {
        let svg = score_heatmap_svg(&heatmap(40)).unwrap();
        assert_svg(&svg);
        let t = texts(&svg);
        assert!(!t.contains(&"0.250".to_owned()), "numbers would overlap at 40 columns");
        assert!(svg.contains("rotate(-45"), "long column labels are slanted");
        // The diverged cell is still marked (a cross) and the tooltip still has the value.
        assert!(svg.contains("<title>arekf on scenario_0: 0.2500, diverged 10%</title>"));
        assert!(svg.contains(r##"stroke="#FFFFFF" stroke-width="1.5""##));
    }

    #[test]
    fn heatmap_rejects_bad_shape() {
        let mut map = heatmap(3);
        map.cells[1].pop();
        assert!(score_heatmap_svg(&map).unwrap_err().to_string().contains("3 rows × 3 columns"));
        map.cells.clear();
        map.rows.clear();
        assert!(score_heatmap_svg(&map).is_err());
        let mut map = heatmap(3);
        map.centre = 0.0;
        assert!(score_heatmap_svg(&map).is_err());
    }

    fn ci_chart(log_y: bool) -> CiChart {
        let point = |label: &str, colour, mean, ci95, diverged| CiPoint {
            label: label.into(),
            colour,
            mean,
            ci95,
            diverged,
        };
        CiChart {
            title: "nominal: est_rmse_q1".into(),
            y_label: "est_rmse_q1 [rad]".into(),
            log_y,
            points: vec![
                point("ekf", 0, 0.0096, 0.002, 0.0),
                point("arekf", 1, 0.016, 0.02, 0.25),
                point("huber", 2, f64::NAN, f64::NAN, 1.0),
            ],
            reference: Some(("raw".into(), 0.0314)),
        }
    }

    #[test]
    fn ci_chart_points_bars_reference() {
        for log_y in [false, true] {
            let svg = ci_chart_svg(&ci_chart(log_y)).unwrap();
            assert_svg(&svg);
            let t = texts(&svg);
            for text in ["ekf", "arekf", "huber", "div 25%", "div 100%", "n/a", "raw 0.0314"] {
                assert!(t.contains(&text.to_owned()), "{text} missing: {t:?}");
            }
            assert!(svg.contains("<title>arekf: 0.01600 ± 0.020</title>"), "{svg}");
            assert!(svg.contains(&palette_hex(1)), "arekf in its palette colour");
            // ekf's circle and arekf's square; no marker for the point without a mean.
            assert_eq!(svg.matches("<circle").count(), 1);
            assert!(svg.contains("<title>ekf: ") && svg.contains("<title>arekf: "));
            assert!(!svg.contains("<title>huber"), "no marker for the point without a mean");
            assert!(svg.contains("stroke-dasharray"));
            assert_eq!(log_y, t.iter().any(|s| s.ends_with("(log scale)")));
        }
        assert!(ci_chart_svg(&CiChart { points: vec![], ..ci_chart(false) }).is_err());
    }

    #[test]
    fn log_axis_ticks() {
        let axis = YAxis { lo: 0.5, hi: 3000.0, log: true, top: 0.0, bottom: 100.0 };
        assert_eq!(axis.ticks(), vec![1.0, 10.0, 100.0, 1000.0]);
        let axis = YAxis { lo: 0.3, hi: 4.0, log: true, top: 0.0, bottom: 100.0 };
        assert_eq!(axis.ticks(), vec![0.5, 1.0, 2.0]);
        assert!(
            (axis.px(1.0) - 100.0 * (1.0 - (1.0f64 / 0.3).log10() / (4.0f64 / 0.3).log10())).abs() < 1e-9
        );
        let axis = YAxis { lo: 0.0, hi: 1.0, log: false, top: 0.0, bottom: 100.0 };
        assert_eq!(axis.ticks(), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
    }

    /// Every built-in estimator (and a few plug-ins after them) has its own colour and
    /// marker pair, fixed by the registry whatever the report's other estimators; plug-ins
    /// follow in name order.
    #[test]
    fn styles_are_distinct_and_fixed_by_the_registry() {
        let registry = crate::registry::Registry::new();
        let registered: Vec<&str> = registry.names().collect();
        assert!(registered.len() >= 13, "{registered:?}");
        let mut all: Vec<String> = registered.iter().map(|s| s.to_string()).collect();
        all.extend(["exec:b".to_string(), "exec:a".to_string()]);
        let styles: Vec<(String, Marker)> = all
            .iter()
            .map(|e| {
                let i = style_index(&registered, &all, e);
                (palette_hex(i), marker_of(i))
            })
            .collect();
        for (i, a) in styles.iter().enumerate() {
            for b in &styles[i + 1..] {
                assert_ne!(a, b, "two estimators share a style");
            }
        }
        // The same estimator, the same style, in a report with fewer others.
        let few = vec!["vbr".to_string(), "ekf".to_string(), "exec:b".to_string()];
        for e in ["vbr", "ekf"] {
            assert_eq!(style_index(&registered, &few, e), style_index(&registered, &all, e));
        }
        assert_eq!(style_index(&registered, &all, "exec:a"), registered.len());
        assert_eq!(style_index(&registered, &all, "exec:b"), registered.len() + 1);
        assert_eq!(style_index(&registered, &few, "exec:b"), registered.len());
        // 20 colours and 7 markers: 140 distinct pairs.
        let pairs: std::collections::BTreeSet<(String, usize)> = (0..140)
            .map(|i| (palette_hex(i), MARKERS.iter().position(|m| *m == marker_of(i)).unwrap_or(99)))
            .collect();
        assert_eq!(pairs.len(), 140);
    }

    /// One tick style per axis: all plain, or all scientific when one needs it.
    #[test]
    fn tick_labels_share_one_style() {
        assert_eq!(tick_labels(&[0.01, 0.1, 1.0]), ["0.01", "0.1", "1"]);
        assert_eq!(tick_labels(&[1.0, 100.0, 10000.0, 1e6]), ["1e0", "1e2", "1e4", "1e6"]);
        assert_eq!(tick_labels(&[0.0, 2e5, 4e5]), ["0", "2e5", "4e5"]);
    }

    /// `div NN%` labels of narrow slots are written upright, so neighbours never overlap.
    #[test]
    fn divergence_labels_of_narrow_slots_are_upright() {
        let p = |i: usize| IntervalPoint {
            label: format!("filter{i}"),
            colour: i,
            value: f64::INFINITY,
            low: 0.1,
            high: f64::INFINITY,
            diverged: 1.0,
            failed: (0, 0),
        };
        let chart = IntervalChart {
            title: "s".into(),
            y_label: "err_q [rad]".into(),
            points: (0..13).map(p).collect(),
            reference: None,
            bound: None,
        };
        let svg = interval_chart_svg(&chart).expect("draws");
        let upright = svg.lines().filter(|l| l.contains(">div 100%<") && l.contains("rotate(-90")).count();
        assert_eq!(upright, 13, "{svg}");
        let chart = IntervalChart { points: (0..3).map(p).collect(), ..chart };
        let svg = interval_chart_svg(&chart).expect("draws");
        assert!(svg.lines().filter(|l| l.contains(">div 100%<")).all(|l| !l.contains("rotate")));
    }

    #[test]
    fn consistency_chart_band_and_every_marker() {
        let chart = ConsistencyChart {
            title: "consistency".into(),
            scenarios: vec!["nominal".into(), "paper".into(), "realistic".into()],
            series: vec![
                ConsistencySeries {
                    label: "ekf".into(),
                    colour: 0,
                    values: vec![4.1, 5.1e5, 4000.0],
                    seeds: vec![20; 3],
                },
                ConsistencySeries {
                    label: "arekf".into(),
                    colour: 1,
                    values: vec![3.9, 1.0e4, f64::NAN],
                    seeds: vec![20, 1, 0],
                },
            ],
            band: anees_band(4, 20).unwrap(),
            seeds: 20,
            expected: 4.0,
        };
        let svg = consistency_svg(&chart).unwrap();
        assert_svg(&svg);
        // ekf's circles (3 finite values + its legend entry), arekf's squares (2 + 1).
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(
            svg.matches(r#"<rect x="#).count() - svg.matches("<rect x=\"0\" y=\"0\"").count(),
            4,
            "3 squares and the band"
        );
        assert!(svg.contains("<title>ekf on paper: ANEES 5.100e5 over 20 of 20 seeds</title>"), "{svg}");
        // arekf on paper averages 1 seed of the band's 20: hollow, in its colour.
        let hollow = r##"fill="#FFFFFF" stroke="#D62728" stroke-width="2"><title>arekf on paper: ANEES 10000 over 1 of 20 seeds"##;
        assert!(svg.contains(hollow), "{svg}");
        assert_eq!(svg.matches(r##"fill="#FFFFFF" stroke="#D62728""##).count(), 1, "only that one is hollow");
        assert!(svg.contains(r#"fill-opacity="0.18""#), "the band is drawn");
        let t = texts(&svg);
        assert!(t.iter().any(|s| s.starts_with("consistent: 2.86–5.33 (95%)")), "{t:?}");
        assert!(t.contains(&"ANEES (log scale)".to_owned()));
        let mut bad = chart.clone();
        bad.series[1].values.pop();
        assert!(consistency_svg(&bad).unwrap_err().to_string().contains("`arekf` has 2 values for 3"));
        let mut bad = chart;
        bad.band = (0.0, 1.0);
        assert!(consistency_svg(&bad).is_err());
    }
}
