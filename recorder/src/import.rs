//! `ssgc-import`: an instrument log in CSV (one file of ESG samples, one of aiding) into a
//! recording that `ssgc-replay` publishes. The layout is in `docs/recording.md`.
//!
//! Columns are found by their header names (any order, extra columns ignored); every row is
//! parsed, checked with the payload's `validate()`, and must be later than the row before.
//! `seq` counts rows from 0; `publish_mono_ns` is 0 (the replay stamps it). The two streams
//! are merged by `t_ns`, the aiding of an instant before its ESG sample (as the simulator
//! publishes them); `log_time` = `publish_time` = `t_ns`.
//!
//! ```
//! use ssgc_recorder::import::parse_esg;
//!
//! let esg = "t_ns,h1_x,h1_y,h1_z,case_angle_rad,mount_azimuth_rad,mount_tilt_rad,roll_rad,pitch_rad,f_x,f_y,f_z\n\
//!            1000,0,0,1,0.1,0.2,0,0.01,0.02,0,0,-9.81\n";
//! let samples = parse_esg("esg.csv", esg.as_bytes()).unwrap();
//! assert_eq!(samples[0].h1_pickoff, [0.0, 0.0, 1.0]);
//!
//! let bad = esg.replace("0.1,0.2", "0.1,x");
//! let e = parse_esg("esg.csv", bad.as_bytes()).unwrap_err();
//! assert_eq!(e.to_string(), "esg.csv:2: column 6 (mount_azimuth_rad): \"x\" is not a number");
//! ```

use std::io::Read;

use bus_schema::{AidingSample, EsgSample};

use crate::file::Recorded;

/// The columns of the ESG file: `t_ns` (UTC ns), the spin axis in pickoff axes, the case and
/// mount angles, roll and pitch (rad), the specific force in body axes (m/s²).
pub const ESG_COLUMNS: [&str; 12] = [
    "t_ns",
    "h1_x",
    "h1_y",
    "h1_z",
    "case_angle_rad",
    "mount_azimuth_rad",
    "mount_tilt_rad",
    "roll_rad",
    "pitch_rad",
    "f_x",
    "f_y",
    "f_z",
];

/// The columns of the aiding file: `t_ns`, position (rad, rad, m) and its σ (m), the heading
/// and its σ (rad), and `heading_kind`: `reference`, `coarse` or `none`.
pub const AIDING_COLUMNS: [&str; 8] = [
    "t_ns",
    "lat_rad",
    "lon_rad",
    "height_m",
    "position_sigma_m",
    "heading_rad",
    "heading_sigma_rad",
    "heading_kind",
];

/// A row or file that cannot be imported: the file, line and, where it applies, the column.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file cannot be read.
    #[error("{file}: {detail}")]
    Read {
        /// The file.
        file: String,
        /// The cause.
        detail: String,
    },
    /// A required column is missing from the header.
    #[error("{file}:1: column {column:?} missing from the header")]
    MissingColumn {
        /// The file.
        file: String,
        /// The column.
        column: &'static str,
    },
    /// A value that does not parse.
    #[error("{file}:{line}: column {index} ({column}): {problem}")]
    Value {
        /// The file.
        file: String,
        /// The line (1 = header).
        line: u64,
        /// The 1-based column number.
        index: usize,
        /// The column name.
        column: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A row that parses but breaks a rule of the payload or the time order.
    #[error("{file}:{line}: {problem}")]
    Row {
        /// The file.
        file: String,
        /// The line.
        line: u64,
        /// What is wrong.
        problem: String,
    },
}

/// One CSV row, read by required column.
struct Row<'a> {
    record: &'a csv::StringRecord,
    index: &'a [usize],
}

impl Row<'_> {
    /// The 1-based column number and the text of required column `c`.
    fn get(&self, c: usize) -> (usize, &str) {
        (
            self.index[c] + 1,
            self.record.get(self.index[c]).unwrap_or(""),
        )
    }
}

/// Reads the header and the rows, giving each row's line and its values by required column.
fn rows<R: Read>(
    file: &str,
    input: R,
    columns: &'static [&'static str],
    mut each: impl FnMut(u64, &Row<'_>) -> Result<(), ImportError>,
) -> Result<(), ImportError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(input);
    let read_error = |e: csv::Error| ImportError::Read {
        file: file.to_owned(),
        detail: e.to_string(),
    };
    let header = reader.headers().map_err(read_error)?.clone();
    let mut index = Vec::with_capacity(columns.len());
    for &column in columns {
        let i = header
            .iter()
            .position(|h| h == column)
            .ok_or(ImportError::MissingColumn {
                file: file.to_owned(),
                column,
            })?;
        index.push(i);
    }
    for record in reader.records() {
        let record = record.map_err(read_error)?;
        let line = record.position().map_or(0, |p| p.line());
        each(
            line,
            &Row {
                record: &record,
                index: &index,
            },
        )?;
    }
    Ok(())
}

fn number<T: std::str::FromStr>(
    file: &str,
    line: u64,
    columns: &'static [&'static str],
    c: usize,
    row: &Row<'_>,
) -> Result<T, ImportError> {
    let (index, text) = row.get(c);
    text.parse().map_err(|_| ImportError::Value {
        file: file.to_owned(),
        line,
        index,
        column: columns[c],
        problem: if text.is_empty() {
            "empty".to_owned()
        } else {
            format!("{text:?} is not a number")
        },
    })
}

fn later(file: &str, line: u64, t_ns: u64, last: &mut Option<u64>) -> Result<(), ImportError> {
    if let Some(prev) = *last {
        if t_ns <= prev {
            return Err(ImportError::Row {
                file: file.to_owned(),
                line,
                problem: format!("t_ns {t_ns} is not later than the row before ({prev})"),
            });
        }
    }
    *last = Some(t_ns);
    Ok(())
}

/// Parses an ESG file.
pub fn parse_esg<R: Read>(file: &str, input: R) -> Result<Vec<EsgSample>, ImportError> {
    let cols: &'static [&'static str] = &ESG_COLUMNS;
    let mut out = Vec::new();
    let mut last = None;
    rows(file, input, cols, |line, row| {
        let f = |c| number::<f64>(file, line, cols, c, row);
        let t_ns = number::<u64>(file, line, cols, 0, row)?;
        let sample = EsgSample {
            seq: out.len() as u64,
            t_ns,
            publish_mono_ns: 0,
            h1_pickoff: [f(1)?, f(2)?, f(3)?],
            case_angle_rad: f(4)?,
            mount_azimuth_rad: f(5)?,
            mount_tilt_rad: f(6)?,
            roll_rad: f(7)?,
            pitch_rad: f(8)?,
            specific_force_mps2: [f(9)?, f(10)?, f(11)?],
            flags: 0,
            reserved: 0,
        };
        sample.validate().map_err(|e| ImportError::Row {
            file: file.to_owned(),
            line,
            problem: e.to_string(),
        })?;
        later(file, line, t_ns, &mut last)?;
        out.push(sample);
        Ok(())
    })?;
    Ok(out)
}

/// Parses an aiding file.
pub fn parse_aiding<R: Read>(file: &str, input: R) -> Result<Vec<AidingSample>, ImportError> {
    let cols: &'static [&'static str] = &AIDING_COLUMNS;
    let mut out = Vec::new();
    let mut last = None;
    rows(file, input, cols, |line, row| {
        let f = |c| number::<f64>(file, line, cols, c, row);
        let t_ns = number::<u64>(file, line, cols, 0, row)?;
        let (index, kind) = row.get(7);
        let heading_flag = match kind {
            "reference" => AidingSample::REF_HEADING_VALID,
            "coarse" => AidingSample::COARSE_HEADING_VALID,
            "none" => 0,
            other => {
                return Err(ImportError::Value {
                    file: file.to_owned(),
                    line,
                    index,
                    column: cols[7],
                    problem: format!("{other:?} is not reference, coarse or none"),
                })
            }
        };
        let sample = AidingSample {
            seq: out.len() as u64,
            t_ns,
            publish_mono_ns: 0,
            lat_rad: f(1)?,
            lon_rad: f(2)?,
            height_m: f(3)?,
            position_sigma_m: f(4)?,
            ref_heading_rad: f(5)?,
            ref_heading_sigma_rad: f(6)?,
            velocity_north_mps: 0.0,
            velocity_east_mps: 0.0,
            flags: AidingSample::POSITION_VALID | heading_flag,
            reserved: 0,
        };
        sample.validate().map_err(|e| ImportError::Row {
            file: file.to_owned(),
            line,
            problem: e.to_string(),
        })?;
        later(file, line, t_ns, &mut last)?;
        out.push(sample);
        Ok(())
    })?;
    Ok(out)
}

/// The two streams in publication order: by `t_ns`, aiding first at equal times.
pub fn merge(esg: &[EsgSample], aiding: &[AidingSample]) -> Vec<Recorded> {
    let mut out = Vec::with_capacity(esg.len() + aiding.len());
    let (mut i, mut j) = (0, 0);
    while i < esg.len() || j < aiding.len() {
        let take_aiding = j < aiding.len() && (i == esg.len() || aiding[j].t_ns <= esg[i].t_ns);
        if take_aiding {
            out.push(Recorded::Aiding(aiding[j]));
            j += 1;
        } else {
            out.push(Recorded::Esg(esg[i]));
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const ESG: &str = "t_ns,h1_x,h1_y,h1_z,case_angle_rad,mount_azimuth_rad,mount_tilt_rad,roll_rad,pitch_rad,f_x,f_y,f_z\n";
    const AIDING: &str =
        "t_ns,lat_rad,lon_rad,height_m,position_sigma_m,heading_rad,heading_sigma_rad,heading_kind\n";

    #[test]
    fn a_malformed_row_is_named_by_line_and_column() {
        let text = format!("{ESG}10,0,0,1,0,0,0,0,0,0,0,-9.8\n20,0,0,1,0,0,0,0,,0,0,-9.8\n");
        let e = parse_esg("e.csv", text.as_bytes()).unwrap_err();
        assert_eq!(e.to_string(), "e.csv:3: column 9 (pitch_rad): empty");
        let text = format!("{AIDING}10,1,0.5,0,10,0.5,0.003,gps\n");
        let e = parse_aiding("a.csv", text.as_bytes()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a.csv:2: column 8 (heading_kind): \"gps\" is not reference, coarse or none"
        );
        let text = "t_ns,h1_x\n1,2\n";
        let e = parse_esg("e.csv", text.as_bytes()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.csv:1: column \"h1_y\" missing from the header"
        );
    }

    #[test]
    fn rows_must_be_valid_and_in_time_order() {
        let text = format!("{ESG}10,0,0,2,0,0,0,0,0,0,0,-9.8\n");
        let e = parse_esg("e.csv", text.as_bytes()).unwrap_err();
        assert!(e.to_string().starts_with("e.csv:2: "), "{e}");
        let text = format!("{ESG}10,0,0,1,0,0,0,0,0,0,0,-9.8\n10,0,0,1,0,0,0,0,0,0,0,-9.8\n");
        let e = parse_esg("e.csv", text.as_bytes()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.csv:3: t_ns 10 is not later than the row before (10)"
        );
    }

    #[test]
    fn aiding_of_an_instant_goes_before_its_esg_sample() {
        let esg = parse_esg(
            "e.csv",
            format!("{ESG}10,0,0,1,0,0,0,0,0,0,0,-9.8\n20,0,0,1,0,0,0,0,0,0,0,-9.8\n").as_bytes(),
        )
        .unwrap();
        let aiding = parse_aiding(
            "a.csv",
            format!("{AIDING}20,1,0.5,0,10,0.5,0.003,reference\n").as_bytes(),
        )
        .unwrap();
        assert!(aiding[0].has(AidingSample::REF_HEADING_VALID | AidingSample::POSITION_VALID));
        let kinds: Vec<_> = merge(&esg, &aiding).iter().map(|r| r.kind()).collect();
        use crate::topics::Kind::{Aiding, Esg};
        assert_eq!(kinds, [Esg, Aiding, Esg]);
    }
}
