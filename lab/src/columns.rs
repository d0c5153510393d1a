//! A CSV file with a header row as named columns of `f64` (the contract's `truth.csv` and
//! `estimate.csv`). A `mode` column may hold mode names (`correction`) or codes; both load as
//! the code.
//!
//! ```
//! use ssgc_lab::columns::Table;
//!
//! let table = Table::from_reader("t_s,mode,k0\n0,calibration,3.7\n1,2,3.71\n".as_bytes(), "x.csv")?;
//! assert_eq!(table.column("t_s")?, &[0.0, 1.0]);
//! assert_eq!(table.column("mode")?, &[1.0, 2.0]);
//! assert!(table.column("k1N").is_err());
//! # Ok::<(), ssgc_lab::columns::TableError>(())
//! ```

use std::path::Path;

use bus_schema::Mode;

/// Why a table could not be loaded or a column is missing.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file could not be opened.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid CSV.
    #[error("{file}: {source}")]
    Csv {
        /// The file.
        file: String,
        /// The cause.
        source: csv::Error,
    },
    /// A cell is not a number.
    #[error("{file}: line {line}, column `{column}`: `{text}` is not a number")]
    NotANumber {
        /// The file.
        file: String,
        /// The 1-based line.
        line: u64,
        /// The column name.
        column: String,
        /// The cell.
        text: String,
    },
    /// A required column is absent.
    #[error("{file}: no column `{column}`")]
    MissingColumn {
        /// The file.
        file: String,
        /// The column name.
        column: String,
    },
}

impl crate::exit::Failure for TableError {}

/// Named columns of numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    file: String,
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Table {
    /// Loads `path`.
    pub fn load(path: &Path) -> Result<Table, TableError> {
        let file = path.display().to_string();
        let reader = std::fs::File::open(path).map_err(|source| TableError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_reader(std::io::BufReader::new(reader), &file)
    }

    /// Reads CSV text; `file` names it in errors.
    pub fn from_reader<R: std::io::Read>(reader: R, file: &str) -> Result<Table, TableError> {
        let csv_error = |source| TableError::Csv {
            file: file.to_owned(),
            source,
        };
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(reader);
        let names: Vec<String> = reader
            .headers()
            .map_err(csv_error)?
            .iter()
            .map(str::to_owned)
            .collect();
        let mut columns = vec![Vec::new(); names.len()];
        for record in reader.records() {
            let record = record.map_err(csv_error)?;
            let line = record.position().map_or(0, |p| p.line());
            for ((cell, column), name) in record.iter().zip(&mut columns).zip(&names) {
                column.push(
                    parse_cell(cell, name).ok_or_else(|| TableError::NotANumber {
                        file: file.to_owned(),
                        line,
                        column: name.clone(),
                        text: cell.to_owned(),
                    })?,
                );
            }
        }
        Ok(Table {
            file: file.to_owned(),
            names,
            columns,
        })
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Result<&[f64], TableError> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
            .ok_or_else(|| TableError::MissingColumn {
                file: self.file.clone(),
                column: name.to_owned(),
            })
    }
}

fn parse_cell(cell: &str, column: &str) -> Option<f64> {
    if let Ok(v) = cell.parse::<f64>() {
        return Some(v);
    }
    if cell.is_empty() {
        return Some(f64::NAN);
    }
    let lower = cell.to_ascii_lowercase();
    match lower.as_str() {
        "nan" => Some(f64::NAN),
        _ if column == "mode" => Mode::from_name(&lower).map(|m| f64::from(m as u32)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_cells_name_line_and_column() {
        let e = Table::from_reader("t_s,k0\n0,1\n1,x\n".as_bytes(), "e.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.csv: line 3, column `k0`: `x` is not a number"
        );
        let t = Table::from_reader("t_s,k0\n0,\n1,NaN\n".as_bytes(), "e.csv").unwrap();
        assert!(t.column("k0").unwrap().iter().all(|v| v.is_nan()));
        assert_eq!(t.len(), 2);
    }
}
