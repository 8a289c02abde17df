//! The wheel (`scripts/wheel`, docs/python.md) installed as a user installs it: offline from
//! the wheel file into a fresh venv, and with `pip install --user` (a temporary
//! `PYTHONUSERBASE` and `HOME`), in an environment with no clone on the Python path and no
//! Rust toolchain on PATH; from `/` each install runs `arekf-bench suite --quick`,
//! `arekf_bench.run(estimators=["ekf", "raw", Mine])` with `Mine` a Python class in a module of
//! the user's, and `arekf_bench.check()`.
//!
//! Gated (`AREKF_TEST_WHEEL=1`): it needs the wheel of this revision, which `scripts/wheel`
//! builds in minutes; `scripts/test` runs it only when the caller sets the variable.

use crate::support::{BIN, Gate, TempDir, gate, read, s};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A filter of the user's: the `raw` baseline written again in Python (the reading; in
/// position mode the velocity is the backward difference over the periods since the previous
/// reading), so its rows must equal `raw`'s bit for bit.
const MINE: &str = r#"
class Mine:
    def __init__(self, config):
        self.ts = config["ts"]

    def reset(self, x0, P0):
        self.x = list(x0)
        self.prev = [x0[0], x0[1]]
        self.periods = 0

    def predict(self, u, dt):
        self.periods += 1

    def update(self, y):
        if len(y) == 4:
            self.x = list(y)
        else:
            dt = max(self.periods, 1) * self.ts
            self.x = [y[0], y[1], (y[0] - self.prev[0]) / dt, (y[1] - self.prev[1]) / dt]
        self.prev = [y[0], y[1]]
        self.periods = 0

    def estimate(self):
        return self.x, None


class Broken(Mine):
    """Mine with a bug: it raises in the 50th period of seed 1."""

    def __init__(self, config):
        super().__init__(config)
        self.seed, self.k = config["seed"], 0

    def predict(self, u, dt):
        self.k += 1
        if self.seed == 1 and self.k == 50:
            raise RuntimeError("a bug")
        super().predict(u, dt)
"#;

/// Next to `mine.py`, run as `python api.py OUT` from `/`: the API calls, their results as JSON
/// on stdout.
const API: &str = r#"
import json, math, sys, warnings
import arekf_bench
from mine import Mine

out = {"file": arekf_bench.__file__, "binary": str(arekf_bench.binary()), "version": arekf_bench.__version__}
r = arekf_bench.run(scenario="nominal", estimators=["ekf", "raw", Mine], seeds=2, set={"sensor.measure": "position"},
                    out=sys.argv[1], echo=False)
rows = {(x["estimator"], x["seed"]): x for x in r.summary}
out["runs"] = sorted(f"{e}/{s}" for e, s in rows)
out["mine_differs_from_raw"] = sorted({c for c in r.summary.columns for s in (0, 1)
                                      if c != "estimator" and repr(rows[("mine", s)][c]) != repr(rows[("raw", s)][c])})
out["ok"] = r.ok
out["revision"] = r.manifest["git_revision"]
raw0 = rows[("raw", 0)]
out["types"] = [type(raw0["seed"]).__name__, type(raw0["est_rmse_q1"]).__name__, math.isnan(raw0["anees"]),
                raw0["diverged_reason"], raw0["cell"]]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    rb = arekf_bench.run(scenario="nominal", estimators=["ekf", "mine:Broken"], seeds=2, echo=False)
out["plugin"] = [rb.ok, [[x["estimator"], x["seed"], x["steps"]] for x in rb.plugin_failures],
                 [w.category.__name__ for w in caught]]
sw = arekf_bench.sweep(grid={"plant.m2": [1, 1.5]}, set={"sensor.measure": "position"}, scenario="nominal",
                       estimators="raw", seeds=1, echo=False)
out["sweep"] = sorted({x["cell"] for x in sw.summary})
su = arekf_bench.suite(quick=True, only="nominal", estimators=["ekf", "raw"], echo=False)
out["suite"] = [[x["position"], x["estimator"]] for x in su.leaderboard]
tr = arekf_bench.run(scenario="nominal", estimators="ekf", seeds=1, traces=True, echo=False)
rp = arekf_bench.replay(tr.out / "traces" / "ekf_seed0.csv", scenario="nominal", estimators=["ekf", Mine], echo=False)
out["replay"] = [x["estimator"] for x in rp.summary]
try:
    r.summary.to_pandas()
    out["no_pandas"] = None
except ImportError as e:
    out["no_pandas"] = str(e)
c = arekf_bench.check()
out["check"] = [c.ok, [(x["name"], x["ok"]) for x in c.cases]]
out["check_tight"] = arekf_bench.check(tolerance=1e-30, states=100, echo=False).ok
try:
    arekf_bench.run(seeds=0, echo=False)
    out["bad_input"] = None
except arekf_bench.HarnessError as e:
    out["bad_input"] = [str(e), e.returncode]

class Here:
    pass

try:
    arekf_bench.run(estimators=[Here], echo=False)
    out["main_refused"] = None
except ValueError as e:
    out["main_refused"] = str(e)
print(json.dumps(out))
"#;

/// The wheel of this crate version that `scripts/wheel` wrote.
fn wheel() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/wheel/dist");
    let path = dir.join(format!("arekf_bench-{VERSION}-py3-none-manylinux_2_28_x86_64.whl"));
    assert!(path.is_file(), "{}: no wheel; build it with scripts/wheel", path.display());
    path
}

/// The interpreter `python3` on the test's PATH is (its real path, so that the environment of
/// the installs needs no PATH entry of its own).
fn python() -> PathBuf {
    let out = Command::new(std::env::var("PYTHON").unwrap_or_else(|_| "python3".into()))
        .args(["-c", "import sys; print(sys.executable)"])
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "python3: {}", String::from_utf8_lossy(&out.stderr));
    PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}

/// A command in the user's environment: only `PATH` (the install's scripts folder, then
/// /usr/bin:/bin: no cargo, no rustc), `HOME` (a fresh folder) and `extra`; run from `/`.
fn user(program: &Path, bin: &Path, home: &Path, extra: &[(&str, &Path)]) -> Command {
    let mut c = Command::new(program);
    c.env_clear()
        .current_dir("/")
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .env("HOME", home)
        .env("LANG", "C.UTF-8");
    for (k, v) in extra {
        c.env(k, v);
    }
    c
}

fn success(c: &mut Command, what: &str) -> String {
    let out = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{what}: {}\n{stderr}", out.status);
    String::from_utf8(out.stdout).unwrap()
}

/// The summary rows of `csv` without the estimator `drop`.
fn rows_without(csv: &str, drop: &str) -> Vec<String> {
    csv.lines().filter(|l| l.split(',').nth(2) != Some(drop)).map(str::to_string).collect()
}

/// Installs the wheel with `install` (its arguments after `pip install`) and runs the three
/// user commands; `bin` is the folder the install puts console scripts in, `extra` its
/// environment (`PYTHONUSERBASE`).
fn install_and_use(tmp: &TempDir, python: &Path, install: &[&str], bin: &Path, extra: &[(&str, &Path)]) {
    let home = tmp.path("home");
    std::fs::create_dir_all(&home).unwrap();
    let wheel = wheel();
    let mut pip = user(python, bin, &home, extra);
    pip.args(["-m", "pip", "install", "--no-index", "--no-deps", "--disable-pip-version-check", "--quiet"]);
    let start = Instant::now();
    success(pip.args(install).arg(&wheel), "pip install");
    eprintln!("wheel: pip install {} took {:.2} s", install.join(" "), start.elapsed().as_secs_f64());

    // No Rust toolchain in this environment.
    let which = user(Path::new("/bin/sh"), bin, &home, extra).args(["-c", "command -v cargo rustc"]).output();
    assert!(!which.unwrap().status.success(), "cargo or rustc is on the user's PATH");

    let exe = bin.join("arekf-bench");
    let version = success(user(&exe, bin, &home, extra).arg("--version"), "arekf-bench --version");
    assert_eq!(version.trim(), format!("arekf-bench {VERSION}"));

    // The API, from a script next to the user's module.
    std::fs::write(tmp.path("user/mine.py"), MINE).unwrap();
    std::fs::write(tmp.path("user/api.py"), API).unwrap();
    let api_out = tmp.path("api-run");
    let mut api = user(python, bin, &home, extra);
    let json = success(api.arg(tmp.path("user/api.py")).arg(&api_out), "the API script");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}"));
    assert_eq!(
        v["revision"],
        env!("AREKF_GIT_REVISION"),
        "the wheel is of another revision than this tree: rebuild it with scripts/wheel"
    );
    let file = v["file"].as_str().unwrap();
    assert!(!file.starts_with(env!("CARGO_MANIFEST_DIR")), "arekf_bench imported from the clone: {file}");
    assert!(file.starts_with(s(&tmp.0)), "arekf_bench imported from {file}, not from the install");
    let package = Path::new(file).parent().unwrap();
    assert_eq!(v["binary"], s(&package.join("arekf-bench")), "the binary the API runs");
    assert_eq!(v["version"], VERSION, "arekf_bench.__version__");
    let runs: Vec<String> =
        ["ekf", "mine", "raw"].iter().flat_map(|e| [0, 1].map(|s| format!("{e}/{s}"))).collect();
    assert_eq!(v["runs"], serde_json::json!(runs));
    assert_eq!(v["mine_differs_from_raw"], serde_json::json!([]), "the Python raw is raw, bit for bit");
    assert_eq!(v["ok"], true);
    assert_eq!(v["types"], serde_json::json!(["int", "float", true, null, null]), "typed rows");
    assert_eq!(
        v["plugin"],
        serde_json::json!([false, [["broken", 1, 49]], ["PluginFailureWarning"]]),
        "a run failed by a plug-in is marked and warned about"
    );
    assert_eq!(v["sweep"], serde_json::json!(["plant.m2=1", "plant.m2=1.5"]), "grid= is --grid");
    assert_eq!(v["suite"], serde_json::json!([[1, "ekf"], [2, "raw"]]), "suite's leaderboard.csv");
    assert_eq!(v["replay"], serde_json::json!(["ekf", "mine"]), "replay of a trace, with the class");
    let no_pandas = v["no_pandas"].as_str().unwrap_or_default();
    assert!(no_pandas.contains("pip install 'arekf-bench[pandas]'"), "without pandas: {no_pandas}");
    assert_eq!(v["check"][0], true, "check(): {}", v["check"]);
    assert_eq!(v["check"][1].as_array().unwrap().len(), 5, "check's five cases: {}", v["check"]);
    assert_eq!(v["check_tight"], false, "check beyond tolerance is ok=False");
    assert_eq!(v["bad_input"], serde_json::json!(["--seeds must be at least 1", 2]));
    let refused = v["main_refused"].as_str().unwrap_or_default();
    assert!(refused.contains("__main__") && refused.contains("\"myfilter:Here\""), "{refused}");

    // The packaged binary computes what the clone's build computes.
    let clone = tmp.path("clone-run");
    let out = Command::new(BIN)
        .args(["run", "--scenario", "nominal", "--estimator", "ekf", "--estimator", "raw", "--seeds", "2"])
        .args(["--set", "sensor.measure=\"position\"", "--out", s(&clone)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(
        rows_without(&read(api_out.join("summary.csv")), "mine"),
        rows_without(&read(clone.join("summary.csv")), "mine"),
        "the wheel's ekf and raw rows are the clone build's"
    );

    // The suite, from `/`.
    let suite = tmp.path("suite");
    let start = Instant::now();
    let mut cmd = user(&exe, bin, &home, extra);
    let text = success(cmd.args(["suite", "--quick", "--out", s(&suite)]), "arekf-bench suite --quick");
    eprintln!("wheel: arekf-bench suite --quick took {:.1} s", start.elapsed().as_secs_f64());
    assert!(text.contains("| estimator |"), "the leaderboard is printed:\n{text}");
    let board = read(suite.join("leaderboard.csv"));
    let mut lines = board.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("column {name}"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 13, "every default estimator has a row:\n{board}");
    for r in &rows {
        assert!(!r[col("position")].is_empty(), "a ranked row: {r:?}");
        assert_eq!(r[col("quick")], "1");
        assert_eq!(r[col("crate_version")], VERSION);
        assert_eq!(r[col("failed_runs")], "0");
    }
}

#[test]
#[ignore = "needs the wheel from scripts/wheel and Python 3 with venv (AREKF_TEST_WHEEL=1)"]
fn the_wheel_runs_from_a_fresh_venv_without_the_clone() {
    gate(Gate::Wheel);
    let tmp = TempDir::new("wheel-venv");
    let venv = tmp.path("venv");
    let made = Command::new(python()).args(["-m", "venv"]).arg(&venv).output().unwrap();
    assert!(made.status.success(), "python3 -m venv: {}", String::from_utf8_lossy(&made.stderr));
    std::fs::create_dir_all(tmp.path("user")).unwrap();
    install_and_use(&tmp, &venv.join("bin/python"), &[], &venv.join("bin"), &[]);
}

#[test]
#[ignore = "needs the wheel from scripts/wheel and Python 3 with pip (AREKF_TEST_WHEEL=1)"]
fn the_wheel_runs_from_a_user_install_without_the_clone() {
    gate(Gate::Wheel);
    let tmp = TempDir::new("wheel-user");
    let base = tmp.path("userbase");
    let python = python();
    // A Debian-style interpreter marks its own packages as managed by the system (PEP 668);
    // the user base here is a temporary folder, so nothing of the system's is touched.
    let managed = Command::new(&python)
        .args(["-c", "import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_path('stdlib'), 'EXTERNALLY-MANAGED')))"])
        .status()
        .unwrap()
        .success();
    let mut install = vec!["--user"];
    if managed {
        install.push("--break-system-packages");
    }
    std::fs::create_dir_all(tmp.path("user")).unwrap();
    install_and_use(&tmp, &python, &install, &base.join("bin"), &[("PYTHONUSERBASE", &base)]);
}
