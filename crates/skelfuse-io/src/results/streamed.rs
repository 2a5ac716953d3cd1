//! skeleton.csv and orientations.csv written as the fusion makes them: a
//! long session's poses and sensor orientations are most of its memory, and
//! nothing after the fusion needs them whole unless events or exports are
//! asked for. Each block of instants is formatted on the thread that fused
//! it and written in order into a staged file ([`StagedFile`]) that appears
//! only when the run's set is sealed. The bytes are those of
//! [`super::skeleton_csv::write_skeleton_csv`] and
//! [`super::angles_csv::write_angles_csv`] on the same values.

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::path::PathBuf;
use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use skelfuse_core::eval::instants::nearest;
use skelfuse_core::pipeline::instants::{
    orientation_column_names, quaternion_parts, FusedInstants, FusionPlan, InstantSink,
    KeptInstants,
};
use skelfuse_core::skeleton::Pose;

use crate::atomic::{StagedFile, WriteError};
use crate::results::angles_csv::{invalid, push_value, write_header_of};
use crate::results::numbers::push_shortest;
use crate::results::skeleton_csv::{header as skeleton_header, push_skeleton_row};

/// What of the instants is kept in memory beside the files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Every pose and orientation (events and exports read them).
    Everything,
    /// The poses at the instants nearest each camera frame: the skeleton
    /// figure's panels are drawn at camera frames.
    AtCameraFrames,
}

/// The two files being written, and what is kept.
pub struct StreamedCsvs {
    skeleton: FileWriter,
    orientations: FileWriter,
    kept: Kept,
    last_time_s: Option<f64>,
}

/// Blocks of text waiting for a file's thread: writing and hashing keep up
/// with the fusion, so a short queue only smooths it (measured: 8 gave the
/// same wall time and memory).
const QUEUED_BLOCKS: usize = 2;

/// A staged file written on a thread of its own: the fusion hands it each
/// block's text in order and goes on fusing while it is written and hashed.
struct FileWriter {
    path: PathBuf,
    blocks: Option<SyncSender<String>>,
    /// Texts written, sent back so their room serves the next blocks.
    emptied: Receiver<String>,
    thread: Option<JoinHandle<Result<StagedFile, WriteError>>>,
}

/// A writer dropped before its file was taken waits for its thread, so the
/// uncommitted file is gone when it is.
impl Drop for FileWriter {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.join();
        }
    }
}

impl FileWriter {
    fn spawn(mut file: StagedFile) -> Self {
        let path = file.path().to_path_buf();
        let (blocks, received) = sync_channel::<String>(QUEUED_BLOCKS);
        let (give_back, emptied) = channel();
        let thread = std::thread::spawn(move || {
            for text in received {
                file.write_all(text.as_bytes()).map_err(|e| file.error(e))?;
                // The fusion may be done and not want it back.
                let _ = give_back.send(text);
            }
            file.flush().map_err(|e| file.error(e))?;
            Ok(file)
        });
        Self {
            path,
            blocks: Some(blocks),
            emptied,
            thread: Some(thread),
        }
    }

    /// Sends `text` to be written, leaving an emptied earlier text (or
    /// none) in its place.
    fn send(&mut self, text: &mut String) -> Result<(), WriteError> {
        let mut spare = self.emptied.try_recv().unwrap_or_default();
        spare.clear();
        std::mem::swap(text, &mut spare);
        let sent = match &self.blocks {
            Some(blocks) => blocks.send(spare).is_ok(),
            None => false,
        };
        match sent {
            true => Ok(()),
            // The thread stopped on an error: that is the one to tell.
            false => Err(self.join().err().unwrap_or_else(|| self.stopped())),
        }
    }

    /// The file, all of it written, once the thread is done.
    fn join(&mut self) -> Result<StagedFile, WriteError> {
        self.blocks = None;
        let thread = self.thread.take().ok_or_else(|| self.stopped())?;
        thread.join().unwrap_or_else(|_| Err(self.stopped()))
    }

    fn stopped(&self) -> WriteError {
        self.error(io::Error::other("its writer stopped"))
    }

    fn error(&self, source: io::Error) -> WriteError {
        WriteError {
            path: self.path.clone(),
            source,
        }
    }
}

/// What a run kept of its instants.
#[derive(Debug, Clone)]
pub enum Kept {
    /// Everything.
    Everything(KeptInstants),
    /// The poses at these rows of the output.
    Poses(BTreeMap<usize, Pose>),
}

/// One block's rows as text, and what was wrong with them.
#[derive(Debug, Default)]
pub struct CsvBlock {
    skeleton: String,
    orientations: String,
    refused: Option<Refused>,
}

/// A block's rows a reader would reject: which file, and why.
#[derive(Debug)]
struct Refused {
    skeleton_too: bool,
    why: io::Error,
}

impl StreamedCsvs {
    /// Writes into `skeleton` and `orientations` (staged in the run's
    /// folder), keeping `keep` in memory.
    pub fn new(skeleton: StagedFile, orientations: StagedFile, keep: Keep) -> Self {
        Self {
            skeleton: FileWriter::spawn(skeleton),
            orientations: FileWriter::spawn(orientations),
            // The rows to keep at are known once the fusion says its plan.
            kept: match keep {
                Keep::Everything => Kept::Everything(KeptInstants::default()),
                Keep::AtCameraFrames => Kept::Poses(BTreeMap::new()),
            },
            last_time_s: None,
        }
    }

    /// The two files, whole but not yet in place, and what was kept.
    pub fn finish(mut self) -> Result<(StagedFile, StagedFile, Kept), WriteError> {
        let skeleton = self.skeleton.join()?;
        let orientations = self.orientations.join()?;
        Ok((skeleton, orientations, self.kept))
    }
}

impl InstantSink for StreamedCsvs {
    type Block = CsvBlock;
    type Error = WriteError;

    fn begin(&mut self, plan: &FusionPlan<'_>) -> Result<(), WriteError> {
        self.skeleton
            .send(&mut format!("{}\n", skeleton_header()))?;
        let names: Vec<String> = orientation_column_names(plan.sensors).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let mut header = Vec::new();
        write_header_of(&mut header, &names).map_err(|e| self.orientations.error(e))?;
        self.orientations
            .send(&mut String::from_utf8_lossy(&header).into_owned())?;
        if let Kept::Poses(poses) = &mut self.kept {
            *poses = plan
                .kinect
                .iter()
                .filter_map(|f| nearest(plan.time_s, f.time_s))
                .map(|row| (row, Pose::default()))
                .collect();
        }
        Ok(())
    }

    fn prepare(instants: &FusedInstants<'_>, block: &mut CsvBlock) -> Result<(), WriteError> {
        block.skeleton.clear();
        block.orientations.clear();
        block.refused = None;
        let times = instants.time_s;
        if let Some(k) =
            (0..times.len()).find(|&k| !times[k].is_finite() || (k > 0 && times[k] <= times[k - 1]))
        {
            block.refused = Some(Refused {
                skeleton_too: true,
                why: invalid(format!(
                    "instant {}: time {} is not finite and after the previous",
                    instants.first + k,
                    times[k]
                )),
            });
            return Ok(());
        }
        for (k, (&t, pose)) in times.iter().zip(instants.poses).enumerate() {
            push_skeleton_row(&mut block.skeleton, t, pose);
            if let Err(why) = push_orientation_row(&mut block.orientations, t, instants, k) {
                block.refused = Some(Refused {
                    skeleton_too: false,
                    why,
                });
                return Ok(());
            }
        }
        Ok(())
    }

    fn take(
        &mut self,
        instants: &FusedInstants<'_>,
        block: &mut CsvBlock,
    ) -> Result<(), WriteError> {
        let out_of_order = match (self.last_time_s, instants.time_s.first()) {
            (Some(last), Some(&first)) => first <= last,
            _ => false,
        };
        if out_of_order {
            let why = invalid(format!(
                "instant {}: time not after the previous",
                instants.first
            ));
            return Err(self.skeleton.error(why));
        }
        if let Some(refused) = block.refused.take() {
            return Err(match refused.skeleton_too {
                true => self.skeleton.error(refused.why),
                false => self.orientations.error(refused.why),
            });
        }
        self.last_time_s = instants.time_s.last().copied().or(self.last_time_s);
        self.skeleton.send(&mut block.skeleton)?;
        self.orientations.send(&mut block.orientations)?;
        match &mut self.kept {
            Kept::Everything(all) => all.keep(instants),
            Kept::Poses(poses) => {
                let rows = instants.first..instants.first + instants.poses.len();
                for (row, pose) in poses.range_mut(rows) {
                    *pose = instants.poses[row - instants.first];
                }
            }
        }
        Ok(())
    }
}

/// One orientations.csv row: the time, then each sensor's w, x, y, z
/// (empty in its gaps), as the angle files write their rows.
fn push_orientation_row(
    line: &mut String,
    time_s: f64,
    instants: &FusedInstants<'_>,
    k: usize,
) -> io::Result<()> {
    push_shortest(line, time_s);
    for (name, q) in instants.sensors.iter().zip(instants.orientations_at(k)) {
        for (part, value) in ["qw", "qx", "qy", "qz"].iter().zip(quaternion_parts(q)) {
            line.push(',');
            push_value(line, format_args!("{name}_{part}"), value)?;
        }
    }
    line.push('\n');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::angles_csv::write_angles_csv;
    use crate::results::skeleton_csv::write_skeleton_csv;
    use nalgebra::{UnitQuaternion, Vector3};
    use skelfuse_core::skeleton::{Joint, KinectFrame, KinectJoint};

    /// A few blocks of made-up instants, through the sink as the fusion
    /// hands them out.
    fn stream(keep: Keep, times: &[f64], block: usize) -> (String, String, Kept) {
        let dir = tempfile::tempdir().unwrap();
        let sensors = ["RF".to_string(), "T".to_string()];
        let poses: Vec<Pose> = times
            .iter()
            .enumerate()
            .map(|(k, _)| {
                let mut p = Pose::from_positions(std::array::from_fn(|j| {
                    Vector3::new(k as f64 * 0.1, j as f64 / 3.0, -1.0 / (k + 1) as f64)
                }));
                if k % 3 == 1 {
                    p.set(Joint::LeftHand, None);
                }
                p
            })
            .collect();
        let orientations: Vec<Option<UnitQuaternion<f64>>> = (0..times.len() * 2)
            .map(|i| {
                (i % 5 != 3)
                    .then(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), i as f64 / 7.0))
            })
            .collect();
        let kinect: Vec<KinectFrame> = [0.031, 0.2]
            .iter()
            .map(|&t| KinectFrame {
                time_s: t,
                joints: [KinectJoint {
                    position: None,
                    confidence: 0.0,
                }; Joint::COUNT],
            })
            .collect();
        let mut sink = StreamedCsvs::new(
            StagedFile::create(&dir.path().join("skeleton.csv")).unwrap(),
            StagedFile::create(&dir.path().join("orientations.csv")).unwrap(),
            keep,
        );
        sink.begin(&FusionPlan {
            time_s: times,
            sensors: &sensors,
            kinect: &kinect,
        })
        .unwrap();
        for first in (0..times.len()).step_by(block) {
            let end = (first + block).min(times.len());
            let instants = FusedInstants {
                first,
                time_s: &times[first..end],
                poses: &poses[first..end],
                orientations: &orientations[2 * first..2 * end],
                sensors: &sensors,
            };
            let mut text = CsvBlock::default();
            StreamedCsvs::prepare(&instants, &mut text).unwrap();
            sink.take(&instants, &mut text).unwrap();
        }
        let (skeleton, orientation_file, kept) = sink.finish().unwrap();
        skeleton.commit().unwrap();
        orientation_file.commit().unwrap();
        let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
        let streamed = (read("skeleton.csv"), read("orientations.csv"));

        // The whole-series writers on the same values.
        let mut whole = KeptInstants::default();
        whole.keep(&FusedInstants {
            first: 0,
            time_s: times,
            poses: &poses,
            orientations: &orientations,
            sensors: &sensors,
        });
        let (skeleton, columns) = whole.into_parts(times);
        write_skeleton_csv(&dir.path().join("whole_skeleton.csv"), times, &skeleton).unwrap();
        write_angles_csv(&dir.path().join("whole_orientations.csv"), &columns).unwrap();
        assert_eq!(streamed.0, read("whole_skeleton.csv"));
        assert_eq!(streamed.1, read("whole_orientations.csv"));
        (streamed.0, streamed.1, kept)
    }

    #[test]
    fn streamed_files_are_the_whole_series_writers_bytes() {
        let times: Vec<f64> = (0..23).map(|k| 0.01 * k as f64).collect();
        let (skeleton, orientations, kept) = stream(Keep::AtCameraFrames, &times, 5);
        assert_eq!(skeleton.lines().count(), 24);
        assert!(orientations.starts_with("time_s,RF_qw,RF_qx,RF_qy,RF_qz,T_qw,"));
        // The rows nearest the camera's frames at 0.031 s and 0.2 s.
        let Kept::Poses(poses) = &kept else {
            panic!("{kept:?}")
        };
        assert_eq!(poses.keys().copied().collect::<Vec<_>>(), [3, 20]);
        let x = poses[&20].position(Joint::Head).unwrap().x;
        assert_eq!(x, 20.0 * 0.1);
    }

    #[test]
    fn everything_kept_is_the_whole_skeleton() {
        let times: Vec<f64> = (0..9).map(|k| 1.0 + 0.004 * k as f64).collect();
        let (_, _, kept) = stream(Keep::Everything, &times, 4);
        let Kept::Everything(all) = kept else {
            panic!("{kept:?}")
        };
        let (skeleton, orientations) = all.into_parts(&times);
        assert_eq!(skeleton.len(), 9);
        assert_eq!(orientations.columns.len(), 8);
        assert_eq!(orientations.time_s, times);
    }

    #[test]
    fn instants_out_of_order_are_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let sensors = ["T".to_string()];
        let path = dir.path().join("skeleton.csv");
        let mut sink = StreamedCsvs::new(
            StagedFile::create(&path).unwrap(),
            StagedFile::create(&dir.path().join("orientations.csv")).unwrap(),
            Keep::AtCameraFrames,
        );
        let times = [0.0, 0.01, 0.01];
        sink.begin(&FusionPlan {
            time_s: &times,
            sensors: &sensors,
            kinect: &[],
        })
        .unwrap();
        let poses = [Pose::default(); 3];
        let instants = FusedInstants {
            first: 0,
            time_s: &times,
            poses: &poses,
            orientations: &[None; 3],
            sensors: &sensors,
        };
        let mut block = CsvBlock::default();
        StreamedCsvs::prepare(&instants, &mut block).unwrap();
        let e = sink.take(&instants, &mut block).unwrap_err().to_string();
        assert!(e.contains("skeleton.csv") && e.contains("instant 2"), "{e}");
        drop(sink);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
