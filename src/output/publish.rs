//! One atomic publish of a command's result files.
//!
//! A [`Publisher`] stages every file of a command in a hidden folder inside the output folder
//! (same file system, so the final renames are atomic). Nothing in the output folder changes
//! until [`Publisher::publish`]: it removes the files that the previous manifest listed and
//! this command does not write again, renames every staged file into place, and writes the
//! manifest (with the list of files) last. A failure before that, or dropping the publisher,
//! leaves the previously published files exactly as they were.

use crate::{Error, Result};
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

/// The manifest's file name; it lists the files of the command that wrote it (`files`).
pub(crate) const MANIFEST: &str = "manifest.json";

/// Prefix of the staging folders.
const STAGE_PREFIX: &str = ".arekf-stage-";

/// Files staged for one publish into an output folder.
#[derive(Debug)]
pub struct Publisher {
    out: PathBuf,
    stage: PathBuf,
    done: bool,
}

impl Publisher {
    /// Starts a publish into `out` (which must exist). Staging folders left behind by a
    /// killed process are removed: call this only while holding the folder's lock.
    ///
    /// # Errors
    /// [`Error::Io`] naming the folder.
    pub fn new(out: &Path) -> Result<Self> {
        if let Ok(entries) = std::fs::read_dir(out) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(STAGE_PREFIX) && e.path().is_dir() {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        let stage = out.join(format!("{STAGE_PREFIX}{}", std::process::id()));
        std::fs::create_dir_all(&stage).map_err(|e| Error::io(&stage, e))?;
        Ok(Self { out: out.to_path_buf(), stage, done: false })
    }

    /// The staging folder: writers that make their own files (figures, traces) write into it
    /// as if it were the output folder; everything in it is published.
    pub fn dir(&self) -> &Path {
        &self.stage
    }

    /// Stages `bytes` as `rel` (a relative path such as `summary.csv` or `figures/x.svg`).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file, or a path that leaves the folder.
    pub fn add(&self, rel: &str, bytes: &[u8]) -> Result<()> {
        let path = self.stage.join(checked_rel(rel)?);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        super::write_atomically(&path, bytes)
    }

    /// Publishes: removes the files the previous manifest in the folder listed that are not
    /// staged now (never anything else), renames every staged file into place, then writes
    /// `manifest` with a `files` entry listing them. Returns the published relative paths.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn publish<M: super::manifest::Published>(mut self, mut manifest: M) -> Result<Vec<String>> {
        let mut files = BTreeSet::new();
        collect(&self.stage, "", &mut files)?;
        files.remove(MANIFEST);
        let list: Vec<String> = files.into_iter().collect();
        manifest.set_files(list.clone());
        self.add(MANIFEST, super::manifest::to_text(&manifest).as_bytes())?;
        // Staged files were fsynced when written; stale files go first, the manifest last.
        for old in previous_files(&self.out) {
            if !list.contains(&old) {
                let p = self.out.join(&old);
                match std::fs::remove_file(&p) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(Error::io(&p, e)),
                }
            }
        }
        for rel in list.iter().map(String::as_str).chain([MANIFEST]) {
            let (from, to) = (self.stage.join(rel), self.out.join(rel));
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
            }
            std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
        }
        if let Ok(dir) = std::fs::File::open(&self.out) {
            let _ = dir.sync_all();
        }
        self.done = true;
        let _ = std::fs::remove_dir_all(&self.stage);
        Ok(list)
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.stage);
        }
    }
}

/// `rel` as a path that stays inside the folder (no root, no `..`).
fn checked_rel(rel: &str) -> Result<&Path> {
    let p = Path::new(rel);
    if rel.is_empty() || !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(Error::Usage(format!("internal: `{rel}` is not a plain relative path")));
    }
    Ok(p)
}

/// Every regular file under `dir` (relative, `/`-separated), skipping hidden temporaries.
fn collect(dir: &Path, prefix: &str, out: &mut BTreeSet<String>) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in entries {
        let e = e.map_err(|err| Error::io(dir, err))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        let rel = if prefix.is_empty() { name } else { format!("{prefix}/{name}") };
        let ty = e.file_type().map_err(|err| Error::io(e.path(), err))?;
        if ty.is_dir() {
            collect(&e.path(), &rel, out)?;
        } else if ty.is_file() {
            out.insert(rel);
        }
    }
    Ok(())
}

/// The files the manifest in `out` lists (plain relative paths only; none if there is no
/// readable manifest).
pub(crate) fn previous_files(out: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(out.join(MANIFEST)) else { return Vec::new() };
    let Ok(m) = super::manifest::parse::<super::manifest::ManifestHead>(&text) else { return Vec::new() };
    m.files.into_iter().filter(|r| checked_rel(r).is_ok()).collect()
}
