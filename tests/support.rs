//! Helpers shared by the test modules.

use std::path::PathBuf;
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

/// The two-link arm's static types over the slice-typed [`Estimator`] trait, for tests that
/// drive a filter by hand at the default period Ts = 5 ms.
pub(crate) trait Arm2 {
    /// `reset` from static types.
    fn reset4(&mut self, x0: &arekf_bench::math::State, p0: &arekf_bench::math::Mat4);
    /// `predict` over Ts = 5 ms.
    fn predict4(&mut self, u: &arekf_bench::math::Vec2) -> Result<(), arekf_bench::estimator::FilterError>;
    /// The estimate as a static vector.
    fn x4(&self) -> arekf_bench::math::State;
    /// The covariance as a static matrix (panics for an estimator without one).
    fn p4(&self) -> arekf_bench::math::Mat4;
    /// The NIS of the last update (NaN without one).
    fn nis4(&self) -> f64;
}

/// The period the [`Arm2`] helpers predict over, s.
pub(crate) const TS: f64 = 0.005;

impl<T: arekf_bench::estimator::Estimator + ?Sized> Arm2 for T {
    fn reset4(&mut self, x0: &arekf_bench::math::State, p0: &arekf_bench::math::Mat4) {
        self.reset(x0.as_slice(), arekf_bench::estimator::view4(p0));
    }
    fn predict4(&mut self, u: &arekf_bench::math::Vec2) -> Result<(), arekf_bench::estimator::FilterError> {
        self.predict(u.as_slice(), TS)
    }
    fn x4(&self) -> arekf_bench::math::State {
        arekf_bench::estimator::state_of(self.estimate())
    }
    fn p4(&self) -> arekf_bench::math::Mat4 {
        arekf_bench::estimator::mat4_of(self.covariance().expect("the filter has a covariance"))
    }
    fn nis4(&self) -> f64 {
        self.diagnostics().nis().unwrap_or(f64::NAN)
    }
}

/// A reading padded with zeros to the arm's 4 entries.
pub(crate) fn y4(z: &arekf_bench::estimator::Measurement) -> arekf_bench::math::State {
    let mut y = arekf_bench::math::State::zeros();
    y.as_mut_slice()[..z.y().len()].copy_from_slice(z.y());
    y
}
