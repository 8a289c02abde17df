//! Loading: a scenario's base chain (`base = "…"`), its TOML layers merged, `--set` and
//! `--grid` overrides with where each `[plant]` value came from (the override rule), and the
//! resolution to a validated [`Scenario`].

use super::{PLANT_OVERRIDE_KEYS, Scenario, check_estimator_tables, presets};
use crate::error::one_line;
use crate::estimator::Registry;
use crate::plant::{PerJoint, builtin_arm, builtin_model};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where a `[plant]` value of a scenario came from, for the override rule (docs/scenarios.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// A file of the base chain: 0 the file loaded, 1 its `base`, 2 that one's `base`, …
    Layer(usize),
    /// `--set`.
    Set,
    /// `--grid`.
    Grid,
}

/// The unparsed source of a scenario: TOML text plus where it came from.
#[derive(Debug, Clone, Default)]
pub struct ScenarioSource {
    /// The TOML table, with any `--set` already applied.
    pub table: toml::Table,
    /// The file it came from (None for a preset), to resolve a relative `plant.model`.
    pub file: Option<PathBuf>,
    /// The scenarios of the base chain as messages name them, the one loaded first (a file by
    /// its path, a built-in one as ``scenario `NAME` ``). Empty for a table given directly.
    pub layers: Vec<String>,
    /// The origin of `plant.model` and of each `[plant]` parameter override in `table`. A key
    /// not listed here was given with the table (a manifest's resolved scenario) and applies.
    pub plant_origins: std::collections::BTreeMap<String, Origin>,
}

/// A `[plant]` parameter override that the override rule leaves out (docs/scenarios.md).
#[derive(Debug, Clone, PartialEq)]
pub struct DroppedOverride {
    /// The key, `plant.m2` ….
    pub key: String,
    /// The value the scenario gave.
    pub value: toml::Value,
    /// The scenario it came from (a file path or ``scenario `NAME` ``).
    pub from: String,
    /// The model, as the scenario names it.
    pub model: String,
    /// What named the model: a file path, ``scenario `NAME` ``, `--set` or `--grid`.
    pub model_from: String,
}

impl std::fmt::Display for DroppedOverride {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} from {} is not applied to the model {} ({} names it): ",
            self.key, self.value, self.from, self.model, self.model_from
        )?;
        if self.model_from.starts_with("--") {
            write!(
                f,
                "with the model given on the command line, only --set and --grid override its parameters"
            )
        } else {
            write!(f, "only that scenario, one based on it, --set and --grid override the model's parameters")
        }
    }
}

/// The `[plant]` keys that add to the model rather than replace a value of its file (the
/// payload): they mean the same on any arm, so the override rule does not drop them.
pub const RELATIVE_PLANT_KEYS: [&str; 2] = ["payload", "payload_offset"];

fn tracked_plant_key(k: &str) -> bool {
    k == "model" || PLANT_OVERRIDE_KEYS.contains(&k) || RELATIVE_PLANT_KEYS.contains(&k)
}

impl ScenarioSource {
    /// A preset name or a file path; a path to an existing file wins over a preset name.
    ///
    /// # Errors
    /// An unreadable file, malformed TOML, or an unknown name.
    ///
    /// A top-level `base = "NAME"` key (a preset name, or a file path relative to the file that
    /// names it) starts the scenario from that one: its tables are merged key by key, this
    /// file's values winning (arrays and scalars are replaced whole). Bases may chain.
    pub fn load(name_or_file: &str) -> Result<Self> {
        let mut src = Self::load_one(name_or_file)?;
        src.note_layer(layer_name(name_or_file, src.file.is_some()), &src.table.clone());
        let mut seen = vec![name_or_file.to_string()];
        while let Some(base) = src.table.remove("base") {
            let toml::Value::String(base) = base else {
                return Err(Error::scenario("base", "must be a string: a preset name or a file path"));
            };
            let near = src.file.as_deref().and_then(Path::parent).map(|dir| dir.join(&base));
            let parent_name = match near {
                Some(p) if p.is_file() => p.to_string_lossy().into_owned(),
                _ => base.clone(),
            };
            if seen.contains(&parent_name) || seen.len() > 16 {
                return Err(Error::scenario(
                    "base",
                    format!("`{base}` makes a cycle ({} -> {base})", seen.join(" -> ")),
                ));
            }
            seen.push(parent_name.clone());
            let mut parent = Self::load_one(&parent_name)
                .map_err(|e| Error::scenario("base", format!("`{base}`: {e}")))?;
            src.note_layer(layer_name(&parent_name, parent.file.is_some()), &parent.table);
            merge_tables(&mut parent.table, std::mem::take(&mut src.table));
            src.table = parent.table;
        }
        Ok(src)
    }

    /// Records the next layer of the base chain: its name, and as the origin of each of its
    /// `[plant]` keys that no layer above it (nearer the file loaded) set.
    fn note_layer(&mut self, name: String, table: &toml::Table) {
        let layer = self.layers.len();
        self.layers.push(name);
        if let Some(toml::Value::Table(plant)) = table.get("plant") {
            for k in plant.keys().filter(|k| tracked_plant_key(k)) {
                self.plant_origins.entry(k.clone()).or_insert(Origin::Layer(layer));
            }
        }
    }

    fn load_one(name_or_file: &str) -> Result<Self> {
        let path = Path::new(name_or_file);
        // Any existing path but a folder: a regular file, or a pipe such as `<(…)` or
        // /dev/stdin (an empty one is the paper's setup, as an empty file is).
        if path.metadata().is_ok_and(|m| !m.is_dir()) {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            let mut table = parse_toml(&text, name_or_file)?;
            // A relative `plant.model` in a file is relative to that file; one given later by
            // `--set` or `--grid` is relative to the current folder (resolved in `resolve`).
            for section in ["plant", "nominal"] {
                if let Some(toml::Value::Table(t)) = table.get_mut(section)
                    && let Some(toml::Value::String(model)) = t.get_mut("model")
                    && Path::new(model.as_str()).is_relative()
                    && builtin_model(std::ffi::OsStr::new(model.as_str())).is_none()
                    && builtin_arm(std::ffi::OsStr::new(model.as_str())).is_none()
                {
                    let joined = path.parent().unwrap_or(Path::new(".")).join(model.as_str());
                    *model = joined.to_string_lossy().into_owned();
                }
            }
            // A file without a `name` is named after itself, not after the default (`paper`).
            if !table.contains_key("name")
                && let Some(stem) = path.file_stem()
            {
                table.insert("name".into(), toml::Value::String(stem.to_string_lossy().into_owned()));
            }
            return Ok(Self { table, file: Some(path.to_path_buf()), ..Self::default() });
        }
        match presets::builtin(name_or_file) {
            Some(text) => Ok(Self { table: parse_toml(text, name_or_file)?, ..Self::default() }),
            None => {
                let names: Vec<&str> = presets::builtin_names().collect();
                if path.is_dir() {
                    return Err(Error::Usage(format!(
                        "scenario {name_or_file}: is a folder, not a scenario file (a TOML file or a preset name)"
                    )));
                }
                if name_or_file.contains(['/', '\\']) || name_or_file.ends_with(".toml") {
                    return Err(Error::Usage(format!(
                        "scenario file {name_or_file}: no such file (nor a preset name: {})",
                        names.join(", ")
                    )));
                }
                Err(Error::Usage(format!(
                    "unknown scenario `{name_or_file}`: not a file and not a preset ({})",
                    names.join(", ")
                )))
            }
        }
    }

    /// A scenario from TOML text (`name` names it in errors); a missing `name` key defaults to
    /// the paper preset's, as for presets.
    ///
    /// # Errors
    /// Malformed TOML, with line and column.
    pub fn from_toml(text: &str, name: &str) -> Result<Self> {
        let mut src = Self { table: parse_toml(text, name)?, ..Self::default() };
        src.note_layer(format!("scenario `{name}`"), &src.table.clone());
        Ok(src)
    }

    /// Applies `KEY=VALUE`, KEY a dotted path; VALUE is a TOML value (`1.5`, `[1, 0.5]`,
    /// `"sign"`), or a bare word taken as a string (`sign`).
    ///
    /// # Errors
    /// A malformed assignment.
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| Error::Usage(format!("--set `{assignment}`: expected KEY=VALUE")))?;
        self.set_value(key.trim(), parse_value(value.trim()))
    }

    /// Sets one dotted key to a TOML value, creating tables on the way, as a `--set` does.
    ///
    /// # Errors
    /// When a path component is not a table.
    pub fn set_value(&mut self, key: &str, value: toml::Value) -> Result<()> {
        self.set_value_as(key, value, Origin::Set)
    }

    /// [`Self::set_value`], recording `origin` (`--set` or `--grid`) for a `[plant]` key.
    ///
    /// # Errors
    /// When a path component is not a table.
    pub fn set_value_as(&mut self, key: &str, value: toml::Value, origin: Origin) -> Result<()> {
        if key == "plant" {
            self.plant_origins.clear();
            if let toml::Value::Table(t) = &value {
                for k in t.keys().filter(|k| tracked_plant_key(k)) {
                    self.plant_origins.insert(k.clone(), origin);
                }
            }
        } else if let Some(k) = key.strip_prefix("plant.")
            && tracked_plant_key(k)
        {
            self.plant_origins.insert(k.to_string(), origin);
        }
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(Error::scenario(key, "is not a valid dotted key"));
        }
        let mut table = &mut self.table;
        for p in &parts[..parts.len() - 1] {
            let entry = table.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table =
                entry.as_table_mut().ok_or_else(|| Error::scenario(key, format!("`{p}` is not a table")))?;
        }
        table.insert(parts[parts.len() - 1].to_string(), value);
        Ok(())
    }

    /// Deserializes and validates; each `[estimator.<name>]` table is read by the tuning type
    /// of `registry`'s row `<name>`, and every tuned estimator of `registry` gets its resolved
    /// table.
    ///
    /// # Errors
    /// [`Error::Scenario`] naming the first unknown key, wrong type or out-of-range value.
    pub fn resolve(&self, registry: &Registry) -> Result<Scenario> {
        for (section, old, new) in RENAMED {
            if self.table.get(*section).and_then(|t| t.as_table()).is_some_and(|t| t.contains_key(*old)) {
                return Err(Error::scenario(
                    format!("{section}.{old}"),
                    format!("was renamed: use `{section}.{new}`"),
                ));
            }
        }
        let mut table = self.table.clone();
        let dropped = self.dropped_plant_overrides();
        if let Some(toml::Value::Table(plant)) = table.get_mut("plant") {
            for d in &dropped {
                plant.remove(d.key.trim_start_matches("plant."));
            }
        }
        let mass_keys = super::MassKeysGiven::of(table.get("estimator").and_then(toml::Value::as_table));
        check_estimator_tables(&mut table, registry)?;
        let value = toml::Value::Table(table.clone());
        let mut sc: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            Error::scenario(
                if path == "." { "(top level)".into() } else { path },
                one_line(&e.inner().to_string()),
            )
        })?;
        // Store the model paths absolute, so the manifest (and `merge`) work from any folder.
        for model in [&mut sc.plant.model, &mut sc.nominal.model] {
            if let Some(m) = model.as_ref()
                && m.is_relative()
                && builtin_model(m.as_os_str()).is_none()
                && builtin_arm(m.as_os_str()).is_none()
                && let Ok(abs) = std::path::absolute(m)
            {
                *model = Some(abs);
            }
        }
        if sc.nominal.from_model {
            let given: Vec<String> = table
                .get("nominal")
                .and_then(toml::Value::as_table)
                .map(|t| t.keys().cloned().collect())
                .unwrap_or_default();
            sc.nominal = nominal_from_model(&sc, &given)?;
        }
        // The payload keys not given follow link 2's nominal mass; on a model that may be an
        // arm with n joints, its end-effector body's, once the plan has loaded it.
        sc.estimator.mass_keys = mass_keys;
        if sc.arm_model_candidate().is_none() {
            sc.estimator.complete_payload_keys(sc.nominal.params().m2)?;
        }
        sc.validate()?;
        Ok(sc)
    }

    /// What the override rule of docs/scenarios.md leaves out: when a scenario names
    /// `plant.model`, a `[plant]` parameter override applies only if it comes from `--set` or
    /// `--grid`, or from the scenario file that names the model or one based on it; an override
    /// inherited through `base` from a scenario written for another model (or for the built-in
    /// one) is dropped. With the model from `--set` or `--grid`, only `--set` and `--grid`
    /// overrides apply. Without `plant.model`, every override applies to the built-in model.
    pub fn dropped_plant_overrides(&self) -> Vec<DroppedOverride> {
        let Some(toml::Value::Table(plant)) = self.table.get("plant") else { return Vec::new() };
        let Some(model) = plant.get("model") else { return Vec::new() };
        let Some(&model_origin) = self.plant_origins.get("model") else { return Vec::new() };
        let mut dropped = Vec::new();
        for k in PLANT_OVERRIDE_KEYS {
            let (Some(value), Some(&origin)) = (plant.get(k), self.plant_origins.get(k)) else { continue };
            let Origin::Layer(j) = origin else { continue };
            let applies = matches!(model_origin, Origin::Layer(i) if j <= i);
            if !applies {
                dropped.push(DroppedOverride {
                    key: format!("plant.{k}"),
                    value: value.clone(),
                    from: self.origin_name(origin),
                    model: model.as_str().map_or_else(|| model.to_string(), str::to_string),
                    model_from: self.origin_name(model_origin),
                });
            }
        }
        dropped
    }

    /// Where each `[plant]` parameter override that applies came from (after the override
    /// rule), by key (`m2` …): a file path, ``scenario `NAME` ``, `--set`, `--grid`, or
    /// `scenario` for a table given directly.
    pub fn plant_sources(&self) -> std::collections::BTreeMap<&'static str, String> {
        let dropped = self.dropped_plant_overrides();
        let plant = self.table.get("plant").and_then(toml::Value::as_table);
        PLANT_OVERRIDE_KEYS
            .into_iter()
            .chain(RELATIVE_PLANT_KEYS)
            .filter(|k| plant.is_some_and(|p| p.contains_key(*k)))
            .filter(|k| !dropped.iter().any(|d| d.key.strip_prefix("plant.") == Some(*k)))
            .map(|k| {
                let name = self
                    .plant_origins
                    .get(k)
                    .map_or_else(|| "scenario".to_string(), |o| self.origin_name(*o));
                (k, name)
            })
            .collect()
    }

    fn origin_name(&self, origin: Origin) -> String {
        match origin {
            Origin::Layer(i) => self.layers.get(i).cloned().unwrap_or_else(|| "scenario".into()),
            Origin::Set => "--set".into(),
            Origin::Grid => "--grid".into(),
        }
    }
}

/// A `[plant]` parameter override that changed a value of the model file, as the manifest's
/// `plant_overrides` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantChange {
    /// The key, `plant.m2` ….
    pub key: String,
    /// The model file's value (for damping, frictionloss and armature, one per joint).
    pub file: serde_json::Value,
    /// The true plant's value, in the same form.
    pub value: serde_json::Value,
    /// Where the override came from: `--set`, `--grid`, a scenario file's path, a built-in
    /// scenario (``scenario `NAME` ``), or `default` (the paper's payload).
    pub source: String,
    /// The grid cell (sweeps with a grid only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
}

/// The overrides of `sc` that change a value of its model file, whose parameters are `file`;
/// `sources` names where each override came from ([`ScenarioSource::plant_sources`]), `cell`
/// labels the grid cell.
#[allow(clippy::float_cmp)] // "changed" means any change: the manifest shows both values
pub fn plant_changes(
    sc: &Scenario,
    file: &crate::plant::ModelParams,
    sources: &std::collections::BTreeMap<&'static str, String>,
    cell: Option<&str>,
) -> Vec<PlantChange> {
    let o = sc.plant.overrides();
    let one = |v: Option<f64>| v.map(|v| vec![v]);
    let joints = |v: Option<PerJoint>| v.map(|v| v.joints().to_vec());
    let rows = [
        ("m1", one(o.m1), vec![file.m[0]]),
        ("m2", one(o.m2), vec![file.m[1]]),
        ("I1", one(o.i1), vec![file.inertia[0]]),
        ("I2", one(o.i2), vec![file.inertia[1]]),
        ("lc1", one(o.lc1), vec![file.lc[0]]),
        ("lc2", one(o.lc2), vec![file.lc[1]]),
        ("damping", joints(o.damping), file.damping.to_vec()),
        ("frictionloss", joints(o.frictionloss), file.frictionloss.to_vec()),
        ("armature", joints(o.armature), file.armature.to_vec()),
        // Relative: the file has none.
        ("payload", one(o.payload), vec![0.0]),
    ];
    let json = |v: &[f64]| if v.len() == 1 { serde_json::json!(v[0]) } else { serde_json::json!(v) };
    rows.into_iter()
        .filter_map(|(k, value, was)| {
            let value = value?;
            (value != was).then(|| PlantChange {
                key: format!("plant.{k}"),
                file: json(&was),
                value: json(&value),
                source: sources.get(k).cloned().unwrap_or_else(|| "default".into()),
                cell: cell.map(str::to_string),
            })
        })
        .collect()
}

/// How a layer of the base chain is named in messages: a file by its path, a built-in
/// scenario as ``scenario `NAME` ``.
fn layer_name(name_or_file: &str, is_file: bool) -> String {
    if is_file { name_or_file.to_string() } else { format!("scenario `{name_or_file}`") }
}

/// Merges `over` into `base`: tables key by key (recursively), anything else replaced.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn parse_toml(text: &str, name: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let at = e.span().map_or(String::new(), |span| {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!(" at line {line}, column {column}")
        });
        Error::Usage(format!("scenario {name}: malformed TOML{at}: {}", one_line(e.message())))
    })
}

/// Keys renamed since earlier versions: (section, old name, new name).
const RENAMED: &[(&str, &str, &str)] = &[("disturbance", "frequency", "frequency_hz")];

/// A `--set`/`--grid` value: TOML if it parses, else a bare string.
pub fn parse_value(text: &str) -> toml::Value {
    match format!("v = {text}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    }
}

/// `nominal.from_model = true`: the nominal parameters extracted from the scenario's MuJoCo
/// model ([`crate::plant::ArmExtract`]); the `[nominal]` keys the scenario gives (`given`) keep
/// their values, so `--set nominal.m2=…` perturbs from the model's set.
///
/// # Errors
/// The analytic engine (no model to read), or a model that fails to load or to extract.
fn nominal_from_model(sc: &Scenario, given: &[String]) -> Result<super::NominalConfig> {
    if sc.plant.engine != super::Engine::Mujoco {
        return Err(Error::scenario(
            "nominal.from_model",
            "reads the nominal parameters from plant.model, which the analytic engine does not have (plant.engine = \"mujoco\")",
        ));
    }
    let choice = sc.plant.joint_choice();
    let model =
        crate::plant::MujocoPlant::load_model_for(sc.plant.model.as_deref(), sc.plant.actuators, &choice)?;
    let arm = crate::plant::ArmExtract::from_model(&model, &choice).map_err(|message| Error::Model {
        source_name: sc.plant.model.as_deref().map_or_else(|| "built-in".into(), |p| p.display().to_string()),
        message,
    })?;
    let p = arm.params;
    let mut n = sc.nominal.clone();
    let keep = |k: &str| given.iter().any(|g| g == k);
    macro_rules! take {
        ($key:literal, $field:ident, $value:expr) => {
            if !keep($key) {
                n.$field = $value;
            }
        };
    }
    take!("m1", m1, p.m1);
    take!("m2", m2, p.m2);
    take!("I1", i1, p.i1);
    take!("I2", i2, p.i2);
    take!("l1", l1, p.l1);
    take!("lc1", lc1, p.lc1);
    take!("lc2", lc2, p.lc2);
    take!("lc1_perp", lc1_perp, p.lc1_perp);
    take!("lc2_perp", lc2_perp, p.lc2_perp);
    take!("g", g, p.g);
    take!("gravity_angle", gravity_angle, p.gravity_angle);
    take!("offset", offset, p.offset);
    take!("sign", sign, p.sign);
    take!("damping", damping, PerJoint::Each(p.damping));
    take!("armature", armature, PerJoint::Each(p.armature));
    Ok(n)
}
