//! What the latency driver needs of a pipeline: send a step, poll for replies. Each pipeline
//! (ssgc-service, bare iceoryx2 busy or event, Unix socket) implements it.

use crate::error::BenchError;
use crate::samples::Step;

/// A reply: which sample it answers and that sample's `publish_mono_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply {
    pub source_seq: u64,
    pub source_publish_mono_ns: u64,
}

/// One pipeline seen from the bench process.
pub trait Transport {
    /// Publishes `step` (its aiding first); stamps `publish_mono_ns` of the ESG sample right
    /// before sending it.
    fn send(&mut self, step: &Step) -> Result<(), BenchError>;
    /// The next reply, if one has arrived (never blocks).
    fn poll(&mut self) -> Result<Option<Reply>, BenchError>;
    /// The process on the other side (for its CPU use).
    fn peer_pid(&self) -> u32;
}
