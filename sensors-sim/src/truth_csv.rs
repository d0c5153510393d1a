//! `truth.csv` (ARCHITECTURE.md, *contract*): one row per measurement instant, SI units and
//! radians, coefficients and C_ENH in deg/h, misalignment in rad.
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use sensors_sim::truth::TruthModel;
//! use sensors_sim::truth_csv::{write_truth_header, write_truth_row, TRUTH_CSV_COLUMNS};
//!
//! # let text = r#"
//! # [time]
//! # epoch_utc = "2026-03-20T00:00:00Z"
//! # duration_h = 1
//! # [site]
//! # lat_deg = 59.93
//! # lon_deg = 30.3
//! # [esg]
//! # k0 = 3.7
//! # k1N = 0.1
//! # k2 = -1
//! # k3N = 0.2
//! # k4 = 3.72
//! # k5N = 0.3
//! # mu12 = 0.2
//! # mu23 = 0.2
//! # mu31 = 0.2
//! # nu12 = 0.1
//! # nu23 = 0.1
//! # nu31 = 0.1
//! # "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let truth = TruthModel::new(&scenario);
//! let mut writer = csv::Writer::from_writer(Vec::new());
//! write_truth_header(&mut writer).unwrap();
//! write_truth_row(&mut writer, truth.epoch()).unwrap();
//! let text = String::from_utf8(writer.into_inner().unwrap()).unwrap();
//! assert!(text.starts_with("t_s,heading_rad,"));
//! assert_eq!(text.lines().nth(1).unwrap().split(',').count(), TRUTH_CSV_COLUMNS.len());
//! ```

use std::io::Write;

use esg_model::names::{join, PARAMETER_NAMES};

use crate::truth::TruthEpoch;

/// Number of truth.csv columns.
pub const TRUTH_CSV_LEN: usize = 27;

/// The column names, in the order written.
pub const TRUTH_CSV_COLUMNS: [&str; TRUTH_CSV_LEN] = join(&[
    &[
        "t_s",
        "heading_rad",
        "pitch_rad",
        "roll_rad",
        "lat_rad",
        "lon_rad",
        "h1_x",
        "h1_y",
        "h1_z",
    ],
    &PARAMETER_NAMES,
]);

/// The values of one row, in the order of [`TRUTH_CSV_COLUMNS`].
pub fn truth_csv_record(epoch: &TruthEpoch) -> [f64; TRUTH_CSV_LEN] {
    let mut row = [0.0; TRUTH_CSV_LEN];
    row[..9].copy_from_slice(&[
        epoch.t_s,
        epoch.heading,
        epoch.pitch,
        epoch.roll,
        epoch.lat,
        epoch.lon,
        epoch.h1_inertial.x(),
        epoch.h1_inertial.y(),
        epoch.h1_inertial.z(),
    ]);
    row[9..21].copy_from_slice(&epoch.coefficients_deg_h);
    row[21..24].copy_from_slice(&epoch.misalignment_rad);
    row[24..27].copy_from_slice(&epoch.c_enh_deg_h);
    row
}

/// Writes the header row.
pub fn write_truth_header<W: Write>(writer: &mut csv::Writer<W>) -> csv::Result<()> {
    writer.write_record(TRUTH_CSV_COLUMNS)
}

/// Writes one row (floats in shortest round-trip form, so the file is exact).
pub fn write_truth_row<W: Write>(
    writer: &mut csv::Writer<W>,
    epoch: &TruthEpoch,
) -> csv::Result<()> {
    writer.serialize(truth_csv_record(epoch))
}
