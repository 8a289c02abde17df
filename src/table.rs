//! The comparison tables of `run` and `sweep`, formatted once for two outputs: aligned
//! text for a terminal (wrapped into blocks of columns that fit a width, the estimator
//! column repeated in each block) and Markdown for `report.md`.
//!
//! Per cell there are three tables: the statistics (rows = estimators, columns = metrics,
//! mean ± 95% CI, and the divergence rate with its Wilson interval), the paired comparison
//! of each estimator with the first one on the seeds where both completed (mean ratio,
//! seeds, win rate), and how often only one of a pair diverged.

use std::collections::HashMap;
use std::fmt::Write as _;

use crate::aggregate::{AGGREGATED, AggregateRow, GridStat, PAIRED, PairedRow, Stats};
use crate::format::NumberStyle;
use crate::metrics::Metric;
use crate::runner::Plan;

/// Widest terminal table, in characters.
pub(crate) const TEXT_WIDTH: usize = 100;

/// A table of strings: a header and rows; the first column is the row key.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub(crate) struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Aligned text (the key column left-aligned, the others right-aligned), wrapped into
    /// blocks of columns no wider than `width` where possible (a single column wider than
    /// that gets a block of its own); blocks are separated by a blank line and each
    /// repeats the key column.
    pub(crate) fn text(&self, width: usize) -> String {
        let columns = self.header.len();
        if columns == 0 {
            return String::new();
        }
        let widths: Vec<usize> = (0..columns)
            .map(|c| {
                let cells = self.rows.iter().filter_map(|r| r.get(c));
                cells.chain([&self.header[c]]).map(|s| s.chars().count()).max().unwrap_or(0)
            })
            .collect();
        let mut blocks: Vec<Vec<usize>> = Vec::new();
        let mut used = widths[0];
        for c in 1..columns {
            let need = 2 + widths[c];
            match blocks.last_mut() {
                Some(block) if used + need <= width => block.push(c),
                _ => {
                    blocks.push(vec![c]);
                    used = widths[0];
                }
            }
            used += need;
        }
        if blocks.is_empty() {
            blocks.push(Vec::new());
        }
        let mut out = String::new();
        for (b, block) in blocks.iter().enumerate() {
            if b > 0 {
                out.push('\n');
            }
            let line = |cells: &dyn Fn(usize) -> String| {
                let mut line = format!("{:<w$}", cells(0), w = widths[0]);
                for &c in block {
                    let _ = write!(line, "  {:>w$}", cells(c), w = widths[c]);
                }
                line.trim_end().to_owned()
            };
            let _ = writeln!(out, "{}", line(&|c| self.header[c].clone()));
            for row in &self.rows {
                let _ = writeln!(out, "{}", line(&|c| row.get(c).cloned().unwrap_or_default()));
            }
        }
        out
    }

    /// A Markdown table (`|` in cells escaped).
    pub(crate) fn markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|");
        let mut out = String::new();
        let _ = writeln!(out, "| {} |", self.header.iter().map(|h| cell(h)).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(out, "|{}", "---|".repeat(self.header.len()));
        for row in &self.rows {
            let _ = writeln!(out, "| {} |", row.iter().map(|c| cell(c)).collect::<Vec<_>>().join(" | "));
        }
        out
    }
}

/// Aggregated and paired rows looked up by key (built once: lookups are constant time,
/// so a report over thousands of cells stays linear).
#[derive(Debug)]
pub(crate) struct Lookup<'a> {
    rows: HashMap<(usize, &'a str, Metric), &'a Stats>,
    paired: HashMap<(usize, &'a str, &'a str, Metric), &'a PairedRow>,
}

impl<'a> Lookup<'a> {
    /// Indexes `rows` and `paired`.
    pub(crate) fn new(rows: &'a [AggregateRow], paired: &'a [PairedRow]) -> Self {
        Self {
            rows: rows.iter().map(|r| ((r.cell, r.estimator.as_str(), r.metric), &r.stats)).collect(),
            paired: paired
                .iter()
                .map(|p| ((p.cell, p.estimator.as_str(), p.baseline.as_str(), p.metric), p))
                .collect(),
        }
    }

    /// The statistics of (cell, estimator, metric).
    pub(crate) fn stats(&self, cell: usize, estimator: &str, metric: Metric) -> Option<&'a Stats> {
        self.rows.get(&(cell, estimator, metric)).copied()
    }

    /// The paired comparison of (cell, estimator, baseline, metric).
    pub(crate) fn paired(
        &self,
        cell: usize,
        estimator: &str,
        baseline: &str,
        metric: Metric,
    ) -> Option<&'a PairedRow> {
        self.paired.get(&(cell, estimator, baseline, metric)).copied()
    }
}

/// Four significant digits, compact (`0.1465`, `19.01`, `5.075e5`); `-` when not finite.
pub(crate) fn sig(v: f64) -> String {
    NumberStyle::TABLE.significant(v, 4)
}

/// `mean ± ci`, the mean alone without a CI, `-` without a value.
pub(crate) fn mean_ci(s: Option<&Stats>) -> String {
    match s {
        Some(s) if s.n > 0 && s.mean.is_finite() => {
            if s.ci95.is_finite() {
                format!("{} ± {}", sig(s.mean), sig(s.ci95))
            } else {
                sig(s.mean)
            }
        }
        _ => "-".into(),
    }
}

/// A divergence rate with its 95% interval: `50% of 2 [9–91%]`, `0% of 10 [0–28%]`.
pub(crate) fn rate(s: Option<&Stats>) -> String {
    match s {
        Some(s) if s.n > 0 => {
            let pct = |v: f64| {
                let p = 100.0 * v;
                if p > 0.0 && p < 1.0 { format!("{p:.1}") } else { format!("{p:.0}") }
            };
            format!("{}% of {} [{}–{}%]", pct(s.mean), s.n, pct(s.low), pct(s.high))
        }
        _ => "-".into(),
    }
}

/// `ratio [n] win%` of a paired comparison (`-` for what is missing).
pub(crate) fn paired_cell(p: Option<&PairedRow>) -> String {
    let Some(p) = p else { return "-".into() };
    let ratio = if p.ratio.n > 0 { format!("{:.3}", p.ratio.mean) } else { "-".into() };
    let win = if p.win_rate.is_finite() { format!("{:.0}%", 100.0 * p.win_rate) } else { "-".into() };
    format!("{ratio} [{}] {win}", p.ratio.n)
}

/// `name [unit]`, or the name of a metric without a unit.
fn with_unit(metric: Metric) -> String {
    match metric.unit() {
        "" => metric.to_string(),
        u => format!("{metric} [{u}]"),
    }
}

/// The tables of one cell.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct CellTables {
    /// Rows = estimators; columns = the metrics any estimator has a value of, then the
    /// divergence rate.
    pub stats: Table,
    /// Rows = each estimator but the first; columns = the paired metrics, against the
    /// first estimator. `None` with one estimator.
    pub paired: Option<Table>,
    /// Rows = each estimator but the first: common seeds, seeds where only it diverged,
    /// seeds where only the first estimator diverged. `None` with one estimator.
    pub divergence: Option<Table>,
}

/// Builds the tables of `cell`.
pub(crate) fn cell_tables(plan: &Plan, lookup: &Lookup<'_>, cell: usize) -> CellTables {
    let estimators = &plan.estimators;
    let metrics: Vec<Metric> = AGGREGATED
        .iter()
        .copied()
        .filter(|m| estimators.iter().any(|e| lookup.stats(cell, e, *m).is_some_and(|s| s.n > 0)))
        .collect();
    let mut stats = Table { header: vec!["estimator".into()], rows: Vec::new() };
    stats.header.extend(metrics.iter().map(|&m| with_unit(m)));
    stats.header.push("diverged [95% CI]".into());
    for e in estimators {
        let mut row = vec![e.clone()];
        row.extend(metrics.iter().map(|&m| mean_ci(lookup.stats(cell, e, m))));
        row.push(rate(lookup.stats(cell, e, Metric::Diverged)));
        stats.rows.push(row);
    }
    let Some((base, others)) = estimators.split_first().filter(|(_, o)| !o.is_empty()) else {
        return CellTables { stats, paired: None, divergence: None };
    };
    let mut paired = Table { header: vec![format!("vs {base}")], rows: Vec::new() };
    paired.header.extend(PAIRED.iter().map(|m| m.to_string()));
    let mut divergence = Table {
        header: vec![format!("vs {base}"), "common seeds".into(), "only it diverged".into()],
        rows: Vec::new(),
    };
    divergence.header.push(format!("only {base} diverged"));
    for e in others {
        let mut row = vec![e.clone()];
        row.extend(PAIRED.iter().map(|&m| paired_cell(lookup.paired(cell, e, base, m))));
        paired.rows.push(row);
        let first = lookup.paired(cell, e, base, PAIRED[0]);
        let counts = first.map_or(["-".to_owned(), "-".to_owned(), "-".to_owned()], |p| {
            [p.seeds, p.estimator_only_diverged, p.baseline_only_diverged].map(|n| n.to_string())
        });
        let mut row = vec![e.clone()];
        row.extend(counts);
        divergence.rows.push(row);
    }
    CellTables { stats, paired: Some(paired), divergence: Some(divergence) }
}

/// The heading line of a cell: scenario, seeds, durations, plant, cell label.
fn cell_heading(plan: &Plan, cell: usize) -> String {
    let c = &plan.cells[cell];
    let sc = &c.scenario;
    format!(
        "scenario {} ({}, T = {} s, Ts = {} ms, plant {:?}, {} per period){}",
        plan.scenario_name,
        crate::output::count(plan.seeds.len(), "seed"),
        sc.duration,
        sc.ts * 1e3,
        sc.plant.engine,
        crate::output::count(c.timing.substeps, "plant step"),
        if c.label.is_empty() { String::new() } else { format!(", cell {}", c.label) }
    )
}

/// What the paired columns mean.
fn paired_note(base: &str) -> String {
    format!(
        "paired with {base} on the seeds where both completed: ratio = mean of per-seed ratios to {base} [seeds], \
         win = share of those seeds with the lower value (ties, within 1%, half)"
    )
}

/// The terminal table of one cell (≤ [`TEXT_WIDTH`] columns wide where the values allow).
pub(crate) fn cell_text(plan: &Plan, lookup: &Lookup<'_>, cell: usize) -> String {
    let tables = cell_tables(plan, lookup, cell);
    let mut s = String::new();
    let _ = writeln!(s, "{}", cell_heading(plan, cell));
    let _ = writeln!(
        s,
        "mean ± 95% CI over seeds (a diverged run counts the steps before it); diverged: share of seeds"
    );
    let _ = writeln!(s, "with its 95% Wilson interval\n");
    s.push_str(&tables.stats.text(TEXT_WIDTH));
    if let (Some(paired), Some(divergence)) = (&tables.paired, &tables.divergence) {
        let _ = writeln!(s, "\n{}\n", wrap(&paired_note(&plan.estimators[0]), TEXT_WIDTH));
        s.push_str(&paired.text(TEXT_WIDTH));
        let _ = writeln!(s, "\nseeds where only one of the pair diverged\n");
        s.push_str(&divergence.text(TEXT_WIDTH));
    }
    s
}

/// The Markdown tables of one cell, under a level-3 heading.
pub(crate) fn cell_markdown(plan: &Plan, lookup: &Lookup<'_>, cell: usize) -> String {
    let tables = cell_tables(plan, lookup, cell);
    let mut s = String::new();
    let _ = writeln!(s, "### {}\n", cell_heading(plan, cell));
    s.push_str(&tables.stats.markdown());
    if let (Some(paired), Some(divergence)) = (&tables.paired, &tables.divergence) {
        let _ = writeln!(s, "\n{}.\n", paired_note(&plan.estimators[0]));
        s.push_str(&paired.markdown());
        let _ = writeln!(s, "\nSeeds where only one of the pair diverged:\n");
        s.push_str(&divergence.markdown());
    }
    s
}

/// `metric` over the grid: rows = cells; per estimator the median over seeds with a
/// diverged seed counted as +∞ and its 95% interval (the [`GridStat`] the grid figures
/// draw), and its divergence rate; per later estimator the paired comparison with the first
/// one. For `diverged`, the rate alone per estimator.
pub(crate) fn grid_table(plan: &Plan, lookup: &Lookup<'_>, stats: &[GridStat], metric: Metric) -> Table {
    let estimators = &plan.estimators;
    let rate_map = metric == Metric::Diverged;
    let by_key: HashMap<(usize, &str), &GridStat> =
        stats.iter().map(|g| ((g.cell, g.estimator.as_str()), g)).collect();
    let mut table = Table { header: vec!["cell".into()], rows: Vec::new() };
    for e in estimators {
        table.header.push(e.clone());
        if !rate_map {
            table.header.push(format!("{e} diverged"));
        }
    }
    if !rate_map {
        for e in estimators.iter().skip(1) {
            table.header.push(format!("{e}/{} [n] win", estimators[0]));
        }
    }
    for (c, cell) in plan.cells.iter().enumerate() {
        let mut row = vec![format!("`{}`", cell.label)];
        for e in estimators {
            if rate_map {
                row.push(rate(lookup.stats(c, e, Metric::Diverged)));
            } else {
                row.push(median_interval(by_key.get(&(c, e.as_str())).copied()));
                row.push(rate(lookup.stats(c, e, Metric::Diverged)));
            }
        }
        if !rate_map {
            for e in estimators.iter().skip(1) {
                row.push(paired_cell(lookup.paired(c, e, &estimators[0], metric)));
            }
        }
        table.rows.push(row);
    }
    table
}

/// `median [low, high]` of a [`GridStat`], `∞` for a median that diverged, `-` without a
/// value.
pub(crate) fn median_interval(g: Option<&GridStat>) -> String {
    let end = |v: f64| if v == f64::INFINITY { "∞".to_owned() } else { sig(v) };
    match g {
        Some(g) if g.value == f64::INFINITY => "∞".into(),
        Some(g) if g.value.is_finite() => {
            if g.low.is_finite() && !g.high.is_nan() && g.low < g.high {
                format!("{} [{}, {}]", sig(g.value), end(g.low), end(g.high))
            } else {
                sig(g.value)
            }
        }
        _ => "-".into(),
    }
}

/// `text` broken into lines of at most `width` characters at spaces.
fn wrap(text: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            out.push_str(&line);
            out.push('\n');
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push_str(&line);
    out
}

/// The terminal table of a run of an arm with n joints: per estimator, the mean ± 95% CI over
/// seeds of err_q, err_dq, the ANEES, the ANIS and u_rms, and the share of seeds that diverged.
pub(crate) fn joints_text(
    title: &str,
    estimators: &[String],
    records: &[crate::aggregate::RunRecord],
) -> String {
    use crate::stats::Stats;
    let mut t = Table {
        header: [
            "estimator",
            "err_q [rad]",
            "err_dq [rad/s]",
            "anees",
            "anis",
            "u_rms [N m]",
            "diverged [95% CI]",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    for e in estimators {
        let runs: Vec<&crate::aggregate::RunRecord> = records.iter().filter(|r| &r.estimator == e).collect();
        let of = |f: &dyn Fn(&crate::aggregate::RunRecord) -> f64| Stats::of(runs.iter().map(|r| f(r)));
        let joint = |f: fn(&crate::joints::JointMetrics) -> f64| {
            move |r: &crate::aggregate::RunRecord| r.joints.as_deref().map_or(f64::NAN, f)
        };
        let diverged = Stats::proportion(runs.iter().filter(|r| r.metrics.diverged).count(), runs.len());
        t.rows.push(vec![
            e.clone(),
            mean_ci(Some(&of(&joint(crate::joints::JointMetrics::err_q)))),
            mean_ci(Some(&of(&joint(crate::joints::JointMetrics::err_dq)))),
            mean_ci(Some(&of(&|r| r.metrics.anees))),
            mean_ci(Some(&of(&|r| r.metrics.anis))),
            mean_ci(Some(&of(&|r| r.metrics.u_rms))),
            rate(Some(&diverged)),
        ]);
    }
    format!(
        "{title}\nmean ± 95% CI over seeds (a diverged run counts the steps before it); err_q, err_dq: RMS over\nthe joints of each joint's estimation RMSE (joints.csv has them per joint)\n\n{}",
        t.text(TEXT_WIDTH)
    )
}
