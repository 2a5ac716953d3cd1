//! Every file `fuse` writes on the two shared sessions, byte for byte, against
//! the digests recorded in tests/fixtures/golden/: a change of structure
//! (crates, modules, number formatting, threads) must leave the outputs
//! exactly as they were. A change of the method changes them on purpose:
//! then record the new digests with `SKELFUSE_BLESS=1 cargo test --release
//! --test outputs_unchanged` and say in the commit what moved and why.
//!
//! The session's and the output folder's paths, which report.json,
//! report.html and manifest.json name, are replaced by `<session>` and
//! `<out>` before hashing, so the digests do not depend on where the
//! checkout is. manifest.json is left out: it names the command line and
//! the digests of the others.

mod truth_support;

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};
use truth_support::shared_session;

/// Each run: a name for its digest file, the session, `fuse`'s options.
const RUNS: [(&str, &str, &[&str]); 4] = [
    (
        "kick_full",
        "kick_cmu11_01",
        &[
            "--events",
            "--kick",
            "--c3d",
            "--c3d-imu",
            "--bvh",
            "--opensim",
        ],
    ),
    ("kick_paper", "kick_cmu11_01", &["--method", "paper"]),
    (
        "walk_full",
        "walk_cmu131_01",
        &[
            "--events",
            "--c3d",
            "--bvh",
            "--opensim",
            "--frame",
            "camera",
        ],
    ),
    ("walk_paper", "walk_cmu131_01", &["--method", "paper"]),
];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/golden")
}

/// `name  sha256` per output file, paths normalised.
fn digests(out: &Path, session: &Path) -> BTreeMap<String, String> {
    let mut found = BTreeMap::new();
    for entry in fs::read_dir(out).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == "manifest.json" {
            continue;
        }
        let mut bytes = fs::read(&path).unwrap();
        if let Ok(text) = std::str::from_utf8(&bytes) {
            bytes = text
                .replace(&session.display().to_string(), "<session>")
                .replace(&out.display().to_string(), "<out>")
                .into_bytes();
        }
        found.insert(name, format!("{:x}", Sha256::digest(&bytes)));
    }
    found
}

fn parse(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.split_once("  "))
        .map(|(hash, name)| (name.to_string(), hash.to_string()))
        .collect()
}

#[test]
fn fuse_writes_the_recorded_bytes_on_both_shared_sessions() {
    let bless = std::env::var_os("SKELFUSE_BLESS").is_some_and(|v| !v.is_empty());
    for (run, name, options) in RUNS {
        let Some(session) = shared_session(name) else {
            continue;
        };
        let out = tempfile::tempdir().unwrap();
        let status = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
            .arg("fuse")
            .arg(&session)
            .arg("--out")
            .arg(out.path())
            .args(options)
            .output()
            .expect("run skelfuse");
        assert!(
            status.status.success(),
            "{run}: {}",
            String::from_utf8_lossy(&status.stderr)
        );
        let found = digests(out.path(), &session);
        let file = golden_dir().join(format!("{run}.sha256"));
        if bless {
            let text: String = found.iter().map(|(n, h)| format!("{h}  {n}\n")).collect();
            fs::create_dir_all(golden_dir()).unwrap();
            fs::write(&file, text).unwrap();
            continue;
        }
        let expected = parse(&fs::read_to_string(&file).unwrap());
        assert_eq!(
            found.keys().collect::<Vec<_>>(),
            expected.keys().collect::<Vec<_>>(),
            "{run}: the set of files changed"
        );
        let changed: Vec<&String> = found
            .iter()
            .filter(|(n, h)| expected.get(*n) != Some(h))
            .map(|(n, _)| n)
            .collect();
        assert!(
            changed.is_empty(),
            "{run}: these files changed: {changed:?}"
        );
    }
}
