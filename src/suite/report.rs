//! `leaderboard.md` and `report.html` from a scored suite.

use super::score::{Leaderboard, Score};
use crate::format::NumberStyle;
use crate::output::figures::suite::{
    ConsistencyChart, ConsistencySeries, HeatCell, IntervalChart, IntervalPoint, ScoreHeatmap,
    consistency_svg, esc, interval_chart_svg, palette_hex, score_heatmap_svg,
};
use crate::stats::anees_band;
use std::fmt::Write as _;

/// Palette index of estimator `name` among `all`: its position in sorted name order, so that
/// an estimator keeps its colour whatever the order of the runs.
fn colour_index(all: &[String], name: &str) -> usize {
    let mut sorted: Vec<&String> = all.iter().collect();
    sorted.sort();
    sorted.iter().position(|e| *e == name).unwrap_or(0)
}

/// What the report says about how it was made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportMeta {
    /// Battery version ([`super::SUITE_VERSION`]).
    pub suite_version: u32,
    /// Whether this was a `--quick` suite (few seeds, short runs: not for comparison).
    pub quick: bool,
    /// Who made it, e.g. `arekf-bench 0.1.0, git 1a2b3c4`.
    pub generator: String,
}

impl ReportMeta {
    /// This crate's battery version and name, with `quick` as given.
    pub fn new(quick: bool) -> Self {
        Self {
            suite_version: super::SUITE_VERSION,
            quick,
            generator: format!("arekf-bench {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

/// Text padded to `w` characters (left- or right-aligned), for tables a terminal shows aligned.
fn pad(s: &str, w: usize, right: bool) -> String {
    let n = s.chars().count();
    let fill = " ".repeat(w.saturating_sub(n));
    if right { format!("{fill}{s}") } else { format!("{s}{fill}") }
}

/// A Markdown table whose columns are also aligned as plain text. `right[j]`: right-align
/// column j.
fn md_table(head: &[String], rows: &[Vec<String>], right: &[bool]) -> String {
    let cell = |c: &String| c.replace('|', "\\|");
    let head: Vec<String> = head.iter().map(cell).collect();
    let rows: Vec<Vec<String>> = rows.iter().map(|r| r.iter().map(cell).collect()).collect();
    let w: Vec<usize> = (0..head.len())
        .map(|j| {
            rows.iter().map(|r| r[j].chars().count()).chain([head[j].chars().count(), 3]).max().unwrap_or(3)
        })
        .collect();
    let line = |cells: &[String]| {
        let parts: Vec<String> = cells.iter().enumerate().map(|(j, c)| pad(c, w[j], right[j])).collect();
        format!("| {} |\n", parts.join(" | "))
    };
    let mut s = line(&head);
    let rule: Vec<String> = (0..head.len())
        .map(|j| if right[j] { format!("{}:", "-".repeat(w[j] - 1)) } else { "-".repeat(w[j]) })
        .collect();
    s.push_str(&format!("| {} |\n", rule.join(" | ")));
    for r in &rows {
        s.push_str(&line(r));
    }
    s
}

fn ratio_text(lb: &Leaderboard, r: &super::score::LeaderboardRow) -> (String, String) {
    match r.geo_ratio {
        Some(g) => (
            NumberStyle::LEADERBOARD.significant(g, 3),
            format!("{}/{}", r.finite_scenarios, lb.scenarios.len()),
        ),
        None => ("—".into(), "—".into()),
    }
}

fn seeds_text(lb: &Leaderboard) -> String {
    let mut seeds: Vec<usize> = lb.scenarios.iter().map(|s| s.seeds).collect();
    seeds.sort_unstable();
    seeds.dedup();
    match seeds.as_slice() {
        [n] => crate::output::count(*n, "seed"),
        _ => format!("{}–{} seeds", seeds[0], seeds[seeds.len() - 1]),
    }
}

fn leaderboard_rows(lb: &Leaderboard) -> (Vec<String>, Vec<Vec<String>>, Vec<bool>) {
    let head =
        ["#", "estimator", "mean rank", "err_q / raw (geo. mean)", "finite in", "diverged > half", "µs/step"]
            .map(String::from)
            .to_vec();
    let rows = lb
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (g, n) = ratio_text(lb, r);
            let rank = if r.has_failures() { r.failed_text() } else { format!("{:.2}", r.mean_rank) };
            vec![
                if r.has_failures() { "—".into() } else { (i + 1).to_string() },
                r.estimator.clone(),
                rank,
                g,
                n,
                r.majority_diverged.to_string(),
                NumberStyle::LEADERBOARD.significant(r.us_per_step, 3),
            ]
        })
        .collect();
    (head, rows, vec![true, false, true, true, true, true, true])
}

/// The sentence that counts the rows with runs a plug-in failed, if any.
fn failed_note(lb: &Leaderboard) -> Option<String> {
    let n = lb.failed_rows();
    (n > 0).then(|| {
        format!(
            "**{n} {} failed runs**: a plug-in broke the protocol (crashed, replied garbage or \
             did not answer) in k of its N runs, shown as `failed k/N`. A failed run is no \
             result: in a scenario where it has one the estimator is left out of the ranks and \
             the ratio to raw, and such rows are listed last.",
            if n == 1 { "row has" } else { "rows have" }
        )
    })
}

/// `leaderboard.md`: the leaderboard, then the headline err_q of every (scenario,
/// estimator), as Markdown tables that also line up in a terminal.
pub fn leaderboard_md(lb: &Leaderboard, meta: &ReportMeta) -> String {
    let mut s = format!("# arekf-bench suite v{} — leaderboard\n\n", meta.suite_version);
    if meta.quick {
        s.push_str("**Quick suite** (few seeds, short runs): a smoke test, not numbers to compare.\n\n");
    }
    let _ = writeln!(
        s,
        "{}, {}, {}. Per scenario the estimators are ranked by the median over \
         seeds of err_q = √((est_rmse_q1² + est_rmse_q2²)/2), a diverged seed counting as ∞; \
         ties share the mean rank. `err_q / raw` is the geometric mean over the scenarios where it \
         is finite (`finite in` of them) of err_q over the raw encoder's err_q.\n",
        crate::output::count(lb.scenarios.len(), "scenario"),
        seeds_text(lb),
        crate::output::count(lb.estimators.len(), "estimator")
    );
    if let Some(note) = failed_note(lb) {
        let _ = writeln!(s, "{note}\n");
    }
    let (head, rows, right) = leaderboard_rows(lb);
    s.push_str(&md_table(&head, &rows, &right));
    let _ = writeln!(
        s,
        "\n## Headline err_q per scenario (rad; ∞ = diverged in half of the seeds or more; * = rank 1)\n"
    );
    let order: Vec<&str> = lb.rows.iter().map(|r| r.estimator.as_str()).collect();
    let mut head = vec!["scenario".to_string()];
    head.extend(order.iter().map(|e| e.to_string()));
    let rows: Vec<Vec<String>> = lb
        .scenarios
        .iter()
        .enumerate()
        .map(|(i, sc)| {
            let mut r = vec![sc.scenario.clone()];
            for e in &order {
                let Some(x) = lb.score(i, e) else {
                    r.push("—".into());
                    continue;
                };
                if x.has_failures() {
                    r.push(x.failed_text());
                    continue;
                }
                let mut t = NumberStyle::LEADERBOARD.significant(x.headline, 3);
                if x.rank <= 1.0 {
                    t.push('*');
                }
                r.push(t);
            }
            r
        })
        .collect();
    let mut right = vec![false];
    right.extend(order.iter().map(|_| true));
    s.push_str(&md_table(&head, &rows, &right));
    s
}

const CSS: &str = r#"
:root { --ink: #1d1d1f; --mute: #6b6b70; --line: #e2e2e6; --warn: #a4161a; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; color: var(--ink); background: #fbfbfc; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 48px; }
h1 { font-size: 26px; margin: 0 0 4px; }
h2 { font-size: 19px; margin: 34px 0 8px; padding-top: 8px; border-top: 1px solid var(--line); }
h3 { font-size: 15px; margin: 0 0 2px; }
p { margin: 6px 0; max-width: 80ch; }
.meta, .desc, .note { color: var(--mute); }
.desc { font-size: 13px; margin: 2px 0 4px; }
.note { font-size: 13px; }
.banner { background: #fff4ce; border: 1px solid #e8d48b; padding: 8px 12px; border-radius: 6px; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { padding: 5px 10px; border-bottom: 1px solid var(--line); text-align: right; white-space: nowrap; }
th { font-weight: 600; font-size: 13px; color: var(--mute); border-bottom: 2px solid #cfcfd4; vertical-align: bottom; white-space: normal; }
td.name, th.name { text-align: left; }
table.board td { font-size: 15px; }
table.board tr:first-child td { font-weight: 600; }
.swatch { display: inline-block; width: 10px; height: 10px; border-radius: 50%; margin-right: 7px; }
.scroll { overflow-x: auto; }
.fig { max-width: 960px; }
.fig svg { display: block; width: 100%; height: auto; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(440px, 1fr)); gap: 14px; }
.card { background: #fff; border: 1px solid var(--line); border-radius: 8px; padding: 10px 12px; }
details { margin-top: 4px; font-size: 13px; }
details table td, details table th { padding: 2px 6px; font-size: 12px; }
summary { cursor: pointer; color: var(--mute); }
.inf { color: var(--warn); font-weight: 600; }
"#;

fn swatch(c: &str) -> String {
    format!(r#"<span class="swatch" style="background:{c}"></span>"#)
}

fn cell_num(v: f64, digits: usize) -> String {
    if v.is_infinite() {
        r#"<span class="inf">∞</span>"#.into()
    } else {
        esc(&NumberStyle::LEADERBOARD.significant(v, digits))
    }
}

/// The battery scenario's one-line description (its `description` key after the base chain;
/// empty when it gives none); None for a name outside the battery.
fn description(name: &str) -> Option<String> {
    if !super::BATTERY.contains(&name) {
        return None;
    }
    let source = crate::scenario::ScenarioSource::load(name).ok()?;
    Some(source.table.get("description").and_then(toml::Value::as_str).unwrap_or_default().to_string())
}

/// `report.html`: one self-contained page (inline CSS and SVG; no scripts, fonts or images to
/// fetch) with the leaderboard, the heatmap of err_q / err_q(raw), one chart per scenario
/// with 95% intervals, and the consistency (ANEES) panel.
pub fn report_html(lb: &Leaderboard, meta: &ReportMeta) -> String {
    let mut s = String::new();
    let title = format!("arekf-bench suite v{}", meta.suite_version);
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" \
         content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        esc(&title)
    );
    let _ = writeln!(s, "<h1>{}</h1>", esc(&title));
    let _ = writeln!(
        s,
        r#"<p class="meta">{} × {} × {} · {}</p>"#,
        crate::output::count(lb.scenarios.len(), "scenario"),
        seeds_text(lb),
        crate::output::count(lb.estimators.len(), "estimator"),
        esc(&meta.generator)
    );
    if meta.quick {
        s.push_str(r#"<p class="banner">Quick suite (few seeds, short runs): a smoke test, not numbers to compare.</p>"#);
    }
    let colours = &lb.estimators;

    // Leaderboard.
    s.push_str("<h2>Leaderboard</h2>\n");
    s.push_str(
        "<p>Each scenario ranks the estimators by the median over seeds of the position error \
         err_q (a diverged seed counts as ∞); the board orders them by their mean rank. \
         <em>err_q / raw</em> is the geometric mean, over the scenarios where it is finite, of the \
         error relative to the raw encoder reading: below 1 the filter beats the sensor it \
         filters.</p>\n",
    );
    if let Some(note) = failed_note(lb) {
        let note = esc(&note.replace("**", "").replace('`', ""));
        let _ = writeln!(s, r#"<p class="banner">{note}</p>"#);
    }
    let (head, rows, right) = leaderboard_rows(lb);
    s.push_str(r#"<div class="scroll"><table class="board"><thead><tr>"#);
    for (j, h) in head.iter().enumerate() {
        let _ = write!(s, r#"<th{}>{}</th>"#, if right[j] { "" } else { r#" class="name""# }, esc(h));
    }
    s.push_str("</tr></thead><tbody>\n");
    for r in &rows {
        s.push_str("<tr>");
        for (j, c) in r.iter().enumerate() {
            if j == 1 {
                let _ = write!(
                    s,
                    r#"<td class="name">{}{}</td>"#,
                    swatch(&palette_hex(colour_index(colours, c))),
                    esc(c)
                );
            } else {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</tbody></table></div>\n");
    s.push_str(
        r#"<p class="note">mean rank: 1 is first in every scenario. finite in: scenarios entering the geometric mean (the others are ∞, the filter or raw diverged there). diverged &gt; half: scenarios in which the estimator diverged in more than half of the seeds. µs/step: mean wall time of one control period, plant included.</p>"#,
    );

    // Heatmap.
    let order: Vec<String> = lb.rows.iter().map(|r| r.estimator.clone()).collect();
    let cols: Vec<String> = lb.scenarios.iter().map(|s| s.scenario.clone()).collect();
    if lb.has_raw() {
        s.push_str("<h2>Error relative to the raw encoder</h2>\n");
        s.push_str(
            "<p>err_q / err_q(raw) per estimator and scenario, colour on a log scale: blue is better \
             than the raw reading, red worse.</p>\n",
        );
        let cells: Vec<Vec<HeatCell>> = order
            .iter()
            .map(|e| {
                (0..cols.len())
                    .map(|j| {
                        let sc = lb.score(j, e);
                        HeatCell {
                            value: sc.and_then(|x| x.ratio_to_raw).unwrap_or(f64::NAN),
                            diverged: sc.map_or(0.0, |x| x.divergence_rate),
                            failed: sc.map_or((0, 0), |x| (x.failed, x.err_q.len())),
                        }
                    })
                    .collect()
            })
            .collect();
        let map = ScoreHeatmap {
            title: "err_q / err_q(raw), median over seeds".into(),
            value_label: "ratio to raw".into(),
            rows: order.clone(),
            columns: cols.clone(),
            cells,
            centre: 1.0,
        };
        match score_heatmap_svg(&map) {
            Ok(svg) => {
                let _ = writeln!(s, r#"<div class="fig">{svg}</div>"#);
            }
            Err(e) => {
                let _ = writeln!(s, "<p>(no heatmap: {})</p>", esc(&e.to_string()));
            }
        }
    }

    // Per scenario.
    s.push_str("<h2>Per scenario</h2>\n");
    let any_small = lb.scenarios.iter().any(|sc| sc.seeds < 6);
    let _ = writeln!(
        s,
        "<p>Median err_q over seeds (dot) and its 95% confidence interval (whisker: the order \
         statistics whose binomial coverage is at least 95%{}), on a log axis; the dashed line is \
         raw's median. An interval reaching a diverged seed ends in an arrow, and ∞ at the top \
         is a median that diverged.</p>",
        if any_small {
            "; with fewer than 6 seeds no interval reaches 95%, and the whisker is the full range"
        } else {
            ""
        }
    );
    s.push_str(r#"<div class="grid">"#);
    for (j, sc) in lb.scenarios.iter().enumerate() {
        let raw = lb.score(j, super::score::RAW).map(|x| x.headline).filter(|v| v.is_finite());
        let chart = IntervalChart {
            title: sc.scenario.clone(),
            y_label: "err_q [rad]".into(),
            points: order
                .iter()
                .filter_map(|e| lb.score(j, e))
                .map(|x| IntervalPoint {
                    label: x.estimator.clone(),
                    colour: colour_index(colours, &x.estimator),
                    value: x.headline,
                    low: x.headline_ci.0,
                    high: x.headline_ci.1,
                    diverged: x.divergence_rate,
                    failed: (x.failed, x.err_q.len()),
                })
                .collect(),
            reference: raw.map(|v| (String::new(), v)),
        };
        let svg = interval_chart_svg(&chart)
            .unwrap_or_else(|e| format!("<p>(no chart: {})</p>", esc(&e.to_string())));
        let _ = write!(
            s,
            r#"<div class="card"><div class="fig">{svg}</div><p class="desc">{}</p>"#,
            esc(&description(&sc.scenario).unwrap_or_default()),
        );
        s.push_str(
            "<details><summary>numbers</summary><table><thead><tr><th class=\"name\">estimator</th><th>rank</th>\
             <th>err_q</th><th>95% CI</th><th>err_dq</th><th>div.</th><th>ANEES</th><th>µs/step</th></tr></thead><tbody>",
        );
        let mut scores: Vec<&Score> = sc.scores.iter().collect();
        scores.sort_by(|a, b| a.rank.total_cmp(&b.rank).then_with(|| a.estimator.cmp(&b.estimator)));
        for x in scores {
            let _ = write!(
                s,
                "<tr><td class=\"name\">{}</td><td>{}</td><td>{}</td><td>{}–{}</td><td>{}</td><td>{}/{}</td><td>{}</td><td>{}</td></tr>",
                esc(&x.estimator),
                if x.has_failures() {
                    esc(&x.failed_text())
                } else {
                    NumberStyle::LEADERBOARD.significant(x.rank, 2)
                },
                cell_num(x.headline, 3),
                cell_num(x.headline_ci.0, 2),
                cell_num(x.headline_ci.1, 2),
                cell_num(x.err_dq, 3),
                x.diverged,
                x.err_q.len(),
                cell_num(x.anees, 3),
                cell_num(x.us_per_step, 3)
            );
        }
        s.push_str("</tbody></table></details></div>\n");
    }
    s.push_str("</div>\n");

    // Consistency.
    let filters: Vec<String> = order
        .iter()
        .filter(|e| {
            lb.scenarios.iter().enumerate().any(|(j, _)| lb.score(j, e).is_some_and(|x| x.anees.is_finite()))
        })
        .cloned()
        .collect();
    if !filters.is_empty() {
        s.push_str("<h2>Consistency</h2>\n");
        s.push_str(
            "<p>ANEES (mean over the run of eᵀP⁻¹e / 4, averaged over the completed seeds) per filter \
             and scenario. A filter whose covariance tells the truth scores near 1; the shaded band \
             is where the average of M seeds of a consistent filter falls with 95% probability, \
             χ²(4M)/(4M). Far above: overconfident (P too small); below: too cautious.</p>\n",
        );
        let seeds = lb.scenarios.iter().map(|sc| sc.seeds).max().unwrap_or(1) as u64;
        let chart = ConsistencyChart {
            title: format!(
                "ANEES per filter and scenario (band: a consistent filter, {})",
                crate::output::count(seeds as usize, "seed")
            ),
            scenarios: cols.clone(),
            series: filters
                .iter()
                .map(|e| ConsistencySeries {
                    label: e.clone(),
                    colour: colour_index(colours, e),
                    values: (0..cols.len()).map(|j| lb.score(j, e).map_or(f64::NAN, |x| x.anees)).collect(),
                })
                .collect(),
            band: anees_band(4, seeds).map_or((f64::NAN, f64::NAN), |(lo, hi)| (lo / 4.0, hi / 4.0)),
            expected: 1.0,
        };
        match consistency_svg(&chart) {
            Ok(svg) => {
                let _ = writeln!(s, r#"<div class="fig">{svg}</div>"#);
            }
            Err(e) => {
                let _ = writeln!(s, "<p>(no consistency chart: {})</p>", esc(&e.to_string()));
            }
        }
    }

    s.push_str("<h2>How the score is computed</h2>\n<ul class=\"note\">");
    for li in [
        "Per run: err_q = √((est_rmse_q1² + est_rmse_q2²)/2), err_dq likewise from the velocities; a run that diverged scores +∞.",
        "Per scenario and estimator: the headline is the median of err_q over the seeds (for an even count the mean of the two middle values, ∞ if either is), so an estimator that diverges in half of the seeds or more scores ∞.",
        "Per scenario the estimators are ranked by headline, 1 = best; equal headlines (two ∞ included) share the mean of their ranks. The leaderboard orders by the mean rank over the scenarios.",
        "err_q / raw: per scenario the headline over raw's; the geometric mean is over the scenarios where that ratio is finite, their count beside it.",
        "All estimators run the same seeds (paired); truth, an oracle that reads the true state, is left out.",
        "A run a plug-in failed by the protocol (a crash, garbage, a timeout) is no result: in a scenario where it has one the estimator is not ranked and has no ratio, its row shows failed k/N, and such rows are listed last.",
    ] {
        let _ = write!(s, "<li>{}</li>", esc(li));
    }
    s.push_str("</ul>\n</main>\n</body>\n</html>\n");
    s
}
