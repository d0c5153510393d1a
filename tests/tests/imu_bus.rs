//! A simulator with an IMU (`[imu] grade = "fog"`) publishes `ssgc/imu` beside the other topics;
//! the service, on the given vertical, takes every IMU sample (paired with the ESG step of its
//! time, none missed or unpaired) and runs exactly as without them: the same `truth.csv` and
//! `estimate.csv`, byte for byte, with the vertical's columns (docs/vertical.md §8.1). On the
//! IMU vertical (the scenario's grade, no service config of its own) the service writes over
//! the bus what the in-process drive writes, byte for byte, with the filter's roll/pitch σ.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ssgc_tests::client_helpers::{remove_prefix_segment, run_limited, ssgc, unique_prefix};

fn run(prefix: &str, scenario: &Path, out: &Path) {
    let _ = std::fs::remove_dir_all(out);
    let args = [
        "experiment",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    // The simulator's summary (what it published) is an info line of sim.log.
    let mut command = ssgc(prefix, &args);
    command.env("RUST_LOG", "info");
    let (output, elapsed) = run_limited(&mut command, Duration::from_secs(300));
    assert_eq!(
        output.status.code(),
        Some(0),
        "ssgc {args:?} failed after {elapsed:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn a_fog_imu_on_the_bus_changes_nothing_the_service_writes() {
    let prefix = unique_prefix("imu");
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("imu-{prefix}"));
    std::fs::create_dir_all(&base).unwrap();
    let given = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/client-short.toml");
    let text = std::fs::read_to_string(&given).unwrap();
    assert_eq!(text.matches("[imu]\n").count(), 1);
    let fog = base.join("client-short-fog.toml");
    // The service on the given vertical: a service config file of its own (all defaults)
    // decides, not the scenario's IMU.
    let config = base.join("given-service.toml");
    std::fs::write(&config, "").unwrap();
    std::fs::write(
        &fog,
        text.replace(
            "[imu]\n",
            "[imu]\ngrade = \"fog\"\nlever_arm_m = [0, 0, 5]\n",
        ) + &format!("\n[service]\nconfig = {:?}\n", config.to_str().unwrap()),
    )
    .unwrap();
    let (out_given, out_fog) = (base.join("given"), base.join("fog"));
    run(&prefix, &given, &out_given);
    run(&prefix, &fog, &out_fog);
    remove_prefix_segment(&prefix);

    for file in ["truth.csv", "estimate.csv"] {
        let a = std::fs::read(out_given.join(file)).unwrap();
        let b = std::fs::read(out_fog.join(file)).unwrap();
        assert!(a.len() > 10_000, "{file}: only {} bytes", a.len());
        assert!(a == b, "{file} differs with an IMU on the bus");
    }
    // 0.1 h at 100 Hz: 36 000 steps, an increment for each but the first.
    let log = |dir: &Path| std::fs::read_to_string(dir.join("sim.log")).unwrap();
    assert!(
        log(&out_fog).contains("truth, 35999 imu)"),
        "{}",
        log(&out_fog)
    );
    assert!(
        log(&out_given).contains("truth, 0 imu)"),
        "{}",
        log(&out_given)
    );
    // The service took them all: the first step has none by design, every other its own.
    // (Outages are wall-clock ones: a stalled VM makes ESG and IMU stale alike.)
    let service = |dir: &Path| std::fs::read_to_string(dir.join("service.log")).unwrap();
    assert!(
        service(&out_fog).contains(
            "IMU: 35999 samples processed, 0 missed, 0 unpaired, 0 ESG steps without one,"
        ),
        "{}",
        service(&out_fog)
    );
    assert!(
        !service(&out_given).contains("IMU:"),
        "{}",
        service(&out_given)
    );
    // The vertical's columns: the given roll and pitch with σ = 30″.
    let estimate = std::fs::read_to_string(out_fog.join("estimate.csv")).unwrap();
    let mut lines = estimate.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[header.len() - 5..],
        [
            "degraded",
            "roll_rad",
            "pitch_rad",
            "sigma_roll_rad",
            "sigma_pitch_rad"
        ]
    );
    let sigma = (30.0f64 / 3600.0).to_radians();
    let mut rows = 0;
    for line in lines {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let n = f.len();
        assert!(f[n - 4].abs() < 0.2 && f[n - 3].abs() < 0.1, "{line}"); // 5° roll, 2° pitch
        assert_eq!((f[n - 2], f[n - 1]), (sigma, sigma), "{line}");
        rows += 1;
    }
    assert!(rows > 300, "{rows} rows");
    assert!(out_fog.join("vertical.png").exists());
}

#[test]
fn the_imu_vertical_over_the_bus_equals_the_in_process_run() {
    let prefix = unique_prefix("imuv");
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("imuv-{prefix}"));
    std::fs::create_dir_all(&base).unwrap();
    let given = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/client-short.toml");
    let text = std::fs::read_to_string(&given).unwrap();
    let fog = base.join("client-short-fog.toml");
    std::fs::write(
        &fog,
        text.replace(
            "[imu]\n",
            "[imu]\ngrade = \"fog\"\nlever_arm_m = [0, 0, 5]\n",
        ),
    )
    .unwrap();
    let (bus, inproc) = (base.join("bus"), base.join("in-process"));
    run(&prefix, &fog, &bus);
    remove_prefix_segment(&prefix);
    let _ = std::fs::remove_dir_all(&inproc);
    let args = [
        "experiment",
        "--in-process",
        "--scenario",
        fog.to_str().unwrap(),
        "--out",
        inproc.to_str().unwrap(),
    ];
    let (output, _) = run_limited(&mut ssgc(&prefix, &args), Duration::from_secs(300));
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let config = std::fs::read_to_string(bus.join("service.toml")).unwrap();
    assert!(config.contains("grade = \"fog\""), "{config}");
    let a = std::fs::read(bus.join("estimate.csv")).unwrap();
    let b = std::fs::read(inproc.join("estimate.csv")).unwrap();
    assert!(
        a.len() > 10_000 && a == b,
        "estimate.csv differs between the bus and in-process"
    );
    // The filter's σ: not the given 30″, and after its leveling below the coarse 0.05 rad.
    let estimate = String::from_utf8(a).unwrap();
    let last: Vec<f64> = estimate
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let (n, given_sigma) = (last.len(), (30.0f64 / 3600.0).to_radians());
    let sigma = last[n - 2];
    assert!(
        sigma > 0.0 && sigma < 0.05 && (sigma / given_sigma - 1.0).abs() > 0.01,
        "{sigma}"
    );
}
