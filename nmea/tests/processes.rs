//! `ssgc-nmea` as a process: serial out and in over a pseudo-terminal pair, the rate-vs-baud
//! refusal, the invalid forms without a service. Needs the release binary
//! (`cargo build --release -p ssgc-nmea`).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus_schema::{ports, AidingSample};
use iceoryx2::prelude::*;
use serialport::{SerialPort, TTYPort};
use ssgc_nmea::sentence::frame;

fn binary() -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/release/ssgc-nmea");
    assert!(
        path.exists(),
        "{} missing: cargo build --release -p ssgc-nmea",
        path.display()
    );
    path
}

fn prefix(test: &str) -> String {
    format!("n{}{test}_", std::process::id())
}

/// Kills the child on drop.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_set_that_does_not_fit_the_baud_rate_is_refused_in_one_line() {
    let out = Command::new(binary())
        .args(["out", "--to", "serial:/dev/null:4800", "--rate-hz", "10"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("480 characters/s") && err.contains("Hz fits"),
        "{err}"
    );
}

#[test]
fn without_a_service_the_invalid_forms_go_at_the_rate() {
    let start = Instant::now();
    let out = Command::new(binary())
        .args(["out", "--rate-hz", "20", "--count", "10", "--talker", "IN"])
        .env("SSGC_IOX2_PREFIX", prefix("nosvc"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(start.elapsed() >= Duration::from_millis(400));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.split_inclusive("\r\n").collect();
    assert_eq!(lines.len(), 40, "{text}");
    for l in &lines {
        assert!(frame(l.as_bytes()).is_ok(), "{l}");
    }
    assert!(lines[0].starts_with("$INHDT,,T*"));
    assert!(lines[1].starts_with("$INTHS,,V*"));
    assert!(lines[2].starts_with("$INROT,,V*"));
    assert!(lines[3].starts_with("$PHTRO,,,,*"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.matches("no fresh attitude").count(),
        1,
        "logged once: {err}"
    );
}

#[test]
fn heading_out_over_a_pseudo_terminal() {
    let (mut master, slave) = TTYPort::pair().expect("a pty pair");
    let path = slave.name().expect("slave name");
    let child = Command::new(binary())
        .args([
            "out",
            "--to",
            &format!("serial:{path}:38400"),
            "--rate-hz",
            "10",
            "--count",
            "5",
        ])
        .env("SSGC_IOX2_PREFIX", prefix("ptyout"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let _child = Killed(child);
    master.set_timeout(Duration::from_secs(5)).unwrap();
    let mut reader = BufReader::new(master);
    let mut got = Vec::new();
    while got.len() < 8 {
        let mut line = String::new();
        reader.read_line(&mut line).expect("a line from the pty");
        got.push(line);
    }
    for l in &got {
        assert!(frame(l.as_bytes()).is_ok(), "{l:?}");
    }
    assert!(got[0].starts_with("$HEHDT,,T*"), "{got:?}");
    drop(slave);
}

#[test]
fn aiding_in_over_a_pseudo_terminal_reaches_the_bus() {
    let prefix = prefix("ptyin");
    std::env::set_var(ports::PREFIX_ENV, &prefix);
    let node = ports::node("nmea-test").unwrap();
    let aiding = ports::open::<ipc::Service, AidingSample>(&node).unwrap();
    let subscriber = ports::subscriber(&aiding).unwrap();

    let (mut master, slave) = TTYPort::pair().expect("a pty pair");
    let path = slave.name().expect("slave name");
    let child = Command::new(binary())
        .args([
            "in",
            "--from",
            &format!("serial:{path}:4800"),
            "--status-every-s",
            "0.5",
        ])
        .env("SSGC_IOX2_PREFIX", &prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = Killed(child);
    std::thread::sleep(Duration::from_millis(500));
    let mut received = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut k = 0u64;
    while received.len() < 3 && Instant::now() < deadline {
        let s = AidingSample {
            t_ns: 1_773_964_800_000_000_000 + k * 1_000_000_000,
            lat_rad: 59.93_f64.to_radians(),
            lon_rad: 30.3_f64.to_radians(),
            position_sigma_m: 10.0,
            ref_heading_rad: 0.5,
            flags: AidingSample::POSITION_VALID | AidingSample::REF_HEADING_VALID,
            ..AidingSample::default()
        };
        for mut line in ssgc_nmea::encode::aiding_sentences(&s) {
            master.write_all(line.finish().unwrap()).unwrap();
        }
        master.write_all(b"$GPGGA,garbage*00\r\n").unwrap();
        k += 1;
        std::thread::sleep(Duration::from_millis(300));
        while let Ok(Some(sample)) = subscriber.receive() {
            sample.validate().expect("valid on the bus");
            received.push(*sample);
        }
    }
    assert!(received.len() >= 3, "{} samples", received.len());
    assert!(received
        .windows(2)
        .all(|w| w[1].seq == w[0].seq + 1 && w[1].t_ns > w[0].t_ns));
    assert!((received[0].lat_rad.to_degrees() - 59.93).abs() < 1e-7);
    assert!(received[0].has(AidingSample::REF_HEADING_VALID));
    let _ = child.0.kill();
    let mut err = String::new();
    child
        .0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        err.contains("bad_checksum="),
        "the garbage is counted: {err}"
    );
    drop(slave);
}
