//! The long-run engine shared by `sweep` (and the benchmark suite): one plan of jobs, a lock,
//! a journal, stop and resume, shards, and one atomic publish. See `docs/long-runs.md`.
//!
//! # How a command uses it
//!
//! 1. Describe the jobs with [`Jobs`]: how many, the identity of job `i` ([`JobKey`]: the
//!    scenario, cell, estimator and seed that open its `summary.csv` row), and how to run it.
//!    The order of `0..len()` is the order of the published rows; it must be stable.
//! 2. Describe the plan as a serde type (`plan`, written to `plan.json`; the commands use
//!    their manifest types, [`crate::output::Manifest`]): everything the results depend on (resolved
//!    scenarios, grid, estimators, seeds, versions, shard). `--resume` refuses a folder whose
//!    `plan.json` differs, naming the first difference.
//! 3. Take the folder's [`OutputLock`] and call [`execute`]. It runs the jobs of the shard
//!    (in parallel, appending each finished run to `journal.csv`), skipping those already
//!    journaled when resuming, and returns [`Outcome::Done`] with every record of the shard
//!    in job order, or [`Outcome::Stopped`] after SIGINT/SIGTERM (the caller prints
//!    [`resume_hint`] and exits 130).
//! 4. Publish: stage the result files with [`crate::output::Publisher`] (from the records:
//!    summary, aggregates, reports, figures), [`crate::output::Publisher::publish`] them with
//!    the manifest, then [`clear`] the plan and journal. Drop the lock.

mod journal;
mod lock;

pub(crate) use journal::{JOURNAL_FILE, JobKey, Journal};
pub use lock::{LOCK_FILE, OutputLock, host_name};

use crate::aggregate::RunRecord;
use crate::{Error, Result};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{OnceLock, mpsc};
use std::time::{Duration, Instant};

/// The plan's file name in the output folder.
pub(crate) const PLAN_FILE: &str = "plan.json";

/// Exit status after a stop by SIGINT/SIGTERM.
pub(crate) const STOPPED_EXIT: u8 = 130;

/// Seconds between fsyncs of the journal while running.
const SYNC_EVERY: Duration = Duration::from_secs(2);

/// Seconds between progress lines on stderr when it is not a terminal.
const PROGRESS_EVERY: Duration = Duration::from_secs(5);

/// A plan's jobs, as the engine sees them.
pub(crate) trait Jobs: Sync {
    /// Number of jobs of the whole plan (every shard).
    fn len(&self) -> usize;
    /// The identity of job `i` (`i < len()`).
    fn key(&self, i: usize) -> JobKey;
    /// Runs job `i`. A diverging filter is a record, not an error.
    ///
    /// # Errors
    /// Only what stops the whole command (I/O, a model that fails to load).
    fn run(&self, i: usize) -> Result<RunRecord>;
}

/// How to execute.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Options<'a> {
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Run only shard `(i, n)`: jobs `i·len/n .. (i+1)·len/n`.
    pub shard: Option<(usize, usize)>,
    /// Name of the command in progress lines (`run`, `sweep`, `suite`).
    pub what: &'a str,
    /// Where to journal the finished runs; None for a command without a journal (`run`: a
    /// stop keeps nothing).
    pub journal: Option<Journaling<'a>>,
}

/// The journal of an [`execute`]: the folder, the plan that `--resume` compares, and the
/// folder's lock.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Journaling<'a> {
    /// The output folder (`plan.json` and `journal.csv` go there).
    pub out: &'a Path,
    /// The plan (the manifest the command will publish, with its `command`), as JSON.
    pub plan: &'a serde_json::Value,
    /// Continue the journal in `out` (else start afresh; an unfinished journal is refused).
    pub resume: bool,
    /// Proves the caller holds the folder (a witness: taking it is the point, it is never read).
    #[allow(dead_code)]
    pub lock: &'a OutputLock,
}

/// How [`execute`] ended.
#[derive(Debug)]
pub(crate) enum Outcome {
    /// Every job of the shard has a record; in job order.
    Done(Vec<RunRecord>),
    /// Stopped by a signal; the journal holds `done` of `total` runs.
    Stopped {
        /// Runs in the journal.
        done: usize,
        /// Runs of the shard.
        total: usize,
    },
}

/// The job indices of shard `(i, n)` of `len` jobs: a contiguous slice, so shards in order
/// are the whole plan.
pub(crate) fn shard_range(len: usize, shard: Option<(usize, usize)>) -> std::ops::Range<usize> {
    match shard {
        None => 0..len,
        // u128: len · (i + 1) cannot overflow.
        Some((i, n)) => {
            let at = |k: usize| (len as u128 * k as u128 / n as u128) as usize;
            at(i)..at(i + 1)
        }
    }
}

/// Parses `I/N` (0 ≤ I < N ≤ 1 000 000), or `auto` / `auto/N`: the shard of this task of a
/// batch scheduler, from the process environment ([`shard_from_env`]).
///
/// # Errors
/// [`Error::Usage`] for anything else, in one line.
pub(crate) fn parse_shard(s: &str) -> Result<(usize, usize)> {
    parse_shard_in(s, &|k| std::env::var(k).ok())
}

/// `parse_shard` with the environment given as a lookup (`env("NAME")`), for tests.
///
/// # Errors
/// [`Error::Usage`] in one line.
pub fn parse_shard_in(s: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<(usize, usize)> {
    let t = s.trim();
    if t == "auto" || t.starts_with("auto/") {
        let stated = match t.strip_prefix("auto/") {
            None => None,
            Some(n) => Some(
                n.trim().parse::<usize>().ok().filter(|n| (1..=MAX_SHARDS).contains(n)).ok_or_else(|| {
                    Error::Usage(format!(
                        "--shard `{s}`: expected auto or auto/N with 1 <= N <= {MAX_SHARDS}"
                    ))
                })?,
            ),
        };
        return shard_from_env(stated, env).map_err(|m| Error::Usage(format!("--shard {s}: {m}")));
    }
    let bad = || Error::Usage(format!("--shard `{s}`: expected I/N with 0 <= I < N <= 1000000, or auto"));
    let (i, n) = t.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n || n > MAX_SHARDS {
        return Err(bad());
    }
    Ok((i, n))
}

/// Most shards of one command.
pub(crate) const MAX_SHARDS: usize = 1_000_000;

/// The shard `(I, N)` of this task of a batch scheduler, from its environment (`env`):
///
/// - a Slurm job array: I = (`SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN`) /
///   `SLURM_ARRAY_TASK_STEP` (step 1 when unset), N = `SLURM_ARRAY_TASK_COUNT`, so an array
///   `0-15`, `1-16` or `100-130:2` each gives shards 0 … N−1; the ids must be evenly spaced
///   (`SLURM_ARRAY_TASK_MAX` = min + (N − 1)·step when set);
/// - a Kubernetes indexed Job: I = `JOB_COMPLETION_INDEX` (0-based), N = `stated` (the `N` of
///   `--shard auto/N`: the Job's `completions`, which the pod's environment does not hold).
///
/// `stated`, when given with Slurm, must equal the array's count.
///
/// # Errors
/// A one-line message: neither scheduler's variables set, both set, a value that is not a
/// number, or values that do not make a shard.
pub(crate) fn shard_from_env(
    stated: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> std::result::Result<(usize, usize), String> {
    let var = |k: &str| env(k).map(|v| v.trim().to_string()).filter(|v| !v.is_empty());
    let num = |k: &str| -> std::result::Result<Option<usize>, String> {
        var(k).map(|v| v.parse::<usize>().map_err(|_| format!("{k}={v} is not a whole number"))).transpose()
    };
    let slurm = num("SLURM_ARRAY_TASK_ID")?;
    let k8s = num("JOB_COMPLETION_INDEX")?;
    let shard = match (slurm, k8s) {
        (None, None) => {
            return Err("neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor JOB_COMPLETION_INDEX \
                 (a Kubernetes indexed Job) is set: give --shard I/N"
                .into());
        }
        (Some(_), Some(_)) => {
            return Err("both SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX are set: give --shard I/N".into());
        }
        (Some(id), None) => {
            let count = num("SLURM_ARRAY_TASK_COUNT")?
                .ok_or("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard I/N")?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let uneven = || {
                format!(
                    "SLURM_ARRAY_TASK_ID={id} is not task k of an evenly spaced array of {count} \
                     (min {min}, step {step}): give --shard I/N"
                )
            };
            if id < min || (id - min) % step != 0 || (id - min) / step >= count {
                return Err(uneven());
            }
            if let Some(max) = num("SLURM_ARRAY_TASK_MAX")?
                && Some(max) != (count - 1).checked_mul(step).and_then(|d| d.checked_add(min))
            {
                return Err(uneven());
            }
            if let Some(n) = stated
                && n != count
            {
                return Err(format!(
                    "auto/{n}, but the Slurm array has {count} tasks (SLURM_ARRAY_TASK_COUNT)"
                ));
            }
            ((id - min) / step, count)
        }
        (None, Some(index)) => {
            let n = stated.ok_or(
                "JOB_COMPLETION_INDEX is set, but not the number of shards: give --shard auto/N \
                 (N = the Job's completions)",
            )?;
            if index >= n {
                return Err(format!("JOB_COMPLETION_INDEX={index} is not below N = {n}"));
            }
            (index, n)
        }
    };
    if shard.1 == 0 || shard.1 > MAX_SHARDS {
        return Err(format!("{} shards: expected 1 to {MAX_SHARDS}", shard.1));
    }
    Ok(shard)
}

/// The process-wide stop flag, set by SIGINT or SIGTERM (handlers installed on first call).
/// A second signal while stopping ends the process at once with status 130.
pub(crate) fn stop_flag() -> &'static AtomicBool {
    static FLAG: OnceLock<std::sync::Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = std::sync::Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Order matters: the conditional shutdown sees the flag before it is set.
            let _ =
                signal_hook::flag::register_conditional_shutdown(sig, i32::from(STOPPED_EXIT), flag.clone());
            let _ = signal_hook::flag::register(sig, flag.clone());
        }
        flag
    })
}

/// The command line that resumes this process's command: its arguments plus `--resume`.
pub(crate) fn resume_hint() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "arekf-bench".into();
    }
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:@+".contains(c));
    if plain { s.to_string() } else { format!("'{}'", s.replace('\'', "'\\''")) }
}

/// Refuses an output folder that holds a stopped sweep or suite (its `plan.json` and
/// `journal.csv`), for the commands that cannot resume one (`run`, `merge`): publishing beside
/// them would leave fresh results next to a stale plan.
///
/// # Errors
/// [`Error::Usage`] naming the folder and the ways out.
pub(crate) fn refuse_unfinished(out: &Path) -> Result<()> {
    if out.join(PLAN_FILE).exists() && out.join(JOURNAL_FILE).exists() {
        return Err(Error::Usage(format!(
            "{} holds an unfinished sweep or suite (plan.json, journal.csv): resume it with its own \
             command and --resume, delete those two files, or choose another --out",
            out.display()
        )));
    }
    Ok(())
}

/// Writes `plan.json` for a fresh run, or checks it against the folder's when resuming.
fn check_plan(out: &Path, plan: &serde_json::Value, resume: bool) -> Result<bool> {
    let text = crate::output::manifest::to_text(plan);
    let path = out.join(PLAN_FILE);
    let journal = out.join(JOURNAL_FILE);
    let existing = match std::fs::read_to_string(&path) {
        Ok(t) => Some(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(Error::io(&path, e)),
    };
    match existing {
        Some(text) if journal.exists() => {
            if !resume {
                return Err(Error::Usage(format!(
                    "{} holds an unfinished run (plan.json, journal.csv): add --resume to continue it, \
                     or delete those two files to start over",
                    out.display()
                )));
            }
            let old: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
                Error::Usage(format!("{}: {}", path.display(), crate::error::one_line(&e.to_string())))
            })?;
            if let Some(d) = first_difference(&old, plan, "") {
                return Err(Error::Usage(format!(
                    "--resume: {} was started with a different plan: {d}",
                    out.display()
                )));
            }
            Ok(true)
        }
        _ => {
            crate::output::write_atomically(&path, text.as_bytes())?;
            Ok(false)
        }
    }
}

/// The first difference between two JSON values, as `` `key` is A in the folder, B now ``.
fn first_difference(old: &serde_json::Value, new: &serde_json::Value, at: &str) -> Option<String> {
    difference(old, new, at, ("in the folder", "now"))
}

/// The first difference between two JSON values `a` and `b` below key path `at`, as
/// `` `key` is A SIDE_A, B SIDE_B `` with `sides` = (SIDE_A, SIDE_B). Objects are compared key
/// by key (the keys a user changes first), arrays of one length element by element; a
/// value too long to show whole is shown as a window around its first differing character.
pub(crate) fn difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
    sides: (&str, &str),
) -> Option<String> {
    use serde_json::Value;
    let path = |k: &str| if at.is_empty() { k.to_string() } else { format!("{at}.{k}") };
    let (sa, sb) = sides;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            // The keys a user changes come first, so the line names the cause (a different
            // grid), not a consequence (different cell labels).
            const FIRST: [&str; 6] = ["command", "scenario", "grid", "estimators", "seeds", "shard"];
            let mut keys: Vec<&String> = x.keys().collect();
            keys.sort_by_key(|k| FIRST.iter().position(|f| f == k).unwrap_or(FIRST.len()));
            for k in keys {
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = difference(&x[k], vb, &path(k), sides) {
                            return Some(d);
                        }
                    }
                    None => return Some(format!("`{}` is {} {sa}, absent {sb}", path(k), whole(&x[k]))),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| format!("`{}` is absent {sa}, {} {sb}", path(k), whole(&y[k])))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| difference(va, vb, &format!("{at}[{i}]"), sides)),
        (x, y) if x == y => None,
        (x, y) => {
            let key = if at.is_empty() { "plan" } else { at };
            let (wa, wb, pos) = windows(&x.to_string(), &y.to_string());
            let pos = pos.map_or(String::new(), |p| format!(" (they differ from character {p})"));
            Some(format!("`{key}` is {wa} {sa}, {wb} {sb}{pos}"))
        }
    }
}

/// Longest value shown whole in a difference, in characters.
const SHOW_WHOLE: usize = 60;

/// A JSON value as text, cut after [`SHOW_WHOLE`] characters.
fn whole(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if s.chars().count() > SHOW_WHOLE {
        format!("{}…", s.chars().take(SHOW_WHOLE).collect::<String>())
    } else {
        s
    }
}

/// Two texts that differ, each shown whole when short, else as the same window of
/// characters around their first difference (with `…` where cut), and that character's
/// position (1-based) when cut.
fn windows(a: &str, b: &str) -> (String, String, Option<usize>) {
    let (ca, cb): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if ca.len() <= SHOW_WHOLE && cb.len() <= SHOW_WHOLE {
        return (a.to_string(), b.to_string(), None);
    }
    let first = ca.iter().zip(&cb).take_while(|(x, y)| x == y).count();
    let start = first.saturating_sub(20);
    let cut = |c: &[char]| {
        let end = (start + SHOW_WHOLE).min(c.len());
        let text: String = c[start.min(end)..end].iter().collect();
        format!("{}{text}{}", if start > 0 { "…" } else { "" }, if end < c.len() { "…" } else { "" })
    };
    (cut(&ca), cut(&cb), Some(first + 1))
}

/// Removes the plan and journal after a publish.
pub(crate) fn clear(out: &Path) {
    let _ = std::fs::remove_file(out.join(JOURNAL_FILE));
    let _ = std::fs::remove_file(out.join(PLAN_FILE));
}

/// Runs the jobs of `opts.shard` (all without a shard) of `jobs` on the worker [`pool`],
/// journaling each finished run when `opts.journal` says where; see the module
/// documentation. Takes no new job after SIGINT/SIGTERM ([`stop_flag`]); the runs in flight
/// finish (and are journaled).
///
/// # Errors
/// A plan that differs from the folder's when resuming, a damaged journal, I/O, or the
/// first error of a job.
pub(crate) fn execute(jobs: &dyn Jobs, opts: &Options<'_>) -> Result<Outcome> {
    let stop = stop_flag();
    let range = shard_range(jobs.len(), opts.shard);
    let total = range.len();
    let mut slots: Vec<Option<RunRecord>> = Vec::new();
    slots.try_reserve_exact(total).map_err(|_| Error::Usage(format!("{total} runs do not fit in memory")))?;
    slots.resize_with(total, || None);
    let mut journal = match &opts.journal {
        None => None,
        Some(j) => {
            let resuming = check_plan(j.out, j.plan, j.resume)?;
            Some(if resuming {
                let key = |i: usize| range.contains(&i).then(|| jobs.key(i));
                let loaded = Journal::load(j.out, &key)?;
                if loaded.dropped_torn {
                    eprintln!("note: dropped a torn last row of {}", j.out.join(JOURNAL_FILE).display());
                }
                for (i, r) in loaded.rows {
                    slots[i - range.start] = Some(r);
                }
                let journal = Journal::reopen(j.out, loaded.good_len)?;
                let already = slots.iter().filter(|s| s.is_some()).count();
                eprintln!(
                    "resuming: {already} of {} already in the journal",
                    crate::output::count(total, "run")
                );
                journal
            } else {
                Journal::create(j.out)?
            })
        }
    };
    let todo: Vec<usize> = range.clone().filter(|i| slots[i - range.start].is_none()).collect();
    let already = total - todo.len();
    let progress = Progress::new(opts.what, total, already);
    let mut done = already;
    let mut last_sync = Instant::now();
    let result = pool(&todo, opts.threads, stop, &|i| jobs.run(i), &mut |i, r| {
        if let Some(journal) = journal.as_mut() {
            journal.append(&journal::row(i, &jobs.key(i), &r))?;
            if last_sync.elapsed() >= SYNC_EVERY {
                journal.sync()?;
                last_sync = Instant::now();
            }
        }
        slots[i - range.start] = Some(r);
        done += 1;
        progress.tick(done);
        Ok(())
    });
    let synced = journal.as_mut().map_or(Ok(()), Journal::sync);
    progress.finish();
    result?;
    synced?;
    if done < total {
        return Ok(Outcome::Stopped { done, total });
    }
    Ok(Outcome::Done(slots.into_iter().flatten().collect()))
}

/// The worker pool, the one of every command: runs `run(i)` for each `i` of `todo` on
/// `threads` scoped worker threads (0: all cores; never more than the jobs), each taking the
/// next job from a shared counter, and hands every result to `sink` on the calling thread in
/// completion order (the caller puts it in its slot, so the outputs do not depend on the
/// thread count). No new job starts once `stop` is set or a job or `sink` failed; the jobs
/// in flight finish.
///
/// # Errors
/// The first error of a job or of `sink`, in completion order.
pub(crate) fn pool<R: Send>(
    todo: &[usize],
    threads: usize,
    stop: &AtomicBool,
    run: &(dyn Fn(usize) -> Result<R> + Sync),
    sink: &mut dyn FnMut(usize, R) -> Result<()>,
) -> Result<()> {
    let workers = match threads {
        0 => std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        n => n,
    }
    .min(todo.len().max(1));
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    std::thread::scope(|scope| -> Result<()> {
        let (tx, rx) = mpsc::channel::<(usize, Result<R>)>();
        for _ in 0..workers {
            let tx = tx.clone();
            let (next, failed) = (&next, &failed);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) && !failed.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = todo.get(k) else { break };
                    if tx.send((i, run(i))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        // After a job's error the runs in flight are still handed over (a journal keeps
        // them); after an error of `sink` nothing more is.
        let (mut first_error, mut sinking) = (None, true);
        for (i, r) in rx.iter() {
            let e = match r {
                Ok(r) if sinking => sink(i, r).err().inspect(|_| sinking = false),
                Ok(_) => None,
                Err(e) => Some(e),
            };
            if let Some(e) = e {
                failed.store(true, Ordering::Relaxed);
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    })
}

/// A progress bar on a terminal; otherwise a line on stderr at most every few seconds
/// (`sweep: 89/120 runs (74%), 5 s elapsed`). Shared by the long-run commands and `run`.
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    what: String,
    total: usize,
    start: Instant,
    last: std::sync::Mutex<Instant>,
}

impl Progress {
    /// Starts showing `done` of `total` runs of command `what`.
    pub(crate) fn new(what: &str, total: usize, done: usize) -> Self {
        let start = Instant::now();
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(total as u64),
                indicatif::ProgressDrawTarget::stderr(),
            );
            bar.set_style(
                indicatif::ProgressStyle::with_template(if total == 1 {
                    "{bar:40} {pos}/{len} run, {elapsed} elapsed, eta {eta}"
                } else {
                    "{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}"
                })
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_position(done as u64);
            bar
        });
        Self { bar, what: what.into(), total, start, last: std::sync::Mutex::new(start) }
    }
    /// `done` runs are finished (callable from any thread).
    pub(crate) fn tick(&self, done: usize) {
        if let Some(bar) = &self.bar {
            bar.set_position(done as u64);
            return;
        }
        let mut last = self.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if last.elapsed() >= PROGRESS_EVERY {
            *last = Instant::now();
            eprintln!(
                "{}: {done}/{} ({:.0}%), {:.0} s elapsed",
                self.what,
                crate::output::count(self.total, "run"),
                100.0 * done as f64 / self.total.max(1) as f64,
                self.start.elapsed().as_secs_f64()
            );
        }
    }
    /// Clears the bar.
    pub(crate) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Checks the folders of a `merge` before anything is read or written: each input exists
/// and holds a published result (an unfinished shard is named, with how to finish it), no
/// folder is given twice, and `out` is none of them (compared after resolving symbolic
/// links, `.`, `..` and trailing slashes, so a merge never overwrites one of its inputs).
///
/// # Errors
/// [`Error::Usage`] naming the folder.
pub(crate) fn check_merge_folders(dirs: &[std::path::PathBuf], out: &Path) -> Result<()> {
    refuse_unfinished(out)?;
    let mut seen: Vec<(std::path::PathBuf, &std::path::PathBuf)> = Vec::new();
    let target = resolve(out);
    for d in dirs {
        let real = std::fs::canonicalize(d).map_err(|e| Error::io(d, e))?;
        if !real.is_dir() {
            return Err(Error::Usage(format!("{}: not a folder (merge joins shard folders)", d.display())));
        }
        if let Some((_, first)) = seen.iter().find(|(r, _)| *r == real) {
            return Err(Error::Usage(format!(
                "merge needs the shards each once: {} is given twice (as {} and {})",
                real.display(),
                first.display(),
                d.display()
            )));
        }
        if target.as_ref() == Some(&real) {
            return Err(Error::Usage(format!(
                "--out {} is one of the shard folders merged ({}): merging into it would overwrite it; choose another --out",
                out.display(),
                d.display()
            )));
        }
        let unfinished = d.join(PLAN_FILE).exists() && d.join(JOURNAL_FILE).exists();
        if unfinished || !d.join(crate::output::MANIFEST).exists() {
            return Err(Error::Usage(unpublished(d)));
        }
        seen.push((real, d));
    }
    Ok(())
}

/// Why folder `d` has no manifest: an unfinished shard (with how to finish it) or no result.
fn unpublished(d: &Path) -> String {
    let plan: Option<crate::output::manifest::ManifestHead> =
        std::fs::read_to_string(d.join(PLAN_FILE)).ok().and_then(|t| crate::output::manifest::parse(&t).ok());
    let Some(plan) = plan else {
        return format!(
            "{}: no manifest.json: not the output of a finished `sweep --shard` or `suite --shard`",
            d.display()
        );
    };
    let what = plan.command.as_deref().unwrap_or("sweep");
    let shard = match plan.shard {
        Some(s) => format!("shard {}/{} of a {what}", s.index, s.count),
        None => format!("a {what} (not a shard)"),
    };
    let rows = std::fs::read_to_string(d.join(JOURNAL_FILE))
        .map_or(0, |t| t.matches('\n').count().saturating_sub(1));
    format!(
        "{} is {shard} that has not finished ({rows} runs in its journal.csv): finish it by running its `arekf-bench {what}` command again with --resume, then merge",
        d.display()
    )
}

/// `p` made absolute with symbolic links, `.` and `..` resolved, for a path that may not
/// exist yet: its longest existing ancestor canonicalized, the rest applied lexically.
/// `None` if the current folder cannot be read.
fn resolve(p: &Path) -> Option<std::path::PathBuf> {
    use std::path::Component;
    let abs = if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir().ok()?.join(p) };
    let mut base = abs.clone();
    let mut rest = Vec::new();
    let real = loop {
        if let Ok(real) = std::fs::canonicalize(&base) {
            break real;
        }
        rest.push(base.file_name().map(std::ffi::OsStr::to_os_string));
        if !base.pop() {
            return Some(abs);
        }
    };
    let mut out = real;
    for c in rest.into_iter().rev() {
        match c {
            Some(name) => out.push(name),
            None => {
                out.pop();
            }
        }
    }
    // `..` and `.` after a missing component (file_name is None for them).
    let mut clean = std::path::PathBuf::new();
    for c in out.components() {
        match c {
            Component::ParentDir => {
                clean.pop();
            }
            Component::CurDir => {}
            c => clean.push(c),
        }
    }
    Some(clean)
}

/// Sorts the shards of a `merge` by index and checks that they are shards 0/N … N−1/N of one
/// `what` (`sweep` or `suite`), each once, with equal manifests. Each shard is (index, count,
/// manifest without its `shard` and `files` entries, folder); manifests are compared as JSON,
/// so the message names the first key that differs. Returns N.
///
/// # Errors
/// [`Error::Usage`] naming the shard that is missing, repeated or from another plan.
pub(crate) fn check_shards<M: serde::Serialize>(
    shards: &mut [(u64, u64, M, std::path::PathBuf)],
    what: &str,
) -> Result<u64> {
    if shards.is_empty() {
        return Err(Error::Usage(format!("merge needs the shard folders of one {what}")));
    }
    shards.sort_by_key(|s| s.0);
    let n = shards[0].1;
    for (k, s) in shards.iter().enumerate() {
        if s.1 == n && k > 0 && s.0 == shards[k - 1].0 {
            return Err(Error::Usage(format!(
                "merge needs shards 0/{n} … {}/{n} of one {what}, each once: shard {}/{n} is given twice ({} and {})",
                n.saturating_sub(1),
                s.0,
                shards[k - 1].3.display(),
                s.3.display()
            )));
        }
        if s.1 != n || s.0 < k as u64 {
            return Err(Error::Usage(format!(
                "merge needs shards 0/{n} … {}/{n} of one {what}, each once: {} is shard {}/{}",
                n.saturating_sub(1),
                s.3.display(),
                s.0,
                s.1
            )));
        }
        if s.0 > k as u64 {
            return Err(Error::Usage(format!("merge needs all {n} shards: shard {k}/{n} is missing")));
        }
    }
    if shards.len() as u64 != n {
        return Err(Error::Usage(format!(
            "merge needs all {n} shards: shard {}/{n} is missing",
            shards.len()
        )));
    }
    let json = |m: &M| serde_json::to_value(m).unwrap_or_default();
    let first = json(&shards[0].2);
    if let Some((s, v)) = shards.iter().map(|s| (s, json(&s.2))).find(|(_, v)| *v != first) {
        let (a, b) = (shards[0].3.display().to_string(), s.3.display().to_string());
        let d = difference(&first, &v, "", (&format!("in {a}"), &format!("in {b}")))
            .unwrap_or_else(|| "their manifests differ".into());
        return Err(Error::Usage(format!("{b} comes from a different {what} than {a}: {d}")));
    }
    Ok(n)
}
