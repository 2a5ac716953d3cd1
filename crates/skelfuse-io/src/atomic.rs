//! Atomic output: a result file appears whole or not at all. Everything is
//! written to a temporary file beside the target and renamed over it only
//! after the writer succeeded and the data reached the disk, so a failure or
//! a crash half-way never leaves a truncated file that a user might trust.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use sha2::{Digest as _, Sha256};

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot write: {source}", .path.display())]
pub struct WriteError {
    /// The target file.
    pub path: PathBuf,
    /// The underlying I/O error.
    #[source]
    pub source: io::Error,
}

/// Writes `path` through `fill`; the file appears only if `fill` succeeds.
pub fn write_atomically<F>(path: &Path, fill: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    // Not hashed: a set hashes the files it did not see written.
    let mut staged = StagedFile::open(path, None)?;
    fill(&mut staged).map_err(|source| staged.error(source))?;
    staged.commit().map(|_| ())
}

/// A result file written piece by piece (a long session's skeleton as the
/// fusion makes it) that appears under its name only when committed; one
/// dropped uncommitted leaves nothing behind. Its size and SHA-256 are
/// counted as it is written, so no one reads it back to seal a set.
pub struct StagedFile {
    path: PathBuf,
    out: BufWriter<tempfile::NamedTempFile>,
    /// `None` for a file whose digest no one asks for.
    hasher: Option<Sha256>,
    bytes: u64,
}

/// What a committed file holds: its size and lower-case hex SHA-256.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Digest {
    /// Size, bytes.
    pub bytes: u64,
    /// Lower-case hex SHA-256.
    pub sha256: String,
}

impl StagedFile {
    /// Starts `path`'s temporary file beside it (its folder created if missing).
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        Self::open(path, Some(Sha256::new()))
    }

    fn open(path: &Path, hasher: Option<Sha256>) -> Result<Self, WriteError> {
        let fail = |source| WriteError {
            path: path.to_path_buf(),
            source,
        };
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        fs::create_dir_all(dir).map_err(fail)?;
        let mut builder = tempfile::Builder::new();
        builder.prefix(TEMP_PREFIX).suffix(TEMP_SUFFIX);
        // tempfile makes private (0600) files; the result is an ordinary output
        // that others may read, so it is created 0644 (before the umask).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(fs::Permissions::from_mode(0o644));
        }
        let temp = builder.tempfile_in(dir).map_err(fail)?;
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::new(temp),
            hasher,
            bytes: 0,
        })
    }

    /// The file it will become.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `source` as this file's write error.
    pub fn error(&self, source: io::Error) -> WriteError {
        WriteError {
            path: self.path.clone(),
            source,
        }
    }

    /// Puts the file in place once its data reached the disk; what it holds
    /// (always for a file [`StagedFile::create`] started).
    pub fn commit(self) -> Result<Option<Digest>, WriteError> {
        let Self {
            path,
            out,
            hasher,
            bytes,
        } = self;
        let fail = |source| WriteError {
            path: path.clone(),
            source,
        };
        let temp = out.into_inner().map_err(|e| fail(e.into_error()))?;
        temp.as_file().sync_all().map_err(fail)?;
        temp.persist(&path).map_err(|e| fail(e.error))?;
        Ok(hasher.map(|h| Digest {
            bytes,
            sha256: hex(&h.finalize()),
        }))
    }
}

impl Write for StagedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.out.write(buf)?;
        if let Some(hasher) = &mut self.hasher {
            hasher.update(&buf[..n]);
        }
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// The atomic writer's temporary files: `.skelfuse-<random>.part`.
pub(crate) const TEMP_PREFIX: &str = ".skelfuse-";
pub(crate) const TEMP_SUFFIX: &str = ".part";

/// Lower-case hex of a digest's bytes.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failing_writer_leaves_no_file_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        let result = write_atomically(&path, |w| {
            w.write_all(b"half a file")?;
            Err(io::Error::other("disk on fire"))
        });
        let err = result.unwrap_err();
        assert!(err.to_string().contains("out.csv"), "{err}");
        assert!(err.to_string().contains("disk on fire"), "{err}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_failing_writer_keeps_the_previous_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        write_atomically(&path, |w| w.write_all(b"old")).unwrap();
        let _ = write_atomically(&path, |_| Err(io::Error::other("no")));
        assert_eq!(fs::read(&path).unwrap(), b"old");
    }

    #[cfg(unix)]
    #[test]
    fn results_are_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        write_atomically(&path, |w| w.write_all(b"x")).unwrap();
        let mode = fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o044, 0o044, "mode {mode:o}");
    }

    #[test]
    fn a_staged_file_counts_what_it_holds_and_an_uncommitted_one_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        let mut staged = StagedFile::create(&path).unwrap();
        staged.write_all(b"time_s\n").unwrap();
        staged.write_all(b"1.5\n").unwrap();
        assert!(!path.exists());
        let digest = staged.commit().unwrap().unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"time_s\n1.5\n");
        assert_eq!(digest.bytes, 11);
        // `printf 'time_s\n1.5\n' | sha256sum`
        assert_eq!(
            digest.sha256,
            "5dfb74a34fbaf5410ff45f4f5382b3cd32bda6a8d47dbab7559a39187fbe3662"
        );
        let dropped = StagedFile::create(&dir.path().join("other.csv")).unwrap();
        drop(dropped);
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn creates_missing_folders() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a/b/out.csv");
        write_atomically(&path, |w| w.write_all(b"x")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"x");
    }
}
