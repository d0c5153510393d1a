//! Payloads → sentences, each in a fixed [`Line`] (no allocation).
//!
//! Heading out ([`Heading`]): HDT, THS, ROT from the attitude, and iXblue's proprietary PHTRO.
//! Validity is never hidden ([`Status`]): HDT carries a heading only when THS says A or S.
//!
//! | attitude | THS | HDT | ROT |
//! |---|---|---|---|
//! | none fresh (no service, ESG stale), heading unavailable, not VALID | `V` | empty | `V` |
//! | `HEADING_DEGRADED` or `AIDING_STALE` | `E` | empty | `V` |
//! | VALID from `SIMULATED` samples | `S` | heading | `A` if the rate is valid |
//! | VALID | `A` | heading | `A` if the rate is valid |
//!
//! PHTRO (iXblue): `$PHTRO,p.pp,M|P,r.rr,B|T`: pitch with `M` bow up / `P` bow down, roll with
//! `B` port down / `T` port up (Reson SeaBat 8160 manual, iXblue interface table; SMC IMU-007
//! user guide §4.2.21 agrees). The attitude's θ > 0 is bow up (`M`), γ > 0 starboard down,
//! i.e. port up (`T`). Empty fields when no fresh attitude exists.
//!
//! Aiding out ([`aiding_sentences`], for `ssgc-sim --aiding-to`): GGA, RMC, VTG, ZDA, GST and
//! HDT (reference heading) or HDG (coarse heading), with 6 decimals of arc-minute
//! (≤ 0.93 mm of latitude), ms of time, mm of height, 5 decimals of degree of heading
//! (≤ 0.0003′), 3 decimals of knot and degree of velocity.

use core::fmt::Write;

use bus_schema::{AidingSample, AttitudeSolution};

use crate::parse::{civil_from_days, MPS_PER_KNOT, NS_PER_DAY};
use crate::sentence::Line;

/// THS mode indicator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// A: autonomous (VALID).
    Valid,
    /// S: VALID, from simulated samples.
    Simulated,
    /// E: estimated (degraded heading, or aiding lost).
    Estimated,
    /// V: not valid.
    Invalid,
}

impl Status {
    /// The status of `a` (None: no fresh attitude).
    pub fn of(a: Option<&AttitudeSolution>) -> Status {
        let Some(a) = a else { return Status::Invalid };
        let unusable = AttitudeSolution::ESG_STALE | AttitudeSolution::HEADING_UNAVAILABLE;
        if a.flags & unusable != 0 || !a.heading_rad.is_finite() {
            Status::Invalid
        } else if a.has(AttitudeSolution::HEADING_DEGRADED)
            || (a.has(AttitudeSolution::VALID) && a.has(AttitudeSolution::AIDING_STALE))
        {
            Status::Estimated
        } else if !a.has(AttitudeSolution::VALID) {
            Status::Invalid
        } else if a.has(AttitudeSolution::SIMULATED) {
            Status::Simulated
        } else {
            Status::Valid
        }
    }

    /// The THS letter.
    pub fn letter(self) -> char {
        match self {
            Status::Valid => 'A',
            Status::Simulated => 'S',
            Status::Estimated => 'E',
            Status::Invalid => 'V',
        }
    }

    /// A heading that HDT may carry.
    pub fn usable(self) -> bool {
        matches!(self, Status::Valid | Status::Simulated)
    }
}

/// The heading sentences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sentence {
    /// `$--HDT`.
    Hdt,
    /// `$--THS`.
    Ths,
    /// `$--ROT`.
    Rot,
    /// `$PHTRO`.
    Phtro,
}

impl Sentence {
    /// The sentence of a lower-case name (`hdt`).
    pub fn from_name(name: &str) -> Option<Sentence> {
        match name.trim().to_ascii_lowercase().as_str() {
            "hdt" => Some(Sentence::Hdt),
            "ths" => Some(Sentence::Ths),
            "rot" => Some(Sentence::Rot),
            "phtro" => Some(Sentence::Phtro),
            _ => None,
        }
    }
}

/// Writes the heading sentences with one talker and heading resolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heading {
    /// Talker (`HE`; `IN` for gpsd 3.22).
    pub talker: [u8; 2],
    /// Decimals of the heading, degrees (0–6).
    pub decimals: usize,
}

impl Heading {
    /// `sentence` for `a` (None: no fresh attitude).
    pub fn write(&self, sentence: Sentence, a: Option<&AttitudeSolution>) -> Line {
        let status = Status::of(a);
        let d = self.decimals.min(6);
        let mut line;
        // A field never overflows: the widest sentence is checked in the tests.
        let _ = match sentence {
            Sentence::Hdt => {
                line = Line::start(&self.talker, "HDT");
                match a.filter(|_| status.usable()) {
                    Some(a) => write!(line, ",{:.d$},T", heading_deg(a.heading_rad, d)),
                    None => write!(line, ",,T"),
                }
            }
            Sentence::Ths => {
                line = Line::start(&self.talker, "THS");
                match a.filter(|a| a.heading_rad.is_finite() && status != Status::Invalid) {
                    Some(a) => write!(
                        line,
                        ",{:.d$},{}",
                        heading_deg(a.heading_rad, d),
                        status.letter()
                    ),
                    None => write!(line, ",,V"),
                }
            }
            Sentence::Rot => {
                line = Line::start(&self.talker, "ROT");
                match a.filter(|a| a.has(AttitudeSolution::HEADING_RATE_VALID)) {
                    Some(a) => {
                        let rate =
                            (a.heading_rate_rad_s.to_degrees() * 60.0).clamp(-9999.0, 9999.0);
                        let letter = if status.usable() { 'A' } else { 'V' };
                        write!(line, ",{rate:.2},{letter}")
                    }
                    None => write!(line, ",,V"),
                }
            }
            Sentence::Phtro => {
                line = Line::start(b"P", "HTRO");
                let fresh = a.filter(|a| !a.has(AttitudeSolution::ESG_STALE));
                match fresh {
                    Some(a) => {
                        let pitch = a.pitch_rad.to_degrees();
                        let roll = a.roll_rad.to_degrees();
                        let p = if pitch >= 0.0 { 'M' } else { 'P' };
                        let r = if roll >= 0.0 { 'T' } else { 'B' };
                        write!(line, ",{:.2},{p},{:.2},{r}", pitch.abs(), roll.abs())
                    }
                    None => write!(line, ",,,,"),
                }
            }
        };
        line
    }

    /// The longest `sentence` can be, characters (CR LF included).
    pub fn max_len(&self, sentence: Sentence) -> usize {
        let widest = AttitudeSolution {
            heading_rad: 359.999_999_f64.to_radians(),
            heading_rate_rad_s: -(9999.0_f64 / 60.0).to_radians(),
            pitch_rad: -89.99_f64.to_radians(),
            roll_rad: -179.99_f64.to_radians(),
            flags: AttitudeSolution::VALID | AttitudeSolution::HEADING_RATE_VALID,
            ..AttitudeSolution::default()
        };
        let mut line = self.write(sentence, Some(&widest));
        line.finish().map_or(crate::sentence::MAX_LEN, <[u8]>::len)
    }
}

/// Degrees rounded to `d` decimals, never printed as 360.
fn heading_deg(rad: f64, d: usize) -> f64 {
    let deg = rad.to_degrees();
    let scale = 10f64.powi(d as i32);
    if (deg * scale).round() >= 360.0 * scale {
        0.0
    } else {
        deg
    }
}

/// `hhmmss.sss` of a UTC time and its (day, month, year).
fn utc_fields(t_ns: u64) -> ((u64, u64, f64), (u32, u32, i64)) {
    let days = t_ns / NS_PER_DAY;
    let tod_ms = ((t_ns % NS_PER_DAY) + 500_000) / 1_000_000;
    let (days, tod_ms) = if tod_ms >= 86_400_000 {
        (days + 1, tod_ms - 86_400_000)
    } else {
        (days, tod_ms)
    };
    let (y, m, d) = civil_from_days(days as i64);
    let s = tod_ms / 1000;
    let time = (
        s / 3600,
        (s / 60) % 60,
        (s % 60) as f64 + (tod_ms % 1000) as f64 * 1e-3,
    );
    (time, (d, m, y))
}

/// Degrees → (whole degrees, minutes to 6 decimals, hemisphere letter).
fn ddmm(value_deg: f64, positive: char, negative: char) -> (u64, f64, char) {
    let letter = if value_deg >= 0.0 { positive } else { negative };
    let micro_minutes = (value_deg.abs() * 60e6).round() as u64;
    (
        micro_minutes / 60_000_000,
        (micro_minutes % 60_000_000) as f64 * 1e-6,
        letter,
    )
}

/// The sentences of one aiding sample: ZDA, RMC, GGA, VTG, GST (+ HDT or HDG), talkers
/// GN (position, time), GP (HDT, as gpsd reads it), HC (HDG).
pub fn aiding_sentences(s: &AidingSample) -> Vec<Line> {
    let ((hh, mm, ss), (day, month, year)) = utc_fields(s.t_ns);
    let time = format!("{hh:02}{mm:02}{ss:06.3}");
    let mut out = Vec::with_capacity(6);
    // ZDA first: a receiver's GGA before any date is not used.
    let mut zda = Line::start(b"GN", "ZDA");
    let _ = write!(zda, ",{time},{day:02},{month:02},{year:04},00,00");
    out.push(zda);
    if s.has(AidingSample::POSITION_VALID) {
        let (lat_d, lat_m, ns) = ddmm(s.lat_rad.to_degrees(), 'N', 'S');
        let (lon_d, lon_m, ew) = ddmm(s.lon_rad.to_degrees(), 'E', 'W');
        let lat = format!("{lat_d:02}{lat_m:09.6},{ns}");
        let lon = format!("{lon_d:03}{lon_m:09.6},{ew}");
        let (sog, cog) = if s.has(AidingSample::VELOCITY_VALID) {
            let (n, e) = (s.velocity_north_mps, s.velocity_east_mps);
            let cog = bus_schema::wrap_two_pi(e.atan2(n)).to_degrees();
            (
                format!("{:.3}", n.hypot(e) / MPS_PER_KNOT),
                format!("{:.3}", cog.min(359.999)),
            )
        } else {
            (String::new(), String::new())
        };
        let mut rmc = Line::start(b"GN", "RMC");
        let _ = write!(
            rmc,
            ",{time},A,{lat},{lon},{sog},{cog},{day:02}{month:02}{:02},,,A",
            year % 100
        );
        out.push(rmc);
        let mut gga = Line::start(b"GN", "GGA");
        let _ = write!(
            gga,
            ",{time},{lat},{lon},1,12,1.0,{:.3},M,0.0,M,,",
            s.height_m
        );
        out.push(gga);
        if s.has(AidingSample::VELOCITY_VALID) {
            let kmh = s.velocity_north_mps.hypot(s.velocity_east_mps) * 3.6;
            let mut vtg = Line::start(b"GN", "VTG");
            let _ = write!(vtg, ",{cog},T,,M,{sog},N,{kmh:.3},K,A");
            out.push(vtg);
        }
        let sigma = s.position_sigma_m;
        let mut gst = Line::start(b"GN", "GST");
        let _ = write!(
            gst,
            ",{time},,{sigma:.3},{sigma:.3},0.0,{sigma:.3},{sigma:.3},{sigma:.3}"
        );
        out.push(gst);
    }
    let heading = heading_deg(s.ref_heading_rad, 5);
    if s.has(AidingSample::REF_HEADING_VALID) {
        let mut hdt = Line::start(b"GP", "HDT");
        let _ = write!(hdt, ",{heading:.5},T");
        out.push(hdt);
    } else if s.has(AidingSample::COARSE_HEADING_VALID) {
        let mut hdg = Line::start(b"HC", "HDG");
        let _ = write!(hdg, ",{heading:.5},0.0,E,0.0,E");
        out.push(hdg);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aiding::{Assembler, Config, Role};
    use crate::sentence::frame;

    fn text(mut line: Line) -> String {
        String::from_utf8(line.finish().unwrap().to_vec()).unwrap()
    }

    fn attitude(flags: u32) -> AttitudeSolution {
        AttitudeSolution {
            heading_rad: 123.4567_f64.to_radians(),
            heading_rate_rad_s: (-30.0_f64 / 60.0).to_radians(),
            pitch_rad: 1.5_f64.to_radians(),
            roll_rad: -2.25_f64.to_radians(),
            flags,
            ..AttitudeSolution::default()
        }
    }

    #[test]
    fn validity_is_never_hidden() {
        let h = Heading {
            talker: *b"HE",
            decimals: 3,
        };
        let ok = attitude(AttitudeSolution::VALID | AttitudeSolution::HEADING_RATE_VALID);
        assert!(text(h.write(Sentence::Hdt, Some(&ok))).starts_with("$HEHDT,123.457,T*"));
        assert!(text(h.write(Sentence::Ths, Some(&ok))).starts_with("$HETHS,123.457,A*"));
        assert!(text(h.write(Sentence::Rot, Some(&ok))).starts_with("$HEROT,-30.00,A*"));
        assert!(text(h.write(Sentence::Phtro, Some(&ok))).starts_with("$PHTRO,1.50,M,2.25,B*"));
        let sim = attitude(AttitudeSolution::VALID | AttitudeSolution::SIMULATED);
        assert!(text(h.write(Sentence::Ths, Some(&sim))).starts_with("$HETHS,123.457,S*"));
        assert!(text(h.write(Sentence::Rot, Some(&sim))).starts_with("$HEROT,,V*"));
        let degraded = attitude(AttitudeSolution::HEADING_DEGRADED);
        assert!(text(h.write(Sentence::Hdt, Some(&degraded))).starts_with("$HEHDT,,T*"));
        assert!(text(h.write(Sentence::Ths, Some(&degraded))).starts_with("$HETHS,123.457,E*"));
        let stale = attitude(AttitudeSolution::ESG_STALE);
        assert!(text(h.write(Sentence::Ths, Some(&stale))).starts_with("$HETHS,,V*"));
        assert!(text(h.write(Sentence::Phtro, Some(&stale))).starts_with("$PHTRO,,,,*"));
        for s in [Sentence::Hdt, Sentence::Ths, Sentence::Rot, Sentence::Phtro] {
            let none = text(h.write(s, None));
            assert!(frame(none.as_bytes()).is_ok(), "{none}");
            assert!(!none
                .chars()
                .any(|c| c.is_ascii_digit() && !none.contains('*')));
            assert!(h.max_len(s) <= 82);
        }
        assert!(text(h.write(Sentence::Hdt, None)).starts_with("$HEHDT,,T*"));
        let north = AttitudeSolution {
            heading_rad: 359.9999_f64.to_radians(),
            ..ok
        };
        assert!(text(h.write(Sentence::Hdt, Some(&north))).starts_with("$HEHDT,0.000,T*"));
    }

    #[test]
    fn aiding_sentences_round_trip_through_the_parser() {
        let s = AidingSample {
            t_ns: 20_532 * NS_PER_DAY + 3_723_456_000_000,
            lat_rad: (-33.123_456_789_f64).to_radians(),
            lon_rad: (-179.987_654_321_f64).to_radians(),
            height_m: -12.345,
            position_sigma_m: 3.0,
            velocity_north_mps: -2.0,
            velocity_east_mps: 1.5,
            ref_heading_rad: 1.234_567,
            ref_heading_sigma_rad: 1e-3,
            flags: AidingSample::POSITION_VALID
                | AidingSample::VELOCITY_VALID
                | AidingSample::REF_HEADING_VALID,
            ..AidingSample::default()
        };
        let mut a = Assembler::new(Config {
            role: Role::Reference,
            ..Config::default()
        });
        for mut line in aiding_sentences(&s) {
            let bytes = line.finish().expect("within 82 characters").to_vec();
            assert!(
                a.line(&bytes, 0).is_none(),
                "{}",
                String::from_utf8_lossy(&bytes)
            );
        }
        let back = a.flush().unwrap();
        assert_eq!(a.counters().accepted, 6, "{}", a.counters().summary());
        assert_eq!(back.t_ns, s.t_ns);
        let metres = 6.371e6;
        assert!((back.lat_rad - s.lat_rad).abs() * metres < 1e-3);
        assert!((back.lon_rad - s.lon_rad).abs() * metres < 1e-3);
        assert!((back.height_m - s.height_m).abs() < 1e-9);
        assert!((back.position_sigma_m - 3.0).abs() < 1e-9);
        assert!((back.velocity_north_mps - s.velocity_north_mps).abs() < 1e-3);
        assert!((back.velocity_east_mps - s.velocity_east_mps).abs() < 1e-3);
        assert!((back.ref_heading_rad - s.ref_heading_rad).abs() < 1e-7);
        assert!(back.has(AidingSample::REF_HEADING_VALID));
    }
}
