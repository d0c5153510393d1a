//! `ssgc-record --out FILE.mcap [--duration-s S] [--services LIST] [--compression zstd|lz4|none]
//! [--encoding protobuf|json]`:
//! records the `ssgc/*` publish-subscribe services into an MCAP file (`docs/recording.md`).
//!
//! Without `--services` it records every `ssgc/*` service with a known payload that exists,
//! looking for new ones twice a second; with it, it opens (or creates) the listed ones at once,
//! so that a recorder started before the producers misses nothing. Subscribers ask for the
//! largest buffer the services admit and are drained at every event; on the lossless topics a
//! full buffer holds the producer back (lockstep), so nothing is lost there at any speed.
//! SIGINT/SIGTERM or the end of `--duration-s` finish the file cleanly; the counts per service
//! (received, `seq` range, samples missed) are printed at the end.
//!
//! Exit codes: 0 finished; 1 runtime error (bus, disk); 2 usage error.

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus_schema::ports::{self, OpenError, PubSubService};
use bus_schema::{
    utc_now_ns, AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, Topic,
    TruthSample,
};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use iceoryx2::waitset::WaitSetRunResult;
use ssgc_recorder::{Compression, Encoding, Kind, Recorded, RecordingError, RecordingWriter};

const USAGE: &str = "usage: ssgc-record --out FILE.mcap [--duration-s S] [--services esg,imu,aiding,truth,attitude,status] [--compression zstd|lz4|none] [--encoding protobuf|json] [--attach FILE]...";
/// How often new services are looked for (without `--services`).
const DISCOVERY_INTERVAL: Duration = Duration::from_millis(500);
/// How often the current chunk is closed: at most this much is lost to a SIGKILL.
const FLUSH_INTERVAL: Duration = Duration::from_secs(1);
/// The longest sleep without an event (for the checks above).
const TICK: Duration = Duration::from_millis(100);
/// How often the writing thread takes what was received.
const WRITE_INTERVAL: Duration = Duration::from_millis(50);
/// Below this rate of samples (all topics) the streams are paced, not in lockstep: a drain of
/// fewer than [`SMALL_DRAIN`] samples puts the next wait off by [`COALESCE`], so that a 100 Hz
/// stream (≈ 200 samples/s) is drained in groups. Above it nothing waits: in lockstep the
/// simulator is held back by this recorder's ESG buffer, and a pause would stall it.
const PACED_RATE: f64 = 1_000.0;
/// See [`PACED_RATE`].
const SMALL_DRAIN: usize = 8;
/// See [`PACED_RATE`] (the buffers hold 5 s of attitude and 640 ms of ESG at 100 Hz).
const COALESCE: Duration = Duration::from_millis(20);
/// The window over which the rate of [`PACED_RATE`] is measured.
const RATE_WINDOW: Duration = Duration::from_millis(100);

struct Cli {
    out: std::path::PathBuf,
    duration: Option<Duration>,
    services: Option<Vec<Kind>>,
    compression: Compression,
    encoding: Encoding,
    /// Files attached to the recording (`--attach`), with their contents.
    attach: Vec<(String, Vec<u8>)>,
}

fn parse_args() -> Result<Option<Cli>, String> {
    let mut args = std::env::args().skip(1);
    let (mut out, mut duration, mut services) = (None, None, None);
    let mut compression = Compression::Zstd;
    let mut encoding = Encoding::default();
    let mut attach = Vec::new();
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "--out" => out = Some(value("--out")?.into()),
            "--duration-s" => {
                let v = value("--duration-s")?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0)
                    .ok_or(format!("--duration-s: {v:?} is not a positive number"))?;
                duration = Some(Duration::from_secs_f64(s));
            }
            "--services" => services = Some(Kind::parse_list(&value("--services")?)?),
            "--compression" => {
                let v = value("--compression")?;
                compression = Compression::parse(&v)
                    .ok_or(format!("--compression: {v:?} is not zstd, lz4 or none"))?;
            }
            "--encoding" => {
                let v = value("--encoding")?;
                encoding = Encoding::parse(&v)
                    .ok_or(format!("--encoding: {v:?} is not protobuf or json"))?;
            }
            "--attach" => {
                let path = std::path::PathBuf::from(value("--attach")?);
                let data = std::fs::read(&path)
                    .map_err(|e| format!("--attach {}: {e}", path.display()))?;
                let name = path.file_name().map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                attach.push((name, data));
            }
            "-h" | "--help" => return Ok(None),
            other => return Err(format!("unknown option {other:?}")),
        }
    }
    let out = out.ok_or("--out FILE.mcap is required")?;
    Ok(Some(Cli {
        out,
        duration,
        services,
        compression,
        encoding,
        attach,
    }))
}

/// Counts of one service: what was received against the publishers' `seq`.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    received: u64,
    first_seq: Option<u64>,
    last_seq: u64,
    /// Samples skipped in `seq` (lost, or overwritten on a latest-value topic).
    missed: u64,
    /// Times `seq` went back (a restarted publisher).
    restarts: u64,
    /// Copies of a sample already recorded, dropped (see [`Recent`]).
    duplicates: u64,
}

/// The `(seq, publish_mono_ns)` of the last samples of a topic. A lossless producer sends a
/// sample again while a subscriber is still connecting ([`bus_schema::lockstep::send_lossless`]),
/// so a subscriber already connected gets it twice: the copy has the same stamp, a restarted
/// producer's sample another one.
struct Recent {
    keys: [(u64, u64); 256],
    next: usize,
}

impl Recent {
    fn new() -> Self {
        Self {
            keys: [(u64::MAX, u64::MAX); 256],
            next: 0,
        }
    }

    /// True if the sample was seen; otherwise remembers it.
    fn seen(&mut self, key: (u64, u64)) -> bool {
        if self.keys.contains(&key) {
            return true;
        }
        self.keys[self.next] = key;
        self.next = (self.next + 1) % self.keys.len();
        false
    }
}

impl Counts {
    fn add(&mut self, seq: u64) {
        match self.first_seq {
            None => self.first_seq = Some(seq),
            Some(_) if seq > self.last_seq => self.missed += seq - self.last_seq - 1,
            Some(_) => self.restarts += 1,
        }
        self.last_seq = seq;
        self.received += 1;
    }
}

/// A payload the recorder knows.
trait Recordable: Topic {
    const KIND: Kind;
    fn wrap(self) -> Recorded;
    fn seq(&self) -> u64;
    fn stamp(&self) -> u64;
}

macro_rules! recordable {
    ($($t:ty => $k:ident),*) => {$(
        impl Recordable for $t {
            const KIND: Kind = Kind::$k;
            fn wrap(self) -> Recorded {
                Recorded::$k(self)
            }
            fn seq(&self) -> u64 {
                self.seq
            }
            fn stamp(&self) -> u64 {
                self.publish_mono_ns
            }
        }
    )*};
}
recordable!(EsgSample => Esg, ImuSample => Imu, AidingSample => Aiding, TruthSample => Truth,
    AttitudeSolution => Attitude, StatusSample => Status);

/// One recorded service: its subscriber and counts (the listener lives apart, see [`Taps`]).
trait Tap {
    fn kind(&self) -> Kind;
    /// Takes every waiting sample into `out` with its receive time.
    fn drain(&mut self, out: &mut Vec<(u64, Recorded)>) -> Result<(), String>;
    fn counts(&self) -> Counts;
}

struct TypedTap<T: Recordable> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    _service: PubSubService<ipc::Service, T>,
    counts: Counts,
    recent: Recent,
}

impl<T: Recordable> Tap for TypedTap<T> {
    fn kind(&self) -> Kind {
        T::KIND
    }
    fn drain(&mut self, out: &mut Vec<(u64, Recorded)>) -> Result<(), String> {
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let value = *sample;
                    if self.recent.seen((value.seq(), value.stamp())) {
                        self.counts.duplicates += 1;
                        continue;
                    }
                    self.counts.add(value.seq());
                    out.push((utc_now_ns(), value.wrap()));
                }
                Ok(None) => return Ok(()),
                Err(e) => return Err(format!("cannot receive from {}: {e:?}", T::QOS.service)),
            }
        }
    }
    fn counts(&self) -> Counts {
        self.counts
    }
}

/// Opens the service of `T` (creating it only when `create`), a subscriber with the largest
/// buffer it admits, and the listener of its event service.
fn open_tap<T: Recordable>(
    node: &Node<ipc::Service>,
    create: bool,
) -> Result<(Box<dyn Tap>, Listener<ipc::Service>), OpenError> {
    let service = if create {
        ports::open::<_, T>(node)?
    } else {
        ports::open_existing::<_, T>(node)?
    };
    let subscriber = ports::subscriber_with_buffer(&service, T::QOS.subscriber_max_buffer_size)?;
    let listener = ports::listener(&ports::open_topic_event::<_, T>(node)?)?;
    let tap = TypedTap {
        subscriber,
        _service: service,
        counts: Counts::default(),
        recent: Recent::new(),
    };
    Ok((Box::new(tap), listener))
}

fn open_kind(
    node: &Node<ipc::Service>,
    kind: Kind,
    create: bool,
) -> Result<(Box<dyn Tap>, Listener<ipc::Service>), OpenError> {
    match kind {
        Kind::Esg => open_tap::<EsgSample>(node, create),
        Kind::Imu => open_tap::<ImuSample>(node, create),
        Kind::Aiding => open_tap::<AidingSample>(node, create),
        Kind::Truth => open_tap::<TruthSample>(node, create),
        Kind::Attitude => open_tap::<AttitudeSolution>(node, create),
        Kind::Status => open_tap::<StatusSample>(node, create),
    }
}

/// The `ssgc/*` publish-subscribe services that exist now: known topics, and the names of the
/// others.
fn discover(node: &Node<ipc::Service>) -> (Vec<Kind>, Vec<String>) {
    let (mut known, mut unknown) = (Vec::new(), Vec::new());
    let _ = ipc::Service::list(node.config(), |details| {
        let cfg = &details.static_details;
        let name = cfg.name().as_str().to_owned();
        if name.starts_with("ssgc/")
            && matches!(
                cfg.messaging_pattern(),
                MessagingPattern::PublishSubscribe(_)
            )
        {
            match Kind::from_service(&name) {
                Some(kind) => known.push(kind),
                None => unknown.push(name),
            }
        }
        CallbackProgression::Continue
    });
    known.sort();
    (known, unknown)
}

/// The subscribers (mutated while draining) and their listeners (borrowed by the WaitSet).
struct Taps {
    taps: Vec<Box<dyn Tap>>,
    listeners: Vec<Listener<ipc::Service>>,
}

impl Taps {
    fn has(&self, kind: Kind) -> bool {
        self.taps.iter().any(|t| t.kind() == kind)
    }
}

#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error("{0}")]
    Open(#[from] OpenError),
    #[error("{0}")]
    File(#[from] RecordingError),
    #[error("{0}")]
    Bus(String),
}

fn main() -> ExitCode {
    let signalled = ports::capture_termination_signals();
    let cli = match parse_args() {
        Ok(Some(cli)) => cli,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("ssgc-record: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(&cli, signalled) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ssgc-record: {e}");
            ExitCode::from(1)
        }
    }
}

/// What the receiving thread hands to the writing thread.
enum ToWriter {
    Add(Kind),
    Batch(Vec<(u64, Recorded)>),
}

/// The writing thread: encodes and compresses off the receiving thread, so that draining the
/// subscribers is never held up by the file. Returns the file size.
fn spawn_writer(
    mut writer: RecordingWriter,
    rx: mpsc::Receiver<ToWriter>,
) -> std::thread::JoinHandle<Result<u64, RecordingError>> {
    std::thread::spawn(move || {
        let mut last_flush = Instant::now();
        let mut last_log_time = 0u64;
        let mut open = true;
        while open {
            // Woken by a timer, not per batch: a few wake-ups a second at the working rate.
            std::thread::sleep(WRITE_INTERVAL);
            loop {
                match rx.try_recv() {
                    Ok(ToWriter::Add(kind)) => writer.add(kind)?,
                    Ok(ToWriter::Batch(batch)) => {
                        for (recv, sample) in batch {
                            // Receive times, made non-decreasing by the merge of a drain.
                            last_log_time = last_log_time.max(recv);
                            writer.write(&sample, last_log_time)?;
                        }
                    }
                    Err(mpsc::TryRecvError::Empty) => break,
                    Err(mpsc::TryRecvError::Disconnected) => {
                        open = false;
                        break;
                    }
                }
            }
            if last_flush.elapsed() >= FLUSH_INTERVAL {
                writer.flush()?;
                last_flush = Instant::now();
            }
        }
        writer.finish()
    })
}

fn run(cli: &Cli, mut stop: bool) -> Result<(), RunError> {
    let node = ports::node("ssgc-record")?;
    let mut writer =
        RecordingWriter::create_encoded(&cli.out, cli.compression, cli.encoding, "ssgc-record")?;
    for (name, data) in &cli.attach {
        writer.attach(name, data, utc_now_ns())?;
    }
    let (tx, rx) = mpsc::channel();
    let writing = spawn_writer(writer, rx);
    let mut taps = Taps {
        taps: Vec::new(),
        listeners: Vec::new(),
    };
    let mut warned: Vec<String> = Vec::new();
    if let Some(kinds) = &cli.services {
        for &kind in kinds {
            let (tap, listener) = open_kind(&node, kind, true)?;
            let _ = tx.send(ToWriter::Add(kind));
            taps.taps.push(tap);
            taps.listeners.push(listener);
        }
    }
    let started = Instant::now();
    let mut last_discovery: Option<Instant> = None;
    let mut per_topic: Vec<Vec<(u64, Recorded)>> = Vec::new();
    // Paced streams until the rate says otherwise (see PACED_RATE).
    let (mut paced, mut window_start, mut window_samples) = (true, Instant::now(), 0usize);
    eprintln!(
        "ssgc-record: recording into {} (Ctrl-C to finish)",
        cli.out.display()
    );
    let mut failed = false;
    while !stop {
        if cli.services.is_none()
            && last_discovery.is_none_or(|t| t.elapsed() >= DISCOVERY_INTERVAL)
        {
            last_discovery = Some(Instant::now());
            let (known, unknown) = discover(&node);
            for kind in known {
                if taps.has(kind) {
                    continue;
                }
                match open_kind(&node, kind, false) {
                    Ok((tap, listener)) => {
                        let _ = tx.send(ToWriter::Add(kind));
                        eprintln!("ssgc-record: recording {}", kind.service());
                        taps.taps.push(tap);
                        taps.listeners.push(listener);
                    }
                    Err(e) if !warned.contains(&e.to_string()) => {
                        eprintln!("ssgc-record: not recording {}: {e}", kind.service());
                        warned.push(e.to_string());
                    }
                    Err(_) => {}
                }
            }
            for name in unknown {
                if !warned.contains(&name) {
                    eprintln!(
                        "ssgc-record: not recording {name}: payload unknown to this recorder"
                    );
                    warned.push(name);
                }
            }
        }
        // A WaitSet over the current listeners, until the set of services changes.
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| RunError::Bus(format!("cannot create a WaitSet: {e:?}")))?;
        let mut guards = Vec::with_capacity(taps.listeners.len());
        for l in &taps.listeners {
            guards.push(
                waitset
                    .attach_notification(l)
                    .map_err(|e| RunError::Bus(format!("cannot attach a listener: {e:?}")))?,
            );
        }
        let _tick = waitset
            .attach_interval(TICK)
            .map_err(|e| RunError::Bus(format!("cannot attach an interval: {e:?}")))?;
        loop {
            let result = waitset
                .wait_and_process_once(|_| CallbackProgression::Continue)
                .map_err(|e| RunError::Bus(format!("WaitSet: {e:?}")))?;
            if matches!(
                result,
                WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
            ) {
                stop = true;
            }
            for l in &taps.listeners {
                let _ = l.try_wait(|_| {});
            }
            let mut batch = Vec::new();
            drain_all(&mut taps.taps, &mut per_topic, &mut batch, false)?;
            let small = batch.len() < SMALL_DRAIN;
            window_samples += batch.len();
            if window_start.elapsed() >= RATE_WINDOW {
                let rate = window_samples as f64 / window_start.elapsed().as_secs_f64();
                paced = rate < PACED_RATE;
                (window_start, window_samples) = (Instant::now(), 0);
            }
            if !batch.is_empty() && tx.send(ToWriter::Batch(batch)).is_err() {
                // The writer stopped on an error: its result says which.
                failed = true;
                stop = true;
            }
            if cli.duration.is_some_and(|d| started.elapsed() >= d) {
                stop = true;
            }
            let rediscover = cli.services.is_none()
                && last_discovery.is_some_and(|t| t.elapsed() >= DISCOVERY_INTERVAL);
            if stop || rediscover {
                break;
            }
            if small && paced {
                std::thread::sleep(COALESCE);
            }
        }
    }
    // Whatever arrived meanwhile.
    if !failed {
        let mut batch = Vec::new();
        drain_all(&mut taps.taps, &mut per_topic, &mut batch, true)?;
        let _ = tx.send(ToWriter::Batch(batch));
    }
    drop(tx);
    let bytes = writing
        .join()
        .map_err(|_| RunError::Bus("the writing thread panicked".to_owned()))??;
    let wall = started.elapsed().as_secs_f64();
    let cpu = cpu_seconds();
    println!(
        "recorded {} in {wall:.1} s: {bytes} bytes, CPU {cpu:.2} s ({:.2} % of a core)",
        cli.out.display(),
        100.0 * cpu / wall.max(1e-9)
    );
    let mut taps_sorted: Vec<_> = taps.taps.iter().collect();
    taps_sorted.sort_by_key(|t| t.kind());
    for tap in taps_sorted {
        let c = tap.counts();
        let range = match c.first_seq {
            Some(first) => format!("seq {first}..{}", c.last_seq),
            None => "no sample".to_owned(),
        };
        println!(
            "{}: received {} ({range}), missed {}, publisher restarts {}, re-sent copies dropped {}",
            tap.kind().service(),
            c.received,
            c.missed,
            c.restarts,
            c.duplicates
        );
    }
    Ok(())
}

/// Drains every subscriber, ESG first (so that the aiding of every ESG sample drained is
/// drained too: it was published before), and merges the topics by (`t_ns`, step order)
/// keeping each topic's own order.
fn drain_all(
    taps: &mut [Box<dyn Tap>],
    per_topic: &mut Vec<Vec<(u64, Recorded)>>,
    batch: &mut Vec<(u64, Recorded)>,
    flush: bool,
) -> Result<(), RunError> {
    per_topic.resize_with(taps.len(), Vec::new);
    let mut order: Vec<usize> = (0..taps.len()).collect();
    order.sort_by_key(|&i| (taps[i].kind() != Kind::Esg, taps[i].kind()));
    for &i in &order {
        taps[i].drain(&mut per_topic[i]).map_err(RunError::Bus)?;
    }
    // Samples later than the last ESG sample taken wait for the next drain: the other topics
    // are read after ESG, so they may already hold a step whose ESG sample is still unread.
    let esg = order
        .first()
        .copied()
        .filter(|&i| taps[i].kind() == Kind::Esg);
    // A drain without ESG (the producer idle or gone) holds nothing back.
    let limit = match esg {
        Some(i) if !flush => per_topic[i].last().map_or(u64::MAX, |(_, s)| s.t_ns()),
        _ => u64::MAX,
    };
    let mut heads = vec![0usize; per_topic.len()];
    loop {
        let next = (0..per_topic.len())
            .filter(|&i| heads[i] < per_topic[i].len())
            .min_by_key(|&i| {
                let s = &per_topic[i][heads[i]].1;
                (s.t_ns(), s.kind())
            });
        let Some(i) = next else { break };
        if per_topic[i][heads[i]].1.t_ns() > limit {
            break;
        }
        batch.push(per_topic[i][heads[i]]);
        heads[i] += 1;
    }
    for (list, taken) in per_topic.iter_mut().zip(heads) {
        list.drain(..taken);
    }
    Ok(())
}

/// User and system CPU time of this process so far (both threads), s.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return f64::NAN;
    }
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    seconds(usage.ru_utime) + seconds(usage.ru_stime)
}
