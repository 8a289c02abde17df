//! Long runs you can trust: the binary's sweeps really interrupted (SIGKILL at several points,
//! SIGINT once, a torn journal row), resumed, and compared byte for byte with an
//! uninterrupted run; the output-folder lock; publish-or-nothing; merge checks; shards run by
//! GNU parallel. Interruption points are chosen by polling the journal (never by sleeping a
//! guessed time), so the tests do not depend on the machine's speed.

use crate::support::{BIN, TempDir, assert_same, bench, files, s, spawn};
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The sweep every interruption test runs: 2 cells × 6 seeds × 2 estimators = 24 runs of
/// 4 s simulated (long enough per run that the journal can be watched, short in total).
fn sweep_args(out: &Path) -> Vec<String> {
    [
        "sweep",
        "--set",
        "duration=4",
        "--grid",
        "plant.m2=1.0,2.0",
        "--seeds",
        "6",
        "--jobs",
        "2",
        "--out",
        s(out),
    ]
    .iter()
    .map(|a| a.to_string())
    .collect()
}

/// Complete rows in the journal (0 while it does not exist).
pub(crate) fn journal_rows(out: &Path) -> usize {
    std::fs::read_to_string(out.join("journal.csv")).map_or(0, |t| t.matches('\n').count().saturating_sub(1))
}

/// Waits until the journal holds at least `k` rows (or the child ended); true if it does.
pub(crate) fn wait_rows(child: &mut Child, out: &Path, k: usize) -> bool {
    let deadline = Instant::now() + Duration::from_secs(120);
    while Instant::now() < deadline {
        if journal_rows(out) >= k {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return journal_rows(out) >= k;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

pub(crate) fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill").args([sig, &child.id().to_string()]).status().unwrap();
    assert!(st.success());
}

/// SIGKILL after 1, 7 and 15 journal rows (the third time after tearing the last row by
/// hand), then SIGINT once after 3 more rows, resuming each time: the published files are
/// byte-identical to an uninterrupted sweep (all but timing.csv), and every stop kept what it
/// had flushed.
#[test]
fn sweep_killed_and_interrupted_then_resumed_is_byte_identical_to_an_uninterrupted_one() {
    let tmp = TempDir::new("kill");
    let (reference, out) = (tmp.path("ref"), tmp.path("out"));
    let r = bench(&sweep_args(&reference));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let total = 24;

    let mut args = sweep_args(&out);
    let mut kept = 0;
    for (round, k) in [1_usize, 7, 15].into_iter().enumerate() {
        let mut child = spawn(&args);
        assert!(wait_rows(&mut child, &out, k), "journal reached {k} rows");
        signal(&child, "-KILL");
        let status = child.wait().unwrap();
        assert!(status.code().is_none(), "killed at {k} rows, not finished (status {status})");
        let rows = journal_rows(&out);
        assert!(rows >= k && rows >= kept && rows < total, "{rows} rows after the kill at {k}");
        kept = rows;
        assert!(!out.join("summary.csv").exists(), "nothing published before the end");
        if round == 2 {
            // A torn last row (a write cut short): resume must drop it and say so.
            let path = out.join("journal.csv");
            let mut text = std::fs::read(&path).unwrap();
            let cut = text.len() - 20;
            text.truncate(cut);
            std::fs::write(&path, text).unwrap();
            kept -= 1;
        }
        if round == 0 {
            args.push("--resume".into());
        }
    }
    // SIGINT: stops taking runs, keeps the journal, one line how to resume, exit 130.
    let mut child = spawn(&args);
    assert!(wait_rows(&mut child, &out, kept + 3), "journal grew after resuming");
    signal(&child, "-INT");
    let outp = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&outp.stderr);
    assert_eq!(outp.status.code(), Some(130), "{err}");
    assert!(err.contains("dropped a torn last row"), "{err}");
    let line = err.lines().find(|l| l.starts_with("stopped:")).expect("a stop line");
    assert!(line.contains("--resume") && line.contains("of 24 runs"), "{line}");
    assert!(journal_rows(&out) >= kept + 3);
    // Nothing torn or hidden is left behind: the plan and the journal, nothing else.
    let mut left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["journal.csv", "plan.json"], "after SIGINT");

    let r = bench(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!out.join("journal.csv").exists() && !out.join("plan.json").exists());
    assert_same(&reference, &out);
    let timing = std::fs::read_to_string(out.join("timing.csv")).unwrap();
    assert_eq!(timing.lines().count(), total + 1);
}

/// `--resume` with a command that differs from the folder's plan is refused, naming the
/// difference; a new sweep without `--resume` over an unfinished one is refused too; a
/// damaged row before the last one is an error naming the line.
#[test]
fn resume_refuses_a_different_plan_and_a_damaged_journal() {
    let tmp = TempDir::new("plan");
    let out = tmp.path("out");
    let args = sweep_args(&out);
    let mut child = spawn(&args);
    assert!(wait_rows(&mut child, &out, 3));
    signal(&child, "-KILL");
    child.wait().unwrap();

    let r = bench(&args);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("unfinished") && err.contains("--resume"), "{err}");

    let mut other = args.clone();
    other[4] = "plant.m2=1.0,3.0".into();
    other.push("--resume".into());
    let r = bench(&other);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("different plan") && err.contains("grid"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");

    let path = out.join("journal.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.split_inclusive('\n').map(String::from).collect();
    lines[1] = lines[1].replacen("paper", "paprr", 1);
    std::fs::write(&path, lines.concat()).unwrap();
    let mut resume = args.clone();
    resume.push("--resume".into());
    let r = bench(&resume);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("journal.csv line 2"), "{err}");
}

/// A second writer into a folder in use is refused (exit 2, naming the holder), whatever
/// the timing: the first holds the lock from before its first run until after its publish.
#[test]
fn second_writer_into_a_folder_in_use_is_refused() {
    let tmp = TempDir::new("lock");
    let out = tmp.path("out");
    let args = sweep_args(&out);
    let mut first = spawn(&args);
    assert!(wait_rows(&mut first, &out, 1));
    let mut resume = args.clone();
    resume.push("--resume".into());
    for second in [&args, &resume] {
        let r = bench(second);
        assert_eq!(r.status.code(), Some(2));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("is in use by process") && err.contains("on host"), "{err}");
    }
    // `run` into the same folder is refused too.
    let r = bench(&["run", "--set", "duration=0.1", "--out", s(&out)]);
    assert_eq!(r.status.code(), Some(2), "{}", String::from_utf8_lossy(&r.stderr));
    let status = first.wait().unwrap();
    assert!(status.success());
    assert_eq!(std::fs::read_to_string(out.join("summary.csv")).unwrap().lines().count(), 25);
}

/// The lock in-process: a second acquire of a held folder fails; a lock file naming this
/// host and a dead process is taken over with a note; one naming another host is respected
/// unless forced.
#[test]
fn lock_takes_over_a_dead_local_process_and_respects_another_host() {
    use arekf_bench::testing::longrun::{LOCK_FILE, OutputLock, host_name};
    let tmp = TempDir::new("stale");
    let dir = tmp.path("d");
    std::fs::create_dir_all(&dir).unwrap();
    {
        let held = OutputLock::acquire(&dir, false).unwrap();
        let e = OutputLock::acquire(&dir, false).unwrap_err().to_string();
        assert!(e.contains("is in use by process"), "{e}");
        drop(held);
    }
    assert!(!dir.join(LOCK_FILE).exists(), "released lock removed");
    let mut dead = Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    std::fs::write(dir.join(LOCK_FILE), format!("host={}\npid={pid}\nstarted=1\n", host_name())).unwrap();
    drop(OutputLock::acquire(&dir, false).expect("stale local lock taken over"));

    let out = tmp.path("o");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(LOCK_FILE), "host=some-other-host\npid=1\nstarted=1\n").unwrap();
    let base: Vec<String> = ["run", "--set", "duration=0.1", "--seeds", "1", "--out", s(&out)]
        .iter()
        .map(|a| a.to_string())
        .collect();
    let r = bench(&base);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("some-other-host") && err.contains("--force-lock"), "{err}");
    let mut forced = base.clone();
    forced.push("--force-lock".into());
    let r = bench(&forced);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("taking over the stale lock"));

    // A stale lock of a dead local process, through the binary: taken over with a line.
    std::fs::write(out.join(LOCK_FILE), format!("host={}\npid={pid}\nstarted=1\n", host_name())).unwrap();
    let r = bench(&base);
    assert!(r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("taking over the stale lock") && err.contains("no longer running"), "{err}");
}

/// A sweep killed before its publish leaves the previously published files exactly as they
/// were; its resumed publish removes the earlier files the manifest listed and no longer
/// exist (an earlier grid figure), and never a file the tool did not write.
#[test]
fn failed_sweep_leaves_previous_results_and_publish_removes_only_listed_files() {
    let tmp = TempDir::new("publish");
    let out = tmp.path("out");
    let first: Vec<String> = [
        "sweep",
        "--set",
        "duration=0.2",
        "--grid",
        "plant.m2=1.0,2.0",
        "--grid",
        "controller.kd=5,9",
        "--seeds",
        "2",
        "--out",
        s(&out),
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    assert!(bench(&first).status.success());
    std::fs::write(out.join("my-notes.csv"), "mine\n").unwrap();
    std::fs::write(out.join("figures/my-figure.svg"), "mine\n").unwrap();
    let before = files(&out);
    let heatmaps: Vec<&String> = before.keys().filter(|k| k.starts_with("figures/grid_")).collect();
    assert!(!heatmaps.is_empty());

    let args = sweep_args(&out);
    let mut child = spawn(&args);
    assert!(wait_rows(&mut child, &out, 2));
    signal(&child, "-KILL");
    child.wait().unwrap();
    let mut now = files(&out);
    for f in ["journal.csv", "plan.json", "arekf-bench.lock"] {
        now.remove(f);
    }
    assert_eq!(now, before, "earlier results untouched by a sweep that did not finish");

    let mut resume = args.clone();
    resume.push("--resume".into());
    assert!(bench(&resume).status.success());
    let after = files(&out);
    for k in &heatmaps {
        if !k.ends_with("grid_est_rmse_q1.svg") {
            assert!(!after.contains_key(*k), "stale {k} removed");
        }
    }
    assert!(after.contains_key("my-notes.csv") && after.contains_key("figures/my-figure.svg"));
    let reference = tmp.path("ref");
    assert!(bench(&sweep_args(&reference)).status.success());
    let mut after = after;
    after.remove("my-notes.csv");
    after.remove("figures/my-figure.svg");
    assert_eq!(after.keys().collect::<Vec<_>>(), files(&reference).keys().collect::<Vec<_>>());
}

/// Shards run by GNU parallel, merged, give files byte-identical to one process (all but
/// timing.csv); merge does not need the model file; a shard missing a row or holding an
/// extra one is an error naming the shard.
#[test]
#[ignore = "needs GNU parallel (AREKF_TEST_PARALLEL=1)"]
fn gnu_parallel_shards_merge_to_the_unsharded_sweep_and_merge_checks_each_slice() {
    crate::support::gate(crate::support::Gate::Parallel);
    let tmp = TempDir::new("parallel");
    let model = tmp.path("arm.xml");
    std::fs::write(&model, include_str!("../models/two_link.xml")).unwrap();
    std::fs::write(tmp.path("sc.toml"), "name = \"sc\"\nduration = 0.5\n[plant]\nmodel = \"arm.xml\"\n")
        .unwrap();
    let common = |out: &str| {
        format!(
            "sweep --scenario {} --grid plant.m2=1.0,1.5,2.0 --seeds 3 --jobs 1 --out {}",
            s(&tmp.path("sc.toml")),
            s(&tmp.path(out))
        )
    };
    let one = Command::new(BIN).args(common("one").split(' ')).output().unwrap();
    assert!(one.status.success(), "{}", String::from_utf8_lossy(&one.stderr));
    let parallel = Command::new("parallel")
        .args([
            "--will-cite",
            "--halt",
            "now,fail=1",
            &format!("{BIN} {} --shard {{}}/3", common("shard{}")),
            ":::",
            "0",
            "1",
            "2",
        ])
        .output()
        .expect("GNU parallel is installed (scripts/test-deps installs it once per machine)");
    assert!(parallel.status.success(), "{}", String::from_utf8_lossy(&parallel.stderr));
    std::fs::remove_file(&model).unwrap();
    let shards: Vec<String> = (0..3).map(|i| s(&tmp.path(&format!("shard{i}"))).to_string()).collect();
    let merge = |out: &str, dirs: &[String]| {
        let mut a = vec!["merge".to_string(), "--out".into(), s(&tmp.path(out)).into()];
        a.extend(dirs.iter().cloned());
        bench(&a)
    };
    let r = merge("merged", &[shards[2].clone(), shards[0].clone(), shards[1].clone()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_same(&tmp.path("one"), &tmp.path("merged"));

    // Shard 1 with a row missing, then with an extra row: refused, naming shard 1's file.
    let summary = tmp.path("shard1/summary.csv");
    let text = std::fs::read_to_string(&summary).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    for (what, bad) in [
        ("missing", format!("{}\n", lines[..lines.len() - 1].join("\n"))),
        ("extra", format!("{text}{}\n", lines[1])),
        ("missing", format!("{}\n{}\n", lines[0], lines[2..].join("\n"))),
    ] {
        std::fs::write(&summary, &bad).unwrap();
        let r = merge("bad", &shards);
        assert_eq!(r.status.code(), Some(2), "{what}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("shard1") && err.contains(what), "{what}: {err}");
    }
    // A shard missing altogether, at the end or in the middle, is named; one given twice too.
    let r = merge("bad", &shards[..2]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("shard 2/3 is missing"));
    let r = merge("bad", &[shards[0].clone(), shards[2].clone()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("shard 1/3 is missing"));
    let r = merge("bad", &[shards[0].clone(), shards[0].clone(), shards[1].clone()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("each once"));
}

/// A publish that does not happen (an error while drawing figures, say, drops the publisher)
/// leaves the folder byte for byte as it was; `run --traces` replaces the traces and figures
/// its previous manifest listed and leaves a user's own files there alone.
#[test]
fn unpublished_files_never_reach_the_folder_and_traces_keep_user_files() {
    use arekf_bench::testing::output::Publisher;
    let tmp = TempDir::new("unpublished");
    let out = tmp.path("out");
    let args: Vec<String> = ["run", "--set", "duration=0.2", "--seeds", "2", "--traces", "--out", s(&out)]
        .iter()
        .map(|a| a.to_string())
        .collect();
    assert!(bench(&args).status.success());
    std::fs::write(out.join("traces/mine.csv"), "mine\n").unwrap();
    std::fs::write(out.join("figures/mine.svg"), "mine\n").unwrap();
    let before = files(&out);
    {
        let p = Publisher::new(&out).unwrap();
        p.add("summary.csv", b"half of a new result\n").unwrap();
        p.add("figures/new.svg", b"<svg/>").unwrap();
        // Dropped without publish, as on any error before the end.
    }
    assert_eq!(files(&out), before, "nothing of an unpublished command is visible");
    let hidden: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // One seed now: seed 1's traces and figures (listed by the manifest) go, the user's stay.
    let mut one = args.clone();
    one[4] = "1".into();
    assert!(bench(&one).status.success());
    let after = files(&out);
    assert!(after.contains_key("traces/mine.csv") && after.contains_key("figures/mine.svg"));
    assert!(after.keys().any(|k| k.starts_with("traces/ekf_seed0")));
    assert!(!after.keys().any(|k| k.contains("seed1")), "stale seed-1 files removed: {:?}", after.keys());
}
