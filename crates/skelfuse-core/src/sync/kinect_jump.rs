//! Jumps in the Kinect torso height (camera y, up), on the camera's own
//! clock, located by the apex of their flight.
//!
//! Why the apex and not the touch-down: at touch-down the torso's
//! acceleration jumps from -g to about 0, so its *position* has no kink (a
//! 2 cm departure from the flight parabola takes ~60 ms, two frames) and the
//! tracker smooths it further: at 30 Hz the landing instant itself is
//! uncertain by tens of ms. The flight, in contrast, is ballistic: the
//! torso follows `y = h - g/2 (t - apex)^2` with g known, so fitting the
//! ~10 flight frames leaves two linear unknowns (least squares on
//! `y + g/2 tau^2 = c + b tau`, apex where the velocity `b - g tau` is 0)
//! and gives the apex to a few ms per jump. A ballistic flight is symmetric
//! about its apex, so the apex is the midpoint of the IMU's free fall; the
//! synchronisation matches them (see `session_sync`).
//!
//! Robustness: a 5-frame running median finds the candidates, the fits
//! iteratively drop frames off by more than 3 robust sigmas (outliers,
//! the landing itself), and a free-curvature fit must find about g (a
//! flight, not a sway or a squat).
//!
//! `landing_s` here is where the flight parabola meets the standing height:
//! late by tens of ms (the torso touches down higher than it stands, heels
//! raised), for display and coarse checks only.

use crate::skeleton::{Joint, KinectFrame};

use super::line::LineFit;
use super::pattern::{select_jumps, Event, JumpEvent};
use super::{check_search, median, SyncError, STANDARD_GRAVITY};

/// One jump as seen in the Kinect torso track (times on the camera clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectJump {
    /// The flight's apex, s (the sync feature).
    pub apex_s: f64,
    /// Torso height at the apex (camera y, up), m.
    pub apex_height_m: f64,
    /// Median torso height around the jump, m.
    pub stand_height_m: f64,
    /// The parabola rising through the standing height, s (coarse).
    pub takeoff_s: f64,
    /// The parabola falling through the standing height, s (coarse, late).
    pub landing_s: f64,
    /// From a fit with free curvature: about g for a real flight.
    pub curvature_m_s2: f64,
    /// RMS residual of the flight parabola fit, m.
    pub rms_residual_m: f64,
    /// Camera frames the parabola was fitted to.
    pub frames_used: usize,
    /// Flight frames left out of the fit as outliers.
    pub frames_rejected: usize,
    /// Detector quality in [0, 1].
    pub score: f64,
}

impl JumpEvent for KinectJump {
    fn event(&self) -> Event {
        Event {
            time_s: self.apex_s,
            duration_s: self.landing_s - self.takeoff_s,
            score: self.score,
        }
    }
}

/// Detector settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectJumpSettings {
    /// Gravity the flight parabola is fitted with, m/s².
    pub gravity: f64,
    /// A candidate apex must be this far above the standing height, m.
    pub min_rise_m: f64,
    /// The fit uses the frames down to this fraction of the apex height
    /// above standing (the whole flight but its ends).
    pub fit_fraction: f64,
    /// Fewest flight frames a jump is fitted on.
    pub min_frames: usize,
    /// Accepted |curvature / g - 1|.
    pub curvature_tolerance: f64,
    /// Half-width of the standing-height median, s.
    pub stand_half_window_s: f64,
    /// An apex is the highest point within this, s.
    pub apex_half_window_s: f64,
    /// Residuals below this are never outliers, m.
    pub outlier_floor_m: f64,
}

impl Default for KinectJumpSettings {
    fn default() -> Self {
        Self {
            gravity: STANDARD_GRAVITY,
            min_rise_m: 0.08,
            fit_fraction: 0.85,
            min_frames: 5,
            curvature_tolerance: 0.4,
            stand_half_window_s: 1.2,
            apex_half_window_s: 0.2,
            outlier_floor_m: 0.02,
        }
    }
}

/// Initial fit band below the apex, m: safely inside any jump's flight.
const FIRST_BAND_M: f64 = 0.06;
const FIT_ROUNDS: usize = 4;
const REWEIGHT_ROUNDS: usize = 5;
/// The robust sigma is never taken below this, m (quantised, smooth data).
const SIGMA_FLOOR_M: f64 = 0.004;

/// [`detect_kinect_landings_with`] with the default settings.
pub fn detect_kinect_landings(
    frames: &[KinectFrame],
    jumps: usize,
    search: Option<(f64, f64)>,
) -> Result<Vec<KinectJump>, SyncError> {
    detect_kinect_landings_with(frames, jumps, search, &KinectJumpSettings::default())
}

/// The `jumps` jumps of a jump series (apexes within `search`, camera clock,
/// when given), in time order.
pub fn detect_kinect_landings_with(
    frames: &[KinectFrame],
    jumps: usize,
    search: Option<(f64, f64)>,
    settings: &KinectJumpSettings,
) -> Result<Vec<KinectJump>, SyncError> {
    select_jumps(jumps, search, "kinect", || {
        kinect_jump_candidates(frames, search, settings)
    })
}

/// Every flight-like rise of the torso (apex within `search` when given),
/// in time order. Errors only when there is no usable track.
pub fn kinect_jump_candidates(
    frames: &[KinectFrame],
    search: Option<(f64, f64)>,
    settings: &KinectJumpSettings,
) -> Result<Vec<KinectJump>, SyncError> {
    check_search(search)?;
    let track = Track::new(frames);
    if track.t.len() < settings.min_frames {
        return Err(SyncError::NoData {
            device: "kinect".to_owned(),
            reason: format!("only {} frames with a torso position", track.t.len()),
        });
    }
    let mut jumps: Vec<KinectJump> = track
        .apex_candidates(settings)
        .into_iter()
        .filter_map(|(i, stand)| track.fit_flight(track.t[i], stand, settings))
        .filter(|j| search.is_none_or(|(a, b)| j.apex_s >= a && j.apex_s <= b))
        .collect();
    jumps.sort_by(|a, b| a.apex_s.total_cmp(&b.apex_s));
    Ok(dedupe(jumps, settings.apex_half_window_s))
}

/// Two candidates converging on one flight: keep the better one.
fn dedupe(jumps: Vec<KinectJump>, min_separation_s: f64) -> Vec<KinectJump> {
    let mut kept: Vec<KinectJump> = Vec::with_capacity(jumps.len());
    for j in jumps {
        match kept.last_mut() {
            Some(last) if j.apex_s - last.apex_s < min_separation_s => {
                if j.score > last.score {
                    *last = j;
                }
            }
            _ => kept.push(j),
        }
    }
    kept
}

/// The usable torso heights: a position, finite, strictly increasing time.
struct Track {
    t: Vec<f64>,
    y: Vec<f64>,
}

impl Track {
    fn new(frames: &[KinectFrame]) -> Self {
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for f in frames {
            let joint = f.joint(Joint::Torso);
            let Some(p) = joint.position.filter(|_| joint.confidence > 0.0) else {
                continue;
            };
            let increasing = t.last().is_none_or(|&last| f.time_s > last);
            if f.time_s.is_finite() && p.y.is_finite() && increasing {
                t.push(f.time_s);
                y.push(p.y);
            }
        }
        Self { t, y }
    }

    /// Indices of local maxima of the despiked track that rise enough above
    /// their standing height, with that height.
    fn apex_candidates(&self, s: &KinectJumpSettings) -> Vec<(usize, f64)> {
        let smooth = running_median(&self.y, 2);
        (0..self.t.len())
            .filter(|&i| self.is_local_max(&smooth, i, s.apex_half_window_s))
            .filter_map(|i| {
                let stand = self.median_within(i, s.stand_half_window_s)?;
                (smooth[i] - stand >= s.min_rise_m).then_some((i, stand))
            })
            .collect()
    }

    /// Highest within `half_s` (ties go to the earliest).
    fn is_local_max(&self, v: &[f64], i: usize, half_s: f64) -> bool {
        let (lo, hi) = self.neighbourhood(i, half_s);
        (lo..hi).all(|j| v[j] < v[i] || (v[j] == v[i] && j >= i))
    }

    fn neighbourhood(&self, i: usize, half_s: f64) -> (usize, usize) {
        let lo = self.t.partition_point(|&t| t < self.t[i] - half_s);
        let hi = self.t.partition_point(|&t| t <= self.t[i] + half_s);
        (lo, hi)
    }

    fn median_within(&self, i: usize, half_s: f64) -> Option<f64> {
        let (lo, hi) = self.neighbourhood(i, half_s);
        median(&self.y[lo..hi])
    }

    /// The ballistic fit around a candidate apex (module doc): alternates the
    /// window (flight band below the apex) and the robust known-g fit.
    fn fit_flight(&self, guess_s: f64, stand: f64, s: &KinectJumpSettings) -> Option<KinectJump> {
        let g = s.gravity;
        let (mut apex, mut band) = (guess_s, FIRST_BAND_M);
        let mut fit = None;
        for _ in 0..FIT_ROUNDS {
            let idx = self.within(apex, (2.0 * band / g).sqrt());
            let f = robust_known_g_fit(&self.t, &self.y, &idx, apex, g, s.outlier_floor_m)?;
            apex += f.velocity / g;
            let height = f.height + f.velocity * f.velocity / (2.0 * g);
            band = (s.fit_fraction * (height - stand)).clamp(FIRST_BAND_M, 1.0);
            fit = Some((f, height));
        }
        let (f, height) = fit?;
        self.accept(apex, height, stand, &f, s)
    }

    fn within(&self, centre: f64, half_s: f64) -> Vec<usize> {
        let lo = self.t.partition_point(|&t| t < centre - half_s);
        let hi = self.t.partition_point(|&t| t <= centre + half_s);
        (lo..hi).collect()
    }

    /// Quality checks, then the jump.
    fn accept(
        &self,
        apex: f64,
        height: f64,
        stand: f64,
        f: &KnownGFit,
        s: &KinectJumpSettings,
    ) -> Option<KinectJump> {
        let g = s.gravity;
        let before = f.inliers.iter().filter(|&&i| self.t[i] < apex).count();
        let after = f.inliers.len() - before;
        if f.inliers.len() < s.min_frames
            || before < 2
            || after < 2
            || height - stand < s.min_rise_m
        {
            return None;
        }
        let curvature = free_curvature(&self.t, &self.y, &f.inliers, apex)?;
        let curvature_error = (curvature / g - 1.0).abs();
        if curvature_error > s.curvature_tolerance {
            return None;
        }
        let half_flight = (2.0 * (height - stand) / g).sqrt();
        let score = (f.inliers.len() as f64 / 8.0).min(1.0)
            * (1.0 - curvature_error / s.curvature_tolerance)
            / (1.0 + f.rms / 0.01);
        Some(KinectJump {
            apex_s: apex,
            apex_height_m: height,
            stand_height_m: stand,
            takeoff_s: apex - half_flight,
            landing_s: apex + half_flight,
            curvature_m_s2: curvature,
            rms_residual_m: f.rms,
            frames_used: f.inliers.len(),
            frames_rejected: f.rejected,
            score: score.clamp(0.0, 1.0),
        })
    }
}

/// `y(tau) = height + velocity tau - g/2 tau^2`, tau from the centre.
struct KnownGFit {
    height: f64,
    velocity: f64,
    inliers: Vec<usize>,
    rejected: usize,
    rms: f64,
}

/// Least squares of `y + g/2 tau^2 = height + velocity tau` on `idx`,
/// started from a Theil-Sen line (median of pairwise slopes: robust to up
/// to ~29 % outliers, which a first least-squares pass is not) and refitted
/// on the frames within max(3 robust sigmas, floor) of the current line.
fn robust_known_g_fit(
    t: &[f64],
    y: &[f64],
    idx: &[usize],
    centre: f64,
    g: f64,
    floor: f64,
) -> Option<KnownGFit> {
    let points: Vec<(usize, f64, f64)> = idx
        .iter()
        .map(|&i| {
            let tau = t[i] - centre;
            (i, tau, y[i] + 0.5 * g * tau * tau)
        })
        .collect();
    let mut line = theil_sen(&points)?;
    let mut inliers: Vec<usize> = Vec::new();
    for _ in 0..REWEIGHT_ROUNDS {
        let (c, b) = line;
        let abs_res: Vec<f64> = points
            .iter()
            .map(|&(_, tau, z)| (z - c - b * tau).abs())
            .collect();
        let sigma = (1.4826 * median(&abs_res)?).max(SIGMA_FLOOR_M);
        let bound = (3.0 * sigma).max(floor);
        let next: Vec<usize> = (0..points.len()).filter(|&k| abs_res[k] <= bound).collect();
        if next == inliers {
            break;
        }
        let kept: Vec<(f64, f64)> = next.iter().map(|&k| (points[k].1, points[k].2)).collect();
        line = LineFit::new(&kept)
            .and_then(|f| f.slope().map(|b| (f.intercept(b), b)))
            .unwrap_or(line);
        inliers = next;
    }
    let (height, velocity) = line;
    let sq: f64 = inliers
        .iter()
        .map(|&k| (points[k].2 - height - velocity * points[k].1).powi(2))
        .sum();
    let n = inliers.len().max(1) as f64;
    Some(KnownGFit {
        height,
        velocity,
        rejected: points.len() - inliers.len(),
        rms: (sq / n).sqrt(),
        inliers: inliers.into_iter().map(|k| points[k].0).collect(),
    })
}

/// Theil-Sen line through `(_, x, z)`: median pairwise slope, median intercept.
fn theil_sen(points: &[(usize, f64, f64)]) -> Option<(f64, f64)> {
    let mut slopes = Vec::with_capacity(points.len() * points.len() / 2);
    for (k, a) in points.iter().enumerate() {
        for b in &points[k + 1..] {
            if b.1 != a.1 {
                slopes.push((b.2 - a.2) / (b.1 - a.1));
            }
        }
    }
    let slope = median(&slopes)?;
    let intercepts: Vec<f64> = points.iter().map(|p| p.2 - slope * p.1).collect();
    Some((median(&intercepts)?, slope))
}

/// `-2 q` of the least-squares `y = c + b tau + q tau^2` on `idx`, by the
/// normal equations on centred powers of tau.
fn free_curvature(t: &[f64], y: &[f64], idx: &[usize], centre: f64) -> Option<f64> {
    let n = idx.len() as f64;
    if idx.len() < 3 {
        return None;
    }
    let taus: Vec<f64> = idx.iter().map(|&i| t[i] - centre).collect();
    let ys: Vec<f64> = idx.iter().map(|&i| y[i]).collect();
    let m1 = taus.iter().sum::<f64>() / n;
    let m2 = taus.iter().map(|x| x * x).sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let (mut a11, mut a12, mut a22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (&x, &v) in taus.iter().zip(&ys) {
        let (u1, u2, w) = (x - m1, x * x - m2, v - my);
        a11 += u1 * u1;
        a12 += u1 * u2;
        a22 += u2 * u2;
        r1 += u1 * w;
        r2 += u2 * w;
    }
    let det = a11 * a22 - a12 * a12;
    if det.abs() <= f64::EPSILON * a11 * a22 {
        return None;
    }
    let q = (a11 * r2 - a12 * r1) / det;
    Some(-2.0 * q)
}

/// Median over `i - half ..= i + half` (clamped): kills 1-2 frame outliers
/// for the candidate search only; the fits use the raw heights.
fn running_median(v: &[f64], half: usize) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(v.len());
            median(&v[lo..hi]).unwrap_or(v[i])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sync::synth::{frame, JumpPlan, KinectModel};

    const FRAME: f64 = 1.0 / 30.0;

    #[test]
    fn clean_flights_give_the_apex_at_mid_flight() {
        let plan = JumpPlan::regular(5, 20.0);
        let frames = KinectModel::clean().frames(&plan, 10.0, 40.0, 1);
        let jumps = detect_kinect_landings(&frames, 5, None).unwrap();
        for (j, mid) in jumps.iter().zip(plan.mid_flights()) {
            assert!((j.apex_s - mid).abs() < 1e-3, "{} vs {mid}", j.apex_s);
            assert!(
                (j.curvature_m_s2 - STANDARD_GRAVITY).abs() < 0.5,
                "{}",
                j.curvature_m_s2
            );
            assert!(j.landing_s > j.apex_s && j.takeoff_s < j.apex_s);
        }
    }

    #[test]
    fn noisy_track_with_drops_and_outliers_within_a_tenth_of_a_frame() {
        let plan = JumpPlan::regular(5, 20.0);
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let frames = KinectModel::realistic().frames(&plan, 10.0, 40.0, seed);
            let jumps = detect_kinect_landings(&frames, 5, Some((15.0, 40.0))).unwrap();
            let mean_err = jumps
                .iter()
                .zip(plan.mid_flights())
                .map(|(j, m)| j.apex_s - m)
                .sum::<f64>()
                / 5.0;
            worst = worst.max(mean_err.abs());
        }
        assert!(worst < 0.1 * FRAME, "worst mean apex error {worst}");
    }

    #[test]
    fn tracking_loss_over_a_jump_leaves_four() {
        let plan = JumpPlan::regular(5, 20.0);
        let lost = (plan.takeoffs[2] - 0.2, plan.landings[2] + 0.3);
        let frames = KinectModel::realistic()
            .losing_track(lost.0, lost.1)
            .frames(&plan, 10.0, 40.0, 4);
        let found = kinect_jump_candidates(&frames, None, &KinectJumpSettings::default()).unwrap();
        assert_eq!(found.len(), 4, "{found:?}");
        let err = detect_kinect_landings(&frames, 5, None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "kinect: found 4 landings, expected 5 in its recording"
        );
    }

    #[test]
    fn standing_still_or_empty_is_no_jump_no_panic() {
        let plan = JumpPlan::regular(0, 0.0);
        let frames = KinectModel::realistic().frames(&plan, 0.0, 20.0, 2);
        assert!(
            kinect_jump_candidates(&frames, None, &KinectJumpSettings::default())
                .unwrap()
                .is_empty()
        );
        assert!(matches!(
            detect_kinect_landings(&[], 5, None),
            Err(SyncError::NoData { .. })
        ));
        let lost = KinectModel::clean()
            .losing_track(-1.0, 100.0)
            .frames(&plan, 0.0, 5.0, 1);
        assert!(matches!(
            detect_kinect_landings(&lost, 5, None),
            Err(SyncError::NoData { .. })
        ));
        assert!(detect_kinect_landings(&frames, 0, None).is_err());
    }

    proptest::proptest! {
        #[test]
        fn never_panics_on_arbitrary_tracks(
            raw in proptest::collection::vec((proptest::num::f64::ANY, -1.0..1.0f64, 0u8..3), 0..200),
            jumps in 0usize..4,
        ) {
            let frames: Vec<KinectFrame> = raw
                .iter()
                .enumerate()
                .map(|(i, &(t, y, c))| {
                    let time = if i % 5 == 2 { t } else { i as f64 * FRAME };
                    let mut f = frame(time, y, c == 0);
                    let joint = &mut f.joints[Joint::Torso.index()];
                    joint.confidence = f64::from(c) * 0.5;
                    joint.position = (c > 0).then(|| nalgebra::Vector3::new(0.0, y, 2.5));
                    f
                })
                .collect();
            let _ = detect_kinect_landings(&frames, jumps, None);
        }
    }
}
