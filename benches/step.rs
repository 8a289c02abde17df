//! The rest of the per-step path beside the estimator: the controller of eq. (26), the
//! metrics accumulator (with its NEES Cholesky solve), the sensor read and the disturbance:
//! `cargo bench --bench step`.

use arekf_bench::ArmParams;
use arekf_bench::estimator::Branch;
use arekf_bench::scenario::ControllerConfig;
use arekf_bench::scenario::ReferenceConfig;
use arekf_bench::scenario::{DisturbanceConfig, DisturbanceKind, SensorConfig};
use arekf_bench::testing::metrics::MetricsAccumulator;
use arekf_bench::testing::sensor::{Disturbance, Sensor};
use arekf_bench::{Mat4, State, Vec2};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = ArmParams::table_i();
    let ctrl = ControllerConfig::default();
    let reference = ReferenceConfig::default();
    let x = State::new(0.3, -0.4, 0.5, -0.2);
    c.bench_function("controller/reference_and_eq26", |b| {
        let mut t = 0.0;
        b.iter(|| {
            t += 0.005;
            let r = reference.sample(black_box(t));
            black_box(ctrl.control(&model, black_box(&x), &r))
        });
    });
    let xhat = x + State::repeat(0.01);
    let p = Mat4::identity() * 1e-3;
    // The loop hands the accumulator the NEES the filter computed from its own factor.
    let nees = p.cholesky().map_or(f64::NAN, |f| (xhat - x).dot(&f.solve(&(xhat - x))));
    c.bench_function("metrics/accumulate_step", |b| {
        let mut acc = MetricsAccumulator::default();
        b.iter(|| {
            acc.add(
                black_box(&x),
                black_box(&xhat),
                Some(black_box(nees)),
                Some(1.0),
                Branch::Ekf,
                &Vec2::new(0.01, -0.02),
                true,
                &Vec2::new(5.0, 1.0),
            );
        });
        black_box(acc.finish(None));
    });
    c.bench_function("sensor/read_full", |b| {
        let mut s = Sensor::new(SensorConfig::default(), State::repeat(1e-3), 1);
        b.iter(|| black_box(s.read(black_box(&x))));
    });
    c.bench_function("disturbance/random_at", |b| {
        let d =
            Disturbance::new(DisturbanceConfig { kind: DisturbanceKind::Random, ..Default::default() }, 1);
        let mut t = 0.0;
        b.iter(|| {
            t += 0.005;
            black_box(d.at(black_box(t)))
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
