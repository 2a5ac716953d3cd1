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
    NotASession {
        /// The folder given.
        dir: PathBuf,
    },

    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", .path.display())]
    Io {
        /// The file that could not be opened or read.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: io::Error,
    },

    /// `session.toml` is not valid TOML.
    #[error("{} line {line}, column {column}: TOML syntax error: {message}", .path.display())]
    TomlSyntax {
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the syntax error (1 when the parser gave no
        /// position).
        line: u64,
        /// 1-based column, in characters, of the syntax error.
        column: u64,
        /// The TOML parser's description of the error.
        message: String,
    },

    /// `session.toml` is valid TOML but a value has the wrong type or shape.
    #[error("{}{}: {message}", .path.display(), at_line_col(*.line, *.column))]
    TomlSchema {
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the offending value; `None` when the parser gave no
        /// position.
        line: Option<u64>,
        /// 1-based column, in characters, of the offending value; `None` when
        /// the parser gave no position.
        column: Option<u64>,
        /// What is wrong with the value, as the TOML deserializer reports it.
        message: String,
    },

    /// A key the format does not define (usually a typo).
    #[error(
        "{} line {line}, column {column}: unknown key '{key}'{} (allowed here: {expected})",
        .path.display(),
        .table.as_ref().map(|t| format!(" in [{t}]")).unwrap_or_default()
    )]
    UnknownKey {
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the unknown key.
        line: u64,
        /// 1-based column, in characters, of the unknown key.
        column: u64,
        /// The unknown key as written.
        key: String,
        /// The table the key sits in, when it could be told from the text.
        table: Option<String>,
        /// The keys allowed at that place, as a comma-separated list.
        expected: String,
    },

    /// A required key or table is absent.
    #[error(
        "{}{}: missing required key '{key}'",
        .path.display(),
        .line.map(|l| format!(" line {l}")).unwrap_or_default()
    )]
    MissingKey {
        /// The `session.toml` file.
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
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the `format` key.
        line: u64,
        /// The `format` value the file declares.
        found: String,
    },

    /// A sensor's `segment` is not one of the nine segment names.
    #[error(
        "{} line {line}, key imu.sensors.{sensor}.segment: '{found}' is not a segment name (expected one of: {})",
        .path.display(),
        crate::session::Segment::names()
    )]
    UnknownSegment {
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the `segment` key.
        line: u64,
        /// The sensor's name (its key under `imu.sensors`).
        sensor: String,
        /// The segment name as written.
        found: String,
    },

    /// Two sensors claim the same segment.
    #[error(
        "{} line {line}, key imu.sensors.{second}.segment: segment '{segment}' already has sensor '{first}' (each segment has at most one sensor)",
        .path.display()
    )]
    DuplicateSegment {
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the second sensor's `segment` key.
        line: u64,
        /// The segment both sensors name.
        segment: String,
        /// The sensor that claimed the segment first.
        first: String,
        /// The sensor that claims it again.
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
        /// The `session.toml` file.
        path: PathBuf,
        /// 1-based line of the value; `None` when it could not be located.
        line: Option<u64>,
        /// The full dotted key of the value, e.g. `sync.windows`.
        key: String,
        /// Why the value is not allowed.
        message: String,
    },

    /// The file has no bytes at all (not even a header).
    #[error("{}: the file is empty (expected a header line)", .path.display())]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },

    /// The file has a header but no data rows.
    #[error("{}: the file has a header but no data rows", .path.display())]
    NoRows {
        /// The file.
        path: PathBuf,
    },

    /// The header is not the one the format requires.
    #[error(
        "{} line 1: header does not match: {detail} (expected '{expected}', found '{found}')",
        .path.display()
    )]
    HeaderMismatch {
        /// The CSV file.
        path: PathBuf,
        /// Where the header first differs from the expected one.
        detail: String,
        /// The required header, comma-separated.
        expected: String,
        /// The header as read, comma-separated.
        found: String,
    },

    /// The header has columns the format does not define.
    #[error(
        "{} line 1: unknown column(s) {} (allowed: {allowed})",
        .path.display(),
        quote_list(.columns)
    )]
    UnknownColumns {
        /// The CSV file.
        path: PathBuf,
        /// The header names the format does not define.
        columns: Vec<String>,
        /// The column names the format allows, as a comma-separated list.
        allowed: String,
    },

    /// The header lacks required columns.
    #[error("{} line 1: missing required column(s) {}", .path.display(), quote_list(.columns))]
    MissingColumns {
        /// The file.
        path: PathBuf,
        /// The columns it lacks.
        columns: Vec<String>,
    },

    /// A device's export lacks columns its adapter needs; `line` is the
    /// header's (after the exporter's notes).
    #[error("{} line {line}: no column(s) {} ({why})", .path.display(), quote_list(.columns))]
    DeviceColumns {
        /// The device export file.
        path: PathBuf,
        /// 1-based line of the header in the file.
        line: u64,
        /// The column names the adapter needs and did not find.
        columns: Vec<String>,
        /// Why the adapter needs them.
        why: String,
    },

    /// A folder that should hold device recordings holds none.
    #[error("{}: {what}", .dir.display())]
    NoRecordings {
        /// The folder searched.
        dir: PathBuf,
        /// What kind of recording was looked for.
        what: String,
    },

    /// The header names one column twice.
    #[error("{} line 1: column '{column}' appears more than once", .path.display())]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The column named twice.
        column: String,
    },

    /// A row has a different number of fields than the header.
    #[error(
        "{} line {line}: {found} fields, but the header has {expected} columns",
        .path.display()
    )]
    WrongColumnCount {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Number of columns in the header.
        expected: usize,
        /// Number of fields in the row.
        found: usize,
    },

    /// A field that must hold a number is empty.
    #[error("{} line {line}, column {column}: empty, but a number is required", .path.display())]
    EmptyField {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the empty field's column.
        column: String,
    },

    /// A field is not a number.
    #[error("{} line {line}, column {column}: '{value}' is not a number", .path.display())]
    NotANumber {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the field's column.
        column: String,
        /// The field's text as read, cut short with `...` when long.
        value: String,
    },

    /// A field is NaN or infinite where only a finite number is allowed.
    #[error(
        "{} line {line}, column {column}: '{value}' is not finite, but a finite number is required here",
        .path.display()
    )]
    NonFinite {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the field's column.
        column: String,
        /// The field's text as read (e.g. `NaN`, `inf`).
        value: String,
    },

    /// A number no device or recording can hold (a gyro beyond any
    /// sensor's range, a counter running backwards): a corrupt row, refused
    /// rather than fused.
    #[error("{} line {line}, column {column}: {message}", .path.display())]
    Implausible {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the field's column.
        column: String,
        /// Why the value cannot be real.
        message: String,
    },

    /// `time_s` does not strictly increase.
    #[error(
        "{} line {line}, column time_s: {found} does not come after the previous row's {previous} (times must strictly increase)",
        .path.display()
    )]
    NonIncreasingTime {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the row whose time does not increase.
        line: u64,
        /// The previous row's `time_s`, in seconds.
        previous: f64,
        /// This row's `time_s`, in seconds.
        found: f64,
    },

    /// A Kinect confidence other than 0, 0.5 or 1.
    #[error(
        "{} line {line}, column {column}: confidence '{value}' is not one of 0, 0.5, 1",
        .path.display()
    )]
    BadConfidence {
        /// The Kinect CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the confidence column.
        column: String,
        /// The confidence field's text as read, cut short with `...` when long.
        value: String,
    },

    /// A Kinect joint with non-zero confidence has an empty coordinate.
    #[error(
        "{} line {line}, column {column}: empty, but the joint's confidence is {confidence} (only confidence-0 joints may omit their position)",
        .path.display()
    )]
    MissingPosition {
        /// The Kinect CSV file.
        path: PathBuf,
        /// 1-based line of the row.
        line: u64,
        /// Header name of the empty coordinate column.
        column: String,
        /// The joint's confidence in that row (0.5 or 1).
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
