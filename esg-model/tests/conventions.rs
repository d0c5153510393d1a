//! Reproduces every case of the golden vectors (`$SSGC_CONVENTION_VECTORS`, default the copy
//! in the repository, `esg-model/tests/data/conventions.json`). Fails loudly when the file is
//! missing or malformed, the one `$SSGC_CONVENTION_VECTORS` names included: a silently skipped
//! golden test is worse than none.

use esg_model::chain::{
    body_from_case, geographic_from_body, inertial_from_geographic, pickoff_from_case,
};
use esg_model::drift_model::{DriftModel, HarmonicDriftModel};
use esg_model::earth::{earth_rotation_angle, sidereal_angle, wrap_pi};
use esg_model::frames::{Case, Inertial, Pickoff, Vec3};
use esg_model::gyro::H2_INERTIAL;
use esg_model::triad::TriadInputs;
use serde_json::Value;

fn vectors() -> Value {
    // var_os: a set but non-UTF-8 value is still that path, never the default.
    let path = std::env::var_os("SSGC_CONVENTION_VECTORS").map_or_else(
        || concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/conventions.json").to_string(),
        |p| p.to_string_lossy().into_owned(),
    );
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("golden vectors {path}: cannot read: {e}"));
    let v: Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("golden vectors {path}: malformed JSON: {e}"));
    assert!(
        v["cases"].as_array().is_some_and(|c| !c.is_empty()),
        "golden vectors {path}: no `cases`"
    );
    assert!(
        v["sidereal"]["cases"]
            .as_array()
            .is_some_and(|c| !c.is_empty()),
        "golden vectors {path}: no `sidereal.cases`"
    );
    v
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("golden vectors: `{key}` missing or not a number"))
}

fn vec3(v: &Value, key: &str) -> [f64; 3] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("golden vectors: `{key}` missing or not an array"));
    assert_eq!(a.len(), 3, "golden vectors: `{key}` is not a 3-vector");
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn mat(v: &Value, key: &str) -> [[f64; 3]; 3] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("golden vectors: `{key}` missing or not an array"));
    assert_eq!(a.len(), 3, "golden vectors: `{key}` is not 3×3");
    let mut m = [[0.0; 3]; 3];
    for (r, row) in a.iter().enumerate() {
        let row = row.as_array().expect("matrix row");
        for c in 0..3 {
            m[r][c] = row[c].as_f64().expect("matrix element");
        }
    }
    m
}

fn close3(name: &str, case: usize, got: [f64; 3], want: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() <= tol,
            "case {case} {name}[{k}]: got {} want {} (diff {:e})",
            got[k],
            want[k],
            got[k] - want[k]
        );
    }
}

fn close33(name: &str, case: usize, got: [[f64; 3]; 3], want: [[f64; 3]; 3]) {
    for r in 0..3 {
        close3(&format!("{name} row {r}"), case, got[r], want[r], 1e-12);
    }
}

#[test]
fn frames_pickoff_drift_and_triad_match_golden_vectors() {
    let v = vectors();
    let model = HarmonicDriftModel;
    for (n, case) in v["cases"].as_array().unwrap().iter().enumerate() {
        let i = &case["inputs"];
        let o = &case["outputs"];
        let (lat, lon, s) = (
            num(i, "lat_rad"),
            num(i, "lon_rad"),
            num(i, "sidereal_angle_rad"),
        );
        let (k, th, ga) = (
            num(i, "heading_rad"),
            num(i, "pitch_rad"),
            num(i, "roll_rad"),
        );
        let (a, phi0, psi) = (
            num(i, "mount_azimuth_rad"),
            num(i, "mount_tilt_rad"),
            num(i, "case_angle_rad"),
        );
        let delta = vec3(i, "misalignment_rad");

        let c_h_c = geographic_from_body(k, th, ga);
        close33("C_h_c", n, c_h_c.to_rows(), mat(o, "C_h_c"));
        let c_i_h = inertial_from_geographic(lat, lon, s);
        close33("C_i_h", n, c_i_h.to_rows(), mat(o, "C_i_h"));
        let c_c_kp = body_from_case(a, phi0, psi);
        close33("C_c_kp", n, c_c_kp.to_rows(), mat(o, "C_c_kp"));
        let c_kn_kp = pickoff_from_case(&delta);
        close33("C_kn_kp", n, c_kn_kp.to_rows(), mat(o, "C_kn_kp"));

        let c_i_kp = c_i_h * c_h_c * c_c_kp;
        let h1_i = Vec3::<Inertial>::from_array(vec3(i, "h1_inertial"));
        let h1_kp: Vec3<Case> = c_i_kp.transpose() * h1_i;
        close3("h1_case", n, h1_kp.to_array(), vec3(o, "h1_case"), 1e-12);
        let h1_kn: Vec3<Pickoff> = c_kn_kp * h1_kp;
        close3(
            "h1_pickoff",
            n,
            h1_kn.to_array(),
            vec3(o, "h1_pickoff"),
            1e-12,
        );

        let f_c = Vec3::from_array(vec3(i, "specific_force_body_g"));
        let n_kp: Vec3<Case> = c_c_kp.transpose() * f_c;
        close3(
            "specific_force_case_g",
            n,
            n_kp.to_array(),
            vec3(o, "specific_force_case_g"),
            1e-12,
        );

        let basis = model.basis(&h1_kp.v, &n_kp.v);
        let want = o["drift_basis_case"].as_array().expect("drift_basis_case");
        assert_eq!(
            want.len(),
            12,
            "case {n}: drift_basis_case must have 12 rows"
        );
        for (j, w) in want.iter().enumerate() {
            let w: Vec<f64> = w
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            close3(
                &format!("basis[{j}]"),
                n,
                basis[j].into(),
                [w[0], w[1], w[2]],
                1e-12,
            );
        }
        let coeffs: Vec<f64> = i["drift_coefficients_deg_per_h"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let coeffs: [f64; 12] = coeffs.try_into().expect("12 coefficients");
        let w = model.drift(&coeffs, &h1_kp.v, &n_kp.v);
        close3(
            "drift_case_rad_per_s",
            n,
            w.into(),
            vec3(o, "drift_case_rad_per_s"),
            1e-18,
        );

        // Triad heading: h1^c from the pickoff through the misalignment, h2^c from the heading.
        let c_c_kn = c_c_kp * c_kn_kp.transpose();
        let inputs = TriadInputs::new(c_c_kn * h1_kn, &h1_i, &H2_INERTIAL, &c_i_h, th, ga).unwrap();
        let got = inputs.heading(k).unwrap();
        let want = num(o, "triad_heading_rad");
        assert!(
            wrap_pi(got - want).abs() < 1e-12,
            "case {n} triad heading {got} vs {want}"
        );
        let off = num(i, "heading_offset_for_h2_rad");
        let got = inputs.heading(k + off).unwrap();
        let want = num(o, "triad_heading_one_iteration_rad");
        assert!(
            wrap_pi(got - want).abs() < 1e-12,
            "case {n} one iteration {got} vs {want}"
        );
        // The fixed point recovers the true heading from the offset guess.
        if lat.abs() < esg_model::triad::MAX_LATITUDE {
            let fp = inputs.heading_fixed_point(k + off).unwrap();
            assert!(
                wrap_pi(fp.heading - k).abs() < 1e-9,
                "case {n} fixed point {fp:?} vs {k}"
            );
        }
    }
}

#[test]
fn sidereal_angle_matches_erfa() {
    let v = vectors();
    for (n, case) in v["sidereal"]["cases"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let t = case["utc_unix_ns"].as_u64().expect("utc_unix_ns");
        let gmst = sidereal_angle(t);
        let era = earth_rotation_angle(t);
        let (wg, we) = (num(case, "gmst_rad"), num(case, "era_rad"));
        assert!(
            wrap_pi(gmst - wg).abs() < 1e-8,
            "case {n}: gmst {gmst} vs {wg}"
        );
        assert!(
            wrap_pi(era - we).abs() < 1e-8,
            "case {n}: era {era} vs {we}"
        );
    }
}

#[test]
fn an_override_naming_a_missing_file_fails_loudly() {
    // This test executable again, one golden test only, with the override set for it alone.
    let missing = concat!(env!("CARGO_TARGET_TMPDIR"), "/no-such-vectors.json");
    let output = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sidereal_angle_matches_erfa",
            "--test-threads",
            "1",
        ])
        .env("SSGC_CONVENTION_VECTORS", missing)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout) + String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "passed with {missing}: {text}");
    assert!(
        text.contains(&format!("golden vectors {missing}: cannot read")),
        "{text}"
    );
}
