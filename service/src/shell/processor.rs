//! The bus around the [`Pipeline`], the same whatever the wait strategy. One cycle:
//!
//! 1. while an ESG sample is available (at most [`MAX_BATCH`]): take it, drain `ssgc/aiding` into the pipeline,
//!    take `ssgc/imu` up to the sample's time, then give it the ESG sample; its attitude is
//!    published, its estimate row written, its checkpoint saved;
//! 2. a reported ESG deadline → the pipeline's `ESG_STALE` attitude during an outage; a
//!    reported aiding deadline → `AIDING_STALE` on the following attitudes;
//! 3. control requests; 4. the status when due; 5. late joiners (`update_connections`) and the
//!    periodic CSV flush.
//!
//! While `ssgc/attitude` has no subscriber (a lockstep run that only writes `estimate.csv`) the
//! attitudes of a batch are not sent and their heading σ is deferred: only the batch's last
//! attitude is published, with its σ, so that the history (the latest value) stays current and
//! a late subscriber is connected by it. With a subscriber every attitude is sent, as before.
//!
//! The clock is CLOCK_MONOTONIC, read here and passed in. Nothing here allocates per step;
//! the only blocking calls are the bus's.
//!
//! The aiding is drained *after* the ESG sample is taken: a producer publishes the aiding of a
//! step before its ESG sample, so once the ESG sample is here its aiding is too, and the core
//! sees the same sequence whatever the timing (draining before the ESG `receive` would race
//! with a producer publishing both in between). The IMU sample of a step is published before
//! its ESG sample too; `ssgc/imu` is read only while the pipeline wants more for the step
//! (`Pipeline::wants_imu`), so it never runs ahead of the ESG samples being processed.

use std::path::PathBuf;

use bus_schema::ports::PubSubService;
use bus_schema::qos::Topic;
use bus_schema::{monotonic_ns, AttitudeSolution};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;
use iceoryx2::service::port_factory::PortFactory;

use crate::core::estimator::{Prior, StartMode, StateError};
use crate::files::checkpoint::Checkpoint;
use crate::files::estimate_csv::{EstimateCsv, EstimateCsvError, EstimateRow};
use crate::files::{Calibration, CalibrationError, ServiceConfig};
use crate::pipeline::{Pipeline, Sink, Stopwatch};
use crate::shell::bus::{Bus, BusError};
use crate::shell::origin::OriginLock;

/// What woke the loop, besides data (which every cycle looks for anyway).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Wake {
    /// The ESG deadline was reported missed.
    pub esg_deadline: bool,
    /// The aiding deadline was reported missed.
    pub aiding_deadline: bool,
    /// The status is due.
    pub status: bool,
}

/// CLOCK_MONOTONIC, timing the core's steps.
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl Stopwatch for Monotonic {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

/// The service between start-up and shutdown: the pipeline and its outputs.
pub struct Processor {
    pipeline: Pipeline<Monotonic>,
    out: Outputs,
    /// The publishers `ssgc/esg` and `ssgc/aiding` are taken from (one producer per stream).
    esg_origin: OriginLock,
    aiding_origin: OriginLock,
    imu_origin: OriginLock,
    /// The last [`Processor::poll_inputs`] stopped at [`MAX_BATCH`]: samples may be waiting.
    backlog: bool,
}

/// ESG samples one [`Processor::poll_inputs`] takes at most, so that a producer that keeps the
/// queue full (lockstep) still leaves the loop its control requests, status, signals and
/// housekeeping between batches (256 steps: well under a millisecond).
pub const MAX_BATCH: u64 = 256;

/// What the pipeline's results go to besides the bus.
struct Outputs {
    calibration_out: PathBuf,
    csv: Option<EstimateCsv>,
    csv_error: Option<EstimateCsvError>,
    checkpoint: Option<CheckpointFile>,
    attitude_seq: u64,
    status_seq: u64,
    /// `ssgc/attitude` had a subscriber at the start of the batch: send every attitude.
    attitude_wanted: bool,
    /// The latest attitude not sent (nobody subscribed), published at the batch's end.
    held_back: Option<AttitudeSolution>,
}

/// The `--checkpoint` file and how its writes went.
struct CheckpointFile {
    path: PathBuf,
    failures: u64,
    written: u64,
}

/// The sink of one call into the pipeline.
struct BusSink<'a> {
    bus: &'a Bus,
    out: &'a mut Outputs,
}

impl Processor {
    /// A processor for `config`, starting the core from `prior` in `start_mode`.
    pub fn new(
        config: ServiceConfig,
        prior: Prior,
        start_mode: StartMode,
        calibration_out: PathBuf,
        csv: Option<EstimateCsv>,
    ) -> Self {
        Self {
            pipeline: Pipeline::with_stopwatch(
                config,
                prior,
                start_mode,
                monotonic_ns(),
                Monotonic,
            ),
            out: Outputs {
                calibration_out,
                csv,
                csv_error: None,
                checkpoint: None,
                attitude_seq: 0,
                status_seq: 0,
                attitude_wanted: true,
                held_back: None,
            },
            esg_origin: OriginLock::default(),
            aiding_origin: OriginLock::default(),
            imu_origin: OriginLock::default(),
            backlog: false,
        }
    }

    /// Writes checkpoints to `path` (every `runtime.checkpoint_interval_s` and at shutdown).
    pub fn set_checkpoint_file(&mut self, path: PathBuf) {
        self.pipeline.enable_checkpoints();
        self.out.checkpoint = Some(CheckpointFile {
            path,
            failures: 0,
            written: 0,
        });
    }

    /// Continues from `cp`; call after [`Processor::set_checkpoint_file`], before the first
    /// cycle.
    pub fn resume(&mut self, cp: Checkpoint) -> Result<(), StateError> {
        self.pipeline.resume(cp)
    }

    /// How many checkpoints this run wrote.
    pub fn checkpoints_written(&self) -> u64 {
        self.out.checkpoint.as_ref().map_or(0, |c| c.written)
    }

    /// The pipeline.
    pub fn pipeline(&self) -> &Pipeline<Monotonic> {
        &self.pipeline
    }

    /// See [`Pipeline::warm_up`].
    pub fn warm_up(&mut self) {
        self.pipeline.warm_up();
    }

    /// The config.
    pub fn config(&self) -> &ServiceConfig {
        self.pipeline.config()
    }

    /// One cycle (see the module documentation); returns how many ESG samples it took.
    pub fn cycle(&mut self, bus: &Bus, wake: Wake) -> Result<u64, BusError> {
        let taken = self.poll_inputs(bus)?;
        let now = monotonic_ns();
        let mut sink = BusSink {
            bus,
            out: &mut self.out,
        };
        if wake.esg_deadline {
            self.pipeline.esg_deadline(now, &mut sink)?;
            self.publish_held_back(bus)?;
        }
        if wake.aiding_deadline {
            self.pipeline.aiding_deadline(now);
        }
        self.serve_control(bus)?;
        if wake.status {
            self.publish_status(bus)?;
        }
        self.housekeeping(bus, now)?;
        Ok(taken)
    }

    /// Processes the available ESG samples, at most [`MAX_BATCH`], each after draining the
    /// aiding; returns how many ESG samples were taken.
    pub fn poll_inputs(&mut self, bus: &Bus) -> Result<u64, BusError> {
        let wanted = bus
            .attitude_service
            .dynamic_config()
            .number_of_subscribers()
            > 0;
        self.out.attitude_wanted = wanted;
        self.pipeline.defer_sigma(!wanted);
        let taken = self.take_inputs(bus);
        // Also after an error: what was answered reaches the history.
        self.publish_held_back(bus)?;
        taken
    }

    /// The attitude held back by the last batch, if any, with its σ; notifies.
    fn publish_held_back(&mut self, bus: &Bus) -> Result<(), BusError> {
        let Some(mut a) = self.out.held_back.take() else {
            return Ok(());
        };
        let sigma = self.pipeline.settle_sigma();
        if a.heading_sigma_rad.is_nan() {
            a.heading_sigma_rad = sigma;
        }
        self.out.send_attitude(bus, a)
    }

    fn take_inputs(&mut self, bus: &Bus) -> Result<u64, BusError> {
        let mut taken = 0;
        self.backlog = false;
        loop {
            if taken == MAX_BATCH {
                self.backlog = true;
                return Ok(taken);
            }
            let received = bus.esg.receive().map_err(|source| BusError::Receive {
                service: bus_schema::qos::ESG_SERVICE,
                source,
            })?;
            self.drain_aiding(bus)?;
            let Some(sample) = received else {
                self.take_imu(bus, u64::MAX)?;
                return Ok(taken);
            };
            let (origin, esg) = (sample.origin(), *sample.payload());
            drop(sample);
            taken += 1;
            if !self
                .esg_origin
                .check_on(&bus.esg_service, origin)
                .is_accepted()
            {
                self.pipeline.reject_foreign("ESG", esg.seq);
                continue; // not ours: nothing answered, nothing changed
            }
            self.take_imu(bus, esg.t_ns)?;
            let mut sink = BusSink {
                bus,
                out: &mut self.out,
            };
            // A rejection is counted and logged by the pipeline.
            let _ = self
                .pipeline
                .esg(&esg, origin.value(), monotonic_ns(), &mut sink)?;
        }
    }

    /// Whether the last [`Processor::poll_inputs`] left samples (it stopped at [`MAX_BATCH`]):
    /// the next wait should not sleep, as their notification may have been drained already.
    pub fn backlogged(&self) -> bool {
        self.backlog
    }

    /// For clock-driven strategies: which deadlines are due at `now_ns`.
    pub fn due_deadlines(&mut self, now_ns: u64) -> (bool, bool) {
        self.pipeline.due_deadlines(now_ns)
    }

    /// `publish_mono_ns` of the last accepted ESG sample (the hybrid strategy locks onto it).
    pub fn last_esg_publish_mono_ns(&self) -> Option<u64> {
        self.pipeline.last_esg_publish_mono_ns()
    }

    /// Writes the checkpoint at shutdown, flushes the estimate file and logs the run's
    /// totals; the first CSV error, if any.
    pub fn finish(mut self) -> Result<(), EstimateCsvError> {
        let mut sink = FileSink(&mut self.out);
        self.pipeline.finish(&mut sink);
        let out = &mut self.out;
        if let Some(mut csv) = out.csv.take() {
            if let Err(e) = csv.flush() {
                out.csv_error.get_or_insert(e);
            }
        }
        out.csv_error.take().map_or(Ok(()), Err)
    }

    fn drain_aiding(&mut self, bus: &Bus) -> Result<(), BusError> {
        loop {
            match next_accepted(&bus.aiding, &bus.aiding_service, &mut self.aiding_origin)? {
                Taken::Empty => return Ok(()),
                Taken::Foreign(s) => self.pipeline.reject_foreign("aiding", s.seq),
                // A rejection is counted and logged by the pipeline.
                Taken::Sample(s, origin) => {
                    let _ = self.pipeline.aiding(&s, origin, monotonic_ns());
                }
            }
        }
    }

    /// Takes `ssgc/imu` into the pipeline while it wants more for the ESG step of `t_ns`.
    fn take_imu(&mut self, bus: &Bus, t_ns: u64) -> Result<(), BusError> {
        while self.pipeline.wants_imu(t_ns) {
            match next_accepted(&bus.imu, &bus.imu_service, &mut self.imu_origin)? {
                Taken::Empty => return Ok(()),
                Taken::Foreign(s) => self.pipeline.reject_foreign("IMU", s.seq),
                // A rejection is counted and logged by the pipeline.
                Taken::Sample(s, origin) => {
                    let _ = self.pipeline.imu(&s, origin, monotonic_ns());
                }
            }
        }
        Ok(())
    }

    /// Answers every pending control request.
    fn serve_control(&mut self, bus: &Bus) -> Result<(), BusError> {
        loop {
            let received = bus.control.receive().map_err(|source| BusError::Receive {
                service: bus_schema::qos::CONTROL_SERVICE,
                source,
            })?;
            let Some(request) = received else {
                return Ok(());
            };
            let mut sink = BusSink {
                bus,
                out: &mut self.out,
            };
            let response = self.pipeline.control(request.payload(), &mut sink);
            if let Err(e) = request.send_copy(response) {
                // The client may have gone away: its loss, not the service's.
                tracing::warn!("cannot answer a control request: {e}");
            }
        }
    }

    fn publish_status(&mut self, bus: &Bus) -> Result<(), BusError> {
        let now = monotonic_ns();
        let mut status = self.pipeline.status(now);
        status.seq = self.out.status_seq;
        status.publish_mono_ns = now;
        status.esg_source = self.esg_origin.source();
        status.aiding_source = self.aiding_origin.source();
        status.imu_source = self.imu_origin.source();
        bus.status
            .send_copy(status)
            .map_err(|source| BusError::Send {
                service: bus_schema::qos::STATUS_SERVICE,
                source,
            })?;
        self.out.status_seq += 1;
        let _ = bus.status_event.notify();
        Ok(())
    }

    fn housekeeping(&mut self, bus: &Bus, now_ns: u64) -> Result<(), BusError> {
        // History (the latest attitude and status) reaches a late subscriber only when the
        // publisher updates its connections.
        let connections = |service| move |source| BusError::Connections { service, source };
        bus.attitude
            .update_connections()
            .map_err(connections(bus_schema::qos::ATTITUDE_SERVICE))?;
        bus.status
            .update_connections()
            .map_err(connections(bus_schema::qos::STATUS_SERVICE))?;
        if let Some(csv) = self.out.csv.as_mut() {
            if let Err(e) = csv.flush_if_due(now_ns) {
                self.out.csv_failed(e);
            }
        }
        Ok(())
    }
}

impl Outputs {
    /// Stamps, sends and notifies `a` (its `seq` set).
    fn send_attitude(&mut self, bus: &Bus, mut a: AttitudeSolution) -> Result<(), BusError> {
        a.publish_mono_ns = monotonic_ns();
        debug_assert!(a.validate().is_ok(), "{a:?}");
        bus.attitude.send_copy(a).map_err(|source| BusError::Send {
            service: bus_schema::qos::ATTITUDE_SERVICE,
            source,
        })?;
        // A wake-up hint for waiting clients; a failure only delays them.
        let _ = bus.attitude_event.notify();
        Ok(())
    }

    fn csv_failed(&mut self, e: EstimateCsvError) {
        tracing::error!("{e}: the estimate CSV is closed, the service goes on");
        self.csv = None;
        self.csv_error.get_or_insert(e);
    }

    fn estimate(&mut self, row: &EstimateRow<'_>) {
        let Some(csv) = self.csv.as_mut() else {
            return;
        };
        if let Err(e) = csv.write(row) {
            self.csv_failed(e);
        }
    }

    /// Writes `cp` (atomic, fsync'd); a failure is logged (1st, 2nd, 4th…) and the service
    /// goes on. Synchronous (a few kB): a step right after it may be over budget.
    fn checkpoint(&mut self, mut cp: Checkpoint, why: &'static str) {
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        cp.written_utc_ns = bus_schema::utc_now_ns();
        let t_ns = cp.estimator.last_t_ns.unwrap_or(0);
        match cp.save(&c.path) {
            Ok(()) => {
                c.written += 1;
                let mode = crate::pipeline::modes::name(cp.estimator.mode);
                let updates = cp.estimator.counters.updates;
                if why != "periodic" || c.written.is_power_of_two() {
                    tracing::info!(
                        "checkpoint {} written ({why}, #{}): t_ns {t_ns}, mode {mode}, \
                         {updates} updates",
                        c.path.display(),
                        c.written
                    );
                } else {
                    tracing::debug!("checkpoint written: t_ns {t_ns}");
                }
            }
            Err(e) => {
                c.failures += 1;
                if c.failures.is_power_of_two() {
                    tracing::warn!("{e} ({} failures so far); the service goes on", c.failures);
                }
            }
        }
    }

    fn save_calibration(&mut self, c: &Calibration) -> Result<String, CalibrationError> {
        c.save(&self.calibration_out)?;
        Ok(format!("saved {}", self.calibration_out.display()))
    }
}

impl Sink for BusSink<'_> {
    type Error = BusError;

    fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), BusError> {
        let mut a = *a;
        a.seq = self.out.attitude_seq;
        self.out.attitude_seq += 1;
        if !self.out.attitude_wanted {
            self.out.held_back = Some(a);
            return Ok(());
        }
        self.out.send_attitude(self.bus, a)
    }

    fn estimate(&mut self, row: &EstimateRow<'_>) -> Result<(), BusError> {
        self.out.estimate(row);
        Ok(())
    }

    fn checkpoint(&mut self, cp: Checkpoint, why: &'static str) {
        self.out.checkpoint(cp, why);
    }

    fn save_calibration(&mut self, c: &Calibration) -> Result<String, CalibrationError> {
        self.out.save_calibration(c)
    }
}

/// The sink at shutdown, when the bus is no longer served: files only.
struct FileSink<'a>(&'a mut Outputs);

impl Sink for FileSink<'_> {
    type Error = core::convert::Infallible;

    fn attitude(&mut self, _: &AttitudeSolution) -> Result<(), Self::Error> {
        Ok(())
    }

    fn estimate(&mut self, row: &EstimateRow<'_>) -> Result<(), Self::Error> {
        self.0.estimate(row);
        Ok(())
    }

    fn checkpoint(&mut self, cp: Checkpoint, why: &'static str) {
        self.0.checkpoint(cp, why);
    }

    fn save_calibration(&mut self, c: &Calibration) -> Result<String, CalibrationError> {
        self.0.save_calibration(c)
    }
}

/// One sample taken by [`next_accepted`].
enum Taken<T> {
    /// Nothing pending.
    Empty,
    /// A sample of another publisher than the locked one (for the pipeline to count).
    Foreign(T),
    /// A sample of the locked publisher, with its publisher id's value.
    Sample(T, u128),
}

/// The next sample of `subscriber`, its publisher checked against `lock`.
fn next_accepted<T: Topic>(
    subscriber: &Subscriber<ipc::Service, T, ()>,
    service: &PubSubService<ipc::Service, T>,
    lock: &mut OriginLock,
) -> Result<Taken<T>, BusError> {
    let received = subscriber.receive().map_err(|source| BusError::Receive {
        service: T::QOS.service,
        source,
    })?;
    let Some(sample) = received else {
        return Ok(Taken::Empty);
    };
    let (origin, s) = (sample.origin(), *sample.payload());
    drop(sample);
    Ok(if lock.check_on(service, origin).is_accepted() {
        Taken::Sample(s, origin.value())
    } else {
        Taken::Foreign(s)
    })
}
