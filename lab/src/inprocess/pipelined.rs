//! The simulator on a thread of its own for [`super::drive_pipelined`]: it fills batches of
//! [`BATCH`] [`Produced`] steps (with the truths of their measurement instants), the caller's
//! thread takes them in order. The batches go round
//! between the two threads (a few buffers, allocated once), so the steady state allocates
//! nothing; a full ring makes the simulator wait, an empty one the core.
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use ssgc_lab::inprocess::pipelined;
//!
//! let text = r#"
//! [time]
//! epoch_utc = "2026-03-20T00:00:00Z"
//! duration_h = 0.001
//! [site]
//! lat_deg = 59.93
//! lon_deg = 30.3
//! [esg]
//! k0 = 3.7
//! k1N = 0.1
//! k2 = -1
//! k3N = 0.2
//! k4 = 3.72
//! k5N = 0.3
//! mu12 = 0.2
//! mu23 = 0.2
//! mu31 = 0.2
//! nu12 = 0.1
//! nu23 = 0.1
//! nu31 = 0.1
//! "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let (mut steps, mut truths) = (0, 0);
//! pipelined::run(&scenario, |i, step, truth| -> Result<(), ()> {
//!     assert_eq!(i, steps);
//!     assert_eq!(step.aiding.is_some(), truth.is_some());
//!     steps += 1;
//!     truths += u64::from(truth.is_some());
//!     Ok(())
//! })
//! .unwrap();
//! assert_eq!((steps, truths), (360, 4)); // 3.6 s at 100 Hz, aiding at t = 0, 1, 2, 3 s
//! ```

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;
use sensors_sim::truth::TruthEpoch;

use super::Produced;

/// A batch of steps and the truths of those with an aiding message, in order.
struct Batch {
    steps: Vec<Produced>,
    truths: Vec<TruthEpoch>,
}

/// Steps per batch (10 s at 100 Hz): long enough that handing a batch over costs nothing per
/// step, short enough that the ring stays small (≈ 0.2 MB per batch).
pub const BATCH: usize = 1000;

/// Batches in flight: the simulator may run this many batches ahead of the core.
const RING: usize = 3;

/// Runs the scenario's simulator on a second thread and calls `take(i, step, truth)` on this
/// one for every working step `i` in order (`truth` at measurement instants); stops at the
/// first error of `take` (the simulator thread then ends too) and returns it.
pub fn run<E>(
    scenario: &Scenario,
    mut take: impl FnMut(u64, &Produced, Option<&TruthEpoch>) -> Result<(), E>,
) -> Result<(), E> {
    let (full_tx, full_rx) = sync_channel::<Batch>(RING);
    let (empty_tx, empty_rx) = sync_channel::<Batch>(RING + 1);
    let measurements = (BATCH as u64).div_ceil(scenario.steps_per_measurement().max(1)) as usize;
    for _ in 0..=RING {
        // Cannot fail: the receiver is alive and the channel has room for all of them.
        let _ = empty_tx.send(Batch {
            steps: Vec::with_capacity(BATCH),
            truths: Vec::with_capacity(measurements + 1),
        });
    }
    std::thread::scope(|s| {
        s.spawn(move || produce(scenario, &full_tx, &empty_rx));
        // Returning drops `full_rx` and `empty_tx`: a simulator still running stops at its
        // next send or receive, and the scope waits for it.
        consume(full_rx, empty_tx, &mut take)
    })
}

/// The simulator's side: fills the empty batches it gets back until the scenario ends or the
/// core's side has gone.
fn produce(scenario: &Scenario, full: &SyncSender<Batch>, empty: &Receiver<Batch>) {
    let mut sim = Simulator::new(scenario);
    while let Ok(mut batch) = empty.recv() {
        batch.steps.clear();
        batch.truths.clear();
        while batch.steps.len() < BATCH {
            let Some((truth, esg, aiding)) = sim.advance() else {
                break;
            };
            if aiding.is_some() {
                batch.truths.push(*truth);
            }
            batch
                .steps
                .push(Produced::from_readings(&esg, aiding.as_ref(), sim.imu()));
        }
        if batch.steps.is_empty() || full.send(batch).is_err() {
            return;
        }
    }
}

/// The core's side: takes the batches in order and hands each back.
fn consume<E>(
    full: Receiver<Batch>,
    empty: SyncSender<Batch>,
    take: &mut impl FnMut(u64, &Produced, Option<&TruthEpoch>) -> Result<(), E>,
) -> Result<(), E> {
    let mut i = 0u64;
    while let Ok(batch) = full.recv() {
        let mut truths = batch.truths.iter();
        for step in &batch.steps {
            let truth = if step.aiding.is_some() {
                truths.next()
            } else {
                None
            };
            take(i, step, truth)?;
            i += 1;
        }
        // The simulator may have finished and gone: then nobody needs it back.
        let _ = empty.send(batch);
    }
    Ok(())
}
