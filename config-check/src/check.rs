//! Range checks of TOML values, each naming its dotted key.
//!
//! ```
//! use ssgc_config::check::{non_negative, positive, Invalid};
//!
//! assert!(positive("time.duration_h", 2.0).is_ok());
//! let error = non_negative("imu.accel_noise_mps2", f64::NAN).unwrap_err();
//! assert_eq!(error.key, "imu.accel_noise_mps2");
//! assert_eq!(error.reason, "must be ≥ 0 and finite (got NaN)");
//! # let _: Invalid = error;
//! ```

/// A value out of its range, or inconsistent with another.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Invalid {
    /// The dotted key, e.g. `motion.turns[1].at_h`.
    pub key: String,
    /// Why, e.g. "must be > 0 (got 0)".
    pub reason: String,
}

/// The result of a check.
pub type Check = Result<(), Invalid>;

/// `key` is invalid for `reason`.
pub fn invalid(key: &str, reason: String) -> Invalid {
    Invalid {
        key: key.to_string(),
        reason,
    }
}

/// Any finite number.
pub fn finite(key: &str, value: f64) -> Check {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number (got {value})"),
        ))
    }
}

/// Every value finite.
pub fn all_finite(key: &str, values: &[f64]) -> Check {
    values.iter().try_for_each(|&v| finite(key, v))
}

/// Finite and > 0.
pub fn positive(key: &str, value: f64) -> Check {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, format!("must be > 0 (got {value})")))
    }
}

/// Every value finite and > 0.
pub fn all_positive(key: &str, values: &[f64]) -> Check {
    values.iter().try_for_each(|&v| positive(key, v))
}

/// Finite and ≥ 0 (a σ, a noise, an amplitude).
pub fn non_negative(key: &str, value: f64) -> Check {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be ≥ 0 and finite (got {value})"),
        ))
    }
}

/// In [lo, hi]; `range` says so to the user (e.g. "±90°").
pub fn within(key: &str, value: f64, lo: f64, hi: f64, range: &str) -> Check {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be within {range} (got {value})"),
        ))
    }
}

/// A heading in degrees, [0, 360).
pub fn heading_deg(key: &str, value: f64) -> Check {
    if (0.0..360.0).contains(&value) {
        Ok(())
    } else {
        Err(invalid(key, format!("must be in [0, 360) (got {value})")))
    }
}

/// A time in hours within [0, duration) (or [0, duration] when `end_ok`).
pub fn in_run(key: &str, at_h: f64, duration_h: f64, end_ok: bool) -> Check {
    let (inside, close) = if end_ok {
        ((0.0..=duration_h).contains(&at_h), ']')
    } else {
        ((0.0..duration_h).contains(&at_h), ')')
    };
    if inside {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be within the run [0, {duration_h}{close} h (got {at_h})"),
        ))
    }
}

/// The period of a rate, whole ns (see [`whole_ns`]).
pub fn period_ns(rate_hz: f64) -> u64 {
    (1e9 / rate_hz).round() as u64
}

/// Timestamps are integer ns, so a period must be one too (100 Hz is, 3 Hz is not).
pub fn whole_ns(key: &str, rate_hz: f64) -> Check {
    let period = 1e9 / rate_hz;
    if period >= 1.0 && (period - period.round()).abs() <= 1e-9 * period {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("period 1/{rate_hz} s is not a whole number of nanoseconds"),
        ))
    }
}

/// A working rate and a measurement rate: both > 0 with whole-ns periods, and a whole number
/// of working steps per measurement. The keys name the two rates.
pub fn working_and_measurement_rates(
    (working_key, working_hz): (&str, f64),
    (measurement_key, measurement_hz): (&str, f64),
) -> Check {
    positive(working_key, working_hz)?;
    positive(measurement_key, measurement_hz)?;
    whole_ns(working_key, working_hz)?;
    whole_ns(measurement_key, measurement_hz)?;
    // Both periods are ≥ 1 ns here (whole_ns).
    if !period_ns(measurement_hz).is_multiple_of(period_ns(working_hz)) {
        return Err(invalid(
            measurement_key,
            format!(
                "must divide the working rate {working_hz} Hz into a whole number of steps (got {measurement_hz})"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(check: Check) -> String {
        check.expect_err("must be rejected").key
    }

    #[test]
    fn bounds_are_as_documented() {
        assert!(finite("k", -1e300).is_ok());
        assert_eq!(key_of(finite("k", f64::INFINITY)), "k");
        assert!(positive("k", f64::MIN_POSITIVE).is_ok());
        assert!(positive("k", 0.0).is_err());
        assert!(non_negative("k", 0.0).is_ok());
        assert!(non_negative("k", -0.1).is_err());
        assert!(all_positive("k", &[1.0, 0.0]).is_err());
        assert!(all_finite("k", &[1.0, f64::NAN]).is_err());
        assert!(within("k", 90.0, -90.0, 90.0, "±90°").is_ok());
        assert!(within("k", 90.5, -90.0, 90.0, "±90°").is_err());
        assert!(heading_deg("k", 0.0).is_ok());
        assert!(heading_deg("k", 360.0).is_err());
        assert!(in_run("k", 2.0, 2.0, true).is_ok());
        assert!(in_run("k", 2.0, 2.0, false).is_err());
        assert!(in_run("k", -0.1, 2.0, true).is_err());
    }

    #[test]
    fn rates_name_the_failing_key() {
        let rates = |w: f64, m: f64| working_and_measurement_rates(("w", w), ("m", m));
        assert!(rates(100.0, 1.0).is_ok());
        assert_eq!(key_of(rates(0.0, 1.0)), "w");
        assert_eq!(key_of(rates(3e8, 1.0)), "w");
        assert_eq!(key_of(rates(100.0, 3.0)), "m");
        assert_eq!(key_of(rates(100.0, 0.3)), "m");
        assert_eq!(period_ns(100.0), 10_000_000);
    }
}
