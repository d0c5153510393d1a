//! Helpers of the process tests: the built `ssgc-sim` on a bus of its own (a unique
//! `SSGC_IOX2_PREFIX` per test), a node of the test on that bus, and the check that nothing is
//! left in shared memory afterwards.

#![allow(dead_code)] // each test binary uses a part

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use bus_schema::ports::PREFIX_ENV;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;

/// The short test scenario: 18 000 working steps at 100 Hz, aiding every 100 steps.
pub const SHORT_STEPS: u64 = 18_000;
/// Its working steps per aiding message.
pub const STEPS_PER_MEASUREMENT: u64 = 100;
/// Its working period, ns.
pub const PERIOD_NS: u64 = 10_000_000;

/// A resource prefix unique to this test process and `tag`.
pub fn prefix(tag: &str) -> String {
    format!("ssgcsim{}{tag}_", std::process::id())
}

/// A file of `tests/data`.
pub fn data(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(file)
}

/// A fresh path in the test scratch directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ssgc-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir.join(name)
}

/// A node of the test process on the bus of `prefix`.
pub fn node(prefix: &str, name: &str) -> Node<ipc::Service> {
    bus_schema::ports::init_logging();
    let mut config = Config::global_config().clone();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    NodeBuilder::new()
        .name(&NodeName::new(name).expect("node name"))
        .config(&config)
        .create::<ipc::Service>()
        .expect("node")
}

/// A running `ssgc-sim`, killed (by its pid) if the test ends before it does.
pub struct Sim {
    child: Child,
    status: Option<ExitStatus>,
}

impl Sim {
    /// Starts `ssgc-sim args…` on the bus of `prefix`, stderr captured.
    pub fn spawn(prefix: &str, args: &[&str]) -> Sim {
        let child = Command::new(env!("CARGO_BIN_EXE_ssgc-sim"))
            .args(args)
            .env(PREFIX_ENV, prefix)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn ssgc-sim");
        Sim {
            child,
            status: None,
        }
    }

    /// The exit status if it has exited (non-blocking).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().expect("try_wait");
        }
        self.status
    }

    /// Waits up to `timeout` for the exit; `None` if still running.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(status) = self.exited() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.exited()
    }

    /// Sends `signal` to the process.
    pub fn signal(&self, signal: libc::c_int) {
        let pid = libc::pid_t::try_from(self.child.id()).expect("pid");
        // SAFETY: kill with the pid of our own child and a valid signal number.
        assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    }

    /// Everything it wrote to stderr (call after it exited).
    pub fn stderr(&mut self) -> String {
        let mut text = String::new();
        if let Some(mut err) = self.child.stderr.take() {
            err.read_to_string(&mut text).expect("read stderr");
        }
        text
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        if self.exited().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs `ssgc-sim args…` to completion (at most 30 s): exit code and stderr.
pub fn run_to_end(prefix: &str, args: &[&str]) -> (Option<i32>, String) {
    let mut sim = Sim::spawn(prefix, args);
    let status = sim.wait(Duration::from_secs(30)).expect("ssgc-sim ended");
    (status.code(), sim.stderr())
}

/// iceoryx2 files of `prefix` in /dev/shm and /tmp/iceoryx2, except the global management
/// segment that iceoryx2 keeps by design.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if path.is_dir() {
                walk(&path, prefix, found);
            } else if name.starts_with(prefix) && !name.ends_with(".global_mgmt") {
                found.push(path);
            }
        }
    }
    let mut found = Vec::new();
    walk(Path::new("/dev/shm"), prefix, &mut found);
    walk(Path::new("/tmp/iceoryx2"), prefix, &mut found);
    found
}

/// Removes the global management segment of `prefix` (call when no process uses it).
pub fn remove_global_mgmt(prefix: &str) {
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(prefix) && name.ends_with(".global_mgmt") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}
