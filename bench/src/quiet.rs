//! The machine is shared: a compiler or a stress test running during a measurement makes it
//! meaningless. [`noisy`] lists such processes (from `/proc/*/comm`); [`wait_quiet`] waits
//! until there are none; [`Watch`] notices one appearing during a measurement (a thread that
//! looks every [`WATCH_PERIOD`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Process names that disturb a measurement.
const NOISY: [&str; 6] = ["rustc", "cargo", "cc1", "ld", "stress-ng", "rust-lld"];
/// How often a [`Watch`] looks.
pub const WATCH_PERIOD: Duration = Duration::from_secs(2);

/// The disturbing processes running now (`pid name`).
pub fn noisy() -> Vec<String> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_str()?.parse::<u32>().ok()?;
            let comm = std::fs::read_to_string(e.path().join("comm")).ok()?;
            let comm = comm.trim();
            NOISY
                .iter()
                .any(|n| comm == *n || comm.starts_with("stress-ng"))
                .then(|| format!("{pid} {comm}"))
        })
        .collect()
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
            tracing::warn!("still not quiet after {max:?} ({}): measuring anyway", now.join(", "));
            return false;
        }
        if !logged {
            tracing::info!("waiting for a quiet machine: {}", now.join(", "));
            logged = true;
        }
        std::thread::sleep(Duration::from_secs(2));
    }
}

/// Notices disturbing processes while it lives.
pub struct Watch {
    disturbed: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Watch {
    pub fn start() -> Watch {
        let disturbed = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let (d, s) = (disturbed.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                if !noisy().is_empty() {
                    d.store(true, Ordering::Relaxed);
                }
                let t = Instant::now();
                while t.elapsed() < WATCH_PERIOD && !s.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        });
        Watch {
            disturbed,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops watching; true if a disturbing process was seen.
    pub fn finish(mut self) -> bool {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.disturbed.load(Ordering::Relaxed) || !noisy().is_empty()
    }
}
