//! The service's counters and the `StatusSample` built from them, the cycle statistics and
//! the estimator's snapshot.
//!
//! Before the first ESG sample the status says *waiting*: `t_ns` = 0, `esg_processed` = 0,
//! mode INIT with reason `startup`, heading NaN.
//!
//! ```
//! use bus_schema::RejectReason;
//! use ssgc_service::pipeline::status::Counters;
//!
//! let mut counters = Counters::default();
//! assert_eq!(counters.reject(RejectReason::NonFinite), 1);
//! assert_eq!(counters.rejected[RejectReason::NonFinite.index()], 1);
//! ```

use bus_schema::{RejectReason, StatusSample, VerticalSource};

use crate::core::estimator::EstimateSnapshot;
use crate::pipeline::attitude::Held;
use crate::pipeline::cycle_stats::CycleStats;

/// Event counters of a run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    /// ESG samples accepted and stepped (solved or not).
    pub esg_processed: u64,
    /// Aiding messages accepted.
    pub aiding_processed: u64,
    /// ESG samples missed (sequence gaps).
    pub esg_missed: u64,
    /// Aiding messages missed (sequence gaps).
    pub aiding_missed: u64,
    /// Rejected inputs by [`RejectReason::index`].
    pub rejected: [u64; RejectReason::COUNT],
    /// Steps that took longer than the step budget.
    pub deadline_misses: u64,
    /// Accepted samples without a triad (degenerate geometry, polar latitude); not in the
    /// status sample, logged.
    pub no_triad: u64,
    /// Jumps of the ESG producer's clock (restarted producer, stepped clock).
    pub clock_jumps: u64,
    /// Filter restarts for a jump or gap too large to bridge (`runtime.max_bridge_s`); logged.
    pub filter_restarts: u64,
    /// IMU samples accepted.
    pub imu_processed: u64,
    /// IMU samples missed (sequence gaps).
    pub imu_missed: u64,
    /// Accepted IMU samples that met no ESG step of their time.
    pub imu_unpaired: u64,
    /// ESG steps without the IMU sample of their time, once an IMU was seen.
    pub esg_without_imu: u64,
}

impl Counters {
    /// Counts a rejection; returns the new count for that reason.
    pub fn reject(&mut self, reason: RejectReason) -> u64 {
        let n = &mut self.rejected[reason.index()];
        *n += 1;
        *n
    }
}

/// Everything a status sample reports besides its own `seq` and `publish_mono_ns`.
#[derive(Debug, Clone, Copy)]
pub struct StatusInputs<'a> {
    /// The last processed ESG sample's time, UTC ns (0: waiting for the first one).
    pub t_ns: u64,
    /// Mode code.
    pub mode: u32,
    /// Mode-reason code.
    pub mode_reason: u32,
    /// Seconds since the service started.
    pub uptime_s: f64,
    /// The counters.
    pub counters: &'a Counters,
    /// ESG outages so far.
    pub esg_stale_events: u64,
    /// Aiding outages so far.
    pub aiding_stale_events: u64,
    /// IMU outages so far.
    pub imu_stale_events: u64,
    /// Where roll and pitch come from.
    pub vertical_source: VerticalSource,
    /// The last accepted sample (its vertical).
    pub held: &'a Held,
    /// Cycle times of the prediction steps (no aiding message applied).
    pub steps: &'a CycleStats,
    /// Cycle times of the steps that applied an aiding message.
    pub updates: &'a CycleStats,
    /// The estimate.
    pub snapshot: &'a EstimateSnapshot,
    /// The last heading, rad (NaN if none).
    pub heading: f64,
    /// Its σ, rad.
    pub heading_sigma: f64,
}

/// The status sample of `i` (`seq` and `publish_mono_ns` are set when it is sent).
pub fn status_sample(i: &StatusInputs<'_>) -> StatusSample {
    let c = i.counters;
    let s = i.snapshot;
    StatusSample {
        t_ns: i.t_ns,
        mode: i.mode,
        mode_reason: i.mode_reason,
        uptime_s: i.uptime_s,
        esg_processed: c.esg_processed,
        aiding_processed: c.aiding_processed,
        esg_missed: c.esg_missed,
        aiding_missed: c.aiding_missed,
        rejected: c.rejected,
        esg_stale_events: i.esg_stale_events,
        aiding_stale_events: i.aiding_stale_events,
        deadline_misses: c.deadline_misses,
        gated_innovations: s.gated,
        step_p50_ns: i.steps.quantile_ns(0.5),
        step_p99_ns: i.steps.quantile_ns(0.99),
        step_max_ns: i.steps.max_ns(),
        update_p50_ns: i.updates.quantile_ns(0.5),
        update_p99_ns: i.updates.quantile_ns(0.99),
        update_max_ns: i.updates.max_ns(),
        coefficients_deg_h: s.coefficients,
        coefficients_sigma_deg_h: s.coefficient_sigmas,
        misalignment_rad: s.misalignment,
        misalignment_sigma_rad: s.misalignment_sigmas,
        c_enh_deg_h: s.c_enh,
        c_enh_sigma_deg_h: s.c_enh_sigmas,
        heading_rad: i.heading,
        heading_sigma_rad: i.heading_sigma,
        innovation_z: s.innovations,
        nis: s.nis,
        clock_jumps: c.clock_jumps,
        imu_processed: c.imu_processed,
        imu_missed: c.imu_missed,
        imu_stale_events: i.imu_stale_events,
        imu_unpaired: c.imu_unpaired,
        esg_without_imu: c.esg_without_imu,
        roll_rad: i.held.roll,
        pitch_rad: i.held.pitch,
        roll_sigma_rad: i.held.roll_sigma,
        pitch_sigma_rad: i.held.pitch_sigma,
        vertical_source: i.vertical_source as u32,
        ..StatusSample::default()
    }
}
