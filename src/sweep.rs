//! `sweep`: every cell of a grid × estimators × seeds, in parallel, rows streamed to disk in
//! a fixed order (so memory stays flat and the output does not depend on `--jobs`);
//! `--shard I/N` runs a contiguous slice of the jobs and `merge` joins shard folders into a
//! folder identical to the unsharded run.

use crate::aggregate::{AggregateRow, PairedRow, RunRecord, aggregate, aggregate_cell};
use crate::app::{manifest, write_all};
use crate::metrics::{METRIC_NAMES, RunMetrics};
use crate::output::{self, PendingFile, tmp_name};
use crate::runner::{Job, Plan};
use crate::{Error, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// Parses `I/N` (0 ≤ I < N).
///
/// # Errors
/// [`Error::Usage`] for anything else.
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::Usage(format!("--shard `{s}`: expected I/N with 0 <= I < N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The jobs of shard `(i, n)`: a contiguous slice, so shards concatenated in order are the
/// unsharded job list.
pub fn shard_jobs(jobs: &[Job], shard: Option<(usize, usize)>) -> &[Job] {
    match shard {
        None => jobs,
        Some((i, n)) => {
            let len = jobs.len();
            &jobs[i * len / n..(i + 1) * len / n]
        }
    }
}

/// A streaming CSV: header at creation, rows appended, renamed into place on commit.
struct Stream {
    file: std::io::BufWriter<std::fs::File>,
    pending: PendingFile,
    path: PathBuf,
}

impl Stream {
    fn create(path: PathBuf, header: &str) -> Result<Self> {
        let tmp = tmp_name(&path);
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut s =
            Self { file: std::io::BufWriter::new(f), pending: PendingFile::adopt(tmp, path.clone()), path };
        s.push(header)?;
        Ok(s)
    }
    fn push(&mut self, text: &str) -> Result<()> {
        self.file.write_all(text.as_bytes()).map_err(|e| Error::io(&self.path, e))
    }
    fn finish(mut self) -> Result<PendingFile> {
        self.file.flush().map_err(|e| Error::io(&self.path, e))?;
        Ok(self.pending)
    }
}

/// Runs a sweep (or one shard of it) into `out`. Returns a short report for the terminal.
///
/// # Errors
/// Bad input or I/O, named; a diverging run is a flagged row, not an error.
pub fn sweep(
    plan: &Plan,
    out: &Path,
    threads: usize,
    shard: Option<(usize, usize)>,
    metric: &str,
) -> Result<String> {
    if !crate::aggregate::AGGREGATED.contains(&metric) {
        return Err(Error::Usage(format!(
            "--metric `{metric}`: expected one of {}",
            crate::aggregate::AGGREGATED.join(", ")
        )));
    }
    output::prepare_dir(out)?;
    let all = plan.jobs();
    let jobs = shard_jobs(&all, shard);
    let labels = plan.labels();
    let name = &plan.scenario_name;
    let mut summary = Stream::create(out.join("summary.csv"), &output::summary_header())?;
    let mut timing = Stream::create(out.join("timing.csv"), output::TIMING_HEADER)?;
    let bar = ProgressBar::with_draw_target(Some(jobs.len() as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let workers = match threads {
        0 => std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        n => n,
    }
    .min(jobs.len().max(1));
    // Per-cell buffers are dropped as soon as the cell is complete (jobs are cell-major).
    let (mut rows, mut paired): (Vec<AggregateRow>, Vec<PairedRow>) = (Vec::new(), Vec::new());
    let mut cell_buf: Vec<RunRecord> = Vec::new();
    let flush_cell = |buf: &mut Vec<RunRecord>, rows: &mut Vec<AggregateRow>, paired: &mut Vec<PairedRow>| {
        if let Some(first) = buf.first() {
            // This cell only: the cost per cell does not grow with the cells before it.
            let (r, p) = aggregate_cell(buf.iter(), first.cell, &plan.estimators);
            rows.extend(r);
            paired.extend(p);
        }
        buf.clear();
    };
    // Workers take jobs in order from a shared counter and send results back; this thread
    // writes them in job order. No barrier between batches (runs differ in length: a
    // diverging filter stops early), and since jobs are handed out in order, the reorder
    // buffer holds at most about one result per worker: memory does not grow with the sweep.
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| -> Result<()> {
        let (tx, rx) = mpsc::sync_channel::<(usize, Result<RunRecord>)>(workers * 2);
        for _ in 0..workers {
            let tx = tx.clone();
            let (next, stop) = (&next, &stop);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() || tx.send((i, plan.run_job(&jobs[i], None))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut pending = BTreeMap::new();
        let mut want = 0;
        let result = (|| -> Result<()> {
            for (i, r) in rx.iter() {
                pending.insert(i, r);
                while let Some(r) = pending.remove(&want) {
                    let r = r?;
                    summary.push(&output::summary_row(name, &labels[r.cell], &r))?;
                    timing.push(&output::timing_row(name, &labels[r.cell], &r))?;
                    if cell_buf.first().is_some_and(|f| f.cell != r.cell) {
                        flush_cell(&mut cell_buf, &mut rows, &mut paired);
                    }
                    cell_buf.push(r);
                    bar.inc(1);
                    want += 1;
                }
            }
            Ok(())
        })();
        stop.store(true, Ordering::Relaxed);
        drop(rx);
        result
    })?;
    flush_cell(&mut cell_buf, &mut rows, &mut paired);
    bar.finish_and_clear();
    let summary = summary.finish()?;
    let timing = timing.finish()?;
    if shard.is_some() {
        write_all(out, &[("manifest.json", manifest(plan, shard))])?;
        summary.commit()?;
        timing.commit()?;
        return Ok(format!(
            "shard {}/{}: {} runs written to {}\n",
            shard.map_or(0, |s| s.0),
            shard.map_or(1, |s| s.1),
            jobs.len(),
            out.display()
        ));
    }
    finish(plan, out, &rows, &paired, metric, &manifest(plan, None))?;
    summary.commit()?;
    timing.commit()?;
    Ok(report_text(plan, &rows, &paired))
}

/// Writes aggregate, paired, manifest, report.md and the grid figures.
fn finish(
    plan: &Plan,
    out: &Path,
    rows: &[AggregateRow],
    paired: &[PairedRow],
    metric: &str,
    manifest_text: &str,
) -> Result<()> {
    let labels = plan.labels();
    let name = &plan.scenario_name;
    write_all(
        out,
        &[
            ("aggregate.csv", output::aggregate_csv(name, &labels, rows)),
            ("paired.csv", output::paired_csv(name, &labels, paired)),
            ("manifest.json", manifest_text.to_string()),
            ("report.md", report_markdown(plan, rows, paired, metric)),
        ],
    )?;
    output::figures::plot_grid(out, plan, rows, metric)?;
    Ok(())
}

fn report_text(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow]) -> String {
    let lookup = crate::table::Lookup::new(rows, paired);
    let mut s = String::new();
    for c in 0..plan.cells.len() {
        s.push_str(&crate::table::cell_text(plan, &lookup, c));
        s.push('\n');
    }
    s
}

/// The markdown report: one table of the chosen metric over the grid (mean ± CI and
/// divergence rate per estimator, paired ratio to the first estimator), then each cell's
/// tables — the same tables `sweep` prints, formatted by [`crate::table`].
pub fn report_markdown(plan: &Plan, rows: &[AggregateRow], paired: &[PairedRow], metric: &str) -> String {
    use std::fmt::Write as _;
    let lookup = crate::table::Lookup::new(rows, paired);
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep report: scenario `{}`\n", plan.scenario_name);
    let _ = writeln!(
        s,
        "{} cells × {} estimators × {} seeds (seeds {}–{}). Mean ± 95% CI over seeds (a diverged run counts the steps before it); diverged = share of seeds with its 95% Wilson interval; ratio = mean of per-seed ratios to `{}` over the [n] seeds where both completed; win = share of those seeds with the lower value, ties half.\n",
        plan.cells.len(),
        plan.estimators.len(),
        plan.seeds.len(),
        plan.seeds.first().copied().unwrap_or(0),
        plan.seeds.last().copied().unwrap_or(0),
        plan.estimators[0]
    );
    let _ = writeln!(s, "## `{metric}` over the grid\n");
    s.push_str(&crate::table::grid_table(plan, &lookup, metric).markdown());
    let _ = writeln!(s, "\n## Each cell\n");
    for c in 0..plan.cells.len() {
        s.push_str(&crate::table::cell_markdown(plan, &lookup, c));
        s.push('\n');
    }
    s
}

/// Parses a `summary.csv` back into records (cell indices from `labels`). Floats were
/// written in shortest round-trip form, so the values are bit-identical to the originals.
///
/// # Errors
/// A malformed file, named.
pub fn read_summary(path: &Path, labels: &[String]) -> Result<Vec<RunRecord>> {
    let bad = |m: String| Error::Usage(format!("{}: {m}", path.display()));
    let mut rdr = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers = rdr.headers().map_err(|e| bad(e.to_string()))?.clone();
    let expected: Vec<&str> =
        ["scenario", "cell", "estimator", "seed"].into_iter().chain(METRIC_NAMES).collect();
    if headers.iter().collect::<Vec<_>>() != expected {
        return Err(bad("not a summary.csv of this version (header differs)".into()));
    }
    let mut out = Vec::new();
    for (line, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let f = |i: usize| -> Result<f64> {
            let v = &rec[i];
            if v.is_empty() {
                Ok(f64::NAN)
            } else {
                v.parse().map_err(|_| bad(format!("row {}: bad number `{v}`", line + 2)))
            }
        };
        let cell = labels
            .iter()
            .position(|l| l == &rec[1])
            .ok_or_else(|| bad(format!("row {}: unknown cell `{}`", line + 2, &rec[1])))?;
        let seed: u64 = rec[3].parse().map_err(|_| bad(format!("row {}: bad seed", line + 2)))?;
        let metrics = RunMetrics {
            est_rmse: [f(4)?, f(5)?, f(6)?, f(7)?],
            track_rmse: [f(8)?, f(9)?],
            anees: f(10)?,
            anis: f(11)?,
            robust_fraction: f(12)?,
            u_rms: f(13)?,
            max_abs_u: f(14)?,
            diverged: &rec[15] == "1",
            diverged_step: if rec[16].is_empty() { None } else { rec[16].parse().ok() },
            steps: rec[17].parse().map_err(|_| bad(format!("row {}: bad steps", line + 2)))?,
        };
        out.push(RunRecord { cell, estimator: rec[2].to_string(), seed, metrics, wall_s: 0.0 });
    }
    Ok(out)
}

/// `merge`: joins shard folders (any order) into `out`, identical to the unsharded sweep
/// (summary, aggregate, paired, manifest, report; timing.csv concatenated).
///
/// # Errors
/// Missing or inconsistent shards, named.
pub fn merge(dirs: &[PathBuf], out: &Path, metric: &str) -> Result<String> {
    let mut shards = Vec::new();
    for d in dirs {
        let path = d.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let mut m: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| Error::Usage(format!("{}: {e}", path.display())))?;
        let shard = m
            .get("shard")
            .cloned()
            .ok_or_else(|| Error::Usage(format!("{}: not a shard (no `shard` entry)", path.display())))?;
        let (i, n) = (shard["index"].as_u64().unwrap_or(u64::MAX), shard["count"].as_u64().unwrap_or(0));
        if let Some(obj) = m.as_object_mut() {
            obj.remove("shard");
        }
        shards.push((i, n, m, d.clone()));
    }
    shards.sort_by_key(|s| s.0);
    let n = shards[0].1;
    let complete =
        shards.len() as u64 == n && shards.iter().enumerate().all(|(k, s)| s.0 == k as u64 && s.1 == n);
    if !complete {
        return Err(Error::Usage(format!("merge needs shards 0..{n} of one sweep, each once")));
    }
    if shards.iter().any(|s| s.2 != shards[0].2) {
        return Err(Error::Usage("shards come from different sweeps (manifests differ)".into()));
    }
    let base = &shards[0].2;
    let labels: Vec<String> = serde_json::from_value(base["cells"].clone())
        .map_err(|e| Error::Usage(format!("manifest cells: {e}")))?;
    let estimators: Vec<String> = serde_json::from_value(base["estimators"].clone())
        .map_err(|e| Error::Usage(format!("manifest estimators: {e}")))?;
    let plan = Plan::from_manifest(base)?;
    output::prepare_dir(out)?;
    let mut records = Vec::new();
    let mut summary = output::summary_header();
    let mut timing = String::from(output::TIMING_HEADER);
    for s in &shards {
        let recs = read_summary(&s.3.join("summary.csv"), &labels)?;
        let name = &plan.scenario_name;
        for r in &recs {
            summary.push_str(&output::summary_row(name, &labels[r.cell], r));
        }
        records.extend(recs);
        let tpath = s.3.join("timing.csv");
        let t = std::fs::read_to_string(&tpath).map_err(|e| Error::io(&tpath, e))?;
        for line in t.lines().skip(1) {
            timing.push_str(line);
            timing.push('\n');
        }
    }
    let (rows, paired) = aggregate(&records, labels.len(), &estimators);
    write_all(out, &[("summary.csv", summary), ("timing.csv", timing)])?;
    let mut manifest_text = serde_json::to_string_pretty(base).unwrap_or_default();
    manifest_text.push('\n');
    finish(&plan, out, &rows, &paired, metric, &manifest_text)?;
    Ok(format!("merged {} shards ({} runs) into {}\n", shards.len(), records.len(), out.display()))
}
