//! The estimator registry: the one table of (name, one-line summary, factory, in-suite flag)
//! that `--help`, the suite's default list, the `[estimator.<name>]` tables of a scenario,
//! docs/estimators.md and the tests read. The built-in rows are [`super::builtins`]; a user's
//! binary adds its own with [`Registry::register`] and hands the registry to
//! [`crate::main_with`], which passes it down to every command.
//!
//! Each estimator owns its tuning: a [`Tuning`] type (serde, `deny_unknown_fields`, `default`)
//! that reads the scenario's `[estimator.<name>]` table and checks its ranges. The shared
//! settings (process model, Ts, Q, R, measurement mode) are one [`EstimatorConfig`] given to
//! every factory.

use super::{Estimator, EstimatorConfig};
use crate::{Error, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::sync::Arc;

/// An estimator's tuning: the type its `[estimator.<name>]` table deserializes to.
///
/// Derive `Serialize`, `Deserialize` (with `#[serde(deny_unknown_fields, default)]`) and
/// `Default` (the defaults a scenario without the table gets); the resolved value is recorded
/// in the manifest, so every field must serialize.
pub trait Tuning: Serialize + DeserializeOwned + Default + 'static {
    /// Checks the ranges of the values.
    ///
    /// # Errors
    /// An [`Error::Scenario`] naming the key (`estimator.<name>.<key>`), the value and the
    /// allowed range.
    fn validate(&self) -> Result<()> {
        Ok(())
    }

    /// The checks of each key on its own, which a scenario's table passes when it is resolved,
    /// before the keys that follow the nominal model are completed
    /// ([`crate::scenario::EstimatorSection`]'s payload keys); [`Tuning::validate`] checks the
    /// completed tuning. The default is all of `validate`.
    ///
    /// # Errors
    /// As [`Tuning::validate`].
    fn validate_keys(&self) -> Result<()> {
        self.validate()
    }
}

/// The tuning of an estimator that has none: its `[estimator.<name>]` table must be empty.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoTuning {}

impl Tuning for NoTuning {}

/// Resolves a given `[estimator.<name>]` table (checked, defaults filled in) to the table the
/// manifest records.
type ResolveFn = dyn Fn(&str, &toml::Table) -> Result<toml::Table> + Send + Sync;
/// Makes the estimator from the shared settings and its (given or resolved) table.
type MakeFn = dyn Fn(&str, &EstimatorConfig, &toml::Table) -> Result<Box<dyn Estimator>> + Send + Sync;

/// One row of the registry.
#[derive(Clone)]
pub struct Entry {
    name: String,
    summary: String,
    in_suite: bool,
    keys: Vec<String>,
    resolve: Arc<ResolveFn>,
    make: Arc<MakeFn>,
}

impl std::fmt::Debug for Entry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Entry").field("name", &self.name).field("keys", &self.keys).finish_non_exhaustive()
    }
}

/// The keys of tuning `T`: the fields of its default value.
fn keys_of<T: Tuning>() -> Vec<String> {
    match toml::Value::try_from(T::default()) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// Reads `[estimator.<name>]` = `given` as `T` (checked by [`Tuning::validate`] after it): an
/// unknown key is one line naming it and the estimator's keys; a wrong type names its key.
fn tuning_of<T: Tuning>(name: &str, keys: &[String], given: &toml::Table) -> Result<T> {
    if let Some(k) = given.keys().find(|k| !keys.contains(k)) {
        let known = if keys.is_empty() {
            format!("`{name}` has no tuning keys")
        } else {
            format!("unknown key `{k}`: the keys of `{name}` are {}", keys.join(", "))
        };
        return Err(Error::scenario(format!("estimator.{name}.{k}"), known));
    }
    let t: T = serde_path_to_error::deserialize(toml::Value::Table(given.clone())).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." { format!("estimator.{name}") } else { format!("estimator.{name}.{path}") };
        Error::scenario(key, crate::error::one_line(&e.inner().to_string()))
    })?;
    Ok(t)
}

/// Tuning `t` of estimator `name` as the table a resolved scenario (and the manifest) records.
///
/// # Errors
/// [`Error::Scenario`] naming `estimator.<name>` when `t` does not serialize to a table.
pub(crate) fn resolved_table<T: Tuning>(name: &str, t: &T) -> Result<toml::Table> {
    match toml::Value::try_from(t) {
        Ok(toml::Value::Table(t)) => Ok(t),
        Ok(_) => Err(Error::scenario(format!("estimator.{name}"), "the tuning is not a table")),
        Err(e) => Err(Error::scenario(format!("estimator.{name}"), crate::error::one_line(&e.to_string()))),
    }
}

impl Entry {
    /// A row for estimator `name` with tuning `T`, made by `factory`.
    fn new<T: Tuning>(
        name: &str,
        summary: &str,
        in_suite: bool,
        factory: impl Fn(&EstimatorConfig, &T) -> Box<dyn Estimator> + Send + Sync + 'static,
    ) -> Self {
        let keys = keys_of::<T>();
        let k = keys.clone();
        let resolve = move |name: &str, given: &toml::Table| -> Result<toml::Table> {
            let t: T = tuning_of(name, &k, given)?;
            t.validate_keys()?;
            resolved_table(name, &t)
        };
        let k = keys.clone();
        let make =
            move |name: &str, cfg: &EstimatorConfig, given: &toml::Table| -> Result<Box<dyn Estimator>> {
                let t: T = tuning_of(name, &k, given)?;
                t.validate()?;
                Ok(factory(cfg, &t))
            };
        Self {
            name: name.to_string(),
            summary: summary.to_string(),
            in_suite,
            keys,
            resolve: Arc::new(resolve),
            make: Arc::new(make),
        }
    }

    /// The estimator's name (`--estimator NAME`, `[estimator.NAME]`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its one-line summary (`--help`, docs/estimators.md).
    pub fn summary(&self) -> &str {
        &self.summary
    }

    /// Whether `suite` runs it when no `--estimator` is given (the built-in filters and `raw`).
    pub fn in_suite(&self) -> bool {
        self.in_suite
    }

    /// The keys of its `[estimator.<name>]` table (sorted; empty for an estimator without
    /// tuning).
    pub fn keys(&self) -> &[String] {
        &self.keys
    }

    /// Makes the estimator from the shared settings and its `[estimator.<name>]` table (given
    /// or resolved; `None` for the defaults). The loop calls [`Estimator::reset`] before a run.
    ///
    /// # Errors
    /// [`Error::Scenario`] for a table its tuning type refuses.
    pub fn build(&self, cfg: &EstimatorConfig, tuning: Option<&toml::Table>) -> Result<Box<dyn Estimator>> {
        (self.make)(&self.name, cfg, tuning.unwrap_or(&toml::Table::new()))
    }
}

/// The keys of `[estimator]` that are shared settings, not an estimator's table: no
/// estimator may take one of these names.
pub const SHARED_KEYS: [&str; 4] = ["discretization", "x0_error", "p0", "plugin"];

/// The estimators a command can run, by name: the built-ins ([`Registry::new`]) and any a
/// user's binary adds ([`Registry::register`]). Plug-ins (`exec:COMMAND`) are not in it: each
/// names itself when started.
#[derive(Clone)]
pub struct Registry {
    entries: Vec<Entry>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::new()
    }
}

impl Registry {
    /// The built-in estimators, in the order the command line lists them.
    pub fn new() -> Self {
        let mut r = Self { entries: Vec::new() };
        super::builtins(&mut r);
        r
    }

    /// Adds a built-in row (inside the crate: the rows of [`super::builtins`]).
    pub(crate) fn builtin<T: Tuning>(
        &mut self,
        name: &str,
        summary: &str,
        in_suite: bool,
        factory: impl Fn(&EstimatorConfig, &T) -> Box<dyn Estimator> + Send + Sync + 'static,
    ) {
        self.entries.push(Entry::new(name, summary, in_suite, factory));
    }

    /// Adds estimator `name` (one-line `summary`), tuned by `T` from the scenario's
    /// `[estimator.<name>]` table and made by `factory` from the shared settings and that
    /// tuning. Use [`NoTuning`] for an estimator without tuning. A registered estimator is not
    /// in the suite's default list.
    ///
    /// # Errors
    /// [`Error::Usage`] when `name` is not a plain name (a lowercase letter, then lowercase
    /// letters, digits, `-` or `_`), is one of the `[estimator]` section's own keys
    /// ([`SHARED_KEYS`]), or is registered already (a built-in's included).
    pub fn register<T: Tuning>(
        &mut self,
        name: &str,
        summary: &str,
        factory: impl Fn(&EstimatorConfig, &T) -> Box<dyn Estimator> + Send + Sync + 'static,
    ) -> Result<&mut Self> {
        if !crate::format::is_plain_name(name) {
            return Err(Error::Usage(format!(
                "estimator name `{name}` is not a plain name (a lowercase letter, then lowercase letters, digits, - or _)"
            )));
        }
        if SHARED_KEYS.contains(&name) {
            return Err(Error::Usage(format!(
                "estimator name `{name}` is a key of the [estimator] section: choose another"
            )));
        }
        if self.knows(name) {
            return Err(Error::Usage(format!("estimator `{name}` is already registered")));
        }
        self.entries.push(Entry::new(name, summary, false, factory));
        Ok(self)
    }

    /// Every row, built-ins first, then the registered ones in registration order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The row of `name`.
    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// Whether `name` is a built-in or registered estimator.
    pub fn knows(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// Every name, in the registry's order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|e| e.name.as_str())
    }

    /// The suite's default estimators: the rows flagged for it (the built-in filters and
    /// `raw`; never `truth`, a registered estimator or a plug-in).
    pub fn suite_names(&self) -> Vec<String> {
        self.entries.iter().filter(|e| e.in_suite).map(|e| e.name.clone()).collect()
    }

    /// Builds estimator `name` from the shared settings and its `[estimator.<name>]` table
    /// (`None`: the defaults).
    ///
    /// # Errors
    /// [`Error::Usage`] for an unknown name, [`Error::Scenario`] for a refused table.
    pub fn build(
        &self,
        name: &str,
        cfg: &EstimatorConfig,
        tuning: Option<&toml::Table>,
    ) -> Result<Box<dyn Estimator>> {
        let e = self.get(name).ok_or_else(|| Error::Usage(format!("unknown estimator `{name}`")))?;
        e.build(cfg, tuning)
    }

    /// The `[estimator]` table of a scenario with every estimator's table resolved: each
    /// table checked by its estimator's tuning type and completed with its defaults, every
    /// tuned estimator's table present (so the manifest records every resolved tuning), an
    /// empty one of an estimator without tuning removed.
    ///
    /// # Errors
    /// [`Error::Scenario`] for a table named after no estimator (naming the known ones), a
    /// value that is not a table, or a table its estimator refuses.
    pub fn resolve_tunings(&self, est: &mut toml::Table) -> Result<()> {
        let unknown: Vec<String> =
            est.keys().filter(|k| !SHARED_KEYS.contains(&k.as_str()) && !self.knows(k)).cloned().collect();
        if let Some(k) = unknown.first() {
            return Err(Error::scenario(
                format!("estimator.{k}"),
                format!(
                    "no estimator is called `{k}`; the estimators are {} (a plug-in's tuning goes in [estimator.plugin.NAME])",
                    self.names().collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        for e in &self.entries {
            let given = match est.remove(&e.name) {
                None => toml::Table::new(),
                Some(toml::Value::Table(t)) => t,
                Some(v) => {
                    return Err(Error::scenario(
                        format!("estimator.{}", e.name),
                        format!("must be a table of `{}`'s tuning, not {}", e.name, v.type_str()),
                    ));
                }
            };
            let resolved = (e.resolve)(&e.name, &given)?;
            if !resolved.is_empty() {
                est.insert(e.name.clone(), toml::Value::Table(resolved));
            }
        }
        Ok(())
    }
}
