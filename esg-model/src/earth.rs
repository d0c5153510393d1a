//! WGS-84 constants, radii of curvature and the sidereal angle (IERS Conventions 2010).

use core::f64::consts::{PI, TAU};

/// WGS-84 semi-major axis, m.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// Earth rotation rate, rad/s.
pub const OMEGA_EARTH: f64 = 7.292_115_146_7e-5;
/// Standard gravity, m/s².
pub const G0: f64 = 9.806_65;
/// One deg/h in rad/s.
pub const RAD_S_PER_DEG_H: f64 = PI / 180.0 / 3600.0;
/// One arcminute in rad.
pub const ARCMIN: f64 = PI / 180.0 / 60.0;
/// One arcsecond in rad.
pub const ARCSEC: f64 = PI / 180.0 / 3600.0;

/// Unix time of J2000.0 (2000-01-01T12:00:00), s.
const J2000_UNIX_S: i128 = 946_728_000;
const NS_PER_DAY: i128 = 86_400_000_000_000;
/// TT − UTC used with the golden vectors (37 leap seconds + 32.184 s).
pub const TT_MINUS_UTC_S: f64 = 69.184;

/// Meridian (M) and prime-vertical (N) radii of curvature at geodetic latitude `lat`, m.
pub fn radii_of_curvature(lat: f64) -> (f64, f64) {
    let s = lat.sin();
    let w2 = 1.0 - WGS84_E2 * s * s;
    let n = WGS84_A / w2.sqrt();
    (n * (1.0 - WGS84_E2) / w2, n)
}

/// Wraps an angle into [0, 2π).
pub fn wrap_two_pi(a: f64) -> f64 {
    // The common cases without the (software) fmod of rem_euclid, bit for bit the same:
    // fmod is exact, and so are a − 2π on [2π, 4π) (Sterbenz) and a + 2π on (−2π, 0) (as
    // rem_euclid computes it).
    if (0.0..TAU).contains(&a) {
        return a;
    }
    if a > -TAU && a < 0.0 {
        let r = a + TAU;
        return if r >= TAU { 0.0 } else { r };
    }
    if (TAU..2.0 * TAU).contains(&a) {
        return a - TAU;
    }
    let r = a.rem_euclid(TAU);
    // rem_euclid can return TAU for tiny negative inputs.
    if r >= TAU {
        0.0
    } else {
        r
    }
}

/// Wraps an angle into [−π, π).
pub fn wrap_pi(a: f64) -> f64 {
    wrap_two_pi(a + PI) - PI
}

/// Days since J2000.0 split into whole days and a fraction, to keep f64 precision.
fn days_since_j2000(utc_unix_ns: u64, offset_s: f64) -> (f64, f64) {
    // The same integers in i64 (no software 128-bit division) for the years 1708–2262.
    let offset_ns = (offset_s * 1e9).round();
    if let (Ok(t), true) = (i64::try_from(utc_unix_ns), offset_ns.abs() < 1e15) {
        let ns = t - J2000_UNIX_S as i64 * 1_000_000_000 + offset_ns as i64;
        let day = NS_PER_DAY as i64;
        return (
            ns.div_euclid(day) as f64,
            ns.rem_euclid(day) as f64 / NS_PER_DAY as f64,
        );
    }
    let ns = utc_unix_ns as i128 - J2000_UNIX_S * 1_000_000_000 + offset_ns as i128;
    let days = ns.div_euclid(NS_PER_DAY);
    let rem = ns.rem_euclid(NS_PER_DAY);
    (days as f64, rem as f64 / NS_PER_DAY as f64)
}

/// Earth rotation angle (IERS 2010) at a UTC instant, UT1 = UTC, in [0, 2π).
pub fn earth_rotation_angle(utc_unix_ns: u64) -> f64 {
    let (d, f) = days_since_j2000(utc_unix_ns, 0.0);
    let tu = d + f;
    // The whole-day part of 1.0027378… Tu contributes whole turns: keep only fractions.
    let turns = f + 0.779_057_273_264_0 + 0.002_737_811_911_354_48 * tu;
    wrap_two_pi(TAU * turns.fract())
}

/// Greenwich mean sidereal angle S (IERS 2010, as ERFA's gmst06) at a UTC instant, in [0, 2π).
pub fn sidereal_angle(utc_unix_ns: u64) -> f64 {
    let (d, f) = days_since_j2000(utc_unix_ns, TT_MINUS_UTC_S);
    let t = (d + f) / 36_525.0;
    let arcsec = 0.014_506
        + t * (4_612.156_534
            + t * (1.391_581_7
                + t * (-0.000_000_44 + t * (-0.000_029_956 + t * -0.000_000_036_8))));
    wrap_two_pi(earth_rotation_angle(utc_unix_ns) + arcsec * ARCSEC)
}

/// Normal gravity on the WGS-84 ellipsoid (Somigliana) with the free-air correction, m/s².
pub fn normal_gravity(lat: f64, height: f64) -> f64 {
    const GAMMA_E: f64 = 9.780_325_335_9;
    const K: f64 = 0.001_931_852_652_41;
    const E2: f64 = 6.694_379_990_14e-3;
    /// ω²a²b/GM, the WGS-84 `m` of the free-air series.
    const M: f64 = 0.003_449_786_506_84;
    let s2 = lat.sin().powi(2);
    let gamma = GAMMA_E * (1.0 + K * s2) / (1.0 - E2 * s2).sqrt();
    let h = height / WGS84_A;
    gamma * (1.0 - 2.0 * h * (1.0 + WGS84_F + M - 2.0 * WGS84_F * s2) + 3.0 * h * h)
}
