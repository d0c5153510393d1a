//! `ssgc experiment --in-process` and the two processes over the bus write byte-identical
//! `truth.csv` and `estimate.csv`: lockstep loses no sample, reorders nothing, and the service
//! processes the stream exactly as the core does in one process. This is what lets the long
//! multi-seed experiments run in-process.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ssgc_tests::client_helpers::{remove_prefix_segment, run_limited, ssgc, unique_prefix};

fn run(prefix: &str, out: &Path, extra: &[&str]) {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/client-short.toml");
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
    let (bus, local) = (base.join("bus"), base.join("in-process"));
    run(&prefix, &bus, &[]);
    run(&prefix, &local, &["--in-process"]);
    remove_prefix_segment(&prefix);
    for file in ["truth.csv", "estimate.csv"] {
        let a = std::fs::read(bus.join(file)).unwrap();
        let b = std::fs::read(local.join(file)).unwrap();
        assert!(a.len() > 10_000, "{file}: only {} bytes", a.len());
        let rows = a.iter().filter(|&&c| c == b'\n').count();
        assert_eq!(rows, 361, "{file}: header + 360 rows expected");
        if a != b {
            let la = String::from_utf8_lossy(&a);
            let lb = String::from_utf8_lossy(&b);
            let first = la.lines().zip(lb.lines()).position(|(x, y)| x != y);
            panic!("{file} differs first at line {first:?}");
        }
    }
}
