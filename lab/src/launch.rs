//! Starting the pair for `ssgc up` and `ssgc experiment`: `ssgc-service` first, then, once it
//! subscribes to `ssgc/esg` (so that neither the lockstep nor the real-time stream starts
//! before anyone listens), `ssgc-sim`.
//!
//! ```no_run
//! use std::path::Path;
//! # fn main() -> Result<(), ssgc_lab::launch::LaunchError> {
//! let node = ssgc_lab::bus::client_node().unwrap();
//! let mut service = ssgc_lab::launch::start_service(&[], Some(Path::new("service.log")))?;
//! ssgc_lab::launch::wait_until_listening(&node, &mut service, ssgc_lab::launch::READY_TIMEOUT)?;
//! # Ok(())
//! # }
//! ```

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use bus_schema::{ports, EsgSample};
use iceoryx2::prelude::*;

use crate::children::{locate, Child, ChildError};
use crate::signals;

/// The simulator's executable.
pub const SIM: &str = "ssgc-sim";
/// The service's executable.
pub const SERVICE: &str = "ssgc-service";
/// How long the service may take to subscribe to `ssgc/esg`.
pub const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a child may take to exit after SIGINT before it is killed.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// Why the pair could not be started.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// An executable was not found or did not start.
    #[error(transparent)]
    Child(#[from] ChildError),
    /// A child exited while it should be running.
    #[error("{name} exited on its own ({status}){}", log_hint(log))]
    Exited {
        /// The child's name.
        name: &'static str,
        /// Its exit status.
        status: ExitStatus,
        /// Its log, if any.
        log: Option<PathBuf>,
    },
    /// The service did not subscribe to `ssgc/esg` in time.
    #[error(
        "{SERVICE} did not subscribe to ssgc/esg within {timeout:?}{}",
        log_hint(log)
    )]
    NotReady {
        /// The timeout.
        timeout: Duration,
        /// The service's log, if any.
        log: Option<PathBuf>,
    },
    /// SIGINT or SIGTERM arrived while starting.
    #[error("interrupted by {signal}")]
    Interrupted {
        /// The signal's name.
        signal: &'static str,
    },
}

impl crate::exit::Failure for LaunchError {}

/// `; log: PATH`, or nothing.
pub fn log_hint(log: &Option<PathBuf>) -> String {
    log.as_ref()
        .map(|p| format!("; log: {}", p.display()))
        .unwrap_or_default()
}

/// `Err(Exited)` if `child` has exited.
pub fn check_running(child: &mut Child) -> Result<(), LaunchError> {
    match child.try_exited()? {
        Some(status) => Err(LaunchError::Exited {
            name: child.name(),
            status,
            log: child.log().map(Path::to_path_buf),
        }),
        None => Ok(()),
    }
}

/// `Err(Interrupted)` once SIGINT or SIGTERM has arrived.
pub fn check_signal() -> Result<(), LaunchError> {
    match signals::received_name() {
        Some(signal) => Err(LaunchError::Interrupted { signal }),
        None => Ok(()),
    }
}

/// Starts `ssgc-service args…`.
pub fn start_service(args: &[OsString], log: Option<&Path>) -> Result<Child, LaunchError> {
    Ok(Child::spawn(SERVICE, &locate(SERVICE)?, args, log)?)
}

/// Starts `ssgc-sim args…`.
pub fn start_sim(args: &[OsString], log: Option<&Path>) -> Result<Child, LaunchError> {
    Ok(Child::spawn(SIM, &locate(SIM)?, args, log)?)
}

/// The nice value of the consumer in lockstep ([`yield_to_producer`]).
pub const LOCKSTEP_CONSUMER_NICE: libc::c_int = 10;

/// In lockstep under load, gives the producer the scheduler's share of the pair: the
/// consumer's threads (`service`) get [`LOCKSTEP_CONSUMER_NICE`]. With autogroups (the
/// Linux default for sessions) nice weighs a task only against the tasks of its session,
/// here the producer and this process: on a loaded machine the scheduler otherwise
/// starves the producer (runnable but not running most of the run) while the consumer
/// waits on an empty queue; on idle cores it changes nothing, and the consumer still
/// gets the CPU whenever the producer blocks on the full queue. Without autogroups nice
/// would weigh against every other user's task: nothing is changed then. Returns whether
/// it was applied; a failure is only logged.
pub fn yield_to_producer(service: &Child) -> bool {
    let autogroups = std::fs::read_to_string("/proc/sys/kernel/sched_autogroup_enabled")
        .is_ok_and(|s| s.trim() == "1");
    if !autogroups {
        return false;
    }
    let tasks = format!("/proc/{}/task", service.pid());
    let Ok(entries) = std::fs::read_dir(&tasks) else {
        tracing::debug!("cannot read {tasks}: {SERVICE} keeps its priority");
        return false;
    };
    let mut applied = false;
    for tid in entries.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<libc::id_t>().ok()) {
        // SAFETY: setpriority takes plain integers; on Linux PRIO_PROCESS with a thread id
        // sets that thread's nice value.
        let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, tid, LOCKSTEP_CONSUMER_NICE) };
        if rc == 0 {
            applied = true;
        } else {
            tracing::debug!(
                "setpriority({tid}, {LOCKSTEP_CONSUMER_NICE}): {}",
                std::io::Error::last_os_error()
            );
        }
    }
    applied
}

/// Subscribers of `ssgc/esg` now (0 if it does not exist).
pub fn esg_subscribers(node: &Node<ipc::Service>) -> usize {
    ports::open_existing::<_, EsgSample>(node)
        .map(|esg| esg.dynamic_config().number_of_subscribers())
        .unwrap_or(0)
}

/// Waits until `ssgc/esg` has a subscriber (the service is ready for the simulator).
pub fn wait_until_listening(
    node: &Node<ipc::Service>,
    service: &mut Child,
    timeout: Duration,
) -> Result<(), LaunchError> {
    wait_for_esg_subscribers(node, service, timeout, 0)
}

/// Waits until `ssgc/esg` has more than `before` subscribers (the service started after
/// `before` others, e.g. a recorder, subscribed).
pub fn wait_for_esg_subscribers(
    node: &Node<ipc::Service>,
    service: &mut Child,
    timeout: Duration,
    before: usize,
) -> Result<(), LaunchError> {
    let start = Instant::now();
    loop {
        check_signal()?;
        check_running(service)?;
        if let Ok(esg) = ports::open_existing::<_, EsgSample>(node) {
            if esg.dynamic_config().number_of_subscribers() > before {
                tracing::debug!("{SERVICE} listens after {:?}", start.elapsed());
                return Ok(());
            }
        }
        if start.elapsed() > timeout {
            return Err(LaunchError::NotReady {
                timeout,
                log: service.log().map(Path::to_path_buf),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts the service, waits until it listens, then starts the simulator. On any failure
/// (Ctrl-C included) the service is stopped with SIGINT before the error returns.
pub fn start_pair(
    node: &Node<ipc::Service>,
    service_args: &[OsString],
    service_log: &Path,
    sim_args: &[OsString],
    sim_log: &Path,
) -> Result<(Child, Child), LaunchError> {
    let before = esg_subscribers(node);
    let mut service = start_service(service_args, Some(service_log))?;
    let sim = wait_for_esg_subscribers(node, &mut service, READY_TIMEOUT, before)
        .and_then(|()| start_sim(sim_args, Some(sim_log)));
    match sim {
        Ok(sim) => Ok((service, sim)),
        Err(e) => {
            crate::children::stop_all(&mut [&mut service], STOP_GRACE);
            Err(e)
        }
    }
}
