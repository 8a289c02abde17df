//! The `suite` command end to end through the binary: a quick suite's files, columns and
//! coverage; `summary.csv` identical for any `--jobs`, after `--shard` + `merge`, and after a
//! SIGINT and `--resume`; bad input refused with one line and nothing written.

use super::longrun::{journal_rows, signal, wait_rows};
use crate::support::{TempDir, bench, ok, read, s, spawn};
use std::path::Path;

fn args(list: &[&str], out: &Path) -> Vec<String> {
    let mut v: Vec<String> = ["suite", "--quick"].iter().chain(list).map(|a| a.to_string()).collect();
    v.extend(["--out".to_string(), s(out).to_string()]);
    v
}

/// The leaderboard without what differs between processes: its wall-time column (µs/step)
/// and the provenance line (command line and date); the text before the board, the board's
/// other columns, and the per-scenario table after it.
fn without_timing(md: &str) -> String {
    md.lines()
        .filter(|l| !l.starts_with("Provenance: "))
        .map(|l| {
            if l.starts_with('|') && md.contains("µs/step") && l.matches('|').count() == 11 {
                l.rsplitn(3, '|').nth(2).unwrap_or(l).to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The published files, timing.csv aside, that one process and another agree on byte for byte.
fn assert_same_results(a: &Path, b: &Path) {
    for f in ["summary.csv", "aggregate.csv", "manifest.json"] {
        assert!(
            read(a.join(f)) == read(b.join(f)),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    assert_eq!(
        without_timing(&read(a.join("leaderboard.md"))),
        without_timing(&read(b.join("leaderboard.md")))
    );
}

/// Checks a finished suite folder: the six files, summary.csv's columns with the scenario
/// first, every (scenario, estimator, seed) once in job order, the manifest, a report that
/// parses as HTML5 without errors or external references. Returns the printed leaderboard.
fn check_suite(dir: &Path, stdout: &str, scenarios: &[&str], estimators: &[&str], seeds: u64) {
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let arms = scenarios.iter().any(|sc| arekf_bench::testing::suite::ARM_SECTION.contains(sc));
    let mut want = vec!["aggregate.csv", "leaderboard.csv", "leaderboard.md", "manifest.json", "report.html"];
    want.extend(["summary.csv", "timing.csv"]);
    if arms {
        want.insert(1, "joints.csv");
    }
    assert_eq!(files, want);
    let summary = read(dir.join("summary.csv"));
    let mut lines = summary.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[..4], ["scenario", "cell", "estimator", "seed"]);
    assert!(header.contains(&"est_rmse_q1") && header.contains(&"diverged"));
    let mut expected = Vec::new();
    for sc in scenarios {
        for seed in 0..seeds {
            for e in estimators {
                expected.push(format!("{sc},,{e},{seed}"));
            }
        }
    }
    let got: Vec<String> = lines.map(|l| l.split(',').take(4).collect::<Vec<_>>().join(",")).collect();
    assert_eq!(got, expected, "every run once, in job order");
    assert_eq!(read(dir.join("timing.csv")).lines().count(), expected.len() + 1);
    let agg = read(dir.join("aggregate.csv"));
    assert!(agg.starts_with("scenario,cell,estimator,metric,n,mean,std,ci95_low,ci95_high\n"));
    for sc in scenarios {
        let arm = arekf_bench::testing::suite::ARM_SECTION.contains(sc);
        for e in estimators {
            let metric = if arm { "u_rms" } else { "est_rmse_q1" };
            assert!(agg.contains(&format!("\n{sc},,{e},{metric},{seeds},")), "aggregate of {sc}/{e}");
        }
    }
    if arms {
        // The arm rows carry err_q and err_dq; the two-link rows leave them empty.
        assert!(header.ends_with(&["err_q", "err_dq"]), "{header:?}");
        for line in summary.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let arm = arekf_bench::testing::suite::ARM_SECTION.contains(&f[0]);
            let (q, dq) = (f[f.len() - 2], f[f.len() - 1]);
            assert_eq!(arm, !q.is_empty() && !dq.is_empty(), "{line}");
            assert!(arm || (q.is_empty() && dq.is_empty()), "{line}");
        }
        assert!(read(dir.join("joints.csv")).starts_with("scenario,cell,estimator,seed,joint,"));
    }
    let m: serde_json::Value = serde_json::from_str(&read(dir.join("manifest.json"))).unwrap();
    assert_eq!(m["command"], "suite");
    assert_eq!(m["suite_version"], 2);
    assert_eq!(m["quick"], true);
    assert_eq!(m["estimators"], serde_json::json!(estimators));
    let names: Vec<&str> =
        m["scenarios"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, scenarios);
    for s in m["scenarios"].as_array().unwrap() {
        let ts = s["scenario"]["ts"].as_f64().unwrap();
        assert_eq!(s["steps"], (4.0 / ts).round() as u64, "4 s of Ts");
    }
    let md = read(dir.join("leaderboard.md"));
    assert!(stdout.starts_with(&md), "the leaderboard is printed");
    let seed_text = if seeds == 1 { "0".to_string() } else { format!("0–{}", seeds - 1) };
    let provenance = md.lines().find(|l| l.starts_with("Provenance: arekf-bench ")).expect("provenance");
    for part in [", git ", ", MuJoCo 3.", &format!(", seeds {seed_text}; command `"), " --out "] {
        assert!(provenance.contains(part), "`{part}` in {provenance}");
    }
    let csv = read(dir.join("leaderboard.csv"));
    assert!(csv.starts_with("position,estimator,mean_group_rank,top_group,"), "{csv}");
    assert_eq!(csv.lines().count(), 1 + estimators.iter().filter(|e| **e != "truth").count());
    for e in estimators.iter().filter(|e| **e != "truth") {
        assert!(md.contains(&format!("| {e} ")), "{e} on the leaderboard");
    }
    for sc in scenarios {
        assert!(md.contains(&format!("\n| {sc} ")), "{sc} in the per-scenario table");
    }
    let html = read(dir.join("report.html"));
    let doc = scraper::Html::parse_document(&html);
    assert!(doc.errors.is_empty(), "HTML5 parse errors: {:?}", doc.errors);
    let lower = html.replace(r#" xmlns="http://www.w3.org/2000/svg""#, "").to_lowercase();
    for bad in ["http:", "https:", "<script", "<link", "<img", "@import", "src="] {
        assert!(!lower.contains(bad), "`{bad}` in report.html");
    }
    for sc in scenarios {
        assert!(html.contains(sc), "{sc} in report.html");
    }
}

/// A quick suite of three battery scenarios with the default estimators (every built-in
/// filter and raw, not truth), end to end.
#[test]
fn suite_quick_subset_writes_every_file_scenario_and_estimator() {
    let tmp = TempDir::new("suite-quick");
    let out = tmp.path("q");
    let scenarios = ["nominal", "outliers", "positions-only"];
    let mut a = vec!["--seeds", "2"];
    for sc in scenarios {
        a.extend(["--only", sc]);
    }
    let stdout = ok(&args(&a, &out));
    let defaults = arekf_bench::testing::suite::default_estimators(&arekf_bench::estimator::Registry::new());
    assert!(!defaults.iter().any(|e| e == "truth") && defaults.iter().any(|e| e == "raw"));
    assert!(defaults.len() >= 6, "every built-in filter: {defaults:?}");
    let est: Vec<&str> = defaults.iter().map(String::as_str).collect();
    check_suite(&out, &stdout, &scenarios, &est, 2);
}

/// Every battery scenario runs: `suite --quick` over the whole battery with one estimator
/// and one seed, end to end (which scenarios an estimator can run does not depend on it).
#[test]
fn suite_quick_runs_every_battery_scenario() {
    let tmp = TempDir::new("suite-every");
    let out = tmp.path("q");
    let stdout = ok(&args(&["--estimator", "ekf", "--seeds", "1"], &out));
    let v2 = arekf_bench::testing::suite::Battery::V2.names();
    check_suite(&out, &stdout, &v2, &["ekf"], 1);
}

/// The whole quick battery with the default estimators (every built-in filter and raw) and
/// 3 seeds: `suite --quick` end to end.
#[test]
#[ignore = "needs minutes of CPU (AREKF_TEST_LONG=1)"]
fn suite_quick_full_battery_with_the_default_estimators_and_three_seeds() {
    crate::support::gate(crate::support::Gate::Long);
    let tmp = TempDir::new("suite-full");
    let out = tmp.path("q");
    let stdout = ok(&args(&[], &out));
    let defaults = arekf_bench::testing::suite::default_estimators(&arekf_bench::estimator::Registry::new());
    let est: Vec<&str> = defaults.iter().map(String::as_str).collect();
    check_suite(&out, &stdout, &arekf_bench::testing::suite::Battery::V2.names(), &est, 3);
}

fn small(extra: &[&str], out: &Path) -> Vec<String> {
    let mut a = vec!["--only", "nominal", "--only", "dropouts", "--estimator", "ekf", "--estimator", "raw"];
    a.extend(["--estimator", "truth", "--seeds", "2"]);
    a.extend(extra);
    args(&a, out)
}

/// `--jobs 1` and `--jobs 2`, and three shards joined by `merge` (given out of order), give
/// the same summary, aggregate, manifest and leaderboard (wall times aside).
#[test]
fn suite_is_identical_for_any_jobs_and_after_shard_and_merge() {
    let tmp = TempDir::new("suite-shard");
    let (one, two, merged) = (tmp.path("one"), tmp.path("two"), tmp.path("merged"));
    ok(&small(&["--jobs", "1"], &one));
    ok(&small(&["--jobs", "2"], &two));
    assert_same_results(&one, &two);
    let mut shards = Vec::new();
    for i in [2, 0, 1] {
        let dir = tmp.path(&format!("shard{i}"));
        let shard = format!("{i}/3");
        let text = ok(&small(&["--shard", &shard], &dir));
        assert!(text.starts_with(&format!("suite shard {i}/3: 4 runs")), "{text}");
        shards.push(s(&dir).to_string());
    }
    let mut m = vec!["merge".to_string(), "--out".into(), s(&merged).into()];
    m.extend(shards.iter().cloned());
    let text = ok(&m);
    assert!(text.starts_with("merged 3 suite shards (12 runs)"), "{text}");
    assert_same_results(&one, &merged);
    assert_eq!(read(merged.join("timing.csv")).lines().count(), 13);
    // A missing shard is refused.
    let r = bench(&[
        "merge".into(),
        "--out".into(),
        s(&tmp.path("bad")).into(),
        shards[0].clone(),
        shards[1].clone(),
    ]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("merge needs") && err.lines().count() == 1, "{err}");
    // One merge for both kinds: a sweep's shard among a suite's (or the other way round) is
    // named, and nothing is written.
    let sweep = tmp.path("sweep0");
    let r = bench(
        &[
            "sweep",
            "--grid",
            "plant.m2=1.0,1.5",
            "--estimator",
            "ekf",
            "--seeds",
            "1",
            "--set",
            "duration=0.2",
            "--shard",
            "0/2",
            "--out",
            s(&sweep),
        ]
        .map(String::from),
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for (dirs, what) in
        [([shards[0].as_str(), s(&sweep)], "suite"), ([s(&sweep), shards[0].as_str()], "sweep")]
    {
        let bad = tmp.path("mixed");
        let r = bench(&["merge", "--out", s(&bad), dirs[0], dirs[1]].map(String::from));
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("not a {what} shard (merge joins one {what})")), "{err}");
        assert!(!bad.exists(), "nothing written");
    }
}

/// SIGINT stops a suite (exit 130, one line how to resume); `--resume` finishes it with the
/// same results as an uninterrupted suite.
#[test]
fn suite_interrupted_by_sigint_resumes_to_identical_results() {
    let tmp = TempDir::new("suite-int");
    let (reference, out) = (tmp.path("ref"), tmp.path("out"));
    let base = ["--only", "nominal", "--only", "friction", "--estimator", "ekf", "--estimator", "arekf"];
    let mut a = base.to_vec();
    a.extend(["--seeds", "4", "--jobs", "1"]);
    ok(&args(&a, &reference));
    let total = 16;
    let argv = args(&a, &out);
    let mut child = spawn(&argv);
    assert!(wait_rows(&mut child, &out, 3), "journal reached 3 rows");
    signal(&child, "-INT");
    let outp = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&outp.stderr);
    assert_eq!(outp.status.code(), Some(130), "{err}");
    let line = err.lines().find(|l| l.starts_with("stopped:")).expect("a stop line");
    assert!(line.contains("--resume") && line.contains(&format!("of {total} runs")), "{line}");
    let kept = journal_rows(&out);
    assert!((3..total).contains(&kept), "{kept} rows kept");
    assert!(!out.join("summary.csv").exists(), "nothing published before the end");
    let mut resume = argv.clone();
    resume.push("--resume".into());
    let r = bench(&resume);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains(&format!("resuming: {kept} of {total} runs")), "{err}");
    assert!(!out.join("journal.csv").exists() && !out.join("plan.json").exists());
    assert_same_results(&reference, &out);
}

/// Bad suite input: one line naming the problem, exit 2, no output folder.
#[test]
fn bad_suite_input_is_one_line_exit_2_and_writes_nothing() {
    let tmp = TempDir::new("suite-bad");
    let out = tmp.path("never");
    let cases: [(&[&str], &str); 6] = [
        (&["--only", "nosuch"], "`nosuch` is not a battery scenario"),
        (&["--seeds", "0"], "--seeds must be at least 1"),
        (&["--only", "nominal", "--only", "nominal"], "--only nominal is given twice"),
        (&["--estimator", "kalmanx"], "unknown estimator `kalmanx`"),
        (&["--estimator", "truth"], "`truth` is an oracle"),
        (&["--shard", "3/3"], "--shard `3/3`"),
    ];
    for (a, msg) in cases {
        let r = bench(&args(a, &out));
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{a:?}: one line: {err}");
        assert!(err.contains(msg), "{a:?}: {err}");
        assert!(!out.exists(), "{a:?}: nothing written");
    }
}

/// `suite --list` prints the battery version and one line per battery scenario.
#[test]
fn suite_list_prints_the_battery() {
    let r = bench(&["suite", "--list"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8(r.stdout).unwrap();
    assert!(text.starts_with("battery v2: "), "{text}");
    for name in arekf_bench::testing::suite::Battery::V2.names() {
        assert!(
            text.lines().any(|l| l.trim_start().starts_with(&format!("{name} "))),
            "{name} listed:\n{text}"
        );
    }
    let r = bench(&["suite", "--list", "--battery", "v1"]);
    let text = String::from_utf8(r.stdout).unwrap();
    assert!(text.starts_with("battery v1: 16 scenarios\n"), "{text}");
    assert!(!text.contains("panda"), "{text}");
}

/// Battery v2's arm section in a suite: the arm rows are scored by their err_q (the RMS over
/// the joints, as `summary.csv` has it) and aggregated over seeds in `aggregate.csv`,
/// `joints.csv` is published, and `--shard` + `merge`
/// and a SIGINT + `--resume` give the same files as one uninterrupted process (the joints'
/// metrics travel through the shards' `joints.csv` and the journal).
#[test]
fn suite_scores_the_arm_section_and_keeps_it_through_shards_and_resume() {
    let tmp = TempDir::new("suite-arms");
    let a: Vec<&str> =
        "--only nominal --only panda-nominal --only panda-positions-only --estimator ekf --estimator raw --seeds 2"
            .split(' ')
            .collect();
    let one = tmp.path("one");
    let stdout = ok(&args(&a, &one));
    check_suite(&one, &stdout, &["nominal", "panda-nominal", "panda-positions-only"], &["ekf", "raw"], 2);
    // The leaderboard's per-scenario err_q of the arm is the median of summary.csv's err_q.
    let summary = read(one.join("summary.csv"));
    let mut q: Vec<f64> = summary
        .lines()
        .filter(|l| l.starts_with("panda-nominal,,ekf,"))
        .map(|l| l.split(',').rev().nth(1).unwrap().parse().unwrap())
        .collect();
    q.sort_by(f64::total_cmp);
    let runs = arekf_bench::testing::suite::parse_summary(&summary).expect("parses");
    let lb = arekf_bench::testing::suite::score(&runs).expect("scores");
    let sc = lb.scenarios.iter().position(|s| s.scenario == "panda-nominal").expect("scored");
    let ekf = lb.score(sc, "ekf").expect("ekf scored");
    let median = (q[0] + q[1]) / 2.0;
    assert!((ekf.headline - median).abs() <= 1e-15 * median, "median of the two seeds' err_q: {median}");
    assert!(ekf.headline > 0.0 && ekf.headline < 1e-2, "{}", ekf.headline);
    // aggregate.csv has the arm's err_q and err_dq over seeds (t(1; 0.975) from the tables);
    // the two-link scenario has none.
    let agg = read(one.join("aggregate.csv"));
    for sc in ["panda-nominal", "panda-positions-only"] {
        for e in ["ekf", "raw"] {
            crate::aggregate::assert_joint_errors_aggregated(&summary, &agg, sc, e, 12.706_204_736_174_7);
        }
    }
    assert!(agg.lines().filter(|l| l.starts_with("nominal,")).all(|l| !l.contains(",err_q,")), "{agg}");
    // Shards and merge.
    let mut shards = Vec::new();
    for i in [1, 0] {
        let dir = tmp.path(&format!("shard{i}"));
        let mut sa = a.to_vec();
        let shard = format!("{i}/2");
        sa.extend(["--shard", &shard]);
        ok(&args(&sa, &dir));
        assert!(dir.join("joints.csv").exists(), "a shard keeps its joints.csv");
        shards.push(s(&dir).to_string());
    }
    let merged = tmp.path("merged");
    let mut m = vec!["merge".to_string(), "--out".into(), s(&merged).into()];
    m.extend(shards.iter().cloned());
    ok(&m);
    assert_same_results(&one, &merged);
    assert_eq!(read(one.join("joints.csv")), read(merged.join("joints.csv")));
    // SIGINT and --resume.
    let out = tmp.path("int");
    let mut ia = a.to_vec();
    ia.extend(["--jobs", "1"]);
    let argv = args(&ia, &out);
    let mut child = spawn(&argv);
    assert!(wait_rows(&mut child, &out, 5), "journal reached 5 rows");
    signal(&child, "-INT");
    let outp = child.wait_with_output().unwrap();
    assert_eq!(outp.status.code(), Some(130), "{}", String::from_utf8_lossy(&outp.stderr));
    let mut resume = argv.clone();
    resume.push("--resume".into());
    let r = bench(&resume);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_same_results(&one, &out);
    assert_eq!(read(one.join("joints.csv")), read(out.join("joints.csv")));
}

/// A plug-in (`exec:`, here the binary serving its own EKF) takes part in the suite like a
/// built-in, named by its hello, with the same numbers as the built-in it serves.
#[test]
fn suite_accepts_a_plugin_estimator_like_run() {
    let tmp = TempDir::new("suite-plugin");
    let out = tmp.path("p");
    let spec = format!("exec:{} plugin ekf", env!("CARGO_BIN_EXE_arekf-bench"));
    let a = ["--only", "nominal", "--only", "outliers", "--estimator", "ekf", "--estimator", &spec];
    let mut a = a.to_vec();
    a.extend(["--estimator", "raw", "--seeds", "1"]);
    let stdout = ok(&args(&a, &out));
    check_suite(&out, &stdout, &["nominal", "outliers"], &["ekf", "plugin-ekf", "raw"], 1);
    let summary = read(out.join("summary.csv"));
    // All but the whiteness columns (the last two), which a plug-in cannot fill: the protocol
    // carries its NIS, not its innovation.
    let metrics = |e: &str| -> Vec<String> {
        summary
            .lines()
            .filter(|l| l.split(',').nth(2) == Some(e))
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                f[4..f.len() - 2].join(",")
            })
            .collect()
    };
    assert_eq!(metrics("ekf"), metrics("plugin-ekf"), "served over the protocol = in process");
}

/// `suite --set plant.model=… --set nominal.from_model=true` runs the battery on that arm: every
/// scenario's plant is the arm (the payload, relative, adds to it: `payload-3.0` tracks worse
/// than `nominal`), and the manifest, leaderboard.md and report.html name the arm and say the
/// numbers are not comparable with the battery on Table I, after `--shard` + `merge` too. A
/// key that is not the arm's is refused in one line, nothing written.
#[test]
fn suite_runs_the_battery_on_a_users_arm_and_says_so() {
    let tmp = TempDir::new("suite-arm");
    let arm = format!("{}/tests/arms/rotated.xml", env!("CARGO_MANIFEST_DIR"));
    let model = format!("plant.model={arm}");
    let list = ["--only", "nominal", "--only", "payload-3.0", "--estimator", "ekf", "--seeds", "1"];
    let sets = ["--set", model.as_str(), "--set", "nominal.from_model=true"];
    let out = tmp.path("one");
    let all: Vec<&str> = list.iter().chain(&sets).copied().collect();
    ok(&args(&all, &out));
    let m: serde_json::Value = serde_json::from_str(&read(out.join("manifest.json"))).unwrap();
    assert_eq!(m["arm"], serde_json::json!(arm), "{m}");
    assert!(m["arm_note"].as_str().is_some_and(|n| n.contains("not comparable with the battery on Table I")));
    for sc in m["scenarios"].as_array().unwrap() {
        assert_eq!(sc["scenario"]["plant"]["model"], serde_json::json!(arm));
    }
    for f in ["leaderboard.md", "report.html"] {
        let text = read(out.join(f));
        assert!(text.contains(&arm) && text.contains("not comparable with the battery on Table I"), "{f}");
    }
    let summary = read(out.join("summary.csv"));
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "est_rmse_q1").expect("est_rmse_q1");
    let value = |scenario: &str| -> f64 {
        let row = summary.lines().find(|l| l.starts_with(&format!("{scenario},"))).expect(scenario);
        row.split(',').nth(col).unwrap().parse().unwrap()
    };
    assert!(value("payload-3.0") > 2.0 * value("nominal"), "{summary}");
    // Sharded and merged: the same note.
    for i in 0..2 {
        let shard = format!("{i}/2");
        let all: Vec<&str> = list.iter().chain(&sets).copied().chain(["--shard", shard.as_str()]).collect();
        ok(&args(&all, &tmp.path(&format!("shard{i}"))));
    }
    let merged = tmp.path("merged");
    ok(&["merge", "--out", s(&merged), s(&tmp.path("shard0")), s(&tmp.path("shard1"))]);
    assert!(read(merged.join("leaderboard.md")).contains("not comparable with the battery on Table I"));
    // Only the arm's keys.
    let bad = tmp.path("bad");
    let o = bench(&args(&["--only", "nominal", "--set", "duration=1"], &bad));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("duration") && err.contains("plant.model") && err.lines().count() == 1, "{err}");
    assert!(!bad.exists());
}
