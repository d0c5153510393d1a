//! `--estimate-csv PATH`: the estimate at the measurement rate, one row at each step that
//! applied an aiding message (in INIT too, with a NaN heading), in the columns of
//! ARCHITECTURE.md (*contract*) plus `t_ns`:
//!
//! `t_s, t_ns, mode, heading_rad, heading_sigma_rad, h1_x, h1_y, h1_z, k0 … nu31, delta1..3,
//! c_e, c_n, c_h, sigma_<each of those 18>, z1, z2, nis, degraded, roll_rad, pitch_rad,
//! sigma_roll_rad, sigma_pitch_rad`
//!
//! - `t_s`: seconds since the first ESG sample the service saw, which is the scenario epoch
//!   when the service starts before the simulator; `t_ns`: the sample's absolute UTC ns, for
//!   exact joins with `truth.csv`.
//! - `mode`: the mode code (0 init, 1 calibration, 2 correction), so every column is numeric.
//! - `nis`: of the last update; `degraded`: 1 when the row's heading was HEADING_DEGRADED, 2
//!   when the triad was degraded and the IMU carried the heading (VALID, `HEADING_FROM_IMU`,
//!   docs/vertical.md §11), else 0.
//! - `roll_rad` … `sigma_pitch_rad`: the vertical the step used (docs/vertical.md); last, so
//!   that a reader of the older 48-column files finds every other column where it was.
//! - Numbers in shortest round-trip form (the file is exact), exponent notation outside
//!   [1e-5, 1e16).
//!
//! Rows are formatted in stack buffers (no allocation per row beyond the writer's buffer),
//! flushed every [`FLUSH_INTERVAL_NS`] and at exit.
//!
//! ```
//! use ssgc_service::files::estimate_csv::COLUMNS;
//! assert_eq!(COLUMNS.len(), 52);
//! assert_eq!(&COLUMNS[..3], &["t_s", "t_ns", "mode"]);
//! assert_eq!(COLUMNS[26], "sigma_k0");
//! ```

use core::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};

use crate::core::estimator::EstimateSnapshot;
use crate::core::inputs::VerticalSolution;
use esg_model::names::{join, PARAMETER_NAMES};

/// Column names, in the order written.
pub const COLUMNS: [&str; 52] = join(&[
    &[
        "t_s",
        "t_ns",
        "mode",
        "heading_rad",
        "heading_sigma_rad",
        "h1_x",
        "h1_y",
        "h1_z",
    ],
    &PARAMETER_NAMES,
    &esg_model::parameter_names!("sigma_"),
    &["z1", "z2", "nis", "degraded"],
    &VERTICAL_COLUMNS,
]);

/// The vertical's columns, at the end of [`COLUMNS`] (files written before them end at
/// `degraded`).
pub const VERTICAL_COLUMNS: [&str; 4] =
    ["roll_rad", "pitch_rad", "sigma_roll_rad", "sigma_pitch_rad"];

/// How often buffered rows are flushed, monotonic ns.
pub const FLUSH_INTERVAL_NS: u64 = 10_000_000_000;

/// Why the estimate file failed.
#[derive(Debug, thiserror::Error)]
pub enum EstimateCsvError {
    /// The file could not be created (or its header written).
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
    /// A row could not be written or the file flushed.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// One row: the time, mode and heading of the step, and the estimate after it.
#[derive(Debug, Clone, Copy)]
pub struct EstimateRow<'a> {
    /// Seconds since the first ESG sample.
    pub t_s: f64,
    /// The sample's UTC ns.
    pub t_ns: u64,
    /// Mode code.
    pub mode: u32,
    /// Heading, rad (NaN without one).
    pub heading: f64,
    /// Its σ, rad.
    pub heading_sigma: f64,
    /// The heading was degraded (HEADING_DEGRADED, not VALID).
    pub degraded: bool,
    /// The triad was degraded and the IMU carried the heading (VALID, `HEADING_FROM_IMU`).
    pub carried: bool,
    /// The vertical of the step.
    pub vertical: VerticalSolution,
    /// The estimate.
    pub snapshot: &'a EstimateSnapshot,
}

/// The open estimate file.
pub struct EstimateCsv {
    writer: csv::Writer<File>,
    path: PathBuf,
    last_flush_ns: u64,
}

impl EstimateCsv {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: &Path, now_ns: u64) -> Result<EstimateCsv, EstimateCsvError> {
        let create = |source| EstimateCsvError::Create {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = csv::Writer::from_path(path).map_err(create)?;
        writer.write_record(COLUMNS).map_err(create)?;
        writer.flush().map_err(|e| create(e.into()))?;
        Ok(EstimateCsv {
            writer,
            path: path.to_path_buf(),
            last_flush_ns: now_ns,
        })
    }

    /// Appends one row (buffered).
    pub fn write(&mut self, row: &EstimateRow<'_>) -> Result<(), EstimateCsvError> {
        let s = row.snapshot;
        let mut field = Field::default();
        self.put(field.float(row.t_s))?;
        self.put(field.integer(row.t_ns))?;
        self.put(field.integer(u64::from(row.mode)))?;
        self.put(field.float(row.heading))?;
        self.put(field.float(row.heading_sigma))?;
        let values = [&s.spin_axis[..], &s.coefficients, &s.misalignment, &s.c_enh];
        let sigmas = [
            &s.coefficient_sigmas[..],
            &s.misalignment_sigmas,
            &s.c_enh_sigmas,
        ];
        for x in values.into_iter().chain(sigmas).flatten() {
            self.put(field.float(*x))?;
        }
        for z in s.innovations {
            self.put(field.float(z))?;
        }
        self.put(field.float(s.nis))?;
        let degraded = if row.carried {
            2
        } else {
            u64::from(row.degraded)
        };
        self.put(field.integer(degraded))?;
        let v = &row.vertical;
        for x in [v.roll, v.pitch, v.sigma_roll, v.sigma_pitch] {
            self.put(field.float(x))?;
        }
        self.writer
            .write_record(None::<&[u8]>)
            .map_err(|e| self.error(e.into()))
    }

    /// Flushes when [`FLUSH_INTERVAL_NS`] passed since the last flush.
    pub fn flush_if_due(&mut self, now_ns: u64) -> Result<(), EstimateCsvError> {
        if now_ns.saturating_sub(self.last_flush_ns) < FLUSH_INTERVAL_NS {
            return Ok(());
        }
        self.last_flush_ns = now_ns;
        self.flush()
    }

    /// Writes the buffered rows to the file.
    pub fn flush(&mut self) -> Result<(), EstimateCsvError> {
        self.writer.flush().map_err(|e| self.error(e))
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn put(&mut self, bytes: &[u8]) -> Result<(), EstimateCsvError> {
        self.writer
            .write_field(bytes)
            .map_err(|e| self.error(e.into()))
    }

    fn error(&self, source: std::io::Error) -> EstimateCsvError {
        EstimateCsvError::Write {
            path: self.path.clone(),
            source,
        }
    }
}

/// A stack buffer for one formatted number (40 bytes hold any f64 as written here).
struct Field {
    buf: [u8; 40],
    len: usize,
}

impl Default for Field {
    fn default() -> Self {
        Self {
            buf: [0; 40],
            len: 0,
        }
    }
}

impl Field {
    fn float(&mut self, x: f64) -> &[u8] {
        self.len = 0;
        // Writing into the fixed buffer cannot fail for these formats (≤ 25 bytes).
        let _ = if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&x.abs()) {
            write!(self, "{x}")
        } else {
            write!(self, "{x:e}")
        };
        &self.buf[..self.len]
    }

    fn integer(&mut self, n: u64) -> &[u8] {
        self.len = 0;
        let _ = write!(self, "{n}");
        &self.buf[..self.len]
    }
}

impl core::fmt::Write for Field {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        if end > self.buf.len() {
            return Err(core::fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::estimator::{Mode, Prior};

    #[test]
    fn rows_round_trip_exactly() {
        let p = Prior::default();
        let snapshot = EstimateSnapshot {
            mode: Mode::Correction,
            spin_axis: [1e-7, -0.25, -0.968_245_836_551_854_2],
            coefficients: [
                3.7, 0.1, -1.0, 0.2, 3.72, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, -1e-300,
            ],
            coefficient_sigmas: p.coefficient_sigmas,
            misalignment: [0.0029, -f64::MIN_POSITIVE, 1e16],
            misalignment_sigmas: p.misalignment_sigmas,
            c_enh: [0.01, -0.01, 0.02],
            c_enh_sigmas: p.c_enh_sigmas,
            innovations: [f64::NAN, -1.5e-12],
            nis: f64::NAN,
            gated: 0,
            updates: 3,
        };
        let path = std::env::temp_dir().join(format!("ssgc-estimate-{}.csv", std::process::id()));
        let mut csv = EstimateCsv::create(&path, 0).unwrap();
        let row = EstimateRow {
            t_s: 3600.0,
            t_ns: 1_773_968_400_000_000_000,
            mode: 2,
            heading: 0.523_598_775_598_298_8,
            heading_sigma: 2.9e-6,
            degraded: false,
            carried: false,
            vertical: VerticalSolution {
                roll: -0.087_266_462_599_716_48,
                pitch: 0.017_453_292_519_943_295,
                sigma_roll: 1.454_441_043_328_608_e-4,
                sigma_pitch: 2.5e-6,
            },
            snapshot: &snapshot,
        };
        csv.write(&row).unwrap();
        csv.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), COLUMNS.join(","));
        let fields: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(fields.len(), COLUMNS.len());
        let get = |name: &str| fields[COLUMNS.iter().position(|c| *c == name).unwrap()];
        assert_eq!(get("t_ns"), "1773968400000000000");
        assert_eq!(get("mode"), "2");
        assert_eq!(get("heading_rad").parse::<f64>().unwrap(), row.heading);
        assert_eq!(get("h1_x"), "1e-7");
        assert_eq!(get("nu31").parse::<f64>().unwrap(), -1e-300);
        assert_eq!(get("delta2").parse::<f64>().unwrap(), -f64::MIN_POSITIVE);
        assert_eq!(get("delta3").parse::<f64>().unwrap(), 1e16);
        assert_eq!(get("k4"), "3.72");
        assert_eq!(get("z1"), "NaN");
        assert_eq!(get("z2").parse::<f64>().unwrap(), -1.5e-12);
        assert_eq!(get("degraded"), "0");
        assert_eq!(&COLUMNS[48..], &VERTICAL_COLUMNS);
        assert_eq!(get("roll_rad").parse::<f64>().unwrap(), row.vertical.roll);
        assert_eq!(get("pitch_rad").parse::<f64>().unwrap(), row.vertical.pitch);
        let sigma_roll = get("sigma_roll_rad").parse::<f64>().unwrap();
        assert_eq!(sigma_roll, row.vertical.sigma_roll);
        assert_eq!(get("sigma_pitch_rad"), "2.5e-6");
        assert!(lines.next().is_none());
    }
}
