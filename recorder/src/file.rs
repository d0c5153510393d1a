//! Recordings on disk: an MCAP file with one channel per topic (named after its iceoryx2
//! service), a JSON Schema per payload (named after its versioned type name) and JSON messages;
//! `log_time` is the receive time (UTC ns), `publish_time` the sample's time of validity `t_ns`.
//!
//! [`RecordingWriter`] writes one, [`Recording`] opens one and [`Recording::entries`] iterates its
//! typed samples in file order, which is log order. A file cut short (a recorder killed with
//! SIGKILL) yields every complete message and then [`RecordingError::Truncated`].
//!
//! ```
//! use bus_schema::EsgSample;
//! use ssgc_recorder::file::{Compression, Recorded, Recording, RecordingWriter};
//! use ssgc_recorder::topics::Kind;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = std::env::temp_dir().join(format!("doc-{}.mcap", std::process::id()));
//! let mut w = RecordingWriter::create(&path, Compression::Zstd, "doc")?;
//! w.add(Kind::Esg)?;
//! let esg = EsgSample { seq: 1, t_ns: 1_000, h1_pickoff: [0.0, 0.0, 1.0], ..EsgSample::default() };
//! w.write(&Recorded::Esg(esg), 2_000)?;
//! w.finish()?;
//!
//! let recording = Recording::open(&path)?;
//! let entries: Vec<_> = recording.entries().collect::<Result<_, _>>()?;
//! assert_eq!(entries[0].sample, Recorded::Esg(esg));
//! assert_eq!((entries[0].log_time_ns, entries[0].publish_time_ns), (2_000, 1_000));
//! # std::fs::remove_file(&path)?;
//! # Ok(())
//! # }
//! ```

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use bus_schema::{AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, TruthSample};
use mcap::read::{MessageStream, Options, Summary};
use mcap::records::{ChunkIndex, MessageHeader};
use mcap::McapError;

use crate::json::{self, DecodeError, Payload};
use crate::proto::ProtoPayload;
use crate::topics::Kind;

/// How the messages of a recording are encoded (one for all its channels when written; a
/// reader takes each channel as it finds it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Protobuf messages, a `FileDescriptorSet` per schema (the default: a replay decodes it
    /// several times faster than JSON, and the files are smaller).
    #[default]
    Protobuf,
    /// JSON messages with a JSON Schema (readable as text).
    Json,
}

impl Encoding {
    /// `protobuf` or `json`.
    pub fn parse(s: &str) -> Option<Encoding> {
        match s {
            "protobuf" => Some(Encoding::Protobuf),
            "json" => Some(Encoding::Json),
            _ => None,
        }
    }

    /// The MCAP message encoding of the channels.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "json",
        }
    }

    /// The MCAP schema encoding of the schemas.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "jsonschema",
        }
    }

    /// The encoding of a channel with these MCAP encodings.
    fn of(schema_encoding: &str, message_encoding: &str) -> Option<Encoding> {
        [Encoding::Protobuf, Encoding::Json].into_iter().find(|e| {
            e.schema_encoding() == schema_encoding && e.message_encoding() == message_encoding
        })
    }
}
/// MCAP profile: none of the well-known ones (those are ROS).
pub const PROFILE: &str = "";

/// One typed sample of a recording.
// Copies of fixed-size payloads: boxing the status would allocate per sample.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recorded {
    /// `ssgc/esg`.
    Esg(EsgSample),
    /// `ssgc/imu`.
    Imu(ImuSample),
    /// `ssgc/aiding`.
    Aiding(AidingSample),
    /// `ssgc/truth`.
    Truth(TruthSample),
    /// `ssgc/attitude`.
    Attitude(AttitudeSolution),
    /// `ssgc/status`.
    Status(StatusSample),
}

impl Recorded {
    /// The topic.
    pub fn kind(&self) -> Kind {
        match self {
            Recorded::Esg(_) => Kind::Esg,
            Recorded::Imu(_) => Kind::Imu,
            Recorded::Aiding(_) => Kind::Aiding,
            Recorded::Truth(_) => Kind::Truth,
            Recorded::Attitude(_) => Kind::Attitude,
            Recorded::Status(_) => Kind::Status,
        }
    }

    /// `seq` of the sample.
    pub fn seq(&self) -> u64 {
        match self {
            Recorded::Esg(s) => s.seq,
            Recorded::Imu(s) => s.seq,
            Recorded::Aiding(s) => s.seq,
            Recorded::Truth(s) => s.seq,
            Recorded::Attitude(s) => s.seq,
            Recorded::Status(s) => s.seq,
        }
    }

    /// `t_ns`, the time of validity.
    pub fn t_ns(&self) -> u64 {
        match self {
            Recorded::Esg(s) => s.t_ns,
            Recorded::Imu(s) => s.t_ns,
            Recorded::Aiding(s) => s.t_ns,
            Recorded::Truth(s) => s.t_ns,
            Recorded::Attitude(s) => s.t_ns,
            Recorded::Status(s) => s.t_ns,
        }
    }

    fn encode_into(&self, encoding: Encoding, out: &mut Vec<u8>) -> Result<(), serde_json::Error> {
        if encoding == Encoding::Protobuf {
            match self {
                Recorded::Esg(s) => s.encode_proto(out),
                Recorded::Imu(s) => s.encode_proto(out),
                Recorded::Aiding(s) => s.encode_proto(out),
                Recorded::Truth(s) => s.encode_proto(out),
                Recorded::Attitude(s) => s.encode_proto(out),
                Recorded::Status(s) => s.encode_proto(out),
            }
            return Ok(());
        }
        match self {
            Recorded::Esg(s) => json::encode_into(s, out),
            Recorded::Imu(s) => json::encode_into(s, out),
            Recorded::Aiding(s) => json::encode_into(s, out),
            Recorded::Truth(s) => json::encode_into(s, out),
            Recorded::Attitude(s) => json::encode_into(s, out),
            Recorded::Status(s) => json::encode_into(s, out),
        }
    }

    /// Decodes a protobuf message.
    fn decode_proto(kind: Kind, bytes: &[u8]) -> Result<Recorded, DecodeError> {
        Ok(match kind {
            Kind::Esg => Recorded::Esg(EsgSample::decode_proto(bytes)?),
            Kind::Imu => Recorded::Imu(ImuSample::decode_proto(bytes)?),
            Kind::Aiding => Recorded::Aiding(AidingSample::decode_proto(bytes)?),
            Kind::Truth => Recorded::Truth(TruthSample::decode_proto(bytes)?),
            Kind::Attitude => Recorded::Attitude(AttitudeSolution::decode_proto(bytes)?),
            Kind::Status => Recorded::Status(StatusSample::decode_proto(bytes)?),
        })
    }

    /// Decodes a JSON message's bytes: those written by this crate through the fast path, with
    /// no UTF-8 check of the whole message; any other through the strict decoder.
    fn decode_bytes(kind: Kind, bytes: &[u8]) -> Result<Recorded, DecodeError> {
        let fast = match kind {
            Kind::Esg => EsgSample::scan_bytes(bytes).map(Recorded::Esg),
            Kind::Imu => ImuSample::scan_bytes(bytes).map(Recorded::Imu),
            Kind::Aiding => AidingSample::scan_bytes(bytes).map(Recorded::Aiding),
            Kind::Truth => TruthSample::scan_bytes(bytes).map(Recorded::Truth),
            Kind::Attitude => AttitudeSolution::scan_bytes(bytes).map(Recorded::Attitude),
            Kind::Status => StatusSample::scan_bytes(bytes).map(Recorded::Status),
        };
        if let Some(sample) = fast {
            return Ok(sample);
        }
        let text = std::str::from_utf8(bytes).map_err(|e| DecodeError::Syntax(e.to_string()))?;
        Recorded::decode(kind, text)
    }

    fn decode(kind: Kind, text: &str) -> Result<Recorded, DecodeError> {
        Ok(match kind {
            Kind::Esg => Recorded::Esg(EsgSample::decode(text)?),
            Kind::Imu => Recorded::Imu(ImuSample::decode(text)?),
            Kind::Aiding => Recorded::Aiding(AidingSample::decode(text)?),
            Kind::Truth => Recorded::Truth(TruthSample::decode(text)?),
            Kind::Attitude => Recorded::Attitude(AttitudeSolution::decode(text)?),
            Kind::Status => Recorded::Status(StatusSample::decode(text)?),
        })
    }
}

/// One message of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// MCAP `log_time`: when the recorder received the sample, UTC ns.
    pub log_time_ns: u64,
    /// MCAP `publish_time`: the sample's `t_ns`.
    pub publish_time_ns: u64,
    /// The sample.
    pub sample: Recorded,
}

/// Why a recording cannot be written or read: one line naming the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{}: not an MCAP file", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file ends inside a record (the recorder did not finish it); `messages` complete
    /// messages came before.
    #[error("{}: truncated after {messages} complete messages (the recording was not finished)", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Complete messages read before the end.
        messages: u64,
    },
    /// The MCAP structure is damaged.
    #[error("{}: damaged MCAP after {messages} messages: {detail}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Complete messages read before the damage.
        messages: u64,
        /// The MCAP library's words.
        detail: String,
    },
    /// A channel that is not one of ours.
    #[error("{}: channel {topic:?} is not an SSGC topic (not a recording of ours)", path.display())]
    ForeignChannel {
        /// The file.
        path: PathBuf,
        /// The channel topic.
        topic: String,
    },
    /// One of our topics with another schema or encoding.
    #[error("{}: channel {topic} has schema {found:?}, expected {expected:?} (another schema version, or not ours)", path.display())]
    ForeignSchema {
        /// The file.
        path: PathBuf,
        /// The channel topic.
        topic: String,
        /// Schema name and encodings found.
        found: String,
        /// What this version reads.
        expected: String,
    },
    /// A message that does not decode into its payload.
    #[error("{}: {topic} message {sequence}: {source}", path.display())]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// The channel topic.
        topic: &'static str,
        /// The MCAP sequence number of the message.
        sequence: u32,
        /// What is wrong.
        source: DecodeError,
    },
    /// Writing failed.
    #[error("{}: {detail}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        detail: String,
    },
}

/// Chunk compression of a written recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd (the default: the smallest files; Foxglove reads it).
    Zstd,
    /// lz4 (faster, larger).
    Lz4,
    /// Uncompressed chunks.
    None,
}

impl Compression {
    /// `zstd`, `lz4` or `none`.
    pub fn parse(s: &str) -> Option<Compression> {
        match s {
            "zstd" => Some(Compression::Zstd),
            "lz4" => Some(Compression::Lz4),
            "none" => Some(Compression::None),
            _ => None,
        }
    }

    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        }
    }
}

/// Bytes of the service's outputs held back before they are written as chunks of their own.
const OUTPUT_CHUNK_BYTES: usize = 1 << 20;

/// Writes a recording. Messages go into chunks; [`RecordingWriter::flush`] closes the current
/// chunk, so a recorder killed afterwards loses only what came after the last flush.
///
/// The service's outputs ([`Kind::is_output`]) are held back and written as chunks of their own
/// (at [`OUTPUT_CHUNK_BYTES`], a flush and the end), so the inputs' chunks hold inputs only and
/// [`Recording::entries_of`] the inputs decompresses no output chunk. Each chunk is in log order;
/// chunks of the two kinds overlap in time, which MCAP readers order by the chunk index.
pub struct RecordingWriter {
    path: PathBuf,
    encoding: Encoding,
    writer: mcap::Writer<BufWriter<File>>,
    channels: [Option<(u16, u32)>; Kind::ALL.len()],
    buf: Vec<u8>,
    /// Encoded outputs not written yet, back to back, and their headers with their end in it.
    held: Vec<u8>,
    held_headers: Vec<(MessageHeader, usize)>,
}

impl RecordingWriter {
    /// Creates `path` (replacing it) with the default [`Encoding`]; `source` names who wrote it
    /// (metadata `ssgc`).
    pub fn create(
        path: &Path,
        compression: Compression,
        source: &str,
    ) -> Result<Self, RecordingError> {
        Self::create_encoded(path, compression, Encoding::default(), source)
    }

    /// [`RecordingWriter::create`] with the messages in `encoding`.
    pub fn create_encoded(
        path: &Path,
        compression: Compression,
        encoding: Encoding,
        source: &str,
    ) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(compression.mcap())
            .profile(PROFILE)
            .library(concat!("ssgc-recorder ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| write_error(path, e))?;
        let mut w = Self {
            path: path.to_path_buf(),
            encoding,
            writer,
            channels: [None; Kind::ALL.len()],
            buf: Vec::with_capacity(4096),
            held: Vec::with_capacity(OUTPUT_CHUNK_BYTES + 4096),
            held_headers: Vec::new(),
        };
        let metadata = mcap::records::Metadata {
            name: "ssgc".to_owned(),
            metadata: BTreeMap::from([
                ("source".to_owned(), source.to_owned()),
                (
                    "writer".to_owned(),
                    concat!("ssgc-recorder ", env!("CARGO_PKG_VERSION")).to_owned(),
                ),
            ]),
        };
        w.writer
            .write_metadata(&metadata)
            .map_err(|e| write_error(path, e))?;
        Ok(w)
    }

    /// Attaches a file (MCAP attachment record, e.g. the scenario a run was made from, so that
    /// [`Recording::attachment`] finds it again), stamped `time_ns`; its media type from the
    /// extension of `name`.
    pub fn attach(&mut self, name: &str, data: &[u8], time_ns: u64) -> Result<(), RecordingError> {
        let media_type = match name.rsplit_once('.').map(|(_, e)| e) {
            Some("toml") => "application/toml",
            Some("json") => "application/json",
            Some("csv") => "text/csv",
            _ => "application/octet-stream",
        };
        let attachment = mcap::Attachment {
            log_time: time_ns,
            create_time: time_ns,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: std::borrow::Cow::Borrowed(data),
        };
        self.writer
            .attach(&attachment)
            .map_err(|e| write_error(&self.path, e))
    }

    /// Adds the schema and channel of `kind` (once; later calls do nothing).
    pub fn add(&mut self, kind: Kind) -> Result<(), RecordingError> {
        let slot = Kind::ALL.iter().position(|k| *k == kind).unwrap_or(0);
        if self.channels[slot].is_some() {
            return Ok(());
        }
        let schema = self
            .writer
            .add_schema(
                kind.schema_name(),
                self.encoding.schema_encoding(),
                &kind.schema(self.encoding),
            )
            .map_err(|e| write_error(&self.path, e))?;
        let metadata = BTreeMap::from([("iceoryx2_service".to_owned(), kind.service().to_owned())]);
        let channel = self
            .writer
            .add_channel(
                schema,
                kind.service(),
                self.encoding.message_encoding(),
                &metadata,
            )
            .map_err(|e| write_error(&self.path, e))?;
        self.channels[slot] = Some((channel, 0));
        Ok(())
    }

    /// Writes one sample received at `log_time_ns` (its channel is added if needed).
    pub fn write(&mut self, sample: &Recorded, log_time_ns: u64) -> Result<(), RecordingError> {
        let kind = sample.kind();
        self.add(kind)?;
        let slot = Kind::ALL.iter().position(|k| *k == kind).unwrap_or(0);
        let Some((channel_id, sequence)) = self.channels[slot].as_mut() else {
            return Ok(());
        };
        let header = MessageHeader {
            channel_id: *channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: sample.t_ns(),
        };
        *sequence = sequence.wrapping_add(1);
        let encode_error = |e: serde_json::Error| RecordingError::Write {
            path: self.path.clone(),
            detail: e.to_string(),
        };
        if kind.is_output() {
            sample
                .encode_into(self.encoding, &mut self.held)
                .map_err(encode_error)?;
            self.held_headers.push((header, self.held.len()));
            if self.held.len() >= OUTPUT_CHUNK_BYTES {
                self.write_held()?;
            }
            return Ok(());
        }
        self.buf.clear();
        sample
            .encode_into(self.encoding, &mut self.buf)
            .map_err(encode_error)?;
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| write_error(&self.path, e))
    }

    /// Closes the inputs' chunk, writes the held outputs as chunks of their own and closes the
    /// last of them.
    fn write_held(&mut self) -> Result<(), RecordingError> {
        if self.held_headers.is_empty() {
            return Ok(());
        }
        let error = |e| write_error(&self.path, e);
        self.writer.flush().map_err(error)?;
        let mut start = 0;
        for (header, end) in &self.held_headers {
            self.writer
                .write_to_known_channel(header, &self.held[start..*end])
                .map_err(error)?;
            start = *end;
        }
        self.held.clear();
        self.held_headers.clear();
        self.writer.flush().map_err(error)
    }

    /// Closes the current chunk (the held outputs written) and flushes it to the file.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.write_held()?;
        self.writer.flush().map_err(|e| write_error(&self.path, e))
    }

    /// Writes the summary and footer and closes the file; returns its size in bytes.
    pub fn finish(mut self) -> Result<u64, RecordingError> {
        self.write_held()?;
        self.writer
            .finish()
            .map_err(|e| write_error(&self.path, e))?;
        drop(self.writer);
        std::fs::metadata(&self.path)
            .map(|m| m.len())
            .map_err(|source| RecordingError::Io {
                path: self.path.clone(),
                source,
            })
    }
}

fn write_error(path: &Path, e: McapError) -> RecordingError {
    RecordingError::Write {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// An opened recording (read whole into memory).
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
    /// The summary of a finished file with a chunk index for every chunk: its readers go chunk
    /// by chunk and skip the chunks without a topic they read. `None`: read linearly.
    summary: Option<Summary>,
}

impl Recording {
    /// Reads `path` and checks that it is an MCAP file.
    pub fn open(path: &Path) -> Result<Recording, RecordingError> {
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordingError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        // A summary that does not read or leaves chunks out: the linear reader says what is wrong.
        let summary = if finished(&bytes) {
            Summary::read(&bytes)
                .ok()
                .flatten()
                .filter(indexes_every_chunk)
        } else {
            None
        };
        Ok(Recording {
            path: path.to_path_buf(),
            bytes,
            summary,
        })
    }

    /// Whether the readers go through the chunk index (a finished file) or linearly.
    pub fn is_indexed(&self) -> bool {
        self.summary.is_some()
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The data of the first attachment named `name` (see [`RecordingWriter::attach`]); read
    /// record by record, so a torn file still yields an attachment written before the tear.
    pub fn attachment(&self, name: &str) -> Option<Vec<u8>> {
        let options = Options::IgnoreEndMagic.into();
        let reader = mcap::read::LinearReader::new_with_options(&self.bytes, options).ok()?;
        for record in reader {
            match record {
                Ok(mcap::records::Record::Attachment { header, data, .. })
                    if header.name == name =>
                {
                    return Some(data.into_owned());
                }
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    }

    /// The typed samples in file (log) order; after an error the iterator ends.
    pub fn entries(&self) -> Entries<'_> {
        self.entries_of(&Kind::ALL)
    }

    /// Topic and `t_ns` (the MCAP `publish_time`) of every message in file order, with the
    /// structure checked (chunk CRCs, channels, schemas) but no message decoded: a fast first
    /// look. Ends with [`RecordingError::Truncated`] at a torn end, as [`Recording::entries`].
    pub fn headers(&self) -> Headers<'_> {
        Headers(self.reader(&[], &Kind::ALL))
    }

    /// [`Recording::headers`] of the chunks that hold a message of `kinds` (with the other
    /// topics' messages in those chunks): the structure of what a replay of `kinds` reads.
    pub fn headers_of(&self, kinds: &[Kind]) -> Headers<'_> {
        Headers(self.reader(&[], kinds))
    }

    /// Every message in file order: those of the topics `kinds` decoded, the others as their
    /// topic and `t_ns` only (one pass for counts of everything and samples of a few topics).
    pub fn messages(&self, kinds: &[Kind]) -> Messages<'_> {
        Messages(self.reader(kinds, &Kind::ALL))
    }

    /// [`Recording::messages`] of the chunks that hold a message of `read` only (all chunks of a
    /// file without an index): a census of the inputs that decompresses no output chunk.
    pub fn messages_of(&self, decoded: &[Kind], read: &[Kind]) -> Messages<'_> {
        Messages(self.reader(decoded, read))
    }

    /// The number of messages of `kind`, from the summary's statistics of a finished file.
    pub fn count(&self, kind: Kind) -> Option<u64> {
        let summary = self.summary.as_ref()?;
        let counts = &summary.stats.as_ref()?.channel_message_counts;
        Some(
            summary
                .channels
                .values()
                .filter(|c| c.topic == kind.service())
                .map(|c| counts.get(&c.id).copied().unwrap_or(0))
                .sum(),
        )
    }

    /// [`Recording::entries`] of the topics `kinds` only, in file order: a chunk without a
    /// message of `kinds` is not decompressed (a finished file), the other topics' messages are
    /// checked for their channel but not decoded.
    pub fn entries_of(&self, kinds: &[Kind]) -> Entries<'_> {
        self.reader(kinds, kinds)
    }

    /// Messages of the chunks holding a topic of `read`, those of `decoded` decoded.
    fn reader(&self, decoded: &[Kind], read: &[Kind]) -> Entries<'_> {
        let source = match &self.summary {
            Some(summary) => {
                let ids: Vec<u16> = summary
                    .channels
                    .values()
                    .filter(|c| Kind::from_service(&c.topic).is_some_and(|k| read.contains(&k)))
                    .map(|c| c.id)
                    .collect();
                let mut chunks: Vec<&ChunkIndex> = summary
                    .chunk_indexes
                    .iter()
                    .filter(|c| c.message_index_offsets.keys().any(|id| ids.contains(id)))
                    .collect();
                chunks.sort_by_key(|c| c.chunk_start_offset);
                Source::Indexed {
                    summary,
                    bytes: &self.bytes,
                    chunks,
                    next: 0,
                    chunk: ChunkRecords::default(),
                    channels_checked: false,
                }
            }
            None => Source::Linear(
                MessageStream::new_with_options(
                    &self.bytes,
                    Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
                )
                .map_err(|e| e.to_string()),
            ),
        };
        Entries {
            path: &self.path,
            source,
            checked: Vec::new(),
            wanted: decoded.to_vec(),
            messages: 0,
            done: false,
            finished: finished(&self.bytes),
        }
    }
}

/// The file ends with the closing magic (a finished recording).
fn finished(bytes: &[u8]) -> bool {
    bytes.ends_with(mcap::MAGIC) && bytes.len() > 2 * mcap::MAGIC.len()
}

/// Every chunk of the summary's statistics is in its index, with its channels.
fn indexes_every_chunk(summary: &Summary) -> bool {
    let chunks = summary.stats.as_ref().map(|s| s.chunk_count as usize);
    chunks == Some(summary.chunk_indexes.len())
        && summary
            .chunk_indexes
            .iter()
            .all(|c| !c.message_index_offsets.is_empty())
}

/// One chunk's records, decompressed into a buffer kept from chunk to chunk (no allocation
/// or copy per message, unlike `Summary::stream_chunk`).
#[derive(Default)]
struct ChunkRecords {
    records: Vec<u8>,
    pos: usize,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

/// Bytes of a message record before its data: channel id, sequence, log and publish time.
const MESSAGE_HEADER_LEN: usize = 2 + 4 + 8 + 8;
/// Bytes of a record's opcode and length.
const RECORD_PREFIX_LEN: usize = 1 + 8;
/// The largest chunk a reader decompresses (ours are about 1 MiB).
const MAX_CHUNK_BYTES: u64 = 1 << 30;

impl ChunkRecords {
    /// Decompresses the chunk of `index` and checks its CRC.
    fn load(&mut self, bytes: &[u8], index: &ChunkIndex) -> Result<(), String> {
        let start = usize::try_from(index.chunk_start_offset)
            .ok()
            .and_then(|s| s.checked_add(RECORD_PREFIX_LEN));
        let end = index
            .chunk_start_offset
            .checked_add(index.chunk_length)
            .and_then(|e| usize::try_from(e).ok());
        let body = start
            .zip(end)
            .and_then(|(start, end)| bytes.get(start..end))
            .ok_or("a chunk of the index lies outside the file")?;
        let (header, data) = match mcap::read::parse_record(mcap::records::op::CHUNK, body) {
            Ok(mcap::records::Record::Chunk { header, data }) => (header, data),
            Ok(_) => return Err("the index points at a record that is not a chunk".to_owned()),
            Err(e) => return Err(e.to_string()),
        };
        if header.uncompressed_size > MAX_CHUNK_BYTES {
            return Err(format!("a chunk of {} bytes", header.uncompressed_size));
        }
        let size = header.uncompressed_size as usize;
        self.records.clear();
        self.pos = 0;
        match header.compression.as_str() {
            "" => self.records.extend_from_slice(&data),
            "zstd" => {
                self.records.reserve(size);
                let z = match &mut self.zstd {
                    Some(z) => z,
                    None => self
                        .zstd
                        .insert(zstd::bulk::Decompressor::new().map_err(|e| e.to_string())?),
                };
                z.decompress_to_buffer(&data, &mut self.records)
                    .map_err(|e| format!("zstd: {e}"))?;
            }
            "lz4" => {
                use std::io::Read;
                self.records.reserve(size);
                lz4::Decoder::new(&data[..])
                    .and_then(|mut d| d.read_to_end(&mut self.records))
                    .map_err(|e| format!("lz4: {e}"))?;
            }
            other => return Err(format!("unsupported chunk compression {other:?}")),
        }
        if self.records.len() != size {
            return Err(format!(
                "a chunk decompresses to {} bytes, its header says {size}",
                self.records.len()
            ));
        }
        if header.uncompressed_crc != 0 && crc32fast::hash(&self.records) != header.uncompressed_crc
        {
            return Err("chunk CRC mismatch".to_owned());
        }
        Ok(())
    }

    /// The next message record of the chunk (other records skipped): its header and the range
    /// of its data in [`ChunkRecords::records`]; `None` at the chunk's end.
    fn next_message(&mut self) -> Result<Option<(MessageHeader, usize, usize)>, String> {
        let r = &self.records;
        while self.pos < r.len() {
            let prefix = r
                .get(self.pos..self.pos + RECORD_PREFIX_LEN)
                .ok_or("a record cut at the end of its chunk")?;
            let op = prefix[0];
            let len = u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default());
            let start = self.pos + RECORD_PREFIX_LEN;
            let end = usize::try_from(len)
                .ok()
                .and_then(|len| start.checked_add(len))
                .filter(|end| *end <= r.len())
                .ok_or("a record runs past the end of its chunk")?;
            self.pos = end;
            if op != mcap::records::op::MESSAGE {
                continue;
            }
            let h = r
                .get(start..start + MESSAGE_HEADER_LEN)
                .filter(|_| end >= start + MESSAGE_HEADER_LEN)
                .ok_or("a message record shorter than its header")?;
            let u64_at = |i: usize| u64::from_le_bytes(h[i..i + 8].try_into().unwrap_or_default());
            let header = MessageHeader {
                channel_id: u16::from_le_bytes([h[0], h[1]]),
                sequence: u32::from_le_bytes([h[2], h[3], h[4], h[5]]),
                log_time: u64_at(6),
                publish_time: u64_at(14),
            };
            return Ok(Some((header, start + MESSAGE_HEADER_LEN, end)));
        }
        Ok(None)
    }
}

/// One message as read: its channel, header and bytes (in the file, or in the current chunk).
struct Raw<'a> {
    channel: std::sync::Arc<mcap::Channel<'a>>,
    header: MessageHeader,
    data: RawData<'a>,
}

/// Where a [`Raw`] message's bytes are.
enum RawData<'a> {
    /// Read by the mcap crate (the linear reader).
    Own(std::borrow::Cow<'a, [u8]>),
    /// This range of the current chunk's records.
    Chunk(usize, usize),
}

/// Where [`Entries`] reads from.
// One per pass over a file, never moved per message: boxing the stream gains nothing.
#[allow(clippy::large_enum_variant)]
enum Source<'a> {
    /// Record by record (a torn file, or one without a chunk index).
    Linear(Result<MessageStream<'a>, String>),
    /// The chunks of the index that hold a topic read, in file order.
    Indexed {
        summary: &'a Summary,
        bytes: &'a [u8],
        chunks: Vec<&'a ChunkIndex>,
        next: usize,
        /// The current chunk's records, decompressed, and where the next one starts.
        chunk: ChunkRecords,
        /// Every channel of the summary was checked (also those of chunks skipped).
        channels_checked: bool,
    },
}

/// Iterator of [`Recording::entries`].
pub struct Entries<'a> {
    path: &'a Path,
    source: Source<'a>,
    /// Channel ids already checked, with their topic and encoding.
    checked: Vec<(u16, Kind, Encoding)>,
    /// The topics decoded and yielded.
    wanted: Vec<Kind>,
    messages: u64,
    done: bool,
    /// The file ends with the closing magic (a finished recording).
    finished: bool,
}

impl Entries<'_> {
    fn failed(&mut self, e: RecordingError) -> Option<Result<Message, RecordingError>> {
        self.done = true;
        Some(Err(e))
    }

    fn check_channel(
        &mut self,
        channel: &mcap::Channel<'_>,
    ) -> Result<(Kind, Encoding), RecordingError> {
        if let Some((_, kind, encoding)) = self.checked.iter().find(|(id, ..)| *id == channel.id) {
            return Ok((*kind, *encoding));
        }
        let kind =
            Kind::from_service(&channel.topic).ok_or_else(|| RecordingError::ForeignChannel {
                path: self.path.to_path_buf(),
                topic: channel.topic.clone(),
            })?;
        let found = match &channel.schema {
            Some(s) => format!("{} ({} / {})", s.name, s.encoding, channel.message_encoding),
            None => format!("none ({})", channel.message_encoding),
        };
        let foreign = |detail: &str| RecordingError::ForeignSchema {
            path: self.path.to_path_buf(),
            topic: channel.topic.clone(),
            found: format!("{found}{detail}"),
            expected: format!(
                "{} (protobuf / protobuf, or jsonschema / json)",
                kind.schema_name()
            ),
        };
        let encoding = channel
            .schema
            .as_ref()
            .filter(|s| s.name == kind.schema_name())
            .and_then(|s| Encoding::of(&s.encoding, &channel.message_encoding))
            .ok_or_else(|| foreign(""))?;
        if let (Encoding::Protobuf, Some(schema)) = (encoding, &channel.schema) {
            kind.check_proto_schema(&schema.data)
                .map_err(|e| foreign(&format!(": {e}")))?;
        }
        self.checked.push((channel.id, kind, encoding));
        Ok((kind, encoding))
    }
}

impl Iterator for Entries<'_> {
    type Item = Result<Entry, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.next_message()? {
                Ok(Message::Decoded(entry)) => return Some(Ok(entry)),
                Ok(Message::Skipped(..)) => continue,
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// One message read: decoded (a wanted topic) or only looked at.
// Moved out at once, never stored: boxing the decoded entry would allocate per message.
#[allow(clippy::large_enum_variant)]
pub enum Message {
    /// A message of a wanted topic, decoded.
    Decoded(Entry),
    /// Topic and `publish_time` (the sample's `t_ns`) of a message not decoded.
    Skipped(Kind, u64),
}

/// Iterator of [`Recording::messages`].
pub struct Messages<'a>(Entries<'a>);

impl Iterator for Messages<'_> {
    type Item = Result<Message, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.0.next_message()
    }
}

/// Iterator of [`Recording::headers`]: topic and `t_ns` of every message, not decoded.
pub struct Headers<'a>(Entries<'a>);

impl Iterator for Headers<'_> {
    type Item = Result<(Kind, u64), RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        Some(match self.0.next_message()? {
            Ok(Message::Skipped(kind, t_ns)) => Ok((kind, t_ns)),
            Ok(Message::Decoded(e)) => Ok((e.sample.kind(), e.sample.t_ns())),
            Err(e) => Err(e),
        })
    }
}

impl<'a> Entries<'a> {
    /// The next MCAP message of the source; `Err` for a channel or a structure refused before
    /// any message.
    fn next_raw(&mut self) -> Result<Option<Result<Raw<'a>, McapError>>, RecordingError> {
        match &mut self.source {
            Source::Linear(Ok(stream)) => Ok(stream.next().map(|m| {
                m.map(|m| Raw {
                    channel: m.channel,
                    header: MessageHeader {
                        channel_id: 0,
                        sequence: m.sequence,
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                    },
                    data: RawData::Own(m.data),
                })
            })),
            Source::Linear(Err(detail)) => Err(RecordingError::Corrupt {
                path: self.path.to_path_buf(),
                messages: 0,
                detail: detail.clone(),
            }),
            Source::Indexed {
                summary,
                bytes,
                chunks,
                next,
                chunk,
                channels_checked,
            } => {
                if !*channels_checked {
                    *channels_checked = true;
                    let summary: &Summary = summary;
                    let mut channels: Vec<_> = summary.channels.values().collect();
                    channels.sort_by_key(|c| c.id);
                    for channel in channels {
                        self.check_channel(channel)?;
                    }
                    return self.next_raw();
                }
                let corrupt = |detail: String| RecordingError::Corrupt {
                    path: self.path.to_path_buf(),
                    messages: self.messages,
                    detail,
                };
                loop {
                    match chunk.next_message() {
                        Ok(Some((header, start, end))) => {
                            let channel = summary
                                .channels
                                .get(&header.channel_id)
                                .cloned()
                                .ok_or_else(|| {
                                    corrupt(format!(
                                        "message {} of unknown channel {}",
                                        header.sequence, header.channel_id
                                    ))
                                })?;
                            return Ok(Some(Ok(Raw {
                                channel,
                                header,
                                data: RawData::Chunk(start, end),
                            })));
                        }
                        Ok(None) => {}
                        Err(e) => return Err(corrupt(e)),
                    }
                    let Some(index) = chunks.get(*next) else {
                        return Ok(None);
                    };
                    *next += 1;
                    chunk.load(bytes, index).map_err(corrupt)?;
                }
            }
        }
    }

    /// The next message, decoded if its topic is wanted; `None` at the end.
    fn next_message(&mut self) -> Option<Result<Message, RecordingError>> {
        if self.done {
            return None;
        }
        let next = match self.next_raw() {
            Ok(next) => next,
            Err(e) => return self.failed(e),
        };
        let message = match next {
            None if self.finished => {
                self.done = true;
                return None;
            }
            // The data ended cleanly but the file has no closing magic: cut at a record edge.
            None => {
                let messages = self.messages;
                return self.failed(RecordingError::Truncated {
                    path: self.path.to_path_buf(),
                    messages,
                });
            }
            Some(Err(McapError::UnexpectedEof | McapError::UnexpectedEoc)) => {
                let messages = self.messages;
                return self.failed(RecordingError::Truncated {
                    path: self.path.to_path_buf(),
                    messages,
                });
            }
            Some(Err(e)) => {
                let messages = self.messages;
                return self.failed(RecordingError::Corrupt {
                    path: self.path.to_path_buf(),
                    messages,
                    detail: e.to_string(),
                });
            }
            Some(Ok(m)) => m,
        };
        let (kind, encoding) = match self.check_channel(&message.channel) {
            Ok(checked) => checked,
            Err(e) => return self.failed(e),
        };
        let header = message.header;
        if !self.wanted.contains(&kind) {
            self.messages += 1;
            return Some(Ok(Message::Skipped(kind, header.publish_time)));
        }
        let data: &[u8] = match (&message.data, &self.source) {
            (RawData::Own(data), _) => data,
            (RawData::Chunk(start, end), Source::Indexed { chunk, .. }) => {
                &chunk.records[*start..*end]
            }
            (RawData::Chunk(..), Source::Linear(_)) => &[],
        };
        let decoded = match encoding {
            Encoding::Protobuf => Recorded::decode_proto(kind, data),
            Encoding::Json => Recorded::decode_bytes(kind, data),
        };
        match decoded {
            Ok(sample) => {
                self.messages += 1;
                Some(Ok(Message::Decoded(Entry {
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    sample,
                })))
            }
            Err(source) => self.failed(RecordingError::BadMessage {
                path: self.path.to_path_buf(),
                topic: kind.service(),
                sequence: header.sequence,
                source,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("ssgc-file-{name}-{}.mcap", std::process::id()))
    }

    /// 20 000 steps of ESG with an attitude each, aiding and status now and then.
    fn interleaved(path: &Path) -> Vec<Recorded> {
        interleaved_in(path, Encoding::default())
    }

    fn interleaved_in(path: &Path, encoding: Encoding) -> Vec<Recorded> {
        let mut w =
            RecordingWriter::create_encoded(path, Compression::Zstd, encoding, "test").unwrap();
        let mut written = Vec::new();
        for i in 0..20_000u64 {
            let t_ns = 1_000_000_000 + i * 10_000_000;
            let mut samples = vec![];
            if i % 100 == 0 {
                samples.push(Recorded::Aiding(AidingSample {
                    seq: i / 100,
                    t_ns,
                    lat_rad: 1.0 + i as f64 * 1e-9,
                    ..AidingSample::default()
                }));
            }
            samples.push(Recorded::Esg(EsgSample {
                seq: i,
                t_ns,
                h1_pickoff: [0.0, (i as f64).sin() * 1e-3, 1.0],
                ..EsgSample::default()
            }));
            samples.push(Recorded::Attitude(AttitudeSolution {
                seq: i,
                t_ns,
                heading_rad: i as f64 * 1e-4,
                ..AttitudeSolution::default()
            }));
            if i % 1000 == 999 {
                samples.push(Recorded::Status(StatusSample {
                    seq: i / 1000,
                    t_ns,
                    ..StatusSample::default()
                }));
                w.flush().unwrap();
            }
            for s in samples {
                w.write(&s, t_ns + 1).unwrap();
                written.push(s);
            }
        }
        w.finish().unwrap();
        written
    }

    #[test]
    fn both_encodings_read_back_the_same_samples_and_a_foreign_descriptor_is_refused() {
        let mut read = Vec::new();
        for encoding in [Encoding::Protobuf, Encoding::Json] {
            let path = temp(encoding.message_encoding());
            let written = interleaved_in(&path, encoding);
            let recording = Recording::open(&path).unwrap();
            let summary = recording.summary.as_ref().unwrap();
            for channel in summary.channels.values() {
                assert_eq!(channel.message_encoding, encoding.message_encoding());
                let schema = channel.schema.as_ref().unwrap();
                assert_eq!(schema.encoding, encoding.schema_encoding());
            }
            let mut entries: Vec<Recorded> =
                recording.entries().map(|e| e.unwrap().sample).collect();
            let mut written = written;
            let key = |r: &Recorded| (r.t_ns(), r.kind(), r.seq());
            entries.sort_by_key(key);
            written.sort_by_key(key);
            assert_eq!(entries, written, "{encoding:?}");
            read.push(entries);
            std::fs::remove_file(&path).unwrap();
        }
        assert_eq!(read[0], read[1]);

        // An ESG channel whose descriptor is another message's.
        let path = temp("foreign-descriptor");
        let file = BufWriter::new(File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new().create(file).unwrap();
        let schema = w
            .add_schema(
                Kind::Esg.schema_name(),
                "protobuf",
                &Kind::Imu.schema(Encoding::Protobuf),
            )
            .unwrap();
        let channel = w
            .add_channel(schema, Kind::Esg.service(), "protobuf", &BTreeMap::new())
            .unwrap();
        let mut data = Vec::new();
        EsgSample::default().encode_proto(&mut data);
        let header = MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: 1,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, &data).unwrap();
        w.finish().unwrap();
        drop(w);
        let e = Recording::open(&path)
            .unwrap()
            .entries()
            .next()
            .unwrap()
            .unwrap_err();
        assert!(matches!(e, RecordingError::ForeignSchema { .. }), "{e}");
        assert!(
            e.to_string().contains("no message ssgc.EsgSample.v2"),
            "{e}"
        );
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_damaged_chunk_of_a_finished_file_is_named_corrupt_in_one_line() {
        for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
            let path = temp("damaged-chunk");
            let mut w = RecordingWriter::create(&path, compression, "test").unwrap();
            for i in 0..5_000u64 {
                let esg = EsgSample {
                    seq: i,
                    t_ns: 1_000 + i,
                    h1_pickoff: [0.0, (i as f64).cos(), 1.0],
                    ..EsgSample::default()
                };
                w.write(&Recorded::Esg(esg), i).unwrap();
            }
            w.finish().unwrap();
            let clean = std::fs::read(&path).unwrap();
            let summary = Recording::open(&path).unwrap().summary.unwrap();
            let chunk = &summary.chunk_indexes[0];
            // A byte in the middle of the chunk's data.
            let at = (chunk.chunk_start_offset + chunk.chunk_length / 2) as usize;
            let mut bytes = clean.clone();
            bytes[at] ^= 0x5a;
            std::fs::write(&path, &bytes).unwrap();
            let recording = Recording::open(&path).unwrap();
            assert!(recording.is_indexed());
            let err = recording
                .entries()
                .find_map(Result::err)
                .unwrap_or_else(|| panic!("{compression:?}: the damage went unseen"));
            assert!(matches!(err, RecordingError::Corrupt { .. }), "{err}");
            assert_eq!(err.to_string().lines().count(), 1, "{err}");
            std::fs::remove_file(&path).unwrap();
        }
    }

    #[test]
    fn outputs_have_chunks_of_their_own_and_the_index_reads_what_the_linear_reader_does() {
        let path = temp("layout");
        let written = interleaved(&path);
        let recording = Recording::open(&path).unwrap();
        assert!(recording.is_indexed());
        let summary = recording.summary.as_ref().unwrap();
        let kind_of = |id: &u16| Kind::from_service(&summary.channels[id].topic).unwrap();
        let (mut input_chunks, mut output_chunks) = (0, 0);
        for chunk in &summary.chunk_indexes {
            let outputs: Vec<bool> = chunk
                .message_index_offsets
                .keys()
                .map(|id| kind_of(id).is_output())
                .collect();
            assert!(
                outputs.iter().all(|o| *o) || outputs.iter().all(|o| !*o),
                "a chunk mixes inputs and outputs"
            );
            if outputs[0] {
                output_chunks += 1;
            } else {
                input_chunks += 1;
            }
        }
        assert!(
            input_chunks > 1 && output_chunks > 1,
            "{input_chunks} {output_chunks}"
        );

        // The index reads the inputs, and every topic, as the linear reader does.
        let linear = Recording {
            path: path.clone(),
            bytes: recording.bytes.clone(),
            summary: None,
        };
        let read = |r: &Recording, kinds: &[Kind]| -> Vec<Recorded> {
            r.entries_of(kinds).map(|e| e.unwrap().sample).collect()
        };
        let inputs = read(&recording, &Kind::INPUTS);
        assert_eq!(inputs, read(&linear, &Kind::INPUTS));
        let expected: Vec<Recorded> = written
            .iter()
            .copied()
            .filter(|s| Kind::INPUTS.contains(&s.kind()))
            .collect();
        assert_eq!(inputs, expected, "the inputs in their written order");
        let mut every = read(&recording, &Kind::ALL);
        let mut every_linear = read(&linear, &Kind::ALL);
        assert_eq!(every.len(), written.len());
        every.sort_by_key(|s| (s.t_ns(), s.kind().service()));
        every_linear.sort_by_key(|s| (s.t_ns(), s.kind().service()));
        assert_eq!(every, every_linear);
        let headers: Vec<_> = recording.headers_of(&[Kind::Attitude]).collect();
        assert_eq!(
            headers.len(),
            20_020,
            "the output chunks: attitudes and status only"
        );

        // A torn copy (no summary) is read linearly up to its tear.
        let torn = temp("layout-torn");
        std::fs::write(&torn, &recording.bytes[..recording.bytes.len() / 2]).unwrap();
        let torn_recording = Recording::open(&torn).unwrap();
        assert!(!torn_recording.is_indexed());
        let mut n = 0;
        for e in torn_recording.entries_of(&Kind::INPUTS) {
            match e {
                Ok(e) => {
                    assert_eq!(e.sample, expected[n]);
                    n += 1;
                }
                Err(RecordingError::Truncated { .. }) => break,
                Err(e) => panic!("{e}"),
            }
        }
        assert!(n > 1000, "{n}");
        std::fs::remove_file(&path).ok();
        std::fs::remove_file(&torn).ok();
    }
}
