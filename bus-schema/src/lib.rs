//! The SSGC bus contract: payloads and their validation, service names, QoS, and the functions
//! that open ports with that QoS, so that the simulator, the service and the client share one
//! source of truth.
//!
//! | module | holds |
//! |---|---|
//! | [`payloads`] | `EsgSample`, `ImuSample`, `AidingSample`, `TruthSample`, `AttitudeSolution`, `StatusSample`, `Mode` |
//! | [`control`] | `ControlRequest` / `ControlResponse` on `ssgc/control` |
//! | [`validate`] | `validate()` of every payload, `ValidationError`, `RejectReason` |
//! | [`sequence`] | `SequenceTracker`: duplicates, time order, gaps |
//! | [`qos`] | service and event names (*contract*), QoS, the `Topic` trait |
//! | [`ports`] | nodes, services and ports opened with that QoS; `init_logging` |
//! | [`lockstep`] | `send_lossless`: no sample lost at `--speed max` |
//! | [`clock`] | `monotonic_ns`, `sleep_until_monotonic_ns`, `utc_now_ns` |
//!
//! A publish-subscribe round trip within one process:
//!
//! ```
//! use bus_schema::{monotonic_ns, ports, AttitudeSolution, Mode};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = ports::node("doc-example")?;
//! let name = format!("doc/{}/attitude", std::process::id());
//! let attitude = ports::open_as::<_, AttitudeSolution>(&node, &name)?;
//! let publisher = ports::publisher(&attitude)?;
//! let subscriber = ports::subscriber(&attitude)?;
//!
//! let solution = AttitudeSolution {
//!     seq: 1,
//!     publish_mono_ns: monotonic_ns(),
//!     heading_rad: 0.52,
//!     mode: Mode::Calibration as u32,
//!     flags: AttitudeSolution::VALID,
//!     ..AttitudeSolution::default()
//! };
//! publisher.send_copy(solution)?;
//! let sample = subscriber.receive()?.expect("one sample");
//! sample.validate()?;
//! assert_eq!(*sample, solution);
//! # Ok(())
//! # }
//! ```

pub mod clock;
pub mod control;
pub mod lockstep;
pub mod payloads;
pub mod ports;
pub mod qos;
pub mod sequence;
pub mod validate;

pub use clock::{monotonic_ns, sleep_until_monotonic_ns, utc_now_ns};
pub use control::{
    ControlCommand, ControlError, ControlReason, ControlRequest, ControlResponse,
    CONTROL_MESSAGE_LEN,
};
pub use payloads::{
    AidingSample, AttitudeSolution, EsgSample, ImuSample, Mode, ModeReason, StatusSample,
    StreamSource, TruthSample, VerticalSource, COEFFICIENT_NAMES, MODE_CALIBRATION,
    MODE_CORRECTION, MODE_INIT,
};
pub use ports::OpenError;
pub use qos::Topic;
pub use sequence::{Gap, SequenceTracker};
pub use validate::{wrap_two_pi, RejectReason, ValidationError};
