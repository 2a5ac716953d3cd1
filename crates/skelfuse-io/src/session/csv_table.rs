//! The CSV plumbing the session tables share: header reading, rows with
//! their true 1-based line numbers and field-count check, and the field
//! parsers whose errors name file, line and column. Crate-visible so that
//! the `formats` readers report faults exactly as the session readers do.
//!
//! The session tables are plain numbers separated by commas, so rows are
//! split here rather than by the `csv` crate: its record positions count
//! lines from where scanning resumed, so after a blank line every reported
//! line would be off by one, and exact lines are the point of these
//! readers. No quoting is recognised: a quoted number is "not a number",
//! which is what the format says it is. Blank lines carry nothing and are
//! skipped (their lines still count); CRLF ends and a leading UTF-8 BOM are
//! accepted, being invisible in most editors.
//!
//! A table reads its file in chunks of whole lines and splits the lines
//! where they lie, none copied; a chunk of valid UTF-8 (every session
//! file's) is checked once, not field by field. Reading is a seventh of a
//! long session's `fuse`, and a chunk at a time keeps a session's files
//! (read side by side) from being held whole.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::error::SessionError;

/// Longest slice of an offending field quoted back in an error message; a
/// binary file must not produce a megabyte-long message.
const MAX_QUOTED: usize = 40;

/// A CSV file being read row by row.
pub(crate) struct CsvTable<R: Read> {
    source: R,
    /// Whether `source` has given all it has.
    ended: bool,
    path: PathBuf,
    header: Vec<String>,
    /// The chunk of whole lines being read.
    text: Text,
    /// What the last read gave after the chunk's last line end: the start
    /// of the next chunk's first line.
    carry: Vec<u8>,
    /// Where the next line starts in `text`.
    next: usize,
    /// The current row's bytes in `text`, line end removed.
    row: (usize, usize),
    /// `(start, end)` of each field of the current row in `text`.
    fields: Vec<(usize, usize)>,
    line: u64,
    separator: u8,
    /// The preamble's lines, prefix removed.
    preamble: Vec<String>,
}

/// Bytes read from the file at a time: far more than a line, far less
/// than a long session's file.
const CHUNK: u64 = 1 << 20;

/// A chunk's bytes, as text when they are valid UTF-8.
enum Text {
    Utf8(String),
    Bytes(Vec<u8>),
}

impl Text {
    fn bytes(&self) -> &[u8] {
        match self {
            Text::Utf8(s) => s.as_bytes(),
            Text::Bytes(b) => b,
        }
    }

    /// Bytes `a..b` as text, if they are.
    fn str(&self, (a, b): (usize, usize)) -> Option<&str> {
        match self {
            Text::Utf8(s) => s.get(a..b),
            Text::Bytes(bytes) => std::str::from_utf8(bytes.get(a..b)?).ok(),
        }
    }

    fn into_bytes(self) -> Vec<u8> {
        match self {
            Text::Utf8(s) => s.into_bytes(),
            Text::Bytes(b) => b,
        }
    }
}

/// How a device's export differs from the session tables: its field
/// separator, and the prefix of the note lines some exporters (Xsens MT
/// Manager: `// Update Rate: 100.0Hz`) put before the header.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dialect {
    pub separator: u8,
    pub preamble: Option<&'static [u8]>,
}

impl Dialect {
    /// The session format's: commas, the header on line 1.
    pub(crate) const SESSION: Dialect = Dialect {
        separator: b',',
        preamble: None,
    };
}

impl<R: Read> CsvTable<R> {
    /// Reads the header, which must be line 1.
    pub(crate) fn open(source: R, path: &Path) -> Result<Self, SessionError> {
        Self::open_with(source, path, Dialect::SESSION)
    }

    /// Reads the header, the first line after the dialect's preamble lines,
    /// which are returned by [`CsvTable::preamble`].
    pub(crate) fn open_with(
        source: R,
        path: &Path,
        dialect: Dialect,
    ) -> Result<Self, SessionError> {
        let mut table = Self {
            source,
            ended: false,
            path: path.to_path_buf(),
            header: Vec::new(),
            text: Text::Bytes(Vec::new()),
            carry: Vec::new(),
            next: 0,
            row: (0, 0),
            fields: Vec::new(),
            line: 0,
            separator: dialect.separator,
            preamble: Vec::new(),
        };
        loop {
            if !table.read_line()? {
                return Err(SessionError::EmptyFile { path: table.path });
            }
            let line = table.current();
            match dialect.preamble {
                Some(prefix) if line.starts_with(prefix) => table
                    .preamble
                    .push(String::from_utf8_lossy(&line[prefix.len()..]).into_owned()),
                _ => break,
            }
        }
        let bom: &[u8] = b"\xEF\xBB\xBF";
        let skip = if table.current().starts_with(bom) {
            bom.len()
        } else {
            0
        };
        let row_start = table.row.0;
        if let Some(first) = table.fields.first_mut() {
            first.0 = first.0.max(row_start + skip);
        }
        table.header = (0..table.fields.len())
            .map(|i| String::from_utf8_lossy(table.raw(i)).into_owned())
            .collect();
        Ok(table)
    }

    pub(crate) fn preamble(&self) -> &[String] {
        &self.preamble
    }

    pub(crate) fn header(&self) -> &[String] {
        &self.header
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// The current line's bytes, line end removed.
    fn current(&self) -> &[u8] {
        &self.text.bytes()[self.row.0..self.row.1]
    }

    /// Moves to the next physical line and splits it into `fields`;
    /// `false` at the end.
    fn read_line(&mut self) -> Result<bool, SessionError> {
        let (start, mut end, next) = loop {
            let (bytes, start) = (self.text.bytes(), self.next);
            if let Some(n) = memchr::memchr(b'\n', &bytes[start..]) {
                break (start, start + n, start + n + 1);
            }
            // A last line without its line end: only in the file's last chunk.
            if start < bytes.len() {
                break (start, bytes.len(), bytes.len());
            }
            if self.ended {
                return Ok(false);
            }
            self.refill()?;
        };
        let bytes = self.text.bytes();
        if end > start && bytes[end - 1] == b'\r' {
            end -= 1;
        }
        self.line += 1;
        self.next = next;
        self.row = (start, end);
        self.fields.clear();
        let mut from = start;
        for (at, &b) in bytes[start..end].iter().enumerate() {
            if b == self.separator {
                self.fields.push((from, start + at));
                from = start + at + 1;
            }
        }
        self.fields.push((from, end));
        Ok(true)
    }

    /// The next chunk of whole lines, once every line of this one is
    /// read; its room is the old chunk's.
    fn refill(&mut self) -> Result<(), SessionError> {
        let mut bytes = std::mem::replace(&mut self.text, Text::Bytes(Vec::new())).into_bytes();
        bytes.clear();
        bytes.append(&mut self.carry);
        loop {
            let before = bytes.len();
            let read = (&mut self.source)
                .take(CHUNK)
                .read_to_end(&mut bytes)
                .map_err(|source| SessionError::Io {
                    path: self.path.clone(),
                    source,
                })?;
            if read == 0 {
                self.ended = true;
                break;
            }
            // A line longer than a chunk reads on to its end.
            if memchr::memchr(b'\n', &bytes[before..]).is_some() {
                break;
            }
        }
        if !self.ended {
            let cut = memchr::memrchr(b'\n', &bytes).map_or(bytes.len(), |i| i + 1);
            self.carry.extend_from_slice(&bytes[cut..]);
            bytes.truncate(cut);
        }
        self.text = match String::from_utf8(bytes) {
            Ok(text) => Text::Utf8(text),
            Err(e) => Text::Bytes(e.into_bytes()),
        };
        self.next = 0;
        Ok(())
    }

    /// Advances to the next row; `false` at the end. A row whose field
    /// count differs from the header's is an error.
    pub(crate) fn next_row(&mut self) -> Result<bool, SessionError> {
        loop {
            if !self.read_line()? {
                return Ok(false);
            }
            if self.row.0 < self.row.1 {
                break;
            }
        }
        if self.fields.len() != self.header.len() {
            return Err(SessionError::WrongColumnCount {
                path: self.path.clone(),
                line: self.line,
                expected: self.header.len(),
                found: self.fields.len(),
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
        self.fields
            .get(i)
            .and_then(|&(a, b)| self.text.bytes().get(a..b))
            .unwrap_or(b"")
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

    /// Three fields (x, y, z) read by [`CsvTable::finite_or_gap`].
    pub(crate) fn vector_or_gap(
        &self,
        columns: [usize; 3],
    ) -> Result<nalgebra::Vector3<f64>, SessionError> {
        Ok(nalgebra::Vector3::new(
            self.finite_or_gap(columns[0])?,
            self.finite_or_gap(columns[1])?,
            self.finite_or_gap(columns[2])?,
        ))
    }

    /// Field `i` as a number, `None` when empty. Any text that is not a
    /// number (std's grammar: decimal, exponent, `nan`, `inf`) is an error.
    pub(crate) fn number(&self, i: usize) -> Result<Option<f64>, SessionError> {
        let Some(&field) = self.fields.get(i) else {
            return Ok(None);
        };
        if field.0 >= field.1 {
            return Ok(None);
        }
        self.text
            .str(field)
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

    /// Fields `columns` read by [`CsvTable::vector_or_gap`], each at most
    /// `limit` (in `unit`) away from zero: beyond it no sensor measures, so
    /// the row is corrupt, not a fast motion.
    pub(crate) fn vector_within(
        &self,
        columns: [usize; 3],
        limit: f64,
        unit: &str,
    ) -> Result<nalgebra::Vector3<f64>, SessionError> {
        let v = self.vector_or_gap(columns)?;
        match (0..3).find(|&k| v[k].abs() > limit) {
            Some(k) => Err(self.implausible(
                columns[k],
                format!(
                    "'{}' {unit} is beyond any sensor's range (at most {limit:.0} {unit})",
                    self.quoted(columns[k])
                ),
            )),
            None => Ok(v),
        }
    }

    /// An error about field `i` of the current row.
    pub(crate) fn implausible(&self, i: usize, message: String) -> SessionError {
        SessionError::Implausible {
            path: self.path.clone(),
            line: self.line,
            column: self.column(i),
            message,
        }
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
    fn crlf_lines_and_a_missing_final_newline_count_right() {
        let mut t = table("a,b\r\n1,2\r\n\r\n3,4");
        assert!(t.next_row().unwrap());
        assert_eq!(t.line(), 2);
        assert!(t.next_row().unwrap());
        assert_eq!(t.line(), 4);
        assert_eq!(t.finite(1).unwrap(), 4.0);
        assert!(!t.next_row().unwrap());
    }

    #[test]
    fn quoted_fields_are_not_numbers() {
        let mut t = table("a\n\"1.5\"\n");
        assert!(t.next_row().unwrap());
        assert!(matches!(t.finite(0), Err(SessionError::NotANumber { .. })));
    }

    #[test]
    fn bom_and_crlf_are_accepted() {
        let mut t = table("\u{feff}a,b\r\n1,2\r\n");
        assert_eq!(t.header(), ["a", "b"]);
        assert!(t.next_row().unwrap());
        assert_eq!(t.finite(1).unwrap(), 2.0);
    }

    #[test]
    fn a_file_that_is_not_utf8_still_reads_its_numbers_and_names_the_bad_field() {
        let bytes: &[u8] = b"a,b\n1,2\n\xff\xfe,3\n4,5\n";
        let mut t = CsvTable::open(bytes, Path::new("t.csv")).expect("header");
        assert!(t.next_row().unwrap());
        assert_eq!(t.finite(1).unwrap(), 2.0);
        assert!(t.next_row().unwrap());
        let e = t.finite(0).unwrap_err();
        assert!(
            matches!(&e, SessionError::NotANumber { line: 3, column, .. } if column == "a"),
            "{e}"
        );
        assert_eq!(t.finite(1).unwrap(), 3.0);
        assert!(t.next_row().unwrap());
        assert_eq!((t.line(), t.finite(0).unwrap()), (4, 4.0));
    }

    #[test]
    fn a_file_of_many_chunks_reads_every_row_on_its_line() {
        // Rows across several chunks, one not UTF-8, one longer than a
        // chunk, CRLF ends and no line end after the last.
        let mut bytes = b"t,v\r\n".to_vec();
        let rows = 3 * CHUNK as usize / 20;
        for k in 0..rows {
            bytes.extend_from_slice(format!("{k},{}.25\r\n", k % 97).as_bytes());
            if k == rows / 2 {
                bytes.extend_from_slice(b"\xff,1\r\n");
                bytes.extend_from_slice(&vec![b'7'; CHUNK as usize + 10]);
                bytes.extend_from_slice(b",2\r\n");
            }
        }
        bytes.extend_from_slice(b"-1,0.5");
        let mut t = CsvTable::open(bytes.as_slice(), Path::new("t.csv")).expect("header");
        let mut k = 0;
        while t.next_row().unwrap() {
            let line = t.line();
            match t.finite(0) {
                Ok(-1.0) => assert_eq!(t.finite(1).unwrap(), 0.5),
                Ok(v) => {
                    assert_eq!(
                        (v, t.finite(1).unwrap()),
                        (k as f64, (k % 97) as f64 + 0.25)
                    );
                    let skipped = if k > rows / 2 { 2 } else { 0 };
                    assert_eq!(line, k as u64 + 2 + skipped);
                    k += 1;
                }
                // The byte that is not UTF-8, and the line longer than a
                // chunk (its number is too large to be finite).
                Err(e) => {
                    assert!([3, 4].map(|d| rows as u64 / 2 + d).contains(&line), "{e}");
                    assert_eq!(t.finite(1).unwrap(), (line - rows as u64 / 2 - 2) as f64);
                }
            }
        }
        assert_eq!(k, rows);
        assert_eq!(t.line(), rows as u64 + 4);
    }

    #[test]
    fn long_garbage_is_quoted_short() {
        let long = "x".repeat(500);
        let text = format!("a\n{long}\n");
        let mut t = table(&text);
        assert!(t.next_row().unwrap());
        let msg = t.finite(0).unwrap_err().to_string();
        assert!(msg.len() < 200, "{msg}");
    }
}
