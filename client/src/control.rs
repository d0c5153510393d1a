//! `ssgc mode calibration|correction`, `ssgc save-calibration`, `ssgc reset`: one
//! [`ControlRequest`] over `ssgc/control` (request-response), then a notification on
//! `ssgc/control/event` so that the service's WaitSet wakes up (bus-schema's design), and at
//! most [`RESPONSE_TIMEOUT`] of waiting for the answer.
//!
//! Exit 0 accepted, 1 rejected, 2 no service (no `ssgc/control`, no server on it, or no answer).
//!
//! ```no_run
//! use bus_schema::{ControlCommand, Mode};
//! # fn main() -> Result<(), ssgc_client::control::ControlFailure> {
//! let node = ssgc_client::bus::client_node()?;
//! let response = ssgc_client::control::request(
//!     &node,
//!     ControlCommand::SetMode(Mode::Correction),
//!     ssgc_client::control::RESPONSE_TIMEOUT,
//! )?;
//! println!("accepted: {}", response.is_accepted());
//! # Ok(())
//! # }
//! ```

use std::time::{Duration, Instant};

use bus_schema::ports::{self, ControlService, OpenError};
use bus_schema::{qos, ControlCommand, ControlRequest, ControlResponse};
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;

use crate::bus::{client_node, POLL_PAUSE};
use crate::exit::{self, Failure};

/// Longest wait for the service's answer.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_secs(2);

/// Why a control request got no answer.
#[derive(Debug, thiserror::Error)]
pub enum ControlFailure {
    /// `ssgc/control` does not exist, or has no server: no service on the bus.
    #[error("no gyrocompass service on the bus ({reason})")]
    NoService {
        /// What was missing.
        reason: &'static str,
    },
    /// The service did not answer in time.
    #[error("no answer from the gyrocompass service within {timeout:?}")]
    NoResponse {
        /// How long the client waited.
        timeout: Duration,
    },
    /// The node or a port could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// `ssgc/control` exists but could not be opened (e.g. another schema version).
    #[error("cannot open {}: {source:?}", qos::CONTROL_SERVICE)]
    OpenControl {
        /// The cause.
        source: RequestResponseOpenError,
    },
    /// The request could not be sent.
    #[error("cannot send the request on {}: {source}", qos::CONTROL_SERVICE)]
    Send {
        /// The cause.
        source: RequestSendError,
    },
    /// The response could not be received.
    #[error("cannot receive the response on {}: {source}", qos::CONTROL_SERVICE)]
    Receive {
        /// The cause.
        source: ReceiveError,
    },
}

impl Failure for ControlFailure {
    fn exit_code(&self) -> u8 {
        match self {
            ControlFailure::NoService { .. } | ControlFailure::NoResponse { .. } => {
                exit::NO_SERVICE
            }
            _ => exit::FAILURE,
        }
    }
}

/// Opens `ssgc/control` only if it exists (a client never creates it).
fn open_existing_control(
    node: &Node<ipc::Service>,
) -> Result<ControlService<ipc::Service>, ControlFailure> {
    let name = ServiceName::new(qos::CONTROL_SERVICE).map_err(|source| OpenError::ServiceName {
        service: qos::CONTROL_SERVICE.to_owned(),
        source,
    })?;
    node.service_builder(&name)
        .request_response::<ControlRequest, ControlResponse>()
        .open()
        .map_err(|source| match source {
            RequestResponseOpenError::DoesNotExist => ControlFailure::NoService {
                reason: "ssgc/control not found",
            },
            source => ControlFailure::OpenControl { source },
        })
}

/// Sends `command` and waits at most `timeout` for the answer.
pub fn request(
    node: &Node<ipc::Service>,
    command: ControlCommand,
    timeout: Duration,
) -> Result<ControlResponse, ControlFailure> {
    let service = open_existing_control(node)?;
    if service.dynamic_config().number_of_servers() == 0 {
        return Err(ControlFailure::NoService {
            reason: "ssgc/control has no server",
        });
    }
    let client = ports::control_client(&service)?;
    let request = ControlRequest {
        seq: 1,
        ..ControlRequest::new(command)
    };
    let pending = client
        .send_copy(request)
        .map_err(|source| ControlFailure::Send { source })?;
    wake_the_service(node);

    let start = Instant::now();
    loop {
        match pending.receive() {
            Ok(Some(response)) => return Ok(*response),
            Ok(None) => {}
            Err(source) => return Err(ControlFailure::Receive { source }),
        }
        if start.elapsed() >= timeout {
            return Err(ControlFailure::NoResponse { timeout });
        }
        std::thread::sleep(POLL_PAUSE);
    }
}

/// Notifies `ssgc/control/event`; a failure only costs latency (the service also polls on its
/// deadlines), so it is logged, not returned.
fn wake_the_service(node: &Node<ipc::Service>) {
    let notified = ports::open_event(node, qos::CONTROL_EVENT, None)
        .and_then(|events| ports::notifier(&events))
        .map(|notifier| notifier.notify());
    match notified {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => tracing::debug!("cannot notify {}: {e:?}", qos::CONTROL_EVENT),
        Err(e) => tracing::debug!("{e}"),
    }
}

/// Runs one control command: prints `accepted: …` or `rejected (reason): …`, returns the exit
/// code (0 accepted, 1 rejected).
pub fn run(command: ControlCommand) -> Result<u8, ControlFailure> {
    let node = client_node()?;
    let response = request(&node, command, RESPONSE_TIMEOUT)?;
    Ok(print_response(&response))
}

/// Prints the answer and returns its exit code.
pub fn print_response(response: &ControlResponse) -> u8 {
    let message = response.message();
    if response.is_accepted() {
        println!("accepted: {message}");
        exit::OK
    } else {
        let reason = response.reason().map_or_else(
            || format!("reason({})", response.reason_code),
            |r| r.name().to_owned(),
        );
        println!("rejected ({reason}): {message}");
        exit::FAILURE
    }
}
