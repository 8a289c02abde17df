//! Sweeps and merges that must not be silently wrong: a diverged grid cell looks diverged
//! (median over seeds with a diverged seed as +∞, hatched `div N%`), `--metric diverged` is
//! a divergence map, `merge` keeps the sweep's `--metric`, never overwrites one of its
//! inputs, `sweep --traces` writes every run's trace (identical through shards and resume),
//! and the merge and resume errors say what is wrong.

use crate::longrun::{signal, wait_rows};
use crate::support::TempDir;
use crate::support::{assert_same, files, stderr};
use crate::support::{bench, s, spawn};
use std::path::Path;

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|x| x.to_string()).collect()
}

/// A 2 × 2 grid where the EKF diverges in every seed of (m2 = 2.0, kd = 9) and in none of
/// the other cells (2 s, 3 seeds).
fn diverging_grid(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = args(&[
        "sweep",
        "--set",
        "duration=2",
        // The paper's payload comes on top of plant.m2: without it the grid is link 2's mass.
        "--set",
        "plant.payload=0",
        "--grid",
        "plant.m2=1.0,2.0",
        "--grid",
        "controller.kd=5,9",
        "--estimator",
        "ekf",
        "--seeds",
        "3",
        "--jobs",
        "2",
        "--out",
        s(out),
    ]);
    a.extend(args(extra));
    a
}

/// The `<text>` contents of an SVG.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().to_string()))
        .collect()
}

/// The fill colours of the SVG's rectangles, in order.
fn rect_fills(svg: &str) -> Vec<String> {
    svg.split("<rect")
        .skip(1)
        .filter_map(|r| {
            let tag = r.split_once('>')?.0;
            let fill = tag.split_once("fill=\"")?.1.split_once('"')?.0;
            Some(fill.to_string())
        })
        .collect()
}

#[test]
fn heatmap_cell_whose_median_diverged_is_hatched_labelled_div_and_the_report_says_infinity() {
    let tmp = TempDir::new("hatched");
    let out = tmp.path("out");
    let r = bench(&diverging_grid(&out, &[]));
    assert!(r.status.success(), "{}", stderr(&r));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let diverged: Vec<&str> =
        summary.lines().filter(|l| l.contains("plant.m2=2.0;controller.kd=9")).collect();
    assert_eq!(diverged.len(), 3);
    assert!(diverged.iter().all(|l| l.contains("threshold") || l.contains("covariance")), "{summary}");

    let svg = std::fs::read_to_string(out.join("figures/grid_est_rmse_q1_ekf.svg")).unwrap();
    let texts = svg_texts(&svg);
    assert!(texts.iter().any(|t| t == "div 100%"), "{texts:?}");
    assert!(texts.iter().any(|t| t.contains("median over 3 seeds, diverged = ∞")), "{texts:?}");
    assert!(texts.iter().any(|t| t == "hatched: ∞"), "{texts:?}");
    // The diverged cell is painted with the scale's worst end (viridis yellow), under black
    // hatching, never a colour of the good end.
    assert!(rect_fills(&svg).iter().any(|f| f == "#FDE725"), "{:?}", rect_fills(&svg));
    assert!(svg.matches(r##"stroke="#000000" stroke-width="2""##).count() >= 5, "hatch lines");

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let row = report.lines().find(|l| l.starts_with("| `plant.m2=2.0;controller.kd=9`")).unwrap();
    assert!(row.starts_with("| `plant.m2=2.0;controller.kd=9` | ∞ | 100% of 3"), "{row}");
    assert!(report.contains("median over seeds with a diverged seed counted as ∞"));
}

#[test]
fn sweep_metric_diverged_draws_a_divergence_map() {
    let tmp = TempDir::new("divmap");
    let out = tmp.path("out");
    let r = bench(&diverging_grid(&out, &["--metric", "diverged"]));
    assert!(r.status.success(), "{}", stderr(&r));
    let svg = std::fs::read_to_string(out.join("figures/grid_diverged_ekf.svg")).unwrap();
    let texts = svg_texts(&svg);
    assert!(texts.iter().any(|t| t.starts_with("divergence rate of ekf")), "{texts:?}");
    assert!(
        texts.iter().any(|t| t == "100%") && texts.iter().filter(|t| *t == "0%").count() >= 3,
        "{texts:?}"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Divergence rate over the grid"), "{report}");
    assert!(report.contains("| `plant.m2=2.0;controller.kd=9` | 100% of 3 [44–100%] |"), "{report}");
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains(r#""metric": "diverged""#), "{manifest}");
}

#[test]
fn merge_uses_the_metric_the_shards_were_run_with() {
    let tmp = TempDir::new("metric");
    let sweep = |out: &str, extra: &[&str]| {
        let mut a = args(&[
            "sweep",
            "--set",
            "duration=0.3",
            "--grid",
            "plant.m2=1.0,2.0",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--metric",
            "anees",
            "--out",
            s(&tmp.path(out)),
        ]);
        a.extend(args(extra));
        let r = bench(&a);
        assert!(r.status.success(), "{}", stderr(&r));
    };
    sweep("one", &[]);
    sweep("s0", &["--shard", "0/2"]);
    sweep("s1", &["--shard", "1/2"]);
    let shard = std::fs::read_to_string(tmp.path("s0/manifest.json")).unwrap();
    assert!(shard.contains(r#""metric": "anees""#), "{shard}");
    let r = bench(&args(&["merge", "--out", s(&tmp.path("merged")), s(&tmp.path("s1")), s(&tmp.path("s0"))]));
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(tmp.path("merged/figures/grid_anees.svg").exists());
    assert!(!tmp.path("merged/figures/grid_est_rmse_q1.svg").exists());
    assert_same(&tmp.path("one"), &tmp.path("merged"));

    // An explicit --metric still chooses another one, and is recorded.
    let r = bench(&args(&[
        "merge",
        "--metric",
        "u_rms",
        "--out",
        s(&tmp.path("other")),
        s(&tmp.path("s0")),
        s(&tmp.path("s1")),
    ]));
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(tmp.path("other/figures/grid_u_rms.svg").exists());
    let m = std::fs::read_to_string(tmp.path("other/manifest.json")).unwrap();
    assert!(m.contains(r#""metric": "u_rms""#), "{m}");
}

#[test]
fn merge_refuses_an_out_folder_that_is_one_of_its_inputs_however_it_is_spelled() {
    let tmp = TempDir::new("ontoinput");
    let shards = tmp.path("shards");
    for i in 0..2 {
        let r = bench(&args(&[
            "sweep",
            "--set",
            "duration=0.2",
            "--grid",
            "plant.m2=1.0,2.0",
            "--seeds",
            "1",
            "--jobs",
            "1",
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&shards.join(i.to_string())),
        ]));
        assert!(r.status.success(), "{}", stderr(&r));
    }
    std::os::unix::fs::symlink(shards.join("0"), tmp.path("link")).unwrap();
    let before = files(&shards);
    let sh = s(&shards).to_string();
    for out in [
        format!("{sh}/0"),
        format!("{sh}/0/"),
        format!("{sh}/0/."),
        format!("{sh}/1/../0"),
        format!("{sh}/./0//"),
        s(&tmp.path("link")).to_string(),
        format!("{}/nothing/../0", sh),
    ] {
        let r = bench(&args(&["merge", "--out", &out, &format!("{sh}/0"), &format!("{sh}/1")]));
        assert_eq!(r.status.code(), Some(2), "{out}: {}", stderr(&r));
        let err = stderr(&r);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("is one of the shard folders merged"), "{out}: {err}");
        assert_eq!(files(&shards), before, "{out}: the shards are untouched");
    }
    // Relative to the current folder, too.
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_arekf-bench"))
        .current_dir(shards.join("0"))
        .args(["merge", "--out", ".", "../0", "../1"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    // A folder beside them is not an input: the merge goes there, and the shards still merge.
    let r =
        bench(&args(&["merge", "--out", &format!("{sh}/merged"), &format!("{sh}/1"), &format!("{sh}/0")]));
    assert!(r.status.success(), "{}", stderr(&r));
    let r = bench(&args(&["merge", "--out", &format!("{sh}/again"), &format!("{sh}/0"), &format!("{sh}/1")]));
    assert!(r.status.success(), "the shards still merge: {}", stderr(&r));
}

/// `sweep --traces`: one trace per run named `cell{N}_{estimator}_seed{S}.csv` plus the
/// trace figures per cell and seed; the same bytes with 1 or 2 threads, after a SIGKILL and
/// `--resume`, and from shards joined by `merge`.
#[test]
fn sweep_traces_write_every_run_with_the_cell_prefix_identically_through_kill_resume_and_shards() {
    let tmp = TempDir::new("traces");
    let sweep = |out: &str, jobs: &str, extra: &[&str]| {
        let mut a = args(&[
            "sweep",
            "--set",
            "duration=1.5",
            "--grid",
            "plant.m2=1.0,2.0",
            "--seeds",
            "3",
            "--traces",
            "--jobs",
            jobs,
            "--out",
            s(&tmp.path(out)),
        ]);
        a.extend(args(extra));
        a
    };
    let r = bench(&sweep("one", "1", &[]));
    assert!(r.status.success(), "{}", stderr(&r));
    let one = files(&tmp.path("one"));
    let traces: Vec<&String> = one.keys().filter(|k| k.starts_with("traces/")).collect();
    assert_eq!(traces.len(), 2 * 3 * 2, "{traces:?}");
    for cell in 0..2 {
        for e in ["ekf", "arekf"] {
            for seed in 0..3 {
                assert!(one.contains_key(&format!("traces/cell{cell}_{e}_seed{seed}.csv")));
            }
        }
        assert!(one.contains_key(&format!("figures/cell{cell}_seed2_fig2_q1.svg")), "{:?}", one.keys());
    }
    let manifest = String::from_utf8_lossy(&one["manifest.json"]).into_owned();
    assert!(manifest.contains("traces/cell1_arekf_seed2.csv") && manifest.contains(r#""traces": true"#));

    let r = bench(&sweep("two", "2", &[]));
    assert!(r.status.success(), "{}", stderr(&r));
    assert_same(&tmp.path("one"), &tmp.path("two"));

    // Killed after 3 runs, then resumed.
    let a = sweep("killed", "2", &[]);
    let mut child = spawn(&a);
    assert!(wait_rows(&mut child, &tmp.path("killed"), 3));
    signal(&child, "-KILL");
    child.wait().unwrap();
    let mut resume = a.clone();
    resume.push("--resume".into());
    let r = bench(&resume);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_same(&tmp.path("one"), &tmp.path("killed"));
    let hidden: Vec<String> = std::fs::read_dir(tmp.path("killed"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // Three shards (a cell's seeds split between them), merged.
    for i in 0..3 {
        let r = bench(&sweep(&format!("s{i}"), "1", &["--shard", &format!("{i}/3")]));
        assert!(r.status.success(), "{}", stderr(&r));
    }
    let r = bench(&args(&[
        "merge",
        "--out",
        s(&tmp.path("merged")),
        s(&tmp.path("s2")),
        s(&tmp.path("s0")),
        s(&tmp.path("s1")),
    ]));
    assert!(r.status.success(), "{}", stderr(&r));
    assert_same(&tmp.path("one"), &tmp.path("merged"));
}

/// An unfinished shard is named as such with how to finish it (not "manifest.json: No such
/// file"); `--resume` with a long value that differs late shows where it differs.
#[test]
fn merge_names_an_unfinished_shard_and_resume_shows_where_a_long_value_differs() {
    let tmp = TempDir::new("unfinished");
    let shard = |i: usize, seeds: &str| {
        args(&[
            "sweep",
            "--set",
            "duration=2",
            "--grid",
            "plant.m2=1.0,2.0",
            "--estimator",
            "ekf",
            "--seeds",
            seeds,
            "--jobs",
            "1",
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&tmp.path(&format!("s{i}"))),
        ])
    };
    let a = shard(0, "40");
    let mut child = spawn(&a);
    assert!(wait_rows(&mut child, &tmp.path("s0"), 1));
    signal(&child, "-KILL");
    child.wait().unwrap();
    let r = bench(&args(&["merge", "--out", s(&tmp.path("m")), s(&tmp.path("s0")), s(&tmp.path("s1"))]));
    assert_eq!(r.status.code(), Some(2));
    let err = stderr(&r);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("shard 0/2 of a sweep that has not finished") && err.contains("--resume"), "{err}");
    assert!(!err.contains("No such file"), "{err}");
    assert!(!tmp.path("m").exists(), "nothing written");

    let mut other = shard(0, "41");
    other.push("--resume".into());
    let r = bench(&other);
    assert_eq!(r.status.code(), Some(2));
    let err = stderr(&r);
    // (The killed shard's lock is taken over first, with a note.)
    assert_eq!(err.lines().filter(|l| l.starts_with("error")).count(), 1, "{err}");
    assert!(err.contains("`seeds`"), "{err}");
    assert!(err.contains("38,39] in the folder") && err.contains("38,39,40] now"), "{err}");
}

/// A shard given twice says "twice"; shards of different sweeps name the first differing
/// field with both values.
#[test]
fn merge_says_twice_and_names_the_first_field_where_two_sweeps_differ() {
    let tmp = TempDir::new("dupshard");
    let shard = |i: usize, seeds: &str, name: &str| {
        let r = bench(&args(&[
            "sweep",
            "--set",
            "duration=0.2",
            "--grid",
            "plant.m2=1.0,2.0",
            "--seeds",
            seeds,
            "--jobs",
            "1",
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&tmp.path(name)),
        ]));
        assert!(r.status.success(), "{}", stderr(&r));
    };
    shard(0, "2", "a0");
    shard(1, "2", "a1");
    shard(1, "3", "b1");
    shard(0, "2", "copy0");
    let merge = |dirs: &[&str]| {
        let mut a = args(&["merge", "--out", s(&tmp.path("m"))]);
        a.extend(dirs.iter().map(|d| s(&tmp.path(d)).to_string()));
        bench(&a)
    };
    for dirs in [&["a0", "a0", "a1"][..], &["a0", "copy0", "a1"][..]] {
        let r = merge(dirs);
        assert_eq!(r.status.code(), Some(2));
        let err = stderr(&r);
        assert!(err.contains("twice"), "{dirs:?}: {err}");
    }
    let r = merge(&["a0", "b1"]);
    assert_eq!(r.status.code(), Some(2));
    let err = stderr(&r);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("`seeds` is [0,1] in ") && err.contains("[0,1,2] in "), "{err}");
    assert!(err.contains("a0") && err.contains("b1"), "{err}");
    assert!(!tmp.path("m").exists());
}
