//! One predict + update (one control period) of each estimator, from the same state,
//! covariance and reading each iteration (the filter is copied in, so the state never
//! drifts): `cargo bench --bench estimators`.

use arekf_bench::estimator::{
    Arekf, ArekfConfig, ArekfVariant, Dekf, Dmekf, Ekf, Estimator, EstimatorConfig, Huber, Iae, Imm,
    MeasureMode, Measurement, Raw, SageHusa, Stf, SwitchTest, Ukf, Vbakf, Vbr, mat4_of, state_of, view4,
};
use arekf_bench::estimator::{
    DekfConfig, DmekfConfig, HuberConfig, IaeConfig, ImmConfig, SageHusaConfig, StfConfig, UkfConfig,
    VbakfConfig, VbrConfig,
};
use arekf_bench::{Mat4, State, Vec2};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn step<E: Estimator + Copy>(c: &mut Criterion, label: &str, filter: E, mode: MeasureMode) {
    let y = State::new(0.31, -0.39, 0.45, -0.1);
    step_from(c, label, filter, mode, &(Mat4::identity() * 1e-2), y);
}

/// `step` from covariance `p0` with reading `y` (its velocities dropped in position mode).
fn step_from<E: Estimator + Copy>(
    c: &mut Criterion,
    label: &str,
    mut filter: E,
    mode: MeasureMode,
    p0: &Mat4,
    mut y: State,
) {
    filter.reset(State::new(0.3, -0.4, 0.5, -0.2).as_slice(), view4(p0));
    let u = Vec2::new(6.0, 1.5);
    if mode == MeasureMode::Position {
        y[2] = 0.0;
        y[3] = 0.0;
    }
    let z = Measurement::new(mode, &y.as_slice()[..mode.dim()]);
    c.bench_function(label, |b| {
        b.iter(|| {
            let mut f = filter;
            f.predict(black_box(u.as_slice()), 0.005).unwrap();
            f.update(black_box(&z)).unwrap();
            black_box(state_of(f.estimate()))
        });
    });
}

fn bench(c: &mut Criterion) {
    let full = EstimatorConfig::default();
    let pos = EstimatorConfig { mode: MeasureMode::Position, ..full };
    // α = 1e12 forces the robust branch, so its cost is what is measured.
    let robust = |variant, test| ArekfConfig { variant, test, alpha: 1e12, ..ArekfConfig::default() };
    step(c, "ekf/full", Ekf::new(&full), MeasureMode::Full);
    step(c, "ekf/position", Ekf::new(&pos), MeasureMode::Position);
    step(
        c,
        "arekf-fading-trace/full (Table II)",
        Arekf::new(&full, &ArekfConfig::default()),
        MeasureMode::Full,
    );
    step(
        c,
        "arekf-fading-trace/full (robust branch)",
        Arekf::new(&full, &robust(ArekfVariant::Fading, SwitchTest::Trace)),
        MeasureMode::Full,
    );
    step(
        c,
        "arekf-hinf-trace/full (robust branch)",
        Arekf::new(&full, &robust(ArekfVariant::Hinf, SwitchTest::Trace)),
        MeasureMode::Full,
    );
    step(
        c,
        "arekf-fading-eig/full (Table II α)",
        Arekf::new(&full, &ArekfConfig { test: SwitchTest::Eig, ..ArekfConfig::default() }),
        MeasureMode::Full,
    );
    step(c, "ukf/full", Ukf::new(&full, &UkfConfig::default()), MeasureMode::Full);
    step(c, "ukf/position", Ukf::new(&pos, &UkfConfig::default()), MeasureMode::Position);
    // The bench reading is within c = 1.345 whitened σ of the prediction (and of the EKF
    // posterior) for R = 1e-1: one IRLS update, the EKF's cost plus the weights.
    step(c, "huber/full", Huber::new(&full, &HuberConfig::default()), MeasureMode::Full);
    step(c, "huber/position", Huber::new(&pos, &HuberConfig::default()), MeasureMode::Position);
    // A 1 rad outlier on q1 against P = R = 1e-3 I4: IRLS reweights and iterates.
    let tight = EstimatorConfig { r: State::repeat(1e-3), ..full };
    step_from(
        c,
        "huber/full (1 rad outlier, IRLS iterating)",
        Huber::new(&tight, &HuberConfig::default()),
        MeasureMode::Full,
        &(Mat4::identity() * 1e-3),
        State::new(1.31, -0.39, 0.45, -0.1),
    );
    step(c, "sagehusa/full", SageHusa::new(&full, &SageHusaConfig::default()), MeasureMode::Full);
    step(c, "sagehusa/position", SageHusa::new(&pos, &SageHusaConfig::default()), MeasureMode::Position);
    step(c, "raw/full", Raw::new(full.process.ts), MeasureMode::Full);
    // The estimators that answer model mismatch. The bench reading makes the STF fade
    // (λ > 1), so the rebuilt prior is in the measured cost.
    step(c, "stf/full", Stf::new(&full, &StfConfig::default()), MeasureMode::Full);
    step(c, "vbakf/full (10 VB iterations)", Vbakf::new(&full, &VbakfConfig::default()), MeasureMode::Full);
    step(c, "vbr/full (3 VB iterations)", Vbr::new(&full, &VbrConfig::default()), MeasureMode::Full);
    step(c, "imm/full (3 EKFs)", Imm::new(&full, &ImmConfig::default()), MeasureMode::Full);
    step(c, "dekf/full (6 states)", Dekf::new(&full, &DekfConfig::default()), MeasureMode::Full);
    step(c, "dmekf/full (7 states)", Dmekf::new(&full, &DmekfConfig::default()), MeasureMode::Full);
    // Before the window fills IAE is the EKF plus the window bookkeeping; the adaptation
    // (the window sum, R̂ and Q̂) runs once it is full: measured from a filled window.
    step(c, "iae/full (window not full)", Iae::new(&full, &IaeConfig::default()), MeasureMode::Full);
    let mut iae = Iae::new(&full, &IaeConfig::default());
    iae.reset(State::new(0.3, -0.4, 0.5, -0.2).as_slice(), view4(&(Mat4::identity() * 1e-2)));
    for _ in 0..60 {
        iae.predict(&[6.0, 1.5], 0.005).unwrap();
        let y = state_of(iae.estimate()) + State::new(0.01, -0.01, 0.02, 0.0);
        iae.update(&Measurement::new(MeasureMode::Full, y.as_slice())).unwrap();
    }
    let (p, y) =
        (mat4_of(iae.covariance().unwrap()), state_of(iae.estimate()) + State::new(0.01, -0.01, 0.02, 0.0));
    c.bench_function("iae/full (window of 50 full, adapting)", |b| {
        b.iter(|| {
            let mut f = iae;
            f.predict(black_box(&[6.0, 1.5]), 0.005).unwrap();
            f.update(black_box(&Measurement::new(MeasureMode::Full, y.as_slice()))).unwrap();
            black_box(state_of(f.estimate()))
        });
    });
    let _ = p;
}

criterion_group!(benches, bench);
criterion_main!(benches);
