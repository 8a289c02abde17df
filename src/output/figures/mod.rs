//! SVG figures: the paper's Figs. 2–7 drawn from the per-run trace CSVs that
//! `run --traces` writes into `DIR/traces/` ([`plot_traces`]), figures of one metric over a
//! sweep's grid drawn from its grid statistics ([`plot_grid`]), and chart primitives for the
//! benchmark suite's report ([`suite`]).
//!
//! One module per family: `style` (palette, axes, number formatting, shared by all),
//! `traces`, `grid` and `suite`.
//!
//! Text is written as SVG `<text>` elements in the generic `sans-serif` family; the
//! viewer renders it with its own fonts. No font file and no system font library is
//! needed at build or run time (plotters is built without its `ttf` feature; its
//! built-in size estimate lays the labels out).

mod grid;
mod learned;
mod style;
pub(crate) mod suite;
mod traces;

pub(crate) use grid::{GridFigure, plot_grid};
pub(crate) use traces::{plot_replay, plot_traces};

use std::error::Error as StdError;
use std::io;
use std::path::Path;

use crate::{Error, Result};

/// Writes `bytes` to `path` with the crate's one atomic writer.
pub(super) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::output::write_atomically(path, bytes)
}

/// `s` with every character other than ASCII letters, digits, `-`, `_` and `.` replaced
/// by `_`, for use in a file name.
pub(super) fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect()
}

/// `"s"` unless `n` is 1.
pub(super) fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// The error for a figure that could not be drawn.
pub(super) fn drawing_error(path: &Path, e: &dyn StdError) -> Error {
    Error::io(path, io::Error::other(format!("drawing failed: {e}")))
}

#[cfg(test)]
pub(super) mod test_support {
    //! Helpers shared by the figure tests.
    use std::fs;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh, empty folder under the system temp dir, unique per test and process.
    pub(crate) fn temp_dir(name: &str) -> PathBuf {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("arekf-figures-{name}-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("traces")).unwrap();
        dir
    }

    pub(crate) fn svg_names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir.join("figures"))
            .map(|entries| entries.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        names.sort();
        names
    }

    /// The contents of the SVG's `<text>` elements, trimmed.
    pub(crate) fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|part| Some(part.split_once('>')?.1.split_once("</text>")?.0.trim().to_owned()))
            .collect()
    }

    /// Whether the SVG has a `<text>` element reading exactly `text`.
    pub(crate) fn has_text(svg: &str, text: &str) -> bool {
        texts(svg).iter().any(|t| t == text)
    }

    pub(crate) fn assert_svg(svg: &str, name: &str) {
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{name}");
        assert!(svg.trim_end().ends_with("</svg>"), "{name} is not closed");
        assert!(svg.contains("<text"), "{name} has no text");
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{name} has a non-finite number");
    }
}
