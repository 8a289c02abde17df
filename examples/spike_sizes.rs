//! Spike of issue 21, item 1 (docs/architecture.md, "Sizes for n joints: the decision"): the
//! per-step cost, the allocations and the code size of a Kalman filter over the state of an
//! arm with n joints (N = 2n states, m = n or 2n readings), written two ways.
//!
//! - **Static** (candidate A): the crate's own const-generic core, `KalmanCore<N>`'s time
//!   update and `joseph_update::<N, M>`, with the innovation written for any M (the crate's
//!   reads a 4-vector), plus a UKF-style sigma-point time update over N states, chosen by a
//!   `match` on (N, M) at run start.
//! - **Dynamic** (candidate B): `DMatrix`/`DVector` with every workspace allocated by
//!   [`DynEkf::new`] and in-place steps: `gemv`, `quadform(_tr)_with_workspace` (gemv + ger),
//!   nalgebra's in-place triangular solves, and a hand-written in-place Cholesky (nalgebra's
//!   `Cholesky::new` allocates nothing but consumes its matrix, so a failure would drop the
//!   workspace). Not nalgebra's `gemm`: for dynamic sizes above 5 it calls
//!   `matrixmultiply::dgemm`, which allocates its packing buffer on every call (`alloc`
//!   shows it). A second dynamic variant writes the products as plain loops over the
//!   column-major slices instead of nalgebra's dynamic BLAS (`dynamic-slices-ekf`).
//!
//! The process model is linear and given (F = I + Ts A for a chain of n unit masses joined by
//! springs and dampers), so only the filter's own linear algebra is measured; MuJoCo's
//! stepping and finite differences are outside it (docs/architecture.md gives their sizes).
//!
//! ```text
//! cargo rustc --release --example spike_sizes -- --cfg 'spike_sizes="all"'
//! B=target/release/examples/spike_sizes
//! $B check                       # static and dynamic agree at every n, both measurement sizes
//! $B alloc                       # heap allocations per step, n = 1…7 (and nalgebra's gemm)
//! valgrind --tool=callgrind --toggle-collect='*static_ekf_step*' $B static-ekf 14 7 1000
//! valgrind --tool=callgrind --toggle-collect='*Estimator*step*' $B crate-ekf 4 1000
//! valgrind --tool=callgrind --toggle-collect='*dyn_ekf_step*' $B dynamic-ekf 14 7 1000
//! valgrind --tool=callgrind --toggle-collect='*dyn_slices_ekf_step*' $B dynamic-slices-ekf 14 7 1000
//! ```
//!
//! Which sizes the static filters are compiled for is a `--cfg`, for the compile-time and
//! binary-size comparison (`cargo rustc` passes it to this example only). The default is
//! today's N = 4 alone, so that the example costs the crate's own builds (`cargo test`
//! builds examples) almost nothing; `arm` adds the arm's N = 2n for n = 1…7, `all` also the
//! augmented 2n + 2 and 2n + 3, each with M = n and 2n (candidate A's sizes):
//!
//! ```text
//! cargo rustc --release --example spike_sizes                                 # N = 4 only
//! cargo rustc --release --example spike_sizes -- --cfg 'spike_sizes="arm"'   # N = 2n
//! cargo rustc --release --example spike_sizes -- --cfg 'spike_sizes="all"'   # and 2n + 2, 2n + 3
//! ```
//!
//! `check` and `static-*` at N ≠ 4 need the `arm` or `all` build.
#![allow(unsafe_code)] // the counting allocator is an `unsafe impl GlobalAlloc` forwarding to System
#![allow(unexpected_cfgs)] // `spike_sizes` is set by hand on the command line above

use arekf_bench::estimator::{
    FilterError, KalmanCore, all_finite, cholesky, innovation_cov, joseph_update, quadratic_form,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

/// The control period (s).
const TS: f64 = 0.005;

// ---------------------------------------------------------------------------------------
// The counting allocator (as tests/alloc.rs).

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded contract.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded contract.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Heap allocations made on this thread while `f` runs.
fn allocations_in<T>(f: impl FnOnce() -> T) -> (usize, T) {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    let out = f();
    COUNTING.with(|on| on.set(false));
    (COUNT.with(Cell::get), out)
}

// ---------------------------------------------------------------------------------------
// The problem: a chain of n unit masses, springs k = 20 N/m and dampers c = 0.5 N·s/m
// between neighbours and to the ground, explicit Euler over Ts; state (q, q̇).

/// F = I + Ts A for the chain, N = 2n.
fn chain_f(n: usize) -> DMatrix<f64> {
    let nn = 2 * n;
    let (k, c) = (20.0, 0.5);
    let mut a = DMatrix::<f64>::zeros(nn, nn);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        let neighbours = if i + 1 < n { 2.0 } else { 1.0 };
        a[(n + i, i)] = -k * neighbours;
        a[(n + i, n + i)] = -c * neighbours;
        if i + 1 < n {
            a[(n + i, i + 1)] = k;
            a[(n + i + 1, i)] = k;
            a[(n + i, n + i + 1)] = c;
            a[(n + i + 1, n + i)] = c;
        }
    }
    DMatrix::identity(nn, nn) + a * TS
}

/// One run's inputs: F, Q, R, the start, and `steps` readings of the first m entries of a
/// simulated truth with process and measurement noise (uniform, seeded).
struct Problem {
    m: usize,
    f: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    x0: DVector<f64>,
    p0: DMatrix<f64>,
    /// steps × m readings, row after row.
    ys: Vec<f64>,
}

impl Problem {
    fn new(nn: usize, m: usize, steps: usize) -> Self {
        // An augmented state (odd N or N > 2n) keeps its extra entries as random walks.
        let n = nn / 2;
        let mut f = DMatrix::<f64>::identity(nn, nn);
        f.view_mut((0, 0), (2 * n, 2 * n)).copy_from(&chain_f(n));
        let q = DMatrix::from_fn(nn, nn, |i, j| if i == j { 1e-6 * (1.0 + 0.1 * i as f64) } else { 0.0 });
        let r = DMatrix::from_fn(m, m, |i, j| if i == j { 1e-4 * (1.0 + 0.2 * i as f64) } else { 0.0 });
        let x0 = DVector::from_fn(nn, |i, _| 0.1 * (i as f64 + 1.0).sin());
        let p0 = DMatrix::from_fn(nn, nn, |i, j| if i == j { 1e-2 } else { 1e-4 / (1.0 + (i + j) as f64) });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let mut truth = DVector::from_fn(nn, |i, _| 0.3 * (i as f64).cos());
        let mut ys = Vec::with_capacity(steps * m);
        for _ in 0..steps {
            truth = &f * &truth + DVector::from_fn(nn, |_, _| rng.random_range(-1e-3..1e-3));
            ys.extend((0..m).map(|i| truth[i] + rng.random_range(-1e-2..1e-2)));
        }
        Self { m, f, q, r, x0, p0, ys }
    }
}

// ---------------------------------------------------------------------------------------
// Candidate A: static sizes, the crate's core.

/// The spike's process model: F is given (a linear chain), so the core is only asked for its
/// period Ts; `propagate_n` is never called (the spike passes x⁻ = F x̂ and F itself).
#[derive(Debug, Clone, Copy)]
struct Given;

impl<const N: usize> arekf_bench::estimator::Propagate<N> for Given {
    fn propagate_n(
        &self,
        _x: &SVector<f64, N>,
        _u: &[f64],
        _h: f64,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        (SVector::repeat(f64::NAN), SMatrix::repeat(f64::NAN))
    }

    fn ts(&self) -> f64 {
        TS
    }
}

/// One EKF period on the crate's core: x⁻ = F x̂, P⁻ = F P Fᵀ + Q (symmetrized, checked,
/// factored: `KalmanCore::time_update`), then the innovation of `y` (the first M entries),
/// its factor and NIS, and the Joseph update (`joseph_update`). Returns the NIS.
#[inline(never)]
fn static_ekf_step<const N: usize, const M: usize>(
    core: &mut KalmanCore<N, Given>,
    f: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    y: &[f64],
) -> Result<f64, FilterError> {
    let xp = f * core.x();
    core.time_update(xp, f, TS)?;
    static_update::<N, M>(core, r, y)
}

/// The measurement update of the crate's core for any M (its `innovation` reads a 4-vector).
#[inline(always)]
fn static_update<const N: usize, const M: usize>(
    core: &mut KalmanCore<N, Given>,
    r: &SMatrix<f64, M, M>,
    y: &[f64],
) -> Result<f64, FilterError> {
    let y = SVector::<f64, M>::from_column_slice(y);
    let nu = y - core.x().fixed_rows::<M>(0);
    if !all_finite(&nu) {
        return Err(FilterError::NonFinite);
    }
    let py = innovation_cov::<N, M, _>(core.p(), r);
    let chol = cholesky(py).ok_or(FilterError::InnovationNotPositiveDefinite)?;
    let nis = quadratic_form(chol.l_dirty(), &nu);
    if !nis.is_finite() {
        return Err(FilterError::NonFinite);
    }
    let (x, p, factor) = joseph_update::<N, M, _>(core.x(), core.p(), r, &nu, &chol)?;
    core.set(x, p, factor);
    Ok(nis)
}

/// One UKF-style period: the scaled sigma-point time update about the central image, as
/// src/estimator/ukf.rs writes it for N = 4 (2N + 1 images of a mildly nonlinear map), then
/// the same measurement update.
#[inline(never)]
fn static_ukf_step<const N: usize, const M: usize>(
    core: &mut KalmanCore<N, Given>,
    f: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    y: &[f64],
) -> Result<f64, FilterError> {
    let (alpha, beta) = (1e-3, 2.0);
    let s2 = alpha * alpha * N as f64;
    let factor = match core.factor() {
        Some(l) => *l,
        None => cholesky(*core.p()).ok_or(FilterError::CovarianceNotPositiveDefinite)?,
    };
    let map = |x: &SVector<f64, N>| {
        let mut out = f * x;
        out[0] += 1e-3 * x[0].sin();
        out
    };
    let (s, l) = (s2.sqrt(), factor.l());
    let x = *core.x();
    let y0 = map(&x);
    let mut sum_d = SVector::<f64, N>::zeros();
    let mut sum_dd = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let step = l.column(j) * s;
        for chi in [x + step, x - step] {
            let d = map(&chi) - y0;
            sum_d += d;
            sum_dd += d * d.transpose();
        }
    }
    let w = 1.0 / (2.0 * s2);
    let delta = sum_d * w;
    let pp = sum_dd * w + delta * delta.transpose() * (beta - alpha * alpha) + core.process_noise(TS);
    core.set_prior(y0 + delta, &pp)?;
    static_update::<N, M>(core, r, y)
}

/// Which static filter a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StaticKind {
    Ekf,
    Ukf,
}

/// Runs `steps` periods of the static filter of size (N, M) on `prob`; returns the final
/// x̂ and P (as dynamic matrices, for the comparison) and the sum of the NIS.
fn run_static<const N: usize, const M: usize>(
    kind: StaticKind,
    prob: &Problem,
    steps: usize,
) -> Result<(DVector<f64>, DMatrix<f64>, f64), FilterError> {
    let f = SMatrix::<f64, N, N>::from_column_slice(prob.f.as_slice());
    let r = SMatrix::<f64, M, M>::from_column_slice(prob.r.as_slice());
    let q = SMatrix::<f64, N, N>::from_column_slice(prob.q.as_slice());
    let mut core = KalmanCore::<N, Given>::new(Given, q, SVector::zeros());
    core.reset(
        &SVector::from_column_slice(prob.x0.as_slice()),
        &SMatrix::from_column_slice(prob.p0.as_slice()),
    );
    let mut nis = 0.0;
    for y in prob.ys.chunks_exact(M).take(steps) {
        nis += match kind {
            StaticKind::Ekf => static_ekf_step::<N, M>(black_box(&mut core), &f, &r, y)?,
            StaticKind::Ukf => static_ukf_step::<N, M>(black_box(&mut core), &f, &r, y)?,
        };
    }
    Ok((
        DVector::from_column_slice(core.x().as_slice()),
        DMatrix::from_column_slice(N, N, core.p().as_slice()),
        nis,
    ))
}

/// The result of a static run of size (n_state, m), if that size is compiled in.
type StaticRun = Option<Result<(DVector<f64>, DMatrix<f64>, f64), FilterError>>;

/// Dispatch at run start over the compiled-in sizes: `(N, M) => run_static::<N, M>`.
macro_rules! dispatch {
    ($kind:expr, $prob:expr, $steps:expr; $(($n:literal, $m:literal)),* $(,)?) => {
        match ($prob.f.nrows(), $prob.m) {
            $(($n, $m) => Some(run_static::<$n, $m>($kind, $prob, $steps)),)*
            _ => None,
        }
    };
}

/// Candidate A's sizes: today's only (N = 4, M = 2 and 4), the default.
#[cfg(not(any(spike_sizes = "arm", spike_sizes = "all")))]
fn static_run(kind: StaticKind, prob: &Problem, steps: usize) -> StaticRun {
    dispatch!(kind, prob, steps; (4, 2), (4, 4))
}

/// Candidate A's sizes: the arm's N = 2n for n = 1…7, M = n and 2n.
#[cfg(spike_sizes = "arm")]
fn static_run(kind: StaticKind, prob: &Problem, steps: usize) -> StaticRun {
    dispatch!(kind, prob, steps;
        (2, 1), (2, 2), (4, 2), (4, 4), (6, 3), (6, 6), (8, 4), (8, 8),
        (10, 5), (10, 10), (12, 6), (12, 12), (14, 7), (14, 14))
}

/// Candidate A's sizes: the arm's N = 2n and the augmented 2n + 2 and 2n + 3, n = 1…7,
/// M = n and 2n (41 instantiations of each filter: (4, 2) is both an arm's and an augmented size).
#[cfg(spike_sizes = "all")]
fn static_run(kind: StaticKind, prob: &Problem, steps: usize) -> StaticRun {
    dispatch!(kind, prob, steps;
        (2, 1), (2, 2), (4, 2), (4, 4), (6, 3), (6, 6), (8, 4), (8, 8),
        (10, 5), (10, 10), (12, 6), (12, 12), (14, 7), (14, 14),
        (4, 1), (6, 2), (6, 4), (8, 3), (8, 6), (10, 4), (10, 8),
        (12, 5), (12, 10), (14, 6), (14, 12), (16, 7), (16, 14),
        (5, 1), (5, 2), (7, 2), (7, 4), (9, 3), (9, 6), (11, 4), (11, 8),
        (13, 5), (13, 10), (15, 6), (15, 12), (17, 7), (17, 14))
}

// ---------------------------------------------------------------------------------------
// Candidate B: dynamic sizes, workspaces allocated once.

/// An EKF over N states and M readings on heap storage allocated by [`DynEkf::new`] (what
/// `reset` would do): the step allocates nothing.
#[derive(Debug)]
struct DynEkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    /// Workspaces: the next x̂, the next P, P's factor, P_y's factor, Kᵀ, I − K H, ν, and
    /// vectors of N and M entries for the quadratic forms.
    xn: DVector<f64>,
    pn: DMatrix<f64>,
    fac: DMatrix<f64>,
    py: DMatrix<f64>,
    kt: DMatrix<f64>,
    ikh: DMatrix<f64>,
    nu: DVector<f64>,
    wn: DVector<f64>,
    wm: DVector<f64>,
    /// For the slice kernels: an N×N product and K R (N×M).
    tmp: DMatrix<f64>,
    kr: DMatrix<f64>,
}

/// Whether every entry is finite.
fn finite(a: &[f64]) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// (A + Aᵀ)/2 in place (the same bits as the crate's `symmetrize`).
fn symmetrize_in_place(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    let s = a.as_mut_slice();
    for j in 0..n {
        for i in j + 1..n {
            let v = (s[i + j * n] + s[j + i * n]) * 0.5;
            s[i + j * n] = v;
            s[j + i * n] = v;
        }
    }
}

/// The Cholesky factor L of a symmetric positive-definite `a`, written over its lower
/// triangle in place (the upper triangle is left as it was), column by column as nalgebra's
/// `Cholesky::new` computes it; false when `a` is not positive definite (or holds a NaN).
fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    let s = a.as_mut_slice();
    for j in 0..n {
        let (left, right) = s.split_at_mut(j * n);
        let col_j = &mut right[j..n];
        for k in 0..j {
            let col_k = &left[k * n + j..k * n + n];
            let factor = -col_k[0];
            for (cj, ck) in col_j.iter_mut().zip(col_k) {
                *cj += factor * ck;
            }
        }
        let diag = col_j[0];
        if diag == 0.0 || diag.is_nan() || diag < 0.0 {
            return false;
        }
        let denom = diag.sqrt();
        col_j[0] = denom;
        for v in &mut col_j[1..] {
            *v /= denom;
        }
    }
    true
}

impl DynEkf {
    /// Every matrix and workspace of an N-state, M-reading filter, started at (x0, P0).
    fn new(q: &DMatrix<f64>, r: &DMatrix<f64>, x0: &DVector<f64>, p0: &DMatrix<f64>) -> Self {
        let (n, m) = (q.nrows(), r.nrows());
        let mut p = p0.clone();
        symmetrize_in_place(&mut p);
        Self {
            x: x0.clone(),
            p,
            q: q.clone(),
            r: r.clone(),
            xn: DVector::zeros(n),
            pn: DMatrix::zeros(n, n),
            fac: DMatrix::zeros(n, n),
            py: DMatrix::zeros(m, m),
            kt: DMatrix::zeros(m, n),
            ikh: DMatrix::zeros(n, n),
            nu: DVector::zeros(m),
            wn: DVector::zeros(n),
            wm: DVector::zeros(m),
            tmp: DMatrix::zeros(n, n),
            kr: DMatrix::zeros(n, m),
        }
    }

    /// Symmetrizes `pn`, checks `xn` and `pn`, factors `pn` into `fac` and takes them over.
    #[inline(always)]
    fn take_over(&mut self) -> Result<(), FilterError> {
        symmetrize_in_place(&mut self.pn);
        if !finite(self.xn.as_slice()) || !finite(self.pn.as_slice()) {
            return Err(FilterError::NonFinite);
        }
        self.fac.copy_from(&self.pn);
        if !cholesky_in_place(&mut self.fac) {
            return Err(FilterError::CovarianceNotPositiveDefinite);
        }
        std::mem::swap(&mut self.x, &mut self.xn);
        std::mem::swap(&mut self.p, &mut self.pn);
        Ok(())
    }
}

/// One EKF period in place: the same steps as [`static_ekf_step`]. Returns the NIS.
#[inline(never)]
fn dyn_ekf_step(e: &mut DynEkf, f: &DMatrix<f64>, y: &[f64]) -> Result<f64, FilterError> {
    let (n, m) = (e.x.len(), e.nu.len());
    // Time update: x⁻ = F x̂, P⁻ = F P Fᵀ + Q.
    e.xn.gemv(1.0, f, &e.x, 0.0);
    e.pn.copy_from(&e.q);
    e.pn.quadform_tr_with_workspace(&mut e.wn, 1.0, f, &e.p, 1.0);
    e.take_over()?;
    // Innovation ν = y − H x⁻, P_y = H P⁻ Hᵀ + R factored, NIS = |L⁻¹ ν|².
    for (i, v) in e.nu.iter_mut().enumerate() {
        *v = y[i] - e.x[i];
    }
    if !finite(e.nu.as_slice()) {
        return Err(FilterError::NonFinite);
    }
    e.py.copy_from(&e.p.view((0, 0), (m, m)));
    e.py += &e.r;
    if !cholesky_in_place(&mut e.py) {
        return Err(FilterError::InnovationNotPositiveDefinite);
    }
    e.wm.copy_from(&e.nu);
    let nis = if e.py.solve_lower_triangular_mut(&mut e.wm) { e.wm.norm_squared() } else { f64::NAN };
    if !nis.is_finite() {
        return Err(FilterError::NonFinite);
    }
    // Joseph update: Kᵀ = P_y⁻¹ H P⁻, x̂ = x⁻ + K ν, P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ.
    e.kt.copy_from(&e.p.view((0, 0), (m, n)));
    e.py.solve_lower_triangular_mut(&mut e.kt);
    e.py.tr_solve_lower_triangular_mut(&mut e.kt);
    e.xn.copy_from(&e.x);
    e.xn.gemv_tr(1.0, &e.kt, &e.nu, 1.0);
    e.ikh.fill_with_identity();
    for j in 0..m {
        for i in 0..n {
            e.ikh[(i, j)] -= e.kt[(j, i)];
        }
    }
    e.pn.quadform_tr_with_workspace(&mut e.wn, 1.0, &e.ikh, &e.p, 0.0);
    e.pn.quadform_with_workspace(&mut e.wm, 1.0, &e.r, &e.kt, 1.0);
    e.take_over()?;
    Ok(nis)
}

// Slice kernels on column-major storage (what candidate B would write once instead of
// nalgebra's generic dynamic BLAS, whose per-call overhead dominates at N = 4).

/// C = A B + β C for column-major A (r×k), B (k×c), C (r×c); β is 0 or 1.
#[inline(always)]
fn mul_into(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize, beta_one: bool) {
    let cols = c.len() / r;
    for j in 0..cols {
        let cj = &mut c[j * r..(j + 1) * r];
        if !beta_one {
            cj.fill(0.0);
        }
        for l in 0..k {
            let blj = b[l + j * k];
            for (ci, ai) in cj.iter_mut().zip(&a[l * r..(l + 1) * r]) {
                *ci += ai * blj;
            }
        }
    }
}

/// C += A Bᵀ for column-major A (r×k), B (c×k), C (r×c).
#[inline(always)]
fn mul_bt_add(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize) {
    let cols = c.len() / r;
    for j in 0..cols {
        let cj = &mut c[j * r..(j + 1) * r];
        for l in 0..k {
            let bjl = b[j + l * cols];
            for (ci, ai) in cj.iter_mut().zip(&a[l * r..(l + 1) * r]) {
                *ci += ai * bjl;
            }
        }
    }
}

/// Solves L Lᵀ X = B in place for B (m×c, column-major), L the lower triangle of `l` (m×m).
#[inline(always)]
fn chol_solve_in_place(l: &[f64], b: &mut [f64], m: usize) {
    for col in b.chunks_exact_mut(m) {
        for i in 0..m {
            let v = col[i] / l[i + i * m];
            col[i] = v;
            for (cr, lr) in col[i + 1..].iter_mut().zip(&l[i * m + i + 1..(i + 1) * m]) {
                *cr -= lr * v;
            }
        }
        for i in (0..m).rev() {
            let s: f64 = col[i + 1..].iter().zip(&l[i * m + i + 1..(i + 1) * m]).map(|(c, l)| c * l).sum();
            col[i] = (col[i] - s) / l[i + i * m];
        }
    }
}

/// |L⁻¹ v|² in place over `v` (L the lower triangle of `l`, m×m).
#[inline(always)]
fn lower_solve_norm(l: &[f64], v: &mut [f64], m: usize) -> f64 {
    for i in 0..m {
        let x = v[i] / l[i + i * m];
        v[i] = x;
        for (vr, lr) in v[i + 1..].iter_mut().zip(&l[i * m + i + 1..(i + 1) * m]) {
            *vr -= lr * x;
        }
    }
    v.iter().map(|x| x * x).sum()
}

/// [`dyn_ekf_step`] on the slice kernels above instead of nalgebra's dynamic BLAS: the same
/// products in the static code's order ((F P) Fᵀ, ((I − K H) Ξ)(I − K H)ᵀ, (K R) Kᵀ).
#[inline(never)]
fn dyn_slices_ekf_step(e: &mut DynEkf, f: &DMatrix<f64>, y: &[f64]) -> Result<f64, FilterError> {
    let (n, m) = (e.x.len(), e.nu.len());
    mul_into(e.xn.as_mut_slice(), f.as_slice(), e.x.as_slice(), n, n, false);
    mul_into(e.tmp.as_mut_slice(), f.as_slice(), e.p.as_slice(), n, n, false);
    e.pn.copy_from(&e.q);
    mul_bt_add(e.pn.as_mut_slice(), e.tmp.as_slice(), f.as_slice(), n, n);
    e.take_over()?;
    for (i, v) in e.nu.iter_mut().enumerate() {
        *v = y[i] - e.x[i];
    }
    if !finite(e.nu.as_slice()) {
        return Err(FilterError::NonFinite);
    }
    for j in 0..m {
        for i in 0..m {
            e.py[(i, j)] = e.p[(i, j)] + e.r[(i, j)];
        }
    }
    if !cholesky_in_place(&mut e.py) {
        return Err(FilterError::InnovationNotPositiveDefinite);
    }
    e.wm.copy_from(&e.nu);
    let nis = lower_solve_norm(e.py.as_slice(), e.wm.as_mut_slice(), m);
    if !nis.is_finite() {
        return Err(FilterError::NonFinite);
    }
    e.kt.copy_from(&e.p.view((0, 0), (m, n)));
    chol_solve_in_place(e.py.as_slice(), e.kt.as_mut_slice(), m);
    e.xn.copy_from(&e.x);
    for j in 0..n {
        let kcol = &e.kt.as_slice()[j * m..(j + 1) * m];
        e.xn[j] += kcol.iter().zip(e.nu.iter()).map(|(k, v)| k * v).sum::<f64>();
    }
    e.ikh.fill_with_identity();
    for j in 0..m {
        for i in 0..n {
            e.ikh[(i, j)] -= e.kt[(j, i)];
        }
    }
    mul_into(e.tmp.as_mut_slice(), e.ikh.as_slice(), e.p.as_slice(), n, n, false);
    e.pn.fill(0.0);
    mul_bt_add(e.pn.as_mut_slice(), e.tmp.as_slice(), e.ikh.as_slice(), n, n);
    // K R (N×M) = Kᵀᵀ R, then += (K R) Kᵀ with Kᵀ stored: (K R) · Kᵀ is a plain product.
    for j in 0..m {
        for i in 0..n {
            e.kr[(i, j)] = (0..m).map(|l| e.kt[(l, i)] * e.r[(l, j)]).sum();
        }
    }
    mul_into(e.pn.as_mut_slice(), e.kr.as_slice(), e.kt.as_slice(), n, m, true);
    e.take_over()?;
    Ok(nis)
}

/// Runs `steps` periods of a dynamic EKF (on nalgebra's BLAS, or with `slices` on the slice
/// kernels) on `prob`; returns the final x̂, P and the NIS sum.
fn run_dynamic(
    prob: &Problem,
    steps: usize,
    slices: bool,
) -> Result<(DVector<f64>, DMatrix<f64>, f64), FilterError> {
    let mut e = DynEkf::new(&prob.q, &prob.r, &prob.x0, &prob.p0);
    let mut nis = 0.0;
    for y in prob.ys.chunks_exact(prob.m).take(steps) {
        nis += if slices {
            dyn_slices_ekf_step(black_box(&mut e), &prob.f, y)?
        } else {
            dyn_ekf_step(black_box(&mut e), &prob.f, y)?
        };
    }
    Ok((e.x, e.p, nis))
}

// ---------------------------------------------------------------------------------------
// Commands.

fn usage() -> ! {
    eprintln!(
        "usage: spike_sizes check | alloc | crate-ekf (2|4) STEPS | (static-ekf|static-ukf|dynamic-ekf|dynamic-slices-ekf) N M STEPS\n\
         (N states, M readings: N = 2n, 2n + 2 or 2n + 3 and M = n or 2n, n = 1…7)"
    );
    std::process::exit(2)
}

/// `check`: static and both dynamic EKFs agree at every arm size (the largest relative difference
/// of x̂ and P after 400 periods), and the dynamic Cholesky equals nalgebra's bit for bit.
fn check() {
    println!(
        "{:>3} {:>3} {:>6} {:>12} {:>12} {:>14}",
        "N", "M", "dyn", "max |dx|/|x|", "max |dP|/|P|", "NIS sum"
    );
    let mut worst: f64 = 0.0;
    for n in 1..=7 {
        for m in [n, 2 * n] {
            let prob = Problem::new(2 * n, m, 400);
            let Some(st) = static_run(StaticKind::Ekf, &prob, 400) else {
                println!("{:>3} {:>3} (size not compiled in)", 2 * n, m);
                continue;
            };
            let (xs, ps, nis_s) = st.expect("static EKF failed");
            for slices in [false, true] {
                let (xd, pd, nis_d) = run_dynamic(&prob, 400, slices).expect("dynamic EKF failed");
                let dx = (&xs - &xd).amax() / xs.amax();
                let dp = (&ps - &pd).amax() / ps.amax();
                worst = worst.max(dx).max(dp).max((nis_s - nis_d).abs() / nis_s);
                let which = if slices { "slices" } else { "blas" };
                println!("{:>3} {:>3} {:>6} {:>12.2e} {:>12.2e} {:>14.6}", 2 * n, m, which, dx, dp, nis_s);
            }
        }
    }
    for nn in [4, 14, 17] {
        let prob = Problem::new(nn, nn / 2, 1);
        let mut mine = prob.p0.clone();
        symmetrize_in_place(&mut mine);
        let theirs = nalgebra::Cholesky::new(mine.clone()).expect("P0 is positive definite").unpack();
        assert!(cholesky_in_place(&mut mine));
        let lower = DMatrix::from_fn(nn, nn, |i, j| if i >= j { mine[(i, j)] } else { 0.0 });
        assert!(lower == theirs, "in-place Cholesky differs from nalgebra's at N = {nn}");
    }
    println!("in-place Cholesky equals nalgebra's bit for bit at N = 4, 14, 17");
    println!("largest relative difference static vs dynamic: {worst:.2e}");
    if worst > 1e-10 {
        eprintln!("spike_sizes: static and dynamic EKF disagree ({worst:.2e})");
        std::process::exit(1);
    }
}

/// `alloc`: heap allocations in 200 periods of the dynamic EKF at n = 1…7 (both M; the
/// static filters live on the stack); then nalgebra's `gemm` at 4×4 and 14×14.
fn alloc() {
    let mut bad = false;
    println!("{:>3} {:>3} {:>16} {:>16}", "N", "M", "allocs (blas)", "allocs (slices)");
    for n in 1..=7 {
        for m in [n, 2 * n] {
            let prob = Problem::new(2 * n, m, 200);
            let mut e = DynEkf::new(&prob.q, &prob.r, &prob.x0, &prob.p0);
            let (blas, ok) = allocations_in(|| {
                prob.ys.chunks_exact(m).all(|y| dyn_ekf_step(black_box(&mut e), &prob.f, y).is_ok())
            });
            assert!(ok, "dynamic EKF failed at N = {}", 2 * n);
            let mut e = DynEkf::new(&prob.q, &prob.r, &prob.x0, &prob.p0);
            let (slices, ok) = allocations_in(|| {
                prob.ys.chunks_exact(m).all(|y| dyn_slices_ekf_step(black_box(&mut e), &prob.f, y).is_ok())
            });
            assert!(ok, "dynamic EKF (slices) failed at N = {}", 2 * n);
            println!("{:>3} {:>3} {:>16} {:>16}", 2 * n, m, blas, slices);
            bad |= blas != 0 || slices != 0;
        }
    }
    for k in [4, 14] {
        let a = DMatrix::<f64>::identity(k, k);
        let mut c = DMatrix::<f64>::zeros(k, k);
        let (allocs, ()) = allocations_in(|| c.gemm(1.0, &a, &a, 0.0));
        println!("nalgebra DMatrix::gemm {k}x{k}: {allocs} allocation(s) per call");
    }
    if bad {
        eprintln!("spike_sizes: the dynamic EKF allocated per step");
        std::process::exit(1);
    }
}

/// `crate-ekf M STEPS`: the crate's own two-link EKF (analytic model, explicit Euler, its
/// Jacobian) through `Estimator::step`, full (M = 4) or position (M = 2) readings: the
/// reference the static N = 4 spike's linear algebra is part of.
fn crate_ekf(m: usize, steps: usize) {
    use arekf_bench::estimator::{Ekf, Estimator, EstimatorConfig, MeasureMode, Measurement};
    let mode = if m == 4 { MeasureMode::Full } else { MeasureMode::Position };
    let mut f = Ekf::new(&EstimatorConfig { mode, ..EstimatorConfig::default() });
    let p0 = DMatrix::<f64>::identity(4, 4) * 1e-2;
    f.reset(&[0.1, -0.2, 0.3, 0.0], p0.as_view());
    for k in 0..steps {
        let t = k as f64 * TS;
        let e = f.estimate();
        let y = [e[0] + 0.01 * t.cos(), e[1] - 0.02, e[2] + 0.05 * t.sin(), e[3] + 0.1];
        let z = Measurement::new(mode, &y[..mode.dim()]);
        if let Err(err) = black_box(&mut f).step(&[5.0 + t.sin(), 1.0], TS, Some(&z)) {
            eprintln!("spike_sizes: {err}");
            std::process::exit(1)
        }
    }
    println!("crate-ekf M={m} steps={steps}: x[0] = {:.6}", f.estimate()[0]);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["check"] => check(),
        ["alloc"] => alloc(),
        ["crate-ekf", m @ ("2" | "4"), steps] => {
            crate_ekf(m.parse().unwrap_or_else(|_| usage()), steps.parse().unwrap_or_else(|_| usage()))
        }
        [kind @ ("static-ekf" | "static-ukf" | "dynamic-ekf" | "dynamic-slices-ekf"), n, m, steps] => {
            let parse = |s: &str| s.parse::<usize>().unwrap_or_else(|_| usage());
            let (n, m, steps) = (parse(n), parse(m), parse(steps));
            if n == 0 || m == 0 || m > n || steps == 0 {
                usage();
            }
            let prob = Problem::new(n, m, steps);
            let out = match *kind {
                "dynamic-ekf" => run_dynamic(&prob, steps, false),
                "dynamic-slices-ekf" => run_dynamic(&prob, steps, true),
                k => {
                    let which = if k == "static-ekf" { StaticKind::Ekf } else { StaticKind::Ukf };
                    static_run(which, &prob, steps).unwrap_or_else(|| {
                        eprintln!("spike_sizes: size ({n}, {m}) is not compiled in");
                        std::process::exit(2)
                    })
                }
            };
            match out {
                Ok((x, _, nis)) => {
                    println!("{kind} N={n} M={m} steps={steps}: x[0] = {:.6}, NIS sum = {nis:.3}", x[0])
                }
                Err(e) => {
                    eprintln!("spike_sizes: {e}");
                    std::process::exit(1)
                }
            }
        }
        _ => usage(),
    }
}
