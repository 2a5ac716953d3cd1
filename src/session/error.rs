//! The one error type of the session readers. Every variant names the file,
//! and where the fault has a place, its 1-based line and its column (CSV) or
//! key (TOML), so that a user can open the file and fix it without guessing.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

/// Why a session folder, or one of its files, could not be read.
///
/// Messages read like `imu/RA.csv line 1203, column gyr_y: 'abc' is not a
/// number`; the path is the one the reader was given (the session folder
/// joined with the manifest's relative path).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The folder has no `session.toml`, so it is not a session.
    #[error("{}: no session.toml here, so this is not a session folder", .dir.display())]
    NotASession { dir: PathBuf },

    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },

    /// `session.toml` is not valid TOML.
    #[error("{} line {line}, column {column}: TOML syntax error: {message}", .path.display())]
    TomlSyntax {
        path: PathBuf,
        line: u64,
        column: u64,
        message: String,
    },

    /// `session.toml` is valid TOML but a value has the wrong type or shape.
    #[error("{}{}: {message}", .path.display(), at_line_col(*.line, *.column))]
    TomlSchema {
        path: PathBuf,
        line: Option<u64>,
        column: Option<u64>,
        message: String,
    },

    /// A key the format does not define (usually a typo).
    #[error(
        "{} line {line}, column {column}: unknown key '{key}'{} (allowed here: {expected})",
        .path.display(),
        .table.as_ref().map(|t| format!(" in [{t}]")).unwrap_or_default()
    )]
    UnknownKey {
        path: PathBuf,
        line: u64,
        column: u64,
        key: String,
        /// The table the key sits in, when it could be told from the text.
        table: Option<String>,
        expected: String,
    },

    /// A required key or table is absent.
    #[error(
        "{}{}: missing required key '{key}'",
        .path.display(),
        .line.map(|l| format!(" line {l}")).unwrap_or_default()
    )]
    MissingKey {
        path: PathBuf,
        /// The full dotted key, e.g. `imu.sensors.RA.segment`.
        key: String,
        /// Where the table that should hold it starts, when it exists.
        line: Option<u64>,
    },

    /// `format` is not the version this reader implements.
    #[error(
        "{} line {line}, key format: '{found}' is not supported; this reader reads '{}' only",
        .path.display(),
        crate::session::FORMAT
    )]
    UnsupportedFormat {
        path: PathBuf,
        line: u64,
        found: String,
    },

    /// A sensor's `segment` is not one of the nine segment names.
    #[error(
        "{} line {line}, key imu.sensors.{sensor}.segment: '{found}' is not a segment name (expected one of: {})",
        .path.display(),
        crate::session::Segment::names()
    )]
    UnknownSegment {
        path: PathBuf,
        line: u64,
        sensor: String,
        found: String,
    },

    /// Two sensors claim the same segment.
    #[error(
        "{} line {line}, key imu.sensors.{second}.segment: segment '{segment}' already has sensor '{first}' (each segment has at most one sensor)",
        .path.display()
    )]
    DuplicateSegment {
        path: PathBuf,
        line: u64,
        segment: String,
        first: String,
        second: String,
    },

    /// A value is well-typed but not allowed (bad interval, non-unit
    /// quaternion, unknown clock sensor, ...).
    #[error(
        "{}{}, key {key}: {message}",
        .path.display(),
        .line.map(|l| format!(" line {l}")).unwrap_or_default()
    )]
    InvalidValue {
        path: PathBuf,
        line: Option<u64>,
        key: String,
        message: String,
    },

    /// The file has no bytes at all (not even a header).
    #[error("{}: the file is empty (expected a header line)", .path.display())]
    EmptyFile { path: PathBuf },

    /// The file has a header but no data rows.
    #[error("{}: the file has a header but no data rows", .path.display())]
    NoRows { path: PathBuf },

    /// The header is not the one the format requires.
    #[error(
        "{} line 1: header does not match: {detail} (expected '{expected}', found '{found}')",
        .path.display()
    )]
    HeaderMismatch {
        path: PathBuf,
        detail: String,
        expected: String,
        found: String,
    },

    /// The header has columns the format does not define.
    #[error(
        "{} line 1: unknown column(s) {} (allowed: {allowed})",
        .path.display(),
        quote_list(.columns)
    )]
    UnknownColumns {
        path: PathBuf,
        columns: Vec<String>,
        allowed: String,
    },

    /// The header lacks required columns.
    #[error("{} line 1: missing required column(s) {}", .path.display(), quote_list(.columns))]
    MissingColumns { path: PathBuf, columns: Vec<String> },

    /// A device's export lacks columns its adapter needs; `line` is the
    /// header's (after the exporter's notes).
    #[error("{} line {line}: no column(s) {} ({why})", .path.display(), quote_list(.columns))]
    DeviceColumns {
        path: PathBuf,
        line: u64,
        columns: Vec<String>,
        why: String,
    },

    /// A folder that should hold device recordings holds none.
    #[error("{}: {what}", .dir.display())]
    NoRecordings { dir: PathBuf, what: String },

    /// The header names one column twice.
    #[error("{} line 1: column '{column}' appears more than once", .path.display())]
    DuplicateColumn { path: PathBuf, column: String },

    /// A row has a different number of fields than the header.
    #[error(
        "{} line {line}: {found} fields, but the header has {expected} columns",
        .path.display()
    )]
    WrongColumnCount {
        path: PathBuf,
        line: u64,
        expected: usize,
        found: usize,
    },

    /// A field that must hold a number is empty.
    #[error("{} line {line}, column {column}: empty, but a number is required", .path.display())]
    EmptyField {
        path: PathBuf,
        line: u64,
        column: String,
    },

    /// A field is not a number.
    #[error("{} line {line}, column {column}: '{value}' is not a number", .path.display())]
    NotANumber {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },

    /// A field is NaN or infinite where only a finite number is allowed.
    #[error(
        "{} line {line}, column {column}: '{value}' is not finite, but a finite number is required here",
        .path.display()
    )]
    NonFinite {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },

    /// A number no device or recording can hold (a gyro beyond any
    /// sensor's range, a counter running backwards): a corrupt row, refused
    /// rather than fused.
    #[error("{} line {line}, column {column}: {message}", .path.display())]
    Implausible {
        path: PathBuf,
        line: u64,
        column: String,
        message: String,
    },

    /// `time_s` does not strictly increase.
    #[error(
        "{} line {line}, column time_s: {found} does not come after the previous row's {previous} (times must strictly increase)",
        .path.display()
    )]
    NonIncreasingTime {
        path: PathBuf,
        line: u64,
        previous: f64,
        found: f64,
    },

    /// A Kinect confidence other than 0, 0.5 or 1.
    #[error(
        "{} line {line}, column {column}: confidence '{value}' is not one of 0, 0.5, 1",
        .path.display()
    )]
    BadConfidence {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },

    /// A Kinect joint with non-zero confidence has an empty coordinate.
    #[error(
        "{} line {line}, column {column}: empty, but the joint's confidence is {confidence} (only confidence-0 joints may omit their position)",
        .path.display()
    )]
    MissingPosition {
        path: PathBuf,
        line: u64,
        column: String,
        confidence: f64,
    },
}

fn at_line_col(line: Option<u64>, column: Option<u64>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(" line {l}, column {c}"),
        (Some(l), None) => format!(" line {l}"),
        _ => String::new(),
    }
}

fn quote_list(items: &[String]) -> String {
    items
        .iter()
        .map(|s| format!("'{s}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl SessionError {
    /// The file (or, for [`SessionError::NotASession`] and
    /// [`SessionError::NoRecordings`], the folder) the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            SessionError::NotASession { dir } | SessionError::NoRecordings { dir, .. } => dir,
            SessionError::Io { path, .. }
            | SessionError::TomlSyntax { path, .. }
            | SessionError::TomlSchema { path, .. }
            | SessionError::UnknownKey { path, .. }
            | SessionError::MissingKey { path, .. }
            | SessionError::UnsupportedFormat { path, .. }
            | SessionError::UnknownSegment { path, .. }
            | SessionError::DuplicateSegment { path, .. }
            | SessionError::InvalidValue { path, .. }
            | SessionError::EmptyFile { path }
            | SessionError::NoRows { path }
            | SessionError::HeaderMismatch { path, .. }
            | SessionError::UnknownColumns { path, .. }
            | SessionError::MissingColumns { path, .. }
            | SessionError::DuplicateColumn { path, .. }
            | SessionError::WrongColumnCount { path, .. }
            | SessionError::EmptyField { path, .. }
            | SessionError::NotANumber { path, .. }
            | SessionError::NonFinite { path, .. }
            | SessionError::Implausible { path, .. }
            | SessionError::NonIncreasingTime { path, .. }
            | SessionError::BadConfidence { path, .. }
            | SessionError::MissingPosition { path, .. }
            | SessionError::DeviceColumns { path, .. } => path,
        }
    }

    /// The 1-based line the error is on, when it has one.
    pub fn line(&self) -> Option<u64> {
        match self {
            SessionError::TomlSyntax { line, .. }
            | SessionError::UnknownKey { line, .. }
            | SessionError::UnsupportedFormat { line, .. }
            | SessionError::UnknownSegment { line, .. }
            | SessionError::DuplicateSegment { line, .. }
            | SessionError::WrongColumnCount { line, .. }
            | SessionError::EmptyField { line, .. }
            | SessionError::NotANumber { line, .. }
            | SessionError::NonFinite { line, .. }
            | SessionError::Implausible { line, .. }
            | SessionError::NonIncreasingTime { line, .. }
            | SessionError::BadConfidence { line, .. }
            | SessionError::MissingPosition { line, .. }
            | SessionError::DeviceColumns { line, .. } => Some(*line),
            SessionError::TomlSchema { line, .. }
            | SessionError::MissingKey { line, .. }
            | SessionError::InvalidValue { line, .. } => *line,
            SessionError::HeaderMismatch { .. }
            | SessionError::UnknownColumns { .. }
            | SessionError::MissingColumns { .. }
            | SessionError::DuplicateColumn { .. } => Some(1),
            SessionError::NotASession { .. }
            | SessionError::NoRecordings { .. }
            | SessionError::Io { .. }
            | SessionError::EmptyFile { .. }
            | SessionError::NoRows { .. } => None,
        }
    }
}

/// Opens `path` for reading; the error names it.
pub fn open_file(path: &Path) -> Result<File, SessionError> {
    File::open(path).map_err(|source| SessionError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_file_line_and_column() {
        let e = SessionError::NotANumber {
            path: PathBuf::from("imu/RA.csv"),
            line: 1203,
            column: "gyr_y".into(),
            value: "abc".into(),
        };
        assert_eq!(
            e.to_string(),
            "imu/RA.csv line 1203, column gyr_y: 'abc' is not a number"
        );
        assert_eq!(e.line(), Some(1203));
        assert_eq!(e.path(), std::path::Path::new("imu/RA.csv"));
    }

    #[test]
    fn io_error_names_the_path_and_keeps_its_source() {
        let e = SessionError::Io {
            path: PathBuf::from("/x/kinect.csv"),
            source: io::Error::new(io::ErrorKind::NotFound, "gone"),
        };
        assert!(e.to_string().starts_with("/x/kinect.csv: cannot read"));
        assert!(std::error::Error::source(&e).is_some());
        assert_eq!(e.line(), None);
    }
}
