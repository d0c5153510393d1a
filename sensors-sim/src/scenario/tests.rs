//! The scenario parser against typos, ranges and the shipped files.

use super::*;

const MINIMAL: &str = r#"
[time]
epoch_utc = "2026-03-20T00:00:00Z"
duration_h = 2

[site]
lat_deg = 59.93
lon_deg = 30.3

[esg]
k0 = 3.7
k1N = 0.1
k2 = -1
k3N = 0.2
k4 = 3.72
k5N = 0.3
mu12 = 0.2
mu23 = 0.2
mu31 = 0.2
nu12 = 0.1
nu23 = 0.1
nu31 = 0.1
"#;

fn error_of(text: &str) -> String {
    let error = Scenario::from_toml_str(text).expect_err("must be rejected");
    let message = error.to_string();
    assert!(!message.contains('\n'), "not one line: {message}");
    message
}

fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

#[test]
fn every_shipped_scenario_parses() {
    let mut count = 0;
    for entry in std::fs::read_dir(scenario_dir()).expect("scenarios directory") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            count += 1;
        }
    }
    assert!(count >= 4, "only {count} scenario files found");
}

#[test]
fn paper_scenarios_hold_the_paper_values() {
    let calibration = Scenario::load(scenario_dir().join("paper-fig3-calibration.toml")).unwrap();
    assert_eq!(
        calibration.coefficients_deg_h(),
        [3.7, 0.1, -1.0, 0.2, 3.72, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1]
    );
    assert_eq!(calibration.filter.mode, FilterMode::Calibration);
    assert_eq!(calibration.working_steps(), 50 * 3600 * 100);
    let errors = calibration.filter.a_priori_error_deg_h.map(f64::abs);
    assert!(
        errors.iter().all(|e| (0.05..=0.06).contains(e)),
        "{errors:?}"
    );
    for e in calibration.a_priori_misalignment_error_arcmin() {
        assert!((e.abs() - 10.0).abs() < 1e-12);
    }

    let correction = Scenario::load(scenario_dir().join("paper-fig3-correction.toml")).unwrap();
    assert_eq!(correction.filter.mode, FilterMode::Correction);
    assert_eq!(correction.filter.initial_heading_error_arcmin, 100.0);
    assert_eq!(correction.time.duration_h, 90.0);
    assert_eq!(correction.aiding.ref_heading_until_h, Some(0.0));
}

#[test]
fn defaults_and_helpers() {
    let s = Scenario::from_toml_str(MINIMAL).unwrap();
    assert_eq!(s.seed, 1);
    assert_eq!(s.epoch_ns(), 1_773_964_800_000_000_000);
    assert_eq!(s.working_period_ns(), 10_000_000);
    assert_eq!(s.measurement_period_ns(), 1_000_000_000);
    assert_eq!(s.steps_per_measurement(), 100);
    assert_eq!(s.working_steps(), 720_000);
    assert_eq!(s.esg.modulation_period_s, 600.0);
    assert_eq!(s.esg.pickoff_noise_arcsec, 0.0);
    assert_eq!(s.filter.mode, FilterMode::Calibration);
    assert_eq!(s.aiding.ref_heading_until_h, None);
    assert_eq!(s.a_priori_coefficients_deg_h(), s.coefficients_deg_h());
    assert_eq!(s.a_priori_coefficient_sigmas_deg_h(), [1e-4; 12]);
}

#[test]
fn esg_keys_are_the_coefficient_names_in_order() {
    let s = Scenario::from_toml_str(MINIMAL).unwrap();
    for (i, name) in COEFFICIENT_NAMES.iter().enumerate() {
        let key = format!("{name} = ");
        let line = MINIMAL.lines().find(|l| l.starts_with(&key)).unwrap();
        let changed = MINIMAL.replace(line, &format!("{name} = 99"));
        let mut expected = s.coefficients_deg_h();
        expected[i] = 99.0;
        let parsed = Scenario::from_toml_str(&changed).unwrap();
        assert_eq!(parsed.coefficients_deg_h(), expected, "{name}");
    }
}

#[test]
fn epoch_may_be_a_bare_toml_datetime_but_must_be_utc() {
    let bare = MINIMAL.replace("\"2026-03-20T00:00:00Z\"", "2026-03-20T03:00:00+03:00");
    assert_eq!(
        Scenario::from_toml_str(&bare).unwrap().epoch_ns(),
        1_773_964_800_000_000_000
    );
    let local = MINIMAL.replace("\"2026-03-20T00:00:00Z\"", "2026-03-20T00:00:00");
    assert!(error_of(&local).contains("`time.epoch_utc`"));
}

#[test]
fn a_priori_defaults_leave_misalignment_and_c_enh_unknown() {
    let text = MINIMAL.replace(
        "nu31 = 0.1",
        "nu31 = 0.1\nmisalignment_arcmin = [10, -8, 6]\nc_enh_deg_h = [0.01, -0.01, 0.02]",
    );
    let s = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(s.a_priori_misalignment_rad(), [0.0; 3]);
    assert_eq!(s.a_priori_c_enh_deg_h(), [0.0; 3]);
    let sigma = s.a_priori_misalignment_sigma_rad();
    assert!((sigma[0] - 12.0 * ARCMIN_TO_RAD).abs() < 1e-15);
    assert!((s.misalignment_rad()[1] + 8.0 * ARCMIN_TO_RAD).abs() < 1e-15);
    let c_sigma = s.a_priori_c_enh_sigma_deg_h();
    assert!((c_sigma[2] - 0.024).abs() < 1e-15);
}

#[test]
fn relative_paths_are_taken_from_the_scenario_directory() {
    let dir = std::env::temp_dir().join(format!("ssgc-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    let text = format!("{MINIMAL}\n[filter]\ncalibration_in = \"cal.toml\"\n");
    std::fs::write(&path, text).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.filter.calibration_in, Some(dir.join("cal.toml")));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_key_is_named() {
    let message = error_of(&MINIMAL.replace("lat_deg = 59.93\n", ""));
    assert_eq!(message, "scenario: missing key `site.lat_deg`");
    let message = error_of(&MINIMAL.replace("k4 = 3.72\n", ""));
    assert!(message.contains("missing key `esg.k4`"), "{message}");
    let message = error_of("[time]\nepoch_utc = \"2026-03-20T00:00:00Z\"\nduration_h = 1\n");
    assert!(message.contains("missing key `site`"), "{message}");
}

#[test]
fn wrong_type_is_named() {
    let message = error_of(&MINIMAL.replace("duration_h = 2", "duration_h = \"2\""));
    assert!(
        message.contains("invalid type for `time.duration_h`: expected a number"),
        "{message}"
    );
    let message = error_of(&MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\nc_enh_deg_h = [1, 2]"));
    assert!(message.contains("`esg.c_enh_deg_h`"), "{message}");
    let message = error_of(&format!("{MINIMAL}\n[filter]\nmode = \"calibrate\"\n"));
    assert!(
        message.contains("invalid value for `filter.mode`"),
        "{message}"
    );
    let message = error_of(&MINIMAL.replace("2026-03-20T00:00:00Z", "2026-03-20 noon"));
    assert!(message.contains("`time.epoch_utc`"), "{message}");
}

#[test]
fn unknown_key_is_named() {
    let message = error_of(&MINIMAL.replace("lon_deg", "long_deg"));
    assert!(message.contains("unknown key `site.long_deg`"), "{message}");
    let text = format!(
        "{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 1\nrate = 2\n"
    );
    let message = error_of(&text);
    assert!(
        message.contains("unknown key `motion.turns[0].rate`"),
        "{message}"
    );
    let message = error_of(&format!("{MINIMAL}\n[sevice]\n"));
    assert!(message.contains("unknown key `sevice`"), "{message}");
    let message = error_of(&MINIMAL.replace("k2 = -1", "k2 = -1\nk0 = 1"));
    assert!(message.contains("duplicate key `esg.k0`"), "{message}");
}

#[test]
fn syntax_error_gives_line_and_column() {
    let message = error_of(&MINIMAL.replace("[site]", "[site"));
    assert!(message.starts_with("scenario: line 6, column"), "{message}");
}

#[test]
fn latitude_95_is_rejected_with_its_key() {
    let error = Scenario::from_toml_str(&MINIMAL.replace("59.93", "95")).unwrap_err();
    assert!(
        matches!(&error, ScenarioError::Invalid { key, .. } if key == "site.lat_deg"),
        "{error}"
    );
    assert!(!error.to_string().contains('\n'));
}

#[test]
fn range_checks_name_their_key() {
    let with_filter = |filter: &str| format!("{MINIMAL}\n[filter]\n{filter}\n");
    let cases = [
        (
            MINIMAL.replace("duration_h = 2", "duration_h = 0"),
            "time.duration_h",
        ),
        (
            MINIMAL.replace("duration_h = 2", "duration_h = 2\nmeasurement_rate_hz = 3"),
            "time.measurement_rate_hz",
        ),
        (
            MINIMAL.replace("duration_h = 2", "duration_h = 2\nworking_rate_hz = 0"),
            "time.working_rate_hz",
        ),
        (
            MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\npickoff_noise_arcsec = -1"),
            "esg.pickoff_noise_arcsec",
        ),
        (
            MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\nmodulation_period_s = 0"),
            "esg.modulation_period_s",
        ),
        (
            format!("{MINIMAL}\n[motion]\nroll_period_s = -10\n"),
            "motion.roll_period_s",
        ),
        (
            format!("{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 0\n"),
            "motion.turns[0].rate_deg_s",
        ),
        (
            format!("{MINIMAL}\n[[motion.turns]]\nat_h = 3\nto_heading_deg = 90\nrate_deg_s = 1\n"),
            "motion.turns[0].at_h",
        ),
        (
            format!(
                "{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 1\n\
                 [[motion.turns]]\nat_h = 0.5\nto_heading_deg = 0\nrate_deg_s = 1\n"
            ),
            "motion.turns[1].at_h",
        ),
        (
            with_filter("switch_to_correction_at_h = 2"),
            "filter.switch_to_correction_at_h",
        ),
        (
            with_filter("mode = \"correction\"\nswitch_to_correction_at_h = 1"),
            "filter.switch_to_correction_at_h",
        ),
        (
            with_filter("a_priori_misalignment_sigma_arcmin = [1, 0, 1]"),
            "filter.a_priori_misalignment_sigma_arcmin",
        ),
        (
            format!("{MINIMAL}\n[aiding]\nref_heading_until_h = 5\n"),
            "aiding.ref_heading_until_h",
        ),
        (
            format!("{MINIMAL}\n[imu]\naccel_noise_mps2 = nan\n"),
            "imu.accel_noise_mps2",
        ),
    ];
    for (text, expected_key) in cases {
        match Scenario::from_toml_str(&text) {
            Err(ScenarioError::Invalid { key, reason, .. }) => {
                assert_eq!(key, expected_key, "{reason}")
            }
            other => panic!("{expected_key}: expected Invalid, got {other:?}"),
        }
    }
}
