//! The per-sample path of the service, with no bus, no clock and no file inside: samples (ESG,
//! aiding, IMU), deadlines and control requests go in, each with the caller's `now_ns`; what is to
//! be published or written comes out through a [`Sink`]. The process shell feeds it from the
//! bus with CLOCK_MONOTONIC; the in-process drive and the tests feed it from the simulator
//! library; a replay or another sensor can feed it the same way.
//!
//! For every ESG sample [`Pipeline::esg`]: validate it and follow the producer's time base
//! (order, gaps, jumps, a restarted publisher), give the vertical the IMU samples up to its
//! time (paired by time of validity), hand the due aiding to the core, step the core
//! (timed by the [`Stopwatch`]), then give the sink the attitude, at a step that applied aiding
//! the estimate row, a view of the step, and a checkpoint when one is due. At the switch to
//! correction the calibration goes to the sink to be saved (ALGORITHMS.md §5.1).
//!
//! | module | holds |
//! |---|---|
//! | [`settings`] | config, calibration → the core's tuning, start mode and a-priori values |
//! | [`convert`] | bus payloads → core inputs |
//! | [`aiding_queue`] | aiding held until the working step it belongs to |
//! | [`imu_pairing`] | IMU samples held until the ESG step of their time of validity |
//! | [`vertical`] | where a step's roll and pitch (and their σ) come from |
//! | [`staleness`] | ESG/aiding/IMU outages: `*_STALE` flags, counted and logged once per outage |
//! | [`time_base`] | ESG order checks; jumps of the producer's clock (restart, stepped clock) |
//! | [`modes`] | mode and mode reason, the timed switch to correction, mode-change logs |
//! | [`attitude`] | the `AttitudeSolution` of a step, a rejected sample or an outage |
//! | [`status`] | the counters and the `StatusSample` |
//! | [`control`] | `ssgc/control` requests → actions and responses |
//! | [`checkpoints`] | when a checkpoint is due; a resumed checkpoint checked at the first sample |
//! | [`heading_rate`] | dψ/dt of the solved headings, for the attitude's heading rate (NMEA ROT) |
//! | [`cycle_stats`] | allocation-free cycle-time histogram |
//!
//! Nothing here allocates per step (tracing formats only on rare events).
//!
//! ```
//! use bus_schema::{AidingSample, AttitudeSolution, EsgSample};
//! use ssgc_service::core::estimator::{Prior, StartMode};
//! use ssgc_service::files::ServiceConfig;
//! use ssgc_service::pipeline::{Pipeline, Sink};
//!
//! /// Keeps the attitudes.
//! #[derive(Default)]
//! struct Attitudes(Vec<AttitudeSolution>);
//!
//! impl Sink for Attitudes {
//!     type Error = std::convert::Infallible;
//!     fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), Self::Error> {
//!         self.0.push(*a);
//!         Ok(())
//!     }
//! }
//!
//! let mut pipeline = Pipeline::new(ServiceConfig::default(), Prior::default(), StartMode::Auto, 0);
//! let mut sink = Attitudes::default();
//! let esg = EsgSample { seq: 0, t_ns: 1_000_000_000, h1_pickoff: [0.0, 0.0, 1.0], ..EsgSample::default() };
//! pipeline.esg(&esg, 1, 0, &mut sink).unwrap().unwrap(); // accepted
//! let bad = EsgSample { seq: 1, t_ns: 1_010_000_000, h1_pickoff: [f64::NAN; 3], ..esg };
//! assert!(pipeline.esg(&bad, 1, 10_000_000, &mut sink).unwrap().is_err()); // rejected, counted
//! // One attitude per sample; without aiding the core is still initialising.
//! assert_eq!(sink.0.len(), 2);
//! assert!(sink.0[0].has(AttitudeSolution::HEADING_UNAVAILABLE));
//! assert_eq!(pipeline.counters().rejected.iter().sum::<u64>(), 1);
//! let aiding = AidingSample { seq: 0, t_ns: 1_020_000_000, ..AidingSample::default() };
//! assert!(pipeline.aiding(&aiding, 1, 20_000_000).is_ok());
//! ```

pub mod aiding_queue;
pub mod attitude;
pub mod checkpoints;
pub mod control;
pub mod convert;
pub mod cycle_stats;
pub mod heading_rate;
pub mod imu_pairing;
pub mod modes;
pub mod settings;
pub mod staleness;
pub mod status;
pub mod time_base;
pub mod vertical;

use heading_rate::HeadingRate;
use imu_pairing::ImuPairing;
use vertical::Vertical;

use bus_schema::{
    AidingSample, AttitudeSolution, ControlRequest, ControlResponse, EsgSample, ImuSample,
    RejectReason, SequenceTracker, StatusSample, ValidationError,
};

use crate::core::estimator::{
    Estimator, FilterTuning, Mode, ModeChange, Prior, SigmaDeferred, StartMode, StateError,
    StepError, StepOutput,
};
use crate::core::inputs::{EsgInput, VerticalSolution};
use crate::files::checkpoint::Checkpoint;
use crate::files::estimate_csv::EstimateRow;
use crate::files::{Calibration, CalibrationError, ServiceConfig};
use aiding_queue::AidingQueue;
use attitude::Held;
use checkpoints::CheckpointSchedule;
use control::Decision;
use convert::{aiding_input, esg_input, imu_input};
use cycle_stats::CycleStats;
use esg_model::drift_model::HarmonicDriftModel;
use modes::ModeTracker;
use settings::{calibration_from_snapshot, new_estimator};
use staleness::Staleness;
use status::{status_sample, Counters, StatusInputs};
use time_base::{TimeBase, Verdict};

/// Where the pipeline's results go. Only [`Sink::attitude`] is required: the rest default to
/// dropping what they are given (a save then answers that nothing was written).
pub trait Sink {
    /// What stops the pipeline (a publisher that failed, an observer that wants to stop).
    type Error;

    /// The attitude answering an ESG sample (solved, initialising or rejected), or held
    /// during an ESG outage. `seq` and `publish_mono_ns` are the publisher's to set.
    fn attitude(&mut self, attitude: &AttitudeSolution) -> Result<(), Self::Error>;

    /// The estimate row of a step that applied an aiding message.
    fn estimate(&mut self, row: &EstimateRow<'_>) -> Result<(), Self::Error> {
        let _ = row;
        Ok(())
    }

    /// Every accepted ESG sample after its step (for observers: the core and its output).
    fn stepped(&mut self, step: &Stepped<'_>) -> Result<(), Self::Error> {
        let _ = step;
        Ok(())
    }

    /// A checkpoint is due (`why`: "periodic" or "at shutdown"); `written_utc_ns` is the
    /// writer's to set.
    fn checkpoint(&mut self, checkpoint: Checkpoint, why: &'static str) {
        let _ = (checkpoint, why);
    }

    /// Saves `calibration` (a "save calibration" request, or the switch to correction);
    /// returns what was done, for the response and the log.
    fn save_calibration(&mut self, calibration: &Calibration) -> Result<String, CalibrationError> {
        let _ = calibration;
        Ok("not saved: this run keeps no calibration file".to_owned())
    }
}

/// Times the core's step: the cycle-time statistics and the step budget
/// (`DEADLINE_MISSED`). A clock of the caller's; [`NoStopwatch`] when nobody looks.
pub trait Stopwatch {
    /// Now, ns on any monotonic scale.
    fn now_ns(&self) -> u64;
}

/// A stopwatch that always reads 0: every step takes no time (in-process runs, tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoStopwatch;

impl Stopwatch for NoStopwatch {
    fn now_ns(&self) -> u64 {
        0
    }
}

/// One accepted ESG sample after its step, as [`Sink::stepped`] sees it.
#[derive(Debug, Clone, Copy)]
pub struct Stepped<'a> {
    /// Sample time, s since the run's first ESG sample.
    pub t_s: f64,
    /// Sample time, UTC ns.
    pub t_ns: u64,
    /// The core after the step.
    pub estimator: &'a Estimator<HarmonicDriftModel>,
    /// What the step returned, without its heading σ (see [`Stepped::output`]).
    pub result: &'a Result<StepOutput<SigmaDeferred>, StepError>,
    /// The step applied an aiding message (a measurement update was tried).
    pub applied: bool,
}

impl Stepped<'_> {
    /// The step's output with its heading σ (computed now when the pipeline defers it);
    /// `None` if the step failed.
    pub fn output(&self) -> Option<StepOutput> {
        let out = self.result.as_ref().ok()?;
        Some(out.with_sigma(self.estimator.heading_sigma()?))
    }
}

/// The service between start-up and shutdown: the core and everything around it.
pub struct Pipeline<W: Stopwatch = NoStopwatch> {
    config: ServiceConfig,
    est: Estimator<HarmonicDriftModel>,
    modes: ModeTracker,
    held: Held,
    /// dψ/dt of the solved headings, for the attitude's heading rate.
    heading_rate: HeadingRate,
    aiding: AidingQueue,
    /// An aiding message was handed to the core and not yet applied by a step.
    aiding_in_core: bool,
    /// The last step took longer than its budget.
    over_budget: bool,
    esg_time: TimeBase,
    /// The last step's heading was degraded (to log the transitions only).
    degraded: bool,
    /// The heading was carried by the IMU within the last [`CARRY_LOG_GAP_S`] (to log the
    /// transitions only), the last time at `carried_t_s`, s.
    carried: bool,
    carried_t_s: f64,
    aiding_seq: SequenceTracker,
    /// The last aiding message rejected as older than its predecessor: taken after all when
    /// the ESG stream then steps back in time (a stepped clock: the aiding steps first).
    aiding_behind: Option<AidingSample>,
    esg_origin: Option<u128>,
    aiding_origin: Option<u128>,
    counters: Counters,
    /// Cycle times of the prediction steps and of the steps that applied an update.
    steps: CycleStats,
    updates: CycleStats,
    esg_outage: Staleness,
    aiding_outage: Staleness,
    /// Where roll and pitch come from.
    vertical: Vertical,
    /// IMU samples waiting for the ESG step of their time.
    imu: ImuPairing,
    imu_seq: SequenceTracker,
    imu_origin: Option<u128>,
    /// `t_ns` of the first IMU sample on this time base: a later ESG step should have one.
    imu_since_t_ns: Option<u64>,
    /// Stale once an IMU was seen and then went silent for the ESG deadline.
    imu_outage: Staleness,
    first_t_ns: Option<u64>,
    checkpoint: Option<CheckpointSchedule>,
    start_ns: u64,
    /// A scratch copy of the core for [`Pipeline::warm_up`] (boxed once at start-up).
    warm: Box<Estimator<HarmonicDriftModel>>,
    /// The core's input of the last step taken, the model of the next one.
    last_input: Option<EsgInput>,
    /// The heading σ only where it is used (rows, a degraded heading): see
    /// [`Pipeline::defer_sigma`].
    defer_sigma: bool,
    /// The held heading's σ was deferred (NaN): [`Pipeline::settle_sigma`] computes it.
    sigma_pending: bool,
    stopwatch: W,
}

impl Pipeline<NoStopwatch> {
    /// A pipeline for `config`, starting the core from `prior` in `start_mode`, at `now_ns`
    /// (the caller's clock: outages and the uptime count on it); its steps are not timed.
    pub fn new(config: ServiceConfig, prior: Prior, start_mode: StartMode, now_ns: u64) -> Self {
        Self::with_stopwatch(config, prior, start_mode, now_ns, NoStopwatch)
    }
}

impl<W: Stopwatch> Pipeline<W> {
    /// [`Pipeline::new`] with its steps timed by `stopwatch`.
    pub fn with_stopwatch(
        config: ServiceConfig,
        prior: Prior,
        start_mode: StartMode,
        now_ns: u64,
        stopwatch: W,
    ) -> Self {
        let est = new_estimator(&config, prior, start_mode);
        let warm = Box::new(est.clone());
        Self {
            modes: ModeTracker::new(config.filter.switch_to_correction_at_s),
            esg_outage: Staleness::new("ESG", config.esg_deadline_ns()),
            aiding_outage: Staleness::new("aiding", config.aiding_deadline_ns()),
            imu_outage: Staleness::new("IMU", config.esg_deadline_ns()),
            vertical: Vertical::from_config(&config),
            imu: ImuPairing::default(),
            imu_seq: SequenceTracker::new(),
            imu_origin: None,
            imu_since_t_ns: None,
            esg_time: TimeBase::new(
                config.working_period_ns(),
                config.runtime.time_resync_samples,
            ),
            config,
            est,
            held: Held::default(),
            heading_rate: HeadingRate::default(),
            aiding: AidingQueue::default(),
            aiding_in_core: false,
            over_budget: false,
            degraded: false,
            carried: false,
            carried_t_s: f64::NEG_INFINITY,
            aiding_seq: SequenceTracker::new(),
            aiding_behind: None,
            esg_origin: None,
            aiding_origin: None,
            counters: Counters::default(),
            steps: CycleStats::default(),
            updates: CycleStats::default(),
            first_t_ns: None,
            checkpoint: None,
            start_ns: now_ns,
            warm,
            last_input: None,
            defer_sigma: false,
            sigma_pending: false,
            stopwatch,
        }
    }

    /// With `defer`, the heading σ (a quadratic form in P, ≈ 13 % of a step) is computed only
    /// at the steps that applied aiding (the estimate rows) and when a degraded heading is
    /// logged; elsewhere the attitude's σ is NaN and [`Stepped::output`] computes it when
    /// asked. For consumers that look at the measurement instants only (in-process runs).
    pub fn defer_sigma(&mut self, defer: bool) {
        self.defer_sigma = defer;
    }

    /// After steps with a deferred σ: computes the held heading's σ now (the status, the
    /// attitude held during an outage and the last attitude of a batch carry it) and returns
    /// it; the σ the step would have given, as the core has not changed since.
    pub fn settle_sigma(&mut self) -> f64 {
        if self.sigma_pending {
            self.sigma_pending = false;
            if let Some(sigma) = self.est.heading_sigma() {
                self.held.heading_sigma = sigma;
            }
        }
        self.held.heading_sigma
    }

    /// Schedules a checkpoint every `runtime.checkpoint_interval_s` of sample time and at
    /// [`Pipeline::finish`], handed to [`Sink::checkpoint`].
    pub fn enable_checkpoints(&mut self) {
        let interval_ns = (self.config.runtime.checkpoint_interval_s * 1e9).round() as u64;
        self.checkpoint = Some(CheckpointSchedule::new(interval_ns));
    }

    /// Continues from `cp`; call after [`Pipeline::enable_checkpoints`], before the first
    /// sample. The core from the calibration is kept until the first sample shows the
    /// checkpoint is older than it.
    pub fn resume(&mut self, cp: Checkpoint) -> Result<(), StateError> {
        let est = Estimator::from_state(HarmonicDriftModel, cp.estimator)?;
        let t_ns = est.export_state().last_t_ns;
        let fallback = std::mem::replace(&mut self.est, est);
        self.first_t_ns = cp.first_t_ns;
        let t_s = match (t_ns, cp.first_t_ns) {
            (Some(t), Some(f)) => t.saturating_sub(f) as f64 * 1e-9,
            _ => 0.0,
        };
        self.modes.observe(self.est.mode(), t_s);
        if let Some(c) = self.checkpoint.as_mut() {
            c.resumed(t_ns, fallback);
        }
        Ok(())
    }

    /// The config.
    pub fn config(&self) -> &ServiceConfig {
        &self.config
    }

    /// The core.
    pub fn estimator(&self) -> &Estimator<HarmonicDriftModel> {
        &self.est
    }

    /// The core, at the end of a run.
    pub fn into_estimator(self) -> Estimator<HarmonicDriftModel> {
        self.est
    }

    /// The mode in force and why.
    pub fn modes(&self) -> &ModeTracker {
        &self.modes
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Cycle times of the prediction steps.
    pub fn step_times(&self) -> &CycleStats {
        &self.steps
    }

    /// Cycle times of the steps that applied an aiding message.
    pub fn update_times(&self) -> &CycleStats {
        &self.updates
    }

    /// `t_ns` of the run's first ESG sample.
    pub fn first_t_ns(&self) -> Option<u64> {
        self.first_t_ns
    }

    /// An aiding message from the publisher `origin` (any id; another id than the last one is
    /// a restarted producer) that arrived at `now_ns`: validated, sequenced and queued until
    /// the ESG step it belongs to; a rejection is counted and returned.
    pub fn aiding(
        &mut self,
        s: &AidingSample,
        origin: u128,
        now_ns: u64,
    ) -> Result<(), ValidationError> {
        self.aiding_outage.arrived(now_ns);
        if self
            .aiding_origin
            .replace(origin)
            .is_some_and(|o| o != origin)
        {
            tracing::info!("new publisher on ssgc/aiding: its sequence starts afresh");
            self.aiding_seq.reset();
        }
        let gap = match s
            .validate()
            .and_then(|()| self.aiding_seq.check(s.seq, s.t_ns))
        {
            Ok(gap) => gap,
            Err(e) => {
                if matches!(e, ValidationError::TimeBackwards { .. }) {
                    self.aiding_behind = Some(*s);
                }
                self.reject("aiding", s.seq, &e);
                return Err(e);
            }
        };
        self.counters.aiding_missed += gap;
        self.counters.aiding_processed += 1;
        if let Some(old) = self.aiding.push(aiding_input(s)) {
            let n = self.counters.reject(RejectReason::Other);
            if n.is_power_of_two() {
                tracing::warn!(
                    "aiding queue full (no ESG sample for long): dropped the message of t_ns \
                     {}, {n} so far",
                    old.t_ns
                );
            }
        }
        Ok(())
    }

    /// True while the shell should take another `ssgc/imu` sample before the ESG step of
    /// `t_ns` (u64::MAX between ESG samples): see [`imu_pairing`].
    #[inline]
    pub fn wants_imu(&self, t_ns: u64) -> bool {
        self.imu.wants(t_ns)
    }

    /// An IMU sample from the publisher `origin` that arrived at `now_ns`: validated,
    /// sequenced and held until the ESG step of its time of validity; a rejection is counted
    /// and returned.
    pub fn imu(&mut self, s: &ImuSample, origin: u128, now_ns: u64) -> Result<(), ValidationError> {
        self.imu_outage.arrived(now_ns);
        if self.imu_origin.replace(origin).is_some_and(|o| o != origin) {
            tracing::info!("new publisher on ssgc/imu: its sequence starts afresh");
            self.imu_seq.reset();
        }
        let gap = match s
            .validate()
            .and_then(|()| self.imu_seq.check(s.seq, s.t_ns))
        {
            Ok(gap) => gap,
            Err(e) => {
                self.reject("IMU", s.seq, &e);
                return Err(e);
            }
        };
        self.counters.imu_missed += gap;
        self.counters.imu_processed += 1;
        self.imu_since_t_ns.get_or_insert(s.t_ns);
        if let Some(old) = self.imu.push(imu_input(s)) {
            self.vertical.on_imu(&old);
            self.counters.imu_unpaired += 1;
        }
        Ok(())
    }

    /// An ESG sample from the publisher `origin` that arrived at `now_ns` (see the module
    /// documentation). `Ok(Err(e))`: rejected and counted (a duplicate gets no attitude: the
    /// original was answered); `Err`: the sink's error.
    pub fn esg<S: Sink>(
        &mut self,
        s: &EsgSample,
        origin: u128,
        now_ns: u64,
        sink: &mut S,
    ) -> Result<Result<(), ValidationError>, S::Error> {
        self.esg_outage.arrived(now_ns);
        let new_publisher = self.esg_origin.replace(origin).is_some_and(|o| o != origin);
        if new_publisher {
            tracing::info!("new publisher on ssgc/esg: its sequence starts afresh");
        }
        let previous_t_ns = self.esg_time.last_t_ns();
        let verdict = match s
            .validate()
            .and_then(|()| self.esg_time.check(s.seq, s.t_ns, new_publisher))
        {
            Ok(verdict) => verdict,
            Err(e) => {
                self.reject("ESG", s.seq, &e);
                if !matches!(e, ValidationError::DuplicateSeq { .. }) {
                    sink.attitude(&self.held.for_sample(s, self.stale_flags()))?;
                }
                return Ok(Err(e));
            }
        };
        let (missed, across_jump) = match verdict {
            Verdict::InOrder { missed, .. } => (missed, false),
            Verdict::Jump { missed, .. } => (missed, true),
        };
        self.counters.esg_missed += missed;
        let interval_ns = previous_t_ns.map_or(0, |p| s.t_ns as i128 - p as i128);
        let restart = interval_ns.unsigned_abs() > u128::from(self.config.max_bridge_ns());
        if verdict.jump_ns() != 0 || across_jump || restart {
            self.on_time_jump(s, previous_t_ns, verdict, new_publisher, restart);
        }
        self.check_resumed(s.t_ns);
        let first = *self.first_t_ns.get_or_insert_with(|| {
            tracing::info!("first ESG sample: t_ns {}", s.t_ns);
            s.t_ns
        });
        let elapsed_ns = s.t_ns.saturating_sub(first);
        let t_s = elapsed_ns as f64 * 1e-9;
        self.modes.timed_switch(&mut self.est, elapsed_ns);
        let (paired, imu_missing) = self.take_imu(s.t_ns, now_ns);
        let vertical = self.vertical.solution(&esg_input(s), paired);
        if matches!(self.vertical, Vertical::Imu(_)) {
            self.follow_vertical_sigma(&vertical);
            self.est
                .set_external_heading(self.vertical.carried_heading_angle());
        }
        let (mut result, mut sigma, applied) =
            self.timed_step(s, &vertical, across_jump && !restart);
        if let Ok(out) = &result {
            // Only a well-conditioned triad calibrates the IMU's heading (§11).
            if !out.degraded && self.est.heading_mappable() && self.vertical.wants_heading() {
                let sigma = if sigma.is_finite() {
                    sigma
                } else {
                    self.est.heading_sigma().unwrap_or(f64::NAN)
                };
                let sigma_state = self.est.heading_state_variance().map_or(sigma, f64::sqrt);
                self.vertical.on_heading(out.heading, sigma, sigma_state);
            }
        }
        let carried = self.carry_heading(&mut result, &mut sigma, t_s);
        self.modes.observe(self.est.mode(), t_s);
        if let Ok(StepOutput {
            mode_change:
                Some(ModeChange {
                    from: Mode::Calibration,
                    to: Mode::Correction,
                }),
            ..
        }) = result
        {
            // §5.1: the calibration is written at the switch, to be the next start's a-priori.
            let response = self.save_calibration(sink);
            tracing::info!("at the switch to correction: {}", response.message());
        }
        if let Ok(out) = &result {
            if out.reset || out.recovered || out.degraded != self.degraded {
                self.log_step(out, sigma, t_s);
            }
        }
        let solution = self.solution(s, &result, sigma, &vertical, imu_missing, carried);
        let solution = self.heading_rate.apply(solution);
        sink.attitude(&solution)?;
        if applied {
            let out = result.as_ref().ok();
            let snapshot = self.est.snapshot();
            sink.estimate(&EstimateRow {
                t_s,
                t_ns: s.t_ns,
                mode: solution.mode,
                heading: out.map_or(f64::NAN, |o| o.heading),
                heading_sigma: out.map_or(f64::NAN, |_| sigma),
                degraded: out.is_some_and(|o| o.degraded),
                carried,
                vertical,
                snapshot: &snapshot,
            })?;
        }
        sink.stepped(&Stepped {
            t_s,
            t_ns: s.t_ns,
            estimator: &self.est,
            result: &result,
            applied,
        })?;
        let due = self.checkpoint.as_mut().is_some_and(|c| c.due(s.t_ns));
        if due {
            self.give_checkpoint(sink, "periodic");
        }
        Ok(Ok(()))
    }

    /// An ESG deadline was reported at `now_ns`: during an outage (the input was seen, and
    /// nothing came for about a deadline) the held heading goes to the sink with `ESG_STALE`,
    /// its σ grown by prediction over the silence.
    pub fn esg_deadline<S: Sink>(&mut self, now_ns: u64, sink: &mut S) -> Result<(), S::Error> {
        if !self.esg_outage.deadline_passed(now_ns) {
            return Ok(());
        }
        self.imu_outage.deadline_passed(now_ns);
        let mut a = self.held.solution(self.stale_flags());
        let silent_s = self
            .esg_outage
            .last_arrival_ns()
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        if let Some(sigma) = self
            .est
            .coasting_heading_sigma(self.held.heading_sigma, silent_s)
        {
            a.heading_sigma_rad = sigma;
        }
        sink.attitude(&a)
    }

    /// An aiding deadline was reported at `now_ns`: `AIDING_STALE` on the following attitudes
    /// during an outage.
    pub fn aiding_deadline(&mut self, now_ns: u64) {
        self.aiding_outage.deadline_passed(now_ns);
    }

    /// For callers that keep their own clock: which deadlines (ESG, aiding) are due at
    /// `now_ns`.
    pub fn due_deadlines(&mut self, now_ns: u64) -> (bool, bool) {
        (self.esg_outage.due(now_ns), self.aiding_outage.due(now_ns))
    }

    /// `publish_mono_ns` of the last accepted ESG sample (the producer's clock: a waiting
    /// strategy can lock onto its period).
    pub fn last_esg_publish_mono_ns(&self) -> Option<u64> {
        self.esg_outage
            .seen()
            .then_some(self.held.source_publish_mono_ns)
            .filter(|t| *t > 0)
    }

    /// The response to one control request, after carrying it out (a save through the sink).
    pub fn control<S: Sink>(&mut self, request: &ControlRequest, sink: &mut S) -> ControlResponse {
        let response = match control::decide(request, &mut self.est, &mut self.modes) {
            Decision::Done(response) => response,
            Decision::SaveCalibration => self.save_calibration(sink),
        };
        control::log(request, &response);
        response
    }

    /// The status at `now_ns` (`seq` and `publish_mono_ns` are the publisher's to set).
    pub fn status(&self, now_ns: u64) -> StatusSample {
        let snapshot = self.est.snapshot();
        status_sample(&StatusInputs {
            t_ns: self.held.t_ns,
            mode: self.modes.mode().code(),
            mode_reason: self.modes.reason() as u32,
            uptime_s: now_ns.saturating_sub(self.start_ns) as f64 * 1e-9,
            counters: &self.counters,
            esg_stale_events: self.esg_outage.events(),
            aiding_stale_events: self.aiding_outage.events(),
            imu_stale_events: self.imu_outage.events(),
            vertical_source: self.vertical.source(),
            held: &self.held,
            steps: &self.steps,
            updates: &self.updates,
            snapshot: &snapshot,
            heading: self.held.heading,
            heading_sigma: self.held.heading_sigma,
        })
    }

    /// Runs the next working step on a scratch copy of the core, with the last sample one
    /// period later, and throws the result away: for a wait that knows when the sample is
    /// due (hybrid) and has time before it. On a VM a CPU that slept 10 ms comes back with
    /// the core's code and data out of its caches and the step takes ≈ 30 µs instead of
    /// 1–2 µs (`ssgc-bench stalls`); warmed, the real step runs hot. The core itself is not
    /// touched. Allocates nothing. A measurement update due at the next step runs here too
    /// (once a second), so a sample arriving meanwhile waits for it.
    pub fn warm_up(&mut self) {
        let Some(mut input) = self.last_input else {
            return;
        };
        input.t_ns = input.t_ns.saturating_add(self.config.working_period_ns());
        (*self.warm).clone_from(&self.est);
        let _ = core::hint::black_box(self.warm.step(core::hint::black_box(&input)));
    }

    /// The end of the run: the checkpoint at shutdown (if enabled) and the run's totals in
    /// the log.
    pub fn finish<S: Sink>(&mut self, sink: &mut S) {
        self.give_checkpoint(sink, "at shutdown");
        let c = &self.counters;
        tracing::info!(
            "stopping: {} ESG and {} aiding samples processed, {} rejected, {} missed, \
             {} deadline misses, {} ESG outages, {} clock jumps, {} filter restarts; \
             step {:?}, update {:?}",
            c.esg_processed,
            c.aiding_processed,
            c.rejected.iter().sum::<u64>(),
            c.esg_missed + c.aiding_missed,
            c.deadline_misses,
            self.esg_outage.events(),
            c.clock_jumps,
            c.filter_restarts,
            self.steps,
            self.updates
        );
        if self.imu_outage.seen() {
            tracing::info!(
                "IMU: {} samples processed, {} missed, {} unpaired, {} ESG steps without one, \
                 {} outages",
                c.imu_processed,
                c.imu_missed,
                c.imu_unpaired,
                c.esg_without_imu,
                self.imu_outage.events()
            );
        }
    }

    /// The ESG filter's roll/pitch σ (its R of the vertical) follows the IMU vertical's larger
    /// σ, changed when it moves by more than 1 % (docs/vertical.md §6, §9): the white
    /// equivalent at the measurement rate of the part correlated over the leveling loop's time
    /// constant; the part constant for hours is the consider state, handed at each aiding.
    fn follow_vertical_sigma(&mut self, vertical: &VerticalSolution) {
        let sigma = vertical.sigma_roll.max(vertical.sigma_pitch);
        let in_force = self.est.tuning().roll_pitch_sigma;
        if sigma.is_finite() && sigma > 0.0 && (sigma / in_force - 1.0).abs() > 0.01 {
            self.est.set_tuning(FilterTuning {
                roll_pitch_sigma: sigma,
                ..*self.est.tuning()
            });
        }
    }

    /// Hands the due aiding to the core and runs its step, timed; the result, its heading σ
    /// (NaN when deferred and not needed) and whether the step applied aiding. Counts a step
    /// over its budget (the attitude gets `DEADLINE_MISSED`).
    fn timed_step(
        &mut self,
        s: &EsgSample,
        vertical: &VerticalSolution,
        across_jump: bool,
    ) -> (Result<StepOutput<SigmaDeferred>, StepError>, f64, bool) {
        while let Some(aid) = self.aiding.pop_due(s.t_ns) {
            self.vertical.on_aiding(&aid);
            if matches!(self.vertical, Vertical::Imu(_)) {
                // The consider state's covariance, for the update this aiding brings.
                let tilt = self.vertical.correlated_covariance();
                self.est
                    .set_vertical_tilt_covariance(tilt, self.vertical.heading());
                if let Some((variance, tau_s)) = self.vertical.tilt_wander() {
                    self.est.set_vertical_tilt_wander(variance, tau_s);
                }
            }
            self.est.aiding(&aid);
            self.aiding_in_core = true;
        }
        let mut input = esg_input(s);
        input.roll = vertical.roll;
        input.pitch = vertical.pitch;
        self.last_input = Some(input);
        let start = self.stopwatch.now_ns();
        let (result, mut sigma) = if across_jump {
            match self.est.step_across_time_jump(&input) {
                Ok(out) => (Ok(deferred(&out)), out.heading_sigma),
                Err(e) => (Err(e), f64::NAN),
            }
        } else {
            let result = self.est.step_deferred(&input);
            // As `Estimator::step` computes it.
            let sigma = match (&result, self.defer_sigma) {
                (Ok(_), false) => self.est.heading_sigma().unwrap_or(f64::NAN),
                _ => f64::NAN,
            };
            (result, sigma)
        };
        let step_ns = self.stopwatch.now_ns().saturating_sub(start);

        let applied =
            self.aiding_in_core && !matches!(result, Err(StepError::TimeNotIncreasing { .. }));
        if applied && result.is_ok() && sigma.is_nan() {
            sigma = self.est.heading_sigma().unwrap_or(f64::NAN);
        }
        if result.is_ok() {
            self.sigma_pending = sigma.is_nan();
        }
        // Two populations: at 1 Hz aiding and 100 Hz, the updates are 1 % of the steps and
        // would be the prediction steps' p99 if counted with them.
        if applied {
            self.aiding_in_core = false;
            self.updates.record(step_ns);
        } else {
            self.steps.record(step_ns);
        }
        self.over_budget = step_ns > self.config.step_budget_ns();
        if self.over_budget {
            self.counters.deadline_misses += 1;
            let n = self.counters.deadline_misses;
            if n.is_power_of_two() {
                let ms = step_ns as f64 * 1e-6;
                tracing::warn!(
                    "step of ESG seq {} took {ms:.3} ms, over its budget ({n} so far)",
                    s.seq
                );
            }
        }
        (result, sigma, applied)
    }

    /// Where the triad carries no azimuth (a degraded step), or too little to map the drift
    /// and less than the IMU, and the IMU carries one, the step's heading and σ become the
    /// IMU's (docs/vertical.md §11): VALID, with `HEADING_FROM_IMU`. Whether it did; the
    /// transitions are logged.
    fn carry_heading(
        &mut self,
        result: &mut Result<StepOutput<SigmaDeferred>, StepError>,
        sigma: &mut f64,
        t_s: f64,
    ) -> bool {
        let ill_conditioned = !self.est.heading_mappable();
        let carried = match result {
            Ok(out) if ill_conditioned => match self.vertical.carried_heading() {
                // Degraded, or not yet but already worse than the IMU.
                Some((heading, carried_sigma))
                    if out.degraded
                        || carried_sigma
                            < (if sigma.is_nan() {
                                self.est.heading_sigma().unwrap_or(f64::NAN)
                            } else {
                                *sigma
                            }) =>
                {
                    out.heading = heading;
                    out.degraded = false;
                    *sigma = carried_sigma;
                    self.sigma_pending = false;
                    true
                }
                _ => false,
            },
            _ => false,
        };
        // Near a window's edges the choice flickers: the log says when carrying starts after a
        // minute without, and when a minute has passed without it.
        if carried {
            if !self.carried && t_s - self.carried_t_s > CARRY_LOG_GAP_S {
                log_carried(true, *sigma, t_s);
            }
            self.carried = true;
            self.carried_t_s = t_s;
        } else if self.carried && t_s - self.carried_t_s > CARRY_LOG_GAP_S {
            self.carried = false;
            log_carried(false, *sigma, t_s);
        }
        carried
    }

    /// The log lines of a step: a reset, a recovery, a change of the degraded state.
    #[cold]
    fn log_step(&mut self, out: &StepOutput<SigmaDeferred>, sigma: f64, t_s: f64) {
        if out.reset {
            tracing::info!("filter covariance reset to its a-priori values at t = {t_s:.2} s");
        }
        if out.recovered {
            tracing::warn!(
                "{} innovations gated in a row at t = {t_s:.2} s: covariance re-opened (recovery {})",
                self.est.tuning().recover_after_gated,
                self.est.counters().recoveries
            );
        }
        if out.degraded != self.degraded {
            self.degraded = out.degraded;
            if out.degraded {
                let sigma = match sigma.is_nan() {
                    true => self.est.heading_sigma().unwrap_or(f64::NAN),
                    false => sigma,
                };
                tracing::warn!(
                    "heading degraded at t = {t_s:.2} s: the spin axis is near the local vertical (σ {:.1}′)",
                    sigma.to_degrees() * 60.0
                );
            } else {
                tracing::info!("heading valid again at t = {t_s:.2} s");
            }
        }
    }

    /// The IMU samples up to the ESG step of `t_ns` to the vertical, in order; whether the
    /// one of `t_ns` was among them, and whether it is missing (the IMU stream began at or
    /// before `t_ns`). Counts the samples that met no step and the steps without their sample.
    #[inline]
    fn take_imu(&mut self, t_ns: u64, now_ns: u64) -> (bool, bool) {
        let mut paired = false;
        while let Some(imu) = self.imu.pop_at_or_before(t_ns) {
            if imu.t_ns == t_ns {
                paired = true;
            } else {
                self.counters.imu_unpaired += 1;
            }
            self.vertical.on_imu(&imu);
        }
        let missing = !paired && self.imu_since_t_ns.is_some_and(|since| since <= t_ns);
        if missing {
            self.counters.esg_without_imu += 1;
            self.imu_outage.deadline_passed(now_ns);
        }
        (paired, missing)
    }

    /// The attitude answering an accepted sample after its step.
    fn solution(
        &mut self,
        s: &EsgSample,
        result: &Result<StepOutput<SigmaDeferred>, StepError>,
        sigma: f64,
        vertical: &VerticalSolution,
        imu_missing: bool,
        carried: bool,
    ) -> AttitudeSolution {
        let mut flags = self.stale_flags();
        if carried {
            flags |= AttitudeSolution::HEADING_FROM_IMU;
        }
        if self.over_budget {
            flags |= AttitudeSolution::DEADLINE_MISSED;
        }
        if imu_missing {
            flags |= AttitudeSolution::IMU_STALE;
        }
        let mode = self.est.mode().code();
        match result {
            Ok(out) => {
                let out = out.with_sigma(sigma);
                self.counters.esg_processed += 1;
                self.held.accept(s, mode, vertical);
                self.held.solved(&out);
                if out.reference_stale {
                    flags |= AttitudeSolution::AIDING_STALE;
                }
                attitude::solved(s, &out, vertical, mode, flags)
            }
            Err(StepError::TimeNotIncreasing { t_ns, last_ns }) => {
                let e = ValidationError::TimeBackwards {
                    t_ns: *t_ns,
                    last_t_ns: *last_ns,
                };
                self.reject("ESG", s.seq, &e);
                self.held.for_sample(s, flags)
            }
            Err(e) => {
                self.counters.esg_processed += 1;
                self.held.accept(s, mode, vertical);
                if let StepError::Triad(t) = e {
                    self.counters.no_triad += 1;
                    if self.counters.no_triad.is_power_of_two() {
                        tracing::warn!(
                            "no heading at ESG seq {}: {t} ({} so far)",
                            s.seq,
                            self.counters.no_triad
                        );
                    }
                }
                attitude::unavailable(s, vertical, mode, flags)
            }
        }
    }

    /// A jump of the ESG clock (or a gap beyond `runtime.max_bridge_s`) at the accepted sample
    /// `s`, before its step: counted and logged; a backward jump drops the aiding of the old
    /// time base, follows the aiding stream onto the new one and keeps the run's elapsed time
    /// (timed switch, checkpoint interval) continuous; `restart`: the core starts again from
    /// its estimates.
    fn on_time_jump(
        &mut self,
        s: &EsgSample,
        previous_t_ns: Option<u64>,
        verdict: Verdict,
        new_publisher: bool,
        restart: bool,
    ) {
        let Some(previous) = previous_t_ns else {
            return;
        };
        let interval_s = (s.t_ns as i128 - previous as i128) as f64 * 1e-9;
        let backward = matches!(verdict, Verdict::Jump { .. });
        let source = if new_publisher {
            "a new publisher"
        } else {
            "the same publisher"
        };
        let handling = if restart {
            self.counters.filter_restarts += 1;
            self.est.restart_from_estimate();
            format!(
                "beyond runtime.max_bridge_s = {} s: the filter restarts from its estimates \
                 (restart #{})",
                self.config.runtime.max_bridge_s, self.counters.filter_restarts
            )
        } else {
            "bridged by prediction".to_owned()
        };
        let n = self.counters.clock_jumps + 1;
        // A jittery clock must not flood the log: the first 16, then 32nd, 64th…
        let log = restart || n <= 16 || n.is_power_of_two();
        if verdict.jump_ns() != 0 || backward {
            self.counters.clock_jumps = n;
            if !log {
                return self.rebase_after_jump(s, previous, backward);
            }
            tracing::warn!(
                "ESG clock jump #{} from {source} at seq {}: t_ns {previous} -> {} \
                 ({interval_s:+.3} s since the last sample), {handling}",
                self.counters.clock_jumps,
                s.seq,
                s.t_ns
            );
        } else {
            tracing::warn!(
                "ESG gap of {interval_s:.3} s from {source} at seq {}: {handling}",
                s.seq
            );
        }
        self.rebase_after_jump(s, previous, backward);
    }

    /// After a backward jump to `s` from `previous`: the aiding follows the new time base and
    /// the run's elapsed time goes on.
    fn rebase_after_jump(&mut self, s: &EsgSample, previous: u64, backward: bool) {
        if !backward {
            return;
        }
        self.aiding.retain_at_or_before(previous);
        self.aiding_seq.reset();
        // The IMU follows the ESG onto the new time base: what it held belongs to the old one.
        while let Some(imu) = self.imu.pop() {
            self.vertical.on_imu(&imu);
            self.counters.imu_unpaired += 1;
        }
        self.imu_seq.reset();
        self.imu_since_t_ns = None;
        if let Some(a) = self.aiding_behind.take() {
            let period = self.config.measurement_period_ns();
            let near = a.t_ns.abs_diff(s.t_ns) <= period;
            if near && self.aiding_seq.check(a.seq, a.t_ns).is_ok() {
                self.counters.aiding_processed += 1;
                let _ = self.aiding.push(aiding_input(&a));
            }
        }
        // Elapsed sample time goes on from where it was, one working period later.
        let shift = |t: u64| {
            let period = self.config.working_period_ns() as i128;
            (t as i128 + s.t_ns as i128 - previous as i128 - period).max(0) as u64
        };
        self.first_t_ns = self.first_t_ns.map(shift);
        if let Some(c) = self.checkpoint.as_mut() {
            c.rebase_time(s.t_ns);
        }
    }

    /// At an accepted ESG sample before its step: a resumed checkpoint must be older than it.
    #[inline]
    fn check_resumed(&mut self, t_ns: u64) {
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        let Some(refused) = c.check_resumed(t_ns) else {
            return;
        };
        tracing::warn!(
            "checkpoint refused: its time of validity {} is not before the first ESG sample \
             {t_ns} (future-dated); continuing from the calibration file",
            refused.t_ns
        );
        if let Some(est) = refused.fallback {
            self.est = *est;
        }
        self.first_t_ns = None;
    }

    /// The checkpoint of now to the sink (`why` for the log), if checkpoints are enabled and
    /// a sample was stepped.
    fn give_checkpoint<S: Sink>(&mut self, sink: &mut S, why: &'static str) {
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        let state = self.est.export_state();
        let Some(t_ns) = state.last_t_ns else {
            return; // no sample yet: nothing to keep
        };
        c.written(t_ns);
        let cp = Checkpoint {
            estimator: state,
            first_t_ns: self.first_t_ns,
            written_utc_ns: 0,
        };
        sink.checkpoint(cp, why);
    }

    /// The current estimate to the sink, to be saved.
    fn save_calibration<S: Sink>(&mut self, sink: &mut S) -> ControlResponse {
        if self.est.mode() == Mode::Init {
            return ControlResponse::reject(
                bus_schema::ControlReason::NotAllowedInMode,
                "no estimate yet (INIT): nothing to save",
            );
        }
        let calibration = calibration_from_snapshot(
            &self.est.snapshot(),
            self.held.t_ns,
            "ssgc-service, save calibration command",
        );
        match sink.save_calibration(&calibration) {
            Ok(done) => ControlResponse::accept(&done),
            Err(e) => {
                tracing::error!("save calibration: {e}");
                ControlResponse::reject(bus_schema::ControlReason::Failed, &e.to_string())
            }
        }
    }

    /// A sample of a publisher other than the one its stream is taken from (the shell tells
    /// them apart on the bus registry): counted as `foreign_publisher`, never used, nothing
    /// answered.
    pub fn reject_foreign(&mut self, input: &str, seq: u64) {
        let n = self.counters.reject(RejectReason::ForeignPublisher);
        if n.is_power_of_two() {
            tracing::warn!(
                "{input} seq {seq} rejected: from a foreign publisher, not the one the stream \
                 is taken from ({n} so far)"
            );
        }
    }

    /// Counts a rejected input and logs it on a logarithmic scale (1st, 2nd, 4th… per reason).
    fn reject(&mut self, input: &str, seq: u64, e: &ValidationError) {
        let n = self.counters.reject(e.reason());
        if n.is_power_of_two() {
            tracing::warn!(
                "{input} seq {seq} rejected: {e} ({n} rejected as {} so far)",
                e.reason().name()
            );
        }
    }

    fn stale_flags(&self) -> u32 {
        let mut flags = 0;
        if self.esg_outage.is_stale() {
            flags |= AttitudeSolution::ESG_STALE;
        }
        if self.aiding_outage.is_stale() {
            flags |= AttitudeSolution::AIDING_STALE;
        }
        if self.imu_outage.is_stale() {
            flags |= AttitudeSolution::IMU_STALE;
        }
        flags
    }
}

/// Sample time without a carried heading after which a window is logged as over, s.
const CARRY_LOG_GAP_S: f64 = 60.0;

/// The log line of a change between the triad's heading and the IMU's.
#[cold]
fn log_carried(carried: bool, sigma: f64, t_s: f64) {
    if carried {
        tracing::info!(
            "heading carried by the IMU from t = {t_s:.2} s: the triad has no azimuth (σ {:.2}′)",
            sigma.to_degrees() * 60.0
        );
    } else {
        tracing::info!("heading from the triad again (for a minute) at t = {t_s:.2} s");
    }
}

/// `out` without its σ.
fn deferred(out: &StepOutput) -> StepOutput<SigmaDeferred> {
    StepOutput {
        heading: out.heading,
        heading_sigma: SigmaDeferred,
        pitch: out.pitch,
        roll: out.roll,
        mode: out.mode,
        reference_stale: out.reference_stale,
        mode_change: out.mode_change,
        reset: out.reset,
        degraded: out.degraded,
        recovered: out.recovered,
    }
}

#[cfg(test)]
mod tests;
