//! The truth folder `DIR.truth/` a simulated session carries beside it:
//! truth.json (what was simulated), truth_skeleton.csv (the true joints),
//! truth_orientations.csv (each sensor's true orientation) and reference.csv
//! (the true joint angles), in the session files' number formats.

use std::io;
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;

use skelfuse_core::skeleton::Pose;
use skelfuse_io::atomic::{write_atomically, WriteError};
use skelfuse_io::results::skeleton_csv::{self, push_joint_fields};
use skelfuse_io::session::writer::{invalid, push_fixed, write_reference_csv, write_session};
use skelfuse_io::session::REFERENCE_FILE;

use crate::truth::{Truth, TruthInfo};
use crate::Simulated;

/// Name of the simulation's truth summary in a `DIR.truth/` folder.
pub const TRUTH_JSON_FILE: &str = "truth.json";
/// Name of the true skeleton's joint positions over time in a `DIR.truth/` folder.
pub const TRUTH_SKELETON_FILE: &str = "truth_skeleton.csv";
/// Name of the true sensor orientations over time in a `DIR.truth/` folder.
pub const TRUTH_ORIENTATIONS_FILE: &str = "truth_orientations.csv";

/// `DIR.truth` beside the session folder `DIR`.
pub fn truth_dir(session_dir: &Path) -> PathBuf {
    match session_dir.file_name() {
        Some(name) => {
            let mut name = name.to_os_string();
            name.push(".truth");
            session_dir.with_file_name(name)
        }
        None => session_dir.join("truth"),
    }
}

/// Writes truth_skeleton.csv: `time_s` then the 15 joints' `_x,_y,_z`.
pub fn write_truth_skeleton<I>(path: &Path, rows: I) -> Result<(), WriteError>
where
    I: IntoIterator<Item = (f64, Pose)>,
{
    write_atomically(path, |out| {
        writeln!(out, "{}", skeleton_csv::header())?;
        let mut line = String::with_capacity(512);
        for (t, pose) in rows {
            line.clear();
            push_fixed(&mut line, t, 4);
            push_joint_fields(&mut line, &pose, |line, v| push_fixed(line, v, 5));
            line.push('\n');
            out.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

/// Writes truth_orientations.csv: `time_s` then `NAME_qw,_qx,_qy,_qz` per
/// sensor (sensor → camera).
pub fn write_truth_orientations<I, Q>(
    path: &Path,
    names: &[&str],
    rows: I,
) -> Result<(), WriteError>
where
    I: IntoIterator<Item = (f64, Q)>,
    Q: AsRef<[UnitQuaternion<f64>]>,
{
    write_atomically(path, |out| {
        let mut header = vec!["time_s".to_string()];
        for n in names {
            for c in ["qw", "qx", "qy", "qz"] {
                header.push(format!("{n}_{c}"));
            }
        }
        writeln!(out, "{}", header.join(","))?;
        let mut line = String::with_capacity(512);
        // Each sensor's quaternion keeps the sign of its previous row (w >= 0
        // on the first), so that the columns are continuous in time.
        let mut previous: Vec<Option<UnitQuaternion<f64>>> = vec![None; names.len()];
        for (t, qs) in rows {
            let qs = qs.as_ref();
            if qs.len() != names.len() {
                return Err(invalid(format!(
                    "{} orientations for {} sensors",
                    qs.len(),
                    names.len()
                )));
            }
            line.clear();
            push_fixed(&mut line, t, 4);
            for (q, prev) in qs.iter().zip(previous.iter_mut()) {
                let flip = match prev {
                    Some(p) => p.coords.dot(&q.coords) < 0.0,
                    None => q.w < 0.0,
                };
                let s = if flip { -1.0 } else { 1.0 };
                *prev = Some(UnitQuaternion::new_unchecked(q.into_inner() * s));
                for v in [q.w, q.i, q.j, q.k] {
                    line.push(',');
                    push_fixed(&mut line, s * v, 6);
                }
            }
            line.push('\n');
            out.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

/// Writes the simulation's truth summary (truth.json) to `path` atomically, pretty-printed with a final newline.
pub fn write_truth_json(path: &Path, info: &TruthInfo) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        serde_json::to_writer_pretty(&mut *out, info).map_err(io::Error::other)?;
        out.write_all(b"\n")
    })
}

/// Writes the truth folder.
pub fn write_truth(truth_dir: &Path, truth: &Truth) -> Result<(), WriteError> {
    write_reference_csv(&truth_dir.join(REFERENCE_FILE), &truth.reference())?;
    write_truth_skeleton(
        &truth_dir.join(TRUTH_SKELETON_FILE),
        truth.rows.iter().map(|r| (r.time_s, r.pose)),
    )?;
    let names = crate::SENSORS.map(|s| s.0);
    write_truth_orientations(
        &truth_dir.join(TRUTH_ORIENTATIONS_FILE),
        &names,
        truth.rows.iter().map(|r| (r.time_s, r.orientations)),
    )?;
    write_truth_json(&truth_dir.join(TRUTH_JSON_FILE), &truth.info)
}

/// Writes a simulated session into `dir` and its truth into `DIR.truth`
/// (the same bytes as [`crate::write_session`] for the same clip and
/// settings). truth.json's `name` becomes the folder's name.
pub fn write_simulated(dir: &Path, sim: &Simulated, comments: &[String]) -> Result<(), WriteError> {
    write_session(dir, &sim.session, comments)?;
    let mut truth = sim.truth.clone();
    if let Some(name) = dir.file_name() {
        truth.info.name = name.to_string_lossy().into_owned();
    }
    write_truth(&truth_dir(dir), &truth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_folder_is_beside_the_session() {
        assert_eq!(
            truth_dir(Path::new("/a/b/kick")),
            PathBuf::from("/a/b/kick.truth")
        );
        assert_eq!(truth_dir(Path::new("kick")), PathBuf::from("kick.truth"));
    }
}
