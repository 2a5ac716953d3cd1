//! skelfuse-core: the method of Destelle et al. (EUSIPCO 2014) and what
//! skelfuse adds to it, on data in memory. One module per step: each IMU's
//! orientation ([`orientation`]), the clocks ([`sync`]), the sensors tied to
//! the camera and the bones ([`calibration`]), the skeleton ([`skeleton`])
//! and its fusion over time ([`fusion`]), joint angles ([`angles`]), key
//! events ([`events`]), scoring against a gold standard ([`eval`]) and the
//! steps in order ([`pipeline`]), long per-instant work on every core
//! ([`parallel`]), sorted times searched onward ([`seek`]). The recorded session is data
//! ([`session`]); reading it from files is `skelfuse-io`'s. Nothing here
//! opens a file, a socket or the terminal.
//!
//! ```
//! use skelfuse_core::imu::ImuSample;
//! use skelfuse_core::orientation::madgwick::{Madgwick, Settings};
//! use skelfuse_core::orientation::OrientationFilter;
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
pub mod fusion;
pub mod imu;
pub mod orientation;
pub mod parallel;
pub mod pipeline;
pub mod rng;
pub mod seek;
pub mod session;
pub mod signal;
pub mod skeleton;
pub mod sync;
