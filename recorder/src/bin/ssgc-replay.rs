//! `ssgc-replay FILE.mcap [--speed 1|N|max] [--services esg,aiding,imu,truth]`: publishes the
//! recorded inputs on the bus as `ssgc-sim` does (`docs/recording.md`).
//!
//! Same services and QoS (through `bus-schema`), the same lossless sending
//! ([`bus_schema::lockstep::send_lossless`]) with a notification on the event service after
//! each sample (at `max` once per [`LOCKSTEP_NOTIFY_EVERY`] samples of `ssgc/esg` and
//! `ssgc/imu`, and at the end), in the recording's order (the aiding of a step before its ESG sample). Each
//! sample keeps its recorded `seq` and `t_ns`; `publish_mono_ns` is stamped anew. `--speed 1`
//! keeps the recorded spacing of `t_ns` (absolute deadlines, [`sensors_sim::pacing::Pacer`]),
//! `N` is N times faster, `max` runs in lockstep with back-pressure after waiting for the
//! subscribers, as the simulator does. Attitude and status are outputs of the service and never
//! replayed.
//!
//! The whole file is read and checked before anything is published: a file that is not MCAP,
//! damaged, or whose channels or schemas are not ours is refused with one line and exit 2. A
//! file cut short (a recorder killed) is replayed up to its last complete message, with a
//! warning.
//!
//! Exit codes: 0 replayed (or stopped by SIGINT/SIGTERM); 1 bus error (no subscriber at
//! `max`, a consumer that stopped reading); 2 usage error or a file refused.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus_schema::lockstep::{self, NotifyBatch, SendLosslessError, LOCKSTEP_NOTIFY_EVERY};
use bus_schema::ports::{self, OpenError, PubSubService};
use bus_schema::{monotonic_ns, qos, AidingSample, EsgSample, ImuSample, Topic, TruthSample};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::BackpressureInfo;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;
use sensors_sim::pacing::Pacer;
use ssgc_recorder::{Kind, Recorded, Recording, RecordingError};

const USAGE: &str =
    "usage: ssgc-replay FILE.mcap [--speed 1|N|max] [--services esg,aiding[,imu,truth]]";
/// How long `--speed max` waits for the consumers to subscribe (as the simulator).
const SUBSCRIBER_WAIT: Duration = Duration::from_secs(30);
/// ESG samples between two checks that the lockstep consumers are still there.
const CONSUMER_CHECK: u64 = 1000;

/// Set once SIGINT/SIGTERM is seen: the replay ends, a blocked send gives up.
static STOP: AtomicBool = AtomicBool::new(false);

fn stopping() -> bool {
    if SignalHandler::termination_requested() {
        STOP.store(true, Ordering::Relaxed);
    }
    STOP.load(Ordering::Relaxed)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Speed {
    Factor(f64),
    Max,
}

struct Cli {
    file: std::path::PathBuf,
    speed: Speed,
    services: Vec<Kind>,
}

fn parse_args() -> Result<Option<Cli>, String> {
    let mut args = std::env::args().skip(1);
    let (mut file, mut speed) = (None, Speed::Factor(1.0));
    let mut services = Kind::INPUTS.to_vec();
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "--speed" => {
                let v = value("--speed")?;
                speed = match v.as_str() {
                    "max" => Speed::Max,
                    n => Speed::Factor(
                        n.parse()
                            .ok()
                            .filter(|f: &f64| f.is_finite() && *f > 0.0)
                            .ok_or(format!("--speed: {v:?} is not max or a positive number"))?,
                    ),
                };
            }
            "--services" => {
                services = Kind::parse_list(&value("--services")?)?;
                if let Some(k) = services
                    .iter()
                    .find(|k| matches!(k, Kind::Attitude | Kind::Status))
                {
                    return Err(format!(
                        "--services: {} is an output of ssgc-service and is never replayed",
                        k.service()
                    ));
                }
            }
            "-h" | "--help" => return Ok(None),
            other if other.starts_with('-') => return Err(format!("unknown option {other:?}")),
            path if file.is_none() => file = Some(path.into()),
            extra => return Err(format!("unexpected argument {extra:?}")),
        }
    }
    Ok(Some(Cli {
        file: file.ok_or("the recording FILE.mcap is required")?,
        speed,
        services,
    }))
}

#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error("{0}")]
    File(RecordingError),
    #[error("{0}")]
    Open(#[from] OpenError),
    #[error("{}: the recording holds no sample of {}", .0.display(), .1)]
    Empty(std::path::PathBuf, String),
    #[error(
        "--speed max: nobody subscribed to {0} within {SUBSCRIBER_WAIT:?} (start ssgc-service)"
    )]
    NoSubscriber(&'static str),
    #[error("--speed max: every subscriber left {0} after {1} samples")]
    ConsumerLeft(&'static str, u64),
    #[error("{0}")]
    Send(SendLosslessError),
    #[error("cannot notify {0}: {1}")]
    Notify(&'static str, String),
}

impl RunError {
    fn exit_code(&self) -> u8 {
        match self {
            RunError::File(_) | RunError::Empty(..) => 2,
            _ => 1,
        }
    }
}

fn main() -> ExitCode {
    if ports::capture_termination_signals() {
        STOP.store(true, Ordering::Relaxed);
    }
    let cli = match parse_args() {
        Ok(Some(cli)) => cli,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("ssgc-replay: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ssgc-replay: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// One replayed topic: service, lossless publisher and the notifier of its event service.
struct Outlet<T: Topic> {
    service: PubSubService<ipc::Service, T>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    sent: u64,
    /// As the simulator's: once per [`LOCKSTEP_NOTIFY_EVERY`] samples of `ssgc/esg` and
    /// `ssgc/imu` at `max`, after each sample otherwise.
    notify: NotifyBatch,
}

impl<T: Topic> Outlet<T> {
    fn open(node: &Node<ipc::Service>) -> Result<Self, OpenError> {
        let service = ports::open::<_, T>(node)?;
        // As the simulator's: RetryUntilDelivered with a sleep per retry (not iceoryx2's
        // yielding spin), given up at the stall timeout or a stop.
        let publisher = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(|info: &BackpressureInfo| {
                lockstep::on_full_buffer(info, stopping())
            })
            .create()
            .map_err(|source| OpenError::Publisher {
                service: T::QOS.service.to_owned(),
                source,
            })?;
        let notifier = ports::notifier(&ports::open_topic_event::<_, T>(node)?)?;
        Ok(Self {
            service,
            publisher,
            notifier,
            sent: 0,
            notify: NotifyBatch::default(),
        })
    }

    fn publish(&mut self, value: T) -> Result<(), RunError> {
        lockstep::send_lossless(
            &self.publisher,
            &self.service,
            value,
            qos::LOCKSTEP_STALL_TIMEOUT,
        )
        .map_err(RunError::Send)?;
        self.sent += 1;
        self.notify
            .sent(&self.notifier)
            .map_err(|e| RunError::Notify(T::QOS.event, format!("{e:?}")))
    }

    /// Notifies the samples sent since the last notification, if any.
    fn flush(&mut self) -> Result<(), RunError> {
        self.notify
            .flush(&self.notifier)
            .map_err(|e| RunError::Notify(T::QOS.event, format!("{e:?}")))
    }

    fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    fn wait_for_subscriber(&self, until: Instant) -> bool {
        while !stopping() && Instant::now() < until {
            if lockstep::wait_for_subscribers(&self.service, 1, Duration::from_millis(100)) {
                return true;
            }
        }
        false
    }
}

/// What the check of the file found.
struct Scan {
    /// Complete messages (the replay stops after them).
    messages: u64,
    /// Selected samples per topic.
    counts: Vec<(Kind, u64)>,
    /// `t_ns` of the first selected sample.
    first_t_ns: Option<u64>,
    /// The file was cut short.
    truncated: Option<RecordingError>,
}

fn scan(recording: &Recording, services: &[Kind]) -> Result<Scan, RunError> {
    let mut s = Scan {
        messages: 0,
        counts: services.iter().map(|&k| (k, 0)).collect(),
        first_t_ns: None,
        truncated: None,
    };
    // The structure and the topics of the chunks replayed, without decoding: the replay
    // decodes as it goes.
    for header in recording.headers_of(services) {
        match header {
            Ok((kind, t_ns)) => {
                if let Some(c) = s.counts.iter_mut().find(|(k, _)| *k == kind) {
                    s.messages += 1;
                    c.1 += 1;
                    s.first_t_ns.get_or_insert(t_ns);
                }
            }
            Err(e @ RecordingError::Truncated { messages, .. }) if messages > 0 => {
                s.truncated = Some(e);
            }
            Err(e) => return Err(RunError::File(e)),
        }
    }
    for (kind, n) in &s.counts {
        if *n == 0 && Kind::INPUTS.contains(kind) {
            return Err(RunError::Empty(
                recording.path().to_path_buf(),
                kind.service().to_owned(),
            ));
        }
    }
    Ok(s)
}

fn run(cli: &Cli) -> Result<(), RunError> {
    let recording = Recording::open(&cli.file).map_err(RunError::File)?;
    let scan = scan(&recording, &cli.services)?;
    if let Some(t) = &scan.truncated {
        eprintln!("ssgc-replay: warning: {t}; replaying those");
    }
    let node = ports::node("ssgc-replay")?;
    let want = |k: Kind| cli.services.contains(&k);
    let mut esg = want(Kind::Esg)
        .then(|| Outlet::<EsgSample>::open(&node))
        .transpose()?;
    let mut aiding = want(Kind::Aiding)
        .then(|| Outlet::<AidingSample>::open(&node))
        .transpose()?;
    let mut imu = want(Kind::Imu)
        .then(|| Outlet::<ImuSample>::open(&node))
        .transpose()?;
    let mut truth = want(Kind::Truth)
        .then(|| Outlet::<TruthSample>::open(&node))
        .transpose()?;

    if cli.speed == Speed::Max {
        let until = Instant::now() + SUBSCRIBER_WAIT;
        eprintln!("ssgc-replay: waiting up to {SUBSCRIBER_WAIT:?} for subscribers");
        if let Some(o) = &esg {
            if !o.wait_for_subscriber(until) && !stopping() {
                return Err(RunError::NoSubscriber(qos::ESG_SERVICE));
            }
        }
        if let Some(o) = &aiding {
            if !o.wait_for_subscriber(until) && !stopping() {
                return Err(RunError::NoSubscriber(qos::AIDING_SERVICE));
            }
        }
    }
    let pacer = match cli.speed {
        Speed::Factor(f) => Some(Pacer::new(10_000_000, f)),
        Speed::Max => {
            for o in esg.iter_mut() {
                o.notify.set_every(LOCKSTEP_NOTIFY_EVERY);
            }
            for o in imu.iter_mut() {
                o.notify.set_every(LOCKSTEP_NOTIFY_EVERY);
            }
            None
        }
    };
    let first_t_ns = scan.first_t_ns.unwrap_or(0);
    let started = Instant::now();
    let mut last_t_ns = first_t_ns;
    // Decoding on a thread of its own, a few batches ahead: the publishing loop only sends.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Vec<Recorded>, RecordingError>>(4);
    let decoding = std::thread::scope(|scope| -> Result<(), RunError> {
        let services = &cli.services;
        let recording = &recording;
        let messages = scan.messages as usize;
        scope.spawn(move || {
            let mut batch = Vec::with_capacity(DECODE_BATCH);
            for entry in recording.entries_of(services).take(messages) {
                match entry {
                    Ok(e) => batch.push(e.sample),
                    // The scan found where a torn file ends: no error before that.
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                }
                if batch.len() == DECODE_BATCH {
                    let full = std::mem::replace(&mut batch, Vec::with_capacity(DECODE_BATCH));
                    if tx.send(Ok(full)).is_err() || stopping() {
                        return;
                    }
                }
            }
            let _ = tx.send(Ok(batch));
        });
        for batch in rx.iter() {
            for sample in batch.map_err(RunError::File)? {
                if stopping() {
                    return Ok(());
                }
                publish_one(
                    cli,
                    &sample,
                    &pacer,
                    first_t_ns,
                    &mut last_t_ns,
                    (&mut esg, &mut aiding, &mut imu, &mut truth),
                )?;
            }
        }
        Ok(())
    });
    decoding?;
    if let Some(o) = imu.as_mut() {
        o.flush()?;
    }
    if let Some(o) = esg.as_mut() {
        o.flush()?;
    }
    report(
        started,
        first_t_ns,
        last_t_ns,
        (&esg, &aiding, &imu, &truth),
    );
    Ok(())
}

/// The outlets of one replay.
type Outlets<'a> = (
    &'a mut Option<Outlet<EsgSample>>,
    &'a mut Option<Outlet<AidingSample>>,
    &'a mut Option<Outlet<ImuSample>>,
    &'a mut Option<Outlet<TruthSample>>,
);

/// Publishes `sample` if its topic is replayed, at its time when paced.
fn publish_one(
    cli: &Cli,
    sample: &Recorded,
    pacer: &Option<Pacer>,
    first_t_ns: u64,
    last_t_ns: &mut u64,
    (esg, aiding, imu, truth): Outlets<'_>,
) -> Result<(), RunError> {
    let t_ns = sample.t_ns();
    let selected = match *sample {
        Recorded::Esg(_) => esg.is_some(),
        Recorded::Aiding(_) => aiding.is_some(),
        Recorded::Imu(_) => imu.is_some(),
        Recorded::Truth(_) => truth.is_some(),
        _ => false,
    };
    if !selected {
        return Ok(());
    }
    if let Some(p) = pacer {
        p.sleep_until(
            p.deadline_at_offset_ns(t_ns.saturating_sub(first_t_ns)),
            &STOP,
        );
        if stopping() {
            return Ok(());
        }
    }
    let sent = match *sample {
        Recorded::Esg(mut s) => esg.as_mut().map(|o| {
            s.publish_mono_ns = monotonic_ns();
            o.publish(s)
        }),
        Recorded::Aiding(mut s) => aiding.as_mut().map(|o| {
            s.publish_mono_ns = monotonic_ns();
            o.publish(s)
        }),
        Recorded::Imu(mut s) => imu.as_mut().map(|o| {
            s.publish_mono_ns = monotonic_ns();
            o.publish(s)
        }),
        Recorded::Truth(mut s) => truth.as_mut().map(|o| {
            s.publish_mono_ns = monotonic_ns();
            o.publish(s)
        }),
        _ => None,
    };
    match sent {
        Some(Err(_)) if stopping() => return Ok(()),
        Some(Err(e)) => return Err(e),
        _ => {}
    }
    *last_t_ns = t_ns;
    if cli.speed == Speed::Max {
        if let Some(o) = esg.as_ref() {
            if matches!(*sample, Recorded::Esg(_))
                && o.sent % CONSUMER_CHECK == 0
                && o.subscribers() == 0
            {
                return Err(RunError::ConsumerLeft(qos::ESG_SERVICE, o.sent));
            }
        }
    }
    Ok(())
}

/// The outlets of one replay, looked at for their counts.
type Counted<'a> = (
    &'a Option<Outlet<EsgSample>>,
    &'a Option<Outlet<AidingSample>>,
    &'a Option<Outlet<ImuSample>>,
    &'a Option<Outlet<TruthSample>>,
);

/// The last line: what was replayed, how fast.
fn report(
    started: Instant,
    first_t_ns: u64,
    last_t_ns: u64,
    (esg, aiding, imu, truth): Counted<'_>,
) {
    let wall = started.elapsed().as_secs_f64();
    let simulated = last_t_ns.saturating_sub(first_t_ns) as f64 * 1e-9;
    let mut parts = Vec::new();
    if let Some(o) = &esg {
        parts.push(format!("{} esg", o.sent));
    }
    if let Some(o) = &aiding {
        parts.push(format!("{} aiding", o.sent));
    }
    if let Some(o) = &imu {
        parts.push(format!("{} imu", o.sent));
    }
    if let Some(o) = &truth {
        parts.push(format!("{} truth", o.sent));
    }
    let end = if STOP.load(Ordering::Relaxed) {
        "stopped"
    } else {
        "done"
    };
    println!(
        "{end}: replayed {} ({simulated:.1} s of samples) in {wall:.3} s, speed-up {:.1}",
        parts.join(", "),
        if wall > 0.0 { simulated / wall } else { 0.0 }
    );
}

/// Samples per batch handed from the decoding thread to the publishing loop.
const DECODE_BATCH: usize = 256;
