//! Record and replay of the SSGC bus: MCAP recordings (protobuf messages, or JSON with a JSON
//! Schema; one channel per iceoryx2 service) that Foxglove opens and `ssgc-replay` publishes again, so that
//! `ssgc-service` runs on a recording exactly as on the simulator.
//!
//! | module | holds |
//! |---|---|
//! | [`proto`] | the payloads as protobuf messages, their descriptors (the default encoding) |
//! | [`json`] | the payloads as exact JSON, their JSON Schemas |
//! | [`topics`] | the recordable topics ([`topics::Kind`]) |
//! | [`file`] | [`file::RecordingWriter`], [`file::Recording`] and its typed [`file::Entry`]s, [`file::RecordingError`] |
//! | [`import`] | CSV instrument logs into recordings |
//!
//! The executables: `ssgc-record`, `ssgc-replay`, `ssgc-import` (`docs/recording.md`).

pub mod file;
pub mod import;
pub mod json;
pub mod proto;
pub mod topics;

pub use file::{
    Compression, Encoding, Entry, Headers, Message, Messages, Recorded, Recording, RecordingError,
    RecordingWriter,
};
pub use topics::Kind;
