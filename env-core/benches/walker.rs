//! Criterion benchmarks of the walker: wall time to advance 0.1 s of the default gait from a
//! state at 5 s (steady walking), per integration scheme. Real-time factor = 0.1 s / time.
//!
//! `cargo bench -p env-core --bench walker`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use env_core::{Model, SimOptions, Walker};

fn warmed(options: SimOptions) -> Walker {
    let mut w = Walker::new(
        Model::default(),
        SimOptions {
            record_interval: None,
            ..options
        },
    )
    .expect("valid");
    w.advance(5.0);
    w
}

fn advance(c: &mut Criterion) {
    let mut group = c.benchmark_group("advance_0.1s");
    group.sample_size(10);
    let schemes = [
        ("multirate_200us_10_default", SimOptions::default()),
        ("semi_implicit_euler_20us_fine", SimOptions::fine()),
        ("rk4_10us_reference", SimOptions::reference()),
    ];

    for (name, options) in schemes {
        let start = warmed(options);
        group.bench_function(name, |b| {
            b.iter_batched(
                || start.clone(),
                |mut w| w.advance(0.1).clone(),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, advance);
criterion_main!(benches);
