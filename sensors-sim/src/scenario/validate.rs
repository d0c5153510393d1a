//! The range and consistency checks of the scenario's keys.

use ssgc_config::check::{
    all_finite, all_positive, finite, heading_deg, in_run, invalid, non_negative, positive, within,
    working_and_measurement_rates, Check,
};

use super::{FilterMode, ImuGrade, Scenario, COEFFICIENT_NAMES};

impl Scenario {
    /// `[imu]`'s strapdown keys: only with `grade` `mems` or `fog`; σ ≥ 0, times > 0.
    fn validate_imu(&self) -> Check {
        let imu = &self.imu;
        let given = imu.grade == ImuGrade::Given;
        if given && imu.lever_arm_m.is_some() {
            return Err(invalid(
                "imu.lever_arm_m",
                "needs imu.grade = \"mems\" or \"fog\"".to_string(),
            ));
        }
        if let Some(l) = imu.lever_arm_m {
            all_finite("imu.lever_arm_m", &l)?;
        }
        for (key, value) in imu.overrides() {
            let Some(value) = value else { continue };
            if given {
                return Err(invalid(
                    key,
                    "needs imu.grade = \"mems\" or \"fog\"".to_string(),
                ));
            }
            if key.ends_with("_time_s") {
                positive(key, value)?;
            } else {
                non_negative(key, value)?;
            }
        }
        Ok(())
    }

    /// The range and consistency checks of the module table.
    pub(super) fn validate(&self) -> Check {
        let t = &self.time;
        positive("time.duration_h", t.duration_h)?;
        working_and_measurement_rates(
            ("time.working_rate_hz", t.working_rate_hz),
            ("time.measurement_rate_hz", t.measurement_rate_hz),
        )?;
        if self.working_steps() == 0 {
            return Err(invalid(
                "time.duration_h",
                "shorter than one working step".to_string(),
            ));
        }

        within("site.lat_deg", self.site.lat_deg, -90.0, 90.0, "±90°")?;
        within("site.lon_deg", self.site.lon_deg, -180.0, 180.0, "±180°")?;
        finite("site.height_m", self.site.height_m)?;

        let m = &self.motion;
        heading_deg("motion.heading_deg", m.heading_deg)?;
        for (key, value) in [
            ("motion.speed_kn", m.speed_kn),
            ("motion.roll_amp_deg", m.roll_amp_deg),
            ("motion.pitch_amp_deg", m.pitch_amp_deg),
            ("motion.yaw_amp_deg", m.yaw_amp_deg),
        ] {
            non_negative(key, value)?;
        }
        for (key, value) in [
            ("motion.roll_period_s", m.roll_period_s),
            ("motion.pitch_period_s", m.pitch_period_s),
            ("motion.yaw_period_s", m.yaw_period_s),
        ] {
            positive(key, value)?;
        }
        let mut previous_at_h = None;
        for (i, turn) in m.turns.iter().enumerate() {
            let key = |name: &str| format!("motion.turns[{i}].{name}");
            in_run(&key("at_h"), turn.at_h, t.duration_h, false)?;
            if previous_at_h.is_some_and(|previous| turn.at_h <= previous) {
                return Err(invalid(
                    &key("at_h"),
                    format!("turns must be in increasing time (got {})", turn.at_h),
                ));
            }
            previous_at_h = Some(turn.at_h);
            heading_deg(&key("to_heading_deg"), turn.to_heading_deg)?;
            positive(&key("rate_deg_s"), turn.rate_deg_s)?;
        }

        let e = &self.esg;
        for (name, value) in COEFFICIENT_NAMES.iter().zip(self.coefficients_deg_h()) {
            finite(&format!("esg.{name}"), value)?;
        }
        all_finite("esg.c_enh_deg_h", &e.c_enh_deg_h)?;
        all_finite("esg.misalignment_arcmin", &e.misalignment_arcmin)?;
        positive("esg.modulation_period_s", e.modulation_period_s)?;
        non_negative("esg.pickoff_noise_arcsec", e.pickoff_noise_arcsec)?;
        non_negative(
            "esg.drift_random_walk_deg_h_per_sqrt_h",
            e.drift_random_walk_deg_h_per_sqrt_h,
        )?;
        non_negative(
            "imu.roll_pitch_noise_arcsec",
            self.imu.roll_pitch_noise_arcsec,
        )?;
        non_negative("imu.accel_noise_mps2", self.imu.accel_noise_mps2)?;
        self.validate_imu()?;

        let a = &self.aiding;
        non_negative("aiding.position_noise_m", a.position_noise_m)?;
        non_negative(
            "aiding.ref_heading_noise_arcmin",
            a.ref_heading_noise_arcmin,
        )?;
        if let Some(until_h) = a.ref_heading_until_h {
            in_run("aiding.ref_heading_until_h", until_h, t.duration_h, true)?;
        }

        let f = &self.filter;
        if let Some(at_h) = f.switch_to_correction_at_h {
            if f.mode != FilterMode::Calibration {
                return Err(invalid(
                    "filter.switch_to_correction_at_h",
                    "needs filter.mode = \"calibration\"".to_string(),
                ));
            }
            if !(at_h > 0.0 && at_h < t.duration_h) {
                return Err(invalid(
                    "filter.switch_to_correction_at_h",
                    format!(
                        "must be within the run (0, {}) h (got {at_h})",
                        t.duration_h
                    ),
                ));
            }
        }
        all_finite("filter.a_priori_error_deg_h", &f.a_priori_error_deg_h)?;
        if let Some(errors) = &f.a_priori_misalignment_error_arcmin {
            all_finite("filter.a_priori_misalignment_error_arcmin", errors)?;
        }
        if let Some(errors) = &f.a_priori_c_enh_error_deg_h {
            all_finite("filter.a_priori_c_enh_error_deg_h", errors)?;
        }
        finite(
            "filter.initial_heading_error_arcmin",
            f.initial_heading_error_arcmin,
        )?;
        if let Some(sigma) = f.initial_heading_sigma_arcmin {
            positive("filter.initial_heading_sigma_arcmin", sigma)?;
        }
        if let Some(sigmas) = &f.a_priori_sigma_deg_h {
            all_positive("filter.a_priori_sigma_deg_h", sigmas)?;
        }
        if let Some(sigmas) = &f.a_priori_misalignment_sigma_arcmin {
            all_positive("filter.a_priori_misalignment_sigma_arcmin", sigmas)?;
        }
        if let Some(sigmas) = &f.a_priori_c_enh_sigma_deg_h {
            all_positive("filter.a_priori_c_enh_sigma_deg_h", sigmas)?;
        }
        for (key, path) in [
            ("filter.calibration_in", &f.calibration_in),
            ("service.config", &self.service.config),
        ] {
            if path.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
                return Err(invalid(key, "must not be empty".to_string()));
            }
        }
        Ok(())
    }
}
