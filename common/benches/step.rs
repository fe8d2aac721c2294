//! Micro-benchmark of one control period's `step()` (observer, law, adaptation).

use std::hint::black_box;

use common::config::{Config, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench_step(c: &mut Criterion) {
    for scenario in [Scenario::Fig1, Scenario::Fig2] {
        let mut cfg = Config::default();
        scenario.apply(&mut cfg);
        let mut oc = cfg.build_observer_controller().unwrap();
        let mut plant = cfg.build_plant();
        // Warm the state up to a realistic operating point first.
        for k in 0..2000 {
            let out = oc.step(k as f64 * 1e-3, plant.output());
            plant.step(out.u, 1e-3);
        }
        let mut k = 2000u64;
        let y = plant.output();
        c.bench_function(&format!("step/{scenario:?}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(oc.step(black_box(k as f64 * 1e-3), black_box(y)))
            })
        });
    }
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
