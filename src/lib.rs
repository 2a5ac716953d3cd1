//! skelfuse: a Kinect depth-camera skeleton fused with wearable inertial
//! sensors into an accurate, high-rate human skeleton and joint angles.
//!
//! The crate follows the method of Destelle et al. (EUSIPCO 2014), one module
//! per step of it. The math core (orientation, sync, calibration, skeleton,
//! fusion, angles, eval) knows nothing of files or the terminal; `events`
//! and `pipeline` build on it, `session` and `formats` read and write files,
//! `sim` makes sessions with a known truth, `live` feeds the engine sample by
//! sample and serves the browser view, `cli` (in the binary) wires the steps.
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
// Every public item says what it is: the library is read by people who
// did not write it (and, through a Python package, by people who read no
// Rust), so a missing doc is a warning, and CI denies warnings.
#![warn(missing_docs)]

pub mod angles;
pub mod calibration;
pub mod eval;
pub mod events;
pub mod formats;
pub mod fusion;
pub mod imu;
pub mod live;
pub mod orientation;
pub mod panics;
pub mod pipeline;
pub mod session;
pub mod signal;
pub mod sim;
pub mod skeleton;
pub mod sync;
