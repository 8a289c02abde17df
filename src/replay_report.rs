//! The reports of `replay` (docs/replay.md): its `summary.csv` with the columns of a log
//! without the true state (the readings predicted one step ahead, the ANIS's χ² band), the
//! leaderboard over the logs, ranked per log the way the suite ranks per scenario, and the
//! terminal text. Above the plan (it reads a [`Plan`]'s cells), where `crate::replay` — the
//! log reader and the open-loop replay the plan runs — is below it.

use crate::aggregate::RunRecord;
use crate::estimator::ORACLE;
use crate::metrics::{DivergedReason, RunMetrics};
use crate::output::rows::spelling;
use crate::output::{SummaryRow, csv_header, csv_record};
use crate::runner::Plan;
use crate::stats::mean_ranks;
use crate::table::{Table, sig};
use serde::Serialize;

/// The columns `replay` adds to `run`'s in `summary.csv` (docs/replay.md).
#[allow(missing_docs)] // each field is the column of the same name, documented in docs/replay.md
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub(crate) struct PredictionColumns {
    #[serde(with = "spelling::shortest")]
    pub pred_rmse_y1: f64,
    #[serde(with = "spelling::shortest")]
    pub pred_rmse_y2: f64,
    #[serde(with = "spelling::shortest")]
    pub pred_rmse_y3: f64,
    #[serde(with = "spelling::shortest")]
    pub pred_rmse_y4: f64,
    #[serde(with = "spelling::shortest")]
    pub pred_rmse_q: f64,
    #[serde(with = "spelling::shortest")]
    pub anis_low: f64,
    #[serde(with = "spelling::shortest")]
    pub anis_high: f64,
}

impl PredictionColumns {
    /// The columns of a run's metrics `m`.
    pub(crate) fn of(m: &RunMetrics) -> Self {
        let p = &m.prediction;
        let (lo, hi) = p.anis_band();
        Self {
            pred_rmse_y1: p.rmse(0),
            pred_rmse_y2: p.rmse(1),
            pred_rmse_y3: p.rmse(2),
            pred_rmse_y4: p.rmse(3),
            pred_rmse_q: p.rmse_q(),
            anis_low: lo,
            anis_high: hi,
        }
    }
}

/// `replay`'s `summary.csv`: `run`'s columns, `cell` named `log`, then [`PredictionColumns`].
pub(crate) fn summary_csv(plan: &Plan, records: &[RunRecord]) -> String {
    let join = |a: &str, b: &str| format!("{},{}", a.trim_end_matches('\n'), b);
    let mut text =
        crate::replay::log_header(&join(&csv_header::<SummaryRow>(), &csv_header::<PredictionColumns>()));
    for r in records {
        let cell = &plan.cells[r.cell];
        let row = SummaryRow::new(&cell.name, &cell.label, r);
        text.push_str(&join(&csv_record(&row), &csv_record(&PredictionColumns::of(&r.metrics))));
    }
    text
}

/// A rank as text: `2`, a shared `2.5`, a mean over logs `1.33`; `-` without one.
fn rank_text(r: f64) -> String {
    if !r.is_finite() {
        "-".into()
    } else if r.fract() == 0.0 {
        format!("{r:.0}")
    } else {
        crate::format::number(((r * 100.0).round()) / 100.0)
    }
}

/// How an ANIS sits against its 95% band: `in`, `low`, `high`, or `-` without one.
pub(crate) fn band_text(m: &RunMetrics) -> &'static str {
    let (lo, hi) = m.prediction.anis_band();
    match m.anis {
        a if !(a.is_finite() && lo.is_finite()) => "-",
        a if a < lo => "low",
        a if a > hi => "high",
        _ => "in",
    }
}

/// The headline of a run on a log: err_q with the true state, else pred_rmse_q; +∞ for a
/// diverged run or one whose error is not finite (the suite's rule).
pub(crate) fn headline(m: &RunMetrics, has_truth: bool) -> f64 {
    if has_truth {
        return m.err_q();
    }
    let v = m.prediction.rmse_q();
    if m.diverged || !v.is_finite() { f64::INFINITY } else { v }
}

/// The leaderboard over the logs: per log, each estimator's headline ([`headline`]) and its
/// rank (ties share the mean rank; `truth` and runs a plug-in failed are not ranked), the
/// ANIS against its band beside it; the board ordered by the mean rank over the logs.
#[derive(Debug)]
pub(crate) struct Board {
    /// Estimators ranked (the plan's, without `truth`), in board order.
    pub rows: Vec<BoardRow>,
    /// The logs' labels and whether each has the true state (or its positions, `--truth-from`).
    pub logs: Vec<(String, bool)>,
}

/// One estimator of the board.
#[derive(Debug)]
pub(crate) struct BoardRow {
    /// Estimator name.
    pub estimator: String,
    /// Mean over the logs where it is ranked of its rank there (NaN if none).
    pub mean_rank: f64,
    /// Per log: headline, rank (NaN where not ranked), ANIS, its band text.
    pub per_log: Vec<(f64, f64, f64, &'static str)>,
    /// Logs where a plug-in failed its run.
    pub failed: usize,
}

impl Board {
    /// The board of `records` of `plan`.
    pub(crate) fn new(plan: &Plan, records: &[RunRecord]) -> Self {
        let names: Vec<&String> = plan.estimators.iter().filter(|e| *e != ORACLE).collect();
        let logs: Vec<(String, bool)> = plan
            .cells
            .iter()
            .map(|c| (c.label.clone(), c.log.as_ref().is_some_and(|l| l.has_truth || l.has_positions)))
            .collect();
        let mut rows: Vec<BoardRow> = names
            .iter()
            .map(|e| BoardRow {
                estimator: (*e).clone(),
                mean_rank: f64::NAN,
                per_log: Vec::new(),
                failed: 0,
            })
            .collect();
        for (c, (_, truth)) in logs.iter().enumerate() {
            let runs: Vec<Option<&RunRecord>> =
                names.iter().map(|e| records.iter().find(|r| r.cell == c && &&r.estimator == e)).collect();
            let failed = |r: &Option<&RunRecord>| {
                r.is_none_or(|r| r.metrics.diverged_reason == Some(DivergedReason::Plugin))
            };
            let ranked: Vec<usize> = (0..runs.len()).filter(|&i| !failed(&runs[i])).collect();
            let heads: Vec<f64> = ranked
                .iter()
                .map(|&i| runs[i].map_or(f64::INFINITY, |r| headline(&r.metrics, *truth)))
                .collect();
            let mut rank = vec![f64::NAN; runs.len()];
            for (&i, r) in ranked.iter().zip(mean_ranks(&heads)) {
                rank[i] = r;
            }
            for (i, row) in rows.iter_mut().enumerate() {
                let (h, a, b) = runs[i].map_or((f64::NAN, f64::NAN, "-"), |r| {
                    (headline(&r.metrics, *truth), r.metrics.anis, band_text(&r.metrics))
                });
                row.per_log.push((h, rank[i], a, b));
                row.failed += usize::from(failed(&runs[i]));
            }
        }
        for row in &mut rows {
            let ranks: Vec<f64> = row.per_log.iter().map(|p| p.1).filter(|r| !r.is_nan()).collect();
            if !ranks.is_empty() {
                row.mean_rank = ranks.iter().sum::<f64>() / ranks.len() as f64;
            }
        }
        let key = |r: &BoardRow| if r.mean_rank.is_nan() { f64::INFINITY } else { r.mean_rank };
        rows.sort_by(|a, b| {
            (a.failed > 0)
                .cmp(&(b.failed > 0))
                .then_with(|| key(a).total_cmp(&key(b)))
                .then_with(|| a.estimator.cmp(&b.estimator))
        });
        Self { rows, logs }
    }

    /// The board as a table: #, estimator, mean rank, then per log its headline with the rank
    /// and the ANIS with its band.
    pub(crate) fn table(&self) -> Table {
        let mut header = vec!["#".to_string(), "estimator".into(), "mean rank".into()];
        for (i, (_, truth)) in self.logs.iter().enumerate() {
            header.push(format!("log{i} {} [rad] (rank)", if *truth { "err_q" } else { "pred_rmse_q" }));
            header.push(format!("log{i} anis (95% band)"));
        }
        let rows = self
            .rows
            .iter()
            .enumerate()
            .map(|(n, r)| {
                let mut row = vec![
                    if r.failed > 0 { "-".to_string() } else { (n + 1).to_string() },
                    r.estimator.clone(),
                    if r.failed > 0 {
                        format!("failed {}/{}", r.failed, self.logs.len())
                    } else {
                        rank_text(r.mean_rank)
                    },
                ];
                for &(h, rank, a, band) in &r.per_log {
                    row.push(if rank.is_nan() {
                        sig(h)
                    } else {
                        format!("{} ({})", sig(h), rank_text(rank))
                    });
                    row.push(format!("{} ({band})", sig(a)));
                }
                row
            })
            .collect();
        // The key column is the estimator's: put it first for the wrapped text table.
        let mut t = Table { header, rows };
        for row in std::iter::once(&mut t.header).chain(t.rows.iter_mut()) {
            row.swap(0, 1);
        }
        t
    }

    /// `leaderboard.md`.
    pub(crate) fn markdown(&self) -> String {
        let mut s = String::from("# Replay leaderboard\n\n");
        s.push_str(&format!(
            "{} ranked per log by err_q = √((est_rmse_q1² + est_rmse_q2²)/2) where the log has the true \
             state, else by pred_rmse_q, the RMS error of the position readings predicted one step ahead \
             (rad); a diverged run counts as ∞, ties share the mean rank, and the board is ordered by the \
             mean rank over the logs. Beside each: the ANIS and whether it is in the 95% χ² band of a \
             consistent filter (`in`, `low`, `high`). Runs a plug-in failed are not ranked.\n\n",
            crate::format::count(self.logs.len(), "log")
        ));
        for (i, (label, truth)) in self.logs.iter().enumerate() {
            s.push_str(&format!(
                "- log{i}: `{label}` ({})\n",
                if *truth { "with the true state" } else { "no true state" }
            ));
        }
        s.push('\n');
        s.push_str(&self.table().markdown());
        s
    }
}

/// The terminal text of a replay: per log, a table of the estimators' metrics (those any of
/// them has a value of, the readings' prediction error and the ANIS against its band), the
/// steps and where a run diverged; with several logs, the leaderboard after them.
pub(crate) fn text(
    plan: &crate::runner::Plan,
    records: &[crate::aggregate::RunRecord],
    board: &Board,
) -> String {
    use crate::metrics::Metric;
    use std::fmt::Write as _;
    const SHOWN: [Metric; 7] = [
        Metric::EstRmseQ1,
        Metric::EstRmseQ2,
        Metric::EstRmseDq1,
        Metric::EstRmseDq2,
        Metric::Anees,
        Metric::Anis,
        Metric::RobustFraction,
    ];
    let mut s = String::new();
    for (c, cell) in plan.cells.iter().enumerate() {
        let runs: Vec<&crate::aggregate::RunRecord> = records.iter().filter(|r| r.cell == c).collect();
        let metrics: Vec<Metric> =
            SHOWN.into_iter().filter(|m| runs.iter().any(|r| !r.metrics.get(*m).is_nan())).collect();
        let steps = cell.log.as_ref().map_or(0, |l| l.steps);
        let _ = writeln!(
            s,
            "log {} ({}, scenario {}, Ts = {} ms{})",
            cell.label,
            crate::format::count(steps, "step"),
            plan.scenario_name,
            cell.scenario.ts * 1e3,
            match cell.log.as_ref() {
                Some(l) if l.has_truth => ", with the true state",
                Some(l) if l.has_positions => ", true positions from --truth-from",
                _ => ", no true state",
            }
        );
        let mut table = crate::table::Table { header: vec!["estimator".into()], rows: Vec::new() };
        table.header.extend(metrics.iter().map(|m| {
            if m.unit().is_empty() { m.name().to_string() } else { format!("{} [{}]", m.name(), m.unit()) }
        }));
        table.header.extend(["anis band".into(), "pred_rmse_q [rad]".into(), "diverged".into()]);
        for r in runs {
            let mut row = vec![r.estimator.clone()];
            row.extend(metrics.iter().map(|m| crate::table::sig(r.metrics.get(*m))));
            row.push(band_text(&r.metrics).to_string());
            row.push(crate::table::sig(r.metrics.prediction.rmse_q()));
            row.push(match (r.metrics.diverged_step, r.metrics.diverged_reason) {
                (Some(k), Some(why)) => format!("at step {k} ({})", why.as_str()),
                _ if r.metrics.diverged => "yes".into(),
                _ => "no".into(),
            });
            table.rows.push(row);
        }
        s.push_str(&table.text(crate::table::TEXT_WIDTH));
        s.push('\n');
    }
    if plan.cells.len() > 1 {
        s.push_str("leaderboard (leaderboard.md): ranked per log by err_q with the true state, else by pred_rmse_q\n");
        s.push_str(&board.table().text(crate::table::TEXT_WIDTH));
        s.push('\n');
    }
    s
}
