//! Recovery after radio drop-outs: a streaming sensor that loses its link
//! for longer than its filter's `max_gap_s` resumes with the orientation it
//! had before, while the limb kept moving. Two things are then wrong, and
//! neither heals quickly on its own:
//!
//! - **tilt**: the accelerometer pulls it back, but at the filter's slow
//!   tilt gain (seconds; measured on a simulated wireless walk, 56° right
//!   after a 2 s drop-out, still 15° five seconds later);
//! - **heading**: a 6-axis filter has no reference for it at all, so it stays
//!   as wrong as the turn the subject made during the drop-out (130° on the
//!   same walk, for the rest of the recording).
//!
//! Offline the whole recording is known, so each stretch after a drop-out
//! (up to the next one) is mended from its own future and from the camera:
//!
//! 1. [`retilt_after_gaps`]: a fresh filter runs over the stretch forward
//!    and another *backward* (time reversed, rates negated), each settling
//!    its tilt fast from its start ([`crate::orientation::OrientationFilter::settle`]);
//!    the two are blended, each weighted by how long it has run, and turned
//!    onto the heading the filter held through the drop-out. Fresh passes,
//!    not the filter that ran on: its state after the drop-out (VQF's gyro
//!    bias estimate, pulled by the large tilt correction) put the tilt 8°
//!    off two seconds later on a noise-free test.
//! 2. [`reanchor_headings`]: the camera sees the segment's bone (torso: also
//!    the shoulder and hip lines). Each direction's coordinates in the sensor
//!    frame come from the frames before the first drop-out, when the heading
//!    was right; after a drop-out, the rotation about the vertical that best
//!    takes those directions, as the sensor now carries them, onto what the
//!    camera sees (a one-angle Procrustes fit over the whole stretch, with
//!    outlying frames left out) is the heading's error, and is removed.
//! 3. [`reanchor_on_hinge`]: a knee or an elbow is a hinge whose axis both
//!    its sensors carry (`calibration::hinge` finds it in each sensor's
//!    frame), so after one sensor's drop-out the other tells its heading
//!    through that axis, the same one-angle fit. Finer than the camera's
//!    view of a bone hanging near vertical (a shank in gait), and it puts
//!    the two sensors of a joint on one heading, which its angle needs.
//!
//! Why not the drift correction of [`super::camera_aid`]: it follows slow
//! drift (a random walk of 0.3°/√s) and rightly distrusts single frames, so
//! a jump of tens of degrees takes it minutes. A drop-out is a known instant
//! after which the heading is unknown, and a whole stretch of frames
//! estimates one constant.
//!
//! Offline they use the stretch's future. The live engine recovers tilt by
//! its filter's settling alone, and heading by [`live::LiveReanchor`]: step
//! 2 made causal, the fit growing frame by frame from the drop-out on.

pub mod live;

use std::ops::Range;

use nalgebra::{UnitQuaternion, Vector3};

use super::track::RotationTrack;
use crate::imu::{ImuSample, Unbiased};
use crate::orientation::{orient_all, FilterSettings};
use crate::skeleton::{Joint, KinectFrame, Segment};

/// The stretches after each drop-out: from the first sample after a step
/// longer than `max_gap_s` up to (not including) the next such step's first
/// sample, or to the end.
pub fn stretches_after_gaps(time_s: &[f64], max_gap_s: f64) -> Vec<Range<usize>> {
    stretches_after(time_s, &Breaks::drop_outs(max_gap_s))
}

/// Where a sensor's orientation lost its thread: every step longer than a
/// drop-out, and the ends of the shorter holes that were bridged with too
/// little certainty (`orientation::bridge`) to trust the heading after them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Breaks<'a> {
    /// A step between samples longer than this, s, is a drop-out.
    pub drop_out_s: f64,
    /// The first sample's time after each such hole, on the track's clock.
    pub uncertain_hole_ends_s: &'a [f64],
}

impl Breaks<'static> {
    /// Drop-outs only.
    pub fn drop_outs(drop_out_s: f64) -> Self {
        Self {
            drop_out_s,
            uncertain_hole_ends_s: &[],
        }
    }
}

/// The stretches after each break, as [`stretches_after_gaps`].
pub fn stretches_after(time_s: &[f64], breaks: &Breaks<'_>) -> Vec<Range<usize>> {
    let starts: Vec<usize> = (1..time_s.len())
        .filter(|&i| {
            time_s[i] - time_s[i - 1] > breaks.drop_out_s
                || breaks.uncertain_hole_ends_s.contains(&time_s[i])
        })
        .collect();
    starts
        .iter()
        .enumerate()
        .map(|(k, &start)| start..starts.get(k + 1).copied().unwrap_or(time_s.len()))
        .collect()
}

/// Time constant of a re-started filter's tilt error, seconds: measured on
/// a simulated wireless walk (VQF without its settling ramp), 56° just
/// after a 2 s drop-out, 42° two seconds later, 21° four seconds later,
/// settled after about eight.
const TILT_SETTLE_S: f64 = 4.0;

/// Step 1 (module notes): replaces the orientations of every stretch after
/// a drop-out in `forward` (the filter's run over the whole recording, one
/// per sample, earth frame) with the blend of two fresh passes of the same
/// filter over the stretch, forward and backward, on the heading `forward`
/// held. `samples` are the ones the filter ran on, its gyroscope bias
/// taken out. Returns the stretches mended.
pub fn retilt_after_gaps(
    samples: Unbiased<'_>,
    forward: &mut [UnitQuaternion<f64>],
    filter: &FilterSettings,
    breaks: &Breaks<'_>,
) -> Vec<Range<usize>> {
    let n = samples.len().min(forward.len());
    let times: Vec<f64> = samples.iter().take(n).map(|s| s.time_s).collect();
    let stretches = stretches_after(&times, breaks);
    for stretch in &stretches {
        let part = samples.slice(stretch.clone());
        let weights = forward_weights(&times[stretch.clone()]);
        let mut fresh = filter.build();
        fresh.settle();
        let onward = orient_all(fresh.as_mut(), part);
        let backward = backward_pass(part, filter);
        // Both passes are settled where both weights are large: the middle.
        let turn = heading_offset(&onward, &backward, &weights, |w| w * (1.0 - w));
        let blended: Vec<UnitQuaternion<f64>> = onward
            .iter()
            .zip(&backward)
            .zip(&weights)
            .map(|((f, b), w)| (turn * b).slerp(f, *w))
            .collect();
        // The held heading, from where the filter that ran on has settled:
        // toward the stretch's end.
        let held = &mut forward[stretch.clone()];
        let turn = heading_offset(held, &blended, &weights, |w| w * w);
        for (h, b) in held.iter_mut().zip(&blended) {
            *h = turn * b;
        }
    }
    stretches
}

/// The filter run from the stretch's last sample to its first: time
/// reversed and the rates negated, which is the same motion played
/// backward. Returned in the samples' order.
fn backward_pass(samples: Unbiased<'_>, filter: &FilterSettings) -> Vec<UnitQuaternion<f64>> {
    let reversed = samples.iter().rev().map(|s| ImuSample {
        time_s: -s.time_s,
        gyr: -s.gyr,
        ..s
    });
    let mut pass = filter.build();
    pass.settle();
    let mut backward = orient_all(pass.as_mut(), reversed);
    backward.reverse();
    backward
}

/// Weight of the forward pass at each sample. Each pass's tilt error decays
/// as `exp(-run / TILT_SETTLE_S)` with the time its filter has run since its
/// start (the drop-out for the forward pass, the stretch's end for the
/// backward one); weighting by the inverse squared error gives a logistic
/// curve, one half where both have run as long.
fn forward_weights(times: &[f64]) -> Vec<f64> {
    let (Some(&first), Some(&last)) = (times.first(), times.last()) else {
        return Vec::new();
    };
    times
        .iter()
        .map(|&t| {
            let lead = (last - t) - (t - first);
            1.0 / (1.0 + (2.0 * lead / TILT_SETTLE_S).exp())
        })
        .collect()
}

/// The rotation about the earth's vertical (z) that best turns `from` onto
/// `onto`, sample by sample, weighted by `weight` of each sample's
/// [`forward_weights`] value (their earth frames share the vertical, not
/// the heading).
fn heading_offset(
    onto: &[UnitQuaternion<f64>],
    from: &[UnitQuaternion<f64>],
    weights: &[f64],
    weight: impl Fn(f64) -> f64,
) -> UnitQuaternion<f64> {
    let up = Vector3::z();
    let angles = onto
        .iter()
        .zip(from)
        .zip(weights)
        .map(|((a, b), w)| (heading_about(&(a * b.inverse()), &up), weight(*w)));
    let (angle, _) = circular_mean(angles);
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle)
}

/// The weighted mean of angles (radians) on the circle, and the weights'
/// sum: the direction of the weighted sum of their unit vectors.
fn circular_mean(angles: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (mut sin, mut cos, mut total) = (0.0, 0.0, 0.0);
    for (angle, weight) in angles {
        sin += weight * angle.sin();
        cos += weight * angle.cos();
        total += weight;
    }
    (sin.atan2(cos), total)
}

/// The rotation angle of `q`'s twist about the unit axis `axis` (swing–twist
/// decomposition), radians.
fn heading_about(q: &UnitQuaternion<f64>, axis: &Vector3<f64>) -> f64 {
    let along = q.imag().dot(axis);
    2.0 * along.atan2(q.w)
}

/// Directions the camera sees on a segment: (from, to) joints.
fn seen_directions(segment: Segment) -> Vec<(Joint, Joint)> {
    let bone = segment.bone();
    let mut directions = vec![(bone.proximal, bone.distal)];
    // The torso's bone is near vertical, which says nothing about its
    // heading; the shoulder and hip lines across it do.
    if segment == Segment::Torso {
        directions.push((Joint::RightShoulder, Joint::LeftShoulder));
        directions.push((Joint::RightHip, Joint::LeftHip));
    }
    directions
}

/// A camera frame's unit direction from `from` to `to`, when it tracks both
/// confidently.
fn seen(frame: &KinectFrame, joints: (Joint, Joint)) -> Option<Vector3<f64>> {
    frame.confident_direction(joints)
}

/// What [`reanchor_headings`] did to one stretch of one sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Reanchor {
    /// The stretch, session clock, s.
    pub start_s: f64,
    /// End of the stretch, session clock, s.
    pub end_s: f64,
    /// The heading removed, degrees (positive: counter-clockwise seen from
    /// above); `None` when the camera did not show enough to tell.
    pub turn_deg: Option<f64>,
    /// Camera directions that went into the fit.
    pub sightings: usize,
}

/// Settings of the heading re-anchoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReanchorSettings {
    /// Directions within this angle of the vertical are left out: their
    /// heading is lost in the camera's noise, degrees.
    pub min_from_vertical_deg: f64,
    /// At least this many sightings, summed weight (horizontal lengths
    /// product), for a stretch to be turned.
    pub min_weight: f64,
    /// After the first fit, sightings whose heading residual lies beyond
    /// this many median absolute deviations are left out and the fit redone.
    pub outlier_mads: f64,
    /// The interpolation of the track bridges this much, s (the camera's
    /// frames are matched to the sensor's orientation at their instant).
    pub max_gap_s: f64,
}

impl Default for ReanchorSettings {
    fn default() -> Self {
        Self {
            min_from_vertical_deg: 20.0,
            // About 30 frames of a bone 30° off vertical: one second.
            min_weight: 8.0,
            outlier_mads: 3.0,
            max_gap_s: 0.05,
        }
    }
}

/// Step 2 (module notes): every stretch of `track` (camera frame, y up)
/// after a drop-out longer than `drop_out_s` turned about the vertical onto
/// the camera's view of `segment`. The directions' sensor-frame coordinates
/// come from the frames between `trusted_from_s` (once the sensor is on the
/// body) and the first drop-out.
pub fn reanchor_headings(
    track: &mut RotationTrack,
    segment: Segment,
    kinect: &[KinectFrame],
    trusted_from_s: f64,
    breaks: &Breaks<'_>,
    settings: &ReanchorSettings,
) -> Vec<Reanchor> {
    let stretches = stretches_after(&track.time_s, breaks);
    let Some(first) = stretches.first() else {
        return Vec::new();
    };
    let trusted = (trusted_from_s, track.time_s[first.start - 1]);
    let directions = seen_directions(segment);
    let in_sensor: Vec<Option<Vector3<f64>>> = directions
        .iter()
        .map(|&d| direction_in_sensor(track, kinect, d, trusted, settings.max_gap_s))
        .collect();
    let mut done = Vec::new();
    for stretch in stretches {
        let span = (track.time_s[stretch.start], track.time_s[stretch.end - 1]);
        // Frames within the stretch only: the track's interpolation then
        // never reaches across the drop-out before it.
        let track_now = &*track;
        let sightings: Vec<(Vector3<f64>, Vector3<f64>)> = kinect
            .iter()
            .filter(|f| f.time_s >= span.0 && f.time_s <= span.1)
            .flat_map(|f| {
                let q = track_now.at(f.time_s, settings.max_gap_s);
                directions
                    .iter()
                    .zip(&in_sensor)
                    .filter_map(move |(&d, b)| Some((q? * (*b)?, seen(f, d)?)))
            })
            .filter(|pair| off_vertical(pair, settings))
            .collect();
        done.push(turn_stretch(track, stretch, &sightings, settings));
    }
    done
}

/// Both directions of a pair far enough from the vertical to show heading.
fn off_vertical(
    (carried, observed): &(Vector3<f64>, Vector3<f64>),
    settings: &ReanchorSettings,
) -> bool {
    let limit = settings.min_from_vertical_deg.to_radians().cos();
    let up = Vector3::y();
    carried.dot(&up).abs() < limit && observed.dot(&up).abs() < limit
}

/// Fits the heading of one stretch to its pairs (carried, observed) and
/// turns it, when the fit could tell.
fn turn_stretch(
    track: &mut RotationTrack,
    stretch: Range<usize>,
    pairs: &[(Vector3<f64>, Vector3<f64>)],
    settings: &ReanchorSettings,
) -> Reanchor {
    let turn = heading_fit(pairs, settings);
    if let Some(angle) = turn {
        let about = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle);
        for q in &mut track.rotation[stretch.clone()] {
            *q = about * *q;
        }
    }
    Reanchor {
        start_s: track.time_s[stretch.start],
        end_s: track.time_s[stretch.end - 1],
        turn_deg: turn.map(f64::to_degrees),
        sightings: pairs.len(),
    }
}

/// Step 3 (module notes): every stretch of `track` after a drop-out turned
/// about the vertical so that its hinge axis (`axis`, in its sensor frame)
/// lines up with the same axis as `partner` carries it (`partner_axis`, in
/// the partner's frame; both with the sign convention of
/// `calibration::hinge`). Every `SAMPLE_STEP`th sample is used.
pub fn reanchor_on_hinge(
    track: &mut RotationTrack,
    axis: Vector3<f64>,
    partner: &RotationTrack,
    partner_axis: Vector3<f64>,
    breaks: &Breaks<'_>,
    settings: &ReanchorSettings,
) -> Vec<Reanchor> {
    stretches_after(&track.time_s, breaks)
        .into_iter()
        .map(|stretch| {
            let pairs = hinge_axis_pairs(
                track,
                axis,
                partner,
                partner_axis,
                stretch.clone(),
                settings,
            );
            turn_stretch(track, stretch, &pairs, settings)
        })
        .collect()
}

/// The hinge axis as `track` carries it (`axis`, its sensor frame) and as
/// `partner` does at the same instants (`partner_axis`), camera frame, at
/// every `SAMPLE_STEP`th sample of `samples`, where both are far enough from
/// the vertical to show heading: the pairs [`heading_fit`] turns the one
/// onto the other with.
pub(crate) fn hinge_axis_pairs(
    track: &RotationTrack,
    axis: Vector3<f64>,
    partner: &RotationTrack,
    partner_axis: Vector3<f64>,
    samples: Range<usize>,
    settings: &ReanchorSettings,
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    // 64 pairs a second at 256 Hz: far more than the fit needs.
    const SAMPLE_STEP: usize = 4;
    samples
        .step_by(SAMPLE_STEP)
        .filter_map(|i| {
            let other = partner.at(track.time_s[i], settings.max_gap_s)?;
            Some((track.rotation[i] * axis, other * partner_axis))
        })
        .filter(|pair| off_vertical(pair, settings))
        .collect()
}

/// The sensor-frame unit direction of `(from, to)`: the mean of the camera's
/// direction carried into the sensor frame over `interval`.
fn direction_in_sensor(
    track: &RotationTrack,
    kinect: &[KinectFrame],
    direction: (Joint, Joint),
    interval: (f64, f64),
    max_gap_s: f64,
) -> Option<Vector3<f64>> {
    let sum: Vector3<f64> = kinect
        .iter()
        .filter(|f| f.time_s >= interval.0 && f.time_s <= interval.1)
        .filter_map(|f| Some(track.at(f.time_s, max_gap_s)?.inverse() * seen(f, direction)?))
        .sum();
    sum.try_normalize(1e-6)
}

/// The rotation about the vertical (y) taking the carried directions onto
/// the observed ones, least squares on their horizontal parts, with
/// outliers left out; `None` without enough horizontal extent.
pub(crate) fn heading_fit(
    pairs: &[(Vector3<f64>, Vector3<f64>)],
    settings: &ReanchorSettings,
) -> Option<f64> {
    let horizontal = |v: &Vector3<f64>| (v.z, v.x);
    // (angle from carried to observed, weight) per sighting.
    let each: Vec<(f64, f64)> = pairs
        .iter()
        .map(|(c, o)| {
            let (cz, cx) = horizontal(c);
            let (oz, ox) = horizontal(o);
            // Rotation about +y takes z toward x.
            let cross = cz * ox - cx * oz;
            let dot = cz * oz + cx * ox;
            (cross.atan2(dot), cross.hypot(dot))
        })
        .collect();
    let fit = |keep: &dyn Fn(f64) -> bool| -> Option<f64> {
        let (angle, weight) = circular_mean(each.iter().copied().filter(|(a, _)| keep(*a)));
        (weight > 0.0 && weight >= settings.min_weight).then_some(angle)
    };
    let first = fit(&|_| true)?;
    let residual = |a: f64| {
        let d = a - first;
        d.sin().atan2(d.cos()).abs()
    };
    let mut residuals: Vec<f64> = each.iter().map(|(a, _)| residual(*a)).collect();
    residuals.sort_by(f64::total_cmp);
    let mad = residuals.get(residuals.len() / 2)?.max(1e-3);
    fit(&|a| residual(a) <= settings.outlier_mads * mad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretches_start_after_each_long_step() {
        let t = [0.0, 0.01, 0.02, 0.5, 0.51, 0.52, 1.5, 1.51];
        assert_eq!(stretches_after_gaps(&t, 0.25), vec![3..6, 6..8]);
        assert!(stretches_after_gaps(&t[..3], 0.25).is_empty());
        assert!(stretches_after_gaps(&[], 0.25).is_empty());
    }

    #[test]
    fn forward_weight_grows_from_the_drop_out_to_the_next() {
        let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
        let w = forward_weights(&t);
        assert!(w[0] < 0.01, "{}", w[0]);
        assert!(w[100] > 0.99, "{}", w[100]);
        assert!((w[50] - 0.5).abs() < 1e-12);
        assert!(w.windows(2).all(|p| p[1] >= p[0]));
    }

    /// A sensor turning smoothly with no linear acceleration drops out for
    /// a second in which it tilts by tens of degrees: VQF resumes with that
    /// tilt error; the backward pass takes it out.
    #[test]
    fn the_backward_pass_takes_out_the_tilt_a_drop_out_left() {
        use crate::orientation::vqf;
        let rate_hz = 100.0;
        let dt = 1.0 / rate_hz;
        let mut q = UnitQuaternion::identity();
        let (mut samples, mut truth) = (Vec::new(), Vec::new());
        for k in 0..2000 {
            let t = k as f64 * dt;
            let w = Vector3::new(0.8 * (0.5 * t).sin(), 0.6 * (0.3 * t).cos(), 0.2);
            if !(800..900).contains(&k) {
                samples.push(ImuSample {
                    time_s: t,
                    gyr: w,
                    acc: q.inverse() * Vector3::new(0.0, 0.0, 9.81),
                });
                truth.push(q);
            }
            q *= UnitQuaternion::from_scaled_axis(w * dt);
        }
        let filter = FilterSettings::Vqf(vqf::Settings::new(rate_hz));
        let mut estimate = orient_all(filter.build().as_mut(), &samples);
        let tilt_error = |est: &UnitQuaternion<f64>, truth: &UnitQuaternion<f64>| {
            let up_in_sensor = truth.inverse() * Vector3::z();
            (est * up_in_sensor).angle(&Vector3::z()).to_degrees()
        };
        let resumed = tilt_error(&estimate[800], &truth[800]);
        assert!(resumed > 20.0, "the drop-out left {resumed:.1}°");
        let mended = retilt_after_gaps(
            Unbiased::new(&samples, Vector3::zeros()),
            &mut estimate,
            &filter,
            &Breaks::drop_outs(filter.max_gap_s()),
        );
        assert_eq!(mended, vec![800..1900]);
        let worst = (800..1900)
            .map(|i| tilt_error(&estimate[i], &truth[i]))
            .fold(0.0, f64::max);
        assert!(worst < 2.0, "after the backward pass {worst:.2}°");
    }

    /// A knee turning about a horizontal axis that swings around the
    /// vertical; the shank's track after its drop-out carries a heading
    /// error, which the thigh's view of the axis takes out.
    #[test]
    fn a_stretch_is_turned_back_onto_its_hinge_partner() {
        let time_s: Vec<f64> = (0..2000).map(|i| i as f64 / 256.0).collect();
        let heading = |t: f64| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4 * t);
        let flexion = |t: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (3.0 * t).sin());
        // Sensor frames differ from the segment's by a fixed mounting each.
        let thigh_mount = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let shank_mount = UnitQuaternion::from_euler_angles(-0.3, 0.2, 0.1);
        let thigh = RotationTrack {
            time_s: time_s.clone(),
            rotation: time_s.iter().map(|&t| heading(t) * thigh_mount).collect(),
        };
        let truth: Vec<UnitQuaternion<f64>> = time_s
            .iter()
            .map(|&t| heading(t) * flexion(t) * shank_mount)
            .collect();
        // The shank drops out from sample 800 to 900 and resumes 50° off.
        let error = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 50f64.to_radians());
        let kept: Vec<usize> = (0..2000).filter(|i| !(800..900).contains(i)).collect();
        let mut shank = RotationTrack {
            time_s: kept.iter().map(|&i| time_s[i]).collect(),
            rotation: kept
                .iter()
                .map(|&i| if i >= 900 { error * truth[i] } else { truth[i] })
                .collect(),
        };
        // The hinge axis is the segments' z in both, seen from each sensor.
        let thigh_axis = thigh_mount.inverse() * Vector3::z();
        let shank_axis = shank_mount.inverse() * Vector3::z();
        let done = reanchor_on_hinge(
            &mut shank,
            shank_axis,
            &thigh,
            thigh_axis,
            &Breaks::drop_outs(0.25),
            &ReanchorSettings::default(),
        );
        assert_eq!(done.len(), 1);
        let turn = done[0].turn_deg.expect("the axis is horizontal");
        assert!((turn + 50.0).abs() < 1e-9, "{turn}");
        for (k, &i) in kept.iter().enumerate() {
            assert!(shank.rotation[k].angle_to(&truth[i]) < 1e-9, "sample {i}");
        }
    }

    #[test]
    fn heading_fit_recovers_a_known_turn_despite_outliers() {
        let turn = 0.7_f64;
        let about = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), turn);
        let mut pairs: Vec<(Vector3<f64>, Vector3<f64>)> = (0..60)
            .map(|i| {
                let a = i as f64 * 0.1;
                let carried = Vector3::new(a.cos(), -0.8, a.sin()).normalize();
                (carried, about * carried)
            })
            .collect();
        // A few wild frames pointing anywhere.
        for i in 0..5 {
            let c = pairs[i].0;
            pairs.push((c, Vector3::new(-c.x, c.y, c.z)));
        }
        let fitted = heading_fit(&pairs, &ReanchorSettings::default()).expect("enough frames");
        assert!((fitted - turn).abs() < 1e-9, "{fitted}");
        // Vertical directions alone carry no heading: no fit.
        let vertical = vec![(Vector3::y(), Vector3::y()); 100];
        assert_eq!(heading_fit(&vertical, &ReanchorSettings::default()), None);
    }
}
