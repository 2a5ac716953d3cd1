//! An output folder's files as one set. Each file is written atomically
//! ([`crate::atomic`]), but a run killed half-way would still leave some new
//! files beside the last run's others, and files an older run wrote but
//! this one does not would sit there looking current. So a run:
//!
//! 1. at its start removes the temporary files crashed runs left, and the
//!    folder's `manifest.json`, before writing anything;
//! 2. writes its files;
//! 3. removes the files an earlier run's manifest listed as skelfuse's that
//!    this run did not write, names any other file of the folder as stale,
//!    and writes `manifest.json` last: skelfuse's version, the input, the
//!    options, and each file with its size and SHA-256.
//!
//! A reader of the folder tells a complete set (a manifest whose files all
//! match, [`check_output_set`]) from a crashed run's (no manifest). Only the
//! folder's own files are the set: a subfolder (a study's sessions) has its
//! own manifest. The earlier manifest's list is kept under a hidden name
//! until the new manifest is written, so a run that crashes in between does
//! not lose which files were skelfuse's.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::atomic::{hex, write_atomically, Digest as FileDigest, StagedFile, WriteError};
use crate::atomic::{TEMP_PREFIX, TEMP_SUFFIX};

/// The manifest's name in an output folder.
pub const MANIFEST: &str = "manifest.json";

/// Where the earlier manifest waits while a run writes (see the module doc).
const EARLIER: &str = ".skelfuse-earlier-manifest.json";

/// What `manifest.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputManifest {
    /// The skelfuse version that wrote the set.
    pub skelfuse: String,
    /// The command line of the run.
    pub command: Vec<String>,
    /// What the run read (a session folder, a study's folder).
    pub input: String,
    /// The run's options, as the command took them.
    pub options: serde_json::Value,
    /// Every file of the set, in the order written.
    pub files: Vec<OutputFile>,
    /// Files in the folder that are not of this run and that no earlier
    /// manifest named as skelfuse's, so they were left alone.
    pub stale: Vec<String>,
}

/// One file of a set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputFile {
    /// Its name in the folder.
    pub name: String,
    /// Size of the file, bytes.
    pub bytes: u64,
    /// Lower-case hex.
    pub sha256: String,
}

/// A run's input and options, for its manifest.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// What the run read (a session folder, a study's folder), recorded as the manifest's `input`.
    pub input: PathBuf,
    /// The run's options as the command took them, recorded as the manifest's `options`.
    pub options: serde_json::Value,
}

/// Why an output folder could not be prepared or sealed.
#[derive(Debug, thiserror::Error)]
pub enum OutputSetError {
    /// A file-system operation on the folder failed.
    #[error("{}: {action}: {source}", .path.display())]
    Io {
        /// The file or folder operated on.
        path: PathBuf,
        /// What was being done (e.g. `cannot remove`).
        action: &'static str,
        /// The underlying I/O error.
        #[source]
        source: io::Error,
    },
    /// The manifest could not be written atomically.
    #[error(transparent)]
    Write(#[from] crate::atomic::WriteError),
}

/// Why a folder is not a complete set.
#[derive(Debug, thiserror::Error)]
pub enum IncompleteSet {
    /// The folder has no `manifest.json`: the run that wrote it did not finish (or none ran).
    #[error("{}: no {MANIFEST}: the run that wrote this folder did not finish", .dir.display())]
    NoManifest {
        /// The output folder.
        dir: PathBuf,
    },
    /// `manifest.json` cannot be read, is not valid, or names a file outside the folder.
    #[error("{}: {MANIFEST} cannot be read: {why}", .dir.display())]
    BadManifest {
        /// The output folder.
        dir: PathBuf,
        /// Why its manifest cannot be read.
        why: String,
    },
    /// A file the manifest lists is missing, unreadable, or differs in size or SHA-256.
    #[error("{}: {name} does not match {MANIFEST} ({why})", .dir.display())]
    Mismatch {
        /// The output folder.
        dir: PathBuf,
        /// Name of the file in the folder.
        name: String,
        /// How it differs from the manifest (or why it cannot be read).
        why: String,
    },
}

/// A run's output folder, between its start and its manifest.
#[derive(Debug)]
pub struct OutputSet {
    dir: PathBuf,
    written: Vec<String>,
    /// The files an earlier manifest listed as skelfuse's.
    earlier: BTreeSet<String>,
    /// What the files committed from a [`StagedFile`] hold, counted as
    /// they were written.
    counted: BTreeMap<String, FileDigest>,
}

/// An output folder cleared of crashed runs' temporary files, the earlier
/// set still whole: where a run stages the files it writes while it still
/// computes (a long session's skeleton as the fusion makes it). A run
/// that fails before [`PreparedFolder::begin`] leaves the earlier set as
/// it was.
#[derive(Debug)]
pub struct PreparedFolder {
    dir: PathBuf,
}

impl PreparedFolder {
    /// A file of this run, written now and put in place by
    /// [`OutputSet::commit`]; dropped uncommitted, it leaves nothing.
    pub fn stage(&self, name: &str) -> Result<StagedFile, WriteError> {
        StagedFile::create(&self.dir.join(name))
    }

    /// Starts the set: the earlier manifest goes, so from here until
    /// [`OutputSet::finish`] the folder is not a complete set.
    pub fn begin(self) -> Result<OutputSet, OutputSetError> {
        let dir = self.dir;
        let manifest = dir.join(MANIFEST);
        let earlier = dir.join(EARLIER);
        if manifest.is_file() {
            // A rename, so the folder is never without either list.
            fs::rename(&manifest, &earlier).map_err(io(&manifest, "cannot set aside"))?;
        }
        let earlier = read_manifest(&earlier)
            .map(|m| m.files.into_iter().map(|f| f.name).collect())
            .unwrap_or_default();
        Ok(OutputSet {
            dir,
            written: Vec::new(),
            earlier,
            counted: BTreeMap::new(),
        })
    }
}

impl OutputSet {
    /// Prepares a run's output in `dir` (created if missing): the
    /// temporary files of crashed runs go first.
    pub fn prepare(dir: &Path) -> Result<PreparedFolder, OutputSetError> {
        fs::create_dir_all(dir).map_err(io(dir, "cannot write an output folder here"))?;
        for name in file_names(dir).map_err(io(dir, "cannot list"))? {
            if name.starts_with(TEMP_PREFIX) && name.ends_with(TEMP_SUFFIX) {
                let path = dir.join(&name);
                fs::remove_file(&path).map_err(io(&path, "cannot remove a crashed run's file"))?;
            }
        }
        Ok(PreparedFolder {
            dir: dir.to_path_buf(),
        })
    }

    /// Starts a run's output in `dir` (created if missing): the temporary
    /// files of crashed runs and the earlier manifest go first.
    pub fn begin(dir: &Path) -> Result<Self, OutputSetError> {
        Self::prepare(dir)?.begin()
    }

    /// Puts a file staged in this folder in place, as this run's.
    pub fn commit(&mut self, staged: StagedFile) -> Result<(), WriteError> {
        let name = staged
            .path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if self.dir.join(&name) != staged.path() {
            return Err(staged.error(io::Error::other(format!(
                "staged outside the output folder {}",
                self.dir.display()
            ))));
        }
        self.file(&name);
        if let Some(digest) = staged.commit()? {
            self.counted.insert(name, digest);
        }
        Ok(())
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path to write output `name` (a plain file name) to, recorded as
    /// this run's.
    pub fn file(&mut self, name: &str) -> PathBuf {
        self.counted.remove(name);
        if !self.written.iter().any(|n| n == name) {
            self.written.push(name.to_string());
        }
        self.dir.join(name)
    }

    /// Seals the set: earlier skelfuse files this run did not write are
    /// removed, other strangers named stale, and the manifest written last.
    pub fn finish(self, run: &RunInfo) -> Result<OutputManifest, OutputSetError> {
        // Hashing reads back every output not counted as it was written: the
        // large files side by side.
        let files = self
            .written
            .par_iter()
            .map(|name| {
                let path = self.dir.join(name);
                let (bytes, sha256) = match self.counted.get(name) {
                    Some(d) => (d.bytes, d.sha256.clone()),
                    None => hash_file(&path).map_err(io(&path, "cannot read back"))?,
                };
                Ok(OutputFile {
                    name: name.clone(),
                    bytes,
                    sha256,
                })
            })
            .collect::<Result<Vec<_>, OutputSetError>>()?;
        let mut stale = Vec::new();
        for name in file_names(&self.dir).map_err(io(&self.dir, "cannot list"))? {
            if name == MANIFEST || name == EARLIER || self.written.contains(&name) {
                continue;
            }
            if self.earlier.contains(&name) {
                let path = self.dir.join(&name);
                fs::remove_file(&path).map_err(io(&path, "cannot remove an earlier run's file"))?;
            } else {
                stale.push(name);
            }
        }
        let manifest = OutputManifest {
            skelfuse: env!("CARGO_PKG_VERSION").to_string(),
            command: std::env::args().collect(),
            input: run.input.display().to_string(),
            options: run.options.clone(),
            files,
            stale,
        };
        write_atomically(&self.dir.join(MANIFEST), |w| {
            serde_json::to_writer_pretty(&mut *w, &manifest)?;
            w.write_all(b"\n")
        })?;
        let earlier = self.dir.join(EARLIER);
        if earlier.exists() {
            fs::remove_file(&earlier).map_err(io(&earlier, "cannot remove"))?;
        }
        Ok(manifest)
    }
}

fn io(path: &Path, action: &'static str) -> impl FnOnce(io::Error) -> OutputSetError {
    let path = path.to_path_buf();
    move |source| OutputSetError::Io {
        path,
        action,
        source,
    }
}

/// The folder's manifest, if every file it lists is there with its size and
/// hash: the folder holds one run's complete output.
pub fn check_output_set(dir: &Path) -> Result<OutputManifest, IncompleteSet> {
    let path = dir.join(MANIFEST);
    if !path.is_file() {
        return Err(IncompleteSet::NoManifest {
            dir: dir.to_path_buf(),
        });
    }
    let manifest = read_manifest(&path).map_err(|why| IncompleteSet::BadManifest {
        dir: dir.to_path_buf(),
        why,
    })?;
    for file in &manifest.files {
        let mismatch = |why: String| IncompleteSet::Mismatch {
            dir: dir.to_path_buf(),
            name: file.name.clone(),
            why,
        };
        let (bytes, sha256) =
            hash_file(&dir.join(&file.name)).map_err(|e| mismatch(e.to_string()))?;
        if (bytes, &sha256) != (file.bytes, &file.sha256) {
            return Err(mismatch(format!(
                "{bytes} bytes, SHA-256 {sha256}; the manifest says {} bytes, {}",
                file.bytes, file.sha256
            )));
        }
    }
    Ok(manifest)
}

/// A manifest as written; its file names must be plain names in the folder
/// (a manifest naming `../x` is not one skelfuse wrote, and nothing it names
/// is removed).
fn read_manifest(path: &Path) -> Result<OutputManifest, String> {
    let text = fs::read_to_string(path).map_err(|e| e.to_string())?;
    let manifest: OutputManifest = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    if let Some(bad) = manifest.files.iter().find(|f| !is_plain_name(&f.name)) {
        return Err(format!("'{}' is not a file name in the folder", bad.name));
    }
    Ok(manifest)
}

fn is_plain_name(name: &str) -> bool {
    let path = Path::new(name);
    path.components().count() == 1
        && matches!(
            path.components().next(),
            Some(std::path::Component::Normal(_))
        )
}

/// The regular files of `dir` (not its subfolders), by name.
fn file_names(dir: &Path) -> io::Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            if let Ok(name) = entry.file_name().into_string() {
                names.push(name);
            }
        }
    }
    names.sort();
    Ok(names)
}

/// Size and lower-case hex SHA-256 of a file.
fn hash_file(path: &Path) -> io::Result<(u64, String)> {
    let mut file = fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((bytes, hex(&hasher.finalize())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run() -> RunInfo {
        RunInfo {
            input: PathBuf::from("session"),
            options: serde_json::json!({"method": "full"}),
        }
    }

    fn write(set: &mut OutputSet, name: &str, text: &str) {
        fs::write(set.file(name), text).unwrap();
    }

    #[test]
    fn a_sealed_set_lists_each_file_with_its_hash() {
        let dir = tempfile::tempdir().unwrap();
        let mut set = OutputSet::begin(dir.path()).unwrap();
        write(&mut set, "angles.csv", "abc");
        let manifest = set.finish(&run()).unwrap();
        // SHA-256("abc"), FIPS 180-2 appendix B.1.
        assert_eq!(
            manifest.files,
            [OutputFile {
                name: "angles.csv".into(),
                bytes: 3,
                sha256: "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad".into(),
            }]
        );
        assert_eq!(check_output_set(dir.path()).unwrap(), manifest);
        fs::write(dir.path().join("angles.csv"), "abd").unwrap();
        let e = check_output_set(dir.path()).unwrap_err().to_string();
        assert!(e.contains("angles.csv does not match manifest.json"), "{e}");
    }

    #[test]
    fn a_file_staged_before_the_set_begins_leaves_the_earlier_set_whole_until_committed() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut first = OutputSet::begin(d).unwrap();
        write(&mut first, "skeleton.csv", "old");
        first.finish(&run()).unwrap();
        // A run that stages and then fails: the earlier set is still whole.
        let prepared = OutputSet::prepare(d).unwrap();
        let mut staged = prepared.stage("skeleton.csv").unwrap();
        staged.write_all(b"half").unwrap();
        drop((staged, prepared));
        assert!(check_output_set(d).is_ok());
        assert_eq!(fs::read(d.join("skeleton.csv")).unwrap(), b"old");
        // One that succeeds: the manifest holds the digest counted while
        // writing, the same as reading the file back gives.
        let prepared = OutputSet::prepare(d).unwrap();
        let mut staged = prepared.stage("skeleton.csv").unwrap();
        staged.write_all(b"abc").unwrap();
        let mut set = prepared.begin().unwrap();
        set.commit(staged).unwrap();
        let manifest = set.finish(&run()).unwrap();
        assert_eq!(
            manifest.files[0].sha256,
            hash_file(&d.join("skeleton.csv")).unwrap().1
        );
        assert_eq!(manifest.files[0].bytes, 3);
        assert!(check_output_set(d).is_ok());
        // A file staged elsewhere is refused and not listed.
        let other = tempfile::tempdir().unwrap();
        let mut set = OutputSet::begin(d).unwrap();
        let elsewhere = StagedFile::create(&other.path().join("x.csv")).unwrap();
        assert!(set.commit(elsewhere).is_err());
        assert!(set.finish(&run()).unwrap().files.is_empty());
    }

    #[test]
    fn stale_files_are_removed_if_skelfuse_wrote_them_and_named_if_not() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut first = OutputSet::begin(d).unwrap();
        write(&mut first, "angles.csv", "1");
        write(&mut first, "report.md", "1");
        first.finish(&run()).unwrap();
        // Beside them: a user's note, and what crashed runs left.
        fs::write(d.join("notes.txt"), "mine").unwrap();
        fs::write(d.join(".skelfuse-AbC123.part"), "half").unwrap();
        fs::create_dir(d.join("sub")).unwrap();

        let mut second = OutputSet::begin(d).unwrap();
        assert!(!d.join(".skelfuse-AbC123.part").exists(), "temp removed");
        assert!(!d.join(MANIFEST).exists(), "no manifest while writing");
        assert!(check_output_set(d).is_err());
        write(&mut second, "angles.csv", "2");
        let manifest = second.finish(&run()).unwrap();
        assert!(!d.join("report.md").exists(), "the earlier run's report");
        assert_eq!(fs::read_to_string(d.join("notes.txt")).unwrap(), "mine");
        assert_eq!(manifest.stale, ["notes.txt"]);
        assert!(d.join("sub").is_dir());
        assert!(!d.join(EARLIER).exists());
        let names: Vec<&str> = manifest.files.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["angles.csv"]);
    }

    #[test]
    fn a_run_that_crashed_does_not_lose_which_files_were_skelfuses() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut first = OutputSet::begin(d).unwrap();
        write(&mut first, "fused.c3d", "1");
        first.finish(&run()).unwrap();
        // A second run starts and dies before its manifest.
        let mut crashed = OutputSet::begin(d).unwrap();
        write(&mut crashed, "angles.csv", "2");
        drop(crashed);
        let mut third = OutputSet::begin(d).unwrap();
        write(&mut third, "angles.csv", "3");
        let manifest = third.finish(&run()).unwrap();
        assert!(!d.join("fused.c3d").exists());
        assert!(manifest.stale.is_empty(), "{:?}", manifest.stale);
    }

    #[test]
    fn a_manifest_naming_files_outside_the_folder_removes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let outside = dir.path().join("keep.txt");
        fs::write(&outside, "x").unwrap();
        let out = dir.path().join("out");
        fs::create_dir(&out).unwrap();
        let forged = OutputManifest {
            skelfuse: "0".into(),
            command: vec![],
            input: String::new(),
            options: serde_json::Value::Null,
            files: vec![OutputFile {
                name: "../keep.txt".into(),
                bytes: 1,
                sha256: String::new(),
            }],
            stale: vec![],
        };
        fs::write(out.join(MANIFEST), serde_json::to_string(&forged).unwrap()).unwrap();
        OutputSet::begin(&out).unwrap().finish(&run()).unwrap();
        assert!(outside.exists());
    }
}
