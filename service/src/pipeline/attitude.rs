//! The `AttitudeSolution`s the service publishes: one per ESG sample (solved, initialising, or
//! rejected) and one per missed ESG deadline during an outage. `seq` and `publish_mono_ns` are
//! set when it is sent.
//!
//! | case | heading | flags |
//! |---|---|---|
//! | solved | the step's | `VALID` (+ `AIDING_STALE`, `DEADLINE_MISSED`) |
//! | solved, carried by the IMU | the IMU's (docs/vertical.md §11) | `VALID`, `HEADING_FROM_IMU` |
//! | INIT or no triad | NaN | `HEADING_UNAVAILABLE` |
//! | sample rejected | the last one held | — (`HEADING_UNAVAILABLE` if none yet) |
//! | ESG outage | the last one held | `ESG_STALE` (…) |
//!
//! Roll, pitch and their σ are those of the step's vertical ([`crate::pipeline::vertical`]);
//! `IMU_STALE` is added by the pipeline when the step had no IMU sample of its time.
//!
//! Every one carries `SIMULATED` when the ESG sample it answers (or the last accepted one) was
//! simulated.
//!
//! ```
//! use bus_schema::AttitudeSolution;
//! use ssgc_service::pipeline::attitude::Held;
//!
//! let held = Held::default();
//! let a = held.solution(AttitudeSolution::ESG_STALE);
//! assert!(a.has(AttitudeSolution::HEADING_UNAVAILABLE) && !a.has(AttitudeSolution::VALID));
//! assert!(a.validate().is_ok());
//! ```

use bus_schema::{AttitudeSolution, EsgSample};

use crate::core::estimator::StepOutput;
use crate::core::inputs::VerticalSolution;

/// What the service last knew: repeated when it has nothing new.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// Heading and its σ, rad (NaN before the first solution).
    pub heading: f64,
    /// σ of the heading, rad.
    pub heading_sigma: f64,
    /// Pitch, rad (of the last accepted sample).
    pub pitch: f64,
    /// Roll, rad.
    pub roll: f64,
    /// σ of the pitch, rad (NaN before the first accepted sample).
    pub pitch_sigma: f64,
    /// σ of the roll, rad.
    pub roll_sigma: f64,
    /// Mode code.
    pub mode: u32,
    /// Time of validity of the last accepted sample, UTC ns.
    pub t_ns: u64,
    /// Its `seq`.
    pub source_seq: u64,
    /// Its `publish_mono_ns`.
    pub source_publish_mono_ns: u64,
    /// It carried `EsgSample::SIMULATED`.
    pub simulated: bool,
}

impl Default for Held {
    fn default() -> Self {
        Self {
            heading: f64::NAN,
            heading_sigma: f64::NAN,
            pitch: 0.0,
            roll: 0.0,
            pitch_sigma: f64::NAN,
            roll_sigma: f64::NAN,
            mode: bus_schema::MODE_INIT,
            t_ns: 0,
            source_seq: 0,
            source_publish_mono_ns: 0,
            simulated: false,
        }
    }
}

impl Held {
    /// Remembers the accepted `sample` (its attitude source) and its step's `vertical` in
    /// `mode`.
    pub fn accept(&mut self, sample: &EsgSample, mode: u32, vertical: &VerticalSolution) {
        self.pitch = vertical.pitch;
        self.roll = vertical.roll;
        self.pitch_sigma = vertical.sigma_pitch;
        self.roll_sigma = vertical.sigma_roll;
        self.mode = mode;
        self.t_ns = sample.t_ns;
        self.source_seq = sample.seq;
        self.source_publish_mono_ns = sample.publish_mono_ns;
        self.simulated = sample.has(EsgSample::SIMULATED);
    }

    /// Remembers a solved heading.
    pub fn solved(&mut self, out: &StepOutput) {
        self.heading = out.heading;
        self.heading_sigma = out.heading_sigma;
    }

    /// The held solution with `flags` (VALID never: nothing new was solved).
    pub fn solution(&self, flags: u32) -> AttitudeSolution {
        let mut flags = flags & !AttitudeSolution::VALID;
        if self.heading.is_nan() {
            flags |= AttitudeSolution::HEADING_UNAVAILABLE;
        }
        if self.simulated {
            flags |= AttitudeSolution::SIMULATED;
        }
        AttitudeSolution {
            t_ns: self.t_ns,
            heading_rad: self.heading,
            heading_sigma_rad: self.heading_sigma,
            pitch_rad: self.pitch,
            roll_rad: self.roll,
            pitch_sigma_rad: self.pitch_sigma,
            roll_sigma_rad: self.roll_sigma,
            mode: self.mode,
            flags,
            source_seq: self.source_seq,
            source_publish_mono_ns: self.source_publish_mono_ns,
            ..AttitudeSolution::default()
        }
    }

    /// The held solution stamped as the answer to `sample` (rejected: nothing new solved).
    pub fn for_sample(&self, sample: &EsgSample, flags: u32) -> AttitudeSolution {
        AttitudeSolution {
            t_ns: sample.t_ns,
            source_seq: sample.seq,
            source_publish_mono_ns: sample.publish_mono_ns,
            ..self.solution(flags | simulated(sample))
        }
    }
}

/// The solution of a solved step (its roll and pitch are the core's, those of `vertical`).
pub fn solved(
    sample: &EsgSample,
    out: &StepOutput,
    vertical: &VerticalSolution,
    mode: u32,
    flags: u32,
) -> AttitudeSolution {
    AttitudeSolution {
        t_ns: sample.t_ns,
        heading_rad: out.heading,
        heading_sigma_rad: out.heading_sigma,
        pitch_rad: out.pitch,
        roll_rad: out.roll,
        pitch_sigma_rad: vertical.sigma_pitch,
        roll_sigma_rad: vertical.sigma_roll,
        mode,
        flags: if out.degraded {
            (flags | AttitudeSolution::HEADING_DEGRADED) & !AttitudeSolution::VALID
        } else {
            flags | AttitudeSolution::VALID
        } & !AttitudeSolution::HEADING_UNAVAILABLE
            | simulated(sample),
        source_seq: sample.seq,
        source_publish_mono_ns: sample.publish_mono_ns,
        ..AttitudeSolution::default()
    }
}

/// The solution of an accepted sample without a heading (INIT, no triad).
pub fn unavailable(
    sample: &EsgSample,
    vertical: &VerticalSolution,
    mode: u32,
    flags: u32,
) -> AttitudeSolution {
    AttitudeSolution {
        t_ns: sample.t_ns,
        heading_rad: f64::NAN,
        heading_sigma_rad: f64::NAN,
        pitch_rad: vertical.pitch,
        roll_rad: vertical.roll,
        pitch_sigma_rad: vertical.sigma_pitch,
        roll_sigma_rad: vertical.sigma_roll,
        mode,
        flags: (flags | AttitudeSolution::HEADING_UNAVAILABLE | simulated(sample))
            & !AttitudeSolution::VALID,
        source_seq: sample.seq,
        source_publish_mono_ns: sample.publish_mono_ns,
        ..AttitudeSolution::default()
    }
}

/// `AttitudeSolution::SIMULATED` if `sample` is simulated, else 0.
fn simulated(sample: &EsgSample) -> u32 {
    if sample.has(EsgSample::SIMULATED) {
        AttitudeSolution::SIMULATED
    } else {
        0
    }
}
