//! How the client shows an attitude solution: one line of text or one JSON object.
//!
//! ```
//! use bus_schema::{AttitudeSolution, Mode};
//! use ssgc_client::format::attitude_line;
//!
//! let solution = AttitudeSolution {
//!     heading_rad: 30.0123_f64.to_radians(),
//!     heading_sigma_rad: (1.2_f64 / 60.0).to_radians(),
//!     pitch_rad: (-1.23_f64).to_radians(),
//!     roll_rad: 4.56_f64.to_radians(),
//!     mode: Mode::Correction as u32,
//!     flags: AttitudeSolution::VALID,
//!     ..AttitudeSolution::default()
//! };
//! assert_eq!(
//!     attitude_line(&solution),
//!     "heading 30.0123° (30°00.7′) σ 1.2′  pitch -1.23°  roll 4.56°  mode CORRECTION  flags VALID"
//! );
//! ```

use bus_schema::{AttitudeSolution, Mode};
use serde_json::{json, Value};

/// Arc-minutes per radian.
pub const ARCMIN_PER_RAD: f64 = 180.0 * 60.0 / std::f64::consts::PI;

const FLAG_NAMES: [(u32, &str); 10] = [
    (AttitudeSolution::VALID, "VALID"),
    (AttitudeSolution::ESG_STALE, "ESG_STALE"),
    (AttitudeSolution::AIDING_STALE, "AIDING_STALE"),
    (AttitudeSolution::DEADLINE_MISSED, "DEADLINE_MISSED"),
    (AttitudeSolution::HEADING_UNAVAILABLE, "HEADING_UNAVAILABLE"),
    (AttitudeSolution::HEADING_DEGRADED, "HEADING_DEGRADED"),
    (AttitudeSolution::HEADING_RATE_VALID, "HEADING_RATE_VALID"),
    (AttitudeSolution::SIMULATED, "SIMULATED"),
    (AttitudeSolution::IMU_STALE, "IMU_STALE"),
    (AttitudeSolution::HEADING_FROM_IMU, "HEADING_FROM_IMU"),
];

/// Names of the set flag bits; unknown bits as one hex entry.
pub fn flag_names(flags: u32) -> Vec<String> {
    let mut names: Vec<String> = FLAG_NAMES
        .iter()
        .filter(|(bit, _)| flags & bit != 0)
        .map(|(_, name)| (*name).to_owned())
        .collect();
    let unknown = flags & !AttitudeSolution::KNOWN_FLAGS;
    if unknown != 0 {
        names.push(format!("0x{unknown:x}"));
    }
    names
}

/// `VALID|AIDING_STALE`, or `NONE`.
pub fn flags_text(flags: u32) -> String {
    match flag_names(flags) {
        names if names.is_empty() => "NONE".to_owned(),
        names => names.join("|"),
    }
}

/// Upper-case mode name (`CORRECTION`), or `MODE(7)` for an unknown code.
pub fn mode_upper(code: u32) -> String {
    Mode::from_u32(code).map_or_else(|| format!("MODE({code})"), |m| m.name().to_uppercase())
}

/// Lower-case mode name as on the command line (`correction`), or `mode(7)`.
pub fn mode_lower(code: u32) -> String {
    Mode::from_u32(code).map_or_else(|| format!("mode({code})"), |m| m.name().to_owned())
}

/// A heading in degrees and arc-minutes, `30°00.7′` (tenths of an arc-minute, rounded).
pub fn degrees_minutes(heading_rad: f64) -> String {
    let tenths = (heading_rad.to_degrees() * 600.0).round() as i64;
    let (degrees, tenths) = (tenths / 600, tenths % 600);
    format!("{degrees}°{:02}.{}′", tenths / 10, tenths % 10)
}

/// `heading 30.0123° (30°00.7′) σ 1.2′  pitch -1.23°  roll 4.56°  mode CORRECTION  flags VALID`.
pub fn attitude_line(s: &AttitudeSolution) -> String {
    let heading = if s.has(AttitudeSolution::HEADING_UNAVAILABLE) || !s.heading_rad.is_finite() {
        "heading unavailable".to_owned()
    } else {
        format!(
            "heading {:.4}° ({}) σ {:.1}′",
            s.heading_rad.to_degrees(),
            degrees_minutes(s.heading_rad),
            s.heading_sigma_rad * ARCMIN_PER_RAD
        )
    };
    format!(
        "{heading}  pitch {:.2}°  roll {:.2}°  mode {}  flags {}",
        s.pitch_rad.to_degrees(),
        s.roll_rad.to_degrees(),
        mode_upper(s.mode),
        flags_text(s.flags)
    )
}

/// The solution as one JSON object (non-finite numbers become `null`).
pub fn attitude_json(s: &AttitudeSolution) -> Value {
    json!({
        "heading_rad": s.heading_rad,
        "heading_deg": s.heading_rad.to_degrees(),
        "heading_sigma_rad": s.heading_sigma_rad,
        "sigma_arcmin": s.heading_sigma_rad * ARCMIN_PER_RAD,
        "pitch_rad": s.pitch_rad,
        "roll_rad": s.roll_rad,
        "pitch_sigma_rad": s.pitch_sigma_rad,
        "roll_sigma_rad": s.roll_sigma_rad,
        "mode": mode_lower(s.mode),
        "flags": flag_names(s.flags),
        "usable": s.is_usable(),
        "heading_rate_deg_min": s
            .has(AttitudeSolution::HEADING_RATE_VALID)
            .then(|| s.heading_rate_rad_s.to_degrees() * 60.0),
        "source_seq": s.source_seq,
        "t_ns": s.t_ns,
    })
}

/// `2026-03-20T00:01:02.35Z` from UTC ns since the Unix epoch (hundredths of a second,
/// truncated).
pub fn utc_centis(t_ns: u64) -> String {
    let format = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:2]Z"
    );
    time::OffsetDateTime::from_unix_timestamp_nanos(i128::from(t_ns))
        .ok()
        .and_then(|t| t.format(&format).ok())
        .unwrap_or_else(|| format!("t_ns {t_ns}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degrees_and_minutes_round_over_the_minute_and_the_degree() {
        assert_eq!(degrees_minutes(30.0123_f64.to_radians()), "30°00.7′");
        assert_eq!(degrees_minutes(29.99999_f64.to_radians()), "30°00.0′");
        assert_eq!(degrees_minutes(359.5_f64.to_radians()), "359°30.0′");
        assert_eq!(degrees_minutes(0.0), "0°00.0′");
    }

    #[test]
    fn flags_have_names_and_unknown_bits_show_in_hex() {
        assert_eq!(flags_text(0), "NONE");
        let f = AttitudeSolution::VALID | AttitudeSolution::AIDING_STALE;
        assert_eq!(flags_text(f), "VALID|AIDING_STALE");
        assert_eq!(flag_names(1 << 10), vec!["0x400".to_owned()]);
        assert_eq!(
            flag_names(AttitudeSolution::IMU_STALE),
            vec!["IMU_STALE".to_owned()]
        );
        assert_eq!(
            flag_names(AttitudeSolution::HEADING_FROM_IMU),
            vec!["HEADING_FROM_IMU".to_owned()]
        );
    }

    #[test]
    fn an_unavailable_heading_is_said_so_and_json_has_null() {
        let s = AttitudeSolution {
            heading_rad: f64::NAN,
            heading_sigma_rad: f64::NAN,
            mode: Mode::Init as u32,
            flags: AttitudeSolution::HEADING_UNAVAILABLE,
            ..AttitudeSolution::default()
        };
        let line = attitude_line(&s);
        assert!(
            line.starts_with("heading unavailable  pitch 0.00°"),
            "{line}"
        );
        assert!(
            line.ends_with("mode INIT  flags HEADING_UNAVAILABLE"),
            "{line}"
        );
        let v = attitude_json(&s);
        assert!(v["heading_rad"].is_null());
        assert_eq!(v["mode"], "init");
        assert_eq!(v["flags"][0], "HEADING_UNAVAILABLE");
        assert_eq!(v["usable"], false);
        assert_eq!(mode_upper(9), "MODE(9)");
    }

    #[test]
    fn utc_has_hundredths() {
        assert_eq!(
            utc_centis(1_773_964_800_000_000_000 + 62_356_000_000),
            "2026-03-20T00:01:02.35Z"
        );
        assert_eq!(utc_centis(0), "1970-01-01T00:00:00.00Z");
        assert_eq!(
            utc_centis(951_825_599_999_999_999),
            "2000-02-29T11:59:59.99Z"
        );
        assert_eq!(utc_centis(u64::MAX), "2554-07-21T23:34:33.70Z");
    }
}
