//! Checked sentences (or gpsd reports) → `AidingSample`s, one per epoch (the sentences of one
//! UTC time), with every input line counted once: accepted, ignored, or rejected by reason.
//!
//! - The time of validity is the sentence's UTC time of day on the date of the last RMC or ZDA
//!   (a time of day before any date is `date_unknown`; within 12 h of midnight the day rolls).
//! - An epoch is published when a sentence of a later time arrives, or by [`Assembler::flush`]
//!   (the caller's idle timer, end of input); times not after the last published one are
//!   `time_backwards`, fixes older than `max_age` (against the UTC clock) `too_old`.
//! - Position from GGA (with height) or RMC; σ from GST of the epoch, else the configured one;
//!   velocity from RMC or VTG; headings (HDT/THS true, HDG magnetic + deviation + variation)
//!   attach to the open epoch or the next one.
//! - Every sample passes `AidingSample::validate` before it is returned.
//!
//! ```
//! use ssgc_nmea::aiding::{Assembler, Config};
//!
//! let mut a = Assembler::new(Config::default());
//! let lines: [&[u8]; 3] = [
//!     b"$GPRMC,000001.00,A,6000.0000,N,03000.0000,E,0.0,0.0,200326,,,A*5F",
//!     b"$GPGGA,000001.00,6000.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,*52",
//!     b"$GPHDT,45.0,T*04",
//! ];
//! for line in lines {
//!     assert!(a.line(line, 0).is_none());
//! }
//! let s = a.flush().expect("one epoch");
//! assert!((s.lat_rad.to_degrees() - 60.0).abs() < 1e-12);
//! assert_eq!(a.counters().accepted, 3);
//! ```

use bus_schema::{wrap_two_pi, AidingSample};

use crate::parse::{parse, Parsed, Reject, NS_PER_DAY};

/// What a true heading (HDT/THS, gpsd ATT) is for the service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A reference heading for calibration (a GNSS compass).
    Reference,
    /// A coarse heading for a correction-mode start.
    Coarse,
}

/// The bridge's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Horizontal position σ when no GST gives one, m.
    pub position_sigma_m: f64,
    /// σ of a true heading, rad.
    pub heading_sigma_rad: f64,
    /// σ of a magnetic (HDG) heading, rad.
    pub magnetic_sigma_rad: f64,
    /// What a true heading is.
    pub role: Role,
    /// Fixes older than this against the UTC clock are rejected (None: not checked).
    pub max_age_ns: Option<u64>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            position_sigma_m: 10.0,
            heading_sigma_rad: (10.0_f64 / 60.0).to_radians(),
            magnetic_sigma_rad: 2.0_f64.to_radians(),
            role: Role::Reference,
            max_age_ns: None,
        }
    }
}

/// Every input counted once: `lines == accepted + ignored + Σ rejected`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Lines (or gpsd reports) seen.
    pub lines: u64,
    /// Used.
    pub accepted: u64,
    /// Well-formed but of no use (other sentences, other gpsd classes).
    pub ignored: u64,
    /// Rejected, indexed by [`Reject::index`].
    pub rejected: [u64; Reject::COUNT],
    /// Samples returned for publication.
    pub published: u64,
}

impl Counters {
    /// Total rejected.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// `lines 12 accepted 10 ignored 1 published 3 rejected bad_checksum=1`.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "lines {} accepted {} ignored {} published {} rejected {}",
            self.lines,
            self.accepted,
            self.ignored,
            self.published,
            self.rejected_total()
        );
        for r in Reject::ALL {
            if self.rejected[r.index()] > 0 {
                s.push_str(&format!(" {}={}", r.name(), self.rejected[r.index()]));
            }
        }
        s
    }
}

/// A time of validity: a time of day (NMEA) or a full UTC time (gpsd).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Time {
    /// UTC ns of the day, with the sentence's own date (RMC, ZDA) if it has one.
    OfDay {
        /// ns of the day.
        tod_ns: u64,
        /// Days since 1970-01-01.
        date_days: Option<u64>,
    },
    /// UTC ns since the Unix epoch.
    Full(u64),
}

/// What one timed input adds to its epoch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Piece {
    /// Latitude, longitude (degrees).
    pub position_deg: Option<(f64, f64)>,
    /// Height above the ellipsoid, m.
    pub height_m: Option<f64>,
    /// Horizontal σ, m.
    pub sigma_m: Option<f64>,
    /// Speed (m/s) and course (rad) over ground.
    pub velocity: Option<(f64, f64)>,
    /// A true heading, rad.
    pub true_heading: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Epoch {
    t_ns: u64,
    piece: Piece,
}

/// Untimed pieces waiting for their epoch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Pending {
    velocity: Option<(f64, f64)>,
    true_heading: Option<f64>,
    magnetic_heading: Option<f64>,
}

/// Builds `AidingSample`s from lines or gpsd reports.
#[derive(Debug, Clone)]
pub struct Assembler {
    config: Config,
    /// (days since the epoch, ns of the day) of the last dated sentence.
    date: Option<(u64, u64)>,
    last_t_ns: Option<u64>,
    epoch: Option<Epoch>,
    pending: Pending,
    last_height_m: f64,
    counters: Counters,
}

fn merge<T: Copy>(into: &mut Option<T>, from: Option<T>) {
    if from.is_some() {
        *into = from;
    }
}

impl Assembler {
    /// An assembler with `config`.
    pub fn new(config: Config) -> Self {
        Self {
            config,
            date: None,
            last_t_ns: None,
            epoch: None,
            pending: Pending::default(),
            last_height_m: 0.0,
            counters: Counters::default(),
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Counts an input that was rejected before it reached the assembler (gpsd JSON that does
    /// not parse, a line too long for the reader).
    pub fn reject_input(&mut self, reason: Reject) {
        self.counters.lines += 1;
        self.counters.rejected[reason.index()] += 1;
    }

    /// Counts an input of no use.
    pub fn ignore_input(&mut self) {
        self.counters.lines += 1;
        self.counters.ignored += 1;
    }

    /// One received line (`now_utc_ns`: the UTC clock, for `max_age`); an epoch it closed.
    pub fn line(&mut self, line: &[u8], now_utc_ns: u64) -> Option<AidingSample> {
        self.counters.lines += 1;
        let result = match parse(line) {
            Err(r) => Err(r),
            Ok(Parsed::Ignored) => {
                self.counters.ignored += 1;
                return None;
            }
            Ok(p) => self.parsed(p, now_utc_ns),
        };
        self.count(result)
    }

    /// One timed piece from another source (gpsd TPV); counted like a line.
    pub fn timed_input(
        &mut self,
        time: Time,
        piece: Piece,
        now_utc_ns: u64,
    ) -> Option<AidingSample> {
        self.counters.lines += 1;
        let result = self.timed(time, piece, now_utc_ns);
        self.count(result)
    }

    /// One untimed true heading from another source (gpsd ATT); counted like a line.
    pub fn heading_input(&mut self, heading_rad: f64) -> Option<AidingSample> {
        self.counters.lines += 1;
        let result = if (0.0..core::f64::consts::TAU).contains(&heading_rad) {
            self.untimed(Pending {
                true_heading: Some(heading_rad),
                ..Pending::default()
            });
            Ok(None)
        } else {
            Err(Reject::OutOfRange)
        };
        self.count(result)
    }

    fn count(&mut self, result: Result<Option<AidingSample>, Reject>) -> Option<AidingSample> {
        match result {
            Ok(sample) => {
                self.counters.accepted += 1;
                sample
            }
            Err(r) => {
                self.counters.rejected[r.index()] += 1;
                None
            }
        }
    }

    fn parsed(&mut self, p: Parsed, now: u64) -> Result<Option<AidingSample>, Reject> {
        let of_day = |tod_ns, date_days| Time::OfDay { tod_ns, date_days };
        match p {
            Parsed::Gga(g) => self.timed(
                of_day(g.fix.tod_ns, None),
                Piece {
                    position_deg: Some((g.fix.lat_deg, g.fix.lon_deg)),
                    height_m: g.height_m,
                    ..Piece::default()
                },
                now,
            ),
            Parsed::Rmc(r) => self.timed(
                of_day(r.fix.tod_ns, Some(r.date_days)),
                Piece {
                    position_deg: Some((r.fix.lat_deg, r.fix.lon_deg)),
                    velocity: r.velocity,
                    ..Piece::default()
                },
                now,
            ),
            Parsed::Zda { tod_ns, date_days } => {
                self.timed(of_day(tod_ns, Some(date_days)), Piece::default(), now)
            }
            Parsed::Gst { tod_ns, sigma_m } => self.timed(
                of_day(tod_ns, None),
                Piece {
                    sigma_m: Some(sigma_m),
                    ..Piece::default()
                },
                now,
            ),
            Parsed::Vtg { sog_mps, cog_rad } => {
                self.untimed(Pending {
                    velocity: Some((sog_mps, cog_rad)),
                    ..Pending::default()
                });
                Ok(None)
            }
            Parsed::TrueHeading(h) => {
                self.untimed(Pending {
                    true_heading: Some(h),
                    ..Pending::default()
                });
                Ok(None)
            }
            Parsed::MagneticHeading(h) => {
                self.untimed(Pending {
                    magnetic_heading: Some(h),
                    ..Pending::default()
                });
                Ok(None)
            }
            Parsed::Ignored => Ok(None),
        }
    }

    fn untimed(&mut self, p: Pending) {
        merge(&mut self.pending.velocity, p.velocity);
        merge(&mut self.pending.true_heading, p.true_heading);
        merge(&mut self.pending.magnetic_heading, p.magnetic_heading);
    }

    fn timed(
        &mut self,
        time: Time,
        piece: Piece,
        now: u64,
    ) -> Result<Option<AidingSample>, Reject> {
        let t_ns = match time {
            Time::Full(t) => t,
            Time::OfDay { tod_ns, date_days } => {
                let days = match (date_days, self.date) {
                    (Some(d), _) => d,
                    (None, None) => return Err(Reject::DateUnknown),
                    (None, Some((d, date_tod))) => {
                        let half = NS_PER_DAY / 2;
                        if tod_ns + half < date_tod {
                            d + 1
                        } else if tod_ns > date_tod + half {
                            d.checked_sub(1).ok_or(Reject::OutOfRange)?
                        } else {
                            d
                        }
                    }
                };
                days * NS_PER_DAY + tod_ns
            }
        };
        if self.last_t_ns.is_some_and(|last| t_ns <= last)
            || self.epoch.is_some_and(|e| t_ns < e.t_ns)
        {
            return Err(Reject::TimeBackwards);
        }
        if self
            .config
            .max_age_ns
            .is_some_and(|age| now.saturating_sub(t_ns) > age)
        {
            return Err(Reject::TooOld);
        }
        if let Time::OfDay {
            tod_ns,
            date_days: Some(d),
        } = time
        {
            self.date = Some((d, tod_ns));
        }
        let closed = match self.epoch {
            Some(e) if e.t_ns != t_ns => self.flush(),
            _ => None,
        };
        let epoch = self.epoch.get_or_insert(Epoch {
            t_ns,
            piece: Piece::default(),
        });
        merge(&mut epoch.piece.position_deg, piece.position_deg);
        merge(&mut epoch.piece.height_m, piece.height_m);
        merge(&mut epoch.piece.sigma_m, piece.sigma_m);
        merge(&mut epoch.piece.velocity, piece.velocity);
        merge(&mut epoch.piece.true_heading, piece.true_heading);
        Ok(closed)
    }

    /// Closes the open epoch: its sample, if it has a position or a heading.
    pub fn flush(&mut self) -> Option<AidingSample> {
        let epoch = self.epoch.take()?;
        let pending = core::mem::take(&mut self.pending);
        self.last_t_ns = Some(epoch.t_ns);
        let p = epoch.piece;
        let mut s = AidingSample {
            t_ns: epoch.t_ns,
            ..AidingSample::default()
        };
        if let Some((lat, lon)) = p.position_deg {
            if let Some(h) = p.height_m {
                self.last_height_m = h;
            }
            s.lat_rad = lat.to_radians();
            s.lon_rad = lon.to_radians();
            s.height_m = p.height_m.unwrap_or(self.last_height_m);
            s.position_sigma_m = p.sigma_m.unwrap_or(self.config.position_sigma_m);
            s.flags |= AidingSample::POSITION_VALID;
        }
        if let Some((sog, cog)) = p.velocity.or(pending.velocity) {
            s.velocity_north_mps = sog * cog.cos();
            s.velocity_east_mps = sog * cog.sin();
            s.flags |= AidingSample::VELOCITY_VALID;
        }
        if let Some(h) = p.true_heading.or(pending.true_heading) {
            s.ref_heading_rad = wrap_two_pi(h);
            s.ref_heading_sigma_rad = self.config.heading_sigma_rad;
            s.flags |= match self.config.role {
                Role::Reference => AidingSample::REF_HEADING_VALID,
                Role::Coarse => AidingSample::COARSE_HEADING_VALID,
            };
        } else if let Some(h) = pending.magnetic_heading {
            s.ref_heading_rad = wrap_two_pi(h);
            s.ref_heading_sigma_rad = self.config.magnetic_sigma_rad;
            s.flags |= AidingSample::COARSE_HEADING_VALID;
        }
        let useful = AidingSample::POSITION_VALID
            | AidingSample::REF_HEADING_VALID
            | AidingSample::COARSE_HEADING_VALID;
        if s.flags & useful == 0 || s.validate().is_err() {
            return None;
        }
        self.counters.published += 1;
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sentence::Line;
    use core::fmt::Write;

    fn line(talker: &[u8], kind: &str, fields: &str) -> Vec<u8> {
        let mut l = Line::start(talker, kind);
        write!(l, ",{fields}").unwrap();
        l.finish().unwrap().to_vec()
    }

    #[test]
    fn a_gga_before_any_date_is_rejected_then_epochs_follow() {
        let mut a = Assembler::new(Config::default());
        let gga = |t: &str| {
            line(
                b"GN",
                "GGA",
                &format!("{t},6000.0000,N,03000.0000,E,1,10,0.8,10.0,M,20.0,M,,"),
            )
        };
        assert!(a.line(&gga("235959.00"), 0).is_none());
        assert_eq!(a.counters().rejected[Reject::DateUnknown.index()], 1);
        let zda = line(b"GN", "ZDA", "235959.50,19,03,2026,00,00");
        assert!(a.line(&zda, 0).is_none());
        // The next GGA is after midnight: the day rolls, and the ZDA's epoch closes.
        let closed = a.line(&gga("000000.50"), 0);
        assert!(closed.is_none(), "a ZDA alone has no position");
        let s = a.flush().unwrap();
        assert_eq!(s.t_ns, 20_532 * NS_PER_DAY + 500_000_000);
        assert!((s.height_m - 30.0).abs() < 1e-12);
        assert!(a.line(&gga("000000.50"), 0).is_none());
        assert_eq!(a.counters().rejected[Reject::TimeBackwards.index()], 1);
        let c = a.counters();
        assert_eq!(c.lines, c.accepted + c.ignored + c.rejected_total());
    }

    #[test]
    fn velocity_gst_and_headings_reach_the_sample() {
        let mut a = Assembler::new(Config::default());
        a.line(
            &line(
                b"GP",
                "RMC",
                "120000.00,A,6000.0000,N,03000.0000,E,10.0,90.0,200326,,,A",
            ),
            0,
        );
        a.line(
            &line(b"GP", "GST", "120000.00,1.0,3.0,4.0,0.0,3.0,4.0,5.0"),
            0,
        );
        a.line(&line(b"HC", "HDG", "100.0,,,5.0,E"), 0);
        let s = a.flush().unwrap();
        assert!(s.has(AidingSample::VELOCITY_VALID | AidingSample::COARSE_HEADING_VALID));
        assert!((s.velocity_east_mps - 10.0 * 1852.0 / 3600.0).abs() < 1e-9);
        assert!(s.velocity_north_mps.abs() < 1e-9);
        assert!((s.position_sigma_m - 12.5_f64.sqrt()).abs() < 1e-12);
        assert!((s.ref_heading_rad.to_degrees() - 105.0).abs() < 1e-9);
        let mut old = Assembler::new(Config {
            max_age_ns: Some(2_000_000_000),
            ..Config::default()
        });
        let rmc = line(
            b"GP",
            "RMC",
            "120000.00,A,6000.0000,N,03000.0000,E,,,200326,,,A",
        );
        old.line(&rmc, 20_532 * NS_PER_DAY + 43_203 * 1_000_000_000);
        assert_eq!(old.counters().rejected[Reject::TooOld.index()], 1);
    }
}
