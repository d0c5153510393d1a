//! Criterion micro-benchmarks of the filter core: one working step (prediction, heading,
//! linearization) and one working step carrying a measurement update, in both modes.

use criterion::{criterion_group, criterion_main, Criterion};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::{SimStep, Simulator};
use ssgc_service::core::estimator::Estimator;
use std::hint::black_box;

#[path = "../tests/common/mod.rs"]
mod common;

fn steps(name: &str, n: usize) -> (Scenario, Vec<SimStep>) {
    let mut sc = common::load(name);
    sc.time.duration_h = 0.5;
    let steps: Vec<SimStep> = Simulator::new(&sc).take(n).collect();
    (sc, steps)
}

fn bench_mode(c: &mut Criterion, label: &str, scenario: &str) {
    let (sc, steps) = steps(scenario, 60_000);
    // Warm the filter up for 500 s so that the benchmark sees a steady state.
    let mut warm = common::estimator(&sc);
    let split = 50_000;
    for s in &steps[..split] {
        common::feed(&mut warm, s).unwrap();
    }
    let tail = &steps[split..];
    let predict: Vec<&SimStep> = tail.iter().filter(|s| s.aiding.is_none()).collect();
    let update: Vec<&SimStep> = tail.iter().filter(|s| s.aiding.is_some()).collect();
    c.bench_function(&format!("{label}/working_step"), |b| {
        let mut est: Estimator = warm.clone();
        let mut i = 0;
        b.iter(|| {
            // Same inputs replayed with increasing time: the cost is the same as live.
            let mut s = *predict[i % predict.len()];
            s.esg.t_ns = steps[split].esg.t_ns + (i as u64 + 1) * 10_000_000;
            i += 1;
            black_box(common::feed(&mut est, &s).ok())
        })
    });
    c.bench_function(&format!("{label}/step_with_update"), |b| {
        let mut est: Estimator = warm.clone();
        let mut i = 0;
        b.iter(|| {
            let mut s = *update[i % update.len()];
            let t = steps[split].esg.t_ns + (i as u64 + 1) * 1_000_000_000;
            s.esg.t_ns = t;
            if let Some(a) = s.aiding.as_mut() {
                a.t_ns = t;
            }
            i += 1;
            black_box(common::feed(&mut est, &s).ok())
        })
    });
}

fn core(c: &mut Criterion) {
    bench_mode(c, "calibration", "paper-fig3-calibration.toml");
    bench_mode(c, "correction", "paper-fig3-correction.toml");
}

criterion_group!(benches, core);
criterion_main!(benches);
