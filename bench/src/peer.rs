//! The second process of a pipeline: started with its log in a file, stopped with SIGINT
//! (then SIGKILL after a grace period), so that a clean exit leaves no shared memory behind.

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::{Duration, Instant};

use crate::error::BenchError;

/// How long a peer may take to exit after SIGINT.
const STOP_GRACE: Duration = Duration::from_secs(10);

/// The CPU the peers are pinned to (-1: not pinned).
static PEER_CPU: AtomicI32 = AtomicI32::new(-1);

/// Pins this process to `own` and the peers started from now on to `peer`.
pub fn pin(own: usize, peer: usize) -> Result<(), BenchError> {
    set_affinity(own).map_err(BenchError::io(format!("cannot pin to CPU {own}")))?;
    PEER_CPU.store(peer as i32, Ordering::Relaxed);
    Ok(())
}

/// `sched_setaffinity(0, {cpu})`: the calling process (or the child after fork).
pub fn set_affinity(cpu: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET and sched_setaffinity get a
    // pointer to it and its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// A running peer process.
pub struct Peer {
    name: String,
    child: Child,
    log: PathBuf,
}

impl Peer {
    /// Starts `program args…` with stdout and stderr into `log`.
    pub fn spawn(
        name: &str,
        program: &Path,
        args: &[&str],
        log: &Path,
    ) -> Result<Peer, BenchError> {
        if !program.is_file() {
            return Err(BenchError::MissingBinary {
                path: program.to_path_buf(),
            });
        }
        let file = std::fs::File::create(log)
            .map_err(BenchError::io(format!("cannot create {}", log.display())))?;
        let err = file
            .try_clone()
            .map_err(BenchError::io("cannot duplicate the log file"))?;
        let mut command = Command::new(program);
        let cpu = PEER_CPU.load(Ordering::Relaxed);
        if cpu >= 0 {
            // SAFETY: sched_setaffinity is async-signal-safe; nothing else runs after fork.
            unsafe {
                command.pre_exec(move || set_affinity(cpu as usize));
            }
        }
        let child = command
            .args(args)
            .stdin(Stdio::null())
            .stdout(file)
            .stderr(err)
            .spawn()
            .map_err(BenchError::io(format!(
                "cannot start {}",
                program.display()
            )))?;
        Ok(Peer {
            name: name.to_string(),
            child,
            log: log.to_path_buf(),
        })
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// An error if it has exited already.
    pub fn check_alive(&mut self) -> Result<(), BenchError> {
        match self.child.try_wait() {
            Ok(None) => Ok(()),
            Ok(Some(status)) => Err(BenchError::Peer(format!(
                "{} exited early ({status}); see {}",
                self.name,
                self.log.display()
            ))),
            Err(e) => Err(BenchError::io(format!("cannot wait for {}", self.name))(e)),
        }
    }

    /// Waits until `ready()` holds, the peer dies, or `timeout`.
    pub fn wait_until(
        &mut self,
        what: &str,
        timeout: Duration,
        mut ready: impl FnMut() -> bool,
    ) -> Result<(), BenchError> {
        let start = Instant::now();
        while !ready() {
            self.check_alive()?;
            if start.elapsed() > timeout {
                return Err(BenchError::Peer(format!(
                    "{} did not {what} within {timeout:?}; see {}",
                    self.name,
                    self.log.display()
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }

    /// SIGINT, then SIGKILL after the grace period; true if it exited by itself.
    pub fn stop(mut self) -> bool {
        // SAFETY: kill with a pid of our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        let start = Instant::now();
        while start.elapsed() < STOP_GRACE {
            if let Ok(Some(_)) = self.child.try_wait() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        tracing::warn!("{} did not stop within {STOP_GRACE:?}: killed", self.name);
        let _ = self.child.kill();
        let _ = self.child.wait();
        false
    }
}
