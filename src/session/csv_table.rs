//! The CSV plumbing the three session tables share: header reading, rows
//! with their 1-based line numbers and field-count check, and the field
//! parsers whose errors name file, line and column. Private to the module so
//! that every table reports faults the same way.

use std::io::Read;
use std::path::{Path, PathBuf};

use csv::{ByteRecord, ReaderBuilder};

use super::error::SessionError;

/// Longest slice of an offending field quoted back in an error message; a
/// binary file must not produce a megabyte-long message.
const MAX_QUOTED: usize = 40;

/// A CSV file being read row by row.
pub(crate) struct CsvTable<R: Read> {
    reader: csv::Reader<R>,
    path: PathBuf,
    header: Vec<String>,
    record: ByteRecord,
    line: u64,
}

impl<R: Read> CsvTable<R> {
    /// Reads the header line. The header is decoded as UTF-8 (a leading BOM
    /// is dropped, since spreadsheet exports add one); rows stay bytes.
    pub(crate) fn open(source: R, path: &Path) -> Result<Self, SessionError> {
        // Flexible: the field count is checked here, to report it with the
        // line in the session's words rather than csv's.
        let mut reader = ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(source);
        let path = path.to_path_buf();
        let mut record = ByteRecord::new();
        let got = reader
            .read_byte_record(&mut record)
            .map_err(|e| csv_error(&path, e))?;
        if !got {
            return Err(SessionError::EmptyFile { path });
        }
        let mut header = Vec::with_capacity(record.len());
        for (i, field) in record.iter().enumerate() {
            let field = if i == 0 {
                field.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(field)
            } else {
                field
            };
            header.push(String::from_utf8_lossy(field).into_owned());
        }
        Ok(Self {
            reader,
            path,
            header,
            record,
            line: 1,
        })
    }

    pub(crate) fn header(&self) -> &[String] {
        &self.header
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Advances to the next row; `false` at the end. A row whose field
    /// count differs from the header's is an error.
    pub(crate) fn next_row(&mut self) -> Result<bool, SessionError> {
        let got = self
            .reader
            .read_byte_record(&mut self.record)
            .map_err(|e| csv_error(&self.path, e))?;
        if !got {
            return Ok(false);
        }
        self.line = self
            .record
            .position()
            .map(|p| p.line())
            .unwrap_or(self.line + 1);
        if self.record.len() != self.header.len() {
            return Err(SessionError::WrongColumnCount {
                path: self.path.clone(),
                line: self.line,
                expected: self.header.len(),
                found: self.record.len(),
            });
        }
        Ok(true)
    }

    /// The 1-based line of the current row.
    pub(crate) fn line(&self) -> u64 {
        self.line
    }

    /// The raw bytes of field `i` of the current row.
    pub(crate) fn raw(&self, i: usize) -> &[u8] {
        self.record.get(i).unwrap_or(b"")
    }

    /// A field that must be a finite number.
    pub(crate) fn finite(&self, i: usize) -> Result<f64, SessionError> {
        match self.number(i)? {
            None => Err(SessionError::EmptyField {
                path: self.path.clone(),
                line: self.line,
                column: self.column(i),
            }),
            Some(v) if !v.is_finite() => Err(self.non_finite(i)),
            Some(v) => Ok(v),
        }
    }

    /// A field that may be empty or NaN (both read as NaN: a gap), but never
    /// infinite and never a non-number.
    pub(crate) fn finite_or_gap(&self, i: usize) -> Result<f64, SessionError> {
        match self.number(i)? {
            None => Ok(f64::NAN),
            Some(v) if v.is_infinite() => Err(self.non_finite(i)),
            Some(v) => Ok(v),
        }
    }

    /// Field `i` as a number, `None` when empty. Any text that is not a
    /// number (std's grammar: decimal, exponent, `nan`, `inf`) is an error.
    pub(crate) fn number(&self, i: usize) -> Result<Option<f64>, SessionError> {
        let raw = self.raw(i);
        if raw.is_empty() {
            return Ok(None);
        }
        std::str::from_utf8(raw)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .map(Some)
            .ok_or_else(|| SessionError::NotANumber {
                path: self.path.clone(),
                line: self.line,
                column: self.column(i),
                value: self.quoted(i),
            })
    }

    pub(crate) fn non_finite(&self, i: usize) -> SessionError {
        SessionError::NonFinite {
            path: self.path.clone(),
            line: self.line,
            column: self.column(i),
            value: self.quoted(i),
        }
    }

    /// Field `i` as text for an error message, cut short if long.
    pub(crate) fn quoted(&self, i: usize) -> String {
        let raw = self.raw(i);
        let cut = &raw[..raw.len().min(MAX_QUOTED)];
        let mut s = String::from_utf8_lossy(cut).into_owned();
        if raw.len() > MAX_QUOTED {
            s.push_str("...");
        }
        s
    }

    pub(crate) fn column(&self, i: usize) -> String {
        self.header
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("#{}", i + 1))
    }

    /// A time that must be finite and strictly after `previous`.
    pub(crate) fn time_after(&self, i: usize, previous: Option<f64>) -> Result<f64, SessionError> {
        let t = self.finite(i)?;
        match previous {
            // Equal times are rejected too: consumers divide by the step.
            Some(p) if t <= p => Err(SessionError::NonIncreasingTime {
                path: self.path.clone(),
                line: self.line,
                previous: p,
                found: t,
            }),
            _ => Ok(t),
        }
    }
}

/// Compares a header with the exact expected column list, naming the first
/// column that differs.
pub(crate) fn expect_header(
    path: &Path,
    found: &[String],
    expected: &[String],
) -> Result<(), SessionError> {
    if found == expected {
        return Ok(());
    }
    let detail = match found.iter().zip(expected).position(|(f, e)| f != e) {
        Some(i) => format!(
            "column {} is '{}', expected '{}'",
            i + 1,
            found[i],
            expected[i]
        ),
        None if found.len() < expected.len() => format!(
            "{} columns, expected {}; first missing is '{}'",
            found.len(),
            expected.len(),
            expected[found.len()]
        ),
        None => format!(
            "{} columns, expected {}; first extra is '{}'",
            found.len(),
            expected.len(),
            found[expected.len()]
        ),
    };
    Err(SessionError::HeaderMismatch {
        path: path.to_path_buf(),
        detail,
        expected: expected.join(","),
        found: found.join(","),
    })
}

fn csv_error(path: &Path, e: csv::Error) -> SessionError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(source) => SessionError::Io {
            path: path.to_path_buf(),
            source,
        },
        kind => SessionError::Csv {
            path: path.to_path_buf(),
            line,
            message: format!("{kind:?}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> CsvTable<&[u8]> {
        CsvTable::open(text.as_bytes(), Path::new("t.csv")).expect("header")
    }

    #[test]
    fn lines_are_one_based_with_the_header_on_line_1() {
        let mut t = table("a,b\n1,2\n\n3,4\n");
        assert!(t.next_row().unwrap());
        assert_eq!(t.line(), 2);
        assert!(t.next_row().unwrap());
        // The blank line is skipped, but the line count stays true.
        assert_eq!(t.line(), 4);
        assert!(!t.next_row().unwrap());
    }

    #[test]
    fn bom_and_crlf_are_accepted() {
        let mut t = table("\u{feff}a,b\r\n1,2\r\n");
        assert_eq!(t.header(), ["a", "b"]);
        assert!(t.next_row().unwrap());
        assert_eq!(t.finite(1).unwrap(), 2.0);
    }

    #[test]
    fn long_garbage_is_quoted_short() {
        let long = "x".repeat(500);
        let mut t = table(&format!("a\n{long}\n"));
        assert!(t.next_row().unwrap());
        let msg = t.finite(0).unwrap_err().to_string();
        assert!(msg.len() < 200, "{msg}");
    }
}
