//! A simulator with an IMU (`[imu] grade = "fog"`) publishes `ssgc/imu` beside the other topics,
//! and the service, which does not consume it yet, runs exactly as with the given vertical: the
//! same `truth.csv` and `estimate.csv`, byte for byte (docs/vertical.md §8).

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
    std::fs::write(
        &fog,
        text.replace(
            "[imu]\n",
            "[imu]\ngrade = \"fog\"\nlever_arm_m = [0, 0, 5]\n",
        ),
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
}
