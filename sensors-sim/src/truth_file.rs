//! `--truth-csv PATH`: the contract columns of [`sensors_sim::truth_csv`] plus `t_ns` (the
//! absolute UTC ns of the row, so that files can be joined exactly), one row per measurement
//! instant, flushed at exit.
//!
//! ```text
//! t_s,heading_rad,…,c_h,t_ns
//! 0.0,0.5235987755982988,…,0.02,1773964800000000000
//! ```

use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::truth::TruthEpoch;
use crate::truth_csv::{truth_csv_record, TRUTH_CSV_COLUMNS};

/// Name of the extra column.
pub const T_NS_COLUMN: &str = "t_ns";

/// Why the truth file failed.
#[derive(Debug, thiserror::Error)]
pub enum TruthFileError {
    /// The file could not be created.
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A row could not be written or the file flushed.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
}

/// An open truth.csv.
pub struct TruthFile {
    writer: csv::Writer<BufWriter<File>>,
    path: PathBuf,
    /// Formatting buffer of one field (no allocation per row).
    field: String,
}

impl TruthFile {
    /// Creates (truncates) the file and writes the header.
    pub fn create(path: &Path) -> Result<TruthFile, TruthFileError> {
        let file = File::create(path).map_err(|source| TruthFileError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mut this = TruthFile {
            writer: csv::Writer::from_writer(BufWriter::new(file)),
            path: path.to_path_buf(),
            field: String::with_capacity(32),
        };
        let header = TRUTH_CSV_COLUMNS.iter().copied().chain([T_NS_COLUMN]);
        this.writer
            .write_record(header)
            .map_err(|source| this.error(source))?;
        Ok(this)
    }

    /// Writes the row of `epoch` (floats in shortest round-trip form).
    pub fn write(&mut self, epoch: &TruthEpoch) -> Result<(), TruthFileError> {
        for value in truth_csv_record(epoch) {
            self.field.clear();
            // Debug is Rust's shortest round-trip form: exact on reading back.
            let _ = write!(self.field, "{value:?}");
            self.writer
                .write_field(&self.field)
                .map_err(|source| Self::error_at(&self.path, source))?;
        }
        self.writer
            .write_record([epoch.t_ns.to_string()])
            .map_err(|source| Self::error_at(&self.path, source))?;
        Ok(())
    }

    /// Flushes everything to the file.
    pub fn flush(&mut self) -> Result<(), TruthFileError> {
        self.writer
            .flush()
            .map_err(|source| Self::error_at(&self.path, csv::Error::from(source)))
    }

    fn error(&self, source: csv::Error) -> TruthFileError {
        Self::error_at(&self.path, source)
    }

    fn error_at(path: &Path, source: csv::Error) -> TruthFileError {
        TruthFileError::Write {
            path: path.to_path_buf(),
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::truth::TruthModel;

    #[test]
    fn rows_carry_the_contract_columns_and_t_ns_exactly() {
        let scenario = Scenario::from_toml_str(include_str!("../tests/data/short.toml")).unwrap();
        let mut truth = TruthModel::new(&scenario);
        let dir = std::env::temp_dir().join(format!("ssgc-sim-truth-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("truth.csv");
        let mut file = TruthFile::create(&path).unwrap();
        file.write(truth.epoch()).unwrap();
        let second = *truth.step();
        file.write(&second).unwrap();
        file.flush().unwrap();

        let mut reader = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header.len(), TRUTH_CSV_COLUMNS.len() + 1);
        assert_eq!(header.last().unwrap(), T_NS_COLUMN);
        let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 2);
        let t_ns: u64 = rows[1][TRUTH_CSV_COLUMNS.len()].parse().unwrap();
        assert_eq!(t_ns, second.t_ns);
        let record = truth_csv_record(&second);
        for (i, expected) in record.iter().enumerate() {
            assert_eq!(
                rows[1][i].parse::<f64>().unwrap(),
                *expected,
                "{}",
                header[i]
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
