//! The child processes of `ssgc up` and `ssgc experiment`: found next to the `ssgc`
//! executable (else on `PATH`), started in their own process group (only `ssgc` signals them,
//! a terminal's Ctrl-C does not reach them twice) with a parent-death signal (they never
//! outlive `ssgc`, even if it is killed), and stopped with SIGINT, then SIGKILL.
//!
//! The environment is inherited, `SSGC_IOX2_PREFIX` included, so children share the client's
//! bus.
//!
//! ```no_run
//! use std::time::Duration;
//! use ssgc_lab::children::{locate, Child};
//! # fn main() -> Result<(), ssgc_lab::children::ChildError> {
//! let service = locate("ssgc-service")?;
//! let mut child = Child::spawn("ssgc-service", &service, &["--config".into(), "s.toml".into()], None)?;
//! ssgc_lab::children::stop_all(&mut [&mut child], Duration::from_secs(2));
//! # Ok(())
//! # }
//! ```

use std::ffi::OsString;
use std::fs::File;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long a child runs before it is signalled (see [`Child::signal`]).
pub const MIN_AGE_BEFORE_SIGNAL: Duration = Duration::from_millis(300);

/// Why a child could not be found, started or watched.
#[derive(Debug, thiserror::Error)]
pub enum ChildError {
    /// The executable is neither next to `ssgc` nor on `PATH`.
    #[error("cannot find {name} next to {} or on PATH (build it: cargo build --release)", beside.display())]
    NotFound {
        /// The executable's name.
        name: String,
        /// The directory searched first.
        beside: PathBuf,
    },
    /// The log file could not be created.
    #[error("cannot create the log {}: {source}", path.display())]
    Log {
        /// The log path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The process could not be started.
    #[error("cannot start {}: {source}", path.display())]
    Spawn {
        /// The executable.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Its state could not be read.
    #[error("cannot wait for {name}: {source}")]
    Wait {
        /// The child's name.
        name: &'static str,
        /// The cause.
        source: std::io::Error,
    },
}

impl crate::exit::Failure for ChildError {}

/// The executable `name`: next to the current executable, else the first on `PATH`.
pub fn locate(name: &str) -> Result<PathBuf, ChildError> {
    ssgc_client::dispatch::locate(name).map_err(|e| ChildError::NotFound {
        name: e.name,
        beside: e.beside,
    })
}

/// A running (or exited) child process.
pub struct Child {
    name: &'static str,
    started: Instant,
    process: std::process::Child,
    status: Option<ExitStatus>,
    log: Option<PathBuf>,
}

impl Child {
    /// Starts `path args…` with stdin closed and stdout/stderr to `log` (or inherited).
    pub fn spawn(
        name: &'static str,
        path: &Path,
        args: &[OsString],
        log: Option<&Path>,
    ) -> Result<Child, ChildError> {
        let mut command = Command::new(path);
        command.args(args).stdin(Stdio::null());
        if let Some(log) = log {
            let file = File::create(log).map_err(|source| ChildError::Log {
                path: log.to_path_buf(),
                source,
            })?;
            let copy = file.try_clone().map_err(|source| ChildError::Log {
                path: log.to_path_buf(),
                source,
            })?;
            command.stdout(copy).stderr(file);
        }
        let parent = std::process::id() as libc::pid_t;
        command.process_group(0);
        // SAFETY: the closure runs in the child between fork and exec and calls only
        // async-signal-safe functions (prctl, getppid, kill on itself).
        unsafe {
            command.pre_exec(move || {
                libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGTERM as libc::c_ulong,
                    0,
                    0,
                    0,
                );
                if libc::getppid() != parent {
                    // The parent died before prctl: do not run orphaned.
                    libc::kill(libc::getpid(), libc::SIGTERM);
                }
                Ok(())
            });
        }
        let process = command.spawn().map_err(|source| ChildError::Spawn {
            path: path.to_path_buf(),
            source,
        })?;
        tracing::debug!("started {name} (pid {})", process.id());
        Ok(Child {
            name,
            started: Instant::now(),
            process,
            status: None,
            log: log.map(Path::to_path_buf),
        })
    }

    /// The child's name (`ssgc-sim`, `ssgc-service`).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.process.id()
    }

    /// Its log file, if its output goes to one.
    pub fn log(&self) -> Option<&Path> {
        self.log.as_deref()
    }

    /// Its exit status if it has exited (reaps it), else `None`.
    pub fn try_exited(&mut self) -> Result<Option<ExitStatus>, ChildError> {
        if self.status.is_none() {
            self.status = self.process.try_wait().map_err(|source| ChildError::Wait {
                name: self.name,
                source,
            })?;
        }
        Ok(self.status)
    }

    /// Sends `signal` unless the child has been reaped (its pid may be reused then). A child
    /// younger than [`MIN_AGE_BEFORE_SIGNAL`] is given that long first: a process killed while
    /// iceoryx2 creates its node leaves an incomplete node that no later cleanup removes.
    pub fn signal(&mut self, signal: libc::c_int) {
        if let Some(rest) = MIN_AGE_BEFORE_SIGNAL.checked_sub(self.started.elapsed()) {
            std::thread::sleep(rest);
        }
        if matches!(self.try_exited(), Ok(None)) {
            // SAFETY: kill has no memory effects; the pid is our unreaped child.
            unsafe { libc::kill(self.process.id() as libc::pid_t, signal) };
        }
    }

    /// Waits at most `timeout` for the child to exit.
    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            match self.try_exited() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => return None,
            }
        }
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            let _ = self.process.kill();
            self.status = self.process.wait().ok();
        }
        self.status
    }
}

impl Drop for Child {
    /// A child is never left behind, whatever path the parent takes out.
    fn drop(&mut self) {
        self.kill();
    }
}

/// How a child ended when it was stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stopped {
    /// It had already exited on its own.
    AlreadyExited(ExitStatus),
    /// It exited after SIGINT.
    Interrupted(ExitStatus),
    /// It ignored SIGINT for the grace time and was killed.
    Killed,
}

/// Sends SIGINT to every child, waits at most `grace` for each, then SIGKILLs the rest.
pub fn stop_all(children: &mut [&mut Child], grace: Duration) -> Vec<(&'static str, Stopped)> {
    let mut already = Vec::with_capacity(children.len());
    for child in children.iter_mut() {
        let exited = child.try_exited().ok().flatten();
        already.push(exited);
        if exited.is_none() {
            child.signal(libc::SIGINT);
        }
    }
    children
        .iter_mut()
        .zip(already)
        .map(|(child, exited)| {
            let outcome = match exited {
                Some(status) => Stopped::AlreadyExited(status),
                None => match child.wait_for(grace) {
                    Some(status) => Stopped::Interrupted(status),
                    None => {
                        tracing::warn!("{} ignored SIGINT for {grace:?}: killed", child.name());
                        child.kill();
                        Stopped::Killed
                    }
                },
            };
            (child.name(), outcome)
        })
        .collect()
}
