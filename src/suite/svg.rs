//! The suite report's charts as inline SVG strings (plain string building: no external
//! references, no fonts or scripts to load). Self-contained so that it can move to the shared
//! figures code unchanged.

use std::fmt::Write as _;

/// One colour per estimator ("tab10", as the trace figures), by position in sorted name order.
const PALETTE: [&str; 9] =
    ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"];

/// Colour of estimator `name` among `all` (sorted by name, so a name keeps its colour).
pub(crate) fn colour(all: &[String], name: &str) -> &'static str {
    let mut sorted: Vec<&String> = all.iter().collect();
    sorted.sort();
    PALETTE[sorted.iter().position(|e| *e == name).unwrap_or(0) % PALETTE.len()]
}

/// Escapes text for HTML and SVG content and attribute values.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// `v` with `digits` significant digits, without exponent for 1e-4 ≤ |v| < 1e5; `∞`, `—` (NaN).
pub(crate) fn sig(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "—".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "∞".into() } else { "−∞".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..5).contains(&mag) {
        return format!("{:.*e}", digits.saturating_sub(1), v);
    }
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Ticks for a log axis over [lo, hi] (both > 0): decades, plus 2 and 5 when the axis spans
/// under two decades.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mults: &[f64] = if b - a <= 2 { &[1.0, 2.0, 5.0] } else { &[1.0] };
    let step = ((b - a) as usize).div_ceil(8).max(1);
    let mut t = Vec::new();
    for e in (a..=b).step_by(step) {
        for m in mults {
            let v = m * 10f64.powi(e);
            if v >= lo * 0.999 && v <= hi * 1.001 {
                t.push(v);
            }
        }
    }
    t
}

/// A log-scale x axis mapping [lo, hi] to pixels [x0, x1].
#[derive(Debug, Clone, Copy)]
struct LogAxis {
    lo: f64,
    hi: f64,
    x0: f64,
    x1: f64,
}

impl LogAxis {
    /// An axis over the finite positive values of `vals`, padded; (0.1, 10) if none.
    fn over(vals: impl Iterator<Item = f64>, x0: f64, x1: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for v in vals.filter(|v| v.is_finite() && *v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = (0.1, 10.0);
        }
        if hi / lo < 3.0 {
            let mid = (hi * lo).sqrt();
            (lo, hi) = (mid / 1.8, mid * 1.8);
        }
        Self { lo: lo / 1.25, hi: hi * 1.25, x0, x1 }
    }

    fn x(&self, v: f64) -> f64 {
        let f = (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln());
        self.x0 + f.clamp(0.0, 1.0) * (self.x1 - self.x0)
    }

    /// Grid lines and tick labels from y0 to y1, labels below y1.
    fn draw(&self, s: &mut String, y0: f64, y1: f64) {
        for t in log_ticks(self.lo, self.hi) {
            let x = self.x(t);
            let _ = write!(
                s,
                r##"<line x1="{x:.1}" y1="{y0:.1}" x2="{x:.1}" y2="{y1:.1}" stroke="#e3e3e3"/><text x="{x:.1}" y="{:.1}" class="tick" text-anchor="middle">{}</text>"##,
                y1 + 13.0,
                sig(t, 1)
            );
        }
    }
}

/// Diverging colour of log10(ratio) on [-1.5, 1.5]: blue below 1 (better than raw), white at
/// 1, red above.
pub(crate) fn ratio_colour(ratio: f64) -> String {
    let f = (ratio.log10() / 1.5).clamp(-1.0, 1.0);
    let (white, blue, red) = ((247.0, 247.0, 247.0), (33.0, 102.0, 172.0), (178.0, 24.0, 43.0));
    let to = if f < 0.0 { blue } else { red };
    let a = f.abs();
    let mix = |w: f64, t: f64| (w + (t - w) * a).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(white.0, to.0), mix(white.1, to.1), mix(white.2, to.2))
}

/// One heatmap cell.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    /// err_q / err_q(raw); +∞ (or NaN) when not finite.
    pub ratio: f64,
    /// Share of diverged seeds.
    pub diverged: f64,
}

/// Heatmap rows × columns of ratios on a log colour scale; a diverged headline is a dark
/// cell marked ∞, some diverged seeds a corner triangle.
pub(crate) fn heatmap(rows: &[String], cols: &[String], cells: &[Vec<Cell>]) -> String {
    let (cw, ch, left, top) = (64.0, 30.0, 96.0, 104.0);
    let legend_h = 56.0;
    let w = left + cw * cols.len() as f64 + 8.0;
    let h = top + ch * rows.len() as f64 + legend_h;
    let mut s = format!(
        r#"<svg viewBox="0 0 {w:.0} {h:.0}" width="{w:.0}" class="chart" role="img" aria-label="heatmap of err_q relative to raw">"#
    );
    for (j, c) in cols.iter().enumerate() {
        let x = left + cw * (j as f64 + 0.5);
        let _ = write!(
            s,
            r#"<text transform="translate({x:.1},{:.1}) rotate(-40)" class="lab">{}</text>"#,
            top - 6.0,
            esc(c)
        );
    }
    for (i, r) in rows.iter().enumerate() {
        let y = top + ch * i as f64;
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" class="lab" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + ch / 2.0 + 4.0,
            esc(r)
        );
        for (j, cell) in cells[i].iter().enumerate() {
            let x = left + cw * j as f64;
            let finite = cell.ratio.is_finite() && cell.ratio > 0.0;
            let (fill, label, ink) = if finite {
                let f = cell.ratio.log10().abs();
                (ratio_colour(cell.ratio), sig(cell.ratio, 2), if f > 0.9 { "#fff" } else { "#222" })
            } else {
                ("#3a3a3a".to_string(), "∞".to_string(), "#fff")
            };
            let tip = if finite {
                format!(
                    "{} in {}: {} × raw, {:.0}% diverged",
                    r,
                    cols[j],
                    sig(cell.ratio, 3),
                    cell.diverged * 100.0
                )
            } else {
                format!("{} in {}: diverged in {:.0}% of seeds", r, cols[j], cell.diverged * 100.0)
            };
            let _ = write!(
                s,
                r##"<g><title>{}</title><rect x="{x:.1}" y="{y:.1}" width="{cw:.1}" height="{ch:.1}" fill="{fill}" stroke="#fff"/><text x="{:.1}" y="{:.1}" class="cell" text-anchor="middle" fill="{ink}">{label}</text>"##,
                esc(&tip),
                x + cw / 2.0,
                y + ch / 2.0 + 4.0
            );
            if finite && cell.diverged > 0.0 {
                let _ = write!(s, r##"<path d="M{:.1},{y:.1}h-11l11,11z" fill="#111"/>"##, x + cw - 1.0);
            }
            s.push_str("</g>");
        }
    }
    // Legend: the colour scale, then the two markers.
    let ly = top + ch * rows.len() as f64 + 22.0;
    let (lx, lw) = (left, 240.0);
    s.push_str(r#"<defs><linearGradient id="rdbu" x1="0" x2="1" y1="0" y2="0">"#);
    for k in 0..=6 {
        let r = 10f64.powf(-1.5 + 0.5 * k as f64);
        let _ = write!(s, r#"<stop offset="{:.3}" stop-color="{}"/>"#, k as f64 / 6.0, ratio_colour(r));
    }
    let _ = write!(
        s,
        r##"</linearGradient></defs><rect x="{lx:.1}" y="{ly:.1}" width="{lw:.1}" height="10" fill="url(#rdbu)" stroke="#bbb"/>"##
    );
    for (r, lab) in
        [(10f64.powf(-1.5), "≤0.03"), (0.1, "0.1"), (1.0, "1 = raw"), (10.0, "10"), (10f64.powf(1.5), "≥30")]
    {
        let x = lx + lw * (r.log10() + 1.5) / 3.0;
        let _ = write!(
            s,
            r#"<text x="{x:.1}" y="{:.1}" class="tick" text-anchor="middle">{lab}</text>"#,
            ly + 23.0
        );
    }
    let mx = lx + lw + 30.0;
    let _ = write!(
        s,
        r##"<rect x="{mx:.1}" y="{:.1}" width="16" height="16" fill="#3a3a3a"/><text x="{:.1}" y="{:.1}" class="tick" fill="#fff" text-anchor="middle">∞</text><text x="{:.1}" y="{:.1}" class="tick">diverged in half the seeds or more</text>"##,
        ly - 3.0,
        mx + 8.0,
        ly + 9.0,
        mx + 22.0,
        ly + 9.0
    );
    let mx2 = mx + 232.0;
    let _ = write!(
        s,
        r##"<rect x="{mx2:.1}" y="{:.1}" width="16" height="16" fill="#f7f7f7" stroke="#bbb"/><path d="M{:.1},{:.1}h-9l9,9z" fill="#111"/><text x="{:.1}" y="{:.1}" class="tick">some seeds diverged</text>"##,
        ly - 3.0,
        mx2 + 16.0,
        ly - 3.0,
        mx2 + 22.0,
        ly + 9.0
    );
    s.push_str("</svg>");
    s
}

/// One estimator's line in a per-scenario chart.
#[derive(Debug, Clone)]
pub(crate) struct CiItem {
    /// Estimator.
    pub name: String,
    /// Its colour.
    pub colour: &'static str,
    /// The median.
    pub median: f64,
    /// Interval low and high (high may be +∞).
    pub lo: f64,
    /// High end.
    pub hi: f64,
    /// Diverged seeds and seeds.
    pub diverged: (usize, usize),
}

/// Dots (median) and whiskers (interval) per estimator on a log axis; an interval that runs to
/// +∞ ends in an arrow, a headline of +∞ is written out.
pub(crate) fn ci_chart(items: &[CiItem], unit: &str) -> String {
    let (w, left, right, row, top) = (420.0, 78.0, 64.0, 20.0, 8.0);
    let h = top + row * items.len() as f64 + 30.0;
    let axis = LogAxis::over(items.iter().flat_map(|i| [i.median, i.lo, i.hi]), left, w - right);
    let mut s = format!(
        r#"<svg viewBox="0 0 {w:.0} {h:.0}" class="chart small" role="img" aria-label="median err_q per estimator with 95% interval">"#
    );
    let y_end = top + row * items.len() as f64;
    axis.draw(&mut s, top, y_end);
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" class="tick" text-anchor="end">{}</text>"#,
        w - right,
        y_end + 26.0,
        esc(unit)
    );
    for (k, it) in items.iter().enumerate() {
        let y = top + row * (k as f64 + 0.5);
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" class="lab" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + 4.0,
            esc(&it.name)
        );
        let c = it.colour;
        if it.lo.is_finite() {
            let (x0, x1) = (axis.x(it.lo), if it.hi.is_finite() { axis.x(it.hi) } else { w - right + 10.0 });
            let _ = write!(
                s,
                r#"<line x1="{x0:.1}" y1="{y:.1}" x2="{x1:.1}" y2="{y:.1}" stroke="{c}" stroke-width="2"/>"#
            );
            if it.hi.is_finite() {
                let _ = write!(
                    s,
                    r#"<line x1="{x1:.1}" y1="{:.1}" x2="{x1:.1}" y2="{:.1}" stroke="{c}"/>"#,
                    y - 4.0,
                    y + 4.0
                );
            } else {
                let _ = write!(s, r#"<path d="M{:.1},{:.1}l6,4l-6,4z" fill="{c}"/>"#, x1, y - 4.0);
            }
            let _ = write!(
                s,
                r#"<line x1="{x0:.1}" y1="{:.1}" x2="{x0:.1}" y2="{:.1}" stroke="{c}"/>"#,
                y - 4.0,
                y + 4.0
            );
        }
        if it.median.is_finite() {
            let _ = write!(
                s,
                r##"<circle cx="{:.1}" cy="{y:.1}" r="4" fill="{c}" stroke="#fff"/>"##,
                axis.x(it.median)
            );
        }
        let (d, n) = it.diverged;
        let note = if !it.median.is_finite() {
            format!("∞ ({d}/{n} div.)")
        } else if d > 0 {
            format!("{d}/{n} div.")
        } else {
            String::new()
        };
        if !note.is_empty() {
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{:.1}" class="tick warn">{}</text>"#,
                w - right + 14.0,
                y + 4.0,
                esc(&note)
            );
        }
    }
    s.push_str("</svg>");
    s
}

/// One filter's ANEES in one scenario.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AneesPoint {
    /// Row (scenario index).
    pub row: usize,
    /// Series (filter index into the legend).
    pub series: usize,
    /// Mean ANEES over completed seeds.
    pub anees: f64,
}

/// ANEES per scenario (rows) and filter (markers) on a log axis, with each row's 95% band of
/// a consistent filter shaded and the value 1 marked.
pub(crate) fn anees_chart(
    rows: &[String],
    bands: &[(f64, f64)],
    series: &[(String, &'static str)],
    points: &[AneesPoint],
) -> String {
    let (w, left, right, row, top) = (900.0, 110.0, 24.0, 22.0, 34.0);
    let h = top + row * rows.len() as f64 + 30.0;
    let vals = points.iter().map(|p| p.anees).chain(bands.iter().flat_map(|b| [b.0, b.1])).chain([1.0]);
    let mut axis = LogAxis::over(vals, left, w - right);
    axis.hi = axis.hi.min(1e6);
    let mut s = format!(
        r#"<svg viewBox="0 0 {w:.0} {h:.0}" class="chart" role="img" aria-label="ANEES per filter and scenario">"#
    );
    // Legend.
    let mut lx = left;
    for (name, c) in series {
        let _ = write!(
            s,
            r##"<circle cx="{:.1}" cy="12" r="5" fill="{c}" stroke="#fff"/><text x="{:.1}" y="16" class="lab">{}</text>"##,
            lx + 5.0,
            lx + 14.0,
            esc(name)
        );
        lx += 24.0 + 7.5 * name.chars().count() as f64;
    }
    let _ = write!(
        s,
        r##"<rect x="{lx:.1}" y="6" width="18" height="12" fill="#d9ead3"/><text x="{:.1}" y="16" class="lab">95% band of a consistent filter</text>"##,
        lx + 24.0
    );
    let y_end = top + row * rows.len() as f64;
    for (i, r) in rows.iter().enumerate() {
        let y = top + row * i as f64;
        if i % 2 == 1 {
            let _ = write!(
                s,
                r##"<rect x="{left:.1}" y="{y:.1}" width="{:.1}" height="{row:.1}" fill="#fafafa"/>"##,
                w - right - left
            );
        }
        if let Some(&(lo, hi)) = bands.get(i)
            && lo.is_finite()
            && hi.is_finite()
        {
            let (x0, x1) = (axis.x(lo), axis.x(hi));
            let _ = write!(
                s,
                r##"<rect x="{x0:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#d9ead3"/>"##,
                y + 2.0,
                (x1 - x0).max(1.0),
                row - 4.0
            );
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" class="lab" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + row / 2.0 + 4.0,
            esc(r)
        );
    }
    axis.draw(&mut s, top, y_end);
    let x1 = axis.x(1.0);
    let _ = write!(
        s,
        r##"<line x1="{x1:.1}" y1="{top:.1}" x2="{x1:.1}" y2="{y_end:.1}" stroke="#6a6a6a" stroke-dasharray="3,3"/>"##
    );
    let n = series.len().max(1) as f64;
    for p in points.iter().filter(|p| p.anees.is_finite() && p.anees > 0.0) {
        let y = top + row * p.row as f64 + 4.0 + (row - 8.0) * (p.series as f64 + 0.5) / n;
        let (name, c) = &series[p.series];
        let clipped = p.anees > axis.hi;
        let x = axis.x(p.anees);
        let _ = write!(
            s,
            r##"<g><title>{}: ANEES {}</title>{}</g>"##,
            esc(&format!("{} in {}", name, rows[p.row])),
            sig(p.anees, 3),
            if clipped {
                format!(r#"<path d="M{:.1},{:.1}l6,4l-6,4z" fill="{c}"/>"#, x - 6.0, y - 4.0)
            } else {
                format!(
                    r##"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="{c}" stroke="#fff" stroke-width="0.8"/>"##
                )
            }
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" class="tick" text-anchor="end">ANEES (log scale; 1 = consistent)</text>"#,
        w - right,
        y_end + 27.0
    );
    s.push_str("</svg>");
    s
}
