//! `ssgc status [--json]`: the service's latest [`StatusSample`] (history of `ssgc/status`).
//!
//! ```
//! use bus_schema::{Mode, StatusSample};
//! use ssgc_client::status::{status_json, status_text};
//!
//! let status = StatusSample {
//!     mode: Mode::Calibration as u32,
//!     esg_processed: 360_000,
//!     step_p99_ns: 45_600,
//!     ..StatusSample::default()
//! };
//! assert!(status_text(&status).starts_with("mode CALIBRATION (startup)"));
//! assert_eq!(status_json(&status)["cycle_time_us"]["step"]["p99"], 45.6);
//! ```

use std::time::Duration;

use bus_schema::{
    ModeReason, RejectReason, StatusSample, StreamSource, VerticalSource, COEFFICIENT_NAMES,
};
use serde_json::{json, Map, Value};

use crate::bus::{client_node, BusError, Feed};
use crate::exit;
use crate::format::{degrees_minutes, mode_lower, mode_upper, utc_centis, ARCMIN_PER_RAD};

/// Longest wait for a status sample: the topic runs at 1 Hz, history normally comes at once.
pub const STATUS_TIMEOUT: Duration = Duration::from_millis(2_000);

/// Runs `ssgc status`; returns the exit code.
pub fn run(json: bool) -> Result<u8, BusError> {
    let node = client_node()?;
    let feed = Feed::<StatusSample>::open(&node)?;
    let status = feed.first(STATUS_TIMEOUT)?;
    if json {
        println!("{}", status_json(&status));
    } else {
        print!("{}", status_text(&status));
    }
    Ok(exit::OK)
}

fn reason_name(code: u32) -> String {
    ModeReason::from_u32(code).map_or_else(|| format!("reason({code})"), |r| r.name().to_owned())
}

fn vertical_name(code: u32) -> String {
    VerticalSource::from_u32(code)
        .map_or_else(|| format!("source({code})"), |v| v.name().to_owned())
}

/// Arcseconds per radian.
const ARCSEC_PER_RAD: f64 = ARCMIN_PER_RAD * 60.0;

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// Non-zero rejection counters by reason name.
fn rejected_nonzero(s: &StatusSample) -> Vec<(&'static str, u64)> {
    RejectReason::ALL
        .iter()
        .map(|r| (r.name(), s.rejected_by(*r)))
        .filter(|(_, n)| *n > 0)
        .collect()
}

/// `node "ssgc-sim" (pid 1234)`, or `none yet`.
fn source_text(s: &StreamSource) -> String {
    if s.is_known() {
        format!("node {:?} (pid {})", s.name(), s.pid)
    } else {
        "none yet".to_owned()
    }
}

fn source_json(s: &StreamSource) -> Value {
    if s.is_known() {
        json!({"node": s.name(), "pid": s.pid})
    } else {
        Value::Null
    }
}

/// The status as text, several lines, each ending in `\n`.
pub fn status_text(s: &StatusSample) -> String {
    let mut out = String::new();
    let mut line = |text: String| {
        out.push_str(&text);
        out.push('\n');
    };
    line(format!(
        "mode {} ({})  uptime {:.1} s  t {}",
        mode_upper(s.mode),
        reason_name(s.mode_reason),
        s.uptime_s,
        utc_centis(s.t_ns)
    ));
    if s.heading_rad.is_finite() {
        line(format!(
            "heading {:.4}° ({}) σ {:.1}′",
            s.heading_rad.to_degrees(),
            degrees_minutes(s.heading_rad),
            s.heading_sigma_rad * ARCMIN_PER_RAD
        ));
    } else {
        line("heading unavailable".to_owned());
    }
    line(format!(
        "vertical {}  roll {:.4}° σ {:.1}″  pitch {:.4}° σ {:.1}″",
        vertical_name(s.vertical_source),
        s.roll_rad.to_degrees(),
        s.roll_sigma_rad * ARCSEC_PER_RAD,
        s.pitch_rad.to_degrees(),
        s.pitch_sigma_rad * ARCSEC_PER_RAD
    ));
    line(format!(
        "sources  esg {}  aiding {}",
        source_text(&s.esg_source),
        source_text(&s.aiding_source)
    ));
    line(format!(
        "processed  esg {}  aiding {}   missed  esg {}  aiding {}   stale events  esg {}  aiding {}",
        s.esg_processed,
        s.aiding_processed,
        s.esg_missed,
        s.aiding_missed,
        s.esg_stale_events,
        s.aiding_stale_events
    ));
    if s.imu_source.is_known() || s.imu_processed > 0 {
        line(format!(
            "imu {}  processed {}  missed {}  unpaired {}  esg steps without imu {}  stale events {}",
            source_text(&s.imu_source),
            s.imu_processed,
            s.imu_missed,
            s.imu_unpaired,
            s.esg_without_imu,
            s.imu_stale_events
        ));
    } else {
        line("imu none".to_owned());
    }
    let rejected = rejected_nonzero(s);
    let detail = if rejected.is_empty() {
        String::new()
    } else {
        let parts: Vec<String> = rejected.iter().map(|(n, c)| format!("{n} {c}")).collect();
        format!(" ({})", parts.join(", "))
    };
    line(format!(
        "rejected {}{detail}   deadline misses {}   gated innovations {}   clock jumps {}",
        s.rejected_total(),
        s.deadline_misses,
        s.gated_innovations,
        s.clock_jumps
    ));
    line(format!(
        "cycle time µs  step p50 {:.1} p99 {:.1} max {:.1}   update p50 {:.1} p99 {:.1} max {:.1}",
        us(s.step_p50_ns),
        us(s.step_p99_ns),
        us(s.step_max_ns),
        us(s.update_p50_ns),
        us(s.update_p99_ns),
        us(s.update_max_ns)
    ));
    line("coefficients deg/h (± σ):".to_owned());
    for row in COEFFICIENT_NAMES
        .chunks(3)
        .zip(s.coefficients_deg_h.chunks(3))
        .zip(s.coefficients_sigma_deg_h.chunks(3))
    {
        let ((names, values), sigmas) = row;
        let cells: Vec<String> = (0..names.len())
            .map(|i| format!("{:<5}{:>10.5} ± {:<8.5}", names[i], values[i], sigmas[i]))
            .collect();
        line(format!("  {}", cells.join("  ")));
    }
    let delta: Vec<String> = (0..3)
        .map(|i| {
            format!(
                "δ{} {:.3} ± {:.3}",
                i + 1,
                s.misalignment_rad[i] * ARCMIN_PER_RAD,
                s.misalignment_sigma_rad[i] * ARCMIN_PER_RAD
            )
        })
        .collect();
    line(format!("misalignment arcmin  {}", delta.join("   ")));
    let c_enh: Vec<String> = ["E", "N", "H"]
        .iter()
        .enumerate()
        .map(|(i, n)| {
            format!(
                "{n} {:.5} ± {:.5}",
                s.c_enh_deg_h[i], s.c_enh_sigma_deg_h[i]
            )
        })
        .collect();
    line(format!("C_ENH deg/h  {}", c_enh.join("   ")));
    line(format!(
        "innovations z1 {:.3e} z2 {:.3e}   NIS {:.3}",
        s.innovation_z[0], s.innovation_z[1], s.nis
    ));
    out
}

fn named<const N: usize>(names: &[&str; N], values: &[f64; N]) -> Value {
    let map: Map<String, Value> = names
        .iter()
        .zip(values)
        .map(|(n, v)| ((*n).to_owned(), json!(v)))
        .collect();
    Value::Object(map)
}

/// The status as one JSON object (non-finite numbers become `null`).
pub fn status_json(s: &StatusSample) -> Value {
    let rejected: Map<String, Value> = RejectReason::ALL
        .iter()
        .map(|r| (r.name().to_owned(), json!(s.rejected_by(*r))))
        .collect();
    let to_arcmin = |v: [f64; 3]| v.map(|x| x * ARCMIN_PER_RAD);
    json!({
        "mode": mode_lower(s.mode),
        "mode_reason": reason_name(s.mode_reason),
        "uptime_s": s.uptime_s,
        "t_ns": s.t_ns,
        "heading_rad": s.heading_rad,
        "heading_sigma_rad": s.heading_sigma_rad,
        "sources": {
            "esg": source_json(&s.esg_source),
            "aiding": source_json(&s.aiding_source),
            "imu": source_json(&s.imu_source),
        },
        "vertical": {
            "source": vertical_name(s.vertical_source),
            "roll_rad": s.roll_rad,
            "pitch_rad": s.pitch_rad,
            "roll_sigma_rad": s.roll_sigma_rad,
            "pitch_sigma_rad": s.pitch_sigma_rad,
        },
        "counters": {
            "esg_processed": s.esg_processed,
            "aiding_processed": s.aiding_processed,
            "esg_missed": s.esg_missed,
            "aiding_missed": s.aiding_missed,
            "rejected": rejected,
            "rejected_total": s.rejected_total(),
            "esg_stale_events": s.esg_stale_events,
            "aiding_stale_events": s.aiding_stale_events,
            "deadline_misses": s.deadline_misses,
            "gated_innovations": s.gated_innovations,
            "clock_jumps": s.clock_jumps,
            "imu_processed": s.imu_processed,
            "imu_missed": s.imu_missed,
            "imu_unpaired": s.imu_unpaired,
            "esg_without_imu": s.esg_without_imu,
            "imu_stale_events": s.imu_stale_events,
        },
        "cycle_time_us": {
            "step": {"p50": us(s.step_p50_ns), "p99": us(s.step_p99_ns), "max": us(s.step_max_ns)},
            "update": {"p50": us(s.update_p50_ns), "p99": us(s.update_p99_ns), "max": us(s.update_max_ns)},
        },
        "coefficients_deg_h": named(&COEFFICIENT_NAMES, &s.coefficients_deg_h),
        "coefficients_sigma_deg_h": named(&COEFFICIENT_NAMES, &s.coefficients_sigma_deg_h),
        "misalignment_arcmin": to_arcmin(s.misalignment_rad),
        "misalignment_sigma_arcmin": to_arcmin(s.misalignment_sigma_rad),
        "c_enh_deg_h": s.c_enh_deg_h,
        "c_enh_sigma_deg_h": s.c_enh_sigma_deg_h,
        "innovation_z": s.innovation_z,
        "nis": s.nis,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::Mode;

    fn sample() -> StatusSample {
        let mut s = StatusSample {
            mode: Mode::Correction as u32,
            mode_reason: ModeReason::CalibrationTimeElapsed as u32,
            uptime_s: 12.5,
            esg_processed: 1_250,
            heading_rad: f64::NAN,
            heading_sigma_rad: f64::NAN,
            innovation_z: [1e-5, f64::NAN],
            misalignment_rad: [10.0 / ARCMIN_PER_RAD, 0.0, 0.0],
            ..StatusSample::default()
        };
        s.rejected[RejectReason::DuplicateSeq.index()] = 3;
        s
    }

    #[test]
    fn text_names_the_mode_reason_and_nonzero_rejections() {
        let text = status_text(&sample());
        assert!(text.starts_with("mode CORRECTION (calibration_time_elapsed)"));
        assert!(text.contains("rejected 3 (duplicate_seq 3)"), "{text}");
        assert!(text.contains("heading unavailable"));
        assert!(text.contains("δ1 10.000 ± 0.000"), "{text}");
        assert!(text.contains("k0"), "{text}");
        assert!(
            text.contains("vertical given  roll 0.0000° σ 0.0″"),
            "{text}"
        );
        assert!(text.contains("imu none"), "{text}");
        let with_imu = StatusSample {
            imu_source: StreamSource::new("ssgc-sim", 7),
            imu_processed: 99,
            esg_without_imu: 1,
            vertical_source: VerticalSource::Imu as u32,
            roll_rad: 1f64.to_radians(),
            roll_sigma_rad: 30.0 / ARCSEC_PER_RAD,
            ..sample()
        };
        let text = status_text(&with_imu);
        assert!(
            text.contains("vertical imu  roll 1.0000° σ 30.0″"),
            "{text}"
        );
        assert!(
            text.contains("imu node \"ssgc-sim\" (pid 7)  processed 99  missed 0  unpaired 0  esg steps without imu 1"),
            "{text}"
        );
    }

    #[test]
    fn json_has_every_counter_by_name() {
        let v = status_json(&sample());
        assert_eq!(v["mode"], "correction");
        assert_eq!(v["counters"]["rejected"]["duplicate_seq"], 3);
        assert_eq!(v["counters"]["rejected"]["non_finite"], 0);
        assert!(v["heading_rad"].is_null());
        assert!(v["innovation_z"][1].is_null());
        assert!((v["misalignment_arcmin"][0].as_f64().unwrap() - 10.0).abs() < 1e-9);
        assert_eq!(v["coefficients_deg_h"].as_object().unwrap().len(), 12);
        assert_eq!(v["vertical"]["source"], "given");
        assert_eq!(v["counters"]["imu_processed"], 0);
        assert!(v["sources"]["imu"].is_null());
    }
}
