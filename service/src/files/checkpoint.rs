//! The checkpoint file (`--checkpoint FILE`): the core's full state and the run's time origin,
//! so that a restarted service continues exactly where the last checkpoint stood.
//!
//! Layout (little-endian): the magic `SSGCCKPT`, the format version (u32), the payload length
//! (u64), the CRC-32 of the payload (u32), then the payload: [`Checkpoint`] in bincode 2
//! (standard configuration). Written atomically (temporary file, fsync, rename, fsync of the
//! directory). A file that is truncated, of another magic or version, fails its checksum or
//! its decoding, holds an unusable state, or is future-dated (its time of validity more than a
//! day after the wall clock at load) is refused with one line naming the file and the problem.
//!
//! ```
//! use ssgc_service::core::estimator::{Estimator, Prior};
//! use ssgc_service::files::checkpoint::Checkpoint;
//!
//! let cp = Checkpoint { estimator: Estimator::new(Prior::default()).export_state(),
//!                       first_t_ns: None, written_utc_ns: 0 };
//! let bytes = cp.to_bytes().unwrap();
//! let back = Checkpoint::from_bytes(&bytes, "cp.bin".as_ref()).unwrap();
//! assert_eq!(back.to_bytes().unwrap(), bytes);
//! assert!(Checkpoint::from_bytes(&bytes[..10], "cp.bin".as_ref()).is_err());
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::core::estimator::{EstimatorState, StateError};

/// The first bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"SSGCCKPT";
/// The format version this build writes and reads.
/// 2: the degraded-heading and lockout-recovery state (mean heading, gated run).
/// 3: the interval the held F has run (`CovarianceState::held_s`).
/// 4: the consider block of the vertical's tilt (`CovarianceState::consider`).
/// 5: the vertical's heading at that block's last feed (`CovarianceState::consider_heading`).
pub const CHECKPOINT_VERSION: u32 = 5;
/// Magic, version, length, CRC.
const HEADER_LEN: usize = 8 + 4 + 8 + 4;
/// Largest payload accepted (a state is about 5 kB).
const MAX_PAYLOAD: usize = 1 << 20;
/// A checkpoint whose time of validity is later than the wall clock plus this is refused.
pub const MAX_FUTURE_NS: u64 = 86_400 * 1_000_000_000;

/// What a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The core's full state; its `last_t_ns` is the time of validity.
    pub estimator: EstimatorState,
    /// `t_ns` of the run's first ESG sample (the origin of `filter.switch_to_correction_at_s`).
    pub first_t_ns: Option<u64>,
    /// Wall clock (UTC ns) when written.
    pub written_utc_ns: u64,
}

/// Why a checkpoint cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file does not exist (a first start: the service creates it).
    #[error("{}: no such checkpoint", path.display())]
    NotFound {
        /// The file.
        path: PathBuf,
    },
    /// Reading or writing failed.
    #[error("{}: cannot {action} the checkpoint: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// "read" or "write".
        action: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// Shorter than its header or its declared payload.
    #[error("{}: truncated checkpoint ({len} bytes, {expected} expected)", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Its length.
        len: usize,
        /// The length its header announces (or the header's).
        expected: usize,
    },
    /// Not a checkpoint (wrong magic), or longer than its header says.
    #[error("{}: not an ssgc checkpoint ({reason})", path.display())]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
    },
    /// Written by a build with another format.
    #[error("{}: checkpoint format version {found} is not supported (this build reads {CHECKPOINT_VERSION})", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
    },
    /// The payload does not match its CRC-32.
    #[error("{}: checkpoint checksum mismatch (CRC-32 {found:08x}, header says {expected:08x})", path.display())]
    Checksum {
        /// The file.
        path: PathBuf,
        /// CRC of the payload read.
        found: u32,
        /// CRC in the header.
        expected: u32,
    },
    /// The payload does not decode (or, writing, does not encode).
    #[error("{}: checkpoint payload does not decode: {message}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// The state decodes but cannot be a core.
    #[error("{}: checkpoint state unusable: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Why.
        source: StateError,
    },
    /// Its time of validity is after the wall clock plus a day.
    #[error("{}: checkpoint is future-dated (t_ns {t_ns}, wall clock {now_ns})", path.display())]
    FutureDated {
        /// The file.
        path: PathBuf,
        /// Its time of validity.
        t_ns: u64,
        /// The wall clock at load.
        now_ns: u64,
    },
}

impl Checkpoint {
    /// The file's bytes: header and payload.
    pub fn to_bytes(&self) -> Result<Vec<u8>, bincode::error::EncodeError> {
        let payload = bincode::serde::encode_to_vec(self, bincode::config::standard())?;
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// A checkpoint from the file's bytes (`path` for the messages); checks header, length,
    /// checksum and decoding, not the state's contents.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
        let path = || path.to_path_buf();
        if bytes.len() < HEADER_LEN {
            if !bytes.is_empty() && !MAGIC.starts_with(&bytes[..bytes.len().min(8)]) {
                return Err(CheckpointError::NotACheckpoint {
                    path: path(),
                    reason: "wrong magic",
                });
            }
            return Err(CheckpointError::Truncated {
                path: path(),
                len: bytes.len(),
                expected: HEADER_LEN,
            });
        }
        let (header, payload) = bytes.split_at(HEADER_LEN);
        if header[..8] != MAGIC {
            return Err(CheckpointError::NotACheckpoint {
                path: path(),
                reason: "wrong magic",
            });
        }
        let word =
            |at: usize| u32::from_le_bytes(header[at..at + 4].try_into().unwrap_or_default());
        let version = word(8);
        if version != CHECKPOINT_VERSION {
            return Err(CheckpointError::Version {
                path: path(),
                found: version,
            });
        }
        let declared = u64::from_le_bytes(header[12..20].try_into().unwrap_or_default());
        let declared = usize::try_from(declared).unwrap_or(usize::MAX);
        if declared > MAX_PAYLOAD {
            return Err(CheckpointError::NotACheckpoint {
                path: path(),
                reason: "payload length out of range",
            });
        }
        if payload.len() < declared {
            return Err(CheckpointError::Truncated {
                path: path(),
                len: bytes.len(),
                expected: HEADER_LEN + declared,
            });
        }
        if payload.len() > declared {
            return Err(CheckpointError::NotACheckpoint {
                path: path(),
                reason: "trailing bytes after the payload",
            });
        }
        let (found, expected) = (crc32fast::hash(payload), word(20));
        if found != expected {
            return Err(CheckpointError::Checksum {
                path: path(),
                found,
                expected,
            });
        }
        let config = bincode::config::standard().with_limit::<MAX_PAYLOAD>();
        match bincode::serde::decode_from_slice::<Checkpoint, _>(payload, config) {
            Ok((cp, read)) if read == payload.len() => Ok(cp),
            Ok(_) => Err(CheckpointError::Decode {
                path: path(),
                message: "bytes left over".into(),
            }),
            Err(e) => Err(CheckpointError::Decode {
                path: path(),
                message: e.to_string().replace('\n', " "),
            }),
        }
    }

    /// Reads `path`, refusing a checkpoint whose time of validity is later than
    /// `now_utc_ns` + [`MAX_FUTURE_NS`] or whose state cannot be a core.
    pub fn load(path: &Path, now_utc_ns: u64) -> Result<Checkpoint, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| match source.kind() {
            std::io::ErrorKind::NotFound => CheckpointError::NotFound {
                path: path.to_path_buf(),
            },
            _ => CheckpointError::Io {
                path: path.to_path_buf(),
                action: "read",
                source,
            },
        })?;
        let cp = Self::from_bytes(&bytes, path)?;
        if let Some(t_ns) = cp.estimator.last_t_ns {
            if t_ns > now_utc_ns.saturating_add(MAX_FUTURE_NS) {
                return Err(CheckpointError::FutureDated {
                    path: path.to_path_buf(),
                    t_ns,
                    now_ns: now_utc_ns,
                });
            }
        }
        // Decoded but unusable (NaN in P, a non-unit ĥ1…): refused here, not at resume.
        crate::core::estimator::Estimator::from_state(
            esg_model::drift_model::HarmonicDriftModel,
            cp.estimator.clone(),
        )
        .map_err(|source| CheckpointError::Invalid {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(cp)
    }

    /// Writes the checkpoint to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        let bytes = self.to_bytes().map_err(|e| CheckpointError::Decode {
            path: path.to_path_buf(),
            message: format!("cannot encode: {e}"),
        })?;
        super::write_atomically(path, &bytes).map_err(|source| CheckpointError::Io {
            path: path.to_path_buf(),
            action: "write",
            source,
        })
    }
}
