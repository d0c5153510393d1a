//! `ssgc experiment --aiding-via nmea`: the aiding reaches the service through the NMEA bridge
//! instead of the bus (docs/nmea.md, issue 14):
//!
//! ```text
//! ssgc-sim --aiding-to udp:127.0.0.1:PORT  →  ssgc-nmea in --from udp:127.0.0.1:PORT  →  ssgc/aiding  →  ssgc-service
//! ```
//!
//! The bridge is a third child (log `nmea-in.log` in the out dir), started after the service
//! listens and before the simulator, once its UDP port is bound (so the first epoch, which
//! carries the coarse heading, is not lost); it is stopped after the simulator's run. UDP has
//! no back-pressure, so only a finite `--speed N` is accepted.
//!
//! Either way the run ends with `aiding.json` in the out dir: the epochs the simulator sent
//! (the rows of `truth.csv`, one per measurement instant), the bridge's counters (NMEA only)
//! and the aiding counters of the service's last status.

use std::ffi::OsString;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::{monotonic_ns, RejectReason, StatusSample};
use iceoryx2::prelude::*;

use crate::bus::{BusError, Feed};
use crate::children::{locate, stop_all, Child, Stopped};
use crate::launch::{self, LaunchError};

/// The bridge's executable.
pub const BRIDGE: &str = "ssgc-nmea";
/// How long the bridge may take to bind its UDP port.
pub const BRIDGE_READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the bridge may take to publish its last epoch and exit after SIGINT.
pub const BRIDGE_EXIT_GRACE: Duration = Duration::from_secs(5);
/// Longest wait for a status of the service that follows the bridge's exit.
const FINAL_STATUS_TIMEOUT: Duration = Duration::from_secs(5);

/// Where the aiding comes from in `ssgc experiment`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum AidingVia {
    /// `ssgc/aiding` published by the simulator.
    #[default]
    Bus,
    /// NMEA 0183 over UDP on loopback, through `ssgc-nmea in`.
    Nmea,
}

/// Why the NMEA aiding chain could not run.
#[derive(Debug, thiserror::Error)]
pub enum NmeaAidingError {
    /// `--speed max` was asked for.
    #[error("--aiding-via nmea needs a finite --speed N (UDP has no back-pressure), not max")]
    SpeedMax,
    /// `--in-process` was asked for.
    #[error("--aiding-via nmea runs over the bus: not with --in-process")]
    InProcess,
    /// No UDP port could be reserved.
    #[error("no free UDP port on 127.0.0.1: {0}")]
    Port(std::io::Error),
    /// The bridge did not bind its port in time.
    #[error(
        "{BRIDGE} did not listen on udp:{addr} within {timeout:?}{}",
        launch::log_hint(log)
    )]
    NotReady {
        /// The address.
        addr: SocketAddr,
        /// The timeout.
        timeout: Duration,
        /// The bridge's log.
        log: Option<PathBuf>,
    },
    /// The bridge did not exit cleanly at the end.
    #[error("{BRIDGE} failed at the end ({status}){}", launch::log_hint(log))]
    Failed {
        /// How it ended.
        status: String,
        /// Its log.
        log: Option<PathBuf>,
    },
    /// A child could not be started or watched.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// `aiding.json` could not be written, or `truth.csv` read.
    #[error("{}: {source}", path.display())]
    File {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

impl crate::exit::Failure for NmeaAidingError {}

/// Refuses the combinations the NMEA chain cannot run, before anything starts.
pub fn check(via: AidingVia, speed: &str, in_process: bool) -> Result<(), NmeaAidingError> {
    match via {
        AidingVia::Bus => Ok(()),
        AidingVia::Nmea if in_process => Err(NmeaAidingError::InProcess),
        AidingVia::Nmea if speed == "max" => Err(NmeaAidingError::SpeedMax),
        AidingVia::Nmea => Ok(()),
    }
}

/// The running `ssgc-nmea in` and its UDP address.
pub struct Bridge {
    child: Child,
    addr: SocketAddr,
}

impl Bridge {
    /// The child, for the run's liveness checks.
    pub fn child(&mut self) -> &mut Child {
        &mut self.child
    }
}

/// Starts the service, waits until it listens, then (NMEA) the bridge and the simulator with
/// `--aiding-to`, or (bus) the simulator alone. On a failure every child started is stopped.
pub fn start(
    node: &Node<ipc::Service>,
    via: AidingVia,
    service_args: &[OsString],
    service_log: &Path,
    mut sim_args: Vec<OsString>,
    sim_log: &Path,
    out: &Path,
) -> Result<(Child, Child, Option<Bridge>), NmeaAidingError> {
    if via == AidingVia::Bus {
        let (service, sim) =
            launch::start_pair(node, service_args, service_log, &sim_args, sim_log)?;
        return Ok((service, sim, None));
    }
    let addr = free_udp_port().map_err(NmeaAidingError::Port)?;
    let before = launch::esg_subscribers(node);
    let mut service = launch::start_service(service_args, Some(service_log))?;
    let started =
        launch::wait_for_esg_subscribers(node, &mut service, launch::READY_TIMEOUT, before)
            .map_err(NmeaAidingError::from)
            .and_then(|()| start_bridge(addr, &out.join("nmea-in.log")));
    let mut bridge = match started {
        Ok(b) => b,
        Err(e) => {
            stop_all(&mut [&mut service], launch::STOP_GRACE);
            return Err(e);
        }
    };
    sim_args.extend(["--aiding-to".into(), format!("udp:{addr}").into()]);
    match launch::start_sim(&sim_args, Some(sim_log)) {
        Ok(sim) => Ok((service, sim, Some(bridge))),
        Err(e) => {
            stop_all(&mut [&mut bridge.child, &mut service], launch::STOP_GRACE);
            Err(e.into())
        }
    }
}

/// A loopback UDP address nobody is bound to (reserved and released: the bridge binds it).
fn free_udp_port() -> std::io::Result<SocketAddr> {
    UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))?.local_addr()
}

fn start_bridge(addr: SocketAddr, log: &Path) -> Result<Bridge, NmeaAidingError> {
    // The simulator sends one epoch per datagram: published as soon as it is in.
    let args: Vec<OsString> = vec![
        "in".into(),
        "--from".into(),
        format!("udp:{addr}").into(),
        "--epoch-per-datagram".into(),
    ];
    let path = locate(BRIDGE).map_err(LaunchError::from)?;
    let mut child = Child::spawn(BRIDGE, &path, &args, Some(log)).map_err(LaunchError::from)?;
    let start = Instant::now();
    // The bridge binds its sources after opening ssgc/aiding: bound means ready.
    while !udp_port_bound(addr) {
        launch::check_signal()?;
        launch::check_running(&mut child)?;
        if start.elapsed() > BRIDGE_READY_TIMEOUT {
            return Err(NmeaAidingError::NotReady {
                addr,
                timeout: BRIDGE_READY_TIMEOUT,
                log: Some(log.to_path_buf()),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    tracing::debug!("{BRIDGE} listens on udp:{addr} after {:?}", start.elapsed());
    Ok(Bridge { child, addr })
}

/// True when a socket is bound to `addr` (IPv4), from `/proc/net/udp`.
fn udp_port_bound(addr: SocketAddr) -> bool {
    let SocketAddr::V4(v4) = addr else {
        return false;
    };
    // The kernel writes the address as the hex of its in-memory (network order) u32.
    let want = format!(
        "{:08X}:{:04X}",
        u32::from_ne_bytes(v4.ip().octets()),
        v4.port()
    );
    std::fs::read_to_string("/proc/net/udp").is_ok_and(|table| {
        table
            .lines()
            .skip(1)
            .any(|l| l.split_whitespace().nth(1) == Some(want.as_str()))
    })
}

/// The bridge's counters, from its exit line `in: lines N accepted N ignored N published N
/// rejected N reason=N…`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct BridgeCounters {
    /// Lines seen.
    pub lines: u64,
    /// Lines used.
    pub accepted: u64,
    /// Well-formed lines of no use.
    pub ignored: u64,
    /// Epochs published on `ssgc/aiding`.
    pub published: u64,
    /// Lines rejected.
    pub rejected: u64,
    /// Rejections by reason.
    pub rejected_by_reason: std::collections::BTreeMap<String, u64>,
}

impl BridgeCounters {
    /// The last counters line of a bridge log, if any.
    pub fn from_log(text: &str) -> Option<BridgeCounters> {
        let line = text
            .lines()
            .rev()
            .find_map(|l| l.find("in: lines ").map(|i| &l[i + "in: ".len()..]))?;
        let mut c = BridgeCounters::default();
        let mut words = line.split_whitespace();
        while let Some(word) = words.next() {
            if let Some((reason, n)) = word.split_once('=') {
                c.rejected_by_reason
                    .insert(reason.to_owned(), n.parse().ok()?);
                continue;
            }
            let n: u64 = words.next()?.parse().ok()?;
            match word {
                "lines" => c.lines = n,
                "accepted" => c.accepted = n,
                "ignored" => c.ignored = n,
                "published" => c.published = n,
                "rejected" => c.rejected = n,
                _ => return None,
            }
        }
        Some(c)
    }
}

/// The aiding of one run, end to end (`aiding.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct AidingReport {
    /// `bus` or `nmea`.
    pub via: &'static str,
    /// The bridge's UDP address (NMEA).
    pub udp: Option<String>,
    /// Aiding epochs the simulator sent: the rows of `truth.csv`.
    pub sim_epochs: u64,
    /// The bridge's counters at its exit (NMEA).
    pub bridge: Option<BridgeCounters>,
    /// The service's `aiding_processed` (accepted) in its last status.
    pub service_aiding_processed: Option<u64>,
    /// The service's `aiding_missed` (sequence gaps).
    pub service_aiding_missed: Option<u64>,
    /// The service's rejections of any input for a time going back (aiding ones included).
    pub service_rejected_time_backwards: Option<u64>,
    /// The service's aiding outages.
    pub service_aiding_stale_events: Option<u64>,
}

impl AidingReport {
    /// True when the service accepted every epoch the simulator sent, none missed.
    pub fn complete(&self) -> bool {
        self.service_aiding_processed == Some(self.sim_epochs)
            && self.service_aiding_missed == Some(0)
    }
}

/// After the simulator's run and the service's drain: stops the bridge (it publishes its last
/// epoch), takes the service's next status, writes `aiding.json` and prints one line.
pub fn finish(
    node: &Node<ipc::Service>,
    bridge: Option<Bridge>,
    out: &Path,
) -> Result<AidingReport, NmeaAidingError> {
    let via = if bridge.is_some() { "nmea" } else { "bus" };
    let mut udp = None;
    let mut counters = None;
    // Opened before the bridge stops, so the status that follows its last epoch is received.
    let status = Feed::<StatusSample>::open(node)?;
    if let Some(mut b) = bridge {
        udp = Some(format!("udp:{}", b.addr));
        let log = b.child.log().map(Path::to_path_buf);
        let (_, outcome) = stop_all(&mut [&mut b.child], BRIDGE_EXIT_GRACE)[0];
        match outcome {
            Stopped::AlreadyExited(s) | Stopped::Interrupted(s) if s.success() => {}
            Stopped::AlreadyExited(s) | Stopped::Interrupted(s) => {
                return Err(NmeaAidingError::Failed {
                    status: s.to_string(),
                    log,
                })
            }
            Stopped::Killed => {
                return Err(NmeaAidingError::Failed {
                    status: format!("killed after ignoring SIGINT for {BRIDGE_EXIT_GRACE:?}"),
                    log,
                })
            }
        }
        counters = log
            .as_deref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .and_then(|t| BridgeCounters::from_log(&t));
    }
    let last = status_after(&status, monotonic_ns(), FINAL_STATUS_TIMEOUT)?;
    let truth = out.join("truth.csv");
    let sim_epochs = csv_rows(&truth).map_err(|source| NmeaAidingError::File {
        path: truth.clone(),
        source,
    })?;
    let report = AidingReport {
        via,
        udp,
        sim_epochs,
        bridge: counters,
        service_aiding_processed: last.map(|s| s.aiding_processed),
        service_aiding_missed: last.map(|s| s.aiding_missed),
        service_rejected_time_backwards: last
            .map(|s| s.rejected[RejectReason::TimeBackwards.index()]),
        service_aiding_stale_events: last.map(|s| s.aiding_stale_events),
    };
    let path = out.join("aiding.json");
    let text = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(|source| NmeaAidingError::File { path, source })?;
    print_report(&report);
    Ok(report)
}

/// The first status published after `after_mono_ns` (the newest one seen at the timeout if
/// none is).
fn status_after(
    feed: &Feed<StatusSample>,
    after_mono_ns: u64,
    timeout: Duration,
) -> Result<Option<StatusSample>, BusError> {
    let start = Instant::now();
    let mut latest = None;
    while start.elapsed() < timeout {
        if let Some(s) = feed.drain()? {
            if s.publish_mono_ns > after_mono_ns {
                return Ok(Some(s));
            }
            latest = Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(latest)
}

/// Data rows of a CSV file (lines after the header).
fn csv_rows(path: &Path) -> std::io::Result<u64> {
    use std::io::BufRead as _;
    let file = std::io::BufReader::new(std::fs::File::open(path)?);
    let mut rows = 0u64;
    for line in file.lines() {
        if !line?.is_empty() {
            rows += 1;
        }
    }
    Ok(rows.saturating_sub(1))
}

fn print_report(r: &AidingReport) {
    let n = |v: Option<u64>| v.map_or("?".to_owned(), |v| v.to_string());
    let bridge = r.bridge.as_ref().map_or(String::new(), |b| {
        format!(
            ", {BRIDGE} published {} ({} lines, {} rejected)",
            b.published, b.lines, b.rejected
        )
    });
    let via = r
        .udp
        .as_ref()
        .map_or(r.via.to_owned(), |u| format!("{} ({u})", r.via));
    println!(
        "aiding via {via}: the simulator sent {} epochs{bridge}, the service accepted {} (missed {})",
        r.sim_epochs,
        n(r.service_aiding_processed),
        n(r.service_aiding_missed)
    );
    if !r.complete() {
        tracing::warn!("the service did not accept every aiding epoch the simulator sent");
    }
}

/// `Err(Exited)` if the bridge has exited during the run.
pub fn check_running(bridge: Option<&mut Child>) -> Result<(), LaunchError> {
    bridge.map_or(Ok(()), launch::check_running)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_speed_and_in_process_are_refused_for_nmea_only() {
        assert!(check(AidingVia::Bus, "max", false).is_ok());
        assert!(check(AidingVia::Bus, "max", true).is_ok());
        assert!(matches!(
            check(AidingVia::Nmea, "max", false),
            Err(NmeaAidingError::SpeedMax)
        ));
        assert!(matches!(
            check(AidingVia::Nmea, "50", true),
            Err(NmeaAidingError::InProcess)
        ));
        assert!(check(AidingVia::Nmea, "50", false).is_ok());
    }

    #[test]
    fn the_bridge_counters_line_parses() {
        let log = "2026 INFO ssgc_nmea: in: lines 10 accepted 9 ignored 0 published 2 rejected 0\n\
                   in: lines 812 accepted 790 ignored 0 published 135 rejected 22 bad_checksum=20 time_backwards=2\n";
        let c = BridgeCounters::from_log(log).unwrap();
        assert_eq!(
            (c.lines, c.accepted, c.published, c.rejected),
            (812, 790, 135, 22)
        );
        assert_eq!(c.rejected_by_reason.get("bad_checksum"), Some(&20));
        assert_eq!(c.rejected_by_reason.get("time_backwards"), Some(&2));
        assert!(BridgeCounters::from_log("in: lines x").is_none());
        assert!(BridgeCounters::from_log("nothing").is_none());
    }

    #[test]
    fn a_bound_udp_port_is_seen_in_proc_net_udp() {
        let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        let addr = socket.local_addr().unwrap();
        assert!(udp_port_bound(addr));
        drop(socket);
        assert!(!udp_port_bound(addr));
    }
}
