//! The simulator's library facade: per working step the truth, the ESG sample and, every
//! `steps_per_measurement` steps (the first at t = 0), the aiding message. No I/O and no clock:
//! the process shell paces it and publishes.
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use sensors_sim::simulator::Simulator;
//!
//! let text = r#"
//! [time]
//! epoch_utc = "2026-03-20T00:00:00Z"
//! duration_h = 0.001
//! [site]
//! lat_deg = 59.93
//! lon_deg = 30.3
//! [esg]
//! k0 = 3.7
//! k1N = 0.1
//! k2 = -1
//! k3N = 0.2
//! k4 = 3.72
//! k5N = 0.3
//! mu12 = 0.2
//! mu23 = 0.2
//! mu31 = 0.2
//! nu12 = 0.1
//! nu23 = 0.1
//! nu31 = 0.1
//! "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let sim = Simulator::new(&scenario);
//! let steps: Vec<_> = sim.collect();
//! assert_eq!(steps.len(), 360); // 3.6 s at 100 Hz
//! assert_eq!(steps.iter().filter(|s| s.aiding.is_some()).count(), 4); // t = 0, 1, 2, 3 s
//! assert_eq!(steps[0].truth.t_s, 0.0);
//! ```

use crate::imu::{ImuModel, ImuReading};
use crate::scenario::Scenario;
use crate::sensors::{AidingReading, EsgReading, SensorModel};
use crate::truth::{TruthEpoch, TruthModel};

/// What one working step produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimStep {
    /// The truth at this step's instant.
    pub truth: TruthEpoch,
    /// The instrument's sample (`ssgc/esg`).
    pub esg: EsgReading,
    /// The aiding message (`ssgc/aiding`), at the measurement rate only.
    pub aiding: Option<AidingReading>,
    /// The IMU increments over the period ending here (`ssgc/imu`): grades `mems` and `fog`,
    /// from the second step on.
    pub imu: Option<ImuReading>,
}

impl SimStep {
    /// Whether this step is a measurement instant (aiding, and `ssgc/truth` / truth.csv row).
    pub fn is_measurement(&self) -> bool {
        self.aiding.is_some()
    }
}

/// Truth + sensors, stepped at the working rate over the scenario's duration:
/// `working_steps()` steps, at t = k · dT for k = 0 … working_steps − 1.
#[derive(Debug, Clone)]
pub struct Simulator {
    truth: TruthModel,
    sensors: SensorModel,
    /// `None` with `grade = "given"`.
    imu: Option<ImuModel>,
    imu_reading: Option<ImuReading>,
    steps_per_measurement: u64,
    working_steps: u64,
    next_index: u64,
    /// Steps until the next aiding message (0: this step).
    steps_to_measurement: u64,
}

impl Simulator {
    /// A simulator at the scenario epoch, seeded from `scenario.seed` (set that field to
    /// override the seed, e.g. from `--seed`).
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            truth: TruthModel::new(scenario),
            sensors: SensorModel::new(scenario),
            imu: ImuModel::new(scenario),
            imu_reading: None,
            steps_per_measurement: scenario.steps_per_measurement().max(1),
            working_steps: scenario.working_steps(),
            next_index: 0,
            steps_to_measurement: 0,
        }
    }

    /// The next working step, or `None` after the last one. Allocation-free.
    pub fn next_step(&mut self) -> Option<SimStep> {
        let (truth, esg, aiding) = self.advance()?;
        let truth = *truth;
        Some(SimStep {
            truth,
            esg,
            aiding,
            imu: self.imu_reading,
        })
    }

    /// [`Simulator::next_step`] with the truth borrowed from the model, not copied (it is a
    /// large struct; in-process runs need it only at measurement instants).
    pub fn advance(&mut self) -> Option<(&TruthEpoch, EsgReading, Option<AidingReading>)> {
        if self.next_index >= self.working_steps {
            return None;
        }
        if self.next_index != 0 {
            self.truth.step();
        }
        let truth = self.truth.epoch();
        if let Some(imu) = &mut self.imu {
            self.imu_reading = imu.advance(self.truth.motion(), truth);
        }
        let esg = self.sensors.esg(truth);
        let aiding = if self.steps_to_measurement == 0 {
            self.steps_to_measurement = self.steps_per_measurement;
            Some(self.sensors.aiding(truth))
        } else {
            None
        };
        self.steps_to_measurement -= 1;
        self.next_index += 1;
        Some((truth, esg, aiding))
    }

    /// The IMU increments of the last step produced (`None` with `grade = "given"` and at the
    /// first step).
    pub fn imu(&self) -> Option<&ImuReading> {
        self.imu_reading.as_ref()
    }

    /// Working steps of the whole run.
    pub fn working_steps(&self) -> u64 {
        self.working_steps
    }

    /// Working steps per aiding message.
    pub fn steps_per_measurement(&self) -> u64 {
        self.steps_per_measurement
    }

    /// Steps produced so far.
    pub fn steps_done(&self) -> u64 {
        self.next_index
    }

    /// The truth model (its current epoch is the last step produced).
    pub fn truth(&self) -> &TruthModel {
        &self.truth
    }
}

impl Iterator for Simulator {
    type Item = SimStep;

    fn next(&mut self) -> Option<SimStep> {
        self.next_step()
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = usize::try_from(self.working_steps - self.next_index).unwrap_or(usize::MAX);
        (left, Some(left))
    }
}

impl ExactSizeIterator for Simulator {}
