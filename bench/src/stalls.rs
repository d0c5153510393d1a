//! `ssgc-bench stalls --seconds N [--json FILE]`: the machine's own noise, which bounds every
//! latency tail measured here whatever the pipeline.
//!
//! 1. **CPU stalls**: one thread pinned to each CPU spins on `CLOCK_MONOTONIC` for N s and
//!    records every gap between two consecutive reads longer than [`GAP_NS`]: time the thread
//!    was not running although it never blocked (the hypervisor or another task took the
//!    CPU). A sample whose path crosses such a gap is late by the gap.
//! 2. **Timer lateness**: one thread sleeps to absolute 100 Hz deadlines
//!    (`clock_nanosleep(TIMER_ABSTIME)`, timer slack 1 ns, as the hybrid wait and the
//!    simulator's pacer do) for N s and records how late each wake-up is: the cost of waking
//!    an idle CPU, which every event-driven or timed wait pays.
//! 3. **Cold working step**: the filter core's working step (the paper's calibration
//!    scenario, in-process, no bus; prediction steps, not the 1 % with an update) timed one
//!    by one, back to back and with a 100 Hz sleep before each: what an idle CPU costs the
//!    step itself (caches, TLB and branch predictors taken by whatever ran meanwhile), the
//!    difference between the criterion figure and the service's own counters at 100 Hz;
//!    and after the sleep with a throw-away step on a copy of the core first (what the
//!    hybrid wait does before it polls).

use std::path::Path;

use bus_schema::{monotonic_ns, sleep_until_monotonic_ns};
use hdrhistogram::Histogram;
use serde::Serialize;

use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::{SimStep, Simulator};

use crate::error::BenchError;
use crate::report::Machine;
use crate::throughput::{estimator, feed};

/// A gap longer than this between two clock reads of a spinning thread is a stall, ns.
pub const GAP_NS: u64 = 1_000_000;
/// Gaps longer than this are counted apart, ns.
const LONG_GAP_NS: u64 = 10_000_000;
/// The timer probe's period, ns (100 Hz, the working rate).
const TIMER_PERIOD_NS: u64 = 10_000_000;

/// What the spinning thread on one CPU saw.
#[derive(Debug, Clone, Serialize)]
pub struct CpuStalls {
    pub cpu: usize,
    /// Gaps longer than [`GAP_NS`].
    pub gaps: u64,
    /// Gaps longer than 10 ms.
    pub long_gaps: u64,
    /// Share of the wall time lost in gaps, %.
    pub lost_percent: f64,
    pub max_gap_us: f64,
    /// Whether the thread could be pinned to `cpu` (else it ran where the scheduler put it).
    pub pinned: bool,
}

/// How late a 100 Hz absolute sleep woke up, µs.
#[derive(Debug, Clone, Serialize)]
pub struct TimerLateness {
    pub wakeups: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Wake-ups more than 1 ms late, %.
    pub over_1ms_percent: f64,
}

fn spin(cpu: usize, seconds: f64) -> CpuStalls {
    let pinned = crate::peer::set_affinity(cpu).is_ok();
    let (start, span) = (monotonic_ns(), (seconds * 1e9) as u64);
    let (mut last, mut gaps, mut long_gaps, mut lost, mut max) = (start, 0, 0, 0, 0);
    loop {
        let now = monotonic_ns();
        let gap = now - last;
        if gap > GAP_NS {
            gaps += 1;
            long_gaps += u64::from(gap > LONG_GAP_NS);
            lost += gap;
            max = max.max(gap);
        }
        last = now;
        if now - start >= span {
            break;
        }
    }
    CpuStalls {
        cpu,
        gaps,
        long_gaps,
        lost_percent: 100.0 * lost as f64 / span.max(1) as f64,
        max_gap_us: max as f64 * 1e-3,
        pinned,
    }
}

fn timer(seconds: f64) -> Result<TimerLateness, BenchError> {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an integer and touches no memory of ours.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) };
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| BenchError::Bus(format!("histogram: {e}")))?;
    let n = ((seconds * 1e9) as u64 / TIMER_PERIOD_NS).max(1);
    let start = monotonic_ns() + TIMER_PERIOD_NS;
    let mut over = 0u64;
    for k in 0..n {
        let due = start + k * TIMER_PERIOD_NS;
        while monotonic_ns() < due {
            sleep_until_monotonic_ns(due);
        }
        let late = monotonic_ns() - due;
        over += u64::from(late > 1_000_000);
        h.saturating_record(late.max(1));
    }
    let q = |p: f64| h.value_at_quantile(p) as f64 * 1e-3;
    Ok(TimerLateness {
        wakeups: n,
        p50_us: q(0.5),
        p90_us: q(0.9),
        p99_us: q(0.99),
        max_us: h.max() as f64 * 1e-3,
        over_1ms_percent: 100.0 * over as f64 / n as f64,
    })
}

/// Step times of the core, µs.
#[derive(Debug, Clone, Serialize)]
pub struct StepTimes {
    pub steps: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Steps run before timing: the filter past INIT and its first updates.
const SETTLE_STEPS: usize = 2_000;
/// At most this many timed steps per step probe (10 min at 100 Hz): the steps are generated
/// beforehand, so that the simulator's work stays out of the timing, and held in memory.
const MAX_PROBE_STEPS: usize = 60_000;
/// The longest `--seconds` taken, s.
const MAX_SECONDS: f64 = 3_600.0;

/// How the step probe runs its steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pace {
    BackToBack,
    AfterSleep,
    /// After the sleep, a throw-away step on a copy of the core (the hybrid wait's warm-up).
    AfterSleepWarmed,
}

fn step_times(scenario: &Scenario, n: usize, pace: Pace) -> Result<StepTimes, BenchError> {
    let mut est = estimator(scenario)?;
    let mut scratch = Box::new(est.clone());
    let steps: Vec<SimStep> = Simulator::new(scenario).take(SETTLE_STEPS + n).collect();
    for step in &steps[..SETTLE_STEPS] {
        feed(&mut est, step);
    }
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| BenchError::Bus(format!("histogram: {e}")))?;
    let mut due = monotonic_ns() + TIMER_PERIOD_NS;
    for step in &steps[SETTLE_STEPS..] {
        if pace != Pace::BackToBack {
            while monotonic_ns() < due {
                sleep_until_monotonic_ns(due);
            }
            due += TIMER_PERIOD_NS;
        }
        if pace == Pace::AfterSleepWarmed {
            (*scratch).clone_from(&est);
            std::hint::black_box(feed(&mut scratch, std::hint::black_box(step)));
        }
        let t = monotonic_ns();
        std::hint::black_box(feed(&mut est, std::hint::black_box(step)));
        let ns = monotonic_ns() - t;
        // Prediction steps only, as the service's `step` counter: the 1 % with an update
        // would be their p99.
        if step.aiding.is_none() {
            h.saturating_record(ns.max(1));
        }
    }
    let q = |p: f64| h.value_at_quantile(p) as f64 * 1e-3;
    Ok(StepTimes {
        steps: h.len(),
        p50_us: q(0.5),
        p99_us: q(0.99),
        max_us: h.max() as f64 * 1e-3,
    })
}

/// Runs the probes; prints them and writes `json`.
pub fn run(seconds: f64, scenario: &Path, json: Option<&Path>) -> Result<(), BenchError> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= MAX_SECONDS) {
        return Err(BenchError::Usage(format!(
            "--seconds must be a number of seconds in (0, {MAX_SECONDS}], not {seconds}"
        )));
    }
    // Before the probes run: a bad scenario is an error at once.
    let scenario = Scenario::load(scenario)?;
    let machine = Machine::here();
    let cpus = machine.nproc.max(1);
    let handles: Vec<_> = (0..cpus)
        .map(|cpu| std::thread::spawn(move || spin(cpu, seconds)))
        .collect();
    let stalls: Vec<CpuStalls> = handles
        .into_iter()
        .map(|h| {
            h.join()
                .map_err(|_| BenchError::Peer("a probe thread panicked".into()))
        })
        .collect::<Result<_, _>>()?;
    let lateness = timer(seconds)?;
    let n = (((seconds * 1e9) as u64 / TIMER_PERIOD_NS).max(1) as usize).min(MAX_PROBE_STEPS);
    let hot = step_times(&scenario, n, Pace::BackToBack)?;
    let cold = step_times(&scenario, n, Pace::AfterSleep)?;
    let warmed = step_times(&scenario, n, Pace::AfterSleepWarmed)?;
    println!(
        "ssgc-bench stalls: {} · {} CPUs · {} · {seconds} s per probe",
        machine.date_utc, machine.nproc, machine.cpu_model
    );
    for s in &stalls {
        println!(
            "CPU {}{}: spinning, lost {:.2} % of the time in {} gaps > 1 ms ({} > 10 ms), longest {:.1} ms",
            s.cpu,
            if s.pinned { "" } else { " (not pinned)" },
            s.lost_percent,
            s.gaps,
            s.long_gaps,
            s.max_gap_us * 1e-3
        );
    }
    println!(
        "100 Hz clock_nanosleep: {} wake-ups late by p50 {:.1} µs, p90 {:.1} µs, p99 {:.1} µs, max {:.1} µs; {:.2} % more than 1 ms late",
        lateness.wakeups,
        lateness.p50_us,
        lateness.p90_us,
        lateness.p99_us,
        lateness.max_us,
        lateness.over_1ms_percent
    );
    for (what, t) in [
        ("back to back", &hot),
        ("after a 100 Hz sleep", &cold),
        ("after a 100 Hz sleep and a warm-up step on a copy", &warmed),
    ] {
        println!(
            "core working step, {what}: {} steps, p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs",
            t.steps, t.p50_us, t.p99_us, t.max_us
        );
    }
    if let Some(path) = json {
        let report = serde_json::json!({
            "benchmark": "stalls",
            "machine": machine,
            "seconds": seconds,
            "cpus": stalls,
            "timer_100hz": lateness,
            "step_back_to_back": hot,
            "step_after_sleep": cold,
            "step_after_sleep_warmed": warmed,
        });
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .map_err(BenchError::io(format!("cannot write {}", path.display())))?;
    }
    Ok(())
}
