//! skelfuse-io: everything skelfuse reads and writes. The session folder
//! ([`session`]: the strict readers of ../shared/spec/session-format.md and
//! its writer), motion capture ([`mocap`]: BVH, ASF/AMC, C3D), the result
//! files `fuse` writes and seals as one set ([`results`]), the exports for
//! other tools ([`export`]: C3D, BVH, OpenSim), the reports and figures
//! ([`report`]), device adapters ([`devices`]: Xsens, x-IMU3, Azure Kinect),
//! atomic writing ([`atomic`]) and the one-line panic report ([`panics`]).
//! The method itself is `skelfuse-core`'s; nothing here computes it.

// Every public item says what it is (CI denies warnings).
#![warn(missing_docs)]

pub mod atomic;
pub mod devices;
pub mod export;
pub mod fused;
pub mod mocap;
pub mod panics;
pub mod report;
pub mod results;
pub mod session;
