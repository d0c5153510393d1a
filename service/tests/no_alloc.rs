//! The working-rate loop of the core allocates nothing: a counting global allocator sees zero
//! allocations per working step and per measurement update in steady state, in both modes.

mod common;
mod counting;

use sensors_sim::simulator::{SimStep, Simulator};

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

fn count_allocations(scenario: &str) -> (u64, u64, usize, usize) {
    let mut sc = common::load(scenario);
    sc.time.duration_h = 0.2;
    let steps: Vec<SimStep> = Simulator::new(&sc).collect();
    let mut est = common::estimator(&sc);
    let warm = steps.len() / 2;
    for s in &steps[..warm] {
        common::feed(&mut est, s).unwrap();
    }
    let (mut predict, mut update) = (0u64, 0u64);
    let (mut n_predict, mut n_update) = (0usize, 0usize);
    for s in &steps[warm..] {
        let before = counting::allocations();
        let out = common::feed(&mut est, s);
        let n = counting::allocations() - before;
        assert!(out.is_ok());
        if s.aiding.is_some() {
            update += n;
            n_update += 1;
        } else {
            predict += n;
            n_predict += 1;
        }
    }
    (predict, update, n_predict, n_update)
}

#[test]
fn working_steps_and_updates_allocate_nothing() {
    // The counter is live: a boxed value is seen.
    let before = counting::allocations();
    let b = std::hint::black_box(Box::new(1u64));
    assert!(counting::allocations() > before && *b == 1);
    for scenario in ["paper-fig3-calibration.toml", "paper-fig3-correction.toml"] {
        let (p, u, np, nu) = count_allocations(scenario);
        assert!(
            np > 1000 && nu > 100,
            "{scenario}: too few steps ({np}, {nu})"
        );
        assert_eq!(p, 0, "{scenario}: {p} allocations in {np} working steps");
        assert_eq!(u, 0, "{scenario}: {u} allocations in {nu} update steps");
    }
}
