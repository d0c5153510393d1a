//! The working-rate loop of the core allocates nothing: a counting global allocator sees zero
//! allocations per working step and per measurement update in steady state, in both modes.

mod common;

use sensors_sim::simulator::{SimStep, Simulator};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
        let before = ALLOCS.load(Ordering::Relaxed);
        let out = common::feed(&mut est, s);
        let n = ALLOCS.load(Ordering::Relaxed) - before;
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
    let before = ALLOCS.load(Ordering::Relaxed);
    let b = std::hint::black_box(Box::new(1u64));
    assert!(ALLOCS.load(Ordering::Relaxed) > before && *b == 1);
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
