//! Shutdown (issue 5, item 4) on the real binaries, each run on a bus of its own
//! (`SSGC_IOX2_PREFIX`); `cargo build --release` first. See docs/reliability.md.
//!
//! - SIGINT and SIGTERM to `ssgc-service` and `ssgc-sim`, in steady state (both orders) and
//!   at start (the moment `main` has installed its handlers, /proc/PID/status): exit status
//!   0 within 1 s, the service writes its checkpoint, nothing of the bus is left;
//! - `ssgc up` with a child SIGKILLed: reported, the other child stopped cleanly, nothing
//!   left on the bus; and a SIGINT to `ssgc up` right after a child died.
//!
//! The measured figures are printed (`-- --nocapture`).

use std::io::BufRead as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use ssgc_service::files::checkpoint::Checkpoint;
use ssgc_tests::client_helpers::{
    bus_leftovers, children_of, process_exists, remove_prefix_segment, send_signal, ssgc,
    unique_prefix, wait_limited,
};
use ssgc_tests::processes::{
    start_ready_service, wait_for_signal_handlers, wait_until, Process, TestDir,
};

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn workspace_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn sim_args(speed: &str) -> Vec<String> {
    let scenario = workspace_file("scenarios/paper-fig3-calibration.toml");
    vec![
        "--scenario".into(),
        scenario.to_string_lossy().into_owned(),
        "--speed".into(),
        speed.into(),
    ]
}

fn name(signal: libc::c_int) -> &'static str {
    if signal == libc::SIGINT {
        "SIGINT"
    } else {
        "SIGTERM"
    }
}

/// Sends `signal` and waits for the exit: exit status 0 within 1 s; returns the time taken.
fn stop(process: &mut Process, what: &str, signal: libc::c_int) -> Duration {
    let sent = Instant::now();
    process.signal(signal);
    let status = process.wait(Duration::from_secs(3));
    let took = sent.elapsed();
    match status {
        Some(s) if s.code() == Some(0) => {}
        other => panic!(
            "{what} after {}: {other:?}\n{}",
            name(signal),
            process.log()
        ),
    }
    assert!(
        took <= Duration::from_secs(1),
        "{what} took {took:?} after {}",
        name(signal)
    );
    took
}

fn assert_no_bus_files(prefix: &str, when: &str) {
    let left = bus_leftovers(prefix);
    assert!(left.is_empty(), "{when}: left on the bus: {left:?}");
}

#[test]
fn sigint_and_sigterm_stop_service_and_simulator_cleanly_at_start_and_in_steady_state() {
    let _serial = serial();
    let dir = TestDir::new("shutdown-signals");
    let config = dir.join("service.toml");
    std::fs::write(&config, "[runtime]\ncheckpoint_interval_s = 1\n").unwrap();
    let checkpoint = dir.join("state.ckpt");
    let service_args = [
        Path::new("--config"),
        &config,
        Path::new("--checkpoint"),
        &checkpoint,
    ];
    let mut figures = Vec::new();
    for (round, signal) in [libc::SIGINT, libc::SIGTERM].into_iter().enumerate() {
        // Steady state: the pair running, a periodic checkpoint written.
        let prefix = unique_prefix(&format!("shut{round}"));
        let mut service =
            start_ready_service(&prefix, &service_args, &dir.join("service-steady.log"));
        let mut sim = Process::spawn("ssgc-sim", &prefix, &sim_args("4"), &dir.join("sim.log"));
        assert!(
            wait_until(Duration::from_secs(20), || service
                .log()
                .contains("(periodic, #1)")),
            "{}",
            service.log()
        );
        std::thread::sleep(Duration::from_millis(500));
        let before = Checkpoint::load(&checkpoint, bus_schema::utc_now_ns()).expect("ckpt");
        // SIGINT: the service first (the simulator publishes on); SIGTERM: the simulator first.
        let (service_took, sim_took) = if round == 0 {
            let s = stop(&mut service, "ssgc-service (steady)", signal);
            (s, stop(&mut sim, "ssgc-sim (steady)", signal))
        } else {
            let m = stop(&mut sim, "ssgc-sim (steady)", signal);
            (stop(&mut service, "ssgc-service (steady)", signal), m)
        };
        let log = service.log();
        assert!(log.contains("written (at shutdown"), "{log}");
        let after = Checkpoint::load(&checkpoint, bus_schema::utc_now_ns()).expect("ckpt");
        // The simulator stopped first (SIGTERM round) publishes nothing more: equal is fine.
        assert!(after.estimator.last_t_ns >= before.estimator.last_t_ns);
        assert!(sim.log().contains("stop requested (SIGINT/SIGTERM)"));
        assert_no_bus_files(&prefix, "steady state");
        figures.push(format!(
            "{} steady: service {:.0} ms, sim {:.0} ms",
            name(signal),
            service_took.as_secs_f64() * 1e3,
            sim_took.as_secs_f64() * 1e3
        ));

        // At start: the signal as soon as `main` catches it, three times each.
        let (mut early, mut slowest) = ([0, 0], Duration::ZERO);
        for attempt in 0..3 {
            let log = dir.join(&format!("service-start-{attempt}.log"));
            let mut service = Process::spawn("ssgc-service", &prefix, &service_args, &log);
            assert!(wait_for_signal_handlers(
                service.pid(),
                Duration::from_secs(5)
            ));
            slowest = slowest.max(stop(&mut service, "ssgc-service (start)", signal));
            let text = service.log();
            assert!(text.contains("written (at shutdown"), "{text}");
            early[0] += usize::from(text.contains("a stop signal arrived during start-up"));
            Checkpoint::load(&checkpoint, bus_schema::utc_now_ns()).expect("ckpt");

            let log = dir.join(&format!("sim-start-{attempt}.log"));
            let mut sim = Process::spawn("ssgc-sim", &prefix, &sim_args("1"), &log);
            assert!(wait_for_signal_handlers(sim.pid(), Duration::from_secs(5)));
            slowest = slowest.max(stop(&mut sim, "ssgc-sim (start)", signal));
            early[1] += usize::from(sim.log().contains("a stop signal arrived during start-up"));
            assert_no_bus_files(&prefix, "at start");
        }
        figures.push(format!(
            "{} at start: 3 + 3 runs, slowest exit {:.0} ms; signal during start-up (before \
             the bus was open): service {}/3, sim {}/3",
            name(signal),
            slowest.as_secs_f64() * 1e3,
            early[0],
            early[1]
        ));
        remove_prefix_segment(&prefix);
    }
    for f in figures {
        eprintln!("{f}");
    }
}

fn short_scenario() -> PathBuf {
    workspace_file("tests/data/client-short.toml")
}

/// The pid of the child of `parent` whose command name is `name`.
fn child_named(parent: u32, name: &str) -> Option<u32> {
    children_of(parent).into_iter().find(|pid| {
        std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim() == name)
    })
}

/// `ssgc up` with its stdout collected in a thread.
struct Up {
    child: std::process::Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Up {
    fn start(prefix: &str) -> Up {
        let scenario = short_scenario();
        let args = [
            "up",
            "--scenario",
            scenario.to_str().unwrap(),
            "--speed",
            "20",
        ];
        let mut child = ssgc(prefix, &args).spawn().expect("ssgc up");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let reader = {
            let lines = Arc::clone(&lines);
            let stdout = child.stdout.take().expect("stdout");
            std::thread::spawn(move || {
                for line in std::io::BufReader::new(stdout)
                    .lines()
                    .map_while(Result::ok)
                {
                    lines.lock().unwrap().push(line);
                }
            })
        };
        let up = Up {
            child,
            lines,
            reader: Some(reader),
        };
        let shows = wait_until(Duration::from_secs(30), || {
            up.lines
                .lock()
                .unwrap()
                .iter()
                .any(|l| l.contains("heading ") && l.contains("flags"))
        });
        assert!(shows, "no heading: {:?}", up.lines.lock().unwrap());
        up
    }

    /// Waits for the exit; the exit code, stdout and stderr.
    fn finish(mut self, limit: Duration) -> (Option<i32>, String, String) {
        let status = wait_limited(&mut self.child, limit);
        if status.is_none() {
            let _ = self.child.kill();
            panic!("ssgc up still running after {limit:?}");
        }
        if let Some(r) = self.reader.take() {
            r.join().unwrap();
        }
        let mut stderr = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut stderr);
        }
        let out = self.lines.lock().unwrap().join("\n");
        (status.and_then(|s| s.code()), out, stderr)
    }
}

#[test]
fn ssgc_up_reports_a_killed_child_and_stops_the_other_cleanly() {
    let _serial = serial();
    let mut figures = Vec::new();
    for (victim, other) in [("ssgc-sim", "ssgc-service"), ("ssgc-service", "ssgc-sim")] {
        for sigint_too in [false, true] {
            let prefix =
                unique_prefix(&format!("upkill{}", victim.len() + usize::from(sigint_too)));
            let up = Up::start(&prefix);
            let up_pid = up.child.id();
            let victim_pid = child_named(up_pid, victim).expect("victim");
            let other_pid = child_named(up_pid, other).expect("other child");
            let killed = Instant::now();
            send_signal(victim_pid, libc::SIGKILL);
            if sigint_too {
                // Ctrl-C while `ssgc up` may not have noticed the death yet.
                send_signal(up_pid, libc::SIGINT);
            }
            let (code, out, err) = up.finish(Duration::from_secs(10));
            let took = killed.elapsed();
            assert!(!process_exists(other_pid), "{other} still runs");
            let run_dir = std::env::temp_dir().join(format!("ssgc-up-{up_pid}"));
            if sigint_too {
                // Either the signal or the death came first: both end cleanly.
                assert!(matches!(code, Some(0 | 1)), "{code:?}\n{out}\n{err}");
            } else {
                assert_eq!(code, Some(1), "{out}\n{err}");
                assert_eq!(err.lines().count(), 1, "{err}");
                assert!(
                    err.contains(&format!("{victim} exited on its own (signal: 9 (SIGKILL))")),
                    "{err}"
                );
            }
            // The other child was stopped by SIGINT: exit 0 (killed shows as a signal).
            assert!(
                out.contains(&format!("{other} (exit status: 0)")),
                "{out}\n{err}"
            );
            assert!(took <= Duration::from_secs(5), "{took:?}");
            let left = bus_leftovers(&prefix);
            assert!(left.is_empty(), "left on the bus: {left:?}");
            let _ = std::fs::remove_dir_all(&run_dir);
            remove_prefix_segment(&prefix);
            figures.push(format!(
                "{victim} SIGKILLed{}: ssgc up exit {code:?} {:.0} ms later, {other} stopped \
                 with exit 0, bus clean",
                if sigint_too {
                    " + SIGINT to ssgc up"
                } else {
                    ""
                },
                took.as_secs_f64() * 1e3
            ));
        }
    }
    for f in figures {
        eprintln!("{f}");
    }
}
