//! The suite's scoring rule: per (scenario, estimator) a headline error over seeds that counts
//! divergence as a loss, ranks per scenario, and a leaderboard over the battery.

use crate::aggregate::RunRecord;
use crate::metrics::{BoundFlag, DivergedReason, RunMetrics};
use crate::output::{SummaryRow, TimingRow, read_csv};
use crate::stats::{median, median_ci95, paired_rank_groups};
use crate::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};

/// The estimator that is an oracle (it reads the true state) and is left out of the scoring.
pub(crate) use crate::estimator::ORACLE;
/// The estimator every other one is measured against: the encoder reading itself.
pub(crate) const RAW: &str = "raw";

/// A diverged headline (+∞) enters the geometric means as at least this many times raw's
/// headline ([`headline_cap`]).
pub(crate) const CAP_TIMES_RAW: f64 = 10.0;

/// One finished run as the scoring sees it: a `summary.csv` row plus its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteRun {
    /// Battery scenario name.
    pub scenario: String,
    /// Estimator name.
    pub estimator: String,
    /// Seed (paired: every estimator of a scenario runs the same seeds).
    pub seed: u64,
    /// The run's metrics.
    pub metrics: RunMetrics,
    /// Wall time per control step, µs (from `timing.csv`; NaN when unknown).
    pub us_per_step: f64,
    /// The estimator's own wall time (predict and update) per control step, µs (from
    /// `timing.csv`; NaN when unknown).
    pub filter_us_per_step: f64,
    /// For an arm with n joints: its `err_q` and `err_dq`, RMS over the joints of each joint's
    /// estimation RMSE (`summary.csv`'s columns of those names); None for the two-link arm,
    /// whose are the pairs of [`RunMetrics`].
    pub joint_err: Option<[f64; 2]>,
}

impl SuiteRun {
    /// A run of the harness in scenario `scenario`.
    pub fn from_record(scenario: &str, r: &RunRecord) -> Self {
        Self {
            scenario: scenario.to_string(),
            estimator: r.estimator.clone(),
            seed: r.seed,
            metrics: r.metrics,
            us_per_step: crate::output::per_step_us(r.wall_s, r.metrics.steps),
            filter_us_per_step: crate::output::per_step_us(r.filter_s, r.metrics.steps),
            joint_err: r.joint_err(),
        }
    }

    /// err_q = √((est_rmse_q1² + est_rmse_q2²)/2) of a completed run (for an arm with n
    /// joints the RMS over its n joints); +∞ for a diverged run (and for a completed one whose
    /// error is not a finite number).
    pub fn err_q(&self) -> f64 {
        self.err(0)
    }

    /// err_dq, likewise from est_rmse_dq1 and est_rmse_dq2.
    pub fn err_dq(&self) -> f64 {
        self.err(2)
    }

    /// bound_q = √((bound_q1² + bound_q2²)/2) of the run's Cramér–Rao bound (NaN where it does
    /// not apply).
    pub fn bound_q(&self) -> f64 {
        let b = &self.metrics.bound;
        ((b[0] * b[0] + b[1] * b[1]) / 2.0).sqrt()
    }

    fn err(&self, i: usize) -> f64 {
        match self.joint_err {
            Some(e) => {
                let v = e[i / 2];
                if self.metrics.diverged || !v.is_finite() { f64::INFINITY } else { v }
            }
            None => self.metrics.err_pair(i),
        }
    }
}

/// The score of one estimator in one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// Estimator name.
    pub estimator: String,
    /// err_q of each seed, in seed order (+∞ for a diverged seed).
    pub err_q: Vec<f64>,
    /// The headline: median of `err_q`.
    pub headline: f64,
    /// 95% interval of the median ([`median_ci95`]): low, high, and its exact coverage.
    pub headline_ci: (f64, f64, f64),
    /// Median err_dq over seeds (diverged seeds +∞).
    pub err_dq: f64,
    /// Seeds that diverged (plug-in failures included).
    pub diverged: usize,
    /// Seeds a plug-in failed by the protocol (`diverged_reason = plugin`: a crash, garbage,
    /// a timeout). Above zero the estimator has no rank and no ratio in this scenario.
    pub failed: usize,
    /// Diverged seeds / seeds.
    pub divergence_rate: f64,
    /// Mean ANEES over the completed seeds (NaN without a covariance, e.g. `raw`).
    pub anees: f64,
    /// Completed seeds with a finite ANEES.
    pub anees_n: usize,
    /// Mean wall time per control step over the seeds, µs (NaN when unknown).
    pub us_per_step: f64,
    /// Mean over the seeds of the estimator's own wall time per control step, µs (NaN when
    /// unknown).
    pub filter_us_per_step: f64,
    /// The headline as the geometric means take it: a +∞ headline at the scenario's
    /// [`headline_cap`].
    pub capped_headline: f64,
    /// capped headline / headline of `raw` (None when `raw` did not run or a plug-in failed
    /// here; NaN when raw's headline is not finite and positive).
    pub ratio_to_raw: Option<f64>,
    /// Median over seeds of the runs' bound_q ([`SuiteRun::bound_q`]; NaN where the bound does
    /// not apply).
    pub bound_q: f64,
    /// Whether the bound applies here (`n/a`: no bound), from the runs.
    pub bound_flag: BoundFlag,
    /// capped headline / bound_q (None where the bound does not apply or a plug-in failed).
    pub ratio_to_bound: Option<f64>,
    /// Rank in the scenario among the estimators without failed runs: the mean rank of its
    /// rank group ([`paired_rank_groups`]), 1 = alone at the top; NaN for an estimator with
    /// failed runs.
    pub rank: f64,
    /// Its rank group in the scenario (0: the top group; `usize::MAX` when not ranked).
    pub group: usize,
}

impl Score {
    /// Whether a plug-in failed some of its runs here (then it is not ranked).
    pub fn has_failures(&self) -> bool {
        self.failed > 0
    }

    /// `failed k/N`: the runs a plug-in failed of this score's runs.
    pub fn failed_text(&self) -> String {
        format!("failed {}/{}", self.failed, self.err_q.len())
    }
}

/// All scores of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioScores {
    /// Scenario name.
    pub scenario: String,
    /// Seeds per estimator.
    pub seeds: usize,
    /// One score per estimator, in [`Leaderboard::estimators`] order.
    pub scores: Vec<Score>,
    /// Whether its runs are of an arm with n joints (err_q the RMS over its joints).
    pub arm: bool,
}

/// One line of the leaderboard.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderboardRow {
    /// Estimator name.
    pub estimator: String,
    /// Mean over the scenarios where it is ranked of its group rank there (NaN if none).
    pub mean_rank: f64,
    /// Scenarios in which it is in the top group.
    pub top_group: usize,
    /// Geometric mean of capped err_q / err_q(raw) over every scenario where it has a ratio
    /// (None without `raw`; NaN when none has).
    pub geo_ratio: Option<f64>,
    /// Scenarios entering the geometric mean with a finite headline.
    pub finite_scenarios: usize,
    /// Scenarios entering it at the cap (the headline is +∞); scenarios where a plug-in
    /// failed are in neither count.
    pub infinite_scenarios: usize,
    /// Geometric mean of capped err_q / bound_q over the scenarios with a bound (NaN when
    /// none has).
    pub geo_bound: f64,
    /// Scenarios entering `geo_bound`.
    pub bound_scenarios: usize,
    /// Scenarios in which it diverged in more than half of the seeds.
    pub majority_diverged: usize,
    /// Mean wall time per control step over every run, µs (NaN when unknown).
    pub us_per_step: f64,
    /// Mean over every run of the estimator's own wall time per control step, µs (NaN when
    /// unknown): the leaderboard's cost column.
    pub filter_us_per_step: f64,
    /// Its runs a plug-in failed by the protocol, over the suite.
    pub failed_runs: usize,
    /// Its runs, over the suite.
    pub runs: usize,
}

impl LeaderboardRow {
    /// Whether a plug-in failed some of its runs (the row is then listed after the others).
    pub fn has_failures(&self) -> bool {
        self.failed_runs > 0
    }

    /// `failed k/N`: the runs a plug-in failed of the estimator's runs in the suite.
    pub fn failed_text(&self) -> String {
        format!("failed {}/{}", self.failed_runs, self.runs)
    }
}

/// The scored suite.
#[derive(Debug, Clone, PartialEq)]
pub struct Leaderboard {
    /// Estimators scored, in order of first appearance in the runs (`truth` left out).
    pub estimators: Vec<String>,
    /// Per scenario, in order of first appearance in the runs.
    pub scenarios: Vec<ScenarioScores>,
    /// The leaderboard: by mean rank, then geometric-mean ratio, then name; rows with failed
    /// runs after all others.
    pub rows: Vec<LeaderboardRow>,
}

impl Leaderboard {
    /// Whether a scenario is of an arm with n joints.
    pub fn has_arm(&self) -> bool {
        self.scenarios.iter().any(|s| s.arm)
    }

    /// Whether `raw` took part (and so the ratios exist).
    pub fn has_raw(&self) -> bool {
        self.estimators.iter().any(|e| e == RAW)
    }

    /// Rows of estimators a plug-in failed in some runs.
    pub fn failed_rows(&self) -> usize {
        self.rows.iter().filter(|r| r.has_failures()).count()
    }

    /// The score of `estimator` in scenario number `scenario`.
    pub fn score(&self, scenario: usize, estimator: &str) -> Option<&Score> {
        self.scenarios.get(scenario)?.scores.iter().find(|s| s.estimator == estimator)
    }
}

/// Scores the runs of a suite. Every estimator must have run every scenario on the same seeds
/// as the others (paired seeds), each (scenario, estimator, seed) once; runs of `truth` are
/// skipped.
///
/// # Errors
/// [`Error::Usage`] for no runs, a repeated run, an estimator missing from a scenario, or
/// seeds that differ between estimators of a scenario.
pub fn score(runs: &[SuiteRun]) -> Result<Leaderboard> {
    let mut scenario_names: Vec<&str> = Vec::new();
    let mut estimators: Vec<&str> = Vec::new();
    // (scenario, estimator) -> seed -> run
    let mut by: BTreeMap<(&str, &str), BTreeMap<u64, &SuiteRun>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.estimator != ORACLE) {
        if !scenario_names.contains(&r.scenario.as_str()) {
            scenario_names.push(&r.scenario);
        }
        if !estimators.contains(&r.estimator.as_str()) {
            estimators.push(&r.estimator);
        }
        let seeds = by.entry((&r.scenario, &r.estimator)).or_default();
        if seeds.insert(r.seed, r).is_some() {
            return Err(Error::Usage(format!(
                "suite results: scenario `{}`, estimator `{}`, seed {} appears twice",
                r.scenario, r.estimator, r.seed
            )));
        }
    }
    if scenario_names.is_empty() {
        return Err(Error::Usage("suite results: no runs to score".into()));
    }
    let has_raw = estimators.contains(&RAW);

    let mut scenarios = Vec::new();
    for sc in &scenario_names {
        let mut seed_set: Option<(&str, BTreeSet<u64>)> = None;
        let mut scores = Vec::new();
        for e in &estimators {
            let Some(runs) = by.get(&(*sc, *e)) else {
                return Err(Error::Usage(format!(
                    "suite results: estimator `{e}` has no runs in scenario `{sc}`"
                )));
            };
            let seeds: BTreeSet<u64> = runs.keys().copied().collect();
            match &seed_set {
                None => seed_set = Some((e, seeds)),
                Some((first, s)) if *s != seeds => {
                    return Err(Error::Usage(format!(
                        "suite results: in scenario `{sc}`, `{e}` ran {} and `{first}` {} that are not \
                         the same (the scores compare estimators on paired seeds)",
                        crate::output::count(seeds.len(), "seed"),
                        crate::output::count(s.len(), "seed")
                    )));
                }
                Some(_) => {}
            }
            scores.push(score_one(e, runs.values().copied()));
        }
        // A failed run is no result: such an estimator is left out of the ranks and ratios.
        let ranked: Vec<usize> = (0..scores.len()).filter(|&i| !scores[i].has_failures()).collect();
        let raw = scores.iter().find(|s| s.estimator == RAW).map(|s| s.headline);
        let cap = headline_cap(raw, ranked.iter().map(|&i| scores[i].headline));
        for &i in &ranked {
            let s = &mut scores[i];
            s.capped_headline = if s.headline.is_infinite() { cap } else { s.headline };
            if let Some(raw) = raw {
                let ok = raw.is_finite() && raw > 0.0;
                s.ratio_to_raw = Some(if ok { s.capped_headline / raw } else { f64::NAN });
            }
            if s.bound_q.is_finite() && s.bound_q > 0.0 {
                s.ratio_to_bound = Some(s.capped_headline / s.bound_q);
            }
        }
        let errors: Vec<&[f64]> = ranked.iter().map(|&i| scores[i].err_q.as_slice()).collect();
        for (&i, (group, rank)) in ranked.iter().zip(paired_rank_groups(&errors)) {
            scores[i].rank = rank;
            scores[i].group = group;
        }
        let seeds = seed_set.map_or(0, |(_, s)| s.len());
        let arm = runs.iter().any(|r| r.scenario == *sc && r.joint_err.is_some());
        scenarios.push(ScenarioScores { scenario: sc.to_string(), seeds, scores, arm });
    }

    let mut rows: Vec<LeaderboardRow> = estimators
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let mine: Vec<&Score> = scenarios.iter().map(|s| &s.scores[i]).collect();
            let ranks: Vec<f64> = mine.iter().filter(|s| !s.has_failures()).map(|s| s.rank).collect();
            let mean_rank = mean_or_nan(&ranks);
            let ratios: Vec<f64> =
                mine.iter().filter_map(|s| s.ratio_to_raw).filter(|r| r.is_finite() && *r > 0.0).collect();
            let capped = mine
                .iter()
                .filter(|s| {
                    s.ratio_to_raw.is_some_and(|r| r.is_finite() && r > 0.0) && s.headline.is_infinite()
                })
                .count();
            let geo_ratio = has_raw.then(|| geo_mean(&ratios));
            let bounds: Vec<f64> =
                mine.iter().filter_map(|s| s.ratio_to_bound).filter(|r| r.is_finite() && *r > 0.0).collect();
            let mine_runs = || runs.iter().filter(|r| r.estimator == *e);
            let times: Vec<f64> = mine_runs().map(|r| r.us_per_step).filter(|t| t.is_finite()).collect();
            let filter_times: Vec<f64> =
                mine_runs().map(|r| r.filter_us_per_step).filter(|t| t.is_finite()).collect();
            LeaderboardRow {
                estimator: e.to_string(),
                mean_rank,
                top_group: mine.iter().filter(|s| s.group == 0).count(),
                geo_ratio,
                finite_scenarios: ratios.len() - capped,
                infinite_scenarios: capped,
                geo_bound: geo_mean(&bounds),
                bound_scenarios: bounds.len(),
                majority_diverged: mine.iter().filter(|s| s.divergence_rate > 0.5).count(),
                us_per_step: mean_or_nan(&times),
                filter_us_per_step: mean_or_nan(&filter_times),
                failed_runs: mine.iter().map(|s| s.failed).sum(),
                runs: mine.iter().map(|s| s.err_q.len()).sum(),
            }
        })
        .collect();
    rows.sort_by(|a, b| {
        a.has_failures()
            .cmp(&b.has_failures())
            .then_with(|| nan_last(Some(a.mean_rank)).total_cmp(&nan_last(Some(b.mean_rank))))
            .then_with(|| nan_last(a.geo_ratio).total_cmp(&nan_last(b.geo_ratio)))
            .then_with(|| a.estimator.cmp(&b.estimator))
    });
    Ok(Leaderboard { estimators: estimators.iter().map(|e| e.to_string()).collect(), scenarios, rows })
}

fn nan_last(x: Option<f64>) -> f64 {
    x.filter(|v| !v.is_nan()).unwrap_or(f64::INFINITY)
}

/// The value a +∞ headline enters the geometric means as, in one scenario: the larger of
/// [`CAP_TIMES_RAW`] × raw's headline (when raw ran and is finite) and the worst finite headline
/// of the scenario's ranked estimators (`headlines`), so that diverging never scores better
/// than the worst estimator that completed, nor better than 10× the raw reading. NaN when
/// neither exists.
pub(crate) fn headline_cap(raw: Option<f64>, headlines: impl Iterator<Item = f64>) -> f64 {
    let worst = headlines.filter(|h| h.is_finite()).fold(f64::NAN, f64::max);
    let raw = raw.filter(|r| r.is_finite()).map_or(f64::NAN, |r| CAP_TIMES_RAW * r);
    raw.max(worst)
}

/// The geometric mean of positive finite `xs` (NaN for none).
fn geo_mean(xs: &[f64]) -> f64 {
    if xs.is_empty() { f64::NAN } else { (xs.iter().map(|r| r.ln()).sum::<f64>() / xs.len() as f64).exp() }
}

fn mean_or_nan(xs: &[f64]) -> f64 {
    if xs.is_empty() { f64::NAN } else { xs.iter().sum::<f64>() / xs.len() as f64 }
}

fn score_one<'a>(estimator: &str, runs: impl Iterator<Item = &'a SuiteRun>) -> Score {
    let runs: Vec<&SuiteRun> = runs.collect();
    let err_q: Vec<f64> = runs.iter().map(|r| r.err_q()).collect();
    let err_dq: Vec<f64> = runs.iter().map(|r| r.err_dq()).collect();
    let diverged = runs.iter().filter(|r| r.metrics.diverged).count();
    let failed = runs.iter().filter(|r| r.metrics.diverged_reason == Some(DivergedReason::Plugin)).count();
    let anees: Vec<f64> = runs
        .iter()
        .filter(|r| !r.metrics.diverged && r.metrics.anees.is_finite())
        .map(|r| r.metrics.anees)
        .collect();
    let times: Vec<f64> = runs.iter().map(|r| r.us_per_step).filter(|t| t.is_finite()).collect();
    let filter_times: Vec<f64> =
        runs.iter().map(|r| r.filter_us_per_step).filter(|t| t.is_finite()).collect();
    let bounds: Vec<f64> = runs.iter().map(|r| r.bound_q()).filter(|b| !b.is_nan()).collect();
    let bound_flag = runs.first().map_or(BoundFlag::NotApplicable, |r| r.metrics.bound_flag);
    Score {
        estimator: estimator.to_string(),
        headline: median(&err_q),
        headline_ci: median_ci95(&err_q),
        err_dq: median(&err_dq),
        diverged,
        failed,
        divergence_rate: diverged as f64 / runs.len() as f64,
        anees: mean_or_nan(&anees),
        anees_n: anees.len(),
        us_per_step: mean_or_nan(&times),
        filter_us_per_step: mean_or_nan(&filter_times),
        capped_headline: f64::NAN,
        ratio_to_raw: None,
        bound_q: if bounds.is_empty() { f64::NAN } else { median(&bounds) },
        bound_flag,
        ratio_to_bound: None,
        rank: f64::NAN,
        group: usize::MAX,
        err_q,
    }
}

/// Reads `summary.csv` text (rows of `SummaryRow`, and the `err_q`, `err_dq` columns of a
/// plan with an arm with n joints: a row with them filled is such an arm's).
///
/// # Errors
/// [`Error::Usage`] naming a header that is not `summary.csv`'s, or the line and column of a
/// malformed value.
pub fn parse_summary(text: &str) -> Result<Vec<SuiteRun>> {
    let rows: Vec<SummaryRow> =
        crate::output::read_csv_with(text, "summary.csv", &crate::output::joints::JOINT_COLUMNS)
            .map_err(|e| Error::Usage(format!("summary.csv: {e}")))?;
    let joint_err = crate::output::joints::read_joint_columns(text, rows.len())
        .map_err(|e| Error::Usage(format!("summary.csv: {e}")))?;
    Ok(rows
        .iter()
        .zip(joint_err)
        .map(|(r, joint_err)| SuiteRun {
            scenario: r.scenario.clone(),
            estimator: r.estimator.clone(),
            seed: r.seed,
            metrics: r.metrics(),
            us_per_step: f64::NAN,
            filter_us_per_step: f64::NAN,
            joint_err,
        })
        .collect())
}

/// Fills [`SuiteRun::us_per_step`] and [`SuiteRun::filter_us_per_step`] from `timing.csv` text (rows of
/// `TimingRow`, matched by scenario, estimator and seed; runs without a
/// timing row keep NaN).
///
/// # Errors
/// [`Error::Usage`] naming a header that is not `timing.csv`'s, or a malformed line.
pub fn attach_timing(runs: &mut [SuiteRun], timing_csv: &str) -> Result<()> {
    let rows: Vec<TimingRow> =
        read_csv(timing_csv, "timing.csv").map_err(|e| Error::Usage(format!("timing.csv: {e}")))?;
    let map: BTreeMap<(&str, &str, u64), &TimingRow> =
        rows.iter().map(|t| ((t.scenario.as_str(), t.estimator.as_str(), t.seed), t)).collect();
    for r in runs {
        if let Some(t) = map.get(&(r.scenario.as_str(), r.estimator.as_str(), r.seed)) {
            r.us_per_step = t.us_per_step;
            r.filter_us_per_step = t.filter_us_per_step;
        }
    }
    Ok(())
}
