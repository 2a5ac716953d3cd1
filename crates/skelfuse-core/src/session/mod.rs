//! The recorded session as data: the manifest, each sensor's samples on its
//! own clock, the camera's frames and the optional gold standard. The
//! session folder's reader (`skelfuse-io`) makes it; every step of the
//! method reads it; nothing here touches a file.

pub mod imu_series;
pub mod manifest;
pub mod reference;

use std::path::PathBuf;

pub use crate::skeleton::{Joint, KinectFrame, KinectJoint};
pub use imu_series::{FullScale, ImuSeries, SetAside, FULL_SCALE_HEADROOM};
pub use manifest::{
    CalibrationConfig, ImuConfig, Interval, Manifest, Segment, SensorConfig, StandPose, SyncConfig,
    SyncMethod, DEFAULT_ACC_RANGE_G, DEFAULT_GYR_RANGE_DPS, FORMAT, MAX_RATE_HZ,
    QUATERNION_NORM_TOLERANCE,
};
pub use reference::{ReferenceAngles, REFERENCE_COLUMNS};

/// One sensor as declared in the manifest, with its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorRecording {
    /// The manifest's name for it, e.g. `RA`.
    pub name: String,
    /// The segment it is strapped to.
    pub segment: Segment,
    /// Its samples, on its own clock.
    pub series: ImuSeries,
    /// Readings past the device's full scale (the manifest's
    /// `acc_range_g` / `gyr_range_dps`), made gaps in `series`.
    pub set_aside: Vec<SetAside>,
}

/// A whole session, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// The session folder.
    pub dir: PathBuf,
    /// The validated `session.toml`.
    pub manifest: Manifest,
    /// One per declared sensor, in [`Segment::ALL`] order.
    pub imus: Vec<SensorRecording>,
    /// Camera frames, camera clock, strictly increasing times.
    pub kinect: Vec<KinectFrame>,
    /// `None` when the folder has no reference.csv.
    pub reference: Option<ReferenceAngles>,
}

impl Session {
    /// The sensor with the manifest name `name`.
    pub fn sensor(&self, name: &str) -> Option<&SensorRecording> {
        self.imus.iter().find(|s| s.name == name)
    }

    /// The sensor strapped to `segment`, if there is one.
    pub fn sensor_for(&self, segment: Segment) -> Option<&SensorRecording> {
        self.imus.iter().find(|s| s.segment == segment)
    }

    /// The sensor whose clock is the session clock (always present: the
    /// manifest check guarantees it).
    pub fn clock_sensor(&self) -> Option<&SensorRecording> {
        self.sensor(&self.manifest.imu.clock)
    }
}
