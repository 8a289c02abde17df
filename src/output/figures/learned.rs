//! What the filters learned, against the truth: for every trace with a disturbance estimate
//! (`d1_hat`, `d2_hat` next to `d1_lump`, `d2_lump`, the lumped disturbance computed from the
//! true motion) or a payload estimate (`m2_hat` next to `m2_true`), one SVG
//! `DIR/figures/{trace name}_learned.svg` with one panel per quantity: the estimate as a line,
//! the truth as a grey line under it (with a payload state, d̂ is compared with the injected
//! load torque, since the payload's torques are then m̂2's).

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::style::{MARGIN, PALETTE, X_LABEL_AREA};
use super::write_atomically;
use crate::{Error, Result};

/// (estimate column, truth column, axis label) without a payload state: d̂ against the lumped
/// disturbance.
const PANELS: [(&str, &str, &str); 3] = [
    ("d1_hat", "d1_lump", "joint 1 torque [N m]: d̂1 vs lumped d1"),
    ("d2_hat", "d2_lump", "joint 2 torque [N m]: d̂2 vs lumped d2"),
    ("m2_hat", "m2_true", "payload [kg]: m̂2 vs true m2"),
];

/// With a payload state the payload's torques are m̂2's, so d̂ is compared with the injected
/// load torque d.
const PANELS_WITH_M2: [(&str, &str, &str); 3] = [
    ("d1_hat", "d1", "joint 1 torque [N m]: d̂1 vs injected d1"),
    ("d2_hat", "d2", "joint 2 torque [N m]: d̂2 vs injected d2"),
    ("m2_hat", "m2_true", "payload [kg]: m̂2 vs true m2"),
];

/// Draws the learned-quantity figure of every trace in `DIR/traces/` that has one; returns
/// the paths written (none when no trace has such columns).
///
/// # Errors
/// [`Error::Io`] when a trace cannot be read or a figure cannot be written; [`Error::Usage`]
/// for a malformed trace.
pub(super) fn plot_learned(dir: &Path) -> Result<Vec<PathBuf>> {
    let traces_dir = dir.join("traces");
    let mut files: Vec<PathBuf> = fs::read_dir(&traces_dir)
        .map_err(|e| Error::io(&traces_dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    let mut written = Vec::new();
    for path in files {
        let malformed = |m: String| Error::Usage(format!("{}: {m}", path.display()));
        let mut reader = csv::Reader::from_path(&path).map_err(|e| malformed(e.to_string()))?;
        let headers = reader.headers().map_err(|e| malformed(e.to_string()))?.clone();
        let col = |name: &str| headers.iter().position(|h| h == name);
        let Some(t_col) = col("t") else { continue };
        let table: Vec<(String, String, String)> = if headers.iter().any(|h| h.starts_with("d_hat_")) {
            joint_panels(&headers)
        } else {
            let table = if col("m2_hat").is_some() { &PANELS_WITH_M2 } else { &PANELS };
            table.iter().map(|(e, t, l)| ((*e).to_owned(), (*t).to_owned(), (*l).to_owned())).collect()
        };
        let panels: Vec<(usize, usize, &str)> =
            table.iter().filter_map(|(e, t, label)| Some((col(e)?, col(t)?, label.as_str()))).collect();
        if panels.is_empty() {
            continue;
        }
        let mut series: Vec<Series> = vec![(Vec::new(), Vec::new()); panels.len()];
        for record in reader.records() {
            let record = record.map_err(|e| malformed(e.to_string()))?;
            let num = |i: usize| record.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
            let t = num(t_col);
            for ((e, tr, _), (est, truth)) in panels.iter().zip(&mut series) {
                let (a, b) = (num(*e), num(*tr));
                if t.is_finite() && a.is_finite() {
                    est.push((t, a));
                }
                if t.is_finite() && b.is_finite() {
                    truth.push((t, b));
                }
            }
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("trace");
        let out = dir.join("figures").join(format!("{stem}_learned.svg"));
        fs::create_dir_all(dir.join("figures")).map_err(|e| Error::io(&out, e))?;
        let labels: Vec<&str> = panels.iter().map(|p| p.2).collect();
        let svg = render(stem, &labels, &series)
            .map_err(|e| Error::io(&out, io::Error::other(format!("drawing failed: {e}"))))?;
        write_atomically(&out, svg.as_bytes())?;
        written.push(out);
    }
    Ok(written)
}

/// The panels of the trace of an arm with n joints whose header is `headers`: per joint d̂
/// against the injected load torque (`d_hat_<joint>`, `d_<joint>`), then the end-effector mass
/// m̂2 against the plant's (`m2_hat`, `m2_true`) where the trace has them.
fn joint_panels(headers: &csv::StringRecord) -> Vec<(String, String, String)> {
    let mut panels: Vec<(String, String, String)> = headers
        .iter()
        .filter_map(|h| h.strip_prefix("d_hat_"))
        .map(|j| (format!("d_hat_{j}"), format!("d_{j}"), format!("{j} torque [N m]: d̂ vs injected d")))
        .collect();
    panels.push(("m2_hat".into(), "m2_true".into(), "end-effector mass [kg]: m̂2 vs true".into()));
    panels
}

type Series = (Vec<(f64, f64)>, Vec<(f64, f64)>);

fn render(
    title: &str,
    labels: &[&str],
    series: &[Series],
) -> std::result::Result<String, Box<dyn std::error::Error>> {
    let mut svg = String::new();
    {
        let height = 40 + 260 * u32::try_from(series.len()).unwrap_or(1);
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(&format!("learned vs truth ({title})"), ("sans-serif", 22))?;
        let areas = body.split_evenly((series.len().max(1), 1));
        for ((label, (est, truth)), area) in labels.iter().zip(series).zip(&areas) {
            let pts = est.iter().chain(truth.iter());
            let (mut x0, mut x1, mut y0, mut y1) =
                (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for &(x, y) in pts {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
            if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
                (x0, x1) = (0.0, 1.0);
            }
            if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
                let c = if y0.is_finite() { y0 } else { 0.0 };
                (y0, y1) = (c - 1.0, c + 1.0);
            }
            let pad = 0.08 * (y1 - y0);
            let mut chart = ChartBuilder::on(area)
                .margin(MARGIN)
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + 3.0 * pad))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(*label)
                .axis_desc_style(("sans-serif", 15))
                .label_style(("sans-serif", 13))
                .draw()?;
            let grey =
                ShapeStyle { color: RGBColor(150, 150, 150).to_rgba(), filled: false, stroke_width: 1 };
            chart
                .draw_series(LineSeries::new(truth.iter().copied(), grey))?
                .label("truth")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            let colour = ShapeStyle { color: PALETTE[0].to_rgba(), filled: false, stroke_width: 2 };
            chart
                .draw_series(LineSeries::new(est.iter().copied(), colour))?
                .label("estimate")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font(("sans-serif", 13))
                .draw()?;
        }
        root.present()?;
    }
    Ok(svg)
}
