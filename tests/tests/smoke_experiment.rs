//! The 2 h smoke experiment of CI: the paper's correction scenario from a 100′ coarse heading,
//! cut to 2 h, through `ssgc experiment --in-process` (the long 50 h / 90 h runs are
//! `scripts/paper-experiments.sh`, not tests). The compass effect must bring the 10-min mean
//! within 5′ inside the 2 h, with a consistent NIS and σ.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ssgc_tests::client_helpers::{run_limited, ssgc, unique_prefix};

#[test]
fn two_hour_correction_experiment_shows_the_compass_effect() {
    let prefix = unique_prefix("smoke");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/smoke-correction-2h.toml");
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("smoke-{prefix}"));
    let _ = std::fs::remove_dir_all(&out);
    let args = [
        "experiment",
        "--in-process",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let (output, elapsed) = run_limited(&mut ssgc(&prefix, &args), Duration::from_secs(600));
    assert_eq!(
        output.status.code(),
        Some(0),
        "failed after {elapsed:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let a = &summary["analysis"];
    let h = &a["heading"];
    println!("2 h smoke experiment in {elapsed:?}: {h}");
    let within_5 = h["within_5arcmin_after_h"]
        .as_f64()
        .expect("never within 5′");
    assert!(
        within_5 < 1.5,
        "10-min mean within 5′ only after {within_5} h"
    );
    let rms = h["rms_last_40pct_arcmin"].as_f64().unwrap();
    assert!(rms < 1.5, "per-sample RMS over the last 40 % {rms}′");
    let nis = a["mean_nis_correction"].as_f64().unwrap();
    assert!((0.8..1.25).contains(&nis), "mean NIS {nis} for 1 dof");
    assert!(h["within_3sigma_after_2h"].is_number());
    for f in ["truth.csv", "estimate.csv", "fig3d.png", "calibration.toml"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
}
