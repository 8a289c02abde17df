//! The benchmark suite: a fixed battery of scenarios that everybody runs the same way, the
//! scoring rule that turns its summary rows into a leaderboard, and the reports
//! (`leaderboard.md`, `report.html`).
//!
//! The battery (version [`SUITE_VERSION`]) is sixteen scenarios. `nominal` (Table I plant, no
//! disturbance, filters told the true noise), `paper` and `matched` are the ordinary presets;
//! `realistic` is the preset of the same name (the realistic-arm model); every other one is a
//! file under `scenarios/suite/` that starts from `nominal` (`base = "nominal"`) and changes one
//! thing, so that each isolates one kind of mismatch. All are built into the binary, and
//! [`crate::scenario::ScenarioSource::load`] finds them by name like any preset.
//!
//! What the suite command does with this module:
//! 1. [`select`] the battery (all of it, or `--only` names), [`BatteryScenario::source`] per
//!    scenario (with [`QUICK_DURATION`] set for `--quick`), and run every (scenario,
//!    estimator, seed);
//! 2. turn each finished run into a [`SuiteRun`] ([`SuiteRun::from_record`], or
//!    [`parse_summary`] + [`attach_timing`] from files);
//! 3. [`score`] them into a [`Leaderboard`], and write [`leaderboard_md`] and [`report_html`].

mod report;
mod run;
mod score;

pub use crate::stats::{median, median_ci95};
pub use report::{Provenance, ReportMeta, leaderboard_csv, leaderboard_md, report_html};
pub use run::default_estimators;
pub(crate) use run::stage_results;
pub(crate) use run::{SuiteOptions, list, manifest, plan};
pub(crate) use score::ORACLE;
pub use score::{Leaderboard, SuiteRun, attach_timing, parse_summary, score};

use crate::registry::Registry;
pub use crate::scenario::SUITE_PRESETS;
use crate::scenario::ScenarioSource;
use crate::{Error, Result};

/// Version of the battery. Any change to a battery scenario (added, removed, or a value
/// changed, including through the presets it is built on) must bump it.
pub const SUITE_VERSION: u32 = 1;

/// Seeds per (scenario, estimator) of the default suite.
pub(crate) const DEFAULT_SEEDS: usize = 20;
/// Seeds of `--quick`.
pub(crate) const QUICK_SEEDS: usize = 3;
/// Duration of every run under `--quick`, s.
pub const QUICK_DURATION: f64 = 4.0;

/// The battery, in report order: scenario names, each a preset of [`PRESETS`](crate::scenario::PRESETS) or
/// [`SUITE_PRESETS`].
pub const BATTERY: [&str; 16] = [
    "nominal",
    "paper",
    "matched",
    "payload-1.5",
    "payload-3.0",
    "load-constant",
    "load-sinusoid",
    "friction",
    "q-overconfident",
    "r-pessimistic",
    "outliers",
    "dropouts",
    "quantized",
    "positions-only",
    "x0-error",
    "realistic",
];

/// One battery scenario, ready to run.
#[derive(Debug, Clone)]
pub struct BatteryScenario {
    /// Its name (the summary's `scenario` column).
    pub name: &'static str,
    /// Its one-line description.
    pub description: String,
    /// The scenario source (base presets already merged), to which `--set`-style overrides
    /// such as [`QUICK_DURATION`] can still be applied before `resolve()`.
    pub source: ScenarioSource,
}

/// Loads battery scenario `name` (one of [`BATTERY`]) and checks that it resolves.
///
/// # Errors
/// [`Error::Usage`] for a name outside the battery; a load or validation error of the preset
/// (a bug: the tests load every one).
pub fn load(registry: &Registry, name: &str) -> Result<BatteryScenario> {
    let Some(&name) = BATTERY.iter().find(|n| **n == name) else {
        return Err(unknown(name));
    };
    let source =
        ScenarioSource::load(name).map_err(|e| Error::Usage(format!("battery scenario `{name}`: {e}")))?;
    let sc = source.resolve(registry).map_err(|e| Error::Usage(format!("battery scenario `{name}`: {e}")))?;
    Ok(BatteryScenario { name, description: sc.description, source })
}

/// The battery scenarios named in `only` (all of them, in battery order, when `only` is
/// empty); repeated names count once. Every name is checked before anything is loaded.
///
/// # Errors
/// [`Error::Usage`] naming the first name that is not in the battery, and what
/// [`load`] returns.
pub(crate) fn select(registry: &Registry, only: &[String]) -> Result<Vec<BatteryScenario>> {
    if let Some(bad) = only.iter().find(|n| !BATTERY.contains(&n.as_str())) {
        return Err(unknown(bad));
    }
    BATTERY
        .iter()
        .filter(|n| only.is_empty() || only.iter().any(|o| o == *n))
        .map(|n| load(registry, n))
        .collect()
}

/// The text of `suite --list`: the battery version, then one line per scenario (name and
/// description, aligned).
///
/// # Errors
/// What `select` returns.
pub fn list_text(registry: &Registry) -> Result<String> {
    Ok(list_of(&select(registry, &[])?))
}

/// The text of `suite --list` for `shown`, some of the battery's scenarios (`--only`): the
/// header says how many of the battery's these are.
pub(crate) fn list_of(shown: &[BatteryScenario]) -> String {
    let width = shown.iter().map(|b| b.name.len()).max().unwrap_or(0);
    let mut s = if shown.len() == BATTERY.len() {
        format!("battery v{SUITE_VERSION}: {}\n", crate::output::count(shown.len(), "scenario"))
    } else {
        format!(
            "battery v{SUITE_VERSION}: {} of {}\n",
            shown.len(),
            crate::output::count(BATTERY.len(), "scenario")
        )
    };
    for b in shown {
        s.push_str(&format!("  {:width$}  {}\n", b.name, b.description));
    }
    s
}

fn unknown(name: &str) -> Error {
    Error::Usage(format!(
        "`{name}` is not a battery scenario (battery v{SUITE_VERSION}: {})",
        BATTERY.join(", ")
    ))
}
