//! The working cycle allocates nothing of its own in steady state: a counting global allocator
//! (of this unit-test binary only) counts the allocations of the measuring thread around
//! `Processor::cycle` (the bus around the pipeline) and the hybrid wait's `Processor::warm_up` while the simulator's
//! samples travel over a real iceoryx2 bus of its own (ESG at every step, aiding and an
//! estimate-CSV row every 100, the status every 50).
//!
//! iceoryx2 0.10 itself allocates: one `Arc` per loaned sample (`ChunkMutSharedState`, so one
//! per attitude and status sent; measured here on a spare publisher and accounted for) and a
//! `Vec` per WaitSet wake-up (not in this loop).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bus_schema::{ports, AidingSample, EsgSample};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use sensors_sim::payloads;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;

use crate::core::estimator::{Prior, StartMode};
use crate::files::estimate_csv::EstimateCsv;
use crate::files::ServiceConfig;
use crate::shell::bus::Bus;
use crate::shell::processor::{Processor, Wake};

struct Counting;

thread_local! {
    /// `Some(n)` while the thread counts.
    static COUNT: Cell<Option<u64>> = const { Cell::new(None) };
}

fn count() {
    let _ = COUNT.try_with(|c| {
        if let Some(n) = c.get() {
            c.set(Some(n + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; counting touches only a thread-local Cell.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` and returns the allocations it made on this thread.
fn allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    COUNT.with(|c| c.set(Some(0)));
    let r = f();
    (r, COUNT.with(|c| c.replace(None)).unwrap_or(0))
}

#[test]
fn the_working_cycle_allocates_nothing() {
    let (boxed, n) = allocations(|| Box::new(1u64));
    assert!(n >= 1, "the counter is live");
    drop(boxed);

    let mut config = Config::global_config().clone();
    config.global.prefix =
        FileName::new(format!("ssgcna{}_", std::process::id()).as_bytes()).expect("prefix");
    ports::init_logging();
    let node = NodeBuilder::new()
        .name(&NodeName::new("no-alloc-test").unwrap())
        .config(&config)
        .create::<ipc::Service>()
        .expect("node");
    let bus = Bus::on_node(node).expect("bus");
    let spare = ports::open_as::<_, bus_schema::AttitudeSolution>(bus.node(), "no-alloc/spare")
        .and_then(|s| ports::publisher(&s))
        .unwrap();
    let _ = spare.send_copy(Default::default());
    let per_send = allocations(|| spare.send_copy(Default::default()).unwrap()).1;
    let esg_out = ports::publisher(&ports::open::<_, EsgSample>(bus.node()).unwrap()).unwrap();
    let aiding_out =
        ports::publisher(&ports::open::<_, AidingSample>(bus.node()).unwrap()).unwrap();

    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/noise-free-correction.toml"
    );
    let mut scenario = Scenario::load(path).unwrap();
    scenario.time.duration_h = 0.1;
    let csv_path = std::env::temp_dir().join(format!("ssgc-no-alloc-{}.csv", std::process::id()));
    let csv = EstimateCsv::create(&csv_path, 0).unwrap();
    let mut processor = Processor::new(
        ServiceConfig::default(),
        Prior {
            coefficients: scenario.coefficients_deg_h(),
            misalignment: scenario.misalignment_rad(),
            c_enh: scenario.c_enh_deg_h(),
            ..Prior::default()
        },
        StartMode::Correction,
        std::env::temp_dir().join("unused-calibration.toml"),
        Some(csv),
    );

    let steps = scenario.working_steps();
    let (mut counted, mut total, mut taken, mut sent) = (0u64, 0u64, 0u64, 0u64);
    for (k, step) in Simulator::new(&scenario).enumerate() {
        let k = k as u64;
        if let Some(a) = &step.aiding {
            let sample = AidingSample {
                seq: k / 100,
                ..payloads::aiding_sample(a)
            };
            aiding_out.send_copy(sample).unwrap();
        }
        let sample = EsgSample {
            seq: k,
            ..payloads::esg_sample(&step.esg)
        };
        esg_out.send_copy(sample).unwrap();
        let wake = Wake {
            status: k.is_multiple_of(50),
            ..Wake::default()
        };
        // The hybrid wait's warm-up before every other sample allocates nothing and leaves
        // the core it warms for as it was.
        if k % 200 == 1 {
            let before = format!("{:?}", processor.pipeline().estimator());
            processor.warm_up();
            assert_eq!(
                before,
                format!("{:?}", processor.pipeline().estimator()),
                "step {k}"
            );
        }
        let warm = k % 2 == 1;
        let (result, n) = allocations(|| {
            if warm {
                processor.warm_up();
            }
            processor.cycle(&bus, wake)
        });
        taken += result.expect("cycle");
        if k >= steps / 2 {
            counted += 1;
            total += n;
            sent += 1 + u64::from(wake.status); // the attitude, the status
        }
    }
    assert_eq!(taken, steps, "every sample processed");
    // The cycle times in two populations: one update per aiding message, the rest predictions.
    assert_eq!(processor.pipeline().update_times().count(), steps / 100);
    assert_eq!(
        processor.pipeline().step_times().count(),
        steps - steps / 100
    );
    assert!(counted > 1000);
    assert_eq!(
        total,
        per_send * sent,
        "allocations in {counted} steady-state cycles beyond iceoryx2's {per_send} per send"
    );
    processor.finish().unwrap();
    let rows = std::fs::read_to_string(&csv_path).unwrap().lines().count() as u64;
    std::fs::remove_file(&csv_path).unwrap();
    assert_eq!(rows, 1 + steps / 100, "header + one row per aiding message");
}
