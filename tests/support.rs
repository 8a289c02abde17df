//! Helpers shared by the test modules.

use arekf_bench::estimator::{Estimator, EstimatorConfig, FilterError, Measurement, Registry};
use arekf_bench::{Mat4, Vec2};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh folder for one test, removed on drop.
#[derive(Debug)]
pub(crate) struct TempDir(pub(crate) PathBuf);

impl TempDir {
    pub(crate) fn new(name: &str) -> Self {
        static COUNT: AtomicUsize = AtomicUsize::new(0);
        let n = COUNT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("arekf-bench-test-{}-{n}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        Self(dir)
    }
    pub(crate) fn path(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }
    /// Writes `text` to `rel` and returns its path as a string.
    #[allow(dead_code)]
    pub(crate) fn file(&self, rel: &str, text: &str) -> String {
        let p = self.path(rel);
        std::fs::write(&p, text).expect("write temp file");
        p.to_str().expect("utf-8 path").to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

// ---- Estimators: the one place the tests list them and call the estimator trait ------------
//
// Every test that means "all filters" takes its list from `filter_names` (the registry's
// built-ins that carry a covariance), and builds and steps estimators through the functions
// below, so a new filter is covered without editing a test and a change of the registry or of
// the `Estimator` trait is adapted here once.

/// Every built-in estimator, in the registry's order (the Kalman-type filters, `raw`, `truth`).
#[allow(dead_code)]
pub(crate) fn estimator_names() -> Vec<&'static str> {
    static NAMES: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
    NAMES
        .get_or_init(|| {
            Registry::new().names().map(|n| &*Box::leak(n.to_string().into_boxed_str())).collect()
        })
        .clone()
}

/// The built-in Kalman-type filters, in the registry's order: the estimators that carry a
/// covariance (every built-in but the `raw` and `truth` baselines).
#[allow(dead_code)]
pub(crate) fn filter_names() -> Vec<&'static str> {
    let cfg = EstimatorConfig::default();
    estimator_names().into_iter().filter(|n| build(n, &cfg).covariance().is_some()).collect()
}

/// What a test builds a filter from: the shared settings and the filter's own
/// `[estimator.<name>]` table (None: its defaults).
#[allow(dead_code)]
pub(crate) trait FilterSetup {
    /// The shared settings (process model, Q, R, measurement mode).
    fn shared(&self) -> &EstimatorConfig;
    /// The filter's tuning table.
    fn table(&self) -> Option<&toml::Table> {
        None
    }
}

impl FilterSetup for EstimatorConfig {
    fn shared(&self) -> &EstimatorConfig {
        self
    }
}

/// The shared settings with one filter's tuning table, checked by the filter's tuning type.
#[allow(dead_code)]
#[derive(Debug, Clone)]
pub(crate) struct Tuned {
    pub(crate) shared: EstimatorConfig,
    pub(crate) table: toml::Table,
}

impl FilterSetup for Tuned {
    fn shared(&self) -> &EstimatorConfig {
        &self.shared
    }
    fn table(&self) -> Option<&toml::Table> {
        Some(&self.table)
    }
}

/// The configuration of estimator `name` with `tuning` as its `[estimator.<name>]` table
/// (TOML, e.g. `variant = "hinf"`; empty for the defaults) and the shared settings (process
/// model, Q, R, measurement mode) of `base`. The table is resolved as a scenario's is (read and
/// checked by the estimator's own tuning type).
#[allow(dead_code)]
pub(crate) fn filter_config(name: &str, tuning: &str, base: &EstimatorConfig) -> Tuned {
    let text = format!("[estimator.{name}]\n{tuning}\n");
    let scenario = arekf_bench::scenario::ScenarioSource::from_toml(&text, "test tuning")
        .and_then(|s| s.resolve(&Registry::new()))
        .unwrap_or_else(|e| panic!("tuning of {name} `{tuning}`: {e}"));
    Tuned { shared: *base, table: scenario.estimator.tuning.get(name).cloned().unwrap_or_default() }
}

/// Builds the built-in estimator `name` from `cfg` through the registry (panics for an
/// unknown name or a refused tuning).
#[allow(dead_code)]
pub(crate) fn build(name: &str, cfg: &impl FilterSetup) -> Box<dyn Estimator> {
    Registry::new()
        .build(name, cfg.shared(), cfg.table())
        .unwrap_or_else(|e| panic!("no built-in estimator `{name}`: {e}"))
}

/// Builds estimator `name` as a run of scenario `sc` does: its shared settings and its
/// resolved `[estimator.<name>]` table.
#[allow(dead_code)]
pub(crate) fn build_for(name: &str, sc: &arekf_bench::scenario::Scenario) -> Box<dyn Estimator> {
    Registry::new()
        .build(name, &sc.estimator_config(), sc.estimator.tuning.get(name))
        .unwrap_or_else(|e| panic!("estimator `{name}`: {e}"))
}

/// One prediction over the default control period [`TS`] with torque `u`, N·m.
#[allow(dead_code)]
pub(crate) fn predict(f: &mut dyn Estimator, u: &Vec2) -> Result<(), FilterError> {
    f.predict(u.as_slice(), TS)
}

/// One measurement update.
#[allow(dead_code)]
pub(crate) fn update(f: &mut dyn Estimator, z: &Measurement) -> Result<(), FilterError> {
    f.update(z)
}

/// The filter's covariance P, or None for an estimator without one.
#[allow(dead_code)]
pub(crate) fn covariance(f: &dyn Estimator) -> Option<Mat4> {
    f.covariance().map(arekf_bench::estimator::mat4_of)
}

// ---- Gated tests --------------------------------------------------------------------------
//
// A test that needs more than Rust and MuJoCo (`scripts/fetch-mujoco`) is gated: it is marked
// `#[ignore = "needs …"]`, so plain `cargo test` lists it as ignored, and its first statement
// is `gate(Gate::…)`, which fails it when it is run without its variable set. `scripts/test`
// sets the variables of the gates `scripts/test-deps` installs and runs the ignored tests too
// (docs/architecture.md, "Tests"); a gate it does not name fails there, it never passes
// silently.

/// A prerequisite group of the gated tests.
#[allow(dead_code)]
#[derive(Debug, Clone, Copy)]
pub(crate) enum Gate {
    /// GNU parallel on PATH (`AREKF_TEST_PARALLEL=1`).
    Parallel,
    /// The test venv `.venv-test` with numpy and filterpy (`AREKF_TEST_PYTHON=1`).
    Python,
    /// Minutes of CPU (`AREKF_TEST_LONG=1`).
    Long,
    /// The wheel `scripts/wheel` builds, and Python 3 with venv and pip (`AREKF_TEST_WHEEL=1`;
    /// `scripts/test` runs it only when the caller sets it).
    Wheel,
}

impl Gate {
    /// Every gate.
    #[allow(dead_code)]
    pub(crate) const ALL: [Self; 4] = [Self::Parallel, Self::Python, Self::Long, Self::Wheel];

    /// The environment variable that turns the gate on (set to `1`).
    pub(crate) fn var(self) -> &'static str {
        match self {
            Self::Parallel => "AREKF_TEST_PARALLEL",
            Self::Python => "AREKF_TEST_PYTHON",
            Self::Long => "AREKF_TEST_LONG",
            Self::Wheel => "AREKF_TEST_WHEEL",
        }
    }
}

/// Fails the calling test unless `gate`'s variable is `1`.
#[allow(dead_code)]
pub(crate) fn gate(gate: Gate) {
    let var = gate.var();
    assert!(
        std::env::var(var).is_ok_and(|v| v == "1"),
        "a gated test ({gate:?}) run without {var}=1: install its prerequisite (scripts/test-deps) and set \
         {var}=1, as scripts/test does for the gates it lists"
    );
}

/// The proptest configuration of every property test: `cases` cases from a fixed seed, so a
/// run is repeatable and CI is not flaky (set `PROPTEST_RNG_SEED` to explore other inputs;
/// `PROPTEST_CASES` overrides `cases`), and no regression files written into the tree — a
/// shrunk failure worth keeping becomes a named test.
#[allow(dead_code)]
pub(crate) fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    use proptest::test_runner::{Config, RngSeed};
    let env = Config::default();
    let cases = if std::env::var_os("PROPTEST_CASES").is_some() { env.cases } else { cases };
    let rng_seed = match env.rng_seed {
        RngSeed::Random => RngSeed::Fixed(0x5eed_a2ef),
        fixed => fixed,
    };
    Config { cases, rng_seed, failure_persistence: None, ..env }
}

/// The two-link arm's static types over the slice-typed [`Estimator`] trait, for tests that
/// drive a filter by hand at the default period Ts = 5 ms.
pub(crate) trait Arm2 {
    /// `reset` from static types.
    fn reset4(&mut self, x0: &arekf_bench::State, p0: &arekf_bench::Mat4);
    /// `predict` over Ts = 5 ms.
    fn predict4(&mut self, u: &arekf_bench::Vec2) -> Result<(), arekf_bench::estimator::FilterError>;
    /// The estimate as a static vector.
    fn x4(&self) -> arekf_bench::State;
    /// The covariance as a static matrix (panics for an estimator without one).
    fn p4(&self) -> arekf_bench::Mat4;
    /// The NIS of the last update (NaN without one).
    fn nis4(&self) -> f64;
}

/// The period the [`Arm2`] helpers predict over, s.
pub(crate) const TS: f64 = 0.005;

impl<T: arekf_bench::estimator::Estimator + ?Sized> Arm2 for T {
    fn reset4(&mut self, x0: &arekf_bench::State, p0: &arekf_bench::Mat4) {
        self.reset(x0.as_slice(), arekf_bench::estimator::view4(p0));
    }
    fn predict4(&mut self, u: &arekf_bench::Vec2) -> Result<(), arekf_bench::estimator::FilterError> {
        self.predict(u.as_slice(), TS)
    }
    fn x4(&self) -> arekf_bench::State {
        arekf_bench::estimator::state_of(self.estimate())
    }
    fn p4(&self) -> arekf_bench::Mat4 {
        arekf_bench::estimator::mat4_of(self.covariance().expect("the filter has a covariance"))
    }
    fn nis4(&self) -> f64 {
        self.diagnostics().nis().unwrap_or(f64::NAN)
    }
}

/// A reading padded with zeros to the arm's 4 entries.
pub(crate) fn y4(z: &arekf_bench::estimator::Measurement) -> arekf_bench::State {
    let mut y = arekf_bench::State::zeros();
    y.as_mut_slice()[..z.y().len()].copy_from_slice(z.y());
    y
}

// ---- Running the binary ---------------------------------------------------------------------
//
// The one set of helpers that run `arekf-bench` and check what it printed: every test that
// runs the binary uses these, so "no panic", "bad input is exit 2 and one line" and "same
// files" are each written once.

/// The binary under test (examples that share this file have none: there it is the name on
/// PATH, unused).
#[allow(dead_code)]
pub(crate) const BIN: &str = match option_env!("CARGO_BIN_EXE_arekf-bench") {
    Some(bin) => bin,
    None => "arekf-bench",
};

/// Runs the binary with `args` to completion; fails the test if it panicked.
#[allow(dead_code)]
pub(crate) fn bench<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> Output {
    let out = Command::new(BIN).args(args).output().expect("the binary runs");
    for text in [&out.stdout, &out.stderr] {
        let text = String::from_utf8_lossy(text);
        assert!(!text.contains("panicked"), "{args:?} panicked:\n{text}");
    }
    out
}

/// Starts the binary with `args` (stdout discarded, stderr piped), for tests that signal it.
#[allow(dead_code)]
pub(crate) fn spawn<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Child {
    Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Runs and asserts exit 0; returns stdout.
#[allow(dead_code)]
pub(crate) fn ok<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let out = bench(args);
    assert!(out.status.success(), "{args:?} failed: {}", stderr(&out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs; returns (exit code, stdout, stderr).
#[allow(dead_code)]
pub(crate) fn code<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> (Option<i32>, String, String) {
    let out = bench(args);
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into_owned(), stderr(&out))
}

/// A run's stderr as text.
#[allow(dead_code)]
pub(crate) fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs and asserts bad input: exit status 2 and one stderr line, starting `error:`, that
/// holds every needle; returns that line.
#[allow(dead_code)]
pub(crate) fn expect_bad_input<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(
    args: &[S],
    needles: &[&str],
) -> String {
    let (c, _, err) = code(args);
    assert_eq!(c, Some(2), "{args:?}: expected exit 2, got {c:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: expected one stderr line, got:\n{err}");
    assert!(err.starts_with("error:"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} does not name {n:?}");
    }
    err
}

/// A path as `&str` (the tests' temporary paths are UTF-8).
#[allow(dead_code)]
pub(crate) fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A file's text (panics naming the file).
#[allow(dead_code)]
pub(crate) fn read(p: impl AsRef<Path>) -> String {
    let p = p.as_ref();
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A file of the crate (`CARGO_MANIFEST_DIR`/`rel`) as a path string.
#[allow(dead_code)]
pub(crate) fn crate_file(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// Every file below `dir` (relative path → bytes), skipping `timing.csv` (wall time).
#[allow(dead_code)]
pub(crate) fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(dir: &Path, rel: &str, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).expect("readable folder").flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() { name.clone() } else { format!("{rel}/{name}") };
            if e.file_type().expect("file type").is_dir() {
                walk(&e.path(), &r, out);
            } else if name != "timing.csv" {
                out.insert(r, std::fs::read(e.path()).expect("readable file"));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, "", &mut out);
    out
}

/// The folders hold the same files, byte for byte (`timing.csv` aside).
#[allow(dead_code)]
pub(crate) fn assert_same(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>(), "same files");
    for (k, v) in &fa {
        assert!(v == &fb[k], "{k} differs between {} and {}", a.display(), b.display());
    }
}

// ---- The Panda: the n-joint tests' arm (n = 7) ---------------------------------------------
//
// The setup every test of the n-joint filters on the Panda shares (tests/estimator/joints.rs,
// joints_augmented.rs, joint_rules.rs, properties.rs, tests/plugin.rs): its model, start pose,
// nominal model, noise, a recorded run, and its filters built as a run builds them.

/// robosuite's start pose, the Panda's `home` keyframe (models/panda.xml writes these values in
/// shortest round-trip form).
#[allow(dead_code)]
pub(crate) const PANDA_HOME: [f64; 7] = {
    use std::f64::consts::PI;
    [0.0, PI / 16.0, 0.0, -PI / 2.0 - PI / 3.0, 0.0, PI - 0.2, PI / 4.0]
};

/// The shipped Panda (`arekf_bench::plant::PANDA_MODEL`), compiled.
#[allow(dead_code)]
pub(crate) fn panda_model() -> mujoco_rs::prelude::MjModel {
    mujoco_rs::prelude::MjModel::from_xml_string(arekf_bench::plant::PANDA_MODEL)
        .expect("the shipped Panda compiles")
}

/// The Panda as the filters' MuJoCo nominal model, stepped once per period `ts` with Euler.
#[allow(dead_code)]
pub(crate) fn panda_nominal(ts: f64) -> arekf_bench::plant::MujocoProcess {
    arekf_bench::plant::MujocoProcess::for_arm(panda_model(), ts, arekf_bench::plant::Integrator::Euler)
        .expect("the Panda is a nominal model")
}

/// The Panda's gravity torque at [`PANDA_HOME`] (`qfrc_bias` at zero velocity), N·m.
#[allow(dead_code)]
pub(crate) fn panda_gravity_at_home() -> [f64; 7] {
    let model = panda_model();
    let mut data = mujoco_rs::prelude::MjData::new(&model);
    data.qpos_mut().copy_from_slice(&PANDA_HOME);
    data.forward();
    std::array::from_fn(|j| data.qfrc_bias()[j])
}

/// Q and R of the Panda tests (diagonals, 2n = 14 entries): per period, rad² then (rad/s)².
#[allow(dead_code)]
pub(crate) fn panda_noise() -> ([f64; 14], [f64; 14]) {
    (
        std::array::from_fn(|i| if i < 7 { 1e-10 } else { 1e-6 }),
        std::array::from_fn(|i| if i < 7 { 1e-6 } else { 1e-4 }),
    )
}

/// The Panda's filter `name` as a run of `panda-nominal` builds it (the registry's n-joint
/// factory, `arekf_bench::testing::joints::joint_estimator`): with `tuning` (lines `key =
/// value`, empty for the defaults) as its `[estimator.<name>]` table, reading in `mode`, told
/// Q = diag(`q`) and R = diag(`r`) (14 entries each). It steps at [`PANDA_RUN_TS`]. The
/// scenario is resolved once per (name, tuning, mode) and thread.
#[allow(dead_code)]
#[allow(clippy::float_cmp)] // the scenario's period is the value its file writes
pub(crate) fn panda_filter(
    name: &str,
    tuning: &str,
    q: &[f64],
    r: &[f64],
    mode: arekf_bench::estimator::MeasureMode,
) -> Box<dyn Estimator> {
    use arekf_bench::scenario::{Scenario, ScenarioSource};
    use arekf_bench::testing::joints::{JointSetup, joint_estimator, joint_model};
    type Resolved = (Scenario, JointSetup);
    thread_local! {
        static RESOLVED: std::cell::RefCell<BTreeMap<String, std::rc::Rc<Resolved>>> =
            const { std::cell::RefCell::new(BTreeMap::new()) };
    }
    let key = format!("{name}\n{tuning}\n{mode:?}");
    let resolved = RESOLVED.with_borrow_mut(|cache| {
        cache
            .entry(key)
            .or_insert_with(|| {
                let mut src = ScenarioSource::load("panda-nominal").expect("panda-nominal loads");
                let measure = match mode {
                    arekf_bench::estimator::MeasureMode::Full => "full",
                    arekf_bench::estimator::MeasureMode::Position => "position",
                };
                src.set(&format!("sensor.measure=\"{measure}\"")).expect("a mode");
                for line in tuning.lines().filter(|l| !l.trim().is_empty()) {
                    src.set(&format!("estimator.{name}.{line}"))
                        .unwrap_or_else(|e| panic!("tuning of {name} `{line}`: {e}"));
                }
                let sc = src.resolve(&Registry::new()).expect("panda-nominal resolves");
                assert_eq!(sc.ts, PANDA_RUN_TS);
                let model = joint_model(&sc).expect("the Panda loads").expect("an arm of n joints");
                let setup = JointSetup::resolve(&sc, &model).expect("the Panda's setup");
                std::rc::Rc::new((sc, setup))
            })
            .clone()
    });
    let (sc, setup) = &*resolved;
    let mut setup = setup.clone();
    (setup.q_filter, setup.r_filter) = (q.to_vec(), r.to_vec());
    joint_estimator(name, sc, &setup).unwrap_or_else(|e| panic!("the Panda's `{name}` ({tuning}): {e}"))
}

/// The control period of `panda-nominal`, whose filters [`panda_filter`] builds, s.
#[allow(dead_code)]
pub(crate) const PANDA_RUN_TS: f64 = 0.004;
