//! skelfuse: a Kinect depth-camera skeleton fused with wearable inertial
//! sensors into an accurate, high-rate human skeleton and joint angles.
//!
//! The library is the workspace's crates under one name: the method on data
//! in memory ([`skelfuse_core`]: [`orientation`], [`sync`], [`calibration`],
//! [`skeleton`], [`fusion`], [`angles`], [`events`], [`eval`],
//! [`pipeline`]), the files it reads and writes ([`skelfuse_io`]:
//! [`session`], [`mocap`], [`results`], [`export`], [`report`],
//! [`devices`]), the simulator ([`sim`]) and live streaming ([`live`]). The
//! `skelfuse` command parses arguments and calls these.
//!
//! ```
//! use skelfuse::imu::ImuSample;
//! use skelfuse::orientation::madgwick::{Madgwick, Settings};
//! use skelfuse::orientation::OrientationFilter;
//! use nalgebra::Vector3;
//!
//! let mut filter = Madgwick::new(Settings::default());
//! let at_rest = ImuSample::new(0.0, Vector3::new(0.0, 0.0, 9.81), Vector3::zeros());
//! filter.update(&at_rest);
//! assert!((filter.quaternion().w - 1.0).abs() < 1e-12);
//! ```

#![warn(missing_docs)]

pub use skelfuse_core::{
    angles, calibration, eval, events, fusion, imu, orientation, pipeline, rng, signal, skeleton,
    sync,
};
pub use skelfuse_io::{atomic, devices, export, fused, mocap, panics, report, results, session};
pub use skelfuse_live as live;
pub use skelfuse_sim as sim;
pub use {skelfuse_core, skelfuse_io};
