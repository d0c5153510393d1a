//! Independent, reproducible random streams: one ChaCha8 stream per noise source, all from the
//! scenario seed, so that changing one noise level (or switching a source off) never changes
//! the numbers drawn by another.
//!
//! ```
//! use rand::Rng;
//! use sensors_sim::streams::{noise_stream, Stream};
//! let a: u64 = noise_stream(7, Stream::Pickoff).random();
//! let b: u64 = noise_stream(7, Stream::Pickoff).random();
//! let c: u64 = noise_stream(7, Stream::RollPitch).random();
//! assert_eq!(a, b);
//! assert_ne!(a, c);
//! ```

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The noise sources of the simulator; the discriminant is the ChaCha stream number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// ESG pickoff reading (small random rotation).
    Pickoff = 1,
    /// IMU roll and pitch.
    RollPitch = 2,
    /// Accelerometers.
    Accel = 3,
    /// Aiding position.
    Position = 4,
    /// Aiding reference heading.
    RefHeading = 5,
    /// Random walk of the true drift coefficients.
    DriftRandomWalk = 6,
    /// The IMU's draws at start: turn-on biases, scale factors, misalignments.
    ImuCalibration = 7,
    /// The gyros' instability and angle random walk.
    ImuGyro = 8,
    /// The accelerometers' instability and velocity random walk.
    ImuAccel = 9,
}

/// The ChaCha8 generator of `stream` for `seed`.
pub fn noise_stream(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}
