//! Synchronisation of the sensor and camera clocks by the vertical-jump
//! landings (paper section 3.1): every IMU and the Kinect run on their own
//! clock; the subject's jumps are physical events that all devices see at the
//! same instant, so matching them gives each device's map onto the session
//! clock (the clock sensor's own time).
//!
//! The pieces, each in its own file:
//! - [`imu_landing`]: landing impacts in the accelerometer norm, located to a
//!   fraction of a sample (the onset of the impact after free fall);
//! - [`kinect_jump`]: the flights in the Kinect torso height, located by their
//!   ballistic apex (a parabola of known curvature g);
//! - [`pattern`]: picking the jumps out of the candidates (a regular run) and
//!   matching one device's events to the clock sensor's;
//! - [`motion`]: each clock's drift over the whole recording, from the
//!   bones' angular speed felt by the gyros and seen by the camera;
//! - [`clock`]: the clock map `session = offset + rate * own` and its fit;
//! - `line`: the least-squares straight line the fits share;
//! - [`session_sync`]: [`synchronise`], which does all of it for a session
//!   and reports what it noticed ([`SyncWarning`]), in the style of the xio
//!   Fusion library's flags.
//!
//! This is math core: it takes in-memory samples and frames, never files.

pub mod clock;
pub mod imu_landing;
pub mod kinect_jump;
mod line;
pub mod motion;
pub mod pattern;
pub mod session_sync;

#[cfg(test)]
mod synth;

use std::fmt;

pub use clock::{fit_clock, fit_clock_with, ClockFit, ClockMap, DriftRule};
pub use imu_landing::{
    detect_landings, detect_landings_with, landing_candidates, Landing, LandingSettings,
};
pub use kinect_jump::{
    detect_kinect_landings, detect_kinect_landings_with, kinect_jump_candidates, KinectJump,
    KinectJumpSettings,
};
pub use session_sync::{
    synchronise, DeviceSync, LandingMatch, SensorData, SyncRequest, SyncResult, SyncSettings,
};

/// Standard gravity, m/s^2: the free-fall reference of both detectors.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// What the synchronisation could not do. Each names the device (`sensor RA`,
/// `kinect`) and what was missing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SyncError {
    /// Fewer jump events than the manifest announces.
    #[error("{device}: found {found} landings, expected {expected} {scope}")]
    NotEnoughLandings {
        /// The device: `sensor NAME` or `kinect`.
        device: String,
        /// Landings (jump events) found.
        found: usize,
        /// Jumps the manifest announces.
        expected: usize,
        /// Where it looked: "in the window [a, b] s" or "in its recording".
        scope: String,
    },
    /// The device's data cannot be used at all (empty, all NaN, ...).
    #[error("{device}: {reason}")]
    NoData {
        /// The sensor or camera.
        device: String,
        /// Why it gives nothing to synchronise on.
        reason: String,
    },
    /// The request itself is inconsistent (no such clock sensor, 0 jumps, ...).
    #[error("sync request: {0}")]
    BadRequest(String),
    /// A clock fit was asked for impossible data.
    #[error("clock fit: {0}")]
    ClockFit(String),
}

impl SyncError {
    /// The same error, naming `device` instead of the detector's generic name.
    pub(crate) fn for_device(self, device: &str) -> Self {
        match self {
            SyncError::NotEnoughLandings {
                found,
                expected,
                scope,
                ..
            } => SyncError::NotEnoughLandings {
                device: device.to_owned(),
                found,
                expected,
                scope,
            },
            SyncError::NoData { reason, .. } => SyncError::NoData {
                device: device.to_owned(),
                reason,
            },
            other => other,
        }
    }
}

/// Something the synchronisation noticed about one device: it did its job,
/// but the caller should know. Indices refer to the clock sensor's jumps, in
/// time order, from 0.
#[derive(Debug, Clone, PartialEq)]
pub enum SyncWarning {
    /// The rate was kept at 1: the landings span too little time for a drift
    /// fit to beat the crystal tolerance. `rate_std_error_ppm` is what a fit
    /// would have reached.
    RateNotObservable {
        /// The standard error a rate fit would have reached, ppm.
        rate_std_error_ppm: f64,
    },
    /// A fitted rate further from 1 than any crystal clock drifts; rate 1 kept.
    ImplausibleRate {
        /// The fitted rate (session seconds per device second).
        rate: f64,
    },
    /// The device shows no event for this jump.
    LandingMissing {
        /// The jump, from 0 in time order.
        jump: usize,
    },
    /// The event was found but did not fit the others; left out of the fit.
    LandingRejected {
        /// The jump, from 0 in time order.
        jump: usize,
        /// Its residual from the others' fit, s.
        residual_s: f64,
    },
    /// The impact onset had to be interpolated across a missing sample.
    OnsetOverGap {
        /// The jump, from 0 in time order.
        jump: usize,
    },
    /// The Kinect flight was fitted on few frames (drops, tracking loss).
    FewFlightFrames {
        /// The jump, from 0 in time order.
        jump: usize,
        /// Camera frames in its flight.
        frames: usize,
    },
    /// Another shift of the jump pattern matched as many events.
    AmbiguousMatch {
        /// The other shift, s.
        other_shift_s: f64,
    },
}

impl fmt::Display for SyncWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SyncWarning::RateNotObservable { rate_std_error_ppm } => write!(
                f,
                "rate kept at 1: drift not observable from these landings \
                 (a fit would have a standard error of {rate_std_error_ppm:.0} ppm)"
            ),
            SyncWarning::ImplausibleRate { rate } => {
                write!(f, "fitted rate {rate} is implausible; rate kept at 1")
            }
            SyncWarning::LandingMissing { jump } => write!(f, "jump {jump}: no landing found"),
            SyncWarning::LandingRejected { jump, residual_s } => write!(
                f,
                "jump {jump}: landing off by {:.1} ms from the others, left out",
                residual_s * 1e3
            ),
            SyncWarning::OnsetOverGap { jump } => {
                write!(
                    f,
                    "jump {jump}: impact onset interpolated over a missing sample"
                )
            }
            SyncWarning::FewFlightFrames { jump, frames } => {
                write!(f, "jump {jump}: flight fitted on only {frames} frames")
            }
            SyncWarning::AmbiguousMatch { other_shift_s } => write!(
                f,
                "the jump pattern also matches as well at a shift of {other_shift_s:.3} s"
            ),
        }
    }
}

/// Checks a search interval: finite and increasing.
fn check_search(search: Option<(f64, f64)>) -> Result<(), SyncError> {
    match search {
        Some((a, b)) if !(a.is_finite() && b.is_finite() && a < b) => Err(SyncError::BadRequest(
            format!("search interval [{a}, {b}] is not a finite increasing interval"),
        )),
        _ => Ok(()),
    }
}

/// A jump search needs at least one jump.
fn check_jumps(jumps: usize) -> Result<(), SyncError> {
    if jumps == 0 {
        return Err(SyncError::BadRequest("0 jumps asked for".to_owned()));
    }
    Ok(())
}

/// How an error says where it looked.
fn scope_text(search: Option<(f64, f64)>) -> String {
    match search {
        Some((a, b)) => format!("in the window [{a:.3}, {b:.3}] s"),
        None => "in its recording".to_owned(),
    }
}

/// Median of a slice (NaN-free input); `None` when empty.
fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}
