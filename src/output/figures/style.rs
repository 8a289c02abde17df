//! Shared style of every figure: the palette, margins and label areas, the viridis colour
//! map, an axis with ticks at given positions, and number formatting for labels.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::format::NumberStyle;

/// One colour per estimator: the "tab10" palette (its first nine in the order the figures have
/// always used, then its grey) and ten darker or lighter hues far from those, 20 in all. The
/// suite's report picks an estimator's entry by its place in the registry ([`super::suite::
/// style_index`]), the run and sweep figures by sorted name; past 20 the colours repeat, with
/// another marker ([`MARKERS`]).
pub(super) const PALETTE: [RGBColor; 20] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
    RGBColor(57, 59, 121),
    RGBColor(99, 121, 57),
    RGBColor(140, 109, 49),
    RGBColor(132, 60, 57),
    RGBColor(123, 65, 115),
    RGBColor(0, 0, 0),
    RGBColor(231, 186, 82),
    RGBColor(107, 174, 214),
    RGBColor(116, 196, 118),
    RGBColor(156, 158, 222),
];

/// The marker shapes of the suite's charts, so that estimators stay apart in grey-scale print:
/// entry i % 7 for style index i (7 and 20 are coprime, so no two of the first 140 indices share
/// both colour and marker).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Marker {
    Circle,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    Plus,
    Cross,
}

/// [`Marker`]s in the order style indices take them.
pub(super) const MARKERS: [Marker; 7] = [
    Marker::Circle,
    Marker::Square,
    Marker::TriangleUp,
    Marker::Diamond,
    Marker::TriangleDown,
    Marker::Plus,
    Marker::Cross,
];

/// Margin around each chart, in SVG pixels.
pub(super) const MARGIN: u32 = 12;
/// Height of the area below a chart for tick labels and `t [s]`, in SVG pixels.
pub(super) const X_LABEL_AREA: u32 = 45;
/// Width of the area left of a chart for tick labels and the axis name, in SVG pixels.
pub(super) const Y_LABEL_AREA: u32 = 80;
/// Fill of a heatmap cell without a finite mean.
pub(super) const MISSING_GREY: RGBColor = RGBColor(200, 200, 200);
/// Anchors of the viridis colour map, evenly spaced from low to high.
pub(super) const VIRIDIS: [RGBColor; 5] = [
    RGBColor(68, 1, 84),
    RGBColor(59, 82, 139),
    RGBColor(33, 145, 140),
    RGBColor(94, 201, 98),
    RGBColor(253, 231, 37),
];

/// A linear `f64` axis with ticks exactly at the given positions (plotters'
/// `WithKeyPoints` does not take a label formatter on an `f64` axis).
#[derive(Debug, Clone)]
pub(super) struct TickedAxis {
    pub(super) range: std::ops::Range<f64>,
    pub(super) ticks: Vec<f64>,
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

/// A number for a label: four significant digits in the figures' style
/// ([`NumberStyle::FIGURE`]: scientific notation outside 1e-3–1e5, `n/a` when not finite).
pub(super) fn format_value(v: f64) -> String {
    NumberStyle::FIGURE.significant(v, 4)
}

/// A tick label: like [`format_value`], without trailing zeros (`0.15`, not `0.1500`).
pub(super) fn format_tick(v: f64) -> String {
    let text = format_value(v);
    let trim = |m: &str| {
        if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.').to_owned() } else { m.to_owned() }
    };
    match text.split_once('e') {
        // `1.000e6` reads `1e6`.
        Some((mantissa, exp)) => format!("{}e{exp}", trim(mantissa)),
        None => trim(&text),
    }
}

/// `lo..hi` itself if it has a usable width, else a small range around it; `0..1` if
/// either end is not finite.
pub(super) fn widen(lo: f64, hi: f64) -> (f64, f64) {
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
pub(super) fn thin_ticks(ticks: &[(f64, String)], range: &std::ops::Range<f64>, plot_width: f64) -> Vec<f64> {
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
pub(super) fn tick_label(ticks: &[(f64, String)], v: f64) -> String {
    ticks
        .iter()
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map(|(_, label)| label.clone())
        .unwrap_or_default()
}

/// Font size of a grid figure's title: 20 px, smaller for a long title so that it fits.
pub(super) fn title_font(title: &str) -> f64 {
    let length = title.chars().count().max(1) as f64;
    (20.0 * 84.0 / length).clamp(11.0, 20.0)
}

/// The viridis colour of `t` in 0–1 (clamped).
pub(super) fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let scaled = t * (VIRIDIS.len() - 1) as f64;
    let i = (scaled.floor() as usize).min(VIRIDIS.len() - 2);
    let f = scaled - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + f * (f64::from(y) - f64::from(x))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white, whichever reads better on `fill`.
pub(super) fn text_colour_on(fill: RGBColor) -> RGBColor {
    let luminance = 0.299 * f64::from(fill.0) + 0.587 * f64::from(fill.1) + 0.114 * f64::from(fill.2);
    if luminance > 140.0 { BLACK } else { WHITE }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn style_helpers() {
        assert_eq!(format_value(0.123456), "0.1235");
        assert_eq!(format_value(12.0), "12.00");
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(f64::NAN), "n/a");
        assert_eq!(format_value(2.5e-5), "2.500e-5");
        assert_eq!(format_tick(0.15), "0.15");
        assert_eq!(format_tick(2.0), "2");
        assert_eq!(format_tick(1e6), "1e6");
        assert_eq!(format_tick(2.5e-5), "2.5e-5");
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
