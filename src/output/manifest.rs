//! `manifest.json` and the long-run engine's `plan.json` (docs/outputs.md): one serde type per
//! kind of command, used by the writer and by every reader (`merge`, `--resume`, the publish).
//! [`Manifest`] is the manifest of `run` and `sweep`; [`SuiteManifest`] the suite's. A plan is
//! the manifest the command will publish, with its `command` and without `files`.
//!
//! The files are written with their keys sorted (as `serde_json` orders an object), at every
//! level, whatever the order of the fields here.

use crate::scenario::{GridAxis, PlantChange, Scenario};
use serde::{Deserialize, Serialize};

/// The tool and library versions every manifest records.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Versions {
    /// `arekf-bench`.
    pub tool: String,
    /// The crate's version.
    pub version: String,
    /// MuJoCo's version string.
    pub mujoco: String,
    /// The mujoco-rs version the crate is built with.
    pub mujoco_rs: String,
    /// The git revision the binary was built from.
    pub git_revision: String,
}

impl Versions {
    /// The versions of this binary.
    pub fn current() -> Self {
        Self {
            tool: "arekf-bench".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            mujoco: mujoco_rs::mujoco_version().into(),
            mujoco_rs: "7.0.0".into(),
            git_revision: env!("AREKF_GIT_REVISION").into(),
        }
    }
}

/// Shard `index` of `count` (`--shard I/N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, 0-based.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The shard `(i, n)`, as the engine takes it.
    pub fn new((index, count): (usize, usize)) -> Self {
        Self { index, count }
    }
}

/// Timing of one grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CellTiming {
    /// Control steps.
    pub steps: usize,
    /// Plant steps per control step.
    pub substeps: usize,
    /// Plant timestep, s.
    pub plant_timestep: f64,
}

/// The manifest of `run` and `sweep` (and the plan of a sweep).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Tool, crate, MuJoCo and mujoco-rs versions and the git revision.
    #[serde(flatten)]
    pub versions: Versions,
    /// `sweep` in a plan; absent in a published manifest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    /// The base scenario, resolved (after `--set`, before the grid).
    pub scenario: Scenario,
    /// The grid's axes.
    pub grid: Vec<GridAxis>,
    /// Cell labels, in grid order.
    pub cells: Vec<String>,
    /// Each cell's timing.
    pub cell_timing: Vec<CellTiming>,
    /// Estimator names as shown in the outputs.
    pub estimators: Vec<String>,
    /// What each estimator is (`exec:…` for a plug-in); only when a plug-in runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator_specs: Option<Vec<String>>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Every `[plant]` override that changed a value of the model file.
    pub plant_overrides: Vec<PlantChange>,
    /// The shard, for a `--shard` run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// The report's metric (a sweep's manifest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric: Option<String>,
    /// Whether traces were written (a sweep's manifest and plan; absent when not).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub traces: bool,
    /// Where the bound's Jacobian came from (`--bound`); absent for the default, analytic.
    #[serde(default, skip_serializing_if = "crate::bound::BoundMode::is_analytic")]
    pub bound: crate::bound::BoundMode,
    /// The published files (added by the publish).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<Vec<String>>,
}

/// One battery scenario of a [`SuiteManifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteScenario {
    /// Battery name.
    pub name: String,
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Control steps.
    pub steps: usize,
    /// Plant steps per control step.
    pub substeps: usize,
    /// Plant timestep, s.
    pub plant_timestep: f64,
}

/// The manifest (and plan) of `suite`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteManifest {
    /// Tool, crate, MuJoCo and mujoco-rs versions and the git revision.
    #[serde(flatten)]
    pub versions: Versions,
    /// Always `suite`.
    pub command: String,
    /// The battery's version.
    pub suite_version: u32,
    /// Whether it was a `--quick` suite.
    pub quick: bool,
    /// The battery scenarios, in run order.
    pub scenarios: Vec<SuiteScenario>,
    /// Estimator names as shown in the outputs.
    pub estimators: Vec<String>,
    /// What each estimator is; only when a plug-in runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator_specs: Option<Vec<String>>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// The shard, for a `--shard` run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// Where the bound's Jacobian came from (`--bound`); absent for the default, analytic.
    #[serde(default, skip_serializing_if = "crate::bound::BoundMode::is_analytic")]
    pub bound: crate::bound::BoundMode,
    /// The arm the battery ran on, for `suite --set plant.model=…` (absent: the battery's own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    /// With `arm`: that these numbers are not comparable with the battery on Table I.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_note: Option<String>,
    /// The published files (added by the publish).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<Vec<String>>,
}

/// A manifest the publish completes with the list of files it published.
pub trait Published: Serialize {
    /// Records the published files (relative paths, sorted).
    fn set_files(&mut self, files: Vec<String>);
}

impl Published for Manifest {
    fn set_files(&mut self, files: Vec<String>) {
        self.files = Some(files);
    }
}

impl Published for SuiteManifest {
    fn set_files(&mut self, files: Vec<String>) {
        self.files = Some(files);
    }
}

/// What every manifest and plan says about itself, whatever its command: enough to tell a
/// suite from a sweep, a shard from a whole run, and which files a publish wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
pub(crate) struct ManifestHead {
    /// `sweep` or `suite` (in a plan; a suite's manifest too).
    #[serde(default)]
    pub command: Option<String>,
    /// The shard.
    #[serde(default)]
    pub shard: Option<Shard>,
    /// The published files.
    #[serde(default)]
    pub files: Vec<String>,
}

/// A manifest's text: pretty JSON with its keys sorted, and a final newline.
pub(crate) fn to_text<M: Serialize>(m: &M) -> String {
    let mut text = serde_json::to_value(m).and_then(|v| serde_json::to_string_pretty(&v)).unwrap_or_default();
    text.push('\n');
    text
}

/// Reads manifest or plan `path` as `M`.
///
/// # Errors
/// [`crate::Error::Io`] when it cannot be read, [`crate::Error::Usage`] naming the file and
/// what does not fit.
pub(crate) fn read<M: for<'de> Deserialize<'de>>(path: &std::path::Path) -> crate::Result<M> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
    parse(&text).map_err(|m| crate::Error::Usage(format!("{}: {m}", path.display())))
}

/// Parses manifest text as `M`.
///
/// # Errors
/// What does not fit, in one line.
pub(crate) fn parse<M: for<'de> Deserialize<'de>>(text: &str) -> std::result::Result<M, String> {
    serde_json::from_str(text).map_err(|e| crate::error::one_line(&e.to_string()))
}
