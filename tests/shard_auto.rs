//! `--shard auto`: the shard of a batch scheduler's task, from its environment (docs/long-runs.md).

use arekf_bench::testing::longrun::parse_shard_in;
use std::collections::HashMap;
use std::process::Command;

use crate::support::TempDir;

/// Environment variables, name and value.
type Vars<'a> = &'a [(&'a str, &'a str)];

/// `--shard SPEC` with exactly the variables `vars` set: the shard, or the error line.
fn shard(spec: &str, vars: &[(&str, &str)]) -> Result<(usize, usize), String> {
    let env: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    parse_shard_in(spec, &|k| env.get(k).cloned()).map_err(|e| e.to_string())
}

/// A Slurm array is 0-based, 1-based or starts anywhere, with a step or without: task k of
/// N is shard k/N whatever the ids.
#[test]
fn slurm_array_task_k_of_n_is_shard_k_of_n_whatever_the_first_id_and_step() {
    let slurm = |id: &str, min: &str, max: &str, count: &str, step: Option<&str>| {
        let mut v = vec![
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", min),
            ("SLURM_ARRAY_TASK_MAX", max),
            ("SLURM_ARRAY_TASK_COUNT", count),
        ];
        if let Some(s) = step {
            v.push(("SLURM_ARRAY_TASK_STEP", s));
        }
        shard("auto", &v)
    };
    // --array=0-15
    assert_eq!(slurm("0", "0", "15", "16", None), Ok((0, 16)));
    assert_eq!(slurm("15", "0", "15", "16", None), Ok((15, 16)));
    // --array=1-16
    assert_eq!(slurm("1", "1", "16", "16", Some("1")), Ok((0, 16)));
    assert_eq!(slurm("16", "1", "16", "16", Some("1")), Ok((15, 16)));
    // --array=100-130:10 (ids 100, 110, 120, 130)
    assert_eq!(slurm("120", "100", "130", "4", Some("10")), Ok((2, 4)));
    // Without MIN (an old Slurm) the ids are taken as 0-based.
    assert_eq!(shard("auto", &[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")]), Ok((3, 4)));
    // A stated N that agrees with the array is accepted.
    assert_eq!(shard("auto/4", &[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")]), Ok((3, 4)));
}

/// Values that do not make a shard are refused in one line naming them: an id off the
/// array's spacing, a list of ids that is not evenly spaced (`--array=1,2,7`), a missing
/// count, a stated N that is not the array's, a value that is not a number.
#[test]
fn inconsistent_slurm_values_are_refused_in_one_line_naming_them() {
    let cases: [(&str, Vars<'_>, &str); 6] = [
        (
            "auto",
            &[
                ("SLURM_ARRAY_TASK_ID", "105"),
                ("SLURM_ARRAY_TASK_MIN", "100"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
                ("SLURM_ARRAY_TASK_STEP", "10"),
            ],
            "SLURM_ARRAY_TASK_ID=105 is not task k of an evenly spaced array",
        ),
        (
            "auto",
            &[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "7"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ],
            "evenly spaced",
        ),
        ("auto", &[("SLURM_ARRAY_TASK_ID", "2")], "SLURM_ARRAY_TASK_COUNT is not"),
        (
            "auto/8",
            &[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "4")],
            "auto/8, but the Slurm array has 4 tasks",
        ),
        (
            "auto",
            &[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")],
            "SLURM_ARRAY_TASK_ID=x is not a whole number",
        ),
        (
            "auto",
            &[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")],
            "not task k of an evenly spaced array of 4",
        ),
    ];
    for (spec, vars, msg) in cases {
        let e = shard(spec, vars).expect_err(spec);
        assert!(e.contains(msg), "{vars:?}: {e}");
        assert!(e.starts_with(&format!("--shard {spec}: ")), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

/// A Kubernetes indexed Job's `JOB_COMPLETION_INDEX` is 0-based; the pod does not know the
/// Job's completions, so the total is stated: `--shard auto/N`.
#[test]
fn kubernetes_completion_index_is_the_shard_of_the_stated_total() {
    assert_eq!(shard("auto/5", &[("JOB_COMPLETION_INDEX", "0")]), Ok((0, 5)));
    assert_eq!(shard("auto/5", &[("JOB_COMPLETION_INDEX", "4")]), Ok((4, 5)));
    let no_total = shard("auto", &[("JOB_COMPLETION_INDEX", "4")]).expect_err("no total");
    assert!(no_total.contains("give --shard auto/N"), "{no_total}");
    let beyond = shard("auto/5", &[("JOB_COMPLETION_INDEX", "5")]).expect_err("index = N");
    assert!(beyond.contains("JOB_COMPLETION_INDEX=5 is not below N = 5"), "{beyond}");
    let zero = shard("auto/0", &[("JOB_COMPLETION_INDEX", "0")]).expect_err("N = 0");
    assert!(zero.contains("expected auto or auto/N"), "{zero}");
}

/// Neither scheduler, or both at once, is refused: `auto` never guesses.
#[test]
fn auto_without_a_scheduler_or_with_two_is_refused() {
    let none = shard("auto", &[]).expect_err("no scheduler");
    assert!(none.contains("neither SLURM_ARRAY_TASK_ID"), "{none}");
    let both = shard(
        "auto/2",
        &[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "2"), ("JOB_COMPLETION_INDEX", "0")],
    )
    .expect_err("two schedulers");
    assert!(both.contains("both SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX"), "{both}");
}

fn bench(args: &[&str], vars: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_arekf-bench"));
    for k in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_MAX"]
    {
        c.env_remove(k);
    }
    c.env_remove("SLURM_ARRAY_TASK_STEP").env_remove("JOB_COMPLETION_INDEX");
    c.args(args).envs(vars.iter().copied()).output().expect("binary runs")
}

/// On the command line: without a scheduler `sweep --shard auto` exits 2 with one line and
/// writes nothing; as task 2 of a 1-based Slurm array of 2 it is shard 1/2, byte for byte.
#[test]
fn sweep_shard_auto_is_the_slurm_tasks_shard_and_refuses_without_a_scheduler() {
    let tmp = TempDir::new("shard-auto");
    let sweep = |out: &str, shard: &str| {
        vec![
            "sweep",
            "--set",
            "duration=0.2",
            "--grid",
            "plant.m2=1,1.5",
            "--seeds",
            "1",
            "--shard",
            shard,
            "--out",
            out,
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>()
    };
    let never = tmp.path("never");
    let args = sweep(never.to_str().expect("utf-8"), "auto");
    let r = bench(&args.iter().map(String::as_str).collect::<Vec<_>>(), &[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--shard auto: neither SLURM_ARRAY_TASK_ID"), "{err}");
    assert!(!never.exists());

    let (auto, fixed) = (tmp.path("auto"), tmp.path("fixed"));
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "2"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
    ];
    for (dir, spec, vars) in [(&auto, "auto", &slurm[..]), (&fixed, "1/2", &[][..])] {
        let args = sweep(dir.to_str().expect("utf-8"), spec);
        let r = bench(&args.iter().map(String::as_str).collect::<Vec<_>>(), vars);
        assert!(r.status.success(), "{spec}: {}", String::from_utf8_lossy(&r.stderr));
    }
    let read = |p: std::path::PathBuf| {
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    assert_eq!(read(auto.join("summary.csv")), read(fixed.join("summary.csv")));
    let manifest = read(auto.join("manifest.json"));
    assert!(manifest.contains("\"count\": 2") && manifest.contains("\"index\": 1"), "{manifest}");
}
