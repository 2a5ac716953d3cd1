//! Clocks from the motion: how far each device's clock map drifts from the
//! session clock over the whole recording, from the angular speed of the
//! bones, which every IMU feels in its gyroscope and the camera sees in its
//! joints.
//!
//! The signal needs no frame and no calibration: a sensor strapped with x
//! along its bone (spec, sensor mounting; the torso sensor's x runs along the
//! spine) turns its bone's direction at the speed `|(w_y, w_z)|` of its gyro,
//! and the camera shows the same speed as the angle its bone turns from one
//! frame to the next. A strap a few degrees off the bone changes the speed
//! by the cosine of that, not its timing. Both speeds are put on one uniform
//! grid of the session clock through each device's current map and smoothed
//! by the same zero-phase Gaussian; each window of the recording is then
//! cross-correlated, and the lag of the best correlation is how far the two
//! maps disagree there. Windows are visited outward from an anchor, each
//! searched near the lag of its neighbour, so a drift of hundreds of
//! milliseconds over an hour is followed without ever jumping a gait cycle.
//!
//! A straight line through the lags of the whole recording gives the drift
//! of each IMU against the camera. Camera lags carry a constant bias (the
//! shape of a joint's path seen at 30 Hz, the tracker's smoothing), so with
//! jumps the line's *slope* is used and the jumps keep the offset where they
//! measured it; the line's scatter gives the slope's standard error.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::imu::ImuSample;
use crate::signal::gaussian_smooth;
use crate::skeleton::{Joint, KinectFrame};

use super::clock::{ClockFit, ClockMap};
use super::line::LineFit;
use super::session_sync::{DeviceSync, SyncResult};
use super::SyncError;

/// Tuning of the motion clocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSettings {
    /// The common grid's rate, Hz: fine enough that the correlation peak's
    /// parabola places the lag to a fraction of a millisecond.
    pub grid_hz: f64,
    /// The Gaussian's standard deviation, s, applied to both speeds: it
    /// takes the camera's frame-to-frame noise down and leaves the motion
    /// (human segment motion is below 10 Hz).
    pub smooth_s: f64,
    /// Length of one correlation window, s.
    pub window_s: f64,
    /// Distance between the windows' centres, s.
    pub step_s: f64,
    /// How far the first window's lag is searched, s: a jump map is within
    /// tens of milliseconds, well inside half a gait cycle.
    pub first_search_s: f64,
    /// How far each later window is searched from its neighbour's lag, s:
    /// a drift of 500 ppm moves the lag 10 ms in 20 s.
    pub search_s: f64,
    /// A window whose best correlation is below this is left out: the
    /// subject stood still or the camera lost the segment.
    pub min_correlation: f64,
    /// The same for two sensors' accelerometer norms, lower: a forearm
    /// and the chest share the foot strikes but little else (correlations
    /// of 0.3-0.7 in walking), and the search stays near the neighbour's
    /// lag, so a weak peak is still the right one.
    pub acc_min_correlation: f64,
    /// A window needs this share of its grid covered by both speeds.
    pub min_coverage: f64,
    /// Camera frames further apart than this give no speed, s.
    pub camera_max_step_s: f64,
    /// IMU samples further apart than this leave a gap on the grid, s.
    pub imu_max_step_s: f64,
    /// The Gaussian for the accelerometer norms compared between sensors,
    /// s: narrow, since the foot strikes that all sensors feel last tens
    /// of milliseconds.
    pub acc_smooth_s: f64,
}

impl Default for MotionSettings {
    fn default() -> Self {
        Self {
            grid_hz: 100.0,
            smooth_s: 0.05,
            window_s: 30.0,
            step_s: 15.0,
            first_search_s: 0.3,
            search_s: 0.06,
            min_correlation: 0.5,
            acc_min_correlation: 0.25,
            min_coverage: 0.5,
            camera_max_step_s: 0.1,
            imu_max_step_s: 0.1,
            acc_smooth_s: 0.01,
        }
    }
}

/// A speed on a uniform grid of the session clock: `t0_s + k / rate`, NaN
/// where the device had nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedGrid {
    /// Time of the first value, session clock, s.
    pub t0_s: f64,
    /// Grid step, s (1 / the grid's rate).
    pub step_s: f64,
    /// The smoothed speed at each grid time, rad/s; NaN where the device had
    /// nothing.
    pub values: Vec<f64>,
}

impl SpeedGrid {
    fn time(&self, k: usize) -> f64 {
        self.t0_s + k as f64 * self.step_s
    }
}

/// The grid every device's speed is put on: `[t0, t1]` of the session
/// clock at `settings.grid_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpan {
    /// First grid time, session clock, s.
    pub t0_s: f64,
    /// Last grid time (at most), session clock, s.
    pub t1_s: f64,
}

impl GridSpan {
    fn len(&self, step_s: f64) -> usize {
        (((self.t1_s - self.t0_s) / step_s).floor().max(0.0) as usize) + 1
    }
}

/// How fast an IMU's bone turns, rad/s, at each sample: the gyro rate
/// about the two axes across the bone.
pub fn imu_bone_speed(sample: &ImuSample) -> f64 {
    sample.gyr.y.hypot(sample.gyr.z)
}

/// The IMU's bone speed on the grid, its sample times mapped by `map`.
pub fn imu_speed_grid(
    samples: &[ImuSample],
    map: &ClockMap,
    span: GridSpan,
    settings: &MotionSettings,
) -> SpeedGrid {
    imu_grid(samples, map, span, settings, settings.smooth_s, |s| {
        s.gyr
            .iter()
            .all(|v| v.is_finite())
            .then(|| imu_bone_speed(s))
    })
}

/// How fast an IMU turns about anything but `axis` (unit, its frame),
/// rad/s: for the two sensors of a knee or an elbow, each with the hinge
/// axis in its own frame, one speed at every instant, whatever the joint
/// does: the distal segment turns as the proximal one plus the flexion rate
/// about the shared axis `a`, so `ω × a` is one vector for both, and its
/// length is frame-free. The gyros themselves then time the two sensors
/// against each other, sharper than the foot strikes their accelerometers
/// share (which reach a thigh and a shank milliseconds apart).
pub fn imu_off_hinge_speed(sample: &ImuSample, axis: &Vector3<f64>) -> f64 {
    sample.gyr.cross(axis).norm()
}

/// The IMU's [`imu_off_hinge_speed`] on the grid.
pub fn imu_off_hinge_grid(
    samples: &[ImuSample],
    map: &ClockMap,
    axis: &Vector3<f64>,
    span: GridSpan,
    settings: &MotionSettings,
) -> SpeedGrid {
    imu_grid(samples, map, span, settings, settings.smooth_s, |s| {
        s.gyr
            .iter()
            .all(|v| v.is_finite())
            .then(|| imu_off_hinge_speed(s, axis))
    })
}

/// The IMU's accelerometer norm on the grid, m/s²: frame-free like the
/// bone speed, and what two sensors of one body share (each foot strike's
/// shock, the body's bounce), so that two sensors' clocks can be compared
/// without the camera.
pub fn imu_acc_grid(
    samples: &[ImuSample],
    map: &ClockMap,
    span: GridSpan,
    settings: &MotionSettings,
) -> SpeedGrid {
    imu_grid(samples, map, span, settings, settings.acc_smooth_s, |s| {
        s.acc.iter().all(|v| v.is_finite()).then(|| s.acc.norm())
    })
}

/// One value of each sample (`None`: the sample is left out) on the grid,
/// smoothed by `smooth_s`.
fn imu_grid(
    samples: &[ImuSample],
    map: &ClockMap,
    span: GridSpan,
    settings: &MotionSettings,
    smooth_s: f64,
    value: impl Fn(&ImuSample) -> Option<f64>,
) -> SpeedGrid {
    let points: Vec<(f64, f64)> = samples
        .iter()
        .filter_map(|s| Some((map.to_session(s.time_s), value(s)?)))
        .collect();
    on_grid(&points, span, settings.imu_max_step_s, smooth_s, settings)
}

/// The camera's view of the same speed for the bone `from -> to`: the
/// angle its direction turns between two confident frames over their time,
/// placed at their midpoint, frame times mapped by `map`.
pub fn camera_speed_grid(
    frames: &[KinectFrame],
    bone: (Joint, Joint),
    map: &ClockMap,
    span: GridSpan,
    settings: &MotionSettings,
) -> SpeedGrid {
    let directions: Vec<(f64, Option<Vector3<f64>>)> = frames
        .iter()
        .map(|f| (map.to_session(f.time_s), f.confident_direction(bone)))
        .collect();
    let points: Vec<(f64, f64)> = directions
        .windows(2)
        .filter_map(|w| {
            let ((t0, a), (t1, b)) = (w[0], w[1]);
            let dt = t1 - t0;
            let (a, b) = (a?, b?);
            (dt > 0.0 && dt <= settings.camera_max_step_s)
                .then(|| (0.5 * (t0 + t1), a.angle(&b) / dt))
        })
        .collect();
    on_grid(
        &points,
        span,
        settings.camera_max_step_s,
        settings.smooth_s,
        settings,
    )
}

/// Linear interpolation of time-ordered points onto the grid (NaN across a
/// step longer than `max_step_s`), then the common smoothing.
fn on_grid(
    points: &[(f64, f64)],
    span: GridSpan,
    max_step_s: f64,
    smooth_s: f64,
    settings: &MotionSettings,
) -> SpeedGrid {
    let step_s = 1.0 / settings.grid_hz;
    let n = span.len(step_s);
    let mut values = vec![f64::NAN; n];
    let mut j = 0;
    for (k, value) in values.iter_mut().enumerate() {
        let t = span.t0_s + k as f64 * step_s;
        while j + 1 < points.len() && points[j + 1].0 < t {
            j += 1;
        }
        let Some(&(ta, va)) = points.get(j) else {
            break;
        };
        let Some(&(tb, vb)) = points.get(j + 1) else {
            break;
        };
        if ta <= t && t <= tb && tb - ta <= max_step_s && tb > ta {
            *value = va + (vb - va) * (t - ta) / (tb - ta);
        }
    }
    SpeedGrid {
        t0_s: span.t0_s,
        step_s,
        values: gaussian_smooth(&values, step_s, smooth_s),
    }
}

/// One window's lag: the camera shows at `session_s + lag_s` what the IMU
/// shows at `session_s` (so a positive lag: the camera's map is late
/// against the IMU's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowLag {
    /// The window's centre, session clock, s.
    pub session_s: f64,
    /// The lag, s (positive: the camera's map is late against the IMU's).
    pub lag_s: f64,
    /// The best normalised correlation.
    pub correlation: f64,
}

/// The lags of a whole recording between an IMU's speed and the camera's,
/// both on the same grid. `anchor_s` is where the search starts (the jumps,
/// whose map is trusted there), `anchor_lag_s` the lag expected there.
pub fn lag_track(
    imu: &SpeedGrid,
    camera: &SpeedGrid,
    anchor_s: f64,
    anchor_lag_s: f64,
    min_correlation: f64,
    settings: &MotionSettings,
) -> Vec<WindowLag> {
    let n = imu.values.len().min(camera.values.len());
    let half = ((0.5 * settings.window_s) / imu.step_s).round() as usize;
    let stride = ((settings.step_s / imu.step_s).round() as usize).max(1);
    if n < 2 * half + 1 {
        return Vec::new();
    }
    let centres: Vec<usize> = (half..n - half).step_by(stride).collect();
    let first = centres
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let da = (imu.time(*a.1) - anchor_s).abs();
            let db = (imu.time(*b.1) - anchor_s).abs();
            da.total_cmp(&db)
        })
        .map_or(0, |(i, _)| i);
    let mut found: Vec<WindowLag> = Vec::new();
    // Outward from the anchor: forward, then backward, each search
    // starting at the neighbour's lag (the anchor's before any).
    for order in [
        (first..centres.len()).collect::<Vec<_>>(),
        (0..first).rev().collect(),
    ] {
        let mut last: Option<f64> = None;
        for i in order {
            let (centre_lag, reach) = match last {
                Some(lag) => (lag, settings.search_s),
                None => (anchor_lag_s, settings.first_search_s),
            };
            let search = Search {
                centre_lag_s: centre_lag,
                reach_s: reach,
                min_correlation,
            };
            if let Some(w) = window_lag(imu, camera, centres[i], half, &search, settings) {
                last = Some(w.lag_s);
                found.push(w);
            }
        }
    }
    found.sort_by(|a, b| a.session_s.total_cmp(&b.session_s));
    found
}

/// Where one window's lag is looked for.
struct Search {
    centre_lag_s: f64,
    reach_s: f64,
    min_correlation: f64,
}

/// The lag of one window, searched over `centre_lag ± reach`.
fn window_lag(
    imu: &SpeedGrid,
    camera: &SpeedGrid,
    centre: usize,
    half: usize,
    search: &Search,
    settings: &MotionSettings,
) -> Option<WindowLag> {
    let step = imu.step_s;
    let k0 = (search.centre_lag_s / step).round() as isize;
    let reach = (search.reach_s / step).ceil() as isize;
    let range = (centre - half)..(centre + half + 1);
    let scores: Vec<(isize, f64)> = (k0 - reach - 1..=k0 + reach + 1)
        .filter_map(|k| correlation(imu, camera, range.clone(), k, settings).map(|r| (k, r)))
        .collect();
    let best = scores
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    let (i, &(k, r)) = best;
    // The peak must be inside the searched lags and have both neighbours.
    let (before, after) = (scores.get(i.checked_sub(1)?)?, scores.get(i + 1)?);
    if before.0 != k - 1 || after.0 != k + 1 || r < search.min_correlation {
        return None;
    }
    let curvature = before.1 - 2.0 * r + after.1;
    let vertex = match curvature < 0.0 {
        true => 0.5 * (before.1 - after.1) / curvature,
        false => 0.0,
    };
    Some(WindowLag {
        session_s: imu.time(centre),
        lag_s: (k as f64 + vertex.clamp(-0.5, 0.5)) * step,
        correlation: r,
    })
}

/// Pearson correlation of the IMU's speed over `range` with the camera's
/// `k` grid steps later, over the samples both have; `None` when too few.
fn correlation(
    imu: &SpeedGrid,
    camera: &SpeedGrid,
    range: std::ops::Range<usize>,
    k: isize,
    settings: &MotionSettings,
) -> Option<f64> {
    let len = range.len();
    // The indices where both signals have a sample: i in range, i + k in
    // the camera's grid.
    let first = range.start.max(usize::try_from(-k).unwrap_or(0));
    let last = range
        .end
        .min(imu.values.len())
        .min(usize::try_from(camera.values.len() as isize - k).unwrap_or(0));
    let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
    if first < last {
        let shifted = (first as isize + k) as usize;
        let xs = &imu.values[first..last];
        let ys = &camera.values[shifted..shifted + (last - first)];
        for (&x, &y) in xs.iter().zip(ys) {
            if x.is_nan() || y.is_nan() {
                continue;
            }
            n += 1;
            sx += x;
            sy += y;
            sxx += x * x;
            syy += y * y;
            sxy += x * y;
        }
    }
    if (n as f64) < settings.min_coverage * len as f64 || n < 3 {
        return None;
    }
    let nf = n as f64;
    let cov = sxy - sx * sy / nf;
    let vx = sxx - sx * sx / nf;
    let vy = syy - sy * sy / nf;
    (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
}

/// A straight line through a lag track: `lag = lag_at_anchor + slope (t -
/// anchor)`, fitted with the windows that disagree with the others left
/// out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagLine {
    /// The anchor the line is written about, session clock, s.
    pub anchor_s: f64,
    /// The line's lag at the anchor, s.
    pub lag_at_anchor_s: f64,
    /// Seconds of lag per second of session: a drift, 1e-6 is 1 ppm.
    pub slope: f64,
    /// The slope's standard error (from the residual scatter).
    pub slope_std_error: f64,
    /// The lag's standard error at the anchor, s.
    pub lag_std_error_s: f64,
    /// RMS residual of the windows used, s.
    pub rms_residual_s: f64,
    /// Number of windows the line was fitted to.
    pub used: usize,
    /// Session time spanned by the windows used, s.
    pub span_s: f64,
}

/// A window whose residual exceeds this many robust standard deviations
/// is left out, and the line refitted.
const OUTLIER_SIGMAS: f64 = 4.0;

/// Residuals this small are never left out, s: below the grid's own
/// precision.
const RESIDUAL_FLOOR_S: f64 = 1e-3;

/// The line through the lags, or `None` with fewer than three windows.
pub fn fit_lag_line(lags: &[WindowLag], anchor_s: f64) -> Option<LagLine> {
    let mut kept: Vec<&WindowLag> = lags.iter().collect();
    for _ in 0..5 {
        let line = plain_line(&kept)?;
        let residuals: Vec<f64> = kept.iter().map(|w| (w.lag_s - line.at(w)).abs()).collect();
        let mut sorted = residuals.clone();
        sorted.sort_by(f64::total_cmp);
        let mad = sorted[sorted.len() / 2];
        let bound = (OUTLIER_SIGMAS * 1.4826 * mad).max(RESIDUAL_FLOOR_S);
        let before = kept.len();
        kept = kept
            .into_iter()
            .zip(&residuals)
            .filter(|(_, &r)| r <= bound)
            .map(|(w, _)| w)
            .collect();
        if kept.len() == before {
            return Some(line.summary(&kept, anchor_s));
        }
    }
    Some(plain_line(&kept)?.summary(&kept, anchor_s))
}

struct PlainLine {
    fit: LineFit,
    slope: f64,
}

impl PlainLine {
    fn at(&self, w: &WindowLag) -> f64 {
        self.fit.mean_y + self.slope * (w.session_s - self.fit.mean_x)
    }

    fn summary(&self, kept: &[&WindowLag], anchor_s: f64) -> LagLine {
        let n = kept.len();
        let sse: f64 = kept.iter().map(|w| (w.lag_s - self.at(w)).powi(2)).sum();
        let sigma = (sse / (n.saturating_sub(2).max(1)) as f64).sqrt();
        let dx = anchor_s - self.fit.mean_x;
        let (first, last) = kept
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, w| {
                (a.0.min(w.session_s), a.1.max(w.session_s))
            });
        LagLine {
            anchor_s,
            lag_at_anchor_s: self.fit.mean_y + self.slope * dx,
            slope: self.slope,
            slope_std_error: sigma / self.fit.sxx.sqrt(),
            lag_std_error_s: sigma * (1.0 / n as f64 + dx * dx / self.fit.sxx).sqrt(),
            rms_residual_s: (sse / n as f64).sqrt(),
            used: n,
            span_s: last - first,
        }
    }
}

fn plain_line(kept: &[&WindowLag]) -> Option<PlainLine> {
    if kept.len() < 3 {
        return None;
    }
    let points: Vec<(f64, f64)> = kept.iter().map(|w| (w.session_s, w.lag_s)).collect();
    let fit = LineFit::new(&points)?;
    let slope = fit.slope()?;
    Some(PlainLine { fit, slope })
}

/// `map` corrected by a lag line that says how far its session times run
/// off: `error(t) = slope (t - anchor) + offset_error_s`.
pub fn corrected_map(map: &ClockMap, slope: f64, anchor_s: f64, offset_error_s: f64) -> ClockMap {
    // new(own) = m(own) - slope (m(own) - anchor) - offset_error.
    ClockMap {
        offset_s: (1.0 - slope) * map.offset_s + slope * anchor_s - offset_error_s,
        rate: (1.0 - slope) * map.rate,
    }
}

/// One IMU for [`motion_drifts`]: its samples on its own clock, its
/// current map, and the camera joints of its bone.
#[derive(Debug, Clone, Copy)]
pub struct MotionDevice<'a> {
    /// The sensor's name, as in the manifest.
    pub name: &'a str,
    /// Its samples, time on its own clock.
    pub samples: &'a [ImuSample],
    /// Its current map onto the session clock.
    pub map: ClockMap,
    /// The map's own rate standard error (infinite when its rate was not
    /// fitted): the motion's drift replaces it only when more precise.
    pub rate_std_error: f64,
    /// The camera joints (proximal, distal) of the sensor's bone.
    pub bone: (Joint, Joint),
    /// The sensor on the segment this one hangs from, if any.
    pub parent: Option<&'a str>,
    /// When this sensor and its parent's make a knee or an elbow (the
    /// shanks and forearms), the hinge axis in each one's frame: their
    /// gyros are then compared through it ([`imu_off_hinge_speed`]).
    pub hinge_with_parent: Option<HingeAxisPair>,
}

/// A hinge axis as a distal sensor and its parent carry it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeAxisPair {
    /// Unit axis in this (distal) sensor's frame.
    pub own: Vector3<f64>,
    /// Unit axis in the parent sensor's frame.
    pub parent: Vector3<f64>,
}

impl HingeAxisPair {
    /// The protocol's mounting: z along the hinge axis in both (spec,
    /// sensor mounting), a strap's misalignment off it.
    pub const PROTOCOL: Self = Self {
        own: Vector3::new(0.0, 0.0, 1.0),
        parent: Vector3::new(0.0, 0.0, 1.0),
    };
}

/// What [`motion_drifts`] needs.
#[derive(Debug, Clone)]
pub struct MotionRequest<'a> {
    /// The IMUs, the clock sensor among them.
    pub sensors: Vec<MotionDevice<'a>>,
    /// The sensor whose clock is the session clock.
    pub clock: &'a str,
    /// The camera frames, time on the camera's own clock.
    pub kinect: &'a [KinectFrame],
    /// The camera's current map onto the session clock.
    pub kinect_map: ClockMap,
    /// The camera map's rate standard error (infinite when its rate was not
    /// fitted).
    pub kinect_rate_std_error: f64,
    /// Where the current maps are trusted (the jumps), session clock, s;
    /// with `fit_offsets`, where the offsets are fitted.
    pub anchor_s: f64,
    /// Fit each map's offset too, not only its drift: for a recording
    /// without jumps (`[sync] method = "motion"`), whose maps come from
    /// [`coarse_maps`]. The camera's map then holds the constant lag of
    /// its bone speeds behind the gyros' (its tracker's smoothing), as
    /// the jump sync's holds the tracker's lag.
    pub fit_offsets: bool,
}

/// When a drift from the motion is taken: a standard error at most this
/// (the same bound as the jumps' drift rule, 10 ppm: a 20-minute session
/// then ends within 12 ms; a real one does far better).
pub const MAX_DRIFT_STD_ERROR: f64 = 10e-6;

/// No working clock drifts this much (see `session_sync`'s bound).
const MAX_MOTION_DRIFT: f64 = 500e-6;

/// One device's drift as the motion shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionDrift {
    /// The device's name (a sensor's manifest name, or `kinect`).
    pub name: String,
    /// How fast the current map's session times run off the session clock
    /// (1e-6: 1 ppm): the correction is this slope about the anchor.
    pub slope: f64,
    /// The slope's standard error (1e-6: 1 ppm; infinite when none was found).
    pub slope_std_error: f64,
    /// How far the current map is off at the anchor, s (0 unless the
    /// offsets were fitted), and its standard error.
    pub offset_error_s: f64,
    /// Standard error of `offset_error_s`, s (infinite when the offsets were
    /// not fitted).
    pub offset_std_error_s: f64,
    /// The line of this sensor's speed against the camera's (`None`: too
    /// few windows); for the camera, the clock sensor's line.
    pub line: Option<LagLine>,
    /// Windows tried.
    pub windows: usize,
    /// The map after the correction (or the current one, not applied).
    pub map: ClockMap,
    /// Whether `map` carries the correction (slope, offset or both).
    pub applied: bool,
}

/// Every device's drift from the motion.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionClocks {
    /// The anchor the corrections are written about, session clock, s.
    pub anchor_s: f64,
    /// In the request's order, the clock sensor included (slope 0).
    pub sensors: Vec<MotionDrift>,
    /// The camera's drift.
    pub kinect: MotionDrift,
    /// Accelerometer norms compared: each sensor's against the clock
    /// sensor's and against its parent segment's sensor.
    pub shared_shocks: Vec<ShockLine>,
    /// Gyros compared through a knee or an elbow: each shank's and
    /// forearm's [`imu_off_hinge_speed`] against its parent segment's.
    pub hinge_rates: Vec<ShockLine>,
    /// Whether the evidence ties the camera's drift to the session clock
    /// (the clock sensor's bone against the camera's, or another sensor's
    /// tied to the clock sensor by their shared shocks). Without it no
    /// drift is known against the session clock and no rate is changed.
    pub camera_pinned: bool,
    /// Whether the offsets were fitted too (no jumps: see
    /// [`MotionRequest::fit_offsets`]).
    pub offsets_fitted: bool,
    /// The settings the clocks were found with.
    pub settings: MotionSettings,
}

/// Two sensors' signals (accelerometer norms, or gyro rates through a
/// hinge) compared over the recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShockLine {
    /// Indices into the request's sensors.
    pub sensor: usize,
    /// Index of the sensor `sensor` is compared with.
    pub reference: usize,
    /// The lag of `sensor` behind `reference` (`None`: too few windows).
    pub line: Option<LagLine>,
}

/// The pairs whose shocks are compared: every sensor with the clock
/// sensor, and with the sensor of its parent segment when that is not the
/// clock sensor (a shank and its thigh share each foot strike far more
/// closely than a shank and the chest).
fn shock_pairs(req: &MotionRequest<'_>, clock: Option<usize>) -> Vec<(usize, usize)> {
    let index = |name: &str| req.sensors.iter().position(|d| d.name == name);
    let mut pairs = Vec::new();
    for (k, device) in req.sensors.iter().enumerate() {
        if Some(k) == clock {
            continue;
        }
        pairs.extend(clock.map(|c| (k, c)));
        let parent = device.parent.and_then(index);
        if let Some(p) = parent.filter(|&p| Some(p) != clock && p != k) {
            pairs.push((k, p));
        }
    }
    pairs
}

/// The pairs whose gyros are compared through their hinge: each shank's or
/// forearm's sensor, its parent segment's, and the axis in both.
fn hinge_pairs(req: &MotionRequest<'_>) -> Vec<(usize, usize, HingeAxisPair)> {
    let index = |name: &str| req.sensors.iter().position(|d| d.name == name);
    req.sensors
        .iter()
        .enumerate()
        .filter_map(|(k, d)| {
            let axes = d.hinge_with_parent?;
            Some((k, d.parent.and_then(index).filter(|&p| p != k)?, axes))
        })
        .collect()
}

/// One line of evidence: `slope(a) - slope(b) = value ± std_error`, where
/// the devices are the unknowns' indices (0: the camera, k: sensor k - 1)
/// and `None` is the clock sensor, whose slope is 0 by definition.
struct Relation {
    a: Option<usize>,
    b: Option<usize>,
    value: f64,
    std_error: f64,
}

/// Each device's drift over the whole recording (see the module doc).
///
/// The evidence: each sensor's bone speed against the camera's (a line
/// whose slope is the camera's drift minus the sensor's) and each sensor's
/// accelerometer norm against the clock sensor's and its parent's (the
/// difference of their drifts). The
/// drifts are their weighted least-squares solution, with its standard
/// errors, so a sensor the camera sees poorly is held by its shocks and the
/// camera by every sensor it sees.
pub fn motion_drifts(req: &MotionRequest<'_>, settings: &MotionSettings) -> MotionClocks {
    solve_motion(req, motion_evidence(req, settings), settings)
}

/// The lines of evidence of one request, before they are solved: each
/// sensor's bone speed against the camera's (with the windows tried), the
/// shocks its accelerometer shares, the gyros through its hinge.
#[derive(Debug, Clone)]
struct MotionEvidence {
    camera_lines: Vec<(usize, Option<LagLine>)>,
    shared_shocks: Vec<ShockLine>,
    hinge_rates: Vec<ShockLine>,
}

/// Every line of evidence of `req` ([`motion_drifts`]' first half).
fn motion_evidence(req: &MotionRequest<'_>, settings: &MotionSettings) -> MotionEvidence {
    let span = session_span(req);
    let clock = req.sensors.iter().position(|d| d.name == req.clock);
    let camera_lines: Vec<(usize, Option<LagLine>)> = req
        .sensors
        .par_iter()
        .map(|device| {
            let imu = imu_speed_grid(device.samples, &device.map, span, settings);
            let camera =
                camera_speed_grid(req.kinect, device.bone, &req.kinect_map, span, settings);
            let lags = lag_track(
                &imu,
                &camera,
                req.anchor_s,
                0.0,
                settings.min_correlation,
                settings,
            );
            (lags.len(), fit_lag_line(&lags, req.anchor_s))
        })
        .collect();
    let acc: Vec<SpeedGrid> = req
        .sensors
        .par_iter()
        .map(|d| imu_acc_grid(d.samples, &d.map, span, settings))
        .collect();
    let shared_shocks: Vec<ShockLine> = shock_pairs(req, clock)
        .into_par_iter()
        .map(|(k, r)| {
            pair_line(
                req,
                (k, r),
                [&acc[k], &acc[r]],
                settings.acc_min_correlation,
                settings,
            )
        })
        .collect();
    MotionEvidence {
        camera_lines,
        shared_shocks,
        hinge_rates: hinge_rate_lines(req, settings),
    }
}

/// The lags of sensor `k`'s signal (`grids[0]`) behind `reference`'s
/// (`grids[1]`) over the recording, and their line.
fn pair_line(
    req: &MotionRequest<'_>,
    (k, reference): (usize, usize),
    grids: [&SpeedGrid; 2],
    min_correlation: f64,
    settings: &MotionSettings,
) -> ShockLine {
    let lags = lag_track(
        grids[1],
        grids[0],
        req.anchor_s,
        0.0,
        min_correlation,
        settings,
    );
    ShockLine {
        sensor: k,
        reference,
        line: fit_lag_line(&lags, req.anchor_s),
    }
}

/// Each shank's and forearm's gyro against its parent's through their
/// hinge axes ([`imu_off_hinge_speed`]).
fn hinge_rate_lines(req: &MotionRequest<'_>, settings: &MotionSettings) -> Vec<ShockLine> {
    let span = session_span(req);
    hinge_pairs(req)
        .into_par_iter()
        .map(|(k, parent, axes)| {
            let grid = |d: &MotionDevice<'_>, axis| {
                imu_off_hinge_grid(d.samples, &d.map, &axis, span, settings)
            };
            let grids = [
                grid(&req.sensors[k], axes.own),
                grid(&req.sensors[parent], axes.parent),
            ];
            pair_line(
                req,
                (k, parent),
                [&grids[0], &grids[1]],
                settings.min_correlation,
                settings,
            )
        })
        .collect()
}

/// A shank's or forearm's clock moved onto its parent segment's through
/// their hinge ([`hinge_alignments`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HingeAlignment {
    /// The distal sensor's manifest name.
    pub sensor: String,
    /// Its parent segment's sensor.
    pub parent: String,
    /// How late its map ran against its parent's over the recording: its
    /// lag at the anchor was taken off, its slope (the two clocks' relative
    /// drift) where `slope_taken`.
    pub line: LagLine,
    /// Whether the slope was taken too (its standard error moving the lag
    /// over the line's span by less than the lag's own bound).
    pub slope_taken: bool,
    /// The sensor's map after the move.
    pub map: ClockMap,
}

/// The jumps (and the motion's drifts) leave a joint's two sensors within
/// a few milliseconds of each other (1-4 ms measured over a minute): a lag
/// beyond this is a wrong peak or a joint that is no hinge, not a clock, s
/// (a smooth synthetic arm swing gave a steady 7.4 ms that was not there).
const MAX_HINGE_LAG_S: f64 = 0.005;

/// A joint's lag line is taken when it pins the lag to this, s: within the
/// jumps' own residuals (0.2-1 ms per sensor), which it then improves on.
const MAX_HINGE_LAG_STD_ERROR_S: f64 = 0.5e-3;

/// Each shank's and forearm's sensor with its parent's (the request's
/// `hinge_with_parent`, about the axes it gives), compared by their gyros
/// through the hinge over the whole recording: the line of their lags says
/// how far the distal sensor's map runs off its parent's, and the map is
/// moved onto it (its slope too where it is well determined). Clocks found
/// from the jumps or the whole body leave a joint's two sensors a few
/// milliseconds apart (each sensor feels a landing through its own tissue;
/// drifts of tens of ppm are not observable in a minute), which its hinge
/// fit and angles feel; the gyros through the hinge time them to a tenth of
/// a millisecond.
pub fn hinge_alignments(req: &MotionRequest<'_>, settings: &MotionSettings) -> Vec<HingeAlignment> {
    let overlap = overlap_widening(settings);
    hinge_rate_lines(req, settings)
        .into_iter()
        .filter_map(|pair| {
            let line = pair.line?;
            let lag_ok = line.lag_at_anchor_s.abs() <= MAX_HINGE_LAG_S
                && line.lag_std_error_s * overlap <= MAX_HINGE_LAG_STD_ERROR_S;
            if !lag_ok {
                return None;
            }
            // The slope is taken where its own uncertainty moves the lag
            // over the line's span by less than the lag's bound.
            let slope_error_over_span = line.slope_std_error * overlap * 0.5 * line.span_s;
            let slope_taken = line.slope.abs() <= MAX_MOTION_DRIFT
                && slope_error_over_span <= MAX_HINGE_LAG_STD_ERROR_S;
            let device = &req.sensors[pair.sensor];
            let slope = if slope_taken { line.slope } else { 0.0 };
            Some(HingeAlignment {
                sensor: device.name.to_owned(),
                parent: req.sensors[pair.reference].name.to_owned(),
                line,
                slope_taken,
                map: corrected_map(&device.map, slope, line.anchor_s, line.lag_at_anchor_s),
            })
        })
        .collect()
}

/// Overlapping windows share samples: their residuals are not
/// independent, so a line's standard errors from its scatter are widened
/// by the square root of the overlap.
fn overlap_widening(settings: &MotionSettings) -> f64 {
    (settings.window_s / settings.step_s).max(1.0).sqrt()
}

/// The drifts (and offsets) the evidence gives ([`motion_drifts`]' second
/// half).
fn solve_motion(
    req: &MotionRequest<'_>,
    evidence: MotionEvidence,
    settings: &MotionSettings,
) -> MotionClocks {
    let MotionEvidence {
        camera_lines,
        shared_shocks,
        hinge_rates,
    } = evidence;
    let clock = req.sensors.iter().position(|d| d.name == req.clock);
    let unknown = |k: usize| (Some(k) != clock).then_some(k + 1);
    let overlap = overlap_widening(settings);
    // Each line gives two relations between its devices: its slope (their
    // drifts) and its lag at the anchor (their offsets).
    let mut lines: Vec<(Option<usize>, Option<usize>, LagLine)> = Vec::new();
    for (k, (_, line)) in camera_lines.iter().enumerate() {
        lines.extend(line.map(|l| (Some(0), unknown(k), l)));
    }
    for shock in shared_shocks.iter().chain(&hinge_rates) {
        lines.extend(
            shock
                .line
                .map(|l| (unknown(shock.sensor), unknown(shock.reference), l)),
        );
    }
    let relations = |part: fn(&LagLine) -> (f64, f64)| -> Vec<Relation> {
        lines
            .iter()
            .map(|&(a, b, l)| {
                let (value, std_error) = part(&l);
                Relation {
                    a,
                    b,
                    value,
                    std_error: std_error * overlap,
                }
            })
            .filter(|r| r.std_error.is_finite())
            .collect()
    };
    let unknowns = req.sensors.len() + 1;
    let slopes = solve_relations(&relations(|l| (l.slope, l.slope_std_error)), unknowns);
    let offsets = match req.fit_offsets {
        true => solve_relations(
            &relations(|l| (l.lag_at_anchor_s, l.lag_std_error_s)),
            unknowns,
        ),
        false => None,
    };
    let pinned = slopes
        .as_ref()
        .is_some_and(|(_, se)| se[0] <= MAX_DRIFT_STD_ERROR);
    let estimate = |i: usize| Estimate {
        slope: match (&slopes, pinned) {
            (Some((x, se)), true) => (x[i], se[i]),
            _ => (0.0, f64::INFINITY),
        },
        offset: offsets
            .as_ref()
            .map_or((0.0, f64::INFINITY), |(x, se)| (x[i], se[i])),
    };
    let sensors = req
        .sensors
        .iter()
        .enumerate()
        .map(|(k, device)| {
            let is_clock = Some(k) == clock;
            let found = match is_clock {
                true => Estimate::EXACT,
                false => estimate(k + 1),
            };
            let (windows, line) = camera_lines[k];
            drift(
                device.name,
                (device.map, device.rate_std_error),
                found,
                (line, windows),
                req.anchor_s,
                is_clock,
            )
        })
        .collect();
    let kinect = drift(
        "kinect",
        (req.kinect_map, req.kinect_rate_std_error),
        estimate(0),
        (None, camera_lines.iter().map(|(n, _)| n).sum()),
        req.anchor_s,
        false,
    );
    MotionClocks {
        anchor_s: req.anchor_s,
        sensors,
        kinect,
        shared_shocks,
        hinge_rates,
        camera_pinned: pinned,
        offsets_fitted: req.fit_offsets,
        settings: *settings,
    }
}

/// The weighted least-squares values (slopes or offsets) of `unknowns`
/// devices from the relations, with their standard errors (`None` when the relations leave
/// one undetermined). Ten unknowns at most: nalgebra's Cholesky of the
/// normal equations is exact enough and needs no iterative solver.
fn solve_relations(relations: &[Relation], unknowns: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    use nalgebra::{DMatrix, DVector};
    let mut normal = DMatrix::<f64>::zeros(unknowns, unknowns);
    let mut rhs = DVector::<f64>::zeros(unknowns);
    for r in relations {
        let w = 1.0 / (r.std_error * r.std_error).max(1e-30);
        let terms = [(r.a, 1.0), (r.b, -1.0)];
        for &(i, si) in &terms {
            let Some(i) = i else { continue };
            rhs[i] += w * si * r.value;
            for &(j, sj) in &terms {
                if let Some(j) = j {
                    normal[(i, j)] += w * si * sj;
                }
            }
        }
    }
    // An unknown no relation reaches keeps slope 0 with no precision.
    let reached: Vec<bool> = (0..unknowns).map(|i| normal[(i, i)] > 0.0).collect();
    for (i, &r) in reached.iter().enumerate() {
        if !r {
            normal[(i, i)] = 1.0;
        }
    }
    let inverse = normal.cholesky()?.inverse();
    let x = &inverse * &rhs;
    let se = (0..unknowns)
        .map(|i| match reached[i] {
            true => inverse[(i, i)].sqrt(),
            false => f64::INFINITY,
        })
        .collect();
    Some((x.iter().copied().collect(), se))
}

fn usable(slope: f64, std_error: f64) -> bool {
    std_error <= MAX_DRIFT_STD_ERROR && slope.abs() <= MAX_MOTION_DRIFT
}

/// A device's slope and offset error as solved, each with its standard
/// error.
#[derive(Debug, Clone, Copy)]
struct Estimate {
    slope: (f64, f64),
    offset: (f64, f64),
}

impl Estimate {
    /// The clock sensor's: its map is the session clock.
    const EXACT: Estimate = Estimate {
        slope: (0.0, 0.0),
        offset: (0.0, 0.0),
    };
}

fn drift(
    name: &str,
    (map, map_std_error): (ClockMap, f64),
    found: Estimate,
    (line, windows): (Option<LagLine>, usize),
    anchor_s: f64,
    is_clock: bool,
) -> MotionDrift {
    let (slope, slope_std_error) = found.slope;
    let (offset_error_s, offset_std_error_s) = found.offset;
    let take_slope = !is_clock && usable(slope, slope_std_error) && slope_std_error < map_std_error;
    let take_offset = !is_clock && offset_std_error_s.is_finite();
    let applied = take_slope || take_offset;
    MotionDrift {
        name: name.to_owned(),
        slope,
        slope_std_error,
        offset_error_s,
        offset_std_error_s,
        line,
        windows,
        map: corrected_map(
            &map,
            if take_slope { slope } else { 0.0 },
            anchor_s,
            if take_offset { offset_error_s } else { 0.0 },
        ),
        applied,
    }
}

/// Every clock from the motion alone, for a recording without jumps
/// (`[sync] method = "motion"`): [`coarse_maps`], then [`motion_drifts`]
/// with the offsets fitted about `req.anchor_s`. The request's maps are
/// ignored (each device's own clock is all there is). `refit_hinges` is
/// given the clocks found and may return hinge axes fitted on them (by
/// distal sensor): the gyros through those hinges are then compared again
/// about them, and the clocks solved again.
pub fn synchronise_by_motion(
    req: &MotionRequest<'_>,
    settings: &MotionSettings,
    coarse: &CoarseSettings,
    refit_hinges: &dyn Fn(&SyncResult) -> Vec<(usize, HingeAxisPair)>,
) -> Result<SyncResult, SyncError> {
    let (maps, kinect_map) = coarse_maps(req, settings, coarse).ok_or_else(|| SyncError::NoData {
        device: "kinect".to_owned(),
        reason: format!(
            "the motion does not tie the camera's clock to the clock sensor's (no sensor's bone speed and shocks matched within {:.0} s)",
            coarse.max_offset_s
        ),
    })?;
    let mut refined = MotionRequest {
        sensors: req
            .sensors
            .iter()
            .zip(&maps)
            .map(|(d, &map)| MotionDevice {
                map,
                rate_std_error: f64::INFINITY,
                ..*d
            })
            .collect(),
        kinect_map,
        kinect_rate_std_error: f64::INFINITY,
        fit_offsets: true,
        ..req.clone()
    };
    // A short recording still needs several windows for its offsets' lines:
    // an eighth of it each, between SHORTEST_WINDOW_S and the settings'.
    let span = session_span(&refined);
    let window_s = ((span.t1_s - span.t0_s) / 8.0)
        .clamp(SHORTEST_WINDOW_S, settings.window_s.max(SHORTEST_WINDOW_S));
    let settings = &MotionSettings {
        window_s,
        step_s: settings.step_s * window_s / settings.window_s,
        ..*settings
    };
    let mut evidence = motion_evidence(&refined, settings);
    let first = by_motion(
        req.clock,
        solve_motion(&refined, evidence.clone(), settings),
    );
    let axes = refit_hinges(&first);
    if axes.is_empty() {
        return Ok(first);
    }
    for (k, pair) in axes {
        if let Some(device) = refined.sensors.get_mut(k) {
            device.hinge_with_parent = Some(pair);
        }
    }
    evidence.hinge_rates = hinge_rate_lines(&refined, settings);
    Ok(by_motion(
        req.clock,
        solve_motion(&refined, evidence, settings),
    ))
}

/// The session's clocks as the motion alone gives them.
fn by_motion(clock: &str, motion: MotionClocks) -> SyncResult {
    SyncResult {
        clock: clock.to_owned(),
        jumps_announced: 0,
        windows: Vec::new(),
        landings_session_s: Vec::new(),
        mid_flights_session_s: Vec::new(),
        sensors: motion
            .sensors
            .iter()
            .map(|d| device_by_motion(&d.name, d.map))
            .collect(),
        kinect: Some(device_by_motion(&motion.kinect.name, motion.kinect.map)),
        motion: Some(motion),
        hinge_alignments: Vec::new(),
    }
}

/// A device synchronised by the motion: its map, no events.
fn device_by_motion<E>(name: &str, map: ClockMap) -> DeviceSync<E> {
    DeviceSync {
        name: name.to_owned(),
        map,
        fit: ClockFit {
            map,
            residuals_s: Vec::new(),
            rms_residual_s: 0.0,
            rate_fitted: false,
            rate_std_error: f64::INFINITY,
        },
        events: Vec::new(),
        matches: Vec::new(),
        warnings: Vec::new(),
    }
}

/// The shortest fine window without jumps, s: a few gait cycles.
const SHORTEST_WINDOW_S: f64 = 8.0;

/// How [`coarse_maps`] searches: a coarse grid over a long stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoarseSettings {
    /// The grid's rate, Hz: the offset is found to a few grid steps, which
    /// the fine pass refines.
    pub grid_hz: f64,
    /// Standard deviation of the Gaussian both signals get, s.
    pub smooth_s: f64,
    /// The reference's stretch that is slid along the other signal, from
    /// the reference's start, s: the session's start (plank, stand, the
    /// first motion) is what no later stretch of a repetitive motion
    /// matches.
    pub stretch_s: f64,
    /// The largest offset looked for between two devices' clocks, s: the
    /// loggers of one session started within minutes of each other.
    pub max_offset_s: f64,
    /// Best correlations below this are no evidence.
    pub min_correlation: f64,
    /// Offsets this close are one: the votes for the camera's offset
    /// that agree within it are averaged, s.
    pub agreement_s: f64,
}

impl Default for CoarseSettings {
    fn default() -> Self {
        Self {
            grid_hz: 20.0,
            smooth_s: 0.08,
            stretch_s: 300.0,
            max_offset_s: 300.0,
            min_correlation: 0.3,
            agreement_s: 0.2,
        }
    }
}

/// Every device's map from the motion alone, to a grid step or two, for a
/// recording without jumps: each sensor's bone speed against the camera's
/// (their relative offset) and each sensor's accelerometer norm against the
/// clock sensor's, combined as the median of the camera's offset they
/// imply. `None` when the camera's offset to the session clock is not
/// found. The maps have rate 1; [`motion_drifts`] with `fit_offsets`
/// refines them.
pub fn coarse_maps(
    req: &MotionRequest<'_>,
    settings: &MotionSettings,
    coarse: &CoarseSettings,
) -> Option<(Vec<ClockMap>, ClockMap)> {
    let clock = req.sensors.iter().position(|d| d.name == req.clock)?;
    let grid_settings = MotionSettings {
        grid_hz: coarse.grid_hz,
        smooth_s: coarse.smooth_s,
        acc_smooth_s: coarse.smooth_s,
        ..*settings
    };
    let own = ClockMap::IDENTITY;
    let own_span = |first: f64, last: f64| GridSpan {
        t0_s: first,
        t1_s: last,
    };
    let camera_span = own_span(req.kinect.first()?.time_s, req.kinect.last()?.time_s);
    // Each sensor's signals on its own clock, and the camera's view of its
    // bone on the camera's.
    let signals: Vec<Option<CoarseSignals>> = req
        .sensors
        .par_iter()
        .map(|d| {
            let span = own_span(d.samples.first()?.time_s, d.samples.last()?.time_s);
            Some(CoarseSignals {
                speed: imu_speed_grid(d.samples, &own, span, &grid_settings),
                acc: imu_acc_grid(d.samples, &own, span, &grid_settings),
                camera: camera_speed_grid(req.kinect, d.bone, &own, camera_span, &grid_settings),
            })
        })
        .collect();
    let clock_acc = &signals[clock].as_ref()?.acc;
    // Per sensor: the camera's own time minus the sensor's for one instant,
    // from their bone speeds; and the sensor's own time minus the clock
    // sensor's, from their shocks.
    let to_camera: Vec<Option<f64>> = signals
        .par_iter()
        .map(|g| coarse_lag(&g.as_ref()?.speed, &g.as_ref()?.camera, coarse))
        .collect();
    let to_clock: Vec<Option<f64>> = signals
        .par_iter()
        .enumerate()
        .map(|(k, g)| match k == clock {
            true => Some(0.0),
            false => coarse_lag(clock_acc, &g.as_ref()?.acc, coarse),
        })
        .collect();
    // Each sensor seen by both says where the camera's clock is against
    // the clock sensor's: camera - clock = (camera - sensor) + (sensor -
    // clock). A repetitive motion can match a whole cycle off, so the
    // largest group of agreeing votes decides, not their mean.
    let camera_votes: Vec<f64> = to_camera
        .iter()
        .zip(&to_clock)
        .filter_map(|(c, s)| Some((*c)? + (*s)?))
        .collect();
    let camera_minus_clock = consensus(&camera_votes, coarse.agreement_s)?;
    // Each sensor's own time minus the clock sensor's: through the camera
    // or through the shocks. Where the two disagree (one matched a cycle
    // or a jump off), the one under which both signals agree best over the
    // whole recording wins.
    let maps = signals
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let (Some(g), false) = (g, k == clock) else {
                return ClockMap::IDENTITY;
            };
            let through_camera = to_camera[k].map(|c| camera_minus_clock - c);
            let through_shocks = to_clock[k];
            let fit = |own_minus_clock: f64| {
                let camera = correlation_near(
                    &g.speed,
                    &g.camera,
                    camera_minus_clock - own_minus_clock,
                    coarse,
                );
                let shocks = correlation_near(clock_acc, &g.acc, own_minus_clock, coarse);
                camera.unwrap_or(0.0) + shocks.unwrap_or(0.0)
            };
            let own_minus_clock = [through_camera, through_shocks]
                .into_iter()
                .flatten()
                .map(|x| (x, fit(x)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0.0, |(x, _)| x);
            ClockMap {
                offset_s: -own_minus_clock,
                rate: 1.0,
            }
        })
        .collect();
    let kinect = ClockMap {
        offset_s: -camera_minus_clock,
        rate: 1.0,
    };
    Some((maps, kinect))
}

/// The mean of the largest group of values within `agreement` of its
/// first member, when at least two agree (one vote alone may be a cycle
/// off).
fn consensus(votes: &[f64], agreement: f64) -> Option<f64> {
    let group = |v: f64| votes.iter().filter(move |w| (*w - v).abs() <= agreement);
    let best = votes.iter().copied().max_by_key(|&v| group(v).count())?;
    let members: Vec<f64> = group(best).copied().collect();
    (members.len() >= 2).then(|| members.iter().sum::<f64>() / members.len() as f64)
}

/// Where `other` shows what `reference` shows, as `other`'s time minus
/// `reference`'s, from a stretch of the reference slid along the other
/// (both grids of one step, each on its own clock).
fn coarse_lag(reference: &SpeedGrid, other: &SpeedGrid, coarse: &CoarseSettings) -> Option<f64> {
    let step = reference.step_s;
    let len = ((coarse.stretch_s / step) as usize).min(reference.values.len());
    // Grid shift k puts stretch sample i against other sample i + k + base.
    let base = ((reference.t0_s - other.t0_s) / step).round() as isize;
    let reach = (coarse.max_offset_s / step).ceil() as isize;
    let settings = MotionSettings {
        min_coverage: 0.5,
        ..MotionSettings::default()
    };
    let (k, r) = (-reach..=reach)
        .filter_map(|k| correlation(reference, other, 0..len, k + base, &settings).map(|r| (k, r)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    (r >= coarse.min_correlation).then(|| other.t0_s + (k + base) as f64 * step - reference.t0_s)
}

/// A sensor's coarse signals: bone speed and accelerometer norm on its
/// own clock, the camera's view of its bone on the camera's.
struct CoarseSignals {
    speed: SpeedGrid,
    acc: SpeedGrid,
    camera: SpeedGrid,
}

/// The best whole-recording correlation of `other` against `reference`
/// with `other`'s time minus `reference`'s within a few grid steps of
/// `lag_s`.
fn correlation_near(
    reference: &SpeedGrid,
    other: &SpeedGrid,
    lag_s: f64,
    coarse: &CoarseSettings,
) -> Option<f64> {
    let step = reference.step_s;
    let centre = ((reference.t0_s + lag_s - other.t0_s) / step).round() as isize;
    let reach = (coarse.agreement_s / step).ceil() as isize;
    let settings = MotionSettings {
        min_coverage: 0.5,
        ..MotionSettings::default()
    };
    let len = reference.values.len();
    (centre - reach..=centre + reach)
        .filter_map(|k| correlation(reference, other, 0..len, k, &settings))
        .max_by(f64::total_cmp)
}

/// The session times every device covers, through their current maps.
fn session_span(req: &MotionRequest<'_>) -> GridSpan {
    let ends = req
        .sensors
        .iter()
        .filter_map(|d| {
            let (first, last) = (d.samples.first()?, d.samples.last()?);
            Some((
                d.map.to_session(first.time_s),
                d.map.to_session(last.time_s),
            ))
        })
        .chain(req.kinect.first().zip(req.kinect.last()).map(|(a, b)| {
            (
                req.kinect_map.to_session(a.time_s),
                req.kinect_map.to_session(b.time_s),
            )
        }));
    let (t0_s, t1_s) = ends.fold((f64::INFINITY, f64::NEG_INFINITY), |acc, (a, b)| {
        (acc.0.min(a), acc.1.max(b))
    });
    match t0_s.is_finite() && t1_s.is_finite() {
        true => GridSpan { t0_s, t1_s },
        false => GridSpan {
            t0_s: 0.0,
            t1_s: 0.0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// An irregular, human-like speed: a sum of incommensurate sines.
    fn speed(t: f64) -> f64 {
        2.0 + (1.9 * t).sin() + 0.7 * (4.3 * t + 1.0).sin() + 0.4 * (0.37 * t).sin()
    }

    fn grid(f: impl Fn(f64) -> f64, span: GridSpan, s: &MotionSettings) -> SpeedGrid {
        let points: Vec<(f64, f64)> = (0..)
            .map(|k| span.t0_s + k as f64 / 256.0)
            .take_while(|&t| t <= span.t1_s + 0.01)
            .map(|t| (t, f(t)))
            .collect();
        on_grid(&points, span, 0.1, s.smooth_s, s)
    }

    use nalgebra::{UnitQuaternion, Vector3};
    use proptest::prelude::*;

    /// A knee's two gyros at `t`: the thigh turning about all three axes,
    /// the shank as the thigh plus a flexion rate about the hinge axis
    /// (`axis_thigh` in the thigh sensor's frame); `thigh_to_shank` takes
    /// thigh-sensor vectors into the shank sensor's frame at that instant.
    fn knee_rates(
        t: f64,
        axis_thigh: &Vector3<f64>,
        thigh_to_shank: &UnitQuaternion<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let thigh = Vector3::new(0.4 * (1.3 * t).sin(), 0.3 * (0.7 * t + 1.0).cos(), speed(t));
        let flexion = 3.0 * (2.1 * t).sin() + 1.5 * (5.3 * t).cos();
        let shank = thigh_to_shank * (thigh + flexion * axis_thigh);
        (thigh, shank)
    }

    proptest! {
        #[test]
        fn the_speed_off_the_hinge_is_one_for_both_segments(
            t in 0.0..100.0f64,
            tilt in -0.4..0.4f64,
            turn in -3.0..3.0f64,
            relative in -2.0..2.0f64,
        ) {
            // An axis off the sensor's z (a strap), and any relative
            // orientation of the two sensors that keeps the axis shared.
            let axis = UnitQuaternion::from_euler_angles(tilt, 0.5 * tilt, 0.0) * Vector3::z();
            let about_axis = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), relative);
            let thigh_to_shank = UnitQuaternion::from_euler_angles(0.0, 0.0, turn) * about_axis;
            let (thigh, shank) = knee_rates(t, &axis, &thigh_to_shank);
            let shank_axis = thigh_to_shank * axis;
            let at = |w: Vector3<f64>| ImuSample::new(0.0, Vector3::zeros(), w);
            let (p, d) = (imu_off_hinge_speed(&at(thigh), &axis), imu_off_hinge_speed(&at(shank), &shank_axis));
            prop_assert!((p - d).abs() < 1e-9 * (1.0 + p), "{p} {d}");
        }
    }

    #[test]
    fn a_hinge_pair_lag_is_found_about_its_axis_not_about_z() {
        let s = MotionSettings::default();
        let span = GridSpan {
            t0_s: 0.0,
            t1_s: 300.0,
        };
        // A strap 10° off: the hinge axis is not the sensors' z.
        let axis = UnitQuaternion::from_euler_angles(0.17, 0.0, 0.0) * Vector3::z();
        let thigh_to_shank = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.6);
        let shank_axis = thigh_to_shank * axis;
        // The shank's clock map runs 12 ms late: its samples are stamped
        // 12 ms after the instant they were taken.
        let late = 0.012;
        let samples = |shank: bool| -> Vec<ImuSample> {
            (0..300 * 256)
                .map(|k| {
                    let t = k as f64 / 256.0;
                    let (p, d) = knee_rates(t, &axis, &thigh_to_shank);
                    match shank {
                        true => ImuSample::new(t + late, Vector3::zeros(), d),
                        false => ImuSample::new(t, Vector3::zeros(), p),
                    }
                })
                .collect()
        };
        let (thigh, shank) = (samples(false), samples(true));
        let lag = |thigh_axis: Vector3<f64>, shank_axis: Vector3<f64>| {
            let p = imu_off_hinge_grid(&thigh, &ClockMap::IDENTITY, &thigh_axis, span, &s);
            let d = imu_off_hinge_grid(&shank, &ClockMap::IDENTITY, &shank_axis, span, &s);
            let lags = lag_track(&p, &d, 150.0, 0.0, s.min_correlation, &s);
            fit_lag_line(&lags, 150.0).map(|l| l.lag_at_anchor_s)
        };
        assert_abs_diff_eq!(lag(axis, shank_axis).unwrap(), late, epsilon = 0.2e-3);
        // About z the flexion leaks into the shank's speed: the two no
        // longer match (here they do not even correlate), or not at the lag.
        let about_z = lag(Vector3::z(), Vector3::z());
        assert!(
            about_z.is_none_or(|l| (l - late).abs() > 0.2e-3),
            "{about_z:?}"
        );
    }

    #[test]
    fn a_linear_drift_is_recovered_to_a_fraction_of_a_ppm() {
        let s = MotionSettings::default();
        let span = GridSpan {
            t0_s: 0.0,
            t1_s: 1200.0,
        };
        // The camera's map runs late by 4 ms + 40 ppm of the time.
        let late = |t: f64| 0.004 + 40e-6 * t;
        let imu = grid(speed, span, &s);
        let camera = grid(|t| speed(t - late(t)), span, &s);
        let lags = lag_track(&imu, &camera, 30.0, 0.0, s.min_correlation, &s);
        assert!(lags.len() > 70, "{} windows", lags.len());
        let line = fit_lag_line(&lags, 30.0).unwrap();
        assert_abs_diff_eq!(line.slope, 40e-6, epsilon = 0.2e-6);
        assert_abs_diff_eq!(line.lag_at_anchor_s, late(30.0), epsilon = 0.3e-3);
    }

    #[test]
    fn a_drift_of_half_a_second_is_followed_window_by_window() {
        let s = MotionSettings::default();
        let span = GridSpan {
            t0_s: 0.0,
            t1_s: 3600.0,
        };
        // 150 ppm over an hour: 0.54 s, more than the first search reaches.
        let late = |t: f64| 150e-6 * t;
        let imu = grid(speed, span, &s);
        let camera = grid(|t| speed(t - late(t)), span, &s);
        let lags = lag_track(&imu, &camera, 0.0, 0.0, s.min_correlation, &s);
        let line = fit_lag_line(&lags, 0.0).unwrap();
        assert_abs_diff_eq!(line.slope, 150e-6, epsilon = 0.2e-6);
        assert!(line.used as f64 > 0.95 * lags.len() as f64);
    }

    #[test]
    fn still_stretches_and_camera_gaps_give_no_window() {
        let s = MotionSettings::default();
        let span = GridSpan {
            t0_s: 0.0,
            t1_s: 200.0,
        };
        let imu = grid(|t| if t < 100.0 { 0.0 } else { speed(t) }, span, &s);
        let mut camera = grid(speed, span, &s);
        for v in &mut camera.values[(150.0 * s.grid_hz) as usize..] {
            *v = f64::NAN;
        }
        let lags = lag_track(&imu, &camera, 120.0, 0.0, s.min_correlation, &s);
        assert!(!lags.is_empty());
        assert!(lags
            .iter()
            .all(|w| w.session_s > 100.0 && w.session_s < 150.0));
    }

    #[test]
    fn a_coarse_offset_of_tens_of_seconds_is_found_between_own_clocks() {
        let s = MotionSettings {
            grid_hz: 20.0,
            smooth_s: 0.08,
            ..MotionSettings::default()
        };
        let coarse = CoarseSettings::default();
        // The other device's clock reads 37.42 s more for the same instant.
        let offset = 37.42;
        let reference = grid(
            speed,
            GridSpan {
                t0_s: 0.0,
                t1_s: 600.0,
            },
            &s,
        );
        let other = grid(
            |t| speed(t - offset),
            GridSpan {
                t0_s: 20.0,
                t1_s: 640.0,
            },
            &s,
        );
        let found = coarse_lag(&reference, &other, &coarse).unwrap();
        assert_abs_diff_eq!(found, offset, epsilon = 0.05);
    }

    #[test]
    fn the_largest_group_of_agreeing_votes_decides() {
        let votes = [21.4, 21.6, 2.8 + 21.5, 21.5, -60.0];
        assert_abs_diff_eq!(consensus(&votes, 0.2).unwrap(), 21.5, epsilon = 1e-9);
        assert_eq!(consensus(&[5.0], 0.2), None);
        assert_eq!(consensus(&[5.0, 9.0], 0.2), None);
    }

    #[test]
    fn the_corrected_map_removes_the_error_line() {
        let map = ClockMap {
            offset_s: 12.0,
            rate: 1.0 + 30e-6,
        };
        let (slope, anchor, off) = (25e-6, 40.0, 0.002);
        let fixed = corrected_map(&map, slope, anchor, off);
        for own in [0.0, 100.0, 1500.0] {
            let t = map.to_session(own);
            let want = t - slope * (t - anchor) - off;
            assert_abs_diff_eq!(fixed.to_session(own), want, epsilon = 1e-9);
        }
    }
}
