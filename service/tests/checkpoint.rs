//! Checkpoints: a core exported to a file and loaded back is the same core bit for bit and
//! continues exactly as the original; a corrupt, truncated, foreign-version, future-dated or
//! unusable checkpoint is refused with one line naming the file, never a panic.

mod common;

use std::path::{Path, PathBuf};

use esg_model::drift_model::HarmonicDriftModel;
use ssgc_service::core::estimator::{Estimator, EstimatorState};
use ssgc_service::files::checkpoint::{
    Checkpoint, CheckpointError, CHECKPOINT_VERSION, MAX_FUTURE_NS,
};

const NOW_NS: u64 = 1_800_000_000_000_000_000;

fn dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ssgc-checkpoint-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A core after `seconds` of the calibration scenario (updates applied, P non-diagonal), the
/// simulator positioned after it.
fn running_core(seconds: f64) -> (Estimator, sensors_sim::simulator::Simulator) {
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = 1.0;
    let mut est = common::estimator(&sc);
    let mut sim = common::simulator(&sc);
    let steps = (seconds * sc.time.working_rate_hz) as usize;
    for _ in 0..steps {
        let step = sim.next().unwrap();
        common::feed(&mut est, &step).unwrap();
    }
    assert!(est.counters().updates > 0);
    (est, sim)
}

fn checkpoint_of(state: EstimatorState) -> Checkpoint {
    Checkpoint {
        estimator: state,
        first_t_ns: Some(7),
        written_utc_ns: NOW_NS,
    }
}

fn bytes_of(state: &EstimatorState) -> Vec<u8> {
    checkpoint_of(state.clone()).to_bytes().unwrap()
}

#[test]
fn export_file_load_export_is_bit_for_bit_and_continues_identically() {
    let d = dir("roundtrip");
    let (mut original, mut sim) = running_core(120.0);
    let state = original.export_state();
    let path = d.join("state.ckpt");
    checkpoint_of(state.clone()).save(&path).unwrap();
    let loaded = Checkpoint::load(&path, state.last_t_ns.unwrap()).unwrap();
    assert_eq!(loaded.first_t_ns, Some(7));
    let mut restored = Estimator::from_state(HarmonicDriftModel, loaded.estimator).unwrap();
    let again = restored.export_state();
    assert_eq!(
        bytes_of(&again),
        bytes_of(&state),
        "export → file → load → export"
    );
    // Both continue with the same samples: identical to the last bit.
    for _ in 0..3000 {
        let step = sim.next().unwrap();
        let (a, b) = (
            common::feed(&mut original, &step).unwrap(),
            common::feed(&mut restored, &step).unwrap(),
        );
        assert_eq!(a.heading.to_bits(), b.heading.to_bits());
        assert_eq!(a.heading_sigma.to_bits(), b.heading_sigma.to_bits());
    }
    assert_eq!(
        bytes_of(&original.export_state()),
        bytes_of(&restored.export_state())
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_checkpoint_between_two_evaluations_of_f_continues_identically() {
    // 120.07 s: F was evaluated 7 steps ago and is held; the held interval is state.
    let (mut original, mut sim) = running_core(120.07);
    let state = original.export_state();
    assert!(state.covariance.held_s > 0.0, "{}", state.covariance.held_s);
    let mut restored = Estimator::from_state(HarmonicDriftModel, state).unwrap();
    for _ in 0..1500 {
        let step = sim.next().unwrap();
        let (a, b) = (
            common::feed(&mut original, &step).unwrap(),
            common::feed(&mut restored, &step).unwrap(),
        );
        assert_eq!(a.heading.to_bits(), b.heading.to_bits());
        assert_eq!(a.heading_sigma.to_bits(), b.heading_sigma.to_bits());
    }
    assert_eq!(
        bytes_of(&original.export_state()),
        bytes_of(&restored.export_state())
    );
}

#[test]
fn a_resumed_core_bridges_a_gap_by_prediction() {
    let (est, mut sim) = running_core(60.0);
    let mut restored = Estimator::from_state(HarmonicDriftModel, est.export_state()).unwrap();
    let updates = restored.counters().updates;
    // 100 s of samples lost while the service was down.
    for _ in 0..10_000 {
        sim.next().unwrap();
    }
    for _ in 0..500 {
        let out = common::feed(&mut restored, &sim.next().unwrap()).unwrap();
        assert!(out.heading.is_finite() && out.heading_sigma.is_finite());
    }
    assert!(restored.counters().updates > updates);
    assert!(restored.covariance().is_positive_definite());
}

fn refused(path: &Path, bytes: &[u8]) -> CheckpointError {
    std::fs::write(path, bytes).unwrap();
    let e = Checkpoint::load(path, NOW_NS).unwrap_err();
    let line = e.to_string();
    assert!(!line.contains('\n'), "{line}");
    assert!(line.contains(path.to_str().unwrap()), "{line}");
    e
}

#[test]
fn bad_checkpoints_are_refused_with_one_line() {
    let d = dir("refused");
    let path = d.join("bad.ckpt");
    let (est, _) = running_core(20.0);
    let state = est.export_state();
    let good = bytes_of(&state);
    assert!(Checkpoint::load(
        &{
            std::fs::write(&path, &good).unwrap();
            path.clone()
        },
        NOW_NS
    )
    .is_ok());

    // Every single flipped bit of the file is caught (header fields or the CRC).
    let mut flips = 0;
    for i in 0..good.len() {
        for bit in [0, 7] {
            let mut b = good.clone();
            b[i] ^= 1 << bit;
            let e = Checkpoint::from_bytes(&b, &path).unwrap_err();
            assert!(!e.to_string().contains('\n'));
            flips += 1;
        }
    }
    assert!(flips > 1000, "{flips}");
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] ^= 0x40;
    assert!(matches!(
        refused(&path, &b),
        CheckpointError::Checksum { .. }
    ));

    // Every truncation, including the empty file.
    for len in 0..good.len() {
        let e = Checkpoint::from_bytes(&good[..len], &path).unwrap_err();
        assert!(matches!(e, CheckpointError::Truncated { .. }), "{len}: {e}");
    }
    assert!(matches!(
        refused(&path, &good[..good.len() / 2]),
        CheckpointError::Truncated { .. }
    ));
    let mut longer = good.clone();
    longer.push(0);
    assert!(matches!(
        refused(&path, &longer),
        CheckpointError::NotACheckpoint { .. }
    ));

    // Another format version; another file altogether.
    let mut b = good.clone();
    b[8..12].copy_from_slice(&(CHECKPOINT_VERSION + 1).to_le_bytes());
    let e = refused(&path, &b);
    assert!(matches!(e, CheckpointError::Version { found, .. } if found == CHECKPOINT_VERSION + 1));
    let version = format!("version {}", CHECKPOINT_VERSION + 1);
    assert!(e.to_string().contains(&version), "{e}");
    let e = refused(&path, b"format_version = 1\n[coefficients_deg_h]\n");
    assert!(matches!(e, CheckpointError::NotACheckpoint { .. }), "{e}");

    // Future-dated: a time of validity more than a day after the wall clock.
    let mut future = state.clone();
    future.last_t_ns = Some(NOW_NS + MAX_FUTURE_NS + 1);
    let e = refused(&path, &bytes_of(&future));
    assert!(matches!(e, CheckpointError::FutureDated { .. }), "{e}");
    assert!(e.to_string().contains("future-dated"), "{e}");

    // Well-formed, checksummed, but unusable: NaN in P, P not positive definite, ĥ1 not unit.
    let mut nan = state.clone();
    nan.covariance.p[21] = f64::NAN;
    assert!(matches!(
        refused(&path, &bytes_of(&nan)),
        CheckpointError::Invalid { .. }
    ));
    let mut indefinite = state.clone();
    indefinite.covariance.p[0] = -1.0;
    assert!(matches!(
        refused(&path, &bytes_of(&indefinite)),
        CheckpointError::Invalid { .. }
    ));
    let mut long_axis = state.clone();
    long_axis.h1 = [2.0, 0.0, 0.0];
    assert!(matches!(
        refused(&path, &bytes_of(&long_axis)),
        CheckpointError::Invalid { .. }
    ));
    let mut short_p = state;
    short_p.covariance.p.truncate(10);
    let e = refused(&path, &bytes_of(&short_p));
    assert!(matches!(e, CheckpointError::Invalid { .. }), "{e}");

    // Missing: not refused, reported as such (the service creates it).
    let e = Checkpoint::load(&d.join("absent.ckpt"), NOW_NS).unwrap_err();
    assert!(matches!(e, CheckpointError::NotFound { .. }));
    std::fs::remove_dir_all(&d).unwrap();
}
