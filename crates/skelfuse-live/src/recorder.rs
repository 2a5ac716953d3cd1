//! A live session's recording written as it comes: the session folder's
//! `session.toml` first (so the folder reads as a session from the first
//! samples on), then each stream's rows appended to its file and handed to
//! the system at least once a second. A receiver killed outright leaves
//! the folder as it was a second before, every file ending at a whole row,
//! which `read_session` and `fuse` read.
//!
//! Why not the atomic writer (`atomic`) the other outputs use: a
//! recording that appears only at the end is lost with the process; here
//! what came must outlive it.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Component, Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use skelfuse_core::imu::ImuSample;
use skelfuse_io::atomic::WriteError;
use skelfuse_io::session::kinect_csv::kinect_columns;
use skelfuse_io::session::writer::{push_imu_row, push_kinect_row, write_manifest};
use skelfuse_io::session::{
    KinectFrame, Manifest, Session, IMU_COLUMNS, KINECT_FILE, MAG_COLUMNS, MANIFEST_FILE,
};

/// How long a row may wait in memory before it is handed to the system.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// One stream's file, opened on its first row.
struct Stream {
    path: PathBuf,
    file: Option<BufWriter<File>>,
    /// The layout its header chose (IMU: with magnetometer columns).
    has_mag: bool,
}

impl Stream {
    fn new(path: PathBuf) -> Self {
        Self {
            path,
            file: None,
            has_mag: false,
        }
    }

    fn fail(&self) -> impl Fn(io::Error) -> WriteError + '_ {
        |source| error(&self.path, source)
    }

    /// Appends `row` (its line end included), the file made with `header`
    /// first when this is its first row.
    fn append(&mut self, header: impl FnOnce() -> String, row: &str) -> Result<(), WriteError> {
        if self.file.is_none() {
            if let Some(dir) = self.path.parent() {
                std::fs::create_dir_all(dir).map_err(self.fail())?;
            }
            // A file already there is someone else's: never written over.
            let file = OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&self.path)
                .map_err(self.fail())?;
            let mut file = BufWriter::with_capacity(64 * 1024, file);
            file.write_all(header().as_bytes()).map_err(self.fail())?;
            self.file = Some(file);
        }
        match &mut self.file {
            Some(file) => file
                .write_all(row.as_bytes())
                .map_err(|e| error(&self.path, e)),
            None => Ok(()),
        }
    }

    fn flush(&mut self) -> Result<(), WriteError> {
        match &mut self.file {
            Some(file) => file.flush().map_err(|e| error(&self.path, e)),
            None => Ok(()),
        }
    }

    fn sync(&mut self) -> Result<(), WriteError> {
        self.flush()?;
        let fail = self.fail();
        match &self.file {
            Some(file) => file.get_ref().sync_all().map_err(fail),
            None => Ok(()),
        }
    }
}

fn error(path: &Path, source: io::Error) -> WriteError {
    WriteError {
        path: path.to_path_buf(),
        source,
    }
}

/// A session folder being recorded.
pub struct Recorder {
    dir: PathBuf,
    /// In the session's sensor order.
    imus: Vec<Stream>,
    kinect: Stream,
    flushed_at: Instant,
    row: String,
    /// What the manifest said, to write it again without a sensor that
    /// never came.
    manifest: Manifest,
    comments: Vec<String>,
}

impl Recorder {
    /// Starts recording `session`'s devices (its manifest and sensor order;
    /// its samples are not written) into `dir`: writes the manifest now.
    /// Refuses a manifest whose files would land outside `dir`.
    pub fn create(dir: &Path, session: &Session, comments: &[String]) -> Result<Self, WriteError> {
        let manifest = &session.manifest;
        let mut imus = Vec::with_capacity(session.imus.len());
        for recording in &session.imus {
            let file = manifest
                .imu
                .sensors
                .get(&recording.name)
                .map(|c| c.file.clone())
                .unwrap_or_else(|| PathBuf::from(format!("imu/{}.csv", recording.name)));
            let inside = file
                .components()
                .all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
            if !inside {
                return Err(WriteError {
                    path: dir.join(&file),
                    source: io::Error::other(format!(
                        "sensor {}'s file {} is not inside the session folder: not recorded there",
                        recording.name,
                        file.display()
                    )),
                });
            }
            imus.push(Stream::new(dir.join(file)));
        }
        write_manifest(&dir.join(MANIFEST_FILE), manifest, comments)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            imus,
            kinect: Stream::new(dir.join(KINECT_FILE)),
            flushed_at: Instant::now(),
            row: String::with_capacity(1024),
            manifest: manifest.clone(),
            comments: comments.to_vec(),
        })
    }

    /// The folder it records into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends sensor `index`'s sample with its magnetometer reading
    /// (`has_mag`: the sample came with mag fields; `mag`: their reading).
    /// Its file's columns are those of its first sample: later samples with
    /// a magnetometer in a file without one lose it; without one in a file
    /// with one, are written empty (missing), as the files say it.
    pub fn imu(
        &mut self,
        index: usize,
        sample: &ImuSample,
        has_mag: bool,
        mag: Option<&Vector3<f64>>,
    ) -> Result<(), WriteError> {
        let Some(stream) = self.imus.get_mut(index) else {
            return Ok(());
        };
        if stream.file.is_none() {
            stream.has_mag = has_mag;
        }
        let with_mag = stream.has_mag;
        self.row.clear();
        push_imu_row(&mut self.row, sample, with_mag, mag);
        self.row.push('\n');
        stream.append(
            || {
                let mut header: Vec<&str> = IMU_COLUMNS.to_vec();
                if with_mag {
                    header.extend(MAG_COLUMNS);
                }
                header.join(",") + "\n"
            },
            &self.row,
        )?;
        self.flush_if_due()
    }

    /// Appends a camera frame.
    pub fn kinect(&mut self, frame: &KinectFrame) -> Result<(), WriteError> {
        self.row.clear();
        push_kinect_row(&mut self.row, frame);
        self.row.push('\n');
        self.kinect
            .append(|| kinect_columns().join(",") + "\n", &self.row)?;
        self.flush_if_due()
    }

    /// Hands what waits to the system when the last time was a second ago
    /// (call it when nothing comes, too).
    pub fn flush_if_due(&mut self) -> Result<(), WriteError> {
        if self.flushed_at.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Hands every buffered row to the system now (not yet synced to the disk; see [`Recorder::finish`]).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        for stream in self.imus.iter_mut().chain([&mut self.kinect]) {
            stream.flush()?;
        }
        self.flushed_at = Instant::now();
        Ok(())
    }

    /// The end: everything written and on the disk.
    pub fn finish(mut self) -> Result<(), WriteError> {
        for stream in self.imus.iter_mut().chain([&mut self.kinect]) {
            stream.sync()?;
        }
        Ok(())
    }

    /// The end, with `sensors` (that sent nothing) left out of the
    /// session: the manifest written again without them, so that the
    /// recording of the others is a session `fuse` reads (their segments
    /// then follow the camera). The clock sensor cannot be left out.
    pub fn finish_without(mut self, sensors: &[String]) -> Result<(), WriteError> {
        if !sensors.is_empty() {
            self.manifest
                .imu
                .sensors
                .retain(|name, _| !sensors.contains(name));
            write_manifest(
                &self.dir.join(MANIFEST_FILE),
                &self.manifest,
                &self.comments,
            )?;
        }
        self.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::LiveSession;
    use nalgebra::Vector3;
    use skelfuse_core::pipeline::FuseOptions;
    use skelfuse_io::session::{parse_manifest, read_session};

    fn manifest(file: &str) -> skelfuse_io::session::Manifest {
        let text = format!(
            "format = \"session/1\"\n[imu]\nrate_hz = 100.0\nclock = \"T\"\n[imu.sensors.T]\nfile = \"{file}\"\nsegment = \"torso\"\n[calibration]\nplank_to_kinect = [1.0, 0.0, 0.0, 0.0]\n[sync]\nmethod = \"jumps\"\njumps = 5\n"
        );
        parse_manifest(&text, Path::new("session.toml")).expect("manifest")
    }

    /// A camera frame with one confident joint.
    fn one_joint_frame(time_s: f64) -> KinectFrame {
        let mut joints = [skelfuse_io::session::KinectJoint {
            position: None,
            confidence: 0.0,
        }; skelfuse_io::session::Joint::COUNT];
        joints[0].position = Some(Vector3::new(0.1, 0.2, 2.5));
        joints[0].confidence = 1.0;
        KinectFrame { time_s, joints }
    }

    #[test]
    fn rows_are_on_disk_after_a_flush_and_read_as_a_session() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("rec");
        let live = LiveSession::new(manifest("imu/T.csv"), &dir, FuseOptions::default());
        let mut recorder = Recorder::create(&dir, live.recording(), &[]).expect("create");
        assert!(dir.join(MANIFEST_FILE).is_file(), "the manifest first");
        let samples: Vec<ImuSample> = (0..3)
            .map(|k| {
                ImuSample::new(
                    k as f64 * 0.01,
                    Vector3::new(0.0, 0.0, 9.81),
                    Vector3::zeros(),
                )
            })
            .collect();
        for s in &samples {
            recorder.imu(0, s, false, None).expect("row");
        }
        let frame = one_joint_frame(0.02);
        recorder.kinect(&frame).expect("row");
        // Not yet finished (as when killed): what was flushed reads.
        recorder.flush().expect("flush");
        let copy = read_session(&dir).expect("a session");
        assert_eq!(copy.imus[0].series.samples, samples);
        assert_eq!(copy.kinect, [frame]);
        recorder.finish().expect("finished");
        assert_eq!(
            read_session(&dir).expect("a session").imus[0]
                .series
                .samples,
            samples
        );
    }

    #[test]
    fn a_sensor_that_sent_nothing_is_left_out_of_the_session() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("rec");
        let text = "format = \"session/1\"\n[imu]\nrate_hz = 100.0\nclock = \"T\"\n[imu.sensors.T]\nfile = \"imu/T.csv\"\nsegment = \"torso\"\n[imu.sensors.RS]\nfile = \"imu/RS.csv\"\nsegment = \"right_shank\"\n[calibration]\nplank_to_kinect = [1.0, 0.0, 0.0, 0.0]\n[sync]\nmethod = \"jumps\"\njumps = 5\n";
        let declared = parse_manifest(text, Path::new("session.toml")).expect("manifest");
        let live = LiveSession::new(declared, &dir, FuseOptions::default());
        let mut recorder = Recorder::create(&dir, live.recording(), &[]).expect("create");
        let at_rest = ImuSample::new(0.0, Vector3::new(0.0, 0.0, 9.81), Vector3::zeros());
        recorder.imu(0, &at_rest, false, None).expect("row");
        recorder.kinect(&one_joint_frame(0.0)).expect("row");
        // Declared, RS makes the folder no session: its file never came.
        assert!(read_session(&dir).is_err());
        recorder
            .finish_without(&["RS".to_owned()])
            .expect("finished");
        let session = read_session(&dir).expect("a session without RS");
        let names: Vec<&str> = session.imus.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["T"]);
        assert_eq!(session.imus[0].series.samples, [at_rest]);
    }

    #[test]
    fn a_sensor_file_outside_the_folder_is_refused() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("rec");
        // The manifest reader refuses these; a manifest made in code may not.
        for file in ["../T.csv", "/tmp/T.csv"] {
            let mut m = manifest("imu/T.csv");
            m.imu.sensors.get_mut("T").expect("T").file = PathBuf::from(file);
            let live = LiveSession::new(m, &dir, FuseOptions::default());
            let Err(e) = Recorder::create(&dir, live.recording(), &[]) else {
                panic!("{file} taken");
            };
            assert!(
                e.to_string().contains("not inside the session folder"),
                "{e}"
            );
        }
        assert!(!dir.join(MANIFEST_FILE).exists());
    }
}
