//! One working cycle of the service, the same whatever the wait strategy:
//!
//! 1. while an ESG sample is available: take it, drain `ssgc/aiding` (validate, sequence,
//!    queue), then process the ESG sample: validate and sequence it (a reject is counted and
//!    answered with a held attitude, VALID cleared), hand the due aiding to the core, time
//!    `Estimator::step`, publish the attitude, and at a step that applied aiding write the
//!    estimate row;
//! 2. a reported ESG deadline during an outage → an `ESG_STALE` attitude (the held heading);
//!    a reported aiding deadline → `AIDING_STALE` on the following attitudes;
//! 3. control requests; 4. the status when due; 5. late joiners (`update_connections`) and the
//!    periodic CSV flush.
//!
//! Nothing here allocates per step (tracing formats only on rare events); the only blocking
//! calls are the bus's.

use std::path::PathBuf;

use bus_schema::{
    monotonic_ns, AidingSample, AttitudeSolution, EsgSample, RejectReason, SequenceTracker,
    ValidationError,
};
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::update_connections::UpdateConnections;

use crate::core::estimator::{
    Estimator, Mode, ModeChange, Prior, StartMode, StepError, StepOutput,
};
use crate::core::inputs::EsgInput;
use crate::files::ServiceConfig;
use crate::shell::aiding_queue::AidingQueue;
use crate::shell::attitude::{self, Held};
use crate::shell::bus::{Bus, BusError};
use crate::shell::checkpointing::Checkpointing;
use crate::shell::convert::{aiding_input, esg_input};
use crate::shell::cycle_stats::CycleStats;
use crate::shell::estimate_csv::{EstimateCsv, EstimateCsvError, EstimateRow};
use crate::shell::heading_rate::HeadingRate;
use crate::shell::modes::ModeTracker;
use crate::shell::staleness::Staleness;
use crate::shell::startup::filter_tuning;
use crate::shell::status::{status_sample, Counters, StatusInputs};
use crate::shell::time_base::{TimeBase, Verdict};
use esg_model::drift_model::HarmonicDriftModel;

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

/// The service between start-up and shutdown: the core and everything around it.
pub struct Processor {
    pub(super) config: ServiceConfig,
    pub(super) est: Estimator<HarmonicDriftModel>,
    pub(super) modes: ModeTracker,
    pub(super) held: Held,
    /// dψ/dt of the solved headings, for the attitude's heading rate.
    heading_rate: HeadingRate,
    pub(super) calibration_out: PathBuf,
    aiding: AidingQueue,
    /// An aiding message was handed to the core and not yet applied by a step.
    aiding_in_core: bool,
    /// The last step took longer than its budget.
    over_budget: bool,
    esg_time: TimeBase,
    /// The last step's heading was degraded (to log the transitions only).
    degraded: bool,
    aiding_seq: SequenceTracker,
    /// The last aiding message rejected as older than its predecessor: taken after all when
    /// the ESG stream then steps back in time (a stepped clock: the aiding steps first).
    aiding_behind: Option<AidingSample>,
    esg_origin: Option<UniquePublisherId>,
    aiding_origin: Option<UniquePublisherId>,
    counters: Counters,
    /// Cycle times of the prediction steps and of the steps that applied an update.
    pub(super) steps: CycleStats,
    pub(super) updates: CycleStats,
    esg_outage: Staleness,
    aiding_outage: Staleness,
    pub(super) first_t_ns: Option<u64>,
    pub(super) checkpoint: Option<Checkpointing>,
    attitude_seq: u64,
    status_seq: u64,
    csv: Option<EstimateCsv>,
    csv_error: Option<EstimateCsvError>,
    start_mono_ns: u64,
    /// A scratch copy of the core for [`Processor::warm_up`] (boxed once at start-up).
    warm: Box<Estimator<HarmonicDriftModel>>,
    /// The core's input of the last step taken, the model of the next one.
    last_input: Option<EsgInput>,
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
        let est = new_estimator(&config, prior, start_mode);
        let warm = Box::new(est.clone());
        Self {
            modes: ModeTracker::new(config.filter.switch_to_correction_at_s),
            esg_outage: Staleness::new("ESG", config.esg_deadline_ns()),
            aiding_outage: Staleness::new("aiding", config.aiding_deadline_ns()),
            esg_time: TimeBase::new(
                config.working_period_ns(),
                config.runtime.time_resync_samples,
            ),
            config,
            est,
            held: Held::default(),
            heading_rate: HeadingRate::default(),
            calibration_out,
            aiding: AidingQueue::default(),
            aiding_in_core: false,
            over_budget: false,
            degraded: false,
            aiding_seq: SequenceTracker::new(),
            aiding_behind: None,
            esg_origin: None,
            aiding_origin: None,
            counters: Counters::default(),
            steps: CycleStats::default(),
            updates: CycleStats::default(),
            first_t_ns: None,
            checkpoint: None,
            attitude_seq: 0,
            status_seq: 0,
            csv,
            csv_error: None,
            start_mono_ns: monotonic_ns(),
            warm,
            last_input: None,
        }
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

    /// The config.
    pub fn config(&self) -> &ServiceConfig {
        &self.config
    }

    /// One cycle (see the module documentation); returns how many ESG samples it took.
    pub fn cycle(&mut self, bus: &Bus, wake: Wake) -> Result<u64, BusError> {
        let taken = self.poll_inputs(bus)?;
        let now = monotonic_ns();
        if wake.esg_deadline && self.esg_outage.deadline_passed(now) {
            let flags = self.stale_flags();
            let solution = self.coasting_solution(now, flags);
            self.publish_attitude(bus, solution)?;
        }
        if wake.aiding_deadline {
            self.aiding_outage.deadline_passed(now);
        }
        self.serve_control(bus)?;
        if wake.status {
            self.publish_status(bus)?;
        }
        self.housekeeping(bus, now)?;
        Ok(taken)
    }

    /// Processes every available ESG sample, each after draining the aiding; returns how
    /// many ESG samples were taken.
    ///
    /// The aiding is drained *after* the ESG sample is taken: a producer publishes the aiding
    /// of a step before its ESG sample, so once the ESG sample is here its aiding is too, and
    /// the core sees the same sequence whatever the timing (draining before the ESG `receive`
    /// would race with a producer publishing both in between).
    pub fn poll_inputs(&mut self, bus: &Bus) -> Result<u64, BusError> {
        let mut taken = 0;
        loop {
            let received = bus.esg.receive().map_err(|source| BusError::Receive {
                service: bus_schema::qos::ESG_SERVICE,
                source,
            })?;
            self.drain_aiding(bus)?;
            let Some(sample) = received else {
                return Ok(taken);
            };
            let (origin, esg) = (sample.origin(), *sample.payload());
            drop(sample);
            self.on_esg(bus, &esg, origin)?;
            taken += 1;
        }
    }

    /// For clock-driven strategies: which deadlines are due at `now_ns`.
    pub fn due_deadlines(&mut self, now_ns: u64) -> (bool, bool) {
        (self.esg_outage.due(now_ns), self.aiding_outage.due(now_ns))
    }

    /// `publish_mono_ns` of the last accepted ESG sample (the producer's clock: the hybrid
    /// strategy locks onto its period).
    pub fn last_esg_publish_mono_ns(&self) -> Option<u64> {
        self.esg_outage
            .seen()
            .then_some(self.held.source_publish_mono_ns)
            .filter(|t| *t > 0)
    }

    /// Flushes the estimate file and logs the run's totals; the first CSV error, if any.
    pub fn finish(mut self) -> Result<(), EstimateCsvError> {
        self.write_checkpoint("at shutdown");
        if let Some(mut csv) = self.csv.take() {
            if let Err(e) = csv.flush() {
                self.csv_error.get_or_insert(e);
            }
        }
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
        self.csv_error.map_or(Ok(()), Err)
    }

    fn drain_aiding(&mut self, bus: &Bus) -> Result<(), BusError> {
        loop {
            let received = bus.aiding.receive().map_err(|source| BusError::Receive {
                service: bus_schema::qos::AIDING_SERVICE,
                source,
            })?;
            let Some(sample) = received else {
                return Ok(());
            };
            let (origin, s) = (sample.origin(), *sample.payload());
            drop(sample);
            self.aiding_outage.arrived(monotonic_ns());
            if self
                .aiding_origin
                .replace(origin)
                .is_some_and(|o| o != origin)
            {
                tracing::info!("new publisher on ssgc/aiding: its sequence starts afresh");
                self.aiding_seq.reset();
            }
            match s
                .validate()
                .and_then(|()| self.aiding_seq.check(s.seq, s.t_ns))
            {
                Err(e) => {
                    if matches!(e, ValidationError::TimeBackwards { .. }) {
                        self.aiding_behind = Some(s);
                    }
                    self.reject("aiding", s.seq, &e);
                }
                Ok(gap) => {
                    self.counters.aiding_missed += gap;
                    self.counters.aiding_processed += 1;
                    if let Some(old) = self.aiding.push(aiding_input(&s)) {
                        let n = self.counters.reject(RejectReason::Other);
                        if n.is_power_of_two() {
                            tracing::warn!(
                                "aiding queue full (no ESG sample for long): dropped the \
                                 message of t_ns {}, {n} so far",
                                old.t_ns
                            );
                        }
                    }
                }
            }
        }
    }

    fn on_esg(
        &mut self,
        bus: &Bus,
        s: &EsgSample,
        origin: UniquePublisherId,
    ) -> Result<(), BusError> {
        self.esg_outage.arrived(monotonic_ns());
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
                if matches!(e, ValidationError::DuplicateSeq { .. }) {
                    return Ok(()); // the original was answered already
                }
                let flags = self.stale_flags();
                return self.publish_attitude(bus, self.held.for_sample(s, flags));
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
        let (result, applied) = self.timed_step(s, across_jump && !restart);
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
            let response = self.save_calibration();
            tracing::info!("at the switch to correction: {}", response.message());
        }
        if let Ok(StepOutput { reset: true, .. }) = result {
            tracing::info!("filter covariance reset to its a-priori values at t = {t_s:.2} s");
        }
        if let Ok(out) = &result {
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
                    tracing::warn!(
                        "heading degraded at t = {t_s:.2} s: the spin axis is near the local vertical (σ {:.1}′)",
                        out.heading_sigma.to_degrees() * 60.0
                    );
                } else {
                    tracing::info!("heading valid again at t = {t_s:.2} s");
                }
            }
        }
        let solution = self.solution(s, &result);
        let solution = self.heading_rate.apply(solution);
        self.publish_attitude(bus, solution)?;
        if applied {
            self.write_estimate(t_s, s.t_ns, solution.mode, result.as_ref().ok());
        }
        self.checkpoint_if_due(s.t_ns);
        Ok(())
    }

    /// Hands the due aiding to the core and runs its step, timed; whether the step applied
    /// aiding. Counts a step over its budget (the attitude gets `DEADLINE_MISSED`).
    fn timed_step(
        &mut self,
        s: &EsgSample,
        across_jump: bool,
    ) -> (Result<StepOutput, StepError>, bool) {
        while let Some(aid) = self.aiding.pop_due(s.t_ns) {
            self.est.aiding(&aid);
            self.aiding_in_core = true;
        }
        let input = esg_input(s);
        self.last_input = Some(input);
        let start = monotonic_ns();
        let result = if across_jump {
            self.est.step_across_time_jump(&input)
        } else {
            self.est.step(&input)
        };
        let step_ns = monotonic_ns().saturating_sub(start);

        let applied =
            self.aiding_in_core && !matches!(result, Err(StepError::TimeNotIncreasing { .. }));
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
        (result, applied)
    }

    /// The attitude answering an accepted sample after its step.
    fn solution(
        &mut self,
        s: &EsgSample,
        result: &Result<StepOutput, StepError>,
    ) -> AttitudeSolution {
        let mut flags = self.stale_flags();
        if self.over_budget {
            flags |= AttitudeSolution::DEADLINE_MISSED;
        }
        let mode = self.est.mode().code();
        match result {
            Ok(out) => {
                self.counters.esg_processed += 1;
                self.held.accept(s, mode);
                self.held.solved(out);
                if out.reference_stale {
                    flags |= AttitudeSolution::AIDING_STALE;
                }
                attitude::solved(s, out, mode, flags)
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
                self.held.accept(s, mode);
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
                attitude::unavailable(s, mode, flags)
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

    /// The held attitude during an ESG outage, its σ grown by prediction over the silence
    /// (wall time since the last sample: the outage of a real-time producer).
    fn coasting_solution(&self, now_ns: u64, flags: u32) -> AttitudeSolution {
        let mut a = self.held.solution(flags);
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
        a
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
        flags
    }

    fn write_estimate(&mut self, t_s: f64, t_ns: u64, mode: u32, out: Option<&StepOutput>) {
        let Some(csv) = self.csv.as_mut() else {
            return;
        };
        let snapshot = self.est.snapshot();
        let row = EstimateRow {
            t_s,
            t_ns,
            mode,
            heading: out.map_or(f64::NAN, |o| o.heading),
            heading_sigma: out.map_or(f64::NAN, |o| o.heading_sigma),
            degraded: out.is_some_and(|o| o.degraded),
            snapshot: &snapshot,
        };
        if let Err(e) = csv.write(&row) {
            self.csv_failed(e);
        }
    }

    fn csv_failed(&mut self, e: EstimateCsvError) {
        tracing::error!("{e}: the estimate CSV is closed, the service goes on");
        self.csv = None;
        self.csv_error.get_or_insert(e);
    }

    fn publish_attitude(&mut self, bus: &Bus, mut a: AttitudeSolution) -> Result<(), BusError> {
        a.seq = self.attitude_seq;
        a.publish_mono_ns = monotonic_ns();
        debug_assert!(a.validate().is_ok(), "{a:?}");
        bus.attitude.send_copy(a).map_err(|source| BusError::Send {
            service: bus_schema::qos::ATTITUDE_SERVICE,
            source,
        })?;
        self.attitude_seq += 1;
        // A wake-up hint for waiting clients; a failure only delays them.
        let _ = bus.attitude_event.notify();
        Ok(())
    }

    fn publish_status(&mut self, bus: &Bus) -> Result<(), BusError> {
        let snapshot = self.est.snapshot();
        let now = monotonic_ns();
        let mut status = status_sample(&StatusInputs {
            t_ns: self.held.t_ns,
            mode: self.modes.mode().code(),
            mode_reason: self.modes.reason() as u32,
            uptime_s: now.saturating_sub(self.start_mono_ns) as f64 * 1e-9,
            counters: &self.counters,
            esg_stale_events: self.esg_outage.events(),
            aiding_stale_events: self.aiding_outage.events(),
            steps: &self.steps,
            updates: &self.updates,
            snapshot: &snapshot,
            heading: self.held.heading,
            heading_sigma: self.held.heading_sigma,
        });
        status.seq = self.status_seq;
        status.publish_mono_ns = now;
        bus.status
            .send_copy(status)
            .map_err(|source| BusError::Send {
                service: bus_schema::qos::STATUS_SERVICE,
                source,
            })?;
        self.status_seq += 1;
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
        if let Some(csv) = self.csv.as_mut() {
            if let Err(e) = csv.flush_if_due(now_ns) {
                self.csv_failed(e);
            }
        }
        Ok(())
    }
}

/// The core of a run: the config's filter tuning and measurement period.
fn new_estimator(
    config: &ServiceConfig,
    prior: Prior,
    start_mode: StartMode,
) -> Estimator<HarmonicDriftModel> {
    let mut est = Estimator::with_model(HarmonicDriftModel, prior, start_mode);
    est.set_tuning(filter_tuning(config));
    est.set_measurement_period_ns(config.measurement_period_ns());
    est
}
