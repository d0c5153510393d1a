//! Received sentences → typed values, with range checks: GGA, RMC, VTG, ZDA, GST (position,
//! time, velocity, σ) and HDT, THS, HDG (headings). Anything else is [`Parsed::Ignored`].
//!
//! ```
//! use ssgc_nmea::parse::{parse, Parsed, Reject};
//!
//! let rmc = b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A";
//! let Ok(Parsed::Rmc(r)) = parse(rmc) else { panic!() };
//! assert_eq!(r.date_days, 8847); // 1994-03-23
//! assert!((r.fix.lat_deg - 48.1173).abs() < 1e-9);
//! assert_eq!(parse(b"$GPRMC,123519,V,,,,,,,230394,,*33").unwrap_err(), Reject::NoFix);
//! ```

use crate::sentence::{frame, FrameError};

/// Nanoseconds per second.
pub const NS_PER_S: u64 = 1_000_000_000;
/// Nanoseconds per day.
pub const NS_PER_DAY: u64 = 86_400 * NS_PER_S;
/// Metres per second per knot.
pub const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;
/// Largest accepted speed over ground, knots.
pub const MAX_SOG_KN: f64 = 1000.0;

/// Why a line was rejected (the index is that of [`Reject::ALL`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reject {
    /// `*hh` does not match.
    BadChecksum,
    /// Not a sentence, or a field that does not parse.
    Malformed,
    /// More than 82 characters.
    Overlong,
    /// RMC status V, GGA quality 0, THS mode V, gpsd mode < 2.
    NoFix,
    /// A field outside its range (latitude, minutes, heading, time of day, date, speed …).
    OutOfRange,
    /// A time not after the last published one.
    TimeBackwards,
    /// A time of day before any RMC or ZDA gave the date.
    DateUnknown,
    /// A fix older than `--max-age-s`.
    TooOld,
}

impl Reject {
    /// Number of reasons.
    pub const COUNT: usize = 8;
    /// All reasons in index order.
    pub const ALL: [Reject; Self::COUNT] = [
        Reject::BadChecksum,
        Reject::Malformed,
        Reject::Overlong,
        Reject::NoFix,
        Reject::OutOfRange,
        Reject::TimeBackwards,
        Reject::DateUnknown,
        Reject::TooOld,
    ];

    /// Snake-case name for the status line.
    pub fn name(self) -> &'static str {
        match self {
            Reject::BadChecksum => "bad_checksum",
            Reject::Malformed => "malformed",
            Reject::Overlong => "overlong",
            Reject::NoFix => "no_fix",
            Reject::OutOfRange => "out_of_range",
            Reject::TimeBackwards => "time_backwards",
            Reject::DateUnknown => "date_unknown",
            Reject::TooOld => "too_old",
        }
    }

    /// Index into a counter array.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl From<FrameError> for Reject {
    fn from(e: FrameError) -> Self {
        match e {
            FrameError::Overlong => Reject::Overlong,
            FrameError::Malformed => Reject::Malformed,
            FrameError::BadChecksum => Reject::BadChecksum,
        }
    }
}

/// A position fix at a time of day.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// UTC time of day, ns.
    pub tod_ns: u64,
    /// Latitude, degrees, north positive.
    pub lat_deg: f64,
    /// Longitude, degrees, east positive.
    pub lon_deg: f64,
}

/// GGA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gga {
    /// Time and position.
    pub fix: Fix,
    /// Height above the ellipsoid (altitude above MSL + geoid separation), m, if given.
    pub height_m: Option<f64>,
}

/// RMC (status A only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rmc {
    /// Time and position.
    pub fix: Fix,
    /// Date, days since 1970-01-01.
    pub date_days: u64,
    /// Speed over ground (m/s) and course over ground (rad), if given.
    pub velocity: Option<(f64, f64)>,
}

/// One received sentence, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parsed {
    /// GGA with quality > 0.
    Gga(Gga),
    /// RMC with status A.
    Rmc(Rmc),
    /// VTG: speed over ground (m/s) and true course (rad).
    Vtg {
        /// m/s.
        sog_mps: f64,
        /// rad, [0, 2π).
        cog_rad: f64,
    },
    /// ZDA: time of day and date.
    Zda {
        /// UTC time of day, ns.
        tod_ns: u64,
        /// Days since 1970-01-01.
        date_days: u64,
    },
    /// GST: σ of latitude and longitude, m.
    Gst {
        /// UTC time of day, ns.
        tod_ns: u64,
        /// Horizontal σ per axis, m (root mean square of the two).
        sigma_m: f64,
    },
    /// HDT or THS (mode A, E, M or S): true heading, rad.
    TrueHeading(f64),
    /// HDG: magnetic sensor heading with deviation and variation applied (east positive), rad.
    MagneticHeading(f64),
    /// A well-formed sentence this bridge does not use.
    Ignored,
}

/// Days since 1970-01-01 of a civil date (proleptic Gregorian).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (i64::from(m) + 9) % 12;
    let doy = (153 * mp + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The civil date (y, m, d) of days since 1970-01-01.
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

fn days_checked(y: i64, m: u32, d: u32) -> Result<u64, Reject> {
    if !(1970..=2200).contains(&y) || !(1..=12).contains(&m) || d == 0 {
        return Err(Reject::OutOfRange);
    }
    let days = days_from_civil(y, m, d);
    if civil_from_days(days) != (y, m, d) {
        return Err(Reject::OutOfRange); // 31 February
    }
    Ok(days as u64)
}

/// A plain decimal number: digits, at most one `.`, an optional leading `-`.
fn number(s: &str) -> Result<f64, Reject> {
    let digits = s.strip_prefix('-').unwrap_or(s);
    if digits.is_empty()
        || digits.len() > 20
        || !digits.bytes().all(|b| b.is_ascii_digit() || b == b'.')
        || digits.bytes().filter(|b| *b == b'.').count() > 1
        || digits == "."
    {
        return Err(Reject::Malformed);
    }
    s.parse().map_err(|_| Reject::Malformed)
}

fn optional(s: &str) -> Result<Option<f64>, Reject> {
    if s.is_empty() {
        Ok(None)
    } else {
        number(s).map(Some)
    }
}

/// `hhmmss[.sss]` → ns of the day.
fn time_of_day(s: &str) -> Result<u64, Reject> {
    let b = s.as_bytes();
    if b.len() < 6 || !b[..6].iter().all(u8::is_ascii_digit) {
        return Err(Reject::Malformed);
    }
    let two = |i: usize| u64::from(b[i] - b'0') * 10 + u64::from(b[i + 1] - b'0');
    let (h, m) = (two(0), two(2));
    let seconds = number(&s[4..])?;
    if h > 23 || m > 59 || !(0.0..60.0).contains(&seconds) {
        return Err(Reject::OutOfRange);
    }
    Ok((h * 3600 + m * 60) * NS_PER_S + (seconds * 1e9).round() as u64)
}

/// `ddmm.mmm`/`dddmm.mmm` and its hemisphere letter → degrees.
fn angle(value: &str, hemisphere: &str, degree_digits: usize, limit: f64) -> Result<f64, Reject> {
    let (positive, negative) = if degree_digits == 2 {
        ("N", "S")
    } else {
        ("E", "W")
    };
    let sign = match hemisphere {
        h if h == positive => 1.0,
        h if h == negative => -1.0,
        _ => return Err(Reject::Malformed),
    };
    let b = value.as_bytes();
    if b.len() < degree_digits + 2
        || !b[..degree_digits + 2].iter().all(u8::is_ascii_digit)
        || value.starts_with('-')
    {
        return Err(Reject::Malformed);
    }
    let degrees = number(&value[..degree_digits])?;
    let minutes = number(&value[degree_digits..])?;
    let result = degrees + minutes / 60.0;
    if minutes >= 60.0 || result > limit {
        return Err(Reject::OutOfRange);
    }
    Ok(sign * result)
}

fn heading_deg(s: &str) -> Result<f64, Reject> {
    let h = number(s)?;
    if (0.0..360.0).contains(&h) {
        Ok(h)
    } else {
        Err(Reject::OutOfRange)
    }
}

fn wrap_deg(d: f64) -> f64 {
    let w = d.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}

fn velocity(sog_kn: &str, cog_deg: &str) -> Result<Option<(f64, f64)>, Reject> {
    let (Some(sog), cog) = (optional(sog_kn)?, optional(cog_deg)?) else {
        return Ok(None);
    };
    if !(0.0..=MAX_SOG_KN).contains(&sog) {
        return Err(Reject::OutOfRange);
    }
    let cog = match cog {
        Some(c) if (0.0..=360.0).contains(&c) => wrap_deg(c),
        Some(_) => return Err(Reject::OutOfRange),
        None if sog == 0.0 => 0.0,
        None => return Ok(None),
    };
    Ok(Some((sog * MPS_PER_KNOT, cog.to_radians())))
}

/// Parses and checks one line.
pub fn parse(line: &[u8]) -> Result<Parsed, Reject> {
    let f = frame(line)?;
    if f.talker[0] == b'P' {
        return Ok(Parsed::Ignored);
    }
    let mut fields = [""; 16];
    let mut n = 0;
    for field in f.fields.split(',') {
        if n == fields.len() {
            return Err(Reject::Malformed);
        }
        fields[n] = field;
        n += 1;
    }
    let fields = &fields[..n];
    let need = |count: usize| {
        if fields.len() >= count {
            Ok(())
        } else {
            Err(Reject::Malformed)
        }
    };
    match &f.kind {
        b"GGA" => {
            need(11)?;
            let tod_ns = time_of_day(fields[0])?;
            let quality = number(fields[5])?;
            if quality == 0.0 {
                return Err(Reject::NoFix);
            }
            let lat_deg = angle(fields[1], fields[2], 2, 90.0)?;
            let lon_deg = angle(fields[3], fields[4], 3, 180.0)?;
            let altitude = optional(fields[8])?;
            let separation = if fields.len() > 10 {
                optional(fields[10])?
            } else {
                None
            };
            let height_m = altitude.map(|a| a + separation.unwrap_or(0.0));
            if height_m.is_some_and(|h| h.abs() > bus_schema::validate::MAX_ABS_HEIGHT_M) {
                return Err(Reject::OutOfRange);
            }
            Ok(Parsed::Gga(Gga {
                fix: Fix {
                    tod_ns,
                    lat_deg,
                    lon_deg,
                },
                height_m,
            }))
        }
        b"RMC" => {
            need(9)?;
            let tod_ns = time_of_day(fields[0])?;
            match fields[1] {
                "A" => {}
                "V" => return Err(Reject::NoFix),
                _ => return Err(Reject::Malformed),
            }
            if fields.len() > 11 && matches!(fields[11], "N" | "V") {
                return Err(Reject::NoFix); // FAA mode: not valid
            }
            let lat_deg = angle(fields[2], fields[3], 2, 90.0)?;
            let lon_deg = angle(fields[4], fields[5], 3, 180.0)?;
            let velocity = velocity(fields[6], fields[7])?;
            let date_days = date_ddmmyy(fields[8])?;
            Ok(Parsed::Rmc(Rmc {
                fix: Fix {
                    tod_ns,
                    lat_deg,
                    lon_deg,
                },
                date_days,
                velocity,
            }))
        }
        b"VTG" => {
            need(7)?;
            if fields.len() > 8 && matches!(fields[8], "N" | "V") {
                return Err(Reject::NoFix);
            }
            match velocity(fields[4], fields[0])? {
                Some((sog_mps, cog_rad)) => Ok(Parsed::Vtg { sog_mps, cog_rad }),
                None => Err(Reject::NoFix),
            }
        }
        b"ZDA" => {
            need(4)?;
            let tod_ns = time_of_day(fields[0])?;
            let d = number(fields[1])?;
            let m = number(fields[2])?;
            let y = number(fields[3])?;
            if d.fract() != 0.0 || m.fract() != 0.0 || y.fract() != 0.0 || y < 0.0 {
                return Err(Reject::Malformed);
            }
            let date_days = days_checked(y as i64, m as u32, d as u32)?;
            Ok(Parsed::Zda { tod_ns, date_days })
        }
        b"GST" => {
            need(8)?;
            let tod_ns = time_of_day(fields[0])?;
            let (Some(lat), Some(lon)) = (optional(fields[5])?, optional(fields[6])?) else {
                return Ok(Parsed::Ignored);
            };
            if !(0.0..1e6).contains(&lat) || !(0.0..1e6).contains(&lon) {
                return Err(Reject::OutOfRange);
            }
            let sigma_m = (0.5 * (lat * lat + lon * lon)).sqrt();
            Ok(Parsed::Gst { tod_ns, sigma_m })
        }
        b"HDT" => {
            need(2)?;
            if fields[1] != "T" {
                return Err(Reject::Malformed);
            }
            if fields[0].is_empty() {
                return Err(Reject::NoFix);
            }
            Ok(Parsed::TrueHeading(heading_deg(fields[0])?.to_radians()))
        }
        b"THS" => {
            need(2)?;
            match fields[1] {
                "A" | "E" | "M" | "S" => {}
                "V" => return Err(Reject::NoFix),
                _ => return Err(Reject::Malformed),
            }
            if fields[0].is_empty() {
                return Err(Reject::NoFix);
            }
            Ok(Parsed::TrueHeading(heading_deg(fields[0])?.to_radians()))
        }
        b"HDG" => {
            need(5)?;
            if fields[0].is_empty() {
                return Err(Reject::NoFix);
            }
            let magnetic = heading_deg(fields[0])?;
            let signed = |value: &str, side: &str| -> Result<f64, Reject> {
                let v = match optional(value)? {
                    None => return Ok(0.0),
                    Some(v) if (0.0..=180.0).contains(&v) => v,
                    Some(_) => return Err(Reject::OutOfRange),
                };
                match side {
                    "E" => Ok(v),
                    "W" => Ok(-v),
                    _ => Err(Reject::Malformed),
                }
            };
            let deviation = signed(fields[1], fields[2])?;
            let variation = signed(fields[3], fields[4])?;
            let t = wrap_deg(magnetic + deviation + variation);
            Ok(Parsed::MagneticHeading(t.to_radians()))
        }
        _ => Ok(Parsed::Ignored),
    }
}

fn date_ddmmyy(s: &str) -> Result<u64, Reject> {
    let b = s.as_bytes();
    if b.len() != 6 || !b.iter().all(u8::is_ascii_digit) {
        return Err(Reject::Malformed);
    }
    let two = |i: usize| u32::from(b[i] - b'0') * 10 + u32::from(b[i + 1] - b'0');
    let yy = two(4);
    // Two-digit years: 80–99 are 1980–1999, 00–79 are 2000–2079.
    let year = if yy >= 80 { 1900 + yy } else { 2000 + yy };
    days_checked(i64::from(year), two(2), two(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sentence::Line;
    use core::fmt::Write;

    fn sentence(talker: &[u8], kind: &str, fields: &str) -> Vec<u8> {
        let mut l = Line::start(talker, kind);
        write!(l, ",{fields}").unwrap();
        l.finish().unwrap().to_vec()
    }

    #[test]
    fn dates_round_trip() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2026, 3, 20), 20_532);
        for z in [0, 10_000, 20_532, 60_000] {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
        }
        assert_eq!(date_ddmmyy("310226"), Err(Reject::OutOfRange));
        assert_eq!(
            date_ddmmyy("290224"),
            Ok(days_from_civil(2024, 2, 29) as u64)
        );
    }

    #[test]
    fn each_sentence_parses_and_rejects() {
        let gga = sentence(
            b"GN",
            "GGA",
            "000001.00,6000.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,",
        );
        let Parsed::Gga(g) = parse(&gga).unwrap() else {
            panic!()
        };
        assert_eq!(g.fix.tod_ns, NS_PER_S);
        assert_eq!(g.height_m, Some(30.0));
        let q0 = sentence(
            b"GN",
            "GGA",
            "000001.00,6000.0000,N,03000.0000,E,0,10,0.8,10.0,M,20.0,M,,",
        );
        assert_eq!(parse(&q0), Err(Reject::NoFix));
        let lat = sentence(
            b"GN",
            "GGA",
            "000001.00,9100.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,",
        );
        assert_eq!(parse(&lat), Err(Reject::OutOfRange));
        let minutes = sentence(
            b"GN",
            "GGA",
            "000001.00,6060.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,",
        );
        assert_eq!(parse(&minutes), Err(Reject::OutOfRange));
        let hour = sentence(
            b"GN",
            "GGA",
            "240001.00,6000.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,",
        );
        assert_eq!(parse(&hour), Err(Reject::OutOfRange));

        let vtg = sentence(b"GP", "VTG", "090.0,T,,M,10.0,N,18.5,K,A");
        let Parsed::Vtg { sog_mps, cog_rad } = parse(&vtg).unwrap() else {
            panic!()
        };
        assert!((sog_mps - 10.0 * MPS_PER_KNOT).abs() < 1e-12);
        assert!((cog_rad - core::f64::consts::FRAC_PI_2).abs() < 1e-12);

        let zda = sentence(b"GP", "ZDA", "000001.00,20,03,2026,00,00");
        assert_eq!(
            parse(&zda),
            Ok(Parsed::Zda {
                tod_ns: NS_PER_S,
                date_days: 20_532
            })
        );
        let hdt = sentence(b"GP", "HDT", "359.9,T");
        assert!(
            matches!(parse(&hdt), Ok(Parsed::TrueHeading(h)) if (h.to_degrees() - 359.9).abs() < 1e-9)
        );
        assert_eq!(
            parse(&sentence(b"GP", "HDT", "360.0,T")),
            Err(Reject::OutOfRange)
        );
        assert_eq!(parse(&sentence(b"GP", "HDT", ",T")), Err(Reject::NoFix));
        assert_eq!(parse(&sentence(b"HE", "THS", "10.0,V")), Err(Reject::NoFix));
        let hdg = sentence(b"HC", "HDG", "350.0,2.0,E,12.0,E");
        assert!(
            matches!(parse(&hdg), Ok(Parsed::MagneticHeading(h)) if (h.to_degrees() - 4.0).abs() < 1e-9)
        );
        let hdg = sentence(b"HC", "HDG", "10.0,,,12.0,W");
        assert!(
            matches!(parse(&hdg), Ok(Parsed::MagneticHeading(h)) if (h.to_degrees() - 358.0).abs() < 1e-9)
        );
        assert_eq!(
            parse(&sentence(b"GP", "GSV", "1,1,00")),
            Ok(Parsed::Ignored)
        );
        assert_eq!(
            parse(&sentence(b"GP", "GGA", "1,2")),
            Err(Reject::Malformed)
        );
        assert_eq!(
            parse(&sentence(b"GP", "HDT", "1e3,T")),
            Err(Reject::Malformed)
        );
    }
}
