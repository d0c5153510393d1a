//! Helpers of the `ssgc` client tests (`tests/tests/client.rs`): the workspace's binaries, an
//! isolated bus per test, commands with a time limit, leftovers on the bus, and a fake service
//! that publishes attitude and status and answers control requests in a thread of the test.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus_schema::ports;
use bus_schema::{
    monotonic_ns, AttitudeSolution, ControlCommand, ControlReason, ControlResponse, Mode,
    StatusSample,
};
use iceoryx2::config::Config;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;

/// The directory of the workspace's binaries: that of this test executable
/// (`<target>/<profile>/deps/…`) without its `deps`, so `CARGO_TARGET_DIR` and the profile of
/// the test run are followed.
pub fn binary_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    let dir = exe.parent().expect("the test executable's directory");
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.parent().unwrap_or(dir).to_path_buf()
    } else {
        dir.to_path_buf()
    }
}

/// The binary `name` (`ssgc`, `ssgc-lab`, `ssgc-sim`, `ssgc-service`) of this build; panics
/// with the command that builds it when it is missing.
pub fn release_binary(name: &str) -> PathBuf {
    let path = binary_dir().join(name);
    assert!(
        path.is_file(),
        "{} not found: build first with `cargo build --release --workspace`",
        path.display()
    );
    path
}

/// A bus prefix of its own for one test (`SSGC_IOX2_PREFIX`), short enough for iceoryx2.
pub fn unique_prefix(test: &str) -> String {
    let short: String = test
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .take(10)
        .collect();
    format!("c{}{short}_", std::process::id())
}

/// `ssgc args…` on the bus `prefix`, with piped output.
pub fn ssgc(prefix: &str, args: &[&str]) -> Command {
    let mut command = Command::new(release_binary("ssgc"));
    command
        .args(args)
        .env("SSGC_IOX2_PREFIX", prefix)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    command
}

/// Runs `command` to its end, killing it after `limit`; returns its output and run time.
pub fn run_limited(command: &mut Command, limit: Duration) -> (Output, Duration) {
    let start = Instant::now();
    let mut child = command.spawn().expect("spawn");
    let status = wait_limited(&mut child, limit).unwrap_or_else(|| {
        let _ = child.kill();
        panic!("{command:?} still running after {limit:?}: killed");
    });
    let elapsed = start.elapsed();
    let read = |pipe: Option<&mut dyn std::io::Read>| {
        let mut bytes = Vec::new();
        if let Some(p) = pipe {
            let _ = p.read_to_end(&mut bytes);
        }
        bytes
    };
    let stdout = read(child.stdout.as_mut().map(|p| p as &mut dyn std::io::Read));
    let stderr = read(child.stderr.as_mut().map(|p| p as &mut dyn std::io::Read));
    (
        Output {
            status,
            stdout,
            stderr,
        },
        elapsed,
    )
}

/// Waits at most `limit` for `child`; `None` if it still runs.
pub fn wait_limited(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return Some(status);
        }
        if start.elapsed() > limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends `signal` to the process `pid`.
pub fn send_signal(pid: u32, signal: libc::c_int) {
    // SAFETY: kill has no memory effects.
    unsafe { libc::kill(pid as libc::pid_t, signal) };
}

/// True if a process `pid` exists (a zombie counts until reaped).
pub fn process_exists(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for existence.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

/// Pids of the processes whose parent is `parent` (from /proc).
pub fn children_of(parent: u32) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .ok()
                .and_then(|stat| {
                    // pid (comm) state ppid …; comm may hold spaces, so split after ')'.
                    let rest = stat.rsplit_once(')')?.1;
                    rest.split_whitespace().nth(1)?.parse::<u32>().ok()
                })
                == Some(parent)
        })
        .collect()
}

/// Files of the bus `prefix` in /dev/shm and /tmp/iceoryx2, except the per-prefix
/// `…global_mgmt` segment that iceoryx2 keeps for the prefix's lifetime.
pub fn bus_leftovers(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        collect(Path::new(dir), prefix, &mut found);
    }
    found.retain(|p| !p.to_string_lossy().ends_with("global_mgmt"));
    found
}

fn collect(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect(&path, prefix, found);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        }
    }
}

/// Removes the `…global_mgmt` segment of a test's own prefix (nobody else uses it).
pub fn remove_prefix_segment(prefix: &str) {
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(prefix) && name.ends_with("global_mgmt") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// What the fake service publishes.
#[derive(Debug, Clone, Copy)]
pub struct FakeAttitude {
    pub heading_deg: f64,
    pub mode: Mode,
    pub flags: u32,
}

/// A stand-in for `ssgc-service` in a thread: attitude at 100 Hz, status at 10 Hz, and
/// control answers (SetMode accepted, anything else rejected as not allowed).
pub struct FakeService {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FakeService {
    /// Starts it on the bus `prefix`; with `None` it only opens `ssgc/attitude` and
    /// `ssgc/status` and publishes nothing (what a dead service leaves behind).
    pub fn start(prefix: &str, attitude: Option<FakeAttitude>) -> FakeService {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let flag = Arc::clone(&stop);
        let prefix = prefix.to_owned();
        let thread = std::thread::spawn(move || fake_service(&prefix, attitude, &flag, ready_tx));
        ready_rx
            .recv_timeout(Duration::from_secs(5))
            .expect("fake service ready");
        FakeService {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for FakeService {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A node on the bus `prefix` (what `ports::node` does with `SSGC_IOX2_PREFIX`, without
/// touching this process's environment, which parallel tests share).
fn node_on(prefix: &str) -> Node<ipc::Service> {
    ports::init_logging();
    let mut config = Config::global_config().clone();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    NodeBuilder::new()
        .name(&NodeName::new("fake-service").expect("name"))
        .config(&config)
        .create::<ipc::Service>()
        .expect("node")
}

fn fake_service(
    prefix: &str,
    a: Option<FakeAttitude>,
    stop: &AtomicBool,
    ready: std::sync::mpsc::Sender<()>,
) {
    let node = node_on(prefix);
    let attitude = ports::open::<_, AttitudeSolution>(&node).expect("attitude");
    let status = ports::open::<_, StatusSample>(&node).expect("status");
    let Some(a) = a else {
        ready.send(()).expect("ready");
        while !stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(10));
        }
        return;
    };
    let control = ports::open_control(&node).expect("control");
    let attitude_pub = ports::publisher(&attitude).expect("publisher");
    let status_pub = ports::publisher(&status).expect("publisher");
    let server = ports::control_server(&control).expect("server");
    ready.send(()).expect("ready");
    let mut seq = 0u64;
    while !stop.load(Ordering::SeqCst) {
        seq += 1;
        let heading_rad = a.heading_deg.to_radians();
        attitude_pub
            .send_copy(AttitudeSolution {
                seq,
                t_ns: 1_773_964_800_000_000_000 + seq * 10_000_000,
                publish_mono_ns: monotonic_ns(),
                heading_rad,
                heading_sigma_rad: (1.2f64 / 60.0).to_radians(),
                pitch_rad: (-1.23f64).to_radians(),
                roll_rad: 4.56f64.to_radians(),
                mode: a.mode as u32,
                flags: a.flags,
                source_seq: seq,
                source_publish_mono_ns: monotonic_ns(),
                ..AttitudeSolution::default()
            })
            .expect("send attitude");
        if seq % 10 == 1 {
            status_pub
                .send_copy(StatusSample {
                    seq,
                    t_ns: 1_773_964_800_000_000_000 + seq * 10_000_000,
                    mode: a.mode as u32,
                    esg_processed: seq,
                    heading_rad,
                    heading_sigma_rad: 1e-4,
                    step_p50_ns: 12_300,
                    ..StatusSample::default()
                })
                .expect("send status");
        }
        let _ = status_pub.update_connections();
        while let Ok(Some(request)) = server.receive() {
            let response = match request.validate() {
                Ok(ControlCommand::SetMode(m)) => {
                    ControlResponse::accept(&format!("mode {}", m.name()))
                }
                Ok(_) => {
                    ControlResponse::reject(ControlReason::NotAllowedInMode, "not in the fake")
                }
                Err(e) => ControlResponse::reject(e.reason(), &e.to_string()),
            };
            let _ = request.send_copy(response);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
