//! `ssgc-nmea`: the NMEA 0183 / gpsd bridge of the SSGC bus.
//!
//! ```text
//! ssgc-nmea out [--to DEST]... [--talker HE] [--rate-hz 10] [--sentences hdt,ths,rot,phtro] [--decimals 3]
//! ssgc-nmea in --from SRC [--from SRC]... [--position-sigma-m 10] [--heading-sigma-arcmin 10] [--role reference|coarse]
//! ```
//!
//! Exit codes: 0 stopped by SIGINT/SIGTERM or the input ended; 1 runtime error; 2 usage error
//! (one line on stderr).

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus_schema::ports::{self, capture_termination_signals};
use bus_schema::{
    monotonic_ns, sleep_until_monotonic_ns, utc_now_ns, AidingSample, AttitudeSolution,
};
use clap::{Parser, Subcommand, ValueEnum};
use iceoryx2::prelude::*;

use ssgc_nmea::aiding::{Assembler, Config, Role};
use ssgc_nmea::encode::{Heading, Sentence};
use ssgc_nmea::link::{self, Destination, Endpoint, Input};
use ssgc_nmea::parse::Reject;

#[derive(Debug, Parser)]
#[command(
    name = "ssgc-nmea",
    version,
    about = "NMEA 0183 / gpsd bridge of the SSGC"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum RoleArg {
    Reference,
    Coarse,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Heading out: HDT, THS, ROT, PHTRO from ssgc/attitude.
    Out {
        /// `-`, `udp:HOST:PORT`, `tcp:ADDR:PORT` (server), `serial:DEVICE:BAUD`; repeatable.
        #[arg(long = "to", value_name = "DEST", default_value = "-")]
        to: Vec<String>,
        /// Talker of HDT/THS/ROT (gpsd 3.22 drops HE: use IN there).
        #[arg(long, default_value = "HE")]
        talker: String,
        /// Sentence sets per second.
        #[arg(long, default_value_t = 10.0)]
        rate_hz: f64,
        /// Comma-separated: hdt, ths, rot, phtro.
        #[arg(long, default_value = "hdt,ths,rot,phtro")]
        sentences: String,
        /// Decimals of the heading, degrees.
        #[arg(long, default_value_t = 3)]
        decimals: usize,
        /// TTL of multicast datagrams.
        #[arg(long, default_value_t = 1)]
        multicast_ttl: u32,
        /// An attitude older than this (ms, monotonic) counts as none: the invalid forms go.
        #[arg(long, default_value_t = 500)]
        max_age_ms: u64,
        /// Stops after this many sentence sets (tests).
        #[arg(long)]
        count: Option<u64>,
    },
    /// Aiding in: NMEA or gpsd → ssgc/aiding.
    In {
        /// `-`, `udp:ADDR:PORT`, `tcp:HOST:PORT`, `serial:DEVICE:BAUD`, `file:PATH`, `gpsd:HOST:PORT`.
        #[arg(long = "from", value_name = "SRC", required = true)]
        from: Vec<String>,
        /// Horizontal position σ when no GST gives one, m.
        #[arg(long, default_value_t = 10.0)]
        position_sigma_m: f64,
        /// σ of a true heading (HDT, THS, gpsd ATT), arc-minutes.
        #[arg(long, default_value_t = 10.0)]
        heading_sigma_arcmin: f64,
        /// What a true heading is: a reference (calibration) or a coarse one (correction start).
        #[arg(long, value_enum, default_value = "reference")]
        role: RoleArg,
        /// Rejects fixes older than this against the UTC clock, s (default: not checked).
        #[arg(long)]
        max_age_s: Option<f64>,
        /// `file:` pacing: `max` or `1` (at the sentences' times).
        #[arg(long, default_value = "1")]
        speed: String,
        /// Seconds between status lines.
        #[arg(long, default_value_t = 5.0)]
        status_every_s: f64,
        /// `udp:` sources send one whole epoch per datagram (as `ssgc-sim --aiding-to`): publish
        /// it at the datagram's end instead of at the next epoch's first sentence or 200 ms
        /// of silence.
        #[arg(long)]
        epoch_per_datagram: bool,
    },
}

fn main() -> ExitCode {
    init_tracing();
    let _ = capture_termination_signals();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                print!("{}", e.render());
                return ExitCode::SUCCESS;
            }
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            eprintln!("ssgc-nmea: {}", first.trim_start_matches("error: "));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Out {
            to,
            talker,
            rate_hz,
            sentences,
            decimals,
            multicast_ttl,
            max_age_ms,
            count,
        } => OutArgs {
            to,
            talker,
            rate_hz,
            sentences,
            decimals,
            multicast_ttl,
            max_age_ms,
            count,
        }
        .run(),
        Command::In {
            from,
            position_sigma_m,
            heading_sigma_arcmin,
            role,
            max_age_s,
            speed,
            status_every_s,
            epoch_per_datagram,
        } => run_in(InArgs {
            from,
            position_sigma_m,
            heading_sigma_arcmin,
            role,
            max_age_s,
            speed,
            status_every_s,
            epoch_per_datagram,
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(m)) => {
            eprintln!("ssgc-nmea: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("ssgc-nmea: {m}");
            ExitCode::from(1)
        }
    }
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

enum Failure {
    Usage(String),
    Runtime(String),
}

struct OutArgs {
    to: Vec<String>,
    talker: String,
    rate_hz: f64,
    sentences: String,
    decimals: usize,
    multicast_ttl: u32,
    max_age_ms: u64,
    count: Option<u64>,
}

/// Receive → sent latencies kept for the summary (a fixed ring, no allocation in the loop).
const LATENCY_RING: usize = 8192;

impl OutArgs {
    fn run(self) -> Result<(), Failure> {
        let usage = Failure::Usage;
        let talker: [u8; 2] = match self.talker.as_bytes() {
            [a, b] if a.is_ascii_uppercase() && b.is_ascii_uppercase() => [*a, *b],
            _ => {
                return Err(usage(format!(
                    "--talker {:?}: two upper-case letters",
                    self.talker
                )))
            }
        };
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100.0) {
            return Err(usage(format!("--rate-hz {}: in (0, 100]", self.rate_hz)));
        }
        if self.decimals > 6 {
            return Err(usage(format!("--decimals {}: at most 6", self.decimals)));
        }
        let mut set = Vec::new();
        for name in self.sentences.split(',') {
            let s = Sentence::from_name(name).ok_or_else(|| {
                usage(format!(
                    "--sentences: unknown {name:?} (hdt, ths, rot, phtro)"
                ))
            })?;
            if !set.contains(&s) {
                set.push(s);
            }
        }
        let heading = Heading {
            talker,
            decimals: self.decimals,
        };
        let endpoints: Vec<Endpoint> = self
            .to
            .iter()
            .map(|t| Endpoint::parse(t))
            .collect::<Result<_, _>>()
            .map_err(usage)?;
        let chars_per_set: usize = set.iter().map(|s| heading.max_len(*s)).sum();
        for e in &endpoints {
            if let Endpoint::Serial { device, baud } = e {
                let capacity = f64::from(*baud) / 10.0; // 8N1: 10 bits a character
                let need = chars_per_set as f64 * self.rate_hz;
                if need > capacity {
                    let fits = (capacity / chars_per_set as f64 * 10.0).floor() / 10.0;
                    return Err(usage(format!(
                        "serial:{device}:{baud} carries {capacity:.0} characters/s; {} at {} Hz needs {need:.0}: at most {fits} Hz fits",
                        self.sentences, self.rate_hz
                    )));
                }
            }
        }
        let mut destinations: Vec<Destination> = endpoints
            .iter()
            .map(|e| Destination::open(e, self.multicast_ttl))
            .collect::<Result<_, _>>()
            .map_err(Failure::Runtime)?;

        let node = ports::node("ssgc-nmea-out").map_err(|e| Failure::Runtime(e.to_string()))?;
        let mut subscriber = None;
        let mut latest: Option<AttitudeSolution> = None;
        let mut latest_mono_ns = 0u64;
        let mut no_service_logged = false;
        let period_ns = (1e9 / self.rate_hz) as u64;
        let max_age_ns = self.max_age_ms * 1_000_000;
        let mut next = monotonic_ns();
        let mut next_open = 0u64;
        let mut sets = 0u64;
        let mut send_errors = 0u64;
        let mut latencies = [0u64; LATENCY_RING];
        let cpu_start = cpu_time_ns();
        let wall_start = Instant::now();
        while !capture_termination_signals() && self.count.is_none_or(|c| sets < c) {
            let now = monotonic_ns();
            if subscriber.is_none() && now >= next_open {
                next_open = now + 1_000_000_000;
                subscriber = ports::open_existing::<ipc::Service, AttitudeSolution>(&node)
                    .and_then(|s| ports::subscriber(&s))
                    .ok();
            }
            let mut received_at = None;
            if let Some(sub) = &subscriber {
                loop {
                    match sub.receive() {
                        Ok(Some(sample)) => {
                            if sample.validate().is_ok() {
                                latest = Some(*sample);
                                latest_mono_ns = sample.publish_mono_ns;
                                received_at = Some(monotonic_ns());
                            }
                        }
                        Ok(None) => break,
                        Err(_) => {
                            subscriber = None;
                            break;
                        }
                    }
                }
            }
            let fresh =
                latest.filter(|_| monotonic_ns().saturating_sub(latest_mono_ns) <= max_age_ns);
            if fresh.is_none() && !no_service_logged {
                tracing::warn!(
                    "no fresh attitude on {}: sending the invalid forms at {} Hz",
                    bus_schema::qos::ATTITUDE_SERVICE,
                    self.rate_hz
                );
                no_service_logged = true;
            } else if fresh.is_some() && no_service_logged {
                tracing::info!("attitude received: sending headings");
                no_service_logged = false;
            }
            for s in &set {
                let mut line = heading.write(*s, fresh.as_ref());
                let Some(bytes) = line.finish() else { continue };
                for d in destinations.iter_mut() {
                    if d.send(bytes).is_err() {
                        send_errors += 1;
                        if send_errors.is_power_of_two() {
                            tracing::warn!("a destination failed to send ({send_errors} so far)");
                        }
                    }
                }
            }
            if let Some(at) = received_at {
                latencies[(sets as usize) % LATENCY_RING] =
                    monotonic_ns().saturating_sub(at).max(1);
            }
            sets += 1;
            next += period_ns;
            if next < monotonic_ns() {
                next = monotonic_ns(); // late: no burst to catch up
            }
            sleep_until_monotonic_ns(next);
        }
        let mut kept: Vec<u64> = latencies.iter().copied().filter(|l| *l > 0).collect();
        kept.sort_unstable();
        let pick = |q: f64| {
            kept.get(((kept.len() as f64 - 1.0) * q).round() as usize)
                .copied()
                .unwrap_or(0)
        };
        let wall_ns = wall_start.elapsed().as_nanos() as f64;
        let cpu = cpu_time_ns().saturating_sub(cpu_start) as f64 / wall_ns.max(1.0) * 100.0;
        tracing::info!(
            "out: {sets} sentence sets; receive→sent p50 {:.1} µs p99 {:.1} µs max {:.1} µs ({} samples); CPU {cpu:.2} % of a core",
            pick(0.5) as f64 / 1e3,
            pick(0.99) as f64 / 1e3,
            kept.last().copied().unwrap_or(0) as f64 / 1e3,
            kept.len()
        );
        Ok(())
    }
}

/// User + system CPU time of this process, ns (from /proc/self/stat; 0 if unreadable).
fn cpu_time_ns() -> u64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0;
    };
    let Some((_, rest)) = stat.rsplit_once(')') else {
        return 0;
    };
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = fields
        .get(11..13)
        .map_or(0, |f| f.iter().filter_map(|x| x.parse::<u64>().ok()).sum());
    ticks * 10_000_000 // USER_HZ = 100
}

struct InArgs {
    from: Vec<String>,
    position_sigma_m: f64,
    heading_sigma_arcmin: f64,
    role: RoleArg,
    max_age_s: Option<f64>,
    speed: String,
    status_every_s: f64,
    epoch_per_datagram: bool,
}

fn run_in(args: InArgs) -> Result<(), Failure> {
    let usage = Failure::Usage;
    if !(args.position_sigma_m.is_finite() && args.position_sigma_m >= 0.0) {
        return Err(usage(format!(
            "--position-sigma-m {}: a σ ≥ 0",
            args.position_sigma_m
        )));
    }
    if !(args.heading_sigma_arcmin.is_finite() && args.heading_sigma_arcmin >= 0.0) {
        return Err(usage(format!(
            "--heading-sigma-arcmin {}: a σ ≥ 0",
            args.heading_sigma_arcmin
        )));
    }
    let max_age_ns = match args.max_age_s {
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e9) as u64),
        Some(s) => return Err(usage(format!("--max-age-s {s}: > 0"))),
        None => None,
    };
    let paced = match args.speed.as_str() {
        "max" => false,
        "1" => true,
        other => return Err(usage(format!("--speed {other:?}: 1 or max"))),
    };
    let endpoints: Vec<Endpoint> = args
        .from
        .iter()
        .map(|t| Endpoint::parse(t))
        .collect::<Result<_, _>>()
        .map_err(usage)?;
    let config = Config {
        position_sigma_m: args.position_sigma_m,
        heading_sigma_rad: (args.heading_sigma_arcmin / 60.0).to_radians(),
        role: match args.role {
            RoleArg::Reference => Role::Reference,
            RoleArg::Coarse => Role::Coarse,
        },
        max_age_ns,
        ..Config::default()
    };

    let node = ports::node("ssgc-nmea-in").map_err(|e| Failure::Runtime(e.to_string()))?;
    let service = ports::open::<ipc::Service, AidingSample>(&node)
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    let publisher = ports::publisher(&service).map_err(|e| Failure::Runtime(e.to_string()))?;
    let notifier = ports::notifier(
        &ports::open_topic_event::<ipc::Service, AidingSample>(&node)
            .map_err(|e| Failure::Runtime(e.to_string()))?,
    )
    .map_err(|e| Failure::Runtime(e.to_string()))?;

    let (tx, rx) = mpsc::channel::<Input>();
    let mut finite = 0usize;
    for e in endpoints {
        if matches!(e, Endpoint::Std | Endpoint::File(_)) {
            finite += 1;
        }
        start_source(e, tx.clone(), paced, args.epoch_per_datagram).map_err(Failure::Runtime)?;
    }
    drop(tx);

    let mut assembler = Assembler::new(config);
    let mut seq = 0u64;
    let mut last_input = Instant::now();
    let mut last_status = Instant::now();
    let status_every = Duration::from_secs_f64(args.status_every_s.max(0.1));
    let mut ended = 0usize;
    let mut publish = |sample: AidingSample| -> Result<(), Failure> {
        let mut s = sample;
        s.seq = seq;
        s.publish_mono_ns = monotonic_ns();
        if s.validate().is_err() {
            return Ok(()); // the assembler validated it already
        }
        publisher
            .send_copy(s)
            .map_err(|e| Failure::Runtime(format!("{}: {e:?}", bus_schema::qos::AIDING_SERVICE)))?;
        let _ = notifier.notify();
        seq += 1;
        Ok(())
    };
    tracing::info!("publishing on {}", bus_schema::qos::AIDING_SERVICE);
    while !capture_termination_signals() {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(input) => {
                last_input = Instant::now();
                let out = match input {
                    Input::Line(l) => assembler.line(&l, utc_now_ns()),
                    Input::Json(j) => ssgc_nmea::gpsd::feed(&mut assembler, &j, utc_now_ns()),
                    Input::Overlong => {
                        assembler.reject_input(Reject::Overlong);
                        None
                    }
                    Input::End => {
                        ended += 1;
                        None
                    }
                    Input::DatagramEnd => assembler.flush(),
                };
                if let Some(s) = out {
                    publish(s)?;
                }
                if finite > 0 && ended == finite {
                    break;
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_input.elapsed() > Duration::from_millis(200) {
            if let Some(s) = assembler.flush() {
                publish(s)?;
            }
        }
        if last_status.elapsed() >= status_every {
            last_status = Instant::now();
            tracing::info!("in: {}", assembler.counters().summary());
        }
    }
    if let Some(s) = assembler.flush() {
        publish(s)?;
    }
    // On stdout whatever the log filter: the run's account of every line.
    println!("in: {}", assembler.counters().summary());
    Ok(())
}

/// Starts the reader thread of one source.
fn start_source(
    e: Endpoint,
    tx: mpsc::Sender<Input>,
    paced: bool,
    epoch_per_datagram: bool,
) -> Result<(), String> {
    match e {
        Endpoint::Std => {
            std::thread::spawn(move || {
                link::read_lines(std::io::stdin(), &tx, false);
                let _ = tx.send(Input::End);
            });
        }
        Endpoint::File(path) => {
            let file = std::fs::File::open(&path).map_err(|e| format!("file:{path}: {e}"))?;
            std::thread::spawn(move || {
                if paced {
                    paced_file(file, &tx);
                } else {
                    link::read_lines(file, &tx, false);
                }
                let _ = tx.send(Input::End);
            });
        }
        Endpoint::Udp(addr) => {
            let socket = std::net::UdpSocket::bind(addr).map_err(|e| format!("udp:{addr}: {e}"))?;
            match link::enlarge_receive_buffer(&socket, link::UDP_RECEIVE_BUFFER_BYTES) {
                Some(bytes) => tracing::debug!("udp:{addr}: receive buffer {bytes} bytes"),
                None => tracing::warn!("udp:{addr}: the receive buffer could not be enlarged"),
            }
            std::thread::spawn(move || {
                let mut buf = [0u8; 65_536];
                while let Ok(n) = socket.recv(&mut buf) {
                    if !link::datagram_lines(&buf[..n], &tx)
                        || (epoch_per_datagram && tx.send(Input::DatagramEnd).is_err())
                    {
                        return;
                    }
                }
            });
        }
        Endpoint::Tcp(addr) => {
            std::thread::spawn(move || {
                link::reconnecting(addr, |stream| link::read_lines(stream, &tx, false))
            });
        }
        Endpoint::Gpsd(addr) => {
            std::thread::spawn(move || {
                link::reconnecting(addr, |mut stream| {
                    use std::io::Write;
                    if stream.write_all(ssgc_nmea::gpsd::WATCH.as_bytes()).is_err() {
                        return true;
                    }
                    link::read_lines(stream, &tx, true)
                })
            });
        }
        Endpoint::Serial { device, baud } => {
            let port = serialport::new(&device, baud)
                .timeout(Duration::from_millis(200))
                .open()
                .map_err(|e| format!("serial:{device}:{baud}: {e}"))?;
            std::thread::spawn(move || link::read_lines(port, &tx, false));
        }
    }
    Ok(())
}

/// A recorded log at its sentences' times: sleeps as much as the time of day advances
/// (capped at 10 s a step).
fn paced_file(file: std::fs::File, tx: &mpsc::Sender<Input>) {
    let (relay_tx, relay_rx) = mpsc::channel::<Input>();
    std::thread::spawn(move || {
        link::read_lines(file, &relay_tx, false);
    });
    let mut last_tod: Option<u64> = None;
    for input in relay_rx {
        if let Input::Line(l) = &input {
            if let Some(tod) = sentence_tod(l) {
                if let Some(prev) = last_tod.filter(|p| tod > *p) {
                    std::thread::sleep(Duration::from_nanos((tod - prev).min(10_000_000_000)));
                }
                last_tod = Some(tod);
            }
        }
        if tx.send(input).is_err() {
            return;
        }
    }
}

/// The time of day of a GGA, RMC, ZDA or GST line, ns.
fn sentence_tod(line: &[u8]) -> Option<u64> {
    let f = ssgc_nmea::sentence::frame(line).ok()?;
    if !matches!(&f.kind, b"GGA" | b"RMC" | b"ZDA" | b"GST") {
        return None;
    }
    let t = f.fields.split(',').next()?;
    let b = t.as_bytes();
    if b.len() < 6 || !b[..6].iter().all(u8::is_ascii_digit) {
        return None;
    }
    let h: u64 = t[0..2].parse().ok()?;
    let m: u64 = t[2..4].parse().ok()?;
    let s: f64 = t[4..].parse().ok()?;
    Some((h * 3600 + m * 60) * 1_000_000_000 + (s * 1e9) as u64)
}
