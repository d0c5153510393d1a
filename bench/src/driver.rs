//! The latency driver: publishes the recorded steps through a [`Transport`] in a pattern,
//! busy-polls for the replies and records `receive time − publish_mono_ns` of every measured
//! sample in an HDR histogram (ns, 3 significant digits).
//!
//! Periodic patterns publish on absolute deadlines `start + k · period`. With
//! [`Producer::Spin`] the bench spins between them (a sensor's hardware clock); with
//! [`Producer::Sleep`] it sleeps (clock_nanosleep) while no reply is outstanding and spins the
//! last [`SPIN_NS`] before a deadline, so a wake-up later than that publishes late. `max`
//! publishes the next sample as soon as the previous one is answered (closed loop, one sample
//! in flight). A sample without its reply within [`REPLY_TIMEOUT_NS`] of the
//! end (or skipped by a later reply) is lost. Replies that answer no new sample (an
//! `ESG_STALE` attitude holding an older one) are ignored.

use bus_schema::monotonic_ns;
use hdrhistogram::Histogram;

use crate::cli::{Pattern, Producer};
use crate::cpu::CpuWindow;
use crate::error::BenchError;
use crate::pace::sleep_until;
use crate::samples::Step;
use crate::transport::Transport;

/// The bench stops sleeping this long before a deadline and spins.
pub const SPIN_NS: u64 = 200_000;
/// How long a reply may take before its sample counts as lost.
pub const REPLY_TIMEOUT_NS: u64 = 200_000_000;

/// What a pattern measured.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Latency, ns.
    pub histogram: Histogram<u64>,
    /// Samples measured (sent after the warm-up).
    pub measured: u64,
    /// Measured samples without a reply.
    pub lost: u64,
    /// CPU seconds of the peer process over the measured window.
    pub peer_cpu_s: Option<f64>,
    /// Wall time of the measured window, s.
    pub wall_s: f64,
}

impl Outcome {
    /// CPU of the peer over the measured window(s), % of one core.
    pub fn peer_cpu_percent(&self) -> Option<f64> {
        self.peer_cpu_s.map(|c| 100.0 * c / self.wall_s.max(1e-9))
    }

    /// Adds the samples of another round.
    pub fn merge(&mut self, other: &Outcome) {
        let _ = self.histogram.add(&other.histogram);
        self.measured += other.measured;
        self.lost += other.lost;
        self.peer_cpu_s = match (self.peer_cpu_s, other.peer_cpu_s) {
            (Some(a), Some(b)) => Some(a + b),
            _ => None,
        };
        self.wall_s += other.wall_s;
    }
}

struct Tally {
    histogram: Histogram<u64>,
    warmup: u64,
    /// Lowest seq not answered yet.
    next_expected: u64,
    sent: u64,
    lost: u64,
}

impl Tally {
    fn poll(&mut self, transport: &mut dyn Transport) -> Result<(), BenchError> {
        while let Some(reply) = transport.poll()? {
            let received = monotonic_ns();
            let seq = reply.source_seq;
            if seq < self.next_expected || seq >= self.sent {
                continue;
            }
            self.lost += (self.next_expected.max(self.warmup)..seq).count() as u64;
            if seq >= self.warmup {
                let latency = received.saturating_sub(reply.source_publish_mono_ns);
                self.histogram.saturating_record(latency.max(1));
            }
            self.next_expected = seq + 1;
        }
        Ok(())
    }

    fn outstanding(&self) -> bool {
        self.next_expected < self.sent
    }
}

/// Sends `steps` (the first `warmup` unmeasured) in `pattern` and measures the replies.
pub fn drive(
    transport: &mut dyn Transport,
    steps: &[Step],
    warmup: u64,
    pattern: Pattern,
    producer: Producer,
) -> Result<Outcome, BenchError> {
    let histogram = Histogram::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| BenchError::Bus(format!("histogram: {e}")))?;
    let mut tally = Tally {
        histogram,
        warmup,
        next_expected: 0,
        sent: 0,
        lost: 0,
    };
    let start = monotonic_ns() + 2_000_000;
    let mut window = None;
    for (k, step) in steps.iter().enumerate() {
        match pattern.period_ns() {
            Some(period) => {
                let due = start + k as u64 * period;
                let spin = match producer {
                    Producer::Spin => period,
                    Producer::Sleep => SPIN_NS.min(period / 5),
                };
                loop {
                    tally.poll(transport)?;
                    let now = monotonic_ns();
                    if now >= due {
                        break;
                    }
                    if !tally.outstanding() && due - now > spin {
                        sleep_until(due - spin);
                    } else {
                        core::hint::spin_loop();
                    }
                }
            }
            None => {
                let since = monotonic_ns();
                while tally.outstanding() && monotonic_ns() - since < REPLY_TIMEOUT_NS {
                    tally.poll(transport)?;
                    core::hint::spin_loop();
                }
            }
        }
        if k as u64 == warmup {
            window = Some(CpuWindow::start(transport.peer_pid()));
        }
        transport.send(step)?;
        tally.sent += 1;
    }
    let since = monotonic_ns();
    while tally.outstanding() && monotonic_ns() - since < REPLY_TIMEOUT_NS {
        tally.poll(transport)?;
        core::hint::spin_loop();
    }
    let measured = tally.sent.saturating_sub(warmup);
    tally.lost += (tally.next_expected.max(warmup)..tally.sent).count() as u64;
    let (peer_cpu_s, wall_s) = match window {
        Some(w) => (w.cpu_s(), w.elapsed_s()),
        None => (None, 0.0),
    };
    Ok(Outcome {
        histogram: tally.histogram,
        measured,
        lost: tally.lost,
        peer_cpu_s,
        wall_s,
    })
}
