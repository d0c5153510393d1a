//! `ssgc-sim`: runs a scenario and publishes `ssgc/aiding`, `ssgc/esg` and `ssgc/truth`
//! (ARCHITECTURE.md). Paced in real time (`--speed 1`), N times faster (`--speed N`, absolute
//! deadlines on CLOCK_MONOTONIC), or in lockstep with its consumers (`--speed max`:
//! back-pressure, no sample ever lost).
//!
//! ```text
//! ssgc-sim --scenario scenarios/paper-fig3-calibration.toml --speed max --truth-csv truth.csv
//! ```
//!
//! Exit codes: 0 finished or stopped by SIGINT/SIGTERM; 1 runtime error (no subscriber at
//! `--speed max`, a consumer that stopped reading, a bug); 2 usage or input error (options,
//! scenario file, truth file path, another simulator holding `ssgc/esg`, `ssgc/aiding` or
//! `ssgc/truth`). Every error is one line on stderr.

mod cli;
mod publish;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus_schema::ports::OpenError;
use sensors_sim::scenario::{ImuGrade, Scenario, ScenarioError};
use sensors_sim::simulator::{SimStep, Simulator};
use tracing::{debug, info, warn};

use crate::cli::{Cli, ParseOutcome, Speed, TimeJump};
use crate::publish::{Bus, PublishError};
use sensors_sim::pacing::{Lateness, Pacer};
use sensors_sim::payloads::{aiding_sample, esg_sample, imu_sample, truth_sample};
use sensors_sim::truth_file::{TruthFile, TruthFileError};

/// The node name on the bus.
const NODE_NAME: &str = "ssgc-sim";
/// How long `--speed max` waits for the consumers to subscribe.
const SUBSCRIBER_WAIT: Duration = Duration::from_secs(30);
/// Simulated time between two progress lines (debug).
const PROGRESS_EVERY_S: u64 = 600;
/// Steps between two checks that the lockstep consumers are still there.
const CONSUMER_CHECK_STEPS: u64 = 1000;

/// Set by SIGINT/SIGTERM: the run ends at the next step, a blocked send gives up at once.
static STOP: AtomicBool = AtomicBool::new(false);

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
enum RunError {
    /// The scenario file is missing or invalid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The truth file could not be created or written.
    #[error("{0}")]
    TruthFile(#[from] TruthFileError),
    /// The node or a port could not be opened.
    #[error("{0}")]
    Open(#[from] OpenError),
    /// `--aiding-to`: the UDP socket could not be opened, or `--speed max` was asked for.
    #[error("--aiding-to: {0}")]
    AidingTo(String),
    /// The stop handler could not be installed.
    #[error("cannot install the SIGINT/SIGTERM handler: {0}")]
    Signal(std::io::Error),
    /// `--speed max` found no consumer.
    #[error("--speed max: nobody subscribed to {service} within {timeout:?} (start ssgc-service)")]
    NoSubscriber {
        /// The service name.
        service: &'static str,
        /// How long it waited.
        timeout: Duration,
    },
    /// At `--speed max` every subscriber of a topic unsubscribed: nobody consumes the run.
    #[error("--speed max: every subscriber left {service} at step {step}")]
    ConsumerLeft {
        /// The service name.
        service: &'static str,
        /// The working step.
        step: u64,
    },
    /// A sample could not be published.
    #[error("step {step}: {source}")]
    Publish {
        /// The working step.
        step: u64,
        /// The cause.
        source: PublishError,
    },
}

impl RunError {
    fn exit_code(&self) -> u8 {
        match self {
            RunError::Scenario(_)
            | RunError::TruthFile(TruthFileError::Create { .. })
            | RunError::AidingTo(_) => 2,
            // Another simulator holds a stream: refused, as a user error.
            RunError::Open(e) if e.is_taken() => 2,
            _ => 1,
        }
    }
}

fn main() -> ExitCode {
    // First: a SIGINT/SIGTERM during start-up then stops the run cleanly instead of killing it.
    if let Err(e) = install_stop_handler() {
        eprintln!("ssgc-sim: {e}");
        return ExitCode::from(1);
    }
    let cli = match Cli::from_args() {
        Ok(cli) => cli,
        Err(ParseOutcome::Print(text)) => {
            print!("{text}");
            return ExitCode::SUCCESS;
        }
        Err(ParseOutcome::Usage(line)) => {
            eprintln!("ssgc-sim: {line}");
            return ExitCode::from(2);
        }
    };
    match start(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ssgc-sim: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Loads the inputs, runs, and flushes the truth file whatever the outcome. Every port is
/// dropped before this returns, so no shared memory is left behind.
fn start(cli: &Cli) -> Result<(), RunError> {
    if cli.aiding_to.is_some() && cli.speed == Speed::Max {
        return Err(RunError::AidingTo(
            "not with --speed max (UDP has no back-pressure)".into(),
        ));
    }
    let mut scenario = Scenario::load(&cli.scenario)?;
    if let Some(seed) = cli.seed {
        scenario.seed = seed;
    }
    init_tracing();
    let mut truth_file = cli
        .truth_csv
        .as_deref()
        .map(TruthFile::create)
        .transpose()?;
    let result = run(cli, &scenario, truth_file.as_mut());
    let flushed = truth_file.as_mut().map_or(Ok(()), TruthFile::flush);
    let summary = result?;
    flushed?;
    summary.log(cli.speed);
    Ok(())
}

fn init_tracing() {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
}

/// What a run did.
struct Summary {
    steps: u64,
    aiding: u64,
    truth: u64,
    imu: u64,
    simulated_s: f64,
    wall: Duration,
    stopped: bool,
    lateness: Lateness,
}

impl Summary {
    fn log(&self, speed: Speed) {
        let wall_s = self.wall.as_secs_f64();
        let speed_up = if wall_s > 0.0 {
            self.simulated_s / wall_s
        } else {
            f64::INFINITY
        };
        let end = if self.stopped { "stopped" } else { "done" };
        let timing = match speed {
            Speed::Factor(_) => format!(
                ", lateness mean {:.1} µs max {:.1} µs, {} steps more than a period late",
                self.lateness.mean_us(),
                self.lateness.max_us(),
                self.lateness.over_one_period()
            ),
            Speed::Max => String::new(),
        };
        info!(
            "{end}: published {} steps ({} aiding, {} truth, {} imu), {:.1} s simulated in \
             {wall_s:.3} s, speed-up {speed_up:.1}{timing}",
            self.steps, self.aiding, self.truth, self.imu, self.simulated_s
        );
    }
}

fn run(
    cli: &Cli,
    scenario: &Scenario,
    mut truth_file: Option<&mut TruthFile>,
) -> Result<Summary, RunError> {
    let with_imu = scenario.imu.grade != ImuGrade::Given;
    let mut bus = Bus::open(NODE_NAME, &STOP, cli.aiding_to.is_none(), with_imu)?;
    let mut nmea = cli.aiding_to.map(NmeaAiding::open).transpose()?;
    if STOP.load(Ordering::Relaxed) {
        warn!("a stop signal arrived during start-up");
    }
    let period_ns = scenario.working_period_ns();
    let steps = scenario
        .working_steps()
        .min(cli.max_steps.unwrap_or(u64::MAX));
    info!(
        scenario = %cli.scenario.display(),
        working_rate_hz = scenario.time.working_rate_hz,
        measurement_rate_hz = scenario.time.measurement_rate_hz,
        speed = %cli.speed,
        steps,
        seed = scenario.seed,
        "ssgc-sim starting"
    );
    let mut summary = Summary {
        steps: 0,
        aiding: 0,
        truth: 0,
        imu: 0,
        simulated_s: 0.0,
        wall: Duration::ZERO,
        stopped: false,
        lateness: Lateness::default(),
    };
    if cli.speed == Speed::Max && !wait_for_consumers(&bus)? {
        summary.stopped = true;
        return Ok(summary);
    }
    let pacer = match cli.speed {
        Speed::Factor(f) => Some(Pacer::new(period_ns, f)),
        Speed::Max => None,
    };
    if cli.speed == Speed::Max {
        bus.lockstep();
    }
    let progress_every = (PROGRESS_EVERY_S * 1_000_000_000 / period_ns).max(1);
    let mut sim = Simulator::new(scenario);
    let mut jumps = cli.time_jump_at.clone();
    let wall_start = Instant::now();
    for k in 0..steps {
        jump_if_due(&mut sim, &mut jumps, scenario);
        let Some(step) = sim.next_step() else { break };
        let paced = pacer.map(|p| {
            let deadline = p.deadline_ns(k);
            p.sleep_until(deadline, &STOP);
            (deadline, p.period_ns())
        });
        if STOP.load(Ordering::Relaxed) {
            break;
        }
        match publish_step(&mut bus, nmea.as_mut(), &step, truth_file.as_deref_mut()) {
            Ok(published_ns) => {
                if let Some((deadline, period_ns)) = paced {
                    summary.lateness.record(published_ns, deadline, period_ns);
                }
            }
            Err(_) if STOP.load(Ordering::Relaxed) => break,
            Err(StepError::Publish(source)) => return Err(RunError::Publish { step: k, source }),
            Err(StepError::TruthFile(e)) => return Err(e.into()),
        }
        summary.simulated_s = step.truth.t_s + period_ns as f64 * 1e-9;
        if cli.speed == Speed::Max && k % CONSUMER_CHECK_STEPS == 0 {
            let aiding = bus.aiding.as_ref().map(|a| (a.name(), a.subscribers()));
            for (service, subscribers) in [(bus.esg.name(), bus.esg.subscribers())]
                .into_iter()
                .chain(aiding)
            {
                if subscribers == 0 {
                    return Err(RunError::ConsumerLeft { service, step: k });
                }
            }
        }
        if k % progress_every == 0 && k > 0 {
            debug!(
                simulated_h = step.truth.t_s / 3600.0,
                steps = k,
                wall_s = wall_start.elapsed().as_secs_f64(),
                "progress"
            );
        }
    }
    // The consumer is told of the last samples (lockstep notifies once per batch of them).
    let flushed = bus.flush();
    summary.wall = wall_start.elapsed();
    if let Err(source) = flushed {
        if !STOP.load(Ordering::Relaxed) {
            return Err(RunError::Publish {
                step: bus.esg.published(),
                source,
            });
        }
    }
    summary.steps = bus.esg.published();
    summary.aiding = bus
        .aiding
        .as_ref()
        .map_or(nmea.as_ref().map_or(0, |n| n.epochs), |a| a.published());
    summary.truth = bus.truth.published();
    summary.imu = bus.imu.as_ref().map_or(0, |c| c.published());
    summary.stopped = STOP.load(Ordering::Relaxed);
    if summary.stopped {
        info!("stop requested (SIGINT/SIGTERM)");
    }
    Ok(summary)
}

/// `--time-jump-at`: applies (and removes) the first jump due at the simulator's next step.
/// Forward, the world runs on unpublished; backward, it is recomputed from the scenario start
/// up to the earlier time (the simulator is deterministic, so that is the world it was).
fn jump_if_due(sim: &mut Simulator, jumps: &mut Vec<TimeJump>, scenario: &Scenario) {
    let period_s = scenario.working_period_ns() as f64 * 1e-9;
    let now_s = sim.steps_done() as f64 * period_s;
    let Some(i) = jumps.iter().position(|j| now_s >= j.at_s - 0.5 * period_s) else {
        return;
    };
    let jump = jumps.remove(i);
    let steps = (jump.offset_s.abs() / period_s).round() as u64;
    if jump.offset_s > 0.0 {
        for _ in 0..steps {
            if sim.next_step().is_none() {
                break;
            }
        }
    } else {
        let target = sim.steps_done().saturating_sub(steps);
        *sim = Simulator::new(scenario);
        for _ in 0..target {
            sim.next_step();
        }
    }
    info!(
        "clock jump (--time-jump-at {}:{:+}): t = {now_s:.2} s -> {:.2} s",
        jump.at_s,
        jump.offset_s,
        sim.steps_done() as f64 * period_s
    );
}

/// `--speed max`: waits until ssgc/esg and ssgc/aiding have a subscriber, [`SUBSCRIBER_WAIT`]
/// in all. False if a stop signal came first.
fn wait_for_consumers(bus: &Bus) -> Result<bool, RunError> {
    info!("waiting up to {SUBSCRIBER_WAIT:?} for subscribers on ssgc/esg and ssgc/aiding");
    let start = Instant::now();
    let ready = bus
        .esg
        .wait_for_subscriber(SUBSCRIBER_WAIT, &STOP)
        .then_some(())
        .ok_or(bus.esg.name());
    let ready = ready.and_then(|()| {
        let left = SUBSCRIBER_WAIT.saturating_sub(start.elapsed());
        bus.aiding.as_ref().map_or(Ok(()), |a| {
            a.wait_for_subscriber(left, &STOP)
                .then_some(())
                .ok_or(a.name())
        })
    });
    match ready {
        _ if STOP.load(Ordering::Relaxed) => Ok(false),
        Ok(()) => Ok(true),
        Err(service) => Err(RunError::NoSubscriber {
            service,
            timeout: SUBSCRIBER_WAIT,
        }),
    }
}

/// `--aiding-to udp:HOST:PORT`: the aiding as NMEA datagrams, one per epoch.
struct NmeaAiding {
    socket: std::net::UdpSocket,
    to: std::net::SocketAddr,
    epochs: u64,
    failures: u64,
}

impl NmeaAiding {
    fn open(to: std::net::SocketAddr) -> Result<NmeaAiding, RunError> {
        let bind = if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
        let socket = std::net::UdpSocket::bind(bind)
            .map_err(|e| RunError::AidingTo(format!("{to}: {e}")))?;
        info!("aiding goes to udp:{to} as NMEA 0183 (ssgc/aiding is not published)");
        Ok(NmeaAiding {
            socket,
            to,
            epochs: 0,
            failures: 0,
        })
    }

    /// One datagram with the epoch's sentences; a failed send is counted and logged sparsely
    /// (nobody listening yet is not an error of the simulator).
    fn send(&mut self, sample: &bus_schema::AidingSample) {
        let mut datagram = Vec::with_capacity(512);
        for mut line in ssgc_nmea::encode::aiding_sentences(sample) {
            if let Some(bytes) = line.finish() {
                datagram.extend_from_slice(bytes);
            }
        }
        if self.socket.send_to(&datagram, self.to).is_err() {
            self.failures += 1;
            if self.failures.is_power_of_two() {
                warn!(
                    "--aiding-to udp:{}: {} sends failed",
                    self.to, self.failures
                );
            }
        }
        self.epochs += 1;
    }
}

/// Why one step could not be published.
enum StepError {
    Publish(PublishError),
    TruthFile(TruthFileError),
}

/// Publishes one step: the aiding and the IMU increments first (so a consumer that drains them
/// before each ESG sample sees them), then the ESG sample, then the truth and its CSV row. Returns the
/// `publish_mono_ns` of the ESG sample.
fn publish_step(
    bus: &mut Bus,
    nmea: Option<&mut NmeaAiding>,
    step: &SimStep,
    truth_file: Option<&mut TruthFile>,
) -> Result<u64, StepError> {
    if let Some(aiding) = &step.aiding {
        match (bus.aiding.as_mut(), nmea) {
            (Some(channel), _) => {
                channel
                    .publish(aiding_sample(aiding))
                    .map_err(StepError::Publish)?;
            }
            (None, Some(nmea)) => nmea.send(&aiding_sample(aiding)),
            (None, None) => {}
        }
    }
    if let (Some(channel), Some(imu)) = (bus.imu.as_mut(), &step.imu) {
        channel
            .publish(imu_sample(imu))
            .map_err(StepError::Publish)?;
    }
    let published_ns = bus
        .esg
        .publish(esg_sample(&step.esg))
        .map_err(StepError::Publish)?;
    if step.is_measurement() {
        bus.truth
            .publish(truth_sample(&step.truth))
            .map_err(StepError::Publish)?;
        if let Some(file) = truth_file {
            file.write(&step.truth).map_err(StepError::TruthFile)?;
        }
    }
    Ok(published_ns)
}

extern "C" fn on_stop_signal(_signal: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Installs the SIGINT/SIGTERM handler that sets [`STOP`], first thing in `main`.
///
/// iceoryx2 registers its own handlers for these signals the first time its signal handler is
/// used (creating shared memory, `Node::wait`, a WaitSet), once per process: that happens here
/// first, so that ours, installed after it, stays in place. The handler is one-shot
/// (`SA_RESETHAND`): a second Ctrl-C kills a process that does not stop.
fn install_stop_handler() -> Result<(), RunError> {
    if bus_schema::ports::capture_termination_signals() {
        STOP.store(true, Ordering::Relaxed);
    }
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid; the handler only stores to an atomic, which is
        // async-signal-safe; sigemptyset and sigaction get valid pointers.
        let rc = unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_stop_signal as extern "C" fn(libc::c_int) as usize;
            action.sa_flags = libc::SA_RESTART | libc::SA_RESETHAND;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, core::ptr::null_mut())
        };
        if rc != 0 {
            return Err(RunError::Signal(std::io::Error::last_os_error()));
        }
    }
    Ok(())
}
