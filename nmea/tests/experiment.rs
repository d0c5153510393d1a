//! `ssgc experiment --aiding-via nmea`: the paper's correction scenario cut to 6 min, at
//! `--speed 20`, with the aiding through ssgc-sim --aiding-to udp → ssgc-nmea in → ssgc/aiding.
//! The service must accept every epoch the simulator sent (none missed, none rejected by the
//! bridge), apply at least 90 % of them (one estimate.csv row per step that applied one), and
//! publish a VALID heading.
//!
//! Needs the release binaries (`cargo build --release --workspace`).

use std::path::PathBuf;
use std::process::{Command, Stdio};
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

/// `ssgc heading --json` → its flags, if it answered.
fn heading_flags(prefix: &str) -> Option<Vec<String>> {
    let out = Command::new(release("ssgc"))
        .args(["heading", "--json"])
        .env("SSGC_IOX2_PREFIX", prefix)
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    Some(
        v["flags"]
            .as_array()?
            .iter()
            .filter_map(|f| f.as_str().map(str::to_owned))
            .collect(),
    )
}

fn u64_at(v: &serde_json::Value, pointer: &str) -> u64 {
    v.pointer(pointer)
        .and_then(serde_json::Value::as_u64)
        .unwrap_or_else(|| panic!("{pointer} missing in {v}"))
}

#[test]
fn nmea_aided_experiment_gets_every_epoch_and_a_valid_heading() {
    let dir = std::env::temp_dir().join(format!("ssgc-nmea-exp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let prefix = format!("x{}nexp_", std::process::id());
    let text = std::fs::read_to_string(workspace("scenarios/paper-fig3-correction.toml")).unwrap();
    assert!(text.contains("duration_h = 90"));
    let scenario = dir.join("correction-6min.toml");
    std::fs::write(
        &scenario,
        text.replace("duration_h = 90", "duration_h = 0.1"),
    )
    .unwrap();
    let out = dir.join("out");

    let mut experiment = Command::new(release("ssgc"))
        .args(["experiment", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args(["--speed", "20", "--aiding-via", "nmea"])
        .env("SSGC_IOX2_PREFIX", &prefix)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut valid_seen = 0u32;
    let status = loop {
        if let Some(s) = experiment.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = experiment.kill();
            panic!("ssgc experiment still running after 120 s");
        }
        if heading_flags(&prefix).is_some_and(|f| f.iter().any(|f| f == "VALID")) {
            valid_seen += 1;
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    let wall = start.elapsed();
    let output = experiment.wait_with_output().unwrap();
    let logs = || {
        let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap_or_default();
        format!(
            "--- stdout\n{}\n--- stderr\n{}\n--- nmea-in.log\n{}\n--- sim.log\n{}\n--- service.log (tail)\n{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr),
            read("nmea-in.log"),
            read("sim.log"),
            read("service.log")
                .lines()
                .rev()
                .take(30)
                .collect::<Vec<_>>()
                .join("\n")
        )
    };
    assert!(
        status.success(),
        "ssgc experiment failed ({status})\n{}",
        logs()
    );
    println!("NMEA-aided 6 min experiment in {wall:?}");

    let aiding: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("aiding.json")).unwrap()).unwrap();
    println!("{aiding}");
    assert_eq!(aiding["via"], "nmea");
    let sent = u64_at(&aiding, "/sim_epochs");
    assert_eq!(sent, 360, "6 min at 1 Hz from t = 0");
    assert_eq!(u64_at(&aiding, "/bridge/published"), sent, "{}", logs());
    assert_eq!(u64_at(&aiding, "/bridge/rejected"), 0, "{}", logs());
    assert_eq!(
        u64_at(&aiding, "/service_aiding_processed"),
        sent,
        "{}",
        logs()
    );
    assert_eq!(u64_at(&aiding, "/service_aiding_missed"), 0);

    // One estimate row per step that applied a message: fewer than the epochs only where the
    // bridge fell a second behind and a later message replaced a pending one in the core.
    let estimate = std::fs::read_to_string(out.join("estimate.csv")).unwrap();
    let mut lines = estimate.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<&str> = lines.filter(|l| !l.is_empty()).collect();
    let updates = rows.len() as u64;
    assert!(
        updates <= sent && updates * 10 >= sent * 9,
        "{updates} estimate.csv rows for {sent} epochs"
    );
    let column = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let last: Vec<&str> = rows.last().unwrap().split(',').collect();
    assert_eq!(last[column("mode")], "2", "the run ends in correction mode");
    assert_eq!(last[column("degraded")], "0");
    let heading: f64 = last[column("heading_rad")].parse().unwrap();
    assert!(heading.is_finite());
    assert!(
        valid_seen > 0,
        "ssgc heading never showed VALID during the run\n{}",
        logs()
    );
}
