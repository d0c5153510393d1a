//! `ssgc experiment --in-process` and the two processes over the bus write byte-identical
//! `truth.csv` and `estimate.csv`: lockstep loses no sample, reorders nothing, and the service
//! processes the stream exactly as the core does in one process. This is what lets the long
//! multi-seed experiments run in-process. The service's wait strategy changes when it takes a
//! sample, never what it computes: the hybrid strategy (with its warm-up step on a copy of the
//! core) writes the same files.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ssgc_tests::client_helpers::{remove_prefix_segment, run_limited, ssgc, unique_prefix};

fn short_scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/client-short.toml")
}

fn run(prefix: &str, scenario: &Path, out: &Path, extra: &[&str]) {
    let _ = std::fs::remove_dir_all(out);
    let mut args = vec![
        "experiment",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (output, elapsed) = run_limited(&mut ssgc(prefix, &args), Duration::from_secs(300));
    assert_eq!(
        output.status.code(),
        Some(0),
        "ssgc {args:?} failed after {elapsed:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn in_process_and_bus_experiments_write_identical_files() {
    let prefix = unique_prefix("equiv");
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("equiv-{prefix}"));
    let (bus, local, hybrid) = (
        base.join("bus"),
        base.join("in-process"),
        base.join("bus-hybrid"),
    );
    let scenario = short_scenario();
    run(&prefix, &scenario, &bus, &[]);
    run(&prefix, &scenario, &local, &["--in-process"]);
    // The same scenario with the hybrid wait (client-short.toml has no [service] section).
    std::fs::create_dir_all(&base).unwrap();
    let with_hybrid = base.join("client-short-hybrid.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    assert!(!text.lines().any(|l| l.trim() == "[service]"));
    std::fs::write(
        &with_hybrid,
        format!("{text}\n[service]\nwait_strategy = \"hybrid\"\n"),
    )
    .unwrap();
    run(&prefix, &with_hybrid, &hybrid, &[]);
    remove_prefix_segment(&prefix);
    for (file, other) in [
        ("truth.csv", &local),
        ("estimate.csv", &local),
        ("estimate.csv", &hybrid),
    ] {
        let a = std::fs::read(bus.join(file)).unwrap();
        let b = std::fs::read(other.join(file)).unwrap();
        assert!(a.len() > 10_000, "{file}: only {} bytes", a.len());
        let rows = a.iter().filter(|&&c| c == b'\n').count();
        assert_eq!(rows, 361, "{file}: header + 360 rows expected");
        if a != b {
            let la = String::from_utf8_lossy(&a);
            let lb = String::from_utf8_lossy(&b);
            let first = la.lines().zip(lb.lines()).position(|(x, y)| x != y);
            panic!(
                "{file} of {} differs first at line {first:?}",
                other.display()
            );
        }
    }
}
