//! One writer per output folder: `arekf-bench.lock`, naming the host and process.
//!
//! The lock is an advisory `flock` on the file (released by the kernel when the process
//! dies, however it dies) plus the file's text (`host`, `pid`, `started`), which is what a
//! process on another host sharing the folder over a network file system sees. Rules:
//! - held by a live process (the `flock` is taken): refused, naming host and pid;
//! - the file names this host but no process holds it: a stale lock of a dead process, taken
//!   over with a line on stderr saying so;
//! - the file names another host: refused (that host's process may be alive) unless forced.
//!
//! The file is removed when the [`OutputLock`] is dropped.

use crate::{Error, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The lock file's name in the output folder.
pub const LOCK_FILE: &str = "arekf-bench.lock";

/// This machine's host name (`/proc/sys/kernel/hostname`, else `unknown-host`).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown-host".into())
}

/// The exclusive right to write one output folder, held until dropped.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: File,
}

/// What a lock file says.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct Holder {
    host: String,
    pid: String,
    started: String,
}

impl Holder {
    fn parse(text: &str) -> Self {
        let mut h = Self::default();
        for line in text.lines() {
            if let Some((k, v)) = line.split_once('=') {
                match k.trim() {
                    "host" => h.host = v.trim().to_string(),
                    "pid" => h.pid = v.trim().to_string(),
                    "started" => h.started = v.trim().to_string(),
                    _ => {}
                }
            }
        }
        h
    }
    fn describe(&self) -> String {
        match self.started.parse::<u64>() {
            Ok(t) => format!("process {} on host {} (started {})", self.pid, self.host, utc(t)),
            Err(_) => format!("process {} on host {}", self.pid, self.host),
        }
    }
}

/// Unix time `t` as `YYYY-MM-DD HH:MM:SS UTC` (proleptic Gregorian calendar).
fn utc(t: u64) -> String {
    let (days, secs) = (t / 86_400, t % 86_400);
    let (y, m, d) = crate::format::civil_date(days as i64);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC", secs / 3600, secs / 60 % 60, secs % 60)
}

impl OutputLock {
    /// Takes the lock of folder `out` (which must exist). `force` takes over a lock that
    /// names another host.
    ///
    /// # Errors
    /// [`Error::Usage`] when another writer holds the folder, [`Error::Io`] on I/O.
    pub fn acquire(out: &Path, force: bool) -> Result<Self> {
        let path = out.join(LOCK_FILE);
        let host = host_name();
        for _ in 0..10 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let mut text = String::new();
                    let _ = file.read_to_string(&mut text);
                    let h = Holder::parse(&text);
                    return Err(Error::Usage(format!(
                        "{} is in use by {}: wait for it to finish or choose another --out",
                        out.display(),
                        if h.pid.is_empty() { "another process".into() } else { h.describe() }
                    )));
                }
                Err(TryLockError::Error(e)) => return Err(Error::io(&path, e)),
            }
            // The file may have been removed (and maybe re-created) by its previous holder
            // between our open and our lock: then we hold a lock on a dead inode; retry.
            let same = match (file.metadata(), std::fs::metadata(&path)) {
                (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
                _ => false,
            };
            if !same {
                continue;
            }
            let mut text = String::new();
            file.read_to_string(&mut text).map_err(|e| Error::io(&path, e))?;
            let h = Holder::parse(&text);
            if !h.host.is_empty() {
                if h.host != host && !force {
                    return Err(Error::Usage(format!(
                        "{} is locked by {}; if that process is no longer running, add --force-lock",
                        out.display(),
                        h.describe()
                    )));
                }
                eprintln!(
                    "note: taking over the stale lock of {} in {} ({})",
                    h.describe(),
                    out.display(),
                    if h.host == host { "no longer running" } else { "forced with --force-lock" }
                );
            }
            let started =
                std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
            let body = format!("host={host}\npid={}\nstarted={started}\n", std::process::id());
            file.set_len(0).map_err(|e| Error::io(&path, e))?;
            file.rewind().map_err(|e| Error::io(&path, e))?;
            file.write_all(body.as_bytes())
                .and_then(|()| file.sync_all())
                .map_err(|e| Error::io(&path, e))?;
            return Ok(Self { path, file });
        }
        Err(Error::Usage(format!("{}: could not take the lock (it keeps changing hands)", path.display())))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Remove while still holding the flock, so nobody reads a half-released lock.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_formats_known_instants() {
        assert_eq!(super::utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(super::utc(1_765_684_800 + 3_723), "2025-12-14 05:02:03 UTC");
    }
}
