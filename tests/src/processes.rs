//! Helpers of the pipeline tests (`tests/tests/pipeline.rs`): `ssgc-sim` and `ssgc-service`
//! as child processes on a bus of their own (`SSGC_IOX2_PREFIX`), killed when dropped, with
//! their stderr in a log file that is printed when the test fails; a node of the test on the
//! same bus; a recorder of every attitude and status sample in a thread of the test.
//!
//! The binaries are the release builds (`cargo build --release` first):
//! [`crate::client_helpers::release_binary`] says so when one is missing.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus_schema::{ports, AttitudeSolution, StatusSample};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::client_helpers::{release_binary, send_signal, wait_limited};

/// A scratch directory of one test, removed on drop unless the test failed (then kept for a
/// look, and its path printed).
pub struct TestDir(PathBuf);

impl TestDir {
    /// `$TMPDIR/ssgc-<test>-<pid>`, empty.
    pub fn new(test: &str) -> TestDir {
        let path = std::env::temp_dir().join(format!("ssgc-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("create the test directory");
        TestDir(path)
    }

    /// `name` inside the directory.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test files kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A child process, SIGKILLed (and reaped) on drop if it still runs.
pub struct Process {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

impl Process {
    /// Starts the release binary `name` with `args` on the bus `prefix`; stderr goes to
    /// `log`, stdout to nowhere.
    pub fn spawn<S: AsRef<OsStr>>(
        name: &'static str,
        prefix: &str,
        args: &[S],
        log: &Path,
    ) -> Self {
        Self::spawn_on(name, prefix, args, log, None)
    }

    /// [`Process::spawn`], restricted to the CPU `cpu` if given.
    pub fn spawn_on<S: AsRef<OsStr>>(
        name: &'static str,
        prefix: &str,
        args: &[S],
        log: &Path,
        cpu: Option<usize>,
    ) -> Self {
        use std::os::unix::process::CommandExt as _;
        let stderr = std::fs::File::create(log).expect("create the log file");
        let mut command = Command::new(release_binary(name));
        command
            .args(args)
            .env("SSGC_IOX2_PREFIX", prefix)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr);
        if let Some(cpu) = cpu {
            // SAFETY: only async-signal-safe calls between fork and exec.
            unsafe {
                command.pre_exec(move || {
                    pin_to_cpu(cpu);
                    Ok(())
                });
            }
        }
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Process {
            name,
            child,
            log: log.to_path_buf(),
        }
    }

    /// The pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` (libc::SIGTERM, SIGKILL…).
    pub fn signal(&self, signal: libc::c_int) {
        send_signal(self.pid(), signal);
    }

    /// Waits at most `limit` for the exit.
    pub fn wait(&mut self, limit: Duration) -> Option<ExitStatus> {
        wait_limited(&mut self.child, limit)
    }

    /// True while it runs.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Its stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits at most `limit` for the exit, which must be 0 (else the log is in the message).
    pub fn expect_success(&mut self, limit: Duration) {
        match self.wait(limit) {
            Some(status) if status.success() => {}
            Some(status) => panic!("{} exited with {status}:\n{}", self.name, self.log()),
            None => panic!(
                "{} still running after {limit:?}:\n{}",
                self.name,
                self.log()
            ),
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if self.is_running() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        if std::thread::panicking() {
            eprintln!("---- {} stderr ----\n{}", self.name, self.log());
        }
    }
}

/// A node named `name` on the bus `prefix` (what `ports::node` does with `SSGC_IOX2_PREFIX`,
/// without touching this process's environment, which parallel tests share).
pub fn node_on(prefix: &str, name: &str) -> Node<ipc::Service> {
    ports::init_logging();
    let mut config = Config::global_config().clone();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    NodeBuilder::new()
        .name(&NodeName::new(name).expect("node name"))
        .config(&config)
        .create::<ipc::Service>()
        .expect("node")
}

/// Polls `condition` every 5 ms for at most `limit`.
pub fn wait_until(limit: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while !condition() {
        if start.elapsed() > limit {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    true
}

/// What the recorder received, in order.
#[derive(Debug, Default)]
pub struct Recorded {
    /// Every attitude received (the topic is latest-value: a reader that falls more than its
    /// buffer behind loses the oldest; gaps show in `seq`).
    pub attitudes: Vec<AttitudeSolution>,
    /// Every status received.
    pub statuses: Vec<StatusSample>,
    /// The recorder thread ran at real-time priority (SCHED_FIFO), so it never fell behind.
    pub realtime: bool,
}

impl Recorded {
    /// Attitudes missed by the recorder: the gaps in `seq`.
    pub fn attitudes_lost(&self) -> u64 {
        self.attitudes
            .windows(2)
            .map(|w| w[1].seq.saturating_sub(w[0].seq + 1))
            .sum()
    }
}

/// What the test can look at while the recorder runs.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    /// Attitudes received so far.
    pub attitudes: u64,
    /// Status samples received so far.
    pub statuses: u64,
    /// The latest status.
    pub status: Option<StatusSample>,
    /// Every `ESG_STALE` attitude received so far.
    pub stale: Vec<AttitudeSolution>,
}

struct Shared {
    stop: AtomicBool,
    progress: Mutex<Progress>,
}

/// Records `ssgc/attitude` and `ssgc/status` in a thread.
///
/// `ssgc/attitude` is a latest-value topic (a slow client never blocks the service): a reader
/// more than 16 samples behind loses the oldest, and at `--speed max` the service publishes an
/// attitude every few microseconds. To see every one, the recorder sleeps on the attitude
/// event at real-time priority (SCHED_FIFO) on the service's CPU (`Recorder::start` with the
/// CPU given to [`Process::spawn_on`]): each notification hands that CPU to the recorder
/// before the service can publish again, even when a VM's other CPU is stolen or busy.
/// Without the permission (root or CAP_SYS_NICE) it still records, and may lose some
/// (`Recorded::attitudes_lost`). It keeps its records to itself until [`Recorder::finish`]
/// and shares only a [`Progress`] that it updates with `try_lock`, so a test thread holding
/// the lock never blocks it.
pub struct Recorder {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Recorded>>,
}

impl Recorder {
    /// Starts it on the bus `prefix`, on the CPU `cpu` if given; returns once its subscribers
    /// exist.
    pub fn start(prefix: &str, cpu: Option<usize>) -> Recorder {
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            progress: Mutex::new(Progress::default()),
        });
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = {
            let shared = Arc::clone(&shared);
            let prefix = prefix.to_owned();
            std::thread::spawn(move || record(&prefix, cpu, &shared, ready_tx))
        };
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("recorder ready");
        Recorder {
            shared,
            thread: Some(thread),
        }
    }

    /// The progress so far.
    pub fn progress(&self) -> Progress {
        self.shared.progress.lock().expect("recorder lock").clone()
    }

    /// Waits at most `limit` until `condition` holds for the progress.
    pub fn wait_for(&self, limit: Duration, condition: impl Fn(&Progress) -> bool) -> bool {
        wait_until(limit, || {
            condition(&self.shared.progress.lock().expect("recorder lock"))
        })
    }

    /// Stops the thread and returns everything received.
    pub fn finish(mut self) -> Recorded {
        self.stop_thread().unwrap_or_default()
    }

    fn stop_thread(&mut self) -> Option<Recorded> {
        self.shared.stop.store(true, Ordering::SeqCst);
        let thread = self.thread.take()?;
        Some(thread.join().expect("recorder thread"))
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

fn record(
    prefix: &str,
    cpu: Option<usize>,
    shared: &Shared,
    ready: std::sync::mpsc::Sender<()>,
) -> Recorded {
    if let Some(cpu) = cpu {
        pin_to_cpu(cpu);
    }
    let realtime = set_realtime_priority();
    let node = node_on(prefix, "pipeline-recorder");
    let attitude_service = ports::open::<_, AttitudeSolution>(&node).expect("ssgc/attitude");
    let status_service = ports::open::<_, StatusSample>(&node).expect("ssgc/status");
    let attitude_event =
        ports::open_topic_event::<_, AttitudeSolution>(&node).expect("ssgc/attitude/event");
    let max = bus_schema::qos::ATTITUDE.subscriber_max_buffer_size;
    let attitudes = ports::subscriber_with_buffer(&attitude_service, max).expect("subscriber");
    let statuses = ports::subscriber(&status_service).expect("subscriber");
    let wake = ports::listener(&attitude_event).expect("listener");
    ready.send(()).expect("ready");
    let mut recorded = Recorded {
        attitudes: Vec::with_capacity(400_000),
        statuses: Vec::new(),
        realtime,
    };
    let mut stale = Vec::new();
    let mut shared_up_to = (0, 0);
    loop {
        let stopping = shared.stop.load(Ordering::SeqCst);
        while let Ok(Some(a)) = attitudes.receive() {
            if a.has(AttitudeSolution::ESG_STALE) {
                stale.push(*a);
            }
            recorded.attitudes.push(*a);
        }
        while let Ok(Some(s)) = statuses.receive() {
            recorded.statuses.push(*s);
        }
        let counts = (recorded.attitudes.len(), recorded.statuses.len());
        if counts != shared_up_to {
            if let Ok(mut p) = shared.progress.try_lock() {
                p.attitudes = counts.0 as u64;
                p.statuses = counts.1 as u64;
                p.status = recorded.statuses.last().copied();
                p.stale.append(&mut stale);
                shared_up_to = counts;
            }
        }
        if stopping {
            return recorded;
        }
        let _ = wake.timed_wait(|_| {}, Duration::from_millis(2));
    }
}

/// Moves the calling thread to SCHED_FIFO (a low real-time priority); false if not allowed.
fn set_realtime_priority() -> bool {
    let param = libc::sched_param { sched_priority: 10 };
    // SAFETY: plain system call on the calling thread with a valid parameter.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

/// Restricts the calling thread (or, before exec, the process) to `cpu`.
fn pin_to_cpu(cpu: usize) {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET stays within it for cpu < CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu % libc::CPU_SETSIZE as usize, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
}

/// The CPU to share between the service and the recorder: the last one this process may use.
pub fn recorder_cpu() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()) - 1
}

/// Starts `ssgc-service` with `args` on the bus `prefix` and waits until it subscribed to
/// `ssgc/esg` and logged that it waits for samples.
pub fn start_ready_service<S: AsRef<OsStr>>(prefix: &str, args: &[S], log: &Path) -> Process {
    let service = Process::spawn("ssgc-service", prefix, args, log);
    let node = node_on(prefix, "faults-test");
    let esg = ports::open::<_, bus_schema::EsgSample>(&node).expect("ssgc/esg");
    assert!(
        bus_schema::lockstep::wait_for_subscribers(&esg, 1, Duration::from_secs(10)),
        "ssgc-service did not subscribe to ssgc/esg:\n{}",
        service.log()
    );
    assert!(
        wait_until(Duration::from_secs(5), || service
            .log()
            .contains("waiting for ssgc/esg")),
        "{}",
        service.log()
    );
    service
}

/// Waits at most `limit` until the process `pid` catches both SIGINT and SIGTERM (its
/// `main` has installed its handlers; `SigCgt` of /proc/PID/status); false if it did not.
pub fn wait_for_signal_handlers(pid: u32, limit: Duration) -> bool {
    let wanted = (1u64 << (libc::SIGINT - 1)) | (1u64 << (libc::SIGTERM - 1));
    let start = Instant::now();
    while start.elapsed() < limit {
        let caught = std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .and_then(|status| {
                let line = status.lines().find(|l| l.starts_with("SigCgt:"))?;
                u64::from_str_radix(line.split_whitespace().nth(1)?, 16).ok()
            });
        if caught.is_some_and(|mask| mask & wanted == wanted) {
            return true;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    false
}
