//! Aggregation of very many seeds and cells: `aggregate()` over 80 000 and 200 000 seeds × 2
//! estimators in one cell, and what `sweep` does per finished cell (aggregate that cell
//! alone) over 4 000 cells × 2 estimators × 10 seeds: `cargo bench --bench aggregate`.

#[path = "../tests/records.rs"]
mod records;

use arekf_bench::testing::aggregate::{RunRecord, aggregate, aggregate_cell};
use criterion::{Criterion, criterion_group, criterion_main};
use records::run;
use std::hint::black_box;

/// Synthetic records: `seeds` seeds × two estimators in one cell, in job order.
fn many_seeds(seeds: u64) -> Vec<RunRecord> {
    let mut records = Vec::with_capacity(2 * seeds as usize);
    for seed in 0..seeds {
        let x = (seed % 97) as f64 / 97.0;
        records.push(run(0, "ekf", seed, 0.3 + x, seed % 13 == 0));
        records.push(run(0, "arekf", seed, 0.1 + 0.5 * x, seed % 29 == 0));
    }
    records
}

fn bench(c: &mut Criterion) {
    let estimators = ["ekf".to_string(), "arekf".to_string()];
    let mut group = c.benchmark_group("aggregate");
    group.sample_size(10);
    for seeds in [80_000, 200_000] {
        let records = many_seeds(seeds);
        group.bench_function(format!("{seeds} seeds x 2 estimators"), |b| {
            b.iter(|| aggregate(black_box(&records), 1, &estimators));
        });
    }
    let (cells, seeds) = (4_000usize, 10u64);
    let bufs: Vec<Vec<RunRecord>> = (0..cells)
        .map(|cell| {
            (0..seeds)
                .flat_map(|s| estimators.iter().map(move |e| run(cell, e, s, 0.2 + s as f64 * 0.01, false)))
                .collect()
        })
        .collect();
    group.bench_function(format!("sweep: {cells} cells x 2 estimators x {seeds} seeds, per cell"), |b| {
        b.iter(|| {
            let mut total = 0;
            for (cell, buf) in bufs.iter().enumerate() {
                let (r, p) = aggregate_cell(black_box(buf), cell, &estimators);
                total += r.len() + p.len();
            }
            total
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
