//! Control request-response on `ssgc/control`: set the mode, save the calibration, reset the
//! filter. The client sends a [`ControlRequest`]; the service answers with one
//! [`ControlResponse`]: accepted, or a [`ControlReason`] and a short message.
//!
//! ```
//! use bus_schema::{ControlCommand, ControlReason, ControlRequest, ControlResponse, Mode};
//!
//! // client
//! let request = ControlRequest::new(ControlCommand::SetMode(Mode::Correction));
//! // service
//! let response = match request.validate() {
//!     Ok(ControlCommand::SetMode(mode)) => ControlResponse::accept(mode.name()),
//!     Ok(_) => ControlResponse::reject(ControlReason::NotAllowedInMode, "not now"),
//!     Err(e) => ControlResponse::reject(e.reason(), &e.to_string()),
//! };
//! assert!(response.is_accepted());
//! assert_eq!(response.message(), "correction");
//! ```

use iceoryx2::prelude::ZeroCopySend;

use crate::clock::{monotonic_ns, utc_now_ns};
use crate::payloads::Mode;

/// Command code of [`ControlCommand::SetMode`]; `arg` is the [`Mode`] code.
pub const COMMAND_SET_MODE: u32 = 1;
/// Command code of [`ControlCommand::SaveCalibration`]; `arg` is 0.
pub const COMMAND_SAVE_CALIBRATION: u32 = 2;
/// Command code of [`ControlCommand::ResetFilter`]; `arg` is 0.
pub const COMMAND_RESET_FILTER: u32 = 3;

/// A control request as it travels (code 0 is no command, so zeroed memory is rejected).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("ssgc.ControlRequest.v1")]
pub struct ControlRequest {
    /// Sequence number, +1 per request of a client.
    pub seq: u64,
    /// Wall-clock UTC ns since the Unix epoch when the request was made.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// One of the `COMMAND_*` codes.
    pub command: u32,
    /// Argument of the command (see the `COMMAND_*` codes).
    pub arg: u32,
}

/// A request decoded and checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlCommand {
    /// Switch to calibration or correction (INIT is not commandable).
    SetMode(Mode),
    /// Write the current coefficient and δ̂ estimates to the calibration file.
    SaveCalibration,
    /// Restart the filter from INIT with the a-priori values.
    ResetFilter,
}

/// Why a request cannot be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ControlError {
    /// `command` is no `COMMAND_*` code.
    #[error("unknown command code {code}")]
    UnknownCommand {
        /// The command code.
        code: u32,
    },
    /// `SetMode` with an `arg` that is not the code of calibration or correction.
    #[error("cannot set mode code {arg}: only calibration (1) or correction (2)")]
    InvalidMode {
        /// The argument.
        arg: u32,
    },
    /// A command without argument has `arg` != 0.
    #[error("command {command} takes no argument, got {arg}")]
    UnexpectedArgument {
        /// The command code.
        command: u32,
        /// The argument.
        arg: u32,
    },
}

impl ControlError {
    /// The reason code to answer with.
    pub fn reason(&self) -> ControlReason {
        match self {
            ControlError::UnknownCommand { .. } => ControlReason::UnknownCommand,
            ControlError::InvalidMode { .. } | ControlError::UnexpectedArgument { .. } => {
                ControlReason::InvalidArgument
            }
        }
    }
}

impl ControlRequest {
    /// A request for `command`, stamped with the wall clock and `CLOCK_MONOTONIC`; `seq` is 0.
    pub fn new(command: ControlCommand) -> Self {
        let (command, arg) = match command {
            ControlCommand::SetMode(mode) => (COMMAND_SET_MODE, mode as u32),
            ControlCommand::SaveCalibration => (COMMAND_SAVE_CALIBRATION, 0),
            ControlCommand::ResetFilter => (COMMAND_RESET_FILTER, 0),
        };
        Self {
            seq: 0,
            t_ns: utc_now_ns(),
            publish_mono_ns: monotonic_ns(),
            command,
            arg,
        }
    }

    /// Decodes and checks the request.
    pub fn validate(&self) -> Result<ControlCommand, ControlError> {
        let no_arg = |c| match self.arg {
            0 => Ok(c),
            arg => Err(ControlError::UnexpectedArgument {
                command: self.command,
                arg,
            }),
        };
        match self.command {
            COMMAND_SET_MODE => match Mode::from_u32(self.arg) {
                Some(m @ (Mode::Calibration | Mode::Correction)) => Ok(ControlCommand::SetMode(m)),
                _ => Err(ControlError::InvalidMode { arg: self.arg }),
            },
            COMMAND_SAVE_CALIBRATION => no_arg(ControlCommand::SaveCalibration),
            COMMAND_RESET_FILTER => no_arg(ControlCommand::ResetFilter),
            code => Err(ControlError::UnknownCommand { code }),
        }
    }
}

/// Reason code of a [`ControlResponse`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlReason {
    /// The request was carried out.
    Accepted = 0,
    /// The command code is unknown ([`ControlError::UnknownCommand`]).
    UnknownCommand = 1,
    /// The argument is invalid ([`ControlError::InvalidMode`], `UnexpectedArgument`).
    InvalidArgument = 2,
    /// The command is valid but not in the current mode (e.g. SaveCalibration in INIT).
    NotAllowedInMode = 3,
    /// The command was tried and failed (e.g. the calibration file could not be written).
    Failed = 4,
}

impl ControlReason {
    /// The reason with this code, if any.
    pub fn from_u32(code: u32) -> Option<ControlReason> {
        [
            ControlReason::Accepted,
            ControlReason::UnknownCommand,
            ControlReason::InvalidArgument,
            ControlReason::NotAllowedInMode,
            ControlReason::Failed,
        ]
        .into_iter()
        .find(|r| *r as u32 == code)
    }

    /// Snake-case name for logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            ControlReason::Accepted => "accepted",
            ControlReason::UnknownCommand => "unknown_command",
            ControlReason::InvalidArgument => "invalid_argument",
            ControlReason::NotAllowedInMode => "not_allowed_in_mode",
            ControlReason::Failed => "failed",
        }
    }
}

/// Capacity of [`ControlResponse::message`], bytes of UTF-8.
pub const CONTROL_MESSAGE_LEN: usize = 96;

/// The service's answer to one request.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("ssgc.ControlResponse.v1")]
pub struct ControlResponse {
    /// 1 if the request was carried out, else 0.
    pub accepted: u32,
    /// [`ControlReason`] code.
    pub reason_code: u32,
    /// UTF-8 text, NUL-padded (see [`ControlResponse::message`]).
    pub message: [u8; CONTROL_MESSAGE_LEN],
}

impl Default for ControlResponse {
    fn default() -> Self {
        Self {
            accepted: 0,
            reason_code: ControlReason::Failed as u32,
            message: [0; CONTROL_MESSAGE_LEN],
        }
    }
}

impl core::fmt::Debug for ControlResponse {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ControlResponse")
            .field("accepted", &self.accepted)
            .field("reason_code", &self.reason_code)
            .field("message", &self.message())
            .finish()
    }
}

impl ControlResponse {
    /// An acceptance with a message (truncated to fit).
    pub fn accept(message: &str) -> Self {
        let mut r = Self {
            accepted: 1,
            reason_code: ControlReason::Accepted as u32,
            ..Self::default()
        };
        r.set_message(message);
        r
    }

    /// A refusal for `reason` with a message (truncated to fit).
    pub fn reject(reason: ControlReason, message: &str) -> Self {
        let mut r = Self {
            accepted: 0,
            reason_code: reason as u32,
            ..Self::default()
        };
        r.set_message(message);
        r
    }

    /// True if the request was carried out.
    pub fn is_accepted(&self) -> bool {
        self.accepted != 0
    }

    /// The reason, if the code is known.
    pub fn reason(&self) -> Option<ControlReason> {
        ControlReason::from_u32(self.reason_code)
    }

    /// Stores `text`, cut at a character boundary to [`CONTROL_MESSAGE_LEN`] bytes.
    pub fn set_message(&mut self, text: &str) {
        let mut len = text.len().min(CONTROL_MESSAGE_LEN);
        while !text.is_char_boundary(len) {
            len -= 1;
        }
        self.message = [0; CONTROL_MESSAGE_LEN];
        self.message[..len].copy_from_slice(&text.as_bytes()[..len]);
    }

    /// The text up to the first NUL (its valid UTF-8 prefix, should a peer send bad bytes).
    pub fn message(&self) -> &str {
        let end = self
            .message
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(CONTROL_MESSAGE_LEN);
        let bytes = &self.message[..end];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            // The prefix up to valid_up_to() is valid UTF-8: this cannot fail.
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_round_trip_and_bad_ones_have_reasons() {
        for c in [
            ControlCommand::SetMode(Mode::Calibration),
            ControlCommand::SetMode(Mode::Correction),
            ControlCommand::SaveCalibration,
            ControlCommand::ResetFilter,
        ] {
            assert_eq!(ControlRequest::new(c).validate(), Ok(c));
        }
        let raw = |command, arg| ControlRequest {
            command,
            arg,
            ..ControlRequest::default()
        };
        assert_eq!(
            raw(0, 0).validate(),
            Err(ControlError::UnknownCommand { code: 0 })
        );
        assert_eq!(
            raw(COMMAND_SET_MODE, 0).validate(),
            Err(ControlError::InvalidMode { arg: 0 })
        );
        assert_eq!(
            raw(COMMAND_SET_MODE, 3).validate(),
            Err(ControlError::InvalidMode { arg: 3 })
        );
        let e = raw(COMMAND_RESET_FILTER, 1).validate().unwrap_err();
        assert_eq!(e.reason(), ControlReason::InvalidArgument);
        assert_eq!(
            raw(99, 0).validate().unwrap_err().reason(),
            ControlReason::UnknownCommand
        );
    }

    #[test]
    fn message_is_truncated_at_a_char_boundary() {
        let long = "é".repeat(60); // 120 bytes
        let r = ControlResponse::reject(ControlReason::Failed, &long);
        assert_eq!(r.message(), "é".repeat(48));
        assert_eq!(r.reason(), Some(ControlReason::Failed));
        assert!(!r.is_accepted());
        let mut r = ControlResponse::accept("ok");
        r.message[2] = 0xff;
        r.message[3] = b'x';
        assert_eq!(r.message(), "ok");
        assert!(format!("{r:?}").contains("\"ok\""));
    }
}
