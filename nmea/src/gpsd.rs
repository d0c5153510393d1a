//! gpsd's JSON (one object a line, after `?WATCH={"enable":true,"json":true}`): TPV → a timed
//! piece (time, position, height above the ellipsoid, σ from `eph` or `epx`/`epy`, velocity
//! from `speed`/`track`), GST → the σ of its epoch (lat/lon RMS), ATT → a true heading (gpsd
//! 3.22's malformed ATT is repaired, see [`repair_att`]). Other classes are ignored.
//!
//! ```
//! use ssgc_nmea::gpsd::{report, Report};
//!
//! let tpv = r#"{"class":"TPV","mode":3,"time":"2026-03-20T00:00:01.000Z","lat":60.0,"lon":30.0,"altHAE":30.0,"speed":1.0,"track":90.0}"#;
//! let Ok(Report::Tpv { t_ns, piece }) = report(tpv) else { panic!() };
//! assert_eq!(t_ns, 1_773_964_801_000_000_000);
//! assert_eq!(piece.position_deg, Some((60.0, 30.0)));
//! ```

use serde_json::Value;

use crate::aiding::{Assembler, Piece, Time};
use crate::parse::{days_from_civil, Reject, MAX_SOG_KN, MPS_PER_KNOT, NS_PER_DAY};
use bus_schema::AidingSample;

/// The request that starts gpsd's JSON reports.
pub const WATCH: &str = "?WATCH={\"enable\":true,\"json\":true}\n";

/// One gpsd report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    /// A TPV with a 2D or 3D fix, or a GST (its σ only).
    Tpv {
        /// Its time, UTC ns.
        t_ns: u64,
        /// Its values.
        piece: Piece,
    },
    /// An ATT with a heading, rad.
    Att {
        /// True heading, rad.
        heading_rad: f64,
    },
    /// Another class, or an ATT without heading.
    Other,
}

/// `2026-03-20T00:00:01.000Z` → UTC ns.
pub fn parse_iso(s: &str) -> Result<u64, Reject> {
    let b = s.as_bytes();
    let digits = |r: core::ops::Range<usize>| -> Result<u32, Reject> {
        let part = s.get(r).ok_or(Reject::Malformed)?;
        if part.bytes().all(|c| c.is_ascii_digit()) {
            part.parse().map_err(|_| Reject::Malformed)
        } else {
            Err(Reject::Malformed)
        }
    };
    if b.len() < 20
        || b[4] != b'-'
        || b[7] != b'-'
        || b[10] != b'T'
        || b[13] != b':'
        || b[16] != b':'
        || !s.ends_with('Z')
    {
        return Err(Reject::Malformed);
    }
    let (y, mo, d) = (digits(0..4)?, digits(5..7)?, digits(8..10)?);
    let (h, mi) = (digits(11..13)?, digits(14..16)?);
    let seconds: f64 = s[17..s.len() - 1].parse().map_err(|_| Reject::Malformed)?;
    if !(1..=12).contains(&mo)
        || d == 0
        || d > 31
        || h > 23
        || mi > 59
        || !(0.0..61.0).contains(&seconds)
        || y < 1970
    {
        return Err(Reject::OutOfRange);
    }
    let days = days_from_civil(i64::from(y), mo, d);
    let tod =
        (u64::from(h) * 3600 + u64::from(mi) * 60) * 1_000_000_000 + (seconds * 1e9).round() as u64;
    Ok(days as u64 * NS_PER_DAY + tod)
}

fn finite(v: &Value, key: &str) -> Result<Option<f64>, Reject> {
    match v.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(x) => x
            .as_f64()
            .filter(|f| f.is_finite())
            .map(Some)
            .ok_or(Reject::Malformed),
    }
}

/// gpsd 3.22 writes its ATT reports with a doubled comma before `"time"` and none after it
/// (`"device":"…",,"time":"…""heading":…`): that one defect is repaired, nothing else.
pub fn repair_att(line: &str) -> std::borrow::Cow<'_, str> {
    if line.starts_with("{\"class\":\"ATT\"") && line.contains(",,\"time\"") {
        let fixed = line.replacen(",,\"time\"", ",\"time\"", 1);
        // The value of "time" ends at the next quote; a quote right after it needs a comma.
        if let Some(start) = fixed.find(",\"time\":\"") {
            let value = start + 9;
            if let Some(end) = fixed[value..].find('"') {
                let close = value + end + 1;
                if fixed[close..].starts_with('"') {
                    return format!("{},{}", &fixed[..close], &fixed[close..]).into();
                }
            }
        }
        return fixed.into();
    }
    line.into()
}

/// Parses one JSON line (after [`repair_att`]).
pub fn report(line: &str) -> Result<Report, Reject> {
    let line = repair_att(line);
    let v: Value = serde_json::from_str(&line).map_err(|_| Reject::Malformed)?;
    match v.get("class").and_then(Value::as_str) {
        Some("TPV") => {
            let mode = v.get("mode").and_then(Value::as_u64).unwrap_or(0);
            if mode < 2 {
                return Err(Reject::NoFix);
            }
            let t_ns = parse_iso(
                v.get("time")
                    .and_then(Value::as_str)
                    .ok_or(Reject::Malformed)?,
            )?;
            let (Some(lat), Some(lon)) = (finite(&v, "lat")?, finite(&v, "lon")?) else {
                return Err(Reject::Malformed);
            };
            if lat.abs() > 90.0 || lon.abs() > 180.0 {
                return Err(Reject::OutOfRange);
            }
            let height_m = finite(&v, "altHAE")?;
            if height_m.is_some_and(|h| h.abs() > bus_schema::validate::MAX_ABS_HEIGHT_M) {
                return Err(Reject::OutOfRange);
            }
            let sigma_m = match (finite(&v, "eph")?, finite(&v, "epx")?, finite(&v, "epy")?) {
                (_, Some(x), Some(y)) => Some((0.5 * (x * x + y * y)).sqrt()),
                (Some(h), _, _) => Some(h / 2f64.sqrt()),
                _ => None,
            };
            if sigma_m.is_some_and(|s| !(0.0..1e6).contains(&s)) {
                return Err(Reject::OutOfRange);
            }
            let velocity = match (finite(&v, "speed")?, finite(&v, "track")?) {
                (Some(speed), Some(track)) => {
                    if !(0.0..=MAX_SOG_KN * MPS_PER_KNOT).contains(&speed)
                        || !(0.0..=360.0).contains(&track)
                    {
                        return Err(Reject::OutOfRange);
                    }
                    Some((speed, track.rem_euclid(360.0).to_radians()))
                }
                _ => None,
            };
            Ok(Report::Tpv {
                t_ns,
                piece: Piece {
                    position_deg: Some((lat, lon)),
                    height_m,
                    sigma_m,
                    velocity,
                    true_heading: None,
                },
            })
        }
        Some("GST") => {
            let t_ns = parse_iso(
                v.get("time")
                    .and_then(Value::as_str)
                    .ok_or(Reject::Malformed)?,
            )?;
            let (Some(lat), Some(lon)) = (finite(&v, "lat")?, finite(&v, "lon")?) else {
                return Ok(Report::Other);
            };
            if !(0.0..1e6).contains(&lat) || !(0.0..1e6).contains(&lon) {
                return Err(Reject::OutOfRange);
            }
            Ok(Report::Tpv {
                t_ns,
                piece: Piece {
                    sigma_m: Some((0.5 * (lat * lat + lon * lon)).sqrt()),
                    ..Piece::default()
                },
            })
        }
        Some("ATT") => match finite(&v, "heading")? {
            Some(h) if (0.0..360.0).contains(&h) => Ok(Report::Att {
                heading_rad: h.to_radians(),
            }),
            Some(_) => Err(Reject::OutOfRange),
            None => Ok(Report::Other),
        },
        Some(_) => Ok(Report::Other),
        None => Err(Reject::Malformed),
    }
}

/// Feeds one JSON line to `assembler`, counted like an NMEA line.
pub fn feed(assembler: &mut Assembler, line: &str, now_utc_ns: u64) -> Option<AidingSample> {
    match report(line) {
        Ok(Report::Tpv { t_ns, piece }) => {
            assembler.timed_input(Time::Full(t_ns), piece, now_utc_ns)
        }
        Ok(Report::Att { heading_rad }) => assembler.heading_input(heading_rad),
        Ok(Report::Other) => {
            assembler.ignore_input();
            None
        }
        Err(r) => {
            assembler.reject_input(r);
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aiding::Config;

    #[test]
    fn tpv_and_att_make_an_epoch() {
        let mut a = Assembler::new(Config::default());
        assert!(feed(&mut a, r#"{"class":"VERSION","release":"3.22"}"#, 0).is_none());
        assert!(feed(&mut a, r#"{"class":"ATT","heading":10.5}"#, 0).is_none());
        let tpv = r#"{"class":"TPV","mode":2,"time":"2026-03-20T00:00:01.500Z","lat":-60.0,"lon":30.0,"eph":1.4142135623730951}"#;
        assert!(feed(&mut a, tpv, 0).is_none());
        assert!(feed(&mut a, r#"{"class":"TPV","mode":1}"#, 0).is_none());
        assert!(feed(&mut a, "not json", 0).is_none());
        let s = a.flush().unwrap();
        assert!((s.ref_heading_rad.to_degrees() - 10.5).abs() < 1e-9);
        assert!((s.position_sigma_m - 1.0).abs() < 1e-9);
        let c = a.counters();
        assert_eq!(
            (c.lines, c.accepted, c.ignored, c.rejected_total()),
            (5, 2, 1, 2)
        );
        assert_eq!(parse_iso("2026-13-20T00:00:01Z"), Err(Reject::OutOfRange));
        // gpsd 3.22's ATT as it writes it.
        let att = r#"{"class":"ATT","device":"udp://127.0.0.1:1",,"time":"2026-03-20T00:00:00.000Z""heading":29.958,"dip":10.000}"#;
        assert_eq!(
            report(att),
            Ok(Report::Att {
                heading_rad: 29.958_f64.to_radians()
            })
        );
    }
}
