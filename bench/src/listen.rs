//! `ssgc-bench listen --seconds N [--json FILE]` (used by run-load.sh): the end-to-end
//! latency `esg publish → attitude receive` of a running pipeline, seen by a client that
//! sleeps in a WaitSet on `ssgc/attitude/event` (as `ssgc watch` does), so the figure
//! includes the client's own wake-up. Every new `source_seq` is recorded once.

use std::path::Path;
use std::time::{Duration, Instant};

use bus_schema::ports;
use bus_schema::{monotonic_ns, qos, AttitudeSolution};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;

use crate::error::BenchError;

fn bus<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> BenchError {
    move |e| BenchError::Bus(format!("{what}: {e}"))
}

/// Listens for `seconds`; prints one line and writes `json`.
pub fn run(seconds: f64, json: Option<&Path>) -> Result<(), BenchError> {
    let node = ports::node("ssgc-bench-listen")?;
    let service = ports::open::<_, AttitudeSolution>(&node)?;
    let subscriber =
        ports::subscriber_with_buffer(&service, qos::ATTITUDE.subscriber_max_buffer_size)?;
    let listener = ports::listener(&ports::open_topic_event::<_, AttitudeSolution>(&node)?)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(bus("create WaitSet"))?;
    let guard = waitset
        .attach_notification(&listener)
        .map_err(bus("attach"))?;
    let mut histogram = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| BenchError::Bus(format!("histogram: {e}")))?;
    let (mut last_seq, mut skipped, mut invalid) = (None::<u64>, 0u64, 0u64);
    let start = Instant::now();
    let until = Duration::from_secs_f64(seconds);
    while start.elapsed() < until {
        waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        let _ = listener.try_wait(|_| {});
                    }
                    CallbackProgression::Continue
                },
                Duration::from_millis(100),
            )
            .map_err(bus("WaitSet"))?;
        while let Some(sample) = subscriber.receive().map_err(bus("receive ssgc/attitude"))? {
            let now = monotonic_ns();
            let a = *sample.payload();
            drop(sample);
            if last_seq.is_some_and(|l| a.source_seq <= l) || a.source_publish_mono_ns == 0 {
                continue;
            }
            if let Some(l) = last_seq {
                skipped += a.source_seq - l - 1;
            }
            last_seq = Some(a.source_seq);
            if !a.has(AttitudeSolution::VALID) {
                invalid += 1;
            }
            histogram.saturating_record(now.saturating_sub(a.source_publish_mono_ns).max(1));
        }
    }
    let q = |p: f64| histogram.value_at_quantile(p) as f64 * 1e-3;
    let summary = serde_json::json!({
        "seconds": seconds,
        "samples": histogram.len(),
        "not_seen": skipped,
        "not_valid": invalid,
        "p50_us": q(0.5),
        "p90_us": q(0.9),
        "p99_us": q(0.99),
        "p999_us": q(0.999),
        "max_us": histogram.max() as f64 * 1e-3,
    });
    println!(
        "attitude latency over {seconds} s: {} samples ({skipped} not seen, {invalid} not VALID), \
         p50 {:.1} µs, p90 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        histogram.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(0.999),
        histogram.max() as f64 * 1e-3
    );
    if let Some(path) = json {
        std::fs::write(path, serde_json::to_string_pretty(&summary)?)
            .map_err(BenchError::io(format!("cannot write {}", path.display())))?;
    }
    Ok(())
}
