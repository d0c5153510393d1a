//! The machine is shared: a compiler or a stress test running during a measurement makes it
//! meaningless. [`noisy`] lists such processes (from `/proc/*/comm`); [`wait_quiet`] waits
//! until there are none; [`Watch`] notices one appearing during a measurement (a thread that
//! looks every [`WATCH_PERIOD`]). Besides compilers, any other process (not this one or its
//! children) using more than [`BUSY_SHARE`] of a core counts.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Process names that disturb a measurement whatever their CPU use at the moment.
const NOISY: [&str; 6] = ["rustc", "cargo", "cc1", "ld", "stress-ng", "rust-lld"];
/// Another process using more than this share of one core disturbs a measurement.
pub const BUSY_SHARE: f64 = 0.10;
/// How often a [`Watch`] looks.
pub const WATCH_PERIOD: Duration = Duration::from_secs(2);

/// CPU ticks (utime + stime) and parent of every process but this one and its children.
fn foreign_ticks() -> HashMap<u32, (String, u64)> {
    let me = std::process::id();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return HashMap::new();
    };
    dir.flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_str()?.parse::<u32>().ok()?;
            let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
            let open = stat.find('(')?;
            let close = stat.rfind(')')?;
            let comm = stat[open + 1..close].to_string();
            let fields: Vec<&str> = stat[close + 2..].split_whitespace().collect();
            let ppid: u32 = fields.get(1)?.parse().ok()?;
            let ticks =
                fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
            (pid != me && ppid != me).then_some((pid, (comm, ticks)))
        })
        .collect()
}

/// Foreign processes that are compilers or stress tests, or that used more than
/// [`BUSY_SHARE`] of a core between `before` and now (`pid name`).
fn disturbing(before: &HashMap<u32, (String, u64)>, seconds: f64) -> Vec<String> {
    // SAFETY: sysconf only reads a configuration value.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    foreign_ticks()
        .into_iter()
        .filter_map(|(pid, (comm, ticks))| {
            let named = NOISY.contains(&comm.as_str()) || comm.starts_with("stress-ng");
            let used = before
                .get(&pid)
                .map_or(0, |(_, t0)| ticks.saturating_sub(*t0)) as f64
                / hz;
            (named || used > BUSY_SHARE * seconds)
                .then(|| format!("{pid} {comm} ({:.0} % CPU)", 100.0 * used / seconds))
        })
        .collect()
}

/// The disturbing processes now (looks for one second).
pub fn noisy() -> Vec<String> {
    let before = foreign_ticks();
    std::thread::sleep(Duration::from_secs(1));
    disturbing(&before, 1.0)
}

/// Waits until no disturbing process runs (at most `max`); false if it gave up.
pub fn wait_quiet(max: Duration) -> bool {
    let start = Instant::now();
    let mut logged = false;
    loop {
        let now = noisy();
        if now.is_empty() {
            if logged {
                tracing::info!("quiet again after {:.0} s", start.elapsed().as_secs_f64());
            }
            return true;
        }
        if start.elapsed() > max {
            tracing::warn!(
                "still not quiet after {max:?} ({}): measuring anyway",
                now.join(", ")
            );
            return false;
        }
        if !logged {
            tracing::info!("waiting for a quiet machine: {}", now.join(", "));
            logged = true;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// Notices disturbing processes while it lives.
pub struct Watch {
    seen: Arc<Mutex<Vec<String>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Watch {
    pub fn start() -> Watch {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (d, s) = (seen.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let mut before = foreign_ticks();
            let mut since = Instant::now();
            while !s.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                if since.elapsed() >= WATCH_PERIOD {
                    let found = disturbing(&before, since.elapsed().as_secs_f64());
                    if !found.is_empty() {
                        if let Ok(mut seen) = d.lock() {
                            seen.extend(found);
                        }
                    }
                    before = foreign_ticks();
                    since = Instant::now();
                }
            }
        });
        Watch {
            seen,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops watching; the disturbing processes seen (empty: a quiet measurement).
    pub fn finish(mut self) -> Vec<String> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let mut seen = self.seen.lock().map(|s| s.clone()).unwrap_or_default();
        seen.sort();
        seen.dedup_by(|a, b| a.split(' ').next() == b.split(' ').next());
        seen
    }
}
