//! End to end through Debian's gpsd (installed by `scripts/ci-deps.sh`, which `.ci/run` calls):
//!
//! ssgc-sim --aiding-to udp → gpsd A → ssgc-nmea in --from gpsd: → ssgc/aiding → ssgc-service →
//! ssgc/attitude → ssgc-nmea out --to udp: --talker IN → gpsd B → `gpspipe -w` ATT heading,
//! compared with `ssgc heading --json`. All on loopback, on a bus of the test's own.
//!
//! Needs the release binaries (`cargo build --release --workspace`) and gpsd; without gpsd it
//! fails with the install command (CI installs it, so it is never skipped silently).

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn release(name: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../target/release")
        .join(name);
    assert!(
        path.exists(),
        "{} missing: cargo build --release --workspace",
        path.display()
    );
    path
}

fn workspace(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
}

/// Kills (and reaps) the child on drop; its stderr is in `log`.
struct Proc {
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn start(program: PathBuf, args: &[&str], prefix: &str, log: PathBuf) -> Proc {
        let err = std::fs::File::create(&log).unwrap();
        let child = Command::new(&program)
            .args(args)
            .env("SSGC_IOX2_PREFIX", prefix)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
        Proc { child, log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn gpsd(udp: u16, control: u16, log: PathBuf) -> Proc {
    let source = format!("udp://127.0.0.1:{udp}");
    let control = control.to_string();
    Proc::start(
        PathBuf::from("gpsd"),
        &["-N", "-n", "-b", "-S", &control, &source],
        "unused",
        log,
    )
}

/// `ssgc heading --json` → (heading °, flags).
fn ssgc_heading(prefix: &str) -> Option<(f64, Vec<String>)> {
    let out = Command::new(release("ssgc"))
        .args(["heading", "--json"])
        .env("SSGC_IOX2_PREFIX", prefix)
        .output()
        .ok()?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    let flags = v["flags"]
        .as_array()?
        .iter()
        .filter_map(|f| f.as_str().map(str::to_owned))
        .collect();
    Some((v["heading_deg"].as_f64()?, flags))
}

#[test]
fn heading_through_gpsd_matches_ssgc_heading() {
    assert!(
        Command::new("gpsd")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success()),
        "gpsd is missing: run scripts/ci-deps.sh (apt-get install gpsd gpsd-clients)"
    );
    let dir = std::env::temp_dir().join(format!("ssgc-nmea-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let prefix = format!("g{}e2e_", std::process::id());

    // A moored ship without yaw: the heading holds still enough to compare two readers.
    let scenario = std::fs::read_to_string(workspace("scenarios/default.toml"))
        .unwrap()
        .replace("yaw_amp_deg = 1", "yaw_amp_deg = 0");
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, scenario).unwrap();

    let (udp_a, ctl_a, udp_b, ctl_b) = (free_port(), free_tcp_port(), free_port(), free_tcp_port());
    let gpsd_a = gpsd(udp_a, ctl_a, dir.join("gpsd-a.log"));
    let gpsd_b = gpsd(udp_b, ctl_b, dir.join("gpsd-b.log"));
    let service = Proc::start(
        release("ssgc-service"),
        &[],
        &prefix,
        dir.join("service.log"),
    );
    std::thread::sleep(Duration::from_millis(500));
    let bridge_in = Proc::start(
        release("ssgc-nmea"),
        &[
            "in",
            "--from",
            &format!("gpsd:127.0.0.1:{ctl_a}"),
            "--heading-sigma-arcmin",
            "10",
        ],
        &prefix,
        dir.join("nmea-in.log"),
    );
    let bridge_out = Proc::start(
        release("ssgc-nmea"),
        &[
            "out",
            "--to",
            &format!("udp:127.0.0.1:{udp_b}"),
            "--talker",
            "IN",
            "--rate-hz",
            "5",
        ],
        &prefix,
        dir.join("nmea-out.log"),
    );
    std::thread::sleep(Duration::from_millis(500));
    let sim = Proc::start(
        release("ssgc-sim"),
        &[
            "--scenario",
            scenario_path.to_str().unwrap(),
            "--speed",
            "1",
            "--aiding-to",
            &format!("udp:127.0.0.1:{udp_a}"),
        ],
        &prefix,
        dir.join("sim.log"),
    );
    let logs = || {
        format!(
            "--- sim\n{}\n--- service\n{}\n--- in\n{}\n--- out\n{}\n--- gpsd A\n{}\n--- gpsd B\n{}",
            sim.log(),
            service.log(),
            bridge_in.log(),
            bridge_out.log(),
            gpsd_a.log(),
            gpsd_b.log()
        )
    };

    // Wait for a VALID heading on the bus.
    let start = Instant::now();
    let mut bus = None;
    while start.elapsed() < Duration::from_secs(60) {
        if let Some((h, flags)) = ssgc_heading(&prefix) {
            if flags.iter().any(|f| f == "VALID") {
                bus = Some(h);
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    let bus = bus.unwrap_or_else(|| panic!("no VALID heading within 60 s\n{}", logs()));

    // gpsd B's JSON: ATT reports decoded from $INHDT.
    let mut pipe = Command::new("gpspipe")
        .args(["-w", "-n", "60", &format!("127.0.0.1:{ctl_b}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("gpspipe");
    let reader = BufReader::new(pipe.stdout.take().unwrap());
    let mut att = None;
    for line in reader.lines().map_while(Result::ok) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
            continue;
        };
        if v["class"] == "ATT" {
            if let Some(h) = v["heading"].as_f64() {
                att = Some(h);
                break;
            }
        }
    }
    let _ = pipe.kill();
    let _ = pipe.wait();
    let att = att.unwrap_or_else(|| panic!("no ATT heading from gpsd B\n{}", logs()));
    let (after, _) = ssgc_heading(&prefix).expect("ssgc heading");
    eprintln!("ssgc heading {bus:.4}° … {after:.4}°, gpsd ATT {att:.4}°");
    // The sentence has 3 decimals; the heading moves by its noise between the readings.
    let (lo, hi) = (bus.min(after) - 0.05, bus.max(after) + 0.05);
    assert!(
        (lo..=hi).contains(&att),
        "gpsd {att} vs ssgc {bus}..{after}\n{}",
        logs()
    );
    assert!(
        (att - 30.0).abs() < 1.0,
        "the scenario's heading is 30°: {att}"
    );
    assert!(
        bridge_in.log().contains("publishing on ssgc/aiding"),
        "{}",
        logs()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
